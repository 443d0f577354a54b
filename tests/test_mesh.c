/*
 * test_mesh.c - the built-in teapot and the OBJ reader.
 *
 * Teapot: triangle counts, unit normals, bounds, outward normals part by
 * part, winding consistent with the normals, crack-free patch seams,
 * transforms. OBJ: every face-vertex form, polygons, sharing, the ignored
 * statements, and each malformed-line error with its exact message.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "accel/accel.h"
#include "scene/mesh.h"
#include "support/commit.h"

/* ---- helpers --------------------------------------------------------------- */

static scene_t *teapot(int n, const xform_t *xf)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256] = "";
    int rc = mesh_add_teapot(s, n, xf, 0, err, sizeof err);
    if (rc != 0)
        fail_msg("teapot: %s", err);
    return s;
}

static vec3 tri_normal(const scene_t *s, uint32_t t)
{
    const tri_t *tr = &s->tris[t];
    vec3 a = s->pos[tr->v[0]], b = s->pos[tr->v[1]], c = s->pos[tr->v[2]];
    return v3_cross(v3_sub(b, a), v3_sub(c, a));
}

/* Every triangle with area is wound counter-clockwise around its vertex
 * normals (the sum of its three vertex normals). Returns how many had
 * area. */
static uint32_t check_winding(const scene_t *s, uint32_t first)
{
    uint32_t with_area = 0;
    for (uint32_t t = first; t < s->ntris; t++) {
        vec3 ng = tri_normal(s, t);
        if (v3_len(ng) == 0)
            continue;
        with_area++;
        const tri_t *tr = &s->tris[t];
        vec3 ns = v3_add(v3_add(s->nrm[tr->v[0]], s->nrm[tr->v[1]]), s->nrm[tr->v[2]]);
        if (!(v3_dot(ng, ns) > 0))
            fail_msg("triangle %u wound against its normals", (unsigned)t);
    }
    return with_area;
}

/* ---- teapot -------------------------------------------------------------- */

static void test_teapot_counts(void **state)
{
    (void)state;
    const int ns[] = {1, 4, 12};
    const uint32_t expect[] = {64, 1024, 9216};
    for (int k = 0; k < 3; k++) {
        int n = ns[k];
        scene_t *s = teapot(n, NULL);
        assert_int_equal(s->ntris, expect[k]);
        assert_int_equal(s->ntris, 2u * n * n * 32);
        assert_int_equal(s->nverts, 32u * (n + 1) * (n + 1));
        assert_int_equal(s->nobjects, 1);
        assert_int_equal(s->objects[0].first_tri, 0);
        assert_int_equal(s->objects[0].ntri, expect[k]);
        assert_int_equal(s->objects[0].group_size, 2u * n * n);
        assert_string_equal(s->objects[0].name, "teapot");
        for (uint32_t t = 0; t < s->ntris; t++) {
            for (int c = 0; c < 3; c++)
                assert_true(s->tris[t].v[c] < s->nverts);
            assert_int_equal(s->tris[t].material & TRI_MAT_MASK, 0);
        }
        scene_destroy(&s);
        assert_null(s);
    }
}

static void test_teapot_normals_unit(void **state)
{
    (void)state;
    const int ns[] = {1, 2, 4, 12};
    for (int k = 0; k < 4; k++) {
        scene_t *s = teapot(ns[k], NULL);
        for (uint32_t i = 0; i < s->nverts; i++) {
            vec3 n = s->nrm[i];
            assert_true(v3_finite(n));
            assert_true(fabs(v3_len(n) - 1.0) < 1e-12);
            assert_true(isfinite(s->uv[i].u) && isfinite(s->uv[i].v));
            assert_true(s->uv[i].u >= 0 && s->uv[i].u <= 1 && s->uv[i].v >= 0 && s->uv[i].v <= 1);
            assert_true(v3_finite(s->pos[i]));
        }
        scene_destroy(&s);
    }
}

static void test_teapot_bounds(void **state)
{
    (void)state;
    scene_t *s = teapot(12, NULL);
    vec3 lo = s->pos[0], hi = s->pos[0];
    for (uint32_t i = 1; i < s->nverts; i++) {
        lo = v3_min(lo, s->pos[i]);
        hi = v3_max(hi, s->pos[i]);
    }
    /* stands on z = 0 (bottom centre), knob top at 3.15 */
    assert_true(fabs(lo.z) < 1e-12);
    assert_true(fabs(hi.z - 3.15) < 1e-12);
    /* body radius 2 at the z = 0.9 seam; spout tip beyond x = 3.3,
     * handle back at x = -3 (both within the control hull) */
    assert_true(fabs(lo.y + 2.0) < 1e-12 && fabs(hi.y - 2.0) < 1e-12);
    assert_true(hi.x > 3.3 && hi.x <= 3.525);
    assert_true(lo.x < -2.85 && lo.x >= -3.0);
    scene_destroy(&s);
}

/* Index of grid vertex (i along t, j along s) of patch k (layout of
 * mesh.h: patch by patch, rows of constant t). */
static uint32_t gv(int n, int k, int i, int j)
{
    return (uint32_t)(k * (n + 1) * (n + 1) + i * (n + 1) + j);
}

static void test_teapot_outward(void **state)
{
    (void)state;
    const int n = 12;
    scene_t *s = teapot(n, NULL);
    for (int k = 0; k < 32; k++) {
        for (int i = 0; i <= n; i++) {
            /* centre of the tube's cross-section: the row's end points */
            vec3 c = v3_scale(v3_add(s->pos[gv(n, k, i, 0)], s->pos[gv(n, k, i, n)]), 0.5);
            for (int j = 0; j <= n; j++) {
                uint32_t v = gv(n, k, i, j);
                vec3 p = s->pos[v], nr = s->nrm[v];
                double radial = p.x * nr.x + p.y * nr.y;
                if (k >= 4 && k < 12) { /* body: away from the axis */
                    assert_true(radial > 0);
                } else if ((k >= 12 && k < 18) || (k >= 18 && k < 20 && i == 0)) {
                    /* handle, spout: out of the tube (the spout's tip
                     * patches curl over into the opening: only where they
                     * join the spout) */
                    assert_true(v3_dot(nr, v3_sub(p, c)) > 0);
                } else if (k >= 20 && k < 24) { /* knob: never towards the axis */
                    assert_true(radial > -1e-12);
                } else if (k >= 24 && k < 28) { /* lid: up, vertical at the rim */
                    assert_true(nr.z > -1e-12);
                    if (2 * i <= n)
                        assert_true(nr.z > 0.1);
                } else if (k >= 28) { /* bottom: down */
                    assert_true(nr.z < 1e-12);
                    assert_true(radial > -1e-12);
                }
            }
        }
    }
    /* the poles: knob top up, bottom centre down (first row of the patch) */
    for (int k = 20; k < 24; k++)
        for (int j = 0; j <= n; j++)
            assert_true(s->nrm[gv(n, k, 0, j)].z > 0.9999);
    for (int k = 28; k < 32; k++)
        for (int j = 0; j <= n; j++)
            assert_true(s->nrm[gv(n, k, 0, j)].z < -0.9999);
    /* the top of the rim's lip faces up */
    vec3 top = s->nrm[gv(n, 0, 0, 0)];
    double zmax = -1;
    for (int i = 0; i <= n; i++)
        if (s->pos[gv(n, 0, i, 0)].z > zmax) {
            zmax = s->pos[gv(n, 0, i, 0)].z;
            top = s->nrm[gv(n, 0, i, 0)];
        }
    assert_true(top.z > 0.9);
    /* ... and so does the top of the spout's lip */
    zmax = -1;
    for (int k = 18; k < 20; k++)
        for (int i = 0; i <= n; i++)
            if (s->pos[gv(n, k, i, 0)].z > zmax) {
                zmax = s->pos[gv(n, k, i, 0)].z;
                top = s->nrm[gv(n, k, i, 0)];
            }
    assert_true(top.z > 0.9);
    scene_destroy(&s);
}

static void test_teapot_winding(void **state)
{
    (void)state;
    const int ns[] = {4, 12};
    for (int k = 0; k < 2; k++) {
        scene_t *s = teapot(ns[k], NULL);
        uint32_t with_area = check_winding(s, 0);
        /* only the pole rows of 8 patches have zero-area triangles */
        assert_int_equal(with_area, s->ntris - 8u * (uint32_t)ns[k]);
        scene_destroy(&s);
    }
}

static void test_teapot_seams(void **state)
{
    (void)state;
    const int n = 12;
    scene_t *s = teapot(n, NULL);
    /* patch pairs sharing an s = 1 / s = 0 edge, and a t = 1 / t = 0 edge */
    const int along_s[][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {12, 13}, {16, 17}, {20, 21}, {28, 29}};
    const int along_t[][2] = {{0, 4}, {4, 8}, {5, 9}, {12, 14}, {16, 18}, {20, 24}, {23, 27}};
    for (size_t q = 0; q < sizeof along_s / sizeof along_s[0]; q++)
        for (int i = 0; i <= n; i++)
            assert_memory_equal(&s->pos[gv(n, along_s[q][0], i, n)], &s->pos[gv(n, along_s[q][1], i, 0)],
                                sizeof(vec3));
    for (size_t q = 0; q < sizeof along_t / sizeof along_t[0]; q++)
        for (int j = 0; j <= n; j++)
            assert_memory_equal(&s->pos[gv(n, along_t[q][0], n, j)], &s->pos[gv(n, along_t[q][1], 0, j)],
                                sizeof(vec3));
    scene_destroy(&s);
}

static void test_teapot_transform(void **state)
{
    (void)state;
    const int n = 4;
    scene_t *ref = teapot(n, NULL);
    xform_t sc = xform_scale(v3(2, 2, 2)), rz = xform_rotate(2, 90), tr = xform_translate(v3(1, 2, 3));
    xform_t m = xform_mul(&rz, &sc);
    m = xform_mul(&tr, &m);
    scene_t *s = teapot(n, &m);
    assert_int_equal(s->nverts, ref->nverts);
    for (uint32_t i = 0; i < s->nverts; i++) {
        vec3 p = ref->pos[i], q = s->pos[i];
        /* rotate 90 about z: (x, y) -> (-y, x) */
        assert_true(fabs(q.x - (1 - 2 * p.y)) < 1e-12 && fabs(q.y - (2 + 2 * p.x)) < 1e-12 &&
                    fabs(q.z - (3 + 2 * p.z)) < 1e-12);
        vec3 nr = ref->nrm[i], nq = s->nrm[i];
        assert_true(fabs(nq.x + nr.y) < 1e-12 && fabs(nq.y - nr.x) < 1e-12 && fabs(nq.z - nr.z) < 1e-12);
    }
    check_winding(s, 0);
    scene_destroy(&s);

    /* non-uniform scale and a mirror: normals stay unit and outward, the
     * winding follows them */
    xform_t mir = xform_scale(v3(-1, 0.5, 3));
    s = teapot(n, &mir);
    for (uint32_t i = 0; i < s->nverts; i++)
        assert_true(fabs(v3_len(s->nrm[i]) - 1) < 1e-12);
    assert_int_equal(check_winding(s, 0), s->ntris - 8u * n);
    /* body normals still point away from the axis */
    for (int k = 4; k < 12; k++) {
        uint32_t v = gv(n, k, n / 2, n / 2);
        assert_true(s->pos[v].x * s->nrm[v].x + s->pos[v].y * s->nrm[v].y > 0);
    }
    scene_destroy(&s);
    scene_destroy(&ref);
}

/* Committed (BVH), the teapot is smooth and textured everywhere, and rays
 * from inside the body out through every seam direction hit it, from the
 * back side (no cracks between patches); the same rays reversed hit its
 * front. */
static void test_teapot_watertight(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256] = "";
    material_t m = material_default();
    assert_int_equal(scene_add_material(s, &m, err, sizeof err), 0);
    assert_int_equal(mesh_add_teapot(s, 12, NULL, 0, err, sizeof err), 0);
    accel_t *acc = test_commit(s, ACCEL_BVH);
    assert_true(s->effects.smooth);
    for (uint32_t t = 0; t < s->ntris; t++)
        assert_true((s->tris[t].material & (TRI_SMOOTH | TRI_UV)) == (TRI_SMOOTH | TRI_UV));
    const double PI = 3.14159265358979323846;
    vec3 c = v3(0, 0, 1.2);
    int rays = 0;
    for (int ia = 0; ia < 360; ia += 3) { /* azimuths 0, 90, ... lie on seams */
        for (int ie = -24; ie <= 24; ie += 2) {
            double az = ia * PI / 180, el = ie * PI / 180;
            vec3 d = v3(cos(el) * cos(az), cos(el) * sin(az), sin(el));
            if (ia % 90 == 0)
                d = v3(ia == 0 ? cos(el) : ia == 180 ? -cos(el) : 0, ia == 90 ? cos(el) : ia == 270 ? -cos(el) : 0,
                       sin(el));
            ray_t r = {c, d, 0, INFINITY};
            hit_t h;
            assert_true(accel_closest(acc, s, &r, &h, NULL));
            assert_int_equal(PRIM_KIND(h.prim), PRIM_TRI);
            vec3 ng = tri_normal(s, PRIM_INDEX(h.prim));
            assert_true(v3_dot(ng, d) > 0); /* leaving through the back */
            rays++;
            /* and from outside, back along the same line: the front, except
             * towards the spout, whose open end lets rays in */
            if (ia <= 30 || ia >= 330)
                continue;
            vec3 far = v3_madd(c, d, 10);
            ray_t back = {far, v3_neg(d), 0, INFINITY};
            assert_true(accel_closest(acc, s, &back, &h, NULL));
            if (!(v3_dot(tri_normal(s, PRIM_INDEX(h.prim)), back.d) < 0))
                fail_msg("az %d el %d: back face %u (patch %u)", ia, ie, (unsigned)PRIM_INDEX(h.prim),
                         (unsigned)(PRIM_INDEX(h.prim) / 288));
        }
    }
    assert_int_equal(rays, 120 * 25);
    accel_destroy(&acc);
    scene_destroy(&s);
}

static void test_teapot_errors(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256] = "";
    assert_int_equal(mesh_add_teapot(s, 0, NULL, 0, err, sizeof err), -1);
    assert_non_null(strstr(err, "teapot"));
    assert_int_equal(mesh_add_teapot(s, 257, NULL, 0, err, sizeof err), -1);
    assert_non_null(strstr(err, "257"));
    xform_t flat = xform_scale(v3(1, 0, 1));
    err[0] = '\0';
    assert_int_equal(mesh_add_teapot(s, 2, &flat, 0, err, sizeof err), -1);
    assert_non_null(strstr(err, "singular"));
    assert_int_equal(mesh_add_teapot(s, 3, NULL, 0, NULL, 0), 0); /* NULL err is fine */
    assert_int_equal(s->ntris, 2 * 9 * 32);
    scene_destroy(&s);
}

/* ---- OBJ --------------------------------------------------------------- */

static scene_t *obj(const char *text, const xform_t *xf, uint32_t group)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256] = "";
    if (mesh_add_obj(s, "dir/test.obj", text, strlen(text), xf, 7, group, err, sizeof err) != 0)
        fail_msg("obj: %s", err);
    return s;
}

static double total_area(const scene_t *s)
{
    double a = 0;
    for (uint32_t t = 0; t < s->ntris; t++)
        a += 0.5 * v3_len(tri_normal(s, t));
    return a;
}

static const char *QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";

static void test_obj_quad(void **state)
{
    (void)state;
    char text[256];
    snprintf(text, sizeof text, "%sf 1 2 3 4\n", QUAD);
    scene_t *s = obj(text, NULL, 0);
    assert_int_equal(s->ntris, 2);
    assert_int_equal(s->nverts, 4);
    assert_true(fabs(total_area(s) - 1) < 1e-15);
    for (uint32_t t = 0; t < 2; t++) {
        assert_true(tri_normal(s, t).z > 0); /* the file's counter-clockwise winding */
        assert_int_equal(s->tris[t].material & TRI_MAT_MASK, 7);
    }
    /* no normals, no uvs */
    for (uint32_t i = 0; i < s->nverts; i++) {
        assert_true(v3_is_zero(s->nrm[i]));
        assert_true(isnan(s->uv[i].u) && isnan(s->uv[i].v));
    }
    assert_int_equal(s->nobjects, 1);
    assert_int_equal(s->objects[0].ntri, 2);
    assert_int_equal(s->objects[0].group_size, 256);
    assert_string_equal(s->objects[0].name, "test.obj");
    scene_destroy(&s);
}

static void test_obj_concave(void **state)
{
    (void)state;
    /* an L-shaped hexagon, then a notched octagon: one face each */
    const char *text = "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 1 1 0\nv 1 2 0\nv 0 2 0\n"
                       "f 1 2 3 4 5 6\n"
                       "v 0 0 1\nv 3 0 1\nv 3 3 1\nv 2 3 1\nv 2 1 1\nv 1 1 1\nv 1 3 1\nv 0 3 1\n"
                       "f 7 8 9 10 11 12 13 14\n";
    scene_t *s = obj(text, NULL, 0);
    assert_int_equal(s->ntris, 4 + 6);
    assert_true(fabs(total_area(s) - (3.0 + 7.0)) < 1e-12);
    for (uint32_t t = 0; t < s->ntris; t++)
        assert_true(tri_normal(s, t).z > 0);
    scene_destroy(&s);
}

static void test_obj_negative(void **state)
{
    (void)state;
    char text[256];
    snprintf(text, sizeof text, "%sf -4 -3 -2 -1\nv 5 5 5\nf -5 -4 -1\n", QUAD);
    scene_t *s = obj(text, NULL, 0);
    assert_int_equal(s->ntris, 3);
    assert_int_equal(s->nverts, 5);
    assert_true(s->pos[s->tris[2].v[0]].x == 0 && s->pos[s->tris[2].v[2]].x == 5);
    scene_destroy(&s);
}

static void test_obj_normals_uvs(void **state)
{
    (void)state;
    /* v//n: normals, normalised, no uvs */
    const char *vn = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 2\nf 1//1 2//1 3//1\n";
    scene_t *s = obj(vn, NULL, 0);
    assert_int_equal(s->nverts, 3);
    for (uint32_t i = 0; i < 3; i++) {
        assert_true(s->nrm[i].x == 0 && s->nrm[i].y == 0 && s->nrm[i].z == 1);
        assert_true(isnan(s->uv[i].u));
    }
    scene_destroy(&s);

    /* v/t: uvs with v flipped (v = 0 is the top row), no normals */
    const char *vt = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.75\nvt 1 0\nvt 0.5\nf 1/1 2/2 3/3\n";
    s = obj(vt, NULL, 0);
    assert_true(s->uv[s->tris[0].v[0]].u == 0.25 && s->uv[s->tris[0].v[0]].v == 0.25);
    assert_true(s->uv[s->tris[0].v[1]].u == 1 && s->uv[s->tris[0].v[1]].v == 1);
    assert_true(s->uv[s->tris[0].v[2]].u == 0.5 && s->uv[s->tris[0].v[2]].v == 1);
    for (uint32_t i = 0; i < 3; i++)
        assert_true(v3_is_zero(s->nrm[i]));
    scene_destroy(&s);

    /* v/t/n: both; a mixed face keeps what each corner has */
    const char *both = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 1 0\nf 1/1/1 2/1/1 3//1\n";
    s = obj(both, NULL, 0);
    const tri_t *t = &s->tris[0];
    assert_true(s->nrm[t->v[0]].y == 1 && s->uv[t->v[0]].v == 1);
    assert_true(s->nrm[t->v[2]].y == 1 && isnan(s->uv[t->v[2]].u));
    scene_destroy(&s);
}

static void test_obj_sharing(void **state)
{
    (void)state;
    /* a unit cube: 8 positions, 6 quads */
    const char *cube = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                       "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";
    scene_t *s = obj(cube, NULL, 5);
    assert_int_equal(s->ntris, 12);
    assert_int_equal(s->nverts, 8); /* shared, not one per face corner */
    assert_int_equal(s->objects[0].group_size, 5);
    assert_true(fabs(total_area(s) - 6) < 1e-15);
    /* outward winding: the geometric normal points away from the centre */
    for (uint32_t t = 0; t < 12; t++) {
        vec3 c = v3_scale(v3_add(v3_add(s->pos[s->tris[t].v[0]], s->pos[s->tris[t].v[1]]), s->pos[s->tris[t].v[2]]), 1.0 / 3);
        assert_true(v3_dot(tri_normal(s, t), v3_sub(c, v3(0.5, 0.5, 0.5))) > 0);
    }
    scene_destroy(&s);

    /* the same cube with a normal per face: 24 distinct (v, vn) pairs */
    const char *flat = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                       "vn 0 0 -1\nvn 0 0 1\nvn 0 -1 0\nvn 1 0 0\nvn 0 1 0\nvn -1 0 0\n"
                       "f 1//1 4//1 3//1 2//1\nf 5//2 6//2 7//2 8//2\nf 1//3 2//3 6//3 5//3\n"
                       "f 2//4 3//4 7//4 6//4\nf 3//5 4//5 8//5 7//5\nf 4//6 1//6 5//6 8//6\n";
    s = obj(flat, NULL, 0);
    assert_int_equal(s->ntris, 12);
    assert_int_equal(s->nverts, 24);
    assert_true(check_winding(s, 0) == 12);
    scene_destroy(&s);
}

static void test_obj_syntax(void **state)
{
    (void)state;
    /* comments, blank lines, CRLF, tabs, ignored statements, a trailing
     * comment, a continued line, no final newline */
    const char *text = "# a comment\r\n"
                       "\r\n"
                       "mtllib x.mtl\r\n"
                       "o thing\r\ng group\r\ns 1\r\nusemtl red\r\n"
                       "v 0 0 0 1.0\r\n"
                       "v\t1 0 0   # the second vertex\r\n"
                       "v 1 1 0 0.5 0.5 0.5\r\n"
                       "v 0 1 0\r\n"
                       "   \t \r\n"
                       "l 1 2\r\np 3\r\nvp 0.5\r\n"
                       "f 1 2 \\\r\n 3 4";
    scene_t *s = obj(text, NULL, 0);
    assert_int_equal(s->ntris, 2);
    assert_int_equal(s->nverts, 4);
    scene_destroy(&s);
}

static void test_obj_transform(void **state)
{
    (void)state;
    const char *text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n";
    xform_t sc = xform_scale(v3(2, 3, 4)), tr = xform_translate(v3(10, 0, 0));
    xform_t m = xform_mul(&tr, &sc);
    scene_t *s = obj(text, &m, 0);
    assert_true(s->pos[s->tris[0].v[1]].x == 12 && s->pos[s->tris[0].v[2]].y == 3);
    assert_true(s->nrm[0].z == 1);
    scene_destroy(&s);

    /* a mirror turns the winding over so that it still agrees with the
     * (transformed) normals */
    xform_t mir = xform_scale(v3(-1, 1, 1));
    s = obj(text, &mir, 0);
    assert_true(tri_normal(s, 0).z > 0);
    assert_true(s->nrm[0].z == 1);
    assert_int_equal(check_winding(s, 0), 1);
    scene_destroy(&s);
}

/* Loads text expecting failure with exactly message want; the scene must
 * be left as it was (here: holding one triangle from before). */
static void expect_error(const char *text, const char *want)
{
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256] = "";
    const char *pre = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    assert_int_equal(mesh_add_obj(s, "pre.obj", pre, strlen(pre), NULL, 0, 0, err, sizeof err), 0);
    uint32_t nt = s->ntris, nv = s->nverts, no = s->nobjects;
    int rc = mesh_add_obj(s, "bad.obj", text, strlen(text), NULL, 0, 0, err, sizeof err);
    assert_int_equal(rc, -1);
    assert_string_equal(err, want);
    assert_int_equal(s->ntris, nt);
    assert_int_equal(s->nverts, nv);
    assert_int_equal(s->nobjects, no);
    scene_destroy(&s);
}

static void test_obj_errors(void **state)
{
    (void)state;
    const char *tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"; /* lines 1-3 */
    char text[512];
#define WITH(fmt) (snprintf(text, sizeof text, "%s" fmt, tri), text)
    expect_error("v 0 0 0\nv 1 abc 0\n", "bad.obj:2: malformed number 'abc'");
    expect_error("v 0 0 0\nv 1 1.5e 0\n", "bad.obj:2: malformed number '1.5e'");
    expect_error("# one\n\nv 1 2\n", "bad.obj:3: 'v' needs 3 numbers, got 2");
    expect_error("v 1 2 3 4 5 6 7 8\n", "bad.obj:1: 'v' takes at most 7 numbers");
    expect_error("vn 0 1\n", "bad.obj:1: 'vn' needs 3 numbers, got 2");
    expect_error("vt\n", "bad.obj:1: 'vt' needs 1 number, got 0");
    expect_error("v 0 0 inf\n", "bad.obj:1: non-finite number 'inf'");
    expect_error("v 0 nan 0\n", "bad.obj:1: non-finite number 'nan'");
    expect_error("vn 1e999 0 0\n", "bad.obj:1: non-finite number '1e999'");
    expect_error(WITH("f 1 2\n"), "bad.obj:4: face has 2 vertices, needs at least 3");
    expect_error(WITH("f\n"), "bad.obj:4: face has 0 vertices, needs at least 3");
    expect_error(WITH("f 1 2 0\n"), "bad.obj:4: vertex index 0 in '0' (OBJ indices start at 1)");
    expect_error(WITH("f 1 2 40\n"), "bad.obj:4: vertex index 40 out of range (3 vertices)");
    expect_error(WITH("f 1 2 -4\n"), "bad.obj:4: vertex index -4 out of range (3 vertices)");
    expect_error(WITH("vt 0 0\nf 1/1 2/2 3/1\n"), "bad.obj:5: texture index 2 out of range (1 texture coordinates)");
    expect_error(WITH("f 1/0 2 3\n"), "bad.obj:4: texture index 0 in '1/0' (OBJ indices start at 1)");
    expect_error(WITH("vn 0 0 1\nf 1//1 2//1 3//2\n"), "bad.obj:5: normal index 2 out of range (1 normals)");
    expect_error(WITH("f 1/1/1/1 2 3\n"), "bad.obj:4: malformed face vertex '1/1/1/1'");
    expect_error(WITH("f 1/ 2 3\n"), "bad.obj:4: malformed face vertex '1/'");
    expect_error(WITH("f 1// 2 3\n"), "bad.obj:4: malformed face vertex '1//'");
    expect_error(WITH("f a 2 3\n"), "bad.obj:4: malformed face vertex 'a'");
    expect_error(WITH("f 1 2 3x\n"), "bad.obj:4: malformed face vertex '3x'");
    /* defined below the face is out of range at the face */
    expect_error("v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n", "bad.obj:3: vertex index 3 out of range (2 vertices)");
    expect_error("v 0 0 0\r\n\r\nbogus 1 2\r\n", "bad.obj:3: unknown statement 'bogus'");
    expect_error("cstype bezier\n", "bad.obj:1: free-form geometry ('cstype') is not supported");
    /* a continued line reports its first line */
    expect_error("v 0 \\\n 0\nv 0 0 0\n", "bad.obj:1: 'v' needs 3 numbers, got 2");
    expect_error("# nothing\n\n", "bad.obj: no faces");
    expect_error("", "bad.obj: no faces");
#undef WITH
}

static void test_obj_nul_and_bad_xform(void **state)
{
    (void)state;
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256];
    const char text[] = "v 0 0 0\nv 1\0 0 0\n";
    assert_int_equal(mesh_add_obj(s, "n.obj", text, sizeof text - 1, NULL, 0, 0, err, sizeof err), -1);
    assert_string_equal(err, "n.obj:2: NUL byte in the text");
    xform_t zero = xform_scale(v3(0, 1, 1));
    const char *ok = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    assert_int_equal(mesh_add_obj(s, "z.obj", ok, strlen(ok), &zero, 0, 0, err, sizeof err), -1);
    assert_non_null(strstr(err, "z.obj"));
    assert_int_equal(s->ntris, 0);
    scene_destroy(&s);
}

static void test_obj_face_limit(void **state)
{
    (void)state;
    /* 8192 vertices on a circle in one face are fine, 8193 are refused */
    static char text[8193 * 48 + 8193 * 8 + 64];
    for (int n = 8192; n <= 8193; n++) {
        size_t l = 0;
        for (int i = 0; i < n; i++)
            l += (size_t)snprintf(text + l, sizeof text - l, "v %.17g %.17g 0\n", cos(2 * 3.141592653589793 * i / n),
                                  sin(2 * 3.141592653589793 * i / n));
        l += (size_t)snprintf(text + l, sizeof text - l, "f");
        for (int i = 1; i <= n; i++)
            l += (size_t)snprintf(text + l, sizeof text - l, " %d", i);
        l += (size_t)snprintf(text + l, sizeof text - l, "\n");
        assert_true(l < sizeof text);
        scene_t *s = scene_new();
        assert_non_null(s);
        char err[256] = "";
        int rc = mesh_add_obj(s, "big.obj", text, l, NULL, 0, 0, err, sizeof err);
        if (n == 8192) {
            assert_int_equal(rc, 0);
            assert_int_equal(s->ntris, 8190);
        } else {
            assert_int_equal(rc, -1);
            assert_string_equal(err, "big.obj:8194: face has more than 8192 vertices");
            assert_int_equal(s->ntris, 0);
        }
        scene_destroy(&s);
    }
}

static void test_obj_asset(void **state)
{
    (void)state;
    /* the icosphere shipped in scenes/assets: closed, outward, unit normals */
    FILE *f = fopen("scenes/assets/icosphere.obj", "rb");
    assert_non_null(f);
    static char buf[1 << 16];
    size_t len = fread(buf, 1, sizeof buf, f);
    fclose(f);
    assert_true(len > 0 && len < sizeof buf);
    scene_t *s = scene_new();
    assert_non_null(s);
    char err[256] = "";
    if (mesh_add_obj(s, "icosphere.obj", buf, len, NULL, 0, 0, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(s->ntris, 320);
    double vol = 0;
    for (uint32_t t = 0; t < s->ntris; t++) {
        const tri_t *tr = &s->tris[t];
        vol += v3_dot(s->pos[tr->v[0]], v3_cross(s->pos[tr->v[1]], s->pos[tr->v[2]])) / 6;
    }
    /* a subdivided icosahedron inscribed in the unit sphere: a bit under 4/3 pi */
    assert_true(vol > 4.0 && vol < 4.18879);
    assert_int_equal(check_winding(s, 0), 320);
    for (uint32_t i = 0; i < s->nverts; i++)
        assert_true(fabs(v3_len(s->nrm[i]) - 1) < 1e-6 && !isnan(s->uv[i].u));
    scene_destroy(&s);

    /* the cube: quads with a normal and uvs per face -> 24 vertices */
    f = fopen("scenes/assets/cube.obj", "rb");
    assert_non_null(f);
    len = fread(buf, 1, sizeof buf, f);
    fclose(f);
    s = scene_new();
    assert_non_null(s);
    if (mesh_add_obj(s, "cube.obj", buf, len, NULL, 0, 0, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(s->ntris, 12);
    assert_int_equal(s->nverts, 24);
    assert_int_equal(check_winding(s, 0), 12);
    assert_true(fabs(total_area(s) - 24) < 1e-12);
    scene_destroy(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_teapot_counts),     cmocka_unit_test(test_teapot_normals_unit),
        cmocka_unit_test(test_teapot_bounds),     cmocka_unit_test(test_teapot_outward),
        cmocka_unit_test(test_teapot_winding),    cmocka_unit_test(test_teapot_seams),
        cmocka_unit_test(test_teapot_transform),  cmocka_unit_test(test_teapot_errors),
        cmocka_unit_test(test_teapot_watertight),
        cmocka_unit_test(test_obj_quad),          cmocka_unit_test(test_obj_concave),
        cmocka_unit_test(test_obj_negative),      cmocka_unit_test(test_obj_normals_uvs),
        cmocka_unit_test(test_obj_sharing),       cmocka_unit_test(test_obj_syntax),
        cmocka_unit_test(test_obj_transform),     cmocka_unit_test(test_obj_errors),
        cmocka_unit_test(test_obj_nul_and_bad_xform), cmocka_unit_test(test_obj_asset),
        cmocka_unit_test(test_obj_face_limit),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
