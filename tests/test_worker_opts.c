/*
 * test_worker_opts.c - rayfarm-worker's command line: every refused option
 * exits 2 with one line naming the option (and for numbers the range and
 * what was given), both "--name VALUE" and "--name=VALUE" are taken, and
 * --help prints the usage and exits 0. The worker never gets as far as
 * connecting: each case fails during option parsing (or right after, for
 * RAYFARM_THREADS).
 *
 * Needs $RAYFARM_BIN (the directory of the binaries, "bin" by default).
 */
#include <errno.h>
#include <poll.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmocka.h>

#include "support/proc.h"

#define TIMEOUT_MS 30000

/* Runs rayfarm-worker with args (NULL-terminated) and the environment
 * variable env ("NAME=VALUE", or NULL) on top of one without RAYFARM_*;
 * stdout and stderr go to out. Returns the exit status (-1: killed after
 * TIMEOUT_MS). */
static int run_worker(const char *const *args, const char *env, char *out, size_t outlen)
{
    const char *path = test_bin("rayfarm-worker");
    const char *argv[32] = {path};
    int n = 1;
    for (; args[n - 1] && n < 31; n++)
        argv[n] = args[n - 1];
    argv[n] = NULL;
    int p[2];
    assert_int_equal(pipe(p), 0);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        dup2(p[1], 1);
        dup2(p[1], 2);
        close(p[0]);
        close(p[1]);
        unsetenv("RAYFARM_MASTER");
        unsetenv("RAYFARM_THREADS");
        unsetenv("RAYFARM_KEYS");
        unsetenv("RAYFARM_KEY_NAME");
        const char *eq = env ? strchr(env, '=') : NULL;
        if (eq) {
            char name[64];
            snprintf(name, sizeof name, "%.*s", (int)(eq - env), env);
            setenv(name, eq + 1, 1);
        }
        execv(path, (char *const *)argv);
        _exit(127);
    }
    close(p[1]);
    size_t len = 0;
    bool timeout = false;
    for (;;) {
        struct pollfd pf = {p[0], POLLIN, 0};
        int r = poll(&pf, 1, TIMEOUT_MS);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0) {
            timeout = true;
            break;
        }
        ssize_t k = read(p[0], out + len, outlen - 1 - len);
        if (k <= 0)
            break;
        len += (size_t)k;
        if (len == outlen - 1)
            break;
    }
    out[len] = 0;
    close(p[0]);
    if (timeout)
        kill(pid, SIGKILL);
    int st;
    assert_int_equal(waitpid(pid, &st, 0), pid);
    if (timeout)
        return -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

#define EP "--master", "tcp://127.0.0.1:1"

typedef struct refusal {
    const char *args[8];
    const char *env;
    const char *line; /* all the worker prints, after "rayfarm-worker: " */
} refusal_t;

static const refusal_t refusals[] = {
    {{NULL}, NULL, "--master ENDPOINT (or RAYFARM_MASTER) is required"},
    {{"--master", NULL}, NULL, "--master needs a value"},
    {{"--master="}, NULL, "--master ENDPOINT (or RAYFARM_MASTER) is required"},
    {{EP, "--heartbeat"}, NULL, "--heartbeat needs a value"},
    {{EP, "--heartbeat", "5"}, NULL, "--heartbeat: expected an integer in 10..3600000, got '5'"},
    {{EP, "--heartbeat=abc"}, NULL, "--heartbeat: expected an integer in 10..3600000, got 'abc'"},
    {{EP, "--heartbeat", "3600001"}, NULL,
     "--heartbeat: expected an integer in 10..3600000, got '3600001'"},
    {{EP, "--max-prims", "0"}, NULL,
     "--max-prims: expected an integer in 1..1099511627776, got '0'"},
    {{EP, "--max-texels=1099511627777"}, NULL,
     "--max-texels: expected an integer in 1..1099511627776, got '1099511627777'"},
    {{EP, "--max-msg", "4095"}, NULL,
     "--max-msg: expected an integer in 4096..2147483648, got '4095'"},
    {{EP, "--max-msg", "99999999999999999999"}, NULL,
     "--max-msg: expected an integer in 4096..2147483648, got '99999999999999999999'"},
    {{EP, "--max-msg", ""}, NULL, "--max-msg: expected an integer in 4096..2147483648, got ''"},
    {{EP, "--threads", "0"}, NULL, "threads: expected an integer in 1..1024, got '0'"},
    {{EP, "--threads=2x"}, NULL, "threads: expected an integer in 1..1024, got '2x'"},
    {{EP}, "RAYFARM_THREADS=many", "threads: expected an integer in 1..1024, got 'many'"},
};

static void test_refused(void **state)
{
    (void)state;
    for (size_t k = 0; k < sizeof refusals / sizeof refusals[0]; k++) {
        char out[4096], want[512];
        int rc = run_worker(refusals[k].args, refusals[k].env, out, sizeof out);
        snprintf(want, sizeof want, "rayfarm-worker: %s\n", refusals[k].line);
        if (rc != 2 || strcmp(out, want) != 0)
            fail_msg("case %zu: exit %d, printed \"%s\", expected exit 2 and \"%s\"", k, rc, out,
                     want);
    }
}

/* An unknown argument is named, then the usage follows on stderr; the
 * options before it were taken (in both spellings). */
static void test_unexpected(void **state)
{
    (void)state;
    static const char *const cases[][8] = {
        {"--bogus"},
        {EP, "--max-prims=5", "--heartbeat", "100", "--bogus"},
        {"--master=tcp://127.0.0.1:1", "--threads=2", "-q", "--null-render", "--bogus"},
        {EP, "--quiet=1"},      /* a flag takes no value */
        {EP, "--heartbeatx=5"}, /* not --heartbeat */
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        char out[4096], want[256];
        int rc = run_worker(cases[k], NULL, out, sizeof out);
        const char *bad = NULL;
        for (int i = 0; cases[k][i]; i++)
            bad = cases[k][i];
        snprintf(want, sizeof want, "rayfarm-worker: unexpected argument '%s'\nusage: ", bad);
        if (rc != 2 || strncmp(out, want, strlen(want)) != 0)
            fail_msg("case %zu: exit %d, printed \"%s\"", k, rc, out);
        assert_non_null(strstr(out, "  --max-msg BYTES     largest message accepted"));
    }
}

static void test_help(void **state)
{
    (void)state;
    static const char *const h[] = {"-h", NULL}, *const help[] = {EP, "--help", NULL};
    char out[4096];
    assert_int_equal(run_worker(h, NULL, out, sizeof out), 0);
    assert_non_null(strstr(out, "usage: rayfarm-worker --master ENDPOINT"));
    assert_non_null(strstr(out, "--null-render"));
    assert_int_equal(run_worker(help, NULL, out, sizeof out), 0);
    assert_non_null(strstr(out, "usage: rayfarm-worker --master ENDPOINT"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_refused),
        cmocka_unit_test(test_unexpected),
        cmocka_unit_test(test_help),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
