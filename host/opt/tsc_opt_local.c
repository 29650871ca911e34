/* The local methods: alternate the weighted assignment with a center update.
 * paper: weighted mean (eq. 6). exact: weighted geometric median, warm-started from the
 * current center, so each cluster's cost and then H never increase (Cooper's method). */
#include <math.h>
#include <string.h>

#include "opt/tsc_opt_internal.h"
#include "opt/tsc_opt_par.h"

/* Weiszfeld passes allowed for one median once the assignment has stopped changing. */
#define MEDIAN_STEPS_STABLE 1000u

size_t tsc_opt_lanes(size_t n)
{
    const size_t l = n / TSC_OPT_LANE_MIN;
    return l < 1u ? 1u : (l > TSC_OPT_LANES ? TSC_OPT_LANES : l);
}

size_t tsc_opt_lwork_size(size_t m, size_t n)
{
    const size_t lanes = tsc_opt_lanes(n);
    return tsc_opt_align(m * sizeof(double)) + tsc_opt_align(m * sizeof(tsc_opt_wz_t)) +
           tsc_opt_align(m) + tsc_opt_align(lanes * m * sizeof(tsc_opt_wz_t)) +
           tsc_opt_align(lanes * m * sizeof(size_t));
}

void tsc_opt_lwork_carve(tsc_opt_lwork_t *lw, void *work, size_t m, size_t n)
{
    unsigned char *p = work;
    lw->is2 = (double *)(void *)p;
    p += tsc_opt_align(m * sizeof(double));
    lw->acc = (tsc_opt_wz_t *)(void *)p;
    p += tsc_opt_align(m * sizeof(tsc_opt_wz_t));
    lw->active = p;
    p += tsc_opt_align(m);
    lw->lane_acc = (tsc_opt_wz_t *)(void *)p;
    p += tsc_opt_align(tsc_opt_lanes(n) * m * sizeof(tsc_opt_wz_t));
    lw->lane_count = (size_t *)(void *)p;
}

/* Blocks [first, end) of lane k of l over n clients. */
static void lane_range(size_t n, size_t k, size_t l, size_t *j0, size_t *j1)
{
    const size_t blocks = (n + TSC_OPT_BLOCK - 1u) / TSC_OPT_BLOCK;
    *j0 = blocks * k / l * TSC_OPT_BLOCK;
    const size_t e = blocks * (k + 1u) / l * TSC_OPT_BLOCK;
    *j1 = e < n ? e : n;
}

/* Adds lane b's sums to a (lanes combine in order; the nearest client of the first lane to
 * have it wins a tie). */
static void wz_merge(tsc_opt_wz_t *a, const tsc_opt_wz_t *b)
{
    a->s0 += b->s0;
    a->rx += b->rx;
    a->ry += b->ry;
    a->f += b->f;
    a->eta += b->eta;
    if (b->dmax > a->dmax) {
        a->dmax = b->dmax;
    }
    if (b->dmin < a->dmin) {
        a->dmin = b->dmin;
        a->nx = b->nx;
        a->ny = b->ny;
        a->nw = b->nw;
    }
}

typedef struct {
    const tsc_opt_clients_t *c;
    const tsc_opt_fleet_t *f;
    bool median;
    const uint8_t *active; /* median_pass: the clusters still moving */
    const uint32_t *assign_in;
    uint32_t *assign;
    size_t *count;
    tsc_opt_wz_t *acc;     /* lane sums, [lanes * m] */
    size_t *lane_count;
    tsc_opt_ksum_t H[TSC_OPT_LANES];
    size_t changed[TSC_OPT_LANES];
    size_t lanes;
} pass_t;

/* Lane k of the assignment pass: assignment at the current centers, H, changes against the
 * previous assignment and the per-cluster sums (mean sums in s0/rx/ry for paper, Weiszfeld
 * sums at the centers for exact). */
static void assign_lane(void *ctx, size_t k, unsigned worker)
{
    (void)worker;
    pass_t *ps = ctx;
    const tsc_opt_clients_t *c = ps->c;
    const tsc_opt_fleet_t *f = ps->f;
    uint32_t idx[TSC_OPT_BLOCK];
    double t[TSC_OPT_BLOCK];
    tsc_opt_ksum_t H = {0.0, 0.0};
    size_t changed = 0, lo, hi;
    tsc_opt_wz_t *acc = ps->acc + k * f->m;
    size_t *count = ps->lane_count + k * f->m;
    tsc_opt_wz_clear(acc, f->m);
    memset(count, 0, f->m * sizeof *count);
    lane_range(c->n, k, ps->lanes, &lo, &hi);
    for (size_t j0 = lo; j0 < hi; j0 += TSC_OPT_BLOCK) {
        const size_t len = hi - j0 < TSC_OPT_BLOCK ? hi - j0 : TSC_OPT_BLOCK;
        const double *x = c->x_m + j0;
        const double *y = c->y_m + j0;
        tsc_opt_assign_block(f, x, y, len, idx, t);
        double h = 0.0;
        for (size_t j = 0; j < len; j++) {
            const uint32_t i = idx[j];
            const double w = tsc_opt_weight(c, j0 + j);
            h += w * t[j];
            changed += ps->assign[j0 + j] != i;
            ps->assign[j0 + j] = i;
            count[i]++;
            tsc_opt_wz_t *a = &acc[i];
            if (ps->median) {
                const double d = t[j] * f->speed[i];
                tsc_opt_wz_add(a, w, x[j] - f->px[i], y[j] - f->py[i], d, 1.0 / d);
            } else {
                a->s0 += w;
                a->rx += w * x[j];
                a->ry += w * y[j];
            }
        }
        tsc_opt_ksum_add(&H, h);
    }
    ps->H[k] = H;
    ps->changed[k] = changed;
}

/* The lanes' sums into acc (and count), in lane order; returns H. */
static double combine(pass_t *ps, tsc_opt_wz_t *acc, size_t *count)
{
    const size_t m = ps->f->m;
    memcpy(acc, ps->acc, m * sizeof *acc);
    if (count != NULL) {
        memcpy(count, ps->lane_count, m * sizeof *count);
    }
    tsc_opt_ksum_t H = ps->H[0];
    for (size_t k = 1; k < ps->lanes; k++) {
        for (size_t i = 0; i < m; i++) {
            wz_merge(&acc[i], &ps->acc[k * m + i]);
            if (count != NULL) {
                count[i] += ps->lane_count[k * m + i];
            }
        }
        tsc_opt_ksum_add(&H, ps->H[k].s);
        tsc_opt_ksum_add(&H, ps->H[k].c);
    }
    return H.s + H.c;
}

/* One assignment pass over all clients (lanes shared out over threads). */
static double assign_pass(const tsc_opt_clients_t *c, const tsc_opt_fleet_t *f, bool median,
                          bool first, tsc_opt_lwork_t *lw, unsigned threads, uint32_t *assign,
                          size_t *count, size_t *changes)
{
    pass_t ps = {c, f, median, NULL, NULL, assign, count, lw->lane_acc, lw->lane_count,
                 {{0.0, 0.0}}, {0u}, tsc_opt_lanes(c->n)};
    tsc_opt_par_run(threads, ps.lanes, assign_lane, &ps);
    const double H = combine(&ps, lw->acc, count);
    size_t changed = 0;
    for (size_t k = 0; k < ps.lanes; k++) {
        changed += ps.changed[k];
    }
    *changes = first ? c->n : changed;
    return H;
}

/* Lane k of a Weiszfeld pass over the active clusters at their current centers. Blocked so
 * the distance loop (sqrt) vectorizes and the scatter loop only adds. */
static void median_lane(void *ctx, size_t k, unsigned worker)
{
    (void)worker;
    pass_t *ps = ctx;
    const tsc_opt_clients_t *c = ps->c;
    const tsc_opt_fleet_t *f = ps->f;
    double dx[TSC_OPT_BLOCK], dy[TSC_OPT_BLOCK], d[TSC_OPT_BLOCK], inv[TSC_OPT_BLOCK];
    tsc_opt_wz_t *acc = ps->acc + k * f->m;
    size_t lo, hi;
    tsc_opt_wz_clear(acc, f->m);
    lane_range(c->n, k, ps->lanes, &lo, &hi);
    for (size_t j0 = lo; j0 < hi; j0 += TSC_OPT_BLOCK) {
        const size_t len = hi - j0 < TSC_OPT_BLOCK ? hi - j0 : TSC_OPT_BLOCK;
        const uint32_t *a = ps->assign_in + j0;
        for (size_t j = 0; j < len; j++) {
            dx[j] = c->x_m[j0 + j] - f->px[a[j]];
            dy[j] = c->y_m[j0 + j] - f->py[a[j]];
            d[j] = dx[j] * dx[j] + dy[j] * dy[j];
        }
        tsc_opt_sqrt_inv(d, len, d, inv);
        for (size_t j = 0; j < len; j++) {
            if (ps->active[a[j]]) {
                tsc_opt_wz_add(&acc[a[j]], tsc_opt_weight(c, j0 + j), dx[j], dy[j], d[j],
                               inv[j]);
            }
        }
    }
    ps->H[k] = (tsc_opt_ksum_t){0.0, 0.0};
}

static void median_pass(const tsc_opt_clients_t *c, const tsc_opt_fleet_t *f,
                        tsc_opt_lwork_t *lw, unsigned threads, const uint32_t *assign)
{
    pass_t ps = {c, f, true, lw->active, assign, NULL, NULL, lw->lane_acc, lw->lane_count,
                 {{0.0, 0.0}}, {0u}, tsc_opt_lanes(c->n)};
    tsc_opt_par_run(threads, ps.lanes, median_lane, &ps);
    (void)combine(&ps, lw->acc, NULL);
}

/* Median update from the sums of the assignment pass; returns true if every cluster was
 * already certified at its center (nothing moved). */
static bool median_update(const tsc_opt_clients_t *c, const tsc_opt_fleet_t *f, double *px,
                          double *py, tsc_opt_lwork_t *lw, unsigned threads,
                          const uint32_t *assign, double tol, uint32_t steps)
{
    size_t active = 0;
    double gap;
    for (size_t i = 0; i < f->m; i++) {
        lw->active[i] = !tsc_opt_wz_step(&lw->acc[i], tol, &px[i], &py[i], &gap);
        active += lw->active[i];
    }
    const bool still = active == 0;
    for (uint32_t s = 1; s < steps && active > 0; s++) {
        median_pass(c, f, lw, threads, assign);
        active = 0;
        for (size_t i = 0; i < f->m; i++) {
            if (lw->active[i]) {
                lw->active[i] = !tsc_opt_wz_step(&lw->acc[i], tol, &px[i], &py[i], &gap);
                active += lw->active[i];
            }
        }
    }
    return still;
}

/* True if every cluster's median is certified at its current center (nothing moved). */
static bool all_certified(const tsc_opt_fleet_t *f, const tsc_opt_wz_t *acc, double tol)
{
    for (size_t i = 0; i < f->m; i++) {
        double x = f->px[i], y = f->py[i], gap;
        if (!tsc_opt_wz_step(&acc[i], tol, &x, &y, &gap)) {
            return false;
        }
    }
    return true;
}

static void mean_update(const tsc_opt_fleet_t *f, const tsc_opt_wz_t *acc, double *px,
                        double *py)
{
    for (size_t i = 0; i < f->m; i++) {
        if (acc[i].s0 > 0.0) {
            px[i] = acc[i].rx / acc[i].s0;
            py[i] = acc[i].ry / acc[i].s0;
        }
    }
}

void tsc_opt_local(const tsc_opt_config_t *cfg, bool use_median, const tsc_opt_clients_t *c,
                   const tsc_opt_robots_t *r, double *px, double *py, tsc_opt_lwork_t *lw,
                   uint32_t *assign, size_t *count, double *way_x, double *way_y, double *trace,
                   tsc_opt_lstats_t *st)
{
    tsc_opt_fleet_t f;
    tsc_opt_fleet_init(&f, r, px, py, lw->is2);
    const size_t m = r->m;
    uint32_t k = 0;
    bool converged = false;
    for (;;) {
        size_t changes;
        const double H = assign_pass(c, &f, use_median, k == 0, lw, cfg->threads, assign, count,
                                     &changes);
        if (k == 0) {
            st->H_start_s = H;
        } else if (trace != NULL) {
            trace[k - 1] = H;
        }
        st->H_s = H;
        if (cfg->progress != NULL) {
            const tsc_opt_progress_t pg = {TSC_OPT_STAGE_PASSES, k, cfg->max_iter, H};
            cfg->progress(cfg->progress_ctx, &pg);
        }
        bool still;
        if (k == cfg->max_iter) { /* a fixed point reached on the last allowed pass counts */
            converged = changes == 0 &&
                        (!use_median || all_certified(&f, lw->acc, cfg->median_tol));
            break;
        }
        if (use_median) {
            const uint32_t steps = changes == 0 ? MEDIAN_STEPS_STABLE : cfg->median_steps;
            still = median_update(c, &f, px, py, lw, cfg->threads, assign, cfg->median_tol,
                                  steps);
        } else {
            mean_update(&f, lw->acc, px, py);
            still = true; /* the means of an unchanged assignment are the same points */
        }
        if (changes == 0 && still) {
            converged = true;
            break;
        }
        if (way_x != NULL && way_y != NULL) {
            memcpy(way_x + (size_t)k * m, px, m * sizeof *px);
            memcpy(way_y + (size_t)k * m, py, m * sizeof *py);
        }
        k++;
    }
    st->iterations = k;
    st->converged = converged;
}
