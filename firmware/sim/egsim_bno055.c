/*
 * egsim_bno055.c -- register-level BNO055 model (see egsim_bno055.h for what it models).
 */
#include "egsim_bno055.h"

#include <math.h>
#include <string.h>

/* Register addresses used here (datasheet section 4.2 / 4.3). */
enum {
    R_CHIP_ID = 0x00, R_ACC_ID = 0x01, R_MAG_ID = 0x02, R_GYR_ID = 0x03,
    R_SW_REV_LSB = 0x04, R_SW_REV_MSB = 0x05, R_BL_REV = 0x06, R_PAGE_ID = 0x07,
    R_QUA_W_LSB = 0x20, R_QUA_END = 0x28, R_TEMP = 0x34, R_CALIB_STAT = 0x35,
    R_ST_RESULT = 0x36, R_INT_STA = 0x37, R_SYS_CLK_STATUS = 0x38, R_SYS_STATUS = 0x39,
    R_SYS_ERR = 0x3A, R_UNIT_SEL = 0x3B, R_OPR_MODE = 0x3D, R_PWR_MODE = 0x3E,
    R_SYS_TRIGGER = 0x3F, R_TEMP_SOURCE = 0x40, R_AXIS_MAP_CONFIG = 0x41, R_AXIS_MAP_SIGN = 0x42,
    R_SIC_FIRST = 0x43, R_OFFSET_FIRST = 0x55, R_OFFSET_LAST = 0x6A,
    /* page 1 */
    R1_ACC_CONFIG = 0x08, R1_GYR_SLEEP_CONFIG = 0x0D, R1_INT_MSK = 0x0F, R1_INT_EN = 0x10,
    R1_GYR_AM_SET = 0x1F, R1_UNIQUE_ID = 0x50,
};

#define MODE_CONFIG 0x00u
#define MODE_NDOF 0x0Cu
#define MODE_FIRST_FUSION 0x08u
#define TRIG_RST_SYS 0x20u
#define TRIG_RST_INT 0x40u
#define TRIG_CLK_SEL 0x80u

/* ---- time ---- */

static uint64_t now64(egsim_bno055_t *sim)
{
    uint32_t now = sim->cfg.clock->now_us(sim->cfg.clock->ctx);
    sim->t64 += (uint32_t)(now - sim->last32);
    sim->last32 = now;
    return sim->t64;
}

static void stall(egsim_bno055_t *sim, uint32_t us)
{
    if (us > 0u && sim->cfg.stall != NULL) {
        sim->cfg.stall(sim->cfg.stall_ctx, us);
    }
}

/* ---- registers ---- */

static void reset_registers(egsim_bno055_t *sim)
{
    uint8_t *p0 = sim->p0;
    uint8_t *p1 = sim->p1;
    memset(sim->p0, 0, sizeof sim->p0);
    memset(sim->p1, 0, sizeof sim->p1);
    p0[R_CHIP_ID] = 0xA0u;
    p0[R_ACC_ID] = 0xFBu;
    p0[R_MAG_ID] = 0x32u;
    p0[R_GYR_ID] = 0x0Fu;
    p0[R_SW_REV_LSB] = (uint8_t)(EGSIM_BNO055_SW_REV_ID & 0xFFu);
    p0[R_SW_REV_MSB] = (uint8_t)(EGSIM_BNO055_SW_REV_ID >> 8);
    p0[R_BL_REV] = EGSIM_BNO055_BL_REV_ID;
    p0[R_PAGE_ID] = 0x00u;
    p0[R_TEMP] = 25u;
    p0[R_ST_RESULT] = 0x0Fu;
    p0[R_UNIT_SEL] = 0x80u;
    p0[R_OPR_MODE] = MODE_CONFIG;
    p0[R_AXIS_MAP_CONFIG] = 0x24u;
    p0[R_AXIS_MAP_SIGN] = 0x00u;
    /* SIC_MATRIX: identity (0x4000 on the diagonal, elements 0, 4 and 8). */
    p0[R_SIC_FIRST + 1] = 0x40u;
    p0[R_SIC_FIRST + 9] = 0x40u;
    p0[R_SIC_FIRST + 17] = 0x40u;
    /* ACC_RADIUS 1000, MAG_RADIUS 480. */
    p0[0x67] = 0xE8u;
    p0[0x68] = 0x03u;
    p0[0x69] = 0xE0u;
    p0[0x6A] = 0x01u;
    /* page 1 */
    p1[R_PAGE_ID] = 0x01u;
    p1[0x08] = 0x0Du; /* ACC_Config */
    p1[0x09] = 0x0Bu; /* MAG_Config */
    p1[0x0A] = 0x38u; /* GYR_Config_0 */
    p1[0x11] = 0x14u; /* ACC_AM_THRES */
    p1[0x12] = 0x03u; /* ACC_INT_Settings */
    p1[0x13] = 0x0Fu; /* ACC_HG_DURATION */
    p1[0x14] = 0xC0u; /* ACC_HG_THRES */
    p1[0x15] = 0x0Au; /* ACC_NM_THRES */
    p1[0x16] = 0x0Bu; /* ACC_NM_SET */
    p1[0x18] = 0x01u; /* GYR_HR_X_SET */
    p1[0x19] = 0x19u; /* GYR_DUR_X */
    p1[0x1A] = 0x01u;
    p1[0x1B] = 0x19u;
    p1[0x1C] = 0x01u;
    p1[0x1D] = 0x19u;
    p1[0x1E] = 0x04u; /* GYR_AM_THRES */
    p1[0x1F] = 0x0Au; /* GYR_AM_SET */
    for (unsigned i = 0; i < 16u; i++) {
        p1[R1_UNIQUE_ID + i] = (uint8_t)(0x5Au ^ (i * 0x1Fu));
    }
}

static void power_on(egsim_bno055_t *sim, uint64_t t)
{
    reset_registers(sim);
    sim->page = 0u;
    sim->mode = MODE_CONFIG;
    sim->mode_pending = false;
    sim->mode_target = MODE_CONFIG;
    sim->boot_until = t + sim->cfg.t_por_us;
    sim->calib_us = 0u;
    sim->offsets_loaded = false;
    sim->offset_mask = 0u;
    sim->clk_busy_until = 0u;
    /* A system error is the state of its cause (EGSIM_FAULT_SYS_ERROR), not of the boot:
     * it comes back after the reset for as long as the fault is set. */
    sim->sys_error = sim->fault == EGSIM_FAULT_SYS_ERROR;
    sim->counters.resets++;
}

static bool is_fusion(uint8_t mode) { return mode >= MODE_FIRST_FUSION && mode <= MODE_NDOF; }

/* Apply a mode switch that has come due. */
static void tick(egsim_bno055_t *sim, uint64_t t)
{
    if (sim->mode_pending && t >= sim->mode_at) {
        if (is_fusion(sim->mode) && sim->mode_at > sim->fusing_since) {
            sim->calib_us += sim->mode_at - sim->fusing_since;
        }
        sim->mode = sim->mode_target;
        sim->mode_pending = false;
        if (is_fusion(sim->mode)) {
            sim->fusing_since = sim->mode_at;
        }
    }
}

static bool booting(const egsim_bno055_t *sim, uint64_t t) { return t < sim->boot_until; }

static uint8_t calib_stat(const egsim_bno055_t *sim, uint64_t t)
{
    uint64_t fused = sim->calib_us;
    if (is_fusion(sim->mode) && t > sim->fusing_since) {
        fused += t - sim->fusing_since;
    }
    if (sim->offsets_loaded && is_fusion(sim->mode)) {
        return 0xFFu;
    }
    uint64_t gyr = fused / 500000u;
    uint64_t mag = fused / 1000000u;
    uint64_t acc = fused / 2000000u;
    gyr = gyr > 3u ? 3u : gyr;
    mag = mag > 3u ? 3u : mag;
    acc = acc > 3u ? 3u : acc;
    uint64_t sys = gyr < mag ? gyr : mag;
    sys = acc < sys ? acc : sys;
    return (uint8_t)((sys << 6) | (gyr << 4) | (acc << 2) | mag);
}

/* ---- orientation ---- */

static uint64_t rng_next(uint64_t *s)
{
    /* splitmix64 */
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double rng_gauss(uint64_t *s)
{
    /* Box-Muller; u1 in (0, 1]. */
    double u1 = ((double)(rng_next(s) >> 11) + 1.0) / 9007199254740992.0;
    double u2 = (double)(rng_next(s) >> 11) / 9007199254740992.0;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

/* Quaternion of the signed permutation in AXIS_MAP_CONFIG/SIGN; false if not a permutation. */
static bool remap_quat(uint8_t config, uint8_t sign, double q[4])
{
    double m[3][3] = {{0}};
    unsigned used = 0u;
    for (unsigned i = 0; i < 3u; i++) {
        unsigned col = (config >> (2u * i)) & 3u;
        if (col > 2u || (used & (1u << col)) != 0u) {
            return false;
        }
        used |= 1u << col;
        /* AXIS_MAP_SIGN: bit 2 = X, bit 1 = Y, bit 0 = Z */
        m[i][col] = ((sign >> (2u - i)) & 1u) ? -1.0 : 1.0;
    }
    double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                 m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                 m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if (det < 0.0) {
        for (unsigned j = 0; j < 3u; j++) {
            m[2][j] = -m[2][j];
        }
    }
    /* Matrix to quaternion (Shepperd): pick the largest of w, x, y, z. */
    double tr = m[0][0] + m[1][1] + m[2][2];
    if (tr > 0.0) {
        double s = sqrt(tr + 1.0) * 2.0;
        q[0] = 0.25 * s;
        q[1] = (m[2][1] - m[1][2]) / s;
        q[2] = (m[0][2] - m[2][0]) / s;
        q[3] = (m[1][0] - m[0][1]) / s;
    } else if (m[0][0] > m[1][1] && m[0][0] > m[2][2]) {
        double s = sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2.0;
        q[0] = (m[2][1] - m[1][2]) / s;
        q[1] = 0.25 * s;
        q[2] = (m[0][1] + m[1][0]) / s;
        q[3] = (m[0][2] + m[2][0]) / s;
    } else if (m[1][1] > m[2][2]) {
        double s = sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2.0;
        q[0] = (m[0][2] - m[2][0]) / s;
        q[1] = (m[0][1] + m[1][0]) / s;
        q[2] = 0.25 * s;
        q[3] = (m[1][2] + m[2][1]) / s;
    } else {
        double s = sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2.0;
        q[0] = (m[1][0] - m[0][1]) / s;
        q[1] = (m[0][2] + m[2][0]) / s;
        q[2] = (m[1][2] + m[2][1]) / s;
        q[3] = 0.25 * s;
    }
    egsim_quat_normalize(q);
    return true;
}

static int16_t quantise(double v)
{
    double r = round(v * 16384.0);
    if (r > 32767.0) {
        r = 32767.0;
    } else if (r < -32768.0) {
        r = -32768.0;
    }
    return (int16_t)r;
}

/* Fill the 8 QUA_DATA bytes for a read at time t. */
static void latch_quaternion(egsim_bno055_t *sim, uint64_t t, uint8_t out[8])
{
    double q[4] = {0.0, 0.0, 0.0, 0.0};
    bool fused = is_fusion(sim->mode) && t >= sim->fusing_since + sim->cfg.fusion_start_us &&
                 sim->fault != EGSIM_FAULT_ZEROS;
    sim->counters.quat_reads++;
    if (fused) {
        double body[4] = {1.0, 0.0, 0.0, 0.0};
        double qm[4];
        if (sim->cfg.motion.orientation != NULL) {
            sim->cfg.motion.orientation(sim->cfg.motion.ctx, t, body);
            egsim_quat_normalize(body);
        }
        if (!remap_quat(sim->p0[R_AXIS_MAP_CONFIG], sim->p0[R_AXIS_MAP_SIGN], qm)) {
            qm[0] = 1.0; /* cannot happen: invalid maps are never stored */
            qm[1] = qm[2] = qm[3] = 0.0;
        }
        qm[1] = -qm[1];
        qm[2] = -qm[2];
        qm[3] = -qm[3];
        egsim_quat_mul(body, qm, q);
    }
    memcpy(sim->last_quat, q, sizeof q);
    if (fused && sim->cfg.noise_std > 0.0) {
        for (int i = 0; i < 4; i++) {
            q[i] += sim->cfg.noise_std * rng_gauss(&sim->rng);
        }
        egsim_quat_normalize(q);
    }
    for (int i = 0; i < 4; i++) {
        uint16_t raw = (uint16_t)quantise(q[i]);
        out[2 * i] = (uint8_t)(raw & 0xFFu);
        out[2 * i + 1] = (uint8_t)(raw >> 8);
    }
}

static uint8_t read_reg(egsim_bno055_t *sim, uint64_t t, unsigned reg, const uint8_t quat[8])
{
    if (reg > 0x7Fu) {
        return 0u;
    }
    if (sim->page == 1u) {
        return sim->p1[reg];
    }
    if (reg >= R_QUA_W_LSB && reg < R_QUA_END) {
        return quat[reg - R_QUA_W_LSB];
    }
    switch (reg) {
    case R_CALIB_STAT:
        return calib_stat(sim, t);
    case R_SYS_STATUS:
        if (sim->sys_error) {
            return 0x01u;
        }
        return is_fusion(sim->mode) ? 0x05u : 0x00u;
    case R_SYS_ERR:
        return sim->sys_error ? 0x09u : 0x00u;
    case R_SYS_CLK_STATUS:
        return t < sim->clk_busy_until ? 0x01u : 0x00u;
    default:
        return sim->p0[reg];
    }
}

/* Write one register byte; returns false if the transfer must stop (RST_SYS). */
static bool write_reg(egsim_bno055_t *sim, uint64_t t, unsigned reg, uint8_t v, bool *offsets)
{
    bool config = sim->mode == MODE_CONFIG && !sim->mode_pending;
    if (reg > 0x7Fu) {
        sim->counters.ignored_writes++;
        return true;
    }
    if (reg == R_PAGE_ID) {
        if (v <= 1u) {
            sim->page = v;
        } else {
            sim->counters.ignored_writes++;
        }
        return true;
    }
    if (sim->page == 1u) {
        bool always = reg == R1_INT_MSK || reg == R1_INT_EN;
        bool writable = (reg >= R1_ACC_CONFIG && reg <= R1_GYR_SLEEP_CONFIG) ||
                        (reg >= R1_INT_MSK && reg <= R1_GYR_AM_SET);
        if (writable && (always || config)) {
            sim->p1[reg] = v;
        } else {
            sim->counters.ignored_writes++;
        }
        return true;
    }
    switch (reg) {
    case R_OPR_MODE: {
        uint8_t target = (uint8_t)(v & 0x0Fu);
        sim->counters.mode_writes++;
        sim->p0[R_OPR_MODE] = target;
        uint8_t from = sim->mode_pending ? sim->mode_target : sim->mode;
        if (target != from || sim->mode_pending) {
            sim->mode_pending = true;
            sim->mode_target = target;
            sim->mode_at = t + (target == MODE_CONFIG ? sim->cfg.t_to_config_us : sim->cfg.t_to_op_us);
        }
        return true;
    }
    case R_PWR_MODE:
        if (config) {
            sim->p0[R_PWR_MODE] = (uint8_t)(v & 0x03u);
        } else {
            sim->counters.ignored_writes++;
        }
        return true;
    case R_SYS_TRIGGER:
        if ((v & TRIG_RST_SYS) != 0u) {
            if (config || sim->cfg.reset_any_mode) {
                power_on(sim, t);
                return false;
            }
            /* Section 3.3.1: outside CONFIG mode the write has no effect, silently. */
            sim->counters.resets_ignored++;
            sim->counters.ignored_writes++;
            return true;
        }
        if ((v & TRIG_RST_INT) != 0u) {
            sim->p0[R_INT_STA] = 0u; /* an interrupt register: any mode */
        }
        if ((v & TRIG_CLK_SEL) != (sim->p0[R_SYS_TRIGGER] & TRIG_CLK_SEL)) {
            if (config && t >= sim->clk_busy_until) {
                sim->p0[R_SYS_TRIGGER] = (uint8_t)(v & TRIG_CLK_SEL);
                sim->clk_busy_until = t + sim->cfg.clk_config_us;
            } else {
                sim->counters.ignored_writes++;
            }
        }
        return true;
    case R_UNIT_SEL:
    case R_TEMP_SOURCE:
    case R_AXIS_MAP_SIGN:
        if (config) {
            sim->p0[reg] = (uint8_t)(reg == R_AXIS_MAP_SIGN ? (v & 0x07u) : v);
        } else {
            sim->counters.ignored_writes++;
        }
        return true;
    case R_AXIS_MAP_CONFIG: {
        double q[4];
        if (config && remap_quat((uint8_t)(v & 0x3Fu), 0u, q)) {
            sim->p0[reg] = (uint8_t)(v & 0x3Fu);
        } else {
            sim->counters.ignored_writes++;
        }
        return true;
    }
    default:
        break;
    }
    if (reg >= R_SIC_FIRST && reg <= R_OFFSET_LAST && config) {
        sim->p0[reg] = v;
        if (reg >= R_OFFSET_FIRST) {
            *offsets = true;
            sim->offset_mask |= 1u << (reg - R_OFFSET_FIRST);
        }
        return true;
    }
    sim->counters.ignored_writes++; /* read-only, reserved, or not in CONFIG mode */
    return true;
}

/* Common gate of every transfer: returns EG_I2C_OK if the chip takes part. */
static int gate(egsim_bno055_t *sim, uint8_t addr7, uint64_t *t)
{
    sim->counters.transfers++;
    if (sim->hung) {
        stall(sim, sim->cfg.stuck_timeout_us);
        (void)now64(sim);
        sim->counters.timeouts++;
        return EG_I2C_TIMEOUT;
    }
    *t = now64(sim);
    if (addr7 != sim->cfg.address || sim->fault == EGSIM_FAULT_NACK ||
        sim->fault == EGSIM_FAULT_UNPLUG || sim->wedged || booting(sim, *t)) {
        sim->counters.nacks++;
        return EG_I2C_NACK;
    }
    uint32_t stretch = sim->cfg.stretch_us;
    if (sim->cfg.stretch_max_us > stretch) {
        stretch += (uint32_t)(rng_next(&sim->stretch_rng) % (sim->cfg.stretch_max_us - stretch + 1u));
    }
    stall(sim, stretch);
    *t = now64(sim);
    tick(sim, *t);
    return EG_I2C_OK;
}

/* Table 4-8: t_IDLE_wacc_sum in suspend and low-power mode (PWR_MODE 2 and 1), else
 * t_IDLE_wacc_nm. */
static uint32_t idle_wacc_us(const egsim_bno055_t *sim)
{
    return sim->p0[R_PWR_MODE] != 0u ? sim->cfg.t_idle_wacc_suspend_us : sim->cfg.t_idle_wacc_us;
}

static int write_transfer(egsim_bno055_t *sim, uint8_t addr7, const uint8_t *data, size_t len)
{
    uint64_t arrival = now64(sim);
    bool too_soon = sim->wrote && arrival - sim->last_write_end < idle_wacc_us(sim);
    if (too_soon && addr7 == sim->cfg.address) {
        sim->counters.writes_too_soon++;
        if (sim->cfg.write_gap == EGSIM_GAP_NACK) {
            sim->counters.transfers++;
            sim->counters.nacks++;
            return EG_I2C_NACK;
        }
    }
    uint64_t t = 0u;
    int rc = gate(sim, addr7, &t);
    if (rc != EG_I2C_OK) {
        return rc;
    }
    sim->counters.writes++;
    if (too_soon) {
        return EG_I2C_OK; /* EGSIM_GAP_LOST: acknowledged, not stored */
    }
    if (len < 2u || data == NULL) {
        return EG_I2C_OK; /* address only (or nothing): sets the register pointer */
    }
    bool offsets = false;
    unsigned reg = data[0];
    size_t end = len;
    if (sim->cfg.burst_write == EGSIM_WRITE_ONE_BYTE && len > 2u) {
        /* Section 4.6 shows auto-increment for reads only: take the documented byte. */
        sim->counters.burst_bytes_ignored += (uint32_t)(len - 2u);
        end = 2u;
    }
    for (size_t i = 1; i < end; i++, reg++) {
        if (!write_reg(sim, t, reg, data[i], &offsets)) {
            break;
        }
    }
    if (offsets) {
        sim->counters.offset_writes++;
        /* Calibrated from the offsets only once all 22 bytes are in (section 3.11.4). */
        sim->offsets_loaded = sim->offset_mask == (1u << (R_OFFSET_LAST - R_OFFSET_FIRST + 1)) - 1u;
    }
    return EG_I2C_OK;
}

int egsim_bno055_write(void *ctx, uint8_t addr7, const uint8_t *data, size_t len)
{
    egsim_bno055_t *sim = ctx;
    int rc = write_transfer(sim, addr7, data, len);
    if (addr7 == sim->cfg.address) {
        /* The idle time runs from this write's STOP, whatever became of it. */
        sim->last_write_end = now64(sim);
        sim->wrote = true;
    }
    return rc;
}

int egsim_bno055_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *out, size_t len)
{
    egsim_bno055_t *sim = ctx;
    uint64_t t = 0u;
    int rc = gate(sim, addr7, &t);
    if (rc != EG_I2C_OK) {
        return rc;
    }
    sim->counters.reads++;
    uint8_t quat[8] = {0};
    if (sim->page == 0u && reg < R_QUA_END && (size_t)reg + len > R_QUA_W_LSB) {
        latch_quaternion(sim, t, quat);
    }
    for (size_t i = 0; i < len; i++) {
        out[i] = read_reg(sim, t, (unsigned)reg + (unsigned)i, quat);
    }
    return EG_I2C_OK;
}

void egsim_bno055_recover(void *ctx)
{
    egsim_bno055_t *sim = ctx;
    sim->counters.recovers++;
    if (sim->fault != EGSIM_FAULT_STUCK) {
        sim->hung = false;
    }
}

/* ---- API ---- */

void egsim_bno055_config_defaults(egsim_bno055_config_t *cfg)
{
    memset(cfg, 0, sizeof(*cfg));
    cfg->address = 0x28u;
    cfg->stuck_timeout_us = 5000u;
    cfg->seed = 1u;
    cfg->t_por_us = EGSIM_BNO055_T_POR_US;
    cfg->t_to_op_us = EGSIM_BNO055_T_TO_OP_US;
    cfg->t_to_config_us = EGSIM_BNO055_T_TO_CONFIG_US;
    cfg->fusion_start_us = EGSIM_BNO055_FUSION_START_US;
    cfg->clk_config_us = EGSIM_BNO055_CLK_CONFIG_US;
    cfg->burst_write = EGSIM_WRITE_ONE_BYTE;
    cfg->t_idle_wacc_us = EGSIM_BNO055_T_IDLE_WACC_US;
    cfg->t_idle_wacc_suspend_us = EGSIM_BNO055_T_IDLE_WACC_SUSPEND_US;
    cfg->write_gap = EGSIM_GAP_LOST;
}

static uint32_t draw_between(uint64_t *rng, uint32_t lo, uint32_t hi)
{
    return lo + (uint32_t)(rng_next(rng) % ((uint64_t)(hi - lo) + 1u));
}

void egsim_bno055_draw_timing(egsim_bno055_config_t *cfg, uint64_t seed)
{
    uint64_t rng = seed ^ 0x42ull;
    cfg->t_por_us = draw_between(&rng, EGSIM_BNO055_T_POR_MIN_US, EGSIM_BNO055_T_POR_MAX_US);
    cfg->fusion_start_us =
        draw_between(&rng, EGSIM_BNO055_FUSION_START_MIN_US, EGSIM_BNO055_FUSION_START_MAX_US);
    cfg->stretch_max_us = draw_between(&rng, cfg->stretch_us, cfg->stretch_us + EGSIM_BNO055_STRETCH_MAX_US);
}

void egsim_bno055_power_cycle(egsim_bno055_t *sim)
{
    uint64_t t = now64(sim);
    sim->wedged = false;
    if (sim->fault == EGSIM_FAULT_WEDGED || sim->fault == EGSIM_FAULT_UNPLUG) {
        sim->fault = EGSIM_FAULT_NONE;
    }
    power_on(sim, t);
}

void egsim_bno055_init(egsim_bno055_t *sim, const egsim_bno055_config_t *cfg)
{
    memset(sim, 0, sizeof(*sim));
    sim->cfg = *cfg;
    sim->last32 = cfg->clock->now_us(cfg->clock->ctx);
    sim->t64 = sim->last32;
    sim->rng = cfg->seed;
    sim->stretch_rng = cfg->seed ^ 0x5354u;
    power_on(sim, sim->t64);
}

eg_i2c_bus_t egsim_bno055_bus(egsim_bno055_t *sim)
{
    eg_i2c_bus_t bus = {sim, egsim_bno055_write, egsim_bno055_read, egsim_bno055_recover};
    return bus;
}

void egsim_bno055_set_fault(egsim_bno055_t *sim, egsim_fault_t fault)
{
    uint64_t t = now64(sim);
    tick(sim, t);
    egsim_fault_t old = sim->fault;
    if (old == EGSIM_FAULT_UNPLUG && fault != EGSIM_FAULT_UNPLUG) {
        sim->wedged = false; /* the power was cut: the one cure for a wedged chip */
        sim->fault = fault;
        power_on(sim, t); /* replug */
    }
    switch (fault) {
    case EGSIM_FAULT_RESET:
        power_on(sim, t);
        sim->fault = EGSIM_FAULT_NONE;
        return;
    case EGSIM_FAULT_STUCK:
        sim->hung = true;
        break;
    case EGSIM_FAULT_SYS_ERROR:
        sim->sys_error = true;
        break;
    case EGSIM_FAULT_WEDGED:
        sim->wedged = true;
        break;
    default:
        break;
    }
    if (old == EGSIM_FAULT_SYS_ERROR && fault != EGSIM_FAULT_SYS_ERROR) {
        sim->sys_error = false; /* the cause removed */
    }
    sim->fault = fault;
}

egsim_fault_t egsim_bno055_fault(const egsim_bno055_t *sim) { return sim->fault; }

void egsim_bno055_last_quat(const egsim_bno055_t *sim, double q[4]) { memcpy(q, sim->last_quat, sizeof sim->last_quat); }

const egsim_bno055_counters_t *egsim_bno055_counters(const egsim_bno055_t *sim) { return &sim->counters; }

uint8_t egsim_bno055_peek(const egsim_bno055_t *sim, uint8_t page, uint8_t reg)
{
    if (reg > 0x7Fu) {
        return 0u;
    }
    return page == 1u ? sim->p1[reg] : sim->p0[reg];
}

void egsim_bno055_poke(egsim_bno055_t *sim, uint8_t page, uint8_t reg, uint8_t value)
{
    if (reg > 0x7Fu) {
        return;
    }
    if (page == 1u) {
        sim->p1[reg] = value;
    } else {
        sim->p0[reg] = value;
    }
}

uint8_t egsim_bno055_mode(egsim_bno055_t *sim)
{
    uint64_t t = now64(sim);
    tick(sim, t);
    if (sim->fault == EGSIM_FAULT_UNPLUG || sim->wedged || booting(sim, t)) {
        return 0xFFu;
    }
    return sim->mode;
}
