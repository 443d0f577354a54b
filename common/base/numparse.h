/*
 * numparse.h - fast, exact decimal number parsing for the scene readers.
 *
 * rf_strtod() has strtod()'s contract and gives bit for bit the same double
 * and the same end pointer as strtod() in the C locale, for every input. It
 * handles the common case itself (Clinger's fast path: optional sign,
 * decimal digits with an optional '.', optional exponent; at most 19
 * significant digits forming a mantissa < 2^53 and a decimal exponent in
 * [-22, 22], so that one correctly rounded IEEE multiplication or division
 * by an exact power of ten gives the correctly rounded result) and calls
 * strtod() on the same text for everything else (more digits, larger
 * exponents, hex floats, inf/nan, leading white space, no digits at all).
 *
 * Locale: the fast path always takes '.' as the decimal point, strtod() the
 * current locale's. The two agree in the C locale, which is the one every
 * rayfarm program runs in (none calls setlocale()). errno is only ever set
 * by the strtod() fallback (the fast path's results are finite and normal,
 * for which strtod() sets nothing).
 */
#ifndef RF_NUMPARSE_H
#define RF_NUMPARSE_H

double rf_strtod(const char *s, char **end);

#endif
