/* The CAN mapping (SPEC section 7) against protocol/vectors/can.json, and the glove
 * answering commands on CAN while it streams on both links. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "eg_can.h"
#include "eg_glove.h"
#include "egsim_bno055.h"
#include "eg_i2c_gap.h"
#include "eg_vectors.h"
#include "eg_vectors.inc"
#include "egv_check.h"

#define CAP 4096
static egv_can_frame_t sent[CAP];
static size_t n_sent;
static bool refuse;

static bool capture(void *ctx, uint16_t id, const uint8_t *data, uint8_t dlc)
{
    (void)ctx;
    assert_true(dlc <= 8);
    assert_true(id < 0x800);
    if (refuse || n_sent >= CAP) {
        return false;
    }
    sent[n_sent].id = id;
    sent[n_sent].dlc = dlc;
    memset(sent[n_sent].data, 0, 8);
    memcpy(sent[n_sent].data, data, dlc);
    n_sent++;
    return true;
}

static const eg_can_t can = {.send = capture};

static void expect_frames(const char *name, const egv_can_frame_t *want, size_t n,
                          size_t from)
{
    if (n_sent - from != n) {
        fail_msg("%s: %zu frames, want %zu", name, n_sent - from, n);
    }
    for (size_t i = 0; i < n; i++) {
        const egv_can_frame_t *g = &sent[from + i];
        if (g->id != want[i].id || g->dlc != want[i].dlc ||
            memcmp(g->data, want[i].data, want[i].dlc) != 0) {
            fail_msg("%s: frame %zu differs (id %03x dlc %u)", name, i, g->id, g->dlc);
        }
    }
}

static void test_device_messages_match_vectors(void **st)
{
    (void)st;
    assert_true(egv_can_messages_count >= 15);
    for (size_t i = 0; i < egv_can_messages_count; i++) {
        const egv_can_message_t *v = &egv_can_messages[i];
        const uint8_t node = egv_can_node;
        n_sent = 0;
        switch (v->kind) {
        case EGV_SAMPLE: eg_can_send_sample(&can, node, &v->sample); break;
        case EGV_STATUS: eg_can_send_status(&can, node, &v->status); break;
        case EGV_IDENTIFY: eg_can_send_identify(&can, node, &v->identify); break;
        case EGV_NACK: {
            eg_nack_t n = {v->token, v->command, v->error, v->detail};
            eg_can_send_nack(&can, node, &n);
            break;
        }
        case EGV_ACK:
            if ((v->command == EG_C_READ_OFFSETS || v->command == EG_C_SAVE_OFFSETS) &&
                v->result_len > 0) {
                if (v->result[0] == 0xFF) {
                    eg_can_send_offsets(&can, node, v->token, v->command, 0, v->result + 1);
                    eg_can_send_offsets(&can, node, v->token, v->command, 1, v->result + 23);
                } else {
                    eg_can_send_offsets(&can, node, v->token, v->command, v->result[0],
                                        v->result + 1);
                }
            } else {
                eg_can_send_ack(&can, node, v->token, v->command);
                if (v->command == EG_C_IDENTIFY) {
                    eg_can_send_identify(&can, node, &v->identify);
                } else if (v->command == EG_C_GET_STATUS) {
                    eg_can_send_status(&can, node, &v->status);
                }
            }
            break;
        }
        expect_frames(v->name, v->frames, v->n_frames, 0);
    }
}

static void test_commands_parse_from_vectors(void **st)
{
    (void)st;
    assert_true(egv_can_commands_count >= 10);
    for (size_t i = 0; i < egv_can_commands_count; i++) {
        const egv_can_command_t *v = &egv_can_commands[i];
        eg_can_rx_t rx = {0};
        eg_command_t cmd;
        eg_nack_t nack;
        eg_can_rx_result_t r = EG_CAN_RX_IGNORED;
        for (size_t k = 0; k < v->n_frames; k++) {
            r = eg_can_parse_command(&rx, egv_can_node, v->frames[k].id, v->frames[k].data,
                                     v->frames[k].dlc, &cmd, &nack);
            if (k + 1 < v->n_frames) {
                assert_int_equal(r, EG_CAN_RX_PENDING);
            }
        }
        if (r != EG_CAN_RX_COMMAND) {
            fail_msg("%s: result %d (nack %d/%d)", v->name, r, nack.error, nack.detail);
        }
        egv_check_command(&cmd, &v->cmd);
    }
}

static void test_commands_for_other_nodes_are_ignored(void **st)
{
    (void)st;
    eg_can_rx_t rx = {0};
    eg_command_t cmd;
    eg_nack_t nack;
    const uint8_t d[2] = {EG_C_START, 1};
    assert_int_equal(eg_can_parse_command(&rx, 5, eg_can_id(EG_CAN_F_COMMAND, 6), d, 2, &cmd,
                                          &nack), EG_CAN_RX_IGNORED);
    assert_int_equal(eg_can_parse_command(&rx, 5, eg_can_id(EG_CAN_F_RESPONSE, 5), d, 2, &cmd,
                                          &nack), EG_CAN_RX_IGNORED);
    assert_int_equal(eg_can_parse_command(&rx, 5, eg_can_id(EG_CAN_F_COMMAND, 5), d, 2, &cmd,
                                          &nack), EG_CAN_RX_COMMAND);
}

/* ---- through the glove ----------------------------------------------------------------- */

static uint32_t t_us;
static uint32_t now(void *ctx) { (void)ctx; return t_us; }
static void stall(void *ctx, uint32_t us) { (void)ctx; t_us += us; }
static bool serial_out(void *ctx, const uint8_t *d, size_t n) { (void)ctx; (void)d; (void)n; return true; }

static eg_glove_t glove;
static egsim_bno055_t sims[2];
static eg_i2c_gap_t gaps[2];
static eg_clock_t clk = {.now_us = now};

static void boot_glove(void)
{
    eg_glove_config_t cfg = {0};
    t_us = 0;
    n_sent = 0;
    refuse = false;
    for (int s = 0; s < 2; s++) {
        egsim_bno055_config_t sc;
        egsim_bno055_config_defaults(&sc);
        sc.clock = &clk;
        sc.stall = stall;
        egsim_bno055_init(&sims[s], &sc);
        eg_i2c_gap_init(&gaps[s], egsim_bno055_bus(&sims[s]), &clk);
        gaps[s].wait_us = stall;
        cfg.bus[s] = eg_i2c_gap_bus(&gaps[s]);
        cfg.sensor[s] = (eg_bno055_config_t){.address = 0x28, .placement = 1};
    }
    cfg.clock = clk;
    cfg.output = (eg_output_t){.write = serial_out};
    cfg.can = can;
    cfg.node_id = egv_can_node;
    cfg.board_name = "can-rig";
    eg_glove_init(&glove, &cfg);
}

static void run(uint32_t us)
{
    uint32_t end = t_us + us;
    while ((int32_t)(t_us - end) < 0) {
        t_us += 100;
        eg_glove_poll(&glove);
    }
}

static const egv_can_frame_t *find_response(uint8_t token, size_t from)
{
    for (size_t i = from; i < n_sent; i++) {
        if (sent[i].id == eg_can_id(EG_CAN_F_RESPONSE, egv_can_node) && sent[i].data[1] == token) {
            return &sent[i];
        }
    }
    return NULL;
}

static void test_glove_streams_three_frames_per_sample_and_pairs_by_seq8(void **st)
{
    (void)st;
    boot_glove();
    run(2000000);
    size_t quat_h = 0, quat_f = 0, time = 0;
    uint8_t last_seq8 = 0;
    for (size_t i = 0; i < n_sent; i++) {
        uint16_t f = sent[i].id >> 7;
        assert_int_equal(sent[i].id & 0x7F, egv_can_node);
        if (f == EG_CAN_F_QUAT_HAND) {
            quat_h++;
            last_seq8 = sent[i].data[6];
            assert_int_equal(sent[i + 1].id >> 7, EG_CAN_F_QUAT_FOREARM);
            assert_int_equal(sent[i + 1].data[6], last_seq8);
            assert_int_equal(sent[i + 2].id >> 7, EG_CAN_F_TIME);
            assert_int_equal(sent[i + 2].data[0], last_seq8); /* seq low byte */
        }
        quat_f += f == EG_CAN_F_QUAT_FOREARM;
        time += f == EG_CAN_F_TIME;
    }
    assert_in_range(quat_h, 195, 201);
    assert_int_equal(quat_h, quat_f);
    assert_int_equal(quat_h, time);
}

static void test_glove_answers_can_commands_on_can(void **st)
{
    (void)st;
    boot_glove();
    run(1000000);
    /* WRITE_OFFSETS in six segments, then READ_OFFSETS: eight answer segments */
    uint8_t offs[22];
    for (int i = 0; i < 22; i++) {
        offs[i] = (uint8_t)(0xA0 + i);
    }
    const uint16_t cmd_id = eg_can_id(EG_CAN_F_COMMAND, egv_can_node);
    size_t from = n_sent;
    for (uint8_t seg = 0; seg < 6; seg++) {
        uint8_t d[8] = {EG_C_WRITE_OFFSETS, 33, 1, seg};
        uint8_t dlc = seg == 5 ? 6 : 8;
        memcpy(d + 4, offs + 4 * seg, (size_t)(dlc - 4));
        eg_glove_can_rx(&glove, cmd_id, d, dlc);
    }
    run(200000);
    const egv_can_frame_t *a = find_response(33, from);
    assert_non_null(a);
    assert_int_equal(a->data[0], EG_T_ACK);
    assert_int_equal(a->dlc, 3);
    from = n_sent;
    const uint8_t rd[3] = {EG_C_READ_OFFSETS, 34, 1};
    eg_glove_can_rx(&glove, cmd_id, rd, 3);
    run(200000);
    uint8_t got[24] = {0};
    int segs = 0;
    for (size_t i = from; i < n_sent; i++) {
        if (sent[i].id == eg_can_id(EG_CAN_F_RESPONSE, egv_can_node) && sent[i].data[1] == 34) {
            assert_int_equal(sent[i].data[0], EG_T_ACK);
            assert_int_equal(sent[i].data[3], 1);
            memcpy(got + 3 * sent[i].data[4], sent[i].data + 5, (size_t)(sent[i].dlc - 5));
            segs++;
        }
    }
    assert_int_equal(segs, 8);
    assert_memory_equal(got, offs, 22);
}

static void test_invalid_can_commands_get_their_nack(void **st)
{
    (void)st;
    for (size_t i = 0; i < egv_can_invalid_count; i++) {
        const egv_can_invalid_t *v = &egv_can_invalid[i];
        boot_glove();
        size_t from = n_sent;
        eg_glove_can_rx(&glove, v->frame.id, v->frame.data, v->frame.dlc);
        bool found = false;
        for (size_t k = from; k < n_sent; k++) {
            if (sent[k].id == v->response.id) {
                expect_frames(v->name, &v->response, 1, k);
                found = true;
                break;
            }
        }
        if (!found) {
            fail_msg("%s: no response", v->name);
        }
    }
}

/* ---- segmented WRITE_OFFSETS edge cases (SPEC 7.4): one answer per sequence ---------- */

static void send_segment(uint8_t token, uint8_t sensor, uint8_t seg)
{
    uint8_t d[8] = {EG_C_WRITE_OFFSETS, token, sensor, seg, 1, 2, 3, 4};
    eg_glove_can_rx(&glove, (uint16_t)(0x080 + egv_can_node), d, seg == 5 ? 6 : 8);
}

/* Answers (ACK/NACK RESPONSE frames) carrying `token` since `from`; the last in *last. */
static int answers_for(uint8_t token, size_t from, const egv_can_frame_t **last)
{
    int n = 0;
    for (size_t k = from; k < n_sent; k++) {
        if (sent[k].id == 0x100 + egv_can_node && sent[k].data[1] == token) {
            n++;
            *last = &sent[k];
        }
    }
    return n;
}

static void test_segmented_write_offsets_edge_cases(void **st)
{
    (void)st;
    const egv_can_frame_t *r = NULL;
    boot_glove();
    run(1000000);
    /* an invalid sensor: one NACK BAD_VALUE detail 1, not one per segment */
    size_t from = n_sent;
    for (uint8_t seg = 0; seg < 6; seg++) {
        send_segment(40, 2, seg);
    }
    run(300000);
    assert_int_equal(answers_for(40, from, &r), 1);
    assert_int_equal(r->data[0], EG_T_NACK);
    assert_int_equal(r->data[3], EG_E_BAD_VALUE);
    assert_int_equal(r->data[4], 1);
    /* a token change mid-sequence: the abandoned command gets its NACK (detail 3), the
     * new one runs and is ACKed */
    from = n_sent;
    send_segment(41, 0, 0);
    send_segment(41, 0, 1);
    for (uint8_t seg = 0; seg < 6; seg++) {
        send_segment(42, 0, seg);
    }
    run(300000);
    assert_int_equal(answers_for(41, from, &r), 1);
    assert_int_equal(r->data[0], EG_T_NACK);
    assert_int_equal(r->data[4], 3);
    assert_int_equal(answers_for(42, from, &r), 1);
    assert_int_equal(r->data[0], EG_T_ACK);
    send_segment(41, 0, 2); /* a late segment of the abandoned one: already answered */
    run(100000);
    assert_int_equal(answers_for(41, from, &r), 1);
    /* a repeated segment 0 of the same token restarts it: still one answer, an ACK */
    from = n_sent;
    send_segment(43, 1, 0);
    send_segment(43, 1, 1);
    for (uint8_t seg = 0; seg < 6; seg++) {
        send_segment(43, 1, seg);
    }
    run(300000);
    assert_int_equal(answers_for(43, from, &r), 1);
    assert_int_equal(r->data[0], EG_T_ACK);
    /* a segment out of order: one NACK, the rest of that sequence ignored */
    from = n_sent;
    send_segment(44, 0, 0);
    send_segment(44, 0, 2);
    send_segment(44, 0, 3);
    send_segment(44, 0, 4);
    send_segment(44, 0, 5);
    run(300000);
    assert_int_equal(answers_for(44, from, &r), 1);
    assert_int_equal(r->data[0], EG_T_NACK);
    assert_int_equal(r->data[4], 3);
}

static void test_segmented_sequences_match_vectors(void **st)
{
    (void)st;
    assert_true(egv_can_segmented_count >= 4);
    for (size_t i = 0; i < egv_can_segmented_count; i++) {
        const egv_can_segmented_t *v = &egv_can_segmented[i];
        boot_glove();
        run(1000000);
        size_t from = n_sent;
        for (size_t k = 0; k < v->n_frames; k++) {
            eg_glove_can_rx(&glove, v->frames[k].id, v->frames[k].data, v->frames[k].dlc);
        }
        run(300000);
        size_t got = 0;
        for (size_t k = from; k < n_sent; k++) {
            if (sent[k].id != v->responses[0].id) {
                continue;
            }
            if (got >= v->n_responses) {
                fail_msg("%s: more than %zu answers", v->name, v->n_responses);
            }
            const egv_can_frame_t *w = &v->responses[got];
            if (sent[k].dlc != w->dlc || memcmp(sent[k].data, w->data, w->dlc) != 0) {
                fail_msg("%s: answer %zu differs (%02x %02x %02x)", v->name, got, sent[k].data[0],
                         sent[k].data[1], sent[k].data[2]);
            }
            got++;
        }
        if (got != v->n_responses) {
            fail_msg("%s: %zu answers, want %zu", v->name, got, v->n_responses);
        }
    }
}

static void test_identify_over_can_carries_the_board_name(void **st)
{
    (void)st;
    boot_glove();
    /* sent at boot: pages 0, 1, 2 and one name page for "can-rig" */
    assert_int_equal(n_sent, 4);
    assert_int_equal(sent[3].data[0], 3);
    assert_memory_equal(sent[3].data + 1, "can-rig", 7);
    assert_int_equal(sent[1].data[5], 7); /* name_len on page 1 */
}

static void test_refused_can_frames_are_counted(void **st)
{
    (void)st;
    boot_glove();
    run(1000000);
    uint32_t before = glove.frames_dropped;
    refuse = true;
    run(100000);
    refuse = false;
    assert_in_range(glove.frames_dropped - before, 27, 33); /* ~10 samples x 3 frames */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_device_messages_match_vectors),
        cmocka_unit_test(test_commands_parse_from_vectors),
        cmocka_unit_test(test_commands_for_other_nodes_are_ignored),
        cmocka_unit_test(test_glove_streams_three_frames_per_sample_and_pairs_by_seq8),
        cmocka_unit_test(test_glove_answers_can_commands_on_can),
        cmocka_unit_test(test_invalid_can_commands_get_their_nack),
        cmocka_unit_test(test_segmented_write_offsets_edge_cases),
        cmocka_unit_test(test_segmented_sequences_match_vectors),
        cmocka_unit_test(test_identify_over_can_carries_the_board_name),
        cmocka_unit_test(test_refused_can_frames_are_counted),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
