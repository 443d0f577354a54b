/*
 * numparse.c - rf_strtod(): Clinger's exact fast path, strtod() fallback.
 * See numparse.h for the contract.
 *
 * Why it is exact: a mantissa w < 2^53 and 10^k for 0 <= k <= 22 are both
 * exactly representable doubles (5^22 < 2^53), so w * 10^k and w / 10^k are
 * single IEEE operations on exact operands, each correctly rounded to
 * nearest-even, which is what strtod() returns for the decimal w * 10^(+-k).
 * This needs plain double arithmetic: no fused multiply-add contraction
 * (the project builds with -ffp-contract=off), no fast-math, no x87 excess
 * precision (x86-64 uses SSE2). The sign is applied last by negation, so
 * "-0" gives -0.0 like strtod().
 */
#include "base/numparse.h"

#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>

static const double pow10_exact[23] = {
    1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
};

static bool is_digit(char c) { return c >= '0' && c <= '9'; }

static double fallback(const char *s, char **end) { return strtod(s, end); }

/* Appends decimal digit c to w (leading zeros are not significant);
 * false beyond 19 significant digits. */
static bool add_digit(uint64_t *w, int *nsig, char c)
{
    if (*w == 0 && c == '0')
        return true;
    if (*nsig == 19)
        return false;
    *w = *w * 10 + (uint64_t)(c - '0');
    (*nsig)++;
    return true;
}

double rf_strtod(const char *s, char **end)
{
    const char *p = s;
    bool neg = false;
    if (*p == '+' || *p == '-')
        neg = *p++ == '-';
    /* hex floats ("0x1p3") are strtod's */
    if (p[0] == '0' && (p[1] == 'x' || p[1] == 'X'))
        return fallback(s, end);

    uint64_t w = 0;      /* the significant digits, at most 19 */
    int nsig = 0;        /* significant digits in w (leading zeros not counted) */
    int64_t scale = 0;   /* decimal exponent of w's last digit, before the exponent part */
    bool any = false;    /* a mantissa digit was seen */
    while (is_digit(*p)) {
        any = true;
        if (!add_digit(&w, &nsig, *p++))
            return fallback(s, end);
    }
    if (*p == '.') {
        p++;
        while (is_digit(*p)) {
            any = true;
            if (!add_digit(&w, &nsig, *p++))
                return fallback(s, end);
            scale--;
        }
    }
    if (!any) /* ".", "-", "inf", "nan", " 7", "": strtod decides */
        return fallback(s, end);

    /* exponent: only when 'e' is followed by digits (optionally signed);
     * otherwise the number ends before the 'e', as in strtod ("1e", "1e+") */
    if (*p == 'e' || *p == 'E') {
        const char *q = p + 1;
        bool eneg = false;
        if (*q == '+' || *q == '-')
            eneg = *q++ == '-';
        if (is_digit(*q)) {
            int64_t x = 0;
            while (is_digit(*q)) {
                if (x < 100000) /* saturates: anything that large is strtod's */
                    x = x * 10 + (*q - '0');
                q++;
            }
            scale += eneg ? -x : x;
            p = q;
        }
    }

    double v;
    if (w == 0)
        v = 0.0;
    else if (w < (UINT64_C(1) << 53) && scale >= -22 && scale <= 22)
        v = scale >= 0 ? (double)w * pow10_exact[scale] : (double)w / pow10_exact[-scale];
    else
        return fallback(s, end);
    if (end)
        *end = (char *)(uintptr_t)p;
    return neg ? -v : v;
}
