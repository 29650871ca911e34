/* Host tests of the MCU port's bxCAN and USART drivers and its SysTick loop timer against RAM
 * copies of their registers (TSC_F4_FAKE_PERIPHERALS): what init writes (bit timing,
 * acceptance filters, pins, baud rate, interrupts, reload values), how frames and bytes move
 * through mailboxes, FIFOs and rings (order, wrap-around, overflow), how ESR reads as health,
 * and how ticks become the node's time. A plain RAM copy does not behave like
 * the hardware (write-1-to-clear flags just hold the value written), so each test sets the
 * status registers the way the peripheral would before calling the handler. */
#include <check.h>
#include <stdlib.h>
#include <string.h>

#include "port/mcu/tsc_bxcan.h"
#include "port/mcu/tsc_f4_regs.h"
#include "port/mcu/tsc_mcu_loop_timer.h"
#include "port/mcu/tsc_usart.h"
#include "port/tsc_port.h"
#include "tsc_proto.h"

tsc_f4_fake_t tsc_f4_fake;

static tsc_bxcan_t can;
static tsc_usart_t uart;

static void reset_fake(void)
{
    memset(&tsc_f4_fake, 0, sizeof tsc_f4_fake);
}

static tsc_can_frame_t frame(uint32_t id, uint8_t dlc, uint8_t first_byte)
{
    tsc_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = dlc;
    for (uint8_t i = 0u; i < dlc && i < TSC_CAN_MAX_DLC; i++) {
        f.data[i] = (uint8_t)(first_byte + i);
    }
    return f;
}

/* NVIC ISER is write-1-to-set: the RAM copy holds only the last write to each word, so an
 * interrupt counts as enabled if it got a priority and its bit was the last one written. */
static bool irq_enabled_last(uint32_t irq, uint8_t prio)
{
    return tsc_f4_fake.nvic_ipr[irq] == (uint8_t)(prio << 4) &&
           tsc_f4_fake.nvic_iser[irq >> 5] == 1u << (irq & 31u);
}

static bool irq_has_priority(uint32_t irq, uint8_t prio)
{
    return tsc_f4_fake.nvic_ipr[irq] == (uint8_t)(prio << 4);
}

/* ---- bxCAN ------------------------------------------------------------------------------- */

static void can_setup(void)
{
    reset_fake();
    tsc_f4_fake.can1.MSR = TSC_F4_CAN_MSR_INAK; /* initialisation mode acknowledged, never left */
    ck_assert_int_eq(tsc_bxcan_init(&can, 3u), TSC_BXCAN_ENOBUS);
}

START_TEST(can_init_writes_timing_mode_pins_and_interrupts)
{
    can_setup();
    const tsc_f4_can_t *r = &tsc_f4_fake.can1;
    /* BRP 6, TS1 11, TS2 2, SJW 1 as fields minus one: 42 MHz / (6 * 14) = 500 kbit/s */
    ck_assert_uint_eq(r->BTR, 5u | (10u << 16) | (1u << 20) | (0u << 24));
    ck_assert_uint_eq(r->MCR & TSC_F4_CAN_MCR_INRQ, 0u); /* asked to leave initialisation */
    ck_assert_uint_ne(r->MCR & TSC_F4_CAN_MCR_TXFP, 0u);
    ck_assert_uint_ne(r->MCR & TSC_F4_CAN_MCR_ABOM, 0u);
    ck_assert_uint_eq(r->IER, TSC_F4_CAN_IER_TMEIE | TSC_F4_CAN_IER_FMPIE0 | TSC_F4_CAN_IER_FOVIE0 |
                                  TSC_F4_CAN_IER_BOFIE | TSC_F4_CAN_IER_ERRIE);
    ck_assert(irq_has_priority(TSC_F4_IRQ_CAN1_RX0, 2u) && irq_has_priority(TSC_F4_IRQ_CAN1_TX, 3u));
    ck_assert(irq_enabled_last(TSC_F4_IRQ_CAN1_SCE, 3u));
    ck_assert(!irq_has_priority(TSC_F4_IRQ_CAN1_RX1, 2u) && !irq_has_priority(TSC_F4_IRQ_CAN1_RX1, 3u));
    const tsc_f4_gpio_t *d = &tsc_f4_fake.gpiod;
    ck_assert_uint_eq(d->MODER & 0xFu, 0xAu);        /* PD0, PD1 alternate function */
    ck_assert_uint_eq(d->AFR[0] & 0xFFu, 0x99u);     /* AF9: CAN1 */
    ck_assert_uint_eq(d->PUPDR & 0x3u, 0x1u);        /* pull-up on RX */
    ck_assert_uint_ne(tsc_f4_fake.rcc.APB1ENR & TSC_F4_RCC_APB1ENR_CAN1EN, 0u);
    ck_assert_uint_ne(tsc_f4_fake.rcc.AHB1ENR & TSC_F4_RCC_AHB1ENR_GPIODEN, 0u);
}
END_TEST

START_TEST(can_init_fails_without_initialisation_mode)
{
    reset_fake();
    ck_assert_int_eq(tsc_bxcan_init(&can, 3u), TSC_BXCAN_EINIT);
}
END_TEST

/* Whether the bank b of r accepts the standard data frame id (the bxCAN's 16-bit rules). */
static bool bank_accepts(const tsc_f4_can_t *r, unsigned b, uint32_t id)
{
    const uint32_t f = TSC_F4_CAN_FILTER16_STD(id); /* RTR = 0, IDE = 0 */
    const uint32_t regs[2] = {r->FB[b].FR1, r->FB[b].FR2};
    for (unsigned k = 0u; k < 2u; k++) {
        const uint32_t lo = regs[k] & 0xFFFFu, hi = regs[k] >> 16;
        if ((r->FM1R >> b) & 1u ? (f == lo || f == hi) : ((f ^ lo) & hi) == 0u) {
            return true;
        }
    }
    return false;
}

START_TEST(can_filters_pass_exactly_the_robot_ids)
{
    can_setup();
    const tsc_f4_can_t *r = &tsc_f4_fake.can1;
    ck_assert_uint_eq(r->FMR & TSC_F4_CAN_FMR_FINIT, 0u);
    ck_assert_uint_eq(r->FM1R & 0x1Fu, 3u);  /* banks 0, 1: identifier list; 2..4: mask */
    ck_assert_uint_eq(r->FS1R & 0x1Fu, 0u);  /* 16-bit */
    ck_assert_uint_eq(r->FFA1R & 0x1Fu, 0u); /* FIFO 0 */
    ck_assert_uint_eq(r->FA1R, 0x1Fu);       /* only banks 0..4 active */
    for (unsigned b = 0u; b < 5u; b++) {     /* every slot and mask demands a standard data frame */
        const uint32_t regs[2] = {r->FB[b].FR1, r->FB[b].FR2};
        for (unsigned k = 0u; k < 2u; k++) {
            ck_assert_uint_eq(regs[k] & 0x1Fu, 0u);
            if (b >= 2u) {
                ck_assert_uint_eq((regs[k] >> 16) & 0x18u, 0x18u);
            }
        }
    }
    /* every standard id: accepted exactly if it is one of this robot's commands (node 3) or a
     * peer's TSC_POSE, TSC_STATUS or heartbeat, or anyone's TSC_AUTH, TSC_AUTH_CHALLENGE or
     * TSC_AUTH_SYNC (any node) */
    const uint32_t own[6] = {TSC_ESTOP_ID, TSC_HOST_HEARTBEAT_ID, TSC_POSE_FIX_ID + 3u, TSC_WAYPOINT_ID + 3u,
                             TSC_CONFIG_ID + 3u, TSC_CONFIG_ID};
    const uint32_t peers[6] = {TSC_POSE_ID, TSC_STATUS_ID, TSC_ROBOT_HEARTBEAT_ID, TSC_AUTH_ID, TSC_AUTH_CHALLENGE_ID,
                               TSC_AUTH_SYNC_ID};
    unsigned accepted = 0u;
    for (uint32_t id = 0u; id <= 0x7FFu; id++) {
        bool want = false;
        for (unsigned k = 0u; k < 6u; k++) {
            want = want || id == own[k];
        }
        for (unsigned k = 0u; k < 6u; k++) {
            want = want || (id >= peers[k] && id <= peers[k] + 127u);
        }
        bool got = false;
        for (unsigned b = 0u; b < 5u; b++) {
            got = got || bank_accepts(r, b, id);
        }
        ck_assert_msg(got == want, "id 0x%x: %s", (unsigned)id, got ? "accepted" : "refused");
        accepted += got ? 1u : 0u;
    }
    ck_assert_uint_eq(accepted, 6u + 6u * 128u);
}
END_TEST

START_TEST(can_send_loads_a_free_mailbox)
{
    can_setup();
    tsc_f4_fake.can1.TSR = TSC_F4_CAN_TSR_TME_ANY | (2u << TSC_F4_CAN_TSR_CODE_SHIFT); /* mailbox 2 next */
    tsc_can_frame_t f = frame(TSC_ROBOT_HEARTBEAT_ID + 3u, 8u, 1u);
    ck_assert_int_eq(tsc_bxcan_send(&can, &f), 0);
    const tsc_f4_can_tx_mailbox_t *mb = &tsc_f4_fake.can1.TX[2];
    ck_assert_uint_eq(mb->TIR, ((TSC_ROBOT_HEARTBEAT_ID + 3u) << 21) | TSC_F4_CAN_TIR_TXRQ);
    ck_assert_uint_eq(mb->TDTR, 8u);
    ck_assert_uint_eq(mb->TDLR, 0x04030201u);
    ck_assert_uint_eq(mb->TDHR, 0x08070605u);
    ck_assert_uint_eq(tsc_f4_fake.primask, 0u);
    tsc_can_frame_t ext = frame(0x1ABCDEu, 2u, 0xA0u);
    ext.flags = TSC_CAN_FLAG_EXT;
    ck_assert_int_eq(tsc_bxcan_send(&can, &ext), 0);
    ck_assert_uint_eq(mb->TIR, (0x1ABCDEu << 3) | TSC_F4_CAN_IR_IDE | TSC_F4_CAN_TIR_TXRQ);
    tsc_can_frame_t bad = frame(0x100u, 8u, 0u);
    bad.dlc = 9u;
    ck_assert_int_eq(tsc_bxcan_send(&can, &bad), TSC_PORT_EIO);
}
END_TEST

START_TEST(can_send_queues_in_order_while_mailboxes_are_busy)
{
    can_setup();
    tsc_f4_fake.can1.TSR = 0u; /* all three mailboxes pending */
    for (uint32_t i = 0u; i < TSC_BXCAN_TX_QUEUE; i++) {
        tsc_can_frame_t f = frame(0x400u + i, 1u, (uint8_t)i);
        ck_assert_int_eq(tsc_bxcan_send(&can, &f), 0);
    }
    tsc_can_frame_t extra = frame(0x7FFu, 0u, 0u);
    ck_assert_int_eq(tsc_bxcan_send(&can, &extra), TSC_PORT_EFULL);
    ck_assert_uint_eq(tsc_f4_fake.primask, 0u);
    /* Mailbox 1 completed without success, mailbox 0 with: one failure counted, both flags
     * written back to clear them, and the queue refills the free mailbox oldest first. */
    tsc_f4_fake.can1.TSR = TSC_F4_CAN_TSR_RQCP(0) | TSC_F4_CAN_TSR_TXOK(0) | TSC_F4_CAN_TSR_RQCP(1);
    tsc_bxcan_tx_isr();
    ck_assert_uint_eq(can.tx_failed, 1u);
    ck_assert_uint_eq(tsc_f4_fake.can1.TSR, TSC_F4_CAN_TSR_RQCP(0) | TSC_F4_CAN_TSR_RQCP(1));
    tsc_f4_fake.can1.TSR = TSC_F4_BIT(27) | (1u << TSC_F4_CAN_TSR_CODE_SHIFT); /* mailbox 1 empty */
    tsc_bxcan_tx_isr();
    /* The RAM copy keeps reporting mailbox 1 empty, so the handler fills it at most three times
     * (its bound): the last frame loaded is the third oldest. */
    ck_assert_uint_eq(tsc_f4_fake.can1.TX[1].TIR >> 21, 0x402u);
    ck_assert_uint_eq(can.tx_head - can.tx_tail, TSC_BXCAN_TX_QUEUE - 3u);
}
END_TEST

START_TEST(can_receive_moves_fifo_frames_to_the_queue)
{
    can_setup();
    tsc_f4_can_t *r = &tsc_f4_fake.can1;
    tsc_can_frame_t got;
    ck_assert_int_eq(tsc_bxcan_recv(&can, &got), 0);
    r->RX[0].RIR = (TSC_WAYPOINT_ID + 3u) << 21;
    r->RX[0].RDTR = 8u | (1u << 8);
    r->RX[0].RDLR = 0x44332211u;
    r->RX[0].RDHR = 0x88776655u;
    r->RF0R = 1u; /* one pending */
    tsc_bxcan_rx0_isr();
    ck_assert_uint_eq(r->RF0R, TSC_F4_CAN_RFR_RFOM); /* released */
    ck_assert_int_eq(tsc_bxcan_recv(&can, &got), 1);
    ck_assert_uint_eq(got.id, TSC_WAYPOINT_ID + 3u);
    ck_assert_uint_eq(got.flags, 0u);
    ck_assert_uint_eq(got.dlc, 8u);
    ck_assert_uint_eq(got.data[0], 0x11u);
    ck_assert_uint_eq(got.data[7], 0x88u);
    ck_assert_int_eq(tsc_bxcan_recv(&can, &got), 0);

    r->RX[0].RIR = (0x1ABCDEu << 3) | TSC_F4_CAN_IR_IDE | TSC_F4_CAN_IR_RTR;
    r->RX[0].RDTR = 15u; /* a DLC above 8 means 8 data bytes */
    r->RF0R = 1u | TSC_F4_CAN_RFR_FOVR;
    tsc_bxcan_rx0_isr();
    ck_assert_int_eq(tsc_bxcan_recv(&can, &got), 1);
    ck_assert_uint_eq(got.id, 0x1ABCDEu);
    ck_assert_uint_eq(got.flags, TSC_CAN_FLAG_EXT | TSC_CAN_FLAG_RTR);
    ck_assert_uint_eq(got.dlc, 8u);
    ck_assert_uint_eq(can.rx_overruns, 0u); /* the release write cleared the copy's FOVR */
}
END_TEST

START_TEST(can_receive_counts_a_full_queue_and_wraps)
{
    can_setup();
    tsc_f4_can_t *r = &tsc_f4_fake.can1;
    tsc_can_frame_t got;
    for (uint32_t round = 0u; round < 3u; round++) {
        for (uint32_t i = 0u; i < TSC_BXCAN_RX_QUEUE + 1u; i++) {
            r->RX[0].RIR = (0x100u + i) << 21;
            r->RX[0].RDTR = 0u;
            r->RF0R = 1u;
            tsc_bxcan_rx0_isr();
        }
        ck_assert_uint_eq(can.rx_dropped, round + 1u);
        for (uint32_t i = 0u; i < TSC_BXCAN_RX_QUEUE; i++) {
            ck_assert_int_eq(tsc_bxcan_recv(&can, &got), 1);
            ck_assert_uint_eq(got.id, 0x100u + i);
        }
        ck_assert_int_eq(tsc_bxcan_recv(&can, &got), 0);
    }
    r->RF0R = TSC_F4_CAN_RFR_FOVR; /* the FIFO itself overran */
    tsc_bxcan_rx0_isr();
    ck_assert_uint_eq(can.rx_overruns, 1u);
}
END_TEST

START_TEST(can_health_reads_esr_and_counts_bus_off)
{
    can_setup();
    tsc_f4_can_t *r = &tsc_f4_fake.can1;
    tsc_health_t h;
    memset(&h, 0, sizeof h);
    tsc_bxcan_health(&can, &h);
    ck_assert_uint_eq(h.can_state, TSC_WIRE_CAN_STATE_ERROR_ACTIVE);
    r->ESR = (100u << 16) | (3u << 24) | TSC_F4_CAN_ESR_EWGF;
    tsc_bxcan_health(&can, &h);
    ck_assert_uint_eq(h.can_tx_errors, 100u);
    ck_assert_uint_eq(h.can_rx_errors, 3u);
    ck_assert_uint_eq(h.can_state, TSC_WIRE_CAN_STATE_ERROR_WARNING);
    r->ESR = (130u << 16) | TSC_F4_CAN_ESR_EWGF | TSC_F4_CAN_ESR_EPVF;
    tsc_bxcan_health(&can, &h);
    ck_assert_uint_eq(h.can_state, TSC_WIRE_CAN_STATE_ERROR_PASSIVE);
    r->ESR = (8u << 16) | TSC_F4_CAN_ESR_EWGF | TSC_F4_CAN_ESR_EPVF | TSC_F4_CAN_ESR_BOFF;
    tsc_bxcan_sce_isr();
    ck_assert_uint_eq(r->MSR, TSC_F4_CAN_MSR_ERRI); /* interrupt flag cleared by writing 1 */
    tsc_bxcan_health(&can, &h);
    ck_assert_uint_eq(h.can_state, TSC_WIRE_CAN_STATE_BUS_OFF);
    ck_assert_uint_eq(h.can_tx_errors, 255u); /* TEC is above 255 in bus-off */
    ck_assert_uint_eq(h.bus_off_count, 1u);
    r->ESR = 0u; /* recovered (ABOM): counters reset, the count stays */
    tsc_bxcan_sce_isr();
    tsc_bxcan_health(&can, &h);
    ck_assert_uint_eq(h.can_state, TSC_WIRE_CAN_STATE_ERROR_ACTIVE);
    ck_assert_uint_eq(h.bus_off_count, 1u);
}
END_TEST

/* ---- USART ------------------------------------------------------------------------------- */

static void uart_setup(void)
{
    reset_fake();
    tsc_usart_init(&uart);
}

static void rx_byte(uint32_t sr, uint8_t b)
{
    tsc_f4_fake.usart2.SR = sr;
    tsc_f4_fake.usart2.DR = b;
    tsc_usart_isr();
}

START_TEST(usart_init_is_115200_8n1_on_pa2_pa3)
{
    uart_setup();
    const tsc_f4_usart_t *u = &tsc_f4_fake.usart2;
    ck_assert_uint_eq(u->BRR, 365u); /* 42 MHz / 115200 = 364.58: mantissa 22, fraction 13 */
    ck_assert_uint_eq(u->CR1, TSC_F4_USART_CR1_UE | TSC_F4_USART_CR1_TE | TSC_F4_USART_CR1_RE |
                                  TSC_F4_USART_CR1_RXNEIE); /* M = 0, PCE = 0: 8 bits, no parity */
    ck_assert_uint_eq(u->CR2, 0u); /* one stop bit */
    ck_assert_uint_eq(u->CR3, 0u); /* no flow control */
    const tsc_f4_gpio_t *a = &tsc_f4_fake.gpioa;
    ck_assert_uint_eq((a->MODER >> 4) & 0xFu, 0xAu);
    ck_assert_uint_eq((a->AFR[0] >> 8) & 0xFFu, 0x77u); /* AF7: USART2 */
    ck_assert(irq_enabled_last(TSC_F4_IRQ_USART2, 1u));
    ck_assert_uint_ne(tsc_f4_fake.rcc.APB1ENR & TSC_F4_RCC_APB1ENR_USART2EN, 0u);
}
END_TEST

START_TEST(usart_receive_keeps_good_bytes_in_order)
{
    uart_setup();
    uint8_t buf[TSC_USART_RX_RING];
    ck_assert_int_eq(tsc_usart_read(&uart, buf, sizeof buf), 0);
    rx_byte(TSC_F4_USART_SR_RXNE, 0xAAu);
    rx_byte(TSC_F4_USART_SR_RXNE | TSC_F4_USART_SR_FE, 0x00u);   /* framing error: dropped */
    rx_byte(TSC_F4_USART_SR_RXNE | TSC_F4_USART_SR_NF, 0x01u);   /* noise: dropped */
    rx_byte(TSC_F4_USART_SR_RXNE | TSC_F4_USART_SR_ORE, 0x55u);  /* kept, overrun counted */
    rx_byte(TSC_F4_USART_SR_ORE, 0x99u);                         /* overrun alone: nothing new */
    ck_assert_uint_eq(uart.rx_errors, 2u);
    ck_assert_uint_eq(uart.rx_overruns, 2u);
    ck_assert_int_eq(tsc_usart_read(&uart, buf, 1u), 1);
    ck_assert_uint_eq(buf[0], 0xAAu);
    ck_assert_int_eq(tsc_usart_read(&uart, buf, sizeof buf), 1);
    ck_assert_uint_eq(buf[0], 0x55u);
}
END_TEST

START_TEST(usart_receive_wraps_and_counts_a_full_ring)
{
    uart_setup();
    static uint8_t buf[TSC_USART_RX_RING];
    unsigned next_in = 0u, next_out = 0u;
    for (unsigned round = 0u; round < 5u; round++) {
        for (unsigned i = 0u; i < 300u; i++) {
            rx_byte(TSC_F4_USART_SR_RXNE, (uint8_t)(next_in++ * 7u));
        }
        int n = tsc_usart_read(&uart, buf, sizeof buf);
        ck_assert_int_eq(n, 300);
        for (int i = 0; i < n; i++) {
            ck_assert_uint_eq(buf[i], (uint8_t)(next_out++ * 7u));
        }
    }
    for (unsigned i = 0u; i < TSC_USART_RX_RING + 3u; i++) {
        rx_byte(TSC_F4_USART_SR_RXNE, (uint8_t)i);
    }
    ck_assert_uint_eq(uart.rx_dropped, 3u);
    ck_assert_int_eq(tsc_usart_read(&uart, buf, sizeof buf), (int)TSC_USART_RX_RING);
    ck_assert_uint_eq(buf[TSC_USART_RX_RING - 1u], (uint8_t)(TSC_USART_RX_RING - 1u));
}
END_TEST

START_TEST(usart_transmit_drains_the_ring_on_txe)
{
    uart_setup();
    tsc_f4_usart_t *u = &tsc_f4_fake.usart2;
    uint8_t pkt[10] = {0xAA, 0x55, 0x06, 0x01, 0x04, 0x10, 0x00, 0x00, 0x00, 0x13};
    ck_assert_int_eq(tsc_usart_write(&uart, pkt, sizeof pkt), 10);
    ck_assert_uint_ne(u->CR1 & TSC_F4_USART_CR1_TXEIE, 0u);
    ck_assert_uint_eq(tsc_f4_fake.primask, 0u);
    for (unsigned i = 0u; i < sizeof pkt; i++) {
        u->SR = TSC_F4_USART_SR_TXE;
        tsc_usart_isr();
        ck_assert_uint_eq(u->DR, pkt[i]);
    }
    ck_assert_uint_ne(u->CR1 & TSC_F4_USART_CR1_TXEIE, 0u);
    tsc_usart_isr(); /* ring empty: the TXE interrupt is turned off */
    ck_assert_uint_eq(u->CR1 & TSC_F4_USART_CR1_TXEIE, 0u);
    ck_assert_uint_ne(u->CR1 & TSC_F4_USART_CR1_RXNEIE, 0u);
    uint8_t many[TSC_USART_TX_RING + 6u];
    memset(many, 0x5A, sizeof many);
    ck_assert_int_eq(tsc_usart_write(&uart, many, sizeof many), (int)TSC_USART_TX_RING);
    ck_assert_int_eq(tsc_usart_write(&uart, many, 1u), 0);
}
END_TEST

/* ---- loop timer ------------------------------------------------------------------------ */

START_TEST(loop_timer_turns_ticks_into_time_and_missed_steps)
{
    reset_fake();
    tsc_f4_systick_t *st = &tsc_f4_fake.systick;
    tsc_mcu_loop_timer_start(10000u);
    ck_assert_uint_eq(st->LOAD, 10000u * 21u - 1u); /* 21 MHz reference (HCLK / 8) */
    ck_assert_uint_eq(st->CTRL, TSC_F4_SYSTICK_CTRL_TICKINT | TSC_F4_SYSTICK_CTRL_ENABLE);
    ck_assert_uint_eq(tsc_f4_fake.shpr3 >> 24, 4u << 4);
    uint64_t now_us = 0u;
    tsc_mcu_loop_timer_isr();
    ck_assert_uint_eq(tsc_mcu_loop_timer_wait(&now_us), 0u);
    ck_assert_uint_eq(now_us, 10000u);
    for (int i = 0; i < 3; i++) {
        tsc_mcu_loop_timer_isr(); /* the step ran long: three ticks before the next wait */
    }
    ck_assert_uint_eq(tsc_mcu_loop_timer_wait(&now_us), 2u);
    ck_assert_uint_eq(now_us, 40000u);
    tsc_mcu_loop_timer_set_period(5000u);
    ck_assert_uint_eq(st->LOAD, 5000u * 21u - 1u);
    tsc_mcu_loop_timer_isr();
    ck_assert_uint_eq(tsc_mcu_loop_timer_wait(&now_us), 0u);
    ck_assert_uint_eq(now_us, 45000u);
    st->LOAD = 0u;
    tsc_mcu_loop_timer_set_period(5000u); /* unchanged: SysTick is left alone */
    ck_assert_uint_eq(st->LOAD, 0u);
    tsc_mcu_loop_timer_set_period(50u); /* below the node's range: clamped to 1 ms */
    ck_assert_uint_eq(st->LOAD, 1000u * 21u - 1u);
    tsc_mcu_loop_timer_isr();
    ck_assert_uint_eq(tsc_mcu_loop_timer_wait(&now_us), 0u);
    ck_assert_uint_eq(now_us, 46000u);
    tsc_mcu_loop_timer_set_period(500000u); /* above: clamped to 100 ms, still in 24 bits */
    ck_assert_uint_eq(st->LOAD, 100000u * 21u - 1u);
    ck_assert_uint_eq(tsc_f4_fake.primask, 0u);
}
END_TEST

int main(void)
{
    Suite *s = suite_create("mcu_drivers");
    TCase *tc_can = tcase_create("bxcan");
    tcase_add_test(tc_can, can_init_writes_timing_mode_pins_and_interrupts);
    tcase_add_test(tc_can, can_init_fails_without_initialisation_mode);
    tcase_add_test(tc_can, can_filters_pass_exactly_the_robot_ids);
    tcase_add_test(tc_can, can_send_loads_a_free_mailbox);
    tcase_add_test(tc_can, can_send_queues_in_order_while_mailboxes_are_busy);
    tcase_add_test(tc_can, can_receive_moves_fifo_frames_to_the_queue);
    tcase_add_test(tc_can, can_receive_counts_a_full_queue_and_wraps);
    tcase_add_test(tc_can, can_health_reads_esr_and_counts_bus_off);
    suite_add_tcase(s, tc_can);
    TCase *tc_usart = tcase_create("usart");
    tcase_add_test(tc_usart, usart_init_is_115200_8n1_on_pa2_pa3);
    tcase_add_test(tc_usart, usart_receive_keeps_good_bytes_in_order);
    tcase_add_test(tc_usart, usart_receive_wraps_and_counts_a_full_ring);
    tcase_add_test(tc_usart, usart_transmit_drains_the_ring_on_txe);
    suite_add_tcase(s, tc_usart);
    TCase *tc_timer = tcase_create("loop_timer");
    tcase_add_test(tc_timer, loop_timer_turns_ticks_into_time_and_missed_steps);
    suite_add_tcase(s, tc_timer);
    SRunner *sr = srunner_create(s);
    srunner_run_all(sr, CK_NORMAL);
    int failed = srunner_ntests_failed(sr);
    srunner_free(sr);
    return failed == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
