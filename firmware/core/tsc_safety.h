/* Peer-avoidance safety filter: the smallest change to a motion command (v, omega) that
 * keeps this robot's footprint clear of its peers' (firmware/core/README.md, "Safety filter").
 *
 * A control-barrier-function filter on the look-ahead point p = c + l (cos theta, sin theta),
 * a point l ahead of the wheel axle's centre c. The point moves as
 *     dp/dt = v e_theta + l omega e_perp,
 * so (v, omega) steer it freely; in body coordinates y = (v, l omega) is its velocity. For a
 * peer j with look-ahead point p_j, the barrier is
 *     h = |p - p_j| - (D_ij + 2 l + g_j),   D_ij = r_i + r_j + margin (or the set minimum),
 * where g_j is how far the peer may have moved since its pose was measured. h >= 0 keeps the
 * centres at least D_ij apart (the footprint disc grown by l contains the disc around p).
 * Each robot keeps its share of dh/dt >= -gamma h, n being the unit vector from p_j to p in
 * body coordinates. For a peer that runs this filter too (its pose is fresh), each takes
 * half of the change the pair's current closing rate needs, as reciprocal velocity
 * obstacles do:
 *     n . y >= min(0, (n . y_now + n . v_j - gamma max(h, 0)) / 2),
 * y_now being this robot's current motion and v_j the peer's (estimated from its poses);
 * applied every tick, a peer that does not do its half leaves the bound converging to the
 * full one within a few ticks. For a peer whose pose is stale: n . y >= -gamma max(h, 0),
 * its possible motion being in g_j. Never more than standing still: the filter returns the y
 * closest to the nominal one (least squares, so it prefers steering to braking) inside
 * these half-planes and the box 0 <= v <= v_nominal, |omega| <= omega_max: it only ever
 * slows a robot down and steers it, never speeds it up or reverses it. y = 0 (standing
 * still) satisfies every constraint, so a solution always exists.
 *
 * Tie-breaks, applied to the nominal command before the projection, for the two ways a
 * least-change filter can stall:
 *  - right-hand rule: a command that drives into a peer within TSC_SAFETY_TIE_CONE_RAD of
 *    head-on is turned to the right in proportion to how directly it does, so two robots
 *    meeting head-on (or a robot and a parked one) pass each other on their left instead of
 *    stopping face to face;
 *  - priority: a robot whose command breaks the constraint of a moving peer with a lower
 *    node id slows down in proportion to how much it breaks it. Two robots side by side that
 *    each want to turn across the other are otherwise held abreast (the constraint binds the
 *    turn, not the speed), each waiting for the other; the yielding one falls behind and
 *    turns across the other's wake.
 *
 * Pure, float only, no allocation, bounded: O(n) plus an incremental 2-D projection of at
 * most O(k^2) for k peers within reach (k <= n <= TSC_SAFETY_PEERS_MAX).
 */
#ifndef TSC_SAFETY_H
#define TSC_SAFETY_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "core/tsc_types.h"

#define TSC_SAFETY_PEERS_MAX 16u
#define TSC_SAFETY_DEFAULT_RADIUS_M 0.177f    /* a Kobuki: 354 mm across */
#define TSC_SAFETY_DEFAULT_MARGIN_M 0.05f
#define TSC_SAFETY_DEFAULT_LOOKAHEAD_M 0.05f
#define TSC_SAFETY_RADIUS_MIN_M 0.05f
#define TSC_SAFETY_RADIUS_MAX_M 2.5f
#define TSC_SAFETY_MARGIN_MAX_M 1.0f
#define TSC_SAFETY_SEPARATION_MAX_M 10.0f
#define TSC_SAFETY_TIE_CONE_RAD 1.0472f       /* 60 degrees either side of head-on */
#define TSC_SAFETY_MOVING_M_S 0.02f
#define TSC_SAFETY_ACCEL_MAX_M_S2 3.0f        /* a Kobuki brakes at 0.6, a unicycle turns at v pi */

typedef enum {
    TSC_SAFETY_OK = 0,
    TSC_SAFETY_EINVAL = -1,   /* a parameter or input out of its range, or not finite */
    TSC_SAFETY_ESOLVE = -2    /* numerical breakdown: the output is (0, 0), a stop */
} tsc_safety_result_t;

typedef struct {
    bool enabled;             /* false: the command passes through unchanged */
    uint8_t node_id;          /* this robot's, for the priority tie-break */
    float radius_m;           /* own footprint radius */
    float margin_m;           /* D_ij = r_i + r_j + margin ... */
    float min_separation_m;   /* ... unless this is > 0: then D_ij = min_separation_m */
    float lookahead_m;        /* l, > 0 */
    float gamma_1_s;          /* barrier rate, > 0 */
    float omega_max_rad_s;    /* output turn-rate bound, > 0 */
} tsc_safety_params_t;

/* A peer as last measured (tsc_peers.h keeps a table of them up to date). The filter
 * predicts it to the time of the step:
 *  - fresh (measured within fresh_us): moved on at its velocity for its age, grown by
 *    a_max age^2 / 2 (TSC_SAFETY_ACCEL_MAX_M_S2) for what an acceleration could change, and
 *    it shares the avoidance;
 *  - silent (older): where the fresh prediction ends, grown by speed_m_s for every second
 *    beyond fresh_us, up to silent_reach_m (where it must have stopped); it does not share
 *    and is taken as standing, its motion being in the growth. */
typedef struct {
    float x_m, y_m;           /* its look-ahead point, l ahead of its centre, when measured */
    float vx_m_s, vy_m_s;     /* that point's velocity */
    uint32_t t_us;            /* when measured: the low 32 bits of the caller's clock */
    float radius_m;           /* footprint */
    float speed_m_s;          /* how fast it may move unheard */
    float silent_reach_m;     /* how far it may move unheard before it must have stopped */
    bool moving;              /* drives (speed above TSC_SAFETY_MOVING_M_S) */
    bool en_route;            /* on its way to a target (TRACKING), even if held up */
    uint8_t node;             /* lower ids have priority */
} tsc_safety_peer_t;

typedef struct {
    float v_m_s;              /* the command to drive */
    float omega_rad_s;
    bool active;              /* the command differs from the nominal one */
    bool giving_way;          /* stuck, backing off for a peer with priority */
    uint8_t binding;          /* peers within reach whose constraint the nominal command broke */
    uint8_t nearest_node;     /* the peer with the lowest barrier value h; 0: none within reach */
    float nearest_h_m;        /* its h (look-ahead distance minus the grown separation) */
} tsc_safety_out_t;

/* Checks parameters: TSC_SAFETY_OK or TSC_SAFETY_EINVAL (radius outside [RADIUS_MIN,
 * RADIUS_MAX], margin outside [0, MARGIN_MAX], min separation outside [0, SEPARATION_MAX],
 * lookahead, gamma or omega_max not positive, anything not finite). Cost: a few compares. */
int tsc_safety_validate(const tsc_safety_params_t *prm);

/* Separation kept from a peer of radius peer_radius_m: min_separation_m if set, else
 * radius_m + peer_radius_m + margin_m. */
float tsc_safety_separation_m(const tsc_safety_params_t *prm, float peer_radius_m);

/* The robot's side of one filter step. */
typedef struct {
    uint32_t now_us;            /* the low 32 bits of the clock the peers' t_us come from */
    uint32_t fresh_us;          /* a measurement this young is fresh */
    tsc_pose_t pose;
    float cos_theta, sin_theta; /* of pose.theta_rad, as the caller usually has them */
    float v_m_s, omega_rad_s;   /* its current motion (the command it drives now) */
    float v_nom_m_s;            /* the controller's command, >= 0 ... */
    float omega_nom_rad_s;      /* ... to be filtered */
} tsc_safety_in_t;

/* Filters the nominal command against n peers (n <= TSC_SAFETY_PEERS_MAX; more are ignored).
 * Disabled: out is the nominal command. Returns TSC_SAFETY_OK, TSC_SAFETY_EINVAL (a
 * non-finite input or a negative nominal speed: out is a stop) or TSC_SAFETY_ESOLVE (out is
 * a stop). Cost: O(n) with one sqrtf and one division per peer within reach, plus O(k^2)
 * for k binding peers (firmware/core/README.md has the Cortex-M4F figures). */
int tsc_safety_filter(const tsc_safety_params_t *prm, const tsc_safety_in_t *in, const tsc_safety_peer_t *peers,
                      size_t n, tsc_safety_out_t *out);

#endif
