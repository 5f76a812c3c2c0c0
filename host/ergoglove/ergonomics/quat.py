"""Unit quaternions (w, x, y, z), Hamilton convention, vectorised over leading axes.

A sensor quaternion ``q`` maps vectors from the sensor frame to the world frame:
``v_world = q * v_sensor * conj(q)``.  Products compose like rotation matrices:
``qmul(a, b)`` is "first b, then a" when acting on vectors.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# A BNO055 quaternion is 14-bit fixed point (1/2^14); norms within this band are
# rounding, anything further off is a corrupted sample.
UNIT_NORM_TOLERANCE = 1e-2


def as_quaternions(q: npt.ArrayLike, name: str = "quaternion") -> FloatArray:
    """Validate and normalise quaternions of shape (..., 4); raise on NaN or bad norm."""
    a = np.asarray(q, dtype=np.float64)
    if a.ndim == 0 or a.shape[-1] != 4:
        raise ValueError(f"{name} must have shape (..., 4) as (w, x, y, z), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite components")
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(np.abs(n - 1.0) > UNIT_NORM_TOLERANCE):
        worst = float(np.max(np.abs(n - 1.0)))
        raise ValueError(f"{name} is not a unit quaternion (norm off by {worst:.3g})")
    return a / n


def qmul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product a*b, broadcasting over leading axes."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qconj(q: FloatArray) -> FloatArray:
    """Conjugate = inverse for unit quaternions."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def qrotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q: FloatArray) -> FloatArray:
    """Rotation matrices (..., 3, 3) of unit quaternions."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - w * z)
    m[..., 0, 2] = 2 * (x * z + w * y)
    m[..., 1, 0] = 2 * (x * y + w * z)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - w * x)
    m[..., 2, 0] = 2 * (x * z - w * y)
    m[..., 2, 1] = 2 * (y * z + w * x)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def from_matrix(m: FloatArray) -> FloatArray:
    """Unit quaternions (w >= 0) of rotation matrices (..., 3, 3) (Shepperd's method)."""
    m = np.asarray(m, dtype=np.float64)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    # Four candidate forms; pick the one with the largest pivot for accuracy.
    cand = np.stack(
        [
            np.stack([1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                      m[..., 1, 0] - m[..., 0, 1]], -1),
            np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + 2 * m[..., 0, 0] - tr,
                      m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0],
                      1 + 2 * m[..., 1, 1] - tr, m[..., 1, 2] + m[..., 2, 1]], -1),
            np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0],
                      m[..., 1, 2] + m[..., 2, 1], 1 + 2 * m[..., 2, 2] - tr], -1),
        ],
        axis=-2,
    )
    pivots = np.stack([tr, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    k = np.argmax(pivots, axis=-1)
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def from_axis_angle(axis: npt.ArrayLike, angle_rad: npt.ArrayLike) -> FloatArray:
    """Quaternions rotating by angle_rad about axis (need not be unit)."""
    ax = np.asarray(axis, dtype=np.float64)
    ang = np.asarray(angle_rad, dtype=np.float64)
    ax = ax / np.linalg.norm(ax, axis=-1, keepdims=True)
    half = 0.5 * ang[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * ax], axis=-1)


def angle_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Rotation angle (rad, 0..pi) of conj(a)*b."""
    d = np.abs(np.sum(a * b, axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def mean(q: FloatArray) -> FloatArray:
    """Average of nearby unit quaternions (N, 4): the principal eigenvector of sum q q^T,
    which is sign-invariant (q and -q are the same rotation)."""
    m = np.einsum("ni,nj->ij", q, q)
    _, vecs = np.linalg.eigh(m)
    out = vecs[:, -1]
    return out if out[0] >= 0 else -out
