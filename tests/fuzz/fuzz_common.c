/* fuzz_common.c - helpers of the fuzz entry points. See fuzz.h. */
#include "fuzz.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "load/scene_load.h"
#include "render/render.h"

#define FUZZ_MAX_PRIMS 5000
#define FUZZ_MAX_TEXELS ((size_t)1 << 16)
#define FUZZ_MAX_SIDE 4096
#define FUZZ_W 4
#define FUZZ_H 3
#define FUZZ_DEPTH 4
/* Without a BVH every ray tests every primitive: beyond this many
 * primitive-times-light tests per ray the BVH is used instead, so one
 * execution stays in the milliseconds. */
#define FUZZ_MAX_BRUTE 50000

void fuzz_limits(load_limits_t *lim)
{
    memset(lim, 0, sizeof *lim);
    lim->max_prims = FUZZ_MAX_PRIMS;
    lim->max_texels = FUZZ_MAX_TEXELS;
    lim->max_image_side = FUZZ_MAX_SIDE;
}

unsigned fuzz_pick(const uint8_t *data, size_t len)
{
    unsigned h = 2166136261u; /* FNV-1a */
    for (size_t i = 0; i < len; i++)
        h = (h ^ data[i]) * 16777619u;
    return h;
}

int fuzz_refused(const char *prefix, char *err, size_t errlen)
{
    if (!err[0]) {
        snprintf(err, errlen, "refused without a message");
        return FUZZ_BROKEN;
    }
    if (prefix && strncmp(err, prefix, strlen(prefix)) != 0) {
        char copy[512];
        snprintf(copy, sizeof copy, "%s", err);
        snprintf(err, errlen, "message does not start with \"%s\": %s", prefix, copy);
        return FUZZ_BROKEN;
    }
    if (getenv("FUZZ_CLEAN_MESSAGES")) {
        for (const char *c = err; *c; c++) {
            unsigned char ch = (unsigned char)*c;
            if (ch < 0x20 || ch == 0x7f) {
                char copy[512];
                snprintf(copy, sizeof copy, "%s", err);
                snprintf(err, errlen, "message holds control character 0x%02x: %s", ch, copy);
                return FUZZ_BROKEN;
            }
        }
    }
    return FUZZ_REFUSED;
}

int fuzz_commit_render(scene_t *s, const char *name, unsigned pick, char *err, size_t errlen)
{
    static const enum accel_kind kinds[] = {ACCEL_BVH, ACCEL_NONE, ACCEL_SPHERE, ACCEL_SPHERES};
    enum accel_kind accel = kinds[pick % 4];
    size_t prims = (size_t)s->nspheres + s->ncones + s->nplanes + s->ntris;
    if (accel != ACCEL_BVH && prims * ((size_t)s->nlights + 1) > FUZZ_MAX_BRUTE)
        accel = ACCEL_BVH;
    char cerr[512];
    cerr[0] = 0;
    if (scene_commit(s, cerr, sizeof cerr)) {
        scene_destroy(&s);
        if (!cerr[0]) {
            snprintf(err, errlen, "%s: scene_commit refused without a message", name);
            return FUZZ_BROKEN;
        }
        snprintf(err, errlen, "%s: %s", name, cerr);
        return FUZZ_REFUSED;
    }
    render_settings_t rs;
    render_settings_default(&rs);
    rs.width = FUZZ_W;
    rs.height = FUZZ_H;
    rs.max_depth = FUZZ_DEPTH;
    switch ((pick >> 2) % 4) {
    case 1: rs.aa = AA_WHITTED; rs.aa_depth = 1; break;
    case 2: rs.aa = AA_GRID; rs.aa_grid = 2; break;
    case 3: rs.debug = (pick >> 4) & 1 ? DEBUG_COST : DEBUG_NORMALS; break;
    default: break;
    }
    int rc = FUZZ_ACCEPTED;
    accel_t *a = accel_build(s, accel, cerr, sizeof cerr);
    if (!a) {
        snprintf(err, errlen, "%s: accel_build failed on a committed scene: %s", name, cerr);
        rc = FUZZ_BROKEN;
    } else if (render_settings_resolve(&rs, s, cerr, sizeof cerr)) {
        snprintf(err, errlen, "%s: render settings refused: %s", name, cerr);
        rc = FUZZ_BROKEN; /* the settings above are valid for every scene */
    } else {
        float rgb[FUZZ_W * FUZZ_H * 3];
        counters_t c;
        memset(&c, 0, sizeof c);
        if (tile_render(s, a, &rs, 0, FUZZ_H, rgb, &c)) {
            snprintf(err, errlen, "%s: tile_render failed on valid rows", name);
            rc = FUZZ_BROKEN;
        }
    }
    accel_destroy(&a);
    scene_destroy(&s);
    return rc;
}
