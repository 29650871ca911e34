/* Plain data types shared by the firmware core modules (regulator, odometry, node).
 * Float only: the core runs on a Cortex-M4F with a single-precision FPU. */
#ifndef TSC_TYPES_H
#define TSC_TYPES_H

#include <float.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>

/* Planar pose in the fleet's world frame. theta is wrapped to (-pi, pi]. */
typedef struct {
    float x_m;
    float y_m;
    float theta_rad;
} tsc_pose_t;

/* Point in the world frame. */
typedef struct {
    float x_m;
    float y_m;
} tsc_point_t;

/* Base profiles: what limits the turn rate. */
typedef enum {
    TSC_PROFILE_KOBUKI = 0,   /* Kobuki: wheel speed 0.7 m/s, wheelbase 0.23 m */
    TSC_PROFILE_UNICYCLE = 1  /* the paper's ideal unicycle, omega_max configured */
} tsc_profile_t;

/* isfinite() without a library call: newlib's is a call to __fpclassifyf, and the loop's
 * hot path checks every input. False for NaN (the comparison fails) and for +-inf. */
static inline bool tsc_finite_f(float x)
{
    return fabsf(x) <= FLT_MAX;
}

/* fminf/fmaxf/clamp without the library calls (newlib's do not inline); for non-NaN input,
 * where they agree with fminf and fmaxf. */
static inline float tsc_min_f(float a, float b)
{
    return a < b ? a : b;
}

static inline float tsc_max_f(float a, float b)
{
    return a > b ? a : b;
}

static inline float tsc_clamp_f(float v, float lo, float hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

#endif
