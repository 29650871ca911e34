/* One robot's command channel: ESTOP CLEAR, configuration pages, waypoints.
 *
 * Stop-and-wait: one command is in flight at a time, in this order of priority: a pending
 * CLEAR, then the lowest configuration page not yet acknowledged, then the first waypoint
 * of the current epoch not yet acknowledged. A command is retransmitted when no matching
 * answer came within the retransmission timeout, which starts at rto_min_ms and doubles on
 * every retransmission (and on every nack that asks for a retry) up to rto_max_ms; an
 * accepted answer resets it. Waypoints go out in seq order from 0 (the robot's queue rules,
 * firmware/core/tsc_wpq.h), so the robot never sees a gap unless a frame was lost, and then
 * it answers OUT_OF_ORDER and the channel rewinds to seq 0 (already queued seqs come back
 * DUPLICATE, which counts as accepted).
 *
 * Answers (TSC_ACK for CLEAR and pages, TSC_WAYPOINT_ACK for waypoints) match the command in
 * flight only: function and page, or epoch and seq. Anything else (late duplicates of an
 * earlier answer) is ignored. Times are the caller's clock in microseconds (simulated time
 * in tsc-dispatch). Pure: no I/O, no clock, no allocation.
 */
#ifndef TSC_DISPATCH_LINK_H
#define TSC_DISPATCH_LINK_H

#include <stdbool.h>
#include <stdint.h>

#include "dispatch/tsc_dispatch_err.h"
#include "tsc_proto.h"

#define TSC_DISPATCH_LINK_PAGES 5u     /* TSC_CONFIG pages 0..4 */
#define TSC_DISPATCH_LINK_WP_MAX 128u  /* seq is 7 bits: 0..127 per epoch */

typedef struct {
    uint8_t seq;
    bool final;
    bool sent;       /* transmitted at least once */
    double x_m;
    double y_m;
} tsc_dispatch_wp_t;

/* What an answer did to the channel: the non-negative outcome tsc_dispatch_link_on_ack and
 * tsc_dispatch_link_on_waypoint_ack return (an answer is data, never a failure of the call). */
typedef enum {
    TSC_DISPATCH_LINK_IGNORED = 0,  /* matches nothing in flight */
    TSC_DISPATCH_LINK_ACCEPTED,     /* OK or DUPLICATE: the command is done */
    TSC_DISPATCH_LINK_RETRY,        /* BUSY, NOT_READY, QUEUE_FULL: resent after the backoff */
    TSC_DISPATCH_LINK_REWOUND,      /* OUT_OF_ORDER: waypoints resent from seq 0 */
    TSC_DISPATCH_LINK_STALE,        /* STALE_EPOCH: the robot holds a newer epoch; waypoints dropped */
    TSC_DISPATCH_LINK_REFUSED       /* any other refusal: the command is dropped */
} tsc_dispatch_link_outcome_t;

/* What the command in flight is. */
typedef enum {
    TSC_DISPATCH_LINK_NONE = 0,
    TSC_DISPATCH_LINK_CLEAR,
    TSC_DISPATCH_LINK_CONFIG,
    TSC_DISPATCH_LINK_WAYPOINT
} tsc_dispatch_link_kind_t;

/* A transmission produced by tsc_dispatch_link_poll. */
typedef struct {
    tsc_can_frame_t frame;
    tsc_dispatch_link_kind_t kind;
    uint8_t page;        /* CONFIG */
    uint8_t seq;         /* WAYPOINT */
    bool first;          /* first transmission of this command (not a retransmission) */
    bool encode_failed;  /* the command could not be encoded and was dropped (no frame) */
} tsc_dispatch_link_tx_t;

typedef struct {
    uint8_t node;
    uint32_t rto_min_ms;
    uint32_t rto_max_ms;
    /* work still to do */
    bool clear_pending;
    uint8_t pages_pending;   /* bit p: page p not yet acknowledged */
    tsc_config_msg_t pages[TSC_DISPATCH_LINK_PAGES];
    bool have_epoch;
    uint16_t epoch;
    tsc_dispatch_wp_t wp[TSC_DISPATCH_LINK_WP_MAX];
    uint8_t n_wp;            /* waypoints of the epoch, acknowledged or not */
    uint8_t n_acked;         /* wp[0..n_acked-1] are acknowledged */
    /* the command in flight */
    tsc_dispatch_link_kind_t sent_kind; /* NONE until the current command is first sent */
    uint8_t sent_key;        /* its page or seq */
    uint64_t due_us;         /* next (re)transmission */
    uint32_t rto_ms;
    uint32_t tries;          /* transmissions of the current command */
    /* counters */
    uint32_t transmissions;
    uint32_t retransmissions;
    uint32_t nacks;
    uint8_t last_result;     /* TSC_WIRE_RESULT_* of the last answer that matched */
    uint8_t last_bad_signal;
} tsc_dispatch_link_t;

/* Empty channel for node (1..127). rto_min_ms >= 1, rto_max_ms >= rto_min_ms. */
void tsc_dispatch_link_init(tsc_dispatch_link_t *l, uint8_t node, uint32_t rto_min_ms, uint32_t rto_max_ms);

/* Queue an ESTOP CLEAR for this node (TSC_ESTOP with TargetNode = node). */
void tsc_dispatch_link_clear_estop(tsc_dispatch_link_t *l);

/* Queue every configuration page (pages[p].page must be p). Pages already pending are
 * replaced. */
void tsc_dispatch_link_configure(tsc_dispatch_link_t *l, const tsc_config_msg_t pages[TSC_DISPATCH_LINK_PAGES]);

/* Start a new epoch: every waypoint of the previous one is dropped, acknowledged or not. */
void tsc_dispatch_link_new_epoch(tsc_dispatch_link_t *l, uint16_t epoch);

/* Append a waypoint to the current epoch. Returns its seq (>= 0), or TSC_DISPATCH_EFULL if
 * there is no epoch, the epoch already has its final waypoint, or seq 127 is used. */
int tsc_dispatch_link_push(tsc_dispatch_link_t *l, bool final, double x_m, double y_m);

/* Drop all pending work (the robot is lost or excluded). Counters stay. */
void tsc_dispatch_link_cancel(tsc_dispatch_link_t *l);

/* True while a CLEAR or a configuration page is still to be acknowledged. */
bool tsc_dispatch_link_configuring(const tsc_dispatch_link_t *l);

/* True when every waypoint of the epoch is acknowledged (and there is at least one). */
bool tsc_dispatch_link_all_acked(const tsc_dispatch_link_t *l);

/* The command to transmit at now_us, if one is due: the first transmission of the next
 * command, or a retransmission after its timeout. Returns true and fills *tx when a frame
 * must go out (or, with tx->encode_failed, when a command was dropped). Call it again until
 * it returns false. Cost O(1). */
bool tsc_dispatch_link_poll(tsc_dispatch_link_t *l, uint64_t now_us, tsc_dispatch_link_tx_t *tx);

/* Earliest time poll has something to do, UINT64_MAX if nothing is pending. */
uint64_t tsc_dispatch_link_next_due(const tsc_dispatch_link_t *l);

/* A TSC_ACK from this node (CLEAR and configuration answers). Returns its
 * tsc_dispatch_link_outcome_t (never negative). */
int tsc_dispatch_link_on_ack(tsc_dispatch_link_t *l, uint64_t now_us, const tsc_ack_msg_t *ack);

/* A TSC_WAYPOINT_ACK from this node. Returns its tsc_dispatch_link_outcome_t (never
 * negative). */
int tsc_dispatch_link_on_waypoint_ack(tsc_dispatch_link_t *l, uint64_t now_us, const tsc_waypoint_ack_msg_t *ack);

#endif
