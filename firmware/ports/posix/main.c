/*
 * glove-sim -- the ergoglove firmware core built for Linux against two simulated
 * BNO055s: it behaves like the real glove on a serial line (a pty, or stdin/stdout).
 *
 * Thin on purpose: all glove logic is in firmware/core; this file only supplies a clock,
 * a transmit buffer (the board's UART FIFO), files for the offsets "flash", a pty, and
 * the fault schedule. Run with --help for the options.
 */
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include "eg_glove.h"
#include "eg_i2c_gap.h"
#include "egsim_bno055.h"
#include "egsim_motion.h"
#include "eg_txq.h"

#define MAX_FAULTS 32
#define TXQ_CAP 65536u /* per queue, like a generous UART DMA buffer */
#define MAX_GLOVES 8  /* on one simulated CAN bus (--slcan --gloves N) */
/* more than the SAMPLE queue can hold: a frame is longer than 16 bytes with its length */
#define TX_PENDING_CAP (TXQ_CAP / 16u)

typedef struct {
    unsigned sensor;
    egsim_fault_t kind;
    double at_s, dur_s; /* dur_s < 0: no clearing */
    int state;          /* 0 pending, 1 applied, 2 cleared */
} fault_t;

struct app;

/* One simulated glove: two BNO055 models and the firmware core. */
typedef struct {
    struct app *app;
    unsigned index;
    egsim_bno055_t sim[EG_SENSORS];
    eg_i2c_gap_t gap[EG_SENSORS]; /* the idle time between writes (Table 4-8) */
    egsim_builtin_motion_t builtin[EG_SENSORS];
    egsim_file_motion_t file_motion[EG_SENSORS];
    egsim_constant_motion_t live[EG_SENSORS]; /* --motion-udp: set by datagrams */
    uint8_t store_mem[EG_SENSORS][EG_RECORD_LEN];
    size_t store_len[EG_SENSORS];
    eg_glove_t glove;
} glove_t;

typedef struct app {
    /* options */
    bool use_pty;
    const char *link;
    unsigned rate_hz;
    unsigned seq0;
    uint64_t t0_us;
    bool clock_monotonic; /* t_us from CLOCK_MONOTONIC's origin, not from the start */
    uint64_t seed;
    double noise;
    const char *motion_path[EG_SENSORS];
    const char *truth_path;
    const char *tx_log_path; /* --tx-log: when each SAMPLE was made and written */
    long motion_udp_port; /* -1: none; 0: any free port */
    int udp_fd;
    const char *store_dir;
    double duration_s;
    const char *board;
    unsigned node_id;
    uint32_t stretch_us;
    bool timing_seeded;   /* --timing-seed: chip timings drawn from the datasheet ranges */
    uint64_t timing_seed;
    fault_t faults[MAX_FAULTS];
    int n_faults;
    double drop_at_s, drop_dur_s; /* link drop; drop_at_s < 0: none */
    /* runtime */
    struct timespec start;
    int in_fd, out_fd, slave_fd;
    char pty_path[128];
    eg_txq_t txq; /* SAMPLEs first (eg_txq.h); a full queue drops the frame */
    uint8_t txq_samples[TXQ_CAP], txq_others[TXQ_CAP];
    FILE *truth;
    FILE *tx_log;
    /* SAMPLE frames queued but not yet fully written, oldest first (--tx-log). SAMPLEs
     * leave the queue in order (eg_txq.h), so the head is the frame on the wire. */
    struct { uint16_t seq; uint32_t t_us; uint64_t made_us; } tx_pending[TX_PENDING_CAP];
    size_t tx_head, tx_len;
    bool tx_made;         /* on_sample saw a sample whose frame out_write has not queued */
    uint16_t made_seq;
    uint32_t made_t_us;
    eg_clock_t clock;
    glove_t gl[MAX_GLOVES];
    unsigned n_gloves;
    /* SLCAN (Lawicel) adapter state, with --slcan */
    bool slcan, slcan_open, slcan_timestamps;
    pid_t parent;             /* --die-with-parent: the launcher's pid */
    char line[96];
    size_t line_len;
    unsigned slcan_bitrate_code;
} app_t;

static volatile sig_atomic_t g_stop;
static void on_signal(int sig) { (void)sig; g_stop = 1; }

/* ---- clock ------------------------------------------------------------------------------ */

static uint64_t elapsed_us(const app_t *a)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (uint64_t)(now.tv_sec - a->start.tv_sec) * 1000000u +
           (uint64_t)((now.tv_nsec - a->start.tv_nsec) / 1000);
}

/* CLOCK_MONOTONIC in microseconds, whole: Python's time.monotonic() * 1e6 (--tx-log). */
static uint64_t monotonic_us(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (uint64_t)now.tv_sec * 1000000u + (uint64_t)now.tv_nsec / 1000u;
}

static uint32_t clock_now_us(void *ctx)
{
    const app_t *a = ctx;
    return (uint32_t)(a->t0_us + elapsed_us(a));
}

/* The simulated chip's clock stretching and bus timeouts take real time, as on a board. */
static void stall(void *ctx, uint32_t us)
{
    (void)ctx;
    struct timespec ts = {.tv_sec = us / 1000000u, .tv_nsec = (long)(us % 1000000u) * 1000L};
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
}

/* ---- output: a transmit buffer drained to the fd -------------------------------------------- */

static void flush_tx(app_t *a);

static bool out_write(void *ctx, const uint8_t *data, size_t len)
{
    app_t *a = ctx;
    /* the link is down or the host does not read: drop the frame */
    const bool queued = a->out_fd >= 0 && eg_txq_put_frame(&a->txq, data, len);
    if (a->tx_made && eg_txq_is_sample(data, len)) {
        a->tx_made = false;
        if (queued && a->tx_log != NULL && a->tx_len < TX_PENDING_CAP) {
            size_t i = (a->tx_head + a->tx_len++) % TX_PENDING_CAP;
            a->tx_pending[i].seq = a->made_seq;
            a->tx_pending[i].t_us = a->made_t_us;
            a->tx_pending[i].made_us = monotonic_us();
        }
    }
    /* Out at once, as a board's UART starts sending a queued frame from its interrupt:
     * not after the rest of the poll (a SAMPLE waited behind the 1 Hz STATUS reads). */
    if (queued) {
        flush_tx(a);
    }
    return queued;
}

/* SLCAN text keeps its order (one queue) */
static bool slcan_write(app_t *a, const uint8_t *data, size_t len)
{
    return a->out_fd >= 0 && eg_txq_put(&a->txq, EG_TXQ_OTHERS, data, len);
}

static bool discard(void *ctx, const uint8_t *data, size_t len)
{
    (void)ctx;
    (void)data;
    (void)len;
    return true;
}

static size_t fd_write(void *ctx, const uint8_t *data, size_t len)
{
    app_t *a = ctx;
    /* Called by eg_txq_drain with the frame on the wire in txq.cur / cur_left (the bytes
     * of it still to go): a SAMPLE whose last byte this write takes is handed to the link
     * now. Stamped before the call too: a write to a pty wakes its reader, which may run
     * before this process does again. */
    const bool last = a->tx_len > 0 && a->txq.cur == EG_TXQ_SAMPLES && len >= a->txq.cur_left;
    const uint64_t before = last ? monotonic_us() : 0u;
    ssize_t n = write(a->out_fd, data, len); /* EAGAIN: again when writable */
    if (last && n > 0 && (size_t)n >= a->txq.cur_left) {
        const uint64_t after = monotonic_us();
        const size_t i = a->tx_head;
        fprintf(a->tx_log, "%u %u %llu %llu %llu\n", (unsigned)a->tx_pending[i].seq,
                (unsigned)a->tx_pending[i].t_us, (unsigned long long)a->tx_pending[i].made_us,
                (unsigned long long)before, (unsigned long long)after);
        a->tx_head = (a->tx_head + 1u) % TX_PENDING_CAP;
        a->tx_len--;
    }
    return n > 0 ? (size_t)n : 0u;
}

static void flush_tx(app_t *a)
{
    if (a->out_fd >= 0) {
        (void)eg_txq_drain(&a->txq, fd_write, a);
    }
}

/* ---- storage: one small file per slot (or memory) ------------------------------------------- */

/* Glove 0 keeps offsets-<slot>.bin; further gloves offsets-<glove>-<slot>.bin. */
static void store_path(const glove_t *gl, uint8_t slot, char *path, size_t cap)
{
    if (gl->index == 0) {
        snprintf(path, cap, "%s/offsets-%u.bin", gl->app->store_dir, (unsigned)slot);
    } else {
        snprintf(path, cap, "%s/offsets-%u-%u.bin", gl->app->store_dir, gl->index,
                 (unsigned)slot);
    }
}

static size_t store_load(void *ctx, uint8_t slot, uint8_t *buf, size_t cap)
{
    glove_t *a = ctx;
    if (a->app->store_dir == NULL) {
        size_t n = a->store_len[slot] < cap ? a->store_len[slot] : cap;
        memcpy(buf, a->store_mem[slot], n);
        return n;
    }
    char path[512];
    store_path(a, slot, path, sizeof path);
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        return 0;
    }
    size_t n = fread(buf, 1, cap, f);
    fclose(f);
    return n;
}

static bool store_save(void *ctx, uint8_t slot, const uint8_t *buf, size_t len)
{
    glove_t *a = ctx;
    if (a->app->store_dir == NULL) {
        if (len > EG_RECORD_LEN) {
            return false;
        }
        memcpy(a->store_mem[slot], buf, len);
        a->store_len[slot] = len;
        return true;
    }
    char path[512], tmp[520];
    store_path(a, slot, path, sizeof path);
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (f == NULL) {
        return false;
    }
    bool ok = fwrite(buf, 1, len, f) == len;
    ok = (fclose(f) == 0) && ok;
    return ok && rename(tmp, path) == 0; /* atomic, like a flash record with a CRC */
}

/* ---- truth log ----------------------------------------------------------------------------- */

static void on_sample(void *ctx, const eg_sample_t *s)
{
    glove_t *gl = ctx;
    app_t *a = gl->app;
    if (gl->index == 0) { /* its frame comes to out_write next (eg_glove.c, sample) */
        a->tx_made = true;
        a->made_seq = s->seq;
        a->made_t_us = s->t_us;
    }
    if (a->truth == NULL || gl->index != 0) {
        return;
    }
    double q[EG_SENSORS][4];
    for (unsigned i = 0; i < EG_SENSORS; i++) {
        if (s->sensor[i].flags & EG_FLAG_VALID) {
            egsim_bno055_last_quat(&gl->sim[i], q[i]);
        } else {
            q[i][0] = q[i][1] = q[i][2] = q[i][3] = 0.0;
        }
    }
    fprintf(a->truth, "%u %u %.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", (unsigned)s->seq,
            (unsigned)s->t_us, q[0][0], q[0][1], q[0][2], q[0][3], q[1][0], q[1][1], q[1][2],
            q[1][3]);
}

/* ---- pty ----------------------------------------------------------------------------------- */

static int open_pty(app_t *a)
{
    int m = posix_openpt(O_RDWR | O_NOCTTY);
    if (m < 0 || grantpt(m) != 0 || unlockpt(m) != 0) {
        perror("glove-sim: pty");
        return -1;
    }
    const char *name = ptsname(m);
    if (name == NULL) {
        perror("glove-sim: ptsname");
        return -1;
    }
    snprintf(a->pty_path, sizeof a->pty_path, "%s", name);
    /* Hold the slave open in raw mode: bytes sent before the host opens the port are not
     * mangled by a cooked line discipline, and the master never sees a hangup. */
    a->slave_fd = open(a->pty_path, O_RDWR | O_NOCTTY);
    if (a->slave_fd >= 0) {
        struct termios t;
        if (tcgetattr(a->slave_fd, &t) == 0) {
            cfmakeraw(&t);
            tcsetattr(a->slave_fd, TCSANOW, &t);
        }
    }
    fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK);
    if (a->link != NULL) {
        char tmp[600];
        snprintf(tmp, sizeof tmp, "%s.tmp%d", a->link, (int)getpid());
        unlink(tmp);
        if (symlink(a->pty_path, tmp) != 0 || rename(tmp, a->link) != 0) {
            perror("glove-sim: --link");
        }
    }
    a->in_fd = a->out_fd = m;
    return 0;
}

static void close_pty(app_t *a)
{
    if (a->in_fd >= 0) {
        close(a->in_fd);
    }
    if (a->slave_fd >= 0) {
        close(a->slave_fd);
    }
    a->in_fd = a->out_fd = a->slave_fd = -1;
    eg_txq_init(&a->txq, a->txq_samples, TXQ_CAP, a->txq_others, TXQ_CAP); /* whatever was in flight is lost with the cable */
    a->tx_head = a->tx_len = 0; /* and never written: not in --tx-log */
    if (a->link != NULL) {
        unlink(a->link);
    }
}

/* ---- options -------------------------------------------------------------------------------- */

static void usage(FILE *f)
{
    fputs(
        "usage: glove-sim [options]\n"
        "The ergoglove firmware built for the host, with two simulated BNO055s.\n"
        "  --pty                 serve on a new pty; its path is the last word of the first\n"
        "                        line of stdout (default: speak on stdin/stdout)\n"
        "  --link PATH           keep a symlink PATH -> the pty (stable across --link-drop)\n"
        "  --rate HZ             sampling rate, 1..100 (default 100)\n"
        "  --seq0 N              first sequence number (default 0)\n"
        "  --t0-us N             device clock at start, microseconds (default 0)\n"
        "  --clock-monotonic     device clock = CLOCK_MONOTONIC in microseconds (mod 2^32,\n"
        "                        plus --t0-us): the host's clock, for exact latencies\n"
        "  --seed N              noise seed (default 1)\n"
        "  --noise STD           quaternion noise per component (default 0)\n"
        "  --motion-hand FILE    motion file for the hand sensor (lines: t_s w x y z)\n"
        "  --motion-forearm FILE motion file for the forearm sensor\n"
        "  --fault S:KIND:AT[:DUR]  inject a fault: S hand|forearm, KIND nack|stuck|zeros|\n"
        "                        reset|unplug|syserr|wedged, AT and DUR in seconds\n"
        "                        (repeatable; a wedged chip needs an unplug to come back)\n"
        "  --link-drop AT:DUR    the link disappears at AT s for DUR s (a USB unplug)\n"
        "  --motion-udp PORT     take both orientations live from UDP datagrams on\n"
        "                        127.0.0.1:PORT, text 'hw hx hy hz fw fx fy fz' (PORT 0: a\n"
        "                        free port, printed on the second line of stdout)\n"
        "  --truth FILE          write 'seq t_us hw hx hy hz fw fx fy fz' per sample\n"
        "  --tx-log FILE         write 'seq t_us made_us write_us returned_us' per SAMPLE\n"
        "                        sent: its frame queued, the write() of its last byte\n"
        "                        called and returned (CLOCK_MONOTONIC microseconds, whole)\n"
        "  --store DIR           keep saved offsets in DIR (default: in memory)\n"
        "  --duration S          exit after S seconds\n"
        "  --board NAME          board name in IDENTIFY (default glove-sim)\n"
        "  --node-id N           CAN node id 1..127 (default 0: no CAN; 1 with --slcan)\n"
        "  --slcan               the pty/stdio is a SLCAN (Lawicel) USB-CAN adapter on the\n"
        "                        glove's CAN bus, instead of the glove's serial protocol\n"
        "  --gloves N            with --slcan: N gloves on the bus, node ids node-id..+N-1\n"
        "  --stretch-us N        I2C clock stretch per transfer (default 100)\n"
        "  --timing-seed N       draw each chip's power-on time, first fused output and\n"
        "                        clock stretching from the datasheet ranges (printed on\n"
        "                        stderr; default: the datasheet's typical values)\n"
        "  --die-with-parent     exit when the process that started it goes away (a\n"
        "                        launcher killed with SIGKILL leaves no orphan glove)\n",
        f);
}

static bool parse_double(const char *s, double *out)
{
    char *end = NULL;
    errno = 0;
    double v = strtod(s, &end);
    if (errno != 0 || end == s || *end != '\0' || !isfinite(v) || v < 0) {
        return false;
    }
    *out = v;
    return true;
}

static bool parse_uint(const char *s, uint64_t max, uint64_t *out)
{
    char *end = NULL;
    errno = 0;
    if (*s == '-') {
        return false;
    }
    unsigned long long v = strtoull(s, &end, 0);
    if (errno != 0 || end == s || *end != '\0' || v > max) {
        return false;
    }
    *out = v;
    return true;
}

static bool parse_sensor(const char *s, unsigned *out)
{
    if (strcmp(s, "hand") == 0) {
        *out = EG_SENSOR_HAND;
    } else if (strcmp(s, "forearm") == 0) {
        *out = EG_SENSOR_FOREARM;
    } else {
        return false;
    }
    return true;
}

static bool parse_fault(const char *arg, fault_t *f)
{
    char buf[128];
    snprintf(buf, sizeof buf, "%s", arg);
    char *save = NULL;
    char *s = strtok_r(buf, ":", &save);
    char *k = strtok_r(NULL, ":", &save);
    char *at = strtok_r(NULL, ":", &save);
    char *dur = strtok_r(NULL, ":", &save);
    if (s == NULL || k == NULL || at == NULL || strtok_r(NULL, ":", &save) != NULL ||
        !parse_sensor(s, &f->sensor) || !parse_double(at, &f->at_s)) {
        return false;
    }
    static const struct { const char *name; egsim_fault_t kind; } kinds[] = {
        {"nack", EGSIM_FAULT_NACK}, {"stuck", EGSIM_FAULT_STUCK}, {"zeros", EGSIM_FAULT_ZEROS},
        {"reset", EGSIM_FAULT_RESET}, {"unplug", EGSIM_FAULT_UNPLUG},
        {"syserr", EGSIM_FAULT_SYS_ERROR}, {"wedged", EGSIM_FAULT_WEDGED},
    };
    bool found = false;
    for (size_t i = 0; i < sizeof kinds / sizeof kinds[0]; i++) {
        if (strcmp(k, kinds[i].name) == 0) {
            f->kind = kinds[i].kind;
            found = true;
        }
    }
    f->dur_s = -1;
    if (!found || (dur != NULL && !parse_double(dur, &f->dur_s))) {
        return false;
    }
    f->state = 0;
    return true;
}

static int parse_args(app_t *a, int argc, char **argv)
{
    enum { O_PTY = 1, O_LINK, O_RATE, O_SEQ0, O_T0, O_SEED, O_NOISE, O_MH, O_MF, O_FAULT,
           O_DROP, O_TRUTH, O_STORE, O_DUR, O_BOARD, O_NODE, O_STRETCH, O_HELP, O_SLCAN,
           O_GLOVES, O_UDP, O_PARENT, O_MONO, O_TSEED, O_TXLOG };
    static const struct option opts[] = {
        {"pty", no_argument, 0, O_PTY}, {"link", required_argument, 0, O_LINK},
        {"rate", required_argument, 0, O_RATE}, {"seq0", required_argument, 0, O_SEQ0},
        {"t0-us", required_argument, 0, O_T0}, {"seed", required_argument, 0, O_SEED},
        {"noise", required_argument, 0, O_NOISE},
        {"motion-hand", required_argument, 0, O_MH},
        {"motion-forearm", required_argument, 0, O_MF},
        {"fault", required_argument, 0, O_FAULT}, {"link-drop", required_argument, 0, O_DROP},
        {"truth", required_argument, 0, O_TRUTH}, {"store", required_argument, 0, O_STORE},
        {"duration", required_argument, 0, O_DUR}, {"board", required_argument, 0, O_BOARD},
        {"node-id", required_argument, 0, O_NODE},
        {"stretch-us", required_argument, 0, O_STRETCH}, {"help", no_argument, 0, O_HELP},
        {"slcan", no_argument, 0, O_SLCAN}, {"motion-udp", required_argument, 0, O_UDP},
        {"die-with-parent", no_argument, 0, O_PARENT}, {"gloves", required_argument, 0, O_GLOVES},
        {"clock-monotonic", no_argument, 0, O_MONO},
        {"timing-seed", required_argument, 0, O_TSEED},
        {"tx-log", required_argument, 0, O_TXLOG},
        {0, 0, 0, 0},
    };
    int c;
    uint64_t u;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        const char *bad = NULL;
        switch (c) {
        case O_PTY: a->use_pty = true; break;
        case O_LINK: a->link = optarg; break;
        case O_RATE:
            if (!parse_uint(optarg, EG_RATE_MAX_HZ, &u) || u < EG_RATE_MIN_HZ) bad = "--rate (1..100)";
            else a->rate_hz = (unsigned)u;
            break;
        case O_SEQ0:
            if (!parse_uint(optarg, 65535, &u)) bad = "--seq0 (0..65535)";
            else a->seq0 = (unsigned)u;
            break;
        case O_T0:
            if (!parse_uint(optarg, UINT32_MAX, &u)) bad = "--t0-us (0..4294967295)";
            else a->t0_us = u;
            break;
        case O_SEED:
            if (!parse_uint(optarg, UINT64_MAX, &u)) bad = "--seed";
            else a->seed = u;
            break;
        case O_NOISE:
            if (!parse_double(optarg, &a->noise) || a->noise > 0.5) bad = "--noise (0..0.5)";
            break;
        case O_MH: a->motion_path[EG_SENSOR_HAND] = optarg; break;
        case O_MF: a->motion_path[EG_SENSOR_FOREARM] = optarg; break;
        case O_FAULT:
            if (a->n_faults >= MAX_FAULTS || !parse_fault(optarg, &a->faults[a->n_faults])) {
                bad = "--fault (SENSOR:KIND:AT[:DUR])";
            } else {
                a->n_faults++;
            }
            break;
        case O_DROP: {
            char buf[64];
            snprintf(buf, sizeof buf, "%s", optarg);
            char *colon = strchr(buf, ':');
            if (colon == NULL) {
                bad = "--link-drop (AT:DUR)";
                break;
            }
            *colon = '\0';
            if (!parse_double(buf, &a->drop_at_s) || !parse_double(colon + 1, &a->drop_dur_s)) {
                bad = "--link-drop (AT:DUR)";
            }
            break;
        }
        case O_TRUTH: a->truth_path = optarg; break;
        case O_TXLOG: a->tx_log_path = optarg; break;
        case O_MONO: a->clock_monotonic = true; break;
        case O_STORE: a->store_dir = optarg; break;
        case O_DUR:
            if (!parse_double(optarg, &a->duration_s)) bad = "--duration (seconds)";
            break;
        case O_BOARD:
            if (strlen(optarg) > EG_BOARD_NAME_MAX) bad = "--board (at most 32 characters)";
            else a->board = optarg;
            break;
        case O_NODE:
            if (!parse_uint(optarg, EG_CAN_NODE_MAX, &u)) bad = "--node-id (0..127)";
            else a->node_id = (unsigned)u;
            break;
        case O_TSEED:
            if (!parse_uint(optarg, UINT64_MAX, &u)) bad = "--timing-seed";
            else { a->timing_seed = u; a->timing_seeded = true; }
            break;
        case O_STRETCH:
            if (!parse_uint(optarg, 100000, &u)) bad = "--stretch-us (0..100000)";
            else a->stretch_us = (uint32_t)u;
            break;
        case O_SLCAN: a->slcan = true; break;
        case O_PARENT: a->parent = getppid(); break;
        case O_UDP:
            if (!parse_uint(optarg, 65535, &u)) bad = "--motion-udp (0..65535)";
            else a->motion_udp_port = (long)u;
            break;
        case O_GLOVES:
            if (!parse_uint(optarg, MAX_GLOVES, &u) || u < 1) bad = "--gloves (1..8)";
            else a->n_gloves = (unsigned)u;
            break;
        case O_HELP: usage(stdout); exit(0);
        default: usage(stderr); return 2;
        }
        if (bad != NULL) {
            fprintf(stderr, "glove-sim: invalid value '%s' for %s\n", optarg, bad);
            return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "glove-sim: unexpected argument '%s'\n", argv[optind]);
        return 2;
    }
    if (a->slcan && a->node_id == 0) {
        a->node_id = 1;
    }
    if (a->n_gloves > 1 && !a->slcan) {
        fprintf(stderr, "glove-sim: --gloves needs --slcan (gloves share a CAN bus)\n");
        return 2;
    }
    if (a->node_id + a->n_gloves - 1 > EG_CAN_NODE_MAX) {
        fprintf(stderr, "glove-sim: node ids beyond 127\n");
        return 2;
    }
    if (a->link != NULL && !a->use_pty) {
        fprintf(stderr, "glove-sim: --link needs --pty\n");
        return 2;
    }
    return 0;
}

/* ---- main loop -------------------------------------------------------------------------------- */

static void apply_faults(app_t *a, double t)
{
    for (int i = 0; i < a->n_faults; i++) {
        fault_t *f = &a->faults[i];
        if (f->state == 0 && t >= f->at_s) {
            egsim_bno055_set_fault(&a->gl[0].sim[f->sensor], f->kind);
            f->state = 1;
        }
        if (f->state == 1 && f->dur_s >= 0 && t >= f->at_s + f->dur_s) {
            if (f->kind != EGSIM_FAULT_RESET) {
                egsim_bno055_set_fault(&a->gl[0].sim[f->sensor], EGSIM_FAULT_NONE);
            }
            f->state = 2;
        }
    }
}

static int setup_sensors(app_t *a, glove_t *gl)
{
    for (unsigned s = 0; s < EG_SENSORS; s++) {
        egsim_bno055_config_t sc;
        egsim_bno055_config_defaults(&sc);
        sc.clock = &a->clock;
        sc.stretch_us = a->stretch_us;
        sc.stall = stall;
        sc.stall_ctx = a;
        sc.noise_std = a->noise;
        sc.seed = a->seed * 2u + s + 16u * gl->index;
        if (a->timing_seeded) {
            egsim_bno055_draw_timing(&sc, a->timing_seed * 2u + s + 16u * gl->index);
            fprintf(stderr, "glove-sim: timing seed %llu, glove %u %s: t_por %u us, first fused output "
                    "%u us after NDOF, stretch %u..%u us\n", (unsigned long long)a->timing_seed,
                    gl->index, s == EG_SENSOR_HAND ? "hand" : "forearm", sc.t_por_us,
                    sc.fusion_start_us, sc.stretch_us, sc.stretch_max_us);
        }
        if (a->motion_udp_port >= 0 && gl->index == 0) {
            sc.motion = egsim_motion_constant(&gl->live[s], NULL);
        } else if (a->motion_path[s] != NULL) {
            egsim_motion_error_t err;
            if (egsim_file_motion_load(&gl->file_motion[s], a->motion_path[s], EGSIM_MOTION_LOOP,
                                       &err) != 0) {
                fprintf(stderr, "glove-sim: %s: %s\n", a->motion_path[s], err.msg);
                return 2;
            }
            sc.motion = egsim_motion_file(&gl->file_motion[s]);
        } else {
            /* the built-in motion numbers its sensors forearm 0, hand 1 */
            egsim_builtin_motion_defaults(&gl->builtin[s], s == EG_SENSOR_HAND ? 1u : 0u);
            gl->builtin[s].heading_rad += 0.5 * gl->index; /* gloves differ */
            sc.motion = egsim_motion_builtin(&gl->builtin[s]);
        }
        egsim_bno055_init(&gl->sim[s], &sc);
    }
    return 0;
}

/* ---- live motion over UDP ------------------------------------------------------------------ */

static int open_udp(app_t *a)
{
    struct sockaddr_in addr = {.sin_family = AF_INET, .sin_port = htons((uint16_t)a->motion_udp_port)};
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a->udp_fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
    socklen_t len = sizeof addr;
    if (a->udp_fd < 0 || bind(a->udp_fd, (struct sockaddr *)&addr, sizeof addr) != 0 ||
        getsockname(a->udp_fd, (struct sockaddr *)&addr, &len) != 0) {
        perror("glove-sim: --motion-udp");
        return -1;
    }
    printf("glove-sim: motion udp port %u\n", (unsigned)ntohs(addr.sin_port));
    fflush(stdout);
    return 0;
}

/* Datagrams are untrusted: anything but 8 finite numbers of a plausible quaternion norm is
 * ignored, and the last good orientation is held. */
static void read_udp(app_t *a)
{
    char buf[512];
    ssize_t n;
    while (a->udp_fd >= 0 && (n = recv(a->udp_fd, buf, sizeof buf - 1, 0)) > 0) {
        buf[n] = '\0';
        double v[8];
        char *p = buf, *end = NULL;
        int k = 0;
        for (; k < 8; k++) {
            errno = 0;
            v[k] = strtod(p, &end);
            if (end == p || errno != 0 || !isfinite(v[k])) {
                break;
            }
            p = end;
        }
        if (k != 8) {
            continue;
        }
        for (unsigned s = 0; s < EG_SENSORS; s++) {
            const double *q = v + 4 * s;
            double norm = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
            if (norm > 0.9 && norm < 1.1) {
                for (int j = 0; j < 4; j++) {
                    a->gl[0].live[s].q[j] = q[j] / norm;
                }
            }
        }
    }
}

/* ---- SLCAN: the glove's CAN side as a Lawicel serial adapter --------------------------------
 * What a USB-CAN adapter (CANable, USBtin, Lawicel CANUSB) shows a host: ASCII lines ending
 * in CR. The gloves share one simulated bus: a frame any glove sends reaches the others
 * and, while the channel is open, the host. */

static const char HEX[] = "0123456789ABCDEF";

static void slcan_reply(app_t *a, const char *text)
{
    (void)slcan_write(a, (const uint8_t *)text, strlen(text));
}

static void slcan_frame_to_host(app_t *a, uint16_t id, const uint8_t *data, uint8_t dlc)
{
    char line[32];
    size_t n = 0;
    line[n++] = 't';
    line[n++] = HEX[(id >> 8) & 0x7u];
    line[n++] = HEX[(id >> 4) & 0xFu];
    line[n++] = HEX[id & 0xFu];
    line[n++] = HEX[dlc & 0xFu];
    for (uint8_t i = 0; i < dlc; i++) {
        line[n++] = HEX[data[i] >> 4];
        line[n++] = HEX[data[i] & 0xFu];
    }
    if (a->slcan_timestamps) { /* milliseconds modulo 60000, as Lawicel adapters do */
        unsigned ms = (unsigned)((elapsed_us(a) / 1000u) % 60000u);
        for (int k = 3; k >= 0; k--) {
            line[n++] = HEX[(ms >> (4 * k)) & 0xFu];
        }
    }
    line[n++] = '\r';
    (void)slcan_write(a, (const uint8_t *)line, n); /* a full adapter buffer drops the frame */
}

static void bus_deliver(app_t *a, const glove_t *from, uint16_t id, const uint8_t *data,
                        uint8_t dlc)
{
    for (unsigned k = 0; k < a->n_gloves; k++) {
        if (&a->gl[k] != from) {
            eg_glove_can_rx(&a->gl[k].glove, id, data, dlc);
        }
    }
    if (from != NULL && a->slcan_open) {
        slcan_frame_to_host(a, id, data, dlc);
    }
}

static bool can_send(void *ctx, uint16_t id, const uint8_t *data, uint8_t dlc)
{
    glove_t *gl = ctx;
    bus_deliver(gl->app, gl, id, data, dlc);
    return true; /* the simulated bus never refuses: there is no arbitration loss here */
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

static bool parse_hex(const char *p, size_t n, unsigned long *out)
{
    unsigned long v = 0;
    for (size_t i = 0; i < n; i++) {
        int h = hexval(p[i]);
        if (h < 0) {
            return false;
        }
        v = v << 4 | (unsigned long)h;
    }
    *out = v;
    return true;
}

static void slcan_command(app_t *a, const char *l, size_t n)
{
    unsigned long v;
    if (n == 0) {
        slcan_reply(a, "\r");
        return;
    }
    switch (l[0]) {
    case 'S': /* bit rate S0..S8; accepted while closed */
        if (n != 2 || l[1] < '0' || l[1] > '8' || a->slcan_open) break;
        a->slcan_bitrate_code = (unsigned)(l[1] - '0');
        slcan_reply(a, "\r");
        return;
    case 'O': a->slcan_open = true; slcan_reply(a, "\r"); return;
    case 'L': a->slcan_open = true; slcan_reply(a, "\r"); return; /* listen only */
    case 'C': a->slcan_open = false; slcan_reply(a, "\r"); return;
    case 'V': slcan_reply(a, "V1013\r"); return;
    case 'v': slcan_reply(a, "vSTM32\r"); return;
    case 'N': slcan_reply(a, "NEG01\r"); return;
    case 'F': slcan_reply(a, "F00\r"); return;
    case 'Z':
        if (n == 2 && (l[1] == '0' || l[1] == '1')) {
            a->slcan_timestamps = l[1] == '1';
            slcan_reply(a, "\r");
            return;
        }
        break;
    case 'M': case 'm': case 'X': case 'W': case 'Q': case 's':
        slcan_reply(a, "\r"); /* filters and options: accept, the bus is ours */
        return;
    case 't': case 'T': {
        const size_t idlen = l[0] == 't' ? 3u : 8u;
        unsigned long id, dlc;
        if (!a->slcan_open || n < idlen + 2 || !parse_hex(l + 1, idlen, &id) ||
            !parse_hex(l + 1 + idlen, 1, &dlc) || dlc > 8 || n != idlen + 2 + 2 * dlc) {
            break;
        }
        uint8_t data[8];
        for (unsigned long i = 0; i < dlc; i++) {
            if (!parse_hex(l + idlen + 2 + 2 * i, 2, &v)) {
                slcan_reply(a, "\a");
                return;
            }
            data[i] = (uint8_t)v;
        }
        if (l[0] == 't') {
            bus_deliver(a, NULL, (uint16_t)id, data, (uint8_t)dlc);
        } /* extended frames are not the glove's: on the bus, ignored by every glove */
        slcan_reply(a, l[0] == 't' ? "z\r" : "Z\r");
        return;
    }
    case 'r': case 'R':
        if (a->slcan_open) {
            slcan_reply(a, l[0] == 'r' ? "z\r" : "Z\r"); /* remote frames: no glove answers */
            return;
        }
        break;
    default:
        break;
    }
    slcan_reply(a, "\a"); /* Lawicel's error answer */
}

static void slcan_rx(app_t *a, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        char c = (char)data[i];
        if (c == '\r') {
            slcan_command(a, a->line, a->line_len);
            a->line_len = 0;
        } else if (c == '\n') {
            continue;
        } else if (a->line_len < sizeof a->line - 1) {
            a->line[a->line_len++] = c;
        } else {
            a->line_len = sizeof a->line; /* too long: answered with an error at CR */
        }
    }
}

int main(int argc, char **argv)
{
    static app_t app; /* large (TX queues): static storage, not the stack */
    app_t *a = &app;
    a->rate_hz = EG_DEFAULT_RATE_HZ;
    a->seed = 1;
    a->board = "glove-sim";
    a->stretch_us = 100;
    a->drop_at_s = -1;
    a->n_gloves = 1;
    a->motion_udp_port = -1;
    a->udp_fd = -1;
    a->in_fd = a->out_fd = a->slave_fd = -1;
    eg_txq_init(&a->txq, a->txq_samples, TXQ_CAP, a->txq_others, TXQ_CAP);
    int rc = parse_args(a, argc, argv);
    if (rc != 0) {
        return rc;
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);
    clock_gettime(CLOCK_MONOTONIC, &a->start);
    if (a->clock_monotonic) {
        /* the device clock then reads CLOCK_MONOTONIC itself (Python's time.monotonic()) */
        a->t0_us += (uint64_t)a->start.tv_sec * 1000000u + (uint64_t)a->start.tv_nsec / 1000u;
    }
    a->clock = (eg_clock_t){.ctx = a, .now_us = clock_now_us};

    if (a->truth_path != NULL && (a->truth = fopen(a->truth_path, "w")) == NULL) {
        fprintf(stderr, "glove-sim: cannot write --truth %s: %s\n", a->truth_path, strerror(errno));
        return 2;
    }
    if (a->tx_log_path != NULL && (a->tx_log = fopen(a->tx_log_path, "w")) == NULL) {
        fprintf(stderr, "glove-sim: cannot write --tx-log %s: %s\n", a->tx_log_path,
                strerror(errno));
        return 2;
    }
    for (unsigned k = 0; k < a->n_gloves; k++) {
        a->gl[k].app = a;
        a->gl[k].index = k;
        if ((rc = setup_sensors(a, &a->gl[k])) != 0) {
            return rc;
        }
    }
    if (a->use_pty) {
        if (open_pty(a) != 0) {
            return 1;
        }
        printf("glove-sim: serving %s on %s\n", a->slcan ? "SLCAN" : "the glove protocol",
               a->pty_path);
        fflush(stdout);
    } else {
        a->in_fd = STDIN_FILENO;
        a->out_fd = STDOUT_FILENO;
        fcntl(a->out_fd, F_SETFL, fcntl(a->out_fd, F_GETFL) | O_NONBLOCK);
    }

    if (a->motion_udp_port >= 0 && open_udp(a) != 0) {
        return 1;
    }
    for (unsigned k = 0; k < a->n_gloves; k++) {
        glove_t *gl = &a->gl[k];
        eg_glove_config_t gc = {0};
        gc.clock = a->clock;
        /* In SLCAN mode the serial link is the adapter's: the glove's own serial output
         * goes nowhere, like a glove wired to CAN only. */
        gc.output = a->slcan ? (eg_output_t){.ctx = a, .write = discard}
                             : (eg_output_t){.ctx = a, .write = out_write};
        gc.storage = (eg_storage_t){.ctx = gl, .load = store_load, .save = store_save};
        for (unsigned s = 0; s < EG_SENSORS; s++) {
            /* The model is called in-process, so two writes can come well under the
             * chip's 2 us apart: the gap is kept on the same clock the model uses. */
            eg_i2c_gap_init(&gl->gap[s], egsim_bno055_bus(&gl->sim[s]), &a->clock);
            gc.bus[s] = eg_i2c_gap_bus(&gl->gap[s]);
            gc.sensor[s] = (eg_bno055_config_t){.address = EG_BNO055_ADDR_A, .placement = 1,
                                                .external_crystal = true};
        }
        gc.rate_hz = (uint16_t)a->rate_hz;
        gc.first_seq = (uint16_t)a->seq0;
        gc.node_id = (uint8_t)(a->node_id + k);
        gc.can = a->slcan || a->node_id != 0 ? (eg_can_t){.ctx = gl, .send = can_send}
                                             : (eg_can_t){0};
        gc.board_name = a->board;
        gc.on_sample = on_sample;
        gc.on_sample_ctx = gl;
        eg_glove_init(&gl->glove, &gc);
    }

    bool link_dropped = false;
    bool link_restored = false;
    while (!g_stop) {
        const double t = (double)elapsed_us(a) / 1e6;
        if (a->duration_s > 0 && t >= a->duration_s) {
            break;
        }
        if (a->parent != 0 && getppid() != a->parent) {
            break; /* the launcher is gone: we were re-parented */
        }
        apply_faults(a, t);
        if (a->use_pty && a->drop_at_s >= 0 && !link_dropped && t >= a->drop_at_s) {
            close_pty(a);
            a->slcan_open = false; /* an unplugged adapter forgets it was open */
            link_dropped = true;
        }
        if (link_dropped && !link_restored && t >= a->drop_at_s + a->drop_dur_s) {
            if (open_pty(a) != 0) {
                return 1;
            }
            link_restored = true;
        }
        flush_tx(a);
        read_udp(a);
        /* Sleep until input, writability, the next sample, or 1 ms (drivers need polling). */
        uint32_t idle = 1000u;
        for (unsigned k = 0; k < a->n_gloves; k++) {
            uint32_t i = eg_glove_idle_us(&a->gl[k].glove);
            idle = i < idle ? i : idle;
        }
        struct pollfd pfd = {.fd = a->in_fd, .events = POLLIN};
        if (eg_txq_pending(&a->txq) > 0 && a->out_fd == a->in_fd) {
            pfd.events |= POLLOUT;
        }
        struct timespec ts = {.tv_sec = 0, .tv_nsec = (long)idle * 1000L};
        int n = a->in_fd >= 0 ? ppoll(&pfd, 1, &ts, NULL) : (nanosleep(&ts, NULL), 0);
        if (n > 0 && (pfd.revents & POLLIN)) {
            uint8_t buf[512];
            ssize_t got = read(a->in_fd, buf, sizeof buf);
            if (got > 0) {
                if (a->slcan) {
                    slcan_rx(a, buf, (size_t)got);
                } else {
                    eg_glove_rx(&a->gl[0].glove, buf, (size_t)got);
                }
            } else if (got == 0 && !a->use_pty) {
                break; /* stdin closed: the host is gone */
            }
        }
        for (unsigned k = 0; k < a->n_gloves; k++) {
            eg_glove_poll(&a->gl[k].glove);
        }
        flush_tx(a);
    }
    if (a->truth != NULL) {
        fclose(a->truth);
    }
    if (a->tx_log != NULL) {
        fclose(a->tx_log);
    }
    if (a->use_pty && a->link != NULL) {
        unlink(a->link);
    }
    for (unsigned k = 0; k < a->n_gloves; k++) {
        for (unsigned s = 0; s < EG_SENSORS; s++) {
            /* What the chips saw of the idle time between writes (tests/hil checks it). */
            const egsim_bno055_counters_t *c = egsim_bno055_counters(&a->gl[k].sim[s]);
            fprintf(stderr, "glove-sim: glove %u %s: %u writes, %u sooner than t_IDLE_wacc\n", k,
                    s == EG_SENSOR_HAND ? "hand" : "forearm", (unsigned)c->writes,
                    (unsigned)c->writes_too_soon);
            egsim_file_motion_free(&a->gl[k].file_motion[s]);
        }
    }
    return 0;
}
