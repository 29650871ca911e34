/* Command-line values: see tsc_cli.h. */
#include "port/linux/tsc_cli.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

int tsc_cli_number(const char *text, double lo, double hi, double *out)
{
    if (text == NULL || isspace((unsigned char)text[0])) {
        return TSC_CLI_EVALUE; /* strtod would skip leading space */
    }
    char *end = NULL;
    errno = 0;
    const double v = strtod(text, &end);
    if (errno != 0 || end == text || *end != '\0' || !isfinite(v) || v < lo || v > hi) {
        return TSC_CLI_EVALUE;
    }
    *out = v;
    return 0;
}

int tsc_cli_integer(const char *text, uint64_t lo, uint64_t hi, uint64_t *out)
{
    if (text == NULL || text[0] < '0' || text[0] > '9') {
        return TSC_CLI_EVALUE; /* strtoull would take a sign or leading space */
    }
    char *end = NULL;
    errno = 0;
    const unsigned long long v = strtoull(text, &end, 10);
    if (errno != 0 || *end != '\0' || v < lo || v > hi) {
        return TSC_CLI_EVALUE;
    }
    *out = (uint64_t)v;
    return 0;
}

int tsc_cli_option_number(const char *prog, const char *opt, const char *text, double lo, double hi,
                          const char *what, double *out)
{
    if (tsc_cli_number(text, lo, hi, out) == 0) {
        return 0;
    }
    if (what != NULL) {
        fprintf(stderr, "%s: %s: '%s' is not %s\n", prog, opt, text, what);
    } else {
        fprintf(stderr, "%s: %s: '%s' is not a number in [%g, %g]\n", prog, opt, text, lo, hi);
    }
    return TSC_CLI_EVALUE;
}

int tsc_cli_option_u32(const char *prog, const char *opt, const char *text, uint32_t lo, uint32_t hi,
                       uint32_t *out)
{
    uint64_t v = 0;
    if (tsc_cli_integer(text, lo, hi, &v) == 0) {
        *out = (uint32_t)v;
        return 0;
    }
    fprintf(stderr, "%s: %s: '%s' is not an integer in [%lu, %lu]\n", prog, opt, text, (unsigned long)lo,
            (unsigned long)hi);
    return TSC_CLI_EVALUE;
}
