/* Bounded waypoint queue with plan epochs and sequence numbers.
 *
 * Rules (what the host may rely on):
 *   - Epochs compare in 16-bit serial arithmetic: e is newer than cur if (int16_t)(e - cur) > 0.
 *   - A waypoint of the current epoch with seq == next expected seq is queued (0), unless the
 *     queue is full (EFULL) or the epoch's final waypoint was already queued (EAFTER_FINAL).
 *   - seq below the next expected one: EDUPLICATE (acknowledged, ignored: never executed twice).
 *   - seq above it: EOUT_OF_ORDER (a gap; the host retransmits).
 *   - An older epoch: ESTALE_EPOCH. A newer epoch (or the first one ever) is adopted by its
 *     seq 0 only, which replaces the whole queue; a newer epoch's seq > 0 is EOUT_OF_ORDER.
 * Every refusal leaves the queue unchanged. Pure, no heap, O(1) per call.
 */
#ifndef TSC_WPQ_H
#define TSC_WPQ_H

#include <stdbool.h>
#include <stdint.h>

#include "core/tsc_types.h"

#define TSC_WPQ_CAPACITY 16u

/* tsc_wpq_offer's refusals: negative, as every module's error codes. The node maps each to
 * its TSC_WAYPOINT_ACK.Result explicitly (tsc_node.c). */
enum {
    TSC_WPQ_EDUPLICATE = -1,
    TSC_WPQ_ESTALE_EPOCH = -2,
    TSC_WPQ_EOUT_OF_ORDER = -3,
    TSC_WPQ_EFULL = -4,
    TSC_WPQ_EAFTER_FINAL = -5
};

typedef struct {
    tsc_point_t point;
    uint8_t seq;
    bool final;
} tsc_wpq_item_t;

typedef struct {
    tsc_wpq_item_t items[TSC_WPQ_CAPACITY];
    uint8_t head;       /* index of the front item */
    uint8_t count;
    bool have_epoch;    /* an epoch was ever adopted */
    uint16_t epoch;
    uint8_t next_seq;   /* next seq expected in this epoch */
    bool final_queued;  /* this epoch's final waypoint was accepted */
} tsc_wpq_t;

/* Empty, no epoch yet. */
void tsc_wpq_init(tsc_wpq_t *q);

/* Offers a received waypoint; see the rules above. 0 = queued, else a TSC_WPQ_E* refusal. */
int tsc_wpq_offer(tsc_wpq_t *q, uint16_t epoch, uint8_t seq, bool final, tsc_point_t point);

/* Front item, or NULL when empty. */
const tsc_wpq_item_t *tsc_wpq_front(const tsc_wpq_t *q);

/* Removes the front item (no-op when empty). */
void tsc_wpq_pop(tsc_wpq_t *q);

/* Drops every queued item; the epoch and the expected seq stay, so a late copy of a
 * dropped waypoint is still a DUPLICATE, never re-executed. */
void tsc_wpq_flush(tsc_wpq_t *q);

#endif
