/*
 * colour.c - deterministic transfer functions. See colour.h.
 */
#include "base/colour.h"

#include <float.h>
#include <math.h>
#include <string.h>

/* Every operation below must round to double, never to a wider format:
 * x87 arithmetic (FLT_EVAL_METHOD 2) would give other bits than SSE2 or
 * any other IEEE-754 double unit. */
#if !defined(FLT_EVAL_METHOD) || FLT_EVAL_METHOD != 0
#error "colour.c needs FLT_EVAL_METHOD == 0 (double arithmetic rounded to double)"
#endif

/* ---- the power function ------------------------------------------------- */

#define SQRT_HALF 0.70710678118654752440
#define LN2 0.69314718055994530942
#define LOG2E 1.44269504088896340736

/* ln(m) for m in [sqrt(1/2), sqrt(2)): 2 atanh(z) with z = (m - 1) / (m + 1),
 * |z| <= 0.1716, as z times a polynomial in z^2 with the series'
 * coefficients 1 / (2k + 1) up to k = 12 (the first omitted term is below
 * 0.0295^13 / 27 < 1e-21 relative). */
static double ln_mantissa(double m)
{
    static const double c[13] = {
        1.0,        1.0 / 3,  1.0 / 5,  1.0 / 7,  1.0 / 9,  1.0 / 11, 1.0 / 13,
        1.0 / 15,   1.0 / 17, 1.0 / 19, 1.0 / 21, 1.0 / 23, 1.0 / 25,
    };
    double z = (m - 1) / (m + 1);
    double z2 = z * z;
    double s = c[12];
    for (int k = 11; k >= 0; k--)
        s = s * z2 + c[k];
    return 2 * z * s;
}

/* 2^t for |t| <= 2000: 2^k * e^(f ln 2) with k the nearest integer to t,
 * |f| <= 1/2, and e^r (|r| <= 0.347) by its Taylor series to r^16 / 16!
 * (the first omitted term is below 0.347^17 / 17! < 1e-22). ldexp is
 * exact (or, below the normal range, rounded as IEEE-754 specifies). */
static double exp2_det(double t)
{
    static const double inv_fact[17] = {
        1.0,
        1.0,
        1.0 / 2,
        1.0 / 6,
        1.0 / 24,
        1.0 / 120,
        1.0 / 720,
        1.0 / 5040,
        1.0 / 40320,
        1.0 / 362880,
        1.0 / 3628800,
        1.0 / 39916800,
        1.0 / 479001600,
        1.0 / 6227020800.0,
        1.0 / 87178291200.0,
        1.0 / 1307674368000.0,
        1.0 / 20922789888000.0,
    };
    double k = floor(t + 0.5);
    double r = (t - k) * LN2;
    double p = inv_fact[16];
    for (int n = 15; n >= 0; n--)
        p = p * r + inv_fact[n];
    return ldexp(p, (int)k);
}

double colour_pow(double x, double y)
{
    if (!(x > 0))
        return 0;
    if (y == 0 || x == 1)
        return 1;
    if (isinf(x))
        return y > 0 ? x : 0;
    int e;
    double m = frexp(x, &e); /* x = m 2^e, m in [1/2, 1) */
    if (m < SQRT_HALF) {
        m *= 2;
        e -= 1;
    }
    double t = y * ((double)e + ln_mantissa(m) * LOG2E);
    if (!(t < 2000))
        return t > 0 ? INFINITY : 0; /* also NaN y -> 0 */
    if (t < -2000)
        return 0;
    return exp2_det(t);
}

/* ---- sRGB --------------------------------------------------------------- */

double colour_srgb_to_linear(double v)
{
    if (!(v > 0))
        return 0;
    if (v >= 1)
        return 1;
    if (v <= COLOUR_SRGB_CODE_END)
        return v / 12.92;
    return colour_pow((v + 0.055) / 1.055, 2.4);
}

double colour_srgb_from_linear(double linear)
{
    if (!(linear > 0))
        return 0;
    if (linear >= 1)
        return 1;
    if (linear <= COLOUR_SRGB_LINEAR_END)
        return 12.92 * linear;
    return 1.055 * colour_pow(linear, 1.0 / 2.4) - 0.055;
}

unsigned colour_srgb_encode8(float linear)
{
    if (!(linear > 0))
        return 0;
    /* the number of midpoints <= linear: entries below lo are <= it,
     * entries from hi on are above it */
    unsigned lo = 0, hi = 255;
    while (lo < hi) {
        unsigned mid = (lo + hi) / 2;
        if (linear >= colour_srgb_mid8[mid])
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo;
}

/* The bucket of float bits fb (of a float in [2^-14, 1)): its top 16 bits
 * counted from those of 2^-14. */
#define SRGB8_LUT_BASE ((uint32_t)(127 - COLOUR_SRGB8_LUT_OCTAVES) << 7)

void colour_srgb8_lut_init(colour_srgb8_lut_t *l)
{
    for (uint32_t b = 0; b < COLOUR_SRGB8_LUT_N; b++) {
        uint32_t fb = (b + SRGB8_LUT_BASE) << 16;
        float f;
        memcpy(&f, &fb, sizeof f);
        l->first[b] = (uint8_t)colour_srgb_encode8(f);
    }
}

unsigned colour_srgb8_lut_encode(const colour_srgb8_lut_t *l, float linear)
{
    if (!(linear > 0))
        return 0;
    if (linear >= 1)
        return 255;
    uint32_t fb;
    memcpy(&fb, &linear, sizeof fb);
    uint32_t top = fb >> 16;
    if (top < SRGB8_LUT_BASE)
        return 0; /* below 2^-14: under the first midpoint */
    unsigned k = l->first[top - SRGB8_LUT_BASE];
    while (k < 255 && linear >= colour_srgb_mid8[k])
        k++;
    return k;
}

double colour_srgb_mid16(unsigned c)
{
    return colour_srgb_to_linear(((double)c + 0.5) / 65535.0);
}

unsigned colour_srgb_encode16(float linear)
{
    if (!(linear > 0))
        return 0;
    if (linear >= 1)
        return 65535;
    double x = linear;
    /* guess: the 8-bit code's interval of encoded values, interpolated
     * linearly in the linear value; only the loops below decide */
    unsigned k = colour_srgb_encode8(linear);
    double x0 = k > 0 ? colour_srgb_mid8[k - 1] : 0.0;
    double x1 = k < 255 ? colour_srgb_mid8[k] : 1.0;
    double v0 = k > 0 ? ((double)k - 0.5) / 255 : 0.0;
    double v1 = k < 255 ? ((double)k + 0.5) / 255 : 1.0;
    double v = x1 > x0 ? v0 + (v1 - v0) * (x - x0) / (x1 - x0) : v0;
    double g = floor(v * 65535 + 0.5);
    unsigned c = g <= 0 ? 0 : g >= 65535 ? 65535 : (unsigned)g;
    /* the code: mid16(c - 1) <= x < mid16(c) */
    while (c < 65535 && x >= colour_srgb_mid16(c))
        c++;
    while (c > 0 && x < colour_srgb_mid16(c - 1))
        c--;
    return c;
}

/* ---- the 8-bit table ---------------------------------------------------- */

/* generated by scripts/gen_srgb.py: the linear value of 8-bit sRGB code
 * midpoint (k + 0.5) / 255, rounded up to a float, k = 0..254 */
const float colour_srgb_mid8[255] = {
    0x1.3e4568p-13f, 0x1.dd681cp-12f, 0x1.8dd6c2p-11f, 0x1.167cbcp-10f,
    0x1.660e16p-10f, 0x1.b59f7p-10f, 0x1.029866p-9f, 0x1.2a6112p-9f,
    0x1.5229bep-9f, 0x1.79f26cp-9f, 0x1.a1e5a2p-9f, 0x1.cbf736p-9f,
    0x1.f86806p-9f, 0x1.13a0cp-8f, 0x1.2c4666p-8f, 0x1.46297ap-8f,
    0x1.614e62p-8f, 0x1.7db96ep-8f, 0x1.9b6edap-8f, 0x1.ba72cep-8f,
    0x1.dac95ep-8f, 0x1.fc768cp-8f, 0x1.0fbf22p-7f, 0x1.21f236p-7f,
    0x1.34d664p-7f, 0x1.486d9p-7f, 0x1.5cb98ep-7f, 0x1.71bc34p-7f,
    0x1.877748p-7f, 0x1.9dec9p-7f, 0x1.b51dc8p-7f, 0x1.cd0ca8p-7f,
    0x1.e5bae2p-7f, 0x1.ff2a1ep-7f, 0x1.0cae04p-6f, 0x1.1a291ep-6f,
    0x1.28072cp-6f, 0x1.3648f8p-6f, 0x1.44ef4cp-6f, 0x1.53fafp-6f,
    0x1.636ca6p-6f, 0x1.73453p-6f, 0x1.838552p-6f, 0x1.942dc6p-6f,
    0x1.a53f48p-6f, 0x1.b6ba96p-6f, 0x1.c8a064p-6f, 0x1.daf16ap-6f,
    0x1.edae5cp-6f, 0x1.006bf8p-5f, 0x1.0a3768p-5f, 0x1.1439d8p-5f,
    0x1.1e73ap-5f, 0x1.28e514p-5f, 0x1.338e8ap-5f, 0x1.3e7058p-5f,
    0x1.498acep-5f, 0x1.54de44p-5f, 0x1.606b08p-5f, 0x1.6c316ep-5f,
    0x1.7831c8p-5f, 0x1.846c64p-5f, 0x1.90e194p-5f, 0x1.9d91a4p-5f,
    0x1.aa7ce6p-5f, 0x1.b7a3a6p-5f, 0x1.c5063p-5f, 0x1.d2a4d4p-5f,
    0x1.e07fdcp-5f, 0x1.ee9794p-5f, 0x1.fcec48p-5f, 0x1.05bf2p-4f,
    0x1.0d26e4p-4f, 0x1.14ad96p-4f, 0x1.1c5356p-4f, 0x1.24184ep-4f,
    0x1.2bfc9ep-4f, 0x1.34006ap-4f, 0x1.3c23d8p-4f, 0x1.446708p-4f,
    0x1.4cca2p-4f, 0x1.554d4p-4f, 0x1.5df08ep-4f, 0x1.66b42ap-4f,
    0x1.6f9836p-4f, 0x1.789cd6p-4f, 0x1.81c228p-4f, 0x1.8b0852p-4f,
    0x1.946f72p-4f, 0x1.9df7acp-4f, 0x1.a7a11ep-4f, 0x1.b16beap-4f,
    0x1.bb5832p-4f, 0x1.c56614p-4f, 0x1.cf95b2p-4f, 0x1.d9e72ap-4f,
    0x1.e45aap-4f, 0x1.eef02ep-4f, 0x1.f9a7f8p-4f, 0x1.02410ep-3f,
    0x1.07bf5cp-3f, 0x1.0d4ef6p-3f, 0x1.12efecp-3f, 0x1.18a24cp-3f,
    0x1.1e6628p-3f, 0x1.243b8ap-3f, 0x1.2a2286p-3f, 0x1.301b2ap-3f,
    0x1.362584p-3f, 0x1.3c41a2p-3f, 0x1.426f96p-3f, 0x1.48af6cp-3f,
    0x1.4f0132p-3f, 0x1.5564fap-3f, 0x1.5bdadp-3f, 0x1.6262c2p-3f,
    0x1.68fcep-3f, 0x1.6fa938p-3f, 0x1.7667d8p-3f, 0x1.7d38cep-3f,
    0x1.841c2ap-3f, 0x1.8b11f6p-3f, 0x1.921a44p-3f, 0x1.99352p-3f,
    0x1.a06298p-3f, 0x1.a7a2bap-3f, 0x1.aef594p-3f, 0x1.b65b34p-3f,
    0x1.bdd3a8p-3f, 0x1.c55efcp-3f, 0x1.ccfd3ep-3f, 0x1.d4ae7cp-3f,
    0x1.dc72c4p-3f, 0x1.e44a22p-3f, 0x1.ec34a4p-3f, 0x1.f43258p-3f,
    0x1.fc434ap-3f, 0x1.0233c4p-2f, 0x1.064f8ep-2f, 0x1.0a750cp-2f,
    0x1.0ea444p-2f, 0x1.12dd3ap-2f, 0x1.171ff8p-2f, 0x1.1b6c82p-2f,
    0x1.1fc2ep-2f, 0x1.242316p-2f, 0x1.288d2cp-2f, 0x1.2d012ap-2f,
    0x1.317f12p-2f, 0x1.3606eep-2f, 0x1.3a98c4p-2f, 0x1.3f3498p-2f,
    0x1.43da7p-2f, 0x1.488a56p-2f, 0x1.4d444cp-2f, 0x1.52085cp-2f,
    0x1.56d688p-2f, 0x1.5baedap-2f, 0x1.609154p-2f, 0x1.657ep-2f,
    0x1.6a74e2p-2f, 0x1.6f76p-2f, 0x1.748162p-2f, 0x1.79970ap-2f,
    0x1.7eb702p-2f, 0x1.83e14ep-2f, 0x1.8915f2p-2f, 0x1.8e54f8p-2f,
    0x1.939e64p-2f, 0x1.98f23cp-2f, 0x1.9e5084p-2f, 0x1.a3b944p-2f,
    0x1.a92c82p-2f, 0x1.aeaa42p-2f, 0x1.b4328cp-2f, 0x1.b9c564p-2f,
    0x1.bf62dp-2f, 0x1.c50ad4p-2f, 0x1.cabd7ap-2f, 0x1.d07ac6p-2f,
    0x1.d642bap-2f, 0x1.dc1562p-2f, 0x1.e1f2bep-2f, 0x1.e7dad6p-2f,
    0x1.edcdbp-2f, 0x1.f3cb5p-2f, 0x1.f9d3bcp-2f, 0x1.ffe6fcp-2f,
    0x1.03028ap-1f, 0x1.061704p-1f, 0x1.0930eep-1f, 0x1.0c504ep-1f,
    0x1.0f7524p-1f, 0x1.129f72p-1f, 0x1.15cf3ep-1f, 0x1.190488p-1f,
    0x1.1c3f54p-1f, 0x1.1f7fa4p-1f, 0x1.22c57cp-1f, 0x1.2610dcp-1f,
    0x1.2961c8p-1f, 0x1.2cb844p-1f, 0x1.301452p-1f, 0x1.3375f4p-1f,
    0x1.36dd2cp-1f, 0x1.3a49fep-1f, 0x1.3dbc6cp-1f, 0x1.413478p-1f,
    0x1.44b226p-1f, 0x1.483578p-1f, 0x1.4bbe7p-1f, 0x1.4f4d12p-1f,
    0x1.52e15ep-1f, 0x1.567b5ap-1f, 0x1.5a1b06p-1f, 0x1.5dc064p-1f,
    0x1.616b7ap-1f, 0x1.651c48p-1f, 0x1.68d2dp-1f, 0x1.6c8f16p-1f,
    0x1.70511ep-1f, 0x1.7418e6p-1f, 0x1.77e674p-1f, 0x1.7bb9cap-1f,
    0x1.7f92eap-1f, 0x1.8371d6p-1f, 0x1.87569p-1f, 0x1.8b411ep-1f,
    0x1.8f317ep-1f, 0x1.9327b6p-1f, 0x1.9723c6p-1f, 0x1.9b25bp-1f,
    0x1.9f2d7ap-1f, 0x1.a33b24p-1f, 0x1.a74ebp-1f, 0x1.ab6822p-1f,
    0x1.af877cp-1f, 0x1.b3acbep-1f, 0x1.b7d7eep-1f, 0x1.bc090cp-1f,
    0x1.c0401cp-1f, 0x1.c47d2p-1f, 0x1.c8c018p-1f, 0x1.cd090ap-1f,
    0x1.d157f6p-1f, 0x1.d5acep-1f, 0x1.da07cap-1f, 0x1.de68b4p-1f,
    0x1.e2cfa4p-1f, 0x1.e73c9ap-1f, 0x1.ebaf98p-1f, 0x1.f028a2p-1f,
    0x1.f4a7bap-1f, 0x1.f92ce2p-1f, 0x1.fdb81cp-1f,
};
