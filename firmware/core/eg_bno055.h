/*
 * eg_bno055.h -- non-blocking driver for the Bosch BNO055 in NDOF fusion mode.
 *
 * Register names and timings are the datasheet's (BST-BNO055-DS000). The driver is a
 * state machine polled by the application: it never sleeps, so the power-on time of one
 * sensor (650 ms) or a mode switch (7 / 19 ms) never delays the other sensor. Each call
 * does at most a few short I2C transfers.
 *
 * Behaviour, in short (docs/bno055-model.md has the datasheet sections behind it):
 *  - init: wait T_POR, then probe (PAGE_ID=0, burst CHIP_ID..BL_REV_ID, status burst)
 *    every PROBE_INTERVAL for PROBE_EXTRA; then OPR_MODE=CONFIG, wait 19 ms, PWR_MODE
 *    normal, CLK_SEL (if external_crystal, once SYS_CLK_STATUS says it is free),
 *    AXIS_MAP_CONFIG/SIGN and the 22 offset bytes one byte per transfer (the datasheet,
 *    section 4.6, documents auto-increment for reads only), a read-back of what was
 *    written, OPR_MODE=NDOF, wait 7 ms, then SYS_STATUS must read 5 (fusion running;
 *    OPR_MODE reads back what was written, so it proves nothing) -> RUNNING.
 *  - first fused output: after NDOF the chip reads zero quaternions until its fusion has
 *    started. Bosch's BNO055_driver waits 600 ms (BNO055_MODE_SWITCHING_DELAY); the driver
 *    waits FIRST_OUTPUT_MAX before it calls such a sensor lost. Once it has delivered, a
 *    run of MAX_ZERO_SAMPLES zeros lasting ZERO_RUN_US means fusion lost.
 *  - sample: burst QUA_DATA (8 bytes) + CALIB_STAT..SYS_ERR. A zero quaternion is
 *    followed at once by an OPR_MODE read: not NDOF = the chip reset.
 *  - status: burst ST_RESULT..OPR_MODE; OPR_MODE not NDOF = reset, SYS_STATUS 1 = system
 *    error.
 *  - reset or fusion lost after valid samples: reset_seen (once per event), then
 *    re-initialise from PROBE (offsets and the placement restored). A sensor that has
 *    not delivered since its last initialisation (never fuses, or a system error that
 *    persists) goes to BACKOFF instead, whose length grows: the persistent error is
 *    counted in backoff_count and reported (EG_BNO055_HEALTH_PERSISTENT_ERROR).
 *  - A probe that finds the chip answering but not in NDOF while the driver believed it
 *    fusing (it reset behind our back, or was replugged) sets reset_seen; not when the
 *    driver itself left it in CONFIG (an operation that failed half-way). A commanded
 *    OP_RESET sets it once, when RESET_CHECK finds the chip rebooting, not at the probe.
 *  - OP_RESET: CONFIG mode first (section 3.3.1: SYS_TRIGGER is writable only there),
 *    then RST_SYS; RESET_CHECK later the chip must be booting (NACK or no chip id), or
 *    the reset did not happen and the operation FAILS; then T_POR and the probe.
 *  - Errors: every failed transfer counts in i2c_errors. MAX_CONSECUTIVE_ERRORS in a
 *    row (RUNNING, CONFIGURING, or timeouts/bus errors while probing; NACKs while
 *    probing are retried until the window ends) -> bus->recover (if any), BACKOFF for
 *    backoff_us (50 ms doubling to 2 s; reset by the first valid sample), then PROBE
 *    with a window of T_POR + PROBE_EXTRA so that a replugged chip's boot is covered.
 *  - A chip that was reached once and has not answered a probe for POWER_CYCLE_AFTER
 *    despite bus recovery is reported as needing a power cycle
 *    (EG_BNO055_HEALTH_POWER_CYCLE_NEEDED): a BNO055 can stay NACKing after a reset
 *    without a power cycle. The driver keeps probing; the flag clears when it answers.
 *  - reinit_count counts every configuration after the first one (fault recovery and
 *    OP_RESET alike); backoff_count counts entries into BACKOFF.
 */
#ifndef EG_BNO055_H
#define EG_BNO055_H

#include "eg_port.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Register map, page 0 (datasheet section 4.2) ---- */
#define EG_BNO055_CHIP_ID          0x00u /* reads 0xA0 */
#define EG_BNO055_ACC_ID           0x01u
#define EG_BNO055_MAG_ID           0x02u
#define EG_BNO055_GYR_ID           0x03u
#define EG_BNO055_SW_REV_ID_LSB    0x04u
#define EG_BNO055_SW_REV_ID_MSB    0x05u
#define EG_BNO055_BL_REV_ID        0x06u
#define EG_BNO055_PAGE_ID          0x07u
#define EG_BNO055_QUA_DATA_W_LSB   0x20u /* 8 bytes: w, x, y, z as int16 LE, 1.0 = 2^14 */
#define EG_BNO055_CALIB_STAT       0x35u /* SYS[7:6] GYR[5:4] ACC[3:2] MAG[1:0] */
#define EG_BNO055_ST_RESULT        0x36u /* MCU[3] GYR[2] MAG[1] ACC[0], 1 = passed */
#define EG_BNO055_INT_STA          0x37u
#define EG_BNO055_SYS_CLK_STATUS   0x38u
#define EG_BNO055_SYS_STATUS       0x39u /* 0 idle .. 5 fusion running, 1 = system error */
#define EG_BNO055_SYS_ERR          0x3Au
#define EG_BNO055_UNIT_SEL         0x3Bu
#define EG_BNO055_OPR_MODE         0x3Du
#define EG_BNO055_PWR_MODE         0x3Eu
#define EG_BNO055_SYS_TRIGGER      0x3Fu /* CLK_SEL[7] RST_INT[6] RST_SYS[5] Self_Test[0] */
#define EG_BNO055_TEMP_SOURCE      0x40u
#define EG_BNO055_AXIS_MAP_CONFIG  0x41u
#define EG_BNO055_AXIS_MAP_SIGN    0x42u
#define EG_BNO055_ACC_OFFSET_X_LSB 0x55u /* first of the 22 calibration offset bytes */
#define EG_BNO055_MAG_RADIUS_MSB   0x6Au /* last of them */

#define EG_BNO055_CHIP_ID_VALUE    0xA0u
#define EG_BNO055_OPR_MODE_CONFIG  0x00u
#define EG_BNO055_OPR_MODE_NDOF    0x0Cu
#define EG_BNO055_PWR_MODE_NORMAL  0x00u
#define EG_BNO055_SYS_TRIGGER_RST_SYS 0x20u
#define EG_BNO055_SYS_TRIGGER_CLK_SEL 0x80u
#define EG_BNO055_SYS_CLK_STATUS_BUSY 0x01u /* ST_MAIN_CLK: 1 = in configuration state */
#define EG_BNO055_SYS_STATUS_ERROR 0x01u
#define EG_BNO055_SYS_STATUS_FUSION 0x05u

#define EG_BNO055_OFFSETS_LEN      22u
#define EG_BNO055_ADDR_A           0x28u /* COM3 low (default on most breakouts) */
#define EG_BNO055_ADDR_B           0x29u /* COM3 high */

/* ---- Timing (datasheet table 3-6 and section 1.2), microseconds ---- */
#define EG_BNO055_T_POR_US          650000u /* power-on reset to CONFIG mode */
#define EG_BNO055_T_CONFIG_TO_OP_US   7000u /* CONFIG -> any operation mode */
#define EG_BNO055_T_OP_TO_CONFIG_US  19000u /* any operation mode -> CONFIG */

/* ---- Driver tuning, documented here where they are defined ---- */
/* Added to every mode-switch wait. The chip counts the switch time from the end of the
 * OPR_MODE write, but the driver only knows the time its poll started: the write itself
 * (clock stretching included) and any interrupt in between come on top. Without a margin,
 * a CONFIG-only write issued right at the deadline can land before CONFIG is in effect
 * and be silently ignored by the chip. */
#define EG_BNO055_MODE_SWITCH_MARGIN_US 2000u
/* Interval between CHIP_ID probes while the chip boots. */
#define EG_BNO055_PROBE_INTERVAL_US  10000u
/* Extra time beyond T_POR during which CHIP_ID probes are retried before giving up. */
#define EG_BNO055_PROBE_EXTRA_US    350000u
/* The first fused output after the switch to NDOF is awaited this long before the sensor
 * is called lost. The datasheet gives no figure; Bosch's driver waits 600 ms
 * (BNO055_MODE_SWITCHING_DELAY) and chips have been seen to take up to about 1 s. */
#define EG_BNO055_FIRST_OUTPUT_MAX_US 1200000u
/* After NDOF is written, SYS_STATUS must read 5 within this (polled every 2 ms). */
#define EG_BNO055_FUSION_VERIFY_MAX_US 50000u
/* SYS_CLK_STATUS polls before CLK_SEL is written (every 10 ms, Bosch community advice). */
#define EG_BNO055_CLK_POLL_US        10000u
#define EG_BNO055_CLK_POLLS          10u
/* After RST_SYS the chip must be booting (not answering with its chip id) by then. */
#define EG_BNO055_RESET_CHECK_US      2000u
/* No answer for this long after the chip was reached once (three times a boot and its
 * probe window, T_POR + PROBE_EXTRA): it needs a power cycle, or is unplugged. */
#define EG_BNO055_POWER_CYCLE_AFTER_US 3000000u
/* Bytes of a one-byte-per-transfer write done per poll (each ~50 us at 400 kHz). */
#define EG_BNO055_WRITES_PER_POLL     4u
/* Consecutive failed transfers that put the sensor into back-off. */
#define EG_BNO055_MAX_CONSECUTIVE_ERRORS 3u
/* Back-off after a failure: starts here, doubles per failed retry, capped. */
#define EG_BNO055_BACKOFF_MIN_US     50000u
#define EG_BNO055_BACKOFF_MAX_US   2000000u
/* An all-zero quaternion in NDOF right after the mode switch is normal for a moment;
 * this many consecutive zero readings with OPR_MODE still NDOF count as a fusion fault. */
#define EG_BNO055_MAX_ZERO_SAMPLES   10u
/* ... and the run must also have lasted this long, so that an application that samples
 * faster than the chip's 100 Hz fusion rate does not mistake the start-up for a fault. */
#define EG_BNO055_ZERO_RUN_US       100000u

/* Driver state. */
typedef enum {
    EG_BNO055_OFF = 0,        /* not started */
    EG_BNO055_POWER_ON,       /* waiting out T_POR after power-up or RST_SYS */
    EG_BNO055_PROBE,          /* reading CHIP_ID until it reads 0xA0 */
    EG_BNO055_CONFIGURING,    /* CONFIG mode entered, waiting T_OP_TO_CONFIG */
    EG_BNO055_WAIT_FUSION,    /* NDOF written, waiting T_CONFIG_TO_OP */
    EG_BNO055_RUNNING,        /* fusion output valid */
    EG_BNO055_BACKOFF,        /* failed: waiting before retrying from PROBE */
} eg_bno055_state_t;

/* Asynchronous operations that need CONFIG mode (one at a time per sensor). */
typedef enum {
    EG_BNO055_OP_NONE = 0,
    EG_BNO055_OP_WRITE_OFFSETS,
    EG_BNO055_OP_READ_OFFSETS,
    EG_BNO055_OP_SET_PLACEMENT,
    EG_BNO055_OP_RESET,
} eg_bno055_op_t;

typedef enum {
    EG_BNO055_OP_IDLE = 0,    /* no operation was started (or its result was taken) */
    EG_BNO055_OP_PENDING,
    EG_BNO055_OP_DONE,
    EG_BNO055_OP_FAILED,
} eg_bno055_op_status_t;

typedef struct {
    uint8_t address;          /* EG_BNO055_ADDR_A or _B */
    uint8_t placement;        /* P0..P7 of datasheet section 3.4; P1 is the chip default */
    bool external_crystal;    /* set CLK_SEL: breakouts with a 32.768 kHz crystal */
} eg_bno055_config_t;

/* Status registers as last read (eg_bno055_read_status). */
typedef struct {
    uint8_t chip_id;          /* 0 until a probe succeeded */
    uint16_t sw_rev;          /* SW_REV_ID */
    uint8_t sys_status;
    uint8_t sys_err;
    uint8_t st_result;
    uint8_t opr_mode;
    uint8_t calib_stat;
} eg_bno055_regs_t;

/* Health bits (eg_bno055_health, STATUS and IDENTIFY `sensor_health`). */
#define EG_BNO055_HEALTH_POWER_CYCLE_NEEDED 0x01u /* reached once, silent for POWER_CYCLE_AFTER */
#define EG_BNO055_HEALTH_PERSISTENT_ERROR   0x02u /* answers, but refuses fusion: backing off */
#define EG_BNO055_HEALTH_RESET_FAILED       0x04u /* the last commanded reset did not happen */
#define EG_BNO055_HEALTH_VERIFY_FAILED      0x08u /* the last read-back of the configuration differed */

typedef struct eg_bno055 {
    const eg_i2c_bus_t *bus;
    eg_bno055_config_t cfg;
    eg_bno055_state_t state;
    uint32_t deadline_us;     /* when the current wait ends */
    uint32_t probe_until_us;  /* end of the probe window */
    uint32_t backoff_us;      /* next back-off length */
    uint8_t consecutive_errors;
    uint8_t zero_samples;
    uint8_t offsets[EG_BNO055_OFFSETS_LEN]; /* restored at every (re)initialisation */
    bool have_offsets;
    bool reset_seen;          /* sticky until eg_bno055_take_reset_seen() */
    bool initialised_once;
    uint32_t i2c_errors;      /* failed transfers, total */
    uint16_t reinit_count;    /* re-initialisations after the first one */
    uint16_t backoff_count;   /* times the driver entered BACKOFF */
    eg_bno055_regs_t regs;
    /* pending asynchronous operation */
    eg_bno055_op_t op;
    eg_bno055_op_status_t op_status;
    uint8_t op_placement;
    uint8_t op_offsets[EG_BNO055_OFFSETS_LEN];
    /* internal bookkeeping of the state machine (not for the application) */
    uint16_t todo;            /* configuration steps still to do (STEP_* bits) */
    bool op_started;          /* the pending operation has begun touching the chip */
    bool valid_since_init;    /* a valid sample was read since the last (re)initialisation */
    bool reset_check;         /* OP_RESET: RST_SYS written, booting not yet confirmed */
    uint32_t zero_since_us;   /* time of the first zero quaternion of the current run */
    uint32_t fusion_at_us;    /* when RUNNING was entered (first-output wait) */
    uint8_t write_index;      /* next byte of a one-byte-per-transfer write */
    uint8_t polls;            /* SYS_CLK_STATUS / SYS_STATUS polls of the current step */
    bool written_offsets;     /* this configuration wrote offsets: read them back */
    bool believed_ndof;       /* the driver saw the chip fusing and has not left NDOF since */
    bool silent;              /* probes unanswered since silent_since_us */
    uint32_t silent_since_us;
    uint8_t health;           /* EG_BNO055_HEALTH_* */
} eg_bno055_t;

/* Start the driver: it waits T_POR from `now_us`, probes, configures NDOF with the axis
 * remap of cfg->placement and, if `offsets` is not NULL, writes those offsets.
 * A placement above 7 is replaced by the chip default P1. */
void eg_bno055_init(eg_bno055_t *s, const eg_i2c_bus_t *bus, const eg_bno055_config_t *cfg,
                    const uint8_t *offsets, uint32_t now_us);

/* Advance the state machine. Call at least every millisecond or so. */
void eg_bno055_poll(eg_bno055_t *s, uint32_t now_us);

/* One sample: burst-read QUA_DATA (8 bytes), then CALIB_STAT..SYS_ERR (6 bytes: a chip
 * in system error is caught at once, not at the next status read). Returns true and fills
 * `quat` (w, x, y, z raw) and `calib_stat` if the sensor is RUNNING and the read worked.
 * A zero quaternion is not valid; an OPR_MODE other than NDOF or a run of zeros means the
 * chip reset or left fusion: reset_seen is set and the driver re-initialises, restoring
 * the offsets. Failed transfers count in i2c_errors and lead to back-off. */
bool eg_bno055_read_sample(eg_bno055_t *s, uint32_t now_us, int16_t quat[4], uint8_t *calib_stat);

/* Burst-read ST_RESULT..OPR_MODE into s->regs (about once a second). Also checks for a
 * reset (OPR_MODE not NDOF, SYS_STATUS system error) while RUNNING. */
void eg_bno055_read_status(eg_bno055_t *s, uint32_t now_us);

/* Begin an operation. Returns false (nothing started) if another operation is pending or
 * the sensor is not RUNNING (for RESET: any state but OFF is accepted). */
bool eg_bno055_begin(eg_bno055_t *s, eg_bno055_op_t op, const uint8_t *offsets, uint8_t placement);

/* Poll the operation's outcome. On DONE or FAILED the result is returned once and the
 * slot returns to IDLE. For READ_OFFSETS, the 22 bytes are copied to `out` on DONE. */
eg_bno055_op_status_t eg_bno055_op_result(eg_bno055_t *s, uint8_t out[EG_BNO055_OFFSETS_LEN]);

/* Make `offsets` what is restored at every re-initialisation (after SAVE_OFFSETS). */
void eg_bno055_set_restore_offsets(eg_bno055_t *s, const uint8_t offsets[EG_BNO055_OFFSETS_LEN]);

/* EG_BNO055_HEALTH_* bits. */
static inline uint8_t eg_bno055_health(const eg_bno055_t *s) { return s->health; }

/* True once after the driver noticed a reset or fusion loss. */
bool eg_bno055_take_reset_seen(eg_bno055_t *s);

static inline bool eg_bno055_running(const eg_bno055_t *s) { return s->state == EG_BNO055_RUNNING; }

/* AXIS_MAP_CONFIG and AXIS_MAP_SIGN for placement P0..P7 (datasheet table 3-5).
 * Returns false for placement > 7. */
bool eg_bno055_placement_regs(uint8_t placement, uint8_t *axis_map_config, uint8_t *axis_map_sign);

#ifdef __cplusplus
}
#endif
#endif /* EG_BNO055_H */
