/*
 * test_render.c - tile_render determinism and "only the effects a scene
 * calls for", on scenes built through the builder API.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>

#include "render/render.h"
#include "support/commit.h"
#include "scene/scene.h"
#include "scene/texture.h"

enum { W = 48, H = 36 };

/* A small scene with every effect: checkered floor, glass, mirror,
 * diffuse spheres, a triangle, two lights. */
static scene_t *scene_all_effects(void)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256];
    s->camera.eye = v3(0, -6, 2);
    s->camera.look_at = v3(0, 0, 0.8);
    s->camera.up = v3(0, 0, 1);
    s->camera.fov = 45;
    s->camera.width = W;
    s->camera.height = H;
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

static float *render_bands(const scene_t *s, const accel_t *a, const render_settings_t *rs,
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

/* Naive adaptive samplers subdivide per tile or reuse corners across tile
 * boundaries differently; the image then changes with the band height.
 * Here every AA mode gives the same bits (and the same counts) for band
 * heights 1, 7 and H, and for 1 and 2 threads. */
static void test_band_and_thread_independence(void **state)
{
    (void)state;
    scene_t *s = scene_all_effects();
    char err[256];
    accel_t *acc = test_commit(s, ACCEL_BVH);
    const char *modes[] = {"none", "whitted", "grid:3"};
    for (int m = 0; m < 3; m++) {
        for (int spd = 0; spd < 2; spd++) {
            render_settings_t rs;
            render_settings_default(&rs);
            assert_int_equal(render_parse_aa(&rs, modes[m]), 0);
            rs.aa_threshold = 0.02;
            rs.spd = spd;
            assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
            counters_t c1 = {0}, c7 = {0}, cH = {0}, ct1 = {0}, ct2 = {0};
            float *a = render_bands(s, acc, &rs, 1, &c1);
            float *b = render_bands(s, acc, &rs, 7, &c7);
            float *c = render_bands(s, acc, &rs, H, &cH);
            size_t bytes = sizeof(float) * 3 * W * H;
            assert_memory_equal(a, b, bytes);
            assert_memory_equal(a, c, bytes);
            assert_memory_equal(&c1, &c7, sizeof c1);
            assert_memory_equal(&c1, &cH, sizeof c1);
            float *t1 = calloc(1, bytes), *t2 = calloc(1, bytes);
            assert_int_equal(render_image(s, acc, &rs, 1, 0, t1, &ct1, NULL, NULL), 0);
            assert_int_equal(render_image(s, acc, &rs, 2, 3, t2, &ct2, NULL, NULL), 0);
            assert_memory_equal(a, t1, bytes);
            assert_memory_equal(a, t2, bytes);
            assert_memory_equal(&c1, &ct2, sizeof c1);
            if (spd || m == 1)
                assert_true(c1.primary >= (uint64_t)(W + 1) * (H + 1));
            if (spd)
                assert_int_equal(c1.primary, (uint64_t)(W + 1) * (H + 1));
            free(a);
            free(b);
            free(c);
            free(t1);
            free(t2);
        }
    }
    accel_destroy(&acc);
    scene_destroy(&s);
}

/* The effects of the scene decide what runs: a diffuse-only scene traces
 * no reflection or refraction rays, a scene without lights no shadow rays,
 * a scene without textures does no texture lookups. */
static void test_only_effects_called_for(void **state)
{
    (void)state;
    char err[256];
    scene_t *s = scene_new();
    s->camera.width = W;
    s->camera.height = H;
    material_t m = material_default();
    int mi = scene_add_material(s, &m, err, sizeof err);
    scene_add_sphere(s, v3(0, 0, 0), 1, (uint32_t)mi, err, sizeof err);
    scene_add_plane(s, v3(0, -1, 0), v3(0, 1, 0), (uint32_t)mi, err, sizeof err);
    scene_add_light(s, v3(3, 3, 3), v3(1, 1, 1), err, sizeof err);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    assert_false(s->effects.reflection);
    assert_false(s->effects.refraction);
    render_settings_t rs;
    render_settings_default(&rs);
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    counters_t c = {0};
    float *img = render_bands(s, acc, &rs, H, &c);
    assert_true(c.eye_hits > 0);
    assert_true(c.shadow > 0);
    assert_int_equal(c.reflected, 0);
    assert_int_equal(c.refracted, 0);
    assert_int_equal(c.texture_lookups, 0);
    free(img);
    accel_destroy(&acc);
    scene_destroy(&s);

    /* same scene, no light: no shadow rays */
    s = scene_new();
    s->camera.width = W;
    s->camera.height = H;
    mi = scene_add_material(s, &m, err, sizeof err);
    scene_add_sphere(s, v3(0, 0, 0), 1, (uint32_t)mi, err, sizeof err);
    acc = test_commit(s, ACCEL_BVH);
    assert_false(s->effects.shadows);
    memset(&c, 0, sizeof c);
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    img = render_bands(s, acc, &rs, H, &c);
    assert_true(c.eye_hits > 0);
    assert_int_equal(c.shadow, 0);
    free(img);
    accel_destroy(&acc);
    scene_destroy(&s);

    /* the full scene does use them all */
    s = scene_all_effects();
    acc = test_commit(s, ACCEL_BVH);
    memset(&c, 0, sizeof c);
    render_settings_default(&rs);
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    img = render_bands(s, acc, &rs, H, &c);
    assert_true(c.reflected > 0);
    assert_true(c.refracted > 0);
    assert_true(c.shadow > 0);
    assert_true(c.texture_lookups > 0);
    free(img);
    accel_destroy(&acc);
    scene_destroy(&s);
}

/* Every acceleration scheme gives the same image, bit for bit. */
static void test_schemes_identical(void **state)
{
    (void)state;
    char err[256];
    float *ref = NULL;
    counters_t cref = {0};
    for (int k = ACCEL_NONE; k <= ACCEL_BVH; k++) {
        scene_t *s = scene_all_effects();
        accel_t *acc = test_commit(s, (enum accel_kind)k);
        render_settings_t rs;
        render_settings_default(&rs);
        rs.aa = AA_WHITTED;
        assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
        counters_t c = {0};
        float *img = render_bands(s, acc, &rs, 5, &c);
        if (!ref) {
            ref = img;
            cref = c;
        } else {
            assert_memory_equal(ref, img, sizeof(float) * 3 * W * H);
            assert_int_equal(c.shadow, cref.shadow);
            assert_int_equal(c.reflected, cref.reflected);
            free(img);
        }
        accel_destroy(&acc);
        scene_destroy(&s);
    }
    free(ref);
}

/* Every pixel finite; the depth limit bounds recursion between mirrors. */
static void test_finite_and_depth_limited(void **state)
{
    (void)state;
    char err[256];
    scene_t *s = scene_all_effects();
    accel_t *acc = test_commit(s, ACCEL_BVH);
    for (int d = 1; d <= 8; d++) {
        render_settings_t rs;
        render_settings_default(&rs);
        rs.max_depth = d;
        assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
        counters_t c = {0};
        float *img = render_bands(s, acc, &rs, H, &c);
        for (size_t i = 0; i < (size_t)W * H * 3; i++)
            assert_true(isfinite(img[i]));
        if (d == 1)
            assert_int_equal(c.reflected + c.refracted, 0);
        free(img);
    }
    accel_destroy(&acc);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_band_and_thread_independence),
        cmocka_unit_test(test_only_effects_called_for),
        cmocka_unit_test(test_schemes_identical),
        cmocka_unit_test(test_finite_and_depth_limited),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
