/* Log formats of the dispatcher (see tsc_dsp_log.h). */
#include "dispatch/tsc_dsp_log.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Shortest %.Ng that reads back to the same double; null when not finite. */
static void put_num(FILE *f, double v)
{
    if (!isfinite(v)) {
        fputs("null", f);
        return;
    }
    char buf[32];
    for (int prec = 6; prec <= 17; prec++) {
        snprintf(buf, sizeof buf, "%.*g", prec, v);
        if (strtod(buf, NULL) == v) {
            break;
        }
    }
    fputs(buf, f);
}

static void put_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)s; *p != '\0'; p++) {
        if (*p == '"' || *p == '\\') {
            fprintf(f, "\\%c", *p);
        } else if (*p < 0x20u) {
            fprintf(f, "\\u%04x", *p);
        } else {
            fputc(*p, f);
        }
    }
    fputc('"', f);
}

static double t_s(uint64_t us)
{
    return (double)us / 1e6;
}

static void put_pose(FILE *f, double x, double y, double theta)
{
    fputc('[', f);
    put_num(f, x);
    fputs(", ", f);
    put_num(f, y);
    fputs(", ", f);
    put_num(f, theta);
    fputc(']', f);
}

static void put_robot(FILE *f, const tsc_dsp_robot_t *r, size_t clients, double status_s)
{
    fprintf(f, "    {\"id\": %u, \"speed\": ", r->node);
    put_num(f, r->speed_m_s > 0.0 ? r->speed_m_s : r->reported_speed_m_s);
    fputs(", \"start\": ", f);
    put_pose(f, r->start_x_m, r->start_y_m, r->start_theta_rad);
    fputs(", \"final\": ", f);
    put_pose(f, r->x_m, r->y_m, r->theta_rad);
    fprintf(f, ", \"clients\": %zu, \"profile\": \"%s\", \"state\": \"%s\", \"role\": \"%s\", \"times_lost\": %u",
            clients, tsc_wire_profile_name(r->profile), tsc_wire_state_name(r->state), tsc_dsp_role_name(r->role),
            r->times_lost);
    fprintf(f, ", \"transmissions\": %u, \"retransmissions\": %u, \"nacks\": %u, \"loop_overruns\": %u",
            r->link.transmissions, r->link.retransmissions, r->link.nacks, r->loop_overruns);
    fputs(",\n     \"radius_m\": ", f);
    put_num(f, r->radius_m);
    fprintf(f, ", \"avoid_episodes\": %u, \"avoid_s\": ", r->avoid_episodes);
    put_num(f, status_s * r->avoid_periods);
    fputs(", \"blocked_s\": ", f);
    put_num(f, status_s * r->blocked_periods);
    fprintf(f, ", \"start_delays\": %u, \"start_delay_s\": ", r->delays);
    put_num(f, r->delay_s);
    fprintf(f, ", \"detours\": %u, \"targets_moved\": %u", r->detours, r->targets_moved);
    fputs(",\n     \"waypoints\": [", f);
    for (size_t k = 0; k < r->n_wps; k++) {
        const tsc_dsp_wp_record_t *w = &r->wps[k];
        fputs(k > 0u ? ",\n       " : "\n       ", f);
        fputs("{\"t\": ", f);
        put_num(f, t_s(w->t_us));
        fprintf(f, ", \"epoch\": %u, \"seq\": %u, \"final\": %s, \"x\": ", w->epoch, w->seq,
                w->final ? "true" : "false");
        put_num(f, w->x_m);
        fputs(", \"y\": ", f);
        put_num(f, w->y_m);
        fputc('}', f);
    }
    fputs("]}", f);
}

static void put_closest(FILE *f, const tsc_dsp_log_meta_t *meta, const tsc_dsp_t *d)
{
    const tsc_dsp_closest_t *c = meta->truth != NULL ? meta->truth : &d->closest;
    fputs("  \"min_separation_m\": ", f);
    put_num(f, c->have ? c->distance_m : (double)NAN);
    fputs(",\n  \"min_separation\": ", f);
    if (c->have) {
        fputs("{\"t\": ", f);
        put_num(f, t_s(c->t_us));
        fprintf(f, ", \"pair\": [%u, %u], \"contact_m\": ", c->a, c->b);
        put_num(f, c->contact_m);
        fprintf(f, ", \"source\": \"%s\"}", meta->truth != NULL ? "ground truth" : "measured poses");
    } else {
        fputs("null", f);
    }
    fprintf(f, ",\n  \"interventions\": {\"%s\": %u, \"%s\": %u, \"%s\": %u, \"%s\": %u}",
            tsc_traffic_kind_name(TSC_TRAFFIC_TARGET), d->interventions[TSC_TRAFFIC_TARGET],
            tsc_traffic_kind_name(TSC_TRAFFIC_DELAY), d->interventions[TSC_TRAFFIC_DELAY],
            tsc_traffic_kind_name(TSC_TRAFFIC_DETOUR), d->interventions[TSC_TRAFFIC_DETOUR],
            tsc_traffic_kind_name(TSC_TRAFFIC_UNRESOLVED), d->interventions[TSC_TRAFFIC_UNRESOLVED]);
    fputs(",\n  \"contacts\": ", f);
    if (meta->contacts >= 0) {
        fprintf(f, "%ld", meta->contacts);
    } else {
        fputs("null", f);
    }
    fputs(",\n", f);
}

static void put_clients(FILE *f, const tsc_dsp_clients_t *c)
{
    fputs("  \"clients\": [", f);
    for (size_t j = 0; j < c->n; j++) {
        fputs(j == 0u ? "" : (j % 8u == 0u ? ",\n    " : ", "), f);
        fputc('[', f);
        put_num(f, c->x_m[j]);
        fputs(", ", f);
        put_num(f, c->y_m[j]);
        fputs(", ", f);
        put_num(f, c->w[j]);
        fputc(']', f);
    }
    fputs("],\n", f);
}

static void put_events(FILE *f, const tsc_dsp_t *d)
{
    fputs("  \"events\": [", f);
    for (size_t k = 0; k < d->n_events; k++) {
        const tsc_dsp_event_t *e = &d->events[k];
        fputs(k > 0u ? ",\n    " : "\n    ", f);
        fputs("{\"t\": ", f);
        put_num(f, t_s(e->t_us));
        fprintf(f, ", \"type\": \"%s\", \"id\": ", tsc_dsp_event_name(e->type));
        if (e->node != 0u) {
            fprintf(f, "%u", e->node);
        } else {
            fputs("null", f);
        }
        fputs(", \"detail\": ", f);
        put_str(f, e->detail);
        fputc('}', f);
    }
    fputs("]\n", f);
}

static void put_H(FILE *f, const tsc_dsp_t *d)
{
    fputs("  \"H\": [", f);
    for (size_t k = 0; k < d->n_H; k++) {
        fputs(k == 0u ? "" : (k % 4u == 0u ? ",\n    " : ", "), f);
        fputc('[', f);
        put_num(f, t_s(d->H[k].t_us));
        fputs(", ", f);
        put_num(f, d->H[k].measured_s);
        fputs(", ", f);
        put_num(f, d->H[k].planned_s);
        fputc(']', f);
    }
    fputs("],\n", f);
}

static double deployment_s(const tsc_dsp_t *d, uint64_t now_us)
{
    if (!d->have_first_wp) {
        return 0.0;
    }
    return t_s((d->deployed ? d->deployed_us : now_us) - d->first_wp_us);
}

/* "certificate": the last plan's (null before the first): its proven lower bound on H, the
 * planned H's gap to it and how it was obtained. */
static void put_cert(FILE *f, const tsc_dsp_t *d)
{
    const tsc_opt_cert_result_t *c = &d->cert.last;
    if (!d->cert.have) {
        fputs("  \"certificate\": null", f);
        return;
    }
    fputs("  \"certificate\": {\"lower_bound_s\": ", f);
    put_num(f, c->lower_bound_s);
    fputs(", \"gap\": ", f);
    put_num(f, c->gap);
    fprintf(f, ", \"proven_optimal\": %s, \"improved\": %s, \"iterations\": %u, \"columns\": %zu, "
               "\"nodes\": %zu, \"time_s\": ",
            c->proven_optimal ? "true" : "false", c->improved ? "true" : "false", (unsigned)c->iterations,
            c->columns, c->nodes);
    put_num(f, c->time_s);
    fputc('}', f);
}

int tsc_dsp_log_summary(FILE *f, const tsc_dsp_t *d, const tsc_dsp_log_meta_t *meta)
{
    size_t n = d->clients.n;
    uint8_t *assign = malloc(n > 0u ? n : 1u);
    size_t counts[TSC_DSP_NODES];
    if (assign == NULL) {
        return -1;
    }
    double H = tsc_dsp_assignment(d, assign, counts);
    double weight = 0.0;
    for (size_t j = 0; j < n; j++) {
        weight += d->clients.w[j];
    }
    fputs("{\n  \"scenario\": ", f);
    put_str(f, meta->scenario);
    fprintf(f, ",\n  \"mode\": \"%s\",\n  \"method\": \"%s\",\n  \"speedup\": ", tsc_dsp_mode_name(d->cfg.mode),
            tsc_opt_method_name(d->cfg.opt.method));
    put_num(f, meta->speedup);
    fputs(",\n  \"interface\": ", f);
    put_str(f, meta->interface);
    fprintf(f, ",\n  \"expected_robots\": %u,\n  \"tolerance_m\": ", d->cfg.expected_robots);
    put_num(f, d->cfg.tolerance_m);
    fputs(",\n", f);
    put_clients(f, &d->clients);
    fputs("  \"assignment\": [", f);
    for (size_t j = 0; j < n; j++) {
        fprintf(f, "%s%u", j == 0u ? "" : (j % 32u == 0u ? ",\n    " : ", "), assign[j]);
    }
    fputs("],\n  \"robots\": [\n", f);
    bool first = true;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DSP_NODES; i++) {
        const tsc_dsp_robot_t *r = &d->robots[i];
        /* Robots the dispatcher dealt with: announced (heartbeat and pose heard) and then
         * configured, refused or found latched. Node ids heard only in passing (well-formed
         * junk, which CAN cannot tell from a robot) stay out; their events are kept. */
        bool dealt_with = r->configured || r->role == TSC_DSP_ROBOT_EXCLUDED || r->role == TSC_DSP_ROBOT_ESTOP;
        if (r->known && r->announced && r->have_pose && dealt_with) {
            fputs(first ? "" : ",\n", f);
            put_robot(f, r, counts[i], (double)d->cfg.status_period_ms / 1000.0);
            first = false;
        }
    }
    fputs("\n  ],\n", f);
    put_H(f, d);
    fputs("  \"deployment_time_s\": ", f);
    put_num(f, deployment_s(d, meta->now_us));
    fprintf(f, ",\n  \"deployed\": %s,\n  \"H_final_s\": ", d->deployed ? "true" : "false");
    put_num(f, H);
    fputs(",\n  \"H_planned_s\": ", f);
    put_num(f, d->have_plan_H ? d->H_planned_s : (double)NAN);
    fputs(",\n", f);
    put_cert(f, d);
    fputs(",\n  \"mean_arrival_s\": ", f);
    put_num(f, H / weight);
    fprintf(f, ",\n  \"epochs\": %u,\n  \"epoch\": %u,\n  \"bad_frames\": %u,\n  \"duration_s\": ", d->epochs,
            d->epoch, d->bad_frames);
    put_num(f, t_s(meta->now_us - d->t0_us));
    fputs(",\n", f);
    put_closest(f, meta, d);
    put_events(f, d);
    fputs("}\n", f);
    free(assign);
    return ferror(f) ? -1 : 0;
}

size_t tsc_dsp_log_candump(char *buf, size_t size, double wall_s, const char *iface, const tsc_can_frame_t *f)
{
    long long sec = (long long)wall_s;
    long usec = (long)((wall_s - (double)sec) * 1e6 + 0.5);
    if (usec >= 1000000L) {
        sec++;
        usec -= 1000000L;
    }
    int k = (f->flags & TSC_CAN_FLAG_EXT) != 0u
                ? snprintf(buf, size, "(%010lld.%06ld) %s %08X#", sec, usec, iface, (unsigned)f->id)
                : snprintf(buf, size, "(%010lld.%06ld) %s %03X#", sec, usec, iface, (unsigned)f->id);
    size_t len = k > 0 ? (size_t)k : 0u;
    if ((f->flags & TSC_CAN_FLAG_RTR) != 0u && len + 1u < size) {
        buf[len++] = 'R';
    } else {
        for (uint8_t i = 0; i < f->dlc && len + 2u < size; i++) {
            len += (size_t)snprintf(buf + len, size - len, "%02X", f->data[i]);
        }
    }
    if (len + 1u < size) {
        buf[len++] = '\n';
    }
    buf[len < size ? len : size - 1u] = '\0';
    return len < size ? len : size - 1u;
}

void tsc_dsp_log_traj_header(FILE *f)
{
    fputs("t,id,x,y,theta,state\n", f);
}

void tsc_dsp_log_traj_row(FILE *f, const tsc_dsp_row_t *row)
{
    fprintf(f, "%.4f,%u,%.4f,%.4f,%.4f,%s\n", t_s(row->t_us), row->node, row->x_m, row->y_m, row->theta_rad,
            tsc_wire_state_name(row->state));
}
