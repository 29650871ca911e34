/* STM32F405/407 and Cortex-M4 registers used by the MCU port, written from the reference
 * manual RM0090 (memory map, RCC, PWR, FLASH, GPIO, USART, bxCAN, IWDG, DBGMCU) and the ARMv7-M
 * architecture manual (SCB, NVIC, SysTick). Only what this port touches is defined; reserved
 * gaps keep the offsets, which the static assertions at the end check. */
#ifndef TSC_F4_REGS_H
#define TSC_F4_REGS_H

#include <stddef.h>
#include <stdint.h>

#define TSC_F4_BIT(n) (1u << (n))

/* Where a peripheral is: its address, or, in host tests of the drivers
 * (TSC_F4_FAKE_PERIPHERALS), a RAM copy the test owns (tsc_f4_fake, at the end). */
#ifdef TSC_F4_FAKE_PERIPHERALS
#define TSC_F4_PERIPHERAL(type, address, fake) (&tsc_f4_fake.fake)
#else
#define TSC_F4_PERIPHERAL(type, address, fake) ((type *)(address))
#endif

/* ---- RCC (0x4002 3800) ---------------------------------------------------------------- */
typedef struct {
    volatile uint32_t CR;        /* 0x00 */
    volatile uint32_t PLLCFGR;   /* 0x04 */
    volatile uint32_t CFGR;      /* 0x08 */
    volatile uint32_t CIR;       /* 0x0C */
    uint32_t reserved0[8];       /* 0x10-0x2C: reset registers */
    volatile uint32_t AHB1ENR;   /* 0x30 */
    volatile uint32_t AHB2ENR;   /* 0x34 */
    uint32_t reserved1[2];       /* 0x38-0x3C */
    volatile uint32_t APB1ENR;   /* 0x40 */
    volatile uint32_t APB2ENR;   /* 0x44 */
} tsc_f4_rcc_t;
#define TSC_F4_RCC TSC_F4_PERIPHERAL(tsc_f4_rcc_t, 0x40023800u, rcc)

#define TSC_F4_RCC_CR_HSEON TSC_F4_BIT(16)
#define TSC_F4_RCC_CR_HSERDY TSC_F4_BIT(17)
#define TSC_F4_RCC_CR_PLLON TSC_F4_BIT(24)
#define TSC_F4_RCC_CR_PLLRDY TSC_F4_BIT(25)
#define TSC_F4_RCC_PLLCFGR_PLLM(m) ((uint32_t)(m) << 0)   /* 2..63: VCO input = source / M */
#define TSC_F4_RCC_PLLCFGR_PLLN(n) ((uint32_t)(n) << 6)   /* 50..432: VCO = input * N */
#define TSC_F4_RCC_PLLCFGR_PLLP_DIV2 (0u << 16)           /* SYSCLK = VCO / 2 */
#define TSC_F4_RCC_PLLCFGR_PLLSRC_HSE TSC_F4_BIT(22)
#define TSC_F4_RCC_PLLCFGR_PLLQ(q) ((uint32_t)(q) << 24)  /* 2..15: USB/SDIO clock = VCO / Q */
#define TSC_F4_RCC_CFGR_SW_MASK (3u << 0)
#define TSC_F4_RCC_CFGR_SW_PLL (2u << 0)
#define TSC_F4_RCC_CFGR_SWS_MASK (3u << 2)
#define TSC_F4_RCC_CFGR_SWS_PLL (2u << 2)
#define TSC_F4_RCC_CFGR_HPRE_DIV1 (0u << 4)
#define TSC_F4_RCC_CFGR_PPRE1_DIV4 (5u << 10)
#define TSC_F4_RCC_CFGR_PPRE2_DIV2 (4u << 13)
#define TSC_F4_RCC_CFGR_PRESCALER_MASK ((0xFu << 4) | (7u << 10) | (7u << 13))
#define TSC_F4_RCC_AHB1ENR_GPIOAEN TSC_F4_BIT(0)
#define TSC_F4_RCC_AHB1ENR_GPIODEN TSC_F4_BIT(3)
#define TSC_F4_RCC_AHB2ENR_RNGEN TSC_F4_BIT(6)
#define TSC_F4_RCC_APB1ENR_USART2EN TSC_F4_BIT(17)
#define TSC_F4_RCC_APB1ENR_CAN1EN TSC_F4_BIT(25)
#define TSC_F4_RCC_APB1ENR_PWREN TSC_F4_BIT(28)

/* ---- RNG (0x5006 0800): the true random number generator, on the 48 MHz PLL output ------ */
#define TSC_F4_RNG_CR (*(volatile uint32_t *)0x50060800u)
#define TSC_F4_RNG_SR (*(volatile uint32_t *)0x50060804u)
#define TSC_F4_RNG_DR (*(volatile uint32_t *)0x50060808u)
#define TSC_F4_RNG_CR_RNGEN TSC_F4_BIT(2)
#define TSC_F4_RNG_SR_DRDY TSC_F4_BIT(0)
#define TSC_F4_RNG_SR_CECS TSC_F4_BIT(1)  /* clock error */
#define TSC_F4_RNG_SR_SECS TSC_F4_BIT(2)  /* seed error */

/* ---- PWR (0x4000 7000) ---------------------------------------------------------------- */
#define TSC_F4_PWR_CR (*(volatile uint32_t *)0x40007000u)
#define TSC_F4_PWR_CR_VOS_SCALE1 TSC_F4_BIT(14)  /* needed for 168 MHz */

/* ---- FLASH interface (0x4002 3C00) ---------------------------------------------------- */
#define TSC_F4_FLASH_ACR (*(volatile uint32_t *)0x40023C00u)
#define TSC_F4_FLASH_ACR_LATENCY(ws) ((uint32_t)(ws) << 0)
#define TSC_F4_FLASH_ACR_LATENCY_MASK (7u << 0)
#define TSC_F4_FLASH_ACR_PRFTEN TSC_F4_BIT(8)
#define TSC_F4_FLASH_ACR_ICEN TSC_F4_BIT(9)
#define TSC_F4_FLASH_ACR_DCEN TSC_F4_BIT(10)

/* ---- GPIO (port A 0x4002 0000, each next port +0x400) -------------------------------- */
typedef struct {
    volatile uint32_t MODER;    /* 0x00: 2 bits per pin */
    volatile uint32_t OTYPER;   /* 0x04 */
    volatile uint32_t OSPEEDR;  /* 0x08: 2 bits per pin */
    volatile uint32_t PUPDR;    /* 0x0C: 2 bits per pin */
    volatile uint32_t IDR;      /* 0x10 */
    volatile uint32_t ODR;      /* 0x14 */
    volatile uint32_t BSRR;     /* 0x18: set bits 0-15, reset bits 16-31 */
    volatile uint32_t LCKR;     /* 0x1C */
    volatile uint32_t AFR[2];   /* 0x20, 0x24: 4 bits per pin, pins 0-7 then 8-15 */
} tsc_f4_gpio_t;
#define TSC_F4_GPIOA TSC_F4_PERIPHERAL(tsc_f4_gpio_t, 0x40020000u, gpioa)
#define TSC_F4_GPIOD TSC_F4_PERIPHERAL(tsc_f4_gpio_t, 0x40020C00u, gpiod)
#define TSC_F4_GPIO_MODE_OUTPUT 1u
#define TSC_F4_GPIO_MODE_AF 2u
#define TSC_F4_GPIO_SPEED_HIGH 2u
#define TSC_F4_GPIO_PULL_UP 1u
#define TSC_F4_GPIO_AF7_USART1_3 7u
#define TSC_F4_GPIO_AF9_CAN1_2 9u

/* ---- USART (USART2 0x4000 4400) ------------------------------------------------------- */
typedef struct {
    volatile uint32_t SR;    /* 0x00 */
    volatile uint32_t DR;    /* 0x04 */
    volatile uint32_t BRR;   /* 0x08 */
    volatile uint32_t CR1;   /* 0x0C */
    volatile uint32_t CR2;   /* 0x10 */
    volatile uint32_t CR3;   /* 0x14 */
    volatile uint32_t GTPR;  /* 0x18 */
} tsc_f4_usart_t;
#define TSC_F4_USART2 TSC_F4_PERIPHERAL(tsc_f4_usart_t, 0x40004400u, usart2)
#define TSC_F4_USART_SR_FE TSC_F4_BIT(1)
#define TSC_F4_USART_SR_NF TSC_F4_BIT(2)
#define TSC_F4_USART_SR_ORE TSC_F4_BIT(3)
#define TSC_F4_USART_SR_RXNE TSC_F4_BIT(5)
#define TSC_F4_USART_SR_TXE TSC_F4_BIT(7)
#define TSC_F4_USART_CR1_RE TSC_F4_BIT(2)
#define TSC_F4_USART_CR1_TE TSC_F4_BIT(3)
#define TSC_F4_USART_CR1_RXNEIE TSC_F4_BIT(5)
#define TSC_F4_USART_CR1_TXEIE TSC_F4_BIT(7)
#define TSC_F4_USART_CR1_UE TSC_F4_BIT(13)
/* CR1.M = 0 (8 data bits), CR1.PCE = 0 (no parity), CR2.STOP = 00 (1 stop bit): 8N1. */

/* ---- bxCAN (CAN1 0x4000 6400) --------------------------------------------------------- */
typedef struct {
    volatile uint32_t TIR;   /* identifier and transmit request */
    volatile uint32_t TDTR;  /* DLC */
    volatile uint32_t TDLR;  /* data bytes 0-3 */
    volatile uint32_t TDHR;  /* data bytes 4-7 */
} tsc_f4_can_tx_mailbox_t;

typedef struct {
    volatile uint32_t RIR;
    volatile uint32_t RDTR;  /* DLC, filter match index */
    volatile uint32_t RDLR;
    volatile uint32_t RDHR;
} tsc_f4_can_rx_mailbox_t;

typedef struct {
    volatile uint32_t FR1;
    volatile uint32_t FR2;
} tsc_f4_can_filter_t;

typedef struct {
    volatile uint32_t MCR;    /* 0x000 */
    volatile uint32_t MSR;    /* 0x004 */
    volatile uint32_t TSR;    /* 0x008 */
    volatile uint32_t RF0R;   /* 0x00C */
    volatile uint32_t RF1R;   /* 0x010 */
    volatile uint32_t IER;    /* 0x014 */
    volatile uint32_t ESR;    /* 0x018 */
    volatile uint32_t BTR;    /* 0x01C */
    uint32_t reserved0[88];   /* 0x020-0x17F */
    tsc_f4_can_tx_mailbox_t TX[3];  /* 0x180 */
    tsc_f4_can_rx_mailbox_t RX[2];  /* 0x1B0: FIFO 0 and 1 output mailboxes */
    uint32_t reserved1[12];   /* 0x1D0-0x1FF */
    volatile uint32_t FMR;    /* 0x200 */
    volatile uint32_t FM1R;   /* 0x204: 1 = identifier list mode */
    uint32_t reserved2;
    volatile uint32_t FS1R;   /* 0x20C: 0 = dual 16-bit scale */
    uint32_t reserved3;
    volatile uint32_t FFA1R;  /* 0x214: 0 = FIFO 0 */
    uint32_t reserved4;
    volatile uint32_t FA1R;   /* 0x21C: 1 = bank active */
    uint32_t reserved5[8];    /* 0x220-0x23F */
    tsc_f4_can_filter_t FB[28];  /* 0x240 */
} tsc_f4_can_t;
#define TSC_F4_CAN1 TSC_F4_PERIPHERAL(tsc_f4_can_t, 0x40006400u, can1)

#define TSC_F4_CAN_MCR_INRQ TSC_F4_BIT(0)
#define TSC_F4_CAN_MCR_SLEEP TSC_F4_BIT(1)
#define TSC_F4_CAN_MCR_TXFP TSC_F4_BIT(2)   /* transmit in request order, not by id */
#define TSC_F4_CAN_MCR_ABOM TSC_F4_BIT(6)   /* automatic bus-off recovery */
#define TSC_F4_CAN_MCR_DBF TSC_F4_BIT(16)   /* frozen while the core is halted by a debugger */
#define TSC_F4_CAN_MSR_INAK TSC_F4_BIT(0)
#define TSC_F4_CAN_MSR_SLAK TSC_F4_BIT(1)
#define TSC_F4_CAN_MSR_ERRI TSC_F4_BIT(2)
#define TSC_F4_CAN_TSR_RQCP(mb) TSC_F4_BIT(8u * (mb))      /* request completed */
#define TSC_F4_CAN_TSR_TXOK(mb) TSC_F4_BIT(8u * (mb) + 1u) /* ... successfully */
#define TSC_F4_CAN_TSR_CODE_SHIFT 24u                       /* next empty mailbox */
#define TSC_F4_CAN_TSR_TME_ANY (7u << 26)                   /* some mailbox is empty */
#define TSC_F4_CAN_RFR_FMP_MASK 3u
#define TSC_F4_CAN_RFR_FOVR TSC_F4_BIT(4)
#define TSC_F4_CAN_RFR_RFOM TSC_F4_BIT(5)
#define TSC_F4_CAN_IER_TMEIE TSC_F4_BIT(0)
#define TSC_F4_CAN_IER_FMPIE0 TSC_F4_BIT(1)
#define TSC_F4_CAN_IER_FOVIE0 TSC_F4_BIT(3)
#define TSC_F4_CAN_IER_BOFIE TSC_F4_BIT(10)
#define TSC_F4_CAN_IER_ERRIE TSC_F4_BIT(15)
#define TSC_F4_CAN_ESR_EWGF TSC_F4_BIT(0)
#define TSC_F4_CAN_ESR_EPVF TSC_F4_BIT(1)
#define TSC_F4_CAN_ESR_BOFF TSC_F4_BIT(2)
#define TSC_F4_CAN_ESR_TEC(esr) (((esr) >> 16) & 0xFFu)
#define TSC_F4_CAN_ESR_REC(esr) (((esr) >> 24) & 0xFFu)
#define TSC_F4_CAN_BTR(brp, ts1, ts2, sjw) \
    ((uint32_t)((brp) - 1u) | ((uint32_t)((ts1) - 1u) << 16) | ((uint32_t)((ts2) - 1u) << 20) | \
     ((uint32_t)((sjw) - 1u) << 24))
#define TSC_F4_CAN_TIR_TXRQ TSC_F4_BIT(0)
#define TSC_F4_CAN_IR_RTR TSC_F4_BIT(1)
#define TSC_F4_CAN_IR_IDE TSC_F4_BIT(2)
#define TSC_F4_CAN_IR_STID_SHIFT 21u
#define TSC_F4_CAN_IR_EXID_SHIFT 3u
#define TSC_F4_CAN_DTR_DLC_MASK 0xFu
#define TSC_F4_CAN_FMR_FINIT TSC_F4_BIT(0)
/* A 16-bit filter slot: STID[10:0] at bits 15:5, RTR bit 4, IDE bit 3 (both 0: data frame
 * with a standard id). */
#define TSC_F4_CAN_FILTER16_STD(id) ((uint32_t)(id) << 5)

/* ---- IWDG (0x4000 3000) --------------------------------------------------------------- */
typedef struct {
    volatile uint32_t KR;   /* 0x00: key */
    volatile uint32_t PR;   /* 0x04: prescaler, LSI / 2^(PR + 2) */
    volatile uint32_t RLR;  /* 0x08: 12-bit reload */
    volatile uint32_t SR;   /* 0x0C: PVU, RVU (update in progress) */
} tsc_f4_iwdg_t;
#define TSC_F4_IWDG ((tsc_f4_iwdg_t *)0x40003000u)
#define TSC_F4_IWDG_KEY_UNLOCK 0x5555u
#define TSC_F4_IWDG_KEY_RELOAD 0xAAAAu
#define TSC_F4_IWDG_KEY_START 0xCCCCu

/* ---- DBGMCU (0xE004 2000) ------------------------------------------------------------- */
#define TSC_F4_DBGMCU_APB1_FZ (*(volatile uint32_t *)0xE0042008u)
#define TSC_F4_DBGMCU_APB1_FZ_IWDG_STOP TSC_F4_BIT(12)

/* ---- Cortex-M4 core (ARMv7-M) --------------------------------------------------------- */
#define TSC_F4_SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define TSC_F4_DHCSR (*(volatile uint32_t *)0xE000EDF0u)  /* debug halting control and status */
#define TSC_F4_DHCSR_C_DEBUGEN TSC_F4_BIT(0)              /* a debugger is attached */
#define TSC_F4_SCB_CPACR_CP10_CP11_FULL (0xFu << 20)
#define TSC_F4_SCB_SHPR3 (*TSC_F4_PERIPHERAL(volatile uint32_t, 0xE000ED20u, shpr3))  /* SysTick priority: 31:24 */
#define TSC_F4_NVIC_ISER TSC_F4_PERIPHERAL(volatile uint32_t, 0xE000E100u, nvic_iser[0])
#define TSC_F4_NVIC_IPR TSC_F4_PERIPHERAL(volatile uint8_t, 0xE000E400u, nvic_ipr[0])
#define TSC_F4_NVIC_PRIO_BITS 4u  /* STM32F4: priorities in the upper nibble */

typedef struct {
    volatile uint32_t CTRL;
    volatile uint32_t LOAD;  /* 24 bits */
    volatile uint32_t VAL;
    volatile uint32_t CALIB;
} tsc_f4_systick_t;
#define TSC_F4_SYSTICK TSC_F4_PERIPHERAL(tsc_f4_systick_t, 0xE000E010u, systick)
#define TSC_F4_SYSTICK_CTRL_ENABLE TSC_F4_BIT(0)
#define TSC_F4_SYSTICK_CTRL_TICKINT TSC_F4_BIT(1)
/* CTRL.CLKSOURCE = 0: the STM32's external reference, HCLK / 8. */
#define TSC_F4_SYSTICK_LOAD_MAX 0xFFFFFFu

/* STM32F405/407 interrupt numbers (vector table position 16 + n). */
#define TSC_F4_IRQ_CAN1_TX 19u
#define TSC_F4_IRQ_CAN1_RX0 20u
#define TSC_F4_IRQ_CAN1_RX1 21u
#define TSC_F4_IRQ_CAN1_SCE 22u
#define TSC_F4_IRQ_USART2 38u
#define TSC_F4_IRQ_COUNT 82u

/* Offsets as RM0090 gives them (C99 static assertions). */
typedef char tsc_f4_rcc_apb1enr_at_0x40[(offsetof(tsc_f4_rcc_t, APB1ENR) == 0x40u) ? 1 : -1];
typedef char tsc_f4_gpio_afr_at_0x20[(offsetof(tsc_f4_gpio_t, AFR) == 0x20u) ? 1 : -1];
typedef char tsc_f4_can_tx_at_0x180[(offsetof(tsc_f4_can_t, TX) == 0x180u) ? 1 : -1];
typedef char tsc_f4_can_rx_at_0x1b0[(offsetof(tsc_f4_can_t, RX) == 0x1B0u) ? 1 : -1];
typedef char tsc_f4_can_fmr_at_0x200[(offsetof(tsc_f4_can_t, FMR) == 0x200u) ? 1 : -1];
typedef char tsc_f4_can_fa1r_at_0x21c[(offsetof(tsc_f4_can_t, FA1R) == 0x21Cu) ? 1 : -1];
typedef char tsc_f4_can_fb_at_0x240[(offsetof(tsc_f4_can_t, FB) == 0x240u) ? 1 : -1];

#ifdef TSC_F4_FAKE_PERIPHERALS
typedef struct {
    tsc_f4_rcc_t rcc;
    tsc_f4_gpio_t gpioa;
    tsc_f4_gpio_t gpiod;
    tsc_f4_usart_t usart2;
    tsc_f4_can_t can1;
    volatile uint32_t nvic_iser[8];
    volatile uint8_t nvic_ipr[TSC_F4_IRQ_COUNT];
    tsc_f4_systick_t systick;
    volatile uint32_t shpr3;
    uint32_t primask;  /* tsc_mcu_irq_save/restore on the host */
} tsc_f4_fake_t;
extern tsc_f4_fake_t tsc_f4_fake;
#endif

#endif
