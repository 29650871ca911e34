/* Global search for the multi-source Weber problem with heterogeneous speeds:
 * starts (the given positions, then k-median++ seeds with a search over which seed goes to
 * which robot), each refined exactly and improved by relocation moves (a robot onto a
 * client; Hansen & Mladenovic), the best kept. On more than sample_cap clients the search
 * runs on a uniform sample and the winner is refined on all clients. */
#include <math.h>
#include <string.h>

#include "core/tsc_types.h"
#include "opt/tsc_opt_internal.h"
#include "opt/tsc_opt_par.h"

#define CAND_MAX 256u         /* relocation targets: all clients up to this, else a sample */
#define MOVES_MAX 64u         /* relocation moves accepted per start */
#define SWAPS_MAX 64u         /* exchanges in the seed-to-robot search */
#define IMPROVE_REL 1e-9      /* a move must lower H by this fraction */
#define BATCH 64u             /* starts seeded (in order, one random stream) before running */

/* One worker's scratch for a start. */
typedef struct {
    tsc_opt_lwork_t lw;
    uint32_t *sassign;     /* [S] */
    size_t *scount;        /* [m] */
    double *b1, *b2;       /* [S] best and second-best time */
    uint32_t *a1;          /* [S] best robot */
    double *px, *py;       /* [m] positions being searched */
    double *qx, *qy;       /* [m] seeds, then scratch for exchanges */
    double *wt;            /* [m] seed cluster weights */
    size_t *rank_r, *rank_t; /* [m] robots by speed, seeds by weight */
} gwork_t;

/* Shared by the workers: the sample, the candidates, one batch of starts. */
typedef struct {
    double *sx, *sy;       /* [S] the sample when n > cap */
    double *sw;            /* [S] its weights */
    double *dist;          /* [C * S] candidate-to-client distances */
    size_t *cand;          /* [C] candidate client indices */
    double *seed_x, *seed_y; /* [BATCH * m] each start's seeds */
    double *end_x, *end_y;   /* [BATCH * m] each start's result */
    double *end_H;           /* [BATCH] */
    gwork_t w[TSC_OPT_PAR_MAX_THREADS];
} gshared_t;

static size_t threads_of(const tsc_opt_config_t *cfg)
{
    return cfg->threads < cfg->restarts ? cfg->threads : cfg->restarts;
}

static size_t sample_size(const tsc_opt_config_t *cfg, size_t n)
{
    return n < cfg->sample_cap ? n : cfg->sample_cap;
}

/* Lays the work out from base (NULL: sizes only); returns the bytes used. */
static size_t layout(const tsc_opt_config_t *cfg, size_t n, size_t m, gshared_t *g,
                     unsigned char *base)
{
    const size_t S = sample_size(cfg, n);
    const size_t C = S < CAND_MAX ? S : CAND_MAX;
    size_t off = 0;
#define TAKE(ptr, type, count)                                                                \
    do {                                                                                      \
        if (base != NULL) {                                                                   \
            (ptr) = (type *)(void *)(base + off);                                             \
        }                                                                                     \
        off += tsc_opt_align((count) * sizeof(type));                                         \
    } while (0)
    if (n > S) {
        TAKE(g->sx, double, S);
        TAKE(g->sy, double, S);
    }
    TAKE(g->sw, double, S);
    TAKE(g->dist, double, C * S);
    TAKE(g->cand, size_t, C);
    TAKE(g->seed_x, double, BATCH * m);
    TAKE(g->seed_y, double, BATCH * m);
    TAKE(g->end_x, double, BATCH * m);
    TAKE(g->end_y, double, BATCH * m);
    TAKE(g->end_H, double, BATCH);
    for (size_t t = 0; t < threads_of(cfg); t++) {
        gwork_t *w = base != NULL ? &g->w[t] : NULL;
        /* worker 0 also refines on all clients: every lane, so the size does not grow with n */
        const size_t reach = t == 0u ? SIZE_MAX : S;
        if (w != NULL) {
            tsc_opt_lwork_carve(&w->lw, base + off, m, reach);
        }
        off += tsc_opt_lwork_size(m, reach);
        gwork_t dummy;
        if (w == NULL) {
            w = &dummy;
        }
        TAKE(w->sassign, uint32_t, S);
        TAKE(w->scount, size_t, m);
        TAKE(w->b1, double, S);
        TAKE(w->b2, double, S);
        TAKE(w->a1, uint32_t, S);
        TAKE(w->px, double, m);
        TAKE(w->py, double, m);
        TAKE(w->qx, double, m);
        TAKE(w->qy, double, m);
        TAKE(w->wt, double, m);
        TAKE(w->rank_r, size_t, m);
        TAKE(w->rank_t, size_t, m);
    }
#undef TAKE
    return off;
}

size_t tsc_opt_global_work_size(const tsc_opt_config_t *cfg, size_t n, size_t m)
{
    return layout(cfg, n, m, NULL, NULL);
}

/* Euclidean norm; plain sqrt (the coordinates are bounded, hypot's care is not needed). */
static inline double norm2(double dx, double dy)
{
    return sqrt(dx * dx + dy * dy);
}

static double rng_unit(uint64_t *s)
{
    return (double)(tsc_splitmix64(s) >> 11) * 0x1p-53;
}

/* k of n indices in increasing order, uniformly (Knuth's selection sampling). */
static void pick_sorted(uint64_t *rng, size_t n, size_t k, size_t *out)
{
    size_t got = 0;
    for (size_t j = 0; j < n && got < k; j++) {
        if (rng_unit(rng) * (double)(n - j) < (double)(k - got)) {
            out[got++] = j;
        }
    }
}

/* Index drawn with probability p[j] / total (total > 0). */
static size_t draw(uint64_t *rng, const double *p, size_t n, double total)
{
    const double u = rng_unit(rng) * total;
    double acc = 0.0;
    for (size_t j = 0; j < n; j++) {
        acc += p[j];
        if (u < acc) {
            return j;
        }
    }
    return n - 1u;
}

/* k-median++ seeds into (qx, qy): each next seed drawn with probability ~ w * distance. */
static void seed_kmedpp(const tsc_opt_clients_t *s, size_t m, uint64_t *rng, double *dist,
                        double *p, double *qx, double *qy)
{
    for (size_t j = 0; j < s->n; j++) {
        dist[j] = HUGE_VAL;
    }
    for (size_t t = 0; t < m; t++) {
        double total = 0.0;
        for (size_t j = 0; j < s->n; j++) {
            p[j] = tsc_opt_weight(s, j) * (t == 0 ? 1.0 : dist[j]);
            total += p[j];
        }
        if (!(total > 0.0)) { /* fewer distinct points than robots */
            for (size_t j = 0; j < s->n; j++) {
                p[j] = tsc_opt_weight(s, j);
                total += p[j];
            }
        }
        const size_t pick = draw(rng, p, s->n, total);
        qx[t] = s->x_m[pick];
        qy[t] = s->y_m[pick];
        for (size_t j = 0; j < s->n; j++) {
            const double d = norm2(s->x_m[j] - qx[t], s->y_m[j] - qy[t]);
            if (d < dist[j]) {
                dist[j] = d;
            }
        }
    }
}

/* Best exchange of two robots' positions (with different speeds, who covers which region
 * matters); applies it and returns its H, or returns H if none improves. */
static double exchange(const tsc_opt_clients_t *s, const tsc_opt_robots_t *r, gwork_t *g,
                       double H)
{
    double best = H * (1.0 - IMPROVE_REL);
    size_t ba = 0, bb = 0;
    for (size_t a = 0; a + 1u < r->m; a++) {
        for (size_t b = a + 1u; b < r->m; b++) {
            memcpy(g->qx, g->px, r->m * sizeof *g->qx);
            memcpy(g->qy, g->py, r->m * sizeof *g->qy);
            g->qx[a] = g->px[b];
            g->qy[a] = g->py[b];
            g->qx[b] = g->px[a];
            g->qy[b] = g->py[a];
            const double h = tsc_opt_cost(s, r, g->qx, g->qy, NULL, NULL);
            if (h < best) {
                best = h;
                ba = a;
                bb = b;
            }
        }
    }
    if (ba == bb) {
        return H;
    }
    const double tx = g->px[ba], ty = g->py[ba];
    g->px[ba] = g->px[bb];
    g->py[ba] = g->py[bb];
    g->px[bb] = tx;
    g->py[bb] = ty;
    return best;
}

/* Indices of key[0..m) by decreasing key, ties in index order (insertion sort: m is small). */
static void rank_desc(const double *key, size_t m, size_t *out)
{
    for (size_t i = 0; i < m; i++) {
        size_t k = i;
        while (k > 0 && key[out[k - 1]] < key[i]) {
            out[k] = out[k - 1];
            k--;
        }
        out[k] = i;
    }
}

/* Which seed goes to which robot: fastest robot to the heaviest plain-Voronoi seed, then
 * the best exchange of two robots while H drops. Leaves the positions in (px, py). */
static void match_seeds(const tsc_opt_clients_t *s, const tsc_opt_robots_t *r, gwork_t *g)
{
    const size_t m = r->m;
    double *wt = g->wt;
    memset(wt, 0, m * sizeof *wt);
    for (size_t j = 0; j < s->n; j++) {
        size_t best = 0;
        double bd = HUGE_VAL;
        for (size_t t = 0; t < m; t++) {
            const double dx = s->x_m[j] - g->qx[t], dy = s->y_m[j] - g->qy[t];
            const double d = dx * dx + dy * dy;
            if (d < bd) {
                bd = d;
                best = t;
            }
        }
        wt[best] += tsc_opt_weight(s, j);
    }
    rank_desc(r->speed_m_s, m, g->rank_r);
    rank_desc(wt, m, g->rank_t);
    for (size_t k = 0; k < m; k++) {
        g->px[g->rank_r[k]] = g->qx[g->rank_t[k]];
        g->py[g->rank_r[k]] = g->qy[g->rank_t[k]];
    }
    double H = tsc_opt_cost(s, r, g->px, g->py, NULL, NULL);
    for (uint32_t k = 0; k < SWAPS_MAX; k++) {
        const double h = exchange(s, r, g, H);
        if (h == H) {
            break;
        }
        H = h;
    }
}

/* Best and second-best time of every sample client, and its best robot. Returns H. */
static double best_two(const tsc_opt_clients_t *s, const tsc_opt_robots_t *r, gwork_t *g)
{
    double H = 0.0;
    for (size_t k = 0; k < s->n; k++) {
        double t1 = HUGE_VAL, t2 = HUGE_VAL;
        uint32_t a = 0;
        for (size_t i = 0; i < r->m; i++) {
            const double t = norm2(s->x_m[k] - g->px[i], s->y_m[k] - g->py[i]) /
                             r->speed_m_s[i];
            if (t < t1) {
                t2 = t1;
                t1 = t;
                a = (uint32_t)i;
            } else if (t < t2) {
                t2 = t;
            }
        }
        g->b1[k] = t1;
        g->b2[k] = t2;
        g->a1[k] = a;
        H += tsc_opt_weight(s, k) * t1;
    }
    return H;
}

/* Weighted time of client k if robot i moved to a point at distance d. */
static inline double moved_time(const gwork_t *g, const double *w, size_t k, uint32_t i,
                                double d_over_speed)
{
    const double keep = g->a1[k] == i ? g->b2[k] : g->b1[k];
    return w[k] * (d_over_speed < keep ? d_over_speed : keep);
}

/* H after moving robot i onto candidate c, everything else fixed. Four partial sums break
 * the add latency chain (the order is fixed, so the result is deterministic). */
static double move_cost(const tsc_opt_clients_t *s, const gwork_t *g, const double *dist,
                        size_t c, uint32_t i, double inv_speed)
{
    const double *d = dist + c * s->n;
    const double *w = s->w; /* never NULL in the search: see make_sample */
    double h0 = 0.0, h1 = 0.0, h2 = 0.0, h3 = 0.0;
    size_t k = 0;
    for (; k + 4u <= s->n; k += 4u) {
        h0 += moved_time(g, w, k, i, d[k] * inv_speed);
        h1 += moved_time(g, w, k + 1u, i, d[k + 1u] * inv_speed);
        h2 += moved_time(g, w, k + 2u, i, d[k + 2u] * inv_speed);
        h3 += moved_time(g, w, k + 3u, i, d[k + 3u] * inv_speed);
    }
    for (; k < s->n; k++) {
        h0 += moved_time(g, w, k, i, d[k] * inv_speed);
    }
    return (h0 + h1) + (h2 + h3);
}

static double refine(const tsc_opt_config_t *cfg, const tsc_opt_clients_t *s,
                     const tsc_opt_robots_t *r, gwork_t *g)
{
    tsc_opt_lstats_t st;
    tsc_opt_local(cfg, true, s, r, g->px, g->py, &g->lw, g->sassign, g->scount, NULL, NULL,
                  NULL, &st);
    return st.H_s;
}

/* Local search from the refined (px, py): the best relocation of a robot onto a client,
 * else the best exchange of two robots, each followed by exact refinement, until neither
 * improves. Returns the final H. */
static double local_search(const tsc_opt_config_t *cfg, const tsc_opt_clients_t *s,
                           const tsc_opt_robots_t *r, const gshared_t *sh, gwork_t *g, size_t C,
                           double H)
{
    for (uint32_t moves = 0; moves < MOVES_MAX; moves++) {
        const double H0 = best_two(s, r, g);
        double best = (H0 < H ? H0 : H) * (1.0 - IMPROVE_REL);
        size_t bc = C;
        uint32_t bi = 0;
        for (size_t c = 0; c < C; c++) {
            for (uint32_t i = 0; i < (uint32_t)r->m; i++) {
                const double h = move_cost(s, g, sh->dist, c, i, 1.0 / r->speed_m_s[i]);
                if (h < best) {
                    best = h;
                    bc = c;
                    bi = i;
                }
            }
        }
        if (bc < C) {
            g->px[bi] = s->x_m[sh->cand[bc]];
            g->py[bi] = s->y_m[sh->cand[bc]];
        } else if (exchange(s, r, g, H) == H) {
            break;
        }
        H = refine(cfg, s, r, g);
    }
    return H;
}

/* The clients the search runs on: all of them, or a uniform sample with weights scaled to
 * the same total (so H on the sample estimates H on all). Weights are always explicit. */
static tsc_opt_clients_t make_sample(const tsc_opt_config_t *cfg, const tsc_opt_clients_t *c,
                                     gshared_t *g, uint64_t *rng)
{
    const size_t S = sample_size(cfg, c->n);
    if (S == c->n) {
        for (size_t j = 0; j < S; j++) {
            g->sw[j] = tsc_opt_weight(c, j);
        }
        tsc_opt_clients_t s = {S, c->x_m, c->y_m, g->sw};
        return s;
    }
    size_t *pick = (size_t *)(void *)g->dist; /* dist is filled later, from the sample */
    pick_sorted(rng, c->n, S, pick);
    double wall = 0.0, wsample = 0.0;
    for (size_t j = 0; j < c->n; j++) {
        wall += tsc_opt_weight(c, j);
    }
    for (size_t k = 0; k < S; k++) {
        g->sx[k] = c->x_m[pick[k]];
        g->sy[k] = c->y_m[pick[k]];
        g->sw[k] = tsc_opt_weight(c, pick[k]);
        wsample += g->sw[k];
    }
    for (size_t k = 0; k < S; k++) {
        g->sw[k] *= wall / wsample;
    }
    tsc_opt_clients_t s = {S, g->sx, g->sy, g->sw};
    return s;
}

static void make_candidates(const tsc_opt_clients_t *s, gshared_t *g, uint64_t *rng, size_t C)
{
    if (C == s->n) {
        for (size_t k = 0; k < C; k++) {
            g->cand[k] = k;
        }
    } else {
        pick_sorted(rng, s->n, C, g->cand);
    }
    for (size_t c = 0; c < C; c++) {
        const double cx = s->x_m[g->cand[c]], cy = s->y_m[g->cand[c]];
        for (size_t k = 0; k < s->n; k++) {
            g->dist[c * s->n + k] = norm2(s->x_m[k] - cx, s->y_m[k] - cy);
        }
    }
}

typedef struct {
    const tsc_opt_config_t *cfg;
    const tsc_opt_clients_t *s;
    const tsc_opt_robots_t *r;
    gshared_t *g;
    size_t C;
    uint32_t first; /* start number of the batch's task 0 */
} batch_t;

/* One start: the robots' own positions (start 0) or its seeds matched to the robots, then
 * exact refinement and local search; the result goes to the start's batch slot. */
static void run_start(void *ctx, size_t task, unsigned worker)
{
    const batch_t *b = ctx;
    gwork_t *w = &b->g->w[worker];
    const size_t m = b->r->m;
    tsc_opt_config_t cfg = *b->cfg;
    cfg.threads = 1u;       /* the starts are what runs in parallel */
    cfg.progress = NULL;    /* reported per batch, from the calling thread */
    if (b->first + task == 0u) {
        memcpy(w->px, b->r->x_m, m * sizeof *w->px);
        memcpy(w->py, b->r->y_m, m * sizeof *w->py);
    } else {
        memcpy(w->qx, b->g->seed_x + task * m, m * sizeof *w->qx);
        memcpy(w->qy, b->g->seed_y + task * m, m * sizeof *w->qy);
        match_seeds(b->s, b->r, w);
    }
    double H = refine(&cfg, b->s, b->r, w);
    H = local_search(&cfg, b->s, b->r, b->g, w, b->C, H);
    b->g->end_H[task] = H;
    memcpy(b->g->end_x + task * m, w->px, m * sizeof *w->px);
    memcpy(b->g->end_y + task * m, w->py, m * sizeof *w->py);
}

void tsc_opt_global(const tsc_opt_config_t *cfg, const tsc_opt_clients_t *c,
                    const tsc_opt_robots_t *r, void *work, tsc_opt_result_t *res)
{
    gshared_t g;
    const size_t m = r->m;
    (void)layout(cfg, c->n, m, &g, work);
    uint64_t rng = cfg->seed;
    const tsc_opt_clients_t s = make_sample(cfg, c, &g, &rng);
    const size_t C = s.n < CAND_MAX ? s.n : CAND_MAX;
    make_candidates(&s, &g, &rng, C);
    double bestH = HUGE_VAL;
    double *bx = g.w[0].qx, *by = g.w[0].qy; /* the best, once the batches are done */
    double *best_x = res->final_x_m, *best_y = res->final_y_m;
    tsc_opt_progress_t pg = {TSC_OPT_STAGE_STARTS, 0u, cfg->restarts, res->H_start_s};
    if (cfg->progress != NULL) {
        cfg->progress(cfg->progress_ctx, &pg);
    }
    /* With a progress hook, smaller batches so that it hears more often; the seeds are drawn
     * in the same order either way, so the result does not change. */
    const uint32_t batch = cfg->progress != NULL && 2u * cfg->threads < BATCH ? 2u * cfg->threads
                                                                              : BATCH;
    for (uint32_t first = 0; first < cfg->restarts; first += batch) {
        const uint32_t len = cfg->restarts - first < batch ? cfg->restarts - first : batch;
        /* Seeds drawn in start order from the one stream: the same whatever the threads. */
        for (uint32_t t = 0; t < len; t++) {
            if (first + t > 0u) {
                seed_kmedpp(&s, m, &rng, g.w[0].b1, g.w[0].b2, g.seed_x + (size_t)t * m,
                            g.seed_y + (size_t)t * m);
            }
        }
        batch_t b = {cfg, &s, r, &g, C, first};
        tsc_opt_par_run(cfg->threads, len, run_start, &b);
        for (uint32_t t = 0; t < len; t++) {
            if (g.end_H[t] < bestH) {
                bestH = g.end_H[t];
                memcpy(best_x, g.end_x + (size_t)t * m, m * sizeof *best_x);
                memcpy(best_y, g.end_y + (size_t)t * m, m * sizeof *best_y);
            }
            if (res->trace_s != NULL) {
                res->trace_s[first + t] = bestH;
            }
        }
        if (cfg->progress != NULL) {
            pg.done = first + len;
            pg.H_s = bestH;
            cfg->progress(cfg->progress_ctx, &pg);
        }
    }
    memcpy(bx, best_x, m * sizeof *bx);
    memcpy(by, best_y, m * sizeof *by);
    /* Idle robots go back to their start (they do not move), then refine on all clients. */
    tsc_opt_cost(c, r, bx, by, NULL, res->count);
    for (size_t i = 0; i < m; i++) {
        res->final_x_m[i] = res->count[i] > 0 ? bx[i] : r->x_m[i];
        res->final_y_m[i] = res->count[i] > 0 ? by[i] : r->y_m[i];
    }
    tsc_opt_lstats_t st;
    tsc_opt_local(cfg, true, c, r, res->final_x_m, res->final_y_m, &g.w[0].lw, res->assign,
                  res->count, NULL, NULL, NULL, &st);
    res->iterations = cfg->restarts;
    res->H_s = st.H_s;
    res->converged = st.converged;
    res->n_way = 1;
    if (res->way_x_m != NULL && res->way_y_m != NULL) {
        memcpy(res->way_x_m, res->final_x_m, m * sizeof *res->way_x_m);
        memcpy(res->way_y_m, res->final_y_m, m * sizeof *res->way_y_m);
    }
}
