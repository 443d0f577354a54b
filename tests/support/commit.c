/*
 * commit.c - see commit.h.
 */
#include "commit.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

accel_t *test_commit(scene_t *s, enum accel_kind kind)
{
    char err[512] = "";
    if (scene_commit(s, err, sizeof err) < 0)
        fail_msg("scene_commit: %s", err);
    accel_t *a = accel_build(s, kind, err, sizeof err);
    if (!a)
        fail_msg("accel_build(%s): %s", accel_kind_name(kind), err);
    return a;
}
