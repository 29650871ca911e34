/* The robot loop body (see tsc_robot.h). */
#include "robot/tsc_robot.h"

#include <math.h>
#include <string.h>

#define ROBOT_CMD_PERIOD_MAX_US 1000000u

void tsc_robot_base_config_default(tsc_robot_base_config_t *c)
{
    c->cmd_period_us = 20000u;
    c->limit_accel = true;
    c->accel_m_s2 = 0.5f;
    c->decel_m_s2 = 0.6f;
    c->alpha_rad_s2 = 3.5f;
    c->alpha_decel_rad_s2 = 4.2f;
    c->real_base = false;
}

int tsc_robot_init(tsc_robot_t *r, const tsc_node_config_t *cfg)
{
    memset(r, 0, sizeof *r);
    tsc_kobuki_parser_init(&r->parser);
    tsc_robot_base_config_default(&r->base_cfg);
    r->base_id.info = TSC_WIRE_BASE_INFO_ASKING;
    return tsc_node_init(&r->node, cfg);
}

static bool limit_ok(float x, float node_plans_with)
{
    return isfinite(x) && x > 0.0f && x >= node_plans_with;
}

int tsc_robot_set_base(tsc_robot_t *r, const tsc_robot_base_config_t *c)
{
    /* Below the node's own planning values the base could not follow the node's braking
     * curve or turn-rate shaping. */
    if (c->cmd_period_us > ROBOT_CMD_PERIOD_MAX_US ||
        (c->limit_accel &&
         (!limit_ok(c->accel_m_s2, 0.0f) || !limit_ok(c->decel_m_s2, TSC_NODE_KOBUKI_BRAKE_M_S2) ||
          !limit_ok(c->alpha_rad_s2, TSC_NODE_KOBUKI_TURN_ACCEL_RAD_S2) ||
          !limit_ok(c->alpha_decel_rad_s2, TSC_NODE_KOBUKI_TURN_ACCEL_RAD_S2)))) {
        return TSC_ROBOT_EINVAL;
    }
    r->base_cfg = *c;
    return TSC_ROBOT_OK;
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

/* What a packet says about the base itself (answers to Request Extra, Get Controller Gain). */
static void take_identity(tsc_robot_base_id_t *id, const tsc_kobuki_feedback_t *fb)
{
    if (fb->has_hardware) {
        id->have_hardware = true;
        id->hardware_version = fb->hardware_version;
    }
    if (fb->has_firmware) {
        id->have_firmware = true;
        id->firmware_version = fb->firmware_version;
    }
    if (fb->has_unique_id) {
        id->have_unique_id = true;
        memcpy(id->unique_id, fb->unique_id, sizeof id->unique_id);
    }
    if (fb->has_controller) {
        id->have_controller = true;
        id->controller = fb->controller;
    }
    if (id->have_hardware && id->have_firmware && id->have_unique_id) {
        id->info = TSC_WIRE_BASE_INFO_IDENTIFIED;
    }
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
            take_identity(&r->base_id, &fb);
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

static void take_health(tsc_robot_t *r, const tsc_port_t *port)
{
    tsc_health_t *h = &r->in.health;
    port->can_health(port->can_ctx, h);
    if (port->base_health != NULL) {
        port->base_health(port->base_ctx, h);
    }
    h->base_bytes_dropped = r->parser.stats.bytes_dropped;
    h->loop_overruns = r->loop_overruns;
    h->base_info = r->base_id.info;
    h->base_hardware = r->base_id.hardware_version;
    h->base_firmware = r->base_id.firmware_version;
    memcpy(h->base_unique_id, r->base_id.unique_id, sizeof h->base_unique_id);
}

/* Moves x towards target: at most up * dt while |x| grows, down * dt while it shrinks; a
 * change of sign shrinks to 0 first, then grows with the time left. */
static float slew(float x, float target, float up, float down, float dt_s)
{
    if (x * target < 0.0f) {
        float to_zero_s = fabsf(x) / down;
        if (to_zero_s > dt_s) {
            return x - copysignf(down * dt_s, x);
        }
        x = 0.0f;
        dt_s -= to_zero_s;
    }
    float d = target - x;
    bool grows = fabsf(target) > fabsf(x);
    float step = (grows ? up : down) * dt_s;
    return fabsf(d) <= step ? target : x + copysignf(step, d);
}

/* The identity requests to send with this base command (Request Extra flags, controller). */
static uint16_t identity_requests(tsc_robot_t *r, uint64_t now_us, bool *controller)
{
    tsc_robot_base_id_t *id = &r->base_id;
    *controller = false;
    bool versions = id->info != TSC_WIRE_BASE_INFO_IDENTIFIED;
    if (!versions && id->have_controller) {
        return 0u;
    }
    if (!r->asking) {
        r->asking = true;
        r->ask_since_us = now_us;
    }
    uint64_t asked_us = now_us - r->ask_since_us;
    if (asked_us >= TSC_ROBOT_IDENTIFY_TIMEOUT_US) {
        if (versions) {
            id->info = TSC_WIRE_BASE_INFO_SILENT;
        }
        /* Once a retry period: the request goes with this command, the next one a period on. */
        if (asked_us < TSC_ROBOT_IDENTIFY_TIMEOUT_US + TSC_ROBOT_IDENTIFY_RETRY_US) {
            return 0u;
        }
        r->ask_since_us = now_us - TSC_ROBOT_IDENTIFY_TIMEOUT_US;
    }
    *controller = !id->have_controller;
    return versions ? (uint16_t)(TSC_KOBUKI_REQUEST_HARDWARE | TSC_KOBUKI_REQUEST_FIRMWARE |
                                 TSC_KOBUKI_REQUEST_UNIQUE_ID)
                    : 0u;
}

static void write_packet(tsc_robot_t *r, const tsc_port_t *port, const tsc_kobuki_command_t *c)
{
    uint8_t pkt[TSC_KOBUKI_COMMAND_PACKET_MAX];
    int len = tsc_kobuki_encode_command(c, pkt, sizeof pkt);
    if (len > 0 && port->base_write(port->base_ctx, pkt, (size_t)len) != len) {
        r->base_tx_short++;
    }
}

/* The node's command to the base, when one is due: rate, limiter, identity requests. */
static void command_base(tsc_robot_t *r, const tsc_port_t *port, uint64_t now_us)
{
    const tsc_robot_base_config_t *bc = &r->base_cfg;
    bool kobuki = bc->real_base || tsc_node_profile(&r->node) == TSC_PROFILE_KOBUKI;
    uint64_t since_us = r->cmd_sent ? now_us - r->cmd_sent_us : (uint64_t)bc->cmd_period_us;
    if (kobuki && since_us < bc->cmd_period_us) {
        return;
    }
    float v = r->out.v_m_s;
    float w = r->out.omega_rad_s;
    if (kobuki && bc->limit_accel) {
        /* via 32 bits (71 min, past any ramp): the FPU converts those, a 64-bit one is a libgcc call */
        const uint32_t dt_us = since_us < UINT32_MAX ? (uint32_t)since_us : UINT32_MAX;
        float dt_s = (float)dt_us * 1e-6f;
        v = slew(r->cmd_v_m_s, v, bc->accel_m_s2, bc->decel_m_s2, dt_s);
        w = slew(r->cmd_omega_rad_s, w, bc->alpha_rad_s2, bc->alpha_decel_rad_s2, dt_s);
    }
    r->cmd_sent = true;
    r->cmd_sent_us = now_us;
    r->cmd_v_m_s = v;
    r->cmd_omega_rad_s = w;
    tsc_kobuki_command_t c;
    memset(&c, 0, sizeof c);
    c.has_base_control = true;
    c.base = tsc_kobuki_base_control_from_twist(v, w);
    write_packet(r, port, &c);
    r->base_cmds++;
    /* One command per packet, as kobuki_core sends them. */
    bool controller;
    uint16_t flags = identity_requests(r, now_us, &controller);
    if (flags != 0u) {
        memset(&c, 0, sizeof c);
        c.has_request_extra = true;
        c.request_flags = flags;
        write_packet(r, port, &c);
        r->base_id.requests_sent++;
    }
    if (controller) {
        memset(&c, 0, sizeof c);
        c.has_get_controller = true;
        write_packet(r, port, &c);
    }
}

void tsc_robot_step(tsc_robot_t *r, const tsc_port_t *port, uint64_t now_us)
{
    r->in.rx = r->rx;
    r->in.n_rx = take_frames(r, port);
    take_base(r, port);
    take_health(r, port);

    tsc_node_step(&r->node, now_us, &r->in, &r->out);

    for (size_t i = 0u; i < r->out.n_tx; i++) {
        int rc = port->can_send(port->can_ctx, &r->out.tx[i]);
        if (rc == TSC_PORT_EFULL) {
            r->can_tx_dropped++;
        } else if (rc < 0) {
            r->port_errors++;
        }
    }
    command_base(r, port, now_us);
}
