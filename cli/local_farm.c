/*
 * local_farm.c - `rayfarm render --workers N`: a farm on this machine.
 *
 * Starts rayfarm-master (found beside this binary) on a private ipc://
 * endpoint in a fresh temporary directory and N rayfarm-worker processes,
 * submits the job through the same client code as `rayfarm submit`
 * (submit_run), and stops everything at exit, also on Ctrl-C and SIGTERM:
 * the children get SIGTERM (SIGKILL after a few seconds), the socket and
 * the directory are removed. Children die with this process too
 * (PR_SET_PDEATHSIG). The farm talks in clear: the socket is private.
 */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "base/sig.h"
#include "base/stats.h"
#include "cli.h"
#include "farm_cli.h"

#define MAX_WORKERS 64

typedef struct local_farm {
    pid_t pids[1 + MAX_WORKERS]; /* [0] the master, then the workers; 0 once reaped */
    int npids;
    char dir[512];               /* temporary directory for the ipc socket */
    char sock_path[600];
} local_farm_t;

static pid_t spawn(char *const argv[])
{
    pid_t parent = getpid();
    pid_t pid = fork();
    if (pid != 0)
        return pid; /* -1 or the child's */
    /* Child: die with the parent, restore default signals, exec. */
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent)
        _exit(127);
    sig_default();
    unsetenv("RAYFARM_KEYS"); /* the local farm talks over a private ipc path, in clear */
    execv(argv[0], argv);
    fprintf(stderr, "rayfarm: exec %s: %s\n", argv[0], strerror(errno));
    _exit(127);
}

static void farm_stop(local_farm_t *f)
{
    /* Everyone at once (the image is written: no worker needs the master
     * any more, a BYE to a master that is leaving is harmless), then reap
     * with short polls: this is wall time of every `render --workers`. */
    for (int i = 0; i < f->npids; i++)
        if (f->pids[i] > 0)
            kill(f->pids[i], SIGTERM);
    double deadline = stats_now() + 5.0;
    for (int i = 0; i < f->npids; i++) {
        if (f->pids[i] <= 0)
            continue;
        for (;;) {
            pid_t r = waitpid(f->pids[i], NULL, WNOHANG);
            if (r == f->pids[i] || (r < 0 && errno != EINTR))
                break;
            if (stats_now() > deadline) {
                kill(f->pids[i], SIGKILL);
                waitpid(f->pids[i], NULL, 0);
                break;
            }
            /* Not sig_sleep_ms(): it returns at once after a stop
             * signal, and this loop also runs after Ctrl-C, where it
             * would spin. A signal cuts this sleep short: fine. */
            struct timespec ts = {0, 2 * 1000000L};
            nanosleep(&ts, NULL);
        }
        f->pids[i] = 0;
    }
    if (f->sock_path[0])
        unlink(f->sock_path);
    if (f->dir[0])
        rmdir(f->dir);
}

/* client_wait_t.alive: reports every process that has exited; fails when
 * the master or the last worker has. */
static int farm_alive(void *ctx, char *err, size_t errlen)
{
    local_farm_t *f = ctx;
    int workers = 0;
    for (int i = 0; i < f->npids; i++) {
        if (f->pids[i] <= 0)
            continue;
        int st;
        pid_t r = waitpid(f->pids[i], &st, WNOHANG);
        if (r == f->pids[i]) {
            fprintf(stderr, "rayfarm: local %s (pid %ld) exited with status %d\n",
                    i == 0 ? "master" : "worker", (long)f->pids[i],
                    WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st));
            f->pids[i] = 0;
            if (i == 0) {
                snprintf(err, errlen, "the local farm has lost its master");
                return -1;
            }
        } else if (i > 0) {
            workers++;
        }
    }
    if (workers == 0) {
        snprintf(err, errlen, "the local farm has no worker left");
        return -1;
    }
    return 0;
}

int farm_render_local(const struct render_opts *o)
{
    char master_bin[4200], worker_bin[4200];
    if (cli_sibling("rayfarm-master", master_bin, sizeof master_bin) < 0 ||
        cli_sibling("rayfarm-worker", worker_bin, sizeof worker_bin) < 0)
        return 1;
    if (access(master_bin, X_OK) != 0 || access(worker_bin, X_OK) != 0) {
        fprintf(stderr, "rayfarm: --workers needs %s and %s\n", master_bin, worker_bin);
        return 1;
    }
    if (o->workers < 1 || o->workers > MAX_WORKERS) {
        fprintf(stderr, "rayfarm: --workers: 1..%d\n", MAX_WORKERS);
        return 2;
    }
    local_farm_t f;
    memset(&f, 0, sizeof f);
    const char *tmp = getenv("TMPDIR");
    if (!tmp || !*tmp || strlen(tmp) > 60)
        tmp = "/tmp";
    snprintf(f.dir, sizeof f.dir, "%s/rayfarm-XXXXXX", tmp);
    if (!mkdtemp(f.dir)) {
        fprintf(stderr, "rayfarm: mkdtemp %s: %s\n", f.dir, strerror(errno));
        return 1;
    }
    snprintf(f.sock_path, sizeof f.sock_path, "%s/master.ipc", f.dir);
    char endpoint[700];
    snprintf(endpoint, sizeof endpoint, "ipc://%s", f.sock_path);
    /* Its workers must not pick up CURVE keys from the environment either
     * (the private master has none: the handshake would never complete). */
    unsetenv("RAYFARM_KEYS");
    sig_catch_stop();

    char threads[16];
    snprintf(threads, sizeof threads, "%d", o->threads > 0 ? o->threads : 1);
    char *margv[] = {master_bin, "--bind", endpoint, "--quiet", NULL};
    char *wargv[] = {worker_bin, "--master", endpoint, "--threads", threads, "--quiet", NULL};
    int status = 1;
    f.pids[0] = spawn(margv);
    f.npids = 1;
    if (f.pids[0] < 0) {
        fprintf(stderr, "rayfarm: fork: %s\n", strerror(errno));
        f.pids[0] = 0;
        goto out;
    }
    for (int i = 0; i < o->workers; i++) {
        pid_t p = spawn(wargv);
        if (p < 0) {
            fprintf(stderr, "rayfarm: fork: %s\n", strerror(errno));
            goto out;
        }
        f.pids[f.npids++] = p;
    }
    submit_opts_t so = {o,     endpoint,         NULL, true, NULL, false, 0, CLIENT_TIMEOUT_S,
                        farm_alive, &f};
    status = submit_run(&so);
    if (status == 130)
        status = 1;
out:
    farm_stop(&f);
    return status;
}
