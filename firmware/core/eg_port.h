/*
 * eg_port.h -- the small interfaces through which the ergoglove core meets a board.
 *
 * The core (everything named eg_*) holds no board headers, allocates nothing and has no
 * globals: a port fills these structs with callbacks and passes them in. Every callback
 * gets back the `ctx` pointer it was registered with.
 */
#ifndef EG_PORT_H
#define EG_PORT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Result of an I2C transfer. Negative values are failures. */
typedef enum {
    EG_I2C_OK = 0,
    EG_I2C_NACK = -1,      /* address or data not acknowledged (unplugged, in reset) */
    EG_I2C_TIMEOUT = -2,   /* clock held low past the port's transfer timeout (hung) */
    EG_I2C_BUS_ERROR = -3, /* arbitration lost, bus error, anything else */
} eg_i2c_result_t;

/*
 * One I2C bus. Each BNO055 gets its own bus instance so that a sensor that hangs its bus
 * never blocks the other one. Every call must return within the port's transfer timeout
 * (the BNO055 stretches the clock, so that timeout must exceed its stretch; ports use a
 * few milliseconds).
 */
typedef struct eg_i2c_bus {
    void *ctx;
    /* Write `len` bytes to the 7-bit address: data[0] is the register address, the rest
     * the values written from it on (the BNO055 auto-increments). */
    int (*write)(void *ctx, uint8_t addr7, const uint8_t *data, size_t len);
    /* Write register address `reg`, repeated start, read `len` bytes into `out`. */
    int (*read)(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *out, size_t len);
    /* Optional (may be NULL): free a bus that a slave holds low (clock SCL until SDA is
     * released, then a STOP) and reset the controller. */
    void (*recover)(void *ctx);
} eg_i2c_bus_t;

/* Monotonic microsecond clock. It wraps at 2^32; the core compares times modulo 2^32. */
typedef struct eg_clock {
    void *ctx;
    uint32_t (*now_us)(void *ctx);
} eg_clock_t;

/*
 * Byte output (serial/USB). `write` takes a whole encoded frame or nothing: it returns
 * true if all `len` bytes were queued, false if there was no room (the core then counts
 * the frame as dropped; it never sends half a frame).
 */
typedef struct eg_output {
    void *ctx;
    bool (*write)(void *ctx, const uint8_t *data, size_t len);
} eg_output_t;

/*
 * Persistent storage of small records (calibration offsets), one slot per sensor.
 * The core formats, versions and checksums the record; the port only stores bytes
 * (a flash sector, NVS, a file). `load` returns the number of bytes read (0 if the slot
 * is empty or unreadable); `save` returns true on success. Either may be NULL.
 */
typedef struct eg_storage {
    void *ctx;
    size_t (*load)(void *ctx, uint8_t slot, uint8_t *buf, size_t cap);
    bool (*save)(void *ctx, uint8_t slot, const uint8_t *buf, size_t len);
} eg_storage_t;

/*
 * Classic CAN 2.0A (11-bit identifiers, DLC 0..8), the glove's second link (SPEC.md
 * section 7). `send` queues one frame and returns false if the controller's transmit
 * mailboxes/queue are full (the core counts the frame as dropped). Received frames are
 * passed to eg_glove_can_rx() by the port. Leave `send` NULL on a board without CAN.
 */
typedef struct eg_can {
    void *ctx;
    bool (*send)(void *ctx, uint16_t id, const uint8_t *data, uint8_t dlc);
} eg_can_t;

/* True if time `a` is at or after time `b`, for a clock that wraps at 2^32 (valid while
 * the two are less than 2^31 us, about 35 minutes, apart). */
static inline bool eg_time_reached(uint32_t a, uint32_t b) { return (int32_t)(a - b) >= 0; }

#ifdef __cplusplus
}
#endif
#endif /* EG_PORT_H */
