/*
 * geom_tri4.h - geom_tri() (geom.h) on two or four triangles at once, in
 * the double lanes of SSE2 (geom_tri2()) or AVX (geom_tri4()): the BVH's
 * traversal (accel/bvh_walk.h) tests the triangles of a leaf with them;
 * and geom_sphere() on two or four spheres (geom_sph2(), geom_sph4()),
 * for the leaves of spheres, under the same rules (each lane is
 * geom_sphere() to the bit; sqrt and division are exact per lane).
 *
 * Each lane is geom_tri() for its triangle, bit for bit: the same IEEE
 * double operations in the same order (sub, mul, add, div, compares, and
 * max as "a > b ? a : b", which is what maxpd computes, NaN and signed
 * zeros included), never a fused multiply-add (neither SSE2 nor AVX2
 * includes FMA, and the build has -ffp-contract=off). geom_tri() returns
 * early at its rejections; here every lane runs to the end (or until no
 * lane is left) and the rejections are masks, which changes no value. Two
 * differences of form, not of result:
 *  - the triangles come in SoA pairs (geom_tri_pair_t) and their
 *    coordinates are read in the ray's permuted order (kx, ky, kz), the
 *    values geom_tri() indexes;
 *  - the zero-area check takes the cross product of the edges in that
 *    order too: its components are the original ones or, for an odd
 *    permutation, their exact negations (a b - c d and c d - a b round
 *    symmetrically), so "all three are zero" is the same.
 * The comparisons are the ordered ones of C (false for NaN) except for
 * "det != 0", which is true for NaN in C as in cmpneqpd. Only on x86-64
 * with GCC (GEOM_HAVE_TRI4); geom_tri4() only in code compiled for CPUs
 * that have AVX2 (a target("avx2") function or pragma).
 */
#ifndef RF_GEOM_TRI4_H
#define RF_GEOM_TRI4_H

#include "scene/geom.h"

#if defined(__GNUC__) && defined(__x86_64__) && !defined(RF_SIMD_NONE)
#define GEOM_HAVE_TRI4 1
#include <immintrin.h>

/* Two triangles in SIMD order: p[3 v + k][j] is coordinate k (0 x, 1 y,
 * 2 z) of vertex v of triangle j (16-byte aligned rows). */
typedef struct geom_tri_pair {
    _Alignas(16) double p[9][2];
} geom_tri_pair_t;

/* Lane j of *q: triangle p0, p1, p2. */
static inline void geom_tri_pair_set(geom_tri_pair_t *q, int j, vec3 p0, vec3 p1, vec3 p2)
{
    const vec3 v[3] = {p0, p1, p2};
    for (int k = 0; k < 3; k++) {
        q->p[3 * k][j] = v[k].x;
        q->p[3 * k + 1][j] = v[k].y;
        q->p[3 * k + 2][j] = v[k].z;
    }
}

/* Two spheres in SIMD order: p[k][j] is row k of sphere j: 0-2 the
 * centre's x, y, z, 3 the squared radius r * r (the value geom_sphere()
 * computes, so the same bits). */
typedef struct geom_sph_pair {
    _Alignas(16) double p[4][2];
} geom_sph_pair_t;

/* Lane j of *q: sphere sp. */
static inline void geom_sph_pair_set(geom_sph_pair_t *q, int j, const sphere_t *sp)
{
    q->p[0][j] = sp->c.x;
    q->p[1][j] = sp->c.y;
    q->p[2][j] = sp->c.z;
    q->p[3][j] = sp->r * sp->r;
}

/* ---- two lanes: SSE2 ---- */
#define TRIN_N 2
#define TRIN(name) geom_tri2_##name
#define TRIN_FN static inline __attribute__((always_inline))
#define TRIN_V __m128d
#define TRIN_SET1 _mm_set1_pd
#define TRIN_ZERO _mm_setzero_pd
#define TRIN_SUB _mm_sub_pd
#define TRIN_MUL _mm_mul_pd
#define TRIN_ADD _mm_add_pd
#define TRIN_DIV _mm_div_pd
#define TRIN_ANDNOT _mm_andnot_pd
#define TRIN_AND _mm_and_pd
#define TRIN_OR _mm_or_pd
#define TRIN_MAX _mm_max_pd
#define TRIN_MASK _mm_movemask_pd
#define TRIN_STORE _mm_storeu_pd
#define TRIN_CMPLT _mm_cmplt_pd
#define TRIN_CMPGT _mm_cmpgt_pd
#define TRIN_CMPNEQ _mm_cmpneq_pd
#define TRIN_CMPEQ _mm_cmpeq_pd
#define TRIN_CMPGE _mm_cmpge_pd
#define TRIN_CMPLE _mm_cmple_pd
#define TRIN_XOR _mm_xor_pd
#define TRIN_SQRT _mm_sqrt_pd
#define SPHN(name) geom_sph2_##name
#include "scene/geom_trin.h" /* which undefines the TRIN macros */

/* ---- four lanes: AVX ---- */
#define TRIN_N 4
#define TRIN(name) geom_tri4_##name
#define TRIN_FN static inline __attribute__((always_inline, target("avx2")))
#define TRIN_V __m256d
#define TRIN_SET1 _mm256_set1_pd
#define TRIN_ZERO _mm256_setzero_pd
#define TRIN_SUB _mm256_sub_pd
#define TRIN_MUL _mm256_mul_pd
#define TRIN_ADD _mm256_add_pd
#define TRIN_DIV _mm256_div_pd
#define TRIN_ANDNOT _mm256_andnot_pd
#define TRIN_AND _mm256_and_pd
#define TRIN_OR _mm256_or_pd
#define TRIN_MAX _mm256_max_pd
#define TRIN_MASK _mm256_movemask_pd
#define TRIN_STORE _mm256_storeu_pd
#define TRIN_CMPLT(a, b) _mm256_cmp_pd((a), (b), _CMP_LT_OQ)
#define TRIN_CMPGT(a, b) _mm256_cmp_pd((a), (b), _CMP_GT_OQ)
#define TRIN_CMPNEQ(a, b) _mm256_cmp_pd((a), (b), _CMP_NEQ_UQ)
#define TRIN_CMPEQ(a, b) _mm256_cmp_pd((a), (b), _CMP_EQ_OQ)
#define TRIN_CMPGE(a, b) _mm256_cmp_pd((a), (b), _CMP_GE_OQ)
#define TRIN_CMPLE(a, b) _mm256_cmp_pd((a), (b), _CMP_LE_OQ)
#define TRIN_XOR _mm256_xor_pd
#define TRIN_SQRT _mm256_sqrt_pd
#define SPHN(name) geom_sph4_##name
#include "scene/geom_trin.h" /* which undefines the TRIN macros */

#else
#define GEOM_HAVE_TRI4 0
#endif
#endif
