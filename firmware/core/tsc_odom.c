/* Odometry: see tsc_odom.h for the contract and odom.md for the model. */
#include "core/tsc_odom.h"

#include <math.h>

#define PI_F            3.14159265358979f
#define TWO_PI_F        6.28318530717959f
#define CDEG_PER_TURN   36000
#define CDEG_HALF_TURN  18000
#define RAD_PER_CDEG    (PI_F / 18000.0f)
#define SMALL_ANGLE_RAD 1e-3f

typedef struct {
    float dl_m;
    float dr_m;
    float dtheta_rad;
} step_t;

static float wrap_rad(float a)
{
    float w = fmodf(a + PI_F, TWO_PI_F);
    if (w <= 0.0f) {
        w += TWO_PI_F;
    }
    return w - PI_F;
}

static bool positive_finite(float x)
{
    return isfinite(x) && x > 0.0f;
}

static bool gate_valid(float x)
{
    return isfinite(x) && x >= 0.0f;
}

void tsc_odom_config_kobuki(tsc_odom_config_t *cfg)
{
    cfg->tick_rad = 0.002436916871363930f;
    cfg->wheel_radius_m = 0.035f;
    cfg->wheelbase_m = 0.230f;
    cfg->max_step_m = 0.1f;
    cfg->max_turn_rad = 0.5f;
}

int tsc_odom_init(tsc_odom_t *o, const tsc_odom_config_t *cfg, const tsc_pose_t *start)
{
    if (!positive_finite(cfg->tick_rad) || !positive_finite(cfg->wheel_radius_m) ||
        !positive_finite(cfg->wheelbase_m) || !gate_valid(cfg->max_step_m) ||
        !gate_valid(cfg->max_turn_rad) || !isfinite(start->x_m) || !isfinite(start->y_m) ||
        !isfinite(start->theta_rad)) {
        return TSC_ODOM_EINVAL;
    }
    o->cfg = *cfg;
    o->pose = *start;
    o->pose.theta_rad = wrap_rad(start->theta_rad);
    o->have_ref = false;
    o->have_held = false;
    return TSC_ODOM_OK;
}

/* Gyro increment in 1/100 degree, the shorter way round the +-180 degree wrap. */
static int32_t gyro_delta_cdeg(int16_t curr, int16_t last)
{
    int32_t d = ((int32_t)curr - (int32_t)last) % CDEG_PER_TURN;
    if (d > CDEG_HALF_TURN) {
        d -= CDEG_PER_TURN;
    } else if (d <= -CDEG_HALF_TURN) {
        d += CDEG_PER_TURN;
    }
    return d;
}

static step_t step_between(const tsc_odom_config_t *cfg, const tsc_odom_sample_t *from,
                           const tsc_odom_sample_t *to)
{
    const float m_per_tick = cfg->tick_rad * cfg->wheel_radius_m;
    step_t st;
    st.dl_m = (float)(int16_t)(uint16_t)(to->left_ticks - from->left_ticks) * m_per_tick;
    st.dr_m = (float)(int16_t)(uint16_t)(to->right_ticks - from->right_ticks) * m_per_tick;
    st.dtheta_rad = from->has_gyro && to->has_gyro
                        ? (float)gyro_delta_cdeg(to->gyro_cdeg, from->gyro_cdeg) * RAD_PER_CDEG
                        : (st.dr_m - st.dl_m) / cfg->wheelbase_m;
    return st;
}

static bool plausible(const tsc_odom_config_t *cfg, const step_t *st)
{
    const bool travel_ok = cfg->max_step_m == 0.0f ||
                           (fabsf(st->dl_m) <= cfg->max_step_m && fabsf(st->dr_m) <= cfg->max_step_m);
    const bool turn_ok = cfg->max_turn_rad == 0.0f || fabsf(st->dtheta_rad) <= cfg->max_turn_rad;
    return travel_ok && turn_ok;
}

/* Moves the pose along the arc of length ds_m turning by dtheta_rad. */
static void advance_arc(tsc_pose_t *pose, float ds_m, float dtheta_rad)
{
    const float half = 0.5f * dtheta_rad;
    /* chord = ds * sin(half) / half; the series below SMALL_ANGLE_RAD avoids 0/0 */
    const float chord = fabsf(half) > SMALL_ANGLE_RAD ? ds_m * sinf(half) / half
                                                      : ds_m * (1.0f - half * half / 6.0f);
    const float mid = pose->theta_rad + half;
    pose->x_m += chord * cosf(mid);
    pose->y_m += chord * sinf(mid);
    pose->theta_rad = wrap_rad(pose->theta_rad + dtheta_rad);
}

int tsc_odom_update(tsc_odom_t *o, const tsc_odom_sample_t *s)
{
    if (!o->have_ref) {
        o->ref = *s;
        o->have_ref = true;
        o->have_held = false;
        return TSC_ODOM_INITIALISED;
    }
    int result = TSC_ODOM_OK;
    step_t st = step_between(&o->cfg, &o->ref, s);
    if (!plausible(&o->cfg, &st)) {
        const bool follows_held = o->have_held;
        if (follows_held) {
            st = step_between(&o->cfg, &o->held, s);
        }
        if (!follows_held || !plausible(&o->cfg, &st)) {
            o->held = *s;
            o->have_held = true;
            return TSC_ODOM_REJECTED;
        }
        result = TSC_ODOM_REBASED;
    }
    o->ref = *s;
    o->have_held = false;
    advance_arc(&o->pose, 0.5f * (st.dl_m + st.dr_m), st.dtheta_rad);
    return result;
}

int tsc_odom_fix(tsc_odom_t *o, float x_m, float y_m, bool has_theta, float theta_rad, float gain)
{
    if (!isfinite(x_m) || !isfinite(y_m) || !(gain >= 0.0f && gain <= 1.0f) ||
        (has_theta && !isfinite(theta_rad))) {
        return TSC_ODOM_EINVAL;
    }
    /* Convex blend: gain 0 and 1 give the estimate and the fix exactly. */
    o->pose.x_m = (1.0f - gain) * o->pose.x_m + gain * x_m;
    o->pose.y_m = (1.0f - gain) * o->pose.y_m + gain * y_m;
    if (has_theta) {
        const float err = wrap_rad(theta_rad - o->pose.theta_rad);
        o->pose.theta_rad = gain == 1.0f ? wrap_rad(theta_rad)
                                         : wrap_rad(o->pose.theta_rad + gain * err);
    }
    return TSC_ODOM_OK;
}

tsc_pose_t tsc_odom_pose(const tsc_odom_t *o)
{
    return o->pose;
}
