/*
 * commit.h - what most tests do after building a scene in code: commit it
 * and build an acceleration structure over it.
 */
#ifndef RF_TEST_COMMIT_H
#define RF_TEST_COMMIT_H

#include "accel/accel.h"
#include "scene/scene.h"

/* scene_commit(s) and accel_build(s, kind); fails the running cmocka test
 * (with the error message) when either fails. The caller destroys the
 * structure before the scene. */
accel_t *test_commit(scene_t *s, enum accel_kind kind);

#endif
