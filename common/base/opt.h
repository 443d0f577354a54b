/*
 * opt.h - command-line options: match them, take their values, parse
 * numbers in a range, with one wording for every error.
 *
 * A walk over argv with an opt_t, one argument at a time:
 *
 *     opt_t o;
 *     opt_init(&o, argc, argv);
 *     while (opt_next(&o)) {
 *         if (opt_flag(&o, "-q|--quiet"))
 *             quiet = true;
 *         else if (opt_value(&o, "--master"))
 *             endpoint = o.val;
 *         else if (opt_value(&o, "--heartbeat"))
 *             opt_ll(&o, 10, 3600000, &hb);
 *         else
 *             unexpected argument o.arg;
 *         if (o.failed)
 *             print o.err, exit 2;
 *     }
 *
 * names lists the spellings of one option separated by '|'. A flag matches
 * only as written ("--quiet"; "--quiet=1" is no match). An option with a
 * value is written "--name VALUE" or "--name=VALUE" (the second form only
 * for names starting with "--"); "--heartbeatx" or "--heartbeat-ms" is no
 * match for "--heartbeat".
 *
 * Errors name the option as spelt in names and, for numbers, the range and
 * what was given:
 *
 *     --master needs a value
 *     --heartbeat: expected an integer in 10..3600000, got '5'
 *     --aa-threshold: expected a number in [0, 1e+09], got 'x'
 *
 * (without the program's name: the caller prefixes it, see log.h).
 * Integers are decimal (leading blanks and a sign are accepted, nothing may
 * follow); doubles are anything strtod() takes whole, NaN never in range.
 */
#ifndef RF_OPT_H
#define RF_OPT_H

#include <stdbool.h>
#include <stddef.h>

typedef struct opt {
    int argc;
    char **argv;
    int i;            /* index of the argument at hand (opt_next, opt_value move it) */
    const char *arg;  /* argv[i] */
    const char *val;  /* value of the option opt_value() matched last */
    char name[64];    /* that option, as spelt in names ("--heartbeat") */
    bool failed;      /* a value was missing or did not parse; err says which */
    char err[256];
} opt_t;

/* Starts a walk over argv[1 .. argc). */
void opt_init(opt_t *o, int argc, char **argv);

/* Moves to the next argument (o->arg); false after the last one. */
bool opt_next(opt_t *o);

/* True when the argument at hand is one of names, as written. */
bool opt_flag(opt_t *o, const char *names);

/* True when the argument at hand is the option names with a value: sets
 * o->val to the text after '=' or to the next argument (which it
 * consumes). A missing value is also true, with o->failed and "NAME needs
 * a value" in o->err. */
bool opt_value(opt_t *o, const char *names);

/* Parse o->val, the value just matched, into *out when it lies in lo..hi.
 * 0, or -1 with o->failed and the message in o->err (*out unchanged). */
int opt_int(opt_t *o, int lo, int hi, int *out);
int opt_ll(opt_t *o, long long lo, long long hi, long long *out);
int opt_double(opt_t *o, double lo, double hi, double *out);

/* The same for any text v (an environment variable, a value split further
 * by the caller), naming it name in the message. 0 / -1 with err. */
int opt_parse_int(const char *name, const char *v, int lo, int hi, int *out, char *err,
                  size_t errlen);
int opt_parse_ll(const char *name, const char *v, long long lo, long long hi, long long *out,
                 char *err, size_t errlen);
int opt_parse_double(const char *name, const char *v, double lo, double hi, double *out, char *err,
                     size_t errlen);

#endif
