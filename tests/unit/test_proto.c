/* The C codec against the shared vectors, plus round-trip properties over every message. */
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsc_proto.h"
#include "vectors.h"
#include "tsc_check.h"

static vec_t vecs[VEC_MAX];
static int n_vecs;

static void load(void)
{
    n_vecs = vec_load(vec_path(), vecs, VEC_MAX);
    ck_assert_msg(n_vecs > 0, "no vectors in %s", vec_path());
}

static const tsc_codec_msg_t *by_name(const char *name)
{
    for (unsigned i = 0; i < TSC_PROTO_MESSAGE_COUNT; i++) {
        if (strcmp(tsc_proto_messages[i]->name, name) == 0) {
            return tsc_proto_messages[i];
        }
    }
    return NULL;
}

static int signal_index(const tsc_codec_msg_t *m, const char *name)
{
    for (int i = 0; i < m->n_signals; i++) {
        if (strcmp(m->signals[i].name, name) == 0) {
            return i;
        }
    }
    return -1;
}

/* The vector's values as the codec's float array (absent signals read 0). */
static void values_of(const vec_t *v, const tsc_codec_msg_t *m, float *out)
{
    for (int i = 0; i < m->n_signals; i++) {
        out[i] = 0.0f;
    }
    for (int k = 0; k < v->n_values; k++) {
        int i = signal_index(m, v->names[k]);
        ck_assert_msg(i >= 0, "line %d: %s has no signal %s", v->line, m->name, v->names[k]);
        out[i] = (float)v->values[k];
    }
}

static void assert_frame_eq(const vec_t *v, const tsc_can_frame_t *got)
{
    ck_assert_msg(got->id == v->frame.id, "line %d: id 0x%03X, expected 0x%03X", v->line,
                  (unsigned)got->id, (unsigned)v->frame.id);
    ck_assert_msg(got->dlc == v->frame.dlc, "line %d: dlc %u, expected %u", v->line, got->dlc,
                  v->frame.dlc);
    for (unsigned b = 0; b < v->frame.dlc; b++) {
        ck_assert_msg(got->data[b] == v->frame.data[b], "line %d: byte %u is %02X, expected %02X",
                      v->line, b, got->data[b], v->frame.data[b]);
    }
}

static uint8_t node_of(const tsc_codec_msg_t *m, uint32_t id)
{
    return m->per_node ? (uint8_t)(id & TSC_CAN_NODE_MASK) : 0u;
}

START_TEST(vectors_encode)
{
    load();
    int checked = 0;
    for (int n = 0; n < n_vecs; n++) {
        const vec_t *v = &vecs[n];
        if (v->kind != VEC_OK && v->kind != VEC_ROUNDS) {
            continue;
        }
        const tsc_codec_msg_t *m = by_name(v->message);
        ck_assert_msg(m != NULL, "line %d: unknown message %s", v->line, v->message);
        float values[VEC_MAX_VALUES];
        values_of(v, m, values);
        tsc_can_frame_t f;
        tsc_codec_fault_t fault;
        int rc = tsc_codec_encode(m, node_of(m, v->frame.id), values, &f, &fault);
        ck_assert_msg(rc == TSC_CODEC_OK, "line %d: encode failed: %s (signal %u)", v->line,
                      tsc_codec_strerror(rc), fault.signal);
        assert_frame_eq(v, &f);
        checked++;
    }
    ck_assert_int_gt(checked, 20);
}
END_TEST

START_TEST(vectors_decode)
{
    load();
    for (int n = 0; n < n_vecs; n++) {
        const vec_t *v = &vecs[n];
        if (v->kind != VEC_OK) {
            continue;
        }
        const tsc_codec_msg_t *m = tsc_proto_find(v->frame.id, v->frame.flags);
        ck_assert_msg(m != NULL && strcmp(m->name, v->message) == 0, "line %d: id 0x%03X not %s",
                      v->line, (unsigned)v->frame.id, v->message);
        float got[VEC_MAX_VALUES];
        uint8_t node = 255u;
        int rc = tsc_codec_decode(m, &v->frame, got, &node, NULL);
        ck_assert_msg(rc == TSC_CODEC_OK, "line %d: decode failed: %s", v->line, tsc_codec_strerror(rc));
        ck_assert_uint_eq(node, node_of(m, v->frame.id));
        for (int k = 0; k < v->n_values; k++) {
            int i = signal_index(m, v->names[k]);
            /* binary32 holds every raw value of these ranges: compare on the raw grid */
            const tsc_codec_signal_t *sig = &m->signals[i];
            long got_raw = lrintf((got[i] - sig->offset) * sig->raw_per_unit);
            long want_raw = lrint((v->values[k] - (double)sig->offset) * (double)sig->raw_per_unit);
            ck_assert_msg(got_raw == want_raw, "line %d: %s decoded %.9g, expected %.9g", v->line,
                          v->names[k], (double)got[i], v->values[k]);
        }
    }
}
END_TEST

START_TEST(vectors_encode_refused)
{
    load();
    int checked = 0;
    for (int n = 0; n < n_vecs; n++) {
        const vec_t *v = &vecs[n];
        if (v->kind != VEC_ENCODE_REFUSED) {
            continue;
        }
        const tsc_codec_msg_t *m = by_name(v->message);
        ck_assert_msg(m != NULL, "line %d: unknown message %s", v->line, v->message);
        float values[VEC_MAX_VALUES];
        values_of(v, m, values);
        tsc_can_frame_t f;
        memset(&f, 0xA5, sizeof f);
        tsc_can_frame_t before = f;
        tsc_codec_fault_t fault = {NULL, 99u};
        int rc = tsc_codec_encode(m, (uint8_t)v->node, values, &f, &fault);
        ck_assert_msg(rc == v->reason, "line %d: got %s, expected %s", v->line, tsc_codec_strerror(rc),
                      tsc_codec_strerror(v->reason));
        int want = strcmp(v->signal, "-") == 0 ? 0 : signal_index(m, v->signal) + 1;
        ck_assert_msg(fault.signal == want && fault.msg == m, "line %d: fault names signal %u, expected %d",
                      v->line, fault.signal, want);
        ck_assert_msg(memcmp(&f, &before, sizeof f) == 0, "line %d: refused encode wrote the frame", v->line);
        checked++;
    }
    ck_assert_int_gt(checked, 10);
}
END_TEST

START_TEST(vectors_decode_refused)
{
    load();
    int checked = 0;
    for (int n = 0; n < n_vecs; n++) {
        const vec_t *v = &vecs[n];
        if (v->kind != VEC_DECODE_REFUSED) {
            continue;
        }
        if (strcmp(v->message, "-") == 0) {
            ck_assert_msg(tsc_proto_find(v->frame.id, v->frame.flags) == NULL,
                          "line %d: id 0x%03X should match no message", v->line, (unsigned)v->frame.id);
            checked++;
            continue;
        }
        const tsc_codec_msg_t *m = by_name(v->message);
        ck_assert_msg(m != NULL, "line %d: unknown message %s", v->line, v->message);
        float values[VEC_MAX_VALUES] = {42.0f};
        uint8_t node = 77u;
        tsc_codec_fault_t fault = {NULL, 99u};
        int rc = tsc_codec_decode(m, &v->frame, values, &node, &fault);
        ck_assert_msg(rc == v->reason, "line %d: got %s, expected %s", v->line, tsc_codec_strerror(rc),
                      tsc_codec_strerror(v->reason));
        int want = strcmp(v->signal, "-") == 0 ? 0 : signal_index(m, v->signal) + 1;
        ck_assert_msg(fault.signal == want, "line %d: fault names signal %u, expected %d", v->line,
                      fault.signal, want);
        ck_assert_msg(values[0] == 42.0f && node == 77u, "line %d: refused decode wrote outputs", v->line);
        checked++;
    }
    ck_assert_int_gt(checked, 10);
}
END_TEST

START_TEST(vectors_cover_every_message_and_reason)
{
    load();
    for (unsigned i = 0; i < TSC_PROTO_MESSAGE_COUNT; i++) {
        int ok = 0;
        for (int n = 0; n < n_vecs; n++) {
            ok += vecs[n].kind == VEC_OK && strcmp(vecs[n].message, tsc_proto_messages[i]->name) == 0;
        }
        ck_assert_msg(ok >= 1, "no ok vector for %s", tsc_proto_messages[i]->name);
    }
    /* MUX is unreachable with this DBC: Page's range covers exactly the defined pages. */
    const int reasons[] = {TSC_CODEC_EID, TSC_CODEC_EFORMAT, TSC_CODEC_EDLC, TSC_CODEC_ENAN,
                           TSC_CODEC_ERANGE, TSC_CODEC_EARG};
    for (size_t r = 0; r < sizeof reasons / sizeof reasons[0]; r++) {
        int seen = 0;
        for (int n = 0; n < n_vecs; n++) {
            seen += (vecs[n].kind == VEC_ENCODE_REFUSED || vecs[n].kind == VEC_DECODE_REFUSED) &&
                    vecs[n].reason == reasons[r];
        }
        ck_assert_msg(seen >= 1, "no negative vector for %s", tsc_codec_strerror(reasons[r]));
    }
}
END_TEST

/* xorshift: deterministic and independent of the C library. */
static uint32_t rng_state = 12345u;
static uint32_t rng(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}

static int32_t random_raw(const tsc_codec_signal_t *s)
{
    int32_t lo, hi;
    tsc_codec_raw_range(s, &lo, &hi);
    uint32_t span = (uint32_t)(hi - lo) + 1u;
    switch (rng() % 4u) {
    case 0: return lo;
    case 1: return hi;
    default: return lo + (int32_t)(rng() % span);
    }
}

START_TEST(random_round_trip_every_message)
{
    for (unsigned i = 0; i < TSC_PROTO_MESSAGE_COUNT; i++) {
        const tsc_codec_msg_t *m = tsc_proto_messages[i];
        for (int trial = 0; trial < 2000; trial++) {
            int32_t raw[VEC_MAX_VALUES];
            float phys[VEC_MAX_VALUES];
            for (int s = 0; s < m->n_signals; s++) {
                raw[s] = random_raw(&m->signals[s]);
                phys[s] = (float)raw[s] / m->signals[s].raw_per_unit + m->signals[s].offset;
            }
            uint8_t node = m->per_node ? (uint8_t)(rng() % 128u) : 0u;
            tsc_can_frame_t f;
            int rc = tsc_codec_encode(m, node, phys, &f, NULL);
            ck_assert_msg(rc == TSC_CODEC_OK, "%s trial %d: %s", m->name, trial, tsc_codec_strerror(rc));
            ck_assert(tsc_proto_find(f.id, f.flags) == m);
            float back[VEC_MAX_VALUES];
            uint8_t node_back = 0u;
            ck_assert_int_eq(tsc_codec_decode(m, &f, back, &node_back, NULL), TSC_CODEC_OK);
            ck_assert_uint_eq(node_back, node);
            int32_t page = m->mux_signal >= 0 ? raw[m->mux_signal] : -1;
            for (int s = 0; s < m->n_signals; s++) {
                const tsc_codec_signal_t *sig = &m->signals[s];
                if (sig->mux >= 0 && sig->mux != page) {
                    ck_assert(back[s] == 0.0f);
                    continue;
                }
                long again = lrintf((back[s] - sig->offset) * sig->raw_per_unit);
                ck_assert_msg(again == raw[s], "%s.%s: raw %d came back as %ld", m->name, sig->name,
                              raw[s], again);
            }
        }
    }
}
END_TEST

START_TEST(typed_api_round_trip_and_no_half_write)
{
    tsc_waypoint_msg_t wp = {.plan_epoch = 513u, .seq = 9u, .final = true, .x_m = -12.345f, .y_m = 7.5f};
    tsc_can_frame_t f;
    ck_assert_int_eq(tsc_waypoint_pack(&wp, 42u, &f, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(f.id, TSC_WAYPOINT_ID + 42u);
    ck_assert_uint_eq(f.dlc, TSC_WAYPOINT_DLC);
    tsc_waypoint_msg_t back;
    uint8_t node = 0u;
    ck_assert_int_eq(tsc_waypoint_unpack(&f, &back, &node, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(node, 42u);
    ck_assert_uint_eq(back.plan_epoch, 513u);
    ck_assert_uint_eq(back.seq, 9u);
    ck_assert(back.final);
    ck_assert_float_eq_tol(back.x_m, -12.345f, 1e-6f);
    ck_assert_float_eq_tol(back.y_m, 7.5f, 1e-6f);

    /* A short frame is refused and leaves the caller's struct exactly as it was. */
    tsc_waypoint_msg_t keep = back;
    f.dlc = 7u;
    tsc_codec_fault_t fault;
    ck_assert_int_eq(tsc_waypoint_unpack(&f, &back, &node, &fault), TSC_CODEC_EDLC);
    ck_assert(fault.msg == &tsc_waypoint_desc && fault.signal == 0u);
    ck_assert(memcmp(&keep, &back, sizeof back) == 0);

    /* Config pages: only the page's signals go on the wire. */
    tsc_config_msg_t cfg = {.page = TSC_WIRE_PAGE_GAINS, .p = 0.75f, .q = 1.5f, .k_1_s = 2.0f,
                        .speed_m_s = 99.0f /* other page: ignored */};
    ck_assert_int_eq(tsc_config_pack(&cfg, TSC_NODE_BROADCAST, &f, NULL), TSC_CODEC_OK);
    tsc_config_msg_t got;
    ck_assert_int_eq(tsc_config_unpack(&f, &got, &node, NULL), TSC_CODEC_OK);
    ck_assert_uint_eq(node, TSC_NODE_BROADCAST);
    ck_assert_float_eq_tol(got.p, 0.75f, 1e-6f);
    ck_assert(got.speed_m_s == 0.0f);
}
END_TEST

START_TEST(find_respects_node_layout)
{
    for (unsigned i = 0; i < TSC_PROTO_MESSAGE_COUNT; i++) {
        const tsc_codec_msg_t *m = tsc_proto_messages[i];
        for (uint32_t node = 0; node <= TSC_NODE_ID_MAX; node++) {
            const tsc_codec_msg_t *got = tsc_proto_find(m->id + node, 0u);
            if (m->per_node || node == 0u) {
                ck_assert_msg(got == m, "0x%03X should be %s", (unsigned)(m->id + node), m->name);
            } else {
                ck_assert_msg(got != m, "0x%03X is not %s", (unsigned)(m->id + node), m->name);
            }
        }
        ck_assert(tsc_proto_find(m->id, TSC_CAN_FLAG_EXT) == NULL);
        ck_assert(tsc_proto_find(m->id, TSC_CAN_FLAG_RTR) == NULL);
    }
    ck_assert(tsc_proto_find(0x800u, 0u) == NULL);
}
END_TEST

static Suite *proto_suite(void)
{
    Suite *s = suite_create("proto");
    TCase *tc = tcase_create("vectors");
    tcase_add_test(tc, vectors_encode);
    tcase_add_test(tc, vectors_decode);
    tcase_add_test(tc, vectors_encode_refused);
    tcase_add_test(tc, vectors_decode_refused);
    tcase_add_test(tc, vectors_cover_every_message_and_reason);
    suite_add_tcase(s, tc);
    TCase *props = tcase_create("properties");
    tcase_add_test(props, random_round_trip_every_message);
    tcase_add_test(props, typed_api_round_trip_and_no_half_write);
    tcase_add_test(props, find_respects_node_layout);
    suite_add_tcase(s, props);
    return s;
}

int main(void)
{
    return tsc_check_run(proto_suite());
}
