/* eg_vectors.h -- types of the test vectors that protocol/tools/vectors_to_c.py turns
 * protocol/vectors/ JSON files into (the generated eg_vectors.inc defines the arrays). */
#ifndef EG_VECTORS_H
#define EG_VECTORS_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "eg_proto.h"

typedef struct { const uint8_t *input; size_t len; uint16_t crc; } egv_crc_t;
typedef struct { const char *name; const uint8_t *decoded; size_t dlen;
                 const uint8_t *encoded; size_t elen; } egv_cobs_t;

typedef enum { EGV_SAMPLE, EGV_STATUS, EGV_IDENTIFY, EGV_ACK, EGV_NACK } egv_kind_t;
typedef struct {
    const char *name;
    egv_kind_t kind;
    eg_sample_t sample;
    eg_status_t status;
    eg_identify_t identify;
    uint8_t token, command, error, detail;   /* ACK / NACK */
    const uint8_t *result; size_t result_len; /* ACK */
    const uint8_t *wire; size_t wire_len;
} egv_message_t;

typedef struct {
    const char *name;
    eg_command_t cmd;                        /* expected after parsing */
    const uint8_t *wire; size_t wire_len;
} egv_command_t;

typedef struct {
    const char *name;
    const uint8_t *wire; size_t wire_len;
    const uint8_t *response; size_t response_len; /* the NACK on the wire */
} egv_invalid_t;

typedef struct {
    const char *name;
    bool synchronised;
    const uint8_t *wire; size_t wire_len;
    uint32_t frames, crc_errors, truncated, oversize, bad_version, dropped_bytes;
    size_t n_framed;
    const uint8_t *const *framed; const size_t *framed_len;
} egv_stream_t;

typedef struct { uint16_t id; uint8_t dlc; uint8_t data[8]; } egv_can_frame_t;

typedef struct {
    const char *name;
    egv_kind_t kind;
    eg_sample_t sample;
    eg_status_t status;
    eg_identify_t identify;
    uint8_t token, command, error, detail;
    const uint8_t *result; size_t result_len;
    const egv_can_frame_t *frames; size_t n_frames;
    int16_t decoded_quats[2][4];                  /* SAMPLE: after restoring w */
} egv_can_message_t;

typedef struct {
    const char *name;
    eg_command_t cmd;
    const egv_can_frame_t *frames; size_t n_frames;
} egv_can_command_t;

typedef struct {
    const char *name;
    egv_can_frame_t frame, response;
} egv_can_invalid_t;

typedef struct { /* SPEC 7.4: frames sent, and every RESPONSE frame answered, in order */
    const char *name;
    const egv_can_frame_t *frames; size_t n_frames;
    const egv_can_frame_t *responses; size_t n_responses;
} egv_can_segmented_t;

/* sensor_flags.json (SPEC 3.1): one sensor's driver, period by period, and its flags */
typedef struct {
    uint8_t driver_state;
    bool transfer_failed, read_valid, reset_seen;
    uint8_t flags;
} egv_flag_step_t;
typedef struct {
    const char *name;
    const char *scenario;                    /* nack, unplug, reset_sensor */
    uint8_t sensor;
    const egv_flag_step_t *steps; size_t n_steps;
    const uint8_t *wire; size_t wire_len;    /* STATUS and SAMPLE frames as a host sees them */
    const char *phases;                      /* runs of F, C, V, N (none) */
    uint32_t reset_seen_samples;
    const char *reset_seen_phase;            /* "" when none */
} egv_flag_sequence_t;
#endif
