/*
 * board_pins.h -- where the STM32F405 port's signals are (LQFP64 pin names). Checked by
 * tests/firmware/test_pinmap.py against hw/pins.toml: change both together.
 *
 * EG_PIN('B', 6) is port B pin 6. EG_AF_* are the alternate-function numbers of RM0090 /
 * the STM32F405 datasheet's table 9 for those pins.
 */
#ifndef BOARD_PINS_H
#define BOARD_PINS_H

#define EG_PIN(port, n) ((((port) - 'A') << 4) | (n))
#define EG_PIN_PORT(p) ((p) >> 4)
#define EG_PIN_NUM(p) ((p) & 15)

/* Serial link to the host: USART1, 8N1 (a 3.3 V USB-UART adapter). */
#define EG_PIN_UART_TX      EG_PIN('A', 9)
#define EG_PIN_UART_RX      EG_PIN('A', 10)
#define EG_AF_UART          7
/* Hand BNO055 on I2C1. */
#define EG_PIN_I2C_HAND_SCL EG_PIN('B', 6)
#define EG_PIN_I2C_HAND_SDA EG_PIN('B', 7)
/* Forearm BNO055 on I2C2. */
#define EG_PIN_I2C_FOREARM_SCL EG_PIN('B', 10)
#define EG_PIN_I2C_FOREARM_SDA EG_PIN('B', 11)
#define EG_AF_I2C           4
/* CAN1 to an SN65HVD230-class transceiver (CRX = transceiver R, CTX = transceiver D). */
#define EG_PIN_CAN_RX       EG_PIN('B', 8)
#define EG_PIN_CAN_TX       EG_PIN('B', 9)
#define EG_AF_CAN           9

#endif /* BOARD_PINS_H */
