/* Peer-avoidance safety filter (see tsc_safety.h for the contract). */
#include "core/tsc_safety.h"

#include <math.h>

#include "core/tsc_proj2.h"

#define EPS 1e-6f
#define SHARE_RECIPROCAL 0.5f   /* of the change a pair's closing rate needs, each takes half */
#define HALF_ACCEL (0.5f * TSC_SAFETY_ACCEL_MAX_M_S2)
#define COS2_TIE_CONE 0.25f             /* cos^2(TSC_SAFETY_TIE_CONE_RAD) */
#define INV_1M_COS2_TIE_CONE 1.3333333f /* 1 / (1 - cos^2) */
#define SIN2_DEAD_AHEAD 0.0076f         /* sin^2(5 degrees): closer to dead ahead, keep right */
/* Yielding: the speed falls by this many times the breached fraction of the command, so
 * the yielding robot drops below the other's pace and falls behind it. */
#define TSC_SAFETY_YIELD_GAIN 3.0f
/* ... but to no less than this fraction of its speed: a robot stopped for a peer that
 * circles it would wait for ever. */
#define TSC_SAFETY_YIELD_MAX 0.9f
/* A yielding robot that wants to turn across a peer beside it drops to this fraction of the
 * peer's speed along its own heading, to fall behind it and turn across its wake. */
#define YIELD_BEHIND 0.5f
/* A projection slower than this fraction of the nominal speed counts as stuck. */
#define STUCK_FRACTION 0.2f
/* Giving way: backing off at up to this fraction of the nominal speed. */
#define GIVE_WAY_FRACTION 0.5f

static bool finite_all(const float *v, size_t n)
{
    for (size_t i = 0u; i < n; i++) {
        if (!tsc_finite_f(v[i])) {
            return false;
        }
    }
    return true;
}

int tsc_safety_validate(const tsc_safety_params_t *prm)
{
    const float v[] = {prm->radius_m, prm->margin_m, prm->min_separation_m, prm->lookahead_m,
                       prm->gamma_1_s, prm->omega_max_rad_s};
    if (!finite_all(v, sizeof v / sizeof v[0]) || prm->radius_m < TSC_SAFETY_RADIUS_MIN_M ||
        prm->radius_m > TSC_SAFETY_RADIUS_MAX_M || prm->margin_m < 0.0f ||
        prm->margin_m > TSC_SAFETY_MARGIN_MAX_M || prm->min_separation_m < 0.0f ||
        prm->min_separation_m > TSC_SAFETY_SEPARATION_MAX_M || prm->lookahead_m <= 0.0f ||
        prm->gamma_1_s <= 0.0f || prm->omega_max_rad_s <= 0.0f) {
        return TSC_SAFETY_EINVAL;
    }
    return TSC_SAFETY_OK;
}

float tsc_safety_separation_m(const tsc_safety_params_t *prm, float peer_radius_m)
{
    return prm->min_separation_m > 0.0f ? prm->min_separation_m
                                        : prm->radius_m + peer_radius_m + prm->margin_m;
}

/* Stuck: the projection of (y01, y02) all but stands still. Slide along the boundary of the
 * nearest binding peer (hp[near]) instead, keeping it on the left (the right-hand rule), or
 * on the right if that does not move: a deterministic way round a peer, which a robot can
 * always take while one side is free. Leaves (y1, y2) as they are when neither moves. */
static bool escape(const tsc_proj2_half_plane_t *hp, size_t k, const tsc_proj2_box_t *box, size_t near, float speed,
                   float *y1, float *y2)
{
    const float n1 = hp[near].n1, n2 = hp[near].n2;
    const float scale = speed / sqrtf(n1 * n1 + n2 * n2);
    const float side[2] = {1.0f, -1.0f};
    for (unsigned i = 0u; i < 2u; i++) {
        float e1, e2;
        const float t1 = -n2 * scale * side[i], t2 = n1 * scale * side[i]; /* the boundary's direction */
        if (tsc_proj2_project(hp, k, box, t1, t2, &e1, &e2) != TSC_PROJ2_OK) {
            return false;
        }
        if (e1 * e1 + e2 * e2 >= STUCK_FRACTION * STUCK_FRACTION * speed * speed) {
            *y1 = e1;
            *y2 = e2;
            return true;
        }
    }
    return true;
}

static void stop(tsc_safety_out_t *out, float v_nom, float omega_nom)
{
    out->v_m_s = 0.0f;
    out->omega_rad_s = 0.0f;
    out->active = v_nom != 0.0f || omega_nom != 0.0f;
}

/* The tie-breaks for a peer whose constraint the nominal command y0 breaks (by breach,
 * approaching at approach, both times |D|; (r1v, r2v): the peer's velocity in body
 * coordinates). Right-hand rule: when the nominal motion relative to the peer's heads
 * straight at it (a collision course no projection would turn off), turn the approach to the
 * right, along (-n2, n1): the direction -D to the peer, rotated by -90 degrees. A peer
 * crossing ahead makes the relative motion pass behind it, and the projection slides that
 * way by itself. Priority: slow down for a moving peer with a lower node id. */
/* What the tie-breaks gather over the peers. */
typedef struct {
    float bias1, bias2;     /* the right-hand rule's change to the nominal command */
    float breach2, d2;      /* the largest breach^2 / |D|^2 among peers with priority */
    float behind;           /* the strongest drop-behind yield */
    float inv_y01;          /* 1 / nominal speed (0 if it is 0) */
} ties_t;

static void tie_break(const tsc_safety_params_t *prm, const tsc_safety_peer_t *q, float n1, float n2, float r1v,
                      float r2v, float d2, float approach, float breach, float y01, float y02, ties_t *t)
{
    const float r1 = y01 - r1v, r2 = y02 - r2v;
    const float closing = -(n1 * r1 + n2 * r2), cone_den = d2 * (r1 * r1 + r2 * r2);
    /* a peer beside us (more than 45 degrees off our heading) that drives our way (within 60
     * degrees of it) is left to the priority rule: both robots break each other's
     * constraint, and their choices of side would not agree, each seeing the other's lag */
    const bool abreast = n2 * n2 > n1 * n1 && r1v > 0.0f && 4.0f * r1v * r1v > r1v * r1v + r2v * r2v;
    if (!abreast && closing > 0.0f && closing * closing > COS2_TIE_CONE * cone_den) {
        /* the side the relative motion already passes the peer on (r left of the line of
         * sight -D: pass on its left), and the right-hand rule when it heads dead at it;
         * weight (cos^2 - cos^2 cone) / (1 - cos^2 cone) times the approach speed */
        const float across = n2 * r1 - n1 * r2; /* (-D) x r */
        const float side = across * across > SIN2_DEAD_AHEAD * cone_den && across > 0.0f ? -1.0f : 1.0f;
        const float w = side * INV_1M_COS2_TIE_CONE * approach * (closing * closing - COS2_TIE_CONE * cone_den) /
                        (cone_den * d2);
        t->bias1 -= w * n2;
        t->bias2 += w * n1;
    }
    if (q->moving && q->node < prm->node_id) {
        const float b2 = breach * breach;
        if (b2 * t->d2 > t->breach2 * d2) {
            t->breach2 = b2;
            t->d2 = d2;
        }
        if (n2 * y02 < 0.0f && r1v > 0.0f) {
            /* turning towards a peer that drives our way: drop behind it */
            const float behind = 1.0f - YIELD_BEHIND * r1v * t->inv_y01;
            t->behind = behind > t->behind ? behind : t->behind;
        }
    }
}

int tsc_safety_filter(const tsc_safety_params_t *prm, const tsc_safety_in_t *in, const tsc_safety_peer_t *peers,
                      size_t n, tsc_safety_out_t *out)
{
    const float v_nom_m_s = in->v_nom_m_s, omega_nom_rad_s = in->omega_nom_rad_s;
    out->binding = 0u;
    out->giving_way = false;
    out->nearest_node = 0u;
    out->nearest_h_m = INFINITY;
    out->v_m_s = v_nom_m_s;
    out->omega_rad_s = omega_nom_rad_s;
    out->active = false;
    if (!tsc_finite_f(v_nom_m_s) || !tsc_finite_f(omega_nom_rad_s) || v_nom_m_s < 0.0f ||
        !tsc_finite_f(in->v_m_s) || !tsc_finite_f(in->omega_rad_s)) {
        stop(out, v_nom_m_s, omega_nom_rad_s);
        return TSC_SAFETY_EINVAL;
    }
    if (!prm->enabled) {
        return TSC_SAFETY_OK;
    }
    const float l = prm->lookahead_m, c = in->cos_theta, s = in->sin_theta;
    const tsc_proj2_box_t box = {0.0f, v_nom_m_s, l * prm->omega_max_rad_s};
    const float v_back = GIVE_WAY_FRACTION * v_nom_m_s;
    float y01 = v_nom_m_s;
    float y02 = tsc_clamp_f(l * omega_nom_rad_s, -box.y2_max, box.y2_max);
    const float yc1 = in->v_m_s, yc2 = l * in->omega_rad_s; /* the current motion, body frame */
    const float px = in->pose.x_m + l * c, py = in->pose.y_m + l * s;
    const float gamma = prm->gamma_1_s;
    const bool fixed = prm->min_separation_m > 0.0f;
    const float sep0 = (fixed ? prm->min_separation_m : prm->radius_m + prm->margin_m) + 2.0f * l;
    tsc_proj2_half_plane_t hp[TSC_SAFETY_PEERS_MAX];
    size_t k = 0u;
    ties_t ties = {0.0f, 0.0f, 0.0f, 1.0f, 0.0f, y01 > 0.0f ? 1.0f / y01 : 0.0f};
    float nearest_h2 = INFINITY;
    bool inside = false;
    n = n < TSC_SAFETY_PEERS_MAX ? n : TSC_SAFETY_PEERS_MAX;
    const float fresh_s = (float)in->fresh_us * 1e-6f;
    const float radius_w = fixed ? 0.0f : 1.0f;
    const float half_gamma = 0.5f * gamma;
    size_t nearest = TSC_SAFETY_PEERS_MAX, near_binding = 0u, give_way = TSC_SAFETY_PEERS_MAX;
    float nearest_sep = 0.0f, near_binding_h2 = INFINITY, give_way_h2 = INFINITY;
    for (size_t i = 0u; i < n; i++) {
        const tsc_safety_peer_t *q = &peers[i];
        /* The peer now (see tsc_safety_peer_t): 32-bit ages wrap correctly. A peer that does
         * not share is taken as standing, its motion being in the growth. */
        const uint32_t age_us = in->now_us - q->t_us;
        const bool shares = age_us <= in->fresh_us;
        float ahead = fresh_s, grow, qvx = 0.0f, qvy = 0.0f;
        if (shares) {
            ahead = (float)age_us * 1e-6f;
            grow = HALF_ACCEL * ahead * ahead;
            qvx = q->vx_m_s;
            qvy = q->vy_m_s;
        } else {
            const float silent = (float)(age_us - in->fresh_us) * 1e-6f;
            grow = HALF_ACCEL * ahead * ahead + tsc_min_f(q->speed_m_s * silent, q->silent_reach_m);
        }
        const float sep = sep0 + radius_w * q->radius_m + grow;
        const float dx = px - (q->x_m + q->vx_m_s * ahead), dy = py - (q->y_m + q->vy_m_s * ahead);
        const float d2 = dx * dx + dy * dy;
        const float h2 = d2 - sep * sep;
        if (h2 < nearest_h2) {
            nearest_h2 = h2;
            nearest_sep = sep;
            nearest = i;
        }
        const float n1 = dx * c + dy * s, n2 = dy * c - dx * s; /* D in body coordinates */
        /* Our share of dh/dt >= -gamma h, dh/dt = 2 D . (dp/dt - dp_j/dt). With a peer that
         * runs this filter, each takes half (s = 1/2) of the change the pair's current rate
         * needs (reciprocal, as with velocity obstacles):
         * D . y >= D . y_now + s (D . v_j - D . y_now - gamma h / 2). We take it all (s = 1,
         * the peer standing) for one that does not: D . y >= -gamma h / 2. Outside the
         * separation, never more than to stop closing in (standing still satisfies it);
         * inside it (h < 0, after a disturbance) our share of moving apart at -gamma h / 2,
         * backing off if need be, so that the pair returns to h = 0 instead of drifting. */
        const float gh = half_gamma * h2;
        const float now = n1 * yc1 + n2 * yc2; /* D . y_now */
        const float share = shares ? SHARE_RECIPROCAL : 1.0f;
        float b = now + share * (dx * qvx + dy * qvy - now - gh);
        const float cap = h2 < 0.0f ? -share * gh : 0.0f;
        b = b < cap ? b : cap;
        inside = inside || h2 < 0.0f;
        if (b <= n1 * (n1 < 0.0f ? box.v_max : -v_back) - fabsf(n2) * box.y2_max) {
            continue; /* every command in the box (or backing off) keeps it */
        }
        const float approach = -(n1 * y01 + n2 * y02); /* nominal speed into the peer, times |D| */
        const float breach = b + approach;              /* b - D . y0 */
        if (breach > 0.0f && h2 < near_binding_h2) {
            near_binding_h2 = h2;
            near_binding = k;
        }
        if (breach > 0.0f && q->en_route && q->node < prm->node_id && h2 < give_way_h2) {
            give_way_h2 = h2;
            give_way = k;
        }
        hp[k++] = (tsc_proj2_half_plane_t){n1, n2, b};
        if (breach > 0.0f) {
            out->binding++;
            if (approach > 0.0f) {
                tie_break(prm, q, n1, n2, qvx * c + qvy * s, qvy * c - qvx * s, d2, approach, breach, y01, y02,
                          &ties);
            }
        }
    }
    if (nearest != TSC_SAFETY_PEERS_MAX) {
        out->nearest_node = peers[nearest].node;
        out->nearest_h_m = sqrtf(nearest_h2 + nearest_sep * nearest_sep) - nearest_sep;
    }
    if (out->binding == 0u) {
        return TSC_SAFETY_OK;
    }
    const float speed = sqrtf(y01 * y01 + y02 * y02);
    /* yield: the speed falls by TSC_SAFETY_YIELD_GAIN times the largest breached fraction of
     * the command (breach / (|D| |y0|)), or to behind a peer beside us */
    float yield = ties.breach2 > 0.0f && speed > EPS
                      ? TSC_SAFETY_YIELD_GAIN * sqrtf(ties.breach2 / ties.d2) / speed : 0.0f;
    yield = ties.behind > yield ? ties.behind : yield;
    y01 = y01 * (1.0f - tsc_clamp_f(yield, 0.0f, TSC_SAFETY_YIELD_MAX)) + ties.bias1;
    y02 += ties.bias2;
    float y1, y2;
    const tsc_proj2_box_t run = {inside ? -v_back : 0.0f, box.v_max, box.y2_max};
    bool ok = tsc_proj2_project(hp, k, &run, y01, y02, &y1, &y2) == TSC_PROJ2_OK;
    if (!ok && inside) {
        /* moving apart from every peer at once is impossible: just stop closing in */
        for (size_t j = 0u; j < k; j++) {
            hp[j].b = hp[j].b < 0.0f ? hp[j].b : 0.0f;
        }
        ok = tsc_proj2_project(hp, k, &run, y01, y02, &y1, &y2) == TSC_PROJ2_OK;
    }
    const bool stuck = y1 * y1 + y2 * y2 < STUCK_FRACTION * STUCK_FRACTION * speed * speed;
    if (ok && stuck && give_way != TSC_SAFETY_PEERS_MAX) {
        /* held by a peer with priority that wants to get on: back off, straight away from it */
        const tsc_proj2_half_plane_t *g = &hp[give_way];
        const float scale = v_back / sqrtf(g->n1 * g->n1 + g->n2 * g->n2);
        const tsc_proj2_box_t back = {-v_back, box.v_max, box.y2_max};
        ok = tsc_proj2_project(hp, k, &back, g->n1 * scale, g->n2 * scale, &y1, &y2) == TSC_PROJ2_OK;
        out->giving_way = true;
    } else if (ok && stuck && yield == 0.0f) {
        ok = escape(hp, k, &run, near_binding, speed, &y1, &y2);
    }
    if (!ok) {
        stop(out, v_nom_m_s, omega_nom_rad_s);
        return TSC_SAFETY_ESOLVE;
    }
    out->v_m_s = tsc_clamp_f(y1, -v_back, box.v_max);
    /* clamped again after the division: (l omega_max) / l can round one ulp above omega_max */
    out->omega_rad_s = tsc_clamp_f(y2 / l, -prm->omega_max_rad_s, prm->omega_max_rad_s);
    out->active = fabsf(out->v_m_s - v_nom_m_s) > EPS || fabsf(out->omega_rad_s - omega_nom_rad_s) > EPS;
    if (!out->active) { /* the projection's rounding is no change: the command passes as it was */
        out->v_m_s = v_nom_m_s;
        out->omega_rad_s = omega_nom_rad_s;
    }
    return TSC_SAFETY_OK;
}
