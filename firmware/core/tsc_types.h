/* Plain data types shared by the firmware layers (core, port, robot) and the host's SocketCAN
 * edge; nothing here depends on anything but the C library.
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

/* Health figures the port and the base driver report each step (copied into TSC_DIAG; every
 * counter counts since boot). */
typedef struct {
    uint8_t can_tx_errors;      /* controller error counters */
    uint8_t can_rx_errors;
    uint8_t can_state;          /* TSC_WIRE_CAN_STATE_* */
    uint32_t bus_off_count;     /* recoveries from bus-off since boot */
    uint32_t can_rx_overruns;   /* received frames lost before the node saw them */
    uint32_t base_bytes_dropped;/* base link bytes the parser threw away */
    uint32_t base_rx_overruns;  /* base link bytes lost on receive (UART overrun, full ring) */
    uint32_t base_rx_errors;    /* base link bytes with a framing, parity or noise error */
    uint32_t loop_overruns;     /* steps that started late by more than a period */
    uint8_t base_info;          /* TSC_WIRE_BASE_INFO_*: the base's identity, asked at start */
    uint32_t base_hardware;     /* 0x00MMmmpp, when IDENTIFIED */
    uint32_t base_firmware;
    uint32_t base_unique_id[3];
} tsc_health_t;

/* splitmix64 (Steele, Lea, Flood 2014): the next 64 random bits of the stream *state. Tiny,
 * seedable, the same sequence on every platform: the simulated world's noise, the fault
 * bridge, the tests and the optimizer's search all draw from it (nothing on the robot does).
 * A uniform double in [0, 1) is (double)(tsc_splitmix64(s) >> 11) * 0x1.0p-53. */
static inline uint64_t tsc_splitmix64(uint64_t *state)
{
    uint64_t z = (*state += 0x9E3779B97F4A7C15u);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9u;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBu;
    return z ^ (z >> 31);
}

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
