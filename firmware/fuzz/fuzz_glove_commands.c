/* libFuzzer: the whole command path of the glove (receiver, parser, handlers) fed
 * arbitrary bytes, with sensors that never answer. Every frame the glove sends back must
 * itself be a valid frame; the glove must never stall or overflow. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "eg_frame.h"
#include "eg_glove.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static uint32_t t_us;
static eg_rx_t reply_rx;

static uint32_t now(void *ctx) { (void)ctx; return t_us; }
static int nack_write(void *ctx, uint8_t a, const uint8_t *d, size_t n)
{
    (void)ctx; (void)a; (void)d; (void)n;
    return EG_I2C_NACK;
}
static int nack_read(void *ctx, uint8_t a, uint8_t r, uint8_t *o, size_t n)
{
    (void)ctx; (void)a; (void)r; (void)o; (void)n;
    return EG_I2C_NACK;
}
static bool out(void *ctx, const uint8_t *d, size_t n)
{
    (void)ctx;
    for (size_t i = 0; i < n; i++) {
        eg_rx_event_t ev = eg_rx_push(&reply_rx, d[i]);
        if (ev != EG_RX_NONE && ev != EG_RX_FRAME) {
            abort(); /* the glove sent something that is not a valid frame */
        }
    }
    return true;
}
static bool can_out(void *ctx, uint16_t id, const uint8_t *d, uint8_t dlc)
{
    (void)ctx;
    (void)d;
    if (dlc > 8 || id > 0x7FF || (id & 0x7F) != 1) {
        abort(); /* never an invalid frame, never another node's id */
    }
    return true;
}

static size_t load(void *ctx, uint8_t slot, uint8_t *buf, size_t cap)
{
    (void)ctx; (void)slot; (void)buf; (void)cap;
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static eg_glove_t g;
    eg_glove_config_t cfg = {0};
    t_us = 0xFFFFF000u; /* near the clock's wrap */
    eg_rx_init(&reply_rx, true);
    cfg.clock = (eg_clock_t){.now_us = now};
    cfg.output = (eg_output_t){.write = out};
    cfg.storage = (eg_storage_t){.load = load};
    for (int s = 0; s < 2; s++) {
        cfg.bus[s] = (eg_i2c_bus_t){.write = nack_write, .read = nack_read};
        cfg.sensor[s] = (eg_bno055_config_t){.address = 0x28, .placement = 1};
    }
    cfg.board_name = "fuzz";
    cfg.can = (eg_can_t){.send = can_out};
    cfg.node_id = 1;
    eg_glove_init(&g, &cfg);
    /* The first byte picks the link: even -> serial bytes, odd -> CAN frames made of
     * 11 bytes each (2 id, 1 dlc, 8 data), ids aimed at the glove half of the time. */
    const int via_can = size > 0 && (data[0] & 1u);
    for (size_t i = 1; i < size; i += via_can ? 11 : 7) {
        size_t n = size - i < (via_can ? 11u : 7u) ? size - i : (via_can ? 11u : 7u);
        if (via_can) {
            uint8_t d[8] = {0};
            uint16_t id = n > 1 ? (uint16_t)((data[i] | data[i + 1] << 8) & 0x7FF) : 0;
            if (id & 0x400) {
                id = (uint16_t)(0x080 | 1); /* the glove's COMMAND id */
            }
            uint8_t dlc = n > 2 ? (uint8_t)(data[i + 2] % 9) : 0;
            for (size_t k = 0; k < 8 && 3 + k < n; k++) {
                d[k] = data[i + 3 + k];
            }
            eg_glove_can_rx(&g, id, d, dlc);
        } else {
            eg_glove_rx(&g, data + i, n);
        }
        t_us += 1500u;
        eg_glove_poll(&g);
    }
    return 0;
}
