/*
 * ray.h - rays, rounding-error bounds, and the one place that offsets
 * spawned ray origins.
 *
 * No epsilon is sprinkled over the shaders. The scheme is pbrt-v4's
 * ("Managing Rounding Error", Pharr, Jakob, Humphreys, section 6.8):
 *  1. every surface hit carries a conservative bound perr on the error of
 *     its point, per component, set by the numbers the point was computed
 *     from (geom_surface(): the vertices of a triangle, the centre and
 *     radius of a sphere, ...), not by the point's own magnitude;
 *  2. a secondary ray (shadow, reflected, refracted) starts at
 *     ray_offset(p, perr, n): p moved along the geometric normal, to the
 *     side the ray leaves to, by perr projected on the normal, rounded
 *     away, so that the origin is on that side of the exact surface;
 *     tmin = 0;
 *  3. the kernels (geom.h) never report a hit whose t is within their own
 *     rounding error of 0: from an origin on the right side of the
 *     surface, or exactly on it, a ray leaving it cannot hit it again.
 * docs/rendering.md derives the bounds.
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

/* gamma(n) = n u / (1 - n u), u = 2^-53 the unit roundoff of a double:
 * n rounded operations in a row change a value by a factor within
 * 1 +- gamma(n) (Higham). A constant expression for constant n. */
#define RAY_GAMMA(n) ((double)(n) * 0x1p-53 / (1.0 - (double)(n) * 0x1p-53))

/* Shadow rays stop this fraction of the distance short of the light, the
 * analogue of pbrt's ShadowEpsilon: far above the few ulps of rounding in
 * the length and direction of the ray (gamma(4) of the distance), so a
 * surface that passes through the light itself does not shadow it. */
#define RAY_SHADOW_REL 0x1p-30

/* |a| . b for b >= 0 (an error box), rounded up (by 2^-50, more than
 * the gamma(3) of its own rounding): the projection of the box b on the
 * direction a. */
static inline double ray_err_dot(vec3 a, vec3 b)
{
    return (fabs(a.x) * b.x + fabs(a.y) * b.y + fabs(a.z) * b.z) * (1 + 0x1p-50);
}

/* p_k + off_k rounded away from p_k: off_k grown by 2^-50 (|p_k| +
 * |off_k|), which is more than the half ulp of the result that rounding
 * the sum to nearest can lose (at most 2^-53 |p_k + off_k|) plus the
 * rounding of the growth itself. So the result is at least off_k away
 * from p_k, towards off_k's sign (a zero off_k's sign too), by a few ulps
 * more: pbrt-v4 steps one ulp with NextFloatUp / NextFloatDown; this does
 * the same without branches or bit tricks, and vectorises. */
static inline double ray_away(double p, double off)
{
    return p + (off + copysign((fabs(p) + fabs(off)) * 0x1p-50, off));
}

/* p (error bound perr) moved off its surface along unit n, whose sign
 * selects the side: by perr projected on n, each component rounded away
 * (ray_away()). The result is on the n side of every point of the error
 * box around p (pbrt-v4 OffsetRayOrigin). A zero bound still moves p by a
 * few ulps along n (0 stays 0; a component where n is +-0 may move a few
 * ulps either way, which does not change the distance along n). */
static inline vec3 ray_offset(vec3 p, vec3 perr, vec3 n)
{
    double d = ray_err_dot(n, perr);
    return v3(ray_away(p.x, n.x * d), ray_away(p.y, n.y * d), ray_away(p.z, n.z * d));
}

/* A ray leaving the surface at p (error bound perr, unit geometric normal
 * ng) along unit d, from the side of the surface d points to. */
static inline ray_t ray_spawn(vec3 p, vec3 perr, vec3 ng, vec3 d)
{
    ray_t r;
    r.o = ray_offset(p, perr, v3_dot(d, ng) >= 0 ? ng : v3_neg(ng));
    r.d = d;
    r.tmin = 0;
    r.tmax = INFINITY;
    return r;
}

/* A shadow ray from surface point p (perr, ng as for ray_spawn()) towards
 * target (a light; its own error bound target_err, zero for a point
 * light): unit direction, tmax short of the target by the target's bound
 * projected on the direction and by RAY_SHADOW_REL of the distance. */
static inline ray_t ray_spawn_to(vec3 p, vec3 perr, vec3 ng, vec3 target, vec3 target_err)
{
    vec3 d = v3_sub(target, p);
    ray_t r;
    r.o = ray_offset(p, perr, v3_dot(d, ng) >= 0 ? ng : v3_neg(ng));
    d = v3_sub(target, r.o);
    double dist = v3_len(d);
    r.d = v3_scale(d, 1.0 / dist);
    r.tmin = 0;
    if (!v3_is_zero(target_err)) /* (folded away for a point light's constant 0) */
        dist -= ray_err_dot(r.d, target_err);
    r.tmax = dist * (1.0 - RAY_SHADOW_REL);
    return r;
}

#endif
