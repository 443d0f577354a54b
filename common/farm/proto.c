/* proto.c - encode and validating decode of RAYFARM01 messages. See proto.h. */
#include "base/le.h"
#include "farm/proto.h"

#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cJSON.h>

/* ---- names ---------------------------------------------------------------- */

static const struct {
    int cmd;
    const char *name;
} cmd_names[] = {
    {PROTO_HELLO, "HELLO"},       {PROTO_W_HEARTBEAT, "W_HEARTBEAT"},
    {PROTO_GET_BUNDLE, "GET_BUNDLE"}, {PROTO_RESULT, "RESULT"},
    {PROTO_FAIL, "FAIL"},         {PROTO_BYE, "BYE"},
    {PROTO_WELCOME, "WELCOME"},   {PROTO_M_HEARTBEAT, "M_HEARTBEAT"},
    {PROTO_BUNDLE, "BUNDLE"},     {PROTO_TASK, "TASK"},
    {PROTO_W_CANCEL, "W_CANCEL"}, {PROTO_SUBMIT, "SUBMIT"},
    {PROTO_STATUS, "STATUS"},     {PROTO_FETCH, "FETCH"},
    {PROTO_CANCEL, "CANCEL"},     {PROTO_WORKERS, "WORKERS"},
    {PROTO_REPLY, "REPLY"},       {PROTO_ERROR, "ERROR"},
};

const char *proto_cmd_name(int cmd)
{
    for (size_t i = 0; i < sizeof cmd_names / sizeof cmd_names[0]; i++)
        if (cmd_names[i].cmd == cmd)
            return cmd_names[i].name;
    return "?";
}

static const char *const state_names[] = {"queued", "running", "done", "failed", "cancelled"};

const char *proto_job_state_name(int state)
{
    if (state < 0 || state > JOB_CANCELLED)
        return "?";
    return state_names[state];
}

/* The wire names of enums (kept here so the codec does not depend on the
 * renderer's parsers). */
static const char *const aa_names[] = {"none", "whitted", "grid"};
static const char *const accel_names[] = {"none", "sphere", "spheres", "bvh"};
static const char *const debug_names[] = {"none", "cost", "normals"};

static int name_index(const char *const *names, int n, const char *s)
{
    for (int i = 0; i < n; i++)
        if (strcmp(names[i], s) == 0)
            return i;
    return -1;
}

static void seterr(char *err, size_t errlen, const char *fmt, ...)
{
    if (!err || errlen == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

/* ---- frames --------------------------------------------------------------- */

void frames_init(frames_t *fr)
{
    memset(fr, 0, sizeof *fr);
}

static int frames_put(frames_t *fr, uint8_t *data, size_t len, bool owned)
{
    if (fr->n >= (int)(sizeof fr->f / sizeof fr->f[0])) {
        if (owned)
            free(data);
        return -1;
    }
    fr->f[fr->n].data = data;
    fr->f[fr->n].len = len;
    fr->f[fr->n].owned = owned;
    fr->n++;
    return 0;
}

int frames_add(frames_t *fr, const void *data, size_t len)
{
    uint8_t *copy = malloc(len ? len : 1);
    if (!copy)
        return -1;
    if (len)
        memcpy(copy, data, len);
    return frames_put(fr, copy, len, true);
}

int frames_add_ref(frames_t *fr, const void *data, size_t len)
{
    return frames_put(fr, (uint8_t *)(uintptr_t)data, len, false);
}

int frames_add_take(frames_t *fr, void *data, size_t len)
{
    return frames_put(fr, data, len, true);
}

int frames_push_front(frames_t *fr, const void *data, size_t len)
{
    if (fr->n >= (int)(sizeof fr->f / sizeof fr->f[0]))
        return -1;
    uint8_t *copy = malloc(len ? len : 1);
    if (!copy)
        return -1;
    if (len)
        memcpy(copy, data, len);
    memmove(&fr->f[1], &fr->f[0], (size_t)fr->n * sizeof fr->f[0]);
    fr->f[0].data = copy;
    fr->f[0].len = len;
    fr->f[0].owned = true;
    fr->n++;
    return 0;
}

int frames_pop_front(frames_t *fr, frame_t *out)
{
    if (fr->n <= 0)
        return -1;
    *out = fr->f[0];
    memmove(&fr->f[0], &fr->f[1], (size_t)(fr->n - 1) * sizeof fr->f[0]);
    fr->n--;
    memset(&fr->f[fr->n], 0, sizeof fr->f[0]);
    return 0;
}

void frame_release(frame_t *f)
{
    if (f->owned)
        free(f->data);
    memset(f, 0, sizeof *f);
}

void frames_release(frames_t *fr)
{
    for (int i = 0; i < fr->n; i++)
        frame_release(&fr->f[i]);
    fr->n = 0;
}

/* ---- little-endian floats (integers: le.h) -------------------------------- */

void proto_put_floats(uint8_t *dst, const float *src, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        uint32_t u;
        memcpy(&u, &src[i], 4);
        put_u32(dst + 4 * i, u);
    }
}

void proto_get_floats(float *dst, const uint8_t *src, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        uint32_t u = get_u32(src + 4 * i);
        memcpy(&dst[i], &u, 4);
    }
}

/* ---- messages ------------------------------------------------------------- */

void proto_msg_init(proto_msg_t *m, int cmd)
{
    memset(m, 0, sizeof *m);
    m->cmd = cmd;
    proto_job_default(&m->jobspec);
}

void proto_msg_release(proto_msg_t *m)
{
    free(m->reply.jobs);
    free(m->reply.workers);
    m->reply.jobs = NULL;
    m->reply.workers = NULL;
    m->reply.njobs = m->reply.nworkers = 0;
}

void proto_job_default(proto_job_t *j)
{
    memset(j, 0, sizeof *j);
    render_settings_default(&j->rs);
    j->rs.width = 320;
    j->rs.height = 240;
    if (j->rs.max_depth == 0)
        j->rs.max_depth = 5;
    j->accel = ACCEL_BVH;
    j->bits = 8;
}

int proto_job_check(const proto_job_t *j, char *err, size_t errlen)
{
    const render_settings_t *rs = &j->rs;
    if (rs->width < 1 || rs->width > PROTO_MAX_SIDE || rs->height < 1 ||
        rs->height > PROTO_MAX_SIDE ||
        (uint64_t)rs->width * (uint64_t)rs->height > PROTO_MAX_PIXELS) {
        seterr(err, errlen, "job: image size %dx%d out of range", rs->width, rs->height);
        return -1;
    }
    if ((int)rs->aa < AA_NONE || (int)rs->aa > AA_GRID) {
        seterr(err, errlen, "job: bad aa mode");
        return -1;
    }
    if (rs->aa_grid < 1 || rs->aa_grid > 16) {
        seterr(err, errlen, "job: aa_grid %d out of 1..16", rs->aa_grid);
        return -1;
    }
    if (!isfinite(rs->aa_threshold) || rs->aa_threshold < 0) {
        seterr(err, errlen, "job: aa_threshold must be a finite number >= 0");
        return -1;
    }
    if (rs->aa_depth < 0 || rs->aa_depth > 6) {
        seterr(err, errlen, "job: aa_depth %d out of 0..6", rs->aa_depth);
        return -1;
    }
    if (rs->max_depth < 1 || rs->max_depth > 64) {
        seterr(err, errlen, "job: max_depth %d out of 1..64", rs->max_depth);
        return -1;
    }
    if (!isfinite(rs->cutoff) || rs->cutoff < 0 || rs->cutoff > 1) {
        seterr(err, errlen, "job: cutoff must be in [0, 1]");
        return -1;
    }
    if (rs->tex_filter < -1 || rs->tex_filter > 1) {
        seterr(err, errlen, "job: tex_filter %d out of -1..1", rs->tex_filter);
        return -1;
    }
    if ((int)rs->debug < DEBUG_NONE || (int)rs->debug > DEBUG_NORMALS) {
        seterr(err, errlen, "job: bad debug view");
        return -1;
    }
    if ((int)j->accel < ACCEL_NONE || (int)j->accel > ACCEL_BVH) {
        seterr(err, errlen, "job: bad accel kind");
        return -1;
    }
    if (j->bits != 8 && j->bits != 16) {
        seterr(err, errlen, "job: bits must be 8 or 16");
        return -1;
    }
    if (j->band_rows < 0 || j->band_rows > rs->height) {
        seterr(err, errlen, "job: band_rows %d out of 0..%d", j->band_rows, rs->height);
        return -1;
    }
    if (j->priority < -1000 || j->priority > 1000) {
        seterr(err, errlen, "job: priority %d out of -1000..1000", j->priority);
        return -1;
    }
    size_t nt = strnlen(j->token, sizeof j->token);
    if (nt > PROTO_TOKEN_LEN || strspn(j->token, "0123456789abcdef") != nt) {
        seterr(err, errlen, "job: token must be at most %d lower-case hex digits",
               PROTO_TOKEN_LEN);
        return -1;
    }
    size_t n = strnlen(j->scene, sizeof j->scene);
    if (n == 0 || n > PROTO_MAX_TEXT || j->scene[0] == '/' || strstr(j->scene, "..")) {
        seterr(err, errlen, "job: bad scene name");
        return -1;
    }
    return 0;
}

/* ---- JSON helpers --------------------------------------------------------- */

/* Integer field in [lo, hi]; absent: keeps *out when optional. */
static int js_int(const cJSON *o, const char *key, long long lo, long long hi, bool optional,
                  long long *out, char *err, size_t errlen)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!v) {
        if (optional)
            return 0;
        seterr(err, errlen, "%s: missing", key);
        return -1;
    }
    if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble) || v->valuedouble != floor(v->valuedouble) ||
        v->valuedouble < (double)lo || v->valuedouble > (double)hi) {
        seterr(err, errlen, "%s: expected an integer in %lld..%lld", key, lo, hi);
        return -1;
    }
    *out = (long long)v->valuedouble;
    return 0;
}

static int js_num(const cJSON *o, const char *key, double lo, double hi, double *out, char *err,
                  size_t errlen)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!v)
        return 0;
    if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble) || v->valuedouble < lo ||
        v->valuedouble > hi) {
        seterr(err, errlen, "%s: expected a number in [%g, %g]", key, lo, hi);
        return -1;
    }
    *out = v->valuedouble;
    return 0;
}

/* String field copied into out (size outlen); absent: keeps out. */
static int js_str(const cJSON *o, const char *key, bool optional, char *out, size_t outlen,
                  char *err, size_t errlen)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!v) {
        if (optional)
            return 0;
        seterr(err, errlen, "%s: missing", key);
        return -1;
    }
    if (!cJSON_IsString(v) || !v->valuestring || strlen(v->valuestring) >= outlen) {
        seterr(err, errlen, "%s: expected a string of at most %zu bytes", key, outlen - 1);
        return -1;
    }
    snprintf(out, outlen, "%s", v->valuestring);
    return 0;
}

static int js_enum(const cJSON *o, const char *key, const char *const *names, int n, int *out,
                   char *err, size_t errlen)
{
    char buf[32];
    buf[0] = 0;
    if (js_str(o, key, true, buf, sizeof buf, err, errlen) < 0)
        return -1;
    if (!buf[0])
        return 0;
    int i = name_index(names, n, buf);
    if (i < 0) {
        seterr(err, errlen, "%s: unknown value \"%s\"", key, buf);
        return -1;
    }
    *out = i;
    return 0;
}

static cJSON *js_parse(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    if (len == 0 || len > PROTO_MAX_JSON) {
        seterr(err, errlen, "JSON payload of %zu bytes (1..%d allowed)", len, PROTO_MAX_JSON);
        return NULL;
    }
    cJSON *o = cJSON_ParseWithLength((const char *)data, len);
    if (!o || !cJSON_IsObject(o)) {
        cJSON_Delete(o);
        seterr(err, errlen, "payload is not a JSON object");
        return NULL;
    }
    return o;
}

/* Adds a number; false on OOM. */
static bool js_add_num(cJSON *o, const char *key, double v)
{
    return cJSON_AddNumberToObject(o, key, v) != NULL;
}

/* Adds a double that survives the round trip bit for bit: cJSON's own
 * printer settles for 15 digits when they compare equal within an epsilon,
 * which would change render settings (and so the image) on the way. 17
 * significant digits always round-trip, and cJSON parses with strtod. */
static bool js_add_exact(cJSON *o, const char *key, double v)
{
    char buf[40];
    if (!isfinite(v))
        return false;
    snprintf(buf, sizeof buf, "%.17g", v);
    return cJSON_AddRawToObject(o, key, buf) != NULL;
}

/* ---- job JSON ------------------------------------------------------------- */

static cJSON *job_to_cjson(const proto_job_t *j)
{
    const render_settings_t *rs = &j->rs;
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    int aa = (int)rs->aa, accel = (int)j->accel, dbg = (int)rs->debug;
    bool ok = js_add_num(o, "width", rs->width) && js_add_num(o, "height", rs->height) &&
              cJSON_AddStringToObject(o, "aa", aa >= 0 && aa <= 2 ? aa_names[aa] : "?") &&
              js_add_num(o, "aa_grid", rs->aa_grid) &&
              js_add_exact(o, "aa_threshold", rs->aa_threshold) &&
              js_add_num(o, "aa_depth", rs->aa_depth) && js_add_num(o, "max_depth", rs->max_depth) &&
              js_add_exact(o, "cutoff", rs->cutoff) && cJSON_AddBoolToObject(o, "spd", rs->spd) &&
              js_add_num(o, "tex_filter", rs->tex_filter) &&
              cJSON_AddStringToObject(o, "debug", dbg >= 0 && dbg <= 2 ? debug_names[dbg] : "?") &&
              cJSON_AddStringToObject(o, "accel",
                                      accel >= 0 && accel <= 3 ? accel_names[accel] : "?") &&
              js_add_num(o, "bits", j->bits) && js_add_num(o, "band_rows", j->band_rows) &&
              js_add_num(o, "priority", j->priority) &&
              cJSON_AddStringToObject(o, "scene", j->scene) &&
              (!j->token[0] || cJSON_AddStringToObject(o, "token", j->token));
    if (!ok) {
        cJSON_Delete(o);
        return NULL;
    }
    return o;
}

static int job_from_cjson(const cJSON *o, proto_job_t *j, char *err, size_t errlen)
{
    proto_job_default(j);
    render_settings_t *rs = &j->rs;
    long long v;
    char e[192];
    e[0] = 0;
    int aa = (int)rs->aa, accel = (int)j->accel, dbg = (int)rs->debug;
    const cJSON *spd = cJSON_GetObjectItemCaseSensitive(o, "spd");
    if (js_int(o, "width", 1, PROTO_MAX_SIDE, false, &v, e, sizeof e) < 0)
        goto bad;
    rs->width = (int)v;
    if (js_int(o, "height", 1, PROTO_MAX_SIDE, false, &v, e, sizeof e) < 0)
        goto bad;
    rs->height = (int)v;
    if (js_enum(o, "aa", aa_names, 3, &aa, e, sizeof e) < 0)
        goto bad;
    rs->aa = (enum aa_mode)aa;
    v = rs->aa_grid;
    if (js_int(o, "aa_grid", 1, 16, true, &v, e, sizeof e) < 0)
        goto bad;
    rs->aa_grid = (int)v;
    if (js_num(o, "aa_threshold", 0, 1e30, &rs->aa_threshold, e, sizeof e) < 0)
        goto bad;
    v = rs->aa_depth;
    if (js_int(o, "aa_depth", 0, 6, true, &v, e, sizeof e) < 0)
        goto bad;
    rs->aa_depth = (int)v;
    v = rs->max_depth;
    if (js_int(o, "max_depth", 1, 64, true, &v, e, sizeof e) < 0)
        goto bad;
    rs->max_depth = (int)v;
    if (js_num(o, "cutoff", 0, 1, &rs->cutoff, e, sizeof e) < 0)
        goto bad;
    if (spd) {
        if (!cJSON_IsBool(spd)) {
            snprintf(e, sizeof e, "spd: expected true or false");
            goto bad;
        }
        rs->spd = cJSON_IsTrue(spd);
    }
    v = rs->tex_filter;
    if (js_int(o, "tex_filter", -1, 1, true, &v, e, sizeof e) < 0)
        goto bad;
    rs->tex_filter = (int)v;
    if (js_enum(o, "debug", debug_names, 3, &dbg, e, sizeof e) < 0)
        goto bad;
    rs->debug = (enum debug_view)dbg;
    if (js_enum(o, "accel", accel_names, 4, &accel, e, sizeof e) < 0)
        goto bad;
    j->accel = (enum accel_kind)accel;
    v = j->bits;
    if (js_int(o, "bits", 8, 16, true, &v, e, sizeof e) < 0)
        goto bad;
    j->bits = (int)v;
    v = 0;
    if (js_int(o, "band_rows", 0, PROTO_MAX_SIDE, true, &v, e, sizeof e) < 0)
        goto bad;
    j->band_rows = (int)v;
    v = 0;
    if (js_int(o, "priority", -1000, 1000, true, &v, e, sizeof e) < 0)
        goto bad;
    j->priority = (int)v;
    if (js_str(o, "scene", false, j->scene, sizeof j->scene, e, sizeof e) < 0)
        goto bad;
    if (js_str(o, "token", true, j->token, sizeof j->token, e, sizeof e) < 0)
        goto bad;
    return proto_job_check(j, err, errlen);
bad:
    seterr(err, errlen, "job: %s", e);
    return -1;
}

char *proto_job_to_json(const proto_job_t *j)
{
    cJSON *o = job_to_cjson(j);
    if (!o)
        return NULL;
    char *s = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    return s;
}

int proto_job_from_json(const char *text, size_t len, proto_job_t *j, char *err, size_t errlen)
{
    cJSON *o = js_parse((const uint8_t *)text, len, err, errlen);
    if (!o)
        return -1;
    int rc = job_from_cjson(o, j, err, errlen);
    cJSON_Delete(o);
    return rc;
}

/* ---- reply JSON ----------------------------------------------------------- */

static cJSON *counters_to_cjson(const counters_t *c)
{
    uint64_t v[COUNTERS_NFIELDS];
    memcpy(v, c, sizeof v);
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    for (size_t i = 0; i < COUNTERS_NFIELDS; i++) {
        if (!js_add_num(o, counters_names[i], (double)v[i])) {
            cJSON_Delete(o);
            return NULL;
        }
    }
    return o;
}

static int counters_from_cjson(const cJSON *o, counters_t *c, char *err, size_t errlen)
{
    uint64_t v[COUNTERS_NFIELDS];
    memset(v, 0, sizeof v);
    if (o) {
        if (!cJSON_IsObject(o)) {
            seterr(err, errlen, "counters: expected an object");
            return -1;
        }
        for (size_t i = 0; i < COUNTERS_NFIELDS; i++) {
            long long x = 0;
            if (js_int(o, counters_names[i], 0, 9007199254740992LL, true, &x, err, errlen) < 0)
                return -1;
            v[i] = (uint64_t)x;
        }
    }
    memcpy(c, v, sizeof v);
    return 0;
}

static cJSON *status_to_cjson(const proto_job_status_t *s)
{
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    cJSON *c = counters_to_cjson(&s->counters);
    bool ok = c && cJSON_AddItemToObject(o, "counters", c);
    if (!ok)
        cJSON_Delete(c);
    ok = ok && js_add_num(o, "id", (double)s->id) &&
         cJSON_AddStringToObject(o, "state", proto_job_state_name(s->state)) &&
         js_add_num(o, "width", s->width) && js_add_num(o, "height", s->height) &&
         js_add_num(o, "priority", s->priority) && js_add_num(o, "bands_done", s->bands_done) &&
         js_add_num(o, "bands_total", s->bands_total) && js_add_num(o, "rows_done", s->rows_done) &&
         js_add_num(o, "elapsed_s", s->elapsed_s) && js_add_num(o, "render_s", s->render_s) &&
         cJSON_AddStringToObject(o, "scene", s->scene) &&
         cJSON_AddStringToObject(o, "error", s->error);
    if (!ok) {
        cJSON_Delete(o);
        return NULL;
    }
    return o;
}

static int status_from_cjson(const cJSON *o, proto_job_status_t *s, char *err, size_t errlen)
{
    memset(s, 0, sizeof *s);
    if (!cJSON_IsObject(o)) {
        seterr(err, errlen, "jobs[]: expected objects");
        return -1;
    }
    long long v;
    char state[32] = "";
    if (js_int(o, "id", 0, 9007199254740992LL, false, &v, err, errlen) < 0)
        return -1;
    s->id = (uint64_t)v;
    if (js_str(o, "state", false, state, sizeof state, err, errlen) < 0)
        return -1;
    s->state = name_index(state_names, JOB_CANCELLED + 1, state);
    if (s->state < 0) {
        seterr(err, errlen, "state: unknown value");
        return -1;
    }
    if (js_int(o, "width", 0, PROTO_MAX_SIDE, false, &v, err, errlen) < 0)
        return -1;
    s->width = (int)v;
    if (js_int(o, "height", 0, PROTO_MAX_SIDE, false, &v, err, errlen) < 0)
        return -1;
    s->height = (int)v;
    v = 0;
    if (js_int(o, "priority", -1000, 1000, true, &v, err, errlen) < 0)
        return -1;
    s->priority = (int)v;
    if (js_int(o, "bands_done", 0, UINT32_MAX, false, &v, err, errlen) < 0)
        return -1;
    s->bands_done = (uint32_t)v;
    if (js_int(o, "bands_total", 0, UINT32_MAX, false, &v, err, errlen) < 0)
        return -1;
    s->bands_total = (uint32_t)v;
    if (js_int(o, "rows_done", 0, PROTO_MAX_SIDE, false, &v, err, errlen) < 0)
        return -1;
    s->rows_done = (uint32_t)v;
    if (js_num(o, "elapsed_s", 0, 1e12, &s->elapsed_s, err, errlen) < 0 ||
        js_num(o, "render_s", 0, 1e12, &s->render_s, err, errlen) < 0)
        return -1;
    if (js_str(o, "scene", true, s->scene, sizeof s->scene, err, errlen) < 0 ||
        js_str(o, "error", true, s->error, sizeof s->error, err, errlen) < 0)
        return -1;
    return counters_from_cjson(cJSON_GetObjectItemCaseSensitive(o, "counters"), &s->counters,
                               err, errlen);
}

static cJSON *worker_to_cjson(const proto_worker_info_t *w)
{
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    bool ok = js_add_num(o, "id", (double)w->id) && cJSON_AddStringToObject(o, "name", w->name) &&
              js_add_num(o, "threads", w->threads) && js_add_num(o, "credit", w->credit) &&
              js_add_num(o, "inflight", w->inflight) &&
              js_add_num(o, "bands_done", (double)w->bands_done) &&
              js_add_num(o, "last_seen_s", w->last_seen_s);
    if (!ok) {
        cJSON_Delete(o);
        return NULL;
    }
    return o;
}

static int worker_from_cjson(const cJSON *o, proto_worker_info_t *w, char *err, size_t errlen)
{
    memset(w, 0, sizeof *w);
    if (!cJSON_IsObject(o)) {
        seterr(err, errlen, "workers[]: expected objects");
        return -1;
    }
    long long v;
    if (js_int(o, "id", 0, 9007199254740992LL, false, &v, err, errlen) < 0)
        return -1;
    w->id = (uint64_t)v;
    if (js_str(o, "name", true, w->name, sizeof w->name, err, errlen) < 0)
        return -1;
    if (js_int(o, "threads", 0, PROTO_MAX_THREADS, false, &v, err, errlen) < 0)
        return -1;
    w->threads = (int)v;
    if (js_int(o, "credit", 0, PROTO_MAX_CREDIT, false, &v, err, errlen) < 0)
        return -1;
    w->credit = (int)v;
    if (js_int(o, "inflight", 0, PROTO_MAX_CREDIT, false, &v, err, errlen) < 0)
        return -1;
    w->inflight = (int)v;
    if (js_int(o, "bands_done", 0, 9007199254740992LL, false, &v, err, errlen) < 0)
        return -1;
    w->bands_done = (uint64_t)v;
    return js_num(o, "last_seen_s", 0, 1e12, &w->last_seen_s, err, errlen);
}

static cJSON *reply_to_cjson(const proto_reply_t *r)
{
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    if (!cJSON_AddBoolToObject(o, "ok", r->ok) || !cJSON_AddStringToObject(o, "error", r->error) ||
        !js_add_num(o, "job", (double)r->job))
        goto oom;
    if (r->jobs) {
        cJSON *a = cJSON_AddArrayToObject(o, "jobs");
        if (!a)
            goto oom;
        for (size_t i = 0; i < r->njobs; i++) {
            cJSON *s = status_to_cjson(&r->jobs[i]);
            if (!s || !cJSON_AddItemToArray(a, s)) {
                cJSON_Delete(s);
                goto oom;
            }
        }
    }
    if (r->workers) {
        cJSON *a = cJSON_AddArrayToObject(o, "workers");
        if (!a)
            goto oom;
        for (size_t i = 0; i < r->nworkers; i++) {
            cJSON *s = worker_to_cjson(&r->workers[i]);
            if (!s || !cJSON_AddItemToArray(a, s)) {
                cJSON_Delete(s);
                goto oom;
            }
        }
    }
    return o;
oom:
    cJSON_Delete(o);
    return NULL;
}

/* The optional list at key of a reply: *arr NULL when absent, else an
 * array of *n <= PROTO_MAX_JOBS_LISTED items. */
static int js_list(const cJSON *o, const char *key, const cJSON **arr, int *n, char *err,
                   size_t errlen)
{
    *arr = cJSON_GetObjectItemCaseSensitive(o, key);
    *n = 0;
    if (!*arr)
        return 0;
    *n = cJSON_GetArraySize(*arr);
    if (!cJSON_IsArray(*arr) || *n < 0 || *n > PROTO_MAX_JOBS_LISTED) {
        seterr(err, errlen, "reply: %s: expected an array of at most %d", key,
               PROTO_MAX_JOBS_LISTED);
        return -1;
    }
    return 0;
}

static int reply_from_cjson(const cJSON *o, proto_reply_t *r, char *err, size_t errlen)
{
    const cJSON *ok = cJSON_GetObjectItemCaseSensitive(o, "ok");
    if (!cJSON_IsBool(ok)) {
        seterr(err, errlen, "reply: ok: expected true or false");
        return -1;
    }
    r->ok = cJSON_IsTrue(ok);
    if (js_str(o, "error", true, r->error, sizeof r->error, err, errlen) < 0)
        return -1;
    long long v = 0;
    if (js_int(o, "job", 0, 9007199254740992LL, true, &v, err, errlen) < 0)
        return -1;
    r->job = (uint64_t)v;
    const cJSON *jobs, *ws, *it;
    int n;
    if (js_list(o, "jobs", &jobs, &n, err, errlen) < 0)
        return -1;
    if (jobs) {
        r->jobs = calloc((size_t)n + 1, sizeof *r->jobs);
        if (!r->jobs) {
            seterr(err, errlen, "out of memory");
            return -1;
        }
        cJSON_ArrayForEach(it, jobs)
        {
            if (status_from_cjson(it, &r->jobs[r->njobs], err, errlen) < 0)
                return -1;
            r->njobs++;
        }
    }
    if (js_list(o, "workers", &ws, &n, err, errlen) < 0)
        return -1;
    if (ws) {
        r->workers = calloc((size_t)n + 1, sizeof *r->workers);
        if (!r->workers) {
            seterr(err, errlen, "out of memory");
            return -1;
        }
        cJSON_ArrayForEach(it, ws)
        {
            if (worker_from_cjson(it, &r->workers[r->nworkers], err, errlen) < 0)
                return -1;
            r->nworkers++;
        }
    }
    return 0;
}

/* ---- encode --------------------------------------------------------------- */

/* Appends a cJSON object as text (frees o). */
static int add_json(frames_t *fr, cJSON *o)
{
    if (!o)
        return -1;
    char *s = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    if (!s)
        return -1;
    size_t n = strlen(s);
    if (n > PROTO_MAX_JSON) {
        free(s);
        return -1;
    }
    return frames_add_take(fr, s, n);
}

static int add_text(frames_t *fr, const char *s)
{
    return frames_add(fr, s, strnlen(s, PROTO_MAX_TEXT));
}

int proto_encode(const proto_msg_t *m, frames_t *fr)
{
    frames_init(fr);
    uint8_t cmd = (uint8_t)m->cmd;
    uint8_t b[PROTO_RESULT_HEAD_LEN];
    if (frames_add(fr, PROTO_HEADER, PROTO_HEADER_LEN) < 0 || frames_add(fr, &cmd, 1) < 0)
        goto fail;
    switch (m->cmd) {
    case PROTO_HELLO: {
        cJSON *o = cJSON_CreateObject();
        if (o && !(js_add_num(o, "threads", m->hello.threads) &&
                   js_add_num(o, "credit", m->hello.credit) &&
                   cJSON_AddStringToObject(o, "name", m->hello.name))) {
            cJSON_Delete(o);
            o = NULL;
        }
        if (add_json(fr, o) < 0)
            goto fail;
        break;
    }
    case PROTO_WELCOME: {
        cJSON *o = cJSON_CreateObject();
        if (o && !(js_add_num(o, "heartbeat_ms", m->welcome.heartbeat_ms) &&
                   js_add_num(o, "liveness", m->welcome.liveness) &&
                   js_add_num(o, "credit", m->welcome.credit))) {
            cJSON_Delete(o);
            o = NULL;
        }
        if (add_json(fr, o) < 0)
            goto fail;
        break;
    }
    case PROTO_W_HEARTBEAT:
    case PROTO_M_HEARTBEAT:
    case PROTO_BYE:
    case PROTO_WORKERS:
        break;
    case PROTO_GET_BUNDLE:
        if (frames_add(fr, m->hash, PROTO_HASH_LEN) < 0)
            goto fail;
        break;
    case PROTO_BUNDLE:
        if (frames_add(fr, m->hash, PROTO_HASH_LEN) < 0 ||
            frames_add_ref(fr, m->blob, m->blob_len) < 0)
            goto fail;
        break;
    case PROTO_TASK:
        put_u64(b, m->job);
        put_u32(b + 8, m->band);
        put_u32(b + 12, m->y0);
        put_u32(b + 16, m->y1);
        if (frames_add(fr, b, PROTO_TASK_HEAD_LEN) < 0 ||
            frames_add(fr, m->hash, PROTO_HASH_LEN) < 0 || add_json(fr, job_to_cjson(&m->jobspec)) < 0)
            goto fail;
        break;
    case PROTO_RESULT: {
        uint64_t c[COUNTERS_NFIELDS];
        memcpy(c, &m->counters, sizeof c);
        put_u64(b, m->job);
        put_u32(b + 8, m->band);
        put_u32(b + 12, m->y0);
        put_u32(b + 16, m->y1);
        put_u32(b + 20, m->width);
        put_u32(b + 24, (uint32_t)COUNTERS_NFIELDS);
        for (size_t i = 0; i < COUNTERS_NFIELDS; i++)
            put_u64(b + 28 + 8 * i, c[i]);
        /* microseconds, rounded to nearest so that decode + encode gives
         * the same bytes; 0 for a time that is not in [0, 1e12) s */
        double us = m->render_s > 0 && m->render_s < 1e12 ? m->render_s * 1e6 : 0;
        put_u64(b + 28 + 8 * COUNTERS_NFIELDS, (uint64_t)llround(us));
        if (frames_add(fr, b, PROTO_RESULT_HEAD_LEN) < 0 ||
            frames_add_ref(fr, m->blob, m->blob_len) < 0)
            goto fail;
        break;
    }
    case PROTO_FAIL:
        put_u64(b, m->job);
        put_u32(b + 8, m->band);
        if (frames_add(fr, b, 12) < 0 || add_text(fr, m->text) < 0)
            goto fail;
        break;
    case PROTO_W_CANCEL:
    case PROTO_CANCEL:
        put_u64(b, m->job);
        if (frames_add(fr, b, 8) < 0)
            goto fail;
        break;
    case PROTO_SUBMIT:
        if (add_json(fr, job_to_cjson(&m->jobspec)) < 0 ||
            frames_add(fr, m->hash, PROTO_HASH_LEN) < 0 ||
            frames_add_ref(fr, m->blob, m->blob_len) < 0)
            goto fail;
        break;
    case PROTO_STATUS:
        put_u64(b, m->job);
        if (frames_add(fr, b, m->has_job ? 8 : 0) < 0)
            goto fail;
        break;
    case PROTO_FETCH:
        put_u64(b, m->job);
        b[8] = (uint8_t)m->flags;
        if (frames_add(fr, b, 8) < 0 || frames_add(fr, b + 8, 1) < 0)
            goto fail;
        break;
    case PROTO_REPLY:
        if (add_json(fr, reply_to_cjson(&m->reply)) < 0)
            goto fail;
        if (m->blob && frames_add_ref(fr, m->blob, m->blob_len) < 0)
            goto fail;
        break;
    case PROTO_ERROR:
        if (add_text(fr, m->text) < 0)
            goto fail;
        break;
    default:
        goto fail;
    }
    return 0;
fail:
    frames_release(fr);
    return -1;
}

/* ---- decode --------------------------------------------------------------- */

/* Copies a text frame (any bytes; NULs and control characters become '?'). */
static void get_text(char *out, size_t outlen, const frame_t *f)
{
    size_t n = f->len < outlen - 1 ? f->len : outlen - 1;
    for (size_t i = 0; i < n; i++) {
        uint8_t c = f->data[i];
        out[i] = (c < 0x20 && c != '\n' && c != '\t') || c == 0x7f ? '?' : (char)c;
    }
    out[n] = 0;
}

/* Frames count must be exactly want (or want..want+1 when opt_last). */
static int need_frames(const frames_t *fr, int want, bool opt_last, const char *name, char *err,
                       size_t errlen)
{
    if (fr->n == want || (opt_last && fr->n == want + 1))
        return 0;
    seterr(err, errlen, "%s: %d frames, expected %d", name, fr->n, want);
    return -1;
}

static int need_len(const frame_t *f, size_t want, const char *what, char *err, size_t errlen)
{
    if (f->len == want)
        return 0;
    seterr(err, errlen, "%s: %zu bytes, expected %zu", what, f->len, want);
    return -1;
}

int proto_decode(const frames_t *fr, proto_msg_t *m, char *err, size_t errlen)
{
    proto_msg_init(m, 0);
    if (fr->n < 2) {
        seterr(err, errlen, "message of %d frames", fr->n);
        return PROTO_EBAD;
    }
    const frame_t *h = &fr->f[0];
    if (h->len != PROTO_HEADER_LEN || memcmp(h->data, PROTO_HEADER, PROTO_HEADER_LEN) != 0) {
        size_t idlen = strlen(PROTO_ID);
        if (h->len >= idlen && h->len <= 32 && memcmp(h->data, PROTO_ID, idlen) == 0) {
            char peer[40];
            get_text(peer, sizeof peer, h);
            seterr(err, errlen, "protocol version mismatch: peer speaks %s, this is %s", peer,
                   PROTO_HEADER);
            if (fr->n >= 3 && fr->f[1].len == 1 && fr->f[1].data[0] == PROTO_ERROR) {
                m->cmd = PROTO_ERROR;
                get_text(m->text, sizeof m->text, &fr->f[2]);
            }
            return PROTO_EVERSION;
        }
        seterr(err, errlen, "not a RAYFARM message");
        return PROTO_EBAD;
    }
    if (fr->f[1].len != 1) {
        seterr(err, errlen, "command frame of %zu bytes", fr->f[1].len);
        return PROTO_EBAD;
    }
    m->cmd = fr->f[1].data[0];
    const char *name = proto_cmd_name(m->cmd);
    const frame_t *p = &fr->f[2]; /* first payload frame (valid when n > 2) */
    cJSON *o = NULL;
    char e[200];
    e[0] = 0;
    long long v;
    switch (m->cmd) {
    case PROTO_HELLO:
        if (need_frames(fr, 3, false, name, err, errlen) < 0)
            return PROTO_EBAD;
        if (!(o = js_parse(p->data, p->len, e, sizeof e)))
            goto bad;
        if (js_int(o, "threads", 1, PROTO_MAX_THREADS, false, &v, e, sizeof e) < 0)
            goto bad;
        m->hello.threads = (int)v;
        v = m->hello.threads;
        if (js_int(o, "credit", 1, PROTO_MAX_CREDIT, true, &v, e, sizeof e) < 0)
            goto bad;
        m->hello.credit = (int)v;
        if (js_str(o, "name", true, m->hello.name, sizeof m->hello.name, e, sizeof e) < 0)
            goto bad;
        break;
    case PROTO_WELCOME:
        if (need_frames(fr, 3, false, name, err, errlen) < 0)
            return PROTO_EBAD;
        if (!(o = js_parse(p->data, p->len, e, sizeof e)))
            goto bad;
        if (js_int(o, "heartbeat_ms", 10, 3600000, false, &v, e, sizeof e) < 0)
            goto bad;
        m->welcome.heartbeat_ms = (int)v;
        if (js_int(o, "liveness", 1, 1000, false, &v, e, sizeof e) < 0)
            goto bad;
        m->welcome.liveness = (int)v;
        if (js_int(o, "credit", 1, PROTO_MAX_CREDIT, false, &v, e, sizeof e) < 0)
            goto bad;
        m->welcome.credit = (int)v;
        break;
    case PROTO_W_HEARTBEAT:
    case PROTO_M_HEARTBEAT:
    case PROTO_BYE:
    case PROTO_WORKERS:
        if (need_frames(fr, 2, false, name, err, errlen) < 0)
            return PROTO_EBAD;
        break;
    case PROTO_GET_BUNDLE:
        if (need_frames(fr, 3, false, name, err, errlen) < 0 ||
            need_len(p, PROTO_HASH_LEN, "hash", err, errlen) < 0)
            return PROTO_EBAD;
        memcpy(m->hash, p->data, PROTO_HASH_LEN);
        break;
    case PROTO_BUNDLE:
        if (need_frames(fr, 4, false, name, err, errlen) < 0 ||
            need_len(p, PROTO_HASH_LEN, "hash", err, errlen) < 0)
            return PROTO_EBAD;
        memcpy(m->hash, p->data, PROTO_HASH_LEN);
        m->blob = fr->f[3].data;
        m->blob_len = fr->f[3].len;
        break;
    case PROTO_TASK:
        if (need_frames(fr, 5, false, name, err, errlen) < 0 ||
            need_len(p, PROTO_TASK_HEAD_LEN, "task head", err, errlen) < 0 ||
            need_len(&fr->f[3], PROTO_HASH_LEN, "hash", err, errlen) < 0)
            return PROTO_EBAD;
        m->job = get_u64(p->data);
        m->band = get_u32(p->data + 8);
        m->y0 = get_u32(p->data + 12);
        m->y1 = get_u32(p->data + 16);
        memcpy(m->hash, fr->f[3].data, PROTO_HASH_LEN);
        if (!(o = js_parse(fr->f[4].data, fr->f[4].len, e, sizeof e)))
            goto bad;
        if (job_from_cjson(o, &m->jobspec, e, sizeof e) < 0)
            goto bad;
        if (m->y0 >= m->y1 || m->y1 > (uint32_t)m->jobspec.rs.height) {
            snprintf(e, sizeof e, "rows %u..%u outside the image", m->y0, m->y1);
            goto bad;
        }
        m->width = (uint32_t)m->jobspec.rs.width;
        break;
    case PROTO_RESULT: {
        if (need_frames(fr, 4, false, name, err, errlen) < 0 ||
            need_len(p, PROTO_RESULT_HEAD_LEN, "result head", err, errlen) < 0)
            return PROTO_EBAD;
        m->job = get_u64(p->data);
        m->band = get_u32(p->data + 8);
        m->y0 = get_u32(p->data + 12);
        m->y1 = get_u32(p->data + 16);
        m->width = get_u32(p->data + 20);
        if (get_u32(p->data + 24) != COUNTERS_NFIELDS) {
            snprintf(e, sizeof e, "%u counters, expected %zu", get_u32(p->data + 24),
                     (size_t)COUNTERS_NFIELDS);
            goto bad;
        }
        uint64_t c[COUNTERS_NFIELDS];
        for (size_t i = 0; i < COUNTERS_NFIELDS; i++)
            c[i] = get_u64(p->data + 28 + 8 * i);
        memcpy(&m->counters, c, sizeof c);
        uint64_t render_us = get_u64(p->data + 28 + 8 * COUNTERS_NFIELDS);
        if (render_us >= UINT64_C(1000000000000000000)) { /* 1e12 s: encode's range */
            snprintf(e, sizeof e, "render time %" PRIu64 " us out of range", render_us);
            goto bad;
        }
        m->render_s = (double)render_us * 1e-6;
        if (m->y0 >= m->y1 || m->y1 > PROTO_MAX_SIDE || m->width < 1 || m->width > PROTO_MAX_SIDE) {
            snprintf(e, sizeof e, "rows %u..%u width %u out of range", m->y0, m->y1, m->width);
            goto bad;
        }
        size_t want = (size_t)(m->y1 - m->y0) * m->width * 3 * 4;
        if (fr->f[3].len != want) {
            snprintf(e, sizeof e, "pixels: %zu bytes, expected %zu", fr->f[3].len, want);
            goto bad;
        }
        m->blob = fr->f[3].data;
        m->blob_len = fr->f[3].len;
        break;
    }
    case PROTO_FAIL:
        if (need_frames(fr, 4, false, name, err, errlen) < 0 ||
            need_len(p, 12, "fail head", err, errlen) < 0)
            return PROTO_EBAD;
        m->job = get_u64(p->data);
        m->band = get_u32(p->data + 8);
        get_text(m->text, sizeof m->text, &fr->f[3]);
        break;
    case PROTO_W_CANCEL:
    case PROTO_CANCEL:
        if (need_frames(fr, 3, false, name, err, errlen) < 0 ||
            need_len(p, 8, "job id", err, errlen) < 0)
            return PROTO_EBAD;
        m->job = get_u64(p->data);
        break;
    case PROTO_SUBMIT:
        if (need_frames(fr, 5, false, name, err, errlen) < 0 ||
            need_len(&fr->f[3], PROTO_HASH_LEN, "hash", err, errlen) < 0)
            return PROTO_EBAD;
        if (!(o = js_parse(p->data, p->len, e, sizeof e)))
            goto bad;
        if (job_from_cjson(o, &m->jobspec, e, sizeof e) < 0)
            goto bad;
        memcpy(m->hash, fr->f[3].data, PROTO_HASH_LEN);
        m->blob = fr->f[4].data;
        m->blob_len = fr->f[4].len;
        break;
    case PROTO_STATUS:
        if (need_frames(fr, 3, false, name, err, errlen) < 0)
            return PROTO_EBAD;
        if (p->len == 8) {
            m->has_job = true;
            m->job = get_u64(p->data);
        } else if (p->len != 0) {
            snprintf(e, sizeof e, "job id of %zu bytes", p->len);
            goto bad;
        }
        break;
    case PROTO_FETCH:
        if (need_frames(fr, 4, false, name, err, errlen) < 0 ||
            need_len(p, 8, "job id", err, errlen) < 0 ||
            need_len(&fr->f[3], 1, "flags", err, errlen) < 0)
            return PROTO_EBAD;
        m->job = get_u64(p->data);
        m->flags = fr->f[3].data[0];
        if (m->flags & ~PROTO_FETCH_PARTIAL) {
            snprintf(e, sizeof e, "unknown flags 0x%x", (unsigned)m->flags);
            goto bad;
        }
        break;
    case PROTO_REPLY:
        if (need_frames(fr, 3, true, name, err, errlen) < 0)
            return PROTO_EBAD;
        if (!(o = js_parse(p->data, p->len, e, sizeof e)))
            goto bad;
        if (reply_from_cjson(o, &m->reply, e, sizeof e) < 0) {
            proto_msg_release(m);
            goto bad;
        }
        if (fr->n == 4) {
            m->blob = fr->f[3].data;
            m->blob_len = fr->f[3].len;
        }
        break;
    case PROTO_ERROR:
        if (need_frames(fr, 3, false, name, err, errlen) < 0)
            return PROTO_EBAD;
        get_text(m->text, sizeof m->text, p);
        break;
    default:
        seterr(err, errlen, "unknown command 0x%02x", (unsigned)m->cmd);
        return PROTO_EBAD;
    }
    cJSON_Delete(o);
    return PROTO_OK;
bad:
    cJSON_Delete(o);
    seterr(err, errlen, "%s: %s", name, e);
    return PROTO_EBAD;
}
