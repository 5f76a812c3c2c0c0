/* eg_cobs.h -- Consistent Overhead Byte Stuffing, exactly as protocol/SPEC.md 1.2. */
#ifndef EG_COBS_H
#define EG_COBS_H
#include <stddef.h>
#include <stdint.h>

/* Largest encoding of `n` bytes: one code byte per started 254-byte block. */
#define EG_COBS_MAX_ENCODED(n) ((n) + ((n) / 254u) + 1u)

/* Encode `len` bytes into `out` (no delimiter). Returns the encoded length, or 0 if
 * `cap` is too small (an encoding is never empty, so 0 is unambiguous). */
size_t eg_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap);

/* Decode `len` encoded bytes (no delimiter, no zero inside) into `out`. Returns the
 * decoded length, or -1 if a code byte runs past the end, a zero appears, or `cap` is
 * too small. `out` may equal `in` (decoding in place never overtakes the input). */
long eg_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap);
#endif
