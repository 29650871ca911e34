/* host/sim: the robot rig and the fleet simulator (dispatcher core + robots on an in-memory
 * bus) deploy for real, deterministically, and account for every frame. */
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../bench/reg/reg_sim.h"
#include "dispatch/tsc_dispatch_log.h"
#include "sim/tsc_sim.h"
#include "tsc_check.h"

static tsc_sim_rig_t rig;

static void rig_setup(float speed, tsc_profile_t profile)
{
    tsc_node_config_t nc;
    tsc_node_config_default(&nc, 5u);
    nc.reg.speed_m_s = speed;
    nc.reg.profile = profile;
    nc.reg.omega_max_rad_s = 3.14159265f;
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, profile);
    ck_assert_int_eq(tsc_sim_rig_init(&rig, &nc, &pc, 0u), 0);
}

static tsc_can_frame_t waypoint(uint8_t node, double x, double y)
{
    const tsc_waypoint_msg_t w = {.plan_epoch = 1u, .seq = 0u, .final = true, .x_m = (float)x, .y_m = (float)y};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_waypoint_pack(&w, node, &f, NULL), TSC_CODEC_OK);
    return f;
}

START_TEST(rig_drives_to_a_waypoint_and_reports)
{
    rig_setup(0.2f, TSC_PROFILE_KOBUKI);
    const tsc_can_frame_t f = waypoint(5u, 1.0, 0.5);
    ck_assert(tsc_sim_rig_deliver(&rig, &f));
    size_t sent = 0;
    while (rig.robot.node.state != TSC_NODE_STATE_HOLD && rig.now_us < 30000000u) {
        tsc_sim_rig_tick(&rig);
        tsc_can_frame_t buf[TSC_SIM_OUTBOX_MAX];
        sent += tsc_sim_rig_take(&rig, buf, TSC_SIM_OUTBOX_MAX);
        ck_assert_uint_eq(rig.out_len, 0u);
    }
    ck_assert_int_eq(rig.robot.node.state, TSC_NODE_STATE_HOLD);
    const tsc_plant_pose_t p = tsc_sim_rig_pose(&rig);
    ck_assert_double_le(hypot(p.x_m - 1.0, p.y_m - 0.5), 0.05);
    ck_assert_double_ge(rig.path_m, hypot(1.0, 0.5) - 0.05);
    ck_assert_uint_eq(rig.now_us, rig.ticks * 10000u); /* 100 Hz default loop */
    ck_assert_uint_gt(sent, 10u);                       /* boot-up, heartbeat, pose, status */
    ck_assert_uint_eq(rig.outbox_dropped, 0u);
}
END_TEST

START_TEST(rig_take_is_partial_and_ordered)
{
    rig_setup(0.2f, TSC_PROFILE_KOBUKI);
    for (int k = 0; k < 50; k++) {
        tsc_sim_rig_tick(&rig);
    }
    const size_t pending = rig.out_len;
    ck_assert_uint_gt(pending, 2u);
    const tsc_can_frame_t second = rig.outbox[1];
    tsc_can_frame_t one;
    ck_assert_uint_eq(tsc_sim_rig_take(&rig, &one, 1u), 1u);
    ck_assert_uint_eq(rig.out_len, pending - 1u);
    ck_assert_uint_eq(rig.outbox[0].id, second.id);
}
END_TEST

START_TEST(rig_counts_a_full_inbox)
{
    rig_setup(0.2f, TSC_PROFILE_KOBUKI);
    const tsc_can_frame_t f = waypoint(9u, 1.0, 0.0); /* another node's: ignored */
    for (unsigned k = 0; k < TSC_SIM_INBOX_MAX; k++) {
        ck_assert(tsc_sim_rig_deliver(&rig, &f));
    }
    ck_assert(!tsc_sim_rig_deliver(&rig, &f));
    ck_assert_uint_eq(rig.inbox_dropped, 1u);
    tsc_sim_rig_tick(&rig); /* the node (no keys) takes TSC_NODE_RX_MSGS per tick */
    ck_assert_uint_eq(rig.in_len, TSC_SIM_INBOX_MAX - TSC_NODE_RX_MSGS);
}
END_TEST

START_TEST(rig_refuses_bad_configurations)
{
    tsc_node_config_t nc;
    tsc_node_config_default(&nc, 5u);
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, TSC_PROFILE_KOBUKI);
    nc.reg.speed_m_s = 0.8f; /* beyond the Kobuki's turning authority */
    ck_assert_int_eq(tsc_sim_rig_init(&rig, &nc, &pc, 0u), TSC_SIM_ENODE);
    tsc_node_config_default(&nc, 5u);
    pc.substep_s = 0.0;
    ck_assert_int_eq(tsc_sim_rig_init(&rig, &nc, &pc, 0u), TSC_SIM_EPLANT);
}
END_TEST

/* ---- the fleet ------------------------------------------------------------------------ */

#define N_CLIENTS 30u
static double cx[N_CLIENTS], cy[N_CLIENTS], cw[N_CLIENTS];
static const tsc_sim_robot_t ROBOTS[2] = {
    {.node_id = 1u, .x_m = 0.15, .y_m = 0.75, .theta_rad = 0.785398, .speed_m_s = 0.15},
    {.node_id = 2u, .x_m = 0.36, .y_m = 0.05, .theta_rad = 0.785398, .speed_m_s = 0.2}};

static tsc_dispatch_clients_t clients(void)
{
    uint64_t seed = 6u;
    for (size_t j = 0; j < N_CLIENTS; j++) {
        cx[j] = reg_sim_uniform(&seed, 0.0, 3.0);
        cy[j] = reg_sim_uniform(&seed, 0.0, 3.0);
        cw[j] = 1.0;
    }
    return (tsc_dispatch_clients_t){N_CLIENTS, N_CLIENTS, cx, cy, cw};
}

static tsc_sim_config_t kobuki_config(tsc_dispatch_mode_t mode)
{
    tsc_sim_config_t cfg;
    tsc_sim_config_default(&cfg);
    cfg.dispatch.mode = mode;
    tsc_opt_config_default(&cfg.dispatch.opt, mode == TSC_DISPATCH_MODE_PAPER ? TSC_OPT_PAPER : TSC_OPT_GLOBAL);
    return cfg;
}

static tsc_sim_t *make(const tsc_sim_config_t *cfg)
{
    const tsc_dispatch_clients_t c = clients();
    char err[256];
    tsc_sim_t *s = tsc_sim_new(cfg, &c, ROBOTS, 2u, err, sizeof err);
    ck_assert_msg(s != NULL, "%s", err);
    return s;
}

static size_t tapped;
static void count_tap(void *ctx, uint64_t t_us, const tsc_can_frame_t *f, bool from_host)
{
    (void)t_us;
    (void)f;
    (void)from_host;
    (void)ctx;
    tapped++;
}

START_TEST(direct_mode_deploys_stops_and_agrees_with_the_plan)
{
    tsc_sim_config_t cfg = kobuki_config(TSC_DISPATCH_MODE_DIRECT);
    tapped = 0;
    cfg.tap = count_tap;
    tsc_sim_t *s = make(&cfg);
    ck_assert_int_eq(tsc_sim_run(s), 0);
    const tsc_sim_stats_t st = tsc_sim_stats(s);
    ck_assert(st.deployed && st.finished && !st.timed_out);
    ck_assert_int_eq(st.exit_code, TSC_DISPATCH_EXIT_OK);
    ck_assert_double_lt(st.first_wp_s, st.deployed_s);
    ck_assert_double_le(st.end_s, st.deployed_s + cfg.settle_s + 1.5);
    ck_assert_uint_eq(tapped, st.host_frames + st.robot_frames);
    ck_assert_uint_eq(st.inbox_dropped + st.outbox_dropped + st.host_out_dropped, 0u);
    ck_assert_uint_ge(st.jobs, 1u);
    /* The true final positions are the dispatcher's last targets, to within its tolerance
     * and the arrival radius; H there matches its plan. */
    const tsc_dispatch_t *d = tsc_sim_dispatcher(s);
    double px[2], py[2];
    size_t count[2];
    const double H = tsc_sim_final(s, px, py, NULL, count);
    for (size_t i = 0; i < 2; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[ROBOTS[i].node_id];
        ck_assert(r->have_target);
        ck_assert_double_le(hypot(px[i] - r->target_x_m, py[i] - r->target_y_m),
                            cfg.dispatch.arrival_radius_m + cfg.dispatch.tolerance_m);
    }
    ck_assert_uint_eq(count[0] + count[1], N_CLIENTS);
    ck_assert_double_le(fabs(H - d->H_planned_s), 0.02 * d->H_planned_s);
    /* Samples: increasing time, the first at the start poses, the last at the end. */
    const size_t k = tsc_sim_samples(s);
    ck_assert_uint_gt(k, 10u);
    for (size_t j = 1; j < k; j++) {
        ck_assert_double_gt(tsc_sim_sample(s, j).t_s, tsc_sim_sample(s, j - 1).t_s);
    }
    const tsc_opt_clients_t oc = {N_CLIENTS, cx, cy, NULL};
    const double sx[2] = {ROBOTS[0].x_m, ROBOTS[1].x_m}, sy[2] = {ROBOTS[0].y_m, ROBOTS[1].y_m};
    const double sp[2] = {ROBOTS[0].speed_m_s, ROBOTS[1].speed_m_s};
    const tsc_opt_robots_t orb = {2u, sx, sy, sp};
    ck_assert_double_eq_tol(tsc_sim_sample(s, 0).H_s, tsc_opt_cost(&oc, &orb, sx, sy, NULL, NULL), 1e-9);
    ck_assert_double_eq(tsc_sim_sample(s, k - 1).H_s, H);
    ck_assert_double_eq(tsc_sim_sample(s, k - 1).t_s, st.end_s);
    ck_assert_uint_gt(tsc_sim_rows(s), 0u);
    tsc_sim_free(s);
}
END_TEST

START_TEST(runs_are_deterministic)
{
    tsc_sim_config_t cfg = kobuki_config(TSC_DISPATCH_MODE_DIRECT);
    cfg.wheel_noise_frac = 0.02;
    cfg.slip_max = 0.01;
    cfg.plant_seed = 7u;
    tsc_sim_t *a = make(&cfg);
    tsc_sim_t *b = make(&cfg);
    ck_assert_int_eq(tsc_sim_run(a), tsc_sim_run(b));
    ck_assert_uint_eq(tsc_sim_samples(a), tsc_sim_samples(b));
    for (size_t k = 0; k < tsc_sim_samples(a); k++) {
        ck_assert(tsc_sim_sample(a, k).H_s == tsc_sim_sample(b, k).H_s);
        const tsc_plant_pose_t pa = tsc_sim_sample_pose(a, k, 1), pb = tsc_sim_sample_pose(b, k, 1);
        ck_assert(pa.x_m == pb.x_m && pa.y_m == pb.y_m && pa.theta_rad == pb.theta_rad);
    }
    ck_assert_uint_eq(tsc_sim_stats(a).robot_frames, tsc_sim_stats(b).robot_frames);
    tsc_sim_free(a);
    tsc_sim_free(b);
}
END_TEST

START_TEST(paper_mode_deploys_through_iterations)
{
    tsc_sim_config_t cfg = kobuki_config(TSC_DISPATCH_MODE_PAPER);
    cfg.stop = false;
    tsc_sim_t *s = make(&cfg);
    ck_assert_int_eq(tsc_sim_run(s), 0);
    const tsc_sim_stats_t st = tsc_sim_stats(s);
    ck_assert(st.deployed && !st.finished);
    ck_assert_uint_ge(st.jobs, 2u); /* a plan and at least one step */
    const tsc_dispatch_t *d = tsc_sim_dispatcher(s);
    size_t iterations = 0;
    for (size_t k = 0; k < d->n_events; k++) {
        iterations += d->events[k].type == TSC_DISPATCH_EV_ITERATION;
    }
    ck_assert_uint_ge(iterations, 1u);
    ck_assert_double_lt(tsc_sim_sample(s, tsc_sim_samples(s) - 1).H_s, tsc_sim_sample(s, 0).H_s);
    ck_assert_double_le(st.end_s, st.deployed_s + cfg.settle_s + 0.011);
    tsc_sim_free(s);
}
END_TEST

START_TEST(planning_latency_delays_the_first_waypoint)
{
    tsc_sim_config_t cfg = kobuki_config(TSC_DISPATCH_MODE_DIRECT);
    tsc_sim_t *s = make(&cfg);
    (void)tsc_sim_run(s);
    const double t0 = tsc_sim_stats(s).first_wp_s;
    tsc_sim_free(s);
    cfg.plan_latency_s = 2.0;
    s = make(&cfg);
    ck_assert_int_eq(tsc_sim_run(s), 0);
    ck_assert_double_eq_tol(tsc_sim_stats(s).first_wp_s, t0 + 2.0, 0.011);
    tsc_sim_free(s);
}
END_TEST

/* ---- paper mode does not depend on scheduling ------------------------------------------ */

#define FIG4_CLIENTS_MAX 400u
static double f4x[FIG4_CLIENTS_MAX], f4y[FIG4_CLIENTS_MAX], f4w[FIG4_CLIENTS_MAX];

/* The Fig. 4 scenario of make demo: 200 clients, four unicycles at 0.5 to 0.8 m/s. */
static size_t fig4(tsc_sim_robot_t robots[4])
{
    FILE *f = fopen("tests/demo/scenarios/fig4-clients.csv", "r");
    ck_assert_ptr_nonnull(f);
    size_t n = 0;
    ck_assert_int_eq(fscanf(f, "x,y "), 0);
    while (n < FIG4_CLIENTS_MAX && fscanf(f, "%lf,%lf ", &f4x[n], &f4y[n]) == 2) {
        f4w[n++] = 1.0;
    }
    fclose(f);
    f = fopen("tests/demo/scenarios/fig4-robots.csv", "r");
    ck_assert_ptr_nonnull(f);
    memset(robots, 0, 4u * sizeof robots[0]); /* every field not read here at its default */
    ck_assert_int_eq(fscanf(f, "id,x,y,theta,speed "), 0);
    for (size_t i = 0; i < 4; i++) {
        unsigned id;
        ck_assert_int_eq(fscanf(f, "%u,%lf,%lf,%lf,%lf ", &id, &robots[i].x_m, &robots[i].y_m, &robots[i].theta_rad,
                                &robots[i].speed_m_s), 5);
        robots[i].node_id = (uint8_t)id;
        robots[i].radius_m = 0.0;
    }
    fclose(f);
    return n;
}

/* tsc-plan --method paper from the start poses. */
static double paper_offline(size_t n, const tsc_sim_robot_t robots[4])
{
    tsc_opt_config_t oc;
    tsc_opt_config_default(&oc, TSC_OPT_PAPER);
    double sx[4], sy[4], sp[4], fx[4], fy[4];
    size_t count[4];
    static uint32_t assign[FIG4_CLIENTS_MAX];
    for (size_t i = 0; i < 4; i++) {
        sx[i] = robots[i].x_m;
        sy[i] = robots[i].y_m;
        sp[i] = robots[i].speed_m_s;
    }
    const tsc_opt_clients_t c = {n, f4x, f4y, f4w};
    const tsc_opt_robots_t r = {4u, sx, sy, sp};
    const size_t work_size = tsc_opt_work_size(&oc, n, 4u);
    void *work = malloc(work_size);
    ck_assert_ptr_nonnull(work);
    tsc_opt_result_t res = {fx, fy, NULL, NULL, NULL, assign, count, 0u, 0u, 0.0, 0.0, 0.0, false};
    ck_assert_int_eq(tsc_opt_solve(&oc, &c, &r, work, work_size, &res), TSC_OPT_OK);
    free(work);
    ck_assert(res.converged);
    return res.H_s;
}

/* Where the paper's iteration ends must not depend on how the host schedules the robots and
 * the planner: a run without delays and runs whose robots pause (up to 0.6 s, twice a second:
 * their clocks fall a third behind the host's, as tsc-robot-sil's do on a loaded machine)
 * and whose plans take up to 2 s more plan the same final iterate, within 1 % of tsc-plan
 * --method paper from the same starts, and the fleet ends there. */
START_TEST(paper_mode_ends_where_tsc_plan_does_whatever_the_scheduling)
{
    tsc_sim_robot_t robots[4];
    const size_t n = fig4(robots);
    ck_assert_uint_eq(n, 200u);
    const double H_paper = paper_offline(n, robots);
    double H_first = 0.0;
    uint32_t jobs_first = 0u;
    for (uint32_t seed = 0; seed <= 4u; seed++) {
        tsc_sim_config_t cfg;
        tsc_sim_config_default(&cfg);
        cfg.dispatch.mode = TSC_DISPATCH_MODE_PAPER;
        tsc_opt_config_default(&cfg.dispatch.opt, TSC_OPT_PAPER);
        cfg.profile = TSC_PROFILE_UNICYCLE;
        cfg.dispatch.profile = (int)TSC_WIRE_PROFILE_UNICYCLE;
        cfg.stop = false;
        if (seed > 0u) {
            cfg.stall_max_s = 0.6;
            cfg.stall_rate_hz = 2.0;
            cfg.plan_jitter_s = 2.0;
            cfg.delay_seed = seed;
        }
        const tsc_dispatch_clients_t c = {n, n, f4x, f4y, f4w};
        char err[256];
        tsc_sim_t *s = tsc_sim_new(&cfg, &c, robots, 4u, err, sizeof err);
        ck_assert_msg(s != NULL, "%s", err);
        ck_assert_int_eq(tsc_sim_run(s), 0);
        const tsc_sim_stats_t st = tsc_sim_stats(s);
        const tsc_dispatch_t *d = tsc_sim_dispatcher(s);
        ck_assert(st.deployed);
        ck_assert_uint_eq(d->epochs, 1u); /* no robot lost on the way: one epoch, iterated */
        if (seed == 0u) {
            H_first = d->H_planned_s;
            jobs_first = st.jobs;
            ck_assert_uint_eq(st.stalls, 0u);
        } else {
            ck_assert_double_gt(st.stalled_s, 0.3 * 4.0 * st.end_s); /* a third of every robot's time */
            ck_assert(d->H_planned_s == H_first);          /* the same plan, to the bit */
            ck_assert_uint_eq(st.jobs, jobs_first);
        }
        ck_assert_msg(fabs(d->H_planned_s - H_paper) <= 0.01 * H_paper, "seed %u: planned H %.3f, tsc-plan %.3f",
                      seed, d->H_planned_s, H_paper);
        double px[4], py[4];
        const double H_true = tsc_sim_final(s, px, py, NULL, NULL);
        ck_assert_msg(fabs(H_true - H_paper) <= 0.01 * H_paper, "seed %u: true H %.3f, tsc-plan %.3f", seed, H_true,
                      H_paper);
        tsc_sim_free(s);
    }
}
END_TEST

/* The number after `key` in text (a log line or the summary), NAN if absent. */
static double number_after(const char *text, const char *key)
{
    const char *at = strstr(text, key);
    return at != NULL ? strtod(at + strlen(key), NULL) : (double)NAN;
}

/* One definition of the mean arrival time, H / total client weight, with unequal weights:
 * the dispatcher's "plan" and "deployed" lines, summary.json and tsc-plan's figure agree,
 * and differ from H / the number of clients. */
START_TEST(mean_arrival_is_weighted_everywhere)
{
    tsc_dispatch_clients_t c = clients();
    double total = 0.0;
    for (size_t j = 0; j < N_CLIENTS; j++) {
        cw[j] = j % 3u == 0u ? 4.0 : 0.5; /* weights 0.5 and 4, summing to 50 */
        total += cw[j];
    }
    ck_assert_double_eq(total, 50.0);
    tsc_sim_config_t cfg = kobuki_config(TSC_DISPATCH_MODE_DIRECT);
    char err[256];
    tsc_sim_t *s = tsc_sim_new(&cfg, &c, ROBOTS, 2u, err, sizeof err);
    ck_assert_msg(s != NULL, "%s", err);
    ck_assert_int_eq(tsc_sim_run(s), 0);
    const tsc_dispatch_t *d = tsc_sim_dispatcher(s);
    double plan_mean = NAN, deployed_mean = NAN, deployed_H = NAN;
    for (size_t k = 0; k < d->n_events; k++) {
        if (d->events[k].type == TSC_DISPATCH_EV_PLAN) {
            plan_mean = number_after(d->events[k].detail, "planned (mean arrival ");
        } else if (d->events[k].type == TSC_DISPATCH_EV_DEPLOYED) {
            deployed_mean = number_after(d->events[k].detail, "mean arrival ");
            deployed_H = number_after(d->events[k].detail, ": H ");
        }
    }
    ck_assert_double_eq_tol(plan_mean, d->H_planned_s / total, 6e-4);
    ck_assert_double_eq_tol(deployed_mean, deployed_H / total, 6e-4);
    ck_assert_double_gt(fabs(d->H_planned_s / N_CLIENTS - d->H_planned_s / total), 0.1 * d->H_planned_s / total);
    /* summary.json */
    char *json = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&json, &len);
    ck_assert_ptr_nonnull(f);
    const tsc_dispatch_log_meta_t meta = {"weighted", "sim", 1.0, 0u, NULL, -1};
    ck_assert_int_eq(tsc_dispatch_log_summary(f, d, &meta), 0);
    fclose(f);
    const double H_final = number_after(json, "\"H_final_s\": ");
    ck_assert_double_eq_tol(number_after(json, "\"mean_arrival_s\": "), H_final / total, 1e-9);
    free(json);
    /* tsc-plan's figure at the same positions (tsc_opt: H / weight_total) */
    double px[2], py[2];
    const double H_true = tsc_sim_final(s, px, py, NULL, NULL);
    ck_assert_double_eq_tol(tsc_dispatch_mean_arrival_s(&d->clients, H_true), H_true / total, 1e-12);
    tsc_sim_free(s);
    for (size_t j = 0; j < N_CLIENTS; j++) {
        cw[j] = 1.0;
    }
}
END_TEST

START_TEST(gives_up_at_max_time)
{
    tsc_sim_config_t cfg = kobuki_config(TSC_DISPATCH_MODE_DIRECT);
    cfg.max_time_s = 1.0;
    tsc_sim_t *s = make(&cfg);
    ck_assert_int_eq(tsc_sim_run(s), 1);
    const tsc_sim_stats_t st = tsc_sim_stats(s);
    ck_assert(st.timed_out && !st.deployed);
    ck_assert_double_le(st.end_s, 1.0);
    tsc_sim_free(s);
}
END_TEST

START_TEST(refusals_say_why)
{
    tsc_sim_config_t cfg = kobuki_config(TSC_DISPATCH_MODE_DIRECT);
    const tsc_dispatch_clients_t c = clients();
    char err[256];
    tsc_sim_robot_t r[2] = {ROBOTS[0], ROBOTS[1]};
    r[1].node_id = r[0].node_id;
    ck_assert_ptr_null(tsc_sim_new(&cfg, &c, r, 2u, err, sizeof err));
    ck_assert_str_eq(err, "node ids must be distinct");
    ck_assert_ptr_null(tsc_sim_new(&cfg, &c, r, 0u, err, sizeof err));
    ck_assert_str_eq(err, "the robot count must be 1..127");
    r[1] = ROBOTS[1];
    r[1].speed_m_s = 0.8;
    ck_assert_ptr_null(tsc_sim_new(&cfg, &c, r, 2u, err, sizeof err));
    ck_assert_ptr_nonnull(strstr(err, "robot 2: the node refuses"));
    cfg.dispatch.mode = TSC_DISPATCH_MODE_PAPER; /* global in paper mode: the dispatcher refuses */
    ck_assert_ptr_null(tsc_sim_new(&cfg, &c, ROBOTS, 2u, err, sizeof err));
    ck_assert_ptr_nonnull(strstr(err, "paper mode"));
    cfg = kobuki_config(TSC_DISPATCH_MODE_DIRECT);
    cfg.sample_period_s = 0.0;
    ck_assert_ptr_null(tsc_sim_new(&cfg, &c, ROBOTS, 2u, err, sizeof err));
}
END_TEST

static Suite *sim_suite(void)
{
    Suite *s = suite_create("sim");
    TCase *tr = tcase_create("rig");
    tcase_add_test(tr, rig_drives_to_a_waypoint_and_reports);
    tcase_add_test(tr, rig_take_is_partial_and_ordered);
    tcase_add_test(tr, rig_counts_a_full_inbox);
    tcase_add_test(tr, rig_refuses_bad_configurations);
    suite_add_tcase(s, tr);
    TCase *tf = tcase_create("fleet");
    tcase_set_timeout(tf, 60);
    tcase_add_test(tf, direct_mode_deploys_stops_and_agrees_with_the_plan);
    tcase_add_test(tf, runs_are_deterministic);
    tcase_add_test(tf, paper_mode_deploys_through_iterations);
    tcase_add_test(tf, paper_mode_ends_where_tsc_plan_does_whatever_the_scheduling);
    tcase_add_test(tf, mean_arrival_is_weighted_everywhere);
    tcase_add_test(tf, planning_latency_delays_the_first_waypoint);
    tcase_add_test(tf, gives_up_at_max_time);
    tcase_add_test(tf, refusals_say_why);
    suite_add_tcase(s, tf);
    return s;
}

int main(void)
{
    return tsc_check_run(sim_suite());
}
