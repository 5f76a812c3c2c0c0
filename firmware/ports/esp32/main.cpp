/*
 * main.cpp -- the ergoglove firmware on an ESP32 with Arduino-ESP32 2.0.x (PlatformIO env
 * `esp32`, platformio.ini). Thin on purpose: every line of glove logic is in the tested
 * core (firmware/core); this file only connects it to the board:
 *
 *  - Wire (hand) and Wire1 (forearm), one BNO055 each, 400 kHz, with a transfer timeout
 *    above the BNO055's clock stretching, and the 9-clock bus clear for a hung sensor;
 *  - the host link on Serial (UART0 through the board's USB bridge) at 921600 baud, SAMPLEs
 *    first: frames wait in the core's two queues (eg_txq) and are handed to Serial only
 *    while it holds less than its 128-byte hardware FIFO (SPEC 3.5, "Output priority");
 *  - CAN through the ESP-IDF TWAI driver (driver/twai.h) at 500 kbit/s with an
 *    SN65HVD230, accepting only this glove's COMMAND id (SPEC 7.1);
 *  - calibration offsets in NVS through Preferences, one key per sensor, holding the
 *    core's versioned, checksummed record as it is;
 *  - the core's microsecond clock from esp_timer_get_time() (the ESP32's 64-bit hardware
 *    timer), truncated to the 32 bits the core expects.
 *
 * Built for real with `pio run -e esp32` (platformio.ini); the board file is not run here.
 */
#include <Arduino.h>
#include <Preferences.h>
#include <Wire.h>
#include <driver/twai.h>
#include <esp_timer.h>

extern "C" {
#include "eg_i2c_gap.h"
#include "eg_can.h"
#include "eg_glove.h"
#include "eg_txq.h"
}
#include "pins.h"

#ifndef EG_ESP32_CAN_NODE
#define EG_ESP32_CAN_NODE 1 /* 1..127, 0 = no CAN */
#endif
#ifndef EG_ESP32_BAUD
#define EG_ESP32_BAUD 921600
#endif
#define I2C_HZ 400000u
/* The BNO055 stretches SCL while it prepares data (well under a millisecond in
 * practice, longer right after mode switches): 5 ms bounds a hung bus and leaves room. */
#define I2C_TIMEOUT_MS 5

namespace {

struct Bus {
    TwoWire *wire;
    int sda, scl;
};

Bus g_bus[EG_SENSORS] = {
    {&Wire, EG_PIN_I2C_HAND_SDA, EG_PIN_I2C_HAND_SCL},
    {&Wire1, EG_PIN_I2C_FOREARM_SDA, EG_PIN_I2C_FOREARM_SCL},
};
eg_i2c_gap_t g_gap[EG_SENSORS]; /* the BNO055's idle time between writes (Table 4-8) */
eg_clock_t g_gap_clock;         /* the core's clock, which they wait on */
Preferences g_prefs;
eg_glove_t g_glove;
bool g_can_up;

void bus_begin(Bus *b)
{
    /* Exactly begin(int, int, uint32_t): before Arduino-ESP32 2.0.5 three ints also
     * matched the slave overload begin(uint8_t, int, int, uint32_t = 0). */
    b->wire->begin(static_cast<int>(b->sda), static_cast<int>(b->scl), static_cast<uint32_t>(I2C_HZ));
    b->wire->setTimeOut(I2C_TIMEOUT_MS);
}

/* Wire.endTransmission: 0 ok, 2 address NACK, 3 data NACK, 5 timeout, else error. */
int map_wire_error(uint8_t rc)
{
    switch (rc) {
    case 0: return EG_I2C_OK;
    case 2:
    case 3: return EG_I2C_NACK;
    case 5: return EG_I2C_TIMEOUT;
    default: return EG_I2C_BUS_ERROR;
    }
}

int i2c_write(void *ctx, uint8_t addr7, const uint8_t *data, size_t len)
{
    TwoWire *w = static_cast<Bus *>(ctx)->wire;
    w->beginTransmission(addr7);
    w->write(data, len);
    return map_wire_error(w->endTransmission(true));
}

int i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *out, size_t len)
{
    TwoWire *w = static_cast<Bus *>(ctx)->wire;
    /* The register pointer with a STOP: Arduino-ESP32 2.0.x defers a non-stop write to
     * requestFrom, which returns only a count, so NACK and timeout would look alike.
     * Written with a STOP, endTransmission says which (the BNO055 keeps the pointer). */
    w->beginTransmission(addr7);
    w->write(reg);
    const int rc = map_wire_error(w->endTransmission(true));
    if (rc != EG_I2C_OK) {
        return rc;
    }
    if (w->requestFrom(addr7, len, true) != len) {
        /* It ACKed its address a moment ago: not an absent chip, a stretch beyond the
         * timeout or a disturbed bus. */
        return EG_I2C_TIMEOUT;
    }
    return w->readBytes(out, len) == len ? EG_I2C_OK : EG_I2C_BUS_ERROR;
}

/* Open drain with the input buffer on: in Arduino-ESP32 2.0.x OUTPUT_OPEN_DRAIN alone
 * lacks the INPUT bit (ESP-IDF GPIO_MODE_OUTPUT_OD), and digitalRead then always reads 0;
 * with INPUT it is GPIO_MODE_INPUT_OUTPUT_OD, which reads the pad. */
#define EG_PIN_OPEN_DRAIN (OUTPUT_OPEN_DRAIN | INPUT | PULLUP)

/* The I2C bus clear (UM10204 3.1.16): up to nine SCL pulses until SDA is released, then
 * a STOP, with the pins as open-drain GPIOs; then the controller is started again. */
void i2c_recover(void *ctx)
{
    Bus *b = static_cast<Bus *>(ctx);
    b->wire->end();
    /* Output latches high before the pins become outputs: no low glitch, no spurious
     * START or STOP on the bus. */
    digitalWrite(b->sda, HIGH);
    digitalWrite(b->scl, HIGH);
    pinMode(b->sda, EG_PIN_OPEN_DRAIN);
    pinMode(b->scl, EG_PIN_OPEN_DRAIN);
    delayMicroseconds(5);
    for (int i = 0; i < 9 && digitalRead(b->sda) == LOW; i++) {
        digitalWrite(b->scl, LOW);
        delayMicroseconds(5);
        digitalWrite(b->scl, HIGH);
        const uint32_t t0 = micros();
        while (digitalRead(b->scl) == LOW && micros() - t0 < 1000u) {
        }
        delayMicroseconds(5);
    }
    digitalWrite(b->scl, LOW);
    delayMicroseconds(5);
    digitalWrite(b->sda, LOW);
    delayMicroseconds(5);
    digitalWrite(b->scl, HIGH);
    delayMicroseconds(5);
    digitalWrite(b->sda, HIGH);
    delayMicroseconds(5);
    bus_begin(b);
}

uint32_t clock_now_us(void *) { return static_cast<uint32_t>(esp_timer_get_time()); }

/* Bytes Serial may hold: its TX FIFO. What HardwareSerial buffers is FIFO order, so a
 * SAMPLE handed to it would wait behind everything before it; kept to this window, a
 * SAMPLE waits for at most the window and the frame going out. */
#define EG_ESP32_TX_WINDOW 128
uint8_t g_tx_samples[512]; /* 15 SAMPLEs with their lengths: 150 ms at 100 Hz */
uint8_t g_tx_others[1024]; /* answers, STATUS, IDENTIFY (the largest is 60 bytes) */
eg_txq_t g_txq;
int g_serial_room; /* the most availableForWrite() reported: what an empty Serial takes */

size_t serial_take(void *, const uint8_t *data, size_t len)
{
    const int avail = Serial.availableForWrite();
    g_serial_room = avail > g_serial_room ? avail : g_serial_room;
    const int room = avail - (g_serial_room - EG_ESP32_TX_WINDOW);
    if (room <= 0) {
        return 0;
    }
    return Serial.write(data, len < static_cast<size_t>(room) ? len : static_cast<size_t>(room));
}

void serial_pump() { eg_txq_drain(&g_txq, serial_take, nullptr); }

bool serial_write(void *, const uint8_t *data, size_t len)
{
    const bool queued = eg_txq_put_frame(&g_txq, data, len); /* whole frames or nothing: */
    serial_pump();                                            /* the core counts the drop */
    return queued;
}

const char *nvs_key(uint8_t slot) { return slot == 0 ? "offsets0" : "offsets1"; }

size_t nvs_load(void *, uint8_t slot, uint8_t *buf, size_t cap)
{
    if (slot >= EG_SENSORS || g_prefs.getBytesLength(nvs_key(slot)) == 0) {
        return 0;
    }
    return g_prefs.getBytes(nvs_key(slot), buf, cap);
}

bool nvs_save(void *, uint8_t slot, const uint8_t *buf, size_t len)
{
    return slot < EG_SENSORS && g_prefs.putBytes(nvs_key(slot), buf, len) == len;
}

bool can_send(void *, uint16_t id, const uint8_t *data, uint8_t dlc)
{
    if (!g_can_up || dlc > 8) {
        return false;
    }
    twai_message_t m = {};
    m.identifier = id;
    m.data_length_code = dlc;
    memcpy(m.data, data, dlc);
    return twai_transmit(&m, 0) == ESP_OK; /* queue full: refused, the core counts it */
}

void can_begin(uint8_t node)
{
    twai_general_config_t g = TWAI_GENERAL_CONFIG_DEFAULT(
        static_cast<gpio_num_t>(EG_PIN_CAN_TX), static_cast<gpio_num_t>(EG_PIN_CAN_RX),
        TWAI_MODE_NORMAL);
    g.tx_queue_len = 16; /* an answer to IDENTIFY is a dozen frames */
    g.rx_queue_len = 16;
    const twai_timing_config_t t = TWAI_TIMING_CONFIG_500KBITS();
    /* Single filter: standard id in bits 31..21, RTR bit 20; mask bits set = don't care.
     * Only data frames with exactly our COMMAND id pass. */
    twai_filter_config_t f = {};
    f.acceptance_code = static_cast<uint32_t>(eg_can_id(EG_CAN_F_COMMAND, node)) << 21;
    f.acceptance_mask = ~((0x7FFu << 21) | (1u << 20));
    f.single_filter = true;
    g_can_up = twai_driver_install(&g, &t, &f) == ESP_OK && twai_start() == ESP_OK;
}

void can_poll()
{
    if (!g_can_up) {
        return;
    }
    twai_message_t m;
    while (twai_receive(&m, 0) == ESP_OK) {
        if (!m.extd && !m.rtr) {
            eg_glove_can_rx(&g_glove, static_cast<uint16_t>(m.identifier), m.data,
                            m.data_length_code);
        }
    }
    /* Bus-off (e.g. a shorted bus): start the recovery; restart once it has stopped. */
    twai_status_info_t st;
    if (twai_get_status_info(&st) == ESP_OK) {
        if (st.state == TWAI_STATE_BUS_OFF) {
            twai_initiate_recovery();
        } else if (st.state == TWAI_STATE_STOPPED) {
            twai_start();
        }
    }
}

} // namespace

void setup()
{
    /* No TX ring (HardwareSerial's default in 2.0.x, _txBufferSize 0): Serial holds only
     * the 128-byte FIFO, and serial_take never writes more than availableForWrite(), so
     * a write never blocks. The frames wait in g_txq instead, SAMPLEs first. */
    Serial.setRxBufferSize(512);
    Serial.begin(EG_ESP32_BAUD);
    eg_txq_init(&g_txq, g_tx_samples, sizeof g_tx_samples, g_tx_others, sizeof g_tx_others);
    g_serial_room = Serial.availableForWrite();
    g_prefs.begin("ergoglove", false);

    eg_glove_config_t gc = {};
    gc.clock = eg_clock_t{nullptr, clock_now_us};
    g_gap_clock = gc.clock;
    gc.output = eg_output_t{nullptr, serial_write};
    gc.storage = eg_storage_t{nullptr, nvs_load, nvs_save};
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        bus_begin(&g_bus[s]);
        /* endTransmission returns after its STOP, and the next transfer can START at
         * once: the chip's 2 us between write accesses is kept on top. */
        eg_i2c_gap_init(&g_gap[s], eg_i2c_bus_t{&g_bus[s], i2c_write, i2c_read, i2c_recover},
                        &g_gap_clock);
        gc.bus[s] = eg_i2c_gap_bus(&g_gap[s]);
        /* Address strap low (0x28), placement P1, the breakout's 32.768 kHz crystal. */
        gc.sensor[s] = eg_bno055_config_t{};
        gc.sensor[s].address = EG_BNO055_ADDR_A;
        gc.sensor[s].placement = 1;
        gc.sensor[s].external_crystal = true;
    }
    gc.node_id = EG_ESP32_CAN_NODE;
    if (gc.node_id != 0) {
        can_begin(gc.node_id);
        gc.can = eg_can_t{nullptr, can_send};
    }
    gc.board_name = "esp32";
    eg_glove_init(&g_glove, &gc);
}

void loop()
{
    uint8_t buf[64];
    int n;
    while ((n = Serial.available()) > 0) {
        const size_t got = Serial.readBytes(buf, n < (int)sizeof buf ? n : (int)sizeof buf);
        eg_glove_rx(&g_glove, buf, got);
    }
    can_poll();
    eg_glove_poll(&g_glove);
    serial_pump();
    /* Yield a FreeRTOS tick (1 ms) when the next sample is not due within it. */
    if (eg_glove_idle_us(&g_glove) > 1500u) {
        vTaskDelay(1);
    }
}
