/* instance.c - instancing: per-instance BVHs, the static world, the
 * per-frame top level, object-space rays and world-space surfaces. See
 * instance.h. */
#include "accel/instance.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Relative margin of the top level's slab test and of its pruning: far
 * above the few roundings of a plane distance in double. */
#define TOP_GROW (1 + 0x1p-30)
/* Relative padding of an instance's world box, over the rounding of its
 * transformed corners. */
#define TOP_PAD 0x1p-30
/* Depth of the top level: median splits halve, so at most 33 for 2^32
 * instances; a stack of two entries per level. */
#define TOP_STACK 80

/* ---- the per-job set ----------------------------------------------------- */

typedef struct inst_obj {
    bvh_t *bvh;    /* over the instance's primitives, object space */
    float box[6];  /* object-space bounds (lo, hi) */
    bool empty;    /* no primitives */
} inst_obj_t;

struct inst_set {
    const scene_t *s;
    bvh_t *world;      /* every sphere, cone and triangle of no instance */
    inst_obj_t *obj;   /* s->ninsts */
    uint32_t nobj;
};

static void seterr(char *err, size_t errlen, const char *msg)
{
    if (err && errlen)
        snprintf(err, errlen, "%s", msg);
}

/* The number of primitives of kind k (PRIM_SPHERE, PRIM_CONE, PRIM_TRI). */
static uint32_t kind_count(const scene_t *s, int k)
{
    return k == PRIM_SPHERE ? s->nspheres : k == PRIM_CONE ? s->ncones : s->ntris;
}

static const char *const kind_names[INST_KINDS] = {"sphere", "cone", "triangle"};

inst_set_t *inst_set_build(const scene_t *s, char *err, size_t errlen)
{
    for (uint32_t i = 0; i < s->ninsts; i++) {
        const inst_t *in = &s->insts[i];
        for (int k = 0; k < INST_KINDS; k++) {
            uint64_t end = (uint64_t)in->first[k] + in->count[k];
            if (end > kind_count(s, k)) {
                if (err && errlen)
                    snprintf(err, errlen,
                             "accel: instance %u ('%.32s'): %s range [%u, %llu) beyond the "
                             "scene's %u",
                             (unsigned)i, in->name, kind_names[k], (unsigned)in->first[k],
                             (unsigned long long)end, (unsigned)kind_count(s, k));
                return NULL;
            }
        }
    }
    inst_set_t *set = calloc(1, sizeof *set);
    uint64_t nall = (uint64_t)s->nspheres + s->ncones + s->ntris;
    uint8_t *in_inst = calloc(nall ? nall : 1, 1);
    uint32_t *ids = malloc((size_t)(nall ? nall : 1) * sizeof *ids);
    if (!set || !in_inst || !ids)
        goto oom;
    set->s = s;
    set->obj = calloc(s->ninsts ? s->ninsts : 1, sizeof *set->obj);
    if (!set->obj)
        goto oom;
    set->nobj = s->ninsts;
    /* offset of kind k's primitives in in_inst */
    uint64_t base[INST_KINDS] = {0, s->nspheres, (uint64_t)s->nspheres + s->ncones};
    for (uint32_t i = 0; i < s->ninsts; i++) {
        const inst_t *in = &s->insts[i];
        uint32_t n = 0;
        for (int k = 0; k < INST_KINDS; k++)
            for (uint32_t j = in->first[k]; j < in->first[k] + in->count[k]; j++) {
                in_inst[base[k] + j] = 1;
                ids[n++] = PRIM_ID(k, j);
            }
        inst_obj_t *o = &set->obj[i];
        o->bvh = bvh_build_ids(s, ids, n, true, err, errlen);
        if (!o->bvh)
            goto fail;
        o->empty = !bvh_bounds(o->bvh, o->box);
    }
    uint32_t nw = 0;
    for (int k = 0; k < INST_KINDS; k++)
        for (uint32_t j = 0; j < kind_count(s, k); j++)
            if (!in_inst[base[k] + j])
                ids[nw++] = PRIM_ID(k, j);
    set->world = bvh_build_ids(s, ids, nw, true, err, errlen);
    if (!set->world)
        goto fail;
    free(in_inst);
    free(ids);
    return set;
oom:
    seterr(err, errlen, "accel: out of memory");
fail:
    free(in_inst);
    free(ids);
    inst_set_destroy(&set);
    return NULL;
}

void inst_set_destroy(inst_set_t **setp)
{
    if (!setp || !*setp)
        return;
    inst_set_t *set = *setp;
    for (uint32_t i = 0; set->obj && i < set->nobj; i++)
        bvh_destroy(&set->obj[i].bvh);
    free(set->obj);
    bvh_destroy(&set->world);
    free(set);
    *setp = NULL;
}

const bvh_t *inst_set_world(const inst_set_t *set) { return set->world; }

void inst_set_info(const inst_set_t *set, accel_info_t *info)
{
    bvh_info(set->world, info);
    for (uint32_t i = 0; i < set->nobj; i++)
        bvh_info(set->obj[i].bvh, info);
    info->bytes += sizeof *set + (size_t)set->nobj * sizeof *set->obj;
}

/* ---- transforms ------------------------------------------------------------ */

/* One instance at one frame: M (object to world), its inverse, and what
 * the error bounds of inst_surface() need (docs/geometry.md). */
typedef struct inst_xf {
    xform_t m;          /* object to world */
    xform_t inv;        /* world to object: the inverse computed from m */
    vec3 nm[3];         /* normal matrix rows: cofactors of m's linear part, sign of det */
    double am[3][4];    /* |m|, element by element */
    double ainv[3][4];  /* |inv| */
    double res[3][4];   /* bound on |inv m - I| (the composition's deviation) */
    bool live;          /* invertible and finite: in the top level */
} inst_xf_t;

#define GAMMA4 RAY_GAMMA(4)

/* The linear part of t applied to v (a direction: no translation). */
static inline vec3 xf_vector(const xform_t *t, vec3 v)
{
    return v3(t->m[0][0] * v.x + t->m[0][1] * v.y + t->m[0][2] * v.z,
              t->m[1][0] * v.x + t->m[1][1] * v.y + t->m[1][2] * v.z,
              t->m[2][0] * v.x + t->m[2][1] * v.y + t->m[2][2] * v.z);
}

/* a[i][0..2] . v + a[i][3] * w for a 3x4 array of bounds (all >= 0). */
static inline vec3 abs_apply(const double a[3][4], vec3 v, double w)
{
    return v3(a[0][0] * v.x + a[0][1] * v.y + a[0][2] * v.z + a[0][3] * w,
              a[1][0] * v.x + a[1][1] * v.y + a[1][2] * v.z + a[1][3] * w,
              a[2][0] * v.x + a[2][1] * v.y + a[2][2] * v.z + a[2][3] * w);
}

static inline vec3 v3_absv(vec3 a) { return v3(fabs(a.x), fabs(a.y), fabs(a.z)); }

/* Fills x from m; false (x->live false) when m is singular or not
 * finite. */
static bool xf_make(const xform_t *m, inst_xf_t *x)
{
    memset(x, 0, sizeof *x);
    x->m = *m;
    const double(*a)[4] = m->m;
    vec3 c[3]; /* cofactor rows of the linear part: A^-1 = C^T / det */
    double det = xform_cofactors(m, c);
    if (!(det != 0) || !isfinite(det))
        return false;
    for (int i = 0; i < 3; i++) {
        x->nm[i] = det < 0 ? v3_neg(c[i]) : c[i];
        for (int j = 0; j < 3; j++)
            x->inv.m[i][j] = v3_get(c[j], i) / det;
    }
    for (int i = 0; i < 3; i++)
        x->inv.m[i][3] = -(x->inv.m[i][0] * a[0][3] + x->inv.m[i][1] * a[1][3] +
                           x->inv.m[i][2] * a[2][3]);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 4; j++) {
            if (!isfinite(a[i][j]) || !isfinite(x->inv.m[i][j]))
                return false;
            x->am[i][j] = fabs(a[i][j]);
            x->ainv[i][j] = fabs(x->inv.m[i][j]);
        }
    /* The residual: the computed inv * m minus the identity, plus the
     * rounding of computing it (gamma(4) of the products' magnitudes),
     * grown by 2^-50 for the rounding of this bound itself. */
    xform_t p = xform_mul(&x->inv, m);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 4; j++) {
            double mag = x->ainv[i][0] * x->am[0][j] + x->ainv[i][1] * x->am[1][j] +
                         x->ainv[i][2] * x->am[2][j] + (j == 3 ? x->ainv[i][3] : 0);
            double dev = fabs(p.m[i][j] - (i == j ? 1.0 : 0.0));
            x->res[i][j] = (dev + GAMMA4 * mag) * (1 + 0x1p-50);
        }
    x->live = true;
    return true;
}

/* Ray r in the object space of x: o' = inv o, d' = inv d (linear part,
 * not renormalised: the same t names the same point). */
static inline ray_t xf_ray(const inst_xf_t *x, const ray_t *r)
{
    ray_t o;
    o.o = xform_point(&x->inv, r->o);
    o.d = xf_vector(&x->inv, r->d);
    o.tmin = r->tmin;
    o.tmax = r->tmax;
    return o;
}

/* xform_normal() with the cofactors of the frame. */
static inline vec3 xf_normal(const inst_xf_t *x, vec3 n)
{
    return v3_norm(v3(v3_dot(x->nm[0], n), v3_dot(x->nm[1], n), v3_dot(x->nm[2], n)));
}

/* ---- the top level ----------------------------------------------------------- */

typedef struct top_node {
    double lo[3], hi[3]; /* world box */
    uint32_t index;      /* interior: first of its two children; leaf: the instance */
    uint32_t leaf;       /* 1 for a leaf */
} top_node_t;

typedef struct top_item {
    double lo[3], hi[3], c[3];
    uint32_t inst;
} top_item_t;

struct inst_top {
    const inst_set_t *set;
    inst_xf_t *xf;     /* set->nobj */
    top_node_t *nodes; /* root first; each interior node's children side by side */
    uint32_t nnodes;
    uint32_t nlive;    /* instances in the top level (leaves) */
};

/* World box of object box b through x: the 8 corners through m, padded
 * by the rounding of xform_point (gamma(4) of each term) and a relative
 * TOP_PAD of the box's magnitude. */
static void world_box(const inst_xf_t *x, const float b[6], double lo[3], double hi[3])
{
    for (int k = 0; k < 3; k++) {
        lo[k] = INFINITY;
        hi[k] = -INFINITY;
    }
    double mag = 0;
    for (int corner = 0; corner < 8; corner++) {
        vec3 p = v3(b[corner & 1 ? 3 : 0], b[corner & 2 ? 4 : 1], b[corner & 4 ? 5 : 2]);
        vec3 q = xform_point(&x->m, p);
        vec3 e = abs_apply(x->am, v3_absv(p), 1);
        double qa[3] = {q.x, q.y, q.z}, ea[3] = {e.x, e.y, e.z};
        for (int k = 0; k < 3; k++) {
            double pad = GAMMA4 * ea[k];
            lo[k] = fmin(lo[k], qa[k] - pad);
            hi[k] = fmax(hi[k], qa[k] + pad);
            mag = fmax(mag, ea[k]);
        }
    }
    double pad = TOP_PAD * mag + 0x1p-1000;
    for (int k = 0; k < 3; k++) {
        lo[k] -= pad;
        hi[k] += pad;
    }
}

typedef struct top_key {
    double c;     /* centroid on the cut axis */
    uint32_t inst; /* second key */
    uint32_t at;   /* position in the range */
} top_key_t;

static int cmp_key(const void *pa, const void *pb)
{
    const top_key_t *a = pa, *b = pb;
    if (a->c != b->c)
        return a->c < b->c ? -1 : 1;
    return a->inst < b->inst ? -1 : a->inst > b->inst;
}

/* Sorts items by (centroid on axis, instance), a total order, through
 * the scratch arrays keys and tmp (n each). */
static void top_sort(top_item_t *it, uint32_t n, int axis, top_key_t *keys, top_item_t *tmp)
{
    for (uint32_t i = 0; i < n; i++) {
        keys[i] = (top_key_t){it[i].c[axis], it[i].inst, i};
        tmp[i] = it[i];
    }
    qsort(keys, n, sizeof *keys, cmp_key);
    for (uint32_t i = 0; i < n; i++)
        it[i] = tmp[keys[i].at];
}

typedef struct top_builder {
    inst_top_t *t;
    top_key_t *keys; /* scratch for top_sort() */
    top_item_t *tmp;
    uint32_t next;   /* the next free node */
} top_builder_t;

/* Node ni over items [0, n); its children go to the next two free
 * nodes. */
static void top_rec(top_builder_t *tb, top_item_t *it, uint32_t n, uint32_t ni)
{
    top_node_t *node = &tb->t->nodes[ni];
    double clo[3] = {INFINITY, INFINITY, INFINITY}, chi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int k = 0; k < 3; k++) {
        node->lo[k] = INFINITY;
        node->hi[k] = -INFINITY;
    }
    for (uint32_t i = 0; i < n; i++)
        for (int k = 0; k < 3; k++) {
            node->lo[k] = fmin(node->lo[k], it[i].lo[k]);
            node->hi[k] = fmax(node->hi[k], it[i].hi[k]);
            clo[k] = fmin(clo[k], it[i].c[k]);
            chi[k] = fmax(chi[k], it[i].c[k]);
        }
    if (n == 1) {
        node->leaf = 1;
        node->index = it[0].inst;
        return;
    }
    int axis = 0;
    for (int k = 1; k < 3; k++)
        if (chi[k] - clo[k] > chi[axis] - clo[axis])
            axis = k;
    top_sort(it, n, axis, tb->keys, tb->tmp);
    uint32_t kids = tb->next;
    tb->next += 2;
    node->leaf = 0;
    node->index = kids;
    uint32_t mid = n / 2;
    top_rec(tb, it, mid, kids);
    top_rec(tb, it + mid, n - mid, kids + 1);
}

inst_top_t *inst_top_build(const inst_set_t *set, const xform_t *xf, char *err, size_t errlen)
{
    inst_top_t *t = calloc(1, sizeof *t);
    size_t nmax = set->nobj ? set->nobj : 1;
    top_item_t *it = malloc(2 * nmax * sizeof *it); /* the items, then top_sort()'s copy */
    top_key_t *keys = malloc(nmax * sizeof *keys);
    if (!t || !it || !keys)
        goto oom;
    t->set = set;
    t->xf = calloc(nmax, sizeof *t->xf);
    if (!t->xf)
        goto oom;
    for (uint32_t i = 0; i < set->nobj; i++) {
        inst_xf_t *x = &t->xf[i];
        if (!xf_make(&xf[i], x) || set->obj[i].empty) {
            x->live = false;
            continue;
        }
        top_item_t *e = &it[t->nlive++];
        world_box(x, set->obj[i].box, e->lo, e->hi);
        for (int k = 0; k < 3; k++)
            e->c[k] = 0.5 * e->lo[k] + 0.5 * e->hi[k];
        e->inst = i;
    }
    if (t->nlive) {
        t->nodes = malloc((2 * (size_t)t->nlive - 1) * sizeof *t->nodes);
        if (!t->nodes)
            goto oom;
        top_builder_t tb = {t, keys, it + nmax, 1};
        top_rec(&tb, it, t->nlive, 0);
        t->nnodes = tb.next;
    }
    free(it);
    free(keys);
    return t;
oom:
    free(it);
    free(keys);
    inst_top_destroy(&t);
    seterr(err, errlen, "accel: out of memory");
    return NULL;
}

void inst_top_destroy(inst_top_t **tp)
{
    if (!tp || !*tp)
        return;
    free((*tp)->xf);
    free((*tp)->nodes);
    free(*tp);
    *tp = NULL;
}

void inst_top_info(const inst_top_t *t, accel_info_t *info)
{
    info->nodes += t->nnodes;
    info->leaves += t->nlive;
    info->bytes += sizeof *t + (size_t)t->set->nobj * sizeof *t->xf +
                   (size_t)t->nnodes * sizeof *t->nodes;
}

/* ---- queries ----------------------------------------------------------------- */

typedef struct top_ray {
    double o[3], inv[3];
    int sgn[3]; /* 1 where the direction is negative (signbit: -0 too) */
    double tmin;
} top_ray_t;

static void top_ray_setup(const ray_t *r, top_ray_t *tr)
{
    double o[3] = {r->o.x, r->o.y, r->o.z}, d[3] = {r->d.x, r->d.y, r->d.z};
    for (int k = 0; k < 3; k++) {
        tr->o[k] = o[k];
        tr->inv[k] = 1.0 / d[k];
        tr->sgn[k] = signbit(d[k]) ? 1 : 0;
    }
    tr->tmin = r->tmin;
}

/* The slab test of bvh.c in double on a node's box, against (tmin, tfar];
 * *tn the entry distance. A NaN (0 * inf: a ray in a face plane) keeps the
 * interval as it is. */
static bool top_box(const top_node_t *n, const top_ray_t *tr, double tfar, double *tn)
{
    double t0 = tr->tmin, t1 = tfar;
    for (int k = 0; k < 3; k++) {
        double nb = tr->sgn[k] ? n->hi[k] : n->lo[k], fb = tr->sgn[k] ? n->lo[k] : n->hi[k];
        double a = (nb - tr->o[k]) * tr->inv[k], b = (fb - tr->o[k]) * tr->inv[k];
        t0 = a > t0 ? a : t0;
        t1 = b < t1 ? b : t1;
    }
    *tn = t0;
    return t0 <= t1 * TOP_GROW;
}

/* (t, prim, instance i) before h's (t, prim, h->inst)? */
static inline bool hit_before(const hit_t *l, uint32_t i, const hit_t *h)
{
    if (l->t != h->t)
        return l->t < h->t;
    if (l->prim != h->prim)
        return l->prim < h->prim;
    return i < h->inst;
}

static void test_inst(const inst_top_t *t, uint32_t i, const scene_t *s, const ray_t *r, hit_t *h,
                      counters_t *c)
{
    ray_t ro = xf_ray(&t->xf[i], r);
    /* From h's t with no primitive: a hit at exactly h->t reaches the
     * merge below, which applies the order across instances. */
    hit_t l = {h->t, PRIM_NONE, 0, 0, INST_NONE};
    bvh_closest(t->set->obj[i].bvh, s, &ro, &l, c);
    if (l.prim != PRIM_NONE && hit_before(&l, i, h)) {
        *h = l;
        h->inst = i;
    }
}

typedef struct top_entry {
    uint32_t node;
    double tn;
} top_entry_t;

void inst_closest(const inst_top_t *t, const scene_t *s, const ray_t *r, hit_t *h, counters_t *c)
{
    if (!t->nnodes)
        return;
    top_ray_t tr;
    top_ray_setup(r, &tr);
    top_entry_t stack[TOP_STACK];
    int sp = 0;
    double tn;
    if (c)
        c->tests_bound++;
    if (!top_box(&t->nodes[0], &tr, h->t, &tn))
        return;
    stack[sp++] = (top_entry_t){0, tn};
    while (sp > 0) {
        top_entry_t e = stack[--sp];
        if (e.tn > h->t * TOP_GROW)
            continue;
        const top_node_t *n = &t->nodes[e.node];
        if (n->leaf) {
            test_inst(t, n->index, s, r, h, c);
            continue;
        }
        double ta, tb;
        bool ha = top_box(&t->nodes[n->index], &tr, h->t, &ta);
        bool hb = top_box(&t->nodes[n->index + 1], &tr, h->t, &tb);
        if (c)
            c->tests_bound += 2;
        top_entry_t ea = {n->index, ta}, eb = {n->index + 1, tb};
        if (ha && hb) { /* the farther waits below the nearer */
            if (tb < ta) {
                stack[sp++] = ea;
                stack[sp++] = eb;
            } else {
                stack[sp++] = eb;
                stack[sp++] = ea;
            }
        } else if (ha) {
            stack[sp++] = ea;
        } else if (hb) {
            stack[sp++] = eb;
        }
    }
}

bool inst_prim_hit(const inst_top_t *t, const scene_t *s, const ray_t *r, uint32_t i,
                   uint32_t prim, hit_t *h, counters_t *c)
{
    if (i >= t->set->nobj || !t->xf[i].live)
        return false;
    /* the object-space ray and the kernel of test_inst()'s traversal */
    ray_t ro = xf_ray(&t->xf[i], r);
    ray_pre_t pre = {0, 0, 0, 0, 0, 0};
    if (PRIM_KIND(prim) == PRIM_TRI)
        geom_ray_pre(&ro, &pre);
    hit_t l = {ro.tmax, PRIM_NONE, 0, 0, INST_NONE};
    if (!geom_prim_update(s, prim, &ro, &pre, &l, c))
        return false;
    *h = l;
    h->inst = i;
    return true;
}

bool inst_any(const inst_top_t *t, const scene_t *s, const ray_t *r, counters_t *c)
{
    uint32_t prim, inst;
    return inst_any_occ(t, s, r, &prim, &inst, c);
}

bool inst_any_occ(const inst_top_t *t, const scene_t *s, const ray_t *r, uint32_t *prim,
                  uint32_t *inst, counters_t *c)
{
    *prim = PRIM_NONE;
    *inst = INST_NONE;
    if (!t->nnodes)
        return false;
    top_ray_t tr;
    top_ray_setup(r, &tr);
    uint32_t stack[TOP_STACK];
    int sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
        const top_node_t *n = &t->nodes[stack[--sp]];
        double tn;
        if (c)
            c->tests_bound++;
        if (!top_box(n, &tr, r->tmax, &tn))
            continue;
        if (n->leaf) {
            ray_t ro = xf_ray(&t->xf[n->index], r);
            if (bvh_any_prim(t->set->obj[n->index].bvh, s, &ro, prim, c)) {
                *inst = n->index;
                return true;
            }
            continue;
        }
        stack[sp++] = n->index + 1;
        stack[sp++] = n->index;
    }
    return false;
}

/* ---- surfaces ---------------------------------------------------------------- */

void inst_surface(const inst_top_t *t, const scene_t *s, const ray_t *r, const hit_t *h,
                  surface_t *sf, bool want_uv)
{
    const inst_xf_t *x = &t->xf[h->inst];
    ray_t ro = xf_ray(x, r);
    surface_t so;
    geom_surface_ex(s, &ro, h, &so, want_uv);
    *sf = so;
    sf->p = xform_point(&x->m, so.p);
    /* The error bound (docs/geometry.md, "Instances"), per component:
     *  e1 = (1 + gamma4) |M| e + gamma4 (|M| |p| + |t|): the object-space
     *       bound e carried through M, and the rounding of M p;
     *  b  = gamma4 (|M^-1| (|p'| + e1) + |t^-1|) + R (|p| + e): how far
     *       the object-space image of a ray origin near p' can be from
     *       the exact M^-1 of it (the rounding of M^-1 o, and the
     *       residual R of the computed M^-1 M - I);
     *  e2 = |M| b: that distance seen in world space;
     * perr' = (e1 + e2) (1 + 2^-20), the factor covering the second-order
     * terms (the origin's offset itself, the bounds' own rounding). */
    vec3 ap = v3_absv(so.p);
    vec3 e1 = v3_add(v3_scale(abs_apply(x->am, so.perr, 0), 1 + GAMMA4),
                     v3_scale(abs_apply(x->am, ap, 1), GAMMA4));
    vec3 b = v3_add(v3_scale(abs_apply(x->ainv, v3_add(v3_absv(sf->p), e1), 1), GAMMA4),
                    abs_apply(x->res, v3_add(ap, so.perr), 1));
    vec3 e2 = abs_apply(x->am, b, 0);
    sf->perr = v3_scale(v3_add(e1, e2), 1 + 0x1p-20);
    sf->ng = xf_normal(x, so.ng);
    vec3 ns = xf_normal(x, so.ns);
    /* a non-uniform scale can turn the shading normal across the
     * geometric one: keep it in ng's hemisphere (geom.h's contract) */
    sf->ns = v3_dot(ns, sf->ng) < 0 ? v3_neg(ns) : ns;
}

void inst_tri_vertex(const inst_top_t *t, const scene_t *s, const hit_t *h, int k, vec3 *p,
                     vec3 *n)
{
    const inst_xf_t *x = &t->xf[h->inst];
    uint32_t v = s->tris[PRIM_INDEX(h->prim)].v[k];
    *p = xform_point(&x->m, s->pos[v]);
    *n = xf_normal(x, s->nrm[v]);
}
