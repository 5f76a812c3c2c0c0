"""Scalar kernels for one frame: plain floats and ``math``, no numpy.

The stream scorer handles one skeleton (~30 Hz) or one glove sample (~100 Hz) at a time;
numpy's per-call overhead (~1 us per ufunc on a 3-vector) made that path ~1 ms a frame.
These functions are the same formulas as the vectorised ones they name, written for
single values in the same operation order, so both paths agree to rounding (a few ULP:
numpy's SIMD atan2/asin differ from libm's in the last bit).  The vectorised functions
remain the reference; ``tests/ergonomics/test_stream_agreement.py`` checks the two
frame for frame.

Vectors are tuples ``(x, y, z)``, quaternions ``(w, x, y, z)``.  NaN in, NaN out; where
numpy would divide by zero (giving inf/NaN), these give what numpy gives instead of
raising.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from . import quat
from .angles import SAGITTAL_DEFINED_MIN_RATIO
from .filters import OneEuroConfig
from .skeleton import JOINT_INDEX, Arm, arm_sign
from .wrist import WristModel

T = TypeVar("T")
Vec = tuple[float, float, float]
Quat = tuple[float, float, float, float]

_NAN = math.nan
_isfinite = math.isfinite
_sqrt = math.sqrt
_UNIT_TOL = quat.UNIT_NORM_TOLERANCE
_atan2 = math.atan2
_asin = math.asin
_degrees = math.degrees
# as filters._alpha computes it, as a Python float: a numpy scalar here made every
# filtered coordinate, and all the arithmetic on it downstream, numpy scalars (~3x slower)
_TWO_PI = float(2.0 * np.pi)

# Joints the arm's angles read, in this order (slots HEAD ... R_EAR below).
_STREAM_JOINT_NAMES = ("head", "neck", "torso", "left_shoulder", "right_shoulder",
                       "{arm}_elbow", "{arm}_wrist", "left_hip", "right_hip", "left_ear",
                       "right_ear", "{arm}_clavicle")
(HEAD, NECK, TORSO, L_SHOULDER, R_SHOULDER, ELBOW, WRIST, L_HIP, R_HIP, L_EAR, R_EAR,
 CLAVICLE) = range(12)


def stream_joint_indices(arm: Arm) -> tuple[int, ...]:
    """Indices into ``positions.ravel()`` (J*3 floats) of the coordinates of the joints
    the arm needs, three per joint, in the order of the constants above."""
    arm_sign(arm)
    out: list[int] = []
    for name in _STREAM_JOINT_NAMES:
        j = JOINT_INDEX[name.format(arm=arm)]
        out.extend((3 * j, 3 * j + 1, 3 * j + 2))
    return tuple(out)


# --------------------------------------------------------------------------- vectors


def sub(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a: Sequence[float]) -> float:
    return _sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def div(a: float, b: float) -> float:
    """a / b with numpy's result for b == 0 (inf with a's sign, NaN for 0/0)."""
    if b == 0.0:
        if a != a or a == 0.0:
            return _NAN
        return math.copysign(math.inf, a) * math.copysign(1.0, b)
    return a / b


def unit(v: Vec) -> Vec:
    """v / |v|, NaN when |v| <= 1e-9 (bodyframe._unit)."""
    n = norm(v)
    if n > 1e-9:
        return (v[0] / n, v[1] / n, v[2] / n)
    return (_NAN, _NAN, _NAN)



def asin_deg(num: float, den: float) -> float:
    """angles._asin_deg: asin of the clipped ratio, degrees."""
    r = div(num, den)
    if r > 1.0:
        r = 1.0
    elif r < -1.0:
        r = -1.0
    return _degrees(_asin(r))


# --------------------------------------------------------------------------- quaternions


def unit_quaternion(q: object, name: str) -> Quat | None:
    """quat.as_quaternions for one quaternion: validated, normalised, as floats; None
    when ``q`` is a valid batch of another shape than (4,).

    A float64 ndarray of shape (4,) or a sequence of 4 Python floats/ints takes the
    scalar path; anything else goes through ``as_quaternions`` (same errors).
    """
    if type(q) is tuple and len(q) == 4:  # the decoder's samples: no list, no generator
        w, x, y, z = q
        if type(w) is float and type(x) is float and type(y) is float and type(z) is float:
            return _unit(w, x, y, z, name)
    vals: list[float] | None = None
    if type(q) is np.ndarray:
        if q.shape == (4,) and q.dtype == np.float64:
            vals = q.tolist()
    elif (isinstance(q, (tuple, list)) and len(q) == 4
          and all(type(v) is float or type(v) is int for v in q)):
        vals = [float(v) for v in q]
    if vals is None:
        a = quat.as_quaternions(q, name)  # type: ignore[arg-type]
        if a.shape != (4,):
            return None
        vals = a.tolist()
        return (vals[0], vals[1], vals[2], vals[3])
    w, x, y, z = vals
    return _unit(w, x, y, z, name)


def _unit(w: float, x: float, y: float, z: float, name: str) -> Quat:
    # |q| (unit_rows: the same operations on columns).  A NaN or infinite component, or
    # an overflowing square, makes it NaN or infinite and fails the one test; only then
    # are the components looked at, to tell the two errors apart (four isfinite calls
    # per quaternion were a tenth of the scorer's glove sample).
    n = _sqrt(w * w + x * x + y * y + z * z)
    if not abs(n - 1.0) <= _UNIT_TOL:
        if not (_isfinite(w) and _isfinite(x) and _isfinite(y) and _isfinite(z)):
            raise ValueError(f"{name} contains NaN or infinite components")
        raise ValueError(f"{name} is not a unit quaternion (norm off by {abs(n - 1.0):.3g})")
    return (w / n, x / n, y / n, z / n)


def unit_rows(q: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64],
                                                   npt.NDArray[np.bool_]]:
    """:func:`unit_quaternion` of N quaternions (N, 4) at once: (normalised rows, which
    rows pass).  A row that fails is to be taken through ``unit_quaternion`` for its
    error; the rows that pass equal it bit for bit (same operations, see ``_unit``).
    NaN, infinite or zero rows warn unless called under ``np.errstate`` (the caller's:
    one for all its kernels).  ``ok``: |n - 1| within the tolerance, _unit's one test
    (a NaN or infinite component, or an overflowing square, makes n NaN or infinite and
    fails it)."""
    sq = q * q  # _unit's four squares in one call, then its sum in its order
    n = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2] + sq[:, 3])
    return q / n[:, None], np.abs(n - 1.0) <= _UNIT_TOL


def qmul(a: Quat, b: Quat) -> Quat:
    """quat.qmul, same operation order."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def qconj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def qrotate(q: Quat, v: Vec) -> Vec:
    """quat.qrotate: v + w t + u x t with t = 2 u x v."""
    w = q[0]
    u = (q[1], q[2], q[3])
    c = cross(u, v)
    t = (2.0 * c[0], 2.0 * c[1], 2.0 * c[2])
    ut = cross(u, t)
    return (v[0] + w * t[0] + ut[0], v[1] + w * t[1] + ut[1], v[2] + w * t[2] + ut[2])


def _as_quat(a: object) -> Quat:
    w, x, y, z = np.asarray(a, dtype=np.float64).tolist()
    return (w, x, y, z)


def _clip_unit(v: float) -> float:
    """v clipped to [-1, 1] (NaN to 1.0, as the comparisons fall)."""
    v = v if v < 1.0 else 1.0
    return -1.0 if v < -1.0 else v


def _clip_unit_array(v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """:func:`_clip_unit` elementwise, the same values: fmin(v, 1) is v below 1, else 1,
    and 1 for NaN as the comparison falls; fmax then -1 below -1 (np.where with
    scalars cost 4x as much)."""
    return np.fmax(np.fmin(v, 1.0), -1.0)


# The Hamilton product p (x) q as qmul writes it out: component r is the sum, in
# order k = 0..3, of _HAM_SIGN[r][k] * p[k] * q[_HAM_IDX[r][k]].
_HAM_IDX = ((0, 1, 2, 3), (1, 0, 3, 2), (2, 3, 0, 1), (3, 2, 1, 0))
_HAM_SIGN = ((1.0, -1.0, -1.0, -1.0), (1.0, 1.0, 1.0, -1.0), (1.0, -1.0, 1.0, 1.0),
             (1.0, 1.0, -1.0, 1.0))
# A (4, N) quaternion column array indexed with this gives its (k, r, N) q-operands.
_HAM_IDX_T = np.array(_HAM_IDX, dtype=np.intp).T
# angles' ten matrix products (w x y z = rows 0-3) as ScalarWrist._euler_rows stacks them:
# x*y, x*z, w*z, w*y (r01, r20: first two minus last two), y*z, x*x, x*x, w*x, z*z, y*y
# (r21, r11, r22: first three plus last three), each written in angles' operand order.
_EU_LEFT = np.array([1, 1, 0, 0, 2, 1, 1, 0, 3, 2], dtype=np.intp)
_EU_RIGHT = np.array([2, 3, 3, 2, 3, 1, 1, 1, 3, 2], dtype=np.intp)


def _hamilton_coefficients(p: Quat | None, q: Quat | None) -> npt.NDArray[np.float64]:
    """(k, r, 1) factors of p (x) q's terms: the term's sign times the constant
    operand's entry (p[k], or q[_HAM_IDX[r][k]]), or the sign alone.  A sign times an
    IEEE product is exact and x - y is x + (-y), so each sum has the bits of the
    written-out product."""
    c = np.empty((4, 4, 1))
    for r in range(4):
        for k in range(4):
            v = _HAM_SIGN[r][k]
            if p is not None:
                v *= p[k]
            elif q is not None:
                v *= q[_HAM_IDX[r][k]]
            c[k, r, 0] = v
    return c


_HAM_SIGNS = _hamilton_coefficients(None, None)


def _add_terms(t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(k, r, N) terms -> (r, N): t[0] + t[1] + t[2] + t[3], left to right (a reduce
    over the outer axis adds its rows one after another)."""
    return np.add.reduce(t, axis=0)


class ScalarWrist:
    """A :class:`~.wrist.WristModel` with its constant quaternions precomputed."""

    __slots__ = ("_distal_sensor", "_ham_m_h", "_ham_m_h_conj", "_ham_ref_conj",
                 "_m_h", "_m_h_conj", "_ref_conj", "_s")

    def __init__(self, model: WristModel) -> None:
        ref = model.reference
        m_h = quat.qmul(model.forearm_mounting, ref)
        self._ref_conj = _as_quat(quat.qconj(ref))
        self._m_h = _as_quat(m_h)
        self._m_h_conj = _as_quat(quat.qconj(m_h))
        d = quat.qrotate(quat.qconj(model.forearm_mounting), np.array([0.0, -1.0, 0.0]))
        self._distal_sensor: Vec = (float(d[0]), float(d[1]), float(d[2]))
        self._s = arm_sign(model.arm)
        # angles_many's per-term factors of its four products (_hamilton_coefficients).
        self._ham_ref_conj = _hamilton_coefficients(self._ref_conj, None)
        self._ham_m_h = _hamilton_coefficients(self._m_h, None)
        self._ham_m_h_conj = _hamilton_coefficients(None, self._m_h_conj)

    def angles(self, q_hand: Quat, q_forearm: Quat) -> tuple[float, float, float]:
        """WristModel.angles: (flexion, deviation, twist) in degrees.

        qmul(qmul(m_h, qmul(ref*, qmul(q_f*, q_h))), m_h*), then the five matrix entries
        jcs_angles reads (quat.to_matrix) and the Euler angles: the same operations in
        the same order as the vectorised model.  angles_many computes the same stacked."""
        fw, fx, fy, fz = q_forearm
        a = qmul((fw, -fx, -fy, -fz), q_hand)  # q_f* (x) q_h
        w, x, y, z = qmul(qmul(self._m_h, qmul(self._ref_conj, a)), self._m_h_conj)
        r01 = 2 * (x * y - w * z)
        r11 = 1 - 2 * (x * x + z * z)
        r20 = 2 * (x * z - w * y)
        r21 = 2 * (y * z + w * x)
        r22 = 1 - 2 * (x * x + y * y)
        s = self._s
        return (_degrees(_atan2(-r01, r11)), s * _degrees(_asin(_clip_unit(r21))),
                s * _degrees(_atan2(-r20, r22)))

    def angles_many(self, q_hand: npt.NDArray[np.float64], q_forearm: npt.NDArray[np.float64]
                    ) -> tuple[npt.NDArray[np.float64], ...]:
        """:meth:`angles` of N samples at once ((N, 4) each): a read chunk of the glove.

        Each of :meth:`angles`' four quaternion products is computed stacked (one
        (4, 4, N) array of its 16 terms) instead of 28 column operations: every term is
        the same IEEE product with its sign folded in (exact), and the terms are summed
        in the written-out order (``_add_terms``), so the bits are those of
        :meth:`angles` and a chunk scored this way equals its samples scored one by one
        (tests/host/test_chunk_path.py).  The matrix entries and angles are
        :meth:`angles`', stacked the same way (:meth:`_euler_rows`).
        """
        f, h = q_forearm.T, q_hand.T
        fc = np.empty_like(f)  # conj(f) negated as angles does it (a NaN's sign flips too)
        fc[0] = f[0]
        np.negative(f[1:], out=fc[1:])
        a = _add_terms(fc[:, None, :] * (h[_HAM_IDX_T] * _HAM_SIGNS))  # conj(f) (x) h
        a = _add_terms(a[_HAM_IDX_T] * self._ham_ref_conj)  # ref* (x) a
        a = _add_terms(a[_HAM_IDX_T] * self._ham_m_h)  # m_h (x) a
        return self._euler_rows(_add_terms(a[:, None, :] * self._ham_m_h_conj))  # a (x) m_h*

    def _euler_rows(self, q: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], ...]:
        """:meth:`angles`' Euler angles of a (4, N) array of quaternion columns, its
        operations stacked: the ten products in one multiplication, the two
        differences and three sums in one each, both atan2 in one call (17 numpy calls
        instead of 33: their per-call cost was a third of a 4 KiB read's glove
        kernels).  Each element goes through
        the same IEEE operations in the same order as :meth:`angles` writes them (and
        _clip_unit_array), so the bits are the scalar path's."""
        p = q[_EU_LEFT] * q[_EU_RIGHT]  # xy xz wz wy | yz xx xx | wx zz yy
        two_d = 2 * (p[0:2] - p[2:4])  # r01, r20
        two_s = 2 * (p[4:7] + p[7:10])  # r21, then 1 - these: r11, r22
        sb = _clip_unit_array(two_s[0])
        fl_tw = np.degrees(np.arctan2(-two_d, 1 - two_s[1:3]))  # (-r01, r11), (-r20, r22)
        dev = np.degrees(np.arcsin(sb))
        if self._s > 0:  # the right arm: 1 * x is x, bit for bit (no call for it)
            return fl_tw[0], dev, fl_tw[1]
        return fl_tw[0], -1 * dev, -1 * fl_tw[1]

    def forearm_distal_world(self, q_forearm: Quat) -> Vec:
        """WristModel.forearm_distal_world: unit elbow -> wrist in the IMU world."""
        return qrotate(q_forearm, self._distal_sensor)


# --------------------------------------------------------------------------- One Euro


class ScalarOneEuro:
    """filters.OneEuroFilter over a fixed-length list of floats (same update rule)."""

    __slots__ = ("_a_d_cut", "_beta", "_dx", "_min_cut", "_t", "_x")

    def __init__(self, config: OneEuroConfig) -> None:
        self._min_cut = config.min_cutoff_hz
        self._beta = config.beta
        self._a_d_cut = config.d_cutoff_hz
        self._x: list[float] | None = None
        self._dx: list[float] = []
        self._t = 0.0

    def __call__(self, t: float, x: list[float]) -> list[float]:
        if not _isfinite(t):
            raise ValueError(f"timestamp must be finite, got {t}")
        px = self._x
        if px is None or len(px) != len(x):
            self._x, self._dx, self._t = list(x), [0.0] * len(x), t
            return list(x)
        dt = t - self._t
        if dt <= 0.0:
            raise ValueError(f"timestamps must increase (dt = {dt} s)")
        a_d = 1.0 / (1.0 + (1.0 / (_TWO_PI * self._a_d_cut)) / dt)
        mc, beta = self._min_cut, self._beta
        inv_dt = 1.0 / dt
        out: list[float] = []
        dxs: list[float] = []
        put, put_d = out.append, dxs.append
        isf = _isfinite
        two_pi = _TWO_PI
        # the same update as filters.OneEuroFilter (one division fewer per element:
        # (x - p) * (1/dt)); appends rather than index writes, ~2x faster; ``v - v ==
        # 0.0`` is isfinite(v) (NaN and inf give NaN) without a call per element;
        # x - p once (the same value both times it is used)
        for xi, p, d0 in zip(x, px, self._dx, strict=True):
            if p - p == 0.0:
                step = xi - p
                d = d0 + a_d * (step * inv_dt - d0)
                a = 1.0 / (1.0 + (1.0 / (two_pi * (mc + beta * abs(d)))) * inv_dt)
                put(p + a * step)
                put_d(d if d - d == 0.0 else 0.0)
            else:
                # NaN before: restart this element at its new value (or stay NaN).
                put(xi if isf(xi) else _NAN)
                put_d(0.0)
        self._x, self._dx, self._t = out, dxs, t
        return out


# --------------------------------------------------------------------------- skeleton


def enforce_bone_lengths(p: list[float], s: int, a: float, b: float) -> tuple[float, float]:
    """filters.enforce_bone_lengths on the stream joint list ``p`` of arm ``s`` (in place:
    elbow and wrist moved).  Returns the relative errors (upper, lower) before.
    On floats, as :func:`arm_angles` (same operations, same order)."""
    k = 3 * (R_SHOULDER if s > 0 else L_SHOULDER)
    s0, s1, s2 = p[k], p[k + 1], p[k + 2]
    ke, kw = 3 * ELBOW, 3 * WRIST
    e0, e1, e2 = p[ke], p[ke + 1], p[ke + 2]
    u0, u1, u2 = e0 - s0, e1 - s1, e2 - s2
    f0, f1, f2 = p[kw] - e0, p[kw + 1] - e1, p[kw + 2] - e2
    nu = _sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    nf = _sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    if nu != 0.0:  # div's numpy result for a zero length (inf or NaN)
        l0, l1, l2 = s0 + a * u0 / nu, s1 + a * u1 / nu, s2 + a * u2 / nu
    else:
        l0, l1, l2 = s0 + div(a * u0, nu), s1 + div(a * u1, nu), s2 + div(a * u2, nu)
    if nf != 0.0:
        p[kw: kw + 3] = (l0 + b * f0 / nf, l1 + b * f1 / nf, l2 + b * f2 / nf)
    else:
        p[kw: kw + 3] = (l0 + div(b * f0, nf), l1 + div(b * f1, nf), l2 + div(b * f2, nf))
    p[ke: ke + 3] = (l0, l1, l2)
    return nu / a - 1.0, nf / b - 1.0


def joint(p: Sequence[float], slot: int) -> Vec:
    k = 3 * slot
    return (p[k], p[k + 1], p[k + 2])


def finite_joint(p: Sequence[float], slot: int) -> bool:
    k = 3 * slot
    return _isfinite(p[k]) and _isfinite(p[k + 1]) and _isfinite(p[k + 2])


# Order of the values arm_angles returns: angles.ANGLE_NAMES, then the two lengths, then
# the wrist's and the shoulder's lateral positions (the worksheet's step-2 rule).
ARM_ANGLE_FIELDS = (
    "alpha_s", "alpha_c", "beta_s", "beta_t", "upper_arm_flexion", "upper_arm_abduction",
    "upper_arm_elevation", "elbow_flexion", "forearm_lateral", "shoulder_raise",
    "neck_flexion", "neck_side_bend", "neck_twist", "trunk_flexion", "trunk_side_bend",
    "trunk_twist", "upper_arm_length", "lower_arm_length", "wrist_from_midline_m",
    "shoulder_from_midline_m",
)
_DOWN: Vec = (0.0, 0.0, -1.0)


Trunk = tuple[Vec, Vec, Vec, list[float], Vec]


def flat_trunk_axes(p: Sequence[float], neck: int, torso: int, r_shoulder: int,
                    l_shoulder: int) -> tuple[Vec, Vec, Vec]:
    """bodyframe.trunk_axes on a flat joint list (x, y, z of joint i at 3i..3i+2),
    written out on floats (one call a frame; tuples and calls per vector cost more
    than the arithmetic): z = unit(neck - torso), x = the shoulders' line made
    orthogonal to z, y = z x x; NaN axes where a length is ~0."""
    k, j = 3 * neck, 3 * torso
    a0, a1, a2 = p[k] - p[j], p[k + 1] - p[j + 1], p[k + 2] - p[j + 2]
    m = _sqrt(a0 * a0 + a1 * a1 + a2 * a2)  # unit(r_n - r_t)
    if m > 1e-9:
        z0, z1, z2 = a0 / m, a1 / m, a2 / m
    else:
        z0 = z1 = z2 = _NAN
    k, j = 3 * r_shoulder, 3 * l_shoulder
    a0, a1, a2 = p[k] - p[j], p[k + 1] - p[j + 1], p[k + 2] - p[j + 2]  # across
    ac = a0 * z0 + a1 * z1 + a2 * z2
    a0, a1, a2 = a0 - ac * z0, a1 - ac * z1, a2 - ac * z2
    m = _sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if m > 1e-9:
        x0, x1, x2 = a0 / m, a1 / m, a2 / m
    else:
        x0 = x1 = x2 = _NAN
    return (x0, x1, x2), (z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0), (z0, z1, z2)


def trunk_angles(p: Sequence[float], up: Vec) -> Trunk:
    """The part of :func:`arm_angles` that is the same for both arms (it reads only the
    shared joints): the trunk axes x, y, z (bodyframe.trunk_axes), the neck and trunk
    angles in ``ARM_ANGLE_FIELDS`` order, and the mid-point of the shoulders.
    Written out on floats as :func:`arm_angles` is (same operations, same order)."""
    (x0, x1, x2), (y0, y1, y2), (z0, z1, z2) = flat_trunk_axes(
        p, NECK, TORSO, R_SHOULDER, L_SHOULDER)
    k = 3 * NECK
    n0, n1, n2 = p[k], p[k + 1], p[k + 2]
    k = 3 * R_SHOULDER
    r0, r1, r2 = p[k], p[k + 1], p[k + 2]
    k = 3 * L_SHOULDER
    l0, l1, l2 = p[k], p[k + 1], p[k + 2]
    # body(v) = (dot(x, v), dot(y, v), dot(z, v)), only the components read
    k = 3 * HEAD
    v0, v1, v2 = p[k] - n0, p[k + 1] - n1, p[k + 2] - n2
    h0 = x0 * v0 + x1 * v1 + x2 * v2
    h1 = y0 * v0 + y1 * v1 + y2 * v2
    h2 = z0 * v0 + z1 * v1 + z2 * v2
    k, j = 3 * R_EAR, 3 * L_EAR
    v0, v1, v2 = p[k] - p[j], p[k + 1] - p[j + 1], p[k + 2] - p[j + 2]
    e0 = x0 * v0 + x1 * v1 + x2 * v2
    e1 = y0 * v0 + y1 * v1 + y2 * v2
    v0, v1, v2 = up
    g0 = x0 * v0 + x1 * v1 + x2 * v2
    g1 = y0 * v0 + y1 * v1 + y2 * v2
    g2 = z0 * v0 + z1 * v1 + z2 * v2
    k, j = 3 * R_HIP, 3 * L_HIP
    v0, v1, v2 = p[k] - p[j], p[k + 1] - p[j + 1], p[k + 2] - p[j + 2]
    i0 = x0 * v0 + x1 * v1 + x2 * v2
    i1 = y0 * v0 + y1 * v1 + y2 * v2
    mid = ((r0 + l0) * 0.5, (r1 + l1) * 0.5, (r2 + l2) * 0.5)
    deg = _degrees
    at2 = _atan2
    return (x0, x1, x2), (y0, y1, y2), (z0, z1, z2), [
        deg(at2(h1, h2)),
        deg(at2(h0, h2)),
        deg(at2(e1, e0)),
        deg(at2(-g1, g2)),
        deg(at2(-g0, g2)),
        deg(at2(-i1, i0)),
    ], mid


def _angle6(u0: float, u1: float, u2: float, v0: float, v1: float, v2: float) -> float:
    """angles._angle_deg of (u0, u1, u2), (v0, v1, v2): unsigned angle, atan2 form,
    degrees; NaN for a zero vector. ``norm(cross(u, v))``, ``dot(u, v)`` written out (the
    same operations in the same order: the same bits), without tuples (arm_angles builds
    none of its vectors)."""
    c0 = u1 * v2 - u2 * v1
    c1 = u2 * v0 - u0 * v2
    c2 = u0 * v1 - u1 * v0
    c = _sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    d = u0 * v0 + u1 * v1 + u2 * v2
    if _sqrt(u0 * u0 + u1 * u1 + u2 * u2) < 1e-9 or _sqrt(v0 * v0 + v1 * v1 + v2 * v2) < 1e-9:
        return _NAN
    return _degrees(_atan2(c, d))


def arm_angles(p: Sequence[float], s: int, up: Vec, neck_anchor: bool = True,
               trunk: Trunk | None = None) -> tuple[list[float], bool]:
    """angles.skeleton_angles for one frame of stream joints ``p``: the values in
    ``ARM_ANGLE_FIELDS`` order, and ``sagittal_defined``. ``neck_anchor``:
    ``angles.neck_is_anchor`` of the frame's source. ``trunk``: this frame's
    :func:`trunk_angles` when already computed (for the other arm).

    Every vector is written out as three floats (``sub``, ``dot``, ``body`` and
    ``_angle6`` inlined: with both arms scored per frame, their calls and tuples were
    a third of the scorer's time); the same operations in the same order, the same bits.
    """
    k = 3 * NECK
    n0, n1, n2 = p[k], p[k + 1], p[k + 2]
    k = 3 * TORSO
    t0, t1, t2 = p[k], p[k + 1], p[k + 2]
    k = 3 * (R_SHOULDER if s > 0 else L_SHOULDER)
    s0, s1, s2 = p[k], p[k + 1], p[k + 2]
    k = 3 * ELBOW
    e0, e1, e2 = p[k], p[k + 1], p[k + 2]
    k = 3 * WRIST
    h0, h1, h2 = p[k], p[k + 1], p[k + 2]
    up0, up1, up2 = e0 - s0, e1 - s1, e2 - s2  # upper arm
    fo0, fo1, fo2 = h0 - e0, h1 - e1, h2 - e2  # forearm
    # Paper's formulas (angles.paper_arm_angles).
    ang = _angle6
    alpha_s = ang(t0 - n0, t1 - n1, t2 - n2, up0, up1, up2)
    alpha_c = ang(n0 - s0, n1 - s1, n2 - s2, up0, up1, up2) - 90.0
    beta_s = ang(fo0, fo1, fo2, up0, up1, up2)
    beta_t = 90.0 - ang(s0 - n0, s1 - n1, s2 - n2, fo0, fo1, fo2)
    x, y, z, neck_trunk, mid = trunk if trunk is not None else trunk_angles(p, up)
    x0, x1, x2 = x
    y0, y1, y2 = y
    z0, z1, z2 = z
    # body(v) = (dot(x, v), dot(y, v), dot(z, v))
    u0 = x0 * up0 + x1 * up1 + x2 * up2
    u1 = y0 * up0 + y1 * up1 + y2 * up2
    u2 = z0 * up0 + z1 * up1 + z2 * up2
    f0 = x0 * fo0 + x1 * fo1 + x2 * fo2
    f1 = y0 * fo0 + y1 * fo1 + y2 * fo2
    f2 = z0 * fo0 + z1 * fo1 + z2 * fo2
    a = _sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    b = _sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    hyp = math.hypot(u1, u2)
    # numpy: hyp / 0 = inf >= ratio, 0 / 0 = NaN -> False; NaN stays False.
    sag = hyp > 0.0 if a == 0.0 else hyp / a >= SAGITTAL_DEFINED_MIN_RATIO
    # angles.shoulder_anchor: the clavicle, else the neck where it is on the shoulder line
    k = 3 * CLAVICLE
    c0, c1, c2 = p[k], p[k + 1], p[k + 2]
    if _isfinite(c0) and _isfinite(c1) and _isfinite(c2):
        w0, w1, w2 = s0 - c0, s1 - c1, s2 - c2
    elif neck_anchor:
        w0, w1, w2 = s0 - n0, s1 - n1, s2 - n2
    else:
        w0 = w1 = w2 = _NAN
    v0 = x0 * w0 + x1 * w1 + x2 * w2
    v2 = z0 * w0 + z1 * w1 + z2 * w2
    deg = _degrees
    at2 = _atan2
    m0, m1, m2 = mid
    return [
        alpha_s, alpha_c, beta_s, beta_t,
        deg(at2(u1, -u2)),
        asin_deg(s * u0, a),
        ang(u0, u1, u2, 0.0, 0.0, -1.0),  # the angle to _DOWN
        beta_s,
        asin_deg(s * f0, b),
        deg(at2(v2, s * v0)),
        *neck_trunk,
        a, b,
        s * (x0 * (h0 - m0) + x1 * (h1 - m1) + x2 * (h2 - m2)),
        s * (x0 * (s0 - m0) + x1 * (s1 - m1) + x2 * (s2 - m2)),
    ], sag


# --------------------------------------------------------------------------- records


def frozen_replace(obj: T, **changes: object) -> T:
    """``dataclasses.replace(obj, **changes)`` for a frozen, non-slots dataclass
    without ``__post_init__`` (what :func:`frozen_builder` builds): the same object,
    its instance dict copied and the changes stored, without the generated
    ``__init__``'s per-field ``object.__setattr__`` (Pipeline's Steps on demand)."""
    cls = type(obj)
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        raise TypeError(f"{cls.__name__} needs dataclasses.replace")
    unknown = changes.keys() - obj.__dict__.keys()
    if unknown:
        raise TypeError(f"{cls.__name__} has no fields {sorted(unknown)}")
    o = object.__new__(cls)
    d = o.__dict__
    d.update(obj.__dict__)
    d.update(changes)
    return o


def frozen_builder(cls: type[T]) -> Callable[..., T]:
    """A positional constructor for a frozen (non-slots) dataclass that skips the
    per-field ``object.__setattr__`` of the generated ``__init__`` (~3x faster for 20
    fields).  Only for classes without ``__post_init__``; values in field order."""
    names = tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        raise TypeError(f"{cls.__name__} needs its own __init__")
    # Generated, as dataclasses generates __init__: one store per field into the
    # instance dict, in field order (the same dict as ``update(zip(names, values))``, at
    # a third of its cost: ~3 of a glove sample's frame-building microseconds).
    # The names are the dataclass's field identifiers.
    args = ", ".join(names)
    body = "".join(f"    d[{n!r}] = {n}\n" for n in names)
    src = f"def build({args}):\n    o = new(cls)\n    d = o.__dict__\n{body}    return o\n"
    env: dict[str, object] = {"new": object.__new__, "cls": cls}
    exec(src, env)  # noqa: S102 - source built above from the field names only
    return env["build"]  # type: ignore[return-value]
