/* bench-reg: the paper's eq. 16 as printed against our fixed-time regulator, on the same
 * seeded random targets, with Kobuki limits. Prints arrival rates, path length over the
 * relaxed-Dubins bound, and the cost of one regulator step (ours over the paper's, same run). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>

#include "core/tsc_dubins.h"
#include "core/tsc_reg.h"
#include "reg_sim.h"

#define N_CASES 10000
#define SEED 0x7C5C2023u
#define DT_S 0.01               /* the node's default 100 Hz loop */
#define ARRIVE_OP_M 0.02        /* operational arrival radius */
#define ARRIVE_PRECISE_M 0.001  /* radius for the path-length ratio */

typedef struct {
    reg_sim_pose_t start;
    double tx_m, ty_m;
} bench_case_t;

typedef struct {
    int arrived_op;
    int arrived_precise;
    double *ratio;  /* one per precise arrival */
    int n_ratio;
    double worst_rho_m, worst_alpha_rad;
} bench_row_t;

static const double PI = 3.14159265358979323846;

static void make_cases(bench_case_t *c, int n)
{
    uint64_t seed = SEED;
    for (int i = 0; i < n; i++) {
        const double rho = reg_sim_uniform(&seed, 0.05, 5.0);
        const double bearing = reg_sim_uniform(&seed, -PI, PI);
        c[i].start.x_m = reg_sim_uniform(&seed, -5.0, 5.0);
        c[i].start.y_m = reg_sim_uniform(&seed, -5.0, 5.0);
        c[i].start.theta_rad = reg_sim_uniform(&seed, -PI, PI);
        c[i].tx_m = c[i].start.x_m + rho * cos(bearing);
        c[i].ty_m = c[i].start.y_m + rho * sin(bearing);
    }
}

static tsc_reg_params_t params(float speed_m_s, tsc_reg_law_t law, float arrival_m)
{
    return (tsc_reg_params_t){.p = TSC_REG_DEFAULT_P, .q = TSC_REG_DEFAULT_Q,
                              .k = TSC_REG_DEFAULT_K, .eta = TSC_REG_DEFAULT_ETA,
                              .speed_m_s = speed_m_s, .omega_max_rad_s = 0.0f,
                              .arrival_radius_m = arrival_m, .profile = TSC_PROFILE_KOBUKI,
                              .law = law};
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double bound_m(const bench_case_t *c, float r_min_m)
{
    const tsc_pose_t p = {(float)c->start.x_m, (float)c->start.y_m, (float)c->start.theta_rad};
    const tsc_point_t t = {(float)c->tx_m, (float)c->ty_m};
    return (double)tsc_dubins_pose_to_point_m(&p, t, r_min_m);
}

/* A progress line on stderr while a row runs, only on a terminal (pipes and logs stay clean). */
static bool progress_on;

static void progress(const char *law, float speed, int done)
{
    if (progress_on) {
        if (done < N_CASES) {
            fprintf(stderr, "\rbench-reg: %s at %.1f m/s, target %d of %d\033[K", law,
                    (double)speed, done, N_CASES);
        } else {
            fputs("\r\033[K", stderr);
        }
        fflush(stderr);
    }
}

static void run_row(const bench_case_t *cases, float speed, tsc_reg_law_t law, const char *name,
                    bench_row_t *row)
{
    const tsc_reg_params_t op = params(speed, law, (float)ARRIVE_OP_M);
    const tsc_reg_params_t precise = params(speed, law, (float)ARRIVE_PRECISE_M);
    const float r_min = speed / tsc_reg_omega_max_rad_s(TSC_PROFILE_KOBUKI, speed, 0.0f);
    double worst = 0.0;
    for (int i = 0; i < N_CASES; i++) {
        if (i % 250 == 0) {
            progress(name, speed, i);
        }
        const bench_case_t *c = &cases[i];
        const double bound = bound_m(c, r_min);
        /* Cap: three times the bound plus two turning circles and a metre. */
        const double cap = 3.0 * bound + 4.0 * PI * (double)r_min + 1.0;
        reg_sim_result_t r = reg_sim_run(&op, c->start, c->tx_m, c->ty_m, DT_S, cap,
                                         REG_SIM_ARRIVE_TICK, ARRIVE_OP_M);
        row->arrived_op += r.arrived;
        r = reg_sim_run(&precise, c->start, c->tx_m, c->ty_m, DT_S, cap, REG_SIM_ARRIVE_CLOSEST,
                        ARRIVE_PRECISE_M);
        if (!r.arrived) {
            continue;
        }
        row->arrived_precise++;
        /* The last (at most 1 mm) straight to the point is counted as well. */
        const double ratio = (r.length_m + r.miss_m) / bound;
        row->ratio[row->n_ratio++] = ratio;
        if (ratio > worst) {
            worst = ratio;
            const double dx = c->tx_m - c->start.x_m, dy = c->ty_m - c->start.y_m;
            row->worst_rho_m = hypot(dx, dy);
            row->worst_alpha_rad = remainder(atan2(dy, dx) - c->start.theta_rad, 2.0 * PI);
        }
    }
    progress(name, speed, N_CASES);
}

static void print_row(float speed, const char *name, bench_row_t *row)
{
    double sum = 0.0;
    for (int i = 0; i < row->n_ratio; i++) {
        sum += row->ratio[i];
    }
    qsort(row->ratio, (size_t)row->n_ratio, sizeof row->ratio[0], cmp_double);
    const int n = row->n_ratio;
    const double mean = n ? sum / n : (double)NAN;
    const double p95 = n ? row->ratio[(int)ceil(0.95 * n) - 1] : (double)NAN;
    const double mx = n ? row->ratio[n - 1] : (double)NAN, mn = n ? row->ratio[0] : (double)NAN;
    printf("%5.2f  %-10s  %7.2f%%  %7.2f%%  %7.4f %7.4f %7.4f %7.4f   (%.3f m, %+.3f rad)\n",
           (double)speed, name, 100.0 * row->arrived_op / N_CASES,
           100.0 * row->arrived_precise / N_CASES, mean, p95, mx, mn, row->worst_rho_m,
           row->worst_alpha_rad);
}

/* Mean wall time of one tsc_reg_step from the case starts (states started beforehand);
 * the best of several passes, so other load on the machine does not count. */
static double step_ns(const bench_case_t *cases, tsc_reg_law_t law)
{
    static tsc_reg_state_t st[N_CASES];
    static tsc_pose_t pose[N_CASES];
    const tsc_reg_params_t prm = params(0.5f, law, (float)ARRIVE_OP_M);
    for (int i = 0; i < N_CASES; i++) {
        pose[i] = (tsc_pose_t){(float)cases[i].start.x_m, (float)cases[i].start.y_m,
                               (float)cases[i].start.theta_rad};
        tsc_reg_start(&st[i], &prm, &pose[i],
                      (tsc_point_t){(float)cases[i].tx_m, (float)cases[i].ty_m});
    }
    volatile float sink = 0.0f;
    double best = (double)INFINITY;
    for (int pass = 0; pass < 20; pass++) {
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (int i = 0; i < N_CASES; i++) {
            tsc_reg_out_t out;
            tsc_reg_step(&st[i], &prm, &pose[i], (float)DT_S, &out);
            sink += out.omega_rad_s;
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        const double ns =
            (double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec);
        best = fmin(best, ns / N_CASES);
    }
    (void)sink;
    return best;
}

int main(void)
{
    static bench_case_t cases[N_CASES];
    static double ratios[N_CASES];
    make_cases(cases, N_CASES);
    progress_on = isatty(STDERR_FILENO) != 0;
    const tsc_reg_params_t shown = params(0.5f, TSC_REG_LAW_FIXED_TIME, (float)ARRIVE_OP_M);
    printf("bench-reg: %d random targets (seed 0x%X): rho0 uniform in [0.05, 5] m, bearing and "
           "heading uniform.\n", N_CASES, SEED);
    printf("Kobuki limits, %.0f Hz loop, exact arcs between ticks; p=%.2f q=%.2f k=%.2f "
           "eta=%.2f.\n", 1.0 / DT_S, (double)shown.p, (double)shown.q, (double)shown.k,
           (double)shown.eta);
    printf("paper: eq. 16 as printed, plain saturation (alpha^(2p-1) by powf: NaN for "
           "alpha < 0, clamped to -omega_max); fixed-time: ours (tsc_reg.h).\n");
    printf("arrive@%.0fmm: tsc_reg_arrived() on each loop tick, as the node checks (arrival "
           "radius %.2f m).\n", ARRIVE_OP_M * 1e3, ARRIVE_OP_M);
    printf("arrive@%.0fmm and ratio: arrival radius %.3f m, closest approach on the arc; ratio = "
           "(path length to it + its distance to the target) / relaxed-Dubins length to the "
           "target point, over the runs that arrive.\n",
           ARRIVE_PRECISE_M * 1e3, ARRIVE_PRECISE_M);
    printf("Cap: 3 x bound + 4 pi r_min + 1 m of path.\n\n");
    printf("speed  law         arrive@20mm arrive@1mm  ratio: mean   p95     max     min    "
           "worst (rho0, alpha0)\n");
    const float speeds[2] = {0.2f, 0.5f};
    const tsc_reg_law_t laws[2] = {TSC_REG_LAW_PAPER, TSC_REG_LAW_FIXED_TIME};
    const char *names[2] = {"paper", "fixed-time"};
    for (int s = 0; s < 2; s++) {
        for (int l = 0; l < 2; l++) {
            bench_row_t row = {.ratio = ratios};
            run_row(cases, speeds[s], laws[l], names[l], &row);
            print_row(speeds[s], names[l], &row);
        }
    }
    const double paper_ns = step_ns(cases, TSC_REG_LAW_PAPER);
    const double ours_ns = step_ns(cases, TSC_REG_LAW_FIXED_TIME);
    printf("\nstep cost on this host (best of 20 passes over the %d starts): paper %.1f ns, "
           "fixed-time %.1f ns, ratio %.2f\n", N_CASES, paper_ns, ours_ns, ours_ns / paper_ns);
    return 0;
}
