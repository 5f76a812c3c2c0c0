/*
 * sys.c -- RCC clock tree (RM0090 section 6), the clock security system (section 7.2.7),
 * SysTick, microsecond clock.
 */
#include "sys.h"

#include "eg_proto.h"
#include "stm32f4_regs.h"

#ifndef EG_STM32_QEMU_TIM_HZ
#define EG_STM32_QEMU_TIM_HZ 1000000000u /* QEMU's STM32 timers count at 1 GHz */
#endif
#ifndef EG_STM32_HSE_HZ
#define EG_STM32_HSE_HZ 8000000u
#endif

/* The SysTick interrupt only ends the main loop's WFI. */
void SysTick_Handler(void);
void SysTick_Handler(void) {}

#ifdef EG_STM32_QEMU
sys_clocks_t sys_clock_init(void)
{
    /* QEMU has no RCC model: nothing to report about a clock source. */
    sys_clocks_t c = {168000000u, 42000000u, 84000000u, EG_STM32_QEMU_TIM_HZ, true,
                      EG_CLOCK_NOT_REPORTED};
    return c;
}

/* No RCC model, so no clock security system and no HSE to lose. */
bool sys_clock_failed(sys_clocks_t *c)
{
    (void)c;
    return false;
}
#else
#define HSI_HZ 16000000u
#define CFGR_SW_AND_PRESCALERS (3u | 0xFCF0u) /* SW, HPRE, PPRE1, PPRE2 */

static volatile bool g_hse_lost; /* set by the NMI, taken by sys_clock_failed */

/* Everything at 16 MHz, as the clocks a failed crystal leaves: SysTick 1 ms, TIM2 1 MHz
 * with its count kept (the core's clock must not jump). */
static void retime_on_hsi(void)
{
    SYSTICK->LOAD = HSI_HZ / 1000u - 1u;
    SYSTICK->VAL = 0u;
    const uint32_t cnt = TIM2->CNT;
    TIM2->PSC = HSI_HZ / 1000000u - 1u;
    TIM2->EGR = TIM_EGR_UG; /* loads the prescaler now; zeroes the counter ... */
    TIM2->CNT = cnt;        /* ... which gets its count back */
}

/*
 * RM0090 section 7.2.7: with CSSON set, an HSE failure makes the hardware switch SYSCLK
 * to HSI, stop the HSE and the PLL fed by it, set CSSF and raise the NMI, which re-enters
 * until CSSF is cleared (CSSC). The AHB/APB prescalers stay as they were, so the buses
 * would run at 16/4/8 MHz: they go back to 1 here, at once, with 0 flash wait states and
 * the timers retimed, i.e. the clocks of an HSI-only start. The peripherals that divide
 * those clocks (USART, I2C, CAN) are retimed by the main loop (sys_clock_failed).
 * Any other NMI goes where it went before: Default_Handler, a reset.
 */
void NMI_Handler(void);
void Default_Handler(void);
void NMI_Handler(void)
{
    if ((RCC->CIR & RCC_CIR_CSSF) == 0u) {
        Default_Handler();
        return;
    }
    RCC->CIR |= RCC_CIR_CSSC;
    RCC->CFGR &= ~CFGR_SW_AND_PRESCALERS;
    FLASH->ACR = FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN; /* 0 WS at 16 MHz */
    RCC->CR &= ~(RCC_CR_PLLON | RCC_CR_HSEON | RCC_CR_CSSON);
    retime_on_hsi();
    g_hse_lost = true;
}

bool sys_clock_failed(sys_clocks_t *c)
{
    if (!g_hse_lost || !c->hse_ok) {
        return false;
    }
    const sys_clocks_t hsi = {HSI_HZ, HSI_HZ, HSI_HZ, HSI_HZ, false, EG_CLOCK_HSI_HSE_FAILED};
    *c = hsi;
    return true;
}

static bool wait_set(volatile uint32_t *reg, uint32_t mask, uint32_t value, uint32_t spins)
{
    while (spins-- > 0u) {
        if ((*reg & mask) == value) {
            return true;
        }
    }
    return false;
}

/* Back to HSI with every divider at 1 and 0 wait states: what `c` reports. */
static sys_clocks_t stay_on_hsi(sys_clocks_t c)
{
    RCC->CFGR &= ~(3u | 0xFCF0u); /* SW = HSI, HPRE / PPRE1 / PPRE2 = 1 */
    (void)wait_set(&RCC->CFGR, RCC_CFGR_SWS_MASK, 0u, 200000u);
    FLASH->ACR = FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN; /* 0 WS at 16 MHz */
    RCC->CR &= ~(RCC_CR_PLLON | RCC_CR_HSEON);
    return c;
}

sys_clocks_t sys_clock_init(void)
{
    sys_clocks_t c = {16000000u, 16000000u, 16000000u, 16000000u, false, EG_CLOCK_HSI_HSE_FAILED};
    RCC->CR |= RCC_CR_HSEON;
    /* HSE start-up is at most a few ms (datasheet t_SU(HSE) 2 ms typ.); the loop runs on
     * HSI at 16 MHz, ~4 cycles per spin: 200000 spins = about 50 ms. */
    if (!wait_set(&RCC->CR, RCC_CR_HSERDY, RCC_CR_HSERDY, 200000u)) {
        return stay_on_hsi(c);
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
        return stay_on_hsi(c);
    }
    /* Wait states and APB prescalers before the switch (RM0090 3.5.1, 6.3.3): at no
     * moment may the core outrun the flash or APB1/APB2 exceed 42/84 MHz. Undone by
     * stay_on_hsi if the switch fails. */
    FLASH->ACR = FLASH_ACR_LATENCY_5WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    RCC->CFGR = (RCC->CFGR & ~0xFCF0u) | RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2;
    RCC->CFGR = (RCC->CFGR & ~3u) | RCC_CFGR_SW_PLL;
    if (!wait_set(&RCC->CFGR, RCC_CFGR_SWS_MASK, RCC_CFGR_SWS_PLL, 200000u)) {
        return stay_on_hsi(c);
    }
    c.sysclk_hz = 168000000u;
    c.apb1_hz = 42000000u;
    c.apb2_hz = 84000000u;
    c.tim_hz = 84000000u;
    c.hse_ok = true;
    c.clock_source = EG_CLOCK_HSE;
    /* From now on a failing crystal is caught by the clock security system (NMI). */
    RCC->CR |= RCC_CR_CSSON;
    return c;
}
#endif

void sys_tick_init(const sys_clocks_t *clk)
{
    SYSTICK->CTRL = 0u;
    SYSTICK->LOAD = clk->sysclk_hz / 1000u - 1u;
    SYSTICK->VAL = 0u;
    SYSTICK->CTRL = SYSTICK_CTRL_CLKSOURCE | SYSTICK_CTRL_TICKINT | SYSTICK_CTRL_ENABLE;

    RCC->APB1ENR |= RCC_APB1ENR_TIM2EN;
    TIM2->CR1 = 0u;
    TIM2->PSC = clk->tim_hz / 1000000u - 1u;
    TIM2->ARR = 0xFFFFFFFFu;
    TIM2->EGR = TIM_EGR_UG; /* load the prescaler, counter to 0 */
    TIM2->CR1 = TIM_CR1_CEN;
}

uint32_t sys_now_us(void) { return TIM2->CNT; }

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
