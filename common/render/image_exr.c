/*
 * image_exr.c - OpenEXR output (and reading back, for tests and tools)
 * through the OpenEXR C library, OpenEXRCore (Debian: libopenexr-dev); the
 * only file that uses it. See image.h.
 *
 * A frame is one scanline part with three channels R, G, B of linear
 * values, unclamped, half or float, ZIP compressed (16 rows a chunk, zlib
 * level 6 given explicitly so that it does not follow the library's
 * default), and the header attributes
 *   chromaticities     Rec. 709 / sRGB primaries, D65 white
 *   rayfarm/scene      the scene's file name (string)
 *   rayfarm/rays       all rays traced (double)
 *   rayfarm/NAME       every counter of base/stats.h by name (double)
 * Times are not in the header: they differ from run to run, and the
 * bytes of a frame must not (the farm's frame equals the local one).
 *
 * Float to half conversion is done here, round to nearest even in integer
 * arithmetic, rather than by the library, so the bits do not depend on
 * how a library version converts. NaN is stored as 0, as in a PNG.
 *
 * Built without RF_HAVE_OPENEXR, every function fails with a message that
 * says how to get EXR support.
 */
#include "base/err.h"
#include "render/image.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef RF_HAVE_OPENEXR

#include <OpenEXR/openexr.h>

#include "base/array.h"

/* Largest side of an EXR read back (the header says; this caps memory). */
#define EXR_MAX_SIDE 65536
#define EXR_ZIP_LEVEL 6

bool image_have_exr(void)
{
    return true;
}

/* ---- half floats -------------------------------------------------------- */

/* f as an IEEE binary16, rounded to nearest even; NaN -> +0. */
static uint16_t half_from_float(float f)
{
    uint32_t x;
    memcpy(&x, &f, sizeof x);
    uint16_t sign = (uint16_t)((x >> 16) & 0x8000u);
    uint32_t a = x & 0x7fffffffu;
    if (a > 0x7f800000u)
        return 0; /* NaN */
    if (a >= 0x477ff000u)
        return sign | 0x7c00u; /* >= 65520 (and inf): rounds to infinity */
    if (a >= 0x38800000u) {
        /* normal half: rebias the exponent (127 - 15), round off 13 bits */
        uint32_t r = a - 0x38000000u;
        r += 0x0fffu + ((r >> 13) & 1u);
        return sign | (uint16_t)(r >> 13);
    }
    /* below 2^-14: a subnormal half k * 2^-24, k = m * 2^(e - 126) */
    uint32_t e = a >> 23, m = (a & 0x7fffffu) | 0x800000u;
    uint32_t shift = 126 - e;
    if (e == 0 || shift > 24)
        return sign; /* below 2^-25 (or a subnormal float): rounds to 0 */
    uint32_t k = m >> shift, rem = m & ((1u << shift) - 1), halfway = 1u << (shift - 1);
    if (rem > halfway || (rem == halfway && (k & 1u)))
        k++;
    return sign | (uint16_t)k;
}

/* ---- memory streams ----------------------------------------------------- */

/* The user data of a context: the bytes read from, or written to, and the
 * library's first error message. */
typedef struct exr_io {
    const uint8_t *src; /* reading */
    size_t src_len;
    uint8_t *buf;       /* writing: malloc'd, len bytes used of cap */
    size_t len, cap;
    char msg[200];
} exr_io_t;

static void on_error(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
    void *ud = NULL;
    if (exr_get_user_data(ctxt, &ud) != EXR_ERR_SUCCESS || !ud)
        return;
    exr_io_t *io = ud;
    if (!io->msg[0])
        snprintf(io->msg, sizeof io->msg, "%s", msg ? msg : exr_get_default_error_message(code));
}

static int64_t io_write(exr_const_context_t ctxt, void *ud, const void *buffer, uint64_t sz,
                        uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    exr_io_t *io = ud;
    if (offset > SIZE_MAX / 2 || sz > SIZE_MAX / 2 - offset) {
        error_cb(ctxt, EXR_ERR_OUT_OF_MEMORY, "output too large");
        return -1;
    }
    size_t end = (size_t)(offset + sz);
    if (ARRAY_RESERVE(io->buf, io->cap, end, 65536, ARRAY_NO_MAX) != 0) {
        error_cb(ctxt, EXR_ERR_OUT_OF_MEMORY, "out of memory");
        return -1;
    }
    if (offset > io->len)
        memset(io->buf + io->len, 0, (size_t)offset - io->len);
    memcpy(io->buf + offset, buffer, (size_t)sz);
    if (end > io->len)
        io->len = end;
    return (int64_t)sz;
}

static int64_t io_read(exr_const_context_t ctxt, void *ud, void *buffer, uint64_t sz,
                       uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    (void)ctxt;
    (void)error_cb;
    exr_io_t *io = ud;
    if (offset >= io->src_len)
        return 0;
    size_t n = io->src_len - (size_t)offset;
    if (sz < n)
        n = (size_t)sz;
    memcpy(buffer, io->src + offset, n);
    return (int64_t)n;
}

static int64_t io_size(exr_const_context_t ctxt, void *ud)
{
    (void)ctxt;
    return (int64_t)((exr_io_t *)ud)->src_len;
}

/* ---- writing ------------------------------------------------------------ */

/* The header: part, required attributes, channels, metadata. */
static exr_result_t define_part(exr_context_t ctx, const image_t *img, const image_opts_t *o)
{
    int part = 0;
    exr_pixel_type_t pt = o->exr_pixel == IMAGE_EXR_FLOAT ? EXR_PIXEL_FLOAT : EXR_PIXEL_HALF;
    static const exr_attr_chromaticities_t rec709 = {0.64f, 0.33f, 0.30f, 0.60f,
                                                     0.15f, 0.06f, 0.3127f, 0.3290f};
    exr_result_t rv = exr_add_part(ctx, NULL, EXR_STORAGE_SCANLINE, &part);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_initialize_required_attr_simple(ctx, part, img->w, img->h, EXR_COMPRESSION_ZIP);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_set_zip_compression_level(ctx, part, EXR_ZIP_LEVEL);
    static const char *const names[3] = {"R", "G", "B"};
    for (int c = 0; c < 3 && rv == EXR_ERR_SUCCESS; c++)
        rv = exr_add_channel(ctx, part, names[c], pt, EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_attr_set_chromaticities(ctx, part, "chromaticities", &rec709);
    if (rv == EXR_ERR_SUCCESS && o->scene)
        rv = exr_attr_set_string(ctx, part, "rayfarm/scene", o->scene);
    if (rv == EXR_ERR_SUCCESS && o->counters) {
        rv = exr_attr_set_double(ctx, part, "rayfarm/rays", (double)counters_rays(o->counters));
        const uint64_t *v = (const uint64_t *)o->counters;
        for (size_t i = 0; i < COUNTERS_NFIELDS && rv == EXR_ERR_SUCCESS; i++) {
            char name[64];
            snprintf(name, sizeof name, "rayfarm/%s", counters_names[i]);
            rv = exr_attr_set_double(ctx, part, name, (double)v[i]);
        }
    }
    return rv;
}

/* Rows [y, y + n) of img as interleaved R, G, B half or float samples. */
static void pack_rows(const image_t *img, int y, int n, bool as_float, uint8_t *out)
{
    const float *src = img->rgb + (size_t)y * (size_t)img->w * 3;
    size_t count = (size_t)n * (size_t)img->w * 3;
    for (size_t i = 0; i < count; i++) {
        float f = src[i] == src[i] ? src[i] : 0.0f; /* NaN -> 0 */
        if (as_float) {
            memcpy(out + 4 * i, &f, 4);
        } else {
            uint16_t h = half_from_float(f);
            memcpy(out + 2 * i, &h, 2);
        }
    }
}

/* Encodes and writes every chunk of rows (the header is written). */
static exr_result_t write_chunks(exr_context_t ctx, const image_t *img, bool as_float,
                                 void (*tick)(void *), void *tctx)
{
    int32_t rows = 0;
    exr_result_t rv = exr_get_scanlines_per_chunk(ctx, 0, &rows);
    if (rv != EXR_ERR_SUCCESS)
        return rv;
    if (rows < 1 || rows > 256)
        return EXR_ERR_INVALID_ARGUMENT;
    size_t bpe = as_float ? 4 : 2;
    size_t pixel = 3 * bpe;
    uint8_t *buf = malloc((size_t)rows * (size_t)img->w * pixel);
    if (!buf)
        return EXR_ERR_OUT_OF_MEMORY;
    exr_encode_pipeline_t enc;
    memset(&enc, 0, sizeof enc);
    bool have_enc = false;
    for (int y = 0; y < img->h && rv == EXR_ERR_SUCCESS; y += rows) {
        int n = img->h - y < rows ? img->h - y : rows;
        pack_rows(img, y, n, as_float, buf);
        exr_chunk_info_t ci;
        rv = exr_write_scanline_chunk_info(ctx, 0, y, &ci);
        if (rv != EXR_ERR_SUCCESS)
            break;
        rv = have_enc ? exr_encoding_update(ctx, 0, &ci, &enc)
                      : exr_encoding_initialize(ctx, 0, &ci, &enc);
        if (rv != EXR_ERR_SUCCESS)
            break;
        have_enc = true;
        /* the library lists channels sorted by name (B, G, R) */
        for (int c = 0; c < enc.channel_count; c++) {
            exr_coding_channel_info_t *ch = &enc.channels[c];
            const char *nm = ch->channel_name;
            size_t k = nm[0] == 'R' ? 0 : nm[0] == 'G' ? 1 : 2;
            ch->user_bytes_per_element = (int16_t)bpe;
            ch->user_data_type = as_float ? EXR_PIXEL_FLOAT : EXR_PIXEL_HALF;
            ch->user_pixel_stride = (int32_t)pixel;
            ch->user_line_stride = (int32_t)((size_t)img->w * pixel);
            ch->encode_from_ptr = buf + k * bpe;
        }
        rv = exr_encoding_choose_default_routines(ctx, 0, &enc);
        if (rv == EXR_ERR_SUCCESS)
            rv = exr_encoding_run(ctx, 0, &enc);
        if (tick)
            tick(tctx);
    }
    if (have_enc) {
        exr_result_t d = exr_encoding_destroy(ctx, &enc);
        if (rv == EXR_ERR_SUCCESS)
            rv = d;
    }
    free(buf);
    return rv;
}

int image_encode_exr(const image_t *img, const image_opts_t *o, void (*tick)(void *ctx),
                     void *ctx, uint8_t **out, size_t *len, char *err, size_t errlen)
{
    if (!img || !img->rgb || img->w < 1 || img->h < 1) {
        err_set(err, errlen, "exr: empty image");
        return -1;
    }
    if (o->exr_pixel != IMAGE_EXR_HALF && o->exr_pixel != IMAGE_EXR_FLOAT) {
        err_set(err, errlen, "exr: unknown pixel type %d", (int)o->exr_pixel);
        return -1;
    }
    exr_io_t io;
    memset(&io, 0, sizeof io);
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = on_error;
    init.user_data = &io;
    init.write_fn = io_write;
    init.zip_level = EXR_ZIP_LEVEL;
    exr_context_t ex = NULL;
    exr_result_t rv = exr_start_write(&ex, "frame.exr", EXR_WRITE_FILE_DIRECTLY, &init);
    if (rv == EXR_ERR_SUCCESS)
        rv = define_part(ex, img, o);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_write_header(ex);
    if (rv == EXR_ERR_SUCCESS)
        rv = write_chunks(ex, img, o->exr_pixel == IMAGE_EXR_FLOAT, tick, ctx);
    if (ex) {
        exr_result_t f = exr_finish(&ex); /* writes the chunk offset table */
        if (rv == EXR_ERR_SUCCESS)
            rv = f;
    }
    if (rv != EXR_ERR_SUCCESS) {
        err_set(err, errlen, "exr: encoding failed: %s",
                io.msg[0] ? io.msg : exr_get_default_error_message(rv));
        free(io.buf);
        return -1;
    }
    *out = io.buf;
    *len = io.len;
    return 0;
}

/* ---- reading ------------------------------------------------------------ */

/* Decodes every chunk of part 0 into img's R, G, B. */
static exr_result_t read_chunks(exr_context_t ctx, const exr_attr_box2i_t *dw, image_t *img)
{
    int32_t rows = 0;
    exr_result_t rv = exr_get_scanlines_per_chunk(ctx, 0, &rows);
    if (rv != EXR_ERR_SUCCESS)
        return rv;
    if (rows < 1)
        return EXR_ERR_INVALID_ARGUMENT;
    exr_decode_pipeline_t dec;
    memset(&dec, 0, sizeof dec);
    bool have_dec = false;
    for (int64_t y = dw->min.y; y <= dw->max.y && rv == EXR_ERR_SUCCESS; y += rows) {
        exr_chunk_info_t ci;
        rv = exr_read_scanline_chunk_info(ctx, 0, (int)y, &ci);
        if (rv != EXR_ERR_SUCCESS)
            break;
        rv = have_dec ? exr_decoding_update(ctx, 0, &ci, &dec)
                      : exr_decoding_initialize(ctx, 0, &ci, &dec);
        if (rv != EXR_ERR_SUCCESS)
            break;
        have_dec = true;
        int64_t row0 = ci.start_y - dw->min.y;
        if (row0 < 0 || row0 + ci.height > img->h) {
            rv = EXR_ERR_BAD_CHUNK_LEADER;
            break;
        }
        for (int c = 0; c < dec.channel_count; c++) {
            exr_coding_channel_info_t *ch = &dec.channels[c];
            const char *nm = ch->channel_name;
            int k = strcmp(nm, "R") == 0 ? 0 : strcmp(nm, "G") == 0 ? 1 : strcmp(nm, "B") == 0 ? 2 : -1;
            if (k < 0 || ch->x_samples != 1 || ch->y_samples != 1) {
                ch->decode_to_ptr = NULL; /* skipped */
                continue;
            }
            ch->user_bytes_per_element = 4;
            ch->user_data_type = EXR_PIXEL_FLOAT;
            ch->user_pixel_stride = 12;
            ch->user_line_stride = (int32_t)((size_t)img->w * 12);
            ch->decode_to_ptr =
                (uint8_t *)(img->rgb + (size_t)row0 * (size_t)img->w * 3 + (size_t)k);
        }
        rv = exr_decoding_choose_default_routines(ctx, 0, &dec);
        if (rv == EXR_ERR_SUCCESS)
            rv = exr_decoding_run(ctx, 0, &dec);
    }
    if (have_dec) {
        exr_result_t d = exr_decoding_destroy(ctx, &dec);
        if (rv == EXR_ERR_SUCCESS)
            rv = d;
    }
    return rv;
}

image_t *image_decode_exr(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    exr_io_t io;
    memset(&io, 0, sizeof io);
    io.src = data;
    io.src_len = data ? len : 0;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = on_error;
    init.user_data = &io;
    init.read_fn = io_read;
    init.size_fn = io_size;
    init.max_image_width = EXR_MAX_SIDE;
    init.max_image_height = EXR_MAX_SIDE;
    init.flags = EXR_CONTEXT_FLAG_DISABLE_CHUNK_RECONSTRUCTION;
    exr_context_t ex = NULL;
    image_t *img = NULL;
    exr_storage_t st = EXR_STORAGE_LAST_TYPE;
    exr_attr_box2i_t dw;
    exr_result_t rv = exr_start_read(&ex, "frame.exr", &init);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_get_storage(ex, 0, &st);
    if (rv == EXR_ERR_SUCCESS && st != EXR_STORAGE_SCANLINE) {
        snprintf(io.msg, sizeof io.msg, "only scanline images are read");
        rv = EXR_ERR_FEATURE_NOT_IMPLEMENTED;
    }
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_get_data_window(ex, 0, &dw);
    if (rv == EXR_ERR_SUCCESS) {
        int64_t w = (int64_t)dw.max.x - dw.min.x + 1, h = (int64_t)dw.max.y - dw.min.y + 1;
        img = w >= 1 && h >= 1 && w <= EXR_MAX_SIDE && h <= EXR_MAX_SIDE
                  ? image_new((int)w, (int)h)
                  : NULL;
        if (!img) {
            snprintf(io.msg, sizeof io.msg, "cannot hold a %lldx%lld image", (long long)w,
                     (long long)h);
            rv = EXR_ERR_OUT_OF_MEMORY;
        }
    }
    if (rv == EXR_ERR_SUCCESS)
        rv = read_chunks(ex, &dw, img);
    if (ex)
        exr_finish(&ex);
    if (rv != EXR_ERR_SUCCESS) {
        err_set(err, errlen, "exr: %s", io.msg[0] ? io.msg : exr_get_default_error_message(rv));
        image_destroy(&img);
        return NULL;
    }
    return img;
}

#else /* !RF_HAVE_OPENEXR */

#define NO_EXR "OpenEXR support is not built in: install libopenexr-dev (make deps) and rebuild"

bool image_have_exr(void)
{
    return false;
}

int image_encode_exr(const image_t *img, const image_opts_t *o, void (*tick)(void *ctx),
                     void *ctx, uint8_t **out, size_t *len, char *err, size_t errlen)
{
    (void)img;
    (void)o;
    (void)tick;
    (void)ctx;
    (void)out;
    (void)len;
    err_set(err, errlen, "exr: " NO_EXR);
    return -1;
}

image_t *image_decode_exr(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    (void)data;
    (void)len;
    err_set(err, errlen, "exr: " NO_EXR);
    return NULL;
}

#endif
