/*
 * files.h - files and directories in tests: read a whole file, write one,
 * count and remove what a test left in a directory.
 *
 * Functions that "fail the test" call cmocka's fail_msg() with the path
 * and the reason; call them from a running test only.
 */
#ifndef RF_TEST_FILES_H
#define RF_TEST_FILES_H

#include <stddef.h>

/* The whole file at path, malloc'd, with a NUL after its last byte (so
 * text can be used as a string); its length in *len when len is not
 * NULL. NULL when it cannot be opened or read (errno tells why). */
char *slurp(const char *path, size_t *len);
/* The same, but fails the test when the file cannot be read. */
char *slurp_or_fail(const char *path, size_t *len);

/* Writes len bytes of data to path (created or truncated, mode 0644);
 * fails the test on any error. */
void write_file(const char *path, const void *data, size_t len);

/* "dir/name" in one of 8 static buffers used in turn: valid until the
 * eighth call after this one (copy a path that must live longer). */
const char *path_under(const char *dir, const char *name);

/* Entries of dir other than "." and ".."; -1 when it cannot be opened. */
int count_entries(const char *dir);

/* Removes dir and everything below it (best effort: errors are ignored). */
void remove_tree(const char *dir);

#endif
