/* pil-seccost (Cortex-M4F image for QEMU mps2-an386): so that tests/pil/regcost.py can count
 * the instructions of one frame's authentication on the robot's build:
 *  - verify_frame: tsc_sec_rx of the TSC_AUTH that completes a held host command (a
 *    TSC_WAYPOINT under the robot's K_cmd: one keyed BLAKE2b-512 over the 23-byte MAC input,
 *    i.e. two compressions, the key block and the message block) and delivers it;
 *  - refuse_frame: the same with a forged authenticator (one MAC: one host session known);
 *    nothing is delivered, the authenticator is held in case its frame comes late, and the
 *    frame is refused when its wait ends (tsc_sec_poll);
 *  - refuse_worst: a forged authenticator after two held host commands, with two host
 *    sessions known (the dispatcher and a second host program): TSC_SEC_HELD x
 *    TSC_SEC_SESSIONS = 4 MACs, the most one received frame costs;
 *  - seal_frame: tsc_sec_seal of the robot's TSC_POSE (one MAC).
 * Host engines on the same image produce the frames and answer the robot's challenge. */
#include <stdio.h>
#include <string.h>

#include "tsc_proto.h"
#include "tsc_sec.h"

#define FRAMES 64u

static tsc_sec_keys_t host_keys, robot_keys;
static tsc_sec_peer_t host_peers[4], host2_peers[4], robot_peers[4];
static tsc_sec_nonce_t host_nonces[4], host2_nonces[4], robot_nonces[4];
static tsc_sec_t host, host2, robot;

static void feed(tsc_sec_t *to, uint64_t t_us, const tsc_can_frame_t *f, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        tsc_can_frame_t d;
        (void)tsc_sec_rx(to, t_us, &f[i], &d);
    }
}

/* Not inlined: each is the measured function; the counters keep the compiler from folding
 * the two alike ones into one. */
static volatile unsigned verify_calls_g, refuse_calls_g, worst_calls_g;

__attribute__((noinline)) static int verify_frame(uint64_t t_us, const tsc_can_frame_t *auth)
{
    verify_calls_g++;
    tsc_can_frame_t d;
    return tsc_sec_rx(&robot, t_us, auth, &d);
}

__attribute__((noinline)) static int refuse_frame(uint64_t t_us, const tsc_can_frame_t *auth)
{
    refuse_calls_g++;
    tsc_can_frame_t d;
    return tsc_sec_rx(&robot, t_us, auth, &d);
}

__attribute__((noinline)) static int refuse_worst(uint64_t t_us, const tsc_can_frame_t *auth)
{
    worst_calls_g++;
    tsc_can_frame_t d;
    return tsc_sec_rx(&robot, t_us, auth, &d);
}

__attribute__((noinline)) static int seal_frame(const tsc_can_frame_t *f, tsc_can_frame_t out[2])
{
    return tsc_sec_seal(&robot, f, out);
}

int main(void)
{
    uint8_t fleet[TSC_SEC_KEY_LEN], seed[TSC_SEC_SEED_LEN];
    for (unsigned i = 0; i < sizeof fleet; i++) {
        fleet[i] = (uint8_t)(3u * i + 1u);
    }
    memset(seed, 0x5A, sizeof seed);
    if (tsc_sec_derive(fleet, 0u, &host_keys) != TSC_SEC_OK || tsc_sec_derive(fleet, 3u, &robot_keys) != TSC_SEC_OK) {
        return 1;
    }
    tsc_sec_config_t hc = {.node = 0u, .keys = &host_keys, .seed = seed, .peers = host_peers, .n_peers = 4u,
                           .nonces = host_nonces, .n_nonces = 4u};
    if (tsc_sec_init(&host, &hc) != TSC_SEC_OK) {
        return 1;
    }
    hc.peers = host2_peers;
    hc.nonces = host2_nonces;
    seed[0] = 0xA5u;
    tsc_sec_config_t rc = {.node = 3u, .keys = &robot_keys, .seed = seed, .peers = robot_peers, .n_peers = 4u,
                           .nonces = robot_nonces, .n_nonces = 4u};
    if (tsc_sec_init(&robot, &rc) != TSC_SEC_OK) {
        return 1;
    }
    seed[0] = 0x77u;
    if (tsc_sec_init(&host2, &hc) != TSC_SEC_OK) {
        return 1;
    }
    uint64_t t = 1000u;
    for (unsigned round = 0u; round < 3u; round++, t += 30000u) { /* challenges both ways */
        tsc_can_frame_t a[8], b[8];
        size_t na = tsc_sec_poll(&robot, t, a, 8u);
        feed(&host, t, a, na);
        feed(&host2, t, a, na);
        size_t nb = tsc_sec_poll(&host, t, b, 8u);
        feed(&robot, t, b, nb);
        nb = tsc_sec_poll(&host2, t, b, 8u);
        feed(&robot, t, b, nb);
    }
    if (!tsc_sec_synced(&robot, 0u)) {
        printf("pil-seccost: the robot did not synchronise with the host\n");
        return 1;
    }
    unsigned verified = 0u, refused = 0u, worst = 0u, sealed = 0u;
    for (unsigned i = 0u; i < FRAMES; i++, t += 10000u) {
        tsc_waypoint_msg_t m = {.plan_epoch = 1u, .seq = (uint8_t)(i % 128u), .final = false,
                                .x_m = 0.01f * (float)i, .y_m = -0.02f * (float)i};
        tsc_can_frame_t f, w[2];
        if (tsc_waypoint_pack(&m, 3u, &f, NULL) != TSC_CODEC_OK || tsc_sec_seal(&host, &f, w) != 2) {
            return 1;
        }
        feed(&robot, t, &w[0], 1u);
        verified += verify_frame(t, &w[1]) == 1;
        tsc_can_frame_t g[2];
        if (tsc_sec_seal(&host, &f, g) != 2) {
            return 1;
        }
        g[1].data[2 + i % 6u] ^= 0x10u; /* a forged MAC */
        feed(&robot, t, &g[0], 1u);
        refused += refuse_frame(t, &g[1]) != 1;
        tsc_can_frame_t h1[2], h2[2];
        if (tsc_sec_seal(&host, &f, h1) != 2 || tsc_sec_seal(&host2, &f, h2) != 2) {
            return 1;
        }
        feed(&robot, t, &h1[0], 1u);
        feed(&robot, t, &h2[0], 1u);
        h2[1].data[2 + i % 6u] ^= 0x08u;
        worst += refuse_worst(t, &h2[1]) != 1;
        tsc_pose_msg_t p = {.x_m = 0.1f * (float)i, .y_m = 0.2f, .theta_rad = 0.3f, .counter = (uint8_t)i};
        tsc_can_frame_t pf, out[2];
        if (tsc_pose_pack(&p, 3u, &pf, NULL) != TSC_CODEC_OK) {
            return 1;
        }
        sealed += seal_frame(&pf, out) == 2;
    }
    tsc_can_frame_t o[8];
    (void)tsc_sec_poll(&robot, t + 2000000u, o, 8u); /* every wait ends */
    /* Each round refuses three frames on a failed MAC: the forged command, the second host's
     * and the first host's, which the forged authenticator was tried on and which got none. */
    const unsigned mac_refusals = (unsigned)robot.stats.refused_mac;
    printf("pil-seccost: %u of %u frames verified, %u forged not delivered, %u not delivered after two held (two "
           "sessions), %u refused on a failed MAC in all, %u sealed\n", verified, FRAMES, refused, worst, mac_refusals,
           sealed);
    return verified == FRAMES && refused == FRAMES && worst == FRAMES && mac_refusals == 3u * FRAMES &&
                   sealed == FRAMES ? 0 : 1;
}
