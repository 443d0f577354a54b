/*
 * farm_cli.c - the options, job ids and client of the farm commands
 * (farm_cli.h).
 */
#include "farm_cli.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "base/sig.h"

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

bool cli_farm_option(opt_t *o, const char **endpoint, const char **keys_dir, double *timeout_s)
{
    if (opt_value(o, "--master"))
        *endpoint = o->val;
    else if (opt_value(o, "--keys"))
        *keys_dir = o->val;
    else if (opt_value(o, "--timeout"))
        opt_double(o, 0.001, 1e6, timeout_s);
    else
        return false;
    return true;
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
    client_opts_t o = {endpoint, timeout_s, keys_dir, no_keys, NULL, sig_stop_flag()};
    char err[1024];
    if (client_open(cl, &o, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return -1;
    }
    return 0;
}
