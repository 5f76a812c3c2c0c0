/* The core's two-queue writer (core/eg_txq.c, included: white-box), which every port's
 * output goes through: SAMPLEs are never queued behind answers (SPEC 3.5, "Output
 * priority"); frames leave whole, never interleaved, drained in chunks (glove-sim, the
 * ESP32) or a byte at a time from a transmit interrupt (the STM32). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "eg_txq.c"
#include "eg_frame.h"

#define CAP 65536u /* per queue, as glove-sim has them */
static uint8_t g_buf[2][CAP];

static void init(eg_txq_t *q) { eg_txq_init(q, g_buf[0], CAP, g_buf[1], CAP); }

typedef struct {
    uint8_t out[4 * CAP];
    size_t n;
    size_t budget; /* bytes the link takes before it would block */
    size_t per_call;
} link_t;

static size_t link_write(void *ctx, const uint8_t *data, size_t len)
{
    link_t *l = ctx;
    size_t n = len < l->budget ? len : l->budget;
    if (l->per_call != 0 && n > l->per_call) {
        n = l->per_call;
    }
    if (n == 0) {
        return 0; /* EAGAIN */
    }
    memcpy(l->out + l->n, data, n);
    l->n += n;
    l->budget -= n;
    return n;
}

typedef struct {
    uint8_t b[1 + EG_WIRE_MAX];
    size_t n;
} wire_t;

/* A frame as eg_glove.c's emit() writes it: answers led by a lone 0x00 (SPEC 1.3). */
static wire_t frame(uint8_t type, uint8_t fill, size_t body_len, bool lead)
{
    wire_t w;
    uint8_t body[EG_BODY_MAX];
    memset(body, fill, sizeof body);
    w.b[0] = 0x00;
    size_t n = eg_frame_encode(EG_PROTOCOL_VERSION, type, body, body_len, w.b + 1, EG_WIRE_MAX);
    assert_true(n > 0);
    if (lead) {
        w.n = n + 1;
    } else {
        memmove(w.b, w.b + 1, n);
        w.n = n;
    }
    return w;
}

static void expect_out(const link_t *l, size_t at, const wire_t *w)
{
    assert_true(at + w->n <= l->n);
    assert_memory_equal(l->out + at, w->b, w->n);
}

static void test_sample_goes_before_queued_answers(void **st)
{
    (void)st;
    static eg_txq_t q;
    static link_t l;
    init(&q);
    memset(&l, 0, sizeof l);
    wire_t ack = frame(EG_T_ACK, 0x11, 60, true);
    wire_t nack = frame(EG_T_NACK, 0x22, 4, true);
    wire_t status = frame(EG_T_STATUS, 0x33, 37, false);
    wire_t smp = frame(EG_T_SAMPLE, 0x44, 26, false);
    assert_true(eg_txq_put_frame(&q, ack.b, ack.n));
    assert_true(eg_txq_put_frame(&q, nack.b, nack.n));
    assert_true(eg_txq_put_frame(&q, status.b, status.n));
    l.budget = 5; /* the ACK is half on the wire when the SAMPLE comes */
    assert_int_equal(eg_txq_drain(&q, link_write, &l), 5);
    assert_true(eg_txq_put_frame(&q, smp.b, smp.n));
    l.budget = sizeof l.out;
    eg_txq_drain(&q, link_write, &l);
    assert_int_equal(eg_txq_pending(&q), 0);
    /* the frame in flight is finished (never split), then the SAMPLE, then the rest in order */
    assert_int_equal(l.n, ack.n + smp.n + nack.n + status.n);
    expect_out(&l, 0, &ack);
    expect_out(&l, ack.n, &smp);
    expect_out(&l, ack.n + smp.n, &nack);
    expect_out(&l, ack.n + smp.n + nack.n, &status);
}

static void test_only_samples_are_classed_as_samples(void **st)
{
    (void)st;
    static eg_txq_t q;
    init(&q);
    wire_t smp = frame(EG_T_SAMPLE, 0x01, 26, false);
    wire_t smp_led = frame(EG_T_SAMPLE, 0x00, 26, true); /* zeros in the body: short runs */
    wire_t ident = frame(EG_T_IDENTIFY, 0x00, 40, true);
    wire_t empty = frame(EG_T_STATUS, 0, 0, false);
    const char slcan[] = "t1238001122334455667788\r";
    assert_true(eg_txq_put_frame(&q, smp.b, smp.n));
    assert_true(eg_txq_put_frame(&q, smp_led.b, smp_led.n));
    assert_int_equal(q.q[EG_TXQ_SAMPLES].len, smp.n + smp_led.n + 4u);
    assert_true(eg_txq_put_frame(&q, ident.b, ident.n));
    assert_true(eg_txq_put_frame(&q, empty.b, empty.n));
    assert_true(eg_txq_put(&q, EG_TXQ_OTHERS, (const uint8_t *)slcan, strlen(slcan)));
    assert_int_equal(q.q[EG_TXQ_SAMPLES].len, smp.n + smp_led.n + 4u);
    assert_int_equal(q.q[EG_TXQ_OTHERS].len, ident.n + empty.n + strlen(slcan) + 6u);
    /* not a frame: to the other queue, never dropped for it */
    const uint8_t junk[] = {0x00};
    assert_true(eg_txq_put_frame(&q, junk, sizeof junk));
    assert_int_equal(q.q[EG_TXQ_SAMPLES].len, smp.n + smp_led.n + 4u);
}

static void test_answers_filling_their_queue_do_not_refuse_samples(void **st)
{
    /* a host that does not read while commands are answered: the answer queue fills and
     * refuses whole frames; SAMPLEs are still queued, and go first */
    (void)st;
    static eg_txq_t q;
    static link_t l;
    init(&q);
    memset(&l, 0, sizeof l);
    wire_t ack = frame(EG_T_ACK, 0x55, 200, true);
    wire_t smp = frame(EG_T_SAMPLE, 0x66, 26, false);
    size_t queued = 0;
    while (eg_txq_put_frame(&q, ack.b, ack.n)) {
        queued++;
    }
    assert_true(queued > 0);
    assert_true(q.q[EG_TXQ_OTHERS].len + ack.n + 2u > CAP); /* refused whole */
    assert_int_equal(q.q[EG_TXQ_OTHERS].len, queued * (ack.n + 2u));
    assert_true(eg_txq_put_frame(&q, smp.b, smp.n));
    l.budget = sizeof l.out;
    l.per_call = 7; /* short writes, as to a pty */
    eg_txq_drain(&q, link_write, &l);
    assert_int_equal(l.n, smp.n + queued * ack.n);
    expect_out(&l, 0, &smp);
    for (size_t k = 0; k < queued; k++) {
        expect_out(&l, smp.n + k * ack.n, &ack);
    }
}

static bool at(const link_t *l, size_t p, const wire_t *w)
{
    return p + w->n <= l->n && memcmp(l->out + p, w->b, w->n) == 0;
}

static void test_rings_wrap_and_frames_stay_whole(void **st)
{
    /* more than the capacity through both queues, the link blocking at odd places: every
     * frame arrives whole, SAMPLEs in their order, answers in theirs */
    (void)st;
    static eg_txq_t q;
    static link_t l;
    init(&q);
    memset(&l, 0, sizeof l);
    size_t sent = 0, expect = 0;
    unsigned k = 0;
    while (sent < 3u * CAP) {
        wire_t smp = frame(EG_T_SAMPLE, (uint8_t)k, 26, false);
        wire_t ack = frame(EG_T_ACK, (uint8_t)~k, k % 50u, true);
        assert_true(eg_txq_put_frame(&q, smp.b, smp.n));
        assert_true(eg_txq_put_frame(&q, ack.b, ack.n));
        expect += smp.n + ack.n;
        l.budget = k * 7u % 97u + 1u;
        sent += eg_txq_drain(&q, link_write, &l);
        k++;
    }
    l.budget = sizeof l.out - l.n;
    sent += eg_txq_drain(&q, link_write, &l);
    assert_int_equal(sent, expect);
    assert_int_equal(l.n, expect);
    assert_int_equal(eg_txq_pending(&q), 0);
    /* walk the output: each step is the next SAMPLE or the next answer, whole */
    unsigned si = 0, ai = 0;
    size_t p = 0;
    while (p < l.n) {
        wire_t smp = frame(EG_T_SAMPLE, (uint8_t)si, 26, false);
        wire_t ack = frame(EG_T_ACK, (uint8_t)~ai, ai % 50u, true);
        if (si < k && at(&l, p, &smp)) {
            p += smp.n;
            si++;
        } else {
            assert_true(ai < k && at(&l, p, &ack));
            p += ack.n;
            ai++;
        }
    }
    assert_int_equal(si, k);
    assert_int_equal(ai, k);
}

/* A port's small buffers (odd sizes, so that frames wrap at every offset): popping a byte
 * at a time from an interrupt sends exactly what draining in chunks sends. */
static void test_pop_sends_what_drain_sends_through_small_buffers(void **st)
{
    (void)st;
    static uint8_t s1[97], o1[131], s2[97], o2[131];
    static eg_txq_t qd, qp;
    static link_t l;
    static uint8_t popped[4 * CAP];
    size_t n_popped = 0;
    eg_txq_init(&qd, s1, sizeof s1, o1, sizeof o1);
    eg_txq_init(&qp, s2, sizeof s2, o2, sizeof o2);
    memset(&l, 0, sizeof l);
    unsigned refused = 0;
    for (unsigned k = 0; k < 2000; k++) {
        wire_t w = k % 3u == 0 ? frame(EG_T_ACK, (uint8_t)k, k % 40u, true)
                               : frame(EG_T_SAMPLE, (uint8_t)k, 26, false);
        bool a = eg_txq_put_frame(&qd, w.b, w.n), b = eg_txq_put_frame(&qp, w.b, w.n);
        assert_int_equal(a, b);
        refused += !a;
        l.budget = k * 13u % 53u; /* on average a little less than is put */
        size_t sent = eg_txq_drain(&qd, link_write, &l);
        for (size_t i = 0; i < sent; i++) {
            assert_true(eg_txq_pop(&qp, &popped[n_popped++]));
        }
        assert_int_equal(eg_txq_pending(&qd), eg_txq_pending(&qp));
    }
    l.budget = sizeof l.out - l.n;
    eg_txq_drain(&qd, link_write, &l);
    while (eg_txq_pop(&qp, &popped[n_popped])) {
        n_popped++;
    }
    assert_true(refused > 0); /* the small buffers did fill */
    assert_int_equal(l.n, n_popped);
    assert_memory_equal(l.out, popped, n_popped);
    assert_int_equal(eg_txq_pending(&qp), 0);
    uint8_t b;
    assert_false(eg_txq_pop(&qp, &b));
}

static void test_a_full_queue_refuses_the_whole_frame(void **st)
{
    (void)st;
    static uint8_t buf[2][40];
    static eg_txq_t q;
    eg_txq_init(&q, buf[0], 40, buf[1], 40);
    wire_t smp = frame(EG_T_SAMPLE, 0x01, 26, false); /* 31 bytes + its length */
    assert_true(eg_txq_put_frame(&q, smp.b, smp.n));
    assert_false(eg_txq_put_frame(&q, smp.b, smp.n));
    assert_int_equal(q.q[EG_TXQ_SAMPLES].len, smp.n + 2u);
    assert_false(eg_txq_put(&q, EG_TXQ_OTHERS, g_buf[0], 39)); /* 39 + 2 > 40 */
    assert_true(eg_txq_put(&q, EG_TXQ_OTHERS, g_buf[0], 38));
    assert_false(eg_txq_put(&q, EG_TXQ_OTHERS, g_buf[0], 0)); /* nothing is not a frame */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sample_goes_before_queued_answers),
        cmocka_unit_test(test_only_samples_are_classed_as_samples),
        cmocka_unit_test(test_answers_filling_their_queue_do_not_refuse_samples),
        cmocka_unit_test(test_rings_wrap_and_frames_stay_whole),
        cmocka_unit_test(test_pop_sends_what_drain_sends_through_small_buffers),
        cmocka_unit_test(test_a_full_queue_refuses_the_whole_frame),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
