/* SocketCAN (raw socket) edge for Linux programs: the robot port's CAN side (port
 * callbacks below), and the one socket code of the host programs too (tsc-dispatch, the
 * fault-injecting bridge).
 *
 * Opens a CAN_RAW socket on an interface, non-blocking. TSC_CAN_LINUX_ROBOT sets kernel id
 * filters that pass only the frames a robot with this node id must see (standard data
 * frames only): its commands, every robot's TSC_POSE, TSC_STATUS and heartbeat (the
 * safety filter's neighbour table) and every node's TSC_AUTH, TSC_AUTH_CHALLENGE and
 * TSC_AUTH_SYNC (tsc_sec.h); the other modes pass every frame. Error frames are consumed
 * here: they keep the controller's error state, counters and bus-off count. TSC_CAN_LINUX_MONITOR also
 * delivers the socket's own transmissions (flagged) with the kernel's receive timestamps,
 * so a bus log holds exactly what went over the wire, in bus order. Every mode asks for the
 * socket's drop count (SO_RXQ_OVFL): frames the kernel threw away because the receive queue
 * was full, reported as can_rx_overruns.
 */
#ifndef TSC_CAN_LINUX_H
#define TSC_CAN_LINUX_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "core/tsc_types.h"
#include "tsc_codec.h"

typedef struct {
    int fd;
    uint8_t tx_errors;
    uint8_t rx_errors;
    uint8_t state;           /* TSC_WIRE_CAN_STATE_* */
    uint32_t bus_off_count;
    uint32_t error_frames;
    uint32_t rx_frames;
    uint32_t tx_frames;
    uint32_t tx_full;        /* sends refused with a full queue */
    uint32_t rx_dropped;     /* frames the kernel dropped for a full socket queue (SO_RXQ_OVFL) */
} tsc_can_linux_t;

typedef enum {
    /* A robot's frames: broadcasts, its own commands, node-0 configuration, every robot's
     * telemetry, authenticators, challenges and sync answers. */
    TSC_CAN_LINUX_ROBOT,
    TSC_CAN_LINUX_ALL,     /* every frame but its own transmissions */
    TSC_CAN_LINUX_MONITOR  /* every frame, its own transmissions included and flagged */
} tsc_can_linux_filter_t;

/* How a frame was received (tsc_can_linux_recv_meta). */
typedef struct {
    double wall_s;  /* CLOCK_REALTIME of reception: the kernel's stamp in MONITOR mode */
    bool own;       /* one of this socket's own transmissions (MONITOR mode) */
} tsc_can_linux_meta_t;

/* Opens ifname. Returns 0, or TSC_PORT_EIO (tsc_port.h) after writing a one-line reason
 * (naming the interface and the errno text) into err. */
int tsc_can_linux_open(tsc_can_linux_t *c, const char *ifname, uint8_t node_id,
                       tsc_can_linux_filter_t filter, char *err, size_t err_len);
void tsc_can_linux_close(tsc_can_linux_t *c);

/* Port callbacks (ctx is a tsc_can_linux_t). recv: 1 = *f written, 0 = nothing pending,
 * TSC_PORT_EIO (errno set) on a socket error. send: 0 = queued, TSC_PORT_EFULL = the
 * queue is full (try again later), TSC_PORT_EIO (errno set). */
int tsc_can_linux_recv(void *ctx, tsc_can_frame_t *f);
int tsc_can_linux_send(void *ctx, const tsc_can_frame_t *f);
void tsc_can_linux_health(void *ctx, tsc_health_t *h);

/* tsc_can_linux_recv, also telling when the frame was received and whether it is one of
 * this socket's own (meta may be NULL). */
int tsc_can_linux_recv_meta(tsc_can_linux_t *c, tsc_can_frame_t *f, tsc_can_linux_meta_t *meta);

/* Waits up to timeout_ms for a frame to become readable (for start-up checks only, never in
 * the loop). Returns 1 readable, 0 timeout, TSC_PORT_EIO (errno set) on error. */
int tsc_can_linux_wait(tsc_can_linux_t *c, int timeout_ms);

#endif
