/* The dispatcher core, the fleet: robot frames, states, configuration (see tsc_dispatch.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dispatch/tsc_dispatch_internal.h"

static const char *signal_name(const tsc_codec_msg_t *msg, uint8_t signal)
{
    return (signal >= 1u && signal <= msg->n_signals) ? msg->signals[signal - 1u].name : "frame";
}

/* ---- configuration of one robot ------------------------------------------------------- */

static void pages_for(const tsc_dispatch_t *d, const tsc_dispatch_robot_t *r, tsc_config_msg_t pages[TSC_DISPATCH_LINK_PAGES])
{
    const tsc_dispatch_config_t *c = &d->cfg;
    memset(pages, 0, TSC_DISPATCH_LINK_PAGES * sizeof pages[0]);
    uint8_t profile = c->profile >= 0 ? (uint8_t)c->profile : r->profile;
    pages[0].page = TSC_WIRE_PAGE_MOTION;
    pages[0].speed_m_s = (float)r->speed_m_s;
    pages[0].profile = profile;
    pages[0].omega_max_rad_s = profile == TSC_WIRE_PROFILE_UNICYCLE ? (float)c->omega_max_rad_s : 0.0f;
    pages[0].loop_rate_hz = c->loop_rate_hz;
    pages[1].page = TSC_WIRE_PAGE_GAINS;
    pages[1].p = (float)c->p;
    pages[1].q = (float)c->q;
    pages[1].k_1_s = (float)c->k_1_s;
    pages[2].page = TSC_WIRE_PAGE_TRACKING;
    pages[2].eta = (float)c->eta;
    pages[2].arrival_radius_m = (float)c->arrival_radius_m;
    pages[2].heartbeat_timeout_ms = c->watchdog_ms;
    pages[3].page = TSC_WIRE_PAGE_TELEMETRY;
    pages[3].pose_period_ms = c->pose_period_ms;
    pages[3].status_period_ms = c->status_period_ms;
    pages[3].heartbeat_period_ms = c->heartbeat_period_ms;
    pages[4].page = TSC_WIRE_PAGE_SAFETY;
    pages[4].avoid = c->separation_m != 0.0;
    pages[4].margin_m = (float)c->margin_m;
    pages[4].min_separation_m = c->separation_m > 0.0 ? (float)c->separation_m : 0.0f;
}

static void ready(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out, const char *how)
{
    r->role = TSC_DISPATCH_ROBOT_READY;
    r->configured = true;
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_CONFIGURED, r->node,
          "robot %u %s: %s %.3f m/s, p %.2f q %.2f k %.2f eta %.2f, arrival %.3f m, watchdog %u ms", r->node, how,
          tsc_wire_profile_name(r->link.pages[0].profile), r->speed_m_s, d->cfg.p, d->cfg.q, d->cfg.k_1_s,
          d->cfg.eta, d->cfg.arrival_radius_m, d->cfg.watchdog_ms);
    if (d->planned_once || d->job_out) { /* a first plan still being computed is one without it */
        char why[48];
        snprintf(why, sizeof why, "robot %u joined", r->node);
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_JOINED, r->node, "robot %u joins the fleet", r->node);
        tsc_dispatch_request_plan(d, now_us, out, why);
    }
}

void tsc_dispatch_start_config(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out)
{
    if (r->configured && d->have_epoch && r->reported_epoch == d->epoch && r->state != TSC_WIRE_STATE_BOOT &&
        r->state != TSC_WIRE_STATE_ESTOP) {
        ready(d, r, now_us, out, "kept its configuration"); /* back from a silence, not rebooted */
        return;
    }
    if (r->state == TSC_WIRE_STATE_ESTOP) {
        if (!d->cfg.clear_estop) {
            r->role = TSC_DISPATCH_ROBOT_ESTOP;
            tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ESTOP, r->node,
                  "robot %u is latched in ESTOP: not used until released (--clear-estop releases it)", r->node);
            return;
        }
        tsc_dispatch_link_clear_estop(&r->link);
    }
    double v = r->speed_given ? r->speed_m_s : r->reported_speed_m_s;
    if (!tsc_dispatch_in_range(v, 0.001, 2.0)) {
        r->role = TSC_DISPATCH_ROBOT_EXCLUDED;
        tsc_dispatch_link_cancel(&r->link);
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_EXCLUDED, r->node,
              "robot %u reports no usable speed (%.3f m/s): give it one in the robots file", r->node, v);
        return;
    }
    r->speed_m_s = v;
    tsc_config_msg_t pages[TSC_DISPATCH_LINK_PAGES];
    pages_for(d, r, pages);
    tsc_dispatch_link_configure(&r->link, pages);
    r->role = TSC_DISPATCH_ROBOT_CONFIGURING;
    tsc_dispatch_poll_link(d, r, now_us, out);
}

static void exclude(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out, const char *what)
{
    r->role = TSC_DISPATCH_ROBOT_EXCLUDED;
    char why[64];
    snprintf(why, sizeof why, "robot %u excluded", r->node);
    tsc_dispatch_leave_plan(d, r, now_us, out, why);
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_EXCLUDED, r->node, "robot %u excluded: it refused %s", r->node, what);
}

/* ---- received frames ------------------------------------------------------------------ */

static const char *state_name(uint8_t s)
{
    return tsc_wire_state_name(s);
}

static tsc_dispatch_robot_t *touch(tsc_dispatch_t *d, uint8_t node, uint64_t now_us, tsc_dispatch_out_t *out)
{
    tsc_dispatch_robot_t *r = &d->robots[node];
    if (!r->known) {
        bool given = r->speed_given;
        double speed = r->speed_m_s;
        memset(r, 0, sizeof *r);
        r->known = true;
        r->node = node;
        r->speed_given = given;
        r->speed_m_s = speed;
        r->role = TSC_DISPATCH_ROBOT_NEW;
        r->radius_m = TSC_DISPATCH_DEFAULT_RADIUS_M;
        r->first_rx_us = now_us;
        tsc_dispatch_link_init(&r->link, node, d->cfg.rto_min_ms, d->cfg.rto_max_ms);
    } else if (r->role == TSC_DISPATCH_ROBOT_LOST) {
        r->role = TSC_DISPATCH_ROBOT_NEW;
        r->have_heartbeat = false; /* configured again from what its next heartbeat says */
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_BACK, node, "robot %u is back after %.2f s of silence", node,
              tsc_dispatch_us_s(now_us - r->last_rx_us));
    }
    r->last_rx_us = now_us;
    r->gone = false;
    return r;
}

static void announce(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out)
{
    if (r->announced || !r->have_heartbeat || !r->have_pose) {
        return;
    }
    r->announced = true;
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_DISCOVERED, r->node,
          "robot %u: %s, %.3f m/s, firmware %u.%u, %s, epoch %u, at (%.3f, %.3f, %.3f)", r->node,
          tsc_wire_profile_name(r->profile), r->reported_speed_m_s, r->fw_major, r->fw_minor, state_name(r->state),
          r->reported_epoch, r->x_m, r->y_m, r->theta_rad);
}

/* A reported state change (heartbeat or status); current: the report is about our epoch. */
static void on_state(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint8_t state, bool current, bool had_report,
                     uint64_t now_us, tsc_dispatch_out_t *out)
{
    uint8_t prev = r->state;
    r->state = state;
    if (d->stopping) {
        return;
    }
    char why[64];
    if (state == TSC_WIRE_STATE_ESTOP) {
        if (r->link.clear_pending) {
            return; /* being released (--clear-estop) */
        }
        if (r->role == TSC_DISPATCH_ROBOT_READY || r->role == TSC_DISPATCH_ROBOT_CONFIGURING) {
            r->role = TSC_DISPATCH_ROBOT_ESTOP;
            snprintf(why, sizeof why, "robot %u is in ESTOP", r->node);
            tsc_dispatch_leave_plan(d, r, now_us, out, why);
            tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_ESTOP, r->node, "robot %u latched in ESTOP: out of the plan until released",
                  r->node);
        }
        return;
    }
    if (r->role == TSC_DISPATCH_ROBOT_ESTOP) {
        r->role = TSC_DISPATCH_ROBOT_NEW;
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_RELEASED, r->node, "robot %u left ESTOP (%s)", r->node, state_name(state));
        return;
    }
    if (state == TSC_WIRE_STATE_BOOT && had_report && prev != TSC_WIRE_STATE_BOOT &&
        (r->role == TSC_DISPATCH_ROBOT_READY || r->role == TSC_DISPATCH_ROBOT_CONFIGURING)) {
        r->role = TSC_DISPATCH_ROBOT_NEW;
        snprintf(why, sizeof why, "robot %u rebooted", r->node);
        tsc_dispatch_leave_plan(d, r, now_us, out, why);
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_REBOOTED, r->node, "robot %u rebooted: configuring it again", r->node);
        return;
    }
    if (r->member && r->adopted && current &&
        (state == TSC_WIRE_STATE_IDLE || state == TSC_WIRE_STATE_SAFE_STOP || state == TSC_WIRE_STATE_BOOT)) {
        r->adopted = false;
        r->st_current = false;
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_PLAN_DROPPED, r->node, "robot %u reports %s: its waypoints were flushed",
              r->node, state_name(state));
        snprintf(why, sizeof why, "robot %u dropped its plan", r->node);
        tsc_dispatch_request_plan(d, now_us, out, why);
    }
}

static void bad_frame(tsc_dispatch_t *d, uint64_t now_us, const tsc_can_frame_t *f, const tsc_codec_msg_t *msg,
                      int rc, const tsc_codec_fault_t *fault, tsc_dispatch_out_t *out)
{
    d->bad_frames++;
    if (d->bad_frames <= TSC_DISPATCH_BAD_FRAME_EVENTS) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_BAD_FRAME, (uint8_t)(f->id & TSC_CAN_NODE_MASK),
              "dropped frame 0x%03X (%s): %s, signal %u (%s)%s", (unsigned)f->id, msg->name, tsc_codec_strerror(rc),
              fault->signal, signal_name(msg, fault->signal),
              d->bad_frames == TSC_DISPATCH_BAD_FRAME_EVENTS ? "; further refused frames are only counted" : "");
    }
}

static void on_heartbeat(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, const tsc_robot_heartbeat_msg_t *m, uint64_t now_us,
                         tsc_dispatch_out_t *out)
{
    bool had = r->have_heartbeat || r->have_status;
    r->have_heartbeat = true;
    r->profile = m->profile;
    r->reported_speed_m_s = (double)m->speed_m_s;
    r->reported_epoch = m->plan_epoch;
    r->fw_major = m->fw_major;
    r->fw_minor = m->fw_minor;
    bool current = d->have_epoch && m->plan_epoch == d->epoch;
    on_state(d, r, m->state, current, had, now_us, out);
    announce(d, r, now_us, out);
}

/* The measured separation: r's new pose against every other robot's latest, where that
 * one is at most a pose period and a half old (older poses would make robots that never met
 * look close). */
static void measure_separation(tsc_dispatch_t *d, const tsc_dispatch_robot_t *r, uint64_t now_us)
{
    uint64_t fresh_us = tsc_dispatch_ms_us(d->cfg.pose_period_ms) * 3u / 2u;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *o = &d->robots[i];
        if (o == r || !o->known || !o->have_pose || o->role == TSC_DISPATCH_ROBOT_LOST || now_us - o->pose_us > fresh_us) {
            continue;
        }
        double dist = hypot(r->x_m - o->x_m, r->y_m - o->y_m);
        uint8_t a = r->node < o->node ? r->node : o->node;
        uint8_t b = r->node < o->node ? o->node : r->node;
        tsc_dispatch_closest_update(&d->closest, dist, now_us - d->t0_us, a, b, r->radius_m + o->radius_m);
    }
}

static void on_pose(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, const tsc_pose_msg_t *m, uint64_t now_us, tsc_dispatch_out_t *out)
{
    r->x_m = (double)m->x_m;
    r->y_m = (double)m->y_m;
    r->theta_rad = (double)m->theta_rad;
    r->pose_us = now_us;
    measure_separation(d, r, now_us);
    if (!r->have_pose) {
        r->have_pose = true;
        r->start_x_m = r->x_m;
        r->start_y_m = r->y_m;
        r->start_theta_rad = r->theta_rad;
    }
    if (out->n_rows < TSC_DISPATCH_ROWS_MAX) {
        tsc_dispatch_row_t row = {now_us - d->t0_us, r->node, r->state, r->x_m, r->y_m, r->theta_rad};
        out->rows[out->n_rows++] = row;
    } else {
        out->dropped++;
    }
    announce(d, r, now_us, out);
}

/* A robot whose filter holds it from its target: re-planned if a robot stands on its target
 * (one out of the plan, or one stopped short of its own); else its filter and the others'
 * traffic are left to sort it out, and it is only reported. */
static void on_blocked(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out)
{
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *o = &d->robots[i];
        if (o == r || !o->known || !o->have_pose || o->gone) {
            continue;
        }
        double clear = tsc_traffic_separation_m(&(tsc_traffic_config_t){.margin_m = d->cfg.margin_m,
                                                                          .separation_m = d->cfg.separation_m > 0.0
                                                                                              ? d->cfg.separation_m
                                                                                              : 0.0},
                                                 r->radius_m, o->radius_m);
        if (hypot(o->x_m - r->target_x_m, o->y_m - r->target_y_m) < clear) {
            char why[64];
            snprintf(why, sizeof why, "robot %u's target is blocked by robot %u", r->node, o->node);
            tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_BLOCKED, r->node,
                          "robot %u reports Blocked: robot %u stands on its target; re-planning", r->node, o->node);
            tsc_dispatch_request_plan(d, now_us, out, why);
            return;
        }
    }
    tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_BLOCKED, r->node,
                  "robot %u reports Blocked (its filter has kept it from its target for 2 s): its way is crowded",
                  r->node);
}

static void on_status(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, const tsc_status_msg_t *m, uint64_t now_us,
                      tsc_dispatch_out_t *out)
{
    bool had = r->have_heartbeat || r->have_status;
    if (!r->have_status || m->state != r->st_state || m->seq != r->st_seq) {
        r->status_us = now_us; /* when the reported (state, seq) last changed */
    }
    r->have_status = true;
    r->st_state = m->state;
    r->st_seq = m->seq;
    r->st_final = m->final;
    r->queue_depth = m->queue_depth;
    r->saturated = m->saturated;
    r->detour = m->detour;
    r->base_fault = m->base_fault;
    r->radius_m = (double)m->radius_m;
    r->avoid_periods += m->avoiding ? 1u : 0u;
    r->avoid_episodes += m->avoiding && !r->avoiding ? 1u : 0u;
    r->avoiding = m->avoiding;
    r->blocked = m->blocked;
    r->blocked_periods += m->blocked ? 1u : 0u;
    if (m->blocked && r->member && r->adopted && !d->stopping && !(r->have_blocked && r->blocked_epoch == d->epoch)) {
        r->have_blocked = true;
        r->blocked_epoch = d->epoch;
        on_blocked(d, r, now_us, out);
    }
    r->rho_m = (double)m->rho_m;
    r->alpha_rad = (double)m->alpha_rad;
    r->st_current = r->adopted;
    on_state(d, r, m->state, r->adopted, had, now_us, out);
}

static void on_diag(tsc_dispatch_robot_t *r, const tsc_diag_msg_t *m)
{
    switch (m->diag_page) {
    case TSC_WIRE_DIAG_PAGE_CAN:
        r->frames_refused = m->frames_refused;
        break;
    case TSC_WIRE_DIAG_PAGE_LINK:
        r->loop_overruns = m->loop_overruns;
        break;
    case TSC_WIRE_DIAG_PAGE_BASE:
        r->base_info = m->base_info;
        r->base_hardware = (uint32_t)m->hw_major << 16 | (uint32_t)m->hw_minor << 8 | m->hw_patch;
        r->base_firmware = (uint32_t)m->fw_major << 16 | (uint32_t)m->fw_minor << 8 | m->fw_patch;
        break;
    case TSC_WIRE_DIAG_PAGE_BASE_ID_LO:
        r->base_id_part[0] = m->unique_id0;
        r->base_id_part[1] = m->unique_id1;
        r->base_id_part[2] = m->unique_id2;
        r->base_id_pages |= 1u;
        break;
    default:
        r->base_id_part[3] = m->unique_id3;
        r->base_id_part[4] = m->unique_id4;
        r->base_id_part[5] = m->unique_id5;
        r->base_id_pages |= 2u;
        break;
    }
}

static void nack_event(tsc_dispatch_t *d, const tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out,
                       const char *what, const tsc_codec_msg_t *msg, uint8_t result, uint8_t bad_signal,
                       const char *then)
{
    if (bad_signal != 0u) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_NACK, r->node, "robot %u refused %s: %s, signal %u (%s); %s", r->node, what,
              tsc_wire_result_name(result), bad_signal, signal_name(msg, bad_signal), then);
    } else {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_NACK, r->node, "robot %u refused %s: %s; %s", r->node, what,
              tsc_wire_result_name(result), then);
    }
}

static const char *then_text(int res)
{
    switch (res) {
    case TSC_DISPATCH_LINK_RETRY: return "retrying after the backoff";
    case TSC_DISPATCH_LINK_REWOUND: return "resending from seq 0";
    case TSC_DISPATCH_LINK_STALE: return "re-planning with a newer epoch";
    default: return "dropped";
    }
}

static void on_ack(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, const tsc_ack_msg_t *m, uint64_t now_us, tsc_dispatch_out_t *out)
{
    if (m->function == TSC_ESTOP_FUNCTION && d->stopping) {
        if (m->result == TSC_WIRE_RESULT_OK) {
            r->stop_acked = true;
            r->state = TSC_WIRE_STATE_ESTOP; /* a node acks a STOP once latched */
        }
        return;
    }
    if (m->function == TSC_POSE_FIX_FUNCTION) {
        nack_event(d, r, now_us, out, "a TSC_POSE_FIX", &tsc_pose_fix_desc, m->result, m->bad_signal, "ignored");
        return;
    }
    const int res = tsc_dispatch_link_on_ack(&r->link, now_us, m);
    char what[64];
    if (m->function == TSC_ESTOP_FUNCTION) {
        snprintf(what, sizeof what, "TSC_ESTOP CLEAR");
    } else {
        snprintf(what, sizeof what, "TSC_CONFIG page %u (%s)", m->page, tsc_wire_page_name(m->page));
    }
    if (res == TSC_DISPATCH_LINK_ACCEPTED && m->function == TSC_ESTOP_FUNCTION) {
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_RELEASED, r->node, "robot %u: ESTOP cleared", r->node);
    } else if (res == TSC_DISPATCH_LINK_RETRY) {
        nack_event(d, r, now_us, out, what, &tsc_config_desc, m->result, m->bad_signal, then_text(res));
    } else if (res == TSC_DISPATCH_LINK_REFUSED) {
        nack_event(d, r, now_us, out, what, &tsc_config_desc, m->result, m->bad_signal, then_text(res));
        exclude(d, r, now_us, out, what);
        return;
    }
    if (r->role == TSC_DISPATCH_ROBOT_CONFIGURING && !tsc_dispatch_link_configuring(&r->link)) {
        ready(d, r, now_us, out, "configured");
    }
    tsc_dispatch_poll_link(d, r, now_us, out);
}

static void on_waypoint_ack(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, const tsc_waypoint_ack_msg_t *m, uint64_t now_us,
                            tsc_dispatch_out_t *out)
{
    const int res = tsc_dispatch_link_on_waypoint_ack(&r->link, now_us, m);
    if (res == TSC_DISPATCH_LINK_IGNORED) {
        return;
    }
    if (res == TSC_DISPATCH_LINK_ACCEPTED) {
        if (m->seq == 0u) {
            r->adopted = true;
        }
    } else {
        char what[64];
        snprintf(what, sizeof what, "TSC_WAYPOINT epoch %u seq %u", m->plan_epoch, m->seq);
        nack_event(d, r, now_us, out, what, &tsc_waypoint_desc, m->result, m->bad_signal, then_text(res));
        if (res == TSC_DISPATCH_LINK_STALE) {
            char why[64];
            snprintf(why, sizeof why, "robot %u holds an epoch newer than %u", r->node, d->epoch);
            tsc_dispatch_request_plan(d, now_us, out, why);
        } else if (res == TSC_DISPATCH_LINK_REFUSED) {
            if (m->result == TSC_WIRE_RESULT_ESTOP_LATCHED) {
                on_state(d, r, TSC_WIRE_STATE_ESTOP, false, true, now_us, out);
            } else {
                exclude(d, r, now_us, out, what);
            }
            return;
        }
    }
    tsc_dispatch_poll_link(d, r, now_us, out);
}

void tsc_dispatch_on_robot_frame(tsc_dispatch_t *d, uint64_t now_us, const tsc_can_frame_t *f, const tsc_codec_msg_t *msg,
                           tsc_dispatch_out_t *out)
{
    uint8_t node = (uint8_t)(f->id & TSC_CAN_NODE_MASK);
    tsc_codec_fault_t fault = {NULL, 0u};
    int rc;
    if (msg == &tsc_robot_heartbeat_desc) {
        tsc_robot_heartbeat_msg_t m;
        if ((rc = tsc_robot_heartbeat_unpack(f, &m, &node, &fault)) == TSC_CODEC_OK) {
            on_heartbeat(d, touch(d, node, now_us, out), &m, now_us, out);
        }
    } else if (msg == &tsc_pose_desc) {
        tsc_pose_msg_t m;
        if ((rc = tsc_pose_unpack(f, &m, &node, &fault)) == TSC_CODEC_OK) {
            on_pose(d, touch(d, node, now_us, out), &m, now_us, out);
        }
    } else if (msg == &tsc_status_desc) {
        tsc_status_msg_t m;
        if ((rc = tsc_status_unpack(f, &m, &node, &fault)) == TSC_CODEC_OK) {
            on_status(d, touch(d, node, now_us, out), &m, now_us, out);
        }
    } else if (msg == &tsc_waypoint_ack_desc) {
        tsc_waypoint_ack_msg_t m;
        if ((rc = tsc_waypoint_ack_unpack(f, &m, &node, &fault)) == TSC_CODEC_OK) {
            on_waypoint_ack(d, touch(d, node, now_us, out), &m, now_us, out);
        }
    } else if (msg == &tsc_ack_desc) {
        tsc_ack_msg_t m;
        if ((rc = tsc_ack_unpack(f, &m, &node, &fault)) == TSC_CODEC_OK) {
            on_ack(d, touch(d, node, now_us, out), &m, now_us, out);
        }
    } else {
        tsc_diag_msg_t m;
        if ((rc = tsc_diag_unpack(f, &m, &node, &fault)) == TSC_CODEC_OK) {
            on_diag(touch(d, node, now_us, out), &m);
        }
    }
    if (rc != TSC_CODEC_OK) {
        bad_frame(d, now_us, f, msg, rc, &fault, out);
    }
}

void tsc_dispatch_on_frame(tsc_dispatch_t *d, uint64_t now_us, const tsc_can_frame_t *f, tsc_dispatch_out_t *out)
{
    tsc_dispatch_out_begin(out);
    const tsc_codec_msg_t *msg = tsc_proto_find(f->id, f->flags);
    uint8_t node = (uint8_t)(f->id & TSC_CAN_NODE_MASK);
    if (msg == NULL || !d->started || d->finished) {
        /* not on this bus's map (another device's traffic), or before the first tick */
    } else if (msg == &tsc_robot_heartbeat_desc || msg == &tsc_pose_desc || msg == &tsc_status_desc ||
               msg == &tsc_waypoint_ack_desc || msg == &tsc_ack_desc || msg == &tsc_diag_desc) {
        if (node >= TSC_NODE_ID_MIN) {
            tsc_dispatch_on_robot_frame(d, now_us, f, msg, out);
        }
    } else if (!d->other_host_seen) {
        d->other_host_seen = true;
        tsc_dispatch_event(d, out, now_us, TSC_DISPATCH_EV_OTHER_HOST, 0u,
              "another host sends %s on the bus: two dispatchers would fight over the fleet", msg->name);
    }
    tsc_dispatch_out_end(d, out);
}

