/* Traffic planning: separated targets, predicted paths, conflict repair (see tsc_traffic.h). */
#include "traffic/tsc_traffic.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846
#define SUBSTEPS 5u               /* integration steps per prediction step */
#define ARRIVE_M 0.05             /* a leg is done within this (the dispatcher's arrival radius) */
#define TURN_GAIN_1_S 4.0         /* heading error to turn rate, saturating at omega_max */
#define KOBUKI_ACCEL_M_S2 0.3     /* the base's ramp */
#define KOBUKI_BRAKE_M_S2 0.25    /* the node's braking ramp into a final waypoint */
#define VIA_EXTRA_M 0.05          /* a via point lies this far beyond the clearance */
#define SEPARATE_ROUNDS 64u
#define ROBOTS_MAX 255u

void tsc_traffic_config_default(tsc_traffic_config_t *cfg)
{
    cfg->margin_m = 0.05;
    cfg->separation_m = 0.0;
    cfg->target_clearance_m = 0.15;
    cfg->path_clearance_m = 0.15;
    cfg->dt_s = 0.1;
    cfg->horizon_s = 120.0;
    cfg->delay_step_s = 0.5;
    cfg->delay_max_s = 30.0;
    cfg->max_repairs = 32u;
}

double tsc_traffic_separation_m(const tsc_traffic_config_t *cfg, double r_a, double r_b)
{
    return cfg->separation_m > 0.0 ? cfg->separation_m : r_a + r_b + cfg->margin_m;
}

static bool in_range(double v, double lo, double hi)
{
    return v >= lo && v <= hi;
}

static bool config_ok(const tsc_traffic_config_t *c)
{
    return in_range(c->margin_m, 0.0, 10.0) && in_range(c->separation_m, 0.0, 100.0) &&
           in_range(c->target_clearance_m, 0.0, 10.0) && in_range(c->path_clearance_m, 0.0, 10.0) &&
           in_range(c->dt_s, 0.01, 1.0) && in_range(c->horizon_s, c->dt_s, 3600.0) &&
           in_range(c->delay_step_s, c->dt_s, 60.0) && in_range(c->delay_max_s, 0.0, 3600.0);
}

static bool robots_ok(const tsc_traffic_robot_t *r, size_t m)
{
    if (m < 1u || m > ROBOTS_MAX) {
        return false;
    }
    for (size_t i = 0; i < m; i++) {
        const double v[] = {r[i].x_m, r[i].y_m, r[i].theta_rad, r[i].tx_m, r[i].ty_m};
        for (size_t k = 0; k < sizeof v / sizeof v[0]; k++) {
            if (!isfinite(v[k])) {
                return false;
            }
        }
        if (!(r[i].radius_m > 0.0) || !(r[i].grow_m >= 0.0) ||
            (r[i].moves && (!(r[i].speed_m_s > 0.0) || !(r[i].omega_max_rad_s > 0.0)))) {
            return false;
        }
    }
    return true;
}

/* ---- step 1: targets ------------------------------------------------------------------ */

/* Pushes point a (and b, when both move) apart to distance req. */
static bool push_apart(double *ax, double *ay, double *bx, double *by, bool b_moves, double req)
{
    double dx = *bx - *ax, dy = *by - *ay;
    double d = hypot(dx, dy);
    if (d >= req) {
        return false;
    }
    double ux = d > 1e-9 ? dx / d : 1.0, uy = d > 1e-9 ? dy / d : 0.0;
    double gap = req - d;
    double share = b_moves ? 0.5 : 1.0;
    *ax -= ux * gap * share;
    *ay -= uy * gap * share;
    if (b_moves) {
        *bx += ux * gap * 0.5;
        *by += uy * gap * 0.5;
    }
    return true;
}

int tsc_traffic_separate(const tsc_traffic_config_t *cfg, tsc_traffic_robot_t *robots, size_t m)
{
    if (!config_ok(cfg) || !robots_ok(robots, m)) {
        return TSC_TRAFFIC_EINVAL;
    }
    double x0[ROBOTS_MAX], y0[ROBOTS_MAX];
    for (size_t i = 0; i < m; i++) {
        x0[i] = robots[i].tx_m;
        y0[i] = robots[i].ty_m;
    }
    for (unsigned round = 0; round < SEPARATE_ROUNDS; round++) {
        bool moved = false;
        for (size_t i = 0; i < m; i++) {
            tsc_traffic_robot_t *a = &robots[i];
            for (size_t j = 0; a->moves && j < m; j++) {
                tsc_traffic_robot_t *b = &robots[j];
                if (j == i || (b->moves && j < i)) {
                    continue; /* each moving pair once */
                }
                double req = tsc_traffic_separation_m(cfg, a->radius_m, b->radius_m) + cfg->target_clearance_m;
                if (b->moves) {
                    moved |= push_apart(&a->tx_m, &a->ty_m, &b->tx_m, &b->ty_m, true, req);
                } else {
                    double bx = b->x_m, by = b->y_m;
                    moved |= push_apart(&a->tx_m, &a->ty_m, &bx, &by, false, req + b->grow_m);
                }
            }
        }
        if (!moved) {
            break;
        }
    }
    int n = 0;
    for (size_t i = 0; i < m; i++) {
        n += hypot(robots[i].tx_m - x0[i], robots[i].ty_m - y0[i]) > 1e-6 ? 1 : 0;
    }
    return n;
}

/* ---- step 2: paths -------------------------------------------------------------------- */

typedef struct {
    size_t k_max;         /* samples per path */
    double *x, *y;        /* [robot * k_max + k]: own time, from the robot's start */
    size_t *arrive;       /* own step of arrival (k_max - 1 when not within the horizon) */
    size_t *delay;        /* in steps */
    bool *via;
    double *vx, *vy;
    bool *skip;           /* [i * m + j]: a pair left to the filters */
} paths_t;

static double wrap(double a)
{
    return remainder(a, 2.0 * PI);
}

static double clamp(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Turn towards the leg at the limit, then straight; a Kobuki ramps and brakes. */
static void predict(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, const tsc_traffic_plan_t *p,
                    bool via, double vx, double vy, double *px, double *py, size_t k_max, size_t *arrive)
{
    double x = r->x_m, y = r->y_m, th = r->theta_rad, v = r->kobuki ? 0.0 : r->speed_m_s;
    const double h = c->dt_s / SUBSTEPS;
    bool on_via = via, parked = false;
    *arrive = k_max - 1u;
    px[0] = x;
    py[0] = y;
    for (size_t k = 1; k < k_max; k++) {
        for (unsigned s = 0; s < SUBSTEPS && !parked; s++) {
            double gx = on_via ? vx : p->tx_m, gy = on_via ? vy : p->ty_m;
            double rho = hypot(gx - x, gy - y);
            if (rho < ARRIVE_M) {
                parked = !on_via;
                on_via = false;
                continue;
            }
            double w = clamp(TURN_GAIN_1_S * wrap(atan2(gy - y, gx - x) - th), -r->omega_max_rad_s, r->omega_max_rad_s);
            double vt = r->speed_m_s;
            if (r->kobuki && !on_via) {
                double brake = sqrt(2.0 * KOBUKI_BRAKE_M_S2 * rho);
                vt = brake < vt ? brake : vt;
            }
            v = r->kobuki ? clamp(vt, v - KOBUKI_ACCEL_M_S2 * h, v + KOBUKI_ACCEL_M_S2 * h) : vt;
            x += v * h * cos(th + 0.5 * w * h);
            y += v * h * sin(th + 0.5 * w * h);
            th += w * h;
        }
        px[k] = x;
        py[k] = y;
        if (parked && *arrive == k_max - 1u) {
            *arrive = k;
        }
    }
}

static size_t own_step(const paths_t *P, size_t i, size_t k)
{
    size_t s = k > P->delay[i] ? k - P->delay[i] : 0u;
    return s < P->k_max ? s : P->k_max - 1u;
}

static void position(const paths_t *P, const tsc_traffic_robot_t *r, size_t i, size_t k, double *x, double *y)
{
    if (!r[i].moves) {
        *x = r[i].x_m;
        *y = r[i].y_m;
        return;
    }
    size_t s = own_step(P, i, k);
    *x = P->x[i * P->k_max + s];
    *y = P->y[i * P->k_max + s];
}

static size_t done_step(const paths_t *P, const tsc_traffic_robot_t *r, size_t i)
{
    return r[i].moves ? P->delay[i] + P->arrive[i] : 0u;
}

/* First global step at which robots i and j are closer than they may be; SIZE_MAX if never. */
static size_t first_conflict(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, const paths_t *P, size_t i,
                             size_t j)
{
    double xi, yi, xj, yj;
    position(P, r, i, 0u, &xi, &yi);
    position(P, r, j, 0u, &xj, &yj);
    double req = tsc_traffic_separation_m(c, r[i].radius_m, r[j].radius_m) + c->path_clearance_m + r[i].grow_m +
                 r[j].grow_m;
    double start = hypot(xi - xj, yi - yj);
    req = start < req ? start - 1e-6 : req; /* starting closer: keep the distance they start at */
    size_t end = done_step(P, r, i) > done_step(P, r, j) ? done_step(P, r, i) : done_step(P, r, j);
    for (size_t k = 1; k <= end; k++) {
        position(P, r, i, k, &xi, &yi);
        position(P, r, j, k, &xj, &yj);
        if (hypot(xi - xj, yi - yj) < req) {
            return k;
        }
    }
    return SIZE_MAX;
}

static double makespan_s(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, const paths_t *P, size_t m)
{
    size_t end = 0u;
    for (size_t i = 0; i < m; i++) {
        end = done_step(P, r, i) > end ? done_step(P, r, i) : end;
    }
    return (double)end * c->dt_s;
}

static void repath(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, const tsc_traffic_plan_t *plans,
                   paths_t *P, size_t i)
{
    predict(c, &r[i], &plans[i], P->via[i], P->vx[i], P->vy[i], &P->x[i * P->k_max], &P->y[i * P->k_max], P->k_max,
            &P->arrive[i]);
}

/* A remedy tried on one robot of a conflicting pair. It counts if it clears the pair, or at
 * least puts its first conflict later (a later repair takes that one on). */
typedef struct {
    bool ok;               /* clears the conflict at hand */
    bool clears;           /* clears the pair for good */
    tsc_traffic_kind_t kind;
    size_t robot;
    size_t delay;          /* DELAY: the new delay in steps */
    double vx, vy;         /* DETOUR */
    double cost_s;         /* the makespan it leads to */
} remedy_t;

static bool better(const remedy_t *a, const remedy_t *b, const tsc_traffic_robot_t *r)
{
    if (!b->ok || !a->ok) {
        return a->ok;
    }
    if (a->clears != b->clears) {
        return a->clears;
    }
    if (a->cost_s != b->cost_s) {
        return a->cost_s < b->cost_s;
    }
    return r[a->robot].node > r[b->robot].node;
}

/* Judges the state P is in now against the conflict at step k. */
static void judge(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, const paths_t *P, size_t m, size_t i,
                  size_t j, size_t k, remedy_t *rem)
{
    size_t next = first_conflict(c, r, P, i, j);
    rem->clears = next == SIZE_MAX;
    rem->ok = next > k;
    rem->cost_s = makespan_s(c, r, P, m);
}

/* The shortest hold of robot i (up to delay_max) that clears the pair. One that only puts
 * the conflict later is no remedy: two robots whose paths overlap (a swap) would take turns
 * holding each other back without end. */
static remedy_t try_delay(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, paths_t *P, size_t m,
                          size_t i, size_t j, size_t k)
{
    remedy_t best = {false, false, TSC_TRAFFIC_DELAY, i, 0u, 0.0, 0.0, 0.0};
    const size_t step = (size_t)lround(c->delay_step_s / c->dt_s);
    const size_t cap = (size_t)lround(c->delay_max_s / c->dt_s);
    const size_t was = P->delay[i];
    for (size_t d = was + step; d <= cap; d += step) {
        P->delay[i] = d;
        remedy_t now = {false, false, TSC_TRAFFIC_DELAY, i, d, 0.0, 0.0, 0.0};
        judge(c, r, P, m, i, j, k, &now);
        if (now.clears) {
            best = now;
            break;
        }
    }
    P->delay[i] = was;
    return best;
}

/* A via point robot i can reach: clear of where every other robot ends (its target, or
 * where it stays). */
static bool via_clear(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, const tsc_traffic_plan_t *plans,
                      size_t m, size_t i, double vx, double vy)
{
    for (size_t j = 0; j < m; j++) {
        if (j == i) {
            continue;
        }
        double ex = r[j].moves ? plans[j].tx_m : r[j].x_m, ey = r[j].moves ? plans[j].ty_m : r[j].y_m;
        double req = tsc_traffic_separation_m(c, r[i].radius_m, r[j].radius_m) + c->target_clearance_m + r[j].grow_m;
        if (hypot(vx - ex, vy - ey) < req) {
            return false;
        }
    }
    return true;
}

/* A via point that passes robot j (where it is at the conflict) on the side robot i is on. */
static remedy_t try_detour(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r,
                           const tsc_traffic_plan_t *plans, paths_t *P, size_t m, size_t i, size_t j, size_t k)
{
    remedy_t none = {false, false, TSC_TRAFFIC_DETOUR, i, 0u, 0.0, 0.0, 0.0};
    size_t s = own_step(P, i, k);
    if (P->via[i] || s == 0u || s + 1u >= P->k_max) {
        return none; /* one via point per robot, and none for a robot still waiting */
    }
    const double *x = &P->x[i * P->k_max], *y = &P->y[i * P->k_max];
    double ux = x[s + 1u] - x[s - 1u], uy = y[s + 1u] - y[s - 1u];
    double norm = hypot(ux, uy);
    if (norm < 1e-6) {
        return none; /* standing: moving it aside is the other's business */
    }
    ux /= norm;
    uy /= norm;
    double qx, qy;
    position(P, r, j, k, &qx, &qy);
    double side = (x[s] - qx) * -uy + (y[s] - qy) * ux; /* > 0: i is on the left of j's position */
    double sign = side > 0.02 ? 1.0 : -1.0;           /* default: keep j on i's left (pass right) */
    double off = tsc_traffic_separation_m(c, r[i].radius_m, r[j].radius_m) + c->path_clearance_m + r[j].grow_m +
                 VIA_EXTRA_M;
    remedy_t best = {false, false, TSC_TRAFFIC_DETOUR, i, 0u, qx - uy * off * sign, qy + ux * off * sign, 0.0};
    if (!via_clear(c, r, plans, m, i, best.vx, best.vy)) {
        return none;
    }
    P->via[i] = true;
    P->vx[i] = best.vx;
    P->vy[i] = best.vy;
    repath(c, r, plans, P, i);
    judge(c, r, P, m, i, j, k, &best);
    P->via[i] = false;
    repath(c, r, plans, P, i);
    return best;
}

static void note(tsc_traffic_intervention_t *iv, size_t iv_cap, size_t *n_iv, tsc_traffic_intervention_t e)
{
    if (*n_iv < iv_cap) {
        iv[*n_iv] = e;
    }
    (*n_iv)++;
}

/* The earliest conflict among all pairs with at least one robot that moves. */
static bool earliest(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, const paths_t *P, size_t m,
                     size_t *ci, size_t *cj, size_t *ck)
{
    *ck = SIZE_MAX;
    for (size_t i = 0; i < m; i++) {
        for (size_t j = i + 1u; j < m; j++) {
            if ((!r[i].moves && !r[j].moves) || P->skip[i * m + j]) {
                continue;
            }
            size_t k = first_conflict(c, r, P, i, j);
            if (k < *ck) {
                *ck = k;
                *ci = i;
                *cj = j;
            }
        }
    }
    return *ck != SIZE_MAX;
}

static void repair(const tsc_traffic_config_t *c, const tsc_traffic_robot_t *r, tsc_traffic_plan_t *plans, paths_t *P,
                   size_t m, tsc_traffic_intervention_t *iv, size_t iv_cap, size_t *n_iv)
{
    size_t i, j, k;
    unsigned n = 0;
    for (; n < c->max_repairs && earliest(c, r, P, m, &i, &j, &k); n++) {
        remedy_t best = {false, false, TSC_TRAFFIC_DELAY, i, 0u, 0.0, 0.0, 0.0};
        const size_t pair[2] = {i, j};
        for (unsigned e = 0; e < 2u; e++) {
            size_t a = pair[e], b = pair[1u - e];
            if (!r[a].moves) {
                continue;
            }
            remedy_t d = try_delay(c, r, P, m, a, b, k);
            remedy_t v = try_detour(c, r, plans, P, m, a, b, k);
            best = better(&d, &best, r) ? d : best;
            best = better(&v, &best, r) ? v : best;
        }
        double cx, cy;
        position(P, r, i, k, &cx, &cy);
        if (!best.ok) {
            P->skip[i * m + j] = true;
            note(iv, iv_cap, n_iv, (tsc_traffic_intervention_t){TSC_TRAFFIC_UNRESOLVED, r[i].node, r[j].node,
                                                                 (double)k * c->dt_s, cx, cy, 0.0});
            continue;
        }
        size_t a = best.robot, other = a == i ? j : i;
        if (best.kind == TSC_TRAFFIC_DELAY) {
            note(iv, iv_cap, n_iv, (tsc_traffic_intervention_t){TSC_TRAFFIC_DELAY, r[a].node, r[other].node,
                                                                 (double)k * c->dt_s, cx, cy,
                                                                 (double)(best.delay - P->delay[a]) * c->dt_s});
            P->delay[a] = best.delay;
        } else {
            P->via[a] = true;
            P->vx[a] = best.vx;
            P->vy[a] = best.vy;
            repath(c, r, plans, P, a);
            note(iv, iv_cap, n_iv, (tsc_traffic_intervention_t){TSC_TRAFFIC_DETOUR, r[a].node, r[other].node,
                                                                 (double)k * c->dt_s, best.vx, best.vy, 0.0});
        }
    }
    /* out of repairs: what is left goes to the filters, reported (at most one per pair) */
    while (n == c->max_repairs && earliest(c, r, P, m, &i, &j, &k)) {
        double cx, cy;
        position(P, r, i, k, &cx, &cy);
        P->skip[i * m + j] = true;
        note(iv, iv_cap, n_iv, (tsc_traffic_intervention_t){TSC_TRAFFIC_UNRESOLVED, r[i].node, r[j].node,
                                                             (double)k * c->dt_s, cx, cy, 0.0});
    }
}

int tsc_traffic_plan(const tsc_traffic_config_t *cfg, const tsc_traffic_robot_t *robots, size_t m,
                     tsc_traffic_plan_t *plans, tsc_traffic_intervention_t *iv, size_t iv_cap, size_t *n_iv)
{
    *n_iv = 0u;
    if (!config_ok(cfg) || !robots_ok(robots, m)) {
        return TSC_TRAFFIC_EINVAL;
    }
    tsc_traffic_robot_t r[ROBOTS_MAX];
    memcpy(r, robots, m * sizeof r[0]);
    (void)tsc_traffic_separate(cfg, r, m);
    memset(plans, 0, m * sizeof plans[0]);
    for (size_t i = 0; i < m; i++) {
        plans[i].tx_m = r[i].tx_m;
        plans[i].ty_m = r[i].ty_m;
        double moved = hypot(r[i].tx_m - robots[i].tx_m, r[i].ty_m - robots[i].ty_m);
        if (r[i].moves && moved > 1e-6) {
            note(iv, iv_cap, n_iv,
                 (tsc_traffic_intervention_t){TSC_TRAFFIC_TARGET, r[i].node, 0u, 0.0, r[i].tx_m, r[i].ty_m, moved});
        }
    }
    paths_t P;
    P.k_max = (size_t)ceil(cfg->horizon_s / cfg->dt_s) + 1u;
    size_t doubles = 2u * m * P.k_max + 2u * m;
    size_t sizes = 2u * m;
    void *mem = malloc(doubles * sizeof(double) + sizes * sizeof(size_t) + (m + m * m) * sizeof(bool));
    if (mem == NULL) {
        return TSC_TRAFFIC_ENOMEM;
    }
    P.x = mem;
    P.y = P.x + m * P.k_max;
    P.vx = P.y + m * P.k_max;
    P.vy = P.vx + m;
    P.arrive = (size_t *)(void *)(P.vy + m);
    P.delay = P.arrive + m;
    P.via = (bool *)(void *)(P.delay + m);
    P.skip = P.via + m;
    memset(P.delay, 0, m * sizeof P.delay[0]);
    memset(P.via, 0, (m + m * m) * sizeof P.via[0]);
    for (size_t i = 0; i < m; i++) {
        P.arrive[i] = 0u;
        if (r[i].moves) {
            repath(cfg, r, plans, &P, i);
        }
    }
    repair(cfg, r, plans, &P, m, iv, iv_cap, n_iv);
    for (size_t i = 0; i < m; i++) {
        if (r[i].moves) {
            plans[i].delay_s = (double)P.delay[i] * cfg->dt_s;
            plans[i].via = P.via[i];
            plans[i].vx_m = P.vx[i];
            plans[i].vy_m = P.vy[i];
            plans[i].arrival_s = (double)done_step(&P, r, i) * cfg->dt_s;
        }
    }
    free(mem);
    return TSC_TRAFFIC_OK;
}

const char *tsc_traffic_kind_name(tsc_traffic_kind_t kind)
{
    static const char *const names[] = {"target", "delay", "detour", "unresolved"};
    return (unsigned)kind < sizeof names / sizeof names[0] ? names[kind] : "?";
}
