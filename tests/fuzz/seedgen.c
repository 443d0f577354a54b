/*
 * seedgen.c - writes the seed corpora of fuzz_proto and fuzz_bundle
 * (tests/corpus/fuzz_proto/, tests/corpus/fuzz_bundle/) with the real
 * encoders, so every seed is a message or bundle rayfarm itself sends.
 * Not part of any build; run by hand from the repository root:
 *
 *   cc -std=c11 -D_POSIX_C_SOURCE=200809L -Icommon -I/usr/include/cjson \
 *      tests/fuzz/seedgen.c build/librayfarm.a -lzmq -lsodium -lpng -lcjson -lpthread -lm \
 *      -o /tmp/seedgen && /tmp/seedgen
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "farm/bundle.h"
#include "farm/proto.h"
#include "load/assets.h"

static void write_file(const char *path, const uint8_t *data, size_t len)
{
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(data, 1, len, f) != len || fclose(f) != 0) {
        fprintf(stderr, "seedgen: cannot write %s\n", path);
        exit(1);
    }
}

/* Frames in the fuzz_proto layout (fuzz.h): flags, { u16 len, bytes }. */
static void write_frames(const char *name, const frames_t *fr, int skip_header)
{
    uint8_t *buf = malloc(1 << 20);
    size_t o = 0;
    buf[o++] = (uint8_t)(skip_header ? 1 : 0);
    for (int i = skip_header ? 1 : 0; i < fr->n; i++) {
        size_t n = fr->f[i].len;
        buf[o++] = (uint8_t)n;
        buf[o++] = (uint8_t)(n >> 8);
        memcpy(buf + o, fr->f[i].data, n);
        o += n;
    }
    char path[256];
    snprintf(path, sizeof path, "tests/corpus/fuzz_proto/%s", name);
    write_file(path, buf, o);
    free(buf);
}

static void msg(const char *name, proto_msg_t *m)
{
    frames_t fr;
    if (proto_encode(m, &fr) < 0) {
        fprintf(stderr, "seedgen: cannot encode %s\n", name);
        exit(1);
    }
    write_frames(name, &fr, 1);
    frames_release(&fr);
}

static void bundle(const char *name, const char *const *names, const char *const *texts, int n)
{
    assets_t a;
    assets_init_bundle(&a);
    for (int i = 0; i < n; i++)
        assets_add(&a, names[i], (const uint8_t *)texts[i], strlen(texts[i]));
    uint8_t *blob, hash[BUNDLE_HASH_LEN];
    size_t len;
    char err[256];
    if (bundle_pack(&a, &blob, &len, hash, err, sizeof err) < 0) {
        fprintf(stderr, "seedgen: %s\n", err);
        exit(1);
    }
    char path[256];
    snprintf(path, sizeof path, "tests/corpus/fuzz_bundle/%s", name);
    write_file(path, blob, len);
    free(blob);
    assets_release(&a);
}

int main(void)
{
    proto_msg_t m;
    proto_msg_init(&m, PROTO_HELLO);
    m.hello.threads = 4;
    m.hello.credit = 8;
    snprintf(m.hello.name, sizeof m.hello.name, "host:1234");
    msg("hello", &m);

    proto_msg_init(&m, PROTO_WELCOME);
    m.welcome.heartbeat_ms = 1000;
    m.welcome.liveness = 3;
    m.welcome.credit = 8;
    msg("welcome", &m);

    proto_msg_init(&m, PROTO_W_HEARTBEAT);
    msg("w_heartbeat", &m);

    proto_msg_init(&m, PROTO_GET_BUNDLE);
    memset(m.hash, 0xab, sizeof m.hash);
    msg("get_bundle", &m);

    static const uint8_t blob[] = "RFBNDL01 and more";
    proto_msg_init(&m, PROTO_BUNDLE);
    memset(m.hash, 0x11, sizeof m.hash);
    m.blob = blob;
    m.blob_len = sizeof blob - 1;
    msg("bundle", &m);

    proto_msg_init(&m, PROTO_TASK);
    m.job = 7;
    m.band = 2;
    m.y0 = 10;
    m.y1 = 20;
    memset(m.hash, 0x22, sizeof m.hash);
    snprintf(m.jobspec.scene, sizeof m.jobspec.scene, "seed.json");
    m.jobspec.rs.aa = AA_WHITTED;
    msg("task", &m);

    float px[2 * 3 * 3];
    for (int i = 0; i < 18; i++)
        px[i] = (float)i / 17.0f;
    uint8_t wire[sizeof px];
    proto_put_floats(wire, px, 18);
    proto_msg_init(&m, PROTO_RESULT);
    m.job = 7;
    m.band = 2;
    m.y0 = 10;
    m.y1 = 12;
    m.width = 3;
    m.counters.primary = 6;
    m.render_s = 0.25;
    m.blob = wire;
    m.blob_len = sizeof wire;
    msg("result", &m);

    proto_msg_init(&m, PROTO_FAIL);
    m.job = 7;
    m.band = 3;
    snprintf(m.text, sizeof m.text, "seed.json: objects[0].radius: expected a number > 0");
    msg("fail", &m);

    proto_msg_init(&m, PROTO_W_CANCEL);
    m.job = 9;
    msg("w_cancel", &m);

    proto_msg_init(&m, PROTO_SUBMIT);
    snprintf(m.jobspec.scene, sizeof m.jobspec.scene, "balls.nff");
    m.jobspec.priority = 5;
    m.jobspec.bits = 16;
    memset(m.hash, 0x33, sizeof m.hash);
    m.blob = blob;
    m.blob_len = sizeof blob - 1;
    msg("submit", &m);

    proto_msg_init(&m, PROTO_STATUS);
    m.has_job = true;
    m.job = 3;
    msg("status", &m);
    proto_msg_init(&m, PROTO_STATUS);
    msg("status_all", &m);

    proto_msg_init(&m, PROTO_FETCH);
    m.job = 3;
    m.flags = PROTO_FETCH_PARTIAL;
    msg("fetch", &m);

    proto_job_status_t js;
    memset(&js, 0, sizeof js);
    js.id = 3;
    js.state = JOB_RUNNING;
    js.width = 320;
    js.height = 240;
    js.bands_done = 4;
    js.bands_total = 10;
    js.rows_done = 96;
    js.counters.shadow = 12345;
    js.elapsed_s = 1.5;
    snprintf(js.scene, sizeof js.scene, "seed.json");
    proto_worker_info_t wi;
    memset(&wi, 0, sizeof wi);
    wi.id = 1;
    snprintf(wi.name, sizeof wi.name, "host:99");
    wi.threads = 2;
    wi.credit = 4;
    wi.inflight = 1;
    wi.bands_done = 17;
    wi.last_seen_s = 0.5;
    proto_msg_init(&m, PROTO_REPLY);
    m.reply.ok = true;
    m.reply.jobs = &js;
    m.reply.njobs = 1;
    m.reply.workers = &wi;
    m.reply.nworkers = 1;
    static const uint8_t png[] = "\x89PNG\r\n\x1a\n";
    m.blob = png;
    m.blob_len = 8;
    msg("reply", &m);

    proto_msg_init(&m, PROTO_ERROR);
    snprintf(m.text, sizeof m.text, "protocol version mismatch");
    msg("error", &m);

    /* another version's ERROR, header written out */
    frames_t fr;
    frames_init(&fr);
    frames_add(&fr, "RAYFARM01", 9); /* version 1 */
    uint8_t cmd = PROTO_ERROR;
    frames_add(&fr, &cmd, 1);
    frames_add(&fr, "upgrade", 7);
    write_frames("version_mismatch", &fr, 0);
    frames_release(&fr);

    static const char *const n1[] = {"s.json"};
    static const char *const t1[] = {
        "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], "
        "\"fov\": 40, \"width\": 8, \"height\": 6}, \"lights\": [{\"position\": [3, 3, 3]}], "
        "\"objects\": [{\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 1}]}"};
    bundle("json_only", n1, t1, 1);
    static const char *const n2[] = {"scene.json", "meshes/tri.obj"};
    static const char *const t2[] = {
        "{\"camera\": {\"eye\": [0, 0, 5], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], "
        "\"fov\": 40, \"width\": 8, \"height\": 6}, "
        "\"objects\": [{\"type\": \"mesh\", \"file\": \"meshes/tri.obj\"}]}",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"};
    bundle("json_mesh", n2, t2, 2);
    static const char *const n3[] = {"b.nff"};
    static const char *const t3[] = {"v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 40\n"
                                     "resolution 8 8\nl 3 3 3\nf 1 0 0 1 0 0 0 1\ns 0 0 0 1\n"};
    bundle("nff", n3, t3, 1);
    static const char *const n4[] = {"x.json", "y.obj"};
    static const char *const t4[] = {"{\"objects\": 3}", "f 1 2 3\n"};
    bundle("bad_scene", n4, t4, 2);
    static const char *const n5[] = {"notes.txt"};
    static const char *const t5[] = {"hello"};
    bundle("unknown_ext", n5, t5, 1);
    return 0;
}
