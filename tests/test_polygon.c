/*
 * test_polygon.c - ear clipping: convex, concave, collinear, duplicate
 * points, holes through a bridge, either winding, large polygons.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include <cmocka.h>

#include "base/xform.h"
#include "scene/polygon.h"

#include "support/rng.h"

#define PI 3.14159265358979323846

static double tri_area(vec3 a, vec3 b, vec3 c) { return 0.5 * v3_len(v3_cross(v3_sub(b, a), v3_sub(c, a))); }

/* Crossing-number point-in-polygon test in the xy plane. */
static int inside_xy(const vec3 *p, int n, double x, double y)
{
    int in = 0;
    for (int i = 0, j = n - 1; i < n; j = i++) {
        if ((p[i].y > y) != (p[j].y > y)) {
            double xc = p[j].x + (y - p[j].y) * (p[i].x - p[j].x) / (p[i].y - p[j].y);
            if (x < xc)
                in = !in;
        }
    }
    return in;
}

/* Triangulates p and checks the contract: at most n - 2 triangles, valid
 * distinct indices, every triangle has the polygon's winding and a positive
 * area, the areas sum to the polygon's (1e-9 relative) and to expect (when
 * > 0), and (for polygons in the xy plane) every centroid is inside.
 * Returns the number of triangles. */
static int check_poly(const vec3 *p, int n, double expect, int planar_xy)
{
    int(*t)[3] = malloc(sizeof *t * (size_t)(n - 2));
    assert_non_null(t);
    int nt = polygon_triangulate(p, n, t);
    assert_true(nt >= 1);
    assert_true(nt <= n - 2);
    vec3 av = polygon_area_vector(p, n);
    double area = v3_len(av), sum = 0;
    for (int i = 0; i < nt; i++) {
        for (int k = 0; k < 3; k++) {
            assert_true(t[i][k] >= 0 && t[i][k] < n);
        }
        assert_true(t[i][0] != t[i][1] && t[i][1] != t[i][2] && t[i][0] != t[i][2]);
        vec3 a = p[t[i][0]], b = p[t[i][1]], c = p[t[i][2]];
        vec3 tn = v3_cross(v3_sub(b, a), v3_sub(c, a));
        assert_true(v3_dot(tn, av) > 0); /* same winding as the polygon */
        sum += tri_area(a, b, c);
        if (planar_xy) {
            double cx = (a.x + b.x + c.x) / 3, cy = (a.y + b.y + c.y) / 3;
            assert_true(inside_xy(p, n, cx, cy));
        }
    }
    assert_true(fabs(sum - area) <= 1e-9 * area);
    if (expect > 0)
        assert_true(fabs(sum - expect) <= 1e-9 * expect);
    free(t);
    return nt;
}

static void reverse(vec3 *p, int n)
{
    for (int i = 0, j = n - 1; i < j; i++, j--) {
        vec3 tmp = p[i];
        p[i] = p[j];
        p[j] = tmp;
    }
}

static void test_area_vector(void **state)
{
    (void)state;
    vec3 sq[4] = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, 0}};
    vec3 a = polygon_area_vector(sq, 4);
    assert_true(a.x == 0 && a.y == 0 && a.z == 4);
    reverse(sq, 4);
    a = polygon_area_vector(sq, 4);
    assert_true(a.z == -4);
    /* vertical square in the xz plane, far from the origin */
    vec3 v[4] = {{1e6, 5, 1e6}, {1e6 + 1, 5, 1e6}, {1e6 + 1, 5, 1e6 + 1}, {1e6, 5, 1e6 + 1}};
    a = polygon_area_vector(v, 4);
    assert_true(fabs(a.y + 1) < 1e-12 && a.x == 0 && a.z == 0);
}

static void test_bad_count(void **state)
{
    (void)state;
    vec3 p[2] = {{0, 0, 0}, {1, 0, 0}};
    int t[1][3];
    assert_int_equal(polygon_triangulate(p, 2, t), -1);
    assert_int_equal(polygon_triangulate(p, 0, t), -1);
}

static void test_degenerate(void **state)
{
    (void)state;
    int t[4][3];
    vec3 line[5] = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {3, 3, 3}, {1.5, 1.5, 1.5}};
    assert_int_equal(polygon_triangulate(line, 5, t), 0);
    vec3 point[3] = {{1, 2, 3}, {1, 2, 3}, {1, 2, 3}};
    assert_int_equal(polygon_triangulate(point, 3, t), 0);
    vec3 nan_poly[3] = {{0, 0, 0}, {1, 0, 0}, {0, NAN, 0}};
    assert_int_equal(polygon_triangulate(nan_poly, 3, t), 0);
}

static void test_triangle(void **state)
{
    (void)state;
    vec3 p[3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    int t[1][3];
    assert_int_equal(polygon_triangulate(p, 3, t), 1);
    assert_int_equal(t[0][0] + t[0][1] + t[0][2], 3);
    assert_int_equal(check_poly(p, 3, 0.5, 1), 1);
}

static void test_convex(void **state)
{
    (void)state;
    vec3 hex[6];
    for (int i = 0; i < 6; i++)
        hex[i] = v3(cos(i * PI / 3), sin(i * PI / 3), 0);
    double a = 1.5 * sqrt(3.0);
    assert_int_equal(check_poly(hex, 6, a, 1), 4);
    reverse(hex, 6);
    assert_int_equal(check_poly(hex, 6, a, 1), 4);
}

static void test_concave_l(void **state)
{
    (void)state;
    vec3 l[6] = {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}, {1, 2, 0}, {0, 2, 0}};
    assert_int_equal(check_poly(l, 6, 3.0, 1), 4);
    reverse(l, 6);
    assert_int_equal(check_poly(l, 6, 3.0, 1), 4);
    /* start the ring at the reflex vertex */
    vec3 r[6] = {{1, 1, 0}, {1, 2, 0}, {0, 2, 0}, {0, 0, 0}, {2, 0, 0}, {2, 1, 0}};
    assert_int_equal(check_poly(r, 6, 3.0, 1), 4);
}

static void star(vec3 *s, double ri)
{
    for (int i = 0; i < 10; i++) {
        double ang = PI / 2 + i * PI / 5, r = (i % 2) ? ri : 1.0;
        s[i] = v3(r * cos(ang), r * sin(ang), 0);
    }
}

static void test_star(void **state)
{
    (void)state;
    /* five-pointed star, outer radius 1, inner radius ri: area is 10
     * triangles centre-outer-inner of 0.5 * 1 * ri * sin(36 deg) each */
    vec3 s[10];
    star(s, 0.5);
    assert_int_equal(check_poly(s, 10, 5 * 0.5 * sin(PI / 5), 1), 8);
    reverse(s, 10);
    assert_int_equal(check_poly(s, 10, 5 * 0.5 * sin(PI / 5), 1), 8);
    /* the pentagram: every inner point lies on the line through two tips,
     * so clipping a tip leaves (rounded) collinear triples behind */
    double ri = 0.381966011250105;
    star(s, ri);
    int nt = check_poly(s, 10, 5 * ri * sin(PI / 5), 1);
    assert_true(nt >= 5);
    reverse(s, 10);
    nt = check_poly(s, 10, 5 * ri * sin(PI / 5), 1);
    assert_true(nt >= 5);
}

/* Gear-like outline: square teeth of depth 0.2 on a circle; four
 * points per tooth. */
static int gear(vec3 *g, int teeth)
{
    int n = 0;
    for (int k = 0; k < teeth; k++) {
        double a0 = 2 * PI * k / teeth, da = 2 * PI / teeth / 4;
        g[n++] = v3(cos(a0), sin(a0), 0);
        g[n++] = v3(1.2 * cos(a0 + da), 1.2 * sin(a0 + da), 0);
        g[n++] = v3(1.2 * cos(a0 + 2 * da), 1.2 * sin(a0 + 2 * da), 0);
        g[n++] = v3(cos(a0 + 3 * da), sin(a0 + 3 * da), 0);
    }
    return n;
}

static void test_gear(void **state)
{
    (void)state;
    vec3 g[4 * 40];
    int n = gear(g, 12); /* 48 points: the on-stack path */
    assert_int_equal(check_poly(g, n, 0, 1), n - 2);
    n = gear(g, 40); /* 160 points: the malloc path */
    assert_int_equal(check_poly(g, n, 0, 1), n - 2);
    reverse(g, n);
    assert_int_equal(check_poly(g, n, 0, 1), n - 2);
}

static void test_collinear(void **state)
{
    (void)state;
    /* 2x2 square with the midpoint of every edge: all 8 vertices used */
    vec3 sq[8] = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {2, 1, 0}, {2, 2, 0}, {1, 2, 0}, {0, 2, 0}, {0, 1, 0}};
    assert_int_equal(check_poly(sq, 8, 4.0, 1), 6);
    /* a long run of collinear points along one edge */
    vec3 fan[12];
    for (int i = 0; i <= 10; i++)
        fan[i] = v3(i * 0.1, 0, 0);
    fan[11] = v3(0.5, 1, 0);
    assert_int_equal(check_poly(fan, 12, 0.5, 1), 10);
    /* concave with collinear points on the reflex corner's edges */
    vec3 l[8] = {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1.5, 1, 0}, {1, 1, 0}, {1, 1.5, 0}, {1, 2, 0}, {0, 2, 0}};
    assert_int_equal(check_poly(l, 8, 3.0, 1), 6);
}

static void test_duplicates(void **state)
{
    (void)state;
    vec3 sq[6] = {{0, 0, 0}, {0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {2, 2, 0}, {0, 2, 0}};
    int nt = check_poly(sq, 6, 4.0, 1);
    assert_true(nt >= 2);
    /* closing point repeated (as some exporters write it) */
    vec3 cl[5] = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, 0}, {0, 0, 0}};
    assert_int_equal(check_poly(cl, 5, 4.0, 1), 2);
    /* a zero-area spike sticking out of an edge */
    vec3 sp[6] = {{0, 0, 0}, {1, 0, 0}, {1, -1, 0}, {1, 0, 0}, {2, 0, 0}, {1, 1, 0}};
    check_poly(sp, 6, 1.0, 0);
}

static void test_hole_bridge(void **state)
{
    (void)state;
    /* 4x4 square with a 2x2 hole, joined by a two-way bridge edge */
    vec3 p[10] = {{0, 0, 0}, {4, 0, 0}, {4, 4, 0}, {0, 4, 0}, {0, 1, 0},
                  {1, 1, 0}, {1, 3, 0}, {3, 3, 0}, {3, 1, 0}, {1, 1, 0}};
    /* the hole runs clockwise; then back along the bridge to (0,1) */
    vec3 q[11];
    for (int i = 0; i < 10; i++)
        q[i] = p[i];
    q[10] = v3(0, 1, 0);
    int t[9][3];
    int nt = polygon_triangulate(q, 11, t);
    assert_true(nt > 0);
    double sum = 0;
    for (int i = 0; i < nt; i++) {
        vec3 a = q[t[i][0]], b = q[t[i][1]], c = q[t[i][2]];
        assert_true(v3_cross(v3_sub(b, a), v3_sub(c, a)).z > 0);
        sum += tri_area(a, b, c);
        /* no triangle covers the hole: its centroid is outside (1,3)^2 */
        double cx = (a.x + b.x + c.x) / 3, cy = (a.y + b.y + c.y) / 3;
        assert_false(cx > 1 && cx < 3 && cy > 1 && cy < 3);
    }
    assert_true(fabs(sum - 12.0) < 1e-9 * 12.0);
}

static void test_tilted_far(void **state)
{
    (void)state;
    /* the L shape rotated out of every coordinate plane and moved far away */
    vec3 l[6] = {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}, {1, 2, 0}, {0, 2, 0}};
    xform_t r1 = xform_rotate(0, 37), r2 = xform_rotate(1, -58), tr = xform_translate(v3(1e5, -3e4, 7e3));
    xform_t m = xform_mul(&r2, &r1);
    m = xform_mul(&tr, &m);
    vec3 p[6];
    for (int i = 0; i < 6; i++)
        p[i] = xform_point(&m, l[i]);
    assert_int_equal(check_poly(p, 6, 3.0, 0), 4);
    reverse(p, 6);
    assert_int_equal(check_poly(p, 6, 3.0, 0), 4);
    /* the gear in the yz plane */
    vec3 g[48], h[48];
    int n = gear(g, 12);
    for (int i = 0; i < n; i++)
        h[i] = v3(2.5, g[i].x, g[i].y);
    assert_int_equal(check_poly(h, n, 0, 0), n - 2);
}

/* Random star-shaped polygons (sorted angles, random radii: always
 * simple), with some points repeated or put on a ray's previous radius. */
static void test_random_star_shaped(void **state)
{
    (void)state;
    uint64_t seed = 0x9e3779b97f4a7c15u;
    vec3 p[200];
    for (int round = 0; round < 200; round++) {
        int n = 3 + round % 150;
        for (int i = 0; i < n; i++) {
            uint64_t x = rng_next(&seed);
            double r = 0.1 + (double)(x >> 11) / 9007199254740992.0;
            double ang = 2 * PI * (i + 0.5 * (double)((x >> 3) & 0xff) / 256.0) / n;
            p[i] = v3(r * cos(ang), r * sin(ang), 0);
            if (i > 0 && (x & 0x700) == 0)
                p[i] = p[i - 1]; /* duplicate */
        }
        if (v3_len(polygon_area_vector(p, n)) > 0)
            check_poly(p, n, 0, 1);
    }
}

/* ---- random simple polygons on a small integer grid ----------------------
 * Random points untangled by 2-opt moves until no two edges touch: simple
 * polygons, concave, full of collinear vertices and edges. */

static double orient2(vec3 a, vec3 b, vec3 c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); }

static int on_box(vec3 a, vec3 b, vec3 p)
{
    return fmin(a.x, b.x) <= p.x && p.x <= fmax(a.x, b.x) && fmin(a.y, b.y) <= p.y && p.y <= fmax(a.y, b.y);
}

/* Do closed segments ab and cd meet? (exact: integer coordinates) */
static int segs_meet(vec3 a, vec3 b, vec3 c, vec3 d)
{
    double d1 = orient2(c, d, a), d2 = orient2(c, d, b), d3 = orient2(a, b, c), d4 = orient2(a, b, d);
    if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0)))
        return 1;
    return (d1 == 0 && on_box(c, d, a)) || (d2 == 0 && on_box(c, d, b)) || (d3 == 0 && on_box(a, b, c)) ||
           (d4 == 0 && on_box(a, b, d));
}

/* Untangles p in place; 1 when it ends simple (no duplicate points, no
 * fold back along an edge, no two non-adjacent edges meeting). */
static int untangle(vec3 *p, int n)
{
    for (int it = 0; it < 200; it++) {
        int found = 0;
        for (int i = 0; i < n && !found; i++) {
            for (int j = i + 1; j < n && !found; j++) {
                int i2 = (i + 1) % n, j2 = (j + 1) % n;
                if (i2 == j || j2 == i || !segs_meet(p[i], p[i2], p[j], p[j2]))
                    continue;
                found = 1;
                reverse(p + i2, j - i2 + 1);
            }
        }
        if (!found) {
            for (int i = 0; i < n; i++) {
                vec3 a = p[(i + n - 1) % n], b = p[i], c = p[(i + 1) % n];
                if ((b.x == c.x && b.y == c.y) ||
                    (orient2(a, b, c) == 0 && (b.x - a.x) * (c.x - b.x) + (b.y - a.y) * (c.y - b.y) < 0))
                    return 0;
            }
            return 1;
        }
    }
    return 0;
}

static void test_random_simple(void **state)
{
    (void)state;
    uint64_t seed = 88172645463325252u;
    int tested = 0, with_collinear = 0;
    for (int round = 0; round < 20000; round++) {
        vec3 p[20];
        uint64_t x = rng_next(&seed);
        int n = 3 + (int)(x % 14), g = 3 + (int)((x >> 8) % 6);
        for (int i = 0; i < n; i++) {
            x = rng_next(&seed);
            p[i] = v3((double)((x >> 3) % (uint64_t)g), (double)((x >> 23) % (uint64_t)g), 0);
        }
        if (!untangle(p, n) || !(v3_len(polygon_area_vector(p, n)) > 0))
            continue;
        tested++;
        for (int i = 0; i < n; i++)
            if (orient2(p[(i + n - 1) % n], p[i], p[(i + 1) % n]) == 0) {
                with_collinear++;
                break;
            }
        check_poly(p, n, 0, 1);
    }
    /* the generator must really produce what the test is about */
    print_message("%d simple polygons, %d with collinear vertices\n", tested, with_collinear);
    assert_true(tested > 1000);
    assert_true(with_collinear > 100);
}

/* The exact triangles, in order, of a small self-intersecting polygon,
 * as the ear clipper gave them before its turns and ear tests were
 * cached per vertex: here an ear found blocked must be tested again once
 * its blocker is clipped (a cache that kept it blocked fails here). */
static void test_cached_ears_exact(void **state)
{
    (void)state;
    const vec3 p[] = {{5, 1, 0}, {3, 1, 0}, {2, 0, 0}, {4, 1, 0}, {4, 0, 0}, {1, 3, 0}};
    int t[4][3];
    assert_int_equal(polygon_triangulate(p, 6, t), 2);
    const int want[2][3] = {{2, 3, 4}, {5, 0, 1}};
    for (int i = 0; i < 2; i++)
        for (int k = 0; k < 3; k++)
            assert_int_equal(t[i][k], want[i][k]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_area_vector), cmocka_unit_test(test_bad_count),
        cmocka_unit_test(test_degenerate),  cmocka_unit_test(test_triangle),
        cmocka_unit_test(test_convex),      cmocka_unit_test(test_concave_l),
        cmocka_unit_test(test_star),        cmocka_unit_test(test_gear),
        cmocka_unit_test(test_collinear),   cmocka_unit_test(test_duplicates),
        cmocka_unit_test(test_hole_bridge), cmocka_unit_test(test_tilted_far),
        cmocka_unit_test(test_random_star_shaped),
        cmocka_unit_test(test_random_simple),
        cmocka_unit_test(test_cached_ears_exact),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
