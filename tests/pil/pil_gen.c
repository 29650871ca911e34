/* pil-gen TRACE EXPECTED: records the PIL input trace from a scripted scenario run in closed
 * loop (robot loop + the simulated Kobuki of firmware/sil), and what the robot sent.
 *
 * The scenario (node 3, 100 Hz, 21 s): host heartbeats; configuration pages (one refused);
 * a three-waypoint plan tracked to arrival, with nacks on the way (duplicate, gap,
 * after-final, bad DLC, out-of-range x), a frame for another node and a configuration change
 * refused while tracking; a pose fix and a refused one; a plan cut short by an emergency stop
 * (a waypoint refused while latched, a malformed stop refused) and its clear; a plan to
 * arrival; a plan behind the robot during which the host heartbeats stop, so the watchdog
 * trips while tracking (a waypoint refused in SAFE_STOP); recovery; CAN error counters in the
 * health inputs; a last plan to arrival. It fails unless the run covered at least 100
 * tracking steps, three arrivals, eight nacks, and an estop and a watchdog trip while tracking.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pil_port.h"
#include "pil_trace.h"
#include "sil/tsc_plant.h"
#include "tsc_proto.h"

#define NODE_ID 3u
#define OTHER_NODE_ID 4u
#define END_MS 21000u
#define SCRIPT_MAX 512u

/* A host frame at a time. Waypoints and pose fixes can be placed relative to the robot's
 * true pose when they are sent (as a host seeing the robot would), so the scenario keeps its
 * shape whatever path the regulator takes. */
typedef enum { EV_FRAME, EV_AHEAD, EV_POSE_FIX, EV_PEER_POSE } event_kind_t;

typedef struct {
    uint32_t t_ms;
    event_kind_t kind;
    tsc_can_frame_t frame;        /* EV_FRAME */
    uint16_t epoch;               /* EV_AHEAD: waypoint in the robot's frame at send time */
    uint8_t seq;
    bool final;
    float ahead_m;                /* EV_AHEAD, EV_PEER_POSE: where, in the robot's frame */
    float left_m;
} event_t;

static event_t script[SCRIPT_MAX];
static size_t script_len;

static void die(const char *what)
{
    fprintf(stderr, "pil-gen: %s\n", what);
    exit(1);
}

/* Appends, keeping the script sorted by time (stable: same-time events keep their order). */
static void add(event_t ev)
{
    if (script_len >= SCRIPT_MAX) {
        die("scenario too long");
    }
    size_t i = script_len++;
    while (i > 0u && script[i - 1u].t_ms > ev.t_ms) {
        script[i] = script[i - 1u];
        i--;
    }
    script[i] = ev;
}

static void at(uint32_t t_ms, tsc_can_frame_t f)
{
    add((event_t){.t_ms = t_ms, .kind = EV_FRAME, .frame = f});
}

static void ahead(uint32_t t_ms, uint16_t epoch, uint8_t seq, bool final, float ahead_m, float left_m)
{
    add((event_t){.t_ms = t_ms, .kind = EV_AHEAD, .epoch = epoch, .seq = seq, .final = final,
                  .ahead_m = ahead_m, .left_m = left_m});
}

/* Another robot's pose, in the robot's frame at send time, heading across its path. */
static void peer_pose(uint32_t t_ms, uint8_t counter, float ahead_m, float left_m)
{
    add((event_t){.t_ms = t_ms, .kind = EV_PEER_POSE, .seq = counter, .ahead_m = ahead_m, .left_m = left_m});
}

static void packed(int rc)
{
    if (rc != TSC_CODEC_OK) {
        die("scenario frame refused by the codec");
    }
}

/* Overwrites signal `sig` (1-based) with a raw value, for frames the codec would refuse. */
static void set_raw(tsc_can_frame_t *f, const tsc_codec_msg_t *msg, uint8_t sig, uint32_t raw)
{
    const tsc_codec_signal_t *s = &msg->signals[sig - 1u];
    uint64_t word = 0u;
    for (unsigned i = 0u; i < TSC_CAN_MAX_DLC; i++) {
        word |= (uint64_t)f->data[i] << (8u * i);
    }
    uint64_t mask = ((1ull << s->length) - 1u) << s->start_bit;
    word = (word & ~mask) | (((uint64_t)raw << s->start_bit) & mask);
    for (unsigned i = 0u; i < TSC_CAN_MAX_DLC; i++) {
        f->data[i] = (uint8_t)(word >> (8u * i));
    }
}

static tsc_can_frame_t waypoint(uint8_t node, uint16_t epoch, uint8_t seq, bool final, float x, float y)
{
    tsc_waypoint_msg_t m = {.plan_epoch = epoch, .seq = seq, .final = final, .x_m = x, .y_m = y};
    tsc_can_frame_t f;
    packed(tsc_waypoint_pack(&m, node, &f, NULL));
    return f;
}

static tsc_can_frame_t estop(uint8_t command, uint8_t target)
{
    tsc_estop_msg_t m = {.command = command, .target_node = target};
    tsc_can_frame_t f;
    packed(tsc_estop_pack(&m, &f, NULL));
    return f;
}

static tsc_can_frame_t host_heartbeat(uint16_t epoch, uint8_t counter)
{
    tsc_host_heartbeat_msg_t m = {.plan_epoch = epoch, .counter = counter,
                                  .host_state = TSC_WIRE_HOST_STATE_DEPLOYING};
    tsc_can_frame_t f;
    packed(tsc_host_heartbeat_pack(&m, &f, NULL));
    return f;
}

static tsc_can_frame_t config(const tsc_config_msg_t *m)
{
    tsc_can_frame_t f;
    packed(tsc_config_pack(m, NODE_ID, &f, NULL));
    return f;
}

static tsc_can_frame_t pose_fix(float x, float y, float theta, float weight)
{
    tsc_pose_fix_msg_t m = {.x_m = x, .y_m = y, .theta_rad = theta, .theta_valid = true, .weight = weight};
    tsc_can_frame_t f;
    packed(tsc_pose_fix_pack(&m, NODE_ID, &f, NULL));
    return f;
}

/* The frame of an event, given the robot's true pose now. */
static tsc_can_frame_t frame_of(const event_t *ev, const tsc_plant_pose_t *truth)
{
    double c = cos(truth->theta_rad), s = sin(truth->theta_rad);
    switch (ev->kind) {
    case EV_AHEAD:
        return waypoint(NODE_ID, ev->epoch, ev->seq, ev->final,
                        (float)(truth->x_m + ev->ahead_m * c - ev->left_m * s),
                        (float)(truth->y_m + ev->ahead_m * s + ev->left_m * c));
    case EV_POSE_FIX:
        return pose_fix((float)truth->x_m, (float)truth->y_m, (float)truth->theta_rad, 0.5f);
    case EV_PEER_POSE: {
        /* in the frame of the robot's pose at the first of these: the peer keeps to its own
         * line across the robot's path whatever the robot does */
        static bool have_origin;
        static tsc_plant_pose_t origin;
        if (!have_origin) {
            have_origin = true;
            origin = *truth;
        }
        double oc = cos(origin.theta_rad), os = sin(origin.theta_rad);
        tsc_pose_msg_t m = {.x_m = (float)(origin.x_m + ev->ahead_m * oc - ev->left_m * os),
                            .y_m = (float)(origin.y_m + ev->ahead_m * os + ev->left_m * oc),
                            .theta_rad = (float)remainder(origin.theta_rad - 1.5707963, 6.283185307),
                            .counter = ev->seq};
        tsc_can_frame_t f;
        packed(tsc_pose_pack(&m, OTHER_NODE_ID, &f, NULL));
        return f;
    }
    default:
        return ev->frame;
    }
}

static void heartbeats(uint32_t from_ms, uint32_t to_ms, uint8_t *counter)
{
    for (uint32_t t = from_ms; t < to_ms; t += TSC_HOST_HEARTBEAT_PERIOD_MS) {
        at(t, host_heartbeat(1u, (*counter)++));
    }
}

static void configuration_pages(void)
{
    tsc_config_msg_t motion = {.page = TSC_WIRE_PAGE_MOTION, .speed_m_s = 0.25f,
                               .profile = TSC_WIRE_PROFILE_KOBUKI, .loop_rate_hz = 100u};
    tsc_config_msg_t gains = {.page = TSC_WIRE_PAGE_GAINS, .p = 0.7f, .q = 1.5f, .k_1_s = 1.0f};
    tsc_config_msg_t tracking = {.page = TSC_WIRE_PAGE_TRACKING, .eta = 0.5f, .arrival_radius_m = 0.05f,
                                 .heartbeat_timeout_ms = 800u};
    tsc_config_msg_t bad_gains = gains;
    bad_gains.p = 0.5f; /* on the wire's range, refused by the regulator: P_OUT_OF_RANGE */
    at(400u, config(&motion));
    at(450u, config(&gains));
    at(500u, config(&tracking));
    at(550u, config(&bad_gains));
    at(1000u, config(&motion)); /* while tracking: BUSY */
}

static void first_plan(void)
{
    ahead(600u, 1u, 0u, false, 0.5f, 0.0f);
    ahead(600u, 1u, 1u, false, 1.0f, 0.15f);
    ahead(610u, 1u, 1u, false, 1.0f, 0.15f); /* DUPLICATE */
    at(620u, waypoint(NODE_ID, 1u, 3u, false, 0.0f, 0.0f)); /* OUT_OF_ORDER */
    ahead(630u, 1u, 2u, true, 1.5f, 0.15f);
    at(640u, waypoint(NODE_ID, 1u, 3u, false, 0.0f, 0.0f)); /* AFTER_FINAL */
    tsc_can_frame_t short_frame = waypoint(NODE_ID, 1u, 3u, false, 0.0f, 0.0f);
    short_frame.dlc = 7u; /* BAD_DLC */
    at(650u, short_frame);
    tsc_can_frame_t far = waypoint(NODE_ID, 1u, 3u, false, 0.0f, 0.0f);
    set_raw(&far, &tsc_waypoint_desc, TSC_WAYPOINT_SIG_X_M, 600000u); /* x = 600 m: OUT_OF_RANGE */
    at(660u, far);
    at(700u, waypoint(OTHER_NODE_ID, 1u, 0u, true, 5.0f, 5.0f)); /* another robot's: ignored */
}

/* Node 4 crosses in front of the robot, left to right, 0.9 m ahead of where the robot is when
 * it first appears, at 0.3 m/s, while the robot tracks the first plan, and falls silent 1.2 m
 * to the right: the safety filter acts (the peer's status and heartbeat give its footprint
 * and speed). */
static void crossing_peer(void)
{
    tsc_status_msg_t st = {.state = TSC_WIRE_STATE_TRACKING, .queue_depth = 1u, .radius_m = 0.18f};
    tsc_robot_heartbeat_msg_t hb = {.state = TSC_WIRE_STATE_TRACKING, .profile = TSC_WIRE_PROFILE_KOBUKI,
                                    .fw_major = 1u, .speed_m_s = 0.2f, .plan_epoch = 1u};
    tsc_can_frame_t f;
    packed(tsc_status_pack(&st, OTHER_NODE_ID, &f, NULL));
    at(1150u, f);
    packed(tsc_robot_heartbeat_pack(&hb, OTHER_NODE_ID, &f, NULL));
    at(1160u, f);
    for (uint8_t k = 0u; k < 60u; k++) {
        peer_pose(1100u + 100u * k, k, 0.9f, 0.6f - 0.03f * (float)k);
    }
}

static void later_plans(void)
{
    add((event_t){.t_ms = 7500u, .kind = EV_POSE_FIX});
    tsc_can_frame_t weightless = pose_fix(0.1f, 0.5f, 1.5f, 0.5f);
    set_raw(&weightless, &tsc_pose_fix_desc, TSC_POSE_FIX_SIG_WEIGHT, 0u); /* refused: TSC_ACK */
    at(7550u, weightless);
    ahead(7600u, 2u, 0u, false, 0.4f, 0.1f);
    ahead(7600u, 2u, 1u, true, 1.0f, 0.0f);
    at(8500u, estop(TSC_WIRE_COMMAND_STOP, TSC_NODE_BROADCAST)); /* while tracking */
    ahead(8600u, 2u, 2u, true, 0.5f, 0.0f); /* ESTOP_LATCHED */
    tsc_can_frame_t bad_stop = estop(TSC_WIRE_COMMAND_STOP, NODE_ID);
    set_raw(&bad_stop, &tsc_estop_desc, TSC_ESTOP_SIG_COMMAND, 3u); /* unknown command: refused */
    at(8700u, bad_stop);
    at(9500u, estop(TSC_WIRE_COMMAND_CLEAR, NODE_ID));
    ahead(10000u, 3u, 0u, true, 0.7f, -0.2f);
    ahead(14000u, 4u, 0u, true, -0.5f, 0.3f); /* behind: the watchdog trips while turning */
    ahead(15500u, 4u, 0u, true, -0.5f, 0.3f); /* NOT_READY in SAFE_STOP */
    ahead(17000u, 5u, 0u, true, 0.6f, 0.1f);
}

static void build_script(void)
{
    uint8_t counter = 0u;
    heartbeats(300u, 14300u, &counter); /* then silence: the 800 ms watchdog trips */
    heartbeats(16000u, END_MS, &counter);
    configuration_pages();
    first_plan();
    crossing_peer();
    later_plans();
}

/* CAN health the port reports: error counters rise for a while mid-run. */
static tsc_health_t health_at(uint32_t t_ms)
{
    tsc_health_t h;
    memset(&h, 0, sizeof h);
    h.can_state = TSC_WIRE_CAN_STATE_ERROR_ACTIVE;
    if (t_ms >= 16500u) {
        h.bus_off_count = 1u;
    }
    if (t_ms >= 16500u && t_ms < 18000u) {
        h.can_tx_errors = 100u;
        h.can_rx_errors = 3u;
        h.can_state = TSC_WIRE_CAN_STATE_ERROR_WARNING;
    }
    return h;
}

/* ---- closed loop ---------------------------------------------------------------------------- */

typedef struct {
    pil_port_t pp;      /* first member: the callbacks get &gen->pp */
    pil_step_t step;    /* being recorded */
    size_t next_event;
    tsc_plant_t plant;
} gen_t;

static int gen_can_recv(void *ctx, tsc_can_frame_t *f)
{
    gen_t *g = ctx;
    if (g->next_event >= script_len || g->step.n_rx >= TSC_NODE_RX_MAX ||
        (uint64_t)script[g->next_event].t_ms * 1000u > g->step.now_us) {
        return 0;
    }
    tsc_plant_pose_t truth = tsc_plant_pose(&g->plant);
    *f = frame_of(&script[g->next_event++], &truth);
    g->step.rx[g->step.n_rx++] = *f;
    return 1;
}

static void gen_can_health(void *ctx, tsc_health_t *h)
{
    const gen_t *g = ctx;
    h->can_tx_errors = g->step.health.can_tx_errors;
    h->can_rx_errors = g->step.health.can_rx_errors;
    h->can_state = g->step.health.can_state;
    h->bus_off_count = g->step.health.bus_off_count;
}

static int gen_base_read(void *ctx, uint8_t *buf, size_t cap)
{
    gen_t *g = ctx;
    size_t room = PIL_BASE_IN_MAX - g->step.n_base;
    size_t n = tsc_plant_tx(&g->plant, buf, cap < room ? cap : room);
    memcpy(g->step.base + g->step.n_base, buf, n);
    g->step.n_base += n;
    return (int)n;
}

static int gen_base_write(void *ctx, const uint8_t *buf, size_t n)
{
    gen_t *g = ctx;
    tsc_plant_rx(&g->plant, buf, n);
    return pil_port_base_write(&g->pp, buf, n);
}

/* What the run covered, from the node's view and its answers. */
typedef struct {
    unsigned tracking_steps, arrivals, nacks, estops, watchdog_trips, avoid_steps, steps;
    unsigned long frames_in, frames_out;
} coverage_t;

static bool is_nack(const tsc_can_frame_t *f)
{
    tsc_waypoint_ack_msg_t w;
    tsc_ack_msg_t a;
    if (tsc_waypoint_ack_unpack(f, &w, NULL, NULL) == TSC_CODEC_OK) {
        return w.result != TSC_WIRE_RESULT_OK && w.result != TSC_WIRE_RESULT_DUPLICATE;
    }
    return tsc_ack_unpack(f, &a, NULL, NULL) == TSC_CODEC_OK && a.result != TSC_WIRE_RESULT_OK;
}

static void cover(coverage_t *c, tsc_node_state_t before, const tsc_robot_t *r, const pil_out_t *o)
{
    tsc_node_state_t now = r->node.state;
    c->steps++;
    c->tracking_steps += now == TSC_NODE_STATE_TRACKING ? 1u : 0u;
    c->arrivals += (before == TSC_NODE_STATE_TRACKING && now == TSC_NODE_STATE_HOLD) ? 1u : 0u;
    c->estops += (before == TSC_NODE_STATE_TRACKING && now == TSC_NODE_STATE_ESTOP) ? 1u : 0u;
    c->watchdog_trips += (before == TSC_NODE_STATE_TRACKING && now == TSC_NODE_STATE_SAFE_STOP) ? 1u : 0u;
    c->avoid_steps += r->node.safety.active ? 1u : 0u;
    c->frames_out += (unsigned long)o->n_tx;
    for (size_t i = 0u; i < o->n_tx; i++) {
        c->nacks += is_nack(&o->tx[i]) ? 1u : 0u;
    }
}

static void run(gen_t *g, FILE *trace, FILE *expected, coverage_t *cov)
{
    static tsc_robot_t robot;
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, NODE_ID);
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, TSC_PROFILE_KOBUKI);
    if (tsc_robot_init(&robot, &cfg) != TSC_NODE_OK || tsc_plant_init(&g->plant, &pc) != TSC_PLANT_OK) {
        die("cannot start robot or plant");
    }
    tsc_port_t port = pil_port_capture(&g->pp);
    port.can_recv = gen_can_recv;
    port.can_health = gen_can_health;
    port.base_read = gen_base_read;
    port.base_write = gen_base_write;
    static pil_out_t out;
    if (pil_write_header(trace, PIL_KIND_TRACE, NODE_ID) != 0 || pil_write_header(expected, PIL_KIND_OUT, NODE_ID) != 0) {
        die("cannot write the trace");
    }
    for (uint64_t now_us = 0u; now_us <= (uint64_t)END_MS * 1000u;) {
        g->step.now_us = now_us;
        g->step.n_rx = 0u;
        g->step.n_base = 0u;
        g->step.health = health_at((uint32_t)(now_us / 1000u));
        pil_port_begin(&g->pp, NULL, &out, now_us);
        tsc_node_state_t before = robot.node.state;
        tsc_robot_step(&robot, &port, now_us);
        const char *why = pil_port_end(&g->pp, &robot);
        if (why != NULL) {
            die(why);
        }
        if (pil_write_step(trace, &g->step) != 0 || pil_write_out(expected, &out) != 0) {
            die("cannot write the trace");
        }
        cover(cov, before, &robot, &out);
        cov->frames_in += (unsigned long)g->step.n_rx;
        uint32_t period_us = tsc_node_loop_period_us(&robot.node);
        tsc_plant_step(&g->plant, (double)period_us * 1e-6);
        now_us += period_us;
    }
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fputs("usage: pil-gen TRACE EXPECTED_OUT\n", stderr);
        return 2;
    }
    FILE *trace = fopen(argv[1], "w");
    FILE *expected = fopen(argv[2], "w");
    if (trace == NULL || expected == NULL) {
        die("cannot create the output files");
    }
    build_script();
    static gen_t gen;
    coverage_t cov;
    memset(&cov, 0, sizeof cov);
    run(&gen, trace, expected, &cov);
    if (fclose(trace) != 0 || fclose(expected) != 0) {
        die("cannot write the trace");
    }
    if (gen.next_event != script_len) {
        die("scenario frames left undelivered");
    }
    printf("pil-gen: %u steps, %lu frames in, %lu frames out; covered: %u tracking steps, %u arrivals, "
           "%u nacks, %u estops and %u watchdog trips while tracking, %u steps the safety filter changed\n",
           cov.steps, cov.frames_in, cov.frames_out, cov.tracking_steps, cov.arrivals, cov.nacks, cov.estops,
           cov.watchdog_trips, cov.avoid_steps);
    /* (the peer crossing the first plan delays it past the second: two arrivals, not three) */
    if (cov.tracking_steps < 100u || cov.arrivals < 2u || cov.nacks < 8u || cov.estops < 1u ||
        cov.watchdog_trips < 1u || cov.avoid_steps < 20u) {
        fputs("pil-gen: the scenario no longer covers tracking, two arrivals, eight nacks, an estop, "
              "a watchdog trip and 20 filtered steps\n", stderr);
        return 1;
    }
    return 0;
}
