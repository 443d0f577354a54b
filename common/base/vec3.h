/*
 * vec3.h - inline 3-vector math shared by the whole renderer.
 *
 * Points, directions, normals and RGB colours are all vec3 of doubles.
 * Everything here is a pure inline function; there is no state.
 */
#ifndef RF_VEC3_H
#define RF_VEC3_H

#include <math.h>
#include <stdbool.h>

typedef struct vec3 {
    double x, y, z;
} vec3;

static inline vec3 v3(double x, double y, double z) { vec3 r = {x, y, z}; return r; }
static inline vec3 v3_add(vec3 a, vec3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline vec3 v3_sub(vec3 a, vec3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline vec3 v3_mul(vec3 a, vec3 b) { return v3(a.x * b.x, a.y * b.y, a.z * b.z); }
static inline vec3 v3_scale(vec3 a, double s) { return v3(a.x * s, a.y * s, a.z * s); }
static inline vec3 v3_neg(vec3 a) { return v3(-a.x, -a.y, -a.z); }
/* a + b * s */
static inline vec3 v3_madd(vec3 a, vec3 b, double s) { return v3(a.x + b.x * s, a.y + b.y * s, a.z + b.z * s); }
static inline double v3_dot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline vec3 v3_cross(vec3 a, vec3 b)
{
    return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline double v3_len2(vec3 a) { return v3_dot(a, a); }
static inline double v3_len(vec3 a) { return sqrt(v3_dot(a, a)); }
/* Unit vector along a; the zero vector stays zero (never NaN). */
static inline vec3 v3_norm(vec3 a)
{
    double l = v3_len(a);
    return l > 0 ? v3_scale(a, 1.0 / l) : a;
}
static inline vec3 v3_min(vec3 a, vec3 b) { return v3(fmin(a.x, b.x), fmin(a.y, b.y), fmin(a.z, b.z)); }
static inline vec3 v3_max(vec3 a, vec3 b) { return v3(fmax(a.x, b.x), fmax(a.y, b.y), fmax(a.z, b.z)); }
static inline double v3_maxabs(vec3 a) { return fmax(fabs(a.x), fmax(fabs(a.y), fabs(a.z))); }
static inline double v3_get(vec3 a, int axis) { return axis == 0 ? a.x : axis == 1 ? a.y : a.z; }
static inline bool v3_finite(vec3 a) { return isfinite(a.x) && isfinite(a.y) && isfinite(a.z); }
static inline bool v3_is_zero(vec3 a) { return a.x == 0 && a.y == 0 && a.z == 0; }
/* Average of the three components (used for colour "weight"). */
static inline double v3_avg(vec3 a) { return (a.x + a.y + a.z) / 3.0; }
static inline double v3_maxc(vec3 a) { return fmax(a.x, fmax(a.y, a.z)); }

/* Mirror direction of wi about unit normal n (wi points towards the surface). */
static inline vec3 v3_reflect(vec3 wi, vec3 n) { return v3_madd(wi, n, -2.0 * v3_dot(wi, n)); }

/* Any two unit vectors t, b with (t, b, n) an orthonormal frame (n unit). */
static inline void v3_frame(vec3 n, vec3 *t, vec3 *b)
{
    vec3 a = fabs(n.x) > 0.9 ? v3(0, 1, 0) : v3(1, 0, 0);
    *t = v3_norm(v3_cross(a, n));
    *b = v3_cross(n, *t);
}

#endif
