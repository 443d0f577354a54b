/*
 * err.h - error messages into a caller's buffer.
 *
 * Every failure on input fills a `char *err, size_t errlen` buffer that
 * names the file and the place; it is reported once, at the edge (the CLI,
 * the master's log, the client). Messages quote names and tokens taken from
 * untrusted files and network messages, so control bytes are replaced by
 * '?' here: a scene can never write escape sequences to a terminal or a log.
 */
#ifndef RF_ERR_H
#define RF_ERR_H

#include <stddef.h>

/* printf-style into err (when err is not NULL and errlen > 0), cleaned. */
#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
void err_set(char *err, size_t errlen, const char *fmt, ...);

/* Replaces bytes below 0x20 and 0x7f in the NUL-terminated s by '?'. */
void err_clean(char *s);

#endif
