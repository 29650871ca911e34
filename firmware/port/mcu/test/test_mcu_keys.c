/* Host test of the key page parser (firmware/port/mcu/tsc_mcu_keys.h) on the page tsc-key
 * provision wrote for the shared vectors (proto/vectors/tsc_sec_vectors.txt, "page"). */
#include <check.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "port/mcu/tsc_mcu_keys.h"

static uint8_t page[TSC_MCU_KEY_PAGE_LEN];
static uint8_t fleet[TSC_SEC_KEY_LEN];
static unsigned page_node;

static void load(void)
{
    FILE *f = fopen("proto/vectors/tsc_sec_vectors.txt", "r");
    ck_assert(f != NULL);
    char line[512], hex[2 * TSC_MCU_KEY_PAGE_LEN + 2];
    bool have_page = false, have_fleet = false;
    while (fgets(line, sizeof line, f) != NULL) {
        if (sscanf(line, "page %u %241s", &page_node, hex) == 2) {
            for (unsigned i = 0; i < TSC_MCU_KEY_PAGE_LEN; i++) {
                unsigned v = 0;
                ck_assert_int_eq(sscanf(hex + 2 * i, "%2x", &v), 1);
                page[i] = (uint8_t)v;
            }
            have_page = true;
        } else if (sscanf(line, "fleet %64s", hex) == 1) {
            for (unsigned i = 0; i < TSC_SEC_KEY_LEN; i++) {
                unsigned v = 0;
                ck_assert_int_eq(sscanf(hex + 2 * i, "%2x", &v), 1);
                fleet[i] = (uint8_t)v;
            }
            have_fleet = true;
        }
    }
    fclose(f);
    ck_assert(have_page && have_fleet);
}

START_TEST(provisioned_page_gives_the_derived_keys)
{
    load();
    tsc_sec_keys_t got, want;
    ck_assert_int_eq(tsc_mcu_keys_parse(page, (uint8_t)page_node, &got), TSC_MCU_KEYS_OK);
    ck_assert_int_eq(tsc_sec_derive(fleet, (uint8_t)page_node, &want), TSC_SEC_OK);
    ck_assert_mem_eq(got.host, want.host, TSC_SEC_KEY_LEN);
    ck_assert_mem_eq(got.robot, want.robot, TSC_SEC_KEY_LEN);
    ck_assert_mem_eq(got.cmd, want.cmd, TSC_SEC_KEY_LEN);
    ck_assert(!got.has_fleet);
    ck_assert_uint_eq(got.node, page_node);
}
END_TEST

START_TEST(bad_pages_are_refused)
{
    load();
    tsc_sec_keys_t k;
    memset(&k, 0x77, sizeof k);
    ck_assert_int_eq(tsc_mcu_keys_parse(page, (uint8_t)(page_node + 1u), &k), TSC_MCU_KEYS_ENODE);
    uint8_t erased[TSC_MCU_KEY_PAGE_LEN];
    memset(erased, 0xFF, sizeof erased);
    ck_assert_int_eq(tsc_mcu_keys_parse(erased, (uint8_t)page_node, &k), TSC_MCU_KEYS_EPAGE);
    for (unsigned i = 8; i < TSC_MCU_KEY_PAGE_LEN; i += 7) {
        uint8_t bad[TSC_MCU_KEY_PAGE_LEN];
        memcpy(bad, page, sizeof bad);
        bad[i] ^= 0x01u;
        ck_assert_int_eq(tsc_mcu_keys_parse(bad, (uint8_t)page_node, &k), TSC_MCU_KEYS_ECHECK);
    }
    ck_assert_uint_eq(k.host[0], 0x77); /* untouched */
}
END_TEST

int main(void)
{
    Suite *s = suite_create("mcu_keys");
    TCase *t = tcase_create("page");
    tcase_add_test(t, provisioned_page_gives_the_derived_keys);
    tcase_add_test(t, bad_pages_are_refused);
    suite_add_tcase(s, t);
    SRunner *r = srunner_create(s);
    srunner_run_all(r, CK_NORMAL);
    int failed = srunner_ntests_failed(r);
    srunner_free(r);
    return failed == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
