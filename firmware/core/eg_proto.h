/*
 * eg_proto.h -- the messages of protocol/SPEC.md sections 3 and 4: body layouts of the
 * device-to-host messages, and validation of host commands.
 */
#ifndef EG_PROTO_H
#define EG_PROTO_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "eg_frame.h"

#define EG_SENSORS 2u
#define EG_SENSOR_HAND 0u
#define EG_SENSOR_FOREARM 1u
#define EG_SENSOR_BOTH 0xFFu  /* SAVE_OFFSETS only */
#define EG_OFFSETS_LEN 22u

/* Device to host (SPEC 3). */
#define EG_T_SAMPLE   0x01u
#define EG_T_STATUS   0x02u
#define EG_T_IDENTIFY 0x03u
#define EG_T_ACK      0x04u
#define EG_T_NACK     0x05u

/* Host to device (SPEC 4). */
#define EG_C_IDENTIFY      0x81u
#define EG_C_START         0x82u
#define EG_C_STOP          0x83u
#define EG_C_SET_RATE      0x84u
#define EG_C_SET_PLACEMENT 0x85u
#define EG_C_READ_OFFSETS  0x86u
#define EG_C_WRITE_OFFSETS 0x87u
#define EG_C_SAVE_OFFSETS  0x88u
#define EG_C_RESET_SENSOR  0x89u
#define EG_C_GET_STATUS    0x8Au

/* NACK error codes (SPEC 3.5). */
#define EG_E_BAD_FRAME          1u
#define EG_E_BAD_VERSION        2u
#define EG_E_UNKNOWN_COMMAND    3u
#define EG_E_BAD_LENGTH         4u
#define EG_E_BAD_VALUE          5u
#define EG_E_SENSOR_UNAVAILABLE 6u
#define EG_E_BUSY               7u
#define EG_E_STORAGE_FAILED     8u
/* BAD_FRAME details */
#define EG_BAD_FRAME_CRC       1u
#define EG_BAD_FRAME_TRUNCATED 2u
#define EG_BAD_FRAME_OVERSIZE  3u

/* SAMPLE flags (SPEC 3.1). */
#define EG_FLAG_VALID       0x01u
#define EG_FLAG_FAULT       0x02u
#define EG_FLAG_RESET_SEEN  0x04u
#define EG_FLAG_CONFIGURING 0x08u

/* STATUS driver_state (SPEC 3.2) */
#define EG_DRIVER_OFF           0u
#define EG_DRIVER_POWER_ON_WAIT 1u
#define EG_DRIVER_PROBING       2u
#define EG_DRIVER_CONFIGURING   3u
#define EG_DRIVER_WAIT_FUSION   4u
#define EG_DRIVER_RUNNING       5u
#define EG_DRIVER_BACKING_OFF   6u

#define EG_RATE_MIN_HZ 1u
#define EG_RATE_MAX_HZ 100u
#define EG_BOARD_NAME_MAX 32u

#define EG_SAMPLE_BODY_LEN 26u
#define EG_STATUS_BODY_LEN 44u     /* SPEC 1.4: 35 + backoff_count/health per sensor + clock
                                     * (1.1) + nacks_suppressed (1.4) */
#define EG_STATUS_BODY_LEN_1_0 35u /* what a 1.0 receiver knows (it ignores the rest) */
#define EG_IDENTIFY_EXT_LEN 3u     /* SPEC 1.4: after the name, health x2 + clock_source */
#define EG_IDENTIFY_BODY_MIN 16u
#define EG_NACK_BODY_LEN 4u

typedef struct {
    int16_t quat[4];     /* w, x, y, z raw, 1.0 = 2^14 */
    uint8_t calib_stat;
    uint8_t flags;
} eg_sample_sensor_t;

typedef struct {
    uint16_t seq;
    uint32_t t_us;
    eg_sample_sensor_t sensor[EG_SENSORS];
} eg_sample_t;

typedef struct {
    uint8_t sys_status, sys_err, st_result, opr_mode, calib_stat, driver_state;
    uint32_t i2c_errors;
    uint16_t reinit_count;
    uint16_t backoff_count; /* SPEC 1.4 */
    uint8_t health;         /* SPEC 1.4: EG_BNO055_HEALTH_* */
} eg_status_sensor_t;

/* SPEC 1.4 clock_source (STATUS, IDENTIFY). */
#define EG_CLOCK_NOT_REPORTED 0u /* a host build / a board that does not say */
#define EG_CLOCK_HSE 1u          /* the crystal, through the PLL */
#define EG_CLOCK_HSI 2u          /* the internal RC oscillator by configuration */
#define EG_CLOCK_HSI_HSE_FAILED 3u /* on HSI: the crystal did not start, or the CSS saw it stop */

typedef struct {
    uint32_t uptime_ms;
    uint32_t frames_dropped;
    uint16_t rx_errors;
    uint8_t streaming;
    eg_status_sensor_t sensor[EG_SENSORS];
    uint8_t clock_source;   /* SPEC 1.4: EG_CLOCK_* */
    uint16_t nacks_suppressed; /* SPEC 1.4, the last field (SPEC 3.2) */
} eg_status_t;

typedef struct {
    uint8_t chip_id;
    uint16_t sw_rev;
    uint8_t placement;
} eg_identify_sensor_t;

typedef struct {
    uint8_t fw_version[3];
    uint8_t protocol_version;
    uint16_t rate_hz;
    uint8_t node_id;
    eg_identify_sensor_t sensor[EG_SENSORS];
    uint8_t name_len;                 /* 0..EG_BOARD_NAME_MAX */
    char board_name[EG_BOARD_NAME_MAX];
    uint8_t health[EG_SENSORS]; /* SPEC 1.4, after the name */
    uint8_t clock_source;       /* SPEC 1.4 */
} eg_identify_t;

/* Body writers: return the body length written to `out` (which must have room for
 * EG_SAMPLE_BODY_LEN, EG_STATUS_BODY_LEN, EG_IDENTIFY_BODY_MIN + 32 + EG_IDENTIFY_EXT_LEN bytes). */
/* One sensor's SAMPLE flags for one period (SPEC 3.1, "FAULT and CONFIGURING"), from
 * what its driver did: `driver_state` as STATUS reports it, `transfer_failed` (the last
 * transfer failed unexpectedly), `read_valid` (a fused quaternion was read), `reset_seen`
 * (a reset event not yet reported). `*fault_latch` carries FAULT from period to period:
 * a probe after a failure stays FAULT until the chip answers. Pure: the vectors of
 * protocol/vectors/sensor_flags.json test it directly. */
uint8_t eg_sensor_flags(uint8_t driver_state, bool transfer_failed, bool read_valid,
                        bool reset_seen, bool *fault_latch);
size_t eg_sample_body(const eg_sample_t *m, uint8_t *out);
size_t eg_status_body(const eg_status_t *m, uint8_t *out);
size_t eg_identify_body(const eg_identify_t *m, uint8_t *out);

/* A validated host command. */
typedef struct {
    uint8_t type;     /* EG_C_* */
    uint8_t token;
    uint8_t sensor;   /* SET_PLACEMENT, *_OFFSETS, RESET_SENSOR */
    uint8_t placement;
    uint16_t rate_hz;
    uint8_t offsets[EG_OFFSETS_LEN];
} eg_command_t;

typedef struct {
    uint8_t token, command, error, detail;
} eg_nack_t;

/* Body length each command needs (0 for a type that is not a command). */
size_t eg_command_body_len(uint8_t type);

/* Validate a frame that passed the framing rules (version 1, CRC good). Returns true and
 * fills `cmd`, or false and fills `nack` with the answer SPEC section 4 prescribes. */
bool eg_command_parse(const uint8_t *frame, size_t frame_len, eg_command_t *cmd,
                      eg_nack_t *nack);

/* Little-endian helpers shared by the core. */
static inline void eg_put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void eg_put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}
static inline uint16_t eg_get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (uint16_t)(p[1] << 8)); }
#endif
