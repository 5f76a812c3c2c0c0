/*
 * sys.c -- RCC clock tree (RM0090 section 6), SysTick, microsecond clock.
 */
#include "sys.h"

#include "stm32f4_regs.h"

#ifndef EG_STM32_HSE_HZ
#define EG_STM32_HSE_HZ 8000000u
#endif

static volatile uint32_t g_ms;
static uint32_t g_cycles_per_us = 16u;
static uint32_t g_reload = 16000u - 1u;

void SysTick_Handler(void);
void SysTick_Handler(void) { g_ms++; }

#ifdef EG_STM32_QEMU
sys_clocks_t sys_clock_init(void)
{
    sys_clocks_t c = {168000000u, 42000000u, 84000000u, true};
    return c;
}
#else
static bool wait_set(volatile uint32_t *reg, uint32_t mask, uint32_t value, uint32_t spins)
{
    while (spins-- > 0u) {
        if ((*reg & mask) == value) {
            return true;
        }
    }
    return false;
}

sys_clocks_t sys_clock_init(void)
{
    sys_clocks_t c = {16000000u, 16000000u, 16000000u, false};
    RCC->CR |= RCC_CR_HSEON;
    /* HSE start-up is at most a few ms (datasheet t_SU(HSE) 2 ms typ.); the loop runs on
     * HSI at 16 MHz, ~4 cycles per spin: 200000 spins = about 50 ms. */
    if (!wait_set(&RCC->CR, RCC_CR_HSERDY, RCC_CR_HSERDY, 200000u)) {
        RCC->CR &= ~RCC_CR_HSEON;
        return c;
    }
    RCC->APB1ENR |= RCC_APB1ENR_PWREN;
    PWR->CR |= PWR_CR_VOS;
    /* VCO input 2 MHz where the crystal allows it (RM0090 recommends 2 MHz for jitter),
     * else 1 MHz; VCO 336 MHz; SYSCLK = VCO / 2 = 168 MHz; USB/SDIO = VCO / 7 = 48 MHz. */
    const uint32_t hse_mhz = EG_STM32_HSE_HZ / 1000000u;
    uint32_t m = hse_mhz;
    uint32_t n = 336u;
    if (hse_mhz % 2u == 0u) {
        m = hse_mhz / 2u;
        n = 168u;
    }
    RCC->PLLCFGR = m | (n << 6) | (0u << 16) /* P = 2 */ | RCC_PLLCFGR_PLLSRC_HSE | (7u << 24);
    RCC->CR |= RCC_CR_PLLON;
    if (!wait_set(&RCC->CR, RCC_CR_PLLRDY, RCC_CR_PLLRDY, 200000u)) {
        return c;
    }
    /* 168 MHz at 2.7-3.6 V needs 5 wait states (RM0090 table 10). */
    FLASH->ACR = FLASH_ACR_LATENCY_5WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    RCC->CFGR = (RCC->CFGR & ~0xFCF0u) | RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2;
    RCC->CFGR = (RCC->CFGR & ~3u) | RCC_CFGR_SW_PLL;
    if (!wait_set(&RCC->CFGR, RCC_CFGR_SWS_MASK, RCC_CFGR_SWS_PLL, 200000u)) {
        return c;
    }
    c.sysclk_hz = 168000000u;
    c.apb1_hz = 42000000u;
    c.apb2_hz = 84000000u;
    c.hse_ok = true;
    return c;
}
#endif

void sys_tick_init(uint32_t sysclk_hz)
{
    g_cycles_per_us = sysclk_hz / 1000000u;
    g_reload = sysclk_hz / 1000u - 1u;
    SYSTICK->CTRL = 0u;
    SYSTICK->LOAD = g_reload;
    SYSTICK->VAL = 0u;
    SYSTICK->CTRL = SYSTICK_CTRL_CLKSOURCE | SYSTICK_CTRL_TICKINT | SYSTICK_CTRL_ENABLE;
}

uint32_t sys_now_ms(void) { return g_ms; }

uint32_t sys_now_us(void)
{
    /* The tick count and the down-counter must belong to the same millisecond. A tick
     * can be due but not yet counted: the counter has reloaded and the SysTick exception
     * is pending (interrupts masked, or, in QEMU, delivered a little later than the
     * reload). Then the counter is high (a fresh period) and PENDSTSET is set: count that
     * millisecond here. A counter read just before the reload is low, which tells the
     * two apart. */
    uint32_t ms;
    uint32_t val;
    bool pending;
    do {
        ms = g_ms;
        val = SYSTICK->VAL;
        pending = (SCB_ICSR & SCB_ICSR_PENDSTSET) != 0u;
    } while (ms != g_ms);
    if (val > g_reload) {
        val = g_reload;
    }
    if (pending && val > g_reload / 2u) {
        ms++;
    }
    uint32_t sub = (g_reload - val) / g_cycles_per_us;
    if (sub > 999u) {
        sub = 999u;
    }
    return ms * 1000u + sub;
}

void sys_delay_us(uint32_t us)
{
    const uint32_t t0 = sys_now_us();
    while (sys_now_us() - t0 < us) {
    }
}

void sys_reset(void)
{
    for (;;) {
        SCB_AIRCR = SCB_AIRCR_SYSRESET;
    }
}
