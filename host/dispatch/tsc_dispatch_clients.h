/* The client set the dispatcher serves, and the stdin commands that edit it.
 *
 * A clients file is parsed by the shared CSV reader (plan/tsc_csv.h: header x,y or x,y,w)
 * and must also fit the bus: every coordinate within +-TSC_DISPATCH_CLIENT_LIMIT_M, the range of
 * TSC_WAYPOINT.X_m/Y_m (a plan's targets lie in the hull of the clients and the robots).
 * Weights default to 1. Commands, one per line:
 *     add X Y [W]      append a client (metres; weight, default 1)
 *     remove INDEX     remove the client at 0-based INDEX (the order of summary.json)
 *     remove X Y       remove the client nearest to (X, Y), if within TSC_DISPATCH_CLIENT_MATCH_M
 *     gone N           robot N was taken off the floor (the dispatcher forgets it; not a
 *                      client edit: tsc_dispatch_cmd_apply refuses it)
 * Blank lines and lines starting with '#' are ignored. The last client cannot be removed.
 * Pure (no I/O); the set is heap-allocated.
 */
#ifndef TSC_DISPATCH_CLIENTS_H
#define TSC_DISPATCH_CLIENTS_H

#include <stdbool.h>
#include <stddef.h>

#include "dispatch/tsc_dispatch_err.h"

#define TSC_DISPATCH_CLIENT_LIMIT_M 500.0
#define TSC_DISPATCH_CLIENT_MATCH_M 0.01
#define TSC_DISPATCH_CLIENTS_ERR_MAX 320u

typedef struct {
    size_t n;
    size_t cap;
    double *x_m;
    double *y_m;
    double *w;     /* always present; 1 where the file or command gave none */
} tsc_dispatch_clients_t;

typedef enum {
    TSC_DISPATCH_CMD_NONE = 0,      /* blank or comment */
    TSC_DISPATCH_CMD_ADD,
    TSC_DISPATCH_CMD_REMOVE_INDEX,
    TSC_DISPATCH_CMD_REMOVE_AT,
    TSC_DISPATCH_CMD_GONE           /* index: the node id, 1..127 */
} tsc_dispatch_cmd_kind_t;

typedef struct {
    tsc_dispatch_cmd_kind_t kind;
    double x_m, y_m, w;
    size_t index;
} tsc_dispatch_cmd_t;

/* Parses a whole clients file held in buf (file names it in messages). Returns 0 and fills
 * *out (which must be empty or freed), or TSC_DISPATCH_EPARSE (bad text, a client outside the
 * bus range) or TSC_DISPATCH_ENOMEM with "FILE:LINE: ..." or "FILE: ..." in err; *out is then
 * empty. */
int tsc_dispatch_clients_parse(const char *buf, size_t len, const char *file, tsc_dispatch_clients_t *out,
                          char *err, size_t err_size);

/* Deep copy; returns 0 or TSC_DISPATCH_ENOMEM (*dst empty). */
int tsc_dispatch_clients_copy(tsc_dispatch_clients_t *dst, const tsc_dispatch_clients_t *src);

/* True if both sets hold the same clients in the same order. */
bool tsc_dispatch_clients_equal(const tsc_dispatch_clients_t *a, const tsc_dispatch_clients_t *b);

void tsc_dispatch_clients_free(tsc_dispatch_clients_t *c);

/* The mean arrival time of a plan with cost H_s: H / the clients' total weight, the one
 * definition every log line, summary, table and plot uses (tsc-plan's mean_arrival_s too).
 * NAN for an empty set. Cost O(n). */
double tsc_dispatch_mean_arrival_s(const tsc_dispatch_clients_t *c, double H_s);

/* Parses one command line. Returns 0 (cmd filled; NONE for blank lines), or
 * TSC_DISPATCH_EPARSE with the reason in err. */
int tsc_dispatch_cmd_parse(const char *line, tsc_dispatch_cmd_t *cmd, char *err, size_t err_size);

/* Applies a command to the set. Returns 0 with what was done in msg ("added client 200 at
 * (1.000, 2.000) w 1"), or with the reason in msg (set unchanged): TSC_DISPATCH_EREFUSED (no
 * such client, or the last one), TSC_DISPATCH_EINVAL (not a client edit: NONE, GONE) or
 * TSC_DISPATCH_ENOMEM. */
int tsc_dispatch_cmd_apply(const tsc_dispatch_cmd_t *cmd, tsc_dispatch_clients_t *c, char *msg, size_t msg_size);

#endif
