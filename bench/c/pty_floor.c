/* The pty's own latency, the floor under every host figure of bench_latency/bench_e2e:
 * a C writer process puts a 16-byte record on a pty master every period (its
 * CLOCK_MONOTONIC stamp taken just before write(), as glove-sim stamps --tx-log), a C
 * reader process blocked in read() on the raw slave stamps each record when read()
 * returns. Prints "seq latency_ns" per record. No Python, no GIL: what is left is the
 * kernel's pty (its flip buffer is pushed to the reader by a kworker) and the
 * scheduler waking the reader.
 *
 * With "fifo", the reader asks for SCHED_FIFO (priority FIFO_PRIORITY, as
 * SerialTransport(realtime=True) does for its read thread) and exits 3 if refused.
 *
 *   pty_floor N PERIOD_US [fifo]
 */
#define _GNU_SOURCE
#include <errno.h>
#include <pty.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <signal.h>
#include <sys/wait.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#define FIFO_PRIORITY 10 /* transport/serial.py's READ_THREAD_RT_PRIORITY */

static uint64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

int main(int argc, char **argv) {
    int fifo = argc == 4 && strcmp(argv[3], "fifo") == 0;
    if (argc != 3 && !fifo) {
        fprintf(stderr, "usage: pty_floor N PERIOD_US [fifo]\n");
        return 2;
    }
    long n = strtol(argv[1], NULL, 10), period_us = strtol(argv[2], NULL, 10);
    int master, slave;
    if (n <= 0 || period_us <= 0 || openpty(&master, &slave, NULL, NULL, NULL) != 0) {
        perror("pty_floor");
        return 1;
    }
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    pid_t pid = fork();
    if (pid < 0) {
        perror("fork");
        return 1;
    }
    if (pid == 0) { /* the writer */
        close(slave);
        struct timespec next;
        clock_gettime(CLOCK_MONOTONIC, &next);
        for (uint32_t i = 0; i < (uint32_t)n; i++) {
            next.tv_nsec += period_us * 1000;
            while (next.tv_nsec >= 1000000000) {
                next.tv_nsec -= 1000000000;
                next.tv_sec++;
            }
            clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
            unsigned char rec[16] = {0};
            uint64_t t = now_ns();
            memcpy(rec, &i, 4);
            memcpy(rec + 8, &t, 8);
            if (write(master, rec, sizeof rec) != (ssize_t)sizeof rec)
                _exit(1);
        }
        usleep(100000);
        _exit(0);
    }
    close(master);
    if (fifo) {
        struct sched_param sp = {.sched_priority = FIFO_PRIORITY};
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
            perror("pty_floor: SCHED_FIFO");
            kill(pid, SIGTERM);
            waitpid(pid, NULL, 0);
            return 3;
        }
    }
    unsigned char buf[4096], rec[16];
    size_t have = 0;
    long got = 0;
    while (got < n) {
        ssize_t k = read(slave, buf, sizeof buf);
        uint64_t t = now_ns();
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            break;
        for (ssize_t j = 0; j < k; j++) {
            rec[have++] = buf[j];
            if (have == sizeof rec) {
                uint32_t seq;
                uint64_t w;
                memcpy(&seq, rec, 4);
                memcpy(&w, rec + 8, 8);
                printf("%u %llu\n", seq, (unsigned long long)(t - w));
                have = 0;
                got++;
            }
        }
    }
    int status = 0;
    waitpid(pid, &status, 0);
    return got == n ? 0 : 1;
}
