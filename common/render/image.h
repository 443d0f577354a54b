/*
 * image.h - float framebuffer and its output: PNG and OpenEXR.
 *
 * This is the only file that writes images (the PNG encoder is image.c,
 * the OpenEXR one image_exr.c). Pixels are linear RGB floats. A PNG
 * stores them clamped to [0, 1] as 8- or 16-bit samples, with one of two
 * transfers:
 *
 * - IMAGE_SRGB: sRGB codes (base/colour.h: the IEC 61966-2-1 curve, the
 *   same bits on every machine), and the PNG's sRGB chunk with the gAMA
 *   and cHRM values that go with it, so that every viewer shows what the
 *   renderer computed.
 * - IMAGE_LINEAR: the linear value itself, rounded to nearest, and no
 *   colour chunk: the classic tracers' output (a viewer takes the samples
 *   for sRGB, so the image looks darker than the light it shows). The SPD
 *   procedure and the timing tables use it.
 *
 * An OpenEXR file (when built with libopenexr-dev: RF_HAVE_OPENEXR)
 * stores the linear values unclamped as half or float R, G, B, ZIP
 * compressed, with the scene's name and the render's counters as header
 * attributes. Writing a file is atomic (fileio_write_atomic: a temporary
 * file in the same directory, fsync, rename, directory fsync), so a reader
 * never sees a partial image and nothing is left behind on error.
 */
#ifndef RF_IMAGE_H
#define RF_IMAGE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "base/stats.h"

typedef struct image {
    int w, h;
    float *rgb; /* w * h * 3 floats, row-major, top row first */
} image_t;

/* Zero-filled image, NULL on OOM or bad size. */
image_t *image_new(int w, int h);
void image_destroy(image_t **img);

enum image_format { IMAGE_PNG = 0, IMAGE_EXR = 1 };
/* How a PNG stores linear values (see the top of this file). */
enum image_transfer { IMAGE_LINEAR = 0, IMAGE_SRGB = 1 };
/* The channel type of an OpenEXR file. */
enum image_exr_pixel { IMAGE_EXR_HALF = 0, IMAGE_EXR_FLOAT = 1 };

/* How to store an image. render/settings.h has the names of the enums
 * and the one validator of these fields (render_output_check()). */
typedef struct image_opts {
    enum image_format format;
    int bits;                       /* PNG: bits per channel, 8 or 16 */
    enum image_transfer transfer;   /* PNG: linear or sRGB samples */
    enum image_exr_pixel exr_pixel; /* EXR: half or float channels */
    const char *scene;              /* EXR: header attribute rayfarm/scene, or NULL */
    const counters_t *counters;     /* EXR: header attributes rayfarm/..., or NULL */
} image_opts_t;

/* PNG, 8 bits, linear; EXR half; no attributes. */
void image_opts_default(image_opts_t *o);

/* How a preview of an image stored as o is stored (the farm's partial
 * images while bands arrive, `--preview FILE`): a PNG as o says, and for
 * an OpenEXR frame an 8-bit sRGB PNG, for looking at. preview may be o. */
void image_opts_preview(const image_opts_t *o, image_opts_t *preview);

/* IMAGE_EXR for a path ending in ".exr" (any case), else IMAGE_PNG. */
enum image_format image_format_of_path(const char *path);

/* IMAGE_EXR for bytes that start with the OpenEXR magic number (76 2f 31
 * 01), else IMAGE_PNG: what an encoded image is, told from its data. */
enum image_format image_format_of_data(const uint8_t *data, size_t len);

/* True when this build writes OpenEXR (built with RF_HAVE_OPENEXR). */
bool image_have_exr(void);

/* Encodes img as o says into a malloc'd buffer (*out, *len), calling
 * tick(ctx) (when not NULL) after every row or block of rows: a long
 * encode lets its caller keep other duties going, such as the master's
 * heartbeats; tick must not touch img. 0 / -1 with the reason in err
 * (also for options render_output_check() refuses, and for EXR in a build
 * without OpenEXR). */
int image_encode(const image_t *img, const image_opts_t *o, void (*tick)(void *ctx), void *ctx,
                 uint8_t **out, size_t *len, char *err, size_t errlen);

/* A PNG encoded row by row, top row first, for a caller that has the rows
 * in order while the rest is still being made (the local renderer encodes
 * finished rows while the last bands render): the same bytes as
 * image_encode() of the whole image with the same options (deflate's
 * output does not depend on how its input is cut).
 *
 *   image_png_stream_t *s = image_png_stream_new(w, h, &opts, err, n);
 *   image_png_stream_rows(s, rgb, rows, err, n);   // as often as needed
 *   image_png_stream_finish(s, &png, &len, err, n); // once all h rows are in
 *   image_png_stream_destroy(&s);                  // always (NULL is fine)
 *
 * new: NULL with err for options render_output_check() refuses or that
 * are not a PNG's, or a bad size. rows: nrows rows of w * 3 floats from
 * rgb; -1 with err past the last row or after a failure. finish: the PNG
 * (malloc'd, the caller's) in *out, *len; -1 with err when rows are
 * missing or libpng failed. Not thread-safe: one thread at a time. */
typedef struct image_png_stream image_png_stream_t;
image_png_stream_t *image_png_stream_new(int w, int h, const image_opts_t *o, char *err,
                                         size_t errlen);
int image_png_stream_rows(image_png_stream_t *s, const float *rgb, int nrows, char *err,
                          size_t errlen);
int image_png_stream_finish(image_png_stream_t *s, uint8_t **out, size_t *len, char *err,
                            size_t errlen);
void image_png_stream_destroy(image_png_stream_t **s);

/* image_encode(), then an atomic write to path. 0 / -1 with "PATH:
 * reason" in err. */
int image_write(const image_t *img, const char *path, const image_opts_t *o, char *err,
                size_t errlen);

/* The OpenEXR encoder behind image_encode() (image_exr.c). */
int image_encode_exr(const image_t *img, const image_opts_t *o, void (*tick)(void *ctx),
                     void *ctx, uint8_t **out, size_t *len, char *err, size_t errlen);

/* Decodes an OpenEXR file's R, G, B channels (half, float or uint) into a
 * float image, through the same library: for tests and tools. NULL with
 * err on failure, or in a build without OpenEXR. */
image_t *image_decode_exr(const uint8_t *data, size_t len, char *err, size_t errlen);

/* The linear PNG shorthands: image_encode() / image_write() with
 * IMAGE_PNG, IMAGE_LINEAR and the given bits. */

/* Writes img as PNG (bits 8 or 16). 0 / -1 with "PATH: reason" in err. */
int image_write_png(const image_t *img, const char *path, int bits, char *err, size_t errlen);

/* Encodes to a malloc'd PNG in memory (*out, *len). 0 / -1. */
int image_encode_png(const image_t *img, int bits, uint8_t **out, size_t *len, char *err,
                     size_t errlen);

/* The same, calling tick(ctx) after every row (see image_encode). */
int image_encode_png_tick(const image_t *img, int bits, uint8_t **out, size_t *len,
                          void (*tick)(void *ctx), void *ctx, char *err, size_t errlen);

/* Decodes a PNG (8-bit RGB/RGBA as written here, or any) into a float
 * image of its samples (code / 255 or / 65535, whatever the PNG's colour
 * chunks say), for tests and comparisons. NULL with err on failure. */
image_t *image_decode_png(const uint8_t *data, size_t len, char *err, size_t errlen);

/* Heat map: maps v[i] (w*h values >= 0) linearly from 0..max to a
 * black-blue-red-yellow-white ramp. */
image_t *image_heatmap(const double *v, int w, int h);

/* The picture of a DEBUG_COST render: the heat map of channel 0 of img
 * (the tests per pixel), as `rayfarm render` and the master write it.
 * NULL on OOM. */
image_t *image_cost_view(const image_t *img);

#endif
