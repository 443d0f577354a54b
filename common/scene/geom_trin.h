/*
 * geom_trin.h - the body of geom_tri2() and geom_tri4() and of the
 * sphere kernels geom_sph2() and geom_sph4() (geom_tri4.h), included by
 * geom_tri4.h once per lane count with TRIN_N (2 or 4), TRIN() and SPHN()
 * (the names), TRIN_FN (the function attributes), TRIN_V (the vector of
 * TRIN_N doubles) and one macro per lane operation defined; it
 * undefines them at its end. No include guard: it is a template, not a
 * header of its own.
 */

/* Coordinate k (0 x, 1 y, 2 z) of vertex v of each triangle: q[0]'s two
 * lanes (and, with four lanes, q[1]'s two). */
TRIN_FN TRIN_V TRIN(coord)(const geom_tri_pair_t *const q[2], int v, int k)
{
#if TRIN_N == 4
    return _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_load_pd(q[0]->p[3 * v + k])),
                                _mm_load_pd(q[1]->p[3 * v + k]), 1);
#else
    return _mm_load_pd(q[0]->p[3 * v + k]);
#endif
}

/* max(|a|, |b|, |c|) as geom_max3abs() */
TRIN_FN TRIN_V TRIN(max3abs)(TRIN_V a, TRIN_V b, TRIN_V c)
{
    const TRIN_V sign = TRIN_SET1(-0.0);
    a = TRIN_ANDNOT(sign, a);
    b = TRIN_ANDNOT(sign, b);
    c = TRIN_ANDNOT(sign, c);
    return TRIN_MAX(TRIN_MAX(a, b), c);
}

/* Tests the TRIN_N triangles of q[0] (and q[1] with four lanes) against r
 * with geom_tri()'s rules: returns the mask of the lanes that hit (bit j
 * for lane j: q[0]'s lanes 0 and 1, then q[1]'s), with their t, b1 and b2. */
TRIN_FN int TRIN(tri)(const geom_tri_pair_t *const q[2], const ray_t *r, const ray_pre_t *pre,
                      double tmax, double t[TRIN_N], double b1[TRIN_N], double b2[TRIN_N])
{
    const int kx = pre->kx, ky = pre->ky, kz = pre->kz;
    const double o[3] = {r->o.x, r->o.y, r->o.z};
    const TRIN_V ox = TRIN_SET1(o[kx]), oy = TRIN_SET1(o[ky]),
                  oz = TRIN_SET1(o[kz]);
    const TRIN_V sx = TRIN_SET1(pre->sx), sy = TRIN_SET1(pre->sy),
                  sz = TRIN_SET1(pre->sz);

    /* The vertices (permuted axes), then relative to the ray origin. */
    TRIN_V p0x = TRIN(coord)(q, 0, kx), p0y = TRIN(coord)(q, 0, ky),
            p0z = TRIN(coord)(q, 0, kz);
    TRIN_V p1x = TRIN(coord)(q, 1, kx), p1y = TRIN(coord)(q, 1, ky),
            p1z = TRIN(coord)(q, 1, kz);
    TRIN_V p2x = TRIN(coord)(q, 2, kx), p2y = TRIN(coord)(q, 2, ky),
            p2z = TRIN(coord)(q, 2, kz);
    TRIN_V akz = TRIN_SUB(p0z, oz), bkz = TRIN_SUB(p1z, oz),
            ckz = TRIN_SUB(p2z, oz);

    /* Shear. */
    TRIN_V ax = TRIN_SUB(TRIN_SUB(p0x, ox), TRIN_MUL(sx, akz));
    TRIN_V ay = TRIN_SUB(TRIN_SUB(p0y, oy), TRIN_MUL(sy, akz));
    TRIN_V bx = TRIN_SUB(TRIN_SUB(p1x, ox), TRIN_MUL(sx, bkz));
    TRIN_V by = TRIN_SUB(TRIN_SUB(p1y, oy), TRIN_MUL(sy, bkz));
    TRIN_V cx = TRIN_SUB(TRIN_SUB(p2x, ox), TRIN_MUL(sx, ckz));
    TRIN_V cy = TRIN_SUB(TRIN_SUB(p2y, oy), TRIN_MUL(sy, ckz));

    /* Edge functions. */
    TRIN_V u = TRIN_SUB(TRIN_MUL(cx, by), TRIN_MUL(cy, bx));
    TRIN_V v = TRIN_SUB(TRIN_MUL(ax, cy), TRIN_MUL(ay, cx));
    TRIN_V w = TRIN_SUB(TRIN_MUL(bx, ay), TRIN_MUL(by, ax));

    /* Rejected: (some < 0) and (some > 0); det != 0 (false for NaN). */
    const TRIN_V zero = TRIN_ZERO();
    TRIN_V neg = TRIN_OR(TRIN_OR(TRIN_CMPLT(u, zero),
                                            TRIN_CMPLT(v, zero)),
                               TRIN_CMPLT(w, zero));
    TRIN_V pos = TRIN_OR(TRIN_OR(TRIN_CMPGT(u, zero),
                                            TRIN_CMPGT(v, zero)),
                               TRIN_CMPGT(w, zero));
    TRIN_V det = TRIN_ADD(TRIN_ADD(u, v), w);
    TRIN_V ok = TRIN_ANDNOT(TRIN_AND(neg, pos), TRIN_CMPNEQ(det, zero));
    /* "det != 0" is true for NaN in C; geom_tri() writes !(det != 0), so a
     * NaN det passes that test there too. */
    int m = TRIN_MASK(ok);
    if (!m)
        return 0;

    TRIN_V az = TRIN_MUL(sz, akz), bz = TRIN_MUL(sz, bkz), cz = TRIN_MUL(sz, ckz);
    TRIN_V ts = TRIN_ADD(TRIN_ADD(TRIN_MUL(u, az), TRIN_MUL(v, bz)),
                               TRIN_MUL(w, cz));
    TRIN_V tt = TRIN_DIV(ts, det);
    ok = TRIN_AND(ok, TRIN_AND(TRIN_CMPGT(tt, TRIN_SET1(r->tmin)),
                                         TRIN_CMPLT(tt, TRIN_SET1(tmax))));
    m = TRIN_MASK(ok);
    if (!m)
        return 0;

    /* t within its rounding error of 0 (geom_tri()'s bound). */
    TRIN_V mx = TRIN(max3abs)(ax, bx, cx), my = TRIN(max3abs)(ay, by, cy);
    TRIN_V mz = TRIN(max3abs)(az, bz, cz), me = TRIN(max3abs)(u, v, w);
    const TRIN_V g2 = TRIN_SET1(RAY_GAMMA(2)), g3 = TRIN_SET1(RAY_GAMMA(3)),
                  g5 = TRIN_SET1(RAY_GAMMA(5));
    TRIN_V dx = TRIN_MUL(g5, TRIN_ADD(mx, mz));
    TRIN_V dy = TRIN_MUL(g5, TRIN_ADD(my, mz));
    TRIN_V dz = TRIN_MUL(g3, mz);
    TRIN_V de = TRIN_MUL(
        TRIN_SET1(2),
        TRIN_ADD(TRIN_ADD(TRIN_MUL(TRIN_MUL(g2, mx), my), TRIN_MUL(dy, mx)),
                      TRIN_MUL(dx, my)));
    TRIN_V dt = TRIN_MUL(
        TRIN_SET1(3),
        TRIN_ADD(TRIN_ADD(TRIN_MUL(TRIN_MUL(g3, me), mz), TRIN_MUL(de, mz)),
                      TRIN_MUL(dz, me)));
    const TRIN_V sign = TRIN_SET1(-0.0);
    ok = TRIN_AND(ok, TRIN_CMPGT(TRIN_ANDNOT(sign, ts), dt));
    m = TRIN_MASK(ok);
    if (!m)
        return 0;

    /* Zero area (see the top of the file for the permuted order). */
    TRIN_V e1x = TRIN_SUB(p1x, p0x), e1y = TRIN_SUB(p1y, p0y),
            e1z = TRIN_SUB(p1z, p0z);
    TRIN_V e2x = TRIN_SUB(p2x, p0x), e2y = TRIN_SUB(p2y, p0y),
            e2z = TRIN_SUB(p2z, p0z);
    TRIN_V nx = TRIN_SUB(TRIN_MUL(e1y, e2z), TRIN_MUL(e1z, e2y));
    TRIN_V ny = TRIN_SUB(TRIN_MUL(e1z, e2x), TRIN_MUL(e1x, e2z));
    TRIN_V nz = TRIN_SUB(TRIN_MUL(e1x, e2y), TRIN_MUL(e1y, e2x));
    TRIN_V flat = TRIN_AND(TRIN_AND(TRIN_CMPEQ(nx, zero),
                                               TRIN_CMPEQ(ny, zero)),
                                 TRIN_CMPEQ(nz, zero));
    ok = TRIN_ANDNOT(flat, ok);
    m = TRIN_MASK(ok);
    if (!m)
        return 0;

    TRIN_V rdet = TRIN_DIV(TRIN_SET1(1.0), det);
    TRIN_STORE(t, tt);
    TRIN_STORE(b1, TRIN_MUL(v, rdet));
    TRIN_STORE(b2, TRIN_MUL(w, rdet));
    return m;
}


/* ---- spheres: geom_sphere() per lane (SPHN() names) ---- */

/* Row k (0-2 the centre's x, y, z, 3 the squared radius) of each sphere:
 * q[0]'s two lanes (and, with four lanes, q[1]'s two). */
TRIN_FN TRIN_V SPHN(row)(const geom_sph_pair_t *const q[2], int k)
{
#if TRIN_N == 4
    return _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_load_pd(q[0]->p[k])),
                                _mm_load_pd(q[1]->p[k]), 1);
#else
    return _mm_load_pd(q[0]->p[k]);
#endif
}

/* lanes of m: a; the others: b */
TRIN_FN TRIN_V SPHN(select)(TRIN_V m, TRIN_V a, TRIN_V b)
{
    return TRIN_OR(TRIN_AND(m, a), TRIN_ANDNOT(m, b));
}

/* Tests the TRIN_N spheres of q[0] (and q[1] with four lanes) against r
 * with geom_sphere()'s operations, in its order: returns the mask of the
 * lanes that hit (bit j for lane j: q[0]'s lanes 0 and 1, then q[1]'s),
 * with their t. The negation of bh flips the sign bit, as C's unary minus
 * does; "bh >= 0 ? bh + sq : bh - sq" is a select on the ordered compare
 * (false for NaN, as in C); lanes that fail a test compute on (sqrt of a
 * negative disc, division by a zero q: NaN or infinities, no traps) and
 * are masked out. */
TRIN_FN int SPHN(hit)(const geom_sph_pair_t *const q[2], const ray_t *r, double tmax,
                      double t[TRIN_N])
{
    const TRIN_V dx = TRIN_SET1(r->d.x), dy = TRIN_SET1(r->d.y), dz = TRIN_SET1(r->d.z);
    const TRIN_V sign = TRIN_SET1(-0.0), zero = TRIN_ZERO();
    TRIN_V fx = TRIN_SUB(TRIN_SET1(r->o.x), SPHN(row)(q, 0));
    TRIN_V fy = TRIN_SUB(TRIN_SET1(r->o.y), SPHN(row)(q, 1));
    TRIN_V fz = TRIN_SUB(TRIN_SET1(r->o.z), SPHN(row)(q, 2));
    TRIN_V r2 = SPHN(row)(q, 3);
    const TRIN_V a = TRIN_SET1(r->d.x * r->d.x + r->d.y * r->d.y + r->d.z * r->d.z);
    TRIN_V bh = TRIN_XOR(sign, TRIN_ADD(TRIN_ADD(TRIN_MUL(fx, dx), TRIN_MUL(fy, dy)),
                                        TRIN_MUL(fz, dz)));
    TRIN_V s = TRIN_DIV(bh, a);
    TRIN_V lx = TRIN_ADD(fx, TRIN_MUL(dx, s)), ly = TRIN_ADD(fy, TRIN_MUL(dy, s)),
           lz = TRIN_ADD(fz, TRIN_MUL(dz, s));
    TRIN_V ll = TRIN_ADD(TRIN_ADD(TRIN_MUL(lx, lx), TRIN_MUL(ly, ly)), TRIN_MUL(lz, lz));
    TRIN_V disc = TRIN_MUL(a, TRIN_SUB(r2, ll));
    TRIN_V ok = TRIN_CMPGE(disc, zero);
    int m = TRIN_MASK(ok);
    if (!m)
        return 0;

    TRIN_V ff = TRIN_ADD(TRIN_ADD(TRIN_MUL(fx, fx), TRIN_MUL(fy, fy)), TRIN_MUL(fz, fz));
    TRIN_V c = TRIN_SUB(ff, r2);
    /* geom_quad_roots() */
    TRIN_V sq = TRIN_SQRT(disc);
    TRIN_V qq = SPHN(select)(TRIN_CMPGE(bh, zero), TRIN_ADD(bh, sq), TRIN_SUB(bh, sq));
    ok = TRIN_ANDNOT(TRIN_CMPEQ(qq, zero), ok);
    TRIN_V tn = TRIN_DIV(c, qq), tf = TRIN_DIV(qq, a);
    /* near_ok, then geom_pick_root() */
    TRIN_V near_ok = TRIN_CMPGT(TRIN_ANDNOT(sign, c),
                                TRIN_MUL(TRIN_SET1(RAY_GAMMA(7)), TRIN_ADD(ff, r2)));
    const TRIN_V tmin_v = TRIN_SET1(r->tmin), tmax_v = TRIN_SET1(tmax);
    TRIN_V n_in = TRIN_AND(near_ok, TRIN_AND(TRIN_CMPGT(tn, tmin_v), TRIN_CMPLT(tn, tmax_v)));
    TRIN_V f_in = TRIN_AND(TRIN_CMPGT(tf, tmin_v), TRIN_CMPLT(tf, tmax_v));
    /* n_in && (!f_in || tn <= tf): the near root; else f_in: the far one */
    TRIN_V take_n = TRIN_OR(TRIN_ANDNOT(f_in, n_in), TRIN_AND(n_in, TRIN_CMPLE(tn, tf)));
    ok = TRIN_AND(ok, TRIN_OR(take_n, f_in));
    m = TRIN_MASK(ok);
    if (!m)
        return 0;
    TRIN_STORE(t, SPHN(select)(take_n, tn, tf));
    return m;
}

#undef TRIN_N
#undef TRIN
#undef TRIN_FN
#undef TRIN_V
#undef TRIN_SET1
#undef TRIN_ZERO
#undef TRIN_SUB
#undef TRIN_MUL
#undef TRIN_ADD
#undef TRIN_DIV
#undef TRIN_ANDNOT
#undef TRIN_AND
#undef TRIN_OR
#undef TRIN_MAX
#undef TRIN_MASK
#undef TRIN_STORE
#undef TRIN_CMPLT
#undef TRIN_CMPGT
#undef TRIN_CMPNEQ
#undef TRIN_CMPEQ
#undef TRIN_CMPGE
#undef TRIN_CMPLE
#undef TRIN_XOR
#undef TRIN_SQRT
#undef SPHN
