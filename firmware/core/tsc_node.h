/* The robot's CAN node: state machine, waypoint tracking, configuration, telemetry, watchdog.
 *
 * tsc_node_step() is called at the configured loop rate (default 100 Hz, 10-1000 Hz). Each
 * call consumes the CAN frames received since the last one and the latest base sample, and
 * produces the frames to send and one base command (v, omega). It is a pure function of the
 * node's state and its inputs: no clock, no I/O, no heap, float only, bounded work.
 *
 * States (wire values of TSC_STATUS.State):
 *   BOOT       until the first base sample initialises odometry; waypoints: NOT_READY.
 *   IDLE       ready, no plan; stopped.
 *   TRACKING   driving at the constant speed towards the queue's front waypoint. An
 *              intermediate waypoint is passed through (the next one starts at once); the
 *              final one is stopped at (HOLD). With the Kobuki profile the final leg ends in
 *              a 0.25 m/s^2 braking ramp (v = sqrt(2 a rho), never rising again once begun),
 *              since the base cannot stop at once; the ideal unicycle stops dead. If the queue runs dry at an intermediate
 *              waypoint the robot stops there too (HOLD, Final = 0 in TSC_STATUS).
 *   HOLD       stopped at the last waypoint; a new waypoint resumes TRACKING.
 *   ESTOP      latched by a well-formed TSC_ESTOP STOP (for this node or all); queue flushed;
 *              only CLEAR releases it, to IDLE. Waypoints: ESTOP_LATCHED.
 *   SAFE_STOP  host heartbeat lost: the watchdog arms on the first TSC_HOST_HEARTBEAT
 *              (CANopen style) and trips when none arrives within the timeout; queue flushed,
 *              stopped. The next host heartbeat returns the node to IDLE.
 * ESTOP outranks SAFE_STOP. A base fault (no base sample within base_timeout_ms, or a
 * bumper/cliff/wheel-drop event) stops the base in any state and is reported in TSC_STATUS.
 *
 * Peers: the other robots' TSC_POSE, TSC_STATUS and TSC_ROBOT_HEARTBEAT fill a neighbour
 * table (tsc_peers.h), and in every state the command passes the safety filter
 * (tsc_safety.h) against it before it goes to the base, with or without a host. Blocked
 * (TSC_STATUS) is raised when, tracking, the filter has kept the robot from getting 5 cm
 * nearer its target for 2 s; an intermediate waypoint it is blocked from is passed as if
 * reached (it only routes the robot).
 *
 * Authentication (with keys, tsc_sec.h): every received frame passes tsc_sec_rx first, so a
 * covered frame is acted on only once its authenticator verified; one that does not is
 * refused unanswered (there is no one to answer: it is not from the host) and counted in
 * TSC_DIAG.FramesRefused, and nothing else changes. A TSC_ESTOP STOP stays open to anyone.
 * Every frame sent is sealed with its authenticator; TSC_ACK.Counter names the answered
 * frame by its freshness counter.
 *
 * Every command frame addressed to this node gets an answer: TSC_WAYPOINT -> TSC_WAYPOINT_ACK,
 * TSC_CONFIG and TSC_ESTOP -> TSC_ACK, a refused TSC_POSE_FIX -> TSC_ACK. Refusals name the
 * reason (TSC_WIRE_RESULT_*) and, for a bad value, the signal (BadSignal). A refused frame
 * changes nothing but the TSC_DIAG.FramesRefused counter.
 */
#ifndef TSC_NODE_H
#define TSC_NODE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "core/tsc_odom.h"
#include "core/tsc_peers.h"
#include "core/tsc_reg.h"
#include "core/tsc_safety.h"
#include "core/tsc_types.h"
#include "core/tsc_wpq.h"
#include "tsc_proto.h"
#include "tsc_sec.h"

#define TSC_NODE_FW_MAJOR 1u
#define TSC_NODE_FW_MINOR 0u

/* Messages consumed per step; with keys each comes with its authenticator, so a step reads
 * twice the frames (tsc_node_rx_max): the same message rate with or without keys. */
#define TSC_NODE_RX_MSGS 16u
#define TSC_NODE_RX_MAX (2u * TSC_NODE_RX_MSGS)  /* frames a step reads at most */
/* Frames sent per step: answers, then boot-up, heartbeat, pose, status and diag, each with
 * its authenticator (diag: TSC_DIAG_FRAMES_PER_PERIOD pages), then the challenges and sync answers of the step. The last
 * TSC_NODE_TX_RESERVE are kept for the telemetry and authentication: answers beyond the rest
 * (a flood of open STOPs) are dropped and counted, never the robot's own pose. */
#define TSC_NODE_TX_MAX 64u
#define TSC_NODE_TX_RESERVE (TSC_SEC_SEAL_MAX * (4u + TSC_DIAG_FRAMES_PER_PERIOD) + TSC_SEC_POLL_MAX)
#define TSC_NODE_SEC_PEERS 32u                  /* senders verified: the host and 31 peers */
#define TSC_NODE_SEC_NONCES 8u                  /* own challenges awaiting an answer (the latest per target) */
#define TSC_NODE_LOOP_HZ_MIN 10u
#define TSC_NODE_LOOP_HZ_MAX 1000u
/* What the node plans with on a Kobuki: final-leg braking and the turn-rate slew. Both stay
 * below what the base and the robot loop's acceleration limiter allow (firmware/robot), so
 * the base keeps up with every command the node gives. */
#define TSC_NODE_KOBUKI_BRAKE_M_S2 0.25f
#define TSC_NODE_KOBUKI_TURN_ACCEL_RAD_S2 3.0f

/* Why a configuration is refused (negative, returned as int). A refused TSC_CONFIG is nacked
 * with tsc_node_wire_result() of its code. */
typedef enum {
    TSC_NODE_OK = 0,
    TSC_NODE_ERANGE = -1,            /* a value out of range with no more specific reason: node
                                        id, start pose, safety settings, peer forget time, keys,
                                        regulator profile, law, arrival radius or non-finite value */
    TSC_NODE_EP_RANGE = -2,          /* regulator p (TSC_REG_EP_RANGE) */
    TSC_NODE_EQ_RANGE = -3,          /* regulator q (TSC_REG_EQ_RANGE) */
    TSC_NODE_EK_RANGE = -4,          /* regulator k (TSC_REG_EK_RANGE) */
    TSC_NODE_EETA_RANGE = -5,        /* regulator eta (TSC_REG_EETA_RANGE) */
    TSC_NODE_ESPEED_RANGE = -6,      /* cruise speed (TSC_REG_ESPEED_RANGE) */
    TSC_NODE_EOMEGA_MAX_RANGE = -7,  /* unicycle omega_max (TSC_REG_EOMEGA_MAX_RANGE) */
    TSC_NODE_ENO_TURNING = -8,       /* no turning authority at this speed (TSC_REG_ENO_TURNING) */
    TSC_NODE_ELOOP_RATE_RANGE = -9,  /* loop rate outside TSC_NODE_LOOP_HZ_MIN..MAX */
    TSC_NODE_EPERIOD_RANGE = -10,    /* a telemetry period, the heartbeat or base timeout */
    TSC_NODE_EBUSY = -11             /* a motion or gains page while tracking (TSC_CONFIG only) */
} tsc_node_err_t;

typedef enum {
    TSC_NODE_STATE_BOOT = TSC_WIRE_STATE_BOOT,
    TSC_NODE_STATE_IDLE = TSC_WIRE_STATE_IDLE,
    TSC_NODE_STATE_TRACKING = TSC_WIRE_STATE_TRACKING,
    TSC_NODE_STATE_HOLD = TSC_WIRE_STATE_HOLD,
    TSC_NODE_STATE_ESTOP = TSC_WIRE_STATE_ESTOP,
    TSC_NODE_STATE_SAFE_STOP = TSC_WIRE_STATE_SAFE_STOP
} tsc_node_state_t;

/* Start-up configuration; every field can later be changed over TSC_CONFIG. */
typedef struct {
    uint8_t node_id;                /* 1..127 */
    tsc_pose_t start_pose;
    tsc_reg_params_t reg;           /* speed, profile, gains, eta, arrival radius, law */
    uint16_t loop_rate_hz;          /* 10..1000 */
    uint16_t heartbeat_timeout_ms;  /* host watchdog, 50..60000 */
    uint16_t pose_period_ms;        /* telemetry periods, 10..10000, not below the loop period */
    uint16_t status_period_ms;
    uint16_t heartbeat_period_ms;
    uint16_t diag_period_ms;
    uint16_t base_timeout_ms;       /* no base sample for this long: base fault */
    float radius_m;                 /* own footprint, TSC_SAFETY_RADIUS_MIN_M..MAX_M */
    bool avoid;                     /* peer avoidance (the safety filter) on */
    float margin_m;                 /* separation r_i + r_j + margin ... */
    float min_separation_m;         /* ... or this between centres when > 0 */
    uint32_t peer_forget_ms;        /* a silent peer is avoided this long */
    /* Authentication (tsc_sec.h). keys NULL: insecure, the node obeys unauthenticated frames,
     * sends no authenticators and says so (TSC_ROBOT_HEARTBEAT.Insecure); the programs refuse
     * to start that way unless told --insecure. keys->node must be node_id. */
    const tsc_sec_keys_t *keys;     /* read at tsc_node_init only */
    uint8_t sec_seed[TSC_SEC_SEED_LEN]; /* fresh random bytes from the platform, with keys */
} tsc_node_config_t;


/* Inputs of one step. rx may be NULL when n_rx is 0; at most tsc_node_rx_max are read. */
typedef struct {
    const tsc_can_frame_t *rx;
    size_t n_rx;
    bool has_base;              /* a new base sample arrived since the last step */
    tsc_odom_sample_t base;
    bool base_event;            /* bumper, cliff or wheel drop active */
    tsc_health_t health;
} tsc_node_in_t;

/* Outputs of one step, owned by the caller. */
typedef struct {
    tsc_can_frame_t tx[TSC_NODE_TX_MAX];
    size_t n_tx;
    float v_m_s;                /* base command, held until the next step */
    float omega_rad_s;
} tsc_node_out_t;

/* What the node is doing, for logs and traces (not sent as is). */
typedef struct {
    tsc_node_state_t state;
    tsc_pose_t pose;
    float alpha_rad;
    float rho_m;
    float omega_rad_s;
    bool saturated;
    bool detour;
    bool base_fault;
    bool have_target;
    tsc_point_t target;
    uint8_t seq;
    uint16_t epoch;
    uint8_t queue_depth;
    uint32_t frames_refused;    /* including those refused by authentication */
    uint32_t encode_errors;     /* telemetry that failed to encode: a bug if ever non-zero */
    uint32_t answers_dropped;   /* answers that found no room in a step (TSC_NODE_TX_RESERVE) */
    bool secure;                /* frames are authenticated (a key was given) */
    tsc_sec_stats_t sec;        /* authentication counters (zero when insecure) */
    size_t peers;               /* in the neighbour table */
    bool avoiding;              /* the safety filter changed the last command */
    bool blocked;               /* tracking, held from progress by the filter (TSC_STATUS.Blocked) */
    uint32_t avoid_ticks;       /* steps whose command the filter changed */
    uint32_t avoid_episodes;    /* runs of such steps */
    uint8_t nearest_peer;       /* of the last filtered step, 0: none within reach */
    float nearest_h_m;
} tsc_node_view_t;

/* Private state; the caller owns the storage. */
typedef struct {
    tsc_node_config_t cfg;
    tsc_node_state_t state;
    tsc_odom_t odom;
    tsc_wpq_t queue;
    tsc_reg_state_t reg;
    tsc_reg_out_t reg_out;
    bool tracking_target;       /* reg is started on the queue's front */
    bool have_target;           /* some waypoint was ever started */
    bool braking;               /* final leg: the braking ramp has begun */
    float braking_v_m_s;        /* its current speed (never rises again) */
    float last_v_m_s;           /* the last command sent to the base */
    float last_omega_rad_s;
    float nominal_omega_rad_s;  /* the last turn rate before the safety filter */
    uint8_t seq;                /* current or last target seq */
    bool seq_final;
    bool watchdog_armed;
    uint64_t last_host_heartbeat_us;
    bool have_base;
    uint64_t last_base_us;
    bool base_event;
    bool saturated_since_status;
    uint64_t now_us;
    bool stepped;
    uint64_t pose_due_us;
    uint64_t status_due_us;
    uint64_t heartbeat_due_us;
    uint64_t diag_due_us;
    uint8_t diag_base_page;     /* the base page sent next: BASE, BASE_ID_LO, BASE_ID_HI */
    uint8_t pose_counter;
    uint8_t heartbeat_counter;
    uint32_t frames_refused;
    uint32_t encode_errors;
    uint32_t answers_dropped;
    tsc_health_t health;
    /* peers and the safety filter */
    tsc_peers_t peers;
    tsc_safety_out_t safety;
    bool avoiding_since_status;
    uint32_t avoid_ticks;
    uint32_t avoid_episodes;
    /* authentication */
    bool secure;
    uint16_t answer_counter;    /* TSC_ACK.Counter: the answered frame's freshness counter */
    tsc_sec_t sec;
    tsc_sec_peer_t sec_peers[TSC_NODE_SEC_PEERS];
    tsc_sec_nonce_t sec_nonces[TSC_NODE_SEC_NONCES];
    float progress_rho_m;       /* distance to the target at the last progress */
    uint64_t progress_us;
    bool avoided_since_progress;
    bool blocked;
} tsc_node_t;

/* Defaults: Kobuki profile at 0.2 m/s, the regulator's defaults (TSC_REG_DEFAULT_*: p 0.75,
 * q 2, k 2, eta 0.5, arrival 0.02 m),
 * the paper's law as corrected, 100 Hz, heartbeat timeout 1000 ms, telemetry at the DBC
 * cycle times, base timeout 200 ms, start at the origin; a Kobuki's footprint (0.177 m),
 * avoidance on with a 0.05 m margin, silent peers avoided for 60 s. */
void tsc_node_config_default(tsc_node_config_t *cfg, uint8_t node_id);

/* Checks a configuration: TSC_NODE_OK or the refusal reason, a TSC_NODE_E* code other than
 * TSC_NODE_EBUSY. Cost: a few dozen comparisons. */
int tsc_node_config_check(const tsc_node_config_t *cfg);

/* Initialises *n in BOOT. Returns TSC_NODE_OK, or the reason cfg is refused (then *n must not
 * be stepped): a code of tsc_node_config_check, or TSC_NODE_ERANGE for keys the
 * authentication engine refuses. */
int tsc_node_init(tsc_node_t *n, const tsc_node_config_t *cfg);

/* The TSC_ACK.Result (TSC_WIRE_RESULT_*) a TSC_NODE_E* code is nacked with, OK for
 * TSC_NODE_OK; also how a program names a refusal (tsc_wire_result_name). */
uint8_t tsc_node_wire_result(int rc);

/* One loop step at time now_us (monotonic, microseconds; must not go backwards).
 * Fills *out completely. Cost: O(n_rx + 4) frames, one regulator step. */
void tsc_node_step(tsc_node_t *n, uint64_t now_us, const tsc_node_in_t *in, tsc_node_out_t *out);

/* Frames one step reads at most: TSC_NODE_RX_MSGS, TSC_NODE_RX_MAX with keys. */
size_t tsc_node_rx_max(const tsc_node_t *n);

/* Loop period the port must keep, from the current configuration. */
uint32_t tsc_node_loop_period_us(const tsc_node_t *n);

/* The base profile of the current configuration. */
tsc_profile_t tsc_node_profile(const tsc_node_t *n);

/* Snapshot of what the node is doing. */
tsc_node_view_t tsc_node_view(const tsc_node_t *n);

#endif
