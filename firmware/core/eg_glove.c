#include "eg_glove.h"

#include "eg_crc.h"

/* ---- output ------------------------------------------------------------------------ */

/* `lead`: a lone 0x00 before the frame, in the same write (SPEC 1.3). Answers carry it,
 * so a host that opened the port mid-frame decodes the answer to its first command
 * without waiting for the stream's next delimiter; samples do not (a byte each). */
static void emit(eg_glove_t *g, uint8_t type, const uint8_t *body, size_t len, bool lead)
{
    uint8_t wire[1 + EG_WIRE_MAX];
    wire[0] = 0x00;
    size_t n = eg_frame_encode(EG_PROTOCOL_VERSION, type, body, len, wire + 1, EG_WIRE_MAX);
    const uint8_t *from = lead ? wire : wire + 1;
    if (n == 0 || !g->cfg.output.write(g->cfg.output.ctx, from, n + (lead ? 1u : 0u))) {
        g->frames_dropped++;
    }
}

static void send_frame(eg_glove_t *g, uint8_t type, const uint8_t *body, size_t len)
{
    emit(g, type, body, len, false);
}

static void send_ack(eg_glove_t *g, uint8_t token, uint8_t command, const uint8_t *result,
                     size_t rlen)
{
    uint8_t body[2 + EG_IDENTIFY_BODY_MIN + EG_BOARD_NAME_MAX + EG_IDENTIFY_EXT_LEN + 1 + 2 * EG_OFFSETS_LEN];
    body[0] = token;
    body[1] = command;
    for (size_t i = 0; i < rlen && i + 2 < sizeof body; i++) {
        body[2 + i] = result[i];
    }
    emit(g, EG_T_ACK, body, 2 + rlen, true);
}

static void send_nack(eg_glove_t *g, uint8_t token, uint8_t command, uint8_t error,
                      uint8_t detail)
{
    const uint8_t body[EG_NACK_BODY_LEN] = {token, command, error, detail};
    emit(g, EG_T_NACK, body, sizeof body, true);
}

static uint32_t now_us(const eg_glove_t *g) { return g->cfg.clock.now_us(g->cfg.clock.ctx); }

static bool has_can(const eg_glove_t *g) { return g->cfg.can.send != 0 && g->cfg.node_id != 0; }


/* Answer a command on the link it came from. On CAN the result is spread over the frames
 * SPEC 7.4 gives for that command. */
static void reply_ack(eg_glove_t *g, bool via_can, uint8_t token, uint8_t command,
                      const uint8_t *result, size_t rlen)
{
    if (!via_can) {
        send_ack(g, token, command, result, rlen);
        return;
    }
    const eg_can_t *can = &g->cfg.can;
    const uint8_t node = g->cfg.node_id;
    unsigned refused = 0;
    if ((command == EG_C_READ_OFFSETS || command == EG_C_SAVE_OFFSETS) &&
        rlen >= 1 + EG_OFFSETS_LEN) {
        if (result[0] == EG_SENSOR_BOTH && rlen >= 1 + 2 * EG_OFFSETS_LEN) {
            refused += eg_can_send_offsets(can, node, token, command, 0, result + 1);
            refused += eg_can_send_offsets(can, node, token, command, 1,
                                           result + 1 + EG_OFFSETS_LEN);
        } else {
            refused += eg_can_send_offsets(can, node, token, command, result[0], result + 1);
        }
    } else {
        refused += eg_can_send_ack(can, node, token, command);
        if (command == EG_C_IDENTIFY) {
            eg_identify_t id;
            eg_glove_identify(g, &id);
            refused += eg_can_send_identify(can, node, &id);
        } else if (command == EG_C_GET_STATUS) {
            eg_status_t st;
            eg_glove_status(g, &st);
            refused += eg_can_send_status(can, node, &st);
        }
    }
    g->frames_dropped += refused;
}

static void reply_nack(eg_glove_t *g, bool via_can, uint8_t token, uint8_t command,
                       uint8_t error, uint8_t detail)
{
    if (!via_can) {
        send_nack(g, token, command, error, detail);
        return;
    }
    const eg_nack_t n = {token, command, error, detail};
    g->frames_dropped += eg_can_send_nack(&g->cfg.can, g->cfg.node_id, &n);
}

/* ---- offsets records (SPEC section 6) -------------------------------------------------- */

void eg_record_encode(uint8_t sensor, uint8_t placement, const uint8_t offsets[EG_OFFSETS_LEN],
                      uint8_t out[EG_RECORD_LEN])
{
    out[0] = 'E';
    out[1] = 'G';
    out[2] = 'O';
    out[3] = EG_RECORD_VERSION;
    out[4] = sensor;
    out[5] = placement;
    for (unsigned i = 0; i < EG_OFFSETS_LEN; i++) {
        out[6 + i] = offsets[i];
    }
    eg_put_u16(out + 28, eg_crc16(EG_CRC16_INIT, out, 28));
}

bool eg_record_parse(const uint8_t *rec, size_t len, uint8_t sensor, uint8_t *placement,
                     uint8_t offsets[EG_OFFSETS_LEN])
{
    if (len != EG_RECORD_LEN || rec[0] != 'E' || rec[1] != 'G' || rec[2] != 'O' ||
        rec[3] != EG_RECORD_VERSION || rec[4] != sensor || rec[5] > 7 ||
        eg_crc16(EG_CRC16_INIT, rec, 28) != eg_get_u16(rec + 28)) {
        return false;
    }
    *placement = rec[5];
    for (unsigned i = 0; i < EG_OFFSETS_LEN; i++) {
        offsets[i] = rec[6 + i];
    }
    return true;
}

static bool store_offsets(eg_glove_t *g, uint8_t s, const uint8_t offsets[EG_OFFSETS_LEN])
{
    uint8_t rec[EG_RECORD_LEN];
    if (g->cfg.storage.save == 0) {
        return false;
    }
    eg_record_encode(s, g->imu[s].cfg.placement, offsets, rec);
    return g->cfg.storage.save(g->cfg.storage.ctx, s, rec, sizeof rec);
}

/* ---- status and identify ---------------------------------------------------------------- */

void eg_glove_status(const eg_glove_t *g, eg_status_t *out)
{
    *out = (eg_status_t){0};
    out->uptime_ms = g->uptime_ms;
    out->frames_dropped = g->frames_dropped;
    out->rx_errors = g->rx_errors;
    out->nacks_suppressed = g->nacks_suppressed;
    out->streaming = g->streaming ? 1u : 0u;
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        const eg_bno055_t *d = &g->imu[s];
        eg_status_sensor_t *q = &out->sensor[s];
        q->sys_status = d->regs.sys_status;
        q->sys_err = d->regs.sys_err;
        q->st_result = d->regs.st_result;
        q->opr_mode = d->regs.opr_mode;
        q->calib_stat = d->regs.calib_stat;
        q->driver_state = (uint8_t)d->state;
        q->i2c_errors = d->i2c_errors;
        q->reinit_count = d->reinit_count;
        q->backoff_count = d->backoff_count;
        q->health = eg_bno055_health(d);
    }
    out->clock_source = g->cfg.clock_source;
}

void eg_glove_identify(const eg_glove_t *g, eg_identify_t *out)
{
    *out = (eg_identify_t){0};
    out->fw_version[0] = EG_FW_VERSION_MAJOR;
    out->fw_version[1] = EG_FW_VERSION_MINOR;
    out->fw_version[2] = EG_FW_VERSION_PATCH;
    out->protocol_version = EG_PROTOCOL_VERSION;
    out->rate_hz = g->rate_hz;
    out->node_id = g->cfg.node_id;
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        out->sensor[s].chip_id = g->imu[s].regs.chip_id;
        out->sensor[s].sw_rev = g->imu[s].regs.sw_rev;
        out->sensor[s].placement = g->imu[s].cfg.placement;
        out->health[s] = eg_bno055_health(&g->imu[s]);
    }
    out->clock_source = g->cfg.clock_source;
    const char *name = g->cfg.board_name != 0 ? g->cfg.board_name : "";
    uint8_t n = 0;
    while (n < EG_BOARD_NAME_MAX && name[n] != '\0') {
        out->board_name[n] = name[n];
        n++;
    }
    out->name_len = n;
}

static void send_identify(eg_glove_t *g, bool as_ack, uint8_t token)
{
    eg_identify_t id;
    uint8_t body[EG_IDENTIFY_BODY_MIN + EG_BOARD_NAME_MAX + EG_IDENTIFY_EXT_LEN];
    eg_glove_identify(g, &id);
    size_t n = eg_identify_body(&id, body);
    if (as_ack) {
        send_ack(g, token, EG_C_IDENTIFY, body, n);
    } else {
        send_frame(g, EG_T_IDENTIFY, body, n);
    }
}

static void set_rate(eg_glove_t *g, uint16_t hz, uint32_t now)
{
    g->rate_hz = hz;
    g->period_us = 1000000u / hz;
    g->next_sample_us = now + g->period_us;
}

/* ---- init ----------------------------------------------------------------------------------- */

void eg_glove_init(eg_glove_t *g, const eg_glove_config_t *cfg)
{
    *g = (eg_glove_t){0};
    g->cfg = *cfg;
    const uint32_t now = now_us(g);
    g->last_now_us = now;
    g->seq = cfg->first_seq;
    g->streaming = true;
    set_rate(g, cfg->rate_hz >= EG_RATE_MIN_HZ && cfg->rate_hz <= EG_RATE_MAX_HZ
                    ? cfg->rate_hz : (uint16_t)EG_DEFAULT_RATE_HZ, now);
    g->next_status_us = now + EG_STATUS_PERIOD_US;
    eg_rx_init(&g->rx, true);

    for (uint8_t s = 0; s < EG_SENSORS; s++) {
        uint8_t rec[EG_RECORD_LEN];
        uint8_t offsets[EG_OFFSETS_LEN];
        uint8_t placement = 0;
        bool have = false;
        if (g->cfg.storage.load != 0) {
            size_t n = g->cfg.storage.load(g->cfg.storage.ctx, s, rec, sizeof rec);
            have = eg_record_parse(rec, n, s, &placement, offsets);
        }
        if (have) {
            g->cfg.sensor[s].placement = placement;
        }
        eg_bno055_init(&g->imu[s], &g->cfg.bus[s], &g->cfg.sensor[s], have ? offsets : 0, now);
    }
    const uint8_t zero = 0;
    (void)g->cfg.output.write(g->cfg.output.ctx, &zero, 1); /* delimit the first frame */
    send_identify(g, false, 0);
    if (has_can(g)) {
        eg_identify_t id;
        eg_glove_identify(g, &id);
        g->frames_dropped += eg_can_send_identify(&g->cfg.can, g->cfg.node_id, &id);
    }
}

/* ---- commands --------------------------------------------------------------------------------- */

static eg_bno055_op_t op_for(uint8_t type)
{
    switch (type) {
    case EG_C_SET_PLACEMENT: return EG_BNO055_OP_SET_PLACEMENT;
    case EG_C_READ_OFFSETS:  return EG_BNO055_OP_READ_OFFSETS;
    case EG_C_SAVE_OFFSETS:  return EG_BNO055_OP_READ_OFFSETS;
    case EG_C_WRITE_OFFSETS: return EG_BNO055_OP_WRITE_OFFSETS;
    case EG_C_RESET_SENSOR:  return EG_BNO055_OP_RESET;
    default:                 return EG_BNO055_OP_NONE;
    }
}

static bool begin_op(eg_glove_t *g, uint8_t s, const eg_command_t *c, bool both, uint32_t now,
                     bool via_can)
{
    if (!eg_bno055_begin(&g->imu[s], op_for(c->type), c->offsets, c->placement)) {
        return false;
    }
    g->pending[s] = (eg_pending_t){.active = true, .type = c->type, .token = c->token,
                                   .both = both, .started_us = now, .via_can = via_can};
    return true;
}

static void handle_command(eg_glove_t *g, const eg_command_t *c, uint32_t now, bool via)
{
    switch (c->type) {
    case EG_C_IDENTIFY:
        if (via) {
            reply_ack(g, via, c->token, c->type, 0, 0);
        } else {
            send_identify(g, true, c->token);
        }
        return;
    case EG_C_START:
        if (!g->streaming) {
            g->streaming = true;
            g->next_sample_us = now;
        }
        reply_ack(g, via, c->token, c->type, 0, 0);
        return;
    case EG_C_STOP:
        g->streaming = false;
        reply_ack(g, via, c->token, c->type, 0, 0);
        return;
    case EG_C_SET_RATE:
        set_rate(g, c->rate_hz, now);
        reply_ack(g, via, c->token, c->type, 0, 0);
        return;
    case EG_C_GET_STATUS: {
        eg_status_t st;
        uint8_t body[EG_STATUS_BODY_LEN];
        eg_glove_status(g, &st);
        reply_ack(g, via, c->token, c->type, body, eg_status_body(&st, body));
        return;
    }
    default:
        break;
    }
    /* Sensor operations. */
    if (c->type == EG_C_SAVE_OFFSETS && c->sensor == EG_SENSOR_BOTH) {
        for (uint8_t s = 0; s < EG_SENSORS; s++) {
            if (g->pending[s].active) {
                reply_nack(g, via, c->token, c->type, EG_E_BUSY, s);
                return;
            }
            if (!eg_bno055_running(&g->imu[s])) {
                reply_nack(g, via, c->token, c->type, EG_E_SENSOR_UNAVAILABLE, s);
                return;
            }
        }
        if (!begin_op(g, 0, c, true, now, via)) {
            reply_nack(g, via, c->token, c->type, EG_E_SENSOR_UNAVAILABLE, 0);
            return;
        }
        if (!begin_op(g, 1, c, true, now, via)) {
            g->pending[0].active = false; /* its result is drained in poll */
            reply_nack(g, via, c->token, c->type, EG_E_SENSOR_UNAVAILABLE, 1);
        }
        return;
    }
    const uint8_t s = c->sensor;
    if (g->pending[s].active) {
        reply_nack(g, via, c->token, c->type, EG_E_BUSY, s);
        return;
    }
    if (!begin_op(g, s, c, false, now, via)) {
        reply_nack(g, via, c->token, c->type, EG_E_SENSOR_UNAVAILABLE, s);
    }
}

static void handle_frame(eg_glove_t *g, const uint8_t *frame, size_t len)
{
    eg_command_t cmd;
    eg_nack_t nack;
    if (!eg_command_parse(frame, len, &cmd, &nack)) {
        send_nack(g, nack.token, nack.command, nack.error, nack.detail);
        return;
    }
    handle_command(g, &cmd, now_us(g), false);
}

void eg_glove_can_rx(eg_glove_t *g, uint16_t id, const uint8_t *data, uint8_t dlc)
{
    eg_command_t cmd;
    eg_nack_t nack;
    if (!has_can(g)) {
        return;
    }
    eg_can_rx_result_t r = eg_can_parse_command(&g->can_rx, g->cfg.node_id, id, data, dlc, &cmd,
                                                &nack);
    eg_nack_t owed;
    if (eg_can_take_abandoned(&g->can_rx, &owed)) { /* a cut-short WRITE_OFFSETS first */
        reply_nack(g, true, owed.token, owed.command, owed.error, owed.detail);
    }
    switch (r) {
    case EG_CAN_RX_COMMAND:
        handle_command(g, &cmd, now_us(g), true);
        break;
    case EG_CAN_RX_NACK:
        reply_nack(g, true, nack.token, nack.command, nack.error, nack.detail);
        break;
    default:
        break;
    }
}

/* A frame that failed framing. Its NACK is rate-limited (SPEC 3.5, "Samples first"): two
 * garbage bytes would otherwise cost eleven of output and starve the SAMPLEs. A generic
 * cell rate algorithm: `tat` runs ahead of now by at most (BURST - 1) periods. */
static void bad_frame(eg_glove_t *g, uint8_t detail)
{
    g->rx_errors++;
    const uint32_t every =
        g->cfg.bad_frame_nack_every_us ? g->cfg.bad_frame_nack_every_us : EG_BAD_FRAME_NACK_EVERY_US;
    const uint32_t now = now_us(g);
    uint32_t ahead = g->bad_frame_nack_tat_us - now;
    if (ahead > EG_BAD_FRAME_NACK_BURST * every) { /* due in the past (or never set) */
        ahead = 0;
    }
    if (ahead > (EG_BAD_FRAME_NACK_BURST - 1u) * every) {
        g->nacks_suppressed++; /* wraps, like rx_errors */
        return;
    }
    g->bad_frame_nack_tat_us = now + ahead + every;
    send_nack(g, 0, 0, EG_E_BAD_FRAME, detail);
}

void eg_glove_rx(eg_glove_t *g, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        switch (eg_rx_push(&g->rx, data[i])) {
        case EG_RX_FRAME:
            handle_frame(g, g->rx.frame, g->rx.frame_len);
            break;
        case EG_RX_CRC_ERROR:
            bad_frame(g, EG_BAD_FRAME_CRC);
            break;
        case EG_RX_TRUNCATED:
            bad_frame(g, EG_BAD_FRAME_TRUNCATED);
            break;
        case EG_RX_OVERSIZE:
            bad_frame(g, EG_BAD_FRAME_OVERSIZE);
            break;
        case EG_RX_BAD_VERSION: {
            const uint8_t *f = g->rx.frame;
            send_nack(g, g->rx.frame_len > 4 ? f[2] : 0, f[1], EG_E_BAD_VERSION, f[0]);
            break;
        }
        case EG_RX_NONE:
        default:
            break;
        }
    }
}

/* ---- pending operations -------------------------------------------------------------------------- */

static void finish_both(eg_glove_t *g)
{
    eg_pending_t *p0 = &g->pending[0];
    eg_pending_t *p1 = &g->pending[1];
    if (!(p0->done && p1->done)) {
        return;
    }
    uint8_t result[1 + 2 * EG_OFFSETS_LEN];
    result[0] = EG_SENSOR_BOTH;
    for (unsigned i = 0; i < EG_OFFSETS_LEN; i++) {
        result[1 + i] = p0->result[i];
        result[1 + EG_OFFSETS_LEN + i] = p1->result[i];
    }
    const uint8_t token = p0->token;
    const bool via = p0->via_can;
    p0->active = p1->active = false;
    for (uint8_t s = 0; s < EG_SENSORS; s++) {
        if (!store_offsets(g, s, g->pending[s].result)) {
            reply_nack(g, via, token, EG_C_SAVE_OFFSETS, EG_E_STORAGE_FAILED, s);
            return;
        }
        /* What was saved is what a chip reset must get back, not the boot-time copy. */
        eg_bno055_set_restore_offsets(&g->imu[s], g->pending[s].result);
    }
    reply_ack(g, via, token, EG_C_SAVE_OFFSETS, result, sizeof result);
}

static void fail_pending(eg_glove_t *g, uint8_t s)
{
    eg_pending_t *p = &g->pending[s];
    reply_nack(g, p->via_can, p->token, p->type, EG_E_SENSOR_UNAVAILABLE, s);
    if (p->both) {
        g->pending[0].active = g->pending[1].active = false;
    }
    p->active = false;
}

static void poll_pending(eg_glove_t *g, uint8_t s, uint32_t now)
{
    eg_pending_t *p = &g->pending[s];
    if (!p->active || p->done) {
        if (!p->active) {
            (void)eg_bno055_op_result(&g->imu[s], p->result); /* drain orphaned results */
        }
        return;
    }
    uint8_t out[EG_OFFSETS_LEN];
    eg_bno055_op_status_t r = eg_bno055_op_result(&g->imu[s], out);
    if (r == EG_BNO055_OP_PENDING) {
        if (eg_time_reached(now, p->started_us + EG_OP_TIMEOUT_US)) {
            fail_pending(g, s);
        }
        return;
    }
    if (r != EG_BNO055_OP_DONE) {
        fail_pending(g, s); /* FAILED, or IDLE: the driver lost the operation */
        return;
    }
    if (p->type == EG_C_SAVE_OFFSETS && p->both) {
        for (unsigned i = 0; i < EG_OFFSETS_LEN; i++) {
            p->result[i] = out[i];
        }
        p->done = true;
        finish_both(g);
        return;
    }
    p->active = false;
    uint8_t result[1 + EG_OFFSETS_LEN];
    result[0] = s;
    for (unsigned i = 0; i < EG_OFFSETS_LEN; i++) {
        result[1 + i] = out[i];
    }
    switch (p->type) {
    case EG_C_READ_OFFSETS:
        reply_ack(g, p->via_can, p->token, p->type, result, sizeof result);
        break;
    case EG_C_SAVE_OFFSETS:
        if (store_offsets(g, s, out)) {
            eg_bno055_set_restore_offsets(&g->imu[s], out);
            reply_ack(g, p->via_can, p->token, p->type, result, sizeof result);
        } else {
            reply_nack(g, p->via_can, p->token, p->type, EG_E_STORAGE_FAILED, s);
        }
        break;
    default:
        reply_ack(g, p->via_can, p->token, p->type, 0, 0);
        break;
    }
}

/* ---- sampling ---------------------------------------------------------------------------------- */

_Static_assert(EG_BNO055_BACKOFF == EG_DRIVER_BACKING_OFF && EG_BNO055_PROBE == EG_DRIVER_PROBING &&
                   EG_BNO055_RUNNING == EG_DRIVER_RUNNING,
               "the driver's states are STATUS's driver_state numbers (SPEC 3.2)");

/* Flags say what the driver does now (SPEC 3.1; the rule is eg_sensor_flags). */
static void read_sensor(eg_glove_t *g, uint8_t s, uint32_t t, eg_sample_sensor_t *out)
{
    eg_bno055_t *d = &g->imu[s];
    *out = (eg_sample_sensor_t){0};
    bool valid = false;
    if (eg_bno055_running(d)) {
        uint8_t calib = 0;
        valid = eg_bno055_read_sample(d, t, out->quat, &calib);
        if (valid) {
            out->calib_stat = calib;
        } else {
            out->quat[0] = out->quat[1] = out->quat[2] = out->quat[3] = 0;
        }
    }
    if (eg_bno055_take_reset_seen(d)) {
        g->reset_pending[s] = true;
    }
    /* the state after the read: a read that failed may have sent the driver elsewhere */
    out->flags = eg_sensor_flags((uint8_t)d->state, d->consecutive_errors > 0,
                                 valid && eg_bno055_running(d), g->reset_pending[s],
                                 &g->faulted[s]);
    g->reset_pending[s] = false;
}

static void sample(eg_glove_t *g, uint32_t t)
{
    eg_sample_t m;
    uint8_t body[EG_SAMPLE_BODY_LEN];
    m.seq = g->seq++;
    m.t_us = t;
    for (uint8_t s = 0; s < EG_SENSORS; s++) {
        read_sensor(g, s, now_us(g), &m.sensor[s]);
    }
    g->samples_produced++;
    if (g->cfg.on_sample != 0) {
        g->cfg.on_sample(g->cfg.on_sample_ctx, &m);
    }
    send_frame(g, EG_T_SAMPLE, body, eg_sample_body(&m, body));
    if (has_can(g)) {
        g->frames_dropped += eg_can_send_sample(&g->cfg.can, g->cfg.node_id, &m);
    }
}

static void status(eg_glove_t *g, uint32_t now)
{
    eg_status_t st;
    uint8_t body[EG_STATUS_BODY_LEN];
    for (uint8_t s = 0; s < EG_SENSORS; s++) {
        if (eg_bno055_running(&g->imu[s])) {
            eg_bno055_read_status(&g->imu[s], now);
        }
        if (eg_bno055_take_reset_seen(&g->imu[s])) {
            g->reset_pending[s] = true;
        }
    }
    eg_glove_status(g, &st);
    send_frame(g, EG_T_STATUS, body, eg_status_body(&st, body));
    if (has_can(g)) {
        g->frames_dropped += eg_can_send_status(&g->cfg.can, g->cfg.node_id, &st);
    }
}

/* Advance a periodic deadline to the next instant of its grid after `now`. If the loop
 * fell more than a period behind (a hung bus timing out, a long interrupt), the missed
 * periods are skipped rather than sent in a burst of stale samples, and the grid keeps
 * its phase: sample times stay k * period apart, which the host's clock estimate and
 * the timestamps' regularity rely on. */
static void advance(uint32_t *deadline, uint32_t period, uint32_t now)
{
    *deadline += period;
    if (eg_time_reached(now, *deadline)) {
        const uint32_t behind = now - *deadline;
        *deadline += (behind / period + 1u) * period;
    }
}

void eg_glove_poll(eg_glove_t *g)
{
    uint32_t now = now_us(g);
    g->uptime_rem_us += now - g->last_now_us;
    g->last_now_us = now;
    g->uptime_ms += g->uptime_rem_us / 1000u;
    g->uptime_rem_us %= 1000u;

    for (uint8_t s = 0; s < EG_SENSORS; s++) {
        eg_bno055_poll(&g->imu[s], now);
        poll_pending(g, s, now);
    }
    if (g->streaming && eg_time_reached(now, g->next_sample_us)) {
        advance(&g->next_sample_us, g->period_us, now);
        sample(g, now);
    }
    now = now_us(g);
    if (eg_time_reached(now, g->next_status_us)) {
        advance(&g->next_status_us, EG_STATUS_PERIOD_US, now);
        status(g, now);
    }
}

uint32_t eg_glove_idle_us(const eg_glove_t *g)
{
    const uint32_t now = now_us(g);
    uint32_t until = g->next_status_us;
    if (g->streaming && (int32_t)(g->next_sample_us - until) < 0) {
        until = g->next_sample_us;
    }
    return eg_time_reached(now, until) ? 0u : until - now;
}
