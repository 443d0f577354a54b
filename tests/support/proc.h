/*
 * proc.h - child processes in tests: start a program with its output in
 * files, wait for it with a deadline.
 *
 * Tests never assume speed: proc_reap() takes a deadline and kills what
 * outlives it. A child started with a death signal gets it when the test
 * process dies (PR_SET_PDEATHSIG), so a crashed test leaves nothing behind.
 */
#ifndef RF_TEST_PROC_H
#define RF_TEST_PROC_H

#include <sys/types.h>

/* The directory of the programs under test: $RAYFARM_BIN, or "bin" when
 * it is unset or empty. */
const char *test_bin_dir(void);

/* The path of the program prog under test: test_bin_dir()/prog. In one of
 * 8 static buffers used in turn, so that the paths of several programs can
 * stand in one argv. */
const char *test_bin(const char *prog);

/* Sleeps ms milliseconds (less when a signal arrives). */
void sleep_ms(long ms);

/* Starts argv[0] (a path, or a name looked up in $PATH) with argv, stdin
 * from /dev/null, stdout to the file out and stderr to the file err
 * (created or truncated; the same path for both: one file, in order;
 * NULL: inherited from the test). death_sig (e.g. SIGKILL, 0: none) is
 * sent to the child when the test process dies. stdout and stderr are
 * flushed first. The child's pid; fails the test when fork fails. A child
 * that cannot open its files or exec exits with status 127. */
pid_t proc_spawn(const char *const *argv, const char *out, const char *err, int death_sig);

/* Waits for pid up to timeout_s seconds (< 0: as long as it takes). Its
 * exit status, 128 + N when signal N ended it, or -1 when it was still
 * running at the deadline (then it is SIGKILLed and reaped) or is not a
 * child of ours. */
int proc_reap(pid_t pid, double timeout_s);

#endif
