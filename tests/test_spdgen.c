/*
 * test_spdgen.c - `rayfarm spd NAME [SIZE]`, the SPD scene generators
 * (cli/cmd_spd.c), end to end: each scene is generated at its default size
 * factor and a small one, twice (the same bytes), loaded by the NFF reader
 * with the primitive counts its size factor gives, committed with the BVH
 * and rendered at 16 x 16 under the SPD procedure. At the default sizes the
 * number of primitive records is the SPD Readme's "total prim." column
 * (balls 7382, gears 9345, mount 8196, rings 8401, tree 8191), and the
 * sphereflake is byte for byte the SPD 3.14 file in ../shared/spd. Bad
 * arguments are refused with exit status 2. Binaries come from
 * $RAYFARM_BIN (default bin); run from the repository root.
 */
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <math.h>

#include <cmocka.h>

#include "accel/accel.h"
#include "base/stats.h"
#include "load/scene_load.h"
#include "render/render.h"

#include "support/commit.h"
#include "support/files.h"
#include "support/proc.h"

#define GEN_TIMEOUT_S 120

static char tmpdir[64];

static const char *in_tmp(const char *name) { return path_under(tmpdir, name); }

/* `rayfarm spd NAME [SIZE] -o out` (size NULL: the default), stderr to
 * errfile (NULL: inherited); the exit status. */
static int spd(const char *name, const char *size, const char *out, const char *errfile)
{
    const char *argv[8] = {test_bin("rayfarm"), "spd", name};
    int n = 3;
    if (size)
        argv[n++] = size;
    if (out) {
        argv[n++] = "-o";
        argv[n++] = out;
    }
    argv[n] = NULL;
    return proc_reap(proc_spawn(argv, NULL, errfile, SIGKILL), GEN_TIMEOUT_S);
}

/* One scene at one size factor and what it must hold. */
typedef struct gen_case {
    const char *name, *size;  /* size NULL: the SPD's default */
    uint32_t spheres, cones, tris, lights;
    uint32_t glass;           /* primitives (spheres, cones, triangles) with kt > 0 */
    unsigned records;         /* 's', 'c' and 'p' records in the file */
} gen_case_t;

/* Triangles: a gear is two 144-vertex faces (142 triangles each) and 144
 * side quads (2 each), 572 in all; squares are 2. Transmitting gears are
 * those with (4 ix + 2 iy + iz) mod 5 = 0: 1 of 1, 2 of 8, 13 of 64. */
static const gen_case_t cases[] = {
    {"balls", NULL, 7381, 0, 2, 3, 0, 7382},
    {"balls", "1", 10, 0, 2, 3, 0, 11},
    {"gears", NULL, 0, 0, 64 * 572 + 2, 5, 13 * 572, 9345},
    {"gears", "1", 0, 0, 572 + 2, 5, 572, 147},
    {"gears", "2", 0, 0, 8 * 572 + 2, 5, 2 * 572, 8 * 146 + 1},
    {"mount", NULL, 4, 0, 2 * 4096, 1, 4, 8196},
    {"mount", "2", 4, 0, 2 * 16, 1, 4, 36},
    {"rings", NULL, 4200, 4200, 2, 3, 0, 8401},
    {"rings", "2", 150, 150, 2, 3, 0, 301},
    {"shells", NULL, 5761, 0, 0, 1, 0, 5761},
    {"shells", "1", 361, 0, 0, 1, 0, 361},
    {"tree", NULL, 4095, 4095, 2, 7, 0, 8191},
    {"tree", "3", 15, 15, 2, 7, 0, 31},
};

static unsigned count_records(const char *text)
{
    unsigned n = 0;
    for (const char *p = text; *p; p++) {
        bool line_start = p == text || p[-1] == '\n';
        if (line_start && (*p == 's' || *p == 'c' || *p == 'p') && p[1] == ' ')
            n++;
    }
    return n;
}

static uint32_t count_glass(const scene_t *s)
{
    uint32_t n = 0;
    for (uint32_t i = 0; i < s->nspheres; i++)
        n += s->materials[s->spheres[i].material].kt > 0;
    for (uint32_t i = 0; i < s->ncones; i++)
        n += s->materials[s->cones[i].material].kt > 0;
    for (uint32_t i = 0; i < s->ntris; i++)
        n += s->materials[s->tris[i].material & TRI_MAT_MASK].kt > 0;
    return n;
}

static void check_case(const gen_case_t *g)
{
    char file[64], again[80];
    snprintf(file, sizeof file, "%s-%s.nff", g->name, g->size ? g->size : "default");
    snprintf(again, sizeof again, "again-%s", file);
    const char *path = in_tmp(file), *path2 = in_tmp(again);
    assert_int_equal(spd(g->name, g->size, path, NULL), 0);
    assert_int_equal(spd(g->name, g->size, path2, NULL), 0);
    size_t len, len2;
    char *text = slurp_or_fail(path, &len), *text2 = slurp_or_fail(path2, &len2);
    assert_true(len == len2 && memcmp(text, text2, len) == 0); /* deterministic */
    free(text2);
    print_message("  %-6s size %-7s %7zu bytes, %u records\n", g->name,
                  g->size ? g->size : "default", len, count_records(text));
    assert_int_equal(count_records(text), g->records);

    char err[512] = "";
    scene_t *s = scene_load_nff(file, text, len, NULL, err, sizeof err);
    free(text);
    if (!s)
        fail_msg("%s", err);
    assert_int_equal(s->nspheres, g->spheres);
    assert_int_equal(s->ncones, g->cones);
    assert_int_equal(s->ntris, g->tris);
    assert_int_equal(s->nlights, g->lights);
    assert_int_equal(count_glass(s), g->glass);
    assert_int_equal(s->camera.width, 512);

    accel_t *acc = test_commit(s, ACCEL_BVH);
    render_settings_t rs;
    render_settings_default(&rs);
    rs.spd = true;
    rs.width = rs.height = 16;
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    float rgb[16 * 16 * 3];
    counters_t c;
    memset(&c, 0, sizeof c);
    int rc = render_image(s, acc, &rs, 2, 0, rgb, &c, NULL, NULL);
    accel_destroy(&acc);
    scene_destroy(&s);
    assert_int_equal(rc, 0);
    assert_int_equal(c.primary, 17 * 17);
    assert_true(c.eye_hits > 0); /* the camera looks at the scene */
    for (size_t i = 0; i < sizeof rgb / sizeof rgb[0]; i++)
        assert_true(isfinite(rgb[i]) && rgb[i] >= 0);
}

static void test_scenes(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        check_case(&cases[i]);
}

/* The sphereflake at its default size is the SPD 3.14 file, byte for byte:
 * the same numbers, printed the same way. And stdout carries the same
 * bytes as -o. */
static void test_balls_is_published_file(void **state)
{
    (void)state;
    const char *out = in_tmp("balls.nff");
    assert_int_equal(spd("balls", NULL, out, NULL), 0);
    size_t len, plen;
    char *ours = slurp_or_fail(out, &len);
    char *published = slurp_or_fail("../shared/spd/balls.nff", &plen);
    assert_int_equal(len, plen);
    assert_memory_equal(ours, published, len);
    free(published);

    const char *argv[] = {test_bin("rayfarm"), "spd", "balls", NULL};
    const char *piped = in_tmp("balls-stdout.nff");
    assert_int_equal(proc_reap(proc_spawn(argv, piped, NULL, SIGKILL), GEN_TIMEOUT_S), 0);
    char *text = slurp_or_fail(piped, &plen);
    assert_int_equal(len, plen);
    assert_memory_equal(ours, text, len);
    free(text);
    free(ours);
}

/* Bad arguments: exit status 2 and a message that says what is wrong;
 * an output that cannot be written: 1. */
static void test_bad_arguments(void **state)
{
    (void)state;
    static const struct {
        const char *name, *size;
        int status;
        const char *msg;
    } bad[] = {
        {"teapots", NULL, 2, "unknown scene 'teapots'"},
        {"mount", "8", 2, "mount: SIZE: expected an integer in 1..7, got '8'"},
        {"gears", "0", 2, "gears: SIZE: expected an integer in 1..10, got '0'"},
        {"tree", "x", 2, "tree: SIZE: expected an integer in 0..18, got 'x'"},
        {"balls", "-1", 2, "unknown option '-1'"},
    };
    char errfile[160];
    snprintf(errfile, sizeof errfile, "%s", in_tmp("err.txt")); /* in_tmp's buffers rotate */
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(spd(bad[i].name, bad[i].size, in_tmp("bad.nff"), errfile),
                         bad[i].status);
        char *msg = slurp_or_fail(errfile, NULL);
        if (!strstr(msg, bad[i].msg))
            fail_msg("'%s %s': stderr '%s' lacks '%s'", bad[i].name,
                     bad[i].size ? bad[i].size : "", msg, bad[i].msg);
        free(msg);
        assert_int_equal(access(in_tmp("bad.nff"), F_OK), -1); /* nothing written */
    }
    assert_int_equal(spd("balls", "1", in_tmp("no/such/dir/b.nff"), errfile), 1);
    char *msg = slurp_or_fail(errfile, NULL);
    assert_non_null(strstr(msg, "no/such/dir/b.nff"));
    free(msg);
}

static int setup(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/rf-spdgen-XXXXXX");
    if (access(test_bin("rayfarm"), X_OK) == 0 && mkdtemp(tmpdir))
        return 0;
    fprintf(stderr, "%s not found (set RAYFARM_BIN), or no temporary directory\n",
            test_bin("rayfarm"));
    return -1;
}

static int teardown(void **state)
{
    (void)state;
    remove_tree(tmpdir);
    return 0;
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_scenes),
        cmocka_unit_test(test_balls_is_published_file),
        cmocka_unit_test(test_bad_arguments),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
