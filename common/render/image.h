/*
 * image.h - float framebuffer and PNG output.
 *
 * This is the only file that writes PNG. Pixels are linear RGB floats,
 * written clamped to [0, 1] and quantised with round-to-nearest, 8 or 16
 * bits per channel, no gamma (as the classic tracers did). Writing is
 * atomic (fileio_write_atomic: a temporary file in the same directory,
 * fsync, rename, directory fsync), so a reader never sees a partial PNG
 * and nothing is left behind on error.
 */
#ifndef RF_IMAGE_H
#define RF_IMAGE_H

#include <stddef.h>
#include <stdint.h>

typedef struct image {
    int w, h;
    float *rgb; /* w * h * 3 floats, row-major, top row first */
} image_t;

/* Zero-filled image, NULL on OOM or bad size. */
image_t *image_new(int w, int h);
void image_destroy(image_t **img);

/* Writes img as PNG (bits 8 or 16). 0 / -1 with "PATH: reason" in err. */
int image_write_png(const image_t *img, const char *path, int bits, char *err, size_t errlen);

/* Encodes to a malloc'd PNG in memory (*out, *len). 0 / -1. */
int image_encode_png(const image_t *img, int bits, uint8_t **out, size_t *len, char *err,
                     size_t errlen);

/* The same, calling tick(ctx) after every row: a long encode (a large
 * image) lets its caller keep other duties going, such as the master's
 * heartbeats. tick must not touch img. */
int image_encode_png_tick(const image_t *img, int bits, uint8_t **out, size_t *len,
                          void (*tick)(void *ctx), void *ctx, char *err, size_t errlen);

/* Decodes a PNG (8-bit RGB/RGBA as written here, or any) into a float
 * image, for tests and comparisons. NULL with err on failure. */
image_t *image_decode_png(const uint8_t *data, size_t len, char *err, size_t errlen);

/* Heat map: maps v[i] (w*h values >= 0) linearly from 0..max to a
 * black-blue-red-yellow-white ramp. */
image_t *image_heatmap(const double *v, int w, int h);

#endif
