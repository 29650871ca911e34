/* Fault model of the CAN bridge (see tsc_fault.h). */
#include "tsc_fault.h"

#include <string.h>

#include "core/tsc_types.h"
#include "tsc_proto.h"

/* ---- random numbers (tsc_splitmix64) ------------------------------------------------------ */

/* Uniform in [0, 1). */
static double next_unit(uint64_t *state)
{
    return (double)(tsc_splitmix64(state) >> 11) * 0x1.0p-53;
}

/* Uniform in 0..n-1, n >= 1 (the modulo bias is below 2^-32 for the small n used here). */
static uint32_t next_below(uint64_t *state, uint32_t n)
{
    return (uint32_t)(tsc_splitmix64(state) % n);
}

static uint64_t seed_state(uint64_t seed, uint64_t stream)
{
    uint64_t s = seed ^ (stream * 0xD1B54A32D192ED03ull);
    (void)tsc_splitmix64(&s); /* nearby seeds start far apart */
    return s;
}

static bool is_probability(double p)
{
    return p >= 0.0 && p <= 1.0; /* false for NaN too */
}

/* ---- one direction ----------------------------------------------------------------------- */

const char *tsc_fault_dir_config_check(const tsc_fault_dir_config_t *cfg)
{
    if (!is_probability(cfg->loss)) return "loss must be a probability in [0, 1]";
    if (!is_probability(cfg->dup)) return "dup must be a probability in [0, 1]";
    if (!is_probability(cfg->reorder)) return "reorder must be a probability in [0, 1]";
    if (cfg->reorder_frames < 1u || cfg->reorder_frames > 1000u) return "reorder frames must be in 1..1000";
    if (cfg->dup_gap_us > TSC_FAULT_DELAY_MAX_US || cfg->reorder_max_us > TSC_FAULT_DELAY_MAX_US ||
        cfg->delay_us > TSC_FAULT_DELAY_MAX_US || cfg->jitter_us > TSC_FAULT_DELAY_MAX_US) {
        return "delays, jitter and gaps must be at most 10 s";
    }
    return NULL;
}

void tsc_fault_dir_init(tsc_fault_dir_t *d, const tsc_fault_dir_config_t *cfg, uint64_t seed, uint64_t stream)
{
    memset(d, 0, sizeof *d);
    d->cfg = *cfg;
    d->rng = seed_state(seed, stream);
}

static bool slot_before(const tsc_fault_slot_t *a, const tsc_fault_slot_t *b)
{
    return a->due_us < b->due_us || (a->due_us == b->due_us && a->order < b->order);
}

static void note_pending(tsc_fault_dir_t *d)
{
    uint32_t n = d->n_line + d->n_held;
    if (n > d->stats.max_pending) {
        d->stats.max_pending = n;
    }
}

static void line_push(tsc_fault_dir_t *d, const tsc_can_frame_t *f, uint64_t due_us)
{
    if (d->n_line == TSC_FAULT_LINE_CAP) {
        d->stats.overflow++;
        return;
    }
    uint32_t i = d->n_line++;
    tsc_fault_slot_t s = {.frame = *f, .due_us = due_us, .order = d->next_order++};
    while (i > 0u) {
        uint32_t parent = (i - 1u) / 2u;
        if (!slot_before(&s, &d->line[parent])) {
            break;
        }
        d->line[i] = d->line[parent];
        i = parent;
    }
    d->line[i] = s;
    note_pending(d);
}

/* A regular frame enters the line at now_us after `extra_us` of delay, behind every earlier one;
 * its copy, if any, `dup_gap_us` after it. */
static void admit(tsc_fault_dir_t *d, uint64_t now_us, const tsc_can_frame_t *f, uint64_t extra_us, bool copy)
{
    uint64_t due = now_us + d->cfg.delay_us + extra_us;
    if (due < d->last_due_us) {
        due = d->last_due_us;
    }
    d->last_due_us = due;
    line_push(d, f, due);
    if (copy) {
        line_push(d, f, due + d->cfg.dup_gap_us);
    }
}

/* The hold is in arrival order, and every held frame counts the same passing frames and has the
 * same maximum hold, so the frames due for release are always a prefix of it: released in
 * arrival order. */
static void release_prefix(tsc_fault_dir_t *d, uint32_t n, uint64_t now_us)
{
    for (uint32_t i = 0u; i < n; i++) {
        admit(d, now_us, &d->held[i].frame, 0u, d->held[i].copy);
    }
    d->n_held -= n;
    memmove(&d->held[0], &d->held[n], d->n_held * sizeof d->held[0]);
}

static void count_passing_frame(tsc_fault_dir_t *d, uint64_t now_us)
{
    uint32_t due = 0u;
    for (uint32_t i = 0u; i < d->n_held; i++) {
        if (--d->held[i].frames_left == 0u) {
            due = i + 1u;
        }
    }
    release_prefix(d, due, now_us);
}

void tsc_fault_dir_input(tsc_fault_dir_t *d, uint64_t now_us, const tsc_can_frame_t *f)
{
    /* Four draws per frame, always, so frame i's fate depends on i and the seed only. */
    double u_loss = next_unit(&d->rng);
    double u_dup = next_unit(&d->rng);
    double u_hold = next_unit(&d->rng);
    uint64_t u_jitter = tsc_splitmix64(&d->rng);
    uint64_t jitter = d->cfg.jitter_us > 0u ? u_jitter % ((uint64_t)d->cfg.jitter_us + 1u) : 0u;
    d->stats.received++;
    if (u_loss < d->cfg.loss) {
        d->stats.lost++;
        return;
    }
    bool copy = u_dup < d->cfg.dup;
    d->stats.duplicated += copy ? 1u : 0u;
    if (u_hold < d->cfg.reorder) {
        if (d->n_held == TSC_FAULT_HOLD_CAP) {
            d->stats.overflow++;
            return;
        }
        d->stats.reordered++;
        d->held[d->n_held++] = (tsc_fault_held_t){.frame = *f, .deadline_us = now_us + d->cfg.reorder_max_us,
                                                  .frames_left = d->cfg.reorder_frames, .copy = copy};
        note_pending(d);
        return;
    }
    admit(d, now_us, f, jitter, copy);
    count_passing_frame(d, now_us);
}

static void release_expired(tsc_fault_dir_t *d, uint64_t now_us)
{
    uint32_t due = 0u;
    while (due < d->n_held && d->held[due].deadline_us <= now_us) {
        due++;
    }
    release_prefix(d, due, now_us);
}

int tsc_fault_dir_peek(tsc_fault_dir_t *d, uint64_t now_us, tsc_can_frame_t *f)
{
    release_expired(d, now_us);
    if (d->n_line == 0u || d->line[0].due_us > now_us) {
        return 0;
    }
    *f = d->line[0].frame;
    return 1;
}

void tsc_fault_dir_pop(tsc_fault_dir_t *d)
{
    if (d->n_line == 0u) {
        return;
    }
    d->stats.released++;
    tsc_fault_slot_t last = d->line[--d->n_line];
    uint32_t i = 0u;
    for (;;) {
        uint32_t child = 2u * i + 1u;
        if (child >= d->n_line) {
            break;
        }
        if (child + 1u < d->n_line && slot_before(&d->line[child + 1u], &d->line[child])) {
            child++;
        }
        if (!slot_before(&d->line[child], &last)) {
            break;
        }
        d->line[i] = d->line[child];
        i = child;
    }
    if (d->n_line > 0u) {
        d->line[i] = last;
    }
}

uint64_t tsc_fault_dir_next_due_us(const tsc_fault_dir_t *d)
{
    uint64_t due = d->n_line > 0u ? d->line[0].due_us : UINT64_MAX;
    if (d->n_held > 0u && d->held[0].deadline_us < due) {
        due = d->held[0].deadline_us; /* the oldest held frame's deadline comes first */
    }
    return due;
}

uint32_t tsc_fault_dir_pending(const tsc_fault_dir_t *d)
{
    return d->n_line + d->n_held;
}

/* ---- junk -------------------------------------------------------------------------------- */

const char *tsc_fault_junk_config_check(const tsc_fault_junk_config_t *cfg)
{
    if (!(cfg->rate_hz >= 0.0 && cfg->rate_hz <= 100000.0)) return "junk rate must be in [0, 100000] frames/s";
    if (!is_probability(cfg->ours)) return "junk ours must be a probability in [0, 1]";
    if (!is_probability(cfg->ext)) return "junk ext must be a probability in [0, 1]";
    if (!is_probability(cfg->rtr)) return "junk rtr must be a probability in [0, 1]";
    if (cfg->node_min > cfg->node_max || cfg->node_max > TSC_NODE_ID_MAX) {
        return "junk nodes must be LO-HI with 0 <= LO <= HI <= 127";
    }
    if (cfg->off_us > 0u && cfg->on_us == 0u) return "junk on time must be above 0 with an off time";
    return NULL;
}

void tsc_fault_junk_init(tsc_fault_junk_t *j, const tsc_fault_junk_config_t *cfg, uint64_t seed,
                         uint64_t stream, uint64_t start_us)
{
    memset(j, 0, sizeof *j);
    j->cfg = *cfg;
    j->rng = seed_state(seed, stream);
    j->start_us = start_us;
}

/* The schedule runs in "active" time, which stands still in the off periods. */
static uint64_t wall_of_active(const tsc_fault_junk_t *j, uint64_t active_us)
{
    if (j->cfg.off_us == 0u) {
        return active_us;
    }
    return active_us / j->cfg.on_us * ((uint64_t)j->cfg.on_us + j->cfg.off_us) + active_us % j->cfg.on_us;
}

static uint64_t active_of_wall(const tsc_fault_junk_t *j, uint64_t wall_us)
{
    if (j->cfg.off_us == 0u) {
        return wall_us;
    }
    uint64_t cycle_us = (uint64_t)j->cfg.on_us + j->cfg.off_us;
    uint64_t within = wall_us % cycle_us;
    return wall_us / cycle_us * j->cfg.on_us + (within < j->cfg.on_us ? within : j->cfg.on_us);
}

uint64_t tsc_fault_junk_active_us(const tsc_fault_junk_t *j, uint64_t now_us)
{
    return now_us > j->start_us ? active_of_wall(j, now_us - j->start_us) : 0u;
}

static uint64_t due_of(const tsc_fault_junk_t *j, uint64_t k)
{
    return j->start_us + wall_of_active(j, (uint64_t)((double)k * 1e6 / j->cfg.rate_hz));
}

bool tsc_fault_junk_active(const tsc_fault_junk_t *j, uint64_t now_us)
{
    if (j->cfg.off_us == 0u || now_us < j->start_us) {
        return j->cfg.off_us == 0u;
    }
    return (now_us - j->start_us) % ((uint64_t)j->cfg.on_us + j->cfg.off_us) < j->cfg.on_us;
}

uint64_t tsc_fault_junk_due_us(const tsc_fault_junk_t *j)
{
    return j->cfg.rate_hz > 0.0 ? due_of(j, j->next_k) : UINT64_MAX;
}

static uint32_t ours_id(tsc_fault_junk_t *j, const tsc_codec_msg_t **msg)
{
    *msg = tsc_proto_messages[next_below(&j->rng, TSC_PROTO_MESSAGE_COUNT)];
    if (!(*msg)->per_node) {
        return (*msg)->id;
    }
    uint32_t span = (uint32_t)j->cfg.node_max - j->cfg.node_min + 1u;
    return (*msg)->id + j->cfg.node_min + next_below(&j->rng, span);
}

/* An 11-bit id of no message: a few redraws (about 44 % of the id space is free), then an id
 * of an unused function code (13, 0x680..0x6FF). */
static uint32_t other_id(tsc_fault_junk_t *j)
{
    for (int i = 0; i < 8; i++) {
        uint32_t id = next_below(&j->rng, TSC_CAN_ID_MAX + 1u);
        if (tsc_proto_find(id, 0u) == NULL) {
            return id;
        }
    }
    return 0x680u | next_below(&j->rng, 0x80u);
}

void tsc_fault_junk_next(tsc_fault_junk_t *j, tsc_can_frame_t *f)
{
    memset(f, 0, sizeof *f);
    j->next_k++;
    j->stats.sent++;
    bool message_dlc = false;
    if (next_unit(&j->rng) < j->cfg.ext) {
        f->flags = TSC_CAN_FLAG_EXT;
        f->id = next_below(&j->rng, 0x20000000u);
        j->stats.ext++;
    } else if (next_unit(&j->rng) < j->cfg.ours) {
        const tsc_codec_msg_t *msg;
        f->id = ours_id(j, &msg);
        message_dlc = next_unit(&j->rng) < 0.5;
        f->dlc = msg->dlc;
        j->stats.ours++;
    } else {
        f->id = other_id(j);
        j->stats.others++;
    }
    if (!message_dlc) {
        f->dlc = (uint8_t)next_below(&j->rng, TSC_CAN_MAX_DLC + 1u);
    }
    if (next_unit(&j->rng) < j->cfg.rtr) {
        f->flags |= TSC_CAN_FLAG_RTR;
        j->stats.rtr++;
        return; /* a remote frame has a DLC but no data */
    }
    uint64_t bits = tsc_splitmix64(&j->rng);
    for (uint8_t i = 0u; i < f->dlc; i++) {
        f->data[i] = (uint8_t)(bits >> (8u * i));
    }
}

uint64_t tsc_fault_junk_skip_late(tsc_fault_junk_t *j, uint64_t now_us, uint64_t max_late_us)
{
    if (j->cfg.rate_hz <= 0.0 || now_us < max_late_us) {
        return 0u;
    }
    uint64_t target_us = now_us - max_late_us;
    if (target_us <= j->start_us) {
        return 0u;
    }
    uint64_t k = (uint64_t)((double)active_of_wall(j, target_us - j->start_us) * j->cfg.rate_hz / 1e6);
    uint64_t skipped = 0u;
    if (k > j->next_k) {
        skipped = k - j->next_k;
        j->next_k = k;
    }
    while (due_of(j, j->next_k) < target_us) { /* rounding: a step or two at most */
        j->next_k++;
        skipped++;
    }
    return skipped;
}
