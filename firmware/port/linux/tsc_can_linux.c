/* SocketCAN raw-socket port (see tsc_can_linux.h). */
#include "port/linux/tsc_can_linux.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include "port/tsc_port.h"
#include "tsc_proto.h"

#ifndef SCM_TIMESTAMP
#define SCM_TIMESTAMP SO_TIMESTAMP /* same value; glibc hides the alias without _DEFAULT_SOURCE */
#endif
#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40 /* Linux >= 2.6.33: asm-generic/socket.h */
#endif
#ifndef MSG_CONFIRM
#define MSG_CONFIRM 0x800 /* Linux: set on frames this socket sent itself */
#endif

static void add_filter_mask(struct can_filter *f, size_t *n, uint32_t id, uint32_t id_mask)
{
    f[*n].can_id = id;
    f[*n].can_mask = id_mask | CAN_EFF_FLAG | CAN_RTR_FLAG; /* data frames only */
    (*n)++;
}

static void add_filter(struct can_filter *f, size_t *n, uint32_t id)
{
    add_filter_mask(f, n, id, CAN_SFF_MASK); /* exact id */
}

/* One message from every node: ids base..base+127 (bits 10..7 name the message). */
static void add_range(struct can_filter *f, size_t *n, uint32_t base)
{
    add_filter_mask(f, n, base, CAN_SFF_MASK & ~(uint32_t)TSC_CAN_NODE_MASK);
}

int tsc_can_linux_open(tsc_can_linux_t *c, const char *ifname, uint8_t node_id,
                       tsc_can_linux_filter_t filter, char *err, size_t err_len)
{
    memset(c, 0, sizeof *c);
    c->fd = -1;
    c->state = TSC_WIRE_CAN_STATE_ERROR_ACTIVE;
    if (strlen(ifname) >= IF_NAMESIZE) {
        snprintf(err, err_len, "CAN interface name '%s' is too long", ifname);
        return TSC_PORT_EIO;
    }
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        snprintf(err, err_len, "cannot open a CAN socket: %s (is SocketCAN available? try tools/vcan-run)",
                 strerror(errno));
        return TSC_PORT_EIO;
    }
    unsigned ifindex = if_nametoindex(ifname);
    if (ifindex == 0u) {
        snprintf(err, err_len, "CAN interface '%s': no such interface (%s)", ifname, strerror(errno));
        close(fd);
        return TSC_PORT_EIO;
    }
    struct can_filter filters[12];
    size_t n = 0;
    if (filter == TSC_CAN_LINUX_ROBOT) {
        add_filter(filters, &n, TSC_ESTOP_ID);
        add_filter(filters, &n, TSC_HOST_HEARTBEAT_ID);
        add_filter(filters, &n, TSC_POSE_FIX_ID + node_id);
        add_filter(filters, &n, TSC_WAYPOINT_ID + node_id);
        add_filter(filters, &n, TSC_CONFIG_ID + node_id);
        add_filter(filters, &n, TSC_CONFIG_ID + TSC_NODE_BROADCAST);
        /* the peers' telemetry, for the safety filter's neighbour table (and a robot with
         * our id among the heartbeats), and every node's authenticators, challenges and sync
         * answers (tsc_sec.h) */
        add_range(filters, &n, TSC_ROBOT_HEARTBEAT_ID);
        add_range(filters, &n, TSC_POSE_ID);
        add_range(filters, &n, TSC_STATUS_ID);
        add_range(filters, &n, TSC_AUTH_ID);
        add_range(filters, &n, TSC_AUTH_CHALLENGE_ID);
        add_range(filters, &n, TSC_AUTH_SYNC_ID);
        if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters, (socklen_t)(n * sizeof filters[0])) < 0) {
            snprintf(err, err_len, "CAN interface '%s': filters: %s", ifname, strerror(errno));
            close(fd);
            return TSC_PORT_EIO;
        }
    }
    can_err_mask_t err_mask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED |
                              CAN_ERR_BUSERROR;
    (void)setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask);
    int one = 1;
    if (setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one) < 0) {
        snprintf(err, err_len, "CAN interface '%s': SO_RXQ_OVFL: %s", ifname, strerror(errno));
        close(fd);
        return TSC_PORT_EIO;
    }
    if (filter == TSC_CAN_LINUX_MONITOR &&
        (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &one, sizeof one) < 0 ||
         setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &one, sizeof one) < 0)) {
        snprintf(err, err_len, "CAN interface '%s': socket options: %s", ifname, strerror(errno));
        close(fd);
        return TSC_PORT_EIO;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        snprintf(err, err_len, "CAN interface '%s': bind (is it a CAN interface, and up?): %s", ifname,
                 strerror(errno));
        close(fd);
        return TSC_PORT_EIO;
    }
    int flags = fcntl(fd, F_GETFL, 0);
    if (flags < 0 || fcntl(fd, F_SETFL, flags | O_NONBLOCK) < 0) {
        snprintf(err, err_len, "CAN interface '%s': non-blocking mode: %s", ifname, strerror(errno));
        close(fd);
        return TSC_PORT_EIO;
    }
    c->fd = fd;
    return 0;
}

void tsc_can_linux_close(tsc_can_linux_t *c)
{
    if (c->fd >= 0) {
        close(c->fd);
        c->fd = -1;
    }
}

/* Error frames: controller state, counters (CAN_ERR_CNT, where the driver reports them). */
static void on_error_frame(tsc_can_linux_t *c, const struct can_frame *cf)
{
    c->error_frames++;
    if (cf->can_id & CAN_ERR_BUSOFF) {
        c->state = TSC_WIRE_CAN_STATE_BUS_OFF;
        c->bus_off_count++;
    }
    if (cf->can_id & CAN_ERR_RESTARTED) {
        c->state = TSC_WIRE_CAN_STATE_ERROR_ACTIVE;
    }
    if ((cf->can_id & CAN_ERR_CRTL) && cf->len >= 2u) {
        uint8_t ctrl = cf->data[1];
        if (ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) {
            c->state = TSC_WIRE_CAN_STATE_ERROR_PASSIVE;
        } else if (ctrl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) {
            c->state = TSC_WIRE_CAN_STATE_ERROR_WARNING;
        } else if (ctrl & CAN_ERR_CRTL_ACTIVE) {
            c->state = TSC_WIRE_CAN_STATE_ERROR_ACTIVE;
        }
    }
#ifdef CAN_ERR_CNT
    if ((cf->can_id & CAN_ERR_CNT) && cf->len >= 8u) {
        c->tx_errors = cf->data[6];
        c->rx_errors = cf->data[7];
    }
#endif
}

static double realtime_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

/* The kernel's receive stamp (SO_TIMESTAMP), or -1 if the message carries none; the socket's
 * drop count (SO_RXQ_OVFL, cumulative) into c->rx_dropped. */
static double read_cmsgs(tsc_can_linux_t *c, struct msghdr *msg)
{
    double t = -1.0;
    for (struct cmsghdr *cm = CMSG_FIRSTHDR(msg); cm != NULL; cm = CMSG_NXTHDR(msg, cm)) {
        if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_TIMESTAMP) {
            struct timeval tv;
            memcpy(&tv, CMSG_DATA(cm), sizeof tv);
            t = (double)tv.tv_sec + (double)tv.tv_usec * 1e-6;
        } else if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SO_RXQ_OVFL) {
            uint32_t dropped;
            memcpy(&dropped, CMSG_DATA(cm), sizeof dropped);
            c->rx_dropped = dropped;
        }
    }
    return t;
}

int tsc_can_linux_recv_meta(tsc_can_linux_t *c, tsc_can_frame_t *f, tsc_can_linux_meta_t *meta)
{
    /* Bounded: error frames are consumed here, at most a handful per call. */
    for (int i = 0; i < 8; i++) {
        struct can_frame cf;
        struct iovec iov = {&cf, sizeof cf};
        union {
            char buf[CMSG_SPACE(sizeof(struct timeval)) + CMSG_SPACE(sizeof(uint32_t))];
            struct cmsghdr align;
        } ctl;
        struct msghdr msg;
        memset(&msg, 0, sizeof msg);
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = ctl.buf;
        msg.msg_controllen = sizeof ctl.buf;
        ssize_t n = recvmsg(c->fd, &msg, 0);
        if (n < 0) {
            return (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) ? 0 : TSC_PORT_EIO;
        }
        const double t = read_cmsgs(c, &msg);
        if ((size_t)n != sizeof cf) {
            continue;
        }
        if (cf.can_id & CAN_ERR_FLAG) {
            on_error_frame(c, &cf);
            continue;
        }
        c->rx_frames++;
        f->flags = (uint8_t)(((cf.can_id & CAN_EFF_FLAG) ? TSC_CAN_FLAG_EXT : 0u) |
                             ((cf.can_id & CAN_RTR_FLAG) ? TSC_CAN_FLAG_RTR : 0u));
        f->id = cf.can_id & ((cf.can_id & CAN_EFF_FLAG) ? CAN_EFF_MASK : CAN_SFF_MASK);
        f->dlc = cf.len > TSC_CAN_MAX_DLC ? TSC_CAN_MAX_DLC : cf.len;
        memcpy(f->data, cf.data, TSC_CAN_MAX_DLC);
        if (meta != NULL) {
            meta->wall_s = t >= 0.0 ? t : realtime_s();
            meta->own = (msg.msg_flags & MSG_CONFIRM) != 0;
        }
        return 1;
    }
    return 0;
}

int tsc_can_linux_recv(void *ctx, tsc_can_frame_t *f)
{
    return tsc_can_linux_recv_meta(ctx, f, NULL);
}

int tsc_can_linux_send(void *ctx, const tsc_can_frame_t *f)
{
    tsc_can_linux_t *c = ctx;
    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = f->id & CAN_SFF_MASK;
    cf.len = f->dlc > TSC_CAN_MAX_DLC ? TSC_CAN_MAX_DLC : f->dlc;
    memcpy(cf.data, f->data, cf.len);
    ssize_t n = write(c->fd, &cf, sizeof cf);
    if (n == (ssize_t)sizeof cf) {
        c->tx_frames++;
        return 0;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS || errno == EINTR)) {
        c->tx_full++;
        return TSC_PORT_EFULL;
    }
    return TSC_PORT_EIO;
}

void tsc_can_linux_health(void *ctx, tsc_health_t *h)
{
    const tsc_can_linux_t *c = ctx;
    h->can_tx_errors = c->tx_errors;
    h->can_rx_errors = c->rx_errors;
    h->can_state = c->state;
    h->bus_off_count = c->bus_off_count;
    h->can_rx_overruns = c->rx_dropped;
}

int tsc_can_linux_wait(tsc_can_linux_t *c, int timeout_ms)
{
    struct pollfd p = {.fd = c->fd, .events = POLLIN, .revents = 0};
    int rc = poll(&p, 1, timeout_ms);
    return rc < 0 ? TSC_PORT_EIO : (rc > 0 ? 1 : 0);
}
