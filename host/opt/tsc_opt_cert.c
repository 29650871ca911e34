/* The certificate (see tsc_opt_cert.h): the column pool, the master LP on CLP, the smoothed
 * column generation loop with its Lagrangian bound, and the integer search for a better plan. */
#include "opt/tsc_opt_cert.h"

#include <coin/Cbc_C_Interface.h>
#include <coin/Clp_C_Interface.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "opt/tsc_opt_internal.h"
#include "opt/tsc_opt_par.h"

#define MEDIAN_TOL 1e-10      /* relative gap of a column's median */
#define MEDIAN_STEPS 500u
#define PRICE_TOL_SHARE 0.05  /* finest pricing tolerance: this share of tol_rel H, over robots */
#define ROUND_MARGIN 1e-11    /* the bound gives up this fraction of its terms to rounding */
#define LP_CONV_REL 1e-9      /* LP optimum reached when the bound is this close to it */
#define STARTS_MAX 64u        /* incumbent seeds per pricing */
#define CANDS 8u              /* candidate sets per class and round */
#define PROBES_MAX 1024u      /* client positions probed for more candidates */
#define CG_SHARE 0.85         /* of the budget, when the integer search may follow */
#define FIRST_DUAL_SHARE 0.25 /* first duals: this far from the best time to the second */
#define SUB_ROUNDS 40u        /* subgradient rounds at most */
#define SUB_STALL 5u          /* rounds without a better bound before the step is halved */
#define SUB_HALVINGS 3u       /* halvings before the LP takes over */
#define BOX_SHARE 0.05        /* the box's half width, in mean client duals (H / n) */
#define PRICE_TOL_OPEN 1e-3   /* pricing tolerance, as a share of the LP gap per robot */
#define MIP_NOCLOCK_S 10.0    /* integer search limit without a clock */
#define LP_INF 1e30           /* CLP's infinity */
#define MIP_SHARE 0.3         /* of the time left, for the integer search before branching */
#define NODES_MAX 4096u       /* open branch-and-price nodes at most */
#define PAR_MIN_CLIENTS 100u  /* smaller rounds take well under a millisecond: one thread */

typedef struct {
    size_t off, len; /* members at mem[off, off + len), increasing */
    double mx, my;   /* the median */
    double M;        /* sum w |x - median| */
    uint64_t hash;
} cset_t;

/* What one class's pricing returns: the bound and up to CANDS candidate sets. */
typedef struct {
    tsc_opt_cert_price_t pr;
    size_t n_sets;
    bool src_best;    /* set 0 is the maximiser's at pi_sep */
    size_t len[CANDS];
    uint32_t *mem;    /* [CANDS * n]: set q at mem + q n */
    double mx[CANDS], my[CANDS], M[CANDS];
    double *probe_g;  /* [n + 1] */
} cand_t;

typedef struct {
    const tsc_opt_cert_config_t *cfg;
    const tsc_opt_clients_t *c;
    size_t n, K;
    size_t cnt_total; /* robots */
    double speed[TSC_OPT_MAX_ROBOTS];
    double cnt[TSC_OPT_MAX_ROBOTS];
    uint32_t cls[TSC_OPT_MAX_ROBOTS]; /* class of each robot */
    cset_t *sets;
    size_t n_sets, cap_sets;
    uint32_t *mem;
    size_t n_mem, cap_mem;
    uint32_t *htab; /* set index + 1, 0 empty */
    size_t hcap;
    Clp_Simplex *lp;
    size_t n_cols;    /* in the LP, pending ones included */
    size_t n_lp;      /* handed to the LP */
    size_t *col_set;  /* [n_cols]: each column's set and class */
    uint32_t *col_k;
    size_t cap_cols;  /* of both */
    /* columns waiting for lp_flush, in CoinBigIndex (int) column-major form */
    int *p_start, *p_rows;
    double *p_obj, *p_el;
    size_t p_n, p_nnz, cap_p, cap_pnnz;
    double *pi_lp, *pi_stab, *pi_sep, mu[TSC_OPT_MAX_ROBOTS];
    double z_lp;
    bool box_binding; /* the last LP solution uses the box's columns */
    double *start_x, *start_y;
    size_t n_start;
    tsc_opt_pricer_t *pricer; /* [threads] */
    unsigned threads;
    cand_t *cand;             /* [K] */
    double tol_abs;
    double deadline_s;
    uint64_t boxes;
    uint8_t *excl;      /* [K * n]: client j barred from class k in the node, or NULL */
    uint8_t *has_col;   /* [cap_sets * K]: the LP has column (set, class) */
    size_t cap_has;
    double *pim;        /* [threads * 2n]: the node's duals per class (barred clients 0) */
    double *ub;         /* [2n + columns]: column upper bounds, scratch */
    size_t cap_ub;
} cg_t;

void tsc_opt_cert_config_default(tsc_opt_cert_config_t *cfg)
{
    cfg->budget_s = 2.0;
    cfg->clock = NULL;
    cfg->clock_ctx = NULL;
    cfg->max_iter = 1000000u;
    cfg->threads = 1u;
    cfg->smoothing = 0.8;
    cfg->tol_rel = 1e-6;
    cfg->improve = true;
}

static double now(const cg_t *g)
{
    return g->cfg->clock != NULL ? g->cfg->clock(g->cfg->clock_ctx) : 0.0;
}

static bool over(const cg_t *g, double deadline)
{
    return g->cfg->clock != NULL && now(g) > deadline;
}

/* ---- sets ------------------------------------------------------------------------------ */

static uint64_t set_hash(const uint32_t *mem, size_t len)
{
    uint64_t h = 1469598103934665603u;
    for (size_t q = 0; q < len; q++) {
        h = (h ^ mem[q]) * 1099511628211u;
    }
    return h ^ len;
}

/* Index of the set equal to mem[0..len), or n_sets if none. */
static size_t set_find(const cg_t *g, const uint32_t *mem, size_t len, uint64_t h)
{
    for (size_t k = h & (g->hcap - 1u);; k = (k + 1u) & (g->hcap - 1u)) {
        if (g->htab[k] == 0u) {
            return g->n_sets;
        }
        const cset_t *s = &g->sets[g->htab[k] - 1u];
        if (s->hash == h && s->len == len && memcmp(g->mem + s->off, mem, len * sizeof *mem) == 0) {
            return g->htab[k] - 1u;
        }
    }
}

static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap) {
        return 0;
    }
    size_t c = *cap > 0u ? *cap : 64u;
    while (c < need) {
        c *= 2u;
    }
    void *q = realloc(*p, c * elem);
    if (q == NULL) {
        return TSC_OPT_CERT_ENOMEM;
    }
    *p = q;
    *cap = c;
    return 0;
}

static int rehash(cg_t *g)
{
    const size_t cap = g->hcap > 0u ? 2u * g->hcap : 1024u;
    uint32_t *t = calloc(cap, sizeof *t);
    if (t == NULL) {
        return TSC_OPT_CERT_ENOMEM;
    }
    for (size_t i = 0; i < g->n_sets; i++) {
        size_t k = g->sets[i].hash & (cap - 1u);
        while (t[k] != 0u) {
            k = (k + 1u) & (cap - 1u);
        }
        t[k] = (uint32_t)(i + 1u);
    }
    free(g->htab);
    g->htab = t;
    g->hcap = cap;
    return 0;
}

/* Adds a set (sorted members) with its median; *idx gets its index. Returns 1 if new, 0 if
 * known, or TSC_OPT_CERT_ENOMEM. */
static int set_add(cg_t *g, const uint32_t *mem, size_t len, double mx, double my, double M,
                   size_t *idx)
{
    const uint64_t h = set_hash(mem, len);
    const size_t k = set_find(g, mem, len, h);
    if (k < g->n_sets) {
        cset_t *s = &g->sets[k];
        if (M < s->M) { /* a better median of the same set (the LP columns keep their cost) */
            s->mx = mx;
            s->my = my;
            s->M = M;
        }
        *idx = k;
        return 0;
    }
    if ((g->n_sets + 1u) * 2u > g->hcap && rehash(g) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    if (grow((void **)&g->sets, &g->cap_sets, g->n_sets + 1u, sizeof *g->sets) != 0 ||
        grow((void **)&g->mem, &g->cap_mem, g->n_mem + len, sizeof *g->mem) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    if (grow((void **)&g->has_col, &g->cap_has, (g->n_sets + 1u) * g->K, 1u) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    memset(g->has_col + g->n_sets * g->K, 0, g->K);
    memcpy(g->mem + g->n_mem, mem, len * sizeof *mem);
    g->sets[g->n_sets] = (cset_t){g->n_mem, len, mx, my, M, h};
    g->n_mem += len;
    size_t slot = h & (g->hcap - 1u);
    while (g->htab[slot] != 0u) {
        slot = (slot + 1u) & (g->hcap - 1u);
    }
    g->htab[slot] = (uint32_t)(g->n_sets + 1u);
    *idx = g->n_sets++;
    return 1;
}

/* The weighted median of mem[0..len) from (*mx, *my) and its cost; scratch sx/sy/sw [len]. */
static double set_median(const tsc_opt_clients_t *c, const uint32_t *mem, size_t len, double *sx,
                         double *sy, double *sw, double *mx, double *my)
{
    for (size_t q = 0; q < len; q++) {
        sx[q] = c->x_m[mem[q]];
        sy[q] = c->y_m[mem[q]];
        sw[q] = tsc_opt_weight(c, mem[q]);
    }
    const tsc_opt_clients_t s = {len, sx, sy, sw};
    (void)tsc_opt_median(&s, MEDIAN_TOL, MEDIAN_STEPS, mx, my, NULL);
    tsc_opt_ksum_t f = {0.0, 0.0};
    for (size_t q = 0; q < len; q++) {
        const double dx = sx[q] - *mx, dy = sy[q] - *my;
        tsc_opt_ksum_add(&f, sw[q] * sqrt(dx * dx + dy * dy));
    }
    return f.s + f.c;
}

/* ---- the master LP --------------------------------------------------------------------- */

static int lp_add_col(cg_t *g, size_t set, uint32_t k)
{
    const cset_t *s = &g->sets[set];
    size_t cap_k = g->cap_cols, cap_p = g->cap_p, cap_nnz = g->cap_pnnz;
    const size_t nnz = g->p_nnz + s->len + 1u;
    if (grow((void **)&g->col_set, &g->cap_cols, g->n_cols + 1u, sizeof *g->col_set) != 0 ||
        grow((void **)&g->col_k, &cap_k, g->n_cols + 1u, sizeof *g->col_k) != 0 ||
        grow((void **)&g->p_start, &g->cap_p, g->p_n + 2u, sizeof *g->p_start) != 0 ||
        grow((void **)&g->p_obj, &cap_p, g->p_n + 2u, sizeof *g->p_obj) != 0 ||
        grow((void **)&g->p_rows, &g->cap_pnnz, nnz, sizeof *g->p_rows) != 0 ||
        grow((void **)&g->p_el, &cap_nnz, nnz, sizeof *g->p_el) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    if (grow((void **)&g->has_col, &g->cap_has, (set + 1u) * g->K, 1u) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    g->col_set[g->n_cols] = set;
    g->col_k[g->n_cols] = k;
    g->n_cols++;
    g->has_col[set * g->K + k] = 1;
    g->p_start[g->p_n] = (int)g->p_nnz;
    for (size_t q = 0; q < s->len; q++) {
        g->p_rows[g->p_nnz] = (int)g->mem[s->off + q];
        g->p_el[g->p_nnz++] = 1.0;
    }
    g->p_rows[g->p_nnz] = (int)(g->n + k);
    g->p_el[g->p_nnz++] = 1.0;
    g->p_obj[g->p_n++] = s->M / g->speed[k];
    g->p_start[g->p_n] = (int)g->p_nnz;
    return 0;
}

/* Hands the pending columns to the LP. */
static int lp_flush(cg_t *g)
{
    if (g->p_n == 0u) {
        return 0;
    }
    double *lo = calloc(2u * g->p_n, sizeof *lo);
    if (lo == NULL) {
        return TSC_OPT_CERT_ENOMEM;
    }
    double *hi = lo + g->p_n;
    for (size_t q = 0; q < g->p_n; q++) {
        hi[q] = LP_INF;
    }
    Clp_addColumns(g->lp, (int)g->p_n, lo, hi, g->p_obj, g->p_start, g->p_rows, g->p_el);
    free(lo);
    g->n_lp += g->p_n;
    g->p_n = 0;
    g->p_nnz = 0;
    return 0;
}

/* The box around the stability center: column +e_j costing pi_j + delta bounds pi_j above,
 * column -e_j costing -(pi_j - delta) below (du Merle et al.'s stabilization, hard box). */
static int lp_add_box(cg_t *g)
{
    const size_t n = g->n;
    int *start = malloc((2u * n + 1u) * sizeof *start);
    int *rows = malloc(2u * n * sizeof *rows);
    double *el = malloc(6u * n * sizeof *el);
    const bool ok = start != NULL && rows != NULL && el != NULL;
    if (ok) {
        double *lo = el + 2u * n, *hi = lo + 2u * n;
        for (size_t q = 0; q < 2u * n; q++) {
            start[q] = (int)q;
            rows[q] = (int)(q % n);
            el[q] = q < n ? 1.0 : -1.0;
            lo[q] = 0.0;
            hi[q] = LP_INF;
        }
        start[2u * n] = (int)(2u * n);
        Clp_addColumns(g->lp, (int)(2u * n), lo, hi, NULL, start, rows, el);
    }
    free(start);
    free(rows);
    free(el);
    return ok ? 0 : TSC_OPT_CERT_ENOMEM;
}

/* Moves the box to pi_stab +- delta. */
static int lp_set_box(cg_t *g, double delta)
{
    if (lp_flush(g) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    const size_t n = g->n, total = 2u * n + g->n_lp;
    double *obj = malloc(total * sizeof *obj);
    if (obj == NULL) {
        return TSC_OPT_CERT_ENOMEM;
    }
    memcpy(obj, Clp_getObjCoefficients(g->lp), total * sizeof *obj);
    for (size_t j = 0; j < n; j++) {
        obj[j] = g->pi_stab[j] + delta;
        obj[n + j] = -(g->pi_stab[j] - delta);
    }
    Clp_chgObjCoefficients(g->lp, obj);
    free(obj);
    return 0;
}

static int lp_init(cg_t *g)
{
    const size_t rows = g->n + g->K;
    g->lp = Clp_newModel();
    double *b = malloc(2u * rows * sizeof *b);
    int *starts = calloc(rows + 1u, sizeof *starts);
    const bool ok = g->lp != NULL && b != NULL && starts != NULL;
    if (ok) {
        Clp_setLogLevel(g->lp, 0);
        for (size_t j = 0; j < g->n; j++) { /* covered at least once */
            b[j] = 1.0;
            b[rows + j] = LP_INF;
        }
        for (size_t k = 0; k < g->K; k++) { /* at most count_k robots of class k */
            b[g->n + k] = -LP_INF;
            b[rows + g->n + k] = g->cnt[k];
        }
        Clp_addRows(g->lp, (int)rows, b, b + rows, starts, NULL, NULL);
    }
    free(b);
    free(starts);
    return ok ? lp_add_box(g) : TSC_OPT_CERT_ENOMEM;
}

/* Solves the master; pi_lp, mu and z_lp from its optimum. False if there is none. */
static bool lp_solve(cg_t *g)
{
    if (lp_flush(g) != 0) {
        return false;
    }
    (void)Clp_primal(g->lp, 0); /* warm: the last basis stays primal feasible */
    if (Clp_status(g->lp) != 0) {
        return false;
    }
    const double *dual = Clp_getRowPrice(g->lp);
    for (size_t j = 0; j < g->n; j++) {
        g->pi_lp[j] = dual[j] > 0.0 ? dual[j] : 0.0;
    }
    for (size_t k = 0; k < g->K; k++) {
        g->mu[k] = -dual[g->n + k] > 0.0 ? -dual[g->n + k] : 0.0;
    }
    g->z_lp = Clp_objectiveValue(g->lp);
    /* The medians of the columns in use seed the next pricing's incumbents. */
    const double *z = Clp_getColSolution(g->lp);
    g->box_binding = false;
    for (size_t q = 0; q < 2u * g->n; q++) {
        g->box_binding = g->box_binding || z[q] > 1e-9;
    }
    z += 2u * g->n;
    g->n_start = 0;
    for (size_t col = 0; col < g->n_lp && g->n_start < STARTS_MAX; col++) {
        if (z[col] > 1e-9) {
            const cset_t *s = &g->sets[g->col_set[col]];
            g->start_x[g->n_start] = s->mx;
            g->start_y[g->n_start] = s->my;
            g->n_start++;
        }
    }
    return true;
}

/* Reduced cost of (class k, set) at duals pi, mu. */
static double reduced(const cg_t *g, const cset_t *s, uint32_t k, const double *pi,
                      const double *mu)
{
    double r = s->M / g->speed[k] + (mu != NULL ? mu[k] : 0.0);
    for (size_t q = 0; q < s->len; q++) {
        r -= pi[g->mem[s->off + q]];
    }
    return r;
}

/* True if the node allows class k to serve every member of the set. */
static bool compatible(const cg_t *g, const cset_t *s, uint32_t k)
{
    if (g->excl == NULL) {
        return true;
    }
    const uint8_t *e = g->excl + (size_t)k * g->n;
    for (size_t q = 0; q < s->len; q++) {
        if (e[g->mem[s->off + q]]) {
            return false;
        }
    }
    return true;
}

/* Bars the node's incompatible columns (upper bound 0), frees the rest. */
static int lp_apply_node(cg_t *g)
{
    if (lp_flush(g) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    const size_t total = 2u * g->n + g->n_lp;
    if (grow((void **)&g->ub, &g->cap_ub, total, sizeof *g->ub) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    for (size_t q = 0; q < 2u * g->n; q++) {
        g->ub[q] = LP_INF;
    }
    for (size_t col = 0; col < g->n_lp; col++) {
        g->ub[2u * g->n + col] =
            compatible(g, &g->sets[g->col_set[col]], g->col_k[col]) ? LP_INF : 0.0;
    }
    Clp_chgColumnUpper(g->lp, g->ub);
    return 0;
}

/* ---- pricing ----------------------------------------------------------------------------- */

/* The clients with a positive term at (px, py) for class speed and duals pi; returns count. */
static size_t active_at(const tsc_opt_clients_t *c, const double *pi, double speed, double px,
                        double py, uint32_t *out)
{
    size_t k = 0;
    for (size_t j = 0; j < c->n; j++) {
        const double dx = c->x_m[j] - px, dy = c->y_m[j] - py;
        if (pi[j] - tsc_opt_weight(c, j) / speed * sqrt(dx * dx + dy * dy) > 0.0) {
            out[k++] = (uint32_t)j;
        }
    }
    return k;
}

/* A candidate set from the point (px, py): its active set at duals pi, and its median. */
static void candidate(cg_t *g, cand_t *cd, tsc_opt_pricer_t *p, const double *pi, double speed,
                      double px, double py)
{
    const size_t q = cd->n_sets;
    uint32_t *mem = cd->mem + q * g->n;
    const size_t len = active_at(g->c, pi, speed, px, py, mem);
    if (len == 0u) {
        return;
    }
    for (size_t e = 0; e < q; e++) { /* the same set as an earlier candidate */
        if (cd->len[e] == len && memcmp(cd->mem + e * g->n, mem, len * sizeof *mem) == 0) {
            return;
        }
    }
    cd->len[q] = len;
    cd->mx[q] = px;
    cd->my[q] = py;
    cd->M[q] = set_median(g->c, mem, len, p->sx, p->sy, p->sw, &cd->mx[q], &cd->my[q]);
    cd->n_sets++;
}

/* Class k's pricing at pi_sep: the bound, its maximiser's set (at pi_sep and at pi_lp), and
 * the sets of the best client positions probed (more columns per round, fewer rounds). */
static void price_task(void *ctx, size_t k, unsigned worker)
{
    cg_t *g = ctx;
    tsc_opt_pricer_t *p = &g->pricer[worker];
    cand_t *cd = &g->cand[k];
    const double speed = g->speed[k];
    const double *pis = g->pi_sep, *pil = g->pi_lp;
    if (g->excl != NULL) { /* a barred client counts as one without a dual */
        double *ms = g->pim + (size_t)worker * 2u * g->n, *ml = ms + g->n;
        const uint8_t *e = g->excl + k * g->n;
        for (size_t j = 0; j < g->n; j++) {
            ms[j] = e[j] ? 0.0 : g->pi_sep[j];
            ml[j] = e[j] ? 0.0 : g->pi_lp[j];
        }
        pis = ms;
        pil = ml;
    }
    const tsc_opt_price_limits_t lim = {g->cfg->clock, g->cfg->clock_ctx, g->deadline_s, 0u};
    (void)tsc_opt_pricer_run(p, g->c, speed, pis, g->tol_abs, g->start_x, g->start_y,
                             g->n_start, &lim, &cd->pr);
    cd->n_sets = 0;
    candidate(g, cd, p, pis, speed, cd->pr.x_m, cd->pr.y_m);
    cd->src_best = cd->n_sets > 0u;
    candidate(g, cd, p, pil, speed, cd->pr.x_m, cd->pr.y_m);
    const size_t stride = g->n / PROBES_MAX + 1u;
    size_t np = 0;
    for (size_t j = 0; j < g->n; j += stride) {
        cd->probe_g[np++] = tsc_opt_pricer_g(p, g->c->x_m[j], g->c->y_m[j]);
    }
    /* the best probes first, while their g beats the class's current dual price */
    while (cd->n_sets < CANDS) {
        size_t best = np;
        double bv = g->mu[k];
        for (size_t q = 0; q < np; q++) {
            if (cd->probe_g[q] > bv) {
                bv = cd->probe_g[q];
                best = q;
            }
        }
        if (best == np) {
            break;
        }
        cd->probe_g[best] = -HUGE_VAL;
        candidate(g, cd, p, pis, speed, g->c->x_m[best * stride], g->c->y_m[best * stride]);
    }
}

/* Prices every class at pi_sep; returns L(pi_sep). */
static double price_all(cg_t *g)
{
    tsc_opt_par_run(g->n >= PAR_MIN_CLIENTS ? g->threads : 1u, g->K, price_task, g);
    double sum_pi = 0.0, sum_ub = 0.0;
    for (size_t j = 0; j < g->n; j++) {
        sum_pi += g->pi_sep[j];
    }
    for (size_t k = 0; k < g->K; k++) {
        sum_ub += g->cnt[k] * g->cand[k].pr.ub;
        g->boxes += g->cand[k].pr.boxes;
    }
    return sum_pi - sum_ub - ROUND_MARGIN * (fabs(sum_pi) + sum_ub);
}

/* Adds the candidate sets of the last pricing as columns, each for every class where it prices
 * out (at pi_lp or pi_sep) and for its own. Returns the columns with negative reduced cost at
 * the LP's duals, or TSC_OPT_CERT_ENOMEM. */
static int add_candidates(cg_t *g)
{
    int useful = 0;
    for (size_t k = 0; k < g->K; k++) {
        const cand_t *cd = &g->cand[k];
        for (size_t v = 0; v < cd->n_sets; v++) {
            size_t idx;
            if (set_add(g, cd->mem + v * g->n, cd->len[v], cd->mx[v], cd->my[v], cd->M[v], &idx) <
                0) {
                return TSC_OPT_CERT_ENOMEM;
            }
            for (uint32_t q = 0; q < (uint32_t)g->K; q++) {
                const cset_t *s = &g->sets[idx];
                if (g->has_col[idx * g->K + q] || !compatible(g, s, q)) {
                    continue;
                }
                const double r_lp = reduced(g, s, q, g->pi_lp, g->mu);
                if (q == (uint32_t)k || r_lp < 0.0 || reduced(g, s, q, g->pi_sep, NULL) < 0.0) {
                    if (lp_add_col(g, idx, q) != 0) {
                        return TSC_OPT_CERT_ENOMEM;
                    }
                    useful += r_lp < -g->tol_abs ? 1 : 0;
                }
            }
        }
    }
    return useful;
}

/* ---- the integer search ---------------------------------------------------------------- */

/* Robots onto the medians of the chosen columns (chosen [n_cols]; an idle robot stays at its
 * start), polished by exact; replaces (px, py, *H) if that beats *H. Returns 0 or
 * TSC_OPT_CERT_ENOMEM. */
static int adopt(cg_t *g, const tsc_opt_robots_t *r, const char *chosen, double *px, double *py,
                 double *H, bool *improved)
{
    const size_t m = r->m;
    double *q = malloc(4u * m * sizeof *q);
    uint32_t *assign = malloc(g->n * sizeof *assign);
    size_t *count = malloc(m * sizeof *count);
    tsc_opt_config_t ec;
    tsc_opt_config_default(&ec, TSC_OPT_EXACT);
    const size_t ws = tsc_opt_work_size(&ec, g->n, m);
    void *work = malloc(ws);
    int status = q != NULL && assign != NULL && count != NULL && work != NULL ? 0 : TSC_OPT_CERT_ENOMEM;
    if (status == 0) {
        double *qx = q, *qy = q + m, *fx = qy + m, *fy = fx + m;
        char used[TSC_OPT_MAX_ROBOTS];
        memset(used, 0, m);
        memcpy(qx, r->x_m, m * sizeof *qx);
        memcpy(qy, r->y_m, m * sizeof *qy);
        for (size_t col = 0; col < g->n_cols; col++) {
            for (size_t i = 0; chosen[col] && i < m; i++) { /* the first free robot of its class */
                if (!used[i] && g->cls[i] == g->col_k[col]) {
                    used[i] = 1;
                    qx[i] = g->sets[g->col_set[col]].mx;
                    qy[i] = g->sets[g->col_set[col]].my;
                    break;
                }
            }
        }
        const tsc_opt_robots_t rq = {m, qx, qy, r->speed_m_s};
        tsc_opt_result_t res = {fx, fy, NULL, NULL, NULL, assign, count, 0, 0, 0.0, 0.0, 0.0,
                                false};
        if (tsc_opt_solve(&ec, g->c, &rq, work, ws, &res) == TSC_OPT_OK &&
            res.H_s < *H * (1.0 - 1e-12)) {
            for (size_t i = 0; i < m; i++) {
                px[i] = count[i] > 0u ? fx[i] : r->x_m[i];
                py[i] = count[i] > 0u ? fy[i] : r->y_m[i];
            }
            *H = tsc_opt_cost(g->c, r, px, py, NULL, NULL);
            *improved = true;
        }
    }
    free(q);
    free(assign);
    free(count);
    free(work);
    return status;
}

/* The best plan the columns hold (CBC on the restricted master, cut off at the caller's H),
 * polished by exact; replaces (px, py, *H) if lower. Returns 0 or TSC_OPT_CERT_ENOMEM. */
static int search_plan(cg_t *g, const tsc_opt_robots_t *r, double *px,
                       double *py, double *H, bool *improved)
{
    if (lp_flush(g) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    const size_t cols = g->n_cols, rows = g->n + g->K;
    size_t nnz = 0;
    for (size_t col = 0; col < cols; col++) {
        nnz += g->sets[g->col_set[col]].len + 1u;
    }
    int *start = malloc((cols + 1u) * sizeof *start);
    int *index = malloc(nnz * sizeof *index);
    double *val = malloc((nnz + 3u * cols + 2u * rows) * sizeof *val);
    Cbc_Model *mip = Cbc_newModel();
    char *chosen = malloc(cols + 1u);
    int status = TSC_OPT_CERT_ENOMEM;
    if (start == NULL || index == NULL || val == NULL || mip == NULL || chosen == NULL) {
        goto out;
    }
    double *lo = val + nnz, *hi = lo + cols, *obj = hi + cols;
    double *rlo = obj + cols, *rhi = rlo + rows;
    size_t e = 0;
    for (size_t col = 0; col < cols; col++) {
        const cset_t *s = &g->sets[g->col_set[col]];
        start[col] = (int)e;
        for (size_t t = 0; t < s->len; t++) {
            index[e] = (int)g->mem[s->off + t];
            val[e++] = 1.0;
        }
        index[e] = (int)(g->n + g->col_k[col]);
        val[e++] = 1.0;
        lo[col] = 0.0;
        hi[col] = 1.0;
        obj[col] = s->M / g->speed[g->col_k[col]];
    }
    start[cols] = (int)e;
    for (size_t j = 0; j < rows; j++) {
        rlo[j] = j < g->n ? 1.0 : -LP_INF;
        rhi[j] = j < g->n ? LP_INF : g->cnt[j - g->n];
    }
    Cbc_loadProblem(mip, (int)cols, (int)rows, start, index, val, lo, hi, obj, rlo, rhi);
    for (size_t col = 0; col < cols; col++) {
        Cbc_setInteger(mip, (int)col);
    }
    /* only plans better than the caller's are of interest */
    char cutoff[40];
    (void)snprintf(cutoff, sizeof cutoff, "%.17g", *H * (1.0 - 1e-9));
    Cbc_setParameter(mip, "cutoff", cutoff);
    Cbc_setLogLevel(mip, 0);
    Cbc_setParameter(mip, "timeMode", "elapsed");
    double left_s = MIP_NOCLOCK_S;
    if (g->cfg->clock != NULL) {
        left_s = g->deadline_s - now(g);
    }
    status = 0;
    if (!(left_s > 1e-3)) {
        goto out;
    }
    Cbc_setMaximumSeconds(mip, left_s);
    (void)Cbc_solve(mip);
    const double *z = Cbc_numberSavedSolutions(mip) > 0 ? Cbc_bestSolution(mip) : NULL;
    if (z == NULL) {
        goto out;
    }
    for (size_t col = 0; col < cols; col++) {
        chosen[col] = z[col] >= 0.5;
    }
    status = adopt(g, r, chosen, px, py, H, improved);
out:
    if (mip != NULL) {
        Cbc_deleteModel(mip);
    }
    free(start);
    free(index);
    free(val);
    free(chosen);
    return status;
}

/* ---- the run ------------------------------------------------------------------------------ */

static bool config_ok(const tsc_opt_cert_config_t *cfg)
{
    return cfg != NULL && cfg->max_iter >= 1u && cfg->threads >= 1u &&
           cfg->threads <= TSC_OPT_PAR_MAX_THREADS && cfg->smoothing >= 0.0 &&
           cfg->smoothing < 1.0 && cfg->tol_rel > 0.0 && cfg->tol_rel <= 0.1 &&
           (cfg->clock == NULL || (cfg->budget_s > 0.0 && isfinite(cfg->budget_s)));
}

static bool inputs_ok(const tsc_opt_clients_t *c, const tsc_opt_robots_t *r, const double *px,
                      const double *py)
{
    if (c == NULL || r == NULL || px == NULL || py == NULL || c->n == 0u || r->m == 0u ||
        r->m > TSC_OPT_MAX_ROBOTS || c->x_m == NULL || c->y_m == NULL || r->x_m == NULL ||
        r->y_m == NULL || r->speed_m_s == NULL) {
        return false;
    }
    for (size_t j = 0; j < c->n; j++) {
        if (!(isfinite(c->x_m[j]) && fabs(c->x_m[j]) <= TSC_OPT_MAX_COORD_M &&
              isfinite(c->y_m[j]) && fabs(c->y_m[j]) <= TSC_OPT_MAX_COORD_M) ||
            (c->w != NULL && !(isfinite(c->w[j]) && c->w[j] > 0.0))) {
            return false;
        }
    }
    for (size_t i = 0; i < r->m; i++) {
        const double v = r->speed_m_s[i];
        if (!(v >= TSC_OPT_MIN_SPEED_M_S && v <= TSC_OPT_MAX_SPEED_M_S) ||
            !(isfinite(px[i]) && fabs(px[i]) <= TSC_OPT_MAX_COORD_M && isfinite(py[i]) &&
              fabs(py[i]) <= TSC_OPT_MAX_COORD_M) ||
            !(isfinite(r->x_m[i]) && isfinite(r->y_m[i]))) {
            return false;
        }
    }
    return true;
}

static void cg_free(cg_t *g)
{
    if (g->lp != NULL) {
        Clp_deleteModel(g->lp);
    }
    free(g->p_start);
    free(g->p_rows);
    free(g->p_obj);
    free(g->p_el);
    if (g->pricer != NULL) {
        for (unsigned t = 0; t < g->threads; t++) {
            tsc_opt_pricer_free(&g->pricer[t]);
        }
    }
    if (g->cand != NULL) {
        for (size_t k = 0; k < g->K; k++) {
            free(g->cand[k].mem);
            free(g->cand[k].probe_g);
        }
    }
    free(g->cand);
    free(g->pricer);
    free(g->pim);
    free(g->has_col);
    free(g->ub);
    free(g->sets);
    free(g->mem);
    free(g->htab);
    free(g->col_set);
    free(g->col_k);
    free(g->pi_lp);
}

static int cg_alloc(cg_t *g)
{
    const size_t n = g->n;
    g->pi_lp = malloc((3u * n + 2u * STARTS_MAX) * sizeof(double));
    g->pricer = calloc(g->threads, sizeof *g->pricer);
    g->pim = malloc((size_t)g->threads * 2u * n * sizeof *g->pim);
    g->cand = calloc(g->K, sizeof *g->cand);
    if (g->pi_lp == NULL || g->pricer == NULL || g->pim == NULL ||
        g->cand == NULL || rehash(g) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    g->pi_stab = g->pi_lp + n;
    g->pi_sep = g->pi_stab + n;
    g->start_x = g->pi_sep + n;
    g->start_y = g->start_x + STARTS_MAX;
    for (unsigned t = 0; t < g->threads; t++) {
        if (tsc_opt_pricer_init(&g->pricer[t], n) != TSC_OPT_CERT_OK) {
            return TSC_OPT_CERT_ENOMEM;
        }
    }
    for (size_t k = 0; k < g->K; k++) {
        g->cand[k].mem = malloc(CANDS * n * sizeof(uint32_t));
        g->cand[k].probe_g = malloc((n + 1u) * sizeof(double));
        if (g->cand[k].mem == NULL || g->cand[k].probe_g == NULL) {
            return TSC_OPT_CERT_ENOMEM;
        }
    }
    return 0;
}

/* Robots of equal speed form one class. */
static void make_classes(cg_t *g, const tsc_opt_robots_t *r)
{
    g->K = 0;
    for (size_t i = 0; i < r->m; i++) {
        size_t k = 0;
        while (k < g->K && g->speed[k] != r->speed_m_s[i]) {
            k++;
        }
        if (k == g->K) {
            g->speed[k] = r->speed_m_s[i];
            g->cnt[k] = 0.0;
            g->K++;
        }
        g->cnt[k] += 1.0;
        g->cls[i] = (uint32_t)k;
    }
}

/* The plan's clusters as the first columns, for every class. */
static int seed_columns(cg_t *g, const tsc_opt_robots_t *r, const double *px, const double *py,
                        const uint32_t *assign)
{
    const size_t n = g->n;
    uint32_t *mem = malloc(n * sizeof *mem);
    double *s = malloc(3u * n * sizeof *s);
    int rc = mem != NULL && s != NULL ? 0 : TSC_OPT_CERT_ENOMEM;
    for (size_t i = 0; i < r->m && rc == 0; i++) {
        size_t len = 0;
        for (size_t j = 0; j < n; j++) {
            if (assign[j] == i) {
                mem[len++] = (uint32_t)j;
            }
        }
        if (len == 0u) {
            continue;
        }
        double mx = px[i], my = py[i];
        const double M = set_median(g->c, mem, len, s, s + n, s + 2u * n, &mx, &my);
        size_t idx;
        rc = set_add(g, mem, len, mx, my, M, &idx) < 0 ? TSC_OPT_CERT_ENOMEM : 0;
        for (uint32_t k = 0; k < (uint32_t)g->K && rc == 0; k++) {
            rc = lp_add_col(g, idx, k);
        }
    }
    free(mem);
    free(s);
    return rc;
}

/* The first duals: pi0 where known, else a quarter of the way from the client's weighted
 * time in the plan to its time from the second-best robot (the discrete p-median's duals lie
 * between the two; this start measured best of 0, 1/4, 1/2, 3/4 and 1). */
static void first_duals(cg_t *g, const tsc_opt_robots_t *r, const double *px, const double *py,
                        const uint32_t *assign, const double *pi0)
{
    for (size_t j = 0; j < g->n; j++) {
        const double w = tsc_opt_weight(g->c, j);
        double t1 = 0.0, t2 = HUGE_VAL;
        for (size_t i = 0; i < r->m; i++) {
            const double dx = g->c->x_m[j] - px[i], dy = g->c->y_m[j] - py[i];
            const double t = w * sqrt(dx * dx + dy * dy) / r->speed_m_s[i];
            if (i == assign[j]) {
                t1 = t;
            } else if (t < t2) {
                t2 = t;
            }
        }
        const double guess = r->m > 1u ? t1 + FIRST_DUAL_SHARE * (t2 - t1) : t1;
        g->pi_sep[j] = pi0 != NULL && pi0[j] >= 0.0 && isfinite(pi0[j]) ? pi0[j] : guess;
    }
}

/* Keeps pi_sep as the stability center if its bound L is the best so far. */
static void keep_best(cg_t *g, double Ls, double *L)
{
    if (Ls > *L) {
        *L = Ls;
        memcpy(g->pi_stab, g->pi_sep, g->n * sizeof *g->pi_stab);
    }
}

/* Subgradient ascent on L from the stability center (Polyak steps towards H, halved after
 * SUB_STALL rounds without a better bound): cheap rounds (a pricing, no LP) that bring the
 * center near the optimum before the LP takes over; their sets become columns too. Returns 0
 * or TSC_OPT_CERT_ENOMEM. */
static int subgradient(cg_t *g, double H, double tol, double *L, uint32_t *iter)
{
    double *sg = malloc(g->n * sizeof *sg);
    if (sg == NULL) {
        return TSC_OPT_CERT_ENOMEM;
    }
    double theta = 1.0, Lcur = *L;
    unsigned stall = 0, halvings = 0;
    for (uint32_t r = 0; r < SUB_ROUNDS && halvings < SUB_HALVINGS && *iter < g->cfg->max_iter &&
                         !(H <= *L * (1.0 + tol)) && !over(g, g->deadline_s);
         r++) {
        for (size_t j = 0; j < g->n; j++) {
            sg[j] = 1.0; /* covered once, less the times the maximisers' sets cover it */
        }
        for (size_t k = 0; k < g->K; k++) {
            const cand_t *cd = &g->cand[k];
            for (size_t q = 0; cd->n_sets > 0u && cd->src_best && q < cd->len[0]; q++) {
                sg[cd->mem[q]] -= g->cnt[k];
            }
        }
        double s2 = 0.0;
        for (size_t j = 0; j < g->n; j++) {
            s2 += sg[j] * sg[j];
        }
        if (s2 == 0.0) {
            break;
        }
        const double t = theta * (H - Lcur) / s2;
        for (size_t j = 0; j < g->n; j++) {
            const double v = g->pi_sep[j] + t * sg[j];
            g->pi_sep[j] = v > 0.0 ? v : 0.0;
        }
        Lcur = price_all(g);
        (*iter)++;
        if (Lcur > *L) {
            stall = 0;
        } else if (++stall >= SUB_STALL) {
            theta *= 0.5;
            halvings++;
            stall = 0;
        }
        keep_best(g, Lcur, L);
        if (add_candidates(g) < 0) {
            free(sg);
            return TSC_OPT_CERT_ENOMEM;
        }
    }
    free(sg);
    return 0;
}

typedef struct {
    uint32_t lp_solves;
    bool lp_conv;
} cg_stats_t;

/* Column generation on the box-stabilized master with Wentges smoothing, until proven, the LP
 * optimum, max_iter or the deadline. Returns 0 or TSC_OPT_CERT_ENOMEM. */
static int column_generation(cg_t *g, double H, double tol, double *L, uint32_t *iter,
                             cg_stats_t *st)
{
    const double m = (double)g->cnt_total;
    const double tol_min = PRICE_TOL_SHARE * g->cfg->tol_rel * H / m;
    double delta = BOX_SHARE * H / (double)g->n;
    uint32_t misprice = 0;
    while (!(H <= (*L > 0.0 ? *L : 0.0) * (1.0 + tol)) && *iter < g->cfg->max_iter &&
           !over(g, g->deadline_s)) {
        if (lp_set_box(g, delta) != 0) {
            return TSC_OPT_CERT_ENOMEM;
        }
        if (!lp_solve(g)) {
            break;
        }
        st->lp_solves++;
        const double eps = LP_CONV_REL * fabs(g->z_lp) + 2.0 * m * tol_min;
        if (!g->box_binding && *L >= g->z_lp - eps) {
            st->lp_conv = true;
            break;
        }
        double alpha = 1.0 - (double)(misprice + 1u) * (1.0 - g->cfg->smoothing);
        alpha = alpha > 0.0 ? alpha : 0.0;
        for (size_t j = 0; j < g->n; j++) {
            g->pi_sep[j] = alpha * g->pi_stab[j] + (1.0 - alpha) * g->pi_lp[j];
        }
        /* Early rounds need no fine pricing: the tolerance follows the gap still open. */
        g->tol_abs = fmax(tol_min, PRICE_TOL_OPEN * (g->z_lp - *L) / m);
        keep_best(g, price_all(g), L);
        (*iter)++;
        const int useful = add_candidates(g);
        if (useful < 0) {
            return TSC_OPT_CERT_ENOMEM;
        }
        if (useful > 0) {
            misprice = 0;
        } else if (alpha > 0.0 || g->tol_abs > tol_min) {
            misprice++; /* Wentges: the next point moves towards the LP's duals */
        } else if (!g->box_binding) {
            st->lp_conv = true; /* nothing prices out at the LP's own duals */
            break;
        } else {
            delta *= 2.0; /* the box holds the LP back */
            misprice = 0;
        }
    }
    return 0;
}

/* ---- branch and price ----------------------------------------------------------------- */

/* A node: which classes may serve which clients, its bound, the duals it starts from. */
typedef struct {
    double bound;
    uint8_t *excl; /* [K * n] */
    double *pi;    /* [n] */
    bool solved;   /* its LP is the one in the solver, converged */
} node_t;

typedef struct {
    node_t *v;
    size_t n, cap;
} nodes_t;

static void node_free(node_t *nd)
{
    free(nd->excl);
    free(nd->pi);
}

static int node_push(cg_t *g, nodes_t *t, const uint8_t *excl, const double *pi, double bound,
                     bool solved)
{
    if (t->n >= NODES_MAX || grow((void **)&t->v, &t->cap, t->n + 1u, sizeof *t->v) != 0) {
        return TSC_OPT_CERT_ENOMEM;
    }
    node_t nd = {bound, malloc(g->K * g->n), malloc(g->n * sizeof(double)), solved};
    if (nd.excl == NULL || nd.pi == NULL) {
        node_free(&nd);
        return TSC_OPT_CERT_ENOMEM;
    }
    if (excl != NULL) {
        memcpy(nd.excl, excl, g->K * g->n);
    } else {
        memset(nd.excl, 0, g->K * g->n);
    }
    memcpy(nd.pi, pi, g->n * sizeof(double));
    t->v[t->n++] = nd;
    return 0;
}

/* The (client, class) whose coverage in the LP solution is the most fractional; false if all
 * are integral. cover [K * n] is scratch. */
static bool pick_branch(const cg_t *g, double *cover, size_t *bj, uint32_t *bk)
{
    const double *z = Clp_getColSolution(g->lp) + 2u * g->n;
    memset(cover, 0, g->K * g->n * sizeof *cover);
    for (size_t col = 0; col < g->n_lp; col++) {
        if (z[col] > 1e-9) {
            const cset_t *s = &g->sets[g->col_set[col]];
            for (size_t q = 0; q < s->len; q++) {
                cover[(size_t)g->col_k[col] * g->n + g->mem[s->off + q]] += z[col];
            }
        }
    }
    double best = 1e-6;
    bool found = false;
    for (size_t e = 0; e < g->K * g->n; e++) {
        const double f = fmin(cover[e], 1.0 - cover[e]);
        if (f > best) {
            best = f;
            *bj = e % g->n;
            *bk = (uint32_t)(e / g->n);
            found = true;
        }
    }
    return found;
}

/* Branch and price from the converged root: branches on "class k serves client j" or not,
 * best bound first, until every open node is within tolerance of the best plan *Hb (whose
 * positions bx, by it improves when an integral node beats it), the budget or max_iter. *LB
 * gets the least bound of the leaves. Returns 0 or TSC_OPT_CERT_ENOMEM. */
static int branch_and_price(cg_t *g, const tsc_opt_robots_t *r, double *bx, double *by,
                            double *Hb, bool *better, double tol, uint32_t *iter, double *LB,
                            size_t *nodes)
{
    nodes_t t = {NULL, 0, 0};
    double *cover = malloc(g->K * g->n * sizeof *cover);
    char *chosen = NULL;
    int rc = cover != NULL ? node_push(g, &t, NULL, g->pi_stab, *LB, true) : TSC_OPT_CERT_ENOMEM;
    double closed = HUGE_VAL; /* least bound of the leaves closed */
    while (rc == 0 && t.n > 0u) {
        size_t at = 0;
        for (size_t q = 1; q < t.n; q++) {
            at = t.v[q].bound < t.v[at].bound ? q : at;
        }
        if (*Hb <= t.v[at].bound * (1.0 + tol) || *iter >= g->cfg->max_iter ||
            over(g, g->deadline_s)) {
            break;
        }
        node_t nd = t.v[at];
        t.v[at] = t.v[--t.n];
        (*nodes)++;
        if (!nd.solved) {
            g->excl = nd.excl;
            memcpy(g->pi_stab, nd.pi, g->n * sizeof *g->pi_stab);
            memcpy(g->pi_sep, nd.pi, g->n * sizeof *g->pi_sep);
            if (lp_apply_node(g) != 0) {
                rc = TSC_OPT_CERT_ENOMEM;
                node_free(&nd);
                break;
            }
            double L = price_all(g);
            (*iter)++;
            cg_stats_t st = {0u, false};
            if (add_candidates(g) < 0 || column_generation(g, *Hb, tol, &L, iter, &st) != 0) {
                rc = TSC_OPT_CERT_ENOMEM;
                node_free(&nd);
                break;
            }
            nd.bound = fmax(nd.bound, L);
            memcpy(nd.pi, g->pi_stab, g->n * sizeof *nd.pi);
            if (*Hb <= nd.bound * (1.0 + tol)) {
                closed = fmin(closed, nd.bound);
                node_free(&nd);
                continue;
            }
            if (!st.lp_conv) { /* out of time or rounds: it stays open */
                t.v[t.n++] = nd;
                break;
            }
        }
        size_t j = 0;
        uint32_t k = 0;
        if (!pick_branch(g, cover, &j, &k)) { /* an integral node: its plan */
            chosen = chosen != NULL ? chosen : malloc(g->n_cols + 1u);
            char *grown = realloc(chosen, g->n_cols + 1u);
            rc = grown != NULL ? 0 : TSC_OPT_CERT_ENOMEM;
            chosen = grown;
            const double *z = Clp_getColSolution(g->lp) + 2u * g->n;
            for (size_t col = 0; rc == 0 && col < g->n_cols; col++) {
                chosen[col] = col < g->n_lp && z[col] >= 0.5;
            }
            if (rc == 0) {
                rc = adopt(g, r, chosen, bx, by, Hb, better);
            }
            closed = fmin(closed, nd.bound);
            node_free(&nd);
            continue;
        }
        /* "k serves j": every other class barred from j; "k does not": k barred */
        for (uint32_t q = 0; q < (uint32_t)g->K; q++) {
            nd.excl[(size_t)q * g->n + j] = q != k;
        }
        rc = node_push(g, &t, nd.excl, nd.pi, nd.bound, false);
        for (uint32_t q = 0; q < (uint32_t)g->K; q++) {
            nd.excl[(size_t)q * g->n + j] = 0;
        }
        nd.excl[(size_t)k * g->n + j] = 1;
        bool servable = false;
        for (uint32_t q = 0; q < (uint32_t)g->K; q++) {
            servable = servable || !nd.excl[(size_t)q * g->n + j];
        }
        if (rc == 0 && servable) {
            rc = node_push(g, &t, nd.excl, nd.pi, nd.bound, false);
        }
        node_free(&nd);
    }
    double lb = fmin(*Hb, closed);
    for (size_t q = 0; q < t.n; q++) {
        lb = fmin(lb, t.v[q].bound);
        node_free(&t.v[q]);
    }
    if (rc == 0 || t.n > 0u) {
        *LB = fmax(*LB, lb); /* the root's bound holds in any case */
    }
    g->excl = NULL;
    free(t.v);
    free(cover);
    free(chosen);
    return rc;
}

int tsc_opt_cert_run(const tsc_opt_cert_config_t *cfg, const tsc_opt_clients_t *clients,
                     const tsc_opt_robots_t *robots, double *px_m, double *py_m,
                     const double *pi0, double *pi_out, tsc_opt_cert_result_t *res)
{
    if (!config_ok(cfg) || !inputs_ok(clients, robots, px_m, py_m) || res == NULL) {
        return TSC_OPT_CERT_EINVAL;
    }
    if (clients->n > TSC_OPT_CERT_MAX_CLIENTS) {
        return TSC_OPT_CERT_ETOOBIG;
    }
    cg_t g;
    memset(&g, 0, sizeof g);
    g.cfg = cfg;
    g.c = clients;
    g.n = clients->n;
    g.threads = cfg->threads;
    g.cnt_total = robots->m;
    const double t0 = now(&g);
    const double end = t0 + cfg->budget_s;
    g.deadline_s = cfg->improve ? t0 + CG_SHARE * cfg->budget_s : end;
    make_classes(&g, robots);
    const size_t n = g.n;
    uint32_t *assign = malloc(n * sizeof *assign);
    int status = TSC_OPT_CERT_ENOMEM;
    bool have_stab = false;
    if (assign == NULL || cg_alloc(&g) != 0 || lp_init(&g) != 0) {
        goto done;
    }
    double H = tsc_opt_cost(clients, robots, px_m, py_m, assign, NULL);
    first_duals(&g, robots, px_m, py_m, assign, pi0);
    if (seed_columns(&g, robots, px_m, py_m, assign) != 0) {
        goto done;
    }
    g.tol_abs = PRICE_TOL_SHARE * cfg->tol_rel * H / (double)robots->m;
    memcpy(g.pi_lp, g.pi_sep, n * sizeof *g.pi_lp);
    memcpy(g.pi_stab, g.pi_sep, n * sizeof *g.pi_stab);
    have_stab = true;
    double L = price_all(&g);
    uint32_t iter = 1;
    const double tol = cfg->tol_rel;
    cg_stats_t st = {0u, false};
    if (add_candidates(&g) < 0 || subgradient(&g, H, tol, &L, &iter) != 0 ||
        column_generation(&g, H, tol, &L, &iter, &st) != 0) {
        goto done;
    }
    /* The best plan known, the caller's unless a better one turns up. */
    double Hb = H;
    double *bx = malloc(2u * robots->m * sizeof *bx);
    if (bx == NULL) {
        goto done;
    }
    double *by = bx + robots->m;
    memcpy(bx, px_m, robots->m * sizeof *bx);
    memcpy(by, py_m, robots->m * sizeof *by);
    bool better = false;
    size_t nodes = 0;
    g.deadline_s = end;
    int rc = 0;
    if (!(Hb <= (L > 0.0 ? L : 0.0) * (1.0 + tol)) && st.lp_solves > 0u &&
        g.z_lp < Hb * (1.0 - tol) && !over(&g, end)) {
        if (cfg->improve) {
            g.deadline_s = now(&g) + MIP_SHARE * (end - now(&g));
            rc = search_plan(&g, robots, bx, by, &Hb, &better);
            g.deadline_s = end;
        }
        if (rc == 0 && st.lp_conv && !(Hb <= L * (1.0 + tol))) {
            rc = branch_and_price(&g, robots, bx, by, &Hb, &better, tol, &iter, &L, &nodes);
        }
    }
    if (rc != 0) {
        free(bx);
        goto done;
    }
    const bool improved = cfg->improve && better;
    if (improved) {
        memcpy(px_m, bx, robots->m * sizeof *px_m);
        memcpy(py_m, by, robots->m * sizeof *py_m);
        H = Hb;
    }
    free(bx);
    const double LB = L > 0.0 ? L : 0.0;
    res->lower_bound_s = LB;
    res->H_s = H;
    res->gap = H <= LB ? 0.0 : (LB > 0.0 ? H / LB - 1.0 : HUGE_VAL);
    res->proven_optimal = H <= LB * (1.0 + tol);
    res->improved = improved;
    res->lp_converged = st.lp_conv;
    res->iterations = iter;
    res->lp_solves = st.lp_solves;
    res->columns = g.n_cols;
    res->nodes = nodes;
    res->boxes = g.boxes;
    res->time_s = now(&g) - t0;
    status = TSC_OPT_CERT_OK;
done:
    if (pi_out != NULL && have_stab) {
        memcpy(pi_out, g.pi_stab, n * sizeof *pi_out);
    }
    free(assign);
    cg_free(&g);
    return status;
}
