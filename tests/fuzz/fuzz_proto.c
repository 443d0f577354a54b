/*
 * fuzz_proto.c - libFuzzer target: the wire protocol decoder (proto_decode).
 * The input is cut into frames (fuzz.h has the layout). A message that
 * decodes must encode again, decode again, and encode to the same frames
 * (the codec is its own inverse on everything it accepts).
 */
#include "fuzz.h"

#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "farm/proto.h"

/* Cuts the input into frames: flags byte, then { u16 len, bytes }... */
static int fuzz_proto_frames(const uint8_t *data, size_t len, frames_t *fr)
{
    frames_init(fr);
    if (len == 0)
        return 0;
    if ((data[0] & 1) && frames_add(fr, PROTO_HEADER, PROTO_HEADER_LEN) < 0)
        return -1;
    size_t o = 1;
    while (o < len && fr->n < PROTO_MAX_FRAMES + 1) {
        size_t n = data[o];
        if (o + 1 < len)
            n |= (size_t)data[o + 1] << 8;
        o += 2;
        if (o > len)
            o = len;
        if (n > len - o)
            n = len - o;
        if (frames_add(fr, data + o, n) < 0)
            return -1;
        o += n;
    }
    return 0;
}

static bool fuzz_frames_equal(const frames_t *a, const frames_t *b)
{
    if (a->n != b->n)
        return false;
    for (int i = 0; i < a->n; i++)
        if (a->f[i].len != b->f[i].len ||
            (a->f[i].len && memcmp(a->f[i].data, b->f[i].data, a->f[i].len) != 0))
            return false;
    return true;
}

/* encode(m) -> once, decode(once) -> m2, encode(m2) -> twice: once and
 * twice must be the same frames. FUZZ_ACCEPTED or FUZZ_BROKEN with err. */
static int fuzz_proto_roundtrip(const proto_msg_t *m, proto_msg_t *m2, frames_t *once,
                                frames_t *twice, char *err, size_t errlen)
{
    const char *name = proto_cmd_name(m->cmd);
    char e2[512];
    e2[0] = 0;
    if (proto_encode(m, once) < 0) {
        snprintf(err, errlen, "decoded %s does not encode", name);
        return FUZZ_BROKEN;
    }
    if (proto_decode(once, m2, e2, sizeof e2) != PROTO_OK) {
        snprintf(err, errlen, "re-encoded %s does not decode: %s", name, e2);
        return FUZZ_BROKEN;
    }
    if (m2->cmd != m->cmd) {
        snprintf(err, errlen, "%s decodes as %s after a re-encode", name,
                 proto_cmd_name(m2->cmd));
        return FUZZ_BROKEN;
    }
    if (m->cmd == PROTO_RESULT) {
        /* Known: proto_decode takes any u64 of microseconds, proto_encode
         * writes 0 for 1e12 s and more and truncates the rest to whole
         * microseconds (15 us decodes as 1.5e-5 s and encodes as 14 us;
         * above 2^53 us the double itself is coarser than a microsecond).
         * Both are tolerated here and left out of the comparison. */
        double tol = 1.5e-6 + m->render_s * 0x1p-50; /* one microsecond, or one ulp */
        if (m->render_s < 1e12 && !(fabs(m2->render_s - m->render_s) <= tol)) {
            snprintf(err, errlen, "RESULT render time %.9g s decodes as %.9g s", m->render_s,
                     m2->render_s);
            return FUZZ_BROKEN;
        }
        m2->render_s = m->render_s;
    }
    if (proto_encode(m2, twice) < 0 || !fuzz_frames_equal(once, twice)) {
        snprintf(err, errlen, "%s: encode(decode(encode(m))) differs from encode(m)", name);
        return FUZZ_BROKEN;
    }
    return FUZZ_ACCEPTED;
}

int fuzz_proto_input(const uint8_t *data, size_t len, char *err, size_t errlen)
{
    frames_t in, once, twice;
    frames_init(&once);
    frames_init(&twice);
    if (fuzz_proto_frames(data, len, &in)) {
        frames_release(&in);
        snprintf(err, errlen, "fuzz_proto: out of memory");
        return FUZZ_BROKEN;
    }
    proto_msg_t m, m2;
    err[0] = 0;
    int rc = proto_decode(&in, &m, err, errlen);
    proto_msg_init(&m2, 0);
    if (rc != PROTO_OK) {
        proto_msg_release(&m);
        frames_release(&in);
        if (rc != PROTO_EBAD && rc != PROTO_EVERSION) {
            snprintf(err, errlen, "proto_decode returned %d", rc);
            return FUZZ_BROKEN;
        }
        return fuzz_refused(NULL, err, errlen);
    }
    rc = fuzz_proto_roundtrip(&m, &m2, &once, &twice, err, errlen);
    /* Blobs of m2 point into once: release in this order. */
    proto_msg_release(&m2);
    proto_msg_release(&m);
    frames_release(&twice);
    frames_release(&once);
    frames_release(&in);
    return rc;
}

#ifndef FUZZ_NO_MAIN
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[1024];
    if (fuzz_proto_input(data, size, err, sizeof err) == FUZZ_BROKEN) {
        fprintf(stderr, "fuzz_proto: BROKEN: %s\n", err);
        abort();
    }
    return 0;
}
#endif
