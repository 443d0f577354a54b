/*
 * array.h - growable arrays: capacity doubling with a limit, no abort.
 *
 * An array is three things its owner keeps side by side: a pointer, a count
 * and a capacity (size_t, in elements). Before appending, the owner makes
 * room; growth doubles the capacity (starting from a first capacity the
 * caller picks), so n appends cost O(n) copies in all:
 *
 *     vec3 *pos; size_t npos, cap_pos;
 *     ...
 *     if (ARRAY_RESERVE(pos, cap_pos, npos + 1, 64, MAX_VERTS) != 0)
 *         return "too many vertices" or "out of memory", as the code says;
 *     pos[npos++] = p;
 *
 * Every size is checked: a capacity never exceeds the caller's maximum, and
 * capacity x element size never overflows size_t. A failure is returned,
 * never an abort, with the array and its capacity unchanged (still valid,
 * still owned by the caller), so a loader can report "out of memory" for
 * the file at hand and go on.
 *
 * Arrays that share one capacity (a scene's vertex positions, normals and
 * texture coordinates) compute it once with array_grow_cap() and resize
 * each with ARRAY_RESIZE(), committing the capacity when all succeeded.
 */
#ifndef RF_ARRAY_H
#define RF_ARRAY_H

#include <stddef.h>
#include <stdint.h>

/* Failures of array_reserve() and array_resize(). */
enum {
    ARRAY_TOO_MANY = -1,  /* more elements than the maximum (or than size_t can address) */
    ARRAY_NO_MEMORY = -2, /* realloc failed */
};

/* No maximum but what size_t can address. */
#define ARRAY_NO_MAX SIZE_MAX

/* The capacity an array of cap elements grows to so that it holds need:
 * cap itself when it already does; otherwise cap (first when cap is 0)
 * doubled until it holds need, and no more than max. 0 when need > max.
 * first is at least 1 (0 counts as 1). */
size_t array_grow_cap(size_t cap, size_t need, size_t first, size_t max);

/* Makes *arr (capacity *cap elements of es bytes) hold at least need
 * elements, reallocating it to array_grow_cap(*cap, need, first, max)
 * elements. 0 (with *arr and *cap updated when it grew), ARRAY_TOO_MANY
 * (need > max, or the size in bytes overflows) or ARRAY_NO_MEMORY; *arr and
 * *cap are unchanged on failure. */
int array_reserve(void **arr, size_t *cap, size_t need, size_t es, size_t first, size_t max);

/* Reallocates *arr to n elements of es bytes (n = 0 keeps one byte
 * allocated). 0, ARRAY_TOO_MANY (n * es overflows) or ARRAY_NO_MEMORY;
 * *arr is unchanged on failure. */
int array_resize(void **arr, size_t n, size_t es);

/* The same on a typed pointer lvalue arr (element size sizeof *arr); cap
 * must be a size_t lvalue. Arguments are evaluated once each, arr's
 * address is taken. */
#define ARRAY_RESERVE(arr, cap, need, first, max) \
    array_reserve((void **)&(arr), &(cap), (need), sizeof *(arr), (first), (max))
#define ARRAY_RESIZE(arr, n) array_resize((void **)&(arr), (n), sizeof *(arr))

/* "too many elements" or "out of memory" for a failure code, for messages. */
const char *array_strerror(int rc);

#endif
