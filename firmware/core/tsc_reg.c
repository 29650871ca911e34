/* Fixed-time heading regulator: see tsc_reg.h for the contract and
 * firmware/core/README.md for the law and why every target is reached. */
#include "core/tsc_reg.h"

#include <math.h>

#define PI_F 3.14159265f
#define TAU_F 6.28318531f
/* Floor on rho in v sin(alpha)/rho: far below any arrival radius, keeps the term finite. */
#define RHO_FLOOR_M 1e-4f

float tsc_reg_wrap_rad(float angle_rad)
{
    return angle_rad - TAU_F * ceilf((angle_rad - PI_F) / TAU_F);
}

float tsc_reg_omega_max_rad_s(tsc_profile_t profile, float speed_m_s,
                              float unicycle_omega_max_rad_s)
{
    if (profile == TSC_PROFILE_KOBUKI) {
        /* Both wheels within 0.7 m/s while the centre holds speed_m_s. */
        const float wheel_margin_m_s = TSC_REG_KOBUKI_WHEEL_MAX_M_S - speed_m_s;
        return fminf(TSC_REG_KOBUKI_OMEGA_HW_MAX_RAD_S,
                     2.0f * wheel_margin_m_s / TSC_REG_KOBUKI_WHEELBASE_M);
    }
    return unicycle_omega_max_rad_s;
}

static bool params_finite(const tsc_reg_params_t *prm)
{
    return isfinite(prm->p) && isfinite(prm->q) && isfinite(prm->k) && isfinite(prm->eta) &&
           isfinite(prm->speed_m_s) && isfinite(prm->omega_max_rad_s) &&
           isfinite(prm->arrival_radius_m);
}

/* Comparisons are written so that they fail for NaN as well. */
static int validate_gains(const tsc_reg_params_t *prm)
{
    if (!(prm->p > 0.5f && prm->p < 1.0f)) {
        return TSC_REG_EP_RANGE;
    }
    if (!(prm->q > 1.0f && prm->q <= TSC_REG_Q_MAX)) {
        return TSC_REG_EQ_RANGE;
    }
    if (!(prm->k >= 0.0f && prm->k <= TSC_REG_K_MAX)) {
        return TSC_REG_EK_RANGE;
    }
    if (!(prm->eta > 0.0f && prm->eta < 1.0f)) {
        return TSC_REG_EETA_RANGE;
    }
    return TSC_REG_OK;
}

static int validate_base(const tsc_reg_params_t *prm)
{
    const bool kobuki = prm->profile == TSC_PROFILE_KOBUKI;
    if (!kobuki && prm->profile != TSC_PROFILE_UNICYCLE) {
        return TSC_REG_EPROFILE;
    }
    const float speed_max = kobuki ? TSC_REG_KOBUKI_WHEEL_MAX_M_S : TSC_REG_UNICYCLE_SPEED_MAX_M_S;
    if (!(prm->speed_m_s > 0.0f && prm->speed_m_s <= speed_max)) {
        return TSC_REG_ESPEED_RANGE;
    }
    if (!kobuki &&
        !(prm->omega_max_rad_s > 0.0f && prm->omega_max_rad_s <= TSC_REG_OMEGA_MAX_LIMIT_RAD_S)) {
        return TSC_REG_EOMEGA_MAX_RANGE;
    }
    const float w = tsc_reg_omega_max_rad_s(prm->profile, prm->speed_m_s, prm->omega_max_rad_s);
    if (!(w > 0.0f && prm->speed_m_s <= TSC_REG_R_MIN_MAX_M * w)) {
        return TSC_REG_ENO_TURNING;
    }
    return TSC_REG_OK;
}

int tsc_reg_validate(const tsc_reg_params_t *prm)
{
    if (!params_finite(prm)) {
        return TSC_REG_ENOT_FINITE;
    }
    int res = validate_gains(prm);
    if (res == TSC_REG_OK) {
        res = validate_base(prm);
    }
    if (res == TSC_REG_OK && !(prm->arrival_radius_m >= TSC_REG_ARRIVAL_MIN_M &&
                               prm->arrival_radius_m <= TSC_REG_ARRIVAL_MAX_M)) {
        res = TSC_REG_EARRIVAL_RANGE;
    }
    if (res == TSC_REG_OK && prm->law != TSC_REG_LAW_FIXED_TIME && prm->law != TSC_REG_LAW_PAPER) {
        res = TSC_REG_ELAW;
    }
    return res;
}

static bool pose_finite(const tsc_pose_t *pose)
{
    return tsc_finite_f(pose->x_m) && tsc_finite_f(pose->y_m) && tsc_finite_f(pose->theta_rad);
}

/* x^e for x >= 0, e > 0: exact without a library call for the exponents of the defaults
 * (2p - 1 = 1/2 at p = 3/4, 2q - 1 = 3 at q = 2), which is most of the step's cost on a
 * Cortex-M4F; otherwise exp(e ln x), which links to half the flash of newlib's powf. */
static float power(float x, float e)
{
    if (e == 0.5f) {
        return sqrtf(x);
    }
    if (e == 3.0f) {
        return x * x * x;
    }
    return x > 0.0f ? expf(e * logf(x)) : 0.0f;
}

int tsc_reg_start(tsc_reg_state_t *st, const tsc_reg_params_t *prm, const tsc_pose_t *pose,
                  tsc_point_t target)
{
    if (!pose_finite(pose) || !tsc_finite_f(target.x_m) || !tsc_finite_f(target.y_m)) {
        return TSC_REG_ENOT_FINITE;
    }
    const float dx = target.x_m - pose->x_m;
    const float dy = target.y_m - pose->y_m;
    st->target = target;
    st->rho_k_m = sqrtf(dx * dx + dy * dy);
    /* A waypoint inside the arrival radius is already reached: no faster schedule needed. */
    st->delta_k_s = prm->eta * fmaxf(st->rho_k_m, prm->arrival_radius_m) / prm->speed_m_s;
    st->gain_p = 2.0f / (st->delta_k_s * (1.0f - prm->p)) * power(0.5f, prm->p);
    st->gain_q = 2.0f / (st->delta_k_s * (prm->q - 1.0f)) * power(0.5f, prm->q);
    st->omega_max_rad_s = tsc_reg_omega_max_rad_s(prm->profile, prm->speed_m_s,
                                                  prm->omega_max_rad_s);
    st->r_min_m = prm->speed_m_s / st->omega_max_rad_s;
    st->mode = TSC_REG_MODE_DIRECT;
    st->run_out_side = 1.0f;
    return TSC_REG_OK;
}

/* x^e as powf defines it for any real x: for x < 0, real only for an integer e (odd: the
 * sign of x), NaN otherwise. */
static float signed_power(float x, float e)
{
    if (x >= 0.0f) {
        return power(x, e);
    }
    if (floorf(e) != e) {
        return NAN;
    }
    const float m = power(-x, e);
    return fmodf(e, 2.0f) != 0.0f ? -m : m;
}

/* Eq. 16 as printed: alpha^(2p-1) as powf computes it, NaN for alpha < 0 (2p - 1 is not an
 * integer); fmaxf drops the NaN. */
static float paper_omega(const tsc_reg_state_t *st, const tsc_reg_params_t *prm, float alpha,
                         float phi, bool *saturated)
{
    const float w = phi + st->gain_p * signed_power(alpha, 2.0f * prm->p - 1.0f) +
                    st->gain_q * signed_power(alpha, 2.0f * prm->q - 1.0f) + prm->k * alpha;
    *saturated = !(fabsf(w) < st->omega_max_rad_s);
    return fminf(fmaxf(w, -st->omega_max_rad_s), st->omega_max_rad_s);
}

/* r_min^2 - d^2, d = distance from the target to the turning-circle centre on `side`
 * (+1 left, -1 right): positive when the target is inside that circle. */
static float inside_depth_m2(float r_min, float rho, float sin_alpha, float side)
{
    return rho * (2.0f * r_min * side * sin_alpha - rho);
}

/* Depth beyond which the limit circle misses the target by more than h = half the arrival
 * radius (d < r_min - h). RUN_OUT ends at depth 0: the band between is the hysteresis. */
static float run_out_depth_m2(const tsc_reg_state_t *st, const tsc_reg_params_t *prm)
{
    const float h = tsc_min_f(0.5f * prm->arrival_radius_m, st->r_min_m);
    return h * (2.0f * st->r_min_m - h);
}

static void update_mode(tsc_reg_state_t *st, const tsc_reg_params_t *prm, float rho,
                        float sin_alpha, float side)
{
    const float r = st->r_min_m;
    if (st->mode == TSC_REG_MODE_RUN_OUT &&
        inside_depth_m2(r, rho, sin_alpha, st->run_out_side) <= 0.0f) {
        st->mode = TSC_REG_MODE_DIRECT;
    }
    if (st->mode == TSC_REG_MODE_DIRECT &&
        inside_depth_m2(r, rho, sin_alpha, side) > run_out_depth_m2(st, prm)) {
        st->mode = TSC_REG_MODE_RUN_OUT;
        st->run_out_side = side;
    }
}

/* Turn away at the limit. Doing so changes the depth at 4 v rho cos(alpha) per second (it
 * falls once the target is behind); when it would reach 0 within this tick, command the
 * turn rate that lands the target on the circle at the tick's end (the switch of the CC
 * path falls between ticks): omega = side c omega_max moves the depth at
 * 2 v rho cos(alpha) (1 - c). */
static float run_out_omega(const tsc_reg_state_t *st, const tsc_reg_params_t *prm, float rho,
                           float cos_alpha, float depth, float dt_s, bool *saturated)
{
    const float fall = -4.0f * prm->speed_m_s * rho * cos_alpha * dt_s;
    float c = -1.0f;
    if (depth < fall) {
        c = 1.0f - 2.0f * depth / fall;
    }
    *saturated = fabsf(c) >= 1.0f;
    return st->run_out_side * c * st->omega_max_rad_s;
}

/* Eq. 16 with signed powers, as a magnitude towards the target, guarded for saturation and
 * for the loop's zero-order hold; phi_s = |v sin(alpha)/rho| on the target's side. */
static float direct_omega_mag(const tsc_reg_state_t *st, const tsc_reg_params_t *prm,
                              float abs_alpha, float phi_s, float dt_s)
{
    float w = phi_s + st->gain_p * power(abs_alpha, 2.0f * prm->p - 1.0f) +
              st->gain_q * power(abs_alpha, 2.0f * prm->q - 1.0f) + prm->k * abs_alpha;
    w = tsc_min_f(w, phi_s + abs_alpha / dt_s); /* do not turn past alpha = 0 within one tick */
    return tsc_max_f(w, 2.0f * phi_s);          /* the circle through the target: v 2 sin(alpha)/rho */
}

static float ours_omega(tsc_reg_state_t *st, const tsc_reg_params_t *prm, float alpha,
                        float rho, float sin_alpha, float cos_alpha, float phi, float dt_s, bool *saturated)
{
    const float side = alpha >= 0.0f ? 1.0f : -1.0f;
    update_mode(st, prm, rho, sin_alpha, side);
    if (st->mode == TSC_REG_MODE_RUN_OUT) {
        const float depth = inside_depth_m2(st->r_min_m, rho, sin_alpha, st->run_out_side);
        return run_out_omega(st, prm, rho, cos_alpha, depth, dt_s, saturated);
    }
    const float w = direct_omega_mag(st, prm, fabsf(alpha), side * phi, dt_s);
    *saturated = w >= st->omega_max_rad_s;
    return side * tsc_min_f(w, st->omega_max_rad_s);
}

int tsc_reg_step(tsc_reg_state_t *st, const tsc_reg_params_t *prm, const tsc_pose_t *pose, float dt_s,
                 tsc_reg_out_t *out)
{
    *out = (tsc_reg_out_t){.omega_rad_s = 0.0f, .mode = st->mode};
    if (!(dt_s >= TSC_REG_DT_MIN_S && dt_s <= TSC_REG_DT_MAX_S)) {
        return TSC_REG_EDT_RANGE;
    }
    if (!pose_finite(pose)) {
        return TSC_REG_ENOT_FINITE;
    }
    const float dx = st->target.x_m - pose->x_m;
    const float dy = st->target.y_m - pose->y_m;
    const float rho = sqrtf(dx * dx + dy * dy);
    const float alpha = tsc_reg_wrap_rad(atan2f(dy, dx) - pose->theta_rad);
    const float sin_alpha = sinf(alpha);
    /* cos(alpha) from its sine, and the heading from the bearing (cos b, sin b) = (dx, dy) / rho
     * turned back by alpha: no more trigonometry. */
    const float cos_alpha = (fabsf(alpha) <= 0.5f * PI_F ? 1.0f : -1.0f) * sqrtf(tsc_max_f(0.0f, 1.0f - sin_alpha * sin_alpha));
    const float inv_rho = 1.0f / tsc_max_f(rho, RHO_FLOOR_M);
    const float phi = prm->speed_m_s * sin_alpha * inv_rho;
    if (rho > RHO_FLOOR_M) {
        out->cos_heading = (dx * cos_alpha + dy * sin_alpha) * inv_rho;
        out->sin_heading = (dy * cos_alpha - dx * sin_alpha) * inv_rho;
    } else {
        out->cos_heading = cosf(pose->theta_rad);
        out->sin_heading = sinf(pose->theta_rad);
    }
    bool saturated;
    out->omega_rad_s = prm->law == TSC_REG_LAW_PAPER
                           ? paper_omega(st, prm, alpha, phi, &saturated)
                           : ours_omega(st, prm, alpha, rho, sin_alpha, cos_alpha, phi, dt_s, &saturated);
    out->alpha_rad = alpha;
    out->sin_alpha = sin_alpha;
    out->cos_alpha = cos_alpha;
    out->rho_m = rho;
    out->saturated = saturated;
    out->mode = st->mode;
    return TSC_REG_OK;
}

bool tsc_reg_arrived(const tsc_reg_params_t *prm, const tsc_reg_out_t *out, float dt_s)
{
    const float r = prm->arrival_radius_m;
    const float along_m = out->rho_m * out->cos_alpha;
    const float across_m = out->rho_m * fabsf(out->sin_alpha);
    const float half_tick_m = 0.5f * prm->speed_m_s * dt_s;
    return out->rho_m <= r || (across_m <= r && fabsf(along_m) <= half_tick_m);
}
