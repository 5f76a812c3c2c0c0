/*
 * pins.h -- the ESP32 port's pins (GPIO numbers, ESP32-WROOM-32 on an "esp32dev"
 * DevKitC-class board). Checked by tests/firmware/test_pinmap.py against hw/pins.toml:
 * change both together.
 */
#ifndef EG_ESP32_PINS_H
#define EG_ESP32_PINS_H

/* Hand BNO055 on Wire (I2C controller 0): the Arduino-ESP32 default pins. */
#define EG_PIN_I2C_HAND_SDA    21
#define EG_PIN_I2C_HAND_SCL    22
/* Forearm BNO055 on Wire1 (I2C controller 1). */
#define EG_PIN_I2C_FOREARM_SDA 18
#define EG_PIN_I2C_FOREARM_SCL 19
/* TWAI (CAN) to an SN65HVD230: TX -> transceiver D, RX <- transceiver R. */
#define EG_PIN_CAN_TX          26
#define EG_PIN_CAN_RX          27

#endif /* EG_ESP32_PINS_H */
