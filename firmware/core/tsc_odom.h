/* Odometry for a Kobuki-style differential base: pose from 16-bit wrapping wheel encoders and
 * the gyro heading, plus an external pose fix (camera localizer) folded in.
 *
 * Pure core: a function of its state and inputs, float only, no heap, no I/O.
 * Documentation: firmware/core/odom.md.
 */
#ifndef TSC_ODOM_H
#define TSC_ODOM_H

#include <stdbool.h>
#include <stdint.h>

#include "core/tsc_types.h"

/* Outcomes (non-negative) and the error code (negative) of the functions below, as int. */
typedef enum {
    TSC_ODOM_OK = 0,
    TSC_ODOM_INITIALISED = 1, /* first sample: references taken, pose unchanged */
    TSC_ODOM_REJECTED = 2,    /* implausible jump: sample held back, pose unchanged */
    TSC_ODOM_REBASED = 3,     /* the held sample was real: references moved to it */
    TSC_ODOM_EINVAL = -1      /* argument refused, state unchanged */
} tsc_odom_result_t;

typedef struct {
    float tick_rad;        /* wheel angle per encoder tick (Kobuki 0.002436916871363930) */
    float wheel_radius_m;  /* Kobuki 0.035 */
    float wheelbase_m;     /* Kobuki 0.230 */
    float max_step_m;      /* largest plausible wheel travel per sample; 0 disables the gate */
    float max_turn_rad;    /* largest plausible heading change per sample; 0 disables */
} tsc_odom_config_t;

/* One base sample, as decoded from a Kobuki feedback packet. */
typedef struct {
    uint16_t left_ticks;   /* CoreSensors left_encoder */
    uint16_t right_ticks;  /* CoreSensors right_encoder */
    bool has_gyro;         /* Inertia present in the packet */
    int16_t gyro_cdeg;     /* Inertia angle, 1/100 degree, wraps at +-18000 */
} tsc_odom_sample_t;

/* State. Read the pose through tsc_odom_pose(); other fields are private. */
typedef struct {
    tsc_odom_config_t cfg;
    tsc_pose_t pose;
    bool have_ref;
    bool have_held;
    tsc_odom_sample_t ref;    /* last accepted sample */
    tsc_odom_sample_t held;   /* last rejected sample */
} tsc_odom_t;

/* Kobuki geometry; gates of 0.1 m and 0.5 rad per sample (nominal at 50 Hz and 0.7 m/s:
 * 0.014 m and 0.063 rad), so several lost packets in a row still pass. */
void tsc_odom_config_kobuki(tsc_odom_config_t *cfg);

/* Starts at `start` (theta wrapped to (-pi, pi]); the first sample only takes references.
 * Returns TSC_ODOM_OK, or TSC_ODOM_EINVAL (state untouched) if tick, radius or wheelbase is
 * not finite and > 0, a gate is negative or not finite, or the start pose is not finite. */
int tsc_odom_init(tsc_odom_t *o, const tsc_odom_config_t *cfg, const tsc_pose_t *start);

/* Advances the pose by one sample; feed every feedback packet. Wheel travel is
 * (int16_t)(curr - last) ticks, heading change the gyro increment wrapped to +-180 deg (or
 * the encoders' (dr - dl)/b when the sample has no gyro or the gyro reference is new).
 * Position moves along the exact arc of (ds, dtheta).
 * Gate: a sample whose wheel travel or turn exceeds max_step_m / max_turn_rad (a corrupted
 * packet that passed the 8-bit checksum, or a reset base) is held back and REJECTED, the
 * references stay. If the next sample is plausible from the held one but not from the
 * references, the jump was real (e.g. a gap in the stream): the references move to the held
 * sample (the motion across the gap is lost), the step from it is applied, and REBASED is
 * returned. Returns TSC_ODOM_INITIALISED on the first sample, TSC_ODOM_OK normally.
 * Cost: O(1). */
int tsc_odom_update(tsc_odom_t *o, const tsc_odom_sample_t *s);

/* Folds in an external pose fix: p += gain * (fix - p) on x and y, and, if has_theta, on the
 * heading along the shorter way round. gain in [0, 1]: 0 ignores the fix, 1 replaces the
 * estimate. Encoder and gyro references are kept, so later samples continue from the fixed
 * pose. Returns TSC_ODOM_OK, or TSC_ODOM_EINVAL (pose untouched) for a non-finite value or a
 * gain outside [0, 1]. Cost: O(1). */
int tsc_odom_fix(tsc_odom_t *o, float x_m, float y_m, bool has_theta, float theta_rad, float gain);

/* Current pose estimate, theta in (-pi, pi]. */
tsc_pose_t tsc_odom_pose(const tsc_odom_t *o);

#endif
