/* The main() of every Check binary: run the suite (Check forks per test unless CK_FORK=no),
 * print Check's summary, exit 0 only if every test passed. */
#ifndef TSC_CHECK_H
#define TSC_CHECK_H

#include <check.h>
#include <stdlib.h>

static inline int tsc_check_run(Suite *s)
{
    SRunner *sr = srunner_create(s);
    srunner_run_all(sr, CK_NORMAL);
    const int failed = srunner_ntests_failed(sr);
    srunner_free(sr);
    return failed == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}

#endif
