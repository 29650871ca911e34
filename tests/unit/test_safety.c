/* firmware/core/tsc_safety (the peer-avoidance filter) and tsc_peers (the neighbour table). */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/tsc_peers.h"
#include "core/tsc_safety.h"
#include "tsc_proto.h"
#include "tsc_check.h"

#define L TSC_SAFETY_DEFAULT_LOOKAHEAD_M
#define FRESH_US 300000u
#define NOW_US 1000000u

static tsc_safety_params_t params(uint8_t node_id)
{
    tsc_safety_params_t p = {.enabled = true, .node_id = node_id, .radius_m = TSC_SAFETY_DEFAULT_RADIUS_M,
                             .margin_m = TSC_SAFETY_DEFAULT_MARGIN_M, .min_separation_m = 0.0f, .lookahead_m = L,
                             .gamma_1_s = 1.25f, .omega_max_rad_s = 3.14159f};
    return p;
}

/* A robot at the origin heading +x, driving (v, omega) now and asking for (v_nom, w_nom). */
static tsc_safety_in_t robot(float v, float omega, float v_nom, float w_nom)
{
    tsc_safety_in_t in = {.now_us = NOW_US, .fresh_us = FRESH_US, .pose = {0.0f, 0.0f, 0.0f}, .cos_theta = 1.0f,
                          .sin_theta = 0.0f, .v_m_s = v, .omega_rad_s = omega, .v_nom_m_s = v_nom,
                          .omega_nom_rad_s = w_nom};
    return in;
}

/* A peer whose centre is at (x, y) heading theta, moving at (vx, vy), measured age_us ago. */
static tsc_safety_peer_t peer(uint8_t node, float x, float y, float theta, float vx, float vy, uint32_t age_us)
{
    tsc_safety_peer_t q = {.x_m = x + L * cosf(theta), .y_m = y + L * sinf(theta), .vx_m_s = vx, .vy_m_s = vy,
                           .t_us = NOW_US - age_us, .radius_m = TSC_SAFETY_DEFAULT_RADIUS_M, .speed_m_s = 0.2f,
                           .silent_reach_m = 0.36f, .moving = vx * vx + vy * vy > 1e-4f, .node = node};
    return q;
}

static tsc_safety_out_t filter(const tsc_safety_params_t *p, const tsc_safety_in_t *in, const tsc_safety_peer_t *q,
                               size_t n)
{
    tsc_safety_out_t out;
    ck_assert_int_eq(tsc_safety_filter(p, in, q, n, &out), TSC_SAFETY_OK);
    /* never faster than asked; backing off (giving way, or inside the separation) at up to
     * half the speed asked */
    ck_assert(out.v_m_s >= -0.5f * in->v_nom_m_s - 1e-6f && out.v_m_s <= in->v_nom_m_s + 1e-6f);
    ck_assert(fabsf(out.omega_rad_s) <= p->omega_max_rad_s + 1e-4f);
    return out;
}

START_TEST(parameters_are_checked)
{
    tsc_safety_params_t p = params(1u);
    ck_assert_int_eq(tsc_safety_validate(&p), TSC_SAFETY_OK);
    const float bad_radius[] = {0.0f, 0.049f, 2.6f, NAN};
    for (size_t i = 0; i < sizeof bad_radius / sizeof bad_radius[0]; i++) {
        p = params(1u);
        p.radius_m = bad_radius[i];
        ck_assert_int_eq(tsc_safety_validate(&p), TSC_SAFETY_EINVAL);
    }
    p = params(1u);
    p.margin_m = -0.01f;
    ck_assert_int_eq(tsc_safety_validate(&p), TSC_SAFETY_EINVAL);
    p = params(1u);
    p.min_separation_m = 10.5f;
    ck_assert_int_eq(tsc_safety_validate(&p), TSC_SAFETY_EINVAL);
    p = params(1u);
    p.gamma_1_s = 0.0f;
    ck_assert_int_eq(tsc_safety_validate(&p), TSC_SAFETY_EINVAL);
    p = params(1u);
    ck_assert_float_eq_tol(tsc_safety_separation_m(&p, 0.2f), 0.177f + 0.2f + 0.05f, 1e-6f);
    p.min_separation_m = 0.8f;
    ck_assert_float_eq_tol(tsc_safety_separation_m(&p, 0.2f), 0.8f, 1e-6f);
}
END_TEST

START_TEST(bad_input_stops)
{
    tsc_safety_params_t p = params(1u);
    tsc_safety_out_t out;
    tsc_safety_in_t in = robot(0.2f, 0.0f, -0.1f, 0.0f);
    ck_assert_int_eq(tsc_safety_filter(&p, &in, NULL, 0u, &out), TSC_SAFETY_EINVAL);
    ck_assert(out.v_m_s == 0.0f && out.omega_rad_s == 0.0f && out.active);
    in = robot(NAN, 0.0f, 0.2f, 0.0f);
    ck_assert_int_eq(tsc_safety_filter(&p, &in, NULL, 0u, &out), TSC_SAFETY_EINVAL);
    ck_assert(out.v_m_s == 0.0f && out.omega_rad_s == 0.0f);
}
END_TEST

START_TEST(clear_way_passes_the_command_unchanged)
{
    tsc_safety_params_t p = params(1u);
    tsc_safety_in_t in = robot(0.2f, 0.3f, 0.2f, 0.3f);
    tsc_safety_peer_t far[2] = {peer(2u, 5.0f, 0.0f, 3.14159f, -0.2f, 0.0f, 50000u),
                                peer(3u, 0.0f, -0.8f, 0.0f, 0.2f, 0.0f, 50000u)}; /* abreast, parallel */
    tsc_safety_out_t out = filter(&p, &in, far, 2u);
    ck_assert(!out.active);
    ck_assert(out.v_m_s == 0.2f && out.omega_rad_s == 0.3f);
    ck_assert_uint_eq(out.nearest_node, 3u);
    /* disabled: the same, even nose to nose */
    p.enabled = false;
    tsc_safety_peer_t close = peer(2u, 0.3f, 0.0f, 3.14159f, 0.0f, 0.0f, 0u);
    out = filter(&p, &in, &close, 1u);
    ck_assert(!out.active && out.v_m_s == 0.2f);
}
END_TEST

/* For a peer that does not share (stale), the output keeps D . y >= -gamma h / 2 exactly,
 * also inside the separation (h < 0: moving apart) where the box allows it, and never closes
 * in where it does not: checked here from the geometry, for random placements and commands. */
START_TEST(stale_peers_get_the_whole_barrier)
{
    tsc_safety_params_t p = params(1u);
    srand(7u);
    int inside = 0;
    for (int trial = 0; trial < 2000; trial++) {
        float a = 6.2832f * (float)rand() / (float)RAND_MAX, r = 0.45f + 1.0f * (float)rand() / (float)RAND_MAX;
        float v = 0.2f * (float)rand() / (float)RAND_MAX, w = -2.0f + 4.0f * (float)rand() / (float)RAND_MAX;
        tsc_safety_peer_t q = peer(2u, r * cosf(a), r * sinf(a), a, 0.0f, 0.0f, FRESH_US + 100000u);
        q.speed_m_s = 0.0f; /* a silent peer that cannot move: no growth beyond the fresh part */
        tsc_safety_in_t in = robot(v, w, v, w);
        tsc_safety_out_t out = filter(&p, &in, &q, 1u);
        const float ahead = FRESH_US * 1e-6f;
        const float sep = 2.0f * TSC_SAFETY_DEFAULT_RADIUS_M + TSC_SAFETY_DEFAULT_MARGIN_M + 2.0f * L +
                          0.5f * TSC_SAFETY_ACCEL_MAX_M_S2 * ahead * ahead;
        const float dx = L - q.x_m, dy = -q.y_m; /* own look-ahead point minus the peer's */
        const float h = dx * dx + dy * dy - sep * sep;
        const float dot = dx * out.v_m_s + dy * L * out.omega_rad_s; /* heading +x: body = world */
        const float most = fmaxf(dx * v, -dx * 0.5f * v) + fabsf(dy) * L * p.omega_max_rad_s; /* over the box */
        const float bound = fminf(-0.5f * p.gamma_1_s * h, most >= -0.5f * p.gamma_1_s * h ? INFINITY : 0.0f);
        ck_assert_msg(dot >= bound - 1e-4f, "trial %d: D.y %.5f, h %.5f", trial, (double)dot, (double)h);
        inside += h < 0.0f;
    }
    ck_assert_int_gt(inside, 100); /* both sides of the barrier were tried */
}
END_TEST

START_TEST(standing_still_is_always_allowed)
{
    /* Surrounded on every side, nose to nose: the filter stops rather than fails. */
    tsc_safety_params_t p = params(1u);
    tsc_safety_peer_t ring[TSC_SAFETY_PEERS_MAX];
    for (unsigned k = 0; k < TSC_SAFETY_PEERS_MAX; k++) {
        float a = 0.3927f * (float)k;
        ring[k] = peer((uint8_t)(k + 2u), 0.42f * cosf(a), 0.42f * sinf(a), a + 3.14159f, -0.1f * cosf(a),
                       -0.1f * sinf(a), 20000u);
    }
    tsc_safety_in_t in = robot(0.2f, 0.0f, 0.2f, 1.0f);
    tsc_safety_out_t out = filter(&p, &in, ring, TSC_SAFETY_PEERS_MAX);
    ck_assert(out.active);
    ck_assert_float_eq_tol(out.v_m_s, 0.0f, 1e-3f);
    ck_assert(out.nearest_h_m < 0.0f);
}
END_TEST

START_TEST(head_on_turns_right_and_slows)
{
    tsc_safety_params_t p = params(1u);
    tsc_safety_in_t in = robot(0.2f, 0.0f, 0.2f, 0.0f);
    /* a peer 0.7 m dead ahead coming at us: both keep to the right */
    tsc_safety_peer_t q = peer(2u, 0.7f, 0.0f, 3.14159f, -0.2f, 0.0f, 20000u);
    tsc_safety_out_t out = filter(&p, &in, &q, 1u);
    ck_assert(out.active);
    ck_assert(out.v_m_s < 0.2f);
    ck_assert(out.omega_rad_s < -0.1f);
}
END_TEST

START_TEST(crossing_peer_is_passed_behind)
{
    tsc_safety_params_t p = params(2u); /* the peer (1) has priority: we also slow down */
    tsc_safety_in_t in = robot(0.2f, 0.0f, 0.2f, 0.0f);
    /* ahead and a little left, crossing to our right: go left of it, behind it */
    tsc_safety_peer_t q = peer(1u, 0.62f, 0.15f, -1.5708f, 0.0f, -0.25f, 20000u);
    tsc_safety_out_t out = filter(&p, &in, &q, 1u);
    ck_assert(out.active);
    ck_assert(out.omega_rad_s > 0.0f);
    ck_assert(out.v_m_s < 0.2f);
}
END_TEST

/* Abreast, each wishing to turn into the other: the one with the higher node id yields (slows
 * down), the other does not. */
START_TEST(abreast_the_higher_id_yields)
{
    tsc_safety_in_t left_wants_right = robot(0.2f, 0.0f, 0.2f, -2.0f);
    tsc_safety_peer_t on_right_lower = peer(1u, 0.0f, -0.47f, 0.0f, 0.2f, 0.0f, 20000u);
    tsc_safety_peer_t on_right_higher = peer(9u, 0.0f, -0.47f, 0.0f, 0.2f, 0.0f, 20000u);
    tsc_safety_params_t p = params(5u);
    tsc_safety_out_t yields = filter(&p, &left_wants_right, &on_right_lower, 1u);
    tsc_safety_out_t keeps = filter(&p, &left_wants_right, &on_right_higher, 1u);
    ck_assert(yields.active && keeps.active);
    ck_assert(yields.v_m_s < 0.5f * keeps.v_m_s);
    ck_assert(yields.omega_rad_s > -1.0f && keeps.omega_rad_s > -1.0f); /* neither turns in */
}
END_TEST

/* Stuck: a standing peer ahead-left, another on the left, the target to the right behind
 * them: the projection stands still, the escape slides along the nearer one's boundary. */
START_TEST(stuck_slides_along_a_boundary)
{
    tsc_safety_params_t p = params(1u);
    tsc_safety_peer_t q[2] = {peer(2u, 0.43f, 0.12f, 0.0f, 0.0f, 0.0f, 20000u),
                              peer(3u, -0.05f, 0.5f, 0.0f, 0.0f, 0.0f, 20000u)};
    tsc_safety_in_t in = robot(0.0f, 0.0f, 0.2f, 0.0f);
    tsc_safety_out_t out = filter(&p, &in, q, 2u);
    ck_assert(out.active);
    ck_assert(out.v_m_s > 0.02f || fabsf(out.omega_rad_s) > 0.4f); /* moves, does not freeze */
}
END_TEST

/* In a corridor of two parked robots, nose to nose with a peer that has priority and is on
 * its way: stuck (turning is blocked too), so back off, straight away from it. Not for a
 * peer without priority, nor for one parked at its target. */
START_TEST(stuck_gives_way_to_priority)
{
    tsc_safety_peer_t q[3] = {peer(1u, 0.62f, 0.0f, 3.14159f, 0.0f, 0.0f, 20000u), /* just outside */
                              peer(5u, 0.2f, 0.5f, 0.0f, 0.0f, 0.0f, 20000u),
                              peer(6u, 0.2f, -0.5f, 0.0f, 0.0f, 0.0f, 20000u)};
    q[0].en_route = true;
    tsc_safety_in_t in = robot(0.0f, 0.0f, 0.2f, 0.0f);
    tsc_safety_params_t p = params(2u);
    tsc_safety_out_t out = filter(&p, &in, q, 3u);
    ck_assert(out.giving_way);
    ck_assert_float_lt(out.v_m_s, -0.05f);
    ck_assert_float_lt(fabsf(out.omega_rad_s), 0.05f);
    q[0].node = 4u; /* we have priority */
    out = filter(&p, &in, q, 3u);
    ck_assert(!out.giving_way && out.v_m_s >= 0.0f);
    q[0].node = 1u;
    q[0].en_route = false; /* parked: backing off would not let it pass */
    out = filter(&p, &in, q, 3u);
    ck_assert(!out.giving_way && out.v_m_s >= 0.0f);
}
END_TEST

/* Inside the separation (after a disturbance), with a fresh peer abreast: move apart, our
 * half of it, instead of holding the distance. */
START_TEST(inside_the_separation_moves_apart)
{
    tsc_safety_params_t p = params(1u);
    tsc_safety_peer_t q = peer(2u, 0.0f, 0.42f, 0.0f, 0.2f, 0.0f, 20000u); /* 0.42 < 0.504 + growth */
    tsc_safety_in_t in = robot(0.2f, 0.0f, 0.2f, 0.0f);
    tsc_safety_out_t out = filter(&p, &in, &q, 1u);
    ck_assert(out.active);
    ck_assert_float_lt(out.nearest_h_m, 0.0f);
    ck_assert_float_lt(out.omega_rad_s, -0.05f); /* turns away, to the right */
}
END_TEST

/* ---- the neighbour table -------------------------------------------------------------- */

static const tsc_peers_timing_t timing = {100u, 1000u, 60000u, L};

static void heard(tsc_peers_t *t, uint8_t node, uint64_t now_us, float x, float y, float theta, uint8_t counter)
{
    tsc_peers_pose_t pose = {x, y, theta, counter};
    tsc_peers_on_pose(t, node, now_us, &pose, &timing, 0.0f, 0.0f);
}

START_TEST(table_keeps_the_nearest)
{
    static tsc_peers_t t;
    tsc_peers_init(&t);
    for (uint8_t k = 0; k < TSC_PEERS_MAX; k++) {
        heard(&t, (uint8_t)(k + 2u), 0u, 1.0f + (float)k, 0.0f, 0.0f, 0u);
    }
    ck_assert_uint_eq(t.count, TSC_PEERS_MAX);
    heard(&t, 40u, 0u, 50.0f, 0.0f, 0.0f, 0u); /* farther than all: turned away */
    ck_assert_uint_eq(t.turned_away, 1u);
    heard(&t, 41u, 0u, 0.5f, 0.0f, 0.0f, 0u); /* nearer: replaces the farthest (node 17 at 16 m) */
    ck_assert_uint_eq(t.count, TSC_PEERS_MAX);
    bool has41 = false, has17 = false;
    for (size_t i = 0; i < t.count; i++) {
        has41 = has41 || t.view[i].node == 41u;
        has17 = has17 || t.view[i].node == 17u;
    }
    ck_assert(has41 && !has17);
    tsc_peers_forget(&t, 41u);
    ck_assert_uint_eq(t.count, TSC_PEERS_MAX - 1u);
    tsc_peers_expire(&t, 60000001u, &timing);
    ck_assert_uint_eq(t.count, 0u);
}
END_TEST

START_TEST(table_velocity_from_the_sender_counter)
{
    static tsc_peers_t t;
    tsc_peers_init(&t);
    heard(&t, 2u, 0u, 1.0f, 0.0f, 0.0f, 10u);
    ck_assert(!t.view[0].moving);
    heard(&t, 2u, 130000u, 1.04f, 0.0f, 0.0f, 12u); /* two periods later by its counter: 0.2 m/s */
    ck_assert_float_eq_tol(t.view[0].vx_m_s, 0.2f, 1e-4f);
    ck_assert(t.view[0].moving);
    ck_assert_float_eq_tol(t.view[0].x_m, 1.04f + L, 1e-5f); /* the look-ahead point */
    ck_assert_uint_eq(t.view[0].t_us, 130000u);
    heard(&t, 2u, 900000u, 1.1f, 0.0f, 0.0f, 30u); /* 18 periods: too far apart for a velocity */
    ck_assert_float_eq_tol(t.view[0].vx_m_s, 0.0f, 1e-6f);
    ck_assert(!t.view[0].moving);
    /* footprint and speed from its status and heartbeat; a silent Kobuki may move on through
     * the watchdog timeout, then its braking distance */
    ck_assert(!t.view[0].en_route);
    tsc_peers_on_status(&t, 2u, TSC_WIRE_STATE_TRACKING, 0.25f);
    ck_assert(t.view[0].en_route);
    tsc_peers_on_heartbeat(&t, 2u, TSC_WIRE_STATE_TRACKING, TSC_PROFILE_KOBUKI, 0.2f, &timing);
    ck_assert_float_eq_tol(t.view[0].radius_m, 0.25f, 1e-6f);
    ck_assert_float_eq_tol(t.view[0].silent_reach_m, 0.2f * (1.0f + 0.2f / 0.25f), 1e-5f);
    tsc_peers_on_heartbeat(&t, 2u, TSC_WIRE_STATE_TRACKING, TSC_PROFILE_UNICYCLE, 0.8f, &timing);
    ck_assert_float_eq_tol(t.view[0].silent_reach_m, 0.8f, 1e-5f);
    ck_assert_uint_eq(tsc_peers_fresh_us(&timing), 300000u);
}
END_TEST

/* Duplicated, overtaken and replayed poses (a lossy bridge, two bridges looping frames
 * between buses, anyone without keys) never put a peer back where it was: a pose's age is
 * its counter's, not our receive time. A restarted peer counts from 0 again and is heard once
 * its last pose is stale. */
START_TEST(table_refuses_copies_and_older_poses)
{
    static tsc_peers_t t;
    tsc_peers_init(&t);
    heard(&t, 2u, 0u, 1.0f, 0.0f, 0.0f, 254u);
    heard(&t, 2u, 100000u, 1.02f, 0.0f, 0.0f, 255u);
    heard(&t, 2u, 200000u, 1.04f, 0.0f, 0.0f, 0u); /* the counter wraps: newer */
    ck_assert_float_eq_tol(t.view[0].x_m, 1.04f + L, 1e-5f);
    ck_assert_float_eq_tol(t.view[0].vx_m_s, 0.2f, 1e-4f);
    heard(&t, 2u, 250000u, 1.04f, 0.0f, 0.0f, 0u);  /* a copy of it, late */
    heard(&t, 2u, 260000u, 1.0f, 0.0f, 0.0f, 254u); /* an old one, overtaken */
    ck_assert_uint_eq(t.stale_refused, 2u);
    ck_assert_uint_eq(t.view[0].t_us, 200000u);     /* its age stays that of the newest */
    ck_assert_float_eq_tol(t.view[0].x_m, 1.04f + L, 1e-5f);
    ck_assert_float_eq_tol(t.view[0].vx_m_s, 0.2f, 1e-4f);
    heard(&t, 2u, 300000u, 1.06f, 0.0f, 0.0f, 1u);
    ck_assert_uint_eq(t.view[0].t_us, 300000u);
    /* restarted at (0.5, 0): its counter from 0, refused while pose 1 is fresh, then taken */
    heard(&t, 2u, 350000u, 0.5f, 0.0f, 0.0f, 0u);
    ck_assert_uint_eq(t.stale_refused, 3u);
    heard(&t, 2u, 300000u + tsc_peers_fresh_us(&timing), 0.5f, 0.0f, 0.0f, 0u);
    ck_assert_uint_eq(t.stale_refused, 3u);
    ck_assert_float_eq_tol(t.view[0].x_m, 0.5f + L, 1e-5f);
    ck_assert(!t.view[0].moving); /* no velocity across the restart */
    heard(&t, 2u, 700000u, 0.52f, 0.0f, 0.0f, 1u);
    ck_assert_float_eq_tol(t.view[0].vx_m_s, 0.2f, 1e-4f);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("safety");
    TCase *tc = tcase_create("filter");
    tcase_add_test(tc, parameters_are_checked);
    tcase_add_test(tc, bad_input_stops);
    tcase_add_test(tc, clear_way_passes_the_command_unchanged);
    tcase_add_test(tc, stale_peers_get_the_whole_barrier);
    tcase_add_test(tc, standing_still_is_always_allowed);
    tcase_add_test(tc, head_on_turns_right_and_slows);
    tcase_add_test(tc, crossing_peer_is_passed_behind);
    tcase_add_test(tc, abreast_the_higher_id_yields);
    tcase_add_test(tc, stuck_slides_along_a_boundary);
    tcase_add_test(tc, stuck_gives_way_to_priority);
    tcase_add_test(tc, inside_the_separation_moves_apart);
    suite_add_tcase(s, tc);
    TCase *tt = tcase_create("table");
    tcase_add_test(tt, table_keeps_the_nearest);
    tcase_add_test(tt, table_velocity_from_the_sender_counter);
    tcase_add_test(tt, table_refuses_copies_and_older_poses);
    suite_add_tcase(s, tt);
    return tsc_check_run(s);
}
