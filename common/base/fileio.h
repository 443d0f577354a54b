/*
 * fileio.h - whole files: read one into memory, replace one atomically.
 *
 * Every program writes its outputs (PNG images, stats JSON, the master's
 * journal) through fileio_write_atomic(), so a reader, or a process
 * restarted after a crash, sees either the old file or the complete new
 * one, never a part of it, and a failed write leaves nothing behind:
 *
 *   1. create a temporary "PATH.tmp-XXXXXX" in the same directory
 *      (mkstemp; same directory, so the rename below cannot cross a file
 *      system),
 *   2. write all bytes, give the file its mode, fsync it, close it,
 *   3. rename it over PATH (atomic on POSIX),
 *   4. fsync the directory, so that the rename itself survives a crash.
 *
 * On any failure in steps 1-3 the temporary is unlinked and PATH is left as
 * it was. Step 4 is best effort: the new file is complete and in place
 * whether or not the directory sync succeeds.
 *
 * Errors go to a caller's `char *err, size_t errlen` buffer and name the
 * path and the step: "out/a.png: rename failed: Is a directory".
 */
#ifndef RF_FILEIO_H
#define RF_FILEIO_H

#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

/* Replaces path by the len bytes at data, with permissions mode (exactly:
 * the umask does not apply), through a temporary file as above. 0, or -1
 * with err ("PATH: cannot create temporary file: REASON" or "PATH: STEP
 * failed: REASON", STEP one of write, chmod, fsync, close, rename) and
 * errno set; nothing new is left in the directory on failure. */
int fileio_write_atomic(const char *path, const void *data, size_t len, mode_t mode, char *err,
                        size_t errlen);

/* fsyncs the directory dir, which makes the entries created, renamed or
 * removed in it durable. 0, or -1 with errno (dir cannot be opened as a
 * directory, or fsync failed). */
int fileio_fsync_dir(const char *dir);

/* Reads the regular file at path, at most max bytes, into a malloc'd
 * buffer with a NUL after the last byte (*len does not count it; the
 * caller frees the buffer). Anything but a regular file is refused, and
 * opening a FIFO does not block. A file that grows while it is read is
 * read as far as max. Returns NULL with "LABEL: reason" in err, where label
 * is the name to show the user (NULL: path itself); the reasons are
 * "cannot open: ...", "cannot stat: ...", "not a regular file", "file too
 * large (...)", "out of memory" and "read error: ...". */
uint8_t *fileio_read_all(const char *path, const char *label, size_t max, size_t *len, char *err,
                         size_t errlen);

#endif
