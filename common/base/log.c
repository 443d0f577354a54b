/* log.c - program log lines on stderr. See log.h. */
#include "base/log.h"

#include <stdarg.h>
#include <stdio.h>
#include <unistd.h>

/* One whole line under stderr's lock: prefix, message, newline. */
static void put_line(const char *prog, bool pid, const char *fmt, va_list ap)
{
    flockfile(stderr);
    if (pid)
        fprintf(stderr, "%s[%ld]: ", prog, (long)getpid());
    else
        fprintf(stderr, "%s: ", prog);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    funlockfile(stderr);
}

void log_info(const log_t *l, const char *fmt, ...)
{
    if (l->quiet)
        return;
    va_list ap;
    va_start(ap, fmt);
    put_line(l->prog, l->pid, fmt, ap);
    va_end(ap);
}

void log_error(const log_t *l, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    put_line(l->prog, false, fmt, ap);
    va_end(ap);
}
