/*
 * version.h - which build of rayfarm this is.
 *
 * A farm's images are bit-identical only when every worker runs the same
 * build, so every program says what it is: `PROG --version` prints
 * version_print()'s lines, a worker sends version_build() in its HELLO
 * ("version", docs/protocol.md) and the master logs it when the worker
 * joins, with a warning when it is not the master's own build.
 *
 * The version number comes from debian/changelog's first line and the git
 * revision from the tree the binaries were built in (Makefile: VERSION,
 * GIT_REV; "unknown" outside a git tree, "-dirty" with uncommitted
 * changes).
 */
#ifndef RF_VERSION_H
#define RF_VERSION_H

#include <stdbool.h>
#include <stdio.h>

/* The release number, e.g. "0.1.0". */
const char *version_number(void);

/* The git revision, 12 hex digits (maybe "-dirty"), or "unknown". */
const char *version_git_rev(void);

/* What identifies a build across machines: "0.1.0 git 0123456789ab". */
const char *version_build(void);

/* Whether build (another program's version_build()) is this build. */
bool version_same_build(const char *build);

/* Writes `PROG --version`'s text to f:
 *   PROG 0.1.0
 *   git revision 0123456789ab
 *   protocol RAYFARM01 (version 1)
 *   embree yes|no            (--accel embree; never used by the farm)  */
void version_print(FILE *f, const char *prog);

#endif
