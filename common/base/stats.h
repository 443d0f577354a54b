/*
 * stats.h - render counters: rays by kind, intersection tests, traversal.
 *
 * Each render thread owns one counters_t and adds to it without locks;
 * counters_add() sums them per tile and per job. All counts are exact
 * integers, so sums do not depend on the order tiles finish in.
 */
#ifndef RF_STATS_H
#define RF_STATS_H

#include <stdint.h>
#include <stdio.h>

typedef struct counters {
    uint64_t primary;      /* eye rays traced */
    uint64_t eye_hits;     /* eye rays that hit an object */
    uint64_t shadow;       /* shadow rays traced (one per light tested) */
    uint64_t reflected;    /* reflection rays traced */
    uint64_t refracted;    /* refraction rays traced */
    uint64_t samples;      /* radiance samples taken on the image plane */
    uint64_t cutoff;       /* secondary rays skipped by the contribution cut-off */
    uint64_t depth_limit;  /* secondary rays not traced: depth limit reached */
    uint64_t tir;          /* total internal reflections */
    uint64_t tests_sphere; /* ray-sphere intersection tests */
    uint64_t tests_tri;    /* ray-triangle intersection tests */
    uint64_t tests_cone;   /* ray-cone intersection tests */
    uint64_t tests_plane;  /* ray-plane intersection tests */
    uint64_t tests_bound;  /* bounding-volume tests (BVH boxes, bounding spheres) */
    uint64_t texture_lookups; /* texture evaluations */
} counters_t;

/* Number of uint64_t fields above (they are summed as an array). */
#define COUNTERS_NFIELDS (sizeof(counters_t) / sizeof(uint64_t))

/* Field names in declaration order, for JSON and the wire protocol. */
extern const char *const counters_names[COUNTERS_NFIELDS];

/* dst += src, field by field. */
void counters_add(counters_t *dst, const counters_t *src);

/* All rays traced: primary + shadow + reflected + refracted. */
uint64_t counters_rays(const counters_t *c);

/* All intersection tests (primitives and bounds). */
uint64_t counters_tests(const counters_t *c);

/* Timings of one render, in seconds (wall clock). */
typedef struct render_times {
    double load_s;   /* reading and parsing the scene and its assets */
    double build_s;  /* commit: precomputation and acceleration build */
    double render_s; /* tracing */
} render_times_t;

/* Seconds from a monotonic clock. */
double stats_now(void);

/* Peak resident set size of this process in bytes (0 if unknown). */
uint64_t stats_peak_rss(void);

#endif
