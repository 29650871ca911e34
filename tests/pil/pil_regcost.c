/* pil-regcost (Cortex-M4F image for QEMU mps2-an386): so that tests/pil/regcost.py can count
 * the instructions of every call in QEMU's execution trace,
 *  - calls tsc_reg_step once for each of 256 targets around the robot (16 distances from
 *    3 cm to 2.7 m, times 16 bearings over the full turn), with the node's default regulator
 *    parameters. Small distances at large bearings lie inside the turning circle (RUN_OUT
 *    mode), the rest are DIRECT;
 *  - calls control_step, the regulator followed by what the node runs after it every tick
 *    (tsc_safety_filter over the neighbour table, as tsc_node.c's avoid()), with a full
 *    neighbour table of TSC_PEERS_MAX moving peers packed around the robot (fill_peers),
 *    for 64 targets and 4 rotations of the crowd. */
#include <math.h>
#include <stdio.h>

#include "core/tsc_node.h"
#include "core/tsc_peers.h"
#include "core/tsc_reg.h"
#include "core/tsc_safety.h"

#define DISTANCES 16u
#define BEARINGS 16u

/* Not inlined, so that every measured call is one `bl tsc_reg_step` from here. */
__attribute__((noinline)) static float run_case(const tsc_reg_params_t *prm, float rho_m, float bearing_rad)
{
    tsc_pose_t pose = {.x_m = 0.25f, .y_m = -0.5f, .theta_rad = 0.3f};
    tsc_point_t target = {pose.x_m + rho_m * cosf(pose.theta_rad + bearing_rad),
                          pose.y_m + rho_m * sinf(pose.theta_rad + bearing_rad)};
    tsc_reg_state_t st;
    tsc_reg_out_t out;
    if (tsc_reg_start(&st, prm, &pose, target) != TSC_REG_OK ||
        tsc_reg_step(&st, prm, &pose, 0.01f, &out) != TSC_REG_OK) {
        return NAN;
    }
    return out.omega_rad_s;
}

static tsc_peers_t peers_g;
static const tsc_peers_timing_t timing_g = {100u, 1000u, 60000u, TSC_SAFETY_DEFAULT_LOOKAHEAD_M};

/* Peer k at distance r, bearing a from the robot, heard twice (so it has a velocity) while
 * driving across the bearing. */
static void add_peer(const tsc_pose_t *pose, unsigned k, float r, float a)
{
    for (unsigned beat = 0u; beat < 2u; beat++) {
        tsc_peers_pose_t p = {pose->x_m + r * cosf(a) + 0.02f * (float)beat, pose->y_m + r * sinf(a), a + 1.5f,
                              (uint8_t)beat};
        tsc_peers_on_pose(&peers_g, (uint8_t)(k + 2u), 100000u * beat, &p, &timing_g, pose->x_m, pose->y_m);
    }
    tsc_peers_on_heartbeat(&peers_g, (uint8_t)(k + 2u), TSC_WIRE_STATE_TRACKING, TSC_PROFILE_KOBUKI, 0.2f,
                           &timing_g);
}

/* The densest crowd the filter lets form, the worst case: the 16 nearest sites of a
 * hexagonal lattice around the robot with the spacing of the separation it keeps between
 * look-ahead points (0.52 m: Kobukis 17 cm apart), rotated by phase: 6 at 0.52 m, 6 at
 * 0.90 m, 4 at 1.04 m, every one within the filter's reach (a closer packing puts them all
 * inside the separation, which only a disturbance does). */
static void fill_jam(const tsc_pose_t *pose, float phase_rad)
{
    static const float ring_m[3] = {0.52f, 0.9007f, 1.04f};
    static const float offset_rad[3] = {0.0f, 0.5236f, 0.0f};
    tsc_peers_init(&peers_g);
    for (unsigned k = 0u; k < TSC_PEERS_MAX; k++) {
        unsigned ring = k < 6u ? 0u : (k < 12u ? 1u : 2u);
        add_peer(pose, k, ring_m[ring], phase_rad + offset_rad[ring] + (float)(k % 6u) * 1.0471976f);
    }
}

/* A dense fleet: 17 robots on 20 m^2 (0.85 per m^2, three times the paper's Fig. 6 field),
 * the 16 others at least 0.6 m apart and from the robot, within 2.5 m of it; placed by a
 * seeded generator, so every run has the same fleet for a phase. */
static void fill_fleet(const tsc_pose_t *pose, float phase_rad)
{
    static float px[TSC_PEERS_MAX], py[TSC_PEERS_MAX];
    uint32_t rng = 0x9E3779B9u ^ (uint32_t)(phase_rad * 1000.0f);
    tsc_peers_init(&peers_g);
    for (unsigned k = 0u; k < TSC_PEERS_MAX;) {
        rng = rng * 1664525u + 1013904223u;
        float r = 0.6f + 1.9f * (float)(rng >> 8) / 16777216.0f;
        rng = rng * 1664525u + 1013904223u;
        float a = 6.2831853f * (float)(rng >> 8) / 16777216.0f;
        float x = r * cosf(a), y = r * sinf(a);
        bool clear = true;
        for (unsigned j = 0u; j < k && clear; j++) {
            clear = (x - px[j]) * (x - px[j]) + (y - py[j]) * (y - py[j]) >= 0.36f;
        }
        if (clear) {
            px[k] = x;
            py[k] = y;
            add_peer(pose, k, r, a);
            k++;
        }
    }
}

/* The node's control path of one tick: regulator, then the filter against the table. */
static inline float control_step(const tsc_reg_params_t *prm, const tsc_safety_params_t *sp, tsc_reg_state_t *st,
                                 const tsc_pose_t *pose)
{
    tsc_reg_out_t out;
    if (tsc_reg_step(st, prm, pose, 0.01f, &out) != TSC_REG_OK) {
        return NAN;
    }
    tsc_safety_in_t in = {150000u, tsc_peers_fresh_us(&timing_g), *pose, out.cos_heading, out.sin_heading,
                          prm->speed_m_s, out.omega_rad_s, prm->speed_m_s, out.omega_rad_s};
    tsc_safety_out_t f;
    if (tsc_safety_filter(sp, &in, peers_g.view, peers_g.count, &f) != TSC_SAFETY_OK) {
        return NAN;
    }
    return f.v_m_s + f.omega_rad_s;
}

/* Not inlined: each is the measured function (tests/pil/regcost.py control_step_jam, ...);
 * the counters keep the compiler from folding the two into one. */
static volatile unsigned jam_steps_g, fleet_steps_g;

__attribute__((noinline)) static float control_step_jam(const tsc_reg_params_t *prm, const tsc_safety_params_t *sp,
                                                         tsc_reg_state_t *st, const tsc_pose_t *pose)
{
    jam_steps_g++;
    return control_step(prm, sp, st, pose);
}

__attribute__((noinline)) static float control_step_fleet(const tsc_reg_params_t *prm, const tsc_safety_params_t *sp,
                                                           tsc_reg_state_t *st, const tsc_pose_t *pose)
{
    fleet_steps_g++;
    return control_step(prm, sp, st, pose);
}

static float control_cases(const tsc_reg_params_t *prm, bool jam, unsigned *calls)
{
    tsc_safety_params_t sp = {true, 1u, TSC_SAFETY_DEFAULT_RADIUS_M, TSC_SAFETY_DEFAULT_MARGIN_M, 0.0f,
                              TSC_SAFETY_DEFAULT_LOOKAHEAD_M, 1.25f, tsc_reg_omega_max_rad_s(prm->profile,
                              prm->speed_m_s, prm->omega_max_rad_s)};
    tsc_pose_t pose = {.x_m = 0.25f, .y_m = -0.5f, .theta_rad = 0.3f};
    float checksum = 0.0f;
    for (unsigned ring = 0u; ring < 4u; ring++) {
        if (jam) {
            fill_jam(&pose, 0.4f * (float)ring);
        } else {
            fill_fleet(&pose, 0.4f * (float)ring);
        }
        for (unsigned j = 0u; j < 64u; j++) {
            float bearing = -3.14159265f + (float)(j + 1u) * (6.28318531f / 64.0f);
            float rho = 0.5f + 0.1f * (float)(j % 8u);
            tsc_point_t target = {pose.x_m + rho * cosf(pose.theta_rad + bearing),
                                  pose.y_m + rho * sinf(pose.theta_rad + bearing)};
            tsc_reg_state_t st;
            if (tsc_reg_start(&st, prm, &pose, target) != TSC_REG_OK) {
                return NAN;
            }
            checksum += jam ? control_step_jam(prm, &sp, &st, &pose) : control_step_fleet(prm, &sp, &st, &pose);
            (*calls)++;
        }
    }
    return checksum;
}

int main(void)
{
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, 1u);
    float checksum = 0.0f;
    unsigned calls = 0u;
    float rho = 0.03f;
    for (unsigned i = 0u; i < DISTANCES; i++, rho *= 1.35f) {
        for (unsigned j = 0u; j < BEARINGS; j++) {
            float bearing = -3.14159265f + (float)(j + 1u) * (6.28318531f / (float)BEARINGS);
            checksum += run_case(&cfg.reg, rho, bearing);
            calls++;
        }
    }
    unsigned jam_calls = 0u, fleet_calls = 0u;
    float jam_sum = control_cases(&cfg.reg, true, &jam_calls);
    float fleet_sum = control_cases(&cfg.reg, false, &fleet_calls);
    printf("pil-regcost: %u calls of tsc_reg_step, sum of omega %ld mrad/s; %u + %u calls of control_step with %u "
           "peers (jam, fleet), sums %ld, %ld\n", calls, lrintf(checksum * 1000.0f), jam_calls, fleet_calls,
           TSC_PEERS_MAX, lrintf(jam_sum * 1000.0f), lrintf(fleet_sum * 1000.0f));
    return isfinite(checksum) && isfinite(jam_sum) && isfinite(fleet_sum) ? 0 : 1;
}
