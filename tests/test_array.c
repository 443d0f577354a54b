/*
 * test_array.c - growable arrays (common/base/array.c): the capacity
 * sequence, growth across many capacities with the contents kept, the
 * maximum, size overflow and a failed allocation, each leaving the array
 * as it was.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "base/array.h"

/* Under ASan a huge request would be reported instead of failing: the
 * failure path is what is tested here. */
const char *__asan_default_options(void);
const char *__asan_default_options(void)
{
    return "allocator_may_return_null=1";
}

static void test_grow_cap(void **state)
{
    (void)state;
    /* already large enough: unchanged */
    assert_int_equal(array_grow_cap(16, 16, 8, 100), 16);
    assert_int_equal(array_grow_cap(16, 0, 8, 100), 16);
    /* empty: from first, doubled as far as need */
    assert_int_equal(array_grow_cap(0, 1, 16, 1000), 16);
    assert_int_equal(array_grow_cap(0, 17, 16, 1000), 32);
    assert_int_equal(array_grow_cap(0, 100, 16, 1000), 128);
    /* first 0 counts as 1 */
    assert_int_equal(array_grow_cap(0, 1, 0, 1000), 1);
    assert_int_equal(array_grow_cap(0, 5, 0, 1000), 8);
    /* one more than the capacity: doubled */
    assert_int_equal(array_grow_cap(16, 17, 8, 1000), 32);
    assert_int_equal(array_grow_cap(24, 25, 8, 1000), 48);
    /* clamped to max, never past it */
    assert_int_equal(array_grow_cap(16, 17, 8, 20), 20);
    assert_int_equal(array_grow_cap(0, 3, 64, 20), 20);
    assert_int_equal(array_grow_cap(20, 20, 8, 20), 20);
    /* need beyond max: 0 */
    assert_int_equal(array_grow_cap(20, 21, 8, 20), 0);
    assert_int_equal(array_grow_cap(0, 1, 8, 0), 0);
    /* doubling near SIZE_MAX does not wrap */
    size_t big = SIZE_MAX / 2 + 2;
    assert_int_equal(array_grow_cap(big, big + 1, 8, SIZE_MAX), SIZE_MAX);
    assert_int_equal(array_grow_cap(big, big + 1, 8, big + 5), big + 5);
}

/* Appends 0 .. n-1 one at a time; every capacity change is recorded. */
static void test_grow_many(void **state)
{
    (void)state;
    uint32_t *a = NULL;
    size_t n = 0, cap = 0;
    size_t caps[32];
    int ncaps = 0;
    for (uint32_t i = 0; i < 5000; i++) {
        size_t before = cap;
        assert_int_equal(ARRAY_RESERVE(a, cap, n + 1, 16, ARRAY_NO_MAX), 0);
        assert_true(cap >= n + 1);
        if (cap != before) {
            assert_true(ncaps < 32);
            caps[ncaps++] = cap;
        }
        a[n++] = i * 2654435761u;
    }
    for (uint32_t i = 0; i < 5000; i++)
        assert_int_equal(a[i], i * 2654435761u);
    /* 16, 32, ..., 8192: doubling from first */
    assert_int_equal(ncaps, 10);
    for (int k = 0; k < ncaps; k++)
        assert_int_equal(caps[k], (size_t)16 << k);
    /* reserving what is there changes nothing */
    uint32_t *same = a;
    assert_int_equal(ARRAY_RESERVE(a, cap, 100, 16, ARRAY_NO_MAX), 0);
    assert_ptr_equal(a, same);
    assert_int_equal(cap, 8192);
    free(a);
}

static void test_maximum(void **state)
{
    (void)state;
    int *a = NULL;
    size_t n = 0, cap = 0;
    for (int i = 0; i < 5; i++) {
        assert_int_equal(ARRAY_RESERVE(a, cap, n + 1, 4, 5), 0);
        a[n++] = 100 + i;
    }
    assert_int_equal(cap, 5); /* 4, then clamped to 5 */
    int *kept = a;
    int rc = ARRAY_RESERVE(a, cap, n + 1, 4, 5);
    assert_int_equal(rc, ARRAY_TOO_MANY);
    assert_string_equal(array_strerror(rc), "too many elements");
    assert_ptr_equal(a, kept);
    assert_int_equal(cap, 5);
    for (int i = 0; i < 5; i++)
        assert_int_equal(a[i], 100 + i);
    free(a);
}

static void test_overflow(void **state)
{
    (void)state;
    /* capacity x element size past SIZE_MAX: refused before realloc */
    struct big {
        char b[1 << 20];
    } *p = NULL;
    size_t cap = 0;
    assert_int_equal(ARRAY_RESERVE(p, cap, SIZE_MAX / 1024, 1, ARRAY_NO_MAX), ARRAY_TOO_MANY);
    assert_null(p);
    assert_int_equal(cap, 0);
    char *c = NULL;
    assert_int_equal(array_resize((void **)&c, SIZE_MAX / 2, 4), ARRAY_TOO_MANY);
    assert_null(c);
}

static void test_no_memory(void **state)
{
    (void)state;
    char *a = NULL;
    size_t cap = 0;
    assert_int_equal(ARRAY_RESERVE(a, cap, 10, 8, ARRAY_NO_MAX), 0);
    memcpy(a, "abcdefghi", 10);
    char *kept = a;
    /* more than any allocator gives (above PTRDIFF_MAX) */
    int rc = ARRAY_RESERVE(a, cap, SIZE_MAX / 2 + 10, 8, ARRAY_NO_MAX);
    assert_int_equal(rc, ARRAY_NO_MEMORY);
    assert_string_equal(array_strerror(rc), "out of memory");
    assert_ptr_equal(a, kept);
    assert_int_equal(cap, 16);
    assert_string_equal(a, "abcdefghi");
    free(a);
}

/* Arrays sharing one capacity: computed once, each resized. */
static void test_shared_capacity(void **state)
{
    (void)state;
    double *x = NULL;
    char *y = NULL;
    size_t n = 0, cap = 0;
    for (int i = 0; i < 100; i++) {
        if (n == cap) {
            size_t nc = array_grow_cap(cap, n + 1, 8, 1000);
            assert_true(nc > cap);
            assert_int_equal(ARRAY_RESIZE(x, nc), 0);
            assert_int_equal(ARRAY_RESIZE(y, nc), 0);
            cap = nc;
        }
        x[n] = i;
        y[n] = (char)i;
        n++;
    }
    assert_int_equal(cap, 128);
    for (int i = 0; i < 100; i++) {
        assert_true(x[i] == i);
        assert_int_equal(y[i], i);
    }
    /* resizing to 0 keeps a valid allocation */
    assert_int_equal(ARRAY_RESIZE(x, 0), 0);
    assert_non_null(x);
    free(x);
    free(y);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_grow_cap),      cmocka_unit_test(test_grow_many),
        cmocka_unit_test(test_maximum),       cmocka_unit_test(test_overflow),
        cmocka_unit_test(test_no_memory),     cmocka_unit_test(test_shared_capacity),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
