/*
 * bno055_timing.c -- how long the driver takes against the BNO055 model over the model's
 * timing ranges, on a virtual clock (no wall time: the figures do not depend on the
 * machine's load). For each seed, one chip is drawn (egsim_bno055_draw_timing) and:
 *
 *   power-on -> first valid sample, with the saved offsets written and read back;
 *   RESET_SENSOR (through CONFIG) -> first valid sample with the offsets back.
 *
 * Each is also given minus the chip's own minimum (what no driver can beat: for power-on
 * T_POR + CONFIG->NDOF + first fused output; for the reset the same plus the switch to
 * CONFIG that RST_SYS needs), the driver's overhead. The driver polls every 1 ms and
 * samples every 10 ms, as the glove does.
 *
 * Usage: bno055-timing [N_SEEDS]   (prints one JSON object)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "eg_bno055.h"
#include "egsim_bno055.h"
#include "eg_i2c_gap.h"

typedef struct {
    uint32_t now;
} vclock_t;

static uint32_t vnow(void *ctx) { return ((vclock_t *)ctx)->now; }
static void vstall(void *ctx, uint32_t us) { ((vclock_t *)ctx)->now += us; }

static const uint8_t k_offsets[EG_BNO055_OFFSETS_LEN] = {
    0x01, 0x02, 0xFD, 0xFF, 0x10, 0x00, 0x40, 0x01, 0x20, 0xFF, 0x05,
    0x00, 0xFE, 0xFF, 0x01, 0x00, 0x00, 0x00, 0xE8, 0x03, 0xE1, 0x01,
};

static bool offsets_back(const egsim_bno055_t *sim)
{
    for (unsigned i = 0; i < EG_BNO055_OFFSETS_LEN; i++) {
        if (egsim_bno055_peek(sim, 0, (uint8_t)(EG_BNO055_ACC_OFFSET_X_LSB + i)) != k_offsets[i]) {
            return false;
        }
    }
    return true;
}

/* Poll every 1 ms, sample every 10 ms, until a valid sample or `budget`; returns the time
 * taken or UINT32_MAX. */
static uint32_t until_valid(vclock_t *vc, eg_bno055_t *d, uint32_t budget)
{
    const uint32_t t0 = vc->now;
    unsigned tick = 0;
    while ((uint32_t)(vc->now - t0) < budget) {
        vc->now += 1000u;
        eg_bno055_poll(d, vc->now);
        if (++tick % 10u == 0u) {
            int16_t q[4];
            uint8_t cs;
            if (eg_bno055_read_sample(d, vc->now, q, &cs)) {
                return vc->now - t0;
            }
        }
    }
    return UINT32_MAX;
}

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return (x > y) - (x < y);
}

static void stats(const char *name, uint32_t *v, unsigned n, bool last)
{
    qsort(v, n, sizeof v[0], cmp_u32);
    printf("  \"%s\": {\"min_ms\": %.1f, \"median_ms\": %.1f, \"max_ms\": %.1f}%s\n", name,
           v[0] / 1000.0, v[n / 2] / 1000.0, v[n - 1] / 1000.0, last ? "" : ",");
}

int main(int argc, char **argv)
{
    unsigned n = argc > 1 ? (unsigned)strtoul(argv[1], NULL, 10) : 200u;
    if (n == 0u || n > 100000u) {
        fprintf(stderr, "bno055-timing: N_SEEDS must be 1..100000\n");
        return 2;
    }
    uint32_t *on = calloc(n, sizeof *on), *on_over = calloc(n, sizeof *on);
    uint32_t *rs = calloc(n, sizeof *rs), *rs_over = calloc(n, sizeof *rs);
    if (on == NULL || on_over == NULL || rs == NULL || rs_over == NULL) {
        return 1;
    }
    unsigned failures = 0;
    for (unsigned i = 0; i < n; i++) {
        vclock_t vc = {12345u};
        eg_clock_t clock = {&vc, vnow};
        egsim_bno055_config_t sc;
        egsim_bno055_config_defaults(&sc);
        sc.clock = &clock;
        sc.stall = vstall;
        sc.stall_ctx = &vc;
        sc.stretch_us = 20u;
        egsim_bno055_draw_timing(&sc, i + 1u);
        static egsim_bno055_t sim;
        egsim_bno055_init(&sim, &sc);
        static eg_i2c_gap_t gap;
        eg_i2c_gap_init(&gap, egsim_bno055_bus(&sim), &clock);
        gap.wait_us = vstall;
        gap.wait_ctx = &vc;
        eg_i2c_bus_t bus = eg_i2c_gap_bus(&gap);
        eg_bno055_t d;
        eg_bno055_config_t dc = {EG_BNO055_ADDR_A, 1u, false};
        eg_bno055_init(&d, &bus, &dc, k_offsets, vc.now);
        const uint32_t chip_min = sc.t_por_us + sc.t_to_op_us + sc.fusion_start_us;
        on[i] = until_valid(&vc, &d, 5000000u);
        if (on[i] == UINT32_MAX || !offsets_back(&sim)) {
            failures++;
            on[i] = UINT32_MAX;
        }
        on_over[i] = on[i] - chip_min;
        /* let it run a little, then the commanded reset */
        (void)until_valid(&vc, &d, 100000u);
        (void)eg_bno055_begin(&d, EG_BNO055_OP_RESET, NULL, 0);
        rs[i] = until_valid(&vc, &d, 5000000u);
        if (rs[i] == UINT32_MAX || !offsets_back(&sim) || sim.counters.resets != 2u) {
            failures++;
            rs[i] = UINT32_MAX;
        }
        rs_over[i] = rs[i] - (chip_min + sc.t_to_config_us);
    }
    printf("{\n  \"chips\": %u,\n  \"failures\": %u,\n", n, failures);
    printf("  \"t_por_range_ms\": [%u, %u],\n  \"first_output_range_ms\": [%u, %u],\n",
           EGSIM_BNO055_T_POR_MIN_US / 1000u, EGSIM_BNO055_T_POR_MAX_US / 1000u,
           EGSIM_BNO055_FUSION_START_MIN_US / 1000u, EGSIM_BNO055_FUSION_START_MAX_US / 1000u);
    stats("power_on_to_valid", on, n, false);
    stats("power_on_overhead", on_over, n, false);
    stats("reset_to_valid_with_offsets", rs, n, false);
    stats("reset_overhead", rs_over, n, true);
    printf("}\n");
    free(on);
    free(on_over);
    free(rs);
    free(rs_over);
    return failures == 0u ? 0 : 1;
}
