/* A planning job: the optimizer run on a snapshot of the clients and the fleet.
 *
 * The dispatcher core (tsc_dispatch.h) creates a job when it needs a plan and hands it to its
 * caller, who runs it (tsc_dispatch_job_run, possibly on another thread: it touches nothing but
 * the job) and gives it back with tsc_dispatch_on_plan. The job owns copies of all its inputs,
 * so the core may change its own state meanwhile; a job whose generation is no longer the
 * core's is discarded on return.
 *
 * Certificates: a PLAN job with certify_s > 0 and a clock (set by whoever runs it)
 * also proves a lower bound on H within certify_s seconds (opt/tsc_opt_cert.h), starting
 * from the duals of the previous certificate for the clients at the same positions (the core
 * keeps them in a tsc_dispatch_cert_t between jobs). A direct-mode global plan is replaced by a
 * better one the certificate finds.
 */
#ifndef TSC_DISPATCH_JOB_H
#define TSC_DISPATCH_JOB_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "dispatch/tsc_dispatch_err.h"
#include "opt/tsc_opt.h"
#include "opt/tsc_opt_cert.h"

typedef enum {
    TSC_DISPATCH_JOB_PLAN = 0,   /* a new plan (new epoch): direct: the optimum; paper: iterate 1 */
    TSC_DISPATCH_JOB_STEP = 1,   /* paper mode: the next iterate of the current epoch */
    TSC_DISPATCH_JOB_VERIFY = 2  /* direct mode, fleet arrived: the optimum from where it stands */
} tsc_dispatch_job_kind_t;

typedef struct {
    tsc_dispatch_job_kind_t kind;
    uint32_t generation;
    tsc_opt_config_t cfg;
    size_t n;               /* clients */
    size_t m;               /* robots */
    double *cx_m, *cy_m, *cw;
    uint8_t *node;          /* [m] robot node ids */
    double *px_m, *py_m;    /* [m] measured positions (the optimizer's start) */
    double *speed_m_s;      /* [m] */
    /* results, written by tsc_dispatch_job_run */
    int status;             /* TSC_OPT_OK or the optimizer's error */
    double *tx_m, *ty_m;    /* [m] targets */
    size_t *count;          /* [m] clients per robot at the targets */
    uint32_t *assign;       /* [n] robot index per client at the targets */
    double H_s;             /* H at the targets */
    double H_start_s;       /* H at the measured positions */
    uint32_t iterations;
    bool converged;
    double run_s;           /* filled in by whoever times the run (0 if nobody does) */
    /* certificate: inputs set by the core (tsc_dispatch_job_seed) and the runner (clock) */
    double certify_s;       /* budget; 0: none */
    tsc_opt_clock_fn_t clock; /* NULL: no certificate */
    double *pi0;            /* [n] starting duals (NaN: unknown), or NULL */
    double *pi;             /* [n] the certificate's duals, or NULL */
    bool certified;         /* results: */
    tsc_opt_cert_result_t cert;
} tsc_dispatch_job_t;

/* A client's dual from a certificate, by the client's position. */
typedef struct {
    double x_m, y_m, pi;
} tsc_dispatch_dual_t;

/* The last certificate's duals, for the next job's warm start. */
typedef struct {
    size_t n;
    tsc_dispatch_dual_t *duals;  /* sorted by (x, y) */
    bool have;              /* a certificate since the start */
    tsc_opt_cert_result_t last;
} tsc_dispatch_cert_t;

/* Frees the stored duals (the struct may then be reused; zeroed is empty). */
void tsc_dispatch_cert_free(tsc_dispatch_cert_t *c);

/* Gives the job its certificate budget and the stored duals of the clients it shares with
 * them (same position). Returns 0, or TSC_DISPATCH_ENOMEM (the job then runs without them).
 * Cost O(n log n). */
int tsc_dispatch_job_seed(tsc_dispatch_job_t *job, const tsc_dispatch_cert_t *c, double certify_s);

/* Keeps a finished job's certificate and duals (nothing if it has none). Cost O(n log n). */
void tsc_dispatch_job_keep(const tsc_dispatch_job_t *job, tsc_dispatch_cert_t *c);

/* ", optimal (lower bound X s)" or ", within Y % of the lower bound X s", or "" without a
 * certificate, into buf. */
void tsc_dispatch_job_cert_note(const tsc_dispatch_job_t *job, char *buf, size_t size);

/* One allocation for n clients and m robots (n, m >= 1); inputs zeroed. NULL if out of
 * memory. */
tsc_dispatch_job_t *tsc_dispatch_job_new(size_t n, size_t m);
void tsc_dispatch_job_free(tsc_dispatch_job_t *job);

/* Runs the optimizer on the job's inputs (cfg as given: the core sets max_iter 1 for a
 * paper step). Returns job->status: the optimizer's TSC_OPT_OK, TSC_OPT_EINVAL or
 * TSC_OPT_ENOMEM (also when the work buffer cannot be allocated). Pure apart from its own
 * work buffer (malloc). */
int tsc_dispatch_job_run(tsc_dispatch_job_t *job);

#endif
