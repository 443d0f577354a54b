/*
 * scene_load.h - scene loaders: JSON (native, cJSON) and NFF (Haines).
 *
 * Loaders read the scene text and, through assets, the files it names.
 * Errors name the file and the place: "scene.json: objects[3].radius:
 * expected a number > 0" or "balls.nff:12: expected 4 numbers after 's'".
 * On error the loaders return NULL and free everything they allocated.
 * The scene returned is not committed.
 */
#ifndef RF_SCENE_LOAD_H
#define RF_SCENE_LOAD_H

#include <stddef.h>

#include "load/assets.h"
#include "scene/scene.h"

/* Limits applied while loading (0 = default). */
typedef struct load_limits {
    size_t max_prims;    /* primitives (triangles + spheres + ...), default 50M */
    size_t max_texels;   /* texels per texture, default 64M */
    int max_image_side;  /* camera width/height, default 32768 */
} load_limits_t;

scene_t *scene_load_json(const char *name, const char *text, size_t len, assets_t *assets,
                         const load_limits_t *lim, char *err, size_t errlen);

scene_t *scene_load_nff(const char *name, const char *text, size_t len,
                        const load_limits_t *lim, char *err, size_t errlen);

/* Reads asset `name` through assets and dispatches on its extension
 * (.json, .nff). */
scene_t *scene_load(const char *name, assets_t *assets, const load_limits_t *lim, char *err,
                    size_t errlen);

#endif
