/* The robot's keys on the microcontroller: the provisioned key page (written into flash by
 * `make provision`, tools/tsc_tools/keys.py; never part of the image or of git) and the seed
 * of its authentication from the STM32's true random number generator.
 *
 * Key page (TSC_MCU_KEY_PAGE_LEN bytes at TSC_MCU_KEY_PAGE_ADDR, flash sector 4, outside the
 * image so that re-provisioning never erases the firmware): "TSCK", version 1, node id, two
 * zero bytes, K_host, K_robot, K_cmd(node) (32 bytes each), then the unkeyed BLAKE2b-128 of
 * the 104 bytes before it. */
#ifndef TSC_MCU_KEYS_H
#define TSC_MCU_KEYS_H

#include <stddef.h>
#include <stdint.h>

#include "tsc_sec.h"

#define TSC_MCU_KEY_PAGE_ADDR 0x08010000u
#define TSC_MCU_KEY_PAGE_LEN 120u

typedef enum {
    TSC_MCU_KEYS_OK = 0,
    TSC_MCU_KEYS_EPAGE = -1,  /* no page (erased flash), or not this layout or version */
    TSC_MCU_KEYS_ENODE = -2,  /* provisioned for another node id */
    TSC_MCU_KEYS_ECHECK = -3, /* the check value does not match: a damaged page */
    TSC_MCU_KEYS_ERNG = -4    /* the random number generator failed (clock or seed error) */
} tsc_mcu_keys_err_t;

/* The keys of robot node from a key page; *keys untouched on failure. Pure (host-tested). */
int tsc_mcu_keys_parse(const uint8_t page[TSC_MCU_KEY_PAGE_LEN], uint8_t node, tsc_sec_keys_t *keys);

/* n bytes from the RNG (enables its clock; bounded wait per word). */
int tsc_mcu_rng_read(uint8_t *out, size_t n);

#endif
