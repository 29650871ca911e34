/* The certificate's pricing: max over the plane of g(p) = sum_j max(0, pi_j - a_j |x_j - p|),
 * a_j = w_j / speed, by best-first branch and bound over squares.
 *
 * Bound of a square B (center c, half side h): a client whose cone misses B (distance from x_j
 * to B >= pi_j / a_j) adds nothing and is dropped for B's children. A client whose cone covers
 * B (farthest corner within pi_j / a_j) is "full": its term is the concave pi_j - a_j |x_j - p|
 * on all of B, so the sum f of the full terms is at most f(c) + |grad f(c)|_1 h (tangent plane;
 * near a maximum the gradients cancel, which is what makes small squares cheap), or the sum of
 * their one-by-one bounds, whichever is lower. Every other client is bounded one by one by
 * pi_j - a_j dist(x_j, B), or, all together with the full ones, by the positive parts of their
 * tangent planes, a convex sum whose maximum over B is at a corner (eval_box). The maximum lies in the hull of the clients with pi_j > 0 (moving
 * towards a set shortens every distance to it), so the root is their bounding square. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "opt/tsc_opt_internal.h"

#define ARENA_START (1u << 16)
#define ARENA_MAX ((size_t)1 << 25) /* 32 M client slots (128 MiB) per pricing thread */
#define BOXES_DEFAULT 2000000u
#define CLOCK_EVERY 512u          /* squares between deadline checks */
#define POLISH_STEPS 40u          /* Weiszfeld passes polishing a new incumbent */

int tsc_opt_pricer_init(tsc_opt_pricer_t *p, size_t n)
{
    memset(p, 0, sizeof *p);
    const size_t cap = n > 0u ? n : 1u;
    p->n_cap = cap;
    p->x = malloc(8u * cap * sizeof(double));
    p->arena_cap = ARENA_START > cap * 8u ? ARENA_START : cap * 8u;
    p->arena = malloc(p->arena_cap * sizeof *p->arena);
    p->heap_cap = 1024u;
    p->heap = malloc(p->heap_cap * sizeof *p->heap);
    if (p->x == NULL || p->arena == NULL || p->heap == NULL) {
        tsc_opt_pricer_free(p);
        return TSC_OPT_CERT_ENOMEM;
    }
    p->y = p->x + cap;
    p->a = p->y + cap;
    p->pi = p->a + cap;
    p->r2 = p->pi + cap;
    p->sx = p->r2 + cap;
    p->sy = p->sx + cap;
    p->sw = p->sy + cap;
    return TSC_OPT_CERT_OK;
}

void tsc_opt_pricer_free(tsc_opt_pricer_t *p)
{
    free(p->x);
    free(p->arena);
    free(p->heap);
    memset(p, 0, sizeof *p);
}

/* g at (px, py) over the active clients. */
static double g_at(const tsc_opt_pricer_t *p, size_t n, double px, double py)
{
    double g = 0.0;
    for (size_t j = 0; j < n; j++) {
        const double dx = p->x[j] - px, dy = p->y[j] - py;
        const double t = p->pi[j] - p->a[j] * sqrt(dx * dx + dy * dy);
        g += t > 0.0 ? t : 0.0;
    }
    return g;
}

/* From a point with g = *val: the weighted median of its active set raises every active term
 * (Weiszfeld descends sum a_j |x_j - q|), so g there is at least as high. */
static void polish(tsc_opt_pricer_t *p, size_t n, double *px, double *py, double *val)
{
    size_t k = 0;
    for (size_t j = 0; j < n; j++) {
        const double dx = p->x[j] - *px, dy = p->y[j] - *py;
        if (p->pi[j] - p->a[j] * sqrt(dx * dx + dy * dy) > 0.0) {
            p->sx[k] = p->x[j];
            p->sy[k] = p->y[j];
            p->sw[k] = p->a[j];
            k++;
        }
    }
    if (k < 2u) {
        return;
    }
    const tsc_opt_clients_t s = {k, p->sx, p->sy, p->sw};
    double qx = *px, qy = *py;
    (void)tsc_opt_median(&s, 1e-10, POLISH_STEPS, &qx, &qy, NULL);
    const double v = g_at(p, n, qx, qy);
    if (v > *val) {
        *val = v;
        *px = qx;
        *py = qy;
    }
}

/* Bounds square (cx, cy, h) from the parent's list; writes the surviving clients at
 * arena[out] and returns their count. Two bounds, the lower kept: (a) the full clients' sum by
 * its tangent plane (or one by one) plus the others one by one; (b) every term by its
 * tangent plane at the center, t_j(p) <= max(0, l_j(p)) (each term is the positive part of a
 * concave function): their sum is convex, so its maximum over the square is at a corner. */
static size_t eval_box(const tsc_opt_pricer_t *p, const uint32_t *list, size_t len,
                       uint32_t *out, tsc_opt_box_t *b)
{
    const double cx = b->cx, cy = b->cy, h = b->h;
    double full = 0.0, full_ind = 0.0, gx = 0.0, gy = 0.0, part = 0.0, cval = 0.0;
    double corner[4] = {0.0, 0.0, 0.0, 0.0}; /* (-,-), (+,-), (-,+), (+,+) */
    size_t k = 0;
    for (size_t q = 0; q < len; q++) {
        const uint32_t j = list[q];
        const double dx = p->x[j] - cx, dy = p->y[j] - cy;
        const double adx = fabs(dx), ady = fabs(dy);
        const double ex = adx > h ? adx - h : 0.0, ey = ady > h ? ady - h : 0.0;
        const double dmin2 = ex * ex + ey * ey;
        if (dmin2 >= p->r2[j]) {
            continue;
        }
        out[k++] = j;
        const double fx = adx + h, fy = ady + h;
        const double dc = sqrt(dx * dx + dy * dy);
        const double lo = p->pi[j] - p->a[j] * sqrt(dmin2);
        const double tc = p->pi[j] - p->a[j] * dc;
        /* the term's gradient at the center (0 at the tip: a supergradient there) */
        const double tx = dc > 0.0 ? p->a[j] * dx / dc : 0.0;
        const double ty = dc > 0.0 ? p->a[j] * dy / dc : 0.0;
        if (fx * fx + fy * fy <= p->r2[j]) {
            full += tc;
            full_ind += lo;
            gx += tx;
            gy += ty;
        } else {
            part += lo;
            cval += tc > 0.0 ? tc : 0.0;
            const double l0 = tc - (tx + ty) * h, l1 = tc + (tx - ty) * h;
            const double l2 = tc - (tx - ty) * h, l3 = tc + (tx + ty) * h;
            corner[0] += l0 > 0.0 ? l0 : 0.0;
            corner[1] += l1 > 0.0 ? l1 : 0.0;
            corner[2] += l2 > 0.0 ? l2 : 0.0;
            corner[3] += l3 > 0.0 ? l3 : 0.0;
        }
    }
    const double lin = full + (fabs(gx) + fabs(gy)) * h;
    const double a = (lin < full_ind ? lin : full_ind) + part;
    const double c0 = corner[0] - (gx + gy) * h, c1 = corner[1] + (gx - gy) * h;
    const double c2 = corner[2] - (gx - gy) * h, c3 = corner[3] + (gx + gy) * h;
    const double bc = full + fmax(fmax(c0, c1), fmax(c2, c3));
    b->ub = a < bc ? a : bc;
    b->val = full + cval;
    return k;
}

static void heap_push(tsc_opt_pricer_t *p, const tsc_opt_box_t *b)
{
    size_t i = p->heap_n++;
    while (i > 0u) {
        const size_t up = (i - 1u) / 2u;
        if (!(p->heap[up].ub < b->ub)) {
            break;
        }
        p->heap[i] = p->heap[up];
        i = up;
    }
    p->heap[i] = *b;
}

static tsc_opt_box_t heap_pop(tsc_opt_pricer_t *p)
{
    const tsc_opt_box_t top = p->heap[0];
    const tsc_opt_box_t last = p->heap[--p->heap_n];
    size_t i = 0;
    for (;;) {
        size_t c = 2u * i + 1u;
        if (c >= p->heap_n) {
            break;
        }
        if (c + 1u < p->heap_n && p->heap[c + 1u].ub > p->heap[c].ub) {
            c++;
        }
        if (!(p->heap[c].ub > last.ub)) {
            break;
        }
        p->heap[i] = p->heap[c];
        i = c;
    }
    if (p->heap_n > 0u) {
        p->heap[i] = last;
    }
    return top;
}

/* Room for `need` more slots: compacts the live lists (the open squares' and `keep`'s),
 * then grows. Returns false at the arena's limit. */
static bool arena_room(tsc_opt_pricer_t *p, size_t need, tsc_opt_box_t *keep)
{
    if (p->arena_n + need <= p->arena_cap) {
        return true;
    }
    size_t live = keep->len;
    for (size_t i = 0; i < p->heap_n; i++) {
        live += p->heap[i].len;
    }
    size_t cap = p->arena_cap;
    while (cap < 2u * (live + need) && cap < ARENA_MAX) {
        cap *= 2u;
    }
    if (live + need > cap) {
        return false;
    }
    uint32_t *to = malloc(cap * sizeof *to);
    if (to == NULL) {
        return false;
    }
    size_t off = 0;
    memcpy(to, p->arena + keep->off, keep->len * sizeof *to);
    keep->off = 0;
    off = keep->len;
    for (size_t i = 0; i < p->heap_n; i++) {
        memcpy(to + off, p->arena + p->heap[i].off, p->heap[i].len * sizeof *to);
        p->heap[i].off = off;
        off += p->heap[i].len;
    }
    free(p->arena);
    p->arena = to;
    p->arena_cap = cap;
    p->arena_n = off;
    return true;
}

double tsc_opt_pricer_g(const tsc_opt_pricer_t *p, double x_m, double y_m)
{
    return g_at(p, p->n_act, x_m, y_m);
}

int tsc_opt_pricer_run(tsc_opt_pricer_t *p, const tsc_opt_clients_t *c, double speed_m_s,
                       const double *pi, double tol_abs, const double *start_x,
                       const double *start_y, size_t n_start, const tsc_opt_price_limits_t *lim,
                       tsc_opt_cert_price_t *out)
{
    size_t n = 0;
    double x0 = HUGE_VAL, x1 = -HUGE_VAL, y0 = HUGE_VAL, y1 = -HUGE_VAL;
    for (size_t j = 0; j < c->n; j++) {
        if (!(pi[j] > 0.0)) {
            continue;
        }
        const double w = tsc_opt_weight(c, j);
        p->x[n] = c->x_m[j];
        p->y[n] = c->y_m[j];
        p->a[n] = w / speed_m_s;
        p->pi[n] = pi[j];
        const double r = pi[j] / p->a[n];
        p->r2[n] = r * r;
        x0 = fmin(x0, p->x[n]);
        x1 = fmax(x1, p->x[n]);
        y0 = fmin(y0, p->y[n]);
        y1 = fmax(y1, p->y[n]);
        n++;
    }
    p->n_act = n;
    *out = (tsc_opt_cert_price_t){0.0, 0.0, 0.0, 0.0, 0u};
    if (n == 0u) {
        return TSC_OPT_CERT_OK; /* g is 0 everywhere */
    }
    /* Incumbent: the best of the root's center and the given points, polished. */
    double bx = 0.5 * (x0 + x1), by = 0.5 * (y0 + y1);
    double best = g_at(p, n, bx, by);
    for (size_t s = 0; s < n_start; s++) {
        const double v = g_at(p, n, start_x[s], start_y[s]);
        if (v > best) {
            best = v;
            bx = start_x[s];
            by = start_y[s];
        }
    }
    polish(p, n, &bx, &by, &best);
    const double h0 = 0.5 * fmax(x1 - x0, y1 - y0);
    /* Squares below this half side are not split (their bound is kept as is). */
    const double h_floor = 1e-13 * (fabs(bx) + fabs(by) + h0 + 1e-300);
    const uint64_t max_boxes = lim != NULL && lim->max_boxes > 0u ? lim->max_boxes : BOXES_DEFAULT;
    p->heap_n = 0;
    p->arena_n = 0;
    for (size_t j = 0; j < n; j++) {
        p->arena[j] = (uint32_t)j;
    }
    tsc_opt_box_t root = {0.5 * (x0 + x1), 0.5 * (y0 + y1), h0, 0.0, 0.0, n, 0};
    root.len = eval_box(p, p->arena, n, p->arena + n, &root);
    root.off = n;
    p->arena_n = n + root.len;
    double closed = -HUGE_VAL; /* highest bound of a square set aside */
    uint64_t boxes = 1;
    if (root.ub > best + tol_abs) {
        heap_push(p, &root);
    } else {
        closed = root.ub;
    }
    while (p->heap_n > 0u) {
        if (p->heap[0].ub <= best + tol_abs) {
            break;
        }
        if (boxes >= max_boxes ||
            (lim != NULL && lim->clock != NULL && boxes % CLOCK_EVERY == 0u &&
             lim->clock(lim->clock_ctx) > lim->deadline_s)) {
            break;
        }
        tsc_opt_box_t b = heap_pop(p);
        if (b.h <= h_floor) {
            closed = fmax(closed, b.ub);
            continue;
        }
        if (p->heap_n + 4u > p->heap_cap) {
            tsc_opt_box_t *grown = realloc(p->heap, 2u * p->heap_cap * sizeof *grown);
            if (grown == NULL) {
                heap_push(p, &b);
                break;
            }
            p->heap = grown;
            p->heap_cap *= 2u;
        }
        if (!arena_room(p, 4u * b.len, &b)) {
            heap_push(p, &b);
            break;
        }
        const double hh = 0.5 * b.h;
        for (int q = 0; q < 4; q++) {
            tsc_opt_box_t ch = {b.cx + ((q & 1) ? hh : -hh), b.cy + ((q & 2) ? hh : -hh), hh,
                                0.0, 0.0, p->arena_n, 0};
            ch.len = eval_box(p, p->arena + b.off, b.len, p->arena + p->arena_n, &ch);
            boxes++;
            if (ch.val > best) {
                best = ch.val;
                bx = ch.cx;
                by = ch.cy;
                polish(p, n, &bx, &by, &best);
            }
            if (ch.ub <= best + tol_abs) {
                closed = fmax(closed, ch.ub);
                continue;
            }
            p->arena_n += ch.len;
            heap_push(p, &ch);
        }
    }
    double ub = fmax(best, closed);
    if (p->heap_n > 0u) {
        ub = fmax(ub, p->heap[0].ub);
    }
    *out = (tsc_opt_cert_price_t){ub, best, bx, by, boxes};
    return TSC_OPT_CERT_OK;
}

int tsc_opt_cert_price(const tsc_opt_clients_t *clients, double speed_m_s, const double *pi,
                       double tol_abs, tsc_opt_cert_price_t *out)
{
    if (clients == NULL || clients->x_m == NULL || clients->y_m == NULL || pi == NULL ||
        out == NULL || clients->n == 0u || clients->n > UINT32_MAX ||
        !(speed_m_s >= TSC_OPT_MIN_SPEED_M_S && speed_m_s <= TSC_OPT_MAX_SPEED_M_S) ||
        !(tol_abs >= 0.0)) {
        return TSC_OPT_CERT_EINVAL;
    }
    for (size_t j = 0; j < clients->n; j++) {
        if (!isfinite(pi[j]) || !isfinite(clients->x_m[j]) || !isfinite(clients->y_m[j]) ||
            (clients->w != NULL && !(clients->w[j] > 0.0 && isfinite(clients->w[j])))) {
            return TSC_OPT_CERT_EINVAL;
        }
    }
    tsc_opt_pricer_t p;
    if (tsc_opt_pricer_init(&p, clients->n) != TSC_OPT_CERT_OK) {
        return TSC_OPT_CERT_ENOMEM;
    }
    const int rc = tsc_opt_pricer_run(&p, clients, speed_m_s, pi, tol_abs, NULL, NULL, 0u, NULL,
                                      out);
    tsc_opt_pricer_free(&p);
    return rc;
}
