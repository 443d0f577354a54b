/* bundle.c - scene bundles. See bundle.h. */
#include "base/le.h"
#include "farm/bundle.h"

#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sodium.h>

#define HEAD_LEN 12     /* magic + count */
#define ITEM_HEAD_LEN 12 /* name_len + data_len */

void bundle_hash(const uint8_t *blob, size_t len, uint8_t hash[BUNDLE_HASH_LEN])
{
    crypto_generichash(hash, BUNDLE_HASH_LEN, blob, len, NULL, 0);
}

void bundle_hash_hex(const uint8_t hash[BUNDLE_HASH_LEN], char out[2 * BUNDLE_HASH_LEN + 1])
{
    static const char hex[] = "0123456789abcdef";
    for (int i = 0; i < BUNDLE_HASH_LEN; i++) {
        out[2 * i] = hex[hash[i] >> 4];
        out[2 * i + 1] = hex[hash[i] & 15];
    }
    out[2 * BUNDLE_HASH_LEN] = 0;
}

/* A name a bundle may hold: 1..BUNDLE_MAX_NAME bytes, no NUL or control
 * characters, not absolute, no ".." component or substring. */
static bool name_ok(const uint8_t *p, size_t n)
{
    if (n == 0 || n > BUNDLE_MAX_NAME || p[0] == '/' || p[0] == '\\')
        return false;
    for (size_t i = 0; i < n; i++) {
        if (p[i] < 0x20 || p[i] == 0x7f)
            return false;
        if (i + 1 < n && p[i] == '.' && p[i + 1] == '.')
            return false;
    }
    return true;
}

int bundle_pack(const assets_t *a, uint8_t **out, size_t *len, uint8_t hash[BUNDLE_HASH_LEN],
                char *err, size_t errlen)
{
    *out = NULL;
    *len = 0;
    if (a->nitems == 0 || a->nitems > BUNDLE_MAX_ITEMS) {
        snprintf(err, errlen, "bundle: %zu files (1..%d allowed)", a->nitems, BUNDLE_MAX_ITEMS);
        return -1;
    }
    size_t total = HEAD_LEN;
    for (size_t i = 0; i < a->nitems; i++) {
        const asset_t *it = &a->items[i];
        size_t n = it->name ? strlen(it->name) : 0;
        if (!name_ok((const uint8_t *)it->name, n)) {
            snprintf(err, errlen, "bundle: bad file name \"%s\"", it->name ? it->name : "");
            return -1;
        }
        if (it->len > SIZE_MAX - total - ITEM_HEAD_LEN - n) {
            snprintf(err, errlen, "bundle: too large");
            return -1;
        }
        total += ITEM_HEAD_LEN + n + it->len;
    }
    uint8_t *b = malloc(total);
    if (!b) {
        snprintf(err, errlen, "bundle: out of memory (%zu bytes)", total);
        return -1;
    }
    memcpy(b, BUNDLE_MAGIC, 8);
    put_u32(b + 8, (uint32_t)a->nitems);
    size_t o = HEAD_LEN;
    for (size_t i = 0; i < a->nitems; i++) {
        const asset_t *it = &a->items[i];
        size_t n = strlen(it->name);
        put_u32(b + o, (uint32_t)n);
        put_u64(b + o + 4, (uint64_t)it->len);
        o += ITEM_HEAD_LEN;
        memcpy(b + o, it->name, n);
        o += n;
        if (it->len)
            memcpy(b + o, it->data, it->len);
        o += it->len;
    }
    bundle_hash(b, total, hash);
    *out = b;
    *len = total;
    return 0;
}

/* Walks the items, calling visit for each (NULL: only validates). */
typedef int (*visit_fn)(void *ctx, const uint8_t *name, size_t nlen, const uint8_t *data,
                        size_t dlen);

static int walk(const uint8_t *blob, size_t len, visit_fn visit, void *ctx, char *err,
                size_t errlen)
{
    if (!blob || len < HEAD_LEN || memcmp(blob, BUNDLE_MAGIC, 8) != 0) {
        snprintf(err, errlen, "bundle: not a bundle (bad magic)");
        return -1;
    }
    uint32_t count = get_u32(blob + 8);
    if (count == 0 || count > BUNDLE_MAX_ITEMS) {
        snprintf(err, errlen, "bundle: %u files (1..%d allowed)", count, BUNDLE_MAX_ITEMS);
        return -1;
    }
    size_t o = HEAD_LEN;
    for (uint32_t i = 0; i < count; i++) {
        if (len - o < ITEM_HEAD_LEN) {
            snprintf(err, errlen, "bundle: truncated at item %u", i);
            return -1;
        }
        uint32_t nlen = get_u32(blob + o);
        uint64_t dlen = get_u64(blob + o + 4);
        o += ITEM_HEAD_LEN;
        if (nlen == 0 || nlen > BUNDLE_MAX_NAME || nlen > len - o) {
            snprintf(err, errlen, "bundle: item %u: bad name length %u", i, nlen);
            return -1;
        }
        const uint8_t *name = blob + o;
        if (!name_ok(name, nlen)) {
            snprintf(err, errlen, "bundle: item %u: refused name", i);
            return -1;
        }
        o += nlen;
        if (dlen > (uint64_t)(len - o)) {
            snprintf(err, errlen, "bundle: item %u: %llu bytes but %zu left", i,
                     (unsigned long long)dlen, len - o);
            return -1;
        }
        if (visit && visit(ctx, name, nlen, blob + o, (size_t)dlen) < 0) {
            snprintf(err, errlen, "bundle: item %u: duplicate name or out of memory", i);
            return -1;
        }
        o += (size_t)dlen;
    }
    if (o != len) {
        snprintf(err, errlen, "bundle: %zu trailing bytes", len - o);
        return -1;
    }
    return 0;
}

static int add_item(void *ctx, const uint8_t *name, size_t nlen, const uint8_t *data, size_t dlen)
{
    assets_t *a = ctx;
    char buf[BUNDLE_MAX_NAME + 1];
    memcpy(buf, name, nlen);
    buf[nlen] = 0;
    for (size_t i = 0; i < a->nitems; i++)
        if (strcmp(a->items[i].name, buf) == 0)
            return -1;
    return assets_add(a, buf, data, dlen);
}

int bundle_unpack(const uint8_t *blob, size_t len, const uint8_t *want_hash, assets_t *a,
                  char *err, size_t errlen)
{
    assets_init_bundle(a);
    if (want_hash) {
        uint8_t h[BUNDLE_HASH_LEN];
        bundle_hash(blob, len, h);
        if (sodium_memcmp(h, want_hash, BUNDLE_HASH_LEN) != 0) {
            snprintf(err, errlen, "bundle: content does not match its hash");
            return -1;
        }
    }
    if (walk(blob, len, NULL, NULL, err, errlen) < 0 || walk(blob, len, add_item, a, err, errlen) < 0) {
        assets_release(a);
        assets_init_bundle(a);
        return -1;
    }
    return 0;
}

int bundle_main_name(const uint8_t *blob, size_t len, char *buf, size_t buflen)
{
    char err[128];
    if (walk(blob, len, NULL, NULL, err, sizeof err) < 0)
        return -1;
    uint32_t nlen = get_u32(blob + HEAD_LEN);
    if (nlen + 1 > buflen)
        return -1;
    memcpy(buf, blob + HEAD_LEN + ITEM_HEAD_LEN, nlen);
    buf[nlen] = 0;
    return 0;
}
