/* Command-line values for the Linux programs (the robot, tsc-plan, tsc-dispatch, tsc-sim,
 * the fault bridge): one parser and one wording of the error for all of them.
 *
 * A value is the whole argument: "1.5" is a number, "1.5x", "", " 2" and "nan" are not.
 * Functions return 0 with *out set, or TSC_CLI_EVALUE with *out untouched. O(strlen).
 */
#ifndef TSC_CLI_H
#define TSC_CLI_H

#include <stdint.h>

enum { TSC_CLI_EVALUE = -1 };

/* A finite decimal number in [lo, hi] (strtod syntax). */
int tsc_cli_number(const char *text, double lo, double hi, double *out);

/* A decimal integer of digits only (no sign, no space) in [lo, hi]. */
int tsc_cli_integer(const char *text, uint64_t lo, uint64_t hi, uint64_t *out);

/* tsc_cli_number for an option: on a bad value prints, on stderr,
 *     "<prog>: <opt>: '<text>' is not <what>"
 * with what = "a number in [lo, hi]" when NULL. */
int tsc_cli_option_number(const char *prog, const char *opt, const char *text, double lo, double hi,
                          const char *what, double *out);

/* tsc_cli_integer for an option with a 32-bit value: on a bad value prints, on stderr,
 *     "<prog>: <opt>: '<text>' is not an integer in [lo, hi]" */
int tsc_cli_option_u32(const char *prog, const char *opt, const char *text, uint32_t lo, uint32_t hi,
                       uint32_t *out);

#endif
