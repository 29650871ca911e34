/* Front of the optimizer: configuration, argument checks, work sizing, method dispatch. */
#include <math.h>
#include <string.h>

#include "opt/tsc_opt_internal.h"
#include "opt/tsc_opt_par.h"

static const char *const METHOD_NAMES[] = {"paper", "exact", "global"};

void tsc_opt_config_default(tsc_opt_config_t *cfg, tsc_opt_method_t method)
{
    cfg->method = method;
    cfg->max_iter = 100;
    cfg->restarts = 32;
    cfg->seed = 1;
    cfg->median_tol = 1e-7;
    cfg->median_steps = 2;
    cfg->sample_cap = 2000;
    cfg->threads = 1;
    cfg->progress = NULL;
    cfg->progress_ctx = NULL;
}

static bool config_ok(const tsc_opt_config_t *cfg)
{
    return cfg != NULL && (unsigned)cfg->method <= (unsigned)TSC_OPT_GLOBAL &&
           cfg->max_iter >= 1u && cfg->restarts >= 1u && cfg->median_steps >= 1u &&
           cfg->sample_cap >= 1u && cfg->median_tol > 0.0 && cfg->median_tol < 1.0 &&
           cfg->threads >= 1u && cfg->threads <= TSC_OPT_PAR_MAX_THREADS;
}

size_t tsc_opt_rows(const tsc_opt_config_t *cfg)
{
    if (!config_ok(cfg)) {
        return 0;
    }
    return cfg->method == TSC_OPT_GLOBAL ? cfg->restarts : cfg->max_iter;
}

size_t tsc_opt_work_size(const tsc_opt_config_t *cfg, size_t n, size_t m)
{
    if (!config_ok(cfg) || n == 0 || m == 0 || m > TSC_OPT_MAX_ROBOTS) {
        return 0;
    }
    return cfg->method == TSC_OPT_GLOBAL ? tsc_opt_global_work_size(cfg, n, m)
                                         : tsc_opt_lwork_size(m, n);
}

static bool coord_ok(double v)
{
    return isfinite(v) && fabs(v) <= TSC_OPT_MAX_COORD_M;
}

static bool inputs_ok(const tsc_opt_clients_t *c, const tsc_opt_robots_t *r)
{
    if (c == NULL || r == NULL || c->n == 0 || r->m == 0 || r->m > TSC_OPT_MAX_ROBOTS ||
        c->x_m == NULL || c->y_m == NULL || r->x_m == NULL || r->y_m == NULL ||
        r->speed_m_s == NULL) {
        return false;
    }
    for (size_t j = 0; j < c->n; j++) {
        if (!coord_ok(c->x_m[j]) || !coord_ok(c->y_m[j]) ||
            (c->w != NULL && !(isfinite(c->w[j]) && c->w[j] > 0.0))) {
            return false;
        }
    }
    for (size_t i = 0; i < r->m; i++) {
        const double v = r->speed_m_s[i];
        if (!coord_ok(r->x_m[i]) || !coord_ok(r->y_m[i]) || !(v >= TSC_OPT_MIN_SPEED_M_S) ||
            !(v <= TSC_OPT_MAX_SPEED_M_S)) {
            return false;
        }
    }
    return true;
}

static bool outputs_ok(const tsc_opt_result_t *res)
{
    return res != NULL && res->final_x_m != NULL && res->final_y_m != NULL &&
           res->assign != NULL && res->count != NULL;
}

static double total_weight(const tsc_opt_clients_t *c)
{
    tsc_opt_ksum_t s = {0.0, 0.0};
    for (size_t j = 0; j < c->n; j++) {
        tsc_opt_ksum_add(&s, tsc_opt_weight(c, j));
    }
    return s.s + s.c;
}

int tsc_opt_solve(const tsc_opt_config_t *cfg, const tsc_opt_clients_t *clients,
                  const tsc_opt_robots_t *robots, void *work, size_t work_size,
                  tsc_opt_result_t *res)
{
    if (!config_ok(cfg) || !inputs_ok(clients, robots) || !outputs_ok(res)) {
        return TSC_OPT_EINVAL;
    }
    const size_t need = tsc_opt_work_size(cfg, clients->n, robots->m);
    if (work == NULL || work_size < need) {
        return TSC_OPT_ENOMEM;
    }
    res->weight_total = total_weight(clients);
    if (cfg->method == TSC_OPT_GLOBAL) {
        res->H_start_s = tsc_opt_cost(clients, robots, robots->x_m, robots->y_m, NULL, NULL);
        tsc_opt_global(cfg, clients, robots, work, res);
        return TSC_OPT_OK;
    }
    tsc_opt_lwork_t lw;
    tsc_opt_lwork_carve(&lw, work, robots->m, clients->n);
    memcpy(res->final_x_m, robots->x_m, robots->m * sizeof *res->final_x_m);
    memcpy(res->final_y_m, robots->y_m, robots->m * sizeof *res->final_y_m);
    tsc_opt_lstats_t st;
    tsc_opt_local(cfg, cfg->method == TSC_OPT_EXACT, clients, robots, res->final_x_m,
                  res->final_y_m, &lw, res->assign, res->count, res->way_x_m, res->way_y_m,
                  res->trace_s, &st);
    res->iterations = st.iterations;
    res->n_way = st.iterations;
    res->H_s = st.H_s;
    res->H_start_s = st.H_start_s;
    res->converged = st.converged;
    return TSC_OPT_OK;
}

const char *tsc_opt_method_name(tsc_opt_method_t method)
{
    return (unsigned)method <= (unsigned)TSC_OPT_GLOBAL ? METHOD_NAMES[method] : NULL;
}

int tsc_opt_method_parse(const char *name, tsc_opt_method_t *method)
{
    for (unsigned k = 0; k <= (unsigned)TSC_OPT_GLOBAL; k++) {
        if (name != NULL && strcmp(name, METHOD_NAMES[k]) == 0) {
            *method = (tsc_opt_method_t)k;
            return 0;
        }
    }
    return TSC_OPT_EINVAL;
}
