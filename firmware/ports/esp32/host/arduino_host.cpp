/*
 * arduino_host.cpp -- glove-sim-esp32: firmware/ports/esp32/main.cpp, unchanged, on Linux
 * against a host implementation of exactly the Arduino-ESP32 2.0.14 API it uses
 * (include/: Arduino.h, Wire.h, Preferences.h, esp_timer.h, driver/twai.h), backed by
 * two simulated BNO055s (firmware/sim) and a pty for Serial.
 *
 * What the implementation keeps of the real thing, because main.cpp depends on it:
 *  - GPIO (ESP-IDF gpio_config through __pinMode): a pin reads its pad only with the
 *    input buffer on (mode has the INPUT bit); OUTPUT_OPEN_DRAIN alone
 *    (GPIO_MODE_OUTPUT_OD) reads 0. Open drain drives low or releases; the pad of an I2C
 *    pin is the wired AND of us and the chip (a chip on a hung bus holds SDA low until
 *    SCL pulses, when egsim_bno055_recover runs).
 *  - TwoWire: endTransmission(true) performs the write and returns 0 / 2 (ESP_FAIL, any
 *    NACK) / 5 (ESP_ERR_TIMEOUT) / 4; endTransmission(false) only marks the transfer and
 *    returns 0; requestFrom performs it and returns the byte count, 0 on any error; the
 *    timeout (setTimeOut, default 50 ms) bounds a stuck bus.
 *  - Serial: a TX buffer of setTxBufferSize bytes (at least the 128-byte UART FIFO);
 *    availableForWrite is its free space.
 *  - Preferences: NVS keys in files under --store DIR (else in memory).
 *  - TWAI: with --slcan the pty is a SLCAN (Lawicel) adapter on the glove's CAN bus
 *    instead of Serial (as glove-sim --slcan): frames the host sends that pass the
 *    acceptance filter (ESP-IDF single-filter semantics: code/mask over ID[31:21],
 *    RTR[20], mask bit 1 = don't care) queue for twai_receive, up to rx_queue_len;
 *    twai_transmit sends to the host. Without --slcan it runs on a bus with no other node.
 * Options: --pty, --link PATH, --die-with-parent, --fault S:KIND:AT[:DUR],
 * --store DIR, --seed N, --timing-seed N, --stretch-us N, --t0-us N, --slcan, and the
 * test bench's --rate N, --seq0 N, --truth FILE, --link-drop AT:DUR (as glove-sim's).
 *
 * The test bench, not the board: main.cpp sets its rate and first sequence number as on
 * the board (the core's defaults), so --rate, --seq0 and --truth act on the
 * configuration main.cpp hands to eg_glove_init, which the link wraps
 * (-Wl,--wrap=eg_glove_init, CMakeLists.txt): __wrap_eg_glove_init below changes those
 * fields only when the option is given and passes everything else through. --link-drop
 * is a USB cable pulled out of the board's UART bridge: the pty (and --link) disappear
 * for DUR s, and what the UART sends meanwhile goes nowhere.
 */
#include <Arduino.h>
#include <Preferences.h>
#include <Wire.h>
#include <driver/twai.h>
#include <esp_timer.h>

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string>
#include <map>
#include <vector>
#include <sys/prctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

extern "C" {
#include "eg_glove.h"
#include "egsim_bno055.h"
#include "egsim_motion.h"
void __real_eg_glove_init(eg_glove_t *g, const eg_glove_config_t *cfg);
void __wrap_eg_glove_init(eg_glove_t *g, const eg_glove_config_t *cfg);
}

void setup();
void loop();

namespace {

/* ---- time ---- */
struct timespec g_start;
uint64_t g_t0_us;

uint64_t elapsed_us()
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (uint64_t)(now.tv_sec - g_start.tv_sec) * 1000000u + (uint64_t)((now.tv_nsec - g_start.tv_nsec) / 1000);
}

uint32_t sim_now(void *) { return (uint32_t)(g_t0_us + elapsed_us()); }
eg_clock_t g_clock = {nullptr, sim_now};

void sleep_us(uint32_t us)
{
    struct timespec ts = {(time_t)(us / 1000000u), (long)(us % 1000000u) * 1000L};
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
}
void sim_stall(void *, uint32_t us) { sleep_us(us); }

/* ---- the two sensors ---- */
egsim_bno055_t g_sim[2];
egsim_builtin_motion_t g_motion[2];

/* ---- GPIO ---- */
struct Pin {
    uint8_t mode = 0;
    uint8_t latch = 0;
};
Pin g_pin[64]; /* reset state: input, latch 0 (GPIO_OUT resets to 0) */

TwoWire *bus_of_pin(uint8_t pin, bool *is_sda);
/* What a bus clear did, per controller, reported on stderr when the controller restarts
 * (tests/hil/test_esp32_port_hil.py reads it). */
unsigned g_gpio_pulses[2];
bool g_gpio_sda_high[2];
bool g_gpio_used[2];

bool pad_level(uint8_t pin)
{
    const Pin &p = g_pin[pin];
    const bool output = (p.mode & 0x02) != 0;
    bool level = !(output && p.latch == 0); /* released or driven high: pulled up */
    bool is_sda = false;
    TwoWire *w = bus_of_pin(pin, &is_sda);
    if (w != nullptr && is_sda && g_sim[w->num].hung) {
        level = false; /* the chip holds SDA low */
    }
    return level;
}

/* ---- Serial on a pty (or SLCAN, with --slcan) ---- */
bool g_slcan, g_slcan_open;
std::string g_slcan_line;
std::vector<twai_message_t> g_can_rx;
size_t g_can_rx_cap = 5;
uint32_t g_filter_code, g_filter_mask = 0xFFFFFFFFu;
void slcan_input(const uint8_t *data, size_t n);
void flush_tx();
int g_fd = -1;
int g_slave = -1;
const char *g_link;
double g_drop_at = -1, g_drop_dur;
int g_drop_state; /* 0 before the drop, 1 unplugged, 2 plugged in again */
std::vector<uint8_t> g_tx;
size_t g_tx_cap = 128;
std::vector<uint8_t> g_rx;

void pump_serial()
{
    if (g_fd < 0) {
        g_tx.clear(); /* the cable is out: the UART sends into an unpowered bridge */
        return;
    }
    uint8_t buf[4096];
    ssize_t n;
    while ((n = ::read(g_fd, buf, sizeof buf)) > 0) {
        if (g_slcan) {
            slcan_input(buf, (size_t)n);
        } else {
            g_rx.insert(g_rx.end(), buf, buf + n);
        }
    }
    flush_tx();
}

/* Write what the UART has queued. Never reads: host_send (an SLCAN answer, sent while
 * slcan_input is still parsing a read) must not re-enter the reader, which took bytes that
 * came later ahead of the rest of the outer read and cut the line being parsed short -
 * WRITE_OFFSETS segments arrived out of order or were lost (1 run in 12 of the SLCAN HIL). */
void flush_tx()
{
    if (g_fd < 0) {
        g_tx.clear();
        return;
    }
    ssize_t n;
    while (!g_tx.empty()) {
        n = ::write(g_fd, g_tx.data(), g_tx.size());
        if (n <= 0) {
            if (n < 0 && errno == EIO) {
                g_tx.clear(); /* no one has the port open: the bytes go nowhere */
            }
            break;
        }
        g_tx.erase(g_tx.begin(), g_tx.begin() + n);
    }
}

/* ---- faults (glove-sim's --fault syntax) ---- */
struct Fault {
    unsigned sensor;
    egsim_fault_t kind;
    double at, dur;
    int state;
};
std::vector<Fault> g_faults;

void apply_faults()
{
    const double t = (double)elapsed_us() / 1e6;
    for (Fault &f : g_faults) {
        if (f.state == 0 && t >= f.at) {
            egsim_bno055_set_fault(&g_sim[f.sensor], f.kind);
            f.state = 1;
        }
        if (f.state == 1 && f.dur >= 0 && t >= f.at + f.dur) {
            egsim_bno055_set_fault(&g_sim[f.sensor], EGSIM_FAULT_NONE);
            f.state = 2;
        }
    }
}

/* The pty the host opens, its slave held open in raw mode (as glove-sim: bytes sent
 * before the host opens the port are not mangled, the master never sees a hangup), and
 * --link pointing at it (replaced atomically, so an opener never sees it missing). */
bool open_link()
{
    char name[128];
    if (openpty(&g_fd, &g_slave, name, nullptr, nullptr) != 0) {
        fprintf(stderr, "glove-sim-esp32: openpty: %s\n", strerror(errno));
        return false;
    }
    struct termios tio;
    tcgetattr(g_slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(g_slave, TCSANOW, &tio);
    fcntl(g_fd, F_SETFL, fcntl(g_fd, F_GETFL) | O_NONBLOCK);
    if (g_link != nullptr) {
        std::string tmp = std::string(g_link) + ".tmp" + std::to_string(getpid());
        unlink(tmp.c_str());
        if (symlink(name, tmp.c_str()) != 0 || rename(tmp.c_str(), g_link) != 0) {
            fprintf(stderr, "glove-sim-esp32: symlink %s: %s\n", g_link, strerror(errno));
            return false;
        }
    }
    printf("glove-sim-esp32: serving %s on %s\n", g_slcan ? "SLCAN" : "the glove protocol", name);
    fflush(stdout);
    return true;
}

void close_link()
{
    close(g_fd);
    close(g_slave);
    g_fd = g_slave = -1;
    g_rx.clear(); /* what was in flight is lost with the cable */
    g_tx.clear();
    g_slcan_open = false; /* an unplugged adapter forgets it was open */
    if (g_link != nullptr) {
        unlink(g_link);
    }
}

void link_drop()
{
    const double t = (double)elapsed_us() / 1e6;
    if (g_drop_at < 0) {
        return;
    }
    if (g_drop_state == 0 && t >= g_drop_at) {
        close_link();
        g_drop_state = 1;
    }
    if (g_drop_state == 1 && t >= g_drop_at + g_drop_dur) {
        if (!open_link()) {
            exit(1);
        }
        g_drop_state = 2;
    }
}

eg_glove_t *g_glove_seen; /* what main.cpp passed to eg_glove_init */

/* Between two calls of loop(): a real ESP32 spins in loop() until its next sample is due
 * and nothing preempts it; on a shared Linux host a spinning process is the first to be
 * preempted, and its samples come late. So the host sleeps until then instead, as
 * glove-sim does: at most 1 ms (the driver's polling), woken by input on the pty. */
void wait_for_work()
{
    if (g_glove_seen == nullptr || !g_rx.empty()) {
        return;
    }
    uint32_t idle = eg_glove_idle_us(g_glove_seen);
    idle = idle < 1000u ? idle : 1000u;
    if (idle == 0u) {
        return;
    }
    struct pollfd p = {g_fd, (short)(POLLIN | (g_tx.empty() ? 0 : POLLOUT)), 0};
    struct timespec ts = {0, (long)idle * 1000L};
    if (ppoll(&p, g_fd >= 0 ? 1 : 0, &ts, nullptr) < 0 && errno != EINTR) {
        sleep_us(idle);
    }
}

/* --rate, --seq0, --truth: 0 / false = as main.cpp set it */
unsigned g_rate_hz;
bool g_seq0_set;
unsigned g_seq0;
FILE *g_truth;

/* glove-sim's --truth format: seq t_us, then each sensor's noise-free orientation behind
 * the sample (zeros where the sample is not valid). */
void on_sample(void *, const eg_sample_t *s)
{
    double q[EG_SENSORS][4];
    for (unsigned i = 0; i < EG_SENSORS; i++) {
        if (s->sensor[i].flags & EG_FLAG_VALID) {
            egsim_bno055_last_quat(&g_sim[i], q[i]);
        } else {
            q[i][0] = q[i][1] = q[i][2] = q[i][3] = 0.0;
        }
    }
    fprintf(g_truth, "%u %u %.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", (unsigned)s->seq,
            (unsigned)s->t_us, q[0][0], q[0][1], q[0][2], q[0][3], q[1][0], q[1][1], q[1][2],
            q[1][3]);
}

void background()
{
    apply_faults();
    link_drop();
    pump_serial();
}

volatile sig_atomic_t g_stop;
void on_signal(int) { g_stop = 1; }

const char *g_store;
std::map<std::string, std::vector<uint8_t>> g_nvs;

int map_rc(int rc)
{
    switch (rc) {
    case EG_I2C_OK: return 0;
    case EG_I2C_NACK: return 2;
    case EG_I2C_TIMEOUT: return 5;
    default: return 4;
    }
}

} // namespace

/* ---- Arduino core ---- */
extern "C" {
void pinMode(uint8_t pin, uint8_t mode)
{
    if (pin >= 64) {
        return;
    }
    bool is_sda = false;
    TwoWire *w = bus_of_pin(pin, &is_sda);
    /* An I2C pin made an output while its latch is low pulls the line low at once: on SDA
     * with SCL high that is a START nobody meant (reported, the test looks for it). */
    if (w != nullptr && (mode & 0x02) != 0 && (g_pin[pin].mode & 0x02) == 0 && g_pin[pin].latch == 0) {
        fprintf(stderr, "glove-sim-esp32: bus %u glitch: pin %u driven low by pinMode\n",
                (unsigned)w->num, (unsigned)pin);
    }
    g_pin[pin].mode = mode;
}
void digitalWrite(uint8_t pin, uint8_t val)
{
    if (pin >= 64) {
        return;
    }
    const bool was_low = g_pin[pin].latch == 0 && (g_pin[pin].mode & 0x02) != 0;
    g_pin[pin].latch = val ? 1 : 0;
    bool is_sda = false;
    TwoWire *w = bus_of_pin(pin, &is_sda);
    /* An SCL pulse (low -> released) while the chip holds SDA: it clocks out its byte
     * and lets go (UM10204 3.1.16), which the model's recover stands for. */
    if (w != nullptr && !is_sda && !w->started && was_low && val) {
        g_gpio_pulses[w->num]++;
        if (g_sim[w->num].hung) {
            egsim_bno055_recover(&g_sim[w->num]);
        }
    }
}
int digitalRead(uint8_t pin)
{
    if (pin >= 64 || (g_pin[pin].mode & INPUT) == 0) {
        return LOW; /* input buffer off: the GPIO_IN bit reads 0 */
    }
    const bool high = pad_level(pin);
    bool is_sda = false;
    TwoWire *w = bus_of_pin(pin, &is_sda);
    if (w != nullptr && is_sda && !w->started && high) {
        g_gpio_sda_high[w->num] = true;
    }
    return high ? HIGH : LOW;
}
unsigned long micros() { return (unsigned long)(uint32_t)(g_t0_us + elapsed_us()); }
unsigned long millis() { return (unsigned long)(uint32_t)((g_t0_us + elapsed_us()) / 1000u); }
void delay(uint32_t ms)
{
    sleep_us(ms * 1000u);
    background();
}
void delayMicroseconds(uint32_t us) { sleep_us(us); }
void vTaskDelay(const TickType_t ticks)
{
    sleep_us(ticks * 1000u);
    background();
}
int64_t esp_timer_get_time(void) { return (int64_t)(g_t0_us + elapsed_us()); }
}

/* ---- Stream / HardwareSerial ---- */
int Stream::timedRead()
{
    const unsigned long t0 = millis();
    do {
        int c = read();
        if (c >= 0) {
            return c;
        }
        background();
    } while (millis() - t0 < _timeout);
    return -1;
}
size_t Stream::readBytes(char *buffer, size_t length)
{
    size_t n = 0;
    while (n < length) {
        int c = timedRead();
        if (c < 0) {
            break;
        }
        buffer[n++] = (char)c;
    }
    return n;
}

HardwareSerial::HardwareSerial(int uart_nr) : _uart_nr(uart_nr) {}
void HardwareSerial::begin(unsigned long, uint32_t, int8_t, int8_t, bool, unsigned long, uint8_t) {}
void HardwareSerial::end(bool) {}
int HardwareSerial::available(void)
{
    pump_serial();
    return (int)g_rx.size();
}
int HardwareSerial::availableForWrite(void) { return (int)(g_tx_cap - g_tx.size()); }
int HardwareSerial::peek(void) { return g_rx.empty() ? -1 : g_rx.front(); }
int HardwareSerial::read(void)
{
    if (g_rx.empty()) {
        return -1;
    }
    int c = g_rx.front();
    g_rx.erase(g_rx.begin());
    return c;
}
size_t HardwareSerial::read(uint8_t *buffer, size_t size)
{
    size_t n = size < g_rx.size() ? size : g_rx.size();
    memcpy(buffer, g_rx.data(), n);
    g_rx.erase(g_rx.begin(), g_rx.begin() + (long)n);
    return n;
}
void HardwareSerial::flush(void) { pump_serial(); }
size_t HardwareSerial::write(uint8_t c) { return write(&c, 1); }
size_t HardwareSerial::write(const uint8_t *buffer, size_t size)
{
    if (g_slcan) {
        return size; /* the UART goes to no one: the pty is the CAN adapter */
    }
    /* 2.0.14 blocks until the buffer takes everything; main.cpp checks first */
    while (g_tx_cap - g_tx.size() < size && !g_stop) {
        pump_serial();
        sleep_us(100);
    }
    g_tx.insert(g_tx.end(), buffer, buffer + size);
    pump_serial();
    return size;
}
size_t HardwareSerial::setRxBufferSize(size_t new_size) { return new_size; }
size_t HardwareSerial::setTxBufferSize(size_t new_size)
{
    g_tx_cap = new_size > 128u ? new_size : 128u; /* the UART FIFO comes on top */
    return new_size;
}
HardwareSerial Serial(0);

/* ---- Wire ---- */
TwoWire::TwoWire(uint8_t bus_num) : num(bus_num) {}
TwoWire::~TwoWire() {}
bool TwoWire::setPins(int sda_, int scl_)
{
    sda = sda_;
    scl = scl_;
    return true;
}
bool TwoWire::begin(int sda_, int scl_, uint32_t)
{
    if (sda_ >= 0) {
        sda = sda_;
    }
    if (scl_ >= 0) {
        scl = scl_;
    }
    started = sda >= 0 && scl >= 0;
    if (g_gpio_used[num]) {
        fprintf(stderr, "glove-sim-esp32: bus %u clear: %u SCL pulses, SDA read released: %s\n",
                (unsigned)num, g_gpio_pulses[num], g_gpio_sda_high[num] ? "yes" : "no");
    }
    g_gpio_used[num] = false;
    g_gpio_pulses[num] = 0;
    g_gpio_sda_high[num] = false;
    return started;
}
bool TwoWire::begin(uint8_t, int, int, uint32_t) { return false; /* no slave mode here */ }
bool TwoWire::end()
{
    started = false;
    g_gpio_used[num] = true; /* the pins are GPIOs until the next begin */
    return true;
}
void TwoWire::setTimeOut(uint16_t ms)
{
    timeOutMillis = ms;
    g_sim[num].cfg.stuck_timeout_us = (uint32_t)ms * 1000u;
}
uint16_t TwoWire::getTimeOut() { return timeOutMillis; }
bool TwoWire::setClock(uint32_t) { return true; }
uint32_t TwoWire::getClock() { return 400000u; }
void TwoWire::beginTransmission(uint16_t address)
{
    txAddress = address;
    txLength = 0;
    nonStop = false;
}
void TwoWire::beginTransmission(uint8_t address) { beginTransmission((uint16_t)address); }
void TwoWire::beginTransmission(int address) { beginTransmission((uint16_t)address); }
uint8_t TwoWire::endTransmission(bool sendStop)
{
    if (!started) {
        return 4;
    }
    if (!sendStop) {
        nonStop = true;
        return 0;
    }
    return (uint8_t)map_rc(egsim_bno055_write(&g_sim[num], (uint8_t)txAddress, txBuffer, txLength));
}
uint8_t TwoWire::endTransmission(void) { return endTransmission(true); }
size_t TwoWire::requestFrom(uint8_t address, size_t len, bool)
{
    rxIndex = rxLength = 0;
    if (!started || len > sizeof rxBuffer) {
        return 0;
    }
    /* With a pending non-stop write its first byte is the register; after a plain write,
     * the chip's pointer is where that write left it (the model reads from `reg`). */
    uint8_t reg = txLength > 0 ? txBuffer[0] : 0;
    nonStop = false;
    if (egsim_bno055_read(&g_sim[num], address, reg, rxBuffer, len) == EG_I2C_OK) {
        rxLength = len;
    }
    return rxLength;
}
size_t TwoWire::requestFrom(uint16_t address, size_t size, bool sendStop) { return requestFrom((uint8_t)address, size, sendStop); }
uint8_t TwoWire::requestFrom(uint16_t address, uint8_t size, bool sendStop) { return (uint8_t)requestFrom((uint8_t)address, (size_t)size, sendStop); }
uint8_t TwoWire::requestFrom(uint16_t address, uint8_t size, uint8_t sendStop) { return (uint8_t)requestFrom((uint8_t)address, (size_t)size, sendStop != 0); }
uint8_t TwoWire::requestFrom(uint16_t address, uint8_t size) { return (uint8_t)requestFrom((uint8_t)address, (size_t)size, true); }
uint8_t TwoWire::requestFrom(uint8_t address, uint8_t size, uint8_t sendStop) { return (uint8_t)requestFrom(address, (size_t)size, sendStop != 0); }
uint8_t TwoWire::requestFrom(uint8_t address, uint8_t size) { return (uint8_t)requestFrom(address, (size_t)size, true); }
uint8_t TwoWire::requestFrom(int address, int size, int sendStop) { return (uint8_t)requestFrom((uint8_t)address, (size_t)size, sendStop != 0); }
uint8_t TwoWire::requestFrom(int address, int size) { return (uint8_t)requestFrom((uint8_t)address, (size_t)size, true); }
size_t TwoWire::write(uint8_t c)
{
    if (txLength >= sizeof txBuffer) {
        return 0;
    }
    txBuffer[txLength++] = c;
    return 1;
}
size_t TwoWire::write(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        if (!write(data[i])) {
            return i;
        }
    }
    return n;
}
int TwoWire::available(void) { return (int)(rxLength - rxIndex); }
int TwoWire::read(void) { return rxIndex < rxLength ? rxBuffer[rxIndex++] : -1; }
int TwoWire::peek(void) { return rxIndex < rxLength ? rxBuffer[rxIndex] : -1; }
void TwoWire::flush(void) { rxIndex = rxLength = txLength = 0; }
TwoWire Wire(0);
TwoWire Wire1(1);

namespace {
TwoWire *bus_of_pin(uint8_t pin, bool *is_sda)
{
    for (TwoWire *w : {&Wire, &Wire1}) {
        if (w->sda == pin || w->scl == pin) {
            *is_sda = w->sda == pin;
            return w;
        }
    }
    return nullptr;
}
} // namespace

/* ---- Preferences ---- */
Preferences::Preferences() : _started(false), _readOnly(false), _name{} {}
Preferences::~Preferences() {}
bool Preferences::begin(const char *name, bool readOnly, const char *)
{
    if (name == nullptr || strlen(name) > 15) {
        return false; /* NVS namespaces are at most 15 characters */
    }
    snprintf(_name, sizeof _name, "%s", name);
    _readOnly = readOnly;
    _started = true;
    return true;
}
void Preferences::end() { _started = false; }
bool Preferences::clear() { return _started && !_readOnly; }
bool Preferences::remove(const char *) { return _started && !_readOnly; }

static std::string nvs_path(const char *ns, const char *key)
{
    return std::string(g_store) + "/" + ns + "." + key;
}

size_t Preferences::putBytes(const char *key, const void *value, size_t len)
{
    if (!_started || _readOnly || key == nullptr || strlen(key) > 15 || value == nullptr) {
        return 0;
    }
    const uint8_t *v = static_cast<const uint8_t *>(value);
    if (g_store == nullptr) {
        g_nvs[std::string(_name) + "." + key] = std::vector<uint8_t>(v, v + len);
        return len;
    }
    const std::string p = nvs_path(_name, key), tmp = p + ".tmp";
    FILE *f = fopen(tmp.c_str(), "wb");
    if (f == nullptr) {
        return 0;
    }
    const bool ok = fwrite(v, 1, len, f) == len;
    if (fclose(f) != 0 || !ok || rename(tmp.c_str(), p.c_str()) != 0) {
        return 0;
    }
    return len;
}
size_t Preferences::getBytesLength(const char *key)
{
    uint8_t buf[256];
    return getBytes(key, buf, sizeof buf);
}
size_t Preferences::getBytes(const char *key, void *buf, size_t maxLen)
{
    if (!_started || key == nullptr) {
        return 0;
    }
    if (g_store == nullptr) {
        auto it = g_nvs.find(std::string(_name) + "." + key);
        if (it == g_nvs.end() || it->second.size() > maxLen) {
            return 0; /* NVS: a blob larger than the buffer is not read */
        }
        memcpy(buf, it->second.data(), it->second.size());
        return it->second.size();
    }
    FILE *f = fopen(nvs_path(_name, key).c_str(), "rb");
    if (f == nullptr) {
        return 0;
    }
    std::vector<uint8_t> data(maxLen + 1);
    const size_t n = fread(data.data(), 1, maxLen + 1, f);
    fclose(f);
    if (n > maxLen) {
        return 0;
    }
    memcpy(buf, data.data(), n);
    return n;
}

/* ---- TWAI, on the SLCAN adapter or a bus with no other node ---- */
static bool g_twai_installed, g_twai_running;
static uint32_t g_twai_sent;

static void host_send(const char *text)
{
    g_tx.insert(g_tx.end(), text, text + strlen(text));
    flush_tx();
}

namespace {
bool parse_hex(const char *p, size_t n, unsigned long *out)
{
    unsigned long v = 0;
    for (size_t i = 0; i < n; i++) {
        const char c = p[i];
        const int d = (c >= '0' && c <= '9') ? c - '0' : (c >= 'A' && c <= 'F') ? c - 'A' + 10
                    : (c >= 'a' && c <= 'f') ? c - 'a' + 10 : -1;
        if (d < 0) {
            return false;
        }
        v = v * 16u + (unsigned long)d;
    }
    *out = v;
    return true;
}

/* A frame from the host, onto the bus: the controller takes it if its filter passes. */
void bus_to_twai(uint32_t id, const uint8_t *data, uint8_t dlc)
{
    const uint32_t word = (id << 21) | ((dlc > 0 ? data[0] : 0u) << 8) | (dlc > 1 ? data[1] : 0u);
    if (!g_twai_running || ((word ^ g_filter_code) & ~g_filter_mask & 0xFFE00000u) != 0u) {
        return; /* filtered out in hardware (we compare ID and RTR only) */
    }
    if (g_can_rx.size() >= g_can_rx_cap) {
        return; /* rx queue full: lost, as the driver's rx_missed_count */
    }
    twai_message_t m = {};
    m.identifier = id;
    m.data_length_code = dlc;
    memcpy(m.data, data, dlc);
    g_can_rx.push_back(m);
}

void slcan_command(const std::string &l)
{
    const size_t n = l.size();
    if (n == 0) {
        host_send("\r");
        return;
    }
    switch (l[0]) {
    case 'S': host_send(!g_slcan_open ? "\r" : "\a"); return;
    case 'O': case 'L': g_slcan_open = true; host_send("\r"); return;
    case 'C': g_slcan_open = false; host_send("\r"); return;
    case 'V': host_send("V1013\r"); return;
    case 'N': host_send("NEG01\r"); return;
    case 'F': host_send("F00\r"); return;
    case 'Z': case 'M': case 'm': case 'X': case 'W': case 'Q': case 's': host_send("\r"); return;
    case 't': {
        unsigned long id, dlc, v;
        if (!g_slcan_open || n < 5 || !parse_hex(&l[1], 3, &id) || !parse_hex(&l[4], 1, &dlc) ||
            dlc > 8 || n != 5 + 2 * dlc) {
            break;
        }
        uint8_t data[8];
        for (unsigned long i = 0; i < dlc; i++) {
            if (!parse_hex(&l[5 + 2 * i], 2, &v)) {
                host_send("\a");
                return;
            }
            data[i] = (uint8_t)v;
        }
        bus_to_twai((uint32_t)id, data, (uint8_t)dlc);
        host_send("z\r");
        return;
    }
    case 'T': case 'r': case 'R':
        if (g_slcan_open) {
            host_send(l[0] == 'T' ? "Z\r" : "z\r"); /* not the glove's: on the bus, ignored */
            return;
        }
        break;
    default:
        break;
    }
    host_send("\a");
}
void slcan_input(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        const char c = (char)data[i];
        if (c == '\r') {
            slcan_command(g_slcan_line);
            g_slcan_line.clear();
        } else if (g_slcan_line.size() < 64) {
            g_slcan_line.push_back(c);
        }
    }
}
} // namespace
extern "C" {
esp_err_t twai_driver_install(const twai_general_config_t *g, const twai_timing_config_t *t,
                              const twai_filter_config_t *f)
{
    if (g == nullptr || t == nullptr || f == nullptr) {
        return ESP_ERR_INVALID_ARG;
    }
    if (g_twai_installed) {
        return ESP_ERR_INVALID_STATE;
    }
    if (g->rx_queue_len == 0) {
        return ESP_ERR_INVALID_ARG;
    }
    g_can_rx_cap = g->rx_queue_len;
    g_filter_code = f->acceptance_code;
    g_filter_mask = f->acceptance_mask;
    g_twai_installed = true;
    return ESP_OK;
}
esp_err_t twai_start(void)
{
    if (!g_twai_installed || g_twai_running) {
        return ESP_ERR_INVALID_STATE;
    }
    g_twai_running = true;
    return ESP_OK;
}
esp_err_t twai_transmit(const twai_message_t *m, TickType_t)
{
    if (!g_twai_running) {
        return ESP_ERR_INVALID_STATE;
    }
    if (m == nullptr || m->data_length_code > 8) {
        return ESP_ERR_INVALID_ARG;
    }
    g_twai_sent++;
    if (g_slcan && g_slcan_open) {
        static const char HEX[] = "0123456789ABCDEF";
        char line[32];
        size_t k = 0;
        line[k++] = 't';
        line[k++] = HEX[(m->identifier >> 8) & 0x7u];
        line[k++] = HEX[(m->identifier >> 4) & 0xFu];
        line[k++] = HEX[m->identifier & 0xFu];
        line[k++] = HEX[m->data_length_code];
        for (unsigned i = 0; i < m->data_length_code; i++) {
            line[k++] = HEX[m->data[i] >> 4];
            line[k++] = HEX[m->data[i] & 0xFu];
        }
        line[k++] = '\r';
        line[k] = '\0';
        host_send(line);
    }
    return ESP_OK;
}
esp_err_t twai_receive(twai_message_t *m, TickType_t)
{
    if (!g_twai_running) {
        return ESP_ERR_INVALID_STATE;
    }
    pump_serial();
    if (g_can_rx.empty() || m == nullptr) {
        return ESP_ERR_TIMEOUT;
    }
    *m = g_can_rx.front();
    g_can_rx.erase(g_can_rx.begin());
    return ESP_OK;
}
esp_err_t twai_get_status_info(twai_status_info_t *st)
{
    if (!g_twai_installed || st == nullptr) {
        return ESP_ERR_INVALID_STATE;
    }
    *st = twai_status_info_t{};
    st->state = g_twai_running ? TWAI_STATE_RUNNING : TWAI_STATE_STOPPED;
    return ESP_OK;
}
esp_err_t twai_initiate_recovery(void) { return ESP_ERR_INVALID_STATE; }
}

/* ---- main ---- */
static bool parse_fault(const char *arg, Fault *f)
{
    char buf[128];
    snprintf(buf, sizeof buf, "%s", arg);
    char *save = nullptr;
    char *s = strtok_r(buf, ":", &save), *k = strtok_r(nullptr, ":", &save);
    char *at = strtok_r(nullptr, ":", &save), *dur = strtok_r(nullptr, ":", &save);
    if (s == nullptr || k == nullptr || at == nullptr || strtok_r(nullptr, ":", &save) != nullptr) {
        return false;
    }
    if (strcmp(s, "hand") == 0) {
        f->sensor = 0;
    } else if (strcmp(s, "forearm") == 0) {
        f->sensor = 1;
    } else {
        return false;
    }
    static const struct { const char *name; egsim_fault_t kind; } kinds[] = {
        {"nack", EGSIM_FAULT_NACK}, {"stuck", EGSIM_FAULT_STUCK}, {"zeros", EGSIM_FAULT_ZEROS},
        {"reset", EGSIM_FAULT_RESET}, {"unplug", EGSIM_FAULT_UNPLUG},
        {"syserr", EGSIM_FAULT_SYS_ERROR}, {"wedged", EGSIM_FAULT_WEDGED},
    };
    bool found = false;
    for (const auto &kd : kinds) {
        if (strcmp(k, kd.name) == 0) {
            f->kind = kd.kind;
            found = true;
        }
    }
    char *end = nullptr;
    f->at = strtod(at, &end);
    if (!found || *end != '\0' || f->at < 0) {
        return false;
    }
    f->dur = -1;
    if (dur != nullptr) {
        f->dur = strtod(dur, &end);
        if (*end != '\0' || f->dur < 0) {
            return false;
        }
    }
    f->state = 0;
    return true;
}

extern "C" void __wrap_eg_glove_init(eg_glove_t *g, const eg_glove_config_t *cfg)
{
    eg_glove_config_t c = *cfg;
    if (g_rate_hz != 0) {
        c.rate_hz = (uint16_t)g_rate_hz;
    }
    if (g_seq0_set) {
        c.first_seq = (uint16_t)g_seq0;
    }
    if (g_truth != nullptr) {
        c.on_sample = on_sample;
        c.on_sample_ctx = nullptr;
    }
    g_glove_seen = g;
    __real_eg_glove_init(g, &c);
}

static bool parse_u64(const char *s, uint64_t *out)
{
    char *end = nullptr;
    errno = 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno != 0 || end == s || *end != '\0' || s[0] == '-') {
        return false;
    }
    *out = v;
    return true;
}

int main(int argc, char **argv)
{
    bool die_with_parent = false, timing = false;
    uint64_t seed = 1, timing_seed = 0, stretch = 100, t0 = 0, u = 0;
    const char *truth = nullptr;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : nullptr;
        bool ok = true;
        if (strcmp(a, "--pty") == 0) {
            continue;
        } else if (strcmp(a, "--slcan") == 0) {
            g_slcan = true;
            continue;
        } else if (strcmp(a, "--die-with-parent") == 0) {
            die_with_parent = true;
            continue;
        } else if (v == nullptr) {
            ok = false;
        } else if (strcmp(a, "--link") == 0) {
            g_link = v;
        } else if (strcmp(a, "--rate") == 0) {
            ok = parse_u64(v, &u) && u >= EG_RATE_MIN_HZ && u <= EG_RATE_MAX_HZ;
            g_rate_hz = (unsigned)u;
        } else if (strcmp(a, "--seq0") == 0) {
            ok = parse_u64(v, &u) && u <= 65535u;
            g_seq0 = (unsigned)u;
            g_seq0_set = true;
        } else if (strcmp(a, "--truth") == 0) {
            truth = v;
        } else if (strcmp(a, "--link-drop") == 0) {
            char *end = nullptr;
            g_drop_at = strtod(v, &end);
            ok = *end == ':' && g_drop_at >= 0;
            if (ok) {
                const char *d = end + 1;
                g_drop_dur = strtod(d, &end);
                ok = end != d && *end == '\0' && g_drop_dur >= 0;
            }
        } else if (strcmp(a, "--store") == 0) {
            g_store = v;
        } else if (strcmp(a, "--fault") == 0) {
            Fault f;
            ok = g_faults.size() < 32 && parse_fault(v, &f);
            if (ok) {
                g_faults.push_back(f);
            }
        } else if (strcmp(a, "--seed") == 0) {
            ok = parse_u64(v, &seed);
        } else if (strcmp(a, "--timing-seed") == 0) {
            ok = parse_u64(v, &timing_seed);
            timing = true;
        } else if (strcmp(a, "--stretch-us") == 0) {
            ok = parse_u64(v, &stretch) && stretch <= 100000u;
        } else if (strcmp(a, "--t0-us") == 0) {
            ok = parse_u64(v, &t0);
        } else {
            ok = false;
        }
        if (!ok) {
            fprintf(stderr, "glove-sim-esp32: bad or unsupported option %s%s%s\n", a, v ? " " : "", v ? v : "");
            return 2;
        }
        i++;
    }
    if (die_with_parent) {
        prctl(PR_SET_PDEATHSIG, SIGTERM);
    }
    if (truth != nullptr && (g_truth = fopen(truth, "w")) == nullptr) {
        fprintf(stderr, "glove-sim-esp32: cannot write --truth %s: %s\n", truth, strerror(errno));
        return 1;
    }
    clock_gettime(CLOCK_MONOTONIC, &g_start);
    g_t0_us = t0;
    for (unsigned s = 0; s < 2; s++) {
        egsim_bno055_config_t sc;
        egsim_bno055_config_defaults(&sc);
        sc.clock = &g_clock;
        sc.stall = sim_stall;
        sc.stretch_us = (uint32_t)stretch;
        sc.seed = seed * 2u + s;
        if (timing) {
            egsim_bno055_draw_timing(&sc, timing_seed * 2u + s); /* as glove-sim */
            fprintf(stderr, "glove-sim-esp32: timing seed %llu, %s: t_por %u us, first fused output %u us, "
                    "stretch %u..%u us\n", (unsigned long long)timing_seed, s == 0 ? "hand" : "forearm",
                    sc.t_por_us, sc.fusion_start_us, sc.stretch_us, sc.stretch_max_us);
        }
        egsim_builtin_motion_defaults(&g_motion[s], s == 0 ? 1u : 0u); /* as glove-sim */
        sc.motion = egsim_motion_builtin(&g_motion[s]);
        egsim_bno055_init(&g_sim[s], &sc);
    }
    if (!open_link()) {
        return 1;
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);
    setup();
    while (!g_stop) {
        background();
        wait_for_work();
        loop();
    }
    if (g_link != nullptr) {
        unlink(g_link);
    }
    if (g_truth != nullptr) {
        fclose(g_truth);
    }
    for (unsigned s = 0; s < 2; s++) {
        /* What the chips saw of the idle time between writes (tests/hil checks it). */
        const egsim_bno055_counters_t *c = egsim_bno055_counters(&g_sim[s]);
        fprintf(stderr, "glove-sim-esp32: %s: %u writes, %u sooner than t_IDLE_wacc\n",
                s == 0 ? "hand" : "forearm", (unsigned)c->writes, (unsigned)c->writes_too_soon);
    }
    return 0;
}
