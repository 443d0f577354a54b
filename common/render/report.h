/*
 * report.h - what every render reports: the stats JSON and the summary line.
 *
 * Both `rayfarm render` and `rayfarm submit` (the farm) use these, so their
 * stats files have the same keys:
 *   {"image":{"width":W,"height":H},
 *    "rays":{"primary":N,"eye_hits":N,"shadow":N,"reflected":N,"refracted":N,"total":N},
 *    "samples":N,
 *    "time":{"load_s":X,"build_s":X,"render_s":X},
 *    "rays_per_s":X,
 *    "counters":{every counters_t field by name},
 *    "accel":{"kind":"bvh","build_s":X,"nodes":N,"leaves":N,"depth":N,"sah_cost":X,"bytes":N},
 *    "scene":{"spheres":N,"triangles":N,"cones":N,"planes":N,"lights":N,"bytes_per_triangle":X},
 *    "effects":{"shadows":b,"reflection":b,"refraction":b,"textures":b,"smooth":b},
 *    "peak_rss_bytes":N}
 * "accel", "scene" and "effects" are present when the scene is at hand.
 */
#ifndef RF_REPORT_H
#define RF_REPORT_H

#include <stdio.h>

#include "accel/accel.h"
#include "base/stats.h"
#include "scene/scene.h"

/* The stats JSON as a malloc'd string (NULL on OOM). s and a may be NULL. */
char *report_json(int w, int h, const counters_t *c, const render_times_t *t, const scene_t *s,
                  const accel_t *a);

/* Writes report_json() to path atomically. 0 / -1 with err. */
int report_write_json(const char *path, int w, int h, const counters_t *c,
                      const render_times_t *t, const scene_t *s, const accel_t *a, char *err,
                      size_t errlen);

/* One line: size, rays by kind, rays/s, load/build/render times. */
void report_line(FILE *f, int w, int h, const counters_t *c, const render_times_t *t);

#endif
