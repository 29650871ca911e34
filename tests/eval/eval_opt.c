/* Optimizer evaluations on seeded uniform instances, one CSV row per instance (stdout).
 *
 *   eval_opt fig5 TRIALS SEED0 N SIZE_M     the paper's Fig. 5 comparison (RESULTS.md section 1)
 *   eval_opt lemma1 TRIALS SEED0 N SIZE_M   does the mean update raise H? (section 4)
 *   eval_opt cert TRIALS SEED0 N SIZE_M     each instance's certified lower bound on H
 *
 * Instance k (0-based) has N clients uniform in [0, SIZE_M)^2 from seed SEED0 + k
 * (eval_uniform_clients) and the paper's 4 robots (start positions, speeds 0.5-0.8 m/s).
 * fig5: the mean arrival time H / total weight (s; the instances have unit weights, so H / N)
 *   of every method from the paper's start positions:
 *   gradient (eval_gradient), kmeans (eval_kmeans, then H with the speeds), paper, exact and
 *   global (tsc_opt, defaults; global seeded with the instance's seed).
 * cert: global's plan (seeded with the instance's seed) certified by tsc_opt_cert without a
 *   clock (so the run is the same on every machine: it stops when proven, after 100,000 pricing
 *   rounds or when the branch and price is exhausted), and H of paper, exact and global from the
 *   paper's start positions, to be set against the bound; cert_s is the certificate's wall time.
 * lemma1: the paper's mean iteration (tsc_opt paper, up to 1000 updates) and its H after
 *   each update; a rise is H_{k+1} > H_k (1 + 1e-12), the slack keeping rounding out. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "eval_base.h"
#include "opt/tsc_opt_cert.h"

#define MAX_N 100000u
#define LEMMA_MAX_ITER 1000u
#define RISE_SLACK 1e-12

static double cx[MAX_N], cy[MAX_N];
static uint32_t assign_buf[MAX_N];

/* tsc_opt_solve from (sx, sy); returns H and the result's counters via *res_out. */
static double solve(const tsc_opt_config_t *cfg, const tsc_opt_clients_t *c, const double *sx,
                    const double *sy, double *trace, tsc_opt_result_t *res_out)
{
    static unsigned char work[1u << 22];
    static double wx[LEMMA_MAX_ITER * EVAL_PAPER_M], wy[LEMMA_MAX_ITER * EVAL_PAPER_M];
    static double tr[LEMMA_MAX_ITER];
    double fx[EVAL_PAPER_M], fy[EVAL_PAPER_M];
    size_t count[EVAL_PAPER_M];
    const tsc_opt_robots_t r = {EVAL_PAPER_M, sx, sy, eval_paper_speed_m_s};
    tsc_opt_result_t res = {fx, fy, wx, wy, trace != NULL ? trace : tr, assign_buf, count,
                            0, 0, 0.0, 0.0, 0.0, false};
    if (tsc_opt_rows(cfg) > LEMMA_MAX_ITER ||
        tsc_opt_solve(cfg, c, &r, work, sizeof work, &res) != TSC_OPT_OK) {
        fprintf(stderr, "eval_opt: tsc_opt_solve failed\n");
        exit(1);
    }
    if (res_out != NULL) {
        *res_out = res;
    }
    return res.H_s;
}

static double method_H(tsc_opt_method_t method, const tsc_opt_clients_t *c, uint64_t seed)
{
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, method);
    cfg.seed = seed;
    return solve(&cfg, c, eval_paper_x0_m, eval_paper_y0_m, NULL, NULL);
}

static void fig5_row(const tsc_opt_clients_t *c, uint64_t seed)
{
    const tsc_opt_robots_t r = {EVAL_PAPER_M, eval_paper_x0_m, eval_paper_y0_m,
                                eval_paper_speed_m_s};
    double gx[EVAL_PAPER_M], gy[EVAL_PAPER_M], kx[EVAL_PAPER_M], ky[EVAL_PAPER_M];
    memcpy(gx, eval_paper_x0_m, sizeof gx);
    memcpy(gy, eval_paper_y0_m, sizeof gy);
    memcpy(kx, eval_paper_x0_m, sizeof kx);
    memcpy(ky, eval_paper_y0_m, sizeof ky);
    const eval_grad_stats_t g = eval_gradient(c, &r, gx, gy, assign_buf);
    const uint32_t k_iter = eval_kmeans(c, EVAL_PAPER_M, kx, ky, 1000u);
    const double hk = tsc_opt_cost(c, &r, kx, ky, NULL, NULL);
    const double n = (double)c->n;
    printf("%llu,%.9f,%.9f,%.9f,%.9f,%.9f,%u,%u,%u\n", (unsigned long long)seed, g.H_s / n,
           hk / n, method_H(TSC_OPT_PAPER, c, seed) / n, method_H(TSC_OPT_EXACT, c, seed) / n,
           method_H(TSC_OPT_GLOBAL, c, seed) / n, g.steps, g.rejected, k_iter);
}

static void lemma1_row(const tsc_opt_clients_t *c, uint64_t seed)
{
    static double trace[LEMMA_MAX_ITER];
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, TSC_OPT_PAPER);
    cfg.max_iter = LEMMA_MAX_ITER;
    tsc_opt_result_t res;
    (void)solve(&cfg, c, eval_paper_x0_m, eval_paper_y0_m, trace, &res);
    double prev = res.H_start_s, min_H = res.H_start_s, max_rel = 0.0, sum_rel = 0.0;
    unsigned rises = 0;
    for (uint32_t k = 0; k < res.iterations; k++) {
        const double rel = (trace[k] - prev) / prev;
        if (trace[k] > prev * (1.0 + RISE_SLACK)) {
            rises++;
            sum_rel += rel;
            max_rel = rel > max_rel ? rel : max_rel;
        }
        min_H = trace[k] < min_H ? trace[k] : min_H;
        prev = trace[k];
    }
    printf("%llu,%u,%d,%u,%.9e,%.9e,%.9f,%.9f,%.9f\n", (unsigned long long)seed, res.iterations,
           res.converged, rises, max_rel, sum_rel, res.H_start_s, res.H_s, min_H);
}

static double wall_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void cert_row(const tsc_opt_clients_t *c, uint64_t seed)
{
    const tsc_opt_robots_t r = {EVAL_PAPER_M, eval_paper_x0_m, eval_paper_y0_m,
                                eval_paper_speed_m_s};
    static unsigned char work[1u << 22];
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, TSC_OPT_GLOBAL);
    cfg.seed = seed;
    double px[EVAL_PAPER_M], py[EVAL_PAPER_M];
    size_t count[EVAL_PAPER_M];
    tsc_opt_result_t res = {px, py, NULL, NULL, NULL, assign_buf, count, 0, 0, 0.0, 0.0, 0.0,
                            false};
    if (tsc_opt_solve(&cfg, c, &r, work, sizeof work, &res) != TSC_OPT_OK) {
        fprintf(stderr, "eval_opt: tsc_opt_solve failed\n");
        exit(1);
    }
    const double Hg = res.H_s;
    tsc_opt_cert_config_t cc;
    tsc_opt_cert_config_default(&cc);
    cc.max_iter = 100000u;
    tsc_opt_cert_result_t cr;
    const double t0 = wall_s();
    if (tsc_opt_cert_run(&cc, c, &r, px, py, NULL, NULL, &cr) != TSC_OPT_CERT_OK) {
        fprintf(stderr, "eval_opt: tsc_opt_cert_run failed\n");
        exit(1);
    }
    const double t = wall_s() - t0;
    printf("%llu,%.12g,%.12g,%d,%zu,%u,%.4f,%.12g,%.12g,%.12g\n", (unsigned long long)seed,
           cr.lower_bound_s, cr.H_s, cr.proven_optimal, cr.nodes, cr.iterations, t, Hg,
           method_H(TSC_OPT_EXACT, c, seed), method_H(TSC_OPT_PAPER, c, seed));
}

int main(int argc, char **argv)
{
    const bool fig5 = argc == 6 && strcmp(argv[1], "fig5") == 0;
    const bool lemma1 = argc == 6 && strcmp(argv[1], "lemma1") == 0;
    const bool cert = argc == 6 && strcmp(argv[1], "cert") == 0;
    const long trials = argc == 6 ? atol(argv[2]) : 0;
    const unsigned long long seed0 = argc == 6 ? strtoull(argv[3], NULL, 0) : 0;
    const long n = argc == 6 ? atol(argv[4]) : 0;
    const double size = argc == 6 ? atof(argv[5]) : 0.0;
    if ((!fig5 && !lemma1 && !cert) || trials < 1 || n < 1 || n > (long)MAX_N || !(size > 0.0)) {
        fprintf(stderr, "usage: eval_opt fig5|lemma1|cert TRIALS SEED0 N SIZE_M\n");
        return 2;
    }
    puts(fig5 ? "seed,gradient,kmeans,paper,exact,global,gradient_steps,gradient_rejected,"
                "kmeans_updates"
         : cert ? "seed,lower_bound_s,H_best_s,proven,nodes,rounds,cert_s,H_global_s,H_exact_s,"
                  "H_paper_s"
                : "seed,iterations,converged,rises,max_rise_rel,sum_rise_rel,H_start_s,H_final_s,"
                  "H_min_s");
    for (long k = 0; k < trials; k++) {
        const uint64_t seed = seed0 + (uint64_t)k;
        eval_uniform_clients(seed, (size_t)n, size, cx, cy);
        const tsc_opt_clients_t c = {(size_t)n, cx, cy, NULL};
        if (fig5) {
            fig5_row(&c, seed);
        } else if (cert) {
            cert_row(&c, seed);
        } else {
            lemma1_row(&c, seed);
        }
    }
    return 0;
}
