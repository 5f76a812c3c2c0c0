/*
 * board_hw.c -- the real board: I2C1 = hand BNO055, I2C2 = forearm BNO055, bxCAN1 with
 * node id EG_STM32_CAN_NODE (0 = no CAN), offsets log in flash sector 11.
 */
#include "board.h"
#include "board_pins.h"
#include "can.h"
#include "eg_i2c_gap.h"
#include "flash_stm32.h"
#include "i2c.h"

#ifndef EG_STM32_CAN_NODE
#define EG_STM32_CAN_NODE 1u
#endif

static i2c_bus_t g_i2c[EG_SENSORS] = {
    [EG_SENSOR_HAND] = {.regs = I2C1, .rcc_bit = RCC_APB1ENR_I2C1EN,
                        .scl = EG_PIN_I2C_HAND_SCL, .sda = EG_PIN_I2C_HAND_SDA},
    [EG_SENSOR_FOREARM] = {.regs = I2C2, .rcc_bit = RCC_APB1ENR_I2C2EN,
                           .scl = EG_PIN_I2C_FOREARM_SCL, .sda = EG_PIN_I2C_FOREARM_SDA},
};
static eg_i2c_gap_t g_gap[EG_SENSORS];
static eg_clock_t g_clock;
static flash_log_t g_log;

static uint32_t clock_now(void *ctx)
{
    (void)ctx;
    return sys_now_us();
}

static bool can_allowed(const sys_clocks_t *clk)
{
    const uint32_t tolerance = clk->hse_ok ? CAN_TOLERANCE_HSE_PPM : CAN_TOLERANCE_HSI_PPM;
    return can_timing_ok(clk->apb1_hz, CAN_BITRATE, tolerance);
}

void board_setup(eg_glove_config_t *gc, const sys_clocks_t *clk)
{
    g_clock = (eg_clock_t){.ctx = 0, .now_us = clock_now};
    gc->clock = g_clock;
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        g_i2c[s].pclk_hz = clk->apb1_hz;
        i2c_init(&g_i2c[s]);
        /* i2c_write returns once its STOP is on the bus and the controller may START
         * again after t_BUF (1.3 us): the chip's 2 us between writes is kept on top. */
        eg_i2c_gap_init(&g_gap[s], i2c_bus(&g_i2c[s]), &g_clock);
        gc->bus[s] = eg_i2c_gap_bus(&g_gap[s]);
    }
    flash_stm32_log(&g_log);
    gc->storage = (eg_storage_t){.ctx = &g_log, .load = flash_log_load, .save = flash_log_save};
    gc->node_id = (uint8_t)EG_STM32_CAN_NODE;
    /* On HSI (the crystal failed) no bit timing tolerates its +-1 %: no CAN then, and
     * STATUS / IDENTIFY say why (clock_source). */
    if (!can_allowed(clk)) {
        gc->node_id = 0u;
    }
    if (gc->node_id != 0u) {
        (void)can_init(clk->apb1_hz, gc->node_id); /* no bus yet: frames are refused */
        gc->can = can_port();
    }
    gc->board_name = "stm32f405";
}

void board_poll(eg_glove_t *g)
{
    can_frame_t f;
    while (can_recv(&f)) {
        eg_glove_can_rx(g, f.id, f.data, f.dlc);
    }
}

bool board_pending(void) { return can_rx_pending(); }

void board_clock_changed(eg_glove_t *g, const sys_clocks_t *clk)
{
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        i2c_set_clock(&g_i2c[s], clk->apb1_hz);
    }
    if (g->cfg.node_id != 0u && !can_allowed(clk)) {
        /* What an HSI-only start does: no CAN, and IDENTIFY says node 0. */
        can_stop();
        g->cfg.node_id = 0u;
        g->cfg.can = (eg_can_t){0};
    }
}
