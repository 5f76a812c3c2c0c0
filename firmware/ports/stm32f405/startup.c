/*
 * startup.c -- reset and vector table for the STM32F405 (no vendor startup code).
 *
 * Reset_Handler: enable the FPU (the image is built for the hard-float ABI), copy .data
 * from flash, zero .bss, call main. Every exception and interrupt not handled by the port
 * goes to Default_Handler, which resets the chip: a glove that faults comes back with a
 * fresh IDENTIFY instead of hanging silently. The vector table lists the Cortex-M4
 * exceptions and the 82 STM32F405 interrupts (RM0090 table 61) up to FPU (81).
 */
#include <stdint.h>

#include "stm32f4_regs.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);

void Reset_Handler(void);
void Default_Handler(void);

void Reset_Handler(void)
{
    SCB_CPACR |= (0xFu << 20); /* CP10, CP11: full access */
    __asm volatile("dsb\n isb" ::: "memory");
    const uint32_t *src = &_sidata;
    for (uint32_t *dst = &_sdata; dst < &_edata;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &_sbss; dst < &_ebss;) {
        *dst++ = 0u;
    }
    (void)main();
    for (;;) {
        SCB_AIRCR = SCB_AIRCR_SYSRESET;
    }
}

void Default_Handler(void)
{
    for (;;) {
        SCB_AIRCR = SCB_AIRCR_SYSRESET;
    }
}

/* Handlers the port may define; the others stay on Default_Handler. */
#define WEAK_ALIAS __attribute__((weak, alias("Default_Handler")))
void NMI_Handler(void) WEAK_ALIAS;
void HardFault_Handler(void) WEAK_ALIAS;
void MemManage_Handler(void) WEAK_ALIAS;
void BusFault_Handler(void) WEAK_ALIAS;
void UsageFault_Handler(void) WEAK_ALIAS;
void SVC_Handler(void) WEAK_ALIAS;
void DebugMon_Handler(void) WEAK_ALIAS;
void PendSV_Handler(void) WEAK_ALIAS;
void SysTick_Handler(void) WEAK_ALIAS;
void CAN1_TX_IRQHandler(void) WEAK_ALIAS;
void CAN1_RX0_IRQHandler(void) WEAK_ALIAS;
void USART1_IRQHandler(void) WEAK_ALIAS;

#define N_IRQ 82
typedef void (*vector_t)(void);

#define D Default_Handler
__attribute__((section(".isr_vector"), used)) const vector_t g_vectors[16 + N_IRQ] = {
    (vector_t)(uintptr_t)&_estack, Reset_Handler, NMI_Handler, HardFault_Handler,
    MemManage_Handler, BusFault_Handler, UsageFault_Handler, 0, 0, 0, 0, SVC_Handler,
    DebugMon_Handler, 0, PendSV_Handler, SysTick_Handler,
    /* interrupts 0.. (RM0090 table 61): CAN1_TX 19, CAN1_RX0 20, USART1 37 */
    /*  0 */ D, D, D, D, D, D, D, D,
    /*  8 */ D, D, D, D, D, D, D, D,
    /* 16 */ D, D, D, CAN1_TX_IRQHandler, CAN1_RX0_IRQHandler, D, D, D,
    /* 24 */ D, D, D, D, D, D, D, D,
    /* 32 */ D, D, D, D, D, USART1_IRQHandler, D, D,
    /* 40 */ D, D, D, D, D, D, D, D,
    /* 48 */ D, D, D, D, D, D, D, D,
    /* 56 */ D, D, D, D, D, D, D, D,
    /* 64 */ D, D, D, D, D, D, D, D,
    /* 72 */ D, D, D, D, D, D, D, D,
    /* 80 */ D, D,
};
#undef D
