/* Linux serial edge: raw byte transparency both ways over a pty, line settings, errors, and
 * the plant-on-a-pty mode carrying real Kobuki traffic. */
#define _DEFAULT_SOURCE /* B115200, CRTSCTS */
#include <check.h>
#include <errno.h>
#include <poll.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include "kobuki/tsc_kobuki.h"
#include "port/linux/tsc_serial.h"
#include "sil/tsc_plant.h"
#include "tsc_check.h"

/* Reads from fd until want bytes arrived or 2 s passed without progress. */
static size_t read_all(int fd, uint8_t *buf, size_t want)
{
    size_t got = 0;
    while (got < want) {
        struct pollfd pfd = {.fd = fd, .events = POLLIN};
        if (poll(&pfd, 1, 2000) <= 0) {
            break;
        }
        const int n = tsc_serial_read(fd, buf + got, want - got);
        ck_assert_int_ge(n, 0);
        got += (size_t)n;
    }
    return got;
}

static void write_all(int fd, const uint8_t *buf, size_t n)
{
    size_t done = 0;
    while (done < n) {
        const int w = tsc_serial_write(fd, buf + done, n - done);
        ck_assert_int_ge(w, 0);
        done += (size_t)w;
    }
}

static tsc_serial_pty_t pty;
static int robot_fd = -1;
static char err[TSC_SERIAL_ERR_MAX];

static void open_pair(void)
{
    ck_assert_msg(tsc_serial_pty_open(&pty, err, sizeof err) == 0, "%s", err);
    robot_fd = tsc_serial_open(pty.slave_path, err, sizeof err);
    ck_assert_msg(robot_fd >= 0, "%s", err);
}

static void close_pair(void)
{
    tsc_serial_close(robot_fd);
    robot_fd = -1;
    tsc_serial_pty_close(&pty);
}

START_TEST(every_byte_value_passes_both_ways)
{
    open_pair();
    /* all 256 values, twice: CR, LF, ^C, ^S/^Q, DEL and 0xFF would be eaten or translated by
     * a cooked line */
    uint8_t out[512], in[512];
    for (size_t i = 0; i < sizeof out; i++) {
        out[i] = (uint8_t)(i * 7u + 3u);
    }
    write_all(pty.master_fd, out, sizeof out);
    ck_assert_uint_eq(read_all(robot_fd, in, sizeof in), sizeof in);
    ck_assert_mem_eq(in, out, sizeof out);

    for (size_t i = 0; i < sizeof out; i++) {
        out[i] = (uint8_t)(255u - i);
    }
    write_all(robot_fd, out, sizeof out);
    ck_assert_uint_eq(read_all(pty.master_fd, in, sizeof in), sizeof in);
    ck_assert_mem_eq(in, out, sizeof out);
    /* nothing echoed back to the writer */
    ck_assert_int_eq(tsc_serial_read(robot_fd, in, sizeof in), 0);
    close_pair();
}
END_TEST

START_TEST(reads_do_not_block)
{
    open_pair();
    uint8_t b[16];
    ck_assert_int_eq(tsc_serial_read(robot_fd, b, sizeof b), 0);
    ck_assert_int_eq(tsc_serial_read(pty.master_fd, b, sizeof b), 0);
    close_pair();
}
END_TEST

START_TEST(line_is_raw_115200_8n1)
{
    open_pair();
    struct termios t;
    ck_assert_int_eq(tcgetattr(robot_fd, &t), 0);
    ck_assert_uint_eq(cfgetispeed(&t), B115200);
    ck_assert_uint_eq(cfgetospeed(&t), B115200);
    ck_assert_uint_eq(t.c_cflag & CSIZE, CS8);
    ck_assert_uint_eq(t.c_cflag & (PARENB | CSTOPB | CRTSCTS), 0);
    ck_assert_uint_eq(t.c_lflag & (ICANON | ECHO | ISIG | IEXTEN), 0);
    ck_assert_uint_eq(t.c_iflag & (ICRNL | IXON | ISTRIP), 0);
    ck_assert_uint_eq(t.c_oflag & OPOST, 0);
    /* exclusive: a second robot on the same line is refused (root bypasses TIOCEXCL, so
     * read the flag back as well) */
    int excl = 0;
    ck_assert_int_eq(ioctl(robot_fd, TIOCGEXCL, &excl), 0);
    ck_assert_int_eq(excl, 1);
    if (geteuid() != 0) {
        ck_assert_int_eq(tsc_serial_open(pty.slave_path, err, sizeof err), TSC_PORT_EIO);
        ck_assert_int_eq(errno, EBUSY);
        ck_assert_ptr_nonnull(strstr(err, pty.slave_path));
    }
    close_pair();
}
END_TEST

START_TEST(clear_errors)
{
    ck_assert_int_eq(tsc_serial_open("/nonexistent/ttyUSB9", err, sizeof err), TSC_PORT_EIO);
    ck_assert_int_eq(errno, ENOENT);
    ck_assert_str_eq(err, "open /nonexistent/ttyUSB9: No such file or directory");
    ck_assert_int_eq(tsc_serial_open("/dev/null", err, sizeof err), TSC_PORT_EIO);
    ck_assert_int_eq(errno, ENOTTY);
    ck_assert_ptr_nonnull(strstr(err, "/dev/null"));
    /* a short buffer is truncated, not overrun */
    char tiny[8];
    ck_assert_int_eq(tsc_serial_open("/nonexistent/ttyUSB9", tiny, sizeof tiny), TSC_PORT_EIO);
    ck_assert_int_eq(errno, ENOENT);
    ck_assert_uint_eq(strlen(tiny), sizeof tiny - 1);
}
END_TEST

/* A pty keeps no error counts: a clear refusal and zeros, never garbage. A real UART's counts
 * (an FTDI adapter's, say) cannot be made here. */
START_TEST(counts_refused_where_the_device_has_none)
{
    open_pair();
    tsc_serial_counts_t c = {123u, 456u};
    const int rc = tsc_serial_counts(robot_fd, &c);
    const int e = errno;
    ck_assert_int_eq(rc, TSC_PORT_EIO);
    ck_assert_msg(e == ENOTTY || e == EINVAL, "errno %d", e);
    ck_assert_uint_eq(c.overruns, 0u);
    ck_assert_uint_eq(c.errors, 0u);
    close_pair();
    ck_assert_int_eq(tsc_serial_counts(-1, &c), TSC_PORT_EIO);
    ck_assert_int_eq(errno, EBADF);
}
END_TEST

START_TEST(hangup_is_reported)
{
    open_pair();
    tsc_serial_close(pty.slave_hold_fd);
    pty.slave_hold_fd = -1;
    tsc_serial_close(robot_fd);
    robot_fd = -1;
    uint8_t b[4];
    /* no slave open any more: the master side sees the hang-up */
    ck_assert_int_eq(tsc_serial_read(pty.master_fd, b, sizeof b), TSC_PORT_EIO);
    ck_assert_int_eq(errno, EIO);
    close_pair();
}
END_TEST

static tsc_plant_t plant;

START_TEST(plant_on_a_pty)
{
    /* the robot side writes base control to the slave; the plant behind the master moves
     * and streams feedback that the robot side parses */
    open_pair();
    tsc_plant_config_t cfg;
    tsc_plant_config_default(&cfg, TSC_PROFILE_UNICYCLE);
    ck_assert_int_eq(tsc_plant_init(&plant, &cfg), TSC_PLANT_OK);
    tsc_kobuki_parser_t parser;
    tsc_kobuki_parser_init(&parser);
    size_t packets = 0;
    uint16_t last_left = 0;
    for (int i = 0; i < 50; i++) { /* 1 s at 50 Hz */
        uint8_t cmd[TSC_KOBUKI_BASE_CONTROL_PACKET_LEN], buf[256];
        const tsc_kobuki_base_control_t c = {250, 0};
        write_all(robot_fd, cmd, (size_t)tsc_kobuki_encode_base_control(&c, cmd, sizeof cmd));
        ck_assert_uint_eq(read_all(pty.master_fd, buf, sizeof cmd), sizeof cmd);
        tsc_plant_rx(&plant, buf, sizeof cmd);
        tsc_plant_step(&plant, 0.02);
        const size_t n = tsc_plant_tx(&plant, buf, sizeof buf);
        write_all(pty.master_fd, buf, n);
        const size_t got = read_all(robot_fd, buf, n);
        ck_assert_uint_eq(got, n);
        size_t off = 0, used;
        tsc_kobuki_feedback_t fb;
        while (tsc_kobuki_parse_feedback(&parser, buf + off, got - off, &used, &fb)) {
            off += used;
            last_left = fb.core.left_encoder;
            packets++;
        }
    }
    ck_assert_uint_eq(packets, 51); /* t = 0 .. 1.0 s */
    ck_assert_uint_eq(parser.stats.bytes_dropped, 0);
    ck_assert_double_eq_tol(tsc_plant_pose(&plant).x_m, 0.25, 1e-6);
    /* 0.25 m of wheel travel, in ticks */
    ck_assert_int_eq(last_left, (int)(0.25 / (0.002436916871363930 * 0.035)));
    close_pair();
}
END_TEST

static Suite *serial_suite(void)
{
    Suite *s = suite_create("serial");
    TCase *tc = tcase_create("pty");
    tcase_add_test(tc, every_byte_value_passes_both_ways);
    tcase_add_test(tc, reads_do_not_block);
    tcase_add_test(tc, line_is_raw_115200_8n1);
    tcase_add_test(tc, clear_errors);
    tcase_add_test(tc, hangup_is_reported);
    tcase_add_test(tc, counts_refused_where_the_device_has_none);
    tcase_add_test(tc, plant_on_a_pty);
    suite_add_tcase(s, tc);
    return s;
}

int main(void)
{
    return tsc_check_run(serial_suite());
}
