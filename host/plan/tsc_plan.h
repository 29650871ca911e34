/* tsc-plan: read clients and robots, optimize, write the plan as JSON.
 *
 * tsc-plan --clients CLIENTS.csv --robots ROBOTS.csv [--method paper|exact|global]
 *          [--restarts N] [--seed S] [--max-iter N] [--out FILE]
 *
 * The plan goes to `out` unless --out names a file, which is written atomically (a temporary
 * file in the same folder, renamed into place once complete): on any error nothing is left. */
#ifndef TSC_PLAN_H
#define TSC_PLAN_H

#include <stdio.h>

/* The codes of tsc-plan's own steps (its files); the CSV reader, the optimizer and the
 * certificate report theirs (TSC_CSV_*, TSC_OPT_*, TSC_OPT_CERT_*). */
typedef enum {
    TSC_PLAN_OK = 0,
    TSC_PLAN_EIO = -1,   /* a file could not be opened, read, written or renamed */
    TSC_PLAN_ENOMEM = -2 /* an allocation failed */
} tsc_plan_status_t;

/* Exit status: 0 success, 1 bad input or failure (message on err), 2 usage error. */
int tsc_plan_main(int argc, char **argv, FILE *out, FILE *err);

#endif
