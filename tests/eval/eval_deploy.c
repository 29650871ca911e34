/* Deployment evaluation (RESULTS.md section 5): paper mode against direct mode through the
 * in-process simulator (host/sim), one CSV row per instance and mode (stdout).
 *
 *   eval_deploy fig4|fig6 INSTANCES SEED0
 *
 * fig4: 200 clients uniform in 10 m x 10 m, the paper's 4 robots (starts, 0.5-0.8 m/s),
 *       ideal unicycle bases turning at most pi rad/s. fig6: 50 clients in 3 m x 3 m, 2
 *       Kobukis from (0.15, 0.75) and (0.36, 0.05) at 0.15 and 0.2 m/s. Every robot starts
 *       heading pi/4. Instance k: clients from seed SEED0 + k (eval_uniform_clients); direct
 *       mode's global search is seeded with it too. Dispatcher defaults otherwise (paper mode:
 *       method paper; direct mode: method global).
 * Per run, from the true H sampled every 0.1 s (t = 0: the dispatcher's start, robots at rest):
 *   deployed_s   the dispatcher's deployment report; first_wp_s its first waypoint
 *   H_final_s    H at the true final positions
 *   t1_s         time from the first waypoint until H stays within 1% of H_final_s
 *   int_H_s2     integral of H from t = 0 to the instance's horizon T, the later of the two
 *                modes' deployments (H held at its final value after a run's deployment) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "eval_base.h"
#include "sim/tsc_sim.h"

#define MAX_N 200u
#define MAX_M 4u
#define HEADING_RAD 0.785398

typedef struct {
    const char *name;
    size_t n, m;
    double size_m;
    tsc_profile_t profile;
    double x[MAX_M], y[MAX_M], v[MAX_M];
} setting_t;

static const setting_t SETTINGS[] = {
    {"fig4", 200u, 4u, 10.0, TSC_PROFILE_UNICYCLE,
     {1.0, 0.5, 1.5, 0.5}, {2.0, 1.5, 0.5, 0.5}, {0.5, 0.6, 0.7, 0.8}},
    {"fig6", 50u, 2u, 3.0, TSC_PROFILE_KOBUKI, {0.15, 0.36}, {0.75, 0.05}, {0.15, 0.2}},
};

typedef struct {
    bool ok;
    double first_wp_s, deployed_s, H_final_s, t1_s;
    double *t, *H; /* samples */
    size_t k;
} run_t;

static run_t run(const setting_t *st, tsc_dispatch_mode_t mode, const tsc_dispatch_clients_t *c,
                 uint64_t seed)
{
    tsc_sim_config_t cfg;
    tsc_sim_config_default(&cfg);
    cfg.profile = st->profile;
    cfg.dsp.mode = mode;
    cfg.dsp.profile = (int)(st->profile == TSC_PROFILE_KOBUKI ? TSC_WIRE_PROFILE_KOBUKI
                                                              : TSC_WIRE_PROFILE_UNICYCLE);
    tsc_opt_config_default(&cfg.dsp.opt, mode == TSC_DISPATCH_MODE_PAPER ? TSC_OPT_PAPER
                                                                    : TSC_OPT_GLOBAL);
    cfg.dsp.opt.seed = seed;
    tsc_sim_robot_t robots[MAX_M];
    for (size_t i = 0; i < st->m; i++) {
        robots[i] = (tsc_sim_robot_t){.node_id = (uint8_t)(i + 1u), .x_m = st->x[i], .y_m = st->y[i],
                                      .theta_rad = HEADING_RAD, .speed_m_s = st->v[i]};
    }
    char err[256];
    tsc_sim_t *s = tsc_sim_new(&cfg, c, robots, st->m, err, sizeof err);
    if (s == NULL) {
        fprintf(stderr, "eval_deploy: %s\n", err);
        exit(1);
    }
    run_t r = {0};
    r.ok = tsc_sim_run(s) == 0;
    const tsc_sim_stats_t ss = tsc_sim_stats(s);
    double px[MAX_M], py[MAX_M];
    r.first_wp_s = ss.first_wp_s;
    r.deployed_s = ss.deployed_s;
    r.H_final_s = tsc_sim_final(s, px, py, NULL, NULL);
    r.k = tsc_sim_samples(s);
    r.t = malloc(r.k * sizeof r.t[0]);
    r.H = malloc(r.k * sizeof r.H[0]);
    if (r.t == NULL || r.H == NULL) {
        fprintf(stderr, "eval_deploy: out of memory\n");
        exit(1);
    }
    r.t1_s = 0.0;
    for (size_t k = 0; k < r.k; k++) {
        const tsc_sim_sample_t sm = tsc_sim_sample(s, k);
        r.t[k] = sm.t_s;
        r.H[k] = sm.H_s;
        if (sm.H_s > 1.01 * r.H_final_s) {
            r.t1_s = (k + 1u < r.k ? tsc_sim_sample(s, k + 1u).t_s : sm.t_s) - r.first_wp_s;
        }
    }
    tsc_sim_free(s);
    return r;
}

/* Trapezoidal integral of the samples over [0, T], the last value held beyond them. */
static double integral(const run_t *r, double T)
{
    double sum = r->k > 0u ? r->t[0] * r->H[0] : 0.0;
    for (size_t k = 1; k < r->k && r->t[k - 1u] < T; k++) {
        const double t1 = fmin(r->t[k], T);
        sum += 0.5 * (r->H[k - 1u] + r->H[k]) * (t1 - r->t[k - 1u]);
    }
    if (r->k > 0u && r->t[r->k - 1u] < T) {
        sum += r->H[r->k - 1u] * (T - r->t[r->k - 1u]);
    }
    return sum;
}

static void row(const setting_t *st, uint64_t seed, const char *mode, const run_t *r, double T)
{
    printf("%s,%llu,%s,%d,%.3f,%.3f,%.6f,%.6f,%.3f,%.3f\n", st->name, (unsigned long long)seed,
           mode, r->ok, r->first_wp_s, r->deployed_s, r->H_final_s, r->H_final_s / (double)st->n,
           r->t1_s, integral(r, T));
}

int main(int argc, char **argv)
{
    const setting_t *st = NULL;
    for (size_t i = 0; argc == 4 && i < sizeof SETTINGS / sizeof SETTINGS[0]; i++) {
        st = strcmp(argv[1], SETTINGS[i].name) == 0 ? &SETTINGS[i] : st;
    }
    const long instances = argc == 4 ? atol(argv[2]) : 0;
    if (st == NULL || instances < 1) {
        fprintf(stderr, "usage: eval_deploy fig4|fig6 INSTANCES SEED0\n");
        return 2;
    }
    const uint64_t seed0 = strtoull(argv[3], NULL, 0);
    static double x[MAX_N], y[MAX_N], w[MAX_N];
    puts("setting,seed,mode,ok,first_wp_s,deployed_s,H_final_s,mean_arrival_s,t1_s,int_H_s2");
    for (long k = 0; k < instances; k++) {
        const uint64_t seed = seed0 + (uint64_t)k;
        eval_uniform_clients(seed, st->n, st->size_m, x, y);
        for (size_t j = 0; j < st->n; j++) {
            w[j] = 1.0;
        }
        const tsc_dispatch_clients_t c = {st->n, st->n, x, y, w};
        run_t p = run(st, TSC_DISPATCH_MODE_PAPER, &c, seed);
        run_t d = run(st, TSC_DISPATCH_MODE_DIRECT, &c, seed);
        const double T = fmax(p.ok ? p.deployed_s : p.t[p.k - 1u], d.ok ? d.deployed_s : d.t[d.k - 1u]);
        row(st, seed, "paper", &p, T);
        row(st, seed, "direct", &d, T);
        free(p.t);
        free(p.H);
        free(d.t);
        free(d.H);
    }
    return 0;
}
