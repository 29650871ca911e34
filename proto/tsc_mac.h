/* Keyed BLAKE2b (RFC 7693), the one MAC primitive of the fleet bus.
 *
 * Two backends implement this header, each over a well-kept library; a program links one:
 *   tsc_mac_monocypher.c  Monocypher 4.0.3 crypto_blake2b_keyed: the robots (SIL and the
 *                         STM32 image), and anything that must match them bit for bit;
 *   tsc_mac_sodium.c      libsodium crypto_generichash: the host programs (tsc-dispatch).
 * Both are checked against RFC 7693's test vector and the BLAKE2 reference's keyed vectors
 * (tests/unit/test_sec.c), and against Python's hashlib.blake2b (tests/python/test_sec.py).
 */
#ifndef TSC_MAC_H
#define TSC_MAC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define TSC_MAC_OUT_MIN 16u  /* libsodium's crypto_generichash_BYTES_MIN */
#define TSC_MAC_OUT_MAX 64u
#define TSC_MAC_KEY_MIN 16u  /* a key is 0 (unkeyed) or 16..64 bytes */
#define TSC_MAC_KEY_MAX 64u

typedef enum {
    TSC_MAC_OK = 0,
    TSC_MAC_EARG = -1,  /* out_len or key_len out of range, or a NULL pointer */
    TSC_MAC_EFAIL = -2  /* the library refused (libsodium failed to initialise) */
} tsc_mac_err_t;

/* Whether the arguments keep the rules below; shared by both backends. */
static inline bool tsc_mac_args_ok(const uint8_t *out, size_t out_len, const uint8_t *key, size_t key_len,
                                   const uint8_t *msg, size_t msg_len)
{
    return out != NULL && out_len >= TSC_MAC_OUT_MIN && out_len <= TSC_MAC_OUT_MAX &&
           (key_len == 0u || (key != NULL && key_len >= TSC_MAC_KEY_MIN && key_len <= TSC_MAC_KEY_MAX)) &&
           (msg != NULL || msg_len == 0u);
}

/* out[0..out_len) = BLAKE2b-(8 out_len) of msg under key (key_len 0: unkeyed).
 * out_len 16..64, key_len 0 or 16..64. Returns TSC_MAC_OK or a negative code (out untouched).
 * Cost: one 128-byte compression per started block of key and message. */
int tsc_mac_blake2b(uint8_t *out, size_t out_len, const uint8_t *key, size_t key_len, const uint8_t *msg,
                    size_t msg_len);

/* Which library this program links: "monocypher" or "libsodium". */
const char *tsc_mac_backend(void);

#endif
