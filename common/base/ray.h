/*
 * ray.h - rays, and the one place that offsets spawned ray origins.
 *
 * No epsilon is sprinkled over the shaders: every secondary ray (shadow,
 * reflected, refracted) starts at ray_offset(p, ng) on the side of the
 * geometric normal it leaves towards, with tmin = 0. The offset scales
 * with the magnitude of the hit point (Waechter & Binder, Ray Tracing Gems
 * ch. 6, adapted to doubles), so it is correct at any scene scale.
 */
#ifndef RF_RAY_H
#define RF_RAY_H

#include "base/vec3.h"

typedef struct ray {
    vec3 o;      /* origin */
    vec3 d;      /* direction (unit length for every ray the renderer makes) */
    double tmin; /* hits with t <= tmin are ignored */
    double tmax; /* hits with t >= tmax are ignored */
} ray_t;

/* Relative offset: 2^-40 of the largest coordinate, about 4000 ulps of a
 * double, far above the error of a computed hit point (a few ulps). */
#define RAY_OFFSET_REL 0x1p-40
/* Absolute floor for points at the origin itself. */
#define RAY_OFFSET_ABS 0x1p-60

/* p moved off its surface along n (unit; its sign selects the side). */
static inline vec3 ray_offset(vec3 p, vec3 n)
{
    double s = RAY_OFFSET_ABS + v3_maxabs(p) * RAY_OFFSET_REL;
    return v3_madd(p, n, s);
}

/* A ray leaving the surface at p (geometric normal ng) along unit d. */
static inline ray_t ray_spawn(vec3 p, vec3 ng, vec3 d)
{
    ray_t r;
    r.o = ray_offset(p, v3_dot(d, ng) >= 0 ? ng : v3_neg(ng));
    r.d = d;
    r.tmin = 0;
    r.tmax = INFINITY;
    return r;
}

/* A shadow ray from surface point p towards the point light at target:
 * unit direction, tmax just short of the light. */
static inline ray_t ray_spawn_to(vec3 p, vec3 ng, vec3 target)
{
    vec3 d = v3_sub(target, p);
    ray_t r;
    r.o = ray_offset(p, v3_dot(d, ng) >= 0 ? ng : v3_neg(ng));
    d = v3_sub(target, r.o);
    double dist = v3_len(d);
    r.d = v3_scale(d, 1.0 / dist);
    r.tmin = 0;
    r.tmax = dist * (1.0 - 0x1p-30);
    return r;
}

#endif
