/* tsc-sim: one deployment in the in-process closed-loop simulator (sim/tsc_sim.h). */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "dispatch/tsc_dispatch_log.h"
#include "port/linux/tsc_cli.h"
#include "plan/tsc_csv.h"
#include "sim/tsc_sim.h"
#include "tsc_keyfile.h"
#include "tsc_proto.h"

#define PROG "tsc-sim"
#define EXIT_USAGE 2
#define PARSE_HELP 1 /* parse: --help was printed */

static const char USAGE[] =
    "usage: " PROG " --clients CLIENTS.csv --robots ROBOTS.csv [options]\n"
    "Runs the dispatcher core and every robot's firmware (node, robot loop, Kobuki driver) on\n"
    "simulated bases over an in-memory CAN bus, in simulated time, until the fleet is deployed.\n"
    "  --clients FILE          header x,y or x,y,w\n"
    "  --robots FILE           header id,x,y,theta,speed[,radius_m]: node ids 1..127, true start\n"
    "                          poses, speeds, footprint radii (default 0.177 m, a Kobuki)\n"
    "  --mode direct|paper     as tsc-dispatch (default direct)\n"
    "  --method M              global | exact | paper (default: global in direct, paper in paper mode)\n"
    "  --restarts N --seed N --max-iter N   optimizer settings, as tsc-plan\n"
    "  --tolerance M           deployed once the plan moves less than M metres (default 0.05)\n"
    "  --profile kobuki|unicycle  every robot's base (default kobuki)\n"
    "  --omega-max W           unicycle turn-rate limit, rad/s (default 3.14159)\n"
    "  --arrival M             arrival radius configured by the dispatcher (default 0.05)\n"
    "  --separation-m M        keep M metres between robot centres; 0: no avoidance at all (the\n"
    "                          paper's behaviour); default: r_i + r_j + the margin\n"
    "  --margin-m M            added to the footprints for the default separation (default 0.05)\n"
    "  --noise W,S,G           base disturbances: wheel-speed noise fraction, slip fraction, gyro\n"
    "                          noise rad (default 0,0,0); --plant-seed N seeds them (default 0)\n"
    "  --plan-latency S        simulated time a planning job takes (default 0)\n"
    "  --plan-jitter S         each job takes up to S more (uniform; default 0)\n"
    "  --stall S[,RATE]        each robot pauses for up to S at RATE pauses per second (default 1):\n"
    "                          its clock falls behind the host's, as a loaded host does to\n"
    "                          tsc-robot-sil (default 0: never); --delay-seed N seeds both (0)\n"
    "  --sample S              ground-truth sample period (default 0.1)\n"
    "  --settle S              run on S s after deployment (default 1)\n"
    "  --no-stop               do not stop the fleet (TSC_ESTOP) at the end\n"
    "  --max-time S            give up after S simulated seconds (default 600)\n"
    "  --out DIR               write DIR/summary.json, trajectories.csv, bus.log (as tsc-dispatch\n"
    "                          --log, with simulated times; tsc-plot reads them), truth.csv\n"
    "                          (t,id,x,y,theta,state: true poses) and H.csv (t,H_true_s)\n"
    "  --scenario NAME         name in summary.json (default: the clients file's base name)\n"
    "  --quiet                 no summary line\n"
    "  --key-file FILE         authenticate every frame with this fleet key, as on a real bus\n"
    "Exit: 0 deployed (and stopped), 1 not, 2 bad usage or input.\n";

typedef struct {
    const char *clients, *robots, *out, *scenario, *key_file;
    bool method_given, quiet;
    tsc_sim_config_t cfg;
} options_t;

static int usage_error(const char *what, const char *value)
{
    fprintf(stderr, PROG ": %s%s%s (see --help)\n", what, value != NULL ? ": " : "",
            value != NULL ? value : "");
    return TSC_CLI_EVALUE;
}

enum {
    O_CLIENTS = 1, O_ROBOTS, O_MODE, O_METHOD, O_RESTARTS, O_SEED, O_MAX_ITER, O_TOL, O_PROFILE,
    O_OMEGA, O_ARRIVAL, O_NOISE, O_PLANT_SEED, O_LATENCY, O_SAMPLE, O_SETTLE, O_NO_STOP,
    O_MAX_TIME, O_OUT, O_SCENARIO, O_QUIET, O_SEPARATION, O_MARGIN, O_JITTER, O_STALL, O_DELAY_SEED, O_HELP,
    O_KEY_FILE
};

static int option(int c, const char *v, options_t *o)
{
    tsc_sim_config_t *s = &o->cfg;
    tsc_dispatch_config_t *d = &o->cfg.dispatch;
    uint32_t u = 0;
    char extra;
    switch (c) {
    case O_CLIENTS: o->clients = v; return 0;
    case O_KEY_FILE: o->key_file = v; return 0;
    case O_ROBOTS: o->robots = v; return 0;
    case O_OUT: o->out = v; return 0;
    case O_SCENARIO: o->scenario = v; return 0;
    case O_QUIET: o->quiet = true; return 0;
    case O_NO_STOP: s->stop = false; return 0;
    case O_MODE:
        return tsc_dispatch_mode_parse(v, &d->mode) == 0 ? 0 : usage_error("--mode: not direct or paper", v);
    case O_METHOD:
        o->method_given = true;
        return tsc_opt_method_parse(v, &d->opt.method) == 0
                   ? 0 : usage_error("--method: not global, exact or paper", v);
    case O_RESTARTS: return tsc_cli_option_u32(PROG, "--restarts", v, 1, 100000, &d->opt.restarts);
    case O_SEED:
        if (tsc_cli_option_u32(PROG, "--seed", v, 0, 4294967295u, &u) != 0) return TSC_CLI_EVALUE;
        d->opt.seed = u;
        return 0;
    case O_MAX_ITER: return tsc_cli_option_u32(PROG, "--max-iter", v, 1, 100000, &d->opt.max_iter);
    case O_TOL: return tsc_cli_option_number(PROG, "--tolerance", v, 1e-6, 100.0, NULL, &d->tolerance_m);
    case O_PROFILE:
        if (strcmp(v, "kobuki") == 0 || strcmp(v, "unicycle") == 0) {
            s->profile = v[0] == 'k' ? TSC_PROFILE_KOBUKI : TSC_PROFILE_UNICYCLE;
            d->profile = (int)(v[0] == 'k' ? TSC_WIRE_PROFILE_KOBUKI : TSC_WIRE_PROFILE_UNICYCLE);
            return 0;
        }
        return usage_error("--profile: not kobuki or unicycle", v);
    case O_OMEGA:
        if (tsc_cli_option_number(PROG, "--omega-max", v, 0.001, 20.0, NULL, &d->omega_max_rad_s) != 0) {
            return TSC_CLI_EVALUE;
        }
        s->unicycle_omega_max_rad_s = d->omega_max_rad_s;
        return 0;
    case O_ARRIVAL: return tsc_cli_option_number(PROG, "--arrival", v, 0.001, 1.0, NULL, &d->arrival_radius_m);
    case O_SEPARATION: return tsc_cli_option_number(PROG, "--separation-m", v, 0.0, 10.0, NULL, &d->separation_m);
    case O_MARGIN: return tsc_cli_option_number(PROG, "--margin-m", v, 0.0, 1.0, NULL, &d->margin_m);
    case O_NOISE:
        if (sscanf(v, "%lf,%lf,%lf%c", &s->wheel_noise_frac, &s->slip_max, &s->gyro_noise_rad,
                   &extra) != 3) {
            return usage_error("--noise: not W,S,G", v);
        }
        return 0;
    case O_PLANT_SEED: return tsc_cli_option_u32(PROG, "--plant-seed", v, 0, 4294967295u, &s->plant_seed);
    case O_LATENCY: return tsc_cli_option_number(PROG, "--plan-latency", v, 0.0, 3600.0, NULL, &s->plan_latency_s);
    case O_JITTER: return tsc_cli_option_number(PROG, "--plan-jitter", v, 0.0, 3600.0, NULL, &s->plan_jitter_s);
    case O_STALL:
        s->stall_rate_hz = 1.0;
        if (sscanf(v, "%lf%c", &s->stall_max_s, &extra) != 1 &&
            sscanf(v, "%lf,%lf%c", &s->stall_max_s, &s->stall_rate_hz, &extra) != 2) {
            return usage_error("--stall: not S or S,RATE", v);
        }
        return 0;
    case O_DELAY_SEED: return tsc_cli_option_u32(PROG, "--delay-seed", v, 0, 4294967295u, &s->delay_seed);
    case O_SAMPLE: return tsc_cli_option_number(PROG, "--sample", v, 0.001, 3600.0, NULL, &s->sample_period_s);
    case O_SETTLE: return tsc_cli_option_number(PROG, "--settle", v, 0.0, 3600.0, NULL, &s->settle_s);
    case O_MAX_TIME: return tsc_cli_option_number(PROG, "--max-time", v, 0.001, 1e6, NULL, &s->max_time_s);
    default: return TSC_CLI_EVALUE;
    }
}

/* Returns 0 to run, PARSE_HELP after --help, or TSC_CLI_EVALUE after a message. */
static int parse(int argc, char **argv, options_t *o)
{
    static const struct option longs[] = {
        {"clients", required_argument, NULL, O_CLIENTS}, {"robots", required_argument, NULL, O_ROBOTS},
        {"mode", required_argument, NULL, O_MODE}, {"method", required_argument, NULL, O_METHOD},
        {"restarts", required_argument, NULL, O_RESTARTS}, {"seed", required_argument, NULL, O_SEED},
        {"max-iter", required_argument, NULL, O_MAX_ITER}, {"tolerance", required_argument, NULL, O_TOL},
        {"profile", required_argument, NULL, O_PROFILE}, {"omega-max", required_argument, NULL, O_OMEGA},
        {"arrival", required_argument, NULL, O_ARRIVAL}, {"noise", required_argument, NULL, O_NOISE},
        {"plant-seed", required_argument, NULL, O_PLANT_SEED},
        {"plan-latency", required_argument, NULL, O_LATENCY},
        {"plan-jitter", required_argument, NULL, O_JITTER}, {"stall", required_argument, NULL, O_STALL},
        {"delay-seed", required_argument, NULL, O_DELAY_SEED},
        {"sample", required_argument, NULL, O_SAMPLE}, {"settle", required_argument, NULL, O_SETTLE},
        {"no-stop", no_argument, NULL, O_NO_STOP}, {"max-time", required_argument, NULL, O_MAX_TIME},
        {"out", required_argument, NULL, O_OUT}, {"scenario", required_argument, NULL, O_SCENARIO},
        {"quiet", no_argument, NULL, O_QUIET}, {"separation-m", required_argument, NULL, O_SEPARATION},
        {"margin-m", required_argument, NULL, O_MARGIN}, {"help", no_argument, NULL, O_HELP},
        {"key-file", required_argument, NULL, O_KEY_FILE},
        {NULL, 0, NULL, 0}};
    memset(o, 0, sizeof *o);
    tsc_sim_config_default(&o->cfg);
    o->cfg.dispatch.profile = TSC_WIRE_PROFILE_KOBUKI;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, "h", longs, NULL)) != -1) {
        if (c == O_HELP || c == 'h') {
            fputs(USAGE, stdout);
            return PARSE_HELP;
        }
        if (c == '?' || c == ':') {
            return usage_error("unknown option or missing value", argv[optind - 1]);
        }
        if (option(c, optarg, o) != 0) {
            return TSC_CLI_EVALUE;
        }
    }
    if (optind < argc) {
        return usage_error("unexpected argument", argv[optind]);
    }
    if (o->clients == NULL || o->robots == NULL) {
        return usage_error("--clients FILE and --robots FILE are required", NULL);
    }
    if (!o->method_given && o->cfg.dispatch.mode == TSC_DISPATCH_MODE_PAPER) {
        o->cfg.dispatch.opt.method = TSC_OPT_PAPER;
    }
    tsc_dispatch_config_t d = o->cfg.dispatch;
    d.expected_robots = 1u; /* set from the robots file by tsc_sim_new */
    const char *why = tsc_dispatch_config_check(&d);
    return why == NULL ? 0 : usage_error(why, NULL);
}

/* ---- input ---------------------------------------------------------------------------- */

/* The whole file into *out (malloc). Returns 0, or TSC_SIM_EIO after a message. */
static int slurp(const char *path, char **out, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, PROG ": cannot open %s: %s\n", path, strerror(errno));
        return TSC_SIM_EIO;
    }
    size_t cap = 1u << 16, n = 0u;
    char *buf = malloc(cap);
    while (buf != NULL && (n += fread(buf + n, 1u, cap - n, f)) == cap) {
        char *b2 = realloc(buf, 2u * cap);
        if (b2 == NULL) {
            free(buf);
        }
        buf = b2;
        cap *= 2u;
    }
    const bool bad = ferror(f) != 0 || buf == NULL;
    fclose(f);
    if (bad) {
        fprintf(stderr, PROG ": cannot read %s\n", path);
        free(buf);
        return TSC_SIM_EIO;
    }
    *out = buf;
    *len = n;
    return 0;
}

/* Returns 0, or after a message the code of the step that failed: slurp's, the clients
 * parser's (TSC_DISPATCH_*), the CSV reader's, or TSC_SIM_EINVAL for robots out of range. */
static int load(const options_t *o, tsc_dispatch_clients_t *clients, tsc_sim_robot_t *robots,
                size_t *m)
{
    char err[TSC_CSV_ERR_MAX];
    size_t len = 0u;
    char *buf = NULL;
    int rc = slurp(o->clients, &buf, &len);
    if (rc != 0) {
        return rc;
    }
    rc = tsc_dispatch_clients_parse(buf, len, o->clients, clients, err, sizeof err);
    free(buf);
    if (rc != 0) {
        fprintf(stderr, PROG ": %s\n", err);
        return rc;
    }
    if ((rc = slurp(o->robots, &buf, &len)) != 0) {
        return rc;
    }
    tsc_csv_robots_t rb;
    rc = tsc_csv_parse_robots(buf, len, o->robots, &rb, err, sizeof err);
    free(buf);
    if (rc != TSC_CSV_OK) {
        fprintf(stderr, PROG ": %s\n", err);
        return rc;
    }
    rc = rb.n <= TSC_SIM_ROBOTS_MAX ? 0 : TSC_SIM_EINVAL;
    for (size_t i = 0; i < rb.n && rc == 0; i++) {
        if (rb.id[i] < TSC_NODE_ID_MIN || rb.id[i] > TSC_NODE_ID_MAX) {
            rc = TSC_SIM_EINVAL;
        }
        robots[i] = (tsc_sim_robot_t){.node_id = (uint8_t)rb.id[i], .x_m = rb.x_m[i], .y_m = rb.y_m[i],
                                      .theta_rad = rb.theta_rad[i], .speed_m_s = rb.speed_m_s[i],
                                      .radius_m = rb.radius_m != NULL ? rb.radius_m[i] : 0.0};
    }
    if (rc != 0) {
        fprintf(stderr, PROG ": %s: at most 127 robots, ids 1..127\n", o->robots);
    }
    *m = rb.n;
    tsc_csv_robots_free(&rb);
    return rc;
}

/* ---- output --------------------------------------------------------------------------- */

typedef struct {
    FILE *bus;
} tap_t;

static void tap(void *ctx, uint64_t t_us, const tsc_can_frame_t *f, bool from_host)
{
    (void)from_host;
    tap_t *t = ctx;
    char line[96];
    tsc_dispatch_log_candump(line, sizeof line, (double)t_us * 1e-6, "sim", f);
    fputs(line, t->bus);
}

static FILE *open_in(const char *dir, const char *name)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "w");
    if (f == NULL) {
        fprintf(stderr, PROG ": cannot write %s: %s\n", path, strerror(errno));
    }
    return f;
}

/* Closes f; 0, or TSC_SIM_EIO if a write to it or the close failed. */
static int close_ok(FILE *f)
{
    const int bad = ferror(f);
    return (fclose(f) != 0 || bad) ? TSC_SIM_EIO : 0;
}

/* The first failure of two steps. */
static int first_error(int rc, int rc2)
{
    return rc != 0 ? rc : rc2;
}

static int write_truth(const tsc_sim_t *s, const char *dir)
{
    FILE *t = open_in(dir, "truth.csv");
    FILE *h = open_in(dir, "H.csv");
    if (t == NULL || h == NULL) {
        if (t != NULL) fclose(t);
        if (h != NULL) fclose(h);
        return TSC_SIM_EIO;
    }
    fputs("t,id,x,y,theta,state\n", t);
    fputs("t,H_true_s\n", h);
    for (size_t k = 0; k < tsc_sim_samples(s); k++) {
        const tsc_sim_sample_t sm = tsc_sim_sample(s, k);
        fprintf(h, "%.3f,%.6f\n", sm.t_s, sm.H_s);
        for (size_t i = 0; i < tsc_sim_robots(s); i++) {
            const tsc_plant_pose_t p = tsc_sim_sample_pose(s, k, i);
            fprintf(t, "%.3f,%u,%.5f,%.5f,%.5f,%u\n", sm.t_s, tsc_sim_robot(s, i)->node_id, p.x_m,
                    p.y_m, p.theta_rad, tsc_sim_sample_state(s, k, i));
        }
    }
    const int t_rc = close_ok(t);
    return first_error(t_rc, close_ok(h));
}

static int write_logs(const tsc_sim_t *s, const options_t *o)
{
    FILE *traj = open_in(o->out, "trajectories.csv");
    FILE *sum = open_in(o->out, "summary.json");
    int rc = traj != NULL && sum != NULL ? 0 : TSC_SIM_EIO;
    if (traj != NULL) {
        tsc_dispatch_log_traj_header(traj);
        for (size_t k = 0; k < tsc_sim_rows(s); k++) {
            tsc_dispatch_log_traj_row(traj, tsc_sim_row(s, k));
        }
        rc = first_error(rc, close_ok(traj));
    }
    if (sum != NULL) {
        const tsc_sim_stats_t st = tsc_sim_stats(s);
        const tsc_dispatch_log_meta_t meta = {o->scenario, "sim", (double)NAN, (uint64_t)(st.end_s * 1e6 + 0.5),
                                         &st.closest, (long)st.contacts};
        rc = first_error(rc, tsc_dispatch_log_summary(sum, tsc_sim_dispatcher(s), &meta));
        rc = first_error(rc, close_ok(sum));
    }
    return first_error(rc, write_truth(s, o->out));
}

/* ---- progress ------------------------------------------------------------------------- */

/* A progress line on stderr, only when stderr is a terminal (pipes and logs stay clean):
 * simulated time against --max-time and the dispatcher's state, redrawn in place at most
 * every PROGRESS_PERIOD_S of wall time, erased at the end. */
#define PROGRESS_PERIOD_S 0.25

typedef struct {
    double start_s, last_s;
    bool drawn;
} progress_t;

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void progress(void *ctx, const tsc_sim_progress_t *p)
{
    progress_t *pr = ctx;
    const double now = wall_s();
    if (pr->drawn && now - pr->last_s < PROGRESS_PERIOD_S) {
        return;
    }
    pr->drawn = true;
    pr->last_s = now;
    fprintf(stderr, "\r" PROG ": %.1f of at most %.0f s simulated, %s%s, %u plans, H %.3f s, %.1f s\033[K",
            p->t_s, p->max_time_s, tsc_wire_host_state_name(p->host_state),
            p->deployed ? " (deployed, settling)" : "", p->jobs, p->H_s, now - pr->start_s);
    fflush(stderr);
}

static const char *base_name(const char *path)
{
    const char *slash = strrchr(path, '/');
    return slash != NULL ? slash + 1 : path;
}

int main(int argc, char **argv)
{
    options_t o;
    const int prc = parse(argc, argv, &o);
    if (prc != 0) {
        return prc == PARSE_HELP ? 0 : EXIT_USAGE;
    }
    static tsc_sim_robot_t robots[TSC_SIM_ROBOTS_MAX];
    tsc_dispatch_clients_t clients = {0};
    size_t m = 0u;
    if (load(&o, &clients, robots, &m) != 0) {
        tsc_dispatch_clients_free(&clients);
        return EXIT_USAGE;
    }
    o.scenario = o.scenario != NULL ? o.scenario : base_name(o.clients);
    if (o.key_file != NULL) {
        tsc_sec_keys_t keys;
        char kerr[512];
        if (tsc_keyfile_load(o.key_file, TSC_SEC_HOST, &keys, kerr, sizeof kerr) != TSC_KEYFILE_OK) {
            fprintf(stderr, PROG ": --key-file: %s\n", kerr);
            tsc_dispatch_clients_free(&clients);
            return EXIT_USAGE;
        }
        o.cfg.authenticate = true;
        memcpy(o.cfg.fleet_key, keys.fleet, sizeof o.cfg.fleet_key);
    }
    tap_t t = {NULL};
    if (o.out != NULL) {
        if (mkdir(o.out, 0777) != 0 && errno != EEXIST) {
            fprintf(stderr, PROG ": --out %s: %s\n", o.out, strerror(errno));
            tsc_dispatch_clients_free(&clients);
            return 1;
        }
        t.bus = open_in(o.out, "bus.log");
        o.cfg.tap = t.bus != NULL ? tap : NULL;
        o.cfg.tap_ctx = &t;
    }
    progress_t pr = {wall_s(), 0.0, false};
    if (isatty(STDERR_FILENO)) {
        o.cfg.progress = progress;
        o.cfg.progress_ctx = &pr;
    }
    char err[256];
    tsc_sim_t *s = tsc_sim_new(&o.cfg, &clients, robots, m, err, sizeof err);
    tsc_dispatch_clients_free(&clients);
    if (s == NULL) {
        fprintf(stderr, PROG ": %s\n", err);
        if (t.bus != NULL) fclose(t.bus);
        return EXIT_USAGE;
    }
    int rc = tsc_sim_run(s);
    if (pr.drawn) {
        fputs("\r\033[K", stderr);
        fflush(stderr);
    }
    if (rc < 0) {
        fprintf(stderr, PROG ": out of memory\n");
    }
    if (t.bus != NULL && close_ok(t.bus) != 0) {
        fprintf(stderr, PROG ": writing %s/bus.log failed\n", o.out);
        rc = 1;
    }
    if (o.out != NULL && write_logs(s, &o) != 0) {
        fprintf(stderr, PROG ": writing the logs in %s failed\n", o.out);
        rc = 1;
    }
    const tsc_sim_stats_t st = tsc_sim_stats(s);
    if (!o.quiet) {
        double px[TSC_SIM_ROBOTS_MAX], py[TSC_SIM_ROBOTS_MAX];
        const double H = tsc_sim_final(s, px, py, NULL, NULL);
        const tsc_dispatch_clients_t *c = &tsc_sim_dispatcher(s)->clients;
        printf("%s: %s mode, %zu robots, %zu clients: %s at %.2f s (first waypoint at %.2f s), "
               "H %.3f s (mean arrival %.3f s) at the true final poses; end %.2f s, %u plans, "
               "%llu + %llu frames (host + robots); closest approach %.3f m (robots %u and %u at "
               "%.2f s), %u contacts; %u robot pauses (%.1f s)\n",
               o.scenario, tsc_dispatch_mode_name(o.cfg.dispatch.mode), m, c->n,
               st.deployed ? "deployed" : "NOT deployed", st.deployed_s, st.first_wp_s, H,
               tsc_dispatch_mean_arrival_s(c, H), st.end_s, st.jobs,
               (unsigned long long)st.host_frames, (unsigned long long)st.robot_frames,
               st.closest.have ? st.closest.distance_m : (double)NAN, st.closest.a, st.closest.b,
               (double)st.closest.t_us * 1e-6, st.contacts, st.stalls, st.stalled_s);
    }
    tsc_sim_free(s);
    return rc == 0 ? 0 : 1;
}
