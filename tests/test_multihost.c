/*
 * test_multihost.c - the farm across three network namespaces.
 *
 * Runs tests/multihost_netns.sh (master, w1 and w2 in their own network
 * namespaces joined by a bridge; w1's link is cut mid-job and brought back)
 * with $RAYFARM_BIN passed on. The script's exit status 77 ("SKIP": not
 * root, no `ip`, or namespaces cannot be made here) is a cmocka skip; any
 * other non-zero status fails. The script bounds each of its waits and
 * cleans up after itself; it gets SIGTERM if this program dies.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include <signal.h>
#include <stdio.h>
#include <sys/prctl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#define SCRIPT "tests/multihost_netns.sh"
#define SKIP_STATUS 77

/* Runs sh SCRIPT; returns its exit status, -1 when it did not exit. */
static int run_script(void)
{
    fflush(stdout);
    fflush(stderr);
    pid_t pid = fork();
    if (pid < 0)
        return -1;
    if (pid == 0) {
        prctl(PR_SET_PDEATHSIG, SIGTERM);
        if (!getenv("RAYFARM_BIN"))
            setenv("RAYFARM_BIN", "bin", 1);
        execlp("sh", "sh", SCRIPT, (char *)NULL);
        perror("exec sh " SCRIPT);
        _exit(127);
    }
    int st;
    while (waitpid(pid, &st, 0) < 0)
        ;
    if (WIFEXITED(st))
        return WEXITSTATUS(st);
    fprintf(stderr, "%s: killed by signal %d\n", SCRIPT, WIFSIGNALED(st) ? WTERMSIG(st) : 0);
    return -1;
}

static void test_link_cut_mid_job(void **state)
{
    (void)state;
    assert_int_equal(access(SCRIPT, R_OK), 0);
    int rc = run_script();
    if (rc == SKIP_STATUS) {
        print_message("%s: skipped (see its SKIP line above)\n", SCRIPT);
        skip();
    }
    assert_int_equal(rc, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_link_cut_mid_job),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
