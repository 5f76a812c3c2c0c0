/*
 * test_stm32_clock.c -- white-box checks of the STM32F405 port's clock code (sys.c)
 * against fake RCC / FLASH / TIM2 / SysTick registers (EG_STM32_HOST_TEST): the clock
 * security system is enabled once the core runs from the crystal, and an HSE failure
 * (RM0090 section 7.2.7: the hardware switches SYSCLK to HSI, stops HSE and the PLL,
 * sets CSSF and raises the NMI) is handled as an HSI-only start would have the clocks.
 * A fake register does not react to writes: the test sets the ready flags the hardware
 * would, and plays the hardware's part of a failure itself. Built and run by
 * tests/firmware/test_stm32_logic.py (host gcc, ASan + UBSan).
 */
#include <stdio.h>
#include <string.h>

#include "eg_proto.h"
#include "stm32f4_regs.h"
#include "sys.h"

rcc_regs_t eg_test_rcc;
pwr_regs_t eg_test_pwr;
flash_regs_t eg_test_flash;
tim_regs_t eg_test_tim2;
systick_regs_t eg_test_systick;
volatile uint32_t eg_test_aircr;

void NMI_Handler(void);
void Default_Handler(void);
static int g_default_calls;
void Default_Handler(void) { g_default_calls++; } /* a reset, on the board */

#include "check.h"

#define CFGR_PRESCALERS 0xFCF0u /* HPRE, PPRE1, PPRE2 */
#define SWS_HSI 0u

static void reset_fakes(void)
{
    memset(&eg_test_rcc, 0, sizeof eg_test_rcc);
    memset(&eg_test_pwr, 0, sizeof eg_test_pwr);
    memset(&eg_test_flash, 0, sizeof eg_test_flash);
    memset(&eg_test_tim2, 0, sizeof eg_test_tim2);
    memset(&eg_test_systick, 0, sizeof eg_test_systick);
    g_default_calls = 0;
}

/* A crystal that starts: HSERDY, PLLRDY and SWS = PLL read as the hardware sets them. */
static sys_clocks_t start_on_hse(void)
{
    reset_fakes();
    eg_test_rcc.CR = RCC_CR_HSERDY | RCC_CR_PLLRDY;
    eg_test_rcc.CFGR = RCC_CFGR_SWS_PLL;
    sys_clocks_t c = sys_clock_init();
    sys_tick_init(&c);
    return c;
}

static void test_css_enabled_on_the_crystal(void)
{
    const sys_clocks_t c = start_on_hse();
    CHECK(c.hse_ok);
    CHECK(c.clock_source == EG_CLOCK_HSE);
    CHECK(c.sysclk_hz == 168000000u && c.apb1_hz == 42000000u && c.apb2_hz == 84000000u);
    CHECK((eg_test_rcc.CR & RCC_CR_CSSON) != 0u);
    CHECK(eg_test_tim2.PSC == 84u - 1u);
    CHECK(eg_test_systick.LOAD == 168000u - 1u);
}

static void test_no_css_when_the_crystal_never_started(void)
{
    reset_fakes(); /* HSERDY never comes */
    sys_clocks_t c = sys_clock_init();
    CHECK(!c.hse_ok);
    CHECK(c.clock_source == EG_CLOCK_HSI_HSE_FAILED);
    CHECK((eg_test_rcc.CR & RCC_CR_CSSON) == 0u);
    CHECK(!sys_clock_failed(&c));
}

/* The hardware's side of a detected HSE failure (RM0090 7.2.7). */
static void hse_fails(void)
{
    eg_test_rcc.CR &= ~(RCC_CR_HSEON | RCC_CR_HSERDY | RCC_CR_PLLON | RCC_CR_PLLRDY);
    eg_test_rcc.CFGR = (eg_test_rcc.CFGR & ~RCC_CFGR_SWS_MASK) | SWS_HSI;
    eg_test_rcc.CIR |= RCC_CIR_CSSF;
}

static void test_hse_failure_falls_back_to_hsi(void)
{
    sys_clocks_t c = start_on_hse();
    CHECK(!sys_clock_failed(&c)); /* nothing happened yet */
    eg_test_tim2.CNT = 123456u;
    hse_fails();
    NMI_Handler();
    CHECK(g_default_calls == 0);
    CHECK((eg_test_rcc.CIR & RCC_CIR_CSSC) != 0u);       /* CSSF cleared: no NMI storm */
    CHECK((eg_test_rcc.CFGR & CFGR_PRESCALERS) == 0u);    /* AHB, APB1, APB2 at /1 */
    CHECK((eg_test_rcc.CFGR & 3u) == 0u);                 /* SW = HSI */
    CHECK((eg_test_flash.ACR & 0xFu) == 0u);              /* 0 wait states at 16 MHz */
    CHECK((eg_test_rcc.CR & (RCC_CR_PLLON | RCC_CR_HSEON)) == 0u);
    CHECK(eg_test_systick.LOAD == 16000u - 1u);           /* still 1 ms */
    CHECK(eg_test_tim2.PSC == 16u - 1u);                  /* still 1 us */
    CHECK((eg_test_tim2.EGR & TIM_EGR_UG) != 0u);         /* prescaler loaded now */
    CHECK(eg_test_tim2.CNT == 123456u);                   /* the clock does not jump */
    CHECK(sys_clock_failed(&c));
    CHECK(!c.hse_ok);
    CHECK(c.clock_source == EG_CLOCK_HSI_HSE_FAILED);
    CHECK(c.sysclk_hz == 16000000u && c.apb1_hz == 16000000u && c.apb2_hz == 16000000u);
    CHECK(c.tim_hz == 16000000u);
    CHECK(!sys_clock_failed(&c)); /* reported once */
}

static void test_other_nmi_is_not_taken_for_a_clock_failure(void)
{
    sys_clocks_t c = start_on_hse();
    const uint32_t cfgr = eg_test_rcc.CFGR;
    NMI_Handler(); /* no CSSF */
    CHECK(g_default_calls == 1);
    CHECK(eg_test_rcc.CFGR == cfgr);
    CHECK(eg_test_tim2.PSC == 84u - 1u);
    CHECK(c.hse_ok);
}

int main(void)
{
    /* test_hse_failure_falls_back_to_hsi leaves the NMI's flag set: it runs last. */
    test_css_enabled_on_the_crystal();
    test_no_css_when_the_crystal_never_started();
    test_other_nmi_is_not_taken_for_a_clock_failure();
    test_hse_failure_falls_back_to_hsi();
    printf("%d checks, %d failures\n", g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}
