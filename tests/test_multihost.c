/*
 * test_multihost.c - the farm across three network namespaces.
 *
 * Runs tests/multihost_netns.sh (master, w1 and w2 in their own network
 * namespaces joined by a bridge; w1's link is cut mid-job and brought back)
 * with $RAYFARM_BIN passed on. The script's exit status 77 ("SKIP": not
 * root, no `ip`, or namespaces cannot be made here) skips this program
 * (exit status 77, support/skip.h); any other non-zero status fails. The
 * script bounds each of its waits and cleans up after itself; it gets
 * SIGTERM if this program dies.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include <signal.h>
#include <unistd.h>

#include "support/proc.h"
#include "support/skip.h"

#define SCRIPT "tests/multihost_netns.sh"

static void test_link_cut_mid_job(void **state)
{
    (void)state;
    assert_int_equal(access(SCRIPT, R_OK), 0);
    if (!getenv("RAYFARM_BIN"))
        setenv("RAYFARM_BIN", "bin", 1);
    const char *argv[] = {"sh", SCRIPT, NULL};
    int rc = proc_reap(proc_spawn(argv, NULL, NULL, SIGTERM), -1);
    if (rc == SKIP_STATUS)
        skip_test("%s (see its SKIP line above)", SCRIPT);
    assert_int_equal(rc, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_link_cut_mid_job),
    };
    return tests_status(cmocka_run_group_tests(tests, NULL, NULL), TESTS_COUNT(tests));
}
