#include "txq.h"

#include "eg_proto.h"

void egp_txq_init(egp_txq_t *t)
{
    t->q[0].head = t->q[0].len = 0;
    t->q[1].head = t->q[1].len = 0;
    t->cur = EGP_TXQ_OTHERS;
    t->cur_left = 0;
}

static void ring_push(egp_txq_ring_t *r, uint8_t b)
{
    r->buf[(r->head + r->len) % EGP_TXQ_CAP] = b;
    r->len++;
}

static uint8_t ring_pop(egp_txq_ring_t *r)
{
    uint8_t b = r->buf[r->head];
    r->head = (r->head + 1u) % EGP_TXQ_CAP;
    r->len--;
    return b;
}

bool egp_txq_put(egp_txq_t *t, egp_txq_which_t which, const uint8_t *data, size_t len)
{
    egp_txq_ring_t *r = &t->q[which];
    if (len == 0 || len > UINT16_MAX || len + 2u > EGP_TXQ_CAP - r->len) {
        return false;
    }
    ring_push(r, (uint8_t)(len & 0xFFu));
    ring_push(r, (uint8_t)(len >> 8));
    for (size_t i = 0; i < len; i++) {
        ring_push(r, data[i]);
    }
    return true;
}

bool egp_txq_put_frame(egp_txq_t *t, const uint8_t *data, size_t len)
{
    /* version and type are never 0, so the first COBS run holds at least both: the code
     * byte is >= 3 and the type is the third encoded byte. */
    size_t i = len > 0 && data[0] == 0x00u ? 1u : 0u;
    bool sample = len >= i + 3u && data[i] >= 3u && data[i + 2u] == EG_T_SAMPLE;
    return egp_txq_put(t, sample ? EGP_TXQ_SAMPLES : EGP_TXQ_OTHERS, data, len);
}

size_t egp_txq_pending(const egp_txq_t *t)
{
    return t->q[0].len + t->q[1].len;
}

size_t egp_txq_drain(egp_txq_t *t, egp_txq_write_fn write, void *ctx)
{
    size_t written = 0;
    for (;;) {
        if (t->cur_left == 0) {
            /* between frames: a SAMPLE goes before anything else waiting */
            t->cur = t->q[EGP_TXQ_SAMPLES].len > 0 ? EGP_TXQ_SAMPLES : EGP_TXQ_OTHERS;
            egp_txq_ring_t *r = &t->q[t->cur];
            if (r->len == 0) {
                return written;
            }
            t->cur_left = ring_pop(r);
            t->cur_left |= (size_t)ring_pop(r) << 8;
        }
        egp_txq_ring_t *r = &t->q[t->cur];
        size_t chunk = t->cur_left;
        if (r->head + chunk > EGP_TXQ_CAP) {
            chunk = EGP_TXQ_CAP - r->head;
        }
        ssize_t n = write(ctx, r->buf + r->head, chunk);
        if (n <= 0) {
            return written;
        }
        size_t took = (size_t)n < chunk ? (size_t)n : chunk;
        r->head = (r->head + took) % EGP_TXQ_CAP;
        r->len -= took;
        t->cur_left -= took;
        written += took;
    }
}
