/*
 * flash_log.c -- the append-only record log of flash_log.h. Pure logic (no registers),
 * also built for the host by tests/firmware.
 */
#include "flash_log.h"

#include <string.h>

#define MARK(slot) ((uint8_t)(0xA0u | (slot)))

static bool entry_erased(const flash_log_t *f, uint32_t off)
{
    for (uint32_t i = 0; i < FLASH_LOG_ENTRY; i++) {
        if (f->base[off + i] != 0xFFu) {
            return false;
        }
    }
    return true;
}

static bool entry_valid(const flash_log_t *f, uint32_t off, uint8_t slot)
{
    return f->base[off + 31u] == MARK(slot) && f->base[off + 30u] <= FLASH_LOG_PAYLOAD;
}

/* Newest committed entry of `slot`, or -1. Also reports where the next entry goes. */
static int32_t find(const flash_log_t *f, uint8_t slot, uint32_t *next)
{
    int32_t found = -1;
    uint32_t end = 0;
    for (uint32_t off = 0; off + FLASH_LOG_ENTRY <= f->size; off += FLASH_LOG_ENTRY) {
        if (entry_erased(f, off)) {
            continue;
        }
        end = off + FLASH_LOG_ENTRY;
        if (entry_valid(f, off, slot)) {
            found = (int32_t)off;
        }
    }
    if (next != NULL) {
        *next = end;
    }
    return found;
}

static bool append(flash_log_t *f, uint32_t off, uint8_t slot, const uint8_t *buf, size_t len)
{
    uint8_t e[FLASH_LOG_ENTRY];
    memset(e, 0xFF, sizeof e);
    memcpy(e, buf, len);
    e[30] = (uint8_t)len;
    e[31] = MARK(slot);
    uint32_t w[FLASH_LOG_ENTRY / 4u];
    memcpy(w, e, sizeof w);
    /* Data first, the word with the commit mark last. */
    if (!f->program(f->ctx, off, w, 7u) || !f->program(f->ctx, off + 28u, &w[7], 1u)) {
        return false;
    }
    return memcmp((const void *)(f->base + off), e, sizeof e) == 0; /* verify */
}

size_t flash_log_load(void *ctx, uint8_t slot, uint8_t *buf, size_t cap)
{
    const flash_log_t *f = ctx;
    if (slot >= FLASH_LOG_SLOTS) {
        return 0;
    }
    const int32_t off = find(f, slot, NULL);
    if (off < 0) {
        return 0;
    }
    size_t n = f->base[(uint32_t)off + 30u];
    if (n > cap) {
        n = cap;
    }
    for (size_t i = 0; i < n; i++) {
        buf[i] = f->base[(uint32_t)off + i];
    }
    return n;
}

bool flash_log_save(void *ctx, uint8_t slot, const uint8_t *buf, size_t len)
{
    flash_log_t *f = ctx;
    if (slot >= FLASH_LOG_SLOTS || len > FLASH_LOG_PAYLOAD) {
        return false;
    }
    uint32_t next;
    (void)find(f, slot, &next);
    if (next + FLASH_LOG_ENTRY <= f->size) {
        return append(f, next, slot, buf, len);
    }
    /* Full: keep the newest record of every other slot, erase, write them back. */
    uint8_t keep[FLASH_LOG_SLOTS][FLASH_LOG_PAYLOAD];
    size_t keep_len[FLASH_LOG_SLOTS];
    for (uint8_t s = 0; s < FLASH_LOG_SLOTS; s++) {
        keep_len[s] = s == slot ? 0u : flash_log_load(f, s, keep[s], FLASH_LOG_PAYLOAD);
    }
    f->erases++;
    if (!f->erase(f->ctx)) {
        return false;
    }
    uint32_t off = 0;
    for (uint8_t s = 0; s < FLASH_LOG_SLOTS; s++) {
        if (keep_len[s] > 0u) {
            if (!append(f, off, s, keep[s], keep_len[s])) {
                return false;
            }
            off += FLASH_LOG_ENTRY;
        }
    }
    return append(f, off, slot, buf, len);
}
