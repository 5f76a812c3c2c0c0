/*
 * i2c.h -- polled I2C master for the STM32F4's I2C1/I2C2 (RM0090 section 27) behind
 * eg_i2c_bus_t, one sensor per controller. Every wait is bounded by the transfer
 * timeout; `recover` frees a bus that a hung BNO055 holds low (clocks SCL as a GPIO until
 * SDA is released, sends a STOP) and resets the controller.
 */
#ifndef STM32_I2C_H
#define STM32_I2C_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "eg_port.h"
#include "stm32f4_regs.h"

/* The BNO055 stretches SCL while it prepares data (datasheet section 4.6; in practice
 * well under a millisecond, longer right after mode switches): 5 ms leaves ample room
 * and still bounds a hung bus. */
#define I2C_TIMEOUT_US 5000u
#define I2C_SPEED_HZ 400000u

typedef struct {
    i2c_regs_t *regs;
    uint32_t rcc_bit;     /* RCC_APB1ENR / APB1RSTR bit */
    uint8_t scl, sda;     /* EG_PIN() */
    uint32_t pclk_hz;
    uint32_t timeout_us;
    uint32_t recoveries;  /* recover() calls */
    uint32_t resets;      /* controller resets after timeouts / bus errors */
} i2c_bus_t;

/* Timing registers for `speed_hz` (standard mode up to 100 kHz, fast mode above). */
typedef struct {
    uint32_t cr2_freq, ccr, trise;
} i2c_timing_t;
i2c_timing_t i2c_timing(uint32_t pclk_hz, uint32_t speed_hz);

void i2c_init(i2c_bus_t *b);
/* APB1 changed (HSE failure): the controller is reset and set up for `pclk_hz`. Call
 * between transfers. */
void i2c_set_clock(i2c_bus_t *b, uint32_t pclk_hz);
int i2c_write(void *ctx, uint8_t addr7, const uint8_t *data, size_t len);
int i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *out, size_t len);
void i2c_recover(void *ctx);
eg_i2c_bus_t i2c_bus(i2c_bus_t *b);

#endif /* STM32_I2C_H */
