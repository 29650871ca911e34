/* Shared by the three files of the dispatcher core (tsc_dispatch.c: configuration, outputs,
 * views, links, time; tsc_dispatch_fleet.c: robot frames and configuration; tsc_dispatch_plan.c:
 * Steps 1-3). Not part of the API. */
#ifndef TSC_DISPATCH_INTERNAL_H
#define TSC_DISPATCH_INTERNAL_H

#include "dispatch/tsc_dispatch.h"

#define TSC_DISPATCH_US_PER_MS 1000u

static inline uint64_t tsc_dispatch_ms_us(uint32_t ms)
{
    return (uint64_t)ms * TSC_DISPATCH_US_PER_MS;
}

static inline double tsc_dispatch_us_s(uint64_t us)
{
    return (double)us / 1e6;
}

static inline bool tsc_dispatch_in_range(double v, double lo, double hi)
{
    return v >= lo && v <= hi;
}

/* tsc_dispatch.c */
int tsc_dispatch_grow(void **p, size_t *cap, size_t need, size_t elem); /* 0, or TSC_DISPATCH_ENOMEM */
void tsc_dispatch_out_begin(tsc_dispatch_out_t *out);
void tsc_dispatch_out_end(const tsc_dispatch_t *d, tsc_dispatch_out_t *out);
/* An event into the record and into out. */
#if defined(__GNUC__)
__attribute__((format(printf, 6, 7)))
#endif
void tsc_dispatch_event(tsc_dispatch_t *d, tsc_dispatch_out_t *out, uint64_t now_us, tsc_dispatch_event_type_t type, uint8_t node,
                   const char *fmt, ...);
void tsc_dispatch_finish(tsc_dispatch_t *d, int code);
bool tsc_dispatch_usable(const tsc_dispatch_robot_t *r); /* READY, with a pose */
/* The plan's robots, or (members_only false, no plan) the usable ones; returns the count. */
size_t tsc_dispatch_collect(const tsc_dispatch_t *d, bool members_only, uint8_t *nodes);
double tsc_dispatch_cost_at(const tsc_dispatch_t *d, const uint8_t *nodes, size_t m, const double *px, const double *py,
                       uint32_t *assign);
double tsc_dispatch_cost_measured(const tsc_dispatch_t *d, const uint8_t *nodes, size_t m, uint32_t *assign);
/* Sends what r's link has due, recording first waypoint transmissions. */
void tsc_dispatch_poll_link(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out);

/* tsc_dispatch_fleet.c */
void tsc_dispatch_start_config(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out);
void tsc_dispatch_on_robot_frame(tsc_dispatch_t *d, uint64_t now_us, const tsc_can_frame_t *f, const tsc_codec_msg_t *msg,
                            tsc_dispatch_out_t *out);

/* tsc_dispatch_plan.c */
void tsc_dispatch_request_plan(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out, const char *why);
/* r leaves the plan (its link cancelled); re-plans if it was in it. */
void tsc_dispatch_leave_plan(tsc_dispatch_t *d, tsc_dispatch_robot_t *r, uint64_t now_us, tsc_dispatch_out_t *out, const char *why);
void tsc_dispatch_plan_tick(tsc_dispatch_t *d, uint64_t now_us, tsc_dispatch_out_t *out);
void tsc_dispatch_sample_H(tsc_dispatch_t *d, uint64_t now_us);
size_t tsc_dispatch_count_role(const tsc_dispatch_t *d, tsc_dispatch_role_t role);

#endif
