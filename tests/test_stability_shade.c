/*
 * test_stability_shade.c - numerical stability of shading: glass at
 * grazing angles, total internal reflection, facing mirrors, degenerate
 * input, primitive order. Each test says what naive code does.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "render/render.h"
#include "scene/scene.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static int add_mat(scene_t *s, material_t m)
{
    char err[128];
    int i = scene_add_material(s, &m, err, sizeof err);
    assert_true(i >= 0);
    return i;
}

/* Renders the committed scene s over a BVH built for the call. */
static float *render(scene_t *s, render_settings_t *rs, counters_t *c)
{
    char err[256];
    assert_int_equal(render_settings_resolve(rs, s, err, sizeof err), 0);
    float *rgb = calloc((size_t)rs->width * rs->height * 3, sizeof(float));
    assert_non_null(rgb);
    memset(c, 0, sizeof *c);
    accel_t *a = accel_build(s, ACCEL_BVH, err, sizeof err);
    assert_non_null(a);
    assert_int_equal(tile_render(s, a, rs, 0, rs->height, rgb, c), 0);
    accel_destroy(&a);
    return rgb;
}

static void camera(scene_t *s, vec3 eye, vec3 at, int w, int h, double fov)
{
    s->camera.eye = eye;
    s->camera.look_at = at;
    s->camera.up = v3(0, 0, 1);
    if (fabs(v3_norm(v3_sub(at, eye)).z) > 0.99)
        s->camera.up = v3(0, 1, 0);
    s->camera.width = w;
    s->camera.height = h;
    s->camera.fov = fov;
}

/* Naive code offsets refracted rays by a fixed epsilon along the ray or
 * tests "inside" with the shading normal; at grazing angles the ray then
 * re-hits the entry surface, or sees its exit as total internal
 * reflection. Pass: for eye rays over the whole disc of a glass sphere,
 * down to the silhouette, no TIR at all, and every hit enters and leaves
 * exactly once (refracted == 2 * eye hits), every pixel finite. */
static void test_glass_sphere_grazing(void **state)
{
    (void)state;
    char err[256];
    for (int scale = -3; scale <= 6; scale += 3) {
        double k = pow(10, scale);
        scene_t *s = scene_new();
        camera(s, v3(0, -10 * k, 0), v3(0, 0, 0), 201, 201, 12);
        material_t g = material_default();
        g.kd = 0;
        g.ka = 0;
        g.kt = 1;
        g.ior = 1.5;
        int mg = add_mat(s, g);
        assert_true(scene_add_sphere(s, v3(0, 0, 0), k, (uint32_t)mg, err, sizeof err) >= 0);
        s->background = v3(0.5, 0.5, 0.5);
        assert_int_equal(scene_commit(s, err, sizeof err), 0);
        render_settings_t rs;
        render_settings_default(&rs);
        rs.max_depth = 3;
        counters_t c;
        float *img = render(s, &rs, &c);
        assert_true(c.eye_hits > 20000); /* the sphere fills most of the frame */
        assert_true(c.eye_hits < 201 * 201);
        assert_int_equal(c.tir, 0);
        assert_int_equal(c.refracted, 2 * c.eye_hits);
        for (size_t i = 0; i < 201 * 201 * 3; i++) {
            assert_true(isfinite(img[i]));
            /* lossless glass in front of a uniform background shows it */
            assert_true(fabs(img[i] - 0.5f) < 1e-6f);
        }
        free(img);
        scene_destroy(&s);
    }
}

/* A glass cube made of 12 triangles, entered through the top at 45
 * degrees: inside, the ray meets a side face at 61.9 degrees, past the
 * critical angle of 41.8 degrees. Naive code without the TIR check takes
 * the sqrt of a negative and returns NaN. Pass: TIR happens (counted) and
 * the pixel is finite. */
static void test_glass_cube_tir(void **state)
{
    (void)state;
    char err[256];
    scene_t *s = scene_new();
    camera(s, v3(-2, 0.1, 3), v3(0, 0.1, 1), 1, 1, 1);
    material_t g = material_default();
    g.kd = 0;
    g.ka = 0;
    g.kt = 1;
    g.ior = 1.5;
    g.fresnel = true;
    int mg = add_mat(s, g);
    static const double p[8][3] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1},
                                   {-1, -1, 1},  {1, -1, 1},  {1, 1, 1},  {-1, 1, 1}};
    static const int f[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                                 {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
    for (int i = 0; i < 8; i++)
        assert_true(scene_add_vertex(s, v3(p[i][0], p[i][1], p[i][2]), NULL, NULL, err,
                                     sizeof err) >= 0);
    for (int i = 0; i < 12; i++)
        assert_true(scene_add_tri(s, (uint32_t)f[i][0], (uint32_t)f[i][1], (uint32_t)f[i][2],
                                  (uint32_t)mg, err, sizeof err) >= 0);
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    render_settings_t rs;
    render_settings_default(&rs);
    rs.max_depth = 3;
    counters_t c;
    float *img = render(s, &rs, &c);
    assert_int_equal(c.eye_hits, 1);
    assert_true(c.tir >= 1);
    for (int i = 0; i < 3; i++)
        assert_true(isfinite(img[i]));
    free(img);
    scene_destroy(&s);
}

/* Two facing mirrors, eye between them looking at one along the normal.
 * Each hit adds the mirror's ambient term e and reflects with weight r, so
 * the radiance is the geometric sum e (1 - r^D) / (1 - r) for depth limit
 * D. Naive code without a depth limit recurses forever; with a fixed
 * epsilon at large scale the reflected ray re-hits its own mirror. */
static void test_facing_mirrors(void **state)
{
    (void)state;
    char err[256];
    const double scales[] = {1e-3, 1, 1e6};
    for (size_t si = 0; si < 3; si++) {
        double k = scales[si];
        for (int depth = 1; depth <= 12; depth++) {
            scene_t *s = scene_new();
            camera(s, v3(0, 0, 0), v3(0, 0, k), 1, 1, 10);
            s->ambient = v3(1, 1, 1);
            material_t m = material_default();
            m.color = v3(1, 1, 1);
            m.ka = 0.25;
            m.kd = 0;
            m.kr = 0.5;
            int mi = add_mat(s, m);
            assert_true(scene_add_plane(s, v3(0, 0, k), v3(0, 0, -1), (uint32_t)mi, err,
                                        sizeof err) >= 0);
            assert_true(scene_add_plane(s, v3(0, 0, -k), v3(0, 0, 1), (uint32_t)mi, err,
                                        sizeof err) >= 0);
            assert_int_equal(scene_commit(s, err, sizeof err), 0);
            render_settings_t rs;
            render_settings_default(&rs);
            rs.max_depth = depth;
            counters_t c;
            float *img = render(s, &rs, &c);
            double expect = 0.25 * (1 - pow(0.5, depth)) / (1 - 0.5);
            assert_true(fabs(img[0] - expect) < 1e-6);
            assert_int_equal(c.reflected, (uint64_t)(depth - 1));
            free(img);
            scene_destroy(&s);
        }
    }
}

/* Degenerate and unnormalised input: zero-area and needle triangles, vertex
 * normals of any length (and opposite to the face), a plane seen exactly
 * edge-on, a tiny sphere, a cone with a point apex, the camera on a
 * surface. Naive code divides by zero lengths and writes NaN pixels.
 * Pass: every pixel of every AA mode is finite. */
static void test_degenerate_scene_finite(void **state)
{
    (void)state;
    char err[256];
    scene_t *s = scene_new();
    camera(s, v3(0, -5, 0), v3(0, 0, 0), 64, 48, 60);
    material_t m = material_default();
    m.ks = 0.5;
    m.shininess = 20;
    m.kr = 0.3;
    int mi = add_mat(s, m);
    material_t g = m;
    g.kt = 0.7;
    g.ior = 1.33;
    g.fresnel = true;
    int mg = add_mat(s, g);
    vec3 nz = v3(0, 0, 0), nl = v3(0, 0, 7), nopp = v3(0, 3, 0);
    int a = scene_add_vertex(s, v3(-1, 0, -1), &nl, NULL, err, sizeof err);
    int b = scene_add_vertex(s, v3(1, 0, -1), &nopp, NULL, err, sizeof err);
    int c = scene_add_vertex(s, v3(0, 0, 1), &nl, NULL, err, sizeof err);
    int d = scene_add_vertex(s, v3(0.5, 0, 0), &nz, NULL, err, sizeof err);
    int e = scene_add_vertex(s, v3(0.5, 0, 0), NULL, NULL, err, sizeof err);
    int f = scene_add_vertex(s, v3(2, 0, 2), NULL, NULL, err, sizeof err);
    int n1 = scene_add_vertex(s, v3(-2, 0.5, 0), NULL, NULL, err, sizeof err);
    int n2 = scene_add_vertex(s, v3(2, 0.5, 1e-12), NULL, NULL, err, sizeof err);
    int n3 = scene_add_vertex(s, v3(2, 0.5, 0), NULL, NULL, err, sizeof err);
    assert_true(a >= 0 && b >= 0 && c >= 0 && d >= 0 && e >= 0 && f >= 0);
    scene_add_tri(s, (uint32_t)a, (uint32_t)b, (uint32_t)c, (uint32_t)mg, err, sizeof err);
    scene_add_tri(s, (uint32_t)d, (uint32_t)e, (uint32_t)f, (uint32_t)mi, err, sizeof err);
    scene_add_tri(s, (uint32_t)d, (uint32_t)d, (uint32_t)d, (uint32_t)mi, err, sizeof err);
    scene_add_tri(s, (uint32_t)n1, (uint32_t)n2, (uint32_t)n3, (uint32_t)mi, err, sizeof err);
    scene_add_plane(s, v3(0, 0, 0), v3(0, 0, 1e-30), (uint32_t)mi, err, sizeof err);
    scene_add_plane(s, v3(0, 0, 0), v3(1, 0, 0), (uint32_t)mg, err, sizeof err);
    scene_add_sphere(s, v3(0.2, -1, 0.2), 1e-9, (uint32_t)mg, err, sizeof err);
    scene_add_sphere(s, v3(-0.5, -1, 0.3), 0.3, (uint32_t)mg, err, sizeof err);
    scene_add_cone(s, v3(1, -1, -1), 0.5, v3(1, -1, 0.5), 0, (uint32_t)mg, err, sizeof err);
    scene_add_light(s, v3(0, -5, 0), v3(1, 1, 1), err, sizeof err);
    scene_add_light(s, v3(0, 0, 0), v3(1, 1, 1), err, sizeof err); /* on two surfaces */
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    const char *modes[] = {"none", "whitted", "grid:2"};
    for (int k = 0; k < 3; k++) {
        render_settings_t rs;
        render_settings_default(&rs);
        assert_int_equal(render_parse_aa(&rs, modes[k]), 0);
        rs.max_depth = 8;
        counters_t cnt;
        float *img = render(s, &rs, &cnt);
        for (size_t i = 0; i < 64 * 48 * 3; i++)
            assert_true(isfinite(img[i]));
        free(img);
    }
    scene_destroy(&s);
}

/* SAH builders that break ties by input order produce different trees,
 * and order-dependent tie-breaks between equal t then pick different
 * primitives. Pass: the same scene with its spheres and triangles added
 * in reverse order gives the same image, bit for bit. */
static scene_t *grid_scene(int reverse)
{
    char err[256];
    scene_t *s = scene_new();
    camera(s, v3(0, -12, 6), v3(0, 0, 0), 64, 48, 50);
    material_t m = material_default();
    m.kr = 0.3;
    m.ks = 0.4;
    m.shininess = 30;
    int mi = add_mat(s, m);
    enum { N = 7 };
    for (int k = 0; k < N * N; k++) {
        int i = reverse ? N * N - 1 - k : k;
        double x = (i % N) - N / 2, y = (i / N) - N / 2;
        scene_add_sphere(s, v3(x, y, 0.5), 0.45, (uint32_t)mi, err, sizeof err);
    }
    for (int k = 0; k < N * N; k++) {
        int i = reverse ? N * N - 1 - k : k;
        double x = (i % N) - N / 2, y = (i / N) - N / 2;
        int a = scene_add_vertex(s, v3(x - 0.5, y - 0.5, 0), NULL, NULL, err, sizeof err);
        int b = scene_add_vertex(s, v3(x + 0.5, y - 0.5, 0), NULL, NULL, err, sizeof err);
        int c = scene_add_vertex(s, v3(x + 0.5, y + 0.5, 0), NULL, NULL, err, sizeof err);
        int d = scene_add_vertex(s, v3(x - 0.5, y + 0.5, 0), NULL, NULL, err, sizeof err);
        scene_add_tri(s, (uint32_t)a, (uint32_t)b, (uint32_t)c, (uint32_t)mi, err, sizeof err);
        scene_add_tri(s, (uint32_t)a, (uint32_t)c, (uint32_t)d, (uint32_t)mi, err, sizeof err);
    }
    scene_add_light(s, v3(5, -5, 10), v3(1, 1, 1), err, sizeof err);
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    return s;
}

static void test_primitive_order(void **state)
{
    (void)state;
    scene_t *a = grid_scene(0), *b = grid_scene(1);
    render_settings_t ra, rb;
    render_settings_default(&ra);
    render_settings_default(&rb);
    counters_t ca, cb;
    float *ia = render(a, &ra, &ca);
    float *ib = render(b, &rb, &cb);
    assert_memory_equal(ia, ib, sizeof(float) * 64 * 48 * 3);
    assert_int_equal(ca.shadow, cb.shadow);
    assert_int_equal(ca.reflected, cb.reflected);
    free(ia);
    free(ib);
    scene_destroy(&a);
    scene_destroy(&b);
}


/* A smooth-shaded low-polygon sphere (8 to 24 segments) lit from the side.
 * Naive code starts shadow rays on the flat facet: where the interpolated
 * normal faces the light but the facet does not, the ray runs into the
 * mesh and the pixel is black, a faceted band along the terminator (here
 * up to cos 0.32 with 8 segments). Pass: no pixel whose shading normal
 * faces the light by cos > 0.01 is darker than half its unshadowed
 * diffuse value. */
static void test_terminator(void **state)
{
    (void)state;
    char err[256];
    enum { R = 160 };
    for (int seg = 8; seg <= 24; seg += 8) {
        scene_t *s = scene_new();
        camera(s, v3(0, -6, 0), v3(0, 0, 0), R, R, 25);
        s->ambient = v3(0, 0, 0);
        material_t m = material_default();
        m.ka = 0;
        m.kd = 1;
        int mi = add_mat(s, m);
        int rings = seg / 2;
        for (int j = 0; j <= rings; j++)
            for (int i = 0; i <= seg; i++) {
                double th = M_PI * j / rings, ph = 2 * M_PI * i / seg;
                vec3 p = v3(sin(th) * cos(ph), sin(th) * sin(ph), cos(th));
                assert_true(scene_add_vertex(s, p, &p, NULL, err, sizeof err) >= 0);
            }
        for (int j = 0; j < rings; j++)
            for (int i = 0; i < seg; i++) {
                uint32_t a = (uint32_t)(j * (seg + 1) + i), b = a + 1, c = a + (uint32_t)seg + 1,
                         d = c + 1;
                scene_add_tri(s, a, c, b, (uint32_t)mi, err, sizeof err);
                scene_add_tri(s, b, c, d, (uint32_t)mi, err, sizeof err);
            }
        vec3 L = v3_norm(v3(1, -0.35, 0.2));
        scene_add_light(s, v3_scale(L, 1e4), v3(1, 1, 1), err, sizeof err);
        assert_int_equal(scene_commit(s, err, sizeof err), 0);
        render_settings_t rs;
        render_settings_default(&rs);
        counters_t c;
        float *img = render(s, &rs, &c);
        rs.debug = DEBUG_NORMALS;
        float *nrm = render(s, &rs, &c);
        int lit = 0, dark = 0;
        for (int i = 0; i < R * R; i++) {
            vec3 n = v3(nrm[i * 3] * 2 - 1, nrm[i * 3 + 1] * 2 - 1, nrm[i * 3 + 2] * 2 - 1);
            if (img[i * 3] == 0 && v3_len(n) < 0.5)
                continue; /* background */
            double e = v3_dot(v3_norm(n), L);
            if (e > 0.01) {
                lit++;
                if (img[i * 3] < 0.5 * e)
                    dark++;
            }
        }
        assert_true(lit > 5000);
        assert_int_equal(dark, 0);
        free(img);
        free(nrm);
        scene_destroy(&s);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_glass_sphere_grazing),
        cmocka_unit_test(test_glass_cube_tir),
        cmocka_unit_test(test_facing_mirrors),
        cmocka_unit_test(test_degenerate_scene_finite),
        cmocka_unit_test(test_primitive_order),
        cmocka_unit_test(test_terminator),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
