/* tsc-dispatch's command line: options into a tsc_dispatch_opts_t (and a dispatcher
 * configuration), with a clear message for every refusal. */
#ifndef TSC_DISPATCH_CLI_H
#define TSC_DISPATCH_CLI_H

#include <stdbool.h>

#include "dispatch/tsc_dispatch.h"

#define TSC_DISPATCH_EXIT_USAGE 2 /* tsc-dispatch's exit status for bad usage or input */
#define TSC_DISPATCH_HELP 3       /* tsc_dispatch_parse's outcome: --help was printed */

typedef struct {
    const char *can;
    const char *clients;
    const char *robots_file;
    const char *log_dir;
    const char *scenario;
    double speedup;
    double timeout_s;
    double progress_s;
    bool until_deployed;
    bool quiet;
    bool method_given;
    const char *key_file;   /* NULL with insecure */
    bool insecure;
    tsc_dispatch_config_t cfg;
} tsc_dispatch_opts_t;


/* Parses argv. Returns 0 to run, TSC_DISPATCH_HELP after printing --help to stdout, or
 * TSC_CLI_EVALUE (port/linux/tsc_cli.h) after a message on stderr (tsc-dispatch then exits
 * with TSC_DISPATCH_EXIT_USAGE). */
int tsc_dispatch_parse(int argc, char **argv, tsc_dispatch_opts_t *o);

#endif
