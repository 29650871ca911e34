/* The robot node: every state transition, the watchdog, the estop latch, the queue rules and
 * every nack reason, driven through CAN frames and a small unicycle base in the loop. */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/tsc_node.h"
#include "tsc_check.h"

#define NODE_ID 5u
#define PERIOD_US 10000u /* 100 Hz */
#define ARRIVAL_M ((double)TSC_REG_DEFAULT_ARRIVAL_M)
#define KOBUKI_TICK_RAD 0.002436916871363930
#define WHEEL_RADIUS_M 0.035
#define WHEELBASE_M 0.230
#define PI 3.14159265358979323846

/* A node with a kinematic unicycle base that reports Kobuki-style encoder ticks and gyro. */
typedef struct {
    tsc_node_t node;
    tsc_node_out_t out;
    uint64_t now_us;
    double x, y, theta;          /* true pose */
    double left_ticks, right_ticks;
    bool base_alive;
    bool base_event;
    tsc_health_t health;    /* what the port and driver report */
    tsc_can_frame_t rx[2 * TSC_NODE_RX_MAX];
    size_t n_rx;
} rig_t;

static rig_t rig;

static void rig_init(const tsc_node_config_t *cfg)
{
    memset(&rig, 0, sizeof rig);
    ck_assert_int_eq(tsc_node_init(&rig.node, cfg), TSC_NODE_OK);
    rig.x = cfg->start_pose.x_m;
    rig.y = cfg->start_pose.y_m;
    rig.theta = cfg->start_pose.theta_rad;
    rig.base_alive = true;
}

static void rig_default(void)
{
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, NODE_ID);
    rig_init(&cfg);
}

static void queue_rx(const tsc_can_frame_t *f)
{
    ck_assert_uint_lt(rig.n_rx, 2u * TSC_NODE_RX_MAX);
    rig.rx[rig.n_rx++] = *f;
}

/* One loop step, then the base integrates the command over the period. */
static void rig_step(void)
{
    tsc_node_in_t in;
    memset(&in, 0, sizeof in);
    in.rx = rig.rx;
    in.n_rx = rig.n_rx;
    in.has_base = rig.base_alive;
    in.base.left_ticks = (uint16_t)(int64_t)llround(rig.left_ticks);
    in.base.right_ticks = (uint16_t)(int64_t)llround(rig.right_ticks);
    in.base.has_gyro = true;
    double deg = fmod(rig.theta * 180.0 / PI + 540.0, 360.0) - 180.0;
    in.base.gyro_cdeg = (int16_t)lround(deg * 100.0);
    in.base_event = rig.base_event;
    in.health = rig.health;
    tsc_node_step(&rig.node, rig.now_us, &in, &rig.out);
    rig.n_rx = 0;
    ck_assert_uint_le(rig.out.n_tx, TSC_NODE_TX_MAX);
    double dt = PERIOD_US * 1e-6, v = rig.out.v_m_s, w = rig.out.omega_rad_s;
    double half = WHEELBASE_M / 2.0, per_tick = WHEEL_RADIUS_M * KOBUKI_TICK_RAD;
    rig.left_ticks += (v - w * half) * dt / per_tick;
    rig.right_ticks += (v + w * half) * dt / per_tick;
    if (fabs(w) < 1e-9) {
        rig.x += v * dt * cos(rig.theta);
        rig.y += v * dt * sin(rig.theta);
    } else {
        double th1 = rig.theta + w * dt;
        rig.x += v / w * (sin(th1) - sin(rig.theta));
        rig.y -= v / w * (cos(th1) - cos(rig.theta));
        rig.theta = th1;
    }
    rig.now_us += PERIOD_US;
}

static void rig_run_ms(unsigned ms)
{
    for (unsigned i = 0; i < ms * 1000u / PERIOD_US; i++) {
        rig_step();
    }
}

/* The last frame of a message this step; NULL if none. */
static const tsc_can_frame_t *sent(const tsc_codec_msg_t *msg)
{
    const tsc_can_frame_t *found = NULL;
    for (size_t i = 0; i < rig.out.n_tx; i++) {
        if (tsc_codec_matches(msg, rig.out.tx[i].id, rig.out.tx[i].flags)) {
            found = &rig.out.tx[i];
        }
    }
    return found;
}

static size_t count_sent(const tsc_codec_msg_t *msg)
{
    size_t k = 0;
    for (size_t i = 0; i < rig.out.n_tx; i++) {
        k += tsc_codec_matches(msg, rig.out.tx[i].id, rig.out.tx[i].flags);
    }
    return k;
}

static void send_heartbeat(void)
{
    tsc_host_heartbeat_msg_t hb = {.plan_epoch = 1u, .counter = 0u, .host_state = TSC_WIRE_HOST_STATE_DEPLOYING};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_host_heartbeat_pack(&hb, &f, NULL), TSC_CODEC_OK);
    queue_rx(&f);
}

static void send_waypoint_to(uint8_t node, uint16_t epoch, uint8_t seq, bool final, float x, float y)
{
    tsc_waypoint_msg_t wp = {.plan_epoch = epoch, .seq = seq, .final = final, .x_m = x, .y_m = y};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_waypoint_pack(&wp, node, &f, NULL), TSC_CODEC_OK);
    queue_rx(&f);
}

static void send_waypoint(uint16_t epoch, uint8_t seq, bool final, float x, float y)
{
    send_waypoint_to(NODE_ID, epoch, seq, final, x, y);
}

static void send_estop(uint8_t command, uint8_t target)
{
    tsc_estop_msg_t e = {.command = command, .target_node = target};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_estop_pack(&e, &f, NULL), TSC_CODEC_OK);
    queue_rx(&f);
}

static void send_config(uint8_t node, const tsc_config_msg_t *c)
{
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_config_pack(c, node, &f, NULL), TSC_CODEC_OK);
    queue_rx(&f);
}

static tsc_waypoint_ack_msg_t last_waypoint_ack(void)
{
    const tsc_can_frame_t *f = sent(&tsc_waypoint_ack_desc);
    ck_assert_msg(f != NULL, "no TSC_WAYPOINT_ACK sent");
    tsc_waypoint_ack_msg_t a;
    uint8_t node = 0;
    ck_assert_int_eq(tsc_waypoint_ack_unpack(f, &a, &node, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(node, NODE_ID);
    return a;
}

static tsc_ack_msg_t last_ack(void)
{
    const tsc_can_frame_t *f = sent(&tsc_ack_desc);
    ck_assert_msg(f != NULL, "no TSC_ACK sent");
    tsc_ack_msg_t a;
    uint8_t node = 0;
    ck_assert_int_eq(tsc_ack_unpack(f, &a, &node, NULL), TSC_CODEC_OK);
    return a;
}

static tsc_node_state_t state(void)
{
    return tsc_node_view(&rig.node).state;
}

/* Boot, become idle, arm the watchdog. */
static void rig_ready(void)
{
    rig_default();
    send_heartbeat();
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
}

/* Keeps the host heartbeat going while running. */
static void run_with_heartbeat_ms(unsigned ms)
{
    for (unsigned t = 0; t < ms; t += 100u) {
        send_heartbeat();
        rig_run_ms(100u);
    }
}

/* Constant speed while tracking, except the Kobuki's braking ramp near the final target. */
static void assert_cruise_or_braking(double final_x, double final_y, double speed)
{
    double rho = hypot(final_x - rig.x, final_y - rig.y);
    double brake = sqrt(2.0 * 0.25 * rho);
    if (brake >= speed + 0.01) {
        ck_assert_float_eq_tol(rig.out.v_m_s, (float)speed, 1e-6f);
    } else {
        ck_assert(rig.out.v_m_s > 0.0f && rig.out.v_m_s <= (float)speed);
        ck_assert_double_le(fabs(rig.out.v_m_s - fmin(brake, speed)), 0.02);
    }
}

/* ---- states --------------------------------------------------------------------------- */

START_TEST(boot_announces_then_idle_on_first_base_sample)
{
    rig_default();
    rig.base_alive = false;
    rig_step();
    ck_assert_uint_eq(count_sent(&tsc_robot_heartbeat_desc), 1u);
    const tsc_can_frame_t *hb = sent(&tsc_robot_heartbeat_desc);
    ck_assert_ptr_nonnull(hb);
    tsc_robot_heartbeat_msg_t m;
    uint8_t node = 0;
    ck_assert_int_eq(tsc_robot_heartbeat_unpack(hb, &m, &node, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(m.state, TSC_WIRE_STATE_BOOT);
    ck_assert_uint_eq(node, NODE_ID);
    ck_assert_uint_eq(m.fw_major, TSC_NODE_FW_MAJOR);
    ck_assert_float_eq_tol(m.speed_m_s, 0.2f, 1e-6f);
    send_waypoint(1, 0, true, 1.0f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_NOT_READY);
    ck_assert_int_eq(state(), TSC_NODE_STATE_BOOT);
    rig.base_alive = true;
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
}
END_TEST

START_TEST(releases_return_to_boot_without_a_base)
{
    rig_default();
    rig.base_alive = false;
    send_estop(TSC_WIRE_COMMAND_STOP, TSC_NODE_BROADCAST);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_ESTOP);
    send_estop(TSC_WIRE_COMMAND_CLEAR, TSC_NODE_BROADCAST);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_BOOT);
    send_heartbeat();
    rig_step();
    rig_run_ms(1500); /* watchdog trips */
    ck_assert_int_eq(state(), TSC_NODE_STATE_SAFE_STOP);
    send_heartbeat();
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_BOOT);
    rig.base_alive = true;
    send_heartbeat();
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
}
END_TEST

START_TEST(boot_announce_comes_first_even_with_a_base)
{
    rig_default();
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
    ck_assert_uint_eq(count_sent(&tsc_robot_heartbeat_desc), 1u);
    tsc_robot_heartbeat_msg_t m;
    uint8_t node = 0;
    ck_assert_int_eq(tsc_robot_heartbeat_unpack(sent(&tsc_robot_heartbeat_desc), &m, &node, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(m.state, TSC_WIRE_STATE_BOOT);
}
END_TEST

START_TEST(tracks_at_constant_speed_and_holds_at_final)
{
    rig_ready();
    send_waypoint(1, 0, true, 1.0f, 0.5f);
    rig_step();
    tsc_waypoint_ack_msg_t a = last_waypoint_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_OK);
    ck_assert_uint_eq(a.queue_depth, 1u);
    ck_assert_int_eq(state(), TSC_NODE_STATE_TRACKING);
    ck_assert_float_eq_tol(rig.out.v_m_s, 0.2f, 1e-6f);
    int steps = 0;
    while (state() == TSC_NODE_STATE_TRACKING && steps < 3000) {
        assert_cruise_or_braking(1.0, 0.5, 0.2);
        if (steps % 10 == 0) {
            send_heartbeat();
        }
        rig_step();
        steps++;
    }
    ck_assert_int_eq(state(), TSC_NODE_STATE_HOLD);
    ck_assert(rig.out.v_m_s == 0.0f && rig.out.omega_rad_s == 0.0f);
    double miss = hypot(rig.x - 1.0, rig.y - 0.5);
    ck_assert_msg(miss <= ARRIVAL_M + 0.2 * 0.01, "stopped %.3f m from the target", miss);
    /* A straight-ish 1.1 m leg at 0.2 m/s: a few seconds, not an orbit. */
    ck_assert_int_lt(steps, 1000);
}
END_TEST

START_TEST(unicycle_keeps_constant_speed_to_the_end)
{
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, NODE_ID);
    cfg.reg.profile = TSC_PROFILE_UNICYCLE;
    cfg.reg.speed_m_s = 0.8f;
    cfg.reg.omega_max_rad_s = 3.14159265f;
    rig_init(&cfg);
    send_heartbeat();
    rig_step();
    send_waypoint(1, 0, true, 2.0f, 1.0f);
    rig_step();
    int steps = 0;
    while (state() == TSC_NODE_STATE_TRACKING && steps < 3000) {
        ck_assert_float_eq_tol(rig.out.v_m_s, 0.8f, 1e-6f);
        if (steps % 10 == 0) {
            send_heartbeat();
        }
        rig_step();
        steps++;
    }
    ck_assert_int_eq(state(), TSC_NODE_STATE_HOLD);
    ck_assert_double_le(hypot(rig.x - 2.0, rig.y - 1.0), ARRIVAL_M + 0.8 * 0.01);
}
END_TEST

START_TEST(intermediate_waypoints_are_passed_through)
{
    rig_ready();
    send_waypoint(1, 0, false, 0.5f, 0.0f);
    send_waypoint(1, 1, false, 1.0f, 0.3f);
    send_waypoint(1, 2, true, 1.5f, 0.3f);
    rig_step();
    int steps = 0;
    uint8_t last_seq = 0;
    while (state() == TSC_NODE_STATE_TRACKING && steps < 5000) {
        assert_cruise_or_braking(1.5, 0.3, 0.2); /* never slows down in between */
        uint8_t seq = tsc_node_view(&rig.node).seq;
        ck_assert_uint_ge(seq, last_seq); /* in order */
        last_seq = seq;
        if (steps % 10 == 0) {
            send_heartbeat();
        }
        rig_step();
        steps++;
    }
    ck_assert_int_eq(state(), TSC_NODE_STATE_HOLD);
    ck_assert_uint_eq(tsc_node_view(&rig.node).seq, 2u);
    ck_assert_double_le(hypot(rig.x - 1.5, rig.y - 0.3), ARRIVAL_M + 0.2 * 0.01);
}
END_TEST

START_TEST(queue_running_dry_holds_then_resumes)
{
    rig_ready();
    send_waypoint(1, 0, false, 0.4f, 0.0f);
    rig_step();
    run_with_heartbeat_ms(4000);
    ck_assert_int_eq(state(), TSC_NODE_STATE_HOLD);
    ck_assert(rig.out.v_m_s == 0.0f);
    send_waypoint(1, 1, true, 0.8f, 0.0f);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_TRACKING);
    run_with_heartbeat_ms(4000);
    ck_assert_int_eq(state(), TSC_NODE_STATE_HOLD);
    ck_assert_double_le(fabs(rig.x - 0.8), ARRIVAL_M + 0.2 * 0.01);
}
END_TEST

/* ---- queue rules and nacks ------------------------------------------------------------ */

START_TEST(queue_rules_answer_every_reason)
{
    rig_ready();
    send_waypoint(7, 0, false, 3.0f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_OK);
    send_waypoint(7, 0, false, 3.0f, 0.0f);
    rig_step();
    tsc_waypoint_ack_msg_t a = last_waypoint_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_DUPLICATE);
    ck_assert_uint_eq(a.queue_depth, 1u); /* ignored, not queued twice */
    send_waypoint(7, 2, false, 3.0f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_OUT_OF_ORDER);
    send_waypoint(6, 1, false, 3.0f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_STALE_EPOCH);
    for (uint8_t s = 1; s < TSC_WPQ_CAPACITY; s++) {
        send_waypoint(7, s, false, 3.0f, (float)s * 0.1f);
        rig_step();
        ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_OK);
    }
    send_waypoint(7, TSC_WPQ_CAPACITY, false, 3.0f, 0.0f);
    rig_step();
    a = last_waypoint_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_QUEUE_FULL);
    ck_assert_uint_eq(a.queue_depth, TSC_WPQ_CAPACITY);
    /* A newer epoch replaces the queue; a seq after its final is refused. */
    send_waypoint(8, 0, true, 0.5f, 0.0f);
    rig_step();
    a = last_waypoint_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_OK);
    ck_assert_uint_eq(a.queue_depth, 1u);
    ck_assert_uint_eq(tsc_node_view(&rig.node).epoch, 8u);
    send_waypoint(8, 1, true, 0.6f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_AFTER_FINAL);
    /* A newer epoch must start at seq 0. */
    send_waypoint(9, 3, true, 0.6f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_OUT_OF_ORDER);
    ck_assert_uint_eq(tsc_node_view(&rig.node).epoch, 8u);
    /* The epoch compares in serial arithmetic: 8 - 40000 wraps to "newer". */
    send_waypoint(40008, 0, true, 0.6f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_STALE_EPOCH);
}
END_TEST

START_TEST(malformed_waypoints_are_nacked_with_the_field)
{
    rig_ready();
    uint32_t refused_before = tsc_node_view(&rig.node).frames_refused;
    /* Short frame: BAD_DLC, the epoch and seq that are there echoed. */
    tsc_waypoint_msg_t wp = {.plan_epoch = 300u, .seq = 4u, .final = false, .x_m = 1.0f, .y_m = 1.0f};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_waypoint_pack(&wp, NODE_ID, &f, NULL), TSC_CODEC_OK);
    f.dlc = 5u;
    queue_rx(&f);
    rig_step();
    tsc_waypoint_ack_msg_t a = last_waypoint_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_BAD_DLC);
    ck_assert_uint_eq(a.plan_epoch, 300u);
    ck_assert_uint_eq(a.seq, 4u);
    ck_assert_uint_eq(a.bad_signal, 0u);
    /* X out of its DBC range (raw 500001 mm): OUT_OF_RANGE naming X_m. */
    ck_assert_int_eq(tsc_waypoint_pack(&wp, NODE_ID, &f, NULL), TSC_CODEC_OK);
    uint32_t raw = 500001u;
    f.data[3] = (uint8_t)raw;
    f.data[4] = (uint8_t)(raw >> 8);
    f.data[5] = (uint8_t)((f.data[5] & 0xF0u) | ((raw >> 16) & 0x0Fu));
    queue_rx(&f);
    rig_step();
    a = last_waypoint_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_OUT_OF_RANGE);
    ck_assert_uint_eq(a.bad_signal, TSC_WAYPOINT_SIG_X_M);
    ck_assert_uint_eq(a.queue_depth, 0u);
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
    ck_assert_uint_eq(tsc_node_view(&rig.node).frames_refused, refused_before + 2u);
}
END_TEST

START_TEST(frames_for_others_are_ignored)
{
    rig_ready();
    send_waypoint_to(NODE_ID + 1u, 1, 0, true, 1.0f, 0.0f);
    send_waypoint_to(TSC_NODE_BROADCAST, 1, 0, true, 1.0f, 0.0f);
    /* Another robot's telemetry, and a frame of no message at all. */
    tsc_pose_msg_t p = {.x_m = 1.0f, .y_m = 1.0f, .theta_rad = 0.0f, .counter = 0u};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_pose_pack(&p, 9u, &f, NULL), TSC_CODEC_OK);
    queue_rx(&f);
    tsc_can_frame_t junk = {.id = 0x7A5u, .dlc = 3u, .flags = 0u, .data = {1, 2, 3}};
    queue_rx(&junk);
    tsc_can_frame_t ext = {.id = TSC_WAYPOINT_ID + NODE_ID, .dlc = 8u, .flags = TSC_CAN_FLAG_EXT, .data = {0}};
    queue_rx(&ext);
    rig_step();
    ck_assert_ptr_null(sent(&tsc_waypoint_ack_desc));
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
    ck_assert_uint_eq(tsc_node_view(&rig.node).frames_refused, 0u);
}
END_TEST

/* ---- emergency stop ------------------------------------------------------------------- */

START_TEST(estop_latches_until_clear)
{
    rig_ready();
    send_waypoint(1, 0, true, 2.0f, 0.0f);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_TRACKING);
    send_estop(TSC_WIRE_COMMAND_STOP, TSC_NODE_BROADCAST);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_ESTOP);
    ck_assert(rig.out.v_m_s == 0.0f && rig.out.omega_rad_s == 0.0f);
    tsc_ack_msg_t a = last_ack();
    ck_assert_uint_eq(a.function, TSC_ESTOP_FUNCTION);
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_OK);
    send_waypoint(2, 0, true, 1.0f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_ESTOP_LATCHED);
    /* Latched: heartbeats, time and a heartbeat loss do not release it. */
    run_with_heartbeat_ms(500);
    rig_run_ms(1500);
    ck_assert_int_eq(state(), TSC_NODE_STATE_ESTOP);
    /* A CLEAR for another robot does not release it either. */
    send_estop(TSC_WIRE_COMMAND_CLEAR, NODE_ID + 1u);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_ESTOP);
    send_heartbeat();
    send_estop(TSC_WIRE_COMMAND_CLEAR, NODE_ID);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
    ck_assert_uint_eq(tsc_node_view(&rig.node).queue_depth, 0u); /* the old plan is gone */
}
END_TEST

START_TEST(estop_for_another_robot_or_malformed_does_nothing)
{
    rig_ready();
    send_estop(TSC_WIRE_COMMAND_STOP, NODE_ID + 1u);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
    ck_assert_ptr_null(sent(&tsc_ack_desc));
    tsc_can_frame_t f = {.id = TSC_ESTOP_ID, .dlc = 2u, .flags = 0u, .data = {9, 0}};
    queue_rx(&f);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
    tsc_ack_msg_t a = last_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_OUT_OF_RANGE);
    ck_assert_uint_eq(a.bad_signal, TSC_ESTOP_SIG_COMMAND);
    f.dlc = 1u;
    queue_rx(&f);
    rig_step();
    ck_assert_uint_eq(last_ack().result, TSC_WIRE_RESULT_BAD_DLC);
}
END_TEST

/* ---- watchdog ------------------------------------------------------------------------- */

START_TEST(watchdog_unarmed_until_first_heartbeat)
{
    rig_default();
    rig_step();
    rig_run_ms(5000);
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
    send_waypoint(1, 0, true, 0.5f, 0.0f);
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_TRACKING);
}
END_TEST

START_TEST(watchdog_trips_within_timeout_and_recovers)
{
    rig_ready(); /* heartbeat at t = 0 */
    send_waypoint(1, 0, true, 3.0f, 0.0f);
    uint64_t last_hb_us = rig.now_us;
    send_heartbeat();
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_TRACKING);
    while (state() == TSC_NODE_STATE_TRACKING && rig.now_us < last_hb_us + 3000000u) {
        rig_step();
    }
    ck_assert_int_eq(state(), TSC_NODE_STATE_SAFE_STOP);
    uint64_t tripped_after_us = rig.now_us - PERIOD_US - last_hb_us;
    ck_assert_msg(tripped_after_us <= 1000000u && tripped_after_us > 1000000u - 2u * PERIOD_US,
                  "tripped after %llu us", (unsigned long long)tripped_after_us);
    ck_assert(rig.out.v_m_s == 0.0f);
    send_waypoint(1, 1, true, 1.0f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_NOT_READY);
    send_heartbeat();
    rig_step();
    ck_assert_int_eq(state(), TSC_NODE_STATE_IDLE);
    ck_assert_uint_eq(tsc_node_view(&rig.node).queue_depth, 0u);
    /* The epoch is remembered: the old plan cannot come back. */
    send_waypoint(1, 0, true, 3.0f, 0.0f);
    rig_step();
    ck_assert_uint_eq(last_waypoint_ack().result, TSC_WIRE_RESULT_DUPLICATE);
}
END_TEST

/* ---- configuration -------------------------------------------------------------------- */

static tsc_config_msg_t motion(float speed, uint8_t profile, float omega_max, uint16_t loop_hz)
{
    tsc_config_msg_t c;
    memset(&c, 0, sizeof c);
    c.page = TSC_WIRE_PAGE_MOTION;
    c.speed_m_s = speed;
    c.profile = profile;
    c.omega_max_rad_s = omega_max;
    c.loop_rate_hz = loop_hz;
    return c;
}

static uint8_t config_result(uint8_t node, const tsc_config_msg_t *c, uint8_t *bad_signal)
{
    send_config(node, c);
    rig_step();
    tsc_ack_msg_t a = last_ack();
    ck_assert_uint_eq(a.function, TSC_CONFIG_FUNCTION);
    ck_assert_uint_eq(a.page, c->page);
    *bad_signal = a.bad_signal;
    return a.result;
}

START_TEST(config_is_validated_with_a_reason)
{
    rig_ready();
    uint8_t bad = 0;
    tsc_config_msg_t c = motion(0.65f, TSC_WIRE_PROFILE_KOBUKI, 0.0f, 100u);
    ck_assert_uint_eq(config_result(NODE_ID, &c, &bad), TSC_WIRE_RESULT_NO_TURN_AUTHORITY);
    ck_assert_uint_eq(bad, TSC_CONFIG_SIG_SPEED_M_S);
    c = motion(0.8f, TSC_WIRE_PROFILE_UNICYCLE, 10.0f, 100u);
    ck_assert_uint_eq(config_result(NODE_ID, &c, &bad), TSC_WIRE_RESULT_OMEGA_MAX_OUT_OF_RANGE);
    ck_assert_uint_eq(bad, TSC_CONFIG_SIG_OMEGA_MAX_RAD_S);
    c = motion(0.8f, TSC_WIRE_PROFILE_UNICYCLE, 3.0f, 100u);
    ck_assert_uint_eq(config_result(NODE_ID, &c, &bad), TSC_WIRE_RESULT_OK);
    ck_assert_float_eq_tol(rig.node.cfg.reg.speed_m_s, 0.8f, 1e-6f);

    tsc_config_msg_t g;
    memset(&g, 0, sizeof g);
    g.page = TSC_WIRE_PAGE_GAINS;
    g.p = 0.5f; g.q = 1.5f; g.k_1_s = 1.0f;
    ck_assert_uint_eq(config_result(NODE_ID, &g, &bad), TSC_WIRE_RESULT_P_OUT_OF_RANGE);
    ck_assert_uint_eq(bad, TSC_CONFIG_SIG_P);
    g.p = 0.8f; g.q = 1.0f;
    ck_assert_uint_eq(config_result(NODE_ID, &g, &bad), TSC_WIRE_RESULT_Q_OUT_OF_RANGE);
    ck_assert_uint_eq(bad, TSC_CONFIG_SIG_Q);
    g.q = 2.0f;
    ck_assert_uint_eq(config_result(NODE_ID, &g, &bad), TSC_WIRE_RESULT_OK);

    tsc_config_msg_t t;
    memset(&t, 0, sizeof t);
    t.page = TSC_WIRE_PAGE_TRACKING;
    t.eta = 0.0f; t.arrival_radius_m = 0.05f; t.heartbeat_timeout_ms = 1000u;
    ck_assert_uint_eq(config_result(NODE_ID, &t, &bad), TSC_WIRE_RESULT_ETA_OUT_OF_RANGE);
    ck_assert_uint_eq(bad, TSC_CONFIG_SIG_ETA);
    c = motion(0.8f, TSC_WIRE_PROFILE_UNICYCLE, 3.0f, 10u); /* 100 ms loop */
    ck_assert_uint_eq(config_result(NODE_ID, &c, &bad), TSC_WIRE_RESULT_OK);
    ck_assert_uint_eq(tsc_node_loop_period_us(&rig.node), 100000u);
    t.eta = 0.5f; t.heartbeat_timeout_ms = 150u; /* under two loop periods */
    ck_assert_uint_eq(config_result(NODE_ID, &t, &bad), TSC_WIRE_RESULT_PERIOD_OUT_OF_RANGE);
    c = motion(0.8f, TSC_WIRE_PROFILE_UNICYCLE, 3.0f, 100u);
    ck_assert_uint_eq(config_result(TSC_NODE_BROADCAST, &c, &bad), TSC_WIRE_RESULT_OK); /* to all */
    ck_assert_uint_eq(tsc_node_loop_period_us(&rig.node), 10000u);

    /* Unknown page: refused by the codec's range, answered as UNKNOWN_PAGE. */
    tsc_can_frame_t f = {.id = TSC_CONFIG_ID + NODE_ID, .dlc = 8u, .flags = 0u, .data = {7, 0, 0, 0, 0, 0, 0, 0}};
    queue_rx(&f);
    rig_step();
    tsc_ack_msg_t a = last_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_UNKNOWN_PAGE);
    ck_assert_uint_eq(a.page, 7u);
    /* A refused page leaves the configuration as it was. */
    ck_assert_float_eq_tol(rig.node.cfg.reg.speed_m_s, 0.8f, 1e-6f);
    ck_assert_float_eq_tol(rig.node.cfg.reg.q, 2.0f, 1e-6f);

    /* The last signal of the bus's largest command can be named: SAFETY's MinSeparation_m
     * (signal 17) out of range, 18.654 m raw on the wire, is nacked with BadSignal 17. */
    tsc_can_frame_t sep = {.id = TSC_CONFIG_ID + NODE_ID, .dlc = 8u, .flags = 0u,
                           .data = {TSC_WIRE_PAGE_SAFETY, 0, 0x4e, 0x01, 0xde, 0x48, 0, 0}};
    queue_rx(&sep);
    rig_step();
    a = last_ack();
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_OUT_OF_RANGE);
    ck_assert_uint_eq(a.page, TSC_WIRE_PAGE_SAFETY);
    ck_assert_uint_eq(a.bad_signal, TSC_CONFIG_SIG_MIN_SEPARATION_M);
    ck_assert_uint_eq(tsc_node_view(&rig.node).encode_errors, 0u);
}
END_TEST

START_TEST(motion_and_gains_are_busy_while_tracking)
{
    rig_ready();
    send_waypoint(1, 0, true, 2.0f, 0.0f);
    rig_step();
    uint8_t bad = 0;
    tsc_config_msg_t c = motion(0.3f, TSC_WIRE_PROFILE_KOBUKI, 0.0f, 100u);
    ck_assert_uint_eq(config_result(NODE_ID, &c, &bad), TSC_WIRE_RESULT_BUSY);
    tsc_config_msg_t tel;
    memset(&tel, 0, sizeof tel);
    tel.page = TSC_WIRE_PAGE_TELEMETRY;
    tel.pose_period_ms = 50u; tel.status_period_ms = 100u; tel.heartbeat_period_ms = 1000u;
    ck_assert_uint_eq(config_result(NODE_ID, &tel, &bad), TSC_WIRE_RESULT_OK);
    ck_assert_uint_eq(rig.node.cfg.pose_period_ms, 50u);
}
END_TEST

/* ---- pose fix, telemetry, base faults ------------------------------------------------- */

START_TEST(pose_fix_is_folded_in_and_bad_ones_nacked)
{
    rig_ready();
    tsc_pose_fix_msg_t fix = {.x_m = 2.0f, .y_m = -1.0f, .theta_rad = 1.0f, .theta_valid = true, .weight = 1.0f};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_pose_fix_pack(&fix, NODE_ID, &f, NULL), TSC_CODEC_OK);
    queue_rx(&f);
    rig_step();
    tsc_pose_t p = tsc_node_view(&rig.node).pose;
    ck_assert_float_eq_tol(p.x_m, 2.0f, 1e-4f);
    ck_assert_float_eq_tol(p.y_m, -1.0f, 1e-4f);
    ck_assert_float_eq_tol(p.theta_rad, 1.0f, 1e-4f);
    ck_assert_ptr_null(sent(&tsc_ack_desc)); /* good fixes are not acknowledged */
    f.data[7] = 0u; /* weight raw 0: below its range */
    queue_rx(&f);
    rig_step();
    tsc_ack_msg_t a = last_ack();
    ck_assert_uint_eq(a.function, TSC_POSE_FIX_FUNCTION);
    ck_assert_uint_eq(a.result, TSC_WIRE_RESULT_OUT_OF_RANGE);
    ck_assert_uint_eq(a.bad_signal, TSC_POSE_FIX_SIG_WEIGHT);
}
END_TEST

START_TEST(telemetry_keeps_its_periods)
{
    rig_ready();
    size_t pose = 0, status = 0, hb = 0, diag = 0;
    for (int i = 0; i < 200; i++) { /* 2 s */
        if (i % 10 == 0) {
            send_heartbeat();
        }
        rig_step();
        pose += count_sent(&tsc_pose_desc);
        status += count_sent(&tsc_status_desc);
        hb += count_sent(&tsc_robot_heartbeat_desc);
        diag += count_sent(&tsc_diag_desc);
    }
    ck_assert_uint_eq(pose, 2000u / TSC_POSE_PERIOD_MS);
    ck_assert_uint_eq(status, 2000u / TSC_STATUS_PERIOD_MS);
    ck_assert_uint_eq(hb, 2000u / TSC_ROBOT_HEARTBEAT_PERIOD_MS);
    ck_assert_uint_eq(diag, 2000u / TSC_DIAG_PERIOD_MS * TSC_DIAG_FRAMES_PER_PERIOD);
    ck_assert_uint_eq(tsc_node_view(&rig.node).encode_errors, 0u);
}
END_TEST

/* Every DIAG period: the CAN page, the LINK page and one base page in turn; every figure of
 * the health report on its page, saturated where the signal is narrower. */
START_TEST(diag_pages_carry_the_health_report)
{
    rig_ready();
    rig.health = (tsc_health_t){.can_tx_errors = 9, .can_rx_errors = 130,
                                     .can_state = TSC_WIRE_CAN_STATE_ERROR_PASSIVE, .bus_off_count = 70,
                                     .can_rx_overruns = 70000, .base_bytes_dropped = 1234,
                                     .base_rx_overruns = 17, .base_rx_errors = 300, .loop_overruns = 4,
                                     .base_info = TSC_WIRE_BASE_INFO_ASKING};
    unsigned pages[5] = {0};
    unsigned next_base = 0; /* the base page expected next, once the first was seen */
    tsc_diag_msg_t last[5];
    for (int period = 0; period < 6; period++) {
        if (period == 3) { /* the base answered */
            rig.health.base_info = TSC_WIRE_BASE_INFO_IDENTIFIED;
            rig.health.base_hardware = 0x00010004u;
            rig.health.base_firmware = 0x00010200u;
            rig.health.base_unique_id[0] = 0x4B4F4255u;
            rig.health.base_unique_id[1] = 0x4B490000u;
            rig.health.base_unique_id[2] = 0xCAFE0007u;
        }
        unsigned in_period = 0;
        for (unsigned i = 0; i < TSC_DIAG_PERIOD_MS * 1000u / PERIOD_US; i++) {
            send_heartbeat();
            rig_step();
            for (size_t k = 0; k < rig.out.n_tx; k++) {
                tsc_diag_msg_t d;
                if (tsc_diag_unpack(&rig.out.tx[k], &d, NULL, NULL) == TSC_CODEC_OK) {
                    ck_assert_uint_le(d.diag_page, 4u);
                    /* CAN, LINK, then BASE, BASE_ID_LO, BASE_ID_HI in turn */
                    if (in_period < 2u) {
                        ck_assert_uint_eq(d.diag_page, in_period);
                    } else {
                        ck_assert(next_base == 0u || d.diag_page == next_base);
                        next_base = 2u + (d.diag_page - 1u) % 3u;
                    }
                    in_period++;
                    pages[d.diag_page]++;
                    last[d.diag_page] = d;
                }
            }
        }
        ck_assert_uint_eq(in_period, TSC_DIAG_FRAMES_PER_PERIOD);
        if (period == 2) { /* still asking: no versions, no id */
            ck_assert_uint_eq(last[2].base_info, TSC_WIRE_BASE_INFO_ASKING);
            ck_assert_uint_eq(last[2].hw_major + last[2].fw_minor, 0u);
            ck_assert_uint_eq(last[4].unique_id5, 0u);
        }
    }
    ck_assert_uint_eq(pages[0], 6u);
    ck_assert_uint_eq(pages[1], 6u);
    ck_assert_uint_eq(pages[2] + pages[3] + pages[4], 6u);
    ck_assert_uint_eq(last[0].can_tx_errors, 9u);
    ck_assert_uint_eq(last[0].can_rx_errors, 130u);
    ck_assert_uint_eq(last[0].can_state, TSC_WIRE_CAN_STATE_ERROR_PASSIVE);
    ck_assert_uint_eq(last[0].bus_off_count, 63u); /* saturated */
    ck_assert_uint_eq(last[0].can_rx_overruns, 65535u);
    ck_assert_uint_eq(last[1].base_bytes_dropped, 1234u);
    ck_assert_uint_eq(last[1].base_rx_overruns, 17u);
    ck_assert_uint_eq(last[1].base_rx_errors, 255u);
    ck_assert_uint_eq(last[1].loop_overruns, 4u);
    ck_assert_uint_eq(last[2].base_info, TSC_WIRE_BASE_INFO_IDENTIFIED);
    ck_assert_uint_eq(last[2].hw_major, 1u);
    ck_assert_uint_eq(last[2].hw_minor, 0u);
    ck_assert_uint_eq(last[2].hw_patch, 4u);
    ck_assert_uint_eq(last[2].fw_major, 1u);
    ck_assert_uint_eq(last[2].fw_minor, 2u);
    ck_assert_uint_eq(last[2].fw_patch, 0u);
    const uint32_t lo = last[3].unique_id0 | (uint32_t)last[3].unique_id1 << 16;
    const uint32_t mid = last[3].unique_id2 | (uint32_t)last[4].unique_id3 << 16;
    const uint32_t hi = last[4].unique_id4 | (uint32_t)last[4].unique_id5 << 16;
    ck_assert_uint_eq(lo, 0x4B4F4255u);
    ck_assert_uint_eq(mid, 0x4B490000u);
    ck_assert_uint_eq(hi, 0xCAFE0007u);
}
END_TEST

START_TEST(status_reports_tracking_fields)
{
    rig_ready();
    send_waypoint(1, 0, true, 0.0f, 2.0f); /* 90 degrees to the left */
    rig_step();
    const tsc_can_frame_t *f = NULL;
    for (int i = 0; i < 40 && f == NULL; i++) {
        rig_step();
        f = sent(&tsc_status_desc);
    }
    ck_assert_ptr_nonnull(f);
    tsc_status_msg_t s;
    uint8_t node = 0;
    ck_assert_int_eq(tsc_status_unpack(f, &s, &node, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(s.state, TSC_WIRE_STATE_TRACKING);
    ck_assert(s.final);
    ck_assert_uint_eq(s.seq, 0u);
    ck_assert(s.alpha_rad > 0.0f);
    ck_assert(s.rho_m > 1.5f && s.rho_m < 2.1f);
}
END_TEST

START_TEST(base_fault_stops_the_base)
{
    rig_ready();
    send_waypoint(1, 0, true, 2.0f, 0.0f);
    rig_step();
    ck_assert(rig.out.v_m_s > 0.0f);
    rig.base_event = true; /* bumper */
    rig_step();
    ck_assert(rig.out.v_m_s == 0.0f);
    ck_assert(tsc_node_view(&rig.node).base_fault);
    rig.base_event = false;
    rig_step();
    ck_assert(rig.out.v_m_s > 0.0f);
    rig.base_alive = false; /* the base stops reporting */
    int steps = 0;
    while (rig.out.v_m_s > 0.0f && steps < 100) {
        rig_step();
        steps++;
    }
    ck_assert_int_le(steps * (int)(PERIOD_US / 1000u), 200);
    ck_assert(tsc_node_view(&rig.node).base_fault);
    ck_assert_int_eq(state(), TSC_NODE_STATE_TRACKING); /* resumes when the base is back */
    rig.base_alive = true;
    rig_step();
    ck_assert(rig.out.v_m_s > 0.0f);
}
END_TEST

START_TEST(rx_burst_is_bounded)
{
    rig_ready();
    for (int i = 0; i < (int)TSC_NODE_RX_MAX + 14; i++) {
        send_waypoint(1, (uint8_t)i, false, 1.0f, 0.0f);
    }
    rig_step();
    ck_assert_uint_le(rig.out.n_tx, TSC_NODE_TX_MAX);
    ck_assert_uint_eq(count_sent(&tsc_waypoint_ack_desc), TSC_NODE_RX_MSGS); /* no keys: 16 a step */
}
END_TEST

START_TEST(init_refuses_bad_config)
{
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, 0u);
    tsc_node_t n;
    ck_assert_int_eq(tsc_node_init(&n, &cfg), TSC_NODE_ERANGE);
    tsc_node_config_default(&cfg, 1u);
    cfg.loop_rate_hz = 5u;
    ck_assert_int_eq(tsc_node_init(&n, &cfg), TSC_NODE_ELOOP_RATE_RANGE);
    tsc_node_config_default(&cfg, 1u);
    cfg.reg.speed_m_s = 0.6f;
    ck_assert_int_eq(tsc_node_init(&n, &cfg), TSC_NODE_ENO_TURNING);
    tsc_node_config_default(&cfg, 1u);
    cfg.start_pose.x_m = NAN;
    ck_assert_int_eq(tsc_node_init(&n, &cfg), TSC_NODE_ERANGE);
    tsc_node_config_default(&cfg, 1u);
    cfg.pose_period_ms = 5u;
    ck_assert_int_eq(tsc_node_config_check(&cfg), TSC_NODE_EPERIOD_RANGE);
}
END_TEST

/* Every refusal code has its own TSC_ACK.Result; the wire values are the DBC's. */
START_TEST(refusal_codes_map_to_wire_results)
{
    static const struct {
        int rc;
        uint8_t wire;
    } map[] = {
        {TSC_NODE_OK, TSC_WIRE_RESULT_OK},
        {TSC_NODE_ERANGE, TSC_WIRE_RESULT_OUT_OF_RANGE},
        {TSC_NODE_EP_RANGE, TSC_WIRE_RESULT_P_OUT_OF_RANGE},
        {TSC_NODE_EQ_RANGE, TSC_WIRE_RESULT_Q_OUT_OF_RANGE},
        {TSC_NODE_EK_RANGE, TSC_WIRE_RESULT_K_OUT_OF_RANGE},
        {TSC_NODE_EETA_RANGE, TSC_WIRE_RESULT_ETA_OUT_OF_RANGE},
        {TSC_NODE_ESPEED_RANGE, TSC_WIRE_RESULT_SPEED_OUT_OF_RANGE},
        {TSC_NODE_EOMEGA_MAX_RANGE, TSC_WIRE_RESULT_OMEGA_MAX_OUT_OF_RANGE},
        {TSC_NODE_ENO_TURNING, TSC_WIRE_RESULT_NO_TURN_AUTHORITY},
        {TSC_NODE_ELOOP_RATE_RANGE, TSC_WIRE_RESULT_LOOP_RATE_OUT_OF_RANGE},
        {TSC_NODE_EPERIOD_RANGE, TSC_WIRE_RESULT_PERIOD_OUT_OF_RANGE},
        {TSC_NODE_EBUSY, TSC_WIRE_RESULT_BUSY},
    };
    for (size_t i = 0u; i < sizeof map / sizeof map[0]; i++) {
        ck_assert_uint_eq(tsc_node_wire_result(map[i].rc), map[i].wire);
        ck_assert_str_ne(tsc_wire_result_name(tsc_node_wire_result(map[i].rc)), "?");
    }
    ck_assert_uint_eq(tsc_node_wire_result(-100), TSC_WIRE_RESULT_OUT_OF_RANGE);
}
END_TEST

static Suite *node_suite(void)
{
    Suite *s = suite_create("node");
    TCase *tc = tcase_create("states");
    tcase_add_test(tc, boot_announces_then_idle_on_first_base_sample);
    tcase_add_test(tc, boot_announce_comes_first_even_with_a_base);
    tcase_add_test(tc, releases_return_to_boot_without_a_base);
    tcase_add_test(tc, tracks_at_constant_speed_and_holds_at_final);
    tcase_add_test(tc, intermediate_waypoints_are_passed_through);
    tcase_add_test(tc, unicycle_keeps_constant_speed_to_the_end);
    tcase_add_test(tc, queue_running_dry_holds_then_resumes);
    tcase_add_test(tc, init_refuses_bad_config);
    tcase_add_test(tc, refusal_codes_map_to_wire_results);
    suite_add_tcase(s, tc);
    TCase *q = tcase_create("queue");
    tcase_add_test(q, queue_rules_answer_every_reason);
    tcase_add_test(q, malformed_waypoints_are_nacked_with_the_field);
    tcase_add_test(q, frames_for_others_are_ignored);
    tcase_add_test(q, rx_burst_is_bounded);
    suite_add_tcase(s, q);
    TCase *safety = tcase_create("safety");
    tcase_add_test(safety, estop_latches_until_clear);
    tcase_add_test(safety, estop_for_another_robot_or_malformed_does_nothing);
    tcase_add_test(safety, watchdog_unarmed_until_first_heartbeat);
    tcase_add_test(safety, watchdog_trips_within_timeout_and_recovers);
    tcase_add_test(safety, base_fault_stops_the_base);
    suite_add_tcase(s, safety);
    TCase *cfg = tcase_create("config");
    tcase_add_test(cfg, config_is_validated_with_a_reason);
    tcase_add_test(cfg, motion_and_gains_are_busy_while_tracking);
    tcase_add_test(cfg, pose_fix_is_folded_in_and_bad_ones_nacked);
    tcase_add_test(cfg, telemetry_keeps_its_periods);
    tcase_add_test(cfg, diag_pages_carry_the_health_report);
    tcase_add_test(cfg, status_reports_tracking_fields);
    suite_add_tcase(s, cfg);
    return s;
}

int main(void)
{
    return tsc_check_run(node_suite());
}
