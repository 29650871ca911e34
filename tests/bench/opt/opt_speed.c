/* Speed benchmark of the optimizer (driven by bench_opt.py, which also times scikit-learn
 * on the same data in the same run).
 *
 *   opt_speed lloyd DATA K1 K2 [T]  per-iteration time of paper and exact on DATA: the time of
 *                                a K2-iteration run minus a K1-iteration run over the extra
 *                                iterations (fixed costs cancel), best of 3, on T threads (1)
 *   opt_speed global N M REPS [T]   time of the default global search, N uniform clients in
 *                                10 m x 10 m and the paper's first M robots, median of REPS
 * DATA: uint64 n, uint64 m, then float64 x[n], y[n], px[m], py[m], speed[m] (little-endian).
 * Prints one JSON object per line. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "opt/tsc_opt.h"

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

typedef struct {
    tsc_opt_clients_t c;
    tsc_opt_robots_t r;
    double *buf;
} data_t;

static int load(const char *path, data_t *d)
{
    FILE *f = fopen(path, "rb");
    uint64_t nm[2];
    if (f == NULL || fread(nm, sizeof nm, 1, f) != 1) {
        fprintf(stderr, "opt_speed: cannot read %s\n", path);
        return -1;
    }
    const size_t n = (size_t)nm[0], m = (size_t)nm[1], total = 2 * n + 3 * m;
    d->buf = malloc(total * sizeof(double));
    if (d->buf == NULL || fread(d->buf, sizeof(double), total, f) != total) {
        fprintf(stderr, "opt_speed: short file %s\n", path);
        return -1;
    }
    fclose(f);
    d->c = (tsc_opt_clients_t){n, d->buf, d->buf + n, NULL};
    d->r = (tsc_opt_robots_t){m, d->buf + 2 * n, d->buf + 2 * n + m, d->buf + 2 * n + 2 * m};
    return 0;
}

typedef struct {
    double seconds;
    uint32_t iterations;
    double H_s;
} timing_t;

static timing_t solve_timed(const tsc_opt_config_t *cfg, const data_t *d)
{
    const size_t m = d->r.m, rows = tsc_opt_rows(cfg), ws = tsc_opt_work_size(cfg, d->c.n, m);
    void *work = malloc(ws);
    double *fx = malloc(m * sizeof *fx), *fy = malloc(m * sizeof *fy);
    double *wx = malloc(rows * m * sizeof *wx), *wy = malloc(rows * m * sizeof *wy);
    double *tr = malloc(rows * sizeof *tr);
    uint32_t *assign = malloc(d->c.n * sizeof *assign);
    size_t *count = malloc(m * sizeof *count);
    tsc_opt_result_t res = {fx, fy, wx, wy, tr, assign, count, 0, 0, 0.0, 0.0, 0.0, false};
    memset(assign, 0, d->c.n * sizeof *assign); /* page it in before the clock starts */
    const double t0 = now_s();
    if (tsc_opt_solve(cfg, &d->c, &d->r, work, ws, &res) != TSC_OPT_OK) {
        fprintf(stderr, "opt_speed: solve failed\n");
        exit(1);
    }
    const timing_t t = {now_s() - t0, res.iterations, res.H_s};
    free(work);
    free(fx);
    free(fy);
    free(wx);
    free(wy);
    free(tr);
    free(assign);
    free(count);
    return t;
}

static timing_t best_of_3(const tsc_opt_config_t *cfg, const data_t *d)
{
    timing_t best = solve_timed(cfg, d);
    for (int k = 0; k < 2; k++) {
        const timing_t t = solve_timed(cfg, d);
        if (t.seconds < best.seconds) {
            best = t;
        }
    }
    return best;
}

static uint32_t threads_g = 1u;

static int lloyd(const char *path, uint32_t k1, uint32_t k2)
{
    data_t d;
    if (load(path, &d) != 0) {
        return 1;
    }
    const tsc_opt_method_t methods[2] = {TSC_OPT_PAPER, TSC_OPT_EXACT};
    for (int k = 0; k < 2; k++) {
        tsc_opt_config_t cfg;
        tsc_opt_config_default(&cfg, methods[k]);
        cfg.threads = threads_g;
        cfg.max_iter = k1;
        const timing_t a = best_of_3(&cfg, &d);
        cfg.max_iter = k2;
        const timing_t b = best_of_3(&cfg, &d);
        if (b.iterations <= a.iterations) {
            fprintf(stderr, "opt_speed: %s converged before %u iterations\n",
                    tsc_opt_method_name(methods[k]), k1);
            return 1;
        }
        printf("{\"method\": \"%s\", \"threads\": %u, \"n\": %zu, \"m\": %zu, \"iter_a\": %u, "
               "\"iter_b\": %u, \"s_a\": %.6f, \"s_b\": %.6f, \"ms_per_iter\": %.4f, \"H\": %.17g}\n",
               tsc_opt_method_name(methods[k]), threads_g, d.c.n, d.r.m, a.iterations, b.iterations,
               a.seconds, b.seconds,
               1e3 * (b.seconds - a.seconds) / (double)(b.iterations - a.iterations), b.H_s);
    }
    free(d.buf);
    return 0;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int global(size_t n, size_t m, int reps)
{
    static double px[4] = {1.0, 0.5, 1.5, 0.5}, py[4] = {2.0, 1.5, 0.5, 0.5};
    static double sp[4] = {0.5, 0.6, 0.7, 0.8};
    double *x = malloc(n * sizeof *x), *y = malloc(n * sizeof *y);
    double *ms = malloc((size_t)reps * sizeof *ms);
    uint64_t s = 12345;
    for (size_t j = 0; j < n; j++) {
        s = s * 6364136223846793005u + 1442695040888963407u;
        x[j] = 10.0 * (double)(s >> 11) * 0x1p-53;
        s = s * 6364136223846793005u + 1442695040888963407u;
        y[j] = 10.0 * (double)(s >> 11) * 0x1p-53;
    }
    data_t d = {{n, x, y, NULL}, {m, px, py, sp}, NULL};
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, TSC_OPT_GLOBAL);
    cfg.threads = threads_g;
    double H = 0.0;
    for (int k = 0; k < reps; k++) {
        cfg.seed = (uint64_t)k + 1u;
        const timing_t t = solve_timed(&cfg, &d);
        ms[k] = 1e3 * t.seconds;
        H += t.H_s / (double)reps;
    }
    qsort(ms, (size_t)reps, sizeof *ms, cmp_double);
    printf("{\"method\": \"global\", \"threads\": %u, \"n\": %zu, \"m\": %zu, \"restarts\": %u, "
           "\"reps\": %d, \"ms_median\": %.3f, \"ms_max\": %.3f, \"H_mean\": %.17g}\n",
           threads_g, n, m, cfg.restarts, reps, ms[reps / 2], ms[reps - 1], H);
    free(x);
    free(y);
    free(ms);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 6) {
        threads_g = (uint32_t)atoi(argv[5]);
        argc = threads_g >= 1u && threads_g <= 64u ? 5 : 0;
    }
    if (argc == 5 && strcmp(argv[1], "lloyd") == 0) {
        return lloyd(argv[2], (uint32_t)atoi(argv[3]), (uint32_t)atoi(argv[4]));
    }
    if (argc == 5 && strcmp(argv[1], "global") == 0 && atoi(argv[3]) >= 1 &&
        atoi(argv[3]) <= 4 && atoi(argv[4]) >= 1) {
        return global((size_t)atol(argv[2]), (size_t)atoi(argv[3]), atoi(argv[4]));
    }
    fprintf(stderr, "usage: opt_speed lloyd DATA K1 K2 [THREADS] | opt_speed global N M REPS "
                    "[THREADS]\n");
    return 2;
}
