/* test_encode.c - render/video.h, the encoder behind `rayfarm encode`:
 * frame patterns and the search for frames on disk; ten 64x48 PNG frames
 * of a square moving over a flat background (written by the project's
 * PNG writer) encoded as MP4, GIF and WebP and read back through FFmpeg
 * (video_read): frame count, size and rate, and the pixels (MP4: PSNR of
 * every frame above MP4_MIN_PSNR dB against the frames' sRGB codes; GIF:
 * exact, the sequence having fewer than 256 colours); the same bytes from
 * two encodes; the errors: patterns, missing frames, a frame of another
 * size, unknown extensions, options for another format, encoders this
 * FFmpeg lacks; `rayfarm encode` as a command (RAYFARM_BIN): the same
 * bytes, its messages and exit status, bin/rayfarm without FFmpeg and
 * without rayfarm-encode beside it. In a build without FFmpeg only the
 * command's answers (usage, VIDEO_NOT_BUILT) are tested. */
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <math.h>

#include <cmocka.h>

#include "base/colour.h"
#include "render/image.h"
#include "render/video.h"

#include "support/files.h"
#include "support/proc.h"
#include "support/skip.h"

#define W 64
#define H 48
#define NFRAMES 10
#define SQ 16
/* Lowest PSNR (dB) of a decoded MP4 frame against its source. On these
 * small frames of sharp edges H.264 at CRF 23 (libx264) gives 32.0 dB and
 * MPEG-4 part 2 at q 5 32.7 dB; YUV made in full range but tagged limited
 * 27.6 dB. (A wrong matrix shows in test_mp4_colours.) */
#define MP4_MIN_PSNR 30.0
/* Largest mean |difference| of a flat frame's decoded samples. */
#define FLAT_MAX_MEAN 3.0
/* The same for 32x24 pictures (odd.mp4): 27.3 dB at CRF 10. */
#define ODD_MIN_PSNR 25.0

static char tmpdir[64];
static char pattern[128];  /* the moving square: tmpdir/sq_%04d.png, frames 0..9 */
static char flat[128];     /* a flat colour per frame: tmpdir/flat_%02d.png, frames 1..10 */

static const uint8_t bg_code[3] = {40, 90, 160};
static const uint8_t sq_code[3] = {230, 200, 30};

static const char *in_tmp(const char *name) { return path_under(tmpdir, name); }

/* The square's corner in frame i: on the 2x2 grid of 4:2:0 chroma, so
 * that the MP4's PSNR measures the codec, not the subsampling of a
 * yellow-blue edge. */
static int sq_x(int i) { return 4 + 4 * i; }
static int sq_y(int i) { return 6 + 2 * i; }

/* The sRGB codes of frame i of the moving square at (x, y), channel c. */
static uint8_t square_code(int i, int x, int y, int c)
{
    bool in = x >= sq_x(i) && x < sq_x(i) + SQ && y >= sq_y(i) && y < sq_y(i) + SQ;
    return in ? sq_code[c] : bg_code[c];
}

/* The flat frame n's colour (n = 1..10). */
static uint8_t flat_code(int n, int c)
{
    return (uint8_t)(c == 0 ? 20 * n : c == 1 ? 250 - 20 * n : 128);
}

/* Writes a w x h 8-bit sRGB PNG whose pixel (x, y) has the codes code(x, y). */
static void write_frame(const char *path, int w, int h, int bits,
                        uint8_t (*code)(int i, int x, int y, int c), int i)
{
    image_t *img = image_new(w, h);
    assert_non_null(img);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            for (int c = 0; c < 3; c++)
                img->rgb[((size_t)y * (size_t)w + (size_t)x) * 3 + (size_t)c] =
                    (float)colour_srgb_to_linear(code(i, x, y, c) / 255.0);
    image_opts_t o;
    image_opts_default(&o);
    o.bits = bits;
    o.transfer = IMAGE_SRGB;
    char err[512];
    if (image_write(img, path, &o, err, sizeof err) != 0)
        fail_msg("%s", err);
    image_destroy(&img);
}

static uint8_t flat_at(int n, int x, int y, int c)
{
    (void)x;
    (void)y;
    return flat_code(n, c);
}

static int setup(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/rf-encode-XXXXXX");
    if (!mkdtemp(tmpdir))
        return -1;
    snprintf(pattern, sizeof pattern, "%s/sq_%%04d.png", tmpdir);
    snprintf(flat, sizeof flat, "%s/flat_%%02d.png", tmpdir);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    remove_tree(tmpdir);
    return 0;
}

/* Writes the moving square's frames (once). */
static void square_frames(void)
{
    static bool done;
    if (done)
        return;
    char name[256];
    for (int i = 0; i < NFRAMES; i++) {
        snprintf(name, sizeof name, "sq_%04d.png", i);
        write_frame(in_tmp(name), W, H, 8, square_code, i);
    }
    for (int n = 1; n <= NFRAMES; n++) {
        snprintf(name, sizeof name, "flat_%02d.png", n);
        write_frame(in_tmp(name), W, H, 8, flat_at, n);
    }
    done = true;
}

static video_seq_t find(const char *pat, int start)
{
    video_seq_t seq;
    char err[1024];
    if (video_seq_find(pat, start, &seq, err, sizeof err) != 0)
        fail_msg("%s", err);
    return seq;
}

/* Encodes pat's frames into out (format from its name, fps, codec). */
static video_info_t encode(const char *pat, const char *out, double fps, const char *codec)
{
    video_seq_t seq = find(pat, -1);
    video_opts_t o;
    video_opts_default(&o);
    char err[1024];
    if (video_format_of_path(out, &o.format, err, sizeof err) != 0)
        fail_msg("%s", err);
    o.fps = fps;
    o.codec = codec;
    video_info_t info;
    if (video_encode(&seq, out, &o, &info, err, sizeof err) != 0)
        fail_msg("%s: %s", out, err);
    return info;
}

static bool exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* ---- patterns ------------------------------------------------------------ */

static void expect_pattern(const char *pat, int n, const char *name)
{
    video_pattern_t p;
    char err[512], out[256];
    if (video_pattern_parse(pat, &p, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(video_pattern_name(&p, n, out, sizeof out), 0);
    assert_string_equal(out, name);
}

static void expect_bad_pattern(const char *pat, const char *why)
{
    video_pattern_t p;
    char err[512] = "";
    assert_int_equal(video_pattern_parse(pat, &p, err, sizeof err), -1);
    if (!strstr(err, pat) || !strstr(err, why))
        fail_msg("%s: expected '%s' in '%s'", pat, why, err);
}

static void test_patterns(void **state)
{
    (void)state;
    expect_pattern("out/orbit_%04d.png", 7, "out/orbit_0007.png");
    expect_pattern("out/orbit_%04d.png", 12345, "out/orbit_12345.png");
    expect_pattern("%d.png", 0, "0.png");
    expect_pattern("f%3d.png", 5, "f  5.png");
    expect_pattern("100%%_%02d%%.png", 3, "100%_03%.png");
    expect_bad_pattern("out/orbit.png", "found 0");
    expect_bad_pattern("out/%d_%04d.png", "found 2");
    expect_bad_pattern("out/%s.png", "'%s' is not a frame number");
    expect_bad_pattern("out/%-4d.png", "'%-' is not a frame number");
    expect_bad_pattern("out/%ld.png", "'%l' is not a frame number");
    expect_bad_pattern("out/%123d.png", "is not a frame number");
    expect_bad_pattern("out/%04d.png%", "'%' is not a frame number");
    expect_bad_pattern("out/100%.png", "is not a frame number");

    video_pattern_t p;
    char err[512], out[8];
    assert_int_equal(video_pattern_parse("abc_%04d.png", &p, err, sizeof err), 0);
    assert_int_equal(video_pattern_name(&p, 1, out, sizeof out), -1); /* does not fit */
}

static void test_find_frames(void **state)
{
    (void)state;
    square_frames();
    video_seq_t seq = find(pattern, -1);
    assert_int_equal(seq.first, 0);
    assert_int_equal(seq.count, NFRAMES);
    seq = find(flat, -1); /* no frame 0: from 1 */
    assert_int_equal(seq.first, 1);
    assert_int_equal(seq.count, NFRAMES);
    seq = find(pattern, 4);
    assert_int_equal(seq.first, 4);
    assert_int_equal(seq.count, NFRAMES - 4);

    char err[1024];
    assert_int_equal(video_seq_find(pattern, NFRAMES, &seq, err, sizeof err), -1);
    assert_non_null(strstr(err, "sq_0010.png does not exist"));
    const char *none = path_under(tmpdir, "none_%03d.png");
    assert_int_equal(video_seq_find(none, -1, &seq, err, sizeof err), -1);
    assert_non_null(strstr(err, "no frame found"));
    assert_non_null(strstr(err, "none_000.png"));
    assert_non_null(strstr(err, "none_001.png"));
    assert_int_equal(video_seq_find("x_%s.png", -1, &seq, err, sizeof err), -1);
    assert_non_null(strstr(err, "exactly one %d"));
}

static void test_formats(void **state)
{
    (void)state;
    enum video_format f = VIDEO_GIF;
    char err[512];
    assert_int_equal(video_format_of_path("a/orbit.mp4", &f, err, sizeof err), 0);
    assert_int_equal(f, VIDEO_MP4);
    assert_int_equal(video_format_of_path("orbit.GIF", &f, err, sizeof err), 0);
    assert_int_equal(f, VIDEO_GIF);
    assert_int_equal(video_format_of_path("orbit.webp", &f, err, sizeof err), 0);
    assert_int_equal(f, VIDEO_WEBP);
    assert_int_equal(video_format_of_path("orbit.mkv", &f, err, sizeof err), -1);
    assert_non_null(strstr(err, "orbit.mkv: unknown video format '.mkv'"));
    assert_non_null(strstr(err, ".mp4, .gif or .webp"));
    assert_int_equal(video_format_of_path("dir.mp4/orbit", &f, err, sizeof err), -1);
    assert_non_null(strstr(err, "dir.mp4/orbit"));
}

/* ---- reading back ---------------------------------------------------------- */

typedef struct check {
    uint8_t (*code)(int i, int x, int y, int c); /* the source's codes */
    int first;                                   /* the source's first frame number */
    int w, h;                                    /* the size decoded */
    double min_psnr;                             /* lowest PSNR of a frame */
    long long max_diff;                          /* largest difference of a sample */
    double max_mean;                             /* largest mean |difference| of a frame */
} check_t;

static uint8_t flat_frame(int i, int x, int y, int c) { return flat_at(i, x, y, c); }

static int on_frame(void *ctx, int i, const uint8_t *rgb, int w, int h)
{
    check_t *k = ctx;
    assert_int_equal(w, k->w);
    assert_int_equal(h, k->h);
    double se = 0, sa = 0;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++)
            for (int c = 0; c < 3; c++) {
                int d = rgb[((size_t)y * (size_t)w + (size_t)x) * 3 + (size_t)c] -
                        k->code(k->first + i, x, y, c);
                se += (double)d * d;
                sa += abs(d);
                if (llabs(d) > k->max_diff)
                    k->max_diff = llabs(d);
            }
    double mse = se / (3.0 * w * h);
    if (sa / (3.0 * w * h) > k->max_mean)
        k->max_mean = sa / (3.0 * w * h);
    double psnr = mse > 0 ? 10 * log10(255.0 * 255.0 / mse) : 99;
    if (psnr < k->min_psnr)
        k->min_psnr = psnr;
    return 0;
}

static video_info_t read_back(const char *path, check_t *k)
{
    video_info_t info;
    char err[1024];
    k->min_psnr = 99;
    k->max_diff = 0;
    k->max_mean = 0;
    if (video_read(path, &info, on_frame, k, err, sizeof err) != 0)
        fail_msg("%s", err);
    return info;
}

static void check_mp4(const char *codec, const char *decoder)
{
    square_frames();
    const char *out = in_tmp(codec ? codec : "default.mp4");
    char path[256];
    snprintf(path, sizeof path, "%s.mp4", out);
    video_info_t e = encode(pattern, path, 24, codec);
    assert_int_equal(e.frames, NFRAMES);
    assert_int_equal(e.w, W);
    assert_int_equal(e.h, H);
    check_t k = {square_code, 0, W, H, 0, 0, 0};
    video_info_t r = read_back(path, &k);
    printf("%s: %s, %zu bytes, lowest PSNR %.1f dB\n", path, e.codec, e.bytes, k.min_psnr);
    assert_int_equal(r.frames, NFRAMES);
    assert_int_equal(r.w, W);
    assert_int_equal(r.h, H);
    assert_int_equal(r.fps_num, 24);
    assert_int_equal(r.fps_den, 1);
    assert_string_equal(r.codec, decoder ? decoder : strcmp(e.codec, "mpeg4") == 0 ? "mpeg4"
                                                                                   : "h264");
    assert_true(k.min_psnr > MP4_MIN_PSNR);
}

static void test_mp4(void **state)
{
    (void)state;
    check_mp4(NULL, NULL);
}

/* Flat colours come back as they were: the BT.709 matrix and limited range
 * the stream is tagged with are the ones its YUV was made with (2.25 at
 * most here; made with BT.601, or read as BT.601, 16.3 and 13.8; made in
 * full range, 11.3). */
static void test_mp4_colours(void **state)
{
    (void)state;
    square_frames();
    const char *out = in_tmp("flat.mp4");
    encode(flat, out, 24, NULL);
    check_t k = {flat_frame, 1, W, H, 0, 0, 0};
    video_info_t r = read_back(out, &k);
    printf("%s: largest mean error of a frame %.2f, of a sample %lld\n", out, k.max_mean,
           k.max_diff);
    assert_int_equal(r.frames, NFRAMES);
    assert_true(k.max_mean < FLAT_MAX_MEAN);
}

static void test_mp4_mpeg4(void **state)
{
    (void)state;
    check_mp4("mpeg4", "mpeg4");
}

/* Frame i of odd.mp4: along row sq_y(i) + 8 the square (red 230) spans
 * columns sq_x(i) .. sq_x(i) + 15, the background (red 40) is beside. */
static int on_edges(void *ctx, int i, const uint8_t *rgb, int w, int h)
{
    (void)ctx;
    (void)h;
    const uint8_t *row = rgb + (size_t)(sq_y(i) + 8) * (size_t)w * 3;
    int l = sq_x(i), r = sq_x(i) + SQ - 1;
    assert_true(abs(row[(l - 1) * 3] - bg_code[0]) < 16);
    assert_true(abs(row[l * 3] - sq_code[0]) < 16);
    assert_true(abs(row[r * 3] - sq_code[0]) < 16);
    assert_true(abs(row[(r + 1) * 3] - bg_code[0]) < 16);
    return 0;
}

/* Odd sides lose a column and a row; --scale keeps the aspect, even. */
static void test_mp4_sizes(void **state)
{
    (void)state;
    char name[64];
    for (int i = 0; i < 3; i++) {
        snprintf(name, sizeof name, "odd_%d.png", i);
        write_frame(in_tmp(name), 33, 25, 8, square_code, i);
    }
    /* at CRF 10: a crop off by a pixel would show */
    video_seq_t odd = find(path_under(tmpdir, "odd_%d.png"), -1);
    video_opts_t oo;
    video_opts_default(&oo);
    oo.fps = 30;
    oo.crf = 10;
    video_info_t e;
    char err[1024];
    if (video_encode(&odd, in_tmp("odd.mp4"), &oo, &e, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(e.frames, 3);
    assert_int_equal(e.w, 32);
    assert_int_equal(e.h, 24);
    check_t k = {square_code, 0, 32, 24, 0, 0, 0};
    video_info_t r = read_back(in_tmp("odd.mp4"), &k);
    printf("odd.mp4: lowest PSNR %.1f dB\n", k.min_psnr);
    assert_int_equal(r.frames, 3);
    assert_int_equal(r.fps_num, 30);
    /* the edges of a 16-pixel square's chroma are much of a 32x24 picture
     * (the decoder's chroma upsampling blurs them): a lower bound */
    assert_true(k.min_psnr > ODD_MIN_PSNR);
    /* the crop keeps columns 0..31: the square's edges where they were */
    assert_int_equal(video_read(in_tmp("odd.mp4"), &r, on_edges, NULL, err, sizeof err), 0);

    /* a thumbnail: 64x48 at width 21 -> 20x16 (16 = 15.75 rounded, even) */
    square_frames();
    video_seq_t seq = find(pattern, -1);
    video_opts_t o;
    video_opts_default(&o);
    o.width = 21;
    if (video_encode(&seq, in_tmp("thumb.mp4"), &o, &e, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(e.w, 20);
    assert_int_equal(e.h, 16);
    o.format = VIDEO_GIF;
    if (video_encode(&seq, in_tmp("thumb.gif"), &o, &e, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(e.w, 21);
    assert_int_equal(e.h, 16);
}

static void test_gif(void **state)
{
    (void)state;
    square_frames();
    const char *out = in_tmp("sq.gif");
    video_info_t e = encode(pattern, out, 25, NULL);
    assert_int_equal(e.frames, NFRAMES);
    assert_string_equal(e.codec, "gif");
    check_t k = {square_code, 0, W, H, 0, 0, 0};
    video_info_t r = read_back(out, &k);
    printf("%s: %zu bytes\n", out, e.bytes);
    assert_int_equal(r.frames, NFRAMES);
    assert_int_equal(r.w, W);
    assert_int_equal(r.h, H);
    assert_int_equal(r.fps_num, 25); /* GIF delays are in 1/100 s: 4 each */
    assert_int_equal(r.fps_den, 1);
    assert_int_equal(k.max_diff, 0); /* two colours: exact */

    /* a flat colour per frame, ten colours: exact too */
    out = in_tmp("flat.gif");
    e = encode(flat, out, 25, NULL);
    k = (check_t){flat_frame, 1, W, H, 0, 0, 0};
    r = read_back(out, &k);
    assert_int_equal(r.frames, NFRAMES);
    assert_int_equal(k.max_diff, 0);
}

/* The chunks of a RIFF file at p[0..n), counted by fourcc. */
static uint32_t le24(const uint8_t *p) { return p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16; }
static uint32_t le32(const uint8_t *p) { return le24(p) | (uint32_t)p[3] << 24; }

static void test_webp(void **state)
{
    (void)state;
    square_frames();
    const char *out = in_tmp("sq.webp");
    video_seq_t seq = find(pattern, -1);
    video_opts_t o;
    video_opts_default(&o);
    o.format = VIDEO_WEBP;
    o.fps = 25;
    video_info_t e;
    char err[1024];
    if (video_encode(&seq, out, &o, &e, err, sizeof err) != 0) {
        if (strstr(err, "has no encoder for .webp"))
            skip_test("%s", err);
        fail_msg("%s", err);
    }
    /* FFmpeg 5.1 decodes no animated WebP: read its chunks */
    size_t n;
    uint8_t *p = (uint8_t *)slurp_or_fail(out, &n);
    assert_true(n > 30);
    assert_memory_equal(p, "RIFF", 4);
    assert_int_equal(le32(p + 4), n - 8);
    assert_memory_equal(p + 8, "WEBP", 4);
    int anmf = 0, anim = 0;
    uint32_t cw = 0, ch = 0, ms = 0;
    for (size_t at = 12; at + 8 <= n;) {
        uint32_t len = le32(p + at + 4);
        assert_true(at + 8 + len <= n);
        const uint8_t *d = p + at + 8;
        if (memcmp(p + at, "VP8X", 4) == 0) {
            cw = le24(d + 4) + 1;
            ch = le24(d + 7) + 1;
        } else if (memcmp(p + at, "ANIM", 4) == 0) {
            anim++;
            assert_int_equal(d[4] | d[5] << 8, 0); /* loops forever */
        } else if (memcmp(p + at, "ANMF", 4) == 0) {
            anmf++;
            ms += le24(d + 12);
        }
        at += 8 + len + (len & 1);
    }
    free(p);
    printf("%s: %zu bytes\n", out, n);
    assert_int_equal(cw, W);
    assert_int_equal(ch, H);
    assert_int_equal(anim, 1);
    assert_int_equal(anmf, NFRAMES);
    assert_int_equal(ms, NFRAMES * 40); /* 25 frames a second */
}

/* A square off the chroma grid, moving faster: frames that gave libx264's
 * SIMD kernels other bytes in a second encode. */
static uint8_t moving_code(int i, int x, int y, int c)
{
    int x0 = 3 + 5 * i, y0 = 7 + 2 * i;
    return x >= x0 && x < x0 + SQ && y >= y0 && y < y0 + SQ ? sq_code[c] : bg_code[c];
}

/* Three encodes of the same frames: the same bytes, in every format. */
static void test_deterministic(void **state)
{
    (void)state;
    square_frames();
    char name[64];
    for (int i = 0; i < NFRAMES; i++) {
        snprintf(name, sizeof name, "mv_%04d.png", i);
        write_frame(in_tmp(name), W, H, 8, moving_code, i);
    }
    const char *mv = path_under(tmpdir, "mv_%04d.png");
    for (int run = 0; run < 3; run++) {
        snprintf(name, sizeof name, "mv%d.mp4", run);
        encode(mv, in_tmp(name), 24, NULL);
    }
    size_t n0, n;
    char *p0 = slurp_or_fail(in_tmp("mv0.mp4"), &n0);
    for (int run = 1; run < 3; run++) {
        snprintf(name, sizeof name, "mv%d.mp4", run);
        char *p = slurp_or_fail(in_tmp(name), &n);
        assert_int_equal(n, n0);
        assert_memory_equal(p, p0, n);
        free(p);
    }
    free(p0);
    static const char *names[][2] = {
        {"det1.mp4", "det2.mp4"}, {"det1.gif", "det2.gif"}, {"det1.webp", "det2.webp"}};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        char a[256], b[256];
        snprintf(a, sizeof a, "%s", in_tmp(names[i][0]));
        snprintf(b, sizeof b, "%s", in_tmp(names[i][1]));
        encode(pattern, a, 24, NULL);
        encode(pattern, b, 24, NULL);
        size_t na, nb;
        char *pa = slurp_or_fail(a, &na), *pb = slurp_or_fail(b, &nb);
        assert_true(na > 0);
        assert_int_equal(na, nb);
        assert_memory_equal(pa, pb, na);
        free(pa);
        free(pb);
    }
}

/* ---- errors ----------------------------------------------------------------- */

static void expect_encode_error(const char *pat, const char *out, const video_opts_t *o,
                                const char *why1, const char *why2)
{
    video_seq_t seq = find(pat, -1);
    char err[1024] = "";
    video_info_t info;
    assert_int_equal(video_encode(&seq, out, o, &info, err, sizeof err), -1);
    if (!strstr(err, why1) || (why2 && !strstr(err, why2)))
        fail_msg("expected '%s' and '%s' in '%s'", why1, why2 ? why2 : "", err);
    assert_false(exists(out)); /* nothing written */
}

static void test_errors(void **state)
{
    (void)state;
    square_frames();
    /* frame 3 of another size */
    char name[64];
    for (int i = 0; i < 5; i++) {
        snprintf(name, sizeof name, "mixed_%d.png", i);
        write_frame(in_tmp(name), i == 3 ? 32 : W, H, 8, square_code, i);
    }
    const char *mixed = path_under(tmpdir, "mixed_%d.png");
    video_opts_t o;
    video_opts_default(&o);
    char first[256], third[256];
    snprintf(first, sizeof first, "%s", in_tmp("mixed_0.png"));
    snprintf(third, sizeof third, "%s: 32x48", in_tmp("mixed_3.png"));
    expect_encode_error(mixed, in_tmp("mixed.mp4"), &o, third, first);
    o.format = VIDEO_GIF;
    expect_encode_error(mixed, in_tmp("mixed.gif"), &o, third, "same size");

    /* a frame that is no PNG */
    write_file(in_tmp("bad_0.png"), "not a png", 9);
    o.format = VIDEO_MP4;
    expect_encode_error(path_under(tmpdir, "bad_%d.png"), in_tmp("bad.mp4"), &o,
                        in_tmp("bad_0.png"), NULL);

    /* encoders: not one of the format's, or not in this FFmpeg */
    o.codec = "libvpx-vp9";
    expect_encode_error(pattern, in_tmp("c.mp4"), &o, "--codec libvpx-vp9: not an encoder for .mp4",
                        "libx264, libopenh264, mpeg4");
    o.codec = "libopenh264"; /* Debian's FFmpeg has none; other builds may */
    video_seq_t seq = find(pattern, -1);
    char err[1024];
    video_info_t info;
    if (video_encode(&seq, in_tmp("oh.mp4"), &o, &info, err, sizeof err) == 0) {
        assert_string_equal(info.codec, "libopenh264");
    } else {
        assert_non_null(strstr(err, "this build of FFmpeg"));
        assert_non_null(strstr(err, "has no libopenh264 encoder"));
        assert_non_null(strstr(err, "--codec libx264, mpeg4"));
        assert_false(exists(in_tmp("oh.mp4")));
    }

    /* options out of range or for another format */
    video_opts_default(&o);
    o.fps = 0;
    expect_encode_error(pattern, in_tmp("o.mp4"), &o, "--fps", NULL);
    video_opts_default(&o);
    o.format = VIDEO_GIF;
    o.crf = 20;
    expect_encode_error(pattern, in_tmp("o.gif"), &o, "--crf is for .mp4", NULL);
    video_opts_default(&o);
    o.quality = 50;
    expect_encode_error(pattern, in_tmp("o.mp4"), &o, "--quality is for .webp", NULL);
}

/* ---- the command: rayfarm encode runs rayfarm-encode ---------------------- */

/* Runs argv (argv[0] a program of test_bin_dir()) with stdout and stderr
 * into tmpdir/cli.log; its exit status, the log in *log (freed by the
 * caller). */
static int run_cli(const char *const *argv, char **log)
{
    const char *path = in_tmp("cli.log");
    pid_t pid = proc_spawn(argv, path, path, SIGKILL);
    int rc = proc_reap(pid, 120);
    *log = slurp_or_fail(path, NULL);
    return rc;
}

static void expect_cli(const char *const *argv, int status, const char *says)
{
    char *log;
    int rc = run_cli(argv, &log);
    if (rc != status || (says && !strstr(log, says)))
        fail_msg("%s %s: exit %d (expected %d), said '%s' (expected '%s')", argv[0], argv[1], rc,
                 status, log, says ? says : "");
    free(log);
}

/* `rayfarm encode` writes the bytes the library writes, and says what it
 * wrote; its usage errors (answered by rayfarm) and its failures
 * (rayfarm-encode's) keep their exit status and messages. */
static void test_cli(void **state)
{
    (void)state;
    square_frames();
    const char *lib = in_tmp("lib.gif");
    encode(pattern, lib, 25, NULL);
    char out[256];
    snprintf(out, sizeof out, "%s", in_tmp("cli.gif"));
    const char *rayfarm = test_bin("rayfarm");
    const char *ok[] = {rayfarm, "encode", pattern, "-o", out, "--fps", "25", NULL};
    char says[300];
    snprintf(says, sizeof says, "%s: 10 frames (0..9), 64x48, 25 fps, gif, ", out);
    expect_cli(ok, 0, says);
    size_t na, nb;
    char *a = slurp_or_fail(lib, &na), *b = slurp_or_fail(out, &nb);
    assert_int_equal(na, nb);
    assert_memory_equal(a, b, na);
    free(a);
    free(b);

    const char *help[] = {rayfarm, "encode", "--help", NULL};
    expect_cli(help, 0, "usage: rayfarm encode PATTERN");
    const char *ext[] = {rayfarm, "encode", pattern, "-o", in_tmp("x.avi"), NULL};
    expect_cli(ext, 2, "unknown video format '.avi'");
    const char *opt[] = {rayfarm, "encode", pattern, "-o", "x.gif", "--fps", "0", NULL};
    expect_cli(opt, 2, "rayfarm encode: --fps");
    const char *none[] = {rayfarm, "encode", in_tmp("none_%02d.png"), "-o", "x.gif", NULL};
    expect_cli(none, 1, "rayfarm encode: ");
    expect_cli(none, 1, "no frame found");
    const char *crf[] = {rayfarm, "encode", pattern, "-o", in_tmp("c.gif"), "--crf", "3", NULL};
    expect_cli(crf, 1, "rayfarm encode: --crf is for .mp4");
    assert_false(exists(in_tmp("c.gif")));

    const char *version[] = {test_bin("rayfarm-encode"), "--version", NULL};
    expect_cli(version, 0, "rayfarm-encode ");
}

/* bin/rayfarm does not link FFmpeg (every render would load it), and a
 * rayfarm without rayfarm-encode beside it names the program it lacks. */
static void test_cli_apart(void **state)
{
    (void)state;
    char cmd[600];
    snprintf(cmd, sizeof cmd, "ldd '%s' 2>&1", test_bin("rayfarm"));
    FILE *p = popen(cmd, "r");
    assert_non_null(p);
    char line[1024];
    int libs = 0;
    while (fgets(line, sizeof line, p)) {
        libs++;
        if (strstr(line, "libavcodec") || strstr(line, "libavformat") || strstr(line, "libavutil"))
            fail_msg("%s links FFmpeg: %s", test_bin("rayfarm"), line);
    }
    assert_int_equal(pclose(p), 0);
    assert_true(libs > 1);

    mkdir(in_tmp("alone"), 0755);
    size_t n;
    char *exe = slurp_or_fail(test_bin("rayfarm"), &n);
    char alone[256];
    snprintf(alone, sizeof alone, "%s", in_tmp("alone/rayfarm"));
    write_file(alone, exe, n);
    free(exe);
    assert_int_equal(chmod(alone, 0755), 0);
    square_frames();
    const char *argv[] = {alone, "encode", pattern, "-o", in_tmp("alone.gif"), NULL};
    expect_cli(argv, 1, "alone/rayfarm-encode: No such file or directory");
    assert_false(exists(in_tmp("alone.gif")));
}

/* Built without FFmpeg: rayfarm encode still reads its command line, and
 * then says that video is not built in. */
static void test_cli_not_built(void **state)
{
    (void)state;
    const char *rayfarm = test_bin("rayfarm");
    const char *help[] = {rayfarm, "encode", "--help", NULL};
    expect_cli(help, 0, "usage: rayfarm encode PATTERN");
    const char *ext[] = {rayfarm, "encode", pattern, "-o", in_tmp("x.avi"), NULL};
    expect_cli(ext, 2, "unknown video format '.avi'");
    const char *ok[] = {rayfarm, "encode", pattern, "-o", in_tmp("x.gif"), NULL};
    expect_cli(ok, 1, VIDEO_NOT_BUILT);
}

int main(void)
{
    if (!video_have()) {
        printf("built without FFmpeg: %s; only the command's answers are tested\n",
               VIDEO_NOT_BUILT);
        const struct CMUnitTest tests[] = {cmocka_unit_test(test_cli_not_built)};
        return tests_status(cmocka_run_group_tests(tests, setup, teardown), TESTS_COUNT(tests));
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_patterns),     cmocka_unit_test(test_find_frames),
        cmocka_unit_test(test_formats),      cmocka_unit_test(test_mp4),
        cmocka_unit_test(test_mp4_colours),  cmocka_unit_test(test_mp4_mpeg4),
        cmocka_unit_test(test_mp4_sizes),
        cmocka_unit_test(test_gif),          cmocka_unit_test(test_webp),
        cmocka_unit_test(test_deterministic), cmocka_unit_test(test_errors),
        cmocka_unit_test(test_cli),          cmocka_unit_test(test_cli_apart),
    };
    return tests_status(cmocka_run_group_tests(tests, setup, teardown), TESTS_COUNT(tests));
}
