/* Fixed-time heading regulator (paper eq. 14-16, 22-23, with the corrections of
 * firmware/core/README.md, "The law").
 *
 * The robot drives at the constant speed lambda; only its turn rate omega is controlled. In
 * polar error coordinates (rho: distance to the target, alpha: bearing of the target minus
 * heading, wrapped to (-pi, pi]) eq. 16 with signed powers sig(x)^r = |x|^r sign(x) is
 *     omega = v sin(alpha)/rho + a (1/2)^p sig(alpha)^(2p-1) + b (1/2)^q sig(alpha)^(2q-1)
 *             + k alpha,
 * which makes W = alpha^2/2 obey dW/dt <= -a W^p - b W^q, so alpha reaches 0 within
 * delta_k = 1/(a(1-p)) + 1/(b(q-1)) = eta rho_k / lambda (the per-waypoint gain schedule).
 *
 * A real base saturates |omega| <= omega_max, i.e. its turning radius is at least
 * r_min = lambda/omega_max, and a target inside the minimum turning circle on its side
 * (rho < 2 r_min |sin alpha|) cannot be reached by turning towards it: eq. 16 then orbits.
 * TSC_REG_LAW_FIXED_TIME (ours) follows the relaxed-Dubins shortest path instead:
 *   - DIRECT mode: eq. 16, never turning less sharply than the circle through the target
 *     (so a reachable target stays reachable under saturation) and never turning further
 *     than cancels alpha within one loop tick (the zero-order hold of a finite-rate loop).
 *     With saturation this is the "turn at the limit, then straight" (CS) shortest path.
 *   - RUN_OUT mode, entered when the target lies inside the turning circle by more than half
 *     the arrival radius: turn away at the limit until the target is on that circle (the
 *     tick that crosses it lands on it), then DIRECT again: the CC shortest path. A target
 *     inside by less than that is passed within half the arrival radius by the limit
 *     circle itself, so no detour is taken.
 * TSC_REG_LAW_PAPER is eq. 16 exactly as the paper prints it, for comparison only: plain
 * saturation and the unsigned power alpha^(2p-1), evaluated with powf. For alpha < 0 that
 * power has no real value (powf returns NaN, C99 F.9.4.4) and fmaxf/fminf then clamp the
 * command to -omega_max (C99 F.9.9.2-3): the printed law turns right bang-bang and left
 * proportionally, and it orbits targets inside the turning circle. Do not drive with it.
 *
 * All functions are pure (results depend only on their arguments; the caller owns every
 * struct), float only, no allocation, bounded time. */
#ifndef TSC_REG_H
#define TSC_REG_H

#include <stdbool.h>

#include "core/tsc_types.h"

/* Kobuki limits (its documentation: 0.7 m/s per wheel, wheelbase 0.23 m): omega_max = min(pi, 2 (0.7 - v) / 0.23). */
#define TSC_REG_KOBUKI_WHEEL_MAX_M_S 0.7f
#define TSC_REG_KOBUKI_WHEELBASE_M 0.23f
#define TSC_REG_KOBUKI_OMEGA_HW_MAX_RAD_S 3.14159265f
/* Ideal unicycle: no physical limit, so a sane cap for a ground robot. */
#define TSC_REG_UNICYCLE_SPEED_MAX_M_S 2.0f
/* Configured omega_max for the unicycle, in (0, this]: one turn per second, twice the
 * Kobuki's hardware limit; at the slowest loop (10 Hz) one tick then turns at most 36 deg. */
#define TSC_REG_OMEGA_MAX_LIMIT_RAD_S 6.28318531f
/* Minimum turning authority: r_min = speed / omega_max must not exceed 0.5 m. A turning
 * circle 1 m across is a tenth of the paper's 10 m field and a third of its 3 m experiment;
 * beyond it one CC detour (up to about 6.6 r_min, 3.3 m) is longer than a typical waypoint
 * leg in those fields. For the Kobuki this allows speeds up to 0.569 m/s (omega_max at
 * least 1.14 rad/s). */
#define TSC_REG_R_MIN_MAX_M 0.5f
/* Upper bounds that keep every term finite in float (q: 2^-q and pi^(2q-1)). */
#define TSC_REG_Q_MAX 10.0f
#define TSC_REG_K_MAX 1000.0f
/* Arrival radius range. */
#define TSC_REG_ARRIVAL_MIN_M 0.001f
#define TSC_REG_ARRIVAL_MAX_M 1.0f
/* Defaults: k = 2 rad/s per rad keeps the heading converging within about a second even for
 * far waypoints, whose scheduled a and b (proportional to 1/rho_k) are gentle; with k = 0 a
 * 5 m leg at 0.2 m/s costs up to 10% more path than the bound (bench-reg). */
#define TSC_REG_DEFAULT_P 0.75f
#define TSC_REG_DEFAULT_Q 2.0f
#define TSC_REG_DEFAULT_K 2.0f
#define TSC_REG_DEFAULT_ETA 0.5f
#define TSC_REG_DEFAULT_ARRIVAL_M 0.02f
/* Loop period range accepted by tsc_reg_step (1000 Hz .. 10 Hz). */
#define TSC_REG_DT_MIN_S 0.001f
#define TSC_REG_DT_MAX_S 0.1f

typedef enum {
    TSC_REG_LAW_FIXED_TIME = 0, /* ours: eq. 16 + reachability + relaxed-Dubins run-out */
    TSC_REG_LAW_PAPER = 1       /* eq. 16 as printed, plain saturation: comparison only */
} tsc_reg_law_t;

typedef struct {
    float p;                 /* 1/2 < p < 1 */
    float q;                 /* 1 < q <= TSC_REG_Q_MAX */
    float k;                 /* 0 <= k <= TSC_REG_K_MAX, rad/s per rad */
    float eta;               /* 0 < eta < 1: delta_k = eta rho_k / lambda (eq. 22) */
    float speed_m_s;         /* lambda, the constant cruise speed */
    float omega_max_rad_s;   /* used by TSC_PROFILE_UNICYCLE only */
    float arrival_radius_m;  /* a target is reached when rho <= this */
    tsc_profile_t profile;
    tsc_reg_law_t law;
} tsc_reg_params_t;

/* Error codes (negative), returned as int. */
typedef enum {
    TSC_REG_OK = 0,
    TSC_REG_ENOT_FINITE = -1,      /* a float input is NaN or infinite */
    TSC_REG_EP_RANGE = -2,         /* p outside (1/2, 1) */
    TSC_REG_EQ_RANGE = -3,         /* q outside (1, TSC_REG_Q_MAX] */
    TSC_REG_EK_RANGE = -4,         /* k negative or above TSC_REG_K_MAX */
    TSC_REG_EETA_RANGE = -5,       /* eta outside (0, 1) */
    TSC_REG_EPROFILE = -6,         /* unknown profile */
    TSC_REG_ESPEED_RANGE = -7,     /* speed <= 0 or above the profile's maximum */
    TSC_REG_EOMEGA_MAX_RANGE = -8, /* unicycle omega_max outside (0, LIMIT] */
    TSC_REG_ENO_TURNING = -9,      /* speed / omega_max > TSC_REG_R_MIN_MAX_M */
    TSC_REG_EARRIVAL_RANGE = -10,  /* arrival radius outside [MIN, MAX] */
    TSC_REG_ELAW = -11,            /* unknown law */
    TSC_REG_EDT_RANGE = -12        /* step period outside [DT_MIN, DT_MAX] */
} tsc_reg_result_t;

typedef enum {
    TSC_REG_MODE_DIRECT = 0,  /* eq. 16 towards the target */
    TSC_REG_MODE_RUN_OUT = 1  /* target inside the turning circle: turning away at the limit */
} tsc_reg_mode_t;

/* Per-waypoint state, owned by the caller, written by tsc_reg_start and tsc_reg_step. */
typedef struct {
    tsc_point_t target;
    float rho_k_m;          /* distance when the waypoint was started */
    float delta_k_s;        /* fixed-time bound on alpha for this waypoint */
    float gain_p;           /* a (1/2)^p */
    float gain_q;           /* b (1/2)^q */
    float omega_max_rad_s;
    float r_min_m;
    tsc_reg_mode_t mode;
    float run_out_side;     /* +1: target was inside the left circle, -1: the right one */
} tsc_reg_state_t;

typedef struct {
    float omega_rad_s;  /* turn-rate command, |omega| <= omega_max; 0 on error */
    float alpha_rad;    /* bearing error, (-pi, pi] */
    float sin_alpha, cos_alpha;
    float rho_m;        /* distance to the target */
    float cos_heading, sin_heading; /* of the pose's theta: by-products of the bearing, for the
                                       safety filter, which would otherwise call cosf and sinf */
    bool saturated;     /* the command is at +-omega_max because the law asked for that much
                           (in RUN_OUT: every tick but the one landing on the circle) */
    tsc_reg_mode_t mode;
} tsc_reg_out_t;

/* Wrap an angle to (-pi, pi]. Precondition: finite. Cost: one ceilf. */
float tsc_reg_wrap_rad(float angle_rad);

/* Turning authority of a profile at a speed: Kobuki min(pi, 2 (0.7 - v) / 0.23) (may be
 * <= 0 above the wheel limit), unicycle the configured unicycle_omega_max_rad_s. */
float tsc_reg_omega_max_rad_s(tsc_profile_t profile, float speed_m_s,
                              float unicycle_omega_max_rad_s);

/* Check a parameter set: TSC_REG_OK, or the first problem found as a TSC_REG_E* code, in the
 * order of the enum (TSC_REG_EDT_RANGE excepted). The node refuses a configuration that is
 * not TSC_REG_OK. Cost: a few comparisons. */
int tsc_reg_validate(const tsc_reg_params_t *prm);

/* Start tracking a new waypoint from the current pose: computes rho_k and the gain schedule
 * delta_k = eta max(rho_k, arrival radius) / lambda, a = 2/(delta_k (1-p)),
 * b = 2/(delta_k (q-1)) (so eq. 23 holds with equality), and enters DIRECT mode.
 * Preconditions: tsc_reg_validate(prm) == TSC_REG_OK; the same prm is passed to every step
 * of this waypoint (start again after a configuration change).
 * Returns TSC_REG_OK, or TSC_REG_ENOT_FINITE (state untouched) for a non-finite pose or
 * target. Cost: one sqrtf, two powf. */
int tsc_reg_start(tsc_reg_state_t *st, const tsc_reg_params_t *prm, const tsc_pose_t *pose,
                  tsc_point_t target);

/* One loop tick: the turn-rate command for the pose now, held for the next dt_s.
 * Preconditions: st started with prm. Returns TSC_REG_OK, TSC_REG_EDT_RANGE for dt_s outside
 * [TSC_REG_DT_MIN_S, TSC_REG_DT_MAX_S] and TSC_REG_ENOT_FINITE for a non-finite pose; on
 * error out->omega_rad_s is 0 and the state is unchanged.
 * Cost: one sqrtf, atan2f and sinf, two powf unless the exponents are the defaults' (one
 * cosf more in RUN_OUT, cosf and sinf more within 0.1 mm of the target), a few dozen flops
 * (firmware/core/README.md has the Cortex-M4F figures). */
int tsc_reg_step(tsc_reg_state_t *st, const tsc_reg_params_t *prm, const tsc_pose_t *pose, float dt_s,
                 tsc_reg_out_t *out);

/* Arrival test on a loop tick, for the output of tsc_reg_step run with period dt_s: rho <=
 * arrival radius, or the target lies within the arrival radius of the track and within half
 * a tick of travel of abeam, so the robot passes it closest before the next tick (a coarse
 * loop can step over the disc: 5 cm per tick at 0.5 m/s and 10 Hz). Arrival is therefore
 * declared within sqrt(r^2 + (v dt / 2)^2) of the target. The node passes through
 * intermediate waypoints (start the next one) and stops at the final one.
 * Cost: a few flops. */
bool tsc_reg_arrived(const tsc_reg_params_t *prm, const tsc_reg_out_t *out, float dt_s);

#endif
