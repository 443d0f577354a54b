/*
 * bvh_walk.h - the BVH's traversal loop (box test, leaf test, walk),
 * included by bvh.c once per instruction set: WALK_ISA is the suffix of
 * the names it defines (box_test_sse2, walk_sse2, ...) and WALK_AVX2 is 1
 * for the copy bvh.c compiles under `#pragma GCC target("avx2")`, which
 * bvh_closest() and bvh_any() take on a CPU that has AVX2 (checked at run
 * time, bvh.c: bvh_isa()). Not a header of its own: it uses bvh.c's types
 * and helpers.
 *
 * Both copies make the same decisions bit for bit, on any x86-64 CPU:
 * the AVX2 copy tests the eight children of a node with one 8-lane
 * operation where the SSE2 copy uses two 4-lane ones, and its triangle
 * kernel (geom_tri4(), geom_tri4.h) tests up to four triangles of a leaf
 * at once in double lanes, and its sphere kernel (geom_sph4()) four
 * spheres; each lane is the same IEEE operation in the same
 * order as the scalar code (add, sub, mul, div, min, max, compare; never a
 * fused multiply-add: AVX2 does not include FMA, and the build has
 * -ffp-contract=off), so every mask, entry distance, t and barycentric is
 * the same. The rest (stack, ordering, the double fallback for rays out of
 * the float test's range) is the same source compiled twice.
 */

#define WALK_CAT_(a, b) a##_##b
#define WALK_CAT(a, b) WALK_CAT_(a, b)
#define WALK(name) WALK_CAT(name, WALK_ISA)

/* Triangles (or spheres) per call of the leaf's SIMD kernels (geom_tri4.h). */
#if WALK_AVX2
#define WALK_TRIS 4
#else
#define WALK_TRIS 2
#endif

#if WALK_AVX2
/* The per-ray values of the float box test in all eight lanes. */
typedef struct walk8 {
    __m256 on[3], of[3], inv[3], tmin, grow, flt_min;
} walk8_t;

static RF_ALWAYS_INLINE __m256 walk8_splat(f4_t a) { return _mm256_set_m128(a, a); }

/* The eight children of n: box_test4()'s operations on 8 lanes (the
 * planes of a bvhw_node_t row are 32-byte aligned). */
static RF_ALWAYS_INLINE int box_test8(const bvhw_node_t *n, const size_t *pl, const walk8_t *w,
                                      __m256 vbest, float *tn)
{
    const char *bb = (const char *)n->b;
#define BOX_PLANE8(off) _mm256_load_ps((const float *)(const void *)(bb + (off)))
    __m256 nx = _mm256_mul_ps(_mm256_sub_ps(BOX_PLANE8(pl[0]), w->on[0]), w->inv[0]);
    __m256 fx = _mm256_mul_ps(_mm256_sub_ps(BOX_PLANE8(pl[3]), w->of[0]), w->inv[0]);
    __m256 ny = _mm256_mul_ps(_mm256_sub_ps(BOX_PLANE8(pl[1]), w->on[1]), w->inv[1]);
    __m256 fy = _mm256_mul_ps(_mm256_sub_ps(BOX_PLANE8(pl[4]), w->of[1]), w->inv[1]);
    __m256 nz = _mm256_mul_ps(_mm256_sub_ps(BOX_PLANE8(pl[2]), w->on[2]), w->inv[2]);
    __m256 fz = _mm256_mul_ps(_mm256_sub_ps(BOX_PLANE8(pl[5]), w->of[2]), w->inv[2]);
#undef BOX_PLANE8
    __m256 t0 = _mm256_max_ps(nz, _mm256_max_ps(ny, _mm256_max_ps(nx, w->tmin)));
    __m256 t1 = _mm256_min_ps(fz, _mm256_min_ps(fy, _mm256_min_ps(fx, vbest)));
    t1 = _mm256_add_ps(_mm256_mul_ps(t1, w->grow), w->flt_min);
    _mm256_storeu_ps(tn, t0);
    return _mm256_movemask_ps(_mm256_cmp_ps(t0, t1, _CMP_LE_OS));
}
#define WALK_BEST_T __m256
#define WALK_BEST_SET(x) _mm256_set1_ps(x)
#else
#define WALK_BEST_T f4_t
#define WALK_BEST_SET(x) f4_set1(x)
#endif

/* Tests the child boxes of n against (tmin, best]; returns the mask of
 * lanes hit and their entry distances in tn (floats, never above the exact
 * entry distance plus the margin). */
static RF_ALWAYS_INLINE int WALK(box_test)(const bvhw_node_t *n, const trav_t *tv, bool fast,
                                           const void *w8, WALK_BEST_T vbest, double tbest_d,
                                           float tn[BVH_W])
{
    if (fast) {
#if WALK_AVX2 && BVH_W == 8
        return box_test8(n, tv->planes, (const walk8_t *)w8, vbest, tn);
#else
        (void)w8;
        const char *bb = (const char *)n->b;
        int m = box_test4(bb, tv->planes, tv, vbest, tn);
#if BVH_W == 8
        m |= box_test4(bb + 16, tv->planes, tv, vbest, tn + 4) << 4;
#endif
        return m;
#endif
    }
    int mask = 0;
    for (int k = 0; k < BVH_W; k++) {
        bvh_node_t one;
        for (int a = 0; a < 6; a++)
            one.b[a] = n->b[a][k];
        double t;
        if (slab(&one, &tv->sr, tbest_d, &t)) {
            mask |= 1 << k;
            tn[k] = round_down(t);
        }
    }
    return mask;
}

/* Tests slots [first, first + count); for any-hit returns true at the
 * first hit, with its primitive in h->prim (only the prim). The triangle
 * shear *pre is computed at the first triangle. */
static RF_ALWAYS_INLINE bool WALK(leaf_test)(const bvh_t *b, uint32_t first, uint32_t count,
                                             const scene_t *s, const ray_t *r, ray_pre_t *pre,
                                             bool *have_pre, hit_t *h, counters_t *c, bool any)
{
#if GEOM_HAVE_TRI4
    if (count & BVH_LEAF_PAIRS) {
        /* A leaf of triangles only, in pairs (bvh_pair_t): two (SSE2)
         * or four (AVX2) at a time in the lanes of geom_tri2() /
         * geom_tri4(); the hits then go through the tie-break in slot
         * order and the counter counts what the scalar loop below would
         * have tested. */
        const bvh_pair_t *pr = &b->pairs[first];
        if (!*have_pre) {
            geom_ray_pre(r, pre);
            *have_pre = true;
        }
        for (uint32_t k = 0, ntri = BVH_LEAF_COUNT(count); k < ntri;) {
            uint32_t n = ntri - k < WALK_TRIS ? ntri - k : WALK_TRIS;
            const geom_tri_pair_t *q[2] = {&pr[0].q, &pr[n > 2].q};
            uint32_t ids[4] = {pr[0].id[0], pr[0].id[1], pr[n > 2].id[0], pr[n > 2].id[1]};
            double t[4], b1[4], b2[4];
#if WALK_TRIS == 4
            int m = n > 2 ? geom_tri4_tri(q, r, pre, r->tmax, t, b1, b2)
                          : geom_tri2_tri(q, r, pre, r->tmax, t, b1, b2);
#else
            int m = geom_tri2_tri(q, r, pre, r->tmax, t, b1, b2);
#endif
            m &= (1 << n) - 1;
            if (any && m) {
                if (c)
                    c->tests_tri += (uint64_t)ctz_mask(m) + 1;
                h->prim = ids[ctz_mask(m)];
                return true;
            }
            if (c)
                c->tests_tri += n;
            for (; m; m &= m - 1) {
                int j = ctz_mask(m);
                geom_hit_update(h, ids[j], t[j], b1[j], b2[j]);
            }
            pr += (n + 1) / 2;
            k += n;
        }
        return false;
    }
    if (count & BVH_LEAF_SPHS) {
        /* A leaf of spheres only, in pairs (bvh_sph_pair_t), the same
         * way: geom_sph2() / geom_sph4(), the tie-break in slot order,
         * the counter as the scalar loop's. */
        const bvh_sph_pair_t *pr = &b->sphs[first];
        for (uint32_t k = 0, nsph = BVH_LEAF_COUNT(count); k < nsph;) {
            uint32_t n = nsph - k < WALK_TRIS ? nsph - k : WALK_TRIS;
            const geom_sph_pair_t *q[2] = {&pr[0].q, &pr[n > 2].q};
            uint32_t ids[4] = {pr[0].id[0], pr[0].id[1], pr[n > 2].id[0], pr[n > 2].id[1]};
            double t[4];
#if WALK_TRIS == 4
            int m = n > 2 ? geom_sph4_hit(q, r, r->tmax, t) : geom_sph2_hit(q, r, r->tmax, t);
#else
            int m = geom_sph2_hit(q, r, r->tmax, t);
#endif
            m &= (1 << n) - 1;
            if (any && m) {
                if (c)
                    c->tests_sphere += (uint64_t)ctz_mask(m) + 1;
                h->prim = ids[ctz_mask(m)];
                return true;
            }
            if (c)
                c->tests_sphere += n;
            for (; m; m &= m - 1) {
                int j = ctz_mask(m);
                geom_hit_update(h, ids[j], t[j], 0, 0);
            }
            pr += (n + 1) / 2;
            k += n;
        }
        return false;
    }
#endif
    for (uint32_t i = first, e = first + count; i < e; i++) {
        const bvh_slot_t *tr = &b->slots[i];
        uint32_t id = tr->id;
        if (PRIM_KIND(id) == PRIM_TRI) {
            double t, b1, b2;
            if (c)
                c->tests_tri++;
            if (!*have_pre) {
                geom_ray_pre(r, pre);
                *have_pre = true;
            }
            if (!geom_tri(tr->p[0], tr->p[1], tr->p[2], r, pre, r->tmax, &t, &b1, &b2))
                continue;
            if (any) {
                h->prim = id;
                return true;
            }
            geom_hit_update(h, id, t, b1, b2);
        } else if (PRIM_KIND(id) == PRIM_SPHERE) {
            /* the same centre and radius as the scene's: the same bits */
            sphere_t sp = {tr->p[0], tr->p[1].x, 0};
            double t;
            if (c)
                c->tests_sphere++;
            if (!geom_sphere(&sp, r, r->tmax, &t))
                continue;
            if (any) {
                h->prim = id;
                return true;
            }
            geom_hit_update(h, id, t, 0, 0);
        } else if (PRIM_KIND(id) == PRIM_CONE) {
            /* geom_cone_axis()'s terms, precomputed: the same bits */
            cone_axis_t ca = {tr->p[0], tr->p[1], tr->p[2].x, tr->p[2].y, tr->p[2].z};
            double t;
            if (c)
                c->tests_cone++;
            if (!geom_cone_hit(&ca, r, r->tmax, &t))
                continue;
            if (any) {
                h->prim = id;
                return true;
            }
            geom_hit_update(h, id, t, 0, 0);
        } else if (any) {
            hit_t tmp = {r->tmax, PRIM_NONE, 0, 0, INST_NONE};
            if (geom_prim_update(s, id, r, pre, &tmp, c)) {
                h->prim = id;
                return true;
            }
        } else {
            geom_prim_update(s, id, r, pre, h, c);
        }
    }
    return false;
}

/* Ordered for closest hit (the nearest hit child next, the others pushed
 * farthest first); in the order of the lanes for any hit. */
static RF_ALWAYS_INLINE bool WALK(walk)(const bvh_t *b, const scene_t *s, const ray_t *r,
                                        hit_t *h, counters_t *c, bool any, const trav_t *tvp,
                                        bool fast)
{
    ray_pre_t pre;
    bool have_pre = false;
    const trav_t *tv = tvp;
#if WALK_AVX2
    walk8_t w8;
    if (fast) {
        for (int a = 0; a < 3; a++) {
            w8.on[a] = walk8_splat(tv->on[a]);
            w8.of[a] = walk8_splat(tv->of[a]);
            w8.inv[a] = walk8_splat(tv->inv[a]);
        }
        w8.tmin = walk8_splat(tv->tmin);
        w8.grow = _mm256_set1_ps(BVHW_GROW);
        w8.flt_min = _mm256_set1_ps(FLT_MIN);
    }
    const void *w8p = &w8;
#else
    const void *w8p = NULL;
#endif
    stack_entry_t stack[(BVH_W - 1) * BVH_MAX_DEPTH + BVH_W];
    int sp = 0;
    uint64_t bound_tests = 0;
    bool found = false;
    float tbest = round_up(h->t), tlim = trav_limit(tbest);
    WALK_BEST_T vbest = WALK_BEST_SET(tbest);
    stack_entry_t cur = {0, 0, 0};
    for (;;) {
        if (cur.count == 0) {
            const bvhw_node_t *n = &b->nw[cur.child];
            float tn[BVH_W];
            int mask = WALK(box_test)(n, tv, fast, w8p, vbest, h->t, tn);
            bound_tests += BVH_W;
            if (mask) {
                int k0 = ctz_mask(mask), m1 = mask & (mask - 1);
                if (!m1) { /* one child hit: no stack */
                    cur.child = n->child[k0];
                    cur.count = n->count[k0];
                    continue;
                }
                if (!(m1 & (m1 - 1))) { /* two: the farther waits */
                    int k1 = ctz_mask(m1);
                    if (!any && tn[k1] < tn[k0]) {
                        int t = k0;
                        k0 = k1;
                        k1 = t;
                    }
                    stack_entry_t far = {n->child[k1], n->count[k1], tn[k1]};
                    if (!far.count)
                        PREFETCH_NODE(&b->nw[far.child]);
                    stack[sp++] = far;
                    cur.child = n->child[k0];
                    cur.count = n->count[k0];
                    continue;
                }
                /* Three or more: pushed in lane order, or (closest hit)
                 * sorted farthest first in place by insertion (stable for
                 * equal distances), then the nearest, on top, popped. */
                stack_entry_t *e = &stack[sp];
                int ne = 0;
                for (int m = mask; m; m &= m - 1) {
                    int k = ctz_mask(m);
                    stack_entry_t x = {n->child[k], n->count[k], tn[k]};
                    if (!x.count)
                        PREFETCH_NODE(&b->nw[x.child]);
                    int j = ne++;
                    if (!any)
                        while (j > 0 && e[j - 1].tn < x.tn) {
                            e[j] = e[j - 1];
                            j--;
                        }
                    e[j] = x;
                }
                sp += ne - 1;
                cur = stack[sp];
                continue;
            }
        } else {
            double before = h->t;
            if (WALK(leaf_test)(b, cur.child, cur.count, s, r, &pre, &have_pre, h, c, any)) {
                found = true;
                goto done;
            }
            if (h->t != before) {
                tbest = round_up(h->t);
                tlim = trav_limit(tbest);
                vbest = WALK_BEST_SET(tbest);
            }
        }
        /* Pop the nearest pending entry still in reach. */
        for (;;) {
            if (sp == 0)
                goto done;
            sp--;
            if (stack[sp].tn <= tlim) {
                cur = stack[sp];
                break;
            }
        }
    }
done:
    if (c)
        c->tests_bound += bound_tests;
    return found;
}

#undef WALK_TRIS
#undef WALK_BEST_T
#undef WALK_BEST_SET
#undef WALK
#undef WALK_CAT
#undef WALK_CAT_
