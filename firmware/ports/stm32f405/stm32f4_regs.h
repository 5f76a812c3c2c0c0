/*
 * stm32f4_regs.h -- the STM32F405 registers this port uses, named as in RM0090 (rev 19)
 * and the Cortex-M4 generic user guide. No vendor headers: only what is used is here.
 *
 * Every peripheral is a struct laid out as in its RM0090 register map; the base
 * addresses are the memory map's (RM0090 section 2.3).
 */
#ifndef STM32F4_REGS_H
#define STM32F4_REGS_H

#include <stddef.h>
#include <stdint.h>

#define REG volatile uint32_t

/* ---- RCC (RM0090 section 7.3), 0x4002 3800 ---- */
typedef struct {
    REG CR;         /* 0x00 */
    REG PLLCFGR;    /* 0x04 */
    REG CFGR;       /* 0x08 */
    REG CIR;        /* 0x0C */
    REG AHB1RSTR;   /* 0x10 */
    REG AHB2RSTR;   /* 0x14 */
    REG AHB3RSTR;   /* 0x18 */
    REG RESERVED0;  /* 0x1C */
    REG APB1RSTR;   /* 0x20 */
    REG APB2RSTR;   /* 0x24 */
    REG RESERVED1[2];
    REG AHB1ENR;    /* 0x30 */
    REG AHB2ENR;    /* 0x34 */
    REG AHB3ENR;    /* 0x38 */
    REG RESERVED2;
    REG APB1ENR;    /* 0x40 */
    REG APB2ENR;    /* 0x44 */
} rcc_regs_t;
#define RCC ((rcc_regs_t *)0x40023800u)

#define RCC_CR_HSEON      (1u << 16)
#define RCC_CR_HSERDY     (1u << 17)
#define RCC_CR_PLLON      (1u << 24)
#define RCC_CR_PLLRDY     (1u << 25)
#define RCC_CR_CSSON      (1u << 19) /* clock security system (section 7.2.7) */
#define RCC_CIR_CSSF      (1u << 7)  /* HSE failed: set by hardware, raises the NMI */
#define RCC_CIR_CSSC      (1u << 23) /* write 1: clears CSSF */
#define RCC_PLLCFGR_PLLSRC_HSE (1u << 22)
#define RCC_CFGR_SW_PLL   (2u << 0)
#define RCC_CFGR_SWS_MASK (3u << 2)
#define RCC_CFGR_SWS_PLL  (2u << 2)
#define RCC_CFGR_PPRE1_DIV4 (5u << 10)
#define RCC_CFGR_PPRE2_DIV2 (4u << 13)
#define RCC_AHB1ENR_GPIOAEN (1u << 0)
#define RCC_AHB1ENR_GPIOBEN (1u << 1)
#define RCC_APB1ENR_I2C1EN  (1u << 21)
#define RCC_APB1ENR_I2C2EN  (1u << 22)
#define RCC_APB1ENR_CAN1EN  (1u << 25)
#define RCC_APB1ENR_PWREN   (1u << 28)
#define RCC_APB1RSTR_I2C1RST (1u << 21)
#define RCC_APB1RSTR_I2C2RST (1u << 22)
#define RCC_APB2ENR_USART1EN (1u << 4)

/* ---- PWR (section 5.4), 0x4000 7000 ---- */
typedef struct {
    REG CR;
    REG CSR;
} pwr_regs_t;
#define PWR ((pwr_regs_t *)0x40007000u)
#define PWR_CR_VOS (1u << 14) /* regulator scale 1: needed for 168 MHz */

/* ---- FLASH interface (section 3.9), 0x4002 3C00 ---- */
typedef struct {
    REG ACR;     /* 0x00 */
    REG KEYR;    /* 0x04 */
    REG OPTKEYR; /* 0x08 */
    REG SR;      /* 0x0C */
    REG CR;      /* 0x10 */
    REG OPTCR;   /* 0x14 */
} flash_regs_t;
#define FLASH ((flash_regs_t *)0x40023C00u)

#define FLASH_ACR_LATENCY_5WS (5u << 0)
#define FLASH_ACR_PRFTEN  (1u << 8)
#define FLASH_ACR_ICEN    (1u << 9)
#define FLASH_ACR_DCEN    (1u << 10)
#define FLASH_ACR_ICRST   (1u << 11)
#define FLASH_ACR_DCRST   (1u << 12)
#define FLASH_KEY1        0x45670123u
#define FLASH_KEY2        0xCDEF89ABu
#define FLASH_SR_EOP      (1u << 0)
#define FLASH_SR_OPERR    (1u << 1)
#define FLASH_SR_WRPERR   (1u << 4)
#define FLASH_SR_PGAERR   (1u << 5)
#define FLASH_SR_PGPERR   (1u << 6)
#define FLASH_SR_PGSERR   (1u << 7)
#define FLASH_SR_BSY      (1u << 16)
#define FLASH_SR_ERRORS   (FLASH_SR_OPERR | FLASH_SR_WRPERR | FLASH_SR_PGAERR | \
                           FLASH_SR_PGPERR | FLASH_SR_PGSERR)
#define FLASH_CR_PG       (1u << 0)
#define FLASH_CR_SER      (1u << 1)
#define FLASH_CR_SNB_SHIFT 3u
#define FLASH_CR_SNB_MASK (0xFu << 3)
#define FLASH_CR_PSIZE_X32 (2u << 8) /* 2.7-3.6 V: 32-bit parallelism */
#define FLASH_CR_PSIZE_MASK (3u << 8)
#define FLASH_CR_STRT     (1u << 16)
#define FLASH_CR_LOCK     (1u << 31)

/* ---- GPIO (section 8.4), A 0x4002 0000, B 0x4002 0400 ---- */
typedef struct {
    REG MODER;
    REG OTYPER;
    REG OSPEEDR;
    REG PUPDR;
    REG IDR;
    REG ODR;
    REG BSRR;
    REG LCKR;
    REG AFR[2]; /* AFRL, AFRH */
} gpio_regs_t;
#define GPIOA ((gpio_regs_t *)0x40020000u)
#define GPIOB ((gpio_regs_t *)0x40020400u)

#define GPIO_MODE_INPUT  0u
#define GPIO_MODE_OUTPUT 1u
#define GPIO_MODE_AF     2u
#define GPIO_SPEED_HIGH  2u
#define GPIO_PULL_NONE   0u
#define GPIO_PULL_UP     1u

/* ---- USART (section 30.6), USART1 0x4001 1000 ---- */
typedef struct {
    REG SR;
    REG DR;
    REG BRR;
    REG CR1;
    REG CR2;
    REG CR3;
    REG GTPR;
} usart_regs_t;
#define USART1 ((usart_regs_t *)0x40011000u)

#define USART_SR_ORE   (1u << 3)
#define USART_SR_RXNE  (1u << 5)
#define USART_SR_TC    (1u << 6)
#define USART_SR_TXE   (1u << 7)
#define USART_CR1_RE     (1u << 2)
#define USART_CR1_TE     (1u << 3)
#define USART_CR1_RXNEIE (1u << 5)
#define USART_CR1_TXEIE  (1u << 7)
#define USART_CR1_UE     (1u << 13)

/* ---- I2C (section 27.6), I2C1 0x4000 5400, I2C2 0x4000 5800 ---- */
typedef struct {
    REG CR1;
    REG CR2;
    REG OAR1;
    REG OAR2;
    REG DR;
    REG SR1;
    REG SR2;
    REG CCR;
    REG TRISE;
    REG FLTR;
} i2c_regs_t;
#define I2C1 ((i2c_regs_t *)0x40005400u)
#define I2C2 ((i2c_regs_t *)0x40005800u)

#define I2C_CR1_PE    (1u << 0)
#define I2C_CR1_START (1u << 8)
#define I2C_CR1_STOP  (1u << 9)
#define I2C_CR1_ACK   (1u << 10)
#define I2C_CR1_POS   (1u << 11)
#define I2C_CR1_SWRST (1u << 15)
#define I2C_SR1_SB    (1u << 0)
#define I2C_SR1_ADDR  (1u << 1)
#define I2C_SR1_BTF   (1u << 2)
#define I2C_SR1_RXNE  (1u << 6)
#define I2C_SR1_TXE   (1u << 7)
#define I2C_SR1_BERR  (1u << 8)
#define I2C_SR1_ARLO  (1u << 9)
#define I2C_SR1_AF    (1u << 10)
#define I2C_SR1_OVR   (1u << 11)
#define I2C_SR1_TIMEOUT (1u << 14)
#define I2C_SR2_BUSY  (1u << 1)
#define I2C_CCR_FS    (1u << 15)

/* ---- bxCAN (section 32.9), CAN1 0x4000 6400 ---- */
typedef struct {
    REG TIR;
    REG TDTR;
    REG TDLR;
    REG TDHR;
} can_txmailbox_t;
typedef struct {
    REG RIR;
    REG RDTR;
    REG RDLR;
    REG RDHR;
} can_fifomailbox_t;
typedef struct {
    REG FR1;
    REG FR2;
} can_filter_t;
typedef struct {
    REG MCR;  /* 0x000 */
    REG MSR;  /* 0x004 */
    REG TSR;  /* 0x008 */
    REG RF0R; /* 0x00C */
    REG RF1R; /* 0x010 */
    REG IER;  /* 0x014 */
    REG ESR;  /* 0x018 */
    REG BTR;  /* 0x01C */
    REG RESERVED0[88];
    can_txmailbox_t TX[3];   /* 0x180 */
    can_fifomailbox_t RX[2]; /* 0x1B0 */
    REG RESERVED1[12];
    REG FMR;   /* 0x200 */
    REG FM1R;  /* 0x204 */
    REG RESERVED2;
    REG FS1R;  /* 0x20C */
    REG RESERVED3;
    REG FFA1R; /* 0x214 */
    REG RESERVED4;
    REG FA1R;  /* 0x21C */
    REG RESERVED5[8];
    can_filter_t FB[28]; /* 0x240 */
} can_regs_t;
#define CAN1 ((can_regs_t *)0x40006400u)

#define CAN_MCR_INRQ  (1u << 0)
#define CAN_MCR_SLEEP (1u << 1)
#define CAN_MCR_TXFP  (1u << 2)
#define CAN_MCR_ABOM  (1u << 6)
#define CAN_MCR_RESET (1u << 15)
#define CAN_MSR_INAK  (1u << 0)
#define CAN_MSR_SLAK  (1u << 1)
#define CAN_TSR_TME0  (1u << 26)
#define CAN_TSR_TME_MASK (7u << 26)
#define CAN_RF0R_FMP0_MASK 3u
#define CAN_RF0R_FOVR0 (1u << 4)
#define CAN_RF0R_RFOM0 (1u << 5)
#define CAN_IER_TMEIE  (1u << 0)
#define CAN_IER_FMPIE0 (1u << 1)
#define CAN_TIR_TXRQ   (1u << 0)
#define CAN_FMR_FINIT  (1u << 0)
#define CAN_ESR_BOFF   (1u << 2)

/* ---- General-purpose timer TIM2 (section 18.4), 32-bit, 0x4000 0000 ---- */
typedef struct {
    REG CR1;   /* 0x00 */
    REG CR2;   /* 0x04 */
    REG SMCR;  /* 0x08 */
    REG DIER;  /* 0x0C */
    REG SR;    /* 0x10 */
    REG EGR;   /* 0x14 */
    REG CCMR1; /* 0x18 */
    REG CCMR2; /* 0x1C */
    REG CCER;  /* 0x20 */
    REG CNT;   /* 0x24 */
    REG PSC;   /* 0x28 */
    REG ARR;   /* 0x2C */
} tim_regs_t;
#define TIM2 ((tim_regs_t *)0x40000000u)
#define TIM_CR1_CEN (1u << 0)
#define TIM_EGR_UG  (1u << 0)
#define RCC_APB1ENR_TIM2EN (1u << 0)

/* ---- Cortex-M4 core peripherals ---- */
typedef struct {
    REG CTRL;
    REG LOAD;
    REG VAL;
    REG CALIB;
} systick_regs_t;
#define SYSTICK ((systick_regs_t *)0xE000E010u)
#define SYSTICK_CTRL_ENABLE    (1u << 0)
#define SYSTICK_CTRL_TICKINT   (1u << 1)
#define SYSTICK_CTRL_CLKSOURCE (1u << 2) /* processor clock */
#define SYSTICK_CTRL_COUNTFLAG (1u << 16)

#define NVIC_ISER ((volatile uint32_t *)0xE000E100u)
#define NVIC_IPR  ((volatile uint8_t *)0xE000E400u)
#define SCB_ICSR  (*(volatile uint32_t *)0xE000ED04u)
#define SCB_ICSR_PENDSTSET (1u << 26)
#define SCB_VTOR  (*(volatile uint32_t *)0xE000ED08u)
#define SCB_AIRCR (*(volatile uint32_t *)0xE000ED0Cu)
#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define SCB_AIRCR_SYSRESET (0x05FA0000u | (1u << 2)) /* VECTKEY + SYSRESETREQ */

/* STM32F405 interrupt numbers (RM0090 table 61). */
#define IRQ_CAN1_TX  19
#define IRQ_CAN1_RX0 20
#define IRQ_USART1   37

static inline void nvic_enable(int irq, uint8_t prio)
{
    NVIC_IPR[irq] = (uint8_t)(prio << 4); /* 4 priority bits, in the high nibble */
    NVIC_ISER[irq >> 5] = 1u << (irq & 31);
}

#ifndef EG_STM32_HOST_TEST
static inline void irq_disable(void) { __asm volatile("cpsid i" ::: "memory"); }
static inline void irq_enable(void) { __asm volatile("cpsie i" ::: "memory"); }
static inline uint32_t irq_save(void)
{
    uint32_t primask;
    __asm volatile("mrs %0, primask\n cpsid i" : "=r"(primask)::"memory");
    return primask;
}
static inline void irq_restore(uint32_t primask)
{
    __asm volatile("msr primask, %0" ::"r"(primask) : "memory");
}
static inline void wfi(void) { __asm volatile("wfi" ::: "memory"); }
#else /* white-box tests on the host: no interrupts to mask */
static inline void irq_disable(void) {}
static inline void irq_enable(void) {}
static inline uint32_t irq_save(void) { return 0u; }
static inline void irq_restore(uint32_t primask) { (void)primask; }
static inline void wfi(void) {}
#endif

/* The register maps above, checked against RM0090's offsets at compile time. */
_Static_assert(offsetof(rcc_regs_t, AHB1ENR) == 0x30, "RCC_AHB1ENR");
_Static_assert(offsetof(rcc_regs_t, APB2ENR) == 0x44, "RCC_APB2ENR");
_Static_assert(offsetof(gpio_regs_t, AFR) == 0x20, "GPIOx_AFRL");
_Static_assert(offsetof(i2c_regs_t, TRISE) == 0x20, "I2C_TRISE");
_Static_assert(offsetof(can_regs_t, TX) == 0x180, "CAN_TI0R");
_Static_assert(offsetof(can_regs_t, RX) == 0x1B0, "CAN_RI0R");
_Static_assert(offsetof(can_regs_t, FMR) == 0x200, "CAN_FMR");
_Static_assert(offsetof(can_regs_t, FA1R) == 0x21C, "CAN_FA1R");
_Static_assert(offsetof(can_regs_t, FB) == 0x240, "CAN_F0R1");
_Static_assert(offsetof(flash_regs_t, CR) == 0x10, "FLASH_CR");
_Static_assert(offsetof(tim_regs_t, CNT) == 0x24, "TIMx_CNT");

#ifdef EG_STM32_HOST_TEST
/* White-box tests on the host (tests/firmware/c/test_stm32_clock.c): the registers the
 * clock code (and its callers' retiming: I2C, CAN) uses are plain structs the test owns
 * instead of the memory map. */
extern rcc_regs_t eg_test_rcc;
extern pwr_regs_t eg_test_pwr;
extern flash_regs_t eg_test_flash;
extern tim_regs_t eg_test_tim2;
extern systick_regs_t eg_test_systick;
extern volatile uint32_t eg_test_aircr;
extern i2c_regs_t eg_test_i2c1, eg_test_i2c2;
extern can_regs_t eg_test_can1;
#undef I2C1
#undef I2C2
#undef CAN1
#define I2C1 (&eg_test_i2c1)
#define I2C2 (&eg_test_i2c2)
#define CAN1 (&eg_test_can1)
#undef RCC
#undef PWR
#undef FLASH
#undef TIM2
#undef SYSTICK
#undef SCB_AIRCR
#define RCC (&eg_test_rcc)
#define PWR (&eg_test_pwr)
#define FLASH (&eg_test_flash)
#define TIM2 (&eg_test_tim2)
#define SYSTICK (&eg_test_systick)
#define SCB_AIRCR eg_test_aircr
#endif

#endif /* STM32F4_REGS_H */
