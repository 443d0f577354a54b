/*
 * version.c - which build of rayfarm this is (version.h).
 *
 * RF_VERSION and RF_GIT_REV are defined on this file's command line by
 * the Makefile (rebuilt when either changes); without them the build is
 * "unknown".
 */
#include "farm/version.h"

#include <string.h>

#include "accel/bvh.h"
#include "farm/proto.h"

#ifndef RF_VERSION
#define RF_VERSION "unknown"
#endif
#ifndef RF_GIT_REV
#define RF_GIT_REV "unknown"
#endif

const char *version_number(void) { return RF_VERSION; }

const char *version_git_rev(void) { return RF_GIT_REV; }

const char *version_build(void) { return RF_VERSION " git " RF_GIT_REV; }

bool version_same_build(const char *build)
{
    return build && strcmp(build, version_build()) == 0;
}

void version_print(FILE *f, const char *prog)
{
    fprintf(f, "%s %s\ngit revision %s\nprotocol %s (version %d)\nembree %s\n", prog,
            RF_VERSION, RF_GIT_REV, PROTO_HEADER, PROTO_VERSION,
            embree_available() ? "yes" : "no");
}
