/* One simulated robot: the firmware's robot loop (tsc_robot_step: node + Kobuki driver) on a
 * simulated base (tsc_plant), joined by an in-memory port, in simulated time.
 *
 * The loop runs exactly the code a robot runs; only the port is memory: CAN frames are
 * queued for the robot (delivered at its next tick, at most tsc_node_rx_max per tick, as the
 * SIL port reads its socket) and collected from it; the base link carries the real Kobuki
 * byte stream both ways (base-control packets in, CoreSensors + Inertia feedback out).
 * Each tick at time t: tsc_robot_step(t) reads the feedback the plant produced up to t and
 * commands the base, then the plant advances one loop period under that command. The port
 * reports a healthy, error-active controller and never loses a base byte.
 *
 * Host simulation code: no heap, no I/O, deterministic. */
#ifndef TSC_SIM_RIG_H
#define TSC_SIM_RIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "robot/tsc_robot.h"
#include "sil/tsc_plant.h"
#include "sim/tsc_sim_err.h"

#define TSC_SIM_INBOX_MAX 256u   /* frames waiting for the robot (a socket's buffer) */
#define TSC_SIM_OUTBOX_MAX 64u   /* frames sent by the robot since the last take */

typedef struct {
    tsc_robot_t robot;
    tsc_plant_t plant;
    tsc_port_t port;
    tsc_can_frame_t inbox[TSC_SIM_INBOX_MAX];
    size_t in_head, in_len;
    tsc_can_frame_t outbox[TSC_SIM_OUTBOX_MAX];
    size_t out_len;
    uint32_t inbox_dropped;      /* frames refused: inbox full */
    uint32_t outbox_dropped;     /* frames the robot sent that did not fit (take more often) */
    uint64_t now_us;             /* time of the next tick */
    uint64_t ticks;
    double path_m;               /* ground-truth distance driven (sum of per-tick chords) */
} tsc_sim_rig_t;

/* Node configuration and plant configuration (each checked by its own module; the plant's
 * start pose is the true pose, the node's start_pose what odometry starts from). The first
 * tick is at t0_us. Returns 0, TSC_SIM_ENODE if the node refuses its configuration,
 * TSC_SIM_EPLANT if the plant refuses its. Cost O(1). */
int tsc_sim_rig_init(tsc_sim_rig_t *r, const tsc_node_config_t *node,
                     const tsc_plant_config_t *plant, uint64_t t0_us);

/* Queues a frame for the robot's next tick. Returns false (and counts it) when the inbox is
 * full. */
bool tsc_sim_rig_deliver(tsc_sim_rig_t *r, const tsc_can_frame_t *f);

/* One loop tick at r->now_us, then the plant advances one loop period (the node's current
 * loop period, so a TSC_CONFIG loop rate takes effect at once); now_us moves on by it.
 * Cost: one robot step plus period / substep plant sub-steps. */
void tsc_sim_rig_tick(tsc_sim_rig_t *r);

/* One loop period of the base alone: the controller does nothing (it is dead), the base runs
 * on its last command until its command timeout. */
void tsc_sim_rig_idle(tsc_sim_rig_t *r);

/* Moves up to cap of the frames the robot sent into buf (oldest first); returns the count. */
size_t tsc_sim_rig_take(tsc_sim_rig_t *r, tsc_can_frame_t *buf, size_t cap);

/* Ground truth of the base. */
tsc_plant_pose_t tsc_sim_rig_pose(const tsc_sim_rig_t *r);

#endif
