/*
 * cmd_encode.c - `rayfarm encode PATTERN -o OUT.mp4|OUT.gif|OUT.webp`: the
 * frames a `render --frames` wrote, as one video.
 *
 * bin/rayfarm does not link FFmpeg: its libraries (some 150 shared
 * objects with their dependencies) would be loaded and relocated at the
 * start of every `rayfarm render`. The encoder is the program
 * rayfarm-encode beside this one (encode/main.c); this command reads the
 * command line (encode_args.h: --help and usage errors are answered here,
 * in every build) and then replaces itself with rayfarm-encode, same
 * arguments, same standard streams, so its messages and exit status are
 * the command's. A build without FFmpeg has no rayfarm-encode and says so
 * here (VIDEO_NOT_BUILT), as the encoder itself would.
 */
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "encode_args.h"

int cmd_encode(int argc, char **argv)
{
    encode_args_t a;
    int rc = encode_args_parse(argc, argv, &a);
    if (rc >= 0)
        return rc;
#ifdef RF_HAVE_FFMPEG
    char exe[4200];
    if (cli_sibling("rayfarm-encode", exe, sizeof exe) < 0)
        return 1;
    if (access(exe, X_OK) != 0) {
        fprintf(stderr,
                "rayfarm encode: %s: %s (the video encoder, installed beside rayfarm)\n", exe,
                strerror(errno));
        return 1;
    }
    argv[0] = exe;
    fflush(stdout);
    execv(exe, argv);
    fprintf(stderr, "rayfarm encode: exec %s: %s\n", exe, strerror(errno));
    return 1;
#else
    fprintf(stderr, "rayfarm encode: %s\n", VIDEO_NOT_BUILT);
    return 1;
#endif
}
