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
    bool hse_ok;        /* false: the crystal did not start, running from HSI 16 MHz */
} sys_clocks_t;

/* Board: HSE (EG_STM32_HSE_HZ, default 8 MHz) -> PLL -> 168 MHz, AHB 168, APB1 42,
 * APB2 84 MHz, 5 flash wait states, caches and prefetch on. If the crystal does not start
 * within about 50 ms, it stays on HSI 16 MHz for everything (the glove still works, with
 * the peripherals' dividers computed for 16 MHz).
 * QEMU (EG_STM32_QEMU): the netduinoplus2 machine has no RCC model and runs its core at
 * 168 MHz, so nothing is configured and 168/42/84 MHz are reported. */
sys_clocks_t sys_clock_init(void);

/* SysTick every 1 ms from the processor clock. */
void sys_tick_init(uint32_t sysclk_hz);

/* Milliseconds and microseconds since sys_tick_init (wrap at 2^32). sys_now_us reads
 * the tick count and SysTick's down-counter consistently; call it from thread mode with
 * interrupts enabled (inside an interrupt-disabled section a pending tick is not seen). */
uint32_t sys_now_ms(void);
uint32_t sys_now_us(void);
void sys_delay_us(uint32_t us);

/* Reset the chip (AIRCR SYSRESETREQ). */
void sys_reset(void) __attribute__((noreturn));

#endif /* STM32_SYS_H */
