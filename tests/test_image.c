/* test_image.c - framebuffer, PNG encode/decode round trips, sRGB PNGs
 * and their chunks, OpenEXR frames read back through the OpenEXR library
 * (skipped in a build without it), atomic write, heat map. */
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

#ifdef RF_HAVE_OPENEXR
#include <OpenEXR/openexr.h>
#endif

#include "base/colour.h"
#include "load/assets.h"
#include "render/image.h"
#include "scene/texture.h"

#include "support/files.h"
#include "support/skip.h"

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

/* A PNG fed to image_png_stream in pieces of any size is the bytes of
 * image_encode() of the whole image, for every depth and transfer; rows
 * past the end, a finish with rows missing and options that are not a
 * PNG's are refused. */
static void test_png_stream(void **state)
{
    (void)state;
    enum { SW = 37, SH = 29 };
    image_t *img = image_new(SW, SH);
    uint64_t r = 12345;
    for (size_t i = 0; i < (size_t)SW * SH * 3; i++) {
        r = r * 6364136223846793005u + 1442695040888963407u;
        img->rgb[i] = (float)((double)(r >> 11) * 0x1p-53 * 1.2 - 0.1); /* some out of [0, 1] */
    }
    char err[256];
    for (int v = 0; v < 4; v++) {
        image_opts_t o;
        image_opts_default(&o);
        o.bits = v & 1 ? 16 : 8;
        o.transfer = v & 2 ? IMAGE_SRGB : IMAGE_LINEAR;
        uint8_t *whole = NULL;
        size_t whole_len = 0;
        assert_int_equal(image_encode(img, &o, NULL, NULL, &whole, &whole_len, err, sizeof err), 0);
        const int pieces[] = {1, 2, 7, SH};
        for (size_t k = 0; k < sizeof pieces / sizeof pieces[0]; k++) {
            image_png_stream_t *ps = image_png_stream_new(SW, SH, &o, err, sizeof err);
            assert_non_null(ps);
            for (int y = 0; y < SH; y += pieces[k]) {
                int n = y + pieces[k] <= SH ? pieces[k] : SH - y;
                assert_int_equal(image_png_stream_rows(ps, img->rgb + (size_t)y * SW * 3, n, err,
                                                       sizeof err), 0);
            }
            uint8_t *png = NULL;
            size_t len = 0;
            assert_int_equal(image_png_stream_finish(ps, &png, &len, err, sizeof err), 0);
            assert_int_equal(len, whole_len);
            assert_memory_equal(png, whole, len);
            free(png);
            image_png_stream_destroy(&ps);
            assert_null(ps);
        }
        free(whole);
    }

    image_opts_t o;
    image_opts_default(&o);
    image_png_stream_t *ps = image_png_stream_new(SW, SH, &o, err, sizeof err);
    assert_non_null(ps);
    assert_int_equal(image_png_stream_rows(ps, img->rgb, SH - 1, err, sizeof err), 0);
    uint8_t *png = NULL;
    size_t len = 0;
    assert_int_equal(image_png_stream_finish(ps, &png, &len, err, sizeof err), -1);
    assert_non_null(strstr(err, "rows missing"));
    assert_int_equal(image_png_stream_rows(ps, img->rgb, 2, err, sizeof err), -1);
    assert_non_null(strstr(err, "too many rows"));
    image_png_stream_destroy(&ps);
    image_png_stream_destroy(&ps); /* NULL is fine */
    o.format = IMAGE_EXR;
    assert_null(image_png_stream_new(SW, SH, &o, err, sizeof err));
    image_opts_default(&o);
    o.bits = 12;
    assert_null(image_png_stream_new(SW, SH, &o, err, sizeof err));
    image_opts_default(&o);
    assert_null(image_png_stream_new(0, SH, &o, err, sizeof err));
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
    assert_int_equal(count_entries(dir), 1); /* no temporary left behind */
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
    assert_int_equal(count_entries(dir), 1);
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
    assert_int_equal(count_entries(dir), 1);
    rmdir(sub);

    /* a missing directory: error naming the path, no output */
    snprintf(path, sizeof path, "%s/missing/out.png", dir);
    err[0] = 0;
    assert_int_equal(image_write_png(img, path, 8, err, sizeof err), -1);
    assert_non_null(strstr(err, path));
    assert_int_equal(count_entries(dir), 0);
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

/* ---- sRGB PNGs ----------------------------------------------------------- */

/* Offset of the first chunk of type in a PNG, or 0 when there is none. */
static size_t find_chunk(const uint8_t *png, size_t len, const char *type)
{
    size_t off = 8;
    while (off + 8 <= len) {
        uint32_t n = ((uint32_t)png[off] << 24) | ((uint32_t)png[off + 1] << 16) |
                     ((uint32_t)png[off + 2] << 8) | png[off + 3];
        if (memcmp(png + off + 4, type, 4) == 0)
            return off;
        off += 12 + (size_t)n;
    }
    return 0;
}

/* A w x 1 image of every 8-bit code's linear value and of linear values
 * in between. */
static image_t *srgb_ramp(int w)
{
    image_t *img = image_new(w, 1);
    assert_non_null(img);
    for (int x = 0; x < w; x++)
        for (int c = 0; c < 3; c++)
            img->rgb[x * 3 + c] = (float)((x + c / 3.0) / (w - 1));
    return img;
}

static void test_srgb_png(void **state)
{
    (void)state;
    image_t *img = srgb_ramp(1000);
    for (int bits = 8; bits <= 16; bits += 8) {
        image_opts_t o;
        image_opts_default(&o);
        o.bits = bits;
        o.transfer = IMAGE_SRGB;
        uint8_t *png = NULL;
        size_t len = 0;
        char err[256];
        assert_int_equal(image_encode(img, &o, NULL, NULL, &png, &len, err, sizeof err), 0);
        /* the sRGB chunk, and gAMA and cHRM for readers without sRGB */
        size_t at = find_chunk(png, len, "sRGB");
        assert_true(at > 0);
        assert_int_equal(png[at + 3], 1); /* one byte: the rendering intent */
        assert_int_equal(png[at + 8], 0); /* perceptual */
        at = find_chunk(png, len, "gAMA");
        assert_true(at > 0);
        const uint8_t g45455[4] = {0, 0, 0xb1, 0x8f}; /* 1 / 2.2 as 100000 * gamma */
        assert_memory_equal(png + at + 8, g45455, 4);
        assert_true(find_chunk(png, len, "cHRM") > 0);
        /* the samples are the sRGB codes */
        image_t *back = image_decode_png(png, len, err, sizeof err);
        assert_non_null(back);
        double maxv = bits == 16 ? 65535.0 : 255.0;
        for (int i = 0; i < 1000 * 3; i++) {
            unsigned want = bits == 16 ? colour_srgb_encode16(img->rgb[i])
                                       : colour_srgb_encode8(img->rgb[i]);
            assert_true(back->rgb[i] == (float)(want / maxv));
        }
        image_destroy(&back);
        /* and a texture reader sees sRGB from the chunk */
        texture_t *t = texture_new_png("srgb.png", png, len, 0, TEX_CS_AUTO, err, sizeof err);
        assert_non_null(t);
        assert_int_equal(t->decoded, TEX_DEC_SRGB);
        texture_destroy(&t);
        free(png);
    }
    image_destroy(&img);
}

/* image_encode(img, o) makes exactly the len bytes of data. */
static void assert_encodes_to(const image_t *img, const image_opts_t *o, const uint8_t *data,
                              size_t len)
{
    uint8_t *again = NULL;
    size_t alen = 0;
    char err[256];
    assert_int_equal(image_encode(img, o, NULL, NULL, &again, &alen, err, sizeof err), 0);
    assert_int_equal(alen, len);
    assert_memory_equal(again, data, len);
    free(again);
}

/* A linear PNG has no colour chunk at all: the bytes of the classic
 * output are what they always were. */
static void test_linear_png_has_no_colour_chunk(void **state)
{
    (void)state;
    image_t *img = srgb_ramp(64);
    uint8_t *png = NULL;
    size_t len = 0;
    char err[256];
    assert_int_equal(image_encode_png(img, 8, &png, &len, err, sizeof err), 0);
    assert_int_equal(find_chunk(png, len, "sRGB"), 0);
    assert_int_equal(find_chunk(png, len, "gAMA"), 0);
    assert_int_equal(find_chunk(png, len, "cHRM"), 0);
    assert_int_equal(find_chunk(png, len, "iCCP"), 0);
    /* image_encode with the defaults makes the same bytes */
    image_opts_t o;
    image_opts_default(&o);
    assert_encodes_to(img, &o, png, len);
    free(png);
    image_destroy(&img);
}

static void test_format_of_path(void **state)
{
    (void)state;
    assert_int_equal(image_format_of_path("a.exr"), IMAGE_EXR);
    assert_int_equal(image_format_of_path("dir/F0001.EXR"), IMAGE_EXR);
    assert_int_equal(image_format_of_path("a.png"), IMAGE_PNG);
    assert_int_equal(image_format_of_path("exr"), IMAGE_PNG);
    assert_int_equal(image_format_of_path(".exrx"), IMAGE_PNG);
    assert_int_equal(image_format_of_path(NULL), IMAGE_PNG);
    /* from the data: the OpenEXR magic number, else a PNG */
    static const uint8_t exr[] = {0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0};
    static const uint8_t png[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    assert_int_equal(image_format_of_data(exr, sizeof exr), IMAGE_EXR);
    assert_int_equal(image_format_of_data(exr, 3), IMAGE_PNG);
    assert_int_equal(image_format_of_data(png, sizeof png), IMAGE_PNG);
    /* image_encode() refuses what render_output_check() refuses */
    image_t *img = image_new(2, 2);
    assert_non_null(img);
    image_opts_t o;
    image_opts_default(&o);
    o.format = IMAGE_EXR;
    o.transfer = IMAGE_SRGB;
    uint8_t *data = NULL;
    size_t len = 0;
    char err[256] = "";
    assert_int_equal(image_encode(img, &o, NULL, NULL, &data, &len, err, sizeof err), -1);
    assert_string_equal(err, "exr: transfer srgb: an OpenEXR frame holds linear values");
    assert_null(data);
    image_destroy(&img);
}

/* ---- OpenEXR ------------------------------------------------------------ */

/* Skips the calling test, saying why, in a build without OpenEXR. */
static void skip_without_exr(void)
{
    if (!image_have_exr())
        skip_test("built without OpenEXR (install libopenexr-dev and rebuild)");
}

/* IEEE binary16 rounding of x (round to nearest even), in double, for
 * comparison with what the writer stored. */
static double ref_half(double x)
{
    if (x != x)
        return 0;
    double a = fabs(x);
    double q;
    if (a < 0x1p-14) {
        q = ldexp(nearbyint(ldexp(a, 24)), -24);
    } else {
        int e;
        frexp(a, &e); /* a = m 2^e, m in [1/2, 1): 11 significant bits */
        q = ldexp(nearbyint(ldexp(a, 11 - e)), e - 11);
        if (q > 65504)
            q = INFINITY;
    }
    return x < 0 ? -q : q;
}

static const float exr_values[] = {
    0.0f, 0.5f, 1.0f, 2.5f, 1e-5f, 3e-8f, 0x1p-25f, 0x1.8p-24f, 0.1f, 0.7f, 1000.3f, 65504.0f,
    65519.0f, 65520.0f, 1e6f, INFINITY, -0.25f, 0x1.ffcp-15f, 0x1.ffep-15f,
};
#define N_EXR_VALUES ((int)(sizeof exr_values / sizeof exr_values[0]))

static image_t *exr_test_image(void)
{
    image_t *img = image_new(N_EXR_VALUES, 37); /* 37 rows: 2 full ZIP chunks and a part */
    assert_non_null(img);
    for (int y = 0; y < img->h; y++)
        for (int x = 0; x < img->w; x++)
            for (int c = 0; c < 3; c++)
                img->rgb[((size_t)y * img->w + x) * 3 + c] =
                    exr_values[(x + y + c) % N_EXR_VALUES];
    img->rgb[5] = NAN; /* stored as 0 */
    return img;
}

static void test_exr_round_trip(void **state)
{
    (void)state;
    image_t *img = exr_test_image();
    image_opts_t o;
    image_opts_default(&o);
    o.format = IMAGE_EXR;
    char err[256] = "";
    uint8_t *data = NULL;
    size_t len = 0;
    if (!image_have_exr()) {
        assert_int_equal(image_encode(img, &o, NULL, NULL, &data, &len, err, sizeof err), -1);
        assert_non_null(strstr(err, "libopenexr-dev"));
        image_destroy(&img);
        skip_without_exr();
    }
    for (int pt = IMAGE_EXR_HALF; pt <= IMAGE_EXR_FLOAT; pt++) {
        o.exr_pixel = (enum image_exr_pixel)pt;
        assert_int_equal(image_encode(img, &o, NULL, NULL, &data, &len, err, sizeof err), 0);
        image_t *back = image_decode_exr(data, len, err, sizeof err);
        if (!back)
            fail_msg("decode: %s", err);
        assert_int_equal(back->w, img->w);
        assert_int_equal(back->h, img->h);
        for (size_t i = 0; i < (size_t)img->w * img->h * 3; i++) {
            double v = img->rgb[i] == img->rgb[i] ? img->rgb[i] : 0;
            double want = pt == IMAGE_EXR_FLOAT ? v : ref_half(v);
            if (!((double)back->rgb[i] == want))
                fail_msg("sample %zu: %a stored as %a, want %a", i, v, (double)back->rgb[i], want);
        }
        image_destroy(&back);
        /* the same image gives the same bytes */
        assert_encodes_to(img, &o, data, len);
        free(data);
    }
    image_destroy(&img);
}

#ifdef RF_HAVE_OPENEXR
static void count_tick(void *ctx)
{
    (*(int *)ctx)++;
}

/* The header, read with the library itself: channels, compression,
 * chromaticities, scene name and counters. */
static void test_exr_header(void **state)
{
    (void)state;
    char dir[] = "/tmp/rf-exr-XXXXXX";
    assert_non_null(mkdtemp(dir));
    char path[128], err[256];
    snprintf(path, sizeof path, "%s/frame.exr", dir);
    image_t *img = exr_test_image();
    counters_t c;
    memset(&c, 0, sizeof c);
    c.primary = 12345;
    c.shadow = 5000000000ull; /* above 2^32: a double holds it exactly */
    c.reflected = 7;
    c.texture_lookups = 99;
    image_opts_t o;
    image_opts_default(&o);
    o.format = IMAGE_EXR;
    o.exr_pixel = IMAGE_EXR_FLOAT;
    o.scene = "seed.json";
    o.counters = &c;
    int ticks = 0;
    uint8_t *data = NULL;
    size_t len = 0;
    assert_int_equal(image_encode(img, &o, count_tick, &ticks, &data, &len, err, sizeof err), 0);
    assert_int_equal(ticks, 3); /* one per chunk of 16 rows */
    free(data);
    assert_int_equal(image_write(img, path, &o, err, sizeof err), 0);
    assert_int_equal(count_entries(dir), 1);

    exr_context_t ex = NULL;
    assert_int_equal(exr_start_read(&ex, path, NULL), EXR_ERR_SUCCESS);
    const exr_attr_chlist_t *ch = NULL;
    assert_int_equal(exr_get_channels(ex, 0, &ch), EXR_ERR_SUCCESS);
    assert_int_equal(ch->num_channels, 3);
    assert_string_equal(ch->entries[0].name.str, "B");
    assert_string_equal(ch->entries[2].name.str, "R");
    assert_int_equal(ch->entries[1].pixel_type, EXR_PIXEL_FLOAT);
    exr_compression_t comp;
    assert_int_equal(exr_get_compression(ex, 0, &comp), EXR_ERR_SUCCESS);
    assert_int_equal(comp, EXR_COMPRESSION_ZIP);
    exr_attr_chromaticities_t chroma;
    assert_int_equal(exr_attr_get_chromaticities(ex, 0, "chromaticities", &chroma),
                     EXR_ERR_SUCCESS);
    assert_true(chroma.red_x == 0.64f && chroma.white_y == 0.3290f);
    const char *scene = NULL;
    int32_t slen = 0;
    assert_int_equal(exr_attr_get_string(ex, 0, "rayfarm/scene", &slen, &scene), EXR_ERR_SUCCESS);
    assert_int_equal(slen, 9);
    assert_memory_equal(scene, "seed.json", 9);
    double v = 0;
    assert_int_equal(exr_attr_get_double(ex, 0, "rayfarm/primary", &v), EXR_ERR_SUCCESS);
    assert_true(v == 12345);
    assert_int_equal(exr_attr_get_double(ex, 0, "rayfarm/shadow", &v), EXR_ERR_SUCCESS);
    assert_true(v == 5000000000.0);
    assert_int_equal(exr_attr_get_double(ex, 0, "rayfarm/texture_lookups", &v), EXR_ERR_SUCCESS);
    assert_true(v == 99);
    assert_int_equal(exr_attr_get_double(ex, 0, "rayfarm/rays", &v), EXR_ERR_SUCCESS);
    assert_true(v == 12345 + 5000000000.0 + 7);
    exr_finish(&ex);
    unlink(path);
    rmdir(dir);
    image_destroy(&img);
}
#else
static void test_exr_header(void **state)
{
    (void)state;
    skip_without_exr();
}
#endif

static void test_exr_garbage(void **state)
{
    (void)state;
    char err[256] = "";
    const uint8_t junk[] = "definitely not an exr file";
    assert_null(image_decode_exr(junk, sizeof junk, err, sizeof err));
    assert_true(err[0] != 0);
    skip_without_exr();
    image_t *img = exr_test_image();
    image_opts_t o;
    image_opts_default(&o);
    o.format = IMAGE_EXR;
    uint8_t *data = NULL;
    size_t len = 0;
    assert_int_equal(image_encode(img, &o, NULL, NULL, &data, &len, err, sizeof err), 0);
    /* cut anywhere: refused with a message, never a crash */
    for (size_t n = 0; n < len; n += len / 23 + 1) {
        err[0] = 0;
        image_t *back = image_decode_exr(data, n, err, sizeof err);
        if (back) {
            image_destroy(&back);
            continue; /* the cut fell after everything the reader needs */
        }
        assert_true(err[0] != 0);
    }
    free(data);
    image_destroy(&img);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_new_destroy),
        cmocka_unit_test(test_round_trip_8bit_exact),
        cmocka_unit_test(test_quantise_8bit),
        cmocka_unit_test(test_round_trip_16bit),
        cmocka_unit_test(test_png_stream),
        cmocka_unit_test(test_bad_bits),
        cmocka_unit_test(test_write_atomic),
        cmocka_unit_test(test_decode_garbage),
        cmocka_unit_test(test_heatmap),
        cmocka_unit_test(test_srgb_png),
        cmocka_unit_test(test_linear_png_has_no_colour_chunk),
        cmocka_unit_test(test_format_of_path),
        cmocka_unit_test(test_exr_round_trip),
        cmocka_unit_test(test_exr_header),
        cmocka_unit_test(test_exr_garbage),
    };
    return tests_status(cmocka_run_group_tests(tests, NULL, NULL), TESTS_COUNT(tests));
}
