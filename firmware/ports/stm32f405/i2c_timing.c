/*
 * i2c_timing.c -- CR2.FREQ, CCR and TRISE for a bus speed (RM0090 section 27.6.8-9).
 * Pure arithmetic, also built for the host by tests/firmware.
 */
#include "i2c.h"

i2c_timing_t i2c_timing(uint32_t pclk_hz, uint32_t speed_hz)
{
    i2c_timing_t t;
    const uint32_t mhz = pclk_hz / 1000000u;
    t.cr2_freq = mhz;
    if (speed_hz <= 100000u) {
        /* Standard mode: T_high = T_low = CCR * T_pclk; rise time 1000 ns. */
        uint32_t ccr = (pclk_hz + 2u * speed_hz - 1u) / (2u * speed_hz);
        t.ccr = ccr < 4u ? 4u : ccr;
        t.trise = mhz + 1u;
    } else {
        /* Fast mode, DUTY = 0: T_low = 2 T_high = 2 CCR T_pclk; rise time 300 ns. Round
         * CCR up so that the bus never runs faster than asked. */
        uint32_t ccr = (pclk_hz + 3u * speed_hz - 1u) / (3u * speed_hz);
        t.ccr = I2C_CCR_FS | (ccr < 1u ? 1u : ccr);
        t.trise = mhz * 300u / 1000u + 1u;
    }
    return t;
}
