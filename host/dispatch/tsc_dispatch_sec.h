/* The dispatcher's authentication edge: tsc_sec.h for the host, between the bus and the
 * dispatcher core (tsc_dispatch.h), which stays unaware of it. tsc-dispatch and tsc-sim put every
 * received frame through tsc_dispatch_sec_rx and every frame the core sends through
 * tsc_dispatch_sec_seal, and poll it with the core.
 *
 * Besides verifying, it makes TSC_ACK name what it answers: it remembers the freshness
 * counters of the transmissions of the current TSC_CONFIG page and TSC_ESTOP CLEAR to each
 * robot (and to node 0): the first and the latest sending of the same bytes. A verified
 * TSC_ACK whose Counter lies outside them answers an earlier command with other contents and
 * is dropped. An ACK of an open STOP carries Counter 0 and passes. A covered frame waits up
 * to TSC_DISPATCH_SEC_HOLD_MS for its authenticator (simulated time runs faster than the bus in
 * tsc-dispatch --speedup).
 * Pure: no I/O, no clock; one heap-free struct the caller owns (about 20 KiB).
 */
#ifndef TSC_DISPATCH_SEC_H
#define TSC_DISPATCH_SEC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tsc_proto.h"
#include "tsc_sec.h"

#define TSC_DISPATCH_SEC_NODES 128u   /* node ids 0..127 */
#define TSC_DISPATCH_SEC_ACKED 6u     /* what a TSC_ACK answers: CONFIG pages 0..4, ESTOP CLEAR */
#define TSC_DISPATCH_SEC_HOLD_MS 1000u

/* The transmissions of one command: counters first..last, all of the same bytes. */
typedef struct {
    bool sent;
    uint8_t data[TSC_CAN_MAX_DLC];
    uint16_t first, last;
} tsc_dispatch_sec_sent_t;

typedef struct {
    tsc_sec_t sec;
    tsc_sec_peer_t peers[TSC_DISPATCH_SEC_NODES];
    tsc_sec_nonce_t nonces[TSC_DISPATCH_SEC_NODES];  /* a challenge in flight to each robot at once */
    tsc_dispatch_sec_sent_t sent[TSC_DISPATCH_SEC_NODES][TSC_DISPATCH_SEC_ACKED];
    uint32_t stale_acks;         /* verified answers to an earlier command, dropped */
} tsc_dispatch_sec_t;

/* keys: the host's (tsc_sec_derive node 0); seed: TSC_SEC_SEED_LEN random bytes. Returns
 * TSC_SEC_OK or TSC_SEC_EARG. */
int tsc_dispatch_sec_init(tsc_dispatch_sec_t *s, const tsc_sec_keys_t *keys, const uint8_t *seed);

/* out[0..return) is f as it goes on the bus, with its authenticator; a negative TSC_SEC_* code
 * on failure. */
int tsc_dispatch_sec_seal(tsc_dispatch_sec_t *s, const tsc_can_frame_t *f, tsc_can_frame_t out[TSC_SEC_SEAL_MAX]);

/* tsc_sec_rx, then the TSC_ACK check above (a stale answer gives 0). */
int tsc_dispatch_sec_rx(tsc_dispatch_sec_t *s, uint64_t now_us, const tsc_can_frame_t *f, tsc_can_frame_t *deliver);

/* tsc_sec_poll: challenges and sync answers due. */
size_t tsc_dispatch_sec_poll(tsc_dispatch_sec_t *s, uint64_t now_us, tsc_can_frame_t *out, size_t cap);

#endif
