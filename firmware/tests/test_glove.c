/* The glove application (eg_glove) against two simulated BNO055s on a virtual clock:
 * boot, the sampler's timing, every command, every malformed command (from the vectors),
 * sensor faults, persistence, and output overflow. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "eg_glove.h"
#include "eg_txq.h"
#include "egsim_bno055.h"
#include "eg_i2c_gap.h"
#include "eg_vectors.h"
#include "eg_vectors.inc"

#define MAX_FRAMES 4096

typedef struct {
    uint8_t data[EG_FRAME_MAX];
    size_t len;
    uint32_t at_us;
    bool led;               /* its write began with a lone 0x00 right before it */
} frame_t;

typedef struct {
    uint32_t t;
    egsim_bno055_t sim[2];
    eg_i2c_gap_t gap[2];      /* the idle time between writes, as every port keeps it */
    egsim_constant_motion_t motion[2];
    eg_clock_t clock;
    eg_glove_t glove;
    eg_glove_config_t cfg;
    eg_rx_t out_rx;
    frame_t frames[MAX_FRAMES];
    size_t n_frames;
    size_t wire_bytes;
    bool out_full;          /* the output refuses everything */
    uint8_t store[2][64];
    size_t store_len[2];
    uint8_t first_bytes[4];
    size_t mark;            /* frame count when the last command was sent */
    uint8_t prev_byte;      /* the last byte written */
    long frame_start;       /* index in the current write where a frame began, -1: earlier */
} rig_t;

static rig_t R;

static uint32_t now(void *ctx) { return ((rig_t *)ctx)->t; }
static void stall(void *ctx, uint32_t us) { ((rig_t *)ctx)->t += us; }

static bool out(void *ctx, const uint8_t *d, size_t n)
{
    rig_t *r = ctx;
    if (r->out_full) {
        return false;
    }
    r->frame_start = -1;
    for (size_t i = 0; i < n; i++) {
        if (r->wire_bytes < sizeof r->first_bytes) {
            r->first_bytes[r->wire_bytes] = d[i];
        }
        if (d[i] != 0x00 && (r->prev_byte == 0x00 || r->wire_bytes == 0)) {
            r->frame_start = (long)i;
        }
        r->prev_byte = d[i];
        r->wire_bytes++;
        eg_rx_event_t ev = eg_rx_push(&r->out_rx, d[i]);
        assert_true(ev == EG_RX_NONE || ev == EG_RX_FRAME);
        if (ev == EG_RX_FRAME && r->n_frames < MAX_FRAMES) {
            frame_t *f = &r->frames[r->n_frames++];
            memcpy(f->data, r->out_rx.frame, r->out_rx.frame_len);
            f->len = r->out_rx.frame_len;
            f->at_us = r->t;
            f->led = r->frame_start == 1 && d[0] == 0x00;
        }
    }
    return true;
}

static size_t load(void *ctx, uint8_t slot, uint8_t *buf, size_t cap)
{
    rig_t *r = ctx;
    size_t n = r->store_len[slot] < cap ? r->store_len[slot] : cap;
    memcpy(buf, r->store[slot], n);
    return n;
}

static bool save(void *ctx, uint8_t slot, const uint8_t *buf, size_t len)
{
    rig_t *r = ctx;
    if (len > sizeof r->store[0]) {
        return false;
    }
    memcpy(r->store[slot], buf, len);
    r->store_len[slot] = len;
    return true;
}

static uint32_t g_stretch_us = 20;

/* Start a glove; keeps the storage contents of the previous rig (a power cycle). */
static void boot(uint32_t t0, uint16_t first_seq)
{
    uint8_t store[2][64];
    size_t store_len[2];
    memcpy(store, R.store, sizeof store);
    memcpy(store_len, R.store_len, sizeof store_len);
    memset(&R, 0, sizeof R);
    memcpy(R.store, store, sizeof store);
    memcpy(R.store_len, store_len, sizeof store_len);
    R.t = t0;
    R.clock = (eg_clock_t){.ctx = &R, .now_us = now};
    eg_rx_init(&R.out_rx, true);
    const double qh[4] = {0.9238795, 0.0, 0.3826834, 0.0}; /* 45 deg about y */
    const double qf[4] = {1.0, 0.0, 0.0, 0.0};
    for (int s = 0; s < 2; s++) {
        egsim_bno055_config_t sc;
        egsim_bno055_config_defaults(&sc);
        sc.clock = &R.clock;
        sc.stall = stall;
        sc.stall_ctx = &R;
        sc.stretch_us = g_stretch_us;
        sc.motion = egsim_motion_constant(&R.motion[s], s == 0 ? qh : qf);
        egsim_bno055_init(&R.sim[s], &sc);
        eg_i2c_gap_init(&R.gap[s], egsim_bno055_bus(&R.sim[s]), &R.clock);
        R.gap[s].wait_us = stall;
        R.gap[s].wait_ctx = &R;
        R.cfg.bus[s] = eg_i2c_gap_bus(&R.gap[s]);
        R.cfg.sensor[s] = (eg_bno055_config_t){.address = 0x28, .placement = 1};
    }
    R.cfg.clock = R.clock;
    R.cfg.output = (eg_output_t){.ctx = &R, .write = out};
    R.cfg.storage = (eg_storage_t){.ctx = &R, .load = load, .save = save};
    R.cfg.board_name = "test-rig";
    R.cfg.first_seq = first_seq;
    eg_glove_init(&R.glove, &R.cfg);
}

/* Advance the virtual clock in 100 us steps, polling the glove. */
static void run_for(uint32_t us)
{
    uint32_t end = R.t + us;
    while (!eg_time_reached(R.t, end)) {
        R.t += 100;
        eg_glove_poll(&R.glove);
    }
}

static void send_cmd(uint8_t type, const uint8_t *body, size_t len)
{
    uint8_t wire[EG_WIRE_MAX];
    size_t n = eg_frame_encode(1, type, body, len, wire, sizeof wire);
    assert_true(n > 0);
    R.mark = R.n_frames;
    eg_glove_rx(&R.glove, wire, n);
}

/* The first frame of `type` at or after index `from`; NULL if none. */
static const frame_t *find(uint8_t type, size_t from)
{
    for (size_t i = from; i < R.n_frames; i++) {
        if (R.frames[i].data[1] == type) {
            return &R.frames[i];
        }
    }
    return NULL;
}

/* Run until an ACK or NACK with this token appears (at most `budget_us`). */
static const frame_t *answer(uint8_t token, uint32_t budget_us)
{
    size_t from = R.mark;
    for (uint32_t waited = 0; waited <= budget_us; waited += 1000) {
        for (size_t i = from; i < R.n_frames; i++) {
            const uint8_t *f = R.frames[i].data;
            if ((f[1] == EG_T_ACK || f[1] == EG_T_NACK) && f[2] == token) {
                return &R.frames[i];
            }
        }
        run_for(1000);
    }
    return NULL;
}

static void sample_at(const frame_t *f, eg_sample_t *s)
{
    const uint8_t *b = f->data + 2;
    s->seq = (uint16_t)(b[0] | b[1] << 8);
    s->t_us = (uint32_t)b[2] | (uint32_t)b[3] << 8 | (uint32_t)b[4] << 16 | (uint32_t)b[5] << 24;
    for (int k = 0; k < 2; k++) {
        const uint8_t *p = b + 6 + 10 * k;
        for (int j = 0; j < 4; j++) {
            s->sensor[k].quat[j] = (int16_t)(p[2 * j] | p[2 * j + 1] << 8);
        }
        s->sensor[k].calib_stat = p[8];
        s->sensor[k].flags = p[9];
    }
}

/* ---- boot and sampling ----------------------------------------------------------------- */

static void test_boot_sends_delimiter_then_identify(void **st)
{
    (void)st;
    boot(1000, 0);
    assert_int_equal(R.first_bytes[0], 0x00);
    assert_true(R.n_frames >= 1);
    assert_int_equal(R.frames[0].data[1], EG_T_IDENTIFY);
    assert_memory_equal(R.frames[0].data + 2 + 16, "test-rig", 8);
}

/* SPEC 1.3: every answer is led by a lone 0x00 in the same write, so a host that joined
 * mid-frame decodes it at once; samples, status and the boot IDENTIFY are not. */
static void test_answers_are_led_by_a_delimiter(void **st)
{
    (void)st;
    boot(1000, 0);
    run_for(30000);
    const uint8_t identify[] = {1};
    send_cmd(EG_C_IDENTIFY, identify, sizeof identify);
    const frame_t *ack = answer(1, 10000);
    assert_non_null(ack);
    assert_int_equal(ack->data[1], EG_T_ACK);
    assert_true(ack->led);
    const uint8_t short_rate[] = {2, 50}; /* a byte short: NACK */
    send_cmd(EG_C_SET_RATE, short_rate, sizeof short_rate);
    const frame_t *nack = answer(2, 10000);
    assert_non_null(nack);
    assert_int_equal(nack->data[1], EG_T_NACK);
    assert_true(nack->led);
    size_t samples = 0;
    for (size_t i = 0; i < R.n_frames; i++) {
        const uint8_t t = R.frames[i].data[1];
        if (t == EG_T_SAMPLE || t == EG_T_STATUS || t == EG_T_IDENTIFY) {
            assert_false(R.frames[i].led);
            samples += t == EG_T_SAMPLE;
        }
    }
    assert_true(samples >= 2);
}

static void test_streams_from_power_up_and_sensors_become_valid(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(300000);
    const frame_t *f = find(EG_T_SAMPLE, 0);
    assert_non_null(f);
    eg_sample_t s;
    sample_at(f, &s);
    assert_int_equal(s.sensor[0].flags & EG_FLAG_VALID, 0); /* still booting */
    assert_true(s.sensor[0].flags & EG_FLAG_CONFIGURING);
    run_for(900000);
    sample_at(find(EG_T_SAMPLE, R.n_frames - 3), &s);
    assert_true(s.sensor[0].flags & EG_FLAG_VALID);
    assert_true(s.sensor[1].flags & EG_FLAG_VALID);
    /* 45 degrees about y: w = x... quaternion (0.92388, 0, 0.38268, 0) * 2^14 */
    assert_in_range(s.sensor[0].quat[0], 15135, 15137);
    assert_in_range(s.sensor[0].quat[2], 6269, 6270);
    assert_int_equal(s.sensor[1].quat[0], 16384);
}

static void test_sampling_period_and_sequence_across_wraps(void **st)
{
    (void)st;
    boot(0xFFFFFFFFu - 2000000u, 65500); /* both wrap during the run */
    run_for(3000000);
    eg_sample_t prev, cur;
    size_t n = 0;
    bool have = false;
    for (size_t i = 0; i < R.n_frames; i++) {
        if (R.frames[i].data[1] != EG_T_SAMPLE) {
            continue;
        }
        sample_at(&R.frames[i], &cur);
        if (have) {
            assert_int_equal((uint16_t)(prev.seq + 1), cur.seq);
            uint32_t dt = cur.t_us - prev.t_us; /* modulo 2^32 */
            assert_in_range(dt, 9900, 10100);
        } else {
            assert_int_equal(cur.seq, 65500);
        }
        prev = cur;
        have = true;
        n++;
    }
    assert_in_range(n, 298, 301);
    assert_true(prev.seq < 300); /* it wrapped */
}

/* A loop that stalls for several periods skips them and keeps the sampling grid's phase. */
static void test_a_stall_skips_periods_and_keeps_the_grid(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    eg_sample_t before, s;
    sample_at(find(EG_T_SAMPLE, R.n_frames - 2), &before); /* on the grid */
    size_t from = R.n_frames;
    R.t += 37000; /* the main loop was stuck for 37 ms */
    run_for(200000);
    int n = 0;
    for (size_t i = from; i < R.n_frames; i++) {
        if (R.frames[i].data[1] != EG_T_SAMPLE) {
            continue;
        }
        sample_at(&R.frames[i], &s);
        assert_int_equal((uint16_t)(before.seq + 1 + n), s.seq); /* no burst, no gap */
        if (n++ == 0) {
            assert_true(s.t_us - before.t_us >= 37000); /* the late one says when it was read */
            continue;
        }
        /* after it, every sample is back on the grid of the samples before the stall
         * (within the test's 100 us poll step) */
        uint32_t off = (s.t_us - before.t_us) % 10000u;
        off = off > 5000u ? 10000u - off : off; /* either side: `before` may be late itself */
        assert_true(off <= 200u);
    }
    assert_in_range(n, 19, 21); /* the late one + 200 ms at 100 Hz; skipped periods are not sent */
}

static void test_status_about_once_a_second(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(5050000);
    size_t n = 0;
    for (size_t i = 0; i < R.n_frames; i++) {
        n += R.frames[i].data[1] == EG_T_STATUS;
    }
    assert_int_equal(n, 5);
    const frame_t *f = NULL;
    for (size_t i = 0; i < R.n_frames; i++) {
        if (R.frames[i].data[1] == EG_T_STATUS) {
            f = &R.frames[i]; /* the last one */
        }
    }
    assert_non_null(f);
    const uint8_t *b = f->data + 2;
    uint32_t uptime = (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16;
    assert_in_range(uptime, 4990, 5010);
    assert_int_equal(b[10], 1);          /* streaming */
    assert_int_equal(b[11 + 0], 5);      /* hand SYS_STATUS: fusion running */
    assert_int_equal(b[11 + 3], 0x0C);   /* OPR_MODE NDOF */
    assert_int_equal(b[11 + 5], EG_BNO055_RUNNING);
}

static void test_set_rate_changes_the_period(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(100000);
    const uint8_t body[] = {7, 25, 0};
    send_cmd(EG_C_SET_RATE, body, sizeof body);
    const frame_t *a = answer(7, 1000);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_ACK);
    size_t from = R.n_frames;
    run_for(1000000);
    size_t n = 0;
    for (size_t i = from; i < R.n_frames; i++) {
        n += R.frames[i].data[1] == EG_T_SAMPLE;
    }
    assert_in_range(n, 24, 26);
}

static void test_stop_pauses_samples_but_not_status_and_start_resumes(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(200000);
    eg_sample_t before, after;
    const uint8_t stop[] = {3};
    send_cmd(EG_C_STOP, stop, 1);
    assert_int_equal(answer(3, 1000)->data[1], EG_T_ACK);
    size_t from = R.n_frames;
    sample_at(find(EG_T_SAMPLE, from > 40 ? from - 40 : 0), &before);
    run_for(2000000);
    assert_null(find(EG_T_SAMPLE, from));
    assert_non_null(find(EG_T_STATUS, from));
    const uint8_t start[] = {4};
    send_cmd(EG_C_START, start, 1);
    assert_int_equal(answer(4, 1000)->data[1], EG_T_ACK);
    run_for(50000);
    const frame_t *f = find(EG_T_SAMPLE, from);
    assert_non_null(f);
    sample_at(f, &after);
    assert_true(after.seq > before.seq); /* seq continues: no numbers used while stopped */
}

/* ---- commands ------------------------------------------------------------------------- */

static void test_every_malformed_command_gets_its_nack(void **st)
{
    (void)st;
    assert_true(egv_invalid_count >= 15);
    for (size_t i = 0; i < egv_invalid_count; i++) {
        const egv_invalid_t *v = &egv_invalid[i];
        boot(0, 0);
        size_t from = R.n_frames;
        eg_glove_rx(&R.glove, v->wire, v->wire_len);
        const frame_t *f = find(EG_T_NACK, from);
        if (f == NULL) {
            fail_msg("%s: no NACK", v->name);
        }
        uint8_t wire[EG_WIRE_MAX];
        size_t n = eg_frame_encode(1, EG_T_NACK, f->data + 2, f->len - 4, wire, sizeof wire);
        /* the vector holds what the device sends: the lone 0x00 (SPEC 1.3), then the NACK */
        if (n + 1 != v->response_len || v->response[0] != 0 ||
            memcmp(wire, v->response + 1, n) != 0) {
            fail_msg("%s: NACK %02x %02x %02x %02x differs from the vector", v->name,
                     f->data[2], f->data[3], f->data[4], f->data[5]);
        }
    }
}

static void test_identify_answers_with_the_identify_record(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    const uint8_t body[] = {9};
    send_cmd(EG_C_IDENTIFY, body, 1);
    const frame_t *a = answer(9, 1000);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_ACK);
    assert_int_equal(a->data[3], EG_C_IDENTIFY);
    const uint8_t *id = a->data + 4;
    assert_int_equal(id[3], 1);                 /* protocol version */
    assert_int_equal(id[4] | id[5] << 8, 100);  /* rate */
    assert_int_equal(id[7], 0xA0);              /* hand CHIP_ID */
    assert_int_equal(id[11], 0xA0);             /* forearm CHIP_ID */
    assert_int_equal(id[8] | id[9] << 8, EGSIM_BNO055_SW_REV_ID);
    assert_int_equal(id[15], 8);
}

static void test_write_then_read_offsets_round_trip(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    uint8_t body[24] = {21, 1};
    for (int i = 0; i < 22; i++) {
        body[2 + i] = (uint8_t)(3 * i + 1);
    }
    send_cmd(EG_C_WRITE_OFFSETS, body, sizeof body);
    const frame_t *a = answer(21, 200000);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_ACK);
    /* the chip holds them (written in CONFIG mode) */
    for (int i = 0; i < 22; i++) {
        assert_int_equal(egsim_bno055_peek(&R.sim[1], 0, (uint8_t)(0x55 + i)), body[2 + i]);
    }
    const uint8_t rd[] = {22, 1};
    send_cmd(EG_C_READ_OFFSETS, rd, sizeof rd);
    a = answer(22, 200000);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_ACK);
    assert_int_equal(a->data[4], 1);
    assert_memory_equal(a->data + 5, body + 2, 22);
}

/* A slow bus (long clock stretching) delays the end of the OPR_MODE write, and the chip
 * counts its mode-switch time from there: the driver's waits must allow for that, or the
 * CONFIG-only offset writes land too early and are silently ignored. */
static void test_offsets_reach_the_chip_on_a_slow_bus(void **st)
{
    (void)st;
    for (uint32_t stretch = 0; stretch <= 1500; stretch += 300) {
        g_stretch_us = stretch;
        boot(0, 0);
        run_for(1500000);
        /* both sensors at once: one driver's transfers delay the other's OPR_MODE write
         * past the time its poll started */
        uint8_t body[2][24] = {{90, 0}, {91, 1}};
        for (int k = 0; k < 2; k++) {
            for (int i = 0; i < 22; i++) {
                body[k][2 + i] = (uint8_t)(0x70 + i + k);
            }
            send_cmd(EG_C_WRITE_OFFSETS, body[k], sizeof body[k]);
        }
        R.mark = 0;
        for (int k = 0; k < 2; k++) {
            const frame_t *a = answer((uint8_t)(90 + k), 300000);
            assert_non_null(a);
            assert_int_equal(a->data[1], EG_T_ACK);
            for (int i = 0; i < 22; i++) {
                if (egsim_bno055_peek(&R.sim[k], 0, (uint8_t)(0x55 + i)) != body[k][2 + i]) {
                    fail_msg("stretch %u us: sensor %d offset byte %d not written", stretch, k, i);
                }
            }
        }
    }
    g_stretch_us = 20;
}

static void test_forearm_keeps_streaming_while_hand_is_in_config_mode(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    uint8_t body[24] = {30, 0};
    size_t from = R.n_frames;
    send_cmd(EG_C_WRITE_OFFSETS, body, sizeof body);
    assert_non_null(answer(30, 200000));
    bool hand_paused = false;
    eg_sample_t s, prev;
    bool have = false;
    for (size_t i = from; i < R.n_frames; i++) {
        if (R.frames[i].data[1] != EG_T_SAMPLE) {
            continue;
        }
        sample_at(&R.frames[i], &s);
        assert_true(s.sensor[1].flags & EG_FLAG_VALID);
        if (!(s.sensor[0].flags & EG_FLAG_VALID)) {
            hand_paused = true;
            assert_true(s.sensor[0].flags & EG_FLAG_CONFIGURING);
        }
        if (have) {
            assert_int_equal((uint16_t)(prev.seq + 1), s.seq);
        }
        prev = s;
        have = true;
    }
    assert_true(hand_paused);
}

static void test_save_offsets_persists_across_a_power_cycle(void **st)
{
    (void)st;
    memset(&R, 0, sizeof R);
    boot(0, 0);
    run_for(1000000);
    uint8_t body[24] = {40, 0};
    for (int i = 0; i < 22; i++) {
        body[2 + i] = (uint8_t)(0x40 + i);
    }
    send_cmd(EG_C_WRITE_OFFSETS, body, sizeof body);
    assert_int_equal(answer(40, 200000)->data[1], EG_T_ACK);
    const uint8_t save_both[] = {41, 0xFF};
    send_cmd(EG_C_SAVE_OFFSETS, save_both, sizeof save_both);
    const frame_t *a = answer(41, 300000);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_ACK);
    assert_int_equal(a->len, 4 + 2 + 1 + 44);
    assert_int_equal(a->data[4], 0xFF);
    assert_memory_equal(a->data + 5, body + 2, 22);
    uint8_t placement = 9, offs[22];
    assert_true(eg_record_parse(R.store[0], R.store_len[0], 0, &placement, offs));
    assert_memory_equal(offs, body + 2, 22);
    assert_int_equal(placement, 1);

    boot(0, 0); /* power cycle: new chips with default registers, storage kept */
    run_for(1000000);
    for (int i = 0; i < 22; i++) {
        assert_int_equal(egsim_bno055_peek(&R.sim[0], 0, (uint8_t)(0x55 + i)), body[2 + i]);
    }
}

static void test_save_offsets_is_what_a_chip_reset_gets_back(void **st)
{
    /* The chip calibrated itself (its offset registers changed); SAVE_OFFSETS stores them,
     * and after a spontaneous reset the driver must restore those, not the boot copy. */
    (void)st;
    memset(&R, 0, sizeof R);
    boot(0, 0);
    run_for(1000000);
    uint8_t learned[22];
    for (uint8_t i = 0; i < 22; i++) {
        learned[i] = (uint8_t)(0x90u + i);
        egsim_bno055_poke(&R.sim[0], 0, (uint8_t)(0x55u + i), learned[i]);
    }
    const uint8_t save_hand[] = {42, 0};
    send_cmd(EG_C_SAVE_OFFSETS, save_hand, sizeof save_hand);
    const frame_t *a = answer(42, 300000);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_ACK);
    egsim_bno055_set_fault(&R.sim[0], EGSIM_FAULT_RESET);
    for (uint8_t i = 0; i < 22; i++) {
        assert_int_not_equal(egsim_bno055_peek(&R.sim[0], 0, (uint8_t)(0x55u + i)), learned[i]);
    }
    run_for(2000000);
    assert_true(eg_bno055_running(&R.glove.imu[0]));
    for (uint8_t i = 0; i < 22; i++) {
        assert_int_equal(egsim_bno055_peek(&R.sim[0], 0, (uint8_t)(0x55u + i)), learned[i]);
    }
}

static void test_corrupt_record_is_ignored(void **st)
{
    (void)st;
    uint8_t offs[22] = {1, 2, 3}, rec[EG_RECORD_LEN], p;
    eg_record_encode(0, 3, offs, rec);
    assert_true(eg_record_parse(rec, sizeof rec, 0, &p, offs));
    assert_int_equal(p, 3);
    assert_false(eg_record_parse(rec, sizeof rec, 1, &p, offs)); /* other sensor's slot */
    assert_false(eg_record_parse(rec, sizeof rec - 1, 0, &p, offs));
    rec[10] ^= 1;
    assert_false(eg_record_parse(rec, sizeof rec, 0, &p, offs));
}

static void test_set_placement_writes_axis_remap(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    const uint8_t body[] = {50, 1, 6};
    send_cmd(EG_C_SET_PLACEMENT, body, sizeof body);
    assert_int_equal(answer(50, 200000)->data[1], EG_T_ACK);
    assert_int_equal(egsim_bno055_peek(&R.sim[1], 0, 0x41), 0x21);
    assert_int_equal(egsim_bno055_peek(&R.sim[1], 0, 0x42), 0x07);
    assert_int_equal(R.glove.imu[1].cfg.placement, 6);
}

static void test_busy_and_unavailable(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(100000); /* sensors still booting */
    const uint8_t rd[] = {60, 0};
    send_cmd(EG_C_READ_OFFSETS, rd, sizeof rd);
    const frame_t *a = answer(60, 0);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_NACK);
    assert_int_equal(a->data[4], EG_E_SENSOR_UNAVAILABLE);
    run_for(1000000);
    uint8_t w1[24] = {61, 0}, w2[24] = {62, 0};
    send_cmd(EG_C_WRITE_OFFSETS, w1, sizeof w1);
    send_cmd(EG_C_WRITE_OFFSETS, w2, sizeof w2);
    a = answer(62, 0);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_NACK);
    assert_int_equal(a->data[4], EG_E_BUSY);
    assert_int_equal(answer(61, 200000)->data[1], EG_T_ACK);
}

static void test_reset_sensor_acks_once_running_again(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    const uint8_t body[] = {70, 0};
    uint32_t t0 = R.t;
    send_cmd(EG_C_RESET_SENSOR, body, sizeof body);
    const frame_t *a = answer(70, 2000000);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_ACK);
    assert_true(a->at_us - t0 >= 650000); /* the BNO055's boot time */
    assert_true(eg_bno055_running(&R.glove.imu[0]));
}

/* SPEC 3.1: a commanded RESET_SENSOR is a reset: RESET_SEEN in exactly one SAMPLE, on
 * the reset sensor only. */
static void test_reset_sensor_sets_reset_seen_once(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    size_t from = R.n_frames;
    const uint8_t body[] = {71, 0};
    send_cmd(EG_C_RESET_SENSOR, body, sizeof body);
    const frame_t *a = answer(71, 2000000);
    assert_non_null(a);
    assert_int_equal(a->data[1], EG_T_ACK);
    run_for(1000000);
    eg_sample_t s;
    size_t seen[2] = {0, 0};
    for (size_t i = from; i < R.n_frames; i++) {
        if (R.frames[i].data[1] == EG_T_SAMPLE) {
            sample_at(&R.frames[i], &s);
            seen[0] += (s.sensor[0].flags & EG_FLAG_RESET_SEEN) != 0;
            seen[1] += (s.sensor[1].flags & EG_FLAG_RESET_SEEN) != 0;
        }
    }
    assert_int_equal(seen[0], 1);
    assert_int_equal(seen[1], 0);
}

/* ---- faults -------------------------------------------------------------------------- */

static void check_fault_isolated(egsim_fault_t fault)
{
    boot(0, 0);
    uint8_t body[24] = {80, 0};
    for (int i = 0; i < 22; i++) {
        body[2 + i] = (uint8_t)(0x10 + i);
    }
    run_for(1000000);
    send_cmd(EG_C_WRITE_OFFSETS, body, sizeof body);
    assert_int_equal(answer(80, 200000)->data[1], EG_T_ACK);
    size_t from = R.n_frames;
    egsim_bno055_set_fault(&R.sim[0], fault);
    run_for(1500000);
    if (fault != EGSIM_FAULT_RESET) {
        egsim_bno055_set_fault(&R.sim[0], EGSIM_FAULT_NONE);
    }
    run_for(4000000);
    bool saw_problem = false, valid_again = false;
    eg_sample_t s, prev;
    bool have = false;
    for (size_t i = from; i < R.n_frames; i++) {
        if (R.frames[i].data[1] != EG_T_SAMPLE) {
            continue;
        }
        sample_at(&R.frames[i], &s);
        assert_true(s.sensor[1].flags & EG_FLAG_VALID); /* the forearm never notices */
        if (have) {
            assert_int_equal((uint16_t)(prev.seq + 1), s.seq); /* no gap */
            uint32_t dt = s.t_us - prev.t_us;
            assert_in_range(dt, 5000, 20000);
        }
        if (!(s.sensor[0].flags & EG_FLAG_VALID)) {
            saw_problem = true;
        } else if (saw_problem) {
            valid_again = true;
        }
        prev = s;
        have = true;
    }
    assert_true(saw_problem);
    assert_true(valid_again);
    for (int i = 0; i < 22; i++) { /* offsets restored after recovery */
        assert_int_equal(egsim_bno055_peek(&R.sim[0], 0, (uint8_t)(0x55 + i)), body[2 + i]);
    }
}

static void test_fault_nack(void **st) { (void)st; check_fault_isolated(EGSIM_FAULT_NACK); }
static void test_fault_stuck(void **st) { (void)st; check_fault_isolated(EGSIM_FAULT_STUCK); }
static void test_fault_zeros(void **st) { (void)st; check_fault_isolated(EGSIM_FAULT_ZEROS); }
static void test_fault_reset(void **st) { (void)st; check_fault_isolated(EGSIM_FAULT_RESET); }
static void test_fault_unplug(void **st) { (void)st; check_fault_isolated(EGSIM_FAULT_UNPLUG); }

/* A chip that reports a system error is not trusted from the very next sample on (it is
 * re-initialised), not only at the once-a-second status read. */
static void test_system_error_invalidates_the_next_sample(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1500000);
    size_t from = R.n_frames;
    egsim_bno055_set_fault(&R.sim[0], EGSIM_FAULT_SYS_ERROR);
    run_for(25000); /* two or three sample periods */
    eg_sample_t s;
    int n = 0, valid_after = 0;
    for (size_t i = from; i < R.n_frames; i++) {
        if (R.frames[i].data[1] == EG_T_SAMPLE) {
            sample_at(&R.frames[i], &s);
            valid_after += n > 0 && (s.sensor[0].flags & EG_FLAG_VALID) != 0;
            n++;
            assert_true(s.sensor[1].flags & EG_FLAG_VALID);
        }
    }
    assert_true(n >= 2);
    assert_int_equal(valid_after, 0);
    assert_true(R.glove.imu[0].reinit_count >= 1);
}

static void test_fault_flags_and_reset_seen(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    size_t from = R.n_frames;
    egsim_bno055_set_fault(&R.sim[1], EGSIM_FAULT_NACK);
    run_for(500000);
    eg_sample_t s;
    sample_at(find(EG_T_SAMPLE, R.n_frames - 3), &s);
    assert_true(s.sensor[1].flags & EG_FLAG_FAULT);
    assert_false(s.sensor[1].flags & EG_FLAG_VALID);
    assert_true(R.glove.imu[1].i2c_errors > 0);
    egsim_bno055_set_fault(&R.sim[1], EGSIM_FAULT_NONE);
    run_for(3000000);
    from = R.n_frames;
    egsim_bno055_set_fault(&R.sim[0], EGSIM_FAULT_RESET);
    run_for(2000000);
    size_t resets = 0;
    for (size_t i = from; i < R.n_frames; i++) {
        if (R.frames[i].data[1] == EG_T_SAMPLE) {
            sample_at(&R.frames[i], &s);
            resets += (s.sensor[0].flags & EG_FLAG_RESET_SEEN) != 0;
        }
    }
    assert_int_equal(resets, 1);
    assert_int_equal(R.glove.imu[0].reinit_count, 1);
}

/* SPEC 3.1: through a recovery the flags follow the driver: FAULT while it fails or backs
 * off, then CONFIGURING (not FAULT) while it re-initialises, then VALID; never both. */
static void check_flags_through_recovery(egsim_fault_t fault)
{
    boot(0, 0);
    run_for(1000000);
    size_t from = R.n_frames;
    egsim_bno055_set_fault(&R.sim[0], fault);
    run_for(1000000);
    egsim_bno055_set_fault(&R.sim[0], EGSIM_FAULT_NONE);
    size_t cleared = R.n_frames;
    run_for(4000000);
    eg_sample_t s;
    bool fault_seen = false, valid_again = false, configuring_seen = false;
    for (size_t i = from; i < R.n_frames; i++) {
        if (R.frames[i].data[1] != EG_T_SAMPLE) {
            continue;
        }
        sample_at(&R.frames[i], &s);
        uint8_t f = s.sensor[0].flags;
        assert_false((f & EG_FLAG_FAULT) && (f & EG_FLAG_CONFIGURING));
        fault_seen |= (f & EG_FLAG_FAULT) != 0;
        if (i >= cleared && !valid_again) {
            valid_again = (f & EG_FLAG_VALID) != 0;
            configuring_seen |= (f & EG_FLAG_CONFIGURING) != 0;
        }
    }
    assert_true(fault_seen);
    assert_true(valid_again);
    assert_true(configuring_seen); /* between the fault and the first valid read */
}

static void test_flags_through_recovery_nack(void **st)
{
    (void)st;
    check_flags_through_recovery(EGSIM_FAULT_NACK);
}

static void test_flags_through_recovery_stuck(void **st)
{
    (void)st;
    check_flags_through_recovery(EGSIM_FAULT_STUCK);
}

/* The same phases end to end (sensor_flags.json): each vector's scenario injected into
 * the model, the hand's SAMPLE flags collapsed into runs of F(AULT), C(ONFIGURING),
 * V(ALID), N(one) must read as the vector's, RESET_SEEN as often and in the same phase. */
static char phase_of(uint8_t f)
{
    if (f & EG_FLAG_FAULT) {
        return 'F';
    }
    if (f & EG_FLAG_CONFIGURING) {
        return 'C';
    }
    return (f & EG_FLAG_VALID) ? 'V' : 'N';
}

static void test_flag_vectors_end_to_end(void **st)
{
    (void)st;
    for (size_t i = 0; i < egv_flag_sequences_count; i++) {
        const egv_flag_sequence_t *v = &egv_flag_sequences[i];
        const uint8_t sn = v->sensor;
        boot(0, 0);
        run_for(1500000); /* both sensors valid */
        size_t from = R.n_frames;
        if (strcmp(v->scenario, "reset_sensor") == 0) {
            const uint8_t body[] = {72, sn};
            send_cmd(EG_C_RESET_SENSOR, body, sizeof body);
            assert_int_equal(answer(72, 2000000)->data[1], EG_T_ACK);
        } else {
            egsim_fault_t fault = strcmp(v->scenario, "nack") == 0 ? EGSIM_FAULT_NACK
                                                                   : EGSIM_FAULT_UNPLUG;
            assert_true(fault == EGSIM_FAULT_NACK || strcmp(v->scenario, "unplug") == 0);
            egsim_bno055_set_fault(&R.sim[sn], fault);
            run_for(1000000);
            egsim_bno055_set_fault(&R.sim[sn], EGSIM_FAULT_NONE);
        }
        run_for(3000000);
        char phases[32] = "V";
        size_t n = 1, resets = 0;
        char reset_phase = 0;
        eg_sample_t s;
        for (size_t j = from; j < R.n_frames; j++) {
            if (R.frames[j].data[1] != EG_T_SAMPLE) {
                continue;
            }
            sample_at(&R.frames[j], &s);
            const char p = phase_of(s.sensor[sn].flags);
            if (s.sensor[sn].flags & EG_FLAG_RESET_SEEN) {
                resets++;
                reset_phase = p;
            }
            if (p != phases[n - 1] && n + 1 < sizeof phases) {
                phases[n++] = p;
            }
            assert_true(s.sensor[1 - sn].flags & EG_FLAG_VALID); /* the other never notices */
        }
        phases[n] = '\0';
        if (strcmp(phases, v->phases) != 0 || resets != v->reset_seen_samples ||
            (resets > 0 && reset_phase != v->reset_seen_phase[0])) {
            fail_msg("%s: phases %s, %zu RESET_SEEN (in %c); the vector: %s, %u (in %s)",
                     v->name, phases, resets, reset_phase ? reset_phase : '-', v->phases,
                     v->reset_seen_samples, v->reset_seen_phase);
        }
    }
}

/* ---- samples first: a 115 200-baud UART with an attacker at line rate (SPEC 3.5) -------- */

#define UART_FIFO 512u                /* TX buffer of the model UART, bytes */
#define UART_BYTES_PER_S 11520u       /* 115 200 baud, 8N1: 10 bits a byte */
typedef struct {
    uint64_t written, sent;           /* bytes queued / gone out on the wire, since boot */
    uint64_t credit;                  /* wire time not yet used, byte * 1e6 */
    struct { uint64_t end; uint32_t at_us; } pending[256]; /* SAMPLEs not yet fully sent */
    size_t n_pending;
    uint32_t samples_sent, samples_refused, worst_latency_us;
} uart_t;
static uart_t U;

static bool uart_out(void *ctx, const uint8_t *d, size_t n)
{
    (void)ctx;
    if (U.written - U.sent + n > UART_FIFO) {
        if (d[0] != 0x00) { /* SAMPLE and STATUS: the frames led by no 0x00 (SPEC 1.3) */
            U.samples_refused++;
        }
        return false;
    }
    U.written += n;
    if (d[0] != 0x00 && U.n_pending < 256) { /* SAMPLE and STATUS: led by no 0x00 */
        U.pending[U.n_pending].end = U.written;
        U.pending[U.n_pending].at_us = R.t;
        U.n_pending++;
    }
    return true;
}

static void uart_tick(uint32_t us)
{
    U.credit += (uint64_t)us * UART_BYTES_PER_S;
    while (U.credit >= 1000000u && U.sent < U.written) {
        U.sent++;
        U.credit -= 1000000u;
    }
    if (U.sent == U.written && U.credit > 1000000u) {
        U.credit = 1000000u; /* an idle line banks no time */
    }
    size_t k = 0;
    for (size_t i = 0; i < U.n_pending; i++) {
        if (U.pending[i].end <= U.sent) {
            uint32_t lat = R.t - U.pending[i].at_us;
            U.worst_latency_us = lat > U.worst_latency_us ? lat : U.worst_latency_us;
            U.samples_sent++;
        } else {
            U.pending[k++] = U.pending[i];
        }
    }
    U.n_pending = k;
}

/* 3 s of "01 00" (a truncated frame every 2 bytes) at line rate; the UART's results. */
static uart_t attack(uint32_t nack_every_us)
{
    boot(0, 0);
    run_for(1500000); /* both sensors valid */
    memset(&U, 0, sizeof U);
    R.glove.cfg.output = (eg_output_t){.ctx = &R, .write = uart_out};
    R.glove.cfg.bad_frame_nack_every_us = nack_every_us;
    uint64_t in_credit = 0;
    uint8_t next = 0x01;
    for (uint32_t t = 0; t < 3000000; t += 100) {
        in_credit += 100u * UART_BYTES_PER_S;
        while (in_credit >= 1000000u) {
            eg_glove_rx(&R.glove, &next, 1);
            next = next ? 0x00 : 0x01;
            in_credit -= 1000000u;
        }
        R.t += 100;
        eg_glove_poll(&R.glove);
        uart_tick(100);
    }
    return U;
}

static void test_line_rate_garbage_does_not_delay_samples(void **st)
{
    (void)st;
    uart_t off = attack(1); /* the limit off: one NACK per bad frame, as before 1.4 */
    uart_t on = attack(0);  /* the default limit */
    eg_status_t stt;
    eg_glove_status(&R.glove, &stt);
    printf("115200 baud, line-rate garbage, 3 s, SAMPLE+STATUS frames: without the NACK "
           "limit %u sent, %u refused, worst latency %u us; with it %u sent, %u refused, worst "
           "%u us, %u NACKs suppressed\n", off.samples_sent, off.samples_refused,
           off.worst_latency_us, on.samples_sent, on.samples_refused, on.worst_latency_us,
           stt.nacks_suppressed);
    assert_true(off.samples_refused > 0 || off.worst_latency_us > 20000);
    assert_int_equal(on.samples_refused, 0);
    assert_true(on.worst_latency_us <= 20000);
    assert_true(on.samples_sent >= 300); /* 100 Hz SAMPLEs + 1 Hz STATUS for 3 s */
    assert_true(stt.nacks_suppressed > 10000);
}

/* ---- samples first through the ports' transmit queue (eg_txq; SPEC 3.5) ----------------
 * Bursts of answers (IDENTIFY and GET_STATUS, 8 commands every 100 ms for 2 s) while the
 * glove streams, its output on a 115 200-baud UART, in the three ways a port can feed it:
 * the STM32's TXE interrupt popping the core's queue a byte at a time, the ESP32 handing
 * the queue to a Serial that holds at most its 128-byte FIFO, and, as the baseline, one
 * first-in first-out 1 KiB ring (both ports before 1.4). */
typedef enum { PORT_POP, PORT_WINDOW, PORT_FIFO } port_mode_t;
#define PORT_WINDOW_BYTES 128u
#define PORT_FIFO_BYTES 1024u
typedef struct {
    port_mode_t mode;
    eg_txq_t q;
    uint8_t qs[512], qo[512];             /* the STM32 port's queue sizes */
    uint8_t ring[PORT_FIFO_BYTES];        /* PORT_FIFO: the ring; PORT_WINDOW: the FIFO */
    size_t r_head, r_len, r_cap;
    uint64_t credit;
    uint32_t put_at[64];                  /* when each queued SAMPLE was produced, in order */
    size_t put_head, put_len;
    eg_rx_t rx;
    uint32_t samples_refused, samples_sent, worst_us, answers;
} port_t;
static port_t P;

static size_t ring_take(void *ctx, const uint8_t *d, size_t n)
{
    (void)ctx;
    size_t k = 0;
    for (; k < n && P.r_len < P.r_cap; k++, P.r_len++) {
        P.ring[(P.r_head + P.r_len) % P.r_cap] = d[k];
    }
    return k;
}

static bool port_out(void *ctx, const uint8_t *d, size_t n)
{
    (void)ctx;
    const bool sample = eg_txq_is_sample(d, n);
    bool ok;
    if (P.mode == PORT_FIFO) {
        ok = n <= P.r_cap - P.r_len && ring_take(0, d, n) == n;
    } else {
        ok = eg_txq_put_frame(&P.q, d, n);
        if (P.mode == PORT_WINDOW) {
            (void)eg_txq_drain(&P.q, ring_take, 0);
        }
    }
    if (sample && !ok) {
        P.samples_refused++;
    } else if (sample) {
        assert_true(P.put_len < 64);
        P.put_at[(P.put_head + P.put_len++) % 64] = R.t;
    }
    return ok;
}

/* One byte leaves the wire: the receiver on the host side sees it. */
static void port_wire_byte(uint8_t b)
{
    if (eg_rx_push(&P.rx, b) != EG_RX_FRAME) {
        return;
    }
    if (P.rx.frame[1] == EG_T_SAMPLE) {
        assert_true(P.put_len > 0);
        uint32_t lat = R.t - P.put_at[P.put_head];
        P.put_head = (P.put_head + 1) % 64;
        P.put_len--;
        P.worst_us = lat > P.worst_us ? lat : P.worst_us;
        P.samples_sent++;
    } else if (P.rx.frame[1] == EG_T_ACK) {
        P.answers++;
    }
}

static void port_tick(uint32_t us)
{
    P.credit += (uint64_t)us * UART_BYTES_PER_S;
    while (P.credit >= 1000000u) {
        uint8_t b;
        bool have;
        if (P.mode == PORT_POP) {
            have = eg_txq_pop(&P.q, &b);
        } else {
            if (P.mode == PORT_WINDOW) {
                (void)eg_txq_drain(&P.q, ring_take, 0); /* the loop's serial_pump() */
            }
            have = P.r_len > 0;
            if (have) {
                b = P.ring[P.r_head];
                P.r_head = (P.r_head + 1) % P.r_cap;
                P.r_len--;
            }
        }
        if (!have) {
            P.credit = 0; /* an idle line banks no time */
            break;
        }
        port_wire_byte(b);
        P.credit -= 1000000u;
    }
}

static port_t answer_bursts(port_mode_t mode)
{
    boot(0, 0);
    run_for(1500000); /* both sensors valid */
    memset(&P, 0, sizeof P);
    P.mode = mode;
    P.r_cap = mode == PORT_WINDOW ? PORT_WINDOW_BYTES : PORT_FIFO_BYTES;
    eg_txq_init(&P.q, P.qs, sizeof P.qs, P.qo, sizeof P.qo);
    eg_rx_init(&P.rx, false);
    R.glove.cfg.output = (eg_output_t){.ctx = &P, .write = port_out};
    uint32_t commands = 0;
    for (uint32_t t = 0; t < 2000000; t += 100) {
        if (t % 100000 == 0) {
            for (int k = 0; k < 8; k++) {
                const uint8_t tok = (uint8_t)(1u + commands % 250u);
                send_cmd(k % 2 ? EG_C_GET_STATUS : EG_C_IDENTIFY, &tok, 1);
                commands++;
            }
        }
        R.t += 100;
        eg_glove_poll(&R.glove);
        port_tick(100);
    }
    for (uint32_t t = 0; t < 500000; t += 100) { /* let the queues empty */
        R.t += 100;
        eg_glove_poll(&R.glove);
        port_tick(100);
    }
    assert_int_equal(P.answers, commands);
    return P;
}

static void test_answers_never_delay_samples_on_the_ports_queue(void **st)
{
    (void)st;
    /* the SPEC's bound: a SAMPLE (32 B on the wire) waits for the frame going out (the
     * largest the device sends, 60 B: an IDENTIFY ACK with a 32-byte name and its lone
     * 0x00) and, on the ESP32, the bytes its Serial holds; 200 us for the polling step */
    const uint32_t byte_us = 1000000u / UART_BYTES_PER_S + 1u;
    const uint32_t bound_pop = (60u + 32u) * byte_us + 200u;
    const uint32_t bound_window = bound_pop + PORT_WINDOW_BYTES * byte_us;
    port_t pop = answer_bursts(PORT_POP);
    port_t win = answer_bursts(PORT_WINDOW);
    port_t fifo = answer_bursts(PORT_FIFO);
    printf("115200 baud, 8 answers every 100 ms, SAMPLE latency worst: STM32 (pop) %u us, "
           "ESP32 (128 B window) %u us, one FIFO ring (before) %u us; SAMPLEs refused "
           "%u / %u / %u; bounds %u / %u us\n", pop.worst_us, win.worst_us, fifo.worst_us,
           pop.samples_refused, win.samples_refused, fifo.samples_refused, bound_pop,
           bound_window);
    assert_true(pop.samples_sent >= 190 && win.samples_sent >= 190);
    assert_int_equal(pop.samples_refused, 0);
    assert_int_equal(win.samples_refused, 0);
    assert_true(pop.worst_us <= bound_pop);
    assert_true(win.worst_us <= bound_window);
    assert_true(fifo.worst_us > bound_window); /* the baseline does not keep the bound */
}

static void test_full_output_drops_whole_frames_and_counts_them(void **st)
{
    (void)st;
    boot(0, 0);
    run_for(1000000);
    R.out_full = true;
    run_for(100000); /* ~10 samples lost */
    R.out_full = false;
    size_t from = R.n_frames;
    run_for(2000000);
    const frame_t *f = find(EG_T_STATUS, from);
    assert_non_null(f);
    const uint8_t *b = f->data + 2;
    uint32_t dropped = (uint32_t)b[4] | (uint32_t)b[5] << 8;
    assert_in_range(dropped, 9, 11);
    /* the seq numbers show the gap */
    eg_sample_t s, prev;
    bool have = false;
    int gaps = 0;
    for (size_t i = 0; i < R.n_frames; i++) {
        if (R.frames[i].data[1] == EG_T_SAMPLE) {
            sample_at(&R.frames[i], &s);
            if (have && (uint16_t)(prev.seq + 1) != s.seq) {
                gaps += (uint16_t)(s.seq - prev.seq - 1);
            }
            prev = s;
            have = true;
        }
    }
    assert_in_range(gaps, 9, 11);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_boot_sends_delimiter_then_identify),
        cmocka_unit_test(test_answers_are_led_by_a_delimiter),
        cmocka_unit_test(test_streams_from_power_up_and_sensors_become_valid),
        cmocka_unit_test(test_sampling_period_and_sequence_across_wraps),
        cmocka_unit_test(test_a_stall_skips_periods_and_keeps_the_grid),
        cmocka_unit_test(test_status_about_once_a_second),
        cmocka_unit_test(test_set_rate_changes_the_period),
        cmocka_unit_test(test_stop_pauses_samples_but_not_status_and_start_resumes),
        cmocka_unit_test(test_every_malformed_command_gets_its_nack),
        cmocka_unit_test(test_identify_answers_with_the_identify_record),
        cmocka_unit_test(test_write_then_read_offsets_round_trip),
        cmocka_unit_test(test_offsets_reach_the_chip_on_a_slow_bus),
        cmocka_unit_test(test_forearm_keeps_streaming_while_hand_is_in_config_mode),
        cmocka_unit_test(test_save_offsets_persists_across_a_power_cycle),
        cmocka_unit_test(test_save_offsets_is_what_a_chip_reset_gets_back),
        cmocka_unit_test(test_corrupt_record_is_ignored),
        cmocka_unit_test(test_set_placement_writes_axis_remap),
        cmocka_unit_test(test_busy_and_unavailable),
        cmocka_unit_test(test_reset_sensor_acks_once_running_again),
        cmocka_unit_test(test_reset_sensor_sets_reset_seen_once),
        cmocka_unit_test(test_fault_nack),
        cmocka_unit_test(test_fault_stuck),
        cmocka_unit_test(test_fault_zeros),
        cmocka_unit_test(test_fault_reset),
        cmocka_unit_test(test_fault_unplug),
        cmocka_unit_test(test_system_error_invalidates_the_next_sample),
        cmocka_unit_test(test_fault_flags_and_reset_seen),
        cmocka_unit_test(test_flags_through_recovery_nack),
        cmocka_unit_test(test_flags_through_recovery_stuck),
        cmocka_unit_test(test_flag_vectors_end_to_end),
        cmocka_unit_test(test_line_rate_garbage_does_not_delay_samples),
        cmocka_unit_test(test_full_output_drops_whole_frames_and_counts_them),
        cmocka_unit_test(test_answers_never_delay_samples_on_the_ports_queue),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
