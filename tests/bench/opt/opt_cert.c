/* Certificate benchmark (driven by bench_opt.py): on seeded uniform instances with the paper's
 * robots (start positions, speeds 0.5-0.8 m/s; tests/eval/eval_base.h), the default global
 * search, then the certificate of its plan within BUDGET seconds, both timed in this run.
 *
 *   opt_cert N TRIALS BUDGET_S THREADS [TOL]   instance k (0-based) has N clients uniform in
 *                                        10 m x 10 m from seed 1 + k (eval_uniform_clients);
 *                                        TOL: the gap that counts as proven (default 1e-6)
 * Prints one JSON object per instance, then a summary line. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "eval_base.h"
#include "opt/tsc_opt.h"
#include "opt/tsc_opt_cert.h"

#define MAX_N 5000

static double now_s(void *ctx)
{
    (void)ctx;
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    const bool ok = argc == 5 || argc == 6;
    const int n = ok ? atoi(argv[1]) : 0, trials = ok ? atoi(argv[2]) : 0;
    const double budget = ok ? atof(argv[3]) : 0.0;
    const int threads = ok ? atoi(argv[4]) : 0;
    const double tol = argc == 6 ? atof(argv[5]) : 1e-6;
    if (n < 1 || n > MAX_N || trials < 1 || !(budget > 0.0) || threads < 1 || threads > 64 ||
        !(tol > 0.0 && tol <= 0.1)) {
        fprintf(stderr, "usage: opt_cert N TRIALS BUDGET_S THREADS [TOL]\n");
        return 2;
    }
    static double x[MAX_N], y[MAX_N];
    static uint32_t assign[MAX_N];
    double *t_cert = malloc((size_t)trials * sizeof *t_cert);
    double *t_glob = malloc((size_t)trials * sizeof *t_glob);
    double worst = 0.0;
    int proven = 0, improved = 0;
    for (int k = 0; k < trials; k++) {
        eval_uniform_clients(1u + (uint64_t)k, (size_t)n, 10.0, x, y);
        const tsc_opt_clients_t c = {(size_t)n, x, y, NULL};
        const tsc_opt_robots_t r = {EVAL_PAPER_M, eval_paper_x0_m, eval_paper_y0_m,
                                    eval_paper_speed_m_s};
        tsc_opt_config_t cfg;
        tsc_opt_config_default(&cfg, TSC_OPT_GLOBAL);
        cfg.seed = 1u + (uint64_t)k;
        cfg.threads = (uint32_t)threads;
        const size_t ws = tsc_opt_work_size(&cfg, c.n, r.m);
        void *work = malloc(ws);
        double fx[EVAL_PAPER_M], fy[EVAL_PAPER_M];
        size_t count[EVAL_PAPER_M];
        tsc_opt_result_t res = {fx, fy, NULL, NULL, NULL, assign, count, 0, 0, 0.0, 0.0, 0.0, false};
        const double t0 = now_s(NULL);
        if (work == NULL || tsc_opt_solve(&cfg, &c, &r, work, ws, &res) != TSC_OPT_OK) {
            fprintf(stderr, "opt_cert: global failed\n");
            return 1;
        }
        t_glob[k] = now_s(NULL) - t0;
        free(work);
        tsc_opt_cert_config_t cc;
        tsc_opt_cert_config_default(&cc);
        cc.budget_s = budget;
        cc.clock = now_s;
        cc.threads = (uint32_t)threads;
        cc.tol_rel = tol;
        tsc_opt_cert_result_t cr;
        if (tsc_opt_cert_run(&cc, &c, &r, fx, fy, NULL, NULL, &cr) != TSC_OPT_CERT_OK) {
            fprintf(stderr, "opt_cert: certificate failed\n");
            return 1;
        }
        t_cert[k] = cr.time_s;
        worst = cr.gap > worst ? cr.gap : worst;
        proven += cr.proven_optimal;
        improved += cr.improved;
        printf("{\"n\": %d, \"seed\": %d, \"H_global\": %.17g, \"H\": %.17g, \"lower_bound\": %.17g, "
               "\"gap\": %.6g, \"proven_optimal\": %s, \"improved\": %s, \"iterations\": %u, "
               "\"lp_solves\": %u, \"columns\": %zu, \"nodes\": %zu, \"boxes\": %llu, "
               "\"cert_s\": %.4f, \"global_s\": %.4f}\n",
               n, k + 1, res.H_s, cr.H_s, cr.lower_bound_s, cr.gap,
               cr.proven_optimal ? "true" : "false", cr.improved ? "true" : "false", cr.iterations,
               cr.lp_solves, cr.columns, cr.nodes, (unsigned long long)cr.boxes, cr.time_s,
               t_glob[k]);
    }
    qsort(t_cert, (size_t)trials, sizeof *t_cert, cmp_double);
    qsort(t_glob, (size_t)trials, sizeof *t_glob, cmp_double);
    printf("{\"summary\": true, \"n\": %d, \"m\": %u, \"trials\": %d, \"budget_s\": %g, "
           "\"tol\": %g, \"threads\": %d, \"proven\": %d, \"improved\": %d, \"worst_gap\": %.6g, "
           "\"cert_s_median\": %.4f, \"cert_s_max\": %.4f, \"global_s_median\": %.4f}\n",
           n, EVAL_PAPER_M, trials, budget, tol, threads, proven, improved, worst,
           t_cert[trials / 2], t_cert[trials - 1], t_glob[trials / 2]);
    free(t_cert);
    free(t_glob);
    return 0;
}
