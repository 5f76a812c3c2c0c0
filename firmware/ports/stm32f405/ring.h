/*
 * ring.h -- single-producer single-consumer byte ring for an interrupt and the main
 * loop. The size is a power of two; head and tail are free-running 16-bit counters, each
 * written by one side only, so neither side needs to disable interrupts for itself.
 */
#ifndef STM32_RING_H
#define STM32_RING_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef struct {
    uint8_t *buf;
    uint16_t mask;          /* size - 1 */
    volatile uint16_t head; /* written by the producer */
    volatile uint16_t tail; /* written by the consumer */
} ring_t;

static inline void ring_init(ring_t *r, uint8_t *buf, uint16_t size_pow2)
{
    r->buf = buf;
    r->mask = (uint16_t)(size_pow2 - 1u);
    r->head = 0u;
    r->tail = 0u;
}
static inline uint16_t ring_used(const ring_t *r) { return (uint16_t)(r->head - r->tail); }
static inline uint16_t ring_free(const ring_t *r)
{
    return (uint16_t)(r->mask + 1u - ring_used(r));
}
static inline bool ring_put(ring_t *r, uint8_t b)
{
    if (ring_free(r) == 0u) {
        return false;
    }
    r->buf[r->head & r->mask] = b;
    __asm volatile("" ::: "memory"); /* the byte before the index */
    r->head = (uint16_t)(r->head + 1u);
    return true;
}
static inline bool ring_get(ring_t *r, uint8_t *b)
{
    if (ring_used(r) == 0u) {
        return false;
    }
    *b = r->buf[r->tail & r->mask];
    __asm volatile("" ::: "memory");
    r->tail = (uint16_t)(r->tail + 1u);
    return true;
}

#endif /* STM32_RING_H */
