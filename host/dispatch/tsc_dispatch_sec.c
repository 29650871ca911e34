/* The dispatcher's authentication edge (see tsc_dispatch_sec.h). */
#include "dispatch/tsc_dispatch_sec.h"

#include <string.h>

#define ACKED_CLEAR 5u /* sent[][] index of an ESTOP CLEAR; 0..4 are the CONFIG pages */

int tsc_dispatch_sec_init(tsc_dispatch_sec_t *s, const tsc_sec_keys_t *keys, const uint8_t *seed)
{
    memset(s, 0, sizeof *s);
    tsc_sec_config_t c = {.node = TSC_SEC_HOST, .keys = keys, .seed = seed, .peers = s->peers,
                          .n_peers = TSC_DISPATCH_SEC_NODES, .nonces = s->nonces, .n_nonces = TSC_DISPATCH_SEC_NODES, .hold_ms = TSC_DISPATCH_SEC_HOLD_MS};
    return tsc_sec_init(&s->sec, &c);
}

/* Which answer slot (node, index) frame f of the host expects a TSC_ACK in; false if none. */
static bool acked_slot(const tsc_can_frame_t *f, uint8_t *node, uint8_t *index)
{
    const tsc_codec_msg_t *msg = tsc_proto_find(f->id, f->flags);
    if (msg == &tsc_config_desc && f->dlc >= 1u && f->data[0] < ACKED_CLEAR) {
        *node = (uint8_t)(f->id & TSC_CAN_NODE_MASK);
        *index = f->data[0];
        return true;
    }
    if (msg == &tsc_estop_desc && tsc_sec_covered(msg, f) && f->dlc >= 2u && f->data[1] <= TSC_NODE_ID_MAX) {
        *node = f->data[1];
        *index = ACKED_CLEAR;
        return true;
    }
    return false;
}

int tsc_dispatch_sec_seal(tsc_dispatch_sec_t *s, const tsc_can_frame_t *f, tsc_can_frame_t out[TSC_SEC_SEAL_MAX])
{
    int k = tsc_sec_seal(&s->sec, f, out);
    uint8_t node = 0u, index = 0u;
    if (k == 2 && acked_slot(f, &node, &index)) {
        tsc_dispatch_sec_sent_t *t = &s->sent[node][index];
        uint16_t c = (uint16_t)s->sec.counter;
        if (!t->sent || memcmp(t->data, f->data, sizeof t->data) != 0) {
            t->sent = true;
            memcpy(t->data, f->data, sizeof t->data);
            t->first = c; /* a new command: answers to the old one are stale from now on */
        }
        t->last = c;
    }
    return k;
}

/* A verified TSC_ACK from robot node: false when it answers an earlier transmission. */
static bool ack_current(const tsc_dispatch_sec_t *s, uint8_t node, const tsc_can_frame_t *f)
{
    tsc_ack_msg_t ack;
    if (tsc_ack_unpack(f, &ack, NULL, NULL) != TSC_CODEC_OK) {
        return true; /* the core reports malformed frames itself */
    }
    uint8_t index = ack.function == TSC_CONFIG_FUNCTION ? ack.page : ACKED_CLEAR;
    if ((ack.function != TSC_CONFIG_FUNCTION && ack.function != TSC_ESTOP_FUNCTION) || index > ACKED_CLEAR ||
        (ack.function == TSC_ESTOP_FUNCTION && ack.counter == 0u)) {
        return true; /* a pose fix's refusal, or the answer to an open STOP */
    }
    for (unsigned k = 0; k < 2u; k++) {
        const tsc_dispatch_sec_sent_t *t = &s->sent[k == 0u ? node : TSC_NODE_BROADCAST][index]; /* to it, or to all */
        if (t->sent && (uint16_t)(ack.counter - t->first) <= (uint16_t)(t->last - t->first)) {
            return true;
        }
    }
    return !s->sent[node][index].sent && !s->sent[TSC_NODE_BROADCAST][index].sent;
}

int tsc_dispatch_sec_rx(tsc_dispatch_sec_t *s, uint64_t now_us, const tsc_can_frame_t *f, tsc_can_frame_t *deliver)
{
    int rc = tsc_sec_rx(&s->sec, now_us, f, deliver);
    if (rc == 1 && tsc_codec_matches(&tsc_ack_desc, deliver->id, deliver->flags) &&
        !ack_current(s, (uint8_t)(deliver->id & TSC_CAN_NODE_MASK), deliver)) {
        s->stale_acks++;
        return 0;
    }
    return rc;
}

size_t tsc_dispatch_sec_poll(tsc_dispatch_sec_t *s, uint64_t now_us, tsc_can_frame_t *out, size_t cap)
{
    return tsc_sec_poll(&s->sec, now_us, out, cap);
}
