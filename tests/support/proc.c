/*
 * proc.c - see proc.h.
 */
#include "proc.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "base/stats.h"

const char *test_bin_dir(void)
{
    const char *d = getenv("RAYFARM_BIN");
    return d && d[0] ? d : "bin";
}

const char *test_bin(const char *prog)
{
    static char paths[8][1024];
    static int k;
    char *p = paths[k++ % 8];
    snprintf(p, sizeof paths[0], "%s/%s", test_bin_dir(), prog);
    return p;
}

void sleep_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

/* In the child: fd becomes path (opened for writing). 0 / -1. */
static int redirect(int fd, const char *path)
{
    int f = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (f < 0 || dup2(f, fd) < 0)
        return -1;
    close(f);
    return 0;
}

pid_t proc_spawn(const char *const *argv, const char *out, const char *err, int death_sig)
{
    fflush(stdout);
    fflush(stderr);
    pid_t parent = getpid();
    pid_t pid = fork();
    if (pid < 0)
        fail_msg("fork: %s", strerror(errno));
    if (pid > 0)
        return pid;
    if (death_sig) {
        prctl(PR_SET_PDEATHSIG, death_sig);
        if (getppid() != parent)
            _exit(127); /* the test died before the line above */
    }
    int nul = open("/dev/null", O_RDONLY);
    if (nul < 0 || dup2(nul, 0) < 0)
        _exit(127);
    close(nul);
    if (out && redirect(1, out) < 0)
        _exit(127);
    if (err && out && strcmp(err, out) == 0) {
        if (dup2(1, 2) < 0)
            _exit(127);
    } else if (err && redirect(2, err) < 0) {
        _exit(127);
    }
    execvp(argv[0], (char *const *)argv);
    fprintf(stderr, "exec %s: %s\n", argv[0], strerror(errno));
    _exit(127);
}

int proc_reap(pid_t pid, double timeout_s)
{
    double deadline = stats_now() + timeout_s;
    int st = 0;
    for (;;) {
        pid_t r = waitpid(pid, &st, timeout_s < 0 ? 0 : WNOHANG);
        if (r == pid)
            break;
        if (r < 0 && errno != EINTR)
            return -1;
        if (timeout_s >= 0 && stats_now() > deadline) {
            kill(pid, SIGKILL);
            waitpid(pid, &st, 0);
            return -1;
        }
        if (r == 0)
            sleep_ms(10);
    }
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}
