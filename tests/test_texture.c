/* test_texture.c - checker parity, texel centres, wrapping and seams,
 * filters, and PNG decoding of every colour type (PNGs built byte by byte
 * by tests/support/png.h, with stored deflate blocks, so each layout is
 * exactly known). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <float.h>
#include <math.h>

#include <cmocka.h>

#include "support/png.h"
#include "support/rng.h"

#include "render/image.h"
#include "scene/texture.h"

/* Adam7-interlaced 8-bit RGB PNG of w x h from packed rgb (w * 3 bytes a
 * row): each of the 7 passes is a reduced image with its own scanlines. */
static png_buf_t make_png_adam7(int w, int h, const uint8_t *rgb)
{
    static const int x0[7] = {0, 4, 0, 2, 0, 1, 0}, dx[7] = {8, 8, 4, 4, 2, 2, 1};
    static const int y0[7] = {0, 0, 4, 0, 2, 0, 1}, dy[7] = {8, 8, 8, 4, 4, 2, 2};
    png_buf_t b = {0}, raw = {0};
    png_start(&b, (uint32_t)w, (uint32_t)h, 8, 2, 1);
    for (int p = 0; p < 7; p++) {
        if (x0[p] >= w || y0[p] >= h)
            continue; /* empty pass: no scanlines at all */
        for (int y = y0[p]; y < h; y += dy[p]) {
            const uint8_t f = 0;
            png_put(&raw, &f, 1);
            for (int x = x0[p]; x < w; x += dx[p])
                png_put(&raw, rgb + ((size_t)y * w + x) * 3, 3);
        }
    }
    png_finish(&b, raw.p, raw.n);
    free(raw.p);
    return b;
}

static texture_t *decode(png_buf_t b)
{
    char err[256] = "";
    texture_t *t = texture_new_png("t.png", b.p, b.n, 0, err, sizeof err);
    if (!t)
        print_error("decode failed: %s\n", err);
    assert_non_null(t);
    free(b.p);
    return t;
}

static void expect_texel(const texture_t *t, int i, int j, double r, double g, double bl)
{
    const float *p = t->texels + ((size_t)j * t->w + i) * 3;
    assert_true(p[0] == (float)r);
    assert_true(p[1] == (float)g);
    assert_true(p[2] == (float)bl);
}

/* An image texture of w x h with distinct pseudo-random texels. */
static texture_t *make_tex(int w, int h, uint64_t seed)
{
    texture_t *t = calloc(1, sizeof *t);
    assert_non_null(t);
    t->kind = TEX_IMAGE;
    t->filter = TEX_BILINEAR;
    t->su = t->sv = 1;
    t->w = w;
    t->h = h;
    t->texels = malloc(sizeof(float) * 3 * (size_t)w * (size_t)h);
    assert_non_null(t->texels);
    for (int i = 0; i < w * h * 3; i++) {
        t->texels[i] = (float)(rng_next(&seed) % 1000) / 999.0f;
    }
    return t;
}

static bool v3_eq(vec3 a, vec3 b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

/* ---- lookups ------------------------------------------------------------ */

static void test_checker_parity(void **state)
{
    (void)state;
    vec3 c0 = v3(1, 0, 0), c1 = v3(0, 0, 1);
    texture_t *t = texture_new_checker(c0, c1);
    assert_non_null(t);
    const struct {
        double u, v;
        int odd;
    } cases[] = {
        {0.5, 0.5, 0},   {1.5, 0.5, 1},  {0.5, 1.5, 1},   {1.5, 1.5, 0},   {-0.5, 0.5, 1},
        {-0.5, -0.5, 0}, {0.0, 0.0, 0},  {1.0, 0.0, 1},   {-1e-12, 0.5, 1}, {1e300, 0.5, 0},
        {3.0, 4.0, 1},   {-3.0, 4.0, 1}, {2.999, 0.1, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        vec3 c = texture_eval(t, cases[i].u, cases[i].v, -1);
        assert_true(v3_eq(c, cases[i].odd ? c1 : c0));
    }
    /* scale: 4 squares per unit in u, 2 in v */
    t->su = 4;
    t->sv = 2;
    assert_true(v3_eq(texture_eval(t, 0.3, 0.1, -1), c1)); /* floor(1.2) + floor(0.2) = 1 */
    assert_true(v3_eq(texture_eval(t, 0.3, 0.6, -1), c0)); /* 1 + 1 */
    /* the parity is fmod(floor(x), 2) != 0 on each axis, across the range
     * of doubles: around 2^53 (the last odd integers), above it (all
     * even), negative and tiny values */
    t->su = t->sv = 1;
    uint64_t seed = 12345;
    for (int i = 0; i < 200000; i++) {
        double mag = ldexp(1.0, (int)(rng_next(&seed) % 130) - 20); /* 2^-20 .. 2^109 */
        double u = rng_range(&seed, -mag, mag), v = rng_range(&seed, -mag, mag);
        if (i % 4 == 0)
            u = 0x1p53 - (double)(rng_next(&seed) % 8); /* 2^53 - 7 .. 2^53 */
        bool odd = (fmod(floor(u), 2.0) != 0) != (fmod(floor(v), 2.0) != 0);
        assert_true(v3_eq(texture_eval(t, u, v, -1), odd ? c1 : c0));
    }
    t->su = 4;
    t->sv = 2;
    /* non-finite: c0 (texel (0, 0) of the pattern) */
    assert_true(v3_eq(texture_eval(t, NAN, 0.6, -1), c0));
    assert_true(v3_eq(texture_eval(t, 0.3, INFINITY, -1), c0));
    texture_destroy(&t);
    assert_null(t);
}

/* A lookup at a texel centre returns that texel exactly. Naive bilinear
 * code computes u * w - 0.5 in floating point and blends in a 1e-16
 * share of the neighbour, so the "exact" texel is not. */
static void test_texel_centres_exact(void **state)
{
    (void)state;
    /* widths whose reciprocals are not exact: (i + 0.5) / w * w need not
     * round back to i + 0.5 */
    static const int sizes[][2] = {{1, 1}, {3, 5}, {7, 49}, {49, 3}, {64, 64}, {100, 1}, {13, 97}};
    for (size_t k = 0; k < sizeof sizes / sizeof sizes[0]; k++) {
        int w = sizes[k][0], h = sizes[k][1];
        texture_t *t = make_tex(w, h, k + 1);
        for (int j = 0; j < h; j++) {
            for (int i = 0; i < w; i++) {
                double u = (i + 0.5) / w, v = (j + 0.5) / h;
                const float *p = t->texels + ((size_t)j * w + i) * 3;
                vec3 want = v3(p[0], p[1], p[2]);
                assert_true(v3_eq(texture_eval(t, u, v, TEX_BILINEAR), want));
                assert_true(v3_eq(texture_eval(t, u, v, TEX_NEAREST), want));
                assert_true(v3_eq(texture_eval(t, u, v, -1), want));
                /* one period away it is the same texel */
                assert_true(v3_eq(texture_eval(t, u + 1, v - 2, TEX_BILINEAR), want));
            }
        }
        texture_destroy(&t);
    }
}

static void test_nearest_is_floor(void **state)
{
    (void)state;
    texture_t *t = make_tex(4, 2, 7);
    t->filter = TEX_NEAREST;
    /* u in [0.25, 0.5) is texel 1; v in [0.5, 1) is row 1 */
    const float *p = t->texels + (1 * 4 + 1) * 3;
    vec3 want = v3(p[0], p[1], p[2]);
    assert_true(v3_eq(texture_eval(t, 0.25, 0.5, -1), want));
    assert_true(v3_eq(texture_eval(t, 0.4999, 0.9999, -1), want));
    assert_false(v3_eq(texture_eval(t, 0.5, 0.5, -1), want));
    /* the override wins over the texture's own filter */
    vec3 bl = texture_eval(t, 0.25, 0.5, TEX_BILINEAR);
    assert_false(v3_eq(bl, want));
    texture_destroy(&t);
}

/* u = 0 and u = 1 are the same place on a wrapped texture. Naive code
 * clamps at 1 (the last texel) or reads past the end of the row. */
static void test_wrap_u0_u1_agree(void **state)
{
    (void)state;
    texture_t *t = make_tex(5, 7, 3);
    const double vs[] = {0, 0.1, 0.33, 0.5, 0.77, 0.999};
    for (int f = 0; f < 2; f++) {
        for (size_t k = 0; k < sizeof vs / sizeof vs[0]; k++) {
            vec3 a = texture_eval(t, 0.0, vs[k], f);
            assert_true(v3_eq(a, texture_eval(t, 1.0, vs[k], f)));
            assert_true(v3_eq(a, texture_eval(t, -1.0, vs[k], f)));
            assert_true(v3_eq(a, texture_eval(t, 7.0, vs[k], f)));
            vec3 b = texture_eval(t, vs[k], 0.0, f);
            assert_true(v3_eq(b, texture_eval(t, vs[k], 1.0, f)));
            assert_true(v3_eq(b, texture_eval(t, vs[k], -3.0, f)));
        }
    }
    /* a tiny negative coordinate wraps to 0, not to 1 (out of range) */
    assert_true(v3_eq(texture_eval(t, -1e-30, 0.5, TEX_NEAREST), texture_eval(t, 0, 0.5, TEX_NEAREST)));
    /* with tiling: u * su = integer is the seam as well */
    t->su = 3;
    assert_true(v3_eq(texture_eval(t, 0, 0.2, 0), texture_eval(t, 1, 0.2, 0)));
    texture_destroy(&t);
}

static void test_seam_continuity(void **state)
{
    (void)state;
    int w = 6, h = 4;
    texture_t *t = make_tex(w, h, 11);
    /* at u = 0 bilinear is half texel w-1, half texel 0 (row centre v) */
    double v = 1.5 / h;
    const float *l = t->texels + ((size_t)1 * w + (w - 1)) * 3, *r = t->texels + ((size_t)1 * w) * 3;
    vec3 c = texture_eval(t, 0, v, TEX_BILINEAR);
    assert_true(fabs(c.x - 0.5 * ((double)l[0] + r[0])) < 1e-12);
    assert_true(fabs(c.y - 0.5 * ((double)l[1] + r[1])) < 1e-12);
    /* both sides of the seam approach that value */
    vec3 below = texture_eval(t, 1 - 1e-9, v, TEX_BILINEAR);
    vec3 above = texture_eval(t, 1e-9, v, TEX_BILINEAR);
    assert_true(v3_maxabs(v3_sub(below, c)) < 1e-7);
    assert_true(v3_maxabs(v3_sub(above, c)) < 1e-7);
    /* a sweep across [-1, 2] in both axes never jumps more than the slope
     * of the steepest texel difference allows (continuity everywhere) */
    double step = 1e-3, maxjump = 0;
    vec3 prev = texture_eval(t, -1, 0.3, TEX_BILINEAR);
    for (double u = -1 + step; u <= 2; u += step) {
        vec3 cur = texture_eval(t, u, 0.3, TEX_BILINEAR);
        assert_true(v3_finite(cur));
        double j = v3_maxabs(v3_sub(cur, prev));
        if (j > maxjump)
            maxjump = j;
        prev = cur;
    }
    assert_true(maxjump <= 1.0 * step * w * 1.0001 + 1e-12);
    prev = texture_eval(t, 0.7, -1, TEX_BILINEAR);
    for (double vv = -1 + step; vv <= 2; vv += step) {
        vec3 cur = texture_eval(t, 0.7, vv, TEX_BILINEAR);
        assert_true(v3_maxabs(v3_sub(cur, prev)) <= step * h * 1.0001 + 1e-12);
        prev = cur;
    }
    texture_destroy(&t);
}

static void test_non_finite_uv(void **state)
{
    (void)state;
    texture_t *t = make_tex(3, 3, 5);
    vec3 t00 = v3(t->texels[0], t->texels[1], t->texels[2]);
    const double bad[] = {NAN, INFINITY, -INFINITY};
    for (int f = -1; f < 2; f++)
        for (int k = 0; k < 3; k++) {
            assert_true(v3_eq(texture_eval(t, bad[k], 0.5, f), t00));
            assert_true(v3_eq(texture_eval(t, 0.5, bad[k], f), t00));
        }
    /* huge finite coordinates stay finite */
    assert_true(v3_finite(texture_eval(t, 1e300, -1e300, TEX_BILINEAR)));
    assert_true(v3_finite(texture_eval(t, DBL_MIN, -DBL_MIN, TEX_BILINEAR)));
    /* u * su overflowing to inf counts as non-finite */
    t->su = 1e300;
    assert_true(v3_eq(texture_eval(t, 1e300, 0.5, TEX_BILINEAR), t00));
    texture_destroy(&t);
}

/* ---- PNG decoding ------------------------------------------------------- */

static void test_png_rgb8_rgba8(void **state)
{
    (void)state;
    const uint8_t rgb[2 * 3 * 2] = {255, 0, 0, 0, 128, 7, 1, 2, 3, 250, 251, 252};
    texture_t *t = decode(png_make(2, 2, 2, 8, rgb, 6, NULL, 0, NULL, 0));
    assert_int_equal(t->w, 2);
    assert_int_equal(t->h, 2);
    expect_texel(t, 0, 0, 1, 0, 0);
    expect_texel(t, 1, 0, 0, 128 / 255.0, 7 / 255.0);
    expect_texel(t, 0, 1, 1 / 255.0, 2 / 255.0, 3 / 255.0);
    expect_texel(t, 1, 1, 250 / 255.0, 251 / 255.0, 252 / 255.0);
    /* v = 0 is the top row */
    vec3 c = texture_eval(t, 0.25, 0.25, TEX_NEAREST);
    assert_true(c.x == 1.0 && c.y == 0.0);
    texture_destroy(&t);

    const uint8_t rgba[2 * 4] = {10, 20, 30, 0, 40, 50, 60, 255};
    t = decode(png_make(2, 1, 6, 8, rgba, 8, NULL, 0, NULL, 0));
    expect_texel(t, 0, 0, 10 / 255.0, 20 / 255.0, 30 / 255.0); /* alpha dropped, not applied */
    expect_texel(t, 1, 0, 40 / 255.0, 50 / 255.0, 60 / 255.0);
    texture_destroy(&t);
}

static void test_png_16bit(void **state)
{
    (void)state;
    /* RGB16: 0x1234 0xfffe 0x0001 | 0x8000 0x00ff 0xff00 */
    const uint8_t rgb[12] = {0x12, 0x34, 0xff, 0xfe, 0x00, 0x01, 0x80, 0x00, 0x00, 0xff, 0xff, 0x00};
    texture_t *t = decode(png_make(2, 1, 2, 16, rgb, 12, NULL, 0, NULL, 0));
    expect_texel(t, 0, 0, 0x1234 / 65535.0, 0xfffe / 65535.0, 1 / 65535.0);
    expect_texel(t, 1, 0, 0x8000 / 65535.0, 0xff / 65535.0, 0xff00 / 65535.0);
    /* 16-bit precision kept: 0x1234 and 0x1200 (what 8 bits would keep) differ */
    assert_true(t->texels[0] != (float)(0x12 / 255.0));
    texture_destroy(&t);
    /* RGBA16 and gray16 and gray-alpha 16 */
    const uint8_t rgba[8] = {0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x00, 0x00};
    t = decode(png_make(1, 1, 6, 16, rgba, 8, NULL, 0, NULL, 0));
    expect_texel(t, 0, 0, 0x0102 / 65535.0, 0x0304 / 65535.0, 0x0506 / 65535.0);
    texture_destroy(&t);
    const uint8_t g16[4] = {0xab, 0xcd, 0x00, 0x10};
    t = decode(png_make(2, 1, 0, 16, g16, 4, NULL, 0, NULL, 0));
    expect_texel(t, 0, 0, 0xabcd / 65535.0, 0xabcd / 65535.0, 0xabcd / 65535.0);
    expect_texel(t, 1, 0, 0x10 / 65535.0, 0x10 / 65535.0, 0x10 / 65535.0);
    texture_destroy(&t);
    const uint8_t ga16[4] = {0x40, 0x01, 0xff, 0xff};
    t = decode(png_make(1, 1, 4, 16, ga16, 4, NULL, 0, NULL, 0));
    expect_texel(t, 0, 0, 0x4001 / 65535.0, 0x4001 / 65535.0, 0x4001 / 65535.0);
    texture_destroy(&t);
}

static void test_png_gray_depths(void **state)
{
    (void)state;
    /* 1, 2, 4 bits: 8 pixels in one row; 8 bits; gray-alpha 8 */
    const uint8_t g1[1] = {0xa5}; /* 1010 0101 */
    texture_t *t = decode(png_make(8, 1, 0, 1, g1, 1, NULL, 0, NULL, 0));
    const int bits1[8] = {1, 0, 1, 0, 0, 1, 0, 1};
    for (int i = 0; i < 8; i++)
        expect_texel(t, i, 0, bits1[i], bits1[i], bits1[i]);
    texture_destroy(&t);

    const uint8_t g2[2] = {0x1b, 0xe4}; /* 0 1 2 3 | 3 2 1 0 */
    t = decode(png_make(8, 1, 0, 2, g2, 2, NULL, 0, NULL, 0));
    const int lv2[8] = {0, 1, 2, 3, 3, 2, 1, 0};
    for (int i = 0; i < 8; i++)
        expect_texel(t, i, 0, lv2[i] * 85 / 255.0, lv2[i] * 85 / 255.0, lv2[i] * 85 / 255.0);
    texture_destroy(&t);

    const uint8_t g4[2] = {0x0f, 0x7a}; /* 0 15 7 10 */
    t = decode(png_make(4, 1, 0, 4, g4, 2, NULL, 0, NULL, 0));
    const int lv4[4] = {0, 15, 7, 10};
    for (int i = 0; i < 4; i++)
        expect_texel(t, i, 0, lv4[i] * 17 / 255.0, lv4[i] * 17 / 255.0, lv4[i] * 17 / 255.0);
    texture_destroy(&t);

    const uint8_t g8[3] = {0, 77, 255};
    t = decode(png_make(3, 1, 0, 8, g8, 3, NULL, 0, NULL, 0));
    expect_texel(t, 1, 0, 77 / 255.0, 77 / 255.0, 77 / 255.0);
    expect_texel(t, 2, 0, 1, 1, 1);
    texture_destroy(&t);

    const uint8_t ga8[4] = {200, 0, 100, 255};
    t = decode(png_make(2, 1, 4, 8, ga8, 4, NULL, 0, NULL, 0));
    expect_texel(t, 0, 0, 200 / 255.0, 200 / 255.0, 200 / 255.0);
    expect_texel(t, 1, 0, 100 / 255.0, 100 / 255.0, 100 / 255.0);
    texture_destroy(&t);
}

static void test_png_palette(void **state)
{
    (void)state;
    const uint8_t plte[4 * 3] = {255, 0, 0, 0, 255, 0, 0, 0, 255, 9, 99, 199};
    const uint8_t trns[2] = {0, 128}; /* transparency is dropped like alpha */
    /* 8-bit indices */
    const uint8_t i8[4] = {3, 2, 1, 0};
    texture_t *t = decode(png_make(4, 1, 3, 8, i8, 4, plte, 4, trns, 2));
    expect_texel(t, 0, 0, 9 / 255.0, 99 / 255.0, 199 / 255.0);
    expect_texel(t, 1, 0, 0, 0, 1);
    expect_texel(t, 3, 0, 1, 0, 0);
    texture_destroy(&t);
    /* 2-bit indices: 0 1 2 3 */
    const uint8_t i2[1] = {0x1b};
    t = decode(png_make(4, 1, 3, 2, i2, 1, plte, 4, NULL, 0));
    expect_texel(t, 1, 0, 0, 1, 0);
    expect_texel(t, 3, 0, 9 / 255.0, 99 / 255.0, 199 / 255.0);
    texture_destroy(&t);
    /* 1-bit, 2 rows of 3 pixels: 101 / 010 */
    const uint8_t i1[2] = {0xa0, 0x40};
    t = decode(png_make(3, 2, 3, 1, i1, 1, plte, 2, NULL, 0));
    expect_texel(t, 0, 0, 0, 1, 0);
    expect_texel(t, 1, 0, 1, 0, 0);
    expect_texel(t, 1, 1, 0, 1, 0);
    texture_destroy(&t);
    /* 4-bit */
    const uint8_t i4[1] = {0x30};
    t = decode(png_make(2, 1, 3, 4, i4, 1, plte, 4, NULL, 0));
    expect_texel(t, 0, 0, 9 / 255.0, 99 / 255.0, 199 / 255.0);
    expect_texel(t, 1, 0, 1, 0, 0);
    texture_destroy(&t);
}

static void test_png_interlaced(void **state)
{
    (void)state;
    /* 11 x 9: every pass non-empty and partial blocks at the edges */
    int w = 11, h = 9;
    uint8_t rgb[11 * 9 * 3];
    for (int i = 0; i < w * h * 3; i++)
        rgb[i] = (uint8_t)(i * 37 + 11);
    texture_t *t = decode(make_png_adam7(w, h, rgb));
    assert_int_equal(t->w, w);
    assert_int_equal(t->h, h);
    for (int i = 0; i < w * h * 3; i++)
        assert_true(t->texels[i] == (float)(rgb[i] / 255.0));
    texture_destroy(&t);
}

static void test_png_from_image_writer(void **state)
{
    (void)state;
    /* what image.c writes, texture.c reads back exactly (8 and 16 bits) */
    image_t *img = image_new(5, 4);
    for (int i = 0; i < 5 * 4 * 3; i++)
        img->rgb[i] = (float)(i * 4 / 255.0);
    for (int bits = 8; bits <= 16; bits += 8) {
        uint8_t *png;
        size_t len;
        char err[256];
        assert_int_equal(image_encode_png(img, bits, &png, &len, err, sizeof err), 0);
        texture_t *t = texture_new_png("x.png", png, len, 0, err, sizeof err);
        free(png);
        assert_non_null(t);
        for (int i = 0; i < 5 * 4 * 3; i++) {
            double maxv = bits == 16 ? 65535.0 : 255.0;
            float want = (float)(floor((double)img->rgb[i] * maxv + 0.5) / maxv);
            assert_true(t->texels[i] == want);
        }
        texture_destroy(&t);
    }
    image_destroy(&img);
}

static void test_png_corrupt(void **state)
{
    (void)state;
    const uint8_t rgb[3 * 3 * 2] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18};
    png_buf_t good = png_make(3, 2, 2, 8, rgb, 9, NULL, 0, NULL, 0);
    char err[256];
    texture_t *t = texture_new_png("ok.png", good.p, good.n, 0, err, sizeof err);
    assert_non_null(t);
    texture_destroy(&t);

    /* every truncation fails cleanly */
    for (size_t n = 0; n < good.n; n++) {
        err[0] = 0;
        assert_null(texture_new_png("cut.png", good.p, n, 0, err, sizeof err));
        assert_non_null(strstr(err, "cut.png: "));
    }
    /* not a PNG */
    assert_null(texture_new_png("a.png", (const uint8_t *)"GIF89a....", 10, 0, err, sizeof err));
    assert_string_equal(err, "a.png: not a PNG file");
    /* flipped bit in every byte after the signature: never a crash, and an
     * error whenever a critical chunk (IHDR, IDAT, IEND) is damaged */
    uint8_t *bad = malloc(good.n);
    for (size_t i = 8; i < good.n; i++) {
        memcpy(bad, good.p, good.n);
        bad[i] ^= 0x10;
        t = texture_new_png("bad.png", bad, good.n, 0, err, sizeof err);
        if (i < 8 + 25) /* IHDR: length, type, data, CRC */
            assert_null(t);
        texture_destroy(&t);
    }
    free(bad);
    /* bad colour type / depth combination in IHDR (CRC recomputed) */
    png_buf_t odd = png_make(3, 2, 2, 4, rgb, 9, NULL, 0, NULL, 0);
    assert_null(texture_new_png("odd.png", odd.p, odd.n, 0, err, sizeof err));
    assert_non_null(strstr(err, "odd.png: invalid PNG"));
    free(odd.p);
    /* palette image without PLTE */
    const uint8_t idx[2] = {0, 1};
    png_buf_t nopal = png_make(2, 1, 3, 8, idx, 2, NULL, 0, NULL, 0);
    assert_null(texture_new_png("nopal.png", nopal.p, nopal.n, 0, err, sizeof err));
    free(nopal.p);
    /* too many texels for the limit */
    assert_null(texture_new_png("big.png", good.p, good.n, 5, err, sizeof err));
    assert_non_null(strstr(err, "big.png: image 3x2 exceeds the limit of 5 texels"));
    free(good.p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_checker_parity),
        cmocka_unit_test(test_texel_centres_exact),
        cmocka_unit_test(test_nearest_is_floor),
        cmocka_unit_test(test_wrap_u0_u1_agree),
        cmocka_unit_test(test_seam_continuity),
        cmocka_unit_test(test_non_finite_uv),
        cmocka_unit_test(test_png_rgb8_rgba8),
        cmocka_unit_test(test_png_16bit),
        cmocka_unit_test(test_png_gray_depths),
        cmocka_unit_test(test_png_palette),
        cmocka_unit_test(test_png_interlaced),
        cmocka_unit_test(test_png_from_image_writer),
        cmocka_unit_test(test_png_corrupt),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
