/*
 * render.h - render settings, tile_render() and the threaded local render.
 *
 * tile_render() is a pure function of (scene, settings, band of rows), and
 * any native acceleration structure over the scene gives the same result: the
 * value of every sample depends only on its position on a global sample
 * grid, never on where a band starts or which thread runs it. So the image
 * is the same, bit for bit, for any number of threads, workers or bands.
 */
#ifndef RF_RENDER_H
#define RF_RENDER_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "accel/accel.h"
#include "base/stats.h"
#include "scene/scene.h"

enum aa_mode { AA_NONE = 0, AA_WHITTED = 1, AA_GRID = 2 };
/* Debug views. DEBUG_COST: channel 0 = bounding + primitive tests of the
 * pixel's centre ray tree. DEBUG_SAMPLES: the normal image, but channel 0
 * of every pixel holds the number of radiance samples spent on it (corner
 * samples count 1 per pixel: each is shared by four pixels). */
enum debug_view { DEBUG_NONE = 0, DEBUG_COST = 1, DEBUG_NORMALS = 2, DEBUG_SAMPLES = 3 };

typedef struct render_settings {
    int width, height;   /* image size; 0 = the scene's camera size */
    enum aa_mode aa;     /* anti-aliasing scheme */
    int aa_grid;         /* AA_GRID: N x N samples per pixel (1..16) */
    double aa_threshold; /* AA_WHITTED: subdivide when corners differ more (max channel) */
    int aa_depth;        /* AA_WHITTED: maximum subdivision depth (0..6) */
    int max_depth;       /* maximum tree depth, eye ray = 1 (1..64); 0 = 5 with spd, else scene's or 5 */
    double cutoff;       /* contribution cut-off: rays of weight below are not traced (0 = off) */
    bool spd;            /* SPD procedure: corners averaged, every reflective hit reflects */
    int tex_filter;      /* -1 = each texture's own, else enum tex_filter */
    enum debug_view debug;
} render_settings_t;

/* Defaults: size from scene, AA none, grid 4, threshold 0.1, depth 2,
 * max_depth 0 (scene's or 5), cutoff 0, spd off, tex_filter -1. */
void render_settings_default(render_settings_t *rs);

/* Resolves width/height/max_depth from the scene and validates ranges.
 * 0 / -1 with err. */
int render_settings_resolve(render_settings_t *rs, const scene_t *s, char *err, size_t errlen);

/* Parses "none", "whitted", "grid:N" into rs. 0 / -1. */
int render_parse_aa(render_settings_t *rs, const char *text);

/* Renders rows [y0, y1) of the image into rgb ((y1 - y0) * width * 3
 * floats, top row first). In DEBUG_COST mode channel 0 of each pixel holds
 * the cost (bound tests + primitive tests per pixel) and 1, 2 are zero.
 * Adds to *c. rs must be resolved. Returns 0, or -1 on bad rows. */
int tile_render(const scene_t *s, const accel_t *a, const render_settings_t *rs, int y0, int y1,
                float *rgb, counters_t *c);

/* Progress callback: rows done so far of total; called from one thread. */
typedef void (*render_progress_fn)(void *ctx, int rows_done, int rows_total,
                                   const counters_t *sofar);

/* Renders the whole image with nthreads pthreads pulling bands of at
 * most band_rows rows (0 = automatic) from a shared counter; bands shrink
 * towards the end so that the threads finish together. rgb holds
 * width*height*3 floats. 0 / -1. */
int render_image(const scene_t *s, const accel_t *a, const render_settings_t *rs, int nthreads,
                 int band_rows, float *rgb, counters_t *c, render_progress_fn progress, void *ctx);

/* Number of online CPUs (>= 1). */
int render_ncpus(void);

#endif
