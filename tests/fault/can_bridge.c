/* tsc-can-bridge: a fault-injecting bridge between two SocketCAN buses (host side, robot side).
 *
 * Forwards every frame both ways through the fault model of tsc_fault.h (seeded loss,
 * duplication, reordering, delay) and injects junk frames onto a chosen side. Non-blocking,
 * one ppoll loop; counts everything and prints a summary at SIGINT/SIGTERM (or --duration),
 * optionally as JSON. Run with --help for the options. */
#define _GNU_SOURCE /* ppoll */
#include <errno.h>
#include <getopt.h>
#include <linux/can.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "port/linux/tsc_can_linux.h"
#include "tsc_fault.h"

#define PROG "tsc-can-bridge"
#define RX_BURST 256    /* frames read per socket per wake, so one side cannot starve the other */
#define IDLE_WAKE_US 100000u

enum { TO_ROBOT = 0, TO_HOST = 1, N_DIRS = 2 };  /* a direction is named by where it goes */
enum { SIDE_HOST = 0, SIDE_ROBOT = 1, N_SIDES = 2 };

static const char *const dir_name[N_DIRS] = {"to_robot", "to_host"};
static const char *const side_name[N_SIDES] = {"host", "robot"};

typedef struct {
    const char *iface[N_SIDES];
    uint64_t seed;
    tsc_fault_dir_config_t dir[N_DIRS];
    tsc_fault_junk_config_t junk;
    bool junk_on[N_SIDES];
    uint32_t junk_max_late_us;
    uint32_t junk_batch_us;  /* junk due within this long is sent in one wake-up */
    double duration_s;
    const char *summary_json;
    bool quiet;
    uint32_t junk_dump;  /* > 0: print this many junk frames per side and exit */
    bool only_set;       /* faults for the messages in only[] alone; the rest crosses unharmed */
    bool only[TSC_PROTO_MESSAGE_COUNT]; /* by index in tsc_proto_messages */
} options_t;

typedef struct {
    tsc_can_linux_t can;
    uint64_t send_errors;   /* writes refused other than by a full buffer: frame dropped */
    uint64_t send_blocked;  /* writes refused by a full buffer: retried on POLLOUT */
    bool blocked;
} side_t;

typedef struct {
    tsc_fault_junk_t gen;
    uint64_t late_skipped;
    uint64_t send_errors;
} junk_side_t;

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static uint64_t mono_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint64_t)t.tv_sec * 1000000u + (uint64_t)t.tv_nsec / 1000u;
}

/* ---- options ----------------------------------------------------------------------------- */

static void usage(FILE *out)
{
    fprintf(out,
            "usage: " PROG " --host IFACE --robot IFACE [options]\n"
            "Forwards frames between the host-side and the robot-side bus, both ways, with faults.\n"
            "  --host IFACE             host-side bus (dispatcher, tools), e.g. vcan0\n"
            "  --robot IFACE            robot-side bus (robots), e.g. vcan1\n"
            "  --seed N                 seed of every random choice (default 1)\n"
            "Per direction; the plain option sets both, -to-robot / -to-host one (host->robot,\n"
            "robot->host):\n"
            "  --loss P                 probability a frame is dropped, 0..1 (default 0)\n"
            "  --dup P                  probability a frame is sent twice, 0..1 (default 0)\n"
            "  --reorder P              probability a frame is held back, 0..1 (default 0)\n"
            "  --delay-ms MS            fixed delay of every frame, 0..10000 ms (default 0)\n"
            "  --jitter-ms MS           plus a uniform delay in [0, MS] ms; order is kept (default 0)\n"
            "Both directions:\n"
            "  --dup-gap-ms MS          the copy follows the original by MS ms (default 0)\n"
            "  --reorder-frames K       a held frame is released after K later frames, 1..1000\n"
            "                           (default 2) ...\n"
            "  --reorder-max-ms MS      ... or MS ms after it arrived (default 50)\n"
            "Junk frames (random ids of this bus and others, random DLC and data, some extended\n"
            "and remote frames), on a fixed schedule:\n"
            "  --junk-rate HZ           frames per second, 0..100000 (default 0: none)\n"
            "  --junk-side SIDE         robot | host | both (default robot; both: HZ on each)\n"
            "  --junk-ours P            probability of an id of this bus (default 0.5)\n"
            "  --junk-nodes LO-HI       node ids used in per-node ids, 0..127 (default 1-127)\n"
            "  --junk-ext P             probability of an extended frame (default 0.1)\n"
            "  --junk-rtr P             probability of a remote frame (default 0.05)\n"
            "  --junk-on-ms MS --junk-off-ms MS   junk for MS ms, then none for MS ms, repeated\n"
            "                           (default: junk all the time)\n"
            "  --junk-max-late-ms MS    junk due longer ago than this is skipped, counted (default 50)\n"
            "  --junk-batch-ms MS       junk due within MS ms goes out in one wake-up, 0..100 (default 2;\n"
            "                           fewer wake-ups, the same rate)\n"
            "  --junk-dump N            print the first N junk frames of each junk side (candump -L,\n"
            "                           schedule times from 0) and exit, opening no bus\n"
            "  --only NAME[,NAME...]    loss, delay, duplicates and reordering for these messages of\n"
            "                           proto/tsc.dbc only (e.g. TSC_POSE); every other frame crosses\n"
            "                           at once, unharmed (default: faults for every frame)\n"
            "Run:\n"
            "  --duration S             stop after S s (default: run until SIGINT or SIGTERM)\n"
            "  --summary-json FILE      write the counters as JSON at exit\n"
            "  --quiet                  no start-up line and no summary on stderr\n"
            "Exit: 0 stopped cleanly; 1 a bus error; 2 bad usage.\n");
}

typedef enum { KIND_PROB, KIND_MS, KIND_COUNT } kind_t;

/* Per-direction settings, by option name: which field, how it is read, which directions. */
typedef struct {
    const char *name;
    size_t offset;
    kind_t kind;
    unsigned dirs; /* bit TO_ROBOT, bit TO_HOST */
} dir_option_t;

#define BOTH ((1u << TO_ROBOT) | (1u << TO_HOST))
#define F(field) offsetof(tsc_fault_dir_config_t, field)
static const dir_option_t dir_options[] = {
    {"loss", F(loss), KIND_PROB, BOTH},
    {"loss-to-robot", F(loss), KIND_PROB, 1u << TO_ROBOT},
    {"loss-to-host", F(loss), KIND_PROB, 1u << TO_HOST},
    {"dup", F(dup), KIND_PROB, BOTH},
    {"dup-to-robot", F(dup), KIND_PROB, 1u << TO_ROBOT},
    {"dup-to-host", F(dup), KIND_PROB, 1u << TO_HOST},
    {"reorder", F(reorder), KIND_PROB, BOTH},
    {"reorder-to-robot", F(reorder), KIND_PROB, 1u << TO_ROBOT},
    {"reorder-to-host", F(reorder), KIND_PROB, 1u << TO_HOST},
    {"delay-ms", F(delay_us), KIND_MS, BOTH},
    {"delay-ms-to-robot", F(delay_us), KIND_MS, 1u << TO_ROBOT},
    {"delay-ms-to-host", F(delay_us), KIND_MS, 1u << TO_HOST},
    {"jitter-ms", F(jitter_us), KIND_MS, BOTH},
    {"jitter-ms-to-robot", F(jitter_us), KIND_MS, 1u << TO_ROBOT},
    {"jitter-ms-to-host", F(jitter_us), KIND_MS, 1u << TO_HOST},
    {"dup-gap-ms", F(dup_gap_us), KIND_MS, BOTH},
    {"reorder-frames", F(reorder_frames), KIND_COUNT, BOTH},
    {"reorder-max-ms", F(reorder_max_us), KIND_MS, BOTH},
};
#undef F
#define N_DIR_OPTIONS (sizeof dir_options / sizeof dir_options[0])

enum {
    OPT_HOST = 1000, OPT_ROBOT, OPT_SEED, OPT_JUNK_RATE, OPT_JUNK_SIDE, OPT_JUNK_OURS, OPT_JUNK_NODES,
    OPT_JUNK_EXT, OPT_JUNK_RTR, OPT_JUNK_LATE, OPT_JUNK_BATCH, OPT_JUNK_ON, OPT_JUNK_OFF, OPT_JUNK_DUMP, OPT_DURATION,
    OPT_JSON, OPT_QUIET, OPT_ONLY, OPT_HELP, OPT_DIR_BASE
};

static int bad_value(const char *opt, const char *text, const char *what)
{
    fprintf(stderr, PROG ": --%s: '%s' is not %s\n", opt, text, what);
    return 2;
}

static int parse_number(const char *opt, const char *text, double lo, double hi, const char *what, double *out)
{
    char *end = NULL;
    errno = 0;
    double v = strtod(text, &end);
    if (errno != 0 || end == text || *end != '\0' || !isfinite(v) || v < lo || v > hi) {
        return bad_value(opt, text, what);
    }
    *out = v;
    return 0;
}

static int set_dir_option(options_t *o, const dir_option_t *d, const char *text)
{
    double v;
    int rc;
    switch (d->kind) {
    case KIND_PROB: rc = parse_number(d->name, text, 0.0, 1.0, "a probability in [0, 1]", &v); break;
    case KIND_MS: rc = parse_number(d->name, text, 0.0, 10000.0, "a time in [0, 10000] ms", &v); break;
    default: rc = parse_number(d->name, text, 1.0, 1000.0, "a count in 1..1000", &v); break;
    }
    if (rc != 0) {
        return rc;
    }
    if (d->kind == KIND_COUNT && v != floor(v)) {
        return bad_value(d->name, text, "a count in 1..1000");
    }
    for (int i = 0; i < N_DIRS; i++) {
        if ((d->dirs & (1u << i)) == 0u) {
            continue;
        }
        char *field = (char *)&o->dir[i] + d->offset;
        if (d->kind == KIND_PROB) {
            memcpy(field, &v, sizeof v);
        } else {
            uint32_t u = (uint32_t)lround(d->kind == KIND_MS ? v * 1000.0 : v);
            memcpy(field, &u, sizeof u);
        }
    }
    return 0;
}

static int parse_nodes(const char *text, tsc_fault_junk_config_t *j)
{
    unsigned lo, hi;
    char extra;
    if (sscanf(text, "%u-%u%c", &lo, &hi, &extra) != 2 || lo > hi || hi > TSC_NODE_ID_MAX) {
        return bad_value("junk-nodes", text, "LO-HI with 0 <= LO <= HI <= 127");
    }
    j->node_min = (uint8_t)lo;
    j->node_max = (uint8_t)hi;
    return 0;
}

static int parse_side(const char *text, options_t *o)
{
    bool host = strcmp(text, "host") == 0, robot = strcmp(text, "robot") == 0, both = strcmp(text, "both") == 0;
    if (!host && !robot && !both) {
        return bad_value("junk-side", text, "robot, host or both");
    }
    o->junk_on[SIDE_HOST] = host || both;
    o->junk_on[SIDE_ROBOT] = robot || both;
    return 0;
}

static int parse_only(const char *text, options_t *o)
{
    const char *p = text;
    do {
        size_t len = strcspn(p, ",");
        size_t k = 0;
        while (k < TSC_PROTO_MESSAGE_COUNT &&
               (strlen(tsc_proto_messages[k]->name) != len || strncmp(tsc_proto_messages[k]->name, p, len) != 0)) {
            k++;
        }
        if (k == TSC_PROTO_MESSAGE_COUNT) {
            return bad_value("only", text, "a comma-separated list of messages of proto/tsc.dbc");
        }
        o->only[k] = true;
        p += len;
    } while (*p++ == ',');
    o->only_set = true;
    return 0;
}

static void set_defaults(options_t *o)
{
    memset(o, 0, sizeof *o);
    o->seed = 1u;
    for (int i = 0; i < N_DIRS; i++) {
        o->dir[i].reorder_frames = 2u;
        o->dir[i].reorder_max_us = 50000u;
    }
    o->junk = (tsc_fault_junk_config_t){.rate_hz = 0.0, .ours = 0.5, .ext = 0.1, .rtr = 0.05,
                                        .node_min = 1u, .node_max = TSC_NODE_ID_MAX};
    o->junk_on[SIDE_ROBOT] = true;
    o->junk_max_late_us = 50000u;
    o->junk_batch_us = 2000u;
}

static int parse_other(options_t *o, int c, const char *arg)
{
    double v;
    switch (c) {
    case OPT_HOST: o->iface[SIDE_HOST] = arg; return 0;
    case OPT_ROBOT: o->iface[SIDE_ROBOT] = arg; return 0;
    case OPT_SEED:
        if (parse_number("seed", arg, 0.0, 4294967295.0, "an integer in 0..4294967295", &v) || v != floor(v)) {
            return bad_value("seed", arg, "an integer in 0..4294967295");
        }
        o->seed = (uint64_t)v;
        return 0;
    case OPT_JUNK_RATE:
        return parse_number("junk-rate", arg, 0.0, 100000.0, "a rate in [0, 100000] frames/s", &o->junk.rate_hz);
    case OPT_JUNK_SIDE: return parse_side(arg, o);
    case OPT_JUNK_OURS: return parse_number("junk-ours", arg, 0.0, 1.0, "a probability in [0, 1]", &o->junk.ours);
    case OPT_JUNK_NODES: return parse_nodes(arg, &o->junk);
    case OPT_JUNK_EXT: return parse_number("junk-ext", arg, 0.0, 1.0, "a probability in [0, 1]", &o->junk.ext);
    case OPT_JUNK_RTR: return parse_number("junk-rtr", arg, 0.0, 1.0, "a probability in [0, 1]", &o->junk.rtr);
    case OPT_JUNK_LATE:
        if (parse_number("junk-max-late-ms", arg, 0.0, 10000.0, "a time in [0, 10000] ms", &v)) return 2;
        o->junk_max_late_us = (uint32_t)lround(v * 1000.0);
        return 0;
    case OPT_JUNK_BATCH:
        if (parse_number("junk-batch-ms", arg, 0.0, 100.0, "a time in [0, 100] ms", &v)) return 2;
        o->junk_batch_us = (uint32_t)lround(v * 1000.0);
        return 0;
    case OPT_JUNK_ON:
    case OPT_JUNK_OFF:
        if (parse_number(c == OPT_JUNK_ON ? "junk-on-ms" : "junk-off-ms", arg, c == OPT_JUNK_ON ? 1.0 : 0.0, 3600000.0,
                         c == OPT_JUNK_ON ? "a time in [1, 3600000] ms" : "a time in [0, 3600000] ms", &v)) {
            return 2;
        }
        *(c == OPT_JUNK_ON ? &o->junk.on_us : &o->junk.off_us) = (uint32_t)lround(v * 1000.0);
        return 0;
    case OPT_JUNK_DUMP:
        if (parse_number("junk-dump", arg, 1.0, 1e9, "a count in 1..1000000000", &v) || v != floor(v)) {
            return bad_value("junk-dump", arg, "a count in 1..1000000000");
        }
        o->junk_dump = (uint32_t)v;
        return 0;
    case OPT_DURATION: return parse_number("duration", arg, 0.0, 1e7, "a time in [0, 10000000] s", &o->duration_s);
    case OPT_JSON: o->summary_json = arg; return 0;
    case OPT_ONLY: return parse_only(arg, o);
    case OPT_QUIET: o->quiet = true; return 0;
    default: usage(stdout); exit(0);
    }
}

static int parse_options(int argc, char **argv, options_t *o)
{
    static const struct option fixed[] = {
        {"host", required_argument, NULL, OPT_HOST},           {"robot", required_argument, NULL, OPT_ROBOT},
        {"seed", required_argument, NULL, OPT_SEED},           {"junk-rate", required_argument, NULL, OPT_JUNK_RATE},
        {"junk-side", required_argument, NULL, OPT_JUNK_SIDE}, {"junk-ours", required_argument, NULL, OPT_JUNK_OURS},
        {"junk-nodes", required_argument, NULL, OPT_JUNK_NODES}, {"junk-ext", required_argument, NULL, OPT_JUNK_EXT},
        {"junk-rtr", required_argument, NULL, OPT_JUNK_RTR},
        {"junk-max-late-ms", required_argument, NULL, OPT_JUNK_LATE},
        {"junk-batch-ms", required_argument, NULL, OPT_JUNK_BATCH},
        {"junk-dump", required_argument, NULL, OPT_JUNK_DUMP}, {"junk-on-ms", required_argument, NULL, OPT_JUNK_ON},
        {"junk-off-ms", required_argument, NULL, OPT_JUNK_OFF},
        {"duration", required_argument, NULL, OPT_DURATION},   {"summary-json", required_argument, NULL, OPT_JSON},
        {"quiet", no_argument, NULL, OPT_QUIET},               {"help", no_argument, NULL, OPT_HELP},
        {"only", required_argument, NULL, OPT_ONLY}};
    enum { N_FIXED = sizeof fixed / sizeof fixed[0] };
    struct option longs[N_FIXED + N_DIR_OPTIONS + 1];
    memcpy(longs, fixed, sizeof fixed);
    for (size_t i = 0; i < N_DIR_OPTIONS; i++) {
        longs[N_FIXED + i] = (struct option){dir_options[i].name, required_argument, NULL, OPT_DIR_BASE + (int)i};
    }
    longs[N_FIXED + N_DIR_OPTIONS] = (struct option){NULL, 0, NULL, 0};
    set_defaults(o);
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, "", longs, NULL)) != -1) {
        int rc;
        if (c == '?' || c == ':') {
            const char *name = optind > 0 && optind <= argc ? argv[optind - 1] : "?";
            fprintf(stderr, PROG ": %s '%s' (see --help)\n", optopt != 0 ? "option needs a value:" : "unknown option",
                    name);
            return 2;
        }
        if (c >= OPT_DIR_BASE) {
            rc = set_dir_option(o, &dir_options[c - OPT_DIR_BASE], optarg);
        } else {
            rc = parse_other(o, c, optarg);
        }
        if (rc != 0) {
            return rc;
        }
    }
    if (optind < argc) {
        fprintf(stderr, PROG ": unexpected argument '%s' (see --help)\n", argv[optind]);
        return 2;
    }
    if (o->iface[SIDE_HOST] == NULL || o->iface[SIDE_ROBOT] == NULL) {
        fprintf(stderr, PROG ": --host IFACE and --robot IFACE are required (see --help)\n");
        return 2;
    }
    if (strcmp(o->iface[SIDE_HOST], o->iface[SIDE_ROBOT]) == 0) {
        fprintf(stderr, PROG ": --host and --robot must be two buses, not both '%s'\n", o->iface[SIDE_HOST]);
        return 2;
    }
    return 0;
}

/* ---- the bus edge ------------------------------------------------------------------------ */

/* tsc_can_linux_send sends the bus's own format only; junk needs extended and remote frames. */
static int send_frame(side_t *s, const tsc_can_frame_t *f)
{
    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = (f->flags & TSC_CAN_FLAG_EXT) ? ((f->id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (f->id & CAN_SFF_MASK);
    cf.can_id |= (f->flags & TSC_CAN_FLAG_RTR) ? CAN_RTR_FLAG : 0u;
    cf.len = f->dlc > CAN_MAX_DLEN ? CAN_MAX_DLEN : f->dlc;
    if ((f->flags & TSC_CAN_FLAG_RTR) == 0u) {
        memcpy(cf.data, f->data, cf.len);
    }
    ssize_t n = write(s->can.fd, &cf, sizeof cf);
    if (n == (ssize_t)sizeof cf) {
        return 1;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
        s->send_blocked++;
        s->blocked = true;
        return 0;
    }
    s->send_errors++;
    return -1;
}

/* Releases what is due in one direction onto its destination side. */
static void release_due(tsc_fault_dir_t *d, side_t *dest, uint64_t now_us)
{
    tsc_can_frame_t f;
    while (!dest->blocked && tsc_fault_dir_peek(d, now_us, &f)) {
        if (send_frame(dest, &f) == 0) {
            break; /* kept; sent when the socket is writable again */
        }
        tsc_fault_dir_pop(d);
    }
}

static void send_junk(junk_side_t *j, side_t *dest, uint64_t now_us, uint32_t max_late_us)
{
    j->late_skipped += tsc_fault_junk_skip_late(&j->gen, now_us, max_late_us);
    while (!dest->blocked && tsc_fault_junk_due_us(&j->gen) <= now_us) {
        tsc_fault_junk_t before = j->gen;
        tsc_can_frame_t f;
        tsc_fault_junk_next(&j->gen, &f);
        int rc = send_frame(dest, &f);
        if (rc == 0) {
            j->gen = before; /* the same frame again when writable */
            break;
        }
        j->send_errors += rc < 0 ? 1u : 0u;
    }
}

/* Whether a frame gets the faults (--only). */
static bool faulted(const options_t *o, const tsc_can_frame_t *f)
{
    if (!o->only_set) {
        return true;
    }
    const tsc_codec_msg_t *m = tsc_proto_find(f->id, f->flags);
    for (size_t k = 0; m != NULL && k < TSC_PROTO_MESSAGE_COUNT; k++) {
        if (tsc_proto_messages[k] == m) {
            return o->only[k];
        }
    }
    return false;
}

/* Returns -1 on a socket error (the bus went away). Frames go into d, or into the unharmed
 * pass line when --only leaves them out. */
static int receive(const options_t *o, side_t *s, tsc_fault_dir_t *d, tsc_fault_dir_t *pass, uint64_t now_us)
{
    for (int i = 0; i < RX_BURST; i++) {
        tsc_can_frame_t f;
        int rc = tsc_can_linux_recv(&s->can, &f);
        if (rc < 0) {
            return -1;
        }
        if (rc == 0) {
            return 0;
        }
        tsc_fault_dir_input(faulted(o, &f) ? d : pass, now_us, &f);
    }
    return 0;
}

/* ---- summary ----------------------------------------------------------------------------- */

/* Junk frames per second of on-period time. */
static double achieved_hz(const junk_side_t *j, uint64_t now_us)
{
    uint64_t active_us = tsc_fault_junk_active_us(&j->gen, now_us);
    return active_us > 0u ? (double)j->gen.stats.sent * 1e6 / (double)active_us : 0.0;
}

static void print_summary(FILE *out, const options_t *o, double elapsed_s, uint64_t now_us, const tsc_fault_dir_t *dirs,
                          const side_t *sides, const junk_side_t *junk)
{
    fprintf(out, PROG ": %.1f s, seed %llu\n", elapsed_s, (unsigned long long)o->seed);
    for (int i = 0; i < N_DIRS; i++) {
        const tsc_fault_dir_stats_t *s = &dirs[i].stats;
        fprintf(out, PROG ":   %-8s received %llu, lost %llu, duplicated %llu, held back %llu, sent %llu, "
                     "overflow %llu, send errors %llu, max pending %u; %llu crossed unharmed (--only)\n",
                dir_name[i], (unsigned long long)s->received, (unsigned long long)s->lost,
                (unsigned long long)s->duplicated, (unsigned long long)s->reordered, (unsigned long long)s->released,
                (unsigned long long)s->overflow,
                (unsigned long long)sides[i == TO_ROBOT ? SIDE_ROBOT : SIDE_HOST].send_errors,
                s->max_pending, (unsigned long long)dirs[N_DIRS + i].stats.received);
    }
    for (int i = 0; i < N_SIDES; i++) {
        if (!o->junk_on[i] || o->junk.rate_hz <= 0.0) {
            continue;
        }
        const tsc_fault_junk_stats_t *s = &junk[i].gen.stats;
        fprintf(out, PROG ":   junk on %s: sent %llu (ours %llu, others %llu, extended %llu, remote %llu), "
                     "%.1f frames/s while on, skipped late %llu, send errors %llu\n",
                side_name[i], (unsigned long long)s->sent, (unsigned long long)s->ours,
                (unsigned long long)s->others, (unsigned long long)s->ext, (unsigned long long)s->rtr,
                achieved_hz(&junk[i], now_us), (unsigned long long)junk[i].late_skipped,
                (unsigned long long)junk[i].send_errors);
    }
}

static void json_dir(FILE *f, const char *name, const tsc_fault_dir_t *d, const tsc_fault_dir_t *pass,
                     const side_t *dest, bool last)
{
    const tsc_fault_dir_stats_t *s = &d->stats;
    const tsc_fault_dir_config_t *c = &d->cfg;
    fprintf(f, "  \"%s\": {\"loss\": %g, \"dup\": %g, \"dup_gap_ms\": %g, \"reorder\": %g, \"reorder_frames\": %u, "
               "\"reorder_max_ms\": %g, \"delay_ms\": %g, \"jitter_ms\": %g,\n"
               "    \"received\": %llu, \"lost\": %llu, \"duplicated\": %llu, \"held_back\": %llu, \"sent\": %llu, "
               "\"overflow\": %llu, \"send_errors\": %llu, \"send_blocked\": %llu, \"max_pending\": %u, "
               "\"pending_at_exit\": %u, \"unfaulted\": %llu}%s\n",
            name, c->loss, c->dup, c->dup_gap_us / 1e3, c->reorder, c->reorder_frames, c->reorder_max_us / 1e3,
            c->delay_us / 1e3, c->jitter_us / 1e3, (unsigned long long)s->received, (unsigned long long)s->lost,
            (unsigned long long)s->duplicated, (unsigned long long)s->reordered, (unsigned long long)s->released,
            (unsigned long long)s->overflow, (unsigned long long)dest->send_errors,
            (unsigned long long)dest->send_blocked, s->max_pending, tsc_fault_dir_pending(d),
            (unsigned long long)pass->stats.received, last ? "" : ",");
}

static int write_json(const options_t *o, double start_unix_s, double elapsed_s, uint64_t now_us,
                      const tsc_fault_dir_t *dirs, const side_t *sides, const junk_side_t *junk)
{
    char tmp[4096];
    if (snprintf(tmp, sizeof tmp, "%s.tmp", o->summary_json) >= (int)sizeof tmp) {
        fprintf(stderr, PROG ": --summary-json: path too long\n");
        return -1;
    }
    FILE *f = fopen(tmp, "w");
    if (f == NULL) {
        fprintf(stderr, PROG ": --summary-json %s: %s\n", tmp, strerror(errno));
        return -1;
    }
    fprintf(f, "{\n  \"seed\": %llu, \"start_unix_s\": %.6f, \"elapsed_s\": %.3f, \"host\": \"%s\", "
               "\"robot\": \"%s\",\n  \"junk_on_ms\": %g, \"junk_off_ms\": %g,\n",
            (unsigned long long)o->seed, start_unix_s, elapsed_s, o->iface[SIDE_HOST], o->iface[SIDE_ROBOT],
            o->junk.on_us / 1e3, o->junk.off_us / 1e3);
    json_dir(f, dir_name[TO_ROBOT], &dirs[TO_ROBOT], &dirs[N_DIRS + TO_ROBOT], &sides[SIDE_ROBOT], false);
    json_dir(f, dir_name[TO_HOST], &dirs[TO_HOST], &dirs[N_DIRS + TO_HOST], &sides[SIDE_HOST], false);
    fprintf(f, "  \"junk\": {");
    for (int i = 0; i < N_SIDES; i++) {
        const tsc_fault_junk_stats_t *s = &junk[i].gen.stats;
        fprintf(f, "%s\"%s\": {\"rate_hz\": %g, \"sent\": %llu, \"ours\": %llu, \"others\": %llu, \"ext\": %llu, "
                   "\"rtr\": %llu, \"achieved_hz\": %.1f, \"skipped_late\": %llu, \"send_errors\": %llu}",
                i > 0 ? ",\n           " : "", side_name[i], o->junk_on[i] ? o->junk.rate_hz : 0.0,
                (unsigned long long)s->sent, (unsigned long long)s->ours, (unsigned long long)s->others,
                (unsigned long long)s->ext, (unsigned long long)s->rtr,
                achieved_hz(&junk[i], now_us), (unsigned long long)junk[i].late_skipped,
                (unsigned long long)junk[i].send_errors);
    }
    fprintf(f, "}\n}\n");
    if (fclose(f) != 0 || rename(tmp, o->summary_json) != 0) {
        fprintf(stderr, PROG ": --summary-json %s: %s\n", o->summary_json, strerror(errno));
        return -1;
    }
    return 0;
}

/* The junk a run with these options sends, frame for frame (the same streams as run()). */
static int dump_junk(const options_t *o)
{
    if (o->junk.rate_hz <= 0.0) {
        fprintf(stderr, PROG ": --junk-dump needs --junk-rate above 0\n");
        return 2;
    }
    for (int i = 0; i < N_SIDES; i++) {
        if (!o->junk_on[i]) {
            continue;
        }
        static tsc_fault_junk_t gen;
        tsc_fault_junk_init(&gen, &o->junk, o->seed, 2u + (uint64_t)i, 0u);
        for (uint32_t k = 0; k < o->junk_dump; k++) {
            uint64_t t_us = tsc_fault_junk_due_us(&gen);
            tsc_can_frame_t f;
            tsc_fault_junk_next(&gen, &f);
            printf("(%llu.%06llu) %s ", (unsigned long long)(t_us / 1000000u), (unsigned long long)(t_us % 1000000u),
                   o->iface[i]);
            printf((f.flags & TSC_CAN_FLAG_EXT) ? "%08X#" : "%03X#", (unsigned)f.id);
            if (f.flags & TSC_CAN_FLAG_RTR) {
                printf("R%u\n", (unsigned)f.dlc);
                continue;
            }
            for (uint8_t b = 0; b < f.dlc; b++) {
                printf("%02X", f.data[b]);
            }
            printf("\n");
        }
    }
    return fflush(stdout) == 0 ? 0 : 1;
}

static const char *junk_side_name(const options_t *o)
{
    if (o->junk_on[SIDE_HOST] && o->junk_on[SIDE_ROBOT]) {
        return "both";
    }
    return side_name[o->junk_on[SIDE_HOST] ? SIDE_HOST : SIDE_ROBOT];
}

/* ---- main loop --------------------------------------------------------------------------- */

static uint64_t next_wake_us(const tsc_fault_dir_t *dirs, const junk_side_t *junk, const options_t *o,
                             uint64_t now_us)
{
    uint64_t wake = now_us + IDLE_WAKE_US;
    for (int i = 0; i < 2 * N_DIRS; i++) {
        uint64_t t = tsc_fault_dir_next_due_us(&dirs[i]);
        wake = t < wake ? t : wake;
    }
    for (int i = 0; i < N_SIDES; i++) {
        uint64_t t = o->junk_on[i] ? tsc_fault_junk_due_us(&junk[i].gen) : UINT64_MAX;
        if (t != UINT64_MAX && t < now_us + o->junk_batch_us) {
            t = now_us + o->junk_batch_us; /* let a few fall due: one wake-up sends them all */
        }
        wake = t < wake ? t : wake;
    }
    return wake;
}

static int run(const options_t *o, side_t *sides, tsc_fault_dir_t *dirs, junk_side_t *junk, uint64_t start_us)
{
    sigset_t wait_mask;
    sigemptyset(&wait_mask);
    uint64_t end_us = o->duration_s > 0.0 ? start_us + (uint64_t)(o->duration_s * 1e6) : UINT64_MAX;
    while (!stop_requested) {
        uint64_t now = mono_us();
        if (now >= end_us) {
            break;
        }
        for (int i = 0; i < 2 * N_DIRS; i++) {
            release_due(&dirs[i], &sides[i % N_DIRS == TO_ROBOT ? SIDE_ROBOT : SIDE_HOST], now);
        }
        for (int i = 0; i < N_SIDES; i++) {
            if (o->junk_on[i]) {
                send_junk(&junk[i], &sides[i], now, o->junk_max_late_us);
            }
        }
        uint64_t wake = next_wake_us(dirs, junk, o, now);
        wake = wake < end_us ? wake : end_us;
        uint64_t wait_us = wake > now ? wake - now : 0u;
        struct timespec ts = {.tv_sec = (time_t)(wait_us / 1000000u), .tv_nsec = (long)(wait_us % 1000000u) * 1000L};
        struct pollfd p[N_SIDES];
        for (int i = 0; i < N_SIDES; i++) {
            p[i] = (struct pollfd){.fd = sides[i].can.fd, .events = (short)(POLLIN | (sides[i].blocked ? POLLOUT : 0)),
                                   .revents = 0};
        }
        int rc = ppoll(p, N_SIDES, &ts, &wait_mask); /* SIGINT/SIGTERM are let in only here */
        if (rc < 0 && errno != EINTR) {
            fprintf(stderr, PROG ": poll: %s\n", strerror(errno));
            return 1;
        }
        now = mono_us();
        for (int i = 0; i < N_SIDES && rc > 0; i++) {
            if (p[i].revents & (POLLERR | POLLHUP | POLLNVAL)) {
                fprintf(stderr, PROG ": %s bus %s: socket error\n", side_name[i], o->iface[i]);
                return 1;
            }
            if (p[i].revents & POLLOUT) {
                sides[i].blocked = false;
            }
            const int d = i == SIDE_HOST ? TO_ROBOT : TO_HOST;
            if ((p[i].revents & POLLIN) && receive(o, &sides[i], &dirs[d], &dirs[N_DIRS + d], now) < 0) {
                fprintf(stderr, PROG ": %s bus %s: %s\n", side_name[i], o->iface[i], strerror(errno));
                return 1;
            }
        }
    }
    return 0;
}

static int open_sides(const options_t *o, side_t *sides)
{
    for (int i = 0; i < N_SIDES; i++) {
        char err[256];
        memset(&sides[i], 0, sizeof sides[i]);
        if (tsc_can_linux_open(&sides[i].can, o->iface[i], 0u, TSC_CAN_LINUX_ALL, err, sizeof err) != 0) {
            fprintf(stderr, PROG ": %s side: %s\n", side_name[i], err);
            for (int k = 0; k < i; k++) {
                tsc_can_linux_close(&sides[k].can);
            }
            return -1;
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    static options_t o;
    int rc = parse_options(argc, argv, &o);
    if (rc != 0) {
        return rc;
    }
    /* per direction, the faulted line, then the unharmed one (--only): 4 x 50 KB, static */
    static tsc_fault_dir_t dirs[2 * N_DIRS];
    static side_t sides[N_SIDES];
    static junk_side_t junk[N_SIDES];
    for (int i = 0; i < N_DIRS; i++) {
        const char *why = tsc_fault_dir_config_check(&o.dir[i]);
        if (why != NULL) {
            fprintf(stderr, PROG ": %s: %s\n", dir_name[i], why);
            return 2;
        }
        tsc_fault_dir_init(&dirs[i], &o.dir[i], o.seed, (uint64_t)i);
        const tsc_fault_dir_config_t clean = {.reorder_frames = 1u, .reorder_max_us = 0u};
        tsc_fault_dir_init(&dirs[N_DIRS + i], &clean, o.seed, (uint64_t)(N_DIRS + i));
    }
    const char *why = tsc_fault_junk_config_check(&o.junk);
    if (why != NULL) {
        fprintf(stderr, PROG ": %s\n", why);
        return 2;
    }
    if (o.junk_dump > 0u) {
        return dump_junk(&o);
    }
    if (open_sides(&o, sides) != 0) {
        return 1;
    }
    sigset_t block;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    sigprocmask(SIG_BLOCK, &block, NULL);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    uint64_t start_us = mono_us();
    struct timespec wall;
    clock_gettime(CLOCK_REALTIME, &wall); /* junk periods in the clock of candump's timestamps */
    double start_unix_s = (double)wall.tv_sec + (double)wall.tv_nsec * 1e-9;
    for (int i = 0; i < N_SIDES; i++) {
        tsc_fault_junk_init(&junk[i].gen, &o.junk, o.seed, 2u + (uint64_t)i, start_us);
    }
    if (!o.quiet) {
        fprintf(stderr, PROG ": up: host %s <-> robot %s, seed %llu, loss %g/%g, dup %g/%g, reorder %g/%g, "
                        "delay %g/%g ms, junk %g frames/s on %s\n",
                o.iface[SIDE_HOST], o.iface[SIDE_ROBOT], (unsigned long long)o.seed, o.dir[TO_ROBOT].loss,
                o.dir[TO_HOST].loss, o.dir[TO_ROBOT].dup, o.dir[TO_HOST].dup, o.dir[TO_ROBOT].reorder,
                o.dir[TO_HOST].reorder, o.dir[TO_ROBOT].delay_us / 1e3, o.dir[TO_HOST].delay_us / 1e3,
                o.junk.rate_hz, junk_side_name(&o));
    }
    rc = run(&o, sides, dirs, junk, start_us);
    uint64_t end_us = mono_us();
    double elapsed_s = (double)(end_us - start_us) * 1e-6;
    if (!o.quiet) {
        print_summary(stderr, &o, elapsed_s, end_us, dirs, sides, junk);
    }
    if (o.summary_json != NULL && write_json(&o, start_unix_s, elapsed_s, end_us, dirs, sides, junk) != 0) {
        rc = rc != 0 ? rc : 1;
    }
    for (int i = 0; i < N_SIDES; i++) {
        tsc_can_linux_close(&sides[i].can);
    }
    return rc;
}
