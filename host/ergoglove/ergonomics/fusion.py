"""Fusing the glove (~100 Hz) and the skeleton (~30 Hz).

Alignment is by timestamp on one clock (the caller's): each output instant takes the
latest sample of each stream at or before it (causal, as the stream scorer does), and
carries its age so staleness can be judged downstream.  ``align="interpolate"`` in the
recording scorer interpolates skeleton joints between frames instead (offline only).

When the camera loses the hand but still sees the shoulder and elbow, the forearm IMU
keeps the lower-arm angles alive for a bounded time (default 1 s): the elbow -> wrist
direction is the forearm IMU's long axis (known from calibration) turned from the IMU's
world frame into the camera's.  Both frames share "up" (gravity); the remaining heading
offset is learnt while camera and IMU both see the forearm.  The wrist is put at the
calibrated distance b from the elbow.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .skeleton import JOINT_INDEX, Arm, Skeleton
from .wrist import WORLD_UP, WristModel

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

# A forearm closer than this to vertical (horizontal part < 30 % of its length) says
# nothing about heading.
MIN_HORIZONTAL_FRACTION = 0.3


def latest_index(t_source: npt.ArrayLike, t_out: npt.ArrayLike) -> tuple[IntArray, FloatArray]:
    """For each output time, the index of the latest source sample at or before it (-1 if
    none) and its age in seconds (inf if none).  ``t_source`` must increase strictly."""
    ts = np.asarray(t_source, dtype=np.float64)
    to = np.asarray(t_out, dtype=np.float64)
    if ts.ndim != 1 or to.ndim != 1:
        raise ValueError("timestamps must be 1-D")
    if ts.size and np.any(np.diff(ts) <= 0):
        raise ValueError("source timestamps must increase strictly")
    idx = np.searchsorted(ts, to, side="right") - 1
    if not ts.size:  # no sample at all (a skeleton-only recording): none for any instant
        return idx.astype(np.int64), np.full(to.shape, np.inf)
    age = np.where(idx >= 0, to - ts[np.maximum(idx, 0)], np.inf)
    return idx.astype(np.int64), age


def _rotation_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Smallest rotation matrix taking unit vector a onto unit vector b."""
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c < -1.0 + 1e-9:  # opposite: turn 180 deg about any axis perpendicular to a
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _about_axis(axis: FloatArray, cos_a: float, sin_a: float) -> FloatArray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + sin_a * k + (1.0 - cos_a) * (k @ k)


class HeadingAlignment:
    """IMU world -> camera frame rotation: gravity-aligned, heading learnt from the forearm.

    ``update`` takes matching forearm directions (camera frame, IMU world frame) and keeps
    an exponentially weighted circular mean of the heading offset; ``rotation`` is None
    until one usable pair has been seen.
    """

    def __init__(
        self,
        camera_up: npt.ArrayLike,
        imu_up: npt.ArrayLike = WORLD_UP,
        weight: float = 0.1,
    ) -> None:
        up = np.asarray(camera_up, dtype=np.float64)
        self.camera_up = up / np.linalg.norm(up)
        iu = np.asarray(imu_up, dtype=np.float64)
        self._tilt = _rotation_between(iu / np.linalg.norm(iu), self.camera_up)
        self.weight = float(weight)
        self._c = 0.0
        self._s = 0.0
        self._n = 0
        # Plain-float copies for the per-frame path (update3 / rotation_rows).
        self._up3: tuple[float, float, float] = tuple(self.camera_up.tolist())  # type: ignore[assignment]
        self._tilt_rows = tuple(tuple(r) for r in self._tilt.tolist())
        self._rows: tuple[tuple[float, ...], ...] | None = None

    def heading_offsets(self, d_camera: FloatArray, d_imu: FloatArray) -> FloatArray:
        """Per pair, the heading offset (rad) about camera up; NaN where unusable."""
        up = self.camera_up
        dc = np.asarray(d_camera, dtype=np.float64)
        di = np.einsum("ij,...j->...i", self._tilt, d_imu)
        hc = dc - np.sum(dc * up, -1, keepdims=True) * up
        hi = di - np.sum(di * up, -1, keepdims=True) * up
        nc = np.linalg.norm(hc, axis=-1)
        ni = np.linalg.norm(hi, axis=-1)
        ok = (nc > MIN_HORIZONTAL_FRACTION * np.linalg.norm(dc, axis=-1)) & (
            ni > MIN_HORIZONTAL_FRACTION
        )
        ang = np.arctan2(np.sum(np.cross(hi, hc) * up, -1), np.sum(hi * hc, -1))
        return np.where(ok, ang, np.nan)

    def update(self, d_camera: FloatArray, d_imu: FloatArray) -> None:
        psi = float(self.heading_offsets(d_camera, d_imu))
        if not np.isfinite(psi):
            return
        w = 1.0 if self._n == 0 else self.weight
        self._c = (1 - w) * self._c + w * np.cos(psi)
        self._s = (1 - w) * self._s + w * np.sin(psi)
        self._n += 1
        self._rows = None

    def update3(self, d_camera: tuple[float, float, float],
                d_imu: tuple[float, float, float]) -> None:
        """:meth:`update` for one pair of plain-float 3-vectors (same formulas)."""
        up = self._up3
        t0, t1, t2 = self._tilt_rows
        di = (t0[0] * d_imu[0] + t0[1] * d_imu[1] + t0[2] * d_imu[2],
              t1[0] * d_imu[0] + t1[1] * d_imu[1] + t1[2] * d_imu[2],
              t2[0] * d_imu[0] + t2[1] * d_imu[1] + t2[2] * d_imu[2])
        dc = d_camera
        kc = dc[0] * up[0] + dc[1] * up[1] + dc[2] * up[2]
        ki = di[0] * up[0] + di[1] * up[1] + di[2] * up[2]
        hc = (dc[0] - kc * up[0], dc[1] - kc * up[1], dc[2] - kc * up[2])
        hi = (di[0] - ki * up[0], di[1] - ki * up[1], di[2] - ki * up[2])
        nc = math.sqrt(hc[0] * hc[0] + hc[1] * hc[1] + hc[2] * hc[2])
        ni = math.sqrt(hi[0] * hi[0] + hi[1] * hi[1] + hi[2] * hi[2])
        ndc = math.sqrt(dc[0] * dc[0] + dc[1] * dc[1] + dc[2] * dc[2])
        if not (nc > MIN_HORIZONTAL_FRACTION * ndc and ni > MIN_HORIZONTAL_FRACTION):
            return
        cr = (hi[1] * hc[2] - hi[2] * hc[1], hi[2] * hc[0] - hi[0] * hc[2],
              hi[0] * hc[1] - hi[1] * hc[0])
        psi = math.atan2(cr[0] * up[0] + cr[1] * up[1] + cr[2] * up[2],
                         hi[0] * hc[0] + hi[1] * hc[1] + hi[2] * hc[2])
        if not math.isfinite(psi):
            return
        w = 1.0 if self._n == 0 else self.weight
        self._c = (1 - w) * self._c + w * math.cos(psi)
        self._s = (1 - w) * self._s + w * math.sin(psi)
        self._n += 1
        self._rows = None

    def rotation_rows(self) -> tuple[tuple[float, ...], ...] | None:
        """:attr:`rotation` as nested tuples, cached until the next update."""
        if self._rows is None:
            rot = self.rotation
            if rot is None:
                return None
            self._rows = tuple(tuple(r) for r in rot.tolist())
        return self._rows

    def set_from_many(self, d_camera: FloatArray, d_imu: FloatArray) -> None:
        """Offline: circular mean over all usable pairs."""
        psi = self.heading_offsets(d_camera, d_imu)
        psi = psi[np.isfinite(psi)]
        if psi.size:
            self._c, self._s, self._n = float(np.mean(np.cos(psi))), float(
                np.mean(np.sin(psi))
            ), int(psi.size)
            self._rows = None

    @property
    def rotation(self) -> FloatArray | None:
        r = np.hypot(self._c, self._s)
        if self._n == 0 or r < 1e-6:
            return None
        return _about_axis(self.camera_up, self._c / r, self._s / r) @ self._tilt


def forearm_directions(skeleton: Skeleton, arm: Arm) -> FloatArray:
    """Unit elbow -> wrist vectors in the camera frame (NaN where missing)."""
    f = skeleton.joint(f"{arm}_wrist") - skeleton.joint(f"{arm}_elbow")
    n = np.linalg.norm(f, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return f / n


def reconstruct_wrist(
    skeleton: Skeleton,
    arm: Arm,
    model: WristModel,
    q_forearm: FloatArray,
    alignment: FloatArray,
    lower_arm_length: float,
    where: npt.NDArray[np.bool_],
) -> Skeleton:
    """Skeleton with the wrist put at elbow + b * (forearm IMU direction) where ``where``."""
    d_imu = model.forearm_distal_world(q_forearm)
    d_cam = np.einsum("ij,...j->...i", alignment, d_imu)
    p = skeleton.positions.copy()
    i_e, i_w = JOINT_INDEX[f"{arm}_elbow"], JOINT_INDEX[f"{arm}_wrist"]
    new = p[..., i_e, :] + lower_arm_length * d_cam
    p[..., i_w, :] = np.where(np.asarray(where)[..., None], new, p[..., i_w, :])
    return Skeleton(p, timestamp=skeleton.timestamp, up=skeleton.up, camera=skeleton.camera,
                    source=skeleton.source, mirrored=skeleton.mirrored)
