/* Kobuki serial protocol: see tsc_kobuki.h for the contract. */
#include "kobuki/tsc_kobuki.h"

#include <math.h>
#include <string.h>

#define EPS_V_M_S         1e-4f   /* kobuki_core's thresholds for "no motion" */
#define EPS_OMEGA_RAD_S   1e-4f
#define SPIN_RADIUS_MM    1.5f    /* below this a rounded radius would read as 0 or +-1 */
#define HALF_B_MM         (500.0f * TSC_KOBUKI_WHEELBASE_M)

/* ---- commands ---------------------------------------------------------------------------- */

static int16_t round_sat_i16(float x)
{
    if (x >= 32767.0f) {
        return INT16_MAX;
    }
    if (x <= -32768.0f) {
        return INT16_MIN;
    }
    return (int16_t)(x >= 0.0f ? x + 0.5f : x - 0.5f);
}

tsc_kobuki_base_control_t tsc_kobuki_base_control_from_twist(float v_m_s, float omega_rad_s)
{
    tsc_kobuki_base_control_t cmd = {0, 0};
    if (!isfinite(v_m_s) || !isfinite(omega_rad_s)) {
        return cmd;
    }
    const float straight_speed = 1000.0f * v_m_s;
    if (fabsf(omega_rad_s) < EPS_OMEGA_RAD_S) {
        cmd.speed_mm_s = round_sat_i16(straight_speed);
        return cmd;
    }
    const float radius_mm = straight_speed / omega_rad_s;
    if (fabsf(v_m_s) < EPS_V_M_S || fabsf(radius_mm) < SPIN_RADIUS_MM) {
        cmd.speed_mm_s = round_sat_i16(HALF_B_MM * omega_rad_s);
        cmd.radius_mm = 1;
        return cmd;
    }
    if (fabsf(radius_mm) >= 32767.5f) {
        cmd.speed_mm_s = round_sat_i16(straight_speed);
        return cmd;
    }
    /* Speed from the rounded radius, so that decoding gives back omega exactly. */
    cmd.radius_mm = round_sat_i16(radius_mm);
    const float r = (float)cmd.radius_mm;
    cmd.speed_mm_s = round_sat_i16((r + copysignf(HALF_B_MM, r)) * omega_rad_s);
    return cmd;
}

void tsc_kobuki_base_control_to_twist(const tsc_kobuki_base_control_t *cmd, float *v_m_s,
                                      float *omega_rad_s)
{
    const float speed = (float)cmd->speed_mm_s;
    const float r = (float)cmd->radius_mm;
    if (cmd->radius_mm == 0) {
        *v_m_s = speed / 1000.0f;
        *omega_rad_s = 0.0f;
    } else if (cmd->radius_mm == 1 || cmd->radius_mm == -1) {
        *v_m_s = 0.0f;
        *omega_rad_s = r * speed / HALF_B_MM;
    } else {
        *omega_rad_s = speed / (r + copysignf(HALF_B_MM, r));
        *v_m_s = r * *omega_rad_s / 1000.0f;
    }
}

static void put_u16(uint8_t *b, uint16_t v)
{
    b[0] = (uint8_t)(v & 0xFFu);
    b[1] = (uint8_t)(v >> 8);
}

static uint16_t get_u16(const uint8_t *b)
{
    return (uint16_t)(b[0] | (b[1] << 8));
}

/* Fills header, length and checksum around a payload already written at buf + 3. */
static int finish_packet(uint8_t *buf, size_t payload_len)
{
    uint8_t cs = (uint8_t)payload_len;
    for (size_t i = 0; i < payload_len; i++) {
        cs ^= buf[3 + i];
    }
    buf[0] = TSC_KOBUKI_HEADER0;
    buf[1] = TSC_KOBUKI_HEADER1;
    buf[2] = (uint8_t)payload_len;
    buf[3 + payload_len] = cs;
    return (int)(payload_len + 4u);
}

static size_t put_sub(uint8_t *p, uint8_t id, uint8_t len)
{
    p[0] = id;
    p[1] = len;
    return 2u;
}

static void put_u32(uint8_t *b, uint32_t v)
{
    put_u16(b, (uint16_t)(v & 0xFFFFu));
    put_u16(b + 2, (uint16_t)(v >> 16));
}

int tsc_kobuki_encode_command(const tsc_kobuki_command_t *cmd, uint8_t *buf, size_t cap)
{
    const size_t payload_len = (cmd->has_base_control ? 2u + TSC_KOBUKI_LEN_BASE_CONTROL : 0u) +
                               (cmd->has_request_extra ? 2u + TSC_KOBUKI_LEN_REQUEST_EXTRA : 0u) +
                               (cmd->has_get_controller ? 2u + TSC_KOBUKI_LEN_GET_CONTROLLER : 0u);
    if (payload_len == 0u) {
        return TSC_KOBUKI_EINVAL;
    }
    if (cap < payload_len + 4u) {
        return TSC_KOBUKI_ENOSPC;
    }
    uint8_t *p = buf + 3;
    if (cmd->has_base_control) {
        p += put_sub(p, TSC_KOBUKI_ID_BASE_CONTROL, TSC_KOBUKI_LEN_BASE_CONTROL);
        put_u16(p, (uint16_t)cmd->base.speed_mm_s);
        put_u16(p + 2, (uint16_t)cmd->base.radius_mm);
        p += TSC_KOBUKI_LEN_BASE_CONTROL;
    }
    if (cmd->has_request_extra) {
        p += put_sub(p, TSC_KOBUKI_ID_REQUEST_EXTRA, TSC_KOBUKI_LEN_REQUEST_EXTRA);
        put_u16(p, cmd->request_flags);
        p += TSC_KOBUKI_LEN_REQUEST_EXTRA;
    }
    if (cmd->has_get_controller) {
        p += put_sub(p, TSC_KOBUKI_ID_GET_CONTROLLER, TSC_KOBUKI_LEN_GET_CONTROLLER);
        *p = 0u; /* reserved */
    }
    return finish_packet(buf, payload_len);
}

int tsc_kobuki_encode_base_control(const tsc_kobuki_base_control_t *cmd, uint8_t *buf,
                                   size_t cap)
{
    tsc_kobuki_command_t c;
    memset(&c, 0, sizeof c);
    c.has_base_control = true;
    c.base = *cmd;
    return tsc_kobuki_encode_command(&c, buf, cap);
}

static size_t gyro_len(const tsc_kobuki_gyro_raw_t *g)
{
    return 2u + 6u * (size_t)g->samples;
}

static size_t feedback_payload_len(const tsc_kobuki_feedback_t *fb)
{
    return (fb->has_core_sensors ? 2u + TSC_KOBUKI_LEN_CORE_SENSORS : 0u) +
           (fb->has_dock_ir ? 2u + TSC_KOBUKI_LEN_DOCK_IR : 0u) +
           (fb->has_inertia ? 2u + TSC_KOBUKI_LEN_INERTIA : 0u) +
           (fb->has_cliff ? 2u + TSC_KOBUKI_LEN_CLIFF : 0u) +
           (fb->has_current ? 2u + TSC_KOBUKI_LEN_CURRENT : 0u) +
           (fb->has_hardware ? 2u + TSC_KOBUKI_LEN_HARDWARE : 0u) +
           (fb->has_firmware ? 2u + TSC_KOBUKI_LEN_FIRMWARE : 0u) +
           (fb->has_gyro_raw ? 2u + gyro_len(&fb->gyro_raw) : 0u) +
           (fb->has_gp_input ? 2u + TSC_KOBUKI_LEN_GP_INPUT : 0u) +
           (fb->has_unique_id ? 2u + TSC_KOBUKI_LEN_UNIQUE_ID : 0u) +
           (fb->has_controller ? 2u + TSC_KOBUKI_LEN_CONTROLLER_INFO : 0u);
}

static uint8_t *put_core_sensors(uint8_t *p, const tsc_kobuki_core_sensors_t *c)
{
    p += put_sub(p, TSC_KOBUKI_ID_CORE_SENSORS, TSC_KOBUKI_LEN_CORE_SENSORS);
    put_u16(p, c->timestamp_ms);
    p[2] = c->bumper;
    p[3] = c->wheel_drop;
    p[4] = c->cliff;
    put_u16(p + 5, c->left_encoder);
    put_u16(p + 7, c->right_encoder);
    p[9] = (uint8_t)c->left_pwm;
    p[10] = (uint8_t)c->right_pwm;
    p[11] = c->buttons;
    p[12] = c->charger;
    p[13] = c->battery_dv;
    p[14] = c->over_current;
    return p + TSC_KOBUKI_LEN_CORE_SENSORS;
}

static uint8_t *put_inertia(uint8_t *p, const tsc_kobuki_inertia_t *in)
{
    p += put_sub(p, TSC_KOBUKI_ID_INERTIA, TSC_KOBUKI_LEN_INERTIA);
    put_u16(p, (uint16_t)in->angle_cdeg);
    put_u16(p + 2, (uint16_t)in->angle_rate_cdeg_s);
    memcpy(p + 4, in->acc, sizeof in->acc);
    return p + TSC_KOBUKI_LEN_INERTIA;
}

static uint8_t *put_gyro_raw(uint8_t *p, const tsc_kobuki_gyro_raw_t *g)
{
    p += put_sub(p, TSC_KOBUKI_ID_GYRO_RAW, (uint8_t)gyro_len(g));
    p[0] = g->frame_id;
    p[1] = (uint8_t)(3u * g->samples);
    p += 2;
    for (size_t k = 0; k < g->samples; k++) {
        for (size_t axis = 0; axis < 3u; axis++) {
            put_u16(p, (uint16_t)g->xyz[k][axis]);
            p += 2;
        }
    }
    return p;
}

static uint8_t *put_version(uint8_t *p, uint8_t id, uint32_t version)
{
    p += put_sub(p, id, TSC_KOBUKI_LEN_HARDWARE);
    put_u32(p, version);
    return p + TSC_KOBUKI_LEN_HARDWARE;
}

static uint8_t *put_gp_input(uint8_t *p, const tsc_kobuki_gp_input_t *g)
{
    p += put_sub(p, TSC_KOBUKI_ID_GP_INPUT, TSC_KOBUKI_LEN_GP_INPUT);
    put_u16(p, g->digital);
    for (size_t k = 0; k < 4u; k++) {
        put_u16(p + 2u + 2u * k, g->analog[k]);
    }
    memset(p + 10, 0, 6); /* three reserved words */
    return p + TSC_KOBUKI_LEN_GP_INPUT;
}

static void put_controller(uint8_t *p, const tsc_kobuki_controller_t *c)
{
    p += put_sub(p, TSC_KOBUKI_ID_CONTROLLER_INFO, TSC_KOBUKI_LEN_CONTROLLER_INFO);
    p[0] = c->type;
    put_u32(p + 1, c->p_gain);
    put_u32(p + 5, c->i_gain);
    put_u32(p + 9, c->d_gain);
}

int tsc_kobuki_encode_feedback(const tsc_kobuki_feedback_t *fb, uint8_t *buf, size_t cap)
{
    const size_t payload_len = feedback_payload_len(fb);
    if (payload_len == 0u ||
        (fb->has_gyro_raw && fb->gyro_raw.samples > TSC_KOBUKI_GYRO_SAMPLES_MAX)) {
        return TSC_KOBUKI_EINVAL;
    }
    if (cap < payload_len + 4u) {
        return TSC_KOBUKI_ENOSPC;
    }
    uint8_t *p = buf + 3;
    if (fb->has_core_sensors) {
        p = put_core_sensors(p, &fb->core);
    }
    if (fb->has_dock_ir) {
        p += put_sub(p, TSC_KOBUKI_ID_DOCK_IR, TSC_KOBUKI_LEN_DOCK_IR);
        p[0] = fb->dock_ir.right;
        p[1] = fb->dock_ir.central;
        p[2] = fb->dock_ir.left;
        p += TSC_KOBUKI_LEN_DOCK_IR;
    }
    if (fb->has_inertia) {
        p = put_inertia(p, &fb->inertia);
    }
    if (fb->has_cliff) {
        p += put_sub(p, TSC_KOBUKI_ID_CLIFF, TSC_KOBUKI_LEN_CLIFF);
        put_u16(p, fb->cliff.right_adc);
        put_u16(p + 2, fb->cliff.central_adc);
        put_u16(p + 4, fb->cliff.left_adc);
        p += TSC_KOBUKI_LEN_CLIFF;
    }
    if (fb->has_current) {
        p += put_sub(p, TSC_KOBUKI_ID_CURRENT, TSC_KOBUKI_LEN_CURRENT);
        p[0] = fb->current.left_10ma;
        p[1] = fb->current.right_10ma;
        p += TSC_KOBUKI_LEN_CURRENT;
    }
    if (fb->has_hardware) {
        p = put_version(p, TSC_KOBUKI_ID_HARDWARE, fb->hardware_version);
    }
    if (fb->has_firmware) {
        p = put_version(p, TSC_KOBUKI_ID_FIRMWARE, fb->firmware_version);
    }
    if (fb->has_gyro_raw) {
        p = put_gyro_raw(p, &fb->gyro_raw);
    }
    if (fb->has_gp_input) {
        p = put_gp_input(p, &fb->gp_input);
    }
    if (fb->has_unique_id) {
        p += put_sub(p, TSC_KOBUKI_ID_UNIQUE_ID, TSC_KOBUKI_LEN_UNIQUE_ID);
        for (size_t k = 0; k < 3u; k++) {
            put_u32(p + 4u * k, fb->unique_id[k]);
        }
        p += TSC_KOBUKI_LEN_UNIQUE_ID;
    }
    if (fb->has_controller) {
        put_controller(p, &fb->controller);
    }
    return finish_packet(buf, payload_len);
}

/* ---- framing ----------------------------------------------------------------------------- *
 * buf[head..end) holds the bytes not yet settled; buf[head..scan) is the candidate examined so
 * far. A delivered packet stays in buf until the byte after it arrives: a header byte there
 * settles it, anything else means it may have been garbage that validated by chance (the xor
 * checksum is 8 bits) and hidden a real header, so its bytes are scanned again. Bytes below
 * accepted_end were delivered once and are not counted as dropped if given up later. */

void tsc_kobuki_parser_init(tsc_kobuki_parser_t *p)
{
    memset(p, 0, sizeof *p);
}

size_t tsc_kobuki_parser_pending(const tsc_kobuki_parser_t *p)
{
    const uint16_t from = p->accepted_end > p->head ? p->accepted_end : p->head;
    return (size_t)(p->end - from);
}

/* True when the sub-payload headers step exactly onto the end of the payload. */
static bool subpayloads_tile(const uint8_t *payload, size_t len)
{
    size_t at = 0;
    while (at + 2u <= len) {
        at += 2u + payload[at + 1];
    }
    return at == len;
}

static void reset_if_empty(tsc_kobuki_parser_t *p)
{
    if (p->head == p->end) {
        p->head = p->scan = p->end = p->accepted_end = 0;
    }
}

/* Gives up the candidate's first byte; the rest is examined again from the next byte. */
static void drop_first(tsc_kobuki_parser_t *p)
{
    if (p->head >= p->accepted_end) {
        p->stats.bytes_dropped++;
    }
    p->head++;
    p->scan = p->head;
    reset_if_empty(p);
}

/* Brings the next input byte into buf when every held byte has been examined. */
static bool pull_byte(tsc_kobuki_parser_t *p, const uint8_t *bytes, size_t n, size_t *used)
{
    if (p->scan < p->end) {
        return true;
    }
    if (*used == n) {
        return false;
    }
    if (p->end == sizeof p->buf) {
        /* head > 0 here: at most a full packet plus the byte after it is ever held. */
        const uint16_t held = (uint16_t)(p->end - p->head);
        memmove(p->buf, p->buf + p->head, held);
        p->scan = (uint16_t)(p->scan - p->head);
        p->accepted_end = p->accepted_end > p->head ? (uint16_t)(p->accepted_end - p->head) : 0u;
        p->end = held;
        p->head = 0;
    }
    p->buf[p->end++] = bytes[(*used)++];
    return true;
}

/* Examines the byte after a delivered packet: a header settles it, anything else rescans. */
static void settle_delivered(tsc_kobuki_parser_t *p, uint8_t b)
{
    p->confirming = false;
    if (b == TSC_KOBUKI_HEADER0) {
        p->head = p->scan;
    } else {
        p->stats.rescans++;
        p->head++;
        p->scan = p->head;
    }
}

/* The candidate is complete at its checksum byte b: accept or give up its first byte. */
static bool finish_candidate(tsc_kobuki_parser_t *p, uint8_t b)
{
    const size_t len = p->buf[p->head + 2u];
    if ((uint8_t)(p->xor_acc ^ b) != 0u) {
        p->stats.checksum_errors++;
    } else if (!subpayloads_tile(p->buf + p->head + 3u, len)) {
        p->stats.malformed++;
    } else {
        p->stats.packets_ok++;
        p->scan++;
        p->accepted_end = p->scan;
        p->confirming = true;
        return true;
    }
    drop_first(p);
    return false;
}

/* Runs the framing state machine until a packet is accepted (its payload is returned, valid
 * until the next call) or the input is used up. */
static bool next_payload(tsc_kobuki_parser_t *p, const uint8_t *bytes, size_t n, size_t *used,
                         const uint8_t **payload, size_t *len)
{
    *used = 0;
    while (pull_byte(p, bytes, n, used)) {
        const uint8_t b = p->buf[p->scan];
        if (p->confirming) {
            settle_delivered(p, b);
            continue;
        }
        const size_t pos = (size_t)(p->scan - p->head);
        if (pos < 2u) {
            if (b == (pos == 0u ? TSC_KOBUKI_HEADER0 : TSC_KOBUKI_HEADER1)) {
                p->scan++;
            } else {
                drop_first(p);
            }
        } else if (pos == 2u) {
            if (b < TSC_KOBUKI_PAYLOAD_MIN) {
                p->stats.malformed++;
                drop_first(p);
            } else {
                p->xor_acc = b;
                p->scan++;
            }
        } else if (pos < 3u + p->buf[p->head + 2u]) {
            p->xor_acc ^= b;
            p->scan++;
        } else if (finish_candidate(p, b)) {
            *payload = p->buf + p->head + 3u;
            *len = p->buf[p->head + 2u];
            return true;
        }
    }
    return false;
}

/* ---- payload decoders -------------------------------------------------------------------- */

static uint32_t get_u32(const uint8_t *b)
{
    return (uint32_t)get_u16(b) | ((uint32_t)get_u16(b + 2) << 16);
}

static void get_core_sensors(const uint8_t *d, tsc_kobuki_core_sensors_t *c)
{
    c->timestamp_ms = get_u16(d);
    c->bumper = d[2];
    c->wheel_drop = d[3];
    c->cliff = d[4];
    c->left_encoder = get_u16(d + 5);
    c->right_encoder = get_u16(d + 7);
    c->left_pwm = (int8_t)d[9];
    c->right_pwm = (int8_t)d[10];
    c->buttons = d[11];
    c->charger = d[12];
    c->battery_dv = d[13];
    c->over_current = d[14];
}

static void get_inertia(const uint8_t *d, tsc_kobuki_inertia_t *in)
{
    in->angle_cdeg = (int16_t)get_u16(d);
    in->angle_rate_cdeg_s = (int16_t)get_u16(d + 2);
    memcpy(in->acc, d + 4, sizeof in->acc);
}

/* Raw gyro: frame id, count of 16-bit values (whole samples, at most the buffer), values. */
static bool get_gyro_raw(const uint8_t *d, size_t len, tsc_kobuki_gyro_raw_t *g)
{
    const size_t values = len >= 2u ? d[1] : 0u;
    if (len < 2u || len != 2u + 2u * values || values % 3u != 0u ||
        values / 3u > TSC_KOBUKI_GYRO_SAMPLES_MAX) {
        return false;
    }
    g->frame_id = d[0];
    g->samples = (uint8_t)(values / 3u);
    for (size_t k = 0; k < values; k++) {
        g->xyz[k / 3u][k % 3u] = (int16_t)get_u16(d + 2u + 2u * k);
    }
    return true;
}

static void get_misc(uint8_t id, const uint8_t *d, tsc_kobuki_feedback_t *out)
{
    switch (id) {
    case TSC_KOBUKI_ID_DOCK_IR:
        out->dock_ir.right = d[0];
        out->dock_ir.central = d[1];
        out->dock_ir.left = d[2];
        out->has_dock_ir = true;
        break;
    case TSC_KOBUKI_ID_CLIFF:
        out->cliff.right_adc = get_u16(d);
        out->cliff.central_adc = get_u16(d + 2);
        out->cliff.left_adc = get_u16(d + 4);
        out->has_cliff = true;
        break;
    case TSC_KOBUKI_ID_CURRENT:
        out->current.left_10ma = d[0];
        out->current.right_10ma = d[1];
        out->has_current = true;
        break;
    case TSC_KOBUKI_ID_GP_INPUT:
        out->gp_input.digital = get_u16(d);
        for (size_t k = 0; k < 4u; k++) {
            out->gp_input.analog[k] = get_u16(d + 2u + 2u * k);
        }
        out->has_gp_input = true;
        break;
    default:
        break;
    }
}

static void get_identity(uint8_t id, const uint8_t *d, tsc_kobuki_feedback_t *out)
{
    switch (id) {
    case TSC_KOBUKI_ID_HARDWARE:
        out->hardware_version = get_u32(d);
        out->has_hardware = true;
        break;
    case TSC_KOBUKI_ID_FIRMWARE:
        out->firmware_version = get_u32(d);
        out->has_firmware = true;
        break;
    case TSC_KOBUKI_ID_UNIQUE_ID:
        for (size_t k = 0; k < 3u; k++) {
            out->unique_id[k] = get_u32(d + 4u * k);
        }
        out->has_unique_id = true;
        break;
    case TSC_KOBUKI_ID_CONTROLLER_INFO:
        out->controller.type = d[0];
        out->controller.p_gain = get_u32(d + 1);
        out->controller.i_gain = get_u32(d + 5);
        out->controller.d_gain = get_u32(d + 9);
        out->has_controller = true;
        break;
    default:
        break;
    }
}

/* The data length of a fixed-length feedback sub-payload, 0 for the raw gyro (variable) and
 * for ids this driver does not know. */
static size_t fixed_len(uint8_t id)
{
    switch (id) {
    case TSC_KOBUKI_ID_CORE_SENSORS: return TSC_KOBUKI_LEN_CORE_SENSORS;
    case TSC_KOBUKI_ID_DOCK_IR: return TSC_KOBUKI_LEN_DOCK_IR;
    case TSC_KOBUKI_ID_INERTIA: return TSC_KOBUKI_LEN_INERTIA;
    case TSC_KOBUKI_ID_CLIFF: return TSC_KOBUKI_LEN_CLIFF;
    case TSC_KOBUKI_ID_CURRENT: return TSC_KOBUKI_LEN_CURRENT;
    case TSC_KOBUKI_ID_HARDWARE: return TSC_KOBUKI_LEN_HARDWARE;
    case TSC_KOBUKI_ID_FIRMWARE: return TSC_KOBUKI_LEN_FIRMWARE;
    case TSC_KOBUKI_ID_GP_INPUT: return TSC_KOBUKI_LEN_GP_INPUT;
    case TSC_KOBUKI_ID_UNIQUE_ID: return TSC_KOBUKI_LEN_UNIQUE_ID;
    case TSC_KOBUKI_ID_CONTROLLER_INFO: return TSC_KOBUKI_LEN_CONTROLLER_INFO;
    default: return 0u;
    }
}

/* Decodes one feedback sub-payload; false if its id or length is not one this driver knows. */
static bool get_feedback_sub(uint8_t id, const uint8_t *d, size_t len, tsc_kobuki_feedback_t *out)
{
    if (id == TSC_KOBUKI_ID_GYRO_RAW) {
        if (!get_gyro_raw(d, len, &out->gyro_raw)) {
            return false;
        }
        out->has_gyro_raw = true;
        return true;
    }
    if (len == 0u || len != fixed_len(id)) {
        return false;
    }
    if (id == TSC_KOBUKI_ID_CORE_SENSORS) {
        get_core_sensors(d, &out->core);
        out->has_core_sensors = true;
    } else if (id == TSC_KOBUKI_ID_INERTIA) {
        get_inertia(d, &out->inertia);
        out->has_inertia = true;
    } else {
        get_misc(id, d, out);
        get_identity(id, d, out);
    }
    return true;
}

/* One packet's sub-payloads, each through get (false: unknown, counted); *out cleared first. */
typedef bool (*get_sub_fn)(uint8_t id, const uint8_t *d, size_t len, void *out);

static bool parse_packet(tsc_kobuki_parser_t *p, const uint8_t *bytes, size_t n, size_t *used,
                         get_sub_fn get, void *out, size_t out_size)
{
    const uint8_t *pl;
    size_t len;
    if (!next_payload(p, bytes, n, used, &pl, &len)) {
        return false;
    }
    memset(out, 0, out_size);
    for (size_t at = 0; at < len; at += 2u + pl[at + 1]) {
        if (!get(pl[at], pl + at + 2, pl[at + 1], out)) {
            p->stats.unknown_subpayloads++;
        }
    }
    return true;
}

static bool get_feedback_any(uint8_t id, const uint8_t *d, size_t len, void *out)
{
    return get_feedback_sub(id, d, len, (tsc_kobuki_feedback_t *)out);
}

bool tsc_kobuki_parse_feedback(tsc_kobuki_parser_t *p, const uint8_t *bytes, size_t n,
                               size_t *used, tsc_kobuki_feedback_t *out)
{
    return parse_packet(p, bytes, n, used, get_feedback_any, out, sizeof *out);
}

/* Decodes one command sub-payload; false if its id or length is not one this driver knows. */
static bool get_command_sub(uint8_t id, const uint8_t *d, size_t len, tsc_kobuki_command_t *out)
{
    if (id == TSC_KOBUKI_ID_BASE_CONTROL && len == TSC_KOBUKI_LEN_BASE_CONTROL) {
        out->base.speed_mm_s = (int16_t)get_u16(d);
        out->base.radius_mm = (int16_t)get_u16(d + 2);
        out->has_base_control = true;
    } else if (id == TSC_KOBUKI_ID_REQUEST_EXTRA && len == TSC_KOBUKI_LEN_REQUEST_EXTRA) {
        out->request_flags = get_u16(d);
        out->has_request_extra = true;
    } else if (id == TSC_KOBUKI_ID_GET_CONTROLLER && len == TSC_KOBUKI_LEN_GET_CONTROLLER) {
        out->has_get_controller = true;
    } else {
        return false;
    }
    return true;
}

static bool get_command_any(uint8_t id, const uint8_t *d, size_t len, void *out)
{
    return get_command_sub(id, d, len, (tsc_kobuki_command_t *)out);
}

bool tsc_kobuki_parse_command(tsc_kobuki_parser_t *p, const uint8_t *bytes, size_t n,
                              size_t *used, tsc_kobuki_command_t *out)
{
    return parse_packet(p, bytes, n, used, get_command_any, out, sizeof *out);
}
