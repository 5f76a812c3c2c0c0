/*
 * usart.h -- USART1 (PA9 TX, PA10 RX), 8N1: an interrupt-driven transmit queue that takes
 * whole frames or nothing (eg_output_t's contract) and sends SAMPLEs first (the core's
 * eg_txq: a SAMPLE waits at most for the frame already going out, never behind queued
 * answers or STATUS; SPEC 3.5), and a receive ring filled by the RXNE interrupt.
 */
#ifndef STM32_USART_H
#define STM32_USART_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Transmit queues, SAMPLEs and the rest: 512 B each (15 SAMPLEs of 32 B + their 2-byte
 * lengths, 150 ms at 100 Hz; the largest answer is 60 B), the 1 KiB of the former single
 * ring. */
#define USART_TX_SAMPLES_SIZE 512u
#define USART_TX_OTHERS_SIZE 512u
#define USART_RX_SIZE 512u

void usart_init(uint32_t pclk_hz, uint32_t baud);
/* The USART's clock changed (HSE failure): new baud divider, queued bytes kept. */
void usart_set_clock(uint32_t pclk_hz, uint32_t baud);
/* eg_output_t.write: all `len` bytes queued, or none (false). */
bool usart_write(void *ctx, const uint8_t *data, size_t len);
/* Up to `cap` received bytes; returns how many. */
size_t usart_read(uint8_t *out, size_t cap);
bool usart_rx_pending(void);
/* Move queued bytes to the data register while it is empty. The TXE interrupt does this
 * on hardware; the main loop calls it too, which is what keeps QEMU's model (whose TXE
 * interrupt is not raised on every version) transmitting. */
void usart_pump(void);
/* Bytes lost to receive-ring overflow or UART overruns. */
uint32_t usart_rx_lost(void);

/* BRR for oversampling by 16 (RM0090 section 30.3.4): mantissa.fraction in 1/16, rounded. */
static inline uint32_t usart_brr(uint32_t pclk_hz, uint32_t baud)
{
    return (pclk_hz + baud / 2u) / baud;
}

#endif /* STM32_USART_H */
