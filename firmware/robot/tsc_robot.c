/* The robot loop body (see tsc_robot.h). */
#include "robot/tsc_robot.h"

#include <string.h>

uint8_t tsc_robot_init(tsc_robot_t *r, const tsc_node_config_t *cfg)
{
    memset(r, 0, sizeof *r);
    tsc_kobuki_parser_init(&r->parser);
    return tsc_node_init(&r->node, cfg);
}

static size_t take_frames(tsc_robot_t *r, const tsc_port_t *port)
{
    const size_t max = tsc_node_rx_max(&r->node);
    size_t n = 0u;
    while (n < max) {
        int rc = port->can_recv(port->can_ctx, &r->rx[n]);
        if (rc <= 0) {
            r->port_errors += rc < 0 ? 1u : 0u;
            break;
        }
        n++;
    }
    return n;
}

/* Reads the base link and keeps the newest sample; older ones add nothing, since the
 * encoders and the gyro angle are cumulative. */
static void take_base(tsc_robot_t *r, const tsc_port_t *port)
{
    uint8_t buf[128];
    r->in.has_base = false;
    for (size_t total = 0u; total < TSC_ROBOT_BASE_READ_MAX; total += sizeof buf) {
        int got = port->base_read(port->base_ctx, buf, sizeof buf);
        if (got <= 0) {
            r->port_errors += got < 0 ? 1u : 0u;
            break;
        }
        size_t off = 0u;
        size_t used = 0u;
        tsc_kobuki_feedback_t fb;
        while (tsc_kobuki_parse_feedback(&r->parser, buf + off, (size_t)got - off, &used, &fb)) {
            off += used;
            if (fb.has_core_sensors) {
                r->in.has_base = true;
                r->in.base.left_ticks = fb.core.left_encoder;
                r->in.base.right_ticks = fb.core.right_encoder;
                r->in.base.has_gyro = fb.has_inertia;
                r->in.base.gyro_cdeg = fb.inertia.angle_cdeg;
                r->in.base_event = (fb.core.bumper | fb.core.cliff | fb.core.wheel_drop) != 0u;
            }
        }
        if ((size_t)got < sizeof buf) {
            break;
        }
    }
}

void tsc_robot_step(tsc_robot_t *r, const tsc_port_t *port, uint64_t now_us)
{
    r->in.rx = r->rx;
    r->in.n_rx = take_frames(r, port);
    take_base(r, port);
    port->can_health(port->can_ctx, &r->in.health);
    r->in.health.base_bytes_dropped = r->parser.stats.bytes_dropped;
    r->in.health.loop_overruns = r->loop_overruns;

    tsc_node_step(&r->node, now_us, &r->in, &r->out);

    for (size_t i = 0u; i < r->out.n_tx; i++) {
        int rc = port->can_send(port->can_ctx, &r->out.tx[i]);
        if (rc == TSC_PORT_EFULL) {
            r->can_tx_dropped++;
        } else if (rc < 0) {
            r->port_errors++;
        }
    }
    uint8_t pkt[TSC_KOBUKI_BASE_CONTROL_PACKET_LEN];
    tsc_kobuki_base_control_t cmd = tsc_kobuki_base_control_from_twist(r->out.v_m_s, r->out.omega_rad_s);
    int len = tsc_kobuki_encode_base_control(&cmd, pkt, sizeof pkt);
    if (len > 0 && port->base_write(port->base_ctx, pkt, (size_t)len) != len) {
        r->base_tx_short++;
    }
}
