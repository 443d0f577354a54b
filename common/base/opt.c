/* opt.c - command-line option helpers. See opt.h. */
#include "base/opt.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "base/err.h"

void opt_init(opt_t *o, int argc, char **argv)
{
    memset(o, 0, sizeof *o);
    o->argc = argc;
    o->argv = argv;
    o->i = 0;
}

bool opt_next(opt_t *o)
{
    if (o->i + 1 >= o->argc) {
        o->i = o->argc;
        o->arg = NULL;
        return false;
    }
    o->arg = o->argv[++o->i];
    o->val = NULL;
    return true;
}

/* Finds arg among names ("-q|--quiet"). Returns the length of the name
 * matched and its start in *name, or 0. With allow_eq, a name starting with
 * "--" also matches "NAME=..." (*eq then points after the '='). */
static size_t match(const char *arg, const char *names, bool allow_eq, const char **name,
                    const char **eq)
{
    *eq = NULL;
    for (const char *p = names; *p;) {
        const char *bar = strchr(p, '|');
        size_t n = bar ? (size_t)(bar - p) : strlen(p);
        if (n > 0 && strncmp(arg, p, n) == 0) {
            if (arg[n] == '\0') {
                *name = p;
                return n;
            }
            if (allow_eq && arg[n] == '=' && n > 2 && p[0] == '-' && p[1] == '-') {
                *name = p;
                *eq = arg + n + 1;
                return n;
            }
        }
        p += n + (bar ? 1 : 0);
    }
    return 0;
}

/* Matches the argument at hand against names and records the name
 * matched in o->name; *eq as for match(). */
static bool match_arg(opt_t *o, const char *names, bool allow_eq, const char **eq)
{
    const char *name;
    size_t n = o->arg ? match(o->arg, names, allow_eq, &name, eq) : 0;
    if (n == 0)
        return false;
    if (n >= sizeof o->name)
        n = sizeof o->name - 1;
    memcpy(o->name, name, n);
    o->name[n] = 0;
    return true;
}

bool opt_flag(opt_t *o, const char *names)
{
    const char *eq;
    return match_arg(o, names, false, &eq);
}

bool opt_value(opt_t *o, const char *names)
{
    const char *eq;
    if (!match_arg(o, names, true, &eq))
        return false;
    if (eq) {
        o->val = eq;
    } else if (o->i + 1 < o->argc) {
        o->val = o->argv[++o->i];
    } else {
        o->val = NULL;
        o->failed = true;
        err_set(o->err, sizeof o->err, "%s needs a value", o->name);
    }
    return true;
}

/* ---- numbers --------------------------------------------------------------- */

int opt_parse_ll(const char *name, const char *v, long long lo, long long hi, long long *out,
                 char *err, size_t errlen)
{
    char *end = NULL;
    errno = 0;
    long long n = v ? strtoll(v, &end, 10) : 0;
    if (!v || !*v || *end || errno == ERANGE || n < lo || n > hi) {
        err_set(err, errlen, "%s: expected an integer in %lld..%lld, got '%s'", name, lo, hi,
                v ? v : "");
        return -1;
    }
    *out = n;
    return 0;
}

int opt_parse_int(const char *name, const char *v, int lo, int hi, int *out, char *err,
                  size_t errlen)
{
    long long n;
    if (opt_parse_ll(name, v, lo, hi, &n, err, errlen) < 0)
        return -1;
    *out = (int)n;
    return 0;
}

int opt_parse_double(const char *name, const char *v, double lo, double hi, double *out, char *err,
                     size_t errlen)
{
    char *end = NULL;
    double d = v ? strtod(v, &end) : 0;
    if (!v || !*v || *end || !(d >= lo && d <= hi)) {
        err_set(err, errlen, "%s: expected a number in [%g, %g], got '%s'", name, lo, hi,
                v ? v : "");
        return -1;
    }
    *out = d;
    return 0;
}

/* Records the outcome of parsing the value just matched. */
static int parsed(opt_t *o, int rc)
{
    if (rc < 0)
        o->failed = true;
    return rc;
}

/* A walk that failed already (the value is missing) keeps its message. */
int opt_int(opt_t *o, int lo, int hi, int *out)
{
    if (o->failed)
        return -1;
    return parsed(o, opt_parse_int(o->name, o->val, lo, hi, out, o->err, sizeof o->err));
}

int opt_ll(opt_t *o, long long lo, long long hi, long long *out)
{
    if (o->failed)
        return -1;
    return parsed(o, opt_parse_ll(o->name, o->val, lo, hi, out, o->err, sizeof o->err));
}

int opt_double(opt_t *o, double lo, double hi, double *out)
{
    if (o->failed)
        return -1;
    return parsed(o, opt_parse_double(o->name, o->val, lo, hi, out, o->err, sizeof o->err));
}
