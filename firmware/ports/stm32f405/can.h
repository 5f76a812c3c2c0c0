/*
 * can.h -- bxCAN1 (RM0090 section 32) behind eg_can_t: classic CAN 2.0A, 500 kbit/s, one
 * acceptance filter for the glove's COMMAND id (SPEC 7.1: 0x080 + node), a software
 * transmit queue in front of the three mailboxes (a command answer can be a dozen
 * frames), and a receive queue filled by the FIFO 0 interrupt.
 */
#ifndef STM32_CAN_H
#define STM32_CAN_H

#include <stdbool.h>
#include <stdint.h>

#include "eg_port.h"

#define CAN_BITRATE 500000u
#define CAN_TXQ_LEN 16u /* power of two */
#define CAN_RXQ_LEN 8u  /* power of two */

typedef struct {
    uint16_t id;
    uint8_t dlc;
    uint8_t data[8];
} can_frame_t;

/* ---- pure helpers (also built for the host by tests/firmware) ---- */

/* CAN_BTR for `bitrate` from `pclk_hz`: the largest number of time quanta (8..25) that
 * divides the bit exactly with a valid prescaler and segments, sample point as close to
 * 87.5 % as the segment limits allow (CiA 301), SJW min(4, TS2) tq. False if none fits. */
bool can_btr(uint32_t pclk_hz, uint32_t bitrate, uint32_t *btr);
/* The oscillator tolerance (ppm, each node) that bit timing `btr` survives (ISO 11898-1). */
uint32_t can_tolerance_ppm(uint32_t btr);
/* Oscillator tolerances of the clock sources: HSE, a crystal (typ. +-50 ppm, with ageing
 * and load taken as 100 ppm); HSI, the STM32F405 datasheet's ACC_HSI, +-1 % at 25 C
 * (-8 %..+4.5 % over temperature): more than any 500 kbit/s timing tolerates. */
#define CAN_TOLERANCE_HSE_PPM 100u
#define CAN_TOLERANCE_HSI_PPM 10000u
/* True if CAN at `bitrate` from `pclk_hz` has a timing that tolerates a clock of
 * `tolerance_ppm`: without one the glove runs without CAN rather than disturb the bus. */
bool can_timing_ok(uint32_t pclk_hz, uint32_t bitrate, uint32_t tolerance_ppm);
/* Filter bank registers, 32-bit identifier-mask mode, for standard data frames with
 * exactly this id. */
void can_filter_exact(uint16_t id, uint32_t *fr1, uint32_t *fr2);
/* Mailbox words for a standard data frame, and back. */
void can_pack(const can_frame_t *f, uint32_t *tir, uint32_t *tdtr, uint32_t *tdlr, uint32_t *tdhr);
bool can_unpack(uint32_t rir, uint32_t rdtr, uint32_t rdlr, uint32_t rdhr, can_frame_t *f);

/* ---- driver ---- */
typedef struct {
    uint32_t tx_frames, tx_refused, rx_frames, rx_overruns;
    bool started; /* left initialisation mode (the controller saw an idle bus) */
} can_stats_t;

/* Configure CAN1 on PB8/PB9 and accept COMMAND frames for `node`. Returns false if the
 * controller did not synchronise to the bus within a few ms (no transceiver, no bus);
 * it then keeps trying in hardware and frames are refused until it does. */
bool can_init(uint32_t pclk_hz, uint8_t node);
/* eg_can_t.send */
bool can_send(void *ctx, uint16_t id, const uint8_t *data, uint8_t dlc);
bool can_recv(can_frame_t *f);
bool can_rx_pending(void);
/* Leave the bus (initialisation mode): its clock no longer allows a bit timing in spec.
 * can_send refuses from then on. */
void can_stop(void);
const can_stats_t *can_stats(void);
eg_can_t can_port(void);

#endif /* STM32_CAN_H */
