/*
 * sys.h -- clocks, the 1 ms SysTick and the microsecond clock of the STM32F405 port.
 */
#ifndef STM32_SYS_H
#define STM32_SYS_H

#include <stdbool.h>
#include <stdint.h>

typedef struct {
    uint32_t sysclk_hz; /* core and SysTick */
    uint32_t apb1_hz;   /* I2C, CAN */
    uint32_t apb2_hz;   /* USART1 */
    uint32_t tim_hz;    /* TIM2 kernel clock: 2 x APB1 when APB1 is divided (RM0090 6.2) */
    bool hse_ok;        /* false: the crystal did not start, running from HSI 16 MHz */
    uint8_t clock_source; /* EG_CLOCK_* (eg_proto.h), for STATUS and IDENTIFY */
} sys_clocks_t;

/* Board: HSE (EG_STM32_HSE_HZ, default 8 MHz) -> PLL -> 168 MHz, AHB 168, APB1 42,
 * APB2 84 MHz, 5 flash wait states, caches and prefetch on. If the crystal does not start
 * within about 50 ms (or the PLL does not lock, or the switch does not happen), it stays
 * on HSI 16 MHz for everything, with AHB/APB prescalers back at 1 and flash at 0 wait
 * states, so that the clocks reported are the clocks running (the glove still works,
 * with the peripherals' dividers computed for 16 MHz; CAN is refused, see board_hw.c),
 * and clock_source says EG_CLOCK_HSI_HSE_FAILED.
 * QEMU (EG_STM32_QEMU): the netduinoplus2 machine has no RCC model and runs its core at
 * 168 MHz, so nothing is configured and 168/42/84 MHz are reported. */
sys_clocks_t sys_clock_init(void);

/* Runtime HSE failure (RM0090 7.2.7): sys_clock_init enables the clock security system
 * once it runs from the crystal. If the crystal then fails, the hardware falls back to
 * HSI and raises the NMI; the NMI handler sets every prescaler to 1 (16 MHz everywhere),
 * 0 flash wait states, and retimes SysTick and TIM2 (the microsecond clock keeps its
 * count). This returns true once after that, with `c` updated to what runs now
 * (hse_ok false, EG_CLOCK_HSI_HSE_FAILED): the caller retimes USART, I2C and CAN, and
 * reports the clock source. Always false in the QEMU build (no RCC model). */
bool sys_clock_failed(sys_clocks_t *c);

/* SysTick every 1 ms (it only wakes the main loop from WFI), and TIM2 as a free-running
 * 32-bit counter at 1 MHz: the microsecond clock. A hardware counter rather than counted
 * ticks because it cannot lose time: under QEMU, SysTick interrupts arrive late and the
 * next period starts from there, so counting them ran 7 % slow; TIM2's counter is computed
 * from QEMU's virtual clock, which follows the host's. */
void sys_tick_init(const sys_clocks_t *clk);

/* Microseconds since sys_tick_init: TIM2's counter, wraps at 2^32 like eg_clock_t. */
uint32_t sys_now_us(void);
void sys_delay_us(uint32_t us);

/* Reset the chip (AIRCR SYSRESETREQ). */
void sys_reset(void) __attribute__((noreturn));

#endif /* STM32_SYS_H */
