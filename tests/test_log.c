/*
 * test_log.c - program log lines (common/base/log.c): the exact bytes of
 * info and error lines with and without the pid, --quiet, and whole lines
 * when several threads log at once. stderr is redirected to a file.
 */
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "base/log.h"

static int saved_fd = -1;
static FILE *capture;

/* stderr goes to a temporary file until end_capture(). */
static void begin_capture(void)
{
    fflush(stderr);
    capture = tmpfile();
    assert_non_null(capture);
    saved_fd = dup(2);
    assert_true(saved_fd >= 0);
    assert_true(dup2(fileno(capture), 2) >= 0);
}

/* Restores stderr; returns what was written (malloc'd). */
static char *end_capture(void)
{
    fflush(stderr);
    dup2(saved_fd, 2);
    close(saved_fd);
    fseek(capture, 0, SEEK_END);
    long n = ftell(capture);
    assert_true(n >= 0);
    rewind(capture);
    char *s = calloc(1, (size_t)n + 1);
    assert_non_null(s);
    assert_int_equal(fread(s, 1, (size_t)n, capture), (size_t)n);
    fclose(capture);
    return s;
}

static void test_lines(void **state)
{
    (void)state;
    log_t w = {"rayfarm-worker", true, false};
    log_t m = {"rayfarm-master", false, false};
    begin_capture();
    log_info(&w, "cached bundle %.12s (%zu bytes)", "0123456789abcdef", (size_t)1234);
    log_info(&m, "job %d failed: %s", 3, "boom");
    log_error(&w, "keys: %s", "no such file");
    char *out = end_capture();
    char want[512];
    snprintf(want, sizeof want,
             "rayfarm-worker[%ld]: cached bundle 0123456789ab (1234 bytes)\n"
             "rayfarm-master: job 3 failed: boom\n"
             "rayfarm-worker: keys: no such file\n",
             (long)getpid());
    assert_string_equal(out, want);
    free(out);
}

static void test_quiet(void **state)
{
    (void)state;
    log_t q = {"rayfarm-worker", true, true};
    begin_capture();
    log_info(&q, "connected: heartbeat %d ms", 1000);
    log_error(&q, "master refused us: %s", "version");
    char *out = end_capture();
    assert_string_equal(out, "rayfarm-worker: master refused us: version\n");
    free(out);
}

#define NTHREADS 4
#define NLINES 2000
#define FILLER "-----------------------------------------------------------------"

static void *logger(void *arg)
{
    const log_t *l = arg;
    for (int i = 0; i < NLINES; i++)
        log_info(l, "line %d of a message long enough to be written in pieces %s", i, FILLER);
    return NULL;
}

/* Every line of every thread comes out whole (without the lock on stderr
 * they mix in most runs). */
static void test_threads(void **state)
{
    (void)state;
    log_t l = {"p", true, false};
    pthread_t th[NTHREADS];
    int started = 0;
    begin_capture();
    for (; started < NTHREADS; started++)
        if (pthread_create(&th[started], NULL, logger, &l) != 0)
            break;
    for (int t = 0; t < started; t++)
        pthread_join(th[t], NULL);
    char *out = end_capture();
    assert_int_equal(started, NTHREADS);
    char prefix[64];
    int pl = snprintf(prefix, sizeof prefix, "p[%ld]: line ", (long)getpid());
    int lines = 0;
    for (char *s = out, *nl; *s; s = nl + 1) {
        nl = strchr(s, '\n');
        assert_non_null(nl);
        assert_memory_equal(s, prefix, (size_t)pl);
        long i = strtol(s + pl, NULL, 10);
        char want[256];
        int wl = snprintf(want, sizeof want,
                          "p[%ld]: line %ld of a message long enough to be written in pieces "
                          "%s\n",
                          (long)getpid(), i, FILLER);
        assert_int_equal(nl + 1 - s, wl);
        assert_memory_equal(s, want, (size_t)wl);
        lines++;
    }
    assert_int_equal(lines, NTHREADS * NLINES);
    free(out);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lines),
        cmocka_unit_test(test_quiet),
        cmocka_unit_test(test_threads),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
