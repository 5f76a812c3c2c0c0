#include "eg_can.h"

static unsigned send(const eg_can_t *can, uint8_t function, uint8_t node, const uint8_t *d,
                     uint8_t dlc)
{
    return can->send(can->ctx, eg_can_id(function, node), d, dlc) ? 0u : 1u;
}

unsigned eg_can_send_sample(const eg_can_t *can, uint8_t node, const eg_sample_t *m)
{
    unsigned refused = 0;
    for (unsigned k = 0; k < EG_SENSORS; k++) {
        const eg_sample_sensor_t *s = &m->sensor[k];
        int32_t q[4] = {s->quat[0], s->quat[1], s->quat[2], s->quat[3]};
        if (q[0] < 0) { /* send w >= 0: -q is the same rotation */
            for (unsigned j = 0; j < 4; j++) {
                q[j] = -q[j];
            }
        }
        uint8_t d[8];
        for (unsigned j = 1; j < 4; j++) {
            int32_t v = q[j] > 32767 ? 32767 : q[j]; /* only -(-32768), never a unit quaternion */
            eg_put_u16(d + 2 * (j - 1), (uint16_t)(int16_t)v);
        }
        d[6] = (uint8_t)(m->seq & 0xFFu);
        d[7] = (uint8_t)(s->flags & 0x0Fu);
        refused += send(can, (uint8_t)(EG_CAN_F_QUAT_HAND + k), node, d, 8);
    }
    uint8_t t[8];
    eg_put_u16(t, m->seq);
    eg_put_u32(t + 2, m->t_us);
    t[6] = m->sensor[0].calib_stat;
    t[7] = m->sensor[1].calib_stat;
    refused += send(can, EG_CAN_F_TIME, node, t, 8);
    return refused;
}

unsigned eg_can_send_status(const eg_can_t *can, uint8_t node, const eg_status_t *m)
{
    uint8_t d[8];
    eg_put_u32(d, m->uptime_ms);
    eg_put_u16(d + 4, (uint16_t)(m->frames_dropped & 0xFFFFu));
    d[6] = (uint8_t)(m->rx_errors & 0xFFu);
    d[7] = m->streaming;
    unsigned refused = send(can, EG_CAN_F_STATUS_GLOVE, node, d, 8);
    for (unsigned k = 0; k < EG_SENSORS; k++) {
        const eg_status_sensor_t *s = &m->sensor[k];
        d[0] = s->sys_status;
        d[1] = s->sys_err;
        d[2] = (uint8_t)((s->st_result & 0x0Fu) | (uint8_t)((s->driver_state & 0x0Fu) << 4));
        d[3] = s->opr_mode;
        d[4] = s->calib_stat;
        eg_put_u16(d + 5, (uint16_t)(s->i2c_errors & 0xFFFFu));
        d[7] = (uint8_t)(s->reinit_count & 0xFFu);
        refused += send(can, (uint8_t)(EG_CAN_F_STATUS_HAND + k), node, d, 8);
    }
    return refused;
}

unsigned eg_can_send_identify(const eg_can_t *can, uint8_t node, const eg_identify_t *m)
{
    uint8_t d[8] = {0, m->fw_version[0], m->fw_version[1], m->fw_version[2],
                    m->protocol_version, 0, 0, m->node_id};
    eg_put_u16(d + 5, m->rate_hz);
    unsigned refused = send(can, EG_CAN_F_IDENTIFY, node, d, 8);
    const uint8_t n = m->name_len > EG_BOARD_NAME_MAX ? (uint8_t)EG_BOARD_NAME_MAX : m->name_len;
    for (uint8_t k = 0; k < EG_SENSORS; k++) {
        uint8_t p[8] = {(uint8_t)(1u + k), m->sensor[k].chip_id, 0, 0, m->sensor[k].placement,
                        k == 0 ? n : 0u, 0, 0};
        eg_put_u16(p + 2, m->sensor[k].sw_rev);
        refused += send(can, EG_CAN_F_IDENTIFY, node, p, 8);
    }
    for (uint8_t i = 0; i < n; i = (uint8_t)(i + 7u)) {
        uint8_t p[8] = {(uint8_t)(3u + i / 7u), 0, 0, 0, 0, 0, 0, 0};
        for (uint8_t j = 0; j < 7 && i + j < n; j++) {
            p[1 + j] = (uint8_t)m->board_name[i + j];
        }
        refused += send(can, EG_CAN_F_IDENTIFY, node, p, 8);
    }
    return refused;
}

unsigned eg_can_send_ack(const eg_can_t *can, uint8_t node, uint8_t token, uint8_t command)
{
    const uint8_t d[3] = {EG_T_ACK, token, command};
    return send(can, EG_CAN_F_RESPONSE, node, d, 3);
}

unsigned eg_can_send_nack(const eg_can_t *can, uint8_t node, const eg_nack_t *nack)
{
    const uint8_t d[5] = {EG_T_NACK, nack->token, nack->command, nack->error, nack->detail};
    return send(can, EG_CAN_F_RESPONSE, node, d, 5);
}

unsigned eg_can_send_offsets(const eg_can_t *can, uint8_t node, uint8_t token, uint8_t command,
                             uint8_t sensor, const uint8_t offsets[EG_OFFSETS_LEN])
{
    unsigned refused = 0;
    for (uint8_t seg = 0; seg < EG_CAN_ACK_OFFSETS_SEGMENTS; seg++) {
        uint8_t d[8] = {EG_T_ACK, token, command, sensor, seg, 0, 0, 0};
        uint8_t dlc = 5;
        for (uint8_t j = 0; j < 3 && 3u * seg + j < EG_OFFSETS_LEN; j++) {
            d[5 + j] = offsets[3u * seg + j];
            dlc++;
        }
        refused += send(can, EG_CAN_F_RESPONSE, node, d, dlc);
    }
    return refused;
}

static eg_can_rx_result_t nack_with(eg_nack_t *nack, uint8_t token, uint8_t command,
                                    uint8_t error, uint8_t detail)
{
    *nack = (eg_nack_t){token, command, error, detail};
    return EG_CAN_RX_NACK;
}

/* NACK a WRITE_OFFSETS sequence: forget it, and ignore its remaining segments. */
static eg_can_rx_result_t seq_nack(eg_can_rx_t *st, eg_nack_t *nack, uint8_t token,
                                   uint8_t error, uint8_t detail)
{
    st->active = false;
    st->answered_valid = true;
    st->answered_token = token;
    return nack_with(nack, token, EG_C_WRITE_OFFSETS, error, detail);
}

bool eg_can_take_abandoned(eg_can_rx_t *st, eg_nack_t *nack)
{
    if (!st->abandoned_valid) {
        return false;
    }
    *nack = st->abandoned;
    st->abandoned_valid = false;
    return true;
}

eg_can_rx_result_t eg_can_parse_command(eg_can_rx_t *st, uint8_t node, uint16_t id,
                                        const uint8_t *data, uint8_t dlc, eg_command_t *cmd,
                                        eg_nack_t *nack)
{
    if (id != eg_can_id(EG_CAN_F_COMMAND, node)) {
        return EG_CAN_RX_IGNORED;
    }
    if (dlc < 2 || dlc > 8) {
        return nack_with(nack, dlc >= 2 ? data[1] : 0, dlc >= 1 ? data[0] : 0, EG_E_BAD_LENGTH, 2);
    }
    const uint8_t type = data[0];
    const uint8_t token = data[1];
    if (type != EG_C_WRITE_OFFSETS) {
        /* Same body as on the serial link: validate it with the same parser. */
        uint8_t frame[4 + 8] = {EG_PROTOCOL_VERSION, type};
        for (uint8_t i = 1; i < dlc; i++) {
            frame[1 + i] = data[i];
        }
        if (!eg_command_parse(frame, (size_t)dlc + 3u, cmd, nack)) {
            if (nack->error == EG_E_BAD_LENGTH) {
                nack->detail = (uint8_t)(nack->detail + 1u); /* the DLC it needs */
            }
            return EG_CAN_RX_NACK;
        }
        return EG_CAN_RX_COMMAND;
    }
    /* WRITE_OFFSETS: six segments, in order; one answer per sequence (SPEC 7.4). */
    if (dlc < 4) {
        return seq_nack(st, nack, token, EG_E_BAD_LENGTH, 8);
    }
    const uint8_t sensor = data[2];
    const uint8_t seg = data[3];
    const uint8_t want = seg == EG_CAN_WRITE_OFFSETS_SEGMENTS - 1u ? 6u : 8u;
    const bool continues = st->active && seg > 0 && seg == st->next_segment &&
                           token == st->token && sensor == st->sensor;
    if (seg > 0 && !continues && st->answered_valid && token == st->answered_token) {
        return EG_CAN_RX_IGNORED; /* the rest of a sequence already answered */
    }
    if (st->active && !continues && token != st->token) {
        /* another command cuts this sequence short: it is owed its one answer */
        st->abandoned = (eg_nack_t){st->token, type, EG_E_BAD_VALUE, 3};
        st->abandoned_valid = true;
        st->answered_valid = true;
        st->answered_token = st->token;
        st->active = false;
    }
    if (sensor >= EG_SENSORS) {
        return seq_nack(st, nack, token, EG_E_BAD_VALUE, 1);
    }
    if (seg >= EG_CAN_WRITE_OFFSETS_SEGMENTS || (seg > 0 && !continues)) {
        return seq_nack(st, nack, token, EG_E_BAD_VALUE, 3);
    }
    if (dlc != want) {
        return seq_nack(st, nack, token, EG_E_BAD_LENGTH, want);
    }
    if (seg == 0) {
        if (st->answered_valid && token == st->answered_token) {
            st->answered_valid = false; /* the token is reused by a new command */
        }
        st->active = true;
        st->token = token;
        st->sensor = sensor;
    }
    for (uint8_t j = 0; j < dlc - 4u; j++) {
        st->offsets[4u * seg + j] = data[4 + j];
    }
    st->next_segment = (uint8_t)(seg + 1u);
    if (st->next_segment < EG_CAN_WRITE_OFFSETS_SEGMENTS) {
        return EG_CAN_RX_PENDING;
    }
    st->active = false;
    *cmd = (eg_command_t){.type = type, .token = token, .sensor = sensor};
    for (unsigned i = 0; i < EG_OFFSETS_LEN; i++) {
        cmd->offsets[i] = st->offsets[i];
    }
    return EG_CAN_RX_COMMAND;
}
