/* stats.c - counters arithmetic and clocks. See stats.h. */
#define _POSIX_C_SOURCE 200809L
#include "base/stats.h"

#include <string.h>
#include <sys/resource.h>
#include <time.h>

const char *const counters_names[COUNTERS_NFIELDS] = {
    "primary",     "eye_hits",   "shadow",      "reflected",  "refracted",
    "samples",     "cutoff",     "depth_limit", "tir",        "tests_sphere",
    "tests_tri",   "tests_cone", "tests_plane", "tests_bound", "texture_lookups",
};

void counters_add(counters_t *dst, const counters_t *src)
{
    uint64_t d[COUNTERS_NFIELDS], s[COUNTERS_NFIELDS];
    memcpy(d, dst, sizeof d);
    memcpy(s, src, sizeof s);
    for (size_t i = 0; i < COUNTERS_NFIELDS; i++)
        d[i] += s[i];
    memcpy(dst, d, sizeof d);
}

uint64_t counters_rays(const counters_t *c)
{
    return c->primary + c->shadow + c->reflected + c->refracted;
}

uint64_t counters_tests(const counters_t *c)
{
    return c->tests_sphere + c->tests_tri + c->tests_cone + c->tests_plane + c->tests_bound;
}

double stats_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

uint64_t stats_peak_rss(void)
{
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0)
        return 0;
    return (uint64_t)ru.ru_maxrss * 1024u;
}
