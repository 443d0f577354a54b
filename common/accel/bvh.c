/* bvh.c - binned SAH BVH: build and traversal. See bvh.h. */
#define _DEFAULT_SOURCE /* madvise(MADV_HUGEPAGE) */
#include "accel/bvh.h"
#include "accel/f4.h" /* four float lanes: SSE2, or plain C (RF_SIMD_NONE) */
#include "scene/geom_tri4.h" /* geom_tri() on 2 or 4 triangles (x86-64) */

/* An AVX2 copy of the traversal (bvh_walk.h) where GCC can compile one
 * for x86-64 with SSE2 lanes; chosen at run time. */
#if defined(RF_F4_SSE2) && defined(__GNUC__) && defined(__x86_64__)
#define RF_BVH_AVX2 1
#include <immintrin.h>
#else
#define RF_BVH_AVX2 0
#endif

#include <float.h>
#include <pthread.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

#define BVH_BINS 16
#define BVH_LEAF_MAX 4
/* Children per traversal node: 8 (measured against 4 with the same SSE
 * code: 4-10% faster renders, docs/geometry.md); -DBVH_W=4 builds the
 * 4-wide tree for comparison. */
#ifndef BVH_W
#define BVH_W 8
#endif
#define BVH_SAH_DEPTH 32      /* below this depth, unsplittable nodes are cut at the median */
#define BVH_PAD 0x1p-32       /* relative padding of primitive boxes */
#define BVH_GROW (1 + 0x1p-40) /* relative margin of the slab test */
#define BVH_COST_TRAV 1.0
#define BVH_COST_PRIM 1.0
/* The cost of a sphere or cone test relative to a triangle's, in the
 * choice between a leaf and a split: their kernels (a square root, a
 * division) cost several box tests, and in scenes of them (the SPD rings,
 * balls) single-primitive leaves test fewer of them for a few more boxes.
 * Triangles keep cost 1, so trees of triangles are as they were. */
#define BVH_COST_QUADRIC 2.0

static inline double prim_cost(uint32_t id)
{
    return PRIM_KIND(id) == PRIM_TRI ? 1.0 : BVH_COST_QUADRIC;
}

typedef struct bvh_node {
    float b[6];     /* box: lo x, y, z, hi x, y, z (rounded outward) */
    uint32_t index; /* interior: first of the two children; leaf: first slot */
    uint32_t count; /* leaf: number of slots; 0 for interior nodes */
} bvh_node_t;

/* One primitive of a leaf. */
typedef struct bvh_slot {
    vec3 p[3];   /* triangles: copy of the vertex positions; spheres: p[0] centre, p[1].x radius;
                    cones: geom_cone_axis()'s terms, p[0] base, p[1] w, p[2] (rb, h, k) */
    uint32_t id; /* primitive id */
    uint32_t pad;
} bvh_slot_t;

/* The triangles of a leaf of triangles only, two by two in the SIMD order
 * of geom_tri2() / geom_tri4() (geom_tri4.h), in slot order: slots 2j and
 * 2j + 1 of the leaf in pair j, lane 1 of the last pair a copy of lane 0
 * when the count is odd. The leaf's lane in its wide node then has
 * BVH_LEAF_PAIRS in count (with the number of triangles) and the index of
 * its first pair as child; the traversal reads only the pairs. Made by
 * pairs_build() after the tree (GEOM_HAVE_TRI4 only; leaves with other
 * primitives keep their slots). */
typedef struct bvh_pair {
#if GEOM_HAVE_TRI4
    geom_tri_pair_t q;
#endif
    uint32_t id[2]; /* primitive ids of the lanes */
} bvh_pair_t;
#define BVH_LEAF_PAIRS 0x80000000u

/* The spheres of a leaf of two or more spheres only, the same way: two
 * by two in the SIMD order of geom_sph2() / geom_sph4() (geom_tri4.h),
 * in slot order, lane 1 of the last pair a copy of lane 0 when the count
 * is odd; the leaf's lane has BVH_LEAF_SPHS in count and the index of
 * its first sphere pair as child. */
typedef struct bvh_sph_pair {
#if GEOM_HAVE_TRI4
    geom_sph_pair_t q;
#endif
    uint32_t id[2]; /* primitive ids of the lanes */
} bvh_sph_pair_t;
#define BVH_LEAF_SPHS 0x40000000u
#define BVH_LEAF_COUNT(count) ((count) & ~(BVH_LEAF_PAIRS | BVH_LEAF_SPHS))

/* A node of the BVH_W-wide tree that traversal uses: the boxes of its (up
 * to) BVH_W children as float lanes, b[axis][child] lower bounds and
 * b[3 + axis][child] upper bounds, so that one f4 operation (f4.h: SSE2,
 * or plain C) tests a plane of four of them. 256 bytes (8-wide): four cache lines. An empty
 * lane has the box (+inf, -inf), which no ray enters. */
typedef struct bvhw_node {
    float b[6][BVH_W];      /* lo x, y, z, hi x, y, z; one lane per child */
    uint32_t child[BVH_W];  /* interior child: node index; leaf child: first slot */
    uint32_t count[BVH_W];  /* leaf child: number of slots; 0 for an interior child */
} bvhw_node_t;

struct bvh {
    bvhw_node_t *nw;   /* 64-byte aligned, depth first (a node precedes its subtree) */
    uint32_t nnw;      /* BVH_W-wide nodes */
    uint32_t nreal;    /* nodes of the binary SAH tree (reported by bvh_info) */
    uint32_t nleaves;
    bvh_slot_t *slots; /* in tree order */
    uint32_t nslots;
    bvh_pair_t *pairs; /* the triangles of the slots in pairs (GEOM_HAVE_TRI4; else none) */
    uint32_t npairs;
    bvh_sph_pair_t *sphs; /* the spheres of the slots in pairs (GEOM_HAVE_TRI4; else none) */
    uint32_t nsphs;
    int depth;         /* depth of the binary tree */
    double sah_cost;   /* SAH cost of the binary tree */
    float root[6];     /* box of the root */
    bvh_isa_kind_t isa; /* the traversal code: bvh_isa() at the build */
};

/* ---- build -------------------------------------------------------------- */

typedef struct bref {
    float lo[4], hi[4]; /* padded box; lane 3 is 0 (4 lanes for f4 min / max) */
    float c[4];         /* centroid; lane 3 is 0 */
    uint32_t id;
} bref_t;

typedef struct builder {
    const scene_t *s;
    bref_t *refs;      /* each subtree sorts its own range (and fills its capacity) */
    bvh_node_t *nodes; /* each subtree writes its own reserved slots */
    bool parallel;     /* large subtrees may build their halves in threads */
    bool spatial;      /* spatial splits allowed (the refs have room beyond n) */
    /* Spatial splits are searched at a node whose best object split
     * leaves children overlapping by more than this half area (Stich's
     * alpha times the root's); INFINITY turns them off. */
    double min_overlap;
} builder_t;

/* What a subtree's build reports: summed (and max-ed) by its parent, so
 * the totals do not depend on which thread built what. */
typedef struct bstat {
    uint32_t nodes, leaves; /* binary nodes (the subtree's root included), leaves */
    int depth;
} bstat_t;

/* Subtrees of at least this many primitives, down to depth BVH_PAR_DEPTH,
 * build their right half in a thread of their own (up to 2^BVH_PAR_DEPTH
 * threads). Every node's slots are reserved by the size of its range, so
 * the tree is the same bit for bit whatever runs in parallel. */
#define BVH_PAR_MIN 16384
/* ... and from this many in trees with spatial splits, whose nodes cost
 * several times as much to build. */
#define BVH_PAR_MIN_SPATIAL 2048
#define BVH_PAR_DEPTH 2

/* The float next to f towards +inf (up) or -inf; f finite. Bit steps
 * instead of nextafterf(): the traversal rounds a few values per ray. */
static inline float float_step(float f, bool up)
{
    if (f == 0)
        return up ? FLT_TRUE_MIN : -FLT_TRUE_MIN;
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    u = (f > 0) == up ? u + 1 : u - 1;
    memcpy(&f, &u, sizeof f);
    return f;
}

/* Nearest float <= x (>= x for round_up); beyond the float range the
 * largest float or an infinity, without relying on overflowing casts. */
static inline float round_down(double x)
{
    if (x > FLT_MAX)
        return FLT_MAX;
    if (x < -FLT_MAX)
        return -INFINITY;
    float f = (float)x;
    if ((double)f > x)
        f = float_step(f, false);
    return f;
}

static inline float round_up(double x)
{
    if (x > FLT_MAX)
        return INFINITY;
    if (x < -FLT_MAX)
        return -FLT_MAX;
    float f = (float)x;
    if ((double)f < x)
        f = float_step(f, true);
    return f;
}

/* The reference of primitive id with box lo..hi: padded by 2^-32 of its
 * magnitude, rounded outward to float. */
static void ref_from_box(vec3 lo, vec3 hi, uint32_t id, bref_t *r)
{
    double pad = BVH_PAD * fmax(v3_maxabs(lo), v3_maxabs(hi)) + 0x1p-1000;
    double l[3] = {lo.x - pad, lo.y - pad, lo.z - pad};
    double h[3] = {hi.x + pad, hi.y + pad, hi.z + pad};
    for (int k = 0; k < 3; k++) {
        r->lo[k] = round_down(l[k]);
        r->hi[k] = round_up(h[k]);
        float c = 0.5f * r->lo[k] + 0.5f * r->hi[k];
        r->c[k] = isfinite(c) ? c : 0.0f;
    }
    r->lo[3] = r->hi[3] = r->c[3] = 0;
    r->id = id;
}

static void make_ref(const scene_t *s, uint32_t id, bref_t *r)
{
    vec3 lo, hi;
    geom_bounds(s, id, &lo, &hi);
    ref_from_box(lo, hi, id, r);
}

/* Half the surface area of a box (the SAH only needs ratios). */
static inline double half_area(const float *lo, const float *hi)
{
    double dx = (double)hi[0] - lo[0], dy = (double)hi[1] - lo[1], dz = (double)hi[2] - lo[2];
    if (!(dx >= 0 && dy >= 0 && dz >= 0))
        return 0;
    double a = dx * dy + dy * dz + dz * dx;
    return isfinite(a) ? a : 1e300;
}

/* A sliver: a triangle whose box has more than BVH_SLIVER times its area
 * (half the box's surface; a triangle in an axis plane fills half of
 * it, a well-shaped tilted one a sixth or so; a long thin diagonal one,
 * as ear clipping makes of concave polygons, far less). Spatial splits
 * (below) are searched only in trees of which at least
 * 1 / BVH_SLIVER_SHARE of the primitives are slivers or cones (counted
 * as slivers: a tube fills little of its box unless it lies along an
 * axis): elsewhere they gain little and the build costs several times as
 * much. Spheres fill half their box whatever they do, and their parts'
 * boxes measured no gain (the SPD shells, balls). */
#define BVH_SLIVER 16.0
#define BVH_SLIVER_SHARE 16

/* make_ref() of triangle i (its box as geom_bounds() makes it, from the
 * vertices loaded once); true when it is a sliver. */
static bool make_ref_tri(const scene_t *s, uint32_t i, bref_t *r)
{
    const tri_t *t = &s->tris[i];
    vec3 p0 = s->pos[t->v[0]], p1 = s->pos[t->v[1]], p2 = s->pos[t->v[2]];
    ref_from_box(v3_min(p0, v3_min(p1, p2)), v3_max(p0, v3_max(p1, p2)), PRIM_ID(PRIM_TRI, i), r);
    vec3 n = v3_cross(v3_sub(p1, p0), v3_sub(p2, p0)); /* twice the area in length: squared */
    double h = half_area(r->lo, r->hi);
    return h * h > BVH_SLIVER * BVH_SLIVER * 0.25 * v3_dot(n, n);
}

typedef struct bin {
    float lo[4], hi[4];
    uint32_t n;
} bin_t;

/* Boxes in the build are 4 floats (lane 3 unused) so that growing one is
 * two f4 operations; f4_min / f4_max compute exactly "b < a ? b : a". */
static inline void box_empty(float *lo, float *hi)
{
    for (int k = 0; k < 4; k++) {
        lo[k] = INFINITY;
        hi[k] = -INFINITY;
    }
}

static inline void box_grow(float *lo, float *hi, const float *blo, const float *bhi)
{
    f4_store(lo, f4_min(f4_load(blo), f4_load(lo)));
    f4_store(hi, f4_max(f4_load(bhi), f4_load(hi)));
}

/* Bin of centroid coordinate c in [cmin, cmin + extent], in float:
 * (c - cmin) * scale clamped to [0, BVH_BINS - 1] (NaN to 0), then
 * truncated. bin_of3() computes the same for three axes with f4 (the
 * same IEEE float operations, so the same bins); the partition uses
 * bin_of(). */
static inline int bin_of(float c, float cmin, float scale)
{
    float k = (c - cmin) * scale;
    k = k > 0.0f ? k : 0.0f;
    k = k < (float)(BVH_BINS - 1) ? k : (float)(BVH_BINS - 1);
    return (int)k;
}

static inline void bin_of3(const bref_t *r, f4_t cmin, f4_t scale, int *k)
{
    f4_t x = f4_mul(f4_sub(f4_load(r->c), cmin), scale);
    x = f4_max(x, f4_set1(0.0f));
    x = f4_min(x, f4_set1((float)(BVH_BINS - 1)));
    float f[4];
    f4_store(f, x);
    k[0] = (int)f[0];
    k[1] = (int)f[1];
    k[2] = (int)f[2];
}

typedef struct median_key {
    float c;     /* centroid on the cut axis */
    uint32_t id; /* primitive id: second key */
    uint32_t at; /* position in the range */
} median_key_t;

static int cmp_key(const void *a, const void *b)
{
    const median_key_t *x = a, *y = b;
    if (x->c != y->c)
        return x->c < y->c ? -1 : 1;
    return x->id < y->id ? -1 : x->id > y->id;
}

static int cmp_ref_id(const void *a, const void *b)
{
    uint32_t x = ((const bref_t *)a)->id, y = ((const bref_t *)b)->id;
    return x < y ? -1 : x > y;
}

/* Sorts refs by (centroid on axis, id): a total order of the set. */
static void median_sort(bref_t *refs, uint32_t n, int axis)
{
    median_key_t *keys = malloc((size_t)n * sizeof *keys);
    bref_t *tmp = malloc((size_t)n * sizeof *tmp);
    if (!keys || !tmp) {
        /* Out of memory in a fallback path: order by id alone, which is
         * still a total order of the set. */
        free(keys);
        free(tmp);
        qsort(refs, n, sizeof *refs, cmp_ref_id);
        return;
    }
    for (uint32_t i = 0; i < n; i++) {
        keys[i].c = refs[i].c[axis];
        keys[i].id = refs[i].id;
        keys[i].at = i;
        tmp[i] = refs[i];
    }
    qsort(keys, n, sizeof *keys, cmp_key);
    for (uint32_t i = 0; i < n; i++)
        refs[i] = tmp[keys[i].at];
    free(keys);
    free(tmp);
}

static void sort_leaf(bref_t *refs, uint32_t n)
{
    if (n > 16) {
        qsort(refs, n, sizeof *refs, cmp_ref_id);
        return;
    }
    for (uint32_t i = 1; i < n; i++) {
        bref_t x = refs[i];
        uint32_t j = i;
        while (j > 0 && refs[j - 1].id > x.id) {
            refs[j] = refs[j - 1];
            j--;
        }
        refs[j] = x;
    }
}

/* ---- spatial splits ------------------------------------------------------
 *
 * Stich, Friedrich and Dietrich 2009, "Spatial Splits in Bounding Volume
 * Hierarchies": besides the object split (each reference goes to one
 * side by its centroid), a node may be cut by a plane through space,
 * references straddling it going to both sides with the box of the part
 * of their primitive on that side. A reference is a primitive id with a
 * box (bref_t); a primitive may so have several references, in different
 * leaves (never two in one node: the two parts of a split go to
 * different children). The search runs only where the best object split
 * leaves its children overlapping by more than alpha of the root's area,
 * and a split is taken only where it fits the node's capacity (the refs
 * array has room for BVH_SPLIT_BUDGET more references than primitives,
 * shared among the children in proportion to their references). */
#define BVH_SBINS 16
#define BVH_SPLIT_ALPHA 1e-3
#define BVH_SPLIT_BUDGET(n) (n) /* extra references allowed for n primitives */

typedef struct sbin {
    float lo[4], hi[4];
    uint32_t enter, exit; /* references starting / ending in the bin */
} sbin_t;

/* Plane j (0..BVH_SBINS) of axis k across the node box lo..hi. */
static inline double split_plane(const float *lo, const float *hi, int k, int j)
{
    if (j >= BVH_SBINS)
        return hi[k];
    return (double)lo[k] + ((double)hi[k] - lo[k]) * j / BVH_SBINS;
}

/* The spatial bin of coordinate x: (x - lo) * scale, clamped, truncated. */
static inline int sbin_of(double x, double lo, double scale)
{
    double f = (x - lo) * scale;
    f = f > 0 ? f : 0;
    f = f < BVH_SBINS - 1 ? f : BVH_SBINS - 1;
    return (int)f;
}

static inline double dmin(double a, double b) { return b < a ? b : a; }
static inline double dmax(double a, double b) { return b > a ? b : a; }

/* Sets r to the box lo..hi (doubles) padded by pad and rounded outward,
 * intersected with the box of ref in (the part of a primitive lies in
 * both). False when the intersection is empty. */
static bool piece_box(const bref_t *in, const double lo[3], const double hi[3], double pad,
                      bref_t *r)
{
    for (int k = 0; k < 3; k++) {
        float l = round_down(lo[k] - pad), h = round_up(hi[k] + pad);
        r->lo[k] = l > in->lo[k] ? l : in->lo[k];
        r->hi[k] = h < in->hi[k] ? h : in->hi[k];
        if (!(r->lo[k] <= r->hi[k]))
            return false;
    }
    return true;
}

static void piece_finish(bref_t *r, uint32_t id)
{
    for (int k = 0; k < 3; k++) {
        float c = 0.5f * r->lo[k] + 0.5f * r->hi[k];
        r->c[k] = isfinite(c) ? c : 0.0f;
    }
    r->lo[3] = r->hi[3] = r->c[3] = 0;
    r->id = id;
}

/* The vertices of triangle id as v[vertex][axis]. */
static void tri_verts(const scene_t *s, uint32_t id, double v[3][3])
{
    const tri_t *t = &s->tris[PRIM_INDEX(id)];
    for (int i = 0; i < 3; i++) {
        vec3 q = s->pos[t->v[i]];
        v[i][0] = q.x;
        v[i][1] = q.y;
        v[i][2] = q.z;
    }
}

/* What cone_slab_box() needs of a cone, computed once per reference:
 * base, unit axis w, height H, radii, e_j = sqrt(1 - w_j^2) (the disc's
 * half extent per unit radius along axis j) and the padding of its
 * parts (as geom_bounds() pads the whole cone's box). */
typedef struct cone_ext {
    double base[3], w[3], e[3];
    double H, rb, ra, pad;
} cone_ext_t;

static void cone_ext(const cone_t *c, cone_ext_t *x)
{
    cone_axis_t ca;
    geom_cone_axis(c, &ca);
    x->base[0] = c->base.x;
    x->base[1] = c->base.y;
    x->base[2] = c->base.z;
    x->w[0] = ca.w.x;
    x->w[1] = ca.w.y;
    x->w[2] = ca.w.z;
    /* from the other two components: 1 - w_j^2 cancels when w_j is
     * near 1 */
    for (int j = 0; j < 3; j++) {
        double u = x->w[(j + 1) % 3], v = x->w[(j + 2) % 3];
        x->e[j] = sqrt(u * u + v * v);
    }
    x->H = ca.h;
    x->rb = c->rb;
    x->ra = c->ra;
    x->pad = 0x1p-40 * (fabs(x->base[0]) + fabs(x->base[1]) + fabs(x->base[2]) + x->H + x->rb + x->ra);
}

/* The box of the part of cone x with a <= x_k <= b (lo..hi; false when
 * the part is empty). The disc at height h (centre base + h w, radius
 * R(h) = rb + (ra - rb) h / H) spans base_k + h w_k +- R(h) e_k on axis
 * k: linear in h, so the heights whose disc meets the slab are an
 * interval [h0, h1], found from the values at both ends (no division by
 * a slope that may vanish). The part lies between the discs at h0 and
 * h1, in the hull of their boxes. Conservative: the slab is widened by
 * 2^-40 of the magnitudes, the interval by 2^-30 of H, and the box padded
 * by x->pad. */
static bool cone_slab_box(const cone_ext_t *x, int k, double a, double b, double lo[3],
                          double hi[3])
{
    const double *base = x->base, *w = x->w, *e = x->e, H = x->H;
    double m = 0x1p-40 * (fabs(base[k]) + H + fabs(a) + fabs(b) + x->rb + x->ra);
    /* the disc meets the slab where its lower edge minus b and a minus
     * its upper edge are both <= 0: their values at h = 0 and h = H */
    double top = base[k] + H * w[k];
    double fs[2][2] = {{base[k] - x->rb * e[k] - b - m, top - x->ra * e[k] - b - m},
                       {a - m - (base[k] + x->rb * e[k]), a - m - (top + x->ra * e[k])}};
    double t0 = 0, t1 = 1; /* the interval, as fractions of H */
    for (int i = 0; i < 2; i++) {
        double v0 = fs[i][0], v1 = fs[i][1];
        if (v0 > 0 && v1 > 0)
            return false;
        if (v0 > 0)
            t0 = dmax(t0, v0 / (v0 - v1));
        else if (v1 > 0)
            t1 = dmin(t1, v0 / (v0 - v1));
    }
    t0 = dmax(0, t0 - 0x1p-30);
    t1 = dmin(1, t1 + 0x1p-30);
    if (!(t0 <= t1))
        return false;
    double r0 = x->rb + (x->ra - x->rb) * t0, r1 = x->rb + (x->ra - x->rb) * t1;
    for (int j = 0; j < 3; j++) {
        double p0 = base[j] + t0 * H * w[j], p1 = base[j] + t1 * H * w[j];
        lo[j] = dmin(p0 - r0 * e[j], p1 - r1 * e[j]) - x->pad;
        hi[j] = dmax(p0 + r0 * e[j], p1 + r1 * e[j]) + x->pad;
    }
    lo[k] = dmax(lo[k], a);
    hi[k] = dmin(hi[k], b);
    return lo[k] <= hi[k];
}

/* The parts of reference in below (*l) and above (*r) the plane
 * x_k = p: a triangle is clipped by the plane (its vertices on each side
 * and the edges' crossings), a cone bounded in the two slabs the plane
 * cuts from in's (cone_slab_box()), a sphere keeps its box cut at the
 * plane; each box is then intersected with in's. *hl / *hr are
 * false for a side the part misses. */
static void split_ref(const scene_t *s, const bref_t *in, int k, double p, bref_t *l, bool *hl,
                      bref_t *r, bool *hr)
{
    uint32_t id = in->id;
    if (PRIM_KIND(id) == PRIM_TRI) {
        double v[3][3];
        tri_verts(s, id, v);
        /* the whole triangle's padding (make_ref()'s), not the part's:
         * the parts' boxes then cover all that the triangle's box covers
         * near the triangle, whatever the magnitudes of the parts */
        double m = 0;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                m = dmax(m, fabs(v[i][j]));
        double pad = BVH_PAD * m + 0x1p-1000;
        double llo[3], lhi[3], rlo[3], rhi[3];
        for (int a = 0; a < 3; a++) {
            llo[a] = rlo[a] = INFINITY;
            lhi[a] = rhi[a] = -INFINITY;
        }
        for (int i = 0; i < 3; i++) {
            const double *a = v[i], *b = v[(i + 1) % 3];
            if (a[k] <= p)
                for (int j = 0; j < 3; j++) {
                    llo[j] = dmin(llo[j], a[j]);
                    lhi[j] = dmax(lhi[j], a[j]);
                }
            if (a[k] >= p)
                for (int j = 0; j < 3; j++) {
                    rlo[j] = dmin(rlo[j], a[j]);
                    rhi[j] = dmax(rhi[j], a[j]);
                }
            if ((a[k] < p && b[k] > p) || (a[k] > p && b[k] < p)) {
                double f = (p - a[k]) / (b[k] - a[k]);
                for (int j = 0; j < 3; j++) {
                    double x = j == k ? p : a[j] + (b[j] - a[j]) * f;
                    llo[j] = dmin(llo[j], x);
                    lhi[j] = dmax(lhi[j], x);
                    rlo[j] = dmin(rlo[j], x);
                    rhi[j] = dmax(rhi[j], x);
                }
            }
        }
        *hl = llo[0] <= lhi[0] && piece_box(in, llo, lhi, pad, l);
        *hr = rlo[0] <= rhi[0] && piece_box(in, rlo, rhi, pad, r);
    } else if (PRIM_KIND(id) == PRIM_CONE) {
        cone_ext_t x;
        cone_ext(&s->cones[PRIM_INDEX(id)], &x);
        vec3 clo, chi;
        geom_bounds(s, id, &clo, &chi);
        double pad = BVH_PAD * fmax(v3_maxabs(clo), v3_maxabs(chi)) + 0x1p-1000, blo[3], bhi[3];
        *hl = cone_slab_box(&x, k, in->lo[k], p, blo, bhi) && piece_box(in, blo, bhi, pad, l);
        *hr = cone_slab_box(&x, k, p, in->hi[k], blo, bhi) && piece_box(in, blo, bhi, pad, r);
    } else {
        /* the box cut at p, rounded outward: still holds the part */
        *l = *in;
        *r = *in;
        float ph = round_up(p), pl = round_down(p);
        l->hi[k] = ph < l->hi[k] ? ph : l->hi[k];
        r->lo[k] = pl > r->lo[k] ? pl : r->lo[k];
        *hl = l->lo[k] <= l->hi[k];
        *hr = r->lo[k] <= r->hi[k];
    }
    if (*hl)
        piece_finish(l, id);
    if (*hr)
        piece_finish(r, id);
}

/* Grows the bins lb..hb of axis k (node box lo..hi) with the parts of
 * reference r in each: for a triangle the box of its vertices in the bin
 * and its edges' crossings of the bin's planes, for a cone
 * cone_slab_box() of the bin's slab, for a sphere its box; each cut to
 * the bin's slab and r's box. For the cost estimate
 * only (spatial_apply() cuts the references it keeps with split_ref()),
 * so nothing here is padded. */
static void chop_ref(const scene_t *s, const bref_t *r, int k, const float *lo, double scale,
                     const double *plane, int lb, int hb, sbin_t *bins)
{
    double plo[BVH_SBINS][3], phi[BVH_SBINS][3];
    if (PRIM_KIND(r->id) == PRIM_TRI) {
        for (int j = lb; j <= hb; j++)
            for (int a = 0; a < 3; a++) {
                plo[j][a] = INFINITY;
                phi[j][a] = -INFINITY;
            }
        double v[3][3];
        tri_verts(s, r->id, v);
        for (int i = 0; i < 3; i++) {
            int j = sbin_of(v[i][k], lo[k], scale);
            j = j < lb ? lb : j > hb ? hb : j;
            for (int a = 0; a < 3; a++) {
                plo[j][a] = dmin(plo[j][a], v[i][a]);
                phi[j][a] = dmax(phi[j][a], v[i][a]);
            }
            const double *p = v[i], *q = v[(i + 1) % 3];
            double e0 = dmin(p[k], q[k]), e1 = dmax(p[k], q[k]);
            if (!(e0 < e1))
                continue;
            double inv = 1 / (q[k] - p[k]);
            double d[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
            for (int m = lb + 1; m <= hb; m++) {
                double x = plane[m];
                if (!(e0 < x && x < e1))
                    continue;
                double f = (x - p[k]) * inv, y[3];
                for (int a = 0; a < 3; a++)
                    y[a] = p[a] + d[a] * f;
                y[k] = x;
                for (int a = 0; a < 3; a++) {
                    plo[m - 1][a] = dmin(plo[m - 1][a], y[a]);
                    phi[m - 1][a] = dmax(phi[m - 1][a], y[a]);
                    plo[m][a] = dmin(plo[m][a], y[a]);
                    phi[m][a] = dmax(phi[m][a], y[a]);
                }
            }
        }
    } else if (PRIM_KIND(r->id) == PRIM_CONE) {
        cone_ext_t x;
        cone_ext(&s->cones[PRIM_INDEX(r->id)], &x);
        for (int j = lb; j <= hb; j++)
            if (!cone_slab_box(&x, k, plane[j], plane[j + 1], plo[j], phi[j]))
                for (int a = 0; a < 3; a++) {
                    plo[j][a] = INFINITY;
                    phi[j][a] = -INFINITY;
                }
    } else {
        for (int j = lb; j <= hb; j++)
            for (int a = 0; a < 3; a++) {
                plo[j][a] = r->lo[a];
                phi[j][a] = r->hi[a];
            }
    }
    for (int j = lb; j <= hb; j++) {
        double l[3] = {plo[j][0], plo[j][1], plo[j][2]}, h[3] = {phi[j][0], phi[j][1], phi[j][2]};
        l[k] = dmax(l[k], plane[j]);
        h[k] = dmin(h[k], plane[j + 1]);
        for (int a = 0; a < 3; a++) {
            l[a] = dmax(l[a], r->lo[a]);
            h[a] = dmin(h[a], r->hi[a]);
        }
        if (!(l[0] <= h[0]) || !(l[1] <= h[1]) || !(l[2] <= h[2]))
            continue;
        /* straight to f4 lanes (no float array to reload) */
        f4_store(bins[j].lo, f4_min(f4_from3d(l[0], l[1], l[2]), f4_load(bins[j].lo)));
        f4_store(bins[j].hi, f4_max(f4_from3d(h[0], h[1], h[2]), f4_load(bins[j].hi)));
    }
}

typedef struct spatial {
    int axis, plane;       /* the cut: plane `plane` of `axis` (1..BVH_SBINS-1) */
    double cost;           /* area * count of both sides, as the object split's */
    uint32_t nl, nr;       /* references on each side (upper bounds: parts may vanish) */
} spatial_t;

/* The best spatial split of refs [begin, end) in the node box lo..hi
 * whose references fit in cap; false if none. Every choice is a function
 * of the set of references (bins are unions and counts; ties go to the
 * lower axis and plane). */
static bool spatial_search(const builder_t *b, uint32_t begin, uint32_t end, uint32_t cap,
                           const float *lo, const float *hi, spatial_t *out)
{
    bool found = false;
    out->cost = INFINITY;
    double scale[3], plane[3][BVH_SBINS + 1];
    bool axis_ok[3];
    sbin_t sbins[3][BVH_SBINS];
    for (int k = 0; k < 3; k++) {
        double ext = (double)hi[k] - lo[k];
        axis_ok[k] = ext > 0 && isfinite(ext);
        scale[k] = axis_ok[k] ? BVH_SBINS / ext : 0;
        for (int j = 0; j <= BVH_SBINS; j++)
            plane[k][j] = split_plane(lo, hi, k, j);
        for (int j = 0; j < BVH_SBINS; j++) {
            box_empty(sbins[k][j].lo, sbins[k][j].hi);
            sbins[k][j].enter = sbins[k][j].exit = 0;
        }
    }
    /* one pass over the references for the three axes (a flat axis has
     * every reference in bin 0 and is skipped below) */
    for (uint32_t i = begin; i < end; i++) {
        const bref_t *r = &b->refs[i];
        for (int k = 0; k < 3; k++) {
            sbin_t *bins = sbins[k];
            int lb = sbin_of(r->lo[k], lo[k], scale[k]), hb = sbin_of(r->hi[k], lo[k], scale[k]);
            bins[lb].enter++;
            bins[hb].exit++;
            if (lb == hb)
                box_grow(bins[lb].lo, bins[lb].hi, r->lo, r->hi);
            else
                chop_ref(b->s, r, k, lo, scale[k], plane[k], lb, hb, bins);
        }
    }
    for (int k = 0; k < 3; k++) {
        if (!axis_ok[k])
            continue;
        const sbin_t *bins = sbins[k];
        /* right sweep: area * count of bins j.. */
        double right[BVH_SBINS];
        uint32_t rcount[BVH_SBINS];
        float rlo[4], rhi[4];
        box_empty(rlo, rhi);
        uint32_t rn = 0;
        for (int j = BVH_SBINS - 1; j > 0; j--) {
            box_grow(rlo, rhi, bins[j].lo, bins[j].hi);
            rn += bins[j].exit;
            rcount[j] = rn;
            right[j] = half_area(rlo, rhi) * rn;
        }
        float llo[4], lhi[4];
        box_empty(llo, lhi);
        uint32_t ln = 0;
        for (int j = 1; j < BVH_SBINS; j++) {
            box_grow(llo, lhi, bins[j - 1].lo, bins[j - 1].hi);
            ln += bins[j - 1].enter;
            uint32_t nr = rcount[j];
            if (ln == 0 || nr == 0 || (uint64_t)ln + nr > cap)
                continue;
            double cost = half_area(llo, lhi) * ln + right[j];
            if (cost < out->cost) {
                out->cost = cost;
                out->axis = k;
                out->plane = j;
                out->nl = ln;
                out->nr = nr;
                found = true;
            }
        }
    }
    return found;
}

/* Applies spatial split sp to refs [begin, end): the left side's
 * references to [begin, begin + *nl), the right side's to
 * [rbegin, rbegin + *nr), rbegin chosen by *nl and *nr within capacity
 * cap (returned in *rb). False (refs unchanged) on OOM or when a side
 * ends up empty. */
static bool spatial_apply(builder_t *b, uint32_t begin, uint32_t end, uint32_t cap,
                          const float *lo, const float *hi, const spatial_t *sp, uint32_t *nl_out,
                          uint32_t *rb_out, uint32_t *nr_out)
{
    int k = sp->axis;
    double ext = (double)hi[k] - lo[k], scale = BVH_SBINS / ext, p = split_plane(lo, hi, k, sp->plane);
    bref_t *tmp = malloc(((size_t)sp->nl + sp->nr) * sizeof *tmp);
    if (!tmp)
        return false;
    bref_t *L = tmp, *R = tmp + sp->nl;
    uint32_t nl = 0, nr = 0;
    for (uint32_t i = begin; i < end; i++) {
        const bref_t *r = &b->refs[i];
        int lb = sbin_of(r->lo[k], lo[k], scale), hb = sbin_of(r->hi[k], lo[k], scale);
        if (hb < sp->plane) {
            L[nl++] = *r;
        } else if (lb >= sp->plane) {
            R[nr++] = *r;
        } else {
            bref_t pl, pr;
            bool hl, hr;
            split_ref(b->s, r, k, p, &pl, &hl, &pr, &hr);
            if (hl && hr) {
                L[nl++] = pl;
                R[nr++] = pr;
            } else if (hl) {
                L[nl++] = pl;
            } else if (hr) {
                R[nr++] = pr;
            } else {
                R[nr++] = *r; /* neither: cannot happen for a non-empty box; keep it */
            }
        }
    }
    if (nl == 0 || nr == 0) {
        free(tmp);
        return false;
    }
    uint32_t slack = cap - nl - nr;
    uint32_t cl = nl + (uint32_t)((uint64_t)slack * nl / ((uint64_t)nl + nr));
    memcpy(b->refs + begin, L, (size_t)nl * sizeof *L);
    memcpy(b->refs + begin + cl, R, (size_t)nr * sizeof *R);
    free(tmp);
    *nl_out = nl;
    *rb_out = begin + cl;
    *nr_out = nr;
    return true;
}

typedef struct build_job {
    builder_t *b;
    uint32_t ni, begin, end, cap_end, pairs;
    int depth;
    bstat_t st;
} build_job_t;

static bstat_t build_rec(builder_t *b, uint32_t ni, uint32_t begin, uint32_t end,
                         uint32_t cap_end, int depth, uint32_t pairs);

static void *build_thread(void *arg)
{
    build_job_t *j = arg;
    j->st = build_rec(j->b, j->ni, j->begin, j->end, j->cap_end, j->depth, j->pairs);
    return NULL;
}

/* Builds the subtree of refs [begin, end) into node ni (already
 * allocated); spatial splits may fill the refs up to cap_end. Its
 * interior nodes' pairs of children go to the slots from pairs on: at
 * most cap_end - begin - 1 pairs (a leaf holds at least one reference),
 * the left child's subtree first (its slots reserved by the size of its
 * capacity, holes where it needs fewer), so that both halves can be built
 * at the same time. */
static bstat_t build_rec(builder_t *b, uint32_t ni, uint32_t begin, uint32_t end,
                         uint32_t cap_end, int depth, uint32_t pairs)
{
    bvh_node_t *node = &b->nodes[ni];
    uint32_t n = end - begin;

    /* Node box and centroid bounds. */
    float lo[4], hi[4], clo[4], chi[4];
    box_empty(lo, hi);
    box_empty(clo, chi);
    for (uint32_t i = begin; i < end; i++) {
        const bref_t *r = &b->refs[i];
        box_grow(lo, hi, r->lo, r->hi);
        box_grow(clo, chi, r->c, r->c);
    }
    memcpy(node->b, lo, 3 * sizeof *lo);
    memcpy(node->b + 3, hi, 3 * sizeof *hi);

    int best_axis = -1, best_split = -1;
    double best_cost = INFINITY;
    float cmin[4] = {0, 0, 0, 0}, scale[4] = {0, 0, 0, 0};
    bin_t bins[3][BVH_BINS];
    if (n > 1) {
        for (int k = 0; k < 3; k++) {
            double ext = (double)chi[k] - clo[k];
            cmin[k] = clo[k];
            scale[k] = ext > 0 ? (float)(BVH_BINS / ext) : 0;
            for (int j = 0; j < BVH_BINS; j++) {
                box_empty(bins[k][j].lo, bins[k][j].hi);
                bins[k][j].n = 0;
            }
        }
        f4_t cmin4 = f4_load(cmin), scale4 = f4_load(scale);
        for (uint32_t i = begin; i < end; i++) {
            const bref_t *r = &b->refs[i];
            int kb[3];
            bin_of3(r, cmin4, scale4, kb);
            /* an axis of zero extent has every centroid in bin 0, and is
             * skipped by the sweep below */
            for (int k = 0; k < 3; k++) {
                bin_t *bn = &bins[k][kb[k]];
                box_grow(bn->lo, bn->hi, r->lo, r->hi);
                bn->n++;
            }
        }
        for (int k = 0; k < 3; k++) {
            if (scale[k] == 0)
                continue;
            /* Sweep from the right: area * count of bins j+1.. */
            double right[BVH_BINS];
            float rlo[4], rhi[4];
            box_empty(rlo, rhi);
            uint32_t rn = 0;
            for (int j = BVH_BINS - 1; j > 0; j--) {
                if (bins[k][j].n) {
                    box_grow(rlo, rhi, bins[k][j].lo, bins[k][j].hi);
                    rn += bins[k][j].n;
                    right[j] = half_area(rlo, rhi) * rn;
                } else {
                    right[j] = j + 1 < BVH_BINS ? right[j + 1] : 0;
                }
            }
            float llo[4], lhi[4];
            box_empty(llo, lhi);
            uint32_t ln = 0;
            for (int j = 0; j < BVH_BINS - 1; j++) {
                /* A split after an empty bin is the split before it: same
                 * cost, and the earlier one wins the tie anyway. */
                if (bins[k][j].n == 0)
                    continue;
                box_grow(llo, lhi, bins[k][j].lo, bins[k][j].hi);
                ln += bins[k][j].n;
                if (ln == n)
                    continue;
                double cost = half_area(llo, lhi) * ln + right[j + 1];
                if (cost < best_cost) {
                    best_cost = cost;
                    best_axis = k;
                    best_split = j;
                }
            }
        }
    }

    double area = half_area(lo, hi);
    if (depth == 1)
        b->min_overlap = b->spatial ? BVH_SPLIT_ALPHA * area : INFINITY; /* before any thread */

    /* A spatial split, where the object split's children overlap by more
     * than alpha of the root (or no object split exists) and there is
     * room for more references. */
    spatial_t sp = {.axis = 0};
    bool use_spatial = false;
    uint32_t cap = cap_end - begin;
    if (n > 1 && cap > n && depth < BVH_SAH_DEPTH && b->min_overlap < INFINITY) {
        double overlap = area;
        if (best_axis >= 0) {
            float alo[4], ahi[4], blo[4], bhi[4];
            box_empty(alo, ahi);
            box_empty(blo, bhi);
            for (int j = 0; j < BVH_BINS; j++) {
                if (j <= best_split)
                    box_grow(alo, ahi, bins[best_axis][j].lo, bins[best_axis][j].hi);
                else
                    box_grow(blo, bhi, bins[best_axis][j].lo, bins[best_axis][j].hi);
            }
            float olo[4], ohi[4];
            for (int k = 0; k < 4; k++) {
                olo[k] = alo[k] > blo[k] ? alo[k] : blo[k];
                ohi[k] = ahi[k] < bhi[k] ? ahi[k] : bhi[k];
            }
            overlap = half_area(olo, ohi);
        }
        if (overlap > b->min_overlap && spatial_search(b, begin, end, cap, lo, hi, &sp) &&
            sp.cost < best_cost) {
            use_spatial = true;
            best_cost = sp.cost;
        }
    }
    bool leaf = n <= 1;
    if (!leaf && n <= BVH_LEAF_MAX) {
        /* the primitives' tests relative to a triangle's; the children's
         * cost the node's average (1 in a tree of triangles: the same
         * choices as with counts alone) */
        double leaf_cost = 0;
        for (uint32_t i = begin; i < end; i++)
            leaf_cost += prim_cost(b->refs[i].id);
        double split_cost = (best_axis >= 0 || use_spatial) && area > 0
                                ? BVH_COST_TRAV + BVH_COST_PRIM * (leaf_cost / n) * best_cost / area
                                : INFINITY;
        leaf = leaf_cost * BVH_COST_PRIM <= split_cost;
    }
    if (!leaf && best_axis < 0 && !use_spatial && n <= BVH_LEAF_MAX)
        leaf = true; /* all centroids coincide: nothing to gain */
    if (depth >= BVH_MAX_DEPTH)
        leaf = true; /* unreachable below 2^31 primitives (median cuts halve) */

    /* the children's references: left [begin, begin + nl), right [rb, rb + nr) */
    uint32_t mid = begin, nl = 0, rb = 0, nr = 0;
    bool split_done =
        !leaf && use_spatial && spatial_apply(b, begin, end, cap, lo, hi, &sp, &nl, &rb, &nr);
    if (!leaf && !split_done) {
        if (best_axis >= 0 && depth < BVH_SAH_DEPTH) {
            /* Partition by bin, recomputed with the same formula. */
            uint32_t i = begin, j = end;
            while (i < j) {
                if (bin_of(b->refs[i].c[best_axis], cmin[best_axis], scale[best_axis]) <=
                    best_split) {
                    i++;
                } else {
                    j--;
                    bref_t tmp = b->refs[i];
                    b->refs[i] = b->refs[j];
                    b->refs[j] = tmp;
                }
            }
            mid = i;
        }
        if (mid == begin || mid == end) {
            /* Median cut on the widest centroid axis: halves the count, so
             * the depth stays bounded whatever the input (and no side is
             * ever empty, should the partition disagree with the bins). */
            int axis = 0;
            for (int k = 1; k < 3; k++)
                if ((double)chi[k] - clo[k] > (double)chi[axis] - clo[axis])
                    axis = k;
            median_sort(b->refs + begin, n, axis);
            mid = begin + n / 2;
        }
        /* the spare capacity shared in proportion to each side's references */
        nl = mid - begin;
        nr = end - mid;
        rb = begin + nl + (uint32_t)((uint64_t)(cap - n) * nl / n);
        if (rb != mid)
            memmove(b->refs + rb, b->refs + mid, (size_t)nr * sizeof *b->refs);
    }

    if (leaf) {
        sort_leaf(b->refs + begin, n);
        node->index = begin;
        node->count = n;
        return (bstat_t){1, 1, depth};
    }
    uint32_t kids = pairs;
    node->index = kids;
    node->count = 0;
    /* the left subtree's pairs: at most rb - begin - 1 of them, 2 slots each */
    uint32_t left_pairs = kids + 2, right_pairs = kids + 2 + 2 * (rb - begin - 1);
    build_job_t right = {b, kids + 1, rb, rb + nr, cap_end, right_pairs, depth + 1, {0, 0, 0}};
    pthread_t tid;
    bool threaded = b->parallel && n >= (b->spatial ? BVH_PAR_MIN_SPATIAL : BVH_PAR_MIN) &&
                    depth <= BVH_PAR_DEPTH &&
                    pthread_create(&tid, NULL, build_thread, &right) == 0;
    bstat_t l = build_rec(b, kids, begin, begin + nl, rb, depth + 1, left_pairs);
    if (threaded)
        pthread_join(tid, NULL);
    else
        right.st = build_rec(b, kids + 1, rb, rb + nr, cap_end, depth + 1, right_pairs);
    bstat_t r = right.st;
    return (bstat_t){1 + l.nodes + r.nodes, l.leaves + r.leaves,
                     l.depth > r.depth ? l.depth : r.depth};
}

/* SAH cost of the subtree of node i, areas relative to root (depth first,
 * left before right: the same sum whatever the build's threads did). */
static double sah_rec(const bvh_node_t *nodes, uint32_t i, double root)
{
    const bvh_node_t *n = &nodes[i];
    double a = half_area(n->b, n->b + 3) / root;
    if (n->count)
        return a * n->count * BVH_COST_PRIM;
    return a * BVH_COST_TRAV + sah_rec(nodes, n->index, root) + sah_rec(nodes, n->index + 1, root);
}

static double sah_cost(const bvh_node_t *nodes)
{
    double root = half_area(nodes[0].b, nodes[0].b + 3);
    return root > 0 ? sah_rec(nodes, 0, root) : 0;
}

/* Adds the references of the leaves under node i to *k. */
static void leaf_count(const bvh_node_t *nodes, uint32_t i, uint32_t *k)
{
    if (nodes[i].count) {
        *k += nodes[i].count;
        return;
    }
    leaf_count(nodes, nodes[i].index, k);
    leaf_count(nodes, nodes[i].index + 1, k);
}

/* Numbers the leaves' references depth first, left before right: order[]
 * gets each one's place in the refs array, and each leaf's index becomes
 * the first of its packed slots. */
static void leaf_pack(bvh_node_t *nodes, uint32_t i, uint32_t *order, uint32_t *k)
{
    bvh_node_t *n = &nodes[i];
    if (n->count) {
        for (uint32_t j = 0; j < n->count; j++)
            order[*k + j] = n->index + j;
        n->index = *k;
        *k += n->count;
        return;
    }
    leaf_pack(nodes, n->index, order, k);
    leaf_pack(nodes, n->index + 1, order, k);
}

/* n elements of size bytes each, 64-byte aligned (NULL on OOM). Large
 * arrays are aligned to 2 MB and offered to the kernel for transparent
 * huge pages (Linux, THP in "madvise" mode): building 1M triangles
 * otherwise spends a fifth of its time in page faults on first touch. */
#define BVH_HUGE (2u << 20)
static void *nodes_alloc(size_t n, size_t size)
{
    size_t bytes = (n * size + 63) & ~(size_t)63;
#if defined(MADV_HUGEPAGE)
    if (bytes >= 2 * (size_t)BVH_HUGE) {
        void *p = NULL;
        if (posix_memalign(&p, BVH_HUGE, bytes) != 0)
            return NULL;
        (void)madvise(p, (bytes + BVH_HUGE - 1) & ~((size_t)BVH_HUGE - 1), MADV_HUGEPAGE);
        return p;
    }
#endif
    return aligned_alloc(64, bytes ? bytes : 64);
}

/* ---- collapse to the wide tree ------------------------------------------ */

typedef struct collapser {
    const bvh_node_t *bin; /* the binary tree */
    bvhw_node_t *nw;
    uint32_t nnw;
} collapser_t;

/* Makes a wide node of binary interior node bi: its children, then
 * repeatedly the interior child of largest area replaced by its two
 * children (ties: the first), until BVH_W or only leaves. The choice
 * depends only on the binary tree, so the result is as deterministic. */
static uint32_t collapse(collapser_t *c, uint32_t bi)
{
    uint32_t me = c->nnw++;
    uint32_t kid[BVH_W];
    int nk = 2;
    kid[0] = c->bin[bi].index;
    kid[1] = c->bin[bi].index + 1;
    while (nk < BVH_W) {
        int best = -1;
        double best_a = -1;
        for (int k = 0; k < nk; k++) {
            const bvh_node_t *n = &c->bin[kid[k]];
            if (n->count)
                continue;
            double a = half_area(n->b, n->b + 3);
            if (a > best_a) {
                best_a = a;
                best = k;
            }
        }
        if (best < 0)
            break;
        uint32_t first = c->bin[kid[best]].index;
        /* keep the spatial order: the two children take the slot of their
         * parent and the next one */
        for (int k = nk; k > best + 1; k--)
            kid[k] = kid[k - 1];
        kid[best] = first;
        kid[best + 1] = first + 1;
        nk++;
    }
    for (int k = 0; k < BVH_W; k++) {
        bvhw_node_t *o = &c->nw[me];
        if (k >= nk) {
            for (int a = 0; a < 3; a++) {
                o->b[a][k] = INFINITY;
                o->b[3 + a][k] = -INFINITY;
            }
            o->child[k] = 0;
            o->count[k] = 0;
            continue;
        }
        const bvh_node_t *n = &c->bin[kid[k]];
        for (int a = 0; a < 6; a++)
            o->b[a][k] = n->b[a];
        o->count[k] = n->count;
        o->child[k] = n->count ? n->index : 0;
    }
    for (int k = 0; k < nk; k++) {
        const bvh_node_t *n = &c->bin[kid[k]];
        if (!n->count) {
            uint32_t ci = collapse(c, kid[k]);
            c->nw[me].child[k] = ci;
        }
    }
    return me;
}

static bvh_t *build_tree(const scene_t *s, const uint32_t *ids, uint64_t n64, bool parallel,
                         bool spatial, char *err, size_t errlen);

bvh_t *bvh_build(const scene_t *s, char *err, size_t errlen)
{
    return bvh_build_ex(s, true, err, errlen);
}

bvh_t *bvh_build_ex(const scene_t *s, bool parallel, char *err, size_t errlen)
{
    return bvh_build_opts(s, parallel, true, err, errlen);
}

bvh_t *bvh_build_opts(const scene_t *s, bool parallel, bool spatial, char *err, size_t errlen)
{
    return build_tree(s, NULL, (uint64_t)s->nspheres + s->ncones + s->ntris, parallel, spatial,
                      err, errlen);
}

uint32_t bvh_nrefs(const bvh_t *b) { return b->nslots; }

uint32_t bvh_ref_id(const bvh_t *b, uint32_t i) { return i < b->nslots ? b->slots[i].id : PRIM_NONE; }

bvh_t *bvh_build_ids(const scene_t *s, const uint32_t *ids, uint32_t n, bool parallel, char *err,
                     size_t errlen)
{
    return build_tree(s, ids, n, parallel, true, err, errlen);
}

bvh_t *bvh_build_ids_opts(const scene_t *s, const uint32_t *ids, uint32_t n, bool parallel,
                          bool spatial, char *err, size_t errlen)
{
    return build_tree(s, ids, n, parallel, spatial, err, errlen);
}

bool bvh_bounds(const bvh_t *b, float box[6])
{
    if (b->nnw == 0)
        return false;
    memcpy(box, b->root, sizeof b->root);
    return true;
}

#if GEOM_HAVE_TRI4
/* The kind (PRIM_KIND) of every primitive of the leaf in lane j of wide
 * node *o when it goes into pairs, or 4: when it holds several kinds, is
 * no leaf (an interior lane, an empty one, one already in pairs), or is
 * a single sphere (whose scalar test, in its slot, is cheaper than a
 * lane of the SIMD one: the SPD balls, whose leaves are mostly single
 * spheres, ran 3% more instructions with them in pairs). */
static uint32_t leaf_kind(const bvhw_node_t *o, int j, const bvh_slot_t *slots)
{
    uint32_t first = o->child[j], count = o->count[j];
    if (count == 0 || count != BVH_LEAF_COUNT(count))
        return 4;
    if (count == 1 && PRIM_KIND(slots[first].id) != PRIM_TRI)
        return 4;
    uint32_t kind = PRIM_KIND(slots[first].id);
    for (uint32_t i = first + 1; i < first + count; i++)
        if (PRIM_KIND(slots[i].id) != kind)
            return 4;
    return kind;
}

/* The pairs of wide nodes [k0, k1): triangle pairs from np on, sphere
 * pairs from ns on. */
typedef struct pairs_job {
    bvh_t *b;
    uint32_t k0, k1, np, ns;
} pairs_job_t;

/* Puts the leaf in lane j of wide node *o (slots [first, first + count))
 * into the job's pairs when it holds triangles only or spheres only. */
static void pairs_leaf(pairs_job_t *jb, bvhw_node_t *o, int j)
{
    const bvh_slot_t *slots = jb->b->slots;
    uint32_t kind = leaf_kind(o, j, slots);
    if (kind != PRIM_TRI && kind != PRIM_SPHERE)
        return;
    uint32_t first = o->child[j], count = o->count[j];
    uint32_t npairs = (count + 1) / 2;
    for (uint32_t k = 0; k < npairs; k++) {
        for (uint32_t l = 0; l < 2; l++) {
            uint32_t i = first + 2 * k + l < first + count ? first + 2 * k + l : first + 2 * k;
            const bvh_slot_t *sl = &slots[i];
            if (kind == PRIM_TRI) {
                bvh_pair_t *pr = &jb->b->pairs[jb->np + k];
                pr->id[l] = sl->id;
                geom_tri_pair_set(&pr->q, (int)l, sl->p[0], sl->p[1], sl->p[2]);
            } else {
                /* the same centre and radius as the scene's: the same bits */
                bvh_sph_pair_t *pr = &jb->b->sphs[jb->ns + k];
                sphere_t sp = {sl->p[0], sl->p[1].x, 0};
                pr->id[l] = sl->id;
                geom_sph_pair_set(&pr->q, (int)l, &sp);
            }
        }
    }
    uint32_t *n = kind == PRIM_TRI ? &jb->np : &jb->ns;
    o->child[j] = *n;
    o->count[j] = count | (kind == PRIM_TRI ? BVH_LEAF_PAIRS : BVH_LEAF_SPHS);
    *n += npairs;
}

static void *pairs_run(void *arg)
{
    pairs_job_t *j = arg;
    for (uint32_t k = j->k0; k < j->k1; k++)
        for (int l = 0; l < BVH_W; l++)
            pairs_leaf(j, &j->b->nw[k], l);
    return NULL;
}

/* The pairs the leaves of wide nodes [k0, k1) take: a leaf of c slots
 * takes (c + 1) / 2, triangle pairs into *np, sphere pairs into *ns. */
static void pairs_bound(const bvh_t *b, uint32_t k0, uint32_t k1, uint32_t *np, uint32_t *ns)
{
    *np = *ns = 0;
    for (uint32_t k = k0; k < k1; k++)
        for (int l = 0; l < BVH_W; l++) {
            uint32_t kind = leaf_kind(&b->nw[k], l, b->slots);
            if (kind == PRIM_TRI)
                *np += (b->nw[k].count[l] + 1) / 2;
            else if (kind == PRIM_SPHERE)
                *ns += (b->nw[k].count[l] + 1) / 2;
        }
}

#endif

/* Makes b->pairs for every leaf of triangles only and b->sphs for every
 * leaf of spheres only (a leaf is one lane of one wide node). Large trees
 * do the second half of the wide nodes in a thread of its own, its pairs
 * after those of the first half, so the layout does not depend on the
 * thread. False on OOM. */
static bool pairs_build(bvh_t *b, bool parallel)
{
#if GEOM_HAVE_TRI4
    if (b->nnw == 0)
        return true;
    uint32_t half = b->nnw / 2, p0, s0, p1, s1;
    pairs_bound(b, 0, half, &p0, &s0);
    pairs_bound(b, half, b->nnw, &p1, &s1);
    if (p0 + p1 > 0 && !(b->pairs = nodes_alloc(p0 + p1, sizeof *b->pairs)))
        return false;
    if (s0 + s1 > 0 && !(b->sphs = nodes_alloc(s0 + s1, sizeof *b->sphs)))
        return false;
    if (p0 + p1 + s0 + s1 == 0)
        return true;
    pairs_job_t lo = {b, 0, half, 0, 0}, hi = {b, half, b->nnw, p0, s0};
    pthread_t tid;
    bool threaded = parallel && b->nslots >= BVH_PAR_MIN &&
                    pthread_create(&tid, NULL, pairs_run, &hi) == 0;
    pairs_run(&lo);
    if (threaded)
        pthread_join(tid, NULL);
    else
        pairs_run(&hi);
    b->npairs = p0 + p1;
    b->nsphs = s0 + s1;
#else
    (void)b;
    (void)parallel;
#endif
    return true;
}

/* The tree over the n primitives ids[0..n) or, with ids NULL, over every
 * sphere, cone and triangle of s (n of them). */
static bvh_t *build_tree(const scene_t *s, const uint32_t *ids, uint64_t n64, bool parallel,
                         bool spatial, char *err, size_t errlen)
{
    bvh_t *t = calloc(1, sizeof *t);
    if (!t)
        goto oom;
    t->isa = bvh_isa();
    if (n64 > 0x7fffffffu) {
        if (err && errlen)
            snprintf(err, errlen, "bvh: too many primitives (%llu)", (unsigned long long)n64);
        free(t);
        return NULL;
    }
    uint32_t n = (uint32_t)n64;
    if (n == 0)
        return t;

    builder_t b = {0};
    b.s = s;
    b.parallel = parallel;
    b.min_overlap = INFINITY;
    b.refs = nodes_alloc(n, sizeof *b.refs);
    uint32_t *order = NULL;
    if (!b.refs)
        goto oom_build;
    uint32_t k = 0, slivers = 0;
    if (ids) {
        for (uint32_t i = 0; i < n; i++) {
            if (PRIM_KIND(ids[i]) == PRIM_TRI)
                slivers += make_ref_tri(s, PRIM_INDEX(ids[i]), &b.refs[k++]);
            else
                make_ref(s, ids[i], &b.refs[k++]);
            slivers += PRIM_KIND(ids[i]) == PRIM_CONE;
        }
    } else {
        slivers += s->ncones;
        for (uint32_t i = 0; i < s->nspheres; i++)
            make_ref(s, PRIM_ID(PRIM_SPHERE, i), &b.refs[k++]);
        for (uint32_t i = 0; i < s->ncones; i++)
            make_ref(s, PRIM_ID(PRIM_CONE, i), &b.refs[k++]);
        for (uint32_t i = 0; i < s->ntris; i++)
            slivers += make_ref_tri(s, i, &b.refs[k++]);
    }

    /* Room for the references spatial splits add, in trees with enough
     * slivers (and none past 2^30 primitives: indices stay 32-bit);
     * without, the object splits alone, as fast as ever. */
    uint32_t cap = n;
    if (spatial && (uint64_t)slivers * BVH_SLIVER_SHARE >= n && n <= (1u << 30)) {
        cap = n + BVH_SPLIT_BUDGET(n);
        bref_t *more = nodes_alloc(cap, sizeof *more);
        if (!more)
            goto oom_build;
        memcpy(more, b.refs, (size_t)n * sizeof *more);
        free(b.refs);
        b.refs = more;
    }
    b.spatial = cap > n;
    /* Root, a padding node so that sibling pairs start at even indices
     * (one 64-byte line each), and at most cap - 1 pairs. */
    b.nodes = nodes_alloc(2 * (size_t)cap, sizeof *b.nodes);
    if (!b.nodes)
        goto oom_build;
    memset(b.nodes, 0, 2 * sizeof *b.nodes);

    bstat_t st = build_rec(&b, 0, 0, n, cap, 1, 2);

    /* The leaves' references, in tree order, packed (with spatial splits
     * the build leaves holes of unused capacity between subtrees; without
     * them the refs are already in tree order, one each). */
    uint32_t nslots = n;
    if (b.spatial) {
        nslots = 0;
        leaf_count(b.nodes, 0, &nslots);
        order = malloc((size_t)nslots * sizeof *order);
        if (!order)
            goto oom_build;
        nslots = 0;
        leaf_pack(b.nodes, 0, order, &nslots);
    }

    t->nreal = st.nodes;
    t->nleaves = st.leaves;
    t->depth = st.depth;
    t->nslots = nslots;
    t->sah_cost = sah_cost(b.nodes);
    memcpy(t->root, b.nodes[0].b, sizeof t->root);

    /* The wide tree: at most one node per binary interior node; a
     * single-leaf tree gets one node with one lane. */
    uint32_t interior = t->nreal - t->nleaves;
    t->nw = nodes_alloc(interior ? interior : 1, sizeof *t->nw);
    if (!t->nw)
        goto oom_build;
    if (interior == 0) {
        bvhw_node_t *o = &t->nw[0];
        for (int j = 0; j < BVH_W; j++) {
            for (int a = 0; a < 3; a++) {
                o->b[a][j] = j ? INFINITY : b.nodes[0].b[a];
                o->b[3 + a][j] = j ? -INFINITY : b.nodes[0].b[3 + a];
            }
            o->child[j] = j ? 0 : b.nodes[0].index;
            o->count[j] = j ? 0 : b.nodes[0].count;
        }
        t->nnw = 1;
    } else {
        collapser_t c = {b.nodes, t->nw, 0};
        collapse(&c, 0);
        t->nnw = c.nnw;
    }
    free(b.nodes);
    b.nodes = NULL;

    t->slots = nodes_alloc(nslots, sizeof *t->slots);
    if (!t->slots)
        goto oom_build;
    for (uint32_t i = 0; i < nslots; i++) {
        uint32_t id = b.refs[order ? order[i] : i].id;
        bvh_slot_t *sl = &t->slots[i];
        memset(sl, 0, sizeof *sl);
        sl->id = id;
        if (PRIM_KIND(id) == PRIM_TRI) {
            const tri_t *tr = &s->tris[PRIM_INDEX(id)];
            for (int j = 0; j < 3; j++)
                sl->p[j] = s->pos[tr->v[j]];
        } else if (PRIM_KIND(id) == PRIM_SPHERE) {
            const sphere_t *sp = &s->spheres[PRIM_INDEX(id)];
            sl->p[0] = sp->c;
            sl->p[1].x = sp->r;
        } else if (PRIM_KIND(id) == PRIM_CONE) {
            cone_axis_t ca;
            geom_cone_axis(&s->cones[PRIM_INDEX(id)], &ca);
            sl->p[0] = ca.base;
            sl->p[1] = ca.w;
            sl->p[2] = v3(ca.rb, ca.h, ca.k);
        }
    }
    free(b.refs);
    free(order);
    if (!pairs_build(t, parallel))
        goto oom;
    return t;

oom_build:
    free(order);
    free(b.refs);
    free(b.nodes);
oom:
    bvh_destroy(&t);
    if (err && errlen)
        snprintf(err, errlen, "bvh: out of memory");
    return NULL;
}

void bvh_destroy(bvh_t **b)
{
    if (!b || !*b)
        return;
    free((*b)->nw);
    free((*b)->slots);
    free((*b)->pairs);
    free((*b)->sphs);
    free(*b);
    *b = NULL;
}

void bvh_info(const bvh_t *b, accel_info_t *info)
{
    info->nodes += b->nreal;
    info->leaves += b->nleaves;
    if (b->depth > info->depth)
        info->depth = b->depth;
    info->sah_cost += b->sah_cost;
    info->bytes += sizeof *b + (size_t)b->nnw * sizeof *b->nw +
                   (size_t)b->nslots * sizeof *b->slots + (size_t)b->npairs * sizeof *b->pairs +
                   (size_t)b->nsphs * sizeof *b->sphs;
}

/* ---- traversal ---------------------------------------------------------- */

typedef struct slab_ray {
    double ox, oy, oz; /* origin */
    double ix, iy, iz; /* 1 / direction: +-inf for +-0 */
    int nx, ny, nz;    /* index into bvh_node_t.b of the near plane per axis */
    int fx, fy, fz;    /* ... and of the far plane */
    double tmin;
} slab_ray_t;

static void slab_setup(const ray_t *r, slab_ray_t *sr)
{
    sr->ox = r->o.x;
    sr->oy = r->o.y;
    sr->oz = r->o.z;
    sr->ix = 1.0 / r->d.x;
    sr->iy = 1.0 / r->d.y;
    sr->iz = 1.0 / r->d.z;
    /* signbit, not d < 0: -0 must take the far plane first like -inf. */
    int sx = signbit(r->d.x) ? 1 : 0, sy = signbit(r->d.y) ? 1 : 0, sz = signbit(r->d.z) ? 1 : 0;
    sr->nx = 3 * sx;
    sr->fx = 3 * (1 - sx);
    sr->ny = 1 + 3 * sy;
    sr->fy = 1 + 3 * (1 - sy);
    sr->nz = 2 + 3 * sz;
    sr->fz = 2 + 3 * (1 - sz);
    sr->tmin = r->tmin;
}

/* Conservative slab test against (tmin, tfar]; *tn = entry distance. The
 * comparisons are written so that a NaN (0 * inf: a ray in a face plane)
 * leaves the interval as it is: "a > t0 ? a : t0" keeps t0 for a NaN. */
static inline bool slab(const bvh_node_t *n, const slab_ray_t *sr, double tfar, double *tn)
{
    const float *b = n->b;
    double ax = ((double)b[sr->nx] - sr->ox) * sr->ix;
    double bx = ((double)b[sr->fx] - sr->ox) * sr->ix;
    double ay = ((double)b[sr->ny] - sr->oy) * sr->iy;
    double by = ((double)b[sr->fy] - sr->oy) * sr->iy;
    double az = ((double)b[sr->nz] - sr->oz) * sr->iz;
    double bz = ((double)b[sr->fz] - sr->oz) * sr->iz;
    double t0 = sr->tmin, t1 = tfar;
    t0 = ax > t0 ? ax : t0;
    t1 = bx < t1 ? bx : t1;
    t0 = ay > t0 ? ay : t0;
    t1 = by < t1 ? by : t1;
    t0 = az > t0 ? az : t0;
    t1 = bz < t1 ? bz : t1;
    *tn = t0;
    return t0 <= t1 * BVH_GROW;
}

bool bvh_box_hit(const float box[6], const ray_t *r, double tfar, double *tn)
{
    bvh_node_t n;
    memset(&n, 0, sizeof n);
    memcpy(n.b, box, sizeof n.b);
    slab_ray_t sr;
    slab_setup(r, &sr);
    return slab(&n, &sr, tfar, tn);
}

/* ---- wide traversal ------------------------------------------------------ */

/* The float box test. Each plane distance is (plane - o) * (1 / d) in
 * float, with the origin replaced by a float on the side of it that makes
 * the entry distance no larger and the exit distance no smaller than with
 * the exact origin: for an entry plane a float >= o when d >= 0 (<= o when
 * d < 0), for an exit plane the other way (trav_setup() takes the nearest
 * float and steps it out by at least one ulp, all three axes in one f4
 * operation). The subtraction, 1 / d and the
 * product then add at most 3 float roundings (relative 3 * 2^-24, the
 * sign is kept), so for a hit at t* > 0 inside the box the computed entry
 * is <= t* (1 + 3u) and the computed exit >= t* (1 - 3u). The test
 * compares entry <= exit * (1 + 2^-20) + FLT_MIN: a relative margin
 * well above 6u, and an absolute one for subnormal distances. The best t
 * enters as a float rounded up, tmin as a float rounded down. NaN (0 * inf:
 * a ray in a plane with d = 0) loses in f4_max / f4_min (which return
 * their second operand then, as maxps / minps do), so it keeps the interval. The fast path needs
 * tmin >= 0, |o| <= 2^64 and every |d| either 0 or >= 2^-64 (so that
 * nothing overflows to a wrong infinity); other rays take the double slab
 * test above on the same boxes. */
#define BVHW_GROW (1.0f + 0x1p-20f)

/* The traversal loop is compiled twice, for the float and the double box
 * test, so that the choice is not a branch per node. */
#if defined(__GNUC__)
#define RF_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define RF_ALWAYS_INLINE inline
#endif

typedef struct trav {
    f4_t on[3], of[3];   /* origin for entry / exit planes, per axis, in all lanes */
    f4_t inv[3];         /* 1 / d per axis, float, in all lanes */
    f4_t tmin;
    const size_t *planes; /* byte offsets in bvhw_node_t.b of the entry planes x, y, z,
                             then of the exit planes */
    bool fast;           /* the float (f4) test applies */
    slab_ray_t sr;       /* the double test (fallback) */
} trav_t;

static void trav_setup(const ray_t *r, trav_t *tv)
{
    const double ox = r->o.x, oy = r->o.y, oz = r->o.z;
    const double dx = r->d.x, dy = r->d.y, dz = r->d.z;
    /* The conditions of the fast path (a NaN fails every comparison):
     * |o| <= 2^64, each d either 0 or |d| >= 2^-64. */
    bool fast = f4_ray_in_range(ox, oy, oz, dx, dy, dz) && r->tmin >= 0;
    tv->fast = fast;
    if (!fast) {
        slab_setup(r, &tv->sr);
        return;
    }
    /* The origin in float, lanes x, y, z, 0; |o| <= 2^64, so finite. */
    f4_t o = f4_from3d(ox, oy, oz);
    /* f = RN(o) is within half an ulp of o; delta = |f| 2^-23 + FLT_MIN is
     * at least one ulp of f (FLT_MIN covers zero and subnormal f), so
     * f + delta >= o >= f - delta, both rounded to nearest. */
    f4_t delta = f4_add(f4_mul(f4_abs(o), f4_set1(0x1p-23f)), f4_set1(FLT_MIN));
    f4_t up = f4_add(o, delta), dn = f4_sub(o, delta);
    /* 1 / d in double, then rounded to float (+-inf for +-0); the sign
     * of d (signbit: -0 counts as negative, like -inf) picks the planes. */
    f4_t inv = f4_inv3d(dx, dy, dz);
    f4_t on = f4_by_sign(inv, dn, up);
    f4_t of = f4_by_sign(inv, up, dn);
    tv->on[0] = f4_splat(on, 0);
    tv->on[1] = f4_splat(on, 1);
    tv->on[2] = f4_splat(on, 2);
    tv->of[0] = f4_splat(of, 0);
    tv->of[1] = f4_splat(of, 1);
    tv->of[2] = f4_splat(of, 2);
    tv->inv[0] = f4_splat(inv, 0);
    tv->inv[1] = f4_splat(inv, 1);
    tv->inv[2] = f4_splat(inv, 2);
    /* Entry / exit plane rows by the signs of d (bit a set: d[a] < 0). */
#define P4(k) ((k) * BVH_W * sizeof(float))
    static const size_t planes[8][6] = {
        {P4(0), P4(1), P4(2), P4(3), P4(4), P4(5)}, {P4(3), P4(1), P4(2), P4(0), P4(4), P4(5)},
        {P4(0), P4(4), P4(2), P4(3), P4(1), P4(5)}, {P4(3), P4(4), P4(2), P4(0), P4(1), P4(5)},
        {P4(0), P4(1), P4(5), P4(3), P4(4), P4(2)}, {P4(3), P4(1), P4(5), P4(0), P4(4), P4(2)},
        {P4(0), P4(4), P4(5), P4(3), P4(1), P4(2)}, {P4(3), P4(4), P4(5), P4(0), P4(1), P4(2)},
    };
#undef P4
    tv->planes = planes[f4_signs(inv) & 7];
    tv->tmin = f4_set1(r->tmin == 0 ? 0.0f : round_down(r->tmin));
}

/* The limit an entry distance is compared with, for best t tbest (a float
 * rounded up). */
static inline float trav_limit(float tbest) { return tbest * BVHW_GROW + FLT_MIN; }

/* Four lanes of a node, from bb (the node's boxes, or 16 bytes on for
 * lanes 4-7): the mask of lanes hit and their entry distances in tn. */
static RF_ALWAYS_INLINE int box_test4(const char *bb, const size_t *pl, const trav_t *tv,
                                      f4_t vbest, float *tn)
{
#define BOX_PLANE(off) f4_load_aligned((const float *)(const void *)(bb + (off)))
    f4_t nx = f4_mul(f4_sub(BOX_PLANE(pl[0]), tv->on[0]), tv->inv[0]);
    f4_t fx = f4_mul(f4_sub(BOX_PLANE(pl[3]), tv->of[0]), tv->inv[0]);
    f4_t ny = f4_mul(f4_sub(BOX_PLANE(pl[1]), tv->on[1]), tv->inv[1]);
    f4_t fy = f4_mul(f4_sub(BOX_PLANE(pl[4]), tv->of[1]), tv->inv[1]);
    f4_t nz = f4_mul(f4_sub(BOX_PLANE(pl[2]), tv->on[2]), tv->inv[2]);
    f4_t fz = f4_mul(f4_sub(BOX_PLANE(pl[5]), tv->of[2]), tv->inv[2]);
#undef BOX_PLANE
    f4_t t0 = f4_max(nz, f4_max(ny, f4_max(nx, tv->tmin)));
    f4_t t1 = f4_min(fz, f4_min(fy, f4_min(fx, vbest)));
    t1 = f4_add(f4_mul(t1, f4_set1(BVHW_GROW)), f4_set1(FLT_MIN));
    f4_store(tn, t0);
    return f4_le_mask(t0, t1);
}

#if defined(__GNUC__)
#define PREFETCH_NODE(p)                                                                    \
    do {                                                                                    \
        for (size_t pf_ = 0; pf_ < sizeof(bvhw_node_t); pf_ += 64)                          \
            __builtin_prefetch((const char *)(p) + pf_);                                    \
    } while (0)
#else
#define PREFETCH_NODE(p) ((void)0)
#endif

/* Index of the lowest set bit of a non-zero lane mask. */
static inline int ctz_mask(int m)
{
#if defined(__GNUC__)
    return __builtin_ctz((unsigned)m);
#else
    int k = 0;
    while (!(m & (1 << k)))
        k++;
    return k;
#endif
}

typedef struct stack_entry {
    uint32_t child; /* node index or first slot */
    uint32_t count; /* slots of a leaf; 0 for a node */
    float tn;       /* entry distance */
} stack_entry_t;

/* The traversal loop, once for the SSE2 baseline and, where GCC can target
 * it, once for AVX2 (bvh_walk.h); bvh_isa() picks one per BVH. */
#define WALK_ISA sse2
#define WALK_AVX2 0
#include "accel/bvh_walk.h"
#undef WALK_ISA
#undef WALK_AVX2

#if RF_BVH_AVX2
#pragma GCC push_options
#pragma GCC target("avx2")
#define WALK_ISA avx2
#define WALK_AVX2 1
#include "accel/bvh_walk.h"
#undef WALK_ISA
#undef WALK_AVX2
#pragma GCC pop_options

static __attribute__((target("avx2"))) bool walk_avx2_any(const bvh_t *b, const scene_t *s,
                                                          const ray_t *r, hit_t *h,
                                                          counters_t *c, const trav_t *tv)
{
    return tv->fast ? walk_avx2(b, s, r, h, c, true, tv, true)
                    : walk_avx2(b, s, r, h, c, true, tv, false);
}

static __attribute__((target("avx2"))) bool walk_avx2_closest(const bvh_t *b, const scene_t *s,
                                                              const ray_t *r, hit_t *h,
                                                              counters_t *c, const trav_t *tv)
{
    return tv->fast ? walk_avx2(b, s, r, h, c, false, tv, true)
                    : walk_avx2(b, s, r, h, c, false, tv, false);
}
#endif

bvh_isa_kind_t bvh_isa(void)
{
#if RF_BVH_AVX2
    const char *v = getenv("RAYFARM_SIMD");
    if (v && strcmp(v, "sse2") == 0)
        return BVH_ISA_SSE2;
    /* GCC's check includes the OS's support of the AVX registers (XCR0) */
    if (__builtin_cpu_supports("avx2"))
        return BVH_ISA_AVX2;
#endif
    return BVH_ISA_SSE2;
}

bvh_isa_kind_t bvh_isa_of(const bvh_t *b) { return b->isa; }

static RF_ALWAYS_INLINE bool traverse(const bvh_t *b, const scene_t *s, const ray_t *r, hit_t *h,
                                     counters_t *c, bool any)
{
    if (b->nnw == 0)
        return false;
    trav_t tv;
    trav_setup(r, &tv);
#if RF_BVH_AVX2
    if (b->isa == BVH_ISA_AVX2)
        return any ? walk_avx2_any(b, s, r, h, c, &tv) : walk_avx2_closest(b, s, r, h, c, &tv);
#endif
    if (tv.fast)
        return any ? walk_sse2(b, s, r, h, c, true, &tv, true)
                   : walk_sse2(b, s, r, h, c, false, &tv, true);
    return any ? walk_sse2(b, s, r, h, c, true, &tv, false)
               : walk_sse2(b, s, r, h, c, false, &tv, false);
}

void bvh_closest(const bvh_t *b, const scene_t *s, const ray_t *r, hit_t *h, counters_t *c)
{
    traverse(b, s, r, h, c, false);
}

bool bvh_any_prim(const bvh_t *b, const scene_t *s, const ray_t *r, uint32_t *prim,
                  counters_t *c)
{
    hit_t h = {r->tmax, PRIM_NONE, 0, 0, INST_NONE};
    bool hit = traverse(b, s, r, &h, c, true);
    *prim = hit ? h.prim : PRIM_NONE;
    return hit;
}

bool bvh_any(const bvh_t *b, const scene_t *s, const ray_t *r, counters_t *c)
{
    uint32_t prim;
    return bvh_any_prim(b, s, r, &prim, c);
}
