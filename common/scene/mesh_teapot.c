/*
 * mesh_teapot.c - Newell's Utah teapot from its 32 bicubic Bezier patches.
 *
 * Data: the 306 control points and 32 patches of Martin Newell's 1975
 * teapot as published (the "teaset" files: rim, body, handle, spout, lid,
 * bottom), indices here from 0. The teapot stands on z = 0, 3.15 tall,
 * spout towards +x, handle towards -x.
 *
 * Parameters: a patch is P(s, t) = sum_i sum_j B_i(t) B_j(s) C[i][j] with
 * C[i][j] = control point 4 i + j; s runs along a row of control points
 * (around the body), t across the rows (down the body's profile). For every
 * patch of this data set dP/ds x dP/dt points out of the teapot (checked by
 * tests/test_mesh.c part by part), so it is the normal and triangles are
 * wound counter-clockwise around it.
 *
 * Degenerate normals: the first row of the four knob patches and of the
 * four bottom patches collapses to one point (the top of the knob, the
 * centre of the bottom), where dP/ds = 0. There the normal is taken at a
 * parameter moved 1e-4 into the patch, which converges on the axis of the
 * surface of revolution. The zero-area triangles at those poles are kept:
 * the count must be exactly 2 n^2 per patch, and the watertight triangle
 * test never reports a hit on them.
 *
 * Neighbouring patches share their boundary control points in the same
 * parameter direction, and the Bernstein weights at 0 and 1 are exact, so
 * shared boundary vertices come out bit-identical: no cracks.
 */
#include <assert.h>
#include <stdio.h>
#include <stdlib.h>

#include "scene/mesh.h"

enum { TP_NVERTS = 306, TP_NPATCHES = 32, TP_MAX_N = 256 };

/* ---- the data ------------------------------------------------------------ */

static const double tp_verts[TP_NVERTS][3] = {
    {1.4, 0, 2.4}, {1.4, -0.784, 2.4}, {0.784, -1.4, 2.4}, {0, -1.4, 2.4},
    {1.3375, 0, 2.53125}, {1.3375, -0.749, 2.53125}, {0.749, -1.3375, 2.53125}, {0, -1.3375, 2.53125},
    {1.4375, 0, 2.53125}, {1.4375, -0.805, 2.53125}, {0.805, -1.4375, 2.53125}, {0, -1.4375, 2.53125},
    {1.5, 0, 2.4}, {1.5, -0.84, 2.4}, {0.84, -1.5, 2.4}, {0, -1.5, 2.4},
    {-0.784, -1.4, 2.4}, {-1.4, -0.784, 2.4}, {-1.4, 0, 2.4}, {-0.749, -1.3375, 2.53125},
    {-1.3375, -0.749, 2.53125}, {-1.3375, 0, 2.53125}, {-0.805, -1.4375, 2.53125}, {-1.4375, -0.805, 2.53125},
    {-1.4375, 0, 2.53125}, {-0.84, -1.5, 2.4}, {-1.5, -0.84, 2.4}, {-1.5, 0, 2.4},
    {-1.4, 0.784, 2.4}, {-0.784, 1.4, 2.4}, {0, 1.4, 2.4}, {-1.3375, 0.749, 2.53125},
    {-0.749, 1.3375, 2.53125}, {0, 1.3375, 2.53125}, {-1.4375, 0.805, 2.53125}, {-0.805, 1.4375, 2.53125},
    {0, 1.4375, 2.53125}, {-1.5, 0.84, 2.4}, {-0.84, 1.5, 2.4}, {0, 1.5, 2.4},
    {0.784, 1.4, 2.4}, {1.4, 0.784, 2.4}, {0.749, 1.3375, 2.53125}, {1.3375, 0.749, 2.53125},
    {0.805, 1.4375, 2.53125}, {1.4375, 0.805, 2.53125}, {0.84, 1.5, 2.4}, {1.5, 0.84, 2.4},
    {1.75, 0, 1.875}, {1.75, -0.98, 1.875}, {0.98, -1.75, 1.875}, {0, -1.75, 1.875},
    {2, 0, 1.35}, {2, -1.12, 1.35}, {1.12, -2, 1.35}, {0, -2, 1.35},
    {2, 0, 0.9}, {2, -1.12, 0.9}, {1.12, -2, 0.9}, {0, -2, 0.9},
    {-0.98, -1.75, 1.875}, {-1.75, -0.98, 1.875}, {-1.75, 0, 1.875}, {-1.12, -2, 1.35},
    {-2, -1.12, 1.35}, {-2, 0, 1.35}, {-1.12, -2, 0.9}, {-2, -1.12, 0.9},
    {-2, 0, 0.9}, {-1.75, 0.98, 1.875}, {-0.98, 1.75, 1.875}, {0, 1.75, 1.875},
    {-2, 1.12, 1.35}, {-1.12, 2, 1.35}, {0, 2, 1.35}, {-2, 1.12, 0.9},
    {-1.12, 2, 0.9}, {0, 2, 0.9}, {0.98, 1.75, 1.875}, {1.75, 0.98, 1.875},
    {1.12, 2, 1.35}, {2, 1.12, 1.35}, {1.12, 2, 0.9}, {2, 1.12, 0.9},
    {2, 0, 0.45}, {2, -1.12, 0.45}, {1.12, -2, 0.45}, {0, -2, 0.45},
    {1.5, 0, 0.225}, {1.5, -0.84, 0.225}, {0.84, -1.5, 0.225}, {0, -1.5, 0.225},
    {1.5, 0, 0.15}, {1.5, -0.84, 0.15}, {0.84, -1.5, 0.15}, {0, -1.5, 0.15},
    {-1.12, -2, 0.45}, {-2, -1.12, 0.45}, {-2, 0, 0.45}, {-0.84, -1.5, 0.225},
    {-1.5, -0.84, 0.225}, {-1.5, 0, 0.225}, {-0.84, -1.5, 0.15}, {-1.5, -0.84, 0.15},
    {-1.5, 0, 0.15}, {-2, 1.12, 0.45}, {-1.12, 2, 0.45}, {0, 2, 0.45},
    {-1.5, 0.84, 0.225}, {-0.84, 1.5, 0.225}, {0, 1.5, 0.225}, {-1.5, 0.84, 0.15},
    {-0.84, 1.5, 0.15}, {0, 1.5, 0.15}, {1.12, 2, 0.45}, {2, 1.12, 0.45},
    {0.84, 1.5, 0.225}, {1.5, 0.84, 0.225}, {0.84, 1.5, 0.15}, {1.5, 0.84, 0.15},
    {-1.6, 0, 2.025}, {-1.6, -0.3, 2.025}, {-1.5, -0.3, 2.25}, {-1.5, 0, 2.25},
    {-2.3, 0, 2.025}, {-2.3, -0.3, 2.025}, {-2.5, -0.3, 2.25}, {-2.5, 0, 2.25},
    {-2.7, 0, 2.025}, {-2.7, -0.3, 2.025}, {-3, -0.3, 2.25}, {-3, 0, 2.25},
    {-2.7, 0, 1.8}, {-2.7, -0.3, 1.8}, {-3, -0.3, 1.8}, {-3, 0, 1.8},
    {-1.5, 0.3, 2.25}, {-1.6, 0.3, 2.025}, {-2.5, 0.3, 2.25}, {-2.3, 0.3, 2.025},
    {-3, 0.3, 2.25}, {-2.7, 0.3, 2.025}, {-3, 0.3, 1.8}, {-2.7, 0.3, 1.8},
    {-2.7, 0, 1.575}, {-2.7, -0.3, 1.575}, {-3, -0.3, 1.35}, {-3, 0, 1.35},
    {-2.5, 0, 1.125}, {-2.5, -0.3, 1.125}, {-2.65, -0.3, 0.9375}, {-2.65, 0, 0.9375},
    {-2, -0.3, 0.9}, {-1.9, -0.3, 0.6}, {-1.9, 0, 0.6}, {-3, 0.3, 1.35},
    {-2.7, 0.3, 1.575}, {-2.65, 0.3, 0.9375}, {-2.5, 0.3, 1.125}, {-1.9, 0.3, 0.6},
    {-2, 0.3, 0.9}, {1.7, 0, 1.425}, {1.7, -0.66, 1.425}, {1.7, -0.66, 0.6},
    {1.7, 0, 0.6}, {2.6, 0, 1.425}, {2.6, -0.66, 1.425}, {3.1, -0.66, 0.825},
    {3.1, 0, 0.825}, {2.3, 0, 2.1}, {2.3, -0.25, 2.1}, {2.4, -0.25, 2.025},
    {2.4, 0, 2.025}, {2.7, 0, 2.4}, {2.7, -0.25, 2.4}, {3.3, -0.25, 2.4},
    {3.3, 0, 2.4}, {1.7, 0.66, 0.6}, {1.7, 0.66, 1.425}, {3.1, 0.66, 0.825},
    {2.6, 0.66, 1.425}, {2.4, 0.25, 2.025}, {2.3, 0.25, 2.1}, {3.3, 0.25, 2.4},
    {2.7, 0.25, 2.4}, {2.8, 0, 2.475}, {2.8, -0.25, 2.475}, {3.525, -0.25, 2.49375},
    {3.525, 0, 2.49375}, {2.9, 0, 2.475}, {2.9, -0.15, 2.475}, {3.45, -0.15, 2.5125},
    {3.45, 0, 2.5125}, {2.8, 0, 2.4}, {2.8, -0.15, 2.4}, {3.2, -0.15, 2.4},
    {3.2, 0, 2.4}, {3.525, 0.25, 2.49375}, {2.8, 0.25, 2.475}, {3.45, 0.15, 2.5125},
    {2.9, 0.15, 2.475}, {3.2, 0.15, 2.4}, {2.8, 0.15, 2.4}, {0, 0, 3.15},
    {0, -0.002, 3.15}, {0.002, 0, 3.15}, {0.8, 0, 3.15}, {0.8, -0.45, 3.15},
    {0.45, -0.8, 3.15}, {0, -0.8, 3.15}, {0, 0, 2.85}, {0.2, 0, 2.7},
    {0.2, -0.112, 2.7}, {0.112, -0.2, 2.7}, {0, -0.2, 2.7}, {-0.002, 0, 3.15},
    {-0.45, -0.8, 3.15}, {-0.8, -0.45, 3.15}, {-0.8, 0, 3.15}, {-0.112, -0.2, 2.7},
    {-0.2, -0.112, 2.7}, {-0.2, 0, 2.7}, {0, 0.002, 3.15}, {-0.8, 0.45, 3.15},
    {-0.45, 0.8, 3.15}, {0, 0.8, 3.15}, {-0.2, 0.112, 2.7}, {-0.112, 0.2, 2.7},
    {0, 0.2, 2.7}, {0.45, 0.8, 3.15}, {0.8, 0.45, 3.15}, {0.112, 0.2, 2.7},
    {0.2, 0.112, 2.7}, {0.4, 0, 2.55}, {0.4, -0.224, 2.55}, {0.224, -0.4, 2.55},
    {0, -0.4, 2.55}, {1.3, 0, 2.55}, {1.3, -0.728, 2.55}, {0.728, -1.3, 2.55},
    {0, -1.3, 2.55}, {1.3, 0, 2.4}, {1.3, -0.728, 2.4}, {0.728, -1.3, 2.4},
    {0, -1.3, 2.4}, {-0.224, -0.4, 2.55}, {-0.4, -0.224, 2.55}, {-0.4, 0, 2.55},
    {-0.728, -1.3, 2.55}, {-1.3, -0.728, 2.55}, {-1.3, 0, 2.55}, {-0.728, -1.3, 2.4},
    {-1.3, -0.728, 2.4}, {-1.3, 0, 2.4}, {-0.4, 0.224, 2.55}, {-0.224, 0.4, 2.55},
    {0, 0.4, 2.55}, {-1.3, 0.728, 2.55}, {-0.728, 1.3, 2.55}, {0, 1.3, 2.55},
    {-1.3, 0.728, 2.4}, {-0.728, 1.3, 2.4}, {0, 1.3, 2.4}, {0.224, 0.4, 2.55},
    {0.4, 0.224, 2.55}, {0.728, 1.3, 2.55}, {1.3, 0.728, 2.55}, {0.728, 1.3, 2.4},
    {1.3, 0.728, 2.4}, {0, 0, 0}, {1.5, 0, 0.15}, {1.5, 0.84, 0.15},
    {0.84, 1.5, 0.15}, {0, 1.5, 0.15}, {1.5, 0, 0.075}, {1.5, 0.84, 0.075},
    {0.84, 1.5, 0.075}, {0, 1.5, 0.075}, {1.425, 0, 0}, {1.425, 0.798, 0},
    {0.798, 1.425, 0}, {0, 1.425, 0}, {-0.84, 1.5, 0.15}, {-1.5, 0.84, 0.15},
    {-1.5, 0, 0.15}, {-0.84, 1.5, 0.075}, {-1.5, 0.84, 0.075}, {-1.5, 0, 0.075},
    {-0.798, 1.425, 0}, {-1.425, 0.798, 0}, {-1.425, 0, 0}, {-1.5, -0.84, 0.15},
    {-0.84, -1.5, 0.15}, {0, -1.5, 0.15}, {-1.5, -0.84, 0.075}, {-0.84, -1.5, 0.075},
    {0, -1.5, 0.075}, {-1.425, -0.798, 0}, {-0.798, -1.425, 0}, {0, -1.425, 0},
    {0.84, -1.5, 0.15}, {1.5, -0.84, 0.15}, {0.84, -1.5, 0.075}, {1.5, -0.84, 0.075},
    {0.798, -1.425, 0}, {1.425, -0.798, 0},
};

/* Rows 0-3: rim; 4-11: body; 12-15: handle; 16-19: spout; 20-23: lid knob;
 * 24-27: lid; 28-31: bottom. */
static const short tp_patches[TP_NPATCHES][16] = {
    {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15},
    {3, 16, 17, 18, 7, 19, 20, 21, 11, 22, 23, 24, 15, 25, 26, 27},
    {18, 28, 29, 30, 21, 31, 32, 33, 24, 34, 35, 36, 27, 37, 38, 39},
    {30, 40, 41, 0, 33, 42, 43, 4, 36, 44, 45, 8, 39, 46, 47, 12},
    {12, 13, 14, 15, 48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59},
    {15, 25, 26, 27, 51, 60, 61, 62, 55, 63, 64, 65, 59, 66, 67, 68},
    {27, 37, 38, 39, 62, 69, 70, 71, 65, 72, 73, 74, 68, 75, 76, 77},
    {39, 46, 47, 12, 71, 78, 79, 48, 74, 80, 81, 52, 77, 82, 83, 56},
    {56, 57, 58, 59, 84, 85, 86, 87, 88, 89, 90, 91, 92, 93, 94, 95},
    {59, 66, 67, 68, 87, 96, 97, 98, 91, 99, 100, 101, 95, 102, 103, 104},
    {68, 75, 76, 77, 98, 105, 106, 107, 101, 108, 109, 110, 104, 111, 112, 113},
    {77, 82, 83, 56, 107, 114, 115, 84, 110, 116, 117, 88, 113, 118, 119, 92},
    {120, 121, 122, 123, 124, 125, 126, 127, 128, 129, 130, 131, 132, 133, 134, 135},
    {123, 136, 137, 120, 127, 138, 139, 124, 131, 140, 141, 128, 135, 142, 143, 132},
    {132, 133, 134, 135, 144, 145, 146, 147, 148, 149, 150, 151, 68, 152, 153, 154},
    {135, 142, 143, 132, 147, 155, 156, 144, 151, 157, 158, 148, 154, 159, 160, 68},
    {161, 162, 163, 164, 165, 166, 167, 168, 169, 170, 171, 172, 173, 174, 175, 176},
    {164, 177, 178, 161, 168, 179, 180, 165, 172, 181, 182, 169, 176, 183, 184, 173},
    {173, 174, 175, 176, 185, 186, 187, 188, 189, 190, 191, 192, 193, 194, 195, 196},
    {176, 183, 184, 173, 188, 197, 198, 185, 192, 199, 200, 189, 196, 201, 202, 193},
    {203, 203, 203, 203, 206, 207, 208, 209, 210, 210, 210, 210, 211, 212, 213, 214},
    {203, 203, 203, 203, 209, 216, 217, 218, 210, 210, 210, 210, 214, 219, 220, 221},
    {203, 203, 203, 203, 218, 223, 224, 225, 210, 210, 210, 210, 221, 226, 227, 228},
    {203, 203, 203, 203, 225, 229, 230, 206, 210, 210, 210, 210, 228, 231, 232, 211},
    {211, 212, 213, 214, 233, 234, 235, 236, 237, 238, 239, 240, 241, 242, 243, 244},
    {214, 219, 220, 221, 236, 245, 246, 247, 240, 248, 249, 250, 244, 251, 252, 253},
    {221, 226, 227, 228, 247, 254, 255, 256, 250, 257, 258, 259, 253, 260, 261, 262},
    {228, 231, 232, 211, 256, 263, 264, 233, 259, 265, 266, 237, 262, 267, 268, 241},
    {269, 269, 269, 269, 278, 279, 280, 281, 274, 275, 276, 277, 270, 271, 272, 273},
    {269, 269, 269, 269, 281, 288, 289, 290, 277, 285, 286, 287, 273, 282, 283, 284},
    {269, 269, 269, 269, 290, 297, 298, 299, 287, 294, 295, 296, 284, 291, 292, 293},
    {269, 269, 269, 269, 299, 304, 305, 278, 296, 302, 303, 274, 293, 300, 301, 270},
};

/* ---- Bezier evaluation ---------------------------------------------------- */

/* Cubic Bernstein weights and their derivatives at x. */
static void bernstein(double x, double b[4], double db[4])
{
    double y = 1.0 - x;
    b[0] = y * y * y;
    b[1] = 3.0 * x * y * y;
    b[2] = 3.0 * x * x * y;
    b[3] = x * x * x;
    db[0] = -3.0 * y * y;
    db[1] = 3.0 * y * y - 6.0 * x * y;
    db[2] = 6.0 * x * y - 3.0 * x * x;
    db[3] = 3.0 * x * x;
}

static bool patch_row_is_point(const vec3 row[4])
{
    for (int j = 1; j < 4; j++)
        if (row[j].x != row[0].x || row[j].y != row[0].y || row[j].z != row[0].z)
            return false;
    return true;
}

/* Point and partial derivatives of patch c at (s, t) from the weights. */
static void patch_eval(const vec3 c[16], const double bs[4], const double dbs[4], const double bt[4],
                       const double dbt[4], vec3 *p, vec3 *ps, vec3 *pt)
{
    vec3 sp = v3(0, 0, 0), ss = v3(0, 0, 0), st = v3(0, 0, 0);
    for (int i = 0; i < 4; i++) {
        /* row i evaluated along s, then weighted along t; a row collapsed
         * to one point (a pole) is that point exactly, not a rounded sum */
        const vec3 *row = &c[4 * i];
        vec3 r = v3(0, 0, 0), rs = v3(0, 0, 0);
        if (patch_row_is_point(row)) {
            r = row[0];
        } else {
            for (int j = 0; j < 4; j++) {
                r = v3_madd(r, row[j], bs[j]);
                rs = v3_madd(rs, row[j], dbs[j]);
            }
        }
        sp = v3_madd(sp, r, bt[i]);
        ss = v3_madd(ss, rs, bt[i]);
        st = v3_madd(st, r, dbt[i]);
    }
    *p = sp;
    *ps = ss;
    *pt = st;
}

/* Unnormalised outward normal at (s, t), or the zero vector where the
 * patch is degenerate (relative to its size). */
static vec3 patch_normal_at(const vec3 c[16], double size2, double s, double t)
{
    double bs[4], dbs[4], bt[4], dbt[4];
    vec3 p, ps, pt;
    bernstein(s, bs, dbs);
    bernstein(t, bt, dbt);
    patch_eval(c, bs, dbs, bt, dbt, &p, &ps, &pt);
    vec3 n = v3_cross(ps, pt);
    return v3_len(n) > 1e-9 * size2 ? n : v3(0, 0, 0);
}

/* Unit outward normal at (s, t): at a degenerate point, the normal a
 * little way into the patch. Never NaN. */
static vec3 patch_normal(const vec3 c[16], double size2, vec3 n, double s, double t)
{
    if (v3_len(n) > 1e-9 * size2)
        return v3_norm(n);
    const double d = 1e-4;
    double s2 = s < 0.5 ? s + d : s - d, t2 = t < 0.5 ? t + d : t - d;
    n = patch_normal_at(c, size2, s, t2);
    if (v3_is_zero(n))
        n = patch_normal_at(c, size2, s2, t);
    if (v3_is_zero(n))
        n = patch_normal_at(c, size2, s2, t2);
    if (v3_is_zero(n))
        n = patch_normal_at(c, size2, 0.5, 0.5);
    return v3_is_zero(n) ? v3(0, 0, 1) : v3_norm(n);
}

/* Squared diagonal of the control points' bounding box. */
static double patch_size2(const vec3 c[16])
{
    vec3 lo = c[0], hi = c[0];
    for (int k = 1; k < 16; k++) {
        lo = v3_min(lo, c[k]);
        hi = v3_max(hi, c[k]);
    }
    return v3_len2(v3_sub(hi, lo));
}

static double xform_det(const xform_t *xf)
{
    const double(*m)[4] = xf->m;
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

/* ---- tessellation ------------------------------------------------------- */

/* Adds patch k as an (n+1)^2 vertex grid and 2 n^2 triangles. */
static int add_patch(scene_t *s, int k, int n, const xform_t *xf, bool mirror, uint32_t material,
                     const double (*b)[4], const double (*db)[4], char *err, size_t errlen)
{
    vec3 c[16];
    for (int q = 0; q < 16; q++) {
        const double *v = tp_verts[tp_patches[k][q]];
        c[q] = v3(v[0], v[1], v[2]);
    }
    double size2 = patch_size2(c);
    uint32_t base = s->nverts;
    for (int i = 0; i <= n; i++) {     /* t = i / n */
        for (int j = 0; j <= n; j++) { /* s = j / n */
            vec3 p, ps, pt;
            patch_eval(c, b[j], db[j], b[i], db[i], &p, &ps, &pt);
            vec3 nr = patch_normal(c, size2, v3_cross(ps, pt), (double)j / n, (double)i / n);
            vec3 pw = xform_point(xf, p), nw = xform_normal(xf, nr);
            if (!v3_finite(pw) || !(v3_len(nw) > 0)) {
                snprintf(err, errlen, "teapot: transform gives a non-finite or singular vertex");
                return -1;
            }
            vec2 uv = {(double)j / n, (double)i / n};
            if (scene_add_vertex(s, pw, &nw, &uv, err, errlen) < 0)
                return -1;
        }
    }
    uint32_t row = (uint32_t)n + 1;
    for (uint32_t i = 0; i < (uint32_t)n; i++) {
        for (uint32_t j = 0; j < (uint32_t)n; j++) {
            /* a -> b is +s, b -> c is +t: counter-clockwise around ds x dt */
            uint32_t a = base + i * row + j, bb = a + 1, cc = a + row + 1, d = a + row;
            if (mirror) { /* a mirroring transform turns the winding over */
                uint32_t tmp = bb;
                bb = d;
                d = tmp;
            }
            if (scene_add_tri(s, a, bb, cc, material, err, errlen) < 0 ||
                scene_add_tri(s, a, cc, d, material, err, errlen) < 0)
                return -1;
        }
    }
    return 0;
}

int mesh_add_teapot(scene_t *s, int n, const xform_t *xf, uint32_t material, char *err,
                    size_t errlen)
{
    assert(s);
    char dummy[1];
    if (!err) {
        err = dummy;
        errlen = sizeof dummy;
    }
    if (n < 1 || n > TP_MAX_N) {
        snprintf(err, errlen, "teapot: subdivision must be in 1..%d, got %d", TP_MAX_N, n);
        return -1;
    }
    xform_t id = xform_identity();
    if (!xf)
        xf = &id;
    double det = xform_det(xf);
    if (!isfinite(det) || det == 0) {
        snprintf(err, errlen, "teapot: transform is singular or not finite");
        return -1;
    }

    /* Bernstein weights at i / n, shared by s and t */
    double(*b)[4] = malloc(sizeof *b * (size_t)(n + 1));
    double(*db)[4] = malloc(sizeof *db * (size_t)(n + 1));
    if (!b || !db) {
        free(b);
        free(db);
        snprintf(err, errlen, "teapot: out of memory");
        return -1;
    }
    for (int i = 0; i <= n; i++)
        bernstein((double)i / n, b[i], db[i]);

    uint32_t first = s->ntris, nverts0 = s->nverts;
    int rc = 0;
    for (int k = 0; k < TP_NPATCHES && rc == 0; k++)
        rc = add_patch(s, k, n, xf, det < 0, material, (const double(*)[4])b,
                       (const double(*)[4])db, err, errlen);
    free(b);
    free(db);
    if (rc == 0 && scene_add_object(s, first, 2u * (uint32_t)n * (uint32_t)n, "teapot", err, errlen) < 0)
        rc = -1;
    if (rc < 0) { /* leave the scene as it was */
        s->ntris = first;
        s->nverts = nverts0;
    }
    return rc;
}
