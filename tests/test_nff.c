/*
 * test_nff.c - the NFF reader (common/load/scene_nff.c): one test per record
 * kind, both 'c' layouts, concave polygons, SPD light defaults, smooth
 * polygon patches, bounding groups, a table of malformed inputs with their
 * exact messages, and the two SPD sample scenes (../shared/spd/).
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "base/stats.h"
#include "load/scene_load.h"

#include "support/files.h"

/* ---- helpers ------------------------------------------------------------ */

static scene_t *load_lim(const char *text, const load_limits_t *lim, char *err, size_t errlen)
{
    return scene_load_nff("t.nff", text, strlen(text), lim, err, errlen);
}

/* Loads text that must parse; fails the test with the message otherwise. */
static scene_t *load_ok(const char *text)
{
    char err[256] = "";
    scene_t *s = load_lim(text, NULL, err, sizeof err);
    if (!s)
        fail_msg("unexpected error: %s", err);
    assert_string_equal(err, "");
    return s;
}

static double tri_area(const scene_t *s, uint32_t i)
{
    const tri_t *t = &s->tris[i];
    vec3 a = s->pos[t->v[0]], b = s->pos[t->v[1]], c = s->pos[t->v[2]];
    return 0.5 * v3_len(v3_cross(v3_sub(b, a), v3_sub(c, a)));
}

static bool tri_has_normals(const scene_t *s, uint32_t i)
{
    for (int k = 0; k < 3; k++)
        if (v3_is_zero(s->nrm[s->tris[i].v[k]]))
            return false;
    return true;
}

#define assert_near(a, b, tol) assert_true(fabs((double)(a) - (double)(b)) <= (tol))

static const char *const VIEW = "v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 45\nhither 1\n"
                                "resolution 64 64\n";

/* ---- records ------------------------------------------------------------ */

static void test_comment_and_sphere(void **state)
{
    (void)state;
    scene_t *s = load_ok("# a comment line\n"
                         "s 1 2 3 0.5 # trailing comment\n"
                         "#s 9 9 9 9\n"
                         "s -1e0 +2.5 .25 4\n");
    assert_int_equal(s->nspheres, 2);
    assert_true(s->spheres[0].c.x == 1 && s->spheres[0].c.y == 2 && s->spheres[0].c.z == 3);
    assert_true(s->spheres[0].r == 0.5);
    assert_true(s->spheres[1].c.x == -1 && s->spheres[1].c.y == 2.5 &&
                s->spheres[1].c.z == 0.25);
    assert_true(s->spheres[1].r == 4);
    /* before any 'f': the documented white matte default, added once */
    assert_int_equal(s->nmaterials, 1);
    assert_int_equal(s->spheres[0].material, 0);
    assert_int_equal(s->spheres[1].material, 0);
    const material_t *m = &s->materials[0];
    assert_true(m->color.x == 1 && m->color.y == 1 && m->color.z == 1);
    assert_true(m->kd == 1 && m->ka == 0 && m->ks == 0 && m->kr == 0 && m->kt == 0);
    scene_destroy(&s);
    assert_null(s);
}

static void test_view(void **state)
{
    (void)state;
    /* keyword lines in any order, hither optional */
    scene_t *s = load_ok("v\nresolution 512 256\nup 0 0 1\nangle 90\nat 1 2 3\n"
                         "from 4 5 6\n");
    assert_true(s->camera.eye.x == 4 && s->camera.eye.y == 5 && s->camera.eye.z == 6);
    assert_true(s->camera.look_at.x == 1 && s->camera.look_at.y == 2 &&
                s->camera.look_at.z == 3);
    assert_true(s->camera.up.z == 1 && s->camera.up.x == 0);
    assert_int_equal(s->camera.width, 512);
    assert_int_equal(s->camera.height, 256);
    /* non-square: angle is horizontal; vertical = 2 atan(tan(45 deg) / 2) */
    double expect = 2.0 * atan(0.5) * 180.0 / 3.14159265358979323846;
    assert_near(s->camera.fov, expect, 1e-9);
    scene_destroy(&s);

    /* square: the angle itself */
    s = load_ok(VIEW);
    assert_true(s->camera.fov == 45);
    assert_int_equal(s->camera.width, 64);
    assert_int_equal(s->camera.height, 64);
    assert_int_equal(s->nspheres + s->ntris + s->nlights, 0);
    scene_destroy(&s);

    /* all on one line works too */
    s = load_ok("v from 0 0 5 at 0 0 0 up 0 1 0 angle 30 yon 100 resolution 10 10");
    assert_true(s->camera.fov == 30);
    assert_int_equal(s->camera.width, 10);
    scene_destroy(&s);
}

static void test_background(void **state)
{
    (void)state;
    scene_t *s = load_ok("b 0.078 0.361 0.753\n");
    assert_true(s->background.x == 0.078 && s->background.y == 0.361 &&
                s->background.z == 0.753);
    scene_destroy(&s);
}

static void test_material(void **state)
{
    (void)state;
    scene_t *s = load_ok("f 1 0.9 0.7 0.5 0.25 3.0827 0.4 1.5\ns 0 0 0 1\n"
                         "f 1 1 1 0.5 0.5 4.81884 0 0\ns 0 0 3 1\n");
    assert_int_equal(s->nmaterials, 2);
    const material_t *m = &s->materials[0];
    assert_true(m->color.x == 1 && m->color.y == 0.9 && m->color.z == 0.7);
    assert_true(m->kd == 0.5);
    assert_true(m->ks == 0.25);
    assert_true(m->kr == 0.25); /* Ks is also the reflected-ray weight */
    assert_true(m->shininess == 3.0827);
    assert_true(m->kt == 0.4);
    assert_true(m->ior == 1.5);
    assert_true(m->ka == 0);
    assert_false(m->fresnel);
    assert_int_equal(m->texture, -1);
    /* ior 0 without transmission (the SPD teapot) is stored as 1 */
    assert_true(s->materials[1].ior == 1);
    assert_true(s->materials[1].kt == 0);
    assert_int_equal(s->spheres[0].material, 0);
    assert_int_equal(s->spheres[1].material, 1);
    scene_destroy(&s);
}

static void test_material_lazy_and_shared(void **state)
{
    (void)state;
    /* an 'f' no primitive follows adds nothing; an 'f' equal to the
     * material in use (written before every primitive by some generators)
     * is not added again, and keeps the polygons in one group */
    scene_t *s = load_ok("f 0 1 0 1 0 0 0 1\n"
                         "f 1 0 0 1 0 0 0 1\np 3\n0 0 0\n1 0 0\n0 1 0\n"
                         "f 1 0 0 1 0 0 0 1\np 3\n0 0 1\n1 0 1\n0 1 1\n"
                         "f 0 0 1 1 0 0 0 1\ns 0 0 5 1\n"
                         "f 1 1 1 1 0 0 0 1\n");
    assert_int_equal(s->nmaterials, 2);
    assert_true(s->materials[0].color.x == 1 && s->materials[0].color.y == 0);
    assert_true(s->materials[1].color.z == 1 && s->materials[1].color.x == 0);
    assert_int_equal(s->tris[0].material & TRI_MAT_MASK, 0);
    assert_int_equal(s->tris[1].material & TRI_MAT_MASK, 0);
    assert_int_equal(s->spheres[0].material, 1);
    assert_int_equal(s->nobjects, 1);
    assert_int_equal(s->objects[0].ntri, 2);
    scene_destroy(&s);
    /* a file of materials only has none */
    s = load_ok("f 1 0 0 1 0 0 0 1\nf 0 1 0 1 0 0 0 1\n");
    assert_int_equal(s->nmaterials, 0);
    scene_destroy(&s);
}

static void test_cone_layouts(void **state)
{
    (void)state;
    scene_t *a = load_ok("f 1 0 0 1 0 0 0 1\nc 1 2 3 0.5 4 5 6 0.25\n");
    scene_t *b = load_ok("f 1 0 0 1 0 0 0 1\nc\n1 2 3 0.5\n4 5 6 0.25\n");
    assert_int_equal(a->ncones, 1);
    assert_int_equal(b->ncones, 1);
    const cone_t *ca = &a->cones[0], *cb = &b->cones[0];
    assert_true(ca->base.x == 1 && ca->base.y == 2 && ca->base.z == 3);
    assert_true(ca->apex.x == 4 && ca->apex.y == 5 && ca->apex.z == 6);
    assert_true(ca->rb == 0.5 && ca->ra == 0.25);
    assert_int_equal(ca->material, 0);
    assert_memory_equal(ca, cb, sizeof *ca);
    scene_destroy(&a);
    scene_destroy(&b);
    /* a cylinder: equal radii */
    a = load_ok("c 0 0 0 1 0 0 2 1\n");
    assert_true(a->cones[0].rb == 1 && a->cones[0].ra == 1);
    scene_destroy(&a);
}

static void test_polygon_square(void **state)
{
    (void)state;
    scene_t *s = load_ok("f 1 1 1 1 0 0 0 1\np 4\n12 12 -0.5\n-12 12 -0.5\n-12 -12 -0.5\n"
                         "12 -12 -0.5\n");
    assert_int_equal(s->ntris, 2);
    assert_int_equal(s->nverts, 4);
    double area = tri_area(s, 0) + tri_area(s, 1);
    assert_near(area, 24.0 * 24.0, 1e-9);
    assert_false(tri_has_normals(s, 0)); /* 'p' is flat-shaded */
    /* winding kept: counter-clockwise seen from +z */
    const tri_t *t = &s->tris[0];
    vec3 n = v3_cross(v3_sub(s->pos[t->v[1]], s->pos[t->v[0]]),
                      v3_sub(s->pos[t->v[2]], s->pos[t->v[0]]));
    assert_true(n.z > 0);
    scene_destroy(&s);
}

static void test_polygon_concave(void **state)
{
    (void)state;
    /* A comb of three teeth in the plane z = 1, counter-clockwise:
     * a 7 x 1 spine with teeth 1 wide and 2 tall at x = 0..1, 3..4, 6..7.
     * Area = 7 + 3 * 2 = 13. A triangle fan from vertex 0 would cover the
     * gaps and give a larger total. */
    scene_t *s = load_ok("p 12\n"
                         "0 0 1\n7 0 1\n7 3 1\n6 3 1\n6 1 1\n4 1 1\n"
                         "4 3 1\n3 3 1\n3 1 1\n1 1 1\n1 3 1\n0 3 1\n");
    assert_int_equal(s->ntris, 10);
    double area = 0;
    for (uint32_t i = 0; i < s->ntris; i++)
        area += tri_area(s, i);
    assert_near(area, 13.0, 1e-9);
    scene_destroy(&s);
}

static void test_polygon_large(void **state)
{
    (void)state;
    /* a regular 1000-gon as 'pp' (the reader's buffers grow), then a
     * triangle as 'p' (they are reused) */
    enum { N = 1000 };
    size_t cap = 64 * N + 256, len = 0;
    char *text = malloc(cap);
    assert_non_null(text);
    len += (size_t)snprintf(text + len, cap - len, "pp %d\n", N);
    const double pi = 3.14159265358979323846;
    for (int i = 0; i < N; i++) {
        double a = 2.0 * pi * i / N;
        len += (size_t)snprintf(text + len, cap - len, "%.17g %.17g 0 0 0 1\n", 2.0 * cos(a),
                                2.0 * sin(a));
    }
    len += (size_t)snprintf(text + len, cap - len, "p 3\n0 0 1\n1 0 1\n0 1 1\n");
    assert_true(len < cap);
    scene_t *s = load_ok(text);
    free(text);
    assert_int_equal(s->ntris, N - 2 + 1);
    double area = 0;
    for (uint32_t i = 0; i < (uint32_t)(N - 2); i++) {
        assert_true(tri_has_normals(s, i));
        area += tri_area(s, i);
    }
    assert_near(area, 0.5 * N * 4.0 * sin(2.0 * pi / N), 1e-9);
    assert_false(tri_has_normals(s, N - 2));
    assert_near(tri_area(s, N - 2), 0.5, 1e-15);
    scene_destroy(&s);
}

static void test_polygon_patch_smooth(void **state)
{
    (void)state;
    scene_t *s = load_ok("f 1 0.5 0.1 0.75 0.25 3.0827 0 0\n"
                         "pp 3\n0 0 0 0 0 2\n1 0 0 0 0.6 0.8\n0 1 0 0.6 0 0.8\n"
                         "p 3\n0 0 1\n1 0 1\n0 1 1\n");
    assert_int_equal(s->ntris, 2);
    assert_true(tri_has_normals(s, 0));
    assert_false(tri_has_normals(s, 1));
    /* normals normalised, in vertex order */
    const tri_t *t = &s->tris[0];
    bool found_z = false, found_y = false;
    for (int k = 0; k < 3; k++) {
        vec3 n = s->nrm[t->v[k]];
        assert_near(v3_len(n), 1.0, 1e-12);
        vec3 p = s->pos[t->v[k]];
        if (p.x == 0 && p.y == 0) {
            assert_near(n.z, 1.0, 1e-12);
            found_z = true;
        }
        if (p.x == 1) {
            assert_near(n.y, 0.6, 1e-12);
            found_y = true;
        }
    }
    assert_true(found_z && found_y);
    scene_destroy(&s);
}

static void test_lights(void **state)
{
    (void)state;
    /* no colours: sqrt(n) / (2n) each */
    scene_t *s = load_ok("l 4 3 2\nl 1 -4 4\nl -3 1 5\n");
    assert_int_equal(s->nlights, 3);
    double k = sqrt(3.0) / 6.0;
    for (int i = 0; i < 3; i++) {
        assert_near(s->lights[i].color.x, k, 1e-15);
        assert_near(s->lights[i].color.y, k, 1e-15);
        assert_near(s->lights[i].color.z, k, 1e-15);
    }
    assert_true(s->lights[1].pos.x == 1 && s->lights[1].pos.y == -4 && s->lights[1].pos.z == 4);
    assert_true(s->spd_lights_default);
    scene_destroy(&s);

    /* with colours: kept as given */
    s = load_ok("l 1 2 3 0.5 0.25 1\nl 0 0 9 1 1 1\n");
    assert_int_equal(s->nlights, 2);
    assert_true(s->lights[0].color.x == 0.5 && s->lights[0].color.y == 0.25 &&
                s->lights[0].color.z == 1);
    assert_true(s->lights[0].pos.z == 3);
    assert_true(s->lights[1].color.x == 1);
    assert_false(s->spd_lights_default);
    scene_destroy(&s);

    /* mixed: the uncoloured one gets sqrt(2) / 4, the coloured one is kept */
    s = load_ok("l 1 2 3\nl 0 0 9 0.2 0.3 0.4\n");
    assert_near(s->lights[0].color.y, sqrt(2.0) / 4.0, 1e-15);
    assert_true(s->lights[1].color.y == 0.3);
    assert_true(s->spd_lights_default);
    scene_destroy(&s);
}

static void test_groups(void **state)
{
    (void)state;
    /* two polygons of material 0, a sphere (does not interrupt), another
     * of material 0, then a new 'f': two objects */
    scene_t *s = load_ok("f 1 1 1 1 0 0 0 1\n"
                         "p 3\n0 0 0\n1 0 0\n0 1 0\n"
                         "p 4\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n"
                         "s 5 5 5 1\n"
                         "p 3\n0 0 2\n1 0 2\n0 1 2\n"
                         "f 1 0 0 1 0 0 0 1\n"
                         "pp 3\n0 0 3 0 0 1\n1 0 3 0 0 1\n0 1 3 0 0 1\n");
    assert_int_equal(s->ntris, 5);
    assert_int_equal(s->nobjects, 2);
    assert_int_equal(s->objects[0].first_tri, 0);
    assert_int_equal(s->objects[0].ntri, 4);
    assert_int_equal(s->objects[0].group_size, 64);
    assert_string_equal(s->objects[0].name, "t.nff:2");
    assert_int_equal(s->objects[1].first_tri, 4);
    assert_int_equal(s->objects[1].ntri, 1);
    assert_string_equal(s->objects[1].name, "t.nff:17");
    scene_destroy(&s);
}

static void test_crlf_and_layout(void **state)
{
    (void)state;
    scene_t *s = load_ok("s 0 0 0\r\n 1\r\n\r\n\tf 1 0 0 1 0 0 0 1 s 1 1 1 2");
    assert_int_equal(s->nspheres, 2);
    assert_true(s->spheres[0].r == 1);
    assert_int_equal(s->spheres[1].material, 1);
    scene_destroy(&s);
}

/* ---- malformed input ---------------------------------------------------- */

typedef struct bad_case {
    const char *text;
    const char *msg; /* the whole message (a prefix when it ends in "...") */
} bad_case_t;

#define V5 "v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 45\n"

static const bad_case_t bad_cases[] = {
    /* truncated records */
    {"s 1 2 3", "t.nff:1: expected 4 numbers after 's', found 3 (end of file)"},
    {"s 1 2 3\ns 4 5 6 7\n", "t.nff:1: expected 4 numbers after 's', found 3"},
    {"\n\nf 1 1 1 0.5 0.5\ns 0 0 0 1\n", "t.nff:3: expected 8 numbers after 'f', found 5"},
    {"c 0 0 0 1\n0 0 1\n", "t.nff:1: expected 8 numbers after 'c', found 7 (end of file)"},
    {"b 1 1\n", "t.nff:1: expected 3 numbers after 'b', found 2 (end of file)"},
    {"l 1 2 3 1 1\n", "t.nff:1: expected 3 or 6 numbers after 'l', found 5 (end of file)"},
    {"l 1 2\nl 1 2 3\n", "t.nff:1: expected 3 numbers after 'l', found 2"},
    {"p\n", "t.nff:1: expected an integer after 'p' (end of file)"},
    /* vertex counts that do not match */
    {"p 4\n0 0 0\n1 0 0\n1 1 0\ns 0 0 0 1\n", "t.nff:1: expected 12 numbers after 'p 4', found 9"},
    {"p 3\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n",
     "t.nff:5: unexpected number '0' (too many numbers in a record?)"},
    {"pp 3\n0 0 0\n1 0 0\n1 1 0\n", "t.nff:1: expected 18 numbers after 'pp 3', found 9 (end of file)"},
    {"p 2\n0 0 0\n1 0 0\n", "t.nff:1: polygon needs at least 3 vertices, got 2"},
    {"p -1\n", "t.nff:1: polygon needs at least 3 vertices, got -1"},
    {"p 4.5\n", "t.nff:1: expected an integer after 'p', got '4.5'"},
    {"p 99999999999999999999\n",
     "t.nff:1: integer '99999999999999999999' after 'p' is out of range"},
    {"p 5000\n0 0 0\n", "t.nff:1: expected 15000 numbers after 'p 5000', the file is too short"},
    {"\np 8193\n0 0 0\n", "t.nff:2: polygon has 8193 vertices, the limit is 8192"},
    /* non-numbers, NaN, infinities */
    {"s 1 2 x 4\n", "t.nff:1: expected a number, got 'x'"},
    {"s 1 2 3\n1.5.2\n", "t.nff:2: expected a number, got '1.5.2'"},
    {"\ns 1 2 nan 4\n", "t.nff:2: 'nan' is not a finite number"},
    {"s 1 2 3 inf\n", "t.nff:1: 'inf' is not a finite number"},
    {"s 1 2 3 1e999\n", "t.nff:1: '1e999' is not a finite number"},
    {"s 1 2 3 4#x\n", "t.nff:1: expected a number, got '4#x'"},
    /* values out of range */
    {"s 0 0 0 0\n", "t.nff:1: sphere radius must be > 0, got 0"},
    {"s 0 0 0 -1\n", "t.nff:1: sphere radius must be > 0, got -1"},
    {"c 0 0 0 0 0 0 1 0\n", "t.nff:1: cone radii must be >= 0 and not both 0, got 0 and 0"},
    {"c 0 0 0 1 0 0 0 1\n", "t.nff:1: cone base and apex are the same point"},
    {"f 1 1 1 0.5 0.5 3 0.5 0\n",
     "t.nff:1: 'f' index of refraction must be > 0 for T > 0, got 0"},
    {"f 1 1 1 -0.5 0.5 3 0 1\n", "t.nff:1: 'f' Kd, Ks, Shine and T must be >= 0"},
    {"b 1 -1 1\n", "t.nff:1: 'b' colour components must be >= 0"},
    /* the camera */
    {V5 "resolution 0 512\n", "t.nff:6: resolution must be in [1, 32768], got 0 x 512"},
    {V5 "resolution 512 -3\n", "t.nff:6: resolution must be in [1, 32768], got 512 x -3"},
    {V5 "resolution 512\n", "t.nff:6: expected an integer after 'resolution' (end of file)"},
    {V5 "resolution 512 51.2\n", "t.nff:6: expected an integer after 'resolution', got '51.2'"},
    {V5 "\n", "t.nff:1: 'v' record without 'resolution'"},
    {"v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 180\nresolution 8 8\n",
     "t.nff:5: angle must be in (0, 180) degrees, got 180"},
    {"v\nfrom 0 0 5\nfrom 0 0 5\n", "t.nff:3: duplicate 'from' in the 'v' record"},
    {"v\nfrom 0 0 5\nat 0 0 5\nup 0 1 0\nangle 45\nresolution 8 8\n",
     "t.nff:1: camera: ..."},
    {"v\nfrom 0 0 5\nat 0 0 0\nup 0 0 1\nangle 45\nresolution 8 8\n",
     "t.nff:1: camera: ..."},
    {V5 "resolution 8 8\n" V5 "resolution 8 8\n", "t.nff:7: second 'v' record (only one camera)"},
    {"s 0 0 0 1\nangle 45\n", "t.nff:2: 'angle' outside a 'v' record"},
    /* unknown records, stray numbers, empty files */
    {"s 0 0 0 1\nq 1 2 3\n", "t.nff:2: unknown record 'q'"},
    {"tpp 3\n", "t.nff:1: unknown record 'tpp'"},
    {"s 0 0 0 1\n\x1b[2J\x7f\n", "t.nff:2: unknown record '?[2J?'"},
    {"s 0 0 0 1 2\n", "t.nff:1: unexpected number '2' (too many numbers in a record?)"},
    {"", "t.nff: no records (empty file)"},
    {"# nothing but a comment\n\n", "t.nff: no records (empty file)"},
};

static void test_malformed_table(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
        char err[256] = "";
        scene_t *s = load_lim(bad_cases[i].text, NULL, err, sizeof err);
        if (s)
            fail_msg("case %zu loaded but should fail: %s", i, bad_cases[i].text);
        const char *want = bad_cases[i].msg;
        size_t wl = strlen(want);
        /* camera messages come from camera_commit(): only their prefix */
        bool prefix = wl > 3 && strcmp(want + wl - 3, "...") == 0;
        if (prefix ? strncmp(err, want, wl - 3) != 0 || strlen(err) <= wl - 3
                   : strcmp(err, want) != 0)
            fail_msg("case %zu:\n  got:    %s\n  wanted: %s", i, err, bad_cases[i].msg);
    }
}

static void test_nul_byte(void **state)
{
    (void)state;
    const char text[] = "s 0 0 0 1\ns 0\0 0 0 1\n";
    char err[256] = "";
    scene_t *s = scene_load_nff("t.nff", text, sizeof text - 1, NULL, err, sizeof err);
    assert_null(s);
    assert_string_equal(err, "t.nff:2: NUL byte in the text (not an NFF file?)");
}

static void test_not_nul_terminated(void **state)
{
    (void)state;
    /* the reader must stop at len: "s 0 0 0 12" cut to "s 0 0 0 1" */
    const char text[] = "s 0 0 0 12";
    scene_t *s = scene_load_nff("t.nff", text, sizeof text - 2, NULL, NULL, 0);
    assert_non_null(s);
    assert_true(s->spheres[0].r == 1);
    scene_destroy(&s);
}

static void test_limits(void **state)
{
    (void)state;
    char err[256];
    load_limits_t lim = {.max_prims = 2};
    scene_t *s = load_lim("s 0 0 0 1\ns 0 0 2 1\ns 0 0 4 1\n", &lim, err, sizeof err);
    assert_null(s);
    assert_string_equal(err, "t.nff:3: more than 2 primitives (the load limit)");
    s = load_lim("s 0 0 0 1\np 4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n", &lim, err, sizeof err);
    assert_null(s);
    assert_string_equal(err, "t.nff:2: more than 2 primitives (the load limit)");
    s = load_lim("s 0 0 0 1\ns 0 0 2 1\n", &lim, err, sizeof err);
    assert_non_null(s);
    scene_destroy(&s);

    load_limits_t side = {.max_image_side = 256};
    s = load_lim(V5 "resolution 512 512\n", &side, err, sizeof err);
    assert_null(s);
    assert_string_equal(err, "t.nff:6: resolution must be in [1, 256], got 512 x 512");
}

static void test_err_buffer_small(void **state)
{
    (void)state;
    char err[8];
    memset(err, 'x', sizeof err);
    scene_t *s = scene_load_nff("balls.nff", "s 1", 3, NULL, err, sizeof err);
    assert_null(s);
    assert_int_equal(err[sizeof err - 1], '\0');
    assert_string_equal(err, "balls.n");
    /* and no buffer at all */
    assert_null(scene_load_nff("balls.nff", "s 1", 3, NULL, NULL, 0));
}

/* ---- the SPD sample scenes ---------------------------------------------- */

static scene_t *load_spd(const char *file)
{
    char path[256], err[256] = "";
    snprintf(path, sizeof path, "../shared/spd/%s", file);
    size_t len = 0;
    char *text = slurp(path, &len);
    if (!text)
        fail_msg("cannot read %s (tests run from the repository root)", path);
    double t0 = stats_now();
    scene_t *s = scene_load_nff(file, text, len, NULL, err, sizeof err);
    double t1 = stats_now();
    free(text);
    if (!s)
        fail_msg("%s", err);
    print_message("%s: %zu bytes read in %.3f s\n", file, len, t1 - t0);
    return s;
}

static void test_spd_balls(void **state)
{
    (void)state;
    scene_t *s = load_spd("balls.nff");
    assert_int_equal(s->nspheres, 7381);
    assert_int_equal(s->nlights, 3);
    assert_int_equal(s->ntris, 2); /* the one ground polygon */
    assert_int_equal(s->ncones, 0);
    assert_int_equal(s->nmaterials, 2);
    assert_true(s->spd_lights_default);
    assert_near(s->lights[2].color.x, sqrt(3.0) / 6.0, 1e-15);
    assert_int_equal(s->camera.width, 512);
    assert_int_equal(s->camera.height, 512);
    assert_true(s->camera.fov == 45);
    assert_true(s->camera.eye.x == 2.1 && s->camera.up.z == 1);
    assert_true(s->background.z == 0.753);
    /* the spheres' material is reflective: Ks 0.5 -> kr 0.5 */
    assert_true(s->materials[s->spheres[0].material].kr == 0.5);
    assert_true(s->spheres[0].r == 0.5);
    scene_destroy(&s);
}

static void test_spd_teapot(void **state)
{
    (void)state;
    scene_t *s = load_spd("teapot-s12.nff");
    assert_int_equal(s->nlights, 2);
    assert_near(s->lights[0].color.x, sqrt(2.0) / 4.0, 1e-15);
    assert_int_equal(s->nspheres, 0);
    assert_int_equal(s->nmaterials, 3);
    /* 9120 'pp' triangles (smooth) + 144 'p' quads of 2 triangles each */
    uint32_t smooth = 0, flat = 0;
    double flat_area = 0;
    for (uint32_t i = 0; i < s->ntris; i++) {
        if (tri_has_normals(s, i)) {
            smooth++;
        } else {
            flat++;
            flat_area += tri_area(s, i);
        }
    }
    assert_int_equal(smooth, 9120);
    assert_int_equal(flat, 288);
    assert_int_equal(s->ntris, 9408);
    /* the checkerboard covers [-4, 4]^2 (coordinates printed to 6 digits) */
    assert_near(flat_area, 64.0, 1e-3);
    /* groups: white checks, grey checks, the teapot */
    assert_int_equal(s->nobjects, 3);
    assert_int_equal(s->objects[0].ntri, 144);
    assert_int_equal(s->objects[1].ntri, 144);
    assert_int_equal(s->objects[2].ntri, 9120);
    assert_int_equal(s->objects[2].first_tri, 288);
    assert_string_equal(s->objects[2].name, "teapot-s12.nff:734");
    assert_true(s->materials[2].color.y == 0.5 && s->materials[2].ks == 0.25);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_comment_and_sphere),
        cmocka_unit_test(test_view),
        cmocka_unit_test(test_background),
        cmocka_unit_test(test_material),
        cmocka_unit_test(test_material_lazy_and_shared),
        cmocka_unit_test(test_cone_layouts),
        cmocka_unit_test(test_polygon_square),
        cmocka_unit_test(test_polygon_concave),
        cmocka_unit_test(test_polygon_large),
        cmocka_unit_test(test_polygon_patch_smooth),
        cmocka_unit_test(test_lights),
        cmocka_unit_test(test_groups),
        cmocka_unit_test(test_crlf_and_layout),
        cmocka_unit_test(test_malformed_table),
        cmocka_unit_test(test_nul_byte),
        cmocka_unit_test(test_not_nul_terminated),
        cmocka_unit_test(test_limits),
        cmocka_unit_test(test_err_buffer_small),
        cmocka_unit_test(test_spd_balls),
        cmocka_unit_test(test_spd_teapot),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
