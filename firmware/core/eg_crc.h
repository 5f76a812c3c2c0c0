/* eg_crc.h -- CRC-16/IBM-3740 (CCITT-FALSE) of protocol/SPEC.md section 1.1. */
#ifndef EG_CRC_H
#define EG_CRC_H
#include <stddef.h>
#include <stdint.h>

#define EG_CRC16_INIT 0xFFFFu  /* poly 0x1021, no reflection, no final xor */
#define EG_CRC16_CHECK 0x29B1u /* CRC of ASCII "123456789" */

/* Continue a CRC over `len` more bytes; start with EG_CRC16_INIT. */
uint16_t eg_crc16(uint16_t crc, const uint8_t *data, size_t len);
#endif
