/*
 * can.c -- bxCAN1 driver (RM0090 section 32).
 */
#include "can.h"

#include <string.h>

#include "board_pins.h"
#include "eg_can.h"
#include "gpio.h"
#include "stm32f4_regs.h"
#include "sys.h"

static can_frame_t g_txq[CAN_TXQ_LEN];
static volatile uint16_t g_tx_head, g_tx_tail; /* head: main loop; tail: TX interrupt */
static can_frame_t g_rxq[CAN_RXQ_LEN];
static volatile uint16_t g_rx_head, g_rx_tail; /* head: RX interrupt; tail: main loop */
static can_stats_t g_stats;
static bool g_configured;

static bool wait_msr(uint32_t mask, uint32_t value, uint32_t us)
{
    const uint32_t deadline = sys_now_us() + us;
    while ((CAN1->MSR & mask) != value) {
        if (eg_time_reached(sys_now_us(), deadline)) {
            return false;
        }
    }
    return true;
}

bool can_init(uint32_t pclk_hz, uint8_t node)
{
    uint32_t btr;
    if (!can_btr(pclk_hz, CAN_BITRATE, &btr)) {
        return false;
    }
    RCC->AHB1ENR |= RCC_AHB1ENR_GPIOBEN;
    RCC->APB1ENR |= RCC_APB1ENR_CAN1EN;
    gpio_af(EG_PIN_CAN_RX, EG_AF_CAN, false, GPIO_PULL_UP);
    gpio_af(EG_PIN_CAN_TX, EG_AF_CAN, false, GPIO_PULL_NONE);

    /* Initialisation mode, out of sleep (RM0090 32.4.1). */
    CAN1->MCR = CAN_MCR_INRQ;
    if (!wait_msr(CAN_MSR_INAK | CAN_MSR_SLAK, CAN_MSR_INAK, 10000u)) {
        return false;
    }
    /* Automatic bus-off recovery; mailboxes sent in request order (TXFP) so that a
     * sample's QUAT_HAND, QUAT_FOREARM, TIME leave in that order; automatic retransmit. */
    CAN1->MCR = CAN_MCR_INRQ | CAN_MCR_ABOM | CAN_MCR_TXFP;
    CAN1->BTR = btr;

    /* Filter bank 0: 32-bit mask mode, FIFO 0, our COMMAND id only. */
    uint32_t fr1;
    uint32_t fr2;
    can_filter_exact(eg_can_id(EG_CAN_F_COMMAND, node), &fr1, &fr2);
    CAN1->FMR |= CAN_FMR_FINIT;
    CAN1->FA1R &= ~1u;
    CAN1->FM1R &= ~1u;  /* mask mode */
    CAN1->FS1R |= 1u;   /* 32-bit */
    CAN1->FFA1R &= ~1u; /* FIFO 0 */
    CAN1->FB[0].FR1 = fr1;
    CAN1->FB[0].FR2 = fr2;
    CAN1->FA1R |= 1u;
    CAN1->FMR &= ~CAN_FMR_FINIT;

    CAN1->IER = CAN_IER_TMEIE | CAN_IER_FMPIE0;
    nvic_enable(IRQ_CAN1_TX, 3u);
    nvic_enable(IRQ_CAN1_RX0, 3u);
    /* Normal mode: the controller waits for 11 recessive bits (an idle bus). */
    CAN1->MCR &= ~CAN_MCR_INRQ;
    g_configured = true;
    g_stats.started = wait_msr(CAN_MSR_INAK, 0u, 5000u);
    return g_stats.started;
}

/* Move queued frames into free mailboxes; interrupt context or interrupts disabled. */
static void tx_fill(void)
{
    while (g_tx_tail != g_tx_head) {
        const uint32_t tsr = CAN1->TSR;
        if ((tsr & CAN_TSR_TME_MASK) == 0u) {
            return;
        }
        const uint32_t box = (tsr >> 24) & 3u; /* CODE: the next empty mailbox */
        const can_frame_t *f = &g_txq[g_tx_tail & (CAN_TXQ_LEN - 1u)];
        uint32_t tir;
        uint32_t tdtr;
        uint32_t tdlr;
        uint32_t tdhr;
        can_pack(f, &tir, &tdtr, &tdlr, &tdhr);
        CAN1->TX[box].TDTR = tdtr;
        CAN1->TX[box].TDLR = tdlr;
        CAN1->TX[box].TDHR = tdhr;
        CAN1->TX[box].TIR = tir | CAN_TIR_TXRQ;
        g_tx_tail = (uint16_t)(g_tx_tail + 1u);
    }
}

void CAN1_TX_IRQHandler(void);
void CAN1_TX_IRQHandler(void)
{
    /* RQCP0/1/2 (bits 0, 8, 16) are rc_w1: acknowledge the completed mailboxes. */
    CAN1->TSR = CAN1->TSR & ((1u << 0) | (1u << 8) | (1u << 16));
    tx_fill();
}

void CAN1_RX0_IRQHandler(void);
void CAN1_RX0_IRQHandler(void)
{
    while ((CAN1->RF0R & CAN_RF0R_FMP0_MASK) != 0u) {
        can_frame_t f;
        const bool ok = can_unpack(CAN1->RX[0].RIR, CAN1->RX[0].RDTR, CAN1->RX[0].RDLR,
                                   CAN1->RX[0].RDHR, &f);
        CAN1->RF0R = CAN_RF0R_RFOM0; /* release the FIFO output mailbox */
        if (!ok) {
            continue;
        }
        if ((uint16_t)(g_rx_head - g_rx_tail) >= CAN_RXQ_LEN) {
            g_stats.rx_overruns++;
            continue;
        }
        g_rxq[g_rx_head & (CAN_RXQ_LEN - 1u)] = f;
        g_rx_head = (uint16_t)(g_rx_head + 1u);
        g_stats.rx_frames++;
    }
    if ((CAN1->RF0R & CAN_RF0R_FOVR0) != 0u) {
        CAN1->RF0R = CAN_RF0R_FOVR0;
        g_stats.rx_overruns++;
    }
}

bool can_send(void *ctx, uint16_t id, const uint8_t *data, uint8_t dlc)
{
    (void)ctx;
    /* Until the controller has synchronised to an idle bus (INAK still set) frames are
     * refused, and the core counts them as dropped. */
    g_stats.started = g_configured && (CAN1->MSR & CAN_MSR_INAK) == 0u;
    if (!g_stats.started || dlc > 8u ||
        (uint16_t)(g_tx_head - g_tx_tail) >= CAN_TXQ_LEN) {
        g_stats.tx_refused++;
        return false;
    }
    can_frame_t *f = &g_txq[g_tx_head & (CAN_TXQ_LEN - 1u)];
    f->id = id;
    f->dlc = dlc;
    memset(f->data, 0, sizeof f->data);
    memcpy(f->data, data, dlc);
    const uint32_t pm = irq_save();
    g_tx_head = (uint16_t)(g_tx_head + 1u);
    tx_fill();
    irq_restore(pm);
    g_stats.tx_frames++;
    return true;
}

bool can_recv(can_frame_t *f)
{
    if (g_rx_tail == g_rx_head) {
        return false;
    }
    *f = g_rxq[g_rx_tail & (CAN_RXQ_LEN - 1u)];
    g_rx_tail = (uint16_t)(g_rx_tail + 1u);
    return true;
}

bool can_rx_pending(void) { return g_rx_tail != g_rx_head; }

void can_stop(void)
{
    g_configured = false;
    CAN1->MCR |= CAN_MCR_INRQ;
    g_stats.started = false;
}

const can_stats_t *can_stats(void) { return &g_stats; }

eg_can_t can_port(void)
{
    eg_can_t c = {.ctx = 0, .send = can_send};
    return c;
}
