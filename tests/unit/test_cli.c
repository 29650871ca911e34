/* firmware/port/linux/tsc_cli: command-line numbers and integers, and the one error wording. */
#include <check.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "port/linux/tsc_cli.h"
#include "tsc_check.h"

START_TEST(numbers_in_range_are_taken_whole)
{
    double v = -1.0;
    ck_assert_int_eq(tsc_cli_number("1.5", 0.0, 2.0, &v), 0);
    ck_assert(v == 1.5);
    ck_assert_int_eq(tsc_cli_number("2", 0.0, 2.0, &v), 0); /* bounds are inclusive */
    ck_assert(v == 2.0);
    ck_assert_int_eq(tsc_cli_number("-0.25e1", -3.0, 0.0, &v), 0);
    ck_assert(v == -2.5);
    const char *bad[] = {"", "1.5x", " 1", "x", "nan", "inf", "2.0001", "-0.1", "1e999"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        v = 7.0;
        ck_assert_msg(tsc_cli_number(bad[i], 0.0, 2.0, &v) == TSC_CLI_EVALUE, "'%s' taken", bad[i]);
        ck_assert(v == 7.0); /* untouched */
    }
    ck_assert_int_eq(tsc_cli_number(NULL, 0.0, 2.0, &v), TSC_CLI_EVALUE);
}
END_TEST

START_TEST(integers_are_digits_only)
{
    uint64_t v = 0;
    ck_assert_int_eq(tsc_cli_integer("42", 1, 100, &v), 0);
    ck_assert_uint_eq(v, 42);
    ck_assert_int_eq(tsc_cli_integer("18446744073709551615", 0, UINT64_MAX, &v), 0);
    ck_assert(v == UINT64_MAX);
    const char *bad[] = {"", "-1", "+1", " 1", "1.0", "0x10", "101", "0", "18446744073709551616"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        v = 7;
        ck_assert_msg(tsc_cli_integer(bad[i], 1, 100, &v) == TSC_CLI_EVALUE, "'%s' taken", bad[i]);
        ck_assert_uint_eq(v, 7);
    }
}
END_TEST

/* What tsc_cli_option_number wrote on stderr for one call. */
static void stderr_of(const char *text, const char *what, char *buf, size_t cap, int *rc)
{
    fflush(stderr);
    const int saved = dup(2);
    FILE *tmp = tmpfile();
    ck_assert(saved >= 0 && tmp != NULL);
    dup2(fileno(tmp), 2);
    double v = 0.0;
    *rc = tsc_cli_option_number("prog", "--speed", text, 0.5, 2.0, what, &v);
    fflush(stderr);
    dup2(saved, 2);
    close(saved);
    rewind(tmp);
    const size_t n = fread(buf, 1, cap - 1, tmp);
    buf[n] = '\0';
    fclose(tmp);
}

START_TEST(a_bad_option_value_is_named)
{
    char out[200];
    int rc = 0;
    stderr_of("3", NULL, out, sizeof out, &rc);
    ck_assert_int_eq(rc, TSC_CLI_EVALUE);
    ck_assert_str_eq(out, "prog: --speed: '3' is not a number in [0.5, 2]\n");
    stderr_of("fast", "a speed in m/s", out, sizeof out, &rc);
    ck_assert_int_eq(rc, TSC_CLI_EVALUE);
    ck_assert_str_eq(out, "prog: --speed: 'fast' is not a speed in m/s\n");
    stderr_of("1", NULL, out, sizeof out, &rc);
    ck_assert_int_eq(rc, 0);
    ck_assert_str_eq(out, "");
}
END_TEST

START_TEST(a_bad_integer_option_is_named)
{
    fflush(stderr);
    const int saved = dup(2);
    FILE *tmp = tmpfile();
    ck_assert(saved >= 0 && tmp != NULL);
    dup2(fileno(tmp), 2);
    uint32_t v = 9;
    const int rc_bad = tsc_cli_option_u32("prog", "--robots", "1.5", 1, 127, &v);
    const int rc_ok = tsc_cli_option_u32("prog", "--robots", "127", 1, 127, &v);
    fflush(stderr);
    dup2(saved, 2);
    close(saved);
    rewind(tmp);
    char out[200];
    out[fread(out, 1, sizeof out - 1, tmp)] = '\0';
    fclose(tmp);
    ck_assert_int_eq(rc_bad, TSC_CLI_EVALUE);
    ck_assert_int_eq(rc_ok, 0);
    ck_assert_uint_eq(v, 127);
    ck_assert_str_eq(out, "prog: --robots: '1.5' is not an integer in [1, 127]\n");
}
END_TEST

int main(void)
{
    Suite *s = suite_create("cli");
    TCase *tc = tcase_create("cli");
    tcase_add_test(tc, numbers_in_range_are_taken_whole);
    tcase_add_test(tc, integers_are_digits_only);
    tcase_add_test(tc, a_bad_option_value_is_named);
    tcase_add_test(tc, a_bad_integer_option_is_named);
    suite_add_tcase(s, tc);
    return tsc_check_run(s);
}
