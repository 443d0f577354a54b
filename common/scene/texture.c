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
 *
 * Decoding (texture.h): each channel gets a curve from the PNG's chunks,
 * and a table of the linear value of every sample code (256 or 65536 of
 * them) is computed from it once per texture.
 */
#include "base/colour.h"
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

/* ---- transfer curves ---------------------------------------------------- */

enum curve_kind { CURVE_IDENTITY, CURVE_SRGB, CURVE_POWER, CURVE_PARA, CURVE_TABLE };

/* One channel's curve from sample (in [0, 1]) to linear. */
typedef struct curve {
    enum curve_kind kind;
    /* POWER: p[0] is the exponent. PARA: g, a, b, c, d, e, f of the ICC
     * parametric curve y = (a x + b)^g + e for x >= d, else c x + f
     * (ICC function type 4; types 0 to 3 are written in its terms). */
    double p[7];
    const uint8_t *table; /* TABLE: n big-endian 16-bit samples of the curve over [0, 1] */
    uint32_t n;
} curve_t;

static double curve_eval(const curve_t *c, double x)
{
    double y;
    switch (c->kind) {
    case CURVE_IDENTITY:
        return x;
    case CURVE_SRGB:
        return colour_srgb_to_linear(x);
    case CURVE_POWER:
        y = colour_pow(x, c->p[0]);
        break;
    case CURVE_PARA:
        y = x >= c->p[4] ? colour_pow(c->p[1] * x + c->p[2], c->p[0]) + c->p[5]
                         : c->p[3] * x + c->p[6];
        break;
    case CURVE_TABLE: {
        double pos = x * (double)(c->n - 1);
        uint32_t i = pos >= (double)(c->n - 1) ? c->n - 2 : (uint32_t)pos;
        double w = pos - (double)i;
        const uint8_t *q = c->table + 2 * (size_t)i;
        double y0 = (q[0] << 8) | q[1], y1 = (q[2] << 8) | q[3];
        y = (y0 + (y1 - y0) * w) / 65535.0;
        break;
    }
    default:
        y = 0;
        break;
    }
    return y > 0 ? (y < 1 ? y : 1) : 0; /* also NaN -> 0 */
}

static uint32_t be32(const uint8_t *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

static double s15f16(const uint8_t *p)
{
    uint32_t u = be32(p);
    int64_t v = u >= 0x80000000u ? (int64_t)u - ((int64_t)1 << 32) : (int64_t)u;
    return (double)v / 65536.0;
}

/* The data and size of tag sig of an ICC profile, bounds-checked; NULL
 * when absent or out of bounds. */
static const uint8_t *icc_tag(const uint8_t *prof, uint32_t len, const char *sig, uint32_t *size)
{
    uint32_t count = be32(prof + 128);
    if (count > (len - 132) / 12)
        return NULL;
    for (uint32_t i = 0; i < count; i++) {
        const uint8_t *t = prof + 132 + 12 * (size_t)i;
        if (memcmp(t, sig, 4) != 0)
            continue;
        uint32_t off = be32(t + 4), sz = be32(t + 8);
        if (off > len || sz > len - off)
            return NULL;
        *size = sz;
        return prof + off;
    }
    return NULL;
}

/* An ICC curveType ('curv') or parametricCurveType ('para') -> *c.
 * 0, or -1 when it is neither or malformed. */
static int icc_curve(const uint8_t *d, uint32_t sz, curve_t *c)
{
    memset(c, 0, sizeof *c);
    if (!d || sz < 12)
        return -1;
    if (memcmp(d, "curv", 4) == 0) {
        uint32_t n = be32(d + 8);
        if (n > (sz - 12) / 2)
            return -1;
        if (n == 0) {
            c->kind = CURVE_IDENTITY;
        } else if (n == 1) {
            double g = ((d[12] << 8) | d[13]) / 256.0; /* u8Fixed8Number */
            if (!(g > 0))
                return -1;
            c->kind = g == 1 ? CURVE_IDENTITY : CURVE_POWER;
            c->p[0] = g;
        } else {
            c->kind = CURVE_TABLE;
            c->table = d + 12;
            c->n = n;
        }
        return 0;
    }
    if (memcmp(d, "para", 4) == 0) {
        static const int nparams[5] = {1, 3, 4, 5, 7};
        unsigned type = (unsigned)((d[8] << 8) | d[9]);
        if (type > 4 || sz < 12 + 4 * (uint32_t)nparams[type])
            return -1;
        double q[7] = {0, 1, 0, 0, 0, 0, 0};
        for (int i = 0; i < nparams[type]; i++)
            q[i] = s15f16(d + 12 + 4 * i);
        double g = q[0];
        if (!(g > 0) || (type > 0 && q[1] == 0))
            return -1;
        c->kind = CURVE_PARA;
        c->p[0] = g;
        c->p[1] = q[1];
        c->p[2] = q[2];
        switch (type) {
        case 0: /* x^g */
            c->p[1] = 1;
            c->p[2] = 0;
            break;
        case 1: /* (a x + b)^g for x >= -b/a, else 0 */
            c->p[4] = -q[2] / q[1];
            break;
        case 2: /* (a x + b)^g + c for x >= -b/a, else c */
            c->p[4] = -q[2] / q[1];
            c->p[5] = c->p[6] = q[3];
            break;
        case 3: /* (a x + b)^g for x >= d, else c x */
            c->p[3] = q[3];
            c->p[4] = q[4];
            break;
        default: /* (a x + b)^g + e for x >= d, else c x + f */
            c->p[3] = q[3];
            c->p[4] = q[4];
            c->p[5] = q[5];
            c->p[6] = q[6];
            break;
        }
        return 0;
    }
    return -1;
}

/* The per-channel curves of an ICC profile: rTRC, gTRC, bTRC of an RGB
 * profile, kTRC of a grey one. 0, or -1 when the profile has none rayfarm
 * can read (for instance a LUT-based one): then it counts as absent. */
static int icc_curves(const uint8_t *prof, uint32_t len, curve_t cv[3])
{
    if (!prof || len < 132 || be32(prof) > len || memcmp(prof + 36, "acsp", 4) != 0)
        return -1;
    uint32_t sz = 0;
    if (memcmp(prof + 16, "GRAY", 4) == 0) {
        const uint8_t *k = icc_tag(prof, len, "kTRC", &sz);
        if (icc_curve(k, sz, &cv[0]))
            return -1;
        cv[1] = cv[2] = cv[0];
        return 0;
    }
    if (memcmp(prof + 16, "RGB ", 4) != 0)
        return -1;
    static const char *const tags[3] = {"rTRC", "gTRC", "bTRC"};
    for (int i = 0; i < 3; i++) {
        const uint8_t *d = icc_tag(prof, len, tags[i], &sz);
        if (icc_curve(d, sz, &cv[i]))
            return -1;
    }
    return 0;
}

/* The curves for a PNG's samples (read_info done), as cs and the chunks
 * say; the curves may point into libpng's copy of the profile. */
static enum tex_decoded choose_curves(png_structp png, png_infop info, enum tex_colorspace cs,
                                      curve_t cv[3])
{
    memset(cv, 0, 3 * sizeof *cv);
    enum tex_decoded dec = TEX_DEC_SRGB;
    curve_t c;
    memset(&c, 0, sizeof c);
    c.kind = CURVE_SRGB;
    if (cs == TEX_CS_LINEAR) {
        c.kind = CURVE_IDENTITY;
        dec = TEX_DEC_LINEAR;
    } else if (cs == TEX_CS_AUTO) {
        png_charp name = NULL;
        int comp = 0;
        png_bytep prof = NULL;
        png_uint_32 plen = 0;
        png_fixed_point gamma = 0;
        if (png_get_valid(png, info, PNG_INFO_iCCP) &&
            png_get_iCCP(png, info, &name, &comp, &prof, &plen) && icc_curves(prof, plen, cv) == 0) {
            bool identity = true;
            for (int i = 0; i < 3; i++)
                identity = identity && cv[i].kind == CURVE_IDENTITY;
            return identity ? TEX_DEC_LINEAR : TEX_DEC_ICC;
        }
        if (png_get_valid(png, info, PNG_INFO_sRGB)) {
            /* the default: c is sRGB */
        } else if (png_get_valid(png, info, PNG_INFO_gAMA) &&
                   png_get_gAMA_fixed(png, info, &gamma) && gamma > 0) {
            /* file gamma g: sample = linear^g, so linear = sample^(1/g) */
            if (gamma == PNG_FP_1) {
                c.kind = CURVE_IDENTITY;
                dec = TEX_DEC_LINEAR;
            } else {
                c.kind = CURVE_POWER;
                c.p[0] = (double)PNG_FP_1 / (double)gamma;
                dec = TEX_DEC_GAMMA;
            }
        }
    }
    cv[0] = cv[1] = cv[2] = c;
    return dec;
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
                             size_t max_texels, enum tex_colorspace cs, char *err, size_t errlen)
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
    float *volatile lut = NULL;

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

    /* to linear floats in [0, 1] through a table per channel (16-bit
     * samples keep all 16 bits); a channel whose curve is channel 0's
     * shares its table */
    curve_t cv[3];
    tex->decoded = choose_curves(png, info, cs, cv);
    size_t ncodes = bpc == 2 ? 65536 : 256;
    lut = malloc(3 * ncodes * sizeof(float));
    if (!lut) {
        err_set(err, errlen, "%s: out of memory", name);
        goto fail;
    }
    const float *chan[3];
    for (int c = 0; c < 3; c++) {
        float *t = lut + (size_t)c * ncodes;
        chan[c] = t;
        if (c > 0 && memcmp(&cv[c], &cv[0], sizeof cv[0]) == 0) {
            chan[c] = chan[0];
            continue;
        }
        for (size_t k = 0; k < ncodes; k++)
            t[k] = (float)curve_eval(&cv[c], (double)k / (double)(ncodes - 1));
    }
    float *out = tex->texels;
    if (bpc == 2) {
        for (size_t i = 0; i < ntex * 3; i++)
            out[i] = chan[i % 3][(pixels[2 * i] << 8) | pixels[2 * i + 1]];
    } else {
        for (size_t i = 0; i < ntex * 3; i++)
            out[i] = chan[i % 3][pixels[i]];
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
    free(lut);
    return tex;

fail:
    png_destroy_read_struct(&png, &info, NULL);
    free(pixels);
    free(rows);
    free(lut);
    if (tex) {
        texture_t *t = tex;
        texture_destroy(&t);
    }
    return NULL;
}

/* False when a chunk claims more bytes than the data holds. libpng
 * allocates a chunk's buffer from its declared length before it reads the
 * chunk, so a 100-byte file that declares a 2 GB text chunk would cost
 * 2 GB of memory before the read fails; such a file is cut short or
 * corrupt either way. */
static bool chunk_lengths_fit(const uint8_t *data, size_t len)
{
    size_t off = 8; /* after the signature */
    while (len - off >= 8) {
        uint32_t n = be32(data + off);
        if (n > len - off - 8 || len - off - 8 - n < 4) /* data and CRC */
            return false;
        if (memcmp(data + off + 4, "IEND", 4) == 0)
            return true;
        off += 12 + (size_t)n;
    }
    return true; /* ends between chunks: libpng reports what is missing */
}

texture_t *texture_new_png(const char *name, const uint8_t *data, size_t len, size_t max_texels,
                           enum tex_colorspace cs, char *err, size_t errlen)
{
    if (!name)
        name = "texture";
    if (!data || len < 8 || png_sig_cmp((png_const_bytep)data, 0, 8) != 0) {
        err_set(err, errlen, "%s: not a PNG file", name);
        return NULL;
    }
    if (!chunk_lengths_fit(data, len)) {
        err_set(err, errlen, "%s: invalid PNG: truncated PNG data (a chunk is longer than the file)",
                name);
        return NULL;
    }
    return decode_png(name, data, len, max_texels ? max_texels : TEX_DEFAULT_MAX_TEXELS, cs, err,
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
