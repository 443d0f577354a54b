/*
 * geom.h - ray/primitive intersection kernels and hit records.
 *
 * Robust by construction, without fixed epsilons:
 *  - triangles: the watertight test of Woop, Benthin and Wald (JCGT 2013),
 *    with a per-ray precomputation (geom_ray_pre); a ray through a shared
 *    edge or vertex hits at least one of the triangles sharing it;
 *  - spheres: the numerically stable quadratic of Ray Tracing Gems ch. 7
 *    (solve relative to the centre, no catastrophic cancellation);
 *  - cones and planes: computed relative to a point on the primitive.
 * Every kernel accepts hits with tmin < t < tmax only and never returns NaN.
 * Degenerate (zero-area) triangles never report a hit.
 */
#ifndef RF_GEOM_H
#define RF_GEOM_H

#include <stdbool.h>
#include <stdint.h>

#include "ray.h"
#include "scene.h"

/* The nearest hit of a ray. */
typedef struct hit {
    double t;      /* ray parameter of the hit */
    uint32_t prim; /* PRIM_ID of the primitive hit, PRIM_NONE if none */
    double b1, b2; /* triangles: barycentrics of v[1], v[2]; cones: unused */
} hit_t;

/* Per-ray data of the watertight triangle test. */
typedef struct ray_pre {
    int kx, ky, kz;    /* axis permutation: kz = largest |d| component */
    double sx, sy, sz; /* shear constants */
} ray_pre_t;

void geom_ray_pre(const ray_t *r, ray_pre_t *pre);

/* Each kernel returns true and sets *t (and barycentrics) for a hit with
 * r->tmin < t < tmax. */
bool geom_sphere(const sphere_t *s, const ray_t *r, double tmax, double *t);
bool geom_plane(const plane_t *p, const ray_t *r, double tmax, double *t);
bool geom_cone(const cone_t *c, const ray_t *r, double tmax, double *t);
bool geom_tri(vec3 p0, vec3 p1, vec3 p2, const ray_t *r, const ray_pre_t *pre, double tmax,
              double *t, double *b1, double *b2);

/* Tests primitive id against r, updating *h when it is nearer, or at the
 * same t with a smaller id (the tie-break every scheme shares). Counts the
 * test in the matching counters field (c may be NULL). Returns true when *h
 * was updated. */
struct counters;
bool geom_prim_update(const scene_t *s, uint32_t id, const ray_t *r, const ray_pre_t *pre,
                      hit_t *h, struct counters *c);

/* Everything shading needs about a hit. */
typedef struct surface {
    vec3 p;            /* hit point (re-projected onto the primitive) */
    vec3 ng;           /* unit geometric normal, outward (front side) */
    vec3 ns;           /* unit shading normal, same hemisphere as ng */
    double u, v;       /* texture coordinates */
    uint32_t material; /* material index */
} surface_t;

/* Fills *sf for hit h of ray r. Normals are the primitive's outward ones;
 * the shader decides the side from dot(r->d, ng). Never NaN: degenerate
 * interpolated normals fall back to the geometric normal. */
void geom_surface(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf);

/* geom_surface() with (u, v) computed only when want_uv (else 0): the
 * shader asks for them only in scenes with textures, which saves the
 * atan2 and acos of every sphere and cone hit elsewhere. */
void geom_surface_ex(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf,
                     bool want_uv);

/* Axis-aligned bounds of a primitive (not for planes). */
void geom_bounds(const scene_t *s, uint32_t id, vec3 *lo, vec3 *hi);

#endif
