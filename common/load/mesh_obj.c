/*
 * mesh_obj.c - Wavefront OBJ import (v, vt, vn, f) into a scene.
 *
 * One pass over the text, line by line. Positions, texture coordinates and
 * normals are collected as they come; each face vertex (v, vt, vn triple)
 * becomes one scene vertex, shared by every face that names the same
 * triple (a hash map from triple to scene vertex), so a smooth mesh costs
 * one vertex per position. Faces of more than three vertices are cut by
 * polygon_triangulate(). Indices must refer to elements defined above the
 * face (negative ones count back from the last).
 */
#include <assert.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/array.h"
#include "base/err.h"
#include "base/numparse.h"
#include "scene/mesh.h"
#include "scene/polygon.h"

/* Vertices per face at most: ear clipping costs O(n^2) and more, and a
 * single line must not stall a worker. */
enum { OBJ_MAX_FACE = 8192 };

/* ---- growable arrays and the vertex map ---------------------------------- */

typedef struct vkey {
    int32_t v, t, n; /* 0-based indices; t, n = -1 when absent */
    uint32_t id;     /* scene vertex; UINT32_MAX = empty slot */
} vkey_t;

typedef struct fvert {
    int32_t v, t, n;
} fvert_t;

typedef struct obj {
    scene_t *s;
    const char *name;
    int line;
    const xform_t *xf;
    bool mirror; /* xf reverses orientation: triangles are wound the other way */
    uint32_t material;
    char *err;
    size_t errlen;

    vec3 *pos;  size_t npos, cap_pos;
    vec2 *tex;  size_t ntex, cap_tex;
    vec3 *nrm;  size_t nnrm, cap_nrm;

    vkey_t *map; size_t map_used, map_cap; /* open addressing, power of two */

    fvert_t *face; size_t cap_face;   /* vertices of the current face */
    vec3 *fpos;                       /* their positions (cap_face) */
    uint32_t *fid;                    /* their scene vertices (cap_face) */
    int (*ftri)[3];                   /* triangles (cap_face) */

    size_t nfaces;
} obj_t;

static int fail(obj_t *o, const char *fmt, ...)
{
    if (o->err && o->errlen) {
        int k = snprintf(o->err, o->errlen, "%s:%d: ", o->name, o->line);
        if (k >= 0 && (size_t)k < o->errlen) {
            va_list ap;
            va_start(ap, fmt);
            vsnprintf(o->err + k, o->errlen - (size_t)k, fmt, ap);
            va_end(ap);
        }
        err_clean(o->err); /* tokens quoted from the file */
    }
    return -1;
}

/* Capacity of an empty OBJ array (elements) and the most elements one
 * holds (indices in the file are int32). */
#define OBJ_FIRST_CAP 64
#define OBJ_MAX_ELEMS ((size_t)INT32_MAX)

/* 0 for rc = 0; else -1 with the message for a failed ARRAY_RESERVE or
 * ARRAY_RESIZE ("too many elements", "out of memory"). */
static int grow_failed(obj_t *o, int rc)
{
    return rc == 0 ? 0 : fail(o, "%s", array_strerror(rc));
}

/* Message without a line number ("NAME: reason"). */

static size_t key_hash(int32_t v, int32_t t, int32_t n)
{
    uint64_t h = (uint32_t)v * 0x9e3779b97f4a7c15u;
    h ^= ((uint64_t)(uint32_t)t + 0x632be59bd9b4e019u) * 0xbf58476d1ce4e5b9u;
    h ^= ((uint64_t)(uint32_t)n + 0x2545f4914f6cdd1du) * 0x94d049bb133111ebu;
    h ^= h >> 31;
    return (size_t)h;
}

/* The map's size doubles from 1024, a power of two as the probing needs;
 * its maximum is a power of two too, above twice the most scene vertices
 * (PRIM_MAX_INDEX), so the map never fills before the scene does. */
#define OBJ_MAP_MAX ((size_t)1 << 31)

static int map_grow(obj_t *o)
{
    size_t nc = array_grow_cap(o->map_cap, o->map_cap + 1, 1024, OBJ_MAP_MAX);
    vkey_t *m = NULL;
    if (grow_failed(o, nc ? ARRAY_RESIZE(m, nc) : ARRAY_TOO_MANY))
        return -1;
    for (size_t i = 0; i < nc; i++)
        m[i].id = UINT32_MAX;
    for (size_t i = 0; i < o->map_cap; i++) {
        vkey_t k = o->map[i];
        if (k.id == UINT32_MAX)
            continue;
        size_t h = key_hash(k.v, k.t, k.n) & (nc - 1);
        while (m[h].id != UINT32_MAX)
            h = (h + 1) & (nc - 1);
        m[h] = k;
    }
    free(o->map);
    o->map = m;
    o->map_cap = nc;
    return 0;
}

/* The scene vertex of face vertex f, created on first use. */
static int vertex_id(obj_t *o, fvert_t f, uint32_t *id)
{
    if (2 * (o->map_used + 1) > o->map_cap && map_grow(o))
        return -1;
    size_t mask = o->map_cap - 1, h = key_hash(f.v, f.t, f.n) & mask;
    for (; o->map[h].id != UINT32_MAX; h = (h + 1) & mask) {
        vkey_t *k = &o->map[h];
        if (k->v == f.v && k->t == f.t && k->n == f.n) {
            *id = k->id;
            return 0;
        }
    }
    vec3 p = xform_point(o->xf, o->pos[f.v]);
    vec3 n = f.n >= 0 ? xform_normal(o->xf, o->nrm[f.n]) : v3(0, 0, 0);
    if (!v3_finite(p) || !v3_finite(n))
        return fail(o, "vertex %d is not finite after the transform", f.v + 1);
    vec2 uv = {0, 0};
    if (f.t >= 0)
        uv = (vec2){o->tex[f.t].u, 1.0 - o->tex[f.t].v};
    char e[256];
    int r = scene_add_vertex(o->s, p, f.n >= 0 ? &n : NULL, f.t >= 0 ? &uv : NULL, e, sizeof e);
    if (r < 0)
        return fail(o, "%s", e);
    o->map[h] = (vkey_t){f.v, f.t, f.n, (uint32_t)r};
    o->map_used++;
    *id = (uint32_t)r;
    return 0;
}

/* ---- tokens ---------------------------------------------------------------- */

static bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/* Next whitespace-separated token of *p, NUL-terminated in place; NULL at
 * the end of the line. */
static char *next_token(char **p)
{
    char *s = *p;
    while (is_space(*s))
        s++;
    if (!*s) {
        *p = s;
        return NULL;
    }
    char *e = s;
    while (*e && !is_space(*e))
        e++;
    if (*e)
        *e++ = '\0';
    *p = e;
    return s;
}

static int parse_number(obj_t *o, const char *tok, double *x)
{
    char *end;
    errno = 0;
    double d = rf_strtod(tok, &end); /* strtod's result, faster */
    if (end == tok || *end)
        return fail(o, "malformed number '%s'", tok);
    if (!isfinite(d))
        return fail(o, "non-finite number '%s'", tok);
    *x = d;
    return 0;
}

/* Reads up to max numbers from the rest of the line; *count = how many. */
static int parse_numbers(obj_t *o, char **p, const char *what, int min, int max, double *x, int *count)
{
    int k = 0;
    for (char *tok; (tok = next_token(p)) != NULL; k++) {
        if (k >= max)
            return fail(o, "'%s' takes at most %d numbers", what, max);
        if (parse_number(o, tok, &x[k]))
            return -1;
    }
    if (k < min)
        return fail(o, "'%s' needs %d number%s, got %d", what, min, min == 1 ? "" : "s", k);
    *count = k;
    return 0;
}

/* One index of a face vertex: 1-based or negative (relative), resolved to
 * 0-based against count elements defined so far. */
static int parse_index(obj_t *o, const char *s, size_t len, const char *tok, const char *kind,
                       size_t count, int32_t *out)
{
    char buf[24];
    if (len == 0 || len >= sizeof buf)
        return fail(o, "malformed face vertex '%s'", tok);
    memcpy(buf, s, len);
    buf[len] = '\0';
    char *end;
    errno = 0;
    long v = strtol(buf, &end, 10);
    if (*end || end == buf || errno == ERANGE || buf[0] == '+' || is_space(buf[0]))
        return fail(o, "malformed face vertex '%s'", tok);
    if (v == 0)
        return fail(o, "%s index 0 in '%s' (OBJ indices start at 1)", kind, tok);
    long long r = v > 0 ? (long long)v - 1 : (long long)count + v;
    if (r < 0 || r >= (long long)count) {
        const char *plural = strcmp(kind, "vertex") == 0   ? "vertices"
                             : strcmp(kind, "texture") == 0 ? "texture coordinates"
                                                            : "normals";
        return fail(o, "%s index %ld out of range (%zu %s)", kind, v, count, plural);
    }
    *out = (int32_t)r;
    return 0;
}

/* "v", "v/t", "v//n" or "v/t/n". */
static int parse_face_vertex(obj_t *o, const char *tok, fvert_t *f)
{
    const char *s1 = strchr(tok, '/'), *s2 = s1 ? strchr(s1 + 1, '/') : NULL;
    if (s2 && strchr(s2 + 1, '/'))
        return fail(o, "malformed face vertex '%s'", tok);
    size_t lv = s1 ? (size_t)(s1 - tok) : strlen(tok);
    if (parse_index(o, tok, lv, tok, "vertex", o->npos, &f->v))
        return -1;
    f->t = f->n = -1;
    if (!s1)
        return 0;
    const char *t = s1 + 1;
    size_t lt = s2 ? (size_t)(s2 - t) : strlen(t);
    if (lt > 0 || !s2) { /* "v/" alone is malformed; "v//n" has no t */
        if (parse_index(o, t, lt, tok, "texture", o->ntex, &f->t))
            return -1;
    }
    if (s2 && parse_index(o, s2 + 1, strlen(s2 + 1), tok, "normal", o->nnrm, &f->n))
        return -1;
    return 0;
}

/* ---- statements ---------------------------------------------------------- */

static int emit_tri(obj_t *o, uint32_t a, uint32_t b, uint32_t c)
{
    char e[256];
    if (o->mirror) {
        uint32_t t = b;
        b = c;
        c = t;
    }
    if (scene_add_tri(o->s, a, b, c, o->material, e, sizeof e) < 0)
        return fail(o, "%s", e);
    return 0;
}

static int do_face(obj_t *o, char *p)
{
    size_t k = 0;
    for (char *tok; (tok = next_token(&p)) != NULL; k++) {
        if (k >= OBJ_MAX_FACE)
            return fail(o, "face has more than %d vertices", OBJ_MAX_FACE);
        if (k >= o->cap_face) {
            /* four arrays, one capacity: committed when all four grew */
            size_t cap = array_grow_cap(o->cap_face, k + 1, OBJ_FIRST_CAP, OBJ_MAX_FACE);
            int rc = ARRAY_RESIZE(o->face, cap);
            if (rc == 0)
                rc = ARRAY_RESIZE(o->fpos, cap);
            if (rc == 0)
                rc = ARRAY_RESIZE(o->fid, cap);
            if (rc == 0)
                rc = ARRAY_RESIZE(o->ftri, cap);
            if (grow_failed(o, rc))
                return -1;
            o->cap_face = cap;
        }
        if (parse_face_vertex(o, tok, &o->face[k]))
            return -1;
    }
    if (k < 3)
        return fail(o, "face has %zu vertices, needs at least 3", k);
    o->nfaces++;

    if (k == 3) {
        for (int i = 0; i < 3; i++)
            if (vertex_id(o, o->face[i], &o->fid[i]))
                return -1;
        return emit_tri(o, o->fid[0], o->fid[1], o->fid[2]);
    }
    for (size_t i = 0; i < k; i++)
        o->fpos[i] = o->pos[o->face[i].v];
    int nt = polygon_triangulate(o->fpos, (int)k, o->ftri);
    if (nt < 0)
        return fail(o, "out of memory");
    if (nt == 0)
        return 0; /* zero area: nothing to see */
    /* scene vertices only for the corners the triangles use */
    for (size_t i = 0; i < k; i++)
        o->fid[i] = UINT32_MAX;
    for (int t = 0; t < nt; t++) {
        uint32_t id[3];
        for (int c = 0; c < 3; c++) {
            int i = o->ftri[t][c];
            if (o->fid[i] == UINT32_MAX && vertex_id(o, o->face[i], &o->fid[i]))
                return -1;
            id[c] = o->fid[i];
        }
        if (emit_tri(o, id[0], id[1], id[2]))
            return -1;
    }
    return 0;
}

static bool in_list(const char *w, const char *const *list)
{
    for (; *list; list++)
        if (strcmp(w, *list) == 0)
            return true;
    return false;
}

/* Statements without effect on triangle geometry. */
static const char *const obj_ignored[] = {"o",   "g",       "s",       "usemtl",     "mtllib",
                                          "l",   "p",       "vp",      "mg",         "lod",
                                          "usemap", "maplib", "shadow_obj", "trace_obj", "bevel",
                                          "c_interp", "d_interp", NULL};
/* Free-form geometry: refused rather than silently dropped. */
static const char *const obj_freeform[] = {"cstype", "deg", "bmat", "step", "curv", "curv2", "surf",
                                           "parm",   "trim", "hole", "scrv", "sp",   "end",   "con",
                                           NULL};

static int do_line(obj_t *o, char *p)
{
    char *kw = next_token(&p);
    if (!kw)
        return 0;
    double x[7];
    int k;
    if (strcmp(kw, "v") == 0) {
        /* x y z, optional w or r g b (vertex colours), ignored */
        if (parse_numbers(o, &p, "v", 3, 7, x, &k))
            return -1;
        if (grow_failed(o, ARRAY_RESERVE(o->pos, o->cap_pos, o->npos + 1, OBJ_FIRST_CAP,
                                         OBJ_MAX_ELEMS)))
            return -1;
        o->pos[o->npos++] = v3(x[0], x[1], x[2]);
    } else if (strcmp(kw, "vt") == 0) {
        if (parse_numbers(o, &p, "vt", 1, 3, x, &k))
            return -1;
        if (grow_failed(o, ARRAY_RESERVE(o->tex, o->cap_tex, o->ntex + 1, OBJ_FIRST_CAP,
                                         OBJ_MAX_ELEMS)))
            return -1;
        o->tex[o->ntex++] = (vec2){x[0], k > 1 ? x[1] : 0.0};
    } else if (strcmp(kw, "vn") == 0) {
        if (parse_numbers(o, &p, "vn", 3, 3, x, &k))
            return -1;
        if (grow_failed(o, ARRAY_RESERVE(o->nrm, o->cap_nrm, o->nnrm + 1, OBJ_FIRST_CAP,
                                         OBJ_MAX_ELEMS)))
            return -1;
        o->nrm[o->nnrm++] = v3(x[0], x[1], x[2]);
    } else if (strcmp(kw, "f") == 0 || strcmp(kw, "fo") == 0) {
        return do_face(o, p);
    } else if (in_list(kw, obj_freeform)) {
        return fail(o, "free-form geometry ('%s') is not supported", kw);
    } else if (!in_list(kw, obj_ignored)) {
        return fail(o, "unknown statement '%.40s'", kw);
    }
    return 0;
}

static double xform_det(const xform_t *xf)
{
    const double(*m)[4] = xf->m;
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

/* ---- entry point ----------------------------------------------------------- */

int mesh_add_obj(scene_t *s, const char *name, const char *text, size_t len, const xform_t *xf,
                 uint32_t material, uint32_t group_size, char *err, size_t errlen)
{
    assert(s);
    xform_t id = xform_identity();
    if (!name)
        name = "mesh.obj";
    if (!xf)
        xf = &id;
    obj_t o = {.s = s, .name = name, .xf = xf, .material = material, .err = err, .errlen = errlen};
    double det = xform_det(xf);
    if (!isfinite(det) || det == 0) {
        fail(&o, "transform is singular or not finite");
        return -1;
    }
    o.mirror = det < 0;
    if (!text && len > 0) {
        fail(&o, "no text");
        return -1;
    }

    uint32_t first = s->ntris, nverts0 = s->nverts;
    char *buf = NULL;
    size_t cap = 0;
    int rc = 0;
    size_t at = 0;
    while (at < len && rc == 0) {
        /* gather one logical line: physical lines joined by a trailing '\' */
        size_t n = 0;
        o.line++;
        int start_line = o.line;
        for (;;) {
            const char *nl = memchr(text + at, '\n', len - at);
            size_t l = nl ? (size_t)(nl - (text + at)) : len - at;
            if (ARRAY_RESERVE(buf, cap, n + l + 1, 256, ARRAY_NO_MAX) != 0) {
                rc = fail(&o, "out of memory");
                break;
            }
            memcpy(buf + n, text + at, l);
            n += l;
            at += l + (nl ? 1 : 0);
            while (n > 0 && buf[n - 1] == '\r')
                n--;
            if (n > 0 && buf[n - 1] == '\\' && at < len) {
                buf[n - 1] = ' ';
                o.line++;
                continue;
            }
            break;
        }
        if (rc)
            break;
        buf[n] = '\0';
        if (memchr(buf, '\0', n)) {
            o.line = start_line;
            rc = fail(&o, "NUL byte in the text");
            break;
        }
        char *hash = strchr(buf, '#');
        if (hash)
            *hash = '\0';
        int end_line = o.line;
        o.line = start_line;
        rc = do_line(&o, buf);
        o.line = end_line;
    }
    if (rc == 0 && o.nfaces == 0) {
        err_set(err, errlen, "%s: no faces", name);
        rc = -1;
    }
    if (rc == 0) {
        const char *base = strrchr(name, '/');
        char e[256];
        if (scene_add_object(s, first, group_size ? group_size : 256, base ? base + 1 : name, e,
                             sizeof e) < 0) {
            err_set(err, errlen, "%s: %s", name, e);
            rc = -1;
        }
    }
    if (rc < 0) { /* leave the scene as it was */
        s->ntris = first;
        s->nverts = nverts0;
    }
    free(buf);
    free(o.pos);
    free(o.tex);
    free(o.nrm);
    free(o.map);
    free(o.face);
    free(o.fpos);
    free(o.fid);
    free(o.ftri);
    return rc;
}
