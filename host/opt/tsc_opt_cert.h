/* Certificate of a plan: a proven lower bound on the optimal H, by column generation on the
 * set-covering relaxation (the exact approach to the planar multi-source Weber problem; du
 * Merle, Villeneuve, Desrosiers and Hansen 1999, "Stabilized column generation").
 *
 * Columns are (robot speed class k, client set S) costing M(S) / lambda_k, where M(S) =
 * min_p sum_{j in S} w_j |x_j - p| (the weighted geometric median, tsc_opt_median). The master
 * LP covers every client at least once with at most count_k columns of class k (robots of
 * equal speed are one class). For any duals pi >= 0,
 *     L(pi) = sum_j pi_j - sum_k count_k max_p g_k(p),
 *     g_k(p) = sum_j max(0, pi_j - w_j |x_j - p| / lambda_k),
 * is a lower bound on every plan's H, whatever the LP has converged to: each robot's cluster
 * costs at least sum_{j in cluster} pi_j - g_k(p_i). The pricing maximises each g_k over the
 * plane by branch and bound over squares (big square small square), so it returns a proven
 * upper bound on max g_k and L stays valid when the search is cut short by the budget. The
 * duals start from the plan (subgradient rounds), then the LP's, stabilized by a box around
 * the best duals and smoothed (Wentges: price at alpha pi_best + (1 - alpha) pi_LP). Where the
 * relaxation's optimum stays below H, the restricted master's integer program (CBC, cut off at
 * H) looks for a better plan and branch and price (on "class k serves client j" or not)
 * raises the bound; a better plan found, polished by exact, replaces the caller's.
 *
 * The LP and integer programs are COIN-OR CLP's and CBC's (libraries); the pricing, the
 * stabilization and the branching are this module's. Pure: no I/O, no clock of its own (the
 * caller passes one for the budget). Allocates with malloc; with threads > 1 it starts helper
 * threads for the pricing rounds (tsc_opt_par.h). CLP and CBC are used from the calling
 * thread only. Failures inside CLP or CBC are theirs (an out-of-memory there ends the
 * process); everything else is reported by status. */
#ifndef TSC_OPT_CERT_H
#define TSC_OPT_CERT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "opt/tsc_opt.h"

#define TSC_OPT_CERT_MAX_CLIENTS 20000u /* the pool and the LP grow with n: beyond, refused */

typedef enum {
    TSC_OPT_CERT_OK = 0,
    TSC_OPT_CERT_EINVAL = -1, /* bad argument (see tsc_opt_cert_run) */
    TSC_OPT_CERT_ENOMEM = -2, /* an allocation failed (nothing written but the duals' copy) */
    TSC_OPT_CERT_ETOOBIG = -3 /* more than TSC_OPT_CERT_MAX_CLIENTS clients */
} tsc_opt_cert_status_t;

/* Monotonic clock in seconds; called from the pricing threads too, so it must be
 * thread-safe. */
typedef double (*tsc_opt_clock_fn_t)(void *ctx);

typedef struct {
    double budget_s;          /* time allowed on `clock` (> 0); ignored without a clock */
    tsc_opt_clock_fn_t clock; /* NULL: no time limit, max_iter alone stops */
    void *clock_ctx;
    uint32_t max_iter;        /* pricing rounds allowed (>= 1) */
    uint32_t threads;         /* pricing threads (1..TSC_OPT_PAR_MAX_THREADS) */
    double smoothing;         /* Wentges alpha in [0, 1) */
    double tol_rel;           /* proven optimal when H <= LB (1 + tol_rel); in (0, 0.1] */
    bool improve;             /* search the columns for a better plan (else the plan is kept) */
} tsc_opt_cert_config_t;

typedef struct {
    double lower_bound_s; /* proven: no plan has H below it (>= 0) */
    double H_s;           /* H of the plan returned (the caller's or the better one) */
    double gap;           /* H / lower_bound - 1 (0 if H <= lower_bound, infinite if LB is 0) */
    bool proven_optimal;  /* gap <= tol_rel */
    bool improved;        /* the positions were replaced by a better plan */
    bool lp_converged;    /* the master LP reached its optimum: the rest of the gap (if any)
                             is the relaxation's, which only branching could close */
    uint32_t iterations;  /* pricing rounds */
    uint32_t lp_solves;
    size_t columns;       /* columns generated (the plan's clusters included) */
    size_t nodes;         /* branch-and-price nodes processed (0: the root LP sufficed) */
    uint64_t boxes;       /* squares the pricing bounded */
    double time_s;        /* on the clock (0 without one) */
} tsc_opt_cert_result_t;

/* Defaults: budget 2 s, no clock, max_iter 1,000,000, 1 thread, alpha 0.8, tol 1e-6, improve. */
void tsc_opt_cert_config_default(tsc_opt_cert_config_t *cfg);

/* Certifies the plan with robots at (px_m[i], py_m[i]) (the robots' start positions are
 * robots->x_m/y_m, where an idle robot of a better plan stays).
 * pi0 [n] (may be NULL): duals to start from (s; e.g. the previous plan's pi_out for the same
 * clients); entries that are NaN or negative are unknown and start at the client's weighted
 * time in the plan. pi_out [n] (may be NULL): the duals of the best bound, to warm-start the
 * next call. If cfg->improve and a better plan is found, px_m/py_m are overwritten with it
 * (res->improved). Preconditions as tsc_opt_solve, n <= TSC_OPT_CERT_MAX_CLIENTS.
 * Returns TSC_OPT_CERT_OK, _EINVAL (nothing written), _ETOOBIG or _ENOMEM (nothing written
 * but pi_out, which then holds a valid start).
 * Cost: per pricing round, for each speed class a branch and bound whose squares each cost
 * O(clients whose cone meets the square), plus a median per new column and a warm-started
 * simplex; bounded by the budget and max_iter. Results are identical for any thread count
 * when no clock stops the run (a clock makes the stopping point timing-dependent). */
int tsc_opt_cert_run(const tsc_opt_cert_config_t *cfg, const tsc_opt_clients_t *clients,
                     const tsc_opt_robots_t *robots, double *px_m, double *py_m,
                     const double *pi0, double *pi_out, tsc_opt_cert_result_t *res);

/* One pricing: bounds max_p g(p), g(p) = sum_j max(0, pi_j - w_j |x_j - p| / speed_m_s).
 * ub: proven upper bound on the maximum; (x_m, y_m) a point with g = value, ub - value <=
 * tol_abs unless the search hit its internal limit (about 2 million squares). pi [n] finite
 * (entries <= 0 contribute nothing). Returns TSC_OPT_CERT_OK, _EINVAL or _ENOMEM.
 * Cost: O(n) per square bounded. */
typedef struct {
    double ub;
    double value;
    double x_m;
    double y_m;
    uint64_t boxes;
} tsc_opt_cert_price_t;

int tsc_opt_cert_price(const tsc_opt_clients_t *clients, double speed_m_s, const double *pi,
                       double tol_abs, tsc_opt_cert_price_t *out);

#endif
