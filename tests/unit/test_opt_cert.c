/* Check tests of the plan certificate (host/opt/tsc_opt_cert.h) and of the optimizer's
 * threads: the bound against brute force, under every stop, the pricing against a dense
 * grid, the edge cases, and results that do not depend on the thread count. */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "opt/tsc_opt.h"
#include "opt/tsc_opt_cert.h"
#include "tsc_check.h"

#define MAXN 256u

static uint64_t rng_s;
static double unit(void)
{
    rng_s = rng_s * 6364136223846793005u + 1442695040888963407u;
    return (double)(rng_s >> 11) * 0x1p-53;
}

typedef struct {
    size_t n, m;
    double x[MAXN], y[MAXN], w[MAXN];
    double px[16], py[16], sp[16];
    tsc_opt_clients_t c;
    tsc_opt_robots_t r;
} inst_t;

static void inst_make(inst_t *I, uint64_t seed, size_t n, size_t m, bool weighted)
{
    rng_s = seed;
    I->n = n;
    I->m = m;
    for (size_t j = 0; j < n; j++) {
        I->x[j] = 10.0 * unit();
        I->y[j] = 10.0 * unit();
        I->w[j] = weighted ? 0.5 + 2.0 * unit() : 1.0;
    }
    for (size_t i = 0; i < m; i++) {
        I->px[i] = 2.0 * unit();
        I->py[i] = 2.0 * unit();
        I->sp[i] = 0.5 + 0.1 * (double)i;
    }
    I->c = (tsc_opt_clients_t){n, I->x, I->y, weighted ? I->w : NULL};
    I->r = (tsc_opt_robots_t){m, I->px, I->py, I->sp};
}

/* global's plan (positions into fx, fy); returns its H. */
static double solve(const inst_t *I, tsc_opt_method_t method, uint32_t threads, uint64_t seed,
                    double *fx, double *fy)
{
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, method);
    cfg.threads = threads;
    cfg.seed = seed;
    const size_t ws = tsc_opt_work_size(&cfg, I->n, I->m);
    void *work = malloc(ws);
    uint32_t *assign = malloc(I->n * sizeof *assign);
    size_t count[16];
    tsc_opt_result_t res = {fx, fy, NULL, NULL, NULL, assign, count, 0, 0, 0.0, 0.0, 0.0, false};
    ck_assert_int_eq(tsc_opt_solve(&cfg, &I->c, &I->r, work, ws, &res), TSC_OPT_OK);
    free(work);
    free(assign);
    return res.H_s;
}

static tsc_opt_cert_result_t certify(const inst_t *I, uint32_t max_iter, uint32_t threads,
                                     double *fx, double *fy, const double *pi0, double *pi_out)
{
    tsc_opt_cert_config_t cc;
    tsc_opt_cert_config_default(&cc);
    cc.max_iter = max_iter;
    cc.threads = threads;
    tsc_opt_cert_result_t cr;
    ck_assert_int_eq(tsc_opt_cert_run(&cc, &I->c, &I->r, fx, fy, pi0, pi_out, &cr),
                     TSC_OPT_CERT_OK);
    /* the plan returned has the H reported */
    const double H = tsc_opt_cost(&I->c, &I->r, fx, fy, NULL, NULL);
    ck_assert_double_eq_tol(H, cr.H_s, 1e-9 * H + 1e-12);
    ck_assert(cr.lower_bound_s >= 0.0);
    ck_assert(cr.lower_bound_s <= cr.H_s * (1.0 + 1e-12) + 1e-12);
    return cr;
}

/* A lower bound on the best H of all m^n assignments: for each one, every group's exact median
 * cost less its certified gap (so rounding in the median cannot raise it). */
static double brute_force(const inst_t *I)
{
    size_t total = 1;
    for (size_t j = 0; j < I->n; j++) {
        total *= I->m;
    }
    double best = HUGE_VAL;
    double gx[MAXN], gy[MAXN], gw[MAXN];
    for (size_t code = 0; code < total; code++) {
        double H = 0.0;
        size_t k = code;
        uint32_t group[MAXN];
        for (size_t j = 0; j < I->n; j++) {
            group[j] = (uint32_t)(k % I->m);
            k /= I->m;
        }
        for (size_t i = 0; i < I->m; i++) {
            size_t len = 0;
            for (size_t j = 0; j < I->n; j++) {
                if (group[j] == i) {
                    gx[len] = I->x[j];
                    gy[len] = I->y[j];
                    gw[len] = I->c.w != NULL ? I->w[j] : 1.0;
                    len++;
                }
            }
            if (len == 0) {
                continue;
            }
            const tsc_opt_clients_t s = {len, gx, gy, gw};
            double mx = gx[0], my = gy[0], gap = 0.0;
            (void)tsc_opt_median(&s, 1e-9, 20000, &mx, &my, &gap);
            double f = 0.0;
            for (size_t q = 0; q < len; q++) {
                f += gw[q] * hypot(gx[q] - mx, gy[q] - my);
            }
            H += (f - gap) / I->sp[i];
        }
        best = H < best ? H : best;
    }
    return best;
}

/* 8 clients x 3 robots: 6,561 assignments. The bound never exceeds the optimum and closes on
 * it; the plan reported is within the tolerance of it. */
START_TEST(brute_force_8x3)
{
    static const bool weighted[6] = {false, true, false, true, false, true};
    for (int t = 0; t < 6; t++) {
        inst_t I;
        inst_make(&I, 100u + (uint64_t)t, 8, 3, weighted[t]);
        if (t >= 4) { /* two robots of one speed: one class of two */
            I.sp[1] = I.sp[0];
        }
        const double opt = brute_force(&I);
        double fx[3], fy[3];
        (void)solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
        const tsc_opt_cert_result_t cr = certify(&I, 1000000u, 1, fx, fy, NULL, NULL);
        ck_assert_msg(cr.lower_bound_s <= opt * (1.0 + 1e-12), "instance %d: bound %.17g above the optimum %.17g",
                      t, cr.lower_bound_s, opt);
        ck_assert_msg(cr.proven_optimal, "instance %d: gap %g", t, cr.gap);
        ck_assert(cr.H_s <= opt * (1.0 + 1e-6) + 1e-9);
    }
}
END_TEST

/* Stopped after 1, 2, 3, 5, 10 rounds the bound stays below every feasible H known: the
 * optimum (brute force), global's plan, exact from 8 random starts. */
START_TEST(valid_at_every_stop)
{
    for (int t = 0; t < 3; t++) {
        inst_t I;
        inst_make(&I, 200u + (uint64_t)t, 8, 3, t == 1);
        const double opt = brute_force(&I);
        static const uint32_t stops[5] = {1, 2, 3, 5, 10};
        for (int s = 0; s < 5; s++) {
            double fx[3], fy[3];
            (void)solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
            const tsc_opt_cert_result_t cr = certify(&I, stops[s], 1, fx, fy, NULL, NULL);
            ck_assert_uint_le(cr.iterations, stops[s]);
            ck_assert(cr.lower_bound_s <= opt * (1.0 + 1e-12));
        }
    }
    /* 50 clients x 4 robots: no brute force, so every feasible H we can make */
    inst_t I;
    inst_make(&I, 300u, 50, 4, false);
    double fx[4], fy[4];
    double known = solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
    for (int k = 0; k < 8; k++) {
        double sx[4], sy[4];
        for (int i = 0; i < 4; i++) {
            sx[i] = 10.0 * unit();
            sy[i] = 10.0 * unit();
        }
        inst_t J = I;
        J.c = (tsc_opt_clients_t){J.n, J.x, J.y, NULL};
        J.r = (tsc_opt_robots_t){4, sx, sy, J.sp};
        double ex[4], ey[4];
        const double h = solve(&J, TSC_OPT_EXACT, 1, 1, ex, ey);
        known = h < known ? h : known;
    }
    static const uint32_t stops[4] = {1, 3, 10, 1000000u};
    double last = 0.0;
    for (int s = 0; s < 4; s++) {
        double gx[4], gy[4];
        (void)solve(&I, TSC_OPT_GLOBAL, 1, 1, gx, gy);
        const tsc_opt_cert_result_t cr = certify(&I, stops[s], 1, gx, gy, NULL, NULL);
        ck_assert(cr.lower_bound_s <= known * (1.0 + 1e-12));
        ck_assert(cr.lower_bound_s <= cr.H_s);
        ck_assert(cr.lower_bound_s >= last * (1.0 - 1e-12)); /* more rounds, no worse bound */
        last = cr.lower_bound_s;
    }
    ck_assert(last > 0.99 * known); /* unlimited: close to the best plan known */
}
END_TEST

/* g at (px, py). */
static double g_at(const inst_t *I, const double *pi, double speed, double px, double py)
{
    double g = 0.0;
    for (size_t j = 0; j < I->n; j++) {
        const double w = I->c.w != NULL ? I->w[j] : 1.0;
        const double t = pi[j] - w * hypot(I->x[j] - px, I->y[j] - py) / speed;
        g += t > 0.0 ? t : 0.0;
    }
    return g;
}

/* The pricing's bound is never below a dense grid with local refinement, and its point reaches
 * the grid's best to within the tolerance, on random duals. */
START_TEST(pricing_against_grid)
{
    for (int t = 0; t < 12; t++) {
        inst_t I;
        inst_make(&I, 400u + (uint64_t)t, t < 6 ? 12 : 40, 1, (t & 1) != 0);
        double pi[MAXN];
        for (size_t j = 0; j < I.n; j++) {
            pi[j] = (t % 3 == 0 ? 1.0 : 6.0) * unit() - (t % 4 == 0 ? 1.0 : 0.0);
        }
        const double speed = 0.5 + 0.1 * (double)t;
        tsc_opt_cert_price_t pr;
        ck_assert_int_eq(tsc_opt_cert_price(&I.c, speed, pi, 1e-9, &pr), TSC_OPT_CERT_OK);
        ck_assert_double_eq_tol(g_at(&I, pi, speed, pr.x_m, pr.y_m), pr.value, 1e-9);
        ck_assert(pr.ub >= pr.value);
        ck_assert(pr.ub - pr.value <= 1e-9 + 1e-12 * pr.ub);
        /* grid over the clients' box (the maximum is in their hull), 301 x 301 */
        double best = 0.0, bx = 0.0, by = 0.0;
        for (int a = 0; a <= 300; a++) {
            for (int b = 0; b <= 300; b++) {
                const double x = 10.0 * a / 300.0, y = 10.0 * b / 300.0;
                const double v = g_at(&I, pi, speed, x, y);
                if (v > best) {
                    best = v;
                    bx = x;
                    by = y;
                }
            }
        }
        /* refinement: pattern search from the grid's best */
        for (double h = 10.0 / 300.0; h > 1e-10; h *= 0.5) {
            for (bool moved = true; moved;) {
                moved = false;
                for (int d = 0; d < 8; d++) {
                    const double x = bx + h * cos(d * 0.7853981633974483), y = by + h * sin(d * 0.7853981633974483);
                    const double v = g_at(&I, pi, speed, x, y);
                    if (v > best) {
                        best = v;
                        bx = x;
                        by = y;
                        moved = true;
                    }
                }
            }
        }
        for (size_t j = 0; j < I.n; j++) { /* and the clients themselves (cone tips) */
            best = fmax(best, g_at(&I, pi, speed, I.x[j], I.y[j]));
        }
        ck_assert_msg(pr.ub >= best - 1e-12, "case %d: bound %.17g below the grid's %.17g", t,
                      pr.ub, best);
        ck_assert_msg(pr.value >= best - 1e-8, "case %d: found %.17g, grid %.17g", t, pr.value,
                      best);
    }
}
END_TEST

static double fake_now;
static double fake_clock(void *ctx)
{
    (void)ctx;
    fake_now += 0.01; /* every call: 10 ms later */
    return fake_now;
}

START_TEST(edge_cases)
{
    double fx[4], fy[4];
    /* one robot: the bound is the median's cost */
    inst_t I;
    inst_make(&I, 500u, 30, 1, true);
    double H = solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
    tsc_opt_cert_result_t cr = certify(&I, 1000000u, 1, fx, fy, NULL, NULL);
    ck_assert(cr.proven_optimal);
    ck_assert(cr.lower_bound_s <= H);
    /* coincident clients, fewer places than robots: the optimum is 0 */
    inst_make(&I, 501u, 12, 3, false);
    for (size_t j = 0; j < I.n; j++) {
        I.x[j] = j % 2 == 0 ? 1.0 : 4.0;
        I.y[j] = 2.0;
    }
    (void)solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
    cr = certify(&I, 1000000u, 1, fx, fy, NULL, NULL);
    ck_assert(cr.H_s < 1e-9);
    ck_assert(cr.proven_optimal);
    ck_assert_double_eq(cr.gap, 0.0);
    /* coincident pairs among spread clients */
    inst_make(&I, 502u, 16, 3, true);
    for (size_t j = 8; j < 16; j++) {
        I.x[j] = I.x[j - 8];
        I.y[j] = I.y[j - 8];
    }
    (void)solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
    cr = certify(&I, 1000000u, 1, fx, fy, NULL, NULL);
    ck_assert(cr.proven_optimal);
    /* clients at the robots' start positions */
    inst_make(&I, 503u, 20, 4, false);
    for (size_t i = 0; i < 4; i++) {
        I.x[i] = I.px[i];
        I.y[i] = I.py[i];
    }
    (void)solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
    cr = certify(&I, 1000000u, 1, fx, fy, NULL, NULL);
    ck_assert(cr.proven_optimal);
    /* the budget exceeded: a clock that runs 10 ms a call, budget 0.05 s */
    inst_make(&I, 504u, 60, 4, false);
    H = solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
    tsc_opt_cert_config_t cc;
    tsc_opt_cert_config_default(&cc);
    cc.clock = fake_clock;
    cc.budget_s = 0.05;
    fake_now = 0.0;
    ck_assert_int_eq(tsc_opt_cert_run(&cc, &I.c, &I.r, fx, fy, NULL, NULL, &cr), TSC_OPT_CERT_OK);
    ck_assert(cr.lower_bound_s <= H);
    ck_assert(cr.iterations < 20);
    /* bad arguments */
    cc.budget_s = -1.0;
    ck_assert_int_eq(tsc_opt_cert_run(&cc, &I.c, &I.r, fx, fy, NULL, NULL, &cr),
                     TSC_OPT_CERT_EINVAL);
    tsc_opt_cert_config_default(&cc);
    cc.threads = 0;
    ck_assert_int_eq(tsc_opt_cert_run(&cc, &I.c, &I.r, fx, fy, NULL, NULL, &cr),
                     TSC_OPT_CERT_EINVAL);
    double pi[MAXN] = {0};
    tsc_opt_cert_price_t pr;
    ck_assert_int_eq(tsc_opt_cert_price(&I.c, 0.0, pi, 1e-9, &pr), TSC_OPT_CERT_EINVAL);
    ck_assert_int_eq(tsc_opt_cert_price(&I.c, 1.0, pi, 1e-9, &pr), TSC_OPT_CERT_OK);
    ck_assert_double_eq(pr.ub, 0.0); /* no positive dual: g is 0 */
}
END_TEST

/* The previous duals bound the same problem at once (one round, no LP). */
START_TEST(warm_start)
{
    inst_t I;
    inst_make(&I, 600u, 50, 4, false);
    double fx[4], fy[4], pi[MAXN];
    (void)solve(&I, TSC_OPT_GLOBAL, 1, 1, fx, fy);
    const tsc_opt_cert_result_t a = certify(&I, 1000000u, 1, fx, fy, NULL, pi);
    const tsc_opt_cert_result_t b = certify(&I, 1, 1, fx, fy, pi, NULL);
    ck_assert_uint_eq(b.iterations, 1);
    ck_assert(b.lower_bound_s >= a.lower_bound_s * (1.0 - 1e-9));
    /* unknown entries (NaN) start from the plan */
    pi[3] = NAN;
    const tsc_opt_cert_result_t c = certify(&I, 1000000u, 1, fx, fy, pi, NULL);
    ck_assert(c.lower_bound_s <= c.H_s);
}
END_TEST

/* Results do not depend on the thread count: the certificate, global, and the lane passes of
 * paper and exact over 200,000 clients. */
START_TEST(threads_do_not_change_results)
{
    inst_t I;
    inst_make(&I, 700u, 120, 4, true);
    double ax[4], ay[4], bx[4], by[4];
    const double Ha = solve(&I, TSC_OPT_GLOBAL, 1, 7, ax, ay);
    const double Hb = solve(&I, TSC_OPT_GLOBAL, 3, 7, bx, by);
    ck_assert(Ha == Hb);
    ck_assert(memcmp(ax, bx, sizeof ax) == 0 && memcmp(ay, by, sizeof ay) == 0);
    const tsc_opt_cert_result_t ca = certify(&I, 30, 1, ax, ay, NULL, NULL);
    const tsc_opt_cert_result_t cb = certify(&I, 30, 2, bx, by, NULL, NULL);
    ck_assert(ca.lower_bound_s == cb.lower_bound_s && ca.H_s == cb.H_s);
    ck_assert_uint_eq(ca.columns, cb.columns);
    ck_assert_uint_eq(ca.boxes, cb.boxes);
    ck_assert(memcmp(ax, bx, sizeof ax) == 0);

    const size_t n = 200000;
    double *x = malloc(n * sizeof *x), *y = malloc(n * sizeof *y);
    for (size_t j = 0; j < n; j++) {
        x[j] = 10.0 * unit();
        y[j] = 10.0 * unit();
    }
    double px[5] = {1, 2, 3, 4, 5}, py[5] = {1, 5, 2, 4, 3}, sp[5] = {0.5, 0.6, 0.7, 0.8, 0.9};
    const tsc_opt_clients_t c = {n, x, y, NULL};
    const tsc_opt_robots_t r = {5, px, py, sp};
    static const tsc_opt_method_t methods[2] = {TSC_OPT_PAPER, TSC_OPT_EXACT};
    for (int k = 0; k < 2; k++) {
        double H[2], fxs[2][5], fys[2][5];
        for (uint32_t t = 1; t <= 2; t++) {
            tsc_opt_config_t cfg;
            tsc_opt_config_default(&cfg, methods[k]);
            cfg.max_iter = 8;
            cfg.threads = t;
            const size_t ws = tsc_opt_work_size(&cfg, n, 5);
            void *work = malloc(ws);
            uint32_t *assign = malloc(n * sizeof *assign);
            size_t count[5];
            tsc_opt_result_t res = {fxs[t - 1], fys[t - 1], NULL, NULL, NULL, assign, count, 0, 0,
                                    0.0, 0.0, 0.0, false};
            ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &r, work, ws, &res), TSC_OPT_OK);
            H[t - 1] = res.H_s;
            free(work);
            free(assign);
        }
        ck_assert(H[0] == H[1]);
        ck_assert(memcmp(fxs[0], fxs[1], sizeof fxs[0]) == 0);
        ck_assert(memcmp(fys[0], fys[1], sizeof fys[0]) == 0);
    }
    free(x);
    free(y);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("opt_cert");
    const struct {
        const char *name;
        const TTest *test;
    } cases[] = {{"brute_force", brute_force_8x3},   {"stops", valid_at_every_stop},
                 {"pricing", pricing_against_grid}, {"edges", edge_cases},
                 {"warm", warm_start},               {"threads", threads_do_not_change_results}};
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        TCase *tc = tcase_create(cases[k].name);
        tcase_set_timeout(tc, 600);
        tcase_add_test(tc, cases[k].test);
        suite_add_tcase(s, tc);
    }
    return tsc_check_run(s);
}
