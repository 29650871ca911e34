/* USART2 implementation of the port's base side (port/tsc_port.h): the Kobuki serial link.
 *
 * Pins: USART2_TX on PA2, USART2_RX on PA3 (alternate function 7), 3.3 V logic levels.
 * Line: 115200 baud 8N1 (APB1 42 MHz / BRR 365: 115068 baud, -0.11%), no flow control.
 * Receive: the RXNE interrupt moves every byte into a 512-byte ring, enough for one period of
 * the slowest loop (10 Hz) at the Kobuki's feedback rate (five 87-byte packets, 435 bytes, and
 * the answers to the start-up requests); a byte with a framing or noise
 * error is dropped (the Kobuki parser resynchronises), overruns and a full ring are counted.
 * Transmit: tsc_usart_write copies into a 64-byte ring (a 20 ms command period writes at most
 * 25 bytes: base control, Request Extra, Get Controller Gain) and the TXE
 * interrupt drains it. One instance (USART2); the handler finds it through tsc_usart_init.
 */
#ifndef TSC_USART_H
#define TSC_USART_H

#include <stddef.h>
#include <stdint.h>

#include "core/tsc_types.h"

#define TSC_USART_BAUD 115200u
#define TSC_USART_RX_RING 512u  /* powers of two */
#define TSC_USART_TX_RING 64u

typedef struct {
    uint8_t rx[TSC_USART_RX_RING];
    volatile uint32_t rx_head;  /* written by the interrupt */
    volatile uint32_t rx_tail;  /* written by tsc_usart_read */
    uint8_t tx[TSC_USART_TX_RING];
    volatile uint32_t tx_head;  /* written by tsc_usart_write */
    volatile uint32_t tx_tail;  /* written by the interrupt */
    volatile uint32_t rx_overruns;  /* hardware overruns (bytes lost before the interrupt ran) */
    volatile uint32_t rx_errors;    /* bytes dropped for a framing or noise error */
    volatile uint32_t rx_dropped;   /* bytes dropped because the ring was full */
} tsc_usart_t;

/* Clocks, pins, 115200 8N1, interrupts. */
void tsc_usart_init(tsc_usart_t *u);

/* Port callbacks (ctx is the tsc_usart_t), non-blocking, O(n). read returns the bytes taken
 * (0 = none), write the bytes accepted (fewer than n when the ring is full). */
int tsc_usart_read(void *ctx, uint8_t *buf, size_t cap);
int tsc_usart_write(void *ctx, const uint8_t *buf, size_t n);

/* Port callback: base_rx_overruns = overruns + bytes dropped for a full ring, base_rx_errors =
 * framing and noise errors. O(1). */
void tsc_usart_health(void *ctx, tsc_health_t *h);

/* USART2 interrupt handler (vector table). */
void tsc_usart_isr(void);

#endif
