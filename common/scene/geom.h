/*
 * geom.h - ray/primitive intersection kernels and hit records.
 *
 * Robust by construction, without fixed epsilons:
 *  - triangles: the watertight test of Woop, Benthin and Wald (JCGT 2013),
 *    with a per-ray precomputation (geom_ray_pre); a ray through a shared
 *    edge or vertex hits at least one of the triangles sharing it;
 *  - spheres: the numerically stable quadratic of Ray Tracing Gems ch. 7
 *    (solve relative to the centre, no catastrophic cancellation);
 *  - cones and planes: computed relative to a point on the primitive.
 * Every kernel accepts hits with tmin < t < tmax only and never returns NaN.
 * Degenerate (zero-area) triangles never report a hit. No kernel reports a
 * hit whose t is within its own rounding error of 0 (the surface at the
 * ray's origin, pbrt-v4 section 6.8): together with the origins
 * ray_offset() makes (ray.h), a ray leaving a surface never hits it at the
 * point it left. geom_surface() returns the error bound of the hit point
 * that ray_offset() needs; it is computed there, once per shaded hit, not
 * in the kernels.
 */
#ifndef RF_GEOM_H
#define RF_GEOM_H

#include <math.h>
#include <stdbool.h>
#include <stdint.h>

#include "base/ray.h"
#include "base/vec3.h"
#include "scene/scene.h"

/* The nearest hit of a ray. */
typedef struct hit {
    double t;      /* ray parameter of the hit */
    uint32_t prim; /* PRIM_ID of the primitive hit, PRIM_NONE if none */
    double b1, b2; /* triangles: barycentrics of v[1], v[2]; cones: unused */
    uint32_t inst; /* instance hit (index into s->insts), INST_NONE for the static world:
                      set by accel_closest(); the kernels leave it alone */
} hit_t;

/* Per-ray data of the watertight triangle test. */
typedef struct ray_pre {
    int kx, ky, kz;    /* axis permutation: kz = largest |d| component */
    double sx, sy, sz; /* shear constants */
} ray_pre_t;

/* ---- the kernels ------------------------------------------------------ */
/* Defined here, inline, so that the traversal loops of every scheme
 * compile them in (they are most of the work of a ray). */
#if defined(__GNUC__)
#define GEOM_INLINE static inline __attribute__((always_inline))
#else
#define GEOM_INLINE static inline
#endif

/* The per-ray shear of the watertight triangle test (Woop, Benthin, Wald
 * 2013); computed once per ray, only when it meets a triangle. */
GEOM_INLINE void geom_ray_pre(const ray_t *r, ray_pre_t *pre)
{
    double ad[3] = {fabs(r->d.x), fabs(r->d.y), fabs(r->d.z)};
    double d[3] = {r->d.x, r->d.y, r->d.z};
    int kz = 0;
    if (ad[1] > ad[kz])
        kz = 1;
    if (ad[2] > ad[kz])
        kz = 2;
    int kx = (kz + 1) % 3;
    int ky = (kx + 1) % 3;
    if (d[kz] < 0) { /* keep the winding: swap the other two axes */
        int tmp = kx;
        kx = ky;
        ky = tmp;
    }
    pre->kx = kx;
    pre->ky = ky;
    pre->kz = kz;
    pre->sx = d[kx] / d[kz];
    pre->sy = d[ky] / d[kz];
    pre->sz = 1.0 / d[kz];
}

/* max(|a|, |b|, |c|) for finite values (fmax() is a libm call). */
GEOM_INLINE double geom_max3abs(double a, double b, double c)
{
    a = fabs(a);
    b = fabs(b);
    c = fabs(c);
    double m = a > b ? a : b;
    return m > c ? m : c;
}

/* Each kernel returns true and sets *t (and barycentrics) for a hit with
 * r->tmin < t < tmax. */
GEOM_INLINE bool geom_tri(vec3 p0, vec3 p1, vec3 p2, const ray_t *r, const ray_pre_t *pre, double tmax,
              double *t, double *b1, double *b2)
{
    /* Vertices relative to the ray origin. */
    double a[3] = {p0.x - r->o.x, p0.y - r->o.y, p0.z - r->o.z};
    double b[3] = {p1.x - r->o.x, p1.y - r->o.y, p1.z - r->o.z};
    double c[3] = {p2.x - r->o.x, p2.y - r->o.y, p2.z - r->o.z};
    const int kx = pre->kx, ky = pre->ky, kz = pre->kz;

    /* Shear so that the ray runs along +z from the origin. */
    double ax = a[kx] - pre->sx * a[kz], ay = a[ky] - pre->sy * a[kz];
    double bx = b[kx] - pre->sx * b[kz], by = b[ky] - pre->sy * b[kz];
    double cx = c[kx] - pre->sx * c[kz], cy = c[ky] - pre->sy * c[kz];

    /* Scaled barycentrics: 2D edge functions. An edge shared by two
     * triangles gives exactly opposite values in both (the products are
     * the same, the subtraction is mirrored and rounds symmetrically), so a
     * ray on the edge is inside at least one of them. */
    double u = cx * by - cy * bx;
    double v = ax * cy - ay * cx;
    double w = bx * ay - by * ax;

    /* Two-sided: all of one sign (zeros count as either). */
    if ((u < 0 || v < 0 || w < 0) && (u > 0 || v > 0 || w > 0))
        return false;
    double det = u + v + w;
    if (!(det != 0)) /* also false for NaN */
        return false;

    double az = pre->sz * a[kz], bz = pre->sz * b[kz], cz = pre->sz * c[kz];
    double ts = u * az + v * bz + w * cz; /* t det */
    double tt = ts / det;
    if (!(tt > r->tmin && tt < tmax))
        return false;

    /* t within its rounding error of 0 is the triangle at the ray's origin:
     * no hit (pbrt-v4's bound of the watertight test's t: the errors of
     * the sheared coordinates, of the edge functions, then of t, here
     * times |det| to save a division). Only candidate hits get here. */
    double mx = geom_max3abs(ax, bx, cx), my = geom_max3abs(ay, by, cy);
    double mz = geom_max3abs(az, bz, cz), me = geom_max3abs(u, v, w);
    double dx = RAY_GAMMA(5) * (mx + mz), dy = RAY_GAMMA(5) * (my + mz), dz = RAY_GAMMA(3) * mz;
    double de = 2 * (RAY_GAMMA(2) * mx * my + dy * mx + dx * my);
    double dt_det = 3 * (RAY_GAMMA(3) * me * mz + de * mz + dz * me);
    if (!(fabs(ts) > dt_det))
        return false;

    /* Degenerate (zero-area) triangles never hit: the projected area can
     * round to a non-zero value for collinear vertices, so check the
     * triangle itself. Done only for candidate hits, so it is cheap. */
    vec3 e1 = v3_sub(p1, p0), e2 = v3_sub(p2, p0);
    if (v3_is_zero(v3_cross(e1, e2)))
        return false;

    double rdet = 1.0 / det;
    *t = tt;
    *b1 = v * rdet;
    *b2 = w * rdet;
    return true;
}

/* Roots of a t^2 - 2 bh t + c = 0 given disc = bh^2 - a c >= 0 computed
 * by the caller in a stable form (Ray Tracing Gems ch. 7: q = bh +
 * sign(bh) sqrt(disc)): *tn = c / q, the root nearer to 0, and *tf = q / a.
 * Returns false when q = 0 (then bh = 0 and disc = 0: both roots are 0
 * when c = 0, 0/0 otherwise). */
GEOM_INLINE bool geom_quad_roots(double a, double bh, double c, double disc, double *tn,
                                 double *tf)
{
    double sq = sqrt(disc);
    double q = bh >= 0 ? bh + sq : bh - sq;
    if (q == 0)
        return false;
    *tn = c / q;
    *tf = q / a;
    return true;
}

/* The nearer of the roots tn, tf in (tmin, tmax), into *t. near_ok is
 * false when the origin is on the surface within the rounding error of c
 * (|c| <= its bound): then tn is the surface at the origin itself, within
 * rounding of 0 and of either sign, and only tf can be a hit. */
GEOM_INLINE bool geom_pick_root(double tn, double tf, bool near_ok, double tmin, double tmax,
                                double *t)
{
    bool n_in = near_ok && tn > tmin && tn < tmax, f_in = tf > tmin && tf < tmax;
    if (n_in && (!f_in || tn <= tf)) {
        *t = tn;
        return true;
    }
    if (f_in) {
        *t = tf;
        return true;
    }
    return false;
}

GEOM_INLINE bool geom_sphere(const sphere_t *s, const ray_t *r, double tmax, double *t)
{
    vec3 f = v3_sub(r->o, s->c);
    double a = v3_dot(r->d, r->d);
    double bh = -v3_dot(f, r->d);
    double r2 = s->r * s->r;
    /* disc = bh^2 - a c = a (r^2 - |f + (bh / a) d|^2): no cancellation
     * between two large terms when the sphere is far away. */
    vec3 l = v3_madd(f, r->d, bh / a);
    double disc = a * (r2 - v3_dot(l, l));
    if (!(disc >= 0))
        return false;
    double ff = v3_dot(f, f);
    double c = ff - r2;
    double tn, tf;
    if (!geom_quad_roots(a, bh, c, disc, &tn, &tf))
        return false;
    /* c = |f|^2 - r^2 is within gamma(7) (|f|^2 + r^2) of its exact value
     * (f = o - c rounds, then the squares, the sums, the difference). */
    bool near_ok = fabs(c) > RAY_GAMMA(7) * (ff + r2);
    return geom_pick_root(tn, tf, near_ok, r->tmin, tmax, t);
}

GEOM_INLINE bool geom_plane(const plane_t *p, const ray_t *r, double tmax, double *t)
{
    double dn = v3_dot(p->n, r->d);
    if (!(dn != 0))
        return false;
    vec3 f = v3_sub(p->origin, r->o);
    double num = v3_dot(p->n, f);
    double tt = num / dn;
    if (!(tt > r->tmin && tt < tmax))
        return false;
    /* num = n . (origin - o) is within gamma(5) |n| . |f| of its exact
     * value: below that the origin is on the plane and t is 0. */
    vec3 af = v3(fabs(f.x), fabs(f.y), fabs(f.z));
    if (!(fabs(num) > RAY_GAMMA(5) * ray_err_dot(p->n, af)))
        return false;
    *t = tt;
    return true;
}

/* The tie-break every scheme shares: a hit replaces *h when it is nearer,
 * or at the same t with a smaller primitive id. True when it did. */
static inline bool geom_hit_update(hit_t *h, uint32_t id, double t, double b1, double b2)
{
    if (!(t < h->t || (t == h->t && id < h->prim)))
        return false;
    h->t = t;
    h->prim = id;
    h->b1 = b1;
    h->b2 = b2;
    return true;
}

/* What the cone test needs that does not depend on the ray: the base
 * centre and radius, the unit axis w (from base to apex; (0, 0, 1) for a
 * cone of no height), the height h and the radius slope k = (ra - rb) / h.
 * Computed once per cone (geom_cone_axis()) and kept by the BVH in its
 * leaf slots, so that its traversal runs geom_cone_hit() on them. */
typedef struct cone_axis {
    vec3 base;    /* centre of the base disc */
    vec3 w;       /* unit axis */
    double rb;    /* base radius */
    double h;     /* height (length of apex - base) */
    double k;     /* radius slope along w */
} cone_axis_t;

GEOM_INLINE void geom_cone_axis(const cone_t *c, cone_axis_t *a)
{
    vec3 ax = v3_sub(c->apex, c->base);
    a->base = c->base;
    a->rb = c->rb;
    a->h = v3_len(ax);
    a->w = a->h > 0 ? v3_scale(ax, 1.0 / a->h) : v3(0, 0, 1);
    a->k = a->h > 0 ? (c->ra - c->rb) / a->h : 0;
}

/* The open truncated cone of axis terms ca (the one cone kernel:
 * geom_cone() is this on geom_cone_axis()'s terms). */
GEOM_INLINE bool geom_cone_hit(const cone_axis_t *ca, const ray_t *r, double tmax, double *t)
{
    const vec3 w = ca->w;
    const double hh = ca->h, k = ca->k, rb = ca->rb;
    if (!(hh > 0))
        return false;
    /* Relative to the base: p(t) = f + t d, height h = dot(p, w), radial
     * part p - h w; on the surface |p - h w| = rb + k h, 0 <= h <= hh. */
    vec3 f = v3_sub(r->o, ca->base);
    double fh = v3_dot(f, w), dh = v3_dot(r->d, w);
    vec3 fp = v3_madd(f, w, -fh), dp = v3_madd(r->d, w, -dh);
    double rf = rb + k * fh; /* radius at the origin's height */
    double a = v3_dot(dp, dp) - k * k * dh * dh;
    double bh = -(v3_dot(fp, dp) - k * dh * rf);
    double fpfp = v3_dot(fp, fp);
    double cc = fpfp - rf * rf;
    /* Most rays miss the cone's whole surface: the discriminant first. */
    double disc = 0;
    if (a != 0) {
        disc = bh * bh - a * cc;
        if (!(disc >= 0))
            return false;
    }
    /* cc is within err_cc of its exact value (the rounding of f, fh, fp,
     * rf, the squares and the difference): below it the origin is on the
     * cone and the root nearer to 0 is the surface at the origin itself. */
    double fl1 = fabs(f.x) + fabs(f.y) + fabs(f.z);
    double fpl1 = fabs(fp.x) + fabs(fp.y) + fabs(fp.z);
    double err_cc = RAY_GAMMA(16) * (fl1 * (fpl1 + fabs(k * rf)) + fpfp + rf * rf);
    bool near_ok = fabs(cc) > err_cc;
    double roots[2];
    int n = 0;
    if (a == 0) {
        /* Ray parallel to a generator line: linear, -2 bh t + cc = 0. */
        if (bh == 0 || !near_ok)
            return false;
        roots[0] = cc / (2 * bh);
        n = 1;
    } else {
        double tn, tf;
        if (!geom_quad_roots(a, bh, cc, disc, &tn, &tf))
            return false;
        /* ascending; the near root only when it is not the origin */
        if (!near_ok) {
            roots[n++] = tf;
        } else {
            roots[n++] = tn < tf ? tn : tf;
            roots[n++] = tn < tf ? tf : tn;
        }
    }
    for (int i = 0; i < n; i++) {
        double tt = roots[i];
        if (!(tt > r->tmin && tt < tmax))
            continue;
        double h = fh + tt * dh;
        if (h >= 0 && h <= hh && rb + k * h >= 0) {
            *t = tt;
            return true;
        }
    }
    return false;
}

/* Open truncated cone c: geom_cone_hit() on geom_cone_axis(c). */
GEOM_INLINE bool geom_cone(const cone_t *c, const ray_t *r, double tmax, double *t)
{
    cone_axis_t ca;
    geom_cone_axis(c, &ca);
    return geom_cone_hit(&ca, r, tmax, t);
}

/* Tests primitive id against r, updating *h when it is nearer, or at the
 * same t with a smaller id (the tie-break every scheme shares). Counts the
 * test in the matching counters field (c may be NULL). Returns true when *h
 * was updated. */
struct counters;
bool geom_prim_update(const scene_t *s, uint32_t id, const ray_t *r, const ray_pre_t *pre,
                      hit_t *h, struct counters *c);

/* Everything shading needs about a hit. */
typedef struct surface {
    vec3 p;            /* hit point (re-projected onto the primitive) */
    vec3 perr;         /* bound on |p - a point of the exact surface|, per component, >= 0 */
    vec3 ng;           /* unit geometric normal, outward (front side) */
    vec3 ns;           /* unit shading normal, same hemisphere as ng */
    double u, v;       /* texture coordinates */
    uint32_t material; /* material index */
} surface_t;

/* Fills *sf for hit h of ray r. Normals are the primitive's outward ones;
 * the shader decides the side from dot(r->d, ng). Never NaN: degenerate
 * interpolated normals fall back to the geometric normal. */
void geom_surface(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf);

/* geom_surface() with (u, v) computed only when want_uv (else 0): the
 * shader asks for them only in scenes with textures, which saves the
 * atan2 and acos of every sphere and cone hit elsewhere. */
void geom_surface_ex(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf,
                     bool want_uv);

/* The material index of primitive id (what geom_surface() reports). */
uint32_t geom_material(const scene_t *s, uint32_t id);

/* Axis-aligned bounds of a primitive (not for planes). */
void geom_bounds(const scene_t *s, uint32_t id, vec3 *lo, vec3 *hi);

#endif
