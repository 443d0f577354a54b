/* test_colour.c - the sRGB transfer function and its inverse at the
 * standard's points, the deterministic power against long double powl, the
 * 8-bit table against a long double computation of its definition, and the
 * 8- and 16-bit encoders over every code: monotone, round trips exact, and
 * equal to exact rounding of the encoded value. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <float.h>
#include <math.h>

#include <cmocka.h>

#include "support/rng.h"

#include "base/colour.h"

/* The sRGB decoding in long double (64-bit mantissa on x86-64): the
 * reference the double and float code is checked against. */
static long double ref_to_linear(long double v)
{
    if (v <= 0.04045L)
        return v / 12.92L;
    return powl((v + 0.055L) / 1.055L, 2.4L);
}

static long double ref_from_linear(long double l)
{
    if (l <= 0.0031308L)
        return 12.92L * l;
    return 1.055L * powl(l, 1.0L / 2.4L) - 0.055L;
}

static void assert_close(double got, long double want, double rel)
{
    long double d = fabsl((long double)got - want);
    if (!(d <= rel * fabsl(want) + 1e-300)) {
        print_error("got %.17g, want %.20Lg (relative error %Lg > %g)\n", got, want,
                    d / fabsl(want), rel);
        fail();
    }
}

/* ---- the transfer function --------------------------------------------- */

static void test_standard_points(void **state)
{
    (void)state;
    /* 0 and 1 are fixed points both ways */
    assert_true(colour_srgb_to_linear(0) == 0);
    assert_true(colour_srgb_from_linear(0) == 0);
    assert_true(colour_srgb_to_linear(1) == 1);
    assert_true(colour_srgb_from_linear(1) == 1);
    /* the linear segment's end: 0.0031308 <-> 12.92 * 0.0031308 */
    assert_close(colour_srgb_from_linear(0.0031308), 0.040449936L, 1e-15);
    assert_close(colour_srgb_to_linear(0.040449936), 0.0031308L, 1e-15);
    assert_close(colour_srgb_to_linear(0.04045), 0.04045L / 12.92L, 1e-15);
    /* just past it, the power segment */
    assert_close(colour_srgb_from_linear(0.0031309), ref_from_linear(0.0031309L), 1e-14);
    /* 0.5 both ways: linear 0.5 is encoded 0.7353570, encoded 0.5 is
     * linear 0.2140411 */
    assert_close(colour_srgb_from_linear(0.5), ref_from_linear(0.5L), 1e-14);
    assert_true(fabs(colour_srgb_from_linear(0.5) - 0.7353569830) < 1e-9);
    assert_close(colour_srgb_to_linear(0.5), ref_to_linear(0.5L), 1e-14);
    assert_true(fabs(colour_srgb_to_linear(0.5) - 0.2140411405) < 1e-9);
    /* mid-grey code 128 */
    assert_true(fabs(colour_srgb_to_linear(128.0 / 255) - 0.2158605) < 1e-6);
    /* clamping, NaN */
    assert_true(colour_srgb_to_linear(-0.5) == 0);
    assert_true(colour_srgb_to_linear(2) == 1);
    assert_true(colour_srgb_from_linear(-1) == 0);
    assert_true(colour_srgb_from_linear(7) == 1);
    assert_true(colour_srgb_to_linear(NAN) == 0);
    assert_true(colour_srgb_from_linear(NAN) == 0);
}

static void test_inverse_everywhere(void **state)
{
    (void)state;
    for (int i = 0; i <= 10000; i++) {
        double v = i / 10000.0;
        double l = colour_srgb_to_linear(v);
        assert_close(l, ref_to_linear(v), 1e-14);
        /* from(to(v)) = v: both pieces of the curve invert each other
         * away from the junction, where the standard's constants leave a
         * gap of 1e-7 */
        double back = colour_srgb_from_linear(l);
        if (fabs(v - COLOUR_SRGB_CODE_END) > 1e-5)
            assert_true(fabs(back - v) < 1e-13);
    }
}

static void test_pow_against_powl(void **state)
{
    (void)state;
    static const double ys[] = {2.4, 1.0 / 2.4, 2.2, 1 / 2.2, 1.8, 0.5, 3, 1, -1.5};
    uint64_t s = 21;
    for (size_t k = 0; k < sizeof ys / sizeof ys[0]; k++) {
        for (int i = 0; i < 20000; i++) {
            double x = i < 10000 ? rng_range(&s, 0, 1) : exp(rng_range(&s, -20, 5));
            if (x <= 0)
                continue;
            long double want = powl(x, ys[k]);
            assert_close(colour_pow(x, ys[k]), want, 1e-14);
        }
    }
    assert_true(colour_pow(0, 2.4) == 0);
    assert_true(colour_pow(-1, 2) == 0);
    assert_true(colour_pow(NAN, 2) == 0);
    assert_true(colour_pow(0.3, 0) == 1);
    assert_true(colour_pow(1, 2.4) == 1);
    assert_true(colour_pow(0.25, 0.5) == 0.5);
    assert_true(colour_pow(2, 10) == 1024);
    assert_true(colour_pow(1e-300, 100) == 0);
    assert_true(isinf(colour_pow(1e300, 100)));
}

/* ---- the 8-bit table and encoder -------------------------------------- */

/* colour_srgb_mid8[k] is the smallest float >= the exact linear value of
 * the midpoint (k + 0.5) / 255, checked in long double with a margin far
 * above long double's error (so the check decides, not rounding). */
static void test_table8_high_precision(void **state)
{
    (void)state;
    for (int k = 0; k < 255; k++) {
        long double t = ref_to_linear((2.0L * k + 1) / 510.0L);
        float f = colour_srgb_mid8[k];
        float below = nextafterf(f, 0);
        long double margin = t * 1e-15L;
        if (!((long double)f >= t && (long double)f - t < (long double)f - (long double)below &&
              (long double)below < t - margin && ((long double)f == t || (long double)f > t + margin))) {
            print_error("colour_srgb_mid8[%d] = %a, exact %.25Lg\n", k, (double)f, t);
            fail();
        }
    }
    for (int k = 1; k < 255; k++)
        assert_true(colour_srgb_mid8[k - 1] < colour_srgb_mid8[k]);
}

/* The table agrees with the double computation the 16-bit encoder uses. */
static void test_table8_matches_mid16_rule(void **state)
{
    (void)state;
    for (int k = 0; k < 255; k++) {
        double t = colour_srgb_to_linear((k + 0.5) / 255.0);
        float f = (float)t;
        if ((double)f < t)
            f = nextafterf(f, 1);
        assert_true(f == colour_srgb_mid8[k]);
    }
}

static void test_encode8_monotone_all_codes(void **state)
{
    (void)state;
    for (int k = 0; k < 255; k++) {
        float t = colour_srgb_mid8[k];
        assert_int_equal(colour_srgb_encode8(t), k + 1);
        assert_int_equal(colour_srgb_encode8(nextafterf(t, 0)), k);
    }
    /* every 64th float of [0, 1] (by bit pattern, in increasing order):
     * never decreases, steps by at most 1 */
    unsigned prev = 0;
    for (uint32_t bits = 0; bits <= 0x3f800000u; bits += 64) {
        float x;
        memcpy(&x, &bits, sizeof x);
        unsigned c = colour_srgb_encode8(x);
        assert_true(c == prev || c == prev + 1);
        prev = c;
    }
    assert_int_equal(prev, 255);
}

/* The table of colour_srgb8_lut_encode() gives colour_srgb_encode8()'s
 * code: at each midpoint and the float below it (where the code steps),
 * at each bucket's first float and the float below it (where the table
 * steps), at the edges, and on every 61st float of [0, 1]. */
static void test_lut8_is_encode8(void **state)
{
    (void)state;
    colour_srgb8_lut_t lut;
    colour_srgb8_lut_init(&lut);
    const float edges[] = {0.0f, -0.0f, -1.0f, NAN, INFINITY, -INFINITY, 1.0f, 3.0f,
                           FLT_MIN, FLT_TRUE_MIN, 0x1p-14f, nextafterf(0x1p-14f, 0),
                           nextafterf(1.0f, 0)};
    for (size_t i = 0; i < sizeof edges / sizeof edges[0]; i++)
        assert_int_equal(colour_srgb8_lut_encode(&lut, edges[i]), colour_srgb_encode8(edges[i]));
    for (int k = 0; k < 255; k++) {
        float t = colour_srgb_mid8[k];
        assert_int_equal(colour_srgb8_lut_encode(&lut, t), k + 1);
        assert_int_equal(colour_srgb8_lut_encode(&lut, nextafterf(t, 0)), k);
    }
    for (uint32_t top = (127 - COLOUR_SRGB8_LUT_OCTAVES) << 7; top < 127u << 7; top++) {
        uint32_t bits[2] = {top << 16, (top << 16) - 1};
        for (int j = 0; j < 2; j++) {
            float x;
            memcpy(&x, &bits[j], sizeof x);
            if (colour_srgb8_lut_encode(&lut, x) != colour_srgb_encode8(x))
                fail_msg("%a: %u, encode8 %u", (double)x, colour_srgb8_lut_encode(&lut, x),
                         colour_srgb_encode8(x));
        }
    }
    for (uint32_t bits = 0; bits <= 0x3f800000u; bits += 61) {
        float x;
        memcpy(&x, &bits, sizeof x);
        if (colour_srgb8_lut_encode(&lut, x) != colour_srgb_encode8(x))
            fail_msg("%a: %u, encode8 %u", (double)x, colour_srgb8_lut_encode(&lut, x),
                     colour_srgb_encode8(x));
    }
}

/* An encoder's clamping, and code -> linear (float) -> code for every
 * code up to maxc. */
static void check_edges_and_round_trip(unsigned (*encode)(float), unsigned maxc)
{
    assert_int_equal(encode(0), 0);
    assert_int_equal(encode(-1), 0);
    assert_int_equal(encode(NAN), 0);
    assert_int_equal(encode(1), maxc);
    assert_int_equal(encode(3), maxc);
    assert_int_equal(encode(INFINITY), maxc);
    for (unsigned k = 0; k <= maxc; k++) {
        float l = (float)colour_srgb_to_linear(k / (double)maxc);
        assert_int_equal(encode(l), k);
    }
}

static void test_round_trip8(void **state)
{
    (void)state;
    check_edges_and_round_trip(colour_srgb_encode8, 255);
}

/* encode(x) is exact rounding of maxc times the encoded value of x,
 * where that is not too close to a midpoint to call in long double. */
static void check_rounding(unsigned (*encode)(float), unsigned maxc, float x)
{
    long double v = maxc * ref_from_linear(x);
    long double f = floorl(v + 0.5L);
    if (fabsl(v + 0.5L - f) > 1e-6L)
        assert_int_equal(encode(x), (unsigned)f);
}

/* Random linear values: the code is exact rounding of 255 * encoded. */
static void test_encode8_is_rounding(void **state)
{
    (void)state;
    uint64_t s = 8;
    for (int i = 0; i < 200000; i++)
        check_rounding(colour_srgb_encode8, 255, (float)rng_unit(&s));
}

/* ---- the 16-bit encoder ------------------------------------------------ */

static void test_mid16_monotone_all_codes(void **state)
{
    (void)state;
    double prev = 0;
    for (unsigned c = 0; c < 65535; c++) {
        double t = colour_srgb_mid16(c);
        assert_true(t > prev);
        assert_close(t, ref_to_linear((c + 0.5L) / 65535.0L), 1e-14);
        prev = t;
    }
    assert_true(prev < 1);
}

static void test_encode16_monotone_all_codes(void **state)
{
    (void)state;
    for (unsigned c = 0; c < 65535; c++) {
        double t = colour_srgb_mid16(c);
        float up = (float)t;
        if ((double)up < t)
            up = nextafterf(up, 1);
        float down = nextafterf(up, 0);
        assert_int_equal(colour_srgb_encode16(up), c + 1);
        assert_int_equal(colour_srgb_encode16(down), c);
    }
}

static void test_round_trip16(void **state)
{
    (void)state;
    check_edges_and_round_trip(colour_srgb_encode16, 65535);
}

/* Random linear values: the walk from the guess gives what a binary
 * search over all 65535 midpoints gives, and that is exact rounding. */
static void test_encode16_is_search_and_rounding(void **state)
{
    (void)state;
    uint64_t s = 16;
    for (int i = 0; i < 100000; i++) {
        float x = i & 1 ? (float)rng_unit(&s) : (float)exp(rng_range(&s, -14, 0));
        unsigned lo = 0, hi = 65535;
        while (lo < hi) {
            unsigned mid = (lo + hi) / 2;
            if ((double)x >= colour_srgb_mid16(mid))
                lo = mid + 1;
            else
                hi = mid;
        }
        assert_int_equal(colour_srgb_encode16(x), lo);
        check_rounding(colour_srgb_encode16, 65535, x);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_standard_points),
        cmocka_unit_test(test_inverse_everywhere),
        cmocka_unit_test(test_pow_against_powl),
        cmocka_unit_test(test_table8_high_precision),
        cmocka_unit_test(test_table8_matches_mid16_rule),
        cmocka_unit_test(test_encode8_monotone_all_codes),
        cmocka_unit_test(test_round_trip8),
        cmocka_unit_test(test_lut8_is_encode8),
        cmocka_unit_test(test_encode8_is_rounding),
        cmocka_unit_test(test_mid16_monotone_all_codes),
        cmocka_unit_test(test_encode16_monotone_all_codes),
        cmocka_unit_test(test_round_trip16),
        cmocka_unit_test(test_encode16_is_search_and_rounding),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
