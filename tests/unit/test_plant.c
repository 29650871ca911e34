/* Plant: closed forms (straight, arc, spin), limits, encoder and gyro wrap, timeout,
 * feedback stream, determinism, and the firmware's driver + odometry closing the loop. */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/tsc_odom.h"
#include "kobuki/tsc_kobuki.h"
#include "sil/tsc_plant.h"
#include "tsc_check.h"

#define PI       3.14159265358979323846
#define HALF_B   0.115
#define M_TICK   (0.002436916871363930 * 0.035)

static tsc_plant_t plant; /* large (tx buffer): keep it off the stack */

static void setup_plant(tsc_profile_t profile, double x, double y, double theta)
{
    tsc_plant_config_t cfg;
    tsc_plant_config_default(&cfg, profile);
    cfg.x_m = x;
    cfg.y_m = y;
    cfg.theta_rad = theta;
    ck_assert_int_eq(tsc_plant_init(&plant, &cfg), TSC_PLANT_OK);
}

static void send(tsc_plant_t *p, int16_t speed_mm_s, int16_t radius_mm)
{
    const tsc_kobuki_base_control_t c = {speed_mm_s, radius_mm};
    uint8_t pkt[TSC_KOBUKI_BASE_CONTROL_PACKET_LEN];
    ck_assert_int_eq(tsc_kobuki_encode_base_control(&c, pkt, sizeof pkt), (int)sizeof pkt);
    tsc_plant_rx(p, pkt, sizeof pkt);
}

/* Runs a 50 Hz firmware loop: the command every 20 ms, feedback drained and discarded. */
static void drive(tsc_plant_t *p, int16_t speed_mm_s, int16_t radius_mm, double seconds)
{
    uint8_t sink[256];
    const int steps = (int)lround(seconds / 0.02);
    for (int i = 0; i < steps; i++) {
        send(p, speed_mm_s, radius_mm);
        tsc_plant_step(p, 0.02);
        while (tsc_plant_tx(p, sink, sizeof sink) > 0) {
        }
    }
}

/* The twist a command decodes to (the plant executes what the wire can express). */
static void decoded(int16_t speed_mm_s, int16_t radius_mm, double *v, double *w)
{
    const tsc_kobuki_base_control_t c = {speed_mm_s, radius_mm};
    float vf, wf;
    tsc_kobuki_base_control_to_twist(&c, &vf, &wf);
    *v = (double)vf;
    *w = (double)wf;
}

static void assert_pose(double x, double y, double theta, double tol)
{
    const tsc_plant_pose_t q = tsc_plant_pose(&plant);
    const double dth = remainder(q.theta_rad - theta, 2.0 * PI);
    ck_assert_msg(fabs(q.x_m - x) <= tol && fabs(q.y_m - y) <= tol && fabs(dth) <= tol,
                  "pose (%.9f %.9f %.9f) want (%.9f %.9f %.9f)", q.x_m, q.y_m, q.theta_rad, x,
                  y, theta);
}

/* ---- closed forms ------------------------------------------------------------------------ */

START_TEST(kobuki_straight_line_with_ramp)
{
    /* 0.3 m/s from rest at 0.3 m/s^2: 0.15 m during the 1 s ramp, then 0.3 m/s */
    setup_plant(TSC_PROFILE_KOBUKI, 1.0, -2.0, 0.7);
    double v, w;
    decoded(300, 0, &v, &w);
    drive(&plant, 300, 0, 3.0);
    const double t_ramp = v / 0.3;
    const double d = 0.5 * v * t_ramp + v * (3.0 - t_ramp);
    assert_pose(1.0 + d * cos(0.7), -2.0 + d * sin(0.7), 0.7, 1e-9);
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    ck_assert_double_eq_tol(st.v_m_s, v, 1e-12);
    ck_assert_double_eq_tol(st.t_s, 3.0, 1e-9);
}
END_TEST

START_TEST(kobuki_spin_in_place_with_ramp)
{
    /* speed 115 mm/s at radius 1: omega = 1 rad/s, reached at 3.5 rad/s^2 after 1/3.5 s */
    setup_plant(TSC_PROFILE_KOBUKI, 0.5, 0.5, 0.0);
    drive(&plant, 115, 1, 2.0);
    const double tr = 1.0 / 3.5;
    const double theta = 0.5 * 3.5 * tr * tr + (2.0 - tr);
    /* the ramp ends inside a sub-step: exact otherwise */
    assert_pose(0.5, 0.5, theta, 1e-6);
    const tsc_plant_pose_t q = tsc_plant_pose(&plant);
    ck_assert_double_eq(q.x_m, 0.5);
    ck_assert_double_eq(q.y_m, 0.5);
}
END_TEST

START_TEST(kobuki_arc_is_a_circle_after_the_ramp)
{
    /* speed 258 at radius 400 mm: omega = 258 / 515, v = 0.4 omega */
    setup_plant(TSC_PROFILE_KOBUKI, 0.0, 0.0, 0.0);
    double v, w;
    decoded(258, 400, &v, &w);
    ck_assert_double_eq_tol(w, 258.0 / 515.0, 1e-7);
    const double r = v / w; /* 0.4 m */
    drive(&plant, 258, 400, 2.0);
    const tsc_plant_pose_t p1 = tsc_plant_pose(&plant);
    const double cx = p1.x_m - r * sin(p1.theta_rad), cy = p1.y_m + r * cos(p1.theta_rad);
    drive(&plant, 258, 400, 4.0);
    const double th2 = p1.theta_rad + w * 4.0;
    assert_pose(cx + r * sin(th2), cy - r * cos(th2), th2, 1e-9);
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    ck_assert_double_eq_tol(st.omega_rad_s, w, 1e-12);
    ck_assert_double_eq_tol(st.v_m_s, v, 1e-12);
}
END_TEST

START_TEST(unicycle_closed_forms)
{
    /* no ramps: closed forms from t = 0 */
    double v, w;
    setup_plant(TSC_PROFILE_UNICYCLE, 0.0, 0.0, 0.0);
    decoded(200, 0, &v, &w);
    drive(&plant, 200, 0, 2.0);
    assert_pose(2.0 * v, 0.0, 0.0, 1e-9);

    setup_plant(TSC_PROFILE_UNICYCLE, 0.0, 0.0, 0.0);
    decoded(258, 400, &v, &w);
    drive(&plant, 258, 400, 5.0);
    assert_pose(v / w * sin(w * 5.0), v / w * (1.0 - cos(w * 5.0)), w * 5.0, 1e-9);

    setup_plant(TSC_PROFILE_UNICYCLE, 1.0, 1.0, 0.0);
    drive(&plant, -230, 1, 1.5); /* omega = -2 rad/s */
    assert_pose(1.0, 1.0, -3.0, 1e-9);
}
END_TEST

START_TEST(unicycle_clamps_omega)
{
    tsc_plant_config_t cfg;
    tsc_plant_config_default(&cfg, TSC_PROFILE_UNICYCLE);
    cfg.omega_max_rad_s = 2.0;
    ck_assert_int_eq(tsc_plant_init(&plant, &cfg), TSC_PLANT_OK);
    drive(&plant, 345, 1, 1.0); /* asks for 3 rad/s */
    assert_pose(0.0, 0.0, 2.0, 1e-9);
    /* and a fast straight line is not limited: 1.5 m/s */
    drive(&plant, 1500, 0, 1.0);
    assert_pose(1.5 * cos(2.0), 1.5 * sin(2.0), 2.0, 1e-9);
}
END_TEST

/* ---- limits ------------------------------------------------------------------------------ */

START_TEST(wheel_speed_saturation_keeps_radius)
{
    /* v 0.7, omega 2: radius 350 mm, outer wheel 0.93 m/s > 0.7: both scale by 0.7/0.93 */
    setup_plant(TSC_PROFILE_KOBUKI, 0.0, 0.0, 0.0);
    const tsc_kobuki_base_control_t c = tsc_kobuki_base_control_from_twist(0.7f, 2.0f);
    ck_assert_int_eq(c.radius_mm, 350);
    drive(&plant, c.speed_mm_s, c.radius_mm, 4.0);
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    ck_assert_double_eq_tol(st.v_right_m_s, 0.7, 1e-9);
    ck_assert_double_le(fabs(st.v_left_m_s), 0.7);
    ck_assert_double_eq_tol(st.v_m_s / st.omega_rad_s, 0.35, 1e-6);
    ck_assert_double_eq_tol(st.v_m_s, 0.7 * 0.35 / 0.465, 1e-6); /* 0.527 m/s */

    /* straight beyond the limit: 0.7 m/s */
    drive(&plant, 1000, 0, 4.0);
    tsc_plant_status(&plant, &st);
    ck_assert_double_eq_tol(st.v_m_s, 0.7, 1e-12);
    ck_assert_double_eq_tol(st.omega_rad_s, 0.0, 1e-12);

    /* spin at 5 rad/s: wheels 0.575 m/s are fine, but the base turns at most 180 deg/s */
    drive(&plant, 575, 1, 3.0);
    tsc_plant_status(&plant, &st);
    ck_assert_double_eq_tol(st.omega_rad_s, PI, 1e-12);
    ck_assert_double_eq_tol(st.v_m_s, 0.0, 1e-12);
}
END_TEST

START_TEST(acceleration_limits_hold)
{
    /* alternate full forward / full reverse / spins; no step exceeds the limits */
    setup_plant(TSC_PROFILE_KOBUKI, 0.0, 0.0, 0.0);
    const int16_t cmds[][2] = {{700, 0}, {-700, 0}, {400, -1}, {300, 200}, {0, 0}, {-300, -150}};
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    double v = st.v_m_s, w = st.omega_rad_s;
    for (int k = 0; k < 6; k++) {
        for (int i = 0; i < 50; i++) {
            drive(&plant, cmds[k][0], cmds[k][1], 0.02);
            tsc_plant_status(&plant, &st);
            ck_assert_double_le(fabs(st.v_m_s - v), 0.3 * 0.02 + 1e-12);
            ck_assert_double_le(fabs(st.omega_rad_s - w), 3.5 * 0.02 + 1e-12);
            ck_assert_double_le(fabs(st.v_left_m_s), 0.7 + 1e-12);
            ck_assert_double_le(fabs(st.v_right_m_s), 0.7 + 1e-12);
            v = st.v_m_s;
            w = st.omega_rad_s;
        }
    }
}
END_TEST

START_TEST(command_timeout_stops_the_base)
{
    /* one command, then silence: after 0.6 s the base brakes at 0.3 m/s^2 */
    setup_plant(TSC_PROFILE_KOBUKI, 0.0, 0.0, 0.0);
    send(&plant, 300, 0);
    tsc_plant_step(&plant, 3.0);
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    ck_assert(st.cmd_timed_out);
    ck_assert_uint_eq(st.timeouts, 1);
    ck_assert_double_eq(st.v_m_s, 0.0);
    ck_assert_double_eq_tol(st.cmd_v_m_s, 0.3, 1e-6);
    /* 0.3 t up to 0.6 s (0.054 m), then braking from 0.18 m/s over 0.6 s (0.054 m) */
    assert_pose(0.108, 0.0, 0.0, 2e-4);
    /* a new command resumes */
    drive(&plant, 300, 0, 1.0);
    tsc_plant_status(&plant, &st);
    ck_assert(!st.cmd_timed_out);
    ck_assert_double_eq_tol(st.v_m_s, 0.3, 1e-6);
    ck_assert_uint_eq(st.commands, 51);
}
END_TEST

START_TEST(timeout_zero_keeps_executing)
{
    tsc_plant_config_t cfg;
    tsc_plant_config_default(&cfg, TSC_PROFILE_UNICYCLE);
    cfg.cmd_timeout_s = 0.0;
    ck_assert_int_eq(tsc_plant_init(&plant, &cfg), TSC_PLANT_OK);
    double v, w;
    decoded(100, 0, &v, &w);
    send(&plant, 100, 0);
    tsc_plant_step(&plant, 10.0);
    assert_pose(10.0 * v, 0.0, 0.0, 1e-9);
}
END_TEST

/* ---- feedback stream --------------------------------------------------------------------- */

enum { MAX_FB = 600 };
static tsc_kobuki_feedback_t fbs[MAX_FB];

/* Steps in `dt` slices, parsing the tx stream with the firmware's parser. */
static size_t collect_feedback(tsc_plant_t *p, double seconds, double dt, int16_t speed,
                               int16_t radius)
{
    static tsc_kobuki_parser_t parser;
    tsc_kobuki_parser_init(&parser);
    size_t count = 0;
    uint8_t buf[97]; /* odd size: packets split across reads */
    const int steps = (int)lround(seconds / dt);
    for (int i = 0; i <= steps; i++) {
        size_t n;
        while ((n = tsc_plant_tx(p, buf, sizeof buf)) > 0) {
            size_t off = 0, used;
            tsc_kobuki_feedback_t fb;
            while (tsc_kobuki_parse_feedback(&parser, buf + off, n - off, &used, &fb)) {
                off += used;
                ck_assert_uint_lt(count, MAX_FB);
                fbs[count++] = fb;
            }
        }
        if (i < steps) {
            send(p, speed, radius);
            tsc_plant_step(p, dt);
        }
    }
    ck_assert_uint_eq(parser.stats.bytes_dropped, 0);
    return count;
}

START_TEST(feedback_at_50_hz)
{
    setup_plant(TSC_PROFILE_KOBUKI, 0.0, 0.0, 0.0);
    const size_t n = collect_feedback(&plant, 2.0, 0.007, 200, 0); /* 7 ms loop, not a divisor */
    ck_assert_uint_eq(n, 101); /* t = 0, 0.02, ..., 2.0 s; the run ends at 2.002 s */
    for (size_t i = 0; i < n; i++) {
        ck_assert(fbs[i].has_core_sensors && fbs[i].has_inertia);
        ck_assert_uint_eq(fbs[i].core.timestamp_ms, 20 * i);
        ck_assert_uint_eq(fbs[i].core.battery_dv, 160);
    }
}
END_TEST

/* Every 50 Hz packet has a real Kobuki's shape: the seven streamed sub-payloads, a 77 or
 * 83-byte payload (2 or 3 raw gyro samples), the gyro's z axis reading the turn rate. */
START_TEST(stream_has_the_real_shape)
{
    setup_plant(TSC_PROFILE_KOBUKI, 0.0, 0.0, 0.0);
    static uint8_t raw[120 * 90];
    size_t n = 0;
    for (int i = 0; i < 100; i++) {
        send(&plant, 230, 1); /* spin at 2 rad/s */
        tsc_plant_step(&plant, 0.02);
        n += tsc_plant_tx(&plant, raw + n, sizeof raw - n);
    }
    size_t packets = 0, len77 = 0, len83 = 0;
    for (size_t at = 0; at < n; at += 4u + raw[at + 2]) {
        ck_assert_uint_eq(raw[at], 0xAA);
        ck_assert_uint_eq(raw[at + 1], 0x55);
        ck_assert(raw[at + 2] == 77 || raw[at + 2] == 83);
        len77 += raw[at + 2] == 77;
        len83 += raw[at + 2] == 83;
        packets++;
    }
    ck_assert_uint_eq(packets, 101);
    ck_assert_uint_gt(len77, 40);
    ck_assert_uint_gt(len83, 40);
    tsc_kobuki_parser_t parser;
    tsc_kobuki_parser_init(&parser);
    size_t off = 0, used, k = 0;
    tsc_kobuki_feedback_t fb;
    while (tsc_kobuki_parse_feedback(&parser, raw + off, n - off, &used, &fb)) {
        off += used;
        ck_assert(fb.has_core_sensors && fb.has_dock_ir && fb.has_inertia && fb.has_cliff &&
                  fb.has_current && fb.has_gyro_raw && fb.has_gp_input);
        ck_assert(!fb.has_hardware && !fb.has_firmware && !fb.has_unique_id && !fb.has_controller);
        ck_assert_uint_eq(fb.gyro_raw.frame_id, (uint8_t)k);
        ck_assert(fb.gyro_raw.samples == 2 || fb.gyro_raw.samples == 3);
        ck_assert_uint_eq(fb.cliff.central_adc, 1800);
        ck_assert_uint_eq(fb.dock_ir.central, 0);
        if (k >= 40) { /* after the 3.5 rad/s^2 ramp to 2 rad/s (0.57 s): 2 / 0.00875 * 180 / pi */
            const double digits = 2.0 * 180.0 / PI / 0.00875;
            for (size_t j = 0; j < fb.gyro_raw.samples; j++) {
                ck_assert_double_eq_tol(fb.gyro_raw.xyz[j][2], digits, 1.0);
                ck_assert_int_eq(fb.gyro_raw.xyz[j][0], 0);
            }
            ck_assert_int_eq(fb.inertia.angle_rate_cdeg_s, 11459); /* 2 rad/s in 1/100 deg/s */
        }
        k++;
    }
    ck_assert_uint_eq(k, 101);
    ck_assert_uint_eq(parser.stats.unknown_subpayloads, 0);
}
END_TEST

/* Request Extra and Get Controller Gain are answered once, after the next packet; a base set
 * not to answer counts the requests and stays silent. */
START_TEST(requests_are_answered)
{
    for (int answering = 1; answering >= 0; answering--) {
        tsc_plant_config_t cfg;
        tsc_plant_config_default(&cfg, TSC_PROFILE_KOBUKI);
        cfg.unique_id[2] = 77u;
        cfg.answer_requests = answering != 0;
        ck_assert_int_eq(tsc_plant_init(&plant, &cfg), TSC_PLANT_OK);
        uint8_t pkt[TSC_KOBUKI_COMMAND_PACKET_MAX];
        tsc_kobuki_command_t c;
        memset(&c, 0, sizeof c);
        c.has_request_extra = true;
        c.request_flags = TSC_KOBUKI_REQUEST_HARDWARE | TSC_KOBUKI_REQUEST_FIRMWARE |
                          TSC_KOBUKI_REQUEST_UNIQUE_ID;
        int len = tsc_kobuki_encode_command(&c, pkt, sizeof pkt);
        tsc_plant_rx(&plant, pkt, (size_t)len);
        memset(&c, 0, sizeof c);
        c.has_get_controller = true;
        len = tsc_kobuki_encode_command(&c, pkt, sizeof pkt);
        tsc_plant_rx(&plant, pkt, (size_t)len);
        const size_t n = collect_feedback(&plant, 0.1, 0.01, 0, 0);
        size_t answers = 0;
        for (size_t i = 0; i < n; i++) {
            if (fbs[i].has_core_sensors) {
                continue;
            }
            answers++;
            ck_assert_uint_eq(i, 2); /* t = 0 packet, t = 0.02 packet, then the answer */
            ck_assert(fbs[i].has_hardware && fbs[i].has_firmware && fbs[i].has_unique_id &&
                      fbs[i].has_controller);
            ck_assert_uint_eq(fbs[i].hardware_version, 0x00010004u);
            ck_assert_uint_eq(fbs[i].firmware_version, 0x00010200u);
            ck_assert_uint_eq(fbs[i].unique_id[0], 0x4B4F4255u);
            ck_assert_uint_eq(fbs[i].unique_id[2], 77u);
            ck_assert_uint_eq(fbs[i].controller.p_gain, 100000u);
            ck_assert_uint_eq(fbs[i].controller.i_gain, 100u);
            ck_assert_uint_eq(fbs[i].controller.d_gain, 2000u);
        }
        tsc_plant_status_t st;
        tsc_plant_status(&plant, &st);
        ck_assert_uint_eq(st.version_requests, 1);
        ck_assert_uint_eq(st.controller_requests, 1);
        ck_assert_uint_eq(answers, answering ? 1u : 0u);
        ck_assert_uint_eq(st.answers, answering ? 1u : 0u);
    }
}
END_TEST

START_TEST(encoder_wrap_through_feedback)
{
    tsc_plant_config_t cfg;
    tsc_plant_config_default(&cfg, TSC_PROFILE_KOBUKI);
    cfg.left_encoder_start = 65000;
    cfg.right_encoder_start = 65500;
    ck_assert_int_eq(tsc_plant_init(&plant, &cfg), TSC_PLANT_OK);
    const size_t n = collect_feedback(&plant, 3.0, 0.02, 300, 0);
    long left = 0, right = 0;
    for (size_t i = 1; i < n; i++) {
        left += (int16_t)(uint16_t)(fbs[i].core.left_encoder - fbs[i - 1].core.left_encoder);
        right += (int16_t)(uint16_t)(fbs[i].core.right_encoder - fbs[i - 1].core.right_encoder);
    }
    ck_assert_uint_lt(fbs[n - 1].core.left_encoder, 65000); /* wrapped */
    ck_assert_uint_lt(fbs[n - 1].core.right_encoder, 65500);
    const double ticks = tsc_plant_pose(&plant).x_m / M_TICK; /* no slip: ground = wheels */
    ck_assert_double_eq_tol((double)left, ticks, 1.0);
    ck_assert_double_eq_tol((double)right, ticks, 1.0);
    ck_assert_double_gt(ticks, 8000.0);
}
END_TEST

START_TEST(gyro_wraps_at_180_degrees)
{
    /* start heading 1 rad: the gyro reads 0 at power-on, then turns through +-180 deg */
    setup_plant(TSC_PROFILE_KOBUKI, 0.0, 0.0, 1.0);
    const size_t n = collect_feedback(&plant, 4.0, 0.02, 230, 1); /* 2 rad/s */
    ck_assert_int_eq(fbs[0].inertia.angle_cdeg, 0);
    double unwrapped = 0.0;
    bool crossed = false;
    for (size_t i = 1; i < n; i++) {
        int d = fbs[i].inertia.angle_cdeg - fbs[i - 1].inertia.angle_cdeg;
        crossed = crossed || d < -18000;
        d = d > 18000 ? d - 36000 : d < -18000 ? d + 36000 : d;
        unwrapped += d;
        ck_assert_int_ge(fbs[i].inertia.angle_cdeg, -18000);
        ck_assert_int_lt(fbs[i].inertia.angle_cdeg, 18000);
    }
    ck_assert(crossed);
    const double turned = tsc_plant_pose(&plant).theta_rad - 1.0;
    /* the sum telescopes: two readings' rounding, 1 cdeg at most */
    ck_assert_double_eq_tol(remainder(unwrapped * PI / 18000.0 - turned, 2.0 * PI), 0.0, 2e-4);
    ck_assert_double_gt(unwrapped, 36000.0); /* more than a full turn */
}
END_TEST

START_TEST(command_stream_survives_garbage)
{
    setup_plant(TSC_PROFILE_UNICYCLE, 0.0, 0.0, 0.0);
    const uint8_t junk[] = {0x00, 0xAA, 0x13, 0xAA, 0x55, 0x02, 0x55, 0xFF};
    tsc_plant_rx(&plant, junk, sizeof junk);
    send(&plant, 250, 0);
    tsc_plant_rx(&plant, junk, 3);
    tsc_plant_step(&plant, 0.4);
    assert_pose(0.1, 0.0, 0.0, 1e-9);
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    ck_assert_uint_eq(st.commands, 1);
    ck_assert_uint_gt(st.rx.bytes_dropped, 0);
}
END_TEST

/* ---- disturbances ------------------------------------------------------------------------ */

static tsc_plant_t other;

static void init_noisy(tsc_plant_t *p, uint32_t seed)
{
    tsc_plant_config_t cfg;
    tsc_plant_config_default(&cfg, TSC_PROFILE_KOBUKI);
    cfg.seed = seed;
    cfg.wheel_noise_frac = 0.02;
    cfg.slip_max = 0.05;
    cfg.gyro_noise_rad = 0.002;
    ck_assert_int_eq(tsc_plant_init(p, &cfg), TSC_PLANT_OK);
}

/* Drives both plants the same way; returns true if every tx byte matched. */
static bool same_streams(tsc_plant_t *a, tsc_plant_t *b)
{
    bool same = true;
    for (int i = 0; i < 200; i++) {
        send(a, 250, 500);
        send(b, 250, 500);
        tsc_plant_step(a, 0.02);
        tsc_plant_step(b, 0.02);
        uint8_t ba[64], bb[64];
        const size_t na = tsc_plant_tx(a, ba, sizeof ba);
        const size_t nb = tsc_plant_tx(b, bb, sizeof bb);
        same = same && na == nb && memcmp(ba, bb, na) == 0;
    }
    return same;
}

START_TEST(noise_is_deterministic_per_seed)
{
    init_noisy(&plant, 42);
    init_noisy(&other, 42);
    ck_assert(same_streams(&plant, &other));
    ck_assert_double_eq(tsc_plant_pose(&plant).x_m, tsc_plant_pose(&other).x_m);
    init_noisy(&plant, 42);
    init_noisy(&other, 43);
    ck_assert(!same_streams(&plant, &other));
}
END_TEST

START_TEST(slip_makes_the_ground_lag_the_encoders)
{
    tsc_plant_config_t cfg;
    tsc_plant_config_default(&cfg, TSC_PROFILE_KOBUKI);
    cfg.seed = 7;
    cfg.slip_max = 0.1;
    ck_assert_int_eq(tsc_plant_init(&plant, &cfg), TSC_PLANT_OK);
    drive(&plant, 300, 0, 4.0);
    tsc_plant_status_t st;
    tsc_plant_status(&plant, &st);
    /* encoders start at 0 and stay below 65536 ticks (5.6 m) here */
    const double wheel_m = ((double)st.left_encoder + (double)st.right_encoder) / 2.0 * M_TICK;
    const double ground_m = tsc_plant_pose(&plant).x_m;
    /* mean slip 5%: the ground covers about 5% less than the wheels roll */
    ck_assert_double_lt(ground_m, 0.97 * wheel_m);
    ck_assert_double_gt(ground_m, 0.93 * wheel_m);
}
END_TEST

/* ---- the firmware's path: driver + odometry against the truth ---------------------------- */

START_TEST(driver_and_odometry_track_the_truth)
{
    setup_plant(TSC_PROFILE_KOBUKI, 2.0, 1.0, -0.5);
    tsc_odom_config_t ocfg;
    tsc_odom_config_kobuki(&ocfg);
    tsc_odom_t odom;
    const tsc_pose_t start = {2.0f, 1.0f, -0.5f};
    ck_assert_int_eq(tsc_odom_init(&odom, &ocfg, &start), TSC_ODOM_OK);
    static tsc_kobuki_parser_t parser;
    tsc_kobuki_parser_init(&parser);
    uint8_t rx[128], tx[TSC_KOBUKI_BASE_CONTROL_PACKET_LEN];
    for (int i = 0; i < 1500; i++) { /* 15 s at 100 Hz: an S-curve */
        const float w = i < 750 ? 0.8f : -0.8f;
        const tsc_kobuki_base_control_t c = tsc_kobuki_base_control_from_twist(0.3f, w);
        const int n = tsc_kobuki_encode_base_control(&c, tx, sizeof tx);
        tsc_plant_rx(&plant, tx, (size_t)n);
        tsc_plant_step(&plant, 0.01);
        const size_t got = tsc_plant_tx(&plant, rx, sizeof rx);
        size_t off = 0, used;
        tsc_kobuki_feedback_t fb;
        while (tsc_kobuki_parse_feedback(&parser, rx + off, got - off, &used, &fb)) {
            off += used;
            const tsc_odom_sample_t s = {fb.core.left_encoder, fb.core.right_encoder,
                                         fb.has_inertia, fb.inertia.angle_cdeg};
            const int r = tsc_odom_update(&odom, &s);
            ck_assert(r == TSC_ODOM_OK || r == TSC_ODOM_INITIALISED);
        }
    }
    /* the run ends on a feedback instant (15 s); measured error 0.03 mm and 1e-4 rad */
    const tsc_pose_t est = tsc_odom_pose(&odom);
    const tsc_plant_pose_t truth = tsc_plant_pose(&plant);
    ck_assert_double_le(hypot((double)est.x_m - truth.x_m, (double)est.y_m - truth.y_m), 1e-3);
    ck_assert_double_le(fabs(remainder((double)est.theta_rad - truth.theta_rad, 2.0 * PI)),
                        1e-3);
}
END_TEST

START_TEST(config_check_refuses)
{
    const char *why = NULL;
    tsc_plant_config_t cfg;
    tsc_plant_config_default(&cfg, TSC_PROFILE_KOBUKI);
    ck_assert_int_eq(tsc_plant_config_check(&cfg, &why), TSC_PLANT_OK);
    ck_assert_ptr_null(why);
    cfg.substep_s = 0.05;
    ck_assert_int_eq(tsc_plant_config_check(&cfg, &why), TSC_PLANT_EINVAL);
    ck_assert_ptr_nonnull(why);
    ck_assert_int_eq(tsc_plant_init(&plant, &cfg), TSC_PLANT_EINVAL);
    tsc_plant_config_default(&cfg, TSC_PROFILE_KOBUKI);
    cfg.slip_max = 1.0;
    ck_assert_int_eq(tsc_plant_config_check(&cfg, &why), TSC_PLANT_EINVAL);
    ck_assert_ptr_nonnull(why);
    tsc_plant_config_default(&cfg, TSC_PROFILE_KOBUKI);
    cfg.accel_max_m_s2 = 0.0;
    ck_assert_int_eq(tsc_plant_config_check(&cfg, &why), TSC_PLANT_EINVAL);
    ck_assert_ptr_nonnull(why);
    cfg.profile = TSC_PROFILE_UNICYCLE; /* no acceleration limit needed there */
    ck_assert_int_eq(tsc_plant_config_check(&cfg, &why), TSC_PLANT_OK);
    ck_assert_ptr_null(why);
    cfg.theta_rad = NAN;
    ck_assert_int_eq(tsc_plant_config_check(&cfg, &why), TSC_PLANT_EINVAL);
    ck_assert_ptr_nonnull(why);
}
END_TEST

static Suite *plant_suite(void)
{
    Suite *s = suite_create("plant");
    TCase *motion = tcase_create("motion");
    tcase_add_test(motion, kobuki_straight_line_with_ramp);
    tcase_add_test(motion, kobuki_spin_in_place_with_ramp);
    tcase_add_test(motion, kobuki_arc_is_a_circle_after_the_ramp);
    tcase_add_test(motion, unicycle_closed_forms);
    tcase_add_test(motion, unicycle_clamps_omega);
    tcase_add_test(motion, wheel_speed_saturation_keeps_radius);
    tcase_add_test(motion, acceleration_limits_hold);
    tcase_add_test(motion, command_timeout_stops_the_base);
    tcase_add_test(motion, timeout_zero_keeps_executing);
    suite_add_tcase(s, motion);
    TCase *io = tcase_create("protocol");
    tcase_add_test(io, feedback_at_50_hz);
    tcase_add_test(io, stream_has_the_real_shape);
    tcase_add_test(io, requests_are_answered);
    tcase_add_test(io, encoder_wrap_through_feedback);
    tcase_add_test(io, gyro_wraps_at_180_degrees);
    tcase_add_test(io, command_stream_survives_garbage);
    tcase_add_test(io, noise_is_deterministic_per_seed);
    tcase_add_test(io, slip_makes_the_ground_lag_the_encoders);
    tcase_add_test(io, driver_and_odometry_track_the_truth);
    tcase_add_test(io, config_check_refuses);
    suite_add_tcase(s, io);
    return s;
}

int main(void)
{
    return tsc_check_run(plant_suite());
}
