/* tsc-dispatch: the dispatcher core (tsc_dispatch.h) on a SocketCAN bus. This file is the edge:
 * clocks, the socket, the planner thread, stdin, signals and the terminal (the command line
 * is tsc_dispatch_cli.c, the files tsc_dispatch_files.c). */
#define _GNU_SOURCE /* SCHED_IDLE: Linux only, like SocketCAN */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "dispatch/tsc_dispatch_cli.h"
#include "dispatch/tsc_dispatch_files.h"
#include "dispatch/tsc_dispatch.h"
#include "port/linux/tsc_can_linux.h"
#include "port/tsc_port.h"
#include "dispatch/tsc_dispatch_log.h"
#include "dispatch/tsc_dispatch_sec.h"
#include "dispatch/tsc_dispatch_term.h"
#include "tsc_keyfile.h"

#define PROG "tsc-dispatch"
#define RX_PER_LOOP 2048u
#define TX_BACKLOG 1024u
#define FILE_POLL_S 0.5     /* clients file mtime check, wall seconds */
#define TABLE_PERIOD_S 0.25 /* terminal redraw, wall seconds */
#define LOOP_GAP_MS 50u     /* simulated: frames are taken in batches at most this far apart */
#define SETTLE_MS 1000u     /* --until-deployed: simulated time logged after deployment (a Kobuki brakes) */
/* The loop reads the clock at least every MAX_SLEEP_S (its longest sleep) plus a pass's work;
 * a gap beyond that by LATE_S means the host did not run us: simulated time pauses for it, as
 * tsc-robot-sil's does, so a host that stalls the dispatcher and the SIL robots together loses
 * no robot for it. */
#define MAX_SLEEP_S 0.1
#define LATE_S 0.15

static volatile sig_atomic_t stop_signals;

static void on_signal(int sig)
{
    (void)sig;
    stop_signals++;
    if (stop_signals > 1) {
        _exit(130); /* second interrupt: leave now */
    }
}
/* ---- clocks and the planner thread ---------------------------------------------------- */

static double mono_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

typedef struct {
    tsc_dispatch_job_t *job;
    pthread_t thread;
    bool running;
    int pipe_rd, pipe_wr;
} planner_t;

static planner_t planner_g;

static double job_clock_s(void *ctx)
{
    (void)ctx;
    return mono_s();
}

static void *plan_thread(void *arg)
{
    tsc_dispatch_job_t *job = arg;
    job->clock = job_clock_s; /* the certificate's budget is wall time */
    double t0 = mono_s();
    (void)tsc_dispatch_job_run(job);
    job->run_s = mono_s() - t0;
    char one = 1;
    ssize_t w = write(planner_g.pipe_wr, &one, 1u);
    (void)w;
    return NULL;
}

/* The optimizer runs at SCHED_IDLE, so the heartbeat loop (and, on a shared machine such as
 * the SIL rig, the robots) always get the CPU first: a long global search never trips a
 * robot's watchdog. Falls back to the default policy where SCHED_IDLE is refused. */
static bool start_planner(tsc_dispatch_job_t *job)
{
    pthread_attr_t attr;
    struct sched_param prm = {0};
    bool ok = pthread_attr_init(&attr) == 0 && pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED) == 0 &&
              pthread_attr_setschedpolicy(&attr, SCHED_IDLE) == 0 && pthread_attr_setschedparam(&attr, &prm) == 0 &&
              pthread_create(&planner_g.thread, &attr, plan_thread, job) == 0;
    (void)pthread_attr_destroy(&attr);
    return ok || pthread_create(&planner_g.thread, NULL, plan_thread, job) == 0;
}

/* ---- the loop ------------------------------------------------------------------------- */

typedef struct {
    const tsc_dispatch_opts_t *o;
    tsc_dispatch_t *d;
    tsc_can_linux_t can;
    tsc_dispatch_logs_t logs;
    tsc_dispatch_out_t out;
    tsc_dispatch_sec_t *sec;   /* NULL: --insecure */
    bool refused_told[TSC_DISPATCH_SEC_NODES];
    tsc_can_frame_t backlog[TX_BACKLOG];
    size_t n_backlog;
    double wall0;
    double paused_s;      /* wall time simulated time stood still: the host did not run us */
    uint64_t last_now_us; /* the latest simulated time handed out */
    double last_read_wall; /* when the clock was last read (0: not yet) */
    bool table;           /* stdout is a terminal: redraw a table */
    int table_lines;
    double next_table_wall;
    uint64_t next_line_us;
    bool deployed_once;
    uint64_t settle_until_us;
    int exit_code;
    bool done;
    bool stdin_open;
    char line[512];
    size_t line_len;
    tsc_dispatch_clients_t clients;
    struct timespec clients_mtime;
    off_t clients_size;
    double next_file_wall;
} app_t;

static uint64_t sim_now_us(app_t *a)
{
    double wall = mono_s();
    double gap_s = wall - a->last_read_wall;
    if (a->last_read_wall > 0.0 && gap_s > MAX_SLEEP_S + LATE_S) {
        a->wall0 += gap_s - MAX_SLEEP_S;
        a->paused_s += gap_s - MAX_SLEEP_S;
    }
    a->last_read_wall = wall;
    double t = (wall - a->wall0) * a->o->speedup * 1e6;
    uint64_t now = t > 0.0 ? (uint64_t)t : 0u;
    a->last_now_us = now > a->last_now_us ? now : a->last_now_us; /* never back after a pause */
    return a->last_now_us;
}

static void table_erase(app_t *a)
{
    if (a->table && a->table_lines > 0) {
        printf("\033[%dA\033[J", a->table_lines);
        fflush(stdout);
        a->table_lines = 0;
    }
}

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void say(app_t *a, const char *fmt, ...)
{
    table_erase(a);
    fprintf(stderr, PROG ": ");
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void transmit(app_t *a, const tsc_can_frame_t *f)
{
    if (a->n_backlog == 0u) {
        int rc = tsc_can_linux_send(&a->can, f);
        if (rc == 0) {
            return;
        }
        if (rc != TSC_PORT_EFULL) {
            say(a, "CAN send failed: %s", strerror(errno));
            a->exit_code = TSC_DISPATCH_EXIT_FAIL;
            a->done = true;
            return;
        }
    }
    if (a->n_backlog < TX_BACKLOG) {
        a->backlog[a->n_backlog++] = *f; /* queue full: sent on the next pass, in order */
    }
}

static void flush_backlog(app_t *a)
{
    size_t k = 0u;
    while (k < a->n_backlog && tsc_can_linux_send(&a->can, &a->backlog[k]) == 0) {
        k++;
    }
    memmove(a->backlog, a->backlog + k, (a->n_backlog - k) * sizeof a->backlog[0]);
    a->n_backlog -= k;
}

/* A frame of the core onto the bus, with its authenticator. */
static void send_sealed(app_t *a, const tsc_can_frame_t *f)
{
    tsc_can_frame_t w[TSC_SEC_SEAL_MAX];
    int k = a->sec != NULL ? tsc_dispatch_sec_seal(a->sec, f, w) : 1;
    if (a->sec == NULL) {
        w[0] = *f;
    }
    if (k < 0) {
        say(a, "cannot authenticate frame 0x%03X: %s", (unsigned)f->id, tsc_sec_strerror(k));
    }
    for (int i = 0; i < k; i++) {
        transmit(a, &w[i]);
    }
}

static void poll_sec(app_t *a)
{
    if (a->sec == NULL) {
        return;
    }
    tsc_can_frame_t f[32];
    size_t n = tsc_dispatch_sec_poll(a->sec, sim_now_us(a), f, 32);
    for (size_t i = 0; i < n; i++) {
        transmit(a, &f[i]);
    }
}

static void handle(app_t *a)
{
    tsc_dispatch_out_t *out = &a->out;
    for (size_t i = 0; i < out->n_tx; i++) {
        send_sealed(a, &out->tx[i]);
    }
    for (size_t i = 0; i < out->n_rows && a->logs.traj != NULL; i++) {
        tsc_dispatch_log_traj_row(a->logs.traj, &out->rows[i]);
    }
    for (size_t i = 0; i < out->n_events; i++) {
        table_erase(a);
        tsc_dispatch_term_event(stderr, &out->events[i]);
    }
    if (out->dropped > 0u) {
        say(a, "internal: %zu outputs did not fit in one call", out->dropped);
    }
    if (out->job != NULL) {
        planner_g.job = out->job;
        planner_g.running = start_planner(out->job);
        if (!planner_g.running) {
            say(a, "cannot start the planner thread: %s", strerror(errno));
            tsc_dispatch_job_free(out->job);
            a->exit_code = TSC_DISPATCH_EXIT_FAIL;
            a->done = true;
        }
    }
    if (out->deployed && !a->deployed_once) {
        a->deployed_once = true;
        a->settle_until_us = sim_now_us(a) + (uint64_t)SETTLE_MS * 1000u;
    }
    if (out->finished && !a->done) {
        a->exit_code = out->exit_code;
        a->done = true;
    }
}

static void receive(app_t *a)
{
    tsc_can_frame_t f;
    tsc_can_linux_meta_t meta;
    char line[96];
    for (unsigned k = 0; k < RX_PER_LOOP; k++) {
        int rc = tsc_can_linux_recv_meta(&a->can, &f, &meta);
        if (rc == 0) {
            return;
        }
        if (rc < 0) {
            say(a, "CAN receive failed: %s", strerror(errno));
            a->exit_code = TSC_DISPATCH_EXIT_FAIL;
            a->done = true;
            return;
        }
        if (a->logs.bus != NULL) {
            tsc_dispatch_log_candump(line, sizeof line, meta.wall_s, a->o->can, &f);
            fputs(line, a->logs.bus);
        }
        if (meta.own) {
            continue;
        }
        tsc_can_frame_t d = f;
        int sr = a->sec != NULL ? tsc_dispatch_sec_rx(a->sec, sim_now_us(a), &f, &d) : 1;
        if (sr < 0) {
            uint8_t node = (uint8_t)(f.id & TSC_CAN_NODE_MASK);
            if (!a->refused_told[node]) { /* once per node: the counts come at exit */
                a->refused_told[node] = true;
                say(a, "frame 0x%03X refused: %s (further refusals are counted)", (unsigned)f.id,
                    tsc_sec_strerror(sr));
            }
        } else if (sr == 1) {
            tsc_dispatch_on_frame(a->d, sim_now_us(a), &d, &a->out);
            handle(a);
        }
    }
}

static void collect_plan(app_t *a)
{
    char drain[16];
    if (!planner_g.running || read(planner_g.pipe_rd, drain, sizeof drain) <= 0) {
        return;
    }
    pthread_join(planner_g.thread, NULL);
    planner_g.running = false;
    tsc_dispatch_on_plan(a->d, sim_now_us(a), planner_g.job, &a->out);
    planner_g.job = NULL;
    handle(a);
}

static void set_clients(app_t *a, const tsc_dispatch_clients_t *c, const char *why)
{
    if (tsc_dispatch_set_clients(a->d, sim_now_us(a), c, why, &a->out) != 0) {
        say(a, "out of memory for the new clients");
    }
    handle(a);
}

static void stdin_line(app_t *a, const char *line)
{
    tsc_dispatch_cmd_t cmd;
    char msg[256];
    if (tsc_dispatch_cmd_parse(line, &cmd, msg, sizeof msg) != 0) {
        say(a, "stdin: %s", msg);
        return;
    }
    if (cmd.kind == TSC_DISPATCH_CMD_NONE) {
        return;
    }
    if (cmd.kind == TSC_DISPATCH_CMD_GONE) {
        if (tsc_dispatch_forget(a->d, sim_now_us(a), (uint8_t)cmd.index, &a->out) != 0) {
            say(a, "stdin: gone %zu: no such robot", cmd.index);
        }
        handle(a);
        return;
    }
    if (tsc_dispatch_cmd_apply(&cmd, &a->clients, msg, sizeof msg) != 0) {
        say(a, "stdin: %s", msg);
        return;
    }
    set_clients(a, &a->clients, msg);
}

static void read_stdin(app_t *a)
{
    char buf[512];
    ssize_t n = read(STDIN_FILENO, buf, sizeof buf);
    if (n <= 0) {
        if (n == 0 || (errno != EAGAIN && errno != EINTR)) {
            a->stdin_open = false; /* EOF: keep running, just stop listening */
        }
        return;
    }
    for (ssize_t i = 0; i < n; i++) {
        if (buf[i] == '\n' || a->line_len + 1u >= sizeof a->line) {
            a->line[a->line_len] = '\0';
            stdin_line(a, a->line);
            a->line_len = 0u;
        } else {
            a->line[a->line_len++] = buf[i];
        }
    }
}

static bool mtime_changed(app_t *a)
{
    struct stat st;
    if (stat(a->o->clients, &st) != 0) {
        return false; /* being replaced: look again later */
    }
    bool changed = st.st_mtim.tv_sec != a->clients_mtime.tv_sec || st.st_mtim.tv_nsec != a->clients_mtime.tv_nsec ||
                   st.st_size != a->clients_size;
    a->clients_mtime = st.st_mtim;
    a->clients_size = st.st_size;
    return changed;
}

static void watch_clients(app_t *a)
{
    double now = mono_s();
    if (now < a->next_file_wall) {
        return;
    }
    a->next_file_wall = now + FILE_POLL_S;
    if (!mtime_changed(a)) {
        return;
    }
    tsc_dispatch_clients_t c;
    char err[TSC_DISPATCH_CLIENTS_ERR_MAX];
    if (tsc_dispatch_load_clients(a->o->clients, &c, err, sizeof err) != 0) {
        say(a, "clients file changed but is refused (keeping the old clients): %s", err);
        return;
    }
    if (!tsc_dispatch_clients_equal(&c, &a->clients)) {
        tsc_dispatch_clients_free(&a->clients);
        a->clients = c;
        set_clients(a, &a->clients, "clients file rewritten");
    } else {
        tsc_dispatch_clients_free(&c);
    }
}

static void progress(app_t *a, uint64_t now_us)
{
    if (a->o->quiet) {
        return;
    }
    if (a->table) {
        double now = mono_s();
        if (now >= a->next_table_wall) {
            a->next_table_wall = now + TABLE_PERIOD_S;
            table_erase(a);
            a->table_lines = tsc_dispatch_term_table(stdout, a->d, now_us);
            fflush(stdout);
        }
    } else if (a->o->progress_s > 0.0 && now_us >= a->next_line_us) {
        a->next_line_us = now_us + (uint64_t)(a->o->progress_s * 1e6);
        tsc_dispatch_term_line(stdout, a->d, now_us);
        fflush(stdout);
    }
}

/* Sleeps until the core is due, a frame batch is due, stdin or the planner has something
 * (at most MAX_SLEEP_S). */
static void wait_for_work(app_t *a, double last_pass_wall)
{
    double S = a->o->speedup;
    uint64_t now = sim_now_us(a);
    uint64_t due = a->out.next_due_us;
    double wait_s = due > now ? (double)(due - now) / 1e6 / S : 0.0;
    double gap_s = (double)LOOP_GAP_MS / 1000.0 / S;
    double batch_left = last_pass_wall + gap_s - mono_s();
    wait_s = wait_s > MAX_SLEEP_S ? MAX_SLEEP_S : wait_s;
    if (a->table && !a->o->quiet) {
        wait_s = wait_s > TABLE_PERIOD_S ? TABLE_PERIOD_S : wait_s;
    }
    if (a->n_backlog > 0u) {
        wait_s = wait_s > 0.002 ? 0.002 : wait_s;
    }
    struct pollfd fds[3];
    nfds_t n = 0;
    fds[n++] = (struct pollfd){planner_g.pipe_rd, POLLIN, 0};
    if (a->stdin_open) {
        fds[n++] = (struct pollfd){STDIN_FILENO, POLLIN, 0};
    }
    if (batch_left <= 0.0) {
        fds[n++] = (struct pollfd){a->can.fd, POLLIN, 0};
    } else if (batch_left < wait_s) {
        wait_s = batch_left; /* frames wait for the next batch, at most LOOP_GAP_MS */
    }
    int ms = (int)ceil(wait_s * 1000.0);
    if (poll(fds, n, ms) > 0 && a->stdin_open && (fds[1].revents & (POLLIN | POLLHUP)) != 0) {
        read_stdin(a);
    }
}

static void run(app_t *a)
{
    bool stop_sent = false;
    while (!a->done) {
        double pass_wall = mono_s();
        if (stop_signals > 0 && !stop_sent) {
            stop_sent = true;
            tsc_dispatch_stop(a->d, sim_now_us(a), &a->out);
            handle(a);
        }
        flush_backlog(a);
        receive(a);
        poll_sec(a);
        collect_plan(a);
        uint64_t now = sim_now_us(a);
        tsc_dispatch_tick(a->d, now, &a->out);
        handle(a);
        if (a->done) {
            break;
        }
        if (a->deployed_once && a->o->until_deployed && now >= a->settle_until_us && !stop_sent) {
            a->exit_code = TSC_DISPATCH_EXIT_OK;
            break;
        }
        if (a->o->timeout_s > 0.0 && !a->d->deployed && (double)now / 1e6 >= a->o->timeout_s && !stop_sent) {
            say(a, "not deployed within --timeout %g s: giving up", a->o->timeout_s);
            a->exit_code = TSC_DISPATCH_EXIT_FAIL;
            break;
        }
        watch_clients(a);
        progress(a, now);
        wait_for_work(a, pass_wall);
        (void)sim_now_us(a); /* a stall in the sleep is paused before anything reads the clock */
    }
}

static void final_report(app_t *a, uint64_t now_us)
{
    table_erase(a);
    if (a->o->quiet) {
        return;
    }
    if (a->table) {
        (void)tsc_dispatch_term_table(stdout, a->d, now_us);
    }
    const tsc_dispatch_t *d = a->d;
    double H = tsc_dispatch_H_measured(d);
    printf("%s: %s, epoch %u, H %.3f s at the measured poses%s%s; simulated time paused %.1f s (the host did "
           "not run the dispatcher)\n", PROG, d->deployed ? "deployed" : "not deployed", d->epoch, H,
           a->logs.dir[0] != '\0' ? ", logs in " : "", a->logs.dir, a->paused_s);
}

/* A failure of setup: the exit status tsc-dispatch ends with goes to a->exit_code, the
 * failed call's code is returned. */
static int setup_failed(app_t *a, int exit_status, int rc)
{
    a->exit_code = exit_status;
    return rc;
}

/* Returns 0, or the code of the call that failed (after its message) with the exit status in
 * a->exit_code. */
static int setup(app_t *a, const tsc_dispatch_opts_t *o)
{
    char err[512];
    memset(a, 0, sizeof *a);
    a->o = o;
    a->can.fd = -1;
    int rc = tsc_dispatch_load_clients(o->clients, &a->clients, err, sizeof err);
    if (rc != 0) {
        fprintf(stderr, PROG ": %s\n", err);
        return setup_failed(a, TSC_DISPATCH_EXIT_USAGE, rc);
    }
    (void)mtime_changed(a);
    a->d = tsc_dispatch_new(&o->cfg, &a->clients, err, sizeof err);
    if (a->d == NULL) {
        fprintf(stderr, PROG ": %s\n", err);
        return setup_failed(a, TSC_DISPATCH_EXIT_USAGE, TSC_DISPATCH_EINVAL);
    }
    if (o->robots_file != NULL && (rc = tsc_dispatch_load_speeds(o->robots_file, a->d)) != 0) {
        return setup_failed(a, TSC_DISPATCH_EXIT_USAGE, rc);
    }
    if (o->key_file != NULL) {
        static tsc_dispatch_sec_t sec;
        tsc_sec_keys_t keys;
        uint8_t seed[TSC_SEC_SEED_LEN];
        if ((rc = tsc_keyfile_load(o->key_file, TSC_SEC_HOST, &keys, err, sizeof err)) != TSC_KEYFILE_OK ||
            (rc = tsc_keyfile_random(seed, sizeof seed, err, sizeof err)) != TSC_KEYFILE_OK) {
            fprintf(stderr, PROG ": --key-file: %s\n", err);
            return setup_failed(a, TSC_DISPATCH_EXIT_USAGE, rc);
        }
        if ((rc = tsc_dispatch_sec_init(&sec, &keys, seed)) != TSC_SEC_OK) {
            fprintf(stderr, PROG ": --key-file %s: cannot start authentication\n", o->key_file);
            return setup_failed(a, TSC_DISPATCH_EXIT_FAIL, rc);
        }
        a->sec = &sec;
    }
    if ((rc = tsc_can_linux_open(&a->can, o->can, 0u, TSC_CAN_LINUX_MONITOR, err, sizeof err)) != 0) {
        fprintf(stderr, PROG ": %s\n", err);
        return setup_failed(a, TSC_DISPATCH_EXIT_FAIL, rc);
    }
    if ((rc = tsc_dispatch_logs_open(&a->logs, o->log_dir)) != 0) {
        return setup_failed(a, TSC_DISPATCH_EXIT_USAGE, rc);
    }
    int p[2];
    if (pipe(p) != 0) {
        fprintf(stderr, PROG ": pipe: %s\n", strerror(errno));
        return setup_failed(a, TSC_DISPATCH_EXIT_FAIL, TSC_DISPATCH_EIO);
    }
    planner_g.pipe_rd = p[0];
    planner_g.pipe_wr = p[1];
    (void)fcntl(p[0], F_SETFL, fcntl(p[0], F_GETFL, 0) | O_NONBLOCK);
    a->stdin_open = fcntl(STDIN_FILENO, F_SETFL, fcntl(STDIN_FILENO, F_GETFL, 0) | O_NONBLOCK) == 0;
    a->table = isatty(STDOUT_FILENO) != 0;
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    return 0;
}

static const char *base_name(const char *path, char *buf, size_t size)
{
    const char *s = strrchr(path, '/');
    snprintf(buf, size, "%s", s != NULL ? s + 1 : path);
    char *dot = strrchr(buf, '.');
    if (dot != NULL && dot != buf) {
        *dot = '\0';
    }
    return buf;
}

int main(int argc, char **argv)
{
    static tsc_dispatch_opts_t o;
    int rc = tsc_dispatch_parse(argc, argv, &o);
    if (rc != 0) {
        return rc == TSC_DISPATCH_HELP ? 0 : TSC_DISPATCH_EXIT_USAGE;
    }
    static app_t a;
    if (setup(&a, &o) == 0) {
        if (!o.quiet) {
            fprintf(stderr, PROG ": %s mode, %s method, %zu clients, waiting for %u robots on %s (speed-up %g)\n",
                    tsc_dispatch_mode_name(o.cfg.mode), tsc_opt_method_name(o.cfg.opt.method), a.clients.n,
                    o.cfg.expected_robots, o.can, o.speedup);
        }
        a.wall0 = mono_s();
        run(&a);
        if (planner_g.running) {
            pthread_join(planner_g.thread, NULL);
            tsc_dispatch_job_free(planner_g.job);
        }
        uint64_t now = sim_now_us(&a);
        char name[256];
        tsc_dispatch_log_meta_t meta = {o.scenario != NULL ? o.scenario : base_name(o.clients, name, sizeof name), o.can,
                                   o.speedup, now, NULL, -1};
        if (tsc_dispatch_logs_close(&a.logs, a.d, &meta) != 0 && a.exit_code == 0) {
            a.exit_code = TSC_DISPATCH_EXIT_FAIL;
        }
        final_report(&a, now);
        if (a.sec != NULL && !o.quiet) {
            const tsc_sec_stats_t *st = &a.sec->sec.stats;
            fprintf(stderr, PROG ": authentication: %u frames verified; refused %u bad MAC, %u no authenticator, "
                            "%u unsynchronised, %u no room; %u stale answers dropped; %u challenges sent, "
                            "%u syncs taken, %u sent\n",
                    st->verified, st->refused_mac, st->refused_noauth, st->refused_unsynced, st->refused_full,
                    a.sec->stale_acks, st->challenges_sent, st->syncs_taken, st->syncs_sent);
        } else if (a.sec == NULL && !o.quiet) {
            fprintf(stderr, PROG ": ran INSECURE (--insecure): no frame was authenticated\n");
        }
    }
    rc = a.exit_code; /* setup's failure, or the run's */
    tsc_can_linux_close(&a.can);
    tsc_dispatch_free(a.d);
    tsc_dispatch_clients_free(&a.clients);
    return rc;
}
