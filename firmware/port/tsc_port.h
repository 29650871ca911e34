/* The port contract: what a target (Linux SocketCAN, STM32 bxCAN/USART, a test rig) provides
 * to the robot loop (firmware/robot). Every call is non-blocking and bounded; the target owns
 * sockets, peripherals, interrupts and buffers. The loop's timing (a tick every loop period)
 * is the target's main's job, not part of this contract.
 *
 * Error codes are negative; 0 means "nothing" (no frame, no byte), positive counts.
 */
#ifndef TSC_PORT_H
#define TSC_PORT_H

#include <stddef.h>
#include <stdint.h>

#include "core/tsc_types.h"
#include "tsc_codec.h"

enum {
    TSC_PORT_EFULL = -1, /* transmit queue full: the frame was dropped */
    TSC_PORT_EIO = -2    /* the device failed (details are the target's to report) */
};

typedef struct {
    void *can_ctx;
    /* Takes one received frame: 1 = *f written, 0 = none pending, < 0 error.
     * Error frames are the target's own business (they update its health figures). */
    int (*can_recv)(void *can_ctx, tsc_can_frame_t *f);
    /* Queues one frame: 0 = queued, TSC_PORT_EFULL = dropped, < 0 other error. */
    int (*can_send)(void *can_ctx, const tsc_can_frame_t *f);
    /* Fills the can_* fields of *h (error counters, state, bus-off recoveries, frames lost on
     * receive). */
    void (*can_health)(void *can_ctx, tsc_health_t *h);

    void *base_ctx;
    /* Reads up to cap bytes from the base link: count (0 = none), < 0 error. */
    int (*base_read)(void *base_ctx, uint8_t *buf, size_t cap);
    /* Writes up to n bytes to the base link: count accepted, < 0 error. */
    int (*base_write)(void *base_ctx, const uint8_t *buf, size_t n);
    /* Fills the base_rx_* fields of *h (receive overruns and line errors since start); NULL
     * where the link has none (an in-process pipe). */
    void (*base_health)(void *base_ctx, tsc_health_t *h);
} tsc_port_t;

#endif
