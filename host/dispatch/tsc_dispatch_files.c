/* tsc-dispatch's files (see tsc_dispatch_files.h). */
#include "dispatch/tsc_dispatch_files.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "plan/tsc_csv.h"

#define PROG "tsc-dispatch"

/* The whole file into *out (malloc); 0, TSC_DISPATCH_EIO or TSC_DISPATCH_ENOMEM with the
 * message in err. */
static int read_file(const char *path, char **out, size_t *len, char *err, size_t err_size)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        snprintf(err, err_size, "cannot open %s: %s", path, strerror(errno));
        return TSC_DISPATCH_EIO;
    }
    size_t cap = 1u << 16, n = 0u;
    char *buf = malloc(cap);
    while (buf != NULL) {
        n += fread(buf + n, 1u, cap - n, f);
        if (n < cap) {
            break;
        }
        char *b2 = realloc(buf, 2u * cap);
        if (b2 == NULL) {
            free(buf);
            buf = NULL;
            break;
        }
        buf = b2;
        cap *= 2u;
    }
    bool bad = ferror(f) != 0;
    fclose(f);
    if (buf == NULL || bad) {
        snprintf(err, err_size, "cannot read %s%s", path, buf == NULL ? ": out of memory" : "");
        free(buf);
        return buf == NULL ? TSC_DISPATCH_ENOMEM : TSC_DISPATCH_EIO;
    }
    *out = buf;
    *len = n;
    return 0;
}

int tsc_dispatch_load_clients(const char *path, tsc_dispatch_clients_t *out, char *err, size_t err_size)
{
    size_t len = 0u;
    char *buf = NULL;
    int rc = read_file(path, &buf, &len, err, err_size);
    if (rc != 0) {
        return rc;
    }
    rc = tsc_dispatch_clients_parse(buf, len, path, out, err, err_size);
    free(buf);
    return rc;
}

int tsc_dispatch_load_speeds(const char *path, tsc_dispatch_t *d)
{
    char err[TSC_CSV_ERR_MAX];
    size_t len = 0u;
    char *buf = NULL;
    int rc = read_file(path, &buf, &len, err, sizeof err);
    if (rc != 0) {
        fprintf(stderr, PROG ": %s\n", err);
        return rc;
    }
    tsc_csv_robots_t rb;
    rc = tsc_csv_parse_robots(buf, len, path, &rb, err, sizeof err);
    free(buf);
    if (rc != TSC_CSV_OK) {
        fprintf(stderr, PROG ": %s\n", err);
        return rc == TSC_CSV_ENOMEM ? TSC_DISPATCH_ENOMEM : TSC_DISPATCH_EPARSE;
    }
    for (size_t i = 0; i < rb.n && rc == 0; i++) {
        if (rb.id[i] < TSC_NODE_ID_MIN || rb.id[i] > TSC_NODE_ID_MAX ||
            tsc_dispatch_set_speed(d, (uint8_t)rb.id[i], rb.speed_m_s[i]) != 0) {
            fprintf(stderr, PROG ": %s: robot %u: the id must be a node id 1..127 and the speed in [0.001, 2] m/s\n",
                    path, (unsigned)rb.id[i]);
            rc = TSC_DISPATCH_EPARSE;
        }
    }
    tsc_csv_robots_free(&rb);
    return rc;
}

static int make_dir(const char *path)
{
    char buf[4096];
    size_t len = strlen(path);
    if (len == 0u || len >= sizeof buf) {
        errno = ENAMETOOLONG;
        return TSC_DISPATCH_EIO;
    }
    memcpy(buf, path, len + 1u);
    for (size_t i = 1; i <= len; i++) {
        if (buf[i] == '/' || buf[i] == '\0') {
            char keep = buf[i];
            buf[i] = '\0';
            if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
                return TSC_DISPATCH_EIO;
            }
            buf[i] = keep;
        }
    }
    return 0;
}

int tsc_dispatch_logs_open(tsc_dispatch_logs_t *l, const char *dir)
{
    memset(l, 0, sizeof *l);
    if (dir == NULL) {
        return 0;
    }
    if (make_dir(dir) != 0) {
        fprintf(stderr, PROG ": --log %s: cannot create it: %s\n", dir, strerror(errno));
        return TSC_DISPATCH_EIO;
    }
    snprintf(l->dir, sizeof l->dir, "%s", dir);
    snprintf(l->traj_tmp, sizeof l->traj_tmp, "%s/.trajectories.csv.%ld", dir, (long)getpid());
    snprintf(l->bus_tmp, sizeof l->bus_tmp, "%s/.bus.log.%ld", dir, (long)getpid());
    l->traj = fopen(l->traj_tmp, "w");
    l->bus = fopen(l->bus_tmp, "w");
    if (l->traj == NULL || l->bus == NULL) {
        fprintf(stderr, PROG ": --log %s: cannot write there: %s\n", dir, strerror(errno));
        return TSC_DISPATCH_EIO;
    }
    tsc_dispatch_log_traj_header(l->traj);
    return 0;
}

static int finish_file(FILE *f, const char *tmp, const char *dir, const char *name)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    bool ok = fflush(f) == 0 && fsync(fileno(f)) == 0;
    ok = fclose(f) == 0 && ok;
    ok = ok && rename(tmp, path) == 0;
    const int rc = ok ? 0 : TSC_DISPATCH_EIO;
    if (rc != 0) {
        fprintf(stderr, PROG ": cannot write %s: %s\n", path, strerror(errno));
        unlink(tmp);
    }
    return rc;
}

int tsc_dispatch_logs_close(tsc_dispatch_logs_t *l, const tsc_dispatch_t *d, const tsc_dispatch_log_meta_t *meta)
{
    if (l->dir[0] == '\0') {
        return 0;
    }
    const int traj_rc = finish_file(l->traj, l->traj_tmp, l->dir, "trajectories.csv");
    const int bus_rc = finish_file(l->bus, l->bus_tmp, l->dir, "bus.log");
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s/.summary.json.%ld", l->dir, (long)getpid());
    FILE *f = fopen(tmp, "w");
    int rc = f != NULL ? tsc_dispatch_log_summary(f, d, meta) : TSC_DISPATCH_EIO;
    if (rc != 0) {
        fprintf(stderr, PROG ": cannot write %s/summary.json: %s\n", l->dir, strerror(errno));
        if (f != NULL) {
            fclose(f);
        }
        unlink(tmp);
        return rc;
    }
    rc = finish_file(f, tmp, l->dir, "summary.json");
    return traj_rc != 0 ? traj_rc : bus_rc != 0 ? bus_rc : rc;
}
