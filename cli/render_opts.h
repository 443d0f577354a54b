/*
 * render_opts.h - options shared by `rayfarm render`, `submit` and `bench`.
 */
#ifndef RF_RENDER_OPTS_H
#define RF_RENDER_OPTS_H

#include <stdbool.h>

#include "render.h"
#include "scene.h"

typedef struct render_opts {
    const char *scene;       /* scene file path */
    const char *out;         /* output PNG path */
    const char *stats_json;  /* --stats-json FILE or NULL */
    render_settings_t rs;    /* --size --aa --aa-threshold --aa-depth --depth --cutoff --spd ... */
    enum accel_kind accel;   /* --accel */
    int threads;             /* --threads N (0 = all cores) */
    int workers;             /* --workers N (0 = in-process) */
    int band_rows;           /* --band-rows N (0 = automatic) */
    int bits;                /* --16bit -> 16, else 8 */
    bool quiet;              /* --quiet: no progress, no summary line */
} render_opts_t;

void render_opts_default(render_opts_t *o);

/* Parses one option at argv[*i] (advancing *i past its value). Returns 1
 * if it was a render option, 0 if not one, -1 on a bad value (message
 * printed). Positional arguments are not handled here. */
int render_opts_parse_one(render_opts_t *o, int argc, char **argv, int *i);

/* The usage text of the render options, for --help. */
extern const char render_opts_usage[];

#endif
