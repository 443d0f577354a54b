/* fuzz_obj.c - libFuzzer target: an OBJ mesh (mesh_add_obj) added to an
 * empty scene in front of its default camera, with a non-trivial
 * transform, then committed and rendered. */
#include "fuzz.h"

#include <stdio.h>
#include <stdlib.h>

#include "base/xform.h"
#include "scene/mesh.h"

#define FUZZ_OBJ_MAX_TRIS 5000

int fuzz_obj_input(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    scene_t *s = scene_new();
    if (!s) {
        snprintf(err, errlen, "fuzz_obj: out of memory");
        return FUZZ_BROKEN;
    }
    char merr[512];
    material_t m = material_default();
    int mat = scene_add_material(s, &m, merr, sizeof merr);
    if (mat < 0) {
        scene_destroy(&s);
        snprintf(err, errlen, "fuzz_obj: %s", merr);
        return FUZZ_BROKEN;
    }
    unsigned pick = fuzz_pick(data, len);
    xform_t xf = xform_identity();
    if (pick & 0x100) {
        /* a mirroring transform: the reader flips the winding */
        xform_t sc = xform_scale(v3(-1, 1, 1));
        xf = xform_mul(&sc, &xf);
    }
    err[0] = 0;
    if (mesh_add_obj(s, FUZZ_OBJ_NAME, (const char *)data, len, &xf, (uint32_t)mat,
                     (pick >> 9) % 4 * 3, err, errlen)) {
        scene_destroy(&s);
        return fuzz_refused(FUZZ_OBJ_NAME ":", err, errlen);
    }
    if (s->ntris > FUZZ_OBJ_MAX_TRIS) {
        scene_destroy(&s);
        return FUZZ_ACCEPTED; /* valid, only too large to render quickly */
    }
    return fuzz_commit_render(s, FUZZ_OBJ_NAME, pick, err, errlen);
}

#ifndef FUZZ_NO_MAIN
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[1024];
    if (fuzz_obj_input(data, size, err, sizeof err) == FUZZ_BROKEN) {
        fprintf(stderr, "fuzz_obj: BROKEN: %s\n", err);
        abort();
    }
    return 0;
}
#endif
