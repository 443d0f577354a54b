/*
 * test_opt.c - command-line option helpers (common/base/opt.c): flags and
 * their spellings, values as "--name VALUE" and "--name=VALUE", what is no
 * match, a missing value, and integers and doubles in and out of range
 * with the exact messages.
 */
#include <limits.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "base/opt.h"

/* A walk over "prog" followed by the given arguments (NULL-terminated). */
#define ARGV(...) ((char *[]){"prog", __VA_ARGS__, NULL})

static int argc_of(char **v)
{
    int n = 0;
    while (v[n])
        n++;
    return n;
}

static void test_flags(void **state)
{
    (void)state;
    char **v = ARGV("-q", "--quiet", "--quiet=1", "--quietly", "-", "--", "-h");
    opt_t o;
    opt_init(&o, argc_of(v), v);
    assert_true(opt_next(&o));
    assert_true(opt_flag(&o, "-q|--quiet"));
    assert_string_equal(o.name, "-q");
    assert_true(opt_next(&o));
    assert_true(opt_flag(&o, "-q|--quiet"));
    assert_string_equal(o.name, "--quiet");
    assert_true(opt_next(&o));
    assert_false(opt_flag(&o, "-q|--quiet")); /* a flag takes no value */
    assert_string_equal(o.arg, "--quiet=1");
    assert_true(opt_next(&o));
    assert_false(opt_flag(&o, "-q|--quiet")); /* a longer word */
    assert_true(opt_next(&o));
    assert_false(opt_flag(&o, "-q|--quiet"));
    assert_true(opt_next(&o));
    assert_false(opt_flag(&o, "-q|--quiet"));
    assert_true(opt_next(&o));
    assert_false(opt_flag(&o, "-q|--quiet"));
    assert_true(opt_flag(&o, "-h|--help"));
    assert_false(opt_next(&o));
    assert_null(o.arg);
    assert_false(opt_next(&o)); /* and stays at the end */
    assert_false(o.failed);
}

static void test_values(void **state)
{
    (void)state;
    char **v = ARGV("--master", "tcp://a:1", "--master=tcp://b:2", "-o", "x.png", "-o=y",
                    "--keys=", "--mastery", "v", "last");
    opt_t o;
    opt_init(&o, argc_of(v), v);
    assert_true(opt_next(&o));
    assert_false(opt_value(&o, "--keys"));
    assert_true(opt_value(&o, "--master"));
    assert_string_equal(o.val, "tcp://a:1");
    assert_string_equal(o.name, "--master");
    assert_true(opt_next(&o));
    assert_true(opt_value(&o, "--master"));
    assert_string_equal(o.val, "tcp://b:2");
    assert_true(opt_next(&o));
    assert_true(opt_value(&o, "-o|--output"));
    assert_string_equal(o.val, "x.png");
    assert_string_equal(o.name, "-o");
    /* "=" belongs to the value only after a long name */
    assert_true(opt_next(&o));
    assert_false(opt_value(&o, "-o|--output"));
    assert_string_equal(o.arg, "-o=y");
    /* an empty value after '=' is a value */
    assert_true(opt_next(&o));
    assert_true(opt_value(&o, "--keys"));
    assert_string_equal(o.val, "");
    /* a longer word is another option */
    assert_true(opt_next(&o));
    assert_false(opt_value(&o, "--master"));
    assert_true(opt_next(&o));
    assert_string_equal(o.arg, "v");
    assert_true(opt_next(&o));
    assert_string_equal(o.arg, "last");
    assert_false(opt_next(&o));
    assert_false(o.failed);
}

static void test_missing_value(void **state)
{
    (void)state;
    char **v = ARGV("--threads", "4", "--heartbeat");
    opt_t o;
    opt_init(&o, argc_of(v), v);
    int n = 0;
    long long hb = 1000;
    assert_true(opt_next(&o));
    assert_true(opt_value(&o, "--threads"));
    assert_int_equal(opt_int(&o, 1, 64, &n), 0);
    assert_int_equal(n, 4);
    assert_true(opt_next(&o));
    assert_true(opt_value(&o, "--heartbeat"));
    assert_true(o.failed);
    assert_null(o.val);
    assert_string_equal(o.err, "--heartbeat needs a value");
    /* parsing the missing value keeps the first message */
    assert_int_equal(opt_ll(&o, 10, 3600000, &hb), -1);
    assert_string_equal(o.err, "--heartbeat needs a value");
    assert_int_equal(hb, 1000);
    assert_false(opt_next(&o));
}

static void test_integers(void **state)
{
    (void)state;
    static const struct {
        const char *v;
        long long lo, hi;
        int ok;
        long long want;
    } cases[] = {
        {"10", 10, 3600000, 1, 10},
        {"3600000", 10, 3600000, 1, 3600000},
        {"+42", 0, 100, 1, 42},
        {" 7", 0, 100, 1, 7}, /* leading blanks, as strtoll */
        {"-5", -10, 10, 1, -5},
        {"1099511627776", 1, 1LL << 40, 1, 1LL << 40},
        {"9", 10, 3600000, 0, 0},
        {"3600001", 10, 3600000, 0, 0},
        {"", 10, 20, 0, 0},
        {"", 0, 100, 0, 0}, /* empty is not 0 */
        {"12x", 10, 20, 0, 0},
        {"1.5", 0, 20, 0, 0},
        {"0x10", 0, 100, 0, 0},
        {"abc", 0, 100, 0, 0},
        {"15 ", 0, 100, 0, 0},
        {"99999999999999999999999", 0, 1LL << 40, 0, 0},
        {"-99999999999999999999999", -(1LL << 40), 0, 0, 0},
        {"9223372036854775807", LLONG_MIN, LLONG_MAX, 1, LLONG_MAX},
        {"9223372036854775808", LLONG_MIN, LLONG_MAX, 0, 0}, /* ERANGE, whatever the range */
        {"-9223372036854775809", LLONG_MIN, LLONG_MAX, 0, 0},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        long long out = -777;
        char err[256] = "";
        int rc = opt_parse_ll("--max-prims", cases[k].v, cases[k].lo, cases[k].hi, &out, err,
                              sizeof err);
        if (cases[k].ok) {
            assert_int_equal(rc, 0);
            assert_int_equal(out, cases[k].want);
        } else {
            char want[256];
            snprintf(want, sizeof want, "--max-prims: expected an integer in %lld..%lld, got '%s'",
                     cases[k].lo, cases[k].hi, cases[k].v);
            assert_int_equal(rc, -1);
            assert_string_equal(err, want);
            assert_int_equal(out, -777);
        }
    }
    /* int: the range is an int range; no value at all */
    int n = 3;
    char err[256];
    assert_int_equal(opt_parse_int("threads", "1024", 1, 1024, &n, err, sizeof err), 0);
    assert_int_equal(n, 1024);
    assert_int_equal(opt_parse_int("threads", "0", 1, 1024, &n, err, sizeof err), -1);
    assert_string_equal(err, "threads: expected an integer in 1..1024, got '0'");
    assert_int_equal(opt_parse_int("threads", "4294967297", 1, 1024, &n, err, sizeof err), -1);
    assert_int_equal(opt_parse_int("threads", NULL, 1, 1024, &n, err, sizeof err), -1);
    assert_string_equal(err, "threads: expected an integer in 1..1024, got ''");
    assert_int_equal(n, 1024);
    /* a control byte from the command line does not reach the terminal */
    assert_int_equal(opt_parse_int("--depth", "\x1b[2J", 1, 64, &n, err, sizeof err), -1);
    assert_string_equal(err, "--depth: expected an integer in 1..64, got '?[2J'");
}

static void test_doubles(void **state)
{
    (void)state;
    double d = -1;
    char err[256];
    assert_int_equal(opt_parse_double("--cutoff", "0.25", 0, 0.999999, &d, err, sizeof err), 0);
    assert_true(d == 0.25);
    assert_int_equal(opt_parse_double("--cutoff", "1e-3", 0, 1, &d, err, sizeof err), 0);
    assert_true(d == 1e-3);
    assert_int_equal(opt_parse_double("--cutoff", "0", 0, 1, &d, err, sizeof err), 0);
    assert_true(d == 0);
    static const char *const bad[] = {"1", "-0.1", "nan", "inf", "", "0.5x", "x"};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        d = 42;
        assert_int_equal(opt_parse_double("--cutoff", bad[k], 0, 0.999999, &d, err, sizeof err),
                         -1);
        char want[128];
        snprintf(want, sizeof want, "--cutoff: expected a number in [0, 0.999999], got '%s'",
                 bad[k]);
        assert_string_equal(err, want);
        assert_true(d == 42);
    }
}

/* The walk's own parsers name the option as spelt in names. */
static void test_walk_parsers(void **state)
{
    (void)state;
    char **v = ARGV("--aa-threshold=0.5", "--depth", "99");
    opt_t o;
    opt_init(&o, argc_of(v), v);
    double t = 0;
    int depth = 5;
    assert_true(opt_next(&o));
    assert_true(opt_value(&o, "--aa-threshold"));
    assert_int_equal(opt_double(&o, 0, 1e9, &t), 0);
    assert_true(t == 0.5);
    assert_false(o.failed);
    assert_true(opt_next(&o));
    assert_true(opt_value(&o, "--depth"));
    assert_int_equal(opt_int(&o, 1, 64, &depth), -1);
    assert_true(o.failed);
    assert_string_equal(o.err, "--depth: expected an integer in 1..64, got '99'");
    assert_int_equal(depth, 5);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_flags),         cmocka_unit_test(test_values),
        cmocka_unit_test(test_missing_value), cmocka_unit_test(test_integers),
        cmocka_unit_test(test_doubles),       cmocka_unit_test(test_walk_parsers),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
