/* In-process closed-loop fleet simulator: the dispatcher core (dispatch/tsc_dispatch.h) and N
 * robots (tsc_sim_rig.h: the firmware's robot loop on the simulated base) on an in-memory
 * CAN bus, in simulated time. No sockets, no threads, no wall clock: a deployment of the
 * paper's 4 robots runs in milliseconds and is deterministic.
 *
 * It runs the product's code: the dispatcher core as tsc-dispatch runs it, the node, robot
 * loop and Kobuki driver as tsc-robot-sil runs them, the optimizer through the dispatcher's
 * planning jobs. What is simulated:
 *  - The bus: a frame sent by anyone reaches every other station at once (no arbitration
 *    delay, no loss, no error frames). The host takes a frame when it is sent; a robot at its
 *    next loop tick (tsc_node_rx_max per tick; the rest waits in its inbox).
 *  - The clock: one simulated microsecond counter. The robots tick every loop period from
 *    t = 0, in node order (later by the pauses a stall setting draws); the host runs at every frame, whenever the core is due
 *    (out.next_due_us, at least every TSC_HOST_HEARTBEAT_PERIOD_MS) and when a planning job
 *    completes. Jobs run to completion in the calling thread and are handed back
 *    plan_latency_s of simulated time later (default 0: at once).
 *  - The bases: tsc_plant (Kobuki with its wheel and acceleration limits, or the ideal
 *    unicycle), optionally with the plant's seeded wheel noise, slip and gyro noise.
 *  - The floor: every robot is a disc of its footprint radius. After each loop period,
 *    two discs that overlap are pushed apart along the line of their centres, each by half
 *    the overlap (rigid bodies of equal mass; the wheels slip, the encoders do not see it),
 *    and a robot whose front half (within 90 degrees of its heading) is touched reports it on
 *    its bumper as a Kobuki does (right, centre within 30 degrees, left) until the contact
 *    ends. The node stops its base on a bumper event. With dispatch.separation_m 0 (the paper's
 *    model, for comparison) the robots are points: contacts are counted, not resolved.
 * Ground truth is sampled every sample_period_s: the true poses, the node states and H at the
 * true positions (tsc_opt_cost with every robot's speed).
 *
 * Host code: heap (one allocation per run plus the growing sample record), no I/O. */
#ifndef TSC_SIM_H
#define TSC_SIM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "dispatch/tsc_dispatch.h"
#include "sim/tsc_sim_rig.h"

#define TSC_SIM_ROBOTS_MAX 127u

/* Sees every frame put on the bus, at its simulated time (from_host: sent by the dispatcher). */
typedef void (*tsc_sim_tap_fn)(void *ctx, uint64_t t_us, const tsc_can_frame_t *f, bool from_host);

/* Where a run is, for a progress display: given to cfg->progress after every ground-truth
 * sample (every sample_period_s of simulated time). */
typedef struct {
    double t_s, max_time_s;         /* simulated time now, and where the run gives up */
    uint8_t host_state;             /* TSC_WIRE_HOST_STATE_*: the dispatcher's (scripted: DEPLOYING) */
    bool deployed;                  /* deployment reported (then settle_s and the stop follow) */
    uint32_t jobs;                  /* planning jobs run so far */
    double H_s;                     /* H at the true positions of this sample */
} tsc_sim_progress_t;

typedef void (*tsc_sim_progress_fn)(void *ctx, const tsc_sim_progress_t *p);

/* A robot as it is switched on: node id, true start pose, configured speed, footprint. The
 * node's odometry starts at the true pose. */
typedef struct {
    uint8_t node_id;        /* 1..127, distinct */
    double x_m, y_m, theta_rad;
    double speed_m_s;
    double radius_m;        /* footprint; 0: a Kobuki's (TSC_SAFETY_DEFAULT_RADIUS_M) */
    double tx_m, ty_m;      /* scripted mode: its target */
    /* faults: its frames reach nobody in [mute_from_s, mute_to_s) (a stale peer); it dies at
     * dies_s (its controller stops, its base stops on the command timeout: a dead peer) */
    bool mute;
    double mute_from_s, mute_to_s;
    bool dies;
    double dies_s;
} tsc_sim_robot_t;

typedef struct {
    tsc_dispatch_config_t dispatch;      /* the dispatcher's settings (expected_robots: see new) */
    tsc_profile_t profile;          /* every robot's node and base */
    double unicycle_omega_max_rad_s;/* the nodes' start-up limit and the unicycle base's */
    uint32_t plant_seed;            /* base disturbances (robot k's base: seed + node id) */
    double wheel_noise_frac, slip_max, gyro_noise_rad;
    double plan_latency_s;          /* simulated time a planning job takes (>= 0) */
    /* Scheduling delays, as a loaded host gives tsc-dispatch and tsc-robot-sil: each job takes
     * up to plan_jitter_s more; each robot, at a rate of stall_rate_hz, pauses for up to
     * stall_max_s (its node and base stand still, its clock falls behind the host's, as
     * tsc-robot-sil's simulated time pauses when it is scheduled late). Uniform draws from
     * delay_seed; all 0: none. */
    double plan_jitter_s;
    double stall_max_s;
    double stall_rate_hz;
    uint32_t delay_seed;
    double sample_period_s;         /* ground-truth samples, >= one loop period */
    double settle_s;                /* after deployment, run on this long */
    bool stop;                      /* then stop the fleet (TSC_ESTOP) and run until confirmed */
    double max_time_s;              /* give up when not finished by then */
    tsc_sim_tap_fn tap;             /* NULL: none */
    void *tap_ctx;
    tsc_sim_progress_fn progress;   /* NULL: none; the caller decides what to show, and when */
    void *progress_ctx;
    /* scripted mode, instead of the dispatcher: a host that sends heartbeats every
     * TSC_HOST_HEARTBEAT_PERIOD_MS (until host_lost_s, if host_lost) and at script_start_s
     * each robot its target as one final waypoint (and, with dispatch.separation_m 0, the
     * TSC_CONFIG SAFETY page that turns avoidance off). Deployed: every robot alive holds. */
    bool scripted;
    double script_start_s;
    bool host_lost;
    double host_lost_s;
    /* the fraction of TSC_POSE frames that reach no other robot (seeded by plant_seed), as a
     * lossy bridge between them would drop them */
    double pose_loss;
    /* authentication (tsc_sec.h): every frame sealed and verified as on a real bus, with the
     * keys derived from fleet_key; seeds are fixed by plant_seed and the node id, so a run
     * stays deterministic */
    bool authenticate;
    uint8_t fleet_key[32];
} tsc_sim_config_t;

/* One ground-truth sample. */
typedef struct {
    double t_s;
    double H_s;                     /* H at the true positions */
} tsc_sim_sample_t;

typedef struct {
    bool deployed;                  /* the dispatcher reported deployment */
    bool finished;                  /* the dispatcher finished (stop confirmed, or fatal) */
    int exit_code;                  /* the dispatcher's, when finished */
    bool timed_out;                 /* max_time_s reached first */
    double first_wp_s;              /* first waypoint sent (NAN: none) */
    double deployed_s;              /* deployment reported (NAN: never) */
    double end_s;
    uint64_t host_frames, robot_frames; /* frames on the bus */
    uint64_t robot_ticks;
    uint32_t jobs;                  /* planning jobs run */
    uint32_t stalls;                /* robot pauses drawn */
    double stalled_s;               /* their total, over all robots */
    uint32_t inbox_dropped, outbox_dropped, host_out_dropped; /* all 0 unless a bug */
    tsc_dispatch_closest_t closest;      /* true closest approach of two centres, at loop ticks */
    uint32_t contacts;              /* pairs coming into contact (footprints overlapping) */
} tsc_sim_stats_t;

typedef struct tsc_sim tsc_sim_t;

/* Defaults: tsc_dispatch_config_default (direct mode, global), Kobuki, unicycle omega_max pi,
 * no disturbances, no planning latency, samples every 0.1 s, settle 1 s, stop at the end,
 * max 600 s, no tap, no progress. */
void tsc_sim_config_default(tsc_sim_config_t *cfg);

/* A simulator for the clients (n >= 1; copied; H is measured with them) and m robots
 * (1..TSC_SIM_ROBOTS_MAX; copied).
 * When cfg->dispatch.expected_robots is 0 it is set to m. NULL with the reason in err when a
 * setting, a robot or the dispatcher refuses, or memory is short. */
tsc_sim_t *tsc_sim_new(const tsc_sim_config_t *cfg, const tsc_dispatch_clients_t *clients,
                       const tsc_sim_robot_t *robots, size_t m, char *err, size_t err_size);
void tsc_sim_free(tsc_sim_t *s);

/* Runs until the dispatcher finished, or deployment + settle_s (+ the stop when cfg->stop),
 * or max_time_s. Returns 0 when deployed (and, with stop, the stop confirmed), 1 when not,
 * TSC_SIM_ENOMEM when out of memory. Call once. Cost: per loop period m robot ticks and m plant steps,
 * plus the dispatcher's calls and its planning jobs. */
int tsc_sim_run(tsc_sim_t *s);

/* ---- results (valid until tsc_sim_free) ------------------------------------------------ */

tsc_sim_stats_t tsc_sim_stats(const tsc_sim_t *s);

/* The dispatcher core, for its record (events, H samples, waypoints, summary logs); NULL in
 * scripted mode. */
const tsc_dispatch_t *tsc_sim_dispatcher(const tsc_sim_t *s);

size_t tsc_sim_robots(const tsc_sim_t *s);
const tsc_sim_robot_t *tsc_sim_robot(const tsc_sim_t *s, size_t i);
const tsc_sim_rig_t *tsc_sim_rig(const tsc_sim_t *s, size_t i);

/* Robot i's bumper contacts (times one of its bumpers came on). */
uint32_t tsc_sim_bumps(const tsc_sim_t *s, size_t i);

/* Ground-truth samples k = 0..count-1: sample k, and robot i's true pose and node state at
 * it. */
size_t tsc_sim_samples(const tsc_sim_t *s);
tsc_sim_sample_t tsc_sim_sample(const tsc_sim_t *s, size_t k);
tsc_plant_pose_t tsc_sim_sample_pose(const tsc_sim_t *s, size_t k, size_t i);
uint8_t tsc_sim_sample_state(const tsc_sim_t *s, size_t k, size_t i);

/* The TSC_POSE rows the dispatcher received (its view of the trajectories), in order. */
size_t tsc_sim_rows(const tsc_sim_t *s);
const tsc_dispatch_row_t *tsc_sim_row(const tsc_sim_t *s, size_t k);

/* The true final positions (px_m, py_m: [m]) and H there; assign [n] (robot index per
 * client) and count [m] may be NULL. */
double tsc_sim_final(const tsc_sim_t *s, double *px_m, double *py_m, uint32_t *assign,
                     size_t *count);

#endif
