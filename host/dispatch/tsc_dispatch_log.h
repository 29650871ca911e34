/* What tsc-dispatch --log DIR writes, formatted from the core's record (no file handling:
 * the caller opens, renames and closes).
 *
 * summary.json (schema fixed: tools/tsc_tools/plot.py reads it; fields may be added, never
 * removed):
 *   {"scenario", "mode" ("direct"|"paper"), "method", "speedup",
 *    "clients": [[x, y, w], ...], "assignment": [robot id per client, input order],
 *    "robots": [{"id", "speed", "start": [x, y, theta], "final": [x, y, theta], "clients",
 *                "waypoints": [{"t", "epoch", "seq", "final", "x", "y"}, ...], ...}],
 *    "H": [[t_s, H_measured_s, H_planned_s], ...], "deployment_time_s",
 *    "events": [{"t", "type", "id" (int or null), "detail"}], ...}
 *   plus: "deployed", "H_final_s", "H_planned_s", "mean_arrival_s", "epochs", "epoch",
 *   "certificate" (the last plan's, null without one: {"lower_bound_s", "gap" (H planned over
 *   the bound, less 1), "proven_optimal", "improved", "iterations", "columns", "nodes",
 *   "time_s"}),
 *   "duration_s", "interface", "expected_robots", "tolerance_m", "bad_frames", and per robot
 *   "profile", "state", "role", "times_lost", "transmissions", "retransmissions", "nacks",
 *   "loop_overruns", "radius_m", "avoid_episodes", "avoid_s" (the robot's safety filter acted:
 *   runs of status periods with Avoiding set, and their total), "blocked_s";
 *   "min_separation_m" (closest centre distance of two robots, null before two poses) with
 *   "min_separation": {"t", "pair": [id, id], "contact_m" (r_a + r_b), "source": "measured
 *   poses" or "ground truth"}, and "contacts" (footprint contacts, null when unknown).
 *   Times are simulated seconds from the dispatcher's start; the
 *   assignment, "clients" counts and H_final_s are at the final measured poses of the robots
 *   of the last plan. deployment_time_s runs from the first waypoint sent to the fleet's
 *   arrival at its converged plan (when never deployed: to the end of the run, "deployed"
 *   false). Non-finite numbers are written as null.
 * trajectories.csv: header t,id,x,y,theta,state, one row per TSC_POSE received.
 * bus.log: candump -L lines "(sec.usec) IFACE ID#HEX", wall-clock stamps.
 */
#ifndef TSC_DISPATCH_LOG_H
#define TSC_DISPATCH_LOG_H

#include <stddef.h>
#include <stdio.h>

#include "dispatch/tsc_dispatch.h"

typedef struct {
    const char *scenario;
    const char *interface;
    double speedup;
    uint64_t now_us;       /* the caller's clock at the end of the run */
    const tsc_dispatch_closest_t *truth; /* the simulator's ground truth, or NULL: measured poses */
    long contacts;         /* footprint contacts (the simulator's), < 0: unknown */
} tsc_dispatch_log_meta_t;

/* Writes summary.json to f. Returns 0, TSC_DISPATCH_EIO if a write failed (ferror) or
 * TSC_DISPATCH_ENOMEM (nothing written). Cost O(n m + record). */
int tsc_dispatch_log_summary(FILE *f, const tsc_dispatch_t *d, const tsc_dispatch_log_meta_t *meta);

/* One candump -L line (with '\n') into buf; returns its length (truncated to size - 1). */
size_t tsc_dispatch_log_candump(char *buf, size_t size, double wall_s, const char *iface, const tsc_can_frame_t *f);

void tsc_dispatch_log_traj_header(FILE *f);
void tsc_dispatch_log_traj_row(FILE *f, const tsc_dispatch_row_t *row);

#endif
