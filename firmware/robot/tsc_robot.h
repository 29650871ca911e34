/* The robot loop body: one tick of node + Kobuki base driver over a port.
 *
 * Per tick: drain up to tsc_node_rx_max received frames, read and parse what the base sent
 * (at most TSC_ROBOT_BASE_READ_MAX bytes), step the node, send its frames, write its base
 * command as one Kobuki base-control packet. Shared by every target's main (Linux SIL and
 * Kobuki-on-serial, STM32); no OS calls, no heap, bounded work.
 */
#ifndef TSC_ROBOT_H
#define TSC_ROBOT_H

#include <stdbool.h>
#include <stdint.h>

#include "core/tsc_node.h"
#include "kobuki/tsc_kobuki.h"
#include "port/tsc_port.h"

#define TSC_ROBOT_BASE_READ_MAX 512u  /* base bytes per tick: 5x a Kobuki's 50 Hz stream at 100 Hz */

typedef struct {
    tsc_node_t node;
    tsc_kobuki_parser_t parser;
    tsc_node_in_t in;
    tsc_node_out_t out;
    tsc_can_frame_t rx[TSC_NODE_RX_MAX];
    uint32_t loop_overruns;   /* the main counts late ticks here */
    uint32_t can_tx_dropped;  /* frames the port could not queue */
    uint32_t base_tx_short;   /* base commands the link did not take whole */
    uint32_t port_errors;     /* other port failures */
} tsc_robot_t;

/* Initialises node and parser. Returns TSC_WIRE_RESULT_OK or the reason cfg is refused. */
uint8_t tsc_robot_init(tsc_robot_t *r, const tsc_node_config_t *cfg);

/* One tick at now_us (the node's time base). Cost: bounded by the limits above. */
void tsc_robot_step(tsc_robot_t *r, const tsc_port_t *port, uint64_t now_us);

#endif
