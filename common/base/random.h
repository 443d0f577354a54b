/*
 * random.h - random hex text from the kernel (/dev/urandom), for names and
 * keys that only need to differ between processes: a SUBMIT's token
 * (farm/client.c), the suffix of a worker's name (worker/worker.c).
 * Nothing here is used for cryptography (CURVE keys come from libzmq).
 */
#ifndef RF_RANDOM_H
#define RF_RANDOM_H

#include <stddef.h>

/* Writes ndigits (even) random lower-case hex digits and a NUL to out
 * (ndigits + 1 bytes). 0; -1 with out = "" when /dev/urandom cannot be
 * read. */
int random_hex(char *out, size_t ndigits);

#endif
