/*
 * scenes.h - scenes that several tests render, built through the builder
 * API, and the band-by-band render they compare.
 */
#ifndef RF_TEST_SCENES_H
#define RF_TEST_SCENES_H

#include "render/render.h"
#include "scene/scene.h"

/* A small scene with every effect: checkered floor, glass (Fresnel), a
 * mirror, a diffuse sphere, a triangle, two lights; a w x h camera. Not
 * committed. Allocation failures fail the running test. */
scene_t *test_scene_all_effects(int w, int h);

/* Rows [0, rs->height) through tile_render() in bands of `band` rows,
 * counters added to *c; a new image the caller frees. Fails the running
 * test if a band fails. */
float *test_render_bands(const scene_t *s, const accel_t *a, const render_settings_t *rs,
                         int band, counters_t *c);

#endif
