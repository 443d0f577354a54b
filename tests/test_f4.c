/*
 * test_f4.c - the four float lanes of the BVH (accel/f4.h) against their
 * definition in scalar C, bit for bit, on zeros of both signs, subnormals,
 * the float limits, infinities and NaN.
 *
 * The same test runs in the normal build (SSE2 on x86-64) and in
 * `make SIMD=none` (plain C): both meet the one definition, so both make
 * the same box-test decisions.
 */
#include <float.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "accel/f4.h"

static uint32_t bits(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

/* the same float: equal bits, or both NaN (a NaN's payload never reaches
 * an image: the box test only compares) */
static bool same(float x, float y) { return bits(x) == bits(y) || (isnan(x) && isnan(y)); }

static const float vals[] = {
    0.0f, -0.0f, 1.0f, -1.0f, 3.0f, -2.5f, 0x1p-23f, 1e-30f, -7e20f, FLT_MIN, -FLT_MIN,
    FLT_TRUE_MIN, -FLT_TRUE_MIN, FLT_MAX, -FLT_MAX, INFINITY, -INFINITY, NAN, -NAN,
};
#define NVALS (sizeof vals / sizeof vals[0])

static f4_t lanes(const float v[4]) { return f4_load(v); }

/* Every pair (a, b) of vals, four pairs per call, through op and through
 * its scalar definition ref; returns the number of lanes that differ. */
static int check_pairs(f4_t (*op)(f4_t, f4_t), float (*ref)(float, float), const char *name)
{
    int bad = 0;
    const size_t npairs = NVALS * NVALS;
    for (size_t n = 0; n < npairs; n += 4) {
        float a[4], b[4], r[4];
        for (int k = 0; k < 4; k++) {
            size_t p = (n + (size_t)k) % npairs; /* the last call wraps around */
            a[k] = vals[p / NVALS];
            b[k] = vals[p % NVALS];
        }
        f4_store(r, op(lanes(a), lanes(b)));
        for (int k = 0; k < 4; k++) {
            if (!same(r[k], ref(a[k], b[k]))) {
                fprintf(stderr, "%s(%a, %a) = %a, want %a\n", name, (double)a[k], (double)b[k],
                        (double)r[k], (double)ref(a[k], b[k]));
                bad++;
            }
        }
    }
    return bad;
}

static float ref_add(float x, float y) { return x + y; }
static float ref_sub(float x, float y) { return x - y; }
static float ref_mul(float x, float y) { return x * y; }
/* minps / maxps: the second operand unless the first is strictly smaller
 * (larger), so the second when either is NaN or both are zeros */
static float ref_min(float x, float y) { return x < y ? x : y; }
static float ref_max(float x, float y) { return x > y ? x : y; }

static void test_arithmetic(void **state)
{
    (void)state;
#ifdef RF_F4_SSE2
    printf("f4: SSE2\n");
#else
    printf("f4: plain C\n");
#endif
    assert_int_equal(check_pairs(f4_add, ref_add, "add"), 0);
    assert_int_equal(check_pairs(f4_sub, ref_sub, "sub"), 0);
    assert_int_equal(check_pairs(f4_mul, ref_mul, "mul"), 0);
}

static void test_min_max_second_operand(void **state)
{
    (void)state;
    assert_int_equal(check_pairs(f4_min, ref_min, "min"), 0);
    assert_int_equal(check_pairs(f4_max, ref_max, "max"), 0);
    /* the cases the box test relies on, spelt out */
    float r[4];
    f4_store(r, f4_max(f4_set1(NAN), f4_set1(2.0f)));
    assert_true(r[0] == 2.0f); /* a NaN plane distance keeps t0 */
    f4_store(r, f4_min(f4_set1(NAN), f4_set1(5.0f)));
    assert_true(r[0] == 5.0f); /* ... and t1 */
    f4_store(r, f4_min(f4_set1(0.0f), f4_set1(-0.0f)));
    assert_true(bits(r[0]) == bits(-0.0f));
    f4_store(r, f4_max(f4_set1(-0.0f), f4_set1(0.0f)));
    assert_true(bits(r[0]) == bits(0.0f));
}

static void test_masks_and_signs(void **state)
{
    (void)state;
    const float a[4] = {1.0f, NAN, -0.0f, 2.0f}, b[4] = {1.0f, 1.0f, 0.0f, -INFINITY};
    /* <= is false for a NaN; -0 <= +0 */
    assert_int_equal(f4_le_mask(lanes(a), lanes(b)), 0x1 | 0x4);
    const float s[4] = {-0.0f, 0.0f, -INFINITY, -NAN};
    assert_int_equal(f4_signs(lanes(s)), 0x1 | 0x4 | 0x8);
    const float neg[4] = {10, 11, 12, 13}, pos[4] = {20, 21, 22, 23};
    float r[4];
    f4_store(r, f4_by_sign(lanes(s), lanes(neg), lanes(pos)));
    assert_true(r[0] == 10 && r[1] == 21 && r[2] == 12 && r[3] == 13);
    f4_store(r, f4_abs(lanes(s)));
    assert_true(bits(r[0]) == 0 && bits(r[1]) == 0 && r[2] == INFINITY);
    assert_true(isnan(r[3]) && !signbit(r[3]));
    const float v[4] = {1, 2, 3, 4};
    f4_store(r, f4_splat(lanes(v), 2));
    assert_true(r[0] == 3 && r[1] == 3 && r[2] == 3 && r[3] == 3);
    _Alignas(16) float al[4] = {5, 6, 7, 8};
    f4_store(r, f4_load_aligned(al));
    assert_true(r[0] == 5 && r[3] == 8);
}

static void test_conversions(void **state)
{
    (void)state;
    const double d[] = {0.1, -1.0 / 3, 3e6 + 0.1, 0x1p64, -0x1p-140, 1e-50, 0.0, -0.0};
    for (size_t i = 0; i + 2 < sizeof d / sizeof d[0]; i++) {
        float r[4];
        f4_store(r, f4_from3d(d[i], d[i + 1], d[i + 2]));
        for (int k = 0; k < 3; k++)
            assert_true(bits(r[k]) == bits((float)d[i + k]));
        assert_true(bits(r[3]) == 0);
        f4_store(r, f4_inv3d(d[i], d[i + 1], d[i + 2]));
        for (int k = 0; k < 3; k++)
            assert_true(bits(r[k]) == bits((float)(1.0 / d[i + k])));
        assert_true(r[3] == 1.0f);
    }
    float r[4];
    f4_store(r, f4_inv3d(0.0, -0.0, 4.0));
    assert_true(r[0] == INFINITY && r[1] == -INFINITY && r[2] == 0.25f);
}

static void test_ray_in_range(void **state)
{
    (void)state;
    const double big = 0x1p64, tiny = 0x1p-64;
    /* each of o x, y, z and d x, y, z at and beyond its bound, the others
     * well inside: the in-range values, then the out-of-range ones */
    const double o_in[] = {big, -big, 0.0, -0.0, 1.5}, o_out[] = {nextafter(big, INFINITY),
                                                                 -nextafter(big, INFINITY),
                                                                 INFINITY, NAN};
    const double d_in[] = {tiny, -tiny, 0.0, -0.0, 1.0, INFINITY},
                 d_out[] = {nextafter(tiny, 0), -nextafter(tiny, 0), 0x1p-70, NAN};
    for (int axis = 0; axis < 6; axis++) {
        const double *in = axis < 3 ? o_in : d_in, *out = axis < 3 ? o_out : d_out;
        size_t nin = axis < 3 ? sizeof o_in / sizeof *o_in : sizeof d_in / sizeof *d_in;
        size_t nout = axis < 3 ? sizeof o_out / sizeof *o_out : sizeof d_out / sizeof *d_out;
        for (size_t i = 0; i < nin + nout; i++) {
            double v[6] = {1, -2, 3, 0.5, -0.25, 1};
            v[axis] = i < nin ? in[i] : out[i - nin];
            bool ok = f4_ray_in_range(v[0], v[1], v[2], v[3], v[4], v[5]);
            if (ok != (i < nin))
                fail_msg("axis %d value %a: in range %d", axis, v[axis], ok);
        }
    }
}

static void test_simd_none_is_plain_c(void **state)
{
    (void)state;
#if defined(RF_SIMD_NONE) && defined(RF_F4_SSE2)
    fail_msg("RF_SIMD_NONE set, but f4.h chose SSE2");
#endif
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_arithmetic),
        cmocka_unit_test(test_min_max_second_operand),
        cmocka_unit_test(test_masks_and_signs),
        cmocka_unit_test(test_conversions),
        cmocka_unit_test(test_ray_in_range),
        cmocka_unit_test(test_simd_none_is_plain_c),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
