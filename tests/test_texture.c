/* test_texture.c - checker parity, texel centres, wrapping and seams,
 * filters, PNG decoding of every colour type (PNGs built byte by byte
 * by tests/support/png.h, with stored deflate blocks, so each layout is
 * exactly known), and the decoding of samples to linear: sRGB by
 * default, the PNG's sRGB, gAMA and iCCP chunks, and "colorspace" linear
 * data. */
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

#include "base/colour.h"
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

static texture_t *decode_cs(png_buf_t b, enum tex_colorspace cs)
{
    char err[256] = "";
    texture_t *t = texture_new_png("t.png", b.p, b.n, 0, cs, err, sizeof err);
    if (!t)
        print_error("decode failed: %s\n", err);
    assert_non_null(t);
    free(b.p);
    return t;
}

/* Samples as they are: what the layout tests below check. */
static texture_t *decode(png_buf_t b)
{
    return decode_cs(b, TEX_CS_LINEAR);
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
        texture_t *t = texture_new_png("x.png", png, len, 0, TEX_CS_LINEAR, err, sizeof err);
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
    texture_t *t = texture_new_png("ok.png", good.p, good.n, 0, TEX_CS_LINEAR, err, sizeof err);
    assert_non_null(t);
    texture_destroy(&t);

    /* every truncation fails cleanly */
    for (size_t n = 0; n < good.n; n++) {
        err[0] = 0;
        assert_null(texture_new_png("cut.png", good.p, n, 0, TEX_CS_LINEAR, err, sizeof err));
        assert_non_null(strstr(err, "cut.png: "));
    }
    /* not a PNG */
    assert_null(texture_new_png("a.png", (const uint8_t *)"GIF89a....", 10, 0, TEX_CS_LINEAR, err,
                                sizeof err));
    assert_string_equal(err, "a.png: not a PNG file");
    /* flipped bit in every byte after the signature: never a crash, and an
     * error whenever a critical chunk (IHDR, IDAT, IEND) is damaged */
    uint8_t *bad = malloc(good.n);
    for (size_t i = 8; i < good.n; i++) {
        memcpy(bad, good.p, good.n);
        bad[i] ^= 0x10;
        t = texture_new_png("bad.png", bad, good.n, 0, TEX_CS_LINEAR, err, sizeof err);
        if (i < 8 + 25) /* IHDR: length, type, data, CRC */
            assert_null(t);
        texture_destroy(&t);
    }
    free(bad);
    /* bad colour type / depth combination in IHDR (CRC recomputed) */
    png_buf_t odd = png_make(3, 2, 2, 4, rgb, 9, NULL, 0, NULL, 0);
    assert_null(texture_new_png("odd.png", odd.p, odd.n, 0, TEX_CS_LINEAR, err, sizeof err));
    assert_non_null(strstr(err, "odd.png: invalid PNG"));
    free(odd.p);
    /* palette image without PLTE */
    const uint8_t idx[2] = {0, 1};
    png_buf_t nopal = png_make(2, 1, 3, 8, idx, 2, NULL, 0, NULL, 0);
    assert_null(texture_new_png("nopal.png", nopal.p, nopal.n, 0, TEX_CS_LINEAR, err, sizeof err));
    free(nopal.p);
    /* a chunk that claims more bytes than the file holds (2 GB of text):
     * refused before libpng would allocate them */
    png_buf_t anc = {0};
    png_put32(&anc, 0x76000011u);
    png_put(&anc, "tEXtComment\0fuzz", 16);
    png_buf_t huge = png_make_anc(3, 2, 2, 8, rgb, 9, NULL, 0, NULL, 0, &anc);
    free(anc.p);
    assert_null(texture_new_png("long.png", huge.p, huge.n, 0, TEX_CS_LINEAR, err, sizeof err));
    assert_non_null(strstr(err, "long.png: invalid PNG: truncated PNG data (a chunk is longer"));
    free(huge.p);
    /* too many texels for the limit */
    assert_null(texture_new_png("big.png", good.p, good.n, 5, TEX_CS_LINEAR, err, sizeof err));
    assert_non_null(strstr(err, "big.png: image 3x2 exceeds the limit of 5 texels"));
    free(good.p);
}

/* ---- decoding to linear ------------------------------------------------ */

static void expect_near(double got, double want, double tol)
{
    if (!(fabs(got - want) <= tol)) {
        print_error("got %.9g, want %.9g (+- %g)\n", got, want, tol);
        fail();
    }
}

/* A 1x1 8-bit RGB PNG of (r, g, b) with the ancillary chunks anc. */
static png_buf_t png_1x1(uint8_t r, uint8_t g, uint8_t b, const png_buf_t *anc)
{
    const uint8_t rgb[3] = {r, g, b};
    return png_make_anc(1, 1, 2, 8, rgb, 3, NULL, 0, NULL, 0, anc);
}

static void test_srgb_mid_grey(void **state)
{
    (void)state;
    /* sRGB 128 is linear 0.2158605, at a texel centre with either filter */
    for (int cs = TEX_CS_AUTO; cs <= TEX_CS_SRGB; cs++) {
        const uint8_t grey[2 * 2 * 3] = {128, 128, 128, 128, 128, 128,
                                         128, 128, 128, 128, 128, 128};
        texture_t *t = decode_cs(png_make(2, 2, 2, 8, grey, 6, NULL, 0, NULL, 0),
                                 (enum tex_colorspace)cs);
        assert_int_equal(t->decoded, TEX_DEC_SRGB);
        for (int f = TEX_BILINEAR; f <= TEX_NEAREST; f++) {
            vec3 c = texture_eval(t, 0.25, 0.75, f);
            expect_near(c.x, 0.2158605, 1e-6);
            expect_near(c.y, 0.2158605, 1e-6);
            expect_near(c.z, 0.2158605, 1e-6);
        }
        texture_destroy(&t);
    }
    /* as data it stays 128 / 255 */
    texture_t *t = decode_cs(png_1x1(128, 128, 128, NULL), TEX_CS_LINEAR);
    assert_int_equal(t->decoded, TEX_DEC_LINEAR);
    expect_texel(t, 0, 0, 128 / 255.0, 128 / 255.0, 128 / 255.0);
    texture_destroy(&t);
}

static void test_bilinear_in_linear_light(void **state)
{
    (void)state;
    /* black and white texels: halfway between their centres is linear
     * 0.5, not the sRGB code halfway (128, linear 0.216) */
    const uint8_t bw[2 * 3] = {0, 0, 0, 255, 255, 255};
    texture_t *t = decode_cs(png_make(2, 1, 2, 8, bw, 6, NULL, 0, NULL, 0), TEX_CS_AUTO);
    vec3 c = texture_eval(t, 0.5, 0.5, TEX_BILINEAR);
    expect_near(c.x, 0.5, 1e-7);
    expect_near(c.y, 0.5, 1e-7);
    expect_near(c.z, 0.5, 1e-7);
    assert_true(fabs(c.x - colour_srgb_to_linear(128 / 255.0)) > 0.2);
    /* a quarter of the way: linear 0.25 */
    c = texture_eval(t, 0.375, 0.5, TEX_BILINEAR);
    expect_near(c.x, 0.25, 1e-7);
    texture_destroy(&t);
}

static void test_srgb_16bit(void **state)
{
    (void)state;
    const uint8_t rgb[6] = {0x80, 0x00, 0x12, 0x34, 0xff, 0xff};
    texture_t *t = decode_cs(png_make(1, 1, 2, 16, rgb, 6, NULL, 0, NULL, 0), TEX_CS_AUTO);
    expect_texel(t, 0, 0, (float)colour_srgb_to_linear(0x8000 / 65535.0),
                 (float)colour_srgb_to_linear(0x1234 / 65535.0), 1);
    texture_destroy(&t);
}

static void anc_gama(png_buf_t *anc, uint32_t g)
{
    const uint8_t d[4] = {(uint8_t)(g >> 24), (uint8_t)(g >> 16), (uint8_t)(g >> 8), (uint8_t)g};
    png_chunk(anc, "gAMA", d, 4);
}

static void anc_srgb(png_buf_t *anc)
{
    const uint8_t intent = 0;
    png_chunk(anc, "sRGB", &intent, 1);
}

static void put16(png_buf_t *b, uint16_t v)
{
    uint8_t x[2] = {(uint8_t)(v >> 8), (uint8_t)v};
    png_put(b, x, 2);
}

/* An ICC profile of colour space cs ("RGB " or "GRAY") whose tags sigs[i]
 * hold data[i] (each padded to 4 bytes), with the header fields libpng
 * checks filled in. */
static png_buf_t icc_profile(const char *cs, int ntags, const char *const *sigs, const png_buf_t *data)
{
    png_buf_t p = {0};
    uint8_t hdr[128];
    memset(hdr, 0, sizeof hdr);
    memcpy(hdr + 8, "\x02\x10\x00\x00", 4); /* version 2.1 */
    memcpy(hdr + 12, "mntr", 4);
    memcpy(hdr + 16, cs, 4);
    memcpy(hdr + 20, "XYZ ", 4);
    memcpy(hdr + 36, "acsp", 4);
    /* PCS illuminant D50 as s15Fixed16: 0.9642, 1.0, 0.8249 */
    memcpy(hdr + 68, "\x00\x00\xf6\xd6\x00\x01\x00\x00\x00\x00\xd3\x2d", 12);
    png_put(&p, hdr, sizeof hdr);
    png_put32(&p, (uint32_t)ntags);
    uint32_t off = 132 + 12 * (uint32_t)ntags;
    for (int i = 0; i < ntags; i++) {
        png_put(&p, sigs[i], 4);
        png_put32(&p, off);
        png_put32(&p, (uint32_t)data[i].n);
        off += ((uint32_t)data[i].n + 3) & ~3u;
    }
    for (int i = 0; i < ntags; i++) {
        png_put(&p, data[i].p, data[i].n);
        const uint8_t zero[3] = {0, 0, 0};
        png_put(&p, zero, (4 - data[i].n % 4) % 4);
    }
    uint32_t n = (uint32_t)p.n;
    p.p[0] = (uint8_t)(n >> 24);
    p.p[1] = (uint8_t)(n >> 16);
    p.p[2] = (uint8_t)(n >> 8);
    p.p[3] = (uint8_t)n;
    return p;
}

/* curveType with n entries (n == 1: a u8Fixed8 gamma) */
static png_buf_t icc_curv(int n, const uint16_t *v)
{
    png_buf_t c = {0};
    png_put(&c, "curv\0\0\0\0", 8);
    png_put32(&c, (uint32_t)n);
    for (int i = 0; i < n; i++)
        put16(&c, v[i]);
    return c;
}

/* parametricCurveType of function type with its s15Fixed16 params */
static png_buf_t icc_para(int type, int np, const double *params)
{
    png_buf_t c = {0};
    png_put(&c, "para\0\0\0\0", 8);
    put16(&c, (uint16_t)type);
    put16(&c, 0);
    for (int i = 0; i < np; i++)
        png_put32(&c, (uint32_t)(int32_t)lround(params[i] * 65536));
    return c;
}

static void anc_iccp(png_buf_t *anc, png_buf_t prof)
{
    png_buf_t d = {0}, z = {0};
    png_put(&d, "icc\0\0", 5); /* name, compression method 0 */
    png_zlib_stored(&z, prof.p, prof.n);
    png_put(&d, z.p, z.n);
    png_chunk(anc, "iCCP", d.p, d.n);
    free(d.p);
    free(z.p);
    free(prof.p);
}

/* An RGB profile whose three curves are c (freed here). */
static png_buf_t icc_rgb(png_buf_t c)
{
    static const char *const sigs[3] = {"rTRC", "gTRC", "bTRC"};
    const png_buf_t data[3] = {c, c, c};
    png_buf_t p = icc_profile("RGB ", 3, sigs, data);
    free(c.p);
    return p;
}

static void test_png_gama(void **state)
{
    (void)state;
    /* gAMA 1.0: linear, the samples as they are */
    png_buf_t anc = {0};
    anc_gama(&anc, 100000);
    texture_t *t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_LINEAR);
    expect_texel(t, 0, 0, 200 / 255.0, 100 / 255.0, 50 / 255.0);
    texture_destroy(&t);
    /* ... unless the scene says srgb */
    t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_SRGB);
    assert_int_equal(t->decoded, TEX_DEC_SRGB);
    expect_near(t->texels[0], colour_srgb_to_linear(200 / 255.0), 1e-7);
    texture_destroy(&t);
    free(anc.p);
    /* gAMA 0.45455: a pure power, linear = sample ^ (1 / 0.45455) */
    anc = (png_buf_t){0};
    anc_gama(&anc, 45455);
    t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_GAMMA);
    expect_near(t->texels[0], pow(200 / 255.0, 100000.0 / 45455), 1e-7);
    expect_near(t->texels[2], pow(50 / 255.0, 100000.0 / 45455), 1e-7);
    texture_destroy(&t);
    /* data ignores every chunk */
    t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_LINEAR);
    assert_int_equal(t->decoded, TEX_DEC_LINEAR);
    expect_texel(t, 0, 0, 200 / 255.0, 100 / 255.0, 50 / 255.0);
    texture_destroy(&t);
    free(anc.p);
}

static void test_png_srgb_chunk(void **state)
{
    (void)state;
    /* sRGB (libpng may add the matching gAMA itself): sRGB */
    png_buf_t anc = {0};
    anc_srgb(&anc);
    texture_t *t = decode_cs(png_1x1(10, 128, 255, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_SRGB);
    expect_texel(t, 0, 0, (float)colour_srgb_to_linear(10 / 255.0),
                 (float)colour_srgb_to_linear(128 / 255.0), 1);
    texture_destroy(&t);
    free(anc.p);
}

static void test_png_iccp(void **state)
{
    (void)state;
    /* curv with one entry 1.0 (0x0100): linear */
    const uint16_t one = 0x0100;
    png_buf_t anc = {0};
    anc_iccp(&anc, icc_rgb(icc_curv(1, &one)));
    texture_t *t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_LINEAR);
    expect_texel(t, 0, 0, 200 / 255.0, 100 / 255.0, 50 / 255.0);
    texture_destroy(&t);
    free(anc.p);

    /* curv gamma 2.2 (0x0233 = 2.19921875) */
    const uint16_t g22 = 0x0233;
    anc = (png_buf_t){0};
    anc_iccp(&anc, icc_rgb(icc_curv(1, &g22)));
    t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_ICC);
    expect_near(t->texels[1], pow(100 / 255.0, 0x0233 / 256.0), 1e-7);
    texture_destroy(&t);
    free(anc.p);

    /* a sampled curve: 0, 0x4000, 0xffff over [0, 1/2, 1], interpolated */
    const uint16_t tab[3] = {0, 0x4000, 0xffff};
    anc = (png_buf_t){0};
    anc_iccp(&anc, icc_rgb(icc_curv(3, tab)));
    t = decode_cs(png_1x1(51, 204, 255, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_ICC);
    expect_near(t->texels[0], 0.4 * 0x4000 / 65535.0, 1e-7);
    expect_near(t->texels[1], (0x4000 + 0.6 * (0xffff - 0x4000)) / 65535.0, 1e-7);
    expect_near(t->texels[2], 1, 1e-7);
    texture_destroy(&t);
    free(anc.p);

    /* the sRGB curve as ICC writes it: para type 3, g 2.4, a 1/1.055,
     * b 0.055/1.055, c 1/12.92, d 0.04045 (s15Fixed16: 1e-5 close) */
    const double srgb[5] = {2.4, 1 / 1.055, 0.055 / 1.055, 1 / 12.92, 0.04045};
    anc = (png_buf_t){0};
    anc_iccp(&anc, icc_rgb(icc_para(3, 5, srgb)));
    t = decode_cs(png_1x1(5, 128, 250, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_ICC);
    expect_near(t->texels[0], colour_srgb_to_linear(5 / 255.0), 1e-5);
    expect_near(t->texels[1], colour_srgb_to_linear(128 / 255.0), 1e-5);
    expect_near(t->texels[2], colour_srgb_to_linear(250 / 255.0), 1e-5);
    texture_destroy(&t);
    free(anc.p);

    /* one curve per channel: red linear (para type 0, g 1), green and
     * blue gamma 2 */
    const double g1 = 1, g2 = 2;
    png_buf_t lin = icc_para(0, 1, &g1), sq = icc_para(0, 1, &g2);
    static const char *const sigs[3] = {"rTRC", "gTRC", "bTRC"};
    const png_buf_t data[3] = {lin, sq, sq};
    anc = (png_buf_t){0};
    anc_iccp(&anc, icc_profile("RGB ", 3, sigs, data));
    free(lin.p);
    free(sq.p);
    t = decode_cs(png_1x1(128, 128, 64, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_ICC);
    expect_near(t->texels[0], 128 / 255.0, 1e-7);
    expect_near(t->texels[1], (128 / 255.0) * (128 / 255.0), 1e-7);
    expect_near(t->texels[2], (64 / 255.0) * (64 / 255.0), 1e-7);
    texture_destroy(&t);
    free(anc.p);

    /* a grey PNG with a grey profile (kTRC) */
    static const char *const ksig[1] = {"kTRC"};
    png_buf_t k = icc_curv(1, &g22);
    anc = (png_buf_t){0};
    anc_iccp(&anc, icc_profile("GRAY", 1, ksig, &k));
    free(k.p);
    const uint8_t g8 = 100;
    t = decode_cs(png_make_anc(1, 1, 0, 8, &g8, 1, NULL, 0, NULL, 0, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_ICC);
    expect_near(t->texels[2], pow(100 / 255.0, 0x0233 / 256.0), 1e-7);
    texture_destroy(&t);
    free(anc.p);
}

/* A 1x1 PNG with the ICC profile prof (freed here) decodes with curve
 * want. */
static void expect_iccp_decoded(png_buf_t prof, enum tex_decoded want)
{
    png_buf_t anc = {0};
    anc_iccp(&anc, prof);
    texture_t *t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, want);
    texture_destroy(&t);
    free(anc.p);
}

/* Profiles rayfarm cannot read count as absent: the next chunk (gAMA
 * here), else sRGB, decides. */
static void test_png_iccp_unreadable(void **state)
{
    (void)state;
    /* no TRC tags at all (a LUT-based profile would look like this) */
    static const char *const sigs[1] = {"A2B0"};
    png_buf_t lut = {0};
    png_put(&lut, "mft2\0\0\0\0\0\0\0\0", 12);
    png_buf_t anc = {0};
    anc_iccp(&anc, icc_profile("RGB ", 1, sigs, &lut));
    free(lut.p);
    texture_t *t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_SRGB);
    texture_destroy(&t);
    anc_gama(&anc, 100000);
    t = decode_cs(png_1x1(200, 100, 50, &anc), TEX_CS_AUTO);
    assert_int_equal(t->decoded, TEX_DEC_LINEAR);
    texture_destroy(&t);
    free(anc.p);
    /* a curve of an unknown type, and a para of an unknown function */
    png_buf_t odd = {0};
    png_put(&odd, "sf32\0\0\0\0\0\0\0\0", 12);
    expect_iccp_decoded(icc_rgb(odd), TEX_DEC_SRGB);
    const double p7[7] = {1, 1, 0, 0, 0, 0, 0};
    expect_iccp_decoded(icc_rgb(icc_para(9, 7, p7)), TEX_DEC_SRGB);
    /* a table that claims more entries than its tag holds */
    png_buf_t bad = {0};
    png_put(&bad, "curv\0\0\0\0", 8);
    png_put32(&bad, 1000);
    put16(&bad, 7);
    expect_iccp_decoded(icc_rgb(bad), TEX_DEC_SRGB);
    /* a para whose a is 0 (x >= -b/a undefined), a zero gamma */
    const double a0[3] = {2.2, 0, 0.1}, g0 = 0;
    expect_iccp_decoded(icc_rgb(icc_para(1, 3, a0)), TEX_DEC_SRGB);
    expect_iccp_decoded(icc_rgb(icc_para(0, 1, &g0)), TEX_DEC_SRGB);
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
        cmocka_unit_test(test_srgb_mid_grey),
        cmocka_unit_test(test_bilinear_in_linear_light),
        cmocka_unit_test(test_srgb_16bit),
        cmocka_unit_test(test_png_gama),
        cmocka_unit_test(test_png_srgb_chunk),
        cmocka_unit_test(test_png_iccp),
        cmocka_unit_test(test_png_iccp_unreadable),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
