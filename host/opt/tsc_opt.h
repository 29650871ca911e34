/* Time-weighted coverage optimizer (host, double precision).
 *
 * Cost: H(P) = sum_j w_j * min_i ||x_j - p_i|| / lambda_i  (seconds; w_j = 1 unless given).
 * Assignment: each client goes to the robot that reaches it first (multiplicatively weighted
 * Voronoi). Times equal to within a relative 2^-42 are ties, won by the lowest robot index.
 *
 * Methods:
 *  - TSC_OPT_PAPER: the paper's iteration: assign, move every robot to its cluster's weighted
 *    mean (eq. 6). H may rise. The iterates are the waypoints.
 *  - TSC_OPT_EXACT: the same from the current positions with the exact center update (the
 *    weighted geometric median, Weiszfeld with the Vardi-Zhang step). H never increases.
 *  - TSC_OPT_GLOBAL: multi-start search: the current positions plus k-median++ seeds, a search
 *    over which seed goes to which robot, exact refinement and relocation moves (a robot onto a
 *    client). Deterministic for a given seed. One waypoint: the final position.
 * A robot with no clients does not move and is reported with count 0.
 *
 * Pure API: the caller owns every array; the library keeps no state between calls and uses
 * only the work buffer it is given (tsc_opt_work_size). With cfg->threads > 1 a call starts
 * helper threads (pthreads) and joins them before it returns. Results are bit-identical
 * across runs and thread counts for the same inputs and seed. */
#ifndef TSC_OPT_H
#define TSC_OPT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define TSC_OPT_MAX_ROBOTS 1024u
#define TSC_OPT_MAX_COORD_M 1e12 /* |x|, |y| limit: keeps every squared time finite */
#define TSC_OPT_MIN_SPEED_M_S 1e-9
#define TSC_OPT_MAX_SPEED_M_S 1e9

typedef enum {
    TSC_OPT_OK = 0,
    TSC_OPT_EINVAL = -1, /* bad argument (see tsc_opt_solve) */
    TSC_OPT_ENOMEM = -2  /* work buffer or an output array too small */
} tsc_opt_status_t;

typedef enum {
    TSC_OPT_PAPER = 0,
    TSC_OPT_EXACT = 1,
    TSC_OPT_GLOBAL = 2
} tsc_opt_method_t;

/* Clients: n points (metres) with optional weights (NULL: all 1; else finite, > 0). */
typedef struct {
    size_t n;
    const double *x_m;
    const double *y_m;
    const double *w;
} tsc_opt_clients_t;

/* Robots: m current positions (metres) and constant speeds (m/s). */
typedef struct {
    size_t m;
    const double *x_m;
    const double *y_m;
    const double *speed_m_s;
} tsc_opt_robots_t;

/* Where a solve is, for a progress display: global's search starts (done of total), then the
 * passes over all clients (paper/exact, and global's final refinement: done of at most total,
 * max_iter). H_s: the best H so far (search) or the H of the last pass. */
typedef enum { TSC_OPT_STAGE_STARTS = 0, TSC_OPT_STAGE_PASSES = 1 } tsc_opt_stage_t;

typedef struct {
    tsc_opt_stage_t stage;
    uint32_t done;
    uint32_t total;
    double H_s;
} tsc_opt_progress_t;

/* Called on the thread that called tsc_opt_solve, between steps (after each batch of starts,
 * after each pass), never from a helper thread; it must not call tsc_opt. */
typedef void (*tsc_opt_progress_fn)(void *ctx, const tsc_opt_progress_t *p);

typedef struct {
    tsc_opt_method_t method;
    uint32_t max_iter;     /* paper/exact: cap on center updates (>= 1) */
    uint32_t restarts;     /* global: number of starts, the current positions included (>= 1) */
    uint64_t seed;         /* global: random seed */
    double median_tol;     /* certified relative gap of each median, in (0, 1) */
    uint32_t median_steps; /* Weiszfeld steps per update while clusters still change (>= 1) */
    uint32_t sample_cap;   /* global: search on at most this many clients, then refine on all */
    uint32_t threads;      /* 1..64: global's starts and the passes over >= 2^16 clients are
                              shared out; the results are the same for any count */
    tsc_opt_progress_fn progress; /* NULL: none; does not change the result */
    void *progress_ctx;
} tsc_opt_config_t;

/* Outputs, all caller-owned. rows = tsc_opt_rows(cfg).
 * final_x_m/final_y_m [m], count [m], assign [n] (robot index per client),
 * way_x_m/way_y_m [rows * m] (iterate k of robot i at [k * m + i]; may be NULL),
 * trace_s [rows] (may be NULL). */
typedef struct {
    double *final_x_m;
    double *final_y_m;
    double *way_x_m;
    double *way_y_m;
    double *trace_s;
    uint32_t *assign;
    size_t *count;
    /* Filled by tsc_opt_solve: */
    uint32_t iterations; /* paper/exact: center updates; global: starts run */
    uint32_t n_way;      /* waypoint rows written (paper/exact: iterations; global: 1) */
    double H_s;          /* H at the final positions */
    double H_start_s;    /* H at the robots' given positions */
    double weight_total; /* sum of the client weights */
    bool converged;      /* paper/exact: stopped on a fixed point, not on max_iter */
} tsc_opt_result_t;

/* Defaults for a method: max_iter 100, restarts 32, seed 1, median_tol 1e-7,
 * median_steps 2, sample_cap 2000, threads 1, no progress hook. */
void tsc_opt_config_default(tsc_opt_config_t *cfg, tsc_opt_method_t method);

/* Rows needed in trace_s and per robot in way_x_m/way_y_m: max_iter for paper/exact,
 * restarts for global (of which one waypoint row is used). 0 for an invalid cfg. */
size_t tsc_opt_rows(const tsc_opt_config_t *cfg);

/* Bytes of work buffer tsc_opt_solve needs for n clients and m robots (0 if cfg invalid).
 * O(m) for paper/exact; O(threads (m + min(n, sample_cap)) + sample_cap * 256) for global.
 * Independent of the data. */
size_t tsc_opt_work_size(const tsc_opt_config_t *cfg, size_t n, size_t m);

/* Run cfg->method from the robots' positions.
 * Preconditions: 1 <= n, 1 <= m <= TSC_OPT_MAX_ROBOTS; finite coordinates with magnitude
 * <= TSC_OPT_MAX_COORD_M; speeds in [TSC_OPT_MIN_SPEED_M_S, TSC_OPT_MAX_SPEED_M_S]; weights
 * finite and > 0; work aligned for double, work_size >= tsc_opt_work_size(); output arrays as
 * in tsc_opt_result_t. Inputs are only read; outputs may not alias inputs.
 * Returns TSC_OPT_OK, TSC_OPT_EINVAL (nothing written) or TSC_OPT_ENOMEM.
 * Cost: paper, per iteration one pass over the clients, O(n m). Exact, per iteration that pass
 * plus up to median_steps - 1 Weiszfeld passes, O(n) each (unbounded by median_steps, up to
 * 1000, once the assignment stops changing). Global: restarts * (refinements and
 * relocation sweeps, O(S^2 m) each, S = min(n, sample_cap)), then an exact refinement on all
 * clients when n > sample_cap. */
int tsc_opt_solve(const tsc_opt_config_t *cfg, const tsc_opt_clients_t *clients,
                  const tsc_opt_robots_t *robots, void *work, size_t work_size,
                  tsc_opt_result_t *res);

/* H (s) of robots at (px_m[i], py_m[i]) with the given speeds, and the assignment.
 * assign [n] and count [m] may be NULL. Preconditions as tsc_opt_solve (robots->x_m/y_m
 * are ignored: px_m/py_m are the positions evaluated). Cost O(n m); no work buffer. */
double tsc_opt_cost(const tsc_opt_clients_t *clients, const tsc_opt_robots_t *robots,
                    const double *px_m, const double *py_m, uint32_t *assign, size_t *count);

/* Weighted geometric median of all of `clients`, from (*x_m, *y_m), by Weiszfeld with the
 * Vardi-Zhang step. Stops when the certified gap f(y) - LB <= tol_rel * f(y), where
 * LB = f(y) - |grad f(y)| * max_j |y - x_j| (f convex, the median in the clients' hull), or
 * after max_steps passes. Writes the point back; *gap (weighted metres, may be NULL) is the
 * last certified gap. Returns the passes made (0 only when max_steps is 0). Cost O(n) per
 * pass. */
uint32_t tsc_opt_median(const tsc_opt_clients_t *clients, double tol_rel, uint32_t max_steps,
                        double *x_m, double *y_m, double *gap);

/* "paper", "exact", "global"; NULL for an unknown method. */
const char *tsc_opt_method_name(tsc_opt_method_t method);

/* Parses a method name; returns 0 and sets *method, or TSC_OPT_EINVAL. */
int tsc_opt_method_parse(const char *name, tsc_opt_method_t *method);

#endif
