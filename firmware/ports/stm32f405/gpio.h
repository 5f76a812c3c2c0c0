/*
 * gpio.h -- pin configuration helpers (RM0090 section 8) for EG_PIN() values.
 */
#ifndef STM32_GPIO_H
#define STM32_GPIO_H

#include <stdbool.h>
#include <stdint.h>

#include "board_pins.h"
#include "stm32f4_regs.h"

static inline gpio_regs_t *gpio_port(uint8_t pin)
{
    return (gpio_regs_t *)(uintptr_t)(0x40020000u + 0x400u * (uint32_t)EG_PIN_PORT(pin));
}

static inline void gpio_mode(uint8_t pin, uint32_t mode, bool open_drain, uint32_t pull)
{
    gpio_regs_t *g = gpio_port(pin);
    const uint32_t n = EG_PIN_NUM(pin);
    g->OTYPER = (g->OTYPER & ~(1u << n)) | ((open_drain ? 1u : 0u) << n);
    g->OSPEEDR = (g->OSPEEDR & ~(3u << (2u * n))) | (GPIO_SPEED_HIGH << (2u * n));
    g->PUPDR = (g->PUPDR & ~(3u << (2u * n))) | (pull << (2u * n));
    g->MODER = (g->MODER & ~(3u << (2u * n))) | (mode << (2u * n));
}

static inline void gpio_af(uint8_t pin, uint32_t af, bool open_drain, uint32_t pull)
{
    gpio_regs_t *g = gpio_port(pin);
    const uint32_t n = EG_PIN_NUM(pin);
    g->AFR[n >> 3] = (g->AFR[n >> 3] & ~(0xFu << (4u * (n & 7u)))) | (af << (4u * (n & 7u)));
    gpio_mode(pin, GPIO_MODE_AF, open_drain, pull);
}

static inline void gpio_write(uint8_t pin, bool high)
{
    gpio_port(pin)->BSRR = high ? (1u << EG_PIN_NUM(pin)) : (1u << (EG_PIN_NUM(pin) + 16u));
}

static inline bool gpio_read(uint8_t pin)
{
    return (gpio_port(pin)->IDR & (1u << EG_PIN_NUM(pin))) != 0u;
}

#endif /* STM32_GPIO_H */
