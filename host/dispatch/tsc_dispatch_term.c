/* Progress output (see tsc_dispatch_term.h). */
#include "dispatch/tsc_dispatch_term.h"

#include <math.h>
#include <stdlib.h>

static double since_s(const tsc_dispatch_t *d, uint64_t now_us)
{
    return d->started ? (double)(now_us - d->t0_us) / 1e6 : 0.0;
}

static void header(FILE *f, const tsc_dispatch_t *d, uint64_t now_us, double H)
{
    fprintf(f, "t %7.2f s  epoch %u  %-11s  %zu clients  H %.2f s now", since_s(d, now_us), d->epoch,
            tsc_wire_host_state_name(d->host_state), d->clients.n, H);
    if (d->have_plan_H) {
        fprintf(f, ", %.2f s planned (mean arrival %.3f / %.3f s)", d->H_planned_s, tsc_dispatch_mean_arrival_s(&d->clients, H),
                tsc_dispatch_mean_arrival_s(&d->clients, d->H_planned_s));
    }
    fputc('\n', f);
}

int tsc_dispatch_term_table(FILE *f, const tsc_dispatch_t *d, uint64_t now_us)
{
    uint8_t *assign = malloc(d->clients.n);
    size_t counts[TSC_DISPATCH_NODES] = {0};
    double H = assign != NULL ? tsc_dispatch_assignment(d, assign, counts) : (double)NAN;
    free(assign);
    header(f, d, now_us, H);
    fprintf(f, "  id  state      role         speed        x        y    theta   target            seq  rho     "
               "clients\n");
    int lines = 2;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        if (!r->known) {
            continue;
        }
        char target[32] = "-";
        if (r->member && r->have_target) {
            snprintf(target, sizeof target, "(%.2f, %.2f)", r->target_x_m, r->target_y_m);
        }
        fprintf(f, "  %3u %-10s %-11s %6.3f %8.3f %8.3f %8.3f   %-16s %3u  %6.3f  %zu\n", r->node,
                tsc_wire_state_name(r->state), tsc_dispatch_role_name(r->role), r->speed_m_s, r->x_m, r->y_m,
                r->theta_rad, target, r->st_seq, r->rho_m, counts[i]);
        lines++;
    }
    return lines;
}

void tsc_dispatch_term_line(FILE *f, const tsc_dispatch_t *d, uint64_t now_us)
{
    double H = tsc_dispatch_H_measured(d);
    fprintf(f, "t %.2f s epoch %u %s H %.2f s", since_s(d, now_us), d->epoch,
            tsc_wire_host_state_name(d->host_state), H);
    if (d->have_plan_H) {
        fprintf(f, " (planned %.2f s)", d->H_planned_s);
    }
    fputs(" robots", f);
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        if (r->known) {
            fprintf(f, " %u:%s", r->node,
                    r->role == TSC_DISPATCH_ROBOT_READY ? tsc_wire_state_name(r->state) : tsc_dispatch_role_name(r->role));
        }
    }
    fputc('\n', f);
}

void tsc_dispatch_term_event(FILE *f, const tsc_dispatch_event_t *e)
{
    fprintf(f, "[%8.2f s] %-12s %s\n", (double)e->t_us / 1e6, tsc_dispatch_event_name(e->type), e->detail);
}
