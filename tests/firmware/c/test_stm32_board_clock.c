/*
 * test_stm32_board_clock.c -- white-box check of what the STM32F405 board does when its
 * clocks change while running (board_hw.c board_clock_changed, after sys_clock_failed):
 * both I2C controllers are retimed for the new APB1 clock, and CAN stops, as an HSI-only
 * start refuses it, when no bit timing tolerates the clock now running. Fake registers
 * (EG_STM32_HOST_TEST); built and run by tests/firmware/test_stm32_logic.py.
 */
#include <stdio.h>
#include <string.h>

#include "board.h"
#include "can.h"
#include "flash_stm32.h"
#include "eg_proto.h"
#include "i2c.h"
#include "stm32f4_regs.h"

rcc_regs_t eg_test_rcc;
pwr_regs_t eg_test_pwr;
flash_regs_t eg_test_flash;
tim_regs_t eg_test_tim2;
systick_regs_t eg_test_systick;
volatile uint32_t eg_test_aircr;
i2c_regs_t eg_test_i2c1, eg_test_i2c2;
can_regs_t eg_test_can1;
void Default_Handler(void);
void Default_Handler(void) {}
/* Not part of this (board_setup's and board_poll's calls only): the flash driver, whose
 * barrier instructions are ARM's, and the glove core. */
void flash_stm32_log(flash_log_t *log) { (void)log; }
void eg_glove_can_rx(eg_glove_t *g, uint16_t id, const uint8_t *data, uint8_t dlc)
{
    (void)g, (void)id, (void)data, (void)dlc;
}

#include "check.h"

static void check_i2c_timed_for(const i2c_regs_t *r, uint32_t pclk_hz)
{
    const i2c_timing_t t = i2c_timing(pclk_hz, I2C_SPEED_HZ);
    CHECK(r->CR2 == t.cr2_freq);
    CHECK(r->CCR == t.ccr);
    CHECK(r->TRISE == t.trise);
    CHECK((r->CR1 & I2C_CR1_PE) != 0u);
}

static eg_glove_t glove_with_can(void)
{
    eg_glove_t g;
    memset(&g, 0, sizeof g);
    g.cfg.node_id = 1u;
    g.cfg.can = can_port();
    g.cfg.clock_source = EG_CLOCK_HSE;
    return g;
}

/* The crystal failed: 16 MHz everywhere, CAN off, node 0, the buses retimed. */
static void test_hse_failure_stops_can_and_retimes_i2c(void)
{
    eg_glove_t g = glove_with_can();
    const sys_clocks_t hsi = {16000000u, 16000000u, 16000000u, 16000000u, false,
                              EG_CLOCK_HSI_HSE_FAILED};
    board_clock_changed(&g, &hsi);
    check_i2c_timed_for(&eg_test_i2c1, 16000000u);
    check_i2c_timed_for(&eg_test_i2c2, 16000000u);
    CHECK((eg_test_can1.MCR & CAN_MCR_INRQ) != 0u); /* off the bus */
    CHECK(g.cfg.node_id == 0u);                     /* IDENTIFY says no CAN */
    CHECK(g.cfg.can.send == NULL);
    const uint8_t d[1] = {0};
    CHECK(!can_send(NULL, 0x123u, d, 1u));          /* the port refuses too */
}

/* A clock change that CAN tolerates (the crystal's clocks): CAN stays. */
static void test_clock_change_can_tolerates_keeps_can(void)
{
    memset(&eg_test_can1, 0, sizeof eg_test_can1);
    eg_glove_t g = glove_with_can();
    const sys_clocks_t hse = {168000000u, 42000000u, 84000000u, 84000000u, true, EG_CLOCK_HSE};
    board_clock_changed(&g, &hse);
    check_i2c_timed_for(&eg_test_i2c1, 42000000u);
    CHECK((eg_test_can1.MCR & CAN_MCR_INRQ) == 0u);
    CHECK(g.cfg.node_id == 1u);
    CHECK(g.cfg.can.send != NULL);
}

int main(void)
{
    test_clock_change_can_tolerates_keeps_can();
    test_hse_failure_stops_can_and_retimes_i2c();
    printf("%d checks, %d failures\n", g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}
