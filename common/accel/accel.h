/*
 * accel.h - acceleration structures: none, bounding spheres, BVH, Embree.
 *
 * Built by the caller over a committed scene (the scene does not own it)
 * and read-only afterwards; one scene may carry several. Every native
 * scheme returns the same closest hit (same t, same primitive, same
 * barycentrics) for the same ray, because all of them call
 * geom_prim_update() with its shared tie-break; images are identical bit
 * for bit across them.
 *
 *  ACCEL_NONE    every ray against every primitive;
 *  ACCEL_SPHERE  one bounding sphere per mesh object (the extent test of
 *                the student ray tracer rayfarm grew from);
 *  ACCEL_SPHERES a bounding sphere per group of an object (a teapot patch)
 *                under the object's sphere (that tracer's two-level
 *                hierarchy of bounding spheres);
 *  ACCEL_BVH     binned SAH BVH over all bounded primitives, collapsed to
 *                an 8-wide tree with float box tests (SSE2 or plain C,
 *                the same bits; conservative),
 *                ordered traversal; planes are tested apart (bvh.h).
 *                With instances (an animated scene's moving objects), a
 *                BVH per instance and one over the static world, under
 *                a top level built per frame (see the end of this file).
 *  ACCEL_EMBREE  optional (built when libembree-dev is present): Intel
 *                Embree 3 for triangles, our kernels for the rest; float
 *                arithmetic, so close to but NOT bit-identical with the
 *                native schemes; refused by the farm (accel_embree.c).
 */
#ifndef RF_ACCEL_H
#define RF_ACCEL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "base/stats.h"
#include "base/xform.h"
#include "scene/geom.h"
#include "scene/scene.h"

typedef struct accel accel_t;

/* ACCEL_EMBREE: the optional Embree backend (float kernels, not
 * bit-identical to the others; an error when built without Embree). */
enum accel_kind { ACCEL_NONE, ACCEL_SPHERE, ACCEL_SPHERES, ACCEL_BVH, ACCEL_EMBREE };
#define ACCEL_NKINDS 5

/* Name <-> kind for --accel ("none", "sphere", "spheres", "bvh", "embree"). */
const char *accel_kind_name(enum accel_kind k);
int accel_kind_parse(const char *name, enum accel_kind *k);

typedef struct accel_info {
    enum accel_kind kind;
    double build_s;     /* build time, seconds */
    uint64_t nodes;     /* BVH nodes (or bounding spheres) */
    uint64_t leaves;    /* BVH leaves */
    int depth;          /* maximum depth */
    double sah_cost;    /* SAH cost of the tree (BVH only) */
    size_t bytes;       /* memory of the structure */
} accel_info_t;

/* Over a committed scene (s must outlive the structure). NULL with err set
 * on failure (OOM, or a scene that is not committed). */
accel_t *accel_build(const scene_t *s, enum accel_kind kind, char *err, size_t errlen);
void accel_destroy(accel_t **a);
const accel_info_t *accel_info(const accel_t *a);

/* Closest hit in (r->tmin, r->tmax); false when none. h->prim = PRIM_NONE
 * on a miss; h->inst is the instance hit, INST_NONE for the static world
 * (always, in a single-level structure). c may be NULL. s is the scene
 * the structure was built over, or a frame of it (anim_frame(): the same
 * geometry). */
bool accel_closest(const accel_t *a, const scene_t *s, const ray_t *r, hit_t *h, counters_t *c);

/* Any hit in (r->tmin, r->tmax), stopping at the first (shadow rays). */
bool accel_any(const accel_t *a, const scene_t *s, const ray_t *r, counters_t *c);

/* ---- the occluder cache's two queries (render/shade.c) ---------------------
 *
 * accel_any_occ(): accel_any(), and the primitive it stopped at in
 * occ->prim, the instance in occ->inst (INST_NONE for the static world);
 * occ->prim = PRIM_NONE on a miss, and always under ACCEL_EMBREE (its
 * occlusion query does not name triangles).
 *
 * accel_prim_hit(): the one primitive prim (a primitive of s that a query
 * of this structure reported), reached through instance inst (or
 * INST_NONE), against r with the kernel and the (object-space) ray the
 * traversal uses for it: true on a hit in (r->tmin, r->tmax), with *h
 * what accel_closest() reports when that primitive is the nearest (t,
 * prim, barycentrics, inst). So a true answer is a hit the traversal
 * finds too: accel_any() of r is true. Always false for PRIM_NONE, a ray
 * accel_closest() refuses, and ACCEL_EMBREE (float kernels: the double
 * kernel's answer is not Embree's). */
bool accel_any_occ(const accel_t *a, const scene_t *s, const ray_t *r, hit_t *occ,
                   counters_t *c);
bool accel_prim_hit(const accel_t *a, const scene_t *s, const ray_t *r, uint32_t prim,
                    uint32_t inst, hit_t *h, counters_t *c);

/* ---- the transmitters' own structure (render/shade.c) ----------------------
 *
 * accel_opaque_to(): true when r hits no primitive whose material
 * transmits (kt > 0) at a distance in (r->tmin, t], for a t in (r->tmin,
 * r->tmax): then, when some primitive is hit at t, the nearest hit of r is
 * opaque (it is at t or nearer). Answered by an any-hit query on a BVH
 * over those primitives only (and a test of the transmitting planes), on
 * r with tmax just above t, with the kernels of the main structure: the
 * answer of testing each of them. That BVH is built by accel_build()
 * under ACCEL_BVH in a scene with refraction; elsewhere (the other kinds,
 * instances) always false. A frame of the scene (anim_frame()) must keep
 * which materials transmit (animations change colours only). */
bool accel_opaque_to(const accel_t *a, const scene_t *s, const ray_t *r, double t,
                     counters_t *c);
/* Whether a has that BVH (accel_opaque_to() can answer true). */
bool accel_transmitters(const accel_t *a);

/* Instance hits, for the two calls below (accel/instance.h). */
void accel_surface_inst(const accel_t *a, const scene_t *s, const ray_t *r, const hit_t *h,
                        surface_t *sf, bool want_uv);
void accel_tri_vertex_inst(const accel_t *a, const scene_t *s, const hit_t *h, int k, vec3 *p,
                           vec3 *n);

/* The world-space surface of hit h of ray r (what accel_closest() gave):
 * geom_surface_ex() for the static world, the instance's object-space
 * surface carried to world space for an instance hit (accel/instance.h:
 * point, normals, and an error bound for ray_offset() that covers the
 * transform's rounding both ways). Inline: a still scene's hits (always
 * INST_NONE) pay one comparison. */
static inline void accel_surface(const accel_t *a, const scene_t *s, const ray_t *r,
                                 const hit_t *h, surface_t *sf, bool want_uv)
{
    if (h->inst == INST_NONE)
        geom_surface_ex(s, r, h, sf, want_uv);
    else
        accel_surface_inst(a, s, r, h, sf, want_uv);
}

/* World-space position and normal of vertex k (0..2) of the triangle of
 * hit h: s->pos and s->nrm as stored for the static world; through the
 * instance's transform (the normal unit) for an instance hit. */
static inline void accel_tri_vertex(const accel_t *a, const scene_t *s, const hit_t *h, int k,
                                    vec3 *p, vec3 *n)
{
    if (h->inst == INST_NONE) {
        uint32_t v = s->tris[PRIM_INDEX(h->prim)].v[k];
        *p = s->pos[v];
        *n = s->nrm[v];
    } else {
        accel_tri_vertex_inst(a, s, h, k, p, n);
    }
}

/* ---- instances: a structure shared by the frames, a top level per frame --
 *
 * For a scene whose instances (s->insts) an animation moves. Only
 * ACCEL_BVH carries instances: any other kind is refused with "animated
 * instances need --accel bvh".
 *
 * accel_build_shared(): once per job, one BVH per instance over its
 * object-space primitives and one over the static world; the structure
 * it returns traces the scene as stored (every instance at the identity).
 * accel_build_frame(): per frame, only the top level over the instances'
 * world bounds at transforms xf[0 .. s->ninsts) (object to world); it
 * borrows the shared structure, which must outlive it. accel_info() of a
 * frame gives the top level's build time in build_s; accel_destroy()
 * frees what each one owns. NULL with err on failure (OOM, a bad instance
 * range, another kind). */
accel_t *accel_build_shared(const scene_t *s, enum accel_kind kind, char *err, size_t errlen);
accel_t *accel_build_frame(const accel_t *shared, const xform_t *xf, char *err, size_t errlen);

#endif
