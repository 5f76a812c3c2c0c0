#include "eg_txq.h"

#include "eg_proto.h"

void eg_txq_init(eg_txq_t *t, uint8_t *sample_buf, size_t sample_cap, uint8_t *other_buf,
                 size_t other_cap)
{
    t->q[EG_TXQ_SAMPLES] = (eg_txq_ring_t){.buf = sample_buf, .cap = sample_cap};
    t->q[EG_TXQ_OTHERS] = (eg_txq_ring_t){.buf = other_buf, .cap = other_cap};
    t->cur = EG_TXQ_OTHERS;
    t->cur_left = 0;
}

static size_t wrap(const eg_txq_ring_t *r, size_t i)
{
    return i >= r->cap ? i - r->cap : i; /* i < 2 * cap: no division on a Cortex-M0 */
}

static void ring_push(eg_txq_ring_t *r, uint8_t b)
{
    r->buf[wrap(r, r->head + r->len)] = b;
    r->len++;
}

static uint8_t ring_pop(eg_txq_ring_t *r)
{
    uint8_t b = r->buf[r->head];
    r->head = wrap(r, r->head + 1u);
    r->len--;
    return b;
}

bool eg_txq_put(eg_txq_t *t, eg_txq_which_t which, const uint8_t *data, size_t len)
{
    eg_txq_ring_t *r = &t->q[which];
    if (len == 0 || len > UINT16_MAX || r->len > r->cap || len + 2u > r->cap - r->len) {
        return false;
    }
    ring_push(r, (uint8_t)(len & 0xFFu));
    ring_push(r, (uint8_t)(len >> 8));
    for (size_t i = 0; i < len; i++) {
        ring_push(r, data[i]);
    }
    return true;
}

bool eg_txq_is_sample(const uint8_t *data, size_t len)
{
    /* version and type are never 0, so the first COBS run holds at least both: its code
     * byte is >= 3 and the type is the third encoded byte */
    size_t i = len > 0 && data[0] == 0x00u ? 1u : 0u;
    return len >= i + 3u && data[i] >= 3u && data[i + 2u] == EG_T_SAMPLE;
}

bool eg_txq_put_frame(eg_txq_t *t, const uint8_t *data, size_t len)
{
    return eg_txq_put(t, eg_txq_is_sample(data, len) ? EG_TXQ_SAMPLES : EG_TXQ_OTHERS, data,
                      len);
}

size_t eg_txq_pending(const eg_txq_t *t)
{
    return t->q[0].len + t->q[1].len;
}

/* Between frames, pick the next one (a SAMPLE before anything else waiting); false if
 * nothing is queued. */
static bool next_frame(eg_txq_t *t)
{
    if (t->cur_left > 0) {
        return true;
    }
    t->cur = t->q[EG_TXQ_SAMPLES].len > 0 ? EG_TXQ_SAMPLES : EG_TXQ_OTHERS;
    eg_txq_ring_t *r = &t->q[t->cur];
    if (r->len == 0) {
        return false;
    }
    t->cur_left = ring_pop(r);
    t->cur_left |= (size_t)ring_pop(r) << 8;
    return true;
}

size_t eg_txq_drain(eg_txq_t *t, eg_txq_write_fn write, void *ctx)
{
    size_t written = 0;
    for (;;) {
        const bool fresh = t->cur_left == 0;
        if (!next_frame(t)) {
            break;
        }
        eg_txq_ring_t *r = &t->q[t->cur];
        size_t chunk = t->cur_left;
        if (r->head + chunk > r->cap) {
            chunk = r->cap - r->head; /* up to the end of the buffer, then from its start */
        }
        size_t took = write(ctx, r->buf + r->head, chunk);
        if (took == 0) {
            if (fresh) { /* put the length back: the choice is made again next time, and
                          * the queue holds what eg_txq_pop would leave in it */
                r->head = r->head >= 2u ? r->head - 2u : r->head + r->cap - 2u;
                r->len += 2u;
                t->cur_left = 0;
            }
            break;
        }
        took = took < chunk ? took : chunk;
        r->head = wrap(r, r->head + took);
        r->len -= took;
        t->cur_left -= took;
        written += took;
    }
    return written;
}

bool eg_txq_pop(eg_txq_t *t, uint8_t *out)
{
    if (!next_frame(t)) {
        return false;
    }
    *out = ring_pop(&t->q[t->cur]);
    t->cur_left--;
    return true;
}
