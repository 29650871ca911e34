/* The dispatcher's error codes, one set for every tsc_dispatch_* module (core, link, client
 * set, jobs, logs, files). A function that can fail returns int: 0 (or a non-negative count
 * or outcome) on success, one of these on failure; each header says which. The exceptions
 * are documented where they are: tsc_dispatch_job_run returns the optimizer's TSC_OPT_* code,
 * tsc_dispatch_sec_* the TSC_SEC_* codes of proto/tsc_sec.h, tsc_dispatch_parse the command
 * line's TSC_CLI_EVALUE. */
#ifndef TSC_DISPATCH_ERR_H
#define TSC_DISPATCH_ERR_H

typedef enum {
    TSC_DISPATCH_OK = 0,
    TSC_DISPATCH_EINVAL = -1,   /* an argument out of range: node id, speed, name, empty set */
    TSC_DISPATCH_ENOMEM = -2,   /* an allocation failed; the state is as before the call */
    TSC_DISPATCH_EPARSE = -3,   /* bad input text (a file or a command); the message says where */
    TSC_DISPATCH_EREFUSED = -4, /* a valid command that does not apply: no such client, the last one */
    TSC_DISPATCH_EFULL = -5,    /* the epoch takes no more waypoints */
    TSC_DISPATCH_EIO = -6       /* a file could not be opened, read, written or renamed */
} tsc_dispatch_status_t;

#endif
