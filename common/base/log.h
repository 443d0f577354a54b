/*
 * log.h - one line per event on stderr, prefixed with the program's name.
 *
 * A program keeps one log_t (in its state struct, no global) and writes
 *
 *     log_info(&w->log, "cached bundle %.12s (%zu bytes)", hex, len);
 *         -> "rayfarm-worker[4711]: cached bundle 3fa0c2... (1234 bytes)\n"
 *     log_error(&w->log, "keys: %s", err);
 *         -> "rayfarm-worker: keys: ...\n"
 *
 * log_info() is the running commentary an operator follows: --quiet turns
 * it off, and with pid set each line names the process ("prog[pid]: "),
 * since several workers usually write to one terminal or journal.
 * log_error() is for the failure a program reports before it exits or a
 * refusal it must not hide: it always prints, with "prog: " and no pid,
 * like any Unix tool. Both add the newline; a line is written as a whole
 * (stderr is locked for it), so lines of several threads never mix.
 */
#ifndef RF_LOG_H
#define RF_LOG_H

#include <stdbool.h>

typedef struct log {
    const char *prog; /* program name at the start of every line */
    bool pid;         /* log_info() lines: "prog[pid]: " rather than "prog: " */
    bool quiet;       /* log_info() prints nothing (--quiet) */
} log_t;

/* "prog[pid]: MESSAGE\n" (or "prog: ") on stderr, unless l->quiet. */
#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
void log_info(const log_t *l, const char *fmt, ...);

/* "prog: MESSAGE\n" on stderr, whatever l->quiet says. */
#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
void log_error(const log_t *l, const char *fmt, ...);

#endif
