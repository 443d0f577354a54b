/* array.c - growable arrays. See array.h. */
#include "base/array.h"

#include <stdlib.h>

size_t array_grow_cap(size_t cap, size_t need, size_t first, size_t max)
{
    if (need > max)
        return 0;
    if (need <= cap)
        return cap;
    size_t c = cap ? cap : (first ? first : 1);
    if (c > max)
        c = max;
    while (c < need)
        c = c > max / 2 ? max : c * 2;
    return c;
}

int array_resize(void **arr, size_t n, size_t es)
{
    if (es && n > SIZE_MAX / es)
        return ARRAY_TOO_MANY;
    size_t bytes = n * es;
    void *p = realloc(*arr, bytes ? bytes : 1);
    if (!p)
        return ARRAY_NO_MEMORY;
    *arr = p;
    return 0;
}

int array_reserve(void **arr, size_t *cap, size_t need, size_t es, size_t first, size_t max)
{
    if (need <= *cap)
        return 0;
    size_t nc = array_grow_cap(*cap, need, first, max);
    if (nc == 0)
        return ARRAY_TOO_MANY;
    int rc = array_resize(arr, nc, es);
    if (rc == 0)
        *cap = nc;
    return rc;
}

const char *array_strerror(int rc)
{
    switch (rc) {
    case 0:
        return "no error";
    case ARRAY_TOO_MANY:
        return "too many elements";
    default:
        return "out of memory";
    }
}
