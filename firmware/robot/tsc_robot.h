/* The robot loop body: one tick of node + Kobuki base driver over a port.
 *
 * Per tick: drain up to tsc_node_rx_max received frames, read and parse what the base sent
 * (at most TSC_ROBOT_BASE_READ_MAX bytes), step the node, send its frames, and, when a base
 * command is due, write the node's command as one Kobuki base-control packet. Shared by every
 * target's main (Linux SIL and Kobuki-on-serial, STM32); no OS calls, no heap, bounded work.
 *
 * The base side works as kobuki_core's driver does:
 *  - Commands: at most one base command per cmd_period_us (default 20 ms: 50 Hz, the rate
 *    kobuki_core sends at; a real Kobuki fails often above 150 Hz), whatever the loop rate.
 *  - Acceleration limiter (on by default): the sent twist moves towards the node's command at
 *    most accel (0.5 m/s^2, 3.5 rad/s^2) while its magnitude grows and decel (0.6 m/s^2,
 *    4.2 rad/s^2) while it shrinks, over the time since the last command sent: kobuki_core's
 *    AccelerationLimiter defaults. The node plans with less (TSC_NODE_KOBUKI_*), so the limiter
 *    only acts on steps the node does not shape: a start from rest, a stop (ESTOP, SAFE_STOP,
 *    base fault, arrival from the braking floor).
 *  - Identity: from the first tick it sends Request Extra (hardware, firmware, unique id) and
 *    Get Controller Gain with every base command until the base answered them, as kobuki_core
 *    does at start. A base that has not answered within TSC_ROBOT_IDENTIFY_TIMEOUT_US is
 *    reported SILENT (TSC_DIAG page BASE) and asked again every TSC_ROBOT_IDENTIFY_RETRY_US;
 *    nothing waits for the answer.
 * The ideal unicycle (profile UNICYCLE, a simulated base only) gets the node's command every
 * tick, unlimited, unless real_base is set: a real base always gets the Kobuki treatment.
 */
#ifndef TSC_ROBOT_H
#define TSC_ROBOT_H

#include <stdbool.h>
#include <stdint.h>

#include "core/tsc_node.h"
#include "kobuki/tsc_kobuki.h"
#include "port/tsc_port.h"

/* Base bytes read per tick: a Kobuki streams 87-byte packets at 50 Hz (4.35 kB/s); this is
 * 1.2 periods of the slowest loop (10 Hz), 12 of the default 100 Hz one. */
#define TSC_ROBOT_BASE_READ_MAX 512u
#define TSC_ROBOT_IDENTIFY_TIMEOUT_US 2000000u /* asking this long without an answer: SILENT */
#define TSC_ROBOT_IDENTIFY_RETRY_US 1000000u   /* then asked again this often */

typedef enum {
    TSC_ROBOT_OK = 0,
    TSC_ROBOT_EINVAL = -1  /* a base setting out of range (tsc_robot_set_base) */
} tsc_robot_err_t;

/* How the base is driven. */
typedef struct {
    uint32_t cmd_period_us;     /* at most one base command per period, 0..1000000 (20000) */
    bool limit_accel;           /* the acceleration limiter (true) */
    float accel_m_s2;           /* |v| growing (0.5) */
    float decel_m_s2;           /* |v| shrinking (0.6) */
    float alpha_rad_s2;         /* |omega| growing (3.5) */
    float alpha_decel_rad_s2;   /* |omega| shrinking (4.2) */
    bool real_base;             /* a real Kobuki: never the ideal-unicycle path (false) */
} tsc_robot_base_config_t;

/* The base's identity, as far as it answered. */
typedef struct {
    uint8_t info;               /* TSC_WIRE_BASE_INFO_ASKING, _IDENTIFIED or _SILENT */
    bool have_hardware, have_firmware, have_unique_id, have_controller;
    uint32_t hardware_version;  /* 0x00MMmmpp */
    uint32_t firmware_version;
    uint32_t unique_id[3];
    tsc_kobuki_controller_t controller;
    uint32_t requests_sent;     /* Request Extra packets written */
} tsc_robot_base_id_t;

typedef struct {
    tsc_node_t node;
    tsc_kobuki_parser_t parser;
    tsc_node_in_t in;
    tsc_node_out_t out;
    tsc_can_frame_t rx[TSC_NODE_RX_MAX];
    tsc_robot_base_config_t base_cfg;
    tsc_robot_base_id_t base_id;
    bool cmd_sent;            /* a base command went out (the times below are valid) */
    uint64_t cmd_sent_us;     /* when the last one went out */
    float cmd_v_m_s;          /* what it said, after the limiter */
    float cmd_omega_rad_s;
    bool asking;              /* identity requests go out with base commands */
    uint64_t ask_since_us;    /* first request of this round */
    uint32_t base_cmds;       /* base-control packets written */
    uint32_t loop_overruns;   /* the main counts late ticks here */
    uint32_t can_tx_dropped;  /* frames the port could not queue */
    uint32_t base_tx_short;   /* base packets the link did not take whole */
    uint32_t port_errors;     /* other port failures */
} tsc_robot_t;

/* The defaults above. */
void tsc_robot_base_config_default(tsc_robot_base_config_t *c);

/* Initialises node, parser and the base defaults. Returns TSC_NODE_OK, or the node's
 * TSC_NODE_E* reason cfg is refused (tsc_node_init; then *r must not be stepped). */
int tsc_robot_init(tsc_robot_t *r, const tsc_node_config_t *cfg);

/* Replaces the base settings (before the first step or at any time). Returns TSC_ROBOT_OK, or
 * TSC_ROBOT_EINVAL (settings unchanged) for a period beyond 1 s or a limit that is not a
 * positive finite number while the limiter is on. */
int tsc_robot_set_base(tsc_robot_t *r, const tsc_robot_base_config_t *c);

/* One tick at now_us (the node's time base, never going back). Cost: bounded by the limits
 * above: TSC_NODE_RX_MAX frames, TSC_ROBOT_BASE_READ_MAX base bytes, one node step, at most
 * three base packets. */
void tsc_robot_step(tsc_robot_t *r, const tsc_port_t *port, uint64_t now_us);

#endif
