/*
 * scene_nff.c - Eric Haines' Neutral File Format (NFF) reader, so the SPD
 * benchmark scenes render unchanged. See scene_load.h for the contract;
 * docs/spd.md for how the SPD is rendered.
 *
 * The file is read as a stream of whitespace-separated tokens over one
 * NUL-terminated copy of the text (the only allocation besides the scene
 * and one reused vertex buffer), so a record may be laid out on one line or
 * on several: the generators put all eight numbers of a 'c' on one line,
 * the format description on three. '#' at the start of a token comments
 * out the rest of the line. Numbers are read in place with rf_strtod()
 * (numparse.h): an exact fast path (Clinger's: up to 19 digits and a
 * decimal exponent within +-22, one multiplication or division by an exact
 * power of ten) that falls back to strtod() on the same text for anything
 * else, so every value, end pointer and message is strtod()'s. It exists
 * because glibc strtod() was the largest single cost of loading the SPD
 * teapot (docs/spd.md has the numbers). Both read numbers as in the C locale:
 * no rayfarm program calls setlocale().
 *
 * Records and what they become:
 *   v            camera; keyword lines from/at/up/angle/resolution (all
 *                required) and hither/yon (optional, ignored: a ray tracer
 *                needs no near plane) in any order, each at most once.
 *                NFF 'angle' is the full horizontal field of view; the
 *                scene's camera.fov is vertical, so for width != height it
 *                is converted with the aspect ratio (for the square SPD
 *                images the two are the same and angle is copied as is).
 *   b r g b      background colour.
 *   l x y z [r g b]  point light; without a colour every such light gets
 *                sqrt(n)/(2n) per channel for the n lights of the file (the
 *                SPD's suggestion), fixed up after the last record, and
 *                scene->spd_lights_default is set.
 *   f r g b Kd Ks Shine T ior  material of the primitives that follow:
 *                color, kd = Kd, ks = Ks, shininess = Shine, kr = Ks (the
 *                SPD uses Ks also as the reflected-ray weight), kt = T,
 *                ior, ka = 0. An ior <= 0 (the SPD teapot writes 0) is
 *                accepted only when T = 0 and stored as 1.
 *   c bx by bz br ax ay az ar  open truncated cone (scene_add_cone).
 *   s x y z r    sphere.
 *   p N, N x y z            planar polygon (ear clipped by scene_add_polygon).
 *   pp N, N x y z nx ny nz  polygon patch: the normals (normalised) make its
 *                triangles smooth-shaded.
 * Primitives before the first 'f' get a default white matte material,
 * "f 1 1 1 1 0 0 0 1" (kd 1, nothing else). A material enters the scene
 * when the first primitive uses it: an 'f' no primitive follows adds
 * nothing, and one equal to the material in use is not added twice (some
 * generators write an 'f' before every primitive).
 *
 * Bounding groups: consecutive polygons ('p' and 'pp') of the same material
 * form one object (scene_add_object) with groups of NFF_GROUP_SIZE (64)
 * triangles, so the bounding-sphere schemes (ACCEL_SPHERE, ACCEL_SPHERES) have something to bound
 * (for the teapot: the white and grey checks and the teapot itself). Other
 * primitives between them do not interrupt a group; another material does.
 *
 * Errors name the file and line: "balls.nff:12: expected 4 numbers after
 * 's', found 3". A record cut short by the next keyword or the end of the
 * file is reported at the record's own line; a bad token at its own line.
 */
#include "base/array.h"
#include "base/numparse.h"
#include "load/scene_load.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Triangles per bounding group. Measured on teapot-s12.nff with
 * ACCEL_SPHERES at the SPD settings (ray-triangle + bounding-sphere tests):
 * 16: 714M, 32: 650M, 64: 672M, 128: 833M, 256: 1253M, 512: 1579M. About
 * sqrt(9120) triangles per group is the sweet spot of a two-level sphere
 * hierarchy; 64 is near the minimum with half the spheres of 32. */
#define NFF_GROUP_SIZE 64u
#define NFF_DEFAULT_MAX_PRIMS 50000000u  /* load_limits_t.max_prims = 0 */
#define NFF_DEFAULT_MAX_SIDE 32768       /* load_limits_t.max_image_side = 0 */

/* ---- tokenizer ---------------------------------------------------------- */

typedef struct nff_tok {
    const char *p; /* first character (inside the NUL-terminated copy) */
    size_t len;    /* 0 at end of file */
    int line;      /* line of its first character, from 1 */
} nff_tok_t;

typedef struct nff_lex {
    const char *p;   /* next character to read */
    const char *end; /* the terminating NUL */
    int line;        /* line of *p */
} nff_lex_t;

static bool is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

/* Next token; len = 0 at the end of the text. */
static nff_tok_t lex_next(nff_lex_t *lx)
{
    const char *p = lx->p;
    for (;;) {
        while (p < lx->end && is_space(*p)) {
            if (*p == '\n')
                lx->line++;
            p++;
        }
        if (p < lx->end && *p == '#') {
            while (p < lx->end && *p != '\n')
                p++;
            continue;
        }
        break;
    }
    nff_tok_t t = {p, 0, lx->line};
    while (p < lx->end && !is_space(*p))
        p++;
    t.len = (size_t)(p - t.p);
    lx->p = p;
    return t;
}

static nff_tok_t lex_peek(const nff_lex_t *lx)
{
    nff_lex_t copy = *lx;
    return lex_next(&copy);
}

static bool tok_is(nff_tok_t t, const char *word)
{
    size_t n = strlen(word);
    return t.len == n && memcmp(t.p, word, n) == 0;
}

/* Record and viewing keywords: a token that is one of these ends a record
 * that is short of numbers. */
static const char *const nff_keywords[] = {
    "v", "b", "l", "f", "c", "s", "p", "pp",
    "from", "at", "up", "angle", "hither", "yon", "resolution",
};

static bool tok_is_keyword(nff_tok_t t)
{
    if (t.len == 0 || t.p[0] < 'a' || t.p[0] > 'z') /* numbers, the common case */
        return false;
    for (size_t i = 0; i < sizeof nff_keywords / sizeof nff_keywords[0]; i++)
        if (tok_is(t, nff_keywords[i]))
            return true;
    return false;
}

/* ---- parser state ------------------------------------------------------- */

typedef struct nff {
    const char *name; /* file name for messages */
    nff_lex_t lx;
    scene_t *s;
    char *err;
    size_t errlen;
    size_t max_prims;
    int max_side;

    int material;          /* index of the material in use, -1 before the first primitive */
    material_t pending;    /* of the last 'f' (initially the default), not yet added */
    bool have_pending;     /* pending is still to be compared with / added as `material` */

    /* open bounding group of consecutive polygons */
    bool group_open;
    uint32_t group_first; /* first triangle */
    int group_mat;        /* its material */
    int group_line;       /* line of its first polygon (object name) */

    unsigned char *light_default; /* per light: 1 = no colour in the file */
    size_t cap_light_default;

    double *nums; /* reused buffer of polygon numbers */
    size_t cap_nums;
    vec3 *vp, *vn; /* reused vertex and normal buffers */
    size_t cap_verts;
} nff_t;

/* Formats "NAME:LINE: message" (line <= 0: "NAME: message") into the
 * error buffer; returns -1. */
static int nff_err(nff_t *P, int line, const char *fmt, ...)
{
    if (!P->err || P->errlen == 0)
        return -1;
    int n = line > 0 ? snprintf(P->err, P->errlen, "%s:%d: ", P->name, line)
                     : snprintf(P->err, P->errlen, "%s: ", P->name);
    if (n < 0 || (size_t)n >= P->errlen)
        return -1;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(P->err + n, P->errlen - (size_t)n, fmt, ap);
    va_end(ap);
    return -1;
}

/* A token for a message: at most 24 characters, anything but printable
 * ASCII shown as '?' (file bytes never reach a terminal raw). */
typedef struct tok_text {
    char s[25];
} tok_text_t;

static tok_text_t tok_show(nff_tok_t t)
{
    tok_text_t out;
    size_t n = t.len > 24 ? 24 : t.len;
    for (size_t i = 0; i < n; i++)
        out.s[i] = t.p[i] >= 0x21 && t.p[i] <= 0x7e ? t.p[i] : '?';
    out.s[n] = '\0';
    return out;
}

/* Parses the token as a finite number: 0, or -1 with a message at its line. */
static int tok_number(nff_t *P, nff_tok_t t, double *out)
{
    char *endp;
    errno = 0;
    double v = rf_strtod(t.p, &endp);
    if (endp != t.p + t.len)
        return nff_err(P, t.line, "expected a number, got '%s'", tok_show(t).s);
    if (!isfinite(v))
        return nff_err(P, t.line, "'%s' is not a finite number", tok_show(t).s);
    *out = v;
    return 0;
}

/* Reads n numbers of the record `what` (as written in messages, e.g. "s"
 * or "p 4") that started at rec_line. A keyword or the end of the file
 * before n numbers is a count mismatch reported at rec_line. */
static int read_nums(nff_t *P, double *out, size_t n, const char *what, int rec_line)
{
    for (size_t i = 0; i < n; i++) {
        nff_tok_t t = lex_next(&P->lx);
        if (t.len == 0 || tok_is_keyword(t))
            return nff_err(P, rec_line, "expected %zu numbers after '%s', found %zu%s", n, what,
                           i, t.len == 0 ? " (end of file)" : "");
        if (tok_number(P, t, &out[i]))
            return -1;
    }
    return 0;
}

/* Reads an integer (vertices of 'p'/'pp', pixels of 'resolution'); the
 * caller checks its range. */
static int read_int(nff_t *P, const char *what, int rec_line, long *out)
{
    nff_tok_t t = lex_next(&P->lx);
    if (t.len == 0 || tok_is_keyword(t))
        return nff_err(P, rec_line, "expected an integer after '%s'%s", what,
                       t.len == 0 ? " (end of file)" : "");
    char *endp;
    errno = 0;
    long v = strtol(t.p, &endp, 10);
    if (endp != t.p + t.len)
        return nff_err(P, t.line, "expected an integer after '%s', got '%s'", what,
                       tok_show(t).s);
    if (errno == ERANGE || v < -(long)INT_MAX || v > (long)INT_MAX)
        return nff_err(P, t.line, "integer '%s' after '%s' is out of range", tok_show(t).s,
                       what);
    *out = v;
    return 0;
}

static int read_vec3(nff_t *P, vec3 *v, const char *what, int rec_line)
{
    double d[3];
    if (read_nums(P, d, 3, what, rec_line))
        return -1;
    *v = v3(d[0], d[1], d[2]);
    return 0;
}

/* Wraps a builder error ("out of memory") with the file and line. */
static int builder_err(nff_t *P, int line, const char *msg)
{
    return nff_err(P, line, "%s", msg);
}

/* ---- records ------------------------------------------------------------ */

static size_t nprims(const scene_t *s)
{
    return (size_t)s->nspheres + s->ncones + s->ntris + s->nplanes;
}

static int check_prims(nff_t *P, int line, size_t adding)
{
    if (nprims(P->s) + adding > P->max_prims)
        return nff_err(P, line, "more than %zu primitives (the load limit)", P->max_prims);
    return 0;
}

/* The material of primitives before any 'f': "f 1 1 1 1 0 0 0 1". */
static material_t nff_default_material(void)
{
    material_t m = material_default();
    m.color = v3(1, 1, 1);
    m.ka = 0;
    m.kd = 1;
    m.ks = 0;
    m.shininess = 0;
    m.kr = 0;
    m.kt = 0;
    m.ior = 1;
    m.fresnel = false;
    m.texture = -1;
    return m;
}

static bool same_material(const material_t *a, const material_t *b)
{
    return a->color.x == b->color.x && a->color.y == b->color.y && a->color.z == b->color.z &&
           a->ka == b->ka && a->kd == b->kd && a->ks == b->ks && a->shininess == b->shininess &&
           a->kr == b->kr && a->kt == b->kt && a->ior == b->ior && a->fresnel == b->fresnel &&
           a->texture == b->texture;
}

/* Material index for the next primitive. The pending material (of the
 * last 'f', or the default) is added to the scene only now, so unused 'f'
 * records cost nothing and materials never outnumber primitives; one equal
 * to the material in use is not added again. */
static int cur_material(nff_t *P, int line, uint32_t *mat)
{
    if (P->have_pending) {
        P->have_pending = false;
        if (P->material < 0 || !same_material(&P->s->materials[P->material], &P->pending)) {
            char e[160];
            int idx = scene_add_material(P->s, &P->pending, e, sizeof e);
            if (idx < 0)
                return builder_err(P, line, e);
            P->material = idx;
        }
    }
    *mat = (uint32_t)P->material;
    return 0;
}

static int parse_v(nff_t *P, int line, bool *seen_v)
{
    if (*seen_v)
        return nff_err(P, line, "second 'v' record (only one camera)");
    *seen_v = true;
    enum { FROM, AT, UP, ANGLE, RES, HITHER, YON, NKW };
    static const char *const kw[NKW] = {"from", "at", "up", "angle", "resolution", "hither", "yon"};
    bool have[NKW] = {false};
    vec3 from = v3(0, 0, 0), at = v3(0, 0, 0), up = v3(0, 0, 0);
    double angle = 0;
    long res[2] = {0, 0};
    for (;;) {
        nff_tok_t t = lex_peek(&P->lx);
        int k = -1;
        for (int i = 0; i < NKW; i++)
            if (tok_is(t, kw[i]))
                k = i;
        if (k < 0)
            break;
        lex_next(&P->lx);
        if (have[k])
            return nff_err(P, t.line, "duplicate '%s' in the 'v' record", kw[k]);
        have[k] = true;
        double d;
        switch (k) {
        case FROM:
            if (read_vec3(P, &from, "from", t.line))
                return -1;
            break;
        case AT:
            if (read_vec3(P, &at, "at", t.line))
                return -1;
            break;
        case UP:
            if (read_vec3(P, &up, "up", t.line))
                return -1;
            break;
        case ANGLE:
            if (read_nums(P, &angle, 1, "angle", t.line))
                return -1;
            if (!(angle > 0 && angle < 180))
                return nff_err(P, t.line, "angle must be in (0, 180) degrees, got %g", angle);
            break;
        case RES:
            for (int i = 0; i < 2; i++)
                if (read_int(P, "resolution", t.line, &res[i]))
                    return -1;
            if (res[0] < 1 || res[1] < 1 || res[0] > P->max_side || res[1] > P->max_side)
                return nff_err(P, t.line, "resolution must be in [1, %d], got %ld x %ld",
                               P->max_side, res[0], res[1]);
            break;
        default: /* hither, yon: a ray tracer needs no clipping planes */
            if (read_nums(P, &d, 1, kw[k], t.line))
                return -1;
            break;
        }
    }
    for (int k = 0; k < HITHER; k++)
        if (!have[k])
            return nff_err(P, line, "'v' record without '%s'", kw[k]);
    camera_t *c = &P->s->camera;
    c->eye = from;
    c->look_at = at;
    c->up = up;
    c->width = (int)res[0];
    c->height = (int)res[1];
    if (res[0] == res[1]) {
        c->fov = angle;
    } else {
        /* horizontal angle -> vertical fov through the aspect ratio */
        const double deg = 3.14159265358979323846 / 180.0;
        c->fov = 2.0 * atan(tan(angle * deg / 2.0) * (double)res[1] / (double)res[0]) / deg;
    }
    camera_t probe = *c;
    char e[160];
    if (camera_commit(&probe, e, sizeof e))
        return nff_err(P, line, "%s", e);
    return 0;
}

static int color_ok(nff_t *P, int line, vec3 c, const char *what)
{
    if (c.x < 0 || c.y < 0 || c.z < 0)
        return nff_err(P, line, "'%s' colour components must be >= 0", what);
    return 0;
}

static int parse_b(nff_t *P, int line)
{
    vec3 c;
    if (read_vec3(P, &c, "b", line) || color_ok(P, line, c, "b"))
        return -1;
    P->s->background = c;
    return 0;
}

static int parse_l(nff_t *P, int line)
{
    vec3 pos, col = v3(0, 0, 0);
    if (read_vec3(P, &pos, "l", line))
        return -1;
    nff_tok_t t = lex_peek(&P->lx);
    bool has_color = t.len > 0 && !tok_is_keyword(t);
    if (has_color) {
        double d[3];
        for (int i = 0; i < 3; i++) {
            nff_tok_t u = lex_next(&P->lx);
            if (u.len == 0 || tok_is_keyword(u))
                return nff_err(P, line, "expected 3 or 6 numbers after 'l', found %d%s", 3 + i,
                               u.len == 0 ? " (end of file)" : "");
            if (tok_number(P, u, &d[i]))
                return -1;
        }
        col = v3(d[0], d[1], d[2]);
        if (color_ok(P, line, col, "l"))
            return -1;
    }
    char e[160];
    int idx = scene_add_light(P->s, pos, col, e, sizeof e);
    if (idx < 0)
        return builder_err(P, line, e);
    if (ARRAY_RESERVE(P->light_default, P->cap_light_default, (size_t)idx + 1, 16,
                      ARRAY_NO_MAX) != 0)
        return nff_err(P, line, "out of memory");
    P->light_default[idx] = has_color ? 0 : 1;
    return 0;
}

static int parse_f(nff_t *P, int line)
{
    double d[8];
    if (read_nums(P, d, 8, "f", line))
        return -1;
    vec3 color = v3(d[0], d[1], d[2]);
    if (color_ok(P, line, color, "f"))
        return -1;
    for (int i = 3; i < 7; i++)
        if (d[i] < 0)
            return nff_err(P, line, "'f' Kd, Ks, Shine and T must be >= 0");
    double ior = d[7];
    if (!(ior > 0)) {
        if (d[6] > 0)
            return nff_err(P, line, "'f' index of refraction must be > 0 for T > 0, got %g", ior);
        ior = 1; /* unused without transmission; the SPD teapot writes 0 */
    }
    material_t m = material_default();
    m.color = color;
    m.ka = 0;
    m.kd = d[3];
    m.ks = d[4];
    m.shininess = d[5];
    m.kr = d[4];
    m.kt = d[6];
    m.ior = ior;
    m.fresnel = false;
    m.texture = -1;
    P->pending = m;
    P->have_pending = true;
    return 0;
}

static int parse_s(nff_t *P, int line)
{
    double d[4];
    uint32_t mat;
    if (read_nums(P, d, 4, "s", line))
        return -1;
    if (!(d[3] > 0))
        return nff_err(P, line, "sphere radius must be > 0, got %g", d[3]);
    if (check_prims(P, line, 1) || cur_material(P, line, &mat))
        return -1;
    char e[160];
    if (scene_add_sphere(P->s, v3(d[0], d[1], d[2]), d[3], mat, e, sizeof e) < 0)
        return builder_err(P, line, e);
    return 0;
}

static int parse_c(nff_t *P, int line)
{
    double d[8];
    uint32_t mat;
    if (read_nums(P, d, 8, "c", line))
        return -1;
    vec3 base = v3(d[0], d[1], d[2]), apex = v3(d[4], d[5], d[6]);
    double rb = d[3], ra = d[7];
    if (rb < 0 || ra < 0 || (rb == 0 && ra == 0))
        return nff_err(P, line, "cone radii must be >= 0 and not both 0, got %g and %g", rb, ra);
    if (v3_len(v3_sub(apex, base)) == 0)
        return nff_err(P, line, "cone base and apex are the same point");
    if (check_prims(P, line, 1) || cur_material(P, line, &mat))
        return -1;
    char e[160];
    if (scene_add_cone(P->s, base, rb, apex, ra, mat, e, sizeof e) < 0)
        return builder_err(P, line, e);
    return 0;
}

/* Ends the open group of polygons: one object over its triangles. */
static int close_group(nff_t *P)
{
    if (!P->group_open)
        return 0;
    P->group_open = false;
    char name[32], e[160];
    const char *base = strrchr(P->name, '/');
    base = base ? base + 1 : P->name;
    snprintf(name, sizeof name, "%.20s:%d", base, P->group_line);
    if (scene_add_object(P->s, P->group_first, NFF_GROUP_SIZE, name, e, sizeof e) < 0)
        return builder_err(P, P->group_line, e);
    return 0;
}

static int reserve(nff_t *P, int line, size_t nverts, int per_vertex)
{
    size_t need = nverts * (size_t)per_vertex;
    if (ARRAY_RESERVE(P->nums, P->cap_nums, need, 64, ARRAY_NO_MAX) != 0)
        return nff_err(P, line, "out of memory");
    if (nverts > P->cap_verts) {
        /* two arrays, one capacity: committed when both grew */
        size_t cap = array_grow_cap(P->cap_verts, nverts, 16, ARRAY_NO_MAX);
        if (ARRAY_RESIZE(P->vp, cap) != 0 || ARRAY_RESIZE(P->vn, cap) != 0)
            return nff_err(P, line, "out of memory");
        P->cap_verts = cap;
    }
    return 0;
}

/* 'p' (smooth = false) and 'pp' (smooth = true). */
static int parse_polygon(nff_t *P, int line, bool smooth)
{
    const char *kw = smooth ? "pp" : "p";
    int per = smooth ? 6 : 3;
    long n;
    /* Every vertex takes at least 2 * per bytes of text: a cheap bound that
     * keeps a lying count from allocating much more than the file. */
    long most = (long)((size_t)(P->lx.end - P->lx.p) / (size_t)(2 * per) + 3);
    if (most > INT_MAX / 6)
        most = INT_MAX / 6;
    nff_tok_t t = lex_peek(&P->lx);
    if (read_int(P, kw, line, &n))
        return -1;
    if (n < 3)
        return nff_err(P, t.line, "polygon needs at least 3 vertices, got %ld", n);
    if (n > SCENE_MAX_POLYGON) /* refused before its numbers are read */
        return nff_err(P, t.line, "polygon has %ld vertices, the limit is %d", n,
                       SCENE_MAX_POLYGON);
    char what[32];
    snprintf(what, sizeof what, "%s %ld", kw, n);
    if (n > most)
        return nff_err(P, line, "expected %ld numbers after '%s', the file is too short",
                       n * per, what);
    uint32_t mat;
    if (check_prims(P, line, (size_t)n - 2) || reserve(P, line, (size_t)n, per) ||
        read_nums(P, P->nums, (size_t)n * (size_t)per, what, line))
        return -1;
    for (long i = 0; i < n; i++) {
        const double *d = &P->nums[i * per];
        P->vp[i] = v3(d[0], d[1], d[2]);
        if (smooth)
            P->vn[i] = v3_norm(v3(d[3], d[4], d[5]));
    }
    if (cur_material(P, line, &mat))
        return -1;
    if (P->group_open && P->group_mat != (int)mat && close_group(P))
        return -1;
    if (!P->group_open) {
        P->group_open = true;
        P->group_first = P->s->ntris;
        P->group_mat = (int)mat;
        P->group_line = line;
    }
    char e[160];
    if (scene_add_polygon(P->s, P->vp, smooth ? P->vn : NULL, (int)n, mat, e, sizeof e) < 0)
        return builder_err(P, line, e);
    return 0;
}

/* ---- driver ------------------------------------------------------------- */

static int parse_all(nff_t *P)
{
    bool seen_v = false;
    int nrecords = 0;
    for (;;) {
        nff_tok_t t = lex_next(&P->lx);
        if (t.len == 0)
            break;
        int line = t.line, rc;
        nrecords++;
        if (tok_is(t, "s"))
            rc = parse_s(P, line);
        else if (tok_is(t, "pp"))
            rc = parse_polygon(P, line, true);
        else if (tok_is(t, "p"))
            rc = parse_polygon(P, line, false);
        else if (tok_is(t, "f"))
            rc = parse_f(P, line);
        else if (tok_is(t, "c"))
            rc = parse_c(P, line);
        else if (tok_is(t, "l"))
            rc = parse_l(P, line);
        else if (tok_is(t, "b"))
            rc = parse_b(P, line);
        else if (tok_is(t, "v"))
            rc = parse_v(P, line, &seen_v);
        else if (tok_is_keyword(t))
            rc = nff_err(P, line, "'%s' outside a 'v' record", tok_show(t).s);
        else if (strchr("0123456789+-.", t.p[0]))
            rc = nff_err(P, line, "unexpected number '%s' (too many numbers in a record?)",
                         tok_show(t).s);
        else
            rc = nff_err(P, line, "unknown record '%s'", tok_show(t).s);
        if (rc)
            return -1;
    }
    if (nrecords == 0)
        return nff_err(P, 0, "no records (empty file)");
    if (close_group(P))
        return -1;
    /* SPD default intensities for lights without colour */
    scene_t *s = P->s;
    if (s->nlights > 0) {
        double n = (double)s->nlights, k = sqrt(n) / (2.0 * n);
        for (uint32_t i = 0; i < s->nlights; i++) {
            if (P->light_default[i]) {
                s->lights[i].color = v3(k, k, k);
                s->spd_lights_default = true;
            }
        }
    }
    return 0;
}

scene_t *scene_load_nff(const char *name, const char *text, size_t len,
                        const load_limits_t *lim, char *err, size_t errlen)
{
    if (!name)
        name = "scene.nff";
    if (err && errlen)
        err[0] = '\0';
    nff_t P;
    memset(&P, 0, sizeof P);
    P.name = name;
    P.err = err;
    P.errlen = errlen;
    P.max_prims = lim && lim->max_prims ? lim->max_prims : NFF_DEFAULT_MAX_PRIMS;
    P.max_side = lim && lim->max_image_side > 0 ? lim->max_image_side : NFF_DEFAULT_MAX_SIDE;
    P.material = -1;
    P.pending = nff_default_material();
    P.have_pending = true;

    if (!text && len > 0) {
        nff_err(&P, 0, "no text");
        return NULL;
    }
    const char *nul = len ? memchr(text, '\0', len) : NULL;
    if (nul) {
        int line = 1;
        for (const char *q = text; q < nul; q++)
            line += *q == '\n';
        nff_err(&P, line, "NUL byte in the text (not an NFF file?)");
        return NULL;
    }
    if (len >= SIZE_MAX) {
        nff_err(&P, 0, "file too large");
        return NULL;
    }
    char *buf = malloc(len + 1);
    if (!buf) {
        nff_err(&P, 0, "out of memory");
        return NULL;
    }
    if (len)
        memcpy(buf, text, len);
    buf[len] = '\0';
    P.lx.p = buf;
    P.lx.end = buf + len;
    P.lx.line = 1;

    P.s = scene_new();
    if (!P.s) {
        nff_err(&P, 0, "out of memory");
    } else if (parse_all(&P)) {
        scene_destroy(&P.s);
    }
    free(P.nums);
    free(P.vp);
    free(P.vn);
    free(P.light_default);
    free(buf);
    return P.s;
}
