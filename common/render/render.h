/*
 * render.h - tile_render() and the threaded local render (the settings
 * they take, and their validator: render/settings.h).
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
#include "render/settings.h"
#include "scene/scene.h"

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

/* Rows finished in order: rows [y0, y1) of rgb are final, and so is
 * every row above; called with each row once, top to bottom. 0, or -1 to
 * fail the render (no more bands are started). */
typedef int (*render_rows_fn)(void *ctx, int y0, int y1);

/* render_image(), and rows(rows_ctx, ...) (when not NULL) on the calling
 * thread as the finished rows reach further down, while later bands still
 * render: what needs the rows in order (the PNG encoder) runs beside the
 * render instead of after it. The last call, for the rows left at the
 * end, comes after the threads are done. -1 also when rows() failed. */
int render_image_rows(const scene_t *s, const accel_t *a, const render_settings_t *rs,
                      int nthreads, int band_rows, float *rgb, counters_t *c,
                      render_progress_fn progress, void *ctx, render_rows_fn rows, void *rows_ctx);

/* Number of online CPUs (>= 1). */
int render_ncpus(void);

#endif
