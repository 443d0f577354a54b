/* test_accel.c - every acceleration scheme returns the brute-force hit. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "accel/accel.h"
#include "accel/bvh.h"
#include "base/stats.h"
#include "scene/geom.h"
#include "scene/scene.h"
#include "support/rng.h"

/* ---- helpers ------------------------------------------------------------ */


/* A direction that is often axis parallel, with +0 and -0 components. */
static vec3 rng_dir_axes(uint64_t *s)
{
    uint64_t k = rng_next(s) % 4;
    if (k == 0)
        return rng_dir(s);
    double c[3];
    for (int i = 0; i < 3; i++)
        c[i] = rng_next(s) & 1 ? 0.0 : -0.0;
    int axis = (int)(rng_next(s) % 3);
    c[axis] = rng_next(s) & 1 ? 1 : -1;
    if (k == 1) { /* two non-zero components */
        int b = (axis + 1 + (int)(rng_next(s) % 2)) % 3;
        c[b] = rng_range(s, -1, 1);
    }
    return v3_norm(v3(c[0], c[1], c[2]));
}

static uint32_t add_material(scene_t *s)
{
    material_t m = material_default();
    int i = scene_add_material(s, &m, NULL, 0);
    assert_true(i >= 0);
    return (uint32_t)i;
}

static void add_tri(scene_t *s, vec3 a, vec3 b, vec3 c, uint32_t m)
{
    int i0 = scene_add_vertex(s, a, NULL, NULL, NULL, 0);
    int i1 = scene_add_vertex(s, b, NULL, NULL, NULL, 0);
    int i2 = scene_add_vertex(s, c, NULL, NULL, NULL, 0);
    assert_true(i0 >= 0 && i1 >= 0 && i2 >= 0);
    assert_true(scene_add_tri(s, (uint32_t)i0, (uint32_t)i1, (uint32_t)i2, m, NULL, 0) >= 0);
}

/* A closed UV sphere mesh with shared vertices (one object, groups of
 * group triangles). */
static void add_mesh_sphere(scene_t *s, vec3 c, double r, int n, uint32_t group, uint32_t m)
{
    uint32_t first_tri = s->ntris, base = s->nverts;
    for (int i = 0; i <= n; i++)
        for (int j = 0; j < 2 * n; j++) {
            double th = 3.14159265358979 * i / n, ph = 3.14159265358979 * j / n;
            vec3 p = v3_add(c, v3_scale(v3(sin(th) * cos(ph), sin(th) * sin(ph), cos(th)), r));
            vec3 nn = v3(sin(th) * cos(ph), sin(th) * sin(ph), cos(th));
            assert_true(scene_add_vertex(s, p, &nn, NULL, NULL, 0) >= 0);
        }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 2 * n; j++) {
            uint32_t a = base + (uint32_t)(i * 2 * n + j);
            uint32_t b = base + (uint32_t)(i * 2 * n + (j + 1) % (2 * n));
            uint32_t cc = a + (uint32_t)(2 * n), d = b + (uint32_t)(2 * n);
            assert_true(scene_add_tri(s, a, cc, d, m, NULL, 0) >= 0);
            assert_true(scene_add_tri(s, a, d, b, m, NULL, 0) >= 0);
        }
    assert_true(scene_add_object(s, first_tri, group, "ball", NULL, 0) >= 0);
}

/* Random spheres, cones, loose triangles, two meshes and a plane, in the
 * cube [-10, 10]^3. */
static scene_t *random_scene(uint64_t seed, int nsph, int ncone, int ntri)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    for (int i = 0; i < nsph; i++) {
        vec3 c = v3(rng_range(&seed, -10, 10), rng_range(&seed, -10, 10), rng_range(&seed, -10, 10));
        assert_true(scene_add_sphere(s, c, rng_range(&seed, 0.05, 1), m, NULL, 0) >= 0);
    }
    for (int i = 0; i < ncone; i++) {
        vec3 b = v3(rng_range(&seed, -10, 10), rng_range(&seed, -10, 10), rng_range(&seed, -10, 10));
        vec3 a = v3_add(b, v3_scale(rng_dir(&seed), rng_range(&seed, 0.2, 2)));
        double rb = rng_range(&seed, 0, 0.8), ra = i % 3 == 0 ? rb : rng_range(&seed, 0, 0.8);
        if (rb == 0 && ra == 0)
            ra = 0.5;
        assert_true(scene_add_cone(s, b, rb, a, ra, m, NULL, 0) >= 0);
    }
    for (int i = 0; i < ntri; i++) {
        vec3 c = v3(rng_range(&seed, -10, 10), rng_range(&seed, -10, 10), rng_range(&seed, -10, 10));
        double size = rng_range(&seed, 0.05, 2);
        add_tri(s, v3_add(c, v3_scale(rng_dir(&seed), size)),
                v3_add(c, v3_scale(rng_dir(&seed), size)), v3_add(c, v3_scale(rng_dir(&seed), size)),
                m);
    }
    add_mesh_sphere(s, v3(3, -2, 1), 2.5, 12, 24, m);
    add_mesh_sphere(s, v3(-4, 5, -3), 1.5, 8, 32, m);
    assert_true(scene_add_plane(s, v3(0, 0, -9.5), v3(0.1, 0.2, 1), m, NULL, 0) >= 0);
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    return s;
}

static ray_t random_ray(uint64_t *seed)
{
    ray_t r;
    r.o = v3(rng_range(seed, -12, 12), rng_range(seed, -12, 12), rng_range(seed, -12, 12));
    r.d = rng_dir_axes(seed);
    r.tmin = 0;
    r.tmax = rng_next(seed) % 4 == 0 ? rng_range(seed, 0, 20) : INFINITY;
    return r;
}

static bool same_hit(const hit_t *a, const hit_t *b)
{
    if (a->prim != b->prim)
        return false;
    if (a->prim == PRIM_NONE)
        return true;
    return a->t == b->t && a->b1 == b->b1 && a->b2 == b->b2;
}

static accel_t *build(const scene_t *s, enum accel_kind k)
{
    char err[256] = "";
    accel_t *a = accel_build(s, k, err, sizeof err);
    assert_non_null(a);
    return a;
}

/* ---- closest hit: every scheme == brute force --------------------------- */

static void test_bvh_equals_brute_force(void **state)
{
    (void)state;
    scene_t *s = random_scene(1, 150, 60, 600);
    accel_t *none = build(s, ACCEL_NONE), *bvh = build(s, ACCEL_BVH);
    uint64_t seed = 2;
    counters_t cn, cb;
    memset(&cn, 0, sizeof cn);
    memset(&cb, 0, sizeof cb);
    long hits = 0, mismatches = 0, axis_rays = 0;
    for (int i = 0; i < 100000; i++) {
        ray_t r = random_ray(&seed);
        axis_rays += r.d.x == 0 || r.d.y == 0 || r.d.z == 0;
        hit_t hn, hb;
        bool a = accel_closest(none, s, &r, &hn, &cn);
        bool b = accel_closest(bvh, s, &r, &hb, &cb);
        assert_false(isnan(hb.t));
        mismatches += a != b || !same_hit(&hn, &hb);
        hits += a;
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 10000 && hits < 95000);
    assert_true(axis_rays > 50000);
    /* The BVH tests far fewer primitives and counts its box tests. */
    assert_true(cb.tests_bound > 0 && cn.tests_bound == 0);
    assert_true(cb.tests_tri * 10 < cn.tests_tri);
    assert_true(cb.tests_sphere > 0 && cb.tests_cone > 0 && cb.tests_plane == cn.tests_plane);
    accel_destroy(&none);
    accel_destroy(&bvh);
    assert_null(bvh);
    scene_destroy(&s);
}

static void test_spheres_equal_brute_force(void **state)
{
    (void)state;
    scene_t *s = random_scene(3, 40, 20, 200);
    accel_t *none = build(s, ACCEL_NONE), *one = build(s, ACCEL_SPHERE),
            *hier = build(s, ACCEL_SPHERES);
    uint64_t seed = 4;
    counters_t c1, c2;
    memset(&c1, 0, sizeof c1);
    memset(&c2, 0, sizeof c2);
    long mismatches = 0, hits = 0;
    for (int i = 0; i < 50000; i++) {
        ray_t r = random_ray(&seed);
        hit_t hn, h1, h2;
        bool a = accel_closest(none, s, &r, &hn, NULL);
        bool b = accel_closest(one, s, &r, &h1, &c1);
        bool c = accel_closest(hier, s, &r, &h2, &c2);
        mismatches += a != b || a != c || !same_hit(&hn, &h1) || !same_hit(&hn, &h2);
        hits += a;
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 1000);
    assert_true(c1.tests_bound > 0 && c2.tests_bound > c1.tests_bound);
    assert_true(c2.tests_tri < c1.tests_tri);
    const accel_info_t *i1 = accel_info(one), *i2 = accel_info(hier);
    assert_int_equal(i1->kind, ACCEL_SPHERE);
    assert_int_equal(i1->nodes, 2);
    /* n = 12 sphere: 576 triangles in groups of 24; n = 8: 256 in 32s. */
    assert_int_equal(i2->nodes, 2 + 24 + 8);
    accel_destroy(&none);
    accel_destroy(&one);
    accel_destroy(&hier);
    scene_destroy(&s);
}

/* ---- cones: the BVH's precomputed axis terms ------------------------------ */

/* A point of cone c at height fraction u and angle phi. */
static vec3 cone_point(const cone_t *c, double u, double phi)
{
    vec3 ax = v3_sub(c->apex, c->base), w = v3_norm(ax), tu, tv;
    v3_frame(w, &tu, &tv);
    double rad = c->rb + (c->ra - c->rb) * u;
    vec3 radial = v3_add(v3_scale(tu, cos(phi)), v3_scale(tv, sin(phi)));
    return v3_add(v3_madd(c->base, ax, u), v3_scale(radial, rad));
}

/* The BVH tests cones on the axis terms it keeps in its leaves
 * (geom_cone_axis(), computed at build): every hit must be geom_cone()'s
 * on the scene's cone, bit for bit, for cones of every shape and scale
 * (cylinders, pointed either way, axis-aligned and tilted, radii from
 * 1e-3 to 10, centres out to 1e3) and rays aimed at them, along their
 * axes, and leaving their surfaces (the origin-on-the-surface rule). */
static void test_bvh_cones_equal_geom_cone(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    uint64_t seed = 61;
    for (int i = 0; i < 400; i++) {
        double scale = i % 4 == 0 ? 1e-3 : i % 4 == 1 ? 10 : 1;
        double far = i % 5 == 0 ? 1e3 : 20;
        vec3 b = v3(rng_range(&seed, -far, far), rng_range(&seed, -far, far),
                    rng_range(&seed, -far, far));
        vec3 d = i % 3 == 0 ? v3(0, 0, i % 2 ? 1 : -1) : rng_dir(&seed);
        vec3 a = v3_add(b, v3_scale(d, scale * rng_range(&seed, 0.5, 4)));
        double rb = scale * rng_range(&seed, 0, 1), ra = scale * rng_range(&seed, 0, 1);
        if (i % 7 == 0)
            ra = rb; /* cylinder */
        else if (i % 7 == 1)
            ra = 0; /* pointed */
        else if (i % 7 == 2)
            rb = 0; /* pointed at the base */
        if (rb == 0 && ra == 0)
            ra = scale;
        assert_true(scene_add_cone(s, b, rb, a, ra, m, NULL, 0) >= 0);
    }
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    accel_t *none = build(s, ACCEL_NONE), *bvh = build(s, ACCEL_BVH);
    counters_t cn, cb;
    memset(&cn, 0, sizeof cn);
    memset(&cb, 0, sizeof cb);
    long hits = 0, mismatches = 0, from_surface = 0;
    for (int i = 0; i < 60000; i++) {
        const cone_t *c = &s->cones[rng_next(&seed) % s->ncones];
        vec3 target = cone_point(c, rng_range(&seed, -0.1, 1.1), rng_range(&seed, 0, 6.3));
        ray_t r;
        r.tmin = 0;
        r.tmax = INFINITY;
        int kind = (int)(rng_next(&seed) % 4);
        if (kind == 0) { /* leaving the surface */
            r.o = target;
            r.d = rng_dir(&seed);
            from_surface++;
        } else if (kind == 1) { /* along the axis */
            vec3 w = v3_norm(v3_sub(c->apex, c->base));
            r.o = v3_madd(c->base, w, -rng_range(&seed, 0.1, 5));
            r.o = v3_add(r.o, v3_scale(rng_dir(&seed), c->rb * rng_range(&seed, 0, 1.2)));
            r.d = w;
        } else { /* aimed from outside */
            r.o = v3_madd(target, rng_dir(&seed), rng_range(&seed, 0.01, 50));
            r.d = v3_norm(v3_sub(target, r.o));
        }
        hit_t hn, hb;
        bool a = accel_closest(none, s, &r, &hn, &cn);
        bool b = accel_closest(bvh, s, &r, &hb, &cb);
        mismatches += a != b || !same_hit(&hn, &hb);
        mismatches += accel_any(bvh, s, &r, NULL) != a;
        hits += a;
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 30000 && hits < 59000);
    assert_true(from_surface > 10000);
    /* the BVH ran its own cone tests, far fewer of them */
    assert_true(cb.tests_cone > 0 && cb.tests_cone * 10 < cn.tests_cone);
    accel_destroy(&none);
    accel_destroy(&bvh);
    scene_destroy(&s);
}

/* ---- any hit ------------------------------------------------------------ */

static void test_any_agrees_with_closest(void **state)
{
    (void)state;
    scene_t *s = random_scene(5, 100, 30, 400);
    enum accel_kind kinds[] = {ACCEL_NONE, ACCEL_SPHERE, ACCEL_SPHERES, ACCEL_BVH};
    for (int k = 0; k < 4; k++) {
        accel_t *a = build(s, kinds[k]);
        uint64_t seed = 6;
        long disagree = 0, occluded = 0;
        counters_t ca, cc;
        memset(&ca, 0, sizeof ca);
        memset(&cc, 0, sizeof cc);
        for (int i = 0; i < 20000; i++) {
            ray_t r = random_ray(&seed);
            r.tmax = rng_range(&seed, 0.5, 25); /* shadow rays are bounded */
            hit_t h;
            bool c = accel_closest(a, s, &r, &h, &cc);
            bool any = accel_any(a, s, &r, &ca);
            disagree += c != any;
            occluded += any;
        }
        assert_int_equal(disagree, 0);
        assert_true(occluded > 1000 && occluded < 19000);
        /* Early exit: never more work than the closest hit. */
        assert_true(counters_tests(&ca) <= counters_tests(&cc));
        accel_destroy(&a);
    }
    scene_destroy(&s);
}

/* The occluder cache's queries (accel.h): accel_any_occ() answers as
 * accel_any() and names a primitive that accel_prim_hit() finds on the
 * ray; accel_prim_hit() of the closest hit's primitive reports that hit
 * bit for bit; and any primitive accel_prim_hit() finds on a ray (here the
 * previous ray's occluder, as the cache tries it) means accel_any() is
 * true. */
static void test_occluder_queries(void **state)
{
    (void)state;
    scene_t *s = random_scene(5, 100, 30, 400);
    enum accel_kind kinds[] = {ACCEL_NONE, ACCEL_SPHERE, ACCEL_SPHERES, ACCEL_BVH};
    for (int k = 0; k < 4; k++) {
        accel_t *a = build(s, kinds[k]);
        uint64_t seed = 7;
        long cached_hits = 0;
        hit_t prev = {0, PRIM_NONE, 0, 0, INST_NONE};
        for (int i = 0; i < 20000; i++) {
            ray_t r = random_ray(&seed);
            r.tmax = rng_range(&seed, 0.5, 25);
            hit_t occ, h, p;
            bool any = accel_any_occ(a, s, &r, &occ, NULL);
            assert_int_equal(any, accel_any(a, s, &r, NULL));
            assert_int_equal(occ.prim != PRIM_NONE, any);
            assert_int_equal(occ.inst, INST_NONE);
            if (any)
                assert_true(accel_prim_hit(a, s, &r, occ.prim, occ.inst, &p, NULL));
            if (accel_closest(a, s, &r, &h, NULL)) {
                assert_true(accel_prim_hit(a, s, &r, h.prim, h.inst, &p, NULL));
                assert_true(p.t == h.t && p.prim == h.prim && p.inst == h.inst);
                assert_true(p.b1 == h.b1 && p.b2 == h.b2);
            }
            if (accel_prim_hit(a, s, &r, prev.prim, prev.inst, &p, NULL)) {
                assert_true(any);
                assert_true(p.t > r.tmin && p.t < r.tmax);
                cached_hits++;
            }
            if (any)
                prev = occ;
        }
        assert_true(cached_hits > 100);
        assert_false(accel_prim_hit(a, s, &(ray_t){v3(0, 0, 0), v3(0, 0, 0), 0, 1},
                                    PRIM_ID(PRIM_SPHERE, 0), INST_NONE, &prev, NULL));
        assert_false(accel_prim_hit(a, s, &(ray_t){v3(0, 0, 0), v3(1, 0, 0), 0, 1}, PRIM_NONE,
                                    INST_NONE, &prev, NULL));
        accel_destroy(&a);
    }
    scene_destroy(&s);
}

/* ---- slab test: zero and -0 components, rays in box faces --------------- */

/* Axis-aligned unit cubes of triangles on integer coordinates, spheres
 * tangent to integer planes; rays start on integer planes and run along
 * axes (components +0 and -0) or in face planes. A slab test computing
 * 0 * inf = NaN without care either drops these boxes (missing hits) or
 * propagates NaN into the entry distance. */
static void test_slab_zero_components(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    for (int x = -2; x <= 2; x += 2)
        for (int y = -2; y <= 2; y += 2)
            for (int z = -2; z <= 2; z += 2) {
                vec3 o = v3(x, y, z);
                vec3 e[3] = {v3(1, 0, 0), v3(0, 1, 0), v3(0, 0, 1)};
                for (int a = 0; a < 3; a++) {
                    vec3 u = e[(a + 1) % 3], v = e[(a + 2) % 3];
                    for (int side = 0; side < 2; side++) {
                        vec3 b = side ? v3_add(o, e[a]) : o;
                        add_tri(s, b, v3_add(b, u), v3_add(v3_add(b, u), v), m);
                        add_tri(s, b, v3_add(v3_add(b, u), v), v3_add(b, v), m);
                    }
                }
                assert_true(scene_add_sphere(s, v3(x + 0.5, y + 0.5, z + 1.5), 0.5, m, NULL, 0) >=
                            0);
            }
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    accel_t *none = build(s, ACCEL_NONE), *bvh = build(s, ACCEL_BVH);
    uint64_t seed = 11;
    long mismatches = 0, hits = 0;
    for (int i = 0; i < 100000; i++) {
        ray_t r;
        /* Origins on the lattice of face planes (halves included). */
        r.o = v3((double)((int)(rng_next(&seed) % 13) - 6) * 0.5,
                 (double)((int)(rng_next(&seed) % 13) - 6) * 0.5,
                 (double)((int)(rng_next(&seed) % 13) - 6) * 0.5);
        double c[3];
        for (int k = 0; k < 3; k++) {
            uint64_t q = rng_next(&seed) % 5;
            c[k] = q == 0 ? 0.0 : q == 1 ? -0.0 : q == 2 ? 1 : q == 3 ? -1 : rng_range(&seed, -1, 1);
        }
        if (c[0] == 0 && c[1] == 0 && c[2] == 0)
            c[rng_next(&seed) % 3] = -1;
        r.d = v3_norm(v3(c[0], c[1], c[2]));
        r.tmin = 0;
        r.tmax = INFINITY;
        hit_t hn, hb;
        bool a = accel_closest(none, s, &r, &hn, NULL);
        bool b = accel_closest(bvh, s, &r, &hb, NULL);
        assert_false(isnan(hb.t) || isnan(hb.b1) || isnan(hb.b2));
        mismatches += a != b || !same_hit(&hn, &hb);
        mismatches += accel_any(bvh, s, &r, NULL) != a;
        hits += a;
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 20000);
    accel_destroy(&none);
    accel_destroy(&bvh);
    scene_destroy(&s);
}

/* The slab test itself on a box with exact float faces: rays starting in
 * face planes and on edges, with +0 and -0 direction components. Naive
 * code computes (lo - o) * (1 / 0) = 0 * inf = NaN there, and then either
 * rejects the box (min/max that propagate NaN) or returns a NaN entry
 * distance. The reference treats a zero component exactly: inside the slab
 * (faces included) or not. */
static void test_slab_faces_direct(void **state)
{
    (void)state;
    const float box[6] = {0, 0, 0, 1, 2, 1};
    const double lo[3] = {0, 0, 0}, hi[3] = {1, 2, 1};
    const double oc[] = {-1, 0, 0.5, 1, 2, 3};
    const double dc[] = {0.0, -0.0, 1, -1, 0.25, -0.75};
    long checked = 0, face_hits = 0;
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++)
            for (int c = 0; c < 6; c++)
                for (int i = 0; i < 6; i++)
                    for (int j = 0; j < 6; j++)
                        for (int k = 0; k < 6; k++) {
                            double o[3] = {oc[a], oc[b], oc[c]}, d[3] = {dc[i], dc[j], dc[k]};
                            if (d[0] == 0 && d[1] == 0 && d[2] == 0)
                                continue;
                            ray_t r = {v3(o[0], o[1], o[2]), v3(d[0], d[1], d[2]), 0, INFINITY};
                            for (int lim = 0; lim < 2; lim++) {
                                double tfar = lim ? 1.5 : INFINITY;
                                long double t0 = 0, t1 = tfar;
                                for (int q = 0; q < 3; q++) {
                                    if (d[q] == 0) {
                                        if (o[q] < lo[q] || o[q] > hi[q])
                                            t0 = INFINITY;
                                        continue;
                                    }
                                    long double u = (lo[q] - o[q]) / (long double)d[q];
                                    long double v = (hi[q] - o[q]) / (long double)d[q];
                                    if (u > v) {
                                        long double w = u;
                                        u = v;
                                        v = w;
                                    }
                                    t0 = u > t0 ? u : t0;
                                    t1 = v < t1 ? v : t1;
                                }
                                bool ref = t0 <= t1;
                                double tn = NAN;
                                bool hit = bvh_box_hit(box, &r, tfar, &tn);
                                assert_false(isnan(tn));
                                assert_int_equal(hit, ref);
                                if (hit)
                                    assert_true(fabsl((long double)tn - t0) <= 1e-12L * (1 + t0));
                                bool on_face = false;
                                for (int q = 0; q < 3; q++)
                                    on_face = on_face || (d[q] == 0 && (o[q] == lo[q] || o[q] == hi[q]));
                                face_hits += on_face && hit;
                                checked++;
                            }
                        }
    assert_true(checked > 80000);
    assert_true(face_hits > 1000);
}

/* ---- determinism: the tree does not depend on insertion order ----------- */

static void test_bvh_order_independent(void **state)
{
    (void)state;
    enum { N = 3000 };
    uint64_t seed = 21;
    vec3 (*tv)[3] = malloc(N * sizeof *tv);
    int *perm = malloc(N * sizeof *perm);
    assert_non_null(tv);
    assert_non_null(perm);
    for (int i = 0; i < N; i++) {
        vec3 c = v3(rng_range(&seed, -10, 10), rng_range(&seed, -10, 10), rng_range(&seed, -10, 10));
        for (int k = 0; k < 3; k++)
            tv[i][k] = v3_add(c, v3_scale(rng_dir(&seed), 0.5));
        perm[i] = i;
    }
    for (int i = N - 1; i > 0; i--) {
        int j = (int)(rng_next(&seed) % (uint64_t)(i + 1)), t = perm[i];
        perm[i] = perm[j];
        perm[j] = t;
    }
    scene_t *sa = scene_new(), *sb = scene_new();
    assert_non_null(sa);
    assert_non_null(sb);
    uint32_t ma = add_material(sa), mb = add_material(sb);
    for (int i = 0; i < N; i++) {
        add_tri(sa, tv[i][0], tv[i][1], tv[i][2], ma);
        add_tri(sb, tv[perm[i]][0], tv[perm[i]][1], tv[perm[i]][2], mb);
    }
    char err[256];
    assert_int_equal(scene_commit(sa, err, sizeof err), 0);
    assert_int_equal(scene_commit(sb, err, sizeof err), 0);
    accel_t *a = build(sa, ACCEL_BVH), *b = build(sb, ACCEL_BVH);
    const accel_info_t *ia = accel_info(a), *ib = accel_info(b);
    assert_int_equal(ia->nodes, ib->nodes);
    assert_int_equal(ia->leaves, ib->leaves);
    assert_int_equal(ia->depth, ib->depth);
    assert_true(ia->sah_cost == ib->sah_cost);
    long mismatches = 0;
    counters_t ca, cb;
    memset(&ca, 0, sizeof ca);
    memset(&cb, 0, sizeof cb);
    for (int i = 0; i < 20000; i++) {
        ray_t r = random_ray(&seed);
        hit_t ha, hb;
        bool x = accel_closest(a, sa, &r, &ha, &ca);
        bool y = accel_closest(b, sb, &r, &hb, &cb);
        if (x != y)
            mismatches++;
        else if (x && (ha.t != hb.t || (int)PRIM_INDEX(ha.prim) != perm[PRIM_INDEX(hb.prim)]))
            mismatches++;
    }
    assert_int_equal(mismatches, 0);
    /* Same tree, same traversal: the same amount of work. */
    assert_int_equal(ca.tests_bound, cb.tests_bound);
    assert_int_equal(ca.tests_tri, cb.tests_tri);
    accel_destroy(&a);
    accel_destroy(&b);
    scene_destroy(&sa);
    scene_destroy(&sb);
    free(tv);
    free(perm);
}

/* A build large enough to run its top subtrees in threads (>= 16384
 * primitives) gives the same tree as the serial build: the same info, and
 * for every ray the same hit after the same number of box tests. */
/* ---- the traversal's SSE2 and AVX2 copies: the same bits -------------- */

/* Closest and any hit of b on r from scratch, with counters. */
static bool bvh_trace(const bvh_t *b, const scene_t *s, const ray_t *r, hit_t *h, counters_t *c,
                      bool *any)
{
    h->t = r->tmax;
    h->prim = PRIM_NONE;
    h->b1 = h->b2 = 0;
    h->inst = INST_NONE;
    bvh_closest(b, s, r, h, c);
    *any = bvh_any(b, s, r, c);
    return h->prim != PRIM_NONE;
}

/* The BVH built with RAYFARM_SIMD=sse2 (the baseline copy of the
 * traversal) and without (AVX2 where the CPU has it) gives the same hits,
 * bit for bit, and the same counters, on scenes whose leaves are
 * triangles only or spheres only (traced in SIMD pairs), mixed, or many
 * coincident triangles or spheres (ties at the same t); both agree with
 * brute force, and their any hits name the same primitive, one that hits. */
static void test_bvh_isa_paths_identical(void **state)
{
    (void)state;
    char err[256];
    /* the default copy needs RAYFARM_SIMD unset (it is put back after) */
    const char *was = getenv("RAYFARM_SIMD");
    char saved[64] = "";
    if (was)
        snprintf(saved, sizeof saved, "%s", was);
    assert_int_equal(unsetenv("RAYFARM_SIMD"), 0);
    for (int sc = 0; sc < 6; sc++) {
        scene_t *s;
        if (sc == 0) {
            s = random_scene(21, 150, 60, 600);
        } else if (sc == 1) {
            s = random_scene(22, 0, 0, 3000);
        } else if (sc == 3) {
            s = random_scene(25, 3000, 0, 0);
        } else if (sc == 4) {
            s = random_scene(26, 400, 400, 0); /* leaves of spheres, of cones, mixed */
        } else if (sc == 5) {
            /* shells-like: overlapping spheres (leaves of several), some
             * the same sphere two to four times (ties at the same t) */
            s = scene_new();
            assert_non_null(s);
            uint32_t m = add_material(s);
            uint64_t seed = 27;
            for (int i = 0; i < 500; i++) {
                vec3 c = v3(rng_range(&seed, -2, 2), rng_range(&seed, -2, 2),
                            rng_range(&seed, -2, 2));
                double rad = rng_range(&seed, 0.2, 1.5);
                for (int k = 0; k < (i % 5 == 0 ? 2 + (int)(rng_next(&seed) % 3) : 1); k++)
                    assert_true(scene_add_sphere(s, c, rad, m, NULL, 0) >= 0);
            }
            assert_int_equal(scene_commit(s, err, sizeof err), 0);
        } else {
            s = scene_new();
            assert_non_null(s);
            uint32_t m = add_material(s);
            uint64_t seed = 23;
            for (int i = 0; i < 300; i++) {
                /* clusters of the same triangle, some slightly moved */
                vec3 c = v3(rng_range(&seed, -5, 5), rng_range(&seed, -5, 5),
                            rng_range(&seed, -5, 5));
                vec3 a = v3_add(c, v3(1, 0, 0)), b = v3_add(c, v3(0, 1, 0));
                vec3 d = v3_add(c, v3(0, 0, 1));
                for (int k = 0; k < 1 + (int)(rng_next(&seed) % 9); k++)
                    add_tri(s, a, b, k % 3 == 2 ? v3_add(d, v3(0x1p-30, 0, 0)) : d, m);
            }
            assert_int_equal(scene_commit(s, err, sizeof err), 0);
        }
        bvh_t *def = bvh_build(s, err, sizeof err);
        assert_non_null(def);
        assert_int_equal(setenv("RAYFARM_SIMD", "sse2", 1), 0);
        bvh_t *sse = bvh_build(s, err, sizeof err);
        accel_t *sse_accel = build(s, ACCEL_BVH); /* planes too: against brute force */
        assert_int_equal(unsetenv("RAYFARM_SIMD"), 0);
        assert_non_null(sse);
        assert_int_equal(bvh_isa_of(sse), BVH_ISA_SSE2);
#if defined(__x86_64__) && defined(__GNUC__) && !defined(RF_SIMD_NONE)
        assert_int_equal(bvh_isa_of(def),
                         __builtin_cpu_supports("avx2") ? BVH_ISA_AVX2 : BVH_ISA_SSE2);
#endif
        accel_t *none = build(s, ACCEL_NONE);
        counters_t cd, cs;
        memset(&cd, 0, sizeof cd);
        memset(&cs, 0, sizeof cs);
        uint64_t seed = 24 + (uint64_t)sc;
        long hits = 0, mismatches = 0;
        for (int i = 0; i < 60000; i++) {
            ray_t r = random_ray(&seed);
            if (i % 2 && s->ntris) { /* at a vertex or an edge point of a triangle */
                const tri_t *t = &s->tris[rng_next(&seed) % s->ntris];
                vec3 p0 = s->pos[t->v[0]], p1 = s->pos[t->v[1]];
                vec3 target =
                    i % 4 == 1 ? p0 : v3_add(p0, v3_scale(v3_sub(p1, p0), rng_unit(&seed)));
                r.d = v3_sub(target, r.o);
            } else if (i % 2 && s->nspheres) { /* at a centre, or a point of the surface */
                const sphere_t *sp = &s->spheres[rng_next(&seed) % s->nspheres];
                vec3 target = i % 4 == 1 ? sp->c : v3_add(sp->c, v3_scale(rng_dir(&seed), sp->r));
                r.d = v3_sub(target, r.o);
            }
            hit_t hd, hs, hn;
            bool ad, as;
            bool d = bvh_trace(def, s, &r, &hd, &cd, &ad);
            bool e = bvh_trace(sse, s, &r, &hs, &cs, &as);
            hit_t ha;
            bool n = accel_closest(none, s, &r, &hn, NULL);
            bool a = accel_closest(sse_accel, s, &r, &ha, NULL);
            mismatches += d != e || ad != as || ad != d || !same_hit(&hd, &hs) || n != a ||
                          !same_hit(&ha, &hn);
            /* any hit names the same primitive (the first hit in lane
             * order), one that does hit */
            uint32_t pd, ps;
            bool xd = bvh_any_prim(def, s, &r, &pd, NULL), xs = bvh_any_prim(sse, s, &r, &ps, NULL);
            hit_t one = {r.tmax, PRIM_NONE, 0, 0, INST_NONE};
            ray_pre_t pre;
            geom_ray_pre(&r, &pre);
            mismatches += xd != ad || xs != as || pd != ps ||
                          (xd && !geom_prim_update(s, pd, &r, &pre, &one, NULL));
            hits += d;
        }
        assert_int_equal(mismatches, 0);
        assert_true(hits > 10000);
        assert_memory_equal(&cd, &cs, sizeof cd);
        assert_true(s->ntris ? cd.tests_tri > 0 : cd.tests_sphere > 0);
        accel_destroy(&none);
        accel_destroy(&sse_accel);
        bvh_destroy(&def);
        bvh_destroy(&sse);
        scene_destroy(&s);
    }
    if (was)
        assert_int_equal(setenv("RAYFARM_SIMD", saved, 1), 0);
}

static void test_bvh_parallel_build_identical(void **state)
{
    (void)state;
    enum { N = 60000 };
    uint64_t seed = 4242;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    for (int i = 0; i < N; i++) {
        /* clusters of small triangles: an uneven tree */
        double k = (double)(i % 7);
        vec3 c = v3(rng_range(&seed, -10, 10) * (1 + k), rng_range(&seed, -2, 2) * k,
                    rng_range(&seed, -10, 10));
        add_tri(s, v3_add(c, v3_scale(rng_dir(&seed), 0.2)),
                v3_add(c, v3_scale(rng_dir(&seed), 0.2)), v3_add(c, v3_scale(rng_dir(&seed), 0.2)),
                m);
        if (i % 9 == 0)
            assert_true(scene_add_sphere(s, c, 0.1, m, NULL, 0) >= 0);
    }
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    bvh_t *ser = bvh_build_ex(s, false, err, sizeof err);
    bvh_t *par = bvh_build_ex(s, true, err, sizeof err);
    assert_non_null(ser);
    assert_non_null(par);
    accel_info_t is, ip;
    memset(&is, 0, sizeof is);
    memset(&ip, 0, sizeof ip);
    bvh_info(ser, &is);
    bvh_info(par, &ip);
    assert_int_equal(is.nodes, ip.nodes);
    assert_int_equal(is.leaves, ip.leaves);
    assert_int_equal(is.depth, ip.depth);
    assert_int_equal(is.bytes, ip.bytes);
    assert_true(is.sah_cost == ip.sah_cost && is.sah_cost > 1);
    counters_t cs, cp;
    memset(&cs, 0, sizeof cs);
    memset(&cp, 0, sizeof cp);
    long mismatches = 0, hits = 0;
    for (int i = 0; i < 20000; i++) {
        ray_t r = random_ray(&seed);
        r.o = v3_scale(r.o, 4);
        if (i % 2) /* aimed at a vertex */
            r.d = v3_norm(v3_sub(s->pos[rng_next(&seed) % s->nverts], r.o));
        hit_t hs = {r.tmax, PRIM_NONE, 0, 0, INST_NONE}, hp = hs;
        bvh_closest(ser, s, &r, &hs, &cs);
        bvh_closest(par, s, &r, &hp, &cp);
        mismatches += !same_hit(&hs, &hp);
        hits += hs.prim != PRIM_NONE;
        mismatches += bvh_any(ser, s, &r, &cs) != bvh_any(par, s, &r, &cp);
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 1000);
    assert_int_equal(cs.tests_bound, cp.tests_bound);
    assert_int_equal(cs.tests_tri, cp.tests_tri);
    assert_int_equal(cs.tests_sphere, cp.tests_sphere);
    bvh_destroy(&ser);
    bvh_destroy(&par);
    scene_destroy(&s);
}

/* Gears as ear clipping leaves them: each a toothed outline of 120
 * points in a tilted plane, fanned from its first point, so that most
 * triangles are long thin slivers across the gear; spheres among them. */
static scene_t *gears_scene(int ngears, uint64_t *seed)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    enum { K = 120 };
    for (int g = 0; g < ngears; g++) {
        vec3 c = v3(rng_range(seed, -8, 8), rng_range(seed, -8, 8), rng_range(seed, -8, 8));
        vec3 n = rng_dir(seed);
        vec3 u = v3_norm(v3_cross(n, fabs(n.x) < 0.9 ? v3(1, 0, 0) : v3(0, 1, 0)));
        vec3 w = v3_cross(n, u);
        vec3 p[K];
        for (int i = 0; i < K; i++) {
            double a = 6.283185307179586 * i / K, r = (i / 3) % 2 ? 2.4 : 2.0;
            p[i] = v3_add(c, v3_add(v3_scale(u, r * cos(a)), v3_scale(w, r * sin(a))));
        }
        for (int i = 1; i + 1 < K; i++)
            add_tri(s, p[0], p[i], p[i + 1], m);
        if (g % 3 == 0)
            assert_true(scene_add_sphere(s, c, 0.8, m, NULL, 0) >= 0);
    }
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    return s;
}

/* Ray r through the tree without spatial splits (plain), with them
 * (split) and with them built in threads (par): the number of
 * disagreements (closest hits bit for bit, any-hit answers); counts the
 * hits in *hits and the tests in *cp, *cs. */
static long split_disagrees(const scene_t *s, const bvh_t *plain, const bvh_t *split,
                            const bvh_t *par, const ray_t *r, counters_t *cp, counters_t *cs,
                            long *hits)
{
    hit_t hp = {r->tmax, PRIM_NONE, 0, 0, INST_NONE}, hs = hp, ht = hp;
    bvh_closest(plain, s, r, &hp, cp);
    bvh_closest(split, s, r, &hs, cs);
    bvh_closest(par, s, r, &ht, NULL);
    *hits += hp.prim != PRIM_NONE;
    return !same_hit(&hp, &hs) + !same_hit(&hs, &ht) +
           (bvh_any(plain, s, r, NULL) != bvh_any(split, s, r, NULL));
}

/* The spatial-split build (bvh_build_opts(..., true)) of a scene of
 * slivers: more references than primitives, every primitive referenced,
 * every reference a valid id; the same closest and any hit as the object
 * split build for every ray, bit for bit; and the threaded build the same
 * tree as the serial one (160 gears: enough for the build's threads). */
static void test_bvh_spatial_splits(void **state)
{
    (void)state;
    uint64_t seed = 9090;
    scene_t *s = gears_scene(160, &seed);
    uint32_t nprims = s->ntris + s->nspheres;
    assert_true(nprims >= 16384);
    char err[256];
    bvh_t *plain = bvh_build_opts(s, false, false, err, sizeof err);
    bvh_t *split = bvh_build_opts(s, false, true, err, sizeof err);
    bvh_t *par = bvh_build_opts(s, true, true, err, sizeof err);
    assert_non_null(plain);
    assert_non_null(split);
    assert_non_null(par);

    /* references */
    assert_int_equal(bvh_nrefs(plain), nprims);
    uint32_t nrefs = bvh_nrefs(split);
    assert_true(nrefs > nprims + nprims / 20); /* splits happened */
    assert_true(nrefs <= 2 * nprims);          /* within the budget */
    assert_int_equal(bvh_ref_id(split, nrefs), PRIM_NONE);
    uint32_t *tri_refs = calloc(s->ntris, sizeof *tri_refs);
    uint32_t *sph_refs = calloc(s->nspheres, sizeof *sph_refs);
    assert_non_null(tri_refs);
    assert_non_null(sph_refs);
    for (uint32_t i = 0; i < nrefs; i++) {
        uint32_t id = bvh_ref_id(split, i);
        if (PRIM_KIND(id) == PRIM_TRI) {
            assert_true(PRIM_INDEX(id) < s->ntris);
            tri_refs[PRIM_INDEX(id)]++;
        } else {
            assert_int_equal(PRIM_KIND(id), PRIM_SPHERE);
            assert_true(PRIM_INDEX(id) < s->nspheres);
            sph_refs[PRIM_INDEX(id)]++;
        }
    }
    uint32_t multi = 0;
    for (uint32_t i = 0; i < s->ntris; i++) {
        assert_true(tri_refs[i] >= 1);
        multi += tri_refs[i] > 1;
    }
    for (uint32_t i = 0; i < s->nspheres; i++)
        assert_true(sph_refs[i] >= 1);
    assert_true(multi > 100);
    free(tri_refs);
    free(sph_refs);

    /* the split tree is cheaper by SAH, and the threaded build is the same */
    accel_info_t ip, is, it;
    memset(&ip, 0, sizeof ip);
    memset(&is, 0, sizeof is);
    memset(&it, 0, sizeof it);
    bvh_info(plain, &ip);
    bvh_info(split, &is);
    bvh_info(par, &it);
    assert_true(is.sah_cost < ip.sah_cost);
    assert_int_equal(is.nodes, it.nodes);
    assert_int_equal(is.leaves, it.leaves);
    assert_int_equal(is.bytes, it.bytes);
    assert_true(is.sah_cost == it.sah_cost);
    assert_int_equal(bvh_nrefs(par), nrefs);
    for (uint32_t i = 0; i < nrefs; i++)
        assert_int_equal(bvh_ref_id(par, i), bvh_ref_id(split, i));

    /* hits */
    long mismatches = 0, hits = 0;
    counters_t cp, cs;
    memset(&cp, 0, sizeof cp);
    memset(&cs, 0, sizeof cs);
    for (int i = 0; i < 40000; i++) {
        ray_t r = random_ray(&seed);
        r.o = v3_scale(r.o, 1.5);
        if (i % 2) /* at a vertex: the fans' shared points and slivers' tips */
            r.d = v3_norm(v3_sub(s->pos[rng_next(&seed) % s->nverts], r.o));
        mismatches += split_disagrees(s, plain, split, par, &r, &cp, &cs, &hits);
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 10000);
    assert_true(cs.tests_tri < cp.tests_tri); /* what the splits are for */
    bvh_destroy(&plain);
    bvh_destroy(&split);
    bvh_destroy(&par);
    scene_destroy(&s);
}

/* Spatial splits of cones: rings of thin tilted tubes (whose boxes are
 * mostly empty) and their joints' spheres. The parts' boxes must hold
 * every point of each cone: the same hits as the tree without splits, for
 * rays aimed at the cones' surfaces and leaving them; the threaded build
 * is the same tree; and the splits save cone tests. */
static void test_bvh_cone_spatial_splits(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    uint64_t seed = 4242;
    for (int ring = 0; ring < 500; ring++) {
        vec3 c = v3(rng_range(&seed, -20, 20), rng_range(&seed, -20, 20), rng_range(&seed, -20, 20));
        vec3 n = rng_dir(&seed), tu, tv;
        v3_frame(n, &tu, &tv);
        double R = rng_range(&seed, 0.5, 2), r = R * rng_range(&seed, 0.02, 0.1);
        vec3 p[5];
        for (int i = 0; i < 5; i++) {
            double a = 2 * 3.14159265358979 * i / 5;
            p[i] = v3_add(c, v3_add(v3_scale(tu, R * cos(a)), v3_scale(tv, R * sin(a))));
        }
        for (int i = 0; i < 5; i++) {
            double ra = ring % 4 == 0 ? r * 0.5 : r; /* some tapered */
            assert_true(scene_add_cone(s, p[i], r, p[(i + 1) % 5], ra, m, NULL, 0) >= 0);
            assert_true(scene_add_sphere(s, p[i], r, m, NULL, 0) >= 0);
        }
    }
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    uint32_t nprims = s->ncones + s->nspheres;
    bvh_t *plain = bvh_build_opts(s, false, false, err, sizeof err);
    bvh_t *split = bvh_build_opts(s, false, true, err, sizeof err);
    bvh_t *par = bvh_build_opts(s, true, true, err, sizeof err);
    assert_non_null(plain);
    assert_non_null(split);
    assert_non_null(par);
    assert_int_equal(bvh_nrefs(plain), nprims);
    uint32_t nrefs = bvh_nrefs(split), cone_refs = 0;
    assert_true(nrefs > nprims + nprims / 20 && nrefs <= 2 * nprims);
    for (uint32_t i = 0; i < nrefs; i++)
        cone_refs += PRIM_KIND(bvh_ref_id(split, i)) == PRIM_CONE;
    assert_true(cone_refs > s->ncones + s->ncones / 10); /* cones were cut */
    assert_int_equal(bvh_nrefs(par), nrefs);
    for (uint32_t i = 0; i < nrefs; i++)
        assert_int_equal(bvh_ref_id(par, i), bvh_ref_id(split, i));

    long mismatches = 0, hits = 0;
    counters_t cp, cs;
    memset(&cp, 0, sizeof cp);
    memset(&cs, 0, sizeof cs);
    for (int i = 0; i < 60000; i++) {
        const cone_t *c = &s->cones[rng_next(&seed) % s->ncones];
        double u = rng_range(&seed, 0, 1);
        vec3 target = cone_point(c, u, rng_range(&seed, 0, 6.3));
        if (i % 3 == 1) { /* the cone's extreme along an axis: its box's face */
            vec3 w = v3_norm(v3_sub(c->apex, c->base));
            double e[3] = {0, 0, 0};
            e[rng_next(&seed) % 3] = rng_next(&seed) & 1 ? 1 : -1;
            vec3 a = v3(e[0], e[1], e[2]);
            vec3 radial = v3_norm(v3_madd(a, w, -v3_dot(a, w)));
            double rad = c->rb + (c->ra - c->rb) * u;
            target = v3_add(v3_madd(c->base, v3_sub(c->apex, c->base), u), v3_scale(radial, rad));
        }
        ray_t r;
        r.tmin = 0;
        r.tmax = i % 5 == 0 ? rng_range(&seed, 1, 40) : INFINITY;
        if (i % 3 == 0) { /* leaving the surface */
            r.o = target;
            r.d = rng_dir(&seed);
        } else {
            r.o = v3_madd(target, rng_dir(&seed), rng_range(&seed, 0.1, 60));
            r.d = v3_norm(v3_sub(target, r.o));
        }
        mismatches += split_disagrees(s, plain, split, par, &r, &cp, &cs, &hits);
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 30000);
    assert_true(cs.tests_cone < cp.tests_cone); /* what the splits are for */
    bvh_destroy(&plain);
    bvh_destroy(&split);
    bvh_destroy(&par);
    scene_destroy(&s);
}

/* The SAH counts a sphere or cone test as two triangle tests in its
 * choice between a leaf and a split: a grid of spheres gets a leaf per
 * sphere where triangles with the very same boxes share leaves. */
static void test_bvh_quadric_leaf_cost(void **state)
{
    (void)state;
    scene_t *sph = scene_new(), *tri = scene_new();
    assert_non_null(sph);
    assert_non_null(tri);
    uint32_t ms = add_material(sph), mt = add_material(tri);
    for (int x = 0; x < 8; x++)
        for (int y = 0; y < 8; y++)
            for (int z = 0; z < 8; z++) {
                vec3 c = v3(x, y, z);
                double r = 0.4;
                assert_true(scene_add_sphere(sph, c, r, ms, NULL, 0) >= 0);
                /* a triangle across the sphere's box: the same box */
                add_tri(tri, v3(x - r, y - r, z - r), v3(x + r, y - r, z + r),
                        v3(x - r, y + r, z + r), mt);
            }
    char err[256];
    assert_int_equal(scene_commit(sph, err, sizeof err), 0);
    assert_int_equal(scene_commit(tri, err, sizeof err), 0);
    bvh_t *bs = bvh_build_opts(sph, false, false, err, sizeof err);
    bvh_t *bt = bvh_build_opts(tri, false, false, err, sizeof err);
    assert_non_null(bs);
    assert_non_null(bt);
    accel_info_t is, it;
    memset(&is, 0, sizeof is);
    memset(&it, 0, sizeof it);
    bvh_info(bs, &is);
    bvh_info(bt, &it);
    assert_int_equal(is.leaves, 512);
    assert_true(it.leaves < 400);
    bvh_destroy(&bs);
    bvh_destroy(&bt);
    scene_destroy(&sph);
    scene_destroy(&tri);
}

/* ---- info and edge cases ------------------------------------------------ */

static void test_info(void **state)
{
    (void)state;
    scene_t *s = random_scene(8, 50, 10, 300);
    accel_t *a = build(s, ACCEL_BVH);
    const accel_info_t *in = accel_info(a);
    assert_int_equal(in->kind, ACCEL_BVH);
    uint64_t nprim = s->nspheres + s->ncones + s->ntris;
    assert_int_equal(in->nodes, 2 * in->leaves - 1);
    assert_true(in->leaves >= nprim / 4 && in->leaves <= nprim);
    assert_true(in->depth >= 8 && in->depth <= 64);
    assert_true(in->sah_cost > 1 && isfinite(in->sah_cost));
    assert_true(in->bytes >= in->nodes * 32);
    assert_true(in->build_s >= 0);
    accel_destroy(&a);
    accel_t *n = build(s, ACCEL_NONE);
    assert_int_equal(accel_info(n)->kind, ACCEL_NONE);
    assert_int_equal(accel_info(n)->nodes, 0);
    accel_destroy(&n);
    accel_destroy(&n); /* NULL is fine */
    scene_destroy(&s);
}

/* Empty scenes, plane-only scenes, bad rays, an unknown kind. */
static void test_edge_cases(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    char err[256];
    enum accel_kind kinds[] = {ACCEL_NONE, ACCEL_SPHERE, ACCEL_SPHERES, ACCEL_BVH};
    ray_t r = {v3(0, 0, 5), v3(0, 0, -1), 0, INFINITY};
    for (int k = 0; k < 4; k++) {
        accel_t *a = build(s, kinds[k]);
        hit_t h;
        assert_false(accel_closest(a, s, &r, &h, NULL));
        assert_int_equal(h.prim, PRIM_NONE);
        assert_false(accel_any(a, s, &r, NULL));
        accel_destroy(&a);
    }
    assert_null(accel_build(s, (enum accel_kind)17, err, sizeof err));
    assert_true(strlen(err) > 0);
    /* A triangle with a bad vertex index (not committed): refused. */
    scene_t *bad = scene_new();
    assert_non_null(bad);
    assert_true(scene_add_tri(bad, 0, 1, 7, 0, NULL, 0) >= 0);
    err[0] = 0;
    assert_null(accel_build(bad, ACCEL_BVH, err, sizeof err));
    assert_non_null(strstr(err, "triangle 0"));
    scene_destroy(&bad);
    assert_true(scene_add_plane(s, v3(0, 0, -1), v3(0, 0, 1), m, NULL, 0) >= 0);
    for (int k = 0; k < 4; k++) {
        accel_t *a = build(s, kinds[k]);
        hit_t h;
        assert_true(accel_closest(a, s, &r, &h, NULL));
        assert_int_equal(h.prim, PRIM_ID(PRIM_PLANE, 0));
        assert_true(h.t == 6);
        /* Zero, NaN and infinite directions: a miss, no NaN. */
        ray_t bad = r;
        bad.d = v3(0, 0, 0);
        assert_false(accel_closest(a, s, &bad, &h, NULL));
        assert_false(accel_any(a, s, &bad, NULL));
        bad.d = v3(NAN, 0, -1);
        assert_false(accel_closest(a, s, &bad, &h, NULL));
        bad = r;
        bad.o.x = INFINITY;
        assert_false(accel_any(a, s, &bad, NULL));
        accel_destroy(&a);
    }
    scene_destroy(&s);
}

/* Many primitives at one spot: SAH cannot split them; the build stays
 * shallow and the lowest id wins the tie. */
static void test_coincident_prims(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    for (int i = 0; i < 5000; i++)
        assert_true(scene_add_sphere(s, v3(1, 2, 3), 1, m, NULL, 0) >= 0);
    for (int i = 0; i < 2000; i++)
        add_tri(s, v3(-1, -1, 0), v3(1, -1, 0), v3(0, 1, 0), m);
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    accel_t *a = build(s, ACCEL_BVH), *n = build(s, ACCEL_NONE);
    assert_true(accel_info(a)->depth <= 64);
    ray_t r = {v3(1, 2, 10), v3(0, 0, -1), 0, INFINITY};
    hit_t h, hn;
    assert_true(accel_closest(a, s, &r, &h, NULL));
    assert_true(accel_closest(n, s, &r, &hn, NULL));
    assert_int_equal(h.prim, PRIM_ID(PRIM_SPHERE, 0));
    assert_true(same_hit(&h, &hn));
    ray_t q = {v3(0, 0, 10), v3(0, 0, -1), 0, INFINITY};
    assert_true(accel_closest(a, s, &q, &h, NULL));
    assert_int_equal(h.prim, PRIM_ID(PRIM_TRI, 0));
    accel_destroy(&a);
    accel_destroy(&n);
    scene_destroy(&s);
}

/* One committed scene carries structures of several kinds at once, each
 * built by the caller, and they agree. */
static void test_commit_builds(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    add_mesh_sphere(s, v3(0, 0, 0), 1, 10, 20, m);
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    accel_t *bvh = accel_build(s, ACCEL_BVH, err, sizeof err);
    accel_t *sph = accel_build(s, ACCEL_SPHERES, err, sizeof err);
    assert_non_null(bvh);
    assert_non_null(sph);
    assert_int_equal(accel_info(bvh)->kind, ACCEL_BVH);
    assert_int_equal(accel_info(sph)->kind, ACCEL_SPHERES);
    ray_t r = {v3(0.1, 0.2, 5), v3(0, 0, -1), 0, INFINITY};
    hit_t h, h2;
    assert_true(accel_closest(bvh, s, &r, &h, NULL));
    assert_true(fabs(h.t - 4) < 0.05);
    assert_true(accel_closest(sph, s, &r, &h2, NULL));
    assert_int_equal(h.prim, h2.prim);
    assert_true(h.t == h2.t);
    accel_destroy(&sph);
    accel_destroy(&bvh);
    scene_destroy(&s);
}

/* Kind names: every kind has one, each parses back, nothing else does. */
static void test_kind_names(void **state)
{
    (void)state;
    for (int k = 0; k < ACCEL_NKINDS; k++) {
        enum accel_kind back;
        assert_int_equal(accel_kind_parse(accel_kind_name((enum accel_kind)k), &back), 0);
        assert_int_equal((int)back, k);
    }
    enum accel_kind x;
    assert_int_equal(accel_kind_parse("BVH", &x), -1);
    assert_int_equal(accel_kind_parse("", &x), -1);
    assert_string_equal(accel_kind_name((enum accel_kind)ACCEL_NKINDS), "?");
}

/* ---- the wide float box test: far origins, tiny components, tmin ------- */

/* Small triangles and spheres around a point at offset 3e6, where a float
 * ulp of the origin (0.25) is far larger than the primitives (0.02), and
 * rays from near them: the float box test rounds the origin outwards, so
 * the BVH must still equal brute force bit for bit. Directions with
 * components of 2^-64 (the fast path's limit), 1e-30 and 1e-300 (the double
 * fallback), 0 and -0, and rays with tmin > 0 and tmin < 0 are mixed in. */
static void test_bvh_float_edge_rays(void **state)
{
    (void)state;
    const double off = 3e6;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_material(s);
    uint64_t seed = 77;
    for (int i = 0; i < 400; i++) {
        vec3 c = v3(off + rng_range(&seed, -1, 1), -off + rng_range(&seed, -1, 1),
                    off + rng_range(&seed, -1, 1));
        double size = rng_range(&seed, 0.005, 0.02);
        add_tri(s, v3_add(c, v3_scale(rng_dir(&seed), size)),
                v3_add(c, v3_scale(rng_dir(&seed), size)), v3_add(c, v3_scale(rng_dir(&seed), size)),
                m);
        if (i % 4 == 0)
            assert_true(scene_add_sphere(s, v3_add(c, v3(0.03, 0, 0)), size, m, NULL, 0) >= 0);
    }
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    accel_t *none = build(s, ACCEL_NONE), *bvh = build(s, ACCEL_BVH);
    const double tiny[] = {0x1p-64, -0x1p-64, 1e-30, -1e-300, 0.0, -0.0};
    long mismatches = 0, hits = 0, anys = 0;
    for (int i = 0; i < 60000; i++) {
        ray_t r;
        r.o = v3(off + rng_range(&seed, -1.2, 1.2), -off + rng_range(&seed, -1.2, 1.2),
                 off + rng_range(&seed, -1.2, 1.2));
        r.d = rng_dir(&seed);
        vec3 t = s->pos[rng_next(&seed) % s->nverts];
        int k = (int)(rng_next(&seed) % 6);
        if (i % 3 == 0) { /* aimed near a vertex */
            r.d = v3_norm(v3_sub(v3_add(t, v3_scale(rng_dir(&seed), 0.005)), r.o));
        } else if (i % 3 == 1) { /* along an axis at a vertex, the other components tiny */
            int ax = (int)(rng_next(&seed) % 3);
            double sg = rng_next(&seed) % 2 ? 1 : -1, L = rng_range(&seed, 0.05, 1);
            double *dc[3] = {&r.d.x, &r.d.y, &r.d.z};
            r.o = v3_add(t, v3_scale(rng_dir(&seed), 0.004));
            for (int q = 0; q < 3; q++)
                *dc[q] = q == ax ? sg : tiny[(k + q) % 6];
            double *oc[3] = {&r.o.x, &r.o.y, &r.o.z};
            *oc[ax] -= sg * L;
        } else { /* random, one or two components replaced */
            double *dc[3] = {&r.d.x, &r.d.y, &r.d.z};
            *dc[rng_next(&seed) % 3] = tiny[k];
            if (rng_next(&seed) % 2)
                *dc[rng_next(&seed) % 3] = tiny[(k + 1) % 6];
            if (v3_is_zero(r.d))
                r.d = v3(1, 0, 0);
            r.d = v3_norm(r.d);
        }
        int lim = (int)(rng_next(&seed) % 4);
        r.tmin = lim == 1 ? rng_range(&seed, 0, 0.5) : lim == 2 ? -rng_range(&seed, 0, 0.5) : 0;
        r.tmax = lim == 3 ? rng_range(&seed, 0.5, 2) : INFINITY;
        hit_t hn, hb;
        bool a = accel_closest(none, s, &r, &hn, NULL);
        bool b = accel_closest(bvh, s, &r, &hb, NULL);
        mismatches += a != b || !same_hit(&hn, &hb);
        hits += a;
        bool x = accel_any(none, s, &r, NULL), y = accel_any(bvh, s, &r, NULL);
        mismatches += x != y;
        anys += x;
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 5000 && anys >= hits);
    accel_destroy(&none);
    accel_destroy(&bvh);
    scene_destroy(&s);
}

/* ---- the optional Embree backend ------------------------------------------ */

/* With Embree: float kernels, so the same primitive for nearly every ray
 * and t within float precision. Without: a clear error. */
static void test_embree_backend(void **state)
{
    (void)state;
    scene_t *s = random_scene(9, 30, 10, 400);
    char err[256] = "";
    accel_t *e = accel_build(s, ACCEL_EMBREE, err, sizeof err);
    if (!embree_available()) {
        assert_null(e);
        assert_non_null(strstr(err, "without Embree"));
        scene_destroy(&s);
        return;
    }
    assert_non_null(e);
    assert_int_equal(accel_info(e)->kind, ACCEL_EMBREE);
    accel_t *none = build(s, ACCEL_NONE);
    uint64_t seed = 10;
    long n = 20000, same = 0, any_same = 0, hits = 0;
    for (long i = 0; i < n; i++) {
        ray_t r = random_ray(&seed);
        hit_t hn, he;
        bool a = accel_closest(none, s, &r, &hn, NULL);
        bool b = accel_closest(e, s, &r, &he, NULL);
        hits += a;
        if (a == b && hn.prim == he.prim && (!a || fabs(hn.t - he.t) <= 1e-4 * (1 + hn.t)))
            same++;
        any_same += accel_any(none, s, &r, NULL) == accel_any(e, s, &r, NULL);
    }
    assert_true(hits > 2000);
    assert_true(same >= n - n / 200);
    assert_true(any_same >= n - n / 200);
    accel_destroy(&e);
    accel_destroy(&none);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bvh_equals_brute_force),
        cmocka_unit_test(test_spheres_equal_brute_force),
        cmocka_unit_test(test_bvh_cones_equal_geom_cone),
        cmocka_unit_test(test_any_agrees_with_closest),
        cmocka_unit_test(test_occluder_queries),
        cmocka_unit_test(test_slab_zero_components),
        cmocka_unit_test(test_slab_faces_direct),
        cmocka_unit_test(test_bvh_order_independent),
        cmocka_unit_test(test_bvh_parallel_build_identical),
        cmocka_unit_test(test_bvh_isa_paths_identical),
        cmocka_unit_test(test_bvh_spatial_splits),
        cmocka_unit_test(test_bvh_cone_spatial_splits),
        cmocka_unit_test(test_bvh_quadric_leaf_cost),
        cmocka_unit_test(test_info),
        cmocka_unit_test(test_edge_cases),
        cmocka_unit_test(test_coincident_prims),
        cmocka_unit_test(test_commit_builds),
        cmocka_unit_test(test_kind_names),
        cmocka_unit_test(test_bvh_float_edge_rays),
        cmocka_unit_test(test_embree_backend),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
