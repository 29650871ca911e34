/* CSV reader for client and robot files: a pure parser over memory (no I/O), fed in chunks
 * so a large file never has to be in memory whole, or parsed from one buffer.
 *
 * Clients: header `x,y` or `x,y,w` (metres, weight). Robots: header `id,x,y,theta,speed`
 * (integer id, metres, radians, m/s), optionally followed by `radius_m` (footprint, metres). Fields may be padded with spaces or tabs; lines end in
 * LF or CRLF; a UTF-8 byte-order mark before the header is skipped; the last line may lack
 * its newline.
 *
 * Refused, with "FILE:LINE: field 'NAME': why" (or "FILE:LINE: why" for whole lines):
 * a bad header, an empty line, too many or too few fields, an empty field, text that is not
 * a decimal number, NaN or infinite values, |coordinate| > TSC_CSV_MAX_COORD_M, weights <= 0,
 * speeds outside [TSC_CSV_MIN_SPEED_M_S, TSC_CSV_MAX_SPEED_M_S], footprint radii outside
 * [TSC_CSV_MIN_RADIUS_M, TSC_CSV_MAX_RADIUS_M], ids that are not integers in
 * [0, 4294967295], duplicate robot ids, lines longer than TSC_CSV_LINE_MAX, and files with no
 * data rows ("FILE: no clients" / "FILE: no robots"). */
#ifndef TSC_CSV_H
#define TSC_CSV_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define TSC_CSV_LINE_MAX 1024u
#define TSC_CSV_ERR_MAX 320u
#define TSC_CSV_MAX_COORD_M 1e9
#define TSC_CSV_MIN_SPEED_M_S 1e-6
#define TSC_CSV_MAX_SPEED_M_S 1e3
#define TSC_CSV_MIN_RADIUS_M 0.05      /* the robots' footprint range (firmware/core/tsc_safety.h) */
#define TSC_CSV_MAX_RADIUS_M 2.5
#define TSC_CSV_DEFAULT_RADIUS_M 0.177 /* a Kobuki */

typedef enum {
    TSC_CSV_OK = 0,
    TSC_CSV_EPARSE = -1, /* bad input; the message is in err */
    TSC_CSV_ENOMEM = -2  /* an allocation failed */
} tsc_csv_status_t;

typedef enum { TSC_CSV_CLIENTS = 0, TSC_CSV_ROBOTS = 1 } tsc_csv_kind_t;

/* Parsed clients, in file order. w is NULL when the file has no w column. */
typedef struct {
    size_t n;
    double *x_m;
    double *y_m;
    double *w;
} tsc_csv_clients_t;

/* Parsed robots, in file order. radius_m is NULL when the file has no radius_m column. */
typedef struct {
    size_t n;
    uint32_t *id;
    double *x_m;
    double *y_m;
    double *theta_rad;
    double *speed_m_s;
    double *radius_m;
} tsc_csv_robots_t;

/* Reader state; the caller owns it (fields are private). */
typedef struct {
    tsc_csv_kind_t kind;
    const char *file;
    size_t line;  /* lines seen so far */
    size_t ncol;  /* 0 until the header is read */
    size_t cap;
    tsc_csv_clients_t clients;
    tsc_csv_robots_t robots;
    size_t *robot_line;
    size_t carry_len;
    bool failed;
    char carry[TSC_CSV_LINE_MAX + 1u];
    char err[TSC_CSV_ERR_MAX];
} tsc_csv_reader_t;

/* Starts a reader. file (kept by pointer, must outlive the reader) names the input in
 * messages. Cost O(1); allocates nothing. */
void tsc_csv_init(tsc_csv_reader_t *r, tsc_csv_kind_t kind, const char *file);

/* Parses the next len bytes (lines may span chunks). Returns TSC_CSV_OK, or an error with
 * the message in r->err; after an error every call fails again. Cost O(len) plus
 * amortised O(1) growth per row. */
int tsc_csv_feed(tsc_csv_reader_t *r, const char *buf, size_t len);

/* Ends the input: the last line without a newline, emptiness, duplicate ids
 * (O(n log n)). Returns as tsc_csv_feed. */
int tsc_csv_finish(tsc_csv_reader_t *r);

/* Moves the parsed rows out after a successful finish (the reader keeps none). */
void tsc_csv_take_clients(tsc_csv_reader_t *r, tsc_csv_clients_t *out);
void tsc_csv_take_robots(tsc_csv_reader_t *r, tsc_csv_robots_t *out);

/* Frees whatever the reader still holds; safe after any call. */
void tsc_csv_free(tsc_csv_reader_t *r);

/* One buffer at once: init, feed, finish, take. Returns TSC_CSV_OK, or TSC_CSV_EPARSE or
 * TSC_CSV_ENOMEM with *out empty and the message in err (size err_size, may be NULL). */
int tsc_csv_parse_clients(const char *buf, size_t len, const char *file, tsc_csv_clients_t *out,
                          char *err, size_t err_size);
int tsc_csv_parse_robots(const char *buf, size_t len, const char *file, tsc_csv_robots_t *out,
                         char *err, size_t err_size);

void tsc_csv_clients_free(tsc_csv_clients_t *c);
void tsc_csv_robots_free(tsc_csv_robots_t *r);

#endif
