"""The body frame of the working note: right-handed, fixed to the trunk.

- x: to the person's right (left shoulder -> right shoulder, made orthogonal to z),
- y: anterior, towards the workpiece and the robot (y = z cross x),
- z: up the trunk (torso joint -> neck joint),
origin at the shoulder of the working arm.  All robot responses are expressed here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .skeleton import Arm, Skeleton, arm_sign

FloatArray = npt.NDArray[np.float64]


def _unit(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 1e-9, v / n, np.nan)


@dataclass(frozen=True)
class BodyFrame:
    """origin (..., 3) and axes (..., 3, 3) whose rows are x, y, z in source coordinates."""

    origin: FloatArray
    axes: FloatArray

    def vector_to_body(self, v: npt.ArrayLike) -> FloatArray:
        """Express source-frame direction vectors (..., 3) in the body frame."""
        return np.einsum("...ij,...j->...i", self.axes, np.asarray(v, dtype=np.float64))

    def vector_from_body(self, v: npt.ArrayLike) -> FloatArray:
        """Express body-frame direction vectors (..., 3) in the source frame."""
        return np.einsum("...ji,...j->...i", self.axes, np.asarray(v, dtype=np.float64))

    def point_to_body(self, p: npt.ArrayLike) -> FloatArray:
        return self.vector_to_body(np.asarray(p, dtype=np.float64) - self.origin)


def trunk_axes(skeleton: Skeleton) -> FloatArray:
    """Rows x (right), y (anterior), z (up the trunk) of the trunk, (..., 3, 3).

    NaN where a shoulder, the neck or the torso joint is missing.
    """
    z = _unit(skeleton.joint("neck") - skeleton.joint("torso"))
    across = skeleton.joint("right_shoulder") - skeleton.joint("left_shoulder")
    x = _unit(across - np.sum(across * z, axis=-1, keepdims=True) * z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-2)


def body_frame(skeleton: Skeleton, arm: Arm) -> BodyFrame:
    """Body frame with its origin at the working arm's shoulder."""
    arm_sign(arm)
    return BodyFrame(origin=skeleton.joint(f"{arm}_shoulder"), axes=trunk_axes(skeleton))
