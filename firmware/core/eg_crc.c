#include "eg_crc.h"

/* Bitwise on purpose: 8 shifts per byte cost ~250 cycles for a 30-byte frame, and a
 * 512-byte table would be 2 % of a small MCU's flash for a saving nobody needs at 100 Hz. */
uint16_t eg_crc16(uint16_t crc, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        crc = (uint16_t)(crc ^ ((uint16_t)data[i] << 8));
        for (int b = 0; b < 8; b++) {
            if (crc & 0x8000u) {
                crc = (uint16_t)((crc << 1) ^ 0x1021u);
            } else {
                crc = (uint16_t)(crc << 1);
            }
        }
    }
    return crc;
}
