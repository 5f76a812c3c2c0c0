/*
 * egsim_motion.h -- orientation sources that drive the simulated BNO055 (host only).
 *
 * A motion source gives the orientation of the sensor's own (chip default, placement P1)
 * frame in the world frame at time t_us, as a unit quaternion w, x, y, z (Hamilton
 * convention, v_world = q v_chip q*). Every source keeps its state in a struct the caller
 * owns; the source only reads it.
 */
#ifndef EGSIM_MOTION_H
#define EGSIM_MOTION_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct egsim_motion {
    void *ctx;
    void (*orientation)(void *ctx, uint64_t t_us, double q[4]);
} egsim_motion_t;

/* ---- quaternion helpers (w, x, y, z) ---- */
void egsim_quat_mul(const double a[4], const double b[4], double out[4]);
void egsim_quat_normalize(double q[4]); /* a zero quaternion becomes the identity */
/* Unit quaternion for a rotation of `angle_rad` about the unit `axis`. */
void egsim_quat_from_axis_angle(const double axis[3], double angle_rad, double out[4]);
/* Shortest-path spherical interpolation, u in [0, 1]. */
void egsim_quat_slerp(const double a[4], const double b[4], double u, double out[4]);
/* v_out = q v q* */
void egsim_quat_rotate(const double q[4], const double v[3], double out[3]);

/* ---- built-in motion ----
 * A forearm that slowly pronates and supinates, and a hand on it that also flexes and
 * deviates at the wrist: orientation = yaw(heading) * Rx(pronation) * Ry(flexion) *
 * Rz(deviation), each angle amp * sin(2 pi f t + phase). Deterministic and smooth. */
typedef struct {
    double heading_rad;
    double pronation_amp_rad, pronation_hz, pronation_phase_rad;
    double flexion_amp_rad, flexion_hz, flexion_phase_rad;
    double deviation_amp_rad, deviation_hz, deviation_phase_rad;
} egsim_builtin_motion_t;

/* Parameters for sensor 0 (forearm: pronation only) and sensor 1 (hand: the same
 * pronation plus wrist flexion and deviation); other indices vary the phases. */
void egsim_builtin_motion_defaults(egsim_builtin_motion_t *m, unsigned sensor_index);
egsim_motion_t egsim_motion_builtin(egsim_builtin_motion_t *m);

/* ---- constant orientation ---- */
typedef struct {
    double q[4];
} egsim_constant_motion_t;

/* Copies and normalises q (NULL = identity). */
egsim_motion_t egsim_motion_constant(egsim_constant_motion_t *c, const double q[4]);

/* ---- file motion ----
 * Text, one orientation per line: `t_seconds w x y z` separated by blanks or tabs.
 * `#` starts a comment; blank lines are ignored; times are finite, >= 0 and strictly
 * increasing; the quaternion must be finite with a norm within 10 % of 1 (it is then
 * normalised). Between rows the orientation is slerped; before the first row it holds the
 * first; after the last it holds the last (EGSIM_MOTION_HOLD) or starts over from the
 * first row (EGSIM_MOTION_LOOP, period = last time - first time). */
typedef enum {
    EGSIM_MOTION_HOLD = 0,
    EGSIM_MOTION_LOOP = 1,
} egsim_motion_end_t;

typedef struct {
    double t_s;
    double q[4];
} egsim_motion_row_t;

typedef struct {
    egsim_motion_row_t *rows; /* heap (host only); egsim_file_motion_free releases it */
    size_t count;
    size_t cap;
    egsim_motion_end_t end;
} egsim_file_motion_t;

#define EGSIM_MOTION_MAX_LINE 256u /* longer lines are an error */

typedef struct {
    size_t line;   /* 1-based line of the error, 0 for errors not tied to a line */
    char msg[128]; /* "line 3: time not increasing (1.5 after 2)" */
} egsim_motion_error_t;

#ifndef EGSIM_NO_FILE_MOTION
/* Built without stdio and heap (an embedded image, e.g. the STM32 QEMU variant) with
 * -DEGSIM_NO_FILE_MOTION: the file motion functions below do not exist there. */
/* Parse `len` bytes of text (need not be NUL-terminated). Returns 0 on success; on error
 * returns -1, fills `err` (may be NULL) and leaves `fm` empty. `fm` needs no preparation
 * and must be released with egsim_file_motion_free in both cases. */
int egsim_file_motion_parse(egsim_file_motion_t *fm, const char *text, size_t len,
                            egsim_motion_end_t end, egsim_motion_error_t *err);
/* Read and parse a file (error line 0 if it cannot be read). */
int egsim_file_motion_load(egsim_file_motion_t *fm, const char *path, egsim_motion_end_t end,
                           egsim_motion_error_t *err);
void egsim_file_motion_free(egsim_file_motion_t *fm);
egsim_motion_t egsim_motion_file(egsim_file_motion_t *fm);
/* The same evaluation as the motion callback, at a time in seconds. */
void egsim_file_motion_eval(const egsim_file_motion_t *fm, double t_s, double q[4]);
#endif /* EGSIM_NO_FILE_MOTION */

#ifdef __cplusplus
}
#endif
#endif /* EGSIM_MOTION_H */
