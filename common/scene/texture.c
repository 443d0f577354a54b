/*
 * texture.c - checker and PNG image textures; the only PNG reader.
 * See texture.h.
 *
 * Lookup conventions (texture.h): (u, v) are scaled by (su, sv), then
 * wrapped to [0, 1) with x - floor(x); texel i of a row covers
 * [i / w, (i + 1) / w) and its centre is (i + 0.5) / w; v = 0 is the top
 * row. Bilinear filtering interpolates between texel centres and wraps
 * around at the seams, so u = 0 and u = 1 (which wrap to the same x = 0)
 * return the same colour bit for bit.
 */
#include "base/err.h"
#include "scene/texture.h"

#include <png.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TEX_DEFAULT_MAX_TEXELS ((size_t)64 << 20) /* 64M texels */

/* Coordinates this close (in texels) to a texel centre snap onto it, so a
 * centre computed as (i + 0.5) / w returns the texel exactly although
 * ((i + 0.5) / w) * w need not round back to i + 0.5. 2^-24 texel is far
 * below 8- and 16-bit quantisation and above the rounding error of
 * x * w for images up to 2^28 texels wide. */
#define TEX_SNAP 0x1p-24


texture_t *texture_new_checker(vec3 c0, vec3 c1)
{
    texture_t *t = calloc(1, sizeof *t);
    if (!t)
        return NULL;
    t->kind = TEX_CHECKER;
    t->filter = TEX_BILINEAR;
    t->su = t->sv = 1;
    t->c0 = c0;
    t->c1 = c1;
    return t;
}

void texture_destroy(texture_t **t)
{
    if (!t || !*t)
        return;
    free((*t)->texels);
    free(*t);
    *t = NULL;
}

/* ---- PNG decoding (libpng; its setjmp lives only here) ------------------ */

typedef struct png_src {
    const uint8_t *data;
    size_t len, pos;
    char msg[160]; /* libpng's error message */
} png_src_t;

static void png_src_read(png_structp png, png_bytep out, size_t n)
{
    png_src_t *src = png_get_io_ptr(png);
    if (n > src->len - src->pos) {
        snprintf(src->msg, sizeof src->msg, "truncated PNG data");
        png_longjmp(png, 1);
    }
    memcpy(out, src->data + src->pos, n);
    src->pos += n;
}

static void png_on_error(png_structp png, png_const_charp msg)
{
    png_src_t *src = png_get_error_ptr(png);
    if (src && !src->msg[0])
        snprintf(src->msg, sizeof src->msg, "%s", msg ? msg : "libpng error");
    png_longjmp(png, 1);
}

static void png_on_warning(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg; /* warnings (bad ancillary chunks, gamma) are not errors */
}

/* The decoder proper: arguments already checked, none changed after the
 * setjmp. */
static texture_t *decode_png(const char *name, const uint8_t *data, size_t len,
                             size_t max_texels, char *err, size_t errlen)
{
    png_src_t src;
    memset(&src, 0, sizeof src);
    src.data = data;
    src.len = len;

    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &src, png_on_error,
                                             png_on_warning);
    if (!png) {
        err_set(err, errlen, "%s: out of memory", name);
        return NULL;
    }
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_read_struct(&png, NULL, NULL);
        err_set(err, errlen, "%s: out of memory", name);
        return NULL;
    }
    /* Everything freed after a longjmp is volatile. */
    uint8_t *volatile pixels = NULL;
    png_bytep *volatile rows = NULL;
    texture_t *volatile tex = NULL;

    if (setjmp(png_jmpbuf(png))) {
        err_set(err, errlen, "%s: invalid PNG: %s", name, src.msg[0] ? src.msg : "decode error");
        goto fail;
    }
    png_set_read_fn(png, &src, png_src_read);
    /* Ancillary chunks (text, ICC) may not exhaust memory. */
    png_set_chunk_malloc_max(png, 8u << 20);
    png_read_info(png, info);

    png_uint_32 w = 0, h = 0;
    int depth = 0, ctype = 0, interlace = 0;
    png_get_IHDR(png, info, &w, &h, &depth, &ctype, &interlace, NULL, NULL);
    if (w == 0 || h == 0 || w > 0x7fffffffu || h > 0x7fffffffu ||
        (uint64_t)w * h > (uint64_t)max_texels) {
        err_set(err, errlen, "%s: image %ux%u exceeds the limit of %zu texels", name,
               (unsigned)w, (unsigned)h, max_texels);
        goto fail;
    }
    /* any colour type and depth -> RGB, 8 or 16 bits, alpha dropped */
    if (ctype == PNG_COLOR_TYPE_PALETTE)
        png_set_palette_to_rgb(png);
    if ((ctype == PNG_COLOR_TYPE_GRAY || ctype == PNG_COLOR_TYPE_GRAY_ALPHA) && depth < 8)
        png_set_expand_gray_1_2_4_to_8(png);
    /* palette expansion also turns tRNS into alpha: strip that too */
    if ((ctype & PNG_COLOR_MASK_ALPHA) || png_get_valid(png, info, PNG_INFO_tRNS))
        png_set_strip_alpha(png);
    if (ctype == PNG_COLOR_TYPE_GRAY || ctype == PNG_COLOR_TYPE_GRAY_ALPHA)
        png_set_gray_to_rgb(png);
    png_set_interlace_handling(png);
    png_read_update_info(png, info);

    int odepth = png_get_bit_depth(png, info);
    int ochan = png_get_channels(png, info);
    size_t rowbytes = png_get_rowbytes(png, info);
    size_t bpc = odepth == 16 ? 2 : 1;
    if (ochan != 3 || (odepth != 8 && odepth != 16) || rowbytes != (size_t)w * 3 * bpc) {
        err_set(err, errlen, "%s: unsupported PNG layout (%d channels, %d bits)", name, ochan,
               odepth);
        goto fail;
    }
    size_t ntex = (size_t)w * h;
    pixels = malloc(ntex * 3 * bpc);
    rows = malloc((size_t)h * sizeof *rows);
    tex = calloc(1, sizeof *tex);
    if (!pixels || !rows || !tex) {
        err_set(err, errlen, "%s: out of memory for %ux%u texels", name, (unsigned)w,
               (unsigned)h);
        goto fail;
    }
    tex->texels = malloc(ntex * 3 * sizeof(float));
    if (!tex->texels) {
        err_set(err, errlen, "%s: out of memory for %ux%u texels", name, (unsigned)w,
               (unsigned)h);
        goto fail;
    }
    for (png_uint_32 y = 0; y < h; y++)
        rows[y] = pixels + (size_t)y * rowbytes;
    png_read_image(png, rows);
    png_read_end(png, NULL);

    /* to floats in [0, 1]; 16-bit samples keep all 16 bits */
    float *out = tex->texels;
    if (bpc == 2) {
        for (size_t i = 0; i < ntex * 3; i++)
            out[i] = (float)((double)((pixels[2 * i] << 8) | pixels[2 * i + 1]) / 65535.0);
    } else {
        for (size_t i = 0; i < ntex * 3; i++)
            out[i] = (float)((double)pixels[i] / 255.0);
    }
    tex->kind = TEX_IMAGE;
    tex->filter = TEX_BILINEAR;
    tex->su = tex->sv = 1;
    tex->c0 = v3(0, 0, 0);
    tex->c1 = v3(1, 1, 1);
    tex->w = (int)w;
    tex->h = (int)h;

    png_destroy_read_struct(&png, &info, NULL);
    free(pixels);
    free(rows);
    return tex;

fail:
    png_destroy_read_struct(&png, &info, NULL);
    free(pixels);
    free(rows);
    if (tex) {
        texture_t *t = tex;
        texture_destroy(&t);
    }
    return NULL;
}

texture_t *texture_new_png(const char *name, const uint8_t *data, size_t len, size_t max_texels,
                           char *err, size_t errlen)
{
    if (!name)
        name = "texture";
    if (!data || len < 8 || png_sig_cmp((png_const_bytep)data, 0, 8) != 0) {
        err_set(err, errlen, "%s: not a PNG file", name);
        return NULL;
    }
    return decode_png(name, data, len, max_texels ? max_texels : TEX_DEFAULT_MAX_TEXELS, err,
                      errlen);
}

/* ---- lookup ------------------------------------------------------------- */

static vec3 texel(const texture_t *t, int i, int j)
{
    const float *p = t->texels + ((size_t)j * (size_t)t->w + (size_t)i) * 3;
    return v3(p[0], p[1], p[2]);
}

/* x in [0, 1): wrapped coordinate. Never returns 1. */
static double wrap01(double x)
{
    double f = x - floor(x);
    return f < 1.0 ? f : 0.0; /* -tiny - floor(-tiny) rounds to 1 */
}

/* Texel index containing wrapped coordinate x for n texels. */
static int nearest_index(double x, int n)
{
    int i = (int)(x * n);
    return i >= n ? n - 1 : i < 0 ? 0 : i;
}

/* Bilinear sampling position: left texel index *i0 (wrapped) and weight
 * *a of the right neighbour, for wrapped x and n texels. */
static void bilinear_pos(double x, int n, int *i0, int *i1, double *a)
{
    double f = x * n - 0.5; /* in [-0.5, n - 0.5) */
    double fi = floor(f);
    double w = f - fi;
    if (w < TEX_SNAP) {
        w = 0;
    } else if (w > 1 - TEX_SNAP) {
        w = 0;
        fi += 1;
    }
    int i = (int)fi;
    if (i < 0)
        i += n;
    if (i >= n)
        i -= n;
    *i0 = i;
    *i1 = i + 1 < n ? i + 1 : 0;
    *a = w;
}

/* fmod(f, 2) != 0 for a finite integer-valued f, without the division:
 * below 2^53 the cast is exact; every double from 2^53 up is even. */
static bool odd_integer(double f)
{
    return fabs(f) < 0x1p53 && ((long long)f & 1) != 0;
}

vec3 texture_eval(const texture_t *t, double u, double v, int filter_override)
{
    double x = u * t->su, y = v * t->sv;
    if (t->kind == TEX_CHECKER) {
        if (!isfinite(x) || !isfinite(y))
            return t->c0;
        bool odd = odd_integer(floor(x)) != odd_integer(floor(y));
        return odd ? t->c1 : t->c0;
    }
    if (!t->texels || t->w <= 0 || t->h <= 0)
        return v3(0, 0, 0);
    if (!isfinite(x) || !isfinite(y))
        return texel(t, 0, 0);
    x = wrap01(x);
    y = wrap01(y);
    int filter = filter_override >= 0 ? filter_override : (int)t->filter;
    if (filter == TEX_NEAREST)
        return texel(t, nearest_index(x, t->w), nearest_index(y, t->h));
    int i0, i1, j0, j1;
    double a, b;
    bilinear_pos(x, t->w, &i0, &i1, &a);
    bilinear_pos(y, t->h, &j0, &j1, &b);
    vec3 c00 = texel(t, i0, j0);
    if (a == 0 && b == 0)
        return c00;
    vec3 c10 = texel(t, i1, j0), c01 = texel(t, i0, j1), c11 = texel(t, i1, j1);
    vec3 top = v3_add(v3_scale(c00, 1 - a), v3_scale(c10, a));
    vec3 bot = v3_add(v3_scale(c01, 1 - a), v3_scale(c11, a));
    return v3_add(v3_scale(top, 1 - b), v3_scale(bot, b));
}
