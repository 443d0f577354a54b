/*
 * polygon.h - triangulation of planar polygons (convex or concave).
 *
 * Ear clipping in the polygon's dominant projection plane. Works for either
 * winding; the triangles keep the polygon's winding. Collinear and
 * duplicate vertices are tolerated. Used by scene_add_polygon() (JSON and
 * NFF polygons) and the OBJ reader.
 */
#ifndef RF_POLYGON_H
#define RF_POLYGON_H

#include "base/vec3.h"

/* Writes up to n - 2 triangles as index triples into tris (room for n - 2)
 * and returns their number (0 for a degenerate polygon), or -1 on OOM or
 * n < 3. The union of the triangles is the polygon: their areas sum to the
 * polygon's area. Cost: O(n^2) time for most polygons (turns and ear
 * tests are cached per vertex), O(n^3) at worst; callers that read
 * untrusted input should bound n (the OBJ reader allows 8192). */
int polygon_triangulate(const vec3 *p, int n, int (*tris)[3]);

/* Vector area (Newell's method): its length is the polygon's area, its
 * direction the normal for counter-clockwise winding. */
vec3 polygon_area_vector(const vec3 *p, int n);

#endif
