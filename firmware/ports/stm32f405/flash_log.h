/*
 * flash_log.h -- small records kept in one erasable NOR-flash sector as an append-only
 * log: behind eg_storage_t, one slot per sensor.
 *
 * Entry (32 bytes, 8 words): bytes 0..29 the record (the core's 30-byte offsets record,
 * shorter ones 0xFF-padded), byte 30 its length, byte 31 the commit mark 0xA0 | slot.
 * Words 0..6 are programmed first and word 7 (with the mark) last, so an entry torn by a
 * power loss has no mark and is ignored. load() returns the newest committed entry of the
 * slot; save() appends after the last used entry. When the sector is full it is erased
 * and the newest entry of every other slot is written back first (a power loss during
 * that rewrite loses those records: the core then starts with the chip's defaults).
 *
 * Flash-agnostic: the sector is read through `base` (memory-mapped) and changed through
 * `program` (32-bit words, bits only 1 -> 0) and `erase` (all bytes 0xFF). The board
 * uses the STM32F405's sector 11 (flash_stm32.c); the QEMU image and tests/firmware use
 * RAM with the same NOR semantics.
 */
#ifndef STM32_FLASH_LOG_H
#define STM32_FLASH_LOG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define FLASH_LOG_ENTRY 32u
#define FLASH_LOG_PAYLOAD 30u
#define FLASH_LOG_SLOTS 2u

typedef struct {
    const volatile uint8_t *base;
    uint32_t size; /* a multiple of FLASH_LOG_ENTRY */
    bool (*program)(void *ctx, uint32_t offset, const uint32_t *words, size_t n);
    bool (*erase)(void *ctx);
    void *ctx;
    uint32_t erases; /* statistics */
} flash_log_t;

size_t flash_log_load(void *ctx, uint8_t slot, uint8_t *buf, size_t cap);
bool flash_log_save(void *ctx, uint8_t slot, const uint8_t *buf, size_t len);

#endif /* STM32_FLASH_LOG_H */
