/* Plant: see tsc_plant.h for the contract and README.md for the model. */
#include "sil/tsc_plant.h"

#include <math.h>
#include <string.h>

#define PI          3.14159265358979323846
#define TIME_EPS_S  1e-12   /* a feedback instant reached up to rounding */
#define BATTERY_DV  160u    /* 16.0 V: a charged Kobuki pack */

/* ---- configuration ----------------------------------------------------------------------- */

void tsc_plant_config_default(tsc_plant_config_t *cfg, tsc_profile_t profile)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->profile = profile;
    cfg->wheelbase_m = 0.230;
    cfg->wheel_radius_m = 0.035;
    cfg->tick_rad = 0.002436916871363930;
    cfg->wheel_speed_max_m_s = 0.7;
    cfg->omega_max_rad_s = PI;
    cfg->accel_max_m_s2 = 0.3;
    cfg->alpha_max_rad_s2 = 3.5;
    cfg->substep_s = 0.0005;
    cfg->feedback_period_s = 0.02;
    cfg->cmd_timeout_s = 0.6;
    cfg->hardware_version = 0x00010004u;
    cfg->firmware_version = 0x00010200u;
    cfg->unique_id[0] = 0x4B4F4255u; /* "KOBU" */
    cfg->unique_id[1] = 0x4B490000u; /* "KI" */
    cfg->unique_id[2] = 1u;
    cfg->answer_requests = true;
}

static bool positive(double x)
{
    return isfinite(x) && x > 0.0;
}

static bool non_negative(double x)
{
    return isfinite(x) && x >= 0.0;
}

/* NULL, or what is wrong with cfg. */
static const char *config_problem(const tsc_plant_config_t *cfg)
{
    if (cfg->profile != TSC_PROFILE_KOBUKI && cfg->profile != TSC_PROFILE_UNICYCLE) {
        return "profile must be kobuki or unicycle";
    }
    if (!positive(cfg->wheelbase_m) || !positive(cfg->wheel_radius_m) || !positive(cfg->tick_rad)) {
        return "wheelbase_m, wheel_radius_m and tick_rad must be > 0";
    }
    if (!positive(cfg->omega_max_rad_s)) {
        return "omega_max_rad_s must be > 0";
    }
    if (cfg->profile == TSC_PROFILE_KOBUKI &&
        (!positive(cfg->wheel_speed_max_m_s) || !positive(cfg->accel_max_m_s2) ||
         !positive(cfg->alpha_max_rad_s2))) {
        return "wheel_speed_max_m_s, accel_max_m_s2 and alpha_max_rad_s2 must be > 0";
    }
    if (!positive(cfg->substep_s) || cfg->substep_s > 0.01) {
        return "substep_s must be in (0, 0.01]";
    }
    if (!(cfg->feedback_period_s >= cfg->substep_s) || !isfinite(cfg->feedback_period_s)) {
        return "feedback_period_s must be finite and >= substep_s";
    }
    if (!non_negative(cfg->cmd_timeout_s)) {
        return "cmd_timeout_s must be >= 0 (0 disables it)";
    }
    if (!isfinite(cfg->x_m) || !isfinite(cfg->y_m) || !isfinite(cfg->theta_rad)) {
        return "start pose must be finite";
    }
    if (!non_negative(cfg->wheel_noise_frac) || !non_negative(cfg->gyro_noise_rad) ||
        !(cfg->slip_max >= 0.0 && cfg->slip_max < 1.0)) {
        return "noise must be >= 0 and slip_max in [0, 1)";
    }
    return NULL;
}

int tsc_plant_config_check(const tsc_plant_config_t *cfg, const char **why)
{
    const char *problem = config_problem(cfg);
    if (why != NULL) {
        *why = problem;
    }
    return problem == NULL ? TSC_PLANT_OK : TSC_PLANT_EINVAL;
}

/* ---- random numbers (tsc_splitmix64) ------------------------------------------------------ */

static double rng_uniform(uint64_t *s)
{
    return (double)(tsc_splitmix64(s) >> 11) * 0x1.0p-53;
}

static double rng_gauss(uint64_t *s)
{
    const double u1 = 1.0 - rng_uniform(s); /* (0, 1]: log is finite */
    const double u2 = rng_uniform(s);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * PI * u2);
}

/* Disturbances are held for one feedback period, so their effect does not depend on the
 * sub-step size. */
static void draw_disturbances(tsc_plant_t *p)
{
    p->noise_left = p->cfg.wheel_noise_frac * rng_gauss(&p->rng);
    p->noise_right = p->cfg.wheel_noise_frac * rng_gauss(&p->rng);
    p->slip_left = p->cfg.slip_max * rng_uniform(&p->rng);
    p->slip_right = p->cfg.slip_max * rng_uniform(&p->rng);
    p->gyro_noise_now_rad = p->cfg.gyro_noise_rad * rng_gauss(&p->rng);
}

/* ---- sensors and feedback ---------------------------------------------------------------- */

static uint16_t encoder_count(double phi_rad, double tick_rad, uint16_t start)
{
    const int64_t ticks = (int64_t)floor(phi_rad / tick_rad);
    return (uint16_t)((uint64_t)(ticks + start) & 0xFFFFu);
}

static int16_t sat_i16(double x)
{
    if (x >= 32767.0) {
        return INT16_MAX;
    }
    if (x <= -32768.0) {
        return INT16_MIN;
    }
    return (int16_t)lround(x);
}

/* Gyro angle as the Kobuki reports it: zero at power-on, 1/100 degree in [-18000, 18000). */
static int16_t gyro_cdeg(const tsc_plant_t *p)
{
    const double a = p->theta_rad - p->cfg.theta_rad + p->gyro_noise_now_rad;
    long c = lround(a * 18000.0 / PI) % 36000L;
    if (c < 0) {
        c += 36000L;
    }
    return (int16_t)(c >= 18000L ? c - 36000L : c);
}

static void queue_tx(tsc_plant_t *p, const uint8_t *bytes, size_t n)
{
    if (TSC_PLANT_TX_CAP - p->tx_len < n) {
        p->tx_overflows++;
        return;
    }
    for (size_t i = 0; i < n; i++) {
        p->tx[(p->tx_head + p->tx_len + i) % TSC_PLANT_TX_CAP] = bytes[i];
    }
    p->tx_len += n;
}

/* Cliff sensors over a floor (the ADC reads the distance), no dock in sight, no inputs. */
#define CLIFF_FLOOR_ADC 1800u
#define CONTROLLER_P 100000u /* Controller Info: kobuki_core's default gains x 1000 */
#define CONTROLLER_I 100u
#define CONTROLLER_D 2000u

static void queue_packet(tsc_plant_t *p, const tsc_kobuki_feedback_t *fb)
{
    uint8_t pkt[TSC_KOBUKI_FEEDBACK_PACKET_MAX];
    const int n = tsc_kobuki_encode_feedback(fb, pkt, sizeof pkt);
    if (n > 0) {
        queue_tx(p, pkt, (size_t)n);
    }
}

/* The raw gyro's z axis reads the executed turn rate (x and y: a level floor). */
static void sample_gyro(tsc_plant_t *p)
{
    if (p->gyro.samples < TSC_KOBUKI_GYRO_SAMPLES_MAX) {
        const double digits = p->omega_rad_s * (180.0 / PI) / (double)TSC_KOBUKI_GYRO_DIGIT_DEG_S;
        p->gyro.xyz[p->gyro.samples][0] = 0;
        p->gyro.xyz[p->gyro.samples][1] = 0;
        p->gyro.xyz[p->gyro.samples][2] = sat_i16(digits);
        p->gyro.samples++;
    }
}

/* The 50 Hz packet, then the answer to the requests since the previous one, if any. */
static void emit_feedback(tsc_plant_t *p)
{
    tsc_kobuki_feedback_t fb;
    memset(&fb, 0, sizeof fb);
    fb.has_core_sensors = fb.has_dock_ir = fb.has_inertia = fb.has_cliff = true;
    fb.has_current = fb.has_gyro_raw = fb.has_gp_input = true;
    fb.core.timestamp_ms = (uint16_t)((uint64_t)llround(p->t_s * 1000.0) & 0xFFFFu);
    fb.core.left_encoder = encoder_count(p->phi_left_rad, p->cfg.tick_rad, p->cfg.left_encoder_start);
    fb.core.right_encoder =
        encoder_count(p->phi_right_rad, p->cfg.tick_rad, p->cfg.right_encoder_start);
    fb.core.battery_dv = BATTERY_DV;
    fb.core.bumper = p->bumper;
    fb.inertia.angle_cdeg = gyro_cdeg(p);
    fb.inertia.angle_rate_cdeg_s = sat_i16(p->omega_rad_s * 18000.0 / PI);
    fb.cliff.right_adc = fb.cliff.central_adc = fb.cliff.left_adc = CLIFF_FLOOR_ADC;
    fb.gyro_raw = p->gyro;
    queue_packet(p, &fb);
    p->feedback_packets++;
    p->gyro.frame_id++;
    p->gyro.samples = 0;

    if (p->pending_request == 0u && !p->pending_controller) {
        return;
    }
    memset(&fb, 0, sizeof fb);
    fb.has_hardware = (p->pending_request & TSC_KOBUKI_REQUEST_HARDWARE) != 0u;
    fb.has_firmware = (p->pending_request & TSC_KOBUKI_REQUEST_FIRMWARE) != 0u;
    fb.has_unique_id = (p->pending_request & TSC_KOBUKI_REQUEST_UNIQUE_ID) != 0u;
    fb.has_controller = p->pending_controller;
    fb.hardware_version = p->cfg.hardware_version;
    fb.firmware_version = p->cfg.firmware_version;
    memcpy(fb.unique_id, p->cfg.unique_id, sizeof fb.unique_id);
    fb.controller = (tsc_kobuki_controller_t){0u, CONTROLLER_P, CONTROLLER_I, CONTROLLER_D};
    p->pending_request = 0u;
    p->pending_controller = false;
    if (fb.has_hardware || fb.has_firmware || fb.has_unique_id || fb.has_controller) {
        queue_packet(p, &fb);
        p->answers++;
    }
}

/* ---- dynamics ---------------------------------------------------------------------------- */

/* Scales (v, omega) together so that no wheel exceeds its limit and |omega| <= omega_max:
 * the commanded turn radius is kept and the base slows down along it. */
static void limit_twist(const tsc_plant_config_t *cfg, double *v, double *omega)
{
    double k = 1.0;
    const double wheel = fabs(*v) + 0.5 * cfg->wheelbase_m * fabs(*omega);
    if (wheel > cfg->wheel_speed_max_m_s) {
        k = cfg->wheel_speed_max_m_s / wheel;
    }
    if (fabs(*omega) * k > cfg->omega_max_rad_s) {
        k = cfg->omega_max_rad_s / fabs(*omega);
    }
    *v *= k;
    *omega *= k;
}

static double slew(double from, double to, double max_step)
{
    const double d = to - from;
    return d > max_step ? from + max_step : d < -max_step ? from - max_step : to;
}

/* The twist at the end of a sub-step of h seconds. */
static void next_twist(const tsc_plant_t *p, double h, double *v, double *omega)
{
    double tv = p->target_v_m_s;
    double tw = p->target_omega_rad_s;
    if (p->cfg.profile == TSC_PROFILE_UNICYCLE) {
        *v = tv;
        *omega = fmax(-p->cfg.omega_max_rad_s, fmin(p->cfg.omega_max_rad_s, tw));
        return;
    }
    limit_twist(&p->cfg, &tv, &tw);
    *v = slew(p->v_m_s, tv, p->cfg.accel_max_m_s2 * h);
    *omega = slew(p->omega_rad_s, tw, p->cfg.alpha_max_rad_s2 * h);
    /* v and omega slew independently, so the pair can leave the wheel limit mid-ramp */
    limit_twist(&p->cfg, v, omega);
}

/* Moves the true pose along the arc of speed v, turn rate omega for h seconds. */
static void advance_arc(tsc_plant_t *p, double v, double omega, double h)
{
    const double half = 0.5 * omega * h;
    const double chord = fabs(half) > 1e-9 ? v * h * sin(half) / half : v * h;
    const double mid = p->theta_rad + half;
    p->x_m += chord * cos(mid);
    p->y_m += chord * sin(mid);
    p->theta_rad += omega * h;
}

static void check_timeout(tsc_plant_t *p)
{
    if (p->cfg.cmd_timeout_s > 0.0 && !p->cmd_timed_out && p->last_cmd_s >= 0.0 &&
        p->t_s - p->last_cmd_s > p->cfg.cmd_timeout_s) {
        p->cmd_timed_out = true;
        p->timeouts++;
        p->target_v_m_s = 0.0;
        p->target_omega_rad_s = 0.0;
    }
}

static void substep(tsc_plant_t *p, double h)
{
    check_timeout(p);
    double v1, w1;
    next_twist(p, h, &v1, &w1);
    /* Kobuki: the mean twist over the sub-step, exact for linear acceleration ramps.
     * Unicycle: a new command takes effect at the start of the sub-step. */
    const bool ramps = p->cfg.profile == TSC_PROFILE_KOBUKI;
    const double vm = ramps ? 0.5 * (p->v_m_s + v1) : v1;
    const double wm = ramps ? 0.5 * (p->omega_rad_s + w1) : w1;
    const double half_b = 0.5 * p->cfg.wheelbase_m;
    const double vl = (vm - half_b * wm) * (1.0 + p->noise_left);
    const double vr = (vm + half_b * wm) * (1.0 + p->noise_right);
    p->phi_left_rad += vl * h / p->cfg.wheel_radius_m;
    p->phi_right_rad += vr * h / p->cfg.wheel_radius_m;
    /* slip: the wheel turns (encoders count it) but the ground moves less */
    const double gl = vl * (1.0 - p->slip_left);
    const double gr = vr * (1.0 - p->slip_right);
    advance_arc(p, 0.5 * (gl + gr), (gr - gl) / p->cfg.wheelbase_m, h);
    p->v_m_s = v1;
    p->omega_rad_s = w1;
    p->v_left_m_s = v1 - half_b * w1;
    p->v_right_m_s = v1 + half_b * w1;
    p->t_s += h;
}

/* ---- public ------------------------------------------------------------------------------ */

int tsc_plant_init(tsc_plant_t *p, const tsc_plant_config_t *cfg)
{
    if (tsc_plant_config_check(cfg, NULL) != TSC_PLANT_OK) {
        return TSC_PLANT_EINVAL;
    }
    memset(p, 0, sizeof *p);
    p->cfg = *cfg;
    tsc_kobuki_parser_init(&p->parser);
    p->x_m = cfg->x_m;
    p->y_m = cfg->y_m;
    p->theta_rad = cfg->theta_rad;
    p->last_cmd_s = -1.0;
    p->rng = cfg->seed;
    draw_disturbances(p);
    sample_gyro(p); /* the two samples before the first packet, at rest */
    sample_gyro(p);
    p->gyro_index = 1u;
    emit_feedback(p);
    p->next_feedback_s = cfg->feedback_period_s;
    return TSC_PLANT_OK;
}

void tsc_plant_rx(tsc_plant_t *p, const uint8_t *bytes, size_t n)
{
    size_t off = 0, used;
    tsc_kobuki_command_t cmd;
    while (tsc_kobuki_parse_command(&p->parser, bytes + off, n - off, &used, &cmd)) {
        off += used;
        if (cmd.has_request_extra) {
            p->version_requests++;
            p->pending_request |= p->cfg.answer_requests ? cmd.request_flags : 0u;
        }
        if (cmd.has_get_controller) {
            p->controller_requests++;
            p->pending_controller = p->pending_controller || p->cfg.answer_requests;
        }
        if (!cmd.has_base_control) {
            continue;
        }
        float v, w;
        tsc_kobuki_base_control_to_twist(&cmd.base, &v, &w);
        p->cmd_v_m_s = (double)v;
        p->cmd_omega_rad_s = (double)w;
        p->target_v_m_s = p->cmd_v_m_s;
        p->target_omega_rad_s = p->cmd_omega_rad_s;
        p->last_cmd_s = p->t_s;
        p->cmd_timed_out = false;
        p->commands++;
    }
}

void tsc_plant_step(tsc_plant_t *p, double dt_s)
{
    if (!(dt_s > 0.0) || !isfinite(dt_s)) {
        return;
    }
    const double t_end = p->t_s + dt_s;
    while (p->t_s < t_end - TIME_EPS_S) {
        const double h = fmin(p->cfg.substep_s, fmin(t_end, p->next_feedback_s) - p->t_s);
        substep(p, h);
        if (p->t_s >= (double)p->gyro_index * TSC_PLANT_GYRO_PERIOD_S - TIME_EPS_S) {
            sample_gyro(p);
            p->gyro_index++;
        }
        if (p->t_s >= p->next_feedback_s - TIME_EPS_S) {
            p->t_s = p->next_feedback_s; /* no drift of the 50 Hz grid */
            p->next_feedback_s += p->cfg.feedback_period_s;
            emit_feedback(p);
            draw_disturbances(p);
        }
    }
}

size_t tsc_plant_tx(tsc_plant_t *p, uint8_t *buf, size_t cap)
{
    const size_t n = cap < p->tx_len ? cap : p->tx_len;
    for (size_t i = 0; i < n; i++) {
        buf[i] = p->tx[(p->tx_head + i) % TSC_PLANT_TX_CAP];
    }
    p->tx_head = (p->tx_head + n) % TSC_PLANT_TX_CAP;
    p->tx_len -= n;
    return n;
}

tsc_plant_pose_t tsc_plant_pose(const tsc_plant_t *p)
{
    tsc_plant_pose_t pose = {p->x_m, p->y_m, 0.0};
    double th = fmod(p->theta_rad + PI, 2.0 * PI);
    if (th <= 0.0) {
        th += 2.0 * PI;
    }
    pose.theta_rad = th - PI;
    return pose;
}

void tsc_plant_set_bumper(tsc_plant_t *p, uint8_t bumper)
{
    p->bumper = bumper & (TSC_PLANT_BUMPER_RIGHT | TSC_PLANT_BUMPER_CENTRE | TSC_PLANT_BUMPER_LEFT);
}

void tsc_plant_push(tsc_plant_t *p, double dx_m, double dy_m)
{
    if (isfinite(dx_m) && isfinite(dy_m)) {
        p->x_m += dx_m;
        p->y_m += dy_m;
    }
}

void tsc_plant_status(const tsc_plant_t *p, tsc_plant_status_t *st)
{
    memset(st, 0, sizeof *st);
    st->t_s = p->t_s;
    st->v_m_s = p->v_m_s;
    st->omega_rad_s = p->omega_rad_s;
    st->v_left_m_s = p->v_left_m_s;
    st->v_right_m_s = p->v_right_m_s;
    st->cmd_v_m_s = p->cmd_v_m_s;
    st->cmd_omega_rad_s = p->cmd_omega_rad_s;
    st->cmd_timed_out = p->cmd_timed_out;
    st->left_encoder = encoder_count(p->phi_left_rad, p->cfg.tick_rad, p->cfg.left_encoder_start);
    st->right_encoder =
        encoder_count(p->phi_right_rad, p->cfg.tick_rad, p->cfg.right_encoder_start);
    st->gyro_cdeg = gyro_cdeg(p);
    st->commands = p->commands;
    st->timeouts = p->timeouts;
    st->feedback_packets = p->feedback_packets;
    st->tx_overflows = p->tx_overflows;
    st->version_requests = p->version_requests;
    st->controller_requests = p->controller_requests;
    st->answers = p->answers;
    st->rx = p->parser.stats;
}
