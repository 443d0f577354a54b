/*
 * test_spd.c - the SPD testing procedure (Haines' Standard Procedural
 * Databases) on the two sample scenes in ../shared/spd/: each is loaded,
 * committed with the BVH and rendered in process at its full 512 x 512
 * with render_settings.spd (513 x 513 eye rays through the pixel corners,
 * depth 5, every reflective hit reflects), and its ray counts are compared
 * with the published statistics (../shared/spd/README.md): within 10% of
 * the SPD Readme's numbers, and of V. Havran's independent GOLEM
 * measurement. The counts only match at 512 x 512, so the resolution is
 * never reduced, not even under the sanitizers. See docs/spd.md.
 *
 * The SPD's 10% window is wide: a maximum depth of 6 instead of 5 moves
 * the balls' reflection count by +7.1% (and +4.2% against GOLEM) and
 * passes every 10% check; depth 4 gives -9.6% against the SPD Readme and
 * is caught only by GOLEM's -12%. So rayfarm's counts (within 0.5% of the
 * published ones, docs/spd.md) are also held to a 3% regression guard
 * around the SPD Readme numbers. Dropping the light-facing rule (+23% /
 * +12% shadow rays) fails both.
 *
 * The SPD scenes that `rayfarm spd` generates (gears, mount, rings, tree)
 * are held to the SPD Readme's table the same way, and a glass sphere with
 * one light to exact counts of shadow rays at inside surfaces, which
 * --spd shades and normal renders do not.
 */
#include <math.h>
#include <setjmp.h>
#include <stdbool.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <signal.h>
#include <unistd.h>

#include <cmocka.h>

#include "base/stats.h"
#include "load/assets.h"
#include "load/scene_load.h"
#include "render/render.h"

#include "support/commit.h"
#include "support/files.h"
#include "support/proc.h"

#define SPD_DIR "../shared/spd"

/* Published statistics of one scene. */
typedef struct spd_ref {
    const char *file;
    uint64_t eye_hits, reflected, refracted, shadow; /* SPD Readme */
    uint64_t golem_eye_hits, golem_shadow, golem_secondary; /* GOLEM 1999 */
} spd_ref_t;

static const spd_ref_t spd_balls = {"balls.nff", 263169, 175095, 0, 954368,
                                    263169, 959244, 179884};
static const spd_ref_t spd_teapot = {"teapot-s12.nff", 161120, 225248, 0, 407656,
                                     161546, 406340, 226235};

/* |got - want| <= frac * want (0 must be exactly 0). */
static bool within(uint64_t got, uint64_t want, double frac)
{
    double d = fabs((double)got - (double)want);
    return d <= frac * (double)want;
}

/* The SPD criterion: within 10% of the published number. */
static void check(const char *scene, const char *what, uint64_t got, uint64_t want)
{
    double dev = want ? 100.0 * ((double)got - (double)want) / (double)want : 0.0;
    print_message("  %-14s %-22s %9llu  published %9llu  (%+.2f%%)\n", scene, what,
                  (unsigned long long)got, (unsigned long long)want, dev);
    if (!within(got, want, 0.10))
        fail_msg("%s: %s = %llu, not within 10%% of %llu", scene, what, (unsigned long long)got,
                 (unsigned long long)want);
}

/* The regression guard: within 3% of the SPD Readme number. */
static void guard(const char *scene, const char *what, uint64_t got, uint64_t want)
{
    if (!within(got, want, 0.03))
        fail_msg("%s: %s = %llu, within the SPD's 10%% but not the 3%% guard around %llu "
                 "(trace depth? see docs/spd.md)",
                 scene, what, (unsigned long long)got, (unsigned long long)want);
}

/* The default settings, with or without the SPD procedure, resolved for s:
 * the scene's size, depth 5 (neither file sets one). */
static void resolve_settings(render_settings_t *rs, const scene_t *s, bool spd)
{
    char err[512] = "";
    render_settings_default(rs);
    rs->spd = spd;
    if (render_settings_resolve(rs, s, err, sizeof err) < 0)
        fail_msg("%s", err);
    assert_int_equal(rs->max_depth, 5);
}

/* Loads, commits and renders one SPD scene; fills *c. */
static void render_spd_in(const char *dir, const char *file, counters_t *c)
{
    char err[512] = "";
    assets_t assets;
    assets_init_fs(&assets, dir, 0);
    double t0 = stats_now();
    scene_t *s = scene_load(file, &assets, NULL, err, sizeof err);
    if (!s) {
        assets_release(&assets);
        fail_msg("%s", err);
    }
    double t1 = stats_now();
    assert_true(s->spd_lights_default); /* SPD files give lights without colour */
    accel_t *acc = NULL;
    if (scene_commit(s, err, sizeof err) < 0 || !(acc = accel_build(s, ACCEL_BVH, err, sizeof err))) {
        scene_destroy(&s);
        assets_release(&assets);
        fail_msg("%s: %s", file, err);
    }
    double t2 = stats_now();

    render_settings_t rs;
    resolve_settings(&rs, s, true);
    assert_int_equal(rs.width, 512);
    assert_int_equal(rs.height, 512);
    float *rgb = calloc((size_t)rs.width * (size_t)rs.height * 3, sizeof *rgb);
    assert_non_null(rgb);
    memset(c, 0, sizeof *c);
    int rc = render_image(s, acc, &rs, render_ncpus(), 0, rgb, c, NULL, NULL);
    double t3 = stats_now();
    print_message("%s: read %.3f s, build %.3f s, trace %.3f s\n", file, t1 - t0, t2 - t1,
                  t3 - t2);
    /* the image is not black: something was lit */
    double sum = 0;
    for (size_t i = 0; i < (size_t)rs.width * (size_t)rs.height * 3; i++)
        sum += rgb[i];
    free(rgb);
    accel_destroy(&acc);
    scene_destroy(&s);
    assets_release(&assets);
    assert_int_equal(rc, 0);
    assert_true(sum > 0);
}

static void render_spd(const char *file, counters_t *c) { render_spd_in(SPD_DIR, file, c); }

static void check_all(const spd_ref_t *ref, const counters_t *c)
{
    /* 513 x 513 eye rays through the pixel corners, exactly */
    assert_int_equal(c->primary, 513u * 513u);
    check(ref->file, "eye rays hitting", c->eye_hits, ref->eye_hits);
    check(ref->file, "reflection rays", c->reflected, ref->reflected);
    check(ref->file, "refraction rays", c->refracted, ref->refracted);
    check(ref->file, "shadow rays", c->shadow, ref->shadow);
    check(ref->file, "GOLEM eye hits", c->eye_hits, ref->golem_eye_hits);
    check(ref->file, "GOLEM shadow rays", c->shadow, ref->golem_shadow);
    check(ref->file, "GOLEM secondary rays", c->reflected + c->refracted, ref->golem_secondary);
    guard(ref->file, "eye rays hitting", c->eye_hits, ref->eye_hits);
    guard(ref->file, "reflection rays", c->reflected, ref->reflected);
    guard(ref->file, "shadow rays", c->shadow, ref->shadow);
}

static void test_spd_balls(void **state)
{
    (void)state;
    counters_t c;
    render_spd(spd_balls.file, &c);
    check_all(&spd_balls, &c);
    /* every eye ray hits (the ground polygon fills the view) */
    assert_int_equal(c.eye_hits, c.primary);
}

static void test_spd_teapot(void **state)
{
    (void)state;
    counters_t c;
    render_spd(spd_teapot.file, &c);
    check_all(&spd_teapot, &c);
    assert_true(c.eye_hits < c.primary); /* the background shows */
}

/* ---- the generated scenes -----------------------------------------------------
 *
 * `rayfarm spd NAME` (cli/cmd_spd.c) at the SPD's default size factors,
 * against the SPD Readme's table: gears and mount have transmitters, and
 * their shadow counts include the rays from inside surfaces (without them:
 * -26% and -49%). GOLEM's shadow counts of the glass scenes are lower
 * than the Readme's (2088012 and 361037) and are not used; its eye hits and
 * secondary rays are. The Readme's gears refraction count is 3.2% above
 * ours (ours plus the total internal reflections, 11562, would be 2.4%
 * above it): within the SPD's 10%, outside the 3% guard, which is kept
 * for eye hits, reflection and shadow rays. */
typedef struct gen_ref {
    const char *name;
    uint64_t eye_hits, reflected, refracted, shadow; /* SPD Readme */
    uint64_t golem_eye_hits, golem_secondary;        /* GOLEM 1999 */
} gen_ref_t;

static const gen_ref_t gen_refs[] = {
    {"gears", 245086, 304643, 207564, 2246955, 245332, 494338},
    {"mount", 173125, 354769, 354769, 412922, 173685, 710436},
    {"rings", 263169, 315236, 0, 1085002, 263169, 312879},
    {"tree", 169836, 0, 0, 1097419, 169907, 0},
};

static void test_spd_generated(void **state)
{
    (void)state;
    char dir[] = "/tmp/rf-spd-XXXXXX";
    if (access(test_bin("rayfarm"), X_OK) != 0)
        fail_msg("%s not found (set RAYFARM_BIN)", test_bin("rayfarm"));
    assert_non_null(mkdtemp(dir));
    for (size_t i = 0; i < sizeof gen_refs / sizeof gen_refs[0]; i++) {
        const gen_ref_t *g = &gen_refs[i];
        char file[64], path[128];
        snprintf(file, sizeof file, "%s.nff", g->name);
        snprintf(path, sizeof path, "%s/%s", dir, file);
        const char *argv[] = {test_bin("rayfarm"), "spd", g->name, "-o", path, NULL};
        assert_int_equal(proc_reap(proc_spawn(argv, NULL, NULL, SIGKILL), 120), 0);
        counters_t c;
        render_spd_in(dir, file, &c);
        assert_int_equal(c.primary, 513u * 513u);
        check(file, "eye rays hitting", c.eye_hits, g->eye_hits);
        check(file, "reflection rays", c.reflected, g->reflected);
        check(file, "refraction rays", c.refracted, g->refracted);
        check(file, "shadow rays", c.shadow, g->shadow);
        check(file, "GOLEM eye hits", c.eye_hits, g->golem_eye_hits);
        check(file, "GOLEM secondary rays", c.reflected + c.refracted, g->golem_secondary);
        guard(file, "eye rays hitting", c.eye_hits, g->eye_hits);
        guard(file, "reflection rays", c.reflected, g->reflected);
        guard(file, "shadow rays", c.shadow, g->shadow);
    }
    remove_tree(dir);
}

/* ---- inside surfaces of transmitters ---------------------------------------
 *
 * A glass sphere (T 0.5, Ks 0.5, ior 1.5, radius 1 at the origin) seen from
 * (0, 0, 10) through a 1-degree field of view, 4 x 4 pixels: every eye ray
 * hits it within 0.13 of its centre (incidence below 7.2 degrees), one
 * light. Each eye ray that enters makes the same tree, whatever the pixel:
 *
 *   depth 1  outside hit P1 on the front cap; reflects (the reflected ray
 *            leaves the convex sphere: background) and refracts inwards;
 *   depth 2  inside hit P2 on the back cap; reflects inwards, refracts out
 *            (background);
 *   depth 3  inside hit P3 on the front cap, the same;
 *   depth 4  inside hit P4 on the back cap, the same;
 *   depth 5  inside hit P5 on the front cap: the depth limit, nothing is
 *            spawned (2 rays counted in depth_limit).
 *
 * A ray inside a sphere meets every surface at the angle it entered at,
 * below the critical angle, so there is no total internal reflection: 4
 * reflection and 4 refraction rays per eye ray in both modes. The chords
 * turn by 180 - 2 x (refraction angle <= 4.8) degrees, so the inside hits
 * alternate between the caps (polar angles about 7, 178, 348, 159 and 329
 * degrees from +z at the worst corner).
 *
 * Light at the eye, (0, 0, 10): a point p of the sphere faces it, with its
 * normal turned towards the ray, outside where z > 0.1 and inside where
 * z < 0.1 (dot(-p, L - p) > 0 <=> 10 z < 1). So P1 faces it (z > 0.99),
 * P2 and P4 on the back cap face it, P3 and P5 on the front cap do not:
 * 1 shadow ray per eye ray in normal mode (inside surfaces are not shaded),
 * 3 under --spd.
 *
 * Light at the centre, (0, 0, 0): no outside surface faces it and every
 * inside one does (cos = 1): 0 shadow rays in normal mode, 4 per eye ray
 * (P2..P5) under --spd.
 *
 * Normal mode traces 4 x 4 = 16 eye rays (pixel centres), --spd 5 x 5 = 25
 * (pixel corners). */
static const char glass_nff[] =
    "b 0 0 0\n"
    "v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 1\nhither 1\nresolution 4 4\n"
    "l %s\n"
    "f 1 1 1 0.5 0.5 30 0.5 1.5\n"
    "s 0 0 0 1\n";

static void render_glass(const char *light, bool spd, counters_t *c)
{
    char text[512], err[512] = "";
    snprintf(text, sizeof text, glass_nff, light);
    scene_t *s = scene_load_nff("glass.nff", text, strlen(text), NULL, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    render_settings_t rs;
    resolve_settings(&rs, s, spd);
    assert_int_equal(rs.width, 4);
    float rgb[4 * 4 * 3];
    memset(c, 0, sizeof *c);
    int rc = render_image(s, acc, &rs, 1, 0, rgb, c, NULL, NULL);
    accel_destroy(&acc);
    scene_destroy(&s);
    assert_int_equal(rc, 0);
}

/* The tree above, the same in both modes apart from the shadow rays. */
static void check_glass_tree(const counters_t *c, uint64_t eye)
{
    assert_int_equal(c->primary, eye);
    assert_int_equal(c->eye_hits, eye);
    assert_int_equal(c->reflected, 4 * eye);
    assert_int_equal(c->refracted, 4 * eye);
    assert_int_equal(c->tir, 0);
    assert_int_equal(c->depth_limit, 2 * eye);
}

static void test_spd_glass_inside_surfaces(void **state)
{
    (void)state;
    counters_t c;

    render_glass("0 0 10", false, &c); /* normal mode: the outside hit only */
    check_glass_tree(&c, 16);
    assert_int_equal(c.shadow, 16);
    render_glass("0 0 10", true, &c); /* --spd: P1, P2 and P4 */
    check_glass_tree(&c, 25);
    assert_int_equal(c.shadow, 75);

    render_glass("0 0 0", false, &c); /* light inside: nothing faces it outside */
    check_glass_tree(&c, 16);
    assert_int_equal(c.shadow, 0);
    render_glass("0 0 0", true, &c); /* --spd: every inside hit, P2..P5 */
    check_glass_tree(&c, 25);
    assert_int_equal(c.shadow, 100);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_spd_glass_inside_surfaces),
        cmocka_unit_test(test_spd_balls),
        cmocka_unit_test(test_spd_teapot),
        cmocka_unit_test(test_spd_generated),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
