/* The robot's keys on the microcontroller (see tsc_mcu_keys.h). */
#include "port/mcu/tsc_mcu_keys.h"

#include <string.h>

#include "port/mcu/tsc_f4_regs.h"
#include "tsc_mac.h"

#define BODY_LEN 104u
#define CHECK_LEN 16u
#define RNG_WAIT_MAX 100000u  /* polls per word; a word takes about 40 RNG clock periods */

typedef char tsc_mcu_keys_page_len[(BODY_LEN + CHECK_LEN == TSC_MCU_KEY_PAGE_LEN) ? 1 : -1];

int tsc_mcu_keys_parse(const uint8_t page[TSC_MCU_KEY_PAGE_LEN], uint8_t node, tsc_sec_keys_t *keys)
{
    if (memcmp(page, "TSCK", 4u) != 0 || page[4] != 1u || page[6] != 0u || page[7] != 0u) {
        return TSC_MCU_KEYS_EPAGE;
    }
    if (page[5] != node) {
        return TSC_MCU_KEYS_ENODE;
    }
    uint8_t check[CHECK_LEN];
    if (tsc_mac_blake2b(check, sizeof check, NULL, 0u, page, BODY_LEN) != TSC_MAC_OK ||
        memcmp(check, page + BODY_LEN, CHECK_LEN) != 0) {
        return TSC_MCU_KEYS_ECHECK;
    }
    tsc_sec_keys_t k;
    memset(&k, 0, sizeof k);
    k.node = node;
    memcpy(k.host, page + 8u, TSC_SEC_KEY_LEN);
    memcpy(k.robot, page + 8u + TSC_SEC_KEY_LEN, TSC_SEC_KEY_LEN);
    memcpy(k.cmd, page + 8u + 2u * TSC_SEC_KEY_LEN, TSC_SEC_KEY_LEN);
    *keys = k;
    return TSC_MCU_KEYS_OK;
}

#ifndef TSC_F4_FAKE_PERIPHERALS
int tsc_mcu_rng_read(uint8_t *out, size_t n)
{
    TSC_F4_RCC->AHB2ENR |= TSC_F4_RCC_AHB2ENR_RNGEN;
    TSC_F4_RNG_CR |= TSC_F4_RNG_CR_RNGEN;
    for (size_t i = 0u; i < n; i += 4u) {
        uint32_t polls = 0u;
        while ((TSC_F4_RNG_SR & TSC_F4_RNG_SR_DRDY) == 0u) {
            if ((TSC_F4_RNG_SR & (TSC_F4_RNG_SR_CECS | TSC_F4_RNG_SR_SECS)) != 0u || ++polls > RNG_WAIT_MAX) {
                return TSC_MCU_KEYS_ERNG;
            }
        }
        uint32_t w = TSC_F4_RNG_DR;
        for (size_t b = 0u; b < 4u && i + b < n; b++) {
            out[i + b] = (uint8_t)(w >> (8u * b));
        }
    }
    return TSC_MCU_KEYS_OK;
}
#endif
