/* PIL port (see pil_port.h). */
#include "pil_port.h"

#include <string.h>

static int replay_can_recv(void *ctx, tsc_can_frame_t *f)
{
    pil_port_t *pp = ctx;
    if (pp->rx_next >= pp->in->n_rx) {
        return 0;
    }
    *f = pp->in->rx[pp->rx_next++];
    return 1;
}

static void replay_can_health(void *ctx, tsc_health_t *h)
{
    const pil_port_t *pp = ctx;
    h->can_tx_errors = pp->in->health.can_tx_errors;
    h->can_rx_errors = pp->in->health.can_rx_errors;
    h->can_state = pp->in->health.can_state;
    h->bus_off_count = pp->in->health.bus_off_count;
}

static int replay_base_read(void *ctx, uint8_t *buf, size_t cap)
{
    pil_port_t *pp = ctx;
    size_t n = pp->in->n_base - pp->base_next;
    n = n < cap ? n : cap;
    memcpy(buf, pp->in->base + pp->base_next, n);
    pp->base_next += n;
    return (int)n;
}

static int capture_can_send(void *ctx, const tsc_can_frame_t *f)
{
    pil_port_t *pp = ctx;
    if (pp->out->n_tx >= TSC_NODE_TX_MAX) {
        pp->out_overflow = true;
        return TSC_PORT_EFULL;
    }
    pp->out->tx[pp->out->n_tx++] = *f;
    return 0;
}

int pil_port_base_write(void *ctx, const uint8_t *buf, size_t n)
{
    pil_port_t *pp = ctx;
    size_t room = PIL_BASE_OUT_MAX - pp->out->n_base;
    if (n > room) {
        pp->out_overflow = true;
        n = room;
    }
    memcpy(pp->out->base + pp->out->n_base, buf, n);
    pp->out->n_base += n;
    return (int)n;
}

tsc_port_t pil_port_capture(pil_port_t *pp)
{
    tsc_port_t port = {.can_ctx = pp, .can_send = capture_can_send, .base_ctx = pp,
                       .base_write = pil_port_base_write};
    return port;
}

tsc_port_t pil_port_replay(pil_port_t *pp)
{
    tsc_port_t port = pil_port_capture(pp);
    port.can_recv = replay_can_recv;
    port.can_health = replay_can_health;
    port.base_read = replay_base_read;
    return port;
}

void pil_port_begin(pil_port_t *pp, const pil_step_t *in, pil_out_t *out, uint64_t now_us)
{
    pp->in = in;
    pp->rx_next = 0u;
    pp->base_next = 0u;
    pp->out = out;
    pp->out_overflow = false;
    out->now_us = now_us;
    out->n_tx = 0u;
    out->n_base = 0u;
}

const char *pil_port_end(pil_port_t *pp, const tsc_robot_t *robot)
{
    pp->out->v_bits = pil_float_bits(robot->out.v_m_s);
    pp->out->omega_bits = pil_float_bits(robot->out.omega_rad_s);
    if (pp->out_overflow) {
        return "the robot sent more than one step can hold";
    }
    if (pp->in != NULL && (pp->rx_next != pp->in->n_rx || pp->base_next != pp->in->n_base)) {
        return "the robot left recorded input unread: trace and robot loop disagree";
    }
    return NULL;
}
