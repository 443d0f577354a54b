/*
 * rng.h - the tests' deterministic random numbers (splitmix64): the same
 * seed gives the same rays on every machine, so a failure reproduces.
 */
#ifndef RF_TEST_RNG_H
#define RF_TEST_RNG_H

#include <stdint.h>

#include "base/vec3.h"

static inline uint64_t rng_next(uint64_t *s)
{
    uint64_t z = (*s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

/* Uniform in [0, 1). */
static inline double rng_unit(uint64_t *s) { return (double)(rng_next(s) >> 11) * 0x1p-53; }

/* Uniform in [a, b). */
static inline double rng_range(uint64_t *s, double a, double b)
{
    return a + (b - a) * rng_unit(s);
}

/* Uniform unit direction (rejection sampling in the unit ball). */
static inline vec3 rng_dir(uint64_t *s)
{
    for (;;) {
        vec3 v = v3(2 * rng_unit(s) - 1, 2 * rng_unit(s) - 1, 2 * rng_unit(s) - 1);
        double l = v3_len(v);
        if (l > 0.1 && l <= 1)
            return v3_scale(v, 1 / l);
    }
}

#endif
