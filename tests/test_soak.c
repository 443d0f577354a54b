/*
 * test_soak.c - the short form of tests/soak.sh in the test suite: jobs
 * submitted while workers are SIGKILLed and restarted at random and the
 * master is SIGKILLed and restarted once on its --state; no job lost, every
 * PNG identical to its `rayfarm render --threads 1` reference.
 *
 * SOAK_JOBS (default 10 here) and the other SOAK_* variables pass through
 * to the script: `SOAK_JOBS=50 build/tests/test_soak` is the long form.
 * The script bounds itself (SOAK_TIMEOUT, 300 s) and cleans up its
 * processes; this wrapper adds a hard timeout on top.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "support/proc.h"

#include <stdio.h>

static void test_soak(void **state)
{
    (void)state;
    const char *b = test_bin_dir();
    const char *jobs = getenv("SOAK_JOBS");
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "SOAK_JOBS=%s timeout -k 5 400 sh tests/soak.sh '%s' 2>&1",
             jobs && *jobs ? jobs : "10", b);
    FILE *p = popen(cmd, "r");
    assert_non_null(p);
    char line[1024], summary[1024] = "";
    while (fgets(line, sizeof line, p)) {
        fputs(line, stderr);
        if (strncmp(line, "soak: ", 6) == 0 && strstr(line, " jobs, "))
            snprintf(summary, sizeof summary, "%s", line);
    }
    int st = pclose(p);
    assert_int_equal(st, 0);
    assert_non_null(strstr(summary, " 0 lost, 0 different"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_soak),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
