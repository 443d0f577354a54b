/*
 * test_fuzz_regress.c - replays every seed (tests/corpus/<target>/) and
 * every crash ever found (tests/crashes/<target>/) through the entry
 * points of the libFuzzer targets (tests/fuzz/, docs/fuzzing.md), so a
 * fixed crash stays fixed. Under `make test` this runs with ASan/UBSan,
 * which turn a crash, leak or undefined behaviour back into a failure.
 *
 * Asserts for every file: no property failure (FUZZ_BROKEN: a refusal
 * without a message naming the input, a codec that does not round-trip).
 * For crash files: a clean refusal (FUZZ_REFUSED with a message), except
 * files whose name starts with "ok-", which must be accepted. For each
 * corpus: at least one seed accepted and one refused, so both paths run.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <dirent.h>
#include <sys/stat.h>

#include <cmocka.h>

#include "support/files.h"

#define FUZZ_NO_MAIN
#include "fuzz/fuzz_common.c"
#include "fuzz/fuzz_bundle.c"
#include "fuzz/fuzz_json.c"
#include "fuzz/fuzz_nff.c"
#include "fuzz/fuzz_obj.c"
#include "fuzz/fuzz_png.c"
#include "fuzz/fuzz_proto.c"

typedef int (*entry_fn)(const uint8_t *data, size_t len, char *err, size_t errlen);

typedef struct tally {
    int files, accepted, refused;
} tally_t;

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Feeds every regular file of dir (absent: nothing) to fn, in name order. */
static void replay_dir(const char *dir, entry_fn fn, bool crashes, tally_t *t)
{
    DIR *d = opendir(dir);
    if (!d)
        return;
    char **names = NULL;
    size_t n = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.')
            continue;
        names = realloc(names, (n + 1) * sizeof *names);
        assert_non_null(names);
        names[n] = strdup(e->d_name);
        assert_non_null(names[n]);
        n++;
    }
    closedir(d);
    if (n > 1)
        qsort(names, n, sizeof *names, cmp_str);
    for (size_t i = 0; i < n; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        struct stat st;
        if (stat(path, &st) == 0 && S_ISREG(st.st_mode)) {
            size_t len;
            uint8_t *data = (uint8_t *)slurp_or_fail(path, &len);
            char err[1024];
            err[0] = 0;
            int rc = fn(data, len, err, sizeof err);
            free(data);
            t->files++;
            if (rc == FUZZ_ACCEPTED)
                t->accepted++;
            else if (rc == FUZZ_REFUSED)
                t->refused++;
            if (rc == FUZZ_BROKEN)
                fail_msg("%s: %s", path, err);
            if (crashes && strncmp(names[i], "ok-", 3) == 0 && rc != FUZZ_ACCEPTED)
                fail_msg("%s: expected to be accepted now, got: %s", path, err);
            if (crashes && strncmp(names[i], "ok-", 3) != 0 && (rc != FUZZ_REFUSED || !err[0]))
                fail_msg("%s: expected a clean refusal, got %s", path,
                         rc == FUZZ_ACCEPTED ? "acceptance" : err);
        }
        free(names[i]);
    }
    free(names);
}

static void replay(const char *target, entry_fn fn)
{
    char dir[256];
    tally_t seeds = {0, 0, 0}, crashes = {0, 0, 0};
    snprintf(dir, sizeof dir, "tests/corpus/%s", target);
    replay_dir(dir, fn, false, &seeds);
    snprintf(dir, sizeof dir, "tests/crashes/%s", target);
    replay_dir(dir, fn, true, &crashes);
    print_message("%s: %d seeds (%d accepted, %d refused), %d crash files\n", target,
                  seeds.files, seeds.accepted, seeds.refused, crashes.files);
    assert_true(seeds.accepted >= 1);
    assert_true(seeds.refused >= 1);
}

static void test_json(void **state)
{
    (void)state;
    replay("fuzz_json", fuzz_json_input);
}

static void test_nff(void **state)
{
    (void)state;
    replay("fuzz_nff", fuzz_nff_input);
}

static void test_obj(void **state)
{
    (void)state;
    replay("fuzz_obj", fuzz_obj_input);
}

static void test_png(void **state)
{
    (void)state;
    replay("fuzz_png", fuzz_png_input);
}

static void test_proto(void **state)
{
    (void)state;
    replay("fuzz_proto", fuzz_proto_input);
}

static void test_bundle(void **state)
{
    (void)state;
    replay("fuzz_bundle", fuzz_bundle_input);
}

/* The entry points themselves tell a refusal from a property failure. */
static void test_entry_contract(void **state)
{
    (void)state;
    char err[256];
    static const uint8_t junk[] = "\x01\x02\x03";
    assert_int_equal(fuzz_nff_input(junk, 3, err, sizeof err), FUZZ_REFUSED);
    assert_memory_equal(err, FUZZ_NFF_NAME ":", strlen(FUZZ_NFF_NAME) + 1);
    snprintf(err, sizeof err, "other.nff:1: x");
    assert_int_equal(fuzz_refused(FUZZ_NFF_NAME ":", err, sizeof err), FUZZ_BROKEN);
    err[0] = 0;
    assert_int_equal(fuzz_refused(NULL, err, sizeof err), FUZZ_BROKEN);
    assert_int_equal(fuzz_proto_input(junk, 0, err, sizeof err), FUZZ_REFUSED);
    assert_true(err[0] != 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_entry_contract), cmocka_unit_test(test_json),
        cmocka_unit_test(test_nff),            cmocka_unit_test(test_obj),
        cmocka_unit_test(test_png),            cmocka_unit_test(test_proto),
        cmocka_unit_test(test_bundle),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
