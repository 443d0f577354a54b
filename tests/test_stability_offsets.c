/*
 * test_stability_offsets.c - shadow acne on primitives much larger than
 * the part of them in view: one primitive scaled against the others, which
 * test_stability_geom (whole scenes scaled) never does.
 *
 * A hit point's rounding error is set by the numbers it was computed from:
 * a point near the origin on a sphere of radius 1e7 comes from the centre
 * and the radius and is off by about ulp(1e7) = 2e-9, whatever its own
 * size. An offset relative to the point's own coordinates (2^-40 |p|, the
 * old ray_offset) is a thousand times too small there: a floor modelled as
 * a huge sphere or a huge polygon is covered with speckles (shadow acne).
 * Offsets from the error bound of each primitive (ray.h, geom_surface())
 * and kernels that never report a hit within their own rounding of t = 0
 * remove it. With the code before them (71fd2a7: the relative offset, no
 * t bound in the kernels) all six tests fail; docs/rendering.md, "Offsets
 * from error bounds", has the counts, also with only one of the two parts.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "base/ray.h"
#include "render/render.h"
#include "scene/geom.h"
#include "scene/scene.h"
#include "support/commit.h"
#include "support/rng.h"

/* ---- floors in rendered images ------------------------------------------ */

enum { W = 160, H = 120 };

/* The floor's height (not 0: a floor at z = 0 has every z exact). */
#define FLOOR_Z (-0.3)

/* A diffuse floor under two lights, camera 3 units above it, looking down
 * at 40 degrees; the floor itself is added by the caller. */
static scene_t *floor_scene(void)
{
    char err[256];
    scene_t *s = scene_new();
    assert_non_null(s);
    s->camera.eye = v3(0.2, -3, FLOOR_Z + 3);
    s->camera.look_at = v3(0.2, 0.6, FLOOR_Z);
    s->camera.up = v3(0, 0, 1);
    s->camera.width = W;
    s->camera.height = H;
    s->camera.fov = 50;
    s->ambient = v3(1, 1, 1);
    s->background = v3(0, 0, 0);
    material_t m = material_default();
    m.ka = 0.1;
    m.kd = 0.9;
    assert_int_equal(scene_add_material(s, &m, err, sizeof err), 0);
    /* one light high, one low (its shadow rays leave the floor at 25
     * degrees: the shear of the triangle test mixes in the floor's extent) */
    assert_true(scene_add_light(s, v3(1.5, 1, FLOOR_Z + 4), v3(0.45, 0.45, 0.45), err, sizeof err) >= 0);
    assert_true(scene_add_light(s, v3(-6, 3, FLOOR_Z + 3), v3(0.4, 0.4, 0.4), err, sizeof err) >= 0);
    return s;
}

static float *render_floor(scene_t *s)
{
    char err[256];
    accel_t *a = test_commit(s, ACCEL_BVH);
    render_settings_t rs;
    render_settings_default(&rs);
    assert_int_equal(render_settings_resolve(&rs, s, err, sizeof err), 0);
    float *rgb = calloc((size_t)W * H * 3, sizeof(float));
    assert_non_null(rgb);
    counters_t c;
    memset(&c, 0, sizeof c);
    assert_int_equal(tile_render(s, a, &rs, 0, H, rgb, &c), 0);
    accel_destroy(&a);
    scene_destroy(&s);
    return rgb;
}

/* The reference: the same floor as an infinite plane. */
static float *plane_floor(void)
{
    char err[256];
    scene_t *s = floor_scene();
    assert_true(scene_add_plane(s, v3(0, 0, FLOOR_Z), v3(0, 0, 1), 0, err, sizeof err) >= 0);
    return render_floor(s);
}

static double clamp01(double x) { return x < 0 ? 0 : x > 1 ? 1 : x; }

/* Compares img with the plane floor ref: the pixels darker by more than
 * a third of the weaker light's smallest diffuse term in view (so: a light
 * lost to a shadow) and the PSNR in dB over [0, 1]. */
static void compare(const float *img, const float *ref, long *dark, double *psnr)
{
    double se = 0;
    *dark = 0;
    for (int i = 0; i < W * H; i++) {
        for (int k = 0; k < 3; k++) {
            double e = clamp01(img[i * 3 + k]) - clamp01(ref[i * 3 + k]);
            se += e * e;
        }
        if (img[i * 3] < ref[i * 3] - 0.03)
            (*dark)++;
    }
    double mse = se / (3.0 * W * H);
    *psnr = mse > 0 ? 10 * log10(1 / mse) : INFINITY;
}

/* Every pixel of the reference sees the floor lit by both lights (it is
 * all there is): darker than ambient + 0.03 would mean a bad reference. */
static void check_reference(const float *ref)
{
    for (int i = 0; i < W * H; i++)
        assert_true(ref[i * 3] > 0.1 + 0.03);
}

/* A floor sphere of radius R (1e3 .. 1e9) touching the floor plane under
 * the camera. With the old offset 9% (R = 1e5) to most (R = 1e9) of the
 * pixels were speckles. Pass: no floor pixel loses a light, and the image
 * is within 35 dB of the plane floor (the curvature in view, a drop of
 * R - sqrt(R^2 - 5^2) < 0.013 at R = 1e3, is negligible). */
static void test_floor_sphere(void **state)
{
    (void)state;
    char err[256];
    float *ref = plane_floor();
    check_reference(ref);
    int bad = 0; /* all sizes are rendered and reported, then judged */
    for (double R = 1e3; R <= 1e9; R *= 100) {
        scene_t *s = floor_scene();
        assert_true(scene_add_sphere(s, v3(0, 0, FLOOR_Z - R), R, 0, err, sizeof err) >= 0);
        float *img = render_floor(s);
        long dark;
        double psnr;
        compare(img, ref, &dark, &psnr);
        print_message("floor sphere R = %.0e: %ld shadowed pixels of %d, PSNR %.1f dB\n", R, dark,
                      W * H, psnr);
        bad += dark != 0 || !(psnr >= 35);
        free(img);
    }
    free(ref);
    assert_int_equal(bad, 0);
}

/* A floor polygon (one concave NFF-style polygon, triangulated by ear
 * clipping) and a floor of two triangles, 2e7 and 2e9 wide, around the
 * camera but not centred on it. Pass: as for the spheres. */
static void test_floor_polygon(void **state)
{
    (void)state;
    char err[256];
    float *ref = plane_floor();
    check_reference(ref);
    int bad = 0;
    for (double wdt = 2e7; wdt <= 2e9; wdt *= 100) {
        double h = wdt / 2;
        for (int kind = 0; kind < 2; kind++) {
            scene_t *s = floor_scene();
            if (kind == 0) {
                /* an L: concave, corners off the axes */
                vec3 p[6] = {v3(-h * 0.9, -h * 1.1, FLOOR_Z), v3(h * 1.05, -h * 1.1, FLOOR_Z),
                             v3(h * 1.05, h * 0.3, FLOOR_Z),  v3(h * 0.2, h * 0.3, FLOOR_Z),
                             v3(h * 0.2, h, FLOOR_Z),         v3(-h * 0.9, h, FLOOR_Z)};
                assert_int_equal(scene_add_polygon(s, p, NULL, 6, 0, err, sizeof err), 0);
                assert_true(s->ntris == 4);
            } else {
                int a = scene_add_vertex(s, v3(-h * 1.3, -h * 0.7, FLOOR_Z), NULL, NULL, err, sizeof err);
                int b = scene_add_vertex(s, v3(h * 0.8, -h * 0.7, FLOOR_Z), NULL, NULL, err, sizeof err);
                int c = scene_add_vertex(s, v3(h * 0.8, h * 1.2, FLOOR_Z), NULL, NULL, err, sizeof err);
                int d = scene_add_vertex(s, v3(-h * 1.3, h * 1.2, FLOOR_Z), NULL, NULL, err, sizeof err);
                assert_true(a >= 0 && b >= 0 && c >= 0 && d >= 0);
                assert_true(scene_add_tri(s, (uint32_t)a, (uint32_t)b, (uint32_t)c, 0, err, sizeof err) >= 0);
                assert_true(scene_add_tri(s, (uint32_t)a, (uint32_t)c, (uint32_t)d, 0, err, sizeof err) >= 0);
            }
            float *img = render_floor(s);
            long dark;
            double psnr;
            compare(img, ref, &dark, &psnr);
            print_message("floor %s %.0e wide: %ld shadowed pixels of %d, PSNR %.1f dB\n",
                          kind ? "triangle pair" : "polygon", wdt, dark, W * H, psnr);
            bad += dark != 0 || !(psnr >= 35);
            free(img);
        }
    }
    free(ref);
    assert_int_equal(bad, 0);
}

/* ---- random hits on each primitive --------------------------------------- */

/* 10^x, x uniform in [lo, hi]. */
static double rng_pow10(uint64_t *seed, double lo, double hi)
{
    return exp2(rng_range(seed, lo, hi) * 3.321928094887362);
}

/* Uniform unit direction, Marsaglia's way (a point in the unit disc,
 * lifted): fewer random numbers than rng_dir(), for the 1e6 hits. */
static vec3 fast_dir(uint64_t *seed)
{
    for (;;) {
        double a = 2 * rng_unit(seed) - 1, b = 2 * rng_unit(seed) - 1, q = a * a + b * b;
        if (q < 1) {
            double f = 2 * sqrt(1 - q);
            return v3(a * f, b * f, 1 - 2 * q);
        }
    }
}

/* Random unit direction with dot(d, n) > 0 (n unit). */
static vec3 rng_hemi(uint64_t *seed, vec3 n)
{
    vec3 d = fast_dir(seed);
    double c = v3_dot(d, n);
    if (c == 0)
        return n;
    return c > 0 ? d : v3_neg(d);
}

/* Counts of one primitive kind's run. */
typedef struct tally {
    long hits;       /* random hits shaded */
    long self;       /* spawned outward rays that hit the primitive */
    long occluded;   /* shadow rays to a light above that report it */
    long through;    /* planar: rays spawned to the back side that hit it */
    long lost;       /* spheres: rays spawned inward that miss the far side */
} tally_t;

/* The same primitive tested directly (the closest hit of one). */
static bool hit_prim(const scene_t *s, uint32_t id, const ray_t *r, hit_t *h)
{
    ray_pre_t pre;
    geom_ray_pre(r, &pre);
    h->t = r->tmax;
    h->prim = PRIM_NONE;
    h->b1 = h->b2 = 0;
    return geom_prim_update(s, id, r, &pre, h, NULL);
}

/* One random hit of primitive id from origin o towards target (on it, on
 * the side out): shade it, then spawn from it the rays that must not come
 * back. convex: no ray leaving the outer side can meet it again (spheres,
 * cone frusta); planar: the same on both sides. */
static void probe(const scene_t *s, uint32_t id, vec3 o, vec3 target, double size, bool planar,
                  uint64_t *seed, tally_t *ty)
{
    ray_t r = {o, v3_norm(v3_sub(target, o)), 0, INFINITY};
    hit_t h;
    if (!hit_prim(s, id, &r, &h))
        return; /* a grazing miss: rare */
    surface_t sf;
    geom_surface(s, &r, &h, &sf);
    if (!planar && v3_dot(r.d, sf.ng) >= 0)
        return; /* o rounded to inside the primitive (o is within an ulp of it) */
    ty->hits++;
    /* the side the ray came from */
    vec3 n = v3_dot(r.d, sf.ng) < 0 ? sf.ng : v3_neg(sf.ng);
    double eb = v3_len(sf.perr);

    /* any direction into the outer side */
    ray_t q = ray_spawn(sf.p, sf.perr, n, rng_hemi(seed, n));
    ty->self += hit_prim(s, id, &q, &h);

    /* a light above, well clear of the point's error box */
    double dist = fmax(size * rng_pow10(seed, -2, 2), 1e3 * eb);
    vec3 lp = v3_madd(sf.p, rng_hemi(seed, n), dist);
    if (v3_dot(v3_sub(lp, sf.p), n) > 10 * eb) {
        ray_t sh = ray_spawn_to(sf.p, sf.perr, n, lp, v3(0, 0, 0));
        ty->occluded += hit_prim(s, id, &sh, &h);
    }

    /* into the other side */
    vec3 d = rng_hemi(seed, v3_neg(n));
    ray_t in = ray_spawn(sf.p, sf.perr, n, d);
    bool back = hit_prim(s, id, &in, &h);
    if (planar) {
        ty->through += back;
    } else if (PRIM_KIND(id) == PRIM_SPHERE) {
        /* the far side of a chord of length 2 R cos */
        double R = s->spheres[PRIM_INDEX(id)].r, chord = -2 * R * v3_dot(d, sf.ng);
        if (chord > 1e4 * eb)
            ty->lost += !back || h.t < 0.5 * chord;
    }
}

/* Hits per primitive kind: RAYFARM_OFFSET_HITS overrides the 1e6. */
static long nhits(void)
{
    const char *e = getenv("RAYFARM_OFFSET_HITS");
    long n = e ? atol(e) : 1000000;
    return n > 0 ? n : 1000000;
}

static void report(const char *what, long tries, const tally_t *ty)
{
    print_message("%s: %ld hits of %ld tries: %ld self hits, %ld self shadows, %ld through, "
                  "%ld lost\n",
                  what, ty->hits, tries, ty->self, ty->occluded, ty->through, ty->lost);
    assert_true(ty->hits > tries * 9 / 10);
    assert_int_equal(ty->self, 0);
    assert_int_equal(ty->occluded, 0);
    assert_int_equal(ty->through, 0);
    assert_int_equal(ty->lost, 0);
}

/* A one-primitive scene whose primitive the tests move around (through
 * the arrays, after commit: a test's licence; ACCEL_NONE keeps no bounds). */
static scene_t *one_prim_scene(int kind)
{
    char err[256];
    scene_t *s = scene_new();
    assert_non_null(s);
    material_t m = material_default();
    assert_int_equal(scene_add_material(s, &m, err, sizeof err), 0);
    switch (kind) {
    case PRIM_SPHERE:
        assert_int_equal(scene_add_sphere(s, v3(0, 0, 0), 1, 0, err, sizeof err), 0);
        break;
    case PRIM_PLANE:
        assert_int_equal(scene_add_plane(s, v3(0, 0, 0), v3(0, 0, 1), 0, err, sizeof err), 0);
        break;
    case PRIM_CONE:
        assert_int_equal(scene_add_cone(s, v3(0, 0, 0), 1, v3(0, 0, 1), 1, 0, err, sizeof err), 0);
        break;
    default:
        for (int i = 0; i < 3; i++)
            assert_int_equal(scene_add_vertex(s, v3(i == 1, i == 2, 0), NULL, NULL, err, sizeof err), i);
        assert_int_equal(scene_add_tri(s, 0, 1, 2, 0, err, sizeof err), 0);
        break;
    }
    assert_int_equal(scene_commit(s, err, sizeof err), 0);
    return s;
}

/* Primitive sizes S and distances D of the hit point from the origin,
 * independently 1e-6 .. 1e8: each primitive is built through a hit point
 * chosen first, so huge primitives are hit near the origin (the floor
 * case: the point's error is set by S, not by |p| = D) and tiny ones far
 * from it. */
#define LOG_LO (-6.0)
#define LOG_HI 8.0

/* Spheres: radius S through a point at distance D, hit from outside the
 * tangent plane there (so that point is the first hit). */
static void test_random_sphere(void **state)
{
    (void)state;
    scene_t *s = one_prim_scene(PRIM_SPHERE);
    uint64_t seed = 11;
    tally_t ty = {0};
    long n = nhits();
    for (long i = 0; i < n; i++) {
        sphere_t *sp = &s->spheres[0];
        double S = rng_pow10(&seed, LOG_LO, LOG_HI), D = rng_pow10(&seed, LOG_LO, LOG_HI);
        vec3 target = v3_scale(fast_dir(&seed), D), nt = fast_dir(&seed);
        sp->r = S;
        sp->c = v3_madd(target, nt, -S);
        vec3 o = v3_madd(target, rng_hemi(&seed, nt), S * rng_pow10(&seed, -3, 1));
        probe(s, PRIM_ID(PRIM_SPHERE, 0), o, target, S, false, &seed, &ty);
    }
    report("spheres", n, &ty);
    scene_destroy(&s);
}

/* Planes: a random normal, the hit at distance D, the plane's own point
 * at distance S from the hit. */
static void test_random_plane(void **state)
{
    (void)state;
    scene_t *s = one_prim_scene(PRIM_PLANE);
    uint64_t seed = 12;
    tally_t ty = {0};
    long n = nhits();
    for (long i = 0; i < n; i++) {
        plane_t *pl = &s->planes[0];
        double S = rng_pow10(&seed, LOG_LO, LOG_HI), D = rng_pow10(&seed, LOG_LO, LOG_HI);
        vec3 target = v3_scale(fast_dir(&seed), D);
        pl->n = fast_dir(&seed);
        v3_frame(pl->n, &pl->tu, &pl->tv);
        double phi = 6.283185307179586 * rng_unit(&seed);
        pl->origin = v3_add(target, v3_add(v3_scale(pl->tu, S * cos(phi)),
                                           v3_scale(pl->tv, S * sin(phi))));
        pl->d = v3_dot(pl->n, pl->origin);
        vec3 side = rng_next(&seed) & 1 ? pl->n : v3_neg(pl->n);
        vec3 o = v3_madd(target, rng_hemi(&seed, side), S * rng_pow10(&seed, -3, 1));
        probe(s, PRIM_ID(PRIM_PLANE, 0), o, target, S, true, &seed, &ty);
    }
    report("planes", n, &ty);
    scene_destroy(&s);
}

/* Triangles of size S around a hit point at distance D (needles and
 * slivers included), hit at random barycentrics from either side. */
static void test_random_tri(void **state)
{
    (void)state;
    scene_t *s = one_prim_scene(PRIM_TRI);
    uint64_t seed = 13;
    tally_t ty = {0};
    long n = nhits(), tries = 0;
    for (long i = 0; i < n; i++) {
        double S = rng_pow10(&seed, LOG_LO, LOG_HI), D = rng_pow10(&seed, LOG_LO, LOG_HI);
        vec3 target = v3_scale(fast_dir(&seed), D);
        double b1 = rng_range(&seed, 0.05, 0.9), b2 = rng_range(&seed, 0.05, 0.95 - b1);
        double b0 = 1 - b1 - b2;
        vec3 e1 = v3_scale(fast_dir(&seed), S), e2 = v3_scale(fast_dir(&seed), S);
        /* b0 v0 + b1 v1 + b2 v2 = target */
        s->pos[1] = v3_add(target, e1);
        s->pos[2] = v3_add(target, e2);
        s->pos[0] = v3_sub(target, v3_scale(v3_add(v3_scale(e1, b1), v3_scale(e2, b2)), 1 / b0));
        vec3 ng = v3_norm(v3_cross(v3_sub(s->pos[1], s->pos[0]), v3_sub(s->pos[2], s->pos[0])));
        if (v3_is_zero(ng) || !v3_finite(ng))
            continue;
        tries++;
        vec3 side = rng_next(&seed) & 1 ? ng : v3_neg(ng);
        vec3 o = v3_madd(target, rng_hemi(&seed, side), S * rng_pow10(&seed, -3, 1));
        probe(s, PRIM_ID(PRIM_TRI, 0), o, target, S, true, &seed, &ty);
    }
    report("triangles", tries, &ty);
    scene_destroy(&s);
}

/* Open cones and cylinders of size S (axis length and radii) through a
 * hit point at distance D, hit from outside the tangent plane there. */
static void test_random_cone(void **state)
{
    (void)state;
    scene_t *s = one_prim_scene(PRIM_CONE);
    uint64_t seed = 14;
    tally_t ty = {0};
    long n = nhits(), tries = 0;
    for (long i = 0; i < n; i++) {
        cone_t *c = &s->cones[0];
        double S = rng_pow10(&seed, LOG_LO, LOG_HI), D = rng_pow10(&seed, LOG_LO, LOG_HI);
        vec3 target = v3_scale(fast_dir(&seed), D);
        vec3 w = fast_dir(&seed), tu, tv;
        v3_frame(w, &tu, &tv);
        double hh = S * rng_range(&seed, 0.2, 2);
        double rb = S * rng_range(&seed, 0, 1);
        double ra = i % 4 == 0 ? rb : S * rng_range(&seed, 0, 1); /* cylinders too */
        if (rb == 0 && ra == 0)
            continue;
        tries++;
        double phi = 6.283185307179586 * rng_unit(&seed), ht = hh * rng_range(&seed, 0.05, 0.95);
        vec3 e = v3_add(v3_scale(tu, cos(phi)), v3_scale(tv, sin(phi)));
        double k = (ra - rb) / hh;
        c->base = v3_sub(target, v3_add(v3_scale(w, ht), v3_scale(e, rb + k * ht)));
        c->apex = v3_madd(c->base, w, hh);
        c->rb = rb;
        c->ra = ra;
        vec3 nout = v3_norm(v3_madd(e, w, -k));
        vec3 o = v3_madd(target, rng_hemi(&seed, nout), S * rng_pow10(&seed, -3, 1));
        probe(s, PRIM_ID(PRIM_CONE, 0), o, target, S, false, &seed, &ty);
    }
    report("cones", tries, &ty);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_floor_sphere),  cmocka_unit_test(test_floor_polygon),
        cmocka_unit_test(test_random_sphere), cmocka_unit_test(test_random_plane),
        cmocka_unit_test(test_random_tri),    cmocka_unit_test(test_random_cone),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
