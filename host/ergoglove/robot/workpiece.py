"""The workpiece: a box rigidly held in one gripper, with named target points on it.

Everything about the box is stored in the gripper frame (it does not slip), so its pose in
any frame is the gripper's pose composed with a constant transform. The box's own frame
has its origin at the box centre and its axes along the box edges.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from .transforms import FloatArray, invert, make_transform

__all__ = ["Target", "Workpiece", "study_box"]


@dataclass(frozen=True, slots=True)
class Target:
    """A point to be reached and the outward unit normal of the surface it lies on."""

    name: str
    point: FloatArray  # (3,) m
    normal: FloatArray  # (3,) unit

    def transformed(self, t: FloatArray) -> Target:
        return Target(self.name, t[:3, :3] @ self.point + t[:3, 3], t[:3, :3] @ self.normal)


@dataclass(frozen=True)
class Workpiece:
    """``size``: edge lengths (m) along the box's x, y, z; ``T_gripper_box``: the box frame
    in the gripper frame; ``targets``: target points and normals in the gripper frame."""

    size: FloatArray
    T_gripper_box: FloatArray
    targets: Mapping[str, Target] = field(default_factory=dict)

    def __post_init__(self) -> None:
        size = np.asarray(self.size, dtype=float)
        if size.shape != (3,) or not np.all(size > 0.0):
            raise ValueError("size must be three positive lengths")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "targets", MappingProxyType(dict(self.targets)))
        # The followed points in the gripper frame, once: the planner evaluates them at
        # every sub-sample of every waypoint segment.
        local = self.points(np.eye(4), _cached=False)
        local.setflags(write=False)
        object.__setattr__(self, "_local_points", local)

    @property
    def local_points(self) -> FloatArray:
        """``points`` in the gripper frame (read-only), for batched evaluation."""
        return self._local_points  # type: ignore[attr-defined,no-any-return]

    @classmethod
    def from_box_frame(
        cls,
        size: npt.ArrayLike,
        T_gripper_box: npt.ArrayLike,
        targets_box: Mapping[str, tuple[npt.ArrayLike, npt.ArrayLike]],
    ) -> Workpiece:
        """Targets given as (point, normal) in the box frame, stored in the gripper frame."""
        t = np.asarray(T_gripper_box, dtype=float)
        out: dict[str, Target] = {}
        for name, (p, n) in targets_box.items():
            nv = np.asarray(n, dtype=float)
            out[name] = Target(name, np.asarray(p, dtype=float), nv / np.linalg.norm(nv))
            out[name] = out[name].transformed(t)
        return cls(np.asarray(size, dtype=float), t, out)

    def box_pose(self, T_frame_gripper: FloatArray) -> FloatArray:
        """The box frame in the frame the gripper pose is given in."""
        return T_frame_gripper @ self.T_gripper_box

    def corners(self, T_frame_gripper: FloatArray) -> FloatArray:
        """(8, 3) corners of the box in that frame."""
        half = self.size / 2.0
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        t = self.box_pose(T_frame_gripper)
        return (signs * half) @ t[:3, :3].T + t[:3, 3]

    def target(self, name: str, T_frame_gripper: FloatArray) -> Target:
        """Target ``name`` (point and normal) in the frame the gripper pose is given in."""
        return self.targets[name].transformed(T_frame_gripper)

    def targets_in(self, T_frame_gripper: FloatArray) -> dict[str, Target]:
        return {n: t.transformed(T_frame_gripper) for n, t in self.targets.items()}

    def points(self, T_frame_gripper: FloatArray, *, _cached: bool = True) -> FloatArray:
        """Every point the safety checks follow: corners, targets and the gripper origin."""
        if _cached:
            t = np.asarray(T_frame_gripper, dtype=float)
            return self._local_points @ t[:3, :3].T + t[:3, 3]  # type: ignore[attr-defined]
        extra = [t.point for t in self.targets_in(T_frame_gripper).values()]
        extra.append(T_frame_gripper[:3, 3])
        return np.vstack([self.corners(T_frame_gripper), np.array(extra)])


def study_box(
    T_base_gripper: FloatArray,
    size: npt.ArrayLike = (0.30, 0.40, 0.25),
    inset: float = 0.06,
) -> Workpiece:
    """The box of the paper's study (Figure 9), held from the robot's side.

    At the given grip pose the box's edges are aligned with the base axes, its robot-side
    face (-x) touches the gripper origin and it extends along base +x, towards the worker.
    Six targets in three pairs across the box's width, ``inset`` m in from the worker-side
    edge: odd numbers on the lower face (normal -z), even ones on the upper face (normal
    +z), pair k = (2k-1, 2k) at base y offsets (+w/4, 0, -w/4) from the box centre. The
    paper gives the layout only as a drawing; this is our reading of it.
    """
    sz = np.asarray(size, dtype=float)
    r_base_box = np.eye(3)
    centre = T_base_gripper[:3, 3] + np.array([sz[0] / 2.0, 0.0, 0.0])
    T_base_box = make_transform(r_base_box, centre)
    T_gripper_box = invert(T_base_gripper) @ T_base_box
    x = sz[0] / 2.0 - inset
    targets: dict[str, tuple[npt.ArrayLike, npt.ArrayLike]] = {}
    for k, y in enumerate((sz[1] / 4.0, 0.0, -sz[1] / 4.0)):
        targets[str(2 * k + 1)] = ((x, y, -sz[2] / 2.0), (0.0, 0.0, -1.0))
        targets[str(2 * k + 2)] = ((x, y, sz[2] / 2.0), (0.0, 0.0, 1.0))
    return Workpiece.from_box_frame(sz, T_gripper_box, targets)
