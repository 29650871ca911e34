/* JSON values for the host's reports (tsc-plan's plan, the dispatcher's summary.json): one
 * number format and one string escape for every JSON file the host writes. */
#ifndef TSC_JSON_H
#define TSC_JSON_H

#include <stdio.h>

/* v as %.15g, %.16g or %.17g, the first that reads back to the same double (%g drops
 * trailing zeros, so 0.1 is "0.1"); `null` when v is not finite (JSON has no NaN or
 * infinity). At most 3 snprintf and strtod calls. */
void tsc_json_number(FILE *f, double v);

/* s as a JSON string: quotes, `"` and `\` escaped, control characters as \u00XX. */
void tsc_json_string(FILE *f, const char *s);

#endif
