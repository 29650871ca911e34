/* Planning jobs (see tsc_dispatch_job.h). */
#include "dispatch/tsc_dispatch_job.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

tsc_dispatch_job_t *tsc_dispatch_job_new(size_t n, size_t m)
{
    if (n == 0u || m == 0u) {
        return NULL;
    }
    tsc_dispatch_job_t *j = calloc(1u, sizeof *j);
    if (j == NULL) {
        return NULL;
    }
    j->n = n;
    j->m = m;
    j->cx_m = calloc(3u * n, sizeof(double));
    j->assign = calloc(n, sizeof(uint32_t));
    j->px_m = calloc(5u * m, sizeof(double));
    j->count = calloc(m, sizeof(size_t));
    j->node = calloc(m, sizeof(uint8_t));
    if (j->cx_m == NULL || j->assign == NULL || j->px_m == NULL || j->count == NULL || j->node == NULL) {
        tsc_dispatch_job_free(j);
        return NULL;
    }
    j->cy_m = j->cx_m + n;
    j->cw = j->cy_m + n;
    j->py_m = j->px_m + m;
    j->speed_m_s = j->py_m + m;
    j->tx_m = j->speed_m_s + m;
    j->ty_m = j->tx_m + m;
    return j;
}

void tsc_dispatch_job_free(tsc_dispatch_job_t *job)
{
    if (job == NULL) {
        return;
    }
    free(job->cx_m);
    free(job->assign);
    free(job->px_m);
    free(job->count);
    free(job->node);
    free(job->pi0);
    free(job->pi);
    free(job);
}

void tsc_dispatch_cert_free(tsc_dispatch_cert_t *c)
{
    free(c->duals);
    c->duals = NULL;
    c->n = 0u;
}

static int cmp_dual(const void *a, const void *b)
{
    const tsc_dispatch_dual_t *p = a, *q = b;
    return p->x_m < q->x_m ? -1 : p->x_m > q->x_m ? 1 : p->y_m < q->y_m ? -1 : p->y_m > q->y_m;
}

int tsc_dispatch_job_seed(tsc_dispatch_job_t *job, const tsc_dispatch_cert_t *c, double certify_s)
{
    job->certify_s = certify_s;
    if (!(certify_s > 0.0) || job->kind != TSC_DISPATCH_JOB_PLAN) {
        return 0;
    }
    job->pi = malloc(job->n * sizeof *job->pi);
    job->pi0 = c->n > 0u ? malloc(job->n * sizeof *job->pi0) : NULL;
    if (job->pi == NULL || (c->n > 0u && job->pi0 == NULL)) {
        free(job->pi0);
        job->pi0 = NULL;
        return TSC_DISPATCH_ENOMEM;
    }
    for (size_t j = 0; job->pi0 != NULL && j < job->n; j++) {
        const tsc_dispatch_dual_t key = {job->cx_m[j], job->cy_m[j], 0.0};
        const tsc_dispatch_dual_t *hit = bsearch(&key, c->duals, c->n, sizeof key, cmp_dual);
        job->pi0[j] = hit != NULL ? hit->pi : (double)NAN;
    }
    return 0;
}

void tsc_dispatch_job_keep(const tsc_dispatch_job_t *job, tsc_dispatch_cert_t *c)
{
    if (!job->certified || job->pi == NULL) {
        return;
    }
    c->have = true;
    c->last = job->cert;
    tsc_dispatch_dual_t *d = malloc(job->n * sizeof *d);
    if (d == NULL) {
        return; /* the next job starts cold */
    }
    for (size_t j = 0; j < job->n; j++) {
        d[j] = (tsc_dispatch_dual_t){job->cx_m[j], job->cy_m[j], job->pi[j]};
    }
    qsort(d, job->n, sizeof *d, cmp_dual);
    tsc_dispatch_cert_free(c);
    c->duals = d;
    c->n = job->n;
}

void tsc_dispatch_job_cert_note(const tsc_dispatch_job_t *job, char *buf, size_t size)
{
    const tsc_opt_cert_result_t *r = &job->cert;
    if (!job->certified) {
        (void)snprintf(buf, size, "%s", "");
    } else if (r->proven_optimal) {
        (void)snprintf(buf, size, ", optimal (lower bound %.3f s)", r->lower_bound_s);
    } else if (isfinite(r->gap)) {
        (void)snprintf(buf, size, ", within %.3g %% of the lower bound %.3f s", 100.0 * r->gap,
                       r->lower_bound_s);
    } else {
        (void)snprintf(buf, size, ", no lower bound above 0 yet");
    }
}

/* The certificate of the job's plan; a plan from global takes a better one found (global
 * runs in direct mode only). */
static void certify(tsc_dispatch_job_t *job, const tsc_opt_clients_t *c, const tsc_opt_robots_t *r)
{
    if (job->clock == NULL || !(job->certify_s > 0.0) || job->pi == NULL ||
        job->n > TSC_OPT_CERT_MAX_CLIENTS) {
        return;
    }
    tsc_opt_cert_config_t cc;
    tsc_opt_cert_config_default(&cc);
    cc.budget_s = job->certify_s;
    cc.clock = job->clock;
    cc.threads = job->cfg.threads;
    cc.improve = job->kind == TSC_DISPATCH_JOB_PLAN && job->cfg.method == TSC_OPT_GLOBAL;
    if (tsc_opt_cert_run(&cc, c, r, job->tx_m, job->ty_m, job->pi0, job->pi, &job->cert) !=
        TSC_OPT_CERT_OK) {
        return;
    }
    job->certified = true;
    if (job->cert.improved) {
        job->H_s = tsc_opt_cost(c, r, job->tx_m, job->ty_m, job->assign, job->count);
    }
}

int tsc_dispatch_job_run(tsc_dispatch_job_t *job)
{
    const tsc_opt_clients_t c = {job->n, job->cx_m, job->cy_m, job->cw};
    const tsc_opt_robots_t r = {job->m, job->px_m, job->py_m, job->speed_m_s};
    const size_t work_size = tsc_opt_work_size(&job->cfg, job->n, job->m);
    void *work = work_size > 0u ? malloc(work_size) : NULL;
    if (work == NULL) {
        job->status = work_size > 0u ? TSC_OPT_ENOMEM : TSC_OPT_EINVAL;
        return job->status;
    }
    tsc_opt_result_t res;
    memset(&res, 0, sizeof res);
    res.final_x_m = job->tx_m;
    res.final_y_m = job->ty_m;
    res.assign = job->assign;
    res.count = job->count;
    job->status = tsc_opt_solve(&job->cfg, &c, &r, work, work_size, &res);
    free(work);
    if (job->status == TSC_OPT_OK) {
        job->H_s = res.H_s;
        job->H_start_s = res.H_start_s;
        job->iterations = res.iterations;
        job->converged = res.converged;
        certify(job, &c, &r);
    }
    return job->status;
}
