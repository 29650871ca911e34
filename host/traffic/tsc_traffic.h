/* Traffic planning for one deployment step: separated targets and conflict-free paths.
 *
 * The robots' safety filter (firmware/core/tsc_safety.h) keeps them apart, but it is
 * myopic: two robots whose straight paths cross at the same time end up dodging each other
 * around the field. Given where every robot stands and where the plan sends it, this module
 *  1. separates the targets: two targets closer than D_ij + target_clearance (or a target
 *     that close to a robot that stays put: one out of the plan, lost, stopped) are pushed
 *     apart along the line joining them, symmetrically, until none is; the least change of
 *     the plan that leaves every target reachable;
 *  2. predicts each robot's path (turn at its limit towards the leg, then straight, at its
 *     cruise speed; a Kobuki ramps up at 0.3 m/s^2 and brakes at 0.25 m/s^2 into its target
 *     as the node does) and every pair's distance over time, and repairs the earliest
 *     conflict (two predicted centres closer than D_ij + path_clearance) by the cheapest
 *     of: holding one of the two robots at its start for longer (a staggered start), or
 *     sending it through a via point that passes the other on the right of its path, at the
 *     clearance. Cheapest: the lowest predicted makespan (last arrival); ties go to holding
 *     or detouring the robot with the higher node id. Repeated until no conflict is left or
 *     max_repairs; a conflict that neither remedy removes is left to the filter and reported.
 * Pairs that start closer than their clearance only have to keep the distance they start at.
 *
 * Host code: double, heap (one allocation per call, freed before return), no I/O.
 * Cost: O(m^2 K) per repair for m robots and K = horizon / dt samples, at most max_repairs
 * repairs, each trying O(delay_max / delay_step) delays on one pair.
 */
#ifndef TSC_TRAFFIC_H
#define TSC_TRAFFIC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef enum {
    TSC_TRAFFIC_OK = 0,
    TSC_TRAFFIC_EINVAL = -1,   /* a setting or a robot out of range */
    TSC_TRAFFIC_ENOMEM = -2    /* the planner's work buffer could not be allocated */
} tsc_traffic_status_t;

typedef struct {
    double margin_m;           /* D_ij = r_i + r_j + margin_m ... */
    double separation_m;       /* ... or this between centres when > 0 */
    double target_clearance_m; /* beyond D_ij between targets */
    double path_clearance_m;   /* beyond D_ij between predicted paths */
    double dt_s;               /* prediction step */
    double horizon_s;          /* prediction length */
    double delay_step_s;       /* staggered starts in steps of this */
    double delay_max_s;
    unsigned max_repairs;
} tsc_traffic_config_t;

typedef struct {
    uint8_t node;
    bool moves;                /* in the plan, with a target; false: stays where it stands */
    bool kobuki;               /* ramps and brakes like a Kobuki; else the ideal unicycle */
    double x_m, y_m, theta_rad;
    double speed_m_s;          /* > 0 for a robot that moves */
    double omega_max_rad_s;    /* > 0 for a robot that moves */
    double radius_m;           /* > 0 */
    double grow_m;             /* >= 0: uncertainty of a robot that stays (a silent one) */
    double tx_m, ty_m;         /* target (moves) */
} tsc_traffic_robot_t;

typedef enum {
    TSC_TRAFFIC_TARGET = 0,    /* the target was moved (value: by how far, m) */
    TSC_TRAFFIC_DELAY,         /* the start was held (value: for how long, s) */
    TSC_TRAFFIC_DETOUR,        /* a via point was added (at x, y) */
    TSC_TRAFFIC_UNRESOLVED     /* a predicted conflict is left to the robots' filters */
} tsc_traffic_kind_t;

typedef struct {
    tsc_traffic_kind_t kind;
    uint8_t node;              /* the robot changed */
    uint8_t other;             /* the robot it made way for (0: several, or a target pair) */
    double t_s;                /* predicted time of the conflict (DELAY, DETOUR, UNRESOLVED) */
    double x_m, y_m;           /* where: new target, via point, or the conflict */
    double value;
} tsc_traffic_intervention_t;

/* What to send a robot that moves. */
typedef struct {
    double tx_m, ty_m;         /* target (possibly moved) */
    double delay_s;            /* hold the waypoints this long */
    bool via;                  /* first go through (vx_m, vy_m), not stopping there */
    double vx_m, vy_m;
    double arrival_s;          /* predicted arrival, from now */
} tsc_traffic_plan_t;

/* Defaults: margin 0.05 m, separation from the footprints, target clearance 0.15 m and path
 * clearance 0.15 m (twice the filter's 0.05 m look-ahead, plus the prediction error), 0.1 s
 * steps over 120 s, delays in 0.5 s steps up to 30 s, 32 repairs. */
void tsc_traffic_config_default(tsc_traffic_config_t *cfg);

/* The separation two robots of radii r_a, r_b must keep. */
double tsc_traffic_separation_m(const tsc_traffic_config_t *cfg, double r_a, double r_b);

/* Step 1 only: moves the targets of the robots that move (in robots[], which is updated)
 * apart. Returns the number of targets moved, or TSC_TRAFFIC_EINVAL. Cost O(m^2) per round,
 * at most 64 rounds. */
int tsc_traffic_separate(const tsc_traffic_config_t *cfg, tsc_traffic_robot_t *robots, size_t m);

/* Steps 1 and 2 for m robots (1..255). plans[i] is written for every robot that moves
 * (others: zeroed); interventions go to iv[0..*n_iv) (at most iv_cap; the rest are counted
 * in *n_iv beyond iv_cap, but not written). Returns TSC_TRAFFIC_OK, _EINVAL or _ENOMEM
 * (then plans hold the separated targets with no delay and no via). */
int tsc_traffic_plan(const tsc_traffic_config_t *cfg, const tsc_traffic_robot_t *robots, size_t m,
                     tsc_traffic_plan_t *plans, tsc_traffic_intervention_t *iv, size_t iv_cap, size_t *n_iv);

const char *tsc_traffic_kind_name(tsc_traffic_kind_t kind);

#endif
