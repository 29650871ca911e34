/* bxCAN driver (see tsc_bxcan.h). Register facts: RM0090 chapter 32 (bxCAN). */
#include "port/mcu/tsc_bxcan.h"

#include <stdbool.h>
#include <stddef.h>

#include "core/tsc_node.h"
#include "port/mcu/tsc_f4_regs.h"
#include "port/mcu/tsc_mcu_clock.h"
#include "port/mcu/tsc_mcu_cpu.h"
#include "port/tsc_port.h"
#include "tsc_proto.h"

#define CAN_RX_PIN 0u  /* PD0 */
#define CAN_TX_PIN 1u  /* PD1 */
#define BIT_PRESCALER 6u
#define BIT_TS1 11u
#define BIT_TS2 2u
#define BIT_SJW 1u
#define MODE_POLLS 100000u  /* init mode within 11 recessive bits: 22 us at 500 kbit/s */
#define MAILBOXES 3u
#define FILTER_IDS 7u
#define FILTER_BANKS 2u      /* identifier list: four 16-bit ids per bank */
#define RANGE_BANKS 3u       /* mask mode: two 16-bit id/mask pairs per bank, after the list */
/* One message from every node: every message id is a multiple of 128 plus the node id, so
 * id bits 10..7 name the message; RTR and IDE must be 0 (standard data frames). */
#define RANGE_MASK16 (TSC_F4_CAN_FILTER16_STD(0x780u) | 0x18u)

typedef char tsc_bxcan_timing_gives_bitrate[
    (TSC_MCU_APB1_HZ / (BIT_PRESCALER * (1u + BIT_TS1 + BIT_TS2)) == TSC_BXCAN_BITRATE) ? 1 : -1];
typedef char tsc_bxcan_rx_queue_pow2[((TSC_BXCAN_RX_QUEUE & (TSC_BXCAN_RX_QUEUE - 1u)) == 0u) ? 1 : -1];
typedef char tsc_bxcan_tx_queue_pow2[((TSC_BXCAN_TX_QUEUE & (TSC_BXCAN_TX_QUEUE - 1u)) == 0u) ? 1 : -1];
typedef char tsc_bxcan_tx_queue_holds_a_step[(TSC_BXCAN_TX_QUEUE >= TSC_NODE_TX_MAX) ? 1 : -1];

static tsc_bxcan_t *active;

static bool wait_msr(uint32_t mask, uint32_t value)
{
    for (uint32_t i = 0u; i < MODE_POLLS; i++) {
        if ((TSC_F4_CAN1->MSR & mask) == value) {
            return true;
        }
    }
    return false;
}

static void pins_init(void)
{
    tsc_f4_gpio_t *g = TSC_F4_GPIOD;
    TSC_F4_RCC->AHB1ENR |= TSC_F4_RCC_AHB1ENR_GPIODEN;
    for (uint32_t pin = CAN_RX_PIN; pin <= CAN_TX_PIN; pin++) {
        g->AFR[0] = (g->AFR[0] & ~(0xFu << (4u * pin))) | (TSC_F4_GPIO_AF9_CAN1_2 << (4u * pin));
        g->OSPEEDR = (g->OSPEEDR & ~(3u << (2u * pin))) | (TSC_F4_GPIO_SPEED_HIGH << (2u * pin));
        g->MODER = (g->MODER & ~(3u << (2u * pin))) | (TSC_F4_GPIO_MODE_AF << (2u * pin));
    }
    /* A pull-up on RX reads an unconnected transceiver as an idle (recessive) bus. */
    g->PUPDR = (g->PUPDR & ~(3u << (2u * CAN_RX_PIN))) | (TSC_F4_GPIO_PULL_UP << (2u * CAN_RX_PIN));
}

/* The frames a robot receives, as in port/linux/tsc_can_linux.c. */
static void filter_ids(uint8_t node_id, uint32_t *ids)
{
    ids[0] = TSC_ESTOP_ID;
    ids[1] = TSC_HOST_HEARTBEAT_ID;
    ids[2] = TSC_POSE_FIX_ID + node_id;
    ids[3] = TSC_WAYPOINT_ID + node_id;
    ids[4] = TSC_CONFIG_ID + node_id;
    ids[5] = TSC_CONFIG_ID + TSC_NODE_BROADCAST;
    ids[6] = TSC_ROBOT_HEARTBEAT_ID + node_id;  /* another robot with this id: see the MCU main */
}

/* From every node: the peers' telemetry the safety filter needs (core/tsc_peers.h), and the
 * authenticators, challenges and sync answers (tsc_sec.h). */
static const uint32_t ranges[RANGE_BANKS * 2u] = {TSC_POSE_ID, TSC_STATUS_ID,         TSC_ROBOT_HEARTBEAT_ID,
                                                  TSC_AUTH_ID, TSC_AUTH_CHALLENGE_ID, TSC_AUTH_SYNC_ID};
typedef char tsc_bxcan_ranges_are_messages[((TSC_POSE_ID | TSC_STATUS_ID | TSC_ROBOT_HEARTBEAT_ID | TSC_AUTH_ID |
                                             TSC_AUTH_CHALLENGE_ID | TSC_AUTH_SYNC_ID) & 0x7Fu) == 0u ? 1 : -1];

static void filters_init(uint8_t node_id)
{
    tsc_f4_can_t *can = TSC_F4_CAN1;
    uint32_t ids[FILTER_BANKS * 4u];
    filter_ids(node_id, ids);
    for (size_t i = FILTER_IDS; i < FILTER_BANKS * 4u; i++) {
        ids[i] = ids[0];  /* unused slots repeat an id: list mode has no "empty" entry */
    }
    const uint32_t list = (1u << FILTER_BANKS) - 1u;
    const uint32_t banks = (1u << (FILTER_BANKS + RANGE_BANKS)) - 1u;
    can->FMR |= TSC_F4_CAN_FMR_FINIT;
    can->FA1R &= ~banks;
    can->FM1R = (can->FM1R & ~banks) | list; /* identifier list, then mask mode */
    can->FS1R &= ~banks;  /* 16-bit scale */
    can->FFA1R &= ~banks; /* FIFO 0 */
    for (uint32_t b = 0u; b < FILTER_BANKS; b++) {
        const uint32_t *id = &ids[4u * b];
        can->FB[b].FR1 = TSC_F4_CAN_FILTER16_STD(id[0]) | (TSC_F4_CAN_FILTER16_STD(id[1]) << 16);
        can->FB[b].FR2 = TSC_F4_CAN_FILTER16_STD(id[2]) | (TSC_F4_CAN_FILTER16_STD(id[3]) << 16);
    }
    for (uint32_t b = 0u; b < RANGE_BANKS; b++) {
        can->FB[FILTER_BANKS + b].FR1 = TSC_F4_CAN_FILTER16_STD(ranges[2u * b]) | (RANGE_MASK16 << 16);
        can->FB[FILTER_BANKS + b].FR2 = TSC_F4_CAN_FILTER16_STD(ranges[2u * b + 1u]) | (RANGE_MASK16 << 16);
    }
    can->FA1R |= banks;
    can->FMR &= ~TSC_F4_CAN_FMR_FINIT;
}

int tsc_bxcan_init(tsc_bxcan_t *c, uint8_t node_id)
{
    c->rx_head = c->rx_tail = 0u;
    c->tx_head = c->tx_tail = 0u;
    c->bus_off_count = c->rx_overruns = c->rx_dropped = c->tx_failed = 0u;
    active = c;
    pins_init();
    TSC_F4_RCC->APB1ENR |= TSC_F4_RCC_APB1ENR_CAN1EN;
    tsc_f4_can_t *can = TSC_F4_CAN1;
    can->MCR = (can->MCR & ~TSC_F4_CAN_MCR_SLEEP) | TSC_F4_CAN_MCR_INRQ;
    if (!wait_msr(TSC_F4_CAN_MSR_INAK | TSC_F4_CAN_MSR_SLAK, TSC_F4_CAN_MSR_INAK)) {
        return TSC_BXCAN_EINIT;
    }
    can->MCR = TSC_F4_CAN_MCR_INRQ | TSC_F4_CAN_MCR_TXFP | TSC_F4_CAN_MCR_ABOM | TSC_F4_CAN_MCR_DBF;
    can->BTR = TSC_F4_CAN_BTR(BIT_PRESCALER, BIT_TS1, BIT_TS2, BIT_SJW);
    filters_init(node_id);
    can->IER = TSC_F4_CAN_IER_TMEIE | TSC_F4_CAN_IER_FMPIE0 | TSC_F4_CAN_IER_FOVIE0 | TSC_F4_CAN_IER_BOFIE |
               TSC_F4_CAN_IER_ERRIE;
    tsc_mcu_irq_enable(TSC_F4_IRQ_CAN1_RX0, TSC_MCU_PRIO_CAN_RX);
    tsc_mcu_irq_enable(TSC_F4_IRQ_CAN1_TX, TSC_MCU_PRIO_CAN_TX);
    tsc_mcu_irq_enable(TSC_F4_IRQ_CAN1_SCE, TSC_MCU_PRIO_CAN_TX);
    can->MCR &= ~TSC_F4_CAN_MCR_INRQ;
    return wait_msr(TSC_F4_CAN_MSR_INAK, 0u) ? TSC_BXCAN_OK : TSC_BXCAN_ENOBUS;
}

/* ---- receive ---------------------------------------------------------------------------- */

static void read_mailbox(const tsc_f4_can_rx_mailbox_t *mb, tsc_can_frame_t *f)
{
    uint32_t rir = mb->RIR;
    bool ext = (rir & TSC_F4_CAN_IR_IDE) != 0u;
    f->id = ext ? rir >> TSC_F4_CAN_IR_EXID_SHIFT : rir >> TSC_F4_CAN_IR_STID_SHIFT;
    f->flags = (uint8_t)((ext ? TSC_CAN_FLAG_EXT : 0u) | ((rir & TSC_F4_CAN_IR_RTR) ? TSC_CAN_FLAG_RTR : 0u));
    uint32_t dlc = mb->RDTR & TSC_F4_CAN_DTR_DLC_MASK;
    f->dlc = (uint8_t)(dlc > TSC_CAN_MAX_DLC ? TSC_CAN_MAX_DLC : dlc);
    uint32_t lo = mb->RDLR, hi = mb->RDHR;
    for (unsigned i = 0u; i < 4u; i++) {
        f->data[i] = (uint8_t)(lo >> (8u * i));
        f->data[4u + i] = (uint8_t)(hi >> (8u * i));
    }
}

void tsc_bxcan_rx0_isr(void)
{
    tsc_f4_can_t *can = TSC_F4_CAN1;
    tsc_bxcan_t *c = active;
    /* Bounded: the FIFO holds three frames. */
    for (unsigned n = 0u; n < 3u && (can->RF0R & TSC_F4_CAN_RFR_FMP_MASK) != 0u; n++) {
        if (c->rx_head - c->rx_tail < TSC_BXCAN_RX_QUEUE) {
            read_mailbox(&can->RX[0], &c->rx[c->rx_head & (TSC_BXCAN_RX_QUEUE - 1u)]);
            tsc_mcu_barrier();
            c->rx_head = c->rx_head + 1u;
        } else {
            c->rx_dropped = c->rx_dropped + 1u;
        }
        can->RF0R = TSC_F4_CAN_RFR_RFOM;
        for (unsigned i = 0u; i < 64u && (can->RF0R & TSC_F4_CAN_RFR_RFOM) != 0u; i++) {
        }
    }
    if (can->RF0R & TSC_F4_CAN_RFR_FOVR) {
        c->rx_overruns = c->rx_overruns + 1u;
        can->RF0R = TSC_F4_CAN_RFR_FOVR;
    }
}

int tsc_bxcan_recv(void *ctx, tsc_can_frame_t *f)
{
    tsc_bxcan_t *c = ctx;
    uint32_t tail = c->rx_tail;
    if (tail == c->rx_head) {
        return 0;
    }
    tsc_mcu_barrier();
    *f = c->rx[tail & (TSC_BXCAN_RX_QUEUE - 1u)];
    tsc_mcu_barrier();
    c->rx_tail = tail + 1u;
    return 1;
}

/* ---- transmit --------------------------------------------------------------------------- */

static void load_mailbox(tsc_f4_can_tx_mailbox_t *mb, const tsc_can_frame_t *f)
{
    bool ext = (f->flags & TSC_CAN_FLAG_EXT) != 0u;
    uint32_t lo = 0u, hi = 0u;
    for (unsigned i = 0u; i < 4u; i++) {
        lo |= (uint32_t)f->data[i] << (8u * i);
        hi |= (uint32_t)f->data[4u + i] << (8u * i);
    }
    mb->TDTR = f->dlc;
    mb->TDLR = lo;
    mb->TDHR = hi;
    mb->TIR = (ext ? (f->id << TSC_F4_CAN_IR_EXID_SHIFT) | TSC_F4_CAN_IR_IDE : f->id << TSC_F4_CAN_IR_STID_SHIFT) |
              ((f->flags & TSC_CAN_FLAG_RTR) ? TSC_F4_CAN_IR_RTR : 0u) | TSC_F4_CAN_TIR_TXRQ;
}

/* Moves queued frames into empty mailboxes. Call with interrupts masked or from the TX ISR. */
static void fill_mailboxes(tsc_bxcan_t *c)
{
    tsc_f4_can_t *can = TSC_F4_CAN1;
    for (unsigned n = 0u; n < MAILBOXES && c->tx_tail != c->tx_head; n++) {
        uint32_t tsr = can->TSR;
        if ((tsr & TSC_F4_CAN_TSR_TME_ANY) == 0u) {
            break;
        }
        uint32_t mb = (tsr >> TSC_F4_CAN_TSR_CODE_SHIFT) & 3u;
        load_mailbox(&can->TX[mb], &c->tx[c->tx_tail & (TSC_BXCAN_TX_QUEUE - 1u)]);
        c->tx_tail++;
    }
}

int tsc_bxcan_send(void *ctx, const tsc_can_frame_t *f)
{
    tsc_bxcan_t *c = ctx;
    if (f->dlc > TSC_CAN_MAX_DLC || (f->flags & TSC_CAN_FLAG_ERR) != 0u) {
        return TSC_PORT_EIO;
    }
    int rc = 0;
    uint32_t primask = tsc_mcu_irq_save();
    if (c->tx_head - c->tx_tail >= TSC_BXCAN_TX_QUEUE) {
        rc = TSC_PORT_EFULL;
    } else {
        c->tx[c->tx_head & (TSC_BXCAN_TX_QUEUE - 1u)] = *f;
        c->tx_head++;
        fill_mailboxes(c);
    }
    tsc_mcu_irq_restore(primask);
    return rc;
}

void tsc_bxcan_tx_isr(void)
{
    tsc_f4_can_t *can = TSC_F4_CAN1;
    tsc_bxcan_t *c = active;
    uint32_t tsr = can->TSR;
    uint32_t done = 0u;
    for (uint32_t mb = 0u; mb < MAILBOXES; mb++) {
        if (tsr & TSC_F4_CAN_TSR_RQCP(mb)) {
            done |= TSC_F4_CAN_TSR_RQCP(mb);
            c->tx_failed += (tsr & TSC_F4_CAN_TSR_TXOK(mb)) ? 0u : 1u;
        }
    }
    if (done != 0u) {
        can->TSR = done;  /* write-1-to-clear: also clears that mailbox's TXOK, ALST, TERR */
    }
    fill_mailboxes(c);
}

/* ---- errors ----------------------------------------------------------------------------- */

void tsc_bxcan_sce_isr(void)
{
    tsc_bxcan_t *c = active;
    /* Only bus-off raises this interrupt (BOFIE): one per entry into bus-off. */
    if (TSC_F4_CAN1->ESR & TSC_F4_CAN_ESR_BOFF) {
        c->bus_off_count = c->bus_off_count + 1u;
    }
    TSC_F4_CAN1->MSR = TSC_F4_CAN_MSR_ERRI;
}

void tsc_bxcan_health(void *ctx, tsc_health_t *h)
{
    const tsc_bxcan_t *c = ctx;
    uint32_t esr = TSC_F4_CAN1->ESR;
    bool bus_off = (esr & TSC_F4_CAN_ESR_BOFF) != 0u;
    h->can_tx_errors = (uint8_t)(bus_off ? 255u : TSC_F4_CAN_ESR_TEC(esr));  /* TEC > 255 in bus-off */
    h->can_rx_errors = (uint8_t)TSC_F4_CAN_ESR_REC(esr);
    h->can_state = bus_off ? TSC_WIRE_CAN_STATE_BUS_OFF
                   : (esr & TSC_F4_CAN_ESR_EPVF) ? TSC_WIRE_CAN_STATE_ERROR_PASSIVE
                   : (esr & TSC_F4_CAN_ESR_EWGF) ? TSC_WIRE_CAN_STATE_ERROR_WARNING
                                                 : TSC_WIRE_CAN_STATE_ERROR_ACTIVE;
    h->bus_off_count = c->bus_off_count;
    h->can_rx_overruns = c->rx_overruns + c->rx_dropped;
}
