/*
 * eg_i2c_gap.c -- minimum idle time between write transfers (see eg_i2c_gap.h).
 */
#include "eg_i2c_gap.h"

static uint32_t now(const eg_i2c_gap_t *g) { return g->clock->now_us(g->clock->ctx); }

static void keep_gap(eg_i2c_gap_t *g)
{
    if (!g->wrote) {
        return;
    }
    const uint32_t until = g->last_write_us + g->gap_us + 1u; /* see the header: +1 tick */
    uint32_t t = now(g);
    if (eg_time_reached(t, until)) {
        return;
    }
    g->waits++;
    for (uint32_t spins = 0u; !eg_time_reached(t, until) && spins < EG_I2C_GAP_MAX_SPINS; spins++) {
        if (g->wait_us != NULL) {
            g->wait_us(g->wait_ctx, until - t);
        }
        t = now(g);
    }
}

static int gap_write(void *ctx, uint8_t addr7, const uint8_t *data, size_t len)
{
    eg_i2c_gap_t *g = ctx;
    keep_gap(g);
    int rc = g->inner.write(g->inner.ctx, addr7, data, len);
    /* Failed writes too: the bus saw a START and a STOP either way. */
    g->last_write_us = now(g);
    g->wrote = true;
    return rc;
}

static int gap_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *out, size_t len)
{
    eg_i2c_gap_t *g = ctx;
    keep_gap(g); /* its register address goes out in a write phase (ESP32: a write) */
    return g->inner.read(g->inner.ctx, addr7, reg, out, len);
}

static void gap_recover(void *ctx)
{
    eg_i2c_gap_t *g = ctx;
    if (g->inner.recover != NULL) {
        g->inner.recover(g->inner.ctx);
    }
}

void eg_i2c_gap_init(eg_i2c_gap_t *g, eg_i2c_bus_t inner, const eg_clock_t *clock)
{
    *g = (eg_i2c_gap_t){0};
    g->inner = inner;
    g->clock = clock;
    g->gap_us = EG_BNO055_T_IDLE_WACC_US;
}

eg_i2c_bus_t eg_i2c_gap_bus(eg_i2c_gap_t *g)
{
    eg_i2c_bus_t bus = {g, gap_write, gap_read, g->inner.recover != NULL ? gap_recover : NULL};
    return bus;
}
