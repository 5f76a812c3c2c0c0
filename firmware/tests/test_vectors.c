/* The firmware's encoder, COBS, CRC, framing receiver and command parser against
 * protocol/vectors/ JSON files (the same files the Python host is tested against). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "eg_cobs.h"
#include "eg_crc.h"
#include "eg_frame.h"
#include "eg_proto.h"
#include "eg_vectors.h"
#include "eg_vectors.inc"
#include "egv_check.h"

static void test_crc_vectors(void **state)
{
    (void)state;
    assert_true(egv_crc_count >= 5);
    assert_int_equal(eg_crc16(EG_CRC16_INIT, (const uint8_t *)"123456789", 9), EG_CRC16_CHECK);
    for (size_t i = 0; i < egv_crc_count; i++) {
        assert_int_equal(eg_crc16(EG_CRC16_INIT, egv_crc[i].input, egv_crc[i].len), egv_crc[i].crc);
    }
}

static void test_crc_is_incremental(void **state)
{
    (void)state;
    const uint8_t *d = (const uint8_t *)"123456789";
    uint16_t c = eg_crc16(EG_CRC16_INIT, d, 4);
    assert_int_equal(eg_crc16(c, d + 4, 5), EG_CRC16_CHECK);
}

static void test_cobs_vectors(void **state)
{
    (void)state;
    uint8_t enc[600], dec[600];
    assert_true(egv_cobs_count >= 10);
    for (size_t i = 0; i < egv_cobs_count; i++) {
        const egv_cobs_t *v = &egv_cobs[i];
        size_t n = eg_cobs_encode(v->decoded, v->dlen, enc, sizeof enc);
        if (n != v->elen || memcmp(enc, v->encoded, n) != 0) {
            fail_msg("cobs encode %s: got %zu bytes, want %zu", v->name, n, v->elen);
        }
        assert_true(n <= EG_COBS_MAX_ENCODED(v->dlen));
        long d = eg_cobs_decode(v->encoded, v->elen, dec, sizeof dec);
        if (d != (long)v->dlen || memcmp(dec, v->decoded, v->dlen) != 0) {
            fail_msg("cobs decode %s", v->name);
        }
    }
}

static void test_cobs_encode_respects_capacity(void **state)
{
    (void)state;
    uint8_t big[300], out[400];
    memset(big, 0x11, sizeof big);
    for (size_t cap = 0; cap < 302; cap++) {
        assert_int_equal(eg_cobs_encode(big, sizeof big, out, cap), 0); /* needs 302 */
    }
    assert_int_equal(eg_cobs_encode(big, sizeof big, out, 302), 302);
}

static void test_cobs_decode_rejects_bad_input(void **state)
{
    (void)state;
    uint8_t out[16];
    const uint8_t overrun[] = {0x05, 0x01, 0x02};
    const uint8_t has_zero[] = {0x03, 0x01, 0x00};
    const uint8_t fine[] = {0x03, 0x01, 0x02};
    assert_int_equal(eg_cobs_decode(overrun, sizeof overrun, out, sizeof out), -1);
    assert_int_equal(eg_cobs_decode(has_zero, sizeof has_zero, out, sizeof out), -1);
    assert_int_equal(eg_cobs_decode(fine, sizeof fine, out, 1), -1); /* no room */
    assert_int_equal(eg_cobs_decode(fine, sizeof fine, out, 2), 2);
}

static size_t encode_message(const egv_message_t *v, uint8_t *wire, size_t cap)
{
    uint8_t body[EG_BODY_MAX];
    size_t n = 0;
    uint8_t type = 0;
    switch (v->kind) {
    case EGV_SAMPLE: type = EG_T_SAMPLE; n = eg_sample_body(&v->sample, body); break;
    case EGV_STATUS: type = EG_T_STATUS; n = eg_status_body(&v->status, body); break;
    case EGV_IDENTIFY: type = EG_T_IDENTIFY; n = eg_identify_body(&v->identify, body); break;
    case EGV_ACK:
        type = EG_T_ACK;
        body[0] = v->token;
        body[1] = v->command;
        memcpy(body + 2, v->result, v->result_len);
        n = 2 + v->result_len;
        break;
    case EGV_NACK:
        type = EG_T_NACK;
        body[0] = v->token; body[1] = v->command; body[2] = v->error; body[3] = v->detail;
        n = 4;
        break;
    }
    return eg_frame_encode(EG_PROTOCOL_VERSION, type, body, n, wire, cap);
}

static void test_device_messages_encode_byte_for_byte(void **state)
{
    (void)state;
    uint8_t wire[EG_WIRE_MAX];
    assert_true(egv_messages_count >= 15);
    for (size_t i = 0; i < egv_messages_count; i++) {
        const egv_message_t *v = &egv_messages[i];
        size_t n = encode_message(v, wire, sizeof wire);
        if (n != v->wire_len || memcmp(wire, v->wire, n) != 0) {
            fail_msg("message %s: encoding differs (%zu vs %zu bytes)", v->name, n, v->wire_len);
        }
    }
}

static void test_frame_encode_rejects_oversize_body(void **state)
{
    (void)state;
    uint8_t body[EG_BODY_MAX + 1] = {0};
    uint8_t wire[EG_WIRE_MAX + 8];
    assert_int_equal(eg_frame_encode(1, 0x7F, body, EG_BODY_MAX + 1, wire, sizeof wire), 0);
    assert_true(eg_frame_encode(1, 0x7F, body, EG_BODY_MAX, wire, sizeof wire) > 0);
    assert_int_equal(eg_frame_encode(1, 0x7F, body, EG_BODY_MAX, wire, 10), 0);
}

/* Feed a whole wire buffer to a receiver and return the frame that came out. */
static bool receive_one(const uint8_t *wire, size_t n, uint8_t *frame, size_t *flen)
{
    eg_rx_t rx;
    bool got = false;
    eg_rx_init(&rx, true);
    for (size_t i = 0; i < n; i++) {
        if (eg_rx_push(&rx, wire[i]) == EG_RX_FRAME) {
            memcpy(frame, rx.frame, rx.frame_len);
            *flen = rx.frame_len;
            got = true;
        }
    }
    return got;
}

static void test_host_commands_parse(void **state)
{
    (void)state;
    uint8_t frame[EG_FRAME_MAX];
    size_t flen = 0;
    assert_true(egv_commands_count >= 10);
    for (size_t i = 0; i < egv_commands_count; i++) {
        const egv_command_t *v = &egv_commands[i];
        eg_command_t cmd;
        eg_nack_t nack;
        assert_true(receive_one(v->wire, v->wire_len, frame, &flen));
        if (!eg_command_parse(frame, flen, &cmd, &nack)) {
            fail_msg("command %s rejected: error %d detail %d", v->name, nack.error, nack.detail);
        }
        egv_check_command(&cmd, &v->cmd);
    }
}

static void check_stream(const egv_stream_t *v, size_t chunk)
{
    eg_rx_t rx;
    size_t framed = 0;
    eg_rx_init(&rx, v->synchronised);
    for (size_t i = 0; i < v->wire_len; i++) {
        if (eg_rx_push(&rx, v->wire[i]) == EG_RX_FRAME) {
            if (framed >= v->n_framed) {
                fail_msg("stream %s: more frames than expected", v->name);
            }
            if (rx.frame_len != v->framed_len[framed] ||
                memcmp(rx.frame, v->framed[framed], rx.frame_len) != 0) {
                fail_msg("stream %s: frame %zu differs", v->name, framed);
            }
            framed++;
        }
    }
    (void)chunk;
    if (framed != v->n_framed || rx.counters.frames != v->frames ||
        rx.counters.crc_errors != v->crc_errors || rx.counters.truncated != v->truncated ||
        rx.counters.oversize != v->oversize || rx.counters.bad_version != v->bad_version ||
        rx.counters.dropped_bytes != v->dropped_bytes) {
        fail_msg("stream %s: frames %zu/%u crc %u/%u trunc %u/%u over %u/%u ver %u/%u drop %u/%u",
                 v->name, framed, v->frames, rx.counters.crc_errors, v->crc_errors,
                 rx.counters.truncated, v->truncated, rx.counters.oversize, v->oversize,
                 rx.counters.bad_version, v->bad_version, rx.counters.dropped_bytes,
                 v->dropped_bytes);
    }
}

static void test_stream_vectors(void **state)
{
    (void)state;
    assert_true(egv_streams_count >= 10);
    for (size_t i = 0; i < egv_streams_count; i++) {
        check_stream(&egv_streams[i], 1);
    }
}

static void test_receiver_survives_endless_garbage(void **state)
{
    (void)state;
    eg_rx_t rx;
    eg_rx_init(&rx, true);
    uint32_t x = 12345;
    for (int i = 0; i < 200000; i++) {
        x = x * 1103515245u + 12345u;
        (void)eg_rx_push(&rx, (uint8_t)(x >> 24) | 1u); /* never a delimiter */
    }
    assert_int_equal(eg_rx_push(&rx, 0), EG_RX_OVERSIZE);
    assert_int_equal(rx.counters.oversize, 1);
    assert_int_equal(rx.counters.dropped_bytes, 200000);
}

/* SPEC 3.1 through a recovery and a reset (sensor_flags.json): the firmware's flag rule
 * gives each period's flags from what the driver did, and the STATUS/SAMPLE frames of the
 * vector decode to those flags and driver states. */
static void test_sensor_flags_vectors(void **state)
{
    (void)state;
    assert_true(egv_flag_sequences_count >= 3);
    for (size_t i = 0; i < egv_flag_sequences_count; i++) {
        const egv_flag_sequence_t *v = &egv_flag_sequences[i];
        bool latch = false;
        for (size_t k = 0; k < v->n_steps; k++) {
            const egv_flag_step_t *s = &v->steps[k];
            uint8_t f = eg_sensor_flags(s->driver_state, s->transfer_failed, s->read_valid,
                                        s->reset_seen, &latch);
            if (f != s->flags) {
                fail_msg("%s step %zu: flags 0x%02x, the vector says 0x%02x", v->name, k, f,
                         s->flags);
            }
        }
        eg_rx_t rx;
        eg_rx_init(&rx, true);
        size_t k = 0;
        uint8_t ds = 0xFF;
        for (size_t j = 0; j < v->wire_len; j++) {
            eg_rx_event_t ev = eg_rx_push(&rx, v->wire[j]);
            assert_true(ev == EG_RX_NONE || ev == EG_RX_FRAME);
            if (ev != EG_RX_FRAME) {
                continue;
            }
            const uint8_t *b = rx.frame + 2, *sensor_status = b + 11 + 12 * v->sensor;
            if (rx.frame[1] == EG_T_STATUS) {
                assert_int_equal(rx.frame_len, 4 + EG_STATUS_BODY_LEN);
                ds = sensor_status[5];
            } else {
                assert_int_equal(rx.frame[1], EG_T_SAMPLE);
                assert_int_equal(rx.frame_len, 4 + EG_SAMPLE_BODY_LEN);
                assert_true(k < v->n_steps);
                assert_int_equal(b[6 + 10 * v->sensor + 9], v->steps[k].flags);
                assert_int_equal(ds, v->steps[k].driver_state); /* the STATUS before it */
                k++;
            }
        }
        assert_int_equal(k, v->n_steps);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_vectors),
        cmocka_unit_test(test_crc_is_incremental),
        cmocka_unit_test(test_cobs_vectors),
        cmocka_unit_test(test_cobs_encode_respects_capacity),
        cmocka_unit_test(test_cobs_decode_rejects_bad_input),
        cmocka_unit_test(test_device_messages_encode_byte_for_byte),
        cmocka_unit_test(test_frame_encode_rejects_oversize_body),
        cmocka_unit_test(test_host_commands_parse),
        cmocka_unit_test(test_stream_vectors),
        cmocka_unit_test(test_receiver_survives_endless_garbage),
        cmocka_unit_test(test_sensor_flags_vectors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
