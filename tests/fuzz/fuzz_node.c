/* Fuzz target: the robot node's CAN frame handling (firmware/core/tsc_node.h).
 *
 * The input is a program: a 4-byte header picks the start configuration, then each op either
 * queues a CAN frame (raw bytes with a real or random id, or a well-formed command built from
 * the input) or runs loop steps with a base sample from a small kinematic plant that drives
 * the node's own commands (so waypoints are really reached), with optional encoder glitches,
 * base events, missing samples, time gaps and health figures (the base's identity too).
 *
 * After every step the target checks, beside ASan/UBSan:
 *   - n_tx <= TSC_NODE_TX_MAX; every sent frame is a robot-to-host message of this node that
 *     decodes with the codec; the first step announces with a heartbeat in State BOOT;
 *   - every command frame addressed to the node among the first tsc_node_rx_max of the step
 *     gets exactly one answer (TSC_ACK or TSC_WAYPOINT_ACK), as tsc_node.h promises;
 *   - the base command: v is 0 or the configured speed (or between them on the Kobuki's
 *     final-leg braking ramp; or, when the safety filter changed it for a peer, between
 *     minus half the speed and the speed), |omega| <= the profile's omega_max at that v (the wheel limit),
 *     both 0 outside TRACKING, on a base event, after base_timeout_ms without a base sample
 *     and after heartbeat_timeout_ms without a host heartbeat once the watchdog is armed;
 *   - ESTOP exactly when a well-formed STOP (for this node or all) was not yet CLEARed;
 *   - no NaN or infinity in the view or the command; queue depth <= TSC_WPQ_CAPACITY; no
 *     telemetry encode error;
 *   - waypoints run in seq order within a plan epoch and none runs twice: whenever a new one
 *     starts (TRACKING entered again, or the queue popped) its seq is above every seq run
 *     before in that epoch, and otherwise the seq stays.
 */
#include <math.h>
#include <string.h>

#include "core/tsc_node.h"
#include "fuzz_util.h"

#define RX_PENDING_MAX (TSC_NODE_RX_MAX + 8u) /* more than one step reads: the rest is ignored */
#define MAX_STEPS 4096u
#define KOBUKI_TICK_RAD 0.002436916871363930
#define WHEEL_RADIUS_M 0.035
#define WHEELBASE_M 0.230
#define PI 3.14159265358979323846

/* What the target knows independently of the node, from the frames it sent and the times. */
typedef struct {
    bool estop_latched;
    bool watchdog_armed;
    uint64_t last_heartbeat_us;
    uint64_t last_base_us;
    bool stepped;
    uint16_t epoch;          /* plan epoch seen in the view; a change starts a new record */
    int last_seq;            /* highest seq run in this epoch, -1 for none */
    bool was_tracking;
    uint8_t depth;           /* queue depth after the last step */
} model_t;

/* What one step sent, as far as the checks need it. */
typedef struct {
    unsigned answers;        /* TSC_ACK and TSC_WAYPOINT_ACK frames */
    unsigned queued;         /* TSC_WAYPOINT_ACK frames with Result OK */
} sent_t;

/* The robot: a unicycle integrating the node's command, reporting Kobuki ticks and gyro. */
typedef struct {
    double x_m, y_m, theta_rad;
    double left_ticks, right_ticks;
} plant_t;

typedef struct {
    tsc_node_t node;
    tsc_node_out_t out;
    uint64_t now_us;
    tsc_can_frame_t rx[RX_PENDING_MAX];
    size_t n_rx;
    unsigned steps;
    model_t model;
    plant_t plant;
    uint16_t glitch_left, glitch_right; /* encoder offsets injected by glitches */
} rig_t;

static rig_t rig;

/* ---- frames -------------------------------------------------------------------------- */

static void queue_frame(const tsc_can_frame_t *f)
{
    if (rig.n_rx < RX_PENDING_MAX) {
        rig.rx[rig.n_rx++] = *f;
    }
}

static uint8_t pick_node(fuzz_in_t *in, uint8_t who)
{
    switch (who & 3u) {
    case 1u: return TSC_NODE_BROADCAST;
    case 2u: return (uint8_t)(fuzz_u8(in) & TSC_CAN_NODE_MASK);
    default: return rig.node.cfg.node_id;
    }
}

/* Any bytes: a real message id (own, broadcast or another node) or a random one. */
static void op_raw(fuzz_in_t *in)
{
    tsc_can_frame_t f;
    const uint8_t sel = fuzz_u8(in);
    uint8_t dlc_nominal = 8u;
    if (sel < 0xC0u) {
        const tsc_codec_msg_t *m = tsc_proto_messages[sel % TSC_PROTO_MESSAGE_COUNT];
        const uint8_t node = pick_node(in, (uint8_t)(sel >> 6));
        f.id = (uint32_t)m->id + (m->per_node ? node : 0u);
        dlc_nominal = m->dlc;
    } else {
        f.id = fuzz_u16(in) & TSC_CAN_ID_MAX;
    }
    const uint8_t fl = fuzz_u8(in);
    f.flags = fl >= 0xF0u ? (uint8_t)(fl & 0x07u) : 0u;
    const uint8_t d = fuzz_u8(in);
    f.dlc = d < 0xC0u ? dlc_nominal : (uint8_t)(d % (TSC_CAN_MAX_DLC + 1u));
    for (unsigned i = 0; i < TSC_CAN_MAX_DLC; i++) {
        f.data[i] = fuzz_u8(in);
    }
    queue_frame(&f);
}

static float byte_m(uint8_t b)
{
    return (float)(int8_t)b * 0.02f; /* +-2.56 m, on the codec's 1 mm grid */
}

static void op_waypoint(fuzz_in_t *in)
{
    tsc_waypoint_msg_t m;
    m.plan_epoch = fuzz_u8(in); /* a small epoch space: repeats, stale and newer epochs */
    const uint8_t s = fuzz_u8(in);
    m.seq = (uint8_t)(s & 0x7Fu);
    m.final = (s & 0x80u) != 0u;
    m.x_m = byte_m(fuzz_u8(in));
    m.y_m = byte_m(fuzz_u8(in));
    tsc_can_frame_t f;
    if (tsc_waypoint_pack(&m, rig.node.cfg.node_id, &f, NULL) == TSC_CODEC_OK) {
        queue_frame(&f);
    }
}

static float span(uint8_t b, float lo, float hi)
{
    return lo + (hi - lo) * (float)b / 255.0f;
}

/* A configuration page with values mostly inside the DBC ranges (the node may still refuse). */
static void op_config(fuzz_in_t *in)
{
    static const uint16_t rates[] = {10u, 50u, 100u, 200u, 1000u};
    tsc_config_msg_t m;
    memset(&m, 0, sizeof m);
    const uint8_t b = fuzz_u8(in);
    m.page = (uint8_t)(b & 3u);
    const uint8_t node = pick_node(in, (uint8_t)(b >> 2));
    m.speed_m_s = span(fuzz_u8(in), 0.001f, 0.7f);
    m.profile = (uint8_t)(b >> 4 & 1u);
    m.omega_max_rad_s = span(fuzz_u8(in), 0.0f, 8.0f);
    m.loop_rate_hz = rates[fuzz_u8(in) % 5u];
    m.p = span(fuzz_u8(in), 0.5f, 1.0f);
    m.q = span(fuzz_u8(in), 1.0f, 10.0f);
    m.k_1_s = span(fuzz_u8(in), 0.0f, 50.0f);
    m.eta = span(fuzz_u8(in), 0.0f, 1.0f);
    m.arrival_radius_m = span(fuzz_u8(in), 0.001f, 1.0f);
    m.heartbeat_timeout_ms = (uint16_t)(50u + 20u * fuzz_u8(in));
    m.pose_period_ms = (uint16_t)(10u + 4u * fuzz_u8(in));
    m.status_period_ms = (uint16_t)(10u + 4u * fuzz_u8(in));
    m.heartbeat_period_ms = (uint16_t)(50u + 4u * fuzz_u8(in));
    tsc_can_frame_t f;
    if (tsc_config_pack(&m, node, &f, NULL) == TSC_CODEC_OK) {
        queue_frame(&f);
    }
}

static void op_estop(fuzz_in_t *in)
{
    const uint8_t b = fuzz_u8(in);
    tsc_estop_msg_t m = {.command = (b & 1u) ? TSC_WIRE_COMMAND_STOP : TSC_WIRE_COMMAND_CLEAR,
                         .target_node = pick_node(in, (uint8_t)(b >> 1))};
    tsc_can_frame_t f;
    if (tsc_estop_pack(&m, &f, NULL) == TSC_CODEC_OK) {
        queue_frame(&f);
    }
}

static void op_heartbeat(fuzz_in_t *in)
{
    tsc_host_heartbeat_msg_t m = {.plan_epoch = fuzz_u8(in), .counter = fuzz_u8(in),
                                  .host_state = (uint8_t)(fuzz_u8(in) % 5u)};
    tsc_can_frame_t f;
    if (tsc_host_heartbeat_pack(&m, &f, NULL) == TSC_CODEC_OK) {
        queue_frame(&f);
    }
}

static void op_pose_fix(fuzz_in_t *in)
{
    const uint8_t b = fuzz_u8(in);
    tsc_pose_fix_msg_t m = {.x_m = byte_m(fuzz_u8(in)), .y_m = byte_m(fuzz_u8(in)),
                            .theta_rad = (float)(int8_t)fuzz_u8(in) * 0.0245f,
                            .theta_valid = (b & 1u) != 0u,
                            .weight = (b & 2u) ? 1.0f : span(fuzz_u8(in), 0.01f, 1.0f)};
    tsc_can_frame_t f;
    if (tsc_pose_fix_pack(&m, pick_node(in, (uint8_t)(b >> 2)), &f, NULL) == TSC_CODEC_OK) {
        queue_frame(&f);
    }
}

/* ---- the oracle for one received frame ----------------------------------------------- */

/* Whether the node must answer f (tsc_node.h: every command frame addressed to it), and what
 * a well-formed frame does to the model. */
static unsigned expect_frame(const tsc_can_frame_t *f)
{
    const uint8_t me = rig.node.cfg.node_id;
    const tsc_codec_msg_t *msg = tsc_proto_find(f->id, f->flags);
    if (msg == NULL) {
        return 0u;
    }
    const uint8_t node = msg->per_node ? (uint8_t)(f->id & TSC_CAN_NODE_MASK) : TSC_NODE_BROADCAST;
    if (msg == &tsc_estop_desc) {
        tsc_estop_msg_t m;
        if (tsc_estop_unpack(f, &m, NULL) != TSC_CODEC_OK) {
            return 1u; /* refused with TSC_ACK, not acted on */
        }
        if (m.target_node != TSC_NODE_BROADCAST && m.target_node != me) {
            return 0u;
        }
        rig.model.estop_latched = m.command == TSC_WIRE_COMMAND_STOP;
        return 1u;
    }
    if (msg == &tsc_host_heartbeat_desc) {
        tsc_host_heartbeat_msg_t m;
        if (tsc_host_heartbeat_unpack(f, &m, NULL) == TSC_CODEC_OK) {
            rig.model.watchdog_armed = true;
            rig.model.last_heartbeat_us = rig.now_us;
        }
        return 0u;
    }
    if (msg == &tsc_waypoint_desc) {
        return node == me ? 1u : 0u;
    }
    if (msg == &tsc_config_desc) {
        return (node == me || node == TSC_NODE_BROADCAST) ? 1u : 0u;
    }
    if (msg == &tsc_pose_fix_desc && node == me) {
        tsc_pose_fix_msg_t m;
        return tsc_pose_fix_unpack(f, &m, NULL, NULL) != TSC_CODEC_OK ? 1u : 0u;
    }
    return 0u;
}

/* ---- invariants ------------------------------------------------------------------------ */

static bool is_robot_message(const tsc_codec_msg_t *m)
{
    return m == &tsc_waypoint_ack_desc || m == &tsc_ack_desc || m == &tsc_status_desc ||
           m == &tsc_pose_desc || m == &tsc_diag_desc || m == &tsc_robot_heartbeat_desc;
}

static sent_t check_sent(bool first_step)
{
    const uint8_t me = rig.node.cfg.node_id;
    sent_t sent = {0u, 0u};
    bool announced = false;
    FUZZ_CHECK(rig.out.n_tx <= TSC_NODE_TX_MAX, "n_tx %zu", rig.out.n_tx);
    for (size_t i = 0; i < rig.out.n_tx; i++) {
        const tsc_can_frame_t *f = &rig.out.tx[i];
        const tsc_codec_msg_t *m = tsc_proto_find(f->id, f->flags);
        FUZZ_CHECK(m != NULL && is_robot_message(m), "sent id 0x%03x flags %u",
                   (unsigned)f->id, f->flags);
        float values[TSC_PROTO_SIGNALS_MAX];
        uint8_t node = 0xFFu;
        tsc_codec_fault_t fault = {NULL, 0u};
        const int rc = tsc_codec_decode(m, f, values, &node, &fault);
        FUZZ_CHECK(rc == TSC_CODEC_OK, "sent %s does not decode: %s (signal %u)", m->name,
                   tsc_codec_strerror(rc), fault.signal);
        FUZZ_CHECK(node == me, "sent %s as node %u, I am %u", m->name, node, me);
        sent.answers += (m == &tsc_ack_desc || m == &tsc_waypoint_ack_desc) ? 1u : 0u;
        sent.queued += (m == &tsc_waypoint_ack_desc &&
                        values[TSC_WAYPOINT_ACK_SIG_RESULT - 1u] == (float)TSC_WIRE_RESULT_OK) ? 1u : 0u;
        if (m == &tsc_robot_heartbeat_desc &&
            values[TSC_ROBOT_HEARTBEAT_SIG_STATE - 1u] == (float)TSC_WIRE_STATE_BOOT) {
            announced = true;
        }
        if (m == &tsc_diag_desc && values[TSC_DIAG_SIG_DIAG_PAGE - 1u] == (float)TSC_WIRE_DIAG_PAGE_BASE &&
            values[TSC_DIAG_SIG_BASE_INFO - 1u] != (float)TSC_WIRE_BASE_INFO_IDENTIFIED) {
            FUZZ_CHECK(values[TSC_DIAG_SIG_HW_MAJOR - 1u] == 0.0f && values[TSC_DIAG_SIG_FW_PATCH - 1u] == 0.0f,
                       "versions sent for a base that is not identified");
        }
    }
    FUZZ_CHECK(!first_step || announced, "first step sent no boot-up heartbeat");
    return sent;
}

static bool finite_view(const tsc_node_view_t *v)
{
    return isfinite(v->pose.x_m) && isfinite(v->pose.y_m) && isfinite(v->pose.theta_rad) &&
           isfinite(v->alpha_rad) && isfinite(v->rho_m) && isfinite(v->omega_rad_s) &&
           isfinite(v->target.x_m) && isfinite(v->target.y_m);
}

static bool elapsed(uint64_t since_us, uint32_t limit_ms)
{
    return rig.now_us - since_us >= (uint64_t)limit_ms * 1000u;
}

static void check_command(const tsc_node_view_t *v, bool base_event)
{
    const tsc_node_config_t *cfg = &rig.node.cfg;
    const float vel = rig.out.v_m_s, w = rig.out.omega_rad_s;
    const float speed = cfg->reg.speed_m_s;
    /* The Kobuki brakes on the final leg: a lower v there, and the turn authority of that v.
     * The safety filter (a peer's pose heard) slows down, or backs off at up to half the
     * cruise speed (firmware/core/README.md, "Safety filter"). */
    const bool braking = cfg->reg.profile == TSC_PROFILE_KOBUKI && rig.node.seq_final;
    const bool avoiding = v->avoiding && vel >= -0.5f * speed && vel <= speed;
    const float w_max = tsc_reg_omega_max_rad_s(cfg->reg.profile, vel != 0.0f ? fabsf(vel) : speed,
                                                cfg->reg.omega_max_rad_s);
    FUZZ_CHECK(isfinite(vel) && isfinite(w), "command v %g omega %g", (double)vel, (double)w);
    FUZZ_CHECK(vel == 0.0f || vel == speed || (braking && vel > 0.0f && vel < speed) || avoiding,
               "v %.9g, configured %.9g%s%s", (double)vel, (double)speed,
               braking ? " (braking)" : "", v->avoiding ? " (avoiding)" : "");
    FUZZ_CHECK(fabsf(w) <= w_max, "|omega| %.9g > omega_max %.9g at v %.9g", (double)w,
               (double)w_max, (double)vel);
    const bool moving = vel != 0.0f || w != 0.0f;
    FUZZ_CHECK(!moving || v->state == TSC_NODE_STATE_TRACKING, "moving in state %s",
               tsc_wire_state_name((unsigned)v->state));
    FUZZ_CHECK(!moving || !base_event, "moving during a base event");
    FUZZ_CHECK(!moving || !elapsed(rig.model.last_base_us, cfg->base_timeout_ms),
               "moving %llu us after the last base sample (timeout %u ms)",
               (unsigned long long)(rig.now_us - rig.model.last_base_us), cfg->base_timeout_ms);
    const bool starved = rig.model.watchdog_armed &&
                         elapsed(rig.model.last_heartbeat_us, cfg->heartbeat_timeout_ms);
    FUZZ_CHECK(!starved || v->state == TSC_NODE_STATE_SAFE_STOP || v->state == TSC_NODE_STATE_ESTOP,
               "state %s %llu us after the last host heartbeat (timeout %u ms)",
               tsc_wire_state_name((unsigned)v->state),
               (unsigned long long)(rig.now_us - rig.model.last_heartbeat_us),
               cfg->heartbeat_timeout_ms);
}

/* Seq order within an epoch: a waypoint starts only above every seq run before. A new one
 * starts when the node (re)enters TRACKING or when the queue lost items (depth before, plus
 * those queued this step, above the depth now); otherwise the same one goes on. */
static void check_order(const tsc_node_view_t *v, unsigned queued)
{
    model_t *m = &rig.model;
    if (v->epoch != m->epoch) {
        m->epoch = v->epoch;
        m->last_seq = -1;
        m->was_tracking = false;
    }
    if (v->state == TSC_NODE_STATE_TRACKING) {
        const bool resumed = !m->was_tracking;
        const bool popped = (unsigned)m->depth + queued > v->queue_depth;
        FUZZ_CHECK((resumed || popped) ? (int)v->seq > m->last_seq : (int)v->seq == m->last_seq,
                   "epoch %u: seq %u runs after seq %d (%s)", v->epoch, v->seq, m->last_seq,
                   resumed ? "tracking resumed" : popped ? "a waypoint was popped" : "same waypoint");
        m->last_seq = v->seq;
    }
    m->was_tracking = v->state == TSC_NODE_STATE_TRACKING;
    m->depth = v->queue_depth;
}

/* ---- steps ----------------------------------------------------------------------------- */

static tsc_odom_sample_t plant_sample(bool gyro)
{
    const plant_t *p = &rig.plant;
    tsc_odom_sample_t s;
    s.left_ticks = (uint16_t)((uint16_t)(int64_t)llround(p->left_ticks) + rig.glitch_left);
    s.right_ticks = (uint16_t)((uint16_t)(int64_t)llround(p->right_ticks) + rig.glitch_right);
    s.has_gyro = gyro;
    const double deg = fmod(p->theta_rad * 180.0 / PI + 540.0, 360.0) - 180.0;
    s.gyro_cdeg = (int16_t)lround(deg * 100.0);
    return s;
}

static void plant_move(double dt_s)
{
    plant_t *p = &rig.plant;
    const double v = (double)rig.out.v_m_s, w = (double)rig.out.omega_rad_s;
    const double per_tick = WHEEL_RADIUS_M * KOBUKI_TICK_RAD;
    p->left_ticks = fmod(p->left_ticks + (v - w * WHEELBASE_M / 2.0) * dt_s / per_tick, 65536.0);
    p->right_ticks = fmod(p->right_ticks + (v + w * WHEELBASE_M / 2.0) * dt_s / per_tick, 65536.0);
    p->x_m += v * dt_s * cos(p->theta_rad + w * dt_s / 2.0);
    p->y_m += v * dt_s * sin(p->theta_rad + w * dt_s / 2.0);
    p->theta_rad = remainder(p->theta_rad + w * dt_s, 2.0 * PI);
}

static void one_step(const tsc_node_in_t *in, uint64_t dt_us)
{
    const bool first = rig.steps == 0u;
    rig.now_us += dt_us;
    if (!rig.model.stepped || in->has_base) {
        rig.model.last_base_us = rig.now_us; /* the base timeout runs from the first step */
    }
    rig.model.stepped = true;
    unsigned expected = 0u;
    const size_t rx_max = tsc_node_rx_max(&rig.node);
    const size_t n_read = in->n_rx < rx_max ? in->n_rx : rx_max;
    for (size_t i = 0; i < n_read; i++) {
        expected += expect_frame(&in->rx[i]);
    }
    tsc_node_step(&rig.node, rig.now_us, in, &rig.out);
    rig.steps++;
    const tsc_node_view_t v = tsc_node_view(&rig.node);
    const sent_t sent = check_sent(first);
    FUZZ_CHECK(sent.answers == expected, "%u answers to %u frames that need one", sent.answers,
               expected);
    FUZZ_CHECK(finite_view(&v), "view: pose %g %g %g alpha %g rho %g omega %g target %g %g",
               (double)v.pose.x_m, (double)v.pose.y_m, (double)v.pose.theta_rad,
               (double)v.alpha_rad, (double)v.rho_m, (double)v.omega_rad_s,
               (double)v.target.x_m, (double)v.target.y_m);
    FUZZ_CHECK(v.queue_depth <= TSC_WPQ_CAPACITY, "queue depth %u", v.queue_depth);
    FUZZ_CHECK(v.encode_errors == 0u, "%u telemetry encode errors", (unsigned)v.encode_errors);
    FUZZ_CHECK((v.state == TSC_NODE_STATE_ESTOP) == rig.model.estop_latched, "state %s, estop %s",
               tsc_wire_state_name((unsigned)v.state),
               rig.model.estop_latched ? "latched" : "clear");
    check_command(&v, in->base_event);
    check_order(&v, sent.queued);
    plant_move((double)dt_us * 1e-6);
}

static void op_steps(fuzz_in_t *in, uint8_t op)
{
    const unsigned count = 1u + (op >> 3 & 31u);
    const uint8_t fl = fuzz_u8(in);
    tsc_node_in_t step_in;
    memset(&step_in, 0, sizeof step_in);
    step_in.base_event = (fl & 0x02u) != 0u;
    if (fl & 0x10u) { /* a corrupted or reset encoder reading */
        rig.glitch_left = (uint16_t)(rig.glitch_left + fuzz_u16(in));
        rig.glitch_right = (uint16_t)(rig.glitch_right + fuzz_u16(in));
    }
    if (fl & 0x20u) {
        step_in.health.can_tx_errors = fuzz_u8(in);
        step_in.health.can_rx_errors = fuzz_u8(in);
        step_in.health.can_state = fuzz_u8(in);
        step_in.health.bus_off_count = fuzz_u32(in);
        step_in.health.base_bytes_dropped = fuzz_u32(in);
        step_in.health.loop_overruns = fuzz_u32(in);
        step_in.health.can_rx_overruns = fuzz_u32(in);
        step_in.health.base_rx_overruns = fuzz_u32(in);
        step_in.health.base_rx_errors = fuzz_u32(in);
        step_in.health.base_info = fuzz_u8(in); /* any value: the node clamps it */
        step_in.health.base_hardware = fuzz_u32(in);
        step_in.health.base_firmware = fuzz_u32(in);
        step_in.health.base_unique_id[fuzz_u8(in) % 3u] = fuzz_u32(in);
    }
    const uint64_t period_us = tsc_node_loop_period_us(&rig.node);
    uint64_t dt_us = (fl & 0x08u) ? 10000u * (1u + (uint64_t)fuzz_u8(in)) : period_us;
    for (unsigned k = 0; k < count && rig.steps < MAX_STEPS; k++) {
        step_in.rx = k == 0u ? rig.rx : NULL;
        step_in.n_rx = k == 0u ? rig.n_rx : 0u;
        step_in.has_base = (fl & 0x01u) == 0u;
        step_in.base = plant_sample((fl & 0x04u) == 0u);
        one_step(&step_in, dt_us);
        dt_us = tsc_node_loop_period_us(&rig.node); /* a configuration may change the rate */
    }
    rig.n_rx = 0u;
}

/* ---- entry ---------------------------------------------------------------------------- */

static void boot(fuzz_in_t *in)
{
    static const float speeds[] = {0.2f, 0.05f, 0.4f, 0.569f};
    static const uint16_t rates[] = {100u, 10u, 50u, 1000u};
    memset(&rig, 0, sizeof rig);
    const uint8_t id = fuzz_u8(in), b = fuzz_u8(in);
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, (uint8_t)(1u + id % TSC_NODE_ID_MAX));
    cfg.reg.speed_m_s = speeds[b & 3u];
    cfg.loop_rate_hz = rates[b >> 2 & 3u];
    if (b & 0x10u) {
        cfg.reg.profile = TSC_PROFILE_UNICYCLE;
        cfg.reg.omega_max_rad_s = 1.0f + (float)(b >> 5);
    }
    cfg.start_pose.x_m = byte_m(fuzz_u8(in));
    cfg.start_pose.theta_rad = (float)(int8_t)fuzz_u8(in) * 0.0245f;
    if (tsc_node_init(&rig.node, &cfg) != TSC_NODE_OK) {
        tsc_node_config_default(&cfg, cfg.node_id);
        FUZZ_CHECK(tsc_node_init(&rig.node, &cfg) == TSC_NODE_OK, "default refused");
    }
    rig.plant.x_m = (double)cfg.start_pose.x_m;
    rig.plant.theta_rad = (double)cfg.start_pose.theta_rad;
    rig.now_us = (uint64_t)(b >> 7) << 40; /* also far from zero */
    rig.model.last_seq = -1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_in_t in = fuzz_in(data, size);
    boot(&in);
    while (!fuzz_done(&in) && rig.steps < MAX_STEPS) {
        const uint8_t op = fuzz_u8(&in);
        switch (op & 7u) {
        case 0u: op_raw(&in); break;
        case 1u: op_waypoint(&in); break;
        case 2u: op_config(&in); break;
        case 3u: op_estop(&in); break;
        case 4u: op_heartbeat(&in); break;
        case 5u: op_pose_fix(&in); break;
        default: op_steps(&in, op); break;
        }
    }
    return 0;
}
