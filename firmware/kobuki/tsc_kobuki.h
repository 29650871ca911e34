/* Kobuki serial protocol: base-control command encoder and an incremental stream parser.
 *
 * Byte streams in and out only: the port owns the UART (or pipe, or pty). No heap, no stdio,
 * float only, caller-owned storage. Includes nothing from the project (layer rule).
 *
 * Wire format (both directions): 0xAA 0x55 len {id sublen data...}... checksum, where len is
 * the payload size (3..255) and checksum is the xor of len and every payload byte.
 * Multi-byte fields are little-endian.
 *
 * Parser usage (the same loop for feedback and command streams):
 *
 *     size_t off = 0, used;
 *     tsc_kobuki_feedback_t fb;
 *     while (tsc_kobuki_parse_feedback(&parser, rx + off, rx_len - off, &used, &fb)) {
 *         off += used;
 *         ...use fb...
 *     }
 */
#ifndef TSC_KOBUKI_H
#define TSC_KOBUKI_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Kobuki geometry (kobuki_core). */
#define TSC_KOBUKI_WHEELBASE_M      0.230f
#define TSC_KOBUKI_WHEEL_RADIUS_M   0.035f
#define TSC_KOBUKI_TICK_RAD         0.002436916871363930f /* 2578.33 ticks per wheel turn */

/* Framing. */
#define TSC_KOBUKI_HEADER0          0xAAu
#define TSC_KOBUKI_HEADER1          0x55u
#define TSC_KOBUKI_PAYLOAD_MIN      3u    /* one sub-payload with one data byte */
#define TSC_KOBUKI_PACKET_MAX       259u  /* 2 headers + len + 255 payload + checksum */

/* Sub-payload ids and data lengths (kobuki_core's protocol appendix). Ids are per direction:
 * 1 means base control on the command stream and CoreSensors on the feedback stream. */
#define TSC_KOBUKI_ID_BASE_CONTROL   1u   /* command: speed, radius */
#define TSC_KOBUKI_LEN_BASE_CONTROL  4u
#define TSC_KOBUKI_ID_REQUEST_EXTRA  9u   /* command: ask for version / unique id sub-payloads */
#define TSC_KOBUKI_LEN_REQUEST_EXTRA 2u
#define TSC_KOBUKI_ID_GET_CONTROLLER 14u  /* command: ask for Controller Info */
#define TSC_KOBUKI_LEN_GET_CONTROLLER 1u
#define TSC_KOBUKI_ID_CORE_SENSORS   1u   /* streamed at 50 Hz from here to GP input */
#define TSC_KOBUKI_LEN_CORE_SENSORS  15u
#define TSC_KOBUKI_ID_DOCK_IR        3u
#define TSC_KOBUKI_LEN_DOCK_IR       3u
#define TSC_KOBUKI_ID_INERTIA        4u
#define TSC_KOBUKI_LEN_INERTIA       7u
#define TSC_KOBUKI_ID_CLIFF          5u
#define TSC_KOBUKI_LEN_CLIFF         6u
#define TSC_KOBUKI_ID_CURRENT        6u
#define TSC_KOBUKI_LEN_CURRENT       2u
#define TSC_KOBUKI_ID_GYRO_RAW       13u  /* length 2 + 6 * samples */
#define TSC_KOBUKI_ID_GP_INPUT       16u
#define TSC_KOBUKI_LEN_GP_INPUT      16u
#define TSC_KOBUKI_ID_HARDWARE       10u  /* on request from here on */
#define TSC_KOBUKI_LEN_HARDWARE      4u
#define TSC_KOBUKI_ID_FIRMWARE       11u
#define TSC_KOBUKI_LEN_FIRMWARE      4u
#define TSC_KOBUKI_ID_UNIQUE_ID      19u
#define TSC_KOBUKI_LEN_UNIQUE_ID     12u
#define TSC_KOBUKI_ID_CONTROLLER_INFO 21u
#define TSC_KOBUKI_LEN_CONTROLLER_INFO 13u

/* Request Extra flags. */
#define TSC_KOBUKI_REQUEST_HARDWARE  0x01u
#define TSC_KOBUKI_REQUEST_FIRMWARE  0x02u
#define TSC_KOBUKI_REQUEST_UNIQUE_ID 0x08u

/* Raw 3-D gyro: up to 8 (x, y, z) samples per packet (the Kobuki firmware's buffer). */
#define TSC_KOBUKI_GYRO_SAMPLES_MAX  8u
#define TSC_KOBUKI_GYRO_DIGIT_DEG_S  0.00875f /* one raw digit */

/* Whole-packet sizes produced by the encoders. */
#define TSC_KOBUKI_BASE_CONTROL_PACKET_LEN 10u  /* AA 55 06 01 04 s s r r cs */
#define TSC_KOBUKI_COMMAND_PACKET_MAX      17u  /* base control + request extra + get controller */
/* Every feedback sub-payload at once, the raw gyro with TSC_KOBUKI_GYRO_SAMPLES_MAX samples. */
#define TSC_KOBUKI_FEEDBACK_PACKET_MAX                                                          \
    (4u + 2u * 11u + TSC_KOBUKI_LEN_CORE_SENSORS + TSC_KOBUKI_LEN_DOCK_IR +                      \
     TSC_KOBUKI_LEN_INERTIA + TSC_KOBUKI_LEN_CLIFF + TSC_KOBUKI_LEN_CURRENT +                    \
     (2u + 6u * TSC_KOBUKI_GYRO_SAMPLES_MAX) + TSC_KOBUKI_LEN_GP_INPUT +                         \
     TSC_KOBUKI_LEN_HARDWARE + TSC_KOBUKI_LEN_FIRMWARE + TSC_KOBUKI_LEN_UNIQUE_ID +              \
     TSC_KOBUKI_LEN_CONTROLLER_INFO)

/* Gyro angle range: the Inertia angle wraps at +-180 degrees. */
#define TSC_KOBUKI_ANGLE_HALF_TURN_CDEG 18000

typedef enum {
    TSC_KOBUKI_OK = 0,
    TSC_KOBUKI_ENOSPC = -1, /* caller buffer too small */
    TSC_KOBUKI_EINVAL = -2  /* nothing to encode / bad argument */
} tsc_kobuki_err_t;

/* Base control, as on the wire. radius_mm: 0 straight, 1 spin in place (speed is then the
 * wheel rim speed, positive = counter-clockwise), otherwise the turn radius (positive = left). */
typedef struct {
    int16_t speed_mm_s;
    int16_t radius_mm;
} tsc_kobuki_base_control_t;

/* CoreSensors (feedback id 1). Encoders count ticks and wrap at 16 bits. */
typedef struct {
    uint16_t timestamp_ms;  /* wraps at 65536 ms */
    uint8_t bumper;
    uint8_t wheel_drop;
    uint8_t cliff;
    uint16_t left_encoder;
    uint16_t right_encoder;
    int8_t left_pwm;
    int8_t right_pwm;
    uint8_t buttons;
    uint8_t charger;
    uint8_t battery_dv;     /* battery voltage in 0.1 V */
    uint8_t over_current;
} tsc_kobuki_core_sensors_t;

/* Inertia (feedback id 4). angle_cdeg in 1/100 degree, in [-18000, 18000), counter-clockwise
 * positive, zero at power-on. */
typedef struct {
    int16_t angle_cdeg;
    int16_t angle_rate_cdeg_s;
    uint8_t acc[3];         /* unused by the Kobuki, carried for completeness */
} tsc_kobuki_inertia_t;

/* Dock IR (feedback id 3): the docking station's signal bits seen by each receiver. */
typedef struct {
    uint8_t right;
    uint8_t central;
    uint8_t left;
} tsc_kobuki_dock_ir_t;

/* Cliff (feedback id 5): each cliff sensor's ADC reading (0..4095, distance to the floor). */
typedef struct {
    uint16_t right_adc;
    uint16_t central_adc;
    uint16_t left_adc;
} tsc_kobuki_cliff_t;

/* Current (feedback id 6): motor currents in 10 mA. */
typedef struct {
    uint8_t left_10ma;
    uint8_t right_10ma;
} tsc_kobuki_current_t;

/* Raw 3-D gyro (feedback id 13): the samples taken since the last packet, each axis in
 * digits of TSC_KOBUKI_GYRO_DIGIT_DEG_S. On the wire: frame id, the number of 16-bit values
 * that follow (3 per sample), then x y z per sample. */
typedef struct {
    uint8_t frame_id;
    uint8_t samples;        /* 0..TSC_KOBUKI_GYRO_SAMPLES_MAX */
    int16_t xyz[TSC_KOBUKI_GYRO_SAMPLES_MAX][3];
} tsc_kobuki_gyro_raw_t;

/* General Purpose Input (feedback id 16): digital inputs (bits 0-3) and four 12-bit analog
 * inputs; three reserved 16-bit words follow on the wire. */
typedef struct {
    uint16_t digital;
    uint16_t analog[4];
} tsc_kobuki_gp_input_t;

/* Controller Info (feedback id 21): the wheel speed controller's type and gains (x 1000). */
typedef struct {
    uint8_t type;           /* 0 factory default, 1 user set */
    uint32_t p_gain;
    uint32_t i_gain;
    uint32_t d_gain;
} tsc_kobuki_controller_t;

/* Versions are 0x00MMmmpp (major, minor, patch), as kobuki_core prints them M.m.p. */
#define TSC_KOBUKI_VERSION_MAJOR(v) ((unsigned)(((v) >> 16) & 0xFFu))
#define TSC_KOBUKI_VERSION_MINOR(v) ((unsigned)(((v) >> 8) & 0xFFu))
#define TSC_KOBUKI_VERSION_PATCH(v) ((unsigned)((v) & 0xFFu))

/* One feedback packet: the sub-payloads this driver knows, flagged by presence. A sub-payload
 * with a known id but another length is not flagged (counted in unknown_subpayloads). */
typedef struct {
    bool has_core_sensors;
    bool has_dock_ir;
    bool has_inertia;
    bool has_cliff;
    bool has_current;
    bool has_gyro_raw;
    bool has_gp_input;
    bool has_hardware;
    bool has_firmware;
    bool has_unique_id;
    bool has_controller;
    tsc_kobuki_core_sensors_t core;
    tsc_kobuki_dock_ir_t dock_ir;
    tsc_kobuki_inertia_t inertia;
    tsc_kobuki_cliff_t cliff;
    tsc_kobuki_current_t current;
    tsc_kobuki_gyro_raw_t gyro_raw;
    tsc_kobuki_gp_input_t gp_input;
    uint32_t hardware_version;
    uint32_t firmware_version;
    uint32_t unique_id[3];
    tsc_kobuki_controller_t controller;
} tsc_kobuki_feedback_t;

/* One command packet: the commands this driver sends, flagged by presence. */
typedef struct {
    bool has_base_control;
    bool has_request_extra;
    bool has_get_controller;
    tsc_kobuki_base_control_t base;
    uint16_t request_flags;  /* TSC_KOBUKI_REQUEST_* */
} tsc_kobuki_command_t;

/* Counters. Every input byte ends up in at least one of: an accepted packet, bytes_dropped,
 * or tsc_kobuki_parser_pending(); in exactly one unless a packet was rescanned. */
typedef struct {
    uint32_t packets_ok;          /* framed, checksum good, sub-payloads tile the payload */
    uint32_t checksum_errors;
    uint32_t malformed;           /* len < 3, or sub-payload lengths not tiling the payload */
    uint32_t bytes_dropped;       /* garbage and bytes of rejected candidates */
    uint32_t unknown_subpayloads; /* skipped by length: unknown id, or known id at another length */
    uint32_t rescans;             /* accepted packets not followed by a header, rescanned */
} tsc_kobuki_stats_t;

/* Parser state. Treat as opaque; one instance per stream and direction. */
typedef struct {
    uint8_t buf[TSC_KOBUKI_PACKET_MAX + 1u]; /* a packet and the byte after it */
    uint16_t head;         /* start of the unsettled bytes / the candidate */
    uint16_t scan;         /* next byte of buf to examine */
    uint16_t end;          /* bytes held in buf */
    uint16_t accepted_end; /* bytes below this index were delivered in a packet */
    bool confirming;       /* a delivered packet waits for the byte after it */
    uint8_t xor_acc;       /* running checksum of the candidate */
    tsc_kobuki_stats_t stats;
} tsc_kobuki_parser_t;

/* ---- commands ---------------------------------------------------------------------------- */

/* Converts a body twist to the Kobuki's (speed, radius) as kobuki_core does:
 * |omega| < 1e-4 rad/s: straight (radius 0, speed = v);
 * |v| < 1e-4 m/s or |v/omega| < 1.5 mm: spin in place (radius 1, speed = b*omega/2);
 * |v/omega| beyond int16 mm: straight (radius 0, speed = v), the arc is indistinguishable;
 * otherwise radius = v/omega rounded to mm, speed = (radius + sign(radius) b/2) * omega.
 * Values round to nearest and saturate to int16. Non-finite input gives the stop command.
 * Cost: O(1). */
tsc_kobuki_base_control_t tsc_kobuki_base_control_from_twist(float v_m_s, float omega_rad_s);

/* The inverse, as a Kobuki executes it (used by the plant and for checks). radius -1 is read
 * as a clockwise spin, the limit of the general formula. Cost: O(1). */
void tsc_kobuki_base_control_to_twist(const tsc_kobuki_base_control_t *cmd, float *v_m_s,
                                      float *omega_rad_s);

/* Writes one base-control packet (TSC_KOBUKI_BASE_CONTROL_PACKET_LEN bytes) into buf.
 * Returns the number of bytes written, or TSC_KOBUKI_ENOSPC if cap is too small. */
int tsc_kobuki_encode_base_control(const tsc_kobuki_base_control_t *cmd, uint8_t *buf,
                                   size_t cap);

/* Writes one command packet with the commands flagged present, in id order (base control,
 * request extra, get controller). kobuki_core sends one command per packet; so does the
 * robot loop. Returns the number of bytes written (at most TSC_KOBUKI_COMMAND_PACKET_MAX),
 * TSC_KOBUKI_EINVAL if none is flagged, TSC_KOBUKI_ENOSPC if cap is too small. */
int tsc_kobuki_encode_command(const tsc_kobuki_command_t *cmd, uint8_t *buf, size_t cap);

/* Writes one feedback packet with the sub-payloads flagged present, in id order (a real
 * Kobuki's 50 Hz packet: CoreSensors, Dock IR, Inertia, Cliff, Current, raw gyro, GP input;
 * its answer to Request Extra: hardware, firmware, unique id). Returns the number of bytes
 * written (at most TSC_KOBUKI_FEEDBACK_PACKET_MAX), TSC_KOBUKI_EINVAL if none is flagged or
 * the raw gyro has more than TSC_KOBUKI_GYRO_SAMPLES_MAX samples, TSC_KOBUKI_ENOSPC if cap is
 * too small. */
int tsc_kobuki_encode_feedback(const tsc_kobuki_feedback_t *fb, uint8_t *buf, size_t cap);

/* ---- parser ------------------------------------------------------------------------------ */

/* Resets the parser and its counters. */
void tsc_kobuki_parser_init(tsc_kobuki_parser_t *p);

/* Feeds bytes[0..n) until one packet is accepted or the input is used up.
 * Returns true when *out holds a newly accepted packet; *used is set to the number of input
 * bytes consumed (<= n). Call again with the remaining bytes (n may be 0: held bytes are
 * examined first) until it returns false, which means every input byte has been consumed.
 * A packet with only unknown sub-payloads is returned with nothing flagged.
 * Resync: the scan looks for 0xAA 0x55; a rejected candidate (bad length, checksum or
 * sub-payload structure) gives up only its first byte and the scan resumes after it, so a
 * real packet behind a false header or a truncated packet is still found. The xor checksum
 * is 8 bits, so garbage validates about once per 256 candidates: an accepted packet whose
 * next byte is not 0xAA is therefore rescanned too (stats.rescans), and a real packet it
 * overlapped is found as well, unless the false packet ends exactly where a real header
 * follows (then the bytes are indistinguishable from two valid packets). The false one has
 * already been delivered, which no framing can prevent: consumers should sanity-check values.
 * Packets are delivered as soon as their checksum byte arrives; a false header delays the
 * packets it covers until its claimed length (at most 255 bytes) has arrived, never loses them.
 * Cost: O(1) per examined byte plus O(len) per complete candidate; a byte is examined once
 * per candidate covering it: once or twice in a clean stream, a bounded number of times
 * (at most ~130) for adversarial input.
 * Preconditions: p initialised; bytes valid for n bytes (may be NULL if n == 0); used and out
 * non-NULL. Do not mix the two directions on one parser. */
bool tsc_kobuki_parse_feedback(tsc_kobuki_parser_t *p, const uint8_t *bytes, size_t n,
                               size_t *used, tsc_kobuki_feedback_t *out);

/* Same, for the command direction: base control, request extra and get controller gain are
 * decoded, other commands skipped by length (the plant's side of the stream). */
bool tsc_kobuki_parse_command(tsc_kobuki_parser_t *p, const uint8_t *bytes, size_t n,
                              size_t *used, tsc_kobuki_command_t *out);

/* Bytes held by the parser that are not yet accepted or dropped. */
size_t tsc_kobuki_parser_pending(const tsc_kobuki_parser_t *p);

#endif
