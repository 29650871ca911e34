/* tsc-plan: the I/O edge around the CSV reader, the optimizer and the JSON writer. */
#include "plan/tsc_plan.h"

#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "port/linux/tsc_cli.h"
#include "opt/tsc_opt.h"
#include "opt/tsc_opt_cert.h"
#include "plan/tsc_csv.h"
#include "plan/tsc_plan_json.h"

#define READ_CHUNK (1u << 20)
#define COUNT_MAX 1000000u
#define CERT_SECONDS_MAX 1e6
#define THREADS_MAX 64u
#define ARGS_HELP 1 /* parse_args: --help asked for */

static const char USAGE[] =
    "usage: tsc-plan --clients CLIENTS.csv --robots ROBOTS.csv [--method paper|exact|global]\n"
    "                [--restarts N] [--seed S] [--max-iter N] [--threads N]\n"
    "                [--certify] [--certify-seconds S] [--out FILE]\n"
    "  clients: header x,y or x,y,w (metres, weight); robots: header id,x,y,theta,speed\n"
    "  (metres, radians, m/s). The plan is JSON on stdout, or written atomically to FILE.\n"
    "  --certify: prove a lower bound on H within S seconds (a summary line on stderr).\n"
    "  Defaults: --method global --restarts 32 --seed 1 --max-iter 100, --threads the\n"
    "  online processors, --certify-seconds 2.\n";

typedef struct {
    const char *clients;
    const char *robots;
    const char *out;
    tsc_opt_config_t cfg;
    bool certify;
    double certify_s;
} args_t;

static unsigned online_cpus(void)
{
    const long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1u : (n > (long)THREADS_MAX ? THREADS_MAX : (unsigned)n);
}

/* Returns 0 to run, ARGS_HELP for --help, or TSC_CLI_EVALUE after a message on err. */
static int parse_args(int argc, char **argv, args_t *a, FILE *err)
{
    memset(a, 0, sizeof *a);
    tsc_opt_config_default(&a->cfg, TSC_OPT_GLOBAL);
    a->cfg.threads = online_cpus();
    a->certify_s = 2.0;
    for (int k = 1; k < argc; k++) {
        const char *opt = argv[k];
        if (strcmp(opt, "--help") == 0 || strcmp(opt, "-h") == 0) {
            return ARGS_HELP;
        }
        if (strcmp(opt, "--certify") == 0) {
            a->certify = true;
            continue;
        }
        if (k + 1 >= argc) {
            fprintf(err, "tsc-plan: %s needs a value\n%s", opt, USAGE);
            return TSC_CLI_EVALUE;
        }
        const char *val = argv[++k];
        uint64_t v = 0;
        int bad = 0;
        if (strcmp(opt, "--clients") == 0) {
            a->clients = val;
        } else if (strcmp(opt, "--robots") == 0) {
            a->robots = val;
        } else if (strcmp(opt, "--out") == 0) {
            a->out = val;
        } else if (strcmp(opt, "--method") == 0) {
            bad = tsc_opt_method_parse(val, &a->cfg.method);
        } else if (strcmp(opt, "--restarts") == 0) {
            bad = tsc_cli_integer(val, 1, COUNT_MAX, &v) != 0;
            a->cfg.restarts = (uint32_t)v;
        } else if (strcmp(opt, "--max-iter") == 0) {
            bad = tsc_cli_integer(val, 1, COUNT_MAX, &v) != 0;
            a->cfg.max_iter = (uint32_t)v;
        } else if (strcmp(opt, "--seed") == 0) {
            bad = tsc_cli_integer(val, 0, UINT64_MAX, &a->cfg.seed);
        } else if (strcmp(opt, "--threads") == 0) {
            bad = tsc_cli_integer(val, 1, THREADS_MAX, &v) != 0;
            a->cfg.threads = (uint32_t)v;
        } else if (strcmp(opt, "--certify-seconds") == 0) {
            bad = tsc_cli_number(val, DBL_MIN, CERT_SECONDS_MAX, &a->certify_s); /* (0, max] */
            a->certify = true;
        } else {
            fprintf(err, "tsc-plan: unknown option %s\n%s", opt, USAGE);
            return TSC_CLI_EVALUE;
        }
        if (bad) {
            fprintf(err, "tsc-plan: bad value for %s: \"%s\"\n%s", opt, val, USAGE);
            return TSC_CLI_EVALUE;
        }
    }
    if (a->clients == NULL || a->robots == NULL) {
        fprintf(err, "tsc-plan: --clients and --robots are required\n%s", USAGE);
        return TSC_CLI_EVALUE;
    }
    return 0;
}

/* Streams a file through the CSV reader in fixed chunks (the text is never held whole). */
/* Progress on stderr for large inputs, only when stderr is a terminal (pipes and logs stay
 * clean): one line redrawn in place at most every PROGRESS_PERIOD_S, erased when done. */
#define PROGRESS_PERIOD_S 0.25
#define PROGRESS_MIN_CLIENTS 100000u /* below this the solve takes well under a second */

typedef struct {
    bool on;
    double start_s, last_s;
    double stage_s; /* when the passes over all clients began */
} progress_t;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void progress_init(progress_t *p, FILE *err)
{
    p->on = isatty(fileno(err)) != 0;
    p->start_s = now_s();
    p->last_s = p->start_s;
    p->stage_s = p->start_s;
}

/* Reading: done of total bytes, with elapsed time and the ETA at the rate so far. */
static void progress_read(progress_t *p, FILE *err, const char *path, double done, double total)
{
    const double t = now_s();
    if (!p->on || total <= 0.0 || t - p->last_s < PROGRESS_PERIOD_S) {
        return;
    }
    p->last_s = t;
    const double elapsed = t - p->start_s;
    const double eta = done > 0.0 ? elapsed * (total - done) / done : 0.0;
    fprintf(err, "\rtsc-plan: reading %s %3.0f %% (%.0f of %.0f MiB), %.1f s, ETA %.1f s\033[K", path,
            100.0 * done / total, done / 1048576.0, total / 1048576.0, elapsed, eta);
    fflush(err);
}

/* Solving: the optimizer's hook (tsc_opt_progress_fn), the stage, its count and the ETA. */
typedef struct {
    progress_t *p;
    FILE *err;
    size_t n;
} progress_solve_t;

static void progress_solve(void *ctx, const tsc_opt_progress_t *pg)
{
    const progress_solve_t *ps = ctx;
    progress_t *p = ps->p;
    const double t = now_s();
    if (t - p->last_s < PROGRESS_PERIOD_S && pg->done != 0u) {
        return;
    }
    if (pg->stage == TSC_OPT_STAGE_STARTS) {
        fprintf(ps->err, "\rtsc-plan: searching, start %u of %u, best H %.6g s, %.1f s\033[K",
                pg->done, pg->total, pg->H_s, t - p->start_s);
    } else {
        /* Per pass the cost is the same, so the ETA of the remaining passes is an upper bound:
         * the optimizer may stop at a fixed point earlier. */
        fprintf(ps->err, "\rtsc-plan: refining on %zu clients, pass %u of at most %u, H %.6g s, %.1f s",
                ps->n, pg->done, pg->total, pg->H_s, t - p->start_s);
        if (pg->done > 0u) {
            const double pass_s = (t - p->stage_s) / (double)pg->done;
            fprintf(ps->err, ", ETA at most %.0f s", pass_s * (double)(pg->total - pg->done));
        }
        fputs("\033[K", ps->err);
    }
    if (pg->stage == TSC_OPT_STAGE_PASSES && pg->done == 0u) {
        p->stage_s = t;
    }
    p->last_s = t;
    fflush(ps->err);
}

static void progress_end(const progress_t *p, FILE *err)
{
    if (p->on) {
        fputs("\r\033[K", err);
        fflush(err);
    }
}

/* Returns 0, TSC_PLAN_EIO or the reader's code, after a message on err. */
static int read_csv(const char *path, tsc_csv_reader_t *r, progress_t *p, FILE *err)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(err, "tsc-plan: cannot open %s: %s\n", path, strerror(errno));
        return TSC_PLAN_EIO;
    }
    struct stat st;
    const double total = fstat(fileno(f), &st) == 0 ? (double)st.st_size : 0.0;
    double done = 0.0;
    char *buf = malloc(READ_CHUNK);
    int rc = buf == NULL ? TSC_CSV_ENOMEM : TSC_CSV_OK;
    while (rc == TSC_CSV_OK) {
        const size_t got = fread(buf, 1, READ_CHUNK, f);
        if (got == 0) {
            break;
        }
        rc = tsc_csv_feed(r, buf, got);
        done += (double)got;
        progress_read(p, err, path, done, total);
    }
    progress_end(p, err);
    const bool read_error = ferror(f) != 0;
    free(buf);
    fclose(f);
    if (rc == TSC_CSV_OK && read_error) {
        fprintf(err, "tsc-plan: cannot read %s\n", path);
        return TSC_PLAN_EIO;
    }
    if (rc == TSC_CSV_OK) {
        rc = tsc_csv_finish(r);
    }
    if (rc != TSC_CSV_OK) {
        fprintf(err, "tsc-plan: %s\n", rc == TSC_CSV_ENOMEM && r->err[0] == '\0'
                                           ? "out of memory" : r->err);
        return rc;
    }
    return 0;
}

/* Writes the plan to path through a temporary file renamed into place. Returns 0,
 * TSC_PLAN_ENOMEM or TSC_PLAN_EIO, after a message on err. */
static int write_atomic(const char *path, const tsc_plan_json_t *plan, FILE *err)
{
    const size_t len = strlen(path);
    char *tmp = malloc(len + 12u);
    if (tmp == NULL) {
        fprintf(err, "tsc-plan: out of memory\n");
        return TSC_PLAN_ENOMEM;
    }
    memcpy(tmp, path, len);
    memcpy(tmp + len, ".tmp.XXXXXX", 12u);
    const int fd = mkstemp(tmp);
    /* mkstemp makes the file 0600; give it the mode a plain create would (umask). */
    const mode_t mask = umask(0);
    (void)umask(mask);
    FILE *f = fd >= 0 && fchmod(fd, 0666 & ~mask) == 0 ? fdopen(fd, "w") : NULL;
    bool ok = f != NULL && tsc_plan_json_write(f, plan) == TSC_PLAN_JSON_OK;
    if (f != NULL) {
        ok = fflush(f) == 0 && ok;
        ok = fsync(fileno(f)) == 0 && ok;
        ok = fclose(f) == 0 && ok;
    } else if (fd >= 0) {
        close(fd);
    }
    ok = ok && rename(tmp, path) == 0;
    const int rc = ok ? TSC_PLAN_OK : TSC_PLAN_EIO;
    if (rc != 0) {
        fprintf(err, "tsc-plan: cannot write %s: %s\n", path, strerror(errno));
        if (fd >= 0) {
            unlink(tmp);
        }
    }
    free(tmp);
    return rc;
}

typedef struct {
    uint32_t *assign;
    size_t *count;
    double *final_x, *final_y, *way_x, *way_y, *trace;
    void *work;
} buffers_t;

static void buffers_free(buffers_t *b)
{
    free(b->assign);
    free(b->count);
    free(b->final_x);
    free(b->final_y);
    free(b->way_x);
    free(b->way_y);
    free(b->trace);
    free(b->work);
}

/* The certificate's clock (its budget). */
static double cert_clock_s(void *ctx)
{
    (void)ctx;
    return now_s();
}

/* The certificate of res's plan; a better plan it finds replaces res's (global only: paper
 * and exact are reported as they ran). Prints the summary line. Returns 0, or the
 * certificate's code after a message on err. */
static int certify(const args_t *a, const tsc_opt_clients_t *c, const tsc_opt_robots_t *r,
                   tsc_opt_result_t *res, tsc_opt_cert_result_t *cert, FILE *err)
{
    if (c->n > TSC_OPT_CERT_MAX_CLIENTS) {
        fprintf(err, "tsc-plan: --certify: %zu clients, at most %u supported\n", c->n,
                TSC_OPT_CERT_MAX_CLIENTS);
        return TSC_OPT_CERT_ETOOBIG;
    }
    tsc_opt_cert_config_t cc;
    tsc_opt_cert_config_default(&cc);
    cc.budget_s = a->certify_s;
    cc.clock = cert_clock_s;
    cc.threads = a->cfg.threads;
    cc.improve = a->cfg.method == TSC_OPT_GLOBAL;
    const int rc = tsc_opt_cert_run(&cc, c, r, res->final_x_m, res->final_y_m, NULL, NULL, cert);
    if (rc != TSC_OPT_CERT_OK) {
        fprintf(err, "tsc-plan: --certify: %s\n",
                rc == TSC_OPT_CERT_ENOMEM ? "out of memory" : "the certificate refused the input");
        return rc;
    }
    if (cert->improved) { /* the better plan: its assignment, H and single waypoint */
        res->H_s = tsc_opt_cost(c, r, res->final_x_m, res->final_y_m, res->assign, res->count);
        if (res->way_x_m != NULL && res->way_y_m != NULL) {
            memcpy(res->way_x_m, res->final_x_m, r->m * sizeof *res->way_x_m);
            memcpy(res->way_y_m, res->final_y_m, r->m * sizeof *res->way_y_m);
        }
    }
    char verdict[48];
    if (cert->proven_optimal) {
        snprintf(verdict, sizeof verdict, "optimal");
    } else if (isfinite(cert->gap)) {
        snprintf(verdict, sizeof verdict, "within %.4g %%", 100.0 * cert->gap);
    } else {
        snprintf(verdict, sizeof verdict, "no bound above 0 yet");
    }
    fprintf(err, "tsc-plan: H %.6g s, %s (lower bound %.6g s%s; %u iterations, %zu columns, "
                 "%.2f s)\n",
            res->H_s, verdict, cert->lower_bound_s,
            cert->improved ? "; the certificate found this better plan" : "", cert->iterations,
            cert->columns, cert->time_s);
    return 0;
}

/* Optimizes (and certifies) and writes the plan. Returns 0, or the code of the step that
 * failed (the optimizer's, the certificate's, TSC_PLAN_*) after a message on err. */
static int plan(const args_t *a, const tsc_csv_clients_t *cl, const tsc_csv_robots_t *rb,
                progress_t *p, FILE *out, FILE *err)
{
    const size_t n = cl->n, m = rb->n;
    if (m > TSC_OPT_MAX_ROBOTS) {
        fprintf(err, "tsc-plan: %s: %zu robots, at most %u supported\n", a->robots, m,
                TSC_OPT_MAX_ROBOTS);
        return TSC_OPT_EINVAL;
    }
    const size_t rows = tsc_opt_rows(&a->cfg);
    const size_t work_size = tsc_opt_work_size(&a->cfg, n, m);
    buffers_t b = {malloc(n * sizeof(uint32_t)), malloc(m * sizeof(size_t)),
                   malloc(m * sizeof(double)), malloc(m * sizeof(double)),
                   malloc(rows * m * sizeof(double)), malloc(rows * m * sizeof(double)),
                   malloc(rows * sizeof(double)), malloc(work_size)};
    if (b.assign == NULL || b.count == NULL || b.final_x == NULL || b.final_y == NULL ||
        b.way_x == NULL || b.way_y == NULL || b.trace == NULL || b.work == NULL) {
        fprintf(err, "tsc-plan: out of memory\n");
        buffers_free(&b);
        return TSC_PLAN_ENOMEM;
    }
    const tsc_opt_clients_t c = {n, cl->x_m, cl->y_m, cl->w};
    const tsc_opt_robots_t r = {m, rb->x_m, rb->y_m, rb->speed_m_s};
    tsc_opt_result_t res = {b.final_x, b.final_y, b.way_x, b.way_y, b.trace, b.assign,
                            b.count, 0, 0, 0.0, 0.0, 0.0, false};
    tsc_opt_config_t cfg = a->cfg;
    progress_solve_t ps = {p, err, n};
    if (p->on && n >= PROGRESS_MIN_CLIENTS) {
        cfg.progress = progress_solve;
        cfg.progress_ctx = &ps;
    }
    int rc = tsc_opt_solve(&cfg, &c, &r, b.work, work_size, &res);
    progress_end(p, err);
    tsc_opt_cert_result_t cert;
    if (rc != TSC_OPT_OK) {
        fprintf(err, "tsc-plan: optimizer refused the input (%d)\n", rc);
    } else if (a->certify) {
        rc = certify(a, &c, &r, &res, &cert, err);
    }
    if (rc == 0) {
        const tsc_plan_json_t pj = {a->cfg.method, &res, n, m, rb->id, rb->speed_m_s,
                                    rb->x_m, rb->y_m, a->certify ? &cert : NULL};
        if (a->out != NULL) {
            rc = write_atomic(a->out, &pj, err);
        } else if (tsc_plan_json_write(out, &pj) != TSC_PLAN_JSON_OK || fflush(out) != 0) {
            fprintf(err, "tsc-plan: cannot write the plan\n");
            rc = TSC_PLAN_EIO;
        }
    }
    buffers_free(&b);
    return rc;
}

int tsc_plan_main(int argc, char **argv, FILE *out, FILE *err)
{
    args_t a;
    const int pa = parse_args(argc, argv, &a, err);
    if (pa == ARGS_HELP) {
        fputs(USAGE, out);
        return 0;
    }
    if (pa != 0) {
        return 2;
    }
    tsc_csv_reader_t *r = malloc(sizeof *r);
    if (r == NULL) {
        fprintf(err, "tsc-plan: out of memory\n");
        return 1;
    }
    tsc_csv_clients_t cl = {0, NULL, NULL, NULL};
    tsc_csv_robots_t rb = {0, NULL, NULL, NULL, NULL, NULL, NULL};
    int status = 1;
    progress_t p;
    progress_init(&p, err);
    tsc_csv_init(r, TSC_CSV_ROBOTS, a.robots);
    if (read_csv(a.robots, r, &p, err) == 0) {
        tsc_csv_take_robots(r, &rb);
        tsc_csv_free(r);
        tsc_csv_init(r, TSC_CSV_CLIENTS, a.clients);
        if (read_csv(a.clients, r, &p, err) == 0) {
            tsc_csv_take_clients(r, &cl);
            status = plan(&a, &cl, &rb, &p, out, err) == 0 ? 0 : 1;
        }
    }
    tsc_csv_free(r);
    free(r);
    tsc_csv_clients_free(&cl);
    tsc_csv_robots_free(&rb);
    return status;
}
