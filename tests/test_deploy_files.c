/*
 * test_deploy_files.c - the deployment files say what docs/deploy.md says.
 *
 *  - docker/Dockerfile: a build stage that runs the README's own install and
 *    build commands (`make deps`, then `make`) and a runtime stage that
 *    copies the binaries, or one that builds the Debian package as
 *    docs/deploy.md says (`apt-get build-dep ./`, `dpkg-buildpackage`) and
 *    a runtime stage that installs it; a HEALTHCHECK, a non-root USER
 *    (tests/containers.sh builds and runs the image for real);
 *  - docker/compose.yaml (YAML, parsed with libyaml): services master and
 *    worker; the worker is scalable (no container_name, no fixed host port)
 *    and finds the master by service name on the master's bound port; both
 *    have a healthcheck, mount the "keys" volume at /keys, RAYFARM_KEYS=/keys;
 *  - docker/k8s/ *.yaml: every document has apiVersion, kind, metadata.name;
 *    kinds Deployment, Service and Secret are there; selectors match pod
 *    labels; the Service selects the master and the workers connect to the
 *    Service's name and port; the Secret is mounted at /keys in every pod;
 *  - scripts/: systemd units (ExecStart, EnvironmentFile, not root), the
 *    EnvironmentFile example, the Slurm script (one task per node), shell
 *    syntax of every script; start-workers-ssh.sh really starts, lists and
 *    stops workers on two "hosts" (an ssh stand-in that runs the remote
 *    command locally, each host with its own HOME) against a master on
 *    127.0.0.1 when the binaries are built ($RAYFARM_BIN, default bin).
 *
 * YAML is parsed with libyaml (Debian libyaml-dev, in `make deps`); the
 * Makefile links this test program alone with -lyaml.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include <dirent.h>
#include <errno.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml.h>

#include "support/farm.h"
#include "support/files.h"
#include "support/proc.h"
#include "support/skip.h"

#define DOCKERFILE "docker/Dockerfile"
#define COMPOSE "docker/compose.yaml"
#define K8S_DIR "docker/k8s"
#define README "README.md"
#define SSH_SCRIPT "scripts/start-workers-ssh.sh"
#define SLURM_SCRIPT "scripts/slurm/rayfarm-workers.sbatch"
#define UNIT_MASTER "scripts/systemd/rayfarm-master.service"
#define UNIT_WORKER "scripts/systemd/rayfarm-worker.service"
#define ENV_EXAMPLE "scripts/systemd/rayfarm.env.example"
#define DEADLINE_S 60

/* ---- small helpers ----------------------------------------------------------- */

static bool starts_with(const char *s, const char *p)
{
    return strncmp(s, p, strlen(p)) == 0;
}

static bool ieq(const char *a, const char *b)
{
    for (; *a && *b; a++, b++) {
        char x = *a >= 'a' && *a <= 'z' ? (char)(*a - 32) : *a;
        char y = *b >= 'a' && *b <= 'z' ? (char)(*b - 32) : *b;
        if (x != y)
            return false;
    }
    return *a == *b;
}

/* The port of an endpoint "tcp://HOST:PORT" (host copied into host), or -1. */
static int endpoint_port(const char *ep, char *host, size_t hostlen)
{
    if (!starts_with(ep, "tcp://"))
        return -1;
    const char *h = ep + 6;
    const char *colon = strrchr(h, ':');
    if (!colon || colon == h)
        return -1;
    if (host)
        snprintf(host, hostlen, "%.*s", (int)(colon - h), h);
    char *end;
    long p = strtol(colon + 1, &end, 10);
    if (*end || p < 1 || p > 65535)
        return -1;
    return (int)p;
}

/* Runs "sh -c cmd" and returns its exit status (-1 when it did not exit). */
static int sh(const char *cmd)
{
    fflush(stdout);
    fflush(stderr);
    int st = system(cmd);
    if (st == -1 || !WIFEXITED(st))
        return -1;
    return WEXITSTATUS(st);
}

/* ---- libyaml -------------------------------------------------------------- */

#define MAX_DOCS 16

/* Every document of a YAML file (empty documents skipped). */
typedef struct ydocs {
    yaml_document_t doc[MAX_DOCS];
    int n;
    char *text;
} ydocs_t;

static void ydocs_load(ydocs_t *ds, const char *path)
{
    memset(ds, 0, sizeof *ds);
    ds->text = slurp_or_fail(path, NULL);
    yaml_parser_t p;
    assert_int_equal(yaml_parser_initialize(&p), 1);
    yaml_parser_set_input_string(&p, (const unsigned char *)ds->text, strlen(ds->text));
    for (;;) {
        yaml_document_t d;
        if (!yaml_parser_load(&p, &d))
            fail_msg("%s:%zu:%zu: YAML: %s", path, p.problem_mark.line + 1,
                     p.problem_mark.column + 1, p.problem ? p.problem : "error");
        if (d.nodes.start == d.nodes.top) { /* no root: end of the stream */
            yaml_document_delete(&d);
            break;
        }
        if (ds->n == MAX_DOCS)
            fail_msg("%s: more than %d documents", path, MAX_DOCS);
        ds->doc[ds->n++] = d;
    }
    yaml_parser_delete(&p);
    assert_true(ds->n > 0);
}

static void ydocs_free(ydocs_t *ds)
{
    for (int i = 0; i < ds->n; i++)
        yaml_document_delete(&ds->doc[i]);
    free(ds->text);
    ds->n = 0;
}

static yaml_node_t *ynode(yaml_document_t *d, int id)
{
    if (id < 1 || d->nodes.start + id > d->nodes.top)
        return NULL;
    return d->nodes.start + id - 1;
}

static yaml_node_t *yroot(yaml_document_t *d)
{
    return ynode(d, 1);
}

/* The scalar text of n, NULL when n is not a scalar. */
static const char *ystr(const yaml_node_t *n)
{
    return n && n->type == YAML_SCALAR_NODE ? (const char *)n->data.scalar.value : NULL;
}

/* Value of key in mapping n (NULL when n is no mapping or has no key). */
static yaml_node_t *yget(yaml_document_t *d, yaml_node_t *n, const char *key)
{
    if (!n || n->type != YAML_MAPPING_NODE)
        return NULL;
    for (yaml_node_pair_t *p = n->data.mapping.pairs.start; p < n->data.mapping.pairs.top; p++) {
        const char *k = ystr(ynode(d, p->key));
        if (k && strcmp(k, key) == 0)
            return ynode(d, p->value);
    }
    return NULL;
}

/* Follows a dotted path of mapping keys: "spec.template.spec". */
static yaml_node_t *ypath(yaml_document_t *d, yaml_node_t *n, const char *path)
{
    char buf[256];
    snprintf(buf, sizeof buf, "%s", path);
    for (char *save = NULL, *k = strtok_r(buf, ".", &save); k && n; k = strtok_r(NULL, ".", &save))
        n = yget(d, n, k);
    return n;
}

static int ylen(const yaml_node_t *n)
{
    if (!n)
        return 0;
    if (n->type == YAML_SEQUENCE_NODE)
        return (int)(n->data.sequence.items.top - n->data.sequence.items.start);
    if (n->type == YAML_MAPPING_NODE)
        return (int)(n->data.mapping.pairs.top - n->data.mapping.pairs.start);
    return 0;
}

static yaml_node_t *yitem(yaml_document_t *d, yaml_node_t *n, int i)
{
    if (!n || n->type != YAML_SEQUENCE_NODE || i < 0 || i >= ylen(n))
        return NULL;
    return ynode(d, n->data.sequence.items.start[i]);
}

/* Environment value of name in a compose "environment" (mapping or list of
 * "K=V") or a k8s "env" list ({name, value}). NULL when absent. */
static const char *yenv(yaml_document_t *d, yaml_node_t *env, const char *name)
{
    if (!env)
        return NULL;
    if (env->type == YAML_MAPPING_NODE) {
        yaml_node_t *v = yget(d, env, name);
        return v ? (ystr(v) ? ystr(v) : "") : NULL;
    }
    for (int i = 0; i < ylen(env); i++) {
        yaml_node_t *it = yitem(d, env, i);
        const char *s = ystr(it);
        if (s) {
            size_t l = strlen(name);
            if (strncmp(s, name, l) == 0 && s[l] == '=')
                return s + l + 1;
        } else if (it && it->type == YAML_MAPPING_NODE) {
            const char *k = ystr(yget(d, it, "name"));
            if (k && strcmp(k, name) == 0) {
                const char *v = ystr(yget(d, it, "value"));
                return v ? v : "";
            }
        }
    }
    return NULL;
}

/* True when the sequence n (a command) has an item equal to s, or an item
 * containing sub when s is NULL. */
static bool yseq_has(yaml_document_t *d, yaml_node_t *n, const char *s, const char *sub)
{
    for (int i = 0; i < ylen(n); i++) {
        const char *v = ystr(yitem(d, n, i));
        if (v && ((s && strcmp(v, s) == 0) || (sub && strstr(v, sub))))
            return true;
    }
    return false;
}

/* The value after "--bind" in a command sequence (an item of its own, or
 * a word of a `sh -c` script, quotes removed), or NULL. */
static const char *ycmd_bind(yaml_document_t *d, yaml_node_t *cmd)
{
    static char buf[256];
    for (int i = 0; i < ylen(cmd); i++) {
        const char *v = ystr(yitem(d, cmd, i));
        if (v && strcmp(v, "--bind") == 0)
            return ystr(yitem(d, cmd, i + 1));
        const char *b = v ? strstr(v, "--bind ") : NULL;
        if (b) {
            b += strlen("--bind ");
            while (*b == ' ')
                b++;
            size_t n = 0;
            for (; *b && *b != ' ' && *b != '\n' && n + 1 < sizeof buf; b++)
                if (*b != '\'' && *b != '"')
                    buf[n++] = *b;
            buf[n] = '\0';
            return n ? buf : NULL;
        }
    }
    return NULL;
}

/* True when the command sequence runs prog: an item equal to it, or a
 * `sh -c` script that execs it. */
static bool ycmd_runs(yaml_document_t *d, yaml_node_t *cmd, const char *prog)
{
    char exec_prog[64];
    snprintf(exec_prog, sizeof exec_prog, "exec %s", prog);
    return yseq_has(d, cmd, prog, NULL) || yseq_has(d, cmd, NULL, exec_prog);
}

/* ---- Dockerfile ------------------------------------------------------------------ */

#define MAX_INSTR 256
#define MAX_STAGES 8

typedef struct instr {
    char op[16];   /* upper case: FROM RUN COPY USER ... */
    char *args;    /* continuation lines joined */
    int stage;     /* index of the FROM it follows */
    int line;
} instr_t;

typedef struct dockerfile {
    instr_t in[MAX_INSTR];
    int n;
    char stage_name[MAX_STAGES][64];
    int nstages;
} dockerfile_t;

static void dockerfile_parse(dockerfile_t *df, const char *path)
{
    memset(df, 0, sizeof *df);
    char *text = slurp_or_fail(path, NULL);
    int lineno = 0;
    char *save = NULL;
    char *cur = NULL; /* instruction being continued */
    size_t curlen = 0;
    int curline = 0;
    for (char *l = strtok_r(text, "\n", &save); l; l = strtok_r(NULL, "\n", &save)) {
        lineno++;
        while (*l == ' ' || *l == '\t')
            l++;
        if (*l == '#' || *l == '\0')
            continue; /* comments and blank lines (also inside continuations) */
        size_t len = strlen(l);
        while (len > 0 && (l[len - 1] == ' ' || l[len - 1] == '\t' || l[len - 1] == '\r'))
            len--;
        bool cont = len > 0 && l[len - 1] == '\\';
        if (cont)
            len--;
        if (!cur)
            curline = lineno;
        cur = realloc(cur, curlen + len + 2);
        assert_non_null(cur);
        memcpy(cur + curlen, l, len);
        curlen += len;
        cur[curlen++] = ' ';
        cur[curlen] = '\0';
        if (cont)
            continue;
        assert_true(df->n < MAX_INSTR);
        instr_t *in = &df->in[df->n++];
        size_t k = 0;
        while (cur[k] && cur[k] != ' ' && k < sizeof in->op - 1) {
            char c = cur[k];
            in->op[k++] = c >= 'a' && c <= 'z' ? (char)(c - 32) : c;
        }
        in->op[k] = '\0';
        while (cur[k] == ' ')
            k++;
        in->args = strdup(cur + k);
        in->line = curline;
        if (strcmp(in->op, "FROM") == 0) {
            assert_true(df->nstages < MAX_STAGES);
            /* FROM [--platform=..] IMAGE [AS NAME] */
            char a[4][128] = {{0}};
            int na = sscanf(in->args, "%127s %127s %127s %127s", a[0], a[1], a[2], a[3]);
            int base = starts_with(a[0], "--") ? 1 : 0;
            if (na >= base + 3 && ieq(a[base + 1], "AS"))
                snprintf(df->stage_name[df->nstages], 64, "%.63s", a[base + 2]);
            df->nstages++;
        }
        in->stage = df->nstages - 1;
        free(cur);
        cur = NULL;
        curlen = 0;
    }
    assert_null(cur); /* no dangling continuation at the end */
    free(text);
}

static void dockerfile_free(dockerfile_t *df)
{
    for (int i = 0; i < df->n; i++)
        free(df->in[i].args);
}

enum { MAKE_NONE = 0, MAKE_DEPS = 1, MAKE_ALL = 2 };

/* Adds to found (the make commands seen so far) what the shell command
 * line cmd runs with make: MAKE_DEPS when a simple command is `make deps`,
 * MAKE_ALL for `make` with no target or `all` (options like -j"$(nproc)"
 * allowed). Sets *order to -1 when a `make` (all) comes before any
 * `make deps`. Returns the new set. */
static int make_commands(const char *cmd, int found, int *order)
{
    char *buf = strdup(cmd);
    assert_non_null(buf);
    /* simple commands: split at && || ; and | */
    for (char *p = buf; *p; p++)
        if (*p == '&' || *p == '|' || *p == ';')
            *p = '\n';
    char *save = NULL;
    for (char *c = strtok_r(buf, "\n", &save); c; c = strtok_r(NULL, "\n", &save)) {
        char *ws = NULL;
        char *w = strtok_r(c, " \t", &ws);
        while (w && strchr(w, '=') && w[0] != '-') /* VAR=value prefixes */
            w = strtok_r(NULL, " \t", &ws);
        if (!w || strcmp(w, "make") != 0)
            continue;
        int targets = 0, deps = 0, all = 0;
        for (w = strtok_r(NULL, " \t", &ws); w; w = strtok_r(NULL, " \t", &ws)) {
            if (w[0] == '-' || strchr(w, '='))
                continue; /* options, variable settings */
            targets++;
            if (strcmp(w, "deps") == 0)
                deps++;
            else if (strcmp(w, "all") == 0)
                all++;
        }
        if (targets == 1 && deps == 1) {
            found |= MAKE_DEPS;
        } else if (targets == all) {
            if (!(found & MAKE_DEPS))
                *order = -1;
            found |= MAKE_ALL;
        }
    }
    free(buf);
    return found;
}

static void test_dockerfile(void **state)
{
    (void)state;
    /* The README's install and build commands are these two. */
    char *readme = slurp_or_fail(README, NULL);
    assert_non_null(strstr(readme, "make deps"));
    assert_non_null(strstr(readme, "`make`"));
    free(readme);

    dockerfile_t df;
    dockerfile_parse(&df, DOCKERFILE);
    assert_true(df.nstages >= 2);
    int build = 0; /* the stage called "build", else the first */
    for (int s = 0; s < df.nstages; s++)
        if (strcmp(df.stage_name[s], "build") == 0)
            build = s;
    int final = df.nstages - 1;
    assert_int_not_equal(build, final);

    /* The build stage copies every source directory the Makefile compiles
     * (each "$(wildcard DIR/...)" outside tests/), so `make` there builds
     * what it builds in the repository. */
    char *mk = slurp_or_fail("Makefile", NULL);
    int ndirs = 0;
    for (const char *p = strstr(mk, "$(wildcard "); p; p = strstr(p + 1, "$(wildcard ")) {
        const char *d = p + strlen("$(wildcard ");
        size_t n = strcspn(d, "/)$ ");
        if (d[n] != '/' || n == 0 || n >= 64 || strncmp(d, "tests", n) == 0)
            continue;
        char dir[64];
        snprintf(dir, sizeof dir, "%.*s", (int)n, d);
        bool copied = false;
        for (int i = 0; i < df.n; i++) {
            instr_t *in = &df.in[i];
            if (in->stage != build || strcmp(in->op, "COPY") != 0 || strstr(in->args, "--from="))
                continue;
            char *args = strdup(in->args);
            assert_non_null(args);
            /* COPY [--opt...] SRC... DEST: the sources are all words but the last */
            char *words[32];
            int nw = 0;
            char *save = NULL;
            for (char *w = strtok_r(args, " ", &save); w && nw < 32; w = strtok_r(NULL, " ", &save))
                if (strncmp(w, "--", 2) != 0)
                    words[nw++] = w;
            for (int k = 0; k + 1 < nw; k++) {
                char *w = words[k];
                size_t l = strlen(w);
                while (l > 1 && w[l - 1] == '/')
                    w[--l] = '\0';
                if (strncmp(w, "./", 2) == 0 && l > 2)
                    w += 2;
                if (strcmp(w, dir) == 0 || strcmp(w, ".") == 0)
                    copied = true;
            }
            free(args);
        }
        if (!copied)
            fail_msg("%s: the build stage does not COPY %s/, which the Makefile compiles",
                     DOCKERFILE, dir);
        ndirs++;
    }
    free(mk);
    assert_true(ndirs >= 2);

    /* Either the README's way (make deps, make; the runtime stage copies
     * the binaries) or the package's (docs/deploy.md: apt-get build-dep
     * ./, dpkg-buildpackage; the runtime stage installs the .deb). */
    int made = MAKE_NONE, order = 0;
    const char *final_user = NULL;
    bool copies_bins = false, exposes = false, has_cmd = false, healthcheck = false;
    bool build_dep = false, builds_deb = false, copies_deb = false, installs_deb = false;
    bool copies_debian = false;
    for (int i = 0; i < df.n; i++) {
        instr_t *in = &df.in[i];
        if (in->stage == build && strcmp(in->op, "RUN") == 0) {
            made = make_commands(in->args, made, &order);
            if (strstr(in->args, "apt-get build-dep") && strstr(in->args, "./"))
                build_dep = true;
            if (strstr(in->args, "dpkg-buildpackage") && build_dep)
                builds_deb = true;
        }
        if (in->stage == build && strcmp(in->op, "COPY") == 0 && strncmp(in->args, "debian ", 7) == 0)
            copies_debian = true;
        if (in->stage != final)
            continue;
        if (strcmp(in->op, "USER") == 0)
            final_user = in->args;
        if (strcmp(in->op, "COPY") == 0 && strstr(in->args, "--from=") &&
            strstr(in->args, "rayfarm-master") && strstr(in->args, "rayfarm-worker"))
            copies_bins = true;
        if (strcmp(in->op, "COPY") == 0 && strstr(in->args, "--from=") && strstr(in->args, ".deb"))
            copies_deb = true;
        if (strcmp(in->op, "RUN") == 0 && strstr(in->args, "apt-get install") &&
            strstr(in->args, "rayfarm.deb") && copies_deb)
            installs_deb = true;
        if (strcmp(in->op, "EXPOSE") == 0 && strstr(in->args, "5555"))
            exposes = true;
        if (strcmp(in->op, "CMD") == 0 || strcmp(in->op, "ENTRYPOINT") == 0)
            has_cmd = true;
        if (strcmp(in->op, "HEALTHCHECK") == 0 && strncmp(in->args, "NONE", 4) != 0)
            healthcheck = true;
    }
    if (builds_deb) {
        if (!copies_debian)
            fail_msg("%s: the build stage runs dpkg-buildpackage without COPY debian", DOCKERFILE);
        if (!installs_deb)
            fail_msg("%s: the package is built but the runtime stage does not install it",
                     DOCKERFILE);
    } else {
        if (!(made & MAKE_DEPS))
            fail_msg("%s: the build stage does not RUN `make deps` (nor build the package)",
                     DOCKERFILE);
        if (!(made & MAKE_ALL))
            fail_msg("%s: the build stage does not RUN `make` (nor build the package)",
                     DOCKERFILE);
        assert_int_equal(order, 0); /* make deps before make */
        assert_true(copies_bins);
    }
    if (!healthcheck)
        fail_msg("%s: the runtime stage has no HEALTHCHECK", DOCKERFILE);
    if (!final_user)
        fail_msg("%s: the runtime stage has no USER", DOCKERFILE);
    char user[64];
    snprintf(user, sizeof user, "%s", final_user);
    user[strcspn(user, ": ")] = '\0';
    if (strcmp(user, "root") == 0 || strcmp(user, "0") == 0 || user[0] == '\0')
        fail_msg("%s: the runtime stage runs as root (USER %s)", DOCKERFILE, final_user);
    assert_true(exposes);
    assert_true(has_cmd);
    dockerfile_free(&df);
}

/* Selftest of the `make` command recogniser. */
static void test_make_commands(void **state)
{
    (void)state;
    int order = 0;
    assert_int_equal(make_commands("make deps ", MAKE_NONE, &order), MAKE_DEPS);
    assert_int_equal(make_commands("make -j\"$(nproc)\" ", MAKE_DEPS, &order),
                     MAKE_DEPS | MAKE_ALL);
    assert_int_equal(order, 0);
    assert_int_equal(make_commands("make -j\"$(nproc)\" ", MAKE_NONE, &order), MAKE_ALL);
    assert_int_equal(order, -1);
    order = 0;
    assert_int_equal(make_commands("apt-get update && make deps && CC=gcc make all ", MAKE_NONE,
                                   &order),
                     MAKE_DEPS | MAKE_ALL);
    assert_int_equal(order, 0);
    assert_int_equal(make_commands("make demo ", MAKE_NONE, &order), MAKE_NONE);
    assert_int_equal(make_commands("echo make ", MAKE_NONE, &order), MAKE_NONE);
    assert_int_equal(make_commands("make deps demo ", MAKE_NONE, &order), MAKE_NONE);
}

/* ---- compose ----------------------------------------------------------------------- */

/* True when a compose service mounts volume name at target. */
static bool compose_mounts(yaml_document_t *d, yaml_node_t *svc, const char *name,
                           const char *target)
{
    yaml_node_t *vols = yget(d, svc, "volumes");
    for (int i = 0; i < ylen(vols); i++) {
        yaml_node_t *v = yitem(d, vols, i);
        const char *s = ystr(v);
        if (s) {
            char want[256];
            snprintf(want, sizeof want, "%s:%s", name, target);
            size_t l = strlen(want);
            if (strncmp(s, want, l) == 0 && (s[l] == '\0' || s[l] == ':'))
                return true;
        } else {
            const char *src = ystr(yget(d, v, "source"));
            const char *tgt = ystr(yget(d, v, "target"));
            if (src && tgt && strcmp(src, name) == 0 && strcmp(tgt, target) == 0)
                return true;
        }
    }
    return false;
}

static void assert_healthcheck(yaml_document_t *d, yaml_node_t *svc, const char *name)
{
    yaml_node_t *hc = yget(d, svc, "healthcheck");
    if (!hc)
        fail_msg("%s: service %s has no healthcheck", COMPOSE, name);
    yaml_node_t *t = yget(d, hc, "test");
    if (!t || (ylen(t) < 2 && !(ystr(t) && *ystr(t))))
        fail_msg("%s: service %s: healthcheck without a test", COMPOSE, name);
    const char *dis = ystr(yget(d, hc, "disable"));
    assert_false(dis && strcmp(dis, "true") == 0);
}

static void test_compose(void **state)
{
    (void)state;
    ydocs_t ds;
    ydocs_load(&ds, COMPOSE);
    assert_int_equal(ds.n, 1);
    yaml_document_t *d = &ds.doc[0];
    yaml_node_t *root = yroot(d);
    yaml_node_t *services = yget(d, root, "services");
    yaml_node_t *master = yget(d, services, "master");
    yaml_node_t *worker = yget(d, services, "worker");
    if (!master || !worker)
        fail_msg("%s: services master and worker are required", COMPOSE);

    /* Both run the image built from docker/Dockerfile. */
    for (int k = 0; k < 2; k++) {
        yaml_node_t *svc = k ? worker : master;
        assert_true(yget(d, svc, "image") || yget(d, svc, "build"));
        const char *df = ystr(ypath(d, svc, "build.dockerfile"));
        if (df)
            assert_non_null(strstr(df, "Dockerfile"));
    }

    /* The worker scales: no fixed name, no fixed host port. */
    if (yget(d, worker, "container_name"))
        fail_msg("%s: worker has a container_name: it cannot be scaled", COMPOSE);
    yaml_node_t *ports = yget(d, worker, "ports");
    for (int i = 0; i < ylen(ports); i++) {
        yaml_node_t *p = yitem(d, ports, i);
        const char *s = ystr(p);
        if ((s && strchr(s, ':')) || yget(d, p, "published"))
            fail_msg("%s: worker publishes a fixed host port: it cannot be scaled", COMPOSE);
    }

    assert_healthcheck(d, master, "master");
    assert_healthcheck(d, worker, "worker");

    /* Keys: a named volume at /keys, RAYFARM_KEYS=/keys, in both. */
    if (!yget(d, yget(d, root, "volumes"), "keys"))
        fail_msg("%s: no top-level volume 'keys'", COMPOSE);
    for (int k = 0; k < 2; k++) {
        yaml_node_t *svc = k ? worker : master;
        if (!compose_mounts(d, svc, "keys", "/keys"))
            fail_msg("%s: %s does not mount the keys volume at /keys", COMPOSE,
                     k ? "worker" : "master");
        const char *keys = yenv(d, yget(d, svc, "environment"), "RAYFARM_KEYS");
        assert_non_null(keys);
        assert_string_equal(keys, "/keys");
    }

    if (!ycmd_runs(d, yget(d, master, "command"), "rayfarm-master"))
        fail_msg("%s: service master does not run rayfarm-master", COMPOSE);
    if (!ycmd_runs(d, yget(d, worker, "command"), "rayfarm-worker"))
        fail_msg("%s: service worker does not run rayfarm-worker", COMPOSE);

    /* The worker reaches the master by service name, on the bound port. */
    const char *bind = ycmd_bind(d, yget(d, master, "command"));
    if (!bind)
        bind = yenv(d, yget(d, master, "environment"), "RAYFARM_BIND");
    assert_non_null(bind);
    const char *ep = yenv(d, yget(d, worker, "environment"), "RAYFARM_MASTER");
    if (!ep)
        fail_msg("%s: worker has no RAYFARM_MASTER", COMPOSE);
    char host[128];
    int port = endpoint_port(ep, host, sizeof host);
    assert_true(port > 0);
    assert_string_equal(host, "master");
    assert_int_equal(endpoint_port(bind, NULL, 0), port);
    /* and the master publishes that port for clients */
    yaml_node_t *mports = yget(d, master, "ports");
    bool published = false;
    char want[32];
    snprintf(want, sizeof want, ":%d", port);
    for (int i = 0; i < ylen(mports); i++) {
        const char *s = ystr(yitem(d, mports, i));
        size_t l = s ? strlen(s) : 0, wl = strlen(want);
        if (s && l >= wl && strcmp(s + l - wl, want) == 0)
            published = true;
    }
    assert_true(published);
    ydocs_free(&ds);
}

/* ---- Kubernetes ------------------------------------------------------------------------ */

#define MAX_OBJS 32

typedef struct k8s_obj {
    ydocs_t *ds;
    yaml_document_t *d;
    yaml_node_t *root;
    const char *kind, *name;
    const char *file;
} k8s_obj_t;

/* True when every key: value of sub is in labels. */
static bool labels_match(yaml_document_t *d, yaml_node_t *sub, yaml_document_t *d2,
                         yaml_node_t *labels)
{
    if (!sub || sub->type != YAML_MAPPING_NODE || ylen(sub) == 0)
        return false;
    for (yaml_node_pair_t *p = sub->data.mapping.pairs.start; p < sub->data.mapping.pairs.top;
         p++) {
        const char *k = ystr(ynode(d, p->key)), *v = ystr(ynode(d, p->value));
        const char *have = ystr(yget(d2, labels, k));
        if (!k || !v || !have || strcmp(v, have) != 0)
            return false;
    }
    return true;
}

static void test_k8s(void **state)
{
    (void)state;
    static ydocs_t files[MAX_OBJS];
    int nfiles = 0;
    k8s_obj_t obj[MAX_OBJS];
    int nobj = 0;
    DIR *dir = opendir(K8S_DIR);
    assert_non_null(dir);
    struct dirent *e;
    static char names[MAX_OBJS][320];
    int nnames = 0;
    while ((e = readdir(dir))) {
        size_t l = strlen(e->d_name);
        if ((l > 5 && strcmp(e->d_name + l - 5, ".yaml") == 0) ||
            (l > 4 && strcmp(e->d_name + l - 4, ".yml") == 0)) {
            assert_true(nnames < MAX_OBJS);
            snprintf(names[nnames++], sizeof names[0], "%s/%s", K8S_DIR, e->d_name);
        }
    }
    closedir(dir);
    assert_true(nnames >= 1);
    for (int f = 0; f < nnames; f++) {
        ydocs_t *ds = &files[nfiles++];
        ydocs_load(ds, names[f]);
        for (int i = 0; i < ds->n; i++) {
            assert_true(nobj < MAX_OBJS);
            k8s_obj_t *o = &obj[nobj++];
            o->ds = ds;
            o->d = &ds->doc[i];
            o->root = yroot(o->d);
            o->file = names[f];
            o->kind = ystr(yget(o->d, o->root, "kind"));
            o->name = ystr(ypath(o->d, o->root, "metadata.name"));
            if (!ystr(yget(o->d, o->root, "apiVersion")) || !o->kind || !o->name)
                fail_msg("%s: document %d lacks apiVersion, kind or metadata.name", names[f],
                         i + 1);
        }
    }

    int ndep = 0, nsvc = 0, nsecret = 0;
    const char *secret_names[MAX_OBJS];
    for (int i = 0; i < nobj; i++) {
        if (strcmp(obj[i].kind, "Deployment") == 0)
            ndep++;
        else if (strcmp(obj[i].kind, "Service") == 0)
            nsvc++;
        else if (strcmp(obj[i].kind, "Secret") == 0)
            secret_names[nsecret++] = obj[i].name;
    }
    if (!ndep || !nsvc || !nsecret)
        fail_msg("%s: expected kinds Deployment, Service and Secret (have %d, %d, %d)", K8S_DIR,
                 ndep, nsvc, nsecret);

    /* Deployments: selector matches the pod labels, an image, keys at /keys. */
    int master_dep = -1, worker_dep = -1;
    for (int i = 0; i < nobj; i++) {
        k8s_obj_t *o = &obj[i];
        if (strcmp(o->kind, "Deployment") != 0)
            continue;
        yaml_document_t *d = o->d;
        yaml_node_t *spec = yget(d, o->root, "spec");
        if (!labels_match(d, ypath(d, spec, "selector.matchLabels"), d,
                          ypath(d, spec, "template.metadata.labels")))
            fail_msg("%s: %s: selector.matchLabels do not match the pod labels", o->file,
                     o->name);
        yaml_node_t *pod = ypath(d, spec, "template.spec");
        yaml_node_t *c = yitem(d, yget(d, pod, "containers"), 0);
        assert_non_null(c);
        assert_non_null(ystr(yget(d, c, "image")));
        /* the Secret as a volume, mounted at /keys */
        const char *keyvol = NULL;
        yaml_node_t *vols = yget(d, pod, "volumes");
        for (int v = 0; v < ylen(vols); v++) {
            yaml_node_t *vol = yitem(d, vols, v);
            const char *sn = ystr(ypath(d, vol, "secret.secretName"));
            for (int s = 0; sn && s < nsecret; s++)
                if (strcmp(sn, secret_names[s]) == 0)
                    keyvol = ystr(yget(d, vol, "name"));
        }
        if (!keyvol)
            fail_msg("%s: %s does not mount a Secret of %s", o->file, o->name, K8S_DIR);
        bool at_keys = false;
        yaml_node_t *mounts = yget(d, c, "volumeMounts");
        for (int m = 0; m < ylen(mounts); m++) {
            yaml_node_t *mt = yitem(d, mounts, m);
            const char *n = ystr(yget(d, mt, "name")), *p = ystr(yget(d, mt, "mountPath"));
            if (n && p && strcmp(n, keyvol) == 0 && strcmp(p, "/keys") == 0)
                at_keys = true;
        }
        if (!at_keys)
            fail_msg("%s: %s: the keys Secret is not mounted at /keys", o->file, o->name);
        const char *keys = yenv(d, yget(d, c, "env"), "RAYFARM_KEYS");
        assert_non_null(keys);
        assert_string_equal(keys, "/keys");
        /* the program: in command, or in args under the image's entrypoint */
        yaml_node_t *cmd = yget(d, c, "command");
        if (!ycmd_runs(d, cmd, "rayfarm-master") && !ycmd_runs(d, cmd, "rayfarm-worker"))
            cmd = yget(d, c, "args");
        if (ycmd_runs(d, cmd, "rayfarm-master"))
            master_dep = i;
        if (ycmd_runs(d, cmd, "rayfarm-worker") || yenv(d, yget(d, c, "env"), "RAYFARM_MASTER"))
            worker_dep = i;
    }
    if (master_dep < 0 || worker_dep < 0 || master_dep == worker_dep)
        fail_msg("%s: expected a master and a worker Deployment", K8S_DIR);

    /* The master runs one replica at a time. */
    k8s_obj_t *m = &obj[master_dep];
    const char *rep = ystr(ypath(m->d, m->root, "spec.replicas"));
    assert_true(!rep || strcmp(rep, "1") == 0);

    /* A Service selects the master's pods; the workers connect to its name
     * and port; its target is the port the master binds. */
    yaml_node_t *mc = yitem(m->d, ypath(m->d, m->root, "spec.template.spec.containers"), 0);
    const char *bind = ycmd_bind(m->d, yget(m->d, mc, "command"));
    if (!bind)
        bind = ycmd_bind(m->d, yget(m->d, mc, "args"));
    assert_non_null(bind);
    int bind_port = endpoint_port(bind, NULL, 0);
    assert_true(bind_port > 0);
    k8s_obj_t *w = &obj[worker_dep];
    yaml_node_t *wc = yitem(w->d, ypath(w->d, w->root, "spec.template.spec.containers"), 0);
    const char *ep = yenv(w->d, yget(w->d, wc, "env"), "RAYFARM_MASTER");
    if (!ep)
        fail_msg("%s: the worker Deployment has no RAYFARM_MASTER", w->file);
    char host[128];
    int port = endpoint_port(ep, host, sizeof host);
    assert_true(port > 0);
    bool found = false;
    for (int i = 0; i < nobj; i++) {
        k8s_obj_t *s = &obj[i];
        if (strcmp(s->kind, "Service") != 0 || strcmp(s->name, host) != 0)
            continue;
        if (!labels_match(s->d, ypath(s->d, s->root, "spec.selector"), m->d,
                          ypath(m->d, m->root, "spec.template.metadata.labels")))
            fail_msg("%s: Service %s does not select the master's pods", s->file, s->name);
        yaml_node_t *sp = ypath(s->d, s->root, "spec.ports");
        for (int p = 0; p < ylen(sp); p++) {
            yaml_node_t *pp = yitem(s->d, sp, p);
            const char *pn = ystr(yget(s->d, pp, "port"));
            if (!pn || atoi(pn) != port)
                continue;
            /* targetPort: a number, or the name of a containerPort */
            const char *tp = ystr(yget(s->d, pp, "targetPort"));
            int target = tp ? atoi(tp) : port;
            if (tp && target == 0) {
                yaml_node_t *cps = yget(m->d, mc, "ports");
                for (int q = 0; q < ylen(cps); q++) {
                    yaml_node_t *cp = yitem(m->d, cps, q);
                    const char *nm = ystr(yget(m->d, cp, "name"));
                    if (nm && strcmp(nm, tp) == 0)
                        target = atoi(ystr(yget(m->d, cp, "containerPort")));
                }
            }
            assert_int_equal(target, bind_port);
            found = true;
        }
    }
    if (!found)
        fail_msg("%s: no Service named %s with port %d for the workers' %s", K8S_DIR, host, port,
                 ep);
    for (int f = 0; f < nfiles; f++)
        ydocs_free(&files[f]);
}

/* ---- scripts ------------------------------------------------------------------------------ */

/* Value of key in section [sect] of a systemd unit, NULL when absent. */
static const char *unit_get(const char *text, const char *sect, const char *key, char *out,
                            size_t outlen)
{
    char hdr[64];
    snprintf(hdr, sizeof hdr, "[%s]", sect);
    bool in = false;
    const char *found = NULL;
    for (const char *l = text; *l;) {
        const char *nl = strchr(l, '\n');
        size_t len = nl ? (size_t)(nl - l) : strlen(l);
        if (len > 0 && l[0] == '[')
            in = len == strlen(hdr) && strncmp(l, hdr, len) == 0;
        else if (in && len > strlen(key) && strncmp(l, key, strlen(key)) == 0 &&
                 l[strlen(key)] == '=') {
            snprintf(out, outlen, "%.*s", (int)(len - strlen(key) - 1), l + strlen(key) + 1);
            found = out;
        }
        l += len + (nl ? 1 : 0);
    }
    return found;
}

static void check_unit(const char *path, const char *prog)
{
    char *t = slurp_or_fail(path, NULL);
    char v[512];
    assert_non_null(unit_get(t, "Unit", "Description", v, sizeof v));
    if (!unit_get(t, "Service", "ExecStart", v, sizeof v) || !strstr(v, prog))
        fail_msg("%s: ExecStart does not run %s", path, prog);
    assert_true(v[0] == '/'); /* systemd wants an absolute path */
    if (!unit_get(t, "Service", "EnvironmentFile", v, sizeof v))
        fail_msg("%s: no EnvironmentFile", path);
    char u[64];
    bool dyn = unit_get(t, "Service", "DynamicUser", u, sizeof u) && strcmp(u, "yes") == 0;
    bool user = unit_get(t, "Service", "User", u, sizeof u) && strcmp(u, "root") != 0;
    if (!dyn && !user)
        fail_msg("%s: runs as root (no User= or DynamicUser=yes)", path);
    assert_non_null(unit_get(t, "Service", "Restart", v, sizeof v));
    if (!unit_get(t, "Install", "WantedBy", v, sizeof v))
        fail_msg("%s: no [Install] WantedBy", path);
    free(t);
}

static void test_scripts(void **state)
{
    (void)state;
    check_unit(UNIT_MASTER, "rayfarm-master");
    check_unit(UNIT_WORKER, "rayfarm-worker");

    /* The EnvironmentFile example: KEY=VALUE lines, the variables the farm reads. */
    char *env = slurp_or_fail(ENV_EXAMPLE, NULL);
    const char *want[] = {"RAYFARM_MASTER=", "RAYFARM_THREADS=", "RAYFARM_BIND="};
    for (size_t i = 0; i < sizeof want / sizeof *want; i++) {
        bool ok = false;
        for (const char *l = env; l && *l; l = strchr(l, '\n') ? strchr(l, '\n') + 1 : NULL)
            if (starts_with(l, want[i]))
                ok = true;
        if (!ok)
            fail_msg("%s: no line %s...", ENV_EXAMPLE, want[i]);
    }
    for (const char *l = env; l && *l; l = strchr(l, '\n') ? strchr(l, '\n') + 1 : NULL) {
        if (*l == '#' || *l == '\n')
            continue;
        const char *eq = strchr(l, '='), *nl = strchr(l, '\n');
        if (!eq || (nl && eq > nl))
            fail_msg("%s: not KEY=VALUE: %.40s", ENV_EXAMPLE, l);
    }
    free(env);

    /* Slurm: one task (worker) per node, started with srun. */
    char *sb = slurp_or_fail(SLURM_SCRIPT, NULL);
    assert_non_null(strstr(sb, "#SBATCH --ntasks-per-node=1"));
    assert_non_null(strstr(sb, "srun"));
    assert_non_null(strstr(sb, "rayfarm-worker"));
    free(sb);

    /* Shell syntax of every script. */
    assert_int_equal(sh("bash -n " SLURM_SCRIPT), 0);
    assert_int_equal(sh("sh -n " SSH_SCRIPT), 0);
    assert_int_equal(sh("sh -n tests/multihost_netns.sh"), 0);
    assert_int_equal(sh("sh " SSH_SCRIPT " --help >/dev/null"), 0);
    /* usage errors are status 2 */
    assert_int_equal(sh("sh " SSH_SCRIPT " --stop 2>/dev/null"), 2);
    assert_int_equal(sh("env -u RAYFARM_MASTER sh " SSH_SCRIPT " n1 2>/dev/null"), 2);
    assert_int_equal(sh("sh " SSH_SCRIPT " --master tcp://h:1 --threads x n1 2>/dev/null"), 2);
}

/* ---- start-workers-ssh.sh for real, on two stand-in hosts ------------------------------- */

static char tmpdir[512];
static pid_t master_pid;

static int ssh_teardown(void **state)
{
    (void)state;
    if (tmpdir[0]) {
        char cmd[2048];
        /* stop whatever the script left running, by its pid files */
        snprintf(cmd, sizeof cmd,
                 "for f in '%s'/homes/*/.rayfarm/*.pid; do [ -f \"$f\" ] && kill -KILL "
                 "\"$(cat \"$f\")\" 2>/dev/null; done; rm -rf '%s'",
                 tmpdir, tmpdir);
        sh(cmd);
        tmpdir[0] = '\0';
    }
    if (master_pid > 0) {
        kill(master_pid, SIGKILL);
        waitpid(master_pid, NULL, 0);
        master_pid = 0;
    }
    return 0;
}

static void test_ssh_script(void **state)
{
    (void)state;
    const char *b = getenv("RAYFARM_BIN");
    char bin[1024], cwd[512];
    b = b && *b ? b : "bin";
    if (b[0] == '/')
        snprintf(bin, sizeof bin, "%s", b);
    else if (getcwd(cwd, sizeof cwd))
        snprintf(bin, sizeof bin, "%s/%s", cwd, b);
    else
        fail_msg("getcwd: %s", strerror(errno));
    char path[1200];
    snprintf(path, sizeof path, "%s/rayfarm-worker", bin);
    if (access(path, X_OK) != 0)
        skip_test("%s not built", path);
    const char *tmp = getenv("TMPDIR");
    snprintf(tmpdir, sizeof tmpdir, "%s/rf-deploy-XXXXXX", tmp && *tmp ? tmp : "/tmp");
    assert_non_null(mkdtemp(tmpdir));

    /* The ssh stand-in: CMD HOST REMOTE-COMMAND runs the command here with
     * HOME = a directory of that host's own. */
    char fake[700];
    snprintf(fake, sizeof fake, "%s/ssh.sh", tmpdir);
    FILE *f = fopen(fake, "w");
    assert_non_null(f);
    fprintf(f, "#!/bin/sh\nh=$1\nshift\nmkdir -p '%s/homes/'\"$h\" || exit 255\n"
               "HOME='%s/homes/'\"$h\" exec sh -c \"$1\"\n",
            tmpdir, tmpdir);
    fclose(f);

    /* A master on loopback, on a port the kernel picks. */
    char epfile[700], ep[256] = "", mbin[1200];
    snprintf(epfile, sizeof epfile, "%s/endpoint", tmpdir);
    snprintf(mbin, sizeof mbin, "%s/rayfarm-master", bin);
    const char *margv[] = {mbin, "--bind", "tcp://127.0.0.1:*", "--endpoint-file", epfile, "-q",
                           NULL};
    master_pid = proc_spawn(margv, "/dev/null", "/dev/null", SIGKILL);
    wait_endpoint(epfile, master_pid, DEADLINE_S, ep, sizeof ep);
    assert_true(endpoint_port(ep, NULL, 0) > 0);

    char cmd[4096];
    const char *common = "sh " SSH_SCRIPT " --ssh";
    /* start on two hosts (the loopback warning goes to /dev/null) */
    /* an empty key directory: ignored by workers until it holds master.pub */
    char keys[700];
    snprintf(keys, sizeof keys, "%s/keys", tmpdir);
    assert_int_equal(mkdir(keys, 0700), 0);
    snprintf(cmd, sizeof cmd,
             "%s 'sh %s' --bin '%s' --threads 1 --keys '%s' --key-name 'workers/%%h' "
             "--master '%s' hostA hostB 2>/dev/null",
             common, fake, bin, keys, ep);
    assert_int_equal(sh(cmd), 0);
    assert_int_equal(wait_workers(NULL, ep, 2, DEADLINE_S), 2);
    /* the worker on hostA got its settings through the environment */
    char check[2048];
    snprintf(check, sizeof check,
             "p=$(cat '%s/homes/hostA/.rayfarm/worker-hostA.pid') && tr '\\0' '\\n' "
             "</proc/$p/environ | grep -qx 'RAYFARM_KEY_NAME=workers/hostA' && tr '\\0' '\\n' "
             "</proc/$p/environ | grep -qx 'RAYFARM_THREADS=1' && tr '\\0' '\\n' "
             "</proc/$p/environ | grep -qx 'RAYFARM_KEYS=%s'",
             tmpdir, keys);
    assert_int_equal(sh(check), 0);
    /* starting again leaves the running workers alone */
    assert_int_equal(sh(cmd), 0);
    sleep_ms(300);
    assert_int_equal(count_workers(NULL, ep, 5), 2);
    /* status: both run; an unknown host does not (status 1) */
    snprintf(cmd, sizeof cmd, "%s 'sh %s' --status hostA hostB", common, fake);
    assert_int_equal(sh(cmd), 0);
    snprintf(cmd, sizeof cmd, "%s 'sh %s' --status hostA hostC", common, fake);
    assert_int_equal(sh(cmd), 1);
    /* a hosts file with comments, and stop */
    char hosts[700];
    snprintf(hosts, sizeof hosts, "%s/hosts.txt", tmpdir);
    f = fopen(hosts, "w");
    assert_non_null(f);
    fprintf(f, "# render nodes\nhostA\nhostB   # the other one\n");
    fclose(f);
    snprintf(cmd, sizeof cmd, "%s 'sh %s' --stop --hosts '%s'", common, fake, hosts);
    assert_int_equal(sh(cmd), 0);
    assert_int_equal(wait_workers(NULL, ep, 0, DEADLINE_S), 0);
    /* a missing worker binary is reported as a failure of that host */
    snprintf(cmd, sizeof cmd, "%s 'sh %s' --bin '%s/none' --master '%s' hostA >/dev/null 2>&1", common,
             fake, tmpdir, ep);
    assert_int_equal(sh(cmd), 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_make_commands),
        cmocka_unit_test(test_dockerfile),
        cmocka_unit_test(test_compose),
        cmocka_unit_test(test_k8s),
        cmocka_unit_test(test_scripts),
        cmocka_unit_test_teardown(test_ssh_script, ssh_teardown),
    };
    return tests_status(cmocka_run_group_tests(tests, NULL, NULL), TESTS_COUNT(tests));
}
