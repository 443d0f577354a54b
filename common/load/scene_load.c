/* scene_load.c - loads a scene by file extension. See scene_load.h. */
#include "load/scene_load.h"

#include <stdio.h>
#include <string.h>
#include <strings.h>

static int has_ext(const char *name, const char *ext)
{
    size_t n = strlen(name), e = strlen(ext);
    return n > e && strcasecmp(name + n - e, ext) == 0;
}

scene_t *scene_load(const char *name, assets_t *assets, const load_limits_t *lim, char *err,
                    size_t errlen)
{
    int json = has_ext(name, ".json"), nff = has_ext(name, ".nff");
    if (!json && !nff) {
        snprintf(err, errlen, "%s: unknown scene format (expected .json or .nff)", name);
        return NULL;
    }
    const uint8_t *data;
    size_t len;
    if (assets_read(assets, name, &data, &len, err, errlen))
        return NULL;
    if (json)
        return scene_load_json(name, (const char *)data, len, assets, lim, err, errlen);
    return scene_load_nff(name, (const char *)data, len, lim, err, errlen);
}
