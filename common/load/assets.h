/*
 * assets.h - how loaders read files: through an asset reader, never fopen.
 *
 * A scene file names other files (OBJ meshes, PNG textures). Loaders ask an
 * assets_t for them by the name written in the scene. Three readers exist:
 *  - assets_fs:     local files, names resolved relative to the scene's
 *                   directory (the CLI's `rayfarm render`);
 *  - assets_bundle: an in-memory bundle received from the network; a name
 *                   is only looked up in the bundle, never opened as a path;
 *  - assets_fs with recording on: the client, which packs every file the
 *                   loader read into a bundle for submission.
 */
#ifndef RF_ASSETS_H
#define RF_ASSETS_H

#include <stddef.h>
#include <stdint.h>

typedef struct asset {
    char *name;    /* name as written in the scene (the main file: its base name) */
    uint8_t *data; /* contents (NUL-terminated for convenience; len excludes it) */
    size_t len;
} asset_t;

typedef struct assets {
    int mode;             /* ASSETS_FS or ASSETS_BUNDLE */
    char *dir;            /* FS: directory names are relative to */
    int record;           /* FS: keep a copy of everything read */
    asset_t *items;       /* BUNDLE: the files; FS+record: what was read */
    size_t nitems, cap;
    size_t max_bytes;     /* refuse a single file larger than this (0 = 1 GiB) */
} assets_t;

enum { ASSETS_FS = 1, ASSETS_BUNDLE = 2 };

/* FS reader relative to dir (NULL = current directory). */
void assets_init_fs(assets_t *a, const char *dir, int record);
/* Empty bundle; fill it with assets_add(). */
void assets_init_bundle(assets_t *a);
void assets_release(assets_t *a);

/* Longest asset name accepted, bytes. */
#define ASSETS_NAME_MAX 1024

/* Checks an asset name of len bytes (e.g. straight from a network frame):
 * refuses empty names, NUL bytes, control characters and backslashes,
 * absolute paths, ".." path components, a trailing '/', and names longer
 * than ASSETS_NAME_MAX. 0 / -1 with the reason in err (err may be NULL). */
int assets_check_name(const char *name, size_t len, char *err, size_t errlen);

/* Adds a copy of data under name (bundles and recording). 0 / -1 (OOM, a
 * name refused by assets_check_name, or a name already present). */
int assets_add(assets_t *a, const char *name, const uint8_t *data, size_t len);

/* Reads the asset called name. On success *data points at memory owned by
 * a (valid until assets_release) and 0 is returned. On failure -1 and a
 * message "NAME: reason" in err. Names that are absolute, contain "..", or
 * are empty are refused in every mode. */
int assets_read(assets_t *a, const char *name, const uint8_t **data, size_t *len, char *err,
                size_t errlen);

/* Reads a whole local file (the scene itself, from the command line):
 * fileio_read_all() with at most max_bytes (0 = 1 GiB). Returns malloc'd
 * NUL-terminated contents or NULL with "PATH: reason" in err. */
uint8_t *assets_slurp(const char *path, size_t *len, size_t max_bytes, char *err, size_t errlen);

#endif
