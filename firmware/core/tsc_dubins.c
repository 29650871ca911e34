/* Relaxed Dubins distance (closed form in firmware/core/README.md). After mirroring the point to the
 * left (y >= 0) the shortest path is a left turn then a straight line (CS) when the point is
 * outside the left turning circle, else a right turn then a left turn (CC). */
#include "core/tsc_dubins.h"

#include <math.h>

#define PI_F 3.14159265f
#define TAU_F 6.28318531f
/* A point dead ahead gives phi = 0 or, after rounding, just below 2 pi: treat the latter as 0.
 * A true phi that close to 2 pi needs a point within r_min * 1e-4 of the vehicle. */
#define PHI_WRAP_EPS_RAD 1e-4f

static float clamp_unit(float c)
{
    return fminf(1.0f, fmaxf(-1.0f, c));
}

/* Left turn by phi, then the tangent to the point; d2 = squared distance to the circle centre. */
static float length_cs(float x, float y, float r, float d2)
{
    const float d = sqrtf(d2);
    float phi = atan2f(y - r, x) + 0.5f * PI_F - acosf(clamp_unit(r / d));
    if (phi < 0.0f) {
        phi += TAU_F;
    }
    if (phi > TAU_F - PHI_WRAP_EPS_RAD) {
        phi = 0.0f;
    }
    return r * phi + sqrtf(fmaxf(d2 - r * r, 0.0f));
}

/* Right turn by t1, then a left arc t2 (> pi) ending on the point. */
static float length_cc(float x, float y, float r)
{
    const float g = sqrtf(x * x + (y + r) * (y + r));
    float t1 = atan2f(x, y + r) + acosf(clamp_unit((3.0f * r * r + g * g) / (4.0f * r * g)));
    if (t1 < 0.0f) {
        t1 += TAU_F;
    }
    const float t2 = TAU_F - acosf(clamp_unit((5.0f * r * r - g * g) / (4.0f * r * r)));
    return r * (t1 + t2);
}

float tsc_dubins_length_m(float x_m, float y_m, float r_min_m)
{
    const float y = fabsf(y_m);
    const float r = r_min_m;
    if (r <= 0.0f) {
        return sqrtf(x_m * x_m + y * y);
    }
    const float d2 = x_m * x_m + (y - r) * (y - r);
    if (d2 >= r * r) {
        return length_cs(x_m, y, r, d2);
    }
    return length_cc(x_m, y, r);
}

float tsc_dubins_pose_to_point_m(const tsc_pose_t *pose, tsc_point_t target, float r_min_m)
{
    const float dx = target.x_m - pose->x_m;
    const float dy = target.y_m - pose->y_m;
    const float c = cosf(pose->theta_rad);
    const float s = sinf(pose->theta_rad);
    return tsc_dubins_length_m(c * dx + s * dy, c * dy - s * dx, r_min_m);
}
