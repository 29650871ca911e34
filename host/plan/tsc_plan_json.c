/* JSON writer for a plan. */
#include "plan/tsc_plan_json.h"
#include "plan/tsc_json.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static void put_point(FILE *f, double x, double y)
{
    fputc('[', f);
    tsc_json_number(f, x);
    fputs(", ", f);
    tsc_json_number(f, y);
    fputc(']', f);
}

/* Robot ids of the assignment, 32 to a line, formatted by hand: millions of them. */
static void put_assignment(FILE *f, const tsc_plan_json_t *p)
{
    char buf[16];
    for (size_t j = 0; j < p->n; j++) {
        uint32_t v = p->id[p->res->assign[j]];
        size_t k = sizeof buf;
        do {
            buf[--k] = (char)('0' + v % 10u);
            v /= 10u;
        } while (v != 0);
        if (j > 0) {
            fputs(j % 32u == 0 ? ",\n    " : ", ", f);
        }
        fwrite(buf + k, 1, sizeof buf - k, f);
    }
}

static void put_robot(FILE *f, const tsc_plan_json_t *p, size_t i)
{
    const tsc_opt_result_t *r = p->res;
    fprintf(f, "    {\"id\": %u, \"speed\": ", (unsigned)p->id[i]);
    tsc_json_number(f, p->speed_m_s[i]);
    fputs(", \"start\": ", f);
    put_point(f, p->start_x_m[i], p->start_y_m[i]);
    fputs(", \"waypoints\": [", f);
    for (uint32_t k = 0; r->way_x_m != NULL && k < r->n_way; k++) {
        if (k > 0) {
            fputs(", ", f);
        }
        put_point(f, r->way_x_m[(size_t)k * p->m + i], r->way_y_m[(size_t)k * p->m + i]);
    }
    fputs("], \"final\": ", f);
    put_point(f, r->final_x_m[i], r->final_y_m[i]);
    fprintf(f, ", \"clients\": %zu}", r->count[i]);
}

static void put_cert(FILE *f, const tsc_opt_cert_result_t *c)
{
    fputs("  \"lower_bound\": ", f);
    tsc_json_number(f, c->lower_bound_s);
    fputs(",\n  \"gap\": ", f);
    if (isfinite(c->gap)) {
        tsc_json_number(f, c->gap);
    } else {
        fputs("null", f);
    }
    fprintf(f, ",\n  \"proven_optimal\": %s,\n  \"certificate\": {\"iterations\": %u, "
               "\"lp_solves\": %u, \"columns\": %zu, \"nodes\": %zu, \"boxes\": %llu, "
               "\"time_s\": ",
            c->proven_optimal ? "true" : "false", (unsigned)c->iterations, (unsigned)c->lp_solves,
            c->columns, c->nodes, (unsigned long long)c->boxes);
    tsc_json_number(f, c->time_s);
    fprintf(f, ", \"improved\": %s, \"lp_converged\": %s},\n", c->improved ? "true" : "false",
            c->lp_converged ? "true" : "false");
}

int tsc_plan_json_write(FILE *f, const tsc_plan_json_t *p)
{
    const tsc_opt_result_t *r = p->res;
    fprintf(f, "{\n  \"method\": \"%s\",\n  \"H\": ", tsc_opt_method_name(p->method));
    tsc_json_number(f, r->H_s);
    fputs(",\n  \"H_start\": ", f);
    tsc_json_number(f, r->H_start_s);
    fputs(",\n  \"mean_arrival_s\": ", f);
    tsc_json_number(f, r->H_s / r->weight_total);
    fprintf(f, ",\n  \"iterations\": %u,\n  \"converged\": %s,\n  \"trace\": [",
            (unsigned)r->iterations, r->converged ? "true" : "false");
    for (uint32_t k = 0; r->trace_s != NULL && k < r->iterations; k++) {
        if (k > 0) {
            fputs(", ", f);
        }
        tsc_json_number(f, r->trace_s[k]);
    }
    fputs("],\n", f);
    if (p->cert != NULL) {
        put_cert(f, p->cert);
    }
    fputs("  \"robots\": [\n", f);
    for (size_t i = 0; i < p->m; i++) {
        put_robot(f, p, i);
        fputs(i + 1u < p->m ? ",\n" : "\n", f);
    }
    fputs("  ],\n  \"assignment\": [\n    ", f);
    put_assignment(f, p);
    fputs("\n  ]\n}\n", f);
    return ferror(f) ? TSC_PLAN_JSON_EIO : TSC_PLAN_JSON_OK;
}
