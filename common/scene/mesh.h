/*
 * mesh.h - triangle meshes: the built-in Utah teapot and OBJ import.
 *
 * Both add indexed triangles to a scene (scene_add_vertex / scene_add_tri)
 * and register them as one object (scene_add_object) for the bounding-
 * sphere schemes. Vertices are placed with an affine transform; normals go
 * through its inverse transpose.
 */
#ifndef RF_MESH_H
#define RF_MESH_H

#include <stddef.h>
#include <stdint.h>

#include "base/xform.h"
#include "scene/scene.h"

/* Newell's teapot: 32 bicubic Bezier patches, each tessellated into n x n
 * quads (2 n^2 triangles): n = 12 gives 9216 triangles. Smooth normals from
 * the patch derivatives (degenerate ones at the lid and bottom centres are
 * taken from a neighbouring parameter, never NaN); uv = patch (s, t).
 * One bounding group per patch. The teapot stands on z = 0 with its spout
 * along +x (the classic orientation), about 3.15 units tall before xf.
 * Layout: 32 (n+1)^2 vertices, patch by patch, each an (n+1) x (n+1) grid
 * in rows of constant t (s runs along a row of control points, around the
 * body; t across the rows, down its profile). Normals point
 * out of the teapot and triangles wind counter-clockwise around them (a
 * mirroring xf reverses the winding so that this still holds). The pole
 * rows of the 4 knob and 4 bottom patches give n zero-area triangles each,
 * kept so that the count is exactly 2 n^2 per patch.
 * 1 <= n <= 256; xf NULL = identity, a singular xf is refused. On failure
 * the scene is left as it was. Returns 0 / -1. */
int mesh_add_teapot(scene_t *s, int n, const xform_t *xf, uint32_t material, char *err,
                    size_t errlen);

/* Wavefront OBJ from memory: v, vn, vt, f (polygons of 3+ vertices,
 * triangulated by ear clipping; v, v/t, v//n, v/t/n; negative indices).
 * Other statements (o, g, s, usemtl, mtllib) are ignored. name is used in
 * messages: "NAME:LINE: reason". group_size: triangles per bounding group
 * (0 = 256). Returns 0 / -1. Details:
 *  - Texture coordinates: OBJ's v points up, ours down (v = 0 is the top
 *    row of a texture), so a "vt u v" is stored as uv = (u, 1 - v).
 *  - Indices refer to elements defined above the face; negative ones count
 *    back from the last. A "v" may carry w or r g b (ignored).
 *  - One scene vertex per distinct (v, vt, vn) triple used by a face;
 *    corners without vt / vn get no uv / normal. Normals are normalised
 *    after the transform; a mirroring xf reverses the winding.
 *  - Also ignored: l, p, vp and display attributes (lod, bevel, ...);
 *    free-form geometry (cstype, curv, surf, ...) and unknown statements
 *    are errors. '#' starts a comment; CRLF and '\' continuations are fine.
 *  - Errors ("NAME:LINE: reason"): malformed or non-finite numbers, too few
 *    or too many numbers, faces of fewer than 3 or more than 8192
 *    vertices (ear clipping is quadratic), malformed face
 *    vertices, index 0 or out of range, NUL bytes; "NAME: no faces".
 *  - One object for the whole file, named by the last part of name. On
 *    failure the scene is left as it was. */
int mesh_add_obj(scene_t *s, const char *name, const char *text, size_t len, const xform_t *xf,
                 uint32_t material, uint32_t group_size, char *err, size_t errlen);

#endif
