/*
 * test_instance.c - instancing (accel/instance.h through accel.h): an
 * instance moved by a transform gives the hits of the same primitives
 * transformed into world space; watertightness, the order of hits across
 * instances, offsets from instance hits and shadow rays hold; a still
 * scene through the frameset renders bit for bit as before.
 *
 * Scenes are built in code (scene_add_*, s->insts filled by hand) and the
 * transforms given explicitly to accel_build_frame(), not through anim.c.
 *
 * Tolerances (instance against world-space copy): the same primitive and
 * the same hit or miss for every ray; t within a relative 1e-9; points
 * within 1e-9 of the scene's extent; unit normals with 1 - dot < 1e-9.
 * The two computations round differently (object-space kernels behind
 * an inverse transform, against kernels on rounded world vertices), by a
 * few ulps of the coordinates; rays aimed at random points meet an edge
 * within that distance with a probability far below 1e-9.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "accel/accel.h"
#include "base/ray.h"
#include "base/stats.h"
#include "base/xform.h"
#include "render/frame.h"
#include "render/render.h"
#include "scene/geom.h"
#include "scene/scene.h"
#include "support/rng.h"
#include "support/scenes.h"

#define REL_T 1e-9
#define REL_P 1e-9
#define NORMAL_TOL 1e-9

/* ---- building -------------------------------------------------------------- */

static uint32_t add_material(scene_t *s)
{
    material_t m = material_default();
    int i = scene_add_material(s, &m, NULL, 0);
    assert_true(i >= 0);
    return (uint32_t)i;
}

static double xf_det(const xform_t *x)
{
    vec3 c[3];
    return xform_cofactors(x, c);
}

/* n through the cofactor matrix of x's linear part (the inverse
 * transpose times det), not normalised: interpolating such normals and
 * normalising gives the transform of the interpolated normal. */
static vec3 cof_normal(const xform_t *x, vec3 n)
{
    vec3 c[3];
    double det = xform_cofactors(x, c);
    vec3 out = v3(v3_dot(c[0], n), v3_dot(c[1], n), v3_dot(c[2], n));
    return det < 0 ? v3_neg(out) : out;
}

/* A closed UV-sphere mesh of n rings: one vertex per pole, rings of 2n
 * shared vertices, vertex normals; its vertices through x (NULL: as they
 * are), the winding reversed when x mirrors so that the facets keep
 * facing out. */
static void add_mesh_ball(scene_t *s, vec3 c, double r, int n, uint32_t m, const xform_t *x)
{
    uint32_t first_tri = s->ntris, base = s->nverts;
    bool flip = x && xf_det(x) < 0;
    /* vertex of ring i (0 and n: the poles), column j */
    for (int i = 0; i <= n; i++)
        for (int j = 0; j < (i == 0 || i == n ? 1 : 2 * n); j++) {
            double th = 3.14159265358979 * i / n, ph = 3.14159265358979 * j / n;
            vec3 nn = i == 0 ? v3(0, 0, 1) : i == n ? v3(0, 0, -1)
                                                    : v3(sin(th) * cos(ph), sin(th) * sin(ph), cos(th));
            vec3 p = v3_add(c, v3_scale(nn, r));
            if (x) {
                p = xform_point(x, p);
                nn = cof_normal(x, nn);
            }
            assert_true(scene_add_vertex(s, p, &nn, NULL, NULL, 0) >= 0);
        }
#define BALL_V(i, j) \
    (base + ((i) == 0 ? 0u : (i) == n ? 1u + (uint32_t)((n - 1) * 2 * n) \
                                      : 1u + (uint32_t)(((i) - 1) * 2 * n + (j) % (2 * n))))
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 2 * n; j++) {
            uint32_t a = BALL_V(i, j), b = BALL_V(i, j + 1);
            uint32_t cc = BALL_V(i + 1, j), d = BALL_V(i + 1, j + 1);
            uint32_t t[2][3] = {{a, cc, d}, {a, d, b}};
            for (int k = 0; k < 2; k++) {
                if ((k == 1 && i == 0) || (k == 0 && i == n - 1))
                    continue; /* the fans at the poles: one triangle per quad */
                if (flip)
                    assert_true(scene_add_tri(s, t[k][0], t[k][2], t[k][1], m, NULL, 0) >= 0);
                else
                    assert_true(scene_add_tri(s, t[k][0], t[k][1], t[k][2], m, NULL, 0) >= 0);
            }
        }
#undef BALL_V
    assert_true(scene_add_object(s, first_tri, 64, "ball", NULL, 0) >= 0);
}

/* Uniform scale factor of a similarity x (rotation times scale). */
static double xf_scale(const xform_t *x)
{
    return cbrt(fabs(xf_det(x)));
}

/* Spheres and cones, through similarity x (NULL: as they are). */
static void add_round_things(scene_t *s, uint32_t m, const xform_t *x)
{
    double k = x ? xf_scale(x) : 1;
    vec3 c[3] = {v3(0, 0, 0), v3(1.5, 0.2, -0.3), v3(-1.2, 0.8, 0.5)};
    double r[3] = {1, 0.4, 0.6};
    for (int i = 0; i < 3; i++)
        assert_true(scene_add_sphere(s, x ? xform_point(x, c[i]) : c[i], r[i] * k, m, NULL, 0) >=
                    0);
    vec3 b[2] = {v3(0, -2, 0), v3(2, 1, 1)}, a[2] = {v3(0, -1, 1.5), v3(2.5, 2, 1)};
    double rb[2] = {0.5, 0.3}, ra[2] = {0.2, 0.3};
    for (int i = 0; i < 2; i++)
        assert_true(scene_add_cone(s, x ? xform_point(x, b[i]) : b[i], rb[i] * k,
                                   x ? xform_point(x, a[i]) : a[i], ra[i] * k, m, NULL, 0) >= 0);
}

/* The static world both scenes share: a floor plane, a sphere, a
 * triangle. */
static void add_static(scene_t *s, uint32_t m, double far)
{
    assert_true(scene_add_plane(s, v3(0, 0, -far), v3(0, 0, 1), m, NULL, 0) >= 0);
    assert_true(scene_add_sphere(s, v3(far * 0.5, far * 0.5, 0), far * 0.1, m, NULL, 0) >= 0);
    int v0 = scene_add_vertex(s, v3(-far, far * 0.7, -far), NULL, NULL, NULL, 0);
    int v1 = scene_add_vertex(s, v3(far, far * 0.7, -far), NULL, NULL, NULL, 0);
    int v2 = scene_add_vertex(s, v3(0, far * 0.7, far), NULL, NULL, NULL, 0);
    assert_true(v0 >= 0 && v1 >= 0 && v2 >= 0);
    assert_true(scene_add_tri(s, (uint32_t)v0, (uint32_t)v1, (uint32_t)v2, m, NULL, 0) >= 0);
}

/* Counts of each kind now: an instance's range starts here. */
typedef struct mark {
    uint32_t n[INST_KINDS];
} mark_t;

static mark_t mark_now(const scene_t *s)
{
    return (mark_t){{s->nspheres, s->ncones, s->ntris}};
}

/* Appends an instance over what was added since m. */
static void add_inst(scene_t *s, const char *name, mark_t m)
{
    mark_t now = mark_now(s);
    inst_t in;
    memset(&in, 0, sizeof in);
    snprintf(in.name, sizeof in.name, "%s", name);
    for (int k = 0; k < INST_KINDS; k++) {
        in.first[k] = m.n[k];
        in.count[k] = now.n[k] - m.n[k];
    }
    inst_t *grown = realloc(s->insts, (s->ninsts + 1) * sizeof *grown);
    assert_non_null(grown);
    s->insts = grown;
    s->insts[s->ninsts++] = in;
    s->cap_insts = s->ninsts;
}

static void commit(scene_t *s)
{
    char err[256] = "";
    int rc = scene_commit(s, err, sizeof err);
    if (rc)
        fail_msg("scene_commit: %s", err);
}

/* The shared structure of s, and a frame at transforms xf. */
static accel_t *shared_of(const scene_t *s)
{
    char err[256] = "";
    accel_t *a = accel_build_shared(s, ACCEL_BVH, err, sizeof err);
    if (!a)
        fail_msg("accel_build_shared: %s", err);
    return a;
}

static accel_t *frame_of(const accel_t *shared, const xform_t *xf)
{
    char err[256] = "";
    accel_t *a = accel_build_frame(shared, xf, err, sizeof err);
    if (!a)
        fail_msg("accel_build_frame: %s", err);
    return a;
}

static accel_t *single_of(const scene_t *s)
{
    char err[256] = "";
    accel_t *a = accel_build(s, ACCEL_BVH, err, sizeof err);
    if (!a)
        fail_msg("accel_build: %s", err);
    return a;
}

/* T R S: scale, then rotate about the axes by the angles, then translate. */
static xform_t make_xf(vec3 t, vec3 deg, vec3 sc)
{
    xform_t x = xform_scale(sc);
    for (int k = 0; k < 3; k++) {
        xform_t r = xform_rotate(k, k == 0 ? deg.x : k == 1 ? deg.y : deg.z);
        x = xform_mul(&r, &x);
    }
    xform_t tr = xform_translate(t);
    return xform_mul(&tr, &x);
}

/* A ray from a random point of the box c +- far towards a random point of
 * the box c +- near (so that most rays meet the object). */
static ray_t aimed_ray(uint64_t *rng, vec3 c, double near, double far)
{
    vec3 o = v3_add(c, v3(rng_range(rng, -far, far), rng_range(rng, -far, far),
                          rng_range(rng, -far, far)));
    vec3 q = v3_add(c, v3(rng_range(rng, -near, near), rng_range(rng, -near, near),
                          rng_range(rng, -near, near)));
    ray_t r = {o, v3_norm(v3_sub(q, o)), 0, INFINITY};
    return r;
}

static void assert_unit_close(vec3 a, vec3 b)
{
    double d = v3_dot(a, b);
    if (!(1 - d < NORMAL_TOL))
        fail_msg("normals (%g %g %g) and (%g %g %g): 1 - dot = %g", a.x, a.y, a.z, b.x, b.y, b.z,
                 1 - d);
}

/* The occluder cache's queries (accel.h) on ray r of a: accel_any_occ()
 * names an occluder (and its instance) that accel_prim_hit() finds;
 * accel_prim_hit() of the closest hit h (NULL: none) gives h bit for bit;
 * and the previous ray's occluder *prev, when accel_prim_hit() finds it
 * on r, means r is blocked. *prev becomes r's occluder. */
static void check_occluder(const accel_t *a, const scene_t *s, const ray_t *r, const hit_t *h,
                           hit_t *prev)
{
    hit_t occ, p;
    bool any = accel_any_occ(a, s, r, &occ, NULL);
    assert_int_equal(any, h != NULL);
    assert_int_equal(occ.prim != PRIM_NONE, any);
    if (any)
        assert_true(accel_prim_hit(a, s, r, occ.prim, occ.inst, &p, NULL));
    if (h) {
        assert_true(accel_prim_hit(a, s, r, h->prim, h->inst, &p, NULL));
        assert_true(p.t == h->t && p.prim == h->prim && p.inst == h->inst);
        assert_true(p.b1 == h->b1 && p.b2 == h->b2);
    }
    if (accel_prim_hit(a, s, r, prev->prim, prev->inst, &p, NULL))
        assert_true(any);
    if (any)
        *prev = occ;
}

/* Rays against instanced scene si (frame a) and its world copy sw (aw):
 * the same hits, surfaces within the tolerances, and accel_any() agreeing
 * with accel_closest() on both. Returns the number of hits. */
static int compare_scenes(const scene_t *si, const accel_t *ai, const scene_t *sw,
                          const accel_t *aw, vec3 c, double near, double far, double extent,
                          int nrays, uint64_t seed)
{
    uint64_t rng = seed;
    int hits = 0;
    hit_t prev_i = {0, PRIM_NONE, 0, 0, INST_NONE}, prev_w = prev_i;
    for (int i = 0; i < nrays; i++) {
        ray_t r = aimed_ray(&rng, c, near, far);
        if (i % 3 == 0) /* also finite intervals (shadow-like rays) */
            r.tmax = rng_range(&rng, 0.1, 2) * far;
        hit_t hi, hw;
        bool bi = accel_closest(ai, si, &r, &hi, NULL);
        bool bw = accel_closest(aw, sw, &r, &hw, NULL);
        if (bi != bw)
            fail_msg("ray %d: instance %s, world %s (t %.17g / %.17g)", i, bi ? "hit" : "miss",
                     bw ? "hit" : "miss", hi.t, hw.t);
        assert_int_equal(accel_any(ai, si, &r, NULL), bi);
        assert_int_equal(accel_any(aw, sw, &r, NULL), bw);
        check_occluder(ai, si, &r, bi ? &hi : NULL, &prev_i);
        check_occluder(aw, sw, &r, bw ? &hw : NULL, &prev_w);
        if (!bi)
            continue;
        hits++;
        if (hi.prim != hw.prim)
            fail_msg("ray %d: prim %#x against %#x (t %.17g / %.17g)", i, (unsigned)hi.prim,
                     (unsigned)hw.prim, hi.t, hw.t);
        assert_true(fabs(hi.t - hw.t) <= REL_T * hw.t);
        assert_int_equal(hw.inst, INST_NONE);
        surface_t fi, fw;
        accel_surface(ai, si, &r, &hi, &fi, true);
        accel_surface(aw, sw, &r, &hw, &fw, true);
        assert_true(v3_len(v3_sub(fi.p, fw.p)) <= REL_P * extent);
        assert_unit_close(fi.ng, fw.ng);
        assert_unit_close(fi.ns, fw.ns);
        assert_int_equal(fi.material, fw.material);
        for (int k = 0; k < 3; k++) {
            double e = k == 0 ? fi.perr.x : k == 1 ? fi.perr.y : fi.perr.z;
            assert_true(e >= 0 && isfinite(e));
        }
    }
    return hits;
}

/* ---- instance against world copy ------------------------------------------- */

static const xform_t *transforms(int *n)
{
    static xform_t x[6];
    x[0] = make_xf(v3(3, -2, 1), v3(0, 0, 0), v3(1, 1, 1));            /* translate */
    x[1] = make_xf(v3(0, 0, 0), v3(30, -47, 112), v3(1, 1, 1));        /* rotate */
    x[2] = make_xf(v3(0, 0, 0), v3(0, 0, 0), v3(2.5, 2.5, 2.5));       /* scale */
    x[3] = make_xf(v3(-4, 7, 2), v3(12, 77, -33), v3(0.7, 0.7, 0.7));  /* all three */
    x[4] = make_xf(v3(1e4, -3e4, 2e4), v3(-5, 19, 81), v3(40, 40, 40)); /* far and large */
    x[5] = make_xf(v3(0.5, 0, 0), v3(0, 0, 45), v3(-1, 1, 1));         /* a mirror */
    *n = 6;
    return x;
}

/* What an instance holds: adds it to s, its primitives through x (NULL:
 * in object space, as an instance stores them). */
typedef void (*add_fn)(scene_t *s, uint32_t m, const xform_t *x);

static void add_ball(scene_t *s, uint32_t m, const xform_t *x)
{
    add_mesh_ball(s, v3(0.2, -0.1, 0.3), 1.3, 12, m, x);
}

#define FAR 100.0 /* size of the static world */

/* The static world and one instance per adds[i], committed. */
static scene_t *instanced_scene(const add_fn *adds, int n)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    add_static(s, m, FAR);
    for (int i = 0; i < n; i++) {
        mark_t mk = mark_now(s);
        adds[i](s, m, NULL);
        add_inst(s, "inst", mk);
    }
    commit(s);
    return s;
}

/* Frame xf of si (its shared structure given) against the world copy:
 * the static world and adds[i] through xf[i]; rays aimed at instance 0.
 * At least min_hits of nrays hit. */
static void check_frame(const scene_t *si, const accel_t *shared, const add_fn *adds, int n,
                        const xform_t *xf, int nrays, int min_hits, uint64_t seed)
{
    scene_t *sw = scene_new();
    assert_non_null(sw);
    uint32_t m = add_material(sw);
    add_static(sw, m, FAR);
    for (int i = 0; i < n; i++)
        adds[i](sw, m, &xf[i]);
    commit(sw);
    accel_t *ai = frame_of(shared, xf), *aw = single_of(sw);
    double k = xf_scale(&xf[0]);
    vec3 c = xform_point(&xf[0], v3(0, 0, 0));
    int hits = compare_scenes(si, ai, sw, aw, c, 2 * k, 8 * k, v3_maxabs(c) + 10 * k + FAR,
                              nrays, seed);
    assert_true(hits >= min_hits);
    accel_destroy(&ai);
    accel_destroy(&aw);
    scene_destroy(&sw);
}

/* One instance of what add adds, at each of the transforms. */
static void check_each(add_fn add, const xform_t *xs, int n, uint64_t seed)
{
    scene_t *si = instanced_scene(&add, 1);
    accel_t *shared = shared_of(si);
    for (int i = 0; i < n; i++)
        check_frame(si, shared, &add, 1, &xs[i], 3000, 1000, seed + (uint64_t)i);
    accel_destroy(&shared);
    scene_destroy(&si);
}

static void test_mesh_matches_world(void **state)
{
    (void)state;
    int n;
    const xform_t *x = transforms(&n);
    check_each(add_ball, x, n, 100);
    /* affine but not a similarity: a non-uniform scale under a rotation */
    xform_t a = make_xf(v3(1, 2, -3), v3(20, 40, 60), v3(0.5, 3, 1.7));
    check_each(add_ball, &a, 1, 7);
}

static void test_round_things_match_world(void **state)
{
    (void)state;
    int n;
    const xform_t *x = transforms(&n);
    check_each(add_round_things, x, n, 200);
}

/* Two instances over one shared structure, frame after frame at other
 * transforms (a frame's top level is all that changes). */
static void test_frames_over_one_shared(void **state)
{
    (void)state;
    int n;
    const xform_t *x = transforms(&n);
    add_fn adds[2] = {add_ball, add_round_things};
    scene_t *si = instanced_scene(adds, 2);
    accel_t *shared = shared_of(si);
    for (int f = 0; f < n; f++) {
        xform_t xf[2] = {x[f], x[(f + 2) % n]};
        check_frame(si, shared, adds, 2, xf, 2000, 500, 300 + (uint64_t)f);
    }
    accel_destroy(&shared);
    scene_destroy(&si);
}

/* ---- watertightness -------------------------------------------------------- */

/* Rays aimed exactly at the world images of the mesh's vertices and at
 * points of its edges, from inside the closed mesh and from outside, never
 * slip through: every one hits the instance. */
static void test_watertight(void **state)
{
    (void)state;
    int n;
    const xform_t *xs = transforms(&n);
    for (int i = 0; i < n; i++) {
        const xform_t *x = &xs[i];
        scene_t *s = scene_new();
        assert_non_null(s);
        uint32_t m = add_material(s);
        mark_t mk = mark_now(s);
        add_mesh_ball(s, v3(0, 0, 0), 1, 9, m, NULL);
        add_inst(s, "ball", mk);
        commit(s);
        accel_t *shared = shared_of(s), *a = frame_of(shared, x);
        uint64_t rng = 400 + (uint64_t)i;
        vec3 centre = xform_point(x, v3(0, 0, 0));
        double k = xf_scale(x);
        int tested = 0;
        for (uint32_t t = 0; t < s->ntris; t++) {
            const tri_t *tr = &s->tris[t];
            for (int e = 0; e < 3; e++) {
                vec3 p = s->pos[tr->v[e]], q = s->pos[tr->v[(e + 1) % 3]];
                if (v3_len(v3_sub(p, q)) == 0)
                    continue; /* the pole's degenerate edges */
                /* the vertex itself, and a point of the edge */
                vec3 targets[2] = {p, v3_add(p, v3_scale(v3_sub(q, p), rng_unit(&rng)))};
                for (int j = 0; j < 2; j++) {
                    vec3 w = xform_point(x, targets[j]);
                    /* from inside (near the centre) */
                    vec3 o_in = v3_add(centre, v3_scale(rng_dir(&rng), 0.3 * k));
                    ray_t r_in = {o_in, v3_norm(v3_sub(w, o_in)), 0, INFINITY};
                    hit_t h;
                    if (!accel_closest(a, s, &r_in, &h, NULL))
                        fail_msg("transform %d: ray from inside to (%g %g %g) slipped through", i,
                                 w.x, w.y, w.z);
                    assert_int_equal(h.inst, 0);
                    assert_true(accel_any(a, s, &r_in, NULL));
                    /* from outside, through the point */
                    vec3 o_out = v3_add(w, v3_scale(rng_dir(&rng), 5 * k));
                    ray_t r_out = {o_out, v3_norm(v3_sub(w, o_out)), 0, INFINITY};
                    /* (only rays that come in well inside the silhouette:
                     * one touching the ball at the vertex alone may miss) */
                    bool enters = v3_dot(v3_norm(v3_sub(o_out, w)), v3_norm(v3_sub(w, centre))) >
                                  0.3;
                    if (enters && !accel_closest(a, s, &r_out, &h, NULL))
                        fail_msg("transform %d: ray from outside to (%g %g %g) slipped through",
                                 i, w.x, w.y, w.z);
                    tested += 2;
                }
            }
        }
        assert_true(tested > 1000);
        accel_destroy(&a);
        accel_destroy(&shared);
        scene_destroy(&s);
    }
}

/* ---- the order across instances ------------------------------------------- */

/* Overlapping objects: ball X, ball Y crossing it, Z an exact copy of X
 * (its own primitives, the same transform: every hit on it ties with X at
 * the same t), W an instance of X's own primitives. Listed in two orders
 * (X Y Z W, and Z W Y X: the copy first), the instances give the same hit
 * for every ray: the same primitive at the same t; Z never wins its ties
 * (higher ids), even listed first, and of X and W the lower-numbered
 * instance does. */
static scene_t *overlap_scene(bool reordered, uint32_t *z_first, uint32_t *z_end)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    mark_t mx = mark_now(s);
    add_mesh_ball(s, v3(0, 0, 0), 1, 8, m, NULL);
    assert_true(scene_add_sphere(s, v3(0.3, 0.3, 0), 0.8, m, NULL, 0) >= 0);
    mark_t my = mark_now(s);
    add_mesh_ball(s, v3(0.6, 0.2, 0.1), 1, 7, m, NULL);
    mark_t mz = mark_now(s);
    add_mesh_ball(s, v3(0, 0, 0), 1, 8, m, NULL);
    assert_true(scene_add_sphere(s, v3(0.3, 0.3, 0), 0.8, m, NULL, 0) >= 0);
    mark_t end = mark_now(s);
    *z_first = mz.n[PRIM_TRI];
    *z_end = end.n[PRIM_TRI];
    /* ranges by hand: X, Y, Z, W = X's */
    inst_t in[4];
    memset(in, 0, sizeof in);
    mark_t from[4] = {mx, my, mz, mx}, to[4] = {my, mz, end, my};
    const char *names[4] = {"X", "Y", "Z", "W"};
    for (int i = 0; i < 4; i++) {
        snprintf(in[i].name, sizeof in[i].name, "%s", names[i]);
        for (int k = 0; k < INST_KINDS; k++) {
            in[i].first[k] = from[i].n[k];
            in[i].count[k] = to[i].n[k] - from[i].n[k];
        }
    }
    s->insts = calloc(4, sizeof *s->insts);
    assert_non_null(s->insts);
    static const int perm[4] = {2, 3, 1, 0};
    for (int i = 0; i < 4; i++)
        s->insts[i] = in[reordered ? perm[i] : i];
    s->ninsts = s->cap_insts = 4;
    commit(s);
    return s;
}

static void test_order_across_instances(void **state)
{
    (void)state;
    uint32_t zf, ze;
    scene_t *sa = overlap_scene(false, &zf, &ze), *sb = overlap_scene(true, &zf, &ze);
    xform_t m = make_xf(v3(2, -1, 5), v3(10, 20, 30), v3(1.5, 1.5, 1.5));
    xform_t xf[4] = {m, m, m, m};
    accel_t *ha = shared_of(sa), *hb = shared_of(sb);
    accel_t *aa = frame_of(ha, xf), *ab = frame_of(hb, xf);
    uint64_t rng = 500;
    int hits = 0, ties = 0;
    for (int i = 0; i < 4000; i++) {
        ray_t r = aimed_ray(&rng, xform_point(&m, v3(0.3, 0.1, 0)), 2, 8);
        hit_t h1, h2;
        bool b1 = accel_closest(aa, sa, &r, &h1, NULL);
        bool b2 = accel_closest(ab, sb, &r, &h2, NULL);
        assert_int_equal(b1, b2);
        if (!b1)
            continue;
        hits++;
        assert_int_equal(h1.prim, h2.prim);
        assert_true(h1.t == h2.t); /* bit for bit */
        assert_true(h1.b1 == h2.b1 && h1.b2 == h2.b2);
        bool on_z = PRIM_KIND(h1.prim) == PRIM_TRI && PRIM_INDEX(h1.prim) >= zf &&
                    PRIM_INDEX(h1.prim) < ze;
        assert_false(on_z);
        assert_false(h1.prim == PRIM_ID(PRIM_SPHERE, 1)); /* Z's sphere */
        /* X's primitives are also W's: X (0) wins in one order, W (1) in
         * the other; Y's are Y's alone (instance 1, then 2) */
        bool on_y = PRIM_KIND(h1.prim) == PRIM_TRI && PRIM_INDEX(h1.prim) < zf &&
                    !(PRIM_INDEX(h1.prim) < sa->insts[1].first[PRIM_TRI]);
        if (on_y) {
            assert_int_equal(h1.inst, 1);
            assert_int_equal(h2.inst, 2);
        } else {
            ties++;
            assert_int_equal(h1.inst, 0);
            assert_int_equal(h2.inst, 1);
        }
        surface_t f1, f2;
        accel_surface(aa, sa, &r, &h1, &f1, true);
        accel_surface(ab, sb, &r, &h2, &f2, true);
        assert_memory_equal(&f1, &f2, sizeof f1);
    }
    assert_true(hits > 2000);
    assert_true(ties > 500);
    accel_destroy(&aa);
    accel_destroy(&ab);
    accel_destroy(&ha);
    accel_destroy(&hb);
    scene_destroy(&sa);
    scene_destroy(&sb);
}

/* ---- offsets from instance hits ------------------------------------------- */

/* Convex closed objects alone in a scene (a mesh ball, a sphere, a
 * truncated cone seen from outside) at a large scale and far from the
 * origin: rays spawned from a hit with ray_spawn() to the outer side
 * never hit anything (a convex object lies on the inner side of its
 * tangent plane) and shadow rays agree; rays to the inner side hit the
 * far side, never the point they left. */
static void acne_case(int what, const xform_t *x, uint64_t seed)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    mark_t mk = mark_now(s);
    if (what == 0)
        add_mesh_ball(s, v3(0.1, 0.2, -0.1), 1, 12, m, NULL);
    else if (what == 1)
        assert_true(scene_add_sphere(s, v3(0.1, 0.2, -0.1), 1, m, NULL, 0) >= 0);
    else
        assert_true(scene_add_cone(s, v3(0, 0, -1), 1, v3(0, 0, 1), 0.4, m, NULL, 0) >= 0);
    add_inst(s, "thing", mk);
    commit(s);
    accel_t *shared = shared_of(s), *a = frame_of(shared, x);
    uint64_t rng = seed;
    double k = xf_scale(x);
    vec3 c = xform_point(x, v3(0, 0, 0));
    int spawned = 0;
    for (int i = 0; i < 3000; i++) {
        ray_t r = aimed_ray(&rng, c, 0.9 * k, 5 * k);
        hit_t h;
        if (!accel_closest(a, s, &r, &h, NULL))
            continue;
        surface_t sf;
        accel_surface(a, s, &r, &h, &sf, false);
        if (v3_dot(r.d, sf.ng) >= 0)
            continue; /* the inside of the open cone */
        for (int j = 0; j < 4; j++) {
            vec3 d = rng_dir(&rng);
            double dn = v3_dot(d, sf.ng);
            if (fabs(dn) < 1e-3)
                continue;
            ray_t out = ray_spawn(sf.p, sf.perr, sf.ng, dn > 0 ? d : v3_neg(d));
            hit_t h2;
            if (accel_closest(a, s, &out, &h2, NULL))
                fail_msg("object %d: outward ray from a hit at (%.17g %.17g %.17g) hit again at "
                         "t %g",
                         what, sf.p.x, sf.p.y, sf.p.z, h2.t);
            assert_false(accel_any(a, s, &out, NULL));
            if (what == 2)
                continue; /* an open cone has no far side to hit */
            ray_t in = ray_spawn(sf.p, sf.perr, sf.ng, dn < 0 ? d : v3_neg(d));
            assert_true(accel_closest(a, s, &in, &h2, NULL));
            if (what == 0)
                assert_true(h2.prim != h.prim); /* a flat facet is not hit twice */
            else
                assert_true(h2.t > 1e-6 * k);
            spawned++;
        }
    }
    if (what != 2)
        assert_true(spawned > 1000);
    accel_destroy(&a);
    accel_destroy(&shared);
    scene_destroy(&s);
}

static void test_no_acne_far_and_large(void **state)
{
    (void)state;
    xform_t xs[4] = {
        make_xf(v3(3e6, -1e6, 2.5e6), v3(13, -71, 29), v3(1e3, 1e3, 1e3)),
        make_xf(v3(-7e7, 4e7, 1e7), v3(88, 3, -45), v3(0.01, 0.01, 0.01)),
        make_xf(v3(1e5, 1e5, 1e5), v3(0, 0, 0), v3(1e5, 1e5, 1e5)),
        make_xf(v3(12345.678, -0.001, 987.6), v3(37, 37, 37), v3(-3, 3, 3)),
    };
    for (int i = 0; i < 4; i++)
        for (int what = 0; what < 3; what++)
            acne_case(what, &xs[i], 600 + (uint64_t)(i * 3 + what));
}

/* ---- errors ---------------------------------------------------------------- */

static void test_errors(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    mark_t mk = mark_now(s);
    add_mesh_ball(s, v3(0, 0, 0), 1, 4, m, NULL);
    add_inst(s, "ball", mk);
    commit(s);
    char err[256] = "";
    /* only the BVH carries instances */
    assert_null(accel_build_shared(s, ACCEL_SPHERES, err, sizeof err));
    assert_non_null(strstr(err, "animated instances need --accel bvh"));
    err[0] = 0;
    assert_null(frameset_new(s, ACCEL_NONE, err, sizeof err));
    assert_non_null(strstr(err, "animated instances need --accel bvh"));
    /* a range beyond the arrays names the instance */
    s->insts[0].count[PRIM_TRI] += 5;
    err[0] = 0;
    assert_null(accel_build_shared(s, ACCEL_BVH, err, sizeof err));
    assert_non_null(strstr(err, "'ball'"));
    assert_non_null(strstr(err, "triangle"));
    s->insts[0].count[PRIM_TRI] -= 5;
    /* a frame needs the shared structure */
    accel_t *single = single_of(s);
    xform_t id = xform_identity();
    assert_null(accel_build_frame(single, &id, err, sizeof err));
    accel_destroy(&single);
    /* a singular transform leaves the instance out of the frame */
    accel_t *shared = shared_of(s);
    xform_t flat = xform_scale(v3(1, 0, 1));
    accel_t *a = frame_of(shared, &flat);
    ray_t r = {v3(0, -5, 0), v3(0, 1, 0), 0, INFINITY};
    hit_t h;
    assert_false(accel_closest(a, s, &r, &h, NULL));
    accel_destroy(&a);
    a = frame_of(shared, &id);
    assert_true(accel_closest(a, s, &r, &h, NULL));
    assert_int_equal(h.inst, 0);
    accel_destroy(&a);
    accel_destroy(&shared);
    scene_destroy(&s);
}

/* ---- the frameset ---------------------------------------------------------- */

static float *render_with(const scene_t *s, const accel_t *a, counters_t *c)
{
    char err[256] = "";
    render_settings_t rs;
    render_settings_default(&rs);
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    float *img = calloc((size_t)rs.width * rs.height * 3, sizeof *img);
    assert_non_null(img);
    memset(c, 0, sizeof *c);
    assert_int_equal(render_image(s, a, &rs, 2, 0, img, c, NULL, NULL), 0);
    return img;
}

/* Frames 0 .. nframes-1 of s through a frameset, the last one rendered;
 * each frame's structure is the shared one for a scene without
 * instances, a new top level (with a build time) for one with them. */
static float *render_frames(const scene_t *s, int nframes, counters_t *c)
{
    char err[256] = "";
    frameset_t *fs = frameset_new(s, ACCEL_BVH, err, sizeof err);
    if (!fs)
        fail_msg("frameset_new: %s", err);
    const scene_t *fsc = NULL;
    const accel_t *fa = NULL;
    for (int f = 0; f < nframes; f++) {
        assert_int_equal(frameset_frame(fs, f, &fsc, &fa, err, sizeof err), 0);
        assert_int_equal(fa == frameset_base(fs), s->ninsts == 0);
        assert_int_equal(frameset_top_build_s(fs) > 0, s->ninsts > 0);
    }
    float *img = render_with(fsc, fa, c);
    frameset_destroy(&fs);
    assert_null(fs);
    return img;
}

/* A still scene through the frameset: the image of render_image() over
 * accel_build(), bit for bit, and the same counters. */
static void test_frameset_still_bit_identical(void **state)
{
    (void)state;
    scene_t *s = test_scene_all_effects(96, 72);
    commit(s);
    accel_t *a = single_of(s);
    counters_t c1, c2;
    float *img1 = render_with(s, a, &c1);
    float *img2 = render_frames(s, 2, &c2);
    assert_memory_equal(img1, img2, (size_t)96 * 72 * 3 * sizeof *img1);
    assert_memory_equal(&c1, &c2, sizeof c1);
    free(img1);
    free(img2);
    accel_destroy(&a);
    scene_destroy(&s);
}

/* The same scene with a mesh ball and a sphere made instances (at the
 * identity, what the frames of a still animation give): the frameset's
 * two-level render matches the single-level one but for the offsets of
 * secondary rays (wider bounds from the transform), so nearly every pixel
 * is the same and none is far off. */
static void test_frameset_instanced(void **state)
{
    (void)state;
    scene_t *s = test_scene_all_effects(96, 72);
    mark_t mk = mark_now(s);
    add_mesh_ball(s, v3(-1.2, 0.5, 0.6), 0.5, 10, 0, NULL);
    assert_true(scene_add_sphere(s, v3(1.3, 0.8, 0.4), 0.4, 0, NULL, 0) >= 0);
    add_inst(s, "moved", mk);
    commit(s);
    accel_t *a = single_of(s);
    counters_t c1, c2;
    float *img1 = render_with(s, a, &c1);
    float *img2 = render_frames(s, 2, &c2); /* the second replaces the first's top level */
    size_t n = (size_t)96 * 72 * 3, off = 0;
    for (size_t i = 0; i < n; i++) {
        double d = fabs((double)img1[i] - img2[i]);
        assert_true(d < 0.25);
        off += d > 1.0 / 255;
    }
    assert_true(off * 200 < n); /* under half a percent of the samples */
    assert_int_equal(c1.primary, c2.primary);
    assert_int_equal(c1.eye_hits, c2.eye_hits);
    free(img1);
    free(img2);
    accel_destroy(&a);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mesh_matches_world),
        cmocka_unit_test(test_round_things_match_world),
        cmocka_unit_test(test_frames_over_one_shared),
        cmocka_unit_test(test_watertight),
        cmocka_unit_test(test_order_across_instances),
        cmocka_unit_test(test_no_acne_far_and_large),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_frameset_still_bit_identical),
        cmocka_unit_test(test_frameset_instanced),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
