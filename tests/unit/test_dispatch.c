/* The dispatcher core without a bus: the command link's stop-and-wait and backoff, the core
 * against scripted robots (heartbeat, discovery, takeover epoch, nacks, lost and back, stop,
 * refused frames, client edits, log formats), and whole deployments against the real robot
 * firmware (node, robot loop, Kobuki driver) on the simulated base, frames passed in memory. */
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dispatch/tsc_dispatch.h"
#include "dispatch/tsc_dispatch_clients.h"
#include "dispatch/tsc_dispatch_link.h"
#include "dispatch/tsc_dispatch_log.h"
#include "dispatch/tsc_dispatch_term.h"
#include "opt/tsc_opt.h"
#include "robot/tsc_robot.h"
#include "sil/tsc_plant.h"
#include "tsc_check.h"

#define MS 1000u
#define S_US 1000000u

/* ---- helpers -------------------------------------------------------------------------- */

static tsc_dispatch_out_t out_g; /* large: static */

static tsc_config_msg_t page(uint8_t p)
{
    tsc_config_msg_t m;
    memset(&m, 0, sizeof m);
    m.page = p;
    m.speed_m_s = 0.5f;
    m.profile = TSC_WIRE_PROFILE_UNICYCLE;
    m.omega_max_rad_s = 3.0f;
    m.loop_rate_hz = 100u;
    m.p = 0.75f;
    m.q = 2.0f;
    m.k_1_s = 2.0f;
    m.eta = 0.5f;
    m.arrival_radius_m = 0.05f;
    m.heartbeat_timeout_ms = 1000u;
    m.pose_period_ms = 100u;
    m.status_period_ms = 200u;
    m.heartbeat_period_ms = 500u;
    m.avoid = true;
    m.margin_m = 0.05f;
    return m;
}

static void all_pages(tsc_config_msg_t p[TSC_DISPATCH_LINK_PAGES])
{
    for (uint8_t i = 0; i < TSC_DISPATCH_LINK_PAGES; i++) {
        p[i] = page(i);
    }
}

static tsc_ack_msg_t cfg_ack(uint8_t pg, uint8_t result, uint8_t bad)
{
    tsc_ack_msg_t a = {.function = TSC_CONFIG_FUNCTION, .page = pg, .result = result, .bad_signal = bad};
    return a;
}

static tsc_waypoint_ack_msg_t wp_ack(uint16_t epoch, uint8_t seq, uint8_t result)
{
    tsc_waypoint_ack_msg_t a = {.plan_epoch = epoch, .seq = seq, .result = result, .queue_depth = 1u,
                                .bad_signal = 0u};
    return a;
}

static void make_clients(tsc_dispatch_clients_t *c, size_t n, double size_m, uint32_t seed)
{
    memset(c, 0, sizeof *c);
    c->x_m = malloc(n * sizeof(double));
    c->y_m = malloc(n * sizeof(double));
    c->w = malloc(n * sizeof(double));
    ck_assert_ptr_nonnull(c->w);
    uint32_t s = seed;
    for (size_t j = 0; j < n; j++) {
        s = s * 1664525u + 1013904223u;
        c->x_m[j] = size_m * (double)(s >> 8) / 16777216.0;
        s = s * 1664525u + 1013904223u;
        c->y_m[j] = size_m * (double)(s >> 8) / 16777216.0;
        c->w[j] = 1.0;
    }
    c->n = n;
    c->cap = n;
}

static bool has_event(const tsc_dispatch_t *d, tsc_dispatch_event_type_t type, uint8_t node, const char *text)
{
    for (size_t k = 0; k < d->n_events; k++) {
        const tsc_dispatch_event_t *e = &d->events[k];
        if (e->type == type && (node == 0u || e->node == node) && (text == NULL || strstr(e->detail, text) != NULL)) {
            return true;
        }
    }
    return false;
}

static size_t count_tx(const tsc_dispatch_out_t *o, uint32_t id)
{
    size_t n = 0;
    for (size_t i = 0; i < o->n_tx; i++) {
        n += o->tx[i].id == id ? 1u : 0u;
    }
    return n;
}

/* ---- the link ------------------------------------------------------------------------- */

START_TEST(test_link_pages_in_order_with_backoff)
{
    tsc_dispatch_link_t l;
    tsc_dispatch_link_init(&l, 3u, 200u, 800u);
    tsc_config_msg_t p[TSC_DISPATCH_LINK_PAGES];
    all_pages(p);
    tsc_dispatch_link_configure(&l, p);
    tsc_dispatch_link_tx_t tx;
    ck_assert(tsc_dispatch_link_poll(&l, 0u, &tx));
    ck_assert_uint_eq(tx.kind, TSC_DISPATCH_LINK_CONFIG);
    ck_assert_uint_eq(tx.page, 0u);
    ck_assert_uint_eq(tx.frame.id, TSC_CONFIG_ID + 3u);
    ck_assert(tx.first);
    /* stop-and-wait: nothing more until the answer or the timeout */
    ck_assert(!tsc_dispatch_link_poll(&l, 199u * MS, &tx));
    ck_assert_uint_eq(tsc_dispatch_link_next_due(&l), 200u * MS);
    /* retransmissions at +200, then +400, then capped at +800 */
    uint64_t t = 200u * MS;
    const uint32_t gaps_ms[] = {400u, 800u, 800u};
    for (int k = 0; k < 3; k++) {
        ck_assert(tsc_dispatch_link_poll(&l, t, &tx));
        ck_assert(!tx.first);
        ck_assert_uint_eq(tx.page, 0u);
        ck_assert(!tsc_dispatch_link_poll(&l, t + gaps_ms[k] * MS - 1u, &tx));
        t += gaps_ms[k] * MS;
    }
    ck_assert_uint_eq(l.retransmissions, 3u);
    /* an answer for another page is ignored; the right one moves on to page 1 at once */
    tsc_ack_msg_t other = cfg_ack(2u, TSC_WIRE_RESULT_OK, 0u);
    ck_assert_int_eq(tsc_dispatch_link_on_ack(&l, t, &other), TSC_DISPATCH_LINK_IGNORED);
    tsc_ack_msg_t ok = cfg_ack(0u, TSC_WIRE_RESULT_OK, 0u);
    ck_assert_int_eq(tsc_dispatch_link_on_ack(&l, t, &ok), TSC_DISPATCH_LINK_ACCEPTED);
    ck_assert(tsc_dispatch_link_poll(&l, t, &tx));
    ck_assert_uint_eq(tx.page, 1u);
    ck_assert_uint_eq(tsc_dispatch_link_next_due(&l), t + 200u * MS); /* backoff reset */
    for (uint8_t pg = 1u; pg < TSC_DISPATCH_LINK_PAGES; pg++) {
        ok = cfg_ack(pg, TSC_WIRE_RESULT_OK, 0u);
        ck_assert_int_eq(tsc_dispatch_link_on_ack(&l, t, &ok), TSC_DISPATCH_LINK_ACCEPTED);
        (void)tsc_dispatch_link_poll(&l, t, &tx);
    }
    ck_assert(!tsc_dispatch_link_configuring(&l));
    ck_assert_uint_eq(tsc_dispatch_link_next_due(&l), UINT64_MAX);
}
END_TEST

START_TEST(test_link_config_nacks)
{
    tsc_dispatch_link_t l;
    tsc_dispatch_link_init(&l, 1u, 100u, 1000u);
    tsc_config_msg_t p[TSC_DISPATCH_LINK_PAGES];
    all_pages(p);
    tsc_dispatch_link_configure(&l, p);
    tsc_dispatch_link_tx_t tx;
    ck_assert(tsc_dispatch_link_poll(&l, 0u, &tx));
    /* BUSY: retried after the backoff, not dropped */
    tsc_ack_msg_t busy = cfg_ack(0u, TSC_WIRE_RESULT_BUSY, 0u);
    ck_assert_int_eq(tsc_dispatch_link_on_ack(&l, 10u * MS, &busy), TSC_DISPATCH_LINK_RETRY);
    ck_assert(!tsc_dispatch_link_poll(&l, 109u * MS, &tx));
    ck_assert(tsc_dispatch_link_poll(&l, 110u * MS, &tx));
    ck_assert_uint_eq(tx.page, 0u);
    /* a real refusal drops the page and keeps the reason */
    tsc_ack_msg_t no = cfg_ack(0u, TSC_WIRE_RESULT_NO_TURN_AUTHORITY, TSC_CONFIG_SIG_SPEED_M_S);
    ck_assert_int_eq(tsc_dispatch_link_on_ack(&l, 120u * MS, &no), TSC_DISPATCH_LINK_REFUSED);
    ck_assert_uint_eq(l.last_result, TSC_WIRE_RESULT_NO_TURN_AUTHORITY);
    ck_assert_uint_eq(l.last_bad_signal, TSC_CONFIG_SIG_SPEED_M_S);
    ck_assert(tsc_dispatch_link_poll(&l, 120u * MS, &tx));
    ck_assert_uint_eq(tx.page, 1u);
    ck_assert_uint_eq(l.nacks, 2u);
}
END_TEST

static void ack_seq(tsc_dispatch_link_t *l, uint64_t t, uint16_t e, uint8_t seq, uint8_t result,
                    tsc_dispatch_link_outcome_t want)
{
    tsc_waypoint_ack_msg_t a = wp_ack(e, seq, result);
    ck_assert_int_eq(tsc_dispatch_link_on_waypoint_ack(l, t, &a), want);
}

START_TEST(test_link_waypoints_rules)
{
    tsc_dispatch_link_t l;
    tsc_dispatch_link_init(&l, 9u, 100u, 1600u);
    ck_assert_int_eq(tsc_dispatch_link_push(&l, false, 1.0, 2.0), TSC_DISPATCH_EFULL); /* no epoch yet */
    tsc_dispatch_link_new_epoch(&l, 7u);
    ck_assert_int_eq(tsc_dispatch_link_push(&l, false, 1.0, 2.0), 0);
    ck_assert_int_eq(tsc_dispatch_link_push(&l, false, 1.5, 2.5), 1);
    ck_assert_int_eq(tsc_dispatch_link_push(&l, true, 2.0, 3.0), 2);
    ck_assert_int_eq(tsc_dispatch_link_push(&l, false, 9.0, 9.0), TSC_DISPATCH_EFULL); /* after the final one */
    tsc_dispatch_link_tx_t tx;
    ck_assert(tsc_dispatch_link_poll(&l, 0u, &tx));
    tsc_waypoint_msg_t m;
    uint8_t node = 0;
    ck_assert_int_eq(tsc_waypoint_unpack(&tx.frame, &m, &node, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(node, 9u);
    ck_assert_uint_eq(m.plan_epoch, 7u);
    ck_assert_uint_eq(m.seq, 0u);
    ck_assert(!m.final);
    ck_assert_double_eq_tol((double)m.x_m, 1.0, 1e-3);
    ack_seq(&l, 1u, 7u, 1u, TSC_WIRE_RESULT_OK, TSC_DISPATCH_LINK_IGNORED); /* not in flight */
    ack_seq(&l, 1u, 6u, 0u, TSC_WIRE_RESULT_OK, TSC_DISPATCH_LINK_IGNORED); /* other epoch */
    ack_seq(&l, 1u, 7u, 0u, TSC_WIRE_RESULT_OK, TSC_DISPATCH_LINK_ACCEPTED);
    ck_assert(tsc_dispatch_link_poll(&l, 1u, &tx));
    ck_assert_uint_eq(tx.seq, 1u);
    /* a gap at the robot (it missed seq 0): rewind and resend from 0 */
    ack_seq(&l, 2u, 7u, 1u, TSC_WIRE_RESULT_OUT_OF_ORDER, TSC_DISPATCH_LINK_REWOUND);
    ck_assert(tsc_dispatch_link_poll(&l, 2u, &tx));
    ck_assert_uint_eq(tx.seq, 0u);
    ck_assert(!tx.first); /* seq 0 was sent before: not a new waypoint for the record */
    ack_seq(&l, 3u, 7u, 0u, TSC_WIRE_RESULT_DUPLICATE, TSC_DISPATCH_LINK_ACCEPTED);
    ck_assert(tsc_dispatch_link_poll(&l, 3u, &tx));
    ack_seq(&l, 4u, 7u, 1u, TSC_WIRE_RESULT_QUEUE_FULL, TSC_DISPATCH_LINK_RETRY);
    ck_assert(!tsc_dispatch_link_poll(&l, 4u + 100u * MS - 1u, &tx));
    ck_assert(tsc_dispatch_link_poll(&l, 4u + 100u * MS, &tx));
    ck_assert_uint_eq(tx.seq, 1u);
    ack_seq(&l, 5u, 7u, 1u, TSC_WIRE_RESULT_OK, TSC_DISPATCH_LINK_ACCEPTED);
    ck_assert(tsc_dispatch_link_poll(&l, 5u, &tx));
    ck_assert(tx.first);
    ck_assert_uint_eq(tx.seq, 2u);
    ack_seq(&l, 6u, 7u, 2u, TSC_WIRE_RESULT_OK, TSC_DISPATCH_LINK_ACCEPTED);
    ck_assert(tsc_dispatch_link_all_acked(&l));
    ck_assert(!tsc_dispatch_link_poll(&l, 10u * S_US, &tx));
}
END_TEST

START_TEST(test_link_new_epoch_and_refusals)
{
    tsc_dispatch_link_t l;
    tsc_dispatch_link_init(&l, 2u, 100u, 1600u);
    tsc_dispatch_link_new_epoch(&l, 1u);
    (void)tsc_dispatch_link_push(&l, true, 1.0, 1.0);
    tsc_dispatch_link_tx_t tx;
    ck_assert(tsc_dispatch_link_poll(&l, 0u, &tx));
    /* a new epoch while seq 0 of the old one is in flight: the late answer must not count */
    tsc_dispatch_link_new_epoch(&l, 2u);
    (void)tsc_dispatch_link_push(&l, true, 2.0, 2.0);
    ack_seq(&l, 1u, 1u, 0u, TSC_WIRE_RESULT_OK, TSC_DISPATCH_LINK_IGNORED);
    ck_assert(tsc_dispatch_link_poll(&l, 1u, &tx));
    ck_assert(tx.first);
    ack_seq(&l, 2u, 2u, 0u, TSC_WIRE_RESULT_STALE_EPOCH, TSC_DISPATCH_LINK_STALE);
    ck_assert(!tsc_dispatch_link_poll(&l, 3u, &tx)); /* waypoints dropped */
    tsc_dispatch_link_new_epoch(&l, 3u);
    (void)tsc_dispatch_link_push(&l, false, 1.0, 1.0);
    (void)tsc_dispatch_link_push(&l, true, 2.0, 1.0);
    ck_assert(tsc_dispatch_link_poll(&l, 4u, &tx));
    ack_seq(&l, 5u, 3u, 0u, TSC_WIRE_RESULT_ESTOP_LATCHED, TSC_DISPATCH_LINK_REFUSED);
    ck_assert(!tsc_dispatch_link_poll(&l, 6u, &tx)); /* the rest of the epoch is dropped */
    /* a waypoint the wire cannot carry is dropped with encode_failed */
    tsc_dispatch_link_new_epoch(&l, 4u);
    (void)tsc_dispatch_link_push(&l, true, 900.0, 0.0);
    ck_assert(tsc_dispatch_link_poll(&l, 7u, &tx));
    ck_assert(tx.encode_failed);
    ck_assert(!tsc_dispatch_link_poll(&l, 8u, &tx));
    /* seq is 7 bits: 128 waypoints per epoch at most */
    tsc_dispatch_link_new_epoch(&l, 5u);
    for (int k = 0; k < 128; k++) {
        ck_assert_int_eq(tsc_dispatch_link_push(&l, false, 0.0, 0.0), k);
    }
    ck_assert_int_eq(tsc_dispatch_link_push(&l, true, 0.0, 0.0), TSC_DISPATCH_EFULL);
}
END_TEST

/* ---- scripted robots against the core ------------------------------------------------- */

typedef struct {
    tsc_dispatch_t *d;
    uint64_t now;
} fx_t;

static void fx_new(fx_t *fx, uint32_t expected, tsc_dispatch_mode_t mode)
{
    tsc_dispatch_config_t cfg;
    tsc_dispatch_config_default(&cfg);
    cfg.expected_robots = expected;
    cfg.mode = mode;
    cfg.opt.method = mode == TSC_DISPATCH_MODE_PAPER ? TSC_OPT_PAPER : TSC_OPT_EXACT;
    cfg.discover_timeout_ms = 2000u;
    tsc_dispatch_clients_t c;
    make_clients(&c, 20u, 4.0, 7u);
    char err[128];
    fx->d = tsc_dispatch_new(&cfg, &c, err, sizeof err);
    ck_assert_msg(fx->d != NULL, "%s", err);
    tsc_dispatch_clients_free(&c);
    fx->now = 1000u * S_US; /* any origin */
    tsc_dispatch_tick(fx->d, fx->now, &out_g);
}

static void fx_rx(fx_t *fx, const tsc_can_frame_t *f)
{
    tsc_dispatch_on_frame(fx->d, fx->now, f, &out_g);
}

static void fx_heartbeat(fx_t *fx, uint8_t node, uint8_t state, float speed, uint16_t epoch)
{
    tsc_robot_heartbeat_msg_t m = {.state = state, .profile = TSC_WIRE_PROFILE_UNICYCLE, .fw_major = 1u,
                                   .fw_minor = 0u, .speed_m_s = speed, .plan_epoch = epoch, .counter = 0u};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_robot_heartbeat_pack(&m, node, &f, NULL), TSC_CODEC_OK);
    fx_rx(fx, &f);
}

static void fx_pose(fx_t *fx, uint8_t node, float x, float y)
{
    tsc_pose_msg_t m = {.x_m = x, .y_m = y, .theta_rad = 0.0f, .counter = 0u};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_pose_pack(&m, node, &f, NULL), TSC_CODEC_OK);
    fx_rx(fx, &f);
}

/* A robot announcing itself IDLE at speed, then its pose: what discovery waits for. */
static void fx_idle_robot(fx_t *fx, uint8_t node, float speed, float x, float y)
{
    fx_heartbeat(fx, node, TSC_WIRE_STATE_IDLE, speed, 0u);
    fx_pose(fx, node, x, y);
}

static void fx_ack(fx_t *fx, uint8_t node, tsc_ack_msg_t a)
{
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_ack_pack(&a, node, &f, NULL), TSC_CODEC_OK);
    fx_rx(fx, &f);
}

static void fx_wp_ack(fx_t *fx, uint8_t node, tsc_waypoint_ack_msg_t a)
{
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_waypoint_ack_pack(&a, node, &f, NULL), TSC_CODEC_OK);
    fx_rx(fx, &f);
}

static void fx_tick(fx_t *fx, uint32_t advance_ms)
{
    fx->now += (uint64_t)advance_ms * MS;
    tsc_dispatch_tick(fx->d, fx->now, &out_g);
}

/* Answers every configuration page with OK. */
static void fx_configure(fx_t *fx, uint8_t node)
{
    for (uint8_t pg = 0; pg < TSC_DISPATCH_LINK_PAGES; pg++) {
        fx_ack(fx, node, cfg_ack(pg, TSC_WIRE_RESULT_OK, 0u));
    }
    ck_assert_int_eq(fx->d->robots[node].role, TSC_DISPATCH_ROBOT_READY);
}

/* Runs the job out_g carries, if any, and hands it back. */
static bool fx_plan(fx_t *fx)
{
    tsc_dispatch_job_t *job = out_g.job;
    if (job == NULL) {
        return false;
    }
    ck_assert_int_eq(tsc_dispatch_job_run(job), TSC_OPT_OK);
    tsc_dispatch_on_plan(fx->d, fx->now, job, &out_g);
    return true;
}

START_TEST(test_heartbeat_fixed_rate)
{
    fx_t fx;
    fx_new(&fx, 1u, TSC_DISPATCH_MODE_DIRECT);
    ck_assert_uint_eq(count_tx(&out_g, TSC_HOST_HEARTBEAT_ID), 1u);
    tsc_host_heartbeat_msg_t hb;
    ck_assert_int_eq(tsc_host_heartbeat_unpack(&out_g.tx[0], &hb, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(hb.host_state, TSC_WIRE_HOST_STATE_DISCOVERING);
    ck_assert_uint_eq(hb.counter, 0u);
    /* 10 Hz however often the core is ticked, and no burst after a stall */
    size_t beats = 0;
    for (int k = 0; k < 100; k++) {
        fx_tick(&fx, 10u);
        beats += count_tx(&out_g, TSC_HOST_HEARTBEAT_ID);
    }
    ck_assert_uint_eq(beats, 10u);
    ck_assert_uint_le(out_g.next_due_us, fx.now + 100u * MS);
    fx_tick(&fx, 1000u);
    ck_assert_uint_eq(count_tx(&out_g, TSC_HOST_HEARTBEAT_ID), 1u);
    ck_assert_int_eq(tsc_host_heartbeat_unpack(&out_g.tx[0], &hb, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(hb.counter, 11u);
    tsc_dispatch_free(fx.d);
}
END_TEST

START_TEST(test_no_robot_finishes_with_exit_3)
{
    fx_t fx;
    fx_new(&fx, 2u, TSC_DISPATCH_MODE_DIRECT);
    fx_tick(&fx, 1999u);
    ck_assert(!out_g.finished);
    fx_tick(&fx, 1u);
    ck_assert(out_g.finished);
    ck_assert_int_eq(out_g.exit_code, TSC_DISPATCH_EXIT_NO_ROBOTS);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_ERROR, 0u, "no robot answered"));
    tsc_dispatch_free(fx.d);
}
END_TEST

/* Two robots reporting epoch 41 and 12: the first plan is epoch 42, and waypoints go out. */
START_TEST(test_discovery_configuration_and_takeover_epoch)
{
    fx_t fx;
    fx_new(&fx, 2u, TSC_DISPATCH_MODE_DIRECT);
    fx_heartbeat(&fx, 3u, TSC_WIRE_STATE_IDLE, 0.5f, 41u);
    fx_pose(&fx, 3u, 1.0f, 1.0f);
    fx_tick(&fx, 50u);
    ck_assert(fx.d->discovering); /* one of two */
    fx_heartbeat(&fx, 5u, TSC_WIRE_STATE_HOLD, 0.7f, 12u);
    fx_pose(&fx, 5u, 3.0f, 3.0f);
    fx_tick(&fx, 50u);
    ck_assert(!fx.d->discovering);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_DISCOVERY, 0u, "2 of 2"));
    ck_assert_uint_eq(count_tx(&out_g, TSC_CONFIG_ID + 3u), 1u); /* page 0 to each */
    ck_assert_uint_eq(count_tx(&out_g, TSC_CONFIG_ID + 5u), 1u);
    tsc_config_msg_t m;
    uint8_t node = 0;
    for (size_t i = 0; i < out_g.n_tx; i++) {
        if (out_g.tx[i].id == TSC_CONFIG_ID + 5u) {
            ck_assert_int_eq(tsc_config_unpack(&out_g.tx[i], &m, &node, NULL), TSC_CODEC_OK);
        }
    }
    ck_assert_uint_eq(m.page, 0u);
    ck_assert_double_eq_tol((double)m.speed_m_s, 0.7, 1e-3); /* the speed it reported */
    fx_configure(&fx, 3u);
    fx_configure(&fx, 5u);
    fx_tick(&fx, 50u);
    ck_assert(fx_plan(&fx));
    ck_assert_uint_eq(fx.d->epoch, 42u);
    ck_assert_uint_eq(count_tx(&out_g, TSC_WAYPOINT_ID + 3u), 1u);
    tsc_waypoint_msg_t w;
    for (size_t i = 0; i < out_g.n_tx; i++) {
        if (out_g.tx[i].id == TSC_WAYPOINT_ID + 5u) {
            ck_assert_int_eq(tsc_waypoint_unpack(&out_g.tx[i], &w, &node, NULL), TSC_CODEC_OK);
        }
    }
    ck_assert_uint_eq(w.plan_epoch, 42u);
    ck_assert(w.final); /* direct mode: one final waypoint */
    ck_assert_uint_eq(fx.d->robots[5].n_wps, 1u);
    tsc_dispatch_free(fx.d);
}
END_TEST

/* A robot configured while the first plan is computed (its configuration took longer than
 * the others', as under frame loss) is planned in: that plan is dropped and made again. */
START_TEST(test_robot_ready_during_first_plan_is_planned_in)
{
    fx_t fx;
    fx_new(&fx, 2u, TSC_DISPATCH_MODE_DIRECT);
    fx_idle_robot(&fx, 3u, 0.5f, 1.0f, 1.0f);
    fx_idle_robot(&fx, 5u, 0.7f, 3.0f, 3.0f);
    fx_tick(&fx, 50u);
    ck_assert(!fx.d->discovering);
    fx_configure(&fx, 3u);
    for (int i = 0; i < 150 && out_g.job == NULL; i++) { /* robot 5 silent: the first plan waits, then goes without it */
        fx_pose(&fx, 3u, 1.0f, 1.0f);
        fx_pose(&fx, 5u, 3.0f, 3.0f);
        fx_tick(&fx, 100u);
    }
    tsc_dispatch_job_t *job = out_g.job;
    ck_assert_ptr_nonnull(job);
    ck_assert_uint_eq(job->m, 1u);
    fx_configure(&fx, 5u); /* while the plan is computed */
    ck_assert_int_eq(tsc_dispatch_job_run(job), TSC_OPT_OK);
    tsc_dispatch_on_plan(fx.d, fx.now, job, &out_g);
    ck_assert_uint_eq(fx.d->robots[3].n_wps, 0u); /* the one-robot plan is not sent */
    fx_tick(&fx, 50u);
    ck_assert_ptr_nonnull(out_g.job);
    ck_assert_uint_eq(out_g.job->m, 2u);
    ck_assert(fx_plan(&fx));
    ck_assert_uint_eq(fx.d->robots[3].n_wps, 1u);
    ck_assert_uint_eq(fx.d->robots[5].n_wps, 1u);
    tsc_dispatch_free(fx.d);
}
END_TEST

START_TEST(test_config_nack_excludes_with_reason)
{
    fx_t fx;
    fx_new(&fx, 2u, TSC_DISPATCH_MODE_DIRECT);
    fx_idle_robot(&fx, 1u, 0.5f, 1.0f, 1.0f);
    fx_idle_robot(&fx, 2u, 0.6f, 2.0f, 1.0f);
    fx_tick(&fx, 50u);
    fx_configure(&fx, 1u);
    fx_ack(&fx, 2u, cfg_ack(0u, TSC_WIRE_RESULT_NO_TURN_AUTHORITY, TSC_CONFIG_SIG_SPEED_M_S));
    ck_assert_int_eq(fx.d->robots[2].role, TSC_DISPATCH_ROBOT_EXCLUDED);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_NACK, 2u, "NO_TURN_AUTHORITY, signal 2 (Speed_m_s)"));
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_EXCLUDED, 2u, NULL));
    fx_tick(&fx, 50u);
    ck_assert_ptr_nonnull(out_g.job);
    ck_assert_uint_eq(out_g.job->m, 1u); /* planned with robot 1 only */
    ck_assert_uint_eq(out_g.job->node[0], 1u);
    ck_assert(fx_plan(&fx));
    /* a waypoint refused for a bad value is reported with its signal */
    fx_wp_ack(&fx, 1u, (tsc_waypoint_ack_msg_t){.plan_epoch = fx.d->epoch, .seq = 0u,
                                               .result = TSC_WIRE_RESULT_OUT_OF_RANGE, .bad_signal = 4u});
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_NACK, 1u, "OUT_OF_RANGE, signal 4 (X_m)"));
    tsc_dispatch_free(fx.d);
}
END_TEST

START_TEST(test_lost_then_back_replans)
{
    fx_t fx;
    fx_new(&fx, 2u, TSC_DISPATCH_MODE_DIRECT);
    fx_idle_robot(&fx, 1u, 0.5f, 1.0f, 1.0f);
    fx_idle_robot(&fx, 2u, 0.6f, 3.0f, 3.0f);
    fx_tick(&fx, 50u);
    fx_configure(&fx, 1u);
    fx_configure(&fx, 2u);
    fx_tick(&fx, 50u);
    ck_assert(fx_plan(&fx));
    uint16_t e1 = fx.d->epoch;
    /* robot 2 falls silent; robot 1 keeps talking */
    for (int k = 0; k < 14; k++) {
        fx_pose(&fx, 1u, 1.0f, 1.0f);
        fx_tick(&fx, 100u);
        ck_assert_ptr_null(out_g.job);
    }
    fx_pose(&fx, 1u, 1.0f, 1.0f);
    fx_tick(&fx, 150u); /* 1.55 s of silence > 1.5 s */
    ck_assert_int_eq(fx.d->robots[2].role, TSC_DISPATCH_ROBOT_LOST);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_LOST, 2u, "silent"));
    ck_assert_ptr_nonnull(out_g.job); /* re-planned at once, without robot 2 */
    ck_assert_uint_eq(out_g.job->m, 1u);
    ck_assert(fx_plan(&fx));
    ck_assert_uint_eq(fx.d->epoch, (uint16_t)(e1 + 1u));
    ck_assert(!fx.d->robots[2].member);
    /* it comes back, still holding the first epoch: it keeps its configuration and joins */
    fx_pose(&fx, 2u, 3.0f, 3.0f);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_BACK, 2u, NULL));
    fx_heartbeat(&fx, 2u, TSC_WIRE_STATE_HOLD, 0.6f, e1);
    fx_tick(&fx, 50u);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_CONFIGURED, 2u, "kept its configuration") == false);
    /* epoch e1 is no longer ours (e1 + 1 is): it is configured again */
    ck_assert_int_eq(fx.d->robots[2].role, TSC_DISPATCH_ROBOT_CONFIGURING);
    fx_configure(&fx, 2u);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_JOINED, 2u, NULL));
    fx_tick(&fx, 50u);
    ck_assert_ptr_nonnull(out_g.job);
    ck_assert_uint_eq(out_g.job->m, 2u);
    ck_assert(fx_plan(&fx));
    ck_assert_uint_eq(fx.d->epoch, (uint16_t)(e1 + 2u));
    tsc_dispatch_free(fx.d);
}
END_TEST

START_TEST(test_back_with_current_epoch_keeps_configuration)
{
    fx_t fx;
    fx_new(&fx, 2u, TSC_DISPATCH_MODE_DIRECT);
    fx_idle_robot(&fx, 1u, 0.5f, 1.0f, 1.0f);
    fx_idle_robot(&fx, 2u, 0.6f, 3.0f, 3.0f);
    fx_tick(&fx, 50u);
    fx_configure(&fx, 1u);
    fx_configure(&fx, 2u);
    fx_tick(&fx, 50u);
    ck_assert(fx_plan(&fx));
    /* both silent past the timeout (the host stalled), then both talk again */
    fx_tick(&fx, 1600u);
    ck_assert_int_eq(fx.d->robots[1].role, TSC_DISPATCH_ROBOT_LOST);
    uint16_t e = fx.d->epoch;
    fx_heartbeat(&fx, 1u, TSC_WIRE_STATE_TRACKING, 0.5f, e);
    fx_heartbeat(&fx, 2u, TSC_WIRE_STATE_TRACKING, 0.6f, e);
    fx_tick(&fx, 50u);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_CONFIGURED, 1u, "kept its configuration"));
    ck_assert_int_eq(fx.d->robots[2].role, TSC_DISPATCH_ROBOT_READY);
    ck_assert_uint_eq(count_tx(&out_g, TSC_CONFIG_ID + 1u), 0u); /* no BUSY while tracking */
    tsc_dispatch_free(fx.d);
}
END_TEST

START_TEST(test_estop_found_at_discovery)
{
    fx_t fx;
    fx_new(&fx, 1u, TSC_DISPATCH_MODE_DIRECT);
    fx_heartbeat(&fx, 4u, TSC_WIRE_STATE_ESTOP, 0.5f, 0u);
    fx_pose(&fx, 4u, 1.0f, 1.0f);
    fx_tick(&fx, 50u);
    ck_assert_int_eq(fx.d->robots[4].role, TSC_DISPATCH_ROBOT_ESTOP);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_ESTOP, 4u, "--clear-estop"));
    fx_tick(&fx, 5000u); /* nothing else usable: the first plan gives up */
    ck_assert(out_g.finished);
    ck_assert_int_eq(out_g.exit_code, TSC_DISPATCH_EXIT_FAIL);
    tsc_dispatch_free(fx.d);

    /* with clear_estop: a CLEAR for that node first, then the configuration */
    tsc_dispatch_config_t cfg;
    tsc_dispatch_config_default(&cfg);
    cfg.clear_estop = true;
    tsc_dispatch_clients_t c;
    make_clients(&c, 5u, 2.0, 1u);
    char err[64];
    fx.d = tsc_dispatch_new(&cfg, &c, err, sizeof err);
    tsc_dispatch_clients_free(&c);
    tsc_dispatch_tick(fx.d, fx.now, &out_g);
    fx_heartbeat(&fx, 4u, TSC_WIRE_STATE_ESTOP, 0.5f, 0u);
    fx_pose(&fx, 4u, 1.0f, 1.0f);
    fx_tick(&fx, 50u);
    ck_assert_uint_eq(count_tx(&out_g, TSC_ESTOP_ID), 1u);
    tsc_estop_msg_t m;
    for (size_t i = 0; i < out_g.n_tx; i++) {
        if (out_g.tx[i].id == TSC_ESTOP_ID) {
            ck_assert_int_eq(tsc_estop_unpack(&out_g.tx[i], &m, NULL), TSC_CODEC_OK);
        }
    }
    ck_assert_uint_eq(m.command, TSC_WIRE_COMMAND_CLEAR);
    ck_assert_uint_eq(m.target_node, 4u);
    fx_heartbeat(&fx, 4u, TSC_WIRE_STATE_ESTOP, 0.5f, 0u); /* still latched: not excluded */
    fx_ack(&fx, 4u, (tsc_ack_msg_t){.function = TSC_ESTOP_FUNCTION, .result = TSC_WIRE_RESULT_OK});
    ck_assert_uint_eq(count_tx(&out_g, TSC_CONFIG_ID + 4u), 1u);
    fx_configure(&fx, 4u);
    tsc_dispatch_free(fx.d);
}
END_TEST

START_TEST(test_stop_waits_for_every_robot)
{
    fx_t fx;
    fx_new(&fx, 2u, TSC_DISPATCH_MODE_DIRECT);
    fx_idle_robot(&fx, 1u, 0.5f, 1.0f, 1.0f);
    fx_idle_robot(&fx, 2u, 0.6f, 3.0f, 3.0f);
    fx_tick(&fx, 50u);
    tsc_dispatch_stop(fx.d, fx.now, &out_g);
    ck_assert_uint_eq(count_tx(&out_g, TSC_ESTOP_ID), 1u);
    tsc_estop_msg_t m;
    for (size_t i = 0; i < out_g.n_tx; i++) {
        if (out_g.tx[i].id == TSC_ESTOP_ID) {
            ck_assert_int_eq(tsc_estop_unpack(&out_g.tx[i], &m, NULL), TSC_CODEC_OK);
        }
    }
    ck_assert_uint_eq(m.command, TSC_WIRE_COMMAND_STOP);
    ck_assert_uint_eq(m.target_node, 0u);
    fx_ack(&fx, 1u, (tsc_ack_msg_t){.function = TSC_ESTOP_FUNCTION, .result = TSC_WIRE_RESULT_OK});
    fx_tick(&fx, 200u);
    ck_assert(!out_g.finished);
    ck_assert_uint_eq(count_tx(&out_g, TSC_ESTOP_ID), 1u); /* repeated for the silent one */
    ck_assert_uint_eq(count_tx(&out_g, TSC_HOST_HEARTBEAT_ID), 1u);
    fx_heartbeat(&fx, 2u, TSC_WIRE_STATE_ESTOP, 0.6f, 0u); /* reports ESTOP: as good as an ack */
    fx_tick(&fx, 10u);
    ck_assert(out_g.finished);
    ck_assert_int_eq(out_g.exit_code, TSC_DISPATCH_EXIT_OK);
    tsc_dispatch_free(fx.d);

    fx_new(&fx, 1u, TSC_DISPATCH_MODE_DIRECT);
    fx_idle_robot(&fx, 1u, 0.5f, 1.0f, 1.0f);
    tsc_dispatch_stop(fx.d, fx.now, &out_g);
    fx_tick(&fx, 999u);
    ck_assert(!out_g.finished);
    fx_tick(&fx, 1u);
    ck_assert(out_g.finished);
    ck_assert_int_eq(out_g.exit_code, TSC_DISPATCH_EXIT_FAIL);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_ERROR, 0u, "robots 1 did not confirm"));
    tsc_dispatch_free(fx.d);
}
END_TEST

START_TEST(test_refused_frames_and_other_host)
{
    fx_t fx;
    fx_new(&fx, 1u, TSC_DISPATCH_MODE_DIRECT);
    tsc_can_frame_t f;
    tsc_pose_msg_t p = {.x_m = 1.0f, .y_m = 1.0f, .theta_rad = 0.0f, .counter = 0u};
    ck_assert_int_eq(tsc_pose_pack(&p, 6u, &f, NULL), TSC_CODEC_OK);
    f.data[0] = 0xFFu; /* X_m raw 0x?FFFFF... out of [-500, 500] */
    f.data[1] = 0xFFu;
    f.data[2] = 0x07u;
    fx_rx(&fx, &f);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_BAD_FRAME, 6u, "signal 1 (X_m)"));
    ck_assert(!fx.d->robots[6].have_pose);
    f.dlc = 5u;
    fx_rx(&fx, &f);
    ck_assert_uint_eq(fx.d->bad_frames, 2u);
    tsc_host_heartbeat_msg_t hb = {.plan_epoch = 3u, .counter = 0u, .host_state = 2u};
    ck_assert_int_eq(tsc_host_heartbeat_pack(&hb, &f, NULL), TSC_CODEC_OK);
    fx_rx(&fx, &f);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_OTHER_HOST, 0u, "TSC_HOST_HEARTBEAT"));
    tsc_dispatch_free(fx.d);
}
END_TEST

static void fx_status(fx_t *fx, uint8_t node, uint8_t state, uint8_t seq)
{
    tsc_status_msg_t st = {.state = state, .seq = seq, .final = false, .radius_m = 0.18f};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_status_pack(&st, node, &f, NULL), TSC_CODEC_OK);
    fx_rx(fx, &f);
}

/* Step 2 ends on the arrival report and a pose heard after it, never on a clock: past the
 * bound the late robots are named once and waited for. */
START_TEST(test_paper_mode_step_waits_for_arrival)
{
    fx_t fx;
    fx_new(&fx, 1u, TSC_DISPATCH_MODE_PAPER);
    fx_idle_robot(&fx, 1u, 0.5f, 0.0f, 0.0f);
    fx_tick(&fx, 50u);
    fx_configure(&fx, 1u);
    fx_tick(&fx, 50u);
    ck_assert(fx_plan(&fx));
    tsc_dispatch_robot_t *r = &fx.d->robots[1];
    ck_assert_uint_eq(r->link.n_wp, 1u);
    ck_assert(!r->link.wp[0].final); /* one iteration of the mean from (0,0) moved far */
    uint16_t e = fx.d->epoch;
    fx_wp_ack(&fx, 1u, wp_ack(e, 0u, TSC_WIRE_RESULT_OK));
    /* the Step 2 bound: leg + eta leg + the slack */
    double leg_s = hypot(r->target_x_m, r->target_y_m) / 0.5;
    uint64_t bound_us = (uint64_t)(1e6 * (1.5 * leg_s)) + TSC_DISPATCH_STEP_SLACK_MS * MS; /* leg + eta leg */
    ck_assert_uint_le(fx.d->step_deadline_us - (fx.now + bound_us) + 1u, 2u);
    /* no arrival: three times the bound passes without a step; the late robot is named once */
    const uint64_t until = fx.d->step_deadline_us + 2u * bound_us;
    while (fx.now < until) {
        fx_pose(&fx, 1u, 0.3f, 0.1f);
        fx_status(&fx, 1u, TSC_WIRE_STATE_TRACKING, 0u);
        fx_tick(&fx, 100u);
        ck_assert_ptr_null(out_g.job);
    }
    size_t late = 0;
    for (size_t k = 0; k < fx.d->n_events; k++) {
        late += strstr(fx.d->events[k].detail, "robots 1 not arrived within the Step 2 bound; waiting") != NULL;
    }
    ck_assert_uint_eq(late, 1u);
    /* HOLD at seq 0 with the pose before it: not yet (that pose may be from the way in) */
    fx_pose(&fx, 1u, (float)r->target_x_m + 0.5f, (float)r->target_y_m);
    fx.now += 1000u;
    fx_status(&fx, 1u, TSC_WIRE_STATE_HOLD, 0u);
    fx_tick(&fx, 1u);
    ck_assert_ptr_null(out_g.job);
    /* a pose after the status: the step goes out; stopped 0.5 m off (held up on the way),
     * it iterates from where it stands */
    fx_pose(&fx, 1u, (float)r->target_x_m + 0.5f, (float)r->target_y_m);
    fx_tick(&fx, 1u);
    ck_assert_ptr_nonnull(out_g.job);
    ck_assert_int_eq(out_g.job->kind, TSC_DISPATCH_JOB_STEP);
    ck_assert_uint_eq(out_g.job->cfg.max_iter, 1u);
    ck_assert_double_eq_tol(out_g.job->px_m[0], r->target_x_m + 0.5, 1e-3);
    ck_assert(fx_plan(&fx));
    ck_assert_uint_eq(r->link.n_wp, 2u); /* seq 1 of the same epoch */
    ck_assert_uint_eq(fx.d->epoch, e);
    tsc_dispatch_free(fx.d);
}
END_TEST

/* Iterates circling between worse points: after TSC_DISPATCH_STALL_ITERS iterations without a
 * better planned H the best iterate goes out as the final waypoint. */
START_TEST(test_paper_mode_stall_ends_at_the_best_iterate)
{
    fx_t fx;
    fx_new(&fx, 1u, TSC_DISPATCH_MODE_PAPER);
    fx_idle_robot(&fx, 1u, 0.5f, 0.0f, 0.0f);
    fx_tick(&fx, 50u);
    fx_configure(&fx, 1u);
    fx_tick(&fx, 50u);
    ck_assert(fx_plan(&fx));
    tsc_dispatch_robot_t *r = &fx.d->robots[1];
    double mx = r->target_x_m, my = r->target_y_m; /* iterate 1: the clients' mean */
    for (uint32_t k = 2u; k <= 1u + TSC_DISPATCH_STALL_ITERS; k++) {
        const tsc_dispatch_wp_t *wp = &r->link.wp[r->link.n_wp - 1u];
        ck_assert(!wp->final);
        fx_wp_ack(&fx, 1u, wp_ack(fx.d->epoch, wp->seq, TSC_WIRE_RESULT_OK));
        fx.now += 1000u;
        fx_status(&fx, 1u, TSC_WIRE_STATE_HOLD, wp->seq); /* arrived, 3 cm off */
        fx_pose(&fx, 1u, (float)r->target_x_m + 0.03f, (float)r->target_y_m);
        fx_tick(&fx, 1u);
        tsc_dispatch_job_t *job = out_g.job;
        ck_assert_ptr_nonnull(job);
        /* within the arrival radius: Step 3 from the iterate itself, P(t_k+1) = P^k+1 */
        ck_assert(job->px_m[0] == r->target_x_m && job->py_m[0] == r->target_y_m);
        ck_assert_int_eq(tsc_dispatch_job_run(job), TSC_OPT_OK);
        job->tx_m[0] = mx + ((k % 2u) != 0u ? 2.0 : -2.0); /* a worse point each time */
        job->ty_m[0] = my;
        tsc_dispatch_on_plan(fx.d, fx.now, job, &out_g);
        ck_assert_uint_eq(fx.d->iteration, k);
    }
    const tsc_dispatch_wp_t *last = &r->link.wp[r->link.n_wp - 1u];
    ck_assert(last->final);
    ck_assert_uint_eq(last->seq, TSC_DISPATCH_STALL_ITERS);
    ck_assert(last->x_m == mx && last->y_m == my);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_ITERATION, 0u, "no better than iteration 1 for 5: final at it"));
    tsc_dispatch_free(fx.d);
}
END_TEST

START_TEST(test_set_clients_replans)
{
    fx_t fx;
    fx_new(&fx, 1u, TSC_DISPATCH_MODE_DIRECT);
    fx_idle_robot(&fx, 1u, 0.5f, 0.0f, 0.0f);
    fx_tick(&fx, 50u);
    fx_configure(&fx, 1u);
    fx_tick(&fx, 50u);
    tsc_dispatch_job_t *stale = out_g.job;
    ck_assert_ptr_nonnull(stale);
    tsc_dispatch_clients_t c;
    make_clients(&c, 3u, 1.0, 99u);
    ck_assert_int_eq(tsc_dispatch_set_clients(fx.d, fx.now, &c, "test", &out_g), 0);
    tsc_dispatch_clients_free(&c);
    ck_assert(has_event(fx.d, TSC_DISPATCH_EV_CLIENTS, 0u, "3 clients"));
    ck_assert_int_eq(tsc_dispatch_job_run(stale), TSC_OPT_OK);
    tsc_dispatch_on_plan(fx.d, fx.now, stale, &out_g); /* planned on the old set: discarded */
    ck_assert_uint_eq(fx.d->epochs, 0u);
    fx_tick(&fx, 10u);
    ck_assert_ptr_nonnull(out_g.job);
    ck_assert_uint_eq(out_g.job->n, 3u);
    ck_assert(fx_plan(&fx));
    ck_assert_uint_eq(fx.d->epochs, 1u);
    tsc_dispatch_free(fx.d);
}
END_TEST

/* The core's refusals return their TSC_DISPATCH_E* code and change nothing. */
START_TEST(test_core_refusals_return_their_codes)
{
    fx_t fx;
    fx_new(&fx, 1u, TSC_DISPATCH_MODE_DIRECT);
    ck_assert_int_eq(tsc_dispatch_set_speed(fx.d, 0u, 0.5), TSC_DISPATCH_EINVAL); /* no node 0 */
    ck_assert_int_eq(tsc_dispatch_set_speed(fx.d, 3u, 5.0), TSC_DISPATCH_EINVAL); /* beyond 2 m/s */
    ck_assert(!fx.d->robots[3].speed_given);
    ck_assert_int_eq(tsc_dispatch_set_speed(fx.d, 3u, 0.5), 0);
    ck_assert(fx.d->robots[3].speed_given);
    ck_assert_int_eq(tsc_dispatch_forget(fx.d, fx.now, 0u, &out_g), TSC_DISPATCH_EINVAL);
    ck_assert_int_eq(tsc_dispatch_forget(fx.d, fx.now, 128u, &out_g), TSC_DISPATCH_EINVAL);
    ck_assert_uint_eq(out_g.n_events, 0u);
    const tsc_dispatch_clients_t none = {0};
    ck_assert_int_eq(tsc_dispatch_set_clients(fx.d, fx.now, &none, "test", &out_g), TSC_DISPATCH_EINVAL);
    ck_assert_uint_eq(fx.d->clients.n, 20u);
    tsc_dispatch_mode_t mode = TSC_DISPATCH_MODE_DIRECT;
    ck_assert_int_eq(tsc_dispatch_mode_parse("lloyd", &mode), TSC_DISPATCH_EINVAL);
    ck_assert_int_eq(mode, TSC_DISPATCH_MODE_DIRECT);
    ck_assert_int_eq(tsc_dispatch_mode_parse("paper", &mode), 0);
    ck_assert_int_eq(mode, TSC_DISPATCH_MODE_PAPER);
    tsc_dispatch_free(fx.d);
}
END_TEST

/* ---- clients and commands ------------------------------------------------------------- */

START_TEST(test_clients_file_and_commands)
{
    tsc_dispatch_clients_t c;
    char err[TSC_DISPATCH_CLIENTS_ERR_MAX];
    const char good[] = "x,y\n1,2\n3,4\n5,6\n";
    ck_assert_int_eq(tsc_dispatch_clients_parse(good, strlen(good), "c.csv", &c, err, sizeof err), 0);
    ck_assert_uint_eq(c.n, 3u);
    ck_assert(c.w[2] == 1.0);
    const char bad[] = "x,y\n1,2\n3,abc\n";
    tsc_dispatch_clients_t c2;
    ck_assert_int_eq(tsc_dispatch_clients_parse(bad, strlen(bad), "bad.csv", &c2, err, sizeof err), TSC_DISPATCH_EPARSE);
    ck_assert_ptr_nonnull(strstr(err, "bad.csv:3"));
    const char far[] = "x,y\n1,2\n600,4\n";
    ck_assert_int_eq(tsc_dispatch_clients_parse(far, strlen(far), "far.csv", &c2, err, sizeof err), TSC_DISPATCH_EPARSE);
    ck_assert_ptr_nonnull(strstr(err, "far.csv:3"));
    ck_assert_ptr_nonnull(strstr(err, "bus range"));

    tsc_dispatch_cmd_t cmd;
    char msg[128];
    ck_assert_int_eq(tsc_dispatch_cmd_parse("  # comment", &cmd, msg, sizeof msg), 0);
    ck_assert_int_eq(cmd.kind, TSC_DISPATCH_CMD_NONE);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("add 7 8 2.5\n", &cmd, msg, sizeof msg), 0);
    ck_assert_int_eq(tsc_dispatch_cmd_apply(&cmd, &c, msg, sizeof msg), 0);
    ck_assert_uint_eq(c.n, 4u);
    ck_assert(c.w[3] == 2.5);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("remove 0", &cmd, msg, sizeof msg), 0);
    ck_assert_int_eq(tsc_dispatch_cmd_apply(&cmd, &c, msg, sizeof msg), 0);
    ck_assert(c.x_m[0] == 3.0);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("remove 5.001 6", &cmd, msg, sizeof msg), 0);
    ck_assert_int_eq(tsc_dispatch_cmd_apply(&cmd, &c, msg, sizeof msg), 0);
    ck_assert_uint_eq(c.n, 2u);
    ck_assert(c.x_m[1] == 7.0);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("remove 9", &cmd, msg, sizeof msg), 0);
    ck_assert_int_eq(tsc_dispatch_cmd_apply(&cmd, &c, msg, sizeof msg), TSC_DISPATCH_EREFUSED);
    ck_assert_ptr_nonnull(strstr(msg, "no client 9"));
    ck_assert_int_eq(tsc_dispatch_cmd_parse("remove 1 1", &cmd, msg, sizeof msg), 0);
    ck_assert_int_eq(tsc_dispatch_cmd_apply(&cmd, &c, msg, sizeof msg), TSC_DISPATCH_EREFUSED);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("add 1", &cmd, msg, sizeof msg), TSC_DISPATCH_EPARSE);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("add 1 2 -1", &cmd, msg, sizeof msg), TSC_DISPATCH_EPARSE);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("add 1 nan", &cmd, msg, sizeof msg), TSC_DISPATCH_EPARSE);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("add 1 501", &cmd, msg, sizeof msg), TSC_DISPATCH_EPARSE);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("remove -1", &cmd, msg, sizeof msg), TSC_DISPATCH_EPARSE);
    ck_assert_int_eq(tsc_dispatch_cmd_parse("jump 1 2", &cmd, msg, sizeof msg), TSC_DISPATCH_EPARSE);
    ck_assert_ptr_nonnull(strstr(msg, "unknown command"));
    ck_assert_int_eq(tsc_dispatch_cmd_parse("gone 12", &cmd, msg, sizeof msg), 0);
    ck_assert_int_eq(cmd.kind, TSC_DISPATCH_CMD_GONE);
    ck_assert_uint_eq(cmd.index, 12u);
    ck_assert_int_eq(tsc_dispatch_cmd_apply(&cmd, &c, msg, sizeof msg), TSC_DISPATCH_EINVAL); /* not a client edit */
    const char *bad_gone[] = {"gone", "gone 0", "gone 128", "gone -3", "gone 2x", "gone 1 2"};
    for (size_t i = 0; i < sizeof bad_gone / sizeof bad_gone[0]; i++) {
        ck_assert_int_eq(tsc_dispatch_cmd_parse(bad_gone[i], &cmd, msg, sizeof msg), TSC_DISPATCH_EPARSE);
        ck_assert_ptr_nonnull(strstr(msg, "gone N"));
    }
    ck_assert_int_eq(tsc_dispatch_cmd_parse("remove 0", &cmd, msg, sizeof msg), 0);
    ck_assert_int_eq(tsc_dispatch_cmd_apply(&cmd, &c, msg, sizeof msg), 0);
    ck_assert_int_eq(tsc_dispatch_cmd_apply(&cmd, &c, msg, sizeof msg), TSC_DISPATCH_EREFUSED); /* the last one stays */
    ck_assert_ptr_nonnull(strstr(msg, "last client"));
    tsc_dispatch_clients_free(&c);
}
END_TEST

/* The certificate's clock in the in-memory runs: 1 ms a reading, so each plan's budget ends
 * at the same point of its search on every machine. */
static double test_clock_now_s;
static double test_clock(void *ctx)
{
    (void)ctx;
    return test_clock_now_s += 1e-3;
}

/* A certificate's duals follow the clients by position into the next job: kept ones start
 * where they were, a new one is unknown (NaN); the warm start bounds at once. */
START_TEST(test_certificate_duals_follow_the_clients)
{
    tsc_dispatch_job_t *a = tsc_dispatch_job_new(30u, 3u);
    ck_assert_ptr_nonnull(a);
    for (size_t j = 0; j < 30u; j++) {
        a->cx_m[j] = (double)(j % 6u) * 1.5;
        a->cy_m[j] = (double)(j / 6u) * 1.1;
        a->cw[j] = 1.0;
    }
    for (size_t i = 0; i < 3u; i++) {
        a->px_m[i] = (double)i;
        a->py_m[i] = 0.0;
        a->speed_m_s[i] = 0.5 + 0.1 * (double)i;
    }
    a->kind = TSC_DISPATCH_JOB_PLAN;
    tsc_opt_config_default(&a->cfg, TSC_OPT_GLOBAL);
    tsc_dispatch_cert_t store;
    memset(&store, 0, sizeof store);
    ck_assert_int_eq(tsc_dispatch_job_seed(a, &store, 1.0), 0);
    a->clock = test_clock;
    ck_assert_int_eq(tsc_dispatch_job_run(a), TSC_OPT_OK);
    ck_assert(a->certified);
    ck_assert(a->cert.lower_bound_s <= a->H_s);
    tsc_dispatch_job_keep(a, &store);
    ck_assert_uint_eq(store.n, 30u);
    /* the next client set: client 0 removed, one added at a new place */
    tsc_dispatch_job_t *b = tsc_dispatch_job_new(30u, 3u);
    ck_assert_ptr_nonnull(b);
    memcpy(b->cx_m, a->cx_m + 1, 29u * sizeof(double));
    memcpy(b->cy_m, a->cy_m + 1, 29u * sizeof(double));
    b->cx_m[29] = 20.0;
    b->cy_m[29] = 20.0;
    for (size_t j = 0; j < 30u; j++) {
        b->cw[j] = 1.0;
    }
    memcpy(b->px_m, a->px_m, 3u * sizeof(double));
    memcpy(b->py_m, a->py_m, 3u * sizeof(double));
    memcpy(b->speed_m_s, a->speed_m_s, 3u * sizeof(double));
    b->kind = TSC_DISPATCH_JOB_PLAN;
    tsc_opt_config_default(&b->cfg, TSC_OPT_EXACT);
    ck_assert_int_eq(tsc_dispatch_job_seed(b, &store, 1.0), 0);
    for (size_t j = 0; j < 29u; j++) {
        ck_assert(b->pi0[j] == a->pi[j + 1u]);
    }
    ck_assert(isnan(b->pi0[29]));
    b->clock = test_clock;
    ck_assert_int_eq(tsc_dispatch_job_run(b), TSC_OPT_OK);
    ck_assert(b->certified && b->cert.lower_bound_s <= b->H_s);
    char note[96];
    tsc_dispatch_job_cert_note(b, note, sizeof note);
    ck_assert_ptr_nonnull(strstr(note, "lower bound "));
    /* no budget, or a re-check after arrival: no certificate, no note */
    tsc_dispatch_job_t *c = tsc_dispatch_job_new(30u, 3u);
    ck_assert_int_eq(tsc_dispatch_job_seed(c, &store, 0.0), 0);
    ck_assert_ptr_null(c->pi);
    c->kind = TSC_DISPATCH_JOB_VERIFY;
    ck_assert_int_eq(tsc_dispatch_job_seed(c, &store, 1.0), 0);
    ck_assert_ptr_null(c->pi);
    tsc_dispatch_job_cert_note(c, note, sizeof note);
    ck_assert_str_eq(note, "");
    tsc_dispatch_job_free(a);
    tsc_dispatch_job_free(b);
    tsc_dispatch_job_free(c);
    tsc_dispatch_cert_free(&store);
}
END_TEST

START_TEST(test_candump_line)
{
    tsc_can_frame_t f = {.id = 0x183u, .dlc = 3u, .flags = 0u, .data = {0x01u, 0xABu, 0x00u}};
    char line[96];
    size_t n = tsc_dispatch_log_candump(line, sizeof line, 1700000000.25, "vcan0", &f);
    ck_assert_str_eq(line, "(1700000000.250000) vcan0 183#01AB00\n");
    ck_assert_uint_eq(n, strlen(line));
    f.dlc = 0u;
    (void)tsc_dispatch_log_candump(line, sizeof line, 12.9999999, "can1", &f);
    ck_assert_str_eq(line, "(0000000013.000000) can1 183#\n");
}
END_TEST

/* ---- the real robot firmware on an in-memory bus -------------------------------------- */

#define SIM_ROBOTS_MAX 4u
#define SIM_INBOX 64u
#define SIM_STEP_US 10000u   /* 100 Hz robot loops */
#define SIM_TICK_US 50000u   /* the dispatcher takes its frames every 50 ms, as tsc-dispatch */

typedef struct {
    tsc_can_frame_t q[SIM_INBOX];
    size_t n;
    uint32_t overflow;
} inbox_t;

typedef struct {
    bool alive;
    uint8_t node;
    tsc_robot_t robot;
    tsc_plant_t plant;
    inbox_t in;
    tsc_port_t port;
} sim_robot_t;

typedef struct {
    sim_robot_t r[SIM_ROBOTS_MAX];
    size_t m;
    tsc_can_frame_t to_host[4096];
    size_t n_to_host;
    tsc_dispatch_t *d;
    bool host_alive;
    uint64_t now;
    uint64_t last_host_hb;
} sim_t;

static sim_t sim_g;

static int sim_recv(void *ctx, tsc_can_frame_t *f)
{
    inbox_t *in = ctx;
    if (in->n == 0u) {
        return 0;
    }
    *f = in->q[0];
    memmove(in->q, in->q + 1, (in->n - 1u) * sizeof in->q[0]);
    in->n--;
    return 1;
}

static int sim_send(void *ctx, const tsc_can_frame_t *f)
{
    (void)ctx;
    if (sim_g.n_to_host < sizeof sim_g.to_host / sizeof sim_g.to_host[0]) {
        sim_g.to_host[sim_g.n_to_host++] = *f;
    }
    return 0;
}

static void sim_health(void *ctx, tsc_health_t *h)
{
    (void)ctx;
    memset(h, 0, sizeof *h);
}

static int sim_base_read(void *ctx, uint8_t *buf, size_t cap)
{
    return (int)tsc_plant_tx(ctx, buf, cap);
}

static int sim_base_write(void *ctx, const uint8_t *buf, size_t n)
{
    tsc_plant_rx(ctx, buf, n);
    return (int)n;
}

static void sim_add(uint8_t node, double x, double y, double theta, double speed)
{
    sim_robot_t *s = &sim_g.r[sim_g.m++];
    memset(s, 0, sizeof *s);
    s->alive = true;
    s->node = node;
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, node);
    cfg.start_pose.x_m = (float)x;
    cfg.start_pose.y_m = (float)y;
    cfg.start_pose.theta_rad = (float)theta;
    cfg.reg.speed_m_s = (float)speed;
    cfg.reg.profile = TSC_PROFILE_UNICYCLE;
    cfg.reg.omega_max_rad_s = 3.14159265f;
    ck_assert_int_eq(tsc_robot_init(&s->robot, &cfg), TSC_NODE_OK);
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, TSC_PROFILE_UNICYCLE);
    pc.x_m = x;
    pc.y_m = y;
    pc.theta_rad = theta;
    ck_assert_int_eq(tsc_plant_init(&s->plant, &pc), TSC_PLANT_OK);
    s->port = (tsc_port_t){.can_ctx = &s->in, .can_recv = sim_recv, .can_send = sim_send,
                           .can_health = sim_health, .base_ctx = &s->plant, .base_read = sim_base_read,
                           .base_write = sim_base_write};
}

/* The dispatcher's transmissions reach every live robot (each ignores what is not its own). */
static void sim_deliver(const tsc_dispatch_out_t *o)
{
    for (size_t i = 0; i < o->n_tx; i++) {
        if (o->tx[i].id == TSC_HOST_HEARTBEAT_ID) {
            sim_g.last_host_hb = sim_g.now;
        }
        for (size_t k = 0; k < sim_g.m; k++) {
            inbox_t *in = &sim_g.r[k].in;
            if (!sim_g.r[k].alive) {
                continue;
            }
            if (in->n < SIM_INBOX) {
                in->q[in->n++] = o->tx[i];
            } else {
                in->overflow++;
            }
        }
    }
}

static void sim_host(void)
{
    for (size_t i = 0; i < sim_g.n_to_host; i++) {
        tsc_dispatch_on_frame(sim_g.d, sim_g.now, &sim_g.to_host[i], &out_g);
        sim_deliver(&out_g);
        ck_assert_ptr_null(out_g.job);
    }
    sim_g.n_to_host = 0u;
    tsc_dispatch_tick(sim_g.d, sim_g.now, &out_g);
    sim_deliver(&out_g);
    tsc_dispatch_job_t *job = out_g.job;
    if (job != NULL) { /* run at once, handed back on the same tick */
        job->clock = test_clock;
        ck_assert_int_eq(tsc_dispatch_job_run(job), TSC_OPT_OK);
        tsc_dispatch_on_plan(sim_g.d, sim_g.now, job, &out_g);
        sim_deliver(&out_g);
    }
    ck_assert_uint_eq(out_g.dropped, 0u);
}

/* Advances until `until` (absolute) or the dispatcher finishes/deploys (when stop_on_deploy). */
static bool sim_run(uint64_t until, bool stop_on_deploy)
{
    bool deployed = false;
    while (sim_g.now < until) {
        for (size_t k = 0; k < sim_g.m; k++) {
            sim_robot_t *s = &sim_g.r[k];
            if (s->alive) {
                tsc_robot_step(&s->robot, &s->port, sim_g.now);
                tsc_plant_step(&s->plant, (double)SIM_STEP_US * 1e-6);
            }
        }
        sim_g.now += SIM_STEP_US;
        if (sim_g.host_alive && sim_g.now % SIM_TICK_US == 0u) {
            sim_host();
            deployed = deployed || sim_g.d->deployed;
            if ((stop_on_deploy && deployed) || sim_g.d->finished) {
                return true;
            }
        } else if (!sim_g.host_alive) {
            sim_g.n_to_host = 0u;
        }
    }
    return deployed;
}

static const double FIG4_START[4][4] = {
    {1.0, 2.0, 0.785398, 0.5}, {0.5, 1.5, 0.785398, 0.6}, {1.5, 0.5, 0.785398, 0.7}, {0.5, 0.5, 0.785398, 0.8}};

static void sim_fig4(tsc_dispatch_mode_t mode, tsc_opt_method_t method, size_t n_clients, tsc_dispatch_clients_t *c)
{
    memset(&sim_g, 0, sizeof sim_g);
    for (uint8_t i = 0; i < 4u; i++) {
        sim_add((uint8_t)(i + 1u), FIG4_START[i][0], FIG4_START[i][1], FIG4_START[i][2], FIG4_START[i][3]);
    }
    tsc_dispatch_config_t cfg;
    tsc_dispatch_config_default(&cfg);
    cfg.expected_robots = 4u;
    cfg.mode = mode;
    cfg.opt.method = method;
    cfg.opt.restarts = 8u;
    make_clients(c, n_clients, 10.0, 4u);
    char err[128];
    sim_g.d = tsc_dispatch_new(&cfg, c, err, sizeof err);
    ck_assert_msg(sim_g.d != NULL, "%s", err);
    sim_g.host_alive = true;
}

/* H of the method itself from the start positions, as tsc-plan computes it. */
static double reference_H(const tsc_dispatch_clients_t *c, tsc_opt_method_t method)
{
    tsc_opt_config_t cfg;
    tsc_opt_config_default(&cfg, method);
    cfg.restarts = 8u;
    double px[4], py[4], v[4], fx[4], fy[4];
    uint32_t *assign = malloc(c->n * sizeof(uint32_t));
    size_t count[4];
    for (int i = 0; i < 4; i++) {
        px[i] = FIG4_START[i][0];
        py[i] = FIG4_START[i][1];
        v[i] = FIG4_START[i][3];
    }
    tsc_opt_clients_t cl = {c->n, c->x_m, c->y_m, c->w};
    tsc_opt_robots_t rb = {4u, px, py, v};
    size_t ws = tsc_opt_work_size(&cfg, c->n, 4u);
    void *work = malloc(ws);
    tsc_opt_result_t res;
    memset(&res, 0, sizeof res);
    res.final_x_m = fx;
    res.final_y_m = fy;
    res.assign = assign;
    res.count = count;
    ck_assert_int_eq(tsc_opt_solve(&cfg, &cl, &rb, work, ws, &res), TSC_OPT_OK);
    free(work);
    free(assign);
    return res.H_s;
}

static void sim_free(tsc_dispatch_clients_t *c)
{
    tsc_dispatch_free(sim_g.d);
    tsc_dispatch_clients_free(c);
}

START_TEST(test_sil_direct_deploys_to_the_optimum)
{
    tsc_dispatch_clients_t c;
    sim_fig4(TSC_DISPATCH_MODE_DIRECT, TSC_OPT_GLOBAL, 60u, &c);
    ck_assert(sim_run(60u * S_US, true));
    uint8_t assign[60];
    size_t counts[TSC_DISPATCH_NODES];
    double H = tsc_dispatch_assignment(sim_g.d, assign, counts);
    double ref = reference_H(&c, TSC_OPT_GLOBAL);
    ck_assert_msg(fabs(H - ref) <= 0.01 * ref, "H %.3f s at the final poses, %.3f s planned offline", H, ref);
    ck_assert_uint_gt(counts[4], counts[1]); /* 0.8 m/s serves more than 0.5 m/s */
    ck_assert_uint_eq(counts[1] + counts[2] + counts[3] + counts[4], 60u);
    for (uint8_t n = 1u; n <= 4u; n++) {
        const tsc_dispatch_robot_t *r = &sim_g.d->robots[n];
        /* one final waypoint each, no re-plan needed; a start held by the traffic planning
         * comes first as a waypoint where the robot stands, and a detour as one more */
        size_t expect = 1u + (r->delays > 0u ? 1u : 0u) + (r->detours > 0u ? 1u : 0u);
        ck_assert_uint_eq(r->n_wps, expect);
        ck_assert(r->wps[r->n_wps - 1u].final);
        for (size_t k = 0; k + 1u < r->n_wps; k++) {
            ck_assert(!r->wps[k].final && r->wps[k].epoch == r->wps[r->n_wps - 1u].epoch);
        }
        ck_assert_uint_eq(tsc_node_view(&sim_g.r[n - 1u].robot.node).state, TSC_NODE_STATE_HOLD);
        ck_assert_uint_eq(r->link.retransmissions, 0u);
    }
    ck_assert(sim_g.d->n_H > 4u);
    ck_assert(sim_g.d->H[0].measured_s > sim_g.d->H[sim_g.d->n_H - 1u].measured_s);
    /* global's plan is certified optimal, and the bound is below what the fleet reached */
    ck_assert(sim_g.d->cert.have && sim_g.d->cert.last.proven_optimal);
    ck_assert(sim_g.d->cert.last.lower_bound_s <= H);
    bool noted = false;
    for (size_t k = 0; k < sim_g.d->n_events; k++) {
        noted = noted || (sim_g.d->events[k].type == TSC_DISPATCH_EV_PLAN &&
                          strstr(sim_g.d->events[k].detail, ", optimal (lower bound ") != NULL);
    }
    ck_assert(noted);
    sim_free(&c);
}
END_TEST

START_TEST(test_sil_paper_mode_iterates_to_convergence)
{
    tsc_dispatch_clients_t c;
    sim_fig4(TSC_DISPATCH_MODE_PAPER, TSC_OPT_PAPER, 60u, &c);
    ck_assert(sim_run(200u * S_US, true));
    uint8_t assign[60];
    size_t counts[TSC_DISPATCH_NODES];
    double H = tsc_dispatch_assignment(sim_g.d, assign, counts);
    double ref = reference_H(&c, TSC_OPT_PAPER);
    ck_assert_msg(fabs(H - ref) <= 0.05 * ref, "H %.3f s, the paper method offline %.3f s", H, ref);
    size_t total = 0;
    for (uint8_t n = 1u; n <= 4u; n++) {
        const tsc_dispatch_robot_t *r = &sim_g.d->robots[n];
        ck_assert_uint_gt(r->n_wps, 2u); /* one waypoint per iteration */
        ck_assert(r->wps[r->n_wps - 1u].final);
        for (size_t k = 0; k + 1u < r->n_wps; k++) {
            ck_assert(!r->wps[k].final);
            ck_assert_uint_eq(r->wps[k].seq, k);
            ck_assert_uint_eq(r->wps[k].epoch, r->wps[r->n_wps - 1u].epoch);
        }
        total += counts[n];
    }
    ck_assert_uint_eq(total, 60u);
    ck_assert(has_event(sim_g.d, TSC_DISPATCH_EV_ITERATION, 0u, "converged"));
    sim_free(&c);
}
END_TEST

START_TEST(test_sil_lost_robot_clients_go_to_the_rest)
{
    tsc_dispatch_clients_t c;
    sim_fig4(TSC_DISPATCH_MODE_DIRECT, TSC_OPT_GLOBAL, 60u, &c);
    ck_assert(!sim_run(4u * S_US, true)); /* deploying */
    ck_assert_uint_eq(sim_g.d->epochs, 1u);
    sim_g.r[3].alive = false; /* robot 4 dies */
    ck_assert(sim_run(80u * S_US, true));
    ck_assert(has_event(sim_g.d, TSC_DISPATCH_EV_LOST, 4u, NULL));
    ck_assert_uint_ge(sim_g.d->epochs, 2u);
    uint8_t assign[60];
    size_t counts[TSC_DISPATCH_NODES];
    (void)tsc_dispatch_assignment(sim_g.d, assign, counts);
    ck_assert_uint_eq(counts[4], 0u);
    ck_assert_uint_eq(counts[1] + counts[2] + counts[3], 60u);
    for (size_t j = 0; j < 60u; j++) {
        ck_assert(assign[j] >= 1u && assign[j] <= 3u);
    }
    sim_free(&c);
}
END_TEST

START_TEST(test_sil_dead_host_trips_every_watchdog)
{
    tsc_dispatch_clients_t c;
    sim_fig4(TSC_DISPATCH_MODE_DIRECT, TSC_OPT_GLOBAL, 60u, &c);
    ck_assert(!sim_run(3u * S_US, true));
    size_t moving = 0;
    for (size_t k = 0; k < 4u; k++) {
        moving += tsc_node_view(&sim_g.r[k].robot.node).state == TSC_NODE_STATE_TRACKING ? 1u : 0u;
    }
    ck_assert_uint_ge(moving, 2u);
    sim_g.host_alive = false;
    uint64_t last = sim_g.last_host_hb;
    (void)sim_run(last + 1000u * MS - SIM_STEP_US, false);
    for (size_t k = 0; k < 4u; k++) {
        ck_assert_uint_ne(tsc_node_view(&sim_g.r[k].robot.node).state, TSC_NODE_STATE_SAFE_STOP);
    }
    (void)sim_run(last + 1000u * MS + SIM_STEP_US, false);
    tsc_plant_pose_t before[4];
    for (size_t k = 0; k < 4u; k++) {
        ck_assert_uint_eq(tsc_node_view(&sim_g.r[k].robot.node).state, TSC_NODE_STATE_SAFE_STOP);
        before[k] = tsc_plant_pose(&sim_g.r[k].plant);
    }
    (void)sim_run(sim_g.now + 2u * S_US, false);
    for (size_t k = 0; k < 4u; k++) {
        tsc_plant_pose_t p = tsc_plant_pose(&sim_g.r[k].plant);
        ck_assert_double_eq_tol(p.x_m, before[k].x_m, 1e-3); /* the unicycle stops at once */
        ck_assert_double_eq_tol(p.y_m, before[k].y_m, 1e-3);
    }
    sim_free(&c);
}
END_TEST

START_TEST(test_summary_json_fields)
{
    tsc_dispatch_clients_t c;
    sim_fig4(TSC_DISPATCH_MODE_DIRECT, TSC_OPT_EXACT, 20u, &c);
    ck_assert(sim_run(60u * S_US, true));
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    tsc_dispatch_log_meta_t meta = {"unit \"fig4\"", "mem0", 4.0, sim_g.now, NULL, -1};
    ck_assert_int_eq(tsc_dispatch_log_summary(f, sim_g.d, &meta), 0);
    fclose(f);
    const char *keys[] = {"\"scenario\": \"unit \\\"fig4\\\"\"", "\"mode\": \"direct\"", "\"method\": \"exact\"",
                          "\"speedup\": 4,", "\"clients\": [[", "\"assignment\": [", "\"robots\": [",
                          "\"start\": [1, 2, 0.78", "\"waypoints\": [", "\"final\": true", "\"H\": [[",
                          "\"deployment_time_s\": ", "\"deployed\": true", "\"type\": \"deployed\", \"id\": null",
                          "\"type\": \"configured\", \"id\": 1", "\"certificate\": {\"lower_bound_s\": ",
                          "\"proven_optimal\": ", "of the lower bound "};
    if (getenv("TSC_SHOW_SUMMARY") != NULL) {
        fputs(buf, stderr);
    }
    for (size_t k = 0; k < sizeof keys / sizeof keys[0]; k++) {
        ck_assert_msg(strstr(buf, keys[k]) != NULL, "summary.json lacks %s", keys[k]);
    }
    ck_assert_ptr_null(strstr(buf, "nan"));
    free(buf);
    /* the terminal table: a header, a column line, one line per robot */
    f = open_memstream(&buf, &len);
    int lines = tsc_dispatch_term_table(f, sim_g.d, sim_g.now);
    fclose(f);
    ck_assert_int_eq(lines, 6);
    size_t newlines = 0;
    for (size_t i = 0; i < len; i++) {
        newlines += buf[i] == '\n' ? 1u : 0u;
    }
    ck_assert_uint_eq(newlines, 6u);
    ck_assert_ptr_nonnull(strstr(buf, "DEPLOYED"));
    ck_assert_ptr_nonnull(strstr(buf, "HOLD       ready"));
    if (getenv("TSC_SHOW_TABLE") != NULL) {
        fputs(buf, stderr);
    }
    free(buf);
    sim_free(&c);
}
END_TEST

static Suite *suite(void)
{
    Suite *s = suite_create("dispatch");
    TCase *link = tcase_create("link");
    tcase_add_test(link, test_link_pages_in_order_with_backoff);
    tcase_add_test(link, test_link_config_nacks);
    tcase_add_test(link, test_link_waypoints_rules);
    tcase_add_test(link, test_link_new_epoch_and_refusals);
    suite_add_tcase(s, link);
    TCase *core = tcase_create("core");
    tcase_add_test(core, test_heartbeat_fixed_rate);
    tcase_add_test(core, test_no_robot_finishes_with_exit_3);
    tcase_add_test(core, test_discovery_configuration_and_takeover_epoch);
    tcase_add_test(core, test_robot_ready_during_first_plan_is_planned_in);
    tcase_add_test(core, test_config_nack_excludes_with_reason);
    tcase_add_test(core, test_lost_then_back_replans);
    tcase_add_test(core, test_back_with_current_epoch_keeps_configuration);
    tcase_add_test(core, test_estop_found_at_discovery);
    tcase_add_test(core, test_stop_waits_for_every_robot);
    tcase_add_test(core, test_refused_frames_and_other_host);
    tcase_add_test(core, test_paper_mode_step_waits_for_arrival);
    tcase_add_test(core, test_paper_mode_stall_ends_at_the_best_iterate);
    tcase_add_test(core, test_set_clients_replans);
    tcase_add_test(core, test_core_refusals_return_their_codes);
    tcase_add_test(core, test_clients_file_and_commands);
    tcase_add_test(core, test_candump_line);
    tcase_add_test(core, test_certificate_duals_follow_the_clients);
    suite_add_tcase(s, core);
    TCase *sil = tcase_create("firmware");
    tcase_set_timeout(sil, 60);
    tcase_add_test(sil, test_sil_direct_deploys_to_the_optimum);
    tcase_add_test(sil, test_sil_paper_mode_iterates_to_convergence);
    tcase_add_test(sil, test_sil_lost_robot_clients_go_to_the_rest);
    tcase_add_test(sil, test_sil_dead_host_trips_every_watchdog);
    tcase_add_test(sil, test_summary_json_fields);
    suite_add_tcase(s, sil);
    return s;
}

int main(void)
{
    return tsc_check_run(suite());
}
