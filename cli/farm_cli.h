/*
 * farm_cli.h - what the farm commands of `rayfarm` share: Ctrl-C, the
 * options every one of them takes (--master, --timeout, --keys), opening
 * the client (common/farm/client.h), and the wait with a progress bar that
 * `submit`, `wait` and `render --workers N` end with.
 *
 *   farm_cli.c     signals, option values, cli_open()
 *   cmd_wait.c     cli_wait_job(): progress, image, stats JSON, summary line
 *   cmd_submit.c   submit_run(): load, pack, submit, wait
 *
 * Like every command, these print their messages to stderr ("rayfarm:
 * ...") and return an exit status or 0 / -1.
 */
#ifndef RF_FARM_CLI_H
#define RF_FARM_CLI_H

#include <signal.h>
#include <stdbool.h>
#include <stdint.h>

#include "farm/client.h"
#include "render/render.h"
#include "render_opts.h"
#include "scene/scene.h"

/* ---- farm_cli.c ------------------------------------------------------------ */

/* Set by SIGINT and SIGTERM once cli_catch_signals() has run; the client
 * gives up its request or wait when it is set. */
extern volatile sig_atomic_t cli_interrupted;
/* SIGINT and SIGTERM set cli_interrupted; SIGPIPE is ignored. */
void cli_catch_signals(void);

/* $RAYFARM_MASTER, or NULL when it is unset or empty. */
const char *cli_default_master(void);
/* A job id (a decimal number > 0); 0, or -1 with a message printed. */
int cli_parse_job_id(const char *s, uint64_t *id);
/* --timeout SEC: seconds > 0; 0, or -1 with a message printed. */
int cli_parse_timeout(const char *s, double *t);
/* Fails early (before a long render) when the directory of path is not
 * writable. NULL passes. 0, or -1 with a message printed. */
int cli_check_writable(const char *path);

/* client_open() with cli_interrupted; keys_dir as client_opts_t (NULL:
 * $RAYFARM_KEYS), no_keys for the local farm's private master. 0, or -1
 * with a message printed. */
int cli_open(client_t *cl, const char *endpoint, const char *keys_dir, bool no_keys,
             double timeout_s);

/* ---- cmd_wait.c ------------------------------------------------------------ */

typedef struct cli_wait {
    const char *out;               /* image path: *.exr for an OpenEXR job, else PNG */
    const char *preview;           /* partial PNG path or NULL */
    const char *stats_json;        /* or NULL */
    const scene_t *scene;          /* for the stats JSON (NULL: not at hand) */
    render_times_t times;          /* the client's load and build times */
    bool quiet;                    /* no progress bar, no summary line */
    int (*alive)(void *ctx, char *err, size_t errlen); /* as client_wait_t, or NULL */
    void *alive_ctx;
} cli_wait_t;

/* Waits for job id with a progress bar on stderr, writes its image (and the
 * stats JSON), prints the summary line. The exit status: 0, 1 (message
 * printed), 130 when interrupted (the job goes on on the master). */
int cli_wait_job(client_t *cl, uint64_t id, const cli_wait_t *w);

/* ---- cmd_submit.c ---------------------------------------------------------- */

typedef struct submit_opts {
    const render_opts_t *o;        /* the scene, output, render settings */
    const char *endpoint;
    const char *keys_dir;          /* --keys DIR or NULL ($RAYFARM_KEYS) */
    bool no_keys;                  /* the local farm: in clear */
    const char *preview;
    bool detach;                   /* print the job id instead of waiting */
    int priority;
    double timeout_s;
    int (*alive)(void *ctx, char *err, size_t errlen); /* see cli_wait_t */
    void *alive_ctx;
} submit_opts_t;

/* Loads the scene (validating it and collecting its files), submits it
 * and waits for it (cli_wait_job), or prints the job id (detach). The
 * exit status. */
int submit_run(const submit_opts_t *so);

#endif
