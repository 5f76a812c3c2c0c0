/*
 * main.c -- the ergoglove firmware on an STM32F405: the core (firmware/core) with this
 * port's drivers. Thin on purpose: clocks and the serial link here, the sensor buses,
 * storage and CAN from the build variant (board_hw.c or board_qemu.c); the loop moves
 * received bytes into the core, polls it, and sleeps until the next SysTick when nothing
 * is due.
 */
#include <stdint.h>

#include "board.h"
#include "eg_glove.h"
#include "stm32f4_regs.h"
#include "sys.h"
#include "usart.h"

#ifndef EG_STM32_BAUD
#define EG_STM32_BAUD 921600u
#endif
#ifndef EG_STM32_PLACEMENT
#define EG_STM32_PLACEMENT 1u /* BNO055 P1, the chip's default; see hw/README.md */
#endif

static eg_glove_t g_glove;

int main(void)
{
    sys_clocks_t clk = sys_clock_init();
    sys_tick_init(&clk);
    usart_init(clk.apb2_hz, EG_STM32_BAUD);

    eg_glove_config_t gc = {0};
    gc.clock_source = clk.clock_source;
    gc.output = (eg_output_t){.ctx = 0, .write = usart_write};
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        /* Address strap low (0x28); the breakouts carry the 32.768 kHz crystal. */
        gc.sensor[s] = (eg_bno055_config_t){.address = EG_BNO055_ADDR_A,
                                            .placement = EG_STM32_PLACEMENT,
                                            .external_crystal = true};
    }
    board_setup(&gc, &clk);
    eg_glove_init(&g_glove, &gc);

    for (;;) {
        uint8_t buf[64];
        size_t n;
        while ((n = usart_read(buf, sizeof buf)) > 0u) {
            eg_glove_rx(&g_glove, buf, n);
        }
        if (sys_clock_failed(&clk)) {
            /* The crystal failed while running: on HSI now (sys.h). Every divider
             * follows, and STATUS / IDENTIFY report it. */
            usart_set_clock(clk.apb2_hz, EG_STM32_BAUD);
            board_clock_changed(&g_glove, &clk);
            g_glove.cfg.clock_source = clk.clock_source;
        }
        board_poll(&g_glove);
        eg_glove_poll(&g_glove);
        usart_pump();
        /* Sleep to the next 1 ms tick unless input waits or a sample is due within the
         * millisecond (then keep polling, so samples start on time). The check and WFI
         * run with interrupts masked: an interrupt in between still ends the WFI. */
        irq_disable();
        if (!usart_rx_pending() && !board_pending() && eg_glove_idle_us(&g_glove) > 1000u) {
            wfi();
        }
        irq_enable();
    }
}
