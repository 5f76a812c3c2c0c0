/*
 * eg_glove.h -- the glove application: two BNO055s sampled every period, frames out,
 * commands in. This is the whole firmware minus the board: a port fills an
 * eg_glove_config_t with its interfaces, calls eg_glove_init() once, passes received
 * bytes to eg_glove_rx() and calls eg_glove_poll() from its main loop (at least every
 * millisecond or so; the sampling deadline is checked there).
 *
 * All state lives in one eg_glove_t the port owns. No heap, no globals.
 */
#ifndef EG_GLOVE_H
#define EG_GLOVE_H

#include "eg_bno055.h"
#include "eg_can.h"
#include "eg_frame.h"
#include "eg_port.h"
#include "eg_proto.h"

#ifdef __cplusplus
extern "C" {
#endif

#define EG_FW_VERSION_MAJOR 0u
#define EG_FW_VERSION_MINOR 1u
#define EG_FW_VERSION_PATCH 0u

/* Default sampling rate: the BNO055's fusion output rate. */
#define EG_DEFAULT_RATE_HZ 100u
/* STATUS period. */
#define EG_STATUS_PERIOD_US 1000000u
/* A sensor operation (offsets, placement, reset) not finished after this is answered
 * with NACK SENSOR_UNAVAILABLE, so that the host never waits for ever. */
#define EG_OP_TIMEOUT_US 3000000u

/* Offsets record in storage (SPEC section 6). */
#define EG_RECORD_LEN 30u
#define EG_RECORD_VERSION 1u

typedef struct {
    eg_clock_t clock;
    eg_output_t output;
    eg_storage_t storage;                  /* load/save may be NULL: nothing persists */
    eg_can_t can;                          /* send may be NULL: no CAN (then node_id 0) */
    eg_i2c_bus_t bus[EG_SENSORS];          /* one bus per sensor: hand, forearm */
    eg_bno055_config_t sensor[EG_SENSORS]; /* address, placement, crystal */
    uint16_t rate_hz;                      /* 0 means EG_DEFAULT_RATE_HZ */
    uint16_t first_seq;                    /* seq of the first SAMPLE (tests start near the wrap) */
    uint8_t node_id;                       /* CAN node id 1..127 (SPEC 7.1), 0 if no CAN */
    const char *board_name;                /* up to 32 ASCII characters */
    uint8_t clock_source;                  /* EG_CLOCK_*, reported in STATUS and IDENTIFY */
    /* BAD_FRAME NACKs (SPEC 3.5): at most one per this many us after a burst of
     * EG_BAD_FRAME_NACK_BURST; 0 means EG_BAD_FRAME_NACK_EVERY_US (1 turns the limit off). */
    uint32_t bad_frame_nack_every_us;
    /* Optional observer, called with every SAMPLE produced (sent or dropped). */
    void (*on_sample)(void *ctx, const eg_sample_t *sample);
    void *on_sample_ctx;
} eg_glove_config_t;

/* A command waiting for a sensor operation to finish. */
typedef struct {
    bool active;
    uint8_t type;       /* EG_C_* */
    uint8_t token;
    bool both;          /* SAVE_OFFSETS of both sensors */
    bool done;          /* this sensor's part finished (SAVE_OFFSETS both) */
    bool via_can;       /* answer on CAN, not on the serial link */
    uint32_t started_us;
    uint8_t result[EG_OFFSETS_LEN];
} eg_pending_t;

#define EG_BAD_FRAME_NACK_BURST 4u
#define EG_BAD_FRAME_NACK_EVERY_US 100000u /* 10 a second: 110 B/s, 1 % of 115 200 baud */

typedef struct {
    eg_glove_config_t cfg;
    eg_bno055_t imu[EG_SENSORS];
    eg_rx_t rx;
    eg_can_rx_t can_rx;
    bool streaming;
    uint16_t rate_hz;
    uint32_t period_us;
    uint32_t next_sample_us;
    uint32_t next_status_us;
    uint32_t last_now_us;
    uint32_t uptime_ms;
    uint32_t uptime_rem_us;
    uint16_t seq;
    uint32_t frames_dropped;               /* frames refused by either link */
    uint16_t rx_errors;
    uint32_t bad_frame_nack_tat_us;        /* when the next BAD_FRAME NACK is due (GCRA) */
    uint16_t nacks_suppressed;             /* BAD_FRAME NACKs not sent (SPEC 3.2) */
    bool faulted[EG_SENSORS];              /* FAULT flag (SPEC 3.1), kept while re-probing */
    bool reset_pending[EG_SENSORS];        /* RESET_SEEN to report in the next SAMPLE */
    eg_pending_t pending[EG_SENSORS];
    uint32_t samples_produced;
} eg_glove_t;

/* Set up and start: loads stored offsets, starts both drivers (their power-on wait
 * begins now), sends a lone 0x00 and an IDENTIFY frame, and streams from here on. */
void eg_glove_init(eg_glove_t *g, const eg_glove_config_t *cfg);

/* Bytes received from the host (any chunking). Commands are answered from here or,
 * for sensor operations, from a later eg_glove_poll(). */
void eg_glove_rx(eg_glove_t *g, const uint8_t *data, size_t len);

/* A CAN frame received by the port (any id: frames not for this glove are ignored). */
void eg_glove_can_rx(eg_glove_t *g, uint16_t id, const uint8_t *data, uint8_t dlc);

/* Run: drivers, pending operations, the SAMPLE deadline, the STATUS period. */
void eg_glove_poll(eg_glove_t *g);

/* Microseconds until the next SAMPLE is due (0 if due now): lets a port sleep. */
uint32_t eg_glove_idle_us(const eg_glove_t *g);

/* Fill the body of a STATUS / IDENTIFY as the glove would send it now. */
void eg_glove_status(const eg_glove_t *g, eg_status_t *out);
void eg_glove_identify(const eg_glove_t *g, eg_identify_t *out);

/* Offsets record (SPEC section 6): encode into EG_RECORD_LEN bytes; parse returns false
 * for a wrong length, magic, version, sensor or CRC. */
void eg_record_encode(uint8_t sensor, uint8_t placement, const uint8_t offsets[EG_OFFSETS_LEN],
                      uint8_t out[EG_RECORD_LEN]);
bool eg_record_parse(const uint8_t *rec, size_t len, uint8_t sensor, uint8_t *placement,
                     uint8_t offsets[EG_OFFSETS_LEN]);

#ifdef __cplusplus
}
#endif
#endif /* EG_GLOVE_H */
