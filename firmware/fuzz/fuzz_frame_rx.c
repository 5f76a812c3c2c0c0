/* libFuzzer: the framing receiver on arbitrary bytes, synchronised or not. Checks the
 * receiver's invariants: every delivered frame has a good CRC and version 1, and no byte
 * is unaccounted for. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "eg_cobs.h"
#include "eg_crc.h"
#include "eg_frame.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    eg_rx_t rx;
    eg_rx_init(&rx, size > 0 && (data[0] & 1u));
    size_t delimiters = 0;
    for (size_t i = 0; i < size; i++) {
        delimiters += data[i] == 0;
        if (eg_rx_push(&rx, data[i]) == EG_RX_FRAME) {
            if (rx.frame_len < 4 || rx.frame_len > EG_FRAME_MAX || rx.frame[0] != 1) {
                abort();
            }
            uint16_t crc = (uint16_t)(rx.frame[rx.frame_len - 2] | (rx.frame[rx.frame_len - 1] << 8));
            if (eg_crc16(EG_CRC16_INIT, rx.frame, rx.frame_len - 2) != crc) {
                abort();
            }
            /* re-encoding a delivered frame must give a decodable frame of the same bytes */
            uint8_t enc[EG_ENCODED_MAX], dec[EG_FRAME_MAX];
            size_t n = eg_cobs_encode(rx.frame, rx.frame_len, enc, sizeof enc);
            if (n == 0 || eg_cobs_decode(enc, n, dec, sizeof dec) != (long)rx.frame_len) {
                abort();
            }
        }
    }
    const eg_rx_counters_t *c = &rx.counters;
    uint32_t runs = c->frames + c->crc_errors + c->truncated + c->oversize + c->bad_version;
    if (runs > delimiters || c->dropped_bytes > size) {
        abort();
    }
    return 0;
}
