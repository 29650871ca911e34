/* The robot's CAN node (see tsc_node.h for the contract). */
#include "core/tsc_node.h"

#include <math.h>
#include <string.h>

/* Wire values and core enums must agree (C99 static assertion). */
typedef char tsc_node_profile_kobuki_matches_wire[(TSC_PROFILE_KOBUKI == TSC_WIRE_PROFILE_KOBUKI) ? 1 : -1];
typedef char tsc_node_profile_unicycle_matches_wire[(TSC_PROFILE_UNICYCLE == TSC_WIRE_PROFILE_UNICYCLE) ? 1 : -1];
typedef char tsc_node_queue_fits_depth[(TSC_WPQ_CAPACITY <= 255u) ? 1 : -1];

#define US_PER_MS 1000u
#define TSC_NODE_XY_LIMIT_M 500.0f
#define TSC_NODE_RHO_LIMIT_M 65.535f
#define TSC_NODE_BRAKE_V_MIN_M_S 0.05f     /* braking never crawls slower than this */
/* Safety filter: the barrier rate gamma makes a robot at speed v brake at gamma v while it
 * closes in (dh/dt >= -gamma h), so gamma <= 0.25 / v keeps a Kobuki within its braking
 * ramp (TSC_NODE_KOBUKI_BRAKE_M_S2); the ideal unicycle stops at once and uses the cap. */
#define TSC_NODE_SAFETY_GAMMA_MAX_1_S 2.0f
/* Blocked: no 5 cm of progress for 2 s while the filter acted. */
#define TSC_NODE_PROGRESS_M 0.05f
#define TSC_NODE_BLOCKED_US 2000000u
#define TSC_NODE_RADIUS_STEP_M 0.01f /* TSC_STATUS.Radius_m resolution: announced rounded up */
/* Sync answers at most every 20 ms: 50/s, a 64-robot fleet's start-up in about 1.3 s. */
#define TSC_NODE_SYNC_GAP_MS 20u

void tsc_node_config_default(tsc_node_config_t *cfg, uint8_t node_id)
{
    cfg->node_id = node_id;
    cfg->start_pose.x_m = 0.0f;
    cfg->start_pose.y_m = 0.0f;
    cfg->start_pose.theta_rad = 0.0f;
    cfg->reg.p = TSC_REG_DEFAULT_P;
    cfg->reg.q = TSC_REG_DEFAULT_Q;
    cfg->reg.k = TSC_REG_DEFAULT_K;
    cfg->reg.eta = TSC_REG_DEFAULT_ETA;
    cfg->reg.speed_m_s = 0.2f;
    cfg->reg.omega_max_rad_s = 0.0f;
    cfg->reg.arrival_radius_m = TSC_REG_DEFAULT_ARRIVAL_M;
    cfg->reg.profile = TSC_PROFILE_KOBUKI;
    cfg->reg.law = TSC_REG_LAW_FIXED_TIME;
    cfg->loop_rate_hz = 100u;
    cfg->heartbeat_timeout_ms = 1000u;
    cfg->pose_period_ms = TSC_POSE_PERIOD_MS;
    cfg->status_period_ms = TSC_STATUS_PERIOD_MS;
    cfg->heartbeat_period_ms = TSC_ROBOT_HEARTBEAT_PERIOD_MS;
    cfg->diag_period_ms = TSC_DIAG_PERIOD_MS;
    cfg->base_timeout_ms = 200u;
    cfg->radius_m = TSC_SAFETY_DEFAULT_RADIUS_M;
    cfg->avoid = true;
    cfg->margin_m = TSC_SAFETY_DEFAULT_MARGIN_M;
    cfg->min_separation_m = 0.0f;
    cfg->peer_forget_ms = 60000u;
    cfg->keys = NULL;
    memset(cfg->sec_seed, 0, sizeof cfg->sec_seed);
}

/* The regulator's refusal as the node's. */
static int reg_code(int rc)
{
    switch (rc) {
    case TSC_REG_OK: return TSC_NODE_OK;
    case TSC_REG_EP_RANGE: return TSC_NODE_EP_RANGE;
    case TSC_REG_EQ_RANGE: return TSC_NODE_EQ_RANGE;
    case TSC_REG_EK_RANGE: return TSC_NODE_EK_RANGE;
    case TSC_REG_EETA_RANGE: return TSC_NODE_EETA_RANGE;
    case TSC_REG_ESPEED_RANGE: return TSC_NODE_ESPEED_RANGE;
    case TSC_REG_EOMEGA_MAX_RANGE: return TSC_NODE_EOMEGA_MAX_RANGE;
    case TSC_REG_ENO_TURNING: return TSC_NODE_ENO_TURNING;
    default: return TSC_NODE_ERANGE;
    }
}

uint8_t tsc_node_wire_result(int rc)
{
    switch (rc) {
    case TSC_NODE_OK: return TSC_WIRE_RESULT_OK;
    case TSC_NODE_ERANGE: return TSC_WIRE_RESULT_OUT_OF_RANGE;
    case TSC_NODE_EP_RANGE: return TSC_WIRE_RESULT_P_OUT_OF_RANGE;
    case TSC_NODE_EQ_RANGE: return TSC_WIRE_RESULT_Q_OUT_OF_RANGE;
    case TSC_NODE_EK_RANGE: return TSC_WIRE_RESULT_K_OUT_OF_RANGE;
    case TSC_NODE_EETA_RANGE: return TSC_WIRE_RESULT_ETA_OUT_OF_RANGE;
    case TSC_NODE_ESPEED_RANGE: return TSC_WIRE_RESULT_SPEED_OUT_OF_RANGE;
    case TSC_NODE_EOMEGA_MAX_RANGE: return TSC_WIRE_RESULT_OMEGA_MAX_OUT_OF_RANGE;
    case TSC_NODE_ENO_TURNING: return TSC_WIRE_RESULT_NO_TURN_AUTHORITY;
    case TSC_NODE_ELOOP_RATE_RANGE: return TSC_WIRE_RESULT_LOOP_RATE_OUT_OF_RANGE;
    case TSC_NODE_EPERIOD_RANGE: return TSC_WIRE_RESULT_PERIOD_OUT_OF_RANGE;
    case TSC_NODE_EBUSY: return TSC_WIRE_RESULT_BUSY;
    default: return TSC_WIRE_RESULT_OUT_OF_RANGE; /* no other code exists */
    }
}

static tsc_safety_params_t safety_params(const tsc_node_config_t *cfg)
{
    float v = cfg->reg.speed_m_s;
    float gamma = TSC_NODE_SAFETY_GAMMA_MAX_1_S;
    if (cfg->reg.profile == TSC_PROFILE_KOBUKI && v > 0.0f && TSC_NODE_KOBUKI_BRAKE_M_S2 / v < gamma) {
        gamma = TSC_NODE_KOBUKI_BRAKE_M_S2 / v;
    }
    float omega_max = tsc_reg_omega_max_rad_s(cfg->reg.profile, v, cfg->reg.omega_max_rad_s);
    tsc_safety_params_t p = {
        .enabled = cfg->avoid, .node_id = cfg->node_id, .radius_m = cfg->radius_m, .margin_m = cfg->margin_m,
        .min_separation_m = cfg->min_separation_m, .lookahead_m = TSC_SAFETY_DEFAULT_LOOKAHEAD_M,
        .gamma_1_s = gamma, .omega_max_rad_s = omega_max > 0.0f ? omega_max : 1.0f};
    return p;
}

static tsc_peers_timing_t peers_timing(const tsc_node_config_t *cfg)
{
    tsc_peers_timing_t t = {cfg->pose_period_ms, cfg->heartbeat_timeout_ms, cfg->peer_forget_ms,
                            TSC_SAFETY_DEFAULT_LOOKAHEAD_M};
    return t;
}

static bool period_ok(uint16_t period_ms)
{
    return period_ms >= 10u && period_ms <= 10000u;
}

int tsc_node_config_check(const tsc_node_config_t *cfg)
{
    if (cfg->node_id < TSC_NODE_ID_MIN || cfg->node_id > TSC_NODE_ID_MAX) {
        return TSC_NODE_ERANGE;
    }
    int rc = reg_code(tsc_reg_validate(&cfg->reg));
    if (rc != TSC_NODE_OK) {
        return rc;
    }
    if (cfg->loop_rate_hz < TSC_NODE_LOOP_HZ_MIN || cfg->loop_rate_hz > TSC_NODE_LOOP_HZ_MAX) {
        return TSC_NODE_ELOOP_RATE_RANGE;
    }
    /* The watchdog is checked once per loop period: it needs two of them to mean anything. */
    uint32_t loop_ms = 1000u / cfg->loop_rate_hz;
    if (cfg->heartbeat_timeout_ms < 50u || cfg->heartbeat_timeout_ms > 60000u ||
        cfg->heartbeat_timeout_ms < 2u * loop_ms || cfg->base_timeout_ms < 2u * loop_ms) {
        return TSC_NODE_EPERIOD_RANGE;
    }
    if (!period_ok(cfg->pose_period_ms) || !period_ok(cfg->status_period_ms) ||
        !period_ok(cfg->heartbeat_period_ms) || !period_ok(cfg->diag_period_ms)) {
        return TSC_NODE_EPERIOD_RANGE;
    }
    if (!isfinite(cfg->start_pose.x_m) || !isfinite(cfg->start_pose.y_m) ||
        !isfinite(cfg->start_pose.theta_rad)) {
        return TSC_NODE_ERANGE;
    }
    tsc_safety_params_t sp = safety_params(cfg);
    if (tsc_safety_validate(&sp) != TSC_SAFETY_OK || cfg->peer_forget_ms < cfg->heartbeat_timeout_ms) {
        return TSC_NODE_ERANGE;
    }
    return TSC_NODE_OK;
}

int tsc_node_init(tsc_node_t *n, const tsc_node_config_t *cfg)
{
    int rc = tsc_node_config_check(cfg);
    if (rc != TSC_NODE_OK) {
        return rc;
    }
    tsc_odom_config_t odom_cfg;
    tsc_odom_config_kobuki(&odom_cfg);
    tsc_odom_t odom;
    if (tsc_odom_init(&odom, &odom_cfg, &cfg->start_pose) != TSC_ODOM_OK) {
        return TSC_NODE_ERANGE;
    }
    memset(n, 0, sizeof *n); /* every flag, counter and timer starts at zero or false */
    n->cfg = *cfg;
    tsc_peers_init(&n->peers);
    n->odom = odom;
    n->state = TSC_NODE_STATE_BOOT;
    tsc_wpq_init(&n->queue);
    n->reg_out.mode = TSC_REG_MODE_DIRECT;
    n->reg.mode = TSC_REG_MODE_DIRECT;
    n->reg.target.x_m = cfg->start_pose.x_m;
    n->reg.target.y_m = cfg->start_pose.y_m;
    n->health.can_state = TSC_WIRE_CAN_STATE_ERROR_ACTIVE;
    if (cfg->keys != NULL) {
        tsc_sec_config_t sc = {.node = cfg->node_id, .keys = cfg->keys, .seed = cfg->sec_seed,
                               .peers = n->sec_peers, .n_peers = TSC_NODE_SEC_PEERS,
                               .nonces = n->sec_nonces, .n_nonces = TSC_NODE_SEC_NONCES,
                               .answer_gap_ms = TSC_NODE_SYNC_GAP_MS};
        if (tsc_sec_init(&n->sec, &sc) != TSC_SEC_OK) {
            return TSC_NODE_ERANGE;
        }
        n->secure = true;
    }
    n->cfg.keys = NULL; /* copied into n->sec: the caller's key storage is not kept */
    return TSC_NODE_OK;
}

uint32_t tsc_node_loop_period_us(const tsc_node_t *n)
{
    return 1000000u / n->cfg.loop_rate_hz;
}

/* ---- output helpers ------------------------------------------------------------------- */

/* Queues an encoded frame (rc its encoder's result), sealed with its authenticator. */
static void emit(tsc_node_t *n, tsc_node_out_t *out, int rc, const tsc_can_frame_t *f)
{
    if (rc != TSC_CODEC_OK) {
        n->encode_errors++;
    } else if (!n->secure) {
        if (out->n_tx < TSC_NODE_TX_MAX) {
            out->tx[out->n_tx++] = *f;
        }
    } else if (out->n_tx + TSC_SEC_SEAL_MAX <= TSC_NODE_TX_MAX) {
        int k = tsc_sec_seal(&n->sec, f, &out->tx[out->n_tx]);
        if (k > 0) {
            out->n_tx += (size_t)k;
        } else {
            n->encode_errors++;
        }
    }
}

static uint8_t saturate_u8(uint32_t v)
{
    return v > 255u ? 255u : (uint8_t)v;
}

static uint16_t saturate_u16(uint32_t v)
{
    return v > 65535u ? 65535u : (uint16_t)v;
}

static float clampf(float v, float lo, float hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Room for one more sealed answer, the step's telemetry still fitting after it. */
static bool answer_room(tsc_node_t *n, const tsc_node_out_t *out)
{
    if (out->n_tx + TSC_SEC_SEAL_MAX + TSC_NODE_TX_RESERVE <= TSC_NODE_TX_MAX) {
        return true;
    }
    n->answers_dropped++;
    return false;
}

static void send_ack(tsc_node_t *n, tsc_node_out_t *out, uint8_t function, uint8_t page,
                     uint8_t result, uint8_t bad_signal)
{
    if (!answer_room(n, out)) {
        return;
    }
    tsc_ack_msg_t ack = {.function = function, .page = page, .result = result, .bad_signal = bad_signal,
                         .counter = n->answer_counter};
    tsc_can_frame_t f;
    emit(n, out, tsc_ack_pack(&ack, n->cfg.node_id, &f, NULL), &f);
}

static void send_waypoint_ack(tsc_node_t *n, tsc_node_out_t *out, uint16_t epoch, uint8_t seq,
                              uint8_t result, uint8_t bad_signal)
{
    if (!answer_room(n, out)) {
        return;
    }
    tsc_waypoint_ack_msg_t ack = {.plan_epoch = epoch, .seq = (uint8_t)(seq & 0x7Fu), .result = result,
                              .queue_depth = n->queue.count, .bad_signal = bad_signal};
    tsc_can_frame_t f;
    emit(n, out, tsc_waypoint_ack_pack(&ack, n->cfg.node_id, &f, NULL), &f);
}

static uint8_t codec_reason(int rc)
{
    return rc == TSC_CODEC_EDLC ? TSC_WIRE_RESULT_BAD_DLC : TSC_WIRE_RESULT_OUT_OF_RANGE;
}

static int32_t raw_or_zero(const tsc_codec_msg_t *msg, const tsc_can_frame_t *f, uint8_t signal)
{
    int32_t raw = 0;
    return tsc_codec_raw_signal(msg, f, (uint8_t)(signal - 1u), &raw) == TSC_CODEC_OK ? raw : 0;
}

/* ---- state changes -------------------------------------------------------------------- */

static void stop_tracking(tsc_node_t *n)
{
    tsc_wpq_flush(&n->queue);
    n->tracking_target = false;
}

/* Where a release (CLEAR, heartbeat back) leads: IDLE, or BOOT while odometry has no sample. */
static tsc_node_state_t released_state(const tsc_node_t *n)
{
    return n->have_base ? TSC_NODE_STATE_IDLE : TSC_NODE_STATE_BOOT;
}

static void enter(tsc_node_t *n, tsc_node_state_t state)
{
    if (state == TSC_NODE_STATE_ESTOP || state == TSC_NODE_STATE_SAFE_STOP || state == TSC_NODE_STATE_IDLE) {
        stop_tracking(n);
    }
    n->state = state;
}

/* ---- received frames ------------------------------------------------------------------ */

static void on_estop(tsc_node_t *n, const tsc_can_frame_t *f, tsc_node_out_t *out)
{
    tsc_estop_msg_t m;
    tsc_codec_fault_t fault;
    int rc = tsc_estop_unpack(f, &m, &fault);
    if (rc != TSC_CODEC_OK) {
        n->frames_refused++;
        send_ack(n, out, TSC_ESTOP_FUNCTION, 0u, codec_reason(rc), fault.signal);
        return;
    }
    if (m.target_node != TSC_NODE_BROADCAST && m.target_node != n->cfg.node_id) {
        return;
    }
    if (m.command == TSC_WIRE_COMMAND_STOP) {
        enter(n, TSC_NODE_STATE_ESTOP);
    } else if (n->state == TSC_NODE_STATE_ESTOP) {
        enter(n, released_state(n));
    }
    send_ack(n, out, TSC_ESTOP_FUNCTION, 0u, TSC_WIRE_RESULT_OK, 0u);
}

static void on_host_heartbeat(tsc_node_t *n, const tsc_can_frame_t *f)
{
    tsc_host_heartbeat_msg_t m;
    if (tsc_host_heartbeat_unpack(f, &m, NULL) != TSC_CODEC_OK) {
        n->frames_refused++;
        return;
    }
    if (m.gone_node != 0u) {
        tsc_peers_forget(&n->peers, m.gone_node);
    }
    n->watchdog_armed = true;
    n->last_host_heartbeat_us = n->now_us;
    if (n->state == TSC_NODE_STATE_SAFE_STOP) {
        enter(n, released_state(n));
    }
}

/* The queue's refusal as the TSC_WAYPOINT_ACK.Result the host reads. */
static uint8_t wpq_reason(int rc)
{
    switch (rc) {
    case 0: return TSC_WIRE_RESULT_OK;
    case TSC_WPQ_EDUPLICATE: return TSC_WIRE_RESULT_DUPLICATE;
    case TSC_WPQ_ESTALE_EPOCH: return TSC_WIRE_RESULT_STALE_EPOCH;
    case TSC_WPQ_EOUT_OF_ORDER: return TSC_WIRE_RESULT_OUT_OF_ORDER;
    case TSC_WPQ_EFULL: return TSC_WIRE_RESULT_QUEUE_FULL;
    case TSC_WPQ_EAFTER_FINAL: return TSC_WIRE_RESULT_AFTER_FINAL;
    default: return TSC_WIRE_RESULT_OUT_OF_RANGE; /* tsc_wpq_offer returns no other code */
    }
}

static uint8_t waypoint_state_reason(const tsc_node_t *n)
{
    switch (n->state) {
    case TSC_NODE_STATE_BOOT:
    case TSC_NODE_STATE_SAFE_STOP: return TSC_WIRE_RESULT_NOT_READY;
    case TSC_NODE_STATE_ESTOP: return TSC_WIRE_RESULT_ESTOP_LATCHED;
    default: return TSC_WIRE_RESULT_OK;
    }
}

static void on_waypoint(tsc_node_t *n, const tsc_can_frame_t *f, tsc_node_out_t *out)
{
    tsc_waypoint_msg_t m;
    tsc_codec_fault_t fault;
    uint8_t node = 0u;
    int rc = tsc_waypoint_unpack(f, &m, &node, &fault);
    if (rc != TSC_CODEC_OK) {
        n->frames_refused++;
        send_waypoint_ack(n, out, (uint16_t)raw_or_zero(&tsc_waypoint_desc, f, TSC_WAYPOINT_SIG_PLAN_EPOCH),
                          (uint8_t)raw_or_zero(&tsc_waypoint_desc, f, TSC_WAYPOINT_SIG_SEQ),
                          codec_reason(rc), fault.signal);
        return;
    }
    uint8_t reason = waypoint_state_reason(n);
    if (reason == TSC_WIRE_RESULT_OK) {
        uint16_t epoch_before = n->queue.epoch;
        bool had_epoch = n->queue.have_epoch;
        tsc_point_t p = {m.x_m, m.y_m};
        reason = wpq_reason(tsc_wpq_offer(&n->queue, m.plan_epoch, m.seq, m.final, p));
        if (reason == TSC_WIRE_RESULT_OK) {
            if (!had_epoch || n->queue.epoch != epoch_before) {
                n->tracking_target = false; /* a new plan replaced the queue */
            }
            if (n->state == TSC_NODE_STATE_IDLE || n->state == TSC_NODE_STATE_HOLD) {
                n->state = TSC_NODE_STATE_TRACKING;
            }
        }
    }
    if (reason != TSC_WIRE_RESULT_OK && reason != TSC_WIRE_RESULT_DUPLICATE) {
        n->frames_refused++;
    }
    send_waypoint_ack(n, out, m.plan_epoch, m.seq, reason, 0u);
}

/* Applies one configuration page to a copy of the configuration; returns TSC_NODE_OK or the
 * refusal code, and the signal to blame. */
static int config_apply(tsc_node_t *n, const tsc_config_msg_t *m, uint8_t *bad_signal)
{
    tsc_node_config_t c = n->cfg;
    bool moving = n->state == TSC_NODE_STATE_TRACKING;
    switch (m->page) {
    case TSC_WIRE_PAGE_MOTION:
        if (moving) {
            return TSC_NODE_EBUSY;
        }
        c.reg.speed_m_s = m->speed_m_s;
        c.reg.profile = (tsc_profile_t)m->profile;
        c.reg.omega_max_rad_s = m->omega_max_rad_s;
        c.loop_rate_hz = m->loop_rate_hz;
        break;
    case TSC_WIRE_PAGE_GAINS:
        if (moving) {
            return TSC_NODE_EBUSY;
        }
        c.reg.p = m->p;
        c.reg.q = m->q;
        c.reg.k = m->k_1_s;
        break;
    case TSC_WIRE_PAGE_TRACKING: /* takes effect from the next waypoint */
        c.reg.eta = m->eta;
        c.reg.arrival_radius_m = m->arrival_radius_m;
        c.heartbeat_timeout_ms = m->heartbeat_timeout_ms;
        break;
    case TSC_WIRE_PAGE_TELEMETRY:
        c.pose_period_ms = m->pose_period_ms;
        c.status_period_ms = m->status_period_ms;
        c.heartbeat_period_ms = m->heartbeat_period_ms;
        break;
    default: /* TSC_WIRE_PAGE_SAFETY; the codec refuses any other page */
        c.avoid = m->avoid;
        c.margin_m = m->margin_m;
        c.min_separation_m = m->min_separation_m;
        break;
    }
    int rc = tsc_node_config_check(&c);
    switch (rc) {
    case TSC_NODE_OK: n->cfg = c; break;
    case TSC_NODE_EP_RANGE: *bad_signal = TSC_CONFIG_SIG_P; break;
    case TSC_NODE_EQ_RANGE: *bad_signal = TSC_CONFIG_SIG_Q; break;
    case TSC_NODE_EK_RANGE: *bad_signal = TSC_CONFIG_SIG_K_1_S; break;
    case TSC_NODE_EETA_RANGE: *bad_signal = TSC_CONFIG_SIG_ETA; break;
    case TSC_NODE_ELOOP_RATE_RANGE: *bad_signal = TSC_CONFIG_SIG_LOOP_RATE_HZ; break;
    case TSC_NODE_EOMEGA_MAX_RANGE: *bad_signal = TSC_CONFIG_SIG_OMEGA_MAX_RAD_S; break;
    case TSC_NODE_ESPEED_RANGE:
    case TSC_NODE_ENO_TURNING: *bad_signal = TSC_CONFIG_SIG_SPEED_M_S; break;
    default: break;
    }
    return rc;
}

static void on_config(tsc_node_t *n, const tsc_can_frame_t *f, tsc_node_out_t *out)
{
    tsc_config_msg_t m;
    tsc_codec_fault_t fault;
    uint8_t node = 0u;
    int rc = tsc_config_unpack(f, &m, &node, &fault);
    uint8_t page = (uint8_t)raw_or_zero(&tsc_config_desc, f, TSC_CONFIG_SIG_PAGE);
    if (rc != TSC_CODEC_OK) {
        n->frames_refused++;
        uint8_t reason = (rc == TSC_CODEC_EMUX || (rc == TSC_CODEC_ERANGE && fault.signal == TSC_CONFIG_SIG_PAGE))
                             ? TSC_WIRE_RESULT_UNKNOWN_PAGE
                             : codec_reason(rc);
        send_ack(n, out, TSC_CONFIG_FUNCTION, page, reason, fault.signal);
        return;
    }
    uint8_t bad_signal = 0u;
    int result = config_apply(n, &m, &bad_signal);
    if (result != TSC_NODE_OK) {
        n->frames_refused++;
    }
    send_ack(n, out, TSC_CONFIG_FUNCTION, page, tsc_node_wire_result(result), bad_signal);
}

static void on_pose_fix(tsc_node_t *n, const tsc_can_frame_t *f, tsc_node_out_t *out)
{
    tsc_pose_fix_msg_t m;
    tsc_codec_fault_t fault;
    uint8_t node = 0u;
    int rc = tsc_pose_fix_unpack(f, &m, &node, &fault);
    if (rc != TSC_CODEC_OK) {
        n->frames_refused++;
        send_ack(n, out, TSC_POSE_FIX_FUNCTION, 0u, codec_reason(rc), fault.signal);
        return;
    }
    (void)tsc_odom_fix(&n->odom, m.x_m, m.y_m, m.theta_valid, m.theta_rad, m.weight);
}

/* Another robot's telemetry: into the neighbour table. A refused frame is not ours to
 * answer (robot-to-host traffic) and fills nothing. */
static void on_peer_frame(tsc_node_t *n, const tsc_codec_msg_t *msg, const tsc_can_frame_t *f, uint8_t node)
{
    uint8_t from = 0u;
    if (msg == &tsc_pose_desc) {
        tsc_pose_msg_t m;
        if (tsc_pose_unpack(f, &m, &from, NULL) == TSC_CODEC_OK) {
            tsc_pose_t self = tsc_odom_pose(&n->odom);
            tsc_peers_pose_t p = {m.x_m, m.y_m, m.theta_rad, m.counter};
            const tsc_peers_timing_t timing = peers_timing(&n->cfg);
            tsc_peers_on_pose(&n->peers, node, n->now_us, &p, &timing, self.x_m, self.y_m);
        }
    } else if (msg == &tsc_status_desc) {
        tsc_status_msg_t m;
        if (tsc_status_unpack(f, &m, &from, NULL) == TSC_CODEC_OK) {
            tsc_peers_on_status(&n->peers, node, m.state, m.radius_m);
        }
    } else if (msg == &tsc_robot_heartbeat_desc) {
        tsc_robot_heartbeat_msg_t m;
        if (tsc_robot_heartbeat_unpack(f, &m, &from, NULL) == TSC_CODEC_OK) {
            const tsc_peers_timing_t timing = peers_timing(&n->cfg);
            tsc_peers_on_heartbeat(&n->peers, node, m.state, m.profile, m.speed_m_s, &timing);
        }
    }
}

static void on_frame(tsc_node_t *n, const tsc_can_frame_t *f, tsc_node_out_t *out)
{
    const tsc_codec_msg_t *msg = tsc_proto_find(f->id, f->flags);
    if (msg == NULL) {
        return; /* not on this bus's map: another device's traffic */
    }
    uint8_t node = msg->per_node ? (uint8_t)(f->id & TSC_CAN_NODE_MASK) : TSC_NODE_BROADCAST;
    bool for_me = node == n->cfg.node_id;
    if (msg == &tsc_estop_desc) {
        on_estop(n, f, out);
    } else if (msg == &tsc_host_heartbeat_desc) {
        on_host_heartbeat(n, f);
    } else if (msg == &tsc_waypoint_desc && for_me) {
        on_waypoint(n, f, out);
    } else if (msg == &tsc_config_desc && (for_me || node == TSC_NODE_BROADCAST)) {
        on_config(n, f, out);
    } else if (msg == &tsc_pose_fix_desc && for_me) {
        on_pose_fix(n, f, out);
    } else if (!for_me && node != TSC_NODE_BROADCAST) {
        on_peer_frame(n, msg, f, node);
    }
    /* Everything else is addressed to another robot (or our own id used by another). */
}

/* ---- control -------------------------------------------------------------------------- */

static bool elapsed_reaches(uint64_t now_us, uint64_t since_us, uint32_t limit_ms, uint32_t period_us)
{
    /* True at the last step before limit_ms would be exceeded: acting then keeps "within". */
    return now_us - since_us + period_us > (uint64_t)limit_ms * US_PER_MS;
}

static bool base_fault(const tsc_node_t *n, uint32_t period_us)
{
    return n->base_event || elapsed_reaches(n->now_us, n->last_base_us, n->cfg.base_timeout_ms, period_us);
}

static void start_front(tsc_node_t *n, const tsc_pose_t *pose)
{
    const tsc_wpq_item_t *front = tsc_wpq_front(&n->queue);
    (void)tsc_reg_start(&n->reg, &n->cfg.reg, pose, front->point);
    n->tracking_target = true;
    n->have_target = true;
    n->braking = false;
    n->seq = front->seq;
    n->seq_final = front->final;
    n->progress_rho_m = INFINITY;
    n->progress_us = n->now_us;
    n->avoided_since_progress = false;
}

/* Blocked: tracking, and for TSC_NODE_BLOCKED_US the filter has acted while the target
 * came no TSC_NODE_PROGRESS_M nearer. */
static void watch_progress(tsc_node_t *n)
{
    float rho = n->reg_out.rho_m;
    if (rho < n->progress_rho_m - TSC_NODE_PROGRESS_M) {
        n->progress_rho_m = rho;
        n->progress_us = n->now_us;
        n->avoided_since_progress = false;
    }
    n->blocked = n->avoided_since_progress && n->now_us - n->progress_us >= TSC_NODE_BLOCKED_US;
}

static float distance_to_target(const tsc_node_t *n, const tsc_pose_t *pose)
{
    if (!n->have_target) {
        return 0.0f;
    }
    float dx = n->reg.target.x_m - pose->x_m;
    float dy = n->reg.target.y_m - pose->y_m;
    return sqrtf(dx * dx + dy * dy);
}

/* The cruise speed, except on the final leg of a base that cannot stop at once (the
 * Kobuki decelerates at 0.3 m/s^2: from 0.5 m/s it would coast 0.42 m past the target).
 * There v follows sqrt(2 a rho), a constant deceleration the base can follow, so it stops
 * at the target; intermediate waypoints are passed at full speed. Braking starts as soon as
 * the target is within the stopping distance and then holds: the speed never rises again on
 * this waypoint (down to a 0.05 m/s floor), so a target that slips aside is come round to on
 * a tighter circle. The regulator still
 * steers for the cruise speed: driving slower than it assumes turns tighter and adds
 * (v - lambda) sin(alpha)/rho < 0 to d(alpha)/dt, which only damps alpha further. */
static float approach_speed(tsc_node_t *n, const tsc_pose_t *pose)
{
    float cruise = n->cfg.reg.speed_m_s;
    if (!n->seq_final || n->cfg.reg.profile != TSC_PROFILE_KOBUKI) {
        return cruise;
    }
    float braking = sqrtf(2.0f * TSC_NODE_KOBUKI_BRAKE_M_S2 * distance_to_target(n, pose));
    if (!n->braking) {
        if (braking >= cruise) {
            return cruise;
        }
        n->braking = true;
        n->braking_v_m_s = cruise;
    }
    /* Once braking, never speed up again on this waypoint: if the target slips aside, the
     * slower robot turns tighter and comes round to it. */
    float v = braking < n->braking_v_m_s ? braking : n->braking_v_m_s;
    n->braking_v_m_s = v > TSC_NODE_BRAKE_V_MIN_M_S ? v : TSC_NODE_BRAKE_V_MIN_M_S;
    return n->braking_v_m_s;
}

/* The regulator's turn rate, shaped for a base whose turn rate cannot jump (the Kobuki
 * slews at 3.5 rad/s^2: reversing from +omega_max to -omega_max takes 1.5 s). Turning
 * towards the target, |omega| follows the braking curve sqrt(2 eps |alpha|), so the turn
 * rate reaches 0 when alpha does instead of overshooting by omega^2/(2 eps) and settling
 * into a limit cycle around a nearby target; and the command moves at most eps dt per tick,
 * as the base will. The ramp follows the node's own command before the safety filter: the
 * filter's changes come on top and do not hold back what the robot would do without them (a
 * filtered command as the ramp's start would hide the robot's wish to turn from the filter's
 * tie-breaks). The ideal unicycle gets the regulator's command unchanged. */
static float turn_rate(const tsc_node_t *n, float dt_s)
{
    float w = n->reg_out.omega_rad_s;
    if (n->cfg.reg.profile != TSC_PROFILE_KOBUKI) {
        return w;
    }
    float alpha = n->reg_out.alpha_rad;
    if (w * alpha > 0.0f) {
        float braking = sqrtf(2.0f * TSC_NODE_KOBUKI_TURN_ACCEL_RAD_S2 * fabsf(alpha));
        w = clampf(w, -braking, braking);
    }
    float step = TSC_NODE_KOBUKI_TURN_ACCEL_RAD_S2 * dt_s;
    return clampf(w, n->nominal_omega_rad_s - step, n->nominal_omega_rad_s + step);
}

/* Tracking: the regulator's turn rate at constant speed; waypoints popped on arrival. */
static void track(tsc_node_t *n, float dt_s, tsc_node_out_t *out)
{
    tsc_pose_t pose = tsc_odom_pose(&n->odom);
    /* Bounded: at most every queued waypoint is reached within one step. */
    for (unsigned guard = 0u; guard <= TSC_WPQ_CAPACITY; guard++) {
        if (tsc_wpq_front(&n->queue) == NULL) {
            n->state = TSC_NODE_STATE_HOLD;
            return;
        }
        if (!n->tracking_target) {
            start_front(n, &pose);
        }
        (void)tsc_reg_step(&n->reg, &n->cfg.reg, &pose, dt_s, &n->reg_out);
        /* An intermediate waypoint only routes the robot: one its filter keeps it from (a
         * peer stands on it) is passed as if reached. */
        bool skip = n->blocked && !n->seq_final;
        if (!skip && !tsc_reg_arrived(&n->cfg.reg, &n->reg_out, dt_s)) {
            watch_progress(n);
            n->saturated_since_status = n->saturated_since_status || n->reg_out.saturated;
            out->v_m_s = approach_speed(n, &pose);
            out->omega_rad_s = turn_rate(n, dt_s);
            return;
        }
        bool final = n->seq_final;
        tsc_wpq_pop(&n->queue);
        n->tracking_target = false;
        n->blocked = false;
        if (final) {
            n->state = TSC_NODE_STATE_HOLD;
            return;
        }
    }
}

/* The safety filter between the command and the base, against every peer in the table. */
static void avoid(tsc_node_t *n, tsc_node_out_t *out)
{
    const tsc_peers_timing_t timing = peers_timing(&n->cfg);
    tsc_peers_expire(&n->peers, n->now_us, &timing);
    bool was_active = n->safety.active;
    n->safety.active = false;
    if (!n->cfg.avoid || (out->v_m_s == 0.0f && out->omega_rad_s == 0.0f)) {
        return; /* standing still keeps every constraint */
    }
    if (n->peers.count == 0u) {
        return;
    }
    tsc_pose_t pose = tsc_odom_pose(&n->odom);
    tsc_safety_params_t prm = safety_params(&n->cfg);
    /* tracking (the only state that moves): the regulator ran on this pose this tick */
    tsc_safety_in_t in = {(uint32_t)n->now_us, tsc_peers_fresh_us(&timing), pose, n->reg_out.cos_heading,
                          n->reg_out.sin_heading, n->last_v_m_s, n->last_omega_rad_s, out->v_m_s, out->omega_rad_s};
    (void)tsc_safety_filter(&prm, &in, n->peers.view, n->peers.count, &n->safety);
    out->v_m_s = n->safety.v_m_s;
    out->omega_rad_s = n->safety.omega_rad_s;
    if (n->safety.active) {
        n->avoid_ticks++;
        n->avoid_episodes += was_active ? 0u : 1u;
        n->avoiding_since_status = true;
        n->avoided_since_progress = true;
    }
}

static void control(tsc_node_t *n, uint32_t period_us, tsc_node_out_t *out)
{
    out->v_m_s = 0.0f;
    out->omega_rad_s = 0.0f;
    if (n->state == TSC_NODE_STATE_TRACKING) {
        track(n, (float)period_us * 1e-6f, out);
    }
    if (n->state != TSC_NODE_STATE_TRACKING || base_fault(n, period_us)) {
        out->v_m_s = 0.0f;
        out->omega_rad_s = 0.0f;
        n->blocked = false;
    }
    n->nominal_omega_rad_s = out->omega_rad_s;
    avoid(n, out);
}

/* ---- telemetry ------------------------------------------------------------------------ */

static bool due(uint64_t *due_us, uint64_t now_us, uint16_t period_ms)
{
    if (now_us < *due_us) {
        return false;
    }
    uint64_t period_us = (uint64_t)period_ms * US_PER_MS;
    *due_us += period_us;
    if (*due_us <= now_us) {
        *due_us = now_us + period_us; /* fell behind (or first time): resynchronise */
    }
    return true;
}

static void telemetry_heartbeat(tsc_node_t *n, tsc_node_out_t *out)
{
    if (due(&n->heartbeat_due_us, n->now_us, n->cfg.heartbeat_period_ms)) {
        tsc_robot_heartbeat_msg_t hb = {
            .state = (uint8_t)n->state, .profile = (uint8_t)n->cfg.reg.profile,
            .fw_major = TSC_NODE_FW_MAJOR, .fw_minor = TSC_NODE_FW_MINOR,
            .speed_m_s = n->cfg.reg.speed_m_s, .plan_epoch = n->queue.epoch,
            .counter = n->heartbeat_counter++, .insecure = !n->secure};
        tsc_can_frame_t f;
        emit(n, out, tsc_robot_heartbeat_pack(&hb, n->cfg.node_id, &f, NULL), &f);
    }
}

/* Every refused frame: the node's own refusals and the authentication layer's (saturating). */
static uint32_t frames_refused_total(const tsc_node_t *n)
{
    uint32_t refused = n->secure ? tsc_sec_refused(&n->sec) : 0u;
    return n->frames_refused + refused < n->frames_refused ? UINT32_MAX : n->frames_refused + refused;
}

/* TSC_DIAG's signals are all integers (factor 1, offset 0): a page is filled by signal index
 * and encoded through the generic codec (no typed wrapper: it costs 420 B of flash). */
#define DIAG(raw, sig) ((raw)[TSC_DIAG_SIG_##sig - 1u])
/* Major, minor, patch and the six id parts follow each other in the DBC. */
typedef char tsc_node_diag_hw_in_order[(TSC_DIAG_SIG_HW_PATCH == TSC_DIAG_SIG_HW_MAJOR + 2u) ? 1 : -1];
typedef char tsc_node_diag_fw_in_order[(TSC_DIAG_SIG_FW_PATCH == TSC_DIAG_SIG_FW_MAJOR + 2u) ? 1 : -1];
typedef char tsc_node_diag_id_in_order[(TSC_DIAG_SIG_UNIQUE_ID5 == TSC_DIAG_SIG_UNIQUE_ID0 + 5u) ? 1 : -1];

static void emit_diag(tsc_node_t *n, tsc_node_out_t *out, const uint32_t *raw)
{
    float v[TSC_PROTO_SIGNALS_MAX];
    for (unsigned i = 0u; i < tsc_diag_desc.n_signals; i++) {
        v[i] = (float)raw[i];
    }
    tsc_can_frame_t f;
    emit(n, out, tsc_codec_encode(&tsc_diag_desc, n->cfg.node_id, v, &f, NULL), &f);
}

/* One DIAG period: the CAN and LINK pages, then one base page in turn. */
static void telemetry_diag(tsc_node_t *n, tsc_node_out_t *out)
{
    const tsc_health_t *h = &n->health;
    uint32_t raw[TSC_PROTO_SIGNALS_MAX];
    memset(raw, 0, sizeof raw);
    DIAG(raw, DIAG_PAGE) = TSC_WIRE_DIAG_PAGE_CAN;
    DIAG(raw, CAN_TX_ERRORS) = h->can_tx_errors;
    DIAG(raw, CAN_RX_ERRORS) = h->can_rx_errors;
    DIAG(raw, CAN_STATE) = h->can_state > 3u ? 3u : h->can_state;
    DIAG(raw, BUS_OFF_COUNT) = h->bus_off_count > 63u ? 63u : h->bus_off_count;
    DIAG(raw, FRAMES_REFUSED) = saturate_u16(frames_refused_total(n));
    DIAG(raw, CAN_RX_OVERRUNS) = saturate_u16(h->can_rx_overruns);
    emit_diag(n, out, raw);
    memset(raw, 0, sizeof raw);
    DIAG(raw, DIAG_PAGE) = TSC_WIRE_DIAG_PAGE_LINK;
    DIAG(raw, BASE_BYTES_DROPPED) = saturate_u16(h->base_bytes_dropped);
    DIAG(raw, BASE_RX_OVERRUNS) = saturate_u16(h->base_rx_overruns);
    DIAG(raw, BASE_RX_ERRORS) = saturate_u8(h->base_rx_errors);
    DIAG(raw, LOOP_OVERRUNS) = saturate_u16(h->loop_overruns);
    emit_diag(n, out, raw);
    /* The base pages: the versions and the 96-bit unique id in 16-bit parts, 0 until known. */
    memset(raw, 0, sizeof raw);
    const bool known = h->base_info == TSC_WIRE_BASE_INFO_IDENTIFIED;
    DIAG(raw, DIAG_PAGE) = TSC_WIRE_DIAG_PAGE_BASE + n->diag_base_page;
    DIAG(raw, BASE_INFO) = h->base_info <= TSC_WIRE_BASE_INFO_SILENT ? h->base_info : TSC_WIRE_BASE_INFO_SILENT;
    for (unsigned k = 0u; known && k < 3u; k++) {
        (&DIAG(raw, HW_MAJOR))[k] = (h->base_hardware >> (16u - 8u * k)) & 0xFFu;
        (&DIAG(raw, FW_MAJOR))[k] = (h->base_firmware >> (16u - 8u * k)) & 0xFFu;
    }
    for (unsigned k = 0u; known && k < 6u; k++) {
        (&DIAG(raw, UNIQUE_ID0))[k] = (h->base_unique_id[k / 2u] >> (16u * (k % 2u))) & 0xFFFFu;
    }
    emit_diag(n, out, raw);
    n->diag_base_page = (uint8_t)((n->diag_base_page + 1u) % 3u);
}

static void telemetry(tsc_node_t *n, tsc_node_out_t *out)
{
    tsc_can_frame_t f;
    tsc_pose_t pose = tsc_odom_pose(&n->odom);
    telemetry_heartbeat(n, out);
    if (due(&n->pose_due_us, n->now_us, n->cfg.pose_period_ms)) {
        tsc_pose_msg_t p = {.x_m = clampf(pose.x_m, -TSC_NODE_XY_LIMIT_M, TSC_NODE_XY_LIMIT_M),
                            .y_m = clampf(pose.y_m, -TSC_NODE_XY_LIMIT_M, TSC_NODE_XY_LIMIT_M),
                            .theta_rad = pose.theta_rad, .counter = n->pose_counter++};
        emit(n, out, tsc_pose_pack(&p, n->cfg.node_id, &f, NULL), &f);
    }
    if (due(&n->status_due_us, n->now_us, n->cfg.status_period_ms)) {
        tsc_node_view_t v = tsc_node_view(n);
        tsc_status_msg_t s = {
            .state = (uint8_t)v.state, .saturated = n->saturated_since_status, .detour = v.detour,
            .base_fault = v.base_fault,
            .can_error_passive = n->health.can_state >= TSC_WIRE_CAN_STATE_ERROR_PASSIVE,
            .seq = v.seq, .final = n->seq_final, .queue_depth = v.queue_depth,
            .avoiding = n->avoiding_since_status, .blocked = n->blocked,
            .alpha_rad = v.alpha_rad, .rho_m = clampf(v.rho_m, 0.0f, TSC_NODE_RHO_LIMIT_M),
            .radius_m = ceilf(n->cfg.radius_m / TSC_NODE_RADIUS_STEP_M - 1e-3f) * TSC_NODE_RADIUS_STEP_M};
        n->saturated_since_status = false;
        n->avoiding_since_status = false;
        emit(n, out, tsc_status_pack(&s, n->cfg.node_id, &f, NULL), &f);
    }
    if (due(&n->diag_due_us, n->now_us, n->cfg.diag_period_ms)) {
        telemetry_diag(n, out);
    }
}

/* ---- step ----------------------------------------------------------------------------- */

void tsc_node_step(tsc_node_t *n, uint64_t now_us, const tsc_node_in_t *in, tsc_node_out_t *out)
{
    uint32_t period_us = tsc_node_loop_period_us(n);
    out->n_tx = 0u;
    n->now_us = now_us;
    if (!n->stepped) {
        n->stepped = true;
        n->last_base_us = now_us; /* the base timeout runs from the first step */
        n->heartbeat_due_us = now_us;
        telemetry_heartbeat(n, out); /* boot-up announce, in BOOT whatever the inputs say */
    }
    n->health = in->health;
    n->base_event = in->base_event;
    if (in->has_base) {
        n->last_base_us = now_us;
        n->have_base = true;
        (void)tsc_odom_update(&n->odom, &in->base);
        if (n->state == TSC_NODE_STATE_BOOT) {
            n->state = TSC_NODE_STATE_IDLE;
        }
    }
    const size_t rx_max = tsc_node_rx_max(n);
    size_t n_rx = in->n_rx < rx_max ? in->n_rx : rx_max;
    for (size_t i = 0u; in->rx != NULL && i < n_rx; i++) {
        if (!n->secure) {
            on_frame(n, &in->rx[i], out);
            continue;
        }
        tsc_can_frame_t verified;
        if (tsc_sec_rx(&n->sec, now_us, &in->rx[i], &verified) == 1) {
            n->answer_counter = (uint16_t)n->sec.delivered_counter;
            on_frame(n, &verified, out);
        }
    }
    if (n->watchdog_armed && n->state != TSC_NODE_STATE_ESTOP && n->state != TSC_NODE_STATE_SAFE_STOP &&
        elapsed_reaches(now_us, n->last_host_heartbeat_us, n->cfg.heartbeat_timeout_ms, period_us)) {
        enter(n, TSC_NODE_STATE_SAFE_STOP);
    }
    control(n, period_us, out);
    n->last_v_m_s = out->v_m_s;
    n->last_omega_rad_s = out->omega_rad_s;
    telemetry(n, out);
    if (n->secure) {
        uint32_t syncs = n->sec.stats.syncs_sent;
        out->n_tx += tsc_sec_poll(&n->sec, now_us, &out->tx[out->n_tx], TSC_NODE_TX_MAX - out->n_tx);
        if (n->sec.stats.syncs_sent != syncs) {
            n->heartbeat_due_us = now_us; /* whoever just learnt our freshness hears us next step */
        }
    }
}

size_t tsc_node_rx_max(const tsc_node_t *n)
{
    return n->secure ? TSC_NODE_RX_MAX : TSC_NODE_RX_MSGS;
}

tsc_profile_t tsc_node_profile(const tsc_node_t *n)
{
    return n->cfg.reg.profile;
}

tsc_node_view_t tsc_node_view(const tsc_node_t *n)
{
    tsc_node_view_t v;
    v.state = n->state;
    v.pose = tsc_odom_pose(&n->odom);
    bool tracking = n->state == TSC_NODE_STATE_TRACKING;
    v.alpha_rad = tracking ? n->reg_out.alpha_rad : 0.0f;
    v.rho_m = tracking ? n->reg_out.rho_m : distance_to_target(n, &v.pose);
    v.omega_rad_s = n->last_omega_rad_s;
    v.saturated = tracking && n->reg_out.saturated;
    v.detour = tracking && n->reg_out.mode == TSC_REG_MODE_RUN_OUT;
    v.base_fault = base_fault(n, tsc_node_loop_period_us(n));
    v.have_target = n->have_target;
    v.target = n->reg.target;
    v.seq = n->seq;
    v.epoch = n->queue.epoch;
    v.queue_depth = n->queue.count;
    v.frames_refused = frames_refused_total(n);
    v.encode_errors = n->encode_errors;
    v.answers_dropped = n->answers_dropped;
    v.secure = n->secure;
    if (n->secure) {
        v.sec = n->sec.stats;
    } else {
        memset(&v.sec, 0, sizeof v.sec);
    }
    v.peers = n->peers.count;
    v.avoiding = n->safety.active;
    v.blocked = n->blocked;
    v.avoid_ticks = n->avoid_ticks;
    v.avoid_episodes = n->avoid_episodes;
    v.nearest_peer = n->safety.nearest_node;
    v.nearest_h_m = n->safety.nearest_h_m;
    return v;
}
