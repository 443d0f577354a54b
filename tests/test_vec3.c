/*
 * test_vec3.c - vector math, transforms and ray offsets.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "base/ray.h"
#include "base/vec3.h"
#include "base/xform.h"

static void test_basic_ops(void **state)
{
    (void)state;
    vec3 a = v3(1, 2, 3), b = v3(-4, 5, 0.5);
    assert_true(v3_dot(a, b) == 1 * -4 + 2 * 5 + 3 * 0.5);
    vec3 c = v3_cross(a, b);
    assert_true(fabs(v3_dot(c, a)) < 1e-12 && fabs(v3_dot(c, b)) < 1e-12);
    assert_true(c.x == 2 * 0.5 - 3 * 5 && c.y == 3 * -4 - 1 * 0.5 && c.z == 1 * 5 - 2 * -4);
    assert_true(fabs(v3_len(v3_norm(b)) - 1) < 1e-15);
    /* the zero vector normalises to zero, never NaN */
    vec3 z = v3_norm(v3(0, 0, 0));
    assert_true(v3_finite(z) && v3_is_zero(z));
    vec3 m = v3_madd(a, b, 2);
    assert_true(m.x == -7 && m.y == 12 && m.z == 4);
    assert_true(v3_maxabs(v3(-9, 2, 3)) == 9);
}

static void test_reflect_and_frame(void **state)
{
    (void)state;
    vec3 n = v3(0, 0, 1);
    vec3 r = v3_reflect(v3_norm(v3(1, 0, -1)), n);
    assert_true(fabs(r.x - sqrt(0.5)) < 1e-15 && fabs(r.z - sqrt(0.5)) < 1e-15);
    const vec3 ns[] = {v3(0, 0, 1), v3(1, 0, 0), v3(0, -1, 0), v3_norm(v3(1, 1, 1)),
                       v3_norm(v3(-0.95, 0.1, 0.3))};
    for (size_t i = 0; i < sizeof ns / sizeof ns[0]; i++) {
        vec3 t, b;
        v3_frame(ns[i], &t, &b);
        assert_true(fabs(v3_dot(t, ns[i])) < 1e-14);
        assert_true(fabs(v3_dot(b, ns[i])) < 1e-14);
        assert_true(fabs(v3_dot(t, b)) < 1e-14);
        assert_true(fabs(v3_len(t) - 1) < 1e-14 && fabs(v3_len(b) - 1) < 1e-14);
    }
}

static void test_xform(void **state)
{
    (void)state;
    xform_t s = xform_scale(v3(2, 3, 4));
    xform_t r = xform_rotate(2, 90);
    xform_t t = xform_translate(v3(1, 0, -1));
    xform_t rs = xform_mul(&r, &s);
    xform_t all = xform_mul(&t, &rs); /* scale, then rotate, then translate */
    vec3 p = xform_point(&all, v3(1, 1, 1));
    /* (2,3,4) rotated 90 degrees about z is (-3,2,4), plus (1,0,-1) */
    assert_true(fabs(p.x - -2) < 1e-12 && fabs(p.y - 2) < 1e-12 && fabs(p.z - 3) < 1e-12);
    /* normals stay perpendicular to transformed tangents */
    vec3 n = v3_norm(v3(1, 1, 0)), tan = v3(1, -1, 0);
    vec3 n2 = xform_normal(&all, n);
    vec3 t2 = v3_sub(xform_point(&all, tan), xform_point(&all, v3(0, 0, 0)));
    assert_true(fabs(v3_dot(n2, t2)) < 1e-12);
    assert_true(fabs(v3_len(n2) - 1) < 1e-12);
    /* a mirroring transform keeps normals outward */
    xform_t mir = xform_scale(v3(-1, 1, 1));
    vec3 nm = xform_normal(&mir, v3(1, 0, 0));
    assert_true(nm.x == -1);
}

/* Naive spawning adds a fixed epsilon (say 1e-4) along the normal: that
 * jumps over whole objects in a scene at 1e-3 scale, and is smaller than
 * the rounding error of hit points far from the origin. ray_offset moves
 * the point by its error bound projected on the normal, rounded away: the
 * offset point is strictly on the requested side of the whole error box,
 * at every scale, and no further than needed (the projection plus a few
 * ulps). */
static void test_ray_offset_scales(void **state)
{
    (void)state;
    const double scales[] = {0, 1e-6, 1e-3, 1, 1e3, 1e6, 1e9};
    vec3 n = v3_norm(v3(0.3, -0.5, 0.8));
    for (size_t i = 0; i < sizeof scales / sizeof scales[0]; i++) {
        vec3 p = v3(scales[i], -scales[i] * 0.5, scales[i] * 0.25);
        vec3 perr = v3_scale(v3(1, 2, 3), 1e-16 * (scales[i] + 1e-3));
        double proj = fabs(n.x) * perr.x + fabs(n.y) * perr.y + fabs(n.z) * perr.z;
        vec3 o = ray_offset(p, perr, n);
        /* every corner of the error box is behind o along n */
        for (int c = 0; c < 8; c++) {
            vec3 corner = v3(p.x + (c & 1 ? perr.x : -perr.x), p.y + (c & 2 ? perr.y : -perr.y),
                             p.z + (c & 4 ? perr.z : -perr.z));
            assert_true(v3_dot(v3_sub(o, corner), n) > 0);
        }
        double d = v3_dot(v3_sub(o, p), n);
        assert_true(d >= proj);
        assert_true(d <= 2 * proj + 16 * 0x1p-52 * v3_maxabs(p));
        ray_t r = ray_spawn(p, perr, n, v3_neg(n));
        assert_true(v3_dot(v3_sub(r.o, p), n) < 0); /* leaves on the side it travels to */
        ray_t sh = ray_spawn_to(p, perr, n, v3_madd(p, n, 10 + scales[i]), v3(0, 0, 0));
        assert_true(sh.tmax > 0 && sh.tmax < 10 + scales[i] + 1e-6 * (1 + scales[i]));
        assert_true(fabs(v3_len(sh.d) - 1) < 1e-12);
        /* the target's own bound shortens the ray by its projection */
        ray_t sh2 = ray_spawn_to(p, perr, n, v3_madd(p, n, 10 + scales[i]), v3(1e-3, 1e-3, 1e-3));
        assert_true(sh2.tmax < sh.tmax - 1e-3 * 0.5);
    }
    /* a zero bound: a few ulps along n, still strictly in front */
    vec3 p = v3(1, 2, 3);
    vec3 o = ray_offset(p, v3(0, 0, 0), n);
    double d = v3_dot(v3_sub(o, p), n);
    assert_true(d > 0 && d < 1e-14);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_basic_ops),
        cmocka_unit_test(test_reflect_and_frame),
        cmocka_unit_test(test_xform),
        cmocka_unit_test(test_ray_offset_scales),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
