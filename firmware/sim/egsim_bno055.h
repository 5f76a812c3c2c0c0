/*
 * egsim_bno055.h -- a register-level model of the Bosch BNO055 behind eg_i2c_bus_t
 * (host only). It models what the driver relies on, with the datasheet's values:
 *
 *  - page 0 and page 1 register maps with their reset values, PAGE_ID switching, and
 *    auto-incrementing burst reads and writes (addresses above 0x7F read 0, ignore writes);
 *  - the write rules: read-only registers ignore writes; outside CONFIG mode only
 *    PAGE_ID, OPR_MODE, PWR_MODE, SYS_TRIGGER and the interrupt registers (page 1 INT_MSK,
 *    INT_EN) can be written, every other write is ignored (and counted);
 *  - power-on: after power-up, RST_SYS or a spontaneous reset the chip NACKs everything
 *    for T_POR (650 ms), then is in CONFIG mode with reset values;
 *  - mode switches: a new OPR_MODE takes effect 7 ms (from CONFIG) or 19 ms (to CONFIG)
 *    after the write; the register reads back the written value at once. Writes that need
 *    CONFIG mode are accepted only once CONFIG is in effect;
 *  - fusion: in a fusion mode (OPR_MODE 0x08..0x0C) the quaternion follows the motion
 *    source from EGSIM_BNO055_FUSION_START_US after the mode took effect; before that and
 *    in other modes it reads zero. SYS_STATUS is 5 while fusing, 0 otherwise;
 *  - CALIB_STAT rises while fusing (gyro after 0.5 s, mag 1 s, acc 2 s per level, SYS the
 *    lowest of them), or reads 0xFF as soon as fusion runs if the 22 offset bytes were
 *    written in CONFIG mode since the last reset;
 *  - every ACKed transfer costs `stretch_us` of clock stretching, spent through `stall`.
 *
 * Axis remap: the motion source gives R, the orientation of the chip's own frame (P1).
 * AXIS_MAP_CONFIG/SIGN define M, with v_out = M v_chip (row i of M has the sign of axis i
 * at the column of the chip axis mapped to output axis i). The quaternion output is that
 * of R_out = R M^T, i.e. q_out = q_R * conj(q_M). An AXIS_MAP_CONFIG that is not a
 * permutation is ignored (the register keeps its value). For a left-handed (mirroring)
 * map, which no placement P0..P7 uses, the model negates the output Z axis so that M is a
 * rotation; the real chip's output is unspecified there.
 *
 * Noise (noise_std > 0): gaussian noise of that standard deviation is added to each
 * component of the (remapped) quaternion, which is then normalised and quantised
 * (int16, 1.0 = 2^14, rounded to nearest). The PRNG is seeded from cfg.seed.
 */
#ifndef EGSIM_BNO055_H
#define EGSIM_BNO055_H

#include "eg_port.h"
#include "egsim_motion.h"

#ifdef __cplusplus
extern "C" {
#endif

#define EGSIM_BNO055_T_POR_US         650000u
#define EGSIM_BNO055_T_TO_OP_US         7000u /* CONFIG -> operation mode */
#define EGSIM_BNO055_T_TO_CONFIG_US    19000u /* operation mode -> CONFIG */
#define EGSIM_BNO055_FUSION_START_US   10000u /* first fused output after NDOF took effect */
#define EGSIM_BNO055_SW_REV_ID        0x0311u
#define EGSIM_BNO055_BL_REV_ID          0x15u

typedef enum {
    EGSIM_FAULT_NONE = 0, /* clears the current fault (UNPLUG -> NONE is a replug) */
    EGSIM_FAULT_NACK,     /* every transfer NACKs; the chip keeps its state */
    EGSIM_FAULT_STUCK,    /* bus held low: each transfer stalls stuck_timeout_us and times
                             out; it stays hung after clearing until bus->recover */
    EGSIM_FAULT_ZEROS,    /* quaternion reads zero while OPR_MODE stays NDOF */
    EGSIM_FAULT_RESET,    /* one-shot spontaneous reset: reset values, CONFIG, T_POR boot;
                             the fault reads back NONE at once */
    EGSIM_FAULT_UNPLUG,   /* no power: NACK; clearing = replug = power-on with T_POR,
                             reset values, offsets and calibration lost */
    EGSIM_FAULT_SYS_ERROR,/* SYS_STATUS reads 1 (system error), SYS_ERR 0x09 (fusion
                             configuration error) until the next switch to CONFIG mode */
} egsim_fault_t;

typedef struct {
    const eg_clock_t *clock;   /* required; the 32-bit time is extended to 64 bits */
    egsim_motion_t motion;     /* orientation == NULL: identity */
    uint8_t address;           /* 7-bit; other addresses NACK */
    uint32_t stretch_us;       /* clock stretch per ACKed transfer */
    uint32_t stuck_timeout_us; /* time a transfer on a STUCK bus takes before timing out */
    void (*stall)(void *ctx, uint32_t us); /* spends time (a test clock, or a sleep); may be NULL */
    void *stall_ctx;
    double noise_std;          /* per quaternion component, unit quaternion scale; 0 = none */
    uint64_t seed;
} egsim_bno055_config_t;

typedef struct {
    uint32_t transfers;       /* every read/write call */
    uint32_t reads, writes;   /* ACKed ones */
    uint32_t nacks, timeouts;
    uint32_t ignored_writes;  /* register bytes not written (wrong mode or read-only) */
    uint32_t offset_writes;   /* write transfers that stored offset bytes (CONFIG mode) */
    uint32_t quat_reads;      /* reads that covered QUA_DATA */
    uint32_t resets;          /* power-ups: init, RST_SYS, RESET fault, replug */
    uint32_t recovers;        /* bus->recover calls */
    uint32_t mode_writes;     /* OPR_MODE writes */
} egsim_bno055_counters_t;

typedef struct egsim_bno055 {
    egsim_bno055_config_t cfg;
    /* time */
    uint64_t t64;
    uint32_t last32;
    /* chip state */
    uint8_t page;
    uint8_t p0[128];
    uint8_t p1[128];
    uint8_t mode;             /* operation mode in effect */
    bool mode_pending;
    uint8_t mode_target;
    uint64_t mode_at;         /* when mode_target takes effect */
    uint64_t fusing_since;    /* when the current fusion mode took effect */
    uint64_t boot_until;      /* NACK until then */
    uint64_t calib_us;        /* time spent fusing since the last reset */
    uint64_t calib_last;      /* last time calib_us was advanced */
    bool offsets_loaded;      /* offsets written in CONFIG since the last reset */
    bool sys_error;
    /* bus and faults */
    egsim_fault_t fault;
    bool hung;
    /* noise */
    uint64_t rng;
    /* ground truth */
    double last_quat[4];
    egsim_bno055_counters_t counters;
} egsim_bno055_t;

/* Defaults: address 0x28, stretch 0, stuck timeout 5 ms, no noise, seed 1, identity. */
void egsim_bno055_config_defaults(egsim_bno055_config_t *cfg);
/* Power the chip up now (it boots for T_POR). */
void egsim_bno055_init(egsim_bno055_t *sim, const egsim_bno055_config_t *cfg);
/* The bus the driver uses; ctx is `sim`. */
eg_i2c_bus_t egsim_bno055_bus(egsim_bno055_t *sim);
void egsim_bno055_set_fault(egsim_bno055_t *sim, egsim_fault_t fault);
egsim_fault_t egsim_bno055_fault(const egsim_bno055_t *sim);
/* Orientation behind the most recent QUA_DATA read: noise-free, before quantisation,
 * after the axis remap; all zero if that read returned zeros. */
void egsim_bno055_last_quat(const egsim_bno055_t *sim, double q[4]);
const egsim_bno055_counters_t *egsim_bno055_counters(const egsim_bno055_t *sim);

/* White-box access for tests (no rules, no time, no counters). */
uint8_t egsim_bno055_peek(const egsim_bno055_t *sim, uint8_t page, uint8_t reg);
void egsim_bno055_poke(egsim_bno055_t *sim, uint8_t page, uint8_t reg, uint8_t value);
/* Operation mode in effect now (after mode-switch delays), 0xFF while booting/unpowered. */
uint8_t egsim_bno055_mode(egsim_bno055_t *sim);
/* The bus transfers themselves (what egsim_bno055_bus points to). */
int egsim_bno055_write(void *ctx, uint8_t addr7, const uint8_t *data, size_t len);
int egsim_bno055_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *out, size_t len);
void egsim_bno055_recover(void *ctx);

#ifdef __cplusplus
}
#endif
#endif /* EGSIM_BNO055_H */
