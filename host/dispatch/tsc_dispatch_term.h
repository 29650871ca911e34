/* Progress output of tsc-dispatch: a table for a terminal (redrawn in place by the caller),
 * a one-line summary for logs and pipes, and event lines. Formatting only: the caller picks
 * the stream and the moment.
 */
#ifndef TSC_DISPATCH_TERM_H
#define TSC_DISPATCH_TERM_H

#include <stdint.h>
#include <stdio.h>

#include "dispatch/tsc_dispatch.h"

/* The table: a header line (time, epoch, host state, H now vs planned) and one line per
 * known robot (state, role, speed, pose, target, seq, rho, clients). Returns the number of
 * lines written. now_us is the core's clock. */
int tsc_dispatch_term_table(FILE *f, const tsc_dispatch_t *d, uint64_t now_us);

/* One line: time, epoch, host state, H now vs planned, each robot's state. */
void tsc_dispatch_term_line(FILE *f, const tsc_dispatch_t *d, uint64_t now_us);

/* "[  12.34 s] lost        robot 3 lost: silent for 1.50 s" */
void tsc_dispatch_term_event(FILE *f, const tsc_dispatch_event_t *e);

#endif
