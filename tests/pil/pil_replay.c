/* pil-replay TRACE OUT: runs the robot loop (firmware/robot: node + Kobuki driver) open loop
 * on a recorded input trace and writes what it sent. The same source is the host replay
 * (build/tests/pil-replay) and the Cortex-M4F image for QEMU's mps2-an386
 * (build/mcu/pil-replay-an386.elf, files over semihosting), so the two builds of the firmware
 * see identical inputs and their outputs can be compared (pil-compare). */
#include <stdio.h>

#include "pil_board.h"
#include "pil_port.h"
#include "pil_trace.h"

static int fail_at(const char *path, const pil_reader_t *r)
{
    fprintf(stderr, "pil-replay: %s:%u: %s\n", path, r->line_no, r->error);
    return 1;
}

static int replay(FILE *in, const char *in_path, FILE *out)
{
    pil_reader_t rd;
    uint8_t node_id;
    if (pil_reader_open(&rd, in, PIL_KIND_TRACE, &node_id) != 0) {
        return fail_at(in_path, &rd);
    }
    static tsc_robot_t robot;
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, node_id);
    if (tsc_robot_init(&robot, &cfg) != TSC_NODE_OK || pil_write_header(out, PIL_KIND_OUT, node_id) != 0) {
        fputs("pil-replay: cannot start the robot or write the output\n", stderr);
        return 1;
    }
    static pil_step_t step;
    static pil_out_t result;
    pil_port_t pp;
    tsc_port_t port = pil_port_replay(&pp);
    unsigned long steps = 0u, frames = 0u;
    size_t peak = 0u;
    int rc;
    while ((rc = pil_read_step(&rd, &step)) == 1) {
        pil_port_begin(&pp, &step, &result, step.now_us);
        pil_board_stack_paint();
        tsc_robot_step(&robot, &port, step.now_us);
        size_t used = pil_board_stack_peak();
        peak = used > peak ? used : peak;
        const char *why = pil_port_end(&pp, &robot);
        if (why != NULL) {
            fprintf(stderr, "pil-replay: %s:%u: %s\n", in_path, rd.line_no, why);
            return 1;
        }
        if (pil_write_out(out, &result) != 0) {
            fputs("pil-replay: cannot write the output\n", stderr);
            return 1;
        }
        steps++;
        frames += (unsigned long)result.n_tx;
    }
    if (rc < 0) {
        return fail_at(in_path, &rd);
    }
    printf("pil-replay on %s: %lu steps, %lu frames sent", pil_board_name(), steps, frames);
    if (peak > 0u) {
        printf(", tsc_robot_step stack peak %lu bytes%s", (unsigned long)peak,
               peak >= PIL_BOARD_STACK_WINDOW ? " (window full)" : "");
    }
    printf("\n");
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fputs("usage: pil-replay TRACE OUT\n", stderr);
        return 2;
    }
    FILE *in = fopen(argv[1], "r");
    if (in == NULL) {
        fprintf(stderr, "pil-replay: cannot open %s\n", argv[1]);
        return 1;
    }
    FILE *out = fopen(argv[2], "w");
    if (out == NULL) {
        fprintf(stderr, "pil-replay: cannot create %s\n", argv[2]);
        fclose(in);
        return 1;
    }
    int rc = replay(in, argv[1], out);
    fclose(in);
    if (fclose(out) != 0 && rc == 0) {
        fputs("pil-replay: cannot write the output\n", stderr);
        rc = 1;
    }
    return rc;
}
