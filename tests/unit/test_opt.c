/* Check tests of the optimizer library (host/opt). */
#include <check.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "opt/tsc_opt.h"
#include "opt/tsc_opt_internal.h"
#include "tsc_check.h"

/* A solve with every buffer allocated; freed by run_free. */
typedef struct {
    tsc_opt_config_t cfg;
    tsc_opt_result_t res;
    void *work;
    int rc;
} run_t;

static void run(run_t *r, tsc_opt_method_t method, const tsc_opt_clients_t *c,
                const tsc_opt_robots_t *b, const tsc_opt_config_t *cfg)
{
    if (cfg != NULL) {
        r->cfg = *cfg;
    } else {
        tsc_opt_config_default(&r->cfg, method);
    }
    const size_t rows = tsc_opt_rows(&r->cfg);
    const size_t ws = tsc_opt_work_size(&r->cfg, c->n, b->m);
    ck_assert_uint_gt(rows, 0);
    ck_assert_uint_gt(ws, 0);
    r->work = malloc(ws);
    memset(&r->res, 0, sizeof r->res);
    r->res.final_x_m = calloc(b->m, sizeof(double));
    r->res.final_y_m = calloc(b->m, sizeof(double));
    r->res.way_x_m = calloc(rows * b->m, sizeof(double));
    r->res.way_y_m = calloc(rows * b->m, sizeof(double));
    r->res.trace_s = calloc(rows, sizeof(double));
    r->res.assign = calloc(c->n, sizeof(uint32_t));
    r->res.count = calloc(b->m, sizeof(size_t));
    r->rc = tsc_opt_solve(&r->cfg, c, b, r->work, ws, &r->res);
    ck_assert_int_eq(r->rc, TSC_OPT_OK);
    /* Invariants of every result: counts add up, H is the cost at the final positions. */
    size_t total = 0;
    for (size_t i = 0; i < b->m; i++) {
        total += r->res.count[i];
    }
    ck_assert_uint_eq(total, c->n);
    const double H = tsc_opt_cost(c, b, r->res.final_x_m, r->res.final_y_m, NULL, NULL);
    ck_assert_double_eq_tol(r->res.H_s, H, 1e-12 * (1.0 + H));
}

static void run_free(run_t *r)
{
    free(r->work);
    free(r->res.final_x_m);
    free(r->res.final_y_m);
    free(r->res.way_x_m);
    free(r->res.way_y_m);
    free(r->res.trace_s);
    free(r->res.assign);
    free(r->res.count);
}

static uint64_t rng_state;
static double urand(void)
{
    rng_state = rng_state * 6364136223846793005u + 1442695040888963407u;
    return (double)(rng_state >> 11) * 0x1p-53;
}

/* The paper's setting: n uniform clients in 10 m x 10 m, its 4 start positions and speeds. */
static double px4[4] = {1.0, 0.5, 1.5, 0.5};
static double py4[4] = {2.0, 1.5, 0.5, 0.5};
static double sp4[4] = {0.5, 0.6, 0.7, 0.8};
static const tsc_opt_robots_t paper_robots = {4, px4, py4, sp4};

static void uniform(double *x, double *y, size_t n, double side)
{
    for (size_t j = 0; j < n; j++) {
        x[j] = side * urand();
        y[j] = side * urand();
    }
}

static const tsc_opt_method_t ALL[] = {TSC_OPT_PAPER, TSC_OPT_EXACT, TSC_OPT_GLOBAL};

START_TEST(symmetric_square_one_client_per_robot)
{
    double cx[4] = {0.0, 10.0, 0.0, 10.0}, cy[4] = {0.0, 0.0, 10.0, 10.0};
    double rx[4] = {1.0, 9.0, 1.0, 9.0}, ry[4] = {1.0, 1.0, 9.0, 9.0};
    double sp[4] = {1.0, 1.0, 1.0, 1.0};
    const tsc_opt_clients_t c = {4, cx, cy, NULL};
    const tsc_opt_robots_t b = {4, rx, ry, sp};
    for (size_t k = 0; k < 3; k++) {
        run_t r;
        run(&r, ALL[k], &c, &b, NULL);
        ck_assert_double_le(r.res.H_s, 1e-12);
        ck_assert_double_eq_tol(r.res.H_start_s, 4.0 * sqrt(2.0), 1e-12);
        for (size_t i = 0; i < 4; i++) {
            ck_assert_uint_eq(r.res.count[i], 1);
            ck_assert_uint_eq(r.res.assign[i], i);
            ck_assert_double_eq_tol(r.res.final_x_m[i], cx[i], 1e-12);
            ck_assert_double_eq_tol(r.res.final_y_m[i], cy[i], 1e-12);
        }
        run_free(&r);
    }
}
END_TEST

START_TEST(symmetric_layout_keeps_symmetry)
{
    /* Two mirror-image blobs and two equal robots placed symmetrically: the result is
     * mirror-symmetric and both robots get the same number of clients. */
    enum { N = 40 };
    double x[2 * N], y[2 * N];
    rng_state = 11;
    for (size_t j = 0; j < N; j++) {
        x[j] = 2.0 + urand();
        y[j] = 5.0 + urand();
        x[N + j] = 10.0 - x[j];
        y[N + j] = y[j];
    }
    double rx[2] = {4.0, 6.0}, ry[2] = {5.0, 5.0}, sp[2] = {0.7, 0.7};
    const tsc_opt_clients_t c = {2 * N, x, y, NULL};
    const tsc_opt_robots_t b = {2, rx, ry, sp};
    for (size_t k = 0; k < 2; k++) {
        run_t r;
        run(&r, ALL[k], &c, &b, NULL);
        ck_assert_uint_eq(r.res.count[0], N);
        ck_assert_uint_eq(r.res.count[1], N);
        ck_assert_double_eq_tol(r.res.final_x_m[0], 10.0 - r.res.final_x_m[1], 1e-6);
        ck_assert_double_eq_tol(r.res.final_y_m[0], r.res.final_y_m[1], 1e-6);
        run_free(&r);
    }
}
END_TEST

START_TEST(all_clients_on_one_point)
{
    double x[10], y[10];
    for (size_t j = 0; j < 10; j++) {
        x[j] = 3.0;
        y[j] = 4.0;
    }
    /* Arrival times at (3,4): robot 0: 5/1 = 5 s, robot 1: 8/2 = 4 s, robot 2: 5 s. */
    double rx[3] = {0.0, 3.0, 6.0}, ry[3] = {0.0, 12.0, 0.0}, sp[3] = {1.0, 2.0, 1.0};
    const tsc_opt_clients_t c = {10, x, y, NULL};
    const tsc_opt_robots_t b = {3, rx, ry, sp};
    for (size_t k = 0; k < 3; k++) {
        run_t r;
        run(&r, ALL[k], &c, &b, NULL);
        ck_assert_double_eq_tol(r.res.H_start_s, 40.0, 1e-12);
        ck_assert_double_le(r.res.H_s, 1e-9);
        ck_assert_uint_eq(r.res.count[1], 10);
        ck_assert_double_eq_tol(r.res.final_x_m[1], 3.0, 1e-9);
        ck_assert_double_eq_tol(r.res.final_y_m[1], 4.0, 1e-9);
        /* The idle robots stay where they are. */
        for (size_t i = 0; i < 3; i += 2) {
            ck_assert_uint_eq(r.res.count[i], 0);
            ck_assert_double_eq(r.res.final_x_m[i], rx[i]);
            ck_assert_double_eq(r.res.final_y_m[i], ry[i]);
        }
        run_free(&r);
    }
}
END_TEST

START_TEST(fewer_clients_than_robots)
{
    double x[2] = {1.0, 9.0}, y[2] = {1.0, 9.0};
    const tsc_opt_clients_t c = {2, x, y, NULL};
    for (size_t k = 0; k < 3; k++) {
        run_t r;
        run(&r, ALL[k], &c, &paper_robots, NULL);
        size_t idle = 0;
        for (size_t i = 0; i < 4; i++) {
            idle += r.res.count[i] == 0;
        }
        ck_assert_uint_ge(idle, 2);
        if (ALL[k] == TSC_OPT_GLOBAL) { /* two robots onto the two clients */
            ck_assert_double_le(r.res.H_s, 1e-9);
        }
        run_free(&r);
    }
}
END_TEST

START_TEST(collinear_clients_median_on_a_client)
{
    /* 11 clients at x = 0..10 on y = 1: the median is the middle client (5, 1), a data
     * point (the Vardi-Zhang case); H = (2 * (1 + 2 + 3 + 4 + 5)) / 0.5 = 60 s. */
    double x[11], y[11];
    for (size_t j = 0; j < 11; j++) {
        x[j] = (double)j;
        y[j] = 1.0;
    }
    double rx[1] = {0.0}, ry[1] = {7.0}, sp[1] = {0.5};
    const tsc_opt_clients_t c = {11, x, y, NULL};
    const tsc_opt_robots_t b = {1, rx, ry, sp};
    run_t r;
    run(&r, TSC_OPT_EXACT, &c, &b, NULL);
    ck_assert(r.res.converged);
    ck_assert_double_eq_tol(r.res.H_s, 60.0, 60.0 * 1e-6);
    ck_assert_double_eq_tol(r.res.final_x_m[0], 5.0, 1e-4);
    ck_assert_double_eq_tol(r.res.final_y_m[0], 1.0, 1e-4);
    run_free(&r);
    /* The paper's mean is the same point here (symmetric): H equal too. */
    run(&r, TSC_OPT_PAPER, &c, &b, NULL);
    ck_assert_double_eq_tol(r.res.H_s, 60.0, 1e-9);
    ck_assert_uint_eq(r.res.iterations, 1);
    run_free(&r);
}
END_TEST

START_TEST(robot_with_no_clients_stays)
{
    enum { N = 100 };
    double x[N], y[N];
    rng_state = 5;
    uniform(x, y, N, 10.0);
    double rx[3] = {2.0, 8.0, 500.0}, ry[3] = {5.0, 5.0, 500.0}, sp[3] = {0.6, 0.6, 0.1};
    const tsc_opt_clients_t c = {N, x, y, NULL};
    const tsc_opt_robots_t b = {3, rx, ry, sp};
    for (size_t k = 0; k < 2; k++) {
        run_t r;
        run(&r, ALL[k], &c, &b, NULL);
        ck_assert_uint_eq(r.res.count[2], 0);
        ck_assert_double_eq(r.res.final_x_m[2], 500.0);
        ck_assert_double_eq(r.res.final_y_m[2], 500.0);
        for (uint32_t it = 0; it < r.res.n_way; it++) {
            ck_assert_double_eq(r.res.way_x_m[it * 3u + 2u], 500.0);
        }
        run_free(&r);
    }
}
END_TEST

/* Cost of the best 2-median of 8 points by enumerating all splits. */
static double brute_2median(const double *x, const double *y, size_t n, double speed)
{
    double best = HUGE_VAL;
    for (unsigned mask = 1; mask < (1u << (n - 1)); mask++) {
        double sx[2][8], sy[2][8];
        size_t k[2] = {0, 0};
        for (size_t j = 0; j < n; j++) {
            const unsigned side = (mask >> j) & 1u;
            sx[side][k[side]] = x[j];
            sy[side][k[side]] = y[j];
            k[side]++;
        }
        double cost = 0.0;
        for (unsigned s = 0; s < 2; s++) {
            const tsc_opt_clients_t part = {k[s], sx[s], sy[s], NULL};
            double mx = 0.0, my = 0.0;
            (void)tsc_opt_median(&part, 1e-12, 100000, &mx, &my, NULL);
            for (size_t j = 0; j < k[s]; j++) {
                cost += hypot(sx[s][j] - mx, sy[s][j] - my) / speed;
            }
        }
        if (cost < best) {
            best = cost;
        }
    }
    return best;
}

START_TEST(equal_speeds_is_plain_k_median)
{
    enum { N = 8 };
    for (uint64_t seed = 1; seed <= 5; seed++) {
        double x[N], y[N];
        rng_state = seed;
        uniform(x, y, N, 10.0);
        double rx[2] = {0.0, 10.0}, ry[2] = {0.0, 10.0}, sp[2] = {0.8, 0.8};
        const tsc_opt_clients_t c = {N, x, y, NULL};
        const tsc_opt_robots_t b = {2, rx, ry, sp};
        run_t r;
        run(&r, TSC_OPT_GLOBAL, &c, &b, NULL);
        const double best = brute_2median(x, y, N, 0.8);
        ck_assert_double_eq_tol(r.res.H_s, best, best * 1e-6);
        /* Doubling every speed halves H at the same positions. */
        double sp2[2] = {1.6, 1.6};
        const tsc_opt_robots_t b2 = {2, rx, ry, sp2};
        run_t r2;
        run(&r2, TSC_OPT_GLOBAL, &c, &b2, NULL);
        ck_assert_double_eq_tol(r2.res.H_s, r.res.H_s / 2.0, best * 1e-6);
        run_free(&r);
        run_free(&r2);
    }
}
END_TEST

static double fcost(const double *x, const double *y, const double *w, size_t n, double px,
                    double py)
{
    double f = 0.0;
    for (size_t j = 0; j < n; j++) {
        f += w[j] * hypot(x[j] - px, y[j] - py);
    }
    return f;
}

START_TEST(median_matches_fine_grid)
{
    for (uint64_t seed = 1; seed <= 6; seed++) {
        enum { N = 6, G = 600 };
        double x[N], y[N], w[N];
        rng_state = seed * 77u;
        for (size_t j = 0; j < N; j++) {
            x[j] = 2.0 * urand();
            y[j] = 2.0 * urand();
            w[j] = 0.5 + 2.0 * urand();
        }
        if (seed == 6) {
            w[0] = 20.0; /* a dominant client: the median sits on it */
        }
        const tsc_opt_clients_t c = {N, x, y, w};
        double mx = 1.0, my = 1.0, gap = -1.0;
        (void)tsc_opt_median(&c, 1e-10, 10000, &mx, &my, &gap);
        /* Grid over the bounding square, step h: the grid minimum is within W h / sqrt 2. */
        const double h = 2.0 / G;
        double gbest = HUGE_VAL;
        for (int a = 0; a <= G; a++) {
            for (int b = 0; b <= G; b++) {
                const double f = fcost(x, y, w, N, a * h, b * h);
                if (f < gbest) {
                    gbest = f;
                }
            }
        }
        double W = 0.0;
        for (size_t j = 0; j < N; j++) {
            W += w[j];
        }
        const double fm = fcost(x, y, w, N, mx, my);
        ck_assert_double_le(fm, gbest + 1e-9 * gbest);
        ck_assert_double_ge(fm, gbest - W * h / sqrt(2.0));
        ck_assert_double_ge(gap, 0.0);
        ck_assert_double_le(gap, 1e-10 * fm + 1e-12);
        if (seed == 6) {
            ck_assert_double_eq_tol(mx, x[0], 1e-9);
            ck_assert_double_eq_tol(my, y[0], 1e-9);
        }
    }
}
END_TEST

START_TEST(exact_trace_never_increases)
{
    enum { N = 200 };
    int rises_paper = 0;
    for (uint64_t seed = 1; seed <= 40; seed++) {
        double x[N], y[N];
        rng_state = seed;
        uniform(x, y, N, 10.0);
        const tsc_opt_clients_t c = {N, x, y, NULL};
        run_t r;
        run(&r, TSC_OPT_EXACT, &c, &paper_robots, NULL);
        ck_assert_uint_ge(r.res.iterations, 1);
        ck_assert_double_le(r.res.trace_s[0], r.res.H_start_s);
        for (uint32_t k = 1; k < r.res.iterations; k++) {
            ck_assert_double_le(r.res.trace_s[k], r.res.trace_s[k - 1] * (1.0 + 1e-13));
        }
        ck_assert_double_eq(r.res.H_s, r.res.trace_s[r.res.iterations - 1]);
        run_free(&r);
        run(&r, TSC_OPT_PAPER, &c, &paper_robots, NULL);
        for (uint32_t k = 1; k < r.res.iterations; k++) {
            rises_paper += r.res.trace_s[k] > r.res.trace_s[k - 1] * (1.0 + 1e-12);
        }
        run_free(&r);
    }
    /* The paper's Lemma 1 fails: its mean update does raise H on this setting. */
    ck_assert_int_gt(rises_paper, 0);
}
END_TEST

START_TEST(paper_iterates_are_cluster_means)
{
    enum { N = 60 };
    double x[N], y[N];
    rng_state = 3;
    uniform(x, y, N, 10.0);
    const tsc_opt_clients_t c = {N, x, y, NULL};
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, TSC_OPT_PAPER);
    cfg.max_iter = 1;
    run_t r;
    run(&r, TSC_OPT_PAPER, &c, &paper_robots, &cfg);
    ck_assert_uint_eq(r.res.iterations, 1);
    ck_assert(!r.res.converged);
    /* Waypoint 1 is the mean of each robot's cluster at the start positions. */
    uint32_t a0[N];
    (void)tsc_opt_cost(&c, &paper_robots, px4, py4, a0, NULL);
    for (uint32_t i = 0; i < 4; i++) {
        double sx = 0.0, sy = 0.0;
        size_t k = 0;
        for (size_t j = 0; j < N; j++) {
            if (a0[j] == i) {
                sx += x[j];
                sy += y[j];
                k++;
            }
        }
        if (k > 0) {
            ck_assert_double_eq_tol(r.res.way_x_m[i], sx / (double)k, 1e-12);
            ck_assert_double_eq_tol(r.res.way_y_m[i], sy / (double)k, 1e-12);
        }
    }
    run_free(&r);
}
END_TEST

START_TEST(weights_equal_duplicates)
{
    enum { N = 30 };
    double x[N], y[N], w[N], x2[3 * N], y2[3 * N];
    rng_state = 9;
    uniform(x, y, N, 10.0);
    size_t n2 = 0;
    for (size_t j = 0; j < N; j++) {
        w[j] = (double)(1 + j % 3);
        for (size_t k = 0; k < (size_t)w[j]; k++) {
            x2[n2] = x[j];
            y2[n2] = y[j];
            n2++;
        }
    }
    const tsc_opt_clients_t cw = {N, x, y, w};
    const tsc_opt_clients_t cd = {n2, x2, y2, NULL};
    run_t a, b;
    run(&a, TSC_OPT_EXACT, &cw, &paper_robots, NULL);
    run(&b, TSC_OPT_EXACT, &cd, &paper_robots, NULL);
    ck_assert_double_eq_tol(a.res.H_s, b.res.H_s, 1e-6 * b.res.H_s);
    ck_assert_double_eq_tol(a.res.weight_total, (double)n2, 1e-12);
    for (size_t i = 0; i < 4; i++) {
        ck_assert_double_eq_tol(a.res.final_x_m[i], b.res.final_x_m[i], 1e-4);
        ck_assert_double_eq_tol(a.res.final_y_m[i], b.res.final_y_m[i], 1e-4);
    }
    run_free(&a);
    run_free(&b);
}
END_TEST

START_TEST(global_deterministic_and_no_worse_than_exact)
{
    enum { N = 50 };
    for (uint64_t seed = 1; seed <= 5; seed++) {
        double x[N], y[N];
        rng_state = seed * 1000u;
        uniform(x, y, N, 10.0);
        const tsc_opt_clients_t c = {N, x, y, NULL};
        tsc_opt_config_t cfg;
        tsc_opt_config_default(&cfg, TSC_OPT_GLOBAL);
        cfg.seed = seed;
        run_t g1, g2, e;
        run(&g1, TSC_OPT_GLOBAL, &c, &paper_robots, &cfg);
        run(&g2, TSC_OPT_GLOBAL, &c, &paper_robots, &cfg);
        run(&e, TSC_OPT_EXACT, &c, &paper_robots, NULL);
        ck_assert_mem_eq(g1.res.final_x_m, g2.res.final_x_m, 4 * sizeof(double));
        ck_assert_mem_eq(g1.res.final_y_m, g2.res.final_y_m, 4 * sizeof(double));
        ck_assert_mem_eq(g1.res.assign, g2.res.assign, N * sizeof(uint32_t));
        ck_assert_mem_eq(g1.res.trace_s, g2.res.trace_s, cfg.restarts * sizeof(double));
        ck_assert_double_le(g1.res.H_s, e.res.H_s * (1.0 + 1e-12));
        ck_assert_uint_eq(g1.res.iterations, cfg.restarts);
        ck_assert_uint_eq(g1.res.n_way, 1);
        for (uint32_t k = 1; k < cfg.restarts; k++) {
            ck_assert_double_le(g1.res.trace_s[k], g1.res.trace_s[k - 1]);
        }
        run_free(&g1);
        run_free(&g2);
        run_free(&e);
    }
}
END_TEST

START_TEST(global_sampled_on_many_clients)
{
    enum { N = 5000 };
    double *x = malloc(N * sizeof *x), *y = malloc(N * sizeof *y);
    rng_state = 21;
    uniform(x, y, N, 10.0);
    const tsc_opt_clients_t c = {N, x, y, NULL};
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, TSC_OPT_GLOBAL);
    cfg.restarts = 4;
    cfg.sample_cap = 500;
    run_t g1, g2, e;
    run(&g1, TSC_OPT_GLOBAL, &c, &paper_robots, &cfg);
    run(&g2, TSC_OPT_GLOBAL, &c, &paper_robots, &cfg);
    run(&e, TSC_OPT_EXACT, &c, &paper_robots, NULL);
    ck_assert_mem_eq(g1.res.final_x_m, g2.res.final_x_m, 4 * sizeof(double));
    ck_assert_mem_eq(g1.res.assign, g2.res.assign, N * sizeof(uint32_t));
    ck_assert(g1.res.converged);
    /* The sampled search still lands well below the start (the work is O(sample)). */
    ck_assert_double_lt(g1.res.H_s, 0.5 * g1.res.H_start_s);
    ck_assert_double_lt(g1.res.H_s, 1.05 * e.res.H_s);
    /* Past the sample cap the work does not grow with n. */
    ck_assert_uint_eq(tsc_opt_work_size(&cfg, N, 4), tsc_opt_work_size(&cfg, 100 * N, 4));
    run_free(&g1);
    run_free(&g2);
    run_free(&e);
    free(x);
    free(y);
}
END_TEST

/* What a progress hook heard: calls per stage, order, and on which thread. */
typedef struct {
    pthread_t caller;
    unsigned calls[2];
    bool in_order, same_thread;
    tsc_opt_progress_t last[2];
} heard_t;

static void hear(void *ctx, const tsc_opt_progress_t *p)
{
    heard_t *h = ctx;
    const tsc_opt_progress_t *prev = &h->last[p->stage];
    if (p->stage == TSC_OPT_STAGE_STARTS && h->calls[TSC_OPT_STAGE_PASSES] > 0u) {
        h->in_order = false; /* the search comes before the passes */
    }
    if (h->calls[p->stage] > 0u && p->done <= prev->done) {
        h->in_order = false;
    }
    h->same_thread = h->same_thread && pthread_equal(pthread_self(), h->caller);
    h->last[p->stage] = *p;
    h->calls[p->stage]++;
}

START_TEST(progress_hook_reports_and_changes_nothing)
{
    enum { N = 3000 };
    double *x = malloc(N * sizeof *x), *y = malloc(N * sizeof *y);
    rng_state = 5;
    uniform(x, y, N, 10.0);
    const tsc_opt_clients_t c = {N, x, y, NULL};
    for (unsigned threads = 1; threads <= 3; threads += 2) {
        for (int method = TSC_OPT_EXACT; method <= TSC_OPT_GLOBAL; method++) {
            tsc_opt_config_t cfg;
            tsc_opt_config_default(&cfg, (tsc_opt_method_t)method);
            cfg.restarts = 9; /* not a multiple of the hooked batches (2 threads) */
            cfg.sample_cap = 400;
            cfg.threads = threads;
            run_t quiet, hooked;
            run(&quiet, cfg.method, &c, &paper_robots, &cfg);
            heard_t h = {pthread_self(), {0u, 0u}, true, true, {{0}, {0}}};
            cfg.progress = hear;
            cfg.progress_ctx = &h;
            run(&hooked, cfg.method, &c, &paper_robots, &cfg);
            ck_assert_mem_eq(quiet.res.final_x_m, hooked.res.final_x_m, 4 * sizeof(double));
            ck_assert_mem_eq(quiet.res.final_y_m, hooked.res.final_y_m, 4 * sizeof(double));
            ck_assert_mem_eq(quiet.res.assign, hooked.res.assign, N * sizeof(uint32_t));
            ck_assert(h.in_order && h.same_thread);
            /* Every pass over all clients is reported: k = 0 .. iterations. */
            const tsc_opt_progress_t *pass = &h.last[TSC_OPT_STAGE_PASSES];
            ck_assert_uint_ge(h.calls[TSC_OPT_STAGE_PASSES], 1u);
            ck_assert_uint_eq(pass->total, cfg.max_iter);
            ck_assert_double_eq(pass->H_s, hooked.res.H_s);
            if (method == TSC_OPT_GLOBAL) {
                const tsc_opt_progress_t *st = &h.last[TSC_OPT_STAGE_STARTS];
                ck_assert_uint_eq(st->done, 9u);
                ck_assert_uint_eq(st->total, 9u);
                /* 0, then per batch of 2 threads (1 thread: 2; 3 threads: 6) */
                ck_assert_uint_eq(h.calls[TSC_OPT_STAGE_STARTS], threads == 1u ? 6u : 3u);
            } else {
                ck_assert_uint_eq(h.calls[TSC_OPT_STAGE_STARTS], 0u);
                ck_assert_uint_eq(h.calls[TSC_OPT_STAGE_PASSES], hooked.res.iterations + 1u);
            }
            run_free(&quiet);
            run_free(&hooked);
        }
    }
    free(x);
    free(y);
}
END_TEST

START_TEST(kernel_matches_scalar_and_breaks_ties_low)
{
    double x[TSC_OPT_BLOCK], y[TSC_OPT_BLOCK], px[40], py[40], sp[40], is2[40];
    uint32_t i1[TSC_OPT_BLOCK], i2[TSC_OPT_BLOCK];
    double t1[TSC_OPT_BLOCK], t2[TSC_OPT_BLOCK];
    rng_state = 1234;
    for (size_t m = 1; m <= 40; m += 3) {
        for (size_t i = 0; i < m; i++) {
            px[i] = 10.0 * urand();
            py[i] = 10.0 * urand();
            sp[i] = 0.2 + urand();
        }
        if (m > 4) { /* duplicates: robots 1 and 3 identical, so 3 never wins */
            px[3] = px[1];
            py[3] = py[1];
            sp[3] = sp[1];
        }
        const tsc_opt_robots_t b = {m, px, py, sp};
        tsc_opt_fleet_t f;
        tsc_opt_fleet_init(&f, &b, px, py, is2);
        for (size_t len = 1; len <= TSC_OPT_BLOCK; len = len * 2 + 1) {
            uniform(x, y, len, 10.0);
            tsc_opt_assign_block(&f, x, y, len, i1, t1);
            tsc_opt_assign_block_scalar(&f, x, y, len, i2, t2);
            ck_assert_mem_eq(i1, i2, len * sizeof *i1);
            ck_assert_mem_eq(t1, t2, len * sizeof *t1);
            for (size_t j = 0; j < len; j++) {
                ck_assert(m <= 4 || i1[j] != 3);
                for (size_t i = 0; i < m; i++) { /* the winner is the fastest, to 1e-12 */
                    const double ti = hypot(x[j] - px[i], y[j] - py[i]) / sp[i];
                    ck_assert_double_le(t1[j], ti * (1.0 + 1e-12));
                }
            }
        }
    }
}
END_TEST

START_TEST(sqrt_inv_matches_scalar)
{
    double q[37], d[37], inv[37];
    rng_state = 99;
    for (size_t j = 0; j < 37; j++) {
        q[j] = j == 5 ? 0.0 : 100.0 * urand();
    }
    tsc_opt_sqrt_inv(q, 37, d, inv);
    for (size_t j = 0; j < 37; j++) {
        ck_assert_double_eq(d[j], sqrt(q[j]));
        ck_assert_double_eq(inv[j], 1.0 / sqrt(q[j]));
    }
    ck_assert(isinf(inv[5]));
}
END_TEST

START_TEST(refuses_bad_input)
{
    double x[2] = {0.0, 1.0}, y[2] = {0.0, 1.0}, w[2] = {1.0, 0.0};
    double rx[1] = {0.0}, ry[1] = {0.0}, sp[1] = {1.0};
    double fx[1], fy[1];
    uint32_t a[2];
    size_t cnt[1];
    char work[4096];
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, TSC_OPT_EXACT);
    tsc_opt_result_t res = {fx, fy, NULL, NULL, NULL, a, cnt, 0, 0, 0.0, 0.0, 0.0, false};
    tsc_opt_clients_t c = {2, x, y, NULL};
    tsc_opt_robots_t b = {1, rx, ry, sp};
    const size_t ws = tsc_opt_work_size(&cfg, 2, 1);
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_OK);
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws - 1, &res), TSC_OPT_ENOMEM);
    c.w = w; /* a zero weight */
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_EINVAL);
    c.w = NULL;
    x[1] = nan("");
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_EINVAL);
    x[1] = HUGE_VAL;
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_EINVAL);
    x[1] = 1.0;
    sp[0] = 0.0;
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_EINVAL);
    sp[0] = -1.0;
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_EINVAL);
    sp[0] = 1.0;
    c.n = 0;
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_EINVAL);
    c.n = 2;
    b.m = 0;
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_EINVAL);
    b.m = 1;
    cfg.max_iter = 0;
    ck_assert_int_eq(tsc_opt_solve(&cfg, &c, &b, work, ws, &res), TSC_OPT_EINVAL);
    ck_assert_uint_eq(tsc_opt_work_size(&cfg, 2, 1), 0);
    ck_assert_uint_eq(tsc_opt_rows(&cfg), 0);
}
END_TEST

START_TEST(method_names_round_trip)
{
    for (size_t k = 0; k < 3; k++) {
        tsc_opt_method_t m;
        ck_assert_int_eq(tsc_opt_method_parse(tsc_opt_method_name(ALL[k]), &m), 0);
        ck_assert_int_eq(m, ALL[k]);
    }
    tsc_opt_method_t m;
    ck_assert_int_eq(tsc_opt_method_parse("lloyd", &m), TSC_OPT_EINVAL);
    ck_assert_ptr_null(tsc_opt_method_name((tsc_opt_method_t)7));
}
END_TEST

int main(void)
{
    Suite *s = suite_create("opt");
    TCase *tc = tcase_create("core");
    tcase_set_timeout(tc, 60);
    tcase_add_test(tc, symmetric_square_one_client_per_robot);
    tcase_add_test(tc, symmetric_layout_keeps_symmetry);
    tcase_add_test(tc, all_clients_on_one_point);
    tcase_add_test(tc, fewer_clients_than_robots);
    tcase_add_test(tc, collinear_clients_median_on_a_client);
    tcase_add_test(tc, robot_with_no_clients_stays);
    tcase_add_test(tc, equal_speeds_is_plain_k_median);
    tcase_add_test(tc, median_matches_fine_grid);
    tcase_add_test(tc, exact_trace_never_increases);
    tcase_add_test(tc, paper_iterates_are_cluster_means);
    tcase_add_test(tc, weights_equal_duplicates);
    tcase_add_test(tc, global_deterministic_and_no_worse_than_exact);
    tcase_add_test(tc, global_sampled_on_many_clients);
    tcase_add_test(tc, progress_hook_reports_and_changes_nothing);
    tcase_add_test(tc, kernel_matches_scalar_and_breaks_ties_low);
    tcase_add_test(tc, sqrt_inv_matches_scalar);
    tcase_add_test(tc, refuses_bad_input);
    tcase_add_test(tc, method_names_round_trip);
    suite_add_tcase(s, tc);
    return tsc_check_run(s);
}
