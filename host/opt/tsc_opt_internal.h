/* Shared by the optimizer's translation units only; not part of the API. */
#ifndef TSC_OPT_INTERNAL_H
#define TSC_OPT_INTERNAL_H

#include <math.h>

#include "opt/tsc_opt.h"
#include "opt/tsc_opt_cert.h"

/* Clients handled per assignment block (stack buffers of this length). */
#define TSC_OPT_BLOCK 256u

/* Robots as the assignment kernel sees them. lowmask: the low bits of a squared time that
 * carry the robot index (ceil(log2 m) bits, so ties within 2^-42 go to the lowest index). */
typedef struct {
    size_t m;
    const double *px;
    const double *py;
    const double *speed;
    const double *is2; /* 1 / speed^2 */
    uint64_t lowmask;
} tsc_opt_fleet_t;

/* Per-cluster sums of one Weiszfeld pass at the cluster's center y. */
typedef struct {
    double s0;   /* sum w / d over clients not at y */
    double rx;   /* sum w (x - y) / d */
    double ry;
    double f;    /* sum w d */
    double dmax; /* max d */
    double eta;  /* weight sitting exactly at y */
    double dmin; /* nearest client not at y: distance, x - y, weight */
    double nx;
    double ny;
    double nw;
} tsc_opt_wz_t;

/* Zeroed sums (dmin starts infinite). */
static inline void tsc_opt_wz_clear(tsc_opt_wz_t *a, size_t m)
{
    for (size_t i = 0; i < m; i++) {
        a[i] = (tsc_opt_wz_t){0.0, 0.0, 0.0, 0.0, 0.0, 0.0, HUGE_VAL, 0.0, 0.0, 0.0};
    }
}

/* Passes over the clients are cut into at most this many lanes, contiguous ranges of
 * blocks, each with its own sums, combined in lane order; the lane count depends on n alone
 * (one lane per TSC_OPT_LANE_MIN clients, one below 2 TSC_OPT_LANE_MIN), so the results do not
 * depend on the threads. Many short lanes: a helper thread that loses its core holds up the
 * pass by one lane only. */
#define TSC_OPT_LANES 32u
#define TSC_OPT_LANE_MIN 32768u

/* Work of a paper/exact run: per-robot arrays, carved from the caller's buffer. */
typedef struct {
    double *is2;       /* [m] */
    tsc_opt_wz_t *acc; /* [m] */
    uint8_t *active;   /* [m] */
    tsc_opt_wz_t *lane_acc; /* [lanes * m] */
    size_t *lane_count;     /* [lanes * m] */
} tsc_opt_lwork_t;

/* One local (paper/exact) run: positions in/out, optional iterates and trace. */
typedef struct {
    uint32_t iterations;
    double H_s;
    double H_start_s;
    bool converged;
} tsc_opt_lstats_t;

uint64_t tsc_opt_lowmask(size_t m);
void tsc_opt_fleet_init(tsc_opt_fleet_t *f, const tsc_opt_robots_t *r, const double *px,
                        const double *py, double *is2);

/* idx[j], t[j] (s) for clients j < len <= TSC_OPT_BLOCK: the kernel picked at run time. */
void tsc_opt_assign_block(const tsc_opt_fleet_t *f, const double *x, const double *y,
                          size_t len, uint32_t *idx, double *t);
/* The portable scalar kernel with the same results, bit for bit. */
void tsc_opt_assign_block_scalar(const tsc_opt_fleet_t *f, const double *x, const double *y,
                                 size_t len, uint32_t *idx, double *t);

/* Adds the Weiszfeld sums of a client at (dx, dy) = x - y, distance d, inv_d = 1 / d. */
static inline void tsc_opt_wz_add(tsc_opt_wz_t *a, double w, double dx, double dy, double d,
                                  double inv_d)
{
    if (d > 0.0) {
        const double inv = w * inv_d;
        a->s0 += inv;
        a->rx += inv * dx;
        a->ry += inv * dy;
        a->f += w * d;
        if (d > a->dmax) {
            a->dmax = d;
        }
        if (d < a->dmin) {
            a->dmin = d;
            a->nx = dx;
            a->ny = dy;
            a->nw = w;
        }
    } else {
        a->eta += w;
    }
}

/* d[j] = sqrt(q[j]) and inv[j] = 1 / d[j] (infinite for 0) for j < len, vectorized where the
 * processor allows (IEEE sqrt and division: the same bits on every path). */
void tsc_opt_sqrt_inv(const double *q, size_t len, double *d, double *inv);

/* From the sums at (*x, *y): returns true if the gap is certified (*x, *y unchanged),
 * else takes one Vardi-Zhang step. *gap gets the certified gap at the old point. */
bool tsc_opt_wz_step(const tsc_opt_wz_t *a, double tol_rel, double *x, double *y, double *gap);

/* Lanes of a pass over n clients. */
size_t tsc_opt_lanes(size_t n);
/* Work of a local run on at most n clients. */
size_t tsc_opt_lwork_size(size_t m, size_t n);
void tsc_opt_lwork_carve(tsc_opt_lwork_t *lw, void *work, size_t m, size_t n);

/* Paper (use_median false) or exact run on `c` from (px, py), in place. assign [n],
 * count [m]; way_x/way_y [max_iter * m] and trace [max_iter] may be NULL. */
void tsc_opt_local(const tsc_opt_config_t *cfg, bool use_median, const tsc_opt_clients_t *c,
                   const tsc_opt_robots_t *r, double *px, double *py, tsc_opt_lwork_t *lw,
                   uint32_t *assign, size_t *count, double *way_x, double *way_y, double *trace,
                   tsc_opt_lstats_t *st);

size_t tsc_opt_global_work_size(const tsc_opt_config_t *cfg, size_t n, size_t m);
void tsc_opt_global(const tsc_opt_config_t *cfg, const tsc_opt_clients_t *c,
                    const tsc_opt_robots_t *r, void *work, tsc_opt_result_t *res);

/* Compensated (Neumaier) sum: H over millions of clients stays accurate to a few ulps. */
typedef struct {
    double s;
    double c;
} tsc_opt_ksum_t;

static inline void tsc_opt_ksum_add(tsc_opt_ksum_t *k, double v)
{
    const double t = k->s + v;
    if ((k->s >= 0 ? k->s : -k->s) >= (v >= 0 ? v : -v)) {
        k->c += (k->s - t) + v;
    } else {
        k->c += (v - t) + k->s;
    }
    k->s = t;
}

static inline double tsc_opt_weight(const tsc_opt_clients_t *c, size_t j)
{
    return c->w != NULL ? c->w[j] : 1.0;
}

/* Round up to a multiple of the alignment of double. */
static inline size_t tsc_opt_align(size_t bytes)
{
    const size_t a = sizeof(double) * 2u;
    return (bytes + a - 1u) / a * a;
}

/* ---- the certificate's pricing (tsc_opt_cert_price.c) ---------------------------------- */

/* One square of the branch and bound: center, half side, bound, value at the center, and
 * its clients (those whose cone meets it) at [off, off + len) of the arena. */
typedef struct {
    double cx, cy, h, ub, val;
    size_t off, len;
} tsc_opt_box_t;

/* Reusable pricing scratch (one per thread). */
typedef struct {
    size_t n_cap;
    size_t n_act;                /* clients with pi > 0 in the last run */
    double *x, *y, *a, *pi, *r2; /* the clients with pi > 0: position, w / speed, pi, radius^2 */
    double *sx, *sy, *sw;        /* an active set, for the median polish */
    tsc_opt_box_t *heap;
    size_t heap_n, heap_cap;
    uint32_t *arena;
    size_t arena_n, arena_cap;
} tsc_opt_pricer_t;

/* Where a pricing stops early (its bound stays valid). */
typedef struct {
    double (*clock)(void *ctx); /* NULL: no deadline */
    void *clock_ctx;
    double deadline_s;
    uint64_t max_boxes;
} tsc_opt_price_limits_t;

int tsc_opt_pricer_init(tsc_opt_pricer_t *p, size_t n);
void tsc_opt_pricer_free(tsc_opt_pricer_t *p);
/* tsc_opt_cert_price with scratch p (n <= p->n_cap), limits, and n_start points whose g seeds
 * the incumbent (e.g. the previous round's maximisers). */
int tsc_opt_pricer_run(tsc_opt_pricer_t *p, const tsc_opt_clients_t *c, double speed_m_s,
                       const double *pi, double tol_abs, const double *start_x,
                       const double *start_y, size_t n_start, const tsc_opt_price_limits_t *lim,
                       tsc_opt_cert_price_t *out);
/* g at a point for the duals of the last tsc_opt_pricer_run. Cost O(n). */
double tsc_opt_pricer_g(const tsc_opt_pricer_t *p, double x_m, double y_m);

#endif
