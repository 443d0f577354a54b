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

#include "accel/accel.h"
#include "render/render.h"
#include "render/shade.h"
#include "support/commit.h"
#include "support/scenes.h"
#include "scene/scene.h"
#include "scene/texture.h"

enum { W = 48, H = 36 };

/* Naive adaptive samplers subdivide per tile or reuse corners across tile
 * boundaries differently; the image then changes with the band height.
 * Here every AA mode gives the same bits (and the same counts) for band
 * heights 1, 7 and H, and for 1 and 2 threads. */
static void test_band_and_thread_independence(void **state)
{
    (void)state;
    scene_t *s = test_scene_all_effects(W, H);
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
            float *a = test_render_bands(s, acc, &rs, 1, &c1);
            float *b = test_render_bands(s, acc, &rs, 7, &c7);
            float *c = test_render_bands(s, acc, &rs, H, &cH);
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

/* render_image_rows() hands every row once, top to bottom, each already
 * final (the same as in a finished render) when it is handed; a rows()
 * that fails fails the render. */
enum { RW = 160, RH = 120 }; /* large enough for bands to be in flight when rows() is called */

typedef struct rows_seen {
    const float *rgb;  /* the image being rendered */
    const float *ref;  /* the same image, rendered before */
    int next;          /* first row not seen yet */
    int calls;
    int fail_at;       /* fail the call that reaches past this row, -1: never */
} rows_seen_t;

static int on_rows(void *ctx, int y0, int y1)
{
    rows_seen_t *r = ctx;
    assert_int_equal(y0, r->next);
    assert_true(y1 > y0 && y1 <= RH);
    size_t at = (size_t)y0 * RW * 3, n = (size_t)(y1 - y0) * RW * 3;
    assert_memory_equal(r->rgb + at, r->ref + at, n * sizeof(float));
    r->next = y1;
    r->calls++;
    return r->fail_at >= 0 && y1 > r->fail_at ? -1 : 0;
}

static void test_rows_in_order(void **state)
{
    (void)state;
    scene_t *s = test_scene_all_effects(RW, RH);
    char err[256];
    accel_t *acc = test_commit(s, ACCEL_BVH);
    render_settings_t rs;
    render_settings_default(&rs);
    assert_int_equal(render_parse_aa(&rs, "grid:2"), 0);
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    size_t bytes = sizeof(float) * 3 * RW * RH;
    counters_t c0 = {0};
    float *ref = test_render_bands(s, acc, &rs, RH, &c0);
    const int threads[] = {1, 2, 3}, bands[] = {0, 1, 5};
    for (int t = 0; t < 3; t++) {
        for (int b = 0; b < 3; b++) {
            float *img = calloc(1, bytes);
            counters_t c = {0};
            rows_seen_t r = {img, ref, 0, 0, -1};
            assert_int_equal(render_image_rows(s, acc, &rs, threads[t], bands[b], img, &c, NULL,
                                               NULL, on_rows, &r),
                             0);
            assert_int_equal(r.next, RH);
            assert_true(r.calls >= 1);
            assert_memory_equal(img, ref, bytes);
            assert_memory_equal(&c, &c0, sizeof c);
            free(img);
        }
    }
    float *img = calloc(1, bytes);
    counters_t c = {0};
    rows_seen_t r = {img, ref, 0, 0, RH / 2};
    assert_int_equal(render_image_rows(s, acc, &rs, 2, 1, img, &c, NULL, NULL, on_rows, &r), -1);
    assert_true(r.next > RH / 2);
    free(img);
    free(ref);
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
    float *img = test_render_bands(s, acc, &rs, H, &c);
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
    img = test_render_bands(s, acc, &rs, H, &c);
    assert_true(c.eye_hits > 0);
    assert_int_equal(c.shadow, 0);
    free(img);
    accel_destroy(&acc);
    scene_destroy(&s);

    /* the full scene does use them all */
    s = test_scene_all_effects(W, H);
    acc = test_commit(s, ACCEL_BVH);
    memset(&c, 0, sizeof c);
    render_settings_default(&rs);
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    img = test_render_bands(s, acc, &rs, H, &c);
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
        scene_t *s = test_scene_all_effects(W, H);
        accel_t *acc = test_commit(s, (enum accel_kind)k);
        render_settings_t rs;
        render_settings_default(&rs);
        rs.aa = AA_WHITTED;
        assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
        counters_t c = {0};
        float *img = test_render_bands(s, acc, &rs, 5, &c);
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
    scene_t *s = test_scene_all_effects(W, H);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    for (int d = 1; d <= 8; d++) {
        render_settings_t rs;
        render_settings_default(&rs);
        rs.max_depth = d;
        assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
        counters_t c = {0};
        float *img = test_render_bands(s, acc, &rs, H, &c);
        for (size_t i = 0; i < (size_t)W * H * 3; i++)
            assert_true(isfinite(img[i]));
        if (d == 1)
            assert_int_equal(c.reflected + c.refracted, 0);
        free(img);
    }
    accel_destroy(&acc);
    scene_destroy(&s);
}

/* ---- the occluder cache -----------------------------------------------------
 *
 * The scene of every effect made opaque (no refraction, so shadow rays take
 * the any-hit path and its cache), with a cone, a ring of small spheres
 * and a mesh ball (triangles) over the floor, a third light, and, when
 * inst is set, the ball and the ring made an instance. */
static scene_t *opaque_scene(bool inst)
{
    char err[256];
    scene_t *s = test_scene_all_effects(W, H);
    for (uint32_t i = 0; i < s->nmaterials; i++) {
        s->materials[i].kt = 0;
        s->materials[i].fresnel = false;
    }
    assert_true(scene_add_light(s, v3(1, -5, 3), v3(0.3, 0.3, 0.3), err, sizeof err) >= 0);
    assert_true(scene_add_cone(s, v3(-1.8, -0.6, 0), 0.4, v3(-1.8, -0.6, 1.2), 0.1, 3, err,
                               sizeof err) >= 0);
    uint32_t first[INST_KINDS] = {s->nspheres, s->ncones, s->ntris};
    for (int k = 0; k < 8; k++)
        assert_true(scene_add_sphere(s, v3(0.3 * k - 1, -1.8, 0.9 + 0.1 * (k % 3)), 0.12, 3, err,
                                     sizeof err) >= 0);
    /* a ball of 8 x 16 quads as polygons */
    const int n = 8;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 2 * n; j++) {
            vec3 q[4];
            for (int c = 0; c < 4; c++) {
                double th = 3.14159265358979 * (i + (c == 1 || c == 2)) / n;
                double ph = 3.14159265358979 * (j + (c >= 2)) / n;
                q[c] = v3(1.6 + 0.5 * sin(th) * cos(ph), -0.2 + 0.5 * sin(th) * sin(ph),
                          0.9 + 0.5 * cos(th));
            }
            assert_true(scene_add_polygon(s, q, NULL, 4, 3, err, sizeof err) >= 0);
        }
    if (inst) {
        inst_t in;
        memset(&in, 0, sizeof in);
        snprintf(in.name, sizeof in.name, "moved");
        uint32_t now[INST_KINDS] = {s->nspheres, s->ncones, s->ntris};
        for (int k = 0; k < INST_KINDS; k++) {
            in.first[k] = first[k];
            in.count[k] = now[k] - first[k];
        }
        assert_true(scene_add_inst(s, &in, err, sizeof err) >= 0);
    }
    return s;
}

/* Rows [0, H) without the occluder cache (shade_ctx_t.occ NULL: the
 * traversal alone), sampled as tile_render() does without anti-aliasing. */
static float *render_uncached(const scene_t *s, const accel_t *a, const render_settings_t *rs,
                              counters_t *c)
{
    float *rgb = calloc((size_t)W * H * 3, sizeof(float));
    assert_non_null(rgb);
    shade_ctx_t ctx = {s, a, rs, c, NULL};
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            ray_t r;
            r.o = s->camera.eye;
            r.d = camera_dir(&s->camera, W, H, x + 0.5, y + 0.5);
            r.tmin = 0;
            r.tmax = INFINITY;
            c->primary++;
            c->samples++;
            media_t m = {{0}, 0};
            vec3 l = shade_trace(&ctx, &r, 1, 1.0, &m);
            float *px = rgb + ((size_t)y * W + x) * 3;
            px[0] = (float)l.x;
            px[1] = (float)l.y;
            px[2] = (float)l.z;
        }
    return rgb;
}

/* The ray counters of a and b agree (the test counters may not). */
static void assert_rays_equal(const counters_t *a, const counters_t *b)
{
    assert_int_equal(a->primary, b->primary);
    assert_int_equal(a->eye_hits, b->eye_hits);
    assert_int_equal(a->shadow, b->shadow);
    assert_int_equal(a->reflected, b->reflected);
    assert_int_equal(a->refracted, b->refracted);
}

/* The same image and ray counts as the traversal alone, fewer tests; and
 * the test counters too do not depend on the bands or the threads. */
static void check_cache(const scene_t *s, const accel_t *acc)
{
    char err[256];
    render_settings_t rs;
    render_settings_default(&rs);
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    assert_int_equal(rs.aa, AA_NONE);
    counters_t cu = {0}, c1 = {0}, c7 = {0}, cH = {0}, ct = {0};
    float *u = render_uncached(s, acc, &rs, &cu);
    float *a = test_render_bands(s, acc, &rs, 1, &c1);
    size_t bytes = sizeof(float) * 3 * W * H;
    assert_memory_equal(u, a, bytes);
    assert_rays_equal(&cu, &c1);
    /* the cache was used: it saves traversals of blocked shadow rays */
    assert_true(counters_tests(&c1) < counters_tests(&cu));
    float *b = test_render_bands(s, acc, &rs, 7, &c7);
    float *c = test_render_bands(s, acc, &rs, H, &cH);
    float *t = calloc(1, bytes);
    assert_non_null(t);
    assert_int_equal(render_image(s, acc, &rs, 2, 3, t, &ct, NULL, NULL), 0);
    assert_memory_equal(a, b, bytes);
    assert_memory_equal(a, c, bytes);
    assert_memory_equal(a, t, bytes);
    assert_memory_equal(&c1, &c7, sizeof c1);
    assert_memory_equal(&c1, &cH, sizeof c1);
    assert_memory_equal(&c1, &ct, sizeof c1);
    free(u);
    free(a);
    free(b);
    free(c);
    free(t);
}

static void test_occluder_cache(void **state)
{
    (void)state;
    char err[256];
    for (int k = ACCEL_NONE; k <= ACCEL_BVH; k++) {
        scene_t *s = opaque_scene(false);
        accel_t *acc = test_commit(s, (enum accel_kind)k);
        assert_true(s->effects.shadows && s->effects.reflection);
        assert_false(s->effects.refraction);
        check_cache(s, acc);
        accel_destroy(&acc);
        scene_destroy(&s);
    }
    /* instances: the cached primitive is tested in its instance's space */
    scene_t *s = opaque_scene(true);
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    accel_t *shared = accel_build_shared(s, ACCEL_BVH, err, sizeof err);
    assert_non_null(shared);
    xform_t xf = xform_translate(v3(-0.4, 0.3, 0.2));
    accel_t *frame = accel_build_frame(shared, &xf, err, sizeof err);
    assert_non_null(frame);
    check_cache(s, frame);
    accel_destroy(&frame);
    accel_destroy(&shared);
    scene_destroy(&s);
}

/* A scene with refraction for the shadow rays' fast path (shade_shadow():
 * a ray that meets no transmitter is an any-hit query): the scene of
 * test_scene_all_effects() (a glass sphere, material 1) with a glass pane
 * of two triangles, a glass cone, a vertical glass plane at x = 3 (the
 * rays to the first light from most of the scene cross it, those to the
 * second do not), and opaque occluders (a ring of small red spheres, a
 * red cone, a third light). */
static scene_t *glass_scene(void)
{
    char err[256];
    scene_t *s = test_scene_all_effects(W, H);
    assert_true(scene_add_light(s, v3(1, -5, 3), v3(0.3, 0.3, 0.3), err, sizeof err) >= 0);
    assert_true(scene_add_plane(s, v3(3, 0, 0), v3(-1, 0, 0.2), 1, err, sizeof err) >= 0);
    assert_true(scene_add_cone(s, v3(-1.8, -0.6, 0), 0.4, v3(-1.8, -0.6, 1.2), 0.1, 3, err,
                               sizeof err) >= 0);
    assert_true(scene_add_cone(s, v3(0.2, -1.2, 0), 0.3, v3(0.4, -1.0, 1.0), 0.2, 1, err,
                               sizeof err) >= 0);
    for (int k = 0; k < 8; k++)
        assert_true(scene_add_sphere(s, v3(0.3 * k - 1, -1.8, 0.9 + 0.1 * (k % 3)), 0.12, 3, err,
                                     sizeof err) >= 0);
    vec3 q[4] = {v3(-0.2, -2.2, 0.3), v3(1.6, -2.0, 0.3), v3(1.6, -2.0, 1.6),
                 v3(-0.2, -2.2, 1.6)};
    assert_true(scene_add_polygon(s, q, NULL, 4, 1, err, sizeof err) >= 0);
    /* a glass roof over part of the scene and, in its plane, a larger
     * opaque one (added after: ties go to the glass): a shadow ray
     * through both meets the glass first and passes (the walk goes on
     * from beyond the plane), although the opaque roof, cached by a
     * neighbour whose ray meets it alone, is hit at the same t */
    vec3 gr[4] = {v3(-2.5, -1.5, 2.5), v3(-0.5, -1.5, 2.5), v3(-0.5, 1, 2.5), v3(-2.5, 1, 2.5)};
    vec3 orf[4] = {v3(-3.5, -2.5, 2.5), v3(0.5, -2.5, 2.5), v3(0.5, 2, 2.5), v3(-3.5, 2, 2.5)};
    assert_true(scene_add_polygon(s, gr, NULL, 4, 1, err, sizeof err) >= 0);
    assert_true(scene_add_polygon(s, orf, NULL, 4, 3, err, sizeof err) >= 0);
    return s;
}

/* Shadow rays in a scene with refraction: under the BVH a ray that meets
 * no transmitter takes the any-hit query (and the occluder cache), the
 * others the walk; the schemes without the transmitters' BVH walk every
 * ray. Pixels and ray counts must agree, in either mode, and the BVH's
 * test counters must not depend on the bands or threads. */
static void test_glass_shadows(void **state)
{
    (void)state;
    char err[256];
    scene_t *s = glass_scene();
    accel_t *bvh = test_commit(s, ACCEL_BVH);
    assert_true(s->effects.refraction && s->effects.shadows);
    accel_t *walk[2];
    walk[0] = accel_build(s, ACCEL_NONE, err, sizeof err);
    walk[1] = accel_build(s, ACCEL_SPHERES, err, sizeof err);
    assert_non_null(walk[0]);
    assert_non_null(walk[1]);

    /* the probes, on (0, 10) from y = -3 or x = 2: through the ring of
     * red spheres (hit at t = 1.08) and then the glass sphere (entered
     * at t = 2.2); through the glass plane (t = 1.6); along a line that
     * meets opaque primitives only (the red sphere at t = 0.5) */
    ray_t ring = {v3(-0.7, -3, 1.0), v3(0, 1, 0), 0, 10};
    ray_t plane = {v3(2, 0, 3), v3(1, 0, 0), 0, 10};
    ray_t red = {v3(0.9, -1.5, 0.4), v3(0, 1, 0), 0, 10};
    assert_true(accel_transmitters(bvh));
    assert_false(accel_transmitters(walk[0]));
    assert_true(accel_opaque_to(bvh, s, &ring, 1.5, NULL));
    assert_false(accel_opaque_to(bvh, s, &ring, 2.5, NULL));
    assert_true(accel_opaque_to(bvh, s, &plane, 1.5, NULL));
    assert_false(accel_opaque_to(bvh, s, &plane, 1.7, NULL));
    assert_true(accel_opaque_to(bvh, s, &red, 9.9, NULL));
    assert_false(accel_opaque_to(bvh, s, &red, 10, NULL)); /* t in (tmin, tmax) only */
    assert_false(accel_opaque_to(walk[0], s, &red, 0.5, NULL)); /* no such BVH */

    size_t bytes = sizeof(float) * 3 * W * H;
    for (int spd = 0; spd < 2; spd++) {
        render_settings_t rs;
        render_settings_default(&rs);
        rs.spd = spd;
        assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
        counters_t c1 = {0}, c7 = {0}, ct = {0};
        float *a = test_render_bands(s, bvh, &rs, 1, &c1);
        for (int k = 0; k < 2; k++) {
            counters_t cw = {0};
            float *w = test_render_bands(s, walk[k], &rs, 1, &cw);
            assert_memory_equal(a, w, bytes);
            assert_rays_equal(&cw, &c1);
            free(w);
        }
        float *b = test_render_bands(s, bvh, &rs, 7, &c7);
        float *t = calloc(1, bytes);
        assert_non_null(t);
        assert_int_equal(render_image(s, bvh, &rs, 2, 3, t, &ct, NULL, NULL), 0);
        assert_memory_equal(a, b, bytes);
        assert_memory_equal(a, t, bytes);
        assert_memory_equal(&c1, &c7, sizeof c1);
        assert_memory_equal(&c1, &ct, sizeof c1);
        free(a);
        free(b);
        free(t);
    }
    accel_destroy(&walk[0]);
    accel_destroy(&walk[1]);
    accel_destroy(&bvh);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_band_and_thread_independence),
        cmocka_unit_test(test_rows_in_order),
        cmocka_unit_test(test_only_effects_called_for),
        cmocka_unit_test(test_schemes_identical),
        cmocka_unit_test(test_finite_and_depth_limited),
        cmocka_unit_test(test_occluder_cache),
        cmocka_unit_test(test_glass_shadows),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
