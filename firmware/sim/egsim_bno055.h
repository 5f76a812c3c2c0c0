/*
 * egsim_bno055.h -- a register-level model of the Bosch BNO055 behind eg_i2c_bus_t
 * (host only). It models what the driver relies on, with the datasheet's values:
 *
 * Every behaviour the driver depends on is a parameter (egsim_bno055_config_t), with the
 * datasheet (BST-BNO055-DS000-14) section it follows; docs/bno055-model.md has the table.
 *
 *  - page 0 and page 1 register maps with their reset values (section 4.2/4.3), PAGE_ID
 *    switching, auto-incrementing burst reads (section 4.6; addresses above 0x7F read 0);
 *  - writes: section 4.6 documents auto-increment for reads only, so by default a write
 *    transfer stores its first data byte and ignores the rest (counted in
 *    burst_bytes_ignored); `burst_write = EGSIM_WRITE_AUTO_INCREMENT` stores them all;
 *  - the write rules (section 3.3.1): read-only registers ignore writes; outside CONFIG
 *    mode only PAGE_ID, OPR_MODE, the interrupt registers (page 1 INT_MSK, INT_EN) and
 *    SYS_TRIGGER's RST_INT bit take effect; everything else, RST_SYS included, is ignored
 *    (and counted) unless `reset_any_mode`;
 *  - power-on: after power-up, RST_SYS or a spontaneous reset the chip NACKs everything
 *    for `t_por_us` (Table 0-2: 650 ms typ.), then is in CONFIG mode with reset values;
 *  - mode switches: a new OPR_MODE takes effect `t_to_op_us` (7 ms) from CONFIG or
 *    `t_to_config_us` (19 ms) to CONFIG after the write (Table 3-6); the register reads
 *    back the written value at once, so reading it back proves nothing. Writes that need
 *    CONFIG mode are accepted only once CONFIG is in effect. SYS_STATUS reads 5 only
 *    once a fusion mode is in effect (section 4.3.58);
 *  - fusion: the quaternion follows the motion source from `fusion_start_us` after the
 *    fusion mode took effect (not specified by the datasheet; Bosch's BNO055_driver waits
 *    BNO055_MODE_SWITCHING_DELAY = 600 ms; drawn up to 1 s); before that and in other
 *    modes it reads zero;
 *  - CLK_SEL (section 4.3.63): SYS_CLK_STATUS.ST_MAIN_CLK reads 1 ("in configuration
 *    state") for `clk_config_us` after a CLK_SEL change; a CLK_SEL write meanwhile is
 *    ignored;
 *  - a system error (EGSIM_FAULT_SYS_ERROR: SYS_STATUS 1, SYS_ERR 0x09) persists across
 *    mode switches and resets until the fault is cleared (its cause removed);
 *  - EGSIM_FAULT_WEDGED: the chip stops answering (NACK) until its power is cycled
 *    (EGSIM_FAULT_UNPLUG then NONE, or egsim_bno055_power_cycle); clearing the fault or
 *    RST_SYS cannot reach it;
 *  - CALIB_STAT rises while fusing (gyro after 0.5 s, mag 1 s, acc 2 s per level, SYS the
 *    lowest of them), or reads 0xFF as soon as fusion runs if the 22 offset bytes were
 *    all written in CONFIG mode since the last reset (section 3.11.4);
 *  - the idle time between write accesses (section 4.6, Table 4-8): a write that starts
 *    sooner than `t_idle_wacc_us` (t_IDLE_wacc_nm, 2 us) after the previous write ended,
 *    or `t_idle_wacc_suspend_us` (t_IDLE_wacc_sum, 450 us) while PWR_MODE is low power or
 *    suspend, is counted in writes_too_soon and, as `write_gap` says, ACKed but lost
 *    (default: the datasheet states the minimum, not what breaking it does, so the model
 *    takes the failure a driver cannot see) or NACKed; 0 turns the rule off;
 *  - clock stretching (section 4.6): every ACKed transfer stretches for a time drawn
 *    uniformly in [stretch_us, stretch_max_us] (fixed stretch_us if max <= it), spent
 *    through `stall`.
 *
 * egsim_bno055_draw_timing() draws t_por_us, fusion_start_us and the stretch from those
 * ranges for one run (the HIL suites print the seed).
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
#define EGSIM_BNO055_FUSION_START_US  100000u /* default first fused output after NDOF */
#define EGSIM_BNO055_CLK_CONFIG_US     10000u /* SYS_CLK_STATUS busy after a CLK_SEL change */
/* Table 4-8: idle time between write accesses, t_IDLE_wacc_nm (normal mode) and
 * t_IDLE_wacc_sum (suspend mode, low-power mode 1). */
#define EGSIM_BNO055_T_IDLE_WACC_US        2u
#define EGSIM_BNO055_T_IDLE_WACC_SUSPEND_US 450u
/* Ranges egsim_bno055_draw_timing() draws from (docs/bno055-model.md says why). */
#define EGSIM_BNO055_T_POR_MIN_US     550000u
#define EGSIM_BNO055_T_POR_MAX_US     750000u
#define EGSIM_BNO055_FUSION_START_MIN_US 10000u
#define EGSIM_BNO055_FUSION_START_MAX_US 1000000u
/* Extra stretch drawn per run: glove-sim spends stretching in real time (nanosleep), so
 * the HIL draw stays small; the C tests on a virtual clock set longer ones themselves. */
#define EGSIM_BNO055_STRETCH_MAX_US      200u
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
                             configuration error) while set: mode switches and RST_SYS do
                             not clear it, only clearing the fault (removing its cause) */
    EGSIM_FAULT_WEDGED,   /* NACKs until the power is cycled: clearing the fault does not
                             bring it back, UNPLUG then NONE (or power_cycle) does */
} egsim_fault_t;

typedef enum {
    EGSIM_WRITE_ONE_BYTE = 0,   /* default: only the first data byte of a write is stored */
    EGSIM_WRITE_AUTO_INCREMENT, /* every byte, at successive addresses */
} egsim_burst_write_t;

/* What a write that comes sooner than t_IDLE_wacc after the previous one does. The
 * datasheet gives the minimum only; the default is the failure a driver cannot see. */
typedef enum {
    EGSIM_GAP_LOST = 0,  /* default: ACKed, but not stored */
    EGSIM_GAP_NACK,      /* not acknowledged */
} egsim_write_gap_t;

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
    /* datasheet behaviours (defaults: the datasheet's values) */
    uint32_t t_por_us;         /* power-on / RST_SYS to CONFIG mode (650 ms) */
    uint32_t t_to_op_us;       /* CONFIG -> operation mode (7 ms) */
    uint32_t t_to_config_us;   /* operation mode -> CONFIG (19 ms) */
    uint32_t fusion_start_us;  /* first fused quaternion after the fusion mode took effect */
    uint32_t clk_config_us;    /* SYS_CLK_STATUS busy after a CLK_SEL change (10 ms) */
    uint32_t stretch_max_us;   /* stretch drawn in [stretch_us, stretch_max_us] */
    egsim_burst_write_t burst_write;
    bool reset_any_mode;       /* accept RST_SYS outside CONFIG (not the datasheet) */
    uint32_t t_idle_wacc_us;   /* min. idle between writes, normal power mode (2 us) */
    uint32_t t_idle_wacc_suspend_us; /* the same in suspend and low-power mode (450 us) */
    egsim_write_gap_t write_gap; /* what a write too soon does (EGSIM_GAP_LOST) */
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
    uint32_t burst_bytes_ignored; /* data bytes after the first of a write (EGSIM_WRITE_ONE_BYTE) */
    uint32_t resets_ignored;  /* RST_SYS written outside CONFIG mode */
    uint32_t writes_too_soon; /* writes that came sooner than t_IDLE_wacc after the last */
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
    bool offsets_loaded;      /* all 22 offset bytes written in CONFIG since the last reset */
    uint32_t offset_mask;     /* which of them */
    bool sys_error;
    bool wedged;              /* EGSIM_FAULT_WEDGED: NACK until power_on */
    uint64_t clk_busy_until;  /* SYS_CLK_STATUS reads 1 until then */
    uint64_t stretch_rng;     /* separate stream, so noise stays what the seed made it */
    uint64_t last_write_end;  /* when the previous write transfer ended (its STOP) */
    bool wrote;               /* there was one since power-on */
    /* bus and faults */
    egsim_fault_t fault;
    bool hung;
    /* noise */
    uint64_t rng;
    /* ground truth */
    double last_quat[4];
    egsim_bno055_counters_t counters;
} egsim_bno055_t;

/* Defaults: address 0x28, stretch 0, stuck timeout 5 ms, no noise, seed 1, identity, the
 * datasheet's timings, fusion output 100 ms after NDOF, one byte per write transfer. */
void egsim_bno055_config_defaults(egsim_bno055_config_t *cfg);
/* Draw t_por_us, fusion_start_us and stretch_max_us for one run from the EGSIM_BNO055_*
 * ranges (uniform, from `seed`: the same seed gives the same chip). */
void egsim_bno055_draw_timing(egsim_bno055_config_t *cfg, uint64_t seed);
/* Cut and restore the chip's power now (what a board with a sensor power switch does). */
void egsim_bno055_power_cycle(egsim_bno055_t *sim);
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
