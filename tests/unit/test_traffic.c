/* host/traffic (separated targets, predicted paths, conflict repair). */
#include <check.h>
#include <math.h>
#include <stdlib.h>

#include "traffic/tsc_traffic.h"
#include "tsc_check.h"

#define KOBUKI_R 0.177
#define IV_CAP 16u

/* A robot at (x, y) heading theta, sent to (tx, ty) at speed v (unicycle: no ramps). */
static tsc_traffic_robot_t robot(uint8_t node, double x, double y, double theta, double tx, double ty, double v)
{
    tsc_traffic_robot_t r = {.node = node, .moves = true, .kobuki = false, .x_m = x, .y_m = y, .theta_rad = theta,
                             .speed_m_s = v, .omega_max_rad_s = 3.14159, .radius_m = KOBUKI_R, .grow_m = 0.0,
                             .tx_m = tx, .ty_m = ty};
    return r;
}

typedef struct {
    tsc_traffic_plan_t plans[8];
    tsc_traffic_intervention_t iv[IV_CAP];
    size_t n_iv;
} result_t;

static result_t plan(const tsc_traffic_robot_t *r, size_t m)
{
    tsc_traffic_config_t cfg;
    tsc_traffic_config_default(&cfg);
    result_t res;
    ck_assert_int_eq(tsc_traffic_plan(&cfg, r, m, res.plans, res.iv, IV_CAP, &res.n_iv), TSC_TRAFFIC_OK);
    return res;
}

static size_t count(const result_t *res, tsc_traffic_kind_t kind)
{
    size_t n = 0;
    for (size_t i = 0; i < res->n_iv && i < IV_CAP; i++) {
        n += res->iv[i].kind == kind;
    }
    return n;
}

/* Where robot i (of the plan) is at time t on its plan: held, then straight at speed through
 * the via point (if any) to the target. Independent of the module's own prediction; turns
 * are ignored, so the check allows their offset. */
static void where(const tsc_traffic_robot_t *r, const tsc_traffic_plan_t *p, double t, double *x, double *y)
{
    double px = r->x_m, py = r->y_m, s = (t - p->delay_s) * r->speed_m_s;
    double legs[2][2] = {{p->vx_m, p->vy_m}, {p->tx_m, p->ty_m}};
    for (int k = p->via ? 0 : 1; k < 2 && s > 0.0; k++) {
        double dx = legs[k][0] - px, dy = legs[k][1] - py, len = hypot(dx, dy);
        double step = s < len ? s : len;
        if (len > 0.0) {
            px += dx / len * step;
            py += dy / len * step;
        }
        s -= step;
    }
    *x = px;
    *y = py;
}

static double closest(const tsc_traffic_robot_t *r, const result_t *res, size_t a, size_t b)
{
    double best = INFINITY;
    for (double t = 0.0; t < 60.0; t += 0.05) {
        double xa, ya, xb, yb;
        where(&r[a], &res->plans[a], t, &xa, &ya);
        where(&r[b], &res->plans[b], t, &xb, &yb);
        best = fmin(best, hypot(xa - xb, ya - yb));
    }
    return best;
}

START_TEST(separation_from_footprints_or_fixed)
{
    tsc_traffic_config_t cfg;
    tsc_traffic_config_default(&cfg);
    ck_assert_double_eq_tol(tsc_traffic_separation_m(&cfg, 0.177, 0.2), 0.177 + 0.2 + 0.05, 1e-12);
    cfg.separation_m = 0.8;
    ck_assert_double_eq_tol(tsc_traffic_separation_m(&cfg, 0.177, 0.2), 0.8, 1e-12);
}
END_TEST

START_TEST(close_targets_are_pushed_apart_symmetrically)
{
    tsc_traffic_config_t cfg;
    tsc_traffic_config_default(&cfg);
    tsc_traffic_robot_t r[2] = {robot(1, 0.0, 0.0, 0.0, 2.0, 1.9, 0.2), robot(2, 4.0, 0.0, 3.14, 2.0, 2.1, 0.2)};
    ck_assert_int_eq(tsc_traffic_separate(&cfg, r, 2), 2);
    const double need = tsc_traffic_separation_m(&cfg, KOBUKI_R, KOBUKI_R) + cfg.target_clearance_m;
    ck_assert_double_ge(hypot(r[0].tx_m - r[1].tx_m, r[0].ty_m - r[1].ty_m), need - 1e-9);
    /* along the line joining them, about their midpoint */
    ck_assert_double_eq_tol(r[0].tx_m, 2.0, 1e-9);
    ck_assert_double_eq_tol(r[1].tx_m, 2.0, 1e-9);
    ck_assert_double_eq_tol(r[0].ty_m + r[1].ty_m, 4.0, 1e-9);
    /* apart already: nothing moves */
    ck_assert_int_eq(tsc_traffic_separate(&cfg, r, 2), 0);
}
END_TEST

START_TEST(a_target_on_a_parked_robot_moves_off_it)
{
    tsc_traffic_config_t cfg;
    tsc_traffic_config_default(&cfg);
    tsc_traffic_robot_t r[2] = {robot(1, 0.0, 0.0, 0.0, 2.0, 0.1, 0.2), robot(2, 2.0, 0.0, 0.0, 0.0, 0.0, 0.2)};
    r[1].moves = false; /* stays where it stands */
    ck_assert_int_eq(tsc_traffic_separate(&cfg, r, 2), 1);
    const double need = tsc_traffic_separation_m(&cfg, KOBUKI_R, KOBUKI_R) + cfg.target_clearance_m;
    ck_assert_double_ge(hypot(r[0].tx_m - 2.0, r[0].ty_m), need - 1e-9);
    ck_assert_double_eq(r[1].x_m, 2.0);
}
END_TEST

START_TEST(apart_in_time_needs_nothing)
{
    /* the paths cross at (2, 0), but robot 2 gets there 10 s after robot 1 */
    tsc_traffic_robot_t r[2] = {robot(1, 0.0, 0.0, 0.0, 4.0, 0.0, 0.2),
                                robot(2, 2.0, -4.0, 1.5708, 2.0, 2.0, 0.2)};
    result_t res = plan(r, 2);
    ck_assert_uint_eq(res.n_iv, 0u);
    for (size_t i = 0; i < 2; i++) {
        ck_assert(!res.plans[i].via);
        ck_assert_double_eq(res.plans[i].delay_s, 0.0);
        ck_assert_double_eq(res.plans[i].tx_m, r[i].tx_m);
    }
    ck_assert_double_eq_tol(res.plans[0].arrival_s, 20.0, 0.5);
    ck_assert_double_eq_tol(res.plans[1].arrival_s, 30.0, 0.5);
}
END_TEST

/* Two robots meeting at the centre of a right-angle crossing at the same time: one of them
 * (the higher node id on a tie) is held or routed round, and the repaired plans keep the
 * separation (checked by an independent straight-line replay, within the turns' offset). */
START_TEST(same_time_crossing_is_repaired)
{
    tsc_traffic_robot_t r[2] = {robot(1, -2.0, 0.0, 0.0, 2.0, 0.0, 0.2), robot(2, 0.0, -2.0, 1.5708, 0.0, 2.0, 0.2)};
    result_t res = plan(r, 2);
    ck_assert_uint_ge(count(&res, TSC_TRAFFIC_DELAY) + count(&res, TSC_TRAFFIC_DETOUR), 1u);
    ck_assert_uint_eq(count(&res, TSC_TRAFFIC_UNRESOLVED), 0u);
    ck_assert_uint_eq(res.iv[0].node, 2u);
    ck_assert_uint_eq(res.iv[0].other, 1u);
    ck_assert_double_eq_tol(res.iv[0].t_s, 8.2, 1.5); /* predicted meeting: 1.6 m at 0.2 m/s */
    tsc_traffic_config_t cfg;
    tsc_traffic_config_default(&cfg);
    ck_assert_double_ge(closest(r, &res, 0, 1), tsc_traffic_separation_m(&cfg, KOBUKI_R, KOBUKI_R) - 0.05);
    /* and without the repair they would have met */
    result_t raw = res;
    raw.plans[1].delay_s = 0.0;
    raw.plans[1].via = false;
    ck_assert_double_lt(closest(r, &raw, 0, 1), 0.1);
}
END_TEST

/* A head-on swap: no staggered start helps (each would wait on the other's target), so the
 * robots pass each other through via points, and no delay is spent on it. */
START_TEST(head_on_swap_gets_a_detour)
{
    tsc_traffic_robot_t r[2] = {robot(1, 0.0, 0.0, 0.0, 4.0, 0.0, 0.2), robot(2, 4.0, 0.0, 3.14159, 0.0, 0.0, 0.2)};
    result_t res = plan(r, 2);
    ck_assert_uint_ge(count(&res, TSC_TRAFFIC_DETOUR), 1u);
    ck_assert_uint_eq(count(&res, TSC_TRAFFIC_DELAY), 0u);
    ck_assert_uint_eq(count(&res, TSC_TRAFFIC_UNRESOLVED), 0u);
    ck_assert(res.plans[0].via || res.plans[1].via);
    ck_assert_double_gt(fmax(fabs(res.plans[0].vy_m), fabs(res.plans[1].vy_m)), 0.3); /* off the common line */
    tsc_traffic_config_t cfg;
    tsc_traffic_config_default(&cfg);
    ck_assert_double_ge(closest(r, &res, 0, 1), tsc_traffic_separation_m(&cfg, KOBUKI_R, KOBUKI_R) - 0.05);
}
END_TEST

/* Out of repairs (a limit of 0), the conflict is reported, not dropped. */
START_TEST(an_unrepaired_conflict_is_reported)
{
    tsc_traffic_config_t cfg;
    tsc_traffic_config_default(&cfg);
    cfg.max_repairs = 0u;
    tsc_traffic_robot_t r[2] = {robot(1, 0.0, 0.0, 0.0, 4.0, 0.0, 0.2), robot(2, 4.0, 0.0, 3.14159, 0.0, 0.0, 0.2)};
    result_t res;
    ck_assert_int_eq(tsc_traffic_plan(&cfg, r, 2, res.plans, res.iv, IV_CAP, &res.n_iv), TSC_TRAFFIC_OK);
    ck_assert_uint_eq(res.n_iv, 1u);
    ck_assert_int_eq(res.iv[0].kind, TSC_TRAFFIC_UNRESOLVED);
    ck_assert_double_eq_tol(res.iv[0].x_m, 1.8, 0.3); /* where they would meet */
}
END_TEST

START_TEST(bad_input_is_refused)
{
    tsc_traffic_config_t cfg;
    tsc_traffic_config_default(&cfg);
    tsc_traffic_robot_t r[2] = {robot(1, 0.0, 0.0, 0.0, 4.0, 0.0, 0.2), robot(2, 4.0, 0.0, 3.14159, 0.0, 0.0, 0.0)};
    tsc_traffic_plan_t plans[2];
    tsc_traffic_intervention_t iv[2];
    size_t n_iv = 0;
    ck_assert_int_eq(tsc_traffic_plan(&cfg, r, 2, plans, iv, 2, &n_iv), TSC_TRAFFIC_EINVAL); /* speed 0 */
    r[1].speed_m_s = 0.2;
    r[1].radius_m = -1.0;
    ck_assert_int_eq(tsc_traffic_plan(&cfg, r, 2, plans, iv, 2, &n_iv), TSC_TRAFFIC_EINVAL);
    r[1].radius_m = KOBUKI_R;
    r[1].tx_m = NAN;
    ck_assert_int_eq(tsc_traffic_plan(&cfg, r, 2, plans, iv, 2, &n_iv), TSC_TRAFFIC_EINVAL);
    r[1].tx_m = 0.0;
    ck_assert_int_eq(tsc_traffic_plan(&cfg, r, 0, plans, iv, 2, &n_iv), TSC_TRAFFIC_EINVAL);
    cfg.dt_s = 0.0;
    ck_assert_int_eq(tsc_traffic_plan(&cfg, r, 2, plans, iv, 2, &n_iv), TSC_TRAFFIC_EINVAL);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("traffic");
    TCase *tc = tcase_create("traffic");
    tcase_add_test(tc, separation_from_footprints_or_fixed);
    tcase_add_test(tc, close_targets_are_pushed_apart_symmetrically);
    tcase_add_test(tc, a_target_on_a_parked_robot_moves_off_it);
    tcase_add_test(tc, apart_in_time_needs_nothing);
    tcase_add_test(tc, same_time_crossing_is_repaired);
    tcase_add_test(tc, head_on_swap_gets_a_detour);
    tcase_add_test(tc, an_unrepaired_conflict_is_reported);
    tcase_add_test(tc, bad_input_is_refused);
    suite_add_tcase(s, tc);
    return tsc_check_run(s);
}
