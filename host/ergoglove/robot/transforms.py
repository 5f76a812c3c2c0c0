"""Rigid-body helpers (numpy only): homogeneous transforms, URDF rpy, rotation vectors.

Conventions: 4x4 homogeneous transforms ``T_a_b`` map coordinates in frame ``b`` to frame
``a``; rotation vectors are axis * angle (rad); quaternions are ``(x, y, z, w)`` as ROS and
baxter_interface give them.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = [
    "FloatArray",
    "invert",
    "make_transform",
    "matrix_from_rotvec",
    "quaternion_from_matrix",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_from_rpy",
    "rotvec_from_matrix",
    "is_rotation_matrix",
]

FloatArray = npt.NDArray[np.float64]


def rot_x(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> FloatArray:
    """URDF ``rpy``: fixed-axis roll about x, then pitch about y, then yaw about z,
    i.e. ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def make_transform(rotation: npt.ArrayLike, translation: npt.ArrayLike) -> FloatArray:
    t = np.eye(4)
    t[:3, :3] = np.asarray(rotation, dtype=float)
    t[:3, 3] = np.asarray(translation, dtype=float)
    return t


def invert(t: FloatArray) -> FloatArray:
    """Inverse of a rigid transform (uses R^T, cheaper and better conditioned than inv)."""
    r = t[:3, :3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t[:3, 3]
    return out


def is_rotation_matrix(r: npt.ArrayLike, tol: float = 1e-6) -> bool:
    m = np.asarray(r, dtype=float)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        return False
    return bool(np.allclose(m.T @ m, np.eye(3), atol=tol) and np.linalg.det(m) > 0.0)


def matrix_from_rotvec(v: npt.ArrayLike) -> FloatArray:
    """Rodrigues' formula."""
    w = np.asarray(v, dtype=float).reshape(3)
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def rotvec_from_matrix(r: npt.ArrayLike) -> FloatArray:
    """Log map SO(3) -> axis*angle, angle in [0, pi]; stable near 0 and near pi."""
    m = np.asarray(r, dtype=float)
    cos_a = max(-1.0, min(1.0, (float(np.trace(m)) - 1.0) / 2.0))
    angle = math.acos(cos_a)
    skew = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    if angle < 1e-6:
        return 0.5 * skew  # first order: R ~ I + [w]x
    if math.pi - angle > 1e-4:
        return angle / (2.0 * math.sin(angle)) * skew
    # Near pi the skew part vanishes; the axis is the dominant column of (R + I) / 2.
    b = (m + np.eye(3)) / 2.0
    i = int(np.argmax(np.diag(b)))
    axis = b[:, i] / math.sqrt(max(b[i, i], 1e-300))
    axis /= np.linalg.norm(axis)
    if float(axis @ skew) < 0.0:  # keep the sign consistent with the small residual skew
        axis = -axis
    return angle * axis


def quaternion_from_matrix(r: npt.ArrayLike) -> FloatArray:
    """Unit quaternion (x, y, z, w) with w >= 0 (Shepperd's method)."""
    m = np.asarray(r, dtype=float)
    tr = float(np.trace(m))
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s, 0.25 * s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = np.array([0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s,
                      (m[2, 1] - m[1, 2]) / s])
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = np.array([(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s,
                      (m[0, 2] - m[2, 0]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = np.array([(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s,
                      (m[1, 0] - m[0, 1]) / s])
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q
