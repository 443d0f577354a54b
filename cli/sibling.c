/*
 * sibling.c - the programs installed beside bin/rayfarm; see cli.h.
 */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"

int cli_sibling(const char *prog, char *path, size_t pathlen)
{
    char exe[4096];
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (n <= 0) {
        fprintf(stderr, "rayfarm: cannot find my own binary (/proc/self/exe)\n");
        return -1;
    }
    exe[n] = 0;
    char *slash = strrchr(exe, '/');
    if (!slash)
        return -1;
    *slash = 0;
    if ((size_t)snprintf(path, pathlen, "%s/%s", exe, prog) >= pathlen) {
        fprintf(stderr, "rayfarm: the path of %s beside %s is too long\n", prog, exe);
        return -1;
    }
    return 0;
}
