/*
 * egsim_motion.c -- orientation sources for the simulated BNO055.
 */
#include "egsim_motion.h"

#include <math.h>
#include <string.h>
#ifndef EGSIM_NO_FILE_MOTION
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#endif

#define EGSIM_PI 3.14159265358979323846

/* ---- quaternion helpers ---- */

void egsim_quat_mul(const double a[4], const double b[4], double out[4])
{
    double r[4];
    r[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    r[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    r[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    r[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    memcpy(out, r, sizeof r);
}

void egsim_quat_normalize(double q[4])
{
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(n > 1e-12) || !isfinite(n)) {
        q[0] = 1.0;
        q[1] = q[2] = q[3] = 0.0;
        return;
    }
    for (int i = 0; i < 4; i++) {
        q[i] /= n;
    }
}

void egsim_quat_from_axis_angle(const double axis[3], double angle_rad, double out[4])
{
    double s = sin(angle_rad / 2.0);
    out[0] = cos(angle_rad / 2.0);
    out[1] = axis[0] * s;
    out[2] = axis[1] * s;
    out[3] = axis[2] * s;
}

void egsim_quat_slerp(const double a[4], const double b[4], double u, double out[4])
{
    double bb[4];
    double dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
    double sign = dot < 0.0 ? -1.0 : 1.0;
    for (int i = 0; i < 4; i++) {
        bb[i] = sign * b[i];
    }
    dot *= sign;
    double wa;
    double wb;
    if (dot > 0.9995) {
        wa = 1.0 - u; /* nearly parallel: normalised lerp */
        wb = u;
    } else {
        double theta = acos(dot);
        double st = sin(theta);
        wa = sin((1.0 - u) * theta) / st;
        wb = sin(u * theta) / st;
    }
    for (int i = 0; i < 4; i++) {
        out[i] = wa * a[i] + wb * bb[i];
    }
    egsim_quat_normalize(out);
}

void egsim_quat_rotate(const double q[4], const double v[3], double out[3])
{
    double p[4] = {0.0, v[0], v[1], v[2]};
    double qc[4] = {q[0], -q[1], -q[2], -q[3]};
    double t[4];
    egsim_quat_mul(q, p, t);
    egsim_quat_mul(t, qc, t);
    out[0] = t[1];
    out[1] = t[2];
    out[2] = t[3];
}

/* ---- built-in motion ---- */

void egsim_builtin_motion_defaults(egsim_builtin_motion_t *m, unsigned sensor_index)
{
    memset(m, 0, sizeof(*m));
    double k = (double)(sensor_index / 2u); /* sensors 2, 3, ... get other phases */
    m->heading_rad = 0.3;
    m->pronation_amp_rad = 60.0 * EGSIM_PI / 180.0;
    m->pronation_hz = 0.2;
    m->pronation_phase_rad = 0.7 * k;
    if (sensor_index % 2u == 1u) {
        m->flexion_amp_rad = 35.0 * EGSIM_PI / 180.0;
        m->flexion_hz = 0.31;
        m->flexion_phase_rad = 0.4 + 1.1 * k;
        m->deviation_amp_rad = 15.0 * EGSIM_PI / 180.0;
        m->deviation_hz = 0.47;
        m->deviation_phase_rad = 1.3 + 0.5 * k;
    }
}

static void builtin_orientation(void *ctx, uint64_t t_us, double q[4])
{
    const egsim_builtin_motion_t *m = ctx;
    static const double ex[3] = {1.0, 0.0, 0.0};
    static const double ey[3] = {0.0, 1.0, 0.0};
    static const double ez[3] = {0.0, 0.0, 1.0};
    double t = (double)t_us * 1e-6;
    double a[4];
    double r[4];
    egsim_quat_from_axis_angle(ez, m->heading_rad, r);
    egsim_quat_from_axis_angle(
        ex, m->pronation_amp_rad * sin(2.0 * EGSIM_PI * m->pronation_hz * t + m->pronation_phase_rad), a);
    egsim_quat_mul(r, a, r);
    egsim_quat_from_axis_angle(
        ey, m->flexion_amp_rad * sin(2.0 * EGSIM_PI * m->flexion_hz * t + m->flexion_phase_rad), a);
    egsim_quat_mul(r, a, r);
    egsim_quat_from_axis_angle(
        ez, m->deviation_amp_rad * sin(2.0 * EGSIM_PI * m->deviation_hz * t + m->deviation_phase_rad), a);
    egsim_quat_mul(r, a, r);
    egsim_quat_normalize(r);
    memcpy(q, r, sizeof r);
}

egsim_motion_t egsim_motion_builtin(egsim_builtin_motion_t *m)
{
    egsim_motion_t mo = {m, builtin_orientation};
    return mo;
}

/* ---- constant ---- */

static void constant_orientation(void *ctx, uint64_t t_us, double q[4])
{
    (void)t_us;
    const egsim_constant_motion_t *c = ctx;
    memcpy(q, c->q, sizeof c->q);
}

egsim_motion_t egsim_motion_constant(egsim_constant_motion_t *c, const double q[4])
{
    if (q != NULL) {
        memcpy(c->q, q, sizeof c->q);
    } else {
        c->q[0] = 1.0;
        c->q[1] = c->q[2] = c->q[3] = 0.0;
    }
    egsim_quat_normalize(c->q);
    egsim_motion_t mo = {c, constant_orientation};
    return mo;
}

/* ---- file motion (host only: heap and stdio; left out under EGSIM_NO_FILE_MOTION) ---- */
#ifndef EGSIM_NO_FILE_MOTION

static void set_error(egsim_motion_error_t *err, size_t line, const char *fmt, ...)
{
    if (err == NULL) {
        return;
    }
    char reason[96];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(reason, sizeof reason, fmt, ap);
    va_end(ap);
    err->line = line;
    if (line > 0u) {
        snprintf(err->msg, sizeof err->msg, "line %zu: %s", line, reason);
    } else {
        snprintf(err->msg, sizeof err->msg, "%s", reason);
    }
}

void egsim_file_motion_free(egsim_file_motion_t *fm)
{
    free(fm->rows);
    fm->rows = NULL;
    fm->count = 0u;
    fm->cap = 0u;
}

static int push_row(egsim_file_motion_t *fm, const egsim_motion_row_t *row)
{
    if (fm->count == fm->cap) {
        size_t cap = fm->cap == 0u ? 64u : fm->cap * 2u;
        egsim_motion_row_t *rows = realloc(fm->rows, cap * sizeof(*rows));
        if (rows == NULL) {
            return -1;
        }
        fm->rows = rows;
        fm->cap = cap;
    }
    fm->rows[fm->count++] = *row;
    return 0;
}

/* Parse one line (NUL-terminated, comment already cut). 1 = row, 0 = blank, -1 = error. */
static int parse_line(char *line, size_t lineno, egsim_motion_row_t *row, egsim_motion_error_t *err)
{
    static const char *const names[5] = {"time", "w", "x", "y", "z"};
    double v[5];
    char *p = line;
    int n = 0;
    for (;;) {
        while (*p == ' ' || *p == '\t' || *p == '\r') {
            p++;
        }
        if (*p == '\0') {
            break;
        }
        if (n == 5) {
            set_error(err, lineno, "too many fields (expected: t w x y z)");
            return -1;
        }
        char *end = NULL;
        errno = 0;
        double d = strtod(p, &end);
        if (end == p || (*end != '\0' && *end != ' ' && *end != '\t' && *end != '\r')) {
            set_error(err, lineno, "%s is not a number", names[n]);
            return -1;
        }
        if (!isfinite(d) || errno == ERANGE) {
            set_error(err, lineno, "%s is not a finite number", names[n]);
            return -1;
        }
        v[n++] = d;
        p = end;
    }
    if (n == 0) {
        return 0;
    }
    if (n != 5) {
        set_error(err, lineno, "%d field%s, expected 5 (t w x y z)", n, n == 1 ? "" : "s");
        return -1;
    }
    if (v[0] < 0.0) {
        set_error(err, lineno, "negative time %g", v[0]);
        return -1;
    }
    double norm = sqrt(v[1] * v[1] + v[2] * v[2] + v[3] * v[3] + v[4] * v[4]);
    if (!(norm >= 0.9 && norm <= 1.1)) {
        set_error(err, lineno, "quaternion norm %g is not 1", norm);
        return -1;
    }
    row->t_s = v[0];
    for (int i = 0; i < 4; i++) {
        row->q[i] = v[1 + i] / norm;
    }
    return 1;
}

int egsim_file_motion_parse(egsim_file_motion_t *fm, const char *text, size_t len,
                            egsim_motion_end_t end, egsim_motion_error_t *err)
{
    memset(fm, 0, sizeof(*fm));
    fm->end = end;
    if (err != NULL) {
        memset(err, 0, sizeof(*err));
    }
    size_t pos = 0u;
    size_t lineno = 0u;
    char line[EGSIM_MOTION_MAX_LINE + 1u];
    while (pos < len) {
        lineno++;
        size_t start = pos;
        while (pos < len && text[pos] != '\n') {
            pos++;
        }
        size_t n = pos - start;
        if (pos < len) {
            pos++; /* the '\n' */
        }
        if (n > EGSIM_MOTION_MAX_LINE) {
            set_error(err, lineno, "line longer than %u characters", EGSIM_MOTION_MAX_LINE);
            goto fail;
        }
        memcpy(line, text + start, n);
        line[n] = '\0';
        if (memchr(line, '\0', n) != NULL) {
            set_error(err, lineno, "NUL byte in line");
            goto fail;
        }
        char *hash = strchr(line, '#');
        if (hash != NULL) {
            *hash = '\0';
        }
        egsim_motion_row_t row;
        int rc = parse_line(line, lineno, &row, err);
        if (rc < 0) {
            goto fail;
        }
        if (rc == 0) {
            continue;
        }
        if (fm->count > 0u && !(row.t_s > fm->rows[fm->count - 1u].t_s)) {
            set_error(err, lineno, "time not increasing (%g after %g)", row.t_s,
                      fm->rows[fm->count - 1u].t_s);
            goto fail;
        }
        if (push_row(fm, &row) != 0) {
            set_error(err, lineno, "out of memory");
            goto fail;
        }
    }
    if (fm->count == 0u) {
        set_error(err, 0u, "no orientation rows (expected lines: t w x y z)");
        goto fail;
    }
    return 0;
fail:
    egsim_file_motion_free(fm);
    return -1;
}

int egsim_file_motion_load(egsim_file_motion_t *fm, const char *path, egsim_motion_end_t end,
                           egsim_motion_error_t *err)
{
    memset(fm, 0, sizeof(*fm));
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        set_error(err, 0u, "cannot open %s: %s", path, strerror(errno));
        return -1;
    }
    size_t cap = 4096u;
    size_t len = 0u;
    char *buf = malloc(cap);
    int rc = -1;
    while (buf != NULL) {
        size_t got = fread(buf + len, 1u, cap - len, f);
        len += got;
        if (len < cap) {
            break;
        }
        char *bigger = realloc(buf, cap * 2u);
        if (bigger == NULL) {
            free(buf);
            buf = NULL;
            break;
        }
        buf = bigger;
        cap *= 2u;
    }
    if (buf == NULL) {
        set_error(err, 0u, "out of memory reading %s", path);
    } else if (ferror(f)) {
        set_error(err, 0u, "cannot read %s", path);
    } else {
        rc = egsim_file_motion_parse(fm, buf, len, end, err);
    }
    free(buf);
    fclose(f);
    return rc;
}

void egsim_file_motion_eval(const egsim_file_motion_t *fm, double t_s, double q[4])
{
    if (fm->count == 0u) {
        q[0] = 1.0;
        q[1] = q[2] = q[3] = 0.0;
        return;
    }
    const egsim_motion_row_t *r = fm->rows;
    size_t n = fm->count;
    double t0 = r[0].t_s;
    double tn = r[n - 1u].t_s;
    if (fm->end == EGSIM_MOTION_LOOP && n > 1u && t_s > tn) {
        t_s = t0 + fmod(t_s - t0, tn - t0);
    }
    if (t_s <= t0) {
        memcpy(q, r[0].q, sizeof r[0].q);
        return;
    }
    if (t_s >= tn) {
        memcpy(q, r[n - 1u].q, sizeof r[n - 1u].q);
        return;
    }
    /* Binary search for r[lo].t_s <= t_s < r[lo + 1].t_s. */
    size_t lo = 0u;
    size_t hi = n - 1u;
    while (hi - lo > 1u) {
        size_t mid = lo + (hi - lo) / 2u;
        if (r[mid].t_s <= t_s) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    double u = (t_s - r[lo].t_s) / (r[hi].t_s - r[lo].t_s);
    egsim_quat_slerp(r[lo].q, r[hi].q, u, q);
}

static void file_orientation(void *ctx, uint64_t t_us, double q[4])
{
    egsim_file_motion_eval(ctx, (double)t_us * 1e-6, q);
}

egsim_motion_t egsim_motion_file(egsim_file_motion_t *fm)
{
    egsim_motion_t mo = {fm, file_orientation};
    return mo;
}
#endif /* EGSIM_NO_FILE_MOTION */
