/* The robot loop (node + Kobuki driver over a port) in closed loop with the plant, through
 * the real Kobuki byte stream: every target is reached with the base's acceleration limits,
 * and the port contract (drops, garbage, health) is honoured. */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "robot/tsc_robot.h"
#include "sil/tsc_plant.h"
#include "tsc_check.h"

#define NODE_ID 3u
#define PERIOD_S 0.01
#define PI 3.14159265358979323846

static tsc_plant_t plant;
static tsc_robot_t robot;

/* CAN side of the test port: a queue of frames to deliver and a record of what was sent. */
static tsc_can_frame_t rx_queue[64];
static size_t rx_len;
static size_t sent;
static bool tx_full;
static int can_recv(void *ctx, tsc_can_frame_t *f)
{
    (void)ctx;
    if (rx_len == 0u) {
        return 0;
    }
    *f = rx_queue[0];
    memmove(rx_queue, rx_queue + 1, sizeof rx_queue[0] * --rx_len);
    return 1;
}
static int can_send(void *ctx, const tsc_can_frame_t *f)
{
    (void)ctx;
    (void)f;
    if (tx_full) {
        return TSC_PORT_EFULL;
    }
    sent++;
    return 0;
}
static void can_health(void *ctx, tsc_health_t *h)
{
    (void)ctx;
    h->can_tx_errors = 0u;
    h->can_rx_errors = 0u;
    h->can_state = TSC_WIRE_CAN_STATE_ERROR_ACTIVE;
    h->bus_off_count = 0u;
}

/* Base side: the plant, optionally with garbage bytes mixed into its feedback, or unplugged. */
static unsigned garbage_every;
static bool unplugged;
static uint32_t rng_state = 99u;
static uint32_t rng(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}
static int base_read(void *ctx, uint8_t *buf, size_t cap)
{
    if (unplugged) {
        return 0;
    }
    size_t n = tsc_plant_tx(ctx, buf, cap);
    if (garbage_every != 0u && n > 0u && n < cap && rng() % garbage_every == 0u) {
        buf[n++] = (uint8_t)rng();
    }
    return (int)n;
}
static int base_write(void *ctx, const uint8_t *buf, size_t n)
{
    tsc_plant_rx(ctx, buf, n);
    return (int)n;
}

static tsc_port_t port = {NULL, can_recv, can_send, can_health, &plant, base_read, base_write, NULL};

static double rnd(void)
{
    return (double)rng() / 4294967296.0;
}

static void setup_answering(tsc_profile_t profile, float speed, double theta, bool answers)
{
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, NODE_ID);
    cfg.start_pose.theta_rad = (float)theta;
    cfg.reg.speed_m_s = speed;
    cfg.reg.profile = profile;
    cfg.reg.omega_max_rad_s = (float)PI;
    ck_assert_int_eq(tsc_robot_init(&robot, &cfg), TSC_NODE_OK);
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, profile);
    pc.theta_rad = theta;
    pc.answer_requests = answers;
    ck_assert_int_eq(tsc_plant_init(&plant, &pc), TSC_PLANT_OK);
    rx_len = 0u;
    sent = 0u;
    tx_full = false;
    garbage_every = 0u;
    unplugged = false;
}

static void setup(tsc_profile_t profile, float speed, double theta)
{
    setup_answering(profile, speed, theta, true);
}

static void send_waypoint(uint8_t seq, bool final, double x, double y)
{
    tsc_waypoint_msg_t w = {.plan_epoch = 1u, .seq = seq, .final = final, .x_m = (float)x, .y_m = (float)y};
    ck_assert_int_eq(tsc_waypoint_pack(&w, NODE_ID, &rx_queue[rx_len++], NULL), TSC_CODEC_OK);
}

/* Runs until HOLD or the time limit; returns the simulated time, or -1 on timeout. */
static double run_to_hold(double limit_s)
{
    uint64_t t_us = 0u;
    for (double t = 0.0; t < limit_s; t += PERIOD_S) {
        tsc_robot_step(&robot, &port, t_us);
        tsc_plant_step(&plant, PERIOD_S);
        t_us += (uint64_t)(PERIOD_S * 1e6);
        if (robot.node.state == TSC_NODE_STATE_HOLD) {
            return t;
        }
    }
    return -1.0;
}

/* Keeps the loop running: the base brakes at its own acceleration limit. */
static void settle(double seconds)
{
    for (double t = 0.0; t < seconds; t += PERIOD_S) {
        tsc_robot_step(&robot, &port, (uint64_t)((120.0 + t) * 1e6));
        tsc_plant_step(&plant, PERIOD_S);
    }
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    ck_assert_double_lt(fabs(st.v_m_s), 1e-6);
}

/* Random targets (rho in [0.05, 5] m, any bearing and heading) all reached and stopped at. */
static void every_target_reached(tsc_profile_t profile, float speed, int trials)
{
    int arrived = 0;
    double worst_miss = 0.0;
    for (int i = 0; i < trials; i++) {
        double rho = 0.05 + 4.95 * rnd(), bearing = 2.0 * PI * rnd(), theta = 2.0 * PI * rnd() - PI;
        setup(profile, speed, theta);
        double x = rho * cos(bearing), y = rho * sin(bearing);
        send_waypoint(0u, true, x, y);
        double t = run_to_hold(120.0);
        ck_assert_msg(t >= 0.0, "speed %.2f: target rho %.3f bearing %.3f from heading %.3f never reached",
                      (double)speed, rho, bearing, theta);
        settle(3.0); /* where the base comes to rest, not where HOLD was declared */
        tsc_plant_pose_t p = tsc_plant_pose(&plant);
        double miss = hypot(p.x_m - x, p.y_m - y);
        worst_miss = fmax(worst_miss, miss);
        arrived++;
    }
    ck_assert_int_eq(arrived, trials);
    /* At rest within the arrival bound of tsc_reg_arrived, sqrt(r^2 + (v dt / 2)^2); the
     * Kobuki then coasts from its braking speed at that radius (0.1 m/s, 17 mm at 0.3 m/s^2)
     * along its heading, which may carry it up to a few mm further out. */
    double r = (double)TSC_REG_DEFAULT_ARRIVAL_M, half_tick = (double)speed * PERIOD_S / 2.0;
    double bound = sqrt(r * r + half_tick * half_tick) + (profile == TSC_PROFILE_KOBUKI ? 0.005 : 0.0);
    ck_assert_msg(worst_miss <= bound, "worst stop %.4f m off (bound %.4f m)", worst_miss, bound);
}

START_TEST(kobuki_plant_reaches_every_target_at_0_2)
{
    every_target_reached(TSC_PROFILE_KOBUKI, 0.2f, 500);
}
END_TEST

START_TEST(kobuki_plant_reaches_every_target_at_0_5)
{
    every_target_reached(TSC_PROFILE_KOBUKI, 0.5f, 500);
}
END_TEST

START_TEST(unicycle_plant_reaches_every_target_at_0_8)
{
    every_target_reached(TSC_PROFILE_UNICYCLE, 0.8f, 300);
}
END_TEST

START_TEST(waypoint_chain_with_garbage_on_the_base_link)
{
    setup(TSC_PROFILE_KOBUKI, 0.3f, 0.0);
    garbage_every = 3u;
    send_waypoint(0u, false, 1.0, 0.0);
    send_waypoint(1u, false, 1.5, 1.0);
    send_waypoint(2u, true, 0.5, 1.5);
    double t = run_to_hold(60.0);
    ck_assert(t > 0.0);
    tsc_plant_pose_t p = tsc_plant_pose(&plant);
    ck_assert_double_le(hypot(p.x_m - 0.5, p.y_m - 1.5), (double)TSC_REG_DEFAULT_ARRIVAL_M + 0.02);
    ck_assert_uint_gt(robot.parser.stats.bytes_dropped, 0u);
    ck_assert_uint_eq(robot.in.health.base_bytes_dropped, robot.parser.stats.bytes_dropped);
    ck_assert_uint_gt(sent, 0u);
}
END_TEST

START_TEST(full_tx_queue_is_counted_not_fatal)
{
    setup(TSC_PROFILE_KOBUKI, 0.2f, 0.0);
    tx_full = true;
    send_waypoint(0u, true, 0.5, 0.0);
    double t = run_to_hold(30.0);
    ck_assert(t > 0.0); /* the robot still drives; only its reports are lost */
    ck_assert_uint_gt(robot.can_tx_dropped, 0u);
    ck_assert_uint_eq(sent, 0u);
}
END_TEST

/* ---- the base side: identity, command rate, acceleration limiter ------------------------ */

/* Runs the loop every period_us for `seconds`, the plant along; calls each(t) after a step. */
static uint64_t now_g;
static void run_loop(double seconds, uint32_t period_us, void (*each)(void))
{
    const uint64_t end = now_g + (uint64_t)(seconds * 1e6);
    while (now_g < end) {
        tsc_robot_step(&robot, &port, now_g);
        if (each != NULL) {
            each();
        }
        tsc_plant_step(&plant, (double)period_us * 1e-6);
        now_g += period_us;
    }
}

START_TEST(base_identified_at_start)
{
    setup(TSC_PROFILE_KOBUKI, 0.2f, 0.0);
    now_g = 0u;
    run_loop(0.1, 10000u, NULL);
    const tsc_robot_base_id_t *id = &robot.base_id;
    ck_assert_uint_eq(id->info, TSC_WIRE_BASE_INFO_IDENTIFIED);
    ck_assert_uint_eq(id->hardware_version, plant.cfg.hardware_version);
    ck_assert_uint_eq(id->firmware_version, plant.cfg.firmware_version);
    ck_assert_mem_eq(id->unique_id, plant.cfg.unique_id, sizeof id->unique_id);
    ck_assert(id->have_controller);
    ck_assert_uint_eq(id->controller.p_gain, 100000u);
    /* asked with the commands of t = 0 and 20 ms, answered after the 20 ms packet */
    ck_assert_uint_le(id->requests_sent, 3u);
    run_loop(1.0, 10000u, NULL);
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    ck_assert_uint_eq(st.version_requests, id->requests_sent); /* none since */
    ck_assert_uint_eq(robot.in.health.base_info, TSC_WIRE_BASE_INFO_IDENTIFIED);
    ck_assert_uint_eq(robot.in.health.base_unique_id[0], plant.cfg.unique_id[0]);
}
END_TEST

/* A base that streams but never answers, and one that sends nothing: both reported SILENT
 * after TSC_ROBOT_IDENTIFY_TIMEOUT_US, asked again once a second, and never waited on. */
START_TEST(silent_base_is_reported_not_waited_on)
{
    for (int mute = 0; mute < 2; mute++) {
        setup_answering(TSC_PROFILE_KOBUKI, 0.2f, 0.0, false);
        unplugged = mute == 1;
        now_g = 0u;
        if (!unplugged) {
            send_waypoint(0u, true, 0.6, 0.0);
        }
        run_loop(1.9, 10000u, NULL);
        ck_assert_uint_eq(robot.base_id.info, TSC_WIRE_BASE_INFO_ASKING);
        ck_assert_uint_eq(robot.base_id.requests_sent, 95u); /* with every 50 Hz command */
        run_loop(0.2, 10000u, NULL);
        ck_assert_uint_eq(robot.base_id.info, TSC_WIRE_BASE_INFO_SILENT);
        ck_assert_uint_eq(robot.in.health.base_info, TSC_WIRE_BASE_INFO_SILENT);
        run_loop(7.9, 10000u, NULL); /* to t = 10 s: asked at 3, 4, ... 10 s */
        ck_assert_uint_eq(robot.base_id.requests_sent, 100u + 7u);
        tsc_node_view_t v = tsc_node_view(&robot.node);
        if (unplugged) {
            ck_assert(v.base_fault); /* no feedback at all: the node's base timeout */
        } else {
            ck_assert_int_eq(v.state, TSC_NODE_STATE_HOLD); /* drove there meanwhile */
            tsc_plant_pose_t p = tsc_plant_pose(&plant);
            ck_assert_double_lt(hypot(p.x_m - 0.6, p.y_m), 0.03);
        }
    }
    /* a base that answers late is identified then */
    setup_answering(TSC_PROFILE_KOBUKI, 0.2f, 0.0, false);
    now_g = 0u;
    run_loop(2.5, 10000u, NULL);
    ck_assert_uint_eq(robot.base_id.info, TSC_WIRE_BASE_INFO_SILENT);
    plant.cfg.answer_requests = true;
    run_loop(1.0, 10000u, NULL);
    ck_assert_uint_eq(robot.base_id.info, TSC_WIRE_BASE_INFO_IDENTIFIED);
}
END_TEST

/* At most one base command per 20 ms whatever the loop rate (kobuki_core's 50 Hz); the ideal
 * unicycle gets one every tick. */
START_TEST(base_commands_at_most_50_hz)
{
    const uint32_t periods_us[] = {1000u, 2000u, 10000u, 16667u, 33333u, 100000u};
    for (size_t i = 0; i < sizeof periods_us / sizeof periods_us[0]; i++) {
        setup(TSC_PROFILE_KOBUKI, 0.3f, 0.0);
        now_g = 0u;
        send_waypoint(0u, true, 2.0, 1.0);
        run_loop(10.0, periods_us[i], NULL);
        tsc_plant_status_t st;
        tsc_plant_status(&plant, &st);
        const double ticks = 10.0e6 / periods_us[i];
        const double per_s = (double)st.commands / 10.0;
        ck_assert_uint_eq(st.commands, robot.base_cmds);
        ck_assert_msg(per_s <= 50.0 + 1e-9, "loop %u us: %.1f commands/s", periods_us[i], per_s);
        /* every tick once the period reaches 20 ms, else every ceil(20 ms / period)-th */
        const double want = periods_us[i] >= 20000u ? ticks : ticks / ceil(20000.0 / periods_us[i]);
        ck_assert_double_eq_tol(st.commands, want, 1.0);
    }
    setup(TSC_PROFILE_UNICYCLE, 0.3f, 0.0);
    now_g = 0u;
    run_loop(1.0, 1000u, NULL);
    ck_assert_uint_eq(robot.base_cmds, 1000u);
    /* a real base gets the Kobuki treatment whatever the profile */
    setup(TSC_PROFILE_UNICYCLE, 0.3f, 0.0);
    tsc_robot_base_config_t bc;
    tsc_robot_base_config_default(&bc);
    bc.real_base = true;
    ck_assert_int_eq(tsc_robot_set_base(&robot, &bc), TSC_ROBOT_OK);
    now_g = 0u;
    run_loop(1.0, 1000u, NULL);
    ck_assert_uint_eq(robot.base_cmds, 50u);
}
END_TEST

/* The sent twist: from rest to cruise at 0.5 m/s^2, an estop from cruise at 0.6 m/s^2, turn
 * rates at 3.5 / 4.2 rad/s^2, over the time between commands. */
static double worst_rise_v, worst_fall_v, worst_rise_w, worst_fall_w;
static bool had_cmd;
static float prev_v, prev_w;
static uint64_t prev_us;
static void watch_commands(void)
{
    if (!robot.cmd_sent || robot.cmd_sent_us != now_g) {
        return;
    }
    if (had_cmd) {
        const double dt = (double)(now_g - prev_us) * 1e-6;
        const double dv = ((double)fabsf(robot.cmd_v_m_s) - (double)fabsf(prev_v)) / dt;
        const double dw = ((double)fabsf(robot.cmd_omega_rad_s) - (double)fabsf(prev_w)) / dt;
        worst_rise_v = fmax(worst_rise_v, dv);
        worst_fall_v = fmax(worst_fall_v, -dv);
        worst_rise_w = fmax(worst_rise_w, dw);
        worst_fall_w = fmax(worst_fall_w, -dw);
    }
    had_cmd = true;
    prev_v = robot.cmd_v_m_s;
    prev_w = robot.cmd_omega_rad_s;
    prev_us = now_g;
}

START_TEST(acceleration_limiter_as_kobuki_core)
{
    setup(TSC_PROFILE_KOBUKI, 0.5f, 0.0);
    now_g = 0u;
    had_cmd = false;
    worst_rise_v = worst_fall_v = worst_rise_w = worst_fall_w = 0.0;
    send_waypoint(0u, true, 5.0, 0.0);
    run_loop(0.5, 10000u, watch_commands);
    /* the node asks for 0.5 m/s at once; the 25 commands of the first 0.5 s (t = 0 to 0.48 s,
     * the first counting one period) have told the base 0.25 m/s */
    ck_assert_float_eq_tol(robot.cmd_v_m_s, 0.25f, 1e-4f);
    run_loop(2.0, 10000u, watch_commands);
    ck_assert_float_eq_tol(robot.cmd_v_m_s, 0.5f, 1e-6f);
    tsc_estop_msg_t e = {.command = TSC_WIRE_COMMAND_STOP, .target_node = 0u};
    ck_assert_int_eq(tsc_estop_pack(&e, &rx_queue[rx_len++], NULL), TSC_CODEC_OK);
    run_loop(0.5, 10000u, watch_commands);
    ck_assert_float_eq_tol(robot.cmd_v_m_s, 0.5f - 0.6f * 0.5f, 0.02f); /* ramping down */
    run_loop(1.0, 10000u, watch_commands);
    ck_assert_float_eq(robot.cmd_v_m_s, 0.0f);
    ck_assert_double_le(worst_rise_v, 0.5 + 1e-4);
    ck_assert_double_le(worst_fall_v, 0.6 + 1e-4);
    ck_assert_double_ge(worst_rise_v, 0.5 - 1e-4); /* it did act */
    ck_assert_double_ge(worst_fall_v, 0.6 - 1e-4);
    /* a turn on the spot: a target behind */
    setup(TSC_PROFILE_KOBUKI, 0.2f, 0.0);
    now_g = 0u;
    had_cmd = false;
    worst_rise_w = worst_fall_w = 0.0;
    send_waypoint(0u, true, -1.0, 0.05);
    run_loop(4.0, 10000u, watch_commands);
    ck_assert_double_le(worst_rise_w, 3.5 + 1e-3);
    ck_assert_double_le(worst_fall_w, 4.2 + 1e-3);
    ck_assert_double_gt(worst_rise_w, 1.0);
}
END_TEST

START_TEST(base_settings_refused)
{
    setup(TSC_PROFILE_KOBUKI, 0.2f, 0.0);
    tsc_robot_base_config_t bc;
    tsc_robot_base_config_default(&bc);
    ck_assert_int_eq(tsc_robot_set_base(&robot, &bc), TSC_ROBOT_OK);
    bc.cmd_period_us = 1000001u;
    ck_assert_int_eq(tsc_robot_set_base(&robot, &bc), TSC_ROBOT_EINVAL);
    tsc_robot_base_config_default(&bc);
    bc.decel_m_s2 = 0.2f; /* below the node's 0.25 m/s^2 braking curve */
    ck_assert_int_eq(tsc_robot_set_base(&robot, &bc), TSC_ROBOT_EINVAL);
    tsc_robot_base_config_default(&bc);
    bc.alpha_decel_rad_s2 = 2.9f; /* below the node's 3.0 rad/s^2 turn shaping */
    ck_assert_int_eq(tsc_robot_set_base(&robot, &bc), TSC_ROBOT_EINVAL);
    bc.alpha_decel_rad_s2 = NAN;
    ck_assert_int_eq(tsc_robot_set_base(&robot, &bc), TSC_ROBOT_EINVAL);
    ck_assert_float_eq(robot.base_cfg.alpha_decel_rad_s2, 4.2f); /* unchanged */
    bc.limit_accel = false; /* limits unused */
    ck_assert_int_eq(tsc_robot_set_base(&robot, &bc), TSC_ROBOT_OK);
}
END_TEST

static Suite *robot_suite(void)
{
    Suite *s = suite_create("robot");
    TCase *tc = tcase_create("closed loop");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, kobuki_plant_reaches_every_target_at_0_2);
    tcase_add_test(tc, kobuki_plant_reaches_every_target_at_0_5);
    tcase_add_test(tc, unicycle_plant_reaches_every_target_at_0_8);
    tcase_add_test(tc, waypoint_chain_with_garbage_on_the_base_link);
    tcase_add_test(tc, full_tx_queue_is_counted_not_fatal);
    tcase_add_test(tc, base_identified_at_start);
    tcase_add_test(tc, silent_base_is_reported_not_waited_on);
    tcase_add_test(tc, base_commands_at_most_50_hz);
    tcase_add_test(tc, acceleration_limiter_as_kobuki_core);
    tcase_add_test(tc, base_settings_refused);
    suite_add_tcase(s, tc);
    return s;
}

int main(void)
{
    return tsc_check_run(robot_suite());
}
