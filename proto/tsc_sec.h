/* Authenticated frames on the fleet bus, in the spirit of AUTOSAR SecOC: a freshness value
 * per sender and a truncated MAC, carried in an authenticator frame (TSC_AUTH) that follows
 * the frame it covers. The threat model, the key hierarchy and the bus cost are in the root
 * README ("Security") and proto/README.md; this header is the contract.
 *
 * Frames. Which messages are covered is the DBC's TSC_Auth attribute (tsc_codec_msg_t.auth):
 * every host command and heartbeat, all robot telemetry, and TSC_AUTH_SYNC; a TSC_ESTOP STOP
 * is open to anyone, its CLEAR is covered. A covered frame F from sender X (0 = the host,
 * n = robot n) is followed by TSC_AUTH from X: Counter = the 16 low bits of X's counter c,
 * Mac = the first 48 bits of keyed BLAKE2b-512 (tsc_mac.h) over
 *     "TSC1" | id (2 bytes, LE) | DLC | payload (8 bytes, zero-padded) | S (4, LE) | c (4, LE)
 * where (S, c) is X's freshness value: S a random session id drawn at start, c counting every
 * frame X covers from 1. A receiver acts on F only once its authenticator verified, with a
 * counter above the last one it accepted from X in that session: counters only go forward,
 * so a pair overtaken by a later pair of its sender is refused like a lost one (a delayed old
 * command never takes effect after a newer one). The receiver holds up to TSC_SEC_HELD
 * entries per sender for at most hold_ms: covered frames waiting for their authenticator,
 * and at most one authenticator waiting for its frame (a bridge between bus segments may
 * deliver the two reordered, or other frames between them). An authenticator is tried on the
 * held frames, newest first; the one it verifies is delivered, the others wait for their own.
 * A frame that leaves unverified (its wait over, or pushed out by a newer frame) is refused
 * once: as a bad MAC if an authenticator failed on it, else as missing. A held authenticator
 * never pushes out a frame, so a forged one displaces nothing.
 *
 * Freshness re-synchronisation. A receiver that cannot verify a sender (it has just started,
 * or the sender restarted with a new session) sends TSC_AUTH_CHALLENGE with a fresh 56-bit
 * nonce, at most once per resync_ms per sender; the sender answers with TSC_AUTH_SYNC (its
 * S and c), whose authenticator covers the challenger's nonce and node id instead of a
 * freshness value. Only an answer to one of its own recent nonces is taken, so a recorded
 * answer can never re-open an old session. Every node challenges everyone once at start,
 * and challenges back a challenger it cannot verify, or none of whose frames verified for
 * resync_ms (one that restarted speaks in a new session); a frame that fails to verify makes
 * its sender challenged only then too, so copies and forgeries start no challenges.
 * Answers are rate-limited (answer_gap_ms); a node keeps TSC_SEC_SESSIONS sessions per
 * sender (two host programs on one bus: the dispatcher and tsc-send).
 *
 * Keys (tsc_sec_derive): from the fleet key K, K_host (host broadcasts and the host's sync
 * answers), K_robot (every robot's frames, which the host and every peer verify) and
 * K_cmd(n) (host commands aimed at robot n: per-node id n, or a CLEAR with TargetNode n).
 * A robot holds K_host, K_robot and its own K_cmd(n); the host holds K.
 *
 * Randomness: the session id and the nonces come from a BLAKE2b-keyed counter generator
 * over a 32-byte seed the caller draws from the platform's random source at start.
 * Pure C99: no heap, no stdio, no clock; caller-owned storage; every call is bounded.
 */
#ifndef TSC_SEC_H
#define TSC_SEC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tsc_codec.h"

#define TSC_SEC_KEY_LEN 32u
#define TSC_SEC_KEY_HEX_LEN 64u        /* a key file holds 64 hex digits on one line */
#define TSC_SEC_MAC_LEN 6u             /* MAC bytes on the wire: 48 bits */
#define TSC_SEC_NONCE_LEN 7u           /* challenge nonce: 56 bits */
#define TSC_SEC_SEED_LEN 32u
#define TSC_SEC_HOST 0u                /* the host's node id as a sender */
#define TSC_SEC_EVERYONE 255u          /* TSC_AUTH_CHALLENGE.Target: every node */
#define TSC_SEC_SESSIONS 2u            /* sessions kept per sender */
#define TSC_SEC_HELD 2u                /* entries held per sender: frames and at most one
                                          authenticator, each waiting for its match */
#define TSC_SEC_NONCES_MIN 2u          /* own challenges kept at least (tsc_sec_config_t.nonces) */
#define TSC_SEC_ANSWERS 8u             /* challenges queued for an answer */
#define TSC_SEC_SEAL_MAX 2u            /* frames tsc_sec_seal writes */
#define TSC_SEC_POLL_MAX 5u            /* frames one tsc_sec_poll writes at most (robots) */
#define TSC_SEC_NONCE_LIFE_MS 2000u    /* an answer later than this is not taken */
#define TSC_SEC_DEFAULT_HOLD_MS 250u
#define TSC_SEC_DEFAULT_RESYNC_MS 1000u

typedef enum {
    TSC_SEC_OK = 0,
    TSC_SEC_EARG = -1,      /* bad argument or configuration */
    TSC_SEC_EMAC = -2,      /* the authenticator does not verify: forged, replayed, corrupted, wrong key */
    TSC_SEC_ENOAUTH = -3,   /* a covered frame whose authenticator did not follow in time */
    TSC_SEC_EUNSYNCED = -4, /* the sender's freshness is unknown yet (a challenge goes out) */
    TSC_SEC_EFULL = -5,     /* no room to track one more sender */
    TSC_SEC_EKEY = -6,      /* key text is not 64 hex digits on one line */
    TSC_SEC_ELIB = -7       /* the MAC library failed */
} tsc_sec_err_t;

typedef struct {
    uint8_t node;                      /* 0: the host's keys; 1..127: robot node's */
    bool has_fleet;                    /* the host: fleet holds K and K_cmd is derived per frame */
    uint8_t fleet[TSC_SEC_KEY_LEN];
    uint8_t host[TSC_SEC_KEY_LEN];     /* K_host */
    uint8_t robot[TSC_SEC_KEY_LEN];    /* K_robot */
    uint8_t cmd[TSC_SEC_KEY_LEN];      /* robots: K_cmd(node) */
} tsc_sec_keys_t;

/* A sender's freshness as this node knows it. */
typedef struct {
    bool valid;
    uint32_t session;
    uint32_t counter;                  /* the last accepted */
} tsc_sec_fresh_t;

/* A covered frame waiting for its authenticator. */
/* A covered frame waiting for its authenticator, or an authenticator for its frame. */
typedef struct {
    bool used;
    bool tried;                        /* a frame an authenticator failed on */
    tsc_can_frame_t frame;
    uint32_t ms;
} tsc_sec_held_t;

/* One sender this node hears (caller-owned array, tsc_sec_config_t.peers). */
typedef struct {
    bool in_use;
    uint8_t node;                      /* 0: the host */
    uint8_t mru;                       /* fresh[mru] verified last */
    bool challenge_due;
    bool challenged;                   /* challenged_ms is set */
    tsc_sec_fresh_t fresh[TSC_SEC_SESSIONS];
    tsc_sec_held_t held[TSC_SEC_HELD]; /* [0] the newest: frames, and at most one authenticator */
    uint32_t challenged_ms;
    uint32_t used_ms;                  /* last verified (which sender to drop for a newcomer) */
} tsc_sec_peer_t;

typedef struct {
    bool valid;
    uint8_t target;
    uint8_t nonce[TSC_SEC_NONCE_LEN];
    uint32_t ms;
} tsc_sec_nonce_t;

typedef struct {
    bool valid;
    uint8_t challenger;
    uint8_t nonce[TSC_SEC_NONCE_LEN];
} tsc_sec_answer_t;

/* Counters, saturating at UINT32_MAX. refused_* are frames refused (never acted on). */
typedef struct {
    uint32_t verified;
    uint32_t refused_mac;
    uint32_t refused_noauth;
    uint32_t refused_unsynced;
    uint32_t refused_full;
    uint32_t orphans;                  /* authenticators with nothing to cover (not a refusal) */
    uint32_t challenges_sent;
    uint32_t challenges_heard;
    uint32_t syncs_sent;
    uint32_t syncs_taken;
    uint32_t syncs_ignored;            /* answers to others' challenges, or not verifying */
} tsc_sec_stats_t;

typedef struct {
    uint8_t node;                      /* this node: 0 the host, 1..127 a robot */
    const tsc_sec_keys_t *keys;        /* copied; keys->node must equal node */
    const uint8_t *seed;               /* TSC_SEC_SEED_LEN random bytes from the platform */
    tsc_sec_peer_t *peers;             /* storage for the senders heard (>= 1) */
    size_t n_peers;
    tsc_sec_nonce_t *nonces;           /* storage for own challenges (>= TSC_SEC_NONCES_MIN), each
                                          live TSC_SEC_NONCE_LIFE_MS: a host syncing N robots at once
                                          wants about 2 N (a challenge per robot per resync_ms) */
    size_t n_nonces;
    uint32_t hold_ms;                  /* 0: TSC_SEC_DEFAULT_HOLD_MS */
    uint32_t resync_ms;                /* 0: TSC_SEC_DEFAULT_RESYNC_MS */
    uint32_t answer_gap_ms;            /* 0: every queued answer in one poll (the host) */
} tsc_sec_config_t;

typedef struct {
    uint8_t node;
    tsc_sec_keys_t keys;
    uint8_t seed[TSC_SEC_SEED_LEN];
    uint32_t drbg_blocks;
    uint32_t session;                  /* own freshness value */
    uint32_t counter;                  /* the last one used */
    tsc_sec_peer_t *peers;
    size_t n_peers;
    uint32_t hold_ms, resync_ms, answer_gap_ms;
    tsc_sec_nonce_t *mine;
    size_t n_mine;
    tsc_sec_answer_t answers[TSC_SEC_ANSWERS];
    bool answered;                     /* answered_ms is set */
    uint32_t answered_ms;
    bool challenge_all_due;
    bool all_challenged;               /* all_challenged_ms is set */
    uint32_t all_challenged_ms;
    uint32_t now_ms;
    uint32_t delivered_counter;        /* freshness counter of the frame tsc_sec_rx delivered last,
                                          0 for an open frame (what TSC_ACK.Counter echoes) */
    tsc_sec_stats_t stats;
} tsc_sec_t;

/* Parses a key file's text: 64 hex digits, then optionally one newline (LF or CRLF) and
 * nothing else. Returns TSC_SEC_OK (key written) or TSC_SEC_EKEY with *bad_at the 0-based
 * offset of the first offending character (key untouched). */
int tsc_sec_parse_key(const char *text, size_t len, uint8_t key[TSC_SEC_KEY_LEN], size_t *bad_at);

/* The keys node needs, derived from the fleet key: node 0, the host's (the fleet key kept);
 * 1..127, a robot's provisioning set (no fleet key). Each is BLAKE2b-256 keyed with the
 * fleet key over "tsc-host-v1", "tsc-robot-v1" or "tsc-cmd-v1" followed by the node id.
 * Returns TSC_SEC_OK, TSC_SEC_EARG (node > 127) or TSC_SEC_ELIB. */
int tsc_sec_derive(const uint8_t fleet[TSC_SEC_KEY_LEN], uint8_t node, tsc_sec_keys_t *keys);

/* Starts the engine: a new session from the seed, counter 0, a challenge to everyone due.
 * Returns TSC_SEC_OK or TSC_SEC_EARG (nothing set up). */
int tsc_sec_init(tsc_sec_t *s, const tsc_sec_config_t *cfg);

/* Frame f as it goes on the bus: out[0] = f and, when f is covered, out[1] its
 * authenticator (the counter advances). Returns the count (1 or 2) or a negative code.
 * Cost: one MAC (two on the host for a frame aimed at one robot: K_cmd is derived). */
int tsc_sec_seal(tsc_sec_t *s, const tsc_can_frame_t *f, tsc_can_frame_t out[TSC_SEC_SEAL_MAX]);

/* One received frame at now_us (monotonic). Returns 1 with *deliver set when a frame is to
 * be acted on: an open frame (f itself), or a covered frame that f and a held authenticator
 * (or f and a held frame) verify. 0: nothing to act on (f held for its match, a challenge or
 * sync handled, a frame for another node). Negative: a frame was refused now (from a sender
 * whose freshness is unknown, or one pushed out by f) with the reason; refusals at the end of
 * a wait happen in tsc_sec_poll; all are counted in stats. Cost: at most TSC_SEC_HELD x
 * TSC_SEC_SESSIONS MACs (n_nonces for a sync answer). */
int tsc_sec_rx(tsc_sec_t *s, uint64_t now_us, const tsc_can_frame_t *f, tsc_can_frame_t *deliver);

/* Time passes: refuses held frames whose authenticator is late, and writes the challenges
 * and sync answers due into out[0..cap). Returns the count. Call it at least every
 * hold_ms / 2. Cost: O(n_peers) plus one MAC per answer. */
size_t tsc_sec_poll(tsc_sec_t *s, uint64_t now_us, tsc_can_frame_t *out, size_t cap);

/* Asks target (0 the host, 1..127 a robot, TSC_SEC_EVERYONE) for its freshness at the next
 * poll (for a target with a slot, within resync_ms of the last challenge). */
void tsc_sec_challenge(tsc_sec_t *s, uint8_t target);

/* Refused frames so far (the sum of stats.refused_*). */
uint32_t tsc_sec_refused(const tsc_sec_t *s);

/* True when sender (0 the host) has a verified freshness value here. */
bool tsc_sec_synced(const tsc_sec_t *s, uint8_t sender);

/* The sender of a frame of message msg: the host (TSC_SEC_HOST) or the robot's node id. */
uint8_t tsc_sec_sender(const tsc_codec_msg_t *msg, const tsc_can_frame_t *f);

/* Whether frame f of message msg must be followed by an authenticator. */
bool tsc_sec_covered(const tsc_codec_msg_t *msg, const tsc_can_frame_t *f);

/* The MAC of frame f under key with freshness bytes fresh (8): what TSC_AUTH carries.
 * Returns TSC_SEC_OK or TSC_SEC_ELIB. Exposed for the test vectors. */
int tsc_sec_mac(const uint8_t key[TSC_SEC_KEY_LEN], const tsc_can_frame_t *f, const uint8_t fresh[8],
                uint8_t mac[TSC_SEC_MAC_LEN]);

const char *tsc_sec_strerror(int code);

#endif
