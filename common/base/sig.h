/*
 * sig.h - the signals every rayfarm program handles the same way.
 *
 * SIGINT (Ctrl-C) and SIGTERM (kill, systemd, docker stop) ask a program
 * to stop cleanly: the handler only sets a flag, which the program's loops
 * test (sig_stopped()) between steps. The handlers are installed without
 * SA_RESTART, so a blocking call the signal interrupts (poll, read,
 * nanosleep, zmq_poll) returns at once with EINTR and the loop sees the
 * flag without waiting for its timeout. SIGPIPE is ignored: writing to a
 * closed socket or pipe fails with EPIPE instead of killing the process.
 *
 * The flag belongs to the process (a signal has no other addressee); it is
 * set once and stays set until sig_default().
 *
 * Threads: a signal goes to any thread that does not block it. A program
 * with worker threads blocks SIGINT and SIGTERM around their creation
 * (sig_block_stop() / sig_restore_mask(); new threads inherit the mask), so
 * the signal always interrupts the main thread's poll.
 */
#ifndef RF_SIG_H
#define RF_SIG_H

#include <signal.h>
#include <stdbool.h>

/* SIGINT and SIGTERM set the stop flag (sigaction, no SA_RESTART, nothing
 * else blocked while the handler runs); SIGPIPE is ignored. 0 / -1 (errno
 * from sigaction). */
int sig_catch_stop(void);

/* True once SIGINT or SIGTERM arrived after sig_catch_stop(). */
bool sig_stopped(void);

/* Back to the default actions of SIGINT, SIGTERM and SIGPIPE and the stop
 * flag cleared: for a child process about to exec another program (an
 * ignored signal would stay ignored across exec). 0 / -1. */
int sig_default(void);

/* Blocks SIGINT and SIGTERM in the calling thread, saving its mask in
 * *old; sig_restore_mask() puts it back. 0 / -1. */
int sig_block_stop(sigset_t *old);
int sig_restore_mask(const sigset_t *old);

/* Sleeps ms milliseconds, resuming after signals that are not stops; it
 * returns early (or at once) when the stop flag is set. */
void sig_sleep_ms(long ms);

#endif
