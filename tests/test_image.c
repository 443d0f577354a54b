/* test_image.c - framebuffer, PNG encode/decode round trips, atomic write,
 * heat map. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <math.h>

#include <cmocka.h>

#include "load/assets.h"
#include "render/image.h"
#include "support/dirs.h"

static image_t *round_trip(const image_t *img, int bits)
{
    uint8_t *png = NULL;
    size_t len = 0;
    char err[256];
    assert_int_equal(image_encode_png(img, bits, &png, &len, err, sizeof err), 0);
    assert_true(len > 8);
    image_t *back = image_decode_png(png, len, err, sizeof err);
    free(png);
    assert_non_null(back);
    assert_int_equal(back->w, img->w);
    assert_int_equal(back->h, img->h);
    return back;
}

static void test_new_destroy(void **state)
{
    (void)state;
    assert_null(image_new(0, 4));
    assert_null(image_new(4, -1));
    image_t *img = image_new(3, 2);
    assert_non_null(img);
    for (int i = 0; i < 3 * 2 * 3; i++)
        assert_true(img->rgb[i] == 0.0f);
    image_destroy(&img);
    assert_null(img);
    image_destroy(&img); /* accepts NULL */
}

static void test_round_trip_8bit_exact(void **state)
{
    (void)state;
    image_t *img = image_new(256, 3);
    for (int x = 0; x < 256; x++) {
        for (int c = 0; c < 3; c++) {
            img->rgb[(0 * 256 + x) * 3 + c] = (float)(x / 255.0);          /* every level */
            img->rgb[(1 * 256 + x) * 3 + c] = (float)((255 - x) / 255.0);
            img->rgb[(2 * 256 + x) * 3 + c] = (float)(((x * 7 + c) % 256) / 255.0);
        }
    }
    image_t *back = round_trip(img, 8);
    assert_memory_equal(back->rgb, img->rgb, sizeof(float) * 256 * 3 * 3);
    image_destroy(&back);
    image_destroy(&img);
}

static void test_quantise_8bit(void **state)
{
    (void)state;
    /* value -> expected level */
    const struct {
        float v;
        int q;
    } cases[] = {
        {(float)(10.49 / 255), 10}, {(float)(10.51 / 255), 11}, {0.0f, 0},    {1.0f, 255},
        {-0.5f, 0},                 {2.0f, 255},                {NAN, 0},     {INFINITY, 255},
        {-INFINITY, 0},             {(float)(254.6 / 255), 255}, {1e-9f, 0},
    };
    int n = (int)(sizeof cases / sizeof cases[0]);
    image_t *img = image_new(n, 1);
    for (int i = 0; i < n; i++)
        for (int c = 0; c < 3; c++)
            img->rgb[i * 3 + c] = cases[i].v;
    image_t *back = round_trip(img, 8);
    for (int i = 0; i < n; i++)
        for (int c = 0; c < 3; c++)
            assert_true(back->rgb[i * 3 + c] == (float)(cases[i].q / 255.0));
    image_destroy(&back);
    image_destroy(&img);
}

static void test_round_trip_16bit(void **state)
{
    (void)state;
    static const int levels[] = {0, 1, 2, 255, 256, 1000, 0x1234, 32767, 32768, 65534, 65535};
    int n = (int)(sizeof levels / sizeof levels[0]);
    image_t *img = image_new(n, 2);
    for (int i = 0; i < n; i++)
        for (int c = 0; c < 3; c++) {
            img->rgb[i * 3 + c] = (float)(levels[i] / 65535.0);
            img->rgb[(n + i) * 3 + c] = (float)((levels[i] + 0.3) / 65535.0); /* rounds down */
        }
    image_t *back = round_trip(img, 16);
    for (int i = 0; i < n; i++)
        for (int c = 0; c < 3; c++) {
            float want = (float)(levels[i] / 65535.0);
            assert_true(back->rgb[i * 3 + c] == want);
            if (levels[i] < 65535)
                assert_true(back->rgb[(n + i) * 3 + c] == want);
        }
    /* 16-bit keeps precision 8-bit cannot: 1000 and 1001 differ */
    assert_true(back->rgb[5 * 3] != (float)(1001 / 65535.0));
    image_destroy(&back);
    image_destroy(&img);
}

static void test_bad_bits(void **state)
{
    (void)state;
    image_t *img = image_new(2, 2);
    uint8_t *png = NULL;
    size_t len = 0;
    char err[256] = "";
    assert_int_equal(image_encode_png(img, 12, &png, &len, err, sizeof err), -1);
    assert_non_null(strstr(err, "8 or 16"));
    assert_null(png);
    image_destroy(&img);
}

static void test_write_atomic(void **state)
{
    (void)state;
    char dir[] = "/tmp/rf-image-XXXXXX";
    assert_non_null(mkdtemp(dir));
    char path[128], err[256];
    snprintf(path, sizeof path, "%s/out.png", dir);
    image_t *img = image_new(4, 3);
    for (int i = 0; i < 4 * 3 * 3; i++)
        img->rgb[i] = (float)i / 36.0f;
    assert_int_equal(image_write_png(img, path, 8, err, sizeof err), 0);
    assert_int_equal(dir_count(dir), 1); /* no temporary left behind */
    /* the file holds exactly what image_encode_png makes */
    size_t flen = 0, mlen = 0;
    uint8_t *file = assets_slurp(path, &flen, 0, err, sizeof err);
    uint8_t *mem = NULL;
    assert_non_null(file);
    assert_int_equal(image_encode_png(img, 8, &mem, &mlen, err, sizeof err), 0);
    assert_int_equal(flen, mlen);
    assert_memory_equal(file, mem, flen);
    free(file);
    free(mem);
    /* overwriting is atomic too */
    assert_int_equal(image_write_png(img, path, 16, err, sizeof err), 0);
    assert_int_equal(dir_count(dir), 1);
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    assert_int_equal(st.st_mode & 0777, 0644);
    unlink(path);

    /* rename onto a directory fails after the temporary was written: it
     * must be removed and nothing else created */
    char sub[160];
    snprintf(sub, sizeof sub, "%s/isdir.png", dir);
    assert_int_equal(mkdir(sub, 0700), 0);
    err[0] = 0;
    assert_int_equal(image_write_png(img, sub, 8, err, sizeof err), -1);
    assert_non_null(strstr(err, "isdir.png: rename failed"));
    assert_int_equal(dir_count(dir), 1);
    rmdir(sub);

    /* a missing directory: error naming the path, no output */
    snprintf(path, sizeof path, "%s/missing/out.png", dir);
    err[0] = 0;
    assert_int_equal(image_write_png(img, path, 8, err, sizeof err), -1);
    assert_non_null(strstr(err, path));
    assert_int_equal(dir_count(dir), 0);
    assert_int_not_equal(access(path, F_OK), 0);
    rmdir(dir);
    image_destroy(&img);
}

static void test_decode_garbage(void **state)
{
    (void)state;
    char err[256] = "";
    const uint8_t junk[] = "definitely not a png file";
    assert_null(image_decode_png(junk, sizeof junk, err, sizeof err));
    assert_non_null(strstr(err, "not a PNG"));
    /* a valid PNG cut short */
    image_t *img = image_new(8, 8);
    uint8_t *png;
    size_t len;
    assert_int_equal(image_encode_png(img, 8, &png, &len, err, sizeof err), 0);
    assert_null(image_decode_png(png, len / 2, err, sizeof err));
    free(png);
    image_destroy(&img);
}

static void test_heatmap(void **state)
{
    (void)state;
    const double v[6] = {0, 1, 2, 3, 4, NAN};
    image_t *img = image_heatmap(v, 3, 2);
    assert_non_null(img);
    const float want[6][3] = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {1, 1, 0}, {1, 1, 1}, {0, 0, 0}};
    for (int i = 0; i < 6; i++)
        for (int c = 0; c < 3; c++)
            assert_true(img->rgb[i * 3 + c] == want[i][c]);
    image_destroy(&img);
    /* half-way between stops interpolates; all-zero input stays black */
    const double w[2] = {0.5, 4};
    img = image_heatmap(w, 2, 1);
    assert_true(fabsf(img->rgb[2] - 0.5f) < 1e-6f);
    image_destroy(&img);
    const double z[2] = {0, 0};
    img = image_heatmap(z, 2, 1);
    for (int i = 0; i < 6; i++)
        assert_true(img->rgb[i] == 0.0f);
    image_destroy(&img);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_new_destroy),
        cmocka_unit_test(test_round_trip_8bit_exact),
        cmocka_unit_test(test_quantise_8bit),
        cmocka_unit_test(test_round_trip_16bit),
        cmocka_unit_test(test_bad_bits),
        cmocka_unit_test(test_write_atomic),
        cmocka_unit_test(test_decode_garbage),
        cmocka_unit_test(test_heatmap),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
