/*
 * farm_cli.c - signals, option values and the client of the farm commands
 * (farm_cli.h).
 */
#include "farm_cli.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

volatile sig_atomic_t cli_interrupted;

static void on_interrupt(int sig)
{
    (void)sig;
    cli_interrupted = 1;
}

void cli_catch_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_interrupt;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
}

const char *cli_default_master(void)
{
    const char *e = getenv("RAYFARM_MASTER");
    return e && *e ? e : NULL;
}

int cli_parse_job_id(const char *s, uint64_t *id)
{
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (!*s || *end || errno || v == 0 || s[0] == '-') {
        fprintf(stderr, "rayfarm: '%s' is not a job id\n", s);
        return -1;
    }
    *id = v;
    return 0;
}

int cli_parse_timeout(const char *s, double *t)
{
    char *end;
    double v = strtod(s, &end);
    if (!*s || *end || !(v > 0 && v < 1e6)) {
        fprintf(stderr, "rayfarm: --timeout: expected seconds > 0, got '%s'\n", s);
        return -1;
    }
    *t = v;
    return 0;
}

int cli_check_writable(const char *path)
{
    if (!path)
        return 0;
    char dir[4096];
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(dir, sizeof dir, ".");
    else if (slash == path)
        snprintf(dir, sizeof dir, "/");
    else
        snprintf(dir, sizeof dir, "%.*s", (int)(slash - path), path);
    if (access(dir, W_OK | X_OK) != 0) {
        fprintf(stderr, "rayfarm: %s: cannot write in %s: %s\n", path, dir, strerror(errno));
        return -1;
    }
    return 0;
}

int cli_open(client_t *cl, const char *endpoint, const char *keys_dir, bool no_keys,
             double timeout_s)
{
    client_opts_t o = {endpoint, timeout_s, keys_dir, no_keys, NULL, &cli_interrupted};
    char err[1024];
    if (client_open(cl, &o, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return -1;
    }
    return 0;
}
