/* Linux serial edge: see tsc_serial.h for the contract. */
#define _DEFAULT_SOURCE /* B115200, CRTSCTS, TIOCEXCL; implies POSIX 2008 */
#define _XOPEN_SOURCE 700 /* posix_openpt, grantpt, unlockpt, ptsname */
#include "port/linux/tsc_serial.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <linux/serial.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

/* Returns TSC_PORT_EIO with errno = errnum after writing "<op> <path>: <reason>" into err. */
static int fail(int errnum, const char *op, const char *path, char *err, size_t err_cap)
{
    if (err != NULL && err_cap > 0) {
        snprintf(err, err_cap, "%s %s: %s", op, path, strerror(errnum));
    }
    errno = errnum;
    return TSC_PORT_EIO;
}

/* Raw 115200 8N1, no flow control. VMIN 1 / VTIME 0 with O_NONBLOCK: "no data" is EAGAIN,
 * so a read of 0 can only mean hang-up. Returns 0, or TSC_PORT_EIO with errno set. */
static int configure_line(int fd)
{
    struct termios t;
    if (tcgetattr(fd, &t) != 0) {
        return TSC_PORT_EIO;
    }
    t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON |
                             IXOFF | IXANY | INPCK);
    t.c_oflag &= ~(tcflag_t)OPOST;
    t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB | CSTOPB | CRTSCTS);
    t.c_cflag |= CS8 | CREAD | CLOCAL;
    t.c_cc[VMIN] = 1;
    t.c_cc[VTIME] = 0;
    if (cfsetispeed(&t, B115200) != 0 || cfsetospeed(&t, B115200) != 0 ||
        tcsetattr(fd, TCSANOW, &t) != 0) {
        return TSC_PORT_EIO;
    }
    return 0;
}

int tsc_serial_open(const char *path, char *err, size_t err_cap)
{
    const int fd = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        return fail(errno, "open", path, err, err_cap);
    }
    if (!isatty(fd)) {
        close(fd);
        return fail(ENOTTY, "open", path, err, err_cap);
    }
    if (ioctl(fd, TIOCEXCL) != 0) {
        const int e = errno;
        close(fd);
        return fail(e, "lock (TIOCEXCL)", path, err, err_cap);
    }
    if (configure_line(fd) != 0 || tcflush(fd, TCIFLUSH) != 0) {
        const int e = errno;
        close(fd);
        return fail(e, "configure 115200 8N1 raw", path, err, err_cap);
    }
    return fd;
}

int tsc_serial_read(int fd, uint8_t *buf, size_t cap)
{
    cap = cap > (size_t)INT_MAX ? (size_t)INT_MAX : cap;
    for (;;) {
        const ssize_t n = read(fd, buf, cap);
        if (n > 0) {
            return (int)n;
        }
        if (n == 0) {
            if (cap == 0) {
                return 0;
            }
            errno = EIO;
            return TSC_PORT_EIO;
        }
        if (errno == EAGAIN || errno == EWOULDBLOCK) {
            return 0;
        }
        if (errno != EINTR) {
            return TSC_PORT_EIO;
        }
    }
}

int tsc_serial_write(int fd, const uint8_t *buf, size_t n)
{
    n = n > (size_t)INT_MAX ? (size_t)INT_MAX : n;
    for (;;) {
        const ssize_t w = write(fd, buf, n);
        if (w >= 0) {
            return (int)w;
        }
        if (errno == EAGAIN || errno == EWOULDBLOCK) {
            return 0;
        }
        if (errno != EINTR) {
            return TSC_PORT_EIO;
        }
    }
}

int tsc_serial_counts(int fd, tsc_serial_counts_t *c)
{
    struct serial_icounter_struct ic;
    memset(c, 0, sizeof *c);
    memset(&ic, 0, sizeof ic);
    if (ioctl(fd, TIOCGICOUNT, &ic) != 0) {
        return TSC_PORT_EIO;
    }
    c->overruns = (uint32_t)ic.overrun + (uint32_t)ic.buf_overrun;
    c->errors = (uint32_t)ic.frame + (uint32_t)ic.parity + (uint32_t)ic.brk;
    return 0;
}

int tsc_serial_close(int fd)
{
    if (fd < 0) {
        return 0;
    }
    return close(fd) == 0 ? 0 : TSC_PORT_EIO;
}

int tsc_serial_pty_open(tsc_serial_pty_t *pty, char *err, size_t err_cap)
{
    pty->master_fd = -1;
    pty->slave_hold_fd = -1;
    pty->slave_path[0] = '\0';
    const int m = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (m < 0) {
        return fail(errno, "posix_openpt", "/dev/ptmx", err, err_cap);
    }
    const char *name = NULL;
    errno = 0;
    if (grantpt(m) != 0 || unlockpt(m) != 0 || (name = ptsname(m)) == NULL ||
        strlen(name) >= sizeof pty->slave_path ||
        fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK) != 0) {
        const int e = errno != 0 ? errno : ENAMETOOLONG;
        close(m);
        return fail(e, "set up pty", "/dev/ptmx", err, err_cap);
    }
    strcpy(pty->slave_path, name);
    const int s = open(pty->slave_path, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (s < 0) {
        const int e = errno;
        close(m);
        return fail(e, "open", pty->slave_path, err, err_cap);
    }
    if (configure_line(s) != 0) {
        const int e = errno;
        close(s);
        close(m);
        return fail(e, "configure 115200 8N1 raw", pty->slave_path, err, err_cap);
    }
    pty->master_fd = m;
    pty->slave_hold_fd = s;
    return 0;
}

void tsc_serial_pty_close(tsc_serial_pty_t *pty)
{
    tsc_serial_close(pty->slave_hold_fd);
    tsc_serial_close(pty->master_fd);
    pty->slave_hold_fd = -1;
    pty->master_fd = -1;
}
