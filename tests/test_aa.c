/*
 * test_aa.c - the adaptive sampler (--aa adaptive): the same bits for any
 * band height and thread count, every sample counted once, a pixel whose
 * samples agree never refined, and thin features found by the minimum
 * pattern where Whitted's corners miss them.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <math.h>

#include "render/render.h"
#include "scene/scene.h"
#include "scene/texture.h"
#include "support/commit.h"
#include "support/scenes.h"

enum { W = 48, H = 36 };

/* Settings for the adaptive sampler at tolerance tol, resolved for s. */
static render_settings_t adaptive(const scene_t *s, double tol)
{
    render_settings_t rs;
    render_settings_default(&rs);
    assert_int_equal(render_parse_aa(&rs, "adaptive"), 0);
    rs.aa_tolerance = tol;
    char err[256];
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    return rs;
}

/* Samples spent on each pixel (the bench's view, channel 0). */
static int *samples_of(const scene_t *s, const accel_t *a, render_settings_t rs)
{
    rs.debug = DEBUG_SAMPLES;
    counters_t c = {0};
    float *img = test_render_bands(s, a, &rs, rs.height, &c);
    int *n = malloc(sizeof(int) * (size_t)rs.width * (size_t)rs.height);
    assert_non_null(n);
    for (int i = 0; i < rs.width * rs.height; i++)
        n[i] = (int)img[3 * i];
    free(img);
    return n;
}

/* A flat-shaded material: colour times the scene's ambient, nothing else. */
static material_t flat(vec3 color)
{
    material_t m = material_default();
    m.color = color;
    m.ka = 1;
    m.kd = 0;
    return m;
}

/* An empty W x H scene seen from (0, -d, 0) towards the origin (z up) with
 * vertical field of view fov degrees, white ambient light. */
static scene_t *scene_facing(double d, double fov, vec3 background)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    s->camera.eye = v3(0, -d, 0);
    s->camera.look_at = v3(0, 0, 0);
    s->camera.up = v3(0, 0, 1);
    s->camera.fov = fov;
    s->camera.width = W;
    s->camera.height = H;
    s->background = background;
    s->ambient = v3(1, 1, 1);
    return s;
}

/* ---- the same bits for any band split ------------------------------------ */

/* Band heights 1, 2, 7 and H, and 1 and 2 threads, give the same image
 * and the same counters, with a minimum pattern of 2 samples (tolerance
 * 0.1) and of 4 (0.01); the counters hold every sample once. */
static void test_bands_and_threads(void **state)
{
    (void)state;
    scene_t *s = test_scene_all_effects(W, H);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    const double tols[] = {0.1, 0.01};
    const size_t bytes = sizeof(float) * 3 * W * H;
    for (size_t t = 0; t < sizeof tols / sizeof tols[0]; t++) {
        render_settings_t rs = adaptive(s, tols[t]);
        counters_t cH = {0};
        float *ref = test_render_bands(s, acc, &rs, H, &cH);
        const int bands[] = {1, 2, 7};
        for (size_t b = 0; b < sizeof bands / sizeof bands[0]; b++) {
            counters_t c = {0};
            float *img = test_render_bands(s, acc, &rs, bands[b], &c);
            assert_memory_equal(ref, img, bytes);
            assert_memory_equal(&cH, &c, sizeof c);
            free(img);
        }
        for (int threads = 1; threads <= 2; threads++) {
            counters_t c = {0};
            float *img = calloc(1, bytes);
            assert_non_null(img);
            assert_int_equal(render_image(s, acc, &rs, threads, threads == 2 ? 3 : 0, img, &c,
                                          NULL, NULL),
                             0);
            assert_memory_equal(ref, img, bytes);
            assert_memory_equal(&cH, &c, sizeof c);
            free(img);
        }
        /* every sample counted once: the per-pixel counts add up to it */
        int *n = samples_of(s, acc, rs);
        uint64_t sum = 0;
        int n0 = tols[t] < 0.05 ? 4 : 2, refined = 0;
        for (int i = 0; i < W * H; i++) {
            assert_true(n[i] >= n0 && n[i] <= 256);
            refined += n[i] > n0;
            sum += (uint64_t)n[i];
        }
        assert_int_equal(cH.samples, sum);
        assert_int_equal(cH.primary, sum);
        assert_true(refined > 0 && refined < W * H); /* adaptive, not uniform */
        free(n);
        free(ref);
    }
    accel_destroy(&acc);
    scene_destroy(&s);
}

/* ---- agreeing samples ----------------------------------------------------- */

/* An empty scene: every sample is the background, so no pixel is refined,
 * even at tolerance 0. */
static void test_background_never_refined(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    s->camera.width = W;
    s->camera.height = H;
    s->background = v3(0.3, 0.5, 0.7);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    const double tols[] = {0, 0.02, 0.1};
    for (size_t t = 0; t < sizeof tols / sizeof tols[0]; t++) {
        render_settings_t rs = adaptive(s, tols[t]);
        int *n = samples_of(s, acc, rs);
        for (int i = 0; i < W * H; i++)
            assert_int_equal(n[i], tols[t] < 0.05 ? 4 : 2);
        free(n);
    }
    accel_destroy(&acc);
    scene_destroy(&s);
}

/* Which side of the silhouette of a sphere of angular radius tan_a (on
 * the view axis) the image-plane square of pixel (x, y) lies: 1 wholly
 * inside, -1 wholly outside, 0 across it. */
static int side_of(const camera_t *cam, int x, int y, double tan_a)
{
    double aspect = (double)cam->width / cam->height;
    double xa = (2.0 * x / cam->width - 1) * cam->tan_half * aspect;
    double xb = (2.0 * (x + 1) / cam->width - 1) * cam->tan_half * aspect;
    double ya = (1 - 2.0 * y / cam->height) * cam->tan_half;
    double yb = (1 - 2.0 * (y + 1) / cam->height) * cam->tan_half;
    double far = fmax(xa * xa, xb * xb) + fmax(ya * ya, yb * yb);
    double nx = xa <= 0 && xb >= 0 ? 0 : fmin(xa * xa, xb * xb);
    double ny = yb <= 0 && ya >= 0 ? 0 : fmin(ya * ya, yb * yb);
    double r2 = tan_a * tan_a, margin = 1e-9;
    if (far < r2 * (1 - margin))
        return 1;
    if (nx + ny > r2 * (1 + margin))
        return -1;
    return 0;
}

/* A flat-coloured sphere on a flat background: a pixel that lies wholly on
 * one side of the silhouette, with its left and right neighbours on the
 * same side, has samples that agree exactly and keeps its minimum pattern;
 * the silhouette itself is refined. */
static void test_agreeing_pixels_never_refined(void **state)
{
    (void)state;
    char err[256];
    const double d = 5, r = 1.4;
    scene_t *s = scene_facing(d, 40, v3(0.1, 0.2, 0.4));
    material_t m = flat(v3(0.8, 0.3, 0.2));
    int mi = scene_add_material(s, &m, err, sizeof err);
    assert_true(scene_add_sphere(s, v3(0, 0, 0), r, (uint32_t)mi, err, sizeof err) >= 0);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    double tan_a = r / sqrt(d * d - r * r);
    const double tols[] = {0, 0.01, 0.1};
    for (size_t t = 0; t < sizeof tols / sizeof tols[0]; t++) {
        render_settings_t rs = adaptive(s, tols[t]);
        int n0 = tols[t] < 0.05 ? 4 : 2;
        int *n = samples_of(s, acc, rs);
        int pure = 0, across = 0, across_refined = 0;
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++) {
                int side = side_of(&s->camera, x, y, tan_a);
                bool same = side != 0;
                if (x > 0)
                    same = same && side_of(&s->camera, x - 1, y, tan_a) == side;
                if (x + 1 < W)
                    same = same && side_of(&s->camera, x + 1, y, tan_a) == side;
                if (same) {
                    if (n[y * W + x] != n0)
                        fail_msg("tolerance %g: pixel %d,%d agrees with its row but took %d "
                                 "samples",
                                 tols[t], x, y, n[y * W + x]);
                    pure++;
                }
                if (side == 0) {
                    across++;
                    across_refined += n[y * W + x] > n0;
                }
            }
        assert_true(pure > W * H / 2);
        assert_true(across > 0);
        /* most of the silhouette is found by the minimum pattern itself */
        assert_true(across_refined * 10 >= across * 9);
        free(n);
    }
    accel_destroy(&acc);
    scene_destroy(&s);
}

/* ---- a one-texel line ----------------------------------------------------- */

/* A black quad filling the view, flat-shaded, textured with `texels`
 * texels across of which texel k is white (nearest filter): texel i
 * covers pixel columns [i w / texels, (i + 1) w / texels), a vertical line
 * down the whole image. */
static scene_t *scene_line(int texels, int k)
{
    char err[256];
    const double d = 4;
    scene_t *s = scene_facing(d, 30, v3(0, 0, 0));
    texture_t *t = calloc(1, sizeof *t);
    assert_non_null(t);
    t->kind = TEX_IMAGE;
    t->filter = TEX_NEAREST;
    t->su = t->sv = 1;
    t->w = texels;
    t->h = 1;
    t->texels = calloc((size_t)texels * 3, sizeof(float));
    assert_non_null(t->texels);
    t->texels[3 * k] = t->texels[3 * k + 1] = t->texels[3 * k + 2] = 1;
    material_t m = flat(v3(1, 1, 1));
    m.texture = scene_add_texture(s, t, err, sizeof err);
    assert_true(m.texture >= 0);
    int mi = scene_add_material(s, &m, err, sizeof err);
    assert_true(mi >= 0);
    /* the quad's left and right edges are the image's (x = +-X at y = 0) */
    double th = tan(30 * 3.14159265358979323846 / 360.0);
    double hx = d * th * W / H, hz = 2 * d * th;
    vec2 uv0 = {0, 0}, uv1 = {1, 0}, uv2 = {1, 1}, uv3 = {0, 1};
    int v0 = scene_add_vertex(s, v3(-hx, 0, hz), NULL, &uv0, err, sizeof err);
    int v1 = scene_add_vertex(s, v3(hx, 0, hz), NULL, &uv1, err, sizeof err);
    int v2 = scene_add_vertex(s, v3(hx, 0, -hz), NULL, &uv2, err, sizeof err);
    int v3i = scene_add_vertex(s, v3(-hx, 0, -hz), NULL, &uv3, err, sizeof err);
    assert_true(v0 >= 0 && v1 >= 0 && v2 >= 0 && v3i >= 0);
    assert_true(scene_add_tri(s, (uint32_t)v0, (uint32_t)v1, (uint32_t)v2, (uint32_t)mi, err,
                              sizeof err) >= 0);
    assert_true(scene_add_tri(s, (uint32_t)v0, (uint32_t)v2, (uint32_t)v3i, (uint32_t)mi, err,
                              sizeof err) >= 0);
    return s;
}

/* Checks that the line covering pixel columns [a, b) is found in every
 * row: each pixel it crosses is refined past the minimum pattern n0 and
 * holds its coverage within eps, and every other pixel is black. */
static void expect_line(const float *img, const int *n, int n0, double a, double b, double eps)
{
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double cover = fmax(0, fmin(b, x + 1.0) - fmax(a, (double)x));
            double v = img[3 * ((size_t)y * W + x)];
            if (cover > 0 && n[y * W + x] <= n0)
                fail_msg("row %d: pixel %d (coverage %.2f) kept %d samples", y, x, cover,
                         n[y * W + x]);
            if (fabs(v - cover) > eps)
                fail_msg("row %d: pixel %d is %.3f, its coverage %.3f", y, x, v, cover);
        }
}

/* A line 0.6 pixel wide, between two columns of pixel corners: Whitted's
 * corners never see it; the adaptive sampler's 4-sample minimum pattern
 * (one sample in each quarter-wide column) always does, in every row. A
 * line 1.2 pixels wide across a pixel boundary is found by the 2-sample
 * pattern of a coarse tolerance. */
static void test_one_texel_line(void **state)
{
    (void)state;
    /* 80 texels across 48 pixels: 0.6 px each; texel 42 covers [25.2, 25.8) */
    scene_t *s = scene_line(80, 42);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    render_settings_t rs = adaptive(s, 0.01);
    counters_t c = {0};
    float *img = test_render_bands(s, acc, &rs, 5, &c);
    int *n = samples_of(s, acc, rs);
    expect_line(img, n, 4, 25.2, 25.8, 0.02);
    free(img);
    free(n);

    render_settings_t wh;
    render_settings_default(&wh);
    wh.aa = AA_WHITTED;
    char err[256];
    assert_int_equal(render_settings_resolve(&wh, s, err, sizeof err), 0);
    img = test_render_bands(s, acc, &wh, 5, &c);
    for (int i = 0; i < W * H * 3; i++)
        assert_true(img[i] == 0); /* the corners are all black: nothing subdivides */
    free(img);
    accel_destroy(&acc);
    scene_destroy(&s);

    /* 40 texels: 1.2 px each; texel 21 covers [25.2, 26.4) */
    s = scene_line(40, 21);
    acc = test_commit(s, ACCEL_BVH);
    rs = adaptive(s, 0.1);
    img = test_render_bands(s, acc, &rs, 3, &c);
    n = samples_of(s, acc, rs);
    expect_line(img, n, 2, 25.2, 26.4, 0.15);
    free(img);
    free(n);
    accel_destroy(&acc);
    scene_destroy(&s);
}

/* A lower tolerance comes closer to a 16 x 16 grid, and the adaptive
 * sampler is closer than one sample per pixel. */
static void test_tolerance_orders_error(void **state)
{
    (void)state;
    scene_t *s = test_scene_all_effects(W, H);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    render_settings_t ref;
    render_settings_default(&ref);
    assert_int_equal(render_parse_aa(&ref, "grid:16"), 0);
    char err[256];
    assert_int_equal(render_settings_resolve(&ref, s, err, sizeof err), 0);
    counters_t c = {0};
    float *want = test_render_bands(s, acc, &ref, H, &c);
    render_settings_t none;
    render_settings_default(&none);
    assert_int_equal(render_settings_resolve(&none, s, err, sizeof err), 0);
    const double tols[] = {-1 /* none */, 0.1, 0.02, 0.004};
    double last = INFINITY;
    for (size_t t = 0; t < sizeof tols / sizeof tols[0]; t++) {
        render_settings_t rs = tols[t] < 0 ? none : adaptive(s, tols[t]);
        float *img = test_render_bands(s, acc, &rs, H, &c);
        double sum = 0;
        for (int i = 0; i < W * H * 3; i++) {
            double e = fmin(1, fmax(0, img[i])) - fmin(1, fmax(0, want[i]));
            sum += e * e;
        }
        double rmse = sqrt(sum / (W * H * 3));
        if (!(rmse < last))
            fail_msg("tolerance %g: RMSE %g, not below %g", tols[t], rmse, last);
        last = rmse;
        free(img);
    }
    free(want);
    accel_destroy(&acc);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bands_and_threads),
        cmocka_unit_test(test_background_never_refined),
        cmocka_unit_test(test_agreeing_pixels_never_refined),
        cmocka_unit_test(test_one_texel_line),
        cmocka_unit_test(test_tolerance_orders_error),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
