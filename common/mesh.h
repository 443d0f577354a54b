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

#include "scene.h"
#include "xform.h"

/* Newell's teapot: 32 bicubic Bezier patches, each tessellated into n x n
 * quads (2 n^2 triangles): n = 12 gives 9216 triangles. Smooth normals from
 * the patch derivatives (degenerate ones at the lid and bottom centres are
 * taken from a neighbouring parameter, never NaN); uv = patch (s, t).
 * One bounding group per patch. The teapot stands on z = 0 with its spout
 * along +x (the classic orientation), about 3.15 units tall before xf.
 * 1 <= n <= 256. Returns 0 / -1. */
int mesh_add_teapot(scene_t *s, int n, const xform_t *xf, uint32_t material, char *err,
                    size_t errlen);

/* Wavefront OBJ from memory: v, vn, vt, f (polygons of 3+ vertices,
 * triangulated by ear clipping; v, v/t, v//n, v/t/n; negative indices).
 * Other statements (o, g, s, usemtl, mtllib) are ignored. name is used in
 * messages: "NAME:LINE: reason". group_size: triangles per bounding group
 * (0 = 256). Returns 0 / -1. */
int mesh_add_obj(scene_t *s, const char *name, const char *text, size_t len, const xform_t *xf,
                 uint32_t material, uint32_t group_size, char *err, size_t errlen);

#endif
