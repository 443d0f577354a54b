/*
 * test_sig.c - stop signals (common/base/sig.c): SIGINT and SIGTERM set
 * the flag through a handler without SA_RESTART (a blocked read returns
 * EINTR), SIGPIPE is ignored (EPIPE instead of death), blocked stop
 * signals wait until the mask is restored, sig_default() undoes it all,
 * and sig_sleep_ms() ends on a stop signal.
 *
 * Signals are sent by a helper thread with pthread_kill() until the main
 * thread reports that its call returned; a helper that gives up (the call
 * never returned) ends the test program with a message.
 */
#include <errno.h>
#include <pthread.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>

#include <cmocka.h>

#include "base/sig.h"

static void fresh(void)
{
    assert_int_equal(sig_default(), 0);
    assert_false(sig_stopped());
    assert_int_equal(sig_catch_stop(), 0);
    assert_false(sig_stopped());
}

static void test_actions(void **state)
{
    (void)state;
    fresh();
    struct sigaction sa;
    for (int k = 0; k < 2; k++) {
        int s = k ? SIGTERM : SIGINT;
        assert_int_equal(sigaction(s, NULL, &sa), 0);
        assert_true(sa.sa_handler != SIG_DFL && sa.sa_handler != SIG_IGN);
        assert_int_equal(sa.sa_flags & SA_RESTART, 0);
    }
    assert_int_equal(sigaction(SIGPIPE, NULL, &sa), 0);
    assert_true(sa.sa_handler == SIG_IGN);

    /* back to the defaults */
    assert_int_equal(sig_default(), 0);
    int sigs[] = {SIGINT, SIGTERM, SIGPIPE};
    for (int k = 0; k < 3; k++) {
        assert_int_equal(sigaction(sigs[k], NULL, &sa), 0);
        assert_true(sa.sa_handler == SIG_DFL);
    }
}

static void test_sigpipe_ignored(void **state)
{
    (void)state;
    fresh();
    int p[2];
    assert_int_equal(pipe(p), 0);
    close(p[0]);
    errno = 0;
    assert_int_equal(write(p[1], "x", 1), -1); /* alive: no SIGPIPE death */
    assert_int_equal(errno, EPIPE);
    close(p[1]);
    raise(SIGPIPE);
    assert_false(sig_stopped());
}

/* ---- a helper thread that signals the main thread --------------------------- */

typedef struct pester {
    pthread_t target;
    int sig;
    volatile sig_atomic_t done; /* set by the main thread when its call returned */
    int fallback_fd;            /* >= 0: written to after giving up, to end a blocked read */
    const char *what;
} pester_t;

static void *pester(void *arg)
{
    pester_t *p = arg;
    for (int i = 0; i < 2000 && !p->done; i++) {
        pthread_kill(p->target, p->sig);
        struct timespec ts = {0, 5 * 1000000L};
        nanosleep(&ts, NULL);
    }
    if (p->done)
        return NULL;
    if (p->fallback_fd >= 0) {
        (void)!write(p->fallback_fd, "x", 1); /* the read returns 1: the test fails */
        return NULL;
    }
    fprintf(stderr, "test_sig: %s did not return on signal %d\n", p->what, p->sig);
    _exit(1);
}

/* A read blocked on an empty pipe returns EINTR on SIGTERM (it would be
 * restarted, and go on blocking, with SA_RESTART). */
static void test_stop_interrupts_read(void **state)
{
    (void)state;
    fresh();
    int fds[2];
    assert_int_equal(pipe(fds), 0);
    pester_t p = {pthread_self(), SIGTERM, 0, fds[1], "read"};
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, pester, &p), 0);
    char c;
    errno = 0;
    ssize_t n = read(fds[0], &c, 1);
    int e = errno;
    p.done = 1;
    pthread_join(th, NULL);
    close(fds[0]);
    close(fds[1]);
    assert_int_equal(n, -1);
    assert_int_equal(e, EINTR);
    assert_true(sig_stopped());
}

static void test_sleep_ends_on_stop(void **state)
{
    (void)state;
    fresh();
    pester_t p = {pthread_self(), SIGINT, 0, -1, "sig_sleep_ms"};
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, pester, &p), 0);
    sig_sleep_ms(24L * 3600 * 1000);
    p.done = 1;
    pthread_join(th, NULL);
    assert_true(sig_stopped());
    sig_sleep_ms(24L * 3600 * 1000); /* stopped already: returns at once */
}

/* Blocked, a stop signal waits; the mask restored, it arrives. */
static void test_block(void **state)
{
    (void)state;
    fresh();
    sigset_t old, pending;
    assert_int_equal(sig_block_stop(&old), 0);
    raise(SIGTERM);
    assert_false(sig_stopped());
    sigemptyset(&pending);
    assert_int_equal(sigpending(&pending), 0);
    assert_true(sigismember(&pending, SIGTERM));
    assert_false(sigismember(&old, SIGTERM));
    assert_int_equal(sig_restore_mask(&old), 0);
    assert_true(sig_stopped());
    assert_int_equal(sig_default(), 0);
    assert_false(sig_stopped());
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_actions),
        cmocka_unit_test(test_sigpipe_ignored),
        cmocka_unit_test(test_stop_interrupts_read),
        cmocka_unit_test(test_sleep_ends_on_stop),
        cmocka_unit_test(test_block),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
