/* report.c - stats JSON and summary line. See report.h. */
#include "render/report.h"

#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "accel/accel.h"
#include "base/array.h"
#include "base/fileio.h"

typedef struct buf {
    char *p;
    size_t len, cap;
    int oom;
} buf_t;

static void bprintf(buf_t *b, const char *fmt, ...)
{
    if (b->oom)
        return;
    for (;;) {
        va_list ap;
        va_start(ap, fmt);
        int n = vsnprintf(b->p ? b->p + b->len : NULL, b->p ? b->cap - b->len : 0, fmt, ap);
        va_end(ap);
        if (n < 0) {
            b->oom = 1;
            return;
        }
        if (b->p && b->len + (size_t)n < b->cap) {
            b->len += (size_t)n;
            return;
        }
        if (ARRAY_RESERVE(b->p, b->cap, b->len + (size_t)n + 1, 1024, ARRAY_NO_MAX) != 0) {
            b->oom = 1;
            return;
        }
    }
}

static double rays_per_s(const counters_t *c, const render_times_t *t)
{
    return t->render_s > 0 ? (double)counters_rays(c) / t->render_s : 0;
}

char *report_json(int w, int h, const counters_t *c, const render_times_t *t, const scene_t *s,
                  const accel_t *a)
{
    buf_t b = {0};
    bprintf(&b, "{\n  \"image\": {\"width\": %d, \"height\": %d},\n", w, h);
    bprintf(&b,
            "  \"rays\": {\"primary\": %llu, \"eye_hits\": %llu, \"shadow\": %llu, "
            "\"reflected\": %llu, \"refracted\": %llu, \"total\": %llu},\n",
            (unsigned long long)c->primary, (unsigned long long)c->eye_hits,
            (unsigned long long)c->shadow, (unsigned long long)c->reflected,
            (unsigned long long)c->refracted, (unsigned long long)counters_rays(c));
    bprintf(&b, "  \"samples\": %llu,\n", (unsigned long long)c->samples);
    bprintf(&b, "  \"time\": {\"load_s\": %.6f, \"build_s\": %.6f, \"render_s\": %.6f},\n",
            t->load_s, t->build_s, t->render_s);
    bprintf(&b, "  \"rays_per_s\": %.1f,\n", rays_per_s(c, t));
    bprintf(&b, "  \"counters\": {");
    uint64_t f[COUNTERS_NFIELDS];
    memcpy(f, c, sizeof f);
    for (size_t i = 0; i < COUNTERS_NFIELDS; i++)
        bprintf(&b, "%s\"%s\": %llu", i ? ", " : "", counters_names[i], (unsigned long long)f[i]);
    bprintf(&b, "},\n");
    if (a) {
        const accel_info_t *ai = accel_info(a);
        bprintf(&b,
                "  \"accel\": {\"kind\": \"%s\", \"build_s\": %.6f, \"nodes\": %llu, "
                "\"leaves\": %llu, \"depth\": %d, \"sah_cost\": %.4f, \"bytes\": %llu},\n",
                accel_kind_name(ai->kind), ai->build_s, (unsigned long long)ai->nodes,
                (unsigned long long)ai->leaves, ai->depth, ai->sah_cost,
                (unsigned long long)ai->bytes);
    }
    if (s) {
        bprintf(&b,
                "  \"scene\": {\"spheres\": %u, \"triangles\": %u, \"cones\": %u, \"planes\": %u, "
                "\"lights\": %u, \"vertices\": %u, \"bytes_per_triangle\": %.1f},\n",
                s->nspheres, s->ntris, s->ncones, s->nplanes, s->nlights, s->nverts,
                scene_bytes_per_tri(s));
        const effects_t *e = &s->effects;
        bprintf(&b,
                "  \"effects\": {\"shadows\": %s, \"reflection\": %s, \"refraction\": %s, "
                "\"textures\": %s, \"smooth\": %s, \"highlights\": %s},\n",
                e->shadows ? "true" : "false", e->reflection ? "true" : "false",
                e->refraction ? "true" : "false", e->textures ? "true" : "false",
                e->smooth ? "true" : "false", e->highlights ? "true" : "false");
    }
    bprintf(&b, "  \"peak_rss_bytes\": %llu\n}\n", (unsigned long long)stats_peak_rss());
    if (b.oom) {
        free(b.p);
        return NULL;
    }
    return b.p;
}

int report_write_json(const char *path, int w, int h, const counters_t *c,
                      const render_times_t *t, const scene_t *s, const accel_t *a, char *err,
                      size_t errlen)
{
    char *j = report_json(w, h, c, t, s, a);
    if (!j) {
        snprintf(err, errlen, "%s: out of memory", path);
        return -1;
    }
    int rc = fileio_write_atomic(path, j, strlen(j), 0644, err, errlen);
    free(j);
    return rc;
}

void report_line(FILE *f, int w, int h, const counters_t *c, const render_times_t *t)
{
    fprintf(f,
            "%dx%d: %llu rays (primary %llu, eye hits %llu, shadow %llu, reflected %llu, "
            "refracted %llu), %llu samples, %.3g Mrays/s; load %.3f s, build %.3f s, "
            "render %.3f s\n",
            w, h, (unsigned long long)counters_rays(c), (unsigned long long)c->primary,
            (unsigned long long)c->eye_hits, (unsigned long long)c->shadow,
            (unsigned long long)c->reflected, (unsigned long long)c->refracted,
            (unsigned long long)c->samples, rays_per_s(c, t) / 1e6, t->load_s, t->build_s,
            t->render_s);
}
