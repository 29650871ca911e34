/* tsc-robot-sil: one robot per process on SocketCAN. Firmware core + robot loop + Linux port,
 * with the base either simulated (the plant, over an in-process pipe or a pty) or a real
 * Kobuki on a serial device. Run with --help for the options. */
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "port/linux/tsc_can_linux.h"
#include "port/linux/tsc_cli.h"
#include "port/linux/tsc_serial.h"
#include "core/tsc_safety.h"
#include "robot/tsc_robot.h"
#include "sil/tsc_plant.h"
#include "tsc_keyfile.h"
#include "tsc_proto.h"

#define PROG "tsc-robot-sil"

typedef enum { BASE_PIPE, BASE_PTY, BASE_SERIAL } base_mode_t;

typedef struct {
    const char *can;
    unsigned node_id;
    double x, y, theta;
    double speed;
    tsc_profile_t profile;
    double omega_max;
    unsigned loop_hz;
    double speedup;
    const char *traj_path;
    double traj_period_s;
    base_mode_t base;
    const char *serial_path;
    double duration_s;
    unsigned seed;
    double noise;
    double slip;
    double gyro_noise;
    double radius_m;
    int quiet;
    const char *key_file;
    int insecure;
} options_t;

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static void usage(FILE *out)
{
    fprintf(out,
            "usage: " PROG " --can IFACE --node N [options]\n"
            "  --can IFACE          SocketCAN interface (e.g. vcan0, can0)\n"
            "  --node N             node id, 1..127 (must be unique on the bus)\n"
            "  --pose X,Y,THETA     start pose in m, m, rad (default 0,0,0)\n"
            "  --speed V            cruise speed in m/s (default 0.2)\n"
            "  --radius-m R         footprint radius in m, 0.05..2.5, that the peers and the\n"
            "                       dispatcher keep clear of (TSC_STATUS.Radius_m; default 0.177,\n"
            "                       a Kobuki)\n"
            "  --profile P          kobuki | unicycle (default kobuki; unicycle: simulated bases only)\n"
            "  --omega-max W        unicycle turn-rate limit in rad/s (default pi)\n"
            "  --loop-hz N          control loop rate, 10..1000 (default 100); a Kobuki gets at most\n"
            "                       50 base commands a second whatever the loop rate\n"
            "  --speedup S          simulated time runs S times faster than wall time (default 1;\n"
            "                       every timeout is in simulated time)\n"
            "  --traj FILE          write t,x,y,theta,state,alpha,rho,omega,wall_s (true pose;\n"
            "                       wall_s: the monotonic clock, shared by every robot) to FILE\n"
            "  --traj-period S      trajectory sample period in s (default 0.05)\n"
            "  --base MODE          pipe (default: plant in process) | pty (plant behind a pty,\n"
            "                       through the serial driver) | a device path such as\n"
            "                       /dev/ttyUSB0 (a real Kobuki, 115200 8N1, speedup 1)\n"
            "  --duration S         stop after S seconds of simulated time (default: run until\n"
            "                       SIGINT or SIGTERM)\n"
            "  --seed N --noise F --slip F --gyro-noise RAD   plant disturbances (default none)\n"
            "  --key-file FILE      the fleet key (64 hex digits): commands are authenticated\n"
            "  --insecure           run without a key: obey unauthenticated commands (announced\n"
            "                       on the bus); one of --key-file and --insecure is required\n"
            "  --quiet              no start-up line on stderr\n");
}

/* Prints "tsc-robot-sil: <fmt with what>"; returns TSC_CLI_EVALUE. */
static int fail(const char *fmt, const char *what)
{
    fprintf(stderr, PROG ": ");
    fprintf(stderr, fmt, what);
    fprintf(stderr, "\n");
    return TSC_CLI_EVALUE;
}

static int parse_uint(const char *opt, const char *text, unsigned lo, unsigned hi, unsigned *out)
{
    char *end = NULL;
    errno = 0;
    unsigned long v = strtoul(text, &end, 10);
    if (errno != 0 || end == text || *end != '\0' || text[0] == '-' || v < lo || v > hi) {
        fprintf(stderr, PROG ": %s: '%s' is not an integer in %u..%u\n", opt, text, lo, hi);
        return TSC_CLI_EVALUE;
    }
    *out = (unsigned)v;
    return 0;
}

static int parse_pose(const char *text, options_t *o)
{
    char extra;
    if (sscanf(text, "%lf,%lf,%lf%c", &o->x, &o->y, &o->theta, &extra) != 3 || !isfinite(o->x) ||
        !isfinite(o->y) || !isfinite(o->theta) || fabs(o->x) > 500.0 || fabs(o->y) > 500.0) {
        fprintf(stderr, PROG ": --pose: '%s' is not X,Y,THETA (metres within +-500, radians)\n", text);
        return TSC_CLI_EVALUE;
    }
    return 0;
}

static int parse_options(int argc, char **argv, options_t *o)
{
    static const struct option longs[] = {
        {"can", required_argument, NULL, 'c'},       {"node", required_argument, NULL, 'n'},
        {"pose", required_argument, NULL, 'p'},      {"speed", required_argument, NULL, 'v'},
        {"profile", required_argument, NULL, 'P'},   {"omega-max", required_argument, NULL, 'w'},
        {"loop-hz", required_argument, NULL, 'l'},   {"speedup", required_argument, NULL, 's'},
        {"traj", required_argument, NULL, 't'},      {"traj-period", required_argument, NULL, 'T'},
        {"base", required_argument, NULL, 'b'},      {"duration", required_argument, NULL, 'd'},
        {"seed", required_argument, NULL, 'S'},      {"noise", required_argument, NULL, 'N'},
        {"slip", required_argument, NULL, 'L'},      {"gyro-noise", required_argument, NULL, 'G'},
        {"quiet", no_argument, NULL, 'q'},           {"help", no_argument, NULL, 'h'},
        {"key-file", required_argument, NULL, 'K'},  {"insecure", no_argument, NULL, 'I'},
        {"radius-m", required_argument, NULL, 'r'},
        {NULL, 0, NULL, 0}};
    memset(o, 0, sizeof *o);
    o->speed = 0.2;
    o->radius_m = (double)TSC_SAFETY_DEFAULT_RADIUS_M;
    o->profile = TSC_PROFILE_KOBUKI;
    o->omega_max = 3.14159265358979;
    o->loop_hz = 100u;
    o->speedup = 1.0;
    o->traj_period_s = 0.05;
    o->base = BASE_PIPE;
    int c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "", longs, NULL)) != -1) {
        const char *name = optind > 0 && optind <= argc ? argv[optind - 1] : "?";
        switch (c) {
        case 'c': o->can = optarg; break;
        case 'n':
            if (parse_uint("--node", optarg, 1u, 127u, &o->node_id)) return TSC_CLI_EVALUE;
            break;
        case 'p': if (parse_pose(optarg, o)) return TSC_CLI_EVALUE; break;
        case 'v': if (tsc_cli_option_number(PROG, "--speed", optarg, 0.001, 2.0, NULL, &o->speed)) return TSC_CLI_EVALUE; break;
        case 'r':
            if (tsc_cli_option_number(PROG, "--radius-m", optarg, (double)TSC_SAFETY_RADIUS_MIN_M,
                                      (double)TSC_SAFETY_RADIUS_MAX_M, NULL, &o->radius_m)) {
                return TSC_CLI_EVALUE;
            }
            break;
        case 'P':
            if (strcmp(optarg, "kobuki") == 0) {
                o->profile = TSC_PROFILE_KOBUKI;
            } else if (strcmp(optarg, "unicycle") == 0) {
                o->profile = TSC_PROFILE_UNICYCLE;
            } else {
                return fail("--profile: '%s' is not kobuki or unicycle", optarg);
            }
            break;
        case 'w': if (tsc_cli_option_number(PROG, "--omega-max", optarg, 0.001, 20.0, NULL, &o->omega_max)) return TSC_CLI_EVALUE; break;
        case 'l':
            if (parse_uint("--loop-hz", optarg, 10u, 1000u, &o->loop_hz)) return TSC_CLI_EVALUE;
            break;
        case 's': if (tsc_cli_option_number(PROG, "--speedup", optarg, 0.01, 1000.0, NULL, &o->speedup)) return TSC_CLI_EVALUE; break;
        case 't': o->traj_path = optarg; break;
        case 'T': if (tsc_cli_option_number(PROG, "--traj-period", optarg, 0.001, 60.0, NULL, &o->traj_period_s)) return TSC_CLI_EVALUE; break;
        case 'b':
            if (strcmp(optarg, "pipe") == 0) {
                o->base = BASE_PIPE;
            } else if (strcmp(optarg, "pty") == 0) {
                o->base = BASE_PTY;
            } else {
                o->base = BASE_SERIAL;
                o->serial_path = optarg;
            }
            break;
        case 'd': if (tsc_cli_option_number(PROG, "--duration", optarg, 0.0, 1e7, NULL, &o->duration_s)) return TSC_CLI_EVALUE; break;
        case 'S':
            if (parse_uint("--seed", optarg, 0u, 4294967295u, &o->seed)) return TSC_CLI_EVALUE;
            break;
        case 'N': if (tsc_cli_option_number(PROG, "--noise", optarg, 0.0, 0.5, NULL, &o->noise)) return TSC_CLI_EVALUE; break;
        case 'L': if (tsc_cli_option_number(PROG, "--slip", optarg, 0.0, 0.5, NULL, &o->slip)) return TSC_CLI_EVALUE; break;
        case 'G': if (tsc_cli_option_number(PROG, "--gyro-noise", optarg, 0.0, 1.0, NULL, &o->gyro_noise)) return TSC_CLI_EVALUE; break;
        case 'q': o->quiet = 1; break;
        case 'K': o->key_file = optarg; break;
        case 'I': o->insecure = 1; break;
        case 'h': usage(stdout); exit(0);
        default:
            if (optopt != 0) {
                return fail("option '%s' needs a value (see --help)", name);
            }
            return fail("unknown option '%s' (see --help)", name);
        }
    }
    if (optind < argc) {
        return fail("unexpected argument '%s' (see --help)", argv[optind]);
    }
    if (o->can == NULL) {
        return fail("%s", "--can IFACE is required (see --help)");
    }
    if (o->node_id == 0u) {
        return fail("%s", "--node N is required (see --help)");
    }
    if (o->key_file == NULL && !o->insecure) {
        return fail("%s", "no fleet key: give --key-file FILE, or --insecure to obey unauthenticated commands");
    }
    if (o->key_file != NULL && o->insecure) {
        return fail("%s", "--key-file and --insecure exclude each other");
    }
    if (o->base == BASE_SERIAL && o->speedup != 1.0) {
        return fail("--speedup must be 1 with a real base on %s", o->serial_path);
    }
    if (o->base == BASE_SERIAL && o->profile == TSC_PROFILE_UNICYCLE) {
        return fail("--profile unicycle is the ideal simulated base (2 m/s, any turn rate): a real Kobuki on %s "
                    "does about 0.7 m/s and pi rad/s; use --profile kobuki", o->serial_path);
    }
    return 0;
}

/* ---- base links ------------------------------------------------------------------------ */

/* In-process pipe: the robot's writes go straight into the plant, its reads come out of it. */
static int pipe_read(void *ctx, uint8_t *buf, size_t cap)
{
    return (int)tsc_plant_tx(ctx, buf, cap);
}

static int pipe_write(void *ctx, const uint8_t *buf, size_t n)
{
    tsc_plant_rx(ctx, buf, n);
    return (int)n;
}

/* A tty: its fd and the driver's error counts when it was opened (they count since boot). */
typedef struct {
    int fd;
    tsc_serial_counts_t at_open;
} serial_link_t;

static int serial_read(void *ctx, uint8_t *buf, size_t cap)
{
    return tsc_serial_read(((const serial_link_t *)ctx)->fd, buf, cap);
}

static int serial_write(void *ctx, const uint8_t *buf, size_t n)
{
    return tsc_serial_write(((const serial_link_t *)ctx)->fd, buf, n);
}

/* The tty's overruns and line errors since it was opened (0 where it keeps none: a pty). */
static void serial_health(void *ctx, tsc_health_t *h)
{
    const serial_link_t *link = ctx;
    tsc_serial_counts_t now;
    if (tsc_serial_counts(link->fd, &now) == 0) {
        h->base_rx_overruns = now.overruns - link->at_open.overruns;
        h->base_rx_errors = now.errors - link->at_open.errors;
    }
}

/* The base's identity as the robot loop learnt it, once, when it changes. */
static void report_base(const tsc_robot_t *r, uint8_t *reported)
{
    const tsc_robot_base_id_t *id = &r->base_id;
    if (id->info == *reported) {
        return;
    }
    *reported = id->info;
    if (id->info == TSC_WIRE_BASE_INFO_IDENTIFIED) {
        uint32_t hw = id->hardware_version, fw = id->firmware_version;
        fprintf(stderr, PROG ": base: hardware %u.%u.%u, firmware %u.%u.%u, unique id %08X-%08X-%08X",
                TSC_KOBUKI_VERSION_MAJOR(hw), TSC_KOBUKI_VERSION_MINOR(hw), TSC_KOBUKI_VERSION_PATCH(hw),
                TSC_KOBUKI_VERSION_MAJOR(fw), TSC_KOBUKI_VERSION_MINOR(fw), TSC_KOBUKI_VERSION_PATCH(fw),
                (unsigned)id->unique_id[0], (unsigned)id->unique_id[1], (unsigned)id->unique_id[2]);
        if (id->have_controller) {
            fprintf(stderr, ", wheel controller %s P %.3f I %.3f D %.3f", id->controller.type == 0u ? "factory" : "user",
                    (double)id->controller.p_gain / 1000.0, (double)id->controller.i_gain / 1000.0,
                    (double)id->controller.d_gain / 1000.0);
        }
        fprintf(stderr, "\n");
        if (TSC_KOBUKI_VERSION_MAJOR(fw) != 1u) { /* kobuki_core refuses any firmware major but 1 */
            fprintf(stderr, PROG ": base: firmware major %u is not the protocol this driver speaks (1.x)\n",
                    TSC_KOBUKI_VERSION_MAJOR(fw));
        }
    } else if (id->info == TSC_WIRE_BASE_INFO_SILENT) {
        fprintf(stderr, PROG ": base: no answer to the version request within %.0f s (%s); running on, asking "
                        "again every %.0f s\n", TSC_ROBOT_IDENTIFY_TIMEOUT_US * 1e-6,
                r->parser.stats.packets_ok == 0u ? "no feedback at all: is the base on and the cable in?"
                                                 : "it streams feedback but does not answer",
                TSC_ROBOT_IDENTIFY_RETRY_US * 1e-6);
    }
}

/* pty mode: shuttle bytes between the plant and the pty master. */
static void pump_pty(tsc_plant_t *plant, int master_fd)
{
    uint8_t buf[512];
    ssize_t n;
    while ((n = read(master_fd, buf, sizeof buf)) > 0) {
        tsc_plant_rx(plant, buf, (size_t)n);
    }
    size_t k;
    while ((k = tsc_plant_tx(plant, buf, sizeof buf)) > 0) {
        if (write(master_fd, buf, k) != (ssize_t)k) {
            break; /* the pty is full: the robot reads too slowly, like a real UART overrun */
        }
    }
}

/* ---- start-up checks ------------------------------------------------------------------- */

/* Listens for two heartbeat periods of simulated time: another robot announcing this node id
 * (a well-formed TSC_ROBOT_HEARTBEAT from it) means the id is taken. */
static bool node_id_busy(tsc_can_linux_t *can, unsigned node_id, double speedup)
{
    double wait_s = 2.0 * TSC_ROBOT_HEARTBEAT_PERIOD_MS / 1000.0 / speedup;
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (;;) {
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        double left = wait_s - ((double)(now.tv_sec - t0.tv_sec) + (double)(now.tv_nsec - t0.tv_nsec) * 1e-9);
        if (left <= 0.0 || stop_requested) {
            return false;
        }
        if (tsc_can_linux_wait(can, (int)(left * 1000.0) + 1) <= 0) {
            continue;
        }
        tsc_can_frame_t f;
        while (tsc_can_linux_recv(can, &f) == 1) {
            tsc_robot_heartbeat_msg_t hb;
            uint8_t from = 0u;
            /* Only a well-formed heartbeat is another robot: junk on the id is not. */
            if (tsc_robot_heartbeat_unpack(&f, &hb, &from, NULL) == TSC_CODEC_OK && from == node_id) {
                return true;
            }
        }
    }
}

/* ---- main loop ------------------------------------------------------------------------- */

static double mono_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static void sleep_until(double t_s)
{
    struct timespec ts;
    ts.tv_sec = (time_t)t_s;
    ts.tv_nsec = (long)((t_s - (double)ts.tv_sec) * 1e9);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR && !stop_requested) {
    }
}

/* wall_s: simulated time pauses when the process runs late, and each robot's t starts at its
 * own start, so t cannot align several robots' files; the monotonic clock can. */
static void write_traj(FILE *f, double t, const tsc_plant_t *plant, const tsc_node_view_t *v)
{
    tsc_plant_pose_t p = tsc_plant_pose(plant);
    fprintf(f, "%.3f,%.4f,%.4f,%.4f,%s,%.4f,%.4f,%.4f,%.6f\n", t, p.x_m, p.y_m, p.theta_rad,
            tsc_wire_state_name((unsigned)v->state), (double)v->alpha_rad, (double)v->rho_m,
            (double)v->omega_rad_s, mono_s());
}

static void node_config(const options_t *o, tsc_node_config_t *cfg)
{
    tsc_node_config_default(cfg, (uint8_t)o->node_id);
    cfg->start_pose.x_m = (float)o->x;
    cfg->start_pose.y_m = (float)o->y;
    cfg->start_pose.theta_rad = (float)o->theta;
    cfg->reg.speed_m_s = (float)o->speed;
    cfg->reg.profile = o->profile;
    cfg->reg.omega_max_rad_s = (float)o->omega_max;
    cfg->loop_rate_hz = (uint16_t)o->loop_hz;
    cfg->radius_m = (float)o->radius_m;
}

static int plant_setup(const options_t *o, tsc_plant_t *plant)
{
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, o->profile);
    pc.x_m = o->x;
    pc.y_m = o->y;
    pc.theta_rad = o->theta;
    if (o->profile == TSC_PROFILE_UNICYCLE) {
        pc.omega_max_rad_s = o->omega_max;
    }
    pc.seed = o->seed;
    pc.unique_id[2] = o->node_id; /* each simulated base its own id */
    pc.wheel_noise_frac = o->noise;
    pc.slip_max = o->slip;
    pc.gyro_noise_rad = o->gyro_noise;
    const char *why = NULL;
    if (tsc_plant_config_check(&pc, &why) != TSC_PLANT_OK || tsc_plant_init(plant, &pc) != TSC_PLANT_OK) {
        fprintf(stderr, PROG ": plant: %s\n", why != NULL ? why : "refused");
        return TSC_PLANT_EINVAL;
    }
    return 0;
}

int main(int argc, char **argv)
{
    options_t o;
    if (parse_options(argc, argv, &o) != 0) {
        return 2;
    }
    static tsc_robot_t robot;
    tsc_node_config_t cfg;
    node_config(&o, &cfg);
    static tsc_sec_keys_t keys;
    char kerr[512];
    if (o.key_file != NULL) {
        if (tsc_keyfile_load(o.key_file, (uint8_t)o.node_id, &keys, kerr, sizeof kerr) != TSC_KEYFILE_OK ||
            tsc_keyfile_random(cfg.sec_seed, sizeof cfg.sec_seed, kerr, sizeof kerr) != TSC_KEYFILE_OK) {
            fprintf(stderr, PROG ": --key-file: %s\n", kerr);
            return 2;
        }
        cfg.keys = &keys;
    }
    int rc = tsc_robot_init(&robot, &cfg);
    if (rc != TSC_NODE_OK) {
        fprintf(stderr, PROG ": configuration refused: %s (check --speed, --profile, --omega-max, --loop-hz)\n",
                tsc_wire_result_name(tsc_node_wire_result(rc)));
        return 2;
    }

    static tsc_plant_t plant;
    bool simulated = o.base != BASE_SERIAL;
    if (simulated && plant_setup(&o, &plant) != 0) {
        return 2;
    }
    char err[256];
    static serial_link_t serial = {-1, {0u, 0u}};
    tsc_serial_pty_t pty;
    int pty_master = -1;
    tsc_port_t port = {.can_recv = tsc_can_linux_recv, .can_send = tsc_can_linux_send,
                       .can_health = tsc_can_linux_health};
    if (o.base == BASE_PIPE) {
        port.base_ctx = &plant;
        port.base_read = pipe_read;
        port.base_write = pipe_write;
    } else {
        const char *path = o.serial_path;
        if (o.base == BASE_PTY) {
            if (tsc_serial_pty_open(&pty, err, sizeof err) != 0) {
                fprintf(stderr, PROG ": %s\n", err);
                return 1;
            }
            pty_master = pty.master_fd;
            path = pty.slave_path;
        }
        serial.fd = tsc_serial_open(path, err, sizeof err);
        if (serial.fd < 0) {
            fprintf(stderr, PROG ": %s\n", err);
            return 1;
        }
        (void)tsc_serial_counts(serial.fd, &serial.at_open);
        port.base_ctx = &serial;
        port.base_read = serial_read;
        port.base_write = serial_write;
        port.base_health = serial_health;
    }
    if (o.base == BASE_SERIAL) { /* a real Kobuki: rate, limiter, whatever the profile */
        tsc_robot_base_config_t bc;
        tsc_robot_base_config_default(&bc);
        bc.real_base = true;
        (void)tsc_robot_set_base(&robot, &bc);
    }

    tsc_can_linux_t can;
    if (tsc_can_linux_open(&can, o.can, (uint8_t)o.node_id, TSC_CAN_LINUX_ROBOT, err, sizeof err) != 0) {
        fprintf(stderr, PROG ": %s\n", err);
        return 1;
    }
    port.can_ctx = &can;

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    if (node_id_busy(&can, o.node_id, o.speedup)) {
        fprintf(stderr, PROG ": node id %u is busy on %s: another robot announces it\n", o.node_id, o.can);
        return 1;
    }
    FILE *traj = NULL;
    if (o.traj_path != NULL) {
        traj = fopen(o.traj_path, "w");
        if (traj == NULL) {
            fprintf(stderr, PROG ": --traj %s: %s\n", o.traj_path, strerror(errno));
            return 1;
        }
        fprintf(traj, "t,x,y,theta,state,alpha,rho,omega,wall_s\n");
    }
    if (!o.quiet) {
        fprintf(stderr, PROG ": node %u on %s, %s at %.3f m/s, %u Hz, speed-up %g, base %s, %s\n", o.node_id, o.can,
                o.profile == TSC_PROFILE_KOBUKI ? "kobuki" : "unicycle", o.speed, o.loop_hz, o.speedup,
                o.base == BASE_PIPE ? "pipe" : (o.base == BASE_PTY ? "pty" : o.serial_path),
                o.insecure ? "INSECURE (no key: unauthenticated commands are obeyed)" : "authenticated");
    }

    double wall0 = mono_s();
    uint64_t sim_us = 0u;
    double next_traj_s = 0.0;
    uint8_t base_reported = TSC_WIRE_BASE_INFO_ASKING;
    while (!stop_requested && (o.duration_s <= 0.0 || (double)sim_us * 1e-6 < o.duration_s)) {
        uint32_t period_us = tsc_node_loop_period_us(&robot.node);
        tsc_robot_step(&robot, &port, sim_us);
        if (!o.quiet) {
            report_base(&robot, &base_reported);
        }
        if (pty_master >= 0) {
            pump_pty(&plant, pty_master);
        }
        double t_s = (double)sim_us * 1e-6;
        if (traj != NULL && simulated && t_s >= next_traj_s) {
            tsc_node_view_t v = tsc_node_view(&robot.node);
            write_traj(traj, t_s, &plant, &v);
            next_traj_s += o.traj_period_s;
        }
        if (simulated) {
            tsc_plant_step(&plant, (double)period_us * 1e-6);
        }
        sim_us += period_us;
        double deadline = wall0 + (double)sim_us * 1e-6 / o.speedup;
        double late = mono_s() - deadline;
        if (late > (double)period_us * 1e-6 / o.speedup) {
            /* Late by more than a tick (the host did not schedule us): simulated time pauses
             * rather than racing to catch up, so no simulated timeout trips because of the
             * host computer; the plant and the node stay consistent with each other. */
            robot.loop_overruns++;
            wall0 += late;
            deadline += late;
        }
        sleep_until(deadline);
    }

    /* Leave the base stopped. */
    uint8_t pkt[TSC_KOBUKI_BASE_CONTROL_PACKET_LEN];
    tsc_kobuki_base_control_t zero = tsc_kobuki_base_control_from_twist(0.0f, 0.0f);
    int len = tsc_kobuki_encode_base_control(&zero, pkt, sizeof pkt);
    if (len > 0) {
        (void)port.base_write(port.base_ctx, pkt, (size_t)len);
    }
    if (traj != NULL) {
        fclose(traj);
    }
    if (!o.quiet) {
        tsc_node_view_t v = tsc_node_view(&robot.node);
        double t_end_s = (double)sim_us * 1e-6;
        fprintf(stderr, PROG ": node %u stopped at t=%.3f s in %s; rx %u tx %u frames, %u refused, "
                        "%u tx dropped, %u loop overruns; %u base commands (%.1f/s), %u frames lost on receive\n",
                o.node_id, t_end_s, tsc_wire_state_name((unsigned)v.state), can.rx_frames, can.tx_frames,
                v.frames_refused, robot.can_tx_dropped, robot.loop_overruns, robot.base_cmds,
                t_end_s > 0.0 ? robot.base_cmds / t_end_s : 0.0, can.rx_dropped);
        if (v.secure) {
            fprintf(stderr, PROG ": node %u authentication: %u verified; refused %u bad MAC, %u no authenticator, "
                            "%u unsynchronised, %u no room; %u challenges sent, %u syncs taken, %u sent\n",
                    o.node_id, v.sec.verified, v.sec.refused_mac, v.sec.refused_noauth, v.sec.refused_unsynced,
                    v.sec.refused_full, v.sec.challenges_sent, v.sec.syncs_taken, v.sec.syncs_sent);
        }
    }
    tsc_can_linux_close(&can);
    return 0;
}
