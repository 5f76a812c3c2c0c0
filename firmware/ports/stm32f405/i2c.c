/*
 * i2c.c -- polled I2C master (RM0090 section 27.3.3, master transmitter and receiver,
 * including the 1-byte, 2-byte and N-byte reception sequences).
 */
#include "i2c.h"

#include "board_pins.h"
#include "gpio.h"
#include "sys.h"

#define SR1_ERRORS (I2C_SR1_BERR | I2C_SR1_ARLO | I2C_SR1_AF | I2C_SR1_OVR | I2C_SR1_TIMEOUT)

static void configure(i2c_bus_t *b)
{
    i2c_regs_t *r = b->regs;
    const i2c_timing_t t = i2c_timing(b->pclk_hz, I2C_SPEED_HZ);
    r->CR1 = I2C_CR1_SWRST;
    r->CR1 = 0u;
    r->CR2 = t.cr2_freq;
    r->CCR = t.ccr;
    r->TRISE = t.trise;
    r->CR1 = I2C_CR1_PE;
}

static void pins_af(const i2c_bus_t *b)
{
    gpio_write(b->scl, true);
    gpio_write(b->sda, true);
    gpio_af(b->scl, EG_AF_I2C, true, GPIO_PULL_NONE); /* external pull-ups, see hw/ */
    gpio_af(b->sda, EG_AF_I2C, true, GPIO_PULL_NONE);
}

void i2c_init(i2c_bus_t *b)
{
    if (b->timeout_us == 0u) {
        b->timeout_us = I2C_TIMEOUT_US;
    }
    RCC->AHB1ENR |= RCC_AHB1ENR_GPIOBEN;
    RCC->APB1ENR |= b->rcc_bit;
    RCC->APB1RSTR |= b->rcc_bit;
    RCC->APB1RSTR &= ~b->rcc_bit;
    pins_af(b);
    configure(b);
}

void i2c_set_clock(i2c_bus_t *b, uint32_t pclk_hz)
{
    b->pclk_hz = pclk_hz;
    configure(b);
}

/* Wait for `mask` in SR1. Errors: AF -> NACK; BERR/ARLO/OVR -> bus error. */
static int wait_sr1(i2c_bus_t *b, uint32_t mask, uint32_t deadline)
{
    for (;;) {
        const uint32_t sr1 = b->regs->SR1;
        if ((sr1 & SR1_ERRORS) != 0u) {
            b->regs->SR1 = ~(sr1 & SR1_ERRORS) & 0xFFFFu; /* rc_w0 flags */
            return (sr1 & I2C_SR1_AF) != 0u ? EG_I2C_NACK : EG_I2C_BUS_ERROR;
        }
        if ((sr1 & mask) != 0u) {
            return EG_I2C_OK;
        }
        if (eg_time_reached(sys_now_us(), deadline)) {
            return EG_I2C_TIMEOUT;
        }
    }
}

static void clear_addr(i2c_bus_t *b)
{
    (void)b->regs->SR1;
    (void)b->regs->SR2;
}

/* End a failed transfer: STOP, and if the bus misbehaved, reset the controller so that
 * the next transfer starts from a clean state (the core calls recover() if it persists). */
static int fail(i2c_bus_t *b, int rc)
{
    i2c_regs_t *r = b->regs;
    r->CR1 = (r->CR1 | I2C_CR1_STOP) & ~(I2C_CR1_ACK | I2C_CR1_POS);
    if (rc != EG_I2C_NACK) {
        b->resets++;
        configure(b);
    } else {
        const uint32_t deadline = sys_now_us() + 200u;
        while ((r->CR1 & I2C_CR1_STOP) != 0u && !eg_time_reached(sys_now_us(), deadline)) {
        }
    }
    return rc;
}

static int stop(i2c_bus_t *b, uint32_t deadline)
{
    while ((b->regs->CR1 & I2C_CR1_STOP) != 0u) {
        if (eg_time_reached(sys_now_us(), deadline)) {
            return fail(b, EG_I2C_TIMEOUT);
        }
    }
    return EG_I2C_OK;
}

/* START (or repeated START) and the address byte; leaves ADDR set (not cleared). */
static int start(i2c_bus_t *b, uint8_t addr_byte, uint32_t deadline)
{
    i2c_regs_t *r = b->regs;
    r->CR1 |= I2C_CR1_START;
    int rc = wait_sr1(b, I2C_SR1_SB, deadline);
    if (rc != EG_I2C_OK) {
        return rc;
    }
    r->DR = addr_byte;
    return wait_sr1(b, I2C_SR1_ADDR, deadline);
}

static int wait_idle(i2c_bus_t *b, uint32_t deadline)
{
    while ((b->regs->SR2 & I2C_SR2_BUSY) != 0u) {
        if (eg_time_reached(sys_now_us(), deadline)) {
            return EG_I2C_TIMEOUT; /* a slave holds the bus: the core will recover() */
        }
    }
    return EG_I2C_OK;
}

/* Bus idle, START, the address for writing, ADDR cleared: how every transfer begins
 * (a read writes its register address first). Failures are already handled by fail(). */
static int begin_write(i2c_bus_t *b, uint8_t addr7, uint32_t deadline)
{
    int rc = wait_idle(b, deadline);
    if (rc == EG_I2C_OK) {
        rc = start(b, (uint8_t)(addr7 << 1), deadline);
    }
    if (rc != EG_I2C_OK) {
        return fail(b, rc);
    }
    clear_addr(b);
    return EG_I2C_OK;
}

int i2c_write(void *ctx, uint8_t addr7, const uint8_t *data, size_t len)
{
    i2c_bus_t *b = ctx;
    i2c_regs_t *r = b->regs;
    const uint32_t deadline = sys_now_us() + b->timeout_us;
    int rc = begin_write(b, addr7, deadline);
    if (rc != EG_I2C_OK) {
        return rc;
    }
    for (size_t i = 0; i < len; i++) {
        if ((rc = wait_sr1(b, I2C_SR1_TXE, deadline)) != EG_I2C_OK) {
            return fail(b, rc);
        }
        r->DR = data[i];
    }
    if ((rc = wait_sr1(b, I2C_SR1_BTF, deadline)) != EG_I2C_OK) {
        return fail(b, rc);
    }
    r->CR1 |= I2C_CR1_STOP;
    return stop(b, deadline);
}

int i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *out, size_t len)
{
    i2c_bus_t *b = ctx;
    i2c_regs_t *r = b->regs;
    if (len == 0u) {
        return i2c_write(ctx, addr7, &reg, 1u);
    }
    const uint32_t deadline = sys_now_us() + b->timeout_us;
    int rc = begin_write(b, addr7, deadline);
    if (rc != EG_I2C_OK) {
        return rc;
    }
    if ((rc = wait_sr1(b, I2C_SR1_TXE, deadline)) != EG_I2C_OK) {
        return fail(b, rc);
    }
    r->DR = reg;
    if ((rc = wait_sr1(b, I2C_SR1_BTF, deadline)) != EG_I2C_OK) {
        return fail(b, rc);
    }
    /* Repeated START, address with R. ACK/POS are set up before ADDR is cleared. */
    if (len == 2u) {
        r->CR1 |= I2C_CR1_ACK | I2C_CR1_POS;
    } else if (len > 2u) {
        r->CR1 |= I2C_CR1_ACK;
    }
    if ((rc = start(b, (uint8_t)((addr7 << 1) | 1u), deadline)) != EG_I2C_OK) {
        return fail(b, rc);
    }
    uint32_t pm;
    if (len == 1u) {
        /* NACK the only byte and STOP right after ADDR is cleared (not interruptible). */
        r->CR1 &= ~I2C_CR1_ACK;
        pm = irq_save();
        clear_addr(b);
        r->CR1 |= I2C_CR1_STOP;
        irq_restore(pm);
        if ((rc = wait_sr1(b, I2C_SR1_RXNE, deadline)) != EG_I2C_OK) {
            return fail(b, rc);
        }
        out[0] = (uint8_t)r->DR;
        return stop(b, deadline);
    }
    if (len == 2u) {
        pm = irq_save();
        clear_addr(b);
        r->CR1 &= ~I2C_CR1_ACK; /* with POS: the NACK applies to the second byte */
        irq_restore(pm);
        if ((rc = wait_sr1(b, I2C_SR1_BTF, deadline)) != EG_I2C_OK) {
            return fail(b, rc);
        }
        pm = irq_save();
        r->CR1 |= I2C_CR1_STOP;
        out[0] = (uint8_t)r->DR;
        irq_restore(pm);
        out[1] = (uint8_t)r->DR;
        r->CR1 &= ~I2C_CR1_POS;
        return stop(b, deadline);
    }
    clear_addr(b);
    size_t i = 0;
    while (len - i > 3u) {
        if ((rc = wait_sr1(b, I2C_SR1_RXNE, deadline)) != EG_I2C_OK) {
            return fail(b, rc);
        }
        out[i++] = (uint8_t)r->DR;
    }
    /* Three left: byte N-2 in DR, N-1 in the shift register when BTF sets. */
    if ((rc = wait_sr1(b, I2C_SR1_BTF, deadline)) != EG_I2C_OK) {
        return fail(b, rc);
    }
    r->CR1 &= ~I2C_CR1_ACK;
    out[i++] = (uint8_t)r->DR;
    if ((rc = wait_sr1(b, I2C_SR1_BTF, deadline)) != EG_I2C_OK) {
        return fail(b, rc);
    }
    pm = irq_save();
    r->CR1 |= I2C_CR1_STOP;
    out[i++] = (uint8_t)r->DR;
    irq_restore(pm);
    if ((rc = wait_sr1(b, I2C_SR1_RXNE, deadline)) != EG_I2C_OK) {
        return fail(b, rc);
    }
    out[i] = (uint8_t)r->DR;
    return stop(b, deadline);
}

/* Bus recovery (the I2C specification's "bus clear", UM10204 section 3.1.16): with the
 * controller off and the pins as open-drain GPIOs, clock SCL up to nine times until the
 * slave lets SDA go, then make a STOP (SDA rising while SCL is high). Followed by SWRST,
 * this is also the STM32F40x errata sheet's workaround for a BUSY flag left stuck by a
 * glitch. About 100 kHz; waits for SCL to actually rise (a stretching slave). */
void i2c_recover(void *ctx)
{
    i2c_bus_t *b = ctx;
    b->recoveries++;
    b->regs->CR1 = 0u;
    gpio_write(b->scl, true);
    gpio_write(b->sda, true);
    gpio_mode(b->scl, GPIO_MODE_OUTPUT, true, GPIO_PULL_NONE);
    gpio_mode(b->sda, GPIO_MODE_OUTPUT, true, GPIO_PULL_NONE);
    sys_delay_us(5u);
    for (int i = 0; i < 9 && !gpio_read(b->sda); i++) {
        gpio_write(b->scl, false);
        sys_delay_us(5u);
        gpio_write(b->scl, true);
        const uint32_t deadline = sys_now_us() + 1000u;
        while (!gpio_read(b->scl) && !eg_time_reached(sys_now_us(), deadline)) {
        }
        sys_delay_us(5u);
    }
    /* STOP: SDA low while SCL is low, SCL high, then SDA high. */
    gpio_write(b->scl, false);
    sys_delay_us(5u);
    gpio_write(b->sda, false);
    sys_delay_us(5u);
    gpio_write(b->scl, true);
    sys_delay_us(5u);
    gpio_write(b->sda, true);
    sys_delay_us(5u);
    pins_af(b);
    configure(b);
}

eg_i2c_bus_t i2c_bus(i2c_bus_t *b)
{
    eg_i2c_bus_t bus = {.ctx = b, .write = i2c_write, .read = i2c_read, .recover = i2c_recover};
    return bus;
}
