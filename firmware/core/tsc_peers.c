/* Neighbour table (see tsc_peers.h for the contract). */
#include "core/tsc_peers.h"

#include "core/tsc_reg.h"

#include <math.h>
#include <string.h>

#define US_PER_S 1e6f
#define POSE_GAP_MAX 3u        /* poses further apart (counter steps) give no velocity */

void tsc_peers_init(tsc_peers_t *t)
{
    memset(t, 0, sizeof *t);
}

static tsc_peer_t *find(tsc_peers_t *t, uint8_t node)
{
    for (size_t i = 0u; i < TSC_PEERS_MAX; i++) {
        if (t->peer[i].used && t->peer[i].node == node) {
            return &t->peer[i];
        }
    }
    return NULL;
}

static float dist2(float ax, float ay, float bx, float by)
{
    return (ax - bx) * (ax - bx) + (ay - by) * (ay - by);
}

/* A free slot, else the farthest entry if the newcomer at (x, y) is nearer than it. */
static tsc_peer_t *slot_for(tsc_peers_t *t, float x_m, float y_m, float self_x_m, float self_y_m)
{
    tsc_peer_t *far = NULL;
    float far_d2 = dist2(x_m, y_m, self_x_m, self_y_m);
    for (size_t i = 0u; i < TSC_PEERS_MAX; i++) {
        tsc_peer_t *p = &t->peer[i];
        if (!p->used) {
            return p;
        }
        float d2 = dist2(p->x_m, p->y_m, self_x_m, self_y_m);
        if (d2 > far_d2) {
            far_d2 = d2;
            far = p;
        }
    }
    return far;
}

void tsc_peers_on_pose(tsc_peers_t *t, uint8_t node, uint64_t now_us, const tsc_peers_pose_t *pose,
                       uint32_t pose_period_ms, float self_x_m, float self_y_m)
{
    const float x_m = pose->x_m, y_m = pose->y_m;
    tsc_peer_t *p = find(t, node);
    if (p == NULL) {
        p = slot_for(t, x_m, y_m, self_x_m, self_y_m);
        if (p == NULL) {
            t->turned_away++;
            return;
        }
        memset(p, 0, sizeof *p);
        p->used = true;
        p->node = node;
        p->radius_m = TSC_SAFETY_DEFAULT_RADIUS_M;
        p->speed_m_s = TSC_PEERS_SPEED_UNKNOWN_M_S;
    } else {
        /* The sender's counter, not our receive times, says how far apart two poses are:
         * reception jitters by a loop tick, the sender's period does not. */
        uint8_t gap = (uint8_t)(pose->counter - p->counter);
        p->have_motion = gap >= 1u && gap <= POSE_GAP_MAX;
        if (p->have_motion) {
            float dt_s = (float)(gap * pose_period_ms) / 1000.0f;
            p->vx_m_s = (x_m - p->x_m) / dt_s;
            p->vy_m_s = (y_m - p->y_m) / dt_s;
            p->omega_rad_s = tsc_reg_wrap_rad(pose->theta_rad - p->theta_rad) / dt_s;
        }
    }
    p->theta_rad = pose->theta_rad;
    p->x_m = x_m;
    p->y_m = y_m;
    p->cos_theta = cosf(pose->theta_rad);
    p->sin_theta = sinf(pose->theta_rad);
    p->counter = pose->counter;
    p->pose_us = now_us;
}

void tsc_peers_on_status(tsc_peers_t *t, uint8_t node, uint8_t state, float radius_m)
{
    tsc_peer_t *p = find(t, node);
    if (p != NULL) {
        p->state = state;
        p->radius_m = radius_m;
    }
}

void tsc_peers_on_heartbeat(tsc_peers_t *t, uint8_t node, uint8_t state, uint8_t profile,
                            float speed_m_s)
{
    tsc_peer_t *p = find(t, node);
    if (p != NULL) {
        p->state = state;
        p->profile = profile;
        p->speed_m_s = speed_m_s;
    }
}

void tsc_peers_forget(tsc_peers_t *t, uint8_t node)
{
    tsc_peer_t *p = find(t, node);
    if (p != NULL) {
        p->used = false;
    }
}

void tsc_peers_expire(tsc_peers_t *t, uint64_t now_us, const tsc_peers_timing_t *timing)
{
    uint64_t forget_us = (uint64_t)timing->forget_ms * 1000u;
    for (size_t i = 0u; i < TSC_PEERS_MAX; i++) {
        tsc_peer_t *p = &t->peer[i];
        if (p->used && now_us > p->pose_us + forget_us) {
            p->used = false;
        }
    }
}

size_t tsc_peers_count(const tsc_peers_t *t)
{
    size_t n = 0u;
    for (size_t i = 0u; i < TSC_PEERS_MAX; i++) {
        n += t->peer[i].used ? 1u : 0u;
    }
    return n;
}

/* How long a silent peer may keep moving: its watchdog, then its braking. */
static float silent_motion_s(const tsc_peer_t *p, const tsc_peers_timing_t *timing)
{
    float brake_s = p->profile == (uint8_t)TSC_PROFILE_KOBUKI ? p->speed_m_s / TSC_PEERS_KOBUKI_BRAKE_M_S2 : 0.0f;
    return (float)timing->watchdog_ms / 1000.0f + brake_s;
}

size_t tsc_peers_predict(const tsc_peers_t *t, uint64_t now_us, const tsc_peers_timing_t *timing,
                         tsc_safety_peer_t *out)
{
    const float fresh_s = (float)(TSC_PEERS_FRESH_PERIODS * timing->pose_period_ms) / 1000.0f;
    size_t n = 0u;
    for (size_t i = 0u; i < TSC_PEERS_MAX; i++) {
        const tsc_peer_t *p = &t->peer[i];
        if (!p->used) {
            continue;
        }
        float age_s = now_us > p->pose_us ? (float)(now_us - p->pose_us) / US_PER_S : 0.0f;
        float ahead_s = age_s < fresh_s ? age_s : fresh_s;
        float silent_s = age_s - ahead_s;
        float motion_s = silent_motion_s(p, timing);
        silent_s = silent_s < motion_s ? silent_s : motion_s;
        tsc_safety_peer_t *q = &out[n++];
        q->node = p->node;
        q->x_m = p->x_m + (p->have_motion ? p->vx_m_s * ahead_s : 0.0f);
        q->y_m = p->y_m + (p->have_motion ? p->vy_m_s * ahead_s : 0.0f);
        q->cos_theta = p->cos_theta;
        q->sin_theta = p->sin_theta;
        q->vx_m_s = p->have_motion ? p->vx_m_s : 0.0f;
        q->vy_m_s = p->have_motion ? p->vy_m_s : 0.0f;
        q->omega_rad_s = p->have_motion ? p->omega_rad_s : 0.0f;
        q->radius_m = p->radius_m;
        q->grow_m = 0.5f * TSC_PEERS_ACCEL_MAX_M_S2 * ahead_s * ahead_s + p->speed_m_s * silent_s;
        q->shares = age_s <= fresh_s;
        q->moving = p->have_motion && p->vx_m_s * p->vx_m_s + p->vy_m_s * p->vy_m_s >
                                          TSC_SAFETY_MOVING_M_S * TSC_SAFETY_MOVING_M_S;
    }
    return n;
}
