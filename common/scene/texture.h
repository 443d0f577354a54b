/*
 * texture.h - procedural checker and PNG image textures.
 *
 * This is the only file that reads PNG (libpng and its setjmp live in
 * texture.c). Texture coordinates (u, v) wrap (repeat) in both directions;
 * v = 0 is the top row of the image. Texel i covers [i/w, (i+1)/w) and its
 * centre (i + 0.5)/w returns the texel exactly, with either filter.
 *
 * Texels are linear. A PNG's samples are decoded when it is loaded, before
 * any filtering, so bilinear interpolation happens in linear light: by
 * default through the curve the PNG's own chunks name (iCCP: the
 * profile's TRC curves; else sRGB; else gAMA: a pure power), and through
 * sRGB when it names none (what every viewer assumes). A texture that
 * holds data rather than colours is loaded TEX_CS_LINEAR: its samples as
 * they are. Every curve is computed with base/colour.h, the same bits on
 * every machine.
 */
#ifndef RF_TEXTURE_H
#define RF_TEXTURE_H

#include <stddef.h>
#include <stdint.h>

#include "base/vec3.h"

enum tex_kind { TEX_CHECKER = 1, TEX_IMAGE = 2 };
enum tex_filter { TEX_BILINEAR = 0, TEX_NEAREST = 1 };
/* How a PNG's samples become linear texels (the scene's "colorspace"). */
enum tex_colorspace {
    TEX_CS_AUTO = 0,   /* the PNG's colour chunks, else sRGB */
    TEX_CS_SRGB = 1,   /* sRGB, whatever the chunks say */
    TEX_CS_LINEAR = 2, /* data: sample / 255 (or / 65535), no curve */
};
/* The curve a PNG texture was decoded with. */
enum tex_decoded {
    TEX_DEC_LINEAR = 0, /* none (TEX_CS_LINEAR, gAMA 1.0, an identity profile curve) */
    TEX_DEC_SRGB = 1,   /* the sRGB curve */
    TEX_DEC_GAMMA = 2,  /* gAMA: sample ^ (1 / gamma) */
    TEX_DEC_ICC = 3,    /* the iCCP profile's TRC curves */
};

typedef struct texture {
    enum tex_kind kind;
    enum tex_filter filter;
    double su, sv;       /* scale: u' = u * su, v' = v * sv (tiling) */
    vec3 c0, c1;         /* checker colours */
    int w, h;            /* image size */
    float *texels;       /* image: w * h * 3 linear floats in [0, 1], row-major */
    enum tex_decoded decoded; /* image: the curve its samples went through */
} texture_t;

/* Checker of n x n squares per unit of (u, v), colours c0 and c1. */
texture_t *texture_new_checker(vec3 c0, vec3 c1);

/* Decodes an 8- or 16-bit PNG (any colour type; alpha dropped) from
 * memory into linear texels as cs says. name is used in error messages.
 * max_texels limits w * h (0 = 64M). NULL with "NAME: reason" in err on
 * failure. */
texture_t *texture_new_png(const char *name, const uint8_t *data, size_t len, size_t max_texels,
                           enum tex_colorspace cs, char *err, size_t errlen);

void texture_destroy(texture_t **t);

/* Colour at (u, v) with the texture's own filter, or with override when it
 * is >= 0 (a render setting). Never NaN for finite u, v; non-finite u or v
 * returns texel (0, 0). */
vec3 texture_eval(const texture_t *t, double u, double v, int filter_override);

#endif
