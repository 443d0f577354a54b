/*
 * skip.c - see skip.h.
 */
#include "skip.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include <cmocka.h>

static size_t nskipped; /* tests skipped through skip_test() */

void skip_test(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fflush(stdout);
    fprintf(stderr, "skipped: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    nskipped++;
    skip();
    abort(); /* skip() returns only outside a running test */
}

int tests_status(int failed, size_t ntests)
{
    if (failed)
        return 1; /* not the count: 77 failures must not read as a skip */
    return ntests > 0 && nskipped >= ntests ? SKIP_STATUS : 0;
}
