/* USART2 driver (see tsc_usart.h). Register facts: RM0090 chapter 30 (USART). */
#include "port/mcu/tsc_usart.h"

#include "port/mcu/tsc_f4_regs.h"
#include "port/mcu/tsc_mcu_clock.h"
#include "port/mcu/tsc_mcu_cpu.h"

#define TX_PIN 2u  /* PA2 */
#define RX_PIN 3u  /* PA3 */
/* Oversampling by 16: BRR holds APB1 / baud as mantissa.fraction(4 bits), i.e. rounded. */
#define BRR_VALUE ((TSC_MCU_APB1_HZ + TSC_USART_BAUD / 2u) / TSC_USART_BAUD)

typedef char tsc_usart_rx_ring_pow2[((TSC_USART_RX_RING & (TSC_USART_RX_RING - 1u)) == 0u) ? 1 : -1];
typedef char tsc_usart_tx_ring_pow2[((TSC_USART_TX_RING & (TSC_USART_TX_RING - 1u)) == 0u) ? 1 : -1];

static tsc_usart_t *active;

static void pins_init(void)
{
    tsc_f4_gpio_t *g = TSC_F4_GPIOA;
    TSC_F4_RCC->AHB1ENR |= TSC_F4_RCC_AHB1ENR_GPIOAEN;
    for (uint32_t pin = TX_PIN; pin <= RX_PIN; pin++) {
        g->AFR[0] = (g->AFR[0] & ~(0xFu << (4u * pin))) | (TSC_F4_GPIO_AF7_USART1_3 << (4u * pin));
        g->OSPEEDR = (g->OSPEEDR & ~(3u << (2u * pin))) | (TSC_F4_GPIO_SPEED_HIGH << (2u * pin));
        g->MODER = (g->MODER & ~(3u << (2u * pin))) | (TSC_F4_GPIO_MODE_AF << (2u * pin));
    }
    /* An unconnected RX idles high instead of reading noise as start bits. */
    g->PUPDR = (g->PUPDR & ~(3u << (2u * RX_PIN))) | (TSC_F4_GPIO_PULL_UP << (2u * RX_PIN));
}

void tsc_usart_init(tsc_usart_t *u)
{
    u->rx_head = u->rx_tail = 0u;
    u->tx_head = u->tx_tail = 0u;
    u->rx_overruns = u->rx_errors = u->rx_dropped = 0u;
    active = u;
    pins_init();
    TSC_F4_RCC->APB1ENR |= TSC_F4_RCC_APB1ENR_USART2EN;
    tsc_f4_usart_t *us = TSC_F4_USART2;
    us->CR1 = 0u;
    us->CR2 = 0u;  /* one stop bit */
    us->CR3 = 0u;  /* no flow control */
    us->BRR = BRR_VALUE;
    us->CR1 = TSC_F4_USART_CR1_UE | TSC_F4_USART_CR1_TE | TSC_F4_USART_CR1_RE | TSC_F4_USART_CR1_RXNEIE;
    tsc_mcu_irq_enable(TSC_F4_IRQ_USART2, TSC_MCU_PRIO_USART);
}

static void receive(tsc_usart_t *u, uint32_t sr, uint8_t byte)
{
    u->rx_overruns += (sr & TSC_F4_USART_SR_ORE) ? 1u : 0u;
    if (sr & (TSC_F4_USART_SR_FE | TSC_F4_USART_SR_NF)) {
        u->rx_errors = u->rx_errors + 1u;
    } else if (u->rx_head - u->rx_tail >= TSC_USART_RX_RING) {
        u->rx_dropped = u->rx_dropped + 1u;
    } else {
        u->rx[u->rx_head & (TSC_USART_RX_RING - 1u)] = byte;
        tsc_mcu_barrier();
        u->rx_head = u->rx_head + 1u;
    }
}

void tsc_usart_health(void *ctx, tsc_health_t *h)
{
    const tsc_usart_t *u = ctx;
    h->base_rx_overruns = u->rx_overruns + u->rx_dropped;
    h->base_rx_errors = u->rx_errors;
}

void tsc_usart_isr(void)
{
    tsc_f4_usart_t *us = TSC_F4_USART2;
    tsc_usart_t *u = active;
    uint32_t sr = us->SR;
    if (sr & (TSC_F4_USART_SR_RXNE | TSC_F4_USART_SR_ORE)) {
        uint8_t byte = (uint8_t)us->DR;  /* the SR-then-DR read also clears ORE, FE and NF */
        if (sr & TSC_F4_USART_SR_RXNE) {
            receive(u, sr, byte);
        } else {
            u->rx_overruns = u->rx_overruns + 1u;
        }
    }
    if ((us->CR1 & TSC_F4_USART_CR1_TXEIE) && (sr & TSC_F4_USART_SR_TXE)) {
        uint32_t tail = u->tx_tail;
        if (tail == u->tx_head) {
            us->CR1 &= ~TSC_F4_USART_CR1_TXEIE;
        } else {
            us->DR = u->tx[tail & (TSC_USART_TX_RING - 1u)];
            u->tx_tail = tail + 1u;
        }
    }
}

int tsc_usart_read(void *ctx, uint8_t *buf, size_t cap)
{
    tsc_usart_t *u = ctx;
    uint32_t tail = u->rx_tail;
    uint32_t avail = u->rx_head - tail;
    size_t n = avail < cap ? avail : cap;
    tsc_mcu_barrier();
    for (size_t i = 0u; i < n; i++) {
        buf[i] = u->rx[(tail + (uint32_t)i) & (TSC_USART_RX_RING - 1u)];
    }
    tsc_mcu_barrier();
    u->rx_tail = tail + (uint32_t)n;
    return (int)n;
}

int tsc_usart_write(void *ctx, const uint8_t *buf, size_t n)
{
    tsc_usart_t *u = ctx;
    uint32_t head = u->tx_head;
    uint32_t room = TSC_USART_TX_RING - (head - u->tx_tail);
    size_t k = n < room ? n : room;
    for (size_t i = 0u; i < k; i++) {
        u->tx[(head + (uint32_t)i) & (TSC_USART_TX_RING - 1u)] = buf[i];
    }
    tsc_mcu_barrier();
    u->tx_head = head + (uint32_t)k;
    uint32_t primask = tsc_mcu_irq_save();  /* CR1 is also written by the interrupt */
    TSC_F4_USART2->CR1 |= TSC_F4_USART_CR1_TXEIE;
    tsc_mcu_irq_restore(primask);
    return (int)k;
}
