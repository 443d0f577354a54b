/*
 * accel.c - acceleration schemes behind one interface. See accel.h.
 *
 * Every primitive test goes through geom_prim_update() (or, in the BVH,
 * the same kernel on bit-identical vertex copies with the same tie-break),
 * and no scheme discards a bound whose entry distance is within the
 * current best t, so all schemes return the same closest hit.
 *
 * Bounding spheres (ACCEL_SPHERE, ACCEL_SPHERES): centre at the middle of the box of the
 * bounded vertices, radius the largest distance to them, padded by a
 * relative 2^-30; the ray/sphere test is conservative by the same margin.
 */
#include "accel/accel.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "accel/bvh.h"
#include "accel/instance.h"

#define BSPH_PAD 0x1p-30

/* A bounding sphere over triangles [first_tri, first_tri + ntri) or, for
 * an object in ACCEL_SPHERES, over groups [first, first + count). */
typedef struct bsph {
    vec3 c;
    double r;
    uint32_t first_tri, ntri;
    uint32_t first, count;
    uint32_t group_size; /* objects: triangles per group */
} bsph_t;

struct accel {
    accel_info_t info;
    bvh_t *bvh;      /* ACCEL_BVH; with instances the static world's (iset's) */
    inst_set_t *iset; /* instances: the per-job structures (owned by the shared accel) */
    bool iset_owned;
    inst_top_t *top; /* instances: the top level (owned) */
    embree_accel_t *emb; /* ACCEL_EMBREE */
    bsph_t *objs;    /* ACCEL_SPHERE(S): one per object */
    uint32_t nobjs;
    bsph_t *groups;  /* ACCEL_SPHERES: groups of all objects */
    uint32_t ngroups;
    uint32_t *loose; /* ACCEL_SPHERE(S): ids tested directly (not planes) */
    uint32_t nloose;
    bvh_t *tbvh;      /* ACCEL_BVH with refraction: the transmitters' BVH (accel_opaque_only()) */
    uint32_t *tplanes; /* and their planes (ids) */
    uint32_t ntplanes;
};

static void seterr(char *err, size_t errlen, const char *msg)
{
    if (err && errlen)
        snprintf(err, errlen, "%s", msg);
}

/* ---- bounding spheres --------------------------------------------------- */

static void bsph_make(const scene_t *s, uint32_t first_tri, uint32_t ntri, bsph_t *b)
{
    vec3 lo = v3(INFINITY, INFINITY, INFINITY), hi = v3_neg(lo);
    for (uint32_t i = first_tri; i < first_tri + ntri; i++)
        for (int k = 0; k < 3; k++) {
            vec3 p = s->pos[s->tris[i].v[k]];
            lo = v3_min(lo, p);
            hi = v3_max(hi, p);
        }
    vec3 c = v3_scale(v3_add(lo, hi), 0.5);
    double r2 = 0;
    for (uint32_t i = first_tri; i < first_tri + ntri; i++)
        for (int k = 0; k < 3; k++) {
            double d2 = v3_len2(v3_sub(s->pos[s->tris[i].v[k]], c));
            r2 = d2 > r2 ? d2 : r2;
        }
    b->c = c;
    b->r = sqrt(r2) * (1 + BSPH_PAD) + BSPH_PAD * v3_maxabs(c) + 0x1p-1000;
    b->first_tri = first_tri;
    b->ntri = ntri;
    b->first = b->count = 0;
    b->group_size = 0;
}

/* Conservative: true unless the sphere misses the ray's line, lies behind
 * tmin or begins beyond tbest (ties kept). */
static bool bsph_hit(const bsph_t *b, const ray_t *r, double tbest, counters_t *c)
{
    if (c)
        c->tests_bound++;
    vec3 f = v3_sub(b->c, r->o);
    double a = v3_dot(r->d, r->d);
    double tc = v3_dot(f, r->d) / a;
    vec3 l = v3_madd(f, r->d, -tc); /* centre minus its nearest point on the line */
    double r2 = b->r * b->r, d2 = v3_dot(l, l);
    if (d2 > r2)
        return false;
    double half = sqrt((r2 - d2) / a);
    double margin = BSPH_PAD * (fabs(tc) + half + b->r / sqrt(a));
    if (tc + half + margin < r->tmin)
        return false;
    if (tc - half - margin > tbest)
        return false;
    return true;
}

static int build_spheres(accel_t *a, const scene_t *s, bool groups, char *err, size_t errlen)
{
    uint8_t *covered = calloc(s->ntris ? s->ntris : 1, 1);
    a->objs = calloc(s->nobjects ? s->nobjects : 1, sizeof *a->objs);
    if (!covered || !a->objs)
        goto oom;
    uint64_t ngroups = 0;
    for (uint32_t i = 0; i < s->nobjects; i++) {
        const object_t *o = &s->objects[i];
        uint64_t first = o->first_tri, end = first + o->ntri;
        if (end > s->ntris || o->ntri == 0)
            continue; /* scene_commit refuses these; be safe */
        bsph_t *ob = &a->objs[a->nobjs++];
        bsph_make(s, o->first_tri, o->ntri, ob);
        ob->group_size = o->group_size ? o->group_size : o->ntri;
        for (uint64_t t = first; t < end; t++)
            covered[t] = 1;
        uint32_t gs = o->group_size ? o->group_size : o->ntri;
        ngroups += (o->ntri + (uint64_t)gs - 1) / gs;
    }
    if (groups) {
        a->groups = calloc(ngroups ? ngroups : 1, sizeof *a->groups);
        if (!a->groups)
            goto oom;
        for (uint32_t i = 0; i < a->nobjs; i++) {
            bsph_t *ob = &a->objs[i];
            uint32_t gs = ob->group_size;
            ob->first = a->ngroups;
            for (uint32_t t = 0; t < ob->ntri; t += gs) {
                uint32_t n = ob->ntri - t < gs ? ob->ntri - t : gs;
                bsph_make(s, ob->first_tri + t, n, &a->groups[a->ngroups++]);
            }
            ob->count = a->ngroups - ob->first;
        }
    }
    uint64_t nl = (uint64_t)s->nspheres + s->ncones;
    for (uint32_t i = 0; i < s->ntris; i++)
        nl += !covered[i];
    a->loose = malloc((size_t)(nl ? nl : 1) * sizeof *a->loose);
    if (!a->loose)
        goto oom;
    for (uint32_t i = 0; i < s->nspheres; i++)
        a->loose[a->nloose++] = PRIM_ID(PRIM_SPHERE, i);
    for (uint32_t i = 0; i < s->ncones; i++)
        a->loose[a->nloose++] = PRIM_ID(PRIM_CONE, i);
    for (uint32_t i = 0; i < s->ntris; i++)
        if (!covered[i])
            a->loose[a->nloose++] = PRIM_ID(PRIM_TRI, i);
    free(covered);
    a->info.nodes = a->nobjs + a->ngroups;
    a->info.leaves = groups ? a->ngroups : a->nobjs;
    a->info.depth = a->nobjs ? (groups ? 2 : 1) : 0;
    a->info.bytes = (a->nobjs + a->ngroups) * sizeof(bsph_t) + a->nloose * sizeof(uint32_t);
    return 0;
oom:
    free(covered);
    seterr(err, errlen, "accel: out of memory");
    return -1;
}

/* ---- the transmitters (accel_opaque_only()) ------------------------------ */

static bool transmits(const scene_t *s, uint32_t id)
{
    return s->materials[geom_material(s, id)].kt > 0;
}

/* The BVH over the bounded primitives whose material transmits, and the
 * list of such planes, in a scene with refraction (else nothing). */
static int build_transmitters(accel_t *a, const scene_t *s, char *err, size_t errlen)
{
    if (!s->effects.refraction)
        return 0;
    uint64_t nb = (uint64_t)s->nspheres + s->ncones + s->ntris;
    uint32_t *ids = malloc((size_t)(nb ? nb : 1) * sizeof *ids);
    a->tplanes = malloc((s->nplanes ? s->nplanes : 1) * sizeof *a->tplanes);
    if (!ids || !a->tplanes) {
        free(ids);
        seterr(err, errlen, "accel: out of memory");
        return -1;
    }
    uint32_t n = 0;
    for (uint32_t i = 0; i < s->nspheres; i++)
        if (transmits(s, PRIM_ID(PRIM_SPHERE, i)))
            ids[n++] = PRIM_ID(PRIM_SPHERE, i);
    for (uint32_t i = 0; i < s->ncones; i++)
        if (transmits(s, PRIM_ID(PRIM_CONE, i)))
            ids[n++] = PRIM_ID(PRIM_CONE, i);
    for (uint32_t i = 0; i < s->ntris; i++)
        if (transmits(s, PRIM_ID(PRIM_TRI, i)))
            ids[n++] = PRIM_ID(PRIM_TRI, i);
    for (uint32_t i = 0; i < s->nplanes; i++)
        if (transmits(s, PRIM_ID(PRIM_PLANE, i)))
            a->tplanes[a->ntplanes++] = PRIM_ID(PRIM_PLANE, i);
    /* object splits only: the tree answers short any-hit queries, where
     * spatial splits save less than they cost to build */
    a->tbvh = bvh_build_ids_opts(s, ids, n, true, false, err, errlen);
    free(ids);
    if (!a->tbvh)
        return -1;
    accel_info_t ti = {0}; /* the tree of the scene is what info reports; this adds memory */
    bvh_info(a->tbvh, &ti);
    a->info.bytes += ti.bytes + a->ntplanes * sizeof *a->tplanes;
    return 0;
}

/* ---- kinds -------------------------------------------------------------- */

static const char *const accel_names[ACCEL_NKINDS] = {"none", "sphere", "spheres", "bvh",
                                                      "embree"};

const char *accel_kind_name(enum accel_kind k)
{
    return (unsigned)k < ACCEL_NKINDS ? accel_names[k] : "?";
}

int accel_kind_parse(const char *name, enum accel_kind *k)
{
    for (int i = 0; i < ACCEL_NKINDS; i++) {
        if (strcmp(name, accel_names[i]) == 0) {
            *k = (enum accel_kind)i;
            return 0;
        }
    }
    return -1;
}

/* ---- build -------------------------------------------------------------- */

accel_t *accel_build(const scene_t *s, enum accel_kind kind, char *err, size_t errlen)
{
    double t0 = stats_now();
    if (!s) {
        seterr(err, errlen, "accel: no scene");
        return NULL;
    }
    if ((unsigned)kind >= ACCEL_NKINDS) {
        seterr(err, errlen, "accel: unknown acceleration kind");
        return NULL;
    }
    /* scene_commit() validates the scene first; a direct caller may not
     * have, and the builds index vertex arrays with these. */
    for (uint32_t i = 0; i < s->ntris; i++) {
        const tri_t *t = &s->tris[i];
        if (t->v[0] >= s->nverts || t->v[1] >= s->nverts || t->v[2] >= s->nverts) {
            if (err && errlen)
                snprintf(err, errlen, "accel: triangle %u: vertex index out of range",
                         (unsigned)i);
            return NULL;
        }
    }
    accel_t *a = calloc(1, sizeof *a);
    if (!a) {
        seterr(err, errlen, "accel: out of memory");
        return NULL;
    }
    a->info.kind = kind;
    int rc = 0;
    if (kind == ACCEL_BVH) {
        a->bvh = bvh_build(s, err, errlen);
        if (a->bvh)
            bvh_info(a->bvh, &a->info);
        else
            rc = -1;
        if (!rc)
            rc = build_transmitters(a, s, err, errlen);
    } else if (kind == ACCEL_EMBREE) {
        a->emb = embree_build(s, err, errlen);
        if (a->emb)
            a->info.bytes += embree_bytes(a->emb);
        else
            rc = -1;
    } else if (kind == ACCEL_SPHERE || kind == ACCEL_SPHERES) {
        rc = build_spheres(a, s, kind == ACCEL_SPHERES, err, errlen);
    }
    if (rc) {
        accel_destroy(&a);
        return NULL;
    }
    a->info.bytes += sizeof *a;
    a->info.build_s = stats_now() - t0;
    return a;
}

void accel_destroy(accel_t **a)
{
    if (!a || !*a)
        return;
    if (!(*a)->iset)
        bvh_destroy(&(*a)->bvh);
    inst_top_destroy(&(*a)->top);
    if ((*a)->iset_owned)
        inst_set_destroy(&(*a)->iset);
    embree_destroy(&(*a)->emb);
    free((*a)->objs);
    free((*a)->groups);
    free((*a)->loose);
    bvh_destroy(&(*a)->tbvh);
    free((*a)->tplanes);
    free(*a);
    *a = NULL;
}

const accel_info_t *accel_info(const accel_t *a) { return &a->info; }

/* ---- instances ------------------------------------------------------------ */

/* A BVH accel over set (owned or not) with the top level for xf. */
static accel_t *accel_instanced(inst_set_t *set, bool owned, const xform_t *xf, char *err,
                                size_t errlen)
{
    double t0 = stats_now();
    accel_t *a = calloc(1, sizeof *a);
    if (!a) {
        if (owned)
            inst_set_destroy(&set);
        seterr(err, errlen, "accel: out of memory");
        return NULL;
    }
    a->info.kind = ACCEL_BVH;
    a->iset = set;
    a->iset_owned = owned;
    a->bvh = (bvh_t *)inst_set_world(set); /* not owned: accel_destroy() knows by iset */
    a->top = inst_top_build(set, xf, err, errlen);
    if (!a->top) {
        accel_destroy(&a);
        return NULL;
    }
    inst_set_info(set, &a->info);
    inst_top_info(a->top, &a->info);
    a->info.bytes += sizeof *a;
    a->info.build_s = stats_now() - t0;
    return a;
}

accel_t *accel_build_shared(const scene_t *s, enum accel_kind kind, char *err, size_t errlen)
{
    double t0 = stats_now();
    if (kind != ACCEL_BVH) {
        if (err && errlen)
            snprintf(err, errlen, "animated instances need --accel bvh (not --accel %s)",
                     accel_kind_name(kind));
        return NULL;
    }
    if (!s || !s->committed) {
        seterr(err, errlen, "accel: the scene is not committed");
        return NULL;
    }
    xform_t *id = malloc((s->ninsts ? s->ninsts : 1) * sizeof *id);
    if (!id) {
        seterr(err, errlen, "accel: out of memory");
        return NULL;
    }
    for (uint32_t i = 0; i < s->ninsts; i++)
        id[i] = xform_identity();
    inst_set_t *set = inst_set_build(s, err, errlen);
    accel_t *a = set ? accel_instanced(set, true, id, err, errlen) : NULL;
    free(id);
    if (a)
        a->info.build_s = stats_now() - t0;
    return a;
}

accel_t *accel_build_frame(const accel_t *shared, const xform_t *xf, char *err, size_t errlen)
{
    if (!shared || !shared->iset) {
        seterr(err, errlen, "accel: a frame needs the structure of accel_build_shared()");
        return NULL;
    }
    return accel_instanced(shared->iset, false, xf, err, errlen);
}

/* ---- queries ------------------------------------------------------------ */

/* Rays the kernels can answer: finite origin, finite non-zero direction,
 * an interval that is not empty. */
static bool ray_ok(const ray_t *r)
{
    /* x - x is 0 exactly when x is finite (NaN for +-inf and NaN), so the
     * sum is 0 exactly when all six components are finite. */
    double z = (r->o.x - r->o.x) + (r->o.y - r->o.y) + (r->o.z - r->o.z) + (r->d.x - r->d.x) +
               (r->d.y - r->d.y) + (r->d.z - r->d.z);
    return z == 0 && !v3_is_zero(r->d) && r->tmin < r->tmax && !isnan(r->tmin);
}

/* One primitive: updates h, or with any set returns true on any hit
 * (with id in h->prim). */
static bool test_prim(const scene_t *s, uint32_t id, const ray_t *r, const ray_pre_t *pre,
                      hit_t *h, counters_t *c, bool any)
{
    if (!any)
        return geom_prim_update(s, id, r, pre, h, c);
    hit_t tmp = {r->tmax, PRIM_NONE, 0, 0, INST_NONE};
    if (!geom_prim_update(s, id, r, pre, &tmp, c))
        return false;
    h->prim = id;
    return true;
}

static bool test_tris(const scene_t *s, uint32_t first, uint32_t n, const ray_t *r,
                      const ray_pre_t *pre, hit_t *h, counters_t *c, bool any)
{
    for (uint32_t i = first; i < first + n; i++)
        if (test_prim(s, PRIM_ID(PRIM_TRI, i), r, pre, h, c, any) && any)
            return true;
    return false;
}

/* The planes, unbounded, tested apart from the BVH and Embree: cheap, and
 * often near (a floor) so they tighten h->t first. With any set, true at
 * the first hit, its id in h->prim. */
static bool test_planes(const scene_t *s, const ray_t *r, hit_t *h, counters_t *c, bool any)
{
    for (uint32_t i = 0; i < s->nplanes; i++) {
        double t;
        if (c)
            c->tests_plane++;
        if (!geom_plane(&s->planes[i], r, r->tmax, &t))
            continue;
        if (any) {
            h->prim = PRIM_ID(PRIM_PLANE, i);
            return true;
        }
        geom_hit_update(h, PRIM_ID(PRIM_PLANE, i), t, 0, 0);
    }
    return false;
}

/* Closest (any = false: updates h, returns false) or any hit, for the
 * schemes other than the BVH (accel_closest() and accel_any() call the
 * BVH themselves, without this dispatch). */
static bool query(const accel_t *a, const scene_t *s, const ray_t *r, hit_t *h, counters_t *c,
                  bool any)
{
    if (a->info.kind == ACCEL_EMBREE) {
        if (test_planes(s, r, h, c, any))
            return true;
        if (any)
            return embree_any(a->emb, s, r, c);
        embree_closest(a->emb, s, r, h, c);
        return false;
    }
    if (test_planes(s, r, h, c, any))
        return true;
    ray_pre_t pre;
    geom_ray_pre(r, &pre);
    switch (a->info.kind) {
    case ACCEL_SPHERE:
    case ACCEL_SPHERES:
        for (uint32_t i = 0; i < a->nloose; i++)
            if (test_prim(s, a->loose[i], r, &pre, h, c, any) && any)
                return true;
        for (uint32_t i = 0; i < a->nobjs; i++) {
            const bsph_t *ob = &a->objs[i];
            if (!bsph_hit(ob, r, h->t, c))
                continue;
            if (a->info.kind == ACCEL_SPHERE) {
                if (test_tris(s, ob->first_tri, ob->ntri, r, &pre, h, c, any))
                    return true;
                continue;
            }
            for (uint32_t g = ob->first; g < ob->first + ob->count; g++) {
                const bsph_t *gr = &a->groups[g];
                if (bsph_hit(gr, r, h->t, c) &&
                    test_tris(s, gr->first_tri, gr->ntri, r, &pre, h, c, any))
                    return true;
            }
        }
        return false;
    default:
        for (uint32_t i = 0; i < s->nspheres; i++)
            if (test_prim(s, PRIM_ID(PRIM_SPHERE, i), r, &pre, h, c, any) && any)
                return true;
        for (uint32_t i = 0; i < s->ncones; i++)
            if (test_prim(s, PRIM_ID(PRIM_CONE, i), r, &pre, h, c, any) && any)
                return true;
        return test_tris(s, 0, s->ntris, r, &pre, h, c, any);
    }
}

bool accel_closest(const accel_t *a, const scene_t *s, const ray_t *r, hit_t *h, counters_t *c)
{
    h->t = r->tmax;
    h->prim = PRIM_NONE;
    h->b1 = h->b2 = 0;
    h->inst = INST_NONE;
    if (!ray_ok(r))
        return false;
    if (a->info.kind == ACCEL_BVH) { /* the common case, without the dispatch; the
                                       * BVH computes the triangle shear if needed */
        test_planes(s, r, h, c, false);
        bvh_closest(a->bvh, s, r, h, c);
        if (a->top)
            inst_closest(a->top, s, r, h, c);
    } else {
        query(a, s, r, h, c, false);
    }
    if (h->prim == PRIM_NONE) {
        h->t = r->tmax;
        return false;
    }
    return true;
}

bool accel_any_occ(const accel_t *a, const scene_t *s, const ray_t *r, hit_t *occ,
                   counters_t *c)
{
    hit_t h = {r->tmax, PRIM_NONE, 0, 0, INST_NONE};
    *occ = h;
    if (!ray_ok(r))
        return false;
    if (a->info.kind == ACCEL_BVH) {
        if (test_planes(s, r, &h, c, true) || bvh_any_prim(a->bvh, s, r, &h.prim, c) ||
            (a->top && inst_any_occ(a->top, s, r, &h.prim, &h.inst, c))) {
            occ->prim = h.prim;
            occ->inst = h.inst;
            return true;
        }
        return false;
    }
    bool hit = query(a, s, r, &h, c, true);
    if (hit && a->info.kind != ACCEL_EMBREE) /* Embree's triangles do not say */
        occ->prim = h.prim;
    return hit;
}

bool accel_any(const accel_t *a, const scene_t *s, const ray_t *r, counters_t *c)
{
    hit_t occ;
    return accel_any_occ(a, s, r, &occ, c);
}

bool accel_transmitters(const accel_t *a) { return a->tbvh != NULL; }

bool accel_opaque_to(const accel_t *a, const scene_t *s, const ray_t *r, double t,
                     counters_t *c)
{
    if (!a->tbvh || !(t > r->tmin && t < r->tmax) || !ray_ok(r))
        return false;
    ray_t q = *r;
    q.tmax = nextafter(t, INFINITY); /* hits at t too */
    for (uint32_t i = 0; i < a->ntplanes; i++) {
        double tp;
        if (c)
            c->tests_plane++;
        if (geom_plane(&s->planes[PRIM_INDEX(a->tplanes[i])], &q, q.tmax, &tp))
            return false;
    }
    return !bvh_any(a->tbvh, s, &q, c);
}

bool accel_prim_hit(const accel_t *a, const scene_t *s, const ray_t *r, uint32_t prim,
                    uint32_t inst, hit_t *h, counters_t *c)
{
    /* Embree's float kernels may answer otherwise than the double one. */
    if (prim == PRIM_NONE || a->info.kind == ACCEL_EMBREE || !ray_ok(r))
        return false;
    if (inst != INST_NONE)
        return a->top && inst_prim_hit(a->top, s, r, inst, prim, h, c);
    ray_pre_t pre = {0, 0, 0, 0, 0, 0};
    if (PRIM_KIND(prim) == PRIM_TRI)
        geom_ray_pre(r, &pre);
    hit_t l = {r->tmax, PRIM_NONE, 0, 0, INST_NONE};
    if (!geom_prim_update(s, prim, r, &pre, &l, c))
        return false;
    *h = l;
    return true;
}

void accel_surface_inst(const accel_t *a, const scene_t *s, const ray_t *r, const hit_t *h,
                        surface_t *sf, bool want_uv)
{
    inst_surface(a->top, s, r, h, sf, want_uv);
}

void accel_tri_vertex_inst(const accel_t *a, const scene_t *s, const hit_t *h, int k, vec3 *p,
                           vec3 *n)
{
    inst_tri_vertex(a->top, s, h, k, p, n);
}
