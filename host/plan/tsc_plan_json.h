/* JSON form of a plan (tsc-plan's output).
 *
 * {"method", "H" (s, weighted sum), "H_start" (s, at the given positions),
 *  "mean_arrival_s" (H / total weight), "iterations", "converged", "trace" ([H after each
 *  iteration]: paper/exact per center update, global the best H after each start),
 *  "robots": [{"id", "speed", "start": [x, y], "waypoints": [[x, y], ...], "final": [x, y],
 *              "clients"}], "assignment": [robot id of each client, in input order]}
 * With a certificate (tsc_opt_cert.h) also "lower_bound" (s, proven: no plan has a lower H),
 * "gap" (H / lower_bound - 1; null if the bound is 0), "proven_optimal" (gap within the
 * certificate's tolerance, 1e-6) and "certificate": {"iterations", "lp_solves", "columns",
 * "nodes" (branch and price), "boxes", "time_s", "improved" (the plan is one the certificate found), "lp_converged"}.
 * Numbers are printed in the shortest form that reads back to the same double. */
#ifndef TSC_PLAN_JSON_H
#define TSC_PLAN_JSON_H

#include <stdio.h>

#include "opt/tsc_opt.h"
#include "opt/tsc_opt_cert.h"

typedef enum {
    TSC_PLAN_JSON_OK = 0,
    TSC_PLAN_JSON_EIO = -1 /* a write to the stream failed (ferror) */
} tsc_plan_json_status_t;

typedef struct {
    tsc_opt_method_t method;
    const tsc_opt_result_t *res;
    size_t n;                /* clients */
    size_t m;                /* robots */
    const uint32_t *id;      /* [m] */
    const double *speed_m_s; /* [m] */
    const double *start_x_m; /* [m] */
    const double *start_y_m; /* [m] */
    const tsc_opt_cert_result_t *cert; /* NULL: no certificate */
} tsc_plan_json_t;

/* Writes the plan to f. Returns TSC_PLAN_JSON_OK, or TSC_PLAN_JSON_EIO if a write failed.
 * Cost O(n + m * rows). */
int tsc_plan_json_write(FILE *f, const tsc_plan_json_t *p);

#endif
