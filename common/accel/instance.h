/*
 * instance.h - instancing: the two-level structure of an animated scene
 * (the engine of accel_build_shared() and accel_build_frame(); callers
 * use accel.h).
 *
 * Per job (inst_set_build(), once): one BVH per instance of s->insts over
 * its primitives, in the object space they are stored in, and one BVH
 * over the static world (every sphere, cone and triangle of no instance;
 * planes are tested apart by accel.c as in the single-level structure).
 *
 * Per frame (inst_top_build(), cheap): for each instance the
 * object-to-world transform M, its inverse, the normal matrix and the
 * bounds that the error analysis needs, and a top level: a small binary
 * BVH over the instances' world boxes (the 8 corners of the object box
 * through M, padded by their rounding), split at the median of the
 * centroids on the widest axis (ties by instance index), so it depends
 * only on the boxes. An instance whose M is singular or not finite (a
 * scale of 0) is left out of the frame: it is not seen.
 *
 * Queries: a ray that enters an instance's world box is taken into
 * object space, o' = M^-1 o and d' = M^-1 d (the linear part), d' NOT
 * renormalised, so that a point at parameter t is the same point in both
 * spaces and t needs no conversion; the instance's BVH is traversed with
 * it. The closest hit over the world and every instance is the least in
 * the order (t, prim id, instance index): two hits at the same t go to
 * the lower primitive id, and only the same primitive reached through two
 * instances falls to the lower instance index; so the result does not
 * depend on the order in which instances or tree nodes are visited, nor
 * on the order of s->insts when instances share no primitive.
 *
 * Surfaces: inst_surface() recomputes the object-space ray, takes the
 * object-space surface from geom_surface_ex() and maps it to world space:
 * p' = M p, normals through the inverse transpose (outward stays outward,
 * also under a mirroring M), and an error bound perr' that covers the
 * object-space bound carried through M, the rounding of M p, and the
 * rounding of taking a ray origin near p' back into object space (the
 * residual of M^-1 M - I and the rounding of M^-1 o), so that a ray
 * spawned by ray_offset() from p' starts, in object space, on the side of
 * the surface it leaves to, and the kernels' guarantee (geom.h) holds
 * there too. docs/geometry.md derives the bound.
 *
 * Everything is read-only after its build; any number of threads may
 * query at once.
 */
#ifndef RF_INSTANCE_H
#define RF_INSTANCE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "accel/accel.h"
#include "accel/bvh.h"
#include "base/stats.h"
#include "base/xform.h"
#include "scene/geom.h"
#include "scene/scene.h"

typedef struct inst_set inst_set_t; /* per job: the instances' and the world's BVHs */
typedef struct inst_top inst_top_t; /* per frame: transforms and the top level */

/* Over committed scene s (which must outlive the set). Validates the
 * instance ranges (within the primitive arrays). NULL with err on OOM or
 * a bad range. */
inst_set_t *inst_set_build(const scene_t *s, char *err, size_t errlen);
void inst_set_destroy(inst_set_t **set);

/* The static world's BVH (empty when every primitive is in an instance). */
const bvh_t *inst_set_world(const inst_set_t *set);
/* Adds the BVHs' nodes, leaves, depth, SAH cost and bytes to *info. */
void inst_set_info(const inst_set_t *set, accel_info_t *info);

/* The top level for transforms xf[0 .. s->ninsts) (object to world);
 * the set must outlive it. NULL with err on OOM. */
inst_top_t *inst_top_build(const inst_set_t *set, const xform_t *xf, char *err, size_t errlen);
void inst_top_destroy(inst_top_t **top);
/* Adds the top level's nodes, leaves and bytes to *info. */
void inst_top_info(const inst_top_t *top, accel_info_t *info);

/* Updates *h (initialised by the caller, h->inst = INST_NONE for a world
 * hit) with every instance hit before it in the order above; sets
 * h->inst on the instance hits it takes. */
void inst_closest(const inst_top_t *top, const scene_t *s, const ray_t *r, hit_t *h,
                  counters_t *c);
/* True at the first instance primitive hit in (r->tmin, r->tmax). */
bool inst_any(const inst_top_t *top, const scene_t *s, const ray_t *r, counters_t *c);
/* inst_any() naming the primitive and instance it stopped at (PRIM_NONE,
 * INST_NONE on a miss). */
bool inst_any_occ(const inst_top_t *top, const scene_t *s, const ray_t *r, uint32_t *prim,
                  uint32_t *inst, counters_t *c);
/* Primitive prim of instance i against world ray r, in the instance's
 * object space with the kernel its traversal runs: true with *h the hit
 * inst_closest() would take for it (h->inst = i); false on a miss or an
 * instance index out of range. */
bool inst_prim_hit(const inst_top_t *top, const scene_t *s, const ray_t *r, uint32_t i,
                   uint32_t prim, hit_t *h, counters_t *c);

/* World-space surface of instance hit h (h->inst != INST_NONE) of world
 * ray r. */
void inst_surface(const inst_top_t *top, const scene_t *s, const ray_t *r, const hit_t *h,
                  surface_t *sf, bool want_uv);

/* World-space position and unit normal of vertex k (0..2) of the
 * triangle of instance hit h (the normal of a vertex that has one). */
void inst_tri_vertex(const inst_top_t *top, const scene_t *s, const hit_t *h, int k, vec3 *p,
                     vec3 *n);

#endif
