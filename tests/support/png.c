/*
 * png.c - see png.h.
 */
#include "png.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <stdlib.h>
#include <string.h>

void png_put(png_buf_t *b, const void *data, size_t n)
{
    if (b->n + n > b->cap) {
        b->cap = (b->n + n) * 2 + 64;
        b->p = realloc(b->p, b->cap);
        assert_non_null(b->p);
    }
    memcpy(b->p + b->n, data, n);
    b->n += n;
}

void png_put32(png_buf_t *b, uint32_t v)
{
    uint8_t x[4] = {(uint8_t)(v >> 24), (uint8_t)(v >> 16), (uint8_t)(v >> 8), (uint8_t)v};
    png_put(b, x, 4);
}

/* CRC-32 of ISO 3309 as PNG uses it (reflected, polynomial 0xedb88320). */
static uint32_t crc32_of(const uint8_t *p, size_t n)
{
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++)
            c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return c ^ 0xffffffffu;
}

void png_chunk(png_buf_t *b, const char *type, const uint8_t *data, size_t n)
{
    png_put32(b, (uint32_t)n);
    size_t start = b->n;
    png_put(b, type, 4);
    if (n)
        png_put(b, data, n);
    png_put32(b, crc32_of(b->p + start, n + 4));
}

void png_start(png_buf_t *b, uint32_t w, uint32_t h, int depth, int ctype, int interlace)
{
    static const uint8_t sig[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    png_put(b, sig, 8);
    uint8_t ihdr[13] = {(uint8_t)(w >> 24), (uint8_t)(w >> 16), (uint8_t)(w >> 8), (uint8_t)w,
                        (uint8_t)(h >> 24), (uint8_t)(h >> 16), (uint8_t)(h >> 8), (uint8_t)h,
                        (uint8_t)depth,     (uint8_t)ctype,     0,                  0,
                        (uint8_t)interlace};
    png_chunk(b, "IHDR", ihdr, 13);
}

void png_zlib_stored(png_buf_t *z, const uint8_t *raw, size_t n)
{
    const uint8_t hdr[2] = {0x78, 0x01};
    png_put(z, hdr, 2);
    size_t off = 0;
    do {
        size_t k = n - off > 65535 ? 65535 : n - off;
        uint8_t bh[5] = {(uint8_t)(off + k == n), (uint8_t)k, (uint8_t)(k >> 8),
                         (uint8_t)~k, (uint8_t)(~k >> 8)};
        png_put(z, bh, 5);
        png_put(z, raw + off, k);
        off += k;
    } while (off < n);
    uint32_t a = 1, s = 0;
    for (size_t i = 0; i < n; i++) {
        a = (a + raw[i]) % 65521;
        s = (s + a) % 65521;
    }
    png_put32(z, (s << 16) | a);
}

void png_finish(png_buf_t *b, const uint8_t *raw, size_t n)
{
    png_buf_t z = {0};
    png_zlib_stored(&z, raw, n);
    png_chunk(b, "IDAT", z.p, z.n);
    png_chunk(b, "IEND", NULL, 0);
    free(z.p);
}

png_buf_t png_make(int w, int h, int ctype, int depth, const uint8_t *rows, size_t rowbytes,
                   const uint8_t *plte, int npal, const uint8_t *trns, int ntrns)
{
    return png_make_anc(w, h, ctype, depth, rows, rowbytes, plte, npal, trns, ntrns, NULL);
}

png_buf_t png_make_anc(int w, int h, int ctype, int depth, const uint8_t *rows,
                       size_t rowbytes, const uint8_t *plte, int npal, const uint8_t *trns,
                       int ntrns, const png_buf_t *anc)
{
    png_buf_t b = {0}, raw = {0};
    png_start(&b, (uint32_t)w, (uint32_t)h, depth, ctype, 0);
    if (anc && anc->n)
        png_put(&b, anc->p, anc->n);
    if (npal)
        png_chunk(&b, "PLTE", plte, (size_t)npal * 3);
    if (ntrns)
        png_chunk(&b, "tRNS", trns, (size_t)ntrns);
    for (int y = 0; y < h; y++) {
        const uint8_t f = 0;
        png_put(&raw, &f, 1);
        png_put(&raw, rows + (size_t)y * rowbytes, rowbytes);
    }
    png_finish(&b, raw.p, raw.n);
    free(raw.p);
    return b;
}
