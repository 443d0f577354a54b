/* sig.c - stop signals, SIGPIPE, signal masks. See sig.h. */
#include "base/sig.h"

#include <errno.h>
#include <pthread.h>
#include <string.h>
#include <time.h>

static volatile sig_atomic_t stop_flag;

static void on_stop(int sig)
{
    (void)sig;
    stop_flag = 1;
}

/* Sets the action of sig to handler with no flags (no SA_RESTART) and an
 * empty mask. */
static int set_action(int sig, void (*handler)(int))
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = handler;
    sigemptyset(&sa.sa_mask);
    return sigaction(sig, &sa, NULL);
}

int sig_catch_stop(void)
{
    if (set_action(SIGINT, on_stop) != 0 || set_action(SIGTERM, on_stop) != 0 ||
        set_action(SIGPIPE, SIG_IGN) != 0)
        return -1;
    return 0;
}

bool sig_stopped(void)
{
    return stop_flag != 0;
}

int sig_default(void)
{
    int rc = 0;
    if (set_action(SIGINT, SIG_DFL) != 0 || set_action(SIGTERM, SIG_DFL) != 0 ||
        set_action(SIGPIPE, SIG_DFL) != 0)
        rc = -1;
    stop_flag = 0;
    return rc;
}

static void stop_set(sigset_t *s)
{
    sigemptyset(s);
    sigaddset(s, SIGINT);
    sigaddset(s, SIGTERM);
}

int sig_block_stop(sigset_t *old)
{
    sigset_t block;
    stop_set(&block);
    int e = pthread_sigmask(SIG_BLOCK, &block, old);
    if (e != 0) {
        errno = e;
        return -1;
    }
    return 0;
}

int sig_restore_mask(const sigset_t *old)
{
    int e = pthread_sigmask(SIG_SETMASK, old, NULL);
    if (e != 0) {
        errno = e;
        return -1;
    }
    return 0;
}

void sig_sleep_ms(long ms)
{
    if (ms < 0)
        ms = 0;
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    while (!stop_flag && nanosleep(&ts, &ts) != 0 && errno == EINTR)
        ;
}
