/* Plant: a simulated Kobuki (or ideal unicycle) that speaks the Kobuki serial protocol.
 *
 * It consumes base-control packets, integrates a differential-drive base in simulated time
 * and emits a real Kobuki's feedback packet every feedback period (50 Hz: CoreSensors, Dock
 * IR, Inertia, Cliff, Current, raw 3-D gyro, GP input; 77 or 83-byte payloads), and answers
 * Request Extra (hardware and firmware version, unique id) and Get Controller Gain
 * (Controller Info) with a packet after the next one. Shaped for an in-process pipe:
 *
 *     tsc_plant_rx(&plant, cmd_bytes, n);       firmware -> base
 *     tsc_plant_step(&plant, dt_s);             advance simulated time
 *     n = tsc_plant_tx(&plant, buf, cap);       base -> firmware
 *
 * or, for the pty mode, the same three calls around read()/write() on the pty master.
 * Simulation code: double inside, no heap, no I/O, deterministic for a given seed.
 * Model and choices: firmware/sil/README.md.
 */
#ifndef TSC_PLANT_H
#define TSC_PLANT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "core/tsc_types.h"
#include "kobuki/tsc_kobuki.h"

#define TSC_PLANT_TX_CAP 2048u  /* feedback bytes buffered until tsc_plant_tx (23 packets) */
#define TSC_PLANT_GYRO_PERIOD_S 0.008 /* raw gyro samples: 2 or 3 per 20 ms packet */

typedef enum {
    TSC_PLANT_OK = 0,
    TSC_PLANT_EINVAL = -1  /* a configuration value out of range (tsc_plant_config_check) */
} tsc_plant_err_t;

typedef struct {
    tsc_profile_t profile;       /* KOBUKI: wheel and acceleration limits; UNICYCLE: exact */
    double wheelbase_m;          /* 0.230 */
    double wheel_radius_m;       /* 0.035 */
    double tick_rad;             /* 0.002436916871363930 (2578.33 ticks per turn) */
    double wheel_speed_max_m_s;  /* 0.7, per wheel (KOBUKI) */
    double omega_max_rad_s;      /* KOBUKI: pi (180 deg/s); UNICYCLE: |omega| clamp */
    double accel_max_m_s2;       /* 0.3 (KOBUKI) */
    double alpha_max_rad_s2;     /* 3.5 (KOBUKI) */
    double substep_s;            /* integration step, default 0.5 ms (2 kHz) */
    double feedback_period_s;    /* 0.02 (50 Hz) */
    double cmd_timeout_s;        /* stop when no base control arrives this long; 0 = never */
    double x_m, y_m, theta_rad;  /* start pose in the world frame */
    uint16_t left_encoder_start; /* encoder counts at power-on */
    uint16_t right_encoder_start;
    uint32_t seed;               /* disturbances below are deterministic for a seed */
    double wheel_noise_frac;     /* std of each wheel's relative speed error, per period */
    double slip_max;             /* per-wheel slip fraction, uniform in [0, slip_max] */
    double gyro_noise_rad;       /* std of white noise on the reported gyro angle */
    uint32_t hardware_version;   /* answers to Request Extra: 0x00MMmmpp, default 1.0.4 */
    uint32_t firmware_version;   /* default 1.2.0 (kobuki_core recommends 1.1.4 or 1.2.0) */
    uint32_t unique_id[3];       /* the base's 96-bit id */
    bool answer_requests;        /* false: a base that never answers Request Extra / gains */
} tsc_plant_config_t;

typedef struct {
    double x_m;
    double y_m;
    double theta_rad;            /* wrapped to (-pi, pi] */
} tsc_plant_pose_t;

typedef struct {
    double t_s;                  /* simulated time since init */
    double v_m_s;                /* executed body twist (commanded wheels, before slip) */
    double omega_rad_s;
    double v_left_m_s;           /* wheel rim speeds */
    double v_right_m_s;
    double cmd_v_m_s;            /* last base control received, decoded */
    double cmd_omega_rad_s;
    bool cmd_timed_out;          /* no command for cmd_timeout_s: target is zero */
    uint16_t left_encoder;
    uint16_t right_encoder;
    int16_t gyro_cdeg;           /* as reported (noise included) */
    uint32_t commands;           /* base-control sub-payloads received */
    uint32_t timeouts;           /* times the command timeout tripped */
    uint32_t feedback_packets;   /* packets queued for tx */
    uint32_t tx_overflows;       /* packets dropped because tsc_plant_tx was not called */
    uint32_t version_requests;   /* Request Extra sub-payloads received */
    uint32_t controller_requests;/* Get Controller Gain sub-payloads received */
    uint32_t answers;            /* answer packets queued */
    tsc_kobuki_stats_t rx;       /* command-stream parser counters */
} tsc_plant_status_t;

/* State. Private: use the functions below. */
typedef struct {
    tsc_plant_config_t cfg;
    tsc_kobuki_parser_t parser;
    double t_s;
    double next_feedback_s;
    double last_cmd_s;           /* < 0: no command yet */
    double x_m, y_m, theta_rad;  /* true pose, theta unwrapped */
    double v_m_s, omega_rad_s;   /* executed twist */
    double v_left_m_s, v_right_m_s;
    double cmd_v_m_s, cmd_omega_rad_s;       /* last base control, decoded */
    double target_v_m_s, target_omega_rad_s; /* what the base drives to (0 after timeout) */
    double phi_left_rad, phi_right_rad; /* wheel angles since power-on */
    double noise_left, noise_right; /* relative wheel-speed errors of this period */
    double slip_left, slip_right;
    double gyro_noise_now_rad;
    uint64_t gyro_index;         /* the next raw gyro sample is at gyro_index * period */
    tsc_kobuki_gyro_raw_t gyro;  /* samples since the last packet */
    uint64_t rng;
    bool cmd_timed_out;
    uint16_t pending_request;    /* Request Extra flags to answer after the next packet */
    bool pending_controller;
    uint32_t commands, timeouts, feedback_packets, tx_overflows;
    uint32_t version_requests, controller_requests, answers;
    uint8_t bumper;              /* bumper bits reported in CoreSensors */
    uint8_t tx[TSC_PLANT_TX_CAP];
    size_t tx_head, tx_len;
} tsc_plant_t;

/* Defaults for a profile: Kobuki geometry and limits (README.md), 2 kHz sub-steps, 50 Hz
 * feedback, 0.6 s command timeout, start at the origin, no disturbances, hardware 1.0.4,
 * firmware 1.2.0, unique id 0x4B4F4255 0x4B490000 0x00000001, requests answered.
 * UNICYCLE keeps the geometry (for the encoders) and sets omega_max to pi. */
void tsc_plant_config_default(tsc_plant_config_t *cfg, tsc_profile_t profile);

/* Returns TSC_PLANT_OK if cfg is usable, else TSC_PLANT_EINVAL; *why (why may be NULL) is then
 * a short reason ("substep_s must be in (0, 0.01]", ...), NULL when usable. */
int tsc_plant_config_check(const tsc_plant_config_t *cfg, const char **why);

/* Powers the base on at rest at the start pose, time 0. The first feedback packet is queued
 * at time 0. Returns TSC_PLANT_EINVAL if tsc_plant_config_check refuses cfg. */
int tsc_plant_init(tsc_plant_t *p, const tsc_plant_config_t *cfg);

/* Bytes from the firmware (the base's RX line), any split. Every base-control packet sets
 * the target twist, which is kept until the next one (or the timeout). Request Extra and Get
 * Controller Gain are answered (unless answer_requests is false) with one packet right after
 * the next feedback packet: the requested sub-payloads of hardware version, firmware
 * version, unique id (in that order), then Controller Info. Cost: O(n). */
void tsc_plant_rx(tsc_plant_t *p, const uint8_t *bytes, size_t n);

/* Advances simulated time by dt_s (> 0; other values are ignored): sub-steps of at most
 * substep_s, split exactly at feedback instants, each integrating the exact arc of the
 * sub-step's mean twist. Feedback packets fall due every feedback_period_s. Cost: about
 * dt_s / substep_s sub-steps. */
void tsc_plant_step(tsc_plant_t *p, double dt_s);

/* Moves up to cap queued feedback bytes into buf; returns the count. */
size_t tsc_plant_tx(tsc_plant_t *p, uint8_t *buf, size_t cap);

/* Contact with another body (the simulator's world, host/sim): the Kobuki's bumper bits
 * (TSC_PLANT_BUMPER_*) reported in every CoreSensors packet from the next one on, until set
 * again (0: released). */
#define TSC_PLANT_BUMPER_RIGHT 0x01u
#define TSC_PLANT_BUMPER_CENTRE 0x02u
#define TSC_PLANT_BUMPER_LEFT 0x04u
void tsc_plant_set_bumper(tsc_plant_t *p, uint8_t bumper);

/* Moves the true pose by (dx_m, dy_m) without turning the wheels: another body pushes the
 * base, whose wheels slip, so the encoders and the gyro do not see it. */
void tsc_plant_push(tsc_plant_t *p, double dx_m, double dy_m);

/* Ground truth, for tests and trajectory logs. */
tsc_plant_pose_t tsc_plant_pose(const tsc_plant_t *p);
void tsc_plant_status(const tsc_plant_t *p, tsc_plant_status_t *st);

#endif
