/* Neighbour table (see tsc_peers.h for the contract). */
#include "core/tsc_peers.h"

#include <math.h>
#include <string.h>

#include "core/tsc_reg.h"
#include "tsc_proto.h"

#define POSE_GAP_MAX 3u        /* poses further apart (counter steps) give no velocity */
#define POSE_GAP_BACK 127u     /* a counter further ahead than this is behind (serial arithmetic) */

void tsc_peers_init(tsc_peers_t *t)
{
    memset(t, 0, sizeof *t);
}

static size_t find(const tsc_peers_t *t, uint8_t node)
{
    for (size_t i = 0u; i < t->count; i++) {
        if (t->view[i].node == node) {
            return i;
        }
    }
    return TSC_PEERS_MAX;
}

/* Its speed, and how far it may move unheard: at that speed through its watchdog timeout,
 * then its braking distance. */
static void set_speed(const tsc_peer_t *p, tsc_safety_peer_t *q, float speed_m_s, const tsc_peers_timing_t *timing)
{
    float brake_s = p->profile == (uint8_t)TSC_PROFILE_KOBUKI ? speed_m_s * (1.0f / TSC_PEERS_KOBUKI_BRAKE_M_S2) : 0.0f;
    q->speed_m_s = speed_m_s;
    q->silent_reach_m = speed_m_s * ((float)timing->watchdog_ms * 1e-3f + brake_s);
}

static void remove_at(tsc_peers_t *t, size_t i)
{
    for (t->count--; i < t->count; i++) {
        t->peer[i] = t->peer[i + 1u];
        t->view[i] = t->view[i + 1u];
    }
}

static float dist2(float ax, float ay, float bx, float by)
{
    return (ax - bx) * (ax - bx) + (ay - by) * (ay - by);
}

/* A new slot, else the farthest entry if the newcomer at (x, y) is nearer than it;
 * TSC_PEERS_MAX if neither. */
static size_t slot_for(tsc_peers_t *t, float x_m, float y_m, float self_x_m, float self_y_m)
{
    if (t->count < TSC_PEERS_MAX) {
        return t->count++;
    }
    size_t far = TSC_PEERS_MAX;
    float far_d2 = dist2(x_m, y_m, self_x_m, self_y_m);
    for (size_t i = 0u; i < t->count; i++) {
        float d2 = dist2(t->peer[i].x_m, t->peer[i].y_m, self_x_m, self_y_m);
        if (d2 > far_d2) {
            far_d2 = d2;
            far = i;
        }
    }
    return far;
}

void tsc_peers_on_pose(tsc_peers_t *t, uint8_t node, uint64_t now_us, const tsc_peers_pose_t *pose,
                       const tsc_peers_timing_t *timing, float self_x_m, float self_y_m)
{
    size_t i = find(t, node);
    if (i == TSC_PEERS_MAX) {
        i = slot_for(t, pose->x_m, pose->y_m, self_x_m, self_y_m);
        if (i == TSC_PEERS_MAX) {
            t->turned_away++;
            return;
        }
        memset(&t->peer[i], 0, sizeof t->peer[i]);
        memset(&t->view[i], 0, sizeof t->view[i]);
        t->view[i].node = node;
        t->view[i].radius_m = TSC_SAFETY_DEFAULT_RADIUS_M;
        set_speed(&t->peer[i], &t->view[i], TSC_PEERS_SPEED_UNKNOWN_M_S, timing);
    } else {
        /* The sender's counter, not our receive times, says how far apart two poses are:
         * reception jitters by a loop tick, the sender's period does not. */
        uint8_t gap = (uint8_t)(pose->counter - t->peer[i].counter);
        if (gap == 0u || gap > POSE_GAP_BACK) {
            /* A copy or an older pose (duplicated, overtaken, replayed): stamping it with
             * our receive time would put the peer back where it was. Refused while the
             * pose held is fresh; after that whatever comes is newer (a restarted sender
             * counts from 0 again). */
            if (now_us - t->peer[i].pose_us < tsc_peers_fresh_us(timing)) {
                t->stale_refused++;
                return;
            }
            gap = 0u;
        }
        t->peer[i].have_motion = gap >= 1u && gap <= POSE_GAP_MAX;
    }
    tsc_peer_t *p = &t->peer[i];
    tsc_safety_peer_t *q = &t->view[i];
    const float l = timing->lookahead_m;
    const float c = cosf(pose->theta_rad), s = sinf(pose->theta_rad);
    float vx = 0.0f, vy = 0.0f, omega = 0.0f;
    if (p->have_motion) {
        const float inv_dt = 1000.0f / (float)((uint8_t)(pose->counter - p->counter) * timing->pose_period_ms);
        vx = (pose->x_m - p->x_m) * inv_dt;
        vy = (pose->y_m - p->y_m) * inv_dt;
        omega = tsc_reg_wrap_rad(pose->theta_rad - p->theta_rad) * inv_dt;
    }
    q->moving = vx * vx + vy * vy > TSC_SAFETY_MOVING_M_S * TSC_SAFETY_MOVING_M_S;
    q->x_m = pose->x_m + l * c;
    q->y_m = pose->y_m + l * s;
    q->vx_m_s = vx - l * omega * s;
    q->vy_m_s = vy + l * omega * c;
    p->x_m = pose->x_m;
    p->y_m = pose->y_m;
    p->theta_rad = pose->theta_rad;
    p->counter = pose->counter;
    p->pose_us = now_us;
    q->t_us = (uint32_t)now_us;
}

void tsc_peers_on_status(tsc_peers_t *t, uint8_t node, uint8_t state, float radius_m)
{
    size_t i = find(t, node);
    if (i != TSC_PEERS_MAX) {
        t->peer[i].state = state;
        t->view[i].en_route = state == TSC_WIRE_STATE_TRACKING;
        t->view[i].radius_m = radius_m;
    }
}

void tsc_peers_on_heartbeat(tsc_peers_t *t, uint8_t node, uint8_t state, uint8_t profile,
                            float speed_m_s, const tsc_peers_timing_t *timing)
{
    size_t i = find(t, node);
    if (i != TSC_PEERS_MAX) {
        t->peer[i].state = state;
        t->view[i].en_route = state == TSC_WIRE_STATE_TRACKING;
        t->peer[i].profile = profile;
        set_speed(&t->peer[i], &t->view[i], speed_m_s, timing);
    }
}

void tsc_peers_forget(tsc_peers_t *t, uint8_t node)
{
    size_t i = find(t, node);
    if (i != TSC_PEERS_MAX) {
        remove_at(t, i);
    }
}

void tsc_peers_expire(tsc_peers_t *t, uint64_t now_us, const tsc_peers_timing_t *timing)
{
    uint64_t forget_us = (uint64_t)timing->forget_ms * 1000u;
    for (size_t i = t->count; i-- > 0u;) {
        if (now_us > t->peer[i].pose_us + forget_us) {
            remove_at(t, i);
        }
    }
}

uint32_t tsc_peers_fresh_us(const tsc_peers_timing_t *timing)
{
    return TSC_PEERS_FRESH_PERIODS * timing->pose_period_ms * 1000u;
}
