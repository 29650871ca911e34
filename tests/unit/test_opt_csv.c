/* Check tests of the CSV reader (host/plan/tsc_csv). */
#include <check.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plan/tsc_csv.h"
#include "tsc_check.h"

static char err[TSC_CSV_ERR_MAX];

static int clients(const char *text, tsc_csv_clients_t *c)
{
    return tsc_csv_parse_clients(text, strlen(text), "c.csv", c, err, sizeof err);
}

static int robots(const char *text, tsc_csv_robots_t *r)
{
    return tsc_csv_parse_robots(text, strlen(text), "r.csv", r, err, sizeof err);
}

/* The client text must be refused with exactly this message. */
static void refuse_clients(const char *text, const char *msg)
{
    tsc_csv_clients_t c;
    ck_assert_int_eq(clients(text, &c), TSC_CSV_EPARSE);
    ck_assert_str_eq(err, msg);
    ck_assert_uint_eq(c.n, 0);
    ck_assert_ptr_null(c.x_m);
}

static void refuse_robots(const char *text, const char *msg)
{
    tsc_csv_robots_t r;
    ck_assert_int_eq(robots(text, &r), TSC_CSV_EPARSE);
    ck_assert_str_eq(err, msg);
    ck_assert_uint_eq(r.n, 0);
}

START_TEST(clients_xy_and_xyw)
{
    tsc_csv_clients_t c;
    ck_assert_int_eq(clients("x,y\n1,2\n-3.5,4e1\n", &c), TSC_CSV_OK);
    ck_assert_uint_eq(c.n, 2);
    ck_assert_ptr_null(c.w);
    ck_assert_double_eq(c.x_m[1], -3.5);
    ck_assert_double_eq(c.y_m[1], 40.0);
    tsc_csv_clients_free(&c);
    /* BOM, CRLF, padding, no final newline */
    ck_assert_int_eq(clients("\xEF\xBB\xBFx, y ,w\r\n 1 ,\t2, 0.5\r\n3,4,2", &c), TSC_CSV_OK);
    ck_assert_uint_eq(c.n, 2);
    ck_assert_double_eq(c.w[0], 0.5);
    ck_assert_double_eq(c.x_m[1], 3.0);
    ck_assert_double_eq(c.w[1], 2.0);
    tsc_csv_clients_free(&c);
}
END_TEST

START_TEST(chunks_of_any_size_give_the_same_rows)
{
    char text[4096];
    size_t len = (size_t)snprintf(text, sizeof text, "x,y,w\n");
    for (int k = 0; k < 150; k++) {
        len += (size_t)snprintf(text + len, sizeof text - len, "%d.25,%d,%d\n", k, -k, k + 1);
    }
    tsc_csv_clients_t whole;
    ck_assert_int_eq(tsc_csv_parse_clients(text, len, "c.csv", &whole, err, sizeof err),
                     TSC_CSV_OK);
    ck_assert_uint_eq(whole.n, 150);
    for (size_t chunk = 1; chunk <= 17; chunk += 4) {
        tsc_csv_reader_t *r = malloc(sizeof *r);
        tsc_csv_init(r, TSC_CSV_CLIENTS, "c.csv");
        for (size_t off = 0; off < len; off += chunk) {
            const size_t n = len - off < chunk ? len - off : chunk;
            ck_assert_int_eq(tsc_csv_feed(r, text + off, n), TSC_CSV_OK);
        }
        ck_assert_int_eq(tsc_csv_finish(r), TSC_CSV_OK);
        tsc_csv_clients_t c;
        tsc_csv_take_clients(r, &c);
        ck_assert_uint_eq(c.n, whole.n);
        ck_assert_mem_eq(c.x_m, whole.x_m, c.n * sizeof(double));
        ck_assert_mem_eq(c.y_m, whole.y_m, c.n * sizeof(double));
        ck_assert_mem_eq(c.w, whole.w, c.n * sizeof(double));
        tsc_csv_clients_free(&c);
        tsc_csv_free(r);
        free(r);
    }
    tsc_csv_clients_free(&whole);
}
END_TEST

START_TEST(client_errors_name_file_line_and_field)
{
    refuse_clients("", "c.csv: empty file (no header)");
    refuse_clients("x,y\n", "c.csv: no clients");
    refuse_clients("x,z\n1,2\n", "c.csv:1: bad header \"x,z\": expected \"x,y\" or \"x,y,w\"");
    refuse_clients("y,x\n", "c.csv:1: bad header \"y,x\": expected \"x,y\" or \"x,y,w\"");
    refuse_clients("x,y,w,v\n", "c.csv:1: bad header \"x,y,w,v\": expected \"x,y\" or \"x,y,w\"");
    refuse_clients("x,y\n1,2\n\n3,4\n", "c.csv:3: empty line");
    refuse_clients("x,y\n1,2\n3\n", "c.csv:3: expected 2 fields, got 1");
    refuse_clients("x,y\n1,2,3\n", "c.csv:2: expected 2 fields, got 3");
    refuse_clients("x,y\n1, \n", "c.csv:2: field 'y': empty");
    refuse_clients("x,y\nabc,2\n", "c.csv:2: field 'x': not a number: \"abc\"");
    refuse_clients("x,y\n1,2x\n", "c.csv:2: field 'y': not a number: \"2x\"");
    refuse_clients("x,y\n1,0x10\n", "c.csv:2: field 'y': not a number: \"0x10\"");
    refuse_clients("x,y\nnan,2\n", "c.csv:2: field 'x': NaN or infinite value refused: \"nan\"");
    refuse_clients("x,y\n1,-inf\n", "c.csv:2: field 'y': NaN or infinite value refused: \"-inf\"");
    refuse_clients("x,y\n1e999,2\n",
                   "c.csv:2: field 'x': out-of-range value refused: \"1e999\"");
    refuse_clients("x,y\n2e9,2\n", "c.csv:2: field 'x': |2e+09| exceeds 1e+09 m");
    refuse_clients("x,y,w\n1,2,0\n", "c.csv:2: field 'w': weight must be > 0, got 0");
    refuse_clients("x,y,w\n1,2,-1\n", "c.csv:2: field 'w': weight must be > 0, got -1");
    refuse_clients("x,y\n1,\x01\n", "c.csv:2: field 'y': not a number: \"?\"");
}
END_TEST

START_TEST(long_lines_are_refused)
{
    char text[3000];
    memcpy(text, "x,y\n1,", 6);
    memset(text + 6, '1', 2000);
    text[2006] = '\0';
    refuse_clients(text, "c.csv:2: line longer than 1024 bytes");
    /* Also when the long line arrives in pieces. */
    tsc_csv_reader_t *r = malloc(sizeof *r);
    tsc_csv_init(r, TSC_CSV_CLIENTS, "c.csv");
    ck_assert_int_eq(tsc_csv_feed(r, text, 500), TSC_CSV_OK);
    ck_assert_int_eq(tsc_csv_feed(r, text + 500, 1000), TSC_CSV_EPARSE);
    ck_assert_str_eq(r->err, "c.csv:2: line longer than 1024 bytes");
    ck_assert_int_eq(tsc_csv_feed(r, "\n", 1), TSC_CSV_EPARSE); /* stays failed */
    ck_assert_int_eq(tsc_csv_finish(r), TSC_CSV_EPARSE);
    tsc_csv_free(r);
    free(r);
}
END_TEST

START_TEST(robots_parse)
{
    tsc_csv_robots_t r;
    ck_assert_int_eq(robots("id,x,y,theta,speed\n7,1,2,0.5,0.6\n3,-1,0,-3.1,0.8\n", &r),
                     TSC_CSV_OK);
    ck_assert_uint_eq(r.n, 2);
    ck_assert_uint_eq(r.id[0], 7);
    ck_assert_uint_eq(r.id[1], 3);
    ck_assert_double_eq(r.theta_rad[1], -3.1);
    ck_assert_double_eq(r.speed_m_s[0], 0.6);
    tsc_csv_robots_free(&r);
    ck_assert_int_eq(robots("id,x,y,theta,speed\n4294967295,0,0,0,1\n", &r), TSC_CSV_OK);
    ck_assert_uint_eq(r.id[0], 4294967295u);
    ck_assert_ptr_null(r.radius_m);
    tsc_csv_robots_free(&r);
    ck_assert_int_eq(robots("id,x,y,theta,speed,radius_m\n1,0,0,0,1,0.25\n2,1,1,0,1,0.177\n", &r), TSC_CSV_OK);
    ck_assert_double_eq(r.radius_m[0], 0.25);
    ck_assert_double_eq(r.radius_m[1], 0.177);
    tsc_csv_robots_free(&r);
}
END_TEST

START_TEST(robot_errors)
{
    refuse_robots("id,x,y,theta,speed\n", "r.csv: no robots");
    refuse_robots("id,x,y,speed\n1,0,0,1\n",
                  "r.csv:1: bad header \"id,x,y,speed\": expected \"id,x,y,theta,speed\" or "
                  "\"id,x,y,theta,speed,radius_m\"");
    refuse_robots("id,x,y,theta,speed,radius_m\n1,0,0,0,1,0.04\n",
                  "r.csv:2: field 'radius_m': must be in [0.05, 2.5] m, got 0.04");
    refuse_robots("id,x,y,theta,speed,radius_m\n1,0,0,0,1\n", "r.csv:2: expected 6 fields, got 5");
    refuse_robots("id,x,y,theta,speed,radius\n1,0,0,0,1,0.2\n",
                  "r.csv:1: bad header \"id,x,y,theta,speed,radius\": expected \"id,x,y,theta,speed\" or "
                  "\"id,x,y,theta,speed,radius_m\"");
    refuse_robots("id,x,y,theta,speed\n1,0,0,0,0\n",
                  "r.csv:2: field 'speed': must be in [1e-06, 1000] m/s, got 0");
    refuse_robots("id,x,y,theta,speed\n1,0,0,0,-0.5\n",
                  "r.csv:2: field 'speed': must be in [1e-06, 1000] m/s, got -0.5");
    refuse_robots("id,x,y,theta,speed\n1,0,0,nan,1\n",
                  "r.csv:2: field 'theta': NaN or infinite value refused: \"nan\"");
    refuse_robots("id,x,y,theta,speed\n-1,0,0,0,1\n",
                  "r.csv:2: field 'id': not a non-negative integer: \"-1\"");
    refuse_robots("id,x,y,theta,speed\n1.5,0,0,0,1\n",
                  "r.csv:2: field 'id': not a non-negative integer: \"1.5\"");
    refuse_robots("id,x,y,theta,speed\n4294967296,0,0,0,1\n",
                  "r.csv:2: field 'id': above 4294967295: \"4294967296\"");
    refuse_robots("id,x,y,theta,speed\n,0,0,0,1\n", "r.csv:2: field 'id': empty");
    refuse_robots("id,x,y,theta,speed\n1,0,0,0\n", "r.csv:2: expected 5 fields, got 4");
    refuse_robots("id,x,y,theta,speed\n5,0,0,0,1\n2,0,0,0,1\n9,1,1,0,1\n2,3,3,0,1\n5,0,0,0,1\n",
                  "r.csv:5: field 'id': duplicate robot id 2 (first on line 3)");
}
END_TEST

int main(void)
{
    Suite *s = suite_create("opt_csv");
    TCase *tc = tcase_create("core");
    tcase_add_test(tc, clients_xy_and_xyw);
    tcase_add_test(tc, chunks_of_any_size_give_the_same_rows);
    tcase_add_test(tc, client_errors_name_file_line_and_field);
    tcase_add_test(tc, long_lines_are_refused);
    tcase_add_test(tc, robots_parse);
    tcase_add_test(tc, robot_errors);
    suite_add_tcase(s, tc);
    return tsc_check_run(s);
}
