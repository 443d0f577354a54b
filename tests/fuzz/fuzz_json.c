/*
 * fuzz_json.c - libFuzzer target: a JSON scene (scene_load_json), read
 * through a bundle reader with a few assets, then committed and rendered.
 */
#include "fuzz.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "load/assets.h"
#include "load/scene_load.h"
#include "render/image.h"

static const char fuzz_cube_obj[] =
    "v -1 -1 -1\nv -1 -1 1\nv -1 1 -1\nv -1 1 1\nv 1 -1 -1\nv 1 -1 1\nv 1 1 -1\nv 1 1 1\n"
    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn -1 0 0\nvn 1 0 0\nvn 0 -1 0\nvn 0 1 0\n"
    "vn 0 0 -1\nvn 0 0 1\n"
    "f 1/1/1 2/2/1 4/3/1 3/4/1\nf 5/1/2 7/2/2 8/3/2 6/4/2\nf 1/1/3 5/2/3 6/3/3 2/4/3\n"
    "f 3/1/4 4/2/4 8/3/4 7/4/4\nf 1/1/5 3/2/5 7/3/5 5/4/5\nf 2/1/6 6/2/6 8/3/6 4/4/6\n";

/* The assets every JSON input may name: built once, read-only after. */
static int fuzz_json_assets(assets_t *a)
{
    assets_init_bundle(a);
    image_t *img = image_new(2, 2);
    if (!img)
        return -1;
    for (int i = 0; i < 12; i++)
        img->rgb[i] = (float)(i % 5) / 4.0f;
    uint8_t *png = NULL;
    size_t png_len = 0;
    char err[256];
    int rc = image_encode_png(img, 8, &png, &png_len, err, sizeof err);
    image_destroy(&img);
    if (rc)
        return -1;
    static const char bad[] = "not a PNG file";
    rc = assets_add(a, "m.obj", (const uint8_t *)fuzz_cube_obj, sizeof fuzz_cube_obj - 1) ||
         assets_add(a, "t.png", png, png_len) ||
         assets_add(a, "bad.png", (const uint8_t *)bad, sizeof bad - 1);
    free(png);
    return rc ? -1 : 0;
}

int fuzz_json_input(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    assets_t a;
    if (fuzz_json_assets(&a)) {
        assets_release(&a);
        snprintf(err, errlen, "fuzz_json: cannot build the assets");
        return FUZZ_BROKEN;
    }
    load_limits_t lim;
    fuzz_limits(&lim);
    err[0] = 0;
    scene_t *s = scene_load_json(FUZZ_JSON_NAME, (const char *)data, len, &a, &lim, err, errlen);
    assets_release(&a);
    if (!s)
        return fuzz_refused(FUZZ_JSON_NAME ":", err, errlen);
    return fuzz_commit_render(s, FUZZ_JSON_NAME, fuzz_pick(data, len), err, errlen);
}

#ifndef FUZZ_NO_MAIN
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[1024];
    if (fuzz_json_input(data, size, err, sizeof err) == FUZZ_BROKEN) {
        fprintf(stderr, "fuzz_json: BROKEN: %s\n", err);
        abort();
    }
    return 0;
}
#endif
