/* The robot loop (node + Kobuki driver over a port) in closed loop with the plant, through
 * the real Kobuki byte stream: every target is reached with the base's acceleration limits,
 * and the port contract (drops, garbage, health) is honoured. */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "robot/tsc_robot.h"
#include "sil/tsc_plant.h"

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

/* Base side: the plant, optionally with garbage bytes mixed into its feedback. */
static unsigned garbage_every;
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

static tsc_port_t port = {NULL, can_recv, can_send, can_health, &plant, base_read, base_write};

static double rnd(void)
{
    return (double)rng() / 4294967296.0;
}

static void setup(tsc_profile_t profile, float speed, double theta)
{
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, NODE_ID);
    cfg.start_pose.theta_rad = (float)theta;
    cfg.reg.speed_m_s = speed;
    cfg.reg.profile = profile;
    cfg.reg.omega_max_rad_s = (float)PI;
    ck_assert_uint_eq(tsc_robot_init(&robot, &cfg), TSC_WIRE_RESULT_OK);
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, profile);
    pc.theta_rad = theta;
    ck_assert_int_eq(tsc_plant_init(&plant, &pc), TSC_PLANT_OK);
    rx_len = 0u;
    sent = 0u;
    tx_full = false;
    garbage_every = 0u;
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
        if (robot.node.state == TSC_NODE_HOLD) {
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
    suite_add_tcase(s, tc);
    return s;
}

int main(void)
{
    SRunner *sr = srunner_create(robot_suite());
    srunner_run_all(sr, CK_NORMAL);
    int failed = srunner_ntests_failed(sr);
    srunner_free(sr);
    return failed == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
