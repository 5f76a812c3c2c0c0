#include "eg_frame.h"

#include "eg_cobs.h"
#include "eg_crc.h"

size_t eg_frame_encode(uint8_t version, uint8_t type, const uint8_t *body, size_t body_len,
                       uint8_t *out, size_t cap)
{
    uint8_t raw[EG_FRAME_MAX];
    if (body_len > EG_BODY_MAX) {
        return 0;
    }
    raw[0] = version;
    raw[1] = type;
    for (size_t i = 0; i < body_len; i++) {
        raw[2 + i] = body[i];
    }
    uint16_t crc = eg_crc16(EG_CRC16_INIT, raw, 2 + body_len);
    raw[2 + body_len] = (uint8_t)(crc & 0xFFu);
    raw[3 + body_len] = (uint8_t)(crc >> 8);
    if (cap < 1) {
        return 0;
    }
    size_t n = eg_cobs_encode(raw, body_len + 4, out, cap - 1);
    if (n == 0) {
        return 0;
    }
    out[n] = 0x00;
    return n + 1;
}

void eg_rx_init(eg_rx_t *rx, bool synchronised)
{
    rx->len = 0;
    rx->run_len = 0;
    rx->synced = synchronised;
    rx->frame = 0;
    rx->frame_len = 0;
    rx->counters = (eg_rx_counters_t){0};
}

static eg_rx_event_t reject(eg_rx_t *rx, uint32_t *counter, size_t n, eg_rx_event_t ev)
{
    (*counter)++;
    rx->counters.dropped_bytes += (uint32_t)n;
    return ev;
}

static eg_rx_event_t end_of_run(eg_rx_t *rx)
{
    size_t n = rx->run_len;
    size_t kept = rx->len;
    rx->len = 0;
    rx->run_len = 0;
    if (n == 0) {
        return EG_RX_NONE; /* rule 1 */
    }
    if (n > EG_ENCODED_MAX) {
        return reject(rx, &rx->counters.oversize, n, EG_RX_OVERSIZE);
    }
    long d = eg_cobs_decode(rx->buf, kept, rx->buf, sizeof rx->buf);
    if (d > (long)EG_FRAME_MAX) { /* 258 encoded bytes can decode to 257 (SPEC 1.3 rule 2) */
        return reject(rx, &rx->counters.oversize, n, EG_RX_OVERSIZE);
    }
    if (d < 4) {
        return reject(rx, &rx->counters.truncated, n, EG_RX_TRUNCATED);
    }
    size_t flen = (size_t)d;
    uint16_t want = (uint16_t)(rx->buf[flen - 2] | (uint16_t)(rx->buf[flen - 1] << 8));
    if (eg_crc16(EG_CRC16_INIT, rx->buf, flen - 2) != want) {
        return reject(rx, &rx->counters.crc_errors, n, EG_RX_CRC_ERROR);
    }
    rx->frame = rx->buf;
    rx->frame_len = flen;
    if (rx->buf[0] != EG_PROTOCOL_VERSION) {
        return reject(rx, &rx->counters.bad_version, n, EG_RX_BAD_VERSION);
    }
    rx->counters.frames++;
    return EG_RX_FRAME;
}

eg_rx_event_t eg_rx_push(eg_rx_t *rx, uint8_t byte)
{
    if (!rx->synced) {
        if (byte == 0) {
            rx->synced = true;
        } else {
            rx->counters.dropped_bytes++;
        }
        return EG_RX_NONE;
    }
    if (byte == 0) {
        return end_of_run(rx);
    }
    if (rx->len < sizeof rx->buf) {
        rx->buf[rx->len++] = byte;
    }
    if (rx->run_len < (size_t)UINT32_MAX) {
        rx->run_len++;
    }
    return EG_RX_NONE;
}
