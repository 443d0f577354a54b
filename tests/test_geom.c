/* test_geom.c - intersection kernels, tie-break, surfaces and bounds. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "base/stats.h"
#include "scene/geom.h"
#include "scene/geom_tri4.h"
#include "scene/scene.h"
#include "support/rng.h"

/* ---- helpers ------------------------------------------------------------ */


static ray_t mkray(vec3 o, vec3 d)
{
    ray_t r = {o, d, 0, INFINITY};
    return r;
}

static bool tri_hit(vec3 a, vec3 b, vec3 c, const ray_t *r, double *t, double *b1, double *b2)
{
    ray_pre_t pre;
    geom_ray_pre(r, &pre);
    return geom_tri(a, b, c, r, &pre, r->tmax, t, b1, b2);
}

static uint32_t add_default_material(scene_t *s)
{
    material_t m = material_default();
    int i = scene_add_material(s, &m, NULL, 0);
    assert_true(i >= 0);
    return (uint32_t)i;
}

/* ---- triangles ---------------------------------------------------------- */

static void test_tri_hit_barycentrics(void **state)
{
    (void)state;
    vec3 a = v3(0, 0, 0), b = v3(1, 0, 0), c = v3(0, 1, 0);
    ray_t r = mkray(v3(0.25, 0.5, 2), v3(0, 0, -1));
    double t = 0, b1 = 0, b2 = 0;
    assert_true(tri_hit(a, b, c, &r, &t, &b1, &b2));
    assert_true(fabs(t - 2) < 1e-15);
    assert_true(fabs(b1 - 0.25) < 1e-15);
    assert_true(fabs(b2 - 0.5) < 1e-15);
    /* Two-sided: from below as well. */
    r = mkray(v3(0.25, 0.5, -3), v3(0, 0, 1));
    assert_true(tri_hit(a, b, c, &r, &t, &b1, &b2));
    assert_true(fabs(t - 3) < 1e-15);
    assert_true(fabs(b1 - 0.25) < 1e-15 && fabs(b2 - 0.5) < 1e-15);
    /* Oblique ray, non-unit direction. */
    r = mkray(v3(0, 0, 1), v3(0.2, 0.2, -0.5));
    assert_true(tri_hit(a, b, c, &r, &t, &b1, &b2));
    assert_true(fabs(t - 2) < 1e-14);
    assert_true(fabs(b1 - 0.4) < 1e-14 && fabs(b2 - 0.4) < 1e-14);
}

static void test_tri_miss(void **state)
{
    (void)state;
    vec3 a = v3(0, 0, 0), b = v3(1, 0, 0), c = v3(0, 1, 0);
    double t, b1, b2;
    ray_t r = mkray(v3(0.6, 0.6, 1), v3(0, 0, -1)); /* beyond the hypotenuse */
    assert_false(tri_hit(a, b, c, &r, &t, &b1, &b2));
    r = mkray(v3(-0.1, 0.5, 1), v3(0, 0, -1));
    assert_false(tri_hit(a, b, c, &r, &t, &b1, &b2));
    r = mkray(v3(0.2, 0.2, 1), v3(0, 0, 1)); /* pointing away */
    assert_false(tri_hit(a, b, c, &r, &t, &b1, &b2));
    r = mkray(v3(0.2, 0.2, 1), v3(1, 0, 0)); /* parallel, above */
    assert_false(tri_hit(a, b, c, &r, &t, &b1, &b2));
    r = mkray(v3(-1, 0.2, 0), v3(1, 0, 0)); /* parallel, in the plane: zero det */
    assert_false(tri_hit(a, b, c, &r, &t, &b1, &b2));
    /* Interval: tmax before, tmin after the hit at t = 1. */
    r = mkray(v3(0.2, 0.2, 1), v3(0, 0, -1));
    r.tmax = 1;
    assert_false(tri_hit(a, b, c, &r, &t, &b1, &b2));
    r.tmax = INFINITY;
    r.tmin = 1;
    assert_false(tri_hit(a, b, c, &r, &t, &b1, &b2));
    r.tmin = 0.999;
    assert_true(tri_hit(a, b, c, &r, &t, &b1, &b2));
}

/* Grazing: rays nearly in the triangle's plane hit or miss but never give
 * NaN, and a hit lies inside the triangle. */
static void test_tri_grazing(void **state)
{
    (void)state;
    vec3 a = v3(0, 0, 0), b = v3(1, 0, 0), c = v3(0, 1, 0);
    uint64_t seed = 7;
    int hits = 0;
    for (int i = 0; i < 10000; i++) {
        double e = ldexp(1, -(int)(rng_next(&seed) % 60)) * (rng_unit(&seed) < 0.5 ? -1 : 1);
        /* crosses z = 0 at t = 1.3, x = 0.3 */
        ray_t r = mkray(v3(-1, 0.5 * rng_unit(&seed), e), v3(1, 0.1 * rng_unit(&seed), -e / 1.3));
        double t = NAN, b1 = NAN, b2 = NAN;
        if (tri_hit(a, b, c, &r, &t, &b1, &b2)) {
            hits++;
            assert_false(isnan(t) || isnan(b1) || isnan(b2));
            assert_true(b1 >= 0 && b2 >= 0 && b1 + b2 <= 1 + 1e-12);
        }
    }
    assert_true(hits > 0);
}

/* Two triangles sharing a diagonal: rays aimed at points of the diagonal,
 * from random origins on both sides, hit at least one of them. A test
 * with a per-triangle epsilon, or edge functions computed per triangle in
 * a different order, lets some of these rays through the crack: textbook
 * Moller-Trumbore (u >= 0, v >= 0, u + v <= 1) misses ~5.6% of them. */
static long diagonal_misses(vec3 p0, vec3 p1, vec3 p2, vec3 p3, vec3 n, uint64_t seed, int nrays)
{
    long misses = 0;
    for (int i = 0; i < nrays; i++) {
        double s = 0.001 + 0.998 * rng_unit(&seed);
        vec3 target = v3_add(p0, v3_scale(v3_sub(p2, p0), s));
        vec3 o = v3_add(target, v3_scale(rng_dir(&seed), 1 + 10 * rng_unit(&seed)));
        ray_t r = mkray(o, v3_norm(v3_sub(target, o)));
        if (fabs(v3_dot(r.d, n)) < 1e-6)
            continue; /* in the plane: nothing to hit */
        ray_pre_t pre;
        geom_ray_pre(&r, &pre);
        double t, b1, b2;
        bool h1 = geom_tri(p0, p1, p2, &r, &pre, INFINITY, &t, &b1, &b2);
        /* Odd rays: consistent winding; even: the second triangle is
         * wound the other way (meshes are not always consistent). */
        bool h2 = (i & 1) ? geom_tri(p0, p2, p3, &r, &pre, INFINITY, &t, &b1, &b2)
                          : geom_tri(p2, p0, p3, &r, &pre, INFINITY, &t, &b1, &b2);
        misses += !h1 && !h2;
    }
    return misses;
}

/* Two triangles sharing a diagonal, 1M rays aimed at points of it. Naive
 * Moller-Trumbore with edge tests in floating point lets some of them
 * through the crack between the two (5.6% here, see the comment at
 * diagonal_misses); the watertight test lets none through. */
static void test_tri_watertight_diagonal(void **state)
{
    (void)state;
    /* Planar quads: in an axis plane with general edges, and a
     * parallelogram in general position (planar up to rounding). */
    vec3 p0 = v3(0.1, 0.2, 0.3), p1 = v3(1.7, 0.4, 0.3), p2 = v3(1.9, 1.8, 0.3),
         p3 = v3(0.3, 1.5, 0.3);
    assert_int_equal(diagonal_misses(p0, p1, p2, p3, v3(0, 0, 1), 42, 500000), 0);
    vec3 q0 = v3(0.1, 0.2, 0.3), q1 = v3(1.7, 0.4, -0.2), q2 = v3(1.9, 1.8, 0.6);
    vec3 q3 = v3_add(q0, v3_sub(q2, q1));
    vec3 n = v3_norm(v3_cross(v3_sub(q1, q0), v3_sub(q2, q0)));
    assert_int_equal(diagonal_misses(q0, q1, q2, q3, n, 43, 500000), 0);
}

/* A closed fan of triangles around a vertex: rays aimed at the shared
 * vertex hit at least one triangle of the fan (naive edge tests with a
 * strict inequality miss exactly at the vertex). */
static void test_tri_watertight_fan(void **state)
{
    (void)state;
    enum { N = 7 };
    vec3 centre = v3(0.3, -0.7, 1.9);
    vec3 ex = v3_norm(v3(1, 0.3, 0.2)), ez = v3_norm(v3_cross(ex, v3(0.1, 1, 0.4)));
    vec3 ey = v3_cross(ez, ex);
    vec3 rim[N];
    for (int k = 0; k < N; k++) {
        double ang = 2 * 3.14159265358979 * k / N + 0.1 * k * k / N;
        rim[k] = v3_add(centre, v3_add(v3_scale(ex, cos(ang) * (1 + 0.1 * k)),
                                       v3_scale(ey, sin(ang) * (1 + 0.1 * k))));
    }
    uint64_t seed = 5;
    long misses = 0;
    for (int i = 0; i < 200000; i++) {
        vec3 o = v3_add(centre, v3_scale(rng_dir(&seed), 0.5 + 5 * rng_unit(&seed)));
        ray_t r = mkray(o, v3_norm(v3_sub(centre, o)));
        if (fabs(v3_dot(r.d, ez)) < 1e-3)
            continue; /* nearly in the plane of the fan */
        ray_pre_t pre;
        geom_ray_pre(&r, &pre);
        bool any = false;
        for (int k = 0; k < N && !any; k++) {
            double t, b1, b2;
            any = geom_tri(centre, rim[k], rim[(k + 1) % N], &r, &pre, INFINITY, &t, &b1, &b2);
        }
        misses += !any;
    }
    assert_int_equal(misses, 0);
}

/* Zero-area triangles never hit (repeated or collinear vertices); needle
 * triangles may hit but never give NaN. Naive code divides by the zero
 * determinant and returns NaN or infinite t and barycentrics. */
static void test_tri_degenerate(void **state)
{
    (void)state;
    uint64_t seed = 9;
    vec3 a = v3(0, 0, 0), b = v3(1, 2, 3), c = v3(2, 4, 6); /* collinear */
    vec3 d = v3(0.5, 0.25, 0.125);
    for (int i = 0; i < 100000; i++) {
        vec3 target = v3_scale(b, 2 * rng_unit(&seed));
        vec3 o = v3_add(target, v3_scale(rng_dir(&seed), 3));
        ray_t r = mkray(o, v3_norm(v3_sub(target, o)));
        double t, b1, b2;
        assert_false(tri_hit(a, b, c, &r, &t, &b1, &b2));
        assert_false(tri_hit(a, a, c, &r, &t, &b1, &b2));
        assert_false(tri_hit(b, b, b, &r, &t, &b1, &b2));
        assert_false(tri_hit(d, d, b, &r, &t, &b1, &b2));
    }
    /* Needle: width 1e-12 over length 1. */
    vec3 n0 = v3(0, 0, 0), n1 = v3(1, 0, 0), n2 = v3(0.5, 1e-12, 0);
    int hits = 0;
    for (int i = 0; i < 100000; i++) {
        vec3 target = v3(rng_unit(&seed), 1e-12 * rng_unit(&seed), 0);
        vec3 o = v3_add(target, v3_scale(rng_dir(&seed), 2));
        ray_t r = mkray(o, v3_norm(v3_sub(target, o)));
        double t = NAN, b1 = NAN, b2 = NAN;
        if (tri_hit(n0, n1, n2, &r, &t, &b1, &b2)) {
            hits++;
            assert_true(isfinite(t) && isfinite(b1) && isfinite(b2));
            assert_true(t > 0);
        }
    }
    assert_true(hits > 0);
}


/* ---- the SIMD triangle kernels (geom_tri4.h) ------------------------------ */

#if GEOM_HAVE_TRI4
/* geom_tri4() needs a caller compiled for AVX2 (called only where the CPU
 * has it). */
static __attribute__((target("avx2"))) int tri4_call(const geom_tri_pair_t *const q[2],
                                                     const ray_t *r, const ray_pre_t *pre,
                                                     double tmax, double *t, double *b1,
                                                     double *b2)
{
    return geom_tri4_tri(q, r, pre, tmax, t, b1, b2);
}

static bool same_bits(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

/* The scale of a case of the SIMD kernels' tests, its kind in *kind: 1
 * mostly, 2^-500, 2^500 (products and squares overflow), 1e-8 or 1e8. */
static double lane_scale(uint64_t *seed, uint64_t *kind)
{
    static const double scales[4] = {0x1p-500, 0x1p+500, 1e-8, 1e8};
    *kind = rng_next(seed) % 16;
    return *kind < 4 ? scales[*kind] : 1;
}

/* A point on or near triangle (a, b, c) that a case aims at: a vertex, an
 * edge point, an inside point, or somewhere around it. */
static vec3 aim(uint64_t *seed, vec3 a, vec3 b, vec3 c, int kind)
{
    double u = rng_unit(seed), v = rng_unit(seed);
    switch (kind) {
    case 0:
        return a;
    case 1:
        return v3_add(a, v3_scale(v3_sub(b, a), 0.5)); /* edge midpoint */
    case 2:
        return v3_add(b, v3_scale(v3_sub(c, b), u)); /* on an edge */
    case 3:
        if (u + v > 1)
            u = 1 - u, v = 1 - v;
        return v3_add(a, v3_add(v3_scale(v3_sub(b, a), u), v3_scale(v3_sub(c, a), v)));
    default:
        return v3_add(a, v3_scale(rng_dir(seed), 2 * u)); /* around */
    }
}

/* Random triangles and rays for the SIMD kernels: general positions,
 * rays through vertices and edges (and shared edges), zero-area
 * triangles, the origin on the triangle (t within rounding of 0), huge
 * and tiny coordinates (infinities and NaN inside the kernel), axis
 * directions and bounded intervals. Each lane must give geom_tri()'s
 * answer and, for a hit, the same bits of t, b1 and b2. */
static void test_tri_simd_lanes(void **state)
{
    (void)state;
    const bool avx2 = __builtin_cpu_supports("avx2");
    uint64_t seed = 31;
    long hits = 0, edge_hits = 0, flat = 0, nonfinite = 0, at_origin = 0;
    for (int it = 0; it < 200000; it++) {
        uint64_t sk;
        double scale = lane_scale(&seed, &sk);
        vec3 base = v3_scale(v3(rng_range(&seed, -4, 4), rng_range(&seed, -4, 4),
                                rng_range(&seed, -4, 4)), scale);
        vec3 p[4][3];
        for (int j = 0; j < 4; j++) {
            for (int k = 0; k < 3; k++)
                p[j][k] = v3_add(base, v3_scale(rng_dir(&seed), scale * rng_range(&seed, 0.1, 2)));
            uint64_t m = rng_next(&seed) % 8;
            if (m == 0) { /* collinear */
                vec3 e = v3_sub(p[j][1], p[j][0]);
                p[j][2] = v3_add(p[j][0], v3_scale(e, rng_range(&seed, -2, 2)));
                flat++;
            } else if (m == 1) { /* a repeated vertex */
                p[j][1] = p[j][0];
                flat++;
            } else if (m == 2 && j > 0) { /* shares an edge with the previous lane */
                p[j][0] = p[j - 1][1];
                p[j][1] = p[j - 1][0];
            }
        }
        /* The ray aims at a point of one of the triangles. */
        int jt = (int)(rng_next(&seed) % 4), kind = (int)(rng_next(&seed) % 5);
        vec3 target = aim(&seed, p[jt][0], p[jt][1], p[jt][2], kind);
        ray_t r;
        uint64_t ok = rng_next(&seed) % 8;
        if (ok == 0) { /* origin on the triangle: t within rounding of 0 */
            r.o = target;
            r.d = rng_dir(&seed);
            at_origin++;
        } else {
            r.o = v3_add(target, v3_scale(rng_dir(&seed), scale * rng_range(&seed, 0.5, 20)));
            r.d = v3_sub(target, r.o);
            if (ok == 1) /* unnormalised, or with zero components */
                r.d = v3_scale(r.d, 1e3);
            else if (ok == 2)
                r.d = v3(0, 0, r.d.z < 0 ? -1 : 1);
            else if (ok == 3)
                r.d = v3(r.d.x, -0.0, r.d.z);
        }
        r.tmin = rng_next(&seed) % 4 == 0 ? rng_range(&seed, 0, 0.5) : 0;
        r.tmax = rng_next(&seed) % 4 == 0 ? rng_range(&seed, 0, 1.5) : INFINITY;
        ray_pre_t pre;
        geom_ray_pre(&r, &pre);

        geom_tri_pair_t q2[2];
        for (int j = 0; j < 4; j++)
            geom_tri_pair_set(&q2[j / 2], j % 2, p[j][0], p[j][1], p[j][2]);
        bool want[4];
        double wt[4], wb1[4], wb2[4];
        for (int j = 0; j < 4; j++) {
            want[j] = geom_tri(p[j][0], p[j][1], p[j][2], &r, &pre, r.tmax, &wt[j], &wb1[j],
                               &wb2[j]);
            hits += want[j];
            edge_hits += want[j] && j == jt && kind < 3;
            nonfinite += sk == 1;
        }
        for (int half = 0; half < 2; half++) {
            const geom_tri_pair_t *q[2] = {&q2[half], &q2[half]};
            double t[2], b1[2], b2[2];
            int m = geom_tri2_tri(q, &r, &pre, r.tmax, t, b1, b2);
            for (int l = 0; l < 2; l++) {
                int j = 2 * half + l;
                assert_int_equal((m >> l) & 1, want[j]);
                if (want[j]) {
                    assert_true(same_bits(t[l], wt[j]));
                    assert_true(same_bits(b1[l], wb1[j]));
                    assert_true(same_bits(b2[l], wb2[j]));
                }
            }
        }
        if (avx2) {
            const geom_tri_pair_t *q[2] = {&q2[0], &q2[1]};
            double t[4], b1[4], b2[4];
            int m = tri4_call(q, &r, &pre, r.tmax, t, b1, b2);
            for (int j = 0; j < 4; j++) {
                assert_int_equal((m >> j) & 1, want[j]);
                if (want[j]) {
                    assert_true(same_bits(t[j], wt[j]));
                    assert_true(same_bits(b1[j], wb1[j]));
                    assert_true(same_bits(b2[j], wb2[j]));
                }
            }
        }
    }
    /* The cases are there: hits, hits on vertices and edges, flat
     * triangles, overflowing coordinates, origins on a triangle. */
    assert_true(hits > 50000);
    assert_true(edge_hits > 10000);
    assert_true(flat > 10000 && nonfinite > 10000 && at_origin > 10000);
    if (!avx2)
        print_message("test_tri_simd_lanes: no AVX2 on this CPU, geom_tri4() not tested\n");
}

/* geom_sph4() needs a caller compiled for AVX2, as geom_tri4(). */
static __attribute__((target("avx2"))) int sph4_call(const geom_sph_pair_t *const q[2],
                                                     const ray_t *r, double tmax, double *t)
{
    return geom_sph4_hit(q, r, tmax, t);
}

/* Random spheres and rays for the SIMD sphere kernels: rays at the
 * centre, at a random point of the sphere, tangent (at distance r from
 * the centre, both sides of it by an ulp), missing; origins on the
 * sphere (the near root within rounding of 0), inside, far away; huge,
 * tiny and zero radii, far spheres, coordinates whose squares overflow
 * (infinities inside the kernel), unnormalised and axis directions,
 * bounded intervals. Each lane must give geom_sphere()'s answer and, for
 * a hit, the same bits of t. */
static void test_sph_simd_lanes(void **state)
{
    (void)state;
    const bool avx2 = __builtin_cpu_supports("avx2");
    uint64_t seed = 41;
    long hits = 0, near_hits = 0, on_surface = 0, inside = 0, tangent = 0, big = 0;
    for (int it = 0; it < 200000; it++) {
        uint64_t sk;
        double scale = lane_scale(&seed, &sk);
        big += sk == 1;
        sphere_t sp[4];
        for (int j = 0; j < 4; j++) {
            sp[j].c = v3_scale(v3(rng_range(&seed, -4, 4), rng_range(&seed, -4, 4),
                                  rng_range(&seed, -4, 4)), scale);
            uint64_t rk = rng_next(&seed) % 10;
            sp[j].r = scale * (rk == 0 ? 0 : rk == 1 ? 1e-9 : rk == 2 ? 1e6 : rng_range(&seed, 0.1, 3));
            sp[j].material = 0;
            if (rk == 3 && j > 0) /* the same sphere as the previous lane */
                sp[j] = sp[j - 1];
            if (rk == 4) /* a far sphere */
                sp[j].c = v3_add(sp[j].c, v3_scale(rng_dir(&seed), 1e7 * scale));
        }
        /* The ray is aimed at one of the spheres. */
        int jt = (int)(rng_next(&seed) % 4);
        const sphere_t *st = &sp[jt];
        ray_t r;
        uint64_t kind = rng_next(&seed) % 8;
        vec3 n = rng_dir(&seed);
        vec3 surf = v3_add(st->c, v3_scale(n, st->r));
        if (kind == 0) { /* origin on the sphere */
            r.o = surf;
            r.d = rng_dir(&seed);
            on_surface++;
        } else if (kind == 1) { /* inside */
            r.o = v3_add(st->c, v3_scale(rng_dir(&seed), st->r * rng_unit(&seed)));
            r.d = rng_dir(&seed);
            inside++;
        } else if (kind == 2) { /* tangent: along a direction normal to n at surf */
            vec3 tdir, b;
            v3_frame(n, &tdir, &b);
            double ulp = nextafter(1.0, 2.0) - 1.0;
            double e = rng_next(&seed) % 3 == 0 ? 0 : (rng_next(&seed) % 2 ? ulp : -ulp);
            vec3 p = v3_add(st->c, v3_scale(n, st->r * (1 + e)));
            r.o = v3_add(p, v3_scale(tdir, -(st->r + scale) * rng_range(&seed, 0.5, 4)));
            r.d = tdir;
            tangent++;
        } else {
            vec3 target = kind == 3 ? st->c : surf;
            if (kind == 4)
                target = v3_add(surf, v3_scale(rng_dir(&seed), st->r * 0.01));
            r.o = v3_add(target, v3_scale(rng_dir(&seed), (st->r + scale) * rng_range(&seed, 1, 30)));
            r.d = v3_sub(target, r.o);
            if (kind == 5)
                r.d = v3_scale(r.d, 1e3);
            else if (kind == 6)
                r.d = v3(0, 0, r.d.z < 0 ? -1 : 1);
        }
        r.tmin = rng_next(&seed) % 4 == 0 ? rng_range(&seed, 0, 0.5) : 0;
        r.tmax = rng_next(&seed) % 4 == 0 ? rng_range(&seed, 0, 1.5) : INFINITY;

        geom_sph_pair_t q2[2];
        bool want[4];
        double wt[4];
        for (int j = 0; j < 4; j++) {
            geom_sph_pair_set(&q2[j / 2], j % 2, &sp[j]);
            want[j] = geom_sphere(&sp[j], &r, r.tmax, &wt[j]);
            hits += want[j];
            /* a hit at the near root: the ray's origin is outside */
            near_hits += want[j] && v3_len2(v3_sub(r.o, sp[j].c)) > sp[j].r * sp[j].r;
        }
        for (int half = 0; half < 2; half++) {
            const geom_sph_pair_t *q[2] = {&q2[half], &q2[half]};
            double t[2];
            int m = geom_sph2_hit(q, &r, r.tmax, t);
            for (int l = 0; l < 2; l++) {
                int j = 2 * half + l;
                assert_int_equal((m >> l) & 1, want[j]);
                if (want[j])
                    assert_true(same_bits(t[l], wt[j]));
            }
        }
        if (avx2) {
            const geom_sph_pair_t *q[2] = {&q2[0], &q2[1]};
            double t[4];
            int m = sph4_call(q, &r, r.tmax, t);
            for (int j = 0; j < 4; j++) {
                assert_int_equal((m >> j) & 1, want[j]);
                if (want[j])
                    assert_true(same_bits(t[j], wt[j]));
            }
        }
    }
    /* The cases are there. */
    assert_true(hits > 50000 && near_hits > 20000);
    assert_true(on_surface > 20000 && inside > 20000 && tangent > 20000 && big > 10000);
    if (!avx2)
        print_message("test_sph_simd_lanes: no AVX2 on this CPU, geom_sph4() not tested\n");
}
#endif

/* ---- spheres ------------------------------------------------------------ */

static void test_sphere_basic(void **state)
{
    (void)state;
    sphere_t s = {v3(1, 2, 3), 2, 0};
    double t = 0;
    ray_t r = mkray(v3(1, 2, -7), v3(0, 0, 1));
    assert_true(geom_sphere(&s, &r, INFINITY, &t));
    assert_true(t == 8);
    /* Inside: the far root. */
    r = mkray(v3(1, 2, 3), v3(0, 0, 1));
    assert_true(geom_sphere(&s, &r, INFINITY, &t));
    assert_true(t == 2);
    /* tmax before the near root: no hit; between roots: none either. */
    r = mkray(v3(1, 2, -7), v3(0, 0, 1));
    assert_false(geom_sphere(&s, &r, 8, &t));
    r.tmin = 8;
    assert_true(geom_sphere(&s, &r, INFINITY, &t));
    assert_true(t == 12);
    /* Behind and beside: misses. */
    r = mkray(v3(1, 2, -7), v3(0, 0, -1));
    assert_false(geom_sphere(&s, &r, INFINITY, &t));
    r = mkray(v3(3.5, 2, -7), v3(0, 0, 1));
    assert_false(geom_sphere(&s, &r, INFINITY, &t));
    /* Non-unit direction. */
    r = mkray(v3(1, 2, -7), v3(0, 0, 4));
    assert_true(geom_sphere(&s, &r, INFINITY, &t));
    assert_true(t == 2);
}

/* Tangent and near-tangent rays, and origins on the surface. */
static void test_sphere_grazing(void **state)
{
    (void)state;
    sphere_t s = {v3(0, 0, 0), 1, 0};
    double t = NAN;
    /* Exactly tangent: hit or miss, no NaN, t at the tangent point. */
    ray_t r = mkray(v3(1, 0, -5), v3(0, 0, 1));
    if (geom_sphere(&s, &r, INFINITY, &t))
        assert_true(fabs(t - 5) < 1e-6);
    r = mkray(v3(1 + 1e-15, 0, -5), v3(0, 0, 1));
    assert_false(geom_sphere(&s, &r, INFINITY, &t) && isnan(t));
    r = mkray(v3(1 - 1e-9, 0, -5), v3(0, 0, 1));
    assert_true(geom_sphere(&s, &r, INFINITY, &t));
    assert_true(fabs(t - 5) < 1e-3);
    /* Origin on the surface heading out: no hit (tmin = 0). Heading in: the
     * other side. */
    r = mkray(v3(0, 0, -1), v3(0, 0, -1));
    assert_false(geom_sphere(&s, &r, INFINITY, &t));
    r = mkray(v3(0, 0, -1), v3(0, 0, 1));
    assert_true(geom_sphere(&s, &r, INFINITY, &t));
    assert_true(t == 2);
    /* Zero direction: a miss, not NaN. */
    r = mkray(v3(0, 0, -5), v3(0, 0, 0));
    assert_false(geom_sphere(&s, &r, INFINITY, &t));
}

/* ---- planes ------------------------------------------------------------- */

static void test_plane(void **state)
{
    (void)state;
    plane_t p;
    memset(&p, 0, sizeof p);
    p.n = v3(0, 1, 0);
    p.origin = v3(5, -1, 7);
    p.d = -1;
    double t = 0;
    ray_t r = mkray(v3(0, 3, 0), v3(0, -1, 0));
    assert_true(geom_plane(&p, &r, INFINITY, &t));
    assert_true(t == 4);
    r = mkray(v3(0, 3, 0), v3(0, 1, 0));
    assert_false(geom_plane(&p, &r, INFINITY, &t));
    r = mkray(v3(0, 3, 0), v3(1, 0, 0)); /* parallel */
    assert_false(geom_plane(&p, &r, INFINITY, &t));
    r = mkray(v3(0, -1, 0), v3(1, 0, 0)); /* in the plane */
    assert_false(geom_plane(&p, &r, INFINITY, &t));
    r = mkray(v3(0, -3, 0), v3(0, 0.5, 0)); /* from below, non-unit */
    assert_true(geom_plane(&p, &r, INFINITY, &t));
    assert_true(t == 4);
    assert_false(geom_plane(&p, &r, 4, &t));
}

/* ---- cones -------------------------------------------------------------- */

static void test_cone_cylinder(void **state)
{
    (void)state;
    cone_t c = {v3(0, 0, 0), 1, v3(0, 0, 2), 1, 0};
    double t = 0;
    ray_t r = mkray(v3(-5, 0, 1), v3(1, 0, 0));
    assert_true(geom_cone(&c, &r, INFINITY, &t));
    assert_true(fabs(t - 4) < 1e-14);
    /* Above and below the height: misses (open, no caps). */
    r = mkray(v3(-5, 0, 2.5), v3(1, 0, 0));
    assert_false(geom_cone(&c, &r, INFINITY, &t));
    r = mkray(v3(-5, 0, -0.1), v3(1, 0, 0));
    assert_false(geom_cone(&c, &r, INFINITY, &t));
    /* Along the axis inside: parallel to the wall, no caps: miss. */
    r = mkray(v3(0.5, 0, -1), v3(0, 0, 1));
    assert_false(geom_cone(&c, &r, INFINITY, &t));
    /* From inside: the far wall. */
    r = mkray(v3(0, 0, 1), v3(1, 0, 0));
    assert_true(geom_cone(&c, &r, INFINITY, &t));
    assert_true(fabs(t - 1) < 1e-15);
    /* Entering through the open end, hitting the inner wall. */
    r = mkray(v3(0, 0, 3), v3(0.5, 0, -0.5));
    assert_true(geom_cone(&c, &r, INFINITY, &t));
    assert_true(fabs(t - 2) < 1e-14);
}

static void test_cone_pointed(void **state)
{
    (void)state;
    /* Cone: radius 1 at z = 0 to a point at z = 1 (tilted axis variant below). */
    cone_t c = {v3(0, 0, 0), 1, v3(0, 0, 1), 0, 0};
    double t = 0;
    ray_t r = mkray(v3(-5, 0, 0.5), v3(1, 0, 0));
    assert_true(geom_cone(&c, &r, INFINITY, &t));
    assert_true(fabs(t - 4.5) < 1e-14);
    /* The mirrored nappe above the apex is not part of the cone. */
    r = mkray(v3(-5, 0, 1.5), v3(1, 0, 0));
    assert_false(geom_cone(&c, &r, INFINITY, &t));
    /* Parallel to a generator line (the linear case a = 0). */
    r = mkray(v3(-1, 0, 1.5), v3(1, 0, -1));
    double tt = NAN;
    bool hit = geom_cone(&c, &r, INFINITY, &tt);
    assert_true(hit);
    vec3 p = v3_madd(r.o, r.d, tt);
    assert_true(fabs(hypot(p.x, p.y) - (1 - p.z)) < 1e-12);
    /* Through the apex along the axis: no NaN. */
    r = mkray(v3(0, 0, 5), v3(0, 0, -1));
    tt = 0;
    if (geom_cone(&c, &r, INFINITY, &tt))
        assert_false(isnan(tt));
    /* A tilted, offset truncated cone: hits lie on its surface. */
    cone_t k = {v3(1, 2, 3), 0.5, v3(2, 4, 3.5), 1.5, 0};
    vec3 ax = v3_sub(k.apex, k.base);
    double hh = v3_len(ax);
    vec3 w = v3_scale(ax, 1 / hh);
    uint64_t seed = 3;
    int hits = 0;
    for (int i = 0; i < 10000; i++) {
        vec3 target = v3_add(k.base, v3_scale(ax, rng_unit(&seed)));
        vec3 o = v3_add(target, v3_scale(rng_dir(&seed), 6));
        ray_t q = mkray(o, v3_norm(v3_sub(target, o)));
        if (geom_cone(&k, &q, INFINITY, &tt)) {
            hits++;
            vec3 f = v3_sub(v3_madd(q.o, q.d, tt), k.base);
            double h = v3_dot(f, w);
            double rad = v3_len(v3_madd(f, w, -h));
            assert_true(h >= -1e-12 && h <= hh + 1e-12);
            assert_true(fabs(rad - (k.rb + (k.ra - k.rb) * h / hh)) < 1e-9);
        }
    }
    assert_true(hits > 1000);
}

/* ---- tie-break and counters --------------------------------------------- */

static void test_prim_update_tiebreak(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_default_material(s);
    /* Two identical spheres: the lower id wins whatever the order. */
    assert_int_equal(scene_add_sphere(s, v3(0, 0, 0), 1, m, NULL, 0), 0);
    assert_int_equal(scene_add_sphere(s, v3(0, 0, 0), 1, m, NULL, 0), 1);
    assert_int_equal(scene_add_sphere(s, v3(0, 0, -10), 1, m, NULL, 0), 2);
    ray_t r = mkray(v3(0, 0, 5), v3(0, 0, -1));
    ray_pre_t pre;
    geom_ray_pre(&r, &pre);
    counters_t c;
    memset(&c, 0, sizeof c);
    hit_t h = {r.tmax, PRIM_NONE, 0, 0, INST_NONE};
    assert_true(geom_prim_update(s, PRIM_ID(PRIM_SPHERE, 1), &r, &pre, &h, &c));
    assert_true(geom_prim_update(s, PRIM_ID(PRIM_SPHERE, 0), &r, &pre, &h, &c));
    assert_false(geom_prim_update(s, PRIM_ID(PRIM_SPHERE, 1), &r, &pre, &h, &c));
    assert_false(geom_prim_update(s, PRIM_ID(PRIM_SPHERE, 2), &r, &pre, &h, &c));
    assert_int_equal(h.prim, PRIM_ID(PRIM_SPHERE, 0));
    assert_true(h.t == 4);
    assert_int_equal(c.tests_sphere, 4);
    assert_int_equal(c.tests_tri + c.tests_cone + c.tests_plane, 0);
    /* NULL counters are allowed. */
    hit_t h2 = {r.tmax, PRIM_NONE, 0, 0, INST_NONE};
    assert_true(geom_prim_update(s, PRIM_ID(PRIM_SPHERE, 2), &r, &pre, &h2, NULL));
    assert_true(h2.t == 14);
    scene_destroy(&s);
    assert_null(s);
}

/* ---- surfaces ----------------------------------------------------------- */

static void test_surface_tri(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    add_default_material(s);
    uint32_t m = add_default_material(s);
    vec3 n0 = v3(0, 0, 1), n1 = v3(1, 0, 1), n2 = v3(0, 0, -1); /* n0 + n2 cancel */
    vec2 t0 = {0, 0}, t1 = {2, 0}, t2 = {0, 4};
    /* tri 0: flat, no uv; tri 1: smooth with uv; tri 2: normals opposite ng */
    scene_add_vertex(s, v3(0, 0, 0), NULL, NULL, NULL, 0);
    scene_add_vertex(s, v3(1, 0, 0), NULL, NULL, NULL, 0);
    scene_add_vertex(s, v3(0, 1, 0), NULL, NULL, NULL, 0);
    scene_add_vertex(s, v3(0, 0, 0), &n0, &t0, NULL, 0);
    scene_add_vertex(s, v3(1, 0, 0), &n1, &t1, NULL, 0);
    scene_add_vertex(s, v3(0, 1, 0), &n2, &t2, NULL, 0);
    vec3 nd = v3(0, 0, -1);
    scene_add_vertex(s, v3(0, 0, 0), &nd, NULL, NULL, 0);
    scene_add_vertex(s, v3(1, 0, 0), &nd, NULL, NULL, 0);
    scene_add_vertex(s, v3(0, 1, 0), &nd, NULL, NULL, 0);
    assert_int_equal(scene_add_tri(s, 0, 1, 2, m, NULL, 0), 0);
    assert_int_equal(scene_add_tri(s, 3, 4, 5, m, NULL, 0), 1);
    assert_int_equal(scene_add_tri(s, 6, 7, 8, m, NULL, 0), 2);
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);

    ray_t r = mkray(v3(0.25, 0.5, 2), v3(0, 0, -1));
    hit_t h = {2, PRIM_ID(PRIM_TRI, 0), 0.25, 0.5, INST_NONE};
    surface_t sf;
    geom_surface(s, &r, &h, &sf);
    assert_true(fabs(sf.p.x - 0.25) < 1e-15 && fabs(sf.p.y - 0.5) < 1e-15 && sf.p.z == 0);
    assert_true(sf.ng.x == 0 && sf.ng.y == 0 && sf.ng.z == 1); /* counter-clockwise front */
    assert_true(sf.ns.z == 1);
    assert_true(sf.u == 0.25 && sf.v == 0.5); /* barycentrics */
    assert_int_equal(sf.material, m);

    h.prim = PRIM_ID(PRIM_TRI, 1);
    geom_surface(s, &r, &h, &sf);
    /* n = 0.25 n0 + 0.25 n1 + 0.5 n2 = (0.25, 0, 0) */
    assert_true(fabs(sf.ns.x - 1) < 1e-15 && fabs(sf.ns.z) < 1e-15);
    assert_true(fabs(sf.u - 0.5) < 1e-15 && fabs(sf.v - 2) < 1e-15);
    assert_int_equal(sf.material, m); /* flags masked off */
    /* Where the interpolated normal vanishes: falls back to ng. */
    hit_t h0 = {2, PRIM_ID(PRIM_TRI, 1), 0, 0.5, INST_NONE};
    geom_surface(s, &r, &h0, &sf);
    assert_false(isnan(sf.ns.x) || isnan(sf.ns.y) || isnan(sf.ns.z));
    assert_true(sf.ns.z == 1);
    /* Vertex normals all against the winding: flipped into ng's side. */
    h.prim = PRIM_ID(PRIM_TRI, 2);
    geom_surface(s, &r, &h, &sf);
    assert_true(sf.ns.z == 1 && sf.ng.z == 1);
    scene_destroy(&s);
}

static void test_surface_sphere_plane_cone(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_default_material(s);
    scene_add_sphere(s, v3(1, 1, 1), 2, m, NULL, 0);
    scene_add_plane(s, v3(0, 0, -3), v3(0, 0, 2), m, NULL, 0);
    scene_add_cone(s, v3(0, 0, 0), 1, v3(0, 0, 2), 1, m, NULL, 0);
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);

    /* Sphere poles: no NaN, v = 0 / 1, u in [0, 1). */
    ray_t r = mkray(v3(1, 1, 10), v3(0, 0, -1));
    hit_t h = {7, PRIM_ID(PRIM_SPHERE, 0), 0, 0, INST_NONE};
    surface_t sf;
    geom_surface(s, &r, &h, &sf);
    assert_true(sf.v == 0 && sf.u >= 0 && sf.u < 1);
    assert_true(sf.ng.z == 1 && sf.p.z == 3);
    r = mkray(v3(1, 1, -10), v3(0, 0, 1));
    h.t = 9;
    geom_surface(s, &r, &h, &sf);
    assert_true(sf.v == 1 && sf.u >= 0 && sf.u < 1 && sf.ng.z == -1);
    /* Equator along -x: u = 0.5, v = 0.5; along -y: u = 0.75. */
    r = mkray(v3(-10, 1, 1), v3(1, 0, 0));
    h.t = 9;
    geom_surface(s, &r, &h, &sf);
    assert_true(fabs(sf.u - 0.5) < 1e-15 && fabs(sf.v - 0.5) < 1e-15);
    r = mkray(v3(1, -10, 1), v3(0, 1, 0));
    geom_surface(s, &r, &h, &sf);
    assert_true(fabs(sf.u - 0.75) < 1e-15);
    /* Re-projected onto the sphere even from a slightly wrong t. */
    h.t = 9 + 1e-9;
    geom_surface(s, &r, &h, &sf);
    assert_true(fabs(v3_len(v3_sub(sf.p, v3(1, 1, 1))) - 2) < 1e-15);
    assert_int_equal(sf.material, m);

    /* Plane: normal, point in the plane, uv along the texture axes. */
    const plane_t *pl = &s->planes[0];
    r = mkray(v3(2, 3, 5), v3(0, 0, -1));
    h.prim = PRIM_ID(PRIM_PLANE, 0);
    h.t = 8;
    geom_surface(s, &r, &h, &sf);
    assert_true(sf.ng.z == 1 && sf.p.z == -3);
    assert_true(fabs(sf.u - v3_dot(v3(2, 3, 0), pl->tu)) < 1e-15);
    assert_true(fabs(sf.v - v3_dot(v3(2, 3, 0), pl->tv)) < 1e-15);

    /* Cylinder: outward normal perpendicular to the axis, v along it. */
    r = mkray(v3(-5, 0, 0.5), v3(1, 0, 0));
    h.prim = PRIM_ID(PRIM_CONE, 0);
    h.t = 4;
    geom_surface(s, &r, &h, &sf);
    assert_true(fabs(sf.ng.x + 1) < 1e-15 && fabs(sf.ng.z) < 1e-15);
    assert_true(fabs(sf.v - 0.25) < 1e-15);
    assert_true(sf.u >= 0 && sf.u < 1);
    /* From inside, the normal still points out. */
    r = mkray(v3(0, 0, 1), v3(1, 0, 0));
    h.t = 1;
    geom_surface(s, &r, &h, &sf);
    assert_true(fabs(sf.ng.x - 1) < 1e-15);
    scene_destroy(&s);
}

static void test_surface_cone_slope(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_default_material(s);
    scene_add_cone(s, v3(0, 0, 0), 1, v3(0, 0, 1), 0, m, NULL, 0);
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    ray_t r = mkray(v3(5, 0, 0.5), v3(-1, 0, 0));
    hit_t h = {4.5, PRIM_ID(PRIM_CONE, 0), 0, 0, INST_NONE};
    surface_t sf;
    geom_surface(s, &r, &h, &sf);
    /* 45 degree cone: normal (1, 0, 1) / sqrt 2. */
    assert_true(fabs(sf.ng.x - sqrt(0.5)) < 1e-15 && fabs(sf.ng.z - sqrt(0.5)) < 1e-15);
    assert_true(fabs(sf.v - 0.5) < 1e-15 && fabs(sf.p.x - 0.5) < 1e-15);
    /* At the apex: no NaN. */
    r = mkray(v3(0, 0, 5), v3(0, 0, -1));
    h.t = 4;
    geom_surface(s, &r, &h, &sf);
    assert_true(v3_finite(sf.ng) && v3_finite(sf.p) && isfinite(sf.u) && isfinite(sf.v));
    scene_destroy(&s);
}

/* ---- bounds ------------------------------------------------------------- */

static bool inside(vec3 p, vec3 lo, vec3 hi)
{
    return p.x >= lo.x && p.y >= lo.y && p.z >= lo.z && p.x <= hi.x && p.y <= hi.y &&
           p.z <= hi.z;
}

static void test_bounds(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    uint32_t m = add_default_material(s);
    scene_add_sphere(s, v3(1, 2, 3), 0.5, m, NULL, 0);
    scene_add_cone(s, v3(1, 2, 3), 0.5, v3(2, 4, 3.5), 1.5, m, NULL, 0);
    scene_add_vertex(s, v3(0, 0, 0), NULL, NULL, NULL, 0);
    scene_add_vertex(s, v3(1, -2, 0), NULL, NULL, NULL, 0);
    scene_add_vertex(s, v3(0.5, 1, 4), NULL, NULL, NULL, 0);
    scene_add_tri(s, 0, 1, 2, m, NULL, 0);
    vec3 lo, hi;
    geom_bounds(s, PRIM_ID(PRIM_SPHERE, 0), &lo, &hi);
    assert_true(lo.x == 0.5 && lo.y == 1.5 && lo.z == 2.5 && hi.x == 1.5 && hi.z == 3.5);
    geom_bounds(s, PRIM_ID(PRIM_TRI, 0), &lo, &hi);
    assert_true(lo.x == 0 && lo.y == -2 && lo.z == 0 && hi.x == 1 && hi.y == 1 && hi.z == 4);
    /* Cone: every point of its surface is inside, and the box is tight
     * (each face touched within 1e-9). */
    const cone_t *c = &s->cones[0];
    geom_bounds(s, PRIM_ID(PRIM_CONE, 0), &lo, &hi);
    vec3 ax = v3_sub(c->apex, c->base), tu, tv;
    v3_frame(v3_norm(ax), &tu, &tv);
    vec3 plo = v3(INFINITY, INFINITY, INFINITY), phi = v3_neg(plo);
    for (int i = 0; i <= 100; i++)
        for (int j = 0; j < 360; j++) {
            double f = i / 100.0, a = j * 3.14159265358979323846 / 180;
            double rad = c->rb + (c->ra - c->rb) * f;
            vec3 p = v3_add(v3_add(c->base, v3_scale(ax, f)),
                            v3_add(v3_scale(tu, rad * cos(a)), v3_scale(tv, rad * sin(a))));
            assert_true(inside(p, v3_sub(lo, v3(1e-12, 1e-12, 1e-12)),
                               v3_add(hi, v3(1e-12, 1e-12, 1e-12))));
            plo = v3_min(plo, p);
            phi = v3_max(phi, p);
        }
    assert_true(v3_maxabs(v3_sub(plo, lo)) < 1e-3 && v3_maxabs(v3_sub(phi, hi)) < 1e-3);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tri_hit_barycentrics),
        cmocka_unit_test(test_tri_miss),
        cmocka_unit_test(test_tri_grazing),
        cmocka_unit_test(test_tri_watertight_diagonal),
        cmocka_unit_test(test_tri_watertight_fan),
        cmocka_unit_test(test_tri_degenerate),
#if GEOM_HAVE_TRI4
        cmocka_unit_test(test_tri_simd_lanes),
        cmocka_unit_test(test_sph_simd_lanes),
#endif
        cmocka_unit_test(test_sphere_basic),
        cmocka_unit_test(test_sphere_grazing),
        cmocka_unit_test(test_plane),
        cmocka_unit_test(test_cone_cylinder),
        cmocka_unit_test(test_cone_pointed),
        cmocka_unit_test(test_prim_update_tiebreak),
        cmocka_unit_test(test_surface_tri),
        cmocka_unit_test(test_surface_sphere_plane_cone),
        cmocka_unit_test(test_surface_cone_slope),
        cmocka_unit_test(test_bounds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
