/*
 * cli.h - subcommands of the `rayfarm` command line tool.
 *
 * cli/main.c dispatches `rayfarm NAME ARGS...` to cmd_NAME(argc, argv)
 * with argv[0] = NAME. Each returns the process exit status: 0 success,
 * 1 failure (message already printed to stderr), 2 usage error.
 */
#ifndef RF_CLI_H
#define RF_CLI_H

#include <stddef.h>

int cmd_render(int argc, char **argv);   /* cli/cmd_render.c */
int cmd_bench(int argc, char **argv);    /* cli/cmd_bench.c: bench extents|accuracy */
int bench_rays(int argc, char **argv);   /* cli/bench_rays.c: bench rays (argv[0] = "rays") */
int cmd_submit(int argc, char **argv);   /* cli/cmd_submit.c: submit a scene to a master */
int cmd_wait(int argc, char **argv);     /* cli/cmd_wait.c: wait for a job, fetch its PNG */
int cmd_status(int argc, char **argv);   /* cli/cmd_status.c: the jobs of a master */
int cmd_cancel(int argc, char **argv);   /* cli/cmd_status.c */
int cmd_pause(int argc, char **argv);    /* cli/cmd_status.c */
int cmd_resume(int argc, char **argv);   /* cli/cmd_status.c */
int cmd_priority(int argc, char **argv); /* cli/cmd_status.c: a job's new priority */
int cmd_workers(int argc, char **argv);  /* cli/cmd_status.c: the workers of a master */
int cmd_keygen(int argc, char **argv);   /* cli/cmd_keygen.c: CURVE key pairs */
int cmd_export(int argc, char **argv);   /* cli/cmd_export.c: scene as POV-Ray SDL */
int cmd_spd(int argc, char **argv);      /* cli/cmd_spd.c: SPD scenes as NFF */
int cmd_encode(int argc, char **argv);   /* cli/cmd_encode.c: frames as a video */

/* Runs `render --workers N`: a local master and N worker processes through
 * the farm code; defined in cli/local_farm.c. opts are the render options
 * already parsed by cmd_render (see cli/render_opts.h). */
struct render_opts;
int farm_render_local(const struct render_opts *o);

/* The path of the program prog installed beside this one (the directory
 * of /proc/self/exe): rayfarm-master and rayfarm-worker for
 * `render --workers`, rayfarm-encode for `encode`; from the build tree,
 * after `make install` and in the package alike. 0, or -1 with the reason
 * printed (no /proc, a path too long). Whether it exists is the caller's
 * to check. Defined in cli/sibling.c. */
int cli_sibling(const char *prog, char *path, size_t pathlen);

#endif
