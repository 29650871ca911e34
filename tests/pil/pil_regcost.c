/* pil-regcost (Cortex-M4F image for QEMU mps2-an386): so that tests/pil/regcost.py can count
 * the instructions of every call in QEMU's execution trace,
 *  - calls tsc_reg_step once for each of 256 targets around the robot (16 distances from
 *    3 cm to 2.7 m, times 16 bearings over the full turn), with the node's default regulator
 *    parameters. Small distances at large bearings lie inside the turning circle (RUN_OUT
 *    mode), the rest are DIRECT;
 *  - calls control_step, the regulator followed by what the node runs after it every tick
 *    (tsc_peers_predict and tsc_safety_filter, as tsc_node.c's avoid()), with a full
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

/* The densest crowd a full table can be: the 16 nearest sites of a hexagonal lattice with
 * 0.45 m spacing (Kobukis 2.3 cm apart) around the robot, rotated by phase: 6 at 0.45 m,
 * 6 at 0.78 m, 4 at 0.9 m, every one within the filter's reach. Each is heard twice (so it
 * has a velocity), driving across the robot's heading. */
static void fill_peers(const tsc_pose_t *pose, float phase_rad)
{
    static const float ring_m[3] = {0.45f, 0.7794f, 0.9f};
    static const float offset_rad[3] = {0.0f, 0.5236f, 0.0f};
    tsc_peers_init(&peers_g);
    for (unsigned k = 0u; k < TSC_PEERS_MAX; k++) {
        unsigned ring = k < 6u ? 0u : (k < 12u ? 1u : 2u);
        float a = phase_rad + offset_rad[ring] + (float)(k % 6u) * 1.0471976f;
        float r = ring_m[ring];
        for (unsigned beat = 0u; beat < 2u; beat++) {
            tsc_peers_pose_t p = {pose->x_m + r * cosf(a) + 0.02f * (float)beat, pose->y_m + r * sinf(a),
                                  a + 1.5f, (uint8_t)beat};
            tsc_peers_on_pose(&peers_g, (uint8_t)(k + 2u), 100000u * beat, &p, &timing_g, pose->x_m, pose->y_m);
        }
        tsc_peers_on_heartbeat(&peers_g, (uint8_t)(k + 2u), TSC_WIRE_STATE_TRACKING, TSC_PROFILE_KOBUKI, 0.2f);
    }
}

/* The node's control path of one tick: regulator, then the filter against the table. */
__attribute__((noinline)) static float control_step(const tsc_reg_params_t *prm, const tsc_safety_params_t *sp,
                                                     tsc_reg_state_t *st, const tsc_pose_t *pose)
{
    tsc_reg_out_t out;
    if (tsc_reg_step(st, prm, pose, 0.01f, &out) != TSC_REG_OK) {
        return NAN;
    }
    size_t n = tsc_peers_predict(&peers_g, 150000u, &timing_g);
    tsc_safety_in_t in = {*pose, cosf(pose->theta_rad), sinf(pose->theta_rad), prm->speed_m_s, out.omega_rad_s,
                          prm->speed_m_s, out.omega_rad_s};
    tsc_safety_out_t f;
    if (tsc_safety_filter(sp, &in, peers_g.view, n, &f) != TSC_SAFETY_OK) {
        return NAN;
    }
    return f.v_m_s + f.omega_rad_s;
}

static float control_cases(const tsc_reg_params_t *prm, unsigned *calls)
{
    tsc_safety_params_t sp = {true, 1u, TSC_SAFETY_DEFAULT_RADIUS_M, TSC_SAFETY_DEFAULT_MARGIN_M, 0.0f,
                              TSC_SAFETY_DEFAULT_LOOKAHEAD_M, 1.25f, tsc_reg_omega_max_rad_s(prm->profile,
                              prm->speed_m_s, prm->omega_max_rad_s)};
    tsc_pose_t pose = {.x_m = 0.25f, .y_m = -0.5f, .theta_rad = 0.3f};
    float checksum = 0.0f;
    for (unsigned ring = 0u; ring < 4u; ring++) {
        fill_peers(&pose, 0.4f * (float)ring);
        for (unsigned j = 0u; j < 64u; j++) {
            float bearing = -3.14159265f + (float)(j + 1u) * (6.28318531f / 64.0f);
            float rho = 0.5f + 0.1f * (float)(j % 8u);
            tsc_point_t target = {pose.x_m + rho * cosf(pose.theta_rad + bearing),
                                  pose.y_m + rho * sinf(pose.theta_rad + bearing)};
            tsc_reg_state_t st;
            if (tsc_reg_start(&st, prm, &pose, target) != TSC_REG_OK) {
                return NAN;
            }
            checksum += control_step(prm, &sp, &st, &pose);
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
    unsigned control_calls = 0u;
    float control_sum = control_cases(&cfg.reg, &control_calls);
    printf("pil-regcost: %u calls of tsc_reg_step, sum of omega %ld mrad/s; %u calls of control_step with %u "
           "peers, sum %ld\n", calls, lrintf(checksum * 1000.0f), control_calls, TSC_PEERS_MAX,
           lrintf(control_sum * 1000.0f));
    return isfinite(checksum) && isfinite(control_sum) ? 0 : 1;
}
