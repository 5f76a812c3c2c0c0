/*
 * Arduino.h -- the part of the Arduino-ESP32 2.0.14 core API that firmware/ports/esp32/
 * main.cpp uses, declared as in that release (cores/esp32/esp32-hal-gpio.h,
 * esp32-hal.h, HardwareSerial.h, Stream.h; FreeRTOS vTaskDelay), for the host build
 * (glove-sim-esp32, firmware/ports/esp32/host/arduino_host.cpp). Not a general Arduino.
 */
#ifndef EG_HOST_ARDUINO_H
#define EG_HOST_ARDUINO_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

/* esp32-hal-gpio.h */
#define LOW               0x0
#define HIGH              0x1
#define INPUT             0x01
#define OUTPUT            0x03 /* "behave the same as Arduino": input buffer on */
#define PULLUP            0x04
#define INPUT_PULLUP      0x05
#define PULLDOWN          0x08
#define INPUT_PULLDOWN    0x09
#define OPEN_DRAIN        0x10
#define OUTPUT_OPEN_DRAIN 0x12 /* no INPUT bit: ESP-IDF GPIO_MODE_OUTPUT_OD, input off */
#define ANALOG            0xC0

extern "C" {
void pinMode(uint8_t pin, uint8_t mode);
void digitalWrite(uint8_t pin, uint8_t val);
int digitalRead(uint8_t pin);

/* esp32-hal-misc.c */
unsigned long micros();
unsigned long millis();
void delay(uint32_t ms);
void delayMicroseconds(uint32_t us);

/* FreeRTOS (1 tick = 1 ms in Arduino-ESP32) */
typedef uint32_t TickType_t;
void vTaskDelay(const TickType_t xTicksToDelay);
}

/* Stream.h (the members used) */
class Stream {
public:
    virtual ~Stream() {}
    virtual int available() = 0;
    virtual int read() = 0;
    size_t readBytes(char *buffer, size_t length);
    size_t readBytes(uint8_t *buffer, size_t length) { return readBytes((char *)buffer, length); }
    void setTimeout(unsigned long timeout) { _timeout = timeout; }

protected:
    int timedRead();
    unsigned long _timeout = 1000;
};

#define SERIAL_8N1 0x800001c

/* HardwareSerial.h (2.0.14 signatures) */
class HardwareSerial : public Stream {
public:
    explicit HardwareSerial(int uart_nr);
    void begin(unsigned long baud, uint32_t config = SERIAL_8N1, int8_t rxPin = -1, int8_t txPin = -1,
               bool invert = false, unsigned long timeout_ms = 20000UL, uint8_t rxfifo_full_thrhd = 112);
    void end(bool fullyTerminate = true);
    int available(void) override;
    int availableForWrite(void);
    int peek(void);
    int read(void) override;
    size_t read(uint8_t *buffer, size_t size);
    inline size_t read(char *buffer, size_t size) { return read((uint8_t *)buffer, size); }
    inline size_t readBytes(uint8_t *buffer, size_t length) { return read(buffer, length); }
    inline size_t readBytes(char *buffer, size_t length) { return read((uint8_t *)buffer, length); }
    void flush(void);
    size_t write(uint8_t);
    size_t write(const uint8_t *buffer, size_t size);
    size_t setRxBufferSize(size_t new_size);
    size_t setTxBufferSize(size_t new_size);

private:
    int _uart_nr;
};

extern HardwareSerial Serial;

#endif
