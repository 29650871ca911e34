/* tsc_mac.h over libsodium's crypto_generichash (see tsc_mac.h). */
#include "tsc_mac.h"

#include <sodium.h>

int tsc_mac_blake2b(uint8_t *out, size_t out_len, const uint8_t *key, size_t key_len, const uint8_t *msg,
                    size_t msg_len)
{
    if (!tsc_mac_args_ok(out, out_len, key, key_len, msg, msg_len)) {
        return TSC_MAC_EARG;
    }
    if (sodium_init() < 0) { /* idempotent: 1 when already initialised */
        return TSC_MAC_EFAIL;
    }
    static const unsigned char empty[1] = {0u};
    return crypto_generichash(out, out_len, msg_len != 0u ? msg : empty, msg_len, key_len != 0u ? key : NULL,
                              key_len) == 0
               ? TSC_MAC_OK
               : TSC_MAC_EFAIL;
}

const char *tsc_mac_backend(void)
{
    return "libsodium";
}
