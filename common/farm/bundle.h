/*
 * bundle.h - scene bundles: a scene file and every asset it read, in one
 * blob addressed by its content hash.
 *
 * The client loads the scene locally through a recording assets_t (so it
 * is validated and every file it names is collected), packs the items into
 * a bundle and submits it with its hash. Workers fetch the bundle by hash,
 * unpack it into an ASSETS_BUNDLE reader and load the scene from memory: a
 * name from the network is never opened as a path.
 *
 * Layout (integers little-endian):
 *
 *   magic     8 bytes  "RFBNDL01"
 *   count     u32      number of items, 1..BUNDLE_MAX_ITEMS
 *   items     count x { name_len u32 (1..BUNDLE_MAX_NAME), data_len u64,
 *                       name bytes, data bytes }
 *
 * Item 0 is the main scene file. Nothing may follow the last item. The hash
 * is BLAKE2b-256 (crypto_generichash, 32 bytes) of the whole blob.
 */
#ifndef RF_BUNDLE_H
#define RF_BUNDLE_H

#include <stddef.h>
#include <stdint.h>

#include "load/assets.h"

#define BUNDLE_MAGIC "RFBNDL01"
#define BUNDLE_HASH_LEN 32
#define BUNDLE_MAX_ITEMS 4096
#define BUNDLE_MAX_NAME 255

/* Packs a->items[0 .. nitems) into a malloc'd blob (*out, *len) and its
 * hash. The main scene must be item 0 (it is, after scene_load() with a
 * recording reader). 0 / -1 with err. */
int bundle_pack(const assets_t *a, uint8_t **out, size_t *len, uint8_t hash[BUNDLE_HASH_LEN],
                char *err, size_t errlen);

/* Hash of a blob. */
void bundle_hash(const uint8_t *blob, size_t len, uint8_t hash[BUNDLE_HASH_LEN]);

/* Validates blob completely (hash when want_hash is not NULL, layout,
 * sizes, names: non-empty, no NUL, not absolute, no "..", no duplicates)
 * and fills a, which is initialised here as an ASSETS_BUNDLE reader
 * (assets_release() it). 0 / -1 with err; on failure a is released. */
int bundle_unpack(const uint8_t *blob, size_t len, const uint8_t *want_hash, assets_t *a,
                  char *err, size_t errlen);

/* Name of item 0 of a valid blob, copied into buf. 0 / -1. */
int bundle_main_name(const uint8_t *blob, size_t len, char *buf, size_t buflen);

/* Hash as 64 hex characters plus NUL. */
void bundle_hash_hex(const uint8_t hash[BUNDLE_HASH_LEN], char out[2 * BUNDLE_HASH_LEN + 1]);

#endif
