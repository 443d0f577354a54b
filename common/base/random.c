/*
 * random.c - random hex text from /dev/urandom (random.h).
 */
#include "base/random.h"

#include <stdint.h>
#include <stdio.h>

int random_hex(char *out, size_t ndigits)
{
    uint8_t b[64];
    size_t n = ndigits / 2;
    out[0] = 0;
    if (n > sizeof b)
        return -1;
    FILE *f = fopen("/dev/urandom", "rb");
    if (!f)
        return -1;
    size_t got = fread(b, 1, n, f);
    fclose(f);
    if (got != n)
        return -1;
    for (size_t i = 0; i < n; i++)
        snprintf(out + 2 * i, 3, "%02x", b[i]);
    return 0;
}
