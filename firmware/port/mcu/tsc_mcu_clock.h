/* System clock of the STM32F407 robot controller: 168 MHz from the PLL.
 *
 *   source  HSE 8 MHz crystal (STM32F4DISCOVERY and most F407 boards), or HSI 16 MHz if the
 *           crystal does not start within about 10 ms (then CAN timing is only as good as the
 *           HSI's 1%, which 500 kbit/s tolerates poorly: fix the board)
 *   PLL     input 1 MHz (M = 8 or 16), VCO 336 MHz (N = 336), SYSCLK 168 MHz (P = 2),
 *           48 MHz for USB (Q = 7)
 *   buses   AHB 168 MHz, APB1 42 MHz (CAN1, USART2), APB2 84 MHz
 *   flash   5 wait states, prefetch and instruction/data caches (ART) on; regulator scale 1
 */
#ifndef TSC_MCU_CLOCK_H
#define TSC_MCU_CLOCK_H

#include <stdint.h>

#define TSC_MCU_HSE_HZ 8000000u
#define TSC_MCU_HSI_HZ 16000000u
#define TSC_MCU_SYSCLK_HZ 168000000u
#define TSC_MCU_APB1_HZ 42000000u
#define TSC_MCU_SYSTICK_REF_HZ (TSC_MCU_SYSCLK_HZ / 8u)  /* SysTick external reference */

/* Outcomes (non-negative) and the error code (negative) of tsc_mcu_clock_init, as int. */
typedef enum {
    TSC_MCU_CLOCK_HSE = 0,     /* 168 MHz from the crystal */
    TSC_MCU_CLOCK_HSI = 1,     /* 168 MHz from the internal RC: crystal failed */
    TSC_MCU_CLOCK_EPLL = -1    /* the PLL did not lock or the switch did not happen: still on HSI */
} tsc_mcu_clock_t;

/* Switches the core to 168 MHz. Call first, from reset state (HSI, no PLL). Returns
 * TSC_MCU_CLOCK_HSE, TSC_MCU_CLOCK_HSI or TSC_MCU_CLOCK_EPLL. Bounded: every wait gives up
 * after a fixed number of polls. */
int tsc_mcu_clock_init(void);

#endif
