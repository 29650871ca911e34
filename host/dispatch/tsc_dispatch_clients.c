/* Client set and commands (see tsc_dispatch_clients.h). */
#include "dispatch/tsc_dispatch_clients.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plan/tsc_csv.h"

static int reserve(tsc_dispatch_clients_t *c, size_t n)
{
    if (n <= c->cap) {
        return 0;
    }
    size_t cap = c->cap < 16u ? 16u : c->cap;
    while (cap < n) {
        cap *= 2u;
    }
    double *x = realloc(c->x_m, cap * sizeof(double));
    if (x == NULL) {
        return TSC_DISPATCH_ENOMEM;
    }
    c->x_m = x;
    double *y = realloc(c->y_m, cap * sizeof(double));
    if (y == NULL) {
        return TSC_DISPATCH_ENOMEM;
    }
    c->y_m = y;
    double *w = realloc(c->w, cap * sizeof(double));
    if (w == NULL) {
        return TSC_DISPATCH_ENOMEM;
    }
    c->w = w;
    c->cap = cap;
    return 0;
}

double tsc_dispatch_mean_arrival_s(const tsc_dispatch_clients_t *c, double H_s)
{
    double w = 0.0;
    for (size_t j = 0; j < c->n; j++) {
        w += c->w[j];
    }
    return w > 0.0 ? H_s / w : (double)NAN;
}

void tsc_dispatch_clients_free(tsc_dispatch_clients_t *c)
{
    free(c->x_m);
    free(c->y_m);
    free(c->w);
    memset(c, 0, sizeof *c);
}

int tsc_dispatch_clients_parse(const char *buf, size_t len, const char *file, tsc_dispatch_clients_t *out,
                          char *err, size_t err_size)
{
    memset(out, 0, sizeof *out);
    tsc_csv_clients_t csv;
    const int csv_rc = tsc_csv_parse_clients(buf, len, file, &csv, err, err_size);
    if (csv_rc != TSC_CSV_OK) {
        return csv_rc == TSC_CSV_ENOMEM ? TSC_DISPATCH_ENOMEM : TSC_DISPATCH_EPARSE;
    }
    int rc = 0;
    for (size_t j = 0; j < csv.n; j++) {
        if (fabs(csv.x_m[j]) > TSC_DISPATCH_CLIENT_LIMIT_M || fabs(csv.y_m[j]) > TSC_DISPATCH_CLIENT_LIMIT_M) {
            snprintf(err, err_size, "%s:%zu: client (%g, %g) is outside the bus range of +-%g m", file,
                     j + 2u, csv.x_m[j], csv.y_m[j], TSC_DISPATCH_CLIENT_LIMIT_M);
            rc = TSC_DISPATCH_EPARSE;
            break;
        }
    }
    if (rc == 0 && reserve(out, csv.n) != 0) {
        snprintf(err, err_size, "%s: out of memory", file);
        rc = TSC_DISPATCH_ENOMEM;
    }
    if (rc == 0) {
        memcpy(out->x_m, csv.x_m, csv.n * sizeof(double));
        memcpy(out->y_m, csv.y_m, csv.n * sizeof(double));
        for (size_t j = 0; j < csv.n; j++) {
            out->w[j] = csv.w != NULL ? csv.w[j] : 1.0;
        }
        out->n = csv.n;
    } else {
        tsc_dispatch_clients_free(out);
    }
    tsc_csv_clients_free(&csv);
    return rc;
}

int tsc_dispatch_clients_copy(tsc_dispatch_clients_t *dst, const tsc_dispatch_clients_t *src)
{
    memset(dst, 0, sizeof *dst);
    if (reserve(dst, src->n) != 0) {
        tsc_dispatch_clients_free(dst);
        return TSC_DISPATCH_ENOMEM;
    }
    if (src->n > 0u) {
        memcpy(dst->x_m, src->x_m, src->n * sizeof(double));
        memcpy(dst->y_m, src->y_m, src->n * sizeof(double));
        memcpy(dst->w, src->w, src->n * sizeof(double));
    }
    dst->n = src->n;
    return 0;
}

bool tsc_dispatch_clients_equal(const tsc_dispatch_clients_t *a, const tsc_dispatch_clients_t *b)
{
    if (a->n != b->n) {
        return false;
    }
    for (size_t j = 0; j < a->n; j++) {
        if (a->x_m[j] != b->x_m[j] || a->y_m[j] != b->y_m[j] || a->w[j] != b->w[j]) {
            return false;
        }
    }
    return true;
}

/* ---- commands ------------------------------------------------------------------------- */

#define CMD_WORDS 5

static size_t split(char *s, char *words[CMD_WORDS])
{
    size_t n = 0;
    char *save = NULL;
    for (char *w = strtok_r(s, " \t\r\n", &save); w != NULL; w = strtok_r(NULL, " \t\r\n", &save)) {
        if (n == CMD_WORDS) {
            return CMD_WORDS + 1u;
        }
        words[n++] = w;
    }
    return n;
}

static int number(const char *s, double *v)
{
    char *end = NULL;
    errno = 0;
    *v = strtod(s, &end);
    return (errno == 0 && end != s && *end == '\0' && isfinite(*v)) ? 0 : TSC_DISPATCH_EPARSE;
}

static int coords(char **words, tsc_dispatch_cmd_t *cmd, char *err, size_t err_size)
{
    if (number(words[0], &cmd->x_m) != 0 || number(words[1], &cmd->y_m) != 0) {
        snprintf(err, err_size, "'%s %s' is not two numbers (metres)", words[0], words[1]);
        return TSC_DISPATCH_EPARSE;
    }
    if (fabs(cmd->x_m) > TSC_DISPATCH_CLIENT_LIMIT_M || fabs(cmd->y_m) > TSC_DISPATCH_CLIENT_LIMIT_M) {
        snprintf(err, err_size, "(%g, %g) is outside the bus range of +-%g m", cmd->x_m, cmd->y_m,
                 TSC_DISPATCH_CLIENT_LIMIT_M);
        return TSC_DISPATCH_EPARSE;
    }
    return 0;
}

static int parse_add(char **words, size_t n, tsc_dispatch_cmd_t *cmd, char *err, size_t err_size)
{
    if (n != 3u && n != 4u) {
        snprintf(err, err_size, "usage: add X Y [W]");
        return TSC_DISPATCH_EPARSE;
    }
    if (coords(words + 1, cmd, err, err_size) != 0) {
        return TSC_DISPATCH_EPARSE;
    }
    cmd->w = 1.0;
    if (n == 4u && (number(words[3], &cmd->w) != 0 || !(cmd->w > 0.0))) {
        snprintf(err, err_size, "weight '%s' is not a number > 0", words[3]);
        return TSC_DISPATCH_EPARSE;
    }
    cmd->kind = TSC_DISPATCH_CMD_ADD;
    return 0;
}

static int parse_remove(char **words, size_t n, tsc_dispatch_cmd_t *cmd, char *err, size_t err_size)
{
    if (n == 2u) {
        char *end = NULL;
        errno = 0;
        unsigned long long i = strtoull(words[1], &end, 10);
        if (errno != 0 || end == words[1] || *end != '\0' || words[1][0] == '-') {
            snprintf(err, err_size, "'%s' is not a client index (0, 1, ...)", words[1]);
            return TSC_DISPATCH_EPARSE;
        }
        cmd->kind = TSC_DISPATCH_CMD_REMOVE_INDEX;
        cmd->index = (size_t)i;
        return 0;
    }
    if (n == 3u) {
        cmd->kind = TSC_DISPATCH_CMD_REMOVE_AT;
        return coords(words + 1, cmd, err, err_size);
    }
    snprintf(err, err_size, "usage: remove INDEX | remove X Y");
    return TSC_DISPATCH_EPARSE;
}

static int parse_gone(char **words, size_t n, tsc_dispatch_cmd_t *cmd, char *err, size_t err_size)
{
    char *end = NULL;
    errno = 0;
    unsigned long node = n == 2u ? strtoul(words[1], &end, 10) : 0ul;
    if (n != 2u || errno != 0 || end == words[1] || *end != '\0' || words[1][0] == '-' || node < 1ul ||
        node > 127ul) {
        snprintf(err, err_size, "usage: gone N (a robot's node id, 1..127)");
        return TSC_DISPATCH_EPARSE;
    }
    cmd->kind = TSC_DISPATCH_CMD_GONE;
    cmd->index = (size_t)node;
    return 0;
}

int tsc_dispatch_cmd_parse(const char *line, tsc_dispatch_cmd_t *cmd, char *err, size_t err_size)
{
    memset(cmd, 0, sizeof *cmd);
    char buf[256];
    size_t len = strlen(line);
    if (len >= sizeof buf) {
        snprintf(err, err_size, "line too long (%zu characters)", len);
        return TSC_DISPATCH_EPARSE;
    }
    memcpy(buf, line, len + 1u);
    char *words[CMD_WORDS];
    size_t n = split(buf, words);
    if (n == 0u || words[0][0] == '#') {
        return 0;
    }
    if (n > CMD_WORDS) {
        snprintf(err, err_size, "too many words");
        return TSC_DISPATCH_EPARSE;
    }
    if (strcmp(words[0], "add") == 0) {
        return parse_add(words, n, cmd, err, err_size);
    }
    if (strcmp(words[0], "remove") == 0) {
        return parse_remove(words, n, cmd, err, err_size);
    }
    if (strcmp(words[0], "gone") == 0) {
        return parse_gone(words, n, cmd, err, err_size);
    }
    snprintf(err, err_size, "unknown command '%s' (add X Y [W], remove INDEX, remove X Y, gone N)", words[0]);
    return TSC_DISPATCH_EPARSE;
}

static void remove_at(tsc_dispatch_clients_t *c, size_t i)
{
    size_t tail = c->n - i - 1u;
    memmove(c->x_m + i, c->x_m + i + 1u, tail * sizeof(double));
    memmove(c->y_m + i, c->y_m + i + 1u, tail * sizeof(double));
    memmove(c->w + i, c->w + i + 1u, tail * sizeof(double));
    c->n--;
}

static int nearest(const tsc_dispatch_clients_t *c, double x, double y, size_t *best)
{
    double best_d = HUGE_VAL;
    for (size_t j = 0; j < c->n; j++) {
        double d = hypot(c->x_m[j] - x, c->y_m[j] - y);
        if (d < best_d) {
            best_d = d;
            *best = j;
        }
    }
    return best_d <= TSC_DISPATCH_CLIENT_MATCH_M ? 0 : TSC_DISPATCH_EREFUSED;
}

int tsc_dispatch_cmd_apply(const tsc_dispatch_cmd_t *cmd, tsc_dispatch_clients_t *c, char *msg, size_t msg_size)
{
    size_t i = 0;
    switch (cmd->kind) {
    case TSC_DISPATCH_CMD_ADD:
        if (reserve(c, c->n + 1u) != 0) {
            snprintf(msg, msg_size, "out of memory");
            return TSC_DISPATCH_ENOMEM;
        }
        c->x_m[c->n] = cmd->x_m;
        c->y_m[c->n] = cmd->y_m;
        c->w[c->n] = cmd->w;
        c->n++;
        snprintf(msg, msg_size, "added client %zu at (%.3f, %.3f) w %g", c->n - 1u, cmd->x_m, cmd->y_m, cmd->w);
        return 0;
    case TSC_DISPATCH_CMD_REMOVE_INDEX:
    case TSC_DISPATCH_CMD_REMOVE_AT:
        if (cmd->kind == TSC_DISPATCH_CMD_REMOVE_INDEX) {
            if (cmd->index >= c->n) {
                snprintf(msg, msg_size, "no client %zu (there are %zu: 0..%zu)", cmd->index, c->n, c->n - 1u);
                return TSC_DISPATCH_EREFUSED;
            }
            i = cmd->index;
        } else if (nearest(c, cmd->x_m, cmd->y_m, &i) != 0) {
            snprintf(msg, msg_size, "no client within %g m of (%.3f, %.3f)", TSC_DISPATCH_CLIENT_MATCH_M, cmd->x_m,
                     cmd->y_m);
            return TSC_DISPATCH_EREFUSED;
        }
        if (c->n == 1u) {
            snprintf(msg, msg_size, "cannot remove the last client");
            return TSC_DISPATCH_EREFUSED;
        }
        snprintf(msg, msg_size, "removed client %zu at (%.3f, %.3f)", i, c->x_m[i], c->y_m[i]);
        remove_at(c, i);
        return 0;
    default:
        snprintf(msg, msg_size, "nothing to do");
        return TSC_DISPATCH_EINVAL;
    }
}
