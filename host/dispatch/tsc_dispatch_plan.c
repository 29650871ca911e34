/* The dispatcher core, Steps 1-3: when to plan, what a finished job does (see tsc_dispatch.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dispatch/tsc_dispatch_internal.h"

#define PAPER_ITER_CAP (TSC_DISPATCH_LINK_WP_MAX - 2u) /* room for a via point before the last */
#define PI 3.14159265358979323846
/* A Kobuki's turning authority: min(pi, 2 (0.7 - v) / 0.23), its wheel limit and wheelbase. */
#define KOBUKI_WHEEL_MAX_M_S 0.7
#define KOBUKI_WHEELBASE_M 0.23
#define KOBUKI_BRAKE_M_S2 0.25 /* the node's braking ramp: how long a silent robot may coast */

static double plan_cost(const tsc_dispatch_t *d)
{
    uint8_t nodes[TSC_DISPATCH_NODES];
    double px[TSC_DISPATCH_NODES], py[TSC_DISPATCH_NODES];
    size_t m = 0u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        if (r->member && r->have_target) {
            nodes[m] = (uint8_t)i;
            px[m] = r->target_x_m;
            py[m] = r->target_y_m;
            m++;
        }
    }
    return m > 0u ? tsc_dispatch_cost_at(d, nodes, m, px, py, NULL) : (double)NAN;
}

void tsc_dispatch_sample_H(tsc_dispatch_t *d, uint64_t now_us)
{
    uint8_t nodes[TSC_DISPATCH_NODES];
    size_t m = tsc_dispatch_collect(d, true, nodes);
    if (m == 0u || !d->have_plan_H) {
        return;
    }
    tsc_dispatch_h_sample_t s = {now_us - d->t0_us, tsc_dispatch_cost_measured(d, nodes, m, NULL), d->H_planned_s};
    if (tsc_dispatch_grow((void **)&d->H, &d->cap_H, d->n_H + 1u, sizeof s) == 0) {
        d->H[d->n_H++] = s;
    }
    d->h_due_us = now_us + tsc_dispatch_ms_us(d->cfg.h_period_ms);
}

/* ---- plans ---------------------------------------------------------------------------- */

void tsc_dispatch_request_plan(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out, const char *why)
{
    d->generation++;
    if (d->planned_once && !d->need_plan && !d->stopping) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_REPLAN, 0u, "re-plan: %s", why);
    }
    d->need_plan = true;
}

void tsc_dispatch_leave_plan(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out, const char *why)
{
    tsc_dispatch_link_cancel(&r->link);
    r->held = false;
    if (r->member) {
        r->member = false;
        r->adopted = false;
        r->st_current = false;
        tsc_dispatch_request_plan(d, now_us, out, why);
    }
}

static uint16_t next_epoch(const tsc_dispatch_t *d)
{
    uint16_t e = d->have_epoch ? (uint16_t)(d->epoch + 1u) : 1u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        uint16_t past = (uint16_t)(r->reported_epoch + 1u);
        if (r->known && r->have_heartbeat && (int16_t)(uint16_t)(past - e) > 0) {
            e = past; /* 16-bit serial arithmetic, as the robots compare epochs */
        }
    }
    return e;
}

static double dist(double ax, double ay, double bx, double by)
{
    return hypot(ax - bx, ay - by);
}

/* Step 2's bound: every robot reaches its waypoint within delta_k = eta rho / lambda (eq. 22,
 * the fixed-time bound on its heading) plus rho / lambda at constant speed; the slowest
 * robot's, plus TSC_DISPATCH_STEP_SLACK_MS for the telemetry that reports the arrival. */
static uint64_t step_wait_us(const tsc_dispatch_t *d)
{
    double wait_s = 0.0;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        if (r->member && r->have_target) {
            double leg_s = dist(r->target_x_m, r->target_y_m, r->x_m, r->y_m) / r->speed_m_s;
            double bound_s = leg_s + d->cfg.eta * leg_s;
            wait_s = bound_s > wait_s ? bound_s : wait_s;
        }
    }
    return (uint64_t)(wait_s * 1e6) + tsc_dispatch_ms_us(TSC_DISPATCH_STEP_SLACK_MS);
}

/* Arrived: every waypoint acknowledged, a status of this epoch past the last one or holding
 * at it, and a pose heard since that status, so that the measured pose is where it stopped
 * (not one sent on the way in, which arrives first by up to a pose period). */
static bool arrived(const tsc_dispatch_robot_t *r)
{
    const tsc_dispatch_link_t *l = &r->link;
    if (r->held || !tsc_dispatch_link_all_acked(l) || !r->st_current || r->pose_us < r->status_us) {
        return false;
    }
    uint8_t last = l->wp[l->n_wp - 1u].seq;
    return r->st_seq > last || (r->st_seq == last && r->st_state == TSC_WIRE_STATE_HOLD);
}

static size_t members_arrived(const tsc_dispatch_t *d, size_t *members)
{
    size_t n = 0u, ok = 0u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        if (d->robots[i].member) {
            n++;
            ok += arrived(&d->robots[i]) ? 1u : 0u;
        }
    }
    *members = n;
    return ok;
}

/* ---- traffic -------------------------------------------------------------------------- */

static bool kobuki(const tsc_dispatch_t *d, const tsc_dispatch_robot_t *r)
{
    int profile = d->cfg.profile >= 0 ? d->cfg.profile : (int)r->profile;
    return profile == (int)TSC_WIRE_PROFILE_KOBUKI;
}

static double omega_max_rad_s(const tsc_dispatch_t *d, const tsc_dispatch_robot_t *r)
{
    if (!kobuki(d, r)) {
        return d->cfg.omega_max_rad_s;
    }
    double w = 2.0 * (KOBUKI_WHEEL_MAX_M_S - r->speed_m_s) / KOBUKI_WHEELBASE_M;
    return w < PI ? (w > 0.01 ? w : 0.01) : PI;
}

/* How far a silent robot may have gone: at its speed until its watchdog stopped it, then its
 * braking distance (the same bound the robots use, firmware/core/tsc_peers.h). */
static double silent_reach_m(const tsc_dispatch_t *d, const tsc_dispatch_robot_t *r, uint64_t now_us)
{
    double v = r->speed_m_s > 0.0 ? r->speed_m_s : r->reported_speed_m_s;
    double moving_s = (double)d->cfg.watchdog_ms / 1000.0 + (kobuki(d, r) ? v / KOBUKI_BRAKE_M_S2 : 0.0);
    double silent_s = tsc_dispatch_us_s(now_us - r->pose_us);
    return v * (silent_s < moving_s ? silent_s : moving_s);
}

static void traffic_config(const tsc_dispatch_t *d, tsc_traffic_config_t *c)
{
    tsc_traffic_config_default(c);
    c->margin_m = d->cfg.margin_m;
    c->separation_m = d->cfg.separation_m > 0.0 ? d->cfg.separation_m : 0.0;
}

/* The planner's view: the job's robots going to (tx, ty), then every other robot with a pose
 * where it stands (out of the plan, stopped, lost). Returns the count. */
static size_t traffic_view(const tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_job_t *job, const double *tx,
                           const double *ty, tsc_traffic_robot_t *v)
{
    size_t n = 0u;
    for (size_t i = 0; i < job->m; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[job->node[i]];
        v[n++] = (tsc_traffic_robot_t){r->node, true, kobuki(d, r), r->x_m, r->y_m, r->theta_rad, r->speed_m_s,
                                       omega_max_rad_s(d, r), r->radius_m, 0.0, tx[i], ty[i]};
    }
    for (unsigned k = TSC_NODE_ID_MIN; k < TSC_DISPATCH_NODES; k++) {
        const tsc_dispatch_robot_t *r = &d->robots[k];
        bool in_job = false;
        for (size_t i = 0; i < job->m && !in_job; i++) {
            in_job = job->node[i] == k;
        }
        if (r->known && r->have_pose && !r->gone && !in_job) {
            double grow = r->role == TSC_DISPATCH_ROBOT_LOST ? silent_reach_m(d, r, now_us) : 0.0;
            v[n++] = (tsc_traffic_robot_t){r->node, false, kobuki(d, r), r->x_m, r->y_m, r->theta_rad, 0.0, 0.0,
                                           r->radius_m, grow, r->x_m, r->y_m};
        }
    }
    return n;
}

/* What the planner changed, one event per change: a moved target, a detour, a conflict left
 * to the filters, and per robot the whole hold of its start (the planner lengthens it in
 * steps, against one robot at a time). */
static void traffic_events(tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_job_t *job, const tsc_traffic_plan_t *plans,
                           const tsc_traffic_intervention_t *iv, size_t n_iv, tsc_dispatch_out_t *out)
{
    for (size_t k = 0; k < n_iv; k++) {
        const tsc_traffic_intervention_t *e = &iv[k];
        tsc_dispatch_robot_t *r = &d->robots[e->node];
        if (e->kind == TSC_TRAFFIC_TARGET) {
            r->targets_moved++;
            tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_TRAFFIC, e->node,
                          "robot %u: target moved %.3f m to (%.3f, %.3f), clear of the other robots", e->node, e->value,
                          e->x_m, e->y_m);
        } else if (e->kind == TSC_TRAFFIC_DETOUR) {
            r->detours++;
            tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_TRAFFIC, e->node,
                          "robot %u: detour through (%.3f, %.3f) around robot %u (their paths would meet %.1f s from now)",
                          e->node, e->x_m, e->y_m, e->other, e->t_s);
        } else if (e->kind == TSC_TRAFFIC_UNRESOLVED) {
            tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_TRAFFIC, e->node,
                          "robots %u and %u: predicted to meet %.1f s from now at (%.3f, %.3f); left to their filters",
                          e->node, e->other, e->t_s, e->x_m, e->y_m);
        } else {
            continue;
        }
        d->interventions[e->kind]++;
    }
    for (size_t i = 0; i < job->m; i++) {
        if (plans[i].delay_s <= 0.0) {
            continue;
        }
        tsc_dispatch_robot_t *r = &d->robots[job->node[i]];
        char others[64] = "";
        size_t used = 0u;
        bool named[TSC_DISPATCH_NODES] = {false};
        for (size_t k = 0; k < n_iv; k++) {
            uint8_t o = iv[k].other;
            if (iv[k].kind == TSC_TRAFFIC_DELAY && iv[k].node == r->node && !named[o] && used + 6u < sizeof others) {
                named[o] = true;
                used += (size_t)snprintf(others + used, sizeof others - used, "%s%u", used > 0u ? ", " : "", o);
            }
        }
        r->delays++;
        r->delay_s += plans[i].delay_s;
        d->interventions[TSC_TRAFFIC_DELAY]++;
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_TRAFFIC, r->node,
                      "robot %u: start held %.1f s, so that its path does not meet robot(s) %s", r->node,
                      plans[i].delay_s, others);
    }
}

/* Separated targets, start delays and via points for the job's robots going to (tx, ty).
 * Separation 0 (the paper's behaviour): the targets as they are. */
static void plan_traffic(tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_job_t *job, const double *tx,
                         const double *ty, tsc_traffic_plan_t *plans, tsc_dispatch_out_t *out)
{
    for (size_t i = 0; i < job->m; i++) {
        plans[i] = (tsc_traffic_plan_t){tx[i], ty[i], 0.0, false, 0.0, 0.0, 0.0};
    }
    if (d->cfg.separation_m == 0.0) {
        return;
    }
    tsc_traffic_config_t c;
    traffic_config(d, &c);
    tsc_traffic_robot_t view[TSC_DISPATCH_NODES];
    tsc_traffic_plan_t all[TSC_DISPATCH_NODES];
    tsc_traffic_intervention_t iv[TSC_DISPATCH_NODES];
    size_t n_iv = 0u;
    size_t n = traffic_view(d, now_us, job, tx, ty, view);
    int rc = tsc_traffic_plan(&c, view, n, all, iv, TSC_DISPATCH_NODES, &n_iv);
    if (rc != TSC_TRAFFIC_OK) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ERROR, 0u, "traffic planning failed (%d): targets sent unchanged", rc);
        return;
    }
    memcpy(plans, all, job->m * sizeof plans[0]);
    traffic_events(d, now_us, job, plans, iv, n_iv < TSC_DISPATCH_NODES ? n_iv : TSC_DISPATCH_NODES, out);
}

/* The verify optimum, with its targets separated as a plan's would be (so that a target
 * moved apart is not taken for an optimum that moved). */
static void separate_targets(const tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_job_t *job, double *tx, double *ty)
{
    if (d->cfg.separation_m == 0.0) {
        return;
    }
    tsc_traffic_config_t c;
    traffic_config(d, &c);
    tsc_traffic_robot_t view[TSC_DISPATCH_NODES];
    size_t n = traffic_view(d, now_us, job, tx, ty, view);
    if (tsc_traffic_separate(&c, view, n) >= 0) {
        for (size_t i = 0; i < job->m; i++) {
            tx[i] = view[i].tx_m;
            ty[i] = view[i].ty_m;
        }
    }
}

static void push_plan(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, const tsc_traffic_plan_t *p, bool final, uint64_t now_us,
                      tsc_dispatch_out_t *out)
{
    r->held = false;
    if ((p->via && tsc_dispatch_link_push(&r->link, false, p->vx_m, p->vy_m) < 0) ||
        tsc_dispatch_link_push(&r->link, final, p->tx_m, p->ty_m) < 0) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ERROR, r->node, "robot %u: no seq left in epoch %u", r->node, d->epoch);
        return;
    }
    tsc_dispatch_poll_link(d, r, now_us, out);
}

/* Held starts whose time has come. */
static void release_held(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        tsc_dispatch_robot_t *r = &d->robots[i];
        if (r->held && r->member && now_us >= r->release_us) {
            push_plan(d, r, &r->held_plan, r->held_final, now_us, out);
        }
    }
}

static void push_all(tsc_dispatch_t *d, const tsc_dispatch_job_t *job, const tsc_traffic_plan_t *plans, bool final,
                     uint64_t now_us, tsc_dispatch_out_t *out)
{
    double hold_s = 0.0;
    for (size_t i = 0; i < job->m; i++) {
        tsc_dispatch_robot_t *r = &d->robots[job->node[i]];
        r->have_target = true;
        r->target_x_m = plans[i].tx_m;
        r->target_y_m = plans[i].ty_m;
        if (plans[i].delay_s > 0.0) {
            /* Held where it stands (a waypoint there, not final, so the plan can go on in
             * this epoch): in a re-plan it may still be driving its previous epoch's plan. */
            r->held = true;
            r->release_us = now_us + (uint64_t)(plans[i].delay_s * 1e6);
            r->held_plan = plans[i];
            r->held_final = final;
            hold_s = plans[i].delay_s > hold_s ? plans[i].delay_s : hold_s;
            if (tsc_dispatch_link_push(&r->link, false, r->x_m, r->y_m) >= 0) {
                tsc_dispatch_poll_link(d, r, now_us, out);
            }
        } else {
            push_plan(d, r, &plans[i], final, now_us, out);
        }
    }
    d->final_sent = final;
    d->H_planned_s = plan_cost(d);
    d->have_plan_H = true;
    d->step_deadline_us = now_us + step_wait_us(d) + (uint64_t)(hold_s * 1e6);
    d->step_late_reported = false;
}

/* Step 2 in paper mode ends when every robot reports its arrival; the bound only names the
 * robots that are late, once. No clock decides where the iteration goes: a deadline would
 * iterate from poses taken on the way, which depend on how fast the host ran. */
static void report_late(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    char late[96] = "";
    size_t at = 0u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES && at + 5u < sizeof late; i++) {
        if (d->robots[i].member && !arrived(&d->robots[i])) {
            at += (size_t)snprintf(late + at, sizeof late - at, "%s%u", at > 0u ? ", " : "", i);
        }
    }
    d->step_late_reported = true;
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ITERATION, 0u,
                  "epoch %u iteration %u: robots %s not arrived within the Step 2 bound; waiting for them",
                  d->epoch, d->iteration, late);
}

static uint32_t paper_cap(const tsc_dispatch_t *d)
{
    return d->cfg.opt.max_iter < PAPER_ITER_CAP ? d->cfg.opt.max_iter : PAPER_ITER_CAP;
}

/* Remembers the iterate with the lowest planned H of this epoch; returns true when the last
 * TSC_DISPATCH_STALL_ITERS iterates did not improve on it. */
static bool stalled(tsc_dispatch_t *d, const tsc_dispatch_job_t *job, const double *tx, const double *ty)
{
    double H = tsc_dispatch_cost_at(d, job->node, job->m, tx, ty, NULL);
    if (d->iteration == 1u || H < d->best_H_s * (1.0 - TSC_DISPATCH_STALL_GAIN)) {
        d->best_H_s = H;
        d->best_iteration = d->iteration;
        for (size_t i = 0; i < job->m; i++) {
            d->robots[job->node[i]].best_x_m = tx[i];
            d->robots[job->node[i]].best_y_m = ty[i];
        }
    }
    return d->iteration - d->best_iteration >= TSC_DISPATCH_STALL_ITERS;
}

/* A new epoch from a PLAN job (or a VERIFY job whose optimum moved). */
static void apply_plan(tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_job_t *job, tsc_dispatch_out_t *out)
{
    d->epoch = next_epoch(d);
    d->have_epoch = true;
    d->epochs++;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        d->robots[i].member = false;
        d->robots[i].held = false;
    }
    double tx[TSC_DISPATCH_NODES], ty[TSC_DISPATCH_NODES], moved = 0.0;
    for (size_t i = 0; i < job->m; i++) {
        tsc_dispatch_robot_t *r = &d->robots[job->node[i]];
        r->member = true;
        r->adopted = false;
        r->st_current = false;
        tsc_dispatch_link_new_epoch(&r->link, d->epoch);
        tx[i] = job->tx_m[i];
        ty[i] = job->ty_m[i];
        if (job->count[i] == 0u) { /* no clients: stay where it stands */
            tx[i] = job->px_m[i];
            ty[i] = job->py_m[i];
        }
        double mv = dist(tx[i], ty[i], job->px_m[i], job->py_m[i]);
        moved = mv > moved ? mv : moved;
    }
    bool final = d->cfg.mode == TSC_DISPATCH_MODE_DIRECT || moved < d->cfg.tolerance_m || paper_cap(d) <= 1u;
    d->iteration = 1u;
    (void)stalled(d, job, tx, ty);
    d->phase = TSC_DISPATCH_PHASE_MOVING;
    d->deployed = false;
    d->host_state = TSC_WIRE_HOST_STATE_DEPLOYING;
    d->planned_once = true;
    tsc_traffic_plan_t plans[TSC_DISPATCH_NODES];
    plan_traffic(d, now_us, job, tx, ty, plans, out);
    push_all(d, job, plans, final, now_us, out);
    tsc_dispatch_sample_H(d, now_us);
    char cert[96];
    tsc_dispatch_job_cert_note(job, cert, sizeof cert);
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_PLAN, 0u,
          "epoch %u: %zu robots, %s mode, %s method: H %.3f s now, %.3f s planned (mean arrival %.3f s)%s%s",
          d->epoch, job->m, tsc_dispatch_mode_name(d->cfg.mode), tsc_opt_method_name(job->cfg.method),
          job->H_start_s, d->H_planned_s, tsc_dispatch_mean_arrival_s(&d->clients, d->H_planned_s), cert,
          final && d->cfg.mode == TSC_DISPATCH_MODE_PAPER ? ", converged" : "");
}

static void deployed(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out, const char *note)
{
    d->phase = TSC_DISPATCH_PHASE_DEPLOYED;
    d->deployed = true;
    d->deployed_us = now_us;
    d->host_state = TSC_WIRE_HOST_STATE_DEPLOYED;
    double H = tsc_dispatch_H_measured(d);
    size_t members = 0u;
    (void)members_arrived(d, &members);
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_DEPLOYED,
          0u, "%zu robots deployed after %.2f s (epoch %u): H %.3f s measured, %.3f s planned, mean arrival %.3f s%s",
          members, tsc_dispatch_us_s(now_us - d->first_wp_us), d->epoch, H, d->H_planned_s,
          tsc_dispatch_mean_arrival_s(&d->clients, H), note);
    out->deployed = true;
}

static void apply_step(tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_job_t *job, tsc_dispatch_out_t *out)
{
    double tx[TSC_DISPATCH_NODES], ty[TSC_DISPATCH_NODES], moved = 0.0;
    for (size_t i = 0; i < job->m; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[job->node[i]];
        tx[i] = job->count[i] == 0u ? r->target_x_m : job->tx_m[i]; /* empty cell: keep the iterate */
        ty[i] = job->count[i] == 0u ? r->target_y_m : job->ty_m[i];
        double mv = dist(tx[i], ty[i], r->target_x_m, r->target_y_m);
        moved = mv > moved ? mv : moved;
    }
    d->iteration++;
    bool converged = moved < d->cfg.tolerance_m;
    bool stall = !converged && stalled(d, job, tx, ty);
    if (stall) { /* circling between assignments: settle on the best iterate seen */
        for (size_t i = 0; i < job->m; i++) {
            tx[i] = d->robots[job->node[i]].best_x_m;
            ty[i] = d->robots[job->node[i]].best_y_m;
        }
    }
    bool final = converged || stall || d->iteration >= paper_cap(d);
    tsc_traffic_plan_t plans[TSC_DISPATCH_NODES];
    plan_traffic(d, now_us, job, tx, ty, plans, out);
    push_all(d, job, plans, final, now_us, out);
    char why[64] = "";
    if (converged) {
        snprintf(why, sizeof why, " (converged: final)");
    } else if (stall) {
        snprintf(why, sizeof why, " (no better than iteration %u for %u: final at it)", d->best_iteration,
                 TSC_DISPATCH_STALL_ITERS);
    } else if (final) {
        snprintf(why, sizeof why, " (iteration cap: final)");
    }
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ITERATION, 0u, "epoch %u iteration %u: moved %.3f m, H %.3f s planned%s",
                  d->epoch, d->iteration, moved, d->H_planned_s, why);
}

static void apply_verify(tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_job_t *job, tsc_dispatch_out_t *out)
{
    double tx[TSC_DISPATCH_NODES], ty[TSC_DISPATCH_NODES], moved = 0.0;
    for (size_t i = 0; i < job->m; i++) {
        tx[i] = job->count[i] == 0u ? job->px_m[i] : job->tx_m[i];
        ty[i] = job->count[i] == 0u ? job->py_m[i] : job->ty_m[i];
    }
    separate_targets(d, now_us, job, tx, ty);
    for (size_t i = 0; i < job->m; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[job->node[i]];
        double mv = dist(tx[i], ty[i], r->target_x_m, r->target_y_m);
        moved = mv > moved ? mv : moved;
    }
    if (moved < d->cfg.tolerance_m) {
        deployed(d, now_us, out, "");
        return;
    }
    if (d->replans >= d->cfg.max_replans) {
        char note[96];
        snprintf(note, sizeof note, " (the optimum still moves %.3f m after %u re-plans)", moved, d->replans);
        deployed(d, now_us, out, note);
        return;
    }
    d->replans++;
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_REPLAN, 0u, "re-plan: the optimum from the measured poses moved %.3f m",
          moved);
    apply_plan(d, now_us, job, out);
}

/* Paper mode, Step 3: a robot that stopped within its arrival radius (plus the Kobuki's
 * coasting, TSC_DISPATCH_AT_TARGET_SLACK_M) of its iterate counts as at the iterate, the paper's
 * P(t_k+1) = P^k+1; one that stopped elsewhere (held up by a peer, say) iterates from where
 * it stands. Measured poses within the arrival radius differ from the iterates by where the
 * regulator's last tick fell, and the mean update is chaotic on its plateaus: from such
 * mm-scale differences alone the iteration ended anywhere between the paper's 576.7 s and
 * 632 s on the Fig. 4 scenario (host/dispatch/README.md). */
static bool at_target(const tsc_dispatch_t *d, const tsc_dispatch_robot_t *r)
{
    return r->have_target && arrived(r) &&
           dist(r->x_m, r->y_m, r->target_x_m, r->target_y_m) <= d->cfg.arrival_radius_m + TSC_DISPATCH_AT_TARGET_SLACK_M;
}

static void post_job(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_job_kind_t kind, tsc_dispatch_out_t *out)
{
    uint8_t nodes[TSC_DISPATCH_NODES];
    size_t m = 0u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        if (kind == TSC_DISPATCH_JOB_PLAN ? tsc_dispatch_usable(r) : r->member) {
            nodes[m++] = (uint8_t)i;
        }
    }
    tsc_dispatch_job_t *job = m > 0u ? tsc_dispatch_job_new(d->clients.n, m) : NULL;
    if (job == NULL) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ERROR, 0u, "out of memory for a plan");
        tsc_dispatch_finish(d, TSC_DISPATCH_EXIT_FAIL);
        return;
    }
    job->kind = kind;
    job->generation = d->generation;
    job->cfg = d->cfg.opt;
    (void)tsc_dispatch_job_seed(job, &d->cert, d->cfg.certify_s); /* out of memory: no warm start */
    if (d->cfg.mode == TSC_DISPATCH_MODE_PAPER) {
        job->cfg.max_iter = 1u; /* one iteration per waypoint */
    } else if (kind == TSC_DISPATCH_JOB_VERIFY && job->cfg.method == TSC_OPT_GLOBAL) {
        job->cfg.method = TSC_OPT_EXACT; /* at a global optimum the local descent stays put */
    }
    memcpy(job->cx_m, d->clients.x_m, d->clients.n * sizeof(double));
    memcpy(job->cy_m, d->clients.y_m, d->clients.n * sizeof(double));
    memcpy(job->cw, d->clients.w, d->clients.n * sizeof(double));
    for (size_t i = 0; i < m; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[nodes[i]];
        job->node[i] = nodes[i];
        job->px_m[i] = r->x_m;
        job->py_m[i] = r->y_m;
        job->speed_m_s[i] = r->speed_m_s;
        if (kind == TSC_DISPATCH_JOB_STEP && at_target(d, r)) { /* Step 3 from P(t_k+1) = P^k+1 */
            job->px_m[i] = r->target_x_m;
            job->py_m[i] = r->target_y_m;
        }
    }
    d->job_out = true;
    if (kind == TSC_DISPATCH_JOB_PLAN) {
        d->need_plan = false;
        d->replans = 0u;
    }
    out->job = job;
}

void tsc_dispatch_on_plan(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_job_t *job, tsc_dispatch_out_t *out)
{
    tsc_dispatch_out_begin(out);
    d->job_out = false;
    if (job->generation != d->generation || d->stopping || d->finished) {
        if (job->kind == TSC_DISPATCH_JOB_PLAN) {
            d->need_plan = true; /* the fleet or the clients changed meanwhile: plan again */
        }
    } else if (job->status != TSC_OPT_OK) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ERROR, 0u, "the optimizer refused the plan's input (%d)", job->status);
        tsc_dispatch_finish(d, TSC_DISPATCH_EXIT_FAIL);
    } else if (job->kind == TSC_DISPATCH_JOB_PLAN) {
        tsc_dispatch_job_keep(job, &d->cert);
        apply_plan(d, now_us, job, out);
    } else if (job->kind == TSC_DISPATCH_JOB_STEP) {
        apply_step(d, now_us, job, out);
    } else {
        tsc_dispatch_job_keep(job, &d->cert);
        apply_verify(d, now_us, job, out);
    }
    tsc_dispatch_job_free(job);
    tsc_dispatch_out_end(d, out);
}

size_t tsc_dispatch_count_role(const tsc_dispatch_t *d, tsc_dispatch_role_t role)
{
    size_t n = 0u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        n += (d->robots[i].known && d->robots[i].role == role) ? 1u : 0u;
    }
    return n;
}

static size_t count_usable(const tsc_dispatch_t *d)
{
    size_t n = 0u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        n += tsc_dispatch_usable(&d->robots[i]) ? 1u : 0u;
    }
    return n;
}

/* Steps 1-3: what to plan next. */
void tsc_dispatch_plan_tick(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    if (d->discovering || d->stopping || d->finished) {
        return;
    }
    release_held(d, now_us, out);
    if (d->job_out) {
        return;
    }
    size_t configuring = tsc_dispatch_count_role(d, TSC_DISPATCH_ROBOT_NEW) + tsc_dispatch_count_role(d, TSC_DISPATCH_ROBOT_CONFIGURING);
    size_t ready = count_usable(d);
    if (!d->planned_once) {
        if (configuring > 0u && now_us < d->config_deadline_us) {
            return; /* the first plan waits for every discovered robot */
        }
        if (ready == 0u) {
            tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ERROR, 0u,
                  "no robot is usable: %zu refused their configuration, %zu are latched in ESTOP "
                  "(--clear-estop releases them), %zu did not finish configuring",
                  tsc_dispatch_count_role(d, TSC_DISPATCH_ROBOT_EXCLUDED), tsc_dispatch_count_role(d, TSC_DISPATCH_ROBOT_ESTOP), configuring);
            tsc_dispatch_finish(d, TSC_DISPATCH_EXIT_FAIL);
            return;
        }
    }
    if (d->need_plan) {
        if (ready > 0u) {
            post_job(d, now_us, TSC_DISPATCH_JOB_PLAN, out);
        }
        return;
    }
    if (d->phase != TSC_DISPATCH_PHASE_MOVING) {
        return;
    }
    size_t members = 0u;
    bool all = members_arrived(d, &members) == members && members > 0u;
    if (members == 0u) {
        return;
    }
    if (!d->final_sent) {
        if (all) {
            post_job(d, now_us, TSC_DISPATCH_JOB_STEP, out);
        } else if (now_us >= d->step_deadline_us && !d->step_late_reported) {
            report_late(d, now_us, out);
        }
    } else if (all) {
        if (d->cfg.mode == TSC_DISPATCH_MODE_DIRECT) {
            post_job(d, now_us, TSC_DISPATCH_JOB_VERIFY, out);
        } else {
            deployed(d, now_us, out, "");
        }
    }
}

int tsc_dispatch_set_clients(tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_clients_t *clients, const char *why,
                        tsc_dispatch_out_t *out)
{
    tsc_dispatch_out_begin(out);
    tsc_dispatch_clients_t copy;
    int rc = clients->n > 0u ? tsc_dispatch_clients_copy(&copy, clients) : TSC_DISPATCH_EINVAL;
    if (rc == 0) {
        tsc_dispatch_clients_free(&d->clients);
        d->clients = copy;
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_CLIENTS, 0u, "%s: %zu clients", why, d->clients.n);
        if (d->planned_once) {
            tsc_dispatch_request_plan(d, now_us, out, "the clients changed");
        } else {
            d->generation++;
        }
    }
    tsc_dispatch_out_end(d, out);
    return rc;
}

