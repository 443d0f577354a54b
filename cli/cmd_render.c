/*
 * cmd_render.c - `rayfarm render SCENE -o OUT.png [options]`.
 *
 * In-process: load, commit, render_image() on N threads, write the PNG or
 * OpenEXR frame.
 * With --workers N the same job goes through a local farm instead
 * (farm_render_local, cli/local_farm.c).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "render/image.h"
#include "render/render.h"
#include "render_opts.h"
#include "load/scene_load.h"
#include "render/report.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: rayfarm render SCENE -o OUT.png|OUT.exr [options]\n\noptions:\n%s",
            render_opts_usage);
}

typedef struct progress {
    double t0;
    int tty;
    int last_pct;
} progress_t;

static void on_progress(void *ctx, int done, int total, const counters_t *c)
{
    progress_t *p = ctx;
    int pct = total ? (int)(100LL * done / total) : 100;
    if (pct == p->last_pct)
        return;
    p->last_pct = pct;
    double el = stats_now() - p->t0;
    double eta = done > 0 ? el * (total - done) / done : 0;
    double rps = el > 0 ? (double)counters_rays(c) / el : 0;
    int bar = pct / 4;
    fprintf(stderr, "\r[%-25.*s] %3d%%  %.2f Mrays/s  ETA %.1f s ", bar,
            "#########################", pct, rps / 1e6, eta);
    if (done == total)
        fputc('\n', stderr);
    fflush(stderr);
}

/* Writes the image (or debug view) as io says and the stats. 0 / -1. */
static int finish(const render_opts_t *o, image_opts_t io, const render_settings_t *rs,
                  image_t *img, const counters_t *c, const render_times_t *t, const scene_t *s,
                  const accel_t *a)
{
    char err[512];
    image_t *out = img;
    image_t *heat = NULL;
    if (rs->debug == DEBUG_COST) {
        heat = image_cost_view(img);
        if (!heat) {
            fprintf(stderr, "rayfarm: out of memory\n");
            return -1;
        }
        out = heat;
    }
    const char *slash = strrchr(o->scene, '/');
    io.scene = slash ? slash + 1 : o->scene;
    io.counters = c;
    int rc = image_write(out, o->out, &io, err, sizeof err);
    image_destroy(&heat);
    if (rc) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return -1;
    }
    if (o->stats_json &&
        report_write_json(o->stats_json, rs->width, rs->height, c, t, s, a, err, sizeof err)) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return -1;
    }
    if (!o->quiet)
        report_line(stderr, rs->width, rs->height, c, t);
    return 0;
}

int cmd_render(int argc, char **argv)
{
    render_opts_t o;
    render_opts_default(&o);
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "-h") == 0 || strcmp(argv[i], "--help") == 0) {
            usage(stdout);
            return 0;
        }
        int r = render_opts_parse_one(&o, argc, argv, &i);
        if (r < 0)
            return 2;
        if (r == 1)
            continue;
        if (argv[i][0] == '-' || o.scene) {
            fprintf(stderr, "rayfarm render: unexpected argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
        o.scene = argv[i];
    }
    if (!o.scene || !o.out) {
        fprintf(stderr, "rayfarm render: a SCENE and -o OUT.png are required\n");
        usage(stderr);
        return 2;
    }
    image_opts_t io;
    if (render_opts_output(&o, &io) < 0)
        return 2;
    if (o.workers > 0)
        return farm_render_local(&o);

    char err[1024];
    render_times_t t = {0};
    assets_t assets;
    accel_t *a = NULL;
    scene_t *s = render_opts_load_scene(o.scene, o.accel, &a, 0, &assets, &t, err, sizeof err);
    assets_release(&assets);
    if (!s) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return 1;
    }
    render_settings_t rs = o.rs;
    if (render_settings_resolve(&rs, s, err, sizeof err)) {
        fprintf(stderr, "rayfarm: %s\n", err);
        accel_destroy(&a);
        scene_destroy(&s);
        return 1;
    }
    image_t *img = image_new(rs.width, rs.height);
    if (!img) {
        fprintf(stderr, "rayfarm: out of memory for a %dx%d image\n", rs.width, rs.height);
        accel_destroy(&a);
        scene_destroy(&s);
        return 1;
    }
    counters_t c;
    memset(&c, 0, sizeof c);
    progress_t p = {stats_now(), isatty(2), -1};
    bool show = !o.quiet && p.tty;
    double t0 = stats_now();
    int rc = render_image(s, a, &rs, o.threads, o.band_rows, img->rgb, &c,
                          show ? on_progress : NULL, &p);
    t.render_s = stats_now() - t0;
    if (rc == 0)
        rc = finish(&o, io, &rs, img, &c, &t, s, a);
    else
        fprintf(stderr, "rayfarm: render failed\n");
    image_destroy(&img);
    accel_destroy(&a);
    scene_destroy(&s);
    return rc ? 1 : 0;
}
