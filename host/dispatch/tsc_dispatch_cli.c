/* tsc-dispatch's command line (see tsc_dispatch_cli.h). */
#include "dispatch/tsc_dispatch_cli.h"
#include "port/linux/tsc_cli.h"

#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PROG "tsc-dispatch"

/* A printf format: the defaults come from tsc_dispatch_config_default (print_usage). */
static const char USAGE[] =
    "usage: " PROG " --can IFACE --clients CLIENTS.csv [options]\n"
    "  --can IFACE             SocketCAN interface (vcan0, can0)\n"
    "  --clients FILE          clients CSV, header x,y or x,y,w; a rewrite (mtime) re-plans\n"
    "  --robots N              robots to wait for, 1..127 (default %u); more are used if heard\n"
    "  --robots-file FILE      id,x,y,theta,speed: the speeds to configure (poses come from TSC_POSE)\n"
    "  --discover-timeout S    stop waiting for N robots after S s (default %g)\n"
    "  --mode direct|paper     direct: the optimum as one final waypoint; paper: one waypoint per\n"
    "                          optimizer iteration (default direct)\n"
    "  --method M              global | exact | paper (default: global in direct, paper in paper mode)\n"
    "  --restarts N --seed N --max-iter N   optimizer settings, as tsc-plan\n"
    "  --certify-seconds S     prove a lower bound on H for each plan within S s of wall time\n"
    "                          (default %g; 0: no certificates)\n"
    "  --threads N             planner threads, 1..64 (default 1: the planner runs in the\n"
    "                          background and leaves the other cores to robots beside it)\n"
    "  --tolerance M           deployed once the plan moves less than M metres (default %g)\n"
    "  --speedup S             simulated time runs S times faster than wall time (default 1; use the\n"
    "                          SIL robots' value). Every time below is simulated.\n"
    "  --profile kobuki|unicycle  base profile to configure (default: as each robot reports)\n"
    "  --omega-max W           unicycle turn-rate limit, rad/s (default %g)\n"
    "  --loop-hz N             robots' control loop rate (default %u)\n"
    "  --gains P,Q,K           fixed-time exponents and linear gain (default %g,%g,%g)\n"
    "  --eta E                 settling fraction of eq. 22 (default %g)\n"
    "  --arrival M             arrival radius, metres (default %g)\n"
    "  --separation-m M        keep M metres between robot centres (robots and plans); 0: no\n"
    "                          avoidance at all (the paper's behaviour); default: each pair's\n"
    "                          footprint radii (TSC_STATUS.Radius_m) plus the margin\n"
    "  --margin-m M            added to the footprints for the default separation (default %g)\n"
    "  --watchdog-ms MS        robots' host-heartbeat timeout (default %u)\n"
    "  --lost-timeout S        a robot silent this long is lost (default %g)\n"
    "  --rto-ms MIN[,MAX]      retransmission timeout and its cap (default %u,%u; MAX 16 x MIN)\n"
    "  --clear-estop           release robots found latched in ESTOP\n"
    "  --until-deployed        exit 0 once the fleet is deployed\n"
    "  --timeout S             exit 1 if not deployed within S s\n"
    "  --log DIR               write DIR/summary.json, trajectories.csv, bus.log\n"
    "  --scenario NAME         name in summary.json (default: the clients file's base name)\n"
    "  --progress S            plain progress line every S s when stdout is not a terminal\n"
    "                          (default 5; 0: none)\n"
    "  --quiet                 no progress output (events still go to stderr)\n"
    "  --key-file FILE         the fleet key (64 hex digits): frames are authenticated\n"
    "  --insecure              no key: send and accept unauthenticated frames (announced in the\n"
    "                          heartbeat); one of --key-file and --insecure is required\n"
    "stdin: 'add X Y [W]', 'remove INDEX', 'remove X Y' edit the clients and re-plan; 'gone N':\n"
    "robot N was taken off the floor (it leaves the plan; the robots stop avoiding it).\n"
    "SIGINT/SIGTERM: broadcast TSC_ESTOP STOP, exit 0 once every robot confirmed it (1 if not).\n"
    "Exit: 0 deployed (--until-deployed) or stopped; 1 failure; 2 bad usage or input; 3 no robot.\n";

static void print_usage(void)
{
    tsc_dispatch_config_t d;
    tsc_dispatch_config_default(&d);
    printf(USAGE, (unsigned)d.expected_robots, d.discover_timeout_ms / 1000.0, d.certify_s, d.tolerance_m,
           d.omega_max_rad_s, (unsigned)d.loop_rate_hz, d.p, d.q, d.k_1_s, d.eta, d.arrival_radius_m, d.margin_m,
           (unsigned)d.watchdog_ms, d.lost_timeout_ms / 1000.0, (unsigned)d.rto_min_ms, (unsigned)d.rto_max_ms);
}

static int usage_error(const char *fmt, const char *what)
{
    fprintf(stderr, PROG ": ");
    fprintf(stderr, fmt, what);
    fprintf(stderr, " (see --help)\n");
    return TSC_CLI_EVALUE;
}

static int parse_ms(const char *opt, const char *s, double lo_s, double hi_s, uint32_t *ms)
{
    double v = 0.0;
    if (tsc_cli_option_number(PROG, opt, s, lo_s, hi_s, NULL, &v) != 0) {
        return TSC_CLI_EVALUE;
    }
    *ms = (uint32_t)lround(v * 1000.0);
    return 0;
}

static int parse_gains(const char *s, tsc_dispatch_config_t *c)
{
    char extra;
    if (sscanf(s, "%lf,%lf,%lf%c", &c->p, &c->q, &c->k_1_s, &extra) != 3) {
        fprintf(stderr, PROG ": --gains: '%s' is not P,Q,K\n", s);
        return TSC_CLI_EVALUE;
    }
    return 0;
}

static int parse_rto(const char *s, tsc_dispatch_config_t *c)
{
    unsigned lo = 0, hi = 0;
    char extra;
    int n = sscanf(s, "%u,%u%c", &lo, &hi, &extra);
    if (n == 1) {
        hi = 16u * lo;
    }
    if ((n != 1 && n != 2) || lo == 0u || hi < lo || hi > 600000u) {
        fprintf(stderr, PROG ": --rto-ms: '%s' is not MIN[,MAX] with 0 < MIN <= MAX\n", s);
        return TSC_CLI_EVALUE;
    }
    c->rto_min_ms = lo;
    c->rto_max_ms = hi;
    return 0;
}

enum {
    O_CAN = 1, O_CLIENTS, O_ROBOTS, O_ROBOTS_FILE, O_DISCOVER, O_MODE, O_METHOD, O_RESTARTS, O_SEED,
    O_MAX_ITER, O_TOL, O_SPEEDUP, O_PROFILE, O_OMEGA, O_LOOP, O_GAINS, O_ETA, O_ARRIVAL, O_WATCHDOG,
    O_LOST, O_RTO, O_CLEAR, O_UNTIL, O_TIMEOUT, O_LOG, O_SCENARIO, O_PROGRESS, O_QUIET, O_SEPARATION, O_MARGIN,
    O_CERTIFY, O_THREADS, O_HELP, O_KEY_FILE, O_INSECURE
};

static int parse_option(int c, const char *v, tsc_dispatch_opts_t *o)
{
    tsc_dispatch_config_t *cfg = &o->cfg;
    uint32_t u = 0;
    switch (c) {
    case O_CAN: o->can = v; return 0;
    case O_CLIENTS: o->clients = v; return 0;
    case O_ROBOTS_FILE: o->robots_file = v; return 0;
    case O_LOG: o->log_dir = v; return 0;
    case O_SCENARIO: o->scenario = v; return 0;
    case O_ROBOTS:
        if (tsc_cli_option_u32(PROG, "--robots", v, 0, 127, &u) != 0) return TSC_CLI_EVALUE;
        if (u == 0u) {
            fprintf(stderr, PROG ": --robots 0: nothing to deploy; at least one robot is needed (1..127)\n");
            return TSC_CLI_EVALUE;
        }
        cfg->expected_robots = u;
        return 0;
    case O_DISCOVER: return parse_ms("--discover-timeout", v, 0.001, 3600.0, &cfg->discover_timeout_ms);
    case O_MODE:
        if (tsc_dispatch_mode_parse(v, &cfg->mode) != 0) return usage_error("--mode: '%s' is not direct or paper", v);
        return 0;
    case O_METHOD:
        o->method_given = true;
        if (tsc_opt_method_parse(v, &cfg->opt.method) != 0) {
            return usage_error("--method: '%s' is not global, exact or paper", v);
        }
        return 0;
    case O_RESTARTS: return tsc_cli_option_u32(PROG, "--restarts", v, 1, 100000, &cfg->opt.restarts);
    case O_SEED:
        if (tsc_cli_option_u32(PROG, "--seed", v, 0, 4294967295u, &u) != 0) return TSC_CLI_EVALUE;
        cfg->opt.seed = u;
        return 0;
    case O_MAX_ITER: return tsc_cli_option_u32(PROG, "--max-iter", v, 1, 100000, &cfg->opt.max_iter);
    case O_CERTIFY: return tsc_cli_option_number(PROG, "--certify-seconds", v, 0.0, 3600.0, NULL, &cfg->certify_s);
    case O_THREADS: return tsc_cli_option_u32(PROG, "--threads", v, 1, 64, &cfg->opt.threads);
    case O_TOL: return tsc_cli_option_number(PROG, "--tolerance", v, 1e-6, 100.0, NULL, &cfg->tolerance_m);
    case O_SPEEDUP: return tsc_cli_option_number(PROG, "--speedup", v, 0.01, 1000.0, NULL, &o->speedup);
    case O_PROFILE:
        if (strcmp(v, "kobuki") == 0) {
            cfg->profile = TSC_WIRE_PROFILE_KOBUKI;
        } else if (strcmp(v, "unicycle") == 0) {
            cfg->profile = TSC_WIRE_PROFILE_UNICYCLE;
        } else {
            return usage_error("--profile: '%s' is not kobuki or unicycle", v);
        }
        return 0;
    case O_OMEGA: return tsc_cli_option_number(PROG, "--omega-max", v, 0.001, 20.0, NULL, &cfg->omega_max_rad_s);
    case O_LOOP:
        if (tsc_cli_option_u32(PROG, "--loop-hz", v, 10, 1000, &u) != 0) return TSC_CLI_EVALUE;
        cfg->loop_rate_hz = (uint16_t)u;
        return 0;
    case O_GAINS: return parse_gains(v, cfg);
    case O_ETA: return tsc_cli_option_number(PROG, "--eta", v, 1e-6, 0.999999, NULL, &cfg->eta);
    case O_ARRIVAL: return tsc_cli_option_number(PROG, "--arrival", v, 0.001, 1.0, NULL, &cfg->arrival_radius_m);
    case O_SEPARATION: return tsc_cli_option_number(PROG, "--separation-m", v, 0.0, 10.0, NULL, &cfg->separation_m);
    case O_MARGIN: return tsc_cli_option_number(PROG, "--margin-m", v, 0.0, 1.0, NULL, &cfg->margin_m);
    case O_WATCHDOG:
        if (tsc_cli_option_u32(PROG, "--watchdog-ms", v, 50, 60000, &u) != 0) return TSC_CLI_EVALUE;
        cfg->watchdog_ms = (uint16_t)u;
        return 0;
    case O_LOST: return parse_ms("--lost-timeout", v, 0.2, 3600.0, &cfg->lost_timeout_ms);
    case O_RTO: return parse_rto(v, cfg);
    case O_CLEAR: cfg->clear_estop = true; return 0;
    case O_UNTIL: o->until_deployed = true; return 0;
    case O_TIMEOUT: return tsc_cli_option_number(PROG, "--timeout", v, 0.001, 1e7, NULL, &o->timeout_s);
    case O_PROGRESS: return tsc_cli_option_number(PROG, "--progress", v, 0.0, 1e6, NULL, &o->progress_s);
    case O_QUIET: o->quiet = true; return 0;
    case O_KEY_FILE: o->key_file = v; return 0;
    case O_INSECURE: o->insecure = true; return 0;
    default:
        return TSC_CLI_EVALUE;
    }
}

int tsc_dispatch_parse(int argc, char **argv, tsc_dispatch_opts_t *o)
{
    static const struct option longs[] = {
        {"can", required_argument, NULL, O_CAN},           {"clients", required_argument, NULL, O_CLIENTS},
        {"robots", required_argument, NULL, O_ROBOTS},     {"robots-file", required_argument, NULL, O_ROBOTS_FILE},
        {"discover-timeout", required_argument, NULL, O_DISCOVER}, {"mode", required_argument, NULL, O_MODE},
        {"method", required_argument, NULL, O_METHOD},     {"restarts", required_argument, NULL, O_RESTARTS},
        {"seed", required_argument, NULL, O_SEED},         {"max-iter", required_argument, NULL, O_MAX_ITER},
        {"tolerance", required_argument, NULL, O_TOL},     {"speedup", required_argument, NULL, O_SPEEDUP},
        {"profile", required_argument, NULL, O_PROFILE},   {"omega-max", required_argument, NULL, O_OMEGA},
        {"loop-hz", required_argument, NULL, O_LOOP},      {"gains", required_argument, NULL, O_GAINS},
        {"eta", required_argument, NULL, O_ETA},           {"arrival", required_argument, NULL, O_ARRIVAL},
        {"separation-m", required_argument, NULL, O_SEPARATION}, {"margin-m", required_argument, NULL, O_MARGIN},
        {"watchdog-ms", required_argument, NULL, O_WATCHDOG}, {"lost-timeout", required_argument, NULL, O_LOST},
        {"rto-ms", required_argument, NULL, O_RTO},        {"clear-estop", no_argument, NULL, O_CLEAR},
        {"until-deployed", no_argument, NULL, O_UNTIL},    {"timeout", required_argument, NULL, O_TIMEOUT},
        {"log", required_argument, NULL, O_LOG},           {"scenario", required_argument, NULL, O_SCENARIO},
        {"progress", required_argument, NULL, O_PROGRESS}, {"quiet", no_argument, NULL, O_QUIET},
        {"certify-seconds", required_argument, NULL, O_CERTIFY},
        {"threads", required_argument, NULL, O_THREADS},
        {"key-file", required_argument, NULL, O_KEY_FILE}, {"insecure", no_argument, NULL, O_INSECURE},
        {"help", no_argument, NULL, O_HELP},               {NULL, 0, NULL, 0}};
    memset(o, 0, sizeof *o);
    o->speedup = 1.0;
    o->progress_s = 5.0;
    tsc_dispatch_config_default(&o->cfg);
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, "h", longs, NULL)) != -1) {
        const char *name = optind > 0 && optind <= argc ? argv[optind - 1] : "?";
        if (c == O_HELP || c == 'h') {
            print_usage();
            return TSC_DISPATCH_HELP;
        }
        if (c == '?' || c == ':') {
            return usage_error(optopt != 0 ? "option '%s' needs a value" : "unknown option '%s'", name);
        }
        if (parse_option(c, optarg, o) != 0) {
            return TSC_CLI_EVALUE;
        }
    }
    if (optind < argc) {
        return usage_error("unexpected argument '%s'", argv[optind]);
    }
    if (o->can == NULL || o->clients == NULL) {
        return usage_error("%s", "--can IFACE and --clients FILE are required");
    }
    if ((o->key_file == NULL) == !o->insecure) {
        return usage_error("%s", o->insecure ? "--key-file and --insecure exclude each other"
                                             : "no fleet key: give --key-file FILE, or --insecure to run "
                                               "without authentication");
    }
    o->cfg.authenticated = o->key_file != NULL;
    if (!o->method_given && o->cfg.mode == TSC_DISPATCH_MODE_PAPER) {
        o->cfg.opt.method = TSC_OPT_PAPER;
    }
    const char *why = tsc_dispatch_config_check(&o->cfg);
    if (why != NULL) {
        return usage_error("%s", why);
    }
    return 0;
}
