/* fuzz_png.c - libFuzzer target: a PNG texture (texture_new_png, the only
 * PNG reader), sampled with both filters where lookups wrap. */
#include "fuzz.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "scene/texture.h"

#define FUZZ_PNG_MAX_TEXELS ((size_t)1 << 16)

int fuzz_png_input(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    err[0] = 0;
    texture_t *t = texture_new_png(FUZZ_PNG_NAME, data, len, FUZZ_PNG_MAX_TEXELS, TEX_CS_AUTO, err,
                                   errlen);
    if (!t)
        return fuzz_refused(FUZZ_PNG_NAME ":", err, errlen);
    int rc = FUZZ_ACCEPTED;
    if (t->w < 1 || t->h < 1 || (size_t)t->w * (size_t)t->h > FUZZ_PNG_MAX_TEXELS) {
        snprintf(err, errlen, "%s: accepted with size %dx%d", FUZZ_PNG_NAME, t->w, t->h);
        rc = FUZZ_BROKEN;
    }
    static const double uv[][2] = {{0, 0}, {0.5, 0.5}, {0.999999, 0.25}, {-0.3, 7.2},
                                   {1e9, -1e9}, {1, 1}};
    for (size_t i = 0; rc == FUZZ_ACCEPTED && i < sizeof uv / sizeof uv[0]; i++) {
        for (int f = TEX_BILINEAR; f <= TEX_NEAREST; f++) {
            vec3 c = texture_eval(t, uv[i][0], uv[i][1], f);
            if (!(c.x >= 0 && c.x <= 1 && c.y >= 0 && c.y <= 1 && c.z >= 0 && c.z <= 1)) {
                snprintf(err, errlen, "%s: texture_eval(%g, %g) = (%g, %g, %g) outside [0, 1]",
                         FUZZ_PNG_NAME, uv[i][0], uv[i][1], c.x, c.y, c.z);
                rc = FUZZ_BROKEN;
                break;
            }
        }
    }
    texture_destroy(&t);
    return rc;
}

#ifndef FUZZ_NO_MAIN
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[1024];
    if (fuzz_png_input(data, size, err, sizeof err) == FUZZ_BROKEN) {
        fprintf(stderr, "fuzz_png: BROKEN: %s\n", err);
        abort();
    }
    return 0;
}
#endif
