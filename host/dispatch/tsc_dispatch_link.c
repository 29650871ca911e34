/* One robot's command channel (see tsc_dispatch_link.h for the contract). */
#include "dispatch/tsc_dispatch_link.h"

#include <string.h>

#define US_PER_MS 1000u

void tsc_dispatch_link_init(tsc_dispatch_link_t *l, uint8_t node, uint32_t rto_min_ms, uint32_t rto_max_ms)
{
    memset(l, 0, sizeof *l);
    l->node = node;
    l->rto_min_ms = rto_min_ms;
    l->rto_max_ms = rto_max_ms;
    l->rto_ms = rto_min_ms;
}

static void forget_in_flight(tsc_dispatch_link_t *l)
{
    l->sent_kind = TSC_DISPATCH_LINK_NONE;
    l->tries = 0u;
    l->rto_ms = l->rto_min_ms;
}

void tsc_dispatch_link_clear_estop(tsc_dispatch_link_t *l)
{
    l->clear_pending = true;
}

void tsc_dispatch_link_configure(tsc_dispatch_link_t *l, const tsc_config_msg_t pages[TSC_DISPATCH_LINK_PAGES])
{
    for (unsigned p = 0u; p < TSC_DISPATCH_LINK_PAGES; p++) {
        l->pages[p] = pages[p];
    }
    l->pages_pending = (uint8_t)((1u << TSC_DISPATCH_LINK_PAGES) - 1u);
}

void tsc_dispatch_link_new_epoch(tsc_dispatch_link_t *l, uint16_t epoch)
{
    l->have_epoch = true;
    l->epoch = epoch;
    l->n_wp = 0u;
    l->n_acked = 0u;
    if (l->sent_kind == TSC_DISPATCH_LINK_WAYPOINT) {
        forget_in_flight(l); /* an answer for the old epoch must not match the new seq 0 */
    }
}

int tsc_dispatch_link_push(tsc_dispatch_link_t *l, bool final, double x_m, double y_m)
{
    if (!l->have_epoch || l->n_wp >= TSC_DISPATCH_LINK_WP_MAX ||
        (l->n_wp > 0u && l->wp[l->n_wp - 1u].final)) {
        return TSC_DISPATCH_EFULL;
    }
    tsc_dispatch_wp_t *w = &l->wp[l->n_wp];
    w->seq = l->n_wp;
    w->final = final;
    w->sent = false;
    w->x_m = x_m;
    w->y_m = y_m;
    l->n_wp++;
    return w->seq;
}

void tsc_dispatch_link_cancel(tsc_dispatch_link_t *l)
{
    l->clear_pending = false;
    l->pages_pending = 0u;
    l->n_wp = l->n_acked;
    forget_in_flight(l);
}

bool tsc_dispatch_link_configuring(const tsc_dispatch_link_t *l)
{
    return l->clear_pending || l->pages_pending != 0u;
}

bool tsc_dispatch_link_all_acked(const tsc_dispatch_link_t *l)
{
    return l->have_epoch && l->n_wp > 0u && l->n_acked == l->n_wp;
}

/* The command that should be in flight now. */
static tsc_dispatch_link_kind_t current(const tsc_dispatch_link_t *l, uint8_t *key)
{
    *key = 0u;
    if (l->clear_pending) {
        return TSC_DISPATCH_LINK_CLEAR;
    }
    if (l->pages_pending != 0u) {
        uint8_t p = 0u;
        while ((l->pages_pending & (1u << p)) == 0u) {
            p++;
        }
        *key = p;
        return TSC_DISPATCH_LINK_CONFIG;
    }
    if (l->have_epoch && l->n_acked < l->n_wp) {
        *key = l->wp[l->n_acked].seq;
        return TSC_DISPATCH_LINK_WAYPOINT;
    }
    return TSC_DISPATCH_LINK_NONE;
}

static int encode(const tsc_dispatch_link_t *l, tsc_dispatch_link_kind_t kind, uint8_t key, tsc_can_frame_t *f)
{
    if (kind == TSC_DISPATCH_LINK_CLEAR) {
        tsc_estop_msg_t m = {.command = TSC_WIRE_COMMAND_CLEAR, .target_node = l->node};
        return tsc_estop_pack(&m, f, NULL);
    }
    if (kind == TSC_DISPATCH_LINK_CONFIG) {
        return tsc_config_pack(&l->pages[key], l->node, f, NULL);
    }
    const tsc_dispatch_wp_t *w = &l->wp[key];
    tsc_waypoint_msg_t m = {.plan_epoch = l->epoch, .seq = w->seq, .final = w->final,
                            .x_m = (float)w->x_m, .y_m = (float)w->y_m};
    return tsc_waypoint_pack(&m, l->node, f, NULL);
}

/* Drops the current command for good (refused by the robot, or not encodable). */
static void drop(tsc_dispatch_link_t *l, tsc_dispatch_link_kind_t kind, uint8_t key)
{
    if (kind == TSC_DISPATCH_LINK_CLEAR) {
        l->clear_pending = false;
    } else if (kind == TSC_DISPATCH_LINK_CONFIG) {
        l->pages_pending = (uint8_t)(l->pages_pending & ~(1u << key));
    } else if (kind == TSC_DISPATCH_LINK_WAYPOINT) {
        l->n_wp = l->n_acked; /* later seqs would only meet OUT_OF_ORDER */
    }
    forget_in_flight(l);
}

static uint32_t doubled(const tsc_dispatch_link_t *l, uint32_t rto_ms)
{
    return rto_ms >= l->rto_max_ms / 2u ? l->rto_max_ms : 2u * rto_ms;
}

bool tsc_dispatch_link_poll(tsc_dispatch_link_t *l, uint64_t now_us, tsc_dispatch_link_tx_t *tx)
{
    uint8_t key = 0u;
    tsc_dispatch_link_kind_t kind = current(l, &key);
    if (kind == TSC_DISPATCH_LINK_NONE) {
        l->sent_kind = TSC_DISPATCH_LINK_NONE;
        return false;
    }
    bool fresh = kind != l->sent_kind || key != l->sent_key;
    if (!fresh && now_us < l->due_us) {
        return false;
    }
    memset(tx, 0, sizeof *tx);
    tx->kind = kind;
    tx->page = kind == TSC_DISPATCH_LINK_CONFIG ? key : 0u;
    tx->seq = kind == TSC_DISPATCH_LINK_WAYPOINT ? key : 0u;
    if (encode(l, kind, key, &tx->frame) != TSC_CODEC_OK) {
        drop(l, kind, key);
        tx->encode_failed = true;
        return true;
    }
    if (fresh) {
        l->sent_kind = kind;
        l->sent_key = key;
        l->tries = 0u;
        l->rto_ms = l->rto_min_ms;
    } else {
        l->retransmissions++;
        l->rto_ms = doubled(l, l->rto_ms);
    }
    if (kind == TSC_DISPATCH_LINK_WAYPOINT) {
        tx->first = !l->wp[key].sent;
        l->wp[key].sent = true;
    } else {
        tx->first = fresh;
    }
    l->tries++;
    l->transmissions++;
    l->due_us = now_us + (uint64_t)l->rto_ms * US_PER_MS;
    return true;
}

uint64_t tsc_dispatch_link_next_due(const tsc_dispatch_link_t *l)
{
    uint8_t key = 0u;
    tsc_dispatch_link_kind_t kind = current(l, &key);
    if (kind == TSC_DISPATCH_LINK_NONE) {
        return UINT64_MAX;
    }
    return (kind != l->sent_kind || key != l->sent_key) ? 0u : l->due_us;
}

static int accepted(tsc_dispatch_link_t *l)
{
    forget_in_flight(l);
    return TSC_DISPATCH_LINK_ACCEPTED;
}

/* Retry the command in flight after the current backoff, which then doubles. */
static int retry(tsc_dispatch_link_t *l, uint64_t now_us)
{
    l->due_us = now_us + (uint64_t)l->rto_ms * US_PER_MS;
    l->rto_ms = doubled(l, l->rto_ms);
    return TSC_DISPATCH_LINK_RETRY;
}

int tsc_dispatch_link_on_ack(tsc_dispatch_link_t *l, uint64_t now_us, const tsc_ack_msg_t *ack)
{
    tsc_dispatch_link_kind_t kind;
    uint8_t key = 0u;
    if (ack->function == TSC_ESTOP_FUNCTION && l->sent_kind == TSC_DISPATCH_LINK_CLEAR) {
        kind = TSC_DISPATCH_LINK_CLEAR;
    } else if (ack->function == TSC_CONFIG_FUNCTION && l->sent_kind == TSC_DISPATCH_LINK_CONFIG &&
               ack->page == l->sent_key) {
        kind = TSC_DISPATCH_LINK_CONFIG;
        key = l->sent_key;
    } else {
        return TSC_DISPATCH_LINK_IGNORED;
    }
    l->last_result = ack->result;
    l->last_bad_signal = ack->bad_signal;
    switch (ack->result) {
    case TSC_WIRE_RESULT_OK:
        if (kind == TSC_DISPATCH_LINK_CLEAR) {
            l->clear_pending = false;
        } else {
            l->pages_pending = (uint8_t)(l->pages_pending & ~(1u << key));
        }
        return accepted(l);
    case TSC_WIRE_RESULT_BUSY:
    case TSC_WIRE_RESULT_NOT_READY:
        l->nacks++;
        return retry(l, now_us);
    default:
        l->nacks++;
        drop(l, kind, key);
        return TSC_DISPATCH_LINK_REFUSED;
    }
}

int tsc_dispatch_link_on_waypoint_ack(tsc_dispatch_link_t *l, uint64_t now_us, const tsc_waypoint_ack_msg_t *ack)
{
    if (l->sent_kind != TSC_DISPATCH_LINK_WAYPOINT || !l->have_epoch || ack->plan_epoch != l->epoch ||
        ack->seq != l->sent_key || l->n_acked >= l->n_wp || l->wp[l->n_acked].seq != l->sent_key) {
        return TSC_DISPATCH_LINK_IGNORED;
    }
    l->last_result = ack->result;
    l->last_bad_signal = ack->bad_signal;
    switch (ack->result) {
    case TSC_WIRE_RESULT_OK:
    case TSC_WIRE_RESULT_DUPLICATE:
        l->n_acked++;
        return accepted(l);
    case TSC_WIRE_RESULT_QUEUE_FULL:
    case TSC_WIRE_RESULT_NOT_READY:
        l->nacks++;
        return retry(l, now_us);
    case TSC_WIRE_RESULT_OUT_OF_ORDER:
        l->nacks++;
        if (l->sent_key == 0u) {
            return retry(l, now_us); /* seq 0 cannot be out of order: never loop on it */
        }
        l->n_acked = 0u;
        forget_in_flight(l);
        return TSC_DISPATCH_LINK_REWOUND;
    case TSC_WIRE_RESULT_STALE_EPOCH:
        l->nacks++;
        l->n_wp = 0u;
        l->n_acked = 0u;
        forget_in_flight(l);
        return TSC_DISPATCH_LINK_STALE;
    default:
        l->nacks++;
        drop(l, TSC_DISPATCH_LINK_WAYPOINT, l->sent_key);
        return TSC_DISPATCH_LINK_REFUSED;
    }
}
