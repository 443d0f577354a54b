/*
 * shade.h - Whitted shading: local Phong terms, shadow rays, reflection and
 * refraction, with the optics in small pure functions that tests call.
 */
#ifndef RF_SHADE_H
#define RF_SHADE_H

#include <stdbool.h>

#include "base/ray.h"
#include "base/stats.h"
#include "render/render.h"
#include "scene/scene.h"

/* Refraction of unit direction d at a surface with unit normal n facing
 * the incoming ray (dot(d, n) < 0), relative index eta = eta_i / eta_t.
 * Returns false on total internal reflection (nothing computed, no sqrt of
 * a negative); otherwise *t is the unit refracted direction. */
bool shade_refract(vec3 d, vec3 n, double eta, vec3 *t);

/* Exact unpolarised dielectric Fresnel reflectance for cos_i = -dot(d, n)
 * in [0, 1] and eta = eta_i / eta_t. Exactly 1 on total internal
 * reflection; R + T = 1 by construction (T = 1 - R). */
double shade_fresnel(double cos_i, double eta);

/* Media a ray is inside of, innermost last (materials with kt > 0). */
#define SHADE_MAX_MEDIA 8
typedef struct media {
    uint32_t mat[SHADE_MAX_MEDIA];
    int n;
} media_t;

/* The occluder cache of a render thread (Haines and Greenberg's shadow
 * cache, 1986): for each light (index modulo SHADE_OCC_LIGHTS), the
 * primitive that last blocked a shadow ray to it, and its instance; one
 * row per depth of the ray whose hit casts the shadow ray (the last row
 * for all deeper), so that the reflections of a pixel do not evict the
 * occluder its neighbour's eye ray needs.
 * shade_shadow() tests that one primitive first, with the kernel the
 * traversal uses (accel_prim_hit()); see there for why the answer is the
 * traversal's. In a scene with refraction the cache is used only where
 * the structure has the transmitters' BVH (accel_transmitters()), and
 * holds the opaque nearest hit of the last walk. A cache hit is still one shadow ray in the counters; only
 * the intersection-test counters see the difference. tile.c empties the
 * cache at the start of every row of a band's work (a band holds whole
 * rows, and which rows a band holds depends on the cut and the threads),
 * so the test counters too are the same however an image is cut. */
#define SHADE_OCC_LIGHTS 8
#define SHADE_OCC_DEPTHS 4
typedef struct shade_occ {
    uint32_t prim[SHADE_OCC_DEPTHS][SHADE_OCC_LIGHTS]; /* PRIM_NONE: nothing cached */
    uint32_t inst[SHADE_OCC_DEPTHS][SHADE_OCC_LIGHTS]; /* INST_NONE for the static world */
} shade_occ_t;

/* Empties the cache. */
void shade_occ_reset(shade_occ_t *o);

/* Per-thread tracing context. */
typedef struct shade_ctx {
    const scene_t *s;
    const accel_t *a; /* built over s */
    const render_settings_t *rs;
    counters_t *c;
    shade_occ_t *occ; /* the thread's occluder cache; NULL: none (the traversal alone) */
} shade_ctx_t;

/* Radiance along ray r (an eye ray when depth == 1); weight is the ray's
 * contribution to the pixel (for the cut-off). Eye rays are counted by
 * the caller. */
vec3 shade_trace(const shade_ctx_t *ctx, const ray_t *r, int depth, double weight,
                 const media_t *media);

/* Transmittance from p (error bound perr, geometric normal ng; see
 * ray_spawn_to()) to the position of light number light of the scene,
 * for a hit of a ray of depth depth (1: an eye ray):
 * (0,0,0) when an opaque object blocks it; transparent occluders attenuate
 * by their kt and colour, once per object crossed. Counts one shadow ray.
 * The same answer with or without ctx->occ. */
vec3 shade_shadow(const shade_ctx_t *ctx, vec3 p, vec3 perr, vec3 ng, uint32_t light, int depth);

#endif
