/* Neighbour table: what a robot knows of the other robots from the frames it hears.
 *
 * Filled from the peers' own telemetry, which every robot already broadcasts: TSC_POSE
 * (position, heading; two in a row give a velocity), TSC_STATUS (state, footprint radius)
 * and TSC_ROBOT_HEARTBEAT (state, profile, cruise speed). It holds the TSC_PEERS_MAX
 * robots nearest to this one; a farther newcomer waits until a slot frees.
 *
 * view[] is what the safety filter takes (tsc_safety_peer_t: the look-ahead point, its
 * velocity, the time of the measurement), and the filter predicts each peer from it. A
 * pose is fresh for 3 pose periods (tsc_peers_fresh_us). A silent peer may keep moving at
 * its cruise speed until it must have stopped: a robot that hears no host heartbeat stops
 * within its watchdog timeout (the fleet's, which this robot shares) plus its braking time
 * (cruise speed / 0.25 m/s^2 for a Kobuki, none for the ideal unicycle); a robot that
 * still hears the bus avoids us by itself. That distance is its silent_reach_m. A peer is
 * forgotten after forget_ms of silence, or when the dispatcher reports it gone
 * (TSC_HOST_HEARTBEAT.GoneNode).
 * Pure, float, no allocation; every function is O(TSC_PEERS_MAX).
 */
#ifndef TSC_PEERS_H
#define TSC_PEERS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "core/tsc_safety.h"
#include "core/tsc_types.h"

#define TSC_PEERS_MAX TSC_SAFETY_PEERS_MAX
#define TSC_PEERS_KOBUKI_BRAKE_M_S2 0.25f  /* the node's braking ramp (tsc_node.c) */
#define TSC_PEERS_FRESH_PERIODS 3u
#define TSC_PEERS_SPEED_UNKNOWN_M_S 0.7f   /* before its heartbeat: a Kobuki's wheel limit */

/* What the table keeps of a peer besides what the filter sees. */
typedef struct {
    uint8_t state;              /* TSC_WIRE_STATE_*, from status or heartbeat */
    uint8_t profile;            /* TSC_PROFILE_* */
    bool have_motion;           /* two poses: the velocity is known */
    uint8_t counter;            /* TSC_POSE.Counter of the last pose */
    float x_m, y_m, theta_rad;  /* the last pose */
    uint64_t pose_us;           /* when it was heard */
} tsc_peer_t;

/* peer[0..count) and view[0..count) describe the same robots, in the same order. */
typedef struct {
    size_t count;
    tsc_peer_t peer[TSC_PEERS_MAX];
    tsc_safety_peer_t view[TSC_PEERS_MAX]; /* the filter's input (see tsc_peers_predict) */
    uint32_t turned_away;       /* poses of far newcomers that found the table full */
    uint32_t stale_refused;     /* copies and older poses refused (tsc_peers_on_pose) */
} tsc_peers_t;

/* What the predictions use (from the node's configuration). */
typedef struct {
    uint32_t pose_period_ms;    /* the fleet's TSC_POSE period */
    uint32_t watchdog_ms;       /* the fleet's host-heartbeat timeout */
    uint32_t forget_ms;         /* silence after which a peer is dropped */
    float lookahead_m;          /* the safety filter's look-ahead distance l */
} tsc_peers_timing_t;

/* A peer's TSC_POSE, as decoded. */
typedef struct {
    float x_m, y_m, theta_rad;
    uint8_t counter;
} tsc_peers_pose_t;

void tsc_peers_init(tsc_peers_t *t);

/* A TSC_POSE from node, heard at now_us, with this robot at (self_x_m, self_y_m). Inserts
 * the peer if there is room, or if it is nearer than the farthest entry (which it replaces).
 * A pose whose counter is not ahead of the held one (by 1..127, serial arithmetic: a copy,
 * an overtaken or a replayed frame) is refused and counted in stale_refused while the held
 * pose is fresh (tsc_peers_fresh_us); once that is stale any pose is taken, so a restarted
 * peer (its counter from 0 again) is heard within 3 pose periods. Cost: one sinf and cosf. */
void tsc_peers_on_pose(tsc_peers_t *t, uint8_t node, uint64_t now_us, const tsc_peers_pose_t *pose,
                       const tsc_peers_timing_t *timing, float self_x_m, float self_y_m);

/* State and footprint from a TSC_STATUS; state, profile and speed from a heartbeat. Only
 * for peers already in the table (a position comes first). */
void tsc_peers_on_status(tsc_peers_t *t, uint8_t node, uint8_t state, float radius_m);
void tsc_peers_on_heartbeat(tsc_peers_t *t, uint8_t node, uint8_t state, uint8_t profile,
                            float speed_m_s, const tsc_peers_timing_t *timing);

/* Drops node (reported gone), and every peer silent for timing->forget_ms. */
void tsc_peers_forget(tsc_peers_t *t, uint8_t node);
void tsc_peers_expire(tsc_peers_t *t, uint64_t now_us, const tsc_peers_timing_t *timing);

/* How long a peer's pose stays fresh: 3 pose periods. */
uint32_t tsc_peers_fresh_us(const tsc_peers_timing_t *timing);

#endif
