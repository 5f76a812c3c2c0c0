/*
 * board_qemu.c -- the QEMU variant: qemu-system-arm -M netduinoplus2 models the
 * STM32F405's USARTs but no I2C, CAN or flash programming, so the two sensors are the
 * simulated BNO055 (firmware/sim, built-in motion) behind the same eg_i2c_bus_t, and the
 * offsets log lives in 1 KiB of RAM with NOR-flash rules (small, so that a few saves
 * exercise the log's erase-and-rewrite). Everything else is the board image's code.
 *
 * Options for tests (what glove-sim takes on its command line) come in a block that the
 * launcher writes into RAM before the CPU starts (QEMU's generic loader:
 * `-device loader,file=cfg.bin,addr=&g_qemu_cfg,force-raw=on`): rate, first seq, clock
 * offset, noise seed, a fault schedule, and whether to send ground truth. Without the
 * block (magic absent) the image runs with the defaults. The block and the offsets RAM
 * are in .noinit, which the startup code does not zero, so that the loader's contents
 * survive; the launcher saves the offsets RAM at exit (QMP pmemsave) and loads it at the
 * next start, which is how offsets persist across "power cycles" here.
 *
 * Ground truth (the simulator's noise-free quaternions behind each SAMPLE) goes out on
 * USART2 (QEMU's second -serial) as 72-byte records: seq u16, 0 u16, t_us u32, then hand
 * w x y z and forearm w x y z as little-endian doubles (zeros where not VALID).
 */
#include <string.h>

#include "board.h"
#include "eg_i2c_gap.h"
#include "egsim_bno055.h"
#include "egsim_motion.h"
#include "flash_log.h"
#include "stm32f4_regs.h"

#define QEMU_CFG_MAGIC 0x43514745u /* "EGQC" */
#define QEMU_CFG_VERSION 2u
#define QEMU_CFG_TRUTH (1u << 0)
#define QEMU_CFG_STORE_LOADED (1u << 1)
#define QEMU_CFG_TIMING (1u << 2) /* draw chip timings from timing_seed (glove-sim --timing-seed) */
#define QEMU_MAX_FAULTS 8u

typedef struct {
    uint32_t sensor, kind, at_ms; /* kind: egsim_fault_t */
    int32_t dur_ms;               /* < 0: not cleared */
} qemu_fault_t;

typedef struct {
    uint32_t magic, version, flags;
    uint32_t rate_hz, seq0, t0_us, seed;
    uint32_t n_faults;
    qemu_fault_t faults[QEMU_MAX_FAULTS];
    uint32_t timing_seed;
} qemu_cfg_t;

#define NOINIT __attribute__((section(".noinit"), used))
NOINIT volatile qemu_cfg_t g_qemu_cfg;
NOINIT uint32_t g_ram_sector[1024u / 4u];

static egsim_bno055_t g_sim[EG_SENSORS];
static eg_i2c_gap_t g_gap[EG_SENSORS]; /* the idle time between writes, as on the board */
static egsim_builtin_motion_t g_motion[EG_SENSORS];
static eg_clock_t g_clock;
static flash_log_t g_log;
static uint32_t g_t0_us;
static uint8_t g_fault_state[QEMU_MAX_FAULTS]; /* 0 pending, 1 applied, 2 cleared */
static uint32_t g_n_faults;
static bool g_truth;

#define USART2 ((usart_regs_t *)0x40004400u)
#define RCC_APB1ENR_USART2EN (1u << 17)

static uint32_t clock_now(void *ctx)
{
    (void)ctx;
    return sys_now_us() + g_t0_us;
}

static void sim_stall(void *ctx, uint32_t us)
{
    (void)ctx;
    sys_delay_us(us); /* clock stretching takes bus time, as on the board */
}

static bool ram_program(void *ctx, uint32_t offset, const uint32_t *words, size_t n)
{
    (void)ctx;
    for (size_t i = 0; i < n; i++) {
        g_ram_sector[offset / 4u + i] &= words[i];
    }
    return true;
}

static bool ram_erase(void *ctx)
{
    (void)ctx;
    memset(g_ram_sector, 0xFF, sizeof g_ram_sector);
    return true;
}

static void truth_write(const uint8_t *p, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        while ((USART2->SR & USART_SR_TXE) == 0u) {
        }
        USART2->DR = p[i];
    }
}

static void on_sample(void *ctx, const eg_sample_t *s)
{
    (void)ctx;
    uint8_t rec[72];
    double q[4 * EG_SENSORS];
    memset(rec, 0, sizeof rec);
    memcpy(&rec[0], &s->seq, 2);
    memcpy(&rec[4], &s->t_us, 4);
    for (unsigned i = 0; i < EG_SENSORS; i++) {
        double qi[4] = {0.0, 0.0, 0.0, 0.0};
        if (s->sensor[i].flags & EG_FLAG_VALID) {
            egsim_bno055_last_quat(&g_sim[i], qi);
        }
        memcpy(&q[4u * i], qi, sizeof qi);
    }
    memcpy(&rec[8], q, sizeof q);
    truth_write(rec, sizeof rec);
}

void board_setup(eg_glove_config_t *gc, const sys_clocks_t *clk)
{
    (void)clk;
    const bool have_cfg = g_qemu_cfg.magic == QEMU_CFG_MAGIC &&
                          g_qemu_cfg.version == QEMU_CFG_VERSION;
    uint32_t seed = 1u;
    if (have_cfg) {
        g_t0_us = g_qemu_cfg.t0_us;
        gc->rate_hz = (uint16_t)g_qemu_cfg.rate_hz;
        gc->first_seq = (uint16_t)g_qemu_cfg.seq0;
        seed = g_qemu_cfg.seed != 0u ? g_qemu_cfg.seed : 1u;
        g_n_faults = g_qemu_cfg.n_faults <= QEMU_MAX_FAULTS ? g_qemu_cfg.n_faults : 0u;
        g_truth = (g_qemu_cfg.flags & QEMU_CFG_TRUTH) != 0u;
    }
    if (!have_cfg || (g_qemu_cfg.flags & QEMU_CFG_STORE_LOADED) == 0u) {
        (void)ram_erase(0);
    }
    g_clock = (eg_clock_t){.ctx = 0, .now_us = clock_now};
    gc->clock = g_clock;
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        egsim_bno055_config_t sc;
        egsim_bno055_config_defaults(&sc);
        sc.clock = &g_clock;
        sc.stretch_us = 100u; /* as glove-sim */
        sc.stall = sim_stall;
        sc.seed = (uint64_t)seed * 2u + s;
        if (have_cfg && (g_qemu_cfg.flags & QEMU_CFG_TIMING) != 0u) {
            egsim_bno055_draw_timing(&sc, (uint64_t)g_qemu_cfg.timing_seed * 2u + s); /* as glove-sim */
        }
        /* the built-in motion numbers its sensors forearm 0, hand 1 */
        egsim_builtin_motion_defaults(&g_motion[s], s == EG_SENSOR_HAND ? 1u : 0u);
        sc.motion = egsim_motion_builtin(&g_motion[s]);
        egsim_bno055_init(&g_sim[s], &sc);
        eg_i2c_gap_init(&g_gap[s], egsim_bno055_bus(&g_sim[s]), &g_clock);
        gc->bus[s] = eg_i2c_gap_bus(&g_gap[s]);
    }
    g_log = (flash_log_t){.base = (const volatile uint8_t *)g_ram_sector,
                          .size = sizeof g_ram_sector, .program = ram_program,
                          .erase = ram_erase};
    gc->storage = (eg_storage_t){.ctx = &g_log, .load = flash_log_load, .save = flash_log_save};
    gc->node_id = 0; /* no CAN model in QEMU */
    gc->board_name = "stm32f405-qemu";
    if (g_truth) {
        RCC->APB1ENR |= RCC_APB1ENR_USART2EN;
        USART2->CR1 = USART_CR1_UE | USART_CR1_TE;
        gc->on_sample = on_sample;
    }
}

/* The fault schedule, as glove-sim's --fault: applied at `at`, cleared after `dur`
 * (a RESET is one-shot and not cleared). Times from boot. */
void board_poll(eg_glove_t *g)
{
    (void)g;
    const uint32_t now_ms = sys_now_us() / 1000u; /* the first 71 minutes */
    for (uint32_t i = 0; i < g_n_faults; i++) {
        const qemu_fault_t f = {g_qemu_cfg.faults[i].sensor, g_qemu_cfg.faults[i].kind,
                                g_qemu_cfg.faults[i].at_ms, g_qemu_cfg.faults[i].dur_ms};
        if (f.sensor >= EG_SENSORS) {
            continue;
        }
        if (g_fault_state[i] == 0u && now_ms >= f.at_ms) {
            egsim_bno055_set_fault(&g_sim[f.sensor], (egsim_fault_t)f.kind);
            g_fault_state[i] = 1u;
        }
        if (g_fault_state[i] == 1u && f.dur_ms >= 0 && now_ms >= f.at_ms + (uint32_t)f.dur_ms) {
            if (f.kind != EGSIM_FAULT_RESET) {
                egsim_bno055_set_fault(&g_sim[f.sensor], EGSIM_FAULT_NONE);
            }
            g_fault_state[i] = 2u;
        }
    }
}

bool board_pending(void) { return false; }

/* Never called: QEMU has no RCC model, so sys_clock_failed is always false there. */
void board_clock_changed(eg_glove_t *g, const sys_clocks_t *clk)
{
    (void)g;
    (void)clk;
}
