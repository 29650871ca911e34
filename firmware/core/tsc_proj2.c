/* 2-D projection onto a box and half-planes (see tsc_proj2.h for the contract). */
#include "core/tsc_proj2.h"

#include <math.h>

#include "core/tsc_types.h"

#define EPS 1e-6f

/* A bound num / den on a line parameter, den > 0 (den 0: none yet). Kept as a fraction so
 * that narrowing compares by multiplication: the M4F divides in 14 cycles, multiplies in 1. */
typedef struct {
    float num, den;
} bound_t;

/* Narrows [lo, hi] to the t with a t >= c (a line parameter against one half-plane).
 * Returns false when the half-plane holds no t (parallel to the line and outside). */
static bool narrow(float a, float c, bound_t *lo, bound_t *hi)
{
    if (fabsf(a) < EPS) {
        return c <= EPS; /* parallel: all or nothing */
    }
    if (a > 0.0f) {
        if (lo->den == 0.0f || c * lo->den > lo->num * a) { /* t >= c / a, tighter */
            lo->num = c;
            lo->den = a;
        }
    } else if (hi->den == 0.0f || c * hi->den > hi->num * a) { /* t <= (-c) / (-a), tighter */
        hi->num = -c;
        hi->den = -a;
    }
    return true;
}

/* The point of the line n_k . y = b_k closest to y0 that satisfies the box and the
 * half-planes before k. Returns false if there is none (numerical breakdown only). */
static bool solve_on_line(const tsc_proj2_half_plane_t *hp, size_t k, const tsc_proj2_box_t *box, float y01, float y02,
                          float *y1, float *y2)
{
    const tsc_proj2_half_plane_t *c = &hp[k];
    const float inv_norm2 = 1.0f / (c->n1 * c->n1 + c->n2 * c->n2);
    const float q1 = c->b * c->n1 * inv_norm2, q2 = c->b * c->n2 * inv_norm2; /* the point nearest 0 */
    const float d1 = -c->n2, d2 = c->n1;                                       /* its direction */
    bound_t lo = {0.0f, 0.0f}, hi = {0.0f, 0.0f};
    bool ok = narrow(d1, box->v_min - q1, &lo, &hi) && narrow(-d1, q1 - box->v_max, &lo, &hi) &&
              narrow(d2, -box->y2_max - q2, &lo, &hi) && narrow(-d2, q2 - box->y2_max, &lo, &hi);
    for (size_t j = 0u; ok && j < k; j++) {
        ok = narrow(hp[j].n1 * d1 + hp[j].n2 * d2, hp[j].b - (hp[j].n1 * q1 + hp[j].n2 * q2), &lo, &hi);
    }
    /* the box bounds t on both sides: |d| = |n_k| > 0 */
    if (!ok || lo.den == 0.0f || hi.den == 0.0f || lo.num * hi.den > hi.num * lo.den + EPS * lo.den * hi.den) {
        return false;
    }
    float t = (d1 * (y01 - q1) + d2 * (y02 - q2)) * inv_norm2;
    if (t * lo.den < lo.num) {
        t = lo.num / lo.den;
    } else if (t * hi.den > hi.num) {
        t = hi.num / hi.den;
    }
    *y1 = q1 + t * d1;
    *y2 = q2 + t * d2;
    return true;
}

int tsc_proj2_project(const tsc_proj2_half_plane_t *hp, size_t k, const tsc_proj2_box_t *box, float y01,
                      float y02, float *y1, float *y2)
{
    *y1 = tsc_clamp_f(y01, box->v_min, box->v_max);
    *y2 = tsc_clamp_f(y02, -box->y2_max, box->y2_max);
    for (size_t j = 0u; j < k; j++) {
        if (hp[j].n1 * *y1 + hp[j].n2 * *y2 < hp[j].b - EPS && !solve_on_line(hp, j, box, y01, y02, y1, y2)) {
            return TSC_PROJ2_EEMPTY;
        }
    }
    return TSC_PROJ2_OK;
}
