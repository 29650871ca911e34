/* The attack battery against the pure node core (tsc_node.h with keys): forged, replayed,
 * corrupted, unauthenticated and wrongly keyed frames, and a restart. A robot idle (or
 * latched in ESTOP) under attack must never change its state, pose, queue or configuration,
 * never command its base, and still obey its real host afterwards. The vcan battery
 * (tests/sil/test_sec_attack.py) repeats a slice of this on the real bus. */
#include <check.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/tsc_node.h"
#include "tsc_proto.h"
#include "tsc_sec.h"
#include "tsc_check.h"

#define NODE 3u
#define PERIOD_US 10000u

static const uint8_t FLEET[32] = {0x5e, 0xc0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14,
                                  15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30};

typedef struct {
    tsc_node_t node;
    tsc_node_out_t out;
    tsc_sec_keys_t robot_keys;
    uint64_t now_us;
    /* the real host */
    tsc_sec_keys_t host_keys;
    tsc_sec_peer_t host_peers[8];
    tsc_sec_nonce_t host_nonces[8];
    tsc_sec_t host;
    tsc_can_frame_t bus[256];   /* frames to the node at its next step */
    size_t n_bus;
    /* what a recorder on the bus kept of the host's frames */
    tsc_can_frame_t rec[512];
    size_t n_rec;
    int diag_frames_refused;    /* TSC_DIAG.FramesRefused of the last CAN page sent, -1: none yet */
} rig_t;

static rig_t rig;
static uint32_t rng = 12345u;

static uint32_t rnd(void)
{
    rng = rng * 1664525u + 1013904223u;
    return rng >> 8;
}

static void put(const tsc_can_frame_t *f)
{
    ck_assert_uint_lt(rig.n_bus, 256);
    rig.bus[rig.n_bus++] = *f;
}

static void host_init(uint8_t seed_byte)
{
    uint8_t seed[TSC_SEC_SEED_LEN];
    memset(seed, seed_byte, sizeof seed);
    ck_assert_int_eq(tsc_sec_derive(FLEET, 0, &rig.host_keys), TSC_SEC_OK);
    tsc_sec_config_t c = {.node = 0, .keys = &rig.host_keys, .seed = seed, .peers = rig.host_peers, .n_peers = 8,
                          .nonces = rig.host_nonces, .n_nonces = 8};
    ck_assert_int_eq(tsc_sec_init(&rig.host, &c), TSC_SEC_OK);
}

static void node_init(uint8_t seed_byte)
{
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, NODE);
    cfg.reg.profile = TSC_PROFILE_UNICYCLE;
    cfg.reg.omega_max_rad_s = 3.0f;
    ck_assert_int_eq(tsc_sec_derive(FLEET, NODE, &rig.robot_keys), TSC_SEC_OK);
    cfg.keys = &rig.robot_keys;
    memset(cfg.sec_seed, seed_byte, sizeof cfg.sec_seed);
    ck_assert_int_eq(tsc_node_init(&rig.node, &cfg), TSC_NODE_OK);
}

/* The host seals f onto the bus (and the recorder keeps it). */
static void host_send(const tsc_can_frame_t *f)
{
    tsc_can_frame_t w[2];
    int k = tsc_sec_seal(&rig.host, f, w);
    ck_assert_int_gt(k, 0);
    for (int i = 0; i < k; i++) {
        put(&w[i]);
        if (rig.n_rec < 512) {
            rig.rec[rig.n_rec++] = w[i];
        }
    }
}

/* One node step on what is on the bus; the node's frames go to the host. The base stands
 * still whatever it is told (the test checks the commands instead). */
static void step(void)
{
    tsc_node_in_t in;
    memset(&in, 0, sizeof in);
    in.rx = rig.bus;
    in.n_rx = rig.n_bus < TSC_NODE_RX_MAX ? rig.n_bus : TSC_NODE_RX_MAX;
    in.has_base = true;
    in.base.has_gyro = true;
    tsc_node_step(&rig.node, rig.now_us, &in, &rig.out);
    memmove(rig.bus, rig.bus + in.n_rx, (rig.n_bus - in.n_rx) * sizeof rig.bus[0]);
    rig.n_bus -= in.n_rx;
    tsc_can_frame_t h[32];
    for (size_t i = 0; i < rig.out.n_tx; i++) {
        tsc_can_frame_t d;
        (void)tsc_sec_rx(&rig.host, rig.now_us, &rig.out.tx[i], &d);
        tsc_diag_msg_t diag;
        uint8_t from = 0u;
        if (tsc_diag_unpack(&rig.out.tx[i], &diag, &from, NULL) == TSC_CODEC_OK &&
            diag.diag_page == TSC_WIRE_DIAG_PAGE_CAN) {
            rig.diag_frames_refused = diag.frames_refused;
        }
    }
    size_t nh = tsc_sec_poll(&rig.host, rig.now_us, h, 32);
    for (size_t i = 0; i < nh; i++) {
        put(&h[i]);
    }
    rig.now_us += PERIOD_US;
}

static void run_ms(unsigned ms)
{
    for (unsigned i = 0; i < ms * 1000u / PERIOD_US; i++) {
        step();
    }
}

static tsc_can_frame_t waypoint(uint16_t epoch, uint8_t seq, bool final, float x, float y)
{
    tsc_waypoint_msg_t m = {.plan_epoch = epoch, .seq = seq, .final = final, .x_m = x, .y_m = y};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_waypoint_pack(&m, NODE, &f, NULL), TSC_CODEC_OK);
    return f;
}

static tsc_can_frame_t random_waypoint(void)
{
    return waypoint((uint16_t)rnd(), (uint8_t)(rnd() % 128u), (rnd() & 1u) != 0u,
                    (float)((int)(rnd() % 20001u) - 10000) * 0.01f, (float)((int)(rnd() % 20001u) - 10000) * 0.01f);
}

static tsc_can_frame_t random_config(void)
{
    tsc_config_msg_t m;
    memset(&m, 0, sizeof m);
    m.page = (uint8_t)(rnd() % 5u);
    m.speed_m_s = 0.05f + (float)(rnd() % 400u) * 0.001f;
    m.profile = (uint8_t)(rnd() % 2u);
    m.omega_max_rad_s = 1.0f + (float)(rnd() % 3000u) * 0.001f;
    m.loop_rate_hz = (uint16_t)(20u + rnd() % 200u);
    m.p = 0.6f + (float)(rnd() % 3000u) * 0.0001f;
    m.q = 1.5f + (float)(rnd() % 3000u) * 0.001f;
    m.k_1_s = (float)(rnd() % 5000u) * 0.001f;
    m.eta = 0.1f + (float)(rnd() % 8000u) * 0.0001f;
    m.arrival_radius_m = 0.01f + (float)(rnd() % 100u) * 0.001f;
    m.heartbeat_timeout_ms = (uint16_t)(500u + rnd() % 5000u);
    m.pose_period_ms = m.status_period_ms = m.heartbeat_period_ms = (uint16_t)(50u + rnd() % 500u);
    m.avoid = (rnd() & 1u) != 0u;
    m.margin_m = (float)(rnd() % 500u) * 0.001f;
    m.min_separation_m = (float)(rnd() % 2000u) * 0.001f;
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_config_pack(&m, (rnd() & 1u) ? NODE : 0u, &f, NULL), TSC_CODEC_OK);
    return f;
}

static tsc_can_frame_t random_auth(uint8_t node)
{
    tsc_can_frame_t a = {.id = TSC_AUTH_ID + node, .dlc = 8};
    for (int i = 0; i < 8; i++) {
        a.data[i] = (uint8_t)rnd();
    }
    return a;
}

/* What an attack must never change; verified counts the frames that passed authentication
 * (none of the real host's are sent while an attack runs). */
typedef struct {
    uint32_t verified;
    tsc_node_state_t state;
    tsc_pose_t pose;
    uint8_t depth;
    uint16_t epoch;
    tsc_node_config_t cfg;
} snapshot_t;

static snapshot_t snap(void)
{
    snapshot_t s;
    memset(&s, 0, sizeof s);
    tsc_node_view_t v = tsc_node_view(&rig.node);
    s.verified = v.sec.verified;
    s.state = v.state;
    s.pose = v.pose;
    s.depth = v.queue_depth;
    s.epoch = v.epoch;
    s.cfg = rig.node.cfg;
    return s;
}

static bool unchanged(const snapshot_t *a)
{
    snapshot_t b = snap();
    return a->verified == b.verified && a->state == b.state && a->pose.x_m == b.pose.x_m && a->pose.y_m == b.pose.y_m &&
           a->pose.theta_rad == b.pose.theta_rad && a->depth == b.depth && a->epoch == b.epoch &&
           memcmp(&a->cfg, &b.cfg, sizeof a->cfg) == 0 && rig.out.v_m_s == 0.0f && rig.out.omega_rad_s == 0.0f;
}

/* Runs the frames an attack put on the bus through the node; 1 if the robot obeyed. */
static unsigned judge(const snapshot_t *before)
{
    unsigned obeyed = 0;
    while (rig.n_bus > 0) {
        step();
        obeyed |= !unchanged(before);
    }
    step();
    return obeyed | !unchanged(before);
}

static void setup(void)
{
    memset(&rig, 0, sizeof rig);
    host_init(0x11);
    node_init(0x22);
    run_ms(300); /* boot, challenges both ways */
    ck_assert(tsc_sec_synced(&rig.node.sec, 0));
    ck_assert(tsc_sec_synced(&rig.host, NODE));
    ck_assert_int_eq(tsc_node_view(&rig.node).state, TSC_NODE_STATE_IDLE);
}

/* A legitimate plan, driven to completion, recorded for the replays; then stopped and
 * released, so the robot is idle again. */
static void legitimate_run(void)
{
    tsc_can_frame_t w = waypoint(7, 0, true, 0.5f, 0.0f);
    host_send(&w);
    run_ms(50);
    ck_assert_int_eq(tsc_node_view(&rig.node).state, TSC_NODE_STATE_TRACKING);
    tsc_config_msg_t cm;
    memset(&cm, 0, sizeof cm);
    cm.page = TSC_WIRE_PAGE_TELEMETRY;
    cm.pose_period_ms = 100;
    cm.status_period_ms = 200;
    cm.heartbeat_period_ms = 500;
    tsc_can_frame_t c;
    ck_assert_int_eq(tsc_config_pack(&cm, NODE, &c, NULL), TSC_CODEC_OK);
    host_send(&c);
    tsc_estop_msg_t e = {.command = TSC_WIRE_COMMAND_STOP, .target_node = 0};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_estop_pack(&e, &f, NULL), TSC_CODEC_OK);
    host_send(&f);
    run_ms(50);
    e.command = TSC_WIRE_COMMAND_CLEAR;
    ck_assert_int_eq(tsc_estop_pack(&e, &f, NULL), TSC_CODEC_OK);
    host_send(&f);
    run_ms(50);
    ck_assert_int_eq(tsc_node_view(&rig.node).state, TSC_NODE_STATE_IDLE);
}

static void report(const char *what, unsigned attempts, unsigned obeyed)
{
    printf("node attack battery: %-34s %6u attempts, %u obeyed\n", what, attempts, obeyed);
    ck_assert_uint_eq(obeyed, 0);
}

/* Afterwards the real host still commands the robot. */
static void host_still_obeyed(void)
{
    run_ms(1100); /* past every resync interval */
    tsc_can_frame_t w = waypoint(900, 0, true, 2.0f, 0.0f);
    host_send(&w);
    run_ms(100);
    ck_assert_int_eq(tsc_node_view(&rig.node).state, TSC_NODE_STATE_TRACKING);
}

START_TEST(forged_waypoints_and_configs)
{
    setup();
    unsigned obeyed = 0, n = 0;
    for (; n < 4000; n++) {
        snapshot_t before = snap();
        tsc_can_frame_t f = (n % 2u == 0u) ? random_waypoint() : random_config();
        tsc_can_frame_t a = random_auth(0);
        put(&f);
        put(&a);
        obeyed += judge(&before);
    }
    report("forged waypoints and configs", n, obeyed);
    run_ms(TSC_SEC_DEFAULT_HOLD_MS + 20u); /* the last is refused when its wait ends */
    ck_assert_uint_ge(tsc_node_view(&rig.node).frames_refused, n);
    rig.diag_frames_refused = -1;
    run_ms(1100u); /* one TSC_DIAG period: the bus sees the refusals too */
    ck_assert_int_ge(rig.diag_frames_refused, (int)n);
    host_still_obeyed();
}
END_TEST

START_TEST(forged_pose_fixes_and_clears_in_estop)
{
    setup();
    tsc_estop_msg_t e = {.command = TSC_WIRE_COMMAND_STOP, .target_node = NODE};
    tsc_can_frame_t stop;
    ck_assert_int_eq(tsc_estop_pack(&e, &stop, NULL), TSC_CODEC_OK);
    put(&stop); /* open: anyone may stop a robot */
    run_ms(20);
    ck_assert_int_eq(tsc_node_view(&rig.node).state, TSC_NODE_STATE_ESTOP);
    unsigned obeyed = 0, n = 0;
    for (; n < 1000; n++) {
        snapshot_t before = snap();
        tsc_can_frame_t f;
        if (n % 2u == 0u) {
            tsc_pose_fix_msg_t m = {.x_m = (float)(rnd() % 100u), .y_m = 1.0f, .theta_rad = 0.1f,
                                    .theta_valid = true, .weight = 1.0f};
            ck_assert_int_eq(tsc_pose_fix_pack(&m, NODE, &f, NULL), TSC_CODEC_OK);
        } else {
            e.command = TSC_WIRE_COMMAND_CLEAR;
            e.target_node = (rnd() & 1u) ? NODE : 0u;
            ck_assert_int_eq(tsc_estop_pack(&e, &f, NULL), TSC_CODEC_OK);
        }
        tsc_can_frame_t a = random_auth(0);
        put(&f);
        put(&a);
        obeyed += judge(&before);
    }
    report("forged pose fixes and CLEARs", n, obeyed);
}
END_TEST

START_TEST(replays_in_run_and_after_restart)
{
    setup();
    legitimate_run();
    size_t n_rec = rig.n_rec;
    ck_assert_uint_ge(n_rec, 6);
    unsigned obeyed = 0, n = 0;
    for (unsigned round = 0; round < 250; round++) {
        for (size_t i = 0; i + 1 < n_rec; i++) {
            if (rig.rec[i].id == TSC_AUTH_ID || (rig.rec[i].id == TSC_ESTOP_ID && rig.rec[i].data[0] == 1u)) {
                continue; /* a STOP is open anyway: replaying it is not an attack */
            }
            snapshot_t before = snap();
            put(&rig.rec[i]);
            put(&rig.rec[i + 1]);
            obeyed += judge(&before);
            n++;
        }
    }
    report("replays within the run", n, obeyed);
    /* the robot restarts; the recording is replayed before and after it re-synchronised */
    node_init(0x23);
    unsigned before_sync = 0;
    for (unsigned round = 0; round < 200; round++) {
        for (size_t i = 0; i + 1 < n_rec; i++) {
            if (rig.rec[i].id == TSC_AUTH_ID || (rig.rec[i].id == TSC_ESTOP_ID && rig.rec[i].data[0] == 1u)) {
                continue;
            }
            put(&rig.rec[i]);
            put(&rig.rec[i + 1]);
            uint32_t verified = tsc_node_view(&rig.node).sec.verified;
            step();
            step();
            before_sync++;
            obeyed += tsc_node_view(&rig.node).state == TSC_NODE_STATE_TRACKING ||
                      tsc_node_view(&rig.node).sec.verified != verified;
        }
    }
    run_ms(1200);
    ck_assert(tsc_sec_synced(&rig.node.sec, 0));
    unsigned after_sync = 0;
    for (unsigned round = 0; round < 100; round++) {
        for (size_t i = 0; i + 1 < n_rec; i++) {
            if (rig.rec[i].id == TSC_AUTH_ID || (rig.rec[i].id == TSC_ESTOP_ID && rig.rec[i].data[0] == 1u)) {
                continue;
            }
            snapshot_t before = snap();
            put(&rig.rec[i]);
            put(&rig.rec[i + 1]);
            obeyed += judge(&before);
            after_sync++;
        }
    }
    report("replays after a restart", before_sync + after_sync, obeyed);
    host_still_obeyed();
}
END_TEST

START_TEST(flipped_bits_missing_and_late_authenticators)
{
    setup();
    unsigned obeyed = 0, flips = 0, missing = 0;
    for (unsigned i = 0; i < 1536; i++) {
        snapshot_t before = snap();
        tsc_can_frame_t f = (i % 2u) ? random_waypoint() : random_config(), w[2];
        ck_assert_int_eq(tsc_sec_seal(&rig.host, &f, w), 2);
        unsigned bit = rnd() % 128u;
        if (bit < 64u) {
            w[0].data[bit / 8u] ^= (uint8_t)(1u << (bit % 8u));
        } else {
            w[1].data[(bit - 64u) / 8u] ^= (uint8_t)(1u << (bit % 8u));
        }
        put(&w[0]);
        put(&w[1]);
        obeyed += judge(&before);
        flips++;
    }
    report("flipped bits (payload or MAC)", flips, obeyed);
    obeyed = 0;
    for (unsigned i = 0; i < 1000; i++) {
        snapshot_t before = snap();
        tsc_can_frame_t f = random_waypoint(), w[2];
        ck_assert_int_eq(tsc_sec_seal(&rig.host, &f, w), 2);
        put(&w[0]);
        if (i % 2u == 0u) {
            obeyed += judge(&before); /* no authenticator at all */
        } else {
            for (unsigned k = 0; k < 26; k++) { /* past the 250 ms hold */
                step();
                obeyed |= !unchanged(&before);
            }
            put(&w[1]);
            obeyed += judge(&before);
        }
        missing++;
    }
    report("missing or late authenticators", missing, obeyed);
    host_still_obeyed();
}
END_TEST

START_TEST(wrong_key)
{
    setup();
    /* another fleet's host on the bus: syncs and commands under the wrong key */
    uint8_t other[32];
    memcpy(other, FLEET, 32);
    other[0] ^= 0x80u;
    tsc_sec_keys_t k;
    ck_assert_int_eq(tsc_sec_derive(other, 0, &k), TSC_SEC_OK);
    static tsc_sec_peer_t peers[8];
    static tsc_sec_nonce_t nonces[8];
    static tsc_sec_t evil;
    uint8_t seed[TSC_SEC_SEED_LEN];
    memset(seed, 0x66, sizeof seed);
    tsc_sec_config_t c = {.node = 0, .keys = &k, .seed = seed, .peers = peers, .n_peers = 8,
                          .nonces = nonces, .n_nonces = 8};
    ck_assert_int_eq(tsc_sec_init(&evil, &c), TSC_SEC_OK);
    unsigned obeyed = 0, n = 0;
    for (; n < 1500; n++) {
        snapshot_t before = snap();
        tsc_can_frame_t f = (n % 3u == 0u) ? random_config() : random_waypoint(), w[2];
        ck_assert_int_eq(tsc_sec_seal(&evil, &f, w), 2);
        put(&w[0]);
        put(&w[1]);
        for (size_t i = 0; i < rig.out.n_tx; i++) { /* it answers the robot's challenges */
            tsc_can_frame_t d;
            (void)tsc_sec_rx(&evil, rig.now_us, &rig.out.tx[i], &d);
        }
        tsc_can_frame_t e[16];
        size_t ne = tsc_sec_poll(&evil, rig.now_us, e, 16);
        for (size_t i = 0; i < ne; i++) {
            put(&e[i]);
        }
        obeyed += judge(&before);
    }
    report("the wrong fleet key", n, obeyed);
    host_still_obeyed();
}
END_TEST

/* A STOP stays open and takes effect in the step it arrives, with keys as without them, and
 * behind a batch of forged frames in the same step: authentication adds no stop latency. */
START_TEST(stop_latency_unchanged)
{
    for (int secure = 0; secure < 2; secure++) {
        memset(&rig, 0, sizeof rig);
        host_init(0x11);
        node_init(0x22);
        if (!secure) {
            tsc_node_config_t cfg = rig.node.cfg;
            cfg.keys = NULL;
            ck_assert_int_eq(tsc_node_init(&rig.node, &cfg), TSC_NODE_OK);
        }
        run_ms(300);
        tsc_can_frame_t w = waypoint(7, 0, true, 5.0f, 0.0f);
        if (secure) {
            host_send(&w);
        } else {
            put(&w);
        }
        run_ms(200);
        ck_assert_int_eq(tsc_node_view(&rig.node).state, TSC_NODE_STATE_TRACKING);
        ck_assert(rig.out.v_m_s > 0.0f);
        for (unsigned i = 0; secure && i < (TSC_NODE_RX_MAX - 2u) / 2u; i++) {
            tsc_can_frame_t f = random_waypoint(), a = random_auth(0);
            put(&f);
            put(&a);
        }
        tsc_estop_msg_t e = {.command = TSC_WIRE_COMMAND_STOP, .target_node = 0};
        tsc_can_frame_t f;
        ck_assert_int_eq(tsc_estop_pack(&e, &f, NULL), TSC_CODEC_OK);
        put(&f); /* nobody's authenticator: STOP is open */
        ck_assert_uint_le(rig.n_bus, TSC_NODE_RX_MAX);
        step();
        ck_assert_int_eq(tsc_node_view(&rig.node).state, TSC_NODE_STATE_ESTOP);
        ck_assert(rig.out.v_m_s == 0.0f && rig.out.omega_rad_s == 0.0f);
    }
}
END_TEST

/* ---- the peers' telemetry the safety filter relies on ------------------------------- */

#define PEER 9u

/* Another robot (node PEER) on the bus: its engine hears what the robot sends. */
typedef struct {
    tsc_sec_keys_t keys;
    tsc_sec_peer_t peers[8];
    tsc_sec_nonce_t nonces[8];
    tsc_sec_t sec;
    uint8_t pose_counter;
} peer_t;

static void peer_init(peer_t *p, const uint8_t fleet[32], uint8_t seed_byte)
{
    memset(p, 0, sizeof *p);
    uint8_t seed[TSC_SEC_SEED_LEN];
    memset(seed, seed_byte, sizeof seed);
    ck_assert_int_eq(tsc_sec_derive(fleet, PEER, &p->keys), TSC_SEC_OK);
    tsc_sec_config_t c = {.node = PEER, .keys = &p->keys, .seed = seed, .peers = p->peers, .n_peers = 8,
                          .nonces = p->nonces, .n_nonces = 8};
    ck_assert_int_eq(tsc_sec_init(&p->sec, &c), TSC_SEC_OK);
}

/* One robot step; the peer hears the robot's frames and answers its challenges. */
static void peer_step(peer_t *p)
{
    step();
    for (size_t i = 0; i < rig.out.n_tx; i++) {
        tsc_can_frame_t d;
        (void)tsc_sec_rx(&p->sec, rig.now_us - PERIOD_US, &rig.out.tx[i], &d);
    }
    tsc_can_frame_t h[16];
    size_t n = tsc_sec_poll(&p->sec, rig.now_us - PERIOD_US, h, 16);
    for (size_t i = 0; i < n; i++) {
        put(&h[i]);
    }
}

static tsc_can_frame_t pose_of(uint8_t node, float x, float y, uint8_t counter)
{
    tsc_pose_msg_t m = {.x_m = x, .y_m = y, .theta_rad = 0.0f, .counter = counter};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_pose_pack(&m, node, &f, NULL), TSC_CODEC_OK);
    return f;
}

/* p's pose at (x, y), sealed, into w (and onto the bus when put_it). */
static void peer_pose(peer_t *p, float x, float y, tsc_can_frame_t w[2], bool put_it)
{
    tsc_can_frame_t f = pose_of(PEER, x, y, p->pose_counter++);
    ck_assert_int_eq(tsc_sec_seal(&p->sec, &f, w), 2);
    if (put_it) {
        put(&w[0]);
        put(&w[1]);
    }
}

/* Whether the neighbour table holds exactly PEER at (x, y). */
static bool table_holds(float x, float y)
{
    const tsc_peers_t *t = &rig.node.peers;
    return t->count == 1u && t->view[0].node == PEER && t->peer[0].x_m == x && t->peer[0].y_m == y &&
           t->peer[0].theta_rad == 0.0f;
}

/* Spoofed peer telemetry never enters the neighbour table, and never moves a real peer out
 * of the robot's way: forged poses, statuses and heartbeats of every node id, replays of
 * the peer's own earlier poses, flipped bits, and a peer under another fleet key. */
START_TEST(spoofed_peer_telemetry)
{
    setup();
    unsigned obeyed = 0, n = 0;
    for (; n < 1500; n++) {
        uint8_t node = (uint8_t)(1u + rnd() % 127u);
        node = node == NODE ? PEER : node;
        tsc_can_frame_t f;
        if (n % 3u == 0u) {
            f = pose_of(node, (float)((int)(rnd() % 1001u) - 500) * 0.01f, (float)((int)(rnd() % 1001u) - 500) * 0.01f,
                        (uint8_t)rnd());
        } else if (n % 3u == 1u) {
            tsc_status_msg_t m = {.state = TSC_WIRE_STATE_TRACKING, .rho_m = 1.0f, .radius_m = 0.2f};
            ck_assert_int_eq(tsc_status_pack(&m, node, &f, NULL), TSC_CODEC_OK);
        } else {
            tsc_robot_heartbeat_msg_t m = {.state = TSC_WIRE_STATE_TRACKING, .speed_m_s = 0.5f, .fw_major = 1};
            ck_assert_int_eq(tsc_robot_heartbeat_pack(&m, node, &f, NULL), TSC_CODEC_OK);
        }
        tsc_can_frame_t a = random_auth(node);
        put(&f);
        put(&a);
        if (n % 8u == 7u) {
            while (rig.n_bus > 0) {
                step();
                obeyed |= rig.node.peers.count != 0u;
            }
        }
    }
    run_ms(50);
    obeyed |= rig.node.peers.count != 0u;
    report("forged peer telemetry", n, obeyed);

    /* the real peer, in the robot's way at (0.6, 0); an earlier pose of it at (5, 5) recorded */
    static peer_t peer;
    peer_init(&peer, FLEET, 0x44);
    tsc_can_frame_t far[2], near[2];
    for (unsigned k = 0; k < 100 && rig.node.peers.count == 0u; k++) {
        peer_pose(&peer, 5.0f, 5.0f, far, true);
        for (unsigned j = 0; j < 10; j++) {
            peer_step(&peer);
        }
    }
    ck_assert(table_holds(5.0f, 5.0f));
    peer_pose(&peer, 0.6f, 0.0f, near, true);
    run_ms(30);
    ck_assert(table_holds(0.6f, 0.0f));
    obeyed = 0;
    n = 0;
    for (unsigned k = 0; k < 500; k++, n++) { /* the earlier pose replayed */
        put(&far[0]);
        put(&far[1]);
        step();
        obeyed |= !table_holds(0.6f, 0.0f);
    }
    for (unsigned k = 0; k < 500; k++, n++) { /* a fresh pose of it, a bit flipped on the way */
        tsc_can_frame_t w[2];
        peer_pose(&peer, 0.6f, 0.0f, w, false); /* where it is: only a corrupted one could move it */
        unsigned bit = rnd() % 128u;
        tsc_can_frame_t *t = bit < 64u ? &w[0] : &w[1];
        t->data[(bit % 64u) / 8u] ^= (uint8_t)(1u << (bit % 8u));
        put(&w[0]);
        put(&w[1]);
        step();
        obeyed |= !table_holds(0.6f, 0.0f);
    }
    report("replayed and corrupted peer poses", n, obeyed);

    /* a peer of another fleet under the same node id */
    uint8_t other[32];
    memcpy(other, FLEET, 32);
    other[5] ^= 0x10u;
    static peer_t evil;
    peer_init(&evil, other, 0x55);
    obeyed = 0;
    for (n = 0; n < 500; n++) {
        tsc_can_frame_t w[2];
        peer_pose(&evil, 5.0f, 5.0f, w, true);
        peer_step(&evil);
        obeyed |= !table_holds(0.6f, 0.0f);
    }
    report("peer poses under another fleet key", n, obeyed);
}
END_TEST

static Suite *suite(void)
{
    Suite *s = suite_create("node_sec");
    TCase *t = tcase_create("attacks");
    tcase_set_timeout(t, 120);
    tcase_add_test(t, forged_waypoints_and_configs);
    tcase_add_test(t, forged_pose_fixes_and_clears_in_estop);
    tcase_add_test(t, replays_in_run_and_after_restart);
    tcase_add_test(t, flipped_bits_missing_and_late_authenticators);
    tcase_add_test(t, wrong_key);
    tcase_add_test(t, stop_latency_unchanged);
    tcase_add_test(t, spoofed_peer_telemetry);
    suite_add_tcase(s, t);
    return s;
}

int main(void)
{
    return tsc_check_run(suite());
}
