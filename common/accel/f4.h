/*
 * f4.h - four float lanes for the BVH (bvh.c): SSE2 on x86-64, plain C
 * elsewhere.
 *
 * The BVH's float box tests and its build's box growing are written once
 * on f4_t. On a target with SSE2 (every x86-64) f4_t is an __m128 and each
 * function one SSE instruction (or a short fixed sequence); with
 * RF_SIMD_NONE defined (make SIMD=none) or on any other architecture f4_t
 * is a struct of four floats and each function the same IEEE operation
 * lane by lane. Both give the same bits, so the BVH makes the same
 * decisions either way (the same images, and the same counters):
 *
 * - add, sub, mul and the double -> float conversions round to nearest in
 *   single precision, as SSE does with its default MXCSR (this code never
 *   changes the rounding mode or sets flush-to-zero);
 * - f4_min(a, b) is "a < b ? a : b" and f4_max(a, b) "a > b ? a : b",
 *   exactly what minps / maxps compute: when either lane is a NaN, or both
 *   are zeros of either sign, the result is the second operand b. The
 *   callers rely on that (a NaN plane distance keeps the interval);
 * - comparisons are IEEE (false for a NaN), and f4_signs() takes the sign
 *   bits, so -0 and -inf count as negative, like movmskps.
 *
 * The plain C lanes need float and double expressions evaluated in their
 * own type (FLT_EVAL_METHOD 0, as on x86-64 with SSE, ARM64, RISC-V,
 * POWER): with x87 excess precision (i386 without -mfpmath=sse) the sums
 * would round twice and differ, so such a build stops with an error. The
 * Makefile's -ffp-contract=off keeps a multiply and an add from being
 * fused into one rounding.
 */
#ifndef RF_F4_H
#define RF_F4_H

#include <float.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#if !defined(RF_SIMD_NONE) && defined(__SSE2__)
#define RF_F4_SSE2 1
#endif

#ifdef RF_F4_SSE2
#include <emmintrin.h> /* SSE2: the x86-64 baseline */

typedef __m128 f4_t;

static inline f4_t f4_load(const float *p) { return _mm_loadu_ps(p); }
/* p 16-byte aligned */
static inline f4_t f4_load_aligned(const float *p) { return _mm_load_ps(p); }
static inline void f4_store(float *p, f4_t a) { _mm_storeu_ps(p, a); }
static inline f4_t f4_set1(float x) { return _mm_set1_ps(x); }
static inline f4_t f4_add(f4_t a, f4_t b) { return _mm_add_ps(a, b); }
static inline f4_t f4_sub(f4_t a, f4_t b) { return _mm_sub_ps(a, b); }
static inline f4_t f4_mul(f4_t a, f4_t b) { return _mm_mul_ps(a, b); }
static inline f4_t f4_min(f4_t a, f4_t b) { return _mm_min_ps(a, b); }
static inline f4_t f4_max(f4_t a, f4_t b) { return _mm_max_ps(a, b); }
/* |a|: the sign bit cleared */
static inline f4_t f4_abs(f4_t a)
{
    return _mm_and_ps(a, _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff)));
}
/* lane k of a in all four lanes (k a constant 0..3) */
#define f4_splat(a, k) _mm_shuffle_ps((a), (a), _MM_SHUFFLE((k), (k), (k), (k)))
/* bit k set when a[k] <= b[k] */
static inline int f4_le_mask(f4_t a, f4_t b) { return _mm_movemask_ps(_mm_cmple_ps(a, b)); }
/* bit k: the sign bit of a[k] */
static inline int f4_signs(f4_t a) { return _mm_movemask_ps(a); }
/* per lane: neg[k] if the sign bit of s[k] is set, else pos[k] */
static inline f4_t f4_by_sign(f4_t s, f4_t neg, f4_t pos)
{
    __m128 m = _mm_castsi128_ps(_mm_srai_epi32(_mm_castps_si128(s), 31));
    return _mm_or_ps(_mm_and_ps(m, neg), _mm_andnot_ps(m, pos));
}
/* (float)x, (float)y, (float)z, 0 */
static inline f4_t f4_from3d(double x, double y, double z)
{
    return _mm_movelh_ps(_mm_cvtpd_ps(_mm_set_pd(y, x)), _mm_cvtpd_ps(_mm_set_pd(0, z)));
}
/* (float)(1 / x), (float)(1 / y), (float)(1 / z), 1: the quotient in
 * double, then rounded (+-inf for +-0) */
static inline f4_t f4_inv3d(double x, double y, double z)
{
    __m128d xy = _mm_div_pd(_mm_set1_pd(1.0), _mm_set_pd(y, x));
    __m128d z1 = _mm_div_pd(_mm_set1_pd(1.0), _mm_set_pd(1.0, z));
    return _mm_movelh_ps(_mm_cvtpd_ps(xy), _mm_cvtpd_ps(z1));
}
/* The fast-path condition of the BVH's float test for origin o and
 * direction d, two lanes at a time: every |o| <= 2^64 and every d either
 * 0 or |d| >= 2^-64 (a NaN fails every comparison). */
static inline bool f4_ray_in_range(double ox, double oy, double oz, double dx, double dy,
                                   double dz)
{
    const __m128d dabs = _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffffLL));
    __m128d o1 = _mm_and_pd(_mm_set_pd(oy, ox), dabs);
    __m128d o2 = _mm_and_pd(_mm_set_pd(0, oz), dabs);
    __m128d d1 = _mm_and_pd(_mm_set_pd(dy, dx), dabs);
    __m128d d2 = _mm_and_pd(_mm_set_pd(1, dz), dabs);
    const __m128d big = _mm_set1_pd(0x1p64), tiny = _mm_set1_pd(0x1p-64);
    const __m128d zero = _mm_setzero_pd();
    __m128d ok = _mm_and_pd(_mm_cmple_pd(o1, big), _mm_cmple_pd(o2, big));
    ok = _mm_and_pd(ok, _mm_or_pd(_mm_cmpeq_pd(d1, zero), _mm_cmpge_pd(d1, tiny)));
    ok = _mm_and_pd(ok, _mm_or_pd(_mm_cmpeq_pd(d2, zero), _mm_cmpge_pd(d2, tiny)));
    return _mm_movemask_pd(ok) == 3;
}

#else /* portable: four floats, the same operations lane by lane */

#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0
#error "f4.h: float arithmetic with excess precision (FLT_EVAL_METHOD != 0) would not give the SSE path's bits; on i386 build with -msse2 -mfpmath=sse"
#endif

typedef struct f4 {
    float v[4];
} f4_t;

/* r[k] = expr for each lane k, with x = a[k] and y = b[k] */
#define F4_MAP(r, a, b, expr)                                                                \
    do {                                                                                     \
        for (int k_ = 0; k_ < 4; k_++) {                                                     \
            float x = (a).v[k_], y = (b).v[k_];                                              \
            (r).v[k_] = (expr);                                                              \
        }                                                                                    \
    } while (0)

static inline f4_t f4_load(const float *p) { return (f4_t){{p[0], p[1], p[2], p[3]}}; }
static inline f4_t f4_load_aligned(const float *p) { return f4_load(p); }
static inline void f4_store(float *p, f4_t a)
{
    for (int k = 0; k < 4; k++)
        p[k] = a.v[k];
}
static inline f4_t f4_set1(float x) { return (f4_t){{x, x, x, x}}; }
static inline f4_t f4_add(f4_t a, f4_t b)
{
    f4_t r;
    F4_MAP(r, a, b, x + y);
    return r;
}
static inline f4_t f4_sub(f4_t a, f4_t b)
{
    f4_t r;
    F4_MAP(r, a, b, x - y);
    return r;
}
static inline f4_t f4_mul(f4_t a, f4_t b)
{
    f4_t r;
    F4_MAP(r, a, b, x * y);
    return r;
}
static inline f4_t f4_min(f4_t a, f4_t b)
{
    f4_t r;
    F4_MAP(r, a, b, x < y ? x : y);
    return r;
}
static inline f4_t f4_max(f4_t a, f4_t b)
{
    f4_t r;
    F4_MAP(r, a, b, x > y ? x : y);
    return r;
}
static inline f4_t f4_abs(f4_t a)
{
    for (int k = 0; k < 4; k++)
        a.v[k] = fabsf(a.v[k]);
    return a;
}
#define f4_splat(a, k) f4_set1((a).v[(k)])
static inline int f4_le_mask(f4_t a, f4_t b)
{
    int m = 0;
    for (int k = 0; k < 4; k++)
        m |= (a.v[k] <= b.v[k]) << k;
    return m;
}
/* the sign bit of x, from its bits (signbit() of a vector lane makes
 * GCC 12 -O3 fail with an internal error) */
static inline unsigned f4_sign_bit(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u >> 31;
}
static inline int f4_signs(f4_t a)
{
    int m = 0;
    for (int k = 0; k < 4; k++)
        m |= (int)f4_sign_bit(a.v[k]) << k;
    return m;
}
static inline f4_t f4_by_sign(f4_t s, f4_t neg, f4_t pos)
{
    f4_t r;
    for (int k = 0; k < 4; k++)
        r.v[k] = f4_sign_bit(s.v[k]) ? neg.v[k] : pos.v[k];
    return r;
}
static inline f4_t f4_from3d(double x, double y, double z)
{
    return (f4_t){{(float)x, (float)y, (float)z, 0.0f}};
}
static inline f4_t f4_inv3d(double x, double y, double z)
{
    return (f4_t){{(float)(1.0 / x), (float)(1.0 / y), (float)(1.0 / z), 1.0f}};
}
static inline bool f4_ray_in_range(double ox, double oy, double oz, double dx, double dy,
                                   double dz)
{
    return fabs(ox) <= 0x1p64 && fabs(oy) <= 0x1p64 && fabs(oz) <= 0x1p64 &&
           (dx == 0 || fabs(dx) >= 0x1p-64) && (dy == 0 || fabs(dy) >= 0x1p-64) &&
           (dz == 0 || fabs(dz) >= 0x1p-64);
}

#undef F4_MAP
#endif

#endif
