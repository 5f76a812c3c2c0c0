/*
 * usart.c -- USART1 driver (RM0090 section 30).
 */
#include "usart.h"

#include "board_pins.h"
#include "eg_txq.h"
#include "gpio.h"
#include "ring.h"
#include "stm32f4_regs.h"

static uint8_t g_tx_samples[USART_TX_SAMPLES_SIZE];
static uint8_t g_tx_others[USART_TX_OTHERS_SIZE];
static uint8_t g_rx_buf[USART_RX_SIZE];
static eg_txq_t g_tx; /* main loop puts (interrupt masked), the TXE interrupt pops */
static ring_t g_rx;
static volatile uint32_t g_rx_lost;

void usart_init(uint32_t pclk_hz, uint32_t baud)
{
    eg_txq_init(&g_tx, g_tx_samples, sizeof g_tx_samples, g_tx_others, sizeof g_tx_others);
    ring_init(&g_rx, g_rx_buf, USART_RX_SIZE);
    RCC->AHB1ENR |= RCC_AHB1ENR_GPIOAEN;
    RCC->APB2ENR |= RCC_APB2ENR_USART1EN;
    gpio_af(EG_PIN_UART_TX, EG_AF_UART, false, GPIO_PULL_NONE);
    gpio_af(EG_PIN_UART_RX, EG_AF_UART, false, GPIO_PULL_UP);
    USART1->CR1 = 0u;
    USART1->BRR = usart_brr(pclk_hz, baud);
    USART1->CR2 = 0u;
    USART1->CR3 = 0u;
    USART1->CR1 = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    nvic_enable(IRQ_USART1, 2u);
}

void usart_set_clock(uint32_t pclk_hz, uint32_t baud) { USART1->BRR = usart_brr(pclk_hz, baud); }

/* Feed the data register; called from the interrupt or with interrupts disabled. */
static void tx_fill(void)
{
    uint8_t b;
    while ((USART1->SR & USART_SR_TXE) != 0u && eg_txq_pop(&g_tx, &b)) {
        USART1->DR = b;
    }
    if (eg_txq_pending(&g_tx) == 0u) {
        USART1->CR1 &= ~USART_CR1_TXEIE;
    } else {
        USART1->CR1 |= USART_CR1_TXEIE;
    }
}

void USART1_IRQHandler(void);
void USART1_IRQHandler(void)
{
    uint32_t sr = USART1->SR;
    if ((sr & (USART_SR_RXNE | USART_SR_ORE)) != 0u) {
        uint8_t b = (uint8_t)USART1->DR; /* SR then DR also clears ORE */
        if ((sr & USART_SR_ORE) != 0u) {
            g_rx_lost++;
        }
        if (!ring_put(&g_rx, b)) {
            g_rx_lost++;
        }
    }
    if ((USART1->CR1 & USART_CR1_TXEIE) != 0u) {
        tx_fill();
    }
}

bool usart_write(void *ctx, const uint8_t *data, size_t len)
{
    (void)ctx;
    /* the TXE interrupt pops from the same queues: keep it out while we put */
    uint32_t pm = irq_save();
    const bool queued = eg_txq_put_frame(&g_tx, data, len);
    irq_restore(pm);
    usart_pump();
    return queued;
}

void usart_pump(void)
{
    /* The interrupt is the ring's other consumer: keep it out while we feed DR. */
    uint32_t pm = irq_save();
    tx_fill();
    irq_restore(pm);
}

size_t usart_read(uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (n < cap && ring_get(&g_rx, &out[n])) {
        n++;
    }
    return n;
}

bool usart_rx_pending(void) { return ring_used(&g_rx) != 0u; }

uint32_t usart_rx_lost(void) { return g_rx_lost; }
