/* CSV reader: line splitting across chunks, header check, strict field parsing. */
#include "plan/tsc_csv.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FIELD_MAX 64u   /* longest number text accepted */
#define SHOW_MAX 40u    /* longest field text quoted in a message */
#define CAP_START 1024u

static const char *const CLIENT_COLS[] = {"x", "y", "w"};
static const char *const ROBOT_COLS[] = {"id", "x", "y", "theta", "speed", "radius_m"};

typedef struct {
    const char *s;
    size_t len;
} span_t;

__attribute__((format(printf, 3, 4))) static int fail(tsc_csv_reader_t *r, bool with_line,
                                                        const char *fmt, ...)
{
    int off = with_line ? snprintf(r->err, sizeof r->err, "%s:%zu: ", r->file, r->line)
                        : snprintf(r->err, sizeof r->err, "%s: ", r->file);
    if (off < 0 || (size_t)off >= sizeof r->err) {
        off = (int)sizeof r->err - 1;
    }
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(r->err + off, sizeof r->err - (size_t)off, fmt, ap);
    va_end(ap);
    r->failed = true;
    return TSC_CSV_EPARSE;
}

/* Field text for a message: at most SHOW_MAX bytes, non-printables as '?'. */
static void show(span_t f, char *out)
{
    const size_t n = f.len < SHOW_MAX ? f.len : SHOW_MAX;
    for (size_t k = 0; k < n; k++) {
        const unsigned char c = (unsigned char)f.s[k];
        out[k] = (c >= 0x20 && c < 0x7f && c != '"') ? (char)c : '?';
    }
    out[n] = '\0';
    if (f.len > SHOW_MAX) {
        memcpy(out + n, "...", 4);
    }
}

static span_t trim(span_t f)
{
    while (f.len > 0 && (f.s[0] == ' ' || f.s[0] == '\t')) {
        f.s++;
        f.len--;
    }
    while (f.len > 0 && (f.s[f.len - 1] == ' ' || f.s[f.len - 1] == '\t')) {
        f.len--;
    }
    return f;
}

/* Splits a line on commas into at most max fields; returns the number found. */
static size_t split(const char *s, size_t len, span_t *fields, size_t max)
{
    size_t n = 0;
    size_t start = 0;
    for (size_t k = 0; k <= len; k++) {
        if (k == len || s[k] == ',') {
            if (n < max) {
                fields[n] = trim((span_t){s + start, k - start});
            }
            n++;
            start = k + 1;
        }
    }
    return n;
}

static bool is_number_char(char c)
{
    return (c >= '0' && c <= '9') || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E';
}

static int parse_double(tsc_csv_reader_t *r, span_t f, const char *name, double *out)
{
    char shown[SHOW_MAX + 4];
    char text[FIELD_MAX + 1];
    if (f.len == 0) {
        return fail(r, true, "field '%s': empty", name);
    }
    show(f, shown);
    if (f.len > FIELD_MAX) {
        return fail(r, true, "field '%s': not a number: \"%s\"", name, shown);
    }
    memcpy(text, f.s, f.len);
    text[f.len] = '\0';
    bool plain = true;
    for (size_t k = 0; k < f.len; k++) {
        plain = plain && is_number_char(text[k]);
    }
    errno = 0;
    char *end = NULL;
    const double v = strtod(text, &end);
    const bool whole = end == text + f.len;
    if (whole && !isfinite(v)) {
        return fail(r, true, "field '%s': %s value refused: \"%s\"", name,
                    plain ? "out-of-range" : "NaN or infinite", shown);
    }
    if (!plain || !whole) {
        return fail(r, true, "field '%s': not a number: \"%s\"", name, shown);
    }
    *out = v;
    return TSC_CSV_OK;
}

static int parse_id(tsc_csv_reader_t *r, span_t f, uint32_t *out)
{
    char shown[SHOW_MAX + 4];
    uint64_t v = 0;
    if (f.len == 0) {
        return fail(r, true, "field 'id': empty");
    }
    show(f, shown);
    for (size_t k = 0; k < f.len; k++) {
        const char c = f.s[k];
        if (c < '0' || c > '9') {
            return fail(r, true, "field 'id': not a non-negative integer: \"%s\"", shown);
        }
        v = v * 10u + (uint64_t)(c - '0');
        if (v > UINT32_MAX) {
            return fail(r, true, "field 'id': above 4294967295: \"%s\"", shown);
        }
    }
    *out = (uint32_t)v;
    return TSC_CSV_OK;
}

static bool span_is(span_t f, const char *word)
{
    return f.len == strlen(word) && memcmp(f.s, word, f.len) == 0;
}

static int parse_header(tsc_csv_reader_t *r, span_t text, const span_t *fields, size_t n)
{
    char shown[SHOW_MAX + 4];
    const bool clients = r->kind == TSC_CSV_CLIENTS;
    const char *const *cols = clients ? CLIENT_COLS : ROBOT_COLS;
    const size_t lo = clients ? 2u : 5u;
    const size_t hi = clients ? 3u : 6u;
    bool ok = n >= lo && n <= hi;
    for (size_t k = 0; ok && k < n; k++) {
        ok = span_is(fields[k], cols[k]);
    }
    if (!ok) {
        show(text, shown);
        return fail(r, true, "bad header \"%s\": expected %s", shown,
                    clients ? "\"x,y\" or \"x,y,w\"" : "\"id,x,y,theta,speed\" or \"id,x,y,theta,speed,radius_m\"");
    }
    r->ncol = n;
    return TSC_CSV_OK;
}

static int grow(tsc_csv_reader_t *r)
{
    if (r->kind == TSC_CSV_CLIENTS ? r->clients.n < r->cap : r->robots.n < r->cap) {
        return TSC_CSV_OK;
    }
    const size_t cap = r->cap == 0 ? CAP_START : r->cap * 2u;
    double **cols[6];
    size_t ncols = 0;
    if (r->kind == TSC_CSV_CLIENTS) {
        cols[ncols++] = &r->clients.x_m;
        cols[ncols++] = &r->clients.y_m;
        if (r->ncol == 3u) {
            cols[ncols++] = &r->clients.w;
        }
    } else {
        cols[ncols++] = &r->robots.x_m;
        cols[ncols++] = &r->robots.y_m;
        cols[ncols++] = &r->robots.theta_rad;
        cols[ncols++] = &r->robots.speed_m_s;
        if (r->ncol == 6u) {
            cols[ncols++] = &r->robots.radius_m;
        }
        uint32_t *id = realloc(r->robots.id, cap * sizeof *id);
        size_t *line = id != NULL ? realloc(r->robot_line, cap * sizeof *line) : NULL;
        if (id != NULL) {
            r->robots.id = id;
        }
        if (line == NULL) {
            return TSC_CSV_ENOMEM;
        }
        r->robot_line = line;
    }
    for (size_t k = 0; k < ncols; k++) {
        double *p = realloc(*cols[k], cap * sizeof *p);
        if (p == NULL) {
            return TSC_CSV_ENOMEM;
        }
        *cols[k] = p;
    }
    r->cap = cap;
    return TSC_CSV_OK;
}

static int check_coord(tsc_csv_reader_t *r, const char *name, double v)
{
    if (fabs(v) > TSC_CSV_MAX_COORD_M) {
        return fail(r, true, "field '%s': |%g| exceeds %g m", name, v, TSC_CSV_MAX_COORD_M);
    }
    return TSC_CSV_OK;
}

static int client_row(tsc_csv_reader_t *r, const span_t *f)
{
    double v[3] = {0.0, 0.0, 1.0};
    for (size_t k = 0; k < r->ncol; k++) {
        if (parse_double(r, f[k], CLIENT_COLS[k], &v[k]) != TSC_CSV_OK) {
            return TSC_CSV_EPARSE;
        }
    }
    if (check_coord(r, "x", v[0]) != TSC_CSV_OK || check_coord(r, "y", v[1]) != TSC_CSV_OK) {
        return TSC_CSV_EPARSE;
    }
    if (!(v[2] > 0.0)) {
        return fail(r, true, "field 'w': weight must be > 0, got %g", v[2]);
    }
    if (grow(r) != TSC_CSV_OK) {
        (void)fail(r, true, "out of memory");
        return TSC_CSV_ENOMEM;
    }
    tsc_csv_clients_t *c = &r->clients;
    c->x_m[c->n] = v[0];
    c->y_m[c->n] = v[1];
    if (c->w != NULL) {
        c->w[c->n] = v[2];
    }
    c->n++;
    return TSC_CSV_OK;
}

static int robot_row(tsc_csv_reader_t *r, const span_t *f)
{
    uint32_t id = 0;
    double v[6] = {0.0, 0.0, 0.0, 0.0, 0.0, TSC_CSV_DEFAULT_RADIUS_M};
    if (parse_id(r, f[0], &id) != TSC_CSV_OK) {
        return TSC_CSV_EPARSE;
    }
    for (size_t k = 1; k < r->ncol; k++) {
        if (parse_double(r, f[k], ROBOT_COLS[k], &v[k]) != TSC_CSV_OK) {
            return TSC_CSV_EPARSE;
        }
    }
    if (check_coord(r, "x", v[1]) != TSC_CSV_OK || check_coord(r, "y", v[2]) != TSC_CSV_OK) {
        return TSC_CSV_EPARSE;
    }
    if (!(v[4] >= TSC_CSV_MIN_SPEED_M_S && v[4] <= TSC_CSV_MAX_SPEED_M_S)) {
        return fail(r, true, "field 'speed': must be in [%g, %g] m/s, got %g",
                    TSC_CSV_MIN_SPEED_M_S, TSC_CSV_MAX_SPEED_M_S, v[4]);
    }
    if (!(v[5] >= TSC_CSV_MIN_RADIUS_M && v[5] <= TSC_CSV_MAX_RADIUS_M)) {
        return fail(r, true, "field 'radius_m': must be in [%g, %g] m, got %g", TSC_CSV_MIN_RADIUS_M,
                    TSC_CSV_MAX_RADIUS_M, v[5]);
    }
    if (grow(r) != TSC_CSV_OK) {
        (void)fail(r, true, "out of memory");
        return TSC_CSV_ENOMEM;
    }
    tsc_csv_robots_t *b = &r->robots;
    b->id[b->n] = id;
    b->x_m[b->n] = v[1];
    b->y_m[b->n] = v[2];
    b->theta_rad[b->n] = v[3];
    b->speed_m_s[b->n] = v[4];
    if (b->radius_m != NULL) {
        b->radius_m[b->n] = v[5];
    }
    r->robot_line[b->n] = r->line;
    b->n++;
    return TSC_CSV_OK;
}

static int line(tsc_csv_reader_t *r, const char *s, size_t len)
{
    span_t fields[6];
    r->line++;
    if (r->line == 1u && len >= 3u && memcmp(s, "\xEF\xBB\xBF", 3) == 0) {
        s += 3;
        len -= 3u;
    }
    if (len > 0 && s[len - 1] == '\r') {
        len--;
    }
    if (len == 0) {
        return fail(r, true, "empty line");
    }
    const size_t max = r->kind == TSC_CSV_CLIENTS ? 3u : 6u;
    const size_t n = split(s, len, fields, max);
    if (r->ncol == 0) {
        return parse_header(r, (span_t){s, len}, fields, n);
    }
    if (n != r->ncol) {
        return fail(r, true, "expected %zu fields, got %zu", r->ncol, n);
    }
    return r->kind == TSC_CSV_CLIENTS ? client_row(r, fields) : robot_row(r, fields);
}

void tsc_csv_init(tsc_csv_reader_t *r, tsc_csv_kind_t kind, const char *file)
{
    memset(r, 0, offsetof(tsc_csv_reader_t, carry));
    r->kind = kind;
    r->file = file;
    r->err[0] = '\0';
}

static int too_long(tsc_csv_reader_t *r)
{
    r->line++;
    return fail(r, true, "line longer than %u bytes", TSC_CSV_LINE_MAX);
}

int tsc_csv_feed(tsc_csv_reader_t *r, const char *buf, size_t len)
{
    const char *p = buf;
    const char *end = buf + len;
    if (r->failed) {
        return TSC_CSV_EPARSE;
    }
    if (r->carry_len > 0 && p < end) {
        const char *nl = memchr(p, '\n', (size_t)(end - p));
        const size_t take = (size_t)((nl != NULL ? nl : end) - p);
        if (r->carry_len + take > TSC_CSV_LINE_MAX) {
            return too_long(r);
        }
        memcpy(r->carry + r->carry_len, p, take);
        r->carry_len += take;
        if (nl == NULL) {
            return TSC_CSV_OK;
        }
        const size_t n = r->carry_len;
        r->carry_len = 0;
        const int rc = line(r, r->carry, n);
        if (rc != TSC_CSV_OK) {
            return rc;
        }
        p = nl + 1;
    }
    while (p < end) {
        const char *nl = memchr(p, '\n', (size_t)(end - p));
        if (nl == NULL) {
            const size_t rest = (size_t)(end - p);
            if (rest > TSC_CSV_LINE_MAX) {
                return too_long(r);
            }
            memcpy(r->carry, p, rest);
            r->carry_len = rest;
            break;
        }
        if ((size_t)(nl - p) > TSC_CSV_LINE_MAX) {
            return too_long(r);
        }
        const int rc = line(r, p, (size_t)(nl - p));
        if (rc != TSC_CSV_OK) {
            return rc;
        }
        p = nl + 1;
    }
    return TSC_CSV_OK;
}

typedef struct {
    uint32_t id;
    size_t line;
} id_line_t;

static int cmp_id_line(const void *a, const void *b)
{
    const id_line_t *x = a, *y = b;
    if (x->id != y->id) {
        return x->id < y->id ? -1 : 1;
    }
    return x->line < y->line ? -1 : (x->line > y->line);
}

static int check_duplicates(tsc_csv_reader_t *r)
{
    const size_t n = r->robots.n;
    id_line_t *v = malloc(n * sizeof *v);
    if (v == NULL) {
        return fail(r, false, "out of memory");
    }
    for (size_t k = 0; k < n; k++) {
        v[k] = (id_line_t){r->robots.id[k], r->robot_line[k]};
    }
    qsort(v, n, sizeof *v, cmp_id_line);
    /* Report the duplicate that appears earliest in the file. */
    size_t worst = 0;
    for (size_t k = 1; k < n; k++) {
        if (v[k].id == v[k - 1].id && (worst == 0 || v[k].line < v[worst].line)) {
            worst = k;
        }
    }
    int rc = TSC_CSV_OK;
    if (worst > 0) {
        size_t first = worst;
        while (first > 0 && v[first - 1].id == v[worst].id) {
            first--;
        }
        r->line = v[worst].line;
        rc = fail(r, true, "field 'id': duplicate robot id %u (first on line %zu)",
                  (unsigned)v[worst].id, v[first].line);
    }
    free(v);
    return rc;
}

int tsc_csv_finish(tsc_csv_reader_t *r)
{
    if (r->failed) {
        return TSC_CSV_EPARSE;
    }
    if (r->carry_len > 0) {
        const size_t n = r->carry_len;
        r->carry_len = 0;
        const int rc = line(r, r->carry, n);
        if (rc != TSC_CSV_OK) {
            return rc;
        }
    }
    if (r->ncol == 0) {
        return fail(r, false, "empty file (no header)");
    }
    if (r->kind == TSC_CSV_CLIENTS) {
        return r->clients.n == 0 ? fail(r, false, "no clients") : TSC_CSV_OK;
    }
    if (r->robots.n == 0) {
        return fail(r, false, "no robots");
    }
    return check_duplicates(r);
}

void tsc_csv_take_clients(tsc_csv_reader_t *r, tsc_csv_clients_t *out)
{
    *out = r->clients;
    memset(&r->clients, 0, sizeof r->clients);
}

void tsc_csv_take_robots(tsc_csv_reader_t *r, tsc_csv_robots_t *out)
{
    *out = r->robots;
    memset(&r->robots, 0, sizeof r->robots);
}

void tsc_csv_clients_free(tsc_csv_clients_t *c)
{
    free(c->x_m);
    free(c->y_m);
    free(c->w);
    memset(c, 0, sizeof *c);
}

void tsc_csv_robots_free(tsc_csv_robots_t *b)
{
    free(b->id);
    free(b->x_m);
    free(b->y_m);
    free(b->theta_rad);
    free(b->speed_m_s);
    free(b->radius_m);
    memset(b, 0, sizeof *b);
}

void tsc_csv_free(tsc_csv_reader_t *r)
{
    tsc_csv_clients_free(&r->clients);
    tsc_csv_robots_free(&r->robots);
    free(r->robot_line);
    r->robot_line = NULL;
}

static void copy_err(const tsc_csv_reader_t *r, char *err, size_t err_size)
{
    if (err != NULL && err_size > 0) {
        (void)snprintf(err, err_size, "%s", r->err);
    }
}

/* init, feed the whole buffer, finish; the reader is left for the caller to take from. */
static int parse_all(tsc_csv_reader_t *r, tsc_csv_kind_t kind, const char *buf, size_t len,
                     const char *file, char *err, size_t err_size)
{
    tsc_csv_init(r, kind, file);
    int rc = tsc_csv_feed(r, buf, len);
    if (rc == TSC_CSV_OK) {
        rc = tsc_csv_finish(r);
    }
    copy_err(r, err, err_size);
    return rc;
}

int tsc_csv_parse_clients(const char *buf, size_t len, const char *file, tsc_csv_clients_t *out,
                          char *err, size_t err_size)
{
    memset(out, 0, sizeof *out);
    tsc_csv_reader_t *r = malloc(sizeof *r);
    if (r == NULL) {
        return TSC_CSV_ENOMEM;
    }
    const int rc = parse_all(r, TSC_CSV_CLIENTS, buf, len, file, err, err_size);
    if (rc == TSC_CSV_OK) {
        tsc_csv_take_clients(r, out);
    }
    tsc_csv_free(r);
    free(r);
    return rc;
}

int tsc_csv_parse_robots(const char *buf, size_t len, const char *file, tsc_csv_robots_t *out,
                         char *err, size_t err_size)
{
    memset(out, 0, sizeof *out);
    tsc_csv_reader_t *r = malloc(sizeof *r);
    if (r == NULL) {
        return TSC_CSV_ENOMEM;
    }
    const int rc = parse_all(r, TSC_CSV_ROBOTS, buf, len, file, err, err_size);
    if (rc == TSC_CSV_OK) {
        tsc_csv_take_robots(r, out);
    }
    tsc_csv_free(r);
    free(r);
    return rc;
}
