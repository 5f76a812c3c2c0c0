/*
 * test_bno055.c -- the BNO055 driver against the simulated BNO055, on a virtual clock.
 *
 * The clock is a uint32 counter advanced by the test (one "tick" per poll) and by the
 * sim's stall callback (clock stretching, hung-bus timeouts), so every scenario is exact
 * and repeatable.
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "eg_bno055.h"
#include "egsim_bno055.h"
#include "eg_i2c_gap.h"

/* ---- fixture ---- */

typedef struct {
    uint32_t now;
} vclock_t;

static uint32_t vclock_now(void *ctx) { return ((vclock_t *)ctx)->now; }
static void vclock_stall(void *ctx, uint32_t us) { ((vclock_t *)ctx)->now += us; }

typedef struct {
    egsim_bno055_t sim;
    egsim_constant_motion_t cmotion;
    egsim_builtin_motion_t bmotion;
    eg_i2c_gap_t gap;         /* the idle time between writes, as every port keeps it */
    eg_i2c_bus_t bus;
    eg_bno055_t drv;
} sensor_t;

typedef struct {
    vclock_t vc;
    eg_clock_t clock;
    sensor_t s[2];
} fx_t;

static const uint8_t k_offsets[EG_BNO055_OFFSETS_LEN] = {
    0x01, 0x02, 0xFD, 0xFF, 0x10, 0x00, /* ACC x y z */
    0x40, 0x01, 0x20, 0xFF, 0x05, 0x00, /* MAG */
    0xFE, 0xFF, 0x01, 0x00, 0x00, 0x00, /* GYR */
    0xE8, 0x03, 0xE1, 0x01,             /* ACC_RADIUS 1000, MAG_RADIUS 481 */
};

/* Sets up the clock and `n` sims (builtin motion, sensor index = slot), not the drivers. */
static void fx_setup(fx_t *f, uint32_t start_us, unsigned n, uint32_t stretch_us)
{
    memset(f, 0, sizeof(*f));
    f->vc.now = start_us;
    f->clock.ctx = &f->vc;
    f->clock.now_us = vclock_now;
    for (unsigned i = 0; i < n; i++) {
        egsim_bno055_config_t cfg;
        egsim_bno055_config_defaults(&cfg);
        cfg.clock = &f->clock;
        egsim_builtin_motion_defaults(&f->s[i].bmotion, i);
        cfg.motion = egsim_motion_builtin(&f->s[i].bmotion);
        cfg.stretch_us = stretch_us;
        cfg.stuck_timeout_us = 3000u;
        /* A quick chip for the logic tests; the datasheet ranges have their own tests. */
        cfg.fusion_start_us = 10000u;
        cfg.stall = vclock_stall;
        cfg.stall_ctx = &f->vc;
        egsim_bno055_init(&f->s[i].sim, &cfg);
        eg_i2c_gap_init(&f->s[i].gap, egsim_bno055_bus(&f->s[i].sim), &f->clock);
        f->s[i].gap.wait_us = vclock_stall;
        f->s[i].gap.wait_ctx = &f->vc;
        f->s[i].bus = eg_i2c_gap_bus(&f->s[i].gap);
    }
}

static void fx_driver(fx_t *f, unsigned i, uint8_t placement, const uint8_t *offsets, bool crystal)
{
    eg_bno055_config_t cfg = {EG_BNO055_ADDR_A, placement, crystal};
    eg_bno055_init(&f->s[i].drv, &f->s[i].bus, &cfg, offsets, f->vc.now);
}

/* Advance by `step` and poll every driver in [0, n). */
static void fx_tick(fx_t *f, unsigned n, uint32_t step)
{
    f->vc.now += step;
    for (unsigned i = 0; i < n; i++) {
        eg_bno055_poll(&f->s[i].drv, f->vc.now);
    }
}

/* Poll driver 0 every 1 ms until it reaches `state` or `budget_us` passes. Returns the
 * time taken, or UINT32_MAX. */
static uint32_t run_until_state(fx_t *f, eg_bno055_state_t state, uint32_t budget_us)
{
    uint32_t start = f->vc.now;
    while ((uint32_t)(f->vc.now - start) <= budget_us) {
        if (f->s[0].drv.state == state) {
            return f->vc.now - start;
        }
        fx_tick(f, 1, 1000u);
    }
    return f->s[0].drv.state == state ? f->vc.now - start : UINT32_MAX;
}

/* Bring driver 0 up (sim powered up at the same time) and check it is RUNNING. */
static void fx_up(fx_t *f, uint8_t placement, const uint8_t *offsets)
{
    fx_driver(f, 0, placement, offsets, false);
    assert_true(run_until_state(f, EG_BNO055_RUNNING, 800000u) != UINT32_MAX);
}

/* Read samples every 10 ms for `ms` milliseconds (polling in between); count valid ones. */
static unsigned sample_for(fx_t *f, unsigned i, uint32_t ms)
{
    unsigned valid = 0;
    for (uint32_t t = 0; t < ms; t += 10u) {
        int16_t q[4];
        uint8_t cs;
        fx_tick(f, 0, 10000u);
        eg_bno055_poll(&f->s[i].drv, f->vc.now);
        if (eg_bno055_read_sample(&f->s[i].drv, f->vc.now, q, &cs)) {
            valid++;
        }
    }
    return valid;
}

static void assert_quat_matches(const int16_t raw[4], const double truth[4])
{
    for (int k = 0; k < 4; k++) {
        double v = (double)raw[k] / 16384.0;
        assert_true(fabs(v - truth[k]) <= 0.5 / 16384.0 + 1e-12);
    }
}

static void assert_offsets_in_sim(const egsim_bno055_t *sim, const uint8_t *off)
{
    for (unsigned i = 0; i < EG_BNO055_OFFSETS_LEN; i++) {
        assert_int_equal(egsim_bno055_peek(sim, 0, (uint8_t)(EG_BNO055_ACC_OFFSET_X_LSB + i)), off[i]);
    }
}

/* ---- placement table ---- */

static void test_placement_table(void **state)
{
    static const uint8_t cfg[8] = {0x21, 0x24, 0x24, 0x21, 0x24, 0x21, 0x21, 0x24};
    static const uint8_t sign[8] = {0x04, 0x00, 0x06, 0x02, 0x03, 0x01, 0x07, 0x05};
    for (uint8_t p = 0; p < 8; p++) {
        uint8_t c = 0, s = 0;
        assert_true(eg_bno055_placement_regs(p, &c, &s));
        assert_int_equal(c, cfg[p]);
        assert_int_equal(s, sign[p]);
    }
    uint8_t c = 0x55, s = 0x55;
    assert_false(eg_bno055_placement_regs(8, &c, &s));
    assert_int_equal(c, 0x55);
    assert_true(eg_bno055_placement_regs(3, NULL, NULL));
}

/* ---- init ---- */

static void test_init_no_transfer_before_tpor(void **state)
{
    fx_t f;
    fx_setup(&f, 1000u, 1, 0);
    fx_driver(&f, 0, 1, NULL, false);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_POWER_ON);
    while ((uint32_t)(f.vc.now - 1000u) < EG_BNO055_T_POR_US - 1000u) {
        fx_tick(&f, 1, 1000u);
        assert_int_equal(f.s[0].drv.state, EG_BNO055_POWER_ON);
    }
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->transfers, 0);
    assert_int_equal(f.s[0].drv.regs.chip_id, 0);
}

static void test_init_reaches_running_within_budget(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 50u);
    fx_driver(&f, 0, 1, NULL, false);
    uint32_t t = run_until_state(&f, EG_BNO055_RUNNING, 800000u);
    /* T_POR + 19 ms (to CONFIG) + 7 ms (to NDOF) + a few 1 ms polls */
    assert_true(t >= EG_BNO055_T_POR_US + 19000u + 7000u);
    assert_true(t <= EG_BNO055_T_POR_US + 19000u + 7000u + 10000u);
    assert_int_equal(f.s[0].drv.i2c_errors, 0);
    assert_int_equal(f.s[0].drv.reinit_count, 0);
    assert_false(eg_bno055_take_reset_seen(&f.s[0].drv));
    assert_int_equal(f.s[0].drv.regs.chip_id, 0xA0);
    assert_int_equal(f.s[0].drv.regs.sw_rev, EGSIM_BNO055_SW_REV_ID);
    assert_int_equal(f.s[0].drv.regs.opr_mode, EG_BNO055_OPR_MODE_NDOF);
}

static void test_init_sets_ndof_pwr_page(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    assert_int_equal(egsim_bno055_mode(&f.s[0].sim), EG_BNO055_OPR_MODE_NDOF);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_PWR_MODE), EG_BNO055_PWR_MODE_NORMAL);
    assert_int_equal(f.s[0].sim.page, 0);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->ignored_writes, 0);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_SYS_TRIGGER) & 0x80u, 0);
}

static void test_init_external_crystal(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_driver(&f, 0, 1, NULL, true);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 800000u) != UINT32_MAX);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_SYS_TRIGGER) & 0x80u, 0x80u);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->ignored_writes, 0);
}

static void test_init_remap_each_placement(void **state)
{
    for (uint8_t p = 0; p < 8; p++) {
        fx_t f;
        uint8_t c, s;
        fx_setup(&f, 0, 1, 0);
        fx_up(&f, p, NULL);
        assert_true(eg_bno055_placement_regs(p, &c, &s));
        assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_AXIS_MAP_CONFIG), c);
        assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_AXIS_MAP_SIGN), s);
        assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->ignored_writes, 0);
    }
}

static void test_init_bad_placement_uses_default(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 9, NULL);
    assert_int_equal(f.s[0].drv.cfg.placement, 1);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_AXIS_MAP_CONFIG), 0x24);
}

static void test_init_writes_offsets_in_config(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->offset_writes, EG_BNO055_OFFSETS_LEN); /* a byte each */
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->burst_bytes_ignored, 0);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->ignored_writes, 0);
    /* The sim says CALIB_STAT 0xFF once offsets are loaded and fusion runs. */
    (void)sample_for(&f, 0, 50);
    assert_int_equal(f.s[0].drv.regs.calib_stat, 0xFF);
}

static void test_init_without_offsets_leaves_defaults(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->offset_writes, 0);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, 0x55), 0);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, 0x67), 0xE8); /* ACC_RADIUS reset */
    assert_false(f.s[0].drv.have_offsets);
}

static void test_probe_retries_until_chip_boots(void **state)
{
    /* The MCU starts 300 ms before the sensor gets power: the first probes NACK.
     * (White-box: the sim's boot is pushed out by 300 ms.) */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_driver(&f, 0, 1, NULL, false);
    f.s[0].sim.boot_until = 300000u + EGSIM_BNO055_T_POR_US;
    uint32_t t = run_until_state(&f, EG_BNO055_RUNNING, 1200000u);
    assert_true(t != UINT32_MAX);
    assert_true(t >= 950000u + 26000u);
    assert_true(f.s[0].drv.i2c_errors > 0u); /* the NACKed probes */
    assert_int_equal(f.s[0].drv.backoff_count, 0);
}

static void test_probe_wrong_chip_id_backs_off(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_driver(&f, 0, 1, NULL, false);
    egsim_bno055_poke(&f.s[0].sim, 0, EG_BNO055_CHIP_ID, 0x55);
    assert_true(run_until_state(&f, EG_BNO055_BACKOFF, 1100000u) != UINT32_MAX);
    assert_int_equal(f.s[0].drv.regs.chip_id, 0);
    assert_int_equal(f.s[0].drv.i2c_errors, 0); /* it answered, just not as a BNO055 */
    egsim_bno055_poke(&f.s[0].sim, 0, EG_BNO055_CHIP_ID, 0xA0);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 200000u) != UINT32_MAX);
}

static void test_probe_window_expires_into_backoff(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NACK);
    fx_driver(&f, 0, 1, NULL, false);
    uint32_t t = run_until_state(&f, EG_BNO055_BACKOFF, 2000000u);
    assert_true(t != UINT32_MAX);
    /* T_POR, then probing for PROBE_EXTRA */
    assert_true(t >= EG_BNO055_T_POR_US + EG_BNO055_PROBE_EXTRA_US);
    assert_true(t <= EG_BNO055_T_POR_US + EG_BNO055_PROBE_EXTRA_US + 2u * EG_BNO055_PROBE_INTERVAL_US);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->recovers, 1);
    assert_true(f.s[0].drv.i2c_errors >= EG_BNO055_PROBE_EXTRA_US / EG_BNO055_PROBE_INTERVAL_US);
}

static void test_poll_off_does_nothing(void **state)
{
    eg_bno055_t s;
    memset(&s, 0, sizeof s);
    eg_bno055_poll(&s, 123u);
    assert_int_equal(s.state, EG_BNO055_OFF);
    int16_t q[4];
    uint8_t cs;
    assert_false(eg_bno055_read_sample(&s, 123u, q, &cs));
    eg_bno055_read_status(&s, 123u);
    assert_false(eg_bno055_begin(&s, EG_BNO055_OP_RESET, NULL, 0));
    assert_int_equal(eg_bno055_op_result(&s, NULL), EG_BNO055_OP_IDLE);
}

/* ---- samples ---- */

static void test_sample_not_running_no_transfer(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_driver(&f, 0, 1, NULL, false);
    int16_t q[4];
    uint8_t cs;
    assert_false(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    eg_bno055_read_status(&f.s[0].drv, f.vc.now);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->transfers, 0);
}

static void test_sample_zero_at_fusion_start_not_fault(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    int16_t q[4];
    uint8_t cs;
    /* Right after RUNNING the sim's fusion has not produced output yet. */
    assert_false(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    assert_int_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
    assert_false(f.s[0].drv.reset_seen);
    f.vc.now += f.s[0].sim.cfg.fusion_start_us;
    assert_true(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    assert_int_equal(f.s[0].drv.zero_samples, 0);
}

static void test_samples_match_ground_truth(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 20u);
    fx_up(&f, 1, NULL);
    unsigned valid = 0;
    for (int i = 0; i < 500; i++) {
        int16_t q[4];
        uint8_t cs;
        double truth[4];
        f.vc.now += 10000u;
        eg_bno055_poll(&f.s[0].drv, f.vc.now);
        if (eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs)) {
            egsim_bno055_last_quat(&f.s[0].sim, truth);
            assert_quat_matches(q, truth);
            valid++;
        }
    }
    assert_true(valid >= 499u);
}

static void test_sample_remap_p0_constant(void **state)
{
    /* Chip frame = world frame; P0 maps out = Rz(+90) chip, so the output frame is
     * rotated by -90 degrees about z: q = (cos 45, 0, 0, -sin 45). */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    f.s[0].sim.cfg.motion = egsim_motion_constant(&f.s[0].cmotion, NULL);
    fx_up(&f, 0, NULL);
    int16_t q[4];
    uint8_t cs;
    f.vc.now += 20000u;
    assert_true(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    int16_t h = (int16_t)lround(16384.0 * sqrt(0.5));
    assert_int_equal(q[0], h);
    assert_int_equal(q[1], 0);
    assert_int_equal(q[2], 0);
    assert_int_equal(q[3], -h);
}

static void test_calib_stat_rises(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    int16_t q[4];
    uint8_t cs = 0xAA;
    f.vc.now += 20000u;
    assert_true(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    assert_int_equal(cs, 0x00);
    f.vc.now += 7000000u;
    assert_true(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    assert_int_equal(cs, 0xFF);
    assert_int_equal(f.s[0].drv.regs.calib_stat, 0xFF);
}

static void test_status_read_fills_regs(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    f.s[0].drv.regs.st_result = 0;
    f.s[0].drv.regs.sys_status = 0;
    eg_bno055_read_status(&f.s[0].drv, f.vc.now);
    assert_int_equal(f.s[0].drv.regs.st_result, 0x0F);
    assert_int_equal(f.s[0].drv.regs.sys_status, EG_BNO055_SYS_STATUS_FUSION);
    assert_int_equal(f.s[0].drv.regs.sys_err, 0);
    assert_int_equal(f.s[0].drv.regs.opr_mode, EG_BNO055_OPR_MODE_NDOF);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
    assert_false(f.s[0].drv.reset_seen);
}

/* ---- operations ---- */

static eg_bno055_op_status_t run_op(fx_t *f, uint8_t out[EG_BNO055_OFFSETS_LEN], uint32_t *took)
{
    uint32_t start = f->vc.now;
    for (int i = 0; i < 3000; i++) {
        fx_tick(f, 1, 1000u);
        eg_bno055_op_status_t st = eg_bno055_op_result(&f->s[0].drv, out);
        if (st != EG_BNO055_OP_PENDING) {
            if (took != NULL) {
                *took = f->vc.now - start;
            }
            return st;
        }
    }
    return EG_BNO055_OP_PENDING;
}

static void test_op_write_offsets(void **state)
{
    fx_t f;
    uint32_t took = 0;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_WRITE_OFFSETS, k_offsets, 0));
    assert_false(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_READ_OFFSETS, NULL, 0)); /* busy */
    assert_int_equal(run_op(&f, NULL, &took), EG_BNO055_OP_DONE);
    assert_true(took >= 19000u + 7000u);
    /* + 3 polls of byte writes, the read-back, and the idle time before each of the
     * 24 writes (Table 4-8) */
    assert_true(took <= 19000u + 7000u + 10000u + 24u * (EG_BNO055_T_IDLE_WACC_US + 1u));
    assert_int_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->ignored_writes, 0);
    assert_true(f.s[0].drv.have_offsets);
    assert_memory_equal(f.s[0].drv.offsets, k_offsets, EG_BNO055_OFFSETS_LEN);
    assert_int_equal(eg_bno055_op_result(&f.s[0].drv, NULL), EG_BNO055_OP_IDLE);
    assert_int_equal(f.s[0].drv.reinit_count, 0);
    assert_int_equal(egsim_bno055_mode(&f.s[0].sim), EG_BNO055_OPR_MODE_NDOF);
}

static void test_op_read_offsets_round_trip(void **state)
{
    fx_t f;
    uint8_t out[EG_BNO055_OFFSETS_LEN];
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    memset(out, 0, sizeof out);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_READ_OFFSETS, NULL, 0));
    assert_int_equal(run_op(&f, out, NULL), EG_BNO055_OP_DONE);
    assert_memory_equal(out, k_offsets, sizeof out);
    /* Write new ones, read them back. */
    uint8_t other[EG_BNO055_OFFSETS_LEN];
    for (unsigned i = 0; i < sizeof other; i++) {
        other[i] = (uint8_t)(0xC0u + i);
    }
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_WRITE_OFFSETS, other, 0));
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_DONE);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_READ_OFFSETS, NULL, 0));
    assert_int_equal(run_op(&f, out, NULL), EG_BNO055_OP_DONE);
    assert_memory_equal(out, other, sizeof out);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->ignored_writes, 0);
}

static void test_op_read_offsets_defaults(void **state)
{
    fx_t f;
    uint8_t out[EG_BNO055_OFFSETS_LEN];
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_READ_OFFSETS, NULL, 0));
    assert_int_equal(run_op(&f, out, NULL), EG_BNO055_OP_DONE);
    assert_int_equal(out[18], 0xE8);
    assert_int_equal(out[19], 0x03);
    assert_int_equal(out[20], 0xE0);
    assert_int_equal(out[21], 0x01);
    assert_int_equal(out[0], 0);
}

static void test_op_no_samples_during_op(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_READ_OFFSETS, NULL, 0));
    fx_tick(&f, 1, 1000u);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_CONFIGURING);
    int16_t q[4];
    uint8_t cs;
    uint32_t before = egsim_bno055_counters(&f.s[0].sim)->transfers;
    assert_false(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->transfers, before);
}

static void test_begin_rejects(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_driver(&f, 0, 1, NULL, false);
    /* not running yet */
    assert_false(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_READ_OFFSETS, NULL, 0));
    assert_false(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_WRITE_OFFSETS, k_offsets, 0));
    assert_false(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_SET_PLACEMENT, NULL, 2));
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 800000u) != UINT32_MAX);
    assert_false(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_WRITE_OFFSETS, NULL, 0));
    assert_false(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_SET_PLACEMENT, NULL, 8));
    assert_false(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_NONE, NULL, 0));
    assert_false(eg_bno055_begin(&f.s[0].drv, (eg_bno055_op_t)42, NULL, 0));
    assert_int_equal(eg_bno055_op_result(&f.s[0].drv, NULL), EG_BNO055_OP_IDLE);
}

static void test_op_set_placement(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    f.s[0].sim.cfg.motion = egsim_motion_constant(&f.s[0].cmotion, NULL);
    fx_up(&f, 1, NULL);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_SET_PLACEMENT, NULL, 0));
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_DONE);
    assert_int_equal(f.s[0].drv.cfg.placement, 0);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_AXIS_MAP_CONFIG), 0x21);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_AXIS_MAP_SIGN), 0x04);
    int16_t q[4];
    uint8_t cs;
    f.vc.now += 20000u;
    assert_true(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    assert_int_equal(q[3], -(int16_t)lround(16384.0 * sqrt(0.5)));
    /* A later re-initialisation keeps the new placement. */
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_RESET);
    (void)sample_for(&f, 0, 1500);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_AXIS_MAP_CONFIG), 0x21);
}

static void test_op_reset(void **state)
{
    fx_t f;
    uint32_t took = 0;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_RESET, NULL, 0));
    assert_int_equal(run_op(&f, NULL, &took), EG_BNO055_OP_DONE);
    /* CONFIG first (19 ms), RST_SYS, T_POR, then CONFIG again and NDOF */
    assert_true(took >= EG_BNO055_T_POR_US + 19000u + 19000u + 7000u);
    assert_true(took <= EG_BNO055_T_POR_US + 70000u);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->resets, 2); /* power-up + RST_SYS */
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->resets_ignored, 0);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_int_equal(f.s[0].drv.reinit_count, 1);
    assert_int_equal(f.s[0].drv.i2c_errors, 0);
    /* a reset, if commanded: one RESET_SEEN event (SPEC 3.1), not a second at the probe */
    assert_true(eg_bno055_take_reset_seen(&f.s[0].drv));
    assert_false(eg_bno055_take_reset_seen(&f.s[0].drv));
}

static void test_op_fails_on_fault_midway(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_WRITE_OFFSETS, k_offsets, 0));
    fx_tick(&f, 1, 1000u); /* CONFIG written, waiting 19 ms */
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NACK);
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_FAILED);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_BACKOFF);
    assert_false(f.s[0].drv.have_offsets); /* not adopted */
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 200000u) != UINT32_MAX);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, 0x55), 0);
    /* The probe found the chip in CONFIG, where the failed operation left it: no reset. */
    assert_false(eg_bno055_take_reset_seen(&f.s[0].drv));
}

static void test_written_configuration_is_read_back(void **state)
{
    /* A chip slower into CONFIG than the driver's wait ignores the writes (3.3.1); the
     * read-back catches it: the operation fails, nothing runs on offsets it does not have. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    f.s[0].sim.cfg.t_to_config_us = 30000u;
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_WRITE_OFFSETS, k_offsets, 0));
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_FAILED);
    assert_true(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_VERIFY_FAILED);
    assert_false(f.s[0].drv.have_offsets);
    assert_true(egsim_bno055_counters(&f.s[0].sim)->ignored_writes > 0u);
    f.s[0].sim.cfg.t_to_config_us = EGSIM_BNO055_T_TO_CONFIG_US;
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 1000000u) != UINT32_MAX);
    assert_int_equal(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_VERIFY_FAILED, 0);
    assert_false(eg_bno055_take_reset_seen(&f.s[0].drv));
}

static void test_startup_within_a_second_of_the_chip_minimum(void **state)
{
    /* Over chips drawn from the model's ranges: power-on to the first valid sample with
     * the offsets in is at most 1 s beyond what the chip itself needs. */
    for (uint64_t seed = 1; seed <= 40u; seed++) {
        fx_t f;
        fx_setup(&f, 0, 1, 20u);
        egsim_bno055_draw_timing(&f.s[0].sim.cfg, seed);
        egsim_bno055_power_cycle(&f.s[0].sim);
        fx_driver(&f, 0, 1, k_offsets, false);
        const egsim_bno055_config_t *c = &f.s[0].sim.cfg;
        const uint32_t chip_min = c->t_por_us + c->t_to_op_us + c->fusion_start_us;
        uint32_t took = 0;
        while (took < chip_min + 1000000u && sample_for(&f, 0, 10) == 0u) {
            took += 10000u;
        }
        assert_true(took >= chip_min - 10000u);
        assert_true(took <= chip_min + 1000000u);
        assert_offsets_in_sim(&f.s[0].sim, k_offsets);
        assert_int_equal(f.s[0].drv.backoff_count, 0);
    }
}

static void test_first_output_late_chip_is_awaited(void **state)
{
    /* A chip whose fusion starts 1 s after NDOF (beyond Bosch's 600 ms) is waited for:
     * no back-off, no RESET flag, valid samples from then on. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    f.s[0].sim.cfg.fusion_start_us = EGSIM_BNO055_FUSION_START_MAX_US;
    fx_up(&f, 1, NULL);
    uint32_t t0 = f.vc.now;
    unsigned valid = 0;
    uint32_t first = 0;
    for (int i = 0; i < 150; i++) {
        unsigned v = sample_for(&f, 0, 10);
        if (v > 0u && valid == 0u) {
            first = f.vc.now - t0;
        }
        valid += v;
        assert_false(eg_bno055_take_reset_seen(&f.s[0].drv));
    }
    assert_int_equal(f.s[0].drv.backoff_count, 0);
    assert_int_equal(f.s[0].drv.reinit_count, 0);
    assert_true(first >= 990000u && first <= 1010000u);
    assert_true(valid >= 45u);
}

static void test_verify_needs_fusion_running(void **state)
{
    /* OPR_MODE reads back NDOF the moment it is written; only SYS_STATUS = 5 shows the
     * switch happened. A chip whose switch does not complete is not called RUNNING. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    f.s[0].sim.cfg.t_to_op_us = 300000u;
    fx_driver(&f, 0, 1, NULL, false);
    assert_true(run_until_state(&f, EG_BNO055_WAIT_FUSION, 800000u) != UINT32_MAX);
    for (int i = 0; i < 200; i++) {
        fx_tick(&f, 1, 1000u);
        assert_int_not_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
    }
    assert_true(f.s[0].drv.backoff_count >= 1u);
    f.s[0].sim.cfg.t_to_op_us = EGSIM_BNO055_T_TO_OP_US;
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 1000000u) != UINT32_MAX);
}

static void test_clk_sel_waits_for_sys_clk_status(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_driver(&f, 0, 1, NULL, true);
    f.s[0].sim.clk_busy_until = EGSIM_BNO055_T_POR_US + 50000u; /* busy into the configuration */
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 1000000u) != UINT32_MAX);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_SYS_TRIGGER) & 0x80u, 0x80u);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->ignored_writes, 0);
}

static void test_wedged_chip_reported_as_needing_power_cycle(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(sample_for(&f, 0, 50) >= 3u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_WEDGED);
    (void)sample_for(&f, 0, 2000);
    assert_int_equal(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_POWER_CYCLE_NEEDED, 0);
    (void)sample_for(&f, 0, 3000);
    assert_true(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_POWER_CYCLE_NEEDED);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE); /* does not help */
    (void)sample_for(&f, 0, 3000);
    assert_true(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_POWER_CYCLE_NEEDED);
    egsim_bno055_power_cycle(&f.s[0].sim);
    assert_true(sample_for(&f, 0, 4000) >= 10u);
    assert_int_equal(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_POWER_CYCLE_NEEDED, 0);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
}

static void test_verify_sees_chip_not_in_ndof(void **state)
{
    /* Something puts the chip back into CONFIG during the 7 ms NDOF wait: the read-back
     * catches it and the driver backs off rather than trusting the writes. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_driver(&f, 0, 1, NULL, false);
    assert_true(run_until_state(&f, EG_BNO055_WAIT_FUSION, 800000u) != UINT32_MAX);
    uint8_t w[2] = {EG_BNO055_OPR_MODE, EG_BNO055_OPR_MODE_CONFIG};
    assert_int_equal(f.s[0].bus.write(f.s[0].bus.ctx, 0x28, w, 2), EG_I2C_OK);
    assert_true(run_until_state(&f, EG_BNO055_BACKOFF, 20000u) != UINT32_MAX);
    assert_int_equal(f.s[0].drv.regs.opr_mode, EG_BNO055_OPR_MODE_CONFIG);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 200000u) != UINT32_MAX);
}

static void test_verify_read_fails(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_driver(&f, 0, 1, k_offsets, false);
    assert_true(run_until_state(&f, EG_BNO055_WAIT_FUSION, 800000u) != UINT32_MAX);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_RESET);
    assert_true(run_until_state(&f, EG_BNO055_BACKOFF, 20000u) != UINT32_MAX);
    assert_int_equal(f.s[0].drv.i2c_errors, EG_BNO055_MAX_CONSECUTIVE_ERRORS);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 1000000u) != UINT32_MAX);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_false(f.s[0].drv.reset_seen); /* it never ran, so nothing was "lost" */
}

static void test_op_reset_from_backoff(void **state)
{
    /* RESET is accepted in any state but OFF; it goes through CONFIG mode, so a chip that
     * does not answer fails it, and one that answers again is reset. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NACK);
    (void)sample_for(&f, 0, 30);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_BACKOFF);
    assert_false(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_READ_OFFSETS, NULL, 0));
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_RESET, NULL, 0));
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_FAILED);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 3000000u) != UINT32_MAX);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_RESET, NULL, 0));
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_DONE);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->resets, 2);
}

static void test_op_reset_goes_through_config(void **state)
{
    /* Datasheet 3.3.1: RST_SYS outside CONFIG is ignored. The driver switches to CONFIG
     * first; a chip that still does not reset (a model that accepts it nowhere) is caught
     * by its chip id answering right away: FAILED, and the sensor runs on. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_RESET, NULL, 0));
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_DONE);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->resets_ignored, 0);
    assert_int_equal(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_RESET_FAILED, 0);
    assert_true(eg_bno055_take_reset_seen(&f.s[0].drv)); /* it did reset */
    /* Now a chip whose reset never happens: every RST_SYS write lands outside CONFIG
     * because the mode switch never completes in time (make CONFIG take 1 s). */
    f.s[0].sim.cfg.t_to_config_us = 1000000u;
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_RESET, NULL, 0));
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_FAILED);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->resets_ignored, 1);
    assert_true(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_RESET_FAILED);
    assert_false(eg_bno055_take_reset_seen(&f.s[0].drv)); /* no reset happened */
    f.s[0].sim.cfg.t_to_config_us = EGSIM_BNO055_T_TO_CONFIG_US;
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 3000000u) != UINT32_MAX);
    assert_true(sample_for(&f, 0, 100) >= 5u);
}

static void test_op_reset_fails_if_chip_gone(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_RESET, NULL, 0));
    fx_tick(&f, 1, 1000u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_UNPLUG);
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_FAILED);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_BACKOFF);
}

/* ---- faults ---- */

static void test_fault_nack_detect_backoff_recover(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(sample_for(&f, 0, 100) >= 8u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NACK);
    int16_t q[4];
    uint8_t cs;
    for (unsigned i = 0; i < EG_BNO055_MAX_CONSECUTIVE_ERRORS; i++) {
        assert_int_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
        assert_false(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    }
    assert_int_equal(f.s[0].drv.state, EG_BNO055_BACKOFF);
    assert_int_equal(f.s[0].drv.i2c_errors, EG_BNO055_MAX_CONSECUTIVE_ERRORS);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->recovers, 1);
    assert_int_equal(f.s[0].drv.deadline_us, f.vc.now + EG_BNO055_BACKOFF_MIN_US);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    uint32_t t = run_until_state(&f, EG_BNO055_RUNNING, 200000u);
    assert_true(t >= EG_BNO055_BACKOFF_MIN_US + 26000u);
    assert_int_equal(f.s[0].drv.reinit_count, 1);
    assert_false(eg_bno055_take_reset_seen(&f.s[0].drv)); /* the chip kept running */
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_int_equal(f.s[0].drv.backoff_us, 2u * EG_BNO055_BACKOFF_MIN_US);
    assert_true(sample_for(&f, 0, 50) >= 4u);
    assert_int_equal(f.s[0].drv.backoff_us, EG_BNO055_BACKOFF_MIN_US); /* reset by real data */
}

static void test_fault_nack_backoff_doubles_and_caps(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NACK);
    int16_t q[4];
    uint8_t cs;
    for (unsigned i = 0; i < EG_BNO055_MAX_CONSECUTIVE_ERRORS; i++) {
        (void)eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs);
    }
    uint32_t expect = EG_BNO055_BACKOFF_MIN_US;
    for (int round = 0; round < 9; round++) {
        assert_int_equal(f.s[0].drv.state, EG_BNO055_BACKOFF);
        uint32_t entered = f.vc.now;
        uint32_t t = run_until_state(&f, EG_BNO055_PROBE, 3000000u);
        assert_true(t != UINT32_MAX);
        assert_true(t >= expect && t <= expect + 1000u);
        /* the probe window covers a full power-on */
        assert_true(run_until_state(&f, EG_BNO055_BACKOFF, 3000000u) != UINT32_MAX);
        uint32_t window = f.vc.now - entered - t;
        assert_true(window >= EG_BNO055_T_POR_US + EG_BNO055_PROBE_EXTRA_US);
        expect = expect * 2u > EG_BNO055_BACKOFF_MAX_US ? EG_BNO055_BACKOFF_MAX_US : expect * 2u;
    }
    assert_int_equal(expect, EG_BNO055_BACKOFF_MAX_US);
    assert_int_equal(f.s[0].drv.backoff_count, 10);
}

static void test_fault_stuck_times_out_and_recovers(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_STUCK);
    int16_t q[4];
    uint8_t cs;
    uint32_t before = f.vc.now;
    assert_false(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    assert_int_equal(f.vc.now - before, 3000u); /* one transfer, one timeout */
    (void)eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs);
    (void)eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_BACKOFF);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->recovers, 1);
    /* Still stuck: recover does not help; each probe round ends in back-off after a few
     * timeouts instead of probing for the whole window. */
    assert_true(run_until_state(&f, EG_BNO055_PROBE, 100000u) != UINT32_MAX);
    uint32_t t = run_until_state(&f, EG_BNO055_BACKOFF, 100000u);
    assert_true(t != UINT32_MAX && t <= 3u * (EG_BNO055_PROBE_INTERVAL_US + 3000u));
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->recovers, 2);
    assert_true(f.s[0].sim.hung);
    /* Cleared: the next recover frees the bus and it comes back. */
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    assert_true(f.s[0].sim.hung);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 3000000u) != UINT32_MAX);
    assert_false(f.s[0].sim.hung);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_true(sample_for(&f, 0, 100) >= 9u);
}

static void test_fault_stuck_poll_bounded(void **state)
{
    /* No single driver call spends more than a few transfer timeouts. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_STUCK);
    for (int i = 0; i < 3000; i++) {
        int16_t q[4];
        uint8_t cs;
        uint32_t t0 = f.vc.now;
        eg_bno055_poll(&f.s[0].drv, f.vc.now);
        (void)eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs);
        eg_bno055_read_status(&f.s[0].drv, f.vc.now);
        assert_true(f.vc.now - t0 <= 3u * 3000u);
        f.vc.now += 1000u;
    }
}

static void test_fault_zeros_detected_and_reinit(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(sample_for(&f, 0, 100) >= 8u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_ZEROS);
    unsigned zeros = 0;
    while (f.s[0].drv.state == EG_BNO055_RUNNING && zeros < 100u) {
        int16_t q[4];
        uint8_t cs;
        f.vc.now += 10000u;
        assert_false(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
        zeros++;
    }
    assert_true(zeros >= EG_BNO055_MAX_ZERO_SAMPLES);
    assert_true(zeros <= EG_BNO055_ZERO_RUN_US / 10000u + 1u);
    assert_true(eg_bno055_take_reset_seen(&f.s[0].drv));
    assert_false(eg_bno055_take_reset_seen(&f.s[0].drv)); /* once */
    assert_int_equal(f.s[0].drv.state, EG_BNO055_PROBE);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 100000u) != UINT32_MAX);
    assert_int_equal(f.s[0].drv.reinit_count, 1);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->offset_writes, 2u * EG_BNO055_OFFSETS_LEN);
    /* Still zeros after the re-init: no valid sample since, so once the first output has
     * been awaited as long as a chip may take, it backs off. */
    uint32_t zero_from = f.vc.now;
    for (int i = 0; i < 200 && f.s[0].drv.state != EG_BNO055_BACKOFF; i++) {
        (void)sample_for(&f, 0, 10);
    }
    assert_int_equal(f.s[0].drv.state, EG_BNO055_BACKOFF);
    assert_true(f.vc.now - zero_from >= EG_BNO055_FIRST_OUTPUT_MAX_US);
    assert_int_equal(f.s[0].drv.backoff_count, 1);
    assert_false(f.s[0].drv.reset_seen); /* it never delivered since: nothing was lost */
    /* A chip that never fuses is retried with growing back-off, not every 100 ms. */
    for (int i = 0; i < 1000 && f.s[0].drv.backoff_count < 4u; i++) {
        (void)sample_for(&f, 0, 10);
    }
    assert_int_equal(f.s[0].drv.backoff_count, 4);
    assert_int_equal(f.s[0].drv.backoff_us, 16u * EG_BNO055_BACKOFF_MIN_US);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    assert_true(sample_for(&f, 0, 1000) >= 50u);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
    assert_int_equal(f.s[0].drv.reinit_count, 5);
    assert_int_equal(f.s[0].drv.backoff_us, EG_BNO055_BACKOFF_MIN_US);
}

static void test_fault_reset_detected_after_boot(void **state)
{
    /* The chip resets; it NACKs during its boot, the driver backs off, probes, finds it in
     * CONFIG mode and knows it was reset. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(sample_for(&f, 0, 100) >= 8u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_RESET);
    assert_int_equal(egsim_bno055_fault(&f.s[0].sim), EGSIM_FAULT_NONE);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, 0x55), 0); /* offsets gone */
    unsigned valid = sample_for(&f, 0, 1000);
    assert_true(valid >= 20u);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_RUNNING);
    assert_true(eg_bno055_take_reset_seen(&f.s[0].drv));
    assert_int_equal(f.s[0].drv.reinit_count, 1);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->resets, 2);
}

static void test_fault_reset_detected_by_followup_read(void **state)
{
    /* The application did not look while the chip rebooted: the next sample is zero and
     * OPR_MODE reads CONFIG, so the driver sees the reset at once. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(sample_for(&f, 0, 100) >= 8u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_RESET);
    f.vc.now += EGSIM_BNO055_T_POR_US + 1000u;
    int16_t q[4];
    uint8_t cs;
    assert_false(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    assert_true(f.s[0].drv.reset_seen);
    assert_int_equal(f.s[0].drv.regs.opr_mode, EG_BNO055_OPR_MODE_CONFIG);
    assert_int_equal(f.s[0].drv.state, EG_BNO055_PROBE);
    assert_int_equal(f.s[0].drv.i2c_errors, 0);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 100000u) != UINT32_MAX);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_int_equal(f.s[0].drv.reinit_count, 1);
}

static void test_status_detects_wrong_mode(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    /* Something switched the chip to CONFIG (say, a glitch): the status read notices. */
    uint8_t w[2] = {EG_BNO055_OPR_MODE, EG_BNO055_OPR_MODE_CONFIG};
    assert_int_equal(f.s[0].bus.write(f.s[0].bus.ctx, 0x28, w, 2), EG_I2C_OK);
    f.vc.now += 20000u;
    eg_bno055_read_status(&f.s[0].drv, f.vc.now);
    assert_true(eg_bno055_take_reset_seen(&f.s[0].drv));
    assert_int_equal(f.s[0].drv.state, EG_BNO055_PROBE);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 100000u) != UINT32_MAX);
    assert_int_equal(egsim_bno055_mode(&f.s[0].sim), EG_BNO055_OPR_MODE_NDOF);
}

static void test_status_detects_sys_error(void **state)
{
    /* A transient system error after valid samples: flagged once, re-initialised. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    assert_true(sample_for(&f, 0, 50) >= 3u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_SYS_ERROR);
    eg_bno055_read_status(&f.s[0].drv, f.vc.now);
    assert_int_equal(f.s[0].drv.regs.sys_status, EG_BNO055_SYS_STATUS_ERROR);
    assert_int_equal(f.s[0].drv.regs.sys_err, 0x09);
    assert_true(eg_bno055_take_reset_seen(&f.s[0].drv));
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE); /* the cause goes away */
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 100000u) != UINT32_MAX);
    eg_bno055_read_status(&f.s[0].drv, f.vc.now);
    assert_int_equal(f.s[0].drv.regs.sys_status, EG_BNO055_SYS_STATUS_FUSION);
    assert_false(f.s[0].drv.reset_seen);
}

static void test_persistent_sys_error_backs_off(void **state)
{
    /* The error persists across re-initialisations: growing back-off, counted, one RESET
     * flag for the episode, the health bit set; recovery once the cause is removed. */
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(sample_for(&f, 0, 50) >= 3u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_SYS_ERROR);
    unsigned flags = 0;
    for (int i = 0; i < 800; i++) { /* 8 s */
        (void)sample_for(&f, 0, 10);
        flags += eg_bno055_take_reset_seen(&f.s[0].drv) ? 1u : 0u;
    }
    assert_int_equal(flags, 1);
    assert_true(f.s[0].drv.reinit_count <= 10u); /* not the 200 of a retry every 40 ms */
    assert_true(f.s[0].drv.backoff_count >= 4u);
    assert_int_equal(f.s[0].drv.backoff_us, EG_BNO055_BACKOFF_MAX_US);
    assert_true(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_PERSISTENT_ERROR);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, EG_BNO055_BACKOFF_MAX_US + 100000u) != UINT32_MAX);
    assert_true(sample_for(&f, 0, 100) >= 5u);
    assert_int_equal(eg_bno055_health(&f.s[0].drv) & EG_BNO055_HEALTH_PERSISTENT_ERROR, 0);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
}

static void test_fault_unplug_replug(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, k_offsets);
    assert_true(sample_for(&f, 0, 100) >= 8u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_UNPLUG);
    assert_int_equal(sample_for(&f, 0, 3000), 0);
    assert_true(f.s[0].drv.backoff_count >= 2u);
    assert_true(f.s[0].drv.i2c_errors >= EG_BNO055_MAX_CONSECUTIVE_ERRORS);
    /* Replug: the chip boots for T_POR; the probe window covers it. */
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, 0x55), 0);
    uint32_t replug = f.vc.now;
    unsigned valid = 0;
    while (valid == 0u && (uint32_t)(f.vc.now - replug) < 4000000u) {
        valid = sample_for(&f, 0, 10);
    }
    assert_true(valid > 0u);
    assert_true(f.vc.now - replug >= EG_BNO055_T_POR_US);
    /* worst case: the replug lands just after a back-off started, at the cap */
    assert_true(f.vc.now - replug <= EG_BNO055_BACKOFF_MAX_US + EG_BNO055_T_POR_US + 100000u);
    assert_true(eg_bno055_take_reset_seen(&f.s[0].drv));
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_true(f.s[0].drv.reinit_count >= 1u);
}

static void test_fault_unplug_long_keeps_retrying(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 1, NULL);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_UNPLUG);
    (void)sample_for(&f, 0, 30000); /* 30 s: back-off capped, never stops trying */
    uint16_t rounds = f.s[0].drv.backoff_count;
    assert_true(rounds >= 8u);
    (void)sample_for(&f, 0, 10000);
    assert_true(f.s[0].drv.backoff_count > rounds);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    assert_true(sample_for(&f, 0, 5000) > 100u);
}

/* ---- two sensors ---- */

static void two_up(fx_t *f)
{
    fx_driver(f, 0, 1, k_offsets, false);
    fx_driver(f, 1, 1, NULL, false);
    for (int i = 0; i < 800; i++) {
        fx_tick(f, 2, 1000u);
    }
    assert_int_equal(f->s[0].drv.state, EG_BNO055_RUNNING);
    assert_int_equal(f->s[1].drv.state, EG_BNO055_RUNNING);
}

static void isolation_scenario(egsim_fault_t fault)
{
    fx_t f;
    fx_setup(&f, 0, 2, 30u);
    two_up(&f);
    uint32_t b_transfers = egsim_bno055_counters(&f.s[1].sim)->transfers;
    egsim_bno055_set_fault(&f.s[0].sim, fault);
    unsigned b_valid = 0;
    uint32_t worst_period = 0;
    for (int i = 0; i < 300; i++) {
        int16_t q[4];
        uint8_t cs;
        double truth[4];
        uint32_t t0 = f.vc.now;
        f.vc.now += 10000u;
        eg_bno055_poll(&f.s[0].drv, f.vc.now);
        eg_bno055_poll(&f.s[1].drv, f.vc.now);
        (void)eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs);
        if (eg_bno055_read_sample(&f.s[1].drv, f.vc.now, q, &cs)) {
            egsim_bno055_last_quat(&f.s[1].sim, truth);
            assert_quat_matches(q, truth);
            b_valid++;
        }
        if (f.vc.now - t0 > worst_period) {
            worst_period = f.vc.now - t0;
        }
    }
    assert_int_equal(b_valid, 300);
    assert_true(worst_period < 20000u); /* sensor 1 kept its 100 Hz (with slack) */
    assert_int_equal(f.s[1].drv.i2c_errors, 0);
    assert_int_equal(f.s[1].drv.reinit_count, 0);
    assert_false(f.s[1].drv.reset_seen);
    assert_int_equal(egsim_bno055_counters(&f.s[1].sim)->recovers, 0);
    assert_true(egsim_bno055_counters(&f.s[1].sim)->transfers > b_transfers);
    assert_int_equal(egsim_bno055_fault(&f.s[1].sim), EGSIM_FAULT_NONE);
    assert_true(f.s[0].drv.i2c_errors > 0u || f.s[0].drv.reset_seen);
}

static void test_isolation_stuck(void **state) { isolation_scenario(EGSIM_FAULT_STUCK); }
static void test_isolation_unplug(void **state) { isolation_scenario(EGSIM_FAULT_UNPLUG); }
static void test_isolation_nack(void **state) { isolation_scenario(EGSIM_FAULT_NACK); }
static void test_isolation_reset(void **state) { isolation_scenario(EGSIM_FAULT_RESET); }

static void test_isolation_zeros(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 2, 0);
    two_up(&f);
    assert_true(sample_for(&f, 0, 50) >= 4u); /* it delivered: zeros now mean fusion lost */
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_ZEROS);
    assert_int_equal(sample_for(&f, 1, 1000), 100);
    (void)sample_for(&f, 0, 300);
    assert_true(f.s[0].drv.reset_seen);
    assert_false(f.s[1].drv.reset_seen);
    assert_int_equal(f.s[1].drv.reinit_count, 0);
}

/* ---- clock wrap ---- */

static void test_wrap_during_init(void **state)
{
    fx_t f;
    uint32_t start = 0xFFFFFFFFu - 300000u; /* wraps 300 ms into T_POR */
    fx_setup(&f, start, 1, 10u);
    fx_driver(&f, 0, 1, k_offsets, false);
    while ((uint32_t)(f.vc.now - start) < EG_BNO055_T_POR_US - 1000u) {
        fx_tick(&f, 1, 1000u);
        assert_int_equal(f.s[0].drv.state, EG_BNO055_POWER_ON);
    }
    uint32_t t = run_until_state(&f, EG_BNO055_RUNNING, 100000u);
    assert_true(t != UINT32_MAX);
    assert_true(f.vc.now < start); /* wrapped */
    assert_int_equal(f.s[0].drv.i2c_errors, 0);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    int16_t q[4];
    uint8_t cs;
    double truth[4];
    f.vc.now += 20000u;
    assert_true(eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs));
    egsim_bno055_last_quat(&f.s[0].sim, truth);
    assert_quat_matches(q, truth);
}

static void test_wrap_during_mode_switch(void **state)
{
    /* T_POR ends 5 ms before the wrap, so the 19 ms CONFIG wait straddles it. */
    fx_t f;
    uint32_t start = (uint32_t)(0u - EG_BNO055_T_POR_US - 5000u);
    fx_setup(&f, start, 1, 0);
    fx_driver(&f, 0, 1, NULL, false);
    uint32_t t = run_until_state(&f, EG_BNO055_RUNNING, 800000u);
    assert_true(t >= EG_BNO055_T_POR_US + 26000u && t <= EG_BNO055_T_POR_US + 36000u);
}

static void test_wrap_during_backoff(void **state)
{
    fx_t f;
    uint32_t start = 0xFFFFFFFFu - 700000u;
    fx_setup(&f, start, 1, 0);
    fx_up(&f, 1, k_offsets);
    /* now some 20 ms before the wrap */
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NACK);
    int16_t q[4];
    uint8_t cs;
    for (unsigned i = 0; i < EG_BNO055_MAX_CONSECUTIVE_ERRORS; i++) {
        (void)eg_bno055_read_sample(&f.s[0].drv, f.vc.now, q, &cs);
    }
    assert_int_equal(f.s[0].drv.state, EG_BNO055_BACKOFF);
    uint32_t entered = f.vc.now;
    assert_true((uint32_t)(entered + EG_BNO055_BACKOFF_MIN_US) < entered); /* deadline wraps */
    uint32_t t = run_until_state(&f, EG_BNO055_PROBE, 200000u);
    assert_true(t >= EG_BNO055_BACKOFF_MIN_US && t <= EG_BNO055_BACKOFF_MIN_US + 1000u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_NONE);
    assert_true(run_until_state(&f, EG_BNO055_RUNNING, 200000u) != UINT32_MAX);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
}

static void test_wrap_zero_run_timing(void **state)
{
    fx_t f;
    uint32_t start = 0xFFFFFFFFu - 700000u;
    fx_setup(&f, start, 1, 0);
    fx_up(&f, 1, NULL);
    assert_true(sample_for(&f, 0, 50) >= 4u);
    egsim_bno055_set_fault(&f.s[0].sim, EGSIM_FAULT_ZEROS);
    (void)sample_for(&f, 0, 150); /* crosses the wrap */
    assert_true(f.s[0].drv.reset_seen);
}

/* ---- the idle time between writes (Table 4-8), kept by eg_i2c_gap ---- */

typedef struct {
    vclock_t *vc;
    uint32_t write_at[8];
    uint32_t write_end[8];
    unsigned writes, reads;
    uint32_t write_takes;
} rec_bus_t;

static int rec_write(void *ctx, uint8_t addr7, const uint8_t *data, size_t len)
{
    (void)addr7, (void)data, (void)len;
    rec_bus_t *r = ctx;
    if (r->writes < 8u) {
        r->write_at[r->writes] = r->vc->now;
        r->vc->now += r->write_takes;
        r->write_end[r->writes] = r->vc->now;
    }
    r->writes++;
    return EG_I2C_OK;
}

static int rec_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *out, size_t len)
{
    (void)addr7, (void)reg;
    rec_bus_t *r = ctx;
    memset(out, 0, len);
    r->reads++;
    return EG_I2C_OK;
}

/* Each write starts more than t_IDLE_wacc after the previous one returned (one tick more
 * than the gap, for a clock of 1 us resolution); so does a read right after a write (its
 * register address is a write phase); a read does not restart the idle time. */
static void test_gap_wrapper_spaces_writes(void **state)
{
    vclock_t vc = {1000u};
    eg_clock_t clock = {&vc, vclock_now};
    rec_bus_t r = {.vc = &vc, .write_takes = 50u};
    eg_i2c_gap_t g;
    eg_i2c_gap_init(&g, (eg_i2c_bus_t){&r, rec_write, rec_read, NULL}, &clock);
    g.wait_us = vclock_stall;
    g.wait_ctx = &vc;
    eg_i2c_bus_t bus = eg_i2c_gap_bus(&g);
    assert_null(bus.recover); /* none below: none above */
    uint8_t w[2] = {0x3D, 0x00};
    uint8_t b[4];
    assert_int_equal(bus.write(bus.ctx, 0x28, w, 2), EG_I2C_OK);
    assert_int_equal(r.write_at[0], 1000u); /* the first write does not wait */
    assert_int_equal(bus.write(bus.ctx, 0x28, w, 2), EG_I2C_OK);
    assert_int_equal(r.write_at[1] - r.write_end[0], EG_BNO055_T_IDLE_WACC_US + 1u);
    vc.now += 1u;
    assert_int_equal(bus.read(bus.ctx, 0x28, 0x00, b, 4), EG_I2C_OK);
    assert_int_equal(vc.now - r.write_end[1], EG_BNO055_T_IDLE_WACC_US + 1u);
    uint32_t t = vc.now;
    assert_int_equal(bus.read(bus.ctx, 0x28, 0x00, b, 4), EG_I2C_OK);
    assert_int_equal(vc.now, t); /* nothing to wait for any more */
    assert_int_equal(bus.write(bus.ctx, 0x28, w, 2), EG_I2C_OK);
    assert_int_equal(r.write_at[2], t); /* the read did not restart the idle time */
    vc.now += 100u;
    assert_int_equal(bus.write(bus.ctx, 0x28, w, 2), EG_I2C_OK);
    assert_int_equal(r.write_at[3] - r.write_end[2], 100u); /* long past: no wait */
    assert_int_equal(g.waits, 2);
    assert_int_equal(r.reads, 2);
}

/* Without a wait callback the wrapper spins on the clock; a clock that does not move
 * cannot hang the bus. */
static uint32_t ticking_now(void *ctx) { return ++((vclock_t *)ctx)->now; }

static void test_gap_wrapper_spins_on_the_clock_and_is_bounded(void **state)
{
    vclock_t vc = {0u};
    eg_clock_t clock = {&vc, ticking_now};
    rec_bus_t r = {.vc = &vc};
    eg_i2c_gap_t g;
    eg_i2c_gap_init(&g, (eg_i2c_bus_t){&r, rec_write, rec_read, NULL}, &clock);
    eg_i2c_bus_t bus = eg_i2c_gap_bus(&g);
    uint8_t w[2] = {0x3D, 0x00};
    assert_int_equal(bus.write(bus.ctx, 0x28, w, 2), EG_I2C_OK);
    const uint32_t end0 = g.last_write_us;
    assert_int_equal(bus.write(bus.ctx, 0x28, w, 2), EG_I2C_OK);
    assert_true(r.write_at[1] - end0 >= EG_BNO055_T_IDLE_WACC_US + 1u);
    eg_clock_t frozen = {&vc, vclock_now};
    g.clock = &frozen;
    assert_int_equal(bus.write(bus.ctx, 0x28, w, 2), EG_I2C_OK); /* returns: bounded */
    assert_int_equal(r.writes, 3);
}

/* Every write of a whole configuration (CONFIG, PWR_MODE, axis map, 22 offsets, NDOF) and
 * of an operation keeps the idle time, so the chip takes all of them... */
static void test_driver_writes_keep_the_idle_time(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    fx_up(&f, 0, k_offsets);
    assert_offsets_in_sim(&f.s[0].sim, k_offsets);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_AXIS_MAP_SIGN), 0x04);
    assert_true(eg_bno055_begin(&f.s[0].drv, EG_BNO055_OP_SET_PLACEMENT, NULL, 2));
    assert_int_equal(run_op(&f, NULL, NULL), EG_BNO055_OP_DONE);
    assert_int_equal(egsim_bno055_peek(&f.s[0].sim, 0, EG_BNO055_AXIS_MAP_SIGN), 0x06);
    assert_true(egsim_bno055_counters(&f.s[0].sim)->writes > 30u);
    assert_int_equal(egsim_bno055_counters(&f.s[0].sim)->writes_too_soon, 0);
    assert_true(f.s[0].gap.waits > 0u); /* back-to-back writes were there to space */
    assert_int_equal(f.s[0].drv.health & EG_BNO055_HEALTH_VERIFY_FAILED, 0);
}

/* ... while the same driver on a bus that does not keep it loses writes, and its
 * read-back sees it. */
static void test_driver_without_the_idle_time_loses_writes(void **state)
{
    fx_t f;
    fx_setup(&f, 0, 1, 0);
    f.s[0].bus = egsim_bno055_bus(&f.s[0].sim); /* the model's bus, unpaced */
    fx_driver(&f, 0, 0, k_offsets, false);
    (void)run_until_state(&f, EG_BNO055_RUNNING, 800000u);
    assert_true(egsim_bno055_counters(&f.s[0].sim)->writes_too_soon > 0u);
    assert_true((f.s[0].drv.health & EG_BNO055_HEALTH_VERIFY_FAILED) != 0u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_placement_table),
        cmocka_unit_test(test_init_no_transfer_before_tpor),
        cmocka_unit_test(test_init_reaches_running_within_budget),
        cmocka_unit_test(test_init_sets_ndof_pwr_page),
        cmocka_unit_test(test_init_external_crystal),
        cmocka_unit_test(test_init_remap_each_placement),
        cmocka_unit_test(test_init_bad_placement_uses_default),
        cmocka_unit_test(test_init_writes_offsets_in_config),
        cmocka_unit_test(test_init_without_offsets_leaves_defaults),
        cmocka_unit_test(test_probe_retries_until_chip_boots),
        cmocka_unit_test(test_probe_wrong_chip_id_backs_off),
        cmocka_unit_test(test_probe_window_expires_into_backoff),
        cmocka_unit_test(test_poll_off_does_nothing),
        cmocka_unit_test(test_sample_not_running_no_transfer),
        cmocka_unit_test(test_sample_zero_at_fusion_start_not_fault),
        cmocka_unit_test(test_samples_match_ground_truth),
        cmocka_unit_test(test_sample_remap_p0_constant),
        cmocka_unit_test(test_calib_stat_rises),
        cmocka_unit_test(test_status_read_fills_regs),
        cmocka_unit_test(test_op_write_offsets),
        cmocka_unit_test(test_gap_wrapper_spaces_writes),
        cmocka_unit_test(test_gap_wrapper_spins_on_the_clock_and_is_bounded),
        cmocka_unit_test(test_driver_writes_keep_the_idle_time),
        cmocka_unit_test(test_driver_without_the_idle_time_loses_writes),
        cmocka_unit_test(test_op_read_offsets_round_trip),
        cmocka_unit_test(test_op_read_offsets_defaults),
        cmocka_unit_test(test_op_no_samples_during_op),
        cmocka_unit_test(test_begin_rejects),
        cmocka_unit_test(test_op_set_placement),
        cmocka_unit_test(test_op_reset),
        cmocka_unit_test(test_op_fails_on_fault_midway),
        cmocka_unit_test(test_verify_sees_chip_not_in_ndof),
        cmocka_unit_test(test_verify_read_fails),
        cmocka_unit_test(test_op_reset_from_backoff),
        cmocka_unit_test(test_op_reset_goes_through_config),
        cmocka_unit_test(test_written_configuration_is_read_back),
        cmocka_unit_test(test_startup_within_a_second_of_the_chip_minimum),
        cmocka_unit_test(test_first_output_late_chip_is_awaited),
        cmocka_unit_test(test_verify_needs_fusion_running),
        cmocka_unit_test(test_clk_sel_waits_for_sys_clk_status),
        cmocka_unit_test(test_wedged_chip_reported_as_needing_power_cycle),
        cmocka_unit_test(test_op_reset_fails_if_chip_gone),
        cmocka_unit_test(test_fault_nack_detect_backoff_recover),
        cmocka_unit_test(test_fault_nack_backoff_doubles_and_caps),
        cmocka_unit_test(test_fault_stuck_times_out_and_recovers),
        cmocka_unit_test(test_fault_stuck_poll_bounded),
        cmocka_unit_test(test_fault_zeros_detected_and_reinit),
        cmocka_unit_test(test_fault_reset_detected_after_boot),
        cmocka_unit_test(test_fault_reset_detected_by_followup_read),
        cmocka_unit_test(test_status_detects_wrong_mode),
        cmocka_unit_test(test_status_detects_sys_error),
        cmocka_unit_test(test_persistent_sys_error_backs_off),
        cmocka_unit_test(test_fault_unplug_replug),
        cmocka_unit_test(test_fault_unplug_long_keeps_retrying),
        cmocka_unit_test(test_isolation_stuck),
        cmocka_unit_test(test_isolation_unplug),
        cmocka_unit_test(test_isolation_nack),
        cmocka_unit_test(test_isolation_reset),
        cmocka_unit_test(test_isolation_zeros),
        cmocka_unit_test(test_wrap_during_init),
        cmocka_unit_test(test_wrap_during_mode_switch),
        cmocka_unit_test(test_wrap_during_backoff),
        cmocka_unit_test(test_wrap_zero_run_timing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
