/*
 * bench_encoder -- the work of putting one sample on the wire, three ways, for counting
 * instructions on the Cortex-M4 (QEMU, bench/bench_firmware.py) and bytes on the host.
 *
 *   binary     eg_sample_body + eg_frame_encode: the SAMPLE frame (encode, CRC, COBS)
 *   printfloat the same fields as an Arduino-style text line, the quaternions printed the
 *              way Arduino's Print::printFloat(double, 4) does it (round by 0.5e-4, the
 *              integer part with printNumber, then one digit at a time), the integers
 *              with Print::printNumber: "seq,t_us,w,x,y,z,calib,flags,w,x,y,z,calib,flags\n"
 *   intline    the same line with the raw int16 quaternions as integers (no floats)
 *
 * Output goes to RAM in every mode (what Serial.write would copy is not counted).
 * Hosted build: `bench_encoder MODE N` prints the total bytes produced.
 * EG_BENCH_M4 build: bare metal for qemu-system-arm -M netduinoplus2 (STM32F405,
 * Cortex-M4); the mode and N are words QEMU's loader writes into .noinit before the CPU
 * starts, and the program ends with a semihosting SYS_EXIT, so the instruction count of
 * a run is everything QEMU executed.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "eg_frame.h"
#include "eg_proto.h"

enum { MODE_BINARY = 0, MODE_PRINTFLOAT = 1, MODE_INTLINE = 2 };

static void quats(unsigned i, int16_t q[2][4])
{
    /* a smooth, realistic orientation: not constant, so no branch is always taken */
    float a = 0.01f * (float)(i & 1023u), b = 0.013f * (float)(i & 1023u);
    float h[4] = {cosf(a / 2), sinf(a / 2) * 0.6f, sinf(a / 2) * 0.8f, 0.0f};
    float f[4] = {cosf(b / 2), 0.0f, sinf(b / 2) * 0.28f, sinf(b / 2) * 0.96f};
    for (int k = 0; k < 4; k++) {
        q[0][k] = (int16_t)lroundf(h[k] * 16384.0f);
        q[1][k] = (int16_t)lroundf(f[k] * 16384.0f);
    }
}

/* ---- Arduino's Print algorithms (Print.cpp), written out for a RAM buffer ---- */
typedef struct {
    char *p;
} out_t;

static void print_char(out_t *o, char c) { *o->p++ = c; }

static void print_number(out_t *o, unsigned long n) /* Print::printNumber(n, 10) */
{
    char buf[8 * sizeof(long) + 1];
    char *str = &buf[sizeof(buf) - 1];
    *str = '\0';
    do {
        char c = (char)(n % 10u);
        n /= 10u;
        *--str = (char)(c + '0');
    } while (n);
    size_t len = strlen(str);
    memcpy(o->p, str, len);
    o->p += len;
}

static void print_long(out_t *o, long n) /* Print::print(long, DEC) */
{
    if (n < 0) {
        print_char(o, '-');
        print_number(o, (unsigned long)-n);
    } else {
        print_number(o, (unsigned long)n);
    }
}

static void print_float(out_t *o, double number, uint8_t digits) /* Print::printFloat */
{
    if (isnan(number)) {
        memcpy(o->p, "nan", 3);
        o->p += 3;
        return;
    }
    if (number < 0.0) {
        print_char(o, '-');
        number = -number;
    }
    double rounding = 0.5;
    for (uint8_t i = 0; i < digits; ++i) {
        rounding /= 10.0;
    }
    number += rounding;
    unsigned long int_part = (unsigned long)number;
    double remainder = number - (double)int_part;
    print_number(o, int_part);
    if (digits > 0) {
        print_char(o, '.');
    }
    while (digits-- > 0) {
        remainder *= 10.0;
        unsigned int to_print = (unsigned int)remainder;
        print_number(o, to_print);
        remainder -= to_print;
    }
}

static size_t encode_one(int mode, unsigned i, const int16_t s[2][4], uint8_t *wire,
                         size_t cap)
{
    if (mode == MODE_BINARY) {
        eg_sample_t m = {.seq = (uint16_t)i, .t_us = i * 10000u};
        uint8_t body[EG_SAMPLE_BODY_LEN];
        for (int k = 0; k < 2; k++) {
            memcpy(m.sensor[k].quat, s[k], sizeof m.sensor[k].quat);
            m.sensor[k].calib_stat = 0xFF;
            m.sensor[k].flags = EG_FLAG_VALID;
        }
        size_t b = eg_sample_body(&m, body);
        return eg_frame_encode(EG_PROTOCOL_VERSION, EG_T_SAMPLE, body, b, wire, cap);
    }
    out_t o = {(char *)wire};
    print_number(&o, (uint16_t)i);
    print_char(&o, ',');
    print_number(&o, i * 10000u);
    for (int k = 0; k < 2; k++) {
        for (int c = 0; c < 4; c++) {
            print_char(&o, ',');
            if (mode == MODE_PRINTFLOAT) {
                print_float(&o, s[k][c] / 16384.0, 4);
            } else {
                print_long(&o, s[k][c]);
            }
        }
        print_char(&o, ',');
        print_number(&o, 0xFFu);
        print_char(&o, ',');
        print_number(&o, EG_FLAG_VALID);
    }
    print_char(&o, '\n');
    return (size_t)(o.p - (char *)wire);
}

static unsigned long long run(int mode, unsigned n)
{
    static int16_t q[64][2][4];
    for (unsigned i = 0; i < 64; i++) {
        quats(i * 16u, q[i]);
    }
    unsigned long long bytes = 0;
    static uint8_t wire[160];
    for (unsigned i = 0; i < n; i++) {
        bytes += encode_one(mode, i, (const int16_t(*)[4])q[i & 63u], wire, sizeof wire);
    }
    return bytes;
}

#ifdef EG_BENCH_M4
/* Written by QEMU's loader (-device loader,addr=&g_bench_args,data=...) before reset. */
__attribute__((section(".noinit"), used)) volatile uint32_t g_bench_args[2]; /* mode, n */
volatile unsigned long long g_bench_bytes;

static void semihosting_exit(void)
{
    /* SYS_EXIT (0x18) with ADP_Stopped_ApplicationExit: QEMU ends the run */
    register uint32_t r0 __asm("r0") = 0x18u;
    register uint32_t r1 __asm("r1") = 0x20026u;
    __asm volatile("bkpt 0xab" : : "r"(r0), "r"(r1) : "memory");
}

int main(void)
{
    g_bench_bytes = run((int)g_bench_args[0], g_bench_args[1]);
    semihosting_exit();
    for (;;) {
    }
}
#else
#include <stdio.h>
#include <stdlib.h>

int main(int argc, char **argv)
{
    static const char *const modes[] = {"binary", "printfloat", "intline"};
    int mode = -1;
    for (int k = 0; argc == 3 && k < 3; k++) {
        if (strcmp(argv[1], modes[k]) == 0) {
            mode = k;
        }
    }
    if (mode < 0) {
        fprintf(stderr, "usage: bench_encoder binary|printfloat|intline N\n");
        return 2;
    }
    printf("%llu\n", run(mode, (unsigned)strtoul(argv[2], NULL, 10)));
    return 0;
}
#endif
