/*
 * flash_stm32.h -- erase and program of the STM32F405's offsets sector (sector 11, see
 * stm32f405.ld) per RM0090 section 3.6, for flash_log.
 */
#ifndef STM32_FLASH_STM32_H
#define STM32_FLASH_STM32_H

#include "flash_log.h"

/* A flash_log over the linker script's STORAGE region. */
void flash_stm32_log(flash_log_t *log);

#endif
