/*
 * cmd_render.c - `rayfarm render SCENE -o OUT.png [options]`.
 *
 * In-process: load, commit, then for each frame (one for a still image;
 * --frames A-B[:S] or --frame N of an animated scene, whose first frame is
 * rendered without them) render_image() on N threads over the frame's
 * scene and structure from one frameset (render/frame.h: what the frames
 * share is built once), and write the PNG or OpenEXR file: -o for one
 * frame, -o's pattern with the frame number for --frames.
 * With --workers N the same job goes through a local farm instead
 * (farm_render_local, cli/local_farm.c).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "base/fileio.h"
#include "cli.h"
#include "render/frame.h"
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
    int frame, nframes, index;   /* the frame rendering, of how many, its index */
    counters_t before;           /* counters of the frames before this one */
} progress_t;

/* The bar: of all the frames' rows (the current frame's rows from the
 * renderer), the current frame's rows of a sequence, rays/s, ETA. */
static void on_progress(void *ctx, int done, int total, const counters_t *c)
{
    progress_t *p = ctx;
    double all = (double)total * p->nframes, sofar = (double)total * p->index + done;
    int pct = all > 0 ? (int)(100.0 * sofar / all) : 100;
    int fpct = total ? (int)(100LL * done / total) : 100;
    if (pct == p->last_pct && p->nframes == 1)
        return;
    if (pct == p->last_pct && fpct != 100)
        return;
    p->last_pct = pct;
    double el = stats_now() - p->t0;
    double eta = sofar > 0 ? el * (all - sofar) / sofar : 0;
    counters_t sum = p->before;
    counters_add(&sum, c);
    double rps = el > 0 ? (double)counters_rays(&sum) / el : 0;
    int bar = pct / 4;
    if (p->nframes > 1)
        fprintf(stderr, "\r[%-25.*s] %3d%%  frames %d/%d, frame %d: %3d%%  %.2f Mrays/s  ETA %.1f s ",
                bar, "#########################", pct, p->index, p->nframes, p->frame, fpct,
                rps / 1e6, eta);
    else
        fprintf(stderr, "\r[%-25.*s] %3d%%  %.2f Mrays/s  ETA %.1f s ", bar,
                "#########################", pct, rps / 1e6, eta);
    if (sofar >= all)
        fputc('\n', stderr);
    fflush(stderr);
}

/* A frame's PNG, encoded by rows while the frame renders: the rows
 * callback of render_image_rows(). */
typedef struct png_rows {
    image_png_stream_t *png; /* NULL: the image is encoded after the render */
    const float *rgb;        /* the frame */
    int w;
    char err[512];           /* why the encoder failed */
} png_rows_t;

static int on_rows(void *ctx, int y0, int y1)
{
    png_rows_t *p = ctx;
    return image_png_stream_rows(p->png, p->rgb + (size_t)y0 * (size_t)p->w * 3, y1 - y0, p->err,
                                 sizeof p->err);
}

/* Writes the image (or debug view) to path as io says, with the frame's
 * counters c; png, when not NULL, holds the image's rows encoded while it
 * rendered. 0 / -1. */
static int write_frame(const render_opts_t *o, image_opts_t io, const render_settings_t *rs,
                       image_t *img, const counters_t *c, image_png_stream_t *png,
                       const char *path)
{
    char err[512];
    if (png) {
        uint8_t *data = NULL;
        size_t len = 0;
        int rc = image_png_stream_finish(png, &data, &len, err, sizeof err);
        if (rc)
            fprintf(stderr, "rayfarm: %s: %s\n", path, err);
        else if ((rc = fileio_write_atomic(path, data, len, 0644, err, sizeof err)))
            fprintf(stderr, "rayfarm: %s\n", err);
        free(data);
        return rc;
    }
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
    int rc = image_write(out, path, &io, err, sizeof err);
    image_destroy(&heat);
    if (rc) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return -1;
    }
    return 0;
}

/* The stats JSON and the summary line, over every frame. 0 / -1. */
static int finish(const render_opts_t *o, const render_settings_t *rs, const counters_t *c,
                  const render_times_t *t, const scene_t *s, const accel_t *a)
{
    char err[512];
    if (o->stats_json &&
        report_write_json(o->stats_json, rs->width, rs->height, c, t, s, a, err, sizeof err)) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return -1;
    }
    if (!o->quiet)
        report_line(stderr, rs->width, rs->height, c, t);
    return 0;
}

/* Renders the frames r of the committed scene s in process, with one
 * frameset for all of them (what every frame shares is built once), each
 * frame to its file. 0 / -1 (message printed). */
static int render_frames(const render_opts_t *o, const image_opts_t *io, const scene_t *s,
                         const frame_range_t *r, render_times_t *t)
{
    char err[1024];
    double tb = stats_now();
    frameset_t *fs = frameset_new(s, o->accel, err, sizeof err);
    double shared_s = stats_now() - tb;
    t->build_s += shared_s;
    double top_s = 0, top_max_s = 0; /* the frames' top levels (instances only) */
    if (!fs) {
        fprintf(stderr, "rayfarm: %s: %s\n", o->scene, err);
        return -1;
    }
    render_settings_t rs = o->rs;
    image_t *img = NULL;
    int rc = render_settings_resolve(&rs, s, err, sizeof err);
    if (rc < 0)
        fprintf(stderr, "rayfarm: %s\n", err);
    if (rc == 0 && !(img = image_new(rs.width, rs.height))) {
        fprintf(stderr, "rayfarm: out of memory for a %dx%d image\n", rs.width, rs.height);
        rc = -1;
    }
    counters_t total;
    memset(&total, 0, sizeof total);
    int n = render_frames_count(r);
    progress_t p = {stats_now(), isatty(2), -1, 0, n, 0, total};
    bool show = !o->quiet && p.tty;
    for (int i = 0; rc == 0 && i < n; i++) {
        int f = render_frames_nth(r, i);
        const scene_t *fsc;
        const accel_t *fa;
        tb = stats_now();
        if (frameset_frame(fs, f, &fsc, &fa, err, sizeof err) < 0) {
            fprintf(stderr, "rayfarm: %s: frame %d: %s\n", o->scene, f, err);
            rc = -1;
            break;
        }
        t->build_s += stats_now() - tb;
        double top = frameset_top_build_s(fs);
        top_s += top;
        top_max_s = top > top_max_s ? top : top_max_s;
        char path[4096];
        if (o->frames_opt == 1 && render_pattern_path(o->out, f, path, sizeof path) < 0) {
            fprintf(stderr, "rayfarm: %s: the name of frame %d is too long\n", o->out, f);
            rc = -1;
            break;
        }
        counters_t c;
        memset(&c, 0, sizeof c);
        p.frame = f;
        p.index = i;
        p.before = total;
        const char *out = o->frames_opt == 1 ? path : o->out;
        /* a PNG is encoded as the rows come (a cost view needs the whole
         * image first, an OpenEXR file is written by blocks at the end) */
        png_rows_t pr = {NULL, img->rgb, rs.width, ""};
        if (io->format == IMAGE_PNG && rs.debug != DEBUG_COST &&
            !(pr.png = image_png_stream_new(rs.width, rs.height, io, err, sizeof err))) {
            fprintf(stderr, "rayfarm: %s: %s\n", out, err);
            rc = -1;
            break;
        }
        double t0 = stats_now();
        if (render_image_rows(fsc, fa, &rs, o->threads, o->band_rows, img->rgb, &c,
                              show ? on_progress : NULL, &p, pr.png ? on_rows : NULL, &pr) < 0) {
            if (pr.err[0])
                fprintf(stderr, "rayfarm: %s: %s\n", out, pr.err);
            else
                fprintf(stderr, "rayfarm: render failed\n");
            image_png_stream_destroy(&pr.png);
            rc = -1;
            break;
        }
        t->render_s += stats_now() - t0;
        counters_add(&total, &c);
        rc = write_frame(o, *io, &rs, img, &c, pr.png, out);
        image_png_stream_destroy(&pr.png);
    }
    if (rc == 0)
        rc = finish(o, &rs, &total, t, s, frameset_base(fs));
    if (rc == 0 && !o->quiet && n > 1)
        fprintf(stderr,
                "%d frames: shared structures built once in %.3f s; top level per frame "
                "%.1f us mean, %.1f us max (%u instances)\n",
                n, shared_s, 1e6 * top_s / n, 1e6 * top_max_s, s->ninsts);
    image_destroy(&img);
    frameset_destroy(&fs);
    return rc;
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
    scene_t *s = render_opts_load_scene(o.scene, o.accel, NULL, 0, &assets, &t, err, sizeof err);
    assets_release(&assets);
    if (!s) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return 1;
    }
    frame_range_t r;
    int rc = render_opts_frames(&o, s, &r);
    if (rc == 0)
        rc = render_frames(&o, &io, s, &r, &t);
    scene_destroy(&s);
    return rc ? 1 : 0;
}
