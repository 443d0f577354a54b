/*
 * png.h - PNG files built byte by byte, so that each test knows their
 * exact layout: chunks with their CRC-32, image data in stored (not
 * compressed) deflate blocks, and any header a decoder must refuse.
 *
 * Buffers grow as needed; free(b.p) when done. Allocation failures fail
 * the running test.
 */
#ifndef RF_TEST_PNG_H
#define RF_TEST_PNG_H

#include <stddef.h>
#include <stdint.h>

typedef struct png_buf {
    uint8_t *p;
    size_t n, cap;                 /* bytes used, bytes allocated */
} png_buf_t;

/* Appends n bytes. */
void png_put(png_buf_t *b, const void *data, size_t n);
/* Appends v big-endian, as every PNG integer is. */
void png_put32(png_buf_t *b, uint32_t v);
/* Appends one chunk: length, type (4 letters), data, CRC-32 of type and data. */
void png_chunk(png_buf_t *b, const char *type, const uint8_t *data, size_t n);
/* Appends the signature and the IHDR chunk: w x h, bit depth, colour type
 * (0 grey, 2 RGB, 3 palette, 4 grey + alpha, 6 RGBA), interlace (0 none,
 * 1 Adam7); the values are written as given, valid or not. */
void png_start(png_buf_t *b, uint32_t w, uint32_t h, int depth, int ctype, int interlace);
/* Appends raw as a zlib stream of stored deflate blocks, with its
 * Adler-32 (what IDAT and a compressed iCCP profile hold). */
void png_zlib_stored(png_buf_t *z, const uint8_t *raw, size_t n);

/* Appends the image data and the end: an IDAT chunk holding raw (the
 * scanlines, each with its filter byte) as a zlib stream of stored deflate
 * blocks, then IEND. */
void png_finish(png_buf_t *b, const uint8_t *raw, size_t n);

/* A whole non-interlaced PNG of w x h with the given colour type and
 * depth: rows are packed scanlines (without filter bytes), rowbytes each;
 * a PLTE chunk of npal entries and a tRNS chunk of ntrns bytes when they
 * are not 0. */
png_buf_t png_make(int w, int h, int ctype, int depth, const uint8_t *rows, size_t rowbytes,
                   const uint8_t *plte, int npal, const uint8_t *trns, int ntrns);

/* The same with anc (or NULL): whole ancillary chunks (png_chunk() into
 * a buffer of their own) put right after IHDR. */
png_buf_t png_make_anc(int w, int h, int ctype, int depth, const uint8_t *rows,
                       size_t rowbytes, const uint8_t *plte, int npal, const uint8_t *trns,
                       int ntrns, const png_buf_t *anc);

#endif
