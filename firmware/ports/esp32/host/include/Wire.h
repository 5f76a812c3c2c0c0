/* Wire.h (Arduino-ESP32 2.0.14, libraries/Wire): the TwoWire overloads as declared in
 * that release, so that main.cpp's calls resolve as they would there. Return codes of
 * endTransmission: 0 ok, 2 NACK (ESP_FAIL), 5 timeout (ESP_ERR_TIMEOUT), 4 other; a
 * non-stop endTransmission only marks the transfer, requestFrom then performs it and
 * returns the byte count (0 on any error). */
#ifndef EG_HOST_WIRE_H
#define EG_HOST_WIRE_H
#include "Arduino.h"

#define I2C_BUFFER_LENGTH 128

class TwoWire : public Stream {
public:
    explicit TwoWire(uint8_t bus_num);
    ~TwoWire();
    bool setPins(int sda, int scl);
    bool begin(int sda, int scl, uint32_t frequency = 0);
    bool begin(uint8_t slaveAddr, int sda, int scl, uint32_t frequency);
    inline bool begin() { return begin(-1, -1, static_cast<uint32_t>(0)); }
    inline bool begin(uint8_t addr) { return begin(addr, -1, -1, 0); }
    inline bool begin(int addr) { return begin(static_cast<uint8_t>(addr), -1, -1, 0); }
    bool end();
    void setTimeOut(uint16_t timeOutMillis);
    uint16_t getTimeOut();
    bool setClock(uint32_t frequency);
    uint32_t getClock();
    void beginTransmission(uint16_t address);
    void beginTransmission(uint8_t address);
    void beginTransmission(int address);
    uint8_t endTransmission(bool sendStop);
    uint8_t endTransmission(void);
    size_t requestFrom(uint16_t address, size_t size, bool sendStop);
    uint8_t requestFrom(uint16_t address, uint8_t size, bool sendStop);
    uint8_t requestFrom(uint16_t address, uint8_t size, uint8_t sendStop);
    size_t requestFrom(uint8_t address, size_t len, bool stopBit);
    uint8_t requestFrom(uint16_t address, uint8_t size);
    uint8_t requestFrom(uint8_t address, uint8_t size, uint8_t sendStop);
    uint8_t requestFrom(uint8_t address, uint8_t size);
    uint8_t requestFrom(int address, int size, int sendStop);
    uint8_t requestFrom(int address, int size);
    size_t write(uint8_t);
    size_t write(const uint8_t *, size_t);
    int available(void) override;
    int read(void) override;
    int peek(void);
    void flush(void);
    inline size_t write(const char *s) { return write((uint8_t *)s, strlen(s)); }
    inline size_t write(unsigned long n) { return write((uint8_t)n); }
    inline size_t write(long n) { return write((uint8_t)n); }
    inline size_t write(unsigned int n) { return write((uint8_t)n); }
    inline size_t write(int n) { return write((uint8_t)n); }

    /* host build only: which simulated bus this controller drives */
    uint8_t num;
    int sda = -1, scl = -1;
    bool started = false, nonStop = false;
    uint16_t timeOutMillis = 50;
    uint16_t txAddress = 0;
    uint8_t txBuffer[I2C_BUFFER_LENGTH];
    size_t txLength = 0;
    uint8_t rxBuffer[I2C_BUFFER_LENGTH];
    size_t rxIndex = 0, rxLength = 0;
};

extern TwoWire Wire;
extern TwoWire Wire1;
#endif
