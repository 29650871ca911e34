/* Fuzz target: the proto decoders (proto/tsc_codec.h and the generated typed wrappers).
 *
 * Input: id (2 bytes, little-endian: 11 id bits, the top 5 pick flags), dlc byte, then up to 8 payload
 * bytes (missing ones read 0). The frame is decoded as every message of the bus, through
 * tsc_codec_decode and through the typed unpack. Invariants:
 *   - a message accepts the frame only if tsc_proto_find names it (ids never overlap);
 *   - on success, re-encoding the decoded values gives the same id and DLC and the same bits
 *     wherever an active signal lies (other bits and bytes beyond the DLC come back 0), and
 *     the typed struct re-packs to the same frame; the typed values equal the generic ones;
 *   - on failure, values, node id and typed struct are untouched, the fault names the message
 *     and a signal in range, and the generic and typed paths give the same code;
 *   - tsc_codec_raw_signal gives each field's bits (sign-extended) when it lies within the
 *     DLC and EDLC otherwise; a decoded value is raw / raw_per_unit + offset.
 */
#include <string.h>

#include "fuzz_util.h"
#include "tsc_proto.h"

#define MAX_SIGNALS TSC_PROTO_SIGNALS_MAX
#define SENTINEL 0xA5u

/* Bits of the payload that active signals cover, for the page the frame selects. */
static uint64_t covered_bits(const tsc_codec_msg_t *m, const float *values)
{
    const int32_t page = m->mux_signal >= 0 ? (int32_t)values[m->mux_signal] : -1;
    uint64_t mask = 0u;
    for (uint8_t i = 0; i < m->n_signals; i++) {
        const tsc_codec_signal_t *s = &m->signals[i];
        if (s->mux < 0 || (int32_t)s->mux == page) {
            const uint64_t field = s->length >= 64u ? ~(uint64_t)0u : (((uint64_t)1u << s->length) - 1u);
            mask |= field << s->start_bit;
        }
    }
    return mask;
}

static uint64_t payload(const tsc_can_frame_t *f)
{
    uint64_t bits = 0u;
    for (unsigned i = 0; i < TSC_CAN_MAX_DLC && i < f->dlc; i++) {
        bits |= (uint64_t)f->data[i] << (8u * i);
    }
    return bits;
}

/* Same frame where it matters: id, DLC and every covered bit; zeros elsewhere in `out`. */
static void check_same_frame(const char *what, const tsc_codec_msg_t *m, const tsc_can_frame_t *in,
                             const tsc_can_frame_t *out, uint64_t mask)
{
    FUZZ_CHECK(out->id == in->id && out->dlc == in->dlc && out->flags == 0u,
               "%s %s: id 0x%03x dlc %u re-encodes as id 0x%03x dlc %u flags %u", what, m->name,
               (unsigned)in->id, in->dlc, (unsigned)out->id, out->dlc, out->flags);
    const uint64_t a = payload(in), b = payload(out);
    FUZZ_CHECK((a & mask) == (b & mask), "%s %s: payload %016llx re-encodes as %016llx (mask %016llx)",
               what, m->name, (unsigned long long)a, (unsigned long long)b,
               (unsigned long long)mask);
    FUZZ_CHECK((b & ~mask) == 0u, "%s %s: unused bits set: %016llx", what, m->name,
               (unsigned long long)(b & ~mask));
    for (unsigned i = out->dlc; i < TSC_CAN_MAX_DLC; i++) {
        FUZZ_CHECK(out->data[i] == 0u, "%s %s: byte %u beyond the DLC is %u", what, m->name, i,
                   out->data[i]);
    }
}

/* The generic path; returns the code, leaves the decoded values in values. */
static int check_generic(const tsc_codec_msg_t *m, const tsc_can_frame_t *f, float *values)
{
    float before[MAX_SIGNALS];
    memset(values, SENTINEL, MAX_SIGNALS * sizeof *values);
    memcpy(before, values, sizeof before);
    uint8_t node = SENTINEL;
    tsc_codec_fault_t fault = {NULL, 0xFFu};
    const int rc = tsc_codec_decode(m, f, values, &node, &fault);
    const bool mine = tsc_proto_find(f->id, f->flags) == m;
    if (rc != TSC_CODEC_OK) {
        FUZZ_CHECK(memcmp(values, before, sizeof before) == 0 && node == SENTINEL,
                   "%s: refusal %d wrote its outputs", m->name, rc);
        FUZZ_CHECK(fault.msg == m && fault.signal <= m->n_signals, "%s: fault %p signal %u",
                   m->name, (const void *)fault.msg, fault.signal);
        FUZZ_CHECK(mine || rc == TSC_CODEC_EID || rc == TSC_CODEC_EFORMAT,
                   "%s: frame id 0x%03x of another message refused with %d, not EID", m->name,
                   (unsigned)f->id, rc);
        return rc;
    }
    FUZZ_CHECK(mine, "%s accepted id 0x%03x flags %u, which tsc_proto_find does not give it",
               m->name, (unsigned)f->id, f->flags);
    for (uint8_t i = m->n_signals; i < MAX_SIGNALS; i++) {
        FUZZ_CHECK(memcmp(&values[i], &before[i], sizeof values[i]) == 0,
                   "%s: decode wrote values[%u] beyond its %u signals", m->name, i, m->n_signals);
    }
    FUZZ_CHECK(node == (m->per_node ? (f->id & TSC_CAN_NODE_MASK) : 0u), "%s: node %u", m->name,
               node);
    tsc_can_frame_t out;
    tsc_codec_fault_t efault = {NULL, 0u};
    const int erc = tsc_codec_encode(m, node, values, &out, &efault);
    FUZZ_CHECK(erc == TSC_CODEC_OK, "%s: decoded values do not re-encode: %s, signal %u (%s)",
               m->name, tsc_codec_strerror(erc), efault.signal,
               efault.signal > 0u ? m->signals[efault.signal - 1u].name : "-");
    check_same_frame("encode", m, f, &out, covered_bits(m, values));
    return rc;
}

/* tsc_codec_raw_signal: the field's bits (sign-extended) whenever it lies within the DLC, and
 * on a successful decode the value of an active signal is raw / raw_per_unit + offset. */
static void check_raw(const tsc_codec_msg_t *m, const tsc_can_frame_t *f, int rc, const float *values)
{
    const uint64_t bits = payload(f);
    for (uint8_t i = 0; i < m->n_signals; i++) {
        const tsc_codec_signal_t *s = &m->signals[i];
        int32_t raw = 0x5A5A5A5A;
        const int rrc = tsc_codec_raw_signal(m, f, i, &raw);
        const bool inside = (unsigned)s->start_bit + s->length <= 8u * f->dlc;
        FUZZ_CHECK(rrc == (inside ? TSC_CODEC_OK : TSC_CODEC_EDLC) && (inside || raw == 0x5A5A5A5A),
                   "%s.%s: raw_signal %d with DLC %u", m->name, s->name, rrc, f->dlc);
        if (!inside) {
            continue;
        }
        const uint64_t field = (bits >> s->start_bit) &
                               (s->length >= 64u ? ~(uint64_t)0u : (((uint64_t)1u << s->length) - 1u));
        const bool negative = s->is_signed && ((field >> (s->length - 1u)) & 1u) != 0u;
        const int64_t want = negative ? (int64_t)field - ((int64_t)1 << s->length) : (int64_t)field;
        FUZZ_CHECK((int64_t)raw == want, "%s.%s: raw %ld, bits say %lld", m->name, s->name,
                   (long)raw, (long long)want);
        const int32_t page = m->mux_signal >= 0 ? (int32_t)values[m->mux_signal] : -1;
        if (rc == TSC_CODEC_OK && (s->mux < 0 || (int32_t)s->mux == page)) {
            FUZZ_CHECK(values[i] == (float)raw / s->raw_per_unit + s->offset,
                       "%s.%s: decoded %.9g from raw %ld", m->name, s->name, (double)values[i],
                       (long)raw);
        }
    }
}

/* The typed wrappers: same code as the generic path, untouched on failure, same frame on
 * re-pack, and the fields equal the generic values (integers and bools as cast). */
#define TYPED_CHECK(T, unpack_call, pack_call, fields_equal)                                 \
    do {                                                                                  \
        T msg_, before_;                                                                  \
        memset(&msg_, SENTINEL, sizeof msg_);                                             \
        memcpy(&before_, &msg_, sizeof msg_);                                             \
        uint8_t node_ = SENTINEL;                                                         \
        (void)node_;                                                                      \
        const int trc_ = (unpack_call);                                                   \
        FUZZ_CHECK(trc_ == rc, "%s: typed unpack %d, generic %d", m->name, trc_, rc);     \
        if (trc_ != TSC_CODEC_OK) {                                                       \
            FUZZ_CHECK(memcmp(&msg_, &before_, sizeof msg_) == 0, "%s: typed refusal wrote", \
                       m->name);                                                          \
            return;                                                                       \
        }                                                                                 \
        FUZZ_CHECK(fields_equal, "%s: typed fields differ from the generic values", m->name); \
        tsc_can_frame_t out_;                                                             \
        FUZZ_CHECK((pack_call) == TSC_CODEC_OK, "%s: typed struct does not re-pack", m->name); \
        check_same_frame("typed", m, f, &out_, covered_bits(m, v));                       \
    } while (0)

#define PER_NODE(T, prefix, fields_equal)                                                  \
    TYPED_CHECK(T, prefix##_unpack(f, &msg_, &node_, NULL),                                 \
                prefix##_pack(&msg_, node_, &out_, NULL), fields_equal)
#define BROADCAST(T, prefix, fields_equal)                                                 \
    TYPED_CHECK(T, prefix##_unpack(f, &msg_, NULL), prefix##_pack(&msg_, &out_, NULL), fields_equal)

static bool same_u(unsigned field, float value)
{
    return (float)field == value;
}

/* The generic value of signal SIG of message MSG (generated 1-based indices). */
#define V(MSG, SIG) v[TSC_##MSG##_SIG_##SIG - 1u]

static void check_typed(const tsc_codec_msg_t *m, const tsc_can_frame_t *f, int rc, const float *v)
{
    if (m == &tsc_estop_desc) {
        BROADCAST(tsc_estop_msg_t, tsc_estop,
                  same_u(msg_.command, v[0]) && same_u(msg_.target_node, v[1]));
    } else if (m == &tsc_host_heartbeat_desc) {
        BROADCAST(tsc_host_heartbeat_msg_t, tsc_host_heartbeat,
                  same_u(msg_.plan_epoch, v[0]) && same_u(msg_.counter, v[1]) &&
                      same_u(msg_.host_state, v[2]) && same_u(msg_.insecure, V(HOST_HEARTBEAT, INSECURE)) &&
                      same_u(msg_.gone_node, V(HOST_HEARTBEAT, GONE_NODE)));
    } else if (m == &tsc_pose_fix_desc) {
        PER_NODE(tsc_pose_fix_msg_t, tsc_pose_fix,
                 msg_.x_m == v[0] && msg_.y_m == v[1] && msg_.theta_rad == v[2] &&
                     same_u(msg_.theta_valid, v[3]) && msg_.weight == v[4]);
    } else if (m == &tsc_waypoint_desc) {
        PER_NODE(tsc_waypoint_msg_t, tsc_waypoint,
                 same_u(msg_.plan_epoch, v[0]) && same_u(msg_.seq, v[1]) &&
                     same_u(msg_.final, v[2]) && msg_.x_m == v[3] && msg_.y_m == v[4]);
    } else if (m == &tsc_waypoint_ack_desc) {
        PER_NODE(tsc_waypoint_ack_msg_t, tsc_waypoint_ack,
                 same_u(msg_.plan_epoch, v[0]) && same_u(msg_.seq, v[1]) &&
                     same_u(msg_.result, v[2]) && same_u(msg_.queue_depth, v[3]) &&
                     same_u(msg_.bad_signal, v[4]));
    } else if (m == &tsc_config_desc) {
        PER_NODE(tsc_config_msg_t, tsc_config,
                 same_u(msg_.page, v[0]) && msg_.speed_m_s == v[1] && same_u(msg_.profile, v[2]) &&
                     msg_.omega_max_rad_s == v[3] && same_u(msg_.loop_rate_hz, v[4]) &&
                     msg_.p == v[5] && msg_.q == v[6] && msg_.k_1_s == v[7] && msg_.eta == v[8] &&
                     msg_.arrival_radius_m == v[9] && same_u(msg_.heartbeat_timeout_ms, v[10]) &&
                     same_u(msg_.pose_period_ms, v[11]) && same_u(msg_.status_period_ms, v[12]) &&
                     same_u(msg_.heartbeat_period_ms, v[13]) && same_u(msg_.avoid, V(CONFIG, AVOID)) &&
                     msg_.margin_m == V(CONFIG, MARGIN_M) && msg_.min_separation_m == V(CONFIG, MIN_SEPARATION_M));
    } else if (m == &tsc_ack_desc) {
        PER_NODE(tsc_ack_msg_t, tsc_ack,
                 same_u(msg_.function, v[0]) && same_u(msg_.page, v[1]) &&
                     same_u(msg_.result, v[2]) && same_u(msg_.bad_signal, v[3]) &&
                     same_u(msg_.counter, v[4]));
    } else if (m == &tsc_status_desc) {
        PER_NODE(tsc_status_msg_t, tsc_status,
                 same_u(msg_.state, v[0]) && same_u(msg_.saturated, v[1]) &&
                     same_u(msg_.detour, v[2]) && same_u(msg_.base_fault, v[3]) &&
                     same_u(msg_.can_error_passive, v[4]) && same_u(msg_.seq, v[5]) &&
                     same_u(msg_.final, v[6]) && same_u(msg_.queue_depth, v[7]) &&
                     same_u(msg_.avoiding, V(STATUS, AVOIDING)) && same_u(msg_.blocked, V(STATUS, BLOCKED)) &&
                     msg_.alpha_rad == V(STATUS, ALPHA_RAD) && msg_.rho_m == V(STATUS, RHO_M) &&
                     msg_.radius_m == V(STATUS, RADIUS_M));
    } else if (m == &tsc_pose_desc) {
        PER_NODE(tsc_pose_msg_t, tsc_pose,
                 msg_.x_m == v[0] && msg_.y_m == v[1] && msg_.theta_rad == v[2] &&
                     same_u(msg_.counter, v[3]));
    } else if (m == &tsc_diag_desc) {
        PER_NODE(tsc_diag_msg_t, tsc_diag,
                 same_u(msg_.diag_page, V(DIAG, DIAG_PAGE)) && same_u(msg_.can_tx_errors, V(DIAG, CAN_TX_ERRORS)) &&
                     same_u(msg_.can_rx_errors, V(DIAG, CAN_RX_ERRORS)) && same_u(msg_.can_state, V(DIAG, CAN_STATE)) &&
                     same_u(msg_.bus_off_count, V(DIAG, BUS_OFF_COUNT)) &&
                     same_u(msg_.frames_refused, V(DIAG, FRAMES_REFUSED)) &&
                     same_u(msg_.can_rx_overruns, V(DIAG, CAN_RX_OVERRUNS)) &&
                     same_u(msg_.base_bytes_dropped, V(DIAG, BASE_BYTES_DROPPED)) &&
                     same_u(msg_.base_rx_overruns, V(DIAG, BASE_RX_OVERRUNS)) &&
                     same_u(msg_.base_rx_errors, V(DIAG, BASE_RX_ERRORS)) &&
                     same_u(msg_.loop_overruns, V(DIAG, LOOP_OVERRUNS)) && same_u(msg_.base_info, V(DIAG, BASE_INFO)) &&
                     same_u(msg_.hw_major, V(DIAG, HW_MAJOR)) && same_u(msg_.hw_minor, V(DIAG, HW_MINOR)) &&
                     same_u(msg_.hw_patch, V(DIAG, HW_PATCH)) && same_u(msg_.fw_major, V(DIAG, FW_MAJOR)) &&
                     same_u(msg_.fw_minor, V(DIAG, FW_MINOR)) && same_u(msg_.fw_patch, V(DIAG, FW_PATCH)) &&
                     same_u(msg_.unique_id0, V(DIAG, UNIQUE_ID0)) && same_u(msg_.unique_id1, V(DIAG, UNIQUE_ID1)) &&
                     same_u(msg_.unique_id2, V(DIAG, UNIQUE_ID2)) && same_u(msg_.unique_id3, V(DIAG, UNIQUE_ID3)) &&
                     same_u(msg_.unique_id4, V(DIAG, UNIQUE_ID4)) && same_u(msg_.unique_id5, V(DIAG, UNIQUE_ID5)));
    } else if (m == &tsc_auth_desc) {
        PER_NODE(tsc_auth_msg_t, tsc_auth,
                 same_u(msg_.counter, V(AUTH, COUNTER)) && same_u(msg_.mac0, V(AUTH, MAC0)) && same_u(msg_.mac1, V(AUTH, MAC1)) &&
                     same_u(msg_.mac2, V(AUTH, MAC2)));
    } else if (m == &tsc_auth_challenge_desc) {
        PER_NODE(tsc_auth_challenge_msg_t, tsc_auth_challenge,
                 same_u(msg_.target, V(AUTH_CHALLENGE, TARGET)) && same_u(msg_.nonce0, V(AUTH_CHALLENGE, NONCE0)) && same_u(msg_.nonce1, V(AUTH_CHALLENGE, NONCE1)) &&
                     same_u(msg_.nonce2, V(AUTH_CHALLENGE, NONCE2)) && same_u(msg_.nonce3, V(AUTH_CHALLENGE, NONCE3)));
    } else if (m == &tsc_auth_sync_desc) {
        PER_NODE(tsc_auth_sync_msg_t, tsc_auth_sync,
                 same_u(msg_.session_lo, V(AUTH_SYNC, SESSION_LO)) && same_u(msg_.session_hi, V(AUTH_SYNC, SESSION_HI)) &&
                     same_u(msg_.counter_lo, V(AUTH_SYNC, COUNTER_LO)) && same_u(msg_.counter_hi, V(AUTH_SYNC, COUNTER_HI)));
    } else {
        FUZZ_CHECK(m == &tsc_robot_heartbeat_desc, "%s: no typed check", m->name);
        PER_NODE(tsc_robot_heartbeat_msg_t, tsc_robot_heartbeat,
                 same_u(msg_.state, v[0]) && same_u(msg_.profile, v[1]) &&
                     same_u(msg_.insecure, v[2]) && same_u(msg_.fw_major, v[3]) &&
                     same_u(msg_.fw_minor, v[4]) && msg_.speed_m_s == v[5] &&
                     same_u(msg_.plan_epoch, v[6]) && same_u(msg_.counter, v[7]));
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_in_t in = fuzz_in(data, size);
    const uint16_t raw_id = fuzz_u16(&in);
    tsc_can_frame_t f;
    f.id = raw_id & TSC_CAN_ID_MAX;
    const unsigned sel = raw_id >> 11; /* 0..31: a quarter of the inputs carry some flag */
    f.flags = sel >= 24u ? (uint8_t)((sel - 23u) & 7u) : 0u;
    f.dlc = (uint8_t)(fuzz_u8(&in) % (TSC_CAN_MAX_DLC + 1u));
    for (unsigned i = 0; i < TSC_CAN_MAX_DLC; i++) {
        f.data[i] = fuzz_u8(&in);
    }
    for (size_t k = 0; k < TSC_PROTO_MESSAGE_COUNT; k++) {
        const tsc_codec_msg_t *m = tsc_proto_messages[k];
        FUZZ_CHECK(m->n_signals <= MAX_SIGNALS, "%s has %u signals", m->name, m->n_signals);
        float values[MAX_SIGNALS];
        const int rc = check_generic(m, &f, values);
        check_raw(m, &f, rc, values);
        check_typed(m, &f, rc, values);
    }
    return 0;
}
