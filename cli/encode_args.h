/*
 * encode_args.h - the command line of `rayfarm encode`, read by both
 * programs that see it: bin/rayfarm (cli/cmd_encode.c) reads it to answer
 * --help and usage errors itself and then runs bin/rayfarm-encode with the
 * same arguments; bin/rayfarm-encode (encode/main.c), the one program
 * linked with FFmpeg, reads it again and encodes. One parser, so the two
 * cannot disagree on what a command line means.
 */
#ifndef RF_CLI_ENCODE_ARGS_H
#define RF_CLI_ENCODE_ARGS_H

#include <stdbool.h>

#include "render/video.h"

typedef struct encode_args {
    const char *pattern; /* the frames' printf pattern (points into argv) */
    const char *out;     /* the video file (points into argv) */
    int start;           /* --start N, -1 = from 0, else 1 */
    bool quiet;          /* -q: no progress, no summary */
    video_opts_t vo;     /* format (from out's extension) and the options */
} encode_args_t;

/* Parses argv (argv[0] = "encode" or the program's name) into a, checking
 * everything that needs no FFmpeg and no file: the options and their
 * ranges, the pattern's syntax, the output's extension. -1 when the
 * command is to run; else the exit status, its message or the usage
 * printed: 0 for --help (usage on stdout), 2 for a usage error. */
int encode_args_parse(int argc, char **argv, encode_args_t *a);

#endif
