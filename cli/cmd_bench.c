/*
 * cmd_bench.c - measurements that show what accuracy and bounds cost.
 *
 *   rayfarm bench extents [SCENE] [--size WxH] [--threads N] [--markdown FILE]
 *       the bounding-volume table of the student ray tracer rayfarm grew
 *       from, reproduced: the same image with every
 *       acceleration scheme, time, time relative to none, tests per ray.
 *   rayfarm bench accuracy SCENE... [--size WxH] [--threads N] [--reps N]
 *                          [--csv FILE] [--markdown FILE] [--plot FILE.png]
 *                          [--heatmap FILE.png]
 *       per scene, a reference render, then a ladder of settings with time,
 *       rays, samples per pixel, RMSE and PSNR against the reference, and
 *       the anti-aliasing schemes compared at equal error and equal time.
 *   rayfarm bench rays SCENE [--size WxH] [--reps N]   (cli/bench_rays.c)
 *       primary-ray throughput of the native BVH beside Embree's.
 * Tables go to standard output; a file is written only where an option
 * names one. Timings are printed, never asserted.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "accel/accel.h"
#include "base/fileio.h"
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

/* Renders s with resolved settings rs, timed; 0 / -1. */
static int bench_render_resolved(const scene_t *s, const accel_t *a, const render_settings_t *rs,
                                 int threads, run_t *out)
{
    memset(out, 0, sizeof *out);
    out->img = image_new(rs->width, rs->height);
    if (!out->img)
        return -1;
    double t0 = stats_now();
    int rc = render_image(s, a, rs, threads, 0, out->img->rgb, &out->c, NULL, NULL);
    out->render_s = stats_now() - t0;
    return rc;
}

/* Resolves rs for s; 0, or -1 with the reason on stderr. */
static int bench_resolve(render_settings_t *rs, const scene_t *s)
{
    char err[256];
    if (render_settings_resolve(rs, s, err, sizeof err) == 0)
        return 0;
    fprintf(stderr, "rayfarm bench: %s\n", err);
    return -1;
}

/* Renders s with rs (resolved here); 0 / -1. */
static int bench_render(const scene_t *s, const accel_t *a, render_settings_t rs, int threads,
                        run_t *out)
{
    memset(out, 0, sizeof *out);
    if (bench_resolve(&rs, s))
        return -1;
    return bench_render_resolved(s, a, &rs, threads, out);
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
    const char *md = NULL;
    const char *scene = "scenes/seed.json";
    for (int i = 1; i < argc; i++) {
        if ((strcmp(argv[i], "--markdown") == 0 || strcmp(argv[i], "--md") == 0) &&
            i + 1 < argc) {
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
            "`%s` at %dx%d with every scheme in one run (%d thread); `--markdown FILE`\n"
            "writes this file.\n"
            "rayfarm's seed scene also has a mirror sphere, a textured sphere and a floor\n"
            "plane (never bounded: planes are tested apart in every scheme), so compare\n"
            "the ratios, not the absolute times.\n\n"
            "%s\n"
            "Images identical across schemes, bit for bit: **%s**. BVH speed-up over no\n"
            "bounds: **%.0fx**. \"Tests per ray\" counts bounding-volume tests plus primitive\n"
            "intersection tests, over all rays (eye, shadow, reflected, refracted).\n\n"
            "Regenerate with `bin/rayfarm bench extents --markdown docs/bounding-volumes.md`\n"
            "(measured on %s, %d cores).\n",
            scene, o.rs.width, o.rs.height, o.threads, table, identical ? "yes" : "no",
            runs[0].render_s / runs[3].render_s, host, render_ncpus());
        char err[512];
        if (dn > 0 && fileio_write_atomic(md, doc, (size_t)dn, 0644, err, sizeof err))
            fprintf(stderr, "rayfarm bench: %s\n", err);
        else
            printf("wrote %s\n", md);
    }
    for (int k = 0; k < 4; k++)
        image_destroy(&runs[k].img);
    return identical ? 0 : 1;
}

/* ---- bench accuracy -------------------------------------------------------
 *
 * Per scene: a reference (grid 32x32, depth 16, no cut-off: finer than any
 * rung, and sharing no sample position with any grid of fewer than 32 per
 * side), then a ladder of settings, each timed as the median of --reps
 * whole renders taken in rounds over the ladder. The anti-aliasing schemes are then compared two ways: the time
 * each needs to reach 30, 35, 40 and 45 dB (equal error), and the PSNR each
 * reaches in the time of grid 2x2, 4x4 and 8x8 (equal time), both
 * interpolated on the scheme's own ladder: linear in dB against log time
 * between the two rungs around the target, on the rungs that beat every
 * faster rung of the scheme. */

#define BENCH_MAX_SCENES 8
#define BENCH_MAX_RUNGS 64
#define BENCH_HEAT_MAX 256 /* samples per pixel at the top of the heat map's scale */

typedef struct rung {
    const char *knob; /* which knob this row turns ("grid", "depth", ...) */
    char label[32];
    render_settings_t rs;
    enum accel_kind accel;
} rung_t;

typedef struct rung_result {
    int ok;
    double t, tmin, tmax; /* median, fastest and slowest render, seconds */
    double spp, rmse, psnr;
    counters_t c;
} rung_result_t;

/* The anti-aliasing schemes the equal-error and equal-time views compare,
 * by knob name. */
static const char *const aa_schemes[] = {"whitted", "grid", "adaptive"};
enum { NSCHEMES = 3 };
static const double targets_db[] = {30, 35, 40, 45};
enum { NTARGETS = 4 };
static const int budget_grids[] = {2, 4, 8}; /* equal time: the time of these grids */
enum { NBUDGETS = 3 };


/* The ladder of scene settings base; returns the number of rungs. */
static int ladder_of(const render_settings_t *base, rung_t *r)
{
    int n = 0;
#define RUNG(k, mod, ...)                                                                        \
    do {                                                                                         \
        rung_t *r_ = &r[n++];                                                                    \
        r_->knob = k;                                                                            \
        snprintf(r_->label, sizeof r_->label, __VA_ARGS__);                                      \
        r_->rs = *base;                                                                          \
        r_->accel = ACCEL_BVH;                                                                   \
        render_settings_t *rs = &r_->rs;                                                         \
        (void)rs;                                                                                \
        mod;                                                                                     \
    } while (0)
    /* Whitted's corners (aa none is its depth 0) */
    static const struct { double t; int d; } wh[] = {
        {0.2, 1}, {0.1, 2}, {0.05, 3}, {0.02, 4}, {0.01, 5}};
    RUNG("whitted", rs->aa = AA_NONE, "aa none");
    for (size_t i = 0; i < sizeof wh / sizeof wh[0]; i++)
        RUNG("whitted", (rs->aa = AA_WHITTED, rs->aa_threshold = wh[i].t, rs->aa_depth = wh[i].d),
             "whitted t=%g d=%d", wh[i].t, wh[i].d);
    static const int grids[] = {1, 2, 3, 4, 6, 8, 12, 16};
    for (size_t i = 0; i < sizeof grids / sizeof grids[0]; i++)
        RUNG("grid", (rs->aa = AA_GRID, rs->aa_grid = grids[i]), "grid %dx%d", grids[i],
             grids[i]);
    static const double tols[] = {1,    0.3,  0.2,  0.1,   0.07, 0.05, 0.04,
                                  0.03, 0.02, 0.015, 0.01, 0.007, 0.005};
    for (size_t i = 0; i < sizeof tols / sizeof tols[0]; i++)
        RUNG("adaptive", (rs->aa = AA_ADAPTIVE, rs->aa_tolerance = tols[i]), "adaptive %g",
             tols[i]);
    /* trace depth, cut-off and texture filter at grid 4x4, so that
     * aliasing does not hide their error */
    for (int d = 1; d <= 8; d++)
        RUNG("depth", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = d), "depth %d", d);
    static const double cuts[] = {0.2, 0.05, 0.01, 0.001};
    for (size_t i = 0; i < sizeof cuts / sizeof cuts[0]; i++)
        RUNG("cutoff",
             (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = 8, rs->cutoff = cuts[i]),
             "cutoff %g", cuts[i]);
    RUNG("cutoff", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->max_depth = 8), "cutoff off");
    RUNG("texture", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->tex_filter = 1), "nearest");
    RUNG("texture", (rs->aa = AA_GRID, rs->aa_grid = 4, rs->tex_filter = 0), "bilinear");
    /* bounding scheme: same image, different time (aa none) */
    static const enum accel_kind kinds[] = {ACCEL_NONE, ACCEL_SPHERE, ACCEL_SPHERES, ACCEL_BVH};
    for (size_t i = 0; i < sizeof kinds / sizeof kinds[0]; i++)
        RUNG("accel", (rs->aa = AA_NONE, r_->accel = kinds[i]), "accel %s",
             accel_kind_name(kinds[i]));
#undef RUNG
    return n;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* The median of t[0..n) (n at most 16) into *med, its extremes into *lo
 * and *hi. */
static void median_of(const double *t, int n, double *med, double *lo, double *hi)
{
    double ts[16];
    memcpy(ts, t, sizeof(double) * (size_t)n);
    qsort(ts, (size_t)n, sizeof ts[0], cmp_double);
    *med = n % 2 ? ts[n / 2] : 0.5 * (ts[n / 2 - 1] + ts[n / 2]);
    *lo = ts[0];
    *hi = ts[n - 1];
}

/* The reference of scene s: a uniform 32x32 grid (beyond the 16 a user
 * may ask for, so it is set after the settings are resolved), depth 16,
 * no cut-off. 0 / -1. */
static int bench_reference(const scene_t *s, const accel_t *a, const render_settings_t *base,
                           int threads, run_t *out)
{
    render_settings_t rs = *base;
    rs.aa = AA_GRID;
    rs.aa_grid = 16;
    rs.max_depth = 16;
    rs.cutoff = 0;
    memset(out, 0, sizeof *out);
    if (bench_resolve(&rs, s))
        return -1;
    rs.aa_grid = 32;
    return bench_render_resolved(s, a, &rs, threads, out);
}

/* The 1-, 5- and 15-minute load averages of the machine, or "unknown". */
static void load_average(char *buf, size_t n)
{
    snprintf(buf, n, "unknown");
    FILE *f = fopen("/proc/loadavg", "r");
    if (!f)
        return;
    char a[16], b[16], c[16];
    if (fscanf(f, "%15s %15s %15s", a, b, c) == 3)
        snprintf(buf, n, "%s %s %s", a, b, c);
    fclose(f);
}

/* CPU seconds the whole machine has spent busy (every CPU, from
 * /proc/stat), or -1 when unknown. */
static double machine_busy_s(void)
{
    FILE *f = fopen("/proc/stat", "r");
    if (!f)
        return -1;
    unsigned long long v[8] = {0};
    int n = fscanf(f, "cpu %llu %llu %llu %llu %llu %llu %llu %llu", &v[0], &v[1], &v[2], &v[3],
                   &v[4], &v[5], &v[6], &v[7]);
    fclose(f);
    long hz = sysconf(_SC_CLK_TCK);
    if (n < 4 || hz <= 0)
        return -1;
    /* user, nice, system, (idle, iowait), irq, softirq, steal */
    unsigned long long busy = v[0] + v[1] + v[2] + v[5] + v[6] + v[7];
    return (double)busy / (double)hz;
}

/* CPU seconds this process has used. */
static double own_cpu_s(void)
{
    struct timespec t;
    if (clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t) != 0)
        return 0;
    return (double)t.tv_sec + t.tv_nsec * 1e-9;
}

/* ---- the schemes' curves ----------------------------------------------- */

typedef struct pt {
    double t, db;
} pt_t;

static int cmp_pt(const void *a, const void *b)
{
    const pt_t *p = a, *q = b;
    return p->t < q->t ? -1 : p->t > q->t ? 1 : (p->db > q->db) - (p->db < q->db);
}

/* The rungs of knob that beat every faster rung of it, fastest first. */
static int envelope(const rung_t *r, const rung_result_t *res, int n, const char *knob,
                    pt_t *env)
{
    pt_t all[BENCH_MAX_RUNGS];
    int m = 0, k = 0;
    for (int i = 0; i < n; i++)
        if (res[i].ok && strcmp(r[i].knob, knob) == 0 && isfinite(res[i].psnr))
            all[m++] = (pt_t){res[i].t, res[i].psnr};
    qsort(all, (size_t)m, sizeof all[0], cmp_pt);
    for (int i = 0; i < m; i++)
        if (k == 0 || all[i].db > env[k - 1].db)
            env[k++] = all[i];
    return k;
}

enum reach {
    REACH_AT,    /* interpolated between two rungs */
    REACH_FIRST, /* the fastest rung is already there (at most its time; at least its dB) */
    REACH_NEVER  /* beyond the ladder */
};

/* Time to reach db on env. */
static enum reach time_to(const pt_t *env, int n, double db, double *t)
{
    if (n == 0)
        return REACH_NEVER;
    if (env[0].db >= db) {
        *t = env[0].t;
        return REACH_FIRST;
    }
    for (int i = 1; i < n; i++)
        if (env[i].db >= db) {
            double f = (db - env[i - 1].db) / (env[i].db - env[i - 1].db);
            *t = exp(log(env[i - 1].t) + f * (log(env[i].t) - log(env[i - 1].t)));
            return REACH_AT;
        }
    return REACH_NEVER;
}

/* dB reached in time t on env: REACH_NEVER when t is below the fastest
 * rung, REACH_FIRST (*db = the last rung's, a lower bound) beyond the
 * slowest. */
static enum reach db_at(const pt_t *env, int n, double t, double *db)
{
    if (n == 0 || t < env[0].t)
        return REACH_NEVER;
    for (int i = 1; i < n; i++)
        if (env[i].t >= t) {
            double f = (log(t) - log(env[i - 1].t)) / (log(env[i].t) - log(env[i - 1].t));
            *db = env[i - 1].db + f * (env[i].db - env[i - 1].db);
            return REACH_AT;
        }
    *db = env[n - 1].db;
    return t == env[n - 1].t ? REACH_AT : REACH_FIRST;
}

/* A cell of the equal-error table: "0.034", "<=0.008" or "-". */
static void fmt_time(char *buf, size_t n, enum reach k, double t)
{
    if (k == REACH_NEVER)
        snprintf(buf, n, "-");
    else
        snprintf(buf, n, "%s%.4f", k == REACH_FIRST ? "<=" : "", t);
}

/* adaptive / grid: "0.61", "<=0.61" (the adaptive sampler's fastest rung
 * is already there), "<0.61" (the grid never gets there: its slowest rung
 * stands in) or "-". */
static void fmt_ratio(char *buf, size_t n, enum reach ka, double ta, enum reach kg, double tg,
                      const pt_t *genv, int gn)
{
    if (ka == REACH_NEVER)
        snprintf(buf, n, "-");
    else if (kg == REACH_NEVER && gn > 0)
        snprintf(buf, n, "<%.2f", ta / genv[gn - 1].t);
    else if (kg == REACH_NEVER || kg == REACH_FIRST)
        snprintf(buf, n, "-");
    else
        snprintf(buf, n, "%s%.2f", ka == REACH_FIRST ? "<=" : "", ta / tg);
}

/* One row of a comparison table: to standard output in columns (the
 * first w0 wide, the others w), and to md as a Markdown row when md is
 * set. */
static void table_row(FILE *md, int w0, int w, const char *first, const char *const *cells,
                      int n)
{
    printf("  %-*s", w0, first);
    for (int i = 0; i < n; i++)
        printf(" %*s", w, cells[i]);
    printf("\n");
    if (md) {
        fprintf(md, "| %s |", first);
        for (int i = 0; i < n; i++)
            fprintf(md, " %s |", cells[i]);
        fprintf(md, "\n");
    }
}

/* A table's title and header row (in md, the rule under it: the first
 * column to the left, the numbers to the right). */
static void table_head(FILE *md, const char *title, int w0, int w, const char *first,
                       const char *const *cols, int n)
{
    printf("%s\n", title);
    if (md)
        fprintf(md, "%s\n\n", title);
    table_row(md, w0, w, first, cols, n);
    if (md) {
        fprintf(md, "|---|");
        for (int i = 0; i < n; i++)
            fprintf(md, "---:|");
        fprintf(md, "\n");
    }
}

/* Prints (and writes to md) the equal-error and equal-time tables. */
static void compare_schemes(const rung_t *r, const rung_result_t *res, int n, FILE *md)
{
    pt_t env[NSCHEMES][BENCH_MAX_RUNGS];
    int ne[NSCHEMES];
    for (int k = 0; k < NSCHEMES; k++)
        ne[k] = envelope(r, res, n, aa_schemes[k], env[k]);
    enum { GRID = 1, ADAPTIVE = 2 };
    char cell[NSCHEMES + 1][NTARGETS][24];
    for (int d = 0; d < NTARGETS; d++) {
        double t[NSCHEMES] = {0};
        enum reach kk[NSCHEMES];
        for (int k = 0; k < NSCHEMES; k++) {
            kk[k] = time_to(env[k], ne[k], targets_db[d], &t[k]);
            fmt_time(cell[k][d], sizeof cell[k][d], kk[k], t[k]);
        }
        fmt_ratio(cell[NSCHEMES][d], sizeof cell[NSCHEMES][d], kk[ADAPTIVE], t[ADAPTIVE],
                  kk[GRID], t[GRID], env[GRID], ne[GRID]);
    }
    char head[NTARGETS][16];
    const char *cols[NTARGETS];
    for (int d = 0; d < NTARGETS; d++) {
        snprintf(head[d], sizeof head[d], "%.0f dB", targets_db[d]);
        cols[d] = head[d];
    }
    table_head(md, "Equal error: seconds to reach each PSNR (interpolated on each scheme's ladder)",
               18, 11, "scheme", cols, NTARGETS);
    for (int k = 0; k <= NSCHEMES; k++) {
        for (int d = 0; d < NTARGETS; d++)
            cols[d] = cell[k][d];
        table_row(md, 18, 11, k < NSCHEMES ? aa_schemes[k] : "adaptive / grid", cols, NTARGETS);
    }
    /* equal time: the budgets are the grid's own rungs */
    if (md)
        fprintf(md, "\n");
    table_head(md, "Equal time: PSNR (dB) reached in the time a grid takes", 30, 10, "budget",
               aa_schemes, NSCHEMES);
    for (int b = 0; b < NBUDGETS; b++)
        for (int i = 0; i < n; i++) {
            if (!res[i].ok || strcmp(r[i].knob, "grid") != 0 || r[i].rs.aa_grid != budget_grids[b])
                continue;
            char name[48], c[NSCHEMES][24];
            const char *cp[NSCHEMES];
            snprintf(name, sizeof name, "time of grid %dx%d (%.4f s)", budget_grids[b],
                     budget_grids[b], res[i].t);
            for (int k = 0; k < NSCHEMES; k++) {
                double db = 0;
                enum reach kk = db_at(env[k], ne[k], res[i].t, &db);
                if (kk == REACH_NEVER)
                    snprintf(c[k], sizeof c[k], "-");
                else
                    snprintf(c[k], sizeof c[k], "%s%.2f", kk == REACH_FIRST ? ">=" : "", db);
                cp[k] = c[k];
            }
            table_row(md, 30, 10, name, cp, NSCHEMES);
        }
    if (md)
        fprintf(md, "\n");
}

/* ---- one scene ------------------------------------------------------------ */

typedef struct bench_acc {
    int threads, reps;
    FILE *csv, *md;
    int w, h;                             /* the size every scene is rendered at */
    double *heat[2][BENCH_MAX_SCENES];    /* samples per pixel: Whitted, adaptive */
    const char *names[BENCH_MAX_SCENES];  /* scene file names, for the plot */
    double tolerance;                     /* of the adaptive heat map: the default */
} bench_acc_t;

/* Samples per pixel of rs into a new array (NULL on failure). */
static double *samples_map(const scene_t *s, const accel_t *a, render_settings_t rs, int threads)
{
    rs.debug = DEBUG_SAMPLES;
    run_t r;
    if (bench_render(s, a, rs, threads, &r)) {
        image_destroy(&r.img);
        return NULL;
    }
    size_t n = (size_t)r.img->w * (size_t)r.img->h;
    double *v = malloc(sizeof(double) * n);
    for (size_t i = 0; v && i < n; i++)
        v[i] = r.img->rgb[i * 3];
    image_destroy(&r.img);
    return v;
}

static int accuracy_scene(const char *path, int index, const render_opts_t *o, bench_acc_t *bx)
{
    char err[1024], load0[64], load1[64];
    render_times_t t = {0};
    assets_t assets;
    accel_t *bvh = NULL;
    scene_t *s = render_opts_load_scene(path, ACCEL_BVH, &bvh, 0, &assets, &t, err, sizeof err);
    assets_release(&assets);
    if (!s) {
        fprintf(stderr, "rayfarm bench: %s\n", err);
        return -1;
    }
    const char *name = strrchr(path, '/') ? strrchr(path, '/') + 1 : path;
    rung_t *ladder = malloc(sizeof *ladder * BENCH_MAX_RUNGS);
    rung_result_t *res = calloc(BENCH_MAX_RUNGS, sizeof *res);
    if (!ladder || !res) {
        free(ladder);
        free(res);
        accel_destroy(&bvh);
        scene_destroy(&s);
        return -1;
    }
    render_settings_t base = o->rs;
    base.max_depth = 5;
    int n = ladder_of(&base, ladder);

    load_average(load0, sizeof load0);
    double busy0 = machine_busy_s(), own0 = own_cpu_s(), wall0 = stats_now();
    run_t ref;
    fprintf(stderr, "%s: rendering the reference (grid 32x32, depth 16)...\n", name);
    int rc = bench_reference(s, bvh, &base, bx->threads, &ref);
    double ref_s = ref.render_s;
    if (rc) {
        image_destroy(&ref.img);
        free(ladder);
        free(res);
        accel_destroy(&bvh);
        scene_destroy(&s);
        return -1;
    }
    int w = ref.img->w, h = ref.img->h;
    printf("\n== %s at %dx%d, %d thread(s), median of %d rounds; reference grid 32x32 depth 16 "
           "in %.2f s\n",
           path, w, h, bx->threads ? bx->threads : render_ncpus(), bx->reps, ref_s);
    printf("%-8s %-20s %9s %10s %10s %10s %10s %8s %9s %7s\n", "knob", "setting", "time_s",
           "primary", "shadow", "reflected", "refracted", "spp", "rmse", "psnr");
    if (bx->md)
        fprintf(bx->md,
                "### %s\n\n%dx%d, %d thread(s), median of %d rounds over the ladder; reference: "
                "grid 32x32, "
                "depth 16, no cut-off (%.2f s).\n\n"
                "| knob | setting | time (s) | primary | shadow | reflected | refracted | "
                "samples/px | RMSE | PSNR (dB) |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
                path, w, h, bx->threads ? bx->threads : render_ncpus(), bx->reps, ref_s);
    /* Round after round over the whole ladder, so that a burst of load on a
     * shared machine lands on one render of many rungs, not on every render
     * of a few: the image and counters of the first round, the median time
     * of all. */
    accel_t *by_accel[4] = {NULL, NULL, NULL, NULL};
    double(*times)[16] = calloc((size_t)n, sizeof *times);
    for (int round = 0; times && round < bx->reps; round++) {
        fprintf(stderr, "%s: round %d of %d\n", name, round + 1, bx->reps);
        for (int i = 0; i < n; i++) {
            const accel_t *ai = bvh;
            if (ladder[i].accel != ACCEL_BVH) {
                int k = (int)ladder[i].accel;
                if (!by_accel[k])
                    by_accel[k] = accel_build(s, ladder[i].accel, err, sizeof err);
                if (!by_accel[k])
                    continue;
                ai = by_accel[k];
            }
            run_t r;
            rung_result_t *q = &res[i];
            if (bench_render(s, ai, ladder[i].rs, bx->threads, &r) == 0 &&
                (round == 0 || q->ok)) {
                times[i][round] = r.render_s;
                if (round == 0) {
                    q->ok = 1;
                    q->c = r.c;
                    q->rmse = rmse(r.img, ref.img);
                    q->psnr = psnr(q->rmse);
                    q->spp = (double)r.c.samples / ((double)w * h);
                }
            } else {
                q->ok = 0;
            }
            image_destroy(&r.img);
        }
    }
    for (int i = 0; times && i < n; i++) {
        rung_result_t *q = &res[i];
        if (!q->ok)
            continue;
        median_of(times[i], bx->reps, &q->t, &q->tmin, &q->tmax);
        printf("%-8s %-20s %9.4f %10llu %10llu %10llu %10llu %8.2f %9.5f %7.2f\n",
               ladder[i].knob, ladder[i].label, q->t, (unsigned long long)q->c.primary,
               (unsigned long long)q->c.shadow, (unsigned long long)q->c.reflected,
               (unsigned long long)q->c.refracted, q->spp, q->rmse, q->psnr);
        if (bx->csv)
            fprintf(bx->csv, "%s,%s,%s,%.4f,%.4f,%.4f,%llu,%llu,%llu,%llu,%.3f,%.6f,%.3f\n",
                    name, ladder[i].knob, ladder[i].label, q->t, q->tmin, q->tmax,
                    (unsigned long long)q->c.primary, (unsigned long long)q->c.shadow,
                    (unsigned long long)q->c.reflected, (unsigned long long)q->c.refracted,
                    q->spp, q->rmse, q->psnr);
        if (bx->md)
            fprintf(bx->md, "| %s | %s | %.4f | %llu | %llu | %llu | %llu | %.2f | %.5f | %.2f |\n",
                    ladder[i].knob, ladder[i].label, q->t, (unsigned long long)q->c.primary,
                    (unsigned long long)q->c.shadow, (unsigned long long)q->c.reflected,
                    (unsigned long long)q->c.refracted, q->spp, q->rmse, q->psnr);
    }
    free(times);
    for (int k = 0; k < 4; k++)
        accel_destroy(&by_accel[k]);
    load_average(load1, sizeof load1);
    /* what other processes took of the machine meanwhile: a fairer
     * measure of the load than its average, which counts waiting for I/O */
    char others[96] = "unknown";
    double busy1 = machine_busy_s(), wall = stats_now() - wall0;
    if (busy0 >= 0 && busy1 >= 0 && wall > 0)
        snprintf(others, sizeof others, "%.2f of the %d CPUs",
                 fmax(0, busy1 - busy0 - (own_cpu_s() - own0)) / wall, render_ncpus());
    printf("load average (1, 5, 15 min): %s before, %s after; other processes used %s\n",
           load0, load1, others);
    if (bx->md)
        fprintf(bx->md,
                "\nLoad average (1, 5, 15 min): %s before, %s after; other processes used %s "
                "meanwhile.\n\n",
                load0, load1, others);
    compare_schemes(ladder, res, n, bx->md);

    if (index < BENCH_MAX_SCENES) {
        render_settings_t hw = base, ha = base;
        hw.aa = AA_WHITTED;
        hw.aa_threshold = 0.05;
        hw.aa_depth = 3;
        ha.aa = AA_ADAPTIVE;
        ha.aa_tolerance = bx->tolerance;
        bx->heat[0][index] = samples_map(s, bvh, hw, bx->threads);
        bx->heat[1][index] = samples_map(s, bvh, ha, bx->threads);
        bx->names[index] = name;
    }
    bx->w = w;
    bx->h = h;
    image_destroy(&ref.img);
    free(ladder);
    free(res);
    accel_destroy(&bvh);
    scene_destroy(&s);
    return 0;
}

/* The samples-per-pixel maps of every scene side by side, Whitted's above
 * the adaptive sampler's, each pixel drawn 2x2, on one log2 scale (black =
 * 1, white = BENCH_HEAT_MAX). */
static void write_heatmap(const bench_acc_t *bx, int nscenes, const char *path)
{
    const int gap = 4, z = 2, w = bx->w * z, h = bx->h * z;
    int cw = nscenes * w + (nscenes - 1) * gap, ch = 2 * (h + gap) + 8;
    double *v = calloc((size_t)cw * (size_t)ch, sizeof(double));
    if (!v)
        return;
    /* a scale bar under the maps: 1 at the left to BENCH_HEAT_MAX at the right */
    for (int y = 2 * (h + gap); y < ch; y++)
        for (int x = 0; x < cw; x++)
            v[(size_t)y * cw + (size_t)x] = log2(BENCH_HEAT_MAX) * x / (cw > 1 ? cw - 1 : 1);
    for (int row = 0; row < 2; row++)
        for (int k = 0; k < nscenes; k++) {
            const double *m = bx->heat[row][k];
            for (int y = 0; m && y < h; y++)
                for (int x = 0; x < w; x++) {
                    double spp = m[(size_t)(y / z) * bx->w + (size_t)(x / z)];
                    v[(size_t)(row * (h + gap) + y) * cw + (size_t)(k * (w + gap) + x)] =
                        spp > 1 ? log2(spp) : 0;
                }
        }
    char err[512];
    image_t *img = image_heatmap(v, cw, ch);
    if (img && image_write_png(img, path, 8, err, sizeof err) == 0)
        printf("wrote %s (samples per pixel, log scale 1..%d, bar below; top: whitted t=0.05 "
               "d=3, bottom: adaptive %g)\n",
               path, BENCH_HEAT_MAX, bx->tolerance);
    else
        fprintf(stderr, "rayfarm bench: %s: cannot write the heat map\n", path);
    image_destroy(&img);
    free(v);
}

/* PSNR against time of the three schemes, one panel per scene (gnuplot). */
static void write_plot(const char *csv, const bench_acc_t *bx, int nscenes, const char *path)
{
    char names[512] = "";
    size_t k = 0;
    for (int i = 0; i < nscenes && i < BENCH_MAX_SCENES; i++)
        k += (size_t)snprintf(names + k, sizeof names - k, "%s%s", i ? " " : "", bx->names[i]);
    char cmd[4096];
    snprintf(cmd, sizeof cmd,
             "command -v gnuplot >/dev/null 2>&1 && gnuplot -e \"set terminal pngcairo size "
             "%d,480 noenhanced; set output '%s'; set datafile separator ','; "
             "set multiplot layout 1,%d; set logscale x; set xlabel 'render time (s)'; "
             "set ylabel 'PSNR (dB)'; set grid; set key bottom right; set yrange [20:55]; "
             "do for [s in '%s'] { set title s; "
             "plot for [t in '30 35 40 45'] t+0 with lines lc rgb 'gray' dt 2 notitle, "
             "for [k in 'whitted grid adaptive'] '%s' using "
             "((strcol(1) eq s && strcol(2) eq k) ? column(4) : 1/0):13 "
             "with linespoints title k }; unset multiplot\"",
             420 * nscenes, path, nscenes, names, csv);
    if (system(cmd) == 0)
        printf("wrote %s\n", path);
    else
        printf("gnuplot not installed (apt-get install gnuplot-nox): no plot\n");
}

static int bench_accuracy(int argc, char **argv)
{
    render_opts_t o;
    render_opts_default(&o);
    o.rs.width = 160;
    o.rs.height = 120;
    const char *scenes[BENCH_MAX_SCENES];
    int nscenes = 0, reps = 3;
    const char *csv = NULL, *plot = NULL, *heat = NULL, *md = NULL;
    for (int i = 1; i < argc; i++) {
        const char **dst = NULL;
        if (strcmp(argv[i], "--csv") == 0)
            dst = &csv;
        else if (strcmp(argv[i], "--plot") == 0)
            dst = &plot;
        else if (strcmp(argv[i], "--heatmap") == 0)
            dst = &heat;
        else if (strcmp(argv[i], "--markdown") == 0 || strcmp(argv[i], "--md") == 0)
            dst = &md;
        if (dst && i + 1 < argc) {
            *dst = argv[++i];
            continue;
        }
        if (strcmp(argv[i], "--reps") == 0 && i + 1 < argc) {
            reps = atoi(argv[++i]);
            if (reps < 1 || reps > 16) {
                fprintf(stderr, "rayfarm bench: --reps: expected 1..16\n");
                return 2;
            }
            continue;
        }
        int r = parse_common(argc, argv, &i, &o);
        if (r < 0)
            return 2;
        if (r == 1)
            continue;
        if (argv[i][0] == '-' || nscenes == BENCH_MAX_SCENES) {
            fprintf(stderr, "rayfarm bench: %s: %s\n", argv[i],
                    argv[i][0] == '-' ? "unknown option" : "too many scenes");
            return 2;
        }
        scenes[nscenes++] = argv[i];
    }
    if (nscenes == 0) {
        fprintf(stderr, "usage: rayfarm bench accuracy SCENE... [--size WxH] [--threads N] "
                        "[--reps N] [--csv F] [--markdown F] [--plot F.png] [--heatmap F.png]\n");
        return 2;
    }
    bench_acc_t bx;
    memset(&bx, 0, sizeof bx);
    bx.threads = o.threads;
    bx.reps = reps;
    render_settings_t defaults;
    render_settings_default(&defaults);
    bx.tolerance = defaults.aa_tolerance;
    /* the plot reads the CSV: a temporary one when none is asked for */
    char tmp[] = "/tmp/rayfarm-accuracy-XXXXXX";
    const char *csv_path = csv;
    if (csv) {
        bx.csv = fopen(csv, "w");
        if (!bx.csv) {
            fprintf(stderr, "rayfarm bench: %s: cannot write\n", csv);
            return 1;
        }
    } else if (plot) {
        int fd = mkstemp(tmp);
        bx.csv = fd >= 0 ? fdopen(fd, "w") : NULL;
        csv_path = tmp;
        if (!bx.csv) {
            fprintf(stderr, "rayfarm bench: no temporary file for the plot\n");
            return 1;
        }
    }
    if (bx.csv)
        fprintf(bx.csv, "scene,knob,setting,time_s,time_min_s,time_max_s,primary,shadow,"
                        "reflected,refracted,samples_per_pixel,rmse,psnr_db\n");
    if (md && !(bx.md = fopen(md, "w"))) {
        fprintf(stderr, "rayfarm bench: %s: cannot write\n", md);
        if (bx.csv)
            fclose(bx.csv);
        return 1;
    }
    int rc = 0, done = 0;
    for (int i = 0; i < nscenes; i++) {
        if (accuracy_scene(scenes[i], i, &o, &bx) < 0)
            rc = 1;
        else
            done = i + 1;
    }
    if (bx.csv)
        fclose(bx.csv);
    if (bx.md) {
        fclose(bx.md);
        printf("wrote %s\n", md);
    }
    if (csv)
        printf("wrote %s\n", csv);
    if (heat && done == nscenes)
        write_heatmap(&bx, nscenes, heat);
    if (plot && done == nscenes)
        write_plot(csv_path, &bx, nscenes, plot);
    if (!csv && plot)
        unlink(tmp);
    for (int k = 0; k < BENCH_MAX_SCENES; k++) {
        free(bx.heat[0][k]);
        free(bx.heat[1][k]);
    }
    return rc;
}

int cmd_bench(int argc, char **argv)
{
    if (argc >= 2 && strcmp(argv[1], "extents") == 0)
        return bench_extents(argc - 1, argv + 1);
    if (argc >= 2 && strcmp(argv[1], "accuracy") == 0)
        return bench_accuracy(argc - 1, argv + 1);
    if (argc >= 2 && strcmp(argv[1], "rays") == 0)
        return bench_rays(argc - 1, argv + 1);
    fprintf(stderr, "usage: rayfarm bench extents [SCENE] [--size WxH] [--threads N] "
                    "[--markdown F]\n"
                    "       rayfarm bench accuracy SCENE... [--size WxH] [--threads N] [--reps N] "
                    "[--csv F] [--markdown F] [--plot F.png] [--heatmap F.png]\n"
                    "       rayfarm bench rays SCENE [--size WxH] [--reps N]\n");
    return 2;
}
