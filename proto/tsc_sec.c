/* Authenticated frames on the fleet bus (see tsc_sec.h for the contract). */
#include "tsc_sec.h"

#include <string.h>

#include "tsc_mac.h"
#include "tsc_proto.h"

#define MAC_FULL_LEN 64u       /* BLAKE2b-512, truncated to TSC_SEC_MAC_LEN on the wire */
#define MAC_INPUT_LEN 23u      /* "TSC1" | id 2 | dlc 1 | payload 8 | fresh 8 */
#define COUNTER_WIRE_MASK 0xFFFFu

/* ---- bytes ---------------------------------------------------------------------------- */

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static uint32_t sat_inc(uint32_t v)
{
    return v == UINT32_MAX ? v : v + 1u;
}

/* Constant-time compare: how long a mismatch takes says nothing of where it is. */
static bool same_bytes(const uint8_t *a, const uint8_t *b, size_t n)
{
    uint8_t diff = 0u;
    for (size_t i = 0u; i < n; i++) {
        diff |= (uint8_t)(a[i] ^ b[i]);
    }
    return diff == 0u;
}

/* ---- keys ----------------------------------------------------------------------------- */

/* The value of hex digit c, or TSC_SEC_EKEY for any other character. */
static int hex_value(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return TSC_SEC_EKEY;
}

int tsc_sec_parse_key(const char *text, size_t len, uint8_t key[TSC_SEC_KEY_LEN], size_t *bad_at)
{
    uint8_t k[TSC_SEC_KEY_LEN];
    size_t at = 0u;
    for (; at < TSC_SEC_KEY_HEX_LEN; at++) {
        int v = at < len ? hex_value(text[at]) : TSC_SEC_EKEY;
        if (v < 0) {
            break;
        }
        k[at / 2u] = (uint8_t)((at % 2u == 0u) ? (v << 4) : (k[at / 2u] | v));
    }
    if (at == TSC_SEC_KEY_HEX_LEN) {
        size_t rest = len - at;
        if (rest == 0u || (rest == 1u && text[at] == '\n') ||
            (rest == 2u && text[at] == '\r' && text[at + 1u] == '\n')) {
            memcpy(key, k, sizeof k);
            return TSC_SEC_OK;
        }
    }
    if (bad_at != NULL) {
        *bad_at = at;
    }
    return TSC_SEC_EKEY;
}

static int derive_one(const uint8_t fleet[TSC_SEC_KEY_LEN], const char *label, int node,
                      uint8_t out[TSC_SEC_KEY_LEN])
{
    uint8_t msg[16];
    size_t n = strlen(label);
    memcpy(msg, label, n);
    if (node >= 0) {
        msg[n++] = (uint8_t)node;
    }
    return tsc_mac_blake2b(out, TSC_SEC_KEY_LEN, fleet, TSC_SEC_KEY_LEN, msg, n) == TSC_MAC_OK ? TSC_SEC_OK
                                                                                              : TSC_SEC_ELIB;
}

int tsc_sec_derive(const uint8_t fleet[TSC_SEC_KEY_LEN], uint8_t node, tsc_sec_keys_t *keys)
{
    if (fleet == NULL || keys == NULL || node > TSC_NODE_ID_MAX) {
        return TSC_SEC_EARG;
    }
    tsc_sec_keys_t k;
    memset(&k, 0, sizeof k);
    k.node = node;
    if (derive_one(fleet, "tsc-host-v1", -1, k.host) != TSC_SEC_OK ||
        derive_one(fleet, "tsc-robot-v1", -1, k.robot) != TSC_SEC_OK ||
        (node != TSC_SEC_HOST && derive_one(fleet, "tsc-cmd-v1", node, k.cmd) != TSC_SEC_OK)) {
        return TSC_SEC_ELIB;
    }
    if (node == TSC_SEC_HOST) {
        k.has_fleet = true;
        memcpy(k.fleet, fleet, TSC_SEC_KEY_LEN);
    }
    *keys = k;
    return TSC_SEC_OK;
}

/* ---- frames --------------------------------------------------------------------------- */

uint8_t tsc_sec_sender(const tsc_codec_msg_t *msg, const tsc_can_frame_t *f)
{
    if (msg->sender == TSC_CODEC_SENDER_HOST) {
        return TSC_SEC_HOST;
    }
    return msg->per_node ? (uint8_t)(f->id & TSC_CAN_NODE_MASK) : TSC_SEC_HOST;
}

static bool is_clear(const tsc_can_frame_t *f)
{
    return f->dlc >= 1u && f->data[0] == TSC_WIRE_COMMAND_CLEAR;
}

bool tsc_sec_covered(const tsc_codec_msg_t *msg, const tsc_can_frame_t *f)
{
    return msg->auth == TSC_CODEC_AUTH_MAC || (msg->auth == TSC_CODEC_AUTH_BUT_STOP && is_clear(f));
}

/* The robot a host frame is aimed at (its K_cmd), 0 for a broadcast. */
static uint8_t host_target(const tsc_codec_msg_t *msg, const tsc_can_frame_t *f)
{
    if (msg == &tsc_estop_desc) {
        return f->dlc >= 2u && f->data[1] <= TSC_NODE_ID_MAX ? f->data[1] : TSC_NODE_BROADCAST;
    }
    if (msg->sender == TSC_CODEC_SENDER_HOST && msg->per_node) {
        return (uint8_t)(f->id & TSC_CAN_NODE_MASK);
    }
    return TSC_NODE_BROADCAST;
}

int tsc_sec_mac(const uint8_t key[TSC_SEC_KEY_LEN], const tsc_can_frame_t *f, const uint8_t fresh[8],
                uint8_t mac[TSC_SEC_MAC_LEN])
{
    uint8_t m[MAC_INPUT_LEN];
    memset(m, 0, sizeof m);
    memcpy(m, "TSC1", 4u);
    m[4] = (uint8_t)f->id;
    m[5] = (uint8_t)(f->id >> 8);
    m[6] = f->dlc;
    memcpy(&m[7], f->data, f->dlc <= TSC_CAN_MAX_DLC ? f->dlc : TSC_CAN_MAX_DLC);
    memcpy(&m[15], fresh, 8u);
    uint8_t full[MAC_FULL_LEN];
    if (tsc_mac_blake2b(full, sizeof full, key, TSC_SEC_KEY_LEN, m, sizeof m) != TSC_MAC_OK) {
        return TSC_SEC_ELIB;
    }
    memcpy(mac, full, TSC_SEC_MAC_LEN);
    return TSC_SEC_OK;
}

static void fresh_of(uint32_t session, uint32_t counter, uint8_t fresh[8])
{
    put_u32(fresh, session);
    put_u32(&fresh[4], counter);
}

static void sync_fresh(const uint8_t nonce[TSC_SEC_NONCE_LEN], uint8_t challenger, uint8_t fresh[8])
{
    memcpy(fresh, nonce, TSC_SEC_NONCE_LEN);
    fresh[7] = challenger;
}

/* The key frame f of sender is under; NULL when this node does not hold it (a command aimed
 * at another robot). For the host's own unicast commands the key is derived into scratch. */
static const uint8_t *key_for(const tsc_sec_t *s, uint8_t sender, const tsc_codec_msg_t *msg,
                              const tsc_can_frame_t *f, uint8_t scratch[TSC_SEC_KEY_LEN])
{
    if (sender != TSC_SEC_HOST) {
        return s->keys.robot;
    }
    uint8_t target = msg == &tsc_auth_sync_desc ? TSC_NODE_BROADCAST : host_target(msg, f);
    if (target == TSC_NODE_BROADCAST) {
        return s->keys.host;
    }
    if (s->keys.has_fleet) {
        return derive_one(s->keys.fleet, "tsc-cmd-v1", target, scratch) == TSC_SEC_OK ? scratch : NULL;
    }
    return target == s->node ? s->keys.cmd : NULL;
}

static void write_auth(uint8_t node, uint32_t counter, const uint8_t mac[TSC_SEC_MAC_LEN], tsc_can_frame_t *out)
{
    memset(out, 0, sizeof *out);
    out->id = TSC_AUTH_ID + node;
    out->dlc = TSC_AUTH_DLC;
    out->data[0] = (uint8_t)counter;
    out->data[1] = (uint8_t)(counter >> 8);
    memcpy(&out->data[2], mac, TSC_SEC_MAC_LEN);
}

/* ---- randomness ----------------------------------------------------------------------- */

/* n (<= 64) bytes of the keyed counter generator: BLAKE2b-512 under the seed of
 * "TSC-DRBG" | block number. */
static void drbg(tsc_sec_t *s, uint8_t *out, size_t n)
{
    uint8_t m[12];
    memcpy(m, "TSC-DRBG", 8u);
    put_u32(&m[8], s->drbg_blocks++);
    uint8_t block[MAC_FULL_LEN];
    if (tsc_mac_blake2b(block, sizeof block, s->seed, sizeof s->seed, m, sizeof m) != TSC_MAC_OK) {
        memset(block, 0, sizeof block); /* only with a broken library: the MAC checks fail too */
    }
    memcpy(out, block, n);
}

static void new_session(tsc_sec_t *s)
{
    uint8_t b[4];
    drbg(s, b, sizeof b);
    s->session = get_u32(b);
    s->counter = 0u;
}

/* ---- set-up --------------------------------------------------------------------------- */

int tsc_sec_init(tsc_sec_t *s, const tsc_sec_config_t *cfg)
{
    if (s == NULL || cfg == NULL || cfg->keys == NULL || cfg->seed == NULL || cfg->peers == NULL ||
        cfg->n_peers == 0u || cfg->nonces == NULL || cfg->n_nonces < TSC_SEC_NONCES_MIN ||
        cfg->keys->node != cfg->node || cfg->node > TSC_NODE_ID_MAX ||
        (cfg->node == TSC_SEC_HOST) != cfg->keys->has_fleet) {
        return TSC_SEC_EARG;
    }
    memset(s, 0, sizeof *s);
    s->node = cfg->node;
    s->keys = *cfg->keys;
    memcpy(s->seed, cfg->seed, TSC_SEC_SEED_LEN);
    s->peers = cfg->peers;
    s->n_peers = cfg->n_peers;
    memset(s->peers, 0, s->n_peers * sizeof s->peers[0]);
    s->mine = cfg->nonces;
    s->n_mine = cfg->n_nonces;
    memset(s->mine, 0, s->n_mine * sizeof s->mine[0]);
    s->hold_ms = cfg->hold_ms != 0u ? cfg->hold_ms : TSC_SEC_DEFAULT_HOLD_MS;
    s->resync_ms = cfg->resync_ms != 0u ? cfg->resync_ms : TSC_SEC_DEFAULT_RESYNC_MS;
    s->answer_gap_ms = cfg->answer_gap_ms;
    s->challenge_all_due = true;
    new_session(s);
    return TSC_SEC_OK;
}

/* ---- sending -------------------------------------------------------------------------- */

int tsc_sec_seal(tsc_sec_t *s, const tsc_can_frame_t *f, tsc_can_frame_t out[TSC_SEC_SEAL_MAX])
{
    const tsc_codec_msg_t *msg = tsc_proto_find(f->id, f->flags);
    out[0] = *f;
    if (msg == NULL || !tsc_sec_covered(msg, f)) {
        return 1;
    }
    if (s->counter == UINT32_MAX) {
        new_session(s); /* never reached in practice: 2^32 frames; receivers re-synchronise */
    }
    uint8_t scratch[TSC_SEC_KEY_LEN];
    const uint8_t *key = key_for(s, s->node, msg, f, scratch);
    if (key == NULL) {
        return TSC_SEC_ELIB;
    }
    uint32_t c = s->counter + 1u;
    uint8_t fresh[8];
    fresh_of(s->session, c, fresh);
    uint8_t mac[TSC_SEC_MAC_LEN];
    if (tsc_sec_mac(key, f, fresh, mac) != TSC_SEC_OK) {
        return TSC_SEC_ELIB;
    }
    s->counter = c;
    write_auth(s->node, c, mac, &out[1]);
    return 2;
}

/* TSC_AUTH_SYNC answering (challenger, nonce), sealed: two frames into out. */
static int write_sync(tsc_sec_t *s, const tsc_sec_answer_t *a, tsc_can_frame_t out[2])
{
    if (s->counter == UINT32_MAX) {
        new_session(s);
    }
    uint32_t c = s->counter + 1u;
    tsc_can_frame_t *f = &out[0];
    memset(f, 0, sizeof *f);
    f->id = TSC_AUTH_SYNC_ID + s->node;
    f->dlc = TSC_AUTH_SYNC_DLC;
    put_u32(&f->data[0], s->session);
    put_u32(&f->data[4], c);
    uint8_t fresh[8];
    sync_fresh(a->nonce, a->challenger, fresh);
    uint8_t mac[TSC_SEC_MAC_LEN];
    const uint8_t *key = s->node == TSC_SEC_HOST ? s->keys.host : s->keys.robot;
    if (tsc_sec_mac(key, f, fresh, mac) != TSC_SEC_OK) {
        return TSC_SEC_ELIB;
    }
    s->counter = c;
    write_auth(s->node, c, mac, &out[1]);
    return 2;
}

/* Where a new challenge goes: an unused or expired slot, else the oldest. Earlier challenges
 * to the same target stay live: its answer to one of them may still be on the way. */
static tsc_sec_nonce_t *nonce_slot(tsc_sec_t *s)
{
    tsc_sec_nonce_t *pick = &s->mine[0];
    for (size_t i = 0u; i < s->n_mine; i++) {
        tsc_sec_nonce_t *m = &s->mine[i];
        if (!m->valid || s->now_ms - m->ms > TSC_SEC_NONCE_LIFE_MS) {
            return m;
        }
        if (s->now_ms - m->ms > s->now_ms - pick->ms) {
            pick = m;
        }
    }
    return pick;
}

static void write_challenge(tsc_sec_t *s, uint8_t target, tsc_can_frame_t *f)
{
    tsc_sec_nonce_t *n = nonce_slot(s);
    n->valid = true;
    n->target = target;
    n->ms = s->now_ms;
    drbg(s, n->nonce, sizeof n->nonce);
    memset(f, 0, sizeof *f);
    f->id = TSC_AUTH_CHALLENGE_ID + s->node;
    f->dlc = TSC_AUTH_CHALLENGE_DLC;
    f->data[0] = target;
    memcpy(&f->data[1], n->nonce, TSC_SEC_NONCE_LEN);
    s->stats.challenges_sent = sat_inc(s->stats.challenges_sent);
}

/* ---- senders -------------------------------------------------------------------------- */

static tsc_sec_peer_t *find_peer(const tsc_sec_t *s, uint8_t node)
{
    for (size_t i = 0u; i < s->n_peers; i++) {
        if (s->peers[i].in_use && s->peers[i].node == node) {
            return &s->peers[i];
        }
    }
    return NULL;
}

static bool peer_synced(const tsc_sec_peer_t *p)
{
    for (size_t i = 0u; i < TSC_SEC_SESSIONS; i++) {
        if (p->fresh[i].valid) {
            return true;
        }
    }
    return false;
}

/* A slot for a newcomer: a free one, else one never verified, else the one verified least
 * recently if that was over 3 resync periods ago (a sender still talking keeps its slot). */
static tsc_sec_peer_t *add_peer(tsc_sec_t *s, uint8_t node)
{
    tsc_sec_peer_t *pick = NULL;
    for (size_t i = 0u; i < s->n_peers && pick == NULL; i++) {
        if (!s->peers[i].in_use) {
            pick = &s->peers[i];
        }
    }
    for (size_t i = 0u; i < s->n_peers && pick == NULL; i++) {
        if (!peer_synced(&s->peers[i]) && s->peers[i].node != TSC_SEC_HOST) {
            pick = &s->peers[i];
        }
    }
    if (pick == NULL) {
        tsc_sec_peer_t *oldest = NULL;
        for (size_t i = 0u; i < s->n_peers; i++) {
            tsc_sec_peer_t *p = &s->peers[i];
            if (p->node != TSC_SEC_HOST && (oldest == NULL || s->now_ms - p->used_ms > s->now_ms - oldest->used_ms)) {
                oldest = p;
            }
        }
        if (oldest != NULL && s->now_ms - oldest->used_ms > 3u * s->resync_ms) {
            pick = oldest;
        }
    }
    if (pick != NULL) {
        memset(pick, 0, sizeof *pick);
        pick->in_use = true;
        pick->node = node;
        pick->used_ms = s->now_ms;
        if (s->all_challenged && s->now_ms - s->all_challenged_ms < s->resync_ms) {
            pick->challenged = true; /* the challenge to everyone asked it already */
            pick->challenged_ms = s->all_challenged_ms;
        }
    }
    return pick;
}

/* Whether this node acts on held frame f of sender at all (else it is dropped unverified). */
static bool relevant(const tsc_sec_t *s, uint8_t sender, const tsc_codec_msg_t *msg, const tsc_can_frame_t *f)
{
    if (sender != TSC_SEC_HOST) {
        return true;
    }
    if (s->node == TSC_SEC_HOST) {
        return msg == &tsc_auth_sync_desc; /* another host's commands are not ours to verify */
    }
    uint8_t target = host_target(msg, f);
    return msg == &tsc_auth_sync_desc || target == TSC_NODE_BROADCAST || target == s->node;
}

static int refuse(tsc_sec_t *s, int code)
{
    switch (code) {
    case TSC_SEC_EMAC: s->stats.refused_mac = sat_inc(s->stats.refused_mac); break;
    case TSC_SEC_ENOAUTH: s->stats.refused_noauth = sat_inc(s->stats.refused_noauth); break;
    case TSC_SEC_EUNSYNCED: s->stats.refused_unsynced = sat_inc(s->stats.refused_unsynced); break;
    default: s->stats.refused_full = sat_inc(s->stats.refused_full); break;
    }
    return code;
}

/* The full counter a 16-bit wire counter stands for: the smallest above last with those
 * low bits. */
static uint32_t expand_counter(uint32_t last, uint16_t wire)
{
    uint32_t c = (last & ~(uint32_t)COUNTER_WIRE_MASK) | wire;
    return c <= last ? c + COUNTER_WIRE_MASK + 1u : c;
}

/* A sync answer from p: taken (true) when it answers one of our live nonces. */
static bool take_sync(tsc_sec_t *s, tsc_sec_peer_t *p, const tsc_can_frame_t *sync, const uint8_t mac[TSC_SEC_MAC_LEN],
                      uint16_t wire_counter)
{
    uint32_t session = get_u32(&sync->data[0]);
    uint32_t counter = get_u32(&sync->data[4]);
    const uint8_t *key = p->node == TSC_SEC_HOST ? s->keys.host : s->keys.robot;
    bool ok = false;
    for (size_t i = 0u; i < s->n_mine && !ok && sync->dlc == TSC_AUTH_SYNC_DLC &&
                        (counter & COUNTER_WIRE_MASK) == wire_counter;
         i++) {
        const tsc_sec_nonce_t *n = &s->mine[i];
        if (!n->valid || s->now_ms - n->ms > TSC_SEC_NONCE_LIFE_MS ||
            (n->target != p->node && n->target != TSC_SEC_EVERYONE)) {
            continue;
        }
        uint8_t fresh[8];
        uint8_t want[TSC_SEC_MAC_LEN];
        sync_fresh(n->nonce, s->node, fresh);
        ok = tsc_sec_mac(key, sync, fresh, want) == TSC_SEC_OK && same_bytes(want, mac, TSC_SEC_MAC_LEN);
    }
    if (!ok) {
        s->stats.syncs_ignored = sat_inc(s->stats.syncs_ignored);
        return false;
    }
    s->stats.syncs_taken = sat_inc(s->stats.syncs_taken);
    size_t slot = (p->mru + 1u) % TSC_SEC_SESSIONS; /* replaces the one not verified last */
    for (size_t i = 0u; i < TSC_SEC_SESSIONS; i++) {
        if (!p->fresh[i].valid) {
            slot = i;
        }
    }
    for (size_t i = 0u; i < TSC_SEC_SESSIONS; i++) {
        if (p->fresh[i].valid && p->fresh[i].session == session) {
            slot = i; /* a session we know: the counter never goes back */
            if (counter < p->fresh[i].counter) {
                counter = p->fresh[i].counter;
            }
        }
    }
    p->fresh[slot].valid = true;
    p->fresh[slot].session = session;
    p->fresh[slot].counter = counter;
    p->mru = (uint8_t)slot;
    p->challenge_due = false;
    p->used_ms = s->now_ms;
    return true;
}

static bool is_auth(const tsc_can_frame_t *f)
{
    return (f->id & ~(uint32_t)TSC_CAN_NODE_MASK) == TSC_AUTH_ID && (f->flags & TSC_CAN_FLAG_EXT) == 0u;
}

/* Authenticator a against p's held frame f: 1 delivered, 0 nothing (a sync answer, a frame
 * not for us), negative no match (EMAC) or the sender's freshness unknown (EUNSYNCED). */
static int verify_one(tsc_sec_t *s, tsc_sec_peer_t *p, const tsc_can_frame_t *held, const tsc_can_frame_t *a,
                      tsc_can_frame_t *deliver)
{
    const tsc_codec_msg_t *msg = tsc_proto_find(held->id, held->flags);
    if (msg == NULL || !relevant(s, p->node, msg, held)) {
        return 0;
    }
    uint16_t wire = (uint16_t)(a->data[0] | (a->data[1] << 8));
    const uint8_t *mac = &a->data[2];
    if (a->dlc != TSC_AUTH_DLC) {
        return TSC_SEC_EMAC;
    }
    if (msg == &tsc_auth_sync_desc) {
        return take_sync(s, p, held, mac, wire) ? 0 : TSC_SEC_EMAC; /* not its authenticator: both wait on */
    }
    if (!peer_synced(p)) {
        p->challenge_due = true;
        return TSC_SEC_EUNSYNCED;
    }
    uint8_t scratch[TSC_SEC_KEY_LEN];
    const uint8_t *key = key_for(s, p->node, msg, held, scratch);
    for (size_t k = 0u; key != NULL && k < TSC_SEC_SESSIONS; k++) {
        size_t i = (p->mru + k) % TSC_SEC_SESSIONS;
        tsc_sec_fresh_t *fr = &p->fresh[i];
        if (!fr->valid) {
            continue;
        }
        uint32_t c = expand_counter(fr->counter, wire);
        if (c < fr->counter) {
            continue; /* the counter would wrap: only a new session goes on from here */
        }
        uint8_t fresh[8];
        uint8_t want[TSC_SEC_MAC_LEN];
        fresh_of(fr->session, c, fresh);
        if (tsc_sec_mac(key, held, fresh, want) == TSC_SEC_OK && same_bytes(want, mac, TSC_SEC_MAC_LEN)) {
            fr->counter = c;
            p->mru = (uint8_t)i;
            p->used_ms = s->now_ms;
            s->stats.verified = sat_inc(s->stats.verified);
            s->delivered_counter = c;
            *deliver = *held;
            return 1;
        }
    }
    /* forged, a copy, or a session we do not know yet: asked only when none of p's frames
     * verified for resync_ms (a restarted sender); one whose frames verify is not, or every copy
     * a bridge makes (or an attacker's frame) would start a challenge */
    p->challenge_due = p->challenge_due || s->now_ms - p->used_ms >= s->resync_ms;
    return TSC_SEC_EMAC;
}

/* Whether held entry h of p is a frame of its own that this node acts on (and so must count
 * if dropped unverified). */
static bool held_counts(const tsc_sec_t *s, const tsc_sec_peer_t *p, const tsc_sec_held_t *h)
{
    if (!h->used || is_auth(&h->frame)) {
        return false;
    }
    const tsc_codec_msg_t *msg = tsc_proto_find(h->frame.id, h->frame.flags);
    return msg != NULL && msg != &tsc_auth_sync_desc && relevant(s, p->node, msg, &h->frame);
}

/* Removes held entry k of p (the entries after it move up). */
static void remove_held(tsc_sec_peer_t *p, size_t k)
{
    for (size_t j = k; j + 1u < TSC_SEC_HELD; j++) {
        p->held[j] = p->held[j + 1u];
    }
    p->held[TSC_SEC_HELD - 1u].used = false;
}

/* Drops held entry k of p unmatched: a frame that counts is refused (a bad MAC if an
 * authenticator failed on it, else none came); an authenticator is an orphan. */
static int drop_held(tsc_sec_t *s, tsc_sec_peer_t *p, size_t k)
{
    tsc_sec_held_t *h = &p->held[k];
    int rc = 0;
    if (held_counts(s, p, h)) {
        rc = refuse(s, h->tried ? TSC_SEC_EMAC : TSC_SEC_ENOAUTH);
    } else if (h->used && is_auth(&h->frame)) {
        s->stats.orphans = sat_inc(s->stats.orphans);
    }
    remove_held(p, k);
    return rc;
}

/* Drops p's entries held longer than hold_ms. */
static void expire(tsc_sec_t *s, tsc_sec_peer_t *p)
{
    for (size_t k = TSC_SEC_HELD; k-- > 0u;) {
        if (p->held[k].used && s->now_ms - p->held[k].ms > s->hold_ms) {
            (void)drop_held(s, p, k);
        }
    }
}

static bool is_sync(const tsc_sec_peer_t *p, const tsc_can_frame_t *f)
{
    return f->id == TSC_AUTH_SYNC_ID + p->node && (f->flags & TSC_CAN_FLAG_EXT) == 0u;
}

/* What a held entry (or a frame to hold) is. */
typedef enum { HELD_FREE, HELD_SYNC, HELD_AUTH, HELD_FRAME } held_kind_t;

static held_kind_t kind_of(const tsc_sec_peer_t *p, const tsc_can_frame_t *f)
{
    return is_sync(p, f) ? HELD_SYNC : is_auth(f) ? HELD_AUTH : HELD_FRAME;
}

/* The slot of p's oldest held entry of a kind; TSC_SEC_HELD if none. */
static size_t find_held(const tsc_sec_peer_t *p, held_kind_t kind)
{
    size_t at = TSC_SEC_HELD;
    for (size_t k = 0u; k < TSC_SEC_HELD; k++) {
        const tsc_sec_held_t *h = &p->held[k];
        if ((h->used ? kind_of(p, &h->frame) : HELD_FREE) == kind) {
            at = k;
        }
    }
    return at;
}

/* Holds f (a covered frame, or an authenticator that matched nothing held) as p's newest
 * entry, in a free slot or over a less useful entry: a frame to act on pushes out a sync
 * answer (most answer other nodes' challenges), else the authenticator, else the oldest
 * frame; an authenticator only takes a free slot or replaces the older one, so it (or a
 * forged one) never displaces a frame; a sync answer takes a free slot, an older answer's, or
 * that of a frame an authenticator already failed on (after a sender restarts, its new
 * session's frames fill the slots until its answer gets in). At most one authenticator
 * is held per sender, which bounds the MACs a frame costs. */
static int hold(tsc_sec_t *s, tsc_sec_peer_t *p, const tsc_can_frame_t *f, bool tried)
{
    const held_kind_t kind = kind_of(p, f);
    size_t slot = kind == HELD_AUTH ? find_held(p, HELD_AUTH) : TSC_SEC_HELD;
    if (slot == TSC_SEC_HELD) {
        slot = find_held(p, HELD_FREE);
    }
    if (slot == TSC_SEC_HELD && kind == HELD_SYNC) {
        slot = find_held(p, HELD_SYNC);
    }
    for (size_t k = 0u; slot == TSC_SEC_HELD && kind == HELD_SYNC && k < TSC_SEC_HELD; k++) {
        if (p->held[k].tried) {
            slot = k; /* a frame an authenticator failed on: likely of a session we do not know */
        }
    }
    if (slot == TSC_SEC_HELD && kind == HELD_FRAME) {
        slot = find_held(p, HELD_SYNC);
        slot = slot != TSC_SEC_HELD ? slot : find_held(p, HELD_AUTH);
        slot = slot != TSC_SEC_HELD ? slot : TSC_SEC_HELD - 1u;
    }
    if (slot == TSC_SEC_HELD) {
        s->stats.orphans = kind == HELD_AUTH ? sat_inc(s->stats.orphans) : s->stats.orphans;
        return 0;
    }
    int rc = drop_held(s, p, slot);
    for (size_t k = TSC_SEC_HELD - 1u; k > 0u; k--) {
        p->held[k] = p->held[k - 1u];
    }
    p->held[0].used = true;
    p->held[0].tried = tried;
    p->held[0].frame = *f;
    p->held[0].ms = s->now_ms;
    return rc;
}

/* Authenticator a on frame f of p: as verify_one, an unsynchronised sender's frame refused. */
static int pair(tsc_sec_t *s, tsc_sec_peer_t *p, const tsc_can_frame_t *f, const tsc_can_frame_t *a,
                tsc_can_frame_t *deliver)
{
    int rc = verify_one(s, p, f, a, deliver);
    return rc == TSC_SEC_EUNSYNCED ? refuse(s, rc) : rc;
}

/* An authenticator from p: tried on p's held frames, newest first. The frame it verifies is
 * delivered and released; frames held beside it wait for their own (a bridge may reorder
 * frames). One that verifies none is kept a while (its frame may still come), and the frames
 * it failed on are refused as bad MACs if their own never comes. */
static int on_auth(tsc_sec_t *s, tsc_sec_peer_t *p, const tsc_can_frame_t *a, tsc_can_frame_t *deliver)
{
    for (size_t k = 0u; k < TSC_SEC_HELD;) {
        tsc_sec_held_t *h = &p->held[k];
        if (!h->used || is_auth(&h->frame)) {
            k++;
            continue;
        }
        int rc = pair(s, p, &h->frame, a, deliver);
        if (rc != TSC_SEC_EMAC) {
            remove_held(p, k); /* delivered, a sync answer taken, or refused and counted */
            return rc;
        }
        if (is_sync(p, &h->frame)) {
            remove_held(p, k); /* a sync answer to another node's challenge, most likely: not kept */
            continue;
        }
        h->tried = true;
        k++;
    }
    return hold(s, p, a, false);
}

/* A covered frame from p: verified by an authenticator held from before it (the two came
 * reordered), else held for its own. */
static int on_covered(tsc_sec_t *s, tsc_sec_peer_t *p, const tsc_can_frame_t *f, tsc_can_frame_t *deliver)
{
    const tsc_codec_msg_t *msg = tsc_proto_find(f->id, f->flags);
    if (!peer_synced(p) && !is_sync(p, f) && msg != NULL && relevant(s, p->node, msg, f)) {
        p->challenge_due = true; /* refused at once: holding it would only keep a sync answer out */
        return refuse(s, TSC_SEC_EUNSYNCED);
    }
    for (size_t k = 0u; msg != NULL && relevant(s, p->node, msg, f) && k < TSC_SEC_HELD; k++) {
        tsc_sec_held_t *h = &p->held[k];
        if (h->used && is_auth(&h->frame)) {
            int rc = pair(s, p, f, &h->frame, deliver);
            if (rc != TSC_SEC_EMAC) {
                remove_held(p, k);
                return rc;
            }
            return hold(s, p, f, true); /* at most one authenticator is held per sender */
        }
    }
    return hold(s, p, f, false);
}

static void on_challenge(tsc_sec_t *s, uint8_t challenger, const tsc_can_frame_t *f)
{
    s->stats.challenges_heard = sat_inc(s->stats.challenges_heard);
    if (f->dlc != TSC_AUTH_CHALLENGE_DLC || challenger == s->node ||
        (f->data[0] != s->node && f->data[0] != TSC_SEC_EVERYONE)) {
        return;
    }
    tsc_sec_answer_t *slot = NULL;
    for (size_t i = 0u; i < TSC_SEC_ANSWERS; i++) {
        tsc_sec_answer_t *a = &s->answers[i];
        if (a->valid && a->challenger == challenger) {
            slot = a; /* one answer per challenger: to its latest nonce */
            break;
        }
        if (!a->valid && slot == NULL) {
            slot = a;
        }
    }
    if (slot != NULL) {
        slot->valid = true;
        slot->challenger = challenger;
        memcpy(slot->nonce, &f->data[1], TSC_SEC_NONCE_LEN);
    }
    /* A challenger we cannot verify, or none of whose frames verified for resync_ms (it may
     * have restarted in a new session), is asked back (at most once per resync_ms). One whose
     * frames verify is not: asking back every challenger made two synced nodes challenge each
     * other for ever. */
    tsc_sec_peer_t *p = find_peer(s, challenger);
    if (p == NULL) {
        p = add_peer(s, challenger);
    }
    if (p != NULL && (!peer_synced(p) || s->now_ms - p->used_ms >= s->resync_ms)) {
        p->challenge_due = true;
    }
}

int tsc_sec_rx(tsc_sec_t *s, uint64_t now_us, const tsc_can_frame_t *f, tsc_can_frame_t *deliver)
{
    s->now_ms = (uint32_t)(now_us / 1000u);
    const tsc_codec_msg_t *msg = tsc_proto_find(f->id, f->flags);
    if (msg == NULL) {
        return 0;
    }
    uint8_t sender = tsc_sec_sender(msg, f);
    if (msg == &tsc_auth_challenge_desc) {
        on_challenge(s, sender, f);
        return 0;
    }
    if (sender == s->node && !(s->node == TSC_SEC_HOST && msg->sender == TSC_CODEC_SENDER_HOST)) {
        return 0; /* another station using our own id (robots refuse to start on a busy id) */
    }
    if (msg == &tsc_auth_desc) {
        tsc_sec_peer_t *p = find_peer(s, sender);
        if (p == NULL) {
            p = add_peer(s, sender); /* its frame may come next: the two can arrive reordered */
        }
        if (p == NULL) {
            s->stats.orphans = sat_inc(s->stats.orphans);
            return 0;
        }
        expire(s, p);
        return on_auth(s, p, f, deliver);
    }
    if (!tsc_sec_covered(msg, f) ||
        (s->node == TSC_SEC_HOST && sender == TSC_SEC_HOST && msg != &tsc_auth_sync_desc)) {
        /* open (a STOP), or another host program's (the dispatcher only notes those) */
        s->delivered_counter = 0u;
        *deliver = *f;
        return 1;
    }
    tsc_sec_peer_t *p = find_peer(s, sender);
    if (p == NULL) {
        p = add_peer(s, sender);
        if (p == NULL) {
            return relevant(s, sender, msg, f) ? refuse(s, TSC_SEC_EFULL) : 0;
        }
        p->challenge_due = msg != &tsc_auth_sync_desc;
    }
    expire(s, p);
    return on_covered(s, p, f, deliver);
}

/* ---- time ----------------------------------------------------------------------------- */

size_t tsc_sec_poll(tsc_sec_t *s, uint64_t now_us, tsc_can_frame_t *out, size_t cap)
{
    s->now_ms = (uint32_t)(now_us / 1000u);
    size_t n = 0u;
    for (size_t i = 0u; i < s->n_peers; i++) {
        if (s->peers[i].in_use) {
            expire(s, &s->peers[i]);
        }
    }
    if (s->challenge_all_due && n < cap) {
        write_challenge(s, TSC_SEC_EVERYONE, &out[n++]);
        s->challenge_all_due = false;
        s->all_challenged = true;
        s->all_challenged_ms = s->now_ms;
        for (size_t i = 0u; i < s->n_peers; i++) {
            s->peers[i].challenged = true; /* everyone was just asked */
            s->peers[i].challenged_ms = s->now_ms;
        }
    }
    size_t challenges = 0u;
    for (size_t i = 0u; i < s->n_peers && n < cap && challenges < 2u; i++) {
        tsc_sec_peer_t *p = &s->peers[i];
        if (p->in_use && p->challenge_due && (!p->challenged || s->now_ms - p->challenged_ms >= s->resync_ms)) {
            write_challenge(s, p->node, &out[n++]);
            p->challenged = true;
            p->challenged_ms = s->now_ms;
            p->challenge_due = false;
            challenges++;
        }
    }
    for (size_t i = 0u; i < TSC_SEC_ANSWERS && n + 2u <= cap; i++) {
        tsc_sec_answer_t *a = &s->answers[i];
        if (!a->valid) {
            continue;
        }
        if (s->answer_gap_ms != 0u && s->answered && s->now_ms - s->answered_ms < s->answer_gap_ms) {
            break;
        }
        if (write_sync(s, a, &out[n]) == 2) {
            n += 2u;
            s->stats.syncs_sent = sat_inc(s->stats.syncs_sent);
        }
        a->valid = false;
        s->answered = true;
        s->answered_ms = s->now_ms;
        if (s->answer_gap_ms != 0u) {
            break;
        }
    }
    return n;
}

void tsc_sec_challenge(tsc_sec_t *s, uint8_t target)
{
    if (target == TSC_SEC_EVERYONE) {
        s->challenge_all_due = true;
        return;
    }
    tsc_sec_peer_t *p = find_peer(s, target);
    if (p == NULL) {
        p = add_peer(s, target);
    }
    if (p != NULL) {
        p->challenge_due = true;
    }
}

uint32_t tsc_sec_refused(const tsc_sec_t *s)
{
    uint64_t sum = (uint64_t)s->stats.refused_mac + s->stats.refused_noauth + s->stats.refused_unsynced +
                   s->stats.refused_full;
    return sum > UINT32_MAX ? UINT32_MAX : (uint32_t)sum;
}

bool tsc_sec_synced(const tsc_sec_t *s, uint8_t sender)
{
    const tsc_sec_peer_t *p = find_peer(s, sender);
    return p != NULL && peer_synced(p);
}

const char *tsc_sec_strerror(int code)
{
    switch (code) {
    case TSC_SEC_OK: return "ok";
    case TSC_SEC_EARG: return "bad argument";
    case TSC_SEC_EMAC: return "authenticator does not verify (forged, replayed, corrupted or wrong key)";
    case TSC_SEC_ENOAUTH: return "no authenticator in time";
    case TSC_SEC_EUNSYNCED: return "sender's freshness not known yet";
    case TSC_SEC_EFULL: return "no room for another sender";
    case TSC_SEC_EKEY: return "not a key: 64 hex digits on one line";
    case TSC_SEC_ELIB: return "MAC library failure";
    default: return "unknown error";
    }
}
