/*
 * scenes.c - see scenes.h.
 */
#include "scenes.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include <cmocka.h>

#include "scene/texture.h"

scene_t *test_scene_all_effects(int w, int h)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256];
    s->camera.eye = v3(0, -6, 2);
    s->camera.look_at = v3(0, 0, 0.8);
    s->camera.up = v3(0, 0, 1);
    s->camera.fov = 45;
    s->camera.width = w;
    s->camera.height = h;
    s->background = v3(0.1, 0.2, 0.3);
    s->ambient = v3(1, 1, 1);
    int tex = scene_add_texture(s, texture_new_checker(v3(1, 1, 1), v3(0.1, 0.1, 0.1)), err,
                                sizeof err);
    assert_true(tex >= 0);
    material_t floor = material_default();
    floor.texture = tex;
    material_t glass = material_default();
    glass.kd = 0.05;
    glass.ks = 0.5;
    glass.shininess = 100;
    glass.kt = 0.8;
    glass.kr = 0.1;
    glass.ior = 1.5;
    glass.fresnel = true;
    material_t mirror = material_default();
    mirror.kr = 0.8;
    mirror.kd = 0.2;
    material_t red = material_default();
    red.color = v3(0.9, 0.2, 0.1);
    red.ks = 0.4;
    red.shininess = 30;
    int mf = scene_add_material(s, &floor, err, sizeof err);
    int mg = scene_add_material(s, &glass, err, sizeof err);
    int mm = scene_add_material(s, &mirror, err, sizeof err);
    int mr = scene_add_material(s, &red, err, sizeof err);
    assert_true(mf >= 0 && mg >= 0 && mm >= 0 && mr >= 0);
    assert_true(scene_add_plane(s, v3(0, 0, 0), v3(0, 0, 1), (uint32_t)mf, err, sizeof err) >= 0);
    assert_true(scene_add_sphere(s, v3(-0.6, 0, 1), 0.8, (uint32_t)mg, err, sizeof err) >= 0);
    assert_true(scene_add_sphere(s, v3(1.2, 1.5, 1), 1.0, (uint32_t)mm, err, sizeof err) >= 0);
    assert_true(scene_add_sphere(s, v3(0.9, -0.8, 0.4), 0.4, (uint32_t)mr, err, sizeof err) >= 0);
    int v0 = scene_add_vertex(s, v3(-2.5, 2, 0), NULL, NULL, err, sizeof err);
    int v1 = scene_add_vertex(s, v3(-0.5, 2.5, 0), NULL, NULL, err, sizeof err);
    int v2 = scene_add_vertex(s, v3(-1.5, 2.2, 2.0), NULL, NULL, err, sizeof err);
    assert_true(scene_add_tri(s, (uint32_t)v0, (uint32_t)v1, (uint32_t)v2, (uint32_t)mr, err,
                              sizeof err) >= 0);
    assert_true(scene_add_light(s, v3(4, -4, 6), v3(0.7, 0.7, 0.7), err, sizeof err) >= 0);
    assert_true(scene_add_light(s, v3(-4, -3, 5), v3(0.3, 0.3, 0.35), err, sizeof err) >= 0);
    return s;
}

float *test_render_bands(const scene_t *s, const accel_t *a, const render_settings_t *rs,
                         int band, counters_t *c)
{
    float *rgb = calloc((size_t)rs->width * rs->height * 3, sizeof(float));
    assert_non_null(rgb);
    for (int y = 0; y < rs->height; y += band) {
        int y1 = y + band < rs->height ? y + band : rs->height;
        assert_int_equal(tile_render(s, a, rs, y, y1, rgb + (size_t)y * rs->width * 3, c), 0);
    }
    return rgb;
}

