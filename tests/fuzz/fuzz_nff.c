/* fuzz_nff.c - libFuzzer target: an NFF scene (scene_load_nff), then
 * committed and rendered. */
#include "fuzz.h"

#include <stdio.h>
#include <stdlib.h>

#include "load/scene_load.h"

int fuzz_nff_input(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    load_limits_t lim;
    fuzz_limits(&lim);
    err[0] = 0;
    scene_t *s = scene_load_nff(FUZZ_NFF_NAME, (const char *)data, len, &lim, err, errlen);
    if (!s)
        return fuzz_refused(FUZZ_NFF_NAME ":", err, errlen);
    return fuzz_commit_render(s, FUZZ_NFF_NAME, fuzz_pick(data, len), err, errlen);
}

#ifndef FUZZ_NO_MAIN
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[1024];
    if (fuzz_nff_input(data, size, err, sizeof err) == FUZZ_BROKEN) {
        fprintf(stderr, "fuzz_nff: BROKEN: %s\n", err);
        abort();
    }
    return 0;
}
#endif
