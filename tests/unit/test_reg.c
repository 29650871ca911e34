/* Unit tests: fixed-time regulator (tsc_reg) and relaxed-Dubins bound (tsc_dubins). */
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "../bench/reg/reg_sim.h"
#include "core/tsc_dubins.h"
#include "core/tsc_reg.h"
#include "tsc_check.h"

static const double PI = 3.14159265358979323846;
#define PI_F 3.14159265f

static tsc_reg_params_t kobuki(float speed_m_s)
{
    return (tsc_reg_params_t){.p = TSC_REG_DEFAULT_P, .q = TSC_REG_DEFAULT_Q,
                              .k = TSC_REG_DEFAULT_K, .eta = TSC_REG_DEFAULT_ETA,
                              .speed_m_s = speed_m_s, .omega_max_rad_s = 0.0f,
                              .arrival_radius_m = TSC_REG_DEFAULT_ARRIVAL_M,
                              .profile = TSC_PROFILE_KOBUKI, .law = TSC_REG_LAW_FIXED_TIME};
}

static tsc_reg_params_t unicycle(float speed_m_s, float omega_max_rad_s)
{
    tsc_reg_params_t prm = kobuki(speed_m_s);
    prm.profile = TSC_PROFILE_UNICYCLE;
    prm.omega_max_rad_s = omega_max_rad_s;
    return prm;
}

static float r_min_m(const tsc_reg_params_t *prm)
{
    return prm->speed_m_s /
           tsc_reg_omega_max_rad_s(prm->profile, prm->speed_m_s, prm->omega_max_rad_s);
}

/* One step from the origin, heading 0, target at polar (rho, alpha). */
static tsc_reg_out_t step_polar(const tsc_reg_params_t *prm, float rho, float alpha,
                                tsc_reg_state_t *st)
{
    const tsc_pose_t pose = {0.0f, 0.0f, 0.0f};
    const tsc_point_t target = {rho * cosf(alpha), rho * sinf(alpha)};
    tsc_reg_out_t out;
    ck_assert_int_eq(tsc_reg_start(st, prm, &pose, target), TSC_REG_OK);
    ck_assert_int_eq(tsc_reg_step(st, prm, &pose, 0.01f, &out), TSC_REG_OK);
    return out;
}

/* ---- wrap ---- */

START_TEST(test_wrap_fixed_points)
{
    ck_assert_float_eq(tsc_reg_wrap_rad(PI_F), PI_F);
    ck_assert_float_eq(tsc_reg_wrap_rad(-PI_F), PI_F);
    ck_assert_float_eq(tsc_reg_wrap_rad(0.0f), 0.0f);
    ck_assert_float_eq(tsc_reg_wrap_rad(-0.1f), -0.1f);
    ck_assert_float_eq_tol(tsc_reg_wrap_rad(3.0f * PI_F), PI_F, 1e-6f);
    ck_assert_float_eq_tol(tsc_reg_wrap_rad(2.0f * PI_F + 0.1f), 0.1f, 1e-6f);
    ck_assert_float_eq_tol(tsc_reg_wrap_rad(-2.0f * PI_F - 0.1f), -0.1f, 1e-6f);
}
END_TEST

START_TEST(test_wrap_random)
{
    uint64_t seed = 11;
    int bad = 0;
    for (int i = 0; i < 100000; i++) {
        const float a = (float)reg_sim_uniform(&seed, -60.0, 60.0);
        const float w = tsc_reg_wrap_rad(a);
        bad += !(w > -PI_F && w <= PI_F) ||
               fabs(remainder((double)a - (double)w, 2.0 * PI)) > 2e-5;
    }
    ck_assert_int_eq(bad, 0);
}
END_TEST

START_TEST(test_step_alpha_wrapped)
{
    const tsc_reg_params_t prm = kobuki(0.2f);
    tsc_reg_state_t st;
    const tsc_pose_t pose = {1.0f, 1.0f, 6.0f * PI_F + 0.5f}; /* unwrapped heading */
    tsc_reg_out_t out;
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &pose, (tsc_point_t){3.0f, 1.0f}), TSC_REG_OK);
    ck_assert_int_eq(tsc_reg_step(&st, &prm, &pose, 0.01f, &out), TSC_REG_OK);
    ck_assert_float_eq_tol(out.alpha_rad, -0.5f, 1e-5f);
    ck_assert_float_eq_tol(out.rho_m, 2.0f, 1e-6f);
    /* Target straight behind: alpha is +pi, never -pi. */
    const tsc_pose_t behind = {3.0f, 1.0f, 0.0f};
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &behind, (tsc_point_t){1.0f, 1.0f}), TSC_REG_OK);
    ck_assert_int_eq(tsc_reg_step(&st, &prm, &behind, 0.01f, &out), TSC_REG_OK);
    ck_assert_float_eq(out.alpha_rad, PI_F);
}
END_TEST

/* ---- limits and validation ---- */

START_TEST(test_omega_max)
{
    ck_assert_float_eq(tsc_reg_omega_max_rad_s(TSC_PROFILE_KOBUKI, 0.2f, 0.0f), PI_F);
    ck_assert_float_eq_tol(tsc_reg_omega_max_rad_s(TSC_PROFILE_KOBUKI, 0.5f, 0.0f),
                           2.0f * 0.2f / 0.23f, 1e-6f);
    ck_assert_float_eq_tol(tsc_reg_omega_max_rad_s(TSC_PROFILE_KOBUKI, 0.6f, 9.0f),
                           2.0f * 0.1f / 0.23f, 1e-6f);
    ck_assert_float_eq(tsc_reg_omega_max_rad_s(TSC_PROFILE_UNICYCLE, 0.6f, 1.25f), 1.25f);
}
END_TEST

static void expect(tsc_reg_params_t prm, int want)
{
    ck_assert_int_eq(tsc_reg_validate(&prm), want);
}

START_TEST(test_validate_good)
{
    expect(kobuki(0.2f), TSC_REG_OK);
    expect(kobuki(0.5f), TSC_REG_OK);
    expect(kobuki(0.569f), TSC_REG_OK); /* r_min 0.4995 m */
    expect(unicycle(1.0f, 2.0f), TSC_REG_OK);
    expect(unicycle(0.05f, 0.2f), TSC_REG_OK);
    tsc_reg_params_t prm = kobuki(0.5f);
    prm.law = TSC_REG_LAW_PAPER;
    expect(prm, TSC_REG_OK);
}
END_TEST

START_TEST(test_validate_bad)
{
    const tsc_reg_params_t good = kobuki(0.5f);
    const float bad_p[] = {0.5f, 1.0f, 0.3f, 1.5f};
    const float bad_q[] = {1.0f, 0.5f, TSC_REG_Q_MAX * 1.01f};
    const float bad_k[] = {-0.01f, TSC_REG_K_MAX * 1.01f};
    const float bad_eta[] = {0.0f, 1.0f, -0.5f, 2.0f};
    const float bad_arrival[] = {0.0f, 0.0009f, 1.01f, -0.02f};
    tsc_reg_params_t prm;
    for (size_t i = 0; i < sizeof bad_p / sizeof bad_p[0]; i++) {
        prm = good, prm.p = bad_p[i], expect(prm, TSC_REG_EP_RANGE);
    }
    for (size_t i = 0; i < sizeof bad_q / sizeof bad_q[0]; i++) {
        prm = good, prm.q = bad_q[i], expect(prm, TSC_REG_EQ_RANGE);
    }
    for (size_t i = 0; i < sizeof bad_k / sizeof bad_k[0]; i++) {
        prm = good, prm.k = bad_k[i], expect(prm, TSC_REG_EK_RANGE);
    }
    for (size_t i = 0; i < sizeof bad_eta / sizeof bad_eta[0]; i++) {
        prm = good, prm.eta = bad_eta[i], expect(prm, TSC_REG_EETA_RANGE);
    }
    for (size_t i = 0; i < sizeof bad_arrival / sizeof bad_arrival[0]; i++) {
        prm = good, prm.arrival_radius_m = bad_arrival[i], expect(prm, TSC_REG_EARRIVAL_RANGE);
    }
    prm = good, prm.profile = (tsc_profile_t)7, expect(prm, TSC_REG_EPROFILE);
    prm = good, prm.law = (tsc_reg_law_t)9, expect(prm, TSC_REG_ELAW);
    /* Speed: non-positive, or above the profile's maximum. */
    expect(kobuki(0.0f), TSC_REG_ESPEED_RANGE);
    expect(kobuki(-0.2f), TSC_REG_ESPEED_RANGE);
    expect(kobuki(0.71f), TSC_REG_ESPEED_RANGE);
    expect(kobuki(0.8f), TSC_REG_ESPEED_RANGE); /* the paper's fastest robot */
    expect(unicycle(2.01f, 3.0f), TSC_REG_ESPEED_RANGE);
    /* Unicycle omega_max. */
    expect(unicycle(0.5f, 0.0f), TSC_REG_EOMEGA_MAX_RANGE);
    expect(unicycle(0.5f, -1.0f), TSC_REG_EOMEGA_MAX_RANGE);
    expect(unicycle(0.5f, 6.3f), TSC_REG_EOMEGA_MAX_RANGE);
    /* No turning authority: r_min above 0.5 m. */
    expect(kobuki(0.57f), TSC_REG_ENO_TURNING); /* r_min 0.504 m */
    expect(kobuki(0.6f), TSC_REG_ENO_TURNING);
    expect(kobuki(0.7f), TSC_REG_ENO_TURNING); /* omega_max 0: the paper's 0.7 m/s */
    expect(unicycle(1.0f, 1.9f), TSC_REG_ENO_TURNING);
}
END_TEST

START_TEST(test_validate_not_finite)
{
    const float bad[] = {NAN, INFINITY, -INFINITY};
    for (size_t i = 0; i < 3; i++) {
        for (int field = 0; field < 7; field++) {
            tsc_reg_params_t prm = unicycle(0.5f, 2.0f);
            float *f[7] = {&prm.p, &prm.q, &prm.k, &prm.eta, &prm.speed_m_s,
                           &prm.omega_max_rad_s, &prm.arrival_radius_m};
            *f[field] = bad[i];
            expect(prm, TSC_REG_ENOT_FINITE);
        }
    }
}
END_TEST

/* ---- gain schedule (eq. 22-23) ---- */

START_TEST(test_start_schedule)
{
    const tsc_reg_params_t prm = kobuki(0.5f); /* p 0.75, q 2, eta 0.5 */
    tsc_reg_state_t st;
    const tsc_pose_t pose = {1.0f, -1.0f, 0.3f};
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &pose, (tsc_point_t){1.0f, 1.0f}), TSC_REG_OK);
    /* rho_k = 2 m: delta_k = 0.5 * 2 / 0.5 = 2 s, a = 2/(2 * 0.25) = 4, b = 2/(2 * 1) = 1. */
    ck_assert_float_eq_tol(st.rho_k_m, 2.0f, 1e-6f);
    ck_assert_float_eq_tol(st.delta_k_s, 2.0f, 1e-6f);
    ck_assert_float_eq_tol(st.gain_p, 4.0f * 0.59460356f, 1e-5f);
    ck_assert_float_eq_tol(st.gain_q, 0.25f, 1e-6f);
    ck_assert_float_eq_tol(st.omega_max_rad_s, 1.7391304f, 1e-5f);
    ck_assert_float_eq_tol(st.r_min_m, 0.2875f, 1e-5f);
    ck_assert_int_eq(st.mode, TSC_REG_MODE_DIRECT);
    /* Eq. 23 with equality. */
    const float a = st.gain_p / powf(0.5f, prm.p), b = st.gain_q / powf(0.5f, prm.q);
    ck_assert_float_eq_tol(1.0f / (a * (1.0f - prm.p)) + 1.0f / (b * (prm.q - 1.0f)),
                           st.delta_k_s, 1e-5f);
    /* A new waypoint recomputes the schedule from the distance at that moment. */
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &pose, (tsc_point_t){1.5f, -1.0f}), TSC_REG_OK);
    ck_assert_float_eq_tol(st.delta_k_s, 0.5f, 1e-6f);
    ck_assert_float_eq_tol(st.gain_q, 1.0f, 1e-5f);
}
END_TEST

START_TEST(test_start_guards)
{
    const tsc_reg_params_t prm = kobuki(0.5f);
    tsc_reg_state_t st;
    const tsc_pose_t pose = {2.0f, 3.0f, 0.0f};
    /* rho_k = 0: the schedule uses the arrival radius, gains stay finite. */
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &pose, (tsc_point_t){2.0f, 3.0f}), TSC_REG_OK);
    ck_assert_float_eq_tol(st.delta_k_s, 0.5f * 0.02f / 0.5f, 1e-7f);
    ck_assert(isfinite(st.gain_p) && isfinite(st.gain_q));
    /* Non-finite inputs are refused and leave the state untouched. */
    const tsc_reg_state_t before = st;
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &pose, (tsc_point_t){NAN, 0.0f}),
                     TSC_REG_ENOT_FINITE);
    const tsc_pose_t bad = {0.0f, INFINITY, 0.0f};
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &bad, (tsc_point_t){1.0f, 0.0f}),
                     TSC_REG_ENOT_FINITE);
    ck_assert_mem_eq(&st, &before, sizeof st);
}
END_TEST

/* ---- step contract ---- */

START_TEST(test_step_errors)
{
    const tsc_reg_params_t prm = kobuki(0.5f);
    tsc_reg_state_t st;
    tsc_pose_t pose = {0.0f, 0.0f, 0.0f};
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &pose, (tsc_point_t){0.0f, 0.2f}), TSC_REG_OK);
    const tsc_reg_state_t before = st;
    const float bad_dt[] = {0.0009f, 0.11f, 0.0f, -0.01f, NAN};
    tsc_reg_out_t out;
    for (size_t i = 0; i < sizeof bad_dt / sizeof bad_dt[0]; i++) {
        ck_assert_int_eq(tsc_reg_step(&st, &prm, &pose, bad_dt[i], &out), TSC_REG_EDT_RANGE);
        ck_assert_float_eq(out.omega_rad_s, 0.0f);
    }
    pose.theta_rad = NAN;
    ck_assert_int_eq(tsc_reg_step(&st, &prm, &pose, 0.01f, &out), TSC_REG_ENOT_FINITE);
    ck_assert_float_eq(out.omega_rad_s, 0.0f);
    ck_assert_mem_eq(&st, &before, sizeof st);
    pose.theta_rad = 0.0f;
    ck_assert_int_eq(tsc_reg_step(&st, &prm, &pose, TSC_REG_DT_MIN_S, &out), TSC_REG_OK);
    ck_assert_int_eq(tsc_reg_step(&st, &prm, &pose, TSC_REG_DT_MAX_S, &out), TSC_REG_OK);
}
END_TEST

START_TEST(test_step_rho_to_zero)
{
    const float rhos[] = {0.0f, 1e-7f, 1e-5f, 1e-3f};
    const float alphas[] = {-3.0f, -1.0f, -1e-3f, 0.0f, 1e-3f, 1.0f, 3.0f};
    for (int law = 0; law < 2; law++) {
        tsc_reg_params_t prm = kobuki(0.5f);
        prm.law = (tsc_reg_law_t)law;
        const float w_max = tsc_reg_omega_max_rad_s(prm.profile, prm.speed_m_s, 0.0f);
        for (size_t i = 0; i < 4; i++) {
            for (size_t j = 0; j < 7; j++) {
                tsc_reg_state_t st;
                const tsc_reg_out_t out = step_polar(&prm, rhos[i], alphas[j], &st);
                ck_assert(isfinite(out.omega_rad_s) && fabsf(out.omega_rad_s) <= w_max);
                ck_assert(out.alpha_rad > -PI_F && out.alpha_rad <= PI_F);
            }
        }
    }
}
END_TEST

START_TEST(test_step_direct_cases)
{
    const tsc_reg_params_t prm = kobuki(0.5f);
    const float w_max = 2.0f * 0.2f / 0.23f;
    tsc_reg_state_t st;
    /* Dead ahead: no turn. */
    tsc_reg_out_t out = step_polar(&prm, 2.0f, 0.0f, &st);
    ck_assert_float_eq(out.omega_rad_s, 0.0f);
    ck_assert(!out.saturated);
    ck_assert_int_eq(out.mode, TSC_REG_MODE_DIRECT);
    /* Far, to the right and behind: full turn right, reported as saturated. */
    out = step_polar(&prm, 3.0f, -2.5f, &st);
    ck_assert_float_eq_tol(out.omega_rad_s, -w_max, 1e-6f);
    ck_assert(out.saturated);
    ck_assert_int_eq(out.mode, TSC_REG_MODE_DIRECT);
    /* Inside the left turning circle (rho < 2 r_min sin alpha = 0.575 m): turn away (right). */
    out = step_polar(&prm, 0.2f, 1.5f, &st);
    ck_assert_int_eq(out.mode, TSC_REG_MODE_RUN_OUT);
    ck_assert_float_eq_tol(out.omega_rad_s, -w_max, 1e-6f);
    ck_assert(out.saturated);
    /* Inside by less than half the arrival radius: the limit circle passes close enough. */
    const float r = 0.2875f, rho = 0.3f;
    const float alpha = asinf((rho * rho + 0.9f * 0.01f * (2.0f * r - 0.01f)) / (2.0f * r * rho));
    out = step_polar(&prm, rho, alpha, &st);
    ck_assert_int_eq(out.mode, TSC_REG_MODE_DIRECT);
    ck_assert_float_eq_tol(out.omega_rad_s, w_max, 1e-6f);
}
END_TEST

START_TEST(test_step_odd_symmetry)
{
    /* Ours is odd in alpha; the paper's printed law is not (alpha^(2p-1) is NaN for alpha < 0,
     * and the clamp turns that into a full right turn). Far target: unsaturated for alpha > 0. */
    tsc_reg_params_t prm = kobuki(0.2f);
    const float alphas[] = {0.05f, 0.3f, 1.0f};
    for (size_t i = 0; i < 3; i++) {
        tsc_reg_state_t st;
        const tsc_reg_out_t pos = step_polar(&prm, 4.0f, alphas[i], &st);
        const tsc_reg_out_t neg = step_polar(&prm, 4.0f, -alphas[i], &st);
        ck_assert_float_eq_tol(neg.omega_rad_s, -pos.omega_rad_s, 1e-5f);
        ck_assert(!pos.saturated);
    }
    prm.law = TSC_REG_LAW_PAPER;
    for (size_t i = 0; i < 3; i++) {
        tsc_reg_state_t st;
        const float a = alphas[i];
        const tsc_reg_out_t pos = step_polar(&prm, 4.0f, a, &st);
        const float want = 0.2f * sinf(a) / 4.0f + st.gain_p * powf(a, 0.5f) +
                           st.gain_q * a * a * a + prm.k * a;
        ck_assert_float_eq_tol(pos.omega_rad_s, want, 1e-5f);
        ck_assert(!pos.saturated);
        const tsc_reg_out_t neg = step_polar(&prm, 4.0f, -a, &st);
        ck_assert_float_eq(neg.omega_rad_s, -PI_F);
        ck_assert(neg.saturated);
    }
}
END_TEST

START_TEST(test_step_no_overshoot_at_10_hz)
{
    /* Close waypoint (steep schedule), small alpha, 10 Hz loop: eq. 16 alone would turn
     * about 0.09 rad in one tick, past alpha = 0 to about -0.07 rad. */
    const tsc_reg_params_t prm = kobuki(0.2f);
    const float alphas[] = {0.02f, -0.02f, 0.005f};
    for (size_t i = 0; i < 3; i++) {
        tsc_reg_state_t st;
        const tsc_pose_t p0 = {0.0f, 0.0f, 0.0f};
        const tsc_point_t target = {0.3f * cosf(alphas[i]), 0.3f * sinf(alphas[i])};
        tsc_reg_out_t first, next;
        ck_assert_int_eq(tsc_reg_start(&st, &prm, &p0, target), TSC_REG_OK);
        ck_assert_int_eq(tsc_reg_step(&st, &prm, &p0, 0.1f, &first), TSC_REG_OK);
        reg_sim_pose_t pose = {0.0, 0.0, 0.0};
        reg_sim_arc(&pose, 0.2, (double)first.omega_rad_s, 0.1);
        const tsc_pose_t p1 = {(float)pose.x_m, (float)pose.y_m, (float)pose.theta_rad};
        ck_assert_int_eq(tsc_reg_step(&st, &prm, &p1, 0.1f, &next), TSC_REG_OK);
        ck_assert_msg(fabsf(next.alpha_rad) <= 0.1f * fabsf(first.alpha_rad), "alpha %g -> %g",
                      (double)first.alpha_rad, (double)next.alpha_rad);
    }
}
END_TEST

START_TEST(test_reachable_after_pose_jump)
{
    /* Gains scheduled for a 5 m leg (gentle), then a position fix puts the robot close to
     * the target, off to the side but outside the turning circle. Never turning less sharply
     * than the circle through the target keeps it reachable: no detour. Without that floor
     * eq. 16 lets the target slide inside the circle and the robot circles it. */
    tsc_reg_params_t prm = kobuki(0.5f);
    prm.k = 0.0f, prm.eta = 0.9f;
    const float r = r_min_m(&prm);
    int cases = 0;
    for (double a = 0.5; a < 1.6; a += 0.1) {
        for (double rho = 0.4; rho < 1.05; rho += 0.1) {
            if (rho < 2.0 * (double)r * sin(a) + 0.03) {
                continue;
            }
            cases++;
            tsc_reg_state_t st;
            const tsc_pose_t far = {-5.0f, 0.0f, 0.0f};
            ck_assert_int_eq(tsc_reg_start(&st, &prm, &far, (tsc_point_t){0.0f, 0.0f}),
                             TSC_REG_OK);
            reg_sim_pose_t pose = {-rho * cos(a), -rho * sin(a), 0.0};
            const double bound = (double)tsc_dubins_length_m((float)(rho * cos(a)),
                                                             (float)(rho * sin(a)), r);
            bool arrived = false, run_out = false;
            double len = 0.0;
            while (!arrived && len < 2.0 * bound) {
                tsc_reg_out_t out;
                const tsc_pose_t pf = {(float)pose.x_m, (float)pose.y_m, (float)pose.theta_rad};
                tsc_reg_step(&st, &prm, &pf, 0.01f, &out);
                run_out |= out.mode == TSC_REG_MODE_RUN_OUT;
                arrived = tsc_reg_arrived(&prm, &out, 0.01f);
                reg_sim_arc(&pose, 0.5, (double)out.omega_rad_s, 0.01);
                len += 0.005;
            }
            ck_assert_msg(arrived && !run_out, "rho %g alpha %g: arrived %d run-out %d", rho, a,
                          arrived, run_out);
        }
    }
    ck_assert_int_gt(cases, 30);
}
END_TEST

/* What tsc_reg_step reports at distance rho and bearing error alpha. */
static tsc_reg_out_t at(float rho_m, float alpha_rad)
{
    tsc_reg_out_t o = {.rho_m = rho_m, .alpha_rad = alpha_rad, .sin_alpha = sinf(alpha_rad),
                       .cos_alpha = cosf(alpha_rad)};
    return o;
}

START_TEST(test_arrived)
{
    const tsc_reg_params_t prm = kobuki(0.5f);
    const tsc_reg_out_t in = at(0.02f, 2.0f);
    const tsc_reg_out_t out = at(0.0201f, 2.0f);
    ck_assert(tsc_reg_arrived(&prm, &in, 0.01f));
    ck_assert(!tsc_reg_arrived(&prm, &out, 0.01f));
    /* 10 Hz at 0.5 m/s: 5 cm per tick. Straight at a target 1.022 m ahead, the ticks see
     * rho 0.022 m and then -0.028 m: neither inside the 0.02 m disc. The first is within
     * half a tick of abeam and 0 m off the track: arrived. */
    const tsc_reg_out_t before = at(0.022f, 0.0f);
    ck_assert(tsc_reg_arrived(&prm, &before, 0.1f));
    ck_assert(!tsc_reg_arrived(&prm, &before, 0.01f));
    /* Off the track by more than the radius: not arrived. */
    const tsc_reg_out_t beside = at(0.03f, 1.0f);
    ck_assert(!tsc_reg_arrived(&prm, &beside, 0.1f));
}
END_TEST

/* ---- closed loop: Lyapunov and fixed time (unsaturated) ---- */

/* |dalpha/dt| = f(|alpha|) under eq. 16 (the v sin(alpha)/rho term cancels). */
static double eq16_f(const tsc_reg_state_t *st, const tsc_reg_params_t *prm, double m)
{
    return (double)st->gain_p * pow(m, 2.0 * (double)prm->p - 1.0) +
           (double)st->gain_q * pow(m, 2.0 * (double)prm->q - 1.0) + (double)prm->k * m;
}

/* Time for dalpha/dt = -f(alpha) to bring |alpha| from a0 to tol: the integral of 1/f,
 * by Simpson's rule in u = ln(alpha) (smooth there). */
static double ode_time_s(const tsc_reg_state_t *st, const tsc_reg_params_t *prm, double a0,
                         double tol)
{
    const int n = 2000;
    const double u0 = log(tol), u1 = log(fabs(a0)), h = (u1 - u0) / n;
    double sum = 0.0;
    for (int i = 0; i <= n; i++) {
        const double a = exp(u0 + i * h);
        const double wgt = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
        sum += wgt * a / eq16_f(st, prm, a);
    }
    return sum * h / 3.0;
}

typedef struct {
    float p, q, k, eta;
} gains_t;

static void check_fixed_time(const gains_t *g, double alpha0)
{
    tsc_reg_params_t prm = unicycle(0.2f, TSC_REG_OMEGA_MAX_LIMIT_RAD_S);
    prm.p = g->p, prm.q = g->q, prm.k = g->k, prm.eta = g->eta;
    ck_assert_int_eq(tsc_reg_validate(&prm), TSC_REG_OK);
    const double dt = 0.001, rho0 = 4.0, tol = 1e-4;
    reg_sim_pose_t pose = {0.0, 0.0, 0.3};
    const tsc_point_t target = {(float)(rho0 * cos(0.3 + alpha0)),
                                (float)(rho0 * sin(0.3 + alpha0))};
    tsc_reg_state_t st;
    tsc_pose_t pf = {0.0f, 0.0f, 0.3f};
    ck_assert_int_eq(tsc_reg_start(&st, &prm, &pf, target), TSC_REG_OK);
    const double delta_k = (double)st.delta_k_s;
    double w_prev = (double)INFINITY, t_conv = -1.0;
    int saturated = 0, w_rose = 0, left_zero = 0;
    for (int n = 0; n * dt < delta_k; n++) {
        tsc_reg_out_t out;
        pf = (tsc_pose_t){(float)pose.x_m, (float)pose.y_m, (float)pose.theta_rad};
        tsc_reg_step(&st, &prm, &pf, (float)dt, &out);
        saturated += out.saturated;
        const double alpha = (double)out.alpha_rad, w = 0.5 * alpha * alpha;
        if (t_conv < 0.0) {
            w_rose += !(w < w_prev);
            if (fabs(alpha) <= tol) {
                t_conv = n * dt;
            }
        } else {
            left_zero += fabs(alpha) > 10.0 * tol;
        }
        w_prev = w;
        reg_sim_arc(&pose, (double)prm.speed_m_s, (double)out.omega_rad_s, dt);
    }
    ck_assert_msg(saturated == 0, "alpha0=%g: %d saturated ticks", alpha0, saturated);
    ck_assert_msg(w_rose == 0, "alpha0=%g: W rose on %d ticks", alpha0, w_rose);
    ck_assert_msg(left_zero == 0, "alpha0=%g: alpha left 0 on %d ticks", alpha0, left_zero);
    ck_assert_msg(t_conv >= 0.0, "alpha0=%g not converged within delta_k=%g", alpha0, delta_k);
    /* The closed loop is eq. 16 itself: it converges when the scalar ODE does. */
    const double t_ode = ode_time_s(&st, &prm, alpha0, tol);
    ck_assert_msg(fabs(t_conv - t_ode) <= 0.01 * t_ode + 3.0 * dt, "t %g vs ode %g", t_conv,
                  t_ode);
}

START_TEST(test_lyapunov_fixed_time)
{
    const gains_t gains[] = {
        {0.75f, 2.0f, 0.0f, 0.5f}, {0.6f, 1.5f, 0.5f, 0.5f}, {0.9f, 3.0f, 0.0f, 0.9f}};
    const double alpha0[] = {3.0, -3.0, 1.5, -1.5, 0.3, -0.3, 0.01, -0.01};
    for (size_t i = 0; i < sizeof gains / sizeof gains[0]; i++) {
        for (size_t j = 0; j < sizeof alpha0 / sizeof alpha0[0]; j++) {
            check_fixed_time(&gains[i], alpha0[j]);
        }
    }
}
END_TEST

/* ---- closed loop: every target is reached ---- */

START_TEST(test_paper_orbits_inside_circle)
{
    /* rho 0.2 m abeam at 0.5 m/s (r_min 0.2875 m): inside the turning circle. */
    for (int law = 0; law < 2; law++) {
        tsc_reg_params_t prm = kobuki(0.5f);
        prm.law = (tsc_reg_law_t)law;
        const float r = r_min_m(&prm);
        const double bound = (double)tsc_dubins_length_m(0.0f, 0.2f, r);
        const double cap = 3.0 * bound + 4.0 * PI * (double)r + 1.0;
        const reg_sim_pose_t start = {0.0, 0.0, 0.0};
        const reg_sim_result_t res =
            reg_sim_run(&prm, start, 0.0, 0.2, 0.01, cap, REG_SIM_ARRIVE_TICK, 0.02);
        ck_assert(res.arrived == (prm.law == TSC_REG_LAW_FIXED_TIME));
    }
}
END_TEST

START_TEST(test_inside_circle_shortest_path)
{
    /* Targets well inside the turning circle, both speeds: reached by the CC path. Measured
     * to within 1 mm (arrival radius 1 mm, exact closest approach), so the relaxed-Dubins
     * length to the point is the reference. */
    int cases = 0;
    for (int v = 0; v < 2; v++) {
        tsc_reg_params_t prm = kobuki(v ? 0.5f : 0.2f);
        prm.arrival_radius_m = 0.001f;
        const double r = (double)r_min_m(&prm);
        for (double f = 0.15; f < 0.9; f += 0.1) {
            for (double a = -2.9; a < 3.0; a += 0.4) {
                const double rho = f * 2.0 * r * fabs(sin(a));
                if (rho < 0.03) {
                    continue; /* an arrival disc of its own: not a CC case */
                }
                const double tx = rho * cos(a), ty = rho * sin(a);
                const double bound = (double)tsc_dubins_length_m((float)tx, (float)ty, (float)r);
                const reg_sim_pose_t start = {0.0, 0.0, 0.0};
                const reg_sim_result_t res = reg_sim_run(&prm, start, tx, ty, 0.01, 2.0 * bound,
                                                         REG_SIM_ARRIVE_CLOSEST, 0.001);
                const double ratio = (res.length_m + res.miss_m) / bound;
                ck_assert_msg(res.arrived && res.used_run_out && ratio <= 1.005 && ratio >= 0.999,
                              "v %g rho %g alpha %g: arrived %d ratio %g", (double)prm.speed_m_s,
                              rho, a, res.arrived, ratio);
                cases++;
            }
        }
    }
    ck_assert_int_gt(cases, 100);
}
END_TEST

static void check_random_arrival(float speed_m_s, double dt_s, int n)
{
    const tsc_reg_params_t prm = kobuki(speed_m_s);
    const float r = r_min_m(&prm);
    const float w_max = tsc_reg_omega_max_rad_s(prm.profile, speed_m_s, 0.0f);
    uint64_t seed = 0x5EEDu + (uint64_t)(speed_m_s * 100.0f);
    int failed = 0, over_limit = 0;
    for (int i = 0; i < n; i++) {
        const double rho = reg_sim_uniform(&seed, 0.05, 5.0);
        const double bearing = reg_sim_uniform(&seed, -PI, PI);
        const reg_sim_pose_t start = {reg_sim_uniform(&seed, -5.0, 5.0),
                                      reg_sim_uniform(&seed, -5.0, 5.0),
                                      reg_sim_uniform(&seed, -PI, PI)};
        const double tx = start.x_m + rho * cos(bearing), ty = start.y_m + rho * sin(bearing);
        const tsc_pose_t pf = {(float)start.x_m, (float)start.y_m, (float)start.theta_rad};
        const double bound =
            (double)tsc_dubins_pose_to_point_m(&pf, (tsc_point_t){(float)tx, (float)ty}, r);
        /* Cap: twice the shortest path plus half a metre. */
        const reg_sim_result_t res = reg_sim_run(&prm, start, tx, ty, dt_s, 2.0 * bound + 0.5,
                                                 REG_SIM_ARRIVE_TICK, 0.02);
        over_limit += res.max_abs_omega_rad_s > (double)w_max;
        if (!res.arrived && failed++ == 0) {
            fprintf(stderr, "not reached: v=%g dt=%g rho=%g bearing-heading=%g\n",
                    (double)speed_m_s, dt_s, rho, remainder(bearing - start.theta_rad, 2.0 * PI));
        }
    }
    ck_assert_int_eq(failed, 0);
    ck_assert_int_eq(over_limit, 0);
}

START_TEST(test_random_arrival_0_2)
{
    check_random_arrival(0.2f, 0.01, 10000);
}
END_TEST

START_TEST(test_random_arrival_0_5)
{
    check_random_arrival(0.5f, 0.01, 10000);
}
END_TEST

START_TEST(test_random_arrival_10_hz)
{
    /* The slowest loop the node allows: 5 cm per tick at 0.5 m/s, more than the disc. */
    check_random_arrival(0.2f, 0.1, 2000);
    check_random_arrival(0.5f, 0.1, 2000);
}
END_TEST

/* ---- relaxed-Dubins bound ---- */

START_TEST(test_dubins_hand_cases)
{
    const float r = 0.3f;
    ck_assert_float_eq_tol(tsc_dubins_length_m(2.0f, 0.0f, r), 2.0f, 1e-6f);  /* ahead */
    ck_assert_float_eq_tol(tsc_dubins_length_m(3.0f, 4.0f, 0.0f), 5.0f, 1e-6f); /* r = 0 */
    /* On the circle: a quarter turn to (r, r), a half turn to (0, 2r), either side. */
    ck_assert_float_eq_tol(tsc_dubins_length_m(r, r, r), 0.5f * PI_F * r, 1e-5f);
    ck_assert_float_eq_tol(tsc_dubins_length_m(0.0f, 2.0f * r, r), PI_F * r, 1e-5f);
    ck_assert_float_eq_tol(tsc_dubins_length_m(0.0f, -2.0f * r, r), PI_F * r, 1e-5f);
    /* Behind at (-r, 0): three quarters round to (-r, r), then r straight down. */
    ck_assert_float_eq_tol(tsc_dubins_length_m(-r, 0.0f, r), 1.5f * PI_F * r + r, 1e-5f);
    /* Inside: the circle's centre (0, r). Turn right by acos(7/8) (the new left centre lies
     * 2r from the right centre, r from the target), then left by 2 pi - acos(1/4). */
    const double want = 0.3 * (acos(7.0 / 8.0) + 2.0 * PI - acos(0.25));
    ck_assert_double_eq_tol((double)tsc_dubins_length_m(0.0f, r, r), want, 1e-5);
    ck_assert_double_eq_tol((double)tsc_dubins_length_m(0.0f, -r, r), want, 1e-5);
    /* World frame: heading +y, target 3 m ahead. */
    const tsc_pose_t pose = {1.0f, 2.0f, 0.5f * PI_F};
    ck_assert_float_eq_tol(tsc_dubins_pose_to_point_m(&pose, (tsc_point_t){1.0f, 5.0f}, r), 3.0f,
                           1e-5f);
}
END_TEST

/* Brute force over CS and CC paths: sample the first arc, refine each crossing by bisection. */
typedef struct {
    double x, y, r, turn; /* turn: +1 left first, -1 right first */
} brute_t;

static void arc_point(const brute_t *b, double phi, double *px, double *py, double *hd)
{
    *px = b->r * sin(phi);
    *py = b->turn * b->r * (1.0 - cos(phi));
    *hd = b->turn * phi;
}

/* CS: signed angle of the target off the heading (0 on the tangent, target ahead). */
static double cs_residual(const brute_t *b, double phi, double *len)
{
    double px, py, hd;
    arc_point(b, phi, &px, &py, &hd);
    const double dx = b->x - px, dy = b->y - py;
    *len = b->r * phi + hypot(dx, dy);
    return atan2(cos(hd) * dy - sin(hd) * dx, cos(hd) * dx + sin(hd) * dy);
}

/* CC: distance from the target to the opposite circle, minus r. */
static double cc_residual(const brute_t *b, double phi, double *len)
{
    double px, py, hd;
    arc_point(b, phi, &px, &py, &hd);
    const double cx = px + b->turn * b->r * sin(hd), cy = py - b->turn * b->r * cos(hd);
    const double a0 = atan2(py - cy, px - cx), a1 = atan2(b->y - cy, b->x - cx);
    double second = -b->turn * (a1 - a0);
    second -= 2.0 * PI * floor(second / (2.0 * PI));
    *len = b->r * (phi + second);
    return hypot(b->x - cx, b->y - cy) - b->r;
}

static double brute_min(const brute_t *b, double (*res)(const brute_t *, double, double *))
{
    const int n = 4000;
    double best = (double)INFINITY, len;
    for (int i = 0; i < n; i++) {
        double lo = 2.0 * PI * i / n, hi = 2.0 * PI * (i + 1) / n;
        const double flo = res(b, lo, &len), fhi = res(b, hi, &len);
        /* A sign change, not the +-pi jump of the CS angle behind the vehicle. */
        if ((flo > 0.0) == (fhi > 0.0) || fabs(flo - fhi) > 1.0) {
            continue;
        }
        for (int it = 0; it < 60; it++) {
            const double mid = 0.5 * (lo + hi);
            if ((res(b, mid, &len) > 0.0) == (flo > 0.0)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        res(b, 0.5 * (lo + hi), &len);
        best = fmin(best, len);
    }
    return best;
}

START_TEST(test_dubins_brute_force)
{
    uint64_t seed = 99;
    const double radii[] = {0.2 / PI, 0.2875};
    for (int i = 0; i < 400; i++) {
        const double r = radii[i % 2];
        const double rho = reg_sim_uniform(&seed, 0.01, 2.0);
        const double a = reg_sim_uniform(&seed, -PI, PI);
        const float x = (float)(rho * cos(a)), y = (float)(rho * sin(a));
        double best = (double)INFINITY;
        for (int turn = -1; turn <= 1; turn += 2) {
            const brute_t b = {(double)x, (double)y, r, (double)turn};
            best = fmin(best, fmin(brute_min(&b, cs_residual), brute_min(&b, cc_residual)));
        }
        const double got = (double)tsc_dubins_length_m(x, y, (float)r);
        if (fabs(got - best) > 2e-5 + 1e-5 * best || got < rho - 1e-5) {
            ck_abort_msg("(%g, %g) r=%g: %g vs brute %g", (double)x, (double)y, r, got, best);
        }
    }
}
END_TEST

int main(void)
{
    Suite *s = suite_create("tsc_reg");
    TCase *tc = tcase_create("reg");
    tcase_set_timeout(tc, 60);
    tcase_add_test(tc, test_wrap_fixed_points);
    tcase_add_test(tc, test_wrap_random);
    tcase_add_test(tc, test_step_alpha_wrapped);
    tcase_add_test(tc, test_omega_max);
    tcase_add_test(tc, test_validate_good);
    tcase_add_test(tc, test_validate_bad);
    tcase_add_test(tc, test_validate_not_finite);
    tcase_add_test(tc, test_start_schedule);
    tcase_add_test(tc, test_start_guards);
    tcase_add_test(tc, test_step_errors);
    tcase_add_test(tc, test_step_rho_to_zero);
    tcase_add_test(tc, test_step_direct_cases);
    tcase_add_test(tc, test_step_odd_symmetry);
    tcase_add_test(tc, test_step_no_overshoot_at_10_hz);
    tcase_add_test(tc, test_reachable_after_pose_jump);
    tcase_add_test(tc, test_arrived);
    tcase_add_test(tc, test_lyapunov_fixed_time);
    tcase_add_test(tc, test_paper_orbits_inside_circle);
    tcase_add_test(tc, test_inside_circle_shortest_path);
    tcase_add_test(tc, test_random_arrival_0_2);
    tcase_add_test(tc, test_random_arrival_0_5);
    tcase_add_test(tc, test_random_arrival_10_hz);
    suite_add_tcase(s, tc);
    TCase *td = tcase_create("dubins");
    tcase_set_timeout(td, 60);
    tcase_add_test(td, test_dubins_hand_cases);
    tcase_add_test(td, test_dubins_brute_force);
    suite_add_tcase(s, td);
    return tsc_check_run(s);
}
