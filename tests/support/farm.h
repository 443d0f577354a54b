/*
 * farm.h - a running master in tests: the endpoint it writes to its
 * --endpoint-file, the workers it lists (through common/farm/client.h,
 * the clients' own code).
 */
#ifndef RF_TEST_FARM_H
#define RF_TEST_FARM_H

#include <stddef.h>
#include <sys/types.h>

#include "farm/net.h"

/* Polls epfile until the master has written its endpoint line into it and
 * copies the endpoint (without the newline) into ep. When master > 0 it
 * must keep running meanwhile. Fails the test after timeout_s seconds or
 * when the master exits. */
void wait_endpoint(const char *epfile, pid_t master, double timeout_s, char *ep, size_t eplen);

/* The number of workers the master at ep lists (a WORKERS request, in
 * clear, on net: NULL for a context of its own), or -1 when it does not
 * answer within timeout_s. */
int count_workers(net_t *net, const char *ep, double timeout_s);

/* Polls until the master at ep lists want workers, up to timeout_s
 * seconds; returns the last count (want, unless time ran out). */
int wait_workers(net_t *net, const char *ep, int want, double timeout_s);

#endif
