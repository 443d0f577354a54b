/*
 * mktexture.c - writes scenes/assets/grid.png and scenes/assets/bricks.png,
 * the 64x64 textures of the example scenes, with common/render/image.c.
 *
 *   make BUILD=build build/librayfarm.a
 *   cc -std=c11 -Icommon scripts/mktexture.c build/librayfarm.a -lpng -lm -o /tmp/mktexture
 *   /tmp/mktexture scenes/assets
 *
 * grid.png: 8x8 cells, each cell a distinct colour, the cell's column and
 * row as dots (column = dots on the top edge, row = dots on the left edge)
 * and a white border: orientation and wrapping are visible in a render.
 * bricks.png: running-bond bricks with mortar, tiling seamlessly.
 */
#include <stdio.h>

#include "render/image.h"

static void put(image_t *img, int x, int y, float r, float g, float b)
{
    float *p = img->rgb + ((size_t)y * img->w + x) * 3;
    p[0] = r;
    p[1] = g;
    p[2] = b;
}

static int grid(const char *path)
{
    image_t *img = image_new(64, 64);
    if (!img)
        return -1;
    for (int y = 0; y < 64; y++)
        for (int x = 0; x < 64; x++) {
            int cx = x / 8, cy = y / 8, lx = x % 8, ly = y % 8;
            float r = 0.25f + 0.1f * cx, g = 0.2f + 0.08f * cy, b = 0.8f - 0.09f * (cx + cy) / 2;
            if (lx == 0 || ly == 0)
                r = g = b = 1.0f; /* cell border */
            else if (ly == 1 && lx % 2 == 1 && (lx - 1) / 2 <= cx % 4)
                r = g = b = 0.0f; /* 1..4 column dots on the top edge */
            else if (lx == 1 && ly >= 3 && ly % 2 == 1 && (ly - 3) / 2 <= cy % 3)
                r = g = b = 0.0f; /* 1..3 row dots on the left edge */
            put(img, x, y, r, g, b);
        }
    /* a red marker on texel (0..3, 0..3) of cell (0,0): the origin */
    for (int y = 2; y < 6; y++)
        for (int x = 3; x < 7; x++)
            put(img, x, y, 1, 0, 0);
    char err[256];
    int rc = image_write_png(img, path, 8, err, sizeof err);
    if (rc)
        fprintf(stderr, "%s\n", err);
    image_destroy(&img);
    return rc;
}

static int bricks(const char *path)
{
    image_t *img = image_new(64, 64);
    if (!img)
        return -1;
    for (int y = 0; y < 64; y++)
        for (int x = 0; x < 64; x++) {
            int row = y / 16, ly = y % 16;
            int off = (row % 2) * 16;
            int lx = (x + off) % 32;
            int brick = ((x + off) / 32 + row * 3) % 4;
            float r, g, b;
            if (ly < 2 || lx < 2) {
                r = 0.78f; /* mortar */
                g = 0.76f;
                b = 0.72f;
            } else {
                float k = 0.06f * (float)brick + 0.01f * (float)((x * 7 + y * 13) % 5);
                r = 0.55f + k;
                g = 0.22f + k * 0.5f;
                b = 0.14f + k * 0.3f;
            }
            put(img, x, y, r, g, b);
        }
    char err[256];
    int rc = image_write_png(img, path, 8, err, sizeof err);
    if (rc)
        fprintf(stderr, "%s\n", err);
    image_destroy(&img);
    return rc;
}

int main(int argc, char **argv)
{
    const char *dir = argc > 1 ? argv[1] : "scenes/assets";
    char p[512];
    snprintf(p, sizeof p, "%s/grid.png", dir);
    if (grid(p))
        return 1;
    snprintf(p, sizeof p, "%s/bricks.png", dir);
    if (bricks(p))
        return 1;
    return 0;
}
