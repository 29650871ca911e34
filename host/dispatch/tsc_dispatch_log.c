/* Log formats of the dispatcher (see tsc_dispatch_log.h). */
#include "dispatch/tsc_dispatch_log.h"
#include "plan/tsc_json.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static double t_s(uint64_t us)
{
    return (double)us / 1e6;
}

static void put_pose(FILE *f, double x, double y, double theta)
{
    fputc('[', f);
    tsc_json_number(f, x);
    fputs(", ", f);
    tsc_json_number(f, y);
    fputs(", ", f);
    tsc_json_number(f, theta);
    fputc(']', f);
}

/* The base's identity from TSC_DIAG: "base": "ASKING" | "SILENT" | the versions and unique id
 * (udid0-udid1-udid2 in hex from the six 16-bit parts; "?" until both pages came). */
static void put_base(FILE *f, const tsc_dispatch_robot_t *r)
{
    if (r->base_info != TSC_WIRE_BASE_INFO_IDENTIFIED) {
        fprintf(f, ", \"base\": \"%s\"", tsc_wire_base_info_name(r->base_info));
        return;
    }
    const uint16_t *p = r->base_id_part;
    const uint32_t hw = r->base_hardware, fw = r->base_firmware;
    fprintf(f, ", \"base\": \"hardware %u.%u.%u, firmware %u.%u.%u", (unsigned)(hw >> 16), (unsigned)(hw >> 8 & 0xFFu),
            (unsigned)(hw & 0xFFu), (unsigned)(fw >> 16), (unsigned)(fw >> 8 & 0xFFu), (unsigned)(fw & 0xFFu));
    if (r->base_id_pages == 3u) {
        fprintf(f, ", unique id %04X%04X-%04X%04X-%04X%04X\"", p[1], p[0], p[3], p[2], p[5], p[4]);
    } else {
        fputs(", unique id ?\"", f);
    }
}

static void put_robot(FILE *f, const tsc_dispatch_robot_t *r, size_t clients, double status_s)
{
    fprintf(f, "    {\"id\": %u, \"speed\": ", r->node);
    tsc_json_number(f, r->speed_m_s > 0.0 ? r->speed_m_s : r->reported_speed_m_s);
    fputs(", \"start\": ", f);
    put_pose(f, r->start_x_m, r->start_y_m, r->start_theta_rad);
    fputs(", \"final\": ", f);
    put_pose(f, r->x_m, r->y_m, r->theta_rad);
    fprintf(f, ", \"clients\": %zu, \"profile\": \"%s\", \"state\": \"%s\", \"role\": \"%s\", \"times_lost\": %u",
            clients, tsc_wire_profile_name(r->profile), tsc_wire_state_name(r->state), tsc_dispatch_role_name(r->role),
            r->times_lost);
    fprintf(f, ", \"transmissions\": %u, \"retransmissions\": %u, \"nacks\": %u, \"loop_overruns\": %u",
            r->link.transmissions, r->link.retransmissions, r->link.nacks, r->loop_overruns);
    put_base(f, r);
    fputs(",\n     \"radius_m\": ", f);
    tsc_json_number(f, r->radius_m);
    fprintf(f, ", \"avoid_episodes\": %u, \"avoid_s\": ", r->avoid_episodes);
    tsc_json_number(f, status_s * r->avoid_periods);
    fputs(", \"blocked_s\": ", f);
    tsc_json_number(f, status_s * r->blocked_periods);
    fprintf(f, ", \"start_delays\": %u, \"start_delay_s\": ", r->delays);
    tsc_json_number(f, r->delay_s);
    fprintf(f, ", \"detours\": %u, \"targets_moved\": %u", r->detours, r->targets_moved);
    fputs(",\n     \"waypoints\": [", f);
    for (size_t k = 0; k < r->n_wps; k++) {
        const tsc_dispatch_wp_record_t *w = &r->wps[k];
        fputs(k > 0u ? ",\n       " : "\n       ", f);
        fputs("{\"t\": ", f);
        tsc_json_number(f, t_s(w->t_us));
        fprintf(f, ", \"epoch\": %u, \"seq\": %u, \"final\": %s, \"x\": ", w->epoch, w->seq,
                w->final ? "true" : "false");
        tsc_json_number(f, w->x_m);
        fputs(", \"y\": ", f);
        tsc_json_number(f, w->y_m);
        fputc('}', f);
    }
    fputs("]}", f);
}

static void put_closest(FILE *f, const tsc_dispatch_log_meta_t *meta, const tsc_dispatch_t *d)
{
    const tsc_dispatch_closest_t *c = meta->truth != NULL ? meta->truth : &d->closest;
    fputs("  \"min_separation_m\": ", f);
    tsc_json_number(f, c->have ? c->distance_m : (double)NAN);
    fputs(",\n  \"min_separation\": ", f);
    if (c->have) {
        fputs("{\"t\": ", f);
        tsc_json_number(f, t_s(c->t_us));
        fprintf(f, ", \"pair\": [%u, %u], \"contact_m\": ", c->a, c->b);
        tsc_json_number(f, c->contact_m);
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

static void put_clients(FILE *f, const tsc_dispatch_clients_t *c)
{
    fputs("  \"clients\": [", f);
    for (size_t j = 0; j < c->n; j++) {
        fputs(j == 0u ? "" : (j % 8u == 0u ? ",\n    " : ", "), f);
        fputc('[', f);
        tsc_json_number(f, c->x_m[j]);
        fputs(", ", f);
        tsc_json_number(f, c->y_m[j]);
        fputs(", ", f);
        tsc_json_number(f, c->w[j]);
        fputc(']', f);
    }
    fputs("],\n", f);
}

static void put_events(FILE *f, const tsc_dispatch_t *d)
{
    fputs("  \"events\": [", f);
    for (size_t k = 0; k < d->n_events; k++) {
        const tsc_dispatch_event_t *e = &d->events[k];
        fputs(k > 0u ? ",\n    " : "\n    ", f);
        fputs("{\"t\": ", f);
        tsc_json_number(f, t_s(e->t_us));
        fprintf(f, ", \"type\": \"%s\", \"id\": ", tsc_dispatch_event_name(e->type));
        if (e->node != 0u) {
            fprintf(f, "%u", e->node);
        } else {
            fputs("null", f);
        }
        fputs(", \"detail\": ", f);
        tsc_json_string(f, e->detail);
        fputc('}', f);
    }
    fputs("]\n", f);
}

static void put_H(FILE *f, const tsc_dispatch_t *d)
{
    fputs("  \"H\": [", f);
    for (size_t k = 0; k < d->n_H; k++) {
        fputs(k == 0u ? "" : (k % 4u == 0u ? ",\n    " : ", "), f);
        fputc('[', f);
        tsc_json_number(f, t_s(d->H[k].t_us));
        fputs(", ", f);
        tsc_json_number(f, d->H[k].measured_s);
        fputs(", ", f);
        tsc_json_number(f, d->H[k].planned_s);
        fputc(']', f);
    }
    fputs("],\n", f);
}

static double deployment_s(const tsc_dispatch_t *d, uint64_t now_us)
{
    if (!d->have_first_wp) {
        return 0.0;
    }
    return t_s((d->deployed ? d->deployed_us : now_us) - d->first_wp_us);
}

/* "certificate": the last plan's (null before the first): its proven lower bound on H, the
 * planned H's gap to it and how it was obtained. */
static void put_cert(FILE *f, const tsc_dispatch_t *d)
{
    const tsc_opt_cert_result_t *c = &d->cert.last;
    if (!d->cert.have) {
        fputs("  \"certificate\": null", f);
        return;
    }
    fputs("  \"certificate\": {\"lower_bound_s\": ", f);
    tsc_json_number(f, c->lower_bound_s);
    fputs(", \"gap\": ", f);
    tsc_json_number(f, c->gap);
    fprintf(f, ", \"proven_optimal\": %s, \"improved\": %s, \"iterations\": %u, \"columns\": %zu, "
               "\"nodes\": %zu, \"time_s\": ",
            c->proven_optimal ? "true" : "false", c->improved ? "true" : "false", (unsigned)c->iterations,
            c->columns, c->nodes);
    tsc_json_number(f, c->time_s);
    fputc('}', f);
}

int tsc_dispatch_log_summary(FILE *f, const tsc_dispatch_t *d, const tsc_dispatch_log_meta_t *meta)
{
    size_t n = d->clients.n;
    uint8_t *assign = malloc(n > 0u ? n : 1u);
    size_t counts[TSC_DISPATCH_NODES];
    if (assign == NULL) {
        return TSC_DISPATCH_ENOMEM;
    }
    double H = tsc_dispatch_assignment(d, assign, counts);
    fputs("{\n  \"scenario\": ", f);
    tsc_json_string(f, meta->scenario);
    fprintf(f, ",\n  \"mode\": \"%s\",\n  \"method\": \"%s\",\n  \"speedup\": ", tsc_dispatch_mode_name(d->cfg.mode),
            tsc_opt_method_name(d->cfg.opt.method));
    tsc_json_number(f, meta->speedup);
    fputs(",\n  \"interface\": ", f);
    tsc_json_string(f, meta->interface);
    fprintf(f, ",\n  \"expected_robots\": %u,\n  \"tolerance_m\": ", d->cfg.expected_robots);
    tsc_json_number(f, d->cfg.tolerance_m);
    fputs(",\n", f);
    put_clients(f, &d->clients);
    fputs("  \"assignment\": [", f);
    for (size_t j = 0; j < n; j++) {
        fprintf(f, "%s%u", j == 0u ? "" : (j % 32u == 0u ? ",\n    " : ", "), assign[j]);
    }
    fputs("],\n  \"robots\": [\n", f);
    bool first = true;
    for (unsigned i = TSC_NODE_ID_MIN; i < TSC_DISPATCH_NODES; i++) {
        const tsc_dispatch_robot_t *r = &d->robots[i];
        /* Robots the dispatcher dealt with: announced (heartbeat and pose heard) and then
         * configured, refused or found latched. Node ids heard only in passing (well-formed
         * junk, which CAN cannot tell from a robot) stay out; their events are kept. */
        bool dealt_with = r->configured || r->role == TSC_DISPATCH_ROBOT_EXCLUDED || r->role == TSC_DISPATCH_ROBOT_ESTOP;
        if (r->known && r->announced && r->have_pose && dealt_with) {
            fputs(first ? "" : ",\n", f);
            put_robot(f, r, counts[i], (double)d->cfg.status_period_ms / 1000.0);
            first = false;
        }
    }
    fputs("\n  ],\n", f);
    put_H(f, d);
    fputs("  \"deployment_time_s\": ", f);
    tsc_json_number(f, deployment_s(d, meta->now_us));
    fprintf(f, ",\n  \"deployed\": %s,\n  \"H_final_s\": ", d->deployed ? "true" : "false");
    tsc_json_number(f, H);
    fputs(",\n  \"H_planned_s\": ", f);
    tsc_json_number(f, d->have_plan_H ? d->H_planned_s : (double)NAN);
    fputs(",\n", f);
    put_cert(f, d);
    fputs(",\n  \"mean_arrival_s\": ", f);
    tsc_json_number(f, tsc_dispatch_mean_arrival_s(&d->clients, H));
    fprintf(f, ",\n  \"epochs\": %u,\n  \"epoch\": %u,\n  \"bad_frames\": %u,\n  \"duration_s\": ", d->epochs,
            d->epoch, d->bad_frames);
    tsc_json_number(f, t_s(meta->now_us - d->t0_us));
    fputs(",\n", f);
    put_closest(f, meta, d);
    put_events(f, d);
    fputs("}\n", f);
    free(assign);
    return ferror(f) ? TSC_DISPATCH_EIO : 0;
}

size_t tsc_dispatch_log_candump(char *buf, size_t size, double wall_s, const char *iface, const tsc_can_frame_t *f)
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

void tsc_dispatch_log_traj_header(FILE *f)
{
    fputs("t,id,x,y,theta,state\n", f);
}

void tsc_dispatch_log_traj_row(FILE *f, const tsc_dispatch_row_t *row)
{
    fprintf(f, "%.4f,%u,%.4f,%.4f,%.4f,%s\n", t_s(row->t_us), row->node, row->x_m, row->y_m, row->theta_rad,
            tsc_wire_state_name(row->state));
}
