/* Odometry: straight drive, rotation, arcs, encoder and gyro wrap, gating, pose fix. */
#include <check.h>
#include <math.h>
#include <stdlib.h>

#include "core/tsc_odom.h"
#include "tsc_check.h"

#define M_PER_TICK (0.002436916871363930f * 0.035f)
#define PI_F       3.14159265358979f

static tsc_odom_t odom_at(float x, float y, float theta)
{
    tsc_odom_config_t cfg;
    tsc_odom_config_kobuki(&cfg);
    tsc_odom_t o;
    const tsc_pose_t start = {x, y, theta};
    ck_assert_int_eq(tsc_odom_init(&o, &cfg, &start), TSC_ODOM_OK);
    return o;
}

/* One sample with the gyro present. */
static int feed(tsc_odom_t *o, uint16_t l, uint16_t r, int16_t gyro)
{
    const tsc_odom_sample_t s = {.left_ticks = l, .right_ticks = r, .has_gyro = true,
                                 .gyro_cdeg = gyro};
    return tsc_odom_update(o, &s);
}

static void assert_pose(const tsc_odom_t *o, float x, float y, float theta, float tol)
{
    const tsc_pose_t p = tsc_odom_pose(o);
    ck_assert_msg(fabsf(p.x_m - x) <= tol && fabsf(p.y_m - y) <= tol &&
                      fabsf(p.theta_rad - theta) <= tol,
                  "pose (%.6f %.6f %.6f) want (%.6f %.6f %.6f)", (double)p.x_m, (double)p.y_m,
                  (double)p.theta_rad, (double)x, (double)y, (double)theta);
}

START_TEST(init_refuses_bad_input)
{
    tsc_odom_config_t cfg;
    tsc_odom_config_kobuki(&cfg);
    tsc_odom_t o;
    const tsc_pose_t ok = {0, 0, 0};
    const tsc_pose_t nan_pose = {NAN, 0, 0};
    ck_assert_int_eq(tsc_odom_init(&o, &cfg, &nan_pose), TSC_ODOM_EINVAL);
    cfg.wheelbase_m = 0.0f;
    ck_assert_int_eq(tsc_odom_init(&o, &cfg, &ok), TSC_ODOM_EINVAL);
    tsc_odom_config_kobuki(&cfg);
    cfg.max_step_m = -1.0f;
    ck_assert_int_eq(tsc_odom_init(&o, &cfg, &ok), TSC_ODOM_EINVAL);
    tsc_odom_config_kobuki(&cfg);
    cfg.tick_rad = INFINITY;
    ck_assert_int_eq(tsc_odom_init(&o, &cfg, &ok), TSC_ODOM_EINVAL);
}
END_TEST

START_TEST(first_sample_initialises)
{
    tsc_odom_t o = odom_at(1.0f, 2.0f, 4.0f); /* wrapped to 4 - 2 pi */
    const tsc_odom_sample_t s = {40000, 123, true, 12345};
    ck_assert_int_eq(tsc_odom_update(&o, &s), TSC_ODOM_INITIALISED);
    assert_pose(&o, 1.0f, 2.0f, 4.0f - 2.0f * PI_F, 1e-6f);
    ck_assert_int_eq(tsc_odom_update(&o, &s), TSC_ODOM_OK);
    assert_pose(&o, 1.0f, 2.0f, 4.0f - 2.0f * PI_F, 1e-6f);
}
END_TEST

START_TEST(straight_drive)
{
    /* the gyro reads an arbitrary power-on angle: heading stays the start heading */
    tsc_odom_t o = odom_at(1.0f, 2.0f, 0.5f);
    uint16_t l = 1000, r = 30000;
    tsc_odom_update(&o, &(tsc_odom_sample_t){l, r, true, -4321});
    for (int i = 0; i < 50; i++) {
        l = (uint16_t)(l + 100);
        r = (uint16_t)(r + 100);
        ck_assert_int_eq(tsc_odom_update(&o, &(tsc_odom_sample_t){l, r, true, -4321}),
                         TSC_ODOM_OK);
    }
    const float d = 5000.0f * M_PER_TICK; /* 0.4265 m */
    assert_pose(&o, 1.0f + d * cosf(0.5f), 2.0f + d * sinf(0.5f), 0.5f, 2e-5f);
}
END_TEST

START_TEST(pure_rotation)
{
    tsc_odom_t o = odom_at(0.5f, -0.5f, -1.0f);
    uint16_t l = 500, r = 500;
    int16_t g = 100;
    tsc_odom_update(&o, &(tsc_odom_sample_t){l, r, true, g});
    for (int i = 0; i < 10; i++) { /* 10 x 9 degrees */
        l = (uint16_t)(l - 74);
        r = (uint16_t)(r + 74);
        g = (int16_t)(g + 900);
        ck_assert_int_eq(tsc_odom_update(&o, &(tsc_odom_sample_t){l, r, true, g}), TSC_ODOM_OK);
    }
    assert_pose(&o, 0.5f, -0.5f, -1.0f + 0.5f * PI_F, 1e-5f);
}
END_TEST

START_TEST(arc_from_encoders_matches_circle)
{
    /* no gyro: heading from the encoders; dl = 80, dr = 120 ticks per sample is a circle of
     * radius b (dl + dr) / (2 (dr - dl)) = 0.575 m about (0, 0.575) from the origin */
    tsc_odom_t o = odom_at(0.0f, 0.0f, 0.0f);
    uint16_t l = 0, r = 0;
    tsc_odom_update(&o, &(tsc_odom_sample_t){l, r, false, 0});
    const int n = 120;
    for (int i = 0; i < n; i++) {
        l = (uint16_t)(l + 80);
        r = (uint16_t)(r + 120);
        tsc_odom_update(&o, &(tsc_odom_sample_t){l, r, false, 0});
    }
    const float radius = 0.23f * (80.0f + 120.0f) / (2.0f * 40.0f);
    const float phi = (float)n * 40.0f * M_PER_TICK / 0.23f;
    const float theta = atan2f(sinf(phi), cosf(phi));
    assert_pose(&o, radius * sinf(phi), radius * (1.0f - cosf(phi)), theta, 1e-4f);
}
END_TEST

START_TEST(encoder_wrap)
{
    /* forwards across 65535 -> 0, then backwards across it again */
    tsc_odom_t o = odom_at(0.0f, 0.0f, 0.0f);
    uint16_t t = 65400;
    feed(&o, t, t, 0);
    for (int i = 0; i < 6; i++) {
        t = (uint16_t)(t + 50);
        feed(&o, t, t, 0);
    }
    ck_assert_uint_lt(t, 65400); /* wrapped: 65700 mod 65536 = 164 */
    assert_pose(&o, 300.0f * M_PER_TICK, 0.0f, 0.0f, 1e-6f);
    for (int i = 0; i < 10; i++) {
        t = (uint16_t)(t - 50);
        feed(&o, t, t, 0);
    }
    assert_pose(&o, -200.0f * M_PER_TICK, 0.0f, 0.0f, 1e-6f);
}
END_TEST

START_TEST(gyro_wrap)
{
    /* the Kobuki angle runs 17800, 17900, -18000, -17900, ...: +1 degree per sample */
    tsc_odom_t o = odom_at(0.0f, 0.0f, 3.1f);
    int16_t g = 17800;
    feed(&o, 0, 0, g);
    for (int i = 0; i < 6; i++) {
        g = (int16_t)(g + 100 >= 18000 ? g + 100 - 36000 : g + 100);
        ck_assert_int_eq(feed(&o, 0, 0, g), TSC_ODOM_OK);
    }
    ck_assert_int_eq(g, -17600);
    /* 3.1 rad + 6 degrees, wrapped into (-pi, pi] */
    assert_pose(&o, 0.0f, 0.0f, 3.1f + 6.0f * PI_F / 180.0f - 2.0f * PI_F, 1e-5f);
    /* and back across -180 */
    for (int i = 0; i < 12; i++) {
        g = (int16_t)(g - 100 < -18000 ? g - 100 + 36000 : g - 100);
        feed(&o, 0, 0, g);
    }
    assert_pose(&o, 0.0f, 0.0f, 3.1f - 6.0f * PI_F / 180.0f, 1e-5f);
}
END_TEST

START_TEST(gyro_missing_falls_back_to_encoders)
{
    tsc_odom_t o = odom_at(0.0f, 0.0f, 0.0f);
    feed(&o, 0, 0, 5000);
    /* no gyro: dtheta = (dr - dl) m / b */
    tsc_odom_update(&o, &(tsc_odom_sample_t){(uint16_t)-100, 100, false, 0});
    const float enc_turn = 200.0f * M_PER_TICK / 0.23f;
    assert_pose(&o, 0.0f, 0.0f, enc_turn, 1e-6f);
    /* the gyro returns at a new angle: new reference, so encoders again for this step */
    tsc_odom_update(&o, &(tsc_odom_sample_t){(uint16_t)-200, 200, true, -7000});
    assert_pose(&o, 0.0f, 0.0f, 2.0f * enc_turn, 1e-6f);
    /* then gyro increments */
    tsc_odom_update(&o, &(tsc_odom_sample_t){(uint16_t)-200, 200, true, -6000});
    assert_pose(&o, 0.0f, 0.0f, 2.0f * enc_turn + 10.0f * PI_F / 180.0f, 1e-5f);
}
END_TEST

START_TEST(corrupt_sample_rejected)
{
    tsc_odom_t o = odom_at(0.0f, 0.0f, 0.0f);
    feed(&o, 100, 100, 0);
    feed(&o, 200, 200, 0);
    /* a packet that passed the checksum with garbage in it */
    ck_assert_int_eq(feed(&o, 31000, 7, 0), TSC_ODOM_REJECTED);
    assert_pose(&o, 100.0f * M_PER_TICK, 0.0f, 0.0f, 1e-6f);
    ck_assert_int_eq(feed(&o, 300, 300, 9000), TSC_ODOM_REJECTED);
    /* the stream goes on from the last good reference */
    ck_assert_int_eq(feed(&o, 400, 400, 0), TSC_ODOM_OK);
    assert_pose(&o, 300.0f * M_PER_TICK, 0.0f, 0.0f, 1e-6f);
}
END_TEST

START_TEST(real_jump_rebases)
{
    /* a gap in the stream: the base moved 2000 ticks unseen; two consistent samples agree */
    tsc_odom_t o = odom_at(0.0f, 0.0f, 0.0f);
    feed(&o, 0, 0, 0);
    ck_assert_int_eq(feed(&o, 2000, 2000, 0), TSC_ODOM_REJECTED);
    ck_assert_int_eq(feed(&o, 2100, 2100, 0), TSC_ODOM_REBASED);
    assert_pose(&o, 100.0f * M_PER_TICK, 0.0f, 0.0f, 1e-6f);
    ck_assert_int_eq(feed(&o, 2200, 2200, 0), TSC_ODOM_OK);
    assert_pose(&o, 200.0f * M_PER_TICK, 0.0f, 0.0f, 1e-6f);
}
END_TEST

START_TEST(pose_fix_blends)
{
    tsc_odom_t o = odom_at(1.0f, 1.0f, 3.0f);
    ck_assert_int_eq(tsc_odom_fix(&o, 3.0f, -1.0f, true, -3.0f, 0.0f), TSC_ODOM_OK);
    ck_assert_float_eq(tsc_odom_pose(&o).x_m, 1.0f);
    ck_assert_float_eq(tsc_odom_pose(&o).y_m, 1.0f);
    assert_pose(&o, 1.0f, 1.0f, 3.0f, 1e-6f);
    /* halfway, and the heading goes the short way through pi, not through 0 */
    ck_assert_int_eq(tsc_odom_fix(&o, 3.0f, -1.0f, true, -3.0f, 0.5f), TSC_ODOM_OK);
    const tsc_pose_t p = tsc_odom_pose(&o);
    ck_assert_float_eq_tol(p.x_m, 2.0f, 1e-6f);
    ck_assert_float_eq_tol(p.y_m, 0.0f, 1e-6f);
    ck_assert_float_eq_tol(fabsf(p.theta_rad), PI_F, 1e-5f);
    /* without theta the heading is kept */
    ck_assert_int_eq(tsc_odom_fix(&o, 0.0f, 0.0f, false, NAN, 1.0f), TSC_ODOM_OK);
    ck_assert_float_eq(tsc_odom_pose(&o).x_m, 0.0f);
    ck_assert_float_eq_tol(fabsf(tsc_odom_pose(&o).theta_rad), PI_F, 1e-5f);
    /* gain 1 replaces exactly */
    ck_assert_int_eq(tsc_odom_fix(&o, 0.25f, -0.75f, true, 0.125f, 1.0f), TSC_ODOM_OK);
    ck_assert_float_eq(tsc_odom_pose(&o).x_m, 0.25f);
    ck_assert_float_eq(tsc_odom_pose(&o).y_m, -0.75f);
    assert_pose(&o, 0.25f, -0.75f, 0.125f, 1e-6f);
}
END_TEST

START_TEST(pose_fix_refuses_bad_input)
{
    tsc_odom_t o = odom_at(1.0f, 1.0f, 0.0f);
    ck_assert_int_eq(tsc_odom_fix(&o, 0, 0, true, 0, 1.5f), TSC_ODOM_EINVAL);
    ck_assert_int_eq(tsc_odom_fix(&o, 0, 0, true, 0, -0.1f), TSC_ODOM_EINVAL);
    ck_assert_int_eq(tsc_odom_fix(&o, 0, 0, true, 0, NAN), TSC_ODOM_EINVAL);
    ck_assert_int_eq(tsc_odom_fix(&o, INFINITY, 0, false, 0, 0.5f), TSC_ODOM_EINVAL);
    ck_assert_int_eq(tsc_odom_fix(&o, 0, 0, true, NAN, 0.5f), TSC_ODOM_EINVAL);
    ck_assert_float_eq(tsc_odom_pose(&o).x_m, 1.0f);
    ck_assert_float_eq(tsc_odom_pose(&o).y_m, 1.0f);
    ck_assert_float_eq(tsc_odom_pose(&o).theta_rad, 0.0f);
}
END_TEST

START_TEST(odometry_continues_from_fix)
{
    tsc_odom_t o = odom_at(0.0f, 0.0f, 0.0f);
    feed(&o, 0, 0, 0);
    feed(&o, 1000, 1000, 0);
    tsc_odom_fix(&o, 5.0f, 5.0f, true, 0.5f * PI_F, 1.0f);
    /* the gyro still reads 0: increments, not absolute readings, drive the heading */
    feed(&o, 2000, 2000, 0);
    assert_pose(&o, 5.0f, 5.0f + 1000.0f * M_PER_TICK, 0.5f * PI_F, 1e-5f);
}
END_TEST

static Suite *odom_suite(void)
{
    Suite *s = suite_create("odom");
    TCase *tc = tcase_create("odom");
    tcase_add_test(tc, init_refuses_bad_input);
    tcase_add_test(tc, first_sample_initialises);
    tcase_add_test(tc, straight_drive);
    tcase_add_test(tc, pure_rotation);
    tcase_add_test(tc, arc_from_encoders_matches_circle);
    tcase_add_test(tc, encoder_wrap);
    tcase_add_test(tc, gyro_wrap);
    tcase_add_test(tc, gyro_missing_falls_back_to_encoders);
    tcase_add_test(tc, corrupt_sample_rejected);
    tcase_add_test(tc, real_jump_rebases);
    tcase_add_test(tc, pose_fix_blends);
    tcase_add_test(tc, pose_fix_refuses_bad_input);
    tcase_add_test(tc, odometry_continues_from_fix);
    suite_add_tcase(s, tc);
    return s;
}

int main(void)
{
    return tsc_check_run(odom_suite());
}
