/*
 * cmd_farm.c - the farm's client side: submit, status, wait, cancel,
 * workers, keygen, and `render --workers N` (farm_render_local).
 *
 * A client is a DEALER connected to the master; every request gets exactly
 * one REPLY (or ERROR) and the client waits for it with a deadline, so a
 * missing master is reported instead of hanging. Progress is polled with
 * STATUS; the PNG is fetched with FETCH and written atomically.
 */
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "farm/bundle.h"
#include "cli.h"
#include "farm/net.h"
#include "farm/proto.h"
#include "render_opts.h"
#include "base/stats.h"
#include "load/scene_load.h"
#include "render/report.h"

#define DEFAULT_TIMEOUT_S 30.0 /* per request */
#define POLL_MS 20             /* status polling while waiting */
#define POLL_END_MS 5          /* ... once 90 % of the rows are in */

static volatile sig_atomic_t interrupted;

/* CURVE: --keys DIR of the command (else $RAYFARM_KEYS, see net.h), or
 * none at all for the local farm of `render --workers`. */
static const char *keys_dir;
static bool no_keys;

static void on_interrupt(int sig)
{
    (void)sig;
    interrupted = 1;
}

static void catch_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_interrupt;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
}

static void sleep_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&ts, NULL); /* a signal cuts it short: fine */
}

/* ---- the client connection ------------------------------------------------ */

typedef struct client {
    net_t *net;
    net_sock_t *sock;
    const char *endpoint;
    double timeout_s;
    net_keys_t keys;             /* CURVE member keys when use_keys */
    bool use_keys;
} client_t;

/* Lazy Pirate: a request unanswered for this long is sent again on a new
 * connection (the master may have restarted and lost it), the interval
 * doubling, until the --timeout deadline. */
#define RETRY_FIRST_S 3.0

static int client_open(client_t *cl, const char *endpoint, double timeout_s)
{
    char err[512];
    memset(cl, 0, sizeof *cl);
    cl->endpoint = endpoint;
    cl->timeout_s = timeout_s;
    bool use = false;
    if (!no_keys &&
        net_keys_member(&cl->keys, keys_dir, NET_ROLE_CLIENT, &use, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm: keys: %s\n", err);
        return -1;
    }
    cl->net = net_new(err, sizeof err);
    if (!cl->net) {
        fprintf(stderr, "rayfarm: %s\n", err);
        return -1;
    }
    cl->use_keys = use;
    cl->sock = net_dealer_connect_keys(cl->net, endpoint, PROTO_MAX_MSG, use ? &cl->keys : NULL,
                                       err, sizeof err);
    if (!cl->sock) {
        fprintf(stderr, "rayfarm: connect %s\n", err);
        net_destroy(&cl->net);
        return -1;
    }
    return 0;
}

static void client_close(client_t *cl)
{
    net_sock_destroy(&cl->sock);
    net_destroy(&cl->net);
}

/* Sends req and waits for the REPLY into *rep (decoded from *fr, which the
 * caller releases with rep). 0, or -1 with a message printed. */
static int client_call_frames(client_t *cl, const frames_t *out, proto_msg_t *rep, frames_t *fr)
{
    /* A DEALER queues until connected; a full queue fails at once. */
    double deadline = stats_now() + cl->timeout_s;
    /* Big requests (a SUBMIT's bundle) get time to travel first: 3 s plus
     * a second per 10 MB, so a slow upload is not sent twice. */
    size_t bytes = 0;
    for (int i = 0; i < out->n; i++)
        bytes += out->f[i].len;
    double retry_s = RETRY_FIRST_S + (double)bytes / 10e6, resend = stats_now() + retry_s;
    int rc = net_send(cl->sock, out);
    if (rc < 0) {
        fprintf(stderr, "rayfarm: cannot send to %s\n", cl->endpoint);
        return -1;
    }
    for (;;) {
        double now = stats_now(), left = deadline - now;
        if (left <= 0) {
            fprintf(stderr, "rayfarm: no answer from the master at %s within %.0f s\n",
                    cl->endpoint, cl->timeout_s);
            return -1;
        }
        if (now >= resend) {
            /* A new connection (a new identity: a late answer to the old
             * one cannot be taken for this one) and the request again. */
            char err[512];
            net_sock_destroy(&cl->sock);
            cl->sock = net_dealer_connect_keys(cl->net, cl->endpoint, PROTO_MAX_MSG,
                                               cl->use_keys ? &cl->keys : NULL, err, sizeof err);
            if (!cl->sock || net_send(cl->sock, out) < 0) {
                    fprintf(stderr, "rayfarm: reconnect %s\n", cl->sock ? cl->endpoint : err);
                return -1;
            }
            retry_s *= 2;
            resend = now + retry_s;
        }
        if (left > resend - now)
            left = resend - now;
        if (interrupted) {
            return -1;
        }
        net_pollitem_t it = {cl->sock, -1, false};
        long ms = (long)(left * 1000) + 1;
        if (net_poll(&it, 1, ms > 200 ? 200 : ms) < 0)
            return -1;
        if (!it.readable)
            continue;
        rc = net_recv(cl->sock, fr, false);
        if (rc == 1)
            continue;
        if (rc != 0) {
            fprintf(stderr, "rayfarm: receive failed\n");
            return -1;
        }
        char err[256];
        int d = proto_decode(fr, rep, err, sizeof err);
        if (d == PROTO_EVERSION) {
            fprintf(stderr, "rayfarm: the master refused us: %s%s%s\n", err,
                    rep->cmd == PROTO_ERROR ? ": " : "", rep->cmd == PROTO_ERROR ? rep->text : "");
            return -1;
        }
        if (d != PROTO_OK) {
            fprintf(stderr, "rayfarm: malformed answer from the master: %s\n", err);
            return -1;
        }
        if (rep->cmd == PROTO_ERROR) {
            fprintf(stderr, "rayfarm: the master refused: %s\n", rep->text);
            return -1;
        }
        if (rep->cmd != PROTO_REPLY) {
            proto_msg_release(rep);
            frames_release(fr);
            continue; /* not for a client: ignore */
        }
        return 0;
    }
}

static int client_call(client_t *cl, const proto_msg_t *req, proto_msg_t *rep, frames_t *fr)
{
    frames_t out;
    frames_init(fr);
    proto_msg_init(rep, 0);
    if (proto_encode(req, &out) < 0) {
        fprintf(stderr, "rayfarm: cannot encode %s\n", proto_cmd_name(req->cmd));
        return -1;
    }
    int rc = client_call_frames(cl, &out, rep, fr);
    frames_release(&out);
    return rc;
}

static void reply_done(proto_msg_t *rep, frames_t *fr)
{
    proto_msg_release(rep);
    frames_release(fr);
}

/* ---- shared option handling ----------------------------------------------- */

static const char *default_master(void)
{
    const char *e = getenv("RAYFARM_MASTER");
    return e && *e ? e : NULL;
}

static int parse_job_id(const char *s, uint64_t *id)
{
    char *end;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (!*s || *end || errno || v == 0 || s[0] == '-') {
        fprintf(stderr, "rayfarm: '%s' is not a job id\n", s);
        return -1;
    }
    *id = v;
    return 0;
}

static int parse_timeout(const char *s, double *t)
{
    char *end;
    double v = strtod(s, &end);
    if (!*s || *end || !(v > 0 && v < 1e6)) {
        fprintf(stderr, "rayfarm: --timeout: expected seconds > 0, got '%s'\n", s);
        return -1;
    }
    *t = v;
    return 0;
}

/* Fails early (before a long render) when path's directory is not
 * writable. NULL passes. 0 / -1 with a message printed. */
static int check_writable(const char *path)
{
    if (!path)
        return 0;
    char dir[4096];
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(dir, sizeof dir, ".");
    else if (slash == path)
        snprintf(dir, sizeof dir, "/");
    else
        snprintf(dir, sizeof dir, "%.*s", (int)(slash - path), path);
    if (access(dir, W_OK | X_OK) != 0) {
        fprintf(stderr, "rayfarm: %s: cannot write in %s: %s\n", path, dir, strerror(errno));
        return -1;
    }
    return 0;
}

/* ---- progress ------------------------------------------------------------- */

typedef struct progress {
    bool quiet, tty;
    double last_print;
    uint32_t last_rows;
    int last_state;
} progress_t;

static void progress_show(progress_t *p, const proto_job_status_t *s, bool final)
{
    if (p->quiet)
        return;
    double now = stats_now();
    if (!final && s->rows_done == p->last_rows && s->state == p->last_state &&
        now - p->last_print < 5.0)
        return;
    if (!final && !p->tty && now - p->last_print < 1.0 && s->state == p->last_state)
        return;
    p->last_print = now;
    p->last_rows = s->rows_done;
    p->last_state = s->state;
    int pct = s->height ? (int)(100.0 * s->rows_done / s->height) : 0;
    double rps = s->elapsed_s > 0 ? (double)counters_rays(&s->counters) / s->elapsed_s : 0;
    char eta[32] = "-";
    if (s->rows_done > 0 && s->rows_done < (uint32_t)s->height)
        snprintf(eta, sizeof eta, "%.1f s",
                 s->elapsed_s * (s->height - s->rows_done) / s->rows_done);
    if (p->tty) {
        int bar = pct / 4;
        fprintf(stderr, "\rjob %llu [%-25.*s] %3d%%  bands %u/%u  %.2f Mrays/s  ETA %s   ",
                (unsigned long long)s->id, bar, "#########################", pct, s->bands_done,
                s->bands_total, rps / 1e6, eta);
        if (final)
            fputc('\n', stderr);
    } else {
        fprintf(stderr, "job %llu: %s %d%%, bands %u/%u, %.2f Mrays/s, ETA %s\n",
                (unsigned long long)s->id, proto_job_state_name(s->state), pct, s->bands_done,
                s->bands_total, rps / 1e6, eta);
    }
    fflush(stderr);
}

/* ---- waiting for a job ---------------------------------------------------- */

/* Checks the local farm's processes while waiting (farm_render_local). */
typedef int (*alive_fn)(void *ctx);

typedef struct wait_opts {
    const char *out;             /* PNG path */
    const char *preview;         /* partial PNG path or NULL */
    const char *stats_json;      /* or NULL */
    const scene_t *scene;        /* for the stats JSON (NULL: not at hand) */
    render_times_t times;        /* load/build of the client; render_s filled here */
    bool quiet;
    alive_fn alive;
    void *alive_ctx;
} wait_opts_t;

/* Fetches the job's PNG (partial allowed or not) and writes it. 0 / -1;
 * 1 when not available (partial not ready). */
static int fetch_png(client_t *cl, uint64_t id, bool partial, const char *path,
                     proto_job_status_t *st)
{
    proto_msg_t req, rep;
    frames_t fr;
    proto_msg_init(&req, PROTO_FETCH);
    req.job = id;
    req.flags = partial ? PROTO_FETCH_PARTIAL : 0;
    if (client_call(cl, &req, &rep, &fr) < 0)
        return -1;
    int rc = 1;
    if (rep.reply.ok && rep.blob && rep.blob_len > 0) {
        char err[512];
        if (report_write_file(path, (const char *)rep.blob, rep.blob_len, err, sizeof err) < 0) {
            fprintf(stderr, "rayfarm: %s\n", err);
            rc = -1;
        } else {
            rc = 0;
        }
    } else if (!partial) {
        fprintf(stderr, "rayfarm: fetch job %llu: %s\n", (unsigned long long)id, rep.reply.error);
        rc = -1;
    }
    if (st && rep.reply.njobs == 1)
        *st = rep.reply.jobs[0];
    reply_done(&rep, &fr);
    return rc;
}

static int get_status(client_t *cl, uint64_t id, proto_job_status_t *st)
{
    proto_msg_t req, rep;
    frames_t fr;
    proto_msg_init(&req, PROTO_STATUS);
    req.job = id;
    req.has_job = true;
    if (client_call(cl, &req, &rep, &fr) < 0)
        return -1;
    int rc = 0;
    if (!rep.reply.ok || rep.reply.njobs != 1 || rep.reply.jobs[0].id != id) {
        fprintf(stderr, "rayfarm: status of job %llu: %s\n", (unsigned long long)id,
                rep.reply.error[0] ? rep.reply.error : "unexpected answer");
        rc = -1;
    } else {
        *st = rep.reply.jobs[0];
    }
    reply_done(&rep, &fr);
    return rc;
}

static int wait_job(client_t *cl, uint64_t id, wait_opts_t *wo)
{
    progress_t p = {wo->quiet, isatty(2) != 0, 0, UINT32_MAX, -1};
    uint32_t preview_bands = UINT32_MAX;
    double last_preview = 0;
    proto_job_status_t st;
    for (;;) {
        if (interrupted) {
            if (!wo->quiet && p.tty)
                fputc('\n', stderr);
            fprintf(stderr, "rayfarm: interrupted; job %llu keeps running on the master "
                            "(rayfarm wait %llu -o FILE)\n",
                    (unsigned long long)id, (unsigned long long)id);
            return 130;
        }
        if (wo->alive && wo->alive(wo->alive_ctx) < 0)
            return 1;
        if (get_status(cl, id, &st) < 0)
            return 1;
        bool finished = st.state != JOB_QUEUED && st.state != JOB_RUNNING;
        progress_show(&p, &st, finished);
        if (st.state == JOB_DONE)
            break;
        if (finished) {
            fprintf(stderr, "rayfarm: job %llu %s%s%s\n", (unsigned long long)id,
                    proto_job_state_name(st.state), st.error[0] ? ": " : "", st.error);
            return 1;
        }
        double now = stats_now();
        if (wo->preview && st.bands_done != preview_bands && now - last_preview >= 0.5) {
            if (fetch_png(cl, id, true, wo->preview, NULL) < 0)
                return 1;
            preview_bands = st.bands_done;
            last_preview = now;
        }
        /* Near the end, poll faster: the last rows are when waiting shows. */
        bool ending = st.height > 0 && (uint64_t)st.rows_done * 10 >= (uint64_t)st.height * 9;
        sleep_ms(ending ? POLL_END_MS : POLL_MS);
    }
    if (fetch_png(cl, id, false, wo->out, &st) != 0)
        return 1;
    if (wo->preview && fetch_png(cl, id, false, wo->preview, NULL) != 0)
        return 1;
    wo->times.render_s = st.elapsed_s;
    if (wo->stats_json) {
        char err[512];
        if (report_write_json(wo->stats_json, st.width, st.height, &st.counters, &wo->times,
                              wo->scene, NULL, err, sizeof err) < 0) {
            fprintf(stderr, "rayfarm: %s\n", err);
            return 1;
        }
    }
    if (!wo->quiet)
        report_line(stderr, st.width, st.height, &st.counters, &wo->times);
    return 0;
}

/* ---- submit --------------------------------------------------------------- */

typedef struct submit_opts {
    const render_opts_t *o;
    const char *endpoint;
    const char *preview;
    bool detach;
    int priority;
    double timeout_s;
    alive_fn alive;
    void *alive_ctx;
} submit_opts_t;

/* A random key for one submission (PROTO_TOKEN_LEN hex digits), so that
 * the master answers a resent SUBMIT with the job the first one made.
 * Empty when /dev/urandom cannot be read: the job is then submitted
 * without one, as before. */
static void new_token(char out[PROTO_TOKEN_LEN + 1])
{
    uint8_t b[PROTO_TOKEN_LEN / 2];
    out[0] = 0;
    FILE *f = fopen("/dev/urandom", "rb");
    if (!f)
        return;
    size_t n = fread(b, 1, sizeof b, f);
    fclose(f);
    if (n != sizeof b)
        return;
    for (size_t i = 0; i < sizeof b; i++)
        snprintf(out + 2 * i, 3, "%02x", b[i]);
}

static int submit_run(const submit_opts_t *so)
{
    const render_opts_t *o = so->o;
    char err[1024];
    render_times_t t = {0};
    if (check_writable(o->out) < 0 || check_writable(so->preview) < 0 ||
        check_writable(o->stats_json) < 0)
        return 1;
    assets_t assets;
    /* Load here with a recording reader: validates the scene and collects
     * every file it reads into the bundle. */
    scene_t *s = render_opts_load_scene(o->scene, o->accel, NULL, 1, &assets, &t, err, sizeof err);
    if (!s) {
        assets_release(&assets);
        fprintf(stderr, "rayfarm: %s\n", err);
        return 1;
    }
    int status = 1;
    uint8_t *blob = NULL;
    size_t blob_len = 0;
    proto_msg_t req, rep;
    frames_t fr;
    client_t cl;
    proto_msg_init(&req, PROTO_SUBMIT);
    proto_job_t *j = &req.jobspec;
    j->rs = o->rs;
    if (render_settings_resolve(&j->rs, s, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm: %s\n", err);
        goto out_scene;
    }
    j->accel = o->accel;
    j->bits = o->bits;
    j->band_rows = o->band_rows > j->rs.height ? j->rs.height : o->band_rows;
    j->priority = so->priority;
    new_token(j->token);
    if (assets.nitems == 0 || snprintf(j->scene, sizeof j->scene, "%s", assets.items[0].name) >=
                                  (int)sizeof j->scene) {
        fprintf(stderr, "rayfarm: %s: scene name too long\n", o->scene);
        goto out_scene;
    }
    if (proto_job_check(j, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm: %s\n", err);
        goto out_scene;
    }
    if (bundle_pack(&assets, &blob, &blob_len, req.hash, err, sizeof err) < 0) {
        fprintf(stderr, "rayfarm: %s\n", err);
        goto out_scene;
    }
    req.blob = blob;
    req.blob_len = blob_len;
    if (client_open(&cl, so->endpoint, so->timeout_s) < 0)
        goto out_blob;
    if (client_call(&cl, &req, &rep, &fr) < 0)
        goto out_client;
    if (!rep.reply.ok) {
        fprintf(stderr, "rayfarm: submit refused: %s\n", rep.reply.error);
        reply_done(&rep, &fr);
        goto out_client;
    }
    uint64_t id = rep.reply.job;
    reply_done(&rep, &fr);
    free(blob);
    blob = NULL;
    if (so->detach) {
        printf("%llu\n", (unsigned long long)id);
        fflush(stdout);
        status = 0;
        goto out_client;
    }
    if (!o->quiet)
        fprintf(stderr, "rayfarm: job %llu submitted to %s (%zu files, %dx%d)\n",
                (unsigned long long)id, so->endpoint, assets.nitems, j->rs.width, j->rs.height);
    wait_opts_t wo = {o->out, so->preview, o->stats_json, s, t, o->quiet, so->alive,
                      so->alive_ctx};
    status = wait_job(&cl, id, &wo);
out_client:
    client_close(&cl);
out_blob:
    free(blob);
out_scene:
    scene_destroy(&s);
    assets_release(&assets);
    return status;
}

static void submit_usage(FILE *f)
{
    fprintf(f,
            "usage: rayfarm submit --master ENDPOINT SCENE -o OUT.png [options]\n\n"
            "farm options:\n"
            "  --master ENDPOINT      the master (or $RAYFARM_MASTER)\n"
            "  --detach               print the job id and return at once\n"
            "  --preview FILE         keep a partial PNG updated while bands arrive\n"
            "  --priority N           higher runs first (-1000..1000, default 0)\n"
            "  --timeout SEC          give up when the master does not answer (30)\n"
            "  --keys DIR             CURVE keys (or $RAYFARM_KEYS once it holds master.pub)\n\n"
            "render options:\n%s",
            render_opts_usage);
}

int cmd_submit(int argc, char **argv)
{
    render_opts_t o;
    render_opts_default(&o);
    submit_opts_t so = {&o, default_master(), NULL, false, 0, DEFAULT_TIMEOUT_S, NULL, NULL};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        bool has = i + 1 < argc;
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            submit_usage(stdout);
            return 0;
        } else if (strcmp(a, "--master") == 0 && has) {
            so.endpoint = argv[++i];
        } else if (strcmp(a, "--keys") == 0 && has) {
            keys_dir = argv[++i];
        } else if (strcmp(a, "--detach") == 0) {
            so.detach = true;
        } else if (strcmp(a, "--preview") == 0 && has) {
            so.preview = argv[++i];
        } else if (strcmp(a, "--timeout") == 0 && has) {
            if (parse_timeout(argv[++i], &so.timeout_s) < 0)
                return 2;
        } else if (strcmp(a, "--priority") == 0 && has) {
            char *end;
            long v = strtol(argv[++i], &end, 10);
            if (*end || v < -1000 || v > 1000) {
                fprintf(stderr, "rayfarm: --priority: expected -1000..1000\n");
                return 2;
            }
            so.priority = (int)v;
        } else {
            int r = render_opts_parse_one(&o, argc, argv, &i);
            if (r < 0)
                return 2;
            if (r == 1)
                continue;
            if (a[0] == '-' || o.scene) {
                fprintf(stderr, "rayfarm submit: unexpected argument '%s'\n", a);
                submit_usage(stderr);
                return 2;
            }
            o.scene = a;
        }
    }
    if (!so.endpoint || !o.scene || (!o.out && !so.detach)) {
        fprintf(stderr, "rayfarm submit: --master ENDPOINT, a SCENE and -o OUT.png are required\n");
        submit_usage(stderr);
        return 2;
    }
    image_opts_t io;
    if (render_opts_output(&o, &io) < 0 || render_opts_farm_output(&io) < 0)
        return 2;
    if (so.detach && (so.preview || o.stats_json)) {
        fprintf(stderr, "rayfarm submit: --detach does not wait: use rayfarm wait for "
                        "--preview and --stats-json\n");
        return 2;
    }
    catch_signals();
    return submit_run(&so);
}

/* ---- status, wait, cancel, workers ---------------------------------------- */

/* Parses [--master EP] [--timeout S] and up to one positional argument. */
static int parse_simple(int argc, char **argv, const char *usage, const char **endpoint,
                        double *timeout_s, const char **pos, bool pos_required)
{
    *endpoint = default_master();
    *timeout_s = DEFAULT_TIMEOUT_S;
    *pos = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            printf("usage: %s\n", usage);
            return 1;
        } else if (strcmp(a, "--master") == 0 && i + 1 < argc) {
            *endpoint = argv[++i];
        } else if (strcmp(a, "--timeout") == 0 && i + 1 < argc) {
            if (parse_timeout(argv[++i], timeout_s) < 0)
                return -1;
        } else if (strcmp(a, "--keys") == 0 && i + 1 < argc) {
            keys_dir = argv[++i];
        } else if (a[0] != '-' && !*pos) {
            *pos = a;
        } else {
            fprintf(stderr, "rayfarm %s: unexpected argument '%s'\nusage: %s\n", argv[0], a,
                    usage);
            return -1;
        }
    }
    if (!*endpoint || (pos_required && !*pos)) {
        fprintf(stderr, "usage: %s\n", usage);
        return -1;
    }
    return 0;
}

int cmd_status(int argc, char **argv)
{
    const char *ep, *pos;
    double timeout;
    int p = parse_simple(argc, argv, "rayfarm status --master ENDPOINT [JOB]", &ep, &timeout,
                         &pos, false);
    if (p != 0)
        return p > 0 ? 0 : 2;
    proto_msg_t req, rep;
    proto_msg_init(&req, PROTO_STATUS);
    if (pos) {
        if (parse_job_id(pos, &req.job) < 0)
            return 2;
        req.has_job = true;
    }
    catch_signals();
    client_t cl;
    frames_t fr;
    if (client_open(&cl, ep, timeout) < 0)
        return 1;
    int status = 1;
    if (client_call(&cl, &req, &rep, &fr) == 0) {
        if (!rep.reply.ok) {
            fprintf(stderr, "rayfarm: %s\n", rep.reply.error);
        } else {
            printf("%-6s %-10s %-11s %-11s %5s %9s %12s  %s\n", "JOB", "STATE", "SIZE", "BANDS",
                   "ROWS", "ELAPSED", "RAYS", "SCENE");
            for (size_t i = 0; i < rep.reply.njobs; i++) {
                const proto_job_status_t *s = &rep.reply.jobs[i];
                char size[32], bands[32];
                snprintf(size, sizeof size, "%dx%d", s->width, s->height);
                snprintf(bands, sizeof bands, "%u/%u", s->bands_done, s->bands_total);
                printf("%-6llu %-10s %-11s %-11s %4d%% %8.2fs %12llu  %s%s%s\n",
                       (unsigned long long)s->id, proto_job_state_name(s->state), size, bands,
                       s->height ? (int)(100.0 * s->rows_done / s->height) : 0, s->elapsed_s,
                       (unsigned long long)counters_rays(&s->counters), s->scene,
                       s->error[0] ? "  " : "", s->error);
            }
            status = 0;
        }
        reply_done(&rep, &fr);
    }
    client_close(&cl);
    return status;
}

int cmd_wait(int argc, char **argv)
{
    const char *ep = default_master(), *job = NULL, *out = NULL, *preview = NULL, *stats = NULL;
    double timeout = DEFAULT_TIMEOUT_S;
    bool quiet = false;
    const char *usage = "rayfarm wait --master ENDPOINT JOB -o OUT.png [--preview FILE] "
                        "[--stats-json FILE] [-q]";
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        bool has = i + 1 < argc;
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            printf("usage: %s\n", usage);
            return 0;
        } else if (strcmp(a, "--master") == 0 && has) {
            ep = argv[++i];
        } else if ((strcmp(a, "-o") == 0 || strcmp(a, "--output") == 0) && has) {
            out = argv[++i];
        } else if (strcmp(a, "--preview") == 0 && has) {
            preview = argv[++i];
        } else if (strcmp(a, "--stats-json") == 0 && has) {
            stats = argv[++i];
        } else if (strcmp(a, "--keys") == 0 && has) {
            keys_dir = argv[++i];
        } else if (strcmp(a, "--timeout") == 0 && has) {
            if (parse_timeout(argv[++i], &timeout) < 0)
                return 2;
        } else if (strcmp(a, "-q") == 0 || strcmp(a, "--quiet") == 0) {
            quiet = true;
        } else if (a[0] != '-' && !job) {
            job = a;
        } else {
            fprintf(stderr, "rayfarm wait: unexpected argument '%s'\nusage: %s\n", a, usage);
            return 2;
        }
    }
    uint64_t id;
    if (!ep || !job || !out) {
        fprintf(stderr, "usage: %s\n", usage);
        return 2;
    }
    if (parse_job_id(job, &id) < 0)
        return 2;
    if (check_writable(out) < 0 || check_writable(preview) < 0 || check_writable(stats) < 0)
        return 1;
    catch_signals();
    client_t cl;
    if (client_open(&cl, ep, timeout) < 0)
        return 1;
    wait_opts_t wo;
    memset(&wo, 0, sizeof wo);
    wo.out = out;
    wo.preview = preview;
    wo.stats_json = stats;
    wo.quiet = quiet;
    int status = wait_job(&cl, id, &wo);
    client_close(&cl);
    return status;
}

int cmd_cancel(int argc, char **argv)
{
    const char *ep, *pos;
    double timeout;
    int p = parse_simple(argc, argv, "rayfarm cancel --master ENDPOINT JOB", &ep, &timeout, &pos,
                         true);
    if (p != 0)
        return p > 0 ? 0 : 2;
    proto_msg_t req, rep;
    proto_msg_init(&req, PROTO_CANCEL);
    if (parse_job_id(pos, &req.job) < 0)
        return 2;
    catch_signals();
    client_t cl;
    frames_t fr;
    if (client_open(&cl, ep, timeout) < 0)
        return 1;
    int status = 1;
    if (client_call(&cl, &req, &rep, &fr) == 0) {
        if (rep.reply.ok) {
            printf("job %llu cancelled\n", (unsigned long long)req.job);
            status = 0;
        } else {
            fprintf(stderr, "rayfarm: cancel: %s\n", rep.reply.error);
        }
        reply_done(&rep, &fr);
    }
    client_close(&cl);
    return status;
}

int cmd_workers(int argc, char **argv)
{
    const char *ep, *pos;
    double timeout;
    int p = parse_simple(argc, argv, "rayfarm workers --master ENDPOINT", &ep, &timeout, &pos,
                         false);
    if (p != 0)
        return p > 0 ? 0 : 2;
    if (pos) {
        fprintf(stderr, "usage: rayfarm workers --master ENDPOINT\n");
        return 2;
    }
    proto_msg_t req, rep;
    proto_msg_init(&req, PROTO_WORKERS);
    catch_signals();
    client_t cl;
    frames_t fr;
    if (client_open(&cl, ep, timeout) < 0)
        return 1;
    int status = 1;
    if (client_call(&cl, &req, &rep, &fr) == 0) {
        printf("%-6s %-32s %7s %8s %10s %10s\n", "ID", "NAME", "THREADS", "INFLIGHT", "BANDS",
               "LAST_SEEN");
        for (size_t i = 0; i < rep.reply.nworkers; i++) {
            const proto_worker_info_t *w = &rep.reply.workers[i];
            printf("%-6llu %-32s %7d %8d %10llu %9.1fs\n", (unsigned long long)w->id, w->name,
                   w->threads, w->inflight, (unsigned long long)w->bands_done, w->last_seen_s);
        }
        status = 0;
        reply_done(&rep, &fr);
    }
    client_close(&cl);
    return status;
}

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

/* ---- render --workers N: a farm on this machine ---------------------------- */

typedef struct local_farm {
    pid_t pids[1 + 64];        /* [0] the master, then the workers */
    int npids;
    char dir[512];             /* temporary directory for the ipc socket */
    char sock_path[600];
} local_farm_t;

static pid_t spawn(char *const argv[])
{
    pid_t parent = getpid();
    pid_t pid = fork();
    if (pid != 0)
        return pid; /* -1 or the child's */
    /* Child: die with the parent, restore default signals, exec. */
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent)
        _exit(127);
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    signal(SIGPIPE, SIG_DFL);
    unsetenv("RAYFARM_KEYS"); /* the local farm talks over a private ipc path, in clear */
    execv(argv[0], argv);
    fprintf(stderr, "rayfarm: exec %s: %s\n", argv[0], strerror(errno));
    _exit(127);
}

static void farm_stop(local_farm_t *f)
{
    /* Everyone at once (the image is written: no worker needs the master
     * any more, a BYE to a master that is leaving is harmless), then reap
     * with short polls: this is wall time of every `render --workers`. */
    for (int i = 0; i < f->npids; i++)
        if (f->pids[i] > 0)
            kill(f->pids[i], SIGTERM);
    double deadline = stats_now() + 5.0;
    for (int i = 0; i < f->npids; i++) {
        if (f->pids[i] <= 0)
            continue;
        for (;;) {
            pid_t r = waitpid(f->pids[i], NULL, WNOHANG);
            if (r == f->pids[i] || (r < 0 && errno != EINTR))
                break;
            if (stats_now() > deadline) {
                kill(f->pids[i], SIGKILL);
                waitpid(f->pids[i], NULL, 0);
                break;
            }
            sleep_ms(2);
        }
        f->pids[i] = 0;
    }
    if (f->sock_path[0])
        unlink(f->sock_path);
    if (f->dir[0])
        rmdir(f->dir);
}

/* alive_fn: fails when the master or every worker has exited. */
static int farm_alive(void *ctx)
{
    local_farm_t *f = ctx;
    int workers = 0;
    for (int i = 0; i < f->npids; i++) {
        if (f->pids[i] <= 0)
            continue;
        int st;
        pid_t r = waitpid(f->pids[i], &st, WNOHANG);
        if (r == f->pids[i]) {
            fprintf(stderr, "rayfarm: local %s (pid %ld) exited with status %d\n",
                    i == 0 ? "master" : "worker", (long)f->pids[i],
                    WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st));
            f->pids[i] = 0;
            if (i == 0)
                return -1;
        } else if (i > 0) {
            workers++;
        }
    }
    return workers > 0 ? 0 : -1;
}

int farm_render_local(const struct render_opts *o)
{
    char exe[4096];
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (n <= 0) {
        fprintf(stderr, "rayfarm: cannot find my own binary (/proc/self/exe)\n");
        return 1;
    }
    exe[n] = 0;
    char *slash = strrchr(exe, '/');
    if (!slash)
        return 1;
    *slash = 0;
    char master_bin[4200], worker_bin[4200];
    snprintf(master_bin, sizeof master_bin, "%s/rayfarm-master", exe);
    snprintf(worker_bin, sizeof worker_bin, "%s/rayfarm-worker", exe);
    if (access(master_bin, X_OK) != 0 || access(worker_bin, X_OK) != 0) {
        fprintf(stderr, "rayfarm: --workers needs %s and %s\n", master_bin, worker_bin);
        return 1;
    }
    if (o->workers < 1 || o->workers > 64) {
        fprintf(stderr, "rayfarm: --workers: 1..64\n");
        return 2;
    }
    local_farm_t f;
    memset(&f, 0, sizeof f);
    const char *tmp = getenv("TMPDIR");
    if (!tmp || !*tmp || strlen(tmp) > 60)
        tmp = "/tmp";
    snprintf(f.dir, sizeof f.dir, "%s/rayfarm-XXXXXX", tmp);
    if (!mkdtemp(f.dir)) {
        fprintf(stderr, "rayfarm: mkdtemp %s: %s\n", f.dir, strerror(errno));
        return 1;
    }
    snprintf(f.sock_path, sizeof f.sock_path, "%s/master.ipc", f.dir);
    char endpoint[700];
    snprintf(endpoint, sizeof endpoint, "ipc://%s", f.sock_path);
    no_keys = true;
    /* Its workers must not pick up CURVE keys from the environment either
     * (the private master has none: the handshake would never complete). */
    unsetenv("RAYFARM_KEYS");
    catch_signals();

    char threads[16];
    snprintf(threads, sizeof threads, "%d", o->threads > 0 ? o->threads : 1);
    char *margv[] = {master_bin, "--bind", endpoint, "--quiet", NULL};
    char *wargv[] = {worker_bin, "--master", endpoint, "--threads", threads, "--quiet", NULL};
    int status = 1;
    f.pids[0] = spawn(margv);
    f.npids = 1;
    if (f.pids[0] < 0) {
        fprintf(stderr, "rayfarm: fork: %s\n", strerror(errno));
        f.pids[0] = 0;
        goto out;
    }
    for (int i = 0; i < o->workers; i++) {
        pid_t p = spawn(wargv);
        if (p < 0) {
            fprintf(stderr, "rayfarm: fork: %s\n", strerror(errno));
            goto out;
        }
        f.pids[f.npids++] = p;
    }
    submit_opts_t so = {o, endpoint, NULL, false, 0, DEFAULT_TIMEOUT_S, farm_alive, &f};
    status = submit_run(&so);
    if (status == 130)
        status = 1;
out:
    farm_stop(&f);
    return status;
}
