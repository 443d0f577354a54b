/*
 * cmd_status.c - the one-request commands: `rayfarm status [JOB]`,
 * `rayfarm cancel JOB` and `rayfarm workers`, each with --master EP
 * (or $RAYFARM_MASTER), --timeout SEC and --keys DIR.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "farm_cli.h"

typedef struct simple_args {
    const char *endpoint;          /* --master */
    double timeout_s;              /* --timeout */
    const char *keys_dir;          /* --keys */
    const char *pos;               /* the positional argument, or NULL */
} simple_args_t;

/* Parses [--master EP] [--timeout S] [--keys DIR] and up to one
 * positional argument. 0; 1 after --help; -1 on a usage error (printed). */
static int parse_simple(int argc, char **argv, const char *usage, simple_args_t *sa,
                        bool pos_required)
{
    sa->endpoint = cli_default_master();
    sa->timeout_s = CLIENT_TIMEOUT_S;
    sa->keys_dir = NULL;
    sa->pos = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            printf("usage: %s\n", usage);
            return 1;
        } else if (strcmp(a, "--master") == 0 && i + 1 < argc) {
            sa->endpoint = argv[++i];
        } else if (strcmp(a, "--timeout") == 0 && i + 1 < argc) {
            if (cli_parse_timeout(argv[++i], &sa->timeout_s) < 0)
                return -1;
        } else if (strcmp(a, "--keys") == 0 && i + 1 < argc) {
            sa->keys_dir = argv[++i];
        } else if (a[0] != '-' && !sa->pos) {
            sa->pos = a;
        } else {
            fprintf(stderr, "rayfarm %s: unexpected argument '%s'\nusage: %s\n", argv[0], a,
                    usage);
            return -1;
        }
    }
    if (!sa->endpoint || (pos_required && !sa->pos)) {
        fprintf(stderr, "usage: %s\n", usage);
        return -1;
    }
    return 0;
}

static void print_jobs(const proto_job_status_t *jobs, size_t n)
{
    printf("%-6s %-10s %-11s %-11s %5s %9s %12s  %s\n", "JOB", "STATE", "SIZE", "BANDS", "ROWS",
           "ELAPSED", "RAYS", "SCENE");
    for (size_t i = 0; i < n; i++) {
        const proto_job_status_t *s = &jobs[i];
        char size[32], bands[32];
        snprintf(size, sizeof size, "%dx%d", s->width, s->height);
        snprintf(bands, sizeof bands, "%u/%u", s->bands_done, s->bands_total);
        printf("%-6llu %-10s %-11s %-11s %4d%% %8.2fs %12llu  %s%s%s\n",
               (unsigned long long)s->id, proto_job_state_name(s->state), size, bands,
               s->height ? (int)(100.0 * s->rows_done / s->height) : 0, s->elapsed_s,
               (unsigned long long)counters_rays(&s->counters), s->scene, s->error[0] ? "  " : "",
               s->error);
    }
}

int cmd_status(int argc, char **argv)
{
    simple_args_t sa;
    int p = parse_simple(argc, argv, "rayfarm status --master ENDPOINT [JOB]", &sa, false);
    if (p != 0)
        return p > 0 ? 0 : 2;
    uint64_t id = 0;
    if (sa.pos && cli_parse_job_id(sa.pos, &id) < 0)
        return 2;
    cli_catch_signals();
    client_t cl;
    if (cli_open(&cl, sa.endpoint, sa.keys_dir, false, sa.timeout_s) < 0)
        return 1;
    char err[1024];
    int status = 1;
    if (sa.pos) {
        proto_job_status_t st;
        if (client_status(&cl, id, &st, err, sizeof err) == 0) {
            print_jobs(&st, 1);
            status = 0;
        }
    } else {
        proto_job_status_t *jobs;
        size_t n;
        if (client_jobs(&cl, &jobs, &n, err, sizeof err) == 0) {
            print_jobs(jobs, n);
            free(jobs);
            status = 0;
        }
    }
    if (status != 0)
        fprintf(stderr, "rayfarm: %s\n", err);
    client_close(&cl);
    return status;
}

int cmd_cancel(int argc, char **argv)
{
    simple_args_t sa;
    int p = parse_simple(argc, argv, "rayfarm cancel --master ENDPOINT JOB", &sa, true);
    if (p != 0)
        return p > 0 ? 0 : 2;
    uint64_t id;
    if (cli_parse_job_id(sa.pos, &id) < 0)
        return 2;
    cli_catch_signals();
    client_t cl;
    if (cli_open(&cl, sa.endpoint, sa.keys_dir, false, sa.timeout_s) < 0)
        return 1;
    char err[1024];
    int status = 1;
    if (client_cancel(&cl, id, err, sizeof err) == 0) {
        printf("job %llu cancelled\n", (unsigned long long)id);
        status = 0;
    } else {
        fprintf(stderr, "rayfarm: %s\n", err);
    }
    client_close(&cl);
    return status;
}

int cmd_workers(int argc, char **argv)
{
    simple_args_t sa;
    int p = parse_simple(argc, argv, "rayfarm workers --master ENDPOINT", &sa, false);
    if (p != 0)
        return p > 0 ? 0 : 2;
    if (sa.pos) {
        fprintf(stderr, "usage: rayfarm workers --master ENDPOINT\n");
        return 2;
    }
    cli_catch_signals();
    client_t cl;
    if (cli_open(&cl, sa.endpoint, sa.keys_dir, false, sa.timeout_s) < 0)
        return 1;
    char err[1024];
    proto_worker_info_t *ws;
    size_t n;
    int status = 1;
    if (client_workers(&cl, &ws, &n, err, sizeof err) == 0) {
        printf("%-6s %-32s %7s %8s %10s %10s\n", "ID", "NAME", "THREADS", "INFLIGHT", "BANDS",
               "LAST_SEEN");
        for (size_t i = 0; i < n; i++)
            printf("%-6llu %-32s %7d %8d %10llu %9.1fs\n", (unsigned long long)ws[i].id,
                   ws[i].name, ws[i].threads, ws[i].inflight,
                   (unsigned long long)ws[i].bands_done, ws[i].last_seen_s);
        free(ws);
        status = 0;
    } else {
        fprintf(stderr, "rayfarm: %s\n", err);
    }
    client_close(&cl);
    return status;
}
