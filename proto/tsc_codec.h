/* Table-driven CAN codec for the fleet bus (classic CAN 2.0A, 8-byte payloads).
 *
 * The tables come from proto/tsc.dbc: proto/gen_codec.py turns the DBC into
 * build/gen/tsc_proto.{h,c} (message descriptors, typed structs and pack/unpack
 * wrappers). This module is the one mechanism that packs and checks every signal.
 *
 * Rules, for both directions:
 *   physical = raw / raw_per_unit + offset      (raw_per_unit = 1 / DBC factor, an integer)
 *   raw      = round-to-nearest-even((physical - offset) * raw_per_unit), in float
 *              (Python's round() and cantools agree; vectors stay clear of ties)
 *   a non-finite physical value, a value outside the DBC's [min|max], a raw value
 *   outside [raw_min, raw_max], a wrong DLC, an extended/remote frame or an unknown
 *   multiplexer page is refused, and the fault names the message and the signal.
 *
 * Pure C99, float only, no heap, no stdio; usable in firmware and on the host.
 */
#ifndef TSC_CODEC_H
#define TSC_CODEC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define TSC_CAN_MAX_DLC 8u
#define TSC_CAN_FLAG_EXT 0x01u /* 29-bit identifier (never used on this bus) */
#define TSC_CAN_FLAG_RTR 0x02u /* remote request (never used on this bus) */
#define TSC_CAN_FLAG_ERR 0x04u /* error frame reported by the controller */

/* Frame id layout: (function << 7) | node. */
#define TSC_CAN_NODE_BITS 7u
#define TSC_CAN_NODE_MASK 0x7Fu
#define TSC_CAN_ID_MAX 0x7FFu
#define TSC_NODE_ID_MIN 1u
#define TSC_NODE_ID_MAX 127u
#define TSC_NODE_BROADCAST 0u

/* One CAN frame as the ports and the codec see it. */
typedef struct {
    uint32_t id;    /* 11-bit identifier */
    uint8_t dlc;    /* payload length, 0..8 */
    uint8_t flags;  /* TSC_CAN_FLAG_* */
    uint8_t data[TSC_CAN_MAX_DLC];
} tsc_can_frame_t;

/* Negative result codes. */
typedef enum {
    TSC_CODEC_OK = 0,
    TSC_CODEC_EARG = -1,    /* NULL pointer or node id out of 0..127 */
    TSC_CODEC_EID = -2,     /* frame id does not belong to this message */
    TSC_CODEC_EFORMAT = -3, /* extended, remote or error frame */
    TSC_CODEC_EDLC = -4,    /* DLC differs from the DBC length */
    TSC_CODEC_ENAN = -5,    /* physical value is NaN or infinite */
    TSC_CODEC_ERANGE = -6,  /* value outside the DBC range */
    TSC_CODEC_EMUX = -7     /* multiplexer value with no page in the DBC */
} tsc_codec_err_t;

/* Message and signal names in the generated tables. A build that never shows them (the MCU
 * image: robots name a bad signal by its index, BadSignal) defines TSC_CODEC_NO_NAMES, which
 * leaves the name members out of the descriptors (4 bytes each) together with their strings
 * and the tsc_wire_*_name() functions. TSC_CODEC_NAME("X") is the initializer of a name
 * member, comma included, or nothing. */
#ifdef TSC_CODEC_NO_NAMES
#define TSC_CODEC_NAME(s)
#else
#define TSC_CODEC_NAME(s) s,
#endif

/* One signal of a message (little-endian/Intel layout only). */
typedef struct {
#ifndef TSC_CODEC_NO_NAMES
    const char *name;  /* DBC signal name, e.g. "X_m" */
#endif
    int8_t mux;        /* page this signal belongs to (0..127), -1 = always present */
    uint8_t start_bit; /* LSB position in the little-endian payload */
    uint8_t length;    /* bits, 1..32 */
    bool is_signed;    /* two's complement */
    float raw_per_unit; /* 1 / DBC factor; the generator admits only integers here */
    float offset;
    float min;         /* physical range from the DBC (raw range: tsc_codec_raw_range) */
    float max;
} tsc_codec_signal_t;

/* Whether a frame of a message is followed by its authenticator (TSC_AUTH, proto/tsc_auth.h):
 * the DBC's TSC_Auth attribute. */
#define TSC_CODEC_AUTH_OPEN 0u      /* never: anyone may send it */
#define TSC_CODEC_AUTH_MAC 1u       /* always (when the sender holds the fleet key) */
#define TSC_CODEC_AUTH_BUT_STOP 2u  /* TSC_ESTOP: a STOP is open to all, a CLEAR is authenticated */

/* Who sends a message (the DBC's transmitters). */
#define TSC_CODEC_SENDER_HOST 1u   /* the host */
#define TSC_CODEC_SENDER_ROBOT 2u  /* robot n at id + n */
#define TSC_CODEC_SENDER_ANY 3u    /* either: node n at id + n, the host at node 0 */

/* One message. Per-node messages are described at node 0; node n uses id + n. */
typedef struct {
#ifndef TSC_CODEC_NO_NAMES
    const char *name;   /* DBC message name, e.g. "TSC_WAYPOINT" */
#endif
    uint16_t id;        /* frame id (node 0 for per-node messages) */
    uint8_t dlc;
    bool per_node;
    int8_t mux_signal;  /* index of the multiplexer signal, -1 = none */
    uint8_t n_signals;
    const tsc_codec_signal_t *signals;
    uint8_t auth;       /* TSC_CODEC_AUTH_* */
    uint8_t sender;     /* TSC_CODEC_SENDER_* */
} tsc_codec_msg_t;

/* Where a refusal happened. signal is 1-based (as on the wire in BadSignal);
 * 0 means the frame as a whole (id, format, DLC). */
typedef struct {
    const tsc_codec_msg_t *msg; /* NULL if no message matched */
    uint8_t signal;
} tsc_codec_fault_t;

/* Encode values[0..n_signals-1] (physical units, DBC order) into *out.
 * For per-node messages node_id (0..127) is added to the id; otherwise it must be 0.
 * Signals of other multiplexer pages than values[mux_signal] are ignored.
 * Returns TSC_CODEC_OK, or a negative code with *fault set (fault may be NULL);
 * *out is written only on success. Cost: O(n_signals), no allocation. */
int tsc_codec_encode(const tsc_codec_msg_t *msg, uint8_t node_id, const float *values,
                     tsc_can_frame_t *out, tsc_codec_fault_t *fault);

/* Decode *in as msg into values[0..n_signals-1] (physical units; signals of other
 * multiplexer pages read 0) and *node_id (0 for broadcast messages; may be NULL).
 * Returns TSC_CODEC_OK, or a negative code with *fault set; values and *node_id are
 * written only on success. Cost: O(n_signals), no allocation. */
int tsc_codec_decode(const tsc_codec_msg_t *msg, const tsc_can_frame_t *in, float *values,
                     uint8_t *node_id, tsc_codec_fault_t *fault);

/* The raw bits of signal `index` (0-based) of *in, without any range check, for echoing
 * fields of a refused frame in its nack. Returns TSC_CODEC_OK, or TSC_CODEC_EDLC if the
 * signal lies beyond the frame's DLC, TSC_CODEC_EARG for a bad index. Cost: O(1). */
int tsc_codec_raw_signal(const tsc_codec_msg_t *msg, const tsc_can_frame_t *in, uint8_t index,
                         int32_t *raw);

/* The signal's range in raw units: lrintf((min - offset) * raw_per_unit) and the same of max,
 * exact (the generator checks that binary32 gives the DBC's raw values). Cost: O(1). */
void tsc_codec_raw_range(const tsc_codec_signal_t *sig, int32_t *raw_min, int32_t *raw_max);

/* True if id (with flags) is a frame of msg: the exact id for broadcast messages,
 * id - node for per-node ones. */
bool tsc_codec_matches(const tsc_codec_msg_t *msg, uint32_t id, uint8_t flags);

/* The message in table[0..n-1] that id belongs to, or NULL. Cost: O(n). */
const tsc_codec_msg_t *tsc_codec_find(const tsc_codec_msg_t *const *table, size_t n,
                                      uint32_t id, uint8_t flags);

/* Short English name of a result code, e.g. "value out of range". */
const char *tsc_codec_strerror(int code);

#endif
