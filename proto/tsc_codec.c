/* Table-driven CAN codec: bit packing, scaling and range checks (see tsc_codec.h). */
#include "tsc_codec.h"

#include <math.h>

static void set_fault(tsc_codec_fault_t *fault, const tsc_codec_msg_t *msg, uint8_t signal)
{
    if (fault != NULL) {
        fault->msg = msg;
        fault->signal = signal;
    }
}

static uint64_t payload_get(const uint8_t *data)
{
    uint64_t bits = 0u;
    for (unsigned i = 0u; i < TSC_CAN_MAX_DLC; i++) {
        bits |= (uint64_t)data[i] << (8u * i);
    }
    return bits;
}

static void payload_put(uint64_t bits, uint8_t *data)
{
    for (unsigned i = 0u; i < TSC_CAN_MAX_DLC; i++) {
        data[i] = (uint8_t)(bits >> (8u * i));
    }
}

static uint64_t field_mask(uint8_t length)
{
    return (length >= 64u) ? ~(uint64_t)0u : (((uint64_t)1u << length) - 1u);
}

/* Signals present for this page: the always-present ones and those of the page. */
static bool signal_active(const tsc_codec_signal_t *sig, int32_t page)
{
    return sig->mux < 0 || (int32_t)sig->mux == page;
}

static bool page_exists(const tsc_codec_msg_t *msg, int32_t page)
{
    for (uint8_t i = 0u; i < msg->n_signals; i++) {
        if ((int32_t)msg->signals[i].mux == page) {
            return true;
        }
    }
    return false;
}

static int32_t raw_extract(const tsc_codec_signal_t *sig, uint64_t bits)
{
    uint64_t field = (bits >> sig->start_bit) & field_mask(sig->length);
    if (sig->is_signed && ((field >> (sig->length - 1u)) & 1u) != 0u) {
        return (int32_t)((int64_t)field - ((int64_t)1 << sig->length));
    }
    return (int32_t)field;
}

void tsc_codec_raw_range(const tsc_codec_signal_t *sig, int32_t *raw_min, int32_t *raw_max)
{
    *raw_min = (int32_t)lrintf((sig->min - sig->offset) * sig->raw_per_unit);
    *raw_max = (int32_t)lrintf((sig->max - sig->offset) * sig->raw_per_unit);
}

static bool raw_in_range(const tsc_codec_signal_t *sig, long raw)
{
    int32_t lo, hi;
    tsc_codec_raw_range(sig, &lo, &hi);
    return raw >= (long)lo && raw <= (long)hi;
}

/* Physical to raw with every check. Returns 0 or a negative code. */
static int raw_from_physical(const tsc_codec_signal_t *sig, float phys, int32_t *raw)
{
    if (!isfinite(phys)) {
        return TSC_CODEC_ENAN;
    }
    if (phys < sig->min || phys > sig->max) {
        return TSC_CODEC_ERANGE;
    }
    long r = lrintf((phys - sig->offset) * sig->raw_per_unit);
    if (!raw_in_range(sig, r)) {
        return TSC_CODEC_ERANGE;
    }
    *raw = (int32_t)r;
    return TSC_CODEC_OK;
}

bool tsc_codec_matches(const tsc_codec_msg_t *msg, uint32_t id, uint8_t flags)
{
    if (msg == NULL || (flags & (TSC_CAN_FLAG_EXT | TSC_CAN_FLAG_RTR | TSC_CAN_FLAG_ERR)) != 0u ||
        id > TSC_CAN_ID_MAX) {
        return false;
    }
    if (msg->per_node) {
        return (id & ~(uint32_t)TSC_CAN_NODE_MASK) == msg->id;
    }
    return id == msg->id;
}

const tsc_codec_msg_t *tsc_codec_find(const tsc_codec_msg_t *const *table, size_t n,
                                      uint32_t id, uint8_t flags)
{
    for (size_t i = 0u; i < n; i++) {
        if (tsc_codec_matches(table[i], id, flags)) {
            return table[i];
        }
    }
    return NULL;
}

int tsc_codec_encode(const tsc_codec_msg_t *msg, uint8_t node_id, const float *values,
                     tsc_can_frame_t *out, tsc_codec_fault_t *fault)
{
    set_fault(fault, msg, 0u);
    if (msg == NULL || values == NULL || out == NULL || node_id > TSC_NODE_ID_MAX ||
        (!msg->per_node && node_id != 0u)) {
        return TSC_CODEC_EARG;
    }
    int32_t page = -1;
    if (msg->mux_signal >= 0) {
        const tsc_codec_signal_t *sel = &msg->signals[msg->mux_signal];
        int rc = raw_from_physical(sel, values[msg->mux_signal], &page);
        if (rc != TSC_CODEC_OK) {
            set_fault(fault, msg, (uint8_t)(msg->mux_signal + 1));
            return rc;
        }
        if (!page_exists(msg, page)) {
            set_fault(fault, msg, (uint8_t)(msg->mux_signal + 1));
            return TSC_CODEC_EMUX;
        }
    }
    uint64_t bits = 0u;
    for (uint8_t i = 0u; i < msg->n_signals; i++) {
        const tsc_codec_signal_t *sig = &msg->signals[i];
        if (!signal_active(sig, page)) {
            continue;
        }
        int32_t raw = 0;
        int rc = raw_from_physical(sig, values[i], &raw);
        if (rc != TSC_CODEC_OK) {
            set_fault(fault, msg, (uint8_t)(i + 1u));
            return rc;
        }
        bits |= ((uint64_t)(uint32_t)raw & field_mask(sig->length)) << sig->start_bit;
    }
    out->id = (uint32_t)msg->id + (msg->per_node ? node_id : 0u);
    out->dlc = msg->dlc;
    out->flags = 0u;
    payload_put(bits, out->data);
    for (uint8_t i = msg->dlc; i < TSC_CAN_MAX_DLC; i++) {
        out->data[i] = 0u;
    }
    return TSC_CODEC_OK;
}

int tsc_codec_decode(const tsc_codec_msg_t *msg, const tsc_can_frame_t *in, float *values,
                     uint8_t *node_id, tsc_codec_fault_t *fault)
{
    set_fault(fault, msg, 0u);
    if (msg == NULL || in == NULL || values == NULL) {
        return TSC_CODEC_EARG;
    }
    if ((in->flags & (TSC_CAN_FLAG_EXT | TSC_CAN_FLAG_RTR | TSC_CAN_FLAG_ERR)) != 0u) {
        return TSC_CODEC_EFORMAT;
    }
    if (!tsc_codec_matches(msg, in->id, in->flags)) {
        return TSC_CODEC_EID;
    }
    if (in->dlc != msg->dlc) {
        return TSC_CODEC_EDLC;
    }
    uint8_t data[TSC_CAN_MAX_DLC] = {0};
    for (uint8_t i = 0u; i < msg->dlc; i++) {
        data[i] = in->data[i];
    }
    uint64_t bits = payload_get(data);
    int32_t page = -1;
    if (msg->mux_signal >= 0) {
        const tsc_codec_signal_t *sel = &msg->signals[msg->mux_signal];
        page = raw_extract(sel, bits);
        if (!raw_in_range(sel, page)) {
            set_fault(fault, msg, (uint8_t)(msg->mux_signal + 1));
            return TSC_CODEC_ERANGE;
        }
        if (!page_exists(msg, page)) {
            set_fault(fault, msg, (uint8_t)(msg->mux_signal + 1));
            return TSC_CODEC_EMUX;
        }
    }
    /* Check everything before writing anything: the caller's values stay intact. */
    for (uint8_t i = 0u; i < msg->n_signals; i++) {
        const tsc_codec_signal_t *sig = &msg->signals[i];
        if (!signal_active(sig, page)) {
            continue;
        }
        int32_t raw = raw_extract(sig, bits);
        if (!raw_in_range(sig, raw)) {
            set_fault(fault, msg, (uint8_t)(i + 1u));
            return TSC_CODEC_ERANGE;
        }
    }
    for (uint8_t i = 0u; i < msg->n_signals; i++) {
        const tsc_codec_signal_t *sig = &msg->signals[i];
        values[i] = signal_active(sig, page)
                        ? (float)raw_extract(sig, bits) / sig->raw_per_unit + sig->offset
                        : 0.0f;
    }
    if (node_id != NULL) {
        *node_id = msg->per_node ? (uint8_t)(in->id & TSC_CAN_NODE_MASK) : 0u;
    }
    return TSC_CODEC_OK;
}

int tsc_codec_raw_signal(const tsc_codec_msg_t *msg, const tsc_can_frame_t *in, uint8_t index,
                         int32_t *raw)
{
    if (msg == NULL || in == NULL || raw == NULL || index >= msg->n_signals) {
        return TSC_CODEC_EARG;
    }
    const tsc_codec_signal_t *sig = &msg->signals[index];
    if ((unsigned)sig->start_bit + sig->length > 8u * (unsigned)in->dlc || in->dlc > TSC_CAN_MAX_DLC) {
        return TSC_CODEC_EDLC;
    }
    *raw = raw_extract(sig, payload_get(in->data));
    return TSC_CODEC_OK;
}

const char *tsc_codec_strerror(int code)
{
    switch (code) {
    case TSC_CODEC_OK: return "ok";
    case TSC_CODEC_EARG: return "bad argument";
    case TSC_CODEC_EID: return "frame id is not this message";
    case TSC_CODEC_EFORMAT: return "extended, remote or error frame";
    case TSC_CODEC_EDLC: return "wrong DLC";
    case TSC_CODEC_ENAN: return "value is not finite";
    case TSC_CODEC_ERANGE: return "value out of range";
    case TSC_CODEC_EMUX: return "unknown multiplexer page";
    default: return "unknown error";
    }
}
