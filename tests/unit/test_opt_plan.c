/* Check tests of tsc-plan (host/plan): the command end to end in-process, on temp files. */
#include <check.h>
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "plan/tsc_plan.h"
#include "plan/tsc_plan_json.h"
#include "tsc_check.h"

static char dir[64];
static char clients_path[128], robots_path[128], out_path[128];

static void write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    ck_assert_ptr_nonnull(f);
    fputs(text, f);
    ck_assert_int_eq(fclose(f), 0);
}

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        return NULL;
    }
    static char buf[1 << 16];
    const size_t n = fread(buf, 1, sizeof buf - 1, f);
    buf[n] = '\0';
    fclose(f);
    return buf;
}

static size_t dir_entries(void)
{
    DIR *d = opendir(dir);
    size_t n = 0;
    for (struct dirent *e = readdir(d); e != NULL; e = readdir(d)) {
        n += e->d_name[0] != '.';
    }
    closedir(d);
    return n;
}

static void setup(void)
{
    snprintf(dir, sizeof dir, "/tmp/test_opt_plan.XXXXXX");
    ck_assert_ptr_nonnull(mkdtemp(dir));
    snprintf(clients_path, sizeof clients_path, "%s/clients.csv", dir);
    snprintf(robots_path, sizeof robots_path, "%s/robots.csv", dir);
    snprintf(out_path, sizeof out_path, "%s/plan.json", dir);
    write_file(robots_path, "id,x,y,theta,speed\n11,1,2,0,0.5\n12,0.5,1.5,0,0.6\n"
                            "13,1.5,0.5,0,0.7\n14,0.5,0.5,0,0.8\n");
    char text[4096];
    size_t len = (size_t)snprintf(text, sizeof text, "x,y\n");
    unsigned s = 7;
    for (int k = 0; k < 50; k++) {
        s = s * 1103515245u + 12345u;
        const double x = (double)(s >> 8 & 0xffff) / 6553.6;
        s = s * 1103515245u + 12345u;
        const double y = (double)(s >> 8 & 0xffff) / 6553.6;
        len += (size_t)snprintf(text + len, sizeof text - len, "%.4f,%.4f\n", x, y);
    }
    write_file(clients_path, text);
}

static void teardown(void)
{
    unlink(clients_path);
    unlink(robots_path);
    unlink(out_path);
    rmdir(dir);
}

/* Runs tsc-plan with the given arguments; stderr text lands in errbuf. */
static char errbuf[4096];
static int plan(const char *a0, const char *a1, const char *a2, const char *a3,
                const char *a4, const char *a5, const char *a6, const char *a7)
{
    char *argv[10] = {"tsc-plan"};
    const char *in[8] = {a0, a1, a2, a3, a4, a5, a6, a7};
    int argc = 1;
    for (int k = 0; k < 8 && in[k] != NULL; k++) {
        argv[argc++] = (char *)(uintptr_t)in[k];
    }
    FILE *out = fopen("/dev/null", "w");
    FILE *err = fmemopen(errbuf, sizeof errbuf, "w");
    const int rc = tsc_plan_main(argc, argv, out, err);
    fclose(err);
    fclose(out);
    return rc;
}

static size_t count_ids(const char *json)
{
    const char *a = strstr(json, "\"assignment\": [");
    ck_assert_ptr_nonnull(a);
    size_t n = 0;
    for (const char *p = a + 15; *p != ']'; p++) {
        n += *p >= '0' && *p <= '9' && !(p[1] >= '0' && p[1] <= '9');
    }
    return n;
}

START_TEST(writes_the_plan_atomically)
{
    const char *methods[] = {"paper", "exact", "global"};
    for (int k = 0; k < 3; k++) {
        ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--method",
                              methods[k], "--out", out_path),
                         0);
        const char *json = read_file(out_path);
        ck_assert_ptr_nonnull(json);
        char want[64];
        snprintf(want, sizeof want, "\"method\": \"%s\"", methods[k]);
        ck_assert_ptr_nonnull(strstr(json, want));
        ck_assert_ptr_nonnull(strstr(json, "\"mean_arrival_s\": "));
        ck_assert_ptr_nonnull(strstr(json, "{\"id\": 14, \"speed\": 0.8, \"start\": [0.5, 0.5]"));
        ck_assert_uint_eq(count_ids(json), 50);
        ck_assert_uint_eq(dir_entries(), 3); /* no temporary left */
    }
}
END_TEST

START_TEST(same_seed_same_plan)
{
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--seed", "9",
                          "--out", out_path),
                     0);
    char *first = strdup(read_file(out_path));
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--seed", "9",
                          "--out", out_path),
                     0);
    ck_assert_str_eq(first, read_file(out_path));
    free(first);
}
END_TEST

START_TEST(bad_input_leaves_no_file)
{
    write_file(clients_path, "x,y\n1,2\nnan,3\n");
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--out", out_path,
                          NULL, NULL),
                     1);
    ck_assert_ptr_nonnull(strstr(errbuf, "clients.csv:3: field 'x': NaN or infinite value"));
    ck_assert_ptr_null(read_file(out_path));
    ck_assert_uint_eq(dir_entries(), 2);
    write_file(clients_path, "x,y\n1,2\n");
    write_file(robots_path, "id,x,y,theta,speed\n1,0,0,0,1\n1,1,1,0,1\n");
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--out", out_path,
                          NULL, NULL),
                     1);
    ck_assert_ptr_nonnull(strstr(errbuf, "robots.csv:3: field 'id': duplicate robot id 1"));
    ck_assert_ptr_null(read_file(out_path));
    write_file(robots_path, "id,x,y,theta,speed\n1,0,0,0,0\n");
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, NULL, NULL, NULL,
                          NULL),
                     1);
    ck_assert_ptr_nonnull(strstr(errbuf, "robots.csv:2: field 'speed'"));
    write_file(clients_path, "x,y\n");
    write_file(robots_path, "id,x,y,theta,speed\n1,0,0,0,1\n");
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, NULL, NULL, NULL,
                          NULL),
                     1);
    ck_assert_ptr_nonnull(strstr(errbuf, "clients.csv: no clients"));
    write_file(robots_path, "id,x,y,theta,speed\n");
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, NULL, NULL, NULL,
                          NULL),
                     1);
    ck_assert_ptr_nonnull(strstr(errbuf, "robots.csv: no robots"));
}
END_TEST

/* --certify: the bound and the verdict in the JSON and on stderr, the two agreeing (whether
 * the budget sufficed for a proof depends on the machine: tests/unit/test_opt_cert.c checks
 * the proofs themselves, without a clock) */
START_TEST(certify_reports_the_bound)
{
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--certify-seconds",
                          "1", "--out", out_path),
                     0);
    const char *json = read_file(out_path);
    ck_assert_ptr_nonnull(json);
    const bool proven = strstr(json, "\"proven_optimal\": true") != NULL;
    ck_assert(proven || strstr(json, "\"proven_optimal\": false") != NULL);
    ck_assert_ptr_nonnull(strstr(json, "\"lower_bound\": "));
    ck_assert_ptr_nonnull(strstr(json, "\"gap\": "));
    ck_assert_ptr_nonnull(strstr(json, "\"certificate\": {\"iterations\": "));
    ck_assert_ptr_nonnull(strstr(errbuf, proven ? ", optimal (lower bound " : ", within "));
    /* paper's plan is far from it: "within X %" */
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--method",
                          "paper", "--certify-seconds", "0.3"),
                     0);
    ck_assert_ptr_nonnull(strstr(errbuf, " % (lower bound "));
    ck_assert_ptr_nonnull(strstr(errbuf, ", within "));
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--certify",
                          "--threads", "2", NULL),
                     0);
    ck_assert_ptr_nonnull(strstr(errbuf, "tsc-plan: H "));
    ck_assert_ptr_nonnull(strstr(errbuf, " (lower bound "));
    /* bad values */
    static const char *bad[][2] = {{"--certify-seconds", "0"}, {"--certify-seconds", "-1"},
                                   {"--certify-seconds", "nan"}, {"--certify-seconds", "2s"},
                                   {"--threads", "0"}, {"--threads", "65"}, {"--threads", "x"}};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, bad[k][0],
                              bad[k][1], NULL, NULL),
                         2);
        char want[96];
        snprintf(want, sizeof want, "bad value for %s: \"%s\"", bad[k][0], bad[k][1]);
        ck_assert_ptr_nonnull(strstr(errbuf, want));
    }
}
END_TEST

START_TEST(usage_and_io_errors)
{
    ck_assert_int_eq(plan("--clients", clients_path, NULL, NULL, NULL, NULL, NULL, NULL), 2);
    ck_assert_ptr_nonnull(strstr(errbuf, "--clients and --robots are required"));
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--method",
                          "lloyd", NULL, NULL),
                     2);
    ck_assert_ptr_nonnull(strstr(errbuf, "bad value for --method: \"lloyd\""));
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--restarts", "0",
                          NULL, NULL),
                     2);
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--seed", "-3",
                          NULL, NULL),
                     2);
    ck_assert_int_eq(plan("--frobnicate", "1", NULL, NULL, NULL, NULL, NULL, NULL), 2);
    ck_assert_int_eq(plan("--clients", "/nonexistent/c.csv", "--robots", robots_path, NULL,
                          NULL, NULL, NULL),
                     1);
    ck_assert_ptr_nonnull(strstr(errbuf, "cannot open /nonexistent/c.csv"));
    ck_assert_int_eq(plan("--clients", clients_path, "--robots", robots_path, "--out",
                          "/nonexistent/dir/plan.json", NULL, NULL),
                     1);
    ck_assert_ptr_nonnull(strstr(errbuf, "cannot write /nonexistent/dir/plan.json"));
    ck_assert_int_eq(plan("--help", NULL, NULL, NULL, NULL, NULL, NULL, NULL), 0);
}
END_TEST

START_TEST(json_numbers_are_shortest_round_trip)
{
    double fx[1] = {0.1}, fy[1] = {1.0 / 3.0}, tr[1] = {2.5};
    uint32_t assign[3] = {0, 0, 0};
    size_t count[1] = {3};
    tsc_opt_result_t res = {fx, fy, fx, fy, tr, assign, count, 1, 1, 7.5, 9.0, 3.0, true};
    uint32_t id[1] = {42};
    double sp[1] = {0.7}, sx[1] = {0.0}, sy[1] = {-2.0};
    const tsc_plan_json_t p = {TSC_OPT_EXACT, &res, 3, 1, id, sp, sx, sy, NULL};
    char buf[2048];
    FILE *f = fmemopen(buf, sizeof buf, "w");
    ck_assert_int_eq(tsc_plan_json_write(f, &p), TSC_PLAN_JSON_OK);
    fclose(f);
    ck_assert_ptr_nonnull(strstr(buf, "\"H\": 7.5,"));
    ck_assert_ptr_nonnull(strstr(buf, "\"mean_arrival_s\": 2.5,"));
    ck_assert_ptr_nonnull(strstr(buf, "\"trace\": [2.5]"));
    ck_assert_ptr_nonnull(strstr(buf, "\"final\": [0.1, 0.3333333333333333]"));
    ck_assert_ptr_nonnull(strstr(buf, "\"waypoints\": [[0.1, 0.3333333333333333]]"));
    ck_assert_ptr_nonnull(strstr(buf, "\"start\": [0, -2]"));
    ck_assert_ptr_nonnull(strstr(buf, "\"assignment\": [\n    42, 42, 42\n  ]"));
}
END_TEST

int main(void)
{
    Suite *s = suite_create("opt_plan");
    TCase *tc = tcase_create("core");
    tcase_add_checked_fixture(tc, setup, teardown);
    tcase_add_test(tc, writes_the_plan_atomically);
    tcase_add_test(tc, same_seed_same_plan);
    tcase_add_test(tc, bad_input_leaves_no_file);
    tcase_add_test(tc, usage_and_io_errors);
    tcase_add_test(tc, certify_reports_the_bound);
    tcase_add_test(tc, json_numbers_are_shortest_round_trip);
    suite_add_tcase(s, tc);
    return tsc_check_run(s);
}
