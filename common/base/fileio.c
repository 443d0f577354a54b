/* fileio.c - whole-file reads and atomic writes. See fileio.h. */
#include "base/fileio.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "base/array.h"
#include "base/err.h"

/* ---- atomic write ---------------------------------------------------------- */

int fileio_fsync_dir(const char *dir)
{
    int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0)
        return -1;
    int rc = fsync(fd);
    int e = errno;
    close(fd);
    errno = e;
    return rc;
}

/* fsyncs the directory that holds path ("." for a bare name). */
static void fsync_parent(const char *path)
{
    const char *slash = strrchr(path, '/');
    if (!slash) {
        (void)fileio_fsync_dir(".");
        return;
    }
    size_t n = slash == path ? 1 : (size_t)(slash - path); /* "/x": the root */
    char *dir = malloc(n + 1);
    if (!dir)
        return;
    memcpy(dir, path, n);
    dir[n] = 0;
    (void)fileio_fsync_dir(dir);
    free(dir);
}

/* Writes all len bytes (write() may take fewer at a time). 0 / -1 errno. */
static int write_all(int fd, const uint8_t *p, size_t len)
{
    while (len > 0) {
        ssize_t w = write(fd, p, len);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            return -1;
        }
        p += w;
        len -= (size_t)w;
    }
    return 0;
}

int fileio_write_atomic(const char *path, const void *data, size_t len, mode_t mode, char *err,
                        size_t errlen)
{
    static const char suffix[] = ".tmp-XXXXXX";
    size_t pl = strlen(path);
    char *tmp = malloc(pl + sizeof suffix);
    if (!tmp) {
        err_set(err, errlen, "%s: out of memory", path);
        errno = ENOMEM;
        return -1;
    }
    memcpy(tmp, path, pl);
    memcpy(tmp + pl, suffix, sizeof suffix);
    int fd = mkstemp(tmp);
    if (fd < 0) {
        int e = errno;
        err_set(err, errlen, "%s: cannot create temporary file: %s", path, strerror(e));
        free(tmp);
        errno = e;
        return -1;
    }
    /* The first step that fails names the failure; close() runs anyway. */
    const char *what = NULL;
    int e = 0;
    if (write_all(fd, data, len) != 0)
        what = "write";
    else if (fchmod(fd, mode) != 0) /* mkstemp creates the file 0600 */
        what = "chmod";
    else if (fsync(fd) != 0)
        what = "fsync";
    if (what)
        e = errno;
    if (close(fd) != 0 && !what) {
        what = "close";
        e = errno;
    }
    if (!what && rename(tmp, path) != 0) {
        what = "rename";
        e = errno;
    }
    if (what) {
        unlink(tmp);
        free(tmp);
        err_set(err, errlen, "%s: %s failed: %s", path, what, strerror(e));
        errno = e;
        return -1;
    }
    free(tmp);
    fsync_parent(path);
    return 0;
}

/* ---- whole-file read ------------------------------------------------------- */

uint8_t *fileio_read_all(const char *path, const char *label, size_t max, size_t *len, char *err,
                         size_t errlen)
{
    if (!label)
        label = path;
    if (max > SIZE_MAX - 2)
        max = SIZE_MAX - 2; /* the buffer holds max + 1 bytes and the NUL */
    /* O_NONBLOCK: opening a FIFO must not hang (it has no effect on the
     * regular files that pass the check below). */
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        err_set(err, errlen, "%s: cannot open: %s", label, strerror(errno));
        return NULL;
    }
    struct stat st;
    if (fstat(fd, &st) != 0) {
        err_set(err, errlen, "%s: cannot stat: %s", label, strerror(errno));
        close(fd);
        return NULL;
    }
    if (!S_ISREG(st.st_mode)) {
        err_set(err, errlen, "%s: not a regular file", label);
        close(fd);
        return NULL;
    }
    if (st.st_size < 0 || (uintmax_t)st.st_size > (uintmax_t)max) {
        err_set(err, errlen, "%s: file too large (%jd bytes, limit %zu)", label,
                (intmax_t)st.st_size, max);
        close(fd);
        return NULL;
    }
    /* Room for the size stat gave plus one byte, which finds the end of the
     * file in the same read (or that it grew), and the NUL. */
    uint8_t *buf = NULL;
    size_t cap = 0, n = 0;
    size_t want = (size_t)st.st_size + 2;
    if (ARRAY_RESERVE(buf, cap, want, want, max + 2) != 0) {
        err_set(err, errlen, "%s: out of memory", label);
        close(fd);
        return NULL;
    }
    for (;;) {
        if (n == cap - 1) {
            /* the file grew while we read it */
            if (n > max) {
                err_set(err, errlen, "%s: file too large (limit %zu bytes)", label, max);
                goto fail;
            }
            if (ARRAY_RESERVE(buf, cap, n + 2, 1, max + 2) != 0) {
                err_set(err, errlen, "%s: out of memory", label);
                goto fail;
            }
        }
        ssize_t r = read(fd, buf + n, cap - 1 - n);
        if (r < 0) {
            if (errno == EINTR)
                continue;
            err_set(err, errlen, "%s: read error: %s", label, strerror(errno));
            goto fail;
        }
        if (r == 0)
            break;
        n += (size_t)r;
    }
    /* n <= max here: at most max + 1 bytes fit, and max + 1 fills the
     * buffer, which the check at the top of the loop refuses. */
    close(fd);
    buf[n] = 0;
    *len = n;
    return buf;
fail:
    free(buf);
    close(fd);
    return NULL;
}
