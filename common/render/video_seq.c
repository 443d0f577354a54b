/*
 * video_seq.c - the parts of video.h that need no FFmpeg: frame file
 * patterns, the search for a sequence on disk, formats by extension and
 * the default options. In an object of their own, apart from video.c's
 * encoder, so that a program can read `rayfarm encode`'s command line
 * (bin/rayfarm does, before it runs bin/rayfarm-encode) without linking
 * FFmpeg's libraries: a static library's object is linked only when a
 * program uses one of its symbols.
 */
#include "base/err.h"
#include "render/video.h"

#include <ctype.h>
#include <limits.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

/* ---- frame file patterns (every build) ---------------------------------- */

/* Copies s[0..n) into out (outlen bytes) with %% as %. -1 when a lone %
 * remains or it does not fit. */
static int unescape(const char *s, size_t n, char *out, size_t outlen)
{
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        if (s[i] == '%')
            i++; /* the caller has checked it is %% */
        if (k + 1 >= outlen)
            return -1;
        out[k++] = s[i];
    }
    out[k] = '\0';
    return 0;
}

int video_pattern_parse(const char *pattern, video_pattern_t *p, char *err, size_t errlen)
{
    memset(p, 0, sizeof *p);
    const char *conv = NULL, *conv_end = NULL;
    int nconv = 0;
    for (const char *s = pattern; *s; s++) {
        if (*s != '%')
            continue;
        if (s[1] == '%') {
            s++;
            continue;
        }
        const char *q = s + 1;
        bool zero = false;
        if (*q == '0') {
            zero = true;
            q++;
        }
        int width = 0, digits = 0;
        while (isdigit((unsigned char)*q) && digits < 3) {
            width = width * 10 + (*q - '0');
            q++;
            digits++;
        }
        if (*q != 'd' || digits > 2) {
            int n = *q ? (int)(q - s + 1) : (int)(q - s);
            err_set(err, errlen,
                    "%s: '%.*s' is not a frame number: the pattern needs exactly one %%d "
                    "(such as %%04d; %%%% for a '%%')",
                    pattern, n, s);
            return -1;
        }
        nconv++;
        conv = s;
        conv_end = q + 1;
        p->zero = zero;
        p->width = width;
        s = q;
    }
    if (nconv != 1) {
        err_set(err, errlen,
                "%s: expected exactly one %%d (such as %%04d) for the frame number, found %d",
                pattern, nconv);
        return -1;
    }
    if (unescape(pattern, (size_t)(conv - pattern), p->prefix, sizeof p->prefix) < 0 ||
        unescape(conv_end, strlen(conv_end), p->suffix, sizeof p->suffix) < 0) {
        err_set(err, errlen, "%.64s...: pattern too long", pattern);
        return -1;
    }
    return 0;
}

int video_pattern_name(const video_pattern_t *p, int n, char *out, size_t outlen)
{
    char num[128];
    int k = p->zero ? snprintf(num, sizeof num, "%0*d", p->width, n)
                    : snprintf(num, sizeof num, "%*d", p->width, n);
    size_t a = strlen(p->prefix), b = strlen(p->suffix);
    if (k < 0 || (size_t)k >= sizeof num || a + (size_t)k + b >= outlen)
        return -1;
    memcpy(out, p->prefix, a);
    memcpy(out + a, num, (size_t)k);
    memcpy(out + a + (size_t)k, p->suffix, b + 1);
    return 0;
}

static bool frame_exists(const video_pattern_t *p, int n)
{
    char name[VIDEO_PATH_MAX];
    struct stat st;
    return video_pattern_name(p, n, name, sizeof name) == 0 && stat(name, &st) == 0;
}

int video_seq_find(const char *pattern, int start, video_seq_t *seq, char *err, size_t errlen)
{
    memset(seq, 0, sizeof *seq);
    if (video_pattern_parse(pattern, &seq->pattern, err, errlen) < 0)
        return -1;
    char a[VIDEO_PATH_MAX], b[VIDEO_PATH_MAX];
    if (start >= 0) {
        if (!frame_exists(&seq->pattern, start)) {
            video_pattern_name(&seq->pattern, start, a, sizeof a);
            err_set(err, errlen, "%s: no frame %d: %s does not exist", pattern, start, a);
            return -1;
        }
        seq->first = start;
    } else if (frame_exists(&seq->pattern, 0)) {
        seq->first = 0;
    } else if (frame_exists(&seq->pattern, 1)) {
        seq->first = 1;
    } else {
        video_pattern_name(&seq->pattern, 0, a, sizeof a);
        video_pattern_name(&seq->pattern, 1, b, sizeof b);
        err_set(err, errlen, "%s: no frame found: neither %s nor %s exists (--start N for "
                             "another first frame)",
                pattern, a, b);
        return -1;
    }
    int n = 1;
    while (n < VIDEO_MAX_FRAMES && seq->first <= INT_MAX - n &&
           frame_exists(&seq->pattern, seq->first + n))
        n++;
    seq->count = n;
    return 0;
}

/* ---- formats and options (every build) ---------------------------------- */

static const struct {
    const char *ext;
    enum video_format format;
} formats[] = {{".mp4", VIDEO_MP4}, {".gif", VIDEO_GIF}, {".webp", VIDEO_WEBP}};

int video_format_of_path(const char *path, enum video_format *f, char *err, size_t errlen)
{
    const char *dot = strrchr(path, '.');
    const char *slash = strrchr(path, '/');
    if (dot && (!slash || dot > slash))
        for (size_t i = 0; i < sizeof formats / sizeof formats[0]; i++)
            if (strcasecmp(dot, formats[i].ext) == 0) {
                *f = formats[i].format;
                return 0;
            }
    err_set(err, errlen, "%s: unknown video format '%s' (expected .mp4, .gif or .webp)", path,
            dot && (!slash || dot > slash) ? dot : "");
    return -1;
}

const char *video_format_name(enum video_format f)
{
    return f == VIDEO_GIF ? "gif" : f == VIDEO_WEBP ? "webp" : "mp4";
}

void video_opts_default(video_opts_t *o)
{
    memset(o, 0, sizeof *o);
    o->format = VIDEO_MP4;
    o->fps = 24;
    o->crf = -1;
    o->quality = -1;
}
