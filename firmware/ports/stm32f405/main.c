/*
 * main.c -- the ergoglove firmware on an STM32F405: the core (firmware/core) with this
 * port's drivers. Thin on purpose: clocks, the serial link, the two sensor buses, CAN and
 * the offsets log are wired into an eg_glove_config_t; the loop moves received bytes and
 * frames into the core, polls it, and sleeps until the next SysTick when nothing is due.
 *
 * Build variants (stm32.mk):
 *  - board (default): I2C1 = hand BNO055, I2C2 = forearm BNO055, bxCAN1 with node id
 *    EG_STM32_CAN_NODE (0 = no CAN), offsets in flash sector 11.
 *  - QEMU (EG_STM32_QEMU): qemu-system-arm -M netduinoplus2 models USART1 but no I2C,
 *    CAN or flash programming, so the sensors are the simulated BNO055 (firmware/sim,
 *    built-in motion) behind the same eg_i2c_bus_t, and the offsets log lives in RAM.
 *    Everything else, the core included, is the board image's code.
 */
#include <stdint.h>

#include "eg_glove.h"
#include "board_pins.h"
#include "flash_log.h"
#include "stm32f4_regs.h"
#include "sys.h"
#include "usart.h"

#ifdef EG_STM32_QEMU
#include "egsim_bno055.h"
#include "egsim_motion.h"
#define BOARD_NAME "stm32f405-qemu"
#else
#include "can.h"
#include "flash_stm32.h"
#include "i2c.h"
#define BOARD_NAME "stm32f405"
#endif

#ifndef EG_STM32_BAUD
#define EG_STM32_BAUD 921600u
#endif
#ifndef EG_STM32_CAN_NODE
#define EG_STM32_CAN_NODE 1u
#endif
#ifndef EG_STM32_PLACEMENT
#define EG_STM32_PLACEMENT 1u /* BNO055 P1, the chip's default; see hw/README.md */
#endif

static eg_glove_t g_glove;
static flash_log_t g_log;

static uint32_t clock_now(void *ctx)
{
    (void)ctx;
    return sys_now_us();
}

#ifdef EG_STM32_QEMU
static egsim_bno055_t g_sim[EG_SENSORS];
static egsim_builtin_motion_t g_motion[EG_SENSORS];
static eg_clock_t g_sim_clock;
/* The offsets "sector": 1 KiB of RAM with NOR semantics, small enough that the HIL
 * suite's saves exercise the log's erase-and-rewrite path. */
static uint32_t g_ram_sector[1024u / 4u];

static void sim_stall(void *ctx, uint32_t us)
{
    (void)ctx;
    sys_delay_us(us); /* clock stretching takes bus time, as on the board */
}

static bool ram_program(void *ctx, uint32_t offset, const uint32_t *words, size_t n)
{
    (void)ctx;
    for (size_t i = 0; i < n; i++) {
        g_ram_sector[offset / 4u + i] &= words[i];
    }
    return true;
}

static bool ram_erase(void *ctx)
{
    (void)ctx;
    for (size_t i = 0; i < sizeof g_ram_sector / 4u; i++) {
        g_ram_sector[i] = 0xFFFFFFFFu;
    }
    return true;
}

static void board_setup(eg_glove_config_t *gc, const sys_clocks_t *clk)
{
    (void)clk;
    g_sim_clock = gc->clock;
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        egsim_bno055_config_t sc;
        egsim_bno055_config_defaults(&sc);
        sc.clock = &g_sim_clock;
        sc.stretch_us = 100u; /* as glove-sim */
        sc.stall = sim_stall;
        sc.seed = 2u + s;
        /* the built-in motion numbers its sensors forearm 0, hand 1 */
        egsim_builtin_motion_defaults(&g_motion[s], s == EG_SENSOR_HAND ? 1u : 0u);
        sc.motion = egsim_motion_builtin(&g_motion[s]);
        egsim_bno055_init(&g_sim[s], &sc);
        gc->bus[s] = egsim_bno055_bus(&g_sim[s]);
    }
    (void)ram_erase(0);
    g_log = (flash_log_t){.base = (const volatile uint8_t *)g_ram_sector,
                          .size = sizeof g_ram_sector, .program = ram_program,
                          .erase = ram_erase};
    gc->node_id = 0; /* no CAN model in QEMU */
}

static bool board_can_pending(void) { return false; }
static void board_can_poll(void) {}
#else
static i2c_bus_t g_i2c[EG_SENSORS] = {
    [EG_SENSOR_HAND] = {.regs = I2C1, .rcc_bit = RCC_APB1ENR_I2C1EN,
                        .scl = EG_PIN_I2C_HAND_SCL, .sda = EG_PIN_I2C_HAND_SDA},
    [EG_SENSOR_FOREARM] = {.regs = I2C2, .rcc_bit = RCC_APB1ENR_I2C2EN,
                           .scl = EG_PIN_I2C_FOREARM_SCL, .sda = EG_PIN_I2C_FOREARM_SDA},
};

static void board_setup(eg_glove_config_t *gc, const sys_clocks_t *clk)
{
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        g_i2c[s].pclk_hz = clk->apb1_hz;
        i2c_init(&g_i2c[s]);
        gc->bus[s] = i2c_bus(&g_i2c[s]);
    }
    flash_stm32_log(&g_log);
    gc->node_id = (uint8_t)EG_STM32_CAN_NODE;
    if (gc->node_id != 0u) {
        (void)can_init(clk->apb1_hz, gc->node_id); /* no bus yet: frames are refused */
        gc->can = can_port();
    }
}

static bool board_can_pending(void) { return can_rx_pending(); }

static void board_can_poll(void)
{
    can_frame_t f;
    while (can_recv(&f)) {
        eg_glove_can_rx(&g_glove, f.id, f.data, f.dlc);
    }
}
#endif

int main(void)
{
    const sys_clocks_t clk = sys_clock_init();
    sys_tick_init(clk.sysclk_hz);
    usart_init(clk.apb2_hz, EG_STM32_BAUD);

    eg_glove_config_t gc = {0};
    gc.clock = (eg_clock_t){.ctx = 0, .now_us = clock_now};
    gc.output = (eg_output_t){.ctx = 0, .write = usart_write};
    board_setup(&gc, &clk);
    gc.storage = (eg_storage_t){.ctx = &g_log, .load = flash_log_load, .save = flash_log_save};
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        /* Address strap low (0x28); the breakouts carry the 32.768 kHz crystal. */
        gc.sensor[s] = (eg_bno055_config_t){.address = EG_BNO055_ADDR_A,
                                            .placement = EG_STM32_PLACEMENT,
                                            .external_crystal = true};
    }
    gc.board_name = BOARD_NAME;
    eg_glove_init(&g_glove, &gc);

    for (;;) {
        uint8_t buf[64];
        size_t n;
        while ((n = usart_read(buf, sizeof buf)) > 0u) {
            eg_glove_rx(&g_glove, buf, n);
        }
        board_can_poll();
        eg_glove_poll(&g_glove);
        usart_pump();
        /* Sleep to the next 1 ms tick unless input waits or a sample is due within the
         * millisecond (then keep polling, so samples start on time). The check and WFI
         * run with interrupts masked: an interrupt in between still ends the WFI. */
        irq_disable();
        if (!usart_rx_pending() && !board_can_pending() && eg_glove_idle_us(&g_glove) > 1000u) {
            wfi();
        }
        irq_enable();
    }
}
