/*
 * eg_i2c_gap.h -- keeps the BNO055's minimum idle time between two write transfers on one
 * bus, for every port (it wraps the port's eg_i2c_bus_t).
 *
 * BST-BNO055-DS000-14 rev. 1.4, section 4.6, Table 4-8 (I2C timings):
 *   t_IDLE_wacc_nm  "Idle time between write accesses, normal mode, standby mode,
 *                    low-power mode 2"  min 2 us;
 *   t_IDLE_wacc_sum "... suspend mode, low-power mode 1"  min 450 us.
 * The driver keeps the chip in normal power mode (it writes PWR_MODE = normal in CONFIG),
 * so the 2 us one is what it needs. A controller's own STOP -> START time (t_BUF, 1.3 us)
 * is shorter, so back-to-back writes from a fast MCU can break it.
 *
 * The gap is measured on the port's microsecond clock from the return of the previous
 * write (its STOP sent) to the start of the next transfer: a read in between counts
 * towards it, and a read right after a write waits too, because its register address
 * goes out in a write phase first (the ESP32 port sends it as a write of its own).
 * On a clock of 1 us resolution two readings `gap` ticks apart may be only gap - 1 us
 * apart in truth, so the wrapper waits for gap + 1 ticks.
 */
#ifndef EG_I2C_GAP_H
#define EG_I2C_GAP_H

#include "eg_port.h"

#ifdef __cplusplus
extern "C" {
#endif

#define EG_BNO055_T_IDLE_WACC_US 2u /* Table 4-8, t_IDLE_wacc_nm */
/* Spins on the clock before a write is sent anyway: a clock that does not advance must
 * not hang the bus (at any MCU speed this is far beyond 3 us of a working clock). */
#define EG_I2C_GAP_MAX_SPINS 100000u

typedef struct eg_i2c_gap {
    eg_i2c_bus_t inner;       /* the port's bus */
    const eg_clock_t *clock;  /* the port's microsecond clock */
    /* Optional: spends `us` (a virtual clock in tests, a delay on a board). NULL: the
     * wrapper spins on `clock`. */
    void (*wait_us)(void *ctx, uint32_t us);
    void *wait_ctx;
    uint32_t gap_us;          /* EG_BNO055_T_IDLE_WACC_US */
    uint32_t last_write_us;   /* when the previous write returned */
    bool wrote;               /* there was a previous write */
    uint32_t waits;           /* writes that had to wait for the gap */
} eg_i2c_gap_t;

/* Wrap `inner` (copied) with a gap of EG_BNO055_T_IDLE_WACC_US; set g->wait_us after this
 * to spend time another way. */
void eg_i2c_gap_init(eg_i2c_gap_t *g, eg_i2c_bus_t inner, const eg_clock_t *clock);
/* The bus the driver uses; ctx is `g`, which must outlive it. */
eg_i2c_bus_t eg_i2c_gap_bus(eg_i2c_gap_t *g);

#ifdef __cplusplus
}
#endif
#endif /* EG_I2C_GAP_H */
