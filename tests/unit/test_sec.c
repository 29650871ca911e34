/* Check tests of the MAC primitive (both backends: this file is linked once with each) and
 * of the authentication engine (proto/tsc_sec.h) between a host and a robot in memory. */
#include <check.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsc_mac.h"
#include "tsc_proto.h"
#include "tsc_sec.h"
#include "tsc_check.h"

/* ---- helpers -------------------------------------------------------------------------- */

static void hex_to(const char *hex, uint8_t *out, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        unsigned v = 0;
        ck_assert_int_eq(sscanf(hex + 2 * i, "%2x", &v), 1);
        out[i] = (uint8_t)v;
    }
}

static const uint8_t FLEET[32] = {0,  1,  2,  3,  4,  5,  6,  7,  8,  9,  10, 11, 12, 13, 14, 15,
                                  16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31};

/* ---- RFC 7693 ------------------------------------------------------------------------- */

START_TEST(rfc7693_appendix_a_abc)
{
    static const char *want = "ba80a53f981c4d0d6a2797b69f12f6e94c212f14685ac4b74b12bb6fdbffa2d1"
                              "7d87c5392aab792dc252d5de4533cc9518d38aa8dbf1925ab92386edd4009923";
    uint8_t w[64], got[64];
    hex_to(want, w, 64);
    ck_assert_int_eq(tsc_mac_blake2b(got, 64, NULL, 0, (const uint8_t *)"abc", 3), TSC_MAC_OK);
    ck_assert_mem_eq(got, w, 64);
}
END_TEST

/* RFC 7693 Appendix E: the self-test over unkeyed and keyed hashes of every (outlen, inlen)
 * pair, compared by the BLAKE2b-256 of all results. */
static void selftest_seq(uint8_t *out, size_t len, uint32_t seed)
{
    uint32_t a = 0xDEAD4BADu * seed, b = 1u;
    for (size_t i = 0; i < len; i++) {
        uint32_t t = a + b;
        a = b;
        b = t;
        out[i] = (uint8_t)(t >> 24);
    }
}

START_TEST(rfc7693_appendix_e_selftest)
{
    static const size_t md_len[4] = {20, 32, 48, 64};
    static const size_t in_len[6] = {0, 3, 128, 129, 255, 1024};
    static uint8_t all[2 * (20 + 32 + 48 + 64) * 6];
    size_t at = 0;
    uint8_t in[1024], key[64];
    for (size_t i = 0; i < 4; i++) {
        for (size_t j = 0; j < 6; j++) {
            selftest_seq(in, in_len[j], (uint32_t)in_len[j]);
            ck_assert_int_eq(tsc_mac_blake2b(all + at, md_len[i], NULL, 0, in, in_len[j]), TSC_MAC_OK);
            at += md_len[i];
            selftest_seq(key, md_len[i], (uint32_t)md_len[i]);
            ck_assert_int_eq(tsc_mac_blake2b(all + at, md_len[i], key, md_len[i], in, in_len[j]), TSC_MAC_OK);
            at += md_len[i];
        }
    }
    ck_assert_uint_eq(at, sizeof all);
    uint8_t res[32], want[32];
    ck_assert_int_eq(tsc_mac_blake2b(res, 32, NULL, 0, all, at), TSC_MAC_OK);
    hex_to("c23a7800d98123bd10f506c61e29da5603d763b8bbad2e737f5e765a7bccd475", want, 32);
    ck_assert_mem_eq(res, want, 32);
}
END_TEST

START_TEST(blake2_reference_keyed_vector)
{
    /* blake2b-kat.txt of the BLAKE2 reference: key 00..3f, empty message */
    uint8_t key[64], got[64], want[64];
    for (unsigned i = 0; i < 64; i++) {
        key[i] = (uint8_t)i;
    }
    hex_to("10ebb67700b1868efb4417987acf4690ae9d972fb7a590c2f02871799aaa4786"
           "b5e996e8f0f4eb981fc214b005f42d2ff4233499391653df7aefcbc13fc51568",
           want, 64);
    ck_assert_int_eq(tsc_mac_blake2b(got, 64, key, 64, NULL, 0), TSC_MAC_OK);
    ck_assert_mem_eq(got, want, 64);
}
END_TEST

START_TEST(mac_arguments_refused)
{
    uint8_t out[64], key[64] = {0};
    ck_assert_int_eq(tsc_mac_blake2b(out, 15, NULL, 0, NULL, 0), TSC_MAC_EARG);
    ck_assert_int_eq(tsc_mac_blake2b(out, 65, NULL, 0, NULL, 0), TSC_MAC_EARG);
    ck_assert_int_eq(tsc_mac_blake2b(out, 64, key, 15, NULL, 0), TSC_MAC_EARG);
    ck_assert_int_eq(tsc_mac_blake2b(out, 64, key, 65, NULL, 0), TSC_MAC_EARG);
    ck_assert_int_eq(tsc_mac_blake2b(NULL, 64, NULL, 0, NULL, 0), TSC_MAC_EARG);
    ck_assert_int_eq(tsc_mac_blake2b(out, 64, NULL, 0, NULL, 3), TSC_MAC_EARG);
}
END_TEST

/* ---- keys and the shared vectors ------------------------------------------------------ */

START_TEST(key_text_parsing)
{
    const char *good = "000102030405060708090a0b0c0d0e0f101112131415161718191A1B1C1D1E1F";
    uint8_t k[32];
    size_t bad = 99;
    ck_assert_int_eq(tsc_sec_parse_key(good, 64, k, &bad), TSC_SEC_OK);
    ck_assert_mem_eq(k, FLEET, 32);
    char buf[80];
    snprintf(buf, sizeof buf, "%s\n", good);
    ck_assert_int_eq(tsc_sec_parse_key(buf, 65, k, &bad), TSC_SEC_OK);
    snprintf(buf, sizeof buf, "%s\r\n", good);
    ck_assert_int_eq(tsc_sec_parse_key(buf, 66, k, &bad), TSC_SEC_OK);
    snprintf(buf, sizeof buf, "%s\n\n", good);
    ck_assert_int_eq(tsc_sec_parse_key(buf, 66, k, &bad), TSC_SEC_EKEY);
    ck_assert_uint_eq(bad, 64);
    memcpy(buf, good, 64);
    buf[17] = 'g';
    memset(k, 0xAA, sizeof k);
    ck_assert_int_eq(tsc_sec_parse_key(buf, 64, k, &bad), TSC_SEC_EKEY);
    ck_assert_uint_eq(bad, 17);
    ck_assert_uint_eq(k[0], 0xAA); /* untouched on refusal */
    ck_assert_int_eq(tsc_sec_parse_key(good, 63, k, &bad), TSC_SEC_EKEY);
    ck_assert_uint_eq(bad, 63);
    ck_assert_int_eq(tsc_sec_parse_key("", 0, k, &bad), TSC_SEC_EKEY);
}
END_TEST

static FILE *open_vectors(void)
{
    const char *path = getenv("TSC_SEC_VECTORS");
    FILE *f = fopen(path != NULL ? path : "proto/vectors/tsc_sec_vectors.txt", "r");
    ck_assert_msg(f != NULL, "cannot open the authentication vectors");
    return f;
}

START_TEST(shared_vectors)
{
    FILE *f = open_vectors();
    char line[512];
    unsigned derives = 0, macs = 0;
    uint8_t fleet[32] = {0};
    while (fgets(line, sizeof line, f) != NULL) {
        char a[130], b[130], c[130], d[130], e[130];
        unsigned node = 0, id = 0;
        if (sscanf(line, "fleet %64s", a) == 1) {
            hex_to(a, fleet, 32);
        } else if (sscanf(line, "derive %u %64s %64s %64s", &node, a, b, c) == 4) {
            tsc_sec_keys_t k;
            ck_assert_int_eq(tsc_sec_derive(fleet, (uint8_t)node, &k), TSC_SEC_OK);
            uint8_t w[32];
            hex_to(a, w, 32);
            ck_assert_mem_eq(k.host, w, 32);
            hex_to(b, w, 32);
            ck_assert_mem_eq(k.robot, w, 32);
            if (node != 0) {
                hex_to(c, w, 32);
                ck_assert_mem_eq(k.cmd, w, 32);
            }
            ck_assert(k.has_fleet == (node == 0));
            derives++;
        } else if (sscanf(line, "mac %64s %x %17s %16s %12s", a, &id, b, d, e) == 5) {
            uint8_t key[32], fresh[8], want[6], got[6];
            tsc_can_frame_t fr = {.id = id};
            hex_to(a, key, 32);
            fr.dlc = (uint8_t)(strcmp(b, "-") == 0 ? 0 : strlen(b) / 2);
            hex_to(b, fr.data, fr.dlc);
            hex_to(d, fresh, 8);
            hex_to(e, want, 6);
            ck_assert_int_eq(tsc_sec_mac(key, &fr, fresh, got), TSC_SEC_OK);
            ck_assert_mem_eq(got, want, 6);
            macs++;
        }
    }
    fclose(f);
    ck_assert_uint_ge(derives, 4);
    ck_assert_uint_ge(macs, 7);
}
END_TEST

/* ---- the engine between a host and a robot -------------------------------------------- */

typedef struct {
    tsc_sec_keys_t keys;
    tsc_sec_peer_t peers[8];
    tsc_sec_nonce_t nonces[8];
    tsc_sec_t sec;
} station_t;

static void station_init(station_t *st, uint8_t node, uint8_t seed_byte, const uint8_t *fleet)
{
    uint8_t seed[TSC_SEC_SEED_LEN];
    memset(seed, seed_byte, sizeof seed);
    ck_assert_int_eq(tsc_sec_derive(fleet, node, &st->keys), TSC_SEC_OK);
    tsc_sec_config_t c = {.node = node, .keys = &st->keys, .seed = seed, .peers = st->peers, .n_peers = 8,
                          .nonces = st->nonces, .n_nonces = 8};
    ck_assert_int_eq(tsc_sec_init(&st->sec, &c), TSC_SEC_OK);
}

/* Every frame in[0..n) into st at t_us; returns how many were delivered, the last in *last. */
static int feed(station_t *st, uint64_t t_us, const tsc_can_frame_t *in, size_t n, tsc_can_frame_t *last)
{
    int delivered = 0;
    for (size_t i = 0; i < n; i++) {
        tsc_can_frame_t d;
        if (tsc_sec_rx(&st->sec, t_us, &in[i], &d) == 1) {
            delivered++;
            if (last != NULL) {
                *last = d;
            }
        }
    }
    return delivered;
}

/* Polls a and gives its frames to b (and back, until quiet): challenges and answers. */
static void exchange(station_t *a, station_t *b, uint64_t t_us)
{
    for (int round = 0; round < 4; round++) {
        tsc_can_frame_t fa[16], fb[16];
        size_t na = tsc_sec_poll(&a->sec, t_us, fa, 16);
        (void)feed(b, t_us, fa, na, NULL);
        size_t nb = tsc_sec_poll(&b->sec, t_us, fb, 16);
        (void)feed(a, t_us, fb, nb, NULL);
        t_us += 30000u; /* past the robot's answer gap */
    }
}

static tsc_can_frame_t waypoint(uint8_t node, uint16_t epoch, uint8_t seq)
{
    tsc_waypoint_msg_t m = {.plan_epoch = epoch, .seq = seq, .final = true, .x_m = 1.0f, .y_m = 2.0f};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_waypoint_pack(&m, node, &f, NULL), TSC_CODEC_OK);
    return f;
}

static size_t seal(station_t *st, const tsc_can_frame_t *f, tsc_can_frame_t out[2])
{
    int k = tsc_sec_seal(&st->sec, f, out);
    ck_assert_int_gt(k, 0);
    return (size_t)k;
}

START_TEST(engine_handshake_and_replay)
{
    static station_t host, robot;
    station_init(&host, 0, 0x11, FLEET);
    station_init(&robot, 3, 0x22, FLEET);
    tsc_can_frame_t w[2], d;
    tsc_can_frame_t f = waypoint(3, 1, 0);
    /* before any sync the robot cannot verify the host */
    ck_assert_uint_eq(seal(&host, &f, w), 2);
    ck_assert_uint_eq(w[1].id, TSC_AUTH_ID);
    ck_assert_int_eq(feed(&robot, 1000, w, 2, NULL), 0);
    ck_assert_uint_eq(robot.sec.stats.refused_unsynced, 1);
    exchange(&robot, &host, 2000);
    ck_assert(tsc_sec_synced(&robot.sec, 0));
    ck_assert(tsc_sec_synced(&host.sec, 3));
    /* now it verifies */
    ck_assert_uint_eq(seal(&host, &f, w), 2);
    ck_assert_int_eq(feed(&robot, 200000, w, 2, &d), 1);
    ck_assert_mem_eq(&d, &f, sizeof f);
    ck_assert_uint_eq(robot.sec.delivered_counter, host.sec.counter);
    /* the same two frames again: a replay */
    ck_assert_int_eq(feed(&robot, 210000, w, 2, NULL), 0);
    tsc_can_frame_t none[8]; /* refused once its wait is over */
    (void)tsc_sec_poll(&robot.sec, 210000 + (TSC_SEC_DEFAULT_HOLD_MS + 1u) * 1000u, none, 8);
    ck_assert_uint_eq(robot.sec.stats.refused_mac, 1);
    /* robot telemetry to the host */
    tsc_pose_msg_t pm = {.x_m = 1.5f, .y_m = -2.0f, .theta_rad = 0.5f, .counter = 3};
    tsc_can_frame_t p, ps[2];
    ck_assert_int_eq(tsc_pose_pack(&pm, 3, &p, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(seal(&robot, &p, ps), 2);
    ck_assert_uint_eq(ps[1].id, TSC_AUTH_ID + 3);
    ck_assert_int_eq(feed(&host, 520000, ps, 2, &d), 1);
    ck_assert_mem_eq(&d, &p, sizeof p);
    /* an open STOP is delivered at once, a CLEAR only with its authenticator */
    tsc_estop_msg_t em = {.command = TSC_WIRE_COMMAND_STOP, .target_node = 0};
    tsc_can_frame_t e, es[2];
    ck_assert_int_eq(tsc_estop_pack(&em, &e, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(seal(&host, &e, es), 1);
    ck_assert_int_eq(feed(&robot, 530000, es, 1, NULL), 1);
    em.command = TSC_WIRE_COMMAND_CLEAR;
    ck_assert_int_eq(tsc_estop_pack(&em, &e, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(seal(&host, &e, es), 2);
    ck_assert_int_eq(feed(&robot, 540000, es, 1, NULL), 0);
    ck_assert_int_eq(feed(&robot, 540000, &es[1], 1, NULL), 1);
}
END_TEST

static void synced_pair(station_t *host, station_t *robot, const uint8_t *robot_fleet)
{
    station_init(host, 0, 0x31, FLEET);
    station_init(robot, 3, 0x42, robot_fleet);
    exchange(robot, host, 1000);
}

START_TEST(engine_refuses_tampering)
{
    static station_t host, robot;
    synced_pair(&host, &robot, FLEET);
    ck_assert(tsc_sec_synced(&robot.sec, 0));
    uint64_t t = 500000;
    unsigned delivered = 0;
    for (unsigned bit = 0; bit < 64 + 64; bit++) {
        /* epochs 3 apart: no frame with one bit flipped is another's, so an authenticator
         * kept from an earlier pair never fits */
        tsc_can_frame_t f = waypoint(3, (uint16_t)(3u * bit + 3u), 0), w[2];
        seal(&host, &f, w);
        if (bit < 64) {
            w[0].data[bit / 8] ^= (uint8_t)(1u << (bit % 8)); /* payload */
        } else {
            w[1].data[(bit - 64) / 8] ^= (uint8_t)(1u << ((bit - 64) % 8)); /* counter or MAC */
        }
        delivered += (unsigned)feed(&robot, t, w, 2, NULL);
        t += 10000;
    }
    ck_assert_uint_eq(delivered, 0);
    /* every tampered frame is refused once, as a bad MAC, when it leaves: pushed out by the
     * next one, or at the end of its wait */
    tsc_can_frame_t none[8];
    t += 300000u;
    (void)tsc_sec_poll(&robot.sec, t, none, 8);
    ck_assert_uint_eq(robot.sec.stats.refused_mac, 128u);
    ck_assert_uint_eq(robot.sec.stats.refused_noauth, 0u);
    uint32_t noauth = robot.sec.stats.refused_noauth;
    /* a missing authenticator: the newer frame still verifies; the older is refused once
     * its wait is over */
    tsc_can_frame_t a = waypoint(3, 2, 0), b = waypoint(3, 2, 1), wa[2], wb[2];
    seal(&host, &a, wa);
    seal(&host, &b, wb);
    noauth = robot.sec.stats.refused_noauth;
    ck_assert_int_eq(feed(&robot, t, wa, 1, NULL), 0);
    ck_assert_int_eq(feed(&robot, t, wb, 1, NULL), 0);
    ck_assert_int_eq(feed(&robot, t, &wb[1], 1, NULL), 1);
    (void)tsc_sec_poll(&robot.sec, t + (TSC_SEC_DEFAULT_HOLD_MS + 1u) * 1000u, none, 8);
    ck_assert_uint_eq(robot.sec.stats.refused_noauth, noauth + 1u);
    t += 300000u;
    /* a frame injected between a frame and its authenticator displaces nothing */
    seal(&host, &a, wa);
    tsc_can_frame_t forged = waypoint(3, 9, 9), d;
    ck_assert_int_eq(feed(&robot, t, wa, 1, NULL), 0);
    ck_assert_int_eq(feed(&robot, t, &forged, 1, NULL), 0);
    ck_assert_int_eq(feed(&robot, t, &wa[1], 1, &d), 1);
    ck_assert_mem_eq(&d, &a, sizeof a);
    /* nor does a forged authenticator between a frame and its own */
    seal(&host, &a, wa);
    tsc_can_frame_t bogus = wa[1], none2;
    bogus.data[5] ^= 0x40u;
    ck_assert_int_eq(feed(&robot, t, wa, 1, NULL), 0);
    ck_assert_int_eq(tsc_sec_rx(&robot.sec, t, &bogus, &none2), 0); /* kept: its frame may still come */
    ck_assert_int_eq(feed(&robot, t, &wa[1], 1, &d), 1);
    ck_assert_mem_eq(&d, &a, sizeof a);
    /* a late authenticator */
    seal(&host, &a, wa);
    ck_assert_int_eq(feed(&robot, t + 1000, wa, 1, NULL), 0);
    ck_assert_int_eq(feed(&robot, t + 1000 + (TSC_SEC_DEFAULT_HOLD_MS + 1u) * 1000u, &wa[1], 1, NULL), 0);
    ck_assert_uint_ge(robot.sec.stats.refused_noauth, noauth + 2u);
    /* a random authenticator never verifies */
    srand(7);
    for (int i = 0; i < 2000; i++) {
        tsc_can_frame_t f = waypoint(3, (uint16_t)rand(), (uint8_t)(rand() & 0x7F)), w[2];
        w[0] = f;
        w[1].id = TSC_AUTH_ID;
        w[1].dlc = 8;
        w[1].flags = 0;
        for (int k = 0; k < 8; k++) {
            w[1].data[k] = (uint8_t)rand();
        }
        delivered += (unsigned)feed(&robot, t + 2000000u + (uint64_t)i * 1000u, w, 2, NULL);
    }
    ck_assert_uint_eq(delivered, 0);
}
END_TEST

/* A bridge that reorders: an authenticator before its frame, two pairs interleaved, a sync
 * answer behind its authenticator all verify; a pair overtaken by a later one of its sender
 * is refused (counters only go forward: a delayed old command never takes effect late). */
START_TEST(engine_reordered_frames)
{
    static station_t host, robot;
    station_init(&host, 0, 0x51, FLEET);
    station_init(&robot, 3, 0x62, FLEET);
    /* the robot's challenge and the host's sync answer, the answer's two frames swapped */
    tsc_can_frame_t fa[16], fb[16], d;
    size_t na = tsc_sec_poll(&robot.sec, 1000, fa, 16);
    (void)feed(&host, 1000, fa, na, NULL);
    size_t nb = tsc_sec_poll(&host.sec, 1000, fb, 16);
    size_t sync_at = nb;
    for (size_t i = 0; i + 1u < nb; i++) {
        if (fb[i].id == TSC_AUTH_SYNC_ID) {
            sync_at = i;
        }
    }
    ck_assert_uint_lt(sync_at, nb);
    tsc_can_frame_t swapped[2] = {fb[sync_at + 1u], fb[sync_at]};
    ck_assert_int_eq(feed(&robot, 2000, swapped, 2, NULL), 0);
    ck_assert(tsc_sec_synced(&robot.sec, 0));
    /* an authenticator before its frame */
    tsc_can_frame_t a = waypoint(3, 1, 0), b = waypoint(3, 1, 1), wa[2], wb[2];
    seal(&host, &a, wa);
    ck_assert_int_eq(feed(&robot, 3000, &wa[1], 1, NULL), 0);
    ck_assert_int_eq(feed(&robot, 3000, &wa[0], 1, &d), 1);
    ck_assert_mem_eq(&d, &a, sizeof a);
    /* two pairs interleaved: a, b, auth(a), auth(b) */
    seal(&host, &a, wa);
    seal(&host, &b, wb);
    tsc_can_frame_t mixed[4] = {wa[0], wb[0], wa[1], wb[1]};
    ck_assert_int_eq(feed(&robot, 4000, mixed, 4, NULL), 2);
    /* b's pair before a's: b goes through, a (older counter) is refused */
    seal(&host, &a, wa);
    seal(&host, &b, wb);
    tsc_can_frame_t late[4] = {wb[0], wb[1], wa[0], wa[1]};
    ck_assert_int_eq(feed(&robot, 5000, late, 4, &d), 1);
    ck_assert_mem_eq(&d, &b, sizeof b);
    (void)tsc_sec_poll(&robot.sec, 5000 + (TSC_SEC_DEFAULT_HOLD_MS + 1u) * 1000u, fa, 16);
    ck_assert_uint_eq(robot.sec.stats.refused_mac, 1u);
    ck_assert_uint_eq(robot.sec.stats.refused_noauth, 0u);
}
END_TEST

START_TEST(engine_wrong_key_never_syncs)
{
    static station_t host, robot;
    uint8_t other[32];
    memcpy(other, FLEET, 32);
    other[31] ^= 1u;
    synced_pair(&host, &robot, other);
    ck_assert(!tsc_sec_synced(&robot.sec, 0));
    ck_assert(!tsc_sec_synced(&host.sec, 3));
    tsc_can_frame_t f = waypoint(3, 1, 0), w[2];
    seal(&host, &f, w);
    ck_assert_int_eq(feed(&robot, 900000, w, 2, NULL), 0);
}
END_TEST

START_TEST(engine_restart_resyncs_and_old_frames_stay_refused)
{
    static station_t host, robot;
    synced_pair(&host, &robot, FLEET);
    /* record a session of host commands */
    tsc_can_frame_t rec[20][2];
    for (int i = 0; i < 20; i++) {
        tsc_can_frame_t f = waypoint(3, 5, (uint8_t)i);
        seal(&host, &f, rec[i]);
        ck_assert_int_eq(feed(&robot, 100000u + (uint64_t)i * 1000u, rec[i], 2, NULL), 1);
    }
    /* the robot restarts (new seed): it knows nobody; a replay of the recording is refused
     * before and after it re-synchronised with the live host */
    station_init(&robot, 3, 0x43, FLEET);
    unsigned delivered = 0;
    for (int i = 0; i < 20; i++) {
        delivered += (unsigned)feed(&robot, 200000, rec[i], 2, NULL);
    }
    exchange(&robot, &host, 300000);
    ck_assert(tsc_sec_synced(&robot.sec, 0));
    for (int i = 0; i < 20; i++) {
        delivered += (unsigned)feed(&robot, 400000, rec[i], 2, NULL);
    }
    ck_assert_uint_eq(delivered, 0);
    /* the host restarts: a new session; old frames still refused, new ones taken after sync */
    station_init(&host, 0, 0x32, FLEET);
    tsc_can_frame_t f = waypoint(3, 6, 0), w[2];
    seal(&host, &f, w);
    ck_assert_int_eq(feed(&robot, 500000, w, 2, NULL), 0);
    for (int i = 0; i < 2; i++) { /* the new session's frames fill the slots: the answer still gets in */
        seal(&host, &f, w);
        ck_assert_int_eq(feed(&robot, 1500000, w, 2, NULL), 0);
    }
    exchange(&robot, &host, 1600000); /* past the robot's resync interval */
    seal(&host, &f, w);
    ck_assert_int_eq(feed(&robot, 2000000, w, 2, NULL), 1);
    for (int i = 0; i < 20; i++) {
        delivered += (unsigned)feed(&robot, 2100000, rec[i], 2, NULL);
    }
    ck_assert_uint_eq(delivered, 0);
}
END_TEST

START_TEST(engine_sync_answer_to_another_challenge_is_not_taken)
{
    static station_t host, robot, eve;
    station_init(&host, 0, 0x51, FLEET);
    station_init(&robot, 3, 0x52, FLEET);
    station_init(&eve, 4, 0x53, FLEET);
    /* robot 4 challenges the host; the host's answer is heard by robot 3 too */
    tsc_can_frame_t c[8], s[8];
    size_t nc = tsc_sec_poll(&eve.sec, 1000, c, 8);
    ck_assert_uint_ge(nc, 1);
    (void)feed(&host, 1000, c, nc, NULL);
    size_t ns = tsc_sec_poll(&host.sec, 1000, s, 8);
    ck_assert_uint_eq(ns, 3); /* its own challenge to everyone, then the answer and its authenticator */
    (void)feed(&eve, 1000, s, ns, NULL);
    (void)feed(&robot, 1000, s, ns, NULL);
    ck_assert(tsc_sec_synced(&eve.sec, 0));
    ck_assert(!tsc_sec_synced(&robot.sec, 0));
}
END_TEST

static Suite *suite(void)
{
    Suite *s = suite_create("sec");
    TCase *mac = tcase_create("mac");
    tcase_add_test(mac, rfc7693_appendix_a_abc);
    tcase_add_test(mac, rfc7693_appendix_e_selftest);
    tcase_add_test(mac, blake2_reference_keyed_vector);
    tcase_add_test(mac, mac_arguments_refused);
    suite_add_tcase(s, mac);
    TCase *keys = tcase_create("keys");
    tcase_add_test(keys, key_text_parsing);
    tcase_add_test(keys, shared_vectors);
    suite_add_tcase(s, keys);
    TCase *eng = tcase_create("engine");
    tcase_add_test(eng, engine_handshake_and_replay);
    tcase_add_test(eng, engine_refuses_tampering);
    tcase_add_test(eng, engine_reordered_frames);
    tcase_add_test(eng, engine_wrong_key_never_syncs);
    tcase_add_test(eng, engine_restart_resyncs_and_old_frames_stay_refused);
    tcase_add_test(eng, engine_sync_answer_to_another_challenge_is_not_taken);
    suite_add_tcase(s, eng);
    return s;
}

int main(void)
{
    printf("MAC backend: %s\n", tsc_mac_backend());
    return tsc_check_run(suite());
}
