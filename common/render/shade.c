/*
 * shade.c - Whitted shading. See shade.h.
 *
 * Only the effects the scene calls for run: shadow rays only when there
 * are lights, reflection rays only for materials with kr > 0 (or Fresnel
 * glass, or transmitting surfaces under the SPD procedure), refraction
 * only for kt > 0, texture lookups only for textured materials. The
 * counters prove it.
 */
#include "render/shade.h"

#include <math.h>

#include "accel/accel.h"
#include "scene/geom.h"
#include "scene/texture.h"

bool shade_refract(vec3 d, vec3 n, double eta, vec3 *t)
{
    double cos_i = -v3_dot(d, n);
    if (cos_i > 1)
        cos_i = 1;
    double sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if (sin2_t >= 1.0)
        return false;
    double cos_t = sqrt(1.0 - sin2_t);
    *t = v3_norm(v3_madd(v3_scale(d, eta), n, eta * cos_i - cos_t));
    return true;
}

double shade_fresnel(double cos_i, double eta)
{
    cos_i = fmin(fmax(cos_i, 0.0), 1.0);
    double sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if (sin2_t >= 1.0)
        return 1.0;
    double cos_t = sqrt(1.0 - sin2_t);
    /* r_s and r_p with eta = eta_i / eta_t */
    double rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    double rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    double r = 0.5 * (rs * rs + rp * rp);
    return fmin(fmax(r, 0.0), 1.0);
}

/* Index of refraction of the medium a ray is in (air = 1). */
static double media_ior(const scene_t *s, const media_t *m)
{
    return m->n > 0 ? s->materials[m->mat[m->n - 1]].ior : 1.0;
}

/* m without material mat (the innermost occurrence). */
static media_t media_leave(const media_t *m, uint32_t mat)
{
    media_t r = *m;
    for (int i = r.n - 1; i >= 0; i--) {
        if (r.mat[i] == mat) {
            for (int j = i; j < r.n - 1; j++)
                r.mat[j] = r.mat[j + 1];
            r.n--;
            break;
        }
    }
    return r;
}

static media_t media_enter(const media_t *m, uint32_t mat)
{
    media_t r = *m;
    if (r.n < SHADE_MAX_MEDIA)
        r.mat[r.n++] = mat;
    return r;
}

void shade_occ_reset(shade_occ_t *o)
{
    for (int d = 0; d < SHADE_OCC_DEPTHS; d++)
        for (int i = 0; i < SHADE_OCC_LIGHTS; i++)
            o->prim[d][i] = PRIM_NONE; /* (inst is read only with a prim) */
}

/* What: the cached occluder of the light against r (false when nothing
 * is cached, or the cache is off). */
static bool occ_test(const shade_ctx_t *ctx, int row, uint32_t slot, const ray_t *r, hit_t *h)
{
    const shade_occ_t *o = ctx->occ;
    return o && o->prim[row][slot] != PRIM_NONE &&
           accel_prim_hit(ctx->a, ctx->s, r, o->prim[row][slot], o->inst[row][slot], h, ctx->c);
}

static void occ_keep(const shade_ctx_t *ctx, int row, uint32_t slot, const hit_t *h)
{
    shade_occ_t *o = ctx->occ;
    if (o) {
        o->prim[row][slot] = h->prim;
        o->inst[row][slot] = h->inst;
    }
}

vec3 shade_shadow(const shade_ctx_t *ctx, vec3 p, vec3 perr, vec3 ng, uint32_t light, int depth)
{
    const scene_t *s = ctx->s;
    const vec3 exact = v3(0, 0, 0); /* a point light's position has no error */
    const vec3 lp = s->lights[light].pos;
    const uint32_t slot = light % SHADE_OCC_LIGHTS;
    const int row = depth < 1 ? 0 : depth > SHADE_OCC_DEPTHS ? SHADE_OCC_DEPTHS - 1 : depth - 1;
    ctx->c->shadow++;
    ray_t r = ray_spawn_to(p, perr, ng, lp, exact);
    hit_t h;
    if (!s->effects.refraction) {
        /* Opaque occluders only: any hit blocks. The cached primitive's
         * hit is one the traversal would find (accel_prim_hit()), so
         * "blocked" is its answer too. Otherwise the traversal's answer
         * is cached: its occluder, or nothing (the next point is likely
         * lit too, and a test that fails is a cost). */
        if (occ_test(ctx, row, slot, &r, &h))
            return v3(0, 0, 0);
        bool blocked = accel_any_occ(ctx->a, s, &r, &h, ctx->c);
        occ_keep(ctx, row, slot, &h);
        return blocked ? v3(0, 0, 0) : v3(1, 1, 1);
    }

    /* With refraction, the walk below answers "blocked" at once when r's
     * nearest hit is opaque. The cached occluder (the opaque nearest hit
     * of an earlier walk) hit at t, with no transmitter hit in (tmin, t]
     * (accel_opaque_to(): the transmitters' own BVH), proves it: the
     * nearest hit is at t or nearer, and not a transmitter. */
    if (occ_test(ctx, row, slot, &r, &h) && accel_opaque_to(ctx->a, s, &r, h.t, ctx->c))
        return v3(0, 0, 0);
    /* Transparent occluders: walk the hits in order, nearest first. The
     * order is the same for every acceleration scheme, so the product is
     * too. Bounded: after 64 crossings the light counts as blocked. Its
     * first step keeps r's nearest hit for the test above when that one
     * is opaque, or nothing when r meets nothing. (Starting each search
     * from the cached occluder's hit instead, which gives the same
     * nearest hit, measured slower.) */
    vec3 tr = v3(1, 1, 1);
    for (int crossing = 0; crossing < 64; crossing++) {
        bool hit = accel_closest(ctx->a, s, &r, &h, ctx->c);
        /* the material first: an opaque hit needs no surface */
        const material_t *m = hit ? &s->materials[geom_material(s, h.prim)] : NULL;
        if (crossing == 0 && (!hit || m->kt <= 0))
            occ_keep(ctx, row, slot, &h); /* r's opaque nearest hit, or none */
        if (!hit)
            return tr;
        if (m->kt <= 0)
            return v3(0, 0, 0);
        surface_t sf;
        accel_surface(ctx->a, s, &r, &h, &sf, false);
        if (v3_dot(r.d, sf.ng) < 0) /* entering: attenuate once per object */
            tr = v3_scale(v3_mul(tr, m->color), m->kt);
        if (v3_maxc(tr) <= 0)
            return tr;
        ray_t next = ray_spawn_to(sf.p, sf.perr, sf.ng, lp, exact);
        r = next;
    }
    return v3(0, 0, 0);
}

/* What: the origin of shadow rays on a smooth-shaded triangle, lifted off
 * the flat facet towards the surface its vertex normals describe (Hanika,
 * "Hacking the shadow terminator", Ray Tracing Gems II ch. 4). Without it,
 * points where the shading normal faces a light but the facet does not
 * shadow themselves: a dark faceted band along the terminator. Each vertex
 * contributes the part of p below its tangent plane, weighted by the
 * barycentrics. side is +1 when the front face was hit, -1 otherwise.
 * *perr is p's error bound, grown by the rounding of the sum. Vertices
 * in world space (accel_tri_vertex(): an instance's through its
 * transform). */
static vec3 shadow_origin(const shade_ctx_t *ctx, const hit_t *h, vec3 p, vec3 *perr, double side)
{
    const scene_t *s = ctx->s;
    if (PRIM_KIND(h->prim) != PRIM_TRI)
        return p;
    const tri_t *t = &s->tris[PRIM_INDEX(h->prim)];
    if (!(t->material & TRI_SMOOTH))
        return p;
    double b[3] = {1.0 - h->b1 - h->b2, h->b1, h->b2};
    vec3 lift = v3(0, 0, 0);
    for (int k = 0; k < 3; k++) {
        vec3 vp, vn;
        accel_tri_vertex(ctx->a, s, h, k, &vp, &vn);
        vec3 n = v3_scale(v3_norm(vn), side);
        double below = v3_dot(v3_sub(p, vp), n);
        if (below < 0)
            lift = v3_madd(lift, n, -below * b[k]);
    }
    vec3 ps = v3_add(p, lift);
    *perr = v3_add(*perr, v3_scale(v3(fabs(ps.x), fabs(ps.y), fabs(ps.z)), RAY_GAMMA(1)));
    return ps;
}

/* Local Phong terms at a surface, n and ng_face turned towards the ray
 * (seen from outside, or from inside a transmitter under the SPD
 * procedure); shadow rays leave from ps (p, or p lifted by
 * shadow_origin), error bound ps_err; depth is the depth of the ray that
 * hit (1: an eye ray). */
static vec3 shade_local(const shade_ctx_t *ctx, int depth, const surface_t *sf, vec3 ps,
                        vec3 ps_err, const material_t *m, vec3 color, vec3 n, vec3 ng_face,
                        vec3 wo)
{
    const scene_t *s = ctx->s;
    vec3 out = v3_scale(v3_mul(color, s->ambient), m->ka);
    if (!s->effects.shadows || (m->kd <= 0 && m->ks <= 0))
        return out;
    for (uint32_t i = 0; i < s->nlights; i++) {
        const light_t *l = &s->lights[i];
        vec3 L = v3_sub(l->pos, sf->p);
        double dist = v3_len(L);
        if (dist == 0)
            continue;
        vec3 wi = v3_scale(L, 1.0 / dist);
        double cos_l = v3_dot(n, wi);
        if (cos_l <= 0) /* the surface faces away from the light: no shadow ray */
            continue;
        vec3 tr = shade_shadow(ctx, ps, ps_err, ng_face, i, depth);
        if (v3_is_zero(tr))
            continue;
        vec3 li = v3_mul(l->color, tr);
        if (m->kd > 0)
            out = v3_add(out, v3_scale(v3_mul(color, li), m->kd * cos_l));
        if (m->ks > 0) {
            vec3 rl = v3_reflect(v3_neg(wi), n);
            double cos_r = v3_dot(rl, wo);
            if (cos_r > 0)
                out = v3_add(out, v3_scale(li, m->ks * pow(cos_r, m->shininess)));
        }
    }
    return out;
}

vec3 shade_trace(const shade_ctx_t *ctx, const ray_t *r, int depth, double weight,
                 const media_t *media)
{
    const scene_t *s = ctx->s;
    const render_settings_t *rs = ctx->rs;
    hit_t h;
    if (!accel_closest(ctx->a, s, r, &h, ctx->c))
        return s->background;
    if (depth == 1)
        ctx->c->eye_hits++;

    surface_t sf;
    /* (u, v) (an atan2 and an acos on spheres) only for textured materials */
    bool want_uv = s->effects.textures && s->materials[geom_material(s, h.prim)].texture >= 0;
    accel_surface(ctx->a, s, r, &h, &sf, want_uv);
    const material_t *m = &s->materials[sf.material];

    /* Which side was hit: normals are turned to face the incoming ray. */
    bool front = v3_dot(r->d, sf.ng) < 0;
    vec3 ng = front ? sf.ng : v3_neg(sf.ng);
    vec3 n = front ? sf.ns : v3_neg(sf.ns);
    vec3 wo = v3_neg(r->d);

    if (rs->debug == DEBUG_NORMALS)
        return v3_scale(v3_add(sf.ns, v3(1, 1, 1)), 0.5);

    bool transmits = m->kt > 0;
    vec3 color = m->color;
    if (m->texture >= 0) {
        ctx->c->texture_lookups++;
        color = v3_mul(color, texture_eval(s->textures[m->texture], sf.u, sf.v, rs->tex_filter));
    }

    /* What: local shading, except on the inside surface of a transparent
     * object (light does not reach it directly). The SPD procedure shades
     * every intersection, inside surfaces of transmitters included (its
     * light-facing rule still applies, with the normal turned towards the
     * ray): under rs->spd they get local terms and shadow rays too. */
    vec3 out = v3(0, 0, 0);
    if (front || !transmits || rs->spd) {
        vec3 ps_err = sf.perr;
        vec3 ps = s->effects.smooth && s->effects.shadows
                      ? shadow_origin(ctx, &h, sf.p, &ps_err, front ? 1.0 : -1.0)
                      : sf.p;
        out = shade_local(ctx, depth, &sf, ps, ps_err, m, color, n, ng, wo);
    }

    /* What: reflection and refraction weights. Fresnel glass splits kt by
     * the exact reflectance; total internal reflection sends all of kt
     * into the reflected ray. */
    double kr = m->kr, kt = m->kt;
    vec3 tdir = v3(0, 0, 0);
    media_t inner = *media;
    if (transmits) {
        double eta_i, eta_t;
        if (front) {
            eta_i = media_ior(s, media);
            inner = media_enter(media, sf.material);
            eta_t = m->ior;
        } else {
            eta_i = m->ior;
            inner = media_leave(media, sf.material);
            eta_t = media_ior(s, &inner);
        }
        double eta = eta_i / eta_t;
        if (!shade_refract(r->d, n, eta, &tdir)) {
            ctx->c->tir++;
            kr += kt;
            kt = 0;
        } else if (m->fresnel) {
            double f = shade_fresnel(-v3_dot(r->d, n), eta);
            kr += kt * f;
            kt *= 1.0 - f;
        }
    }

    bool want_reflect = kr > 0 || (rs->spd && transmits);
    bool want_refract = kt > 0;
    if (!want_reflect && !want_refract)
        return out;
    if (depth >= rs->max_depth) {
        ctx->c->depth_limit += (uint64_t)want_reflect + (uint64_t)want_refract;
        return out;
    }
    if (want_reflect) {
        double w = weight * kr;
        if (rs->cutoff > 0 && w < rs->cutoff) {
            ctx->c->cutoff++;
        } else {
            ctx->c->reflected++;
            ray_t rr = ray_spawn(sf.p, sf.perr, ng, v3_norm(v3_reflect(r->d, n)));
            /* a mirrored direction below the geometric surface (possible
             * with shading normals) is bent back above it by the spawn */
            vec3 l = shade_trace(ctx, &rr, depth + 1, w, media);
            out = v3_madd(out, l, kr);
        }
    }
    if (want_refract) {
        double w = weight * kt;
        if (rs->cutoff > 0 && w < rs->cutoff) {
            ctx->c->cutoff++;
        } else {
            ctx->c->refracted++;
            ray_t tr = ray_spawn(sf.p, sf.perr, ng, tdir);
            vec3 l = shade_trace(ctx, &tr, depth + 1, w, &inner);
            out = v3_madd(out, l, kt);
        }
    }
    return out;
}
