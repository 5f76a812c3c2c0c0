/*
 * test_egsim.c -- the simulated BNO055 and its motion sources, on their own, talking
 * straight to the register model through its eg_i2c_bus_t.
 */
#define _POSIX_C_SOURCE 200809L /* mkstemp, fdopen, unlink */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "egsim_bno055.h"
#include "egsim_motion.h"

static const double k_pi = 3.14159265358979323846;

typedef struct {
    uint32_t now;
    uint32_t stalls;
    uint64_t stalled_us;
} vclock_t;

static uint32_t vclock_now(void *ctx) { return ((vclock_t *)ctx)->now; }
static void vclock_stall(void *ctx, uint32_t us)
{
    vclock_t *c = ctx;
    c->now += us;
    c->stalls++;
    c->stalled_us += us;
}

typedef struct {
    vclock_t vc;
    eg_clock_t clock;
    egsim_constant_motion_t cm;
    egsim_bno055_t sim;
    eg_i2c_bus_t bus;
} fx_t;

static void fx_setup(fx_t *f, uint32_t start, const double *q)
{
    memset(f, 0, sizeof(*f));
    f->vc.now = start;
    f->clock.ctx = &f->vc;
    f->clock.now_us = vclock_now;
    egsim_bno055_config_t cfg;
    egsim_bno055_config_defaults(&cfg);
    cfg.clock = &f->clock;
    cfg.motion = egsim_motion_constant(&f->cm, q);
    cfg.stall = vclock_stall;
    cfg.stall_ctx = &f->vc;
    egsim_bno055_init(&f->sim, &cfg);
    f->bus = egsim_bno055_bus(&f->sim);
}

static int rd(fx_t *f, uint8_t reg, uint8_t *out, size_t n) { return f->bus.read(f->bus.ctx, 0x28, reg, out, n); }
static uint8_t rd1(fx_t *f, uint8_t reg)
{
    uint8_t v = 0xEE;
    assert_int_equal(rd(f, reg, &v, 1), EG_I2C_OK);
    return v;
}
static int wr1(fx_t *f, uint8_t reg, uint8_t v)
{
    uint8_t b[2] = {reg, v};
    f->vc.now += EGSIM_BNO055_T_IDLE_WACC_US; /* Table 4-8: the idle time a port keeps */
    return f->bus.write(f->bus.ctx, 0x28, b, 2);
}

static void booted(fx_t *f) { f->vc.now += EGSIM_BNO055_T_POR_US; }

/* CONFIG -> NDOF and wait until fused output flows. */
static void to_ndof(fx_t *f)
{
    assert_int_equal(wr1(f, 0x3D, 0x0C), EG_I2C_OK);
    f->vc.now += EGSIM_BNO055_T_TO_OP_US + EGSIM_BNO055_FUSION_START_US;
}

static void read_quat(fx_t *f, int16_t q[4])
{
    uint8_t b[8];
    assert_int_equal(rd(f, 0x20, b, 8), EG_I2C_OK);
    for (int i = 0; i < 4; i++) {
        q[i] = (int16_t)(uint16_t)(b[2 * i] | (b[2 * i + 1] << 8));
    }
}

/* ---- register map ---- */

static void test_page0_reset_values(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    uint8_t id[8];
    assert_int_equal(rd(&f, 0x00, id, 8), EG_I2C_OK);
    assert_int_equal(id[0], 0xA0);
    assert_int_equal(id[1], 0xFB);
    assert_int_equal(id[2], 0x32);
    assert_int_equal(id[3], 0x0F);
    assert_int_equal(id[4] | (id[5] << 8), 0x0311);
    assert_int_equal(id[6], EGSIM_BNO055_BL_REV_ID);
    assert_int_equal(id[7], 0x00); /* PAGE_ID */
    assert_int_equal(rd1(&f, 0x36), 0x0F); /* ST_RESULT */
    assert_int_equal(rd1(&f, 0x39), 0x00); /* SYS_STATUS idle */
    assert_int_equal(rd1(&f, 0x3A), 0x00);
    assert_int_equal(rd1(&f, 0x3B), 0x80); /* UNIT_SEL */
    assert_int_equal(rd1(&f, 0x3D), 0x00); /* CONFIG */
    assert_int_equal(rd1(&f, 0x3E), 0x00);
    assert_int_equal(rd1(&f, 0x41), 0x24);
    assert_int_equal(rd1(&f, 0x42), 0x00);
    assert_int_equal(rd1(&f, 0x35), 0x00);
    uint8_t radius[4];
    assert_int_equal(rd(&f, 0x67, radius, 4), EG_I2C_OK);
    assert_int_equal(radius[0] | (radius[1] << 8), 1000);
    assert_int_equal(radius[2] | (radius[3] << 8), 480);
    int16_t q[4];
    read_quat(&f, q);
    assert_true(q[0] == 0 && q[1] == 0 && q[2] == 0 && q[3] == 0); /* CONFIG: zero */
}

static void test_page1_switch_and_reset_values(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x07, 1), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x07), 0x01);
    assert_int_equal(rd1(&f, 0x08), 0x0D); /* ACC_Config */
    assert_int_equal(rd1(&f, 0x09), 0x0B); /* MAG_Config */
    assert_int_equal(rd1(&f, 0x0A), 0x38); /* GYR_Config_0 */
    assert_int_equal(rd1(&f, 0x1F), 0x0A); /* GYR_AM_SET */
    assert_int_equal(rd1(&f, 0x00), 0x00); /* no CHIP_ID on page 1 */
    assert_int_equal(wr1(&f, 0x07, 0), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x00), 0xA0);
    assert_int_equal(wr1(&f, 0x07, 7), EG_I2C_OK); /* no such page: ignored */
    assert_int_equal(rd1(&f, 0x07), 0x00);
}

/* Boots the chip, then writes the 22 offset bytes from 0x55 in one transfer (w[0] is the
 * register address, w[1..22] the values written). */
static void boot_and_burst_write_offsets(fx_t *f, uint8_t w[1 + 22])
{
    booted(f);
    w[0] = 0x55;
    for (int i = 0; i < 22; i++) {
        w[1 + i] = (uint8_t)(i * 7 + 1);
    }
    assert_int_equal(f->bus.write(f->bus.ctx, 0x28, w, 1 + 22), EG_I2C_OK);
}

/* Section 4.6 documents auto-increment for reads only: by default a write transfer
 * stores its first byte and ignores the rest, so a driver relying on burst writes fails. */
static void test_burst_write_stores_first_byte_only(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    uint8_t w[1 + 22];
    boot_and_burst_write_offsets(&f, w);
    uint8_t r[22];
    const uint8_t reset_tail[4] = {0xE8, 0x03, 0xE0, 0x01}; /* ACC_RADIUS 1000, MAG_RADIUS 480 */
    assert_int_equal(rd(&f, 0x55, r, 22), EG_I2C_OK);
    assert_int_equal(r[0], w[1]);
    for (int i = 1; i < 18; i++) {
        assert_int_equal(r[i], 0);
    }
    assert_memory_equal(&r[18], reset_tail, 4);
    assert_int_equal(egsim_bno055_counters(&f.sim)->burst_bytes_ignored, 21);
    /* one byte is not a calibration: CALIB_STAT is not 0xFF in fusion */
    to_ndof(&f);
    assert_int_equal(rd1(&f, 0x35), 0x00);
}

static void test_auto_increment_write_read(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.burst_write = EGSIM_WRITE_AUTO_INCREMENT;
    uint8_t w[1 + 22];
    boot_and_burst_write_offsets(&f, w);
    uint8_t r[22];
    assert_int_equal(rd(&f, 0x55, r, 22), EG_I2C_OK);
    assert_memory_equal(r, w + 1, 22);
    assert_int_equal(egsim_bno055_counters(&f.sim)->offset_writes, 1);
    /* reads past 0x7F give zeros */
    uint8_t tail[4];
    assert_int_equal(rd(&f, 0x7E, tail, 4), EG_I2C_OK);
    assert_int_equal(tail[2], 0);
    assert_int_equal(tail[3], 0);
}

static void test_read_only_registers_ignore_writes(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x00, 0x12), EG_I2C_OK);
    assert_int_equal(wr1(&f, 0x36, 0x00), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x00), 0xA0);
    assert_int_equal(rd1(&f, 0x36), 0x0F);
    assert_int_equal(egsim_bno055_counters(&f.sim)->ignored_writes, 2);
}

static void test_config_write_rules(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    to_ndof(&f);
    uint32_t ign = egsim_bno055_counters(&f.sim)->ignored_writes;
    /* Not CONFIG: remap, offsets and UNIT_SEL ignored */
    assert_int_equal(wr1(&f, 0x41, 0x21), EG_I2C_OK);
    assert_int_equal(wr1(&f, 0x55, 0x33), EG_I2C_OK);
    assert_int_equal(wr1(&f, 0x3B, 0x00), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x41), 0x24);
    assert_int_equal(rd1(&f, 0x55), 0x00);
    assert_int_equal(rd1(&f, 0x3B), 0x80);
    assert_int_equal(egsim_bno055_counters(&f.sim)->ignored_writes, ign + 3);
    assert_int_equal(egsim_bno055_counters(&f.sim)->offset_writes, 0);
    /* ... but PAGE_ID and the page-1 interrupt registers are writable (3.3.1); PWR_MODE not */
    assert_int_equal(wr1(&f, 0x3E, 0x01), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x3E), 0x00);
    assert_int_equal(wr1(&f, 0x07, 1), EG_I2C_OK);
    assert_int_equal(wr1(&f, 0x10, 0x44), EG_I2C_OK); /* INT_EN */
    assert_int_equal(wr1(&f, 0x08, 0x00), EG_I2C_OK); /* ACC_Config: CONFIG only */
    assert_int_equal(rd1(&f, 0x10), 0x44);
    assert_int_equal(rd1(&f, 0x08), 0x0D);
    assert_int_equal(wr1(&f, 0x07, 0), EG_I2C_OK);
    /* Back in CONFIG (after 19 ms) the remap takes */
    assert_int_equal(wr1(&f, 0x3D, 0x00), EG_I2C_OK);
    f.vc.now += EGSIM_BNO055_T_TO_CONFIG_US - 1000u;
    assert_int_equal(wr1(&f, 0x41, 0x21), EG_I2C_OK); /* too early: still switching */
    assert_int_equal(rd1(&f, 0x41), 0x24);
    f.vc.now += 1000u;
    assert_int_equal(wr1(&f, 0x41, 0x21), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x41), 0x21);
}

static void test_invalid_axis_map_ignored(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x41, 0x00), EG_I2C_OK); /* all three from X: invalid */
    assert_int_equal(rd1(&f, 0x41), 0x24);
    assert_int_equal(wr1(&f, 0x41, 0x3F), EG_I2C_OK); /* 11 is not an axis */
    assert_int_equal(rd1(&f, 0x41), 0x24);
    assert_int_equal(wr1(&f, 0x41, 0x06), EG_I2C_OK); /* x=Z(10), y=Y(01), z=X(00) */
    assert_int_equal(rd1(&f, 0x41), 0x06);
}

/* ---- timing ---- */

static void test_power_on_nack_for_tpor(void **state)
{
    fx_t f;
    fx_setup(&f, 5000, NULL);
    uint8_t v;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    f.vc.now += EGSIM_BNO055_T_POR_US - 1u;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    assert_int_equal(egsim_bno055_mode(&f.sim), 0xFF);
    f.vc.now += 1u;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_OK);
    assert_int_equal(v, 0xA0);
    assert_int_equal(egsim_bno055_counters(&f.sim)->nacks, 2);
}

static void test_wrong_address_nacks(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    uint8_t v;
    assert_int_equal(f.bus.read(f.bus.ctx, 0x29, 0x00, &v, 1), EG_I2C_NACK);
    uint8_t w[2] = {0x3D, 0x0C};
    assert_int_equal(f.bus.write(f.bus.ctx, 0x29, w, 2), EG_I2C_NACK);
    assert_int_equal(egsim_bno055_mode(&f.sim), 0x00);
}

static void test_mode_switch_delays(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x3D, 0x0C), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x3D), 0x0C); /* register reads back at once */
    f.vc.now += EGSIM_BNO055_T_TO_OP_US - 1u;
    assert_int_equal(egsim_bno055_mode(&f.sim), 0x00);
    assert_int_equal(rd1(&f, 0x39), 0x00);
    f.vc.now += 1u;
    assert_int_equal(egsim_bno055_mode(&f.sim), 0x0C);
    assert_int_equal(rd1(&f, 0x39), 0x05); /* fusion running */
    int16_t q[4];
    read_quat(&f, q);
    assert_int_equal(q[0], 0); /* no fused output yet */
    f.vc.now += EGSIM_BNO055_FUSION_START_US;
    read_quat(&f, q);
    assert_int_equal(q[0], 16384);
    /* NDOF -> CONFIG takes 19 ms; output keeps flowing meanwhile */
    assert_int_equal(wr1(&f, 0x3D, 0x00), EG_I2C_OK);
    f.vc.now += EGSIM_BNO055_T_TO_CONFIG_US - 1u;
    assert_int_equal(egsim_bno055_mode(&f.sim), 0x0C);
    read_quat(&f, q);
    assert_int_equal(q[0], 16384);
    f.vc.now += 1u;
    assert_int_equal(egsim_bno055_mode(&f.sim), 0x00);
    read_quat(&f, q);
    assert_int_equal(q[0], 0);
    assert_int_equal(egsim_bno055_counters(&f.sim)->mode_writes, 2);
}

static void test_stretch_per_transfer(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.stretch_us = 120u;
    uint8_t v;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK); /* booting: no stretch */
    assert_int_equal(f.vc.stalls, 0);
    booted(&f);
    uint32_t t0 = f.vc.now;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_OK);
    assert_int_equal(wr1(&f, 0x3E, 0x00), EG_I2C_OK);
    assert_int_equal(f.vc.now - t0, 240u + EGSIM_BNO055_T_IDLE_WACC_US); /* + wr1's idle time */
    assert_int_equal(f.vc.stalls, 2);
}

static void test_no_stall_callback_is_fine(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.stall = NULL;
    f.sim.cfg.stretch_us = 500u;
    booted(&f);
    uint32_t t0 = f.vc.now;
    assert_int_equal(rd1(&f, 0x00), 0xA0);
    assert_int_equal(f.vc.now, t0);
}

/* ---- quaternion output ---- */

static void test_quat_constant_quantised(void **state)
{
    double q0[4] = {0.8, 0.2, -0.3, 0.1};
    fx_t f;
    fx_setup(&f, 0, q0);
    booted(&f);
    to_ndof(&f);
    int16_t q[4];
    double truth[4];
    read_quat(&f, q);
    egsim_bno055_last_quat(&f.sim, truth);
    double n = sqrt(0.64 + 0.04 + 0.09 + 0.01);
    for (int i = 0; i < 4; i++) {
        assert_true(fabs(truth[i] - q0[i] / n) < 1e-12);
        assert_int_equal(q[i], (int16_t)lround(q0[i] / n * 16384.0));
    }
    assert_int_equal(egsim_bno055_counters(&f.sim)->quat_reads, 1);
}

static void test_quat_last_is_zero_when_output_zero(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    int16_t q[4];
    double truth[4] = {9, 9, 9, 9};
    read_quat(&f, q);
    egsim_bno055_last_quat(&f.sim, truth);
    assert_true(truth[0] == 0.0 && truth[1] == 0.0 && truth[2] == 0.0 && truth[3] == 0.0);
}

static void test_quat_burst_not_covering_quat_does_not_latch(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    (void)rd1(&f, 0x35);
    uint8_t b[8];
    assert_int_equal(rd(&f, 0x1C, b, 8), EG_I2C_OK); /* covers 0x20..0x23 */
    assert_int_equal(egsim_bno055_counters(&f.sim)->quat_reads, 1);
    assert_int_equal(rd(&f, 0x28, b, 8), EG_I2C_OK);
    assert_int_equal(egsim_bno055_counters(&f.sim)->quat_reads, 1);
}

/* Placement P0..P7 from the datasheet, by its AXIS_MAP registers. */
static const uint8_t k_cfg[8] = {0x21, 0x24, 0x24, 0x21, 0x24, 0x21, 0x21, 0x24};
static const uint8_t k_sign[8] = {0x04, 0x00, 0x06, 0x02, 0x03, 0x01, 0x07, 0x05};

static void test_remap_matches_matrix_for_each_placement(void **state)
{
    /* For every placement: rotating an output-frame vector with the output quaternion
     * equals rotating M^T of it with the body quaternion (R_out = R M^T). */
    const double body[4] = {0.9, 0.1, 0.3, -0.2};
    for (int p = 0; p < 8; p++) {
        fx_t f;
        fx_setup(&f, 0, body);
        booted(&f);
        assert_int_equal(wr1(&f, 0x41, k_cfg[p]), EG_I2C_OK);
        assert_int_equal(wr1(&f, 0x42, k_sign[p]), EG_I2C_OK);
        to_ndof(&f);
        int16_t raw[4];
        double qo[4];
        double qb[4] = {body[0], body[1], body[2], body[3]};
        egsim_quat_normalize(qb);
        read_quat(&f, raw);
        egsim_bno055_last_quat(&f.sim, qo);
        double m[3][3] = {{0}};
        for (int i = 0; i < 3; i++) {
            int col = (k_cfg[p] >> (2 * i)) & 3;
            m[i][col] = ((k_sign[p] >> (2 - i)) & 1) ? -1.0 : 1.0;
        }
        for (int axis = 0; axis < 3; axis++) {
            double v[3] = {0, 0, 0};
            v[axis] = 1.0;
            double mt[3] = {m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
                            m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
                            m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2]};
            double a[3], b[3];
            egsim_quat_rotate(qo, v, a);
            egsim_quat_rotate(qb, mt, b);
            for (int k = 0; k < 3; k++) {
                assert_true(fabs(a[k] - b[k]) < 1e-9);
            }
        }
        for (int k = 0; k < 4; k++) {
            assert_true(fabs(raw[k] / 16384.0 - qo[k]) <= 0.5 / 16384.0 + 1e-12);
        }
    }
}

static void test_remap_left_handed_is_rotation(void **state)
{
    /* x=-X (sign 0x04) alone mirrors; the model negates Z to keep a rotation. */
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x42, 0x04), EG_I2C_OK);
    to_ndof(&f);
    double q[4];
    int16_t raw[4];
    read_quat(&f, raw);
    egsim_bno055_last_quat(&f.sim, q);
    /* diag(-1, 1, -1) = 180 degrees about y */
    assert_true(fabs(q[0]) < 1e-12 && fabs(fabs(q[2]) - 1.0) < 1e-12);
}

static void test_noise_seeded_and_deterministic(void **state)
{
    int16_t a[50][4], b[50][4], c[50][4];
    uint64_t seeds[3] = {42, 42, 43};
    int16_t (*out[3])[4] = {a, b, c};
    for (int run = 0; run < 3; run++) {
        fx_t f;
        fx_setup(&f, 0, NULL);
        f.sim.cfg.noise_std = 0.002;
        f.sim.rng = seeds[run];
        booted(&f);
        to_ndof(&f);
        for (int i = 0; i < 50; i++) {
            read_quat(&f, out[run][i]);
        }
    }
    assert_memory_equal(a, b, sizeof a);
    assert_memory_not_equal(a, c, sizeof a);
    /* roughly the right spread on x: std 0.002 = 32.8 LSB */
    double ss = 0;
    for (int i = 0; i < 50; i++) {
        ss += (double)a[i][1] * a[i][1];
    }
    double sd = sqrt(ss / 50.0);
    assert_true(sd > 15.0 && sd < 60.0);
}

static void test_noise_truth_is_noise_free(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.noise_std = 0.01;
    booted(&f);
    to_ndof(&f);
    int16_t q[4];
    double t[4];
    read_quat(&f, q);
    egsim_bno055_last_quat(&f.sim, t);
    assert_true(t[0] == 1.0 && t[1] == 0.0);
}

/* ---- calibration ---- */

static void test_calib_rises_over_time(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    to_ndof(&f);
    assert_int_equal(rd1(&f, 0x35), 0x00);
    f.vc.now += 500000u;
    assert_int_equal(rd1(&f, 0x35), 0x10); /* gyro 1 */
    f.vc.now += 500000u;
    assert_int_equal(rd1(&f, 0x35), 0x21); /* gyro 2, mag 1 */
    f.vc.now += 6000000u;
    assert_int_equal(rd1(&f, 0x35), 0xFF);
    /* calibration survives CONFIG and back, is lost on reset */
    assert_int_equal(wr1(&f, 0x3D, 0x00), EG_I2C_OK);
    f.vc.now += 20000u;
    to_ndof(&f);
    assert_int_equal(rd1(&f, 0x35), 0xFF);
    assert_int_equal(wr1(&f, 0x3D, 0x00), EG_I2C_OK);
    f.vc.now += 20000u;
    assert_int_equal(wr1(&f, 0x3F, 0x20), EG_I2C_OK);
    booted(&f);
    to_ndof(&f);
    assert_int_equal(rd1(&f, 0x35), 0x00);
}

static void test_calib_ff_with_offsets(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    for (uint8_t r = 0x55; r <= 0x6A; r++) {
        assert_int_equal(wr1(&f, r, 0x01), EG_I2C_OK);
        if (r < 0x6A) {
            assert_false(f.sim.offsets_loaded); /* all 22 bytes, or it is not a calibration */
        }
    }
    assert_int_equal(rd1(&f, 0x35), 0x00); /* CONFIG: not fusing */
    to_ndof(&f);
    assert_int_equal(rd1(&f, 0x35), 0xFF);
}

/* ---- SYS_TRIGGER ---- */

static void test_rst_sys_resets(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x41, 0x21), EG_I2C_OK);
    assert_int_equal(wr1(&f, 0x55, 0x77), EG_I2C_OK);
    to_ndof(&f);
    /* Section 3.3.1: outside CONFIG mode RST_SYS is silently ignored */
    assert_int_equal(wr1(&f, 0x3F, 0x20), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x00), 0xA0);
    assert_int_equal(egsim_bno055_counters(&f.sim)->resets_ignored, 1);
    assert_int_equal(egsim_bno055_counters(&f.sim)->resets, 1);
    assert_int_equal(wr1(&f, 0x3D, 0x00), EG_I2C_OK);
    f.vc.now += EGSIM_BNO055_T_TO_CONFIG_US;
    assert_int_equal(wr1(&f, 0x3F, 0x20), EG_I2C_OK);
    uint8_t v;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    booted(&f);
    assert_int_equal(rd1(&f, 0x41), 0x24);
    assert_int_equal(rd1(&f, 0x55), 0x00);
    assert_int_equal(rd1(&f, 0x3D), 0x00);
    assert_int_equal(egsim_bno055_counters(&f.sim)->resets, 2);
}

static void test_clk_sel_only_in_config(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    to_ndof(&f);
    assert_int_equal(wr1(&f, 0x3F, 0x80), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x3F), 0x00);
    assert_int_equal(wr1(&f, 0x3D, 0x00), EG_I2C_OK);
    f.vc.now += 19000u;
    assert_int_equal(wr1(&f, 0x3F, 0x80), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x3F), 0x80);
}

/* ---- faults ---- */

static void test_fault_nack(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    to_ndof(&f);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_NACK);
    assert_int_equal(egsim_bno055_fault(&f.sim), EGSIM_FAULT_NACK);
    uint8_t v;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    assert_int_equal(wr1(&f, 0x3D, 0x00), EG_I2C_NACK);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_NONE);
    assert_int_equal(rd1(&f, 0x3D), 0x0C); /* state kept */
    assert_int_equal(egsim_bno055_counters(&f.sim)->resets, 1);
}

static void test_fault_stuck(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.stuck_timeout_us = 4000u;
    booted(&f);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_STUCK);
    uint8_t v;
    uint32_t t0 = f.vc.now;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_TIMEOUT);
    assert_int_equal(f.vc.now - t0, 4000u);
    assert_int_equal(f.bus.read(f.bus.ctx, 0x29, 0x00, &v, 1), EG_I2C_TIMEOUT); /* whole bus */
    f.bus.recover(f.bus.ctx); /* does not help while stuck */
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_TIMEOUT);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_NONE);
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_TIMEOUT); /* still held until recovered */
    f.bus.recover(f.bus.ctx);
    assert_int_equal(rd1(&f, 0x00), 0xA0);
    assert_int_equal(egsim_bno055_counters(&f.sim)->timeouts, 4);
    assert_int_equal(egsim_bno055_counters(&f.sim)->recovers, 2);
}

static void test_fault_zeros(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    to_ndof(&f);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_ZEROS);
    int16_t q[4];
    read_quat(&f, q);
    assert_true(q[0] == 0 && q[1] == 0 && q[2] == 0 && q[3] == 0);
    assert_int_equal(rd1(&f, 0x3D), 0x0C);
    assert_int_equal(rd1(&f, 0x39), 0x05);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_NONE);
    read_quat(&f, q);
    assert_int_equal(q[0], 16384);
}

static void test_fault_reset_one_shot(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x55, 0x42), EG_I2C_OK);
    to_ndof(&f);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_RESET);
    assert_int_equal(egsim_bno055_fault(&f.sim), EGSIM_FAULT_NONE);
    uint8_t v;
    assert_int_equal(rd(&f, 0x3D, &v, 1), EG_I2C_NACK);
    booted(&f);
    assert_int_equal(rd1(&f, 0x3D), 0x00);
    assert_int_equal(rd1(&f, 0x55), 0x00);
    assert_int_equal(egsim_bno055_counters(&f.sim)->resets, 2);
}

static void test_fault_unplug_replug(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x55, 0x42), EG_I2C_OK);
    to_ndof(&f);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_UNPLUG);
    uint8_t v;
    f.vc.now += 5000000u;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    assert_int_equal(egsim_bno055_mode(&f.sim), 0xFF);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_NONE); /* replug */
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK); /* booting */
    booted(&f);
    assert_int_equal(rd1(&f, 0x00), 0xA0);
    assert_int_equal(rd1(&f, 0x55), 0x00);
    assert_int_equal(rd1(&f, 0x3D), 0x00);
    assert_int_equal(egsim_bno055_counters(&f.sim)->resets, 2);
}

static void test_fault_sys_error(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    to_ndof(&f);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_SYS_ERROR);
    assert_int_equal(rd1(&f, 0x39), 0x01);
    assert_int_equal(rd1(&f, 0x3A), 0x09);
    /* persists across mode switches and a reset: only removing its cause clears it */
    assert_int_equal(wr1(&f, 0x3D, 0x00), EG_I2C_OK);
    f.vc.now += 19000u;
    assert_int_equal(rd1(&f, 0x39), 0x01);
    assert_int_equal(wr1(&f, 0x3F, 0x20), EG_I2C_OK);
    booted(&f);
    to_ndof(&f);
    assert_int_equal(rd1(&f, 0x39), 0x01);
    assert_int_equal(rd1(&f, 0x3A), 0x09);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_NONE);
    assert_int_equal(rd1(&f, 0x39), 0x05);
    assert_int_equal(rd1(&f, 0x3A), 0x00);
}

static void test_fault_wedged_needs_power_cycle(void **state)
{
    fx_t f;
    uint8_t v;
    fx_setup(&f, 0, NULL);
    booted(&f);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_WEDGED);
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_NONE); /* clearing does not reach it */
    f.vc.now += 2000000u;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_UNPLUG);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_NONE); /* power cut and back: it boots */
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    booted(&f);
    assert_int_equal(rd1(&f, 0x00), 0xA0);
    egsim_bno055_set_fault(&f.sim, EGSIM_FAULT_WEDGED);
    egsim_bno055_power_cycle(&f.sim);
    booted(&f);
    assert_int_equal(rd1(&f, 0x00), 0xA0);
}

static void test_timings_are_parameters(void **state)
{
    fx_t f;
    uint8_t v;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.t_por_us = 700000u;
    f.sim.cfg.fusion_start_us = 900000u;
    egsim_bno055_power_cycle(&f.sim);
    f.vc.now += 699999u;
    assert_int_equal(rd(&f, 0x00, &v, 1), EG_I2C_NACK);
    f.vc.now += 1u;
    assert_int_equal(rd1(&f, 0x00), 0xA0);
    assert_int_equal(wr1(&f, 0x3D, 0x0C), EG_I2C_OK);
    f.vc.now += 7000u + 899999u;
    int16_t q[4];
    read_quat(&f, q);
    assert_int_equal(q[0], 0);
    assert_int_equal(rd1(&f, 0x39), 0x05); /* fusion runs, output not there yet */
    f.vc.now += 1u;
    read_quat(&f, q);
    assert_int_not_equal(q[0], 0);
}

static void test_draw_timing_within_ranges_and_seeded(void **state)
{
    egsim_bno055_config_t a, b;
    unsigned late = 0;
    for (uint64_t seed = 0; seed < 200u; seed++) {
        egsim_bno055_config_defaults(&a);
        egsim_bno055_config_defaults(&b);
        a.stretch_us = b.stretch_us = 50u;
        egsim_bno055_draw_timing(&a, seed);
        egsim_bno055_draw_timing(&b, seed);
        assert_memory_equal(&a, &b, sizeof a);
        assert_in_range(a.t_por_us, EGSIM_BNO055_T_POR_MIN_US, EGSIM_BNO055_T_POR_MAX_US);
        assert_in_range(a.fusion_start_us, EGSIM_BNO055_FUSION_START_MIN_US, EGSIM_BNO055_FUSION_START_MAX_US);
        assert_in_range(a.stretch_max_us, 50u, 50u + EGSIM_BNO055_STRETCH_MAX_US);
        late += a.fusion_start_us > 600000u; /* beyond Bosch's 600 ms: must happen */
    }
    assert_true(late > 40u);
}

static void test_stretch_drawn_up_to_max(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.stretch_us = 10u;
    f.sim.cfg.stretch_max_us = 300u;
    booted(&f);
    uint32_t lo = UINT32_MAX, hi = 0;
    for (int i = 0; i < 200; i++) {
        uint32_t t0 = f.vc.now;
        (void)rd1(&f, 0x00);
        uint32_t d = f.vc.now - t0;
        lo = d < lo ? d : lo;
        hi = d > hi ? d : hi;
    }
    assert_in_range(lo, 10u, 40u);
    assert_in_range(hi, 270u, 300u);
}

static void test_clk_sel_busy_after_change(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(rd1(&f, 0x38), 0x00);
    assert_int_equal(wr1(&f, 0x3F, 0x80), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x38), 0x01); /* in configuration state */
    assert_int_equal(wr1(&f, 0x3F, 0x00), EG_I2C_OK); /* ignored meanwhile */
    assert_int_equal(rd1(&f, 0x3F), 0x80);
    f.vc.now += EGSIM_BNO055_CLK_CONFIG_US;
    assert_int_equal(rd1(&f, 0x38), 0x00);
}

static void test_two_sims_independent(void **state)
{
    fx_t a, b;
    fx_setup(&a, 0, NULL);
    fx_setup(&b, 0, NULL);
    booted(&a);
    booted(&b);
    egsim_bno055_set_fault(&a.sim, EGSIM_FAULT_UNPLUG);
    assert_int_equal(rd1(&b, 0x00), 0xA0);
    assert_int_equal(egsim_bno055_fault(&b.sim), EGSIM_FAULT_NONE);
}

/* ---- time ---- */

typedef struct {
    uint64_t last_t;
    unsigned calls;
} spy_motion_t;

static void spy_orientation(void *ctx, uint64_t t_us, double q[4])
{
    spy_motion_t *s = ctx;
    s->last_t = t_us;
    s->calls++;
    q[0] = 1.0;
    q[1] = q[2] = q[3] = 0.0;
}

static void test_time_extends_across_wrap(void **state)
{
    fx_t f;
    spy_motion_t spy = {0, 0};
    fx_setup(&f, 0xFFFFFFFFu - 100000u, NULL);
    f.sim.cfg.motion.ctx = &spy;
    f.sim.cfg.motion.orientation = spy_orientation;
    booted(&f); /* wraps */
    to_ndof(&f);
    int16_t q[4];
    read_quat(&f, q);
    uint64_t expect = (uint64_t)0xFFFFFFFFu - 100000u + EGSIM_BNO055_T_POR_US + EGSIM_BNO055_T_IDLE_WACC_US +
                      EGSIM_BNO055_T_TO_OP_US + EGSIM_BNO055_FUSION_START_US;
    assert_int_equal(spy.last_t, expect);
    assert_true(spy.last_t > 0xFFFFFFFFull);
    f.vc.now += 1000u;
    read_quat(&f, q);
    assert_int_equal(spy.last_t, expect + 1000u);
}

/* ---- motion ---- */

static double qnorm(const double q[4]) { return sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]); }
static double qdist(const double a[4], const double b[4])
{
    double d = fabs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]);
    return 2.0 * acos(d > 1.0 ? 1.0 : d); /* rotation angle between them */
}

static void test_builtin_motion(void **state)
{
    egsim_builtin_motion_t m0, m1;
    egsim_builtin_motion_defaults(&m0, 0);
    egsim_builtin_motion_defaults(&m1, 1);
    egsim_motion_t a = egsim_motion_builtin(&m0);
    egsim_motion_t b = egsim_motion_builtin(&m1);
    double qa[4], qb[4], qa2[4], prev[4];
    double maxdiff = 0.0;
    a.orientation(a.ctx, 0, prev);
    for (uint64_t t = 10000; t <= 20000000; t += 10000) {
        a.orientation(a.ctx, t, qa);
        b.orientation(b.ctx, t, qb);
        assert_true(fabs(qnorm(qa) - 1.0) < 1e-12);
        assert_true(fabs(qnorm(qb) - 1.0) < 1e-12);
        assert_true(qdist(prev, qa) < 0.02); /* smooth: < ~1.2 degrees per 10 ms */
        double d = qdist(qa, qb);
        maxdiff = d > maxdiff ? d : maxdiff;
        memcpy(prev, qa, sizeof prev);
    }
    assert_true(maxdiff > 0.3); /* the two sensors differ */
    a.orientation(a.ctx, 1234567, qa);
    a.orientation(a.ctx, 1234567, qa2);
    assert_memory_equal(qa, qa2, sizeof qa); /* deterministic */
}

static void test_constant_motion_normalises(void **state)
{
    egsim_constant_motion_t c;
    double in[4] = {2.0, 0.0, 0.0, 0.0};
    egsim_motion_t m = egsim_motion_constant(&c, in);
    double q[4];
    m.orientation(m.ctx, 99, q);
    assert_true(q[0] == 1.0 && q[1] == 0.0);
    double zero[4] = {0, 0, 0, 0};
    m = egsim_motion_constant(&c, zero);
    m.orientation(m.ctx, 99, q);
    assert_true(q[0] == 1.0);
}

static void test_slerp_midpoint(void **state)
{
    double a[4] = {1, 0, 0, 0};
    double b[4] = {0, 0, 0, 1}; /* 180 about z */
    double q[4];
    egsim_quat_slerp(a, b, 0.5, q);
    assert_true(fabs(q[0] - sqrt(0.5)) < 1e-12 && fabs(q[3] - sqrt(0.5)) < 1e-12);
    double nb[4] = {-1, 0, 0, 0}; /* same rotation as a: shortest path stays put */
    egsim_quat_slerp(a, nb, 0.5, q);
    assert_true(fabs(fabs(q[0]) - 1.0) < 1e-12);
}

static const char k_good[] =
    "# t w x y z\n"
    "\n"
    "0.0  1 0 0 0\n"
    "1.0\t0.7071067811865476 0 0 0.7071067811865476   # 90 deg about z\n"
    "   2.0 0 0 0 1\r\n"
    "3 1 0 0 0";

static void test_file_parse_good(void **state)
{
    egsim_file_motion_t fm;
    egsim_motion_error_t err;
    assert_int_equal(egsim_file_motion_parse(&fm, k_good, strlen(k_good), EGSIM_MOTION_HOLD, &err), 0);
    assert_int_equal(fm.count, 4);
    assert_true(fm.rows[2].t_s == 2.0);
    double q[4];
    egsim_file_motion_eval(&fm, 0.5, q); /* 45 deg about z */
    assert_true(fabs(q[0] - cos(k_pi / 8)) < 1e-9 && fabs(q[3] - sin(k_pi / 8)) < 1e-9);
    egsim_file_motion_eval(&fm, -1.0, q);
    assert_true(q[0] == 1.0);
    egsim_file_motion_eval(&fm, 10.0, q); /* hold last */
    assert_true(q[0] == 1.0);
    egsim_motion_t m = egsim_motion_file(&fm);
    m.orientation(m.ctx, 1000000u, q);
    assert_true(fabs(q[3] - sqrt(0.5)) < 1e-9);
    egsim_file_motion_free(&fm);
    assert_null(fm.rows);
}

static void test_file_parse_loop(void **state)
{
    egsim_file_motion_t fm;
    assert_int_equal(egsim_file_motion_parse(&fm, k_good, strlen(k_good), EGSIM_MOTION_LOOP, NULL), 0);
    double q[4], r[4];
    egsim_file_motion_eval(&fm, 3.5, q);
    egsim_file_motion_eval(&fm, 0.5, r);
    for (int i = 0; i < 4; i++) {
        assert_true(fabs(q[i] - r[i]) < 1e-9);
    }
    egsim_file_motion_free(&fm);
}

static void test_file_parse_normalises_and_single_row(void **state)
{
    const char *t = "5 1.05 0 0 0\n";
    egsim_file_motion_t fm;
    assert_int_equal(egsim_file_motion_parse(&fm, t, strlen(t), EGSIM_MOTION_LOOP, NULL), 0);
    double q[4];
    egsim_file_motion_eval(&fm, 100.0, q);
    assert_true(fabs(q[0] - 1.0) < 1e-12);
    egsim_file_motion_free(&fm);
}

static void expect_bad(const char *text, size_t line, const char *needle)
{
    egsim_file_motion_t fm;
    egsim_motion_error_t err;
    assert_int_equal(egsim_file_motion_parse(&fm, text, strlen(text), EGSIM_MOTION_HOLD, &err), -1);
    assert_int_equal(err.line, line);
    if (strstr(err.msg, needle) == NULL) {
        fail_msg("error '%s' does not mention '%s'", err.msg, needle);
    }
    assert_int_equal(fm.count, 0);
    assert_null(fm.rows);
    egsim_file_motion_free(&fm);
}

static void test_file_parse_bad(void **state)
{
    expect_bad("", 0, "no orientation rows");
    expect_bad("# only a comment\n\n", 0, "no orientation rows");
    expect_bad("0 1 0 0 0\n1 1 0 0\n", 2, "4 fields");
    expect_bad("0 1 0 0 0 7\n", 1, "too many fields");
    expect_bad("0 1 0 0 0\n0 1 0 0 0\n", 2, "not increasing");
    expect_bad("1 1 0 0 0\n0.5 1 0 0 0\n", 2, "not increasing");
    expect_bad("0 1 0 x 0\n", 1, "y is not a number");
    expect_bad("0 1 0 0 0z\n", 1, "z is not a number");
    expect_bad("abc 1 0 0 0\n", 1, "time is not a number");
    expect_bad("0 nan 0 0 0\n", 1, "w is not a finite");
    expect_bad("inf 1 0 0 0\n", 1, "time is not a finite");
    expect_bad("0 1e999 0 0 0\n", 1, "not a finite");
    expect_bad("0 0 0 0 0\n", 1, "norm");
    expect_bad("0 2 0 0 0\n", 1, "norm");
    expect_bad("-1 1 0 0 0\n", 1, "negative time");
    expect_bad("\n\n\n0 1 0 0\n", 4, "line 4");
    char longline[400];
    memset(longline, ' ', sizeof longline);
    memcpy(longline + 300, "0 1 0 0 0", 9);
    longline[sizeof longline - 1] = '\0';
    expect_bad(longline, 1, "longer than");
}

static void test_file_parse_embedded_nul(void **state)
{
    const char t[] = "0 1 0 0 0\n1 1\0 0 0 0\n";
    egsim_file_motion_t fm;
    egsim_motion_error_t err;
    assert_int_equal(egsim_file_motion_parse(&fm, t, sizeof t - 1, EGSIM_MOTION_HOLD, &err), -1);
    assert_int_equal(err.line, 2);
    egsim_file_motion_free(&fm);
}

static void test_file_parse_not_nul_terminated(void **state)
{
    /* The buffer ends right after a digit: the parser must not read past `len`. */
    char *buf = malloc(9);
    assert_non_null(buf);
    memcpy(buf, "0 1 0 0 0", 9);
    egsim_file_motion_t fm;
    assert_int_equal(egsim_file_motion_parse(&fm, buf, 9, EGSIM_MOTION_HOLD, NULL), 0);
    assert_int_equal(fm.count, 1);
    egsim_file_motion_free(&fm);
    free(buf);
}

static void test_file_parse_random_input_never_crashes(void **state)
{
    static const char alphabet[] = "0123456789 .-+eE#\n\r\tnaix\0";
    uint64_t s = 12345;
    char buf[300];
    unsigned ok = 0;
    for (int iter = 0; iter < 3000; iter++) {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        size_t n = (size_t)(s >> 33) % sizeof buf;
        for (size_t i = 0; i < n; i++) {
            s = s * 6364136223846793005ull + 1442695040888963407ull;
            buf[i] = alphabet[(s >> 33) % (sizeof alphabet - 1)];
        }
        egsim_file_motion_t fm;
        egsim_motion_error_t err;
        int rc = egsim_file_motion_parse(&fm, buf, n, EGSIM_MOTION_LOOP, &err);
        if (rc == 0) {
            double q[4];
            egsim_file_motion_eval(&fm, 1.5, q);
            assert_true(fabs(qnorm(q) - 1.0) < 1e-9);
            ok++;
        } else {
            assert_true(strlen(err.msg) > 0u);
        }
        egsim_file_motion_free(&fm);
    }
    (void)ok;
}

static void test_file_load(void **state)
{
    char path[] = "/tmp/egsim_motion_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *fp = fdopen(fd, "w");
    assert_non_null(fp);
    /* enough rows to exercise the growth of the row array and the read buffer */
    for (int i = 0; i < 2000; i++) {
        double a = 0.001 * i;
        fprintf(fp, "%.3f %.17g 0 0 %.17g\n", 0.01 * i, cos(a / 2), sin(a / 2));
    }
    fclose(fp);
    egsim_file_motion_t fm;
    egsim_motion_error_t err;
    assert_int_equal(egsim_file_motion_load(&fm, path, EGSIM_MOTION_HOLD, &err), 0);
    assert_int_equal(fm.count, 2000);
    double q[4];
    egsim_file_motion_eval(&fm, 10.005, q); /* between rows 1000 and 1001 */
    assert_true(fabs(q[3] - sin(0.0010005 * 1000 / 2)) < 1e-6);
    egsim_file_motion_free(&fm);
    unlink(path);
    assert_int_equal(egsim_file_motion_load(&fm, path, EGSIM_MOTION_HOLD, &err), -1);
    assert_int_equal(err.line, 0);
    assert_non_null(strstr(err.msg, "cannot open"));
    egsim_file_motion_free(&fm);
}

static void test_file_motion_drives_sim(void **state)
{
    const char *t = "0 1 0 0 0\n1 0 1 0 0\n";
    egsim_file_motion_t fm;
    assert_int_equal(egsim_file_motion_parse(&fm, t, strlen(t), EGSIM_MOTION_HOLD, NULL), 0);
    fx_t f;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.motion = egsim_motion_file(&fm);
    booted(&f);
    to_ndof(&f);
    int16_t q[4];
    read_quat(&f, q); /* t = 0.667 s: between the rows */
    assert_true(q[0] > 0 && q[1] > q[0]);
    f.vc.now += 1000000u;
    read_quat(&f, q);
    assert_int_equal(q[1], 16384); /* past the last row: hold 180 deg about x */
    egsim_file_motion_free(&fm);
}

/* ---- idle time between write accesses (section 4.6, Table 4-8) ---- */

/* A write sent without wr1's idle time. */
static int wr_now(fx_t *f, uint8_t reg, uint8_t v)
{
    uint8_t b[2] = {reg, v};
    return f->bus.write(f->bus.ctx, 0x28, b, 2);
}

/* t_IDLE_wacc_nm = 2 us: a write 1 us after the previous one is ACKed and lost, one 2 us
 * after it is stored; a read in between does not restart the idle time. */
static void test_write_sooner_than_idle_time_is_lost(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr_now(&f, 0x41, 0x21), EG_I2C_OK); /* AXIS_MAP_CONFIG, CONFIG mode */
    f.vc.now += EGSIM_BNO055_T_IDLE_WACC_US - 1u;
    assert_int_equal(wr_now(&f, 0x42, 0x04), EG_I2C_OK); /* too soon: ACKed ... */
    assert_int_equal(rd1(&f, 0x42), 0x00);              /* ... and lost */
    assert_int_equal(egsim_bno055_counters(&f.sim)->writes_too_soon, 1);
    f.vc.now += 1u; /* 1 us after the lost write, but a write it was */
    assert_int_equal(wr_now(&f, 0x42, 0x04), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x42), 0x00);
    assert_int_equal(egsim_bno055_counters(&f.sim)->writes_too_soon, 2);
    f.vc.now += EGSIM_BNO055_T_IDLE_WACC_US;
    assert_int_equal(wr_now(&f, 0x42, 0x04), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x42), 0x04);
    assert_int_equal(rd1(&f, 0x41), 0x21);
    assert_int_equal(egsim_bno055_counters(&f.sim)->writes_too_soon, 2);
}

/* The other reading of the datasheet, as an option: the early write is not acknowledged. */
static void test_write_sooner_than_idle_time_nack_option(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    f.sim.cfg.write_gap = EGSIM_GAP_NACK;
    booted(&f);
    assert_int_equal(wr_now(&f, 0x41, 0x21), EG_I2C_OK);
    assert_int_equal(wr_now(&f, 0x42, 0x04), EG_I2C_NACK);
    assert_int_equal(rd1(&f, 0x42), 0x00);
    f.vc.now += EGSIM_BNO055_T_IDLE_WACC_US;
    assert_int_equal(wr_now(&f, 0x42, 0x04), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x42), 0x04);
}

/* t_IDLE_wacc_sum = 450 us while PWR_MODE is suspend (2) or low power (1). */
static void test_idle_time_in_suspend_mode_is_450us(void **state)
{
    fx_t f;
    fx_setup(&f, 0, NULL);
    booted(&f);
    assert_int_equal(wr1(&f, 0x3E, 0x02), EG_I2C_OK); /* PWR_MODE = suspend */
    f.vc.now += 100u;
    assert_int_equal(wr_now(&f, 0x41, 0x21), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x41), 0x24); /* lost: reset value */
    f.vc.now += EGSIM_BNO055_T_IDLE_WACC_SUSPEND_US;
    assert_int_equal(wr_now(&f, 0x3E, 0x00), EG_I2C_OK); /* back to normal */
    f.vc.now += EGSIM_BNO055_T_IDLE_WACC_US;
    assert_int_equal(wr_now(&f, 0x41, 0x21), EG_I2C_OK);
    assert_int_equal(rd1(&f, 0x41), 0x21);
    assert_int_equal(egsim_bno055_counters(&f.sim)->writes_too_soon, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_page0_reset_values),
        cmocka_unit_test(test_page1_switch_and_reset_values),
        cmocka_unit_test(test_burst_write_stores_first_byte_only),
        cmocka_unit_test(test_write_sooner_than_idle_time_is_lost),
        cmocka_unit_test(test_write_sooner_than_idle_time_nack_option),
        cmocka_unit_test(test_idle_time_in_suspend_mode_is_450us),
        cmocka_unit_test(test_auto_increment_write_read),
        cmocka_unit_test(test_read_only_registers_ignore_writes),
        cmocka_unit_test(test_config_write_rules),
        cmocka_unit_test(test_invalid_axis_map_ignored),
        cmocka_unit_test(test_power_on_nack_for_tpor),
        cmocka_unit_test(test_wrong_address_nacks),
        cmocka_unit_test(test_mode_switch_delays),
        cmocka_unit_test(test_stretch_per_transfer),
        cmocka_unit_test(test_no_stall_callback_is_fine),
        cmocka_unit_test(test_quat_constant_quantised),
        cmocka_unit_test(test_quat_last_is_zero_when_output_zero),
        cmocka_unit_test(test_quat_burst_not_covering_quat_does_not_latch),
        cmocka_unit_test(test_remap_matches_matrix_for_each_placement),
        cmocka_unit_test(test_remap_left_handed_is_rotation),
        cmocka_unit_test(test_noise_seeded_and_deterministic),
        cmocka_unit_test(test_noise_truth_is_noise_free),
        cmocka_unit_test(test_calib_rises_over_time),
        cmocka_unit_test(test_calib_ff_with_offsets),
        cmocka_unit_test(test_rst_sys_resets),
        cmocka_unit_test(test_clk_sel_only_in_config),
        cmocka_unit_test(test_fault_nack),
        cmocka_unit_test(test_fault_stuck),
        cmocka_unit_test(test_fault_zeros),
        cmocka_unit_test(test_fault_reset_one_shot),
        cmocka_unit_test(test_fault_unplug_replug),
        cmocka_unit_test(test_fault_sys_error),
        cmocka_unit_test(test_fault_wedged_needs_power_cycle),
        cmocka_unit_test(test_timings_are_parameters),
        cmocka_unit_test(test_draw_timing_within_ranges_and_seeded),
        cmocka_unit_test(test_stretch_drawn_up_to_max),
        cmocka_unit_test(test_clk_sel_busy_after_change),
        cmocka_unit_test(test_two_sims_independent),
        cmocka_unit_test(test_time_extends_across_wrap),
        cmocka_unit_test(test_builtin_motion),
        cmocka_unit_test(test_constant_motion_normalises),
        cmocka_unit_test(test_slerp_midpoint),
        cmocka_unit_test(test_file_parse_good),
        cmocka_unit_test(test_file_parse_loop),
        cmocka_unit_test(test_file_parse_normalises_and_single_row),
        cmocka_unit_test(test_file_parse_bad),
        cmocka_unit_test(test_file_parse_embedded_nul),
        cmocka_unit_test(test_file_parse_not_nul_terminated),
        cmocka_unit_test(test_file_parse_random_input_never_crashes),
        cmocka_unit_test(test_file_load),
        cmocka_unit_test(test_file_motion_drives_sim),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
