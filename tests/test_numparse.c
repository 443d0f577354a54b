/*
 * test_numparse.c - rf_strtod() (common/base/numparse.c) against glibc strtod():
 * the same double bit for bit, the same end pointer and the same errno, on
 * a list of tricky inputs and on 200000 deterministic random numbers in the
 * formats NFF and OBJ files use, plus random digit strings around the fast
 * path's limits (19 digits, 2^53, exponent +-22).
 */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "base/numparse.h"
#include "support/rng.h"

/* 1 when rf_strtod agrees with strtod on s (value bits, end, errno);
 * otherwise 0 and a line on stderr. */
static int same_as_strtod(const char *s)
{
    char *e1 = NULL, *e2 = NULL;
    errno = 0;
    double d1 = strtod(s, &e1);
    int err1 = errno;
    errno = 0;
    double d2 = rf_strtod(s, &e2);
    int err2 = errno;
    if (memcmp(&d1, &d2, sizeof d1) == 0 && e1 == e2 && err1 == err2)
        return 1;
    fprintf(stderr, "mismatch on \"%s\": strtod %a end +%td errno %d, rf_strtod %a end +%td errno %d\n",
            s, d1, e1 - s, err1, d2, e2 - s, err2);
    return 0;
}

static void test_tricky(void **state)
{
    (void)state;
    static const char *const cases[] = {
        "0", "-0", "+0", "-0.0", "0.0", "00", "-000.000e5", "0e999999999999", "-0e-999999",
        "1", "-1", "+3", "1e22", "1e23", "-1e22", "1e-22", "1e-23", "9e22", "1.5e22",
        "9007199254740992", "9007199254740993", "9007199254740991", "-9007199254740991",
        "9007199254740991e22", "9007199254740991e-22", "4503599627370497.5",
        "1234567890123456789", "123456789012345678", "1234567890123456789012",
        "123456789012345678901234567890", "0.1", "0.2", "0.3", "-0.1", "0.1e1", "1e-1",
        "3.141592653589793", "2.718281828459045", "1.7976931348623157e308",
        "1.7976931348623159e308", "4.9e-324", "2.4e-324", "2.2250738585072014e-308",
        "2.2250738585072011e-308", "1e-400", "-1e-400", "1e400", "-1e400",
        "0.000000000000000000000000001", "00000000000000000000001",
        "0.0000000000000000000001", "0.00000000000000000000001",
        "100000000000000000000000", "10000000000000000000000",
        "1000000000000000000000.0", "1.0000000000000000000000",
        "1e", "1e+", "1e-", "1E5", "1e+05", "1e-0", "1e+0022", "1e0000000000000000000001",
        "1e99999999999999999999", "1e-99999999999999999999", ".5", "5.", "-.5e-3", "+.5",
        "-5.", "1.e5", "1.e", ".e5", ".", "-", "+", "-.", "+-1", "--1", "", "e5", "E",
        "1e5e3", "1.5.3", "1..5", "1,5", "1_000", "12abc", "3.25#", "1.5 2", "7\n",
        "  7", "\t-3.5", "\n1e3", " .", "0x1p3", "0X1P-3", "-0x10", "0x", "0x.8", "0xg",
        "inf", "-inf", "INF", "infinity", "-Infinity", "nan", "-nan", "NaN", "nan(123)",
        "in", "na", "0.30000000000000004", "123.456", "-98765.4321e-3",
        "0.000001", "999999.999999", "1e21", "1e-21", "5e-324", "8.98846567431158e307",
    };
    int ok = 0, n = (int)(sizeof cases / sizeof cases[0]);
    for (int i = 0; i < n; i++)
        ok += same_as_strtod(cases[i]);
    assert_int_equal(ok, n);
}

/* A few values asserted outright, not only against strtod. */
static void test_known_values(void **state)
{
    (void)state;
    char *end;
    double z = rf_strtod("-0", &end);
    assert_true(z == 0 && signbit(z));
    assert_int_equal(*end, '\0');
    z = rf_strtod("0", &end);
    assert_true(z == 0 && !signbit(z));
    assert_true(rf_strtod("0.1", NULL) == 0.1);
    assert_true(rf_strtod("-.5e-3", NULL) == -0.5e-3);
    assert_true(rf_strtod("1e22", NULL) == 1e22);
    assert_true(rf_strtod("1e23", NULL) == 1e23);
    assert_true(rf_strtod("9007199254740993", NULL) == 9007199254740992.0);
    const char *s = "1e+ 2";
    assert_true(rf_strtod(s, &end) == 1 && end == s + 1);
    s = "5.";
    assert_true(rf_strtod(s, &end) == 5 && end == s + 2);
    s = "abc";
    assert_true(rf_strtod(s, &end) == 0 && end == s);
    assert_true(isinf(rf_strtod("1e400", NULL)));
    assert_true(isnan(rf_strtod("nan", NULL)));
}

/* 200000 numbers as generators write them: %.6f, %.9g, %.17g, %e with
 * exponents from -30 to 30, %.*f / %.*e of random precision, integers. */
static void test_random_formats(void **state)
{
    (void)state;
    uint64_t rng = 0x6e756d7061727365ull;
    char buf[128];
    int ok = 0, n = 200000;
    for (int i = 0; i < n; i++) {
        double mag = pow(10.0, (double)(int)(rng_next(&rng) % 61) - 30.0);
        double x = rng_range(&rng, -1.0, 1.0) * mag;
        int prec = (int)(rng_next(&rng) % 18);
        switch (i % 8) {
        case 0: snprintf(buf, sizeof buf, "%.6f", x); break;
        case 1: snprintf(buf, sizeof buf, "%.9g", x); break;
        case 2: snprintf(buf, sizeof buf, "%.17g", x); break;
        case 3: snprintf(buf, sizeof buf, "%e", x); break;
        case 4: snprintf(buf, sizeof buf, "%.*f", prec % 13, rng_range(&rng, -1e4, 1e4)); break;
        case 5: snprintf(buf, sizeof buf, "%.*e", prec, x); break;
        case 6: snprintf(buf, sizeof buf, "%lld", (long long)(rng_next(&rng) >> (rng_next(&rng) % 64))); break;
        default: snprintf(buf, sizeof buf, "%.*g", prec + 1, x); break;
        }
        ok += same_as_strtod(buf);
    }
    assert_int_equal(ok, n);
}

/* Random digit strings around the fast path's edges: 1 to 25 digits (runs
 * of 0 and 9 likely), a '.' anywhere or none, an exponent from -40 to 40
 * or none, a sign or none. */
static void test_random_digits(void **state)
{
    (void)state;
    uint64_t rng = 0x5eedf00dull;
    char buf[64];
    int ok = 0, n = 100000;
    for (int i = 0; i < n; i++) {
        size_t k = 0;
        uint64_t r = rng_next(&rng);
        if (r % 3 == 1)
            buf[k++] = '-';
        else if (r % 3 == 2)
            buf[k++] = '+';
        int nd = 1 + (int)(rng_next(&rng) % 25);
        int dot = (int)(rng_next(&rng) % (uint64_t)(nd + 2)) - 1; /* -1: none */
        for (int d = 0; d < nd; d++) {
            if (d == dot)
                buf[k++] = '.';
            uint64_t c = rng_next(&rng) % 14;
            buf[k++] = c >= 12 ? '9' : c >= 10 ? '0' : (char)('0' + c);
        }
        if (dot == nd)
            buf[k++] = '.';
        if (rng_next(&rng) % 2)
            k += (size_t)snprintf(buf + k, sizeof buf - k, "e%d",
                                  (int)(rng_next(&rng) % 81) - 40);
        buf[k] = '\0';
        ok += same_as_strtod(buf);
    }
    assert_int_equal(ok, n);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tricky),
        cmocka_unit_test(test_known_values),
        cmocka_unit_test(test_random_formats),
        cmocka_unit_test(test_random_digits),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
