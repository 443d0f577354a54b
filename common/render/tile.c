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
 *
 * The adaptive sampler (AA_ADAPTIVE, see "adaptive sampling" below) draws
 * each pixel's samples from its own sequence, and decides from the samples
 * of the pixel's row only: any band holds whole rows, so it needs nothing
 * from outside the band and traces nothing twice.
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

/* What: the start of a row of work. The occluder cache (shade.h) begins
 * every row empty: no state crosses rows, so the intersection-test counters
 * do not depend on which rows a band holds. */
static void row_start(const shade_ctx_t *ctx)
{
    if (ctx->occ)
        shade_occ_reset(ctx->occ);
}

static void corner_row(const shade_ctx_t *ctx, int y, int w, vec3 *row)
{
    row_start(ctx);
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
        row_start(ctx);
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

/* ---- adaptive sampling -----------------------------------------------------
 *
 * A minimum pattern in every pixel, refined where the samples disagree, in
 * the spirit of Mitchell, "Generating antialiased images at low sampling
 * densities" (SIGGRAPH 1987), with three changes that the accuracy bench
 * (docs/accuracy.md) chose:
 *
 * - The samples of pixel (x, y) are the points of a (0,2)-sequence in base
 *   2 (the first two dimensions of Sobol's sequence), Owen-scrambled with a
 *   hash of (x, y) (Burley, "Practical hash-based Owen scrambling", JCGT
 *   2020). Every prefix of 2^k points is then stratified: the first 2 have
 *   one point in each half of the pixel across and down, the first 4 one
 *   in each quarter-wide column and each quarter-high row, 16 one in each
 *   cell of a 4x4 grid, and so on; the pixel's value is the mean of its
 *   samples (a box filter, like the grid). Sample i of a pixel is the same
 *   point whoever asks for it, so refining adds points and wastes none.
 * - The minimum pattern is the first 2 points (4 when the tolerance is
 *   below AA_FINE_TOLERANCE). A vertical or horizontal feature a whole
 *   pixel wide (half a pixel with 4) always holds a sample of it: that is
 *   what finds wires and one-texel lines that Whitted's corners miss.
 * - A pixel is refined when the clamped samples of its own minimum pattern
 *   and of its left and right neighbours' differ by more than twice the
 *   tolerance in some channel (Mitchell compares a 3x3 neighbourhood; a row
 *   is enough with a stratified pattern, and keeps every decision inside a
 *   band). It then takes 4 times its minimum pattern, and again 4 times as
 *   many while s^2 > tolerance^2 n^1.5, where s^2 is the largest variance
 *   of a channel of its clamped samples: s n^-3/4 is how the error of a
 *   stratified mean falls across an edge. At most AA_MAX_SAMPLES.
 *
 * So a pixel whose minimum pattern agrees with its neighbours' (within
 * twice the tolerance) is never refined, and every decision uses plain
 * arithmetic on the samples of one row: bit for bit the same on every
 * machine, for any band, thread or worker. */

#define AA_FINE_TOLERANCE 0.05 /* below: a minimum pattern of 4 samples, else 2 */
#define AA_MAX_SAMPLES 256     /* samples of a pixel at most (16 x 16) */

static uint32_t reverse_bits(uint32_t x)
{
    x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
    x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
    x = ((x >> 4) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4);
    x = ((x >> 8) & 0x00ff00ffu) | ((x & 0x00ff00ffu) << 8);
    return (x >> 16) | (x << 16);
}

/* An integer hash with good avalanche (the "lowbias32" finaliser). */
static uint32_t hash32(uint32_t x)
{
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

/* Owen scrambling of the 32-bit binary fraction v: every bit is flipped or
 * not by a hash of the bits above it (Burley's Laine-Karras permutation,
 * applied to the reversed bits). Keeps the stratification of a net. */
static uint32_t owen_scramble(uint32_t v, uint32_t seed)
{
    uint32_t x = reverse_bits(v);
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return reverse_bits(x);
}

/* Point i of Sobol's second dimension (its generator is Pascal's
 * triangle mod 2); the first dimension is reverse_bits(i). */
static uint32_t sobol_second(uint32_t i)
{
    uint32_t v = 1u << 31, r = 0;
    for (; i; i >>= 1, v ^= v >> 1)
        if (i & 1)
            r ^= v;
    return r;
}

/* The scramble seeds of pixel (x, y), one per axis. */
typedef struct px_seed {
    uint32_t sx, sy;
} px_seed_t;

static px_seed_t pixel_seed(int x, int y)
{
    uint32_t h = hash32((uint32_t)x * 0x9e3779b9u ^ hash32((uint32_t)y + 0x632be5abu));
    px_seed_t sd = {h, hash32(h ^ 0xcc9e2d51u)};
    return sd;
}

/* What: radiance of sample i of pixel (x, y). */
static vec3 pixel_sample(const shade_ctx_t *ctx, int x, int y, px_seed_t sd, uint32_t i)
{
    uint32_t u = owen_scramble(reverse_bits(i), sd.sx), v = owen_scramble(sobol_second(i), sd.sy);
    return sample_at(ctx, x + u * 0x1p-32, y + v * 0x1p-32);
}

/* The samples of one pixel so far. */
typedef struct px_stat {
    vec3 sum;                    /* of the radiance samples */
    double ksum[3], ksq[3];      /* sums of the clamped channels and of their squares */
    double lo[3], hi[3];         /* range of the clamped channels */
    int n;                       /* samples */
} px_stat_t;

static void stat_add(px_stat_t *a, vec3 c)
{
    a->sum = v3_add(a->sum, c);
    for (int k = 0; k < 3; k++) {
        double v = v3_get(c, k);
        v = v < 0 ? 0 : v > 1 ? 1 : v; /* the contrast a display shows */
        a->ksum[k] += v;
        a->ksq[k] += v * v;
        if (a->n == 0 || v < a->lo[k])
            a->lo[k] = v;
        if (a->n == 0 || v > a->hi[k])
            a->hi[k] = v;
    }
    a->n++;
}

/* Whether the clamped samples of row[x0..x1] differ by more than t in a
 * channel. */
static bool row_differs(const px_stat_t *row, int x0, int x1, double t)
{
    for (int k = 0; k < 3; k++) {
        double lo = row[x0].lo[k], hi = row[x0].hi[k];
        for (int x = x0 + 1; x <= x1; x++) {
            lo = row[x].lo[k] < lo ? row[x].lo[k] : lo;
            hi = row[x].hi[k] > hi ? row[x].hi[k] : hi;
        }
        if (hi - lo > t)
            return true;
    }
    return false;
}

/* Whether the pixel's samples are still too few for tolerance tol: the
 * largest channel variance s^2 against tol^2 n^1.5, compared squared
 * (s^4 > tol^4 n^3) so that no rounding of a power or root enters. */
static bool needs_more(const px_stat_t *a, double tol)
{
    double n = a->n, t2 = tol * tol, bound = t2 * t2 * n * n * n;
    for (int k = 0; k < 3; k++) {
        double mean = a->ksum[k] / n, var = a->ksq[k] / n - mean * mean;
        if (var > 0 && var * var > bound)
            return true;
    }
    return false;
}

static int render_adaptive(const shade_ctx_t *ctx, int y0, int y1, float *rgb)
{
    const render_settings_t *rs = ctx->rs;
    int w = rs->width;
    double tol = rs->aa_tolerance;
    int n0 = tol < AA_FINE_TOLERANCE ? 4 : 2;
    px_stat_t *row = malloc(sizeof *row * (size_t)w);
    if (!row)
        return -1;
    for (int y = y0; y < y1; y++) {
        row_start(ctx);
        memset(row, 0, sizeof *row * (size_t)w);
        for (int x = 0; x < w; x++) {
            px_seed_t sd = pixel_seed(x, y);
            for (int i = 0; i < n0; i++)
                stat_add(&row[x], pixel_sample(ctx, x, y, sd, (uint32_t)i));
        }
        float *out = rgb + (size_t)(y - y0) * (size_t)w * 3;
        for (int x = 0; x < w; x++) {
            px_stat_t a = row[x];
            int xa = x > 0 ? x - 1 : x, xb = x + 1 < w ? x + 1 : x;
            if (row_differs(row, xa, xb, 2 * tol)) {
                px_seed_t sd = pixel_seed(x, y);
                int n = 4 * n0;
                for (;;) {
                    for (int i = a.n; i < n; i++)
                        stat_add(&a, pixel_sample(ctx, x, y, sd, (uint32_t)i));
                    if (n >= AA_MAX_SAMPLES || !needs_more(&a, tol))
                        break;
                    n = 4 * n < AA_MAX_SAMPLES ? 4 * n : AA_MAX_SAMPLES;
                }
            }
            vec3 c = v3_scale(a.sum, 1.0 / a.n);
            if (rs->debug == DEBUG_SAMPLES)
                c.x = a.n;
            put(out + (size_t)x * 3, c);
        }
    }
    free(row);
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
            row_start(ctx);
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
    /* the occluder cache serves shadow rays that meet no transmitter (shade_shadow()) */
    shade_occ_t occ;
    shade_occ_reset(&occ);
    bool use_occ = s->effects.shadows && (!s->effects.refraction || accel_transmitters(a));
    shade_ctx_t ctx = {s, a, rs, c, use_occ ? &occ : NULL};
    bool corners = (rs->debug == DEBUG_NONE || rs->debug == DEBUG_SAMPLES) &&
                   (rs->spd || rs->aa == AA_WHITTED);
    if (corners)
        return render_corners(&ctx, y0, y1, rgb);
    if (rs->aa == AA_ADAPTIVE && rs->debug != DEBUG_COST)
        return render_adaptive(&ctx, y0, y1, rgb);
    render_pixels(&ctx, y0, y1, rgb);
    return 0;
}
