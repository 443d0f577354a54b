/*
 * bvh.h - binned SAH bounding volume hierarchy (the engine of ACCEL_BVH).
 *
 * Internal to accel.c and instance.c: callers use accel.h. The tree holds
 * every sphere, cone and triangle of a scene, or a subset of them
 * (bvh_build_ids(): an instance's, the static world's); planes are
 * unbounded and tested apart by accel.c. It is built once and read-only afterwards; any number of
 * threads may traverse it at the same time.
 *
 * Build: primitive boxes are padded by 2^-32 of their magnitude and rounded
 * outward to float; nodes are split by binned SAH (16 bins, three axes;
 * in the choice between a leaf and a split a sphere or cone test costs
 * two triangle tests).
 * Every choice is a function of the set of primitives in a node (bin
 * contents are unions and counts, ties go to the lower axis and bin), and
 * leaf primitives are sorted by id, so the tree does not depend on the
 * order the primitives were added. Below depth 32 a node that SAH cannot
 * split is cut at its median (centroid, then id), which bounds the depth
 * by BVH_MAX_DEPTH. Spatial splits (Stich et al. 2009) in trees of which
 * a sixteenth or more of the primitives are slivers (triangles filling
 * little of their box, as ear-clipped concave polygons make) or cones
 * (a tilted tube fills little of its box; a cone's part in a slab is
 * bounded by the discs at the ends of the heights it spans): a node
 * whose best object split leaves children overlapping by more than 1e-3
 * of the root's area may be cut by a plane instead, the primitives
 * straddling it going to both sides with the boxes of their parts, up to
 * n more references in all; a primitive may then sit in several leaves
 * (never twice in one), which changes no hit: each is the same test, and
 * ties go to the same (t, id) tie-break. Subtrees of 16384 primitives or
 * more near the root (2048 in trees with spatial splits) build their two
 * halves in parallel threads; each node's slots are reserved by the size
 * of its range (its share of the references' capacity), so the tree does
 * not depend on that either. Large arrays are offered to the kernel for
 * transparent huge pages (madvise), which saves most of the page faults
 * of a big build.
 *
 * Layout: the binary SAH tree is collapsed into an 8-wide tree (each
 * node takes the children of its binary node and opens the largest
 * interior one until it has eight): 256-byte nodes holding the eight child
 * boxes as float lanes (SoA) and the children's indices, 64-byte aligned,
 * depth first. accel_info() reports the binary tree (nodes, leaves,
 * depth, SAH cost) and the memory of the 8-wide one. Leaves refer to a
 * range of slots; each slot holds a primitive id and what its kernel
 * reads: for triangles a copy of the three vertex positions, for spheres
 * the centre and radius, for cones geom_cone_axis()'s terms (the same
 * doubles as the scene's or computed by the same expressions, so the
 * kernels' results are bit for bit those of geom_prim_update()). After
 * the build, leaves of triangles only, and of two or more spheres only,
 * are copied into SoA pairs that the SIMD kernels read (geom_tri4.h).
 *
 * Traversal (bvh_walk.h, compiled for SSE2 and for AVX2: bvh_isa()): the
 * eight boxes of a node are tested in float, four lanes per operation
 * (f4.h: SSE2 on x86-64, the same IEEE operations in plain C elsewhere or
 * with RF_SIMD_NONE) or eight (AVX2): the same bits either way,
 * conservatively (directed rounding of the origin, a relative margin of
 * 2^-20 and an absolute FLT_MIN; the proof is in bvh.c); rays
 * the float test cannot bound (tmin < 0, |o| > 2^64, a direction
 * component below 2^-64 in magnitude) take the double slab test on the
 * same boxes. Closest hit visits the nearest hit child next and stacks the
 * others farthest first with their entry distances; a stacked entry is
 * skipped only when its entry distance is beyond the current best t by
 * more than the margin, so ties reach the shared tie-break. Any hit
 * visits in lane order and stops at the first hit. Zero and -0 direction
 * components give IEEE infinities; the NaN of 0 * inf (a ray lying in a
 * box face) is ignored by the min/max ordering, which keeps such boxes.
 * Box tests are counted 8 per node visited.
 */
#ifndef RF_BVH_H
#define RF_BVH_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "accel/accel.h"
#include "base/stats.h"
#include "scene/geom.h"
#include "scene/scene.h"

#define BVH_MAX_DEPTH 64

typedef struct bvh bvh_t;

/* NULL with err set on OOM. A scene without bounded primitives gives an
 * empty tree (no nodes). */
bvh_t *bvh_build(const scene_t *s, char *err, size_t errlen);

/* bvh_build() with the threads of the build on (the default) or off: the
 * tree is the same either way, bit for bit (for tests). */
bvh_t *bvh_build_ex(const scene_t *s, bool parallel, char *err, size_t errlen);
/* bvh_build_ex() with spatial splits allowed (as bvh_build() does) or
 * not (object splits only): the same hits either way (for tests). */
bvh_t *bvh_build_opts(const scene_t *s, bool parallel, bool spatial, char *err, size_t errlen);
void bvh_destroy(bvh_t **b);

/* The references of the leaves, in tree order: how many (a primitive cut
 * by spatial splits has one in each leaf it reaches) and the primitive id
 * of reference i (PRIM_NONE past the end). For tests. */
uint32_t bvh_nrefs(const bvh_t *b);
uint32_t bvh_ref_id(const bvh_t *b, uint32_t i);

/* The tree over primitives ids[0..n) of s only (spheres, cones and
 * triangles; no planes, no id twice): an instance's primitives, or the
 * static world's (accel/instance.h). The same tree as bvh_build() gives
 * for a scene holding just those primitives under the same ids. */
bvh_t *bvh_build_ids(const scene_t *s, const uint32_t *ids, uint32_t n, bool parallel, char *err,
                     size_t errlen);

/* bvh_build_ids() with spatial splits allowed or not (object splits
 * only: the same hits, a quicker build). */
bvh_t *bvh_build_ids_opts(const scene_t *s, const uint32_t *ids, uint32_t n, bool parallel,
                          bool spatial, char *err, size_t errlen);

/* The box of the root (lo x, y, z, hi x, y, z: every primitive's box,
 * padded and rounded outward to float); false for an empty tree. */
bool bvh_bounds(const bvh_t *b, float box[6]);

/* Adds nodes, leaves, depth, sah_cost and bytes to *info. */
void bvh_info(const bvh_t *b, accel_info_t *info);

/* Updates *h (initialised by the caller: t = r->tmax or a nearer hit)
 * with every primitive of the tree nearer than h->t, through the shared
 * tie-break. */
void bvh_closest(const bvh_t *b, const scene_t *s, const ray_t *r, hit_t *h, counters_t *c);

/* True at the first primitive hit in (r->tmin, r->tmax). */
bool bvh_any(const bvh_t *b, const scene_t *s, const ray_t *r, counters_t *c);
/* bvh_any() that also names the primitive it stopped at in *prim
 * (PRIM_NONE on a miss): the occluder of a shadow ray, for the occluder
 * cache of render/shade.c. */
bool bvh_any_prim(const bvh_t *b, const scene_t *s, const ray_t *r, uint32_t *prim,
                  counters_t *c);

/* The traversal code of a BVH: the SSE2 baseline of x86-64 (and plain C
 * elsewhere), or a copy compiled for AVX2, taken on a CPU that has it.
 * Both give the same hits and counters bit for bit (bvh_walk.h). */
typedef enum bvh_isa_kind { BVH_ISA_SSE2 = 0, BVH_ISA_AVX2 = 1 } bvh_isa_kind_t;
/* What a build picks: AVX2 where the CPU (and its OS) has it, unless the
 * environment has RAYFARM_SIMD=sse2, which forces the baseline (for tests
 * and comparisons; read at each build). */
bvh_isa_kind_t bvh_isa(void);
/* What b traverses with. */
bvh_isa_kind_t bvh_isa_of(const bvh_t *b);

/* The double slab test (the traversal's fallback) on one box (lo x, y, z, hi x, y, z):
 * true when the ray's interval (r->tmin, tfar] meets the box, with *tn the
 * entry distance. Exposed for tests. */
bool bvh_box_hit(const float box[6], const ray_t *r, double tfar, double *tn);

/* ---- the optional Embree backend (common/accel_embree.c) ------------------
 *
 * ACCEL_EMBREE: triangles in Embree 3 (float kernels), spheres and cones in
 * an Embree user geometry that runs the double kernels above. Not
 * bit-identical to the native schemes (float t and barycentrics; rays
 * start 2^-17 max|o| past tmin). Without RF_HAVE_EMBREE embree_build()
 * fails with a message naming the missing package. Internal to accel.c
 * and cli/bench_rays.c. */
typedef struct embree_accel embree_accel_t;

bool embree_available(void);
embree_accel_t *embree_build(const scene_t *s, char *err, size_t errlen);
void embree_destroy(embree_accel_t **e);
/* Bytes Embree allocated for the scene (its memory monitor). */
size_t embree_bytes(const embree_accel_t *e);
/* Updates *h (planes already tested by the caller) with the nearest hit. */
void embree_closest(const embree_accel_t *e, const scene_t *s, const ray_t *r, hit_t *h,
                    counters_t *c);
bool embree_any(const embree_accel_t *e, const scene_t *s, const ray_t *r, counters_t *c);
/* For rayfarm bench rays: seconds to trace rays[0..n) with bare
 * rtcIntersect1 calls (converted beforehand; no planes, no hit records);
 * hits counted in *hits. -1 on OOM; 0 without Embree. */
double embree_trace_raw(const embree_accel_t *e, const scene_t *s, const ray_t *rays, size_t n,
                        uint64_t *hits);

#endif
