/* tsc_mac.h over Monocypher's crypto_blake2b_keyed (see tsc_mac.h). */
#include "tsc_mac.h"

#include "monocypher.h"

int tsc_mac_blake2b(uint8_t *out, size_t out_len, const uint8_t *key, size_t key_len, const uint8_t *msg,
                    size_t msg_len)
{
    if (!tsc_mac_args_ok(out, out_len, key, key_len, msg, msg_len)) {
        return TSC_MAC_EARG;
    }
    crypto_blake2b_keyed(out, out_len, key, key_len, msg, msg_len);
    return TSC_MAC_OK;
}

const char *tsc_mac_backend(void)
{
    return "monocypher";
}
