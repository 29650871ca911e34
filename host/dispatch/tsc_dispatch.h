/* The dispatcher core: the paper's extremum-seeking deployment loop (Steps 0-3) over CAN.
 *
 * A pure state machine. Inputs: the time (microseconds of the caller's clock; simulated time
 * in tsc-dispatch), every frame received from the bus, finished planning jobs, client-set
 * changes and a stop request. Outputs: the frames to send, events, telemetry rows, and
 * planning jobs for the caller to run (tsc_dispatch_job.h). No I/O, no clock, no threads.
 *
 * What it does:
 *  - Host heartbeat every TSC_HOST_HEARTBEAT_PERIOD_MS from the first tick until the caller
 *    stops calling, with the current plan epoch and host state.
 *  - Discovery: a robot counts once its heartbeat and its pose were heard. Discovery ends
 *    when expected_robots are known or after discover_timeout_ms; with none, the core
 *    finishes with TSC_DISPATCH_EXIT_NO_ROBOTS. Robots heard later join the fleet.
 *  - Configuration: the four TSC_CONFIG pages (speed from tsc_dispatch_set_speed or else the
 *    robot's heartbeat; profile; gains; eta, arrival radius, watchdog; telemetry periods),
 *    each acknowledged (tsc_dispatch_link.h: stop-and-wait, retransmission with exponential
 *    backoff). A refusal excludes the robot and is reported with its reason and signal.
 *    A robot found latched in ESTOP at discovery is excluded, or released first when
 *    clear_estop is set.
 *  - Plans: each plan is a new epoch (the first is one past the newest epoch any robot
 *    reports, so a restarted dispatcher takes the fleet over). direct mode: the converged
 *    optimum as one final waypoint per robot; after arrival the optimum is recomputed from
 *    the measured poses and the fleet is deployed when it moves less than tolerance_m.
 *    paper mode: one optimizer iteration per waypoint from the measured poses (Step 1),
 *    sent, then waited for until every robot reports it reached and a pose is heard after
 *    that report (Step 2: no clock ends it; robots still on the way after max_i (rho_i/lambda_i
 *    + delta_k,i) + 1 s, delta_k = eta rho/lambda of eq. 22, are named once in an event); then
 *    the next iteration (Step 3) from where the robots stopped, a robot within the arrival
 *    radius (+ TSC_DISPATCH_AT_TARGET_SLACK_M) of its iterate counting as at it, the paper's
 *    P(t_k+1) = P^k+1 (from the raw poses, mm-scale differences decided between the paper's
 *    fixed point and another 10 % worse: dispatch/README.md). The iterate that moves less than
 *    tolerance_m (or the max_iter-th) is sent with Final = 1; when TSC_DISPATCH_STALL_ITERS
 *    iterations bring no better planned H (the iterates circle), the best iterate is sent as
 *    the final one. The plan thus depends on the clients and the start poses only, not on how
 *    fast the host runs.
 *  - Faults: a robot silent for lost_timeout_ms is lost; its clients are re-planned among
 *    the rest (new epoch). A robot heard again, rebooted, released from ESTOP or that
 *    dropped its plan (SAFE_STOP or IDLE after adopting the epoch) is configured again and
 *    re-planned in. A client-set change re-plans from the current poses.
 *  - Stop: a broadcast TSC_ESTOP STOP, repeated until every live robot acknowledged it or
 *    reports ESTOP, or stop_timeout_ms passed.
 */
#ifndef TSC_DISPATCH_H
#define TSC_DISPATCH_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "dispatch/tsc_dispatch_clients.h"
#include "dispatch/tsc_dispatch_err.h"
#include "dispatch/tsc_dispatch_job.h"
#include "dispatch/tsc_dispatch_link.h"
#include "opt/tsc_opt.h"
#include "traffic/tsc_traffic.h"
#include "tsc_proto.h"

#define TSC_DISPATCH_NODES (TSC_NODE_ID_MAX + 1u) /* robots are indexed by node id 1..127 */
#define TSC_DISPATCH_TX_MAX 512u
#define TSC_DISPATCH_EVENTS_MAX 300u
#define TSC_DISPATCH_ROWS_MAX 4u
#define TSC_DISPATCH_DETAIL_MAX 200u
#define TSC_DISPATCH_STEP_SLACK_MS 1000u   /* paper mode: Step 2 bound beyond rho/lambda + delta_k */
#define TSC_DISPATCH_AT_TARGET_SLACK_M 0.02 /* paper mode: beyond the arrival radius, still at the iterate */
#define TSC_DISPATCH_STALL_ITERS 5u        /* paper mode: iterations without a better planned H ... */
#define TSC_DISPATCH_STALL_GAIN 1e-4       /* ... by this relative margin end the epoch */
#define TSC_DISPATCH_STOP_RESEND_MS 200u   /* stop: TSC_ESTOP STOP repeated this often */
#define TSC_DISPATCH_BAD_FRAME_EVENTS 10u  /* refused robot frames reported one by one, then counted */
#define TSC_DISPATCH_DEFAULT_MARGIN_M 0.05 /* separation r_i + r_j + margin between robot centres */
#define TSC_DISPATCH_DEFAULT_RADIUS_M 0.177 /* a robot's footprint until its TSC_STATUS says (a Kobuki) */

/* Exit codes the core may finish with (tsc-dispatch returns them): exit statuses, not the
 * functions' error codes (tsc_dispatch_err.h). */
#define TSC_DISPATCH_EXIT_OK 0
#define TSC_DISPATCH_EXIT_FAIL 1
#define TSC_DISPATCH_EXIT_NO_ROBOTS 3

typedef enum { TSC_DISPATCH_MODE_DIRECT = 0, TSC_DISPATCH_MODE_PAPER = 1 } tsc_dispatch_mode_t;

typedef struct {
    tsc_dispatch_mode_t mode;
    tsc_opt_config_t opt;          /* method and its settings; paper mode: max_iter caps the
                                      waypoints per epoch (at most 127) */
    uint32_t expected_robots;      /* 1..127 */
    uint32_t discover_timeout_ms;
    uint32_t config_timeout_ms;    /* the first plan waits this long for robots still configuring */
    uint32_t lost_timeout_ms;
    uint32_t rto_min_ms;           /* retransmission timeout, doubling up to rto_max_ms */
    uint32_t rto_max_ms;
    uint32_t h_period_ms;          /* H samples */
    uint32_t stop_timeout_ms;
    uint32_t max_replans;          /* direct mode: re-plans after arrival before giving up */
    double tolerance_m;
    double certify_s;              /* each PLAN job's certificate budget (s); 0: none */
    bool clear_estop;
    /* sent to every robot over TSC_CONFIG */
    int profile;                   /* TSC_WIRE_PROFILE_*, or -1: the one the robot reports */
    double omega_max_rad_s;        /* UNICYCLE turn-rate limit */
    uint16_t loop_rate_hz;
    double p, q, k_1_s;
    double eta;
    double arrival_radius_m;
    uint16_t watchdog_ms;          /* robots' host-heartbeat timeout */
    uint16_t pose_period_ms, status_period_ms, heartbeat_period_ms;
    /* peer avoidance (the robots' safety filter and the dispatcher's traffic planning) */
    double separation_m;           /* < 0: from the footprints, r_i + r_j + margin_m; 0: off (the
                                      paper's behaviour); > 0: this between robot centres */
    double margin_m;
    /* the caller authenticates every frame (tsc_dispatch_sec.h); else the heartbeat says Insecure */
    bool authenticated;
} tsc_dispatch_config_t;

typedef enum {
    TSC_DISPATCH_EV_DISCOVERED = 0, TSC_DISPATCH_EV_DISCOVERY, TSC_DISPATCH_EV_CONFIGURED, TSC_DISPATCH_EV_NACK,
    TSC_DISPATCH_EV_EXCLUDED, TSC_DISPATCH_EV_ESTOP, TSC_DISPATCH_EV_RELEASED, TSC_DISPATCH_EV_LOST, TSC_DISPATCH_EV_BACK,
    TSC_DISPATCH_EV_REBOOTED, TSC_DISPATCH_EV_JOINED, TSC_DISPATCH_EV_PLAN_DROPPED, TSC_DISPATCH_EV_REPLAN,
    TSC_DISPATCH_EV_PLAN, TSC_DISPATCH_EV_ITERATION, TSC_DISPATCH_EV_DEPLOYED, TSC_DISPATCH_EV_CLIENTS,
    TSC_DISPATCH_EV_BAD_FRAME, TSC_DISPATCH_EV_OTHER_HOST, TSC_DISPATCH_EV_STOP, TSC_DISPATCH_EV_STOPPED,
    TSC_DISPATCH_EV_ERROR, TSC_DISPATCH_EV_TRAFFIC, TSC_DISPATCH_EV_BLOCKED, TSC_DISPATCH_EV_GONE, TSC_DISPATCH_EV_COUNT
} tsc_dispatch_event_type_t;

typedef struct {
    uint64_t t_us;
    tsc_dispatch_event_type_t type;
    uint8_t node;                  /* 0: not about one robot */
    char detail[TSC_DISPATCH_DETAIL_MAX];
} tsc_dispatch_event_t;

/* One TSC_POSE as received, with the robot's latest reported state. */
typedef struct {
    uint64_t t_us;
    uint8_t node;
    uint8_t state;                 /* TSC_WIRE_STATE_* */
    double x_m, y_m, theta_rad;
} tsc_dispatch_row_t;

typedef struct {
    uint64_t t_us;
    double measured_s;             /* H at the measured poses of the plan's robots */
    double planned_s;              /* H at the plan's current targets */
} tsc_dispatch_h_sample_t;

typedef struct {
    uint64_t t_us;                 /* first transmission */
    uint16_t epoch;
    uint8_t seq;
    bool final;
    double x_m, y_m;
} tsc_dispatch_wp_record_t;

/* The closest two robots came, centre to centre. */
typedef struct {
    bool have;
    double distance_m;
    uint64_t t_us;                 /* from the dispatcher's start */
    uint8_t a, b;                  /* the pair's node ids, a < b */
    double contact_m;              /* r_a + r_b: below this their footprints touch */
} tsc_dispatch_closest_t;

typedef enum {
    TSC_DISPATCH_ROBOT_NEW = 0,         /* heard, not configured yet */
    TSC_DISPATCH_ROBOT_CONFIGURING,
    TSC_DISPATCH_ROBOT_READY,           /* configured, available to plans */
    TSC_DISPATCH_ROBOT_EXCLUDED,        /* refused a command for good, or no usable speed */
    TSC_DISPATCH_ROBOT_ESTOP,           /* latched in ESTOP by someone else */
    TSC_DISPATCH_ROBOT_LOST
} tsc_dispatch_role_t;

typedef struct {
    bool known;
    uint8_t node;
    tsc_dispatch_role_t role;
    uint64_t first_rx_us, last_rx_us;
    bool have_heartbeat, have_pose, announced;
    /* latest telemetry */
    uint8_t state;                 /* from the latest heartbeat or status */
    uint8_t profile;
    double reported_speed_m_s;
    uint16_t reported_epoch;
    uint8_t fw_major, fw_minor;
    double x_m, y_m, theta_rad;
    uint64_t pose_us;              /* when the latest pose was heard */
    uint64_t status_us;            /* when the reported (state, seq) last changed: a pose heard since
                                    * then is one measured in that state (arrived at its target) */
    double start_x_m, start_y_m, start_theta_rad;
    bool have_status;
    uint8_t st_state, st_seq, queue_depth;
    bool st_final, st_current;     /* st_current: sent after this robot adopted the epoch */
    bool saturated, detour, base_fault;
    bool avoiding, blocked;        /* the safety filter acted / holds it from progress */
    double radius_m;               /* footprint (TSC_STATUS), TSC_DISPATCH_DEFAULT_RADIUS_M until heard */
    uint32_t avoid_periods;        /* status periods with Avoiding set */
    uint32_t avoid_episodes;       /* runs of them */
    uint32_t blocked_periods;      /* status periods with Blocked set */
    double rho_m, alpha_rad;
    uint16_t loop_overruns;
    uint16_t frames_refused;
    uint8_t base_info;             /* TSC_DIAG page BASE: TSC_WIRE_BASE_INFO_* */
    uint32_t base_hardware, base_firmware; /* 0x00MMmmpp */
    uint16_t base_id_part[6];      /* the unique id's 16-bit parts (BASE_ID pages) */
    uint8_t base_id_pages;         /* bit k: BASE_ID page k heard */
    /* configuration */
    double speed_m_s;              /* what it is (to be) configured with */
    bool speed_given;              /* from tsc_dispatch_set_speed */
    bool configured;               /* was configured once (kept across a silence) */
    /* plan */
    bool member;                   /* in the current plan */
    bool adopted;                  /* acknowledged seq 0 of the current epoch */
    bool have_target;
    double target_x_m, target_y_m; /* last waypoint pushed */
    double best_x_m, best_y_m;     /* paper mode: the best iterate of the epoch */
    bool stop_acked;
    uint32_t times_lost;
    /* traffic: a held start, and what the planner did to this robot */
    bool held;                     /* waypoints wait until release_us */
    uint64_t release_us;
    bool held_final;
    tsc_traffic_plan_t held_plan;
    uint32_t delays, detours, targets_moved;
    double delay_s;                /* total start delay */
    uint16_t blocked_epoch;        /* last epoch a Blocked report re-planned (with have_blocked) */
    bool have_blocked;
    bool gone;                     /* reported gone by the operator: robots forget it */
    tsc_dispatch_link_t link;
    tsc_dispatch_wp_record_t *wps;      /* every waypoint ever sent to it */
    size_t n_wps, cap_wps;
} tsc_dispatch_robot_t;

typedef enum {
    TSC_DISPATCH_PHASE_NONE = 0,        /* no plan yet */
    TSC_DISPATCH_PHASE_MOVING,          /* waypoints out: waiting for arrival or delta_k */
    TSC_DISPATCH_PHASE_DEPLOYED
} tsc_dispatch_phase_t;

typedef struct {
    tsc_dispatch_config_t cfg;
    tsc_dispatch_robot_t robots[TSC_DISPATCH_NODES];
    tsc_dispatch_clients_t clients;
    bool started;
    uint64_t t0_us;
    uint8_t host_state;            /* TSC_WIRE_HOST_STATE_* */
    uint64_t hb_due_us;
    uint8_t hb_counter;
    bool discovering;
    uint64_t discover_deadline_us;
    uint64_t config_deadline_us;
    bool have_epoch;
    uint16_t epoch;
    uint32_t epochs;               /* plans started */
    uint32_t generation;           /* bumped when the fleet or the clients change */
    bool job_out;
    bool need_plan;
    bool planned_once;
    tsc_dispatch_phase_t phase;
    uint64_t step_deadline_us;     /* paper mode: the Step 2 bound (reported once, decides nothing) */
    bool step_late_reported;
    uint32_t iteration;            /* paper mode: waypoints of this epoch */
    uint32_t best_iteration;       /* paper mode: the one with the lowest planned H */
    double best_H_s;
    bool final_sent;
    uint32_t replans;
    bool have_first_wp;
    uint64_t first_wp_us;
    bool deployed;
    uint64_t deployed_us;
    double H_planned_s;
    bool have_plan_H;
    tsc_dispatch_cert_t cert;           /* the last plan's certificate and its duals */
    uint64_t h_due_us;
    bool stopping;
    uint64_t stop_deadline_us, estop_due_us;
    bool finished;
    int exit_code;
    bool other_host_seen;
    uint32_t bad_frames;
    tsc_dispatch_closest_t closest;     /* from the measured poses (each robot's latest) */
    uint32_t interventions[TSC_TRAFFIC_UNRESOLVED + 1]; /* by tsc_traffic_kind_t */
    unsigned gone_cursor;          /* the next gone robot a heartbeat names */
    /* record */
    tsc_dispatch_event_t *events;
    size_t n_events, cap_events;
    tsc_dispatch_h_sample_t *H;
    size_t n_H, cap_H;
} tsc_dispatch_t;

/* Outputs of one call, owned by the caller; every call starts by clearing them. */
typedef struct {
    tsc_can_frame_t tx[TSC_DISPATCH_TX_MAX];
    size_t n_tx;
    tsc_dispatch_event_t events[TSC_DISPATCH_EVENTS_MAX];
    size_t n_events;
    tsc_dispatch_row_t rows[TSC_DISPATCH_ROWS_MAX];
    size_t n_rows;
    tsc_dispatch_job_t *job;            /* a plan to run: the caller owns it until tsc_dispatch_on_plan */
    uint64_t next_due_us;          /* tick again no later than this */
    bool deployed;                 /* the fleet reached its converged plan in this call */
    bool finished;                 /* stop complete or fatal: exit with exit_code */
    int exit_code;
    size_t dropped;                /* outputs that did not fit (never expected) */
} tsc_dispatch_out_t;

/* Defaults: direct mode, global method (tsc_opt defaults), 1 robot expected, discovery 10 s,
 * configuration 10 s, lost after 1.5 s, rto 200 ms doubling to 800 ms, H every 250 ms, stop
 * within 1 s, 3 re-plans, tolerance 0.05 m, certificates within 1 s, profile as reported,
 * omega_max pi, 100 Hz, p 0.75, q 2, k 2, eta 0.5, arrival 0.05 m, watchdog 1000 ms, telemetry
 * at the DBC periods, separation from the footprints with a 0.05 m margin. */
void tsc_dispatch_config_default(tsc_dispatch_config_t *cfg);

/* NULL if cfg is usable, else a short reason naming the setting. */
const char *tsc_dispatch_config_check(const tsc_dispatch_config_t *cfg);

/* A new core (heap: it holds 127 robot slots) with a copy of clients (n >= 1). NULL with the
 * reason in err when cfg or clients are refused or memory is short. */
tsc_dispatch_t *tsc_dispatch_new(const tsc_dispatch_config_t *cfg, const tsc_dispatch_clients_t *clients, char *err,
                       size_t err_size);
void tsc_dispatch_free(tsc_dispatch_t *d);

/* The operator reports robot node gone from the floor: it leaves the plan and is named in
 * TSC_HOST_HEARTBEAT.GoneNode, so the robots stop avoiding where it was. Heard again, it is
 * a robot like any other. Returns 0, or TSC_DISPATCH_EINVAL for a bad node. */
int tsc_dispatch_forget(tsc_dispatch_t *d, uint64_t now_us, uint8_t node, tsc_dispatch_out_t *out);

/* Speed (m/s, within the TSC_CONFIG range) robot node is to be configured with, instead of
 * the one it reports. Returns 0, or TSC_DISPATCH_EINVAL for a bad node or speed. */
int tsc_dispatch_set_speed(tsc_dispatch_t *d, uint8_t node, double speed_m_s);

/* A received frame (the caller's own transmissions excluded). */
void tsc_dispatch_on_frame(tsc_dispatch_t *d, uint64_t now_us, const tsc_can_frame_t *f, tsc_dispatch_out_t *out);

/* Time passes: heartbeat, discovery, timeouts, retransmissions, planning decisions. Call it
 * at least every TSC_HOST_HEARTBEAT_PERIOD_MS and by out->next_due_us. now_us must not go
 * backwards across calls. */
void tsc_dispatch_tick(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out);

/* A job from out->job, run (tsc_dispatch_job_run) or not: the core takes it back and frees it. */
void tsc_dispatch_on_plan(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_job_t *job, tsc_dispatch_out_t *out);

/* Replace the client set (n >= 1) and re-plan from the current poses. Returns 0, or (the old
 * set stays) TSC_DISPATCH_EINVAL for an empty set, TSC_DISPATCH_ENOMEM. */
int tsc_dispatch_set_clients(tsc_dispatch_t *d, uint64_t now_us, const tsc_dispatch_clients_t *clients,
                        const char *why, tsc_dispatch_out_t *out);

/* Broadcast a stop and finish once every live robot confirmed it (exit 0) or after
 * stop_timeout_ms (exit 1). Idempotent. */
void tsc_dispatch_stop(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out);

/* ---- views (for logs and the terminal) ------------------------------------------------ */

/* H (s) at the measured poses of the plan's robots (or of every usable robot before the
 * first plan); NAN when none has a pose. */
double tsc_dispatch_H_measured(const tsc_dispatch_t *d);

/* Robots the final summary assigns clients to: the plan's robots, else every robot with a
 * pose that is not lost. Writes their node ids to nodes (size TSC_DISPATCH_NODES), returns the
 * count. */
size_t tsc_dispatch_active(const tsc_dispatch_t *d, uint8_t *nodes);

/* Assignment of every client to the active robots at their measured poses: assign_node[j]
 * is a node id (0 when there is no active robot), count_by_node[node] the clients per robot
 * (size TSC_DISPATCH_NODES). Returns H (s) there, NAN without active robots. */
double tsc_dispatch_assignment(const tsc_dispatch_t *d, uint8_t *assign_node, size_t *count_by_node);

/* Folds one more pair distance into *c if it is the closest yet. */
void tsc_dispatch_closest_update(tsc_dispatch_closest_t *c, double distance_m, uint64_t t_us, uint8_t a, uint8_t b,
                            double contact_m);

const char *tsc_dispatch_event_name(tsc_dispatch_event_type_t type);
const char *tsc_dispatch_role_name(tsc_dispatch_role_t role);
const char *tsc_dispatch_mode_name(tsc_dispatch_mode_t mode);
/* "direct" or "paper" into *mode; returns 0, or TSC_DISPATCH_EINVAL (*mode untouched). */
int tsc_dispatch_mode_parse(const char *name, tsc_dispatch_mode_t *mode);

#endif
