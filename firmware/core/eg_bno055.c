/*
 * eg_bno055.c -- non-blocking BNO055 driver (see eg_bno055.h).
 *
 * The driver is one state machine per sensor:
 *
 *   OFF -> POWER_ON (T_POR) -> PROBE -> CONFIGURING (T_OP_TO_CONFIG, then the register
 *   writes) -> WAIT_FUSION (T_CONFIG_TO_OP, then OPR_MODE is verified) -> RUNNING
 *
 * and from any state that talks to the chip, on EG_BNO055_MAX_CONSECUTIVE_ERRORS failed
 * transfers (or a probe window that ran out): BACKOFF -> PROBE. Every poll does at most a
 * handful of transfers and returns; every wait is a deadline compared with
 * eg_time_reached(), so the 2^32 us clock may wrap anywhere.
 */
#include "eg_bno055.h"

#include <string.h>

/* Configuration steps, done in this order (lowest bit first) while CONFIGURING. */
enum {
    STEP_ENTER_CONFIG = 1u << 0, /* OPR_MODE = CONFIG, then wait T_OP_TO_CONFIG */
    STEP_PWR_MODE = 1u << 1,     /* PWR_MODE = normal */
    STEP_CLK_SEL = 1u << 2,      /* SYS_TRIGGER.CLK_SEL = external crystal */
    STEP_AXIS_MAP = 1u << 3,     /* AXIS_MAP_CONFIG, AXIS_MAP_SIGN */
    STEP_WRITE_OFFSETS = 1u << 4,
    STEP_READ_OFFSETS = 1u << 5,
    STEP_ENTER_NDOF = 1u << 6,   /* OPR_MODE = NDOF, then WAIT_FUSION */
};

/* Status burst: ST_RESULT (0x36) .. OPR_MODE (0x3D). */
#define STATUS_BURST_LEN ((size_t)(EG_BNO055_OPR_MODE - EG_BNO055_ST_RESULT + 1u))

bool eg_bno055_placement_regs(uint8_t placement, uint8_t *axis_map_config, uint8_t *axis_map_sign)
{
    /* Datasheet table 3-5 (section 3.4). */
    static const uint8_t config[8] = {0x21u, 0x24u, 0x24u, 0x21u, 0x24u, 0x21u, 0x21u, 0x24u};
    static const uint8_t sign[8] = {0x04u, 0x00u, 0x06u, 0x02u, 0x03u, 0x01u, 0x07u, 0x05u};
    if (placement > 7u) {
        return false;
    }
    if (axis_map_config != NULL) {
        *axis_map_config = config[placement];
    }
    if (axis_map_sign != NULL) {
        *axis_map_sign = sign[placement];
    }
    return true;
}

/* ---- transfers ---- */

static int write_regs(eg_bno055_t *s, uint8_t reg, const uint8_t *values, size_t n)
{
    uint8_t buf[1u + EG_BNO055_OFFSETS_LEN];
    if (n > EG_BNO055_OFFSETS_LEN) {
        return EG_I2C_BUS_ERROR; /* never happens: the largest write is the offsets */
    }
    buf[0] = reg;
    if (n > 0u) {
        memcpy(&buf[1], values, n);
    }
    return s->bus->write(s->bus->ctx, s->cfg.address, buf, n + 1u);
}

static int write_reg(eg_bno055_t *s, uint8_t reg, uint8_t value) { return write_regs(s, reg, &value, 1u); }

static int read_regs(eg_bno055_t *s, uint8_t reg, uint8_t *out, size_t n)
{
    return s->bus->read(s->bus->ctx, s->cfg.address, reg, out, n);
}

/* ---- state changes ---- */

static void finish_op(eg_bno055_t *s, eg_bno055_op_status_t result)
{
    if (s->op_status == EG_BNO055_OP_PENDING) {
        s->op_status = result;
        s->op_started = false;
    }
}

static void enter_probe(eg_bno055_t *s, uint32_t now_us, uint32_t window_us)
{
    s->state = EG_BNO055_PROBE;
    s->deadline_us = now_us; /* first probe right away */
    s->probe_until_us = now_us + window_us;
    s->consecutive_errors = 0u;
}

static void enter_backoff(eg_bno055_t *s, uint32_t now_us)
{
    if (s->bus->recover != NULL) {
        s->bus->recover(s->bus->ctx);
    }
    finish_op(s, EG_BNO055_OP_FAILED);
    s->state = EG_BNO055_BACKOFF;
    s->deadline_us = now_us + s->backoff_us;
    s->backoff_us = (s->backoff_us >= EG_BNO055_BACKOFF_MAX_US / 2u) ? EG_BNO055_BACKOFF_MAX_US
                                                                     : s->backoff_us * 2u;
    s->consecutive_errors = 0u;
    s->zero_samples = 0u;
    if (s->backoff_count < UINT16_MAX) {
        s->backoff_count++;
    }
}

/* A failed transfer: count it; too many in a row and the sensor goes into back-off. */
static void transfer_failed(eg_bno055_t *s, uint32_t now_us)
{
    s->i2c_errors++;
    if (s->consecutive_errors < UINT8_MAX) {
        s->consecutive_errors++;
    }
    if (s->consecutive_errors >= EG_BNO055_MAX_CONSECUTIVE_ERRORS) {
        enter_backoff(s, now_us);
    }
}

/* The chip reset or left fusion while we relied on it: flag it and re-initialise. If not
 * a single valid sample came since the last initialisation, re-initialising right away
 * evidently does not help, so back off instead of hammering the chip. */
static void fusion_lost(eg_bno055_t *s, uint32_t now_us)
{
    s->reset_seen = true;
    s->zero_samples = 0u;
    finish_op(s, EG_BNO055_OP_FAILED);
    if (s->valid_since_init) {
        enter_probe(s, now_us, EG_BNO055_T_POR_US + EG_BNO055_PROBE_EXTRA_US);
    } else {
        enter_backoff(s, now_us);
    }
}

static void start_configuring(eg_bno055_t *s, uint32_t now_us, uint8_t todo)
{
    s->state = EG_BNO055_CONFIGURING;
    s->todo = todo;
    s->deadline_us = now_us;
    s->consecutive_errors = 0u;
}

/* ---- API ---- */

void eg_bno055_init(eg_bno055_t *s, const eg_i2c_bus_t *bus, const eg_bno055_config_t *cfg,
                    const uint8_t *offsets, uint32_t now_us)
{
    memset(s, 0, sizeof(*s));
    s->bus = bus;
    s->cfg = *cfg;
    if (s->cfg.placement > 7u) {
        s->cfg.placement = 1u;
    }
    if (offsets != NULL) {
        memcpy(s->offsets, offsets, EG_BNO055_OFFSETS_LEN);
        s->have_offsets = true;
    }
    s->backoff_us = EG_BNO055_BACKOFF_MIN_US;
    s->state = EG_BNO055_POWER_ON;
    s->deadline_us = now_us + EG_BNO055_T_POR_US;
}

/* One CHIP_ID probe. */
static void do_probe(eg_bno055_t *s, uint32_t now_us)
{
    uint8_t id[7];
    uint8_t st[STATUS_BURST_LEN];
    int rc = write_reg(s, EG_BNO055_PAGE_ID, 0u);
    if (rc == EG_I2C_OK) {
        rc = read_regs(s, EG_BNO055_CHIP_ID, id, sizeof id);
    }
    if (rc == EG_I2C_OK && id[0] == EG_BNO055_CHIP_ID_VALUE) {
        rc = read_regs(s, EG_BNO055_ST_RESULT, st, sizeof st);
        if (rc == EG_I2C_OK) {
            s->regs.chip_id = id[0];
            s->regs.sw_rev = (uint16_t)(id[4] | (uint16_t)(id[5] << 8));
            s->regs.st_result = st[0];
            s->regs.sys_status = st[EG_BNO055_SYS_STATUS - EG_BNO055_ST_RESULT];
            s->regs.sys_err = st[EG_BNO055_SYS_ERR - EG_BNO055_ST_RESULT];
            s->regs.opr_mode = st[EG_BNO055_OPR_MODE - EG_BNO055_ST_RESULT];
            /* The chip answers; if it had been running for us but is no longer in NDOF,
             * it was reset (or unplugged and replugged) behind our back. */
            bool commanded_reset = s->op == EG_BNO055_OP_RESET && s->op_status == EG_BNO055_OP_PENDING;
            if (s->initialised_once && !commanded_reset &&
                (s->regs.opr_mode & 0x0Fu) != EG_BNO055_OPR_MODE_NDOF) {
                s->reset_seen = true;
            }
            if (s->initialised_once && s->reinit_count < UINT16_MAX) {
                s->reinit_count++;
            }
            uint8_t todo = STEP_ENTER_CONFIG | STEP_PWR_MODE | STEP_AXIS_MAP | STEP_ENTER_NDOF;
            if (s->cfg.external_crystal) {
                todo |= STEP_CLK_SEL;
            }
            if (s->have_offsets) {
                todo |= STEP_WRITE_OFFSETS;
            }
            start_configuring(s, now_us, todo);
            return;
        }
    }
    if (rc == EG_I2C_OK) {
        /* It answered, but not with 0xA0 (still booting, or another device). Retry. */
    } else if (rc == EG_I2C_NACK) {
        s->i2c_errors++; /* booting or absent: keep probing until the window ends */
    } else {
        transfer_failed(s, now_us); /* a hung bus: do not keep hammering it */
        if (s->state != EG_BNO055_PROBE) {
            return;
        }
    }
    if (eg_time_reached(now_us, s->probe_until_us)) {
        enter_backoff(s, now_us);
    } else {
        s->deadline_us = now_us + EG_BNO055_PROBE_INTERVAL_US;
    }
}

/* Do one configuration step; returns false if it must wait or failed. */
static bool do_step(eg_bno055_t *s, uint32_t now_us)
{
    uint8_t step = (uint8_t)(s->todo & (uint8_t)(-(int)s->todo)); /* lowest set bit */
    int rc = EG_I2C_OK;
    switch (step) {
    case STEP_ENTER_CONFIG:
        rc = write_reg(s, EG_BNO055_OPR_MODE, EG_BNO055_OPR_MODE_CONFIG);
        if (rc == EG_I2C_OK) {
            s->deadline_us = now_us + EG_BNO055_T_OP_TO_CONFIG_US + EG_BNO055_MODE_SWITCH_MARGIN_US;
        }
        break;
    case STEP_PWR_MODE:
        rc = write_reg(s, EG_BNO055_PWR_MODE, EG_BNO055_PWR_MODE_NORMAL);
        break;
    case STEP_CLK_SEL:
        rc = write_reg(s, EG_BNO055_SYS_TRIGGER, EG_BNO055_SYS_TRIGGER_CLK_SEL);
        break;
    case STEP_AXIS_MAP: {
        uint8_t placement = (s->op == EG_BNO055_OP_SET_PLACEMENT && s->op_started) ? s->op_placement
                                                                                   : s->cfg.placement;
        uint8_t map[2];
        (void)eg_bno055_placement_regs(placement, &map[0], &map[1]);
        rc = write_regs(s, EG_BNO055_AXIS_MAP_CONFIG, map, sizeof map);
        break;
    }
    case STEP_WRITE_OFFSETS: {
        const uint8_t *src = (s->op == EG_BNO055_OP_WRITE_OFFSETS && s->op_started) ? s->op_offsets
                                                                                   : s->offsets;
        rc = write_regs(s, EG_BNO055_ACC_OFFSET_X_LSB, src, EG_BNO055_OFFSETS_LEN);
        break;
    }
    case STEP_READ_OFFSETS:
        rc = read_regs(s, EG_BNO055_ACC_OFFSET_X_LSB, s->op_offsets, EG_BNO055_OFFSETS_LEN);
        break;
    case STEP_ENTER_NDOF:
        rc = write_reg(s, EG_BNO055_OPR_MODE, EG_BNO055_OPR_MODE_NDOF);
        if (rc == EG_I2C_OK) {
            s->state = EG_BNO055_WAIT_FUSION;
            s->deadline_us = now_us + EG_BNO055_T_CONFIG_TO_OP_US + EG_BNO055_MODE_SWITCH_MARGIN_US;
        }
        break;
    default:
        s->todo = 0u;
        return false;
    }
    if (rc != EG_I2C_OK) {
        transfer_failed(s, now_us);
        return false;
    }
    s->consecutive_errors = 0u;
    s->todo = (uint8_t)(s->todo & (uint8_t)~step);
    return step != STEP_ENTER_CONFIG && step != STEP_ENTER_NDOF;
}

/* After T_CONFIG_TO_OP: check that the chip really is in NDOF now. */
static void verify_fusion(eg_bno055_t *s, uint32_t now_us)
{
    uint8_t st[STATUS_BURST_LEN];
    int rc = read_regs(s, EG_BNO055_ST_RESULT, st, sizeof st);
    if (rc != EG_I2C_OK) {
        transfer_failed(s, now_us);
        return;
    }
    s->regs.st_result = st[0];
    s->regs.sys_status = st[EG_BNO055_SYS_STATUS - EG_BNO055_ST_RESULT];
    s->regs.sys_err = st[EG_BNO055_SYS_ERR - EG_BNO055_ST_RESULT];
    s->regs.opr_mode = st[EG_BNO055_OPR_MODE - EG_BNO055_ST_RESULT];
    if ((s->regs.opr_mode & 0x0Fu) != EG_BNO055_OPR_MODE_NDOF) {
        /* The writes did not take (the chip reset meanwhile, or refuses NDOF): back off
         * and start over from the probe. */
        enter_backoff(s, now_us);
        return;
    }
    s->state = EG_BNO055_RUNNING;
    s->consecutive_errors = 0u;
    s->zero_samples = 0u;
    s->valid_since_init = false;
    s->initialised_once = true;
    if (s->op_status == EG_BNO055_OP_PENDING && s->op_started) {
        if (s->op == EG_BNO055_OP_WRITE_OFFSETS) {
            memcpy(s->offsets, s->op_offsets, EG_BNO055_OFFSETS_LEN);
            s->have_offsets = true;
        } else if (s->op == EG_BNO055_OP_SET_PLACEMENT) {
            s->cfg.placement = s->op_placement;
        }
        finish_op(s, EG_BNO055_OP_DONE);
    }
}

/* Start the pending operation, if any and if the state allows it. */
static void start_op(eg_bno055_t *s, uint32_t now_us)
{
    if (s->op_status != EG_BNO055_OP_PENDING || s->op_started) {
        return;
    }
    if (s->op == EG_BNO055_OP_RESET) {
        s->op_started = true;
        if (write_reg(s, EG_BNO055_SYS_TRIGGER, EG_BNO055_SYS_TRIGGER_RST_SYS) != EG_I2C_OK) {
            s->i2c_errors++; /* go through power-on anyway: the probe tells what is there */
        }
        s->state = EG_BNO055_POWER_ON;
        s->deadline_us = now_us + EG_BNO055_T_POR_US;
        s->consecutive_errors = 0u;
        return;
    }
    if (s->state != EG_BNO055_RUNNING) {
        return;
    }
    s->op_started = true;
    switch (s->op) {
    case EG_BNO055_OP_WRITE_OFFSETS:
        start_configuring(s, now_us, STEP_ENTER_CONFIG | STEP_WRITE_OFFSETS | STEP_ENTER_NDOF);
        break;
    case EG_BNO055_OP_READ_OFFSETS:
        start_configuring(s, now_us, STEP_ENTER_CONFIG | STEP_READ_OFFSETS | STEP_ENTER_NDOF);
        break;
    case EG_BNO055_OP_SET_PLACEMENT:
        start_configuring(s, now_us, STEP_ENTER_CONFIG | STEP_AXIS_MAP | STEP_ENTER_NDOF);
        break;
    default:
        finish_op(s, EG_BNO055_OP_FAILED);
        break;
    }
}

void eg_bno055_poll(eg_bno055_t *s, uint32_t now_us)
{
    if (s->state == EG_BNO055_OFF || s->bus == NULL) {
        return;
    }
    start_op(s, now_us);
    switch (s->state) {
    case EG_BNO055_POWER_ON:
        if (eg_time_reached(now_us, s->deadline_us)) {
            enter_probe(s, now_us, EG_BNO055_PROBE_EXTRA_US);
            do_probe(s, now_us);
        }
        break;
    case EG_BNO055_PROBE:
        if (eg_time_reached(now_us, s->deadline_us)) {
            do_probe(s, now_us);
        }
        break;
    case EG_BNO055_CONFIGURING:
        /* Each step is one transfer; the mode switches end the call (they start a wait). */
        for (unsigned i = 0; i < 8u && s->state == EG_BNO055_CONFIGURING && s->todo != 0u; i++) {
            if (!eg_time_reached(now_us, s->deadline_us) || !do_step(s, now_us)) {
                break;
            }
        }
        break;
    case EG_BNO055_WAIT_FUSION:
        if (eg_time_reached(now_us, s->deadline_us)) {
            verify_fusion(s, now_us);
        }
        break;
    case EG_BNO055_BACKOFF:
        if (eg_time_reached(now_us, s->deadline_us)) {
            /* Cover a full power-on: the sensor may have been replugged meanwhile. */
            enter_probe(s, now_us, EG_BNO055_T_POR_US + EG_BNO055_PROBE_EXTRA_US);
            do_probe(s, now_us);
        }
        break;
    case EG_BNO055_RUNNING:
    case EG_BNO055_OFF:
    default:
        break;
    }
}

bool eg_bno055_read_sample(eg_bno055_t *s, uint32_t now_us, int16_t quat[4], uint8_t *calib_stat)
{
    uint8_t raw[8];
    /* CALIB_STAT..SYS_ERR in the same burst: five more bytes (~0.1 ms at 400 kHz) buy a
     * SYS_STATUS check with every sample, so a chip in system error is not trusted for
     * up to a second until the next status read. */
    uint8_t st[EG_BNO055_SYS_ERR - EG_BNO055_CALIB_STAT + 1u];
    if (s->state != EG_BNO055_RUNNING || s->bus == NULL) {
        return false;
    }
    if (read_regs(s, EG_BNO055_QUA_DATA_W_LSB, raw, sizeof raw) != EG_I2C_OK ||
        read_regs(s, EG_BNO055_CALIB_STAT, st, sizeof st) != EG_I2C_OK) {
        transfer_failed(s, now_us);
        return false;
    }
    const uint8_t calib = st[0];
    s->consecutive_errors = 0u;
    s->regs.calib_stat = calib;
    s->regs.st_result = st[EG_BNO055_ST_RESULT - EG_BNO055_CALIB_STAT];
    s->regs.sys_status = st[EG_BNO055_SYS_STATUS - EG_BNO055_CALIB_STAT];
    s->regs.sys_err = st[EG_BNO055_SYS_ERR - EG_BNO055_CALIB_STAT];
    if (s->regs.sys_status == EG_BNO055_SYS_STATUS_ERROR) {
        s->valid_since_init = true; /* unambiguous, as in eg_bno055_read_status */
        fusion_lost(s, now_us);
        return false;
    }
    bool zero = true;
    int16_t q[4];
    for (unsigned i = 0; i < 4u; i++) {
        q[i] = (int16_t)(uint16_t)(raw[2u * i] | (uint16_t)(raw[2u * i + 1u] << 8));
        zero = zero && q[i] == 0;
    }
    if (zero) {
        /* Normal for a moment after entering NDOF. A chip that reset reads CONFIG. */
        uint8_t mode;
        if (read_regs(s, EG_BNO055_OPR_MODE, &mode, 1u) != EG_I2C_OK) {
            transfer_failed(s, now_us);
            return false;
        }
        s->regs.opr_mode = mode;
        if (s->zero_samples == 0u) {
            s->zero_since_us = now_us;
        }
        if (s->zero_samples < UINT8_MAX) {
            s->zero_samples++;
        }
        if ((mode & 0x0Fu) != EG_BNO055_OPR_MODE_NDOF ||
            (s->zero_samples >= EG_BNO055_MAX_ZERO_SAMPLES &&
             eg_time_reached(now_us, s->zero_since_us + EG_BNO055_ZERO_RUN_US))) {
            fusion_lost(s, now_us);
        }
        return false;
    }
    s->zero_samples = 0u;
    s->valid_since_init = true;
    s->backoff_us = EG_BNO055_BACKOFF_MIN_US; /* only real data proves the sensor healthy */
    if (quat != NULL) {
        memcpy(quat, q, sizeof q);
    }
    if (calib_stat != NULL) {
        *calib_stat = calib;
    }
    return true;
}

void eg_bno055_read_status(eg_bno055_t *s, uint32_t now_us)
{
    uint8_t st[STATUS_BURST_LEN];
    if (s->state != EG_BNO055_RUNNING || s->bus == NULL) {
        return;
    }
    if (read_regs(s, EG_BNO055_ST_RESULT, st, sizeof st) != EG_I2C_OK) {
        transfer_failed(s, now_us);
        return;
    }
    s->consecutive_errors = 0u;
    s->regs.st_result = st[0];
    s->regs.sys_status = st[EG_BNO055_SYS_STATUS - EG_BNO055_ST_RESULT];
    s->regs.sys_err = st[EG_BNO055_SYS_ERR - EG_BNO055_ST_RESULT];
    s->regs.opr_mode = st[EG_BNO055_OPR_MODE - EG_BNO055_ST_RESULT];
    if ((s->regs.opr_mode & 0x0Fu) != EG_BNO055_OPR_MODE_NDOF ||
        s->regs.sys_status == EG_BNO055_SYS_STATUS_ERROR) {
        /* Unlike a zero run this is unambiguous, so re-initialise even without a valid
         * sample in between (a zero-run back-off is for chips that never fuse). */
        s->valid_since_init = true;
        fusion_lost(s, now_us);
    }
}

bool eg_bno055_begin(eg_bno055_t *s, eg_bno055_op_t op, const uint8_t *offsets, uint8_t placement)
{
    if (s->op_status == EG_BNO055_OP_PENDING || s->state == EG_BNO055_OFF) {
        return false;
    }
    switch (op) {
    case EG_BNO055_OP_WRITE_OFFSETS:
        if (offsets == NULL) {
            return false;
        }
        break;
    case EG_BNO055_OP_SET_PLACEMENT:
        if (placement > 7u) {
            return false;
        }
        break;
    case EG_BNO055_OP_READ_OFFSETS:
        break;
    case EG_BNO055_OP_RESET:
        break;
    case EG_BNO055_OP_NONE:
    default:
        return false;
    }
    if (op != EG_BNO055_OP_RESET && s->state != EG_BNO055_RUNNING) {
        return false;
    }
    s->op = op;
    s->op_status = EG_BNO055_OP_PENDING;
    s->op_started = false;
    s->op_placement = placement;
    if (op == EG_BNO055_OP_WRITE_OFFSETS) {
        memcpy(s->op_offsets, offsets, EG_BNO055_OFFSETS_LEN);
    } else {
        memset(s->op_offsets, 0, EG_BNO055_OFFSETS_LEN);
    }
    return true;
}

eg_bno055_op_status_t eg_bno055_op_result(eg_bno055_t *s, uint8_t out[EG_BNO055_OFFSETS_LEN])
{
    eg_bno055_op_status_t st = s->op_status;
    if (st == EG_BNO055_OP_DONE || st == EG_BNO055_OP_FAILED) {
        if (st == EG_BNO055_OP_DONE && s->op == EG_BNO055_OP_READ_OFFSETS && out != NULL) {
            memcpy(out, s->op_offsets, EG_BNO055_OFFSETS_LEN);
        }
        s->op_status = EG_BNO055_OP_IDLE;
        s->op = EG_BNO055_OP_NONE;
        s->op_started = false;
    }
    return st;
}

bool eg_bno055_take_reset_seen(eg_bno055_t *s)
{
    bool seen = s->reset_seen;
    s->reset_seen = false;
    return seen;
}
