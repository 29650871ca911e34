/* Peer-avoidance safety filter (see tsc_safety.h for the contract). */
#include "core/tsc_safety.h"

#include <math.h>

#define EPS 1e-6f
#define SHARE_RECIPROCAL 0.5f
#define COS_TIE_CONE 0.8660254f /* cos(TSC_SAFETY_TIE_CONE_RAD) */
/* Yielding: the speed falls by this many times the breached fraction of the command, so
 * the yielding robot drops below the other's pace and falls behind it. */
#define TSC_SAFETY_YIELD_GAIN 3.0f
/* ... but to no less than this fraction of its speed: a robot stopped for a peer that
 * circles it would wait for ever. */
#define TSC_SAFETY_YIELD_MAX 0.6f

/* One half-plane n . y >= b in body coordinates y = (v, l omega), |n| = 1. */
typedef struct {
    float n1, n2;
    float b;
} half_plane_t;

static bool finite_all(const float *v, size_t n)
{
    for (size_t i = 0u; i < n; i++) {
        if (!isfinite(v[i])) {
            return false;
        }
    }
    return true;
}

int tsc_safety_validate(const tsc_safety_params_t *prm)
{
    const float v[] = {prm->radius_m, prm->margin_m, prm->min_separation_m, prm->lookahead_m,
                       prm->gamma_1_s, prm->omega_max_rad_s};
    if (!finite_all(v, sizeof v / sizeof v[0]) || prm->radius_m < TSC_SAFETY_RADIUS_MIN_M ||
        prm->radius_m > TSC_SAFETY_RADIUS_MAX_M || prm->margin_m < 0.0f ||
        prm->margin_m > TSC_SAFETY_MARGIN_MAX_M || prm->min_separation_m < 0.0f ||
        prm->min_separation_m > TSC_SAFETY_SEPARATION_MAX_M || prm->lookahead_m <= 0.0f ||
        prm->gamma_1_s <= 0.0f || prm->omega_max_rad_s <= 0.0f) {
        return TSC_SAFETY_EINVAL;
    }
    return TSC_SAFETY_OK;
}

float tsc_safety_separation_m(const tsc_safety_params_t *prm, float peer_radius_m)
{
    return prm->min_separation_m > 0.0f ? prm->min_separation_m
                                        : prm->radius_m + peer_radius_m + prm->margin_m;
}

static float clampf(float v, float lo, float hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* The box 0 <= y1 <= v_max, |y2| <= y2_max. */
typedef struct {
    float v_max;
    float y2_max;
} box_t;

/* Narrows [*lo, *hi] to the t with a t >= c (a line parameter against one half-plane).
 * Returns false when no t is left. */
static bool narrow(float a, float c, float *lo, float *hi)
{
    if (fabsf(a) < EPS) {
        return c <= EPS; /* parallel: all or nothing */
    }
    float t = c / a;
    if (a > 0.0f) {
        *lo = t > *lo ? t : *lo;
    } else {
        *hi = t < *hi ? t : *hi;
    }
    return *lo <= *hi;
}

/* The point of the line n_k . y = b_k closest to y0 that satisfies the box and the
 * half-planes before k. Returns false if there is none (numerical breakdown only). */
static bool solve_on_line(const half_plane_t *hp, size_t k, const box_t *box, float y01, float y02,
                          float *y1, float *y2)
{
    const half_plane_t *c = &hp[k];
    float q1 = c->b * c->n1, q2 = c->b * c->n2; /* the line's point nearest the origin */
    float d1 = -c->n2, d2 = c->n1;              /* its direction */
    float lo = -INFINITY, hi = INFINITY;
    bool ok = narrow(d1, -q1, &lo, &hi) && narrow(-d1, q1 - box->v_max, &lo, &hi) &&
              narrow(d2, -box->y2_max - q2, &lo, &hi) && narrow(-d2, q2 - box->y2_max, &lo, &hi);
    for (size_t j = 0u; ok && j < k; j++) {
        ok = narrow(hp[j].n1 * d1 + hp[j].n2 * d2, hp[j].b - (hp[j].n1 * q1 + hp[j].n2 * q2), &lo, &hi);
    }
    if (!ok) {
        return false;
    }
    float t = clampf(d1 * (y01 - q1) + d2 * (y02 - q2), lo, hi);
    *y1 = q1 + t * d1;
    *y2 = q2 + t * d2;
    return true;
}

static void stop(tsc_safety_out_t *out, float v_nom, float omega_nom)
{
    out->v_m_s = 0.0f;
    out->omega_rad_s = 0.0f;
    out->active = v_nom != 0.0f || omega_nom != 0.0f;
}

int tsc_safety_filter(const tsc_safety_params_t *prm, const tsc_safety_in_t *in, const tsc_safety_peer_t *peers,
                      size_t n, tsc_safety_out_t *out)
{
    const float v_nom_m_s = in->v_nom_m_s, omega_nom_rad_s = in->omega_nom_rad_s;
    out->binding = 0u;
    out->nearest_node = 0u;
    out->nearest_h_m = INFINITY;
    out->v_m_s = v_nom_m_s;
    out->omega_rad_s = omega_nom_rad_s;
    out->active = false;
    if (!isfinite(v_nom_m_s) || !isfinite(omega_nom_rad_s) || v_nom_m_s < 0.0f || !isfinite(in->v_m_s) ||
        !isfinite(in->omega_rad_s)) {
        stop(out, v_nom_m_s, omega_nom_rad_s);
        return TSC_SAFETY_EINVAL;
    }
    if (!prm->enabled) {
        return TSC_SAFETY_OK;
    }
    const float l = prm->lookahead_m, c = in->cos_theta, s = in->sin_theta;
    const box_t box = {v_nom_m_s, l * prm->omega_max_rad_s};
    float y01 = v_nom_m_s;
    float y02 = clampf(l * omega_nom_rad_s, -box.y2_max, box.y2_max);
    const float yc1 = in->v_m_s, yc2 = l * in->omega_rad_s; /* the current motion, body frame */
    const float px = in->pose.x_m + l * c, py = in->pose.y_m + l * s;
    /* |n . y| never exceeds these: within the box, now, and (per peer) the peer's motion */
    const float speed_cap = box.v_max + box.y2_max;
    const float current_cap = fabsf(yc1) + fabsf(yc2);
    const float y0_norm = sqrtf(y01 * y01 + y02 * y02);
    const float gamma = prm->gamma_1_s;
    half_plane_t hp[TSC_SAFETY_PEERS_MAX];
    size_t k = 0u;
    float bias1 = 0.0f, bias2 = 0.0f, yield = 0.0f;
    n = n < TSC_SAFETY_PEERS_MAX ? n : TSC_SAFETY_PEERS_MAX;
    for (size_t i = 0u; i < n; i++) {
        const tsc_safety_peer_t *q = &peers[i];
        const float sep = tsc_safety_separation_m(prm, q->radius_m) + 2.0f * l + q->grow_m;
        const float dx = px - (q->x_m + l * q->cos_theta), dy = py - (q->y_m + l * q->sin_theta);
        const float d2 = dx * dx + dy * dy;
        /* The peer's look-ahead point moves with its centre plus l omega across its heading. */
        const float qvx = q->shares ? q->vx_m_s - l * q->omega_rad_s * q->sin_theta : 0.0f;
        const float qvy = q->shares ? q->vy_m_s + l * q->omega_rad_s * q->cos_theta : 0.0f;
        const float share = q->shares ? SHARE_RECIPROCAL : 1.0f;
        const float motion_cap = q->shares ? SHARE_RECIPROCAL * (current_cap + fabsf(qvx) + fabsf(qvy)) : 0.0f;
        const float reach = sep + (speed_cap + motion_cap) / (share * gamma);
        if (d2 >= reach * reach) {
            continue; /* no command within the box can break this constraint */
        }
        const float d = sqrtf(d2);
        float nx = -c, ny = -s; /* look-ahead points on top of each other: back off */
        if (d > EPS) {
            nx = dx / d;
            ny = dy / d;
        }
        const float n1 = nx * c + ny * s, n2 = -nx * s + ny * c;
        const float h = d - sep;
        if (h < out->nearest_h_m) {
            out->nearest_h_m = h;
            out->nearest_node = q->node;
        }
        /* Our share of dh/dt >= -gamma h. A peer that runs this filter takes half of the change
         * the pair's current closing rate needs (reciprocal, as with velocity obstacles); we
         * take it all for one that does not (its motion is in grow_m). Never more than to stop
         * closing in: standing still always satisfies it. */
        const float h_pos = h > 0.0f ? h : 0.0f;
        float b = q->shares ? SHARE_RECIPROCAL * (n1 * yc1 + n2 * yc2 + nx * qvx + ny * qvy - gamma * h_pos)
                            : -gamma * h_pos;
        b = b < 0.0f ? b : 0.0f;
        hp[k++] = (half_plane_t){n1, n2, b};
        const float approach = -(n1 * y01 + n2 * y02); /* nominal speed into the peer */
        const float breach = b + approach;              /* b - n . y0 */
        if (breach > 0.0f && approach > 0.0f && y0_norm > EPS) {
            out->binding++;
            /* Right-hand rule: when the nominal motion relative to the peer's heads straight
             * at it (a collision course no projection would turn off), turn the approach to
             * the right (the tangent (-n2, n1) of the direction -n to the peer, rotated by
             * -90 degrees). A peer crossing ahead makes the relative motion pass behind it,
             * and the projection slides that way by itself. */
            const float r1 = y01 - (qvx * c + qvy * s), r2 = y02 - (-qvx * s + qvy * c);
            const float r_norm = sqrtf(r1 * r1 + r2 * r2);
            const float closing = -(n1 * r1 + n2 * r2);
            float cone = r_norm > EPS ? (closing / r_norm - COS_TIE_CONE) / (1.0f - COS_TIE_CONE) : 0.0f;
            cone = clampf(cone, 0.0f, 1.0f) * approach;
            bias1 += cone * -n2;
            bias2 += cone * n1;
            if (q->moving && q->node < prm->node_id) {
                float w = TSC_SAFETY_YIELD_GAIN * breach / y0_norm;
                yield = w > yield ? w : yield;
            }
        }
    }
    if (out->binding == 0u) {
        return TSC_SAFETY_OK;
    }
    y01 = y01 * (1.0f - clampf(yield, 0.0f, TSC_SAFETY_YIELD_MAX)) + bias1;
    y02 += bias2;
    float y1 = clampf(y01, 0.0f, box.v_max), y2 = clampf(y02, -box.y2_max, box.y2_max);
    for (size_t j = 0u; j < k; j++) {
        if (hp[j].n1 * y1 + hp[j].n2 * y2 >= hp[j].b - EPS) {
            continue;
        }
        if (!solve_on_line(hp, j, &box, y01, y02, &y1, &y2)) {
            stop(out, v_nom_m_s, omega_nom_rad_s);
            return TSC_SAFETY_ESOLVE;
        }
    }
    out->v_m_s = clampf(y1, 0.0f, box.v_max);
    out->omega_rad_s = clampf(y2, -box.y2_max, box.y2_max) / l;
    out->active = fabsf(out->v_m_s - v_nom_m_s) > EPS || fabsf(out->omega_rad_s - omega_nom_rad_s) > EPS;
    return TSC_SAFETY_OK;
}
