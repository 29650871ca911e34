/* The dispatcher core: configuration, outputs, fleet views, links, time (see tsc_dispatch.h for
 * the contract; the fleet's frames are in tsc_dispatch_fleet.c, Steps 1-3 in tsc_dispatch_plan.c). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dispatch/tsc_dispatch_internal.h"

/* ---- configuration -------------------------------------------------------------------- */

void tsc_dispatch_config_default(tsc_dispatch_config_t *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->mode = TSC_DISPATCH_MODE_DIRECT;
    tsc_opt_config_default(&cfg->opt, TSC_OPT_GLOBAL);
    cfg->expected_robots = 1u;
    cfg->discover_timeout_ms = 10000u;
    cfg->config_timeout_ms = 10000u; /* five pages through 20 % loss both ways, each with its authenticator */
    cfg->lost_timeout_ms = 1500u;
    cfg->rto_min_ms = 200u;
    cfg->rto_max_ms = 800u;  /* frame loss, not congestion: a long backoff only delays the retry */
    cfg->h_period_ms = 250u;
    cfg->stop_timeout_ms = 1000u;
    cfg->max_replans = 3u;
    cfg->tolerance_m = 0.05;
    cfg->certify_s = 1.0;
    cfg->profile = -1;
    cfg->omega_max_rad_s = 3.14159265358979;
    cfg->loop_rate_hz = 100u;
    cfg->p = 0.75;
    cfg->q = 2.0;
    cfg->k_1_s = 2.0;
    cfg->eta = 0.5;
    cfg->arrival_radius_m = 0.05;
    cfg->watchdog_ms = 1000u;
    cfg->pose_period_ms = TSC_POSE_PERIOD_MS;
    cfg->status_period_ms = TSC_STATUS_PERIOD_MS;
    cfg->heartbeat_period_ms = TSC_ROBOT_HEARTBEAT_PERIOD_MS;
    cfg->separation_m = -1.0;
    cfg->margin_m = TSC_DISPATCH_DEFAULT_MARGIN_M;
}

const char *tsc_dispatch_config_check(const tsc_dispatch_config_t *c)
{
    if (c->mode != TSC_DISPATCH_MODE_DIRECT && c->mode != TSC_DISPATCH_MODE_PAPER) {
        return "mode must be direct or paper";
    }
    if (tsc_opt_rows(&c->opt) == 0u) {
        return "optimizer settings are invalid (method, --max-iter, --restarts)";
    }
    if (c->mode == TSC_DISPATCH_MODE_PAPER && c->opt.method == TSC_OPT_GLOBAL) {
        return "paper mode sends one waypoint per iteration of a local method: use --method paper or exact";
    }
    if (c->expected_robots < 1u || c->expected_robots > TSC_NODE_ID_MAX) {
        return "the expected robot count must be 1..127";
    }
    if (c->discover_timeout_ms == 0u || c->lost_timeout_ms < 200u || c->h_period_ms == 0u ||
        c->stop_timeout_ms == 0u) {
        return "timeouts must be positive (lost timeout at least 200 ms)";
    }
    if (c->rto_min_ms == 0u || c->rto_max_ms < c->rto_min_ms) {
        return "retransmission timeouts must satisfy 0 < min <= max";
    }
    if (!(c->tolerance_m > 0.0) || !isfinite(c->tolerance_m)) {
        return "tolerance must be a positive distance";
    }
    if (c->profile < -1 || c->profile > (int)TSC_WIRE_PROFILE_UNICYCLE) {
        return "profile must be kobuki, unicycle or as reported";
    }
    if (!tsc_dispatch_in_range(c->omega_max_rad_s, 0.001, 20.0) || c->loop_rate_hz < 10u || c->loop_rate_hz > 1000u) {
        return "omega_max must be in (0, 20] rad/s and the loop rate 10..1000 Hz";
    }
    if (!(c->p > 0.5 && c->p < 1.0) || !(c->q > 1.0 && c->q <= 10.0) || !tsc_dispatch_in_range(c->k_1_s, 0.0, 50.0)) {
        return "gains must satisfy 1/2 < p < 1, 1 < q <= 10, 0 <= k <= 50";
    }
    if (!(c->eta > 0.0 && c->eta < 1.0) || !tsc_dispatch_in_range(c->arrival_radius_m, 0.001, 1.0)) {
        return "eta must be in (0, 1) and the arrival radius in [0.001, 1] m";
    }
    if (c->watchdog_ms < 50u || c->watchdog_ms > 60000u || c->pose_period_ms < 10u ||
        c->pose_period_ms > 10000u || c->status_period_ms < 10u || c->status_period_ms > 10000u ||
        c->heartbeat_period_ms < 50u || c->heartbeat_period_ms > 10000u) {
        return "watchdog must be 50..60000 ms and the telemetry periods 10..10000 ms (heartbeat 50..)";
    }
    if (!(c->separation_m < 0.0 || tsc_dispatch_in_range(c->separation_m, 0.0, 10.0)) || !tsc_dispatch_in_range(c->margin_m, 0.0, 1.0)) {
        return "separation must be 0 (off) or in (0, 10] m, and the margin in [0, 1] m";
    }
    return NULL;
}

/* ---- life cycle ----------------------------------------------------------------------- */

tsc_dispatch_t *tsc_dispatch_new(const tsc_dispatch_config_t *cfg, const tsc_dispatch_clients_t *clients, char *err,
                       size_t err_size)
{
    const char *why = tsc_dispatch_config_check(cfg);
    if (why == NULL && clients->n == 0u) {
        why = "no clients";
    }
    if (why != NULL) {
        snprintf(err, err_size, "%s", why);
        return NULL;
    }
    tsc_dispatch_t *d = calloc(1u, sizeof *d);
    if (d == NULL || tsc_dispatch_clients_copy(&d->clients, clients) != 0) {
        free(d);
        snprintf(err, err_size, "out of memory");
        return NULL;
    }
    d->cfg = *cfg;
    d->host_state = TSC_WIRE_HOST_STATE_DISCOVERING;
    d->discovering = true;
    return d;
}

void tsc_dispatch_free(tsc_dispatch_t *d)
{
    if (d == NULL) {
        return;
    }
    for (unsigned i = 0u; i < TSC_DISPATCH_NODES; i++) {
        free(d->robots[i].wps);
    }
    tsc_dispatch_clients_free(&d->clients);
    tsc_dispatch_cert_free(&d->cert);
    free(d->events);
    free(d->H);
    free(d);
}

int tsc_dispatch_set_speed(tsc_dispatch_t *d, uint8_t node, double speed_m_s)
{
    if (node < TSC_NODE_ID_MIN || node > TSC_NODE_ID_MAX || !tsc_dispatch_in_range(speed_m_s, 0.001, 2.0)) {
        return TSC_DISPATCH_EINVAL;
    }
    d->robots[node].speed_m_s = speed_m_s;
    d->robots[node].speed_given = true;
    return 0;
}

/* ---- outputs -------------------------------------------------------------------------- */

int tsc_dispatch_grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap) {
        return 0;
    }
    size_t cap2 = *cap < 32u ? 32u : 2u * *cap;
    void *q = realloc(*p, cap2 * elem);
    if (q == NULL) {
        return TSC_DISPATCH_ENOMEM;
    }
    *p = q;
    *cap = cap2;
    return 0;
}

void tsc_dispatch_out_begin(tsc_dispatch_out_t *out)
{
    out->n_tx = 0u;
    out->n_events = 0u;
    out->n_rows = 0u;
    out->job = NULL;
    out->next_due_us = UINT64_MAX;
    out->deployed = false;
    out->finished = false;
    out->exit_code = 0;
    out->dropped = 0u;
}

static void send(tsc_dispatch_out_t *out, const tsc_can_frame_t *f)
{
    if (out->n_tx < TSC_DISPATCH_TX_MAX) {
        out->tx[out->n_tx++] = *f;
    } else {
        out->dropped++;
    }
}

void tsc_dispatch_event(tsc_dispatch_t *d, tsc_dispatch_out_t *out, uint64_t now_us, tsc_dispatch_event_type_t type,
                  uint8_t node, const char *fmt, ...)
{
    tsc_dispatch_event_t e;
    e.t_us = now_us - d->t0_us;
    e.type = type;
    e.node = node;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e.detail, sizeof e.detail, fmt, ap);
    va_end(ap);
    if (tsc_dispatch_grow((void **)&d->events, &d->cap_events, d->n_events + 1u, sizeof e) == 0) {
        d->events[d->n_events++] = e;
    }
    if (out->n_events < TSC_DISPATCH_EVENTS_MAX) {
        out->events[out->n_events++] = e;
    } else {
        out->dropped++;
    }
}

void tsc_dispatch_finish(tsc_dispatch_t *d, int code)
{
    d->finished = true;
    d->exit_code = code;
}

static uint64_t next_due(const tsc_dispatch_t *d)
{
    uint64_t due = d->hb_due_us;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        if (r->known && r->role != TSC_DISPATCH_ROBOT_LOST) {
            uint64_t t = tsc_dispatch_link_next_due(&r->link);
            due = t < due ? t : due;
        }
    }
    if (d->phase == TSC_DISPATCH_PHASE_MOVING && d->cfg.mode == TSC_DISPATCH_MODE_PAPER && !d->final_sent &&
        !d->step_late_reported && !d->job_out && d->step_deadline_us < due) {
        due = d->step_deadline_us;
    }
    if (d->stopping && d->estop_due_us < due) {
        due = d->estop_due_us;
    }
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        if (r->held && r->release_us < due) {
            due = r->release_us;
        }
    }
    return due;
}

void tsc_dispatch_out_end(const tsc_dispatch_t *d, tsc_dispatch_out_t *out)
{
    out->next_due_us = next_due(d);
    out->finished = d->finished;
    out->exit_code = d->exit_code;
}

/* ---- names ---------------------------------------------------------------------------- */

static const char *const EVENT_NAMES[TSC_DISPATCH_EV_COUNT] = {
    "discovered", "discovery", "configured", "nack", "excluded", "estop", "released", "lost", "back",
    "rebooted", "joined", "plan_dropped", "replan", "plan", "iteration", "deployed", "clients",
    "bad_frame", "other_host", "stop", "stopped", "error", "traffic", "blocked", "gone"};

void tsc_dispatch_closest_update(tsc_dispatch_closest_t *c, double distance_m, uint64_t t_us, uint8_t a, uint8_t b,
                            double contact_m)
{
    if (!c->have || distance_m < c->distance_m) {
        *c = (tsc_dispatch_closest_t){true, distance_m, t_us, a, b, contact_m};
    }
}

const char *tsc_dispatch_event_name(tsc_dispatch_event_type_t type)
{
    return (unsigned)type < TSC_DISPATCH_EV_COUNT ? EVENT_NAMES[type] : "?";
}

const char *tsc_dispatch_role_name(tsc_dispatch_role_t role)
{
    static const char *const names[] = {"new", "configuring", "ready", "excluded", "estop", "lost"};
    return (unsigned)role < sizeof names / sizeof names[0] ? names[role] : "?";
}

const char *tsc_dispatch_mode_name(tsc_dispatch_mode_t mode)
{
    return mode == TSC_DISPATCH_MODE_PAPER ? "paper" : "direct";
}

int tsc_dispatch_mode_parse(const char *name, tsc_dispatch_mode_t *mode)
{
    if (strcmp(name, "direct") == 0) {
        *mode = TSC_DISPATCH_MODE_DIRECT;
    } else if (strcmp(name, "paper") == 0) {
        *mode = TSC_DISPATCH_MODE_PAPER;
    } else {
        return TSC_DISPATCH_EINVAL;
    }
    return 0;
}

/* ---- fleet views ---------------------------------------------------------------------- */

bool tsc_dispatch_usable(const tsc_dispatch_robot_t *r)
{
    return r->known && r->role == TSC_DISPATCH_ROBOT_READY && r->have_pose;
}

/* Nodes of the plan's robots, or with members_only false and no plan, the usable ones. */
size_t tsc_dispatch_collect(const tsc_dispatch_t *d, bool members_only, uint8_t *nodes)
{
    size_t m = 0u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        if (d->robots[i].member && d->robots[i].have_pose) {
            nodes[m++] = (uint8_t)i;
        }
    }
    if (m > 0u || members_only) {
        return m;
    }
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        if (tsc_dispatch_usable(&d->robots[i])) {
            nodes[m++] = (uint8_t)i;
        }
    }
    return m;
}

size_t tsc_dispatch_active(const tsc_dispatch_t *d, uint8_t *nodes)
{
    return tsc_dispatch_collect(d, false, nodes);
}

/* H of robots `nodes` at (px, py); assign (may be NULL) gets robot indices. */
double tsc_dispatch_cost_at(const tsc_dispatch_t *d, const uint8_t *nodes, size_t m, const double *px,
                      const double *py, uint32_t *assign)
{
    double speed[TSC_DISPATCH_NODES];
    for (size_t i = 0; i < m; i++) {
        speed[i] = d->robots[nodes[i]].speed_m_s;
    }
    const tsc_opt_clients_t c = {d->clients.n, d->clients.x_m, d->clients.y_m, d->clients.w};
    const tsc_opt_robots_t r = {m, px, py, speed};
    return tsc_opt_cost(&c, &r, px, py, assign, NULL);
}

double tsc_dispatch_cost_measured(const tsc_dispatch_t *d, const uint8_t *nodes, size_t m, uint32_t *assign)
{
    double px[TSC_DISPATCH_NODES], py[TSC_DISPATCH_NODES];
    for (size_t i = 0; i < m; i++) {
        px[i] = d->robots[nodes[i]].x_m;
        py[i] = d->robots[nodes[i]].y_m;
    }
    return tsc_dispatch_cost_at(d, nodes, m, px, py, assign);
}

double tsc_dispatch_H_measured(const tsc_dispatch_t *d)
{
    uint8_t nodes[TSC_DISPATCH_NODES];
    size_t m = tsc_dispatch_collect(d, false, nodes);
    return m > 0u ? tsc_dispatch_cost_measured(d, nodes, m, NULL) : (double)NAN;
}

double tsc_dispatch_assignment(const tsc_dispatch_t *d, uint8_t *assign_node, size_t *count_by_node)
{
    uint8_t nodes[TSC_DISPATCH_NODES];
    size_t m = tsc_dispatch_collect(d, false, nodes);
    memset(count_by_node, 0, TSC_DISPATCH_NODES * sizeof(size_t));
    if (m == 0u) {
        memset(assign_node, 0, d->clients.n);
        return (double)NAN;
    }
    uint32_t *assign = malloc(d->clients.n * sizeof(uint32_t));
    if (assign == NULL) {
        memset(assign_node, 0, d->clients.n);
        return (double)NAN;
    }
    double H = tsc_dispatch_cost_measured(d, nodes, m, assign);
    for (size_t j = 0; j < d->clients.n; j++) {
        assign_node[j] = nodes[assign[j]];
        count_by_node[nodes[assign[j]]]++;
    }
    free(assign);
    return H;
}

/* ---- links ---------------------------------------------------------------------------- */

static void record_waypoint(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, uint8_t seq)
{
    const tsc_dispatch_wp_t *w = &r->link.wp[seq];
    tsc_dispatch_wp_record_t rec = {now_us - d->t0_us, r->link.epoch, w->seq, w->final, w->x_m, w->y_m};
    if (tsc_dispatch_grow((void **)&r->wps, &r->cap_wps, r->n_wps + 1u, sizeof rec) == 0) {
        r->wps[r->n_wps++] = rec;
    }
    if (!d->have_first_wp) {
        d->have_first_wp = true;
        d->first_wp_us = now_us;
    }
}

void tsc_dispatch_poll_link(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out)
{
    tsc_dispatch_link_tx_t tx;
    /* Bounded: each pass sends one command or drops one. */
    for (unsigned guard = 0u; guard < 2u * TSC_DISPATCH_LINK_WP_MAX && tsc_dispatch_link_poll(&r->link, now_us, &tx);
         guard++) {
        if (tx.encode_failed) {
            tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ERROR, r->node, "robot %u: a command could not be encoded (dropped)",
                  r->node);
            continue;
        }
        send(out, &tx.frame);
        if (tx.kind == TSC_DISPATCH_LINK_WAYPOINT && tx.first) {
            record_waypoint(d, r, now_us, tx.seq);
        }
        if (!tx.first) {
            break; /* a retransmission: the next command waits for its answer */
        }
    }
}

/* ---- time ----------------------------------------------------------------------------- */

/* The gone robots, named one per heartbeat in turn; 0 when there is none. */
static uint8_t next_gone(tsc_dispatch_t *d)
{
    for (unsigned k = 0u; k < TSC_NODE_ID_MAX; k++) {
        unsigned node = TSC_NODE_ID_MIN + (d->gone_cursor + k) % TSC_NODE_ID_MAX;
        if (d->robots[node].gone) {
            d->gone_cursor = node % TSC_NODE_ID_MAX;
            return (uint8_t)node;
        }
    }
    return 0u;
}

int tsc_dispatch_forget(tsc_dispatch_t *d, uint64_t now_us, uint8_t node, tsc_dispatch_out_t *out)
{
    tsc_dispatch_out_begin(out);
    if (node < TSC_NODE_ID_MIN || node > TSC_NODE_ID_MAX) {
        tsc_dispatch_out_end(d, out);
        return TSC_DISPATCH_EINVAL;
    }
    tsc_dispatch_robot_t *r = &d->robots[node];
    r->gone = true;
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_GONE, node, "robot %u reported gone: the robots stop avoiding its last pose",
                  node);
    if (r->known) {
        char why[48];
        snprintf(why, sizeof why, "robot %u gone", node);
        r->role = TSC_DISPATCH_ROBOT_LOST;
        tsc_dispatch_leave_plan(d, r, now_us, out, why);
    }
    tsc_dispatch_out_end(d, out);
    return 0;
}

static void heartbeat(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    if (now_us < d->hb_due_us) {
        return;
    }
    tsc_host_heartbeat_msg_t m = {.plan_epoch = d->have_epoch ? d->epoch : 0u, .counter = d->hb_counter++,
                                  .host_state = d->host_state, .gone_node = next_gone(d),
                                  .insecure = !d->cfg.authenticated};
    tsc_can_frame_t f;
    if (tsc_host_heartbeat_pack(&m, &f, NULL) == TSC_CODEC_OK) {
        send(out, &f);
    }
    d->hb_due_us += tsc_dispatch_ms_us(TSC_HOST_HEARTBEAT_PERIOD_MS);
    if (d->hb_due_us <= now_us) {
        d->hb_due_us = now_us + tsc_dispatch_ms_us(TSC_HOST_HEARTBEAT_PERIOD_MS); /* fell behind: no burst */
    }
}

static size_t discovered(const tsc_dispatch_t *d)
{
    size_t n = 0u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        n += (r->known && r->announced && r->role != TSC_DISPATCH_ROBOT_LOST) ? 1u : 0u;
    }
    return n;
}

static void discovery(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    size_t n = discovered(d);
    if (n < d->cfg.expected_robots && now_us < d->discover_deadline_us) {
        return;
    }
    d->discovering = false;
    d->host_state = TSC_WIRE_HOST_STATE_DEPLOYING;
    d->config_deadline_us = now_us + tsc_dispatch_ms_us(d->cfg.config_timeout_ms);
    d->need_plan = true;
    if (n == 0u) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ERROR, 0u, "no robot answered within %.1f s: nothing to deploy",
              tsc_dispatch_us_s(tsc_dispatch_ms_us(d->cfg.discover_timeout_ms)));
        tsc_dispatch_finish(d, TSC_DISPATCH_EXIT_NO_ROBOTS);
        return;
    }
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_DISCOVERY, 0u, "%zu of %u robots found after %.2f s%s", n,
          d->cfg.expected_robots, tsc_dispatch_us_s(now_us - d->t0_us),
          n < d->cfg.expected_robots ? ": deploying those" : "");
}

static void lost_check(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        tsc_dispatch_robot_t *r = &d->robots[i];
        if (!r->known || r->role == TSC_DISPATCH_ROBOT_LOST || now_us - r->last_rx_us <= tsc_dispatch_ms_us(d->cfg.lost_timeout_ms)) {
            continue;
        }
        r->role = TSC_DISPATCH_ROBOT_LOST;
        r->times_lost++;
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_LOST, r->node, "robot %u lost: silent for %.2f s%s", r->node,
              tsc_dispatch_us_s(now_us - r->last_rx_us), r->member ? ", its clients go to the others" : "");
        char why[48];
        snprintf(why, sizeof why, "robot %u lost", r->node);
        tsc_dispatch_leave_plan(d, r, now_us, out, why);
    }
}

static void send_stop(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    tsc_estop_msg_t m = {.command = TSC_WIRE_COMMAND_STOP, .target_node = TSC_NODE_BROADCAST};
    tsc_can_frame_t f;
    if (tsc_estop_pack(&m, &f, NULL) == TSC_CODEC_OK) {
        send(out, &f);
    }
    d->estop_due_us = now_us + tsc_dispatch_ms_us(TSC_DISPATCH_STOP_RESEND_MS);
}

static void stop_tick(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    char missing[TSC_DISPATCH_DETAIL_MAX / 2u];
    size_t used = 0u, live = 0u, open = 0u;
    missing[0] = '\0';
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        if (!r->known || r->role == TSC_DISPATCH_ROBOT_LOST) {
            continue;
        }
        live++;
        if (!r->stop_acked && r->state != TSC_WIRE_STATE_ESTOP) {
            open++;
            int k = snprintf(missing + used, sizeof missing - used, "%s%u", open > 1u ? ", " : "", r->node);
            used = (k > 0 && (size_t)k < sizeof missing - used) ? used + (size_t)k : used;
        }
    }
    if (open == 0u) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_STOPPED, 0u, "all %zu robots confirmed the stop", live);
        tsc_dispatch_finish(d, TSC_DISPATCH_EXIT_OK);
    } else if (now_us >= d->stop_deadline_us) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ERROR, 0u, "robots %s did not confirm the stop within %.1f s", missing,
              tsc_dispatch_us_s(tsc_dispatch_ms_us(d->cfg.stop_timeout_ms)));
        tsc_dispatch_finish(d, TSC_DISPATCH_EXIT_FAIL);
    } else if (now_us >= d->estop_due_us) {
        send_stop(d, now_us, out);
    }
}

void tsc_dispatch_stop(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    tsc_dispatch_out_begin(out);
    if (!d->stopping && !d->finished) {
        d->stopping = true;
        d->host_state = TSC_WIRE_HOST_STATE_STOPPING;
        d->generation++;
        d->estop_due_us = now_us;
        d->stop_deadline_us = now_us + tsc_dispatch_ms_us(d->cfg.stop_timeout_ms);
        for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
            tsc_dispatch_link_cancel(&d->robots[i].link);
            d->robots[i].stop_acked = false;
        }
        if (!d->started) {
            d->started = true;
            d->t0_us = now_us;
        }
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_STOP, 0u, "stop: broadcasting TSC_ESTOP STOP");
        send_stop(d, now_us, out); /* at once, even to a fleet nobody has heard yet */
    }
    tsc_dispatch_out_end(d, out);
}

void tsc_dispatch_tick(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out)
{
    tsc_dispatch_out_begin(out);
    if (!d->started) {
        d->started = true;
        d->t0_us = now_us;
        d->hb_due_us = now_us;
        d->discover_deadline_us = now_us + tsc_dispatch_ms_us(d->cfg.discover_timeout_ms);
    }
    if (d->finished) {
        tsc_dispatch_out_end(d, out);
        return;
    }
    heartbeat(d, now_us, out);
    if (d->stopping) {
        stop_tick(d, now_us, out);
        tsc_dispatch_out_end(d, out);
        return;
    }
    if (d->discovering) {
        discovery(d, now_us, out);
    }
    lost_check(d, now_us, out);
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES && !d->discovering; i++) {
        tsc_dispatch_robot_t *r = &d->robots[i];
        if (r->known && r->role == TSC_DISPATCH_ROBOT_NEW && r->have_heartbeat) {
            tsc_dispatch_start_config(d, r, now_us, out);
        }
    }
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        tsc_dispatch_robot_t *r = &d->robots[i];
        if (r->known && r->role != TSC_DISPATCH_ROBOT_LOST) {
            tsc_dispatch_poll_link(d, r, now_us, out);
        }
    }
    tsc_dispatch_plan_tick(d, now_us, out);
    if (d->have_plan_H && now_us >= d->h_due_us) {
        tsc_dispatch_sample_H(d, now_us);
    }
    tsc_dispatch_out_end(d, out);
}
