/*
 * eg_txq.h -- the glove's transmit side, SAMPLEs first (SPEC 3.5, "Output priority"): two
 * queues of whole frames, one for SAMPLEs and one for everything else (answers, STATUS,
 * IDENTIFY, and text such as SLCAN that must keep its order). Between frames the SAMPLE
 * queue goes first, so a SAMPLE waits at most behind the one frame already half-written
 * to the link, never behind a queue of answers; a frame is never split or interleaved.
 *
 * libcanard style: no hardware, no heap, no I/O inside. The port gives the two buffers
 * (sized for its RAM) and drains the queue into its link, either in chunks through a
 * callback (eg_txq_drain) or a byte at a time from its transmit interrupt (eg_txq_pop).
 * Not reentrant: a port whose consumer is an interrupt masks it around eg_txq_put*.
 */
#ifndef EG_TXQ_H
#define EG_TXQ_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum { EG_TXQ_SAMPLES = 0, EG_TXQ_OTHERS = 1 } eg_txq_which_t;

typedef struct {
    uint8_t *buf;  /* each frame stored after its length (u16, little-endian) */
    size_t cap;
    size_t head, len;
} eg_txq_ring_t;

typedef struct {
    eg_txq_ring_t q[2];
    eg_txq_which_t cur; /* the queue of the frame on the wire, if cur_left > 0 */
    size_t cur_left;    /* bytes of that frame not yet written */
} eg_txq_t;

/* Takes up to `len` bytes; returns how many (0: the link takes no more now). */
typedef size_t (*eg_txq_write_fn)(void *ctx, const uint8_t *data, size_t len);

/* Empty queues over the port's buffers (each holds frames + 2 bytes per frame). Also
 * what a port calls when its link drops: whatever was in flight is lost with it. */
void eg_txq_init(eg_txq_t *t, uint8_t *sample_buf, size_t sample_cap, uint8_t *other_buf,
                 size_t other_cap);
/* One encoded frame as eg_output_t.write gets it (with or without its leading lone
 * 0x00): to the SAMPLE queue if it is a SAMPLE, else to the other. False, nothing
 * queued, if that queue has no room for all of it (the core then counts the drop). */
bool eg_txq_put_frame(eg_txq_t *t, const uint8_t *data, size_t len);
/* Bytes to one queue as one unit (SLCAN text: always EG_TXQ_OTHERS, in order). */
bool eg_txq_put(eg_txq_t *t, eg_txq_which_t which, const uint8_t *data, size_t len);
/* True if these bytes are a SAMPLE frame (SPEC 1: the type is the frame's second byte,
 * which COBS leaves in the first run, since version and type are never 0). */
bool eg_txq_is_sample(const uint8_t *data, size_t len);
size_t eg_txq_pending(const eg_txq_t *t);
/* Write queued bytes until `write` takes no more: the frame in flight first, then
 * SAMPLEs, then the rest. Returns the bytes written. */
size_t eg_txq_drain(eg_txq_t *t, eg_txq_write_fn write, void *ctx);
/* The next byte to send, by the same rule (for a transmit interrupt); false if empty. */
bool eg_txq_pop(eg_txq_t *t, uint8_t *out);

#ifdef __cplusplus
}
#endif
#endif /* EG_TXQ_H */
