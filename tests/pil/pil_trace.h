/* PIL trace files: the inputs of a robot run, step by step, and the outputs it produced.
 *
 * Text, one record per line, fields separated by one space, integers in decimal unless
 * marked hex; identical bytes on every machine (no floating-point formatting):
 *
 *   input trace (written by pil-gen, read by the replays)
 *     tsc-pil-trace 1 <node_id>
 *     S <now_us> <n_rx> <n_base> <can_tx_errors> <can_rx_errors> <can_state> <bus_off_count>
 *     F <id hex> <flags hex> <dlc> <data hex, 2*dlc digits or ->      n_rx times
 *     B <base bytes hex>                                             if n_base > 0
 *
 *   output (written by pil-gen for the closed-loop run and by every replay)
 *     tsc-pil-out 1 <node_id>
 *     S <now_us> <n_tx> <v_m_s float bits hex> <omega_rad_s float bits hex> <n_base>
 *     F ...                                                          n_tx times
 *     B <base bytes hex>                                             if n_base > 0
 *
 * An S record opens a step; the F and B records that follow belong to it. Floats travel as
 * their IEEE-754 bit patterns so that a comparison can be exact. Used by host programs and by
 * the Cortex-M4 image (newlib-nano stdio over semihosting), so it avoids printf entirely.
 */
#ifndef PIL_TRACE_H
#define PIL_TRACE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "core/tsc_node.h"
#include "robot/tsc_robot.h"

#define PIL_TRACE_MAGIC "tsc-pil-trace 1"
#define PIL_OUT_MAGIC "tsc-pil-out 1"
#define PIL_BASE_IN_MAX TSC_ROBOT_BASE_READ_MAX  /* base bytes one step can read */
#define PIL_BASE_OUT_MAX 64u                     /* base bytes one step may write */
#define PIL_LINE_MAX (2u * PIL_BASE_IN_MAX + 16u)

/* Inputs of one step. */
typedef struct {
    uint64_t now_us;
    size_t n_rx;
    tsc_can_frame_t rx[TSC_NODE_RX_MAX];
    size_t n_base;
    uint8_t base[PIL_BASE_IN_MAX];
    tsc_health_t health;  /* can_* fields only; the rest is the robot loop's */
} pil_step_t;

/* Outputs of one step. */
typedef struct {
    uint64_t now_us;
    size_t n_tx;
    tsc_can_frame_t tx[TSC_NODE_TX_MAX];
    uint32_t v_bits;      /* tsc_node_out_t.v_m_s as IEEE-754 bits */
    uint32_t omega_bits;  /* tsc_node_out_t.omega_rad_s */
    size_t n_base;
    uint8_t base[PIL_BASE_OUT_MAX];
} pil_out_t;

typedef enum { PIL_KIND_TRACE, PIL_KIND_OUT } pil_kind_t;

/* A reader of either kind; line counts for error messages. */
typedef struct {
    FILE *f;
    pil_kind_t kind;
    unsigned line_no;
    char line[PIL_LINE_MAX + 2u];
    const char *error; /* static text, set when a read fails */
} pil_reader_t;

/* Reads the header of f. Returns 0 and sets *node_id, or -1 with r->error set. */
int pil_reader_open(pil_reader_t *r, FILE *f, pil_kind_t kind, uint8_t *node_id);

/* Read the next step: 1 read, 0 end of file, -1 malformed (r->error, r->line_no). */
int pil_read_step(pil_reader_t *r, pil_step_t *s);
int pil_read_out(pil_reader_t *r, pil_out_t *o);

/* Writers; return 0, or -1 if the stream failed. */
int pil_write_header(FILE *f, pil_kind_t kind, uint8_t node_id);
int pil_write_step(FILE *f, const pil_step_t *s);
int pil_write_out(FILE *f, const pil_out_t *o);

/* IEEE-754 bits of a float and back. */
uint32_t pil_float_bits(float x);
float pil_bits_float(uint32_t bits);

#endif
