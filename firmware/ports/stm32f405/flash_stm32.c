/*
 * flash_stm32.c -- flash erase/program (RM0090 section 3.6): unlock with KEY1/KEY2, wait
 * for BSY to clear, 32-bit parallelism (VDD 2.7-3.6 V), sector erase with SER/SNB/STRT,
 * programming with PG one word at a time, error flags checked, lock again. While the
 * flash is busy the CPU stalls on instruction fetches from it (a 128 KiB erase takes 1-2
 * s: the glove pauses; flash_log makes that one erase per ~2000 saves). The data cache is
 * reset afterwards so that reads see the new contents.
 */
#include "flash_stm32.h"

#include "eg_port.h"
#include "stm32f4_regs.h"
#include "sys.h"

extern const uint8_t __storage_start[];
extern const uint8_t __storage_size[];
extern const uint8_t __storage_sector[];

/* Bounds on BSY, as times (TIM2, sys_now_us, counts through the stall): STM32F405
 * datasheet table "Flash memory programming", x32 parallelism: a 128 KiB sector erase
 * 1 s typ. / 2 s max, a word 16 us typ. / 100 us max; twice the maximum. */
#define ERASE_MAX_US 4000000u
#define PROGRAM_MAX_US 200u

static bool wait_done(uint32_t max_us)
{
    const uint32_t deadline = sys_now_us() + max_us;
    while ((FLASH->SR & FLASH_SR_BSY) != 0u) {
        if (eg_time_reached(sys_now_us(), deadline)) {
            return false;
        }
    }
    return (FLASH->SR & FLASH_SR_ERRORS) == 0u;
}

static bool unlock(void)
{
    if ((FLASH->CR & FLASH_CR_LOCK) != 0u) {
        FLASH->KEYR = FLASH_KEY1;
        FLASH->KEYR = FLASH_KEY2;
    }
    FLASH->SR = FLASH_SR_ERRORS | FLASH_SR_EOP; /* rc_w1: clear old flags */
    return (FLASH->CR & FLASH_CR_LOCK) == 0u && wait_done(ERASE_MAX_US); /* one may be running */
}

static void lock_and_flush(void)
{
    FLASH->CR = FLASH_CR_LOCK;
    const uint32_t acr = FLASH->ACR;
    FLASH->ACR = acr & ~FLASH_ACR_DCEN;
    FLASH->ACR = (acr & ~FLASH_ACR_DCEN) | FLASH_ACR_DCRST;
    FLASH->ACR = acr & ~FLASH_ACR_DCRST;
}

static bool program(void *ctx, uint32_t offset, const uint32_t *words, size_t n)
{
    (void)ctx;
    if (!unlock()) {
        lock_and_flush();
        return false;
    }
    bool ok = true;
    FLASH->CR = FLASH_CR_PSIZE_X32 | FLASH_CR_PG;
    volatile uint32_t *dst = (volatile uint32_t *)(uintptr_t)(__storage_start + offset);
    for (size_t i = 0; i < n && ok; i++) {
        dst[i] = words[i];
        __asm volatile("dsb" ::: "memory");
        ok = wait_done(PROGRAM_MAX_US);
    }
    lock_and_flush();
    return ok;
}

static bool erase(void *ctx)
{
    (void)ctx;
    if (!unlock()) {
        lock_and_flush();
        return false;
    }
    const uint32_t snb = (uint32_t)(uintptr_t)__storage_sector;
    FLASH->CR = FLASH_CR_PSIZE_X32 | FLASH_CR_SER | (snb << FLASH_CR_SNB_SHIFT);
    FLASH->CR |= FLASH_CR_STRT;
    const bool ok = wait_done(ERASE_MAX_US);
    lock_and_flush();
    return ok;
}

void flash_stm32_log(flash_log_t *log)
{
    log->base = __storage_start;
    log->size = (uint32_t)(uintptr_t)__storage_size;
    log->program = program;
    log->erase = erase;
    log->ctx = 0;
    log->erases = 0;
}
