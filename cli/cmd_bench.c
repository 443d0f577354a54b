/*
 * cmd_bench.c - measurements that show what accuracy and bounds cost.
 *
 *   rayfarm bench extents [SCENE] [--size WxH] [--threads N] [--md FILE]
 *       the bounding-volume table of the student ray tracer rayfarm grew
 *       from, reproduced: the same image with every
 *       acceleration scheme, time, time relative to none, tests per ray.
 *   rayfarm bench accuracy SCENE [--size WxH] [--threads N] [--csv FILE]
 *                          [--plot FILE.png] [--heatmap FILE.png] [--md FILE]
 *       a reference render, then a ladder of settings with time, rays,
 *       samples per pixel, RMSE and PSNR against the reference.
 *   rayfarm bench rays SCENE [--size WxH] [--reps N]   (cli/bench_rays.c)
 *       primary-ray throughput of the native BVH beside Embree's.
 * Timings are printed, never asserted.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "accel/accel.h"
#include "cli.h"
#include "render/image.h"
#include "render/render.h"
#include "render_opts.h"
#include "render/report.h"

typedef struct run {
    image_t *img;
    counters_t c;
    double render_s;
} run_t;

/* Renders s with rs (resolved here); 0 / -1. */
static int bench_render(const scene_t *s, const accel_t *a, render_settings_t rs, int threads,
                        run_t *out)
{
    char err[256];
    memset(out, 0, sizeof *out);
    if (render_settings_resolve(&rs, s, err, sizeof err)) {
        fprintf(stderr, "rayfarm bench: %s\n", err);
        return -1;
    }
    out->img = image_new(rs.width, rs.height);
    if (!out->img)
        return -1;
    double t0 = stats_now();
    int rc = render_image(s, a, &rs, threads, 0, out->img->rgb, &out->c, NULL, NULL);
    out->render_s = stats_now() - t0;
    return rc;
}

static double clamp01(double x) { return x < 0 ? 0 : x > 1 ? 1 : x; }

/* RMSE over all channels of the clamped images. */
static double rmse(const image_t *a, const image_t *b)
{
    size_t n = (size_t)a->w * (size_t)a->h * 3;
    double sum = 0;
    for (size_t i = 0; i < n; i++) {
        double d = clamp01(a->rgb[i]) - clamp01(b->rgb[i]);
        sum += d * d;
    }
    return sqrt(sum / (double)n);
}

static double psnr(double e) { return e > 0 ? 20.0 * log10(1.0 / e) : INFINITY; }

static int parse_common(int argc, char **argv, int *i, render_opts_t *o)
{
    return render_opts_parse_one(o, argc, argv, i);
}

/* ---- bench extents -------------------------------------------------------- */

static int bench_extents(int argc, char **argv)
{
    render_opts_t o;
    render_opts_default(&o);
    o.rs.width = 120;
    o.rs.height = 120;
    o.threads = 1;
    const char *md = "docs/bounding-volumes.md";
    const char *scene = "scenes/seed.json";
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--md") == 0 && i + 1 < argc) {
            md = argv[++i];
            continue;
        }
        int r = parse_common(argc, argv, &i, &o);
        if (r < 0)
            return 2;
        if (r == 0)
            scene = argv[i];
    }
    static const struct {
        enum accel_kind kind;
        const char *seed;      /* the original tracer's time on a 1.9 GHz Pentium 4 */
        double seed_min;
    } rows[] = {{ACCEL_NONE, "150 min", 150},
                {ACCEL_SPHERE, "78 min", 78},
                {ACCEL_SPHERES, "17 min", 17},
                {ACCEL_BVH, "(not in the seed)", 0}};
    run_t runs[4];
    double build[4];
    const image_t *ref = NULL;
    int identical = 1;
    printf("bench extents: %s at %dx%d, %d thread(s)\n", scene, o.rs.width, o.rs.height, o.threads);
    char err[1024];
    render_times_t t = {0};
    assets_t assets;
    scene_t *s = render_opts_load_scene(scene, ACCEL_NONE, NULL, 0, &assets, &t, err, sizeof err);
    assets_release(&assets);
    if (!s) {
        fprintf(stderr, "rayfarm bench: %s\n", err);
        return 1;
    }
    for (int k = 0; k < 4; k++) {
        accel_t *a = accel_build(s, rows[k].kind, err, sizeof err);
        if (!a) {
            fprintf(stderr, "rayfarm bench: %s: %s\n", scene, err);
            scene_destroy(&s);
            return 1;
        }
        build[k] = s->build_s + accel_info(a)->build_s;
        int rc = bench_render(s, a, o.rs, o.threads, &runs[k]);
        accel_destroy(&a);
        if (rc) {
            scene_destroy(&s);
            return 1;
        }
        if (!ref)
            ref = runs[0].img;
        else if (memcmp(ref->rgb, runs[k].img->rgb,
                        sizeof(float) * 3 * (size_t)ref->w * (size_t)ref->h) != 0)
            identical = 0;
        fprintf(stderr, "  %-8s %.3f s\n", accel_kind_name(rows[k].kind), runs[k].render_s);
    }
    scene_destroy(&s);
    char table[4096];
    size_t n = 0;
    n += (size_t)snprintf(table + n, sizeof table - n,
                          "| scheme | seed (P4 1.9 GHz) | seed rel. | rayfarm render | build | rel. to none | tests per ray | rays |\n"
                          "|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for (int k = 0; k < 4; k++) {
        uint64_t rays = counters_rays(&runs[k].c);
        char seedrel[32] = "";
        if (rows[k].seed_min > 0)
            snprintf(seedrel, sizeof seedrel, "%.3f", rows[k].seed_min / rows[0].seed_min);
        n += (size_t)snprintf(table + n, sizeof table - n,
                              "| %s | %s | %s | %.3f s | %.4f s | %.4f | %.1f | %llu |\n",
                              accel_kind_name(rows[k].kind), rows[k].seed, seedrel,
                              runs[k].render_s, build[k], runs[k].render_s / runs[0].render_s,
                              rays ? (double)counters_tests(&runs[k].c) / (double)rays : 0,
                              (unsigned long long)rays);
    }
    printf("%s", table);
    printf("images identical across schemes: %s\n", identical ? "yes" : "NO");
    printf("bvh speed-up over none: %.1fx\n", runs[0].render_s / runs[3].render_s);
    if (md && *md) {
        char host[256] = "unknown";
        gethostname(host, sizeof host);
        char doc[8192];
        int dn = snprintf(doc, sizeof doc,
            "# Bounding volumes: the seed's table, reproduced\n\n"
            "The seed rendered a 120x120 image of a glass sphere and the 9216-triangle Utah\n"
            "teapot (12x12 quads per Bezier patch) on a 1.9 GHz Pentium 4: 150 minutes\n"
            "without bounds, 78 minutes with one bounding sphere around the teapot and 17\n"
            "minutes with a hierarchy of bounding spheres (one per patch, 288 triangles\n"
            "each, under the teapot's sphere). `rayfarm bench extents` renders\n"
            "`%s` at %dx%d with every scheme in one run (%d thread) and writes this file.\n"
            "rayfarm's seed scene also has a mirror sphere, a textured sphere and a floor\n"
            "plane (never bounded: planes are tested apart in every scheme), so compare\n"
            "the ratios, not the absolute times.\n\n"
            "%s\n"
            "Images identical across schemes, bit for bit: **%s**. BVH speed-up over no\n"
            "bounds: **%.0fx**. \"Tests per ray\" counts bounding-volume tests plus primitive\n"
            "intersection tests, over all rays (eye, shadow, reflected, refracted).\n\n"
            "Regenerate with `bin/rayfarm bench extents` (measured on %s, %d cores).\n",
            scene, o.rs.width, o.rs.height, o.threads, table, identical ? "yes" : "no",
            runs[0].render_s / runs[3].render_s, host, render_ncpus());
        char err[512];
        if (dn > 0 && report_write_file(md, doc, (size_t)dn, err, sizeof err))
            fprintf(stderr, "rayfarm bench: %s\n", err);
        else
            printf("wrote %s\n", md);
    }
    for (int k = 0; k < 4; k++)
        image_destroy(&runs[k].img);
    return identical ? 0 : 1;
}

/* ---- bench accuracy ------------------------------------------------------- */

typedef struct rung {
    const char *knob;  /* which knob this row turns */
    const char *label;
    render_settings_t rs;
    enum accel_kind accel;
} rung_t;

static int bench_accuracy(int argc, char **argv)
{
    render_opts_t o;
    render_opts_default(&o);
    o.rs.width = 160;
    o.rs.height = 120;
    const char *scene = NULL, *csv = "out/accuracy.csv", *plot = "out/accuracy.png";
    const char *heat = "out/accuracy-samples.png", *md = NULL;
    for (int i = 1; i < argc; i++) {
        const char **dst = NULL;
        if (strcmp(argv[i], "--csv") == 0)
            dst = &csv;
        else if (strcmp(argv[i], "--plot") == 0)
            dst = &plot;
        else if (strcmp(argv[i], "--heatmap") == 0)
            dst = &heat;
        else if (strcmp(argv[i], "--md") == 0)
            dst = &md;
        if (dst && i + 1 < argc) {
            *dst = argv[++i];
            continue;
        }
        int r = parse_common(argc, argv, &i, &o);
        if (r < 0)
            return 2;
        if (r == 0)
            scene = argv[i];
    }
    if (!scene) {
        fprintf(stderr, "usage: rayfarm bench accuracy SCENE [--size WxH] [--threads N] "
                        "[--csv F] [--plot F.png] [--heatmap F.png] [--md F]\n");
        return 2;
    }
    char err[1024];
    render_times_t t = {0};
    assets_t assets;
    accel_t *bvh = NULL;
    scene_t *s = render_opts_load_scene(scene, ACCEL_BVH, &bvh, 0, &assets, &t, err, sizeof err);
    assets_release(&assets);
    if (!s) {
        fprintf(stderr, "rayfarm bench: %s\n", err);
        return 1;
    }

    rung_t ladder[64]; /* room for every RUNG below */
    int n = 0;
    render_settings_t base = o.rs;
    base.max_depth = 5;
#define RUNG(k, l, mod)                                                                          \
    do {                                                                                         \
        rung_t *r_ = &ladder[n++];                                                               \
        r_->knob = k;                                                                            \
        r_->label = l;                                                                           \
        r_->rs = base;                                                                           \
        r_->accel = ACCEL_BVH;                                                                   \
        render_settings_t *rs = &r_->rs;                                                         \
        mod;                                                                                     \
    } while (0)
    /* anti-aliasing: Whitted adaptive (aa none is its depth 0) and the uniform grid */
    RUNG("whitted", "aa none", rs->aa = AA_NONE);
    RUNG("whitted", "whitted t=0.2 d=1", (rs->aa = AA_WHITTED, rs->aa_threshold = 0.2, rs->aa_depth = 1));
    RUNG("whitted", "whitted t=0.1 d=2", (rs->aa = AA_WHITTED, rs->aa_threshold = 0.1, rs->aa_depth = 2));
    RUNG("whitted", "whitted t=0.05 d=3", (rs->aa = AA_WHITTED, rs->aa_threshold = 0.05, rs->aa_depth = 3));
    RUNG("whitted", "whitted t=0.02 d=4", (rs->aa = AA_WHITTED, rs->aa_threshold = 0.02, rs->aa_depth = 4));
    RUNG("whitted", "whitted t=0.01 d=5", (rs->aa = AA_WHITTED, rs->aa_threshold = 0.01, rs->aa_depth = 5));
    RUNG("grid", "grid 1x1", (rs->aa = AA_GRID, rs->aa_grid = 1));
    RUNG("grid", "grid 2x2", (rs->aa = AA_GRID, rs->aa_grid = 2));
    RUNG("grid", "grid 3x3", (rs->aa = AA_GRID, rs->aa_grid = 3));
    RUNG("grid", "grid 4x4", (rs->aa = AA_GRID, rs->aa_grid = 4));
    RUNG("grid", "grid 6x6", (rs->aa = AA_GRID, rs->aa_grid = 6));
    RUNG("grid", "grid 8x8", (rs->aa = AA_GRID, rs->aa_grid = 8));
    /* trace depth, cut-off and texture filter at grid 4x4, so that
     * aliasing does not hide their error */
    static const char *const depth_labels[] = {"depth 1", "depth 2", "depth 3", "depth 4",
                                               "depth 5", "depth 6", "depth 7", "depth 8"};
    for (int d = 1; d <= 8; d++)
        RUNG("depth", depth_labels[d - 1], (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = d));
    RUNG("cutoff", "cutoff 0.2", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = 8, rs->cutoff = 0.2));
    RUNG("cutoff", "cutoff 0.05", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = 8, rs->cutoff = 0.05));
    RUNG("cutoff", "cutoff 0.01", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = 8, rs->cutoff = 0.01));
    RUNG("cutoff", "cutoff 0.001", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = 8, rs->cutoff = 0.001));
    RUNG("cutoff", "cutoff off", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = 8, rs->cutoff = 0));
    RUNG("texture", "nearest", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->tex_filter = 1));
    RUNG("texture", "bilinear", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->tex_filter = 0));
    /* bounding scheme: same image, different time (aa none) */
    RUNG("accel", "accel none", (rs->aa = AA_NONE, r_->accel = ACCEL_NONE));
    RUNG("accel", "accel sphere", (rs->aa = AA_NONE, r_->accel = ACCEL_SPHERE));
    RUNG("accel", "accel spheres", (rs->aa = AA_NONE, r_->accel = ACCEL_SPHERES));
    RUNG("accel", "accel bvh", (rs->aa = AA_NONE, r_->accel = ACCEL_BVH));
#undef RUNG

    /* the reference: uniform 16x16, deep recursion, no cut-off */
    render_settings_t ref_rs = base;
    ref_rs.aa = AA_GRID;
    ref_rs.aa_grid = 16;
    ref_rs.max_depth = 16;
    run_t ref;
    fprintf(stderr, "rendering the reference (grid 16x16, depth 16)...\n");
    if (bench_render(s, bvh, ref_rs, o.threads, &ref)) {
        accel_destroy(&bvh);
        scene_destroy(&s);
        return 1;
    }
    int w = ref.img->w, h = ref.img->h;
    FILE *cf = NULL;
    if (csv && *csv) {
        cf = fopen(csv, "w");
        if (!cf)
            fprintf(stderr, "rayfarm bench: %s: cannot write\n", csv);
    }
    if (cf)
        fprintf(cf, "knob,setting,time_s,primary,shadow,reflected,refracted,samples_per_pixel,"
                    "rmse,psnr_db\n");
    char mdtab[16384];
    size_t mn = 0;
    mn += (size_t)snprintf(mdtab + mn, sizeof mdtab - mn,
                           "| knob | setting | time (s) | primary | shadow | reflected | refracted | "
                           "samples/px | RMSE | PSNR (dB) |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    printf("%-8s %-20s %9s %10s %10s %10s %10s %8s %9s %7s\n", "knob", "setting", "time_s",
           "primary", "shadow", "reflected", "refracted", "spp", "rmse", "psnr");
    printf("%-8s %-20s %9.3f %10llu %10llu %10llu %10llu %8.2f %9s %7s\n", "ref", "grid 16x16 d16",
           ref.render_s, (unsigned long long)ref.c.primary, (unsigned long long)ref.c.shadow,
           (unsigned long long)ref.c.reflected, (unsigned long long)ref.c.refracted,
           (double)ref.c.samples / (w * h), "0", "inf");
    accel_t *by_accel[4] = {NULL, NULL, NULL, NULL};
    for (int i = 0; i < n; i++) {
        run_t r;
        const accel_t *ai = bvh;
        if (ladder[i].accel != ACCEL_BVH) {
            int k = (int)ladder[i].accel;
            if (!by_accel[k])
                by_accel[k] = accel_build(s, ladder[i].accel, err, sizeof err);
            if (!by_accel[k])
                continue;
            ai = by_accel[k];
        }
        if (bench_render(s, ai, ladder[i].rs, o.threads, &r))
            continue;
        double e = rmse(r.img, ref.img), p = psnr(e);
        double spp = (double)r.c.samples / (w * h);
        printf("%-8s %-20s %9.3f %10llu %10llu %10llu %10llu %8.2f %9.5f %7.2f\n", ladder[i].knob,
               ladder[i].label, r.render_s, (unsigned long long)r.c.primary,
               (unsigned long long)r.c.shadow, (unsigned long long)r.c.reflected,
               (unsigned long long)r.c.refracted, spp, e, p);
        if (cf)
            fprintf(cf, "%s,%s,%.4f,%llu,%llu,%llu,%llu,%.3f,%.6f,%.3f\n", ladder[i].knob,
                    ladder[i].label, r.render_s, (unsigned long long)r.c.primary,
                    (unsigned long long)r.c.shadow, (unsigned long long)r.c.reflected,
                    (unsigned long long)r.c.refracted, spp, e, p);
        if (mn < sizeof mdtab)
            mn += (size_t)snprintf(mdtab + mn, sizeof mdtab - mn,
                                   "| %s | %s | %.3f | %llu | %llu | %llu | %llu | %.2f | %.5f | %.2f |\n",
                                   ladder[i].knob, ladder[i].label, r.render_s,
                                   (unsigned long long)r.c.primary, (unsigned long long)r.c.shadow,
                                   (unsigned long long)r.c.reflected,
                                   (unsigned long long)r.c.refracted, spp, e, p);
        image_destroy(&r.img);
    }
    if (cf)
        fclose(cf);

    /* heat map of samples per pixel for the adaptive scheme */
    if (heat && *heat) {
        render_settings_t hs = base;
        hs.aa = AA_WHITTED;
        hs.aa_threshold = 0.05;
        hs.aa_depth = 3;
        hs.debug = DEBUG_SAMPLES;
        run_t r;
        if (bench_render(s, bvh, hs, o.threads, &r) == 0) {
            double *v = malloc(sizeof(double) * (size_t)w * (size_t)h);
            if (v) {
                for (size_t i = 0; i < (size_t)w * (size_t)h; i++)
                    v[i] = r.img->rgb[i * 3];
                image_t *hm = image_heatmap(v, w, h);
                if (hm && image_write_png(hm, heat, 8, err, sizeof err) == 0)
                    printf("wrote %s (samples per pixel, whitted t=0.05 d=3)\n", heat);
                image_destroy(&hm);
                free(v);
            }
            image_destroy(&r.img);
        }
    }
    /* plot with gnuplot when it is installed */
    if (plot && *plot && csv && *csv) {
        char cmd[2048];
        snprintf(cmd, sizeof cmd,
                 "command -v gnuplot >/dev/null 2>&1 && gnuplot -e \"set terminal pngcairo size "
                 "900,600 noenhanced; set output '%s'; set datafile separator ','; set key "
                 "autotitle columnhead; set logscale xy; set xlabel 'render time (s)'; set "
                 "ylabel 'RMSE vs reference'; set grid; plot for [k in 'whitted grid depth "
                 "cutoff texture accel'] '%s' using (strcol(1) eq k ? column(3) : 1/0):(column(9) "
                 "> 0 ? column(9) : 1e-6) with linespoints title k\"",
                 plot, csv);
        if (system(cmd) == 0)
            printf("wrote %s\n", plot);
        else
            printf("gnuplot not installed (apt-get install gnuplot-nox): no plot\n");
    }
    if (md && *md) {
        FILE *mf = fopen(md, "w");
        if (mf) {
            fprintf(mf, "Reference: uniform 16x16 supersampling, depth 16, no cut-off: %.3f s, "
                        "%dx%d.\n\n%s",
                    ref.render_s, w, h, mdtab);
            fclose(mf);
            printf("wrote %s\n", md);
        }
    }
    for (int k = 0; k < 4; k++)
        accel_destroy(&by_accel[k]);
    image_destroy(&ref.img);
    accel_destroy(&bvh);
    scene_destroy(&s);
    return 0;
}

int cmd_bench(int argc, char **argv)
{
    if (argc >= 2 && strcmp(argv[1], "extents") == 0)
        return bench_extents(argc - 1, argv + 1);
    if (argc >= 2 && strcmp(argv[1], "accuracy") == 0)
        return bench_accuracy(argc - 1, argv + 1);
    if (argc >= 2 && strcmp(argv[1], "rays") == 0)
        return bench_rays(argc - 1, argv + 1);
    fprintf(stderr, "usage: rayfarm bench extents [SCENE] [--size WxH] [--threads N] [--md FILE]\n"
                    "       rayfarm bench accuracy SCENE [--size WxH] [--threads N] [--csv F] "
                    "[--plot F.png] [--heatmap F.png] [--md F]\n"
                    "       rayfarm bench rays SCENE [--size WxH] [--reps N]\n");
    return 2;
}
