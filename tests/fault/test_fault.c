/* The bridge's fault model: loss, duplication, reordering, delay, junk; accounting and determinism. */
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tsc_fault.h"
#include "tsc_proto.h"
#include "tsc_check.h"

#define N_MAX 20000u
#define REL_MAX (2u * N_MAX + 8u)

static tsc_fault_dir_t dir_a, dir_b; /* 50 KB each: static */

static tsc_fault_dir_config_t cfg_none(void)
{
    return (tsc_fault_dir_config_t){.reorder_frames = 1u};
}

/* Frame number i: a fixed id, the index in the first four bytes, a marker in the last. */
static tsc_can_frame_t frame_of(uint32_t i)
{
    tsc_can_frame_t f = {.id = 0x181u, .dlc = 8u, .flags = 0u, .data = {0}};
    memcpy(f.data, &i, sizeof i);
    f.data[7] = 0xA5u;
    return f;
}

static uint32_t index_of(const tsc_can_frame_t *f)
{
    uint32_t i;
    memcpy(&i, f->data, sizeof i);
    ck_assert_uint_eq(f->id, 0x181u);
    ck_assert_uint_eq(f->dlc, 8u);
    ck_assert_uint_eq(f->data[7], 0xA5u);
    return i;
}

typedef struct {
    uint32_t index[REL_MAX];
    uint64_t t_us[REL_MAX];
    uint32_t n;
} releases_t;

static releases_t rel_a, rel_b;

static void drain(tsc_fault_dir_t *d, uint64_t now_us, releases_t *r)
{
    tsc_can_frame_t f;
    while (tsc_fault_dir_peek(d, now_us, &f)) {
        ck_assert_uint_lt(r->n, REL_MAX);
        r->index[r->n] = index_of(&f);
        r->t_us[r->n] = now_us;
        r->n++;
        tsc_fault_dir_pop(d);
    }
}

static void drain_until(tsc_fault_dir_t *d, uint64_t end_us, releases_t *r)
{
    for (uint64_t due = tsc_fault_dir_next_due_us(d); due <= end_us; due = tsc_fault_dir_next_due_us(d)) {
        drain(d, due, r);
    }
}

/* n frames, frame i at i * period_us, released at the exact instants they fall due (also
 * between inputs); then everything due up to the last input + tail_us. */
static void run_dir(tsc_fault_dir_t *d, uint32_t n, uint64_t period_us, uint64_t tail_us, releases_t *r)
{
    memset(r, 0, sizeof *r);
    for (uint32_t i = 0; i < n; i++) {
        uint64_t t = (uint64_t)i * period_us;
        if (t > 0u) {
            drain_until(d, t - 1u, r);
        }
        tsc_can_frame_t f = frame_of(i);
        tsc_fault_dir_input(d, t, &f);
        drain(d, t, r);
    }
    drain_until(d, (uint64_t)(n - 1u) * period_us + tail_us, r);
}

static uint32_t count_of(const releases_t *r, uint32_t index)
{
    uint32_t c = 0u;
    for (uint32_t k = 0; k < r->n; k++) {
        c += r->index[k] == index ? 1u : 0u;
    }
    return c;
}

START_TEST(no_faults_forwards_everything_at_once_in_order)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    ck_assert_ptr_null(tsc_fault_dir_config_check(&cfg));
    tsc_fault_dir_init(&dir_a, &cfg, 1u, 0u);
    run_dir(&dir_a, 1000u, 100u, 0u, &rel_a);
    ck_assert_uint_eq(rel_a.n, 1000u);
    for (uint32_t k = 0; k < rel_a.n; k++) {
        ck_assert_uint_eq(rel_a.index[k], k);
        ck_assert_uint_eq(rel_a.t_us[k], (uint64_t)k * 100u);
    }
    ck_assert_uint_eq(dir_a.stats.received, 1000u);
    ck_assert_uint_eq(dir_a.stats.released, 1000u);
    ck_assert_uint_eq(dir_a.stats.lost + dir_a.stats.duplicated + dir_a.stats.reordered + dir_a.stats.overflow, 0u);
    ck_assert_uint_eq(dir_a.stats.max_pending, 1u);
    ck_assert_uint_eq(tsc_fault_dir_pending(&dir_a), 0u);
    ck_assert_uint_eq(tsc_fault_dir_next_due_us(&dir_a), UINT64_MAX);
}
END_TEST

START_TEST(loss_drops_the_configured_fraction_and_keeps_the_rest_in_order)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    cfg.loss = 0.2;
    tsc_fault_dir_init(&dir_a, &cfg, 7u, 0u);
    run_dir(&dir_a, N_MAX, 10u, 0u, &rel_a);
    double lost = (double)dir_a.stats.lost / N_MAX;
    ck_assert_msg(fabs(lost - 0.2) < 0.012, "lost fraction %.4f", lost); /* 4 sigma */
    ck_assert_uint_eq(dir_a.stats.lost + rel_a.n, N_MAX);
    ck_assert_uint_eq(dir_a.stats.released, rel_a.n);
    for (uint32_t k = 1; k < rel_a.n; k++) {
        ck_assert_uint_lt(rel_a.index[k - 1], rel_a.index[k]);
    }
    cfg.loss = 1.0;
    tsc_fault_dir_init(&dir_a, &cfg, 7u, 0u);
    run_dir(&dir_a, 500u, 10u, 0u, &rel_a);
    ck_assert_uint_eq(rel_a.n, 0u);
    ck_assert_uint_eq(dir_a.stats.lost, 500u);
}
END_TEST

/* Everything at once, with releases recorded at their exact times, twice. */
static void run_mixed(tsc_fault_dir_t *d, uint64_t seed, uint64_t stream, releases_t *r)
{
    tsc_fault_dir_config_t cfg = {.loss = 0.2, .dup = 0.2, .dup_gap_us = 3000u, .reorder = 0.2,
                                  .reorder_frames = 3u, .reorder_max_us = 20000u, .delay_us = 1000u,
                                  .jitter_us = 2500u};
    ck_assert_ptr_null(tsc_fault_dir_config_check(&cfg));
    tsc_fault_dir_init(d, &cfg, seed, stream);
    run_dir(d, 5000u, 700u, 100000u, r);
}

START_TEST(same_seed_same_input_gives_the_same_output)
{
    run_mixed(&dir_a, 42u, 0u, &rel_a);
    run_mixed(&dir_b, 42u, 0u, &rel_b);
    ck_assert_uint_eq(rel_a.n, rel_b.n);
    ck_assert_int_eq(memcmp(rel_a.index, rel_b.index, rel_a.n * sizeof rel_a.index[0]), 0);
    ck_assert_int_eq(memcmp(rel_a.t_us, rel_b.t_us, rel_a.n * sizeof rel_a.t_us[0]), 0);
    ck_assert_int_eq(memcmp(&dir_a.stats, &dir_b.stats, sizeof dir_a.stats), 0);
    /* another stream (the other direction) or another seed: other choices */
    run_mixed(&dir_b, 42u, 1u, &rel_b);
    ck_assert(rel_a.n != rel_b.n || memcmp(rel_a.index, rel_b.index, rel_a.n * sizeof rel_a.index[0]) != 0);
    run_mixed(&dir_b, 43u, 0u, &rel_b);
    ck_assert(rel_a.n != rel_b.n || memcmp(rel_a.index, rel_b.index, rel_a.n * sizeof rel_a.index[0]) != 0);
    /* nothing is left behind and the books balance */
    ck_assert_uint_eq(tsc_fault_dir_pending(&dir_a), 0u);
    ck_assert_uint_eq(dir_a.stats.received, 5000u);
    ck_assert_uint_eq(dir_a.stats.released, dir_a.stats.received - dir_a.stats.lost + dir_a.stats.duplicated);
    ck_assert_uint_gt(dir_a.stats.reordered, 650u); /* 800 expected, sigma 26 */
    ck_assert_uint_gt(dir_a.stats.duplicated, 650u);
}
END_TEST

/* The fate of frame i depends on i and the seed only, not on when the frames arrive. */
START_TEST(choices_do_not_depend_on_timing)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    cfg.loss = 0.3;
    cfg.dup = 0.3;
    tsc_fault_dir_init(&dir_a, &cfg, 5u, 0u);
    run_dir(&dir_a, 3000u, 10u, 0u, &rel_a);
    tsc_fault_dir_init(&dir_b, &cfg, 5u, 0u);
    run_dir(&dir_b, 3000u, 977u, 0u, &rel_b);
    ck_assert_uint_eq(rel_a.n, rel_b.n);
    ck_assert_int_eq(memcmp(rel_a.index, rel_b.index, rel_a.n * sizeof rel_a.index[0]), 0);
}
END_TEST

START_TEST(a_copy_follows_its_original_by_the_gap_after_later_frames)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    cfg.dup = 1.0;
    cfg.dup_gap_us = 5000u;
    tsc_fault_dir_init(&dir_a, &cfg, 1u, 0u);
    run_dir(&dir_a, 200u, 1000u, 5000u, &rel_a);
    ck_assert_uint_eq(rel_a.n, 400u);
    ck_assert_uint_eq(dir_a.stats.duplicated, 200u);
    for (uint32_t i = 0; i < 200u; i++) {
        ck_assert_uint_eq(count_of(&rel_a, i), 2u);
    }
    /* frame i at i ms, its copy at i + 5 ms: after the originals i+1..i+4 (i+5 arrives at that
     * very instant and is admitted after the copy) */
    for (uint32_t k = 0; k < rel_a.n; k++) {
        uint64_t t_in = (uint64_t)rel_a.index[k] * 1000u;
        ck_assert(rel_a.t_us[k] == t_in || rel_a.t_us[k] == t_in + 5000u);
    }
    uint32_t first_copy = 0u;
    while (rel_a.t_us[first_copy] != 5000u || rel_a.index[first_copy] != 0u) {
        first_copy++;
    }
    ck_assert_uint_eq(rel_a.index[first_copy - 1u], 4u);
    ck_assert_uint_eq(rel_a.index[first_copy + 1u], 5u);

    cfg.dup = 0.25;
    tsc_fault_dir_init(&dir_a, &cfg, 3u, 0u);
    run_dir(&dir_a, N_MAX, 10u, 5000u, &rel_a);
    double dup = (double)dir_a.stats.duplicated / N_MAX;
    ck_assert_msg(fabs(dup - 0.25) < 0.013, "duplicated fraction %.4f", dup);
    ck_assert_uint_eq(rel_a.n, N_MAX + dir_a.stats.duplicated);
}
END_TEST

/* A held frame is overtaken by exactly reorder_frames later frames (or released at its deadline). */
START_TEST(a_held_frame_is_overtaken_by_k_frames)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    cfg.reorder = 0.3;
    cfg.reorder_frames = 3u;
    cfg.reorder_max_us = 1000000u;
    tsc_fault_dir_init(&dir_a, &cfg, 11u, 0u);
    run_dir(&dir_a, 5000u, 100u, 1000000u, &rel_a);
    ck_assert_uint_eq(rel_a.n, 5000u);
    uint32_t overtaken_by_k = 0u, by_deadline = 0u;
    static uint32_t pos[5000];
    for (uint32_t k = 0; k < rel_a.n; k++) {
        pos[rel_a.index[k]] = k;
    }
    for (uint32_t i = 0; i < 5000u; i++) {
        uint32_t overtaken = 0u;
        for (uint32_t k = 0; k < pos[i]; k++) {
            overtaken += rel_a.index[k] > i ? 1u : 0u;
        }
        if (overtaken == 3u) {
            overtaken_by_k++;
        } else if (overtaken != 0u) {
            /* only the last frames can run out of followers and wait for the deadline */
            ck_assert_uint_ge(i, 5000u - 3u * 8u);
            by_deadline++;
        }
    }
    /* every held frame but a few at the end (too few followers) was overtaken by exactly 3 */
    ck_assert_uint_le(overtaken_by_k + by_deadline, dir_a.stats.reordered);
    ck_assert_uint_le(dir_a.stats.reordered - overtaken_by_k, 10u);
    double held = (double)dir_a.stats.reordered / 5000.0;
    ck_assert_msg(fabs(held - 0.3) < 0.03, "held fraction %.4f", held);
}
END_TEST

START_TEST(a_held_frame_goes_at_its_deadline_without_followers)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    cfg.reorder = 1.0;
    cfg.reorder_frames = 1000u;
    cfg.reorder_max_us = 50000u;
    tsc_fault_dir_init(&dir_a, &cfg, 1u, 0u);
    tsc_can_frame_t f = frame_of(9u), out;
    tsc_fault_dir_input(&dir_a, 1000u, &f);
    ck_assert_uint_eq(tsc_fault_dir_pending(&dir_a), 1u);
    ck_assert_uint_eq(tsc_fault_dir_next_due_us(&dir_a), 51000u);
    ck_assert_int_eq(tsc_fault_dir_peek(&dir_a, 50999u, &out), 0);
    ck_assert_int_eq(tsc_fault_dir_peek(&dir_a, 51000u, &out), 1);
    ck_assert_uint_eq(index_of(&out), 9u);
    tsc_fault_dir_pop(&dir_a);
    ck_assert_uint_eq(tsc_fault_dir_pending(&dir_a), 0u);
    ck_assert_uint_eq(dir_a.stats.reordered, 1u);
}
END_TEST

START_TEST(delay_and_jitter_keep_the_input_order)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    cfg.delay_us = 2000u;
    cfg.jitter_us = 3000u;
    tsc_fault_dir_init(&dir_a, &cfg, 2u, 0u);
    run_dir(&dir_a, 3000u, 500u, 10000u, &rel_a);
    ck_assert_uint_eq(rel_a.n, 3000u);
    uint64_t lo = UINT64_MAX, hi = 0u;
    for (uint32_t k = 0; k < rel_a.n; k++) {
        ck_assert_uint_eq(rel_a.index[k], k);
        uint64_t delay = rel_a.t_us[k] - (uint64_t)k * 500u;
        ck_assert_uint_ge(delay, 2000u);
        ck_assert_uint_le(delay, 5000u + 2500u); /* jitter, plus waiting behind an earlier frame */
        lo = delay < lo ? delay : lo;
        hi = delay > hi ? delay : hi;
    }
    ck_assert_uint_lt(lo, 2100u); /* the draws cover the range */
    ck_assert_uint_gt(hi, 4900u);
}
END_TEST

START_TEST(a_full_line_drops_and_counts)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    cfg.delay_us = 1000000u;
    tsc_fault_dir_init(&dir_a, &cfg, 1u, 0u);
    for (uint32_t i = 0; i < TSC_FAULT_LINE_CAP + 76u; i++) {
        tsc_can_frame_t f = frame_of(i);
        tsc_fault_dir_input(&dir_a, i, &f);
    }
    ck_assert_uint_eq(dir_a.stats.overflow, 76u);
    ck_assert_uint_eq(tsc_fault_dir_pending(&dir_a), TSC_FAULT_LINE_CAP);
    ck_assert_uint_eq(dir_a.stats.max_pending, TSC_FAULT_LINE_CAP);
    memset(&rel_a, 0, sizeof rel_a);
    drain_until(&dir_a, 3000000u, &rel_a);
    ck_assert_uint_eq(rel_a.n, TSC_FAULT_LINE_CAP);
    for (uint32_t k = 0; k < rel_a.n; k++) {
        ck_assert_uint_eq(rel_a.index[k], k);
    }
}
END_TEST

START_TEST(bad_configurations_are_refused)
{
    tsc_fault_dir_config_t cfg = cfg_none();
    cfg.loss = NAN;
    ck_assert_ptr_nonnull(tsc_fault_dir_config_check(&cfg));
    cfg.loss = 1.5;
    ck_assert_str_eq(tsc_fault_dir_config_check(&cfg), "loss must be a probability in [0, 1]");
    cfg = cfg_none();
    cfg.dup = -0.1;
    ck_assert_ptr_nonnull(tsc_fault_dir_config_check(&cfg));
    cfg = cfg_none();
    cfg.reorder_frames = 0u;
    ck_assert_ptr_nonnull(tsc_fault_dir_config_check(&cfg));
    cfg = cfg_none();
    cfg.jitter_us = TSC_FAULT_DELAY_MAX_US + 1u;
    ck_assert_ptr_nonnull(tsc_fault_dir_config_check(&cfg));

    tsc_fault_junk_config_t j = {.rate_hz = 10.0, .ours = 0.5, .ext = 0.1, .rtr = 0.1, .node_min = 1u, .node_max = 4u};
    ck_assert_ptr_null(tsc_fault_junk_config_check(&j));
    j.rate_hz = -1.0;
    ck_assert_ptr_nonnull(tsc_fault_junk_config_check(&j));
    j.rate_hz = NAN;
    ck_assert_ptr_nonnull(tsc_fault_junk_config_check(&j));
    j.rate_hz = 10.0;
    j.ours = 2.0;
    ck_assert_ptr_nonnull(tsc_fault_junk_config_check(&j));
    j.ours = 0.5;
    j.node_min = 5u;
    ck_assert_ptr_nonnull(tsc_fault_junk_config_check(&j));
    j.node_min = 0u;
    j.node_max = 128u;
    ck_assert_ptr_nonnull(tsc_fault_junk_config_check(&j));
}
END_TEST

static tsc_fault_junk_t junk_a, junk_b;

START_TEST(junk_follows_its_schedule_and_mix)
{
    tsc_fault_junk_config_t cfg = {.rate_hz = 1850.0, .ours = 0.5, .ext = 0.1, .rtr = 0.05, .node_min = 1u,
                                   .node_max = 4u};
    tsc_fault_junk_init(&junk_a, &cfg, 9u, 2u, 1000u);
    tsc_fault_junk_init(&junk_b, &cfg, 9u, 2u, 1000u);
    const uint32_t n = 18500u; /* 10 s */
    uint32_t ours = 0u, others = 0u, ext = 0u, rtr = 0u, nonzero = 0u;
    for (uint32_t k = 0; k < n; k++) {
        uint64_t due = tsc_fault_junk_due_us(&junk_a);
        ck_assert_uint_eq(due, 1000u + (uint64_t)((double)k * 1e6 / 1850.0));
        tsc_can_frame_t f, g;
        tsc_fault_junk_next(&junk_a, &f);
        tsc_fault_junk_next(&junk_b, &g);
        ck_assert_int_eq(memcmp(&f, &g, sizeof f), 0); /* same seed: same frames */
        ck_assert_uint_le(f.dlc, 8u);
        if (f.flags & TSC_CAN_FLAG_RTR) {
            rtr++;
            for (int b = 0; b < 8; b++) {
                ck_assert_uint_eq(f.data[b], 0u);
            }
        }
        for (uint8_t b = 0; b < f.dlc; b++) {
            nonzero += f.data[b] != 0u ? 1u : 0u;
        }
        if (f.flags & TSC_CAN_FLAG_EXT) {
            ext++;
            ck_assert_uint_lt(f.id, 0x20000000u);
            continue;
        }
        ck_assert_uint_le(f.id, TSC_CAN_ID_MAX);
        const tsc_codec_msg_t *msg = tsc_proto_find(f.id, 0u);
        if (msg == NULL) {
            others++;
            continue;
        }
        ours++;
        if (msg->per_node) {
            uint32_t node = f.id - msg->id;
            ck_assert(node >= 1u && node <= 4u);
        }
    }
    ck_assert_uint_eq(junk_a.stats.sent, n);
    ck_assert_uint_eq(junk_a.stats.ours, ours);
    ck_assert_uint_eq(junk_a.stats.others, others);
    ck_assert_uint_eq(junk_a.stats.ext, ext);
    ck_assert_uint_eq(junk_a.stats.rtr, rtr);
    ck_assert_msg(fabs(ext / (double)n - 0.1) < 0.01, "ext %u", ext);
    ck_assert_msg(fabs(rtr / (double)n - 0.05) < 0.008, "rtr %u", rtr);
    ck_assert_msg(fabs(ours / (double)(n - ext) - 0.5) < 0.02, "ours %u of %u", ours, n - ext);
    ck_assert_uint_gt(nonzero, 50000u); /* random data, not blank frames */
    /* another seed: other frames */
    tsc_fault_junk_init(&junk_b, &cfg, 10u, 2u, 1000u);
    tsc_fault_junk_init(&junk_a, &cfg, 9u, 2u, 1000u);
    uint32_t same = 0u;
    for (int k = 0; k < 100; k++) {
        tsc_can_frame_t f, g;
        tsc_fault_junk_next(&junk_a, &f);
        tsc_fault_junk_next(&junk_b, &g);
        same += memcmp(&f, &g, sizeof f) == 0 ? 1u : 0u;
    }
    ck_assert_uint_lt(same, 5u);
}
END_TEST

START_TEST(late_junk_is_skipped_and_counted)
{
    tsc_fault_junk_config_t cfg = {.rate_hz = 1000.0, .ours = 0.5, .ext = 0.0, .rtr = 0.0, .node_min = 1u,
                                   .node_max = 127u};
    tsc_fault_junk_init(&junk_a, &cfg, 1u, 2u, 0u);
    tsc_can_frame_t f;
    tsc_fault_junk_next(&junk_a, &f);
    ck_assert_uint_eq(tsc_fault_junk_skip_late(&junk_a, 20000u, 50000u), 0u); /* not late yet */
    uint64_t skipped = tsc_fault_junk_skip_late(&junk_a, 1000000u, 50000u);
    ck_assert_uint_eq(skipped, 949u); /* frames 1..949 were due before 950 ms */
    ck_assert_uint_eq(tsc_fault_junk_due_us(&junk_a), 950000u);
    cfg.rate_hz = 0.0;
    tsc_fault_junk_init(&junk_a, &cfg, 1u, 2u, 0u);
    ck_assert_uint_eq(tsc_fault_junk_due_us(&junk_a), UINT64_MAX);
    ck_assert_uint_eq(tsc_fault_junk_skip_late(&junk_a, 1000000u, 0u), 0u);
}
END_TEST

START_TEST(junk_pauses_in_its_off_periods)
{
    tsc_fault_junk_config_t cfg = {.rate_hz = 1000.0, .ours = 0.5, .ext = 0.1, .rtr = 0.05, .node_min = 1u,
                                   .node_max = 127u, .on_us = 200000u, .off_us = 300000u};
    ck_assert_ptr_null(tsc_fault_junk_config_check(&cfg));
    tsc_fault_junk_init(&junk_a, &cfg, 4u, 2u, 1000u);
    uint32_t per_window[4] = {0};
    for (int k = 0; k < 800; k++) {
        uint64_t due = tsc_fault_junk_due_us(&junk_a);
        ck_assert(tsc_fault_junk_active(&junk_a, due));
        uint64_t cycle = (due - 1000u) / 500000u;
        ck_assert_uint_lt((due - 1000u) % 500000u, 200000u); /* never in an off period */
        per_window[cycle]++;
        tsc_can_frame_t f;
        tsc_fault_junk_next(&junk_a, &f);
    }
    for (int w = 0; w < 4; w++) {
        ck_assert_uint_eq(per_window[w], 200u); /* 1000 frames/s for 200 ms each */
    }
    ck_assert(!tsc_fault_junk_active(&junk_a, 1000u + 250000u));
    ck_assert(tsc_fault_junk_active(&junk_a, 1000u + 500000u));
    /* late in an off period: the schedule moves to the next on period */
    ck_assert_uint_gt(tsc_fault_junk_skip_late(&junk_a, 1000u + 2400000u, 0u), 0u);
    ck_assert_uint_eq(tsc_fault_junk_due_us(&junk_a), 1000u + 2500000u);
    cfg.on_us = 0u;
    ck_assert_ptr_nonnull(tsc_fault_junk_config_check(&cfg));
}
END_TEST

static Suite *fault_suite(void)
{
    Suite *s = suite_create("fault");
    TCase *tc = tcase_create("fault");
    tcase_add_test(tc, no_faults_forwards_everything_at_once_in_order);
    tcase_add_test(tc, loss_drops_the_configured_fraction_and_keeps_the_rest_in_order);
    tcase_add_test(tc, same_seed_same_input_gives_the_same_output);
    tcase_add_test(tc, choices_do_not_depend_on_timing);
    tcase_add_test(tc, a_copy_follows_its_original_by_the_gap_after_later_frames);
    tcase_add_test(tc, a_held_frame_is_overtaken_by_k_frames);
    tcase_add_test(tc, a_held_frame_goes_at_its_deadline_without_followers);
    tcase_add_test(tc, delay_and_jitter_keep_the_input_order);
    tcase_add_test(tc, a_full_line_drops_and_counts);
    tcase_add_test(tc, bad_configurations_are_refused);
    tcase_add_test(tc, junk_follows_its_schedule_and_mix);
    tcase_add_test(tc, late_junk_is_skipped_and_counted);
    tcase_add_test(tc, junk_pauses_in_its_off_periods);
    suite_add_tcase(s, tc);
    return s;
}

int main(void)
{
    return tsc_check_run(fault_suite());
}
