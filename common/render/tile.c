/*
 * tile.c - anti-aliasing samplers and tile_render(). See render.h.
 *
 * Every sample is a pure function of its position on the global sample
 * grid: eye ray through image-plane point (sx, sy) in pixel units. Whitted
 * adaptive sampling takes the corners of every pixel (shared with the
 * neighbours: each row of corners is traced once per band), and subdivides
 * a square into four where its corners differ by more than the threshold,
 * down to aa_depth levels. A band also needs the corner row below its last
 * pixel row; it traces that row with its counters discarded, so that the
 * counts of a job do not depend on how it was cut into bands.
 */
#include <stdlib.h>
#include <string.h>

#include "render/render.h"
#include "render/shade.h"

/* What: radiance of the eye ray through image-plane point (sx, sy). */
static vec3 sample_at(const shade_ctx_t *ctx, double sx, double sy)
{
    const camera_t *cam = &ctx->s->camera;
    ray_t r;
    r.o = cam->eye;
    r.d = camera_dir(cam, ctx->rs->width, ctx->rs->height, sx, sy);
    r.tmin = 0;
    r.tmax = INFINITY;
    ctx->c->primary++;
    ctx->c->samples++;
    media_t m = {{0}, 0};
    return shade_trace(ctx, &r, 1, 1.0, &m);
}

static double corner_spread(vec3 a, vec3 b, vec3 c, vec3 d)
{
    double spread = 0;
    for (int k = 0; k < 3; k++) {
        double va = v3_get(a, k), vb = v3_get(b, k), vc = v3_get(c, k), vd = v3_get(d, k);
        double lo = fmin(fmin(va, vb), fmin(vc, vd));
        double hi = fmax(fmax(va, vb), fmax(vc, vd));
        spread = fmax(spread, hi - lo);
    }
    return spread;
}

/* What: Whitted's adaptive subdivision of the square at (x, y) of side
 * size with corner radiances c00 (top-left), c10, c01, c11. */
static vec3 adapt(const shade_ctx_t *ctx, double x, double y, double size, vec3 c00, vec3 c10,
                  vec3 c01, vec3 c11, int level)
{
    const render_settings_t *rs = ctx->rs;
    if (level >= rs->aa_depth || corner_spread(c00, c10, c01, c11) <= rs->aa_threshold) {
        vec3 sum = v3_add(v3_add(c00, c10), v3_add(c01, c11));
        return v3_scale(sum, 0.25);
    }
    double h = size * 0.5;
    vec3 top = sample_at(ctx, x + h, y);
    vec3 left = sample_at(ctx, x, y + h);
    vec3 mid = sample_at(ctx, x + h, y + h);
    vec3 right = sample_at(ctx, x + size, y + h);
    vec3 bottom = sample_at(ctx, x + h, y + size);
    vec3 a = adapt(ctx, x, y, h, c00, top, left, mid, level + 1);
    vec3 b = adapt(ctx, x + h, y, h, top, c10, mid, right, level + 1);
    vec3 c = adapt(ctx, x, y + h, h, left, mid, c01, bottom, level + 1);
    vec3 d = adapt(ctx, x + h, y + h, h, mid, right, bottom, c11, level + 1);
    return v3_scale(v3_add(v3_add(a, b), v3_add(c, d)), 0.25);
}

static void corner_row(const shade_ctx_t *ctx, int y, int w, vec3 *row)
{
    for (int x = 0; x <= w; x++)
        row[x] = sample_at(ctx, x, y);
}

static void put(float *px, vec3 c)
{
    px[0] = (float)c.x;
    px[1] = (float)c.y;
    px[2] = (float)c.z;
}

static int render_corners(const shade_ctx_t *ctx, int y0, int y1, float *rgb)
{
    const render_settings_t *rs = ctx->rs;
    int w = rs->width;
    vec3 *top = malloc(sizeof(vec3) * (size_t)(w + 1));
    vec3 *bot = malloc(sizeof(vec3) * (size_t)(w + 1));
    if (!top || !bot) {
        free(top);
        free(bot);
        return -1;
    }
    corner_row(ctx, y0, w, top);
    for (int y = y0; y < y1; y++) {
        if (y + 1 == y1 && y1 < rs->height) {
            /* the next band owns this corner row: trace it uncounted */
            counters_t scratch;
            memset(&scratch, 0, sizeof scratch);
            shade_ctx_t quiet = *ctx;
            quiet.c = &scratch;
            corner_row(&quiet, y + 1, w, bot);
        } else {
            corner_row(ctx, y + 1, w, bot);
        }
        float *out = rgb + (size_t)(y - y0) * (size_t)w * 3;
        for (int x = 0; x < w; x++) {
            uint64_t before = ctx->c->samples;
            vec3 c = rs->aa == AA_WHITTED && !rs->spd
                         ? adapt(ctx, x, y, 1.0, top[x], top[x + 1], bot[x], bot[x + 1], 0)
                         : v3_scale(v3_add(v3_add(top[x], top[x + 1]), v3_add(bot[x], bot[x + 1])),
                                    0.25);
            if (rs->debug == DEBUG_SAMPLES)
                c.x = (double)(ctx->c->samples - before) + 1.0;
            put(out + (size_t)x * 3, c);
        }
        vec3 *t = top;
        top = bot;
        bot = t;
    }
    free(top);
    free(bot);
    return 0;
}

#ifndef TILE_BLOCK
#define TILE_BLOCK 8
#endif

/* Pixel (x, y) into px[0..2]: n x n samples (or the cost view). */
static void render_pixel(const shade_ctx_t *ctx, int x, int y, int n, float *px)
{
    const render_settings_t *rs = ctx->rs;
    if (rs->debug == DEBUG_COST) {
        uint64_t before = counters_tests(ctx->c);
        sample_at(ctx, x + 0.5, y + 0.5);
        put(px, v3((double)(counters_tests(ctx->c) - before), 0, 0));
        return;
    }
    double inv = 1.0 / n;
    vec3 sum = v3(0, 0, 0);
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++)
            sum = v3_add(sum, sample_at(ctx, x + (i + 0.5) * inv, y + (j + 0.5) * inv));
    vec3 c = v3_scale(sum, 1.0 / (n * n));
    if (rs->debug == DEBUG_SAMPLES)
        c.x = (double)(n * n);
    put(px, c);
}

static void render_pixels(const shade_ctx_t *ctx, int y0, int y1, float *rgb)
{
    const render_settings_t *rs = ctx->rs;
    int w = rs->width;
    int n = rs->aa == AA_GRID ? rs->aa_grid : 1;
    /* Blocks of TILE_BLOCK columns down the band: neighbouring rays meet
     * the same nodes and primitives while they are in cache. */
    for (int x0 = 0; x0 < w; x0 += TILE_BLOCK) {
        int x1 = x0 + TILE_BLOCK < w ? x0 + TILE_BLOCK : w;
        for (int y = y0; y < y1; y++) {
            float *out = rgb + (size_t)(y - y0) * (size_t)w * 3;
            for (int x = x0; x < x1; x++)
                render_pixel(ctx, x, y, n, out + (size_t)x * 3);
        }
    }
}

int tile_render(const scene_t *s, const accel_t *a, const render_settings_t *rs, int y0, int y1,
                float *rgb, counters_t *c)
{
    if (!s->committed || !a || y0 < 0 || y1 > rs->height || y0 >= y1 || rs->width < 1)
        return -1;
    shade_ctx_t ctx = {s, a, rs, c};
    bool corners = (rs->debug == DEBUG_NONE || rs->debug == DEBUG_SAMPLES) &&
                   (rs->spd || rs->aa == AA_WHITTED);
    if (corners)
        return render_corners(&ctx, y0, y1, rgb);
    render_pixels(&ctx, y0, y1, rgb);
    return 0;
}
