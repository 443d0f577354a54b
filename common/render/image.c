/*
 * image.c - float framebuffer and PNG encoding; the only PNG writer
 * (OpenEXR: image_exr.c; files are written through fileio_write_atomic()).
 * See image.h.
 *
 * Decoding goes through texture_new_png() so that libpng's reader (and its
 * setjmp) stays in texture.c.
 */
#include "base/colour.h"
#include "base/err.h"
#include "render/image.h"

#include <math.h>
#include <png.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/array.h"
#include "base/fileio.h"
#include "render/settings.h"
#include "scene/texture.h"


/* Largest image side accepted by image_new() (PNG allows 2^31 - 1, but a
 * framebuffer that large could never be allocated). */
#define IMAGE_MAX_SIDE (1 << 20)

image_t *image_new(int w, int h)
{
    if (w < 1 || h < 1 || w > IMAGE_MAX_SIDE || h > IMAGE_MAX_SIDE)
        return NULL;
    if ((size_t)w * (size_t)h > SIZE_MAX / (3 * sizeof(float)))
        return NULL;
    image_t *img = malloc(sizeof *img);
    if (!img)
        return NULL;
    img->w = w;
    img->h = h;
    img->rgb = calloc((size_t)w * (size_t)h * 3, sizeof(float));
    if (!img->rgb) {
        free(img);
        return NULL;
    }
    return img;
}

void image_destroy(image_t **img)
{
    if (!img || !*img)
        return;
    free((*img)->rgb);
    free(*img);
    *img = NULL;
}

/* ---- quantisation ------------------------------------------------------- */

/* Clamp to [0, 1] (NaN -> 0) and round to nearest of 0..maxv: the
 * nearest code floor(x * maxv + 0.5), where the conversion's truncation is
 * the floor (the sum is >= 0.5) and 1 gives maxv + 0.5, so maxv. Written
 * without branches so that the compiler can do a row in vector registers. */
static unsigned quantise(float f, unsigned maxv)
{
    double x = f;
    x = x > 0 ? x : 0; /* also NaN */
    x = x < 1 ? x : 1;
    return (unsigned)(x * maxv + 0.5);
}

/* Row src (n samples) as 8- or 16-bit big-endian samples in out, with the
 * transfer; one loop per case, so that each is a straight loop. */
static void quantise_row(const float *src, size_t n, int bits, enum image_transfer transfer,
                         const colour_srgb8_lut_t *lut, uint8_t *out)
{
    if (bits == 16 && transfer == IMAGE_SRGB) {
        for (size_t i = 0; i < n; i++) {
            unsigned q = colour_srgb_encode16(src[i]);
            out[2 * i] = (uint8_t)(q >> 8);
            out[2 * i + 1] = (uint8_t)(q & 0xff);
        }
    } else if (bits == 16) {
        for (size_t i = 0; i < n; i++) {
            unsigned q = quantise(src[i], 65535u);
            out[2 * i] = (uint8_t)(q >> 8);
            out[2 * i + 1] = (uint8_t)(q & 0xff);
        }
    } else if (transfer == IMAGE_SRGB) {
        for (size_t i = 0; i < n; i++)
            out[i] = (uint8_t)colour_srgb8_lut_encode(lut, src[i]);
    } else {
        for (size_t i = 0; i < n; i++)
            out[i] = (uint8_t)quantise(src[i], 255u);
    }
}

/* ---- encoding to memory ------------------------------------------------- */

typedef struct png_sink {
    uint8_t *buf;
    size_t len, cap;
    int oom;
    char msg[160];
} png_sink_t;

static void sink_write(png_structp png, png_bytep data, size_t n)
{
    png_sink_t *s = png_get_io_ptr(png);
    int rc = n > SIZE_MAX - s->len ? ARRAY_TOO_MANY
                                   : ARRAY_RESERVE(s->buf, s->cap, s->len + n, 4096, ARRAY_NO_MAX);
    if (rc != 0) {
        s->oom = 1;
        png_error(png, rc == ARRAY_TOO_MANY ? "output too large" : "out of memory");
    }
    memcpy(s->buf + s->len, data, n);
    s->len += n;
}

static void sink_flush(png_structp png)
{
    (void)png;
}

static void png_on_error(png_structp png, png_const_charp msg)
{
    png_sink_t *s = png_get_error_ptr(png);
    if (s && !s->msg[0])
        snprintf(s->msg, sizeof s->msg, "%s", msg ? msg : "libpng error");
    png_longjmp(png, 1);
}

static void png_on_warning(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg;
}

/* A PNG being encoded, row by row (image.h). libpng reports errors by
 * longjmp to the jmp_buf of its write struct, so each function that calls
 * it sets that first; what changes between the setjmp and a longjmp is in
 * this struct, not in the caller's locals. */
struct image_png_stream {
    png_structp png;
    png_infop info;
    png_sink_t sink;           /* the encoded bytes, and libpng's message */
    uint8_t *row;              /* one row of samples */
    int w, h, bits;
    enum image_transfer transfer;
    int y;                     /* rows written */
    bool failed;               /* libpng failed: only destroy is left */
    colour_srgb8_lut_t lut;    /* 8-bit sRGB codes, the fast way */
};

void image_png_stream_destroy(image_png_stream_t **sp)
{
    if (!sp || !*sp)
        return;
    image_png_stream_t *s = *sp;
    if (s->png)
        png_destroy_write_struct(&s->png, &s->info);
    free(s->sink.buf);
    free(s->row);
    free(s);
    *sp = NULL;
}

/* "png: encoding failed: libpng's reason" into err, s failed. -1. */
static int stream_fail(image_png_stream_t *s, char *err, size_t errlen)
{
    s->failed = true;
    err_set(err, errlen, "png: encoding failed: %s", s->sink.msg[0] ? s->sink.msg : "libpng error");
    return -1;
}

/* The encoder of a w x h PNG of the given depth and transfer, its header
 * written. NULL with the reason in err. */
static image_png_stream_t *stream_new(int w, int h, int bits, enum image_transfer transfer,
                                      char *err, size_t errlen)
{
    image_png_stream_t *s = calloc(1, sizeof *s);
    if (!s) {
        err_set(err, errlen, "png: encoding failed: out of memory");
        return NULL;
    }
    s->w = w;
    s->h = h;
    s->bits = bits;
    s->transfer = transfer;
    s->row = malloc((size_t)w * 3 * (bits == 16 ? 2 : 1));
    s->png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &s->sink, png_on_error,
                                     png_on_warning);
    s->info = s->png ? png_create_info_struct(s->png) : NULL;
    if (!s->row || !s->info) {
        err_set(err, errlen, "png: encoding failed: out of memory");
        image_png_stream_destroy(&s);
        return NULL;
    }
    if (bits == 8 && transfer == IMAGE_SRGB)
        colour_srgb8_lut_init(&s->lut);
    if (setjmp(png_jmpbuf(s->png))) {
        stream_fail(s, err, errlen);
        image_png_stream_destroy(&s);
        return NULL;
    }
    png_set_write_fn(s->png, &s->sink, sink_write, sink_flush);
    png_set_IHDR(s->png, s->info, (png_uint_32)w, (png_uint_32)h, bits, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    /* sRGB samples say so: the sRGB chunk and the gAMA (1/2.2) and cHRM
     * (Rec. 709 primaries, D65) that PNG readers without sRGB support use */
    if (transfer == IMAGE_SRGB)
        png_set_sRGB_gAMA_and_cHRM(s->png, s->info, PNG_sRGB_INTENT_PERCEPTUAL);
    /* 8 bits: zlib level 3 on unfiltered rows; 16 bits: level 2 on rows
     * filtered by Sub (unfiltered, the noisy low bytes double the file).
     * A fifth to a quarter of the time of libpng's default (level 6, each
     * row's filter chosen among all five) for files a fifth or a quarter
     * larger on rendered images (docs/geometry.md, Numbers, the third round).
     * Every PNG rayfarm writes, local or farm, is encoded here, so files
     * made the same way stay byte for byte the same. */
    png_set_compression_level(s->png, bits == 16 ? 2 : 3);
    png_set_filter(s->png, PNG_FILTER_TYPE_BASE, bits == 16 ? PNG_FILTER_SUB : PNG_FILTER_NONE);
    png_write_info(s->png, s->info);
    return s;
}

image_png_stream_t *image_png_stream_new(int w, int h, const image_opts_t *o, char *err,
                                         size_t errlen)
{
    char why[200];
    if (w < 1 || h < 1 || w > IMAGE_MAX_SIDE || h > IMAGE_MAX_SIDE) {
        err_set(err, errlen, "png: bad size %dx%d", w, h);
        return NULL;
    }
    if (o->format != IMAGE_PNG) {
        err_set(err, errlen, "png: the options are not a PNG's");
        return NULL;
    }
    if (render_output_check(o, why, sizeof why) < 0) {
        err_set(err, errlen, "png: %s", why);
        return NULL;
    }
    return stream_new(w, h, o->bits, o->transfer, err, errlen);
}

int image_png_stream_rows(image_png_stream_t *s, const float *rgb, int nrows, char *err,
                          size_t errlen)
{
    if (s->failed || nrows < 0 || nrows > s->h - s->y) {
        err_set(err, errlen, "png: %s", s->failed ? "the encoder failed before" : "too many rows");
        return -1;
    }
    if (setjmp(png_jmpbuf(s->png)))
        return stream_fail(s, err, errlen);
    size_t n = (size_t)s->w * 3;
    for (int i = 0; i < nrows; i++) {
        quantise_row(rgb + (size_t)i * n, n, s->bits, s->transfer, &s->lut, s->row);
        png_write_row(s->png, s->row);
        s->y++;
    }
    return 0;
}

int image_png_stream_finish(image_png_stream_t *s, uint8_t **out, size_t *len, char *err,
                            size_t errlen)
{
    if (s->failed || s->y != s->h) {
        err_set(err, errlen, "png: %s", s->failed ? "the encoder failed before"
                                                   : "rows missing at the end");
        return -1;
    }
    if (setjmp(png_jmpbuf(s->png)))
        return stream_fail(s, err, errlen);
    png_write_end(s->png, NULL);
    *out = s->sink.buf;
    *len = s->sink.len;
    s->sink.buf = NULL;
    return 0;
}

/* Encodes img (a PNG as o says) into *out, *len, calling tick(ctx) (if
 * set) after every row: image_png_stream over the whole image. 0 / -1 with
 * the reason in err. */
static int encode(const image_t *img, const image_opts_t *o, void (*tick)(void *), void *ctx,
                  uint8_t **out, size_t *len, char *err, size_t errlen)
{
    image_png_stream_t *s = stream_new(img->w, img->h, o->bits, o->transfer, err, errlen);
    if (!s)
        return -1;
    int rc = 0;
    for (int y = 0; rc == 0 && y < img->h; y++) {
        rc = image_png_stream_rows(s, img->rgb + (size_t)y * (size_t)img->w * 3, 1, err, errlen);
        if (rc == 0 && tick)
            tick(ctx);
    }
    if (rc == 0)
        rc = image_png_stream_finish(s, out, len, err, errlen);
    image_png_stream_destroy(&s);
    return rc;
}

static int check_args(const image_t *img, const image_opts_t *o, char *err, size_t errlen,
                      const char *who)
{
    if (!img || !img->rgb || img->w < 1 || img->h < 1) {
        err_set(err, errlen, "%s: empty image", who);
        return -1;
    }
    char why[200];
    if (render_output_check(o, why, sizeof why) < 0) {
        err_set(err, errlen, "%s: %s", who, why);
        return -1;
    }
    return 0;
}

void image_opts_default(image_opts_t *o)
{
    memset(o, 0, sizeof *o);
    o->format = IMAGE_PNG;
    o->bits = 8;
    o->transfer = IMAGE_LINEAR;
    o->exr_pixel = IMAGE_EXR_HALF;
}

void image_opts_preview(const image_opts_t *o, image_opts_t *preview)
{
    *preview = *o;
    if (o->format == IMAGE_EXR) {
        preview->format = IMAGE_PNG;
        preview->bits = 8;
        preview->transfer = IMAGE_SRGB;
    }
}

enum image_format image_format_of_data(const uint8_t *data, size_t len)
{
    static const uint8_t magic[4] = {0x76, 0x2f, 0x31, 0x01};
    return len >= 4 && memcmp(data, magic, 4) == 0 ? IMAGE_EXR : IMAGE_PNG;
}

enum image_format image_format_of_path(const char *path)
{
    size_t n = path ? strlen(path) : 0;
    if (n >= 4 && path[n - 4] == '.' && (path[n - 3] | 0x20) == 'e' &&
        (path[n - 2] | 0x20) == 'x' && (path[n - 1] | 0x20) == 'r')
        return IMAGE_EXR;
    return IMAGE_PNG;
}

int image_encode(const image_t *img, const image_opts_t *o, void (*tick)(void *ctx), void *ctx,
                 uint8_t **out, size_t *len, char *err, size_t errlen)
{
    if (check_args(img, o, err, errlen, o->format == IMAGE_EXR ? "exr" : "png"))
        return -1;
    if (o->format == IMAGE_EXR)
        return image_encode_exr(img, o, tick, ctx, out, len, err, errlen);
    return encode(img, o, tick, ctx, out, len, err, errlen);
}

/* The options of a linear PNG of the given bits. */
static image_opts_t linear_png(int bits)
{
    image_opts_t o;
    image_opts_default(&o);
    o.bits = bits;
    return o;
}

int image_encode_png(const image_t *img, int bits, uint8_t **out, size_t *len, char *err,
                     size_t errlen)
{
    return image_encode_png_tick(img, bits, out, len, NULL, NULL, err, errlen);
}

int image_encode_png_tick(const image_t *img, int bits, uint8_t **out, size_t *len,
                          void (*tick)(void *ctx), void *ctx, char *err, size_t errlen)
{
    image_opts_t o = linear_png(bits);
    return image_encode(img, &o, tick, ctx, out, len, err, errlen);
}

int image_write(const image_t *img, const char *path, const image_opts_t *o, char *err,
                size_t errlen)
{
    if (!path || !path[0]) {
        err_set(err, errlen, "empty output path");
        return -1;
    }
    if (check_args(img, o, err, errlen, path))
        return -1;
    uint8_t *data = NULL;
    size_t len = 0;
    char why[300];
    if (image_encode(img, o, NULL, NULL, &data, &len, why, sizeof why)) {
        err_set(err, errlen, "%s: %s", path, why);
        return -1;
    }
    int rc = fileio_write_atomic(path, data, len, 0644, err, errlen);
    free(data);
    return rc;
}

int image_write_png(const image_t *img, const char *path, int bits, char *err, size_t errlen)
{
    image_opts_t o = linear_png(bits);
    return image_write(img, path, &o, err, errlen);
}

/* ---- decoding (through texture.c) --------------------------------------- */

image_t *image_decode_png(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    texture_t *t = texture_new_png("png", data, len, 0, TEX_CS_LINEAR, err, errlen);
    if (!t)
        return NULL;
    image_t *img = image_new(t->w, t->h);
    if (!img) {
        err_set(err, errlen, "png: out of memory for %dx%d pixels", t->w, t->h);
        texture_destroy(&t);
        return NULL;
    }
    memcpy(img->rgb, t->texels, (size_t)t->w * (size_t)t->h * 3 * sizeof(float));
    texture_destroy(&t);
    return img;
}

/* ---- heat map ----------------------------------------------------------- */

image_t *image_cost_view(const image_t *img)
{
    size_t n = (size_t)img->w * (size_t)img->h;
    double *v = malloc(n * sizeof *v);
    if (!v)
        return NULL;
    for (size_t i = 0; i < n; i++)
        v[i] = img->rgb[i * 3];
    image_t *heat = image_heatmap(v, img->w, img->h);
    free(v);
    return heat;
}

image_t *image_heatmap(const double *v, int w, int h)
{
    image_t *img = image_new(w, h);
    if (!img || !v)
        return img;
    size_t n = (size_t)w * (size_t)h;
    double max = 0;
    for (size_t i = 0; i < n; i++)
        if (isfinite(v[i]) && v[i] > max)
            max = v[i];
    /* black - blue - red - yellow - white at 0, 1/4, 1/2, 3/4, 1 */
    static const float ramp[5][3] = {
        {0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {1, 1, 0}, {1, 1, 1},
    };
    for (size_t i = 0; i < n; i++) {
        double x = 0;
        if (max > 0 && v[i] > 0)
            x = isfinite(v[i]) ? v[i] / max : 1.0;
        if (x > 1)
            x = 1;
        double s = x * 4;
        int k = (int)s;
        if (k > 3)
            k = 3;
        double f = s - k;
        for (int c = 0; c < 3; c++)
            img->rgb[i * 3 + (size_t)c] =
                (float)(ramp[k][c] + (ramp[k + 1][c] - ramp[k][c]) * f);
    }
    return img;
}
