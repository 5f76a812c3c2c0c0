#include "eg_proto.h"

size_t eg_sample_body(const eg_sample_t *m, uint8_t *out)
{
    eg_put_u16(out, m->seq);
    eg_put_u32(out + 2, m->t_us);
    uint8_t *p = out + 6;
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        for (unsigned k = 0; k < 4; k++) {
            eg_put_u16(p + 2 * k, (uint16_t)m->sensor[s].quat[k]);
        }
        p[8] = m->sensor[s].calib_stat;
        p[9] = m->sensor[s].flags;
        p += 10;
    }
    return EG_SAMPLE_BODY_LEN;
}

size_t eg_status_body(const eg_status_t *m, uint8_t *out)
{
    eg_put_u32(out, m->uptime_ms);
    eg_put_u32(out + 4, m->frames_dropped);
    eg_put_u16(out + 8, m->rx_errors);
    out[10] = m->streaming;
    uint8_t *p = out + 11;
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        const eg_status_sensor_t *q = &m->sensor[s];
        p[0] = q->sys_status;
        p[1] = q->sys_err;
        p[2] = q->st_result;
        p[3] = q->opr_mode;
        p[4] = q->calib_stat;
        p[5] = q->driver_state;
        eg_put_u32(p + 6, q->i2c_errors);
        eg_put_u16(p + 10, q->reinit_count);
        p += 12;
    }
    for (unsigned s = 0; s < EG_SENSORS; s++) { /* SPEC 1.4, appended */
        eg_put_u16(p, m->sensor[s].backoff_count);
        p[2] = m->sensor[s].health;
        p += 3;
    }
    p[0] = m->clock_source;
    eg_put_u16(p + 1, m->nacks_suppressed); /* SPEC 1.4, the last field */
    return EG_STATUS_BODY_LEN;
}

size_t eg_identify_body(const eg_identify_t *m, uint8_t *out)
{
    out[0] = m->fw_version[0];
    out[1] = m->fw_version[1];
    out[2] = m->fw_version[2];
    out[3] = m->protocol_version;
    eg_put_u16(out + 4, m->rate_hz);
    out[6] = m->node_id;
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        uint8_t *p = out + 7 + 4 * s;
        p[0] = m->sensor[s].chip_id;
        eg_put_u16(p + 1, m->sensor[s].sw_rev);
        p[3] = m->sensor[s].placement;
    }
    uint8_t n = m->name_len > EG_BOARD_NAME_MAX ? (uint8_t)EG_BOARD_NAME_MAX : m->name_len;
    out[15] = n;
    for (uint8_t i = 0; i < n; i++) {
        out[16 + i] = (uint8_t)m->board_name[i];
    }
    out[16 + n] = m->health[0]; /* SPEC 1.4, appended after the name */
    out[17 + n] = m->health[1];
    out[18 + n] = m->clock_source;
    return EG_IDENTIFY_BODY_MIN + n + EG_IDENTIFY_EXT_LEN;
}

size_t eg_command_body_len(uint8_t type)
{
    switch (type) {
    case EG_C_IDENTIFY:
    case EG_C_START:
    case EG_C_STOP:
    case EG_C_GET_STATUS:
        return 1;
    case EG_C_READ_OFFSETS:
    case EG_C_SAVE_OFFSETS:
    case EG_C_RESET_SENSOR:
        return 2;
    case EG_C_SET_RATE:
    case EG_C_SET_PLACEMENT:
        return 3;
    case EG_C_WRITE_OFFSETS:
        return 2 + EG_OFFSETS_LEN;
    default:
        return 0;
    }
}

static bool fail(eg_nack_t *n, uint8_t error, uint8_t detail)
{
    n->error = error;
    n->detail = detail;
    return false;
}

bool eg_command_parse(const uint8_t *frame, size_t frame_len, eg_command_t *cmd,
                      eg_nack_t *nack)
{
    const uint8_t type = eg_frame_type(frame);
    const uint8_t *body = eg_frame_body(frame);
    const size_t len = eg_frame_body_len(frame_len);

    *cmd = (eg_command_t){0};
    nack->token = len > 0 ? body[0] : 0;
    nack->command = type;
    const size_t want = eg_command_body_len(type);
    if (want == 0) {
        return fail(nack, EG_E_UNKNOWN_COMMAND, type);
    }
    if (len != want) {
        return fail(nack, EG_E_BAD_LENGTH, (uint8_t)want);
    }
    cmd->type = type;
    cmd->token = body[0];
    switch (type) {
    case EG_C_SET_RATE:
        cmd->rate_hz = eg_get_u16(body + 1);
        if (cmd->rate_hz < EG_RATE_MIN_HZ || cmd->rate_hz > EG_RATE_MAX_HZ) {
            return fail(nack, EG_E_BAD_VALUE, 1);
        }
        break;
    case EG_C_SET_PLACEMENT:
        cmd->sensor = body[1];
        cmd->placement = body[2];
        if (cmd->sensor >= EG_SENSORS) {
            return fail(nack, EG_E_BAD_VALUE, 1);
        }
        if (cmd->placement > 7) {
            return fail(nack, EG_E_BAD_VALUE, 2);
        }
        break;
    case EG_C_SAVE_OFFSETS:
        cmd->sensor = body[1];
        if (cmd->sensor >= EG_SENSORS && cmd->sensor != EG_SENSOR_BOTH) {
            return fail(nack, EG_E_BAD_VALUE, 1);
        }
        break;
    case EG_C_READ_OFFSETS:
    case EG_C_RESET_SENSOR:
    case EG_C_WRITE_OFFSETS:
        cmd->sensor = body[1];
        if (cmd->sensor >= EG_SENSORS) {
            return fail(nack, EG_E_BAD_VALUE, 1);
        }
        if (type == EG_C_WRITE_OFFSETS) {
            for (unsigned i = 0; i < EG_OFFSETS_LEN; i++) {
                cmd->offsets[i] = body[2 + i];
            }
        }
        break;
    default:
        break;
    }
    return true;
}

uint8_t eg_sensor_flags(uint8_t driver_state, bool transfer_failed, bool read_valid,
                        bool reset_seen, bool *fault_latch)
{
    const bool running = driver_state == EG_DRIVER_RUNNING;
    /* FAULT: backing off, the last transfer failed, or a probe of a chip that failed */
    *fault_latch = driver_state == EG_DRIVER_BACKING_OFF || transfer_failed ||
                   (*fault_latch && driver_state == EG_DRIVER_PROBING);
    uint8_t f = running && read_valid ? EG_FLAG_VALID : 0u;
    if (reset_seen) {
        f |= EG_FLAG_RESET_SEEN;
    }
    if (*fault_latch) {
        f |= EG_FLAG_FAULT;
    } else if (!running) {
        f |= EG_FLAG_CONFIGURING; /* never both: the driver re-initialises, or boots */
    }
    return f;
}
