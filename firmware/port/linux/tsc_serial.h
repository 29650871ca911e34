/* Linux serial edge for the Kobuki link: a tty opened raw at 115200 8N1, non-blocking, and a
 * pty pair so a simulated base (the plant) can sit behind the very same code path.
 *
 *   real base:  fd = tsc_serial_open("/dev/ttyUSB0", err, sizeof err);
 *   simulated:  tsc_serial_pty_open(&pty, ...);  the plant reads/writes pty.master_fd,
 *               the robot opens pty.slave_path with tsc_serial_open like a real port.
 *
 * Errors are TSC_PORT_EIO (port/tsc_port.h) with errno set to the cause; the functions that
 * take err also write a one-line message naming the operation and the path ("open
 * /dev/ttyUSB0: No such file or directory"). Nothing here blocks.
 */
#ifndef TSC_SERIAL_H
#define TSC_SERIAL_H

#include <stddef.h>
#include <stdint.h>

#include "port/tsc_port.h"

#define TSC_SERIAL_BAUD     115200
#define TSC_SERIAL_ERR_MAX  256   /* err buffer size that fits every message */
#define TSC_SERIAL_PATH_MAX 128

typedef struct {
    int master_fd;                      /* simulator side, non-blocking */
    int slave_hold_fd;                  /* kept open: the line stays raw, master never EIO */
    char slave_path[TSC_SERIAL_PATH_MAX]; /* the robot opens this with tsc_serial_open */
} tsc_serial_pty_t;

/* Opens path read/write, non-blocking, close-on-exec, not as controlling terminal, with
 * exclusive access (TIOCEXCL: a second open fails with EBUSY), raw mode (no echo, no line
 * editing, no signals, no CR/LF or XON/XOFF translation, no output processing), 8 data bits,
 * no parity, 1 stop bit, receiver on, modem lines ignored, no flow control, 115200 baud both
 * ways, and flushes stale input. Returns the fd (>= 0) or TSC_PORT_EIO with errno e.g. ENOENT
 * (no such device), EACCES (not in group dialout), EBUSY (in use), ENOTTY (not a terminal). */
int tsc_serial_open(const char *path, char *err, size_t err_cap);

/* Reads what is available now, up to cap bytes (at most INT_MAX). Returns the count (0:
 * nothing yet), or TSC_PORT_EIO with errno EIO if the line hung up (device unplugged, or for
 * a pty master: no slave open) or the read's errno. */
int tsc_serial_read(int fd, uint8_t *buf, size_t cap);

/* Writes up to n bytes (at most INT_MAX) without blocking. Returns the count written,
 * possibly fewer than n (0 when the output queue is full), or TSC_PORT_EIO (errno set). */
int tsc_serial_write(int fd, const uint8_t *buf, size_t n);

/* The tty driver's receive error counts (TIOCGICOUNT), cumulative as the driver keeps them. */
typedef struct {
    uint32_t overruns;  /* hardware overruns + tty buffer overruns: bytes lost */
    uint32_t errors;    /* framing + parity errors + breaks */
} tsc_serial_counts_t;

/* Reads the counts. Returns 0, or TSC_PORT_EIO with errno ENOTTY or EINVAL where the device
 * keeps none (a pty, some USB adapters); then *c is zeroed. */
int tsc_serial_counts(int fd, tsc_serial_counts_t *c);

/* Closes fd (ignores fd < 0). Returns 0 or TSC_PORT_EIO (errno set). */
int tsc_serial_close(int fd);

/* Creates a pty pair (posix_openpt): the master non-blocking, the slave line configured as
 * tsc_serial_open does (a pty has one set of line settings, the slave's) and held open by
 * the struct, so bytes pass unchanged both ways before and after the robot opens it.
 * Returns 0, or TSC_PORT_EIO (errno set) with err filled; on failure nothing stays open. */
int tsc_serial_pty_open(tsc_serial_pty_t *pty, char *err, size_t err_cap);

/* Closes both ends held by the struct. */
void tsc_serial_pty_close(tsc_serial_pty_t *pty);

#endif
