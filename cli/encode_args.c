/*
 * encode_args.c - `rayfarm encode`'s command line; see encode_args.h.
 */
#include <stdio.h>

#include "base/opt.h"
#include "encode_args.h"

static const char usage_text[] =
    "usage: rayfarm encode PATTERN -o OUT.mp4|OUT.gif|OUT.webp [options]\n"
    "\n"
    "PATTERN names the frames with one %d, such as 'out/orbit_%04d.png': from\n"
    "frame 0 (or 1, or --start N) up to the first number whose file is missing.\n"
    "\n"
    "options:\n"
    "  -o, --output FILE   the video; its extension picks the format:\n"
    "                      .mp4 H.264 (libx264; MPEG-4 part 2 where FFmpeg lacks it),\n"
    "                      .gif one palette for the animation, .webp animated WebP\n"
    "  --start N           the first frame's number (default 0, else 1)\n"
    "  --fps F             frames per second (24)\n"
    "  --scale W           width of the video (a thumbnail); the height keeps the aspect\n"
    "  --crf N             mp4: quality, 0 (best) .. 51 (23)\n"
    "  --quality Q         webp: quality, 0 .. 100 (best) (75)\n"
    "  --codec NAME        mp4: libx264, libopenh264 or mpeg4 (default: the first\n"
    "                      this FFmpeg has)\n"
    "  -q, --quiet         no progress and no summary line\n";

int encode_args_parse(int argc, char **argv, encode_args_t *a)
{
    a->pattern = NULL;
    a->out = NULL;
    a->start = -1;
    a->quiet = false;
    video_opts_default(&a->vo);
    opt_t o;
    opt_init(&o, argc, argv);
    while (opt_next(&o)) {
        if (opt_flag(&o, "-h|--help")) {
            fputs(usage_text, stdout);
            return 0;
        } else if (opt_flag(&o, "-q|--quiet")) {
            a->quiet = true;
        } else if (opt_value(&o, "-o|--output")) {
            a->out = o.val;
        } else if (opt_value(&o, "--start")) {
            opt_int(&o, 0, 2147483647, &a->start);
        } else if (opt_value(&o, "--fps")) {
            opt_double(&o, 1e-3, 1000, &a->vo.fps);
        } else if (opt_value(&o, "--scale")) {
            opt_int(&o, 1, 16384, &a->vo.width);
        } else if (opt_value(&o, "--crf")) {
            opt_int(&o, 0, 51, &a->vo.crf);
        } else if (opt_value(&o, "--quality")) {
            opt_int(&o, 0, 100, &a->vo.quality);
        } else if (opt_value(&o, "--codec")) {
            a->vo.codec = o.val;
        } else if (o.arg[0] == '-' && o.arg[1] != '\0') {
            fprintf(stderr, "rayfarm encode: unknown option '%s'\n", o.arg);
            fputs(usage_text, stderr);
            return 2;
        } else if (!a->pattern) {
            a->pattern = o.arg;
        } else {
            fprintf(stderr, "rayfarm encode: unexpected argument '%s'\n", o.arg);
            return 2;
        }
        if (o.failed) {
            fprintf(stderr, "rayfarm encode: %s\n", o.err);
            return 2;
        }
    }
    if (!a->pattern || !a->out) {
        fprintf(stderr, "rayfarm encode: %s\n", !a->pattern ? "a frame PATTERN is required"
                                                            : "-o FILE is required");
        fputs(usage_text, stderr);
        return 2;
    }
    char err[1024];
    video_pattern_t pat;
    if (video_format_of_path(a->out, &a->vo.format, err, sizeof err) < 0 ||
        video_pattern_parse(a->pattern, &pat, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm encode: %s\n", err);
        return 2;
    }
    return -1;
}
