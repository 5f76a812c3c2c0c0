/*
 * test_stm32_logic.c -- host unit checks of the STM32F405 port's register-free logic:
 * bxCAN bit timing / filter / mailbox encodings, I2C and USART timing values, the byte
 * ring, and the flash record log on a RAM "sector" with NOR-flash rules. Built and run by
 * tests/firmware/test_stm32_logic.py (host gcc, ASan + UBSan).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "can.h"
#include "flash_log.h"
#include "i2c.h"
#include "ring.h"
#include "usart.h"

#include "check.h"

/* ---- bxCAN ---- */

static void btr_fields(uint32_t btr, uint32_t *brp, uint32_t *ts1, uint32_t *ts2, uint32_t *sjw)
{
    *brp = (btr & 0x3FFu) + 1u;
    *ts1 = ((btr >> 16) & 0xFu) + 1u;
    *ts2 = ((btr >> 20) & 0x7u) + 1u;
    *sjw = ((btr >> 24) & 0x3u) + 1u;
}

static void test_can_btr(void)
{
    uint32_t btr = 0;
    /* 42 MHz APB1, 500 kbit/s: 84 clocks per bit = 6 x 14 tq, sample point 12/14. */
    CHECK(can_btr(42000000u, 500000u, &btr));
    CHECK(btr == ((1u << 24) | (1u << 20) | (10u << 16) | 5u)); /* SJW 2 = TS2 */
    /* ISO 11898-1: min(2 / (20 * 14), 2 / (2 * (13 * 14 - 2))) = 0.556 % */
    CHECK(can_tolerance_ppm(btr) == 5555u);
    static const uint32_t pclks[] = {16000000u, 42000000u, 36000000u, 48000000u};
    static const uint32_t rates[] = {125000u, 250000u, 500000u, 1000000u};
    for (size_t i = 0; i < 4; i++) {
        for (size_t j = 0; j < 4; j++) {
            const bool found = can_btr(pclks[i], rates[j], &btr);
            CHECK(found); /* every common APB1 clock has a timing for these rates */
            if (!found) {
                continue;
            }
            uint32_t brp, ts1, ts2, sjw;
            btr_fields(btr, &brp, &ts1, &ts2, &sjw);
            const uint32_t tq = 1u + ts1 + ts2;
            CHECK(tq >= 8u && tq <= 25u);
            CHECK(pclks[i] / (brp * tq) == rates[j] && pclks[i] % (brp * tq) == 0u);
            const uint32_t sp = 1000u * (1u + ts1) / tq; /* per mille */
            CHECK(sp >= 800u && sp <= 900u);
            CHECK(sjw == (ts2 < 4u ? ts2 : 4u) && ts2 >= 1u && ts2 <= 8u && ts1 <= 16u);
            /* a crystal's tolerance is always met; HSI's +-1 % never at these sample points */
            CHECK(can_tolerance_ppm(btr) >= CAN_TOLERANCE_HSE_PPM);
            CHECK(can_timing_ok(pclks[i], rates[j], CAN_TOLERANCE_HSE_PPM));
            CHECK(!can_timing_ok(pclks[i], rates[j], CAN_TOLERANCE_HSI_PPM));
        }
    }
    CHECK(!can_btr(42000000u, 0u, &btr));
    CHECK(!can_btr(42000000u, 333333u, &btr)); /* no exact division */
}

static void test_can_frames(void)
{
    uint32_t fr1, fr2;
    can_filter_exact(0x081u, &fr1, &fr2);
    CHECK(fr1 == (0x081u << 21));
    CHECK(fr2 == ((0x7FFu << 21) | 6u));
    /* The filter passes exactly that id as a standard data frame. */
    for (uint32_t id = 0; id < 0x800u; id++) {
        const uint32_t rir = id << 21;
        CHECK(((rir ^ fr1) & fr2) == 0u ? id == 0x081u : id != 0x081u);
    }
    CHECK((((0x081u << 21) | 2u) ^ fr1) & fr2); /* remote frame rejected */

    can_frame_t f = {.id = 0x1FFu, .dlc = 8, .data = {1, 2, 3, 4, 5, 6, 7, 0xFF}};
    uint32_t tir, tdtr, tdlr, tdhr;
    can_pack(&f, &tir, &tdtr, &tdlr, &tdhr);
    CHECK(tir == (0x1FFu << 21) && tdtr == 8u && tdlr == 0x04030201u && tdhr == 0xFF070605u);
    can_frame_t g;
    CHECK(can_unpack(tir, tdtr, tdlr, tdhr, &g));
    CHECK(g.id == f.id && g.dlc == f.dlc && memcmp(g.data, f.data, 8) == 0);
    CHECK(!can_unpack(tir | 4u, tdtr, tdlr, tdhr, &g)); /* extended */
    CHECK(!can_unpack(tir | 2u, tdtr, tdlr, tdhr, &g)); /* remote */
    CHECK(can_unpack(tir, 15u, tdlr, tdhr, &g) && g.dlc == 8u);
}

/* ---- I2C, USART ---- */

static void test_timing(void)
{
    i2c_timing_t t = i2c_timing(42000000u, 400000u);
    CHECK(t.cr2_freq == 42u && t.ccr == (I2C_CCR_FS | 35u) && t.trise == 13u);
    t = i2c_timing(16000000u, 400000u); /* HSI fallback: never faster than 400 kHz */
    CHECK((t.ccr & 0xFFFu) == 14u && 16000000u / (3u * 14u) <= 400000u && t.trise == 5u);
    t = i2c_timing(42000000u, 100000u);
    CHECK(t.ccr == 210u && t.trise == 43u);
    /* 84 MHz APB2 at 921600 baud: BRR 91 = 5 + 11/16, 0.16 % fast. */
    CHECK(usart_brr(84000000u, 921600u) == 91u);
    const double err = (84e6 / 91.0 - 921600.0) / 921600.0;
    CHECK(err > 0.0 && err < 0.002);
    CHECK(usart_brr(16000000u, 115200u) == 139u);
}

/* ---- ring ---- */

static void test_ring(void)
{
    uint8_t buf[8];
    ring_t r;
    ring_init(&r, buf, 8u);
    r.head = r.tail = 65530u; /* across the 16-bit wrap */
    uint8_t b = 0;
    CHECK(!ring_get(&r, &b));
    for (uint8_t i = 0; i < 8u; i++) {
        CHECK(ring_put(&r, i));
    }
    CHECK(!ring_put(&r, 99u) && ring_free(&r) == 0u && ring_used(&r) == 8u);
    for (uint8_t i = 0; i < 8u; i++) {
        CHECK(ring_get(&r, &b) && b == i);
    }
    CHECK(ring_used(&r) == 0u && ring_free(&r) == 8u);
}

/* ---- flash log on a RAM sector with NOR rules ---- */

typedef struct {
    uint8_t mem[1024];
    int fail_program_after; /* -1: never */
    int programs, erases;
    int stop_after_words;   /* simulate a power loss: program only this many more words */
} nor_t;

static bool nor_program(void *ctx, uint32_t off, const uint32_t *w, size_t n)
{
    nor_t *f = ctx;
    CHECK(off % 4u == 0u && off + 4u * n <= sizeof f->mem);
    if (f->fail_program_after >= 0 && f->programs >= f->fail_program_after) {
        return false;
    }
    f->programs++;
    for (size_t i = 0; i < n; i++) {
        if (f->stop_after_words == 0) {
            return true; /* "power lost": nothing more reaches the flash */
        }
        if (f->stop_after_words > 0) {
            f->stop_after_words--;
        }
        uint32_t cur;
        memcpy(&cur, &f->mem[off + 4u * i], 4);
        CHECK((cur & w[i]) == w[i] || cur == 0xFFFFFFFFu); /* only 1 -> 0 */
        cur &= w[i];
        memcpy(&f->mem[off + 4u * i], &cur, 4);
    }
    return true;
}

static bool nor_erase(void *ctx)
{
    nor_t *f = ctx;
    f->erases++;
    memset(f->mem, 0xFF, sizeof f->mem);
    return true;
}

static void nor_log(nor_t *f, flash_log_t *log)
{
    memset(f, 0, sizeof *f);
    memset(f->mem, 0xFF, sizeof f->mem);
    f->fail_program_after = -1;
    f->stop_after_words = -1;
    *log = (flash_log_t){.base = f->mem, .size = sizeof f->mem, .program = nor_program,
                         .erase = nor_erase, .ctx = f};
}

static void record(uint8_t *r, uint8_t tag)
{
    for (unsigned i = 0; i < FLASH_LOG_PAYLOAD; i++) {
        r[i] = (uint8_t)(tag + i);
    }
}

static void test_flash_log(void)
{
    static nor_t f;
    flash_log_t log;
    nor_log(&f, &log);
    uint8_t r[FLASH_LOG_PAYLOAD], out[64];
    CHECK(flash_log_load(&log, 0, out, sizeof out) == 0u);
    CHECK(flash_log_load(&log, 1, out, sizeof out) == 0u);

    record(r, 10);
    CHECK(flash_log_save(&log, 0, r, sizeof r));
    CHECK(flash_log_load(&log, 0, out, sizeof out) == sizeof r && memcmp(out, r, sizeof r) == 0);
    CHECK(flash_log_load(&log, 1, out, sizeof out) == 0u);
    record(r, 20);
    CHECK(flash_log_save(&log, 1, r, sizeof r));
    record(r, 30);
    CHECK(flash_log_save(&log, 0, r, sizeof r)); /* newer hand record wins */
    CHECK(flash_log_load(&log, 0, out, sizeof out) == 30u && out[0] == 30u);
    CHECK(flash_log_load(&log, 1, out, sizeof out) == 30u && out[0] == 20u);
    CHECK(flash_log_load(&log, 0, out, 5) == 5u && out[0] == 30u); /* cap respected */

    /* Refusals. */
    CHECK(!flash_log_save(&log, 2, r, sizeof r));
    CHECK(!flash_log_save(&log, 0, r, FLASH_LOG_PAYLOAD + 1u));
    CHECK(flash_log_load(&log, 2, out, sizeof out) == 0u);

    /* A short record. */
    CHECK(flash_log_save(&log, 1, r, 3u));
    CHECK(flash_log_load(&log, 1, out, sizeof out) == 3u && out[0] == 30u);
    record(r, 20);
    CHECK(flash_log_save(&log, 1, r, sizeof r));

    /* Torn write (power lost after 5 of 8 words): ignored, the older record stays, and
     * the next save goes after the torn entry (it cannot be reprogrammed). */
    f.stop_after_words = 5;
    record(r, 40);
    (void)flash_log_save(&log, 0, r, sizeof r);
    f.stop_after_words = -1;
    CHECK(flash_log_load(&log, 0, out, sizeof out) == 30u && out[0] == 30u);
    record(r, 50);
    CHECK(flash_log_save(&log, 0, r, sizeof r));
    CHECK(flash_log_load(&log, 0, out, sizeof out) == 30u && out[0] == 50u);

    /* Fill the sector: the erase keeps the other slot's newest record. */
    const int erases0 = f.erases;
    for (int i = 0; i < 100; i++) {
        record(r, (uint8_t)(60 + i));
        CHECK(flash_log_save(&log, 0, r, sizeof r));
        CHECK(flash_log_load(&log, 0, out, sizeof out) == 30u && out[0] == (uint8_t)(60 + i));
        CHECK(flash_log_load(&log, 1, out, sizeof out) == 30u && out[0] == 20u);
    }
    CHECK(f.erases > erases0 && (uint32_t)f.erases == log.erases);

    /* A failing program is reported. */
    f.fail_program_after = f.programs;
    CHECK(!flash_log_save(&log, 1, r, sizeof r));
    f.fail_program_after = -1;

    /* Random model check. */
    nor_log(&f, &log);
    uint8_t model[2][FLASH_LOG_PAYLOAD];
    size_t model_len[2] = {0, 0};
    srand(1);
    for (int i = 0; i < 5000; i++) {
        const uint8_t slot = (uint8_t)(rand() & 1);
        const size_t len = 1u + (size_t)(rand() % (int)FLASH_LOG_PAYLOAD);
        for (size_t k = 0; k < len; k++) {
            r[k] = (uint8_t)rand();
        }
        CHECK(flash_log_save(&log, slot, r, len));
        memcpy(model[slot], r, len);
        model_len[slot] = len;
        for (uint8_t s = 0; s < 2; s++) {
            const size_t n = flash_log_load(&log, s, out, sizeof out);
            CHECK(n == model_len[s] && memcmp(out, model[s], n) == 0);
        }
    }
    CHECK(f.erases > 100);
}

int main(void)
{
    test_can_btr();
    test_can_frames();
    test_timing();
    test_ring();
    test_flash_log();
    printf("%d checks, %d failures\n", g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}
