/* test_output.c - the image outputs of `rayfarm render`, end to end: a
 * float OpenEXR frame holds the renderer's values exactly, so every other
 * output of the same render is checked against it: sRGB PNGs (8 and 16
 * bits) hold colour_srgb_encode8/16 of them, a 16-bit linear PNG their
 * rounding, and a half EXR equals the 16-bit linear PNG within half
 * precision. The default PNG is sRGB, --spd's and the debug views' the
 * classic linear one, and frames are the same for any number of threads. The EXR tests
 * are skipped in a build without OpenEXR. Binaries come from
 * $RAYFARM_BIN (default bin). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <signal.h>
#include <string.h>
#include <unistd.h>

#include <math.h>

#include <cJSON.h>
#include <cmocka.h>

#include "base/colour.h"
#include "render/image.h"

#include "support/files.h"
#include "support/proc.h"
#include "support/skip.h"

#define SCENE "scenes/seed.json"
#define SIZE "96x72"
#define RENDER_TIMEOUT_S 300

static char tmpdir[64];

/* Skips the calling test, saying why, in a build without OpenEXR. */
static void skip_without_exr(void)
{
    if (!image_have_exr())
        skip_test("built without OpenEXR (install libopenexr-dev and rebuild)");
}

static const char *bin(void) { return test_bin("rayfarm"); }

static const char *in_tmp(const char *name) { return path_under(tmpdir, name); }

/* Runs `rayfarm render SCENE -o out --size SIZE -q args...` (NULL ends
 * args); its exit status (-1 when it outlived RENDER_TIMEOUT_S). */
static int render(const char *out, const char *const *args)
{
    const char *argv[32] = {bin(), "render", SCENE, "-o", out, "--size", SIZE, "-q"};
    int n = 8;
    for (int i = 0; args && args[i] && n < 31; i++)
        argv[n++] = args[i];
    argv[n] = NULL;
    return proc_reap(proc_spawn(argv, NULL, NULL, SIGKILL), RENDER_TIMEOUT_S);
}

static uint8_t *slurp_bytes(const char *path, size_t *len)
{
    return (uint8_t *)slurp_or_fail(path, len);
}

/* The image in the PNG or EXR file at path (by its name). */
static image_t *read_image(const char *path)
{
    size_t len;
    uint8_t *d = slurp_bytes(path, &len);
    char err[256];
    image_t *img = image_format_of_path(path) == IMAGE_EXR
                       ? image_decode_exr(d, len, err, sizeof err)
                       : image_decode_png(d, len, err, sizeof err);
    free(d);
    if (!img)
        fail_msg("%s: %s", path, err);
    return img;
}

static bool same_file(const char *a, const char *b)
{
    size_t la, lb;
    uint8_t *da = slurp_bytes(a, &la), *db = slurp_bytes(b, &lb);
    bool same = la == lb && memcmp(da, db, la) == 0;
    free(da);
    free(db);
    return same;
}

static int setup(void **state)
{
    (void)state;
    if (access(bin(), X_OK) != 0) {
        fprintf(stderr, "%s not found (set RAYFARM_BIN)\n", bin());
        return -1;
    }
    snprintf(tmpdir, sizeof tmpdir, "/tmp/rf-output-XXXXXX");
    return mkdtemp(tmpdir) ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    remove_tree(tmpdir);
    return 0;
}

/* The default PNG is sRGB; --spd and the debug views keep the classic
 * linear samples; an explicit transfer wins. */
static void test_default_transfer(void **state)
{
    (void)state;
    const char *srgb[] = {"--output-transfer", "srgb", NULL};
    const char *lin[] = {"--output-transfer", "linear", NULL};
    assert_int_equal(render(in_tmp("default.png"), NULL), 0);
    assert_int_equal(render(in_tmp("srgb.png"), srgb), 0);
    assert_int_equal(render(in_tmp("linear.png"), lin), 0);
    assert_true(same_file(in_tmp("default.png"), in_tmp("srgb.png")));
    assert_false(same_file(in_tmp("default.png"), in_tmp("linear.png")));
    const char *spd[] = {"--spd", NULL};
    const char *spd_lin[] = {"--spd", "--output-transfer", "linear", NULL};
    const char *spd_srgb[] = {"--spd", "--output-transfer", "srgb", NULL};
    assert_int_equal(render(in_tmp("spd.png"), spd), 0);
    assert_int_equal(render(in_tmp("spd-linear.png"), spd_lin), 0);
    assert_int_equal(render(in_tmp("spd-srgb.png"), spd_srgb), 0);
    assert_true(same_file(in_tmp("spd.png"), in_tmp("spd-linear.png")));
    assert_false(same_file(in_tmp("spd.png"), in_tmp("spd-srgb.png")));
    const char *nrm[] = {"--debug", "normals", NULL};
    const char *nrm_lin[] = {"--debug", "normals", "--output-transfer", "linear", NULL};
    assert_int_equal(render(in_tmp("normals.png"), nrm), 0);
    assert_int_equal(render(in_tmp("normals-linear.png"), nrm_lin), 0);
    assert_true(same_file(in_tmp("normals.png"), in_tmp("normals-linear.png")));
}

/* Every PNG of a render is the float frame's values encoded. */
static void test_pngs_encode_the_frame(void **state)
{
    (void)state;
    skip_without_exr();
    const char *f[] = {"--exr-pixel", "float", NULL};
    const char *s8[] = {"--output-transfer", "srgb", NULL};
    const char *s16[] = {"--output-transfer", "srgb", "--16bit", NULL};
    const char *l16[] = {"--16bit", "--output-transfer", "linear", NULL};
    assert_int_equal(render(in_tmp("f.exr"), f), 0);
    assert_int_equal(render(in_tmp("s8.png"), s8), 0);
    assert_int_equal(render(in_tmp("s16.png"), s16), 0);
    assert_int_equal(render(in_tmp("l16.png"), l16), 0);
    image_t *frame = read_image(in_tmp("f.exr"));
    image_t *a = read_image(in_tmp("s8.png")), *b = read_image(in_tmp("s16.png")),
            *c = read_image(in_tmp("l16.png"));
    assert_int_equal(frame->w, 96);
    assert_int_equal(frame->h, 72);
    size_t n = (size_t)frame->w * frame->h * 3, above1 = 0;
    for (size_t i = 0; i < n; i++) {
        float v = frame->rgb[i];
        above1 += v > 1;
        assert_true(a->rgb[i] == (float)(colour_srgb_encode8(v) / 255.0));
        assert_true(b->rgb[i] == (float)(colour_srgb_encode16(v) / 65535.0));
        double q = v > 0 ? (v < 1 ? floor((double)v * 65535 + 0.5) : 65535) : 0;
        assert_true(c->rgb[i] == (float)(q / 65535.0));
    }
    print_message("%zu samples checked, %zu above 1\n", n, above1);
    image_destroy(&frame);
    image_destroy(&a);
    image_destroy(&b);
    image_destroy(&c);
}

/* A half frame equals the 16-bit linear PNG within half precision. */
static void test_half_exr_matches_16bit_png(void **state)
{
    (void)state;
    skip_without_exr();
    const char *l16[] = {"--16bit", "--output-transfer", "linear", NULL};
    assert_int_equal(render(in_tmp("h.exr"), NULL), 0);
    assert_int_equal(render(in_tmp("p16.png"), l16), 0);
    image_t *h = read_image(in_tmp("h.exr")), *p = read_image(in_tmp("p16.png"));
    size_t n = (size_t)h->w * h->h * 3;
    for (size_t i = 0; i < n; i++) {
        double hv = h->rgb[i], pv = p->rgb[i];
        double clamped = hv < 1 ? hv : 1;
        /* half: 11 significant bits (2^-24 absolute below 2^-14); the
         * PNG: rounding to 1/65535 */
        double tol = fmax(fabs(hv) * 0x1p-11, 0x1p-24) + 0.5 / 65535;
        if (!(fabs(clamped - pv) <= tol))
            fail_msg("sample %zu: half %.9g, 16-bit PNG %.9g", i, hv, pv);
    }
    image_destroy(&h);
    image_destroy(&p);
}

/* The frame's header carries the scene name and the counters of the
 * stats file, and the bytes do not depend on the number of threads. */
static void test_exr_header_and_threads(void **state)
{
    (void)state;
    skip_without_exr();
    const char *t1[] = {"--threads", "1", "--stats-json", in_tmp("s1.json"), NULL};
    const char *t2[] = {"--threads", "2", "--band-rows", "5", NULL};
    assert_int_equal(render(in_tmp("t1.exr"), t1), 0);
    assert_int_equal(render(in_tmp("t2.exr"), t2), 0);
    assert_true(same_file(in_tmp("t1.exr"), in_tmp("t2.exr")));
    size_t len, jlen;
    uint8_t *d = slurp_bytes(in_tmp("t1.exr"), &len);
    char *js = slurp_or_fail(in_tmp("s1.json"), &jlen);
    cJSON *j = cJSON_ParseWithLength(js, jlen);
    assert_non_null(j);
    const cJSON *rays = cJSON_GetObjectItem(cJSON_GetObjectItem(j, "rays"), "total");
    const cJSON *prim = cJSON_GetObjectItem(cJSON_GetObjectItem(j, "rays"), "primary");
    assert_true(cJSON_IsNumber(rays) && cJSON_IsNumber(prim));
    /* attributes are stored as name \0 type \0 size value: find them */
    const char *want[] = {"rayfarm/scene\0string", "rayfarm/rays\0double", "rayfarm/primary\0double"};
    size_t wlen[] = {sizeof "rayfarm/scene\0string", sizeof "rayfarm/rays\0double",
                     sizeof "rayfarm/primary\0double"};
    double got[3] = {0, 0, 0};
    for (int k = 0; k < 3; k++) {
        const uint8_t *at = NULL;
        for (size_t i = 0; i + wlen[k] + 12 < len && !at; i++)
            if (memcmp(d + i, want[k], wlen[k]) == 0)
                at = d + i + wlen[k];
        if (!at)
            fail_msg("attribute %s not in the header", want[k]);
        if (k == 0) {
            assert_true(at[0] == 9 && at[1] == 0 && at[2] == 0 && at[3] == 0);
            assert_memory_equal(at + 4, "seed.json", 9);
        } else {
            uint64_t bits = 0; /* EXR is little-endian */
            for (int b = 7; b >= 0; b--)
                bits = bits << 8 | at[4 + b];
            memcpy(&got[k], &bits, 8);
        }
    }
    assert_true(got[1] == rays->valuedouble);
    assert_true(got[2] == prim->valuedouble);
    cJSON_Delete(j);
    free(js);
    free(d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_default_transfer),
        cmocka_unit_test(test_pngs_encode_the_frame),
        cmocka_unit_test(test_half_exr_matches_16bit_png),
        cmocka_unit_test(test_exr_header_and_threads),
    };
    return tests_status(cmocka_run_group_tests(tests, setup, teardown), TESTS_COUNT(tests));
}
