/*
 * test_stability_geom.c - numerical stability of the geometry kernels at
 * scales where textbook formulas break down. Each test says what naive
 * code would do; several compute the naive answer too and check that it
 * does go wrong, so the test is known to be sharp.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "accel/accel.h"
#include "base/ray.h"
#include "scene/geom.h"
#include "scene/scene.h"
#include "support/rng.h"


/* Two unit vectors perpendicular to unit d. */
static void perp(vec3 d, vec3 *a, vec3 *b) { v3_frame(d, a, b); }

/* Naive sphere test: a t^2 + b t + c with b^2 - 4ac in world terms. */
static bool naive_sphere(const sphere_t *s, const ray_t *r, double *t)
{
    vec3 f = v3_sub(r->o, s->c);
    double a = v3_dot(r->d, r->d), b = 2 * v3_dot(f, r->d), c = v3_dot(f, f) - s->r * s->r;
    double disc = b * b - 4 * a * c;
    if (disc < 0)
        return false;
    double t0 = (-b - sqrt(disc)) / (2 * a);
    if (t0 > r->tmin) {
        *t = t0;
        return true;
    }
    double t1 = (-b + sqrt(disc)) / (2 * a);
    if (t1 > r->tmin) {
        *t = t1;
        return true;
    }
    return false;
}

/* Unit sphere seen from 10 to 1e6 radii away, rays with impact parameter
 * h near the silhouette (|h - 1| from 1e-3 down to 1e-7) and anywhere.
 * Naive b^2 - 4ac subtracts two numbers of size D^2: at D = 1e6 its error
 * is about 1e-4, so rays within ~5e-5 of the silhouette are misclassified.
 * The stable discriminant r^2 - |f + b' d|^2 is accurate to ~1e-10 there.
 * Hit/miss and t agree with a long double reference. */
static void test_sphere_far_away(void **state)
{
    (void)state;
    sphere_t s = {v3(0, 0, 0), 1, 0};
    uint64_t seed = 1;
    long wrong = 0, naive_wrong = 0, n = 0;
    for (double dist = 10; dist <= 1e6; dist *= 10) {
        for (int i = 0; i < 20000; i++) {
            vec3 d = rng_dir(&seed), a, b;
            perp(d, &a, &b);
            double h;
            if (i % 2) {
                double e = pow(10, -3 - 4 * rng_unit(&seed)) * (rng_next(&seed) & 1 ? 1 : -1);
                h = 1 + e;
            } else {
                h = 2 * rng_unit(&seed);
                if (fabs(h - 1) < 1e-7)
                    continue;
            }
            double phi = 6.283185307179586 * rng_unit(&seed);
            vec3 off = v3_add(v3_scale(a, h * cos(phi)), v3_scale(b, h * sin(phi)));
            ray_t r = {v3_add(v3_scale(d, -dist), off), d, 0, INFINITY};
            /* Reference: the exact geometry in long double. */
            long double ox = r.o.x, oy = r.o.y, oz = r.o.z, dx = d.x, dy = d.y, dz = d.z;
            long double bb = -(ox * dx + oy * dy + oz * dz);
            long double dd = dx * dx + dy * dy + dz * dz;
            long double px = ox + bb / dd * dx, py = oy + bb / dd * dy, pz = oz + bb / dd * dz;
            long double disc = dd * (1.0L - (px * px + py * py + pz * pz));
            bool ref = disc >= 0;
            long double tref = ref ? (bb - sqrtl(disc)) / dd : 0;
            double t = 0, tn = 0;
            bool hit = geom_sphere(&s, &r, INFINITY, &t);
            if (hit != ref || (hit && fabsl(t - tref) > 1e-9L * tref))
                wrong++;
            bool nh = naive_sphere(&s, &r, &tn);
            naive_wrong += nh != ref;
            n++;
        }
    }
    assert_true(n > 100000);
    assert_int_equal(wrong, 0);
    assert_true(naive_wrong > 100); /* the test is sharp */
}

/* A ray leaving a sphere from a spawned origin (ray_offset of the surface
 * point and its error bound, as geom_surface() gives it) must not hit the same sphere again when it heads outward, and
 * must reach the far side (t of a chord, not ~0) when it heads inward;
 * spheres of radius 1e-3 to 1e6 centred up to 1e6 away. Naive code with
 * c = |f|^2 - r^2 (cancelling) and a fixed epsilon reports t ~ 1e-10
 * self-hits ("acne") at large radii and misses thin chords at small ones. */
static void test_sphere_spawn_no_acne(void **state)
{
    (void)state;
    uint64_t seed = 2;
    long self_hits = 0, lost = 0;
    for (double rad = 1e-3; rad <= 1e6; rad *= 10) {
        for (int i = 0; i < 5000; i++) {
            sphere_t s = {v3_scale(rng_dir(&seed), 1e6 * rng_unit(&seed)), rad, 0};
            vec3 n = rng_dir(&seed);
            vec3 p = v3_madd(s.c, n, rad);
            vec3 perr = v3_add(v3_scale(v3(fabs(n.x), fabs(n.y), fabs(n.z)), RAY_GAMMA(6) * rad),
                               v3_scale(v3(fabs(p.x), fabs(p.y), fabs(p.z)), RAY_GAMMA(1)));
            vec3 d = rng_dir(&seed);
            if (fabs(v3_dot(d, n)) < 1e-3)
                continue;
            ray_t r = ray_spawn(p, perr, n, d);
            double t = 0;
            bool hit = geom_sphere(&s, &r, INFINITY, &t);
            if (v3_dot(d, n) > 0) {
                self_hits += hit;
            } else {
                double chord = -2 * rad * v3_dot(d, n);
                lost += !hit || fabs(t - chord) > 1e-6 * rad + 1e-9 * v3_maxabs(p);
            }
        }
    }
    assert_int_equal(self_hits, 0);
    assert_int_equal(lost, 0);
}

/* Spawned rays off a triangle hit point never re-hit the triangle, at
 * any scale (triangle size 1e-4..1e4, placed up to 1e7 from the origin).
 * With a fixed epsilon (t > 1e-4) small triangles lose real hits and
 * far-away ones self-intersect. */
static void test_tri_spawn_no_acne(void **state)
{
    (void)state;
    uint64_t seed = 3;
    long self_hits = 0, n = 0;
    for (double size = 1e-4; size <= 1e4; size *= 10) {
        for (int i = 0; i < 5000; i++) {
            vec3 c = v3_scale(rng_dir(&seed), 1e7 * rng_unit(&seed));
            vec3 p0 = v3_madd(c, rng_dir(&seed), size), p1 = v3_madd(c, rng_dir(&seed), size),
                 p2 = v3_madd(c, rng_dir(&seed), size);
            vec3 ng = v3_norm(v3_cross(v3_sub(p1, p0), v3_sub(p2, p0)));
            if (v3_is_zero(ng))
                continue;
            /* Hit it with a ray from outside, then spawn from the hit. */
            double b1 = 0.1 + 0.4 * rng_unit(&seed), b2 = 0.1 + 0.4 * rng_unit(&seed);
            vec3 target = v3_add(v3_add(v3_scale(p0, 1 - b1 - b2), v3_scale(p1, b1)),
                                 v3_scale(p2, b2));
            vec3 o = v3_madd(target, rng_dir(&seed), 3 * size);
            ray_t r = {o, v3_norm(v3_sub(target, o)), 0, INFINITY};
            ray_pre_t pre;
            geom_ray_pre(&r, &pre);
            double t, u, v;
            if (!geom_tri(p0, p1, p2, &r, &pre, INFINITY, &t, &u, &v))
                continue;
            vec3 q0 = v3_scale(p0, 1 - u - v), q1 = v3_scale(p1, u), q2 = v3_scale(p2, v);
            vec3 p = v3_add(v3_add(q0, q1), q2);
            vec3 perr = v3_scale(v3(fabs(q0.x) + fabs(q1.x) + fabs(q2.x),
                                    fabs(q0.y) + fabs(q1.y) + fabs(q2.y),
                                    fabs(q0.z) + fabs(q1.z) + fabs(q2.z)),
                                 RAY_GAMMA(7));
            /* Reflection-like (back to the side it came from) and
             * transmission-like (through) directions. */
            for (int k = 0; k < 2; k++) {
                vec3 d = rng_dir(&seed);
                double side = v3_dot(r.d, ng) < 0 ? 1 : -1; /* side the ray came from */
                if (k)
                    side = -side;
                if (v3_dot(d, ng) * side < 0)
                    d = v3_neg(d);
                if (fabs(v3_dot(d, ng)) < 1e-3)
                    continue;
                ray_t q = ray_spawn(p, perr, ng, d);
                ray_pre_t qp;
                geom_ray_pre(&q, &qp);
                self_hits += geom_tri(p0, p1, p2, &q, &qp, INFINITY, &t, &u, &v);
                n++;
            }
        }
    }
    assert_true(n > 50000);
    assert_int_equal(self_hits, 0);
}

/* A plane far from the origin (1e8) hit from 1e-3 away: t computed
 * relative to the plane's point only cancels terms of the size of the
 * in-plane offset (~10), so it is accurate to ~1e-12 relative; naive
 * (d - n.o) / n.d subtracts two numbers of size 1e8, off by ~1e-8
 * absolute, ~1e-5 relative. */
static void test_plane_far(void **state)
{
    (void)state;
    uint64_t seed = 4;
    double worst = 0, naive_worst = 0;
    for (int i = 0; i < 10000; i++) {
        plane_t p;
        memset(&p, 0, sizeof p);
        p.n = rng_dir(&seed);
        p.origin = v3_add(v3(1e8, -3e7, 5e7), v3_scale(rng_dir(&seed), 100));
        p.d = v3_dot(p.n, p.origin);
        vec3 d = rng_dir(&seed);
        if (fabs(v3_dot(d, p.n)) < 0.1)
            continue;
        double dist = 1e-3 * (0.5 + rng_unit(&seed));
        /* Origin: a point near the plane's point, dist above along n. */
        vec3 a, b;
        perp(p.n, &a, &b);
        vec3 o = v3_add(v3_add(p.origin, v3_scale(a, 10 * rng_unit(&seed))), v3_scale(p.n, dist));
        if (v3_dot(d, p.n) > 0)
            d = v3_neg(d);
        ray_t r = {o, d, 0, INFINITY};
        long double num = 0, den = 0;
        long double po[3] = {p.origin.x, p.origin.y, p.origin.z}, oo[3] = {o.x, o.y, o.z};
        long double nn[3] = {p.n.x, p.n.y, p.n.z}, dv[3] = {d.x, d.y, d.z};
        for (int k = 0; k < 3; k++) {
            num += nn[k] * (po[k] - oo[k]);
            den += nn[k] * dv[k];
        }
        long double tref = num / den;
        double t = 0;
        assert_true(geom_plane(&p, &r, INFINITY, &t));
        double err = (double)(fabsl(t - tref) / tref);
        worst = err > worst ? err : worst;
        double tn = (p.d - v3_dot(p.n, o)) / v3_dot(p.n, d);
        double nerr = (double)(fabsl(tn - tref) / tref);
        naive_worst = nerr > naive_worst ? nerr : naive_worst;
    }
    print_message("plane: worst relative error %.3g, naive %.3g\n", worst, naive_worst);
    assert_true(worst < 1e-10);
    assert_true(naive_worst > 1e-8);
}

/* A cone far from the origin (1e6) hit from nearby: the hit point lies on
 * the surface to ~1e-9 of its radius. Computing the quadratic in world
 * coordinates (|o|^2 ~ 1e12 terms) loses ~1e-4 absolute. */
static void test_cone_far(void **state)
{
    (void)state;
    uint64_t seed = 5;
    long bad = 0, hits = 0;
    for (int i = 0; i < 20000; i++) {
        vec3 base = v3_add(v3(1e6, 2e6, -1e6), v3_scale(rng_dir(&seed), 10));
        vec3 ax = v3_scale(rng_dir(&seed), 1 + rng_unit(&seed));
        cone_t c = {base, 0.2 + rng_unit(&seed), v3_add(base, ax), rng_unit(&seed), 0};
        vec3 target = v3_add(base, v3_scale(ax, rng_unit(&seed)));
        vec3 o = v3_madd(target, rng_dir(&seed), 5);
        ray_t r = {o, v3_norm(v3_sub(target, o)), 0, INFINITY};
        double t = 0;
        if (!geom_cone(&c, &r, INFINITY, &t))
            continue;
        hits++;
        /* Check in long double, relative to the base. */
        long double f[3] = {(long double)o.x - base.x + t * (long double)r.d.x,
                            (long double)o.y - base.y + t * (long double)r.d.y,
                            (long double)o.z - base.z + t * (long double)r.d.z};
        long double hh = sqrtl((long double)ax.x * ax.x + (long double)ax.y * ax.y +
                               (long double)ax.z * ax.z);
        long double w[3] = {ax.x / hh, ax.y / hh, ax.z / hh};
        long double h = f[0] * w[0] + f[1] * w[1] + f[2] * w[2];
        long double q[3] = {f[0] - h * w[0], f[1] - h * w[1], f[2] - h * w[2]};
        long double rad = sqrtl(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
        long double want = c.rb + (c.ra - c.rb) * h / hh;
        bad += fabsl(rad - want) > 1e-9L || h < -1e-9L || h > hh + 1e-9L;
    }
    assert_true(hits > 10000);
    assert_int_equal(bad, 0);
}

/* A mesh of small triangles ~1e7 from the origin, where a float has a
 * resolution of 1: the BVH's float boxes (rounded outward) and slab test
 * still find exactly the brute-force hits. Rounding boxes to nearest
 * instead would cut off slivers of triangles and lose hits. */
static void test_bvh_far_from_origin(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    material_t m = material_default();
    assert_int_equal(scene_add_material(s, &m, NULL, 0), 0);
    uint64_t seed = 6;
    vec3 centre = v3(1.2345e7, -2.5e6, 7.77e6);
    for (int i = 0; i < 2000; i++) {
        vec3 c = v3_add(centre, v3_scale(rng_dir(&seed), 20 * rng_unit(&seed)));
        int v0 = scene_add_vertex(s, v3_madd(c, rng_dir(&seed), 0.7), NULL, NULL, NULL, 0);
        int v1 = scene_add_vertex(s, v3_madd(c, rng_dir(&seed), 0.7), NULL, NULL, NULL, 0);
        int v2 = scene_add_vertex(s, v3_madd(c, rng_dir(&seed), 0.7), NULL, NULL, NULL, 0);
        assert_true(scene_add_tri(s, (uint32_t)v0, (uint32_t)v1, (uint32_t)v2, 0, NULL, 0) >= 0);
    }
    for (int i = 0; i < 200; i++) {
        vec3 c = v3_add(centre, v3_scale(rng_dir(&seed), 20 * rng_unit(&seed)));
        assert_true(scene_add_sphere(s, c, 0.3 * rng_unit(&seed) + 1e-3, 0, NULL, 0) >= 0);
    }
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    accel_t *none = accel_build(s, ACCEL_NONE, err, sizeof err);
    accel_t *bvh = accel_build(s, ACCEL_BVH, err, sizeof err);
    assert_non_null(none);
    assert_non_null(bvh);
    long mismatches = 0, hits = 0;
    for (int i = 0; i < 30000; i++) {
        vec3 o = v3_add(centre, v3_scale(rng_dir(&seed), 30 * rng_unit(&seed)));
        vec3 target = v3_add(centre, v3_scale(rng_dir(&seed), 20 * rng_unit(&seed)));
        ray_t r = {o, v3_norm(v3_sub(target, o)), 0, INFINITY};
        hit_t a, b;
        bool x = accel_closest(none, s, &r, &a, NULL);
        bool y = accel_closest(bvh, s, &r, &b, NULL);
        mismatches += x != y || a.prim != b.prim || (x && a.t != b.t);
        hits += x;
    }
    assert_int_equal(mismatches, 0);
    assert_true(hits > 5000);
    accel_destroy(&none);
    accel_destroy(&bvh);
    scene_destroy(&s);
}

/* Tiny triangles (1e-20) next to huge spheres (radius 1e30) in one tree:
 * boxes padded relative to their own magnitude keep both exact. A fixed
 * absolute epsilon in the slab test (say 1e-9) would swallow the tiny
 * geometry whole and still be too small for the huge one. */
static void test_bvh_extreme_scales(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    material_t m = material_default();
    assert_int_equal(scene_add_material(s, &m, NULL, 0), 0);
    uint64_t seed = 8;
    for (int i = 0; i < 500; i++) {
        vec3 c = v3_scale(rng_dir(&seed), 1e-18 * rng_unit(&seed));
        int v0 = scene_add_vertex(s, v3_madd(c, rng_dir(&seed), 1e-20), NULL, NULL, NULL, 0);
        int v1 = scene_add_vertex(s, v3_madd(c, rng_dir(&seed), 1e-20), NULL, NULL, NULL, 0);
        int v2 = scene_add_vertex(s, v3_madd(c, rng_dir(&seed), 1e-20), NULL, NULL, NULL, 0);
        assert_true(scene_add_tri(s, (uint32_t)v0, (uint32_t)v1, (uint32_t)v2, 0, NULL, 0) >= 0);
    }
    for (int i = 0; i < 50; i++) {
        vec3 c = v3_scale(rng_dir(&seed), 1e31 * (1 + rng_unit(&seed)));
        assert_true(scene_add_sphere(s, c, 1e30 * (0.1 + rng_unit(&seed)), 0, NULL, 0) >= 0);
    }
    char err[256];
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    accel_t *none = accel_build(s, ACCEL_NONE, err, sizeof err);
    accel_t *bvh = accel_build(s, ACCEL_BVH, err, sizeof err);
    assert_non_null(none);
    assert_non_null(bvh);
    long mismatches = 0, tiny = 0, huge = 0;
    for (int i = 0; i < 40000; i++) {
        ray_t r;
        if (i % 2) { /* from near the tiny cluster, aimed into it */
            r.o = v3_scale(rng_dir(&seed), 3e-18);
            r.d = v3_norm(v3_sub(v3_scale(rng_dir(&seed), 1e-18 * rng_unit(&seed)), r.o));
        } else { /* from the origin outwards */
            r.o = v3(0, 0, 0);
            r.d = rng_dir(&seed);
        }
        r.tmin = 0;
        r.tmax = INFINITY;
        hit_t a, b;
        bool x = accel_closest(none, s, &r, &a, NULL);
        bool y = accel_closest(bvh, s, &r, &b, NULL);
        mismatches += x != y || a.prim != b.prim || (x && (a.t != b.t || a.b1 != b.b1));
        if (x && PRIM_KIND(a.prim) == PRIM_TRI)
            tiny++;
        if (x && PRIM_KIND(a.prim) == PRIM_SPHERE)
            huge++;
    }
    assert_int_equal(mismatches, 0);
    assert_true(tiny > 1000 && huge > 100);
    accel_destroy(&none);
    accel_destroy(&bvh);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sphere_far_away),
        cmocka_unit_test(test_sphere_spawn_no_acne),
        cmocka_unit_test(test_tri_spawn_no_acne),
        cmocka_unit_test(test_plane_far),
        cmocka_unit_test(test_cone_far),
        cmocka_unit_test(test_bvh_far_from_origin),
        cmocka_unit_test(test_bvh_extreme_scales),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
