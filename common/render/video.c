/*
 * video.c - frame sequences as MP4, animated GIF or WebP through FFmpeg's
 * libraries; the only file that uses them. See video.h. (The frame
 * patterns, formats and default options, which need no FFmpeg, are in
 * video_seq.c.)
 *
 * One frame's way, for every format:
 *
 *   PNG file --texture_new_png--> linear floats --colour_srgb_encode16-->
 *   RGB48 sRGB codes --swscale (size, format)--> the encoder's picture
 *
 * (a GIF's through colour_srgb_encode8 and RGB24: its palette holds 8-bit
 * codes, and the project's rounding, not swscale's, makes them).
 *
 * MP4 and WebP pictures go to the encoder as they are (yuv420p, RGB32). A
 * GIF takes two passes over the files: the first feeds RGB24 pictures to
 * a palettegen filter, whose one 16x16 palette frame comes out at the
 * end; the second feeds them again, with that palette, to paletteuse,
 * whose PAL8 pictures go to the encoder. Two passes rather than one graph
 * with a split: paletteuse would hold every frame until palettegen has
 * seen the last one, a whole animation in memory.
 *
 * Packets are muxed into a memory stream (an AVIOContext with write and
 * seek, which the MP4 muxer needs to write its index at the end), written
 * to the file once by fileio_write_atomic().
 */
#include "base/err.h"
#include "render/video.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* The one validator of video_opts_t. */
static int opts_check(const video_opts_t *o, char *err, size_t errlen)
{
    if (o->format != VIDEO_MP4 && o->format != VIDEO_GIF && o->format != VIDEO_WEBP) {
        err_set(err, errlen, "unknown video format %d", (int)o->format);
        return -1;
    }
    if (!(o->fps > 0 && o->fps <= 1000)) {
        err_set(err, errlen, "--fps: expected a number in (0, 1000], got %g", o->fps);
        return -1;
    }
    if (o->width < 0 || o->width > 16384) {
        err_set(err, errlen, "--scale: expected a width in 1..16384, got %d", o->width);
        return -1;
    }
    if (o->crf != -1 && (o->format != VIDEO_MP4 || o->crf < 0 || o->crf > 51)) {
        err_set(err, errlen, o->format != VIDEO_MP4 ? "--crf is for .mp4 (for .webp: --quality)"
                                                    : "--crf: expected an integer in 0..51");
        return -1;
    }
    if (o->quality != -1 && (o->format != VIDEO_WEBP || o->quality < 0 || o->quality > 100)) {
        err_set(err, errlen, o->format != VIDEO_WEBP ? "--quality is for .webp (for .mp4: --crf)"
                                                     : "--quality: expected an integer in 0..100");
        return -1;
    }
    return 0;
}

#ifdef RF_HAVE_FFMPEG

#include <libavcodec/avcodec.h>
#include <libavfilter/avfilter.h>
#include <libavfilter/buffersink.h>
#include <libavfilter/buffersrc.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>

#include "base/array.h"
#include "base/colour.h"
#include "base/fileio.h"
#include "scene/texture.h"

/* Largest frame file read. */
#define VIDEO_MAX_PNG ((size_t)1 << 30)
/* The default qualities. */
#define VIDEO_CRF 23
#define VIDEO_WEBP_QUALITY 75
/* swscale: bicubic when it scales; accurate rounding, and the same
 * results whatever the CPU's SIMD. */
#define VIDEO_SWS_FLAGS (SWS_BICUBIC | SWS_ACCURATE_RND | SWS_BITEXACT)
/* The GIF's dithering: ordered, in the changed rectangle only. */
#define VIDEO_GIF_PALETTEUSE "dither=bayer:bayer_scale=3:diff_mode=rectangle"

bool video_have(void)
{
    return true;
}

/* "what: FFmpeg's message" into err. */
static int av_fail(char *err, size_t errlen, const char *what, int ret)
{
    char msg[AV_ERROR_MAX_STRING_SIZE];
    av_strerror(ret, msg, sizeof msg);
    err_set(err, errlen, "%s: %s", what, msg);
    return -1;
}

/* ---- the memory stream -------------------------------------------------- */

typedef struct mem {
    uint8_t *p;
    size_t len, cap; /* bytes written (the file's size), allocated */
    size_t pos;      /* where the next write goes */
} mem_t;

#if LIBAVFORMAT_VERSION_MAJOR >= 61
static int mem_write(void *opaque, const uint8_t *buf, int n)
#else
static int mem_write(void *opaque, uint8_t *buf, int n)
#endif
{
    mem_t *m = opaque;
    if (n < 0 || (size_t)n > SIZE_MAX - m->pos)
        return AVERROR(EINVAL);
    size_t end = m->pos + (size_t)n;
    if (ARRAY_RESERVE(m->p, m->cap, end, 1 << 16, ARRAY_NO_MAX) != 0)
        return AVERROR(ENOMEM);
    if (m->pos > m->len)
        memset(m->p + m->len, 0, m->pos - m->len);
    memcpy(m->p + m->pos, buf, (size_t)n);
    m->pos = end;
    if (end > m->len)
        m->len = end;
    return n;
}

static int64_t mem_seek(void *opaque, int64_t off, int whence)
{
    mem_t *m = opaque;
    int64_t base;
    switch (whence & ~AVSEEK_FORCE) {
    case AVSEEK_SIZE:
        return (int64_t)m->len;
    case SEEK_SET:
        base = 0;
        break;
    case SEEK_CUR:
        base = (int64_t)m->pos;
        break;
    case SEEK_END:
        base = (int64_t)m->len;
        break;
    default:
        return AVERROR(EINVAL);
    }
    if (off < -base || off > INT64_MAX - base)
        return AVERROR(EINVAL);
    m->pos = (size_t)(base + off);
    return (int64_t)m->pos;
}

/* ---- encoders ------------------------------------------------------------ */

typedef struct codec_choice {
    enum video_format format;
    const char *name;       /* the encoder */
    enum AVPixelFormat pix; /* the pictures it is given */
} codec_choice_t;

/* Each format's encoders, the first one present in this FFmpeg first. */
static const codec_choice_t choices[] = {
    {VIDEO_MP4, "libx264", AV_PIX_FMT_YUV420P},
    {VIDEO_MP4, "libopenh264", AV_PIX_FMT_YUV420P}, /* H.264 where x264 is not shipped */
    {VIDEO_MP4, "mpeg4", AV_PIX_FMT_YUV420P},
    {VIDEO_GIF, "gif", AV_PIX_FMT_PAL8},
    {VIDEO_WEBP, "libwebp_anim", AV_PIX_FMT_RGB32},
};
#define NCHOICES (sizeof choices / sizeof choices[0])

/* The names of format f's encoders other than skip that this FFmpeg
 * has, ", "-separated, into out ("" when none). */
static void alternatives(enum video_format f, const char *skip, char *out, size_t outlen)
{
    out[0] = '\0';
    for (size_t i = 0; i < NCHOICES; i++)
        if (choices[i].format == f && strcmp(choices[i].name, skip) != 0 &&
            avcodec_find_encoder_by_name(choices[i].name)) {
            size_t k = strlen(out);
            snprintf(out + k, outlen - k, "%s%s", k ? ", " : "", choices[i].name);
        }
}

/* What a format without any encoder here can do instead. */
static const char *no_encoder_hint(enum video_format f)
{
    return f == VIDEO_WEBP ? "Debian's libavcodec59 is built with libwebp; or write .gif or .mp4"
                           : "Debian's libavcodec59 has them; or write another format";
}

static const codec_choice_t *codec_pick(const video_opts_t *o, const AVCodec **codec, char *err,
                                        size_t errlen)
{
    const char *ext = video_format_name(o->format);
    char alt[128];
    if (o->codec) {
        for (size_t i = 0; i < NCHOICES; i++) {
            if (choices[i].format != o->format || strcmp(choices[i].name, o->codec) != 0)
                continue;
            *codec = avcodec_find_encoder_by_name(o->codec);
            if (*codec)
                return &choices[i];
            alternatives(o->format, o->codec, alt, sizeof alt);
            if (alt[0])
                err_set(err, errlen,
                        "--codec %s: this build of FFmpeg (libavcodec %s) has no %s encoder; for "
                        ".%s use --codec %s",
                        o->codec, AV_STRINGIFY(LIBAVCODEC_VERSION), o->codec, ext, alt);
            else
                err_set(err, errlen,
                        "--codec %s: this build of FFmpeg (libavcodec %s) has no %s encoder (%s)",
                        o->codec, AV_STRINGIFY(LIBAVCODEC_VERSION), o->codec, no_encoder_hint(o->format));
            return NULL;
        }
        alt[0] = '\0';
        for (size_t i = 0; i < NCHOICES; i++)
            if (choices[i].format == o->format) {
                size_t k = strlen(alt);
                snprintf(alt + k, sizeof alt - k, "%s%s", k ? ", " : "", choices[i].name);
            }
        err_set(err, errlen, "--codec %s: not an encoder for .%s (expected %s)", o->codec, ext,
                alt);
        return NULL;
    }
    alt[0] = '\0';
    for (size_t i = 0; i < NCHOICES; i++) {
        if (choices[i].format != o->format)
            continue;
        *codec = avcodec_find_encoder_by_name(choices[i].name);
        if (*codec)
            return &choices[i];
        size_t k = strlen(alt);
        snprintf(alt + k, sizeof alt - k, "%s%s", k ? ", " : "", choices[i].name);
    }
    err_set(err, errlen, "this build of FFmpeg (libavcodec %s) has no encoder for .%s (%s): %s",
            AV_STRINGIFY(LIBAVCODEC_VERSION), ext, alt, no_encoder_hint(o->format));
    return NULL;
}

/* ---- the encoding --------------------------------------------------------- */

typedef struct enc {
    const video_seq_t *seq;
    const video_opts_t *o;
    const codec_choice_t *cc;
    char first[VIDEO_PATH_MAX]; /* the first frame's file, for messages */
    int src_w, src_h;           /* the frames' size */
    int in_w, in_h;             /* the part of a frame converted (MP4: even sides) */
    int w, h;                   /* the video's size */
    AVRational rate;            /* frames per second */
    enum AVPixelFormat src_fmt; /* RGB24 (GIF: the 8-bit codes) or RGB48 */
    void *rgb;                  /* one frame as sRGB codes, src_fmt */
    struct SwsContext *sws;
    AVFrame *pic;               /* what swscale makes: the encoder's format, or RGB24 (GIF) */
    AVCodecContext *c;
    AVFormatContext *oc;
    AVStream *st;
    AVPacket *pkt;
    AVIOContext *io;
    mem_t mem;
    int frames;                 /* pictures sent to the encoder */
    int done, total;            /* progress: frames read, frames to read */
    /* GIF */
    AVFilterGraph *graph;
    AVFilterContext *src, *pal_src, *sink;
    AVFrame *palette;           /* palettegen's result */
    AVFrame *filtered;
} enc_t;

/* Reads frame n (the n-th of the sequence) into e->rgb, the first one
 * also setting the sizes. */
static int read_frame(enc_t *e, int n, char *err, size_t errlen)
{
    char name[VIDEO_PATH_MAX];
    if (video_pattern_name(&e->seq->pattern, e->seq->first + n, name, sizeof name) < 0) {
        err_set(err, errlen, "frame %d: file name too long", e->seq->first + n);
        return -1;
    }
    size_t len;
    uint8_t *data = fileio_read_all(name, NULL, VIDEO_MAX_PNG, &len, err, errlen);
    if (!data)
        return -1;
    texture_t *t = texture_new_png(name, data, len, 0, TEX_CS_AUTO, err, errlen);
    free(data);
    if (!t)
        return -1;
    int rc = 0;
    bool rgb8 = e->src_fmt == AV_PIX_FMT_RGB24;
    if (!e->rgb) {
        snprintf(e->first, sizeof e->first, "%s", name);
        e->src_w = t->w;
        e->src_h = t->h;
        e->rgb = malloc((size_t)t->w * (size_t)t->h * 3 * (rgb8 ? 1 : 2));
        if (!e->rgb) {
            err_set(err, errlen, "%s: out of memory for %dx%d pixels", name, t->w, t->h);
            rc = -1;
        }
    } else if (t->w != e->src_w || t->h != e->src_h) {
        err_set(err, errlen, "%s: %dx%d, but the first frame %s is %dx%d: every frame must have "
                             "the same size",
                name, t->w, t->h, e->first, e->src_w, e->src_h);
        rc = -1;
    }
    if (rc == 0) {
        size_t n3 = (size_t)t->w * (size_t)t->h * 3;
        uint8_t *c8 = e->rgb;
        uint16_t *c16 = e->rgb;
        for (size_t i = 0; i < n3; i++) {
            if (rgb8)
                c8[i] = (uint8_t)colour_srgb_encode8(t->texels[i]);
            else
                c16[i] = (uint16_t)colour_srgb_encode16(t->texels[i]);
        }
    }
    texture_destroy(&t);
    if (rc == 0 && e->o->progress)
        e->o->progress(e->o->progress_ctx, ++e->done, e->total);
    return rc;
}

/* The video's size from the first frame's: --scale's width (the height
 * keeps the aspect ratio, rounded), and even sides for 4:2:0. */
static int sizes(enc_t *e, char *err, size_t errlen)
{
    bool even = e->cc->pix == AV_PIX_FMT_YUV420P;
    e->in_w = e->src_w;
    e->in_h = e->src_h;
    if (e->o->width > 0) {
        e->w = e->o->width;
        long long h = ((long long)e->src_h * e->w * 2 + e->src_w) / (2LL * e->src_w);
        e->h = h < 1 ? 1 : h > 16384 ? 16384 : (int)h;
        if (even) {
            e->w &= ~1;
            e->h &= ~1;
        }
    } else {
        if (even) {
            e->in_w &= ~1;
            e->in_h &= ~1;
        }
        e->w = e->in_w;
        e->h = e->in_h;
    }
    if (e->w < 1 || e->h < 1) {
        err_set(err, errlen, "%s: %dx%d is too small for .%s (at least 2x2)", e->first, e->src_w,
                e->src_h, video_format_name(e->o->format));
        return -1;
    }
    return 0;
}

/* Converts e->rgb into e->pic (swscale, made at the first frame). */
static int convert(enc_t *e, char *err, size_t errlen)
{
    if (!e->sws) {
        e->sws = sws_getContext(e->in_w, e->in_h, e->src_fmt, e->w, e->h, e->pic->format,
                                VIDEO_SWS_FLAGS, NULL, NULL, NULL);
        if (!e->sws) {
            err_set(err, errlen, "swscale: cannot convert %dx%d %s to %dx%d %s", e->in_w,
                    e->in_h, av_get_pix_fmt_name(e->src_fmt), e->w, e->h,
                    av_get_pix_fmt_name(e->pic->format));
            return -1;
        }
        if (e->pic->format == AV_PIX_FMT_YUV420P) {
            /* BT.709 matrix, limited range (what the stream says it is) */
            const int *coef = sws_getCoefficients(SWS_CS_ITU709);
            sws_setColorspaceDetails(e->sws, coef, 1, coef, 0, 0, 1 << 16, 1 << 16);
        }
    }
    int ret = av_frame_make_writable(e->pic);
    if (ret < 0)
        return av_fail(err, errlen, "frame", ret);
    const uint8_t *src[4] = {e->rgb, NULL, NULL, NULL};
    const int stride[4] = {e->src_w * (e->src_fmt == AV_PIX_FMT_RGB24 ? 3 : 6), 0, 0, 0};
    sws_scale(e->sws, src, stride, 0, e->in_h, e->pic->data, e->pic->linesize);
    return 0;
}

/* Muxes the packets the encoder has ready. */
static int drain(enc_t *e, char *err, size_t errlen)
{
    for (;;) {
        int ret = avcodec_receive_packet(e->c, e->pkt);
        if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF)
            return 0;
        if (ret < 0)
            return av_fail(err, errlen, e->cc->name, ret);
        if (e->pkt->duration == 0 && e->o->format != VIDEO_WEBP)
            e->pkt->duration = 1;
        av_packet_rescale_ts(e->pkt, e->c->time_base, e->st->time_base);
        e->pkt->stream_index = e->st->index;
        ret = av_interleaved_write_frame(e->oc, e->pkt);
        if (ret < 0)
            return av_fail(err, errlen, "muxer", ret);
    }
}

/* Encodes frame f (NULL: the end), then muxes what is ready. */
static int encode_frame(enc_t *e, AVFrame *f, char *err, size_t errlen)
{
    if (f) {
        f->pts = e->frames++;
        f->pict_type = AV_PICTURE_TYPE_NONE;
    }
    int ret = avcodec_send_frame(e->c, f);
    if (ret < 0)
        return av_fail(err, errlen, e->cc->name, ret);
    return drain(e, err, errlen);
}

static int open_output(enc_t *e, const AVCodec *codec, char *err, size_t errlen)
{
    const char *fmt = video_format_name(e->o->format);
    int ret = avformat_alloc_output_context2(&e->oc, NULL, fmt, NULL);
    if (ret < 0 || !e->oc)
        return av_fail(err, errlen, fmt, ret < 0 ? ret : AVERROR_MUXER_NOT_FOUND);
    e->oc->flags |= AVFMT_FLAG_BITEXACT;
    uint8_t *buf = av_malloc(1 << 16);
    if (!buf || !(e->io = avio_alloc_context(buf, 1 << 16, 1, &e->mem, NULL, mem_write,
                                              mem_seek))) {
        av_free(buf);
        err_set(err, errlen, "out of memory");
        return -1;
    }
    e->oc->pb = e->io;

    e->c = avcodec_alloc_context3(codec);
    e->st = avformat_new_stream(e->oc, NULL);
    e->pkt = av_packet_alloc();
    if (!e->c || !e->st || !e->pkt) {
        err_set(err, errlen, "out of memory");
        return -1;
    }
    AVCodecContext *c = e->c;
    c->width = e->w;
    c->height = e->h;
    c->pix_fmt = e->cc->pix;
    c->time_base = av_inv_q(e->rate);
    c->framerate = e->rate;
    c->sample_aspect_ratio = (AVRational){1, 1};
    c->thread_count = 1;
    c->flags |= AV_CODEC_FLAG_BITEXACT;
    if (e->oc->oformat->flags & AVFMT_GLOBALHEADER)
        c->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    AVDictionary *copts = NULL, *mopts = NULL;
    char num[32];
    int crf = e->o->crf >= 0 ? e->o->crf : VIDEO_CRF;
    switch (e->o->format) {
    case VIDEO_MP4:
        c->color_primaries = AVCOL_PRI_BT709;
        c->color_trc = AVCOL_TRC_IEC61966_2_1;
        c->colorspace = AVCOL_SPC_BT709;
        c->color_range = AVCOL_RANGE_MPEG;
        if (strcmp(e->cc->name, "libx264") == 0) {
            snprintf(num, sizeof num, "%d", crf);
            av_dict_set(&copts, "crf", num, 0);
            av_dict_set(&copts, "preset", "medium", 0);
            /* one thread, and x264's C kernels: with its SIMD ones (Debian's
             * build, AVX-512 machines) a second encoder in one process has
             * given other bytes for the same frames (test_encode) */
            av_dict_set(&copts, "x264-params", "threads=1:lookahead-threads=1:asm=0", 0);
        } else if (strcmp(e->cc->name, "libopenh264") == 0) {
            /* OpenH264 has no rate factor: a bit rate, 0.15 bits a pixel */
            c->bit_rate = (int64_t)(0.15 * e->w * e->h * av_q2d(e->rate));
        } else {
            /* MPEG-4 part 2 has no rate factor: a fixed quantiser */
            int q = crf - 18;
            c->flags |= AV_CODEC_FLAG_QSCALE;
            c->global_quality = FF_QP2LAMBDA * (q < 2 ? 2 : q > 31 ? 31 : q);
        }
        break;
    case VIDEO_GIF:
        av_dict_set(&mopts, "loop", "0", 0); /* forever */
        break;
    case VIDEO_WEBP:
        snprintf(num, sizeof num, "%d", e->o->quality >= 0 ? e->o->quality : VIDEO_WEBP_QUALITY);
        av_dict_set(&copts, "quality", num, 0);
        av_dict_set(&copts, "lossless", "0", 0);
        av_dict_set(&mopts, "loop", "0", 0);
        break;
    }
    ret = avcodec_open2(c, codec, &copts);
    av_dict_free(&copts);
    if (ret < 0) {
        av_dict_free(&mopts);
        return av_fail(err, errlen, e->cc->name, ret);
    }
    e->st->time_base = c->time_base;
    e->st->avg_frame_rate = e->rate;
    ret = avcodec_parameters_from_context(e->st->codecpar, c);
    if (ret >= 0)
        ret = avformat_write_header(e->oc, &mopts);
    av_dict_free(&mopts);
    if (ret < 0)
        return av_fail(err, errlen, fmt, ret);

    e->pic = av_frame_alloc();
    if (!e->pic) {
        err_set(err, errlen, "out of memory");
        return -1;
    }
    e->pic->format = e->o->format == VIDEO_GIF ? AV_PIX_FMT_RGB24 : e->cc->pix;
    e->pic->width = e->w;
    e->pic->height = e->h;
    e->pic->color_primaries = c->color_primaries;
    e->pic->color_trc = c->color_trc;
    e->pic->colorspace = c->colorspace;
    e->pic->color_range = c->color_range;
    ret = av_frame_get_buffer(e->pic, 0);
    if (ret < 0)
        return av_fail(err, errlen, "frame", ret);
    return 0;
}

/* ---- GIF: the palette filters -------------------------------------------- */

/* A buffer source for pictures of fmt, w x h, in e's time base. */
static AVFilterContext *gif_source(enc_t *e, const char *name, enum AVPixelFormat fmt, int w,
                                   int h)
{
    char args[160];
    AVRational tb = av_inv_q(e->rate);
    snprintf(args, sizeof args, "video_size=%dx%d:pix_fmt=%d:time_base=%d/%d:pixel_aspect=1/1", w,
             h, (int)fmt, tb.num, tb.den);
    AVFilterContext *f = NULL;
    if (avfilter_graph_create_filter(&f, avfilter_get_by_name("buffer"), name, args, NULL,
                                     e->graph) < 0)
        return NULL;
    return f;
}

/* A new graph: source(s) -> filter (named, with args) -> sink; with
 * pal_fmt >= 0 a second source of palette pictures into the filter's
 * second input. */
static int gif_graph(enc_t *e, const char *filter, const char *args, int pal_fmt, char *err,
                     size_t errlen)
{
    avfilter_graph_free(&e->graph);
    e->src = e->pal_src = e->sink = NULL;
    AVFilterContext *f = NULL;
    if (!(e->graph = avfilter_graph_alloc())) {
        err_set(err, errlen, "out of memory");
        return -1;
    }
    e->graph->nb_threads = 1;
    int ret = 0;
    if (!(e->src = gif_source(e, "in", AV_PIX_FMT_RGB24, e->w, e->h)) ||
        (pal_fmt >= 0 && !(e->pal_src = gif_source(e, "palette", pal_fmt, 16, 16))) ||
        avfilter_graph_create_filter(&f, avfilter_get_by_name(filter), filter, args, NULL,
                                     e->graph) < 0 ||
        avfilter_graph_create_filter(&e->sink, avfilter_get_by_name("buffersink"), "out", NULL,
                                     NULL, e->graph) < 0) {
        err_set(err, errlen, "gif: cannot make the %s filter (libavfilter %s)", filter,
                AV_STRINGIFY(LIBAVFILTER_VERSION));
        return -1;
    }
    if ((ret = avfilter_link(e->src, 0, f, 0)) < 0 ||
        (e->pal_src && (ret = avfilter_link(e->pal_src, 0, f, 1)) < 0) ||
        (ret = avfilter_link(f, 0, e->sink, 0)) < 0 ||
        (ret = avfilter_graph_config(e->graph, NULL)) < 0)
        return av_fail(err, errlen, filter, ret);
    return 0;
}

/* Pass 1: palettegen over every frame -> e->palette. */
static int gif_palette(enc_t *e, char *err, size_t errlen)
{
    if (gif_graph(e, "palettegen", "stats_mode=full", -1, err, errlen) < 0)
        return -1;
    int ret;
    for (int i = 0; i < e->seq->count; i++) {
        if ((i > 0 && read_frame(e, i, err, errlen) < 0) || convert(e, err, errlen) < 0)
            return -1;
        e->pic->pts = i;
        ret = av_buffersrc_add_frame_flags(e->src, e->pic,
                                           AV_BUFFERSRC_FLAG_KEEP_REF | AV_BUFFERSRC_FLAG_PUSH);
        if (ret < 0)
            return av_fail(err, errlen, "palettegen", ret);
    }
    if ((ret = av_buffersrc_add_frame_flags(e->src, NULL, 0)) < 0 ||
        !(e->palette = av_frame_alloc()) ||
        (ret = av_buffersink_get_frame(e->sink, e->palette)) < 0)
        return av_fail(err, errlen, "palettegen", ret < 0 ? ret : AVERROR(ENOMEM));
    return 0;
}

/* Encodes the pictures paletteuse has ready. */
static int gif_pull(enc_t *e, char *err, size_t errlen)
{
    for (;;) {
        int ret = av_buffersink_get_frame(e->sink, e->filtered);
        if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF)
            return 0;
        if (ret < 0)
            return av_fail(err, errlen, "paletteuse", ret);
        ret = encode_frame(e, e->filtered, err, errlen);
        av_frame_unref(e->filtered);
        if (ret < 0)
            return -1;
    }
}

/* Pass 2: every frame again through paletteuse with e->palette, into the
 * encoder. */
static int gif_frames(enc_t *e, char *err, size_t errlen)
{
    if (gif_graph(e, "paletteuse", VIDEO_GIF_PALETTEUSE, e->palette->format, err, errlen) < 0)
        return -1;
    int ret;
    e->palette->pts = 0;
    if ((ret = av_buffersrc_add_frame_flags(e->pal_src, e->palette, 0)) < 0 ||
        (ret = av_buffersrc_add_frame_flags(e->pal_src, NULL, 0)) < 0)
        return av_fail(err, errlen, "paletteuse", ret);
    if (!(e->filtered = av_frame_alloc())) {
        err_set(err, errlen, "out of memory");
        return -1;
    }
    for (int i = 0; i < e->seq->count; i++) {
        if (read_frame(e, i, err, errlen) < 0 || convert(e, err, errlen) < 0)
            return -1;
        e->pic->pts = i;
        ret = av_buffersrc_add_frame_flags(e->src, e->pic,
                                           AV_BUFFERSRC_FLAG_KEEP_REF | AV_BUFFERSRC_FLAG_PUSH);
        if (ret < 0)
            return av_fail(err, errlen, "paletteuse", ret);
        if (gif_pull(e, err, errlen) < 0)
            return -1;
    }
    if ((ret = av_buffersrc_add_frame_flags(e->src, NULL, 0)) < 0)
        return av_fail(err, errlen, "paletteuse", ret);
    return gif_pull(e, err, errlen);
}

static void enc_release(enc_t *e)
{
    avfilter_graph_free(&e->graph);
    av_frame_free(&e->palette);
    av_frame_free(&e->filtered);
    av_frame_free(&e->pic);
    sws_freeContext(e->sws);
    avcodec_free_context(&e->c);
    av_packet_free(&e->pkt);
    avformat_free_context(e->oc);
    if (e->io) {
        av_freep(&e->io->buffer);
        avio_context_free(&e->io);
    }
    free(e->mem.p);
    free(e->rgb);
}

int video_encode(const video_seq_t *seq, const char *out, const video_opts_t *o,
                 video_info_t *info, char *err, size_t errlen)
{
    if (opts_check(o, err, errlen) < 0)
        return -1;
    if (seq->count < 1 || seq->count > VIDEO_MAX_FRAMES) {
        err_set(err, errlen, "no frames to encode");
        return -1;
    }
    av_log_set_level(AV_LOG_ERROR);
    enc_t e;
    memset(&e, 0, sizeof e);
    e.seq = seq;
    e.o = o;
    e.rate = av_d2q(o->fps, 1001000);
    e.total = o->format == VIDEO_GIF ? 2 * seq->count : seq->count;
    e.src_fmt = o->format == VIDEO_GIF ? AV_PIX_FMT_RGB24 : AV_PIX_FMT_RGB48;
    const AVCodec *codec = NULL;
    int rc = -1;
    if (!(e.cc = codec_pick(o, &codec, err, errlen)) || read_frame(&e, 0, err, errlen) < 0 ||
        sizes(&e, err, errlen) < 0 || open_output(&e, codec, err, errlen) < 0)
        goto release;
    if (o->format == VIDEO_GIF) {
        if (gif_palette(&e, err, errlen) < 0 || gif_frames(&e, err, errlen) < 0)
            goto release;
    } else {
        for (int i = 0; i < seq->count; i++)
            if ((i > 0 && read_frame(&e, i, err, errlen) < 0) || convert(&e, err, errlen) < 0 ||
                encode_frame(&e, e.pic, err, errlen) < 0)
                goto release;
    }
    int ret;
    if (encode_frame(&e, NULL, err, errlen) < 0)
        goto release;
    if ((ret = av_write_trailer(e.oc)) < 0) {
        av_fail(err, errlen, video_format_name(o->format), ret);
        goto release;
    }
    avio_flush(e.io);
    if (e.io->error < 0) {
        av_fail(err, errlen, out, e.io->error);
        goto release;
    }
    if (fileio_write_atomic(out, e.mem.p, e.mem.len, 0644, err, errlen) < 0)
        goto release;
    if (info) {
        memset(info, 0, sizeof *info);
        info->w = e.w;
        info->h = e.h;
        info->frames = e.frames;
        info->fps_num = e.rate.num;
        info->fps_den = e.rate.den;
        snprintf(info->codec, sizeof info->codec, "%s", e.cc->name);
        info->bytes = e.mem.len;
    }
    rc = 0;
release:
    enc_release(&e);
    return rc;
}

/* ---- reading back --------------------------------------------------------- */

int video_read(const char *path, video_info_t *info,
               int (*frame)(void *ctx, int i, const uint8_t *rgb, int w, int h), void *ctx,
               char *err, size_t errlen)
{
    av_log_set_level(AV_LOG_ERROR);
    memset(info, 0, sizeof *info);
    AVFormatContext *ic = NULL;
    AVCodecContext *c = NULL;
    AVPacket *pkt = av_packet_alloc();
    AVFrame *f = av_frame_alloc();
    struct SwsContext *sws = NULL;
    uint8_t *rgb = NULL;
    int rc = -1, ret, sw = 0, sh = 0, sfmt = -1;
    const AVCodec *codec = NULL;
    if (!pkt || !f) {
        err_set(err, errlen, "%s: out of memory", path);
        goto release;
    }
    if ((ret = avformat_open_input(&ic, path, NULL, NULL)) < 0 ||
        (ret = avformat_find_stream_info(ic, NULL)) < 0) {
        av_fail(err, errlen, path, ret);
        goto release;
    }
    int si = av_find_best_stream(ic, AVMEDIA_TYPE_VIDEO, -1, -1, &codec, 0);
    if (si < 0 || !codec) {
        err_set(err, errlen, "%s: no video stream that this FFmpeg decodes", path);
        goto release;
    }
    AVStream *st = ic->streams[si];
    if (!(c = avcodec_alloc_context3(codec))) {
        err_set(err, errlen, "%s: out of memory", path);
        goto release;
    }
    c->thread_count = 1;
    if ((ret = avcodec_parameters_to_context(c, st->codecpar)) < 0 ||
        (ret = avcodec_open2(c, codec, NULL)) < 0) {
        av_fail(err, errlen, path, ret);
        goto release;
    }
    info->w = c->width;
    info->h = c->height;
    AVRational r = st->avg_frame_rate.num > 0 ? st->avg_frame_rate : st->r_frame_rate;
    info->fps_num = r.num;
    info->fps_den = r.den;
    snprintf(info->codec, sizeof info->codec, "%s", codec->name);
    bool eof = false;
    while (!eof) {
        ret = av_read_frame(ic, pkt);
        if (ret == AVERROR_EOF) {
            eof = true;
            ret = avcodec_send_packet(c, NULL);
        } else if (ret >= 0) {
            ret = pkt->stream_index == si ? avcodec_send_packet(c, pkt) : 0;
            av_packet_unref(pkt);
        }
        if (ret < 0) {
            av_fail(err, errlen, path, ret);
            goto release;
        }
        while ((ret = avcodec_receive_frame(c, f)) >= 0) {
            if (f->width != sw || f->height != sh || f->format != sfmt) {
                sws_freeContext(sws);
                free(rgb);
                sw = f->width;
                sh = f->height;
                sfmt = f->format;
                sws = sws_getContext(sw, sh, sfmt, sw, sh, AV_PIX_FMT_RGB24, VIDEO_SWS_FLAGS,
                                     NULL, NULL, NULL);
                rgb = malloc((size_t)sw * (size_t)sh * 3);
                if (!sws || !rgb) {
                    err_set(err, errlen, "%s: cannot convert %s pictures", path,
                            av_get_pix_fmt_name(sfmt));
                    goto release;
                }
                const int *coef = sws_getCoefficients(
                    f->colorspace == AVCOL_SPC_BT709 ? SWS_CS_ITU709 : SWS_CS_DEFAULT);
                const int *rgbcoef = sws_getCoefficients(SWS_CS_DEFAULT);
                sws_setColorspaceDetails(sws, coef, f->color_range == AVCOL_RANGE_JPEG, rgbcoef,
                                         1, 0, 1 << 16, 1 << 16);
            }
            uint8_t *dst[4] = {rgb, NULL, NULL, NULL};
            int stride[4] = {sw * 3, 0, 0, 0};
            sws_scale(sws, (const uint8_t *const *)f->data, f->linesize, 0, sh, dst, stride);
            int i = info->frames++;
            av_frame_unref(f);
            if (frame && frame(ctx, i, rgb, sw, sh) < 0) {
                err_set(err, errlen, "%s: stopped at frame %d", path, i);
                goto release;
            }
        }
        if (ret != AVERROR(EAGAIN) && ret != AVERROR_EOF) {
            av_fail(err, errlen, path, ret);
            goto release;
        }
    }
    struct stat sb;
    if (stat(path, &sb) == 0)
        info->bytes = (size_t)sb.st_size;
    rc = 0;
release:
    free(rgb);
    sws_freeContext(sws);
    avcodec_free_context(&c);
    avformat_close_input(&ic);
    av_frame_free(&f);
    av_packet_free(&pkt);
    return rc;
}

#else /* !RF_HAVE_FFMPEG */

bool video_have(void)
{
    return false;
}

int video_encode(const video_seq_t *seq, const char *out, const video_opts_t *o,
                 video_info_t *info, char *err, size_t errlen)
{
    (void)seq;
    (void)out;
    (void)info;
    if (opts_check(o, err, errlen) < 0)
        return -1;
    err_set(err, errlen, "%s", VIDEO_NOT_BUILT);
    return -1;
}

int video_read(const char *path, video_info_t *info,
               int (*frame)(void *ctx, int i, const uint8_t *rgb, int w, int h), void *ctx,
               char *err, size_t errlen)
{
    (void)path;
    (void)frame;
    (void)ctx;
    memset(info, 0, sizeof *info);
    err_set(err, errlen, "%s", VIDEO_NOT_BUILT);
    return -1;
}

#endif
