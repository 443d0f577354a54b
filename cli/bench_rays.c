/*
 * bench_rays.c - `rayfarm bench rays SCENE [--size WxH] [--reps N]`:
 * primary-ray throughput of the native BVH beside Embree's.
 *
 * One thread, closest hit only, one eye ray through every pixel centre
 * (the rays are made before the clock starts). The native BVH and, when
 * rayfarm is built with Embree, rtcIntersect1 (through --accel embree's
 * backend, so that both go through accel_closest() and its plane loop)
 * trace the same rays, alternately, REPS times (default 5); the best time
 * of each is kept (the machine may be shared). Prints M rays/s of each,
 * their ratio, and how often the two agree on the primitive hit; then
 * bare rtcIntersect1 calls on the same rays (converted beforehand, no
 * wrapper, no planes), Embree's best case, and the ratio to that.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "accel/accel.h"
#include "accel/bvh.h"
#include "base/opt.h"
#include "cli.h"
#include "render/render.h"
#include "render_opts.h"

/* Seconds to trace all n rays with a; hits counted in *nhit, hit
 * primitives written to prim (when not NULL). */
static double trace_all(const accel_t *a, const scene_t *s, const ray_t *rays, size_t n,
                        uint32_t *prim, uint64_t *nhit)
{
    uint64_t hits = 0;
    double t0 = stats_now();
    for (size_t i = 0; i < n; i++) {
        hit_t h;
        bool hit = accel_closest(a, s, &rays[i], &h, NULL);
        hits += hit;
        if (prim)
            prim[i] = h.prim;
    }
    double dt = stats_now() - t0;
    *nhit = hits;
    return dt;
}

int bench_rays(int argc, char **argv)
{
    render_opts_t o;
    render_opts_default(&o);
    o.rs.width = 1024;
    o.rs.height = 1024;
    int reps = 5;
    const char *scene = NULL;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--reps") == 0 && i + 1 < argc) {
            char err[256];
            if (opt_parse_int("--reps", argv[++i], 1, 1000, &reps, err, sizeof err) < 0) {
                fprintf(stderr, "rayfarm bench rays: %s\n", err);
                return 2;
            }
            continue;
        }
        int rc = render_opts_parse_one(&o, argc, argv, &i);
        if (rc < 0)
            return 2;
        if (rc == 0) {
            if (argv[i][0] == '-' || scene) {
                fprintf(stderr, "usage: rayfarm bench rays SCENE [--size WxH] [--reps N]\n");
                return 2;
            }
            scene = argv[i];
        }
    }
    if (!scene || reps < 1) {
        fprintf(stderr, "usage: rayfarm bench rays SCENE [--size WxH] [--reps N]\n");
        return 2;
    }
    char err[512];
    assets_t assets;
    render_times_t t;
    accel_t *bvh = NULL;
    scene_t *s = render_opts_load_scene(scene, ACCEL_BVH, &bvh, 0, &assets, &t, err, sizeof err);
    if (!s) {
        fprintf(stderr, "rayfarm bench rays: %s\n", err);
        assets_release(&assets);
        return 1;
    }
    render_settings_t rs = o.rs;
    if (render_settings_resolve(&rs, s, err, sizeof err)) {
        fprintf(stderr, "rayfarm bench rays: %s\n", err);
        accel_destroy(&bvh);
        scene_destroy(&s);
        assets_release(&assets);
        return 1;
    }
    int w = rs.width, hgt = rs.height;
    size_t n = (size_t)w * (size_t)hgt;
    ray_t *rays = malloc(n * sizeof *rays);
    uint32_t *pn = malloc(n * sizeof *pn), *pe = malloc(n * sizeof *pe);
    if (!rays || !pn || !pe) {
        fprintf(stderr, "rayfarm bench rays: out of memory\n");
        free(rays), free(pn), free(pe);
        accel_destroy(&bvh);
        scene_destroy(&s);
        assets_release(&assets);
        return 1;
    }
    for (int y = 0; y < hgt; y++)
        for (int x = 0; x < w; x++) {
            ray_t *r = &rays[(size_t)y * (size_t)w + (size_t)x];
            r->o = s->camera.eye;
            r->d = camera_dir(&s->camera, w, hgt, x + 0.5, y + 0.5);
            r->tmin = 0;
            r->tmax = INFINITY;
        }

    accel_t *emb = NULL;
    embree_accel_t *raw = NULL;
    char eerr[512] = "";
    double ebuild = 0;
    if (embree_available()) {
        double t0 = stats_now();
        emb = accel_build(s, ACCEL_EMBREE, eerr, sizeof eerr);
        ebuild = stats_now() - t0;
        if (emb)
            raw = embree_build(s, eerr, sizeof eerr);
    }
    const accel_info_t *ni = accel_info(bvh);
    uint32_t ntri = s->ntris;
    printf("bench rays %s: %dx%d primary rays, 1 thread, closest hit, best of %d\n", scene, w,
           hgt, reps);
    printf("  scene: %u triangles, %u spheres, %u cones, %u planes\n", ntri, s->nspheres,
           s->ncones, s->nplanes);

    double best_n = INFINITY, best_e = INFINITY, best_r = INFINITY;
    uint64_t hits_n = 0, hits_e = 0, hits_r = 0;
    for (int k = 0; k < reps; k++) {
        double dt = trace_all(bvh, s, rays, n, k == 0 ? pn : NULL, &hits_n);
        best_n = dt < best_n ? dt : best_n;
        if (emb) {
            dt = trace_all(emb, s, rays, n, k == 0 ? pe : NULL, &hits_e);
            best_e = dt < best_e ? dt : best_e;
        }
        if (raw) {
            dt = embree_trace_raw(raw, s, rays, n, &hits_r);
            if (dt > 0)
                best_r = dt < best_r ? dt : best_r;
        }
    }
    double mn = (double)n / best_n / 1e6;
    printf("  native bvh : %7.2f M rays/s  (%.3f s, %llu hits, build %.3f s, %.1f bytes/prim)\n",
           mn, best_n, (unsigned long long)hits_n, ni->build_s,
           (double)ni->bytes / (double)(s->nspheres + s->ncones + ntri + (ntri + s->nspheres + s->ncones == 0)));
    if (emb) {
        const accel_info_t *ei = accel_info(emb);
        uint64_t agree = 0;
        for (size_t i = 0; i < n; i++)
            agree += pn[i] == pe[i];
        double me = (double)n / best_e / 1e6;
        printf("  embree     : %7.2f M rays/s  (%.3f s, %llu hits, build %.3f s, %.1f bytes/prim)\n",
               me, best_e, (unsigned long long)hits_e, ebuild,
               (double)ei->bytes / (double)(s->nspheres + s->ncones + ntri + (ntri + s->nspheres + s->ncones == 0)));
        printf("  native / embree: %.2f   same primitive hit: %.4f%% of rays\n", mn / me,
               100.0 * (double)agree / (double)n);
        if (raw && isfinite(best_r)) {
            double mr = (double)n / best_r / 1e6;
            printf("  embree bare: %7.2f M rays/s  (%.3f s, %llu hits: rtcIntersect1 alone, no "
                   "planes, no hit record)\n",
                   mr, best_r, (unsigned long long)hits_r);
            printf("  native / embree bare: %.2f%s\n", mn / mr,
                   s->nplanes ? " (the bare loop leaves out the scene's planes)" : "");
        }
    } else {
        printf("  embree     : not available (%s)\n",
               eerr[0] ? eerr : "rayfarm built without Embree; install libembree-dev and rebuild");
    }
    accel_destroy(&emb);
    accel_destroy(&bvh);
    embree_destroy(&raw);
    free(rays);
    free(pn);
    free(pe);
    scene_destroy(&s);
    assets_release(&assets);
    return 0;
}
