/* tsc-dispatch's files: the clients and robots CSVs (through the shared reader) and the
 * --log folder, whose files are written under temporary names and renamed when complete. */
#ifndef TSC_DISPATCH_FILES_H
#define TSC_DISPATCH_FILES_H

#include <stdio.h>

#include "dispatch/tsc_dispatch.h"
#include "dispatch/tsc_dispatch_log.h"

typedef struct {
    char dir[4096];  /* empty: no --log */
    FILE *traj;      /* trajectories.csv, being written */
    FILE *bus;       /* bus.log, being written */
    char traj_tmp[4200], bus_tmp[4200];
} tsc_dispatch_logs_t;

/* Reads and parses a clients file. Returns 0, or with "FILE:LINE: ..." or "cannot open
 * FILE: ..." in err: TSC_DISPATCH_EIO (cannot open or read it), TSC_DISPATCH_EPARSE or
 * TSC_DISPATCH_ENOMEM (tsc_dispatch_clients_parse). */
int tsc_dispatch_load_clients(const char *path, tsc_dispatch_clients_t *out, char *err, size_t err_size);

/* Reads a robots file (id,x,y,theta,speed) and gives each robot its speed. Returns 0, or
 * after a message on stderr TSC_DISPATCH_EIO (cannot open or read it), TSC_DISPATCH_EPARSE
 * (bad text, an id that is no node id, a speed out of range) or TSC_DISPATCH_ENOMEM. */
int tsc_dispatch_load_speeds(const char *path, tsc_dispatch_t *d);

/* Creates dir (and its parents) and opens the streamed logs; dir NULL: no logs. Returns 0, or
 * TSC_DISPATCH_EIO after a message on stderr. */
int tsc_dispatch_logs_open(tsc_dispatch_logs_t *l, const char *dir);

/* Completes trajectories.csv and bus.log and writes summary.json, each renamed into place.
 * Returns 0, or after a message on stderr TSC_DISPATCH_EIO, or TSC_DISPATCH_ENOMEM (the
 * summary's). */
int tsc_dispatch_logs_close(tsc_dispatch_logs_t *l, const tsc_dispatch_t *d, const tsc_dispatch_log_meta_t *meta);

#endif
