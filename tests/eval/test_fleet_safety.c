/* Peer avoidance in closed loop: robots with the real firmware (node, safety filter, Kobuki
 * driver) on simulated Kobukis that collide (host/sim, scripted mode: each robot is sent one
 * target, no dispatcher, so only the robots' own filters keep them apart). Each scenario
 * asserts the separation (no two centres closer than r_i + r_j + 0.025 m, half the default
 * margin), that every robot arrives (or, where the scenario stops it, that it stops) and the
 * time taken against the slowest robot's time alone (1.35 x for pairs and three, 1.6 x for
 * eight swapping sides, 1.7 x with a fifth of the poses lost). */
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim/tsc_sim.h"
#include "tsc_check.h"

#define PI 3.14159265358979
#define SPEED 0.2
#define MAX_ROBOTS 8u
#define CLEARANCE_M 0.025 /* half the default margin */

typedef struct {
    tsc_sim_robot_t r[MAX_ROBOTS];
    size_t m;
    tsc_sim_config_t cfg;
} scene_t;

static void scene(scene_t *sc)
{
    memset(sc, 0, sizeof *sc);
    tsc_sim_config_default(&sc->cfg);
    sc->cfg.scripted = true;
    sc->cfg.script_start_s = 1.0;
    sc->cfg.settle_s = 0.5;
    sc->cfg.max_time_s = 120.0;
}

/* Robot id at (x, y) facing (tx, ty), sent there at speed v. */
static void robot(scene_t *sc, double x, double y, double tx, double ty, double v)
{
    tsc_sim_robot_t *r = &sc->r[sc->m];
    r->node_id = (uint8_t)(sc->m + 1u);
    r->x_m = x;
    r->y_m = y;
    r->theta_rad = atan2(ty - y, tx - x);
    r->speed_m_s = v;
    r->tx_m = tx;
    r->ty_m = ty;
    sc->m++;
}

typedef struct {
    tsc_sim_stats_t st;
    double time_s;        /* from the targets sent to the last arrival */
    double gap_m;         /* closest approach minus r_i + r_j */
    uint8_t states[MAX_ROBOTS];
} result_t;

static result_t play(scene_t *sc, const char *name)
{
    const double one[3] = {0.0, 0.0, 1.0};
    const tsc_dispatch_clients_t clients = {
        .n = 1u, .cap = 1u, .x_m = (double *)&one[0], .y_m = (double *)&one[1], .w = (double *)&one[2]};
    char err[256];
    tsc_sim_t *s = tsc_sim_new(&sc->cfg, &clients, sc->r, sc->m, err, sizeof err);
    ck_assert_msg(s != NULL, "%s: %s", name, err);
    ck_assert_int_ge(tsc_sim_run(s), 0);
    result_t res;
    res.st = tsc_sim_stats(s);
    res.time_s = res.st.deployed_s - sc->cfg.script_start_s;
    res.gap_m = res.st.closest.distance_m - res.st.closest.contact_m;
    for (size_t i = 0; i < sc->m; i++) {
        const tsc_sim_rig_t *rig = tsc_sim_rig(s, i);
        const tsc_plant_pose_t p = tsc_sim_rig_pose(rig);
        res.states[i] = (uint8_t)rig->robot.node.state;
        const double left_m = hypot(sc->r[i].tx_m - p.x_m, sc->r[i].ty_m - p.y_m);
        if (left_m > 0.1) { /* says where a robot that did not arrive stands */
            printf("test_fleet_safety: %s: robot %u at (%.2f, %.2f), %.2f m short, state %u, blocked %d\n",
                   name, sc->r[i].node_id, p.x_m, p.y_m, left_m, res.states[i], rig->robot.node.blocked);
        }
    }
    printf("test_fleet_safety: %-22s %zu robots: %s in %.1f s, closest %.3f m (robots %u and %u, %.3f m clear "
           "of contact), %u contacts\n",
           name, sc->m, res.st.deployed ? "arrived" : "NOT arrived", res.time_s, res.st.closest.distance_m,
           res.st.closest.a, res.st.closest.b, res.gap_m, res.st.contacts);
    tsc_sim_free(s);
    return res;
}

/* The time the slowest robot needs alone: straight at its speed, plus the Kobuki's ramps. */
static double alone_s(const scene_t *sc)
{
    double t = 0.0;
    for (size_t i = 0; i < sc->m; i++) {
        const tsc_sim_robot_t *r = &sc->r[i];
        t = fmax(t, hypot(r->tx_m - r->x_m, r->ty_m - r->y_m) / r->speed_m_s + 1.5);
    }
    return t;
}

/* Everyone arrives within ratio times alone_s, never closer than contact + CLEARANCE_M. */
static void arrives(scene_t *sc, const char *name, double ratio)
{
    result_t res = play(sc, name);
    const double max_s = ratio * alone_s(sc);
    ck_assert_msg(res.st.deployed, "%s: not every robot arrived", name);
    ck_assert_msg(res.time_s <= max_s, "%s: %.1f s, more than %.2f x %.1f s alone", name, res.time_s, ratio,
                  alone_s(sc));
    ck_assert_msg(res.gap_m >= CLEARANCE_M, "%s: %.3f m clear of contact", name, res.gap_m);
    ck_assert_uint_eq(res.st.contacts, 0u);
}

START_TEST(head_on_pair)
{
    scene_t sc;
    scene(&sc);
    robot(&sc, 0.0, 0.0, 4.0, 0.0, SPEED);
    robot(&sc, 4.0, 0.0, 0.0, 0.0, SPEED);
    arrives(&sc, "head-on", 1.35);
}
END_TEST

START_TEST(crossing_at_right_angles)
{
    scene_t sc;
    scene(&sc);
    robot(&sc, -2.0, 0.0, 2.0, 0.0, SPEED);
    robot(&sc, 0.0, -2.0, 0.0, 2.0, SPEED); /* both at the centre at the same time */
    arrives(&sc, "90-degree crossing", 1.35);
}
END_TEST

START_TEST(fast_overtakes_slow)
{
    scene_t sc;
    scene(&sc);
    robot(&sc, 0.0, 0.0, 5.0, 0.0, 0.3);
    robot(&sc, 0.8, 0.0, 3.5, 0.0, 0.12);
    arrives(&sc, "overtaking", 1.35);
}
END_TEST

START_TEST(parked_robot_on_the_path)
{
    scene_t sc;
    scene(&sc);
    robot(&sc, 0.0, 0.0, 4.0, 0.0, SPEED);
    robot(&sc, 2.0, 0.0, 2.0, 0.0, SPEED); /* its target is where it stands */
    arrives(&sc, "parked on the path", 1.35);
}
END_TEST

START_TEST(three_meet_at_one_point)
{
    scene_t sc;
    scene(&sc);
    for (int k = 0; k < 3; k++) {
        double a = 2.0 * PI * k / 3.0;
        robot(&sc, 2.0 * cos(a), 2.0 * sin(a), -2.0 * cos(a), -2.0 * sin(a), SPEED);
    }
    arrives(&sc, "three meeting", 1.35);
}
END_TEST

/* The classic test of the velocity-obstacle papers. */
START_TEST(eight_swap_antipodes)
{
    scene_t sc;
    scene(&sc);
    for (int k = 0; k < 8; k++) {
        double a = 2.0 * PI * k / 8.0;
        robot(&sc, 2.5 * cos(a), 2.5 * sin(a), -2.5 * cos(a), -2.5 * sin(a), SPEED);
    }
    arrives(&sc, "eight antipodal", 1.6);
}
END_TEST

/* Robot 2's frames reach nobody for 2 s as the pair meets: robot 1 avoids it as a stale
 * peer, grown by what it could have moved, and robot 2 still hears robot 1. */
START_TEST(stale_peer)
{
    scene_t sc;
    scene(&sc);
    robot(&sc, 0.0, 0.0, 4.0, 0.0, SPEED);
    robot(&sc, 4.0, 0.05, 0.0, 0.05, SPEED);
    sc.r[1].mute = true;
    sc.r[1].mute_from_s = 7.0;
    sc.r[1].mute_to_s = 9.0;
    arrives(&sc, "stale peer", 1.35);
}
END_TEST

/* Robot 2 dies on robot 1's path (controller gone, base stops on its command timeout, no
 * more frames): robot 1 keeps clear of where it could be and arrives. */
START_TEST(dead_peer)
{
    scene_t sc;
    scene(&sc);
    robot(&sc, 0.0, 0.0, 5.0, 0.0, SPEED);
    robot(&sc, 5.0, 0.5, 1.5, 0.05, SPEED);
    sc.r[1].dies = true;
    sc.r[1].dies_s = 10.0;
    arrives(&sc, "dead peer", 1.35);
}
END_TEST

/* The host falls silent as two robots cross: both stop (SAFE_STOP, watchdog), still apart. */
START_TEST(host_lost_mid_crossing)
{
    scene_t sc;
    scene(&sc);
    robot(&sc, -2.0, 0.0, 2.0, 0.0, SPEED);
    robot(&sc, 0.0, -2.0, 0.0, 2.0, SPEED);
    sc.cfg.host_lost = true;
    sc.cfg.host_lost_s = 9.0;
    sc.cfg.max_time_s = 20.0;
    result_t res = play(&sc, "host lost mid-crossing");
    ck_assert(!res.st.deployed);
    ck_assert_uint_eq(res.states[0], TSC_NODE_STATE_SAFE_STOP);
    ck_assert_uint_eq(res.states[1], TSC_NODE_STATE_SAFE_STOP);
    ck_assert_msg(res.gap_m >= CLEARANCE_M, "%.3f m clear of contact", res.gap_m);
    ck_assert_uint_eq(res.st.contacts, 0u);
}
END_TEST

/* A fifth of every pose lost on the way between the robots. */
START_TEST(pose_loss_eight_swap)
{
    scene_t sc;
    scene(&sc);
    for (int k = 0; k < 8; k++) {
        double a = 2.0 * PI * k / 8.0;
        robot(&sc, 2.5 * cos(a), 2.5 * sin(a), -2.5 * cos(a), -2.5 * sin(a), SPEED);
    }
    sc.cfg.pose_loss = 0.2;
    sc.cfg.plant_seed = 5u;
    arrives(&sc, "eight antipodal, 20 % poses lost", 1.7);
}
END_TEST

/* Without avoidance (separation 0, the paper's behaviour) the same head-on pair collides:
 * the scenarios above test something. */
START_TEST(without_avoidance_they_meet)
{
    scene_t sc;
    scene(&sc);
    robot(&sc, 0.0, 0.0, 4.0, 0.0, SPEED);
    robot(&sc, 4.0, 0.0, 0.0, 0.0, SPEED);
    sc.cfg.dispatch.separation_m = 0.0;
    result_t res = play(&sc, "head-on, no avoidance");
    ck_assert(res.gap_m < 0.0);
    ck_assert_uint_ge(res.st.contacts, 1u);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("fleet_safety");
    TCase *tc = tcase_create("scenarios");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, head_on_pair);
    tcase_add_test(tc, crossing_at_right_angles);
    tcase_add_test(tc, fast_overtakes_slow);
    tcase_add_test(tc, parked_robot_on_the_path);
    tcase_add_test(tc, three_meet_at_one_point);
    tcase_add_test(tc, eight_swap_antipodes);
    tcase_add_test(tc, stale_peer);
    tcase_add_test(tc, dead_peer);
    tcase_add_test(tc, host_lost_mid_crossing);
    tcase_add_test(tc, pose_loss_eight_swap);
    tcase_add_test(tc, without_avoidance_they_meet);
    suite_add_tcase(s, tc);
    return tsc_check_run(s);
}
