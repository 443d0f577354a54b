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
#include <string.h>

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

/* Working state: the remaining vertices as a circular list, with what
 * each step would otherwise recompute for every vertex. A vertex's turn,
 * its "useless" test and whether its ear is free depend only on it, its
 * two neighbours and (for the ear) the set of other vertices; clipping a
 * vertex changes the neighbours of two vertices only, and only shrinks
 * the set. So the turn and the useless test are cached per vertex and
 * recomputed for those two; an ear found free stays free while its
 * neighbours stay; an ear found blocked stays blocked while its blocker
 * remains. The steps take exactly the vertices that recomputing
 * everything would. */
typedef struct ring {
    const pt2 *q;     /* projected points, indexed like the input */
    int *next, *prev;
    double *t;        /* turn() of each vertex in the ring */
    int *blocker;     /* ear cache: EAR_UNKNOWN, EAR_FREE or the vertex in its ear */
    unsigned char *useless, *gone;
    int count;        /* vertices still in the ring */
    int nuseless;     /* vertices in the ring with useless[i] set */
} ring_t;

enum { EAR_UNKNOWN = -1, EAR_FREE = -2 };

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
 * tip of a zero-area spike (the boundary runs out and straight back).
 * t is turn(r, i). */
static int useless(const ring_t *r, int i, double t)
{
    pt2 a = r->q[r->prev[i]], b = r->q[i], c = r->q[r->next[i]];
    if (same(b, c))
        return 1;
    return t == 0 && (b.x - a.x) * (c.x - b.x) + (b.y - a.y) * (c.y - b.y) <= 0;
}

/* (Re)computes the cached terms of ring vertex i (its neighbours are
 * new, or it is new). */
static void vertex_update(ring_t *r, int i)
{
    r->t[i] = turn(r, i);
    int u = useless(r, i, r->t[i]);
    r->nuseless += u - r->useless[i];
    r->useless[i] = (unsigned char)u;
    r->blocker[i] = EAR_UNKNOWN;
}

/* Is a point on the inner side of an edge: d > 0, or d >= 0 unless strict? */
static int side_ok(double d, int strict) { return strict ? d > 0 : d >= 0; }

/* The first other ring vertex in triangle (prev(i), i, next(i)), or -1.
 * strict: only points strictly inside count; otherwise the closed triangle.
 * Points equal to a corner never count. Every vertex is checked, not only
 * reflex ones: with duplicate points a convex vertex can hide in an ear. */
static int ear_blocker(const ring_t *r, int i, int strict)
{
    int a = r->prev[i], b = r->next[i];
    pt2 pa = r->q[a], pi = r->q[i], pb = r->q[b];
    for (int k = r->next[b]; k != a; k = r->next[k]) {
        /* the side tests first, one at a time: most points fail one */
        pt2 p = r->q[k];
        if (!side_ok(orient(pa, pi, p), strict) || !side_ok(orient(pi, pb, p), strict) ||
            !side_ok(orient(pb, pa, p), strict))
            continue;
        if (!same(p, pa) && !same(p, pi) && !same(p, pb))
            return k;
    }
    return -1;
}

/* ear_blocker(r, i, 0) >= 0, through the cache. */
static int ear_blocked(ring_t *r, int i)
{
    int k = r->blocker[i];
    if (k == EAR_FREE)
        return 0;
    if (k >= 0 && !r->gone[k])
        return 1;
    k = ear_blocker(r, i, 0);
    r->blocker[i] = k >= 0 ? k : EAR_FREE;
    return k >= 0;
}

static void ring_remove(ring_t *r, int i)
{
    int a = r->prev[i], b = r->next[i];
    r->next[a] = b;
    r->prev[b] = a;
    r->count--;
    r->gone[i] = 1;
    r->nuseless -= r->useless[i];
    vertex_update(r, a);
    vertex_update(r, b);
}

/* First vertex from start on that the given tier accepts; -1 if none. */
static int find_vertex(ring_t *r, int start, int tier)
{
    if (tier == 0 && r->nuseless == 0)
        return -1;
    int i = start;
    for (int k = 0; k < r->count; k++, i = r->next[i]) {
        double t = r->t[i];
        switch (tier) {
        case 0:
            if (r->useless[i])
                return i;
            break;
        case 1:
            if (t > 0 && !ear_blocked(r, i))
                return i;
            break;
        case 2:
            if (t == 0)
                return i;
            break;
        case 3:
            if (t > 0 && ear_blocker(r, i, 1) < 0)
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

    /* one block: points, turns, links, ear cache, flags */
#define POLY_VERTEX_BYTES (sizeof(pt2) + sizeof(double) + 3 * sizeof(int) + 2)
    _Alignas(pt2) unsigned char stack[POLY_STACK * POLY_VERTEX_BYTES];
    unsigned char *mem = stack;
    if (n > POLY_STACK) {
        mem = malloc(POLY_VERTEX_BYTES * (size_t)n);
        if (!mem)
            return -1;
    }
    pt2 *q = (pt2 *)(void *)mem;
    double *tv = (double *)(void *)(q + n);
    int *next = (int *)(void *)(tv + n), *prev = next + n, *blocker = prev + n;
    unsigned char *flags = (unsigned char *)(blocker + n);
    /* coordinates relative to p[0]: smaller magnitudes, exact differences
     * more often */
    for (int i = 0; i < n; i++) {
        vec3 d = v3_sub(p[i], p[0]);
        q[i].x = v3_get(d, u);
        q[i].y = v3_get(d, w);
        next[i] = (i + 1) % n;
        prev[i] = (i + n - 1) % n;
    }
    memset(flags, 0, 2 * (size_t)n);

    ring_t r = {q, next, prev, tv, blocker, flags, flags + n, n, 0};
    for (int i = 0; i < n; i++)
        vertex_update(&r, i);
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
    if (tv[cur] > 0) {
        tris[nt][0] = prev[cur];
        tris[nt][1] = cur;
        tris[nt][2] = next[cur];
        nt++;
    }

    if (mem != stack)
        free(mem);
    return nt;
}
