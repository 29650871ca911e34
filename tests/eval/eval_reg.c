/* Regulator evaluation (RESULTS.md section 3): random single-waypoint runs, one CSV row per target.
 *
 *   eval_reg ideal|plant kobuki|unicycle SPEED_M_S paper|ours N SEED
 *
 * Targets: rho0 uniform in [0.05, 5] m, bearing and heading uniform (as bench-reg), from
 * reg_sim_uniform(SEED). Laws: paper = TSC_REG_LAW_PAPER (eq. 16 as printed), ours =
 * TSC_REG_LAW_FIXED_TIME. Regulator defaults (p 0.75, q 2, k 2, eta 0.5), 100 Hz loop; the
 * unicycle profile turns at most pi rad/s. bound = relaxed-Dubins length (tsc_dubins) with
 * r_min = speed / omega_max.
 *  - ideal: the regulator alone on the ideal saturated unicycle (reg_sim, exact arcs), as
 *    bench-reg: arrived = reached within the 0.02 m arrival radius by tsc_reg_arrived on a
 *    loop tick; ratio = (path to the closest approach within 1 mm + its distance) / bound,
 *    empty when no approach within 1 mm. Path cap 3 bound + 4 pi r_min + 1 m.
 *  - plant: the whole robot (host/sim rig: node + Kobuki driver over the Kobuki byte stream)
 *    on the plant of the same profile (Kobuki: 0.3 m/s^2 and 3.5 rad/s^2 limits), from rest,
 *    one final waypoint over CAN; arrived = the node reports HOLD within the path cap's
 *    time plus 5 s; ratio = (ground-truth path to HOLD + the distance left then) / bound;
 *    time_s = time to HOLD; miss_hold_m = distance to the target at HOLD, miss_rest_m where
 *    the base came to rest (at most SETTLE_S later); v_hold_m_s = the base's speed at HOLD. The unicycle plant integrates one exact
 *    arc per loop tick (substep 10 ms): it has no limits to resolve between ticks. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../bench/reg/reg_sim.h"
#include "core/tsc_dubins.h"
#include "sim/tsc_sim_rig.h"

#define DT_S 0.01
#define ARRIVE_OP_M 0.02
#define ARRIVE_PRECISE_M 0.001
#define UNICYCLE_OMEGA_MAX_RAD_S 3.14159265f
#define SETTLE_S 3.0 /* plant: time allowed to come to rest after HOLD (1.7 s from 0.5 m/s) */

static const double PI = 3.14159265358979323846;

typedef struct {
    reg_sim_pose_t start;
    double tx_m, ty_m;
} target_t;

static target_t next_target(uint64_t *seed)
{
    target_t c;
    const double rho = reg_sim_uniform(seed, 0.05, 5.0);
    const double bearing = reg_sim_uniform(seed, -PI, PI);
    c.start.x_m = reg_sim_uniform(seed, -5.0, 5.0);
    c.start.y_m = reg_sim_uniform(seed, -5.0, 5.0);
    c.start.theta_rad = reg_sim_uniform(seed, -PI, PI);
    c.tx_m = c.start.x_m + rho * cos(bearing);
    c.ty_m = c.start.y_m + rho * sin(bearing);
    return c;
}

static tsc_reg_params_t params(tsc_profile_t profile, float speed, tsc_reg_law_t law,
                               float arrival_m)
{
    return (tsc_reg_params_t){.p = TSC_REG_DEFAULT_P, .q = TSC_REG_DEFAULT_Q,
                              .k = TSC_REG_DEFAULT_K, .eta = TSC_REG_DEFAULT_ETA,
                              .speed_m_s = speed, .omega_max_rad_s = UNICYCLE_OMEGA_MAX_RAD_S,
                              .arrival_radius_m = arrival_m, .profile = profile, .law = law};
}

static void ideal_row(const tsc_reg_params_t *op, const tsc_reg_params_t *precise,
                      const target_t *c, double bound, double cap)
{
    const reg_sim_result_t a = reg_sim_run(op, c->start, c->tx_m, c->ty_m, DT_S, cap,
                                           REG_SIM_ARRIVE_TICK, ARRIVE_OP_M);
    const reg_sim_result_t b = reg_sim_run(precise, c->start, c->tx_m, c->ty_m, DT_S, cap,
                                           REG_SIM_ARRIVE_CLOSEST, ARRIVE_PRECISE_M);
    printf("%d,", a.arrived);
    if (b.arrived) {
        printf("%.6f", (b.length_m + b.miss_m) / bound);
    }
    printf(",,,,\n");
}

static void plant_row(const tsc_reg_params_t *op, const target_t *c, double bound, double cap)
{
    static tsc_sim_rig_t rig;
    tsc_node_config_t nc;
    tsc_node_config_default(&nc, 1u);
    nc.reg = *op;
    nc.start_pose = (tsc_pose_t){(float)c->start.x_m, (float)c->start.y_m,
                                 (float)c->start.theta_rad};
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, op->profile);
    pc.omega_max_rad_s = op->profile == TSC_PROFILE_UNICYCLE ? (double)op->omega_max_rad_s
                                                              : pc.omega_max_rad_s;
    if (op->profile == TSC_PROFILE_UNICYCLE) {
        pc.substep_s = DT_S; /* no limits to resolve: one exact arc per loop tick is exact */
    }
    pc.x_m = c->start.x_m;
    pc.y_m = c->start.y_m;
    pc.theta_rad = c->start.theta_rad;
    if (tsc_sim_rig_init(&rig, &nc, &pc, 0u) != 0) {
        fprintf(stderr, "eval_reg: rig refused its configuration\n");
        exit(1);
    }
    const tsc_waypoint_msg_t w = {.plan_epoch = 1u, .seq = 0u, .final = true,
                                  .x_m = (float)c->tx_m, .y_m = (float)c->ty_m};
    tsc_can_frame_t f;
    if (tsc_waypoint_pack(&w, 1u, &f, NULL) != TSC_CODEC_OK || !tsc_sim_rig_deliver(&rig, &f)) {
        fprintf(stderr, "eval_reg: waypoint not packed\n");
        exit(1);
    }
    const uint64_t limit_us = (uint64_t)((cap / (double)op->speed_m_s + 5.0) * 1e6);
    while (rig.robot.node.state != TSC_NODE_STATE_HOLD && rig.now_us < limit_us) {
        tsc_sim_rig_tick(&rig);
        rig.out_len = 0u; /* telemetry is not looked at */
    }
    const bool arrived = rig.robot.node.state == TSC_NODE_STATE_HOLD;
    const double t_s = (double)rig.now_us * 1e-6, path_m = rig.path_m;
    const tsc_plant_pose_t h = tsc_sim_rig_pose(&rig);
    const double miss_hold_m = hypot(h.x_m - c->tx_m, h.y_m - c->ty_m);
    tsc_plant_status_t ps;
    tsc_plant_status(&rig.plant, &ps);
    const double v_hold_m_s = ps.v_m_s;
    for (uint64_t end = rig.now_us + (uint64_t)(SETTLE_S * 1e6);
         arrived && rig.now_us < end && (ps.v_m_s != 0.0 || ps.omega_rad_s != 0.0);) {
        tsc_sim_rig_tick(&rig);
        rig.out_len = 0u;
        tsc_plant_status(&rig.plant, &ps);
    }
    const tsc_plant_pose_t p = tsc_sim_rig_pose(&rig);
    if (arrived) {
        printf("1,%.6f,%.3f,%.5f,%.5f,%.4f\n", (path_m + miss_hold_m) / bound, t_s, miss_hold_m,
               hypot(p.x_m - c->tx_m, p.y_m - c->ty_m), v_hold_m_s);
    } else {
        printf("0,,,,,\n");
    }
}

int main(int argc, char **argv)
{
    const bool ok = argc == 7 && (strcmp(argv[1], "ideal") == 0 || strcmp(argv[1], "plant") == 0) &&
                    (strcmp(argv[2], "kobuki") == 0 || strcmp(argv[2], "unicycle") == 0) &&
                    (strcmp(argv[4], "paper") == 0 || strcmp(argv[4], "ours") == 0) &&
                    atol(argv[5]) > 0;
    if (!ok) {
        fprintf(stderr, "usage: eval_reg ideal|plant kobuki|unicycle SPEED_M_S paper|ours N SEED\n");
        return 2;
    }
    const bool plant = strcmp(argv[1], "plant") == 0;
    const tsc_profile_t profile = strcmp(argv[2], "kobuki") == 0 ? TSC_PROFILE_KOBUKI
                                                                 : TSC_PROFILE_UNICYCLE;
    const float speed = strtof(argv[3], NULL);
    const tsc_reg_law_t law = strcmp(argv[4], "paper") == 0 ? TSC_REG_LAW_PAPER
                                                            : TSC_REG_LAW_FIXED_TIME;
    const long n = atol(argv[5]);
    uint64_t seed = strtoull(argv[6], NULL, 0);
    const tsc_reg_params_t op = params(profile, speed, law, (float)ARRIVE_OP_M);
    const tsc_reg_params_t precise = params(profile, speed, law, (float)ARRIVE_PRECISE_M);
    if (tsc_reg_validate(&op) != TSC_REG_OK) {
        fprintf(stderr, "eval_reg: the regulator refuses speed %s on this profile\n", argv[3]);
        return 1;
    }
    const float r_min = speed / tsc_reg_omega_max_rad_s(profile, speed, UNICYCLE_OMEGA_MAX_RAD_S);
    puts("i,rho0_m,alpha0_rad,bound_m,arrived,ratio,time_s,miss_hold_m,miss_rest_m,v_hold_m_s");
    for (long i = 0; i < n; i++) {
        const target_t c = next_target(&seed);
        const tsc_pose_t p = {(float)c.start.x_m, (float)c.start.y_m, (float)c.start.theta_rad};
        const double bound =
            (double)tsc_dubins_pose_to_point_m(&p, (tsc_point_t){(float)c.tx_m, (float)c.ty_m}, r_min);
        const double cap = 3.0 * bound + 4.0 * PI * (double)r_min + 1.0;
        const double dx = c.tx_m - c.start.x_m, dy = c.ty_m - c.start.y_m;
        printf("%ld,%.4f,%.4f,%.5f,", i, hypot(dx, dy),
               remainder(atan2(dy, dx) - c.start.theta_rad, 2.0 * PI), bound);
        if (plant) {
            plant_row(&op, &c, bound, cap);
        } else {
            ideal_row(&op, &precise, &c, bound, cap);
        }
    }
    return 0;
}
