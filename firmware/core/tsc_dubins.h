/* Relaxed Dubins distance: the length of the shortest path with curvature at most 1/r_min
 * from a pose to a point, final heading free (Bui, Soueres, Boissonnat, Laumond 1994; the
 * closed form is written out in firmware/core/README.md, "Relaxed-Dubins bound"). It is a lower bound on the path of any forward-moving
 * vehicle whose turning radius is at least r_min, so the regulator's paths are measured
 * against it.
 *
 * Float only, no state, no allocation. Cost: one sqrtf, one atan2f and one acosf (plus one
 * more sqrtf and acosf when the point lies inside the turning circle). */
#ifndef TSC_DUBINS_H
#define TSC_DUBINS_H

#include "core/tsc_types.h"

/* Length (m) of the shortest path from the origin, heading +x, to the point (x_m, y_m) in
 * that body frame, with turning radius r_min_m.
 * Preconditions: all arguments finite, r_min_m >= 0 (0 gives the straight-line distance).
 * The result is finite and >= hypot(x_m, y_m) (up to float rounding). */
float tsc_dubins_length_m(float x_m, float y_m, float r_min_m);

/* Same, from a world-frame pose to a world-frame point. */
float tsc_dubins_pose_to_point_m(const tsc_pose_t *pose, tsc_point_t target, float r_min_m);

#endif
