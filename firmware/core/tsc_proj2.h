/* The point closest to a given one in a box and a set of half-planes, in 2-D: the least-
 * change step of the safety filter (tsc_safety.h), which works in body coordinates
 * y = (v, l omega).
 *
 * The incremental algorithm: start from the given point clamped to the box; each half-plane
 * the point so far breaks moves it to the nearest point of that half-plane's line that keeps
 * the box and the half-planes before it (a 1-D problem: an interval on the line). The
 * objective being strictly convex, the optimum under one more broken constraint lies on that
 * constraint's line, so the result is the exact Euclidean projection (up to rounding).
 * Pure, float only, no allocation; cost O(k) with no constraint broken, O(k^2) at most.
 */
#ifndef TSC_PROJ2_H
#define TSC_PROJ2_H

#include <stdbool.h>
#include <stddef.h>

/* n . y >= b; n need not be a unit vector. */
typedef struct {
    float n1, n2;
    float b;
} tsc_proj2_half_plane_t;

/* v_min <= y1 <= v_max, |y2| <= y2_max (v_min <= v_max, y2_max >= 0). */
typedef struct {
    float v_min, v_max;
    float y2_max;
} tsc_proj2_box_t;

typedef enum {
    TSC_PROJ2_OK = 0,
    TSC_PROJ2_EEMPTY = -1    /* the half-planes and the box have no point in common */
} tsc_proj2_result_t;

/* The point of the box and hp[0..k) near (y01, y02), in (*y1, *y2). Returns TSC_PROJ2_OK, or
 * TSC_PROJ2_EEMPTY (then *y1, *y2 hold the point reached so far, which breaks a constraint).
 * Cost: k dot products, plus at most k line solves of O(k) multiplications and 3 divisions
 * each. */
int tsc_proj2_project(const tsc_proj2_half_plane_t *hp, size_t k, const tsc_proj2_box_t *box, float y01,
                      float y02, float *y1, float *y2);

#endif
