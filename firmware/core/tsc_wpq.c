/* Bounded waypoint queue (see tsc_wpq.h for the rules). */
#include "core/tsc_wpq.h"

#include <stddef.h>

void tsc_wpq_init(tsc_wpq_t *q)
{
    q->head = 0u;
    q->count = 0u;
    q->have_epoch = false;
    q->epoch = 0u;
    q->next_seq = 0u;
    q->final_queued = false;
}

static void push(tsc_wpq_t *q, uint8_t seq, bool final, tsc_point_t point)
{
    tsc_wpq_item_t *it = &q->items[(q->head + q->count) % TSC_WPQ_CAPACITY];
    it->point = point;
    it->seq = seq;
    it->final = final;
    q->count++;
    q->next_seq = (uint8_t)(seq + 1u);
    q->final_queued = final;
}

int tsc_wpq_offer(tsc_wpq_t *q, uint16_t epoch, uint8_t seq, bool final, tsc_point_t point)
{
    int16_t age = (int16_t)(uint16_t)(epoch - q->epoch);
    if (!q->have_epoch || age > 0) {
        if (seq != 0u) {
            return TSC_WPQ_EOUT_OF_ORDER;
        }
        q->have_epoch = true;
        q->epoch = epoch;
        q->head = 0u;
        q->count = 0u;
        push(q, seq, final, point);
        return 0;
    }
    if (age < 0) {
        return TSC_WPQ_ESTALE_EPOCH;
    }
    if (seq < q->next_seq) {
        return TSC_WPQ_EDUPLICATE;
    }
    if (seq > q->next_seq) {
        return TSC_WPQ_EOUT_OF_ORDER;
    }
    if (q->final_queued) {
        return TSC_WPQ_EAFTER_FINAL;
    }
    if (q->count == TSC_WPQ_CAPACITY) {
        return TSC_WPQ_EFULL;
    }
    push(q, seq, final, point);
    return 0;
}

const tsc_wpq_item_t *tsc_wpq_front(const tsc_wpq_t *q)
{
    return q->count == 0u ? NULL : &q->items[q->head];
}

void tsc_wpq_pop(tsc_wpq_t *q)
{
    if (q->count != 0u) {
        q->head = (uint8_t)((q->head + 1u) % TSC_WPQ_CAPACITY);
        q->count--;
    }
}

void tsc_wpq_flush(tsc_wpq_t *q)
{
    q->head = 0u;
    q->count = 0u;
}
