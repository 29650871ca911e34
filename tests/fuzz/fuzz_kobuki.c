/* Fuzz target: the Kobuki stream parser (firmware/kobuki/tsc_kobuki.h), both directions.
 *
 * Input: a mode byte (bit 0: command stream, else feedback), 4 seed bytes for the chunk
 * sizes (0 to 300 bytes, empty calls included), then the stream. The parser is called the
 * documented way (again with the rest of the chunk until it returns false), then drained
 * with n = 0. Invariants, beside ASan/UBSan:
 *   - *used <= n, and == n when it returns false; a chunk yields at most as many packets as
 *     the bytes the parser can hold plus the chunk (bounded work); pending <= one packet plus
 *     one byte;
 *   - every accepted packet is a real packet of the stream: it ends where the pending bytes
 *     begin, has the headers, its length, a good checksum and tiling sub-payloads, and the
 *     decoded output (flags, every field of every sub-payload, unknown_subpayloads) equals a
 *     reference decode of it;
 *   - byte accounting (the stats comment of the header): every settled byte (before the
 *     pending ones) is in an accepted packet or counted in bytes_dropped, in exactly one of
 *     them while no packet was rescanned; after a rescan a byte may be in both (a packet's
 *     tail given up again), so then: bytes in no packet <= bytes_dropped <= settled bytes;
 *     packets overlap only after a rescan; packets_ok counts the packets returned.
 */
#include <string.h>

#include "fuzz_util.h"
#include "kobuki/tsc_kobuki.h"

#define STREAM_MAX 16384u
#define HELD_MAX (TSC_KOBUKI_PACKET_MAX + 1u)

typedef struct {
    const uint8_t *s;        /* the stream */
    size_t len;
    bool command;            /* direction */
    tsc_kobuki_parser_t p;
    size_t consumed;         /* stream bytes handed to the parser so far */
    uint8_t covered[STREAM_MAX];
    size_t frontier;         /* no packet can start before this any more */
    size_t uncovered_below;  /* bytes below frontier in no packet */
    size_t last_start;       /* start of the last accepted packet (starts only increase) */
    uint32_t packets;
    bool overlap;
} run_t;

static run_t run;

static size_t uncovered(size_t from, size_t to)
{
    size_t n = 0;
    for (size_t k = from; k < to; k++) {
        n += run.covered[k] == 0u;
    }
    return n;
}

/* Settled bytes in no packet, [0, to), with to >= frontier. */
static size_t uncovered_to(size_t to)
{
    FUZZ_CHECK(to >= run.frontier, "settled point %zu moved back behind %zu", to, run.frontier);
    return run.uncovered_below + uncovered(run.frontier, to);
}

/* Bytes older than the parser's buffer can never join a packet again. */
static void advance_frontier(void)
{
    if (run.consumed > HELD_MAX && run.consumed - HELD_MAX > run.frontier) {
        const size_t to = run.consumed - HELD_MAX;
        run.uncovered_below += uncovered(run.frontier, to);
        run.frontier = to;
    }
}

static bool tiles(const uint8_t *pl, size_t len)
{
    size_t at = 0;
    while (at + 2u <= len) {
        at += 2u + pl[at + 1];
    }
    return at == len;
}

static uint16_t u16(const uint8_t *d)
{
    return (uint16_t)(d[0] | (d[1] << 8));
}

static uint32_t u32(const uint8_t *d)
{
    return (uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) | ((uint32_t)d[3] << 24);
}

/* Reference decode of one feedback sub-payload, written from the wire format (the protocol
 * appendix as the header lists it): false for an id this driver does not know or a known id
 * at another length. */
static bool ref_feedback_sub(uint8_t id, const uint8_t *d, size_t len, tsc_kobuki_feedback_t *fb)
{
    if (id == 1u && len == 15u) {
        fb->has_core_sensors = true;
        fb->core.timestamp_ms = u16(d);
        fb->core.bumper = d[2];
        fb->core.wheel_drop = d[3];
        fb->core.cliff = d[4];
        fb->core.left_encoder = u16(d + 5);
        fb->core.right_encoder = u16(d + 7);
        fb->core.left_pwm = (int8_t)d[9];
        fb->core.right_pwm = (int8_t)d[10];
        fb->core.buttons = d[11];
        fb->core.charger = d[12];
        fb->core.battery_dv = d[13];
        fb->core.over_current = d[14];
    } else if (id == 3u && len == 3u) {
        fb->has_dock_ir = true;
        fb->dock_ir = (tsc_kobuki_dock_ir_t){d[0], d[1], d[2]};
    } else if (id == 4u && len == 7u) {
        fb->has_inertia = true;
        fb->inertia.angle_cdeg = (int16_t)u16(d);
        fb->inertia.angle_rate_cdeg_s = (int16_t)u16(d + 2);
        memcpy(fb->inertia.acc, d + 4, 3);
    } else if (id == 5u && len == 6u) {
        fb->has_cliff = true;
        fb->cliff = (tsc_kobuki_cliff_t){u16(d), u16(d + 2), u16(d + 4)};
    } else if (id == 6u && len == 2u) {
        fb->has_current = true;
        fb->current = (tsc_kobuki_current_t){d[0], d[1]};
    } else if ((id == 10u || id == 11u) && len == 4u) {
        *(id == 10u ? &fb->hardware_version : &fb->firmware_version) = u32(d);
        *(id == 10u ? &fb->has_hardware : &fb->has_firmware) = true;
    } else if (id == 13u && len >= 2u && d[1] % 3u == 0u && d[1] <= 24u && len == 2u + 2u * d[1]) {
        fb->has_gyro_raw = true;
        fb->gyro_raw.frame_id = d[0];
        fb->gyro_raw.samples = (uint8_t)(d[1] / 3u);
        for (size_t k = 0; k < d[1]; k++) {
            fb->gyro_raw.xyz[k / 3u][k % 3u] = (int16_t)u16(d + 2 + 2 * k);
        }
    } else if (id == 16u && len == 16u) {
        fb->has_gp_input = true;
        fb->gp_input.digital = u16(d);
        for (size_t k = 0; k < 4; k++) {
            fb->gp_input.analog[k] = u16(d + 2 + 2 * k);
        }
    } else if (id == 19u && len == 12u) {
        fb->has_unique_id = true;
        for (size_t k = 0; k < 3; k++) {
            fb->unique_id[k] = u32(d + 4 * k);
        }
    } else if (id == 21u && len == 13u) {
        fb->has_controller = true;
        fb->controller = (tsc_kobuki_controller_t){d[0], u32(d + 1), u32(d + 5), u32(d + 9)};
    } else {
        return false;
    }
    return true;
}

static void ref_feedback(const uint8_t *pl, size_t len, tsc_kobuki_feedback_t *fb, uint32_t *unknown)
{
    memset(fb, 0, sizeof *fb);
    *unknown = 0;
    for (size_t at = 0; at < len; at += 2u + pl[at + 1]) {
        if (!ref_feedback_sub(pl[at], pl + at + 2, pl[at + 1], fb)) {
            (*unknown)++;
        }
    }
}

#define SAME(flag, field) (!a->flag || memcmp(&a->field, &b->field, sizeof a->field) == 0)

/* Field by field (a struct compare would see padding). */
static bool same_feedback(const tsc_kobuki_feedback_t *a, const tsc_kobuki_feedback_t *b)
{
    if (a->has_core_sensors != b->has_core_sensors || a->has_inertia != b->has_inertia ||
        a->has_dock_ir != b->has_dock_ir || a->has_cliff != b->has_cliff ||
        a->has_current != b->has_current || a->has_gyro_raw != b->has_gyro_raw ||
        a->has_gp_input != b->has_gp_input || a->has_hardware != b->has_hardware ||
        a->has_firmware != b->has_firmware || a->has_unique_id != b->has_unique_id ||
        a->has_controller != b->has_controller) {
        return false;
    }
    const tsc_kobuki_core_sensors_t *x = &a->core, *y = &b->core;
    const bool core = !a->has_core_sensors ||
                      (x->timestamp_ms == y->timestamp_ms && x->bumper == y->bumper &&
                       x->wheel_drop == y->wheel_drop && x->cliff == y->cliff &&
                       x->left_encoder == y->left_encoder && x->right_encoder == y->right_encoder &&
                       x->left_pwm == y->left_pwm && x->right_pwm == y->right_pwm &&
                       x->buttons == y->buttons && x->charger == y->charger &&
                       x->battery_dv == y->battery_dv && x->over_current == y->over_current);
    const bool inertia = !a->has_inertia ||
                         (a->inertia.angle_cdeg == b->inertia.angle_cdeg &&
                          a->inertia.angle_rate_cdeg_s == b->inertia.angle_rate_cdeg_s &&
                          memcmp(a->inertia.acc, b->inertia.acc, 3) == 0);
    const bool gyro = !a->has_gyro_raw ||
                      (a->gyro_raw.frame_id == b->gyro_raw.frame_id &&
                       a->gyro_raw.samples == b->gyro_raw.samples &&
                       memcmp(a->gyro_raw.xyz, b->gyro_raw.xyz, 6u * a->gyro_raw.samples) == 0);
    const bool ctl = !a->has_controller ||
                     (a->controller.type == b->controller.type &&
                      a->controller.p_gain == b->controller.p_gain &&
                      a->controller.i_gain == b->controller.i_gain &&
                      a->controller.d_gain == b->controller.d_gain);
    return core && inertia && gyro && ctl && SAME(has_dock_ir, dock_ir) && SAME(has_cliff, cliff) &&
           SAME(has_current, current) && SAME(has_gp_input, gp_input) &&
           SAME(has_hardware, hardware_version) && SAME(has_firmware, firmware_version) &&
           SAME(has_unique_id, unique_id);
}

static void ref_command(const uint8_t *pl, size_t len, tsc_kobuki_command_t *c, uint32_t *unknown)
{
    memset(c, 0, sizeof *c);
    *unknown = 0;
    for (size_t at = 0; at < len; at += 2u + pl[at + 1]) {
        if (pl[at] == 1u && pl[at + 1] == 4u) {
            c->has_base_control = true;
            c->base.speed_mm_s = (int16_t)u16(pl + at + 2);
            c->base.radius_mm = (int16_t)u16(pl + at + 4);
        } else if (pl[at] == 9u && pl[at + 1] == 2u) {
            c->has_request_extra = true;
            c->request_flags = u16(pl + at + 2);
        } else if (pl[at] == 14u && pl[at + 1] == 1u) {
            c->has_get_controller = true;
        } else {
            (*unknown)++;
        }
    }
}

static bool same_command(const tsc_kobuki_command_t *a, const tsc_kobuki_command_t *b)
{
    return a->has_base_control == b->has_base_control &&
           a->has_request_extra == b->has_request_extra &&
           a->has_get_controller == b->has_get_controller &&
           (!a->has_base_control || (a->base.speed_mm_s == b->base.speed_mm_s &&
                                     a->base.radius_mm == b->base.radius_mm)) &&
           (!a->has_request_extra || a->request_flags == b->request_flags);
}

/* Whether [s, e) is a packet whose reference decode is what the parser returned. */
static bool packet_matches(size_t s, size_t e, const void *out, uint32_t unknown_delta)
{
    const uint8_t *b = run.s + s;
    const size_t len = e - s - 4u;
    if (b[0] != TSC_KOBUKI_HEADER0 || b[1] != TSC_KOBUKI_HEADER1 || b[2] != len ||
        len < TSC_KOBUKI_PAYLOAD_MIN) {
        return false;
    }
    uint8_t x = 0;
    for (size_t k = 2; k < e - s; k++) {
        x ^= b[k];
    }
    if (x != 0u || !tiles(b + 3, len)) {
        return false;
    }
    uint32_t unknown = 0;
    if (run.command) {
        tsc_kobuki_command_t c;
        ref_command(b + 3, len, &c, &unknown);
        return same_command(&c, out) && unknown == unknown_delta;
    }
    tsc_kobuki_feedback_t fb;
    ref_feedback(b + 3, len, &fb, &unknown);
    return same_feedback(&fb, out) && unknown == unknown_delta;
}

/* bytes_dropped against the settled bytes in no packet, [0, to): equal until a rescan, then
 * at least those and at most every settled byte. */
static bool dropped_agrees(size_t to)
{
    const uint32_t dropped = run.p.stats.bytes_dropped;
    const size_t lost = uncovered_to(to);
    return run.p.stats.rescans == 0u ? lost == dropped : lost <= dropped && dropped <= to;
}

/* The parser returned a packet: find it in the stream and mark its bytes. */
static void on_packet(const void *out, uint32_t unknown_delta)
{
    run.packets++;
    const size_t pending = tsc_kobuki_parser_pending(&run.p);
    FUZZ_CHECK(pending <= run.consumed, "pending %zu > consumed %zu", pending, run.consumed);
    const size_t e = run.consumed - pending;
    size_t s = e;
    for (size_t total = 4u + TSC_KOBUKI_PAYLOAD_MIN; total <= TSC_KOBUKI_PACKET_MAX && total <= e; total++) {
        const size_t cand = e - total;
        /* The parser's candidate start: every unsettled byte before it was dropped. */
        if (cand >= run.frontier && (run.packets == 1u || cand > run.last_start) &&
            dropped_agrees(cand) &&
            packet_matches(cand, e, out, unknown_delta)) {
            s = cand;
            break;
        }
    }
    FUZZ_CHECK(s < e, "packet %u ending at stream offset %zu (pending %zu, dropped %u) is not "
               "a packet of the stream with that decode and accounting",
               run.packets, e, pending, run.p.stats.bytes_dropped);
    for (size_t k = s; k < e; k++) {
        run.overlap = run.overlap || run.covered[k] != 0u;
        run.covered[k] = 1u;
    }
    run.last_start = s;
}

static void check_accounting(void)
{
    const tsc_kobuki_stats_t *st = &run.p.stats;
    const size_t pending = tsc_kobuki_parser_pending(&run.p);
    FUZZ_CHECK(pending <= HELD_MAX && pending <= run.consumed, "pending %zu", pending);
    FUZZ_CHECK(dropped_agrees(run.consumed - pending),
               "%zu settled bytes in no packet, bytes_dropped %u (consumed %zu, pending %zu, "
               "rescans %u)", uncovered_to(run.consumed - pending), st->bytes_dropped,
               run.consumed, pending, st->rescans);
    FUZZ_CHECK(st->packets_ok == run.packets, "packets_ok %u, returned %u", st->packets_ok,
               run.packets);
    FUZZ_CHECK(!run.overlap || st->rescans > 0u, "packets overlap without a rescan");
}

/* One parse call; returns whether a packet came out. */
static bool parse(const uint8_t *bytes, size_t n, size_t *used)
{
    const uint32_t unknown_before = run.p.stats.unknown_subpayloads;
    tsc_kobuki_feedback_t fb;
    tsc_kobuki_command_t cmd;
    *used = SIZE_MAX;
    const bool got = run.command ? tsc_kobuki_parse_command(&run.p, bytes, n, used, &cmd)
                                 : tsc_kobuki_parse_feedback(&run.p, bytes, n, used, &fb);
    FUZZ_CHECK(*used <= n && (got || *used == n), "used %zu of %zu, returned %d", *used, n, got);
    run.consumed += *used;
    if (got) {
        on_packet(run.command ? (const void *)&cmd : (const void *)&fb,
                  run.p.stats.unknown_subpayloads - unknown_before);
    }
    return got;
}

/* Feeds bytes the documented way: again with the rest until false. Packets start at distinct
 * bytes, held (at most HELD_MAX, delivered ones awaiting their next byte included) or fed. */
static void feed(const uint8_t *bytes, size_t n)
{
    const size_t budget = HELD_MAX + n + 1u;
    size_t calls = 0, off = 0, used = 0;
    while (parse(bytes != NULL ? bytes + off : NULL, n - off, &used)) {
        off += used;
        calls++;
        FUZZ_CHECK(calls <= budget, "%zu packets from %zu fed bytes", calls, n);
    }
    advance_frontier();
    check_accounting();
}

static size_t chunk_size(fuzz_rng_t *rng)
{
    const uint32_t r = fuzz_rng_next(rng);
    switch (r % 10u) {
    case 0u: return 0u;
    case 1u: case 2u: case 3u: case 4u: case 5u: return 1u + (r >> 8) % 8u;
    case 6u: case 7u: case 8u: return 9u + (r >> 8) % 56u;
    default: return 65u + (r >> 8) % 236u;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_in_t in = fuzz_in(data, size);
    const uint8_t mode = fuzz_u8(&in);
    fuzz_rng_t rng = fuzz_rng(fuzz_u32(&in));
    memset(&run, 0, sizeof run);
    run.command = (mode & 1u) != 0u;
    run.s = data + in.at;
    run.len = size - in.at < STREAM_MAX ? size - in.at : STREAM_MAX;
    tsc_kobuki_parser_init(&run.p);
    for (size_t off = 0; off < run.len;) {
        size_t n = chunk_size(&rng);
        n = n < run.len - off ? n : run.len - off;
        feed(run.s + off, n);
        off += n;
    }
    feed(NULL, 0u); /* held bytes are examined first */
    return 0;
}
