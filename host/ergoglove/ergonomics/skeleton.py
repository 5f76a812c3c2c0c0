"""Skeleton: named joints in metres, in the coordinate frame of the source camera.

One type serves a single frame (positions (J, 3)) and a whole recording (positions
(N, J, 3)); every computation downstream broadcasts over the leading axes.

Joints that a source does not provide (e.g. the nose for OpenNI) or did not see in a
frame are NaN.  Angles computed from a NaN joint are NaN, and NaN is never scored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Arm = Literal["right", "left"]

JOINTS: tuple[str, ...] = (
    "head",
    "neck",
    "torso",
    "pelvis",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    # Optional cues used for the handedness check and neck twist; NaN when absent.
    "nose",
    "left_ear",
    "right_ear",
    "left_toe",
    "right_toe",
    # The shoulder girdle's medial end, for "shoulder raised" (RULA step 1 +1): Azure
    # Kinect Body Tracking's CLAVICLE_LEFT / CLAVICLE_RIGHT. NaN for other trackers.
    "left_clavicle",
    "right_clavicle",
)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINTS)}

# Joints an arm needs for the body frame and its four angles.
REQUIRED_FOR_ARM: tuple[str, ...] = (
    "neck",
    "torso",
    "left_shoulder",
    "right_shoulder",
)


def arm_sign(arm: Arm) -> int:
    """s = +1 for the right arm, -1 for the left (working note)."""
    if arm == "right":
        return 1
    if arm == "left":
        return -1
    raise ValueError(f"arm must be 'right' or 'left', got {arm!r}")


def _mirror_name(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


_SWAP = np.array([JOINT_INDEX[_mirror_name(n)] for n in JOINTS])


_UP = np.array([0.0, 0.0, 1.0])


class MirroredSkeletonError(ValueError):
    """The skeleton's left/right labels contradict its geometry (mirrored source)."""


@dataclass(frozen=True)
class Skeleton:
    """Joint positions in metres.

    positions: (..., J, 3) float64 in the order of ``JOINTS``; NaN = not available.
    timestamp: seconds, scalar or shape (...); the clock is the caller's.
    up: unit vector of world "up" in this frame (for trunk flexion against gravity).
    camera: the camera's position in this frame (for the handedness check), or None.
    source: name of the adapter that produced it.
    mirrored: result of the handedness check (None = not checked / inconclusive).
    """

    positions: FloatArray
    timestamp: float | FloatArray = 0.0
    up: FloatArray = field(default_factory=lambda: _UP.copy())
    camera: FloatArray | None = None
    source: str = "generic"
    mirrored: bool | None = None

    def __post_init__(self) -> None:
        # Array methods rather than np.any/np.all wrappers, one norm: a frame is built
        # per camera sample in the stream, so this runs ~30 times a second per person.
        p = np.asarray(self.positions, dtype=np.float64)
        if p.ndim < 2 or p.shape[-2:] != (len(JOINTS), 3):
            raise ValueError(
                f"positions must have shape (..., {len(JOINTS)}, 3), got {p.shape}"
            )
        if np.isinf(p).any():
            raise ValueError("positions contain infinite values")
        up = np.asarray(self.up, dtype=np.float64)
        # the norm on plain floats (np.linalg.norm costs ~5 us; NaN/inf fail the test)
        n = math.sqrt(sum(v * v for v in up.tolist())) if up.shape == (3,) else 0.0
        if not (n >= 1e-9 and math.isfinite(n)):
            raise ValueError(f"up must be a finite non-zero 3-vector, got {self.up!r}")
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "up", up / n)
        if self.camera is not None:
            object.__setattr__(self, "camera", np.asarray(self.camera, dtype=np.float64))

    def _with(self, **changes: object) -> Skeleton:
        """A copy with fields changed that are already valid (``mirrored``; ``up`` a
        float64 unit 3-vector): no re-validation, which costs more than the rest of
        the stream path's per-frame bookkeeping. Callers guarantee validity."""
        new = object.__new__(Skeleton)
        d = new.__dict__
        d.update(self.__dict__)
        d.update(changes)
        return new

    @classmethod
    def from_joints(
        cls,
        joints: dict[str, npt.ArrayLike],
        **kwargs: object,
    ) -> Skeleton:
        """Build from a {name: (..., 3)} mapping; unknown names raise, missing are NaN."""
        unknown = set(joints) - set(JOINTS)
        if unknown:
            raise KeyError(f"unknown joint names: {sorted(unknown)}")
        if not joints:
            raise ValueError("no joints given")
        first = np.asarray(next(iter(joints.values())), dtype=np.float64)
        lead = first.shape[:-1]
        p = np.full(lead + (len(JOINTS), 3), np.nan)
        for name, xyz in joints.items():
            a = np.asarray(xyz, dtype=np.float64)
            if a.shape != lead + (3,):
                raise ValueError(f"joint {name!r} has shape {a.shape}, expected {lead + (3,)}")
            p[..., JOINT_INDEX[name], :] = a
        return cls(positions=p, **kwargs)  # type: ignore[arg-type]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.positions.shape[:-2]

    def joint(self, name: str) -> FloatArray:
        """Position(s) of one joint, (..., 3)."""
        return self.positions[..., JOINT_INDEX[name], :]

    def has(self, name: str) -> npt.NDArray[np.bool_]:
        """True where the joint is available (all coordinates finite)."""
        return np.all(np.isfinite(self.joint(name)), axis=-1)

    def swapped_left_right(self) -> Skeleton:
        """The same points with left and right labels exchanged."""
        return replace(self, positions=self.positions[..., _SWAP, :], mirrored=None)

    def with_joint(self, name: str, xyz: npt.ArrayLike) -> Skeleton:
        p = self.positions.copy()
        p[..., JOINT_INDEX[name], :] = np.asarray(xyz, dtype=np.float64)
        return replace(self, positions=p)

    def __getitem__(self, index: int | slice | npt.NDArray[np.int64]) -> Skeleton:
        """Select frames of a recording."""
        if not self.batch_shape:
            raise IndexError("a single-frame skeleton cannot be indexed")
        ts = self.timestamp
        if isinstance(ts, np.ndarray) and ts.shape:
            ts = ts[index]
        return replace(self, positions=self.positions[index], timestamp=ts)
