/*
 * glove-sim's transmit side: two queues of whole frames, SAMPLEs first (SPEC 3.5,
 * "Samples first"). A SAMPLE waits at most behind the one frame already half-written
 * to the link, never behind a queue of answers. No I/O inside: the drain takes the
 * writer as a callback.
 */
#ifndef EGP_TXQ_H
#define EGP_TXQ_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#define EGP_TXQ_CAP 65536u /* per queue, like a generous UART DMA buffer */

typedef enum { EGP_TXQ_SAMPLES = 0, EGP_TXQ_OTHERS = 1 } egp_txq_which_t;

typedef struct {
    uint8_t buf[EGP_TXQ_CAP]; /* each frame stored after its length (u16, little-endian) */
    size_t head, len;
} egp_txq_ring_t;

typedef struct {
    egp_txq_ring_t q[2];
    egp_txq_which_t cur; /* the queue of the frame on the wire, if cur_left > 0 */
    size_t cur_left;     /* bytes of that frame not yet written */
} egp_txq_t;

/* `write` returns the bytes it took (<= len), 0 or -1 when the link takes no more now. */
typedef ssize_t (*egp_txq_write_fn)(void *ctx, const uint8_t *data, size_t len);

void egp_txq_init(egp_txq_t *t);
/* One encoded frame (with or without its leading 0x00): to the SAMPLE queue if its type
 * is SAMPLE (SPEC 1: the second byte of the frame, the COBS code byte's run), else to the
 * other. False, nothing queued, if that queue has no room for all of it. */
bool egp_txq_put_frame(egp_txq_t *t, const uint8_t *data, size_t len);
/* Bytes that are not frames (SLCAN text) keep their order: always the other queue. */
bool egp_txq_put(egp_txq_t *t, egp_txq_which_t which, const uint8_t *data, size_t len);
size_t egp_txq_pending(const egp_txq_t *t);
/* Write queued bytes until `write` stops taking them: the frame in flight first, then
 * SAMPLEs, then the rest. Returns the bytes written. */
size_t egp_txq_drain(egp_txq_t *t, egp_txq_write_fn write, void *ctx);

#endif
