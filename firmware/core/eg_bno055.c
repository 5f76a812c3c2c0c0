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
    STEP_RST_SYS = 1u << 1,      /* OP_RESET: SYS_TRIGGER.RST_SYS, in CONFIG (3.3.1) */
    STEP_PWR_MODE = 1u << 2,     /* PWR_MODE = normal */
    STEP_CLK_SEL = 1u << 3,      /* SYS_TRIGGER.CLK_SEL = external crystal */
    STEP_AXIS_MAP = 1u << 4,     /* AXIS_MAP_CONFIG, AXIS_MAP_SIGN, a byte each */
    STEP_WRITE_OFFSETS = 1u << 5,/* the 22 offset bytes, a byte per transfer */
    STEP_VERIFY = 1u << 6,       /* read back what the steps above wrote */
    STEP_READ_OFFSETS = 1u << 7,
    STEP_ENTER_NDOF = 1u << 8,   /* OPR_MODE = NDOF, then WAIT_FUSION */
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

/* One register per write transfer: the datasheet (section 4.6) documents auto-increment
 * for reads only, and Bosch's and Adafruit's drivers write offsets byte by byte. */
static int write_reg(eg_bno055_t *s, uint8_t reg, uint8_t value)
{
    uint8_t buf[2] = {reg, value};
    return s->bus->write(s->bus->ctx, s->cfg.address, buf, sizeof buf);
}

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

/* The chip reset or left fusion while we relied on it. `chip_reset`: it evidently
 * rebooted (reads CONFIG). Flag it once per event; re-initialise right away if the sensor
 * had delivered since its last initialisation or plainly rebooted. Otherwise (it never
 * fused, or a system error persists) back off, with the growing back-off, instead of
 * hammering the chip and flagging a "reset" at every attempt. */
static void fusion_lost(eg_bno055_t *s, uint32_t now_us, bool chip_reset)
{
    if (s->valid_since_init || chip_reset) {
        s->reset_seen = true;
    }
    s->believed_ndof = false; /* reported here: the next probe must not report it again */
    s->zero_samples = 0u;
    finish_op(s, EG_BNO055_OP_FAILED);
    if (s->valid_since_init || chip_reset) {
        enter_probe(s, now_us, EG_BNO055_T_POR_US + EG_BNO055_PROBE_EXTRA_US);
    } else {
        enter_backoff(s, now_us);
    }
}

static void start_configuring(eg_bno055_t *s, uint32_t now_us, uint16_t todo)
{
    s->state = EG_BNO055_CONFIGURING;
    s->todo = todo;
    s->deadline_us = now_us;
    s->consecutive_errors = 0u;
    s->write_index = 0u;
    s->polls = 0u;
    s->written_offsets = false;
}

/* The full configuration after a probe: everything the chip lost at its reset. */
static uint16_t full_configuration(const eg_bno055_t *s)
{
    uint16_t todo = STEP_ENTER_CONFIG | STEP_PWR_MODE | STEP_AXIS_MAP | STEP_VERIFY | STEP_ENTER_NDOF;
    if (s->cfg.external_crystal) {
        todo |= STEP_CLK_SEL;
    }
    if (s->have_offsets) {
        todo |= STEP_WRITE_OFFSETS;
    }
    return todo;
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

void eg_bno055_set_restore_offsets(eg_bno055_t *s, const uint8_t offsets[EG_BNO055_OFFSETS_LEN])
{
    memcpy(s->offsets, offsets, EG_BNO055_OFFSETS_LEN);
    s->have_offsets = true;
}

/* A probe went unanswered: after POWER_CYCLE_AFTER of that, say the chip needs one. */
static void probe_unanswered(eg_bno055_t *s, uint32_t now_us)
{
    if (!s->initialised_once) {
        return;
    }
    if (!s->silent) {
        s->silent = true;
        s->silent_since_us = now_us;
    } else if (eg_time_reached(now_us, s->silent_since_us + EG_BNO055_POWER_CYCLE_AFTER_US)) {
        s->health |= EG_BNO055_HEALTH_POWER_CYCLE_NEEDED;
    }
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
            s->silent = false;
            s->health &= (uint8_t)~EG_BNO055_HEALTH_POWER_CYCLE_NEEDED;
            s->regs.chip_id = id[0];
            s->regs.sw_rev = (uint16_t)(id[4] | (uint16_t)(id[5] << 8));
            s->regs.st_result = st[0];
            s->regs.sys_status = st[EG_BNO055_SYS_STATUS - EG_BNO055_ST_RESULT];
            s->regs.sys_err = st[EG_BNO055_SYS_ERR - EG_BNO055_ST_RESULT];
            s->regs.opr_mode = st[EG_BNO055_OPR_MODE - EG_BNO055_ST_RESULT];
            /* The chip answers; if we last saw it fusing and left it so, but it is no
             * longer in NDOF, it was reset (or unplugged and replugged) behind our back.
             * Not if we left it in CONFIG ourselves (an operation failed half-way). */
            bool commanded_reset = s->op == EG_BNO055_OP_RESET && s->op_status == EG_BNO055_OP_PENDING;
            if (s->believed_ndof && !commanded_reset &&
                (s->regs.opr_mode & 0x0Fu) != EG_BNO055_OPR_MODE_NDOF) {
                s->reset_seen = true;
            }
            s->believed_ndof = false;
            if (s->initialised_once && s->reinit_count < UINT16_MAX) {
                s->reinit_count++;
            }
            start_configuring(s, now_us, full_configuration(s));
            return;
        }
    }
    if (rc == EG_I2C_OK) {
        /* It answered, but not with 0xA0 (still booting, or another device). Retry. */
    } else if (rc == EG_I2C_NACK) {
        s->i2c_errors++; /* booting or absent: keep probing until the window ends */
        probe_unanswered(s, now_us);
    } else {
        probe_unanswered(s, now_us);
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

static uint8_t target_placement(const eg_bno055_t *s)
{
    return (s->op == EG_BNO055_OP_SET_PLACEMENT && s->op_started) ? s->op_placement : s->cfg.placement;
}

static const uint8_t *target_offsets(const eg_bno055_t *s)
{
    return (s->op == EG_BNO055_OP_WRITE_OFFSETS && s->op_started) ? s->op_offsets : s->offsets;
}

/* Read back AXIS_MAP_CONFIG/SIGN and (if written) the offsets; false if they differ. */
static int verify_written(eg_bno055_t *s, bool *same)
{
    uint8_t map[2];
    uint8_t want[2] = {0u, 0u};
    uint8_t got[EG_BNO055_OFFSETS_LEN];
    *same = true;
    int rc = read_regs(s, EG_BNO055_AXIS_MAP_CONFIG, map, sizeof map);
    if (rc != EG_I2C_OK) {
        return rc;
    }
    (void)eg_bno055_placement_regs(target_placement(s), &want[0], &want[1]);
    *same = map[0] == want[0] && (map[1] & 0x07u) == want[1];
    if (*same && s->written_offsets) {
        rc = read_regs(s, EG_BNO055_ACC_OFFSET_X_LSB, got, sizeof got);
        if (rc != EG_I2C_OK) {
            return rc;
        }
        *same = memcmp(got, target_offsets(s), sizeof got) == 0;
    }
    return EG_I2C_OK;
}

/* Do one configuration step; returns false if it must wait or failed. */
static bool do_step(eg_bno055_t *s, uint32_t now_us)
{
    uint16_t step = (uint16_t)(s->todo & (uint16_t)(-(int)s->todo)); /* lowest set bit */
    int rc = EG_I2C_OK;
    switch (step) {
    case STEP_ENTER_CONFIG:
        rc = write_reg(s, EG_BNO055_OPR_MODE, EG_BNO055_OPR_MODE_CONFIG);
        if (rc == EG_I2C_OK) {
            s->believed_ndof = false;
            s->deadline_us = now_us + EG_BNO055_T_OP_TO_CONFIG_US + EG_BNO055_MODE_SWITCH_MARGIN_US;
        }
        break;
    case STEP_RST_SYS:
        rc = write_reg(s, EG_BNO055_SYS_TRIGGER, EG_BNO055_SYS_TRIGGER_RST_SYS);
        if (rc == EG_I2C_OK) {
            s->todo = 0u;
            s->state = EG_BNO055_POWER_ON;
            s->reset_check = true;
            s->deadline_us = now_us + EG_BNO055_RESET_CHECK_US;
            s->consecutive_errors = 0u;
            return false;
        }
        break;
    case STEP_PWR_MODE:
        rc = write_reg(s, EG_BNO055_PWR_MODE, EG_BNO055_PWR_MODE_NORMAL);
        break;
    case STEP_CLK_SEL: {
        /* Section 4.3.63: CLK_SEL may be changed only while ST_MAIN_CLK reads 0. */
        uint8_t clk = 0u;
        rc = read_regs(s, EG_BNO055_SYS_CLK_STATUS, &clk, 1u);
        if (rc == EG_I2C_OK && (clk & EG_BNO055_SYS_CLK_STATUS_BUSY) != 0u) {
            if (++s->polls < EG_BNO055_CLK_POLLS) {
                s->consecutive_errors = 0u;
                s->deadline_us = now_us + EG_BNO055_CLK_POLL_US;
                return false;
            }
            /* Still busy after 100 ms: run on the internal oscillator rather than not at all. */
            s->polls = 0u;
            break;
        }
        s->polls = 0u;
        if (rc == EG_I2C_OK) {
            rc = write_reg(s, EG_BNO055_SYS_TRIGGER, EG_BNO055_SYS_TRIGGER_CLK_SEL);
        }
        break;
    }
    case STEP_AXIS_MAP: {
        uint8_t map[2] = {0u, 0u};
        (void)eg_bno055_placement_regs(target_placement(s), &map[0], &map[1]);
        rc = write_reg(s, EG_BNO055_AXIS_MAP_CONFIG, map[0]);
        if (rc == EG_I2C_OK) {
            rc = write_reg(s, EG_BNO055_AXIS_MAP_SIGN, map[1]);
        }
        break;
    }
    case STEP_WRITE_OFFSETS: {
        const uint8_t *src = target_offsets(s);
        for (unsigned n = 0; n < EG_BNO055_WRITES_PER_POLL && s->write_index < EG_BNO055_OFFSETS_LEN; n++) {
            rc = write_reg(s, (uint8_t)(EG_BNO055_ACC_OFFSET_X_LSB + s->write_index), src[s->write_index]);
            if (rc != EG_I2C_OK) {
                break;
            }
            s->write_index++;
        }
        if (rc == EG_I2C_OK && s->write_index < EG_BNO055_OFFSETS_LEN) {
            s->consecutive_errors = 0u;
            return false; /* the rest at the next poll: each poll stays short */
        }
        if (rc == EG_I2C_OK) {
            s->written_offsets = true;
        }
        break;
    }
    case STEP_VERIFY: {
        bool same = true;
        rc = verify_written(s, &same);
        if (rc == EG_I2C_OK && !same) {
            /* The chip did not take what was written (a write outside CONFIG, a reset in
             * between): do not run on a configuration we cannot vouch for. */
            s->health |= EG_BNO055_HEALTH_VERIFY_FAILED;
            enter_backoff(s, now_us);
            return false;
        }
        if (rc == EG_I2C_OK) {
            s->health &= (uint8_t)~EG_BNO055_HEALTH_VERIFY_FAILED;
        }
        break;
    }
    case STEP_READ_OFFSETS:
        rc = read_regs(s, EG_BNO055_ACC_OFFSET_X_LSB, s->op_offsets, EG_BNO055_OFFSETS_LEN);
        break;
    case STEP_ENTER_NDOF:
        rc = write_reg(s, EG_BNO055_OPR_MODE, EG_BNO055_OPR_MODE_NDOF);
        if (rc == EG_I2C_OK) {
            s->state = EG_BNO055_WAIT_FUSION;
            s->polls = 0u;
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
    s->todo = (uint16_t)(s->todo & (uint16_t)~step);
    return step != STEP_ENTER_CONFIG && step != STEP_ENTER_NDOF;
}

/* After T_CONFIG_TO_OP: check that the chip really fuses now. OPR_MODE reads back what
 * was written at once, so only SYS_STATUS = 5 ("sensor fusion algorithm running",
 * section 4.3.58) shows that the switch happened. */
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
    if (s->regs.sys_status == EG_BNO055_SYS_STATUS_ERROR) {
        /* It answers but refuses fusion: a cause that a re-initialisation does not remove
         * (a rejected configuration). Back off, longer each time, and say so. */
        s->health |= EG_BNO055_HEALTH_PERSISTENT_ERROR;
        enter_backoff(s, now_us);
        return;
    }
    if ((s->regs.opr_mode & 0x0Fu) != EG_BNO055_OPR_MODE_NDOF ||
        s->regs.sys_status != EG_BNO055_SYS_STATUS_FUSION) {
        if ((s->regs.opr_mode & 0x0Fu) == EG_BNO055_OPR_MODE_NDOF &&
            (uint32_t)(++s->polls) * 2000u < EG_BNO055_FUSION_VERIFY_MAX_US) {
            s->deadline_us = now_us + 2000u; /* switching still: look again */
            return;
        }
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
    s->believed_ndof = true;
    s->fusion_at_us = now_us;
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
        /* RST_SYS is taken only in CONFIG mode (section 3.3.1); from any state. */
        s->op_started = true;
        start_configuring(s, now_us, STEP_ENTER_CONFIG | STEP_RST_SYS);
        return;
    }
    if (s->state != EG_BNO055_RUNNING) {
        return;
    }
    s->op_started = true;
    switch (s->op) {
    case EG_BNO055_OP_WRITE_OFFSETS:
        start_configuring(s, now_us, STEP_ENTER_CONFIG | STEP_WRITE_OFFSETS | STEP_VERIFY | STEP_ENTER_NDOF);
        break;
    case EG_BNO055_OP_READ_OFFSETS:
        start_configuring(s, now_us, STEP_ENTER_CONFIG | STEP_READ_OFFSETS | STEP_ENTER_NDOF);
        break;
    case EG_BNO055_OP_SET_PLACEMENT:
        start_configuring(s, now_us, STEP_ENTER_CONFIG | STEP_AXIS_MAP | STEP_VERIFY | STEP_ENTER_NDOF);
        break;
    default:
        finish_op(s, EG_BNO055_OP_FAILED);
        break;
    }
}

/* OP_RESET, RESET_CHECK after RST_SYS: a chip that rebooted does not answer with its chip
 * id yet. One that does never reset (the write was ignored): the operation fails and the
 * chip, still in CONFIG mode, is configured back to NDOF. */
static void check_reset(eg_bno055_t *s, uint32_t now_us)
{
    uint8_t id = 0u;
    s->reset_check = false;
    if (read_regs(s, EG_BNO055_CHIP_ID, &id, 1u) == EG_I2C_OK && id == EG_BNO055_CHIP_ID_VALUE) {
        s->health |= EG_BNO055_HEALTH_RESET_FAILED;
        finish_op(s, EG_BNO055_OP_FAILED);
        start_configuring(s, now_us, full_configuration(s));
        return;
    }
    s->health &= (uint8_t)~EG_BNO055_HEALTH_RESET_FAILED;
    /* The chip is rebooting: a reset, commanded or not, is one RESET_SEEN event (SPEC
     * 3.1). Flagged here, once; the probe after it does not flag it again. */
    s->reset_seen = true;
    s->deadline_us = now_us + EG_BNO055_T_POR_US - EG_BNO055_RESET_CHECK_US;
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
            if (s->reset_check) {
                check_reset(s, now_us);
                break;
            }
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
        /* Each step is a transfer or a few; the mode switches end the call (they start a wait). */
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
        fusion_lost(s, now_us, false);
        return false;
    }
    bool zero = true;
    int16_t q[4];
    for (unsigned i = 0; i < 4u; i++) {
        q[i] = (int16_t)(uint16_t)(raw[2u * i] | (uint16_t)(raw[2u * i + 1u] << 8));
        zero = zero && q[i] == 0;
    }
    if (zero) {
        /* Normal until the fusion has started after NDOF. A chip that reset reads CONFIG. */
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
        if ((mode & 0x0Fu) != EG_BNO055_OPR_MODE_NDOF) {
            fusion_lost(s, now_us, true);
        } else if (s->valid_since_init ? (s->zero_samples >= EG_BNO055_MAX_ZERO_SAMPLES &&
                                          eg_time_reached(now_us, s->zero_since_us + EG_BNO055_ZERO_RUN_US))
                                       : eg_time_reached(now_us, s->fusion_at_us + EG_BNO055_FIRST_OUTPUT_MAX_US)) {
            fusion_lost(s, now_us, false);
        }
        return false;
    }
    s->zero_samples = 0u;
    s->valid_since_init = true;
    s->health &= (uint8_t)~EG_BNO055_HEALTH_PERSISTENT_ERROR;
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
    if ((s->regs.opr_mode & 0x0Fu) != EG_BNO055_OPR_MODE_NDOF) {
        fusion_lost(s, now_us, true);
    } else if (s->regs.sys_status == EG_BNO055_SYS_STATUS_ERROR) {
        fusion_lost(s, now_us, false);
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
