/* Key files and random seeds for the Linux programs (tsc-robot-sil, tsc-dispatch, tsc-sim):
 * the POSIX edge of tsc_sec.h. Not for the microcontroller, which gets its keys from a
 * provisioned flash page and its seed from the STM32 RNG.
 *
 * A key file holds the fleet key as 64 hex digits on one line (tsc-key generate writes one,
 * mode 0600). Errors name the file and, for a bad key, the line and column. */
#ifndef TSC_KEYFILE_H
#define TSC_KEYFILE_H

#include <stddef.h>
#include <stdint.h>

#include "tsc_sec.h"

typedef enum {
    TSC_KEYFILE_OK = 0,
    TSC_KEYFILE_EIO = -1,   /* cannot read the file, or no random source */
    TSC_KEYFILE_EKEY = -2   /* the file does not hold a key */
} tsc_keyfile_err_t;

/* Reads the fleet key from path and derives node's keys (0: the host). On failure writes a
 * one-line reason ("PATH:1:18: ...") into err and leaves *keys untouched. */
int tsc_keyfile_load(const char *path, uint8_t node, tsc_sec_keys_t *keys, char *err, size_t err_len);

/* n bytes from the kernel's random source (getrandom). */
int tsc_keyfile_random(uint8_t *buf, size_t n, char *err, size_t err_len);

#endif
