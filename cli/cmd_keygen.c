/*
 * cmd_keygen.c - `rayfarm keygen DIR [NAME...]`: the CURVE key pairs of a
 * farm (the master's and its members'; net.h says where each goes).
 */
#include <errno.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cli.h"
#include "farm/net.h"

int cmd_keygen(int argc, char **argv)
{
    const char *usage = "rayfarm keygen DIR [NAME...]\n"
                        "  makes DIR/master.{pub,key} (unless DIR/master.pub exists) and a member\n"
                        "  pair DIR/NAME.{pub,key} per NAME (default: client worker). Names that\n"
                        "  start with 'worker', and workers/NAME, are worker keys; every other name\n"
                        "  (and clients/NAME) a client key: a worker key cannot submit jobs, a\n"
                        "  client key cannot render. Start the master with --keys DIR; workers and\n"
                        "  clients use --keys DIR or $RAYFARM_KEYS (pair: $RAYFARM_KEY_NAME, else\n"
                        "  worker / client).";
    if (argc < 2 || argv[1][0] == '-') {
        bool help = argc >= 2 && (strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "--help") == 0);
        fprintf(help ? stdout : stderr, "usage: %s\n", usage);
        return help ? 0 : 2;
    }
    const char *dir = argv[1];
    if (!net_has_curve()) {
        fprintf(stderr, "rayfarm keygen: this libzmq has no CURVE support\n");
        return 1;
    }
    if (mkdir(dir, 0700) < 0 && errno != EEXIST) {
        fprintf(stderr, "rayfarm keygen: %s: %s\n", dir, strerror(errno));
        return 1;
    }
    char err[512], pub[NET_KEY_LEN + 1], p[4200];
    snprintf(p, sizeof p, "%s/master.pub", dir);
    if (access(p, F_OK) != 0) {
        if (net_keys_create(dir, "master", pub, err, sizeof err) < 0) {
            fprintf(stderr, "rayfarm keygen: %s\n", err);
            return 1;
        }
        printf("%s/master.pub %s\n", dir, pub);
    }
    const char *def[] = {"client", "worker"};
    char **names = argc > 2 ? argv + 2 : (char **)def;
    int n = argc > 2 ? argc - 2 : 2;
    for (int i = 0; i < n; i++) {
        const char *name = names[i];
        const char *slash = strchr(name, '/');
        bool sub = slash && (strncmp(name, "workers/", 8) == 0 || strncmp(name, "clients/", 8) == 0);
        const char *base = sub ? slash + 1 : name;
        if (!*base || strchr(base, '/') || (slash && !sub) || strcmp(name, "master") == 0 ||
            base[0] == '.') {
            fprintf(stderr, "rayfarm keygen: bad key name '%s' (NAME, workers/NAME or "
                            "clients/NAME)\n", name);
            return 2;
        }
        if (sub) {
            snprintf(p, sizeof p, "%s/%.*s", dir, (int)(slash - name), name);
            if (mkdir(p, 0700) < 0 && errno != EEXIST) {
                fprintf(stderr, "rayfarm keygen: %s: %s\n", p, strerror(errno));
                return 1;
            }
        }
        snprintf(p, sizeof p, "%s/%s.pub", dir, name);
        if (access(p, F_OK) == 0) {
            fprintf(stderr, "rayfarm keygen: %s exists; kept\n", p);
            continue;
        }
        if (net_keys_create(dir, name, pub, err, sizeof err) < 0) {
            fprintf(stderr, "rayfarm keygen: %s\n", err);
            return 1;
        }
        printf("%s/%s.pub %s (%s)\n", dir, name, pub, net_key_role(name));
    }
    return 0;
}
