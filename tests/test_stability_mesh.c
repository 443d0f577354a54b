/*
 * test_stability_mesh.c - no ray escapes a closed mesh through its edges
 * or vertices, near the origin and far from it.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "accel/accel.h"
#include "scene/scene.h"
#include "support/commit.h"

/* Icosphere with shared vertices: level 4 = 5120 triangles. */
typedef struct ico {
    vec3 *v;
    int nv, cap;
    int (*f)[3];
    int nf;
} ico_t;

static int ico_vertex(ico_t *m, vec3 p)
{
    if (m->nv == m->cap) {
        m->cap = m->cap ? m->cap * 2 : 64;
        m->v = realloc(m->v, sizeof(vec3) * (size_t)m->cap);
        assert_non_null(m->v);
    }
    m->v[m->nv] = v3_norm(p);
    return m->nv++;
}

/* Midpoint of edge (a, b), shared between the two faces of the edge. */
static int ico_mid(const int *cache, int ncache, int a, int b)
{
    int lo = a < b ? a : b, hi = a < b ? b : a;
    for (int i = 0; i < ncache; i += 3)
        if (cache[i] == lo && cache[i + 1] == hi)
            return cache[i + 2];
    return -1;
}

static void ico_build(ico_t *m, int levels)
{
    memset(m, 0, sizeof *m);
    double t = (1.0 + sqrt(5.0)) / 2.0;
    const double p[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                             {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                             {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    static const int f0[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                  {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                  {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                  {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    for (int i = 0; i < 12; i++)
        ico_vertex(m, v3(p[i][0], p[i][1], p[i][2]));
    m->f = malloc(sizeof(*m->f) * 20);
    memcpy(m->f, f0, sizeof f0);
    m->nf = 20;
    for (int l = 0; l < levels; l++) {
        int (*nf)[3] = malloc(sizeof(*nf) * (size_t)m->nf * 4);
        int *cache = malloc(sizeof(int) * 3 * (size_t)m->nf * 3);
        int nc = 0;
        assert_non_null(nf);
        assert_non_null(cache);
        for (int i = 0; i < m->nf; i++) {
            int mid[3];
            for (int k = 0; k < 3; k++) {
                int a = m->f[i][k], b = m->f[i][(k + 1) % 3];
                int x = ico_mid(cache, nc, a, b);
                if (x < 0) {
                    x = ico_vertex(m, v3_scale(v3_add(m->v[a], m->v[b]), 0.5));
                    cache[nc++] = a < b ? a : b;
                    cache[nc++] = a < b ? b : a;
                    cache[nc++] = x;
                }
                mid[k] = x;
            }
            int a = m->f[i][0], b = m->f[i][1], c = m->f[i][2];
            int q[4][3] = {{a, mid[0], mid[2]}, {b, mid[1], mid[0]}, {c, mid[2], mid[1]},
                           {mid[0], mid[1], mid[2]}};
            memcpy(nf[i * 4], q, sizeof q);
        }
        free(m->f);
        free(cache);
        m->f = nf;
        m->nf *= 4;
    }
}

/* Naive tests (Moller-Trumbore with an epsilon on u, v) let rays through
 * exactly at shared edges and vertices; in float, a mesh far from the
 * origin leaks many more. Pass: from the centre of a closed icosphere of
 * 5120 triangles, rays aimed exactly at every vertex and every edge
 * midpoint all hit the mesh, at radius 1 around the origin and at radius
 * 100 around (1e5, -1e5, 1e5). */
static void test_no_escape(void **state)
{
    (void)state;
    ico_t m;
    ico_build(&m, 4);
    assert_int_equal(m.nf, 5120);
    const struct {
        vec3 c;
        double r;
    } places[] = {{{0, 0, 0}, 1}, {{1e5, -1e5, 1e5}, 100}, {{3e5, 2e5, -1e5}, 1}};
    for (size_t pi = 0; pi < sizeof places / sizeof places[0]; pi++) {
        char err[256];
        scene_t *s = scene_new();
        material_t mat = material_default();
        assert_int_equal(scene_add_material(s, &mat, err, sizeof err), 0);
        vec3 c = places[pi].c;
        double r = places[pi].r;
        for (int i = 0; i < m.nv; i++)
            assert_true(scene_add_vertex(s, v3_madd(c, m.v[i], r), NULL, NULL, err, sizeof err) >=
                        0);
        for (int i = 0; i < m.nf; i++)
            assert_true(scene_add_tri(s, (uint32_t)m.f[i][0], (uint32_t)m.f[i][1],
                                      (uint32_t)m.f[i][2], 0, err, sizeof err) >= 0);
        assert_int_equal(scene_add_object(s, 0, 256, "icosphere", err, sizeof err), 0);
        accel_t *acc = test_commit(s, ACCEL_BVH);
        int escaped = 0, aimed = 0;
        for (int i = 0; i < m.nf; i++) {
            for (int k = 0; k < 3; k++) {
                int a = m.f[i][k], b = m.f[i][(k + 1) % 3];
                vec3 pa = s->pos[a], pb = s->pos[b];
                vec3 targets[2] = {pa, v3_scale(v3_add(pa, pb), 0.5)};
                for (int j = 0; j < 2; j++) {
                    ray_t ray = {c, v3_norm(v3_sub(targets[j], c)), 0, INFINITY};
                    hit_t h;
                    aimed++;
                    if (!accel_closest(acc, s, &ray, &h, NULL) || !isfinite(h.t))
                        escaped++;
                    else
                        assert_true(fabs(h.t - r) < 0.01 * r); /* on the sphere */
                }
            }
        }
        assert_int_equal(aimed, 5120 * 6);
        assert_int_equal(escaped, 0);
        accel_destroy(&acc);
        scene_destroy(&s);
    }
    free(m.v);
    free(m.f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_no_escape),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
