/*
 * fuzz_bundle.c - libFuzzer target: a scene bundle as a worker receives it
 * (bundle_unpack), then its main scene loaded from the bundle, committed
 * and rendered. A bundle that unpacks must also unpack against its own
 * hash, name its main file, and pack back to the very same bytes.
 */
#include "fuzz.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "farm/bundle.h"
#include "load/scene_load.h"

int fuzz_bundle_input(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    assets_t a;
    err[0] = 0;
    if (bundle_unpack(data, len, NULL, &a, err, errlen) < 0) {
        assets_release(&a);
        return fuzz_refused(NULL, err, errlen);
    }
    int rc = FUZZ_ACCEPTED;
    uint8_t hash[BUNDLE_HASH_LEN], hash2[BUNDLE_HASH_LEN];
    bundle_hash(data, len, hash);
    assets_t b;
    char e2[512], name[BUNDLE_MAX_NAME + 1];
    if (bundle_unpack(data, len, hash, &b, e2, sizeof e2) < 0) {
        snprintf(err, errlen, "bundle refused with its own hash: %s", e2);
        rc = FUZZ_BROKEN;
    }
    assets_release(&b);
    uint8_t *packed = NULL;
    size_t plen = 0;
    if (rc == FUZZ_ACCEPTED && bundle_main_name(data, len, name, sizeof name) < 0) {
        snprintf(err, errlen, "valid bundle without a main name");
        rc = FUZZ_BROKEN;
    } else if (rc == FUZZ_ACCEPTED &&
               (a.nitems == 0 || strcmp(a.items[0].name, name) != 0)) {
        snprintf(err, errlen, "item 0 is not the main name");
        rc = FUZZ_BROKEN;
    } else if (rc == FUZZ_ACCEPTED &&
               bundle_pack(&a, &packed, &plen, hash2, e2, sizeof e2) < 0) {
        snprintf(err, errlen, "valid bundle does not pack again: %s", e2);
        rc = FUZZ_BROKEN;
    } else if (rc == FUZZ_ACCEPTED &&
               (plen != len || memcmp(packed, data, len) != 0 ||
                memcmp(hash, hash2, BUNDLE_HASH_LEN) != 0)) {
        snprintf(err, errlen, "bundle packs to other bytes (%zu, was %zu)", plen, len);
        rc = FUZZ_BROKEN;
    }
    free(packed);
    if (rc == FUZZ_ACCEPTED) {
        load_limits_t lim;
        fuzz_limits(&lim);
        err[0] = 0;
        scene_t *s = scene_load(name, &a, &lim, err, errlen);
        if (!s)
            rc = fuzz_refused(name, err, errlen);
        else
            rc = fuzz_commit_render(s, name, fuzz_pick(data, len), err, errlen);
    }
    assets_release(&a);
    return rc;
}

#ifndef FUZZ_NO_MAIN
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[1024];
    if (fuzz_bundle_input(data, size, err, sizeof err) == FUZZ_BROKEN) {
        fprintf(stderr, "fuzz_bundle: BROKEN: %s\n", err);
        abort();
    }
    return 0;
}
#endif
