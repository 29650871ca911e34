/* One robot on a simulated base over an in-memory port (see tsc_sim_rig.h). */
#include "sim/tsc_sim_rig.h"

#include <math.h>
#include <string.h>

static int can_recv(void *ctx, tsc_can_frame_t *f)
{
    tsc_sim_rig_t *r = ctx;
    if (r->in_len == 0u) {
        return 0;
    }
    *f = r->inbox[r->in_head];
    r->in_head = (r->in_head + 1u) % TSC_SIM_INBOX_MAX;
    r->in_len--;
    return 1;
}

static int can_send(void *ctx, const tsc_can_frame_t *f)
{
    tsc_sim_rig_t *r = ctx;
    if (r->out_len == TSC_SIM_OUTBOX_MAX) {
        r->outbox_dropped++;
        return TSC_PORT_EFULL;
    }
    r->outbox[r->out_len++] = *f;
    return 0;
}

static void can_health(void *ctx, tsc_health_t *h)
{
    (void)ctx;
    h->can_tx_errors = 0u;
    h->can_rx_errors = 0u;
    h->can_state = TSC_WIRE_CAN_STATE_ERROR_ACTIVE;
    h->bus_off_count = 0u;
}

static int base_read(void *ctx, uint8_t *buf, size_t cap)
{
    return (int)tsc_plant_tx(ctx, buf, cap);
}

static int base_write(void *ctx, const uint8_t *buf, size_t n)
{
    tsc_plant_rx(ctx, buf, n);
    return (int)n;
}

int tsc_sim_rig_init(tsc_sim_rig_t *r, const tsc_node_config_t *node,
                     const tsc_plant_config_t *plant, uint64_t t0_us)
{
    memset(r, 0, sizeof *r);
    if (tsc_robot_init(&r->robot, node) != TSC_NODE_OK) {
        return TSC_SIM_ENODE;
    }
    if (tsc_plant_init(&r->plant, plant) != TSC_PLANT_OK) {
        return TSC_SIM_EPLANT;
    }
    r->port = (tsc_port_t){r, can_recv, can_send, can_health, &r->plant, base_read, base_write, NULL};
    r->now_us = t0_us;
    return 0;
}

bool tsc_sim_rig_deliver(tsc_sim_rig_t *r, const tsc_can_frame_t *f)
{
    if (r->in_len == TSC_SIM_INBOX_MAX) {
        r->inbox_dropped++;
        return false;
    }
    r->inbox[(r->in_head + r->in_len) % TSC_SIM_INBOX_MAX] = *f;
    r->in_len++;
    return true;
}

static void advance(tsc_sim_rig_t *r)
{
    const uint32_t period_us = tsc_node_loop_period_us(&r->robot.node);
    const tsc_plant_pose_t before = tsc_plant_pose(&r->plant);
    tsc_plant_step(&r->plant, (double)period_us * 1e-6);
    const tsc_plant_pose_t after = tsc_plant_pose(&r->plant);
    r->path_m += hypot(after.x_m - before.x_m, after.y_m - before.y_m);
    r->now_us += period_us;
    r->ticks++;
}

void tsc_sim_rig_tick(tsc_sim_rig_t *r)
{
    tsc_robot_step(&r->robot, &r->port, r->now_us);
    advance(r);
}

void tsc_sim_rig_idle(tsc_sim_rig_t *r)
{
    uint8_t sink[TSC_PLANT_TX_CAP];
    (void)tsc_plant_tx(&r->plant, sink, sizeof sink); /* nobody reads the base's stream */
    advance(r);
}

size_t tsc_sim_rig_take(tsc_sim_rig_t *r, tsc_can_frame_t *buf, size_t cap)
{
    const size_t n = r->out_len < cap ? r->out_len : cap;
    memcpy(buf, r->outbox, n * sizeof buf[0]);
    memmove(r->outbox, r->outbox + n, (r->out_len - n) * sizeof buf[0]);
    r->out_len -= n;
    return n;
}

tsc_plant_pose_t tsc_sim_rig_pose(const tsc_sim_rig_t *r)
{
    return tsc_plant_pose(&r->plant);
}
