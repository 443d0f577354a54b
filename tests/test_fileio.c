/*
 * test_fileio.c - whole-file reads and atomic writes (common/base/fileio.c):
 * contents and modes, overwriting, each failure (no directory, a
 * directory in the way, a write cut short by RLIMIT_FSIZE) reported with
 * the path and the step and leaving no temporary file; directory fsync;
 * reads of regular files, refusals of the others, limits, growing files.
 */
#include <errno.h>
#include <fcntl.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>

#include "base/fileio.h"
#include "support/files.h"

typedef struct fixture {
    char dir[64];
    char path[128];
} fixture_t;

static int setup(void **state)
{
    fixture_t *f = calloc(1, sizeof *f);
    if (!f)
        return -1;
    snprintf(f->dir, sizeof f->dir, "/tmp/rf-fileio-XXXXXX");
    if (!mkdtemp(f->dir)) {
        free(f);
        return -1;
    }
    snprintf(f->path, sizeof f->path, "%s/out.bin", f->dir);
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    fixture_t *f = *state;
    remove_tree(f->dir);
    free(f);
    return 0;
}

/* path holds exactly the len bytes want (read back with fileio_read_all,
 * NUL after them) and has permissions mode. */
static void check_file(const char *path, const char *want, size_t len, mode_t mode)
{
    char err[256] = "";
    size_t got = 0;
    uint8_t *b = fileio_read_all(path, NULL, 1 << 20, &got, err, sizeof err);
    if (!b)
        fail_msg("%s", err);
    assert_int_equal(got, len);
    assert_memory_equal(b, want, len);
    assert_int_equal(b[len], 0);
    free(b);
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    assert_int_equal(st.st_mode & 0777, mode);
}

static void test_write_new_and_overwrite(void **state)
{
    fixture_t *f = *state;
    char err[256] = "";
    assert_int_equal(fileio_write_atomic(f->path, "hello", 5, 0644, err, sizeof err), 0);
    assert_int_equal(count_entries(f->dir), 1);
    check_file(f->path, "hello", 5, 0644);
    /* overwrite: other contents, other mode, still one entry */
    assert_int_equal(fileio_write_atomic(f->path, "xy", 2, 0600, err, sizeof err), 0);
    assert_int_equal(count_entries(f->dir), 1);
    check_file(f->path, "xy", 2, 0600);
    /* an empty file is a file */
    assert_int_equal(fileio_write_atomic(f->path, NULL, 0, 0644, err, sizeof err), 0);
    check_file(f->path, "", 0, 0644);
}

static void test_write_missing_dir(void **state)
{
    fixture_t *f = *state;
    char path[192], err[256] = "";
    snprintf(path, sizeof path, "%s/missing/out.png", f->dir);
    errno = 0;
    assert_int_equal(fileio_write_atomic(path, "data", 4, 0644, err, sizeof err), -1);
    assert_int_equal(errno, ENOENT);
    char want[320];
    snprintf(want, sizeof want, "%s: cannot create temporary file: %s", path, strerror(ENOENT));
    assert_string_equal(err, want);
    assert_int_equal(count_entries(f->dir), 0); /* nothing made, no temporary */
    assert_int_not_equal(access(path, F_OK), 0);
}

static void test_write_onto_directory(void **state)
{
    fixture_t *f = *state;
    char sub[192], err[256] = "";
    snprintf(sub, sizeof sub, "%s/isdir.png", f->dir);
    assert_int_equal(mkdir(sub, 0700), 0);
    /* the rename fails after the temporary was written: it must go */
    assert_int_equal(fileio_write_atomic(sub, "data", 4, 0644, err, sizeof err), -1);
    assert_non_null(strstr(err, "isdir.png: rename failed: "));
    assert_int_equal(count_entries(f->dir), 1);
    struct stat st;
    assert_int_equal(stat(sub, &st), 0);
    assert_true(S_ISDIR(st.st_mode));
}

static void test_write_cut_short(void **state)
{
    fixture_t *f = *state;
    char err[256] = "";
    /* an old file that must survive the failed replacement */
    assert_int_equal(fileio_write_atomic(f->path, "old", 3, 0644, err, sizeof err), 0);
    static char big[4096];
    memset(big, 'z', sizeof big);
    struct rlimit old, small;
    assert_int_equal(getrlimit(RLIMIT_FSIZE, &old), 0);
    small = old;
    small.rlim_cur = 1000;
    void (*prev)(int) = signal(SIGXFSZ, SIG_IGN); /* EFBIG instead of a signal */
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &small), 0);
    int rc = fileio_write_atomic(f->path, big, sizeof big, 0644, err, sizeof err);
    int e = errno;
    setrlimit(RLIMIT_FSIZE, &old);
    signal(SIGXFSZ, prev);
    assert_int_equal(rc, -1);
    assert_int_equal(e, EFBIG);
    assert_non_null(strstr(err, "out.bin: write failed: "));
    assert_int_equal(count_entries(f->dir), 1);
    check_file(f->path, "old", 3, 0644);
}

static void test_fsync_dir(void **state)
{
    fixture_t *f = *state;
    assert_int_equal(fileio_fsync_dir(f->dir), 0);
    assert_int_equal(fileio_fsync_dir("."), 0);
    char p[192];
    snprintf(p, sizeof p, "%s/none", f->dir);
    errno = 0;
    assert_int_equal(fileio_fsync_dir(p), -1);
    assert_int_equal(errno, ENOENT);
    char err[256];
    assert_int_equal(fileio_write_atomic(f->path, "x", 1, 0644, err, sizeof err), 0);
    errno = 0;
    assert_int_equal(fileio_fsync_dir(f->path), -1); /* a file is not a directory */
    assert_int_equal(errno, ENOTDIR);
}

static void test_read_refusals(void **state)
{
    fixture_t *f = *state;
    char err[256] = "";
    size_t len = 7;
    char p[192], want[320];
    /* missing: the label names it */
    snprintf(p, sizeof p, "%s/none.obj", f->dir);
    assert_null(fileio_read_all(p, "none.obj", 100, &len, err, sizeof err));
    snprintf(want, sizeof want, "none.obj: cannot open: %s", strerror(ENOENT));
    assert_string_equal(err, want);
    assert_int_equal(len, 7); /* untouched */
    /* a directory, a FIFO (without blocking) */
    assert_null(fileio_read_all(f->dir, NULL, 100, &len, err, sizeof err));
    snprintf(want, sizeof want, "%s: not a regular file", f->dir);
    assert_string_equal(err, want);
    snprintf(p, sizeof p, "%s/fifo", f->dir);
    assert_int_equal(mkfifo(p, 0600), 0);
    assert_null(fileio_read_all(p, "fifo", 100, &len, err, sizeof err));
    assert_string_equal(err, "fifo: not a regular file");
    /* over the limit, and exactly at it */
    assert_int_equal(fileio_write_atomic(f->path, "0123456789", 10, 0644, err, sizeof err), 0);
    assert_null(fileio_read_all(f->path, "ten", 9, &len, err, sizeof err));
    assert_string_equal(err, "ten: file too large (10 bytes, limit 9)");
    uint8_t *b = fileio_read_all(f->path, "ten", 10, &len, err, sizeof err);
    assert_non_null(b);
    assert_int_equal(len, 10);
    assert_int_equal(b[10], 0);
    free(b);
    /* empty */
    assert_int_equal(fileio_write_atomic(f->path, "", 0, 0644, err, sizeof err), 0);
    b = fileio_read_all(f->path, NULL, 0, &len, err, sizeof err);
    assert_non_null(b);
    assert_int_equal(len, 0);
    assert_int_equal(b[0], 0);
    free(b);
}

/* /proc files report size 0 and have contents: the buffer grows as they
 * are read, up to the limit. */
static void test_read_growing(void **state)
{
    (void)state;
    char err[256] = "";
    size_t len = 0;
    uint8_t *b = fileio_read_all("/proc/self/status", NULL, 1 << 20, &len, err, sizeof err);
    if (!b && strstr(err, "not a regular file")) {
        skip(); /* no procfs here */
        return;
    }
    assert_non_null(b);
    assert_true(len > 100);
    assert_int_equal(strlen((char *)b), len);
    assert_non_null(strstr((char *)b, "Name:"));
    free(b);
    assert_null(fileio_read_all("/proc/self/status", "status", 50, &len, err, sizeof err));
    assert_string_equal(err, "status: file too large (limit 50 bytes)");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_write_new_and_overwrite, setup, teardown),
        cmocka_unit_test_setup_teardown(test_write_missing_dir, setup, teardown),
        cmocka_unit_test_setup_teardown(test_write_onto_directory, setup, teardown),
        cmocka_unit_test_setup_teardown(test_write_cut_short, setup, teardown),
        cmocka_unit_test_setup_teardown(test_fsync_dir, setup, teardown),
        cmocka_unit_test_setup_teardown(test_read_refusals, setup, teardown),
        cmocka_unit_test(test_read_growing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
