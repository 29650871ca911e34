/* Exact-arc unicycle plant and closed-loop runner for the regulator (see reg_sim.h). */
#include "reg_sim.h"

#include <math.h>

static const double PI = 3.14159265358979323846;

static double wrap_pi(double a)
{
    return a - 2.0 * PI * ceil((a - PI) / (2.0 * PI));
}

/* sin(u)/u without the 0/0. */
static double sinc(double u)
{
    return fabs(u) < 1e-4 ? 1.0 - u * u / 6.0 : sin(u) / u;
}

void reg_sim_arc(reg_sim_pose_t *pose, double v_m_s, double omega_rad_s, double dt_s)
{
    const double turn = omega_rad_s * dt_s;
    const double chord = v_m_s * dt_s * sinc(0.5 * turn);
    const double mid = pose->theta_rad + 0.5 * turn;
    pose->x_m += chord * cos(mid);
    pose->y_m += chord * sin(mid);
    pose->theta_rad = wrap_pi(pose->theta_rad + turn);
}

static double closest_straight(const reg_sim_pose_t *p, double len, double tx, double ty,
                               double *s_m)
{
    const double ux = cos(p->theta_rad);
    const double uy = sin(p->theta_rad);
    const double t = fmin(len, fmax(0.0, (tx - p->x_m) * ux + (ty - p->y_m) * uy));
    *s_m = t;
    return hypot(tx - (p->x_m + t * ux), ty - (p->y_m + t * uy));
}

double reg_sim_arc_closest(const reg_sim_pose_t *pose, double v_m_s, double omega_rad_s,
                           double dt_s, double tx_m, double ty_m, double *s_m)
{
    const double len = v_m_s * dt_s;
    const double sweep = fabs(omega_rad_s) * dt_s;
    if (sweep < 1e-7) {
        return closest_straight(pose, len, tx_m, ty_m, s_m);
    }
    /* On the circle the distance to the target is smallest at the target's own angle. */
    const double radius = v_m_s / omega_rad_s; /* signed: > 0 turning left */
    const double cx = pose->x_m - radius * sin(pose->theta_rad);
    const double cy = pose->y_m + radius * cos(pose->theta_rad);
    const double psi0 = atan2(pose->y_m - cy, pose->x_m - cx);
    const double psit = atan2(ty_m - cy, tx_m - cx);
    double ahead = (omega_rad_s > 0.0 ? psit - psi0 : psi0 - psit);
    ahead -= 2.0 * PI * floor(ahead / (2.0 * PI));
    if (ahead <= sweep) {
        *s_m = fabs(radius) * ahead;
        return fabs(hypot(tx_m - cx, ty_m - cy) - fabs(radius));
    }
    reg_sim_pose_t end = *pose;
    reg_sim_arc(&end, v_m_s, omega_rad_s, dt_s);
    const double d0 = hypot(tx_m - pose->x_m, ty_m - pose->y_m);
    const double d1 = hypot(tx_m - end.x_m, ty_m - end.y_m);
    *s_m = d0 <= d1 ? 0.0 : len;
    return fmin(d0, d1);
}

static tsc_pose_t to_float(const reg_sim_pose_t *p)
{
    return (tsc_pose_t){(float)p->x_m, (float)p->y_m, (float)p->theta_rad};
}

reg_sim_result_t reg_sim_run(const tsc_reg_params_t *prm, reg_sim_pose_t start, double tx_m,
                             double ty_m, double dt_s, double cap_m, reg_sim_arrive_t how,
                             double arrive_m)
{
    reg_sim_result_t res = {0};
    tsc_reg_state_t st;
    tsc_pose_t pf = to_float(&start);
    const tsc_point_t target = {(float)tx_m, (float)ty_m};
    if (tsc_reg_start(&st, prm, &pf, target) != TSC_REG_OK) {
        return res;
    }
    const double v = (double)prm->speed_m_s;
    const long max_steps = (long)ceil(cap_m / (v * dt_s));
    reg_sim_pose_t pose = start;
    for (res.steps = 0; res.steps < max_steps; res.steps++) {
        tsc_reg_out_t out;
        pf = to_float(&pose);
        if (tsc_reg_step(&st, prm, &pf, (float)dt_s, &out) != TSC_REG_OK) {
            break;
        }
        const double omega = (double)out.omega_rad_s;
        res.used_run_out |= out.mode == TSC_REG_MODE_RUN_OUT;
        res.max_abs_omega_rad_s = fmax(res.max_abs_omega_rad_s, fabs(omega));
        if (how == REG_SIM_ARRIVE_TICK && tsc_reg_arrived(prm, &out, (float)dt_s)) {
            res.arrived = true;
            res.miss_m = (double)out.rho_m;
            break;
        }
        if (how == REG_SIM_ARRIVE_CLOSEST) {
            double s;
            const double d = reg_sim_arc_closest(&pose, v, omega, dt_s, tx_m, ty_m, &s);
            if (d <= arrive_m) {
                res.arrived = true;
                res.miss_m = d;
                res.length_m += s;
                break;
            }
        }
        reg_sim_arc(&pose, v, omega, dt_s);
        res.length_m += v * dt_s;
    }
    return res;
}

double reg_sim_uniform(uint64_t *seed, double lo, double hi)
{
    return lo + (hi - lo) * (double)(tsc_splitmix64(seed) >> 11) * (1.0 / 9007199254740992.0);
}
