/* 168 MHz clock tree (see tsc_mcu_clock.h). */
#include "port/mcu/tsc_mcu_clock.h"

#include <stdbool.h>

#include "port/mcu/tsc_f4_regs.h"

#define PLL_INPUT_HZ 1000000u
#define PLL_N 336u
#define PLL_Q 7u
#define FLASH_WAIT_STATES 5u  /* 168 MHz at 2.7-3.6 V (RM0090 table 10) */
#define HSE_POLLS 40000u      /* about 10 ms at 16 MHz */
#define READY_POLLS 100000u

typedef char tsc_mcu_pll_gives_sysclk[(PLL_INPUT_HZ * PLL_N / 2u == TSC_MCU_SYSCLK_HZ) ? 1 : -1];

static bool wait_set(volatile uint32_t *reg, uint32_t mask, uint32_t value, uint32_t polls)
{
    for (uint32_t i = 0u; i < polls; i++) {
        if ((*reg & mask) == value) {
            return true;
        }
    }
    return false;
}

int tsc_mcu_clock_init(void)
{
    tsc_f4_rcc_t *rcc = TSC_F4_RCC;
    rcc->APB1ENR |= TSC_F4_RCC_APB1ENR_PWREN;
    TSC_F4_PWR_CR |= TSC_F4_PWR_CR_VOS_SCALE1;

    rcc->CR |= TSC_F4_RCC_CR_HSEON;
    bool hse = wait_set(&rcc->CR, TSC_F4_RCC_CR_HSERDY, TSC_F4_RCC_CR_HSERDY, HSE_POLLS);
    if (!hse) {
        rcc->CR &= ~TSC_F4_RCC_CR_HSEON;
    }
    uint32_t source_hz = hse ? TSC_MCU_HSE_HZ : TSC_MCU_HSI_HZ;
    rcc->PLLCFGR = TSC_F4_RCC_PLLCFGR_PLLM(source_hz / PLL_INPUT_HZ) | TSC_F4_RCC_PLLCFGR_PLLN(PLL_N) |
                   TSC_F4_RCC_PLLCFGR_PLLP_DIV2 | TSC_F4_RCC_PLLCFGR_PLLQ(PLL_Q) |
                   (hse ? TSC_F4_RCC_PLLCFGR_PLLSRC_HSE : 0u);
    rcc->CR |= TSC_F4_RCC_CR_PLLON;
    if (!wait_set(&rcc->CR, TSC_F4_RCC_CR_PLLRDY, TSC_F4_RCC_CR_PLLRDY, READY_POLLS)) {
        return TSC_MCU_CLOCK_EPLL;
    }
    /* Slow the flash and the buses down before the core speeds up. */
    TSC_F4_FLASH_ACR = TSC_F4_FLASH_ACR_LATENCY(FLASH_WAIT_STATES) | TSC_F4_FLASH_ACR_PRFTEN |
                       TSC_F4_FLASH_ACR_ICEN | TSC_F4_FLASH_ACR_DCEN;
    if (!wait_set(&TSC_F4_FLASH_ACR, TSC_F4_FLASH_ACR_LATENCY_MASK, FLASH_WAIT_STATES, READY_POLLS)) {
        return TSC_MCU_CLOCK_EPLL;
    }
    rcc->CFGR = (rcc->CFGR & ~TSC_F4_RCC_CFGR_PRESCALER_MASK) | TSC_F4_RCC_CFGR_HPRE_DIV1 |
                TSC_F4_RCC_CFGR_PPRE1_DIV4 | TSC_F4_RCC_CFGR_PPRE2_DIV2;
    rcc->CFGR = (rcc->CFGR & ~TSC_F4_RCC_CFGR_SW_MASK) | TSC_F4_RCC_CFGR_SW_PLL;
    if (!wait_set(&rcc->CFGR, TSC_F4_RCC_CFGR_SWS_MASK, TSC_F4_RCC_CFGR_SWS_PLL, READY_POLLS)) {
        return TSC_MCU_CLOCK_EPLL;
    }
    return hse ? TSC_MCU_CLOCK_HSE : TSC_MCU_CLOCK_HSI;
}
