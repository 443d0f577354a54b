/*
 * polygon.c - ear-clipping triangulation of planar polygons.
 *
 * The polygon is projected onto the coordinate plane its normal is most
 * aligned with, oriented so that it runs counter-clockwise there. Ears are
 * clipped from a circular doubly linked list of the remaining vertices.
 * Every triangle emitted is strictly counter-clockwise in the projection,
 * so it keeps the polygon's winding and never has zero area; zero-area
 * vertices (collinear or duplicate points, spikes) are dropped without a
 * triangle when nothing else can be clipped, which preserves the area.
 *
 * Each step takes the first vertex that a tier accepts, trying in order:
 *   0. drop a duplicate point or the tip of a zero-area spike;
 *   1. convex vertex whose triangle holds no other vertex, boundary included;
 *   2. drop a vertex with zero turn (collinear / duplicate): area-preserving;
 *   3. convex vertex whose triangle holds no other vertex strictly inside
 *      (a vertex touching the diagonal is allowed: weakly simple remainder);
 *   4. any convex vertex (self-intersecting input: best effort);
 *   5. drop any vertex (nothing convex is left: only reachable for
 *      self-intersecting input), which guarantees termination.
 */
#include "scene/polygon.h"

#include <stdlib.h>

/* 2D point in the projection plane. */
typedef struct pt2 {
    double x, y;
} pt2;

/* Polygons up to this size are triangulated without malloc. */
enum { POLY_STACK = 64 };

/* Twice the signed area of triangle (a, b, c): > 0 counter-clockwise. */
static double orient(pt2 a, pt2 b, pt2 c)
{
    return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

static int same(pt2 a, pt2 b) { return a.x == b.x && a.y == b.y; }

/* Working state: the remaining vertices as a circular list. */
typedef struct ring {
    const pt2 *q; /* projected points, indexed like the input */
    int *next, *prev;
    int count;    /* vertices still in the ring */
} ring_t;

/* Turn at ring vertex i: > 0 convex, < 0 reflex, 0 straight (collinear
 * or duplicate). Turns below 1e-12 of the edge lengths' product (angles
 * under about 1e-12 rad) count as straight: the sign of a rounded near-zero
 * cross product means nothing, and a triangle clipped there would be a
 * sliver of either winding. */
static double turn(const ring_t *r, int i)
{
    pt2 a = r->q[r->prev[i]], b = r->q[i], c = r->q[r->next[i]];
    double t = orient(a, b, c);
    double e1 = fmax(fabs(b.x - a.x), fabs(b.y - a.y)), e2 = fmax(fabs(c.x - b.x), fabs(c.y - b.y));
    return fabs(t) <= 1e-12 * e1 * e2 ? 0.0 : t;
}

/* A vertex that adds nothing but confusion: equal to its successor, or the
 * tip of a zero-area spike (the boundary runs out and straight back). */
static int useless(const ring_t *r, int i)
{
    pt2 a = r->q[r->prev[i]], b = r->q[i], c = r->q[r->next[i]];
    if (same(b, c))
        return 1;
    return turn(r, i) == 0 && (b.x - a.x) * (c.x - b.x) + (b.y - a.y) * (c.y - b.y) <= 0;
}

/* Does any other ring vertex lie in triangle (prev(i), i, next(i))?
 * strict: only points strictly inside count; otherwise the closed triangle.
 * Points equal to a corner never count. Every vertex is checked, not only
 * reflex ones: with duplicate points a convex vertex can hide in an ear. */
static int ear_blocked(const ring_t *r, int i, int strict)
{
    int a = r->prev[i], b = r->next[i];
    pt2 pa = r->q[a], pi = r->q[i], pb = r->q[b];
    for (int k = r->next[b]; k != a; k = r->next[k]) {
        pt2 p = r->q[k];
        if (same(p, pa) || same(p, pi) || same(p, pb))
            continue;
        double d0 = orient(pa, pi, p), d1 = orient(pi, pb, p), d2 = orient(pb, pa, p);
        if (strict ? (d0 > 0 && d1 > 0 && d2 > 0) : (d0 >= 0 && d1 >= 0 && d2 >= 0))
            return 1;
    }
    return 0;
}

static void ring_remove(ring_t *r, int i)
{
    r->next[r->prev[i]] = r->next[i];
    r->prev[r->next[i]] = r->prev[i];
    r->count--;
}

/* First vertex from start on that the given tier accepts; -1 if none. */
static int find_vertex(const ring_t *r, int start, int tier)
{
    int i = start;
    for (int k = 0; k < r->count; k++, i = r->next[i]) {
        double t = turn(r, i);
        switch (tier) {
        case 0:
            if (useless(r, i))
                return i;
            break;
        case 1:
            if (t > 0 && !ear_blocked(r, i, 0))
                return i;
            break;
        case 2:
            if (t == 0)
                return i;
            break;
        case 3:
            if (t > 0 && !ear_blocked(r, i, 1))
                return i;
            break;
        default:
            if (t > 0)
                return i;
            break;
        }
    }
    return -1;
}

vec3 polygon_area_vector(const vec3 *p, int n)
{
    vec3 a = v3(0, 0, 0);
    if (n < 3)
        return a;
    /* relative to p[0]: same value, less cancellation far from the origin */
    for (int i = 1; i + 1 < n; i++)
        a = v3_add(a, v3_cross(v3_sub(p[i], p[0]), v3_sub(p[i + 1], p[0])));
    return v3_scale(a, 0.5);
}

int polygon_triangulate(const vec3 *p, int n, int (*tris)[3])
{
    if (n < 3 || !p || !tris)
        return -1;
    for (int i = 0; i < n; i++)
        if (!v3_finite(p[i]))
            return 0;
    vec3 nv = polygon_area_vector(p, n);
    if (!(v3_len2(nv) > 0))
        return 0;

    /* project: drop the dominant axis, keep counter-clockwise */
    double ax = fabs(nv.x), ay = fabs(nv.y), az = fabs(nv.z);
    int drop = (ax >= ay && ax >= az) ? 0 : (ay >= az ? 1 : 2);
    int u = (drop + 1) % 3, w = (drop + 2) % 3;
    if (v3_get(nv, drop) < 0) {
        int t = u;
        u = w;
        w = t;
    }

    pt2 sq[POLY_STACK];
    int snext[POLY_STACK], sprev[POLY_STACK];
    pt2 *q = sq;
    int *next = snext, *prev = sprev;
    if (n > POLY_STACK) {
        q = malloc(sizeof *q * (size_t)n);
        next = malloc(sizeof *next * (size_t)n);
        prev = malloc(sizeof *prev * (size_t)n);
        if (!q || !next || !prev) {
            free(q);
            free(next);
            free(prev);
            return -1;
        }
    }
    /* coordinates relative to p[0]: smaller magnitudes, exact differences
     * more often */
    for (int i = 0; i < n; i++) {
        vec3 d = v3_sub(p[i], p[0]);
        q[i].x = v3_get(d, u);
        q[i].y = v3_get(d, w);
        next[i] = (i + 1) % n;
        prev[i] = (i + n - 1) % n;
    }

    ring_t r = {q, next, prev, n};
    int nt = 0, cur = 0;
    while (r.count > 3) {
        int i = -1, tier;
        for (tier = 0; tier <= 5 && i < 0; tier++)
            i = tier == 5 ? cur : find_vertex(&r, cur, tier);
        tier--;
        if (tier == 1 || tier == 3 || tier == 4) {
            tris[nt][0] = prev[i];
            tris[nt][1] = i;
            tris[nt][2] = next[i];
            nt++;
        }
        cur = prev[i]; /* the neighbours are the likeliest next ears */
        ring_remove(&r, i);
    }
    if (turn(&r, cur) > 0) {
        tris[nt][0] = prev[cur];
        tris[nt][1] = cur;
        tris[nt][2] = next[cur];
        nt++;
    }

    if (q != sq) {
        free(q);
        free(next);
        free(prev);
    }
    return nt;
}
