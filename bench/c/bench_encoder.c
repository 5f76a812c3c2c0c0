/*
 * bench_encoder -- the work of putting one sample on the wire, for callgrind to count.
 *   bench_encoder binary N   encode N SAMPLE frames (eg_sample_body + eg_frame_encode)
 *   bench_encoder text N     print the same two quaternions N times as a text line, the
 *                            way a typical Arduino sketch does (Serial.print(q, 4) and
 *                            commas): the baseline
 * Prints the total bytes produced, so that the work cannot be optimised away and the
 * bytes per sample can be read off.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "eg_frame.h"
#include "eg_proto.h"

static void quats(unsigned i, int16_t q[2][4])
{
    /* a smooth, realistic orientation: not constant, so no branch is always taken */
    double a = 0.01 * i, b = 0.013 * i;
    double h[4] = {cos(a / 2), sin(a / 2) * 0.6, sin(a / 2) * 0.8, 0.0};
    double f[4] = {cos(b / 2), 0.0, sin(b / 2) * 0.28, sin(b / 2) * 0.96};
    for (int k = 0; k < 4; k++) {
        q[0][k] = (int16_t)lround(h[k] * 16384.0);
        q[1][k] = (int16_t)lround(f[k] * 16384.0);
    }
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: bench_encoder binary|text N\n");
        return 2;
    }
    const int text = strcmp(argv[1], "text") == 0;
    const unsigned n = (unsigned)strtoul(argv[2], NULL, 10);
    int16_t q[1024][2][4];
    for (unsigned i = 0; i < 1024; i++) {
        quats(i, q[i]);
    }
    unsigned long long bytes = 0;
    uint8_t wire[EG_WIRE_MAX];
    char line[160];
    for (unsigned i = 0; i < n; i++) {
        const int16_t(*s)[4] = q[i & 1023];
        if (text) {
            int len = snprintf(line, sizeof line, "%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f\n",
                               s[0][0] / 16384.0, s[0][1] / 16384.0, s[0][2] / 16384.0,
                               s[0][3] / 16384.0, s[1][0] / 16384.0, s[1][1] / 16384.0,
                               s[1][2] / 16384.0, s[1][3] / 16384.0);
            bytes += (unsigned long long)len;
        } else {
            eg_sample_t m = {.seq = (uint16_t)i, .t_us = i * 10000u};
            uint8_t body[EG_SAMPLE_BODY_LEN];
            for (int k = 0; k < 2; k++) {
                memcpy(m.sensor[k].quat, s[k], sizeof m.sensor[k].quat);
                m.sensor[k].calib_stat = 0xFF;
                m.sensor[k].flags = EG_FLAG_VALID;
            }
            size_t b = eg_sample_body(&m, body);
            bytes += eg_frame_encode(EG_PROTOCOL_VERSION, EG_T_SAMPLE, body, b, wire, sizeof wire);
        }
    }
    printf("%llu\n", bytes);
    return 0;
}
