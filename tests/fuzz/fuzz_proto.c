/*
 * fuzz_proto.c - libFuzzer target: the wire protocol decoder (proto_decode).
 * The input is cut into frames (fuzz.h has the layout). A message that
 * decodes must encode again, decode again, and encode to the same frames
 * (the codec is its own inverse on everything it accepts).
 */
#include "fuzz.h"

#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto.h"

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
    int cmd = m.cmd;
    char e2[512];
    e2[0] = 0;
    rc = FUZZ_ACCEPTED;
    if (proto_encode(&m, &once) < 0) {
        snprintf(err, errlen, "decoded %s does not encode", proto_cmd_name(cmd));
        rc = FUZZ_BROKEN;
    } else if (proto_decode(&once, &m2, e2, sizeof e2) != PROTO_OK) {
        snprintf(err, errlen, "re-encoded %s does not decode: %s", proto_cmd_name(cmd), e2);
        rc = FUZZ_BROKEN;
    } else if (m2.cmd != cmd) {
        snprintf(err, errlen, "%s decodes as %s after a re-encode", proto_cmd_name(cmd),
                 proto_cmd_name(m2.cmd));
        rc = FUZZ_BROKEN;
    } else if (proto_encode(&m2, &twice) < 0 || !fuzz_frames_equal(&once, &twice)) {
        snprintf(err, errlen, "%s: encode(decode(encode(m))) differs from encode(m)",
                 proto_cmd_name(cmd));
        rc = FUZZ_BROKEN;
    }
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
