/*
 * test_bundle.c - scene bundles: pack/unpack round trips, hashes, and the
 * refusal of every malformed blob; a real scene loaded from its bundle.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include <stdio.h>

#include "farm/bundle.h"
#include "load/assets.h"
#include "load/scene_load.h"
#include "render/render.h"
#include "support/commit.h"

static void put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static void put_u64(uint8_t *p, uint64_t v)
{
    for (int i = 0; i < 8; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static void pack3(uint8_t **blob, size_t *len, uint8_t *hash)
{
    assets_t a;
    assets_init_bundle(&a);
    assert_int_equal(assets_add(&a, "scene.json", (const uint8_t *)"{}", 2), 0);
    assert_int_equal(assets_add(&a, "meshes/cube.obj", (const uint8_t *)"v 0 0 0\n", 8), 0);
    assert_int_equal(assets_add(&a, "empty.png", NULL, 0), 0);
    char err[256];
    assert_int_equal(bundle_pack(&a, blob, len, hash, err, sizeof err), 0);
    assets_release(&a);
}

static void test_roundtrip(void **state)
{
    (void)state;
    uint8_t *blob, hash[BUNDLE_HASH_LEN], h2[BUNDLE_HASH_LEN];
    size_t len;
    pack3(&blob, &len, hash);
    bundle_hash(blob, len, h2);
    assert_memory_equal(hash, h2, BUNDLE_HASH_LEN);
    assets_t a;
    char err[256];
    assert_int_equal(bundle_unpack(blob, len, hash, &a, err, sizeof err), 0);
    assert_int_equal(a.mode, ASSETS_BUNDLE);
    assert_int_equal(a.nitems, 3);
    const uint8_t *d;
    size_t n;
    assert_int_equal(assets_read(&a, "meshes/cube.obj", &d, &n, err, sizeof err), 0);
    assert_int_equal(n, 8);
    assert_memory_equal(d, "v 0 0 0\n", 8);
    assert_int_equal(assets_read(&a, "empty.png", &d, &n, err, sizeof err), 0);
    assert_int_equal(n, 0);
    /* A name that is not in the bundle is never looked up on disk. */
    assert_int_equal(assets_read(&a, "Makefile", &d, &n, err, sizeof err), -1);
    assets_release(&a);
    char name[64];
    assert_int_equal(bundle_main_name(blob, len, name, sizeof name), 0);
    assert_string_equal(name, "scene.json");
    assert_int_equal(bundle_main_name(blob, len, name, 5), -1); /* too small */
    char hex[2 * BUNDLE_HASH_LEN + 1];
    bundle_hash_hex(hash, hex);
    assert_int_equal(strlen(hex), 64);
    /* Same content, same hash: packing is deterministic. */
    uint8_t *blob2, hash2[BUNDLE_HASH_LEN];
    size_t len2;
    pack3(&blob2, &len2, hash2);
    assert_int_equal(len, len2);
    assert_memory_equal(hash, hash2, BUNDLE_HASH_LEN);
    free(blob2);
    free(blob);
}

static void test_hash_and_truncation(void **state)
{
    (void)state;
    uint8_t *blob, hash[BUNDLE_HASH_LEN];
    size_t len;
    pack3(&blob, &len, hash);
    assets_t a;
    char err[256];
    /* Any flipped byte breaks the hash. */
    for (size_t i = 0; i < len; i++) {
        blob[i] ^= 0x40;
        assert_int_equal(bundle_unpack(blob, len, hash, &a, err, sizeof err), -1);
        assert_int_equal(a.nitems, 0);
        blob[i] ^= 0x40;
    }
    /* Every truncation is refused, with or without a hash to check. */
    for (size_t cut = 0; cut < len; cut++) {
        assert_int_equal(bundle_unpack(blob, cut, NULL, &a, err, sizeof err), -1);
        assert_int_equal(bundle_unpack(blob, cut, hash, &a, err, sizeof err), -1);
    }
    /* Trailing bytes too. */
    uint8_t *longer = malloc(len + 1);
    assert_non_null(longer);
    memcpy(longer, blob, len);
    longer[len] = 0;
    assert_int_equal(bundle_unpack(longer, len + 1, NULL, &a, err, sizeof err), -1);
    assert_non_null(strstr(err, "trailing"));
    free(longer);
    assert_int_equal(bundle_unpack(NULL, 0, NULL, &a, err, sizeof err), -1);
    free(blob);
}

/* A hand-made blob of one item with the given name and declared sizes. */
static size_t craft(uint8_t *b, uint32_t count, const char *name, uint32_t nlen, uint64_t dlen,
                    size_t data_present)
{
    memcpy(b, BUNDLE_MAGIC, 8);
    put_u32(b + 8, count);
    put_u32(b + 12, nlen);
    put_u64(b + 16, dlen);
    memcpy(b + 24, name, strlen(name));
    memset(b + 24 + strlen(name), 'x', data_present);
    return 24 + strlen(name) + data_present;
}

static void test_malformed(void **state)
{
    (void)state;
    uint8_t b[1024];
    assets_t a;
    char err[256];
    size_t n = craft(b, 1, "a.json", 6, 3, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), 0); /* the control */
    assets_release(&a);
    n = craft(b, 0, "a.json", 6, 3, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1); /* no items */
    n = craft(b, BUNDLE_MAX_ITEMS + 1, "a.json", 6, 3, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1);
    n = craft(b, 2, "a.json", 6, 3, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1); /* item missing */
    n = craft(b, 1, "a.json", 0, 3, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1); /* empty name */
    n = craft(b, 1, "a.json", 600, 3, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1); /* name too long */
    n = craft(b, 1, "a.json", 0xffffffffu, 3, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1);
    n = craft(b, 1, "a.json", 6, 4, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1); /* data short */
    n = craft(b, 1, "a.json", 6, UINT64_MAX, 3);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1); /* overflow */
    const char *bad_names[] = {"../etc/passwd", "/etc/passwd", "a/../../b", "a\nb", "\\x"};
    for (size_t i = 0; i < sizeof bad_names / sizeof bad_names[0]; i++) {
        n = craft(b, 1, bad_names[i], (uint32_t)strlen(bad_names[i]), 1, 1);
        assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1);
    }
    /* A NUL inside the name. */
    n = craft(b, 1, "ab", 2, 0, 0);
    b[24] = 0;
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1);
    /* Bad magic. */
    n = craft(b, 1, "a.json", 6, 3, 3);
    b[0] = 'X';
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1);
    char name[32];
    assert_int_equal(bundle_main_name(b, n, name, sizeof name), -1);

    /* Duplicate names (assets_add would merge them: craft the blob). */
    n = craft(b, 2, "a.json", 6, 1, 1);
    memcpy(b + n, b + 12, n - 12); /* the same item again */
    n += n - 12;
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1);
    assert_non_null(strstr(err, "duplicate"));
    put_u32(b + 8, 1);
    assert_int_equal(bundle_unpack(b, n, NULL, &a, err, sizeof err), -1); /* trailing */

    assets_t d;
    uint8_t *blob, hash[BUNDLE_HASH_LEN];
    size_t len;
    /* Packing refuses what unpacking would. */
    assets_init_bundle(&d);
    assert_int_equal(bundle_pack(&d, &blob, &len, hash, err, sizeof err), -1); /* empty */
    assets_add(&d, "ok.json", (const uint8_t *)"1", 1);
    free(d.items[0].name);
    d.items[0].name = malloc(8);
    memcpy(d.items[0].name, "../x", 5);
    assert_int_equal(bundle_pack(&d, &blob, &len, hash, err, sizeof err), -1);
    assets_release(&d);
}

/* The client's path: a scene with image textures read through a recording
 * reader, packed, unpacked and loaded from memory alone renders the same
 * band bit for bit. */
static void test_scene_from_bundle(void **state)
{
    (void)state;
    assets_t rec;
    char err[512];
    assets_init_fs(&rec, "scenes", 1);
    scene_t *s1 = scene_load("textures.json", &rec, NULL, err, sizeof err);
    if (!s1)
        fail_msg("%s", err);
    assert_true(rec.nitems >= 2); /* the scene and its PNG files */
    assert_string_equal(rec.items[0].name, "textures.json");
    uint8_t *blob, hash[BUNDLE_HASH_LEN];
    size_t len;
    assert_int_equal(bundle_pack(&rec, &blob, &len, hash, err, sizeof err), 0);
    assets_release(&rec);

    assets_t bun;
    assert_int_equal(bundle_unpack(blob, len, hash, &bun, err, sizeof err), 0);
    scene_t *s2 = scene_load("textures.json", &bun, NULL, err, sizeof err);
    if (!s2)
        fail_msg("%s", err);
    assets_release(&bun);
    accel_t *a1 = test_commit(s1, ACCEL_BVH), *a2 = test_commit(s2, ACCEL_BVH);
    assert_int_equal(s1->ntris, s2->ntris);
    assert_int_equal(s1->ntextures, s2->ntextures);
    render_settings_t rs;
    render_settings_default(&rs);
    rs.width = 64;
    rs.height = 48;
    assert_int_equal(render_settings_resolve(&rs, s1, err, sizeof err), 0);
    size_t n = (size_t)rs.width * 8 * 3;
    float *p1 = calloc(n, sizeof *p1), *p2 = calloc(n, sizeof *p2);
    counters_t c1, c2;
    memset(&c1, 0, sizeof c1);
    memset(&c2, 0, sizeof c2);
    assert_int_equal(tile_render(s1, a1, &rs, 20, 28, p1, &c1), 0);
    assert_int_equal(tile_render(s2, a2, &rs, 20, 28, p2, &c2), 0);
    assert_memory_equal(p1, p2, n * sizeof *p1);
    assert_memory_equal(&c1, &c2, sizeof c1);
    free(p1);
    free(p2);
    accel_destroy(&a1);
    accel_destroy(&a2);
    scene_destroy(&s1);
    scene_destroy(&s2);
    free(blob);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roundtrip),
        cmocka_unit_test(test_hash_and_truncation),
        cmocka_unit_test(test_malformed),
        cmocka_unit_test(test_scene_from_bundle),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
