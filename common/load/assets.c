/*
 * assets.c - asset readers: local files (optionally recorded) and
 * in-memory bundles. See assets.h.
 *
 * Every name goes through one check (assets_check_name) in every mode, so a
 * scene received from the network can never make a worker open a path, and
 * a scene on disk cannot climb out of its directory with "..".
 */
#include "base/err.h"
#include "load/assets.h"

#include <stdlib.h>
#include <string.h>

#include "base/array.h"
#include "base/fileio.h"

#define ASSETS_DEFAULT_MAX ((size_t)1 << 30) /* 1 GiB */


static char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

static size_t max_or_default(size_t max_bytes)
{
    return max_bytes ? max_bytes : ASSETS_DEFAULT_MAX;
}

/* ---- names -------------------------------------------------------------- */

int assets_check_name(const char *name, size_t len, char *err, size_t errlen)
{
    if (!name || len == 0) {
        err_set(err, errlen, "empty asset name");
        return -1;
    }
    if (memchr(name, '\0', len)) {
        err_set(err, errlen, "asset name contains a NUL byte");
        return -1;
    }
    if (len > ASSETS_NAME_MAX) {
        err_set(err, errlen, "asset name longer than %d bytes", ASSETS_NAME_MAX);
        return -1;
    }
    if (name[0] == '/') {
        err_set(err, errlen, "%.*s: absolute paths are refused (names are relative to the scene)",
               (int)len, name);
        return -1;
    }
    for (size_t i = 0; i < len; i++) {
        unsigned char ch = (unsigned char)name[i];
        if (ch < 0x20 || ch == 0x7f || ch == '\\') {
            err_set(err, errlen, "asset name contains a control character or backslash");
            return -1;
        }
    }
    /* ".." as a whole path component, anywhere */
    size_t start = 0;
    for (size_t i = 0; i <= len; i++) {
        if (i == len || name[i] == '/') {
            if (i - start == 2 && name[start] == '.' && name[start + 1] == '.') {
                err_set(err, errlen, "%.*s: \"..\" is refused in asset names", (int)len, name);
                return -1;
            }
            start = i + 1;
        }
    }
    if (name[len - 1] == '/') {
        err_set(err, errlen, "%.*s: names a directory", (int)len, name);
        return -1;
    }
    return 0;
}

/* ---- lifecycle ---------------------------------------------------------- */

void assets_init_fs(assets_t *a, const char *dir, int record)
{
    memset(a, 0, sizeof *a);
    a->mode = ASSETS_FS;
    a->record = record ? 1 : 0;
    if (dir && dir[0]) {
        a->dir = dup_str(dir);
        if (!a->dir)
            a->mode = 0; /* out of memory: every read fails */
    }
}

void assets_init_bundle(assets_t *a)
{
    memset(a, 0, sizeof *a);
    a->mode = ASSETS_BUNDLE;
}

void assets_release(assets_t *a)
{
    if (!a)
        return;
    for (size_t i = 0; i < a->nitems; i++) {
        free(a->items[i].name);
        free(a->items[i].data);
    }
    free(a->items);
    free(a->dir);
    memset(a, 0, sizeof *a);
}

static asset_t *find_item(assets_t *a, const char *name)
{
    for (size_t i = 0; i < a->nitems; i++)
        if (strcmp(a->items[i].name, name) == 0)
            return &a->items[i];
    return NULL;
}

/* Appends an item, taking ownership of name and data (freed on failure). */
static asset_t *push_item(assets_t *a, char *name, uint8_t *data, size_t len)
{
    if (ARRAY_RESERVE(a->items, a->cap, a->nitems + 1, 8, ARRAY_NO_MAX) != 0) {
        free(name);
        free(data);
        return NULL;
    }
    asset_t *it = &a->items[a->nitems++];
    it->name = name;
    it->data = data;
    it->len = len;
    return it;
}

int assets_add(assets_t *a, const char *name, const uint8_t *data, size_t len)
{
    if (!a || !name || (!data && len > 0) || len == SIZE_MAX)
        return -1;
    if (assets_check_name(name, strlen(name), NULL, 0))
        return -1;
    if (find_item(a, name))
        return -1;
    char *n = dup_str(name);
    uint8_t *d = malloc(len + 1);
    if (!n || !d) {
        free(n);
        free(d);
        return -1;
    }
    if (len)
        memcpy(d, data, len);
    d[len] = 0;
    return push_item(a, n, d, len) ? 0 : -1;
}

/* ---- reading files ------------------------------------------------------ */

uint8_t *assets_slurp(const char *path, size_t *len, size_t max_bytes, char *err, size_t errlen)
{
    if (!path || !path[0]) {
        err_set(err, errlen, "empty file name");
        return NULL;
    }
    size_t dummy;
    return fileio_read_all(path, NULL, max_or_default(max_bytes), len ? len : &dummy, err,
                           errlen);
}

int assets_read(assets_t *a, const char *name, const uint8_t **data, size_t *len, char *err,
                size_t errlen)
{
    char why[160];
    if (!name) {
        err_set(err, errlen, "(null): empty asset name");
        return -1;
    }
    if (assets_check_name(name, strlen(name), why, sizeof why)) {
        /* the message already starts with the name when it has one */
        if (strncmp(why, name, strlen(name)) == 0 && name[0])
            err_set(err, errlen, "%s", why);
        else
            err_set(err, errlen, "%s: %s", name, why);
        return -1;
    }
    if (a->mode != ASSETS_FS && a->mode != ASSETS_BUNDLE) {
        err_set(err, errlen, "%s: asset reader not initialised (out of memory?)", name);
        return -1;
    }
    size_t max = max_or_default(a->max_bytes);
    asset_t *it = find_item(a, name);
    if (a->mode == ASSETS_BUNDLE) {
        if (!it) {
            err_set(err, errlen, "%s: not in the scene bundle", name);
            return -1;
        }
    } else if (!it) {
        /* FS: read once, keep it (ownership; recording packs these) */
        char *path;
        if (a->dir) {
            size_t dl = strlen(a->dir), nl = strlen(name);
            path = malloc(dl + nl + 2);
            if (path) {
                memcpy(path, a->dir, dl);
                path[dl] = '/';
                memcpy(path + dl + 1, name, nl + 1);
            }
        } else {
            path = dup_str(name);
        }
        char *nm = dup_str(name);
        if (!path || !nm) {
            free(path);
            free(nm);
            err_set(err, errlen, "%s: out of memory", name);
            return -1;
        }
        size_t n = 0;
        uint8_t *buf = fileio_read_all(path, name, max, &n, err, errlen);
        free(path);
        if (!buf) {
            free(nm);
            return -1;
        }
        it = push_item(a, nm, buf, n);
        if (!it) {
            err_set(err, errlen, "%s: out of memory", name);
            return -1;
        }
    }
    if (it->len > max) {
        err_set(err, errlen, "%s: file too large (%zu bytes, limit %zu)", name, it->len, max);
        return -1;
    }
    *data = it->data;
    *len = it->len;
    return 0;
}
