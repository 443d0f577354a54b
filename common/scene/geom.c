/*
 * geom.c - ray/primitive intersection kernels and hit records. See geom.h.
 *
 * No fixed epsilons anywhere: every kernel works relative to a point of the
 * primitive (sphere centre, cone base, plane origin, the ray origin for the
 * triangle's shear) and accepts tmin < t < tmax. NaN inputs (a zero
 * direction, say) make every comparison false and so report a miss.
 */
#include "scene/geom.h"

#include <assert.h>
#include <math.h>

#include "base/stats.h"

/* The kernels (triangle, sphere, cone, plane) are in geom.h (inline). */

#define GEOM_PI 3.14159265358979323846

/* ---- the shared update ------------------------------------------------ */

bool geom_prim_update(const scene_t *s, uint32_t id, const ray_t *r, const ray_pre_t *pre,
                      hit_t *h, counters_t *c)
{
    uint32_t i = PRIM_INDEX(id);
    double t = 0, b1 = 0, b2 = 0;
    bool hit = false;
    /* Kernels run to r->tmax, not h->t, so that a hit at exactly h->t
     * reaches the tie-break below. */
    switch (PRIM_KIND(id)) {
    case PRIM_SPHERE:
        if (c)
            c->tests_sphere++;
        hit = geom_sphere(&s->spheres[i], r, r->tmax, &t);
        break;
    case PRIM_CONE:
        if (c)
            c->tests_cone++;
        hit = geom_cone(&s->cones[i], r, r->tmax, &t);
        break;
    case PRIM_TRI: {
        if (c)
            c->tests_tri++;
        const tri_t *tr = &s->tris[i];
        hit = geom_tri(s->pos[tr->v[0]], s->pos[tr->v[1]], s->pos[tr->v[2]], r, pre, r->tmax, &t,
                       &b1, &b2);
        break;
    }
    default:
        if (c)
            c->tests_plane++;
        hit = geom_plane(&s->planes[i], r, r->tmax, &t);
        break;
    }
    return hit && geom_hit_update(h, id, t, b1, b2);
}

/* ---- surfaces --------------------------------------------------------- */

/* u in [0, 1) from an angle in (-pi, pi]. */
static double angle_u(double y, double x)
{
    double u = atan2(y, x) / (2 * GEOM_PI);
    if (u < 0)
        u += 1;
    if (!(u < 1) || !(u >= 0)) /* rounding of -tiny + 1, or NaN */
        u = 0;
    return u;
}

static double clamp1(double x) { return x < -1 ? -1 : x > 1 ? 1 : x; }

static vec3 v3_abs(vec3 a) { return v3(fabs(a.x), fabs(a.y), fabs(a.z)); }

/* The hit point errors (perr) below are derived in docs/rendering.md,
 * "Offsets from error bounds". Each bounds, per component, the distance
 * from the computed point to a point of the exact primitive. */

static void surface_tri(const scene_t *s, const hit_t *h, surface_t *sf)
{
    const tri_t *tr = &s->tris[PRIM_INDEX(h->prim)];
    vec3 p0 = s->pos[tr->v[0]], p1 = s->pos[tr->v[1]], p2 = s->pos[tr->v[2]];
    double b0 = 1 - h->b1 - h->b2;
    vec3 q0 = v3_scale(p0, b0), q1 = v3_scale(p1, h->b1), q2 = v3_scale(p2, h->b2);
    sf->p = v3_add(v3_add(q0, q1), q2);
    /* The barycentric combination: gamma(7) sum |b_i v_i| (pbrt-v4). */
    sf->perr = v3_scale(v3_add(v3_add(v3_abs(q0), v3_abs(q1)), v3_abs(q2)), RAY_GAMMA(7));
    sf->ng = v3_norm(v3_cross(v3_sub(p1, p0), v3_sub(p2, p0)));
    sf->ns = sf->ng;
    if (tr->material & TRI_SMOOTH) {
        vec3 n0 = s->nrm[tr->v[0]], n1 = s->nrm[tr->v[1]], n2 = s->nrm[tr->v[2]];
        vec3 n = v3_add(v3_add(v3_scale(n0, b0), v3_scale(n1, h->b1)), v3_scale(n2, h->b2));
        double l = v3_len(n);
        if (l > 0 && isfinite(l)) {
            n = v3_scale(n, 1.0 / l);
            sf->ns = v3_dot(n, sf->ng) < 0 ? v3_neg(n) : n;
        }
    }
    if (tr->material & TRI_UV) {
        vec2 t0 = s->uv[tr->v[0]], t1 = s->uv[tr->v[1]], t2 = s->uv[tr->v[2]];
        sf->u = b0 * t0.u + h->b1 * t1.u + h->b2 * t2.u;
        sf->v = b0 * t0.v + h->b1 * t1.v + h->b2 * t2.v;
    } else {
        sf->u = h->b1;
        sf->v = h->b2;
    }
}

static void surface_sphere(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf,
                           bool want_uv)
{
    const sphere_t *sp = &s->spheres[PRIM_INDEX(h->prim)];
    vec3 q = v3_sub(v3_madd(r->o, r->d, h->t), sp->c);
    vec3 n = v3_norm(q);
    if (v3_is_zero(n))
        n = v3(0, 0, 1);
    sf->p = v3_madd(sp->c, n, sp->r);
    /* Re-projected relative to the centre: r n is within gamma(6) r |n|
     * of a point of the sphere, the sum with the centre rounds by
     * gamma(1) |p|. */
    sf->perr = v3_add(v3_scale(v3_abs(n), RAY_GAMMA(6) * sp->r), v3_scale(v3_abs(sf->p), RAY_GAMMA(1)));
    sf->ng = n;
    sf->ns = n;
    if (want_uv) {
        sf->u = angle_u(n.y, n.x);
        sf->v = acos(clamp1(n.z)) / GEOM_PI;
    } else {
        sf->u = sf->v = 0;
    }
}

static void surface_plane(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf)
{
    const plane_t *pl = &s->planes[PRIM_INDEX(h->prim)];
    vec3 p = v3_madd(r->o, r->d, h->t);
    vec3 q = v3_sub(p, pl->origin);
    vec3 qp = v3_madd(q, pl->n, -v3_dot(q, pl->n)); /* onto the plane */
    sf->p = v3_add(pl->origin, qp);
    /* The plane is flat, so a box along n is enough: e bounds p's distance
     * from the plane. The projection (n . q, |n|^2 = 1 only to a few ulps,
     * the product, the difference) and the sum with the plane's point each
     * round within gamma of |n| . (|q| + |qp| + |p| + |origin|): from the
     * point and the plane's offset d = n . origin. */
    vec3 terms = v3_add(v3_add(v3_abs(q), v3_abs(qp)), v3_add(v3_abs(sf->p), v3_abs(pl->origin)));
    double e = RAY_GAMMA(10) * ray_err_dot(pl->n, terms);
    sf->perr = v3_scale(v3_abs(pl->n), e);
    q = qp;
    sf->ng = pl->n;
    sf->ns = pl->n;
    sf->u = v3_dot(q, pl->tu);
    sf->v = v3_dot(q, pl->tv);
}

static void surface_cone(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf,
                         bool want_uv)
{
    const cone_t *c = &s->cones[PRIM_INDEX(h->prim)];
    cone_axis_t ca;
    geom_cone_axis(c, &ca);
    const vec3 w = ca.w;
    const double hh = ca.h, k = ca.k;
    vec3 tu, tv;
    v3_frame(w, &tu, &tv);
    vec3 q = v3_sub(v3_madd(r->o, r->d, h->t), c->base);
    double ht = v3_dot(q, w);
    ht = ht < 0 ? 0 : ht > hh ? hh : ht;
    vec3 radial = v3_norm(v3_madd(q, w, -v3_dot(q, w)));
    if (v3_is_zero(radial))
        radial = tu; /* on the axis (a pointed apex): any direction */
    double rad = c->rb + k * ht;
    vec3 pa = v3_add(c->base, v3_scale(w, ht)); /* on the axis */
    sf->p = v3_add(pa, v3_scale(radial, rad));
    /* Re-projected in the cone's frame: the sums and products round by
     * gamma(3) of the terms, the radius by gamma(4), and the direction of
     * radial (unit and perpendicular to w to a few ulps of |q|) moves the
     * point by gamma(8) (|q| + rad + |k| ht) in any direction. */
    vec3 terms = v3_add(v3_add(v3_abs(c->base), v3_scale(v3_abs(w), ht)), v3_abs(sf->p));
    double iso = RAY_GAMMA(8) * (fabs(q.x) + fabs(q.y) + fabs(q.z) + fabs(rad) + fabs(k) * ht);
    sf->perr = v3_add(v3_add(v3_scale(terms, RAY_GAMMA(3)),
                             v3_scale(v3_abs(radial), RAY_GAMMA(4) * (fabs(c->rb) + fabs(k) * ht))),
                      v3(iso, iso, iso));
    /* Gradient of |q_perp| - (rb + k h): outward. */
    sf->ng = v3_norm(v3_madd(radial, w, -k));
    sf->ns = sf->ng;
    sf->u = want_uv ? angle_u(v3_dot(radial, tv), v3_dot(radial, tu)) : 0;
    sf->v = hh > 0 ? ht / hh : 0;
}

void geom_surface(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf)
{
    geom_surface_ex(s, r, h, sf, true);
}

void geom_surface_ex(const scene_t *s, const ray_t *r, const hit_t *h, surface_t *sf,
                     bool want_uv)
{
    assert(h->prim != PRIM_NONE); /* only hits have surfaces */
    switch (PRIM_KIND(h->prim)) {
    case PRIM_TRI:
        surface_tri(s, h, sf);
        break;
    case PRIM_SPHERE:
        surface_sphere(s, r, h, sf, want_uv);
        break;
    case PRIM_CONE:
        surface_cone(s, r, h, sf, want_uv);
        break;
    default:
        surface_plane(s, r, h, sf);
        break;
    }
    sf->material = geom_material(s, h->prim);
}

uint32_t geom_material(const scene_t *s, uint32_t id)
{
    uint32_t i = PRIM_INDEX(id);
    switch (PRIM_KIND(id)) {
    case PRIM_SPHERE:
        return s->spheres[i].material;
    case PRIM_CONE:
        return s->cones[i].material;
    case PRIM_TRI:
        return s->tris[i].material & TRI_MAT_MASK;
    default:
        return s->planes[i].material;
    }
}

/* ---- bounds ----------------------------------------------------------- */

void geom_bounds(const scene_t *s, uint32_t id, vec3 *lo, vec3 *hi)
{
    uint32_t i = PRIM_INDEX(id);
    switch (PRIM_KIND(id)) {
    case PRIM_SPHERE: {
        const sphere_t *sp = &s->spheres[i];
        vec3 r = v3(sp->r, sp->r, sp->r);
        *lo = v3_sub(sp->c, r);
        *hi = v3_add(sp->c, r);
        break;
    }
    case PRIM_CONE: {
        /* Each end disc (centre C, radius R, axis w) spans
         * R sqrt(1 - w_i^2) along axis i; the cone is their hull. */
        const cone_t *c = &s->cones[i];
        cone_axis_t ca;
        geom_cone_axis(c, &ca);
        const vec3 w = ca.w;
        /* sqrt(1 - w_i^2) from the other two components, which does not
         * cancel when w_i is near 1 */
        vec3 e = v3(sqrt(w.y * w.y + w.z * w.z), sqrt(w.z * w.z + w.x * w.x),
                    sqrt(w.x * w.x + w.y * w.y));
        vec3 eb = v3_scale(e, c->rb), ea = v3_scale(e, c->ra);
        *lo = v3_min(v3_sub(c->base, eb), v3_sub(c->apex, ea));
        *hi = v3_max(v3_add(c->base, eb), v3_add(c->apex, ea));
        /* The square roots and products round: widen by far more than
         * their error so the box is conservative. */
        double pad = 0x1p-40 * (fmax(v3_maxabs(*lo), v3_maxabs(*hi)) + fmax(c->rb, c->ra));
        *lo = v3_sub(*lo, v3(pad, pad, pad));
        *hi = v3_add(*hi, v3(pad, pad, pad));
        break;
    }
    case PRIM_TRI: {
        const tri_t *tr = &s->tris[i];
        vec3 p0 = s->pos[tr->v[0]], p1 = s->pos[tr->v[1]], p2 = s->pos[tr->v[2]];
        *lo = v3_min(p0, v3_min(p1, p2));
        *hi = v3_max(p0, v3_max(p1, p2));
        break;
    }
    default: /* planes are unbounded */
        *lo = v3(-INFINITY, -INFINITY, -INFINITY);
        *hi = v3(INFINITY, INFINITY, INFINITY);
        break;
    }
}
