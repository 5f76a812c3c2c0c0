/*
 * eg_frame.h -- the framing layer of protocol/SPEC.md section 1: version, type, body,
 * CRC-16, COBS, 0x00 delimiter. The receiver applies rules 1-5 of section 1.3 (the
 * message rules 6-8 belong to whoever reads the frames).
 */
#ifndef EG_FRAME_H
#define EG_FRAME_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define EG_PROTOCOL_VERSION 1u
#define EG_FRAME_MAX 256u                          /* version + type + body + CRC */
#define EG_BODY_MAX (EG_FRAME_MAX - 4u)            /* 252 */
#define EG_ENCODED_MAX 258u                        /* COBS of EG_FRAME_MAX, no delimiter */
#define EG_WIRE_MAX (EG_ENCODED_MAX + 1u)          /* with the delimiter */

/* Encode one frame ready for the wire (COBS + delimiter) into `out`. Returns the number
 * of bytes, or 0 if the body is too long or `cap` too small. */
size_t eg_frame_encode(uint8_t version, uint8_t type, const uint8_t *body, size_t body_len,
                       uint8_t *out, size_t cap);

/* Receiver counters, named as in SPEC.md 1.3 (the framing part). */
typedef struct {
    uint32_t frames;        /* frames that passed rules 1-5 */
    uint32_t crc_errors;
    uint32_t truncated;
    uint32_t oversize;
    uint32_t bad_version;
    uint32_t dropped_bytes; /* encoded bytes of runs rejected by rules 2-5, and bytes
                               discarded before synchronisation */
} eg_rx_counters_t;

typedef enum {
    EG_RX_NONE = 0,     /* byte absorbed, nothing to report */
    EG_RX_FRAME,        /* a frame passed rules 1-5: see eg_rx_t.frame / frame_len */
    EG_RX_OVERSIZE,     /* a run was rejected: rule 2 */
    EG_RX_TRUNCATED,    /* rule 3 */
    EG_RX_CRC_ERROR,    /* rule 4 */
    EG_RX_BAD_VERSION,  /* rule 5: frame[0] holds the version seen */
} eg_rx_event_t;

typedef struct {
    uint8_t buf[EG_ENCODED_MAX]; /* encoded bytes of the current run; decoded in place */
    size_t len;                  /* bytes kept in buf */
    size_t run_len;              /* bytes in the current run, kept or not */
    bool synced;
    const uint8_t *frame;        /* after EG_RX_FRAME / EG_RX_BAD_VERSION: the decoded frame */
    size_t frame_len;            /*   (valid until the next call) */
    eg_rx_counters_t counters;
} eg_rx_t;

/* `synchronised`: false for a receiver that may join a stream mid-frame. */
void eg_rx_init(eg_rx_t *rx, bool synchronised);

/* Feed one byte. Constant time per byte except at a delimiter (decode + CRC of the run). */
eg_rx_event_t eg_rx_push(eg_rx_t *rx, uint8_t byte);

/* Frame accessors: valid on a frame that passed rule 3 (at least 4 bytes). */
static inline uint8_t eg_frame_type(const uint8_t *frame) { return frame[1]; }
static inline const uint8_t *eg_frame_body(const uint8_t *frame) { return frame + 2; }
static inline size_t eg_frame_body_len(size_t frame_len) { return frame_len - 4u; }
#endif
