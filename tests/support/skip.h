/*
 * skip.h - how a test program says it skipped (tests/run.sh counts it).
 *
 * The convention is automake's: a test program that could not check what
 * it exists for (not root, a tool or a binary missing, a setting that
 * makes its checks meaningless) prints why and exits SKIP_STATUS, 77;
 * run.sh reports it as skipped, neither passed nor failed. A program whose
 * tests skip only in part passes; cmocka lists the skipped tests.
 *
 *   static void test_x(void **state)
 *   {
 *       if (!have_thing)
 *           skip_test("no thing here");     // prints, counts, cmocka skip()
 *       ...
 *   }
 *   int main(void)
 *   {
 *       const struct CMUnitTest tests[] = {...};
 *       return tests_status(cmocka_run_group_tests(tests, NULL, NULL), TESTS_COUNT(tests));
 *   }
 */
#ifndef RF_TEST_SKIP_H
#define RF_TEST_SKIP_H

#include <stddef.h>

#define SKIP_STATUS 77
#define TESTS_COUNT(tests) (sizeof(tests) / sizeof((tests)[0]))

/* Prints "skipped: WHY" (printf format) and skips the running cmocka test
 * (cmocka's skip(): does not return). */
void skip_test(const char *fmt, ...) __attribute__((format(printf, 1, 2), noreturn));

/* The exit status of a test program from cmocka_run_group_tests()'s
 * count of failures and the number of its tests: 1 when any failed,
 * SKIP_STATUS when every one skipped through skip_test(), else 0. */
int tests_status(int failed, size_t ntests);

#endif
