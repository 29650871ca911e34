/* bxCAN (STM32F4 CAN1) implementation of the port's CAN side (port/tsc_port.h).
 *
 * Pins: CAN1_RX on PD0, CAN1_TX on PD1 (alternate function 9), to a 3.3 V transceiver.
 * Bit timing: 500 kbit/s from APB1 = 42 MHz: prescaler 6 (7 MHz time quantum), 1 + 11 + 2 =
 * 14 quanta per bit, sample point 85.7%, SJW 1.
 * Receive: hardware acceptance filters pass only standard data frames with the ids a robot
 * must see (the same set as the Linux port): in 16-bit identifier-list mode emergency stop,
 * host heartbeat, this node's pose fix, waypoint and configuration, broadcast configuration;
 * in 16-bit mask mode every node's TSC_POSE, TSC_STATUS, heartbeat, TSC_AUTH,
 * TSC_AUTH_CHALLENGE and TSC_AUTH_SYNC; all to FIFO 0, whose interrupt moves frames into a
 * software queue that tsc_bxcan_recv drains.
 * Transmit: a software queue feeding the three mailboxes from tsc_bxcan_send and the
 * mailbox-empty interrupt; mailboxes go out in request order (TXFP), so frames leave in the
 * order the node produced them. Automatic retransmission on.
 * Errors: TEC/REC and the error state (active, warning, passive, bus-off) are read from ESR
 * by tsc_bxcan_health; the controller leaves bus-off by itself (ABOM: after 128 x 11 recessive
 * bits) and the status-change interrupt counts every bus-off entry. While bus-off, frames pile
 * up in the queue and then are refused (TSC_PORT_EFULL), which the robot loop counts.
 * One instance (CAN1); the interrupt handlers find it through tsc_bxcan_init.
 */
#ifndef TSC_BXCAN_H
#define TSC_BXCAN_H

#include <stdint.h>

#include "core/tsc_types.h"
#include "tsc_codec.h"

#define TSC_BXCAN_BITRATE 500000u
#define TSC_BXCAN_RX_QUEUE 64u  /* power of two: two steps of frames at the node's 32 per step */
#define TSC_BXCAN_TX_QUEUE 64u  /* power of two: a whole step's output (TSC_NODE_TX_MAX) */

typedef struct {
    tsc_can_frame_t rx[TSC_BXCAN_RX_QUEUE];
    volatile uint32_t rx_head;  /* written by the receive interrupt */
    volatile uint32_t rx_tail;  /* written by tsc_bxcan_recv */
    tsc_can_frame_t tx[TSC_BXCAN_TX_QUEUE];
    uint32_t tx_head;           /* both tx indices change with interrupts masked */
    uint32_t tx_tail;
    volatile uint32_t bus_off_count;  /* bus-off entries since init */
    volatile uint32_t rx_overruns;    /* frames lost in the hardware FIFO */
    volatile uint32_t rx_dropped;     /* frames lost because the software queue was full */
    volatile uint32_t tx_failed;      /* mailbox requests that completed without success */
} tsc_bxcan_t;

typedef enum {
    TSC_BXCAN_OK = 0,
    TSC_BXCAN_EINIT = -1,  /* the controller did not enter initialisation mode (no clock?) */
    TSC_BXCAN_ENOBUS = -2  /* configured, but not yet synchronised (no 11 recessive bits seen);
                              it joins by itself once the bus is idle */
} tsc_bxcan_result_t;

/* Clocks, pins, bit timing, the acceptance filters for node_id (1..127), interrupts. Returns
 * TSC_BXCAN_OK, TSC_BXCAN_EINIT or TSC_BXCAN_ENOBUS (running, joins the bus by itself). */
int tsc_bxcan_init(tsc_bxcan_t *c, uint8_t node_id);

/* Port callbacks (ctx is the tsc_bxcan_t), non-blocking, O(1). */
int tsc_bxcan_recv(void *ctx, tsc_can_frame_t *f);
int tsc_bxcan_send(void *ctx, const tsc_can_frame_t *f);
void tsc_bxcan_health(void *ctx, tsc_health_t *h);

/* Interrupt handlers (vector table): CAN1 TX, RX0, SCE. */
void tsc_bxcan_tx_isr(void);
void tsc_bxcan_rx0_isr(void);
void tsc_bxcan_sce_isr(void);

#endif
