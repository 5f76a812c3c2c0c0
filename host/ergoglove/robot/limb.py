"""A simulated Baxter limb on a simulated clock, shaped like ``baxter_interface.Limb``.

Joint dicts use baxter_interface's names (``left_s0`` ... ``right_w2``). Position mode only:
``set_joint_positions`` sets a target, and every ``step(dt)`` moves the joints towards it
with each joint's speed at most ``speed_ratio`` times its URDF velocity limit. The whole
joint step is scaled by one factor, so the arm travels a straight line in joint space and
no joint exceeds its own bound (the slowest joint sets the pace). There is no dynamics:
the simulated servo tracks perfectly within those bounds, which is what the assistant and
the safety layer need to be exercised against; gravity sag and overshoot are not modelled.

Time is the limb's own ``time`` (s), advanced only by ``step``; ``Baxter`` steps both arms
together so their clocks agree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .baxter_kinematics import NEUTRAL_POSE, ArmKinematics, Side
from .transforms import FloatArray, quaternion_from_matrix

__all__ = [
    "DEFAULT_SPEED_RATIO",
    "JOINT_ANGLE_TOLERANCE",
    "Baxter",
    "EndpointPose",
    "JointMoveResult",
    "Limb",
]

# baxter_interface defaults: settings.JOINT_ANGLE_TOLERANCE (rad) and the position-mode
# speed ratio Limb uses until set_joint_position_speed is called.
JOINT_ANGLE_TOLERANCE = 0.008726646
DEFAULT_SPEED_RATIO = 0.3


@dataclass(frozen=True, slots=True)
class EndpointPose:
    """Gripper pose in the base frame: position (m), orientation quaternion (x, y, z, w)."""

    position: FloatArray
    orientation: FloatArray
    transform: FloatArray  # 4x4, the same pose


@dataclass(frozen=True, slots=True)
class JointMoveResult:
    """Outcome of ``move_to_joint_positions``: exactly one of reached / timed_out is true."""

    reached: bool
    timed_out: bool
    elapsed_s: float
    max_error_rad: float  # largest |target - actual| at the end
    worst_joint: str  # the joint with that error
    errors: dict[str, float]  # target - actual per joint, rad


class Limb:
    """One simulated arm. ``q`` starts at ``initial`` (default: Rethink's neutral pose)."""

    def __init__(
        self,
        side: Side,
        initial: npt.ArrayLike | None = None,
        *,
        kinematics: ArmKinematics | None = None,
    ) -> None:
        self.kinematics = kinematics if kinematics is not None else ArmKinematics(side)
        if self.kinematics.side != side:
            raise ValueError("kinematics is for the other arm")
        self.name: Side = side
        q0 = NEUTRAL_POSE if initial is None else np.asarray(initial, dtype=float)
        if q0.shape != (7,) or not np.all(np.isfinite(q0)):
            raise ValueError("initial joint angles must be 7 finite values")
        if not self.kinematics.within_limits(q0):
            raise ValueError("initial joint angles outside the joint limits")
        self._q: FloatArray = q0.astype(float).copy()
        self._qd: FloatArray = np.zeros(7)
        self._target: FloatArray = self._q.copy()
        self._speed_ratio = DEFAULT_SPEED_RATIO
        self.time = 0.0

    # ---- state (baxter_interface names) ---------------------------------------------------

    def joint_names(self) -> list[str]:
        return list(self.kinematics.joint_names)

    def joint_angles(self) -> dict[str, float]:
        return self.kinematics.as_dict(self._q)

    def joint_angle(self, joint: str) -> float:
        return self.joint_angles()[joint]

    def joint_velocities(self) -> dict[str, float]:
        return self.kinematics.as_dict(self._qd)

    @property
    def q(self) -> FloatArray:
        """Joint angles as an array s0..w2 (a copy)."""
        return self._q.copy()

    @property
    def qd(self) -> FloatArray:
        """Joint velocities of the last step, rad/s (a copy)."""
        return self._qd.copy()

    @property
    def target(self) -> FloatArray:
        return self._target.copy()

    def endpoint_pose(self) -> EndpointPose:
        t = self.kinematics.fk(self._q)
        return EndpointPose(t[:3, 3].copy(), quaternion_from_matrix(t[:3, :3]), t)

    def endpoint_velocity(self) -> tuple[FloatArray, FloatArray]:
        """(linear m/s, angular rad/s) of the gripper in the base frame over the last step."""
        v = self.kinematics.jacobian(self._q) @ self._qd
        return v[:3], v[3:]

    def is_moving(self, tol: float = 1e-12) -> bool:
        return bool(np.any(np.abs(self._target - self._q) > tol))

    # ---- commands ---------------------------------------------------------------------------

    def set_joint_position_speed(self, speed: float) -> None:
        """Ratio (0, 1] of the URDF velocity limits used by later position commands."""
        self._speed_ratio = self._check_ratio(speed)

    @property
    def speed_ratio(self) -> float:
        return self._speed_ratio

    def set_joint_positions(
        self, positions: Mapping[str, float], speed_ratio: float | None = None
    ) -> None:
        """Set the position target; joints not named keep their current target.

        Raises ValueError for unknown joints, non-finite values or values outside the
        joint limits: a limb command that is out of range is a bug upstream, not something
        to clamp quietly here (the safety layer plans within the limits)."""
        if speed_ratio is not None:
            self._speed_ratio = self._check_ratio(speed_ratio)
        names = self.kinematics.joint_names
        unknown = set(positions) - set(names)
        if unknown:
            raise ValueError(f"unknown joints for the {self.name} arm: {sorted(unknown)}")
        new = self._target.copy()
        for i, n in enumerate(names):
            if n in positions:
                new[i] = float(positions[n])
        self.set_joint_array(new)

    def set_joint_array(self, target: npt.ArrayLike, speed_ratio: float | None = None) -> None:
        """``set_joint_positions`` for an s0..w2 array (same checks)."""
        if speed_ratio is not None:
            self._speed_ratio = self._check_ratio(speed_ratio)
        t = np.asarray(target, dtype=float)
        if t.shape != (7,) or not np.all(np.isfinite(t)):
            raise ValueError("joint target must be 7 finite values")
        if not self.kinematics.within_limits(t, tol=1e-9):
            raise ValueError(f"joint target outside the joint limits: {t}")
        self._target = self.kinematics.clamp(t)

    def stop(self) -> None:
        """Hold the current position: the target becomes the present angles, velocity 0."""
        self._target = self._q.copy()
        self._qd = np.zeros(7)

    def step(self, dt: float) -> None:
        """Advance the simulation by ``dt`` seconds."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
        delta = self._target - self._q
        max_step = self._speed_ratio * self.kinematics.velocity_limits * dt
        mag = np.abs(delta)
        with np.errstate(divide="ignore"):
            scale = float(np.min(np.where(mag > 0.0, max_step / np.maximum(mag, 1e-300), np.inf)))
        scale = min(1.0, scale)
        moved = delta * scale
        self._q = self.kinematics.clamp(self._q + moved)
        self._qd = moved / dt
        self.time += dt

    def move_to_joint_positions(
        self,
        positions: Mapping[str, float],
        timeout: float = 15.0,
        threshold: float = JOINT_ANGLE_TOLERANCE,
        *,
        speed_ratio: float | None = None,
        dt: float = 0.01,
    ) -> JointMoveResult:
        """Command ``positions`` and step the simulation until every joint is within
        ``threshold`` (rad) of it, or ``timeout`` (simulated s) passes. On timeout the arm
        stops where it is (holds), so nothing keeps moving unmonitored."""
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise ValueError("timeout must be positive")
        if not (math.isfinite(threshold) and threshold > 0.0):
            raise ValueError("threshold must be positive")
        self.set_joint_positions(positions, speed_ratio)
        goal = self._target.copy()
        named = np.array([n in positions for n in self.kinematics.joint_names])
        start = self.time
        while True:
            err = np.where(named, goal - self._q, 0.0)
            elapsed = self.time - start
            if float(np.max(np.abs(err))) <= threshold:
                return self._move_result(True, False, elapsed, err)
            if elapsed >= timeout - 1e-12:
                self.stop()
                return self._move_result(False, True, elapsed, err)
            self.step(min(dt, max(timeout - elapsed, 1e-9)))

    def move_to_neutral(self, timeout: float = 15.0) -> JointMoveResult:
        return self.move_to_joint_positions(self.kinematics.as_dict(NEUTRAL_POSE), timeout)

    def _move_result(
        self, reached: bool, timed_out: bool, elapsed: float, err: FloatArray
    ) -> JointMoveResult:
        i = int(np.argmax(np.abs(err)))
        names = self.kinematics.joint_names
        return JointMoveResult(
            reached, timed_out, elapsed, float(abs(err[i])), names[i],
            {n: float(e) for n, e in zip(names, err, strict=True)},
        )

    @staticmethod
    def _check_ratio(r: float) -> float:
        if not (math.isfinite(r) and 0.0 < r <= 1.0):
            raise ValueError(f"speed ratio must be in (0, 1], got {r}")
        return float(r)


class Baxter:
    """Both arms on one simulated clock. The arm not holding the workpiece stays idle
    (it keeps its pose because nothing commands it)."""

    def __init__(
        self, left_initial: npt.ArrayLike | None = None, right_initial: npt.ArrayLike | None = None
    ) -> None:
        self.left = Limb("left", left_initial)
        self.right = Limb("right", right_initial)
        self.time = 0.0

    def limb(self, side: Side) -> Limb:
        if side == "left":
            return self.left
        if side == "right":
            return self.right
        raise ValueError(f"side must be 'left' or 'right', not {side!r}")

    def step(self, dt: float) -> None:
        self.left.step(dt)
        self.right.step(dt)
        self.time += dt
