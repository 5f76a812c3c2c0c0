/*
 * can_util.c -- bxCAN bit timing, filter and mailbox encodings (RM0090 sections 32.7.7,
 * 32.7.4, 32.9.3). Pure arithmetic, also built for the host by tests/firmware.
 */
#include "can.h"

bool can_btr(uint32_t pclk_hz, uint32_t bitrate, uint32_t *btr)
{
    if (bitrate == 0u) {
        return false;
    }
    for (uint32_t tq = 25u; tq >= 8u; tq--) {
        if (pclk_hz % (bitrate * tq) != 0u) {
            continue;
        }
        const uint32_t brp = pclk_hz / (bitrate * tq);
        if (brp < 1u || brp > 1024u) {
            continue;
        }
        /* tq = 1 (sync) + TS1 + TS2; sample point after sync + TS1. */
        uint32_t ts1 = (tq * 875u + 500u) / 1000u - 1u;
        uint32_t ts2 = tq - 1u - ts1;
        if (ts1 > 16u) {
            continue; /* too many quanta for BS1: try fewer */
        }
        if (ts2 < 1u) {
            ts2 = 1u;
            ts1 = tq - 2u;
        }
        if (ts2 > 8u || ts1 < 1u) {
            continue;
        }
        /* SJW as wide as allowed (<= 4 tq, RM0090 32.9.7; <= phase segment 2, ISO
         * 11898-1): resynchronisation is what absorbs the oscillators' tolerance. */
        const uint32_t sjw = ts2 < 4u ? ts2 : 4u;
        *btr = ((sjw - 1u) << 24) | ((ts2 - 1u) << 20) | ((ts1 - 1u) << 16) | (brp - 1u);
        return true;
    }
    return false;
}

uint32_t can_tolerance_ppm(uint32_t btr)
{
    /* ISO 11898-1 (Bosch AN "The configuration of the CAN bit timing", 1999): a node's
     * oscillator may deviate by df with
     *   df <= SJW / (2 * 10 * NBT)                 (resynchronisation every 10 bits)
     *   df <= min(PS1, PS2) / (2 * (13 * NBT - PS2)) (across 13 bits with a stuff error)
     * bxCAN's TS1 holds PROP_SEG + PHASE_SEG1; PS1 >= PS2 at our sample points, so the
     * minimum is PS2 = TS2. In ppm, rounded down. */
    const uint32_t ts1 = ((btr >> 16) & 0xFu) + 1u;
    const uint32_t ts2 = ((btr >> 20) & 0x7u) + 1u;
    const uint32_t sjw = ((btr >> 24) & 0x3u) + 1u;
    const uint32_t nbt = 1u + ts1 + ts2;
    const uint32_t ps = ts2 < ts1 ? ts2 : ts1;
    const uint64_t df1 = (uint64_t)sjw * 1000000u / (2u * 10u * nbt);
    const uint64_t df2 = (uint64_t)ps * 1000000u / (2u * (13u * nbt - ts2));
    return (uint32_t)(df1 < df2 ? df1 : df2);
}

bool can_timing_ok(uint32_t pclk_hz, uint32_t bitrate, uint32_t tolerance_ppm)
{
    uint32_t btr;
    return can_btr(pclk_hz, bitrate, &btr) && can_tolerance_ppm(btr) >= tolerance_ppm;
}

void can_filter_exact(uint16_t id, uint32_t *fr1, uint32_t *fr2)
{
    *fr1 = (uint32_t)(id & 0x7FFu) << 21;            /* STID, IDE = 0, RTR = 0 */
    *fr2 = (0x7FFu << 21) | (1u << 2) | (1u << 1);   /* compare STID, IDE and RTR */
}

void can_pack(const can_frame_t *f, uint32_t *tir, uint32_t *tdtr, uint32_t *tdlr, uint32_t *tdhr)
{
    const uint8_t *d = f->data;
    *tir = (uint32_t)(f->id & 0x7FFu) << 21;
    *tdtr = f->dlc & 0xFu;
    *tdlr = (uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) | ((uint32_t)d[3] << 24);
    *tdhr = (uint32_t)d[4] | ((uint32_t)d[5] << 8) | ((uint32_t)d[6] << 16) | ((uint32_t)d[7] << 24);
}

bool can_unpack(uint32_t rir, uint32_t rdtr, uint32_t rdlr, uint32_t rdhr, can_frame_t *f)
{
    if ((rir & ((1u << 2) | (1u << 1))) != 0u) {
        return false; /* extended id or remote frame: not ours */
    }
    f->id = (uint16_t)((rir >> 21) & 0x7FFu);
    f->dlc = (uint8_t)(rdtr & 0xFu);
    if (f->dlc > 8u) {
        f->dlc = 8u; /* DLC 9..15 mean 8 bytes in classic CAN */
    }
    for (unsigned i = 0; i < 4u; i++) {
        f->data[i] = (uint8_t)(rdlr >> (8u * i));
        f->data[4u + i] = (uint8_t)(rdhr >> (8u * i));
    }
    return true;
}
