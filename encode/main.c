/*
 * main.c - `rayfarm-encode`: the video encoder behind `rayfarm encode`,
 * the one program linked with FFmpeg's libraries (render/video.h).
 *
 * bin/rayfarm reads `rayfarm encode ARGS` and replaces itself with this
 * program, same ARGS (cli/cmd_encode.c), so that no other command pays
 * for loading FFmpeg. It reads the command line again with the same
 * parser (cli/encode_args.h), finds the frames, encodes and prints the
 * summary; its messages are those of `rayfarm encode`. Run by hand it is
 * the same command: `rayfarm-encode PATTERN -o OUT.mp4 [options]`.
 *
 *   rayfarm-encode --version     which build this is (as every program)
 */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "encode_args.h" /* cli/: the command line rayfarm reads too */
#include "farm/version.h"

static void on_progress(void *ctx, int done, int total)
{
    (void)ctx;
    fprintf(stderr, "\rencode: %d/%d frames read ", done, total);
    if (done == total)
        fputc('\n', stderr);
    fflush(stderr);
}

int main(int argc, char **argv)
{
    if (argc == 2 && strcmp(argv[1], "--version") == 0) {
        version_print(stdout, "rayfarm-encode");
        return 0;
    }
    encode_args_t a;
    int rc = encode_args_parse(argc, argv, &a);
    if (rc >= 0)
        return rc;
    char err[1024];
    video_seq_t seq;
    if (!video_have()) {
        fprintf(stderr, "rayfarm encode: %s\n", VIDEO_NOT_BUILT);
        return 1;
    }
    if (video_seq_find(a.pattern, a.start, &seq, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm encode: %s\n", err);
        return 1;
    }
    if (!a.quiet && isatty(2)) {
        a.vo.progress = on_progress;
        a.vo.progress_ctx = NULL;
    }
    video_info_t info;
    if (video_encode(&seq, a.out, &a.vo, &info, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm encode: %s\n", err);
        return 1;
    }
    if (!a.quiet)
        fprintf(stderr, "%s: %d frames (%d..%d), %dx%d, %g fps, %s, %zu bytes\n", a.out,
                info.frames, seq.first, seq.first + seq.count - 1, info.w, info.h,
                (double)info.fps_num / info.fps_den, info.codec, info.bytes);
    return 0;
}
