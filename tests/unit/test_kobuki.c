/* Kobuki driver: command conversion and encoding, feedback encoding and parsing, resync. */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kobuki/tsc_kobuki.h"
#include "tsc_check.h"

/* Hand-computed packets (checksum = xor of length and payload). */
static const uint8_t PKT_STRAIGHT_200[] = {0xAA, 0x55, 0x06, 0x01, 0x04, 0xC8, 0x00, 0x00, 0x00, 0xCB};
static const uint8_t PKT_SPIN_115[] = {0xAA, 0x55, 0x06, 0x01, 0x04, 0x73, 0x00, 0x01, 0x00, 0x71};
static const uint8_t PKT_ARC_LEFT[] = {0xAA, 0x55, 0x06, 0x01, 0x04, 0x02, 0x01, 0x90, 0x01, 0x91};
static const uint8_t PKT_ARC_RIGHT[] = {0xAA, 0x55, 0x06, 0x01, 0x04, 0x02, 0x01, 0x70, 0xFE, 0x8E};
static const uint8_t PKT_ARC_BACK[] = {0xAA, 0x55, 0x06, 0x01, 0x04, 0x62, 0xFF, 0x38, 0xFF, 0x59};

/* CoreSensors {ts 0x1234, bumper 1, drop 2, cliff 4, enc L 0xFFFE R 0x0102, pwm -5/7,
 * buttons 1, charger 0, battery 160, overcurrent 0} + Inertia {angle -9000, rate 1234, 1 2 3}. */
static const uint8_t PKT_FEEDBACK[] = {
    0xAA, 0x55, 0x1A, 0x01, 0x0F, 0x34, 0x12, 0x01, 0x02, 0x04, 0xFE, 0xFF, 0x02, 0x01, 0xFB,
    0x07, 0x01, 0x00, 0xA0, 0x00, 0x04, 0x07, 0xD8, 0xDC, 0xD2, 0x04, 0x01, 0x02, 0x03, 0xBB};
static const uint8_t PKT_INERTIA_ONLY[] = {0xAA, 0x55, 0x09, 0x04, 0x07, 0xD8, 0xDC,
                                           0xD2, 0x04, 0x01, 0x02, 0x03, 0xD8};

/* A real Kobuki's 50 Hz packet, laid out by hand from the protocol appendix: a 77-byte
 * payload of seven sub-payloads.
 *   CoreSensors  01 0F  ts 0x1234, bumper 2 (centre), drop 0, cliff 0, enc L 8000 R 0xE0C0,
 *                       pwm 10 / -12, buttons 0, charger 0, battery 16.3 V, overcurrent 0
 *   Dock IR      03 03  right 0, central 1, left 4
 *   Inertia      04 07  angle -45.00 deg, rate 2.50 deg/s, 0 0 0
 *   Cliff        05 06  ADC right 1800, central 1830, left 1785
 *   Current      06 02  left 120 mA, right 140 mA
 *   raw gyro     0D 0E  frame 0x5A, 6 values: (3, -5, 1143) (-2, 4, 1150)
 *   GP input     10 10  digital 0x0003, analog 4095 2048 1 0, three reserved words */
static const uint8_t PKT_STREAM_77[] = {
    0xAA, 0x55, 0x4D,
    0x01, 0x0F, 0x34, 0x12, 0x02, 0x00, 0x00, 0x40, 0x1F, 0xC0, 0xE0, 0x0A, 0xF4, 0x00, 0x00, 0xA3, 0x00,
    0x03, 0x03, 0x00, 0x01, 0x04,
    0x04, 0x07, 0x6C, 0xEE, 0xFA, 0x00, 0x00, 0x00, 0x00,
    0x05, 0x06, 0x08, 0x07, 0x26, 0x07, 0xF9, 0x06,
    0x06, 0x02, 0x0C, 0x0E,
    0x0D, 0x0E, 0x5A, 0x06, 0x03, 0x00, 0xFB, 0xFF, 0x77, 0x04, 0xFE, 0xFF, 0x04, 0x00, 0x7E, 0x04,
    0x10, 0x10, 0x03, 0x00, 0xFF, 0x0F, 0x00, 0x08, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00,
    0x41};
/* The same with three gyro samples (frame 0x5B, the third (1, 0, 1152)): 83 bytes. */
static const uint8_t PKT_STREAM_83[] = {
    0xAA, 0x55, 0x53,
    0x01, 0x0F, 0x34, 0x12, 0x02, 0x00, 0x00, 0x40, 0x1F, 0xC0, 0xE0, 0x0A, 0xF4, 0x00, 0x00, 0xA3, 0x00,
    0x03, 0x03, 0x00, 0x01, 0x04,
    0x04, 0x07, 0x6C, 0xEE, 0xFA, 0x00, 0x00, 0x00, 0x00,
    0x05, 0x06, 0x08, 0x07, 0x26, 0x07, 0xF9, 0x06,
    0x06, 0x02, 0x0C, 0x0E,
    0x0D, 0x14, 0x5B, 0x09, 0x03, 0x00, 0xFB, 0xFF, 0x77, 0x04, 0xFE, 0xFF, 0x04, 0x00, 0x7E, 0x04,
    0x01, 0x00, 0x00, 0x00, 0x80, 0x04,
    0x10, 0x10, 0x03, 0x00, 0xFF, 0x0F, 0x00, 0x08, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00,
    0xCE};
/* The answer to Request Extra (hardware | firmware | unique id): hardware 1.0.4
 * (0x00010004), firmware 1.2.0 (0x00010200), unique id 0x12345678 0x9ABCDEF0 0x0BADF00D. */
static const uint8_t PKT_VERSIONS[] = {
    0xAA, 0x55, 0x1A,
    0x0A, 0x04, 0x04, 0x00, 0x01, 0x00,
    0x0B, 0x04, 0x00, 0x02, 0x01, 0x00,
    0x13, 0x0C, 0x78, 0x56, 0x34, 0x12, 0xF0, 0xDE, 0xBC, 0x9A, 0x0D, 0xF0, 0xAD, 0x0B,
    0x59};
/* Controller Info: factory type 0, P 100000, I 100, D 2000 (kobuki_core's defaults x 1000). */
static const uint8_t PKT_CONTROLLER[] = {0xAA, 0x55, 0x0F, 0x15, 0x0D, 0x00, 0xA0, 0x86, 0x01,
                                         0x00, 0x64, 0x00, 0x00, 0x00, 0xD0, 0x07, 0x00, 0x00,
                                         0x83};
/* Commands: Request Extra with flags 0x0B (hardware, firmware, unique id), as kobuki_core's
 * GetVersionInfo; Get Controller Gain (one reserved byte). */
static const uint8_t PKT_REQUEST_VERSIONS[] = {0xAA, 0x55, 0x04, 0x09, 0x02, 0x0B, 0x00, 0x04};
static const uint8_t PKT_GET_CONTROLLER[] = {0xAA, 0x55, 0x03, 0x0E, 0x01, 0x00, 0x0C};

/* What PKT_STREAM_77 says, field by field. */
static tsc_kobuki_feedback_t stream_77(void)
{
    tsc_kobuki_feedback_t fb;
    memset(&fb, 0, sizeof fb);
    fb.has_core_sensors = fb.has_dock_ir = fb.has_inertia = fb.has_cliff = fb.has_current = true;
    fb.has_gyro_raw = fb.has_gp_input = true;
    fb.core = (tsc_kobuki_core_sensors_t){.timestamp_ms = 0x1234, .bumper = 2, .left_encoder = 8000,
                                          .right_encoder = 0xE0C0, .left_pwm = 10, .right_pwm = -12,
                                          .battery_dv = 163};
    fb.dock_ir = (tsc_kobuki_dock_ir_t){.right = 0, .central = 1, .left = 4};
    fb.inertia = (tsc_kobuki_inertia_t){.angle_cdeg = -4500, .angle_rate_cdeg_s = 250};
    fb.cliff = (tsc_kobuki_cliff_t){.right_adc = 1800, .central_adc = 1830, .left_adc = 1785};
    fb.current = (tsc_kobuki_current_t){.left_10ma = 12, .right_10ma = 14};
    fb.gyro_raw.frame_id = 0x5A;
    fb.gyro_raw.samples = 2;
    const int16_t xyz[2][3] = {{3, -5, 1143}, {-2, 4, 1150}};
    memcpy(fb.gyro_raw.xyz, xyz, sizeof xyz);
    fb.gp_input = (tsc_kobuki_gp_input_t){.digital = 3, .analog = {4095, 2048, 1, 0}};
    return fb;
}

static tsc_kobuki_feedback_t stream_83(void)
{
    tsc_kobuki_feedback_t fb = stream_77();
    fb.gyro_raw.frame_id = 0x5B;
    fb.gyro_raw.samples = 3;
    const int16_t third[3] = {1, 0, 1152};
    memcpy(fb.gyro_raw.xyz[2], third, sizeof third);
    return fb;
}

static tsc_kobuki_feedback_t versions(void)
{
    tsc_kobuki_feedback_t fb;
    memset(&fb, 0, sizeof fb);
    fb.has_hardware = fb.has_firmware = fb.has_unique_id = true;
    fb.hardware_version = 0x00010004u;
    fb.firmware_version = 0x00010200u;
    fb.unique_id[0] = 0x12345678u;
    fb.unique_id[1] = 0x9ABCDEF0u;
    fb.unique_id[2] = 0x0BADF00Du;
    return fb;
}

static tsc_kobuki_feedback_t controller(void)
{
    tsc_kobuki_feedback_t fb;
    memset(&fb, 0, sizeof fb);
    fb.has_controller = true;
    fb.controller = (tsc_kobuki_controller_t){.type = 0, .p_gain = 100000u, .i_gain = 100u,
                                              .d_gain = 2000u};
    return fb;
}

static tsc_kobuki_feedback_t sample_feedback(void)
{
    tsc_kobuki_feedback_t fb;
    memset(&fb, 0, sizeof fb);
    fb.has_core_sensors = true;
    fb.has_inertia = true;
    fb.core = (tsc_kobuki_core_sensors_t){.timestamp_ms = 0x1234, .bumper = 1, .wheel_drop = 2,
                                          .cliff = 4, .left_encoder = 0xFFFE,
                                          .right_encoder = 0x0102, .left_pwm = -5,
                                          .right_pwm = 7, .buttons = 1, .charger = 0,
                                          .battery_dv = 160, .over_current = 0};
    fb.inertia = (tsc_kobuki_inertia_t){.angle_cdeg = -9000, .angle_rate_cdeg_s = 1234,
                                        .acc = {1, 2, 3}};
    return fb;
}

static void assert_packet(const tsc_kobuki_base_control_t *cmd, const uint8_t *want,
                          size_t want_len)
{
    uint8_t buf[32];
    const int n = tsc_kobuki_encode_base_control(cmd, buf, sizeof buf);
    ck_assert_int_eq(n, (int)want_len);
    ck_assert_mem_eq(buf, want, want_len);
}

START_TEST(twist_straight)
{
    const tsc_kobuki_base_control_t c = tsc_kobuki_base_control_from_twist(0.2f, 0.0f);
    ck_assert_int_eq(c.speed_mm_s, 200);
    ck_assert_int_eq(c.radius_mm, 0);
    assert_packet(&c, PKT_STRAIGHT_200, sizeof PKT_STRAIGHT_200);
    /* below kobuki_core's 1e-4 rad/s threshold: still straight */
    const tsc_kobuki_base_control_t d = tsc_kobuki_base_control_from_twist(0.2f, 5e-5f);
    ck_assert_int_eq(d.speed_mm_s, 200);
    ck_assert_int_eq(d.radius_mm, 0);
}
END_TEST

START_TEST(twist_spin)
{
    tsc_kobuki_base_control_t c = tsc_kobuki_base_control_from_twist(0.0f, 1.0f);
    ck_assert_int_eq(c.speed_mm_s, 115); /* b * omega / 2 = 0.115 m/s */
    ck_assert_int_eq(c.radius_mm, 1);
    assert_packet(&c, PKT_SPIN_115, sizeof PKT_SPIN_115);
    c = tsc_kobuki_base_control_from_twist(0.0f, -2.0f);
    ck_assert_int_eq(c.speed_mm_s, -230);
    ck_assert_int_eq(c.radius_mm, 1);
    /* |v/omega| = 1 mm: a spin, not a 1 mm arc */
    c = tsc_kobuki_base_control_from_twist(0.001f, 1.0f);
    ck_assert_int_eq(c.radius_mm, 1);
    ck_assert_int_eq(c.speed_mm_s, 115);
}
END_TEST

START_TEST(twist_arcs)
{
    /* R = 400 mm, speed = (400 + 115) * 0.5 = 257.5 -> 258 */
    tsc_kobuki_base_control_t c = tsc_kobuki_base_control_from_twist(0.2f, 0.5f);
    ck_assert_int_eq(c.radius_mm, 400);
    ck_assert_int_eq(c.speed_mm_s, 258);
    assert_packet(&c, PKT_ARC_LEFT, sizeof PKT_ARC_LEFT);
    /* right turn: R = -400, speed = (-400 - 115) * -0.5 = 257.5 -> 258 */
    c = tsc_kobuki_base_control_from_twist(0.2f, -0.5f);
    ck_assert_int_eq(c.radius_mm, -400);
    ck_assert_int_eq(c.speed_mm_s, 258);
    assert_packet(&c, PKT_ARC_RIGHT, sizeof PKT_ARC_RIGHT);
    /* reversing while turning left: R = -200, speed = (-200 - 115) * 0.5 = -157.5 -> -158 */
    c = tsc_kobuki_base_control_from_twist(-0.1f, 0.5f);
    ck_assert_int_eq(c.radius_mm, -200);
    ck_assert_int_eq(c.speed_mm_s, -158);
    assert_packet(&c, PKT_ARC_BACK, sizeof PKT_ARC_BACK);
}
END_TEST

START_TEST(twist_huge_radius_is_straight)
{
    /* 0.3 / 2e-4 = 1500 m: beyond int16 mm, sent straight rather than clamped to 32.767 m */
    tsc_kobuki_base_control_t c = tsc_kobuki_base_control_from_twist(0.3f, 2e-4f);
    ck_assert_int_eq(c.radius_mm, 0);
    ck_assert_int_eq(c.speed_mm_s, 300);
    /* just inside int16: a real arc */
    c = tsc_kobuki_base_control_from_twist(0.3f, 0.3f / 32.0f);
    ck_assert_int_eq(c.radius_mm, 32000);
}
END_TEST

START_TEST(twist_saturates_and_refuses_nonfinite)
{
    tsc_kobuki_base_control_t c = tsc_kobuki_base_control_from_twist(40.0f, 0.0f);
    ck_assert_int_eq(c.speed_mm_s, INT16_MAX);
    c = tsc_kobuki_base_control_from_twist(-40.0f, 0.0f);
    ck_assert_int_eq(c.speed_mm_s, INT16_MIN);
    c = tsc_kobuki_base_control_from_twist(NAN, 1.0f);
    ck_assert_int_eq(c.speed_mm_s, 0);
    ck_assert_int_eq(c.radius_mm, 0);
    c = tsc_kobuki_base_control_from_twist(0.2f, INFINITY);
    ck_assert_int_eq(c.speed_mm_s, 0);
    ck_assert_int_eq(c.radius_mm, 0);
}
END_TEST

START_TEST(twist_round_trip)
{
    /* Rounding to whole mm and mm/s bounds the error: see the derivation in README.md. */
    for (int i = -14; i <= 14; i++) {
        for (int j = -30; j <= 30; j++) {
            const float v = 0.05f * (float)i;
            const float w = 0.1f * (float)j;
            const tsc_kobuki_base_control_t c = tsc_kobuki_base_control_from_twist(v, w);
            float v2, w2;
            tsc_kobuki_base_control_to_twist(&c, &v2, &w2);
            ck_assert_msg(fabsf(v2 - v) <= 5e-3f && fabsf(w2 - w) <= 5e-3f,
                          "v %g w %g -> (%d, %d) -> v %g w %g", (double)v, (double)w,
                          c.speed_mm_s, c.radius_mm, (double)v2, (double)w2);
        }
    }
    /* radius -1 is the mirrored spin */
    const tsc_kobuki_base_control_t neg = {115, -1};
    float v, w;
    tsc_kobuki_base_control_to_twist(&neg, &v, &w);
    ck_assert_float_eq_tol(w, -1.0f, 1e-6f);
    ck_assert_float_eq_tol(v, 0.0f, 1e-9f);
}
END_TEST

START_TEST(encode_no_space)
{
    uint8_t buf[TSC_KOBUKI_FEEDBACK_PACKET_MAX];
    const tsc_kobuki_base_control_t c = {100, 0};
    ck_assert_int_eq(tsc_kobuki_encode_base_control(&c, buf, 9), TSC_KOBUKI_ENOSPC);
    tsc_kobuki_feedback_t fb = sample_feedback();
    ck_assert_int_eq(tsc_kobuki_encode_feedback(&fb, buf, 29), TSC_KOBUKI_ENOSPC);
    fb.has_core_sensors = false;
    fb.has_inertia = false;
    ck_assert_int_eq(tsc_kobuki_encode_feedback(&fb, buf, sizeof buf), TSC_KOBUKI_EINVAL);
}
END_TEST

START_TEST(feedback_encode_matches_hand_bytes)
{
    uint8_t buf[64];
    tsc_kobuki_feedback_t fb = sample_feedback();
    int n = tsc_kobuki_encode_feedback(&fb, buf, sizeof buf);
    ck_assert_int_eq(n, (int)sizeof PKT_FEEDBACK);
    ck_assert_mem_eq(buf, PKT_FEEDBACK, sizeof PKT_FEEDBACK);
    fb.has_core_sensors = false;
    n = tsc_kobuki_encode_feedback(&fb, buf, sizeof buf);
    ck_assert_int_eq(n, (int)sizeof PKT_INERTIA_ONLY);
    ck_assert_mem_eq(buf, PKT_INERTIA_ONLY, sizeof PKT_INERTIA_ONLY);
}
END_TEST

/* Every flag and every field of the flagged sub-payloads. */
static void assert_feedback_eq(const tsc_kobuki_feedback_t *a, const tsc_kobuki_feedback_t *b)
{
    ck_assert_int_eq(a->has_core_sensors, b->has_core_sensors);
    ck_assert_int_eq(a->has_dock_ir, b->has_dock_ir);
    ck_assert_int_eq(a->has_inertia, b->has_inertia);
    ck_assert_int_eq(a->has_cliff, b->has_cliff);
    ck_assert_int_eq(a->has_current, b->has_current);
    ck_assert_int_eq(a->has_gyro_raw, b->has_gyro_raw);
    ck_assert_int_eq(a->has_gp_input, b->has_gp_input);
    ck_assert_int_eq(a->has_hardware, b->has_hardware);
    ck_assert_int_eq(a->has_firmware, b->has_firmware);
    ck_assert_int_eq(a->has_unique_id, b->has_unique_id);
    ck_assert_int_eq(a->has_controller, b->has_controller);
    if (a->has_core_sensors) {
        ck_assert_int_eq(a->core.timestamp_ms, b->core.timestamp_ms);
        ck_assert_int_eq(a->core.bumper, b->core.bumper);
        ck_assert_int_eq(a->core.wheel_drop, b->core.wheel_drop);
        ck_assert_int_eq(a->core.cliff, b->core.cliff);
        ck_assert_int_eq(a->core.left_encoder, b->core.left_encoder);
        ck_assert_int_eq(a->core.right_encoder, b->core.right_encoder);
        ck_assert_int_eq(a->core.left_pwm, b->core.left_pwm);
        ck_assert_int_eq(a->core.right_pwm, b->core.right_pwm);
        ck_assert_int_eq(a->core.buttons, b->core.buttons);
        ck_assert_int_eq(a->core.charger, b->core.charger);
        ck_assert_int_eq(a->core.battery_dv, b->core.battery_dv);
        ck_assert_int_eq(a->core.over_current, b->core.over_current);
    }
    if (a->has_dock_ir) {
        ck_assert_int_eq(a->dock_ir.right, b->dock_ir.right);
        ck_assert_int_eq(a->dock_ir.central, b->dock_ir.central);
        ck_assert_int_eq(a->dock_ir.left, b->dock_ir.left);
    }
    if (a->has_inertia) {
        ck_assert_int_eq(a->inertia.angle_cdeg, b->inertia.angle_cdeg);
        ck_assert_int_eq(a->inertia.angle_rate_cdeg_s, b->inertia.angle_rate_cdeg_s);
        ck_assert_mem_eq(a->inertia.acc, b->inertia.acc, 3);
    }
    if (a->has_cliff) {
        ck_assert_int_eq(a->cliff.right_adc, b->cliff.right_adc);
        ck_assert_int_eq(a->cliff.central_adc, b->cliff.central_adc);
        ck_assert_int_eq(a->cliff.left_adc, b->cliff.left_adc);
    }
    if (a->has_current) {
        ck_assert_int_eq(a->current.left_10ma, b->current.left_10ma);
        ck_assert_int_eq(a->current.right_10ma, b->current.right_10ma);
    }
    if (a->has_gyro_raw) {
        ck_assert_int_eq(a->gyro_raw.frame_id, b->gyro_raw.frame_id);
        ck_assert_int_eq(a->gyro_raw.samples, b->gyro_raw.samples);
        for (size_t k = 0; k < a->gyro_raw.samples; k++) {
            for (size_t axis = 0; axis < 3; axis++) {
                ck_assert_int_eq(a->gyro_raw.xyz[k][axis], b->gyro_raw.xyz[k][axis]);
            }
        }
    }
    if (a->has_gp_input) {
        ck_assert_int_eq(a->gp_input.digital, b->gp_input.digital);
        for (size_t k = 0; k < 4; k++) {
            ck_assert_int_eq(a->gp_input.analog[k], b->gp_input.analog[k]);
        }
    }
    if (a->has_hardware) {
        ck_assert_uint_eq(a->hardware_version, b->hardware_version);
    }
    if (a->has_firmware) {
        ck_assert_uint_eq(a->firmware_version, b->firmware_version);
    }
    if (a->has_unique_id) {
        ck_assert_mem_eq(a->unique_id, b->unique_id, sizeof a->unique_id);
    }
    if (a->has_controller) {
        ck_assert_int_eq(a->controller.type, b->controller.type);
        ck_assert_uint_eq(a->controller.p_gain, b->controller.p_gain);
        ck_assert_uint_eq(a->controller.i_gain, b->controller.i_gain);
        ck_assert_uint_eq(a->controller.d_gain, b->controller.d_gain);
    }
}

/* Feeds a whole buffer in chunks of `chunk` bytes; returns the packets found (up to max). */
static size_t feed_all(tsc_kobuki_parser_t *p, const uint8_t *data, size_t len, size_t chunk,
                       tsc_kobuki_feedback_t *found, size_t max)
{
    size_t count = 0;
    for (size_t at = 0; at < len; at += chunk) {
        const size_t n = len - at < chunk ? len - at : chunk;
        size_t off = 0, used;
        tsc_kobuki_feedback_t fb;
        while (tsc_kobuki_parse_feedback(p, data + at + off, n - off, &used, &fb)) {
            off += used;
            if (count < max) {
                found[count] = fb;
            }
            count++;
        }
        ck_assert_uint_eq(off + used, n);
    }
    return count;
}

START_TEST(feedback_parse_hand_bytes)
{
    const tsc_kobuki_feedback_t want = sample_feedback();
    for (size_t chunk = 1; chunk <= sizeof PKT_FEEDBACK; chunk++) {
        tsc_kobuki_parser_t p;
        tsc_kobuki_parser_init(&p);
        tsc_kobuki_feedback_t got[2];
        ck_assert_uint_eq(feed_all(&p, PKT_FEEDBACK, sizeof PKT_FEEDBACK, chunk, got, 2), 1);
        assert_feedback_eq(&got[0], &want);
        ck_assert_uint_eq(p.stats.packets_ok, 1);
        ck_assert_uint_eq(p.stats.bytes_dropped, 0);
        ck_assert_uint_eq(tsc_kobuki_parser_pending(&p), 0);
    }
}
END_TEST

START_TEST(feedback_checksum_and_length_errors)
{
    uint8_t bad[sizeof PKT_FEEDBACK];
    memcpy(bad, PKT_FEEDBACK, sizeof bad);
    bad[10] ^= 0x40; /* corrupt a payload byte */
    const uint8_t short_len[] = {0xAA, 0x55, 0x02, 0x01, 0x00, 0x03};
    uint8_t stream[128];
    size_t n = 0;
    memcpy(stream + n, bad, sizeof bad), n += sizeof bad;
    memcpy(stream + n, short_len, sizeof short_len), n += sizeof short_len;
    memcpy(stream + n, PKT_FEEDBACK, sizeof PKT_FEEDBACK), n += sizeof PKT_FEEDBACK;

    tsc_kobuki_parser_t p;
    tsc_kobuki_parser_init(&p);
    tsc_kobuki_feedback_t got[4];
    ck_assert_uint_eq(feed_all(&p, stream, n, 7, got, 4), 1);
    const tsc_kobuki_feedback_t want = sample_feedback();
    assert_feedback_eq(&got[0], &want);
    ck_assert_uint_eq(p.stats.checksum_errors, 1);
    ck_assert_uint_eq(p.stats.malformed, 1);
    ck_assert_uint_eq(p.stats.packets_ok, 1);
    ck_assert_uint_eq(p.stats.bytes_dropped, sizeof bad + sizeof short_len);
}
END_TEST

START_TEST(feedback_unknown_subpayload_skipped)
{
    /* EEPROM (id 15, not decoded here) before CoreSensors+Inertia: skipped by its length. */
    uint8_t pkt[64] = {0xAA, 0x55, 0, 0x0F, 0x03, 0x10, 0x20, 0x30};
    const size_t known = sizeof PKT_FEEDBACK - 4;
    memcpy(pkt + 8, PKT_FEEDBACK + 3, known);
    const size_t payload = 5 + known;
    pkt[2] = (uint8_t)payload;
    uint8_t cs = pkt[2];
    for (size_t i = 0; i < payload; i++) {
        cs ^= pkt[3 + i];
    }
    pkt[3 + payload] = cs;

    tsc_kobuki_parser_t p;
    tsc_kobuki_parser_init(&p);
    tsc_kobuki_feedback_t got[2];
    ck_assert_uint_eq(feed_all(&p, pkt, payload + 4, 64, got, 2), 1);
    const tsc_kobuki_feedback_t want = sample_feedback();
    assert_feedback_eq(&got[0], &want);
    ck_assert_uint_eq(p.stats.unknown_subpayloads, 1);
}
END_TEST

START_TEST(feedback_structure_mismatch_rejected)
{
    /* checksum right, but the sub-payload length runs past the payload */
    const uint8_t pkt[] = {0xAA, 0x55, 0x03, 0x01, 0x05, 0x00, 0x03 ^ 0x01 ^ 0x05};
    tsc_kobuki_parser_t p;
    tsc_kobuki_parser_init(&p);
    tsc_kobuki_feedback_t got[1];
    ck_assert_uint_eq(feed_all(&p, pkt, sizeof pkt, 3, got, 1), 0);
    ck_assert_uint_eq(p.stats.malformed, 1);
    ck_assert_uint_eq(p.stats.packets_ok, 0);
}
END_TEST

START_TEST(feedback_found_behind_false_header_and_truncation)
{
    /* A false header claiming 64 bytes swallows a real packet; a truncated packet is cut
     * off by the next one. Both real packets must still be found. */
    uint8_t stream[256];
    size_t n = 0;
    stream[n++] = 0xAA;
    stream[n++] = 0x55;
    stream[n++] = 64;
    memcpy(stream + n, PKT_FEEDBACK, sizeof PKT_FEEDBACK), n += sizeof PKT_FEEDBACK;
    memcpy(stream + n, PKT_FEEDBACK, 12), n += 12; /* truncated */
    memcpy(stream + n, PKT_INERTIA_ONLY, sizeof PKT_INERTIA_ONLY), n += sizeof PKT_INERTIA_ONLY;
    for (int i = 0; i < 40; i++) {
        stream[n++] = (uint8_t)(0x11 * i);
    }
    tsc_kobuki_parser_t p;
    tsc_kobuki_parser_init(&p);
    tsc_kobuki_feedback_t got[4];
    ck_assert_uint_eq(feed_all(&p, stream, n, 5, got, 4), 2);
    const tsc_kobuki_feedback_t want = sample_feedback();
    assert_feedback_eq(&got[0], &want);
    ck_assert(!got[1].has_core_sensors && got[1].has_inertia);
    ck_assert_int_eq(got[1].inertia.angle_cdeg, -9000);
    ck_assert_uint_eq(p.stats.bytes_dropped + tsc_kobuki_parser_pending(&p),
                      n - sizeof PKT_FEEDBACK - sizeof PKT_INERTIA_ONLY);
}
END_TEST

START_TEST(command_parse)
{
    /* base control, then a sound-sequence command (id 4 len 1) and another base control */
    uint8_t stream[64];
    size_t n = 0;
    memcpy(stream + n, PKT_ARC_RIGHT, sizeof PKT_ARC_RIGHT), n += sizeof PKT_ARC_RIGHT;
    const uint8_t sound[] = {0xAA, 0x55, 0x03, 0x04, 0x01, 0x05, 0x03 ^ 0x04 ^ 0x01 ^ 0x05};
    memcpy(stream + n, sound, sizeof sound), n += sizeof sound;
    memcpy(stream + n, PKT_SPIN_115, sizeof PKT_SPIN_115), n += sizeof PKT_SPIN_115;

    tsc_kobuki_parser_t p;
    tsc_kobuki_parser_init(&p);
    tsc_kobuki_command_t cmd[3];
    size_t count = 0, off = 0, used;
    tsc_kobuki_command_t c;
    while (tsc_kobuki_parse_command(&p, stream + off, n - off, &used, &c)) {
        off += used;
        ck_assert_uint_lt(count, 3);
        cmd[count++] = c;
    }
    ck_assert_uint_eq(count, 3);
    ck_assert(cmd[0].has_base_control);
    ck_assert_int_eq(cmd[0].base.speed_mm_s, 258);
    ck_assert_int_eq(cmd[0].base.radius_mm, -400);
    ck_assert(!cmd[1].has_base_control);
    ck_assert(cmd[2].has_base_control);
    ck_assert_int_eq(cmd[2].base.speed_mm_s, 115);
    ck_assert_int_eq(cmd[2].base.radius_mm, 1);
    ck_assert_uint_eq(p.stats.unknown_subpayloads, 1);
}
END_TEST

/* ---- the real stream shape ---------------------------------------------------------- */

START_TEST(stream_packets_every_field)
{
    const struct {
        const uint8_t *bytes;
        size_t len;
        tsc_kobuki_feedback_t want;
    } cases[] = {{PKT_STREAM_77, sizeof PKT_STREAM_77, stream_77()},
                 {PKT_STREAM_83, sizeof PKT_STREAM_83, stream_83()},
                 {PKT_VERSIONS, sizeof PKT_VERSIONS, versions()},
                 {PKT_CONTROLLER, sizeof PKT_CONTROLLER, controller()}};
    ck_assert_uint_eq(PKT_STREAM_77[2], 77);
    ck_assert_uint_eq(PKT_STREAM_83[2], 83);
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        /* the encoder writes exactly the hand-made bytes */
        uint8_t buf[TSC_KOBUKI_FEEDBACK_PACKET_MAX];
        const int n = tsc_kobuki_encode_feedback(&cases[c].want, buf, sizeof buf);
        ck_assert_int_eq(n, (int)cases[c].len);
        ck_assert_mem_eq(buf, cases[c].bytes, cases[c].len);
        ck_assert_int_eq(tsc_kobuki_encode_feedback(&cases[c].want, buf, cases[c].len - 1u),
                         TSC_KOBUKI_ENOSPC);
        /* and the parser gives back every field, in any chunking */
        for (size_t chunk = 1; chunk <= cases[c].len; chunk++) {
            tsc_kobuki_parser_t p;
            tsc_kobuki_parser_init(&p);
            tsc_kobuki_feedback_t got[2];
            ck_assert_uint_eq(feed_all(&p, cases[c].bytes, cases[c].len, chunk, got, 2), 1);
            assert_feedback_eq(&got[0], &cases[c].want);
            ck_assert_uint_eq(p.stats.unknown_subpayloads, 0);
            ck_assert_uint_eq(p.stats.bytes_dropped, 0);
        }
    }
    /* the largest packet: every sub-payload, eight gyro samples */
    tsc_kobuki_feedback_t all = stream_83();
    const tsc_kobuki_feedback_t v = versions(), ctl = controller();
    all.has_hardware = all.has_firmware = all.has_unique_id = all.has_controller = true;
    all.hardware_version = v.hardware_version;
    all.firmware_version = v.firmware_version;
    memcpy(all.unique_id, v.unique_id, sizeof all.unique_id);
    all.controller = ctl.controller;
    all.gyro_raw.samples = TSC_KOBUKI_GYRO_SAMPLES_MAX;
    for (size_t k = 0; k < TSC_KOBUKI_GYRO_SAMPLES_MAX; k++) {
        all.gyro_raw.xyz[k][0] = (int16_t)(-1000 * (int)k);
        all.gyro_raw.xyz[k][2] = (int16_t)(3000 + (int)k);
    }
    uint8_t big[TSC_KOBUKI_FEEDBACK_PACKET_MAX];
    ck_assert_int_eq(tsc_kobuki_encode_feedback(&all, big, sizeof big), (int)sizeof big);
    tsc_kobuki_parser_t p;
    tsc_kobuki_parser_init(&p);
    tsc_kobuki_feedback_t got[2];
    ck_assert_uint_eq(feed_all(&p, big, sizeof big, 13, got, 2), 1);
    assert_feedback_eq(&got[0], &all);
    all.gyro_raw.samples = TSC_KOBUKI_GYRO_SAMPLES_MAX + 1u;
    ck_assert_int_eq(tsc_kobuki_encode_feedback(&all, big, sizeof big), TSC_KOBUKI_EINVAL);
}
END_TEST

/* Builds a packet from a payload (header, length and checksum around it). */
static size_t wrap(const uint8_t *payload, size_t len, uint8_t *out)
{
    out[0] = 0xAA;
    out[1] = 0x55;
    out[2] = (uint8_t)len;
    uint8_t cs = (uint8_t)len;
    for (size_t i = 0; i < len; i++) {
        out[3 + i] = payload[i];
        cs ^= payload[i];
    }
    out[3 + len] = cs;
    return len + 4u;
}

START_TEST(known_ids_at_other_lengths_are_skipped)
{
    /* Cliff with 4 bytes, a raw gyro whose count is not whole samples, one whose count does
     * not match its length, one with 9 samples (beyond the buffer), then a good Current. */
    const uint8_t payload[] = {0x05, 0x04, 1, 2, 3, 4,
                               0x0D, 0x06, 0x01, 0x02, 0xAA, 0xBB, 0xCC, 0xDD,
                               0x0D, 0x08, 0x01, 0x06, 1, 2, 3, 4, 5, 6,
                               0x0D, 0x38, 0x01, 0x1B, [81] = 0x00, 0x06, 0x02, 0x07, 0x09};
    uint8_t pkt[TSC_KOBUKI_PACKET_MAX];
    const size_t n = wrap(payload, sizeof payload, pkt);
    tsc_kobuki_parser_t p;
    tsc_kobuki_parser_init(&p);
    tsc_kobuki_feedback_t got[2];
    ck_assert_uint_eq(feed_all(&p, pkt, n, n, got, 2), 1);
    ck_assert_uint_eq(p.stats.unknown_subpayloads, 4);
    ck_assert(!got[0].has_cliff && !got[0].has_gyro_raw);
    ck_assert(got[0].has_current);
    ck_assert_uint_eq(got[0].current.left_10ma, 7);
    ck_assert_uint_eq(got[0].current.right_10ma, 9);
    /* an empty raw gyro (count 0) is a valid sub-payload */
    const uint8_t empty[] = {0x0D, 0x02, 0x33, 0x00};
    const size_t m = wrap(empty, sizeof empty, pkt);
    tsc_kobuki_parser_init(&p);
    ck_assert_uint_eq(feed_all(&p, pkt, m, m, got, 2), 1);
    ck_assert(got[0].has_gyro_raw);
    ck_assert_uint_eq(got[0].gyro_raw.frame_id, 0x33);
    ck_assert_uint_eq(got[0].gyro_raw.samples, 0);
}
END_TEST

START_TEST(commands_request_extra_and_controller)
{
    tsc_kobuki_command_t c;
    memset(&c, 0, sizeof c);
    c.has_request_extra = true;
    c.request_flags = TSC_KOBUKI_REQUEST_HARDWARE | TSC_KOBUKI_REQUEST_FIRMWARE |
                      TSC_KOBUKI_REQUEST_UNIQUE_ID;
    uint8_t buf[TSC_KOBUKI_COMMAND_PACKET_MAX];
    ck_assert_int_eq(tsc_kobuki_encode_command(&c, buf, sizeof buf), (int)sizeof PKT_REQUEST_VERSIONS);
    ck_assert_mem_eq(buf, PKT_REQUEST_VERSIONS, sizeof PKT_REQUEST_VERSIONS);
    memset(&c, 0, sizeof c);
    c.has_get_controller = true;
    ck_assert_int_eq(tsc_kobuki_encode_command(&c, buf, sizeof buf), (int)sizeof PKT_GET_CONTROLLER);
    ck_assert_mem_eq(buf, PKT_GET_CONTROLLER, sizeof PKT_GET_CONTROLLER);
    memset(&c, 0, sizeof c);
    ck_assert_int_eq(tsc_kobuki_encode_command(&c, buf, sizeof buf), TSC_KOBUKI_EINVAL);
    /* all three at once: the largest command packet */
    c.has_base_control = c.has_request_extra = c.has_get_controller = true;
    c.base = (tsc_kobuki_base_control_t){-300, 1};
    c.request_flags = 0x0Bu;
    ck_assert_int_eq(tsc_kobuki_encode_command(&c, buf, sizeof buf - 1u), TSC_KOBUKI_ENOSPC);
    ck_assert_int_eq(tsc_kobuki_encode_command(&c, buf, sizeof buf), (int)sizeof buf);

    /* the plant's side: each decoded, in one byte at a time */
    uint8_t stream[64];
    size_t n = 0;
    memcpy(stream + n, PKT_REQUEST_VERSIONS, sizeof PKT_REQUEST_VERSIONS), n += sizeof PKT_REQUEST_VERSIONS;
    memcpy(stream + n, PKT_GET_CONTROLLER, sizeof PKT_GET_CONTROLLER), n += sizeof PKT_GET_CONTROLLER;
    memcpy(stream + n, buf, sizeof buf), n += sizeof buf;
    tsc_kobuki_parser_t p;
    tsc_kobuki_parser_init(&p);
    tsc_kobuki_command_t got[3];
    size_t count = 0;
    for (size_t at = 0; at < n; at++) {
        size_t used;
        tsc_kobuki_command_t one;
        size_t off = 0;
        while (tsc_kobuki_parse_command(&p, stream + at + off, 1u - off, &used, &one)) {
            off += used;
            ck_assert_uint_lt(count, 3);
            got[count++] = one;
        }
    }
    ck_assert_uint_eq(count, 3);
    ck_assert(got[0].has_request_extra && !got[0].has_base_control && !got[0].has_get_controller);
    ck_assert_uint_eq(got[0].request_flags, 0x0B);
    ck_assert(got[1].has_get_controller && !got[1].has_request_extra && !got[1].has_base_control);
    ck_assert(got[2].has_base_control && got[2].has_request_extra && got[2].has_get_controller);
    ck_assert_int_eq(got[2].base.speed_mm_s, -300);
    ck_assert_int_eq(got[2].base.radius_mm, 1);
    ck_assert_uint_eq(got[2].request_flags, 0x0B);
    ck_assert_uint_eq(p.stats.unknown_subpayloads, 0);
}
END_TEST

/* Line noise, false headers, truncated packets and the recorded shapes, fed 1 byte and 4 KB
 * at a time: every real packet comes out in order with every field. */
enum { N_SHAPED = 600 };
static uint8_t g_noisy[N_SHAPED * (sizeof PKT_STREAM_83 + 70)];
static tsc_kobuki_feedback_t g_noisy_found[N_SHAPED + 16];

START_TEST(recorded_shapes_through_noise_any_chunking)
{
    static const uint8_t *const shapes[] = {PKT_STREAM_77, PKT_STREAM_83, PKT_VERSIONS, PKT_CONTROLLER};
    static const size_t lens[] = {sizeof PKT_STREAM_77, sizeof PKT_STREAM_83, sizeof PKT_VERSIONS,
                                  sizeof PKT_CONTROLLER};
    tsc_kobuki_feedback_t wants[4];
    wants[0] = stream_77();
    wants[1] = stream_83();
    wants[2] = versions();
    wants[3] = controller();
    uint32_t x = 12345u;
    size_t n = 0;
    uint8_t order[N_SHAPED];
    for (size_t i = 0; i < N_SHAPED; i++) {
        x = x * 1103515245u + 12345u;
        const uint32_t noise = (x >> 16) % 6u;
        if (noise == 1u) { /* a false header claiming a real packet's length */
            g_noisy[n++] = 0xAA, g_noisy[n++] = 0x55, g_noisy[n++] = 0x4D;
        } else if (noise == 2u) { /* a truncated recorded packet */
            memcpy(g_noisy + n, PKT_STREAM_77, 40), n += 40;
        } else if (noise == 3u) { /* line noise, header bytes included */
            for (size_t k = 0; k < 1u + (x >> 8) % 40u; k++) {
                x = x * 1103515245u + 12345u;
                g_noisy[n++] = (k % 7u == 0u) ? 0xAA : (uint8_t)(x >> 16);
            }
        }
        order[i] = (uint8_t)(i % 20u == 0u ? 2u : i % 33u == 0u ? 3u : (i & 1u));
        memcpy(g_noisy + n, shapes[order[i]], lens[order[i]]);
        n += lens[order[i]];
    }
    /* the base keeps streaming: a false header at the end is outlasted */
    for (size_t k = 0; k < 4; k++) {
        memcpy(g_noisy + n, PKT_STREAM_77, sizeof PKT_STREAM_77), n += sizeof PKT_STREAM_77;
    }
    ck_assert_uint_le(n, sizeof g_noisy);
    const size_t chunks[] = {1u, 4096u};
    for (size_t c = 0; c < 2; c++) {
        tsc_kobuki_parser_t p;
        tsc_kobuki_parser_init(&p);
        const size_t found = feed_all(&p, g_noisy, n, chunks[c], g_noisy_found,
                                      sizeof g_noisy_found / sizeof g_noisy_found[0]);
        ck_assert_uint_eq(found, N_SHAPED + 4u); /* no garbage packet validated here */
        for (size_t i = 0; i < N_SHAPED; i++) {
            assert_feedback_eq(&g_noisy_found[i], &wants[order[i]]);
        }
        ck_assert_uint_gt(p.stats.bytes_dropped, 0);
        ck_assert_uint_eq(p.stats.unknown_subpayloads, 0);
    }
}
END_TEST

/* ---- random garbage with valid packets inside -------------------------------------------- */

static uint32_t rng_state;
static uint32_t rnd(void)
{
    /* xorshift32 */
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}

static tsc_kobuki_feedback_t random_feedback(uint16_t seq)
{
    tsc_kobuki_feedback_t fb;
    memset(&fb, 0, sizeof fb);
    const uint32_t kind = rnd() % 3u;
    fb.has_core_sensors = kind != 2u;
    fb.has_inertia = kind != 1u || !fb.has_core_sensors;
    fb.core.timestamp_ms = seq;
    fb.core.left_encoder = (uint16_t)rnd();
    fb.core.right_encoder = (uint16_t)rnd();
    fb.core.bumper = (uint8_t)rnd();
    fb.core.left_pwm = (int8_t)(uint8_t)rnd();
    fb.core.battery_dv = (uint8_t)rnd();
    fb.inertia.angle_cdeg = (int16_t)(seq * 7);
    fb.inertia.angle_rate_cdeg_s = (int16_t)(uint16_t)rnd();
    fb.inertia.acc[1] = (uint8_t)rnd();
    /* the other sub-payloads, each present or not, with random contents */
    const uint32_t extra = rnd();
    fb.has_dock_ir = (extra & 1u) != 0u;
    fb.dock_ir.central = (uint8_t)rnd();
    fb.has_cliff = (extra & 2u) != 0u;
    fb.cliff.left_adc = (uint16_t)rnd();
    fb.has_current = (extra & 4u) != 0u;
    fb.current.right_10ma = (uint8_t)rnd();
    fb.has_gyro_raw = (extra & 8u) != 0u;
    fb.gyro_raw.frame_id = (uint8_t)rnd();
    fb.gyro_raw.samples = (uint8_t)(rnd() % (TSC_KOBUKI_GYRO_SAMPLES_MAX + 1u));
    for (size_t k = 0; k < fb.gyro_raw.samples; k++) {
        fb.gyro_raw.xyz[k][k % 3u] = (int16_t)(uint16_t)rnd();
    }
    fb.has_gp_input = (extra & 16u) != 0u;
    fb.gp_input.analog[3] = (uint16_t)rnd();
    fb.has_unique_id = (extra & 32u) != 0u;
    fb.unique_id[1] = rnd();
    return fb;
}

/* Appends hostile garbage: random bytes, false headers, truncated and corrupted packets. */
static size_t put_garbage(uint8_t *out)
{
    size_t n = 0;
    const uint32_t kind = rnd() % 6u;
    if (kind == 0u) {
        return 0;
    }
    const size_t len = rnd() % 80u;
    for (size_t i = 0; i < len; i++) {
        out[n++] = (uint8_t)rnd();
    }
    if (kind == 2u) { /* false header with a random length */
        out[n++] = 0xAA;
        out[n++] = 0x55;
        out[n++] = (uint8_t)rnd();
    } else if (kind == 3u || kind == 4u) { /* truncated, or one byte corrupted */
        uint8_t pkt[TSC_KOBUKI_FEEDBACK_PACKET_MAX];
        tsc_kobuki_feedback_t fb = random_feedback((uint16_t)rnd());
        const size_t pl = (size_t)tsc_kobuki_encode_feedback(&fb, pkt, sizeof pkt);
        if (kind == 3u) {
            const size_t cut = 1u + rnd() % (pl - 1u);
            memcpy(out + n, pkt, cut), n += cut;
        } else {
            pkt[3u + rnd() % (pl - 3u)] ^= (uint8_t)(1u + rnd() % 255u);
            memcpy(out + n, pkt, pl), n += pl;
        }
    } else if (kind == 5u) { /* header bytes alone */
        out[n++] = 0xAA;
        if (rnd() & 1u) {
            out[n++] = 0x55;
        }
    }
    return n;
}

enum { N_PACKETS = 4000 };
static uint8_t g_stream[(N_PACKETS + 12) * (TSC_KOBUKI_FEEDBACK_PACKET_MAX + 120)];
static tsc_kobuki_feedback_t g_sent[N_PACKETS];
static tsc_kobuki_feedback_t g_found[N_PACKETS + 80];

START_TEST(garbage_stream_keeps_every_packet)
{
    const uint32_t seeds[] = {1u, 0x9E3779B9u, 20240607u};
    for (size_t s = 0; s < sizeof seeds / sizeof seeds[0]; s++) {
        rng_state = seeds[s];
        size_t n = 0, good_bytes = 0;
        for (uint16_t i = 0; i < N_PACKETS; i++) {
            n += put_garbage(g_stream + n);
            g_sent[i] = random_feedback(i);
            const int len = tsc_kobuki_encode_feedback(&g_sent[i], g_stream + n,
                                                       TSC_KOBUKI_FEEDBACK_PACKET_MAX);
            ck_assert_int_gt(len, 0);
            n += (size_t)len;
            good_bytes += (size_t)len;
        }
        /* The base keeps streaming: a false header near the end only delays packets until
         * its claimed length (at most 255 bytes) has arrived. */
        for (uint16_t i = 0; i < 12; i++) {
            tsc_kobuki_feedback_t tail = sample_feedback();
            tail.core.timestamp_ms = (uint16_t)(50000u + i);
            n += (size_t)tsc_kobuki_encode_feedback(&tail, g_stream + n,
                                                    TSC_KOBUKI_FEEDBACK_PACKET_MAX);
            good_bytes += sizeof PKT_FEEDBACK;
        }
        tsc_kobuki_parser_t p;
        tsc_kobuki_parser_init(&p);
        /* random chunk sizes, 1..64 bytes */
        size_t found = 0;
        for (size_t at = 0; at < n;) {
            size_t chunk = 1u + rnd() % 64u;
            chunk = chunk > n - at ? n - at : chunk;
            found += feed_all(&p, g_stream + at, chunk, chunk, g_found + found,
                              sizeof g_found / sizeof g_found[0] - found);
            at += chunk;
        }
        /* every sent packet, in order; anything else is a garbage packet that validated */
        size_t j = 0;
        for (size_t i = 0; i < N_PACKETS; i++) {
            while (j < found && !(g_found[j].has_core_sensors == g_sent[i].has_core_sensors &&
                                  g_found[j].has_inertia == g_sent[i].has_inertia &&
                                  (g_sent[i].has_core_sensors
                                       ? g_found[j].core.timestamp_ms == i
                                       : g_found[j].inertia.angle_cdeg == (int16_t)(i * 7)))) {
                j++;
            }
            ck_assert_msg(j < found, "seed %u: packet %zu lost", seeds[s], i);
            assert_feedback_eq(&g_found[j], &g_sent[i]);
            j++;
        }
        ck_assert_uint_ge(p.stats.packets_ok, N_PACKETS + 12u);
        ck_assert_uint_gt(p.stats.checksum_errors, 0);
        ck_assert_uint_gt(p.stats.bytes_dropped, 0);
        /* byte accounting: accepted packets + dropped + pending = everything fed */
        const size_t extra = (size_t)p.stats.packets_ok - N_PACKETS - 12u;
        ck_assert_msg(extra <= 8u, "seed %u: %zu garbage packets validated", seeds[s], extra);
        if (extra == 0u) {
            ck_assert_uint_eq(good_bytes + p.stats.bytes_dropped + tsc_kobuki_parser_pending(&p),
                              n);
        }
    }
}
END_TEST

static Suite *kobuki_suite(void)
{
    Suite *s = suite_create("kobuki");
    TCase *cmd = tcase_create("command");
    tcase_add_test(cmd, twist_straight);
    tcase_add_test(cmd, twist_spin);
    tcase_add_test(cmd, twist_arcs);
    tcase_add_test(cmd, twist_huge_radius_is_straight);
    tcase_add_test(cmd, twist_saturates_and_refuses_nonfinite);
    tcase_add_test(cmd, twist_round_trip);
    tcase_add_test(cmd, encode_no_space);
    suite_add_tcase(s, cmd);
    TCase *fb = tcase_create("feedback");
    tcase_add_test(fb, feedback_encode_matches_hand_bytes);
    tcase_add_test(fb, feedback_parse_hand_bytes);
    tcase_add_test(fb, feedback_checksum_and_length_errors);
    tcase_add_test(fb, feedback_unknown_subpayload_skipped);
    tcase_add_test(fb, feedback_structure_mismatch_rejected);
    tcase_add_test(fb, feedback_found_behind_false_header_and_truncation);
    tcase_add_test(fb, command_parse);
    tcase_add_test(fb, stream_packets_every_field);
    tcase_add_test(fb, known_ids_at_other_lengths_are_skipped);
    tcase_add_test(fb, commands_request_extra_and_controller);
    tcase_add_test(fb, recorded_shapes_through_noise_any_chunking);
    tcase_add_test(fb, garbage_stream_keeps_every_packet);
    suite_add_tcase(s, fb);
    return s;
}

int main(void)
{
    return tsc_check_run(kobuki_suite());
}
