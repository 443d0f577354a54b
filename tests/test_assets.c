/* test_assets.c - asset readers: name checks, bundles, recording, slurp. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>

#include "load/assets.h"

#include "support/files.h"

/* A fresh directory under /tmp with a file "a.txt" and "sub/b.txt". */
typedef struct fixture {
    char dir[64];
} fixture_t;

static int setup(void **state)
{
    fixture_t *fx = calloc(1, sizeof *fx);
    if (!fx)
        return -1;
    snprintf(fx->dir, sizeof fx->dir, "/tmp/rf-assets-XXXXXX");
    if (!mkdtemp(fx->dir))
        return -1;
    char p[128];
    snprintf(p, sizeof p, "%s/a.txt", fx->dir);
    write_file(p, "alpha", 5);
    snprintf(p, sizeof p, "%s/sub", fx->dir);
    if (mkdir(p, 0700) != 0)
        return -1;
    snprintf(p, sizeof p, "%s/sub/b.txt", fx->dir);
    write_file(p, "bravo!", 6);
    *state = fx;
    return 0;
}

static int teardown(void **state)
{
    fixture_t *fx = *state;
    char p[128];
    snprintf(p, sizeof p, "%s/sub/b.txt", fx->dir);
    unlink(p);
    snprintf(p, sizeof p, "%s/sub", fx->dir);
    rmdir(p);
    snprintf(p, sizeof p, "%s/a.txt", fx->dir);
    unlink(p);
    rmdir(fx->dir);
    free(fx);
    return 0;
}

static void test_names_refused(void **state)
{
    fixture_t *fx = *state;
    static const struct {
        const char *name;
        const char *why;
    } bad[] = {
        {"", "empty"},
        {"/etc/passwd", "absolute"},
        {"..", "\"..\""},
        {"../a.txt", "\"..\""},
        {"sub/../a.txt", "\"..\""},
        {"sub/..", "\"..\""},
        {"sub/", "directory"},
        {"a\\b.txt", "backslash"},
        {"a\nb", "control"},
    };
    assets_t fs, bundle;
    assets_init_fs(&fs, fx->dir, 0);
    assets_init_bundle(&bundle);
    assert_int_equal(assets_add(&bundle, "a.txt", (const uint8_t *)"x", 1), 0);
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        const uint8_t *d = NULL;
        size_t n = 0;
        char err[256] = "";
        assert_int_equal(assets_read(&fs, bad[i].name, &d, &n, err, sizeof err), -1);
        assert_non_null(strstr(err, bad[i].why));
        err[0] = 0;
        assert_int_equal(assets_read(&bundle, bad[i].name, &d, &n, err, sizeof err), -1);
        assert_non_null(strstr(err, bad[i].why));
        /* and a bundle cannot be filled with them either */
        assert_int_equal(assets_add(&bundle, bad[i].name, (const uint8_t *)"x", 1), -1);
    }
    /* names with an embedded NUL (as they may arrive from the network) */
    char err[128] = "";
    assert_int_equal(assets_check_name("a\0b", 3, err, sizeof err), -1);
    assert_non_null(strstr(err, "NUL"));
    assert_int_equal(assets_check_name("a..b.png", 8, NULL, 0), 0);
    assert_int_equal(assets_check_name("./x/.hidden", 11, NULL, 0), 0);
    assets_release(&fs);
    assets_release(&bundle);
}

static void test_fs_read_relative(void **state)
{
    fixture_t *fx = *state;
    assets_t a;
    assets_init_fs(&a, fx->dir, 0);
    const uint8_t *d = NULL;
    size_t n = 0;
    char err[256];
    assert_int_equal(assets_read(&a, "sub/b.txt", &d, &n, err, sizeof err), 0);
    assert_int_equal(n, 6);
    assert_memory_equal(d, "bravo!", 7); /* NUL-terminated */
    assert_int_equal(assets_read(&a, "missing.png", &d, &n, err, sizeof err), -1);
    assert_non_null(strstr(err, "missing.png: "));
    assert_int_equal(assets_read(&a, "sub", &d, &n, err, sizeof err), -1);
    assert_non_null(strstr(err, "sub: not a regular file"));
    /* a FIFO is refused at once instead of blocking the loader */
    char fifo[128];
    snprintf(fifo, sizeof fifo, "%s/pipe.png", fx->dir);
    assert_int_equal(mkfifo(fifo, 0600), 0);
    assert_int_equal(assets_read(&a, "pipe.png", &d, &n, err, sizeof err), -1);
    assert_non_null(strstr(err, "pipe.png: not a regular file"));
    unlink(fifo);
    /* size limit */
    a.max_bytes = 5;
    assert_int_equal(assets_read(&a, "a.txt", &d, &n, err, sizeof err), 0);
    assert_int_equal(assets_read(&a, "sub/b.txt", &d, &n, err, sizeof err), -1);
    assert_non_null(strstr(err, "too large"));
    assets_release(&a);
}

static void test_bundle_lookup(void **state)
{
    (void)state;
    assets_t b;
    assets_init_bundle(&b);
    assert_int_equal(assets_add(&b, "scene.json", (const uint8_t *)"{}", 2), 0);
    assert_int_equal(assets_add(&b, "assets/t.png", (const uint8_t *)"PNG\0x", 5), 0);
    assert_int_equal(assets_add(&b, "assets/t.png", (const uint8_t *)"dup", 3), -1);
    const uint8_t *d;
    size_t n;
    char err[256];
    assert_int_equal(assets_read(&b, "assets/t.png", &d, &n, err, sizeof err), 0);
    assert_int_equal(n, 5);
    assert_memory_equal(d, "PNG\0x", 5);
    assert_int_equal(d[5], 0);
    /* a bundle never touches the file system, even for an existing file */
    assert_int_equal(assets_read(&b, "tests/run.sh", &d, &n, err, sizeof err), -1);
    assert_string_equal(err, "tests/run.sh: not in the scene bundle");
    assets_release(&b);
    assert_int_equal(b.nitems, 0);
}

static void test_recording(void **state)
{
    fixture_t *fx = *state;
    assets_t a;
    assets_init_fs(&a, fx->dir, 1);
    const uint8_t *d1, *d2;
    size_t n;
    char err[256];
    assert_int_equal(assets_read(&a, "a.txt", &d1, &n, err, sizeof err), 0);
    assert_int_equal(assets_read(&a, "sub/b.txt", &d2, &n, err, sizeof err), 0);
    assert_int_equal(assets_read(&a, "a.txt", &d2, &n, err, sizeof err), 0);
    assert_ptr_equal(d1, d2); /* read once, recorded once */
    assert_int_equal(assets_read(&a, "nope.txt", &d2, &n, err, sizeof err), -1);
    assert_int_equal(a.nitems, 2);
    assert_string_equal(a.items[0].name, "a.txt");
    assert_int_equal(a.items[0].len, 5);
    assert_memory_equal(a.items[0].data, "alpha", 5);
    assert_string_equal(a.items[1].name, "sub/b.txt");

    /* what was recorded makes a bundle that reads the same */
    assets_t b;
    assets_init_bundle(&b);
    for (size_t i = 0; i < a.nitems; i++)
        assert_int_equal(assets_add(&b, a.items[i].name, a.items[i].data, a.items[i].len), 0);
    assert_int_equal(assets_read(&b, "sub/b.txt", &d2, &n, err, sizeof err), 0);
    assert_int_equal(n, 6);
    assert_memory_equal(d2, "bravo!", 6);
    assets_release(&b);
    assets_release(&a);
}

static void test_slurp(void **state)
{
    fixture_t *fx = *state;
    char p[128], err[256];
    snprintf(p, sizeof p, "%s/a.txt", fx->dir);
    size_t n = 0;
    uint8_t *d = assets_slurp(p, &n, 0, err, sizeof err);
    assert_non_null(d);
    assert_int_equal(n, 5);
    assert_string_equal((char *)d, "alpha");
    free(d);
    assert_null(assets_slurp(p, &n, 4, err, sizeof err));
    assert_non_null(strstr(err, "too large"));
    snprintf(p, sizeof p, "%s/none.json", fx->dir);
    assert_null(assets_slurp(p, &n, 0, err, sizeof err));
    assert_non_null(strstr(err, "none.json: cannot open"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_names_refused, setup, teardown),
        cmocka_unit_test_setup_teardown(test_fs_read_relative, setup, teardown),
        cmocka_unit_test_setup_teardown(test_bundle_lookup, setup, teardown),
        cmocka_unit_test_setup_teardown(test_recording, setup, teardown),
        cmocka_unit_test_setup_teardown(test_slurp, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
