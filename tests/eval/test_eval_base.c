/* tests/eval/eval_base: seeded instances and the two Fig. 5 baselines. */
#include <check.h>
#include <math.h>
#include <stdlib.h>

#include "eval_base.h"
#include "tsc_check.h"

START_TEST(instances_are_seeded_and_in_the_field)
{
    double x[100], y[100], x2[100], y2[100];
    eval_uniform_clients(5u, 100u, 3.0, x, y);
    eval_uniform_clients(5u, 100u, 3.0, x2, y2);
    int differs = 0;
    for (int j = 0; j < 100; j++) {
        ck_assert(x[j] == x2[j] && y[j] == y2[j]);
        ck_assert(x[j] >= 0.0 && x[j] < 3.0 && y[j] >= 0.0 && y[j] < 3.0);
        differs += j > 0 && x[j] != x[j - 1];
    }
    ck_assert_int_eq(differs, 99);
    eval_uniform_clients(6u, 100u, 3.0, x2, y2);
    ck_assert(x[0] != x2[0]);
}
END_TEST

/* Two blobs of 3 clients: Lloyd from one center in each blob ends at the blob means. */
START_TEST(kmeans_finds_the_cluster_means)
{
    const double x[6] = {0.0, 1.0, 0.5, 10.0, 11.0, 10.5}, y[6] = {0.0, 0.0, 1.0, 5.0, 5.0, 6.0};
    const tsc_opt_clients_t c = {6u, x, y, NULL};
    double px[2] = {2.0, 7.0}, py[2] = {2.0, 3.0};
    const uint32_t it = eval_kmeans(&c, 2u, px, py, 100u);
    ck_assert_uint_eq(it, 1u); /* assignment already final: one update, then a fixed point */
    ck_assert_double_eq_tol(px[0], 0.5, 1e-12);
    ck_assert_double_eq_tol(py[0], 1.0 / 3.0, 1e-12);
    ck_assert_double_eq_tol(px[1], 10.5, 1e-12);
    ck_assert_double_eq_tol(py[1], 16.0 / 3.0, 1e-12);
}
END_TEST

/* Speeds are ignored: a fast and a slow robot split the blobs as two slow ones would, and an
 * empty cluster keeps its center. */
START_TEST(kmeans_ignores_speeds_and_keeps_empty_centers)
{
    const double x[4] = {0.0, 1.0, 2.0, 3.0}, y[4] = {0.0, 0.0, 0.0, 0.0};
    const tsc_opt_clients_t c = {4u, x, y, NULL};
    double px[3] = {0.0, 3.0, 100.0}, py[3] = {0.0, 0.0, 100.0};
    (void)eval_kmeans(&c, 3u, px, py, 100u);
    ck_assert_double_eq_tol(px[0], 0.5, 1e-12);
    ck_assert_double_eq_tol(px[1], 2.5, 1e-12);
    ck_assert_double_eq(px[2], 100.0);
    ck_assert_double_eq(py[2], 100.0);
}
END_TEST

/* One robot: H is the sum of distances over the speed, so the gradient flow ends at the
 * geometric median. */
START_TEST(gradient_reaches_the_median_for_one_robot)
{
    double x[40], y[40];
    eval_uniform_clients(11u, 40u, 10.0, x, y);
    const tsc_opt_clients_t c = {40u, x, y, NULL};
    const double speed = 0.7;
    double px = 9.0, py = 1.0;
    const tsc_opt_robots_t r = {1u, &px, &py, &speed};
    uint32_t assign[40];
    const double H0 = tsc_opt_cost(&c, &r, &px, &py, NULL, NULL);
    const eval_grad_stats_t st = eval_gradient(&c, &r, &px, &py, assign);
    double mx = 5.0, my = 5.0;
    (void)tsc_opt_median(&c, 1e-12, 10000u, &mx, &my, NULL);
    ck_assert_double_lt(st.H_s, H0);
    ck_assert_double_le(hypot(px - mx, py - my), 1e-3);
    ck_assert_double_lt(st.step_m, EVAL_GRAD_STEP_MIN_M);
    ck_assert_double_eq_tol(st.H_s, tsc_opt_cost(&c, &r, &px, &py, NULL, NULL), 1e-9);
}
END_TEST

/* On the paper's setting the method is a descent: never above the start, and at a point no
 * small step along the flow improves by Armijo's margin. */
START_TEST(gradient_descends_on_the_paper_setting)
{
    double x[50], y[50];
    uint32_t assign[50];
    for (uint64_t seed = 1; seed <= 20; seed++) {
        eval_uniform_clients(seed, 50u, 10.0, x, y);
        const tsc_opt_clients_t c = {50u, x, y, NULL};
        double px[EVAL_PAPER_M], py[EVAL_PAPER_M];
        for (unsigned i = 0; i < EVAL_PAPER_M; i++) {
            px[i] = eval_paper_x0_m[i];
            py[i] = eval_paper_y0_m[i];
        }
        const tsc_opt_robots_t r = {EVAL_PAPER_M, px, py, eval_paper_speed_m_s};
        const double H0 = tsc_opt_cost(&c, &r, px, py, NULL, NULL);
        const eval_grad_stats_t st = eval_gradient(&c, &r, px, py, assign);
        ck_assert_double_lt(st.H_s, H0);
        ck_assert_uint_lt(st.steps + st.rejected, EVAL_GRAD_MAX_STEPS);
        ck_assert_double_lt(st.step_m, EVAL_GRAD_STEP_MIN_M);
    }
}
END_TEST

static Suite *base_suite(void)
{
    Suite *s = suite_create("eval_base");
    TCase *tc = tcase_create("baselines");
    tcase_add_test(tc, instances_are_seeded_and_in_the_field);
    tcase_add_test(tc, kmeans_finds_the_cluster_means);
    tcase_add_test(tc, kmeans_ignores_speeds_and_keeps_empty_centers);
    tcase_add_test(tc, gradient_reaches_the_median_for_one_robot);
    tcase_add_test(tc, gradient_descends_on_the_paper_setting);
    suite_add_tcase(s, tc);
    return s;
}

int main(void)
{
    return tsc_check_run(base_suite());
}
