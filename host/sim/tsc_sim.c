/* The in-process fleet simulator (see tsc_sim.h). */
#include "sim/tsc_sim.h"

#include "core/tsc_types.h"
#include "dispatch/tsc_dispatch_sec.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define HOST_PERIOD_US ((uint64_t)TSC_HOST_HEARTBEAT_PERIOD_MS * 1000u)
#define PI 3.14159265358979323846
#define BUMPER_CENTRE_RAD (PI / 6.0)   /* the Kobuki's centre bumper: 30 degrees either side */

struct tsc_sim {
    tsc_sim_config_t cfg;
    tsc_dispatch_clients_t clients;
    tsc_dispatch_t *dispatch;              /* NULL in scripted mode */
    tsc_dispatch_sec_t *sec;           /* the host's authentication, NULL without cfg.authenticate */
    uint8_t script_hb_counter;
    bool script_sent;
    uint64_t loss_rng;
    tsc_dispatch_out_t out;
    size_t m;
    tsc_sim_robot_t robots[TSC_SIM_ROBOTS_MAX];
    double speed_m_s[TSC_SIM_ROBOTS_MAX];
    tsc_sim_rig_t *rigs;
    uint64_t lag_us[TSC_SIM_ROBOTS_MAX]; /* robot i ticks at rigs[i].now_us + lag_us[i] */
    uint64_t rng;                 /* scheduling delays */
    uint64_t host_due_us, last_tick_us;
    tsc_dispatch_job_t *job;
    uint64_t job_due_us;
    bool deployed, stopping, done, oom;
    uint64_t settle_until_us;
    tsc_sim_stats_t stats;
    uint64_t next_sample_us;
    tsc_sim_sample_t *samples;
    tsc_plant_pose_t *poses;      /* [sample * m + robot] */
    uint8_t *states;
    size_t n_samples, cap_samples;
    tsc_dispatch_row_t *rows;
    size_t n_rows, cap_rows;
    uint8_t bumper[TSC_SIM_ROBOTS_MAX];
    uint32_t bumps[TSC_SIM_ROBOTS_MAX];
    bool touching[TSC_SIM_ROBOTS_MAX][TSC_SIM_ROBOTS_MAX];
};

void tsc_sim_config_default(tsc_sim_config_t *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    tsc_dispatch_config_default(&cfg->dispatch);
    cfg->dispatch.expected_robots = 0u;
    cfg->profile = TSC_PROFILE_KOBUKI;
    cfg->unicycle_omega_max_rad_s = 3.14159265358979;
    cfg->sample_period_s = 0.1;
    cfg->settle_s = 1.0;
    cfg->stop = true;
    cfg->max_time_s = 600.0;
}

static const char *check(const tsc_sim_config_t *cfg, const tsc_sim_robot_t *robots, size_t m)
{
    if (m < 1u || m > TSC_SIM_ROBOTS_MAX) {
        return "the robot count must be 1..127";
    }
    for (size_t i = 0; i < m; i++) {
        if (robots[i].node_id < TSC_NODE_ID_MIN || robots[i].node_id > TSC_NODE_ID_MAX) {
            return "node ids must be 1..127";
        }
        for (size_t k = 0; k < i; k++) {
            if (robots[k].node_id == robots[i].node_id) {
                return "node ids must be distinct";
            }
        }
        if (robots[i].radius_m != 0.0 &&
            !(robots[i].radius_m >= (double)TSC_SAFETY_RADIUS_MIN_M && robots[i].radius_m <= (double)TSC_SAFETY_RADIUS_MAX_M)) {
            return "footprint radii must be 0.05..2.5 m";
        }
    }
    if (cfg->profile != TSC_PROFILE_KOBUKI && cfg->profile != TSC_PROFILE_UNICYCLE) {
        return "profile must be kobuki or unicycle";
    }
    if (!(cfg->plan_jitter_s >= 0.0 && cfg->plan_jitter_s <= 3600.0) ||
        !(cfg->stall_max_s >= 0.0 && cfg->stall_max_s <= 3600.0) ||
        !(cfg->stall_rate_hz >= 0.0 && cfg->stall_rate_hz <= 1000.0)) {
        return "scheduling delays must be finite: plan jitter and stall 0..3600 s, stall rate 0..1000 Hz";
    }
    if (!(cfg->pose_loss >= 0.0 && cfg->pose_loss <= 1.0)) {
        return "the pose loss must be a fraction in [0, 1]";
    }
    if (!(cfg->plan_latency_s >= 0.0 && cfg->plan_latency_s <= 3600.0) ||
        !(cfg->sample_period_s >= 0.001 && cfg->sample_period_s <= 3600.0) ||
        !(cfg->settle_s >= 0.0 && cfg->settle_s <= 3600.0) ||
        !(cfg->max_time_s > 0.0 && cfg->max_time_s <= 1e6)) {
        return "times must be finite: plan latency and settle >= 0, sample period >= 1 ms, "
               "max time > 0";
    }
    return NULL;
}

/* A deterministic authentication seed for station node (0: the host) of a run. */
static void sim_seed(uint32_t run_seed, uint8_t node, uint8_t seed[TSC_SEC_SEED_LEN])
{
    for (size_t k = 0; k < TSC_SEC_SEED_LEN; k++) {
        seed[k] = (uint8_t)((run_seed >> (8u * (k % 4u))) ^ (uint32_t)(node * 131u) ^ (uint32_t)k);
    }
}

/* Robot i's rig; returns 0, TSC_SIM_ENODE (its configuration or keys refused) or
 * TSC_SIM_EPLANT. */
static int init_rig(tsc_sim_t *s, size_t i)
{
    const tsc_sim_robot_t *r = &s->robots[i];
    tsc_node_config_t nc;
    tsc_node_config_default(&nc, r->node_id);
    nc.start_pose = (tsc_pose_t){(float)r->x_m, (float)r->y_m, (float)r->theta_rad};
    nc.reg.speed_m_s = (float)r->speed_m_s;
    nc.reg.profile = s->cfg.profile;
    nc.reg.omega_max_rad_s = (float)s->cfg.unicycle_omega_max_rad_s;
    nc.radius_m = (float)r->radius_m;
    tsc_plant_config_t pc;
    tsc_plant_config_default(&pc, s->cfg.profile);
    if (s->cfg.profile == TSC_PROFILE_UNICYCLE) {
        pc.omega_max_rad_s = s->cfg.unicycle_omega_max_rad_s;
    }
    pc.x_m = r->x_m;
    pc.y_m = r->y_m;
    pc.theta_rad = r->theta_rad;
    pc.seed = s->cfg.plant_seed + r->node_id;
    pc.wheel_noise_frac = s->cfg.wheel_noise_frac;
    pc.slip_max = s->cfg.slip_max;
    pc.gyro_noise_rad = s->cfg.gyro_noise_rad;
    tsc_sec_keys_t keys;
    if (s->cfg.authenticate) {
        if (tsc_sec_derive(s->cfg.fleet_key, r->node_id, &keys) != TSC_SEC_OK) {
            return TSC_SIM_ENODE;
        }
        sim_seed(s->cfg.plant_seed, r->node_id, nc.sec_seed);
        nc.keys = &keys;
    }
    return tsc_sim_rig_init(&s->rigs[i], &nc, &pc, 0u);
}

tsc_sim_t *tsc_sim_new(const tsc_sim_config_t *cfg, const tsc_dispatch_clients_t *clients,
                       const tsc_sim_robot_t *robots, size_t m, char *err, size_t err_size)
{
    const char *why = check(cfg, robots, m);
    if (why != NULL) {
        snprintf(err, err_size, "%s", why);
        return NULL;
    }
    tsc_sim_t *s = calloc(1u, sizeof *s);
    tsc_sim_rig_t *rigs = calloc(m, sizeof *rigs);
    if (s == NULL || rigs == NULL) {
        free(s);
        free(rigs);
        snprintf(err, err_size, "out of memory");
        return NULL;
    }
    s->cfg = *cfg;
    s->rng = cfg->delay_seed;
    s->loss_rng = 0x9E3779B97F4A7C15ull ^ cfg->plant_seed;
    s->m = m;
    s->rigs = rigs;
    memcpy(s->robots, robots, m * sizeof robots[0]);
    for (size_t i = 0; i < m; i++) {
        if (s->robots[i].radius_m == 0.0) {
            s->robots[i].radius_m = (double)TSC_SAFETY_DEFAULT_RADIUS_M;
        }
        s->speed_m_s[i] = robots[i].speed_m_s;
        const int rc = init_rig(s, i);
        if (rc != 0) {
            snprintf(err, err_size, "robot %u: the %s refuses its configuration (speed %g m/s)",
                     robots[i].node_id, rc == TSC_SIM_EPLANT ? "plant" : "node", robots[i].speed_m_s);
            tsc_sim_free(s);
            return NULL;
        }
    }
    if (s->cfg.dispatch.expected_robots == 0u) {
        s->cfg.dispatch.expected_robots = (uint32_t)m;
    }
    if (clients->n == 0u || tsc_dispatch_clients_copy(&s->clients, clients) != 0) {
        snprintf(err, err_size, clients->n == 0u ? "no clients" : "out of memory");
        tsc_sim_free(s);
        return NULL;
    }
    if (s->cfg.authenticate) {
        tsc_sec_keys_t keys;
        uint8_t seed[TSC_SEC_SEED_LEN];
        sim_seed(s->cfg.plant_seed, TSC_SEC_HOST, seed);
        s->sec = calloc(1u, sizeof *s->sec);
        if (s->sec == NULL || tsc_sec_derive(s->cfg.fleet_key, TSC_SEC_HOST, &keys) != TSC_SEC_OK ||
            tsc_dispatch_sec_init(s->sec, &keys, seed) != TSC_SEC_OK) {
            snprintf(err, err_size, "cannot start the host's authentication");
            tsc_sim_free(s);
            return NULL;
        }
        s->cfg.dispatch.authenticated = true;
    }
    if (!s->cfg.scripted) {
        s->dispatch = tsc_dispatch_new(&s->cfg.dispatch, clients, err, err_size);
        if (s->dispatch == NULL) {
            tsc_sim_free(s);
            return NULL;
        }
    }
    s->stats.first_wp_s = (double)NAN;
    s->stats.deployed_s = (double)NAN;
    return s;
}

void tsc_sim_free(tsc_sim_t *s)
{
    if (s == NULL) {
        return;
    }
    if (s->job != NULL) {
        tsc_dispatch_job_free(s->job);
    }
    tsc_dispatch_free(s->dispatch);
    free(s->sec);
    tsc_dispatch_clients_free(&s->clients);
    free(s->rigs);
    free(s->samples);
    free(s->poses);
    free(s->states);
    free(s->rows);
    free(s);
}

/* ---- the bus and the host ------------------------------------------------------------- */

static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap) {
        return 0;
    }
    const size_t cap2 = *cap < 64u ? 64u : 2u * *cap;
    void *q = realloc(*p, cap2 * elem);
    if (q == NULL) {
        return TSC_SIM_ENOMEM;
    }
    *p = q;
    *cap = cap2;
    return 0;
}

/* A uniform draw in [0, 1) (splitmix64). */
static double uniform(tsc_sim_t *s)
{
    return (double)(tsc_splitmix64(&s->rng) >> 11) * 0x1.0p-53;
}

/* A frame of the host as it goes on the bus (already sealed): to every robot. */
static void host_wire(tsc_sim_t *s, uint64_t now_us, const tsc_can_frame_t *f)
{
    s->stats.host_frames++;
    if (s->cfg.tap != NULL) {
        s->cfg.tap(s->cfg.tap_ctx, now_us, f, true);
    }
    for (size_t i = 0; i < s->m; i++) {
        (void)tsc_sim_rig_deliver(&s->rigs[i], f);
    }
}

/* A frame the host sends: sealed with its authenticator when authenticating. */
static void host_send(tsc_sim_t *s, uint64_t now_us, const tsc_can_frame_t *f)
{
    tsc_can_frame_t w[TSC_SEC_SEAL_MAX];
    int k = 1;
    w[0] = *f;
    if (s->sec != NULL) {
        k = tsc_dispatch_sec_seal(s->sec, f, w);
    }
    for (int i = 0; i < k; i++) {
        host_wire(s, now_us, &w[i]);
    }
}

/* The host's challenges and sync answers due. */
static void host_sec_poll(tsc_sim_t *s, uint64_t now_us)
{
    if (s->sec == NULL) {
        return;
    }
    tsc_can_frame_t f[32];
    size_t n = tsc_dispatch_sec_poll(s->sec, now_us, f, 32);
    for (size_t i = 0; i < n; i++) {
        host_wire(s, now_us, &f[i]);
    }
}

/* Whatever the core produced in one call: frames onto the bus, rows, end conditions, a job. */
static void handle(tsc_sim_t *s, uint64_t now_us)
{
    tsc_dispatch_out_t *o = &s->out;
    for (size_t k = 0; k < o->n_tx; k++) {
        host_send(s, now_us, &o->tx[k]);
    }
    for (size_t k = 0; k < o->n_rows; k++) {
        if (grow((void **)&s->rows, &s->cap_rows, s->n_rows + 1u, sizeof s->rows[0]) != 0) {
            s->oom = true;
            break;
        }
        s->rows[s->n_rows++] = o->rows[k];
    }
    s->stats.host_out_dropped += (uint32_t)o->dropped;
    if (o->deployed && !s->deployed) {
        s->deployed = true;
        s->settle_until_us = now_us + (uint64_t)(s->cfg.settle_s * 1e6);
    }
    if (o->finished) {
        s->done = true;
    }
    const uint64_t beat = s->last_tick_us + HOST_PERIOD_US;
    s->host_due_us = o->next_due_us < beat ? o->next_due_us : beat;
    if (o->job != NULL) {
        (void)tsc_dispatch_job_run(o->job);
        s->stats.jobs++;
        s->job = o->job;
        s->job_due_us = now_us + (uint64_t)((s->cfg.plan_latency_s + s->cfg.plan_jitter_s * uniform(s)) * 1e6);
    }
}

/* ---- the scripted host ---------------------------------------------------------------- */

static void script_send(tsc_sim_t *s, uint64_t now_us, int rc, const tsc_can_frame_t *f)
{
    if (rc != TSC_CODEC_OK) {
        return;
    }
    host_send(s, now_us, f);
}

static bool alive(const tsc_sim_t *s, size_t i, uint64_t now_us)
{
    return !s->robots[i].dies || (double)now_us * 1e-6 < s->robots[i].dies_s;
}

static void script_tick(tsc_sim_t *s, uint64_t now_us)
{
    tsc_can_frame_t f;
    const double t_s = (double)now_us * 1e-6;
    if (!s->cfg.host_lost || t_s < s->cfg.host_lost_s) {
        tsc_host_heartbeat_msg_t hb = {.plan_epoch = 1u, .counter = s->script_hb_counter++,
                                       .host_state = TSC_WIRE_HOST_STATE_DEPLOYING};
        script_send(s, now_us, tsc_host_heartbeat_pack(&hb, &f, NULL), &f);
    }
    if (!s->script_sent && t_s >= s->cfg.script_start_s) {
        s->script_sent = true;
        s->stats.first_wp_s = t_s;
        for (size_t i = 0; i < s->m; i++) {
            if (s->cfg.dispatch.separation_m == 0.0) {
                tsc_config_msg_t off = {.page = TSC_WIRE_PAGE_SAFETY, .avoid = false,
                                        .margin_m = (float)s->cfg.dispatch.margin_m};
                script_send(s, now_us, tsc_config_pack(&off, s->robots[i].node_id, &f, NULL), &f);
            }
            tsc_waypoint_msg_t wp = {.plan_epoch = 1u, .seq = 0u, .final = true,
                                     .x_m = (float)s->robots[i].tx_m, .y_m = (float)s->robots[i].ty_m};
            script_send(s, now_us, tsc_waypoint_pack(&wp, s->robots[i].node_id, &f, NULL), &f);
        }
    }
    bool all = s->script_sent && !s->deployed;
    for (size_t i = 0; i < s->m && all; i++) {
        const tsc_node_t *n = &s->rigs[i].robot.node;
        all = !alive(s, i, now_us) || (n->state == TSC_NODE_STATE_HOLD && n->have_target);
    }
    if (all && (double)now_us * 1e-6 > s->cfg.script_start_s + 0.2) {
        s->deployed = true;
        s->stats.deployed_s = t_s;
        s->settle_until_us = now_us + (uint64_t)(s->cfg.settle_s * 1e6);
    }
    s->host_due_us = now_us + HOST_PERIOD_US;
}

static void host_tick(tsc_sim_t *s, uint64_t now_us)
{
    s->last_tick_us = now_us;
    host_sec_poll(s, now_us);
    if (s->cfg.scripted) {
        script_tick(s, now_us);
        return;
    }
    tsc_dispatch_tick(s->dispatch, now_us, &s->out);
    handle(s, now_us);
}

static void job_done(tsc_sim_t *s, uint64_t now_us)
{
    tsc_dispatch_job_t *job = s->job;
    s->job = NULL;
    tsc_dispatch_on_plan(s->dispatch, now_us, job, &s->out);
    handle(s, now_us);
}

/* Uniform in [0, 1): a 64-bit LCG's top 53 bits. */
static double lost_draw(tsc_sim_t *s)
{
    s->loss_rng = s->loss_rng * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(s->loss_rng >> 11) * (1.0 / 9007199254740992.0);
}

static void robot_tick(tsc_sim_t *s, size_t i, uint64_t now_us)
{
    tsc_sim_rig_t *rig = &s->rigs[i];
    const uint64_t period_us = tsc_node_loop_period_us(&rig->robot.node);
    const tsc_sim_robot_t *r = &s->robots[i];
    if (!alive(s, i, now_us)) {
        tsc_sim_rig_idle(rig); /* a dead controller: the base runs on, to its command timeout */
        return;
    }
    tsc_sim_rig_tick(rig);
    s->stats.robot_ticks++;
    if (s->cfg.stall_max_s > 0.0 && uniform(s) < s->cfg.stall_rate_hz * (double)period_us * 1e-6) {
        const double pause_s = s->cfg.stall_max_s * uniform(s);
        s->lag_us[i] += (uint64_t)(pause_s * 1e6);
        s->stats.stalls++;
        s->stats.stalled_s += pause_s;
    }
    tsc_can_frame_t f[TSC_SIM_OUTBOX_MAX];
    const size_t n = tsc_sim_rig_take(rig, f, TSC_SIM_OUTBOX_MAX);
    const double t_s = (double)now_us * 1e-6;
    if (r->mute && t_s >= r->mute_from_s && t_s < r->mute_to_s) {
        return; /* its frames reach nobody */
    }
    for (size_t k = 0; k < n; k++) {
        s->stats.robot_frames++;
        if (s->cfg.tap != NULL) {
            s->cfg.tap(s->cfg.tap_ctx, now_us, &f[k], false);
        }
        const bool lost = s->cfg.pose_loss > 0.0 && tsc_proto_find(f[k].id, f[k].flags) == &tsc_pose_desc &&
                          lost_draw(s) < s->cfg.pose_loss;
        for (size_t j = 0; j < s->m && !lost; j++) {
            if (j != i) {
                (void)tsc_sim_rig_deliver(&s->rigs[j], &f[k]);
            }
        }
        tsc_can_frame_t heard = f[k];
        if (s->sec != NULL && tsc_dispatch_sec_rx(s->sec, now_us, &f[k], &heard) != 1) {
            continue; /* held for its authenticator, a sync answer, or refused */
        }
        if (s->dispatch != NULL) {
            tsc_dispatch_on_frame(s->dispatch, now_us, &heard, &s->out);
            handle(s, now_us);
        }
    }
}

/* ---- ground truth --------------------------------------------------------------------- */

static double true_H(const tsc_sim_t *s, const double *px, const double *py, uint32_t *assign,
                     size_t *count)
{
    const tsc_dispatch_clients_t *c = &s->clients;
    const tsc_opt_clients_t oc = {c->n, c->x_m, c->y_m, c->w};
    const tsc_opt_robots_t r = {s->m, px, py, s->speed_m_s};
    return tsc_opt_cost(&oc, &r, px, py, assign, count);
}

/* Room for one more sample in the three parallel arrays. */
static int grow_samples(tsc_sim_t *s)
{
    if (s->n_samples < s->cap_samples) {
        return 0;
    }
    const size_t cap = s->cap_samples < 256u ? 256u : 2u * s->cap_samples;
    tsc_sim_sample_t *a = realloc(s->samples, cap * sizeof *a);
    s->samples = a != NULL ? a : s->samples;
    tsc_plant_pose_t *b = realloc(s->poses, cap * s->m * sizeof *b);
    s->poses = b != NULL ? b : s->poses;
    uint8_t *c = realloc(s->states, cap * s->m * sizeof *c);
    s->states = c != NULL ? c : s->states;
    if (a == NULL || b == NULL || c == NULL) {
        return TSC_SIM_ENOMEM;
    }
    s->cap_samples = cap;
    return 0;
}

static void sample(tsc_sim_t *s, uint64_t now_us)
{
    const size_t k = s->n_samples;
    if (grow_samples(s) != 0) {
        s->oom = true;
        return;
    }
    double px[TSC_SIM_ROBOTS_MAX], py[TSC_SIM_ROBOTS_MAX];
    for (size_t i = 0; i < s->m; i++) {
        const tsc_plant_pose_t p = tsc_sim_rig_pose(&s->rigs[i]);
        s->poses[k * s->m + i] = p;
        s->states[k * s->m + i] = (uint8_t)s->rigs[i].robot.node.state;
        px[i] = p.x_m;
        py[i] = p.y_m;
    }
    s->samples[k] = (tsc_sim_sample_t){(double)now_us * 1e-6, true_H(s, px, py, NULL, NULL)};
    s->n_samples++;
    s->next_sample_us = now_us + (uint64_t)(s->cfg.sample_period_s * 1e6);
    if (s->cfg.progress != NULL) {
        const uint8_t host_state = s->dispatch != NULL ? s->dispatch->host_state : TSC_WIRE_HOST_STATE_DEPLOYING;
        const tsc_sim_progress_t p = {s->samples[k].t_s, s->cfg.max_time_s, host_state,
                                      s->deployed, s->stats.jobs, s->samples[k].H_s};
        s->cfg.progress(s->cfg.progress_ctx, &p);
    }
}

/* ---- the floor ------------------------------------------------------------------------ */

/* Which bumper a touch at world bearing bearing_rad sets on a robot heading theta_rad. */
static uint8_t bumper_for(double bearing_rad, double theta_rad)
{
    double rel = remainder(bearing_rad - theta_rad, 2.0 * PI);
    if (fabs(rel) > 0.5 * PI) {
        return 0u; /* behind: a Kobuki has no bumper there */
    }
    if (fabs(rel) <= BUMPER_CENTRE_RAD) {
        return TSC_PLANT_BUMPER_CENTRE;
    }
    return rel > 0.0 ? TSC_PLANT_BUMPER_LEFT : TSC_PLANT_BUMPER_RIGHT;
}

/* After the robots' ticks at now_us: the closest approach, and every contact resolved. */
static void floor_step(tsc_sim_t *s, uint64_t now_us)
{
    uint8_t bumper[TSC_SIM_ROBOTS_MAX] = {0};
    for (size_t i = 0; i < s->m; i++) {
        for (size_t j = i + 1u; j < s->m; j++) {
            const tsc_plant_pose_t a = tsc_plant_pose(&s->rigs[i].plant);
            const tsc_plant_pose_t b = tsc_plant_pose(&s->rigs[j].plant);
            const double dx = b.x_m - a.x_m, dy = b.y_m - a.y_m;
            const double d = hypot(dx, dy);
            const double contact = s->robots[i].radius_m + s->robots[j].radius_m;
            const uint8_t na = s->robots[i].node_id, nb = s->robots[j].node_id;
            tsc_dispatch_closest_update(&s->stats.closest, d, now_us, na < nb ? na : nb, na < nb ? nb : na, contact);
            const bool touch = d < contact;
            s->stats.contacts += touch && !s->touching[i][j] ? 1u : 0u;
            s->touching[i][j] = touch;
            if (!touch || s->cfg.dispatch.separation_m == 0.0) {
                continue; /* separation 0: the paper's point robots pass through each other */
            }
            const double bearing = atan2(dy, dx);
            bumper[i] |= bumper_for(bearing, a.theta_rad);
            bumper[j] |= bumper_for(bearing + PI, b.theta_rad);
            const double push = 0.5 * (contact - d);
            const double ux = d > 1e-12 ? dx / d : 1.0, uy = d > 1e-12 ? dy / d : 0.0;
            tsc_plant_push(&s->rigs[i].plant, -push * ux, -push * uy);
            tsc_plant_push(&s->rigs[j].plant, push * ux, push * uy);
        }
    }
    for (size_t i = 0; i < s->m; i++) {
        s->bumps[i] += bumper[i] != 0u && s->bumper[i] == 0u ? 1u : 0u;
        s->bumper[i] = bumper[i];
        tsc_plant_set_bumper(&s->rigs[i].plant, bumper[i]);
    }
}

/* ---- the loop ------------------------------------------------------------------------- */

static uint64_t robots_due(const tsc_sim_t *s)
{
    uint64_t t = UINT64_MAX;
    for (size_t i = 0; i < s->m; i++) {
        const uint64_t due = s->rigs[i].now_us + s->lag_us[i];
        t = due < t ? due : t;
    }
    return t;
}

/* After deployment and settling: stop the fleet, or end. */
static void settle_check(tsc_sim_t *s, uint64_t now_us)
{
    if (!s->deployed || s->stopping || now_us < s->settle_until_us) {
        return;
    }
    if (!s->cfg.stop || s->cfg.scripted) {
        s->done = true;
        return;
    }
    s->stopping = true;
    tsc_dispatch_stop(s->dispatch, now_us, &s->out);
    handle(s, now_us);
}

int tsc_sim_run(tsc_sim_t *s)
{
    const uint64_t max_us = (uint64_t)(s->cfg.max_time_s * 1e6);
    uint64_t now_us = 0u;
    while (!s->done && !s->oom) {
        const uint64_t t_rob = robots_due(s);
        const uint64_t t_job = s->job != NULL ? s->job_due_us : UINT64_MAX;
        uint64_t t = t_rob < s->host_due_us ? t_rob : s->host_due_us;
        t = t_job < t ? t_job : t;
        if (t > max_us) {
            s->stats.timed_out = true;
            break;
        }
        now_us = t;
        if (t == t_job) {
            job_done(s, t);
        } else if (t == s->host_due_us) {
            host_tick(s, t);
        } else {
            if (t >= s->next_sample_us) {
                sample(s, t);
            }
            for (size_t i = 0; i < s->m && !s->done; i++) {
                if (s->rigs[i].now_us + s->lag_us[i] == t) {
                    robot_tick(s, i, t);
                }
            }
            floor_step(s, t);
        }
        settle_check(s, t);
    }
    if (!s->oom && (s->n_samples == 0u || s->samples[s->n_samples - 1u].t_s < (double)now_us * 1e-6)) {
        sample(s, now_us); /* the end state */
    }
    const tsc_dispatch_t *d = s->dispatch;
    s->stats.deployed = s->deployed;
    s->stats.end_s = (double)now_us * 1e-6;
    if (d != NULL) {
        s->stats.finished = d->finished;
        s->stats.exit_code = d->exit_code;
        s->stats.first_wp_s = d->have_first_wp ? (double)d->first_wp_us * 1e-6 : (double)NAN;
        s->stats.deployed_s = s->deployed ? (double)d->deployed_us * 1e-6 : (double)NAN;
    }
    for (size_t i = 0; i < s->m; i++) {
        s->stats.inbox_dropped += s->rigs[i].inbox_dropped;
        s->stats.outbox_dropped += s->rigs[i].outbox_dropped;
    }
    if (s->oom) {
        return TSC_SIM_ENOMEM;
    }
    const bool stopped = !s->cfg.stop || d == NULL || (d->finished && d->exit_code == TSC_DISPATCH_EXIT_OK);
    return s->deployed && stopped ? 0 : 1;
}

/* ---- results -------------------------------------------------------------------------- */

tsc_sim_stats_t tsc_sim_stats(const tsc_sim_t *s)
{
    return s->stats;
}

const tsc_dispatch_t *tsc_sim_dispatcher(const tsc_sim_t *s)
{
    return s->dispatch;
}

size_t tsc_sim_robots(const tsc_sim_t *s)
{
    return s->m;
}

const tsc_sim_robot_t *tsc_sim_robot(const tsc_sim_t *s, size_t i)
{
    return &s->robots[i];
}

const tsc_sim_rig_t *tsc_sim_rig(const tsc_sim_t *s, size_t i)
{
    return &s->rigs[i];
}

uint32_t tsc_sim_bumps(const tsc_sim_t *s, size_t i)
{
    return s->bumps[i];
}

size_t tsc_sim_samples(const tsc_sim_t *s)
{
    return s->n_samples;
}

tsc_sim_sample_t tsc_sim_sample(const tsc_sim_t *s, size_t k)
{
    return s->samples[k];
}

tsc_plant_pose_t tsc_sim_sample_pose(const tsc_sim_t *s, size_t k, size_t i)
{
    return s->poses[k * s->m + i];
}

uint8_t tsc_sim_sample_state(const tsc_sim_t *s, size_t k, size_t i)
{
    return s->states[k * s->m + i];
}

size_t tsc_sim_rows(const tsc_sim_t *s)
{
    return s->n_rows;
}

const tsc_dispatch_row_t *tsc_sim_row(const tsc_sim_t *s, size_t k)
{
    return &s->rows[k];
}

double tsc_sim_final(const tsc_sim_t *s, double *px_m, double *py_m, uint32_t *assign,
                     size_t *count)
{
    for (size_t i = 0; i < s->m; i++) {
        const tsc_plant_pose_t p = tsc_sim_rig_pose(&s->rigs[i]);
        px_m[i] = p.x_m;
        py_m[i] = p.y_m;
    }
    return true_H(s, px_m, py_m, assign, count);
}
