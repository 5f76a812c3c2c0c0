#include "eg_cobs.h"

size_t eg_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap)
{
    size_t o = 0;        /* next output position */
    size_t code_at = 0;  /* where the current block's code byte goes */
    uint8_t code = 1;    /* current block length + 1 */
    int after_full = 0;  /* the last block written was a full 0xFF block */

    if (cap == 0) {
        return 0;
    }
    o = 1; /* reserve the first code byte */
    for (size_t i = 0; i < len; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            if (o >= cap) {
                return 0;
            }
            code_at = o++;
            code = 1;
            after_full = 0;
        } else {
            if (o >= cap) {
                return 0;
            }
            out[o++] = in[i];
            code++;
            after_full = 0;
            if (code == 0xFF) {
                out[code_at] = code;
                after_full = 1;
                if (i + 1 < len) {
                    if (o >= cap) {
                        return 0;
                    }
                    code_at = o++;
                }
                code = 1;
            }
        }
    }
    if (!after_full) {
        out[code_at] = code; /* the block closed by the virtual trailing zero */
    }
    return o;
}

long eg_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap)
{
    size_t i = 0;
    size_t o = 0;
    while (i < len) {
        uint8_t code = in[i];
        if (code == 0 || (size_t)code > len - i) {
            return -1;
        }
        i++;
        for (uint8_t k = 1; k < code; k++) {
            if (in[i] == 0 || o >= cap) {
                return -1;
            }
            out[o++] = in[i++];
        }
        if (code < 0xFF && i < len) {
            if (o >= cap) {
                return -1;
            }
            out[o++] = 0;
        }
    }
    return (long)o;
}
