/*
 * farm.c - see farm.h.
 */
#include "farm.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <sys/wait.h>

#include "base/stats.h"
#include "farm/client.h"
#include "files.h"
#include "proc.h"

void wait_endpoint(const char *epfile, pid_t master, double timeout_s, char *ep, size_t eplen)
{
    double deadline = stats_now() + timeout_s;
    for (;;) {
        size_t len;
        char *b = slurp(epfile, &len); /* NULL until the master made it */
        if (b && len > 6 && b[len - 1] == '\n') {
            b[len - 1] = 0;
            snprintf(ep, eplen, "%s", b);
            free(b);
            return;
        }
        free(b);
        if (master > 0 && waitpid(master, NULL, WNOHANG) != 0)
            fail_msg("the master exited before writing %s", epfile);
        if (stats_now() > deadline)
            fail_msg("no endpoint in %s after %.0f s", epfile, timeout_s);
        sleep_ms(20);
    }
}

int count_workers(net_t *net, const char *ep, double timeout_s)
{
    client_opts_t o = {ep, timeout_s, NULL, true, net, NULL};
    client_t cl;
    char err[1024];
    proto_worker_info_t *w = NULL;
    size_t n = 0;
    int rc = client_open(&cl, &o, err, sizeof err);
    if (rc == 0)
        rc = client_workers(&cl, &w, &n, err, sizeof err);
    client_close(&cl);
    free(w);
    return rc == 0 ? (int)n : -1;
}

int wait_workers(net_t *net, const char *ep, int want, double timeout_s)
{
    double deadline = stats_now() + timeout_s;
    for (;;) {
        int n = count_workers(net, ep, timeout_s);
        if (n == want || stats_now() > deadline)
            return n;
        sleep_ms(20);
    }
}
