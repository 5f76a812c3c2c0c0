"""A simulated Baxter limb on a simulated clock, shaped like ``baxter_interface.Limb``.

Joint dicts use baxter_interface's names (``left_s0`` ... ``right_w2``), and the methods
return what baxter_interface's ``Limb`` returns (RethinkRobotics/baxter_interface,
src/baxter_interface/limb.py): ``endpoint_pose()`` is ``{'position': Point(x, y, z),
'orientation': Quaternion(x, y, z, w)}``, ``endpoint_velocity()`` ``{'linear': Point,
'angular': Point}``, ``endpoint_effort()`` ``{'force': Point, 'torque': Point}``;
``set_joint_positions(positions, raw=False)`` (``raw`` selects RAW_POSITION_MODE, which on
the robot bypasses collision avoidance; it never changes the speed);
``set_joint_position_speed`` clips to [0, 1] as the robot does; ``move_to_joint_positions
(positions, timeout, threshold, test)`` aborts when ``test()`` is true and re-sends the
command every step as baxter_interface does at 100 Hz (without its 0.2 Hz low-pass
filter: the simulated servo is already rate-limited). Like the robot's joint controller,
a limb that gets no command for ``set_command_timeout`` s (default 0.2 s) holds where it
is: the hardware dead-man. Efforts are zero: there is no dynamics.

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
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .baxter_kinematics import GRIPPER_OFFSET_Z, NEUTRAL_POSE, ArmKinematics, Side
from .safety import is_real_number
from .transforms import FloatArray, quaternion_from_matrix

__all__ = [
    "DEFAULT_COMMAND_TIMEOUT_S",
    "DEFAULT_SPEED_RATIO",
    "JOINT_ANGLE_TOLERANCE",
    "Baxter",
    "EndpointPose",
    "JointMoveResult",
    "Limb",
    "Point",
    "Quaternion",
]

# baxter_interface defaults: settings.JOINT_ANGLE_TOLERANCE (rad) and the position-mode
# speed ratio Limb uses until set_joint_position_speed is called.
JOINT_ANGLE_TOLERANCE = 0.008726646
DEFAULT_SPEED_RATIO = 0.3
# Baxter's joint controller holds position when no JointCommand came for this long (s);
# set_command_timeout changes it (baxter_interface exit_control_mode's default, 0.2).
DEFAULT_COMMAND_TIMEOUT_S = 0.2


class Point(NamedTuple):
    """baxter_interface.Limb.Point."""

    x: float
    y: float
    z: float


class Quaternion(NamedTuple):
    """baxter_interface.Limb.Quaternion (x, y, z, w)."""

    x: float
    y: float
    z: float
    w: float


class EndpointPose(dict[str, Point | Quaternion]):
    """``{'position': Point, 'orientation': Quaternion}`` as baxter_interface returns it;
    ``.transform`` (4x4, ours) is the same pose for code that wants a matrix."""

    def __init__(self, transform: FloatArray) -> None:
        p = transform[:3, 3]
        q = quaternion_from_matrix(transform[:3, :3])
        super().__init__(position=Point(float(p[0]), float(p[1]), float(p[2])),
                         orientation=Quaternion(*(float(v) for v in q)))
        self.transform: FloatArray = transform.copy()


@dataclass(frozen=True, slots=True)
class JointMoveResult:
    """Outcome of ``move_to_joint_positions``: exactly one of reached / timed_out /
    aborted (``test()`` returned True) is true."""

    reached: bool
    timed_out: bool
    elapsed_s: float
    max_error_rad: float  # largest |target - actual| at the end
    worst_joint: str  # the joint with that error
    errors: dict[str, float]  # target - actual per joint, rad
    aborted: bool = False


class Limb:
    """One simulated arm. ``q`` starts at ``initial`` (default: Rethink's neutral pose)."""

    Point = Point
    Quaternion = Quaternion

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
        self._command_timeout = DEFAULT_COMMAND_TIMEOUT_S
        self._velocity_cmd: FloatArray | None = None  # velocity mode when set
        self._last_command_t = 0.0
        self.raw = False  # the mode of the last position command (RAW_POSITION_MODE)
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

    def joint_velocity(self, joint: str) -> float:
        return self.joint_velocities()[joint]

    def joint_efforts(self) -> dict[str, float]:
        """Zero: the simulation has no dynamics (the robot reports Nm here)."""
        return self.kinematics.as_dict(np.zeros(7))

    def joint_effort(self, joint: str) -> float:
        return self.joint_efforts()[joint]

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
        """``{'position': Point, 'orientation': Quaternion}`` of the endpoint (base frame)."""
        return EndpointPose(self.kinematics.fk(self._q))

    def endpoint_transform(self) -> FloatArray:
        """The endpoint pose as a 4x4 matrix (base frame)."""
        return self.kinematics.fk(self._q)

    def endpoint_velocity(self) -> dict[str, Point]:
        """``{'linear': Point m/s, 'angular': Point rad/s}`` over the last step (base)."""
        v = self.kinematics.jacobian(self._q) @ self._qd
        return {"linear": Point(*(float(x) for x in v[:3])),
                "angular": Point(*(float(x) for x in v[3:]))}

    def endpoint_effort(self) -> dict[str, Point]:
        """``{'force': Point, 'torque': Point}``: zero, the simulation has no dynamics."""
        return {"force": Point(0.0, 0.0, 0.0), "torque": Point(0.0, 0.0, 0.0)}

    def is_moving(self, tol: float = 1e-12) -> bool:
        return bool(np.any(np.abs(self._target - self._q) > tol))

    # ---- commands ---------------------------------------------------------------------------

    def set_joint_position_speed(self, speed: float) -> None:
        """Ratio of the URDF velocity limits for later position moves, clipped to [0, 1]
        as the robot does (0.3 by default). Not a real number, or NaN: ValueError."""
        if not is_real_number(speed) or not math.isfinite(float(speed)):
            raise ValueError(f"speed ratio must be a finite number, got {speed!r}")
        self._speed_ratio = min(max(float(speed), 0.0), 1.0)

    @property
    def speed_ratio(self) -> float:
        return self._speed_ratio

    def set_command_timeout(self, timeout: float) -> None:
        """Hold position when no command came for ``timeout`` s (the joint controller's
        timeout; positive and finite)."""
        if not is_real_number(timeout) or not (math.isfinite(float(timeout))
                                               and float(timeout) > 0.0):
            raise ValueError(f"command timeout must be a positive number, got {timeout!r}")
        self._command_timeout = float(timeout)

    def exit_control_mode(self, timeout: float = DEFAULT_COMMAND_TIMEOUT_S) -> None:
        """Back to position mode at the present angles (as baxter_interface does)."""
        self.set_command_timeout(timeout)
        self.set_joint_positions(self.joint_angles())

    def set_joint_positions(
        self, positions: Mapping[str, float], raw: bool = False, *,
        speed_ratio: float | None = None,
    ) -> None:
        """Set the position target; joints not named keep their current target.
        ``raw``: RAW_POSITION_MODE on the robot (no collision avoidance); the simulated
        servo moves the same, and the speed never changes with it. ``speed_ratio`` (ours,
        keyword only) is ``set_joint_position_speed`` before the command.

        Raises ValueError for unknown joints, non-numeric, non-finite values or values
        outside the joint limits, before anything changes: a limb command that is out of
        range is a bug upstream, not something to clamp quietly here."""
        if not isinstance(raw, bool):
            raise ValueError(f"raw must be True or False, got {raw!r}")
        names = self.kinematics.joint_names
        unknown = set(positions) - set(names)
        if unknown:
            raise ValueError(f"unknown joints for the {self.name} arm: {sorted(unknown)}")
        new = self._target.copy() if self._velocity_cmd is None else self._q.copy()
        for i, n in enumerate(names):
            if n in positions:
                v = positions[n]
                if not is_real_number(v):
                    raise ValueError(f"{n}: joint angle must be a number, got {v!r}")
                new[i] = float(v)
        self.set_joint_array(new, speed_ratio=speed_ratio)
        self.raw = raw

    def set_joint_array(self, target: npt.ArrayLike, speed_ratio: float | None = None) -> None:
        """``set_joint_positions`` for an s0..w2 array (same checks)."""
        t = np.asarray(target)
        if t.dtype.kind not in "iuf":
            raise ValueError(f"joint target must be numeric, got {t.dtype}")
        t = t.astype(float)
        if t.shape != (7,) or not np.all(np.isfinite(t)):
            raise ValueError("joint target must be 7 finite values")
        if not self.kinematics.within_limits(t, tol=1e-9):
            raise ValueError(f"joint target outside the joint limits: {t}")
        if speed_ratio is not None:
            self.set_joint_position_speed(speed_ratio)
        self._target = self.kinematics.clamp(t)
        self._velocity_cmd = None
        self._last_command_t = self.time

    def set_joint_velocities(self, velocities: Mapping[str, float]) -> None:
        """Velocity mode (rad/s, clipped to the URDF limits); joints not named: 0. The
        command must be repeated within the command timeout, else the limb holds."""
        names = self.kinematics.joint_names
        unknown = set(velocities) - set(names)
        if unknown:
            raise ValueError(f"unknown joints for the {self.name} arm: {sorted(unknown)}")
        v = np.zeros(7)
        for i, n in enumerate(names):
            if n in velocities:
                x = velocities[n]
                if not is_real_number(x) or not math.isfinite(float(x)):
                    raise ValueError(f"{n}: joint velocity must be a finite number, got {x!r}")
                v[i] = float(x)
        lim = self.kinematics.velocity_limits
        self._velocity_cmd = np.clip(v, -lim, lim)
        self._last_command_t = self.time

    def stop(self) -> None:
        """Hold the current position: the target becomes the present angles, velocity 0."""
        self._target = self._q.copy()
        self._qd = np.zeros(7)
        self._velocity_cmd = None

    def step(self, dt: float) -> None:
        """Advance the simulation by ``dt`` seconds."""
        if not is_real_number(dt) or not (math.isfinite(float(dt)) and float(dt) > 0.0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        dt = float(dt)
        if self.time - self._last_command_t > self._command_timeout + 1e-12:
            self.stop()  # the dead-man: no command within the timeout -> hold
        if self._velocity_cmd is not None:
            want = self.kinematics.clamp(self._q + self._velocity_cmd * dt)
            self._qd = (want - self._q) / dt
            self._q = want
            self._target = want.copy()
            self.time += dt
            return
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
        test: Callable[[], bool] | None = None,
        *,
        speed_ratio: float | None = None,
        dt: float = 0.01,
    ) -> JointMoveResult:
        """Command ``positions`` and step the simulation until every joint is within
        ``threshold`` (rad) of it, ``test()`` returns True (abort), or ``timeout``
        (simulated s) passes. The command is re-sent every step (baxter_interface: 100 Hz).
        On timeout or abort the arm stops where it is (holds)."""
        for name, v in (("timeout", timeout), ("threshold", threshold), ("dt", dt)):
            if not is_real_number(v) or not (math.isfinite(float(v)) and float(v) > 0.0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        if test is not None and not callable(test):
            raise ValueError("test must be a callable returning True to abort")
        self.set_joint_positions(positions, speed_ratio=speed_ratio)
        goal = self._target.copy()
        named = np.array([n in positions for n in self.kinematics.joint_names])
        start = self.time
        while True:
            err = np.where(named, goal - self._q, 0.0)
            elapsed = self.time - start
            if float(np.max(np.abs(err))) <= threshold:
                return self._move_result(True, False, elapsed, err)
            if test is not None and test() is True:
                self.stop()
                return self._move_result(False, False, elapsed, err, aborted=True)
            if elapsed >= timeout - 1e-12:
                self.stop()
                return self._move_result(False, True, elapsed, err)
            self.set_joint_array(goal)  # re-sent, as the robot needs (dead-man)
            self.step(min(dt, max(timeout - elapsed, 1e-9)))

    def move_to_neutral(self, timeout: float = 15.0) -> JointMoveResult:
        return self.move_to_joint_positions(self.kinematics.as_dict(NEUTRAL_POSE), timeout)

    def _move_result(
        self, reached: bool, timed_out: bool, elapsed: float, err: FloatArray,
        aborted: bool = False,
    ) -> JointMoveResult:
        i = int(np.argmax(np.abs(err)))
        names = self.kinematics.joint_names
        return JointMoveResult(
            reached, timed_out, elapsed, float(abs(err[i])), names[i],
            {n: float(e) for n, e in zip(names, err, strict=True)}, aborted,
        )


class Baxter:
    """Both arms on one simulated clock. The arm not holding the workpiece stays idle
    (it keeps its pose because nothing commands it)."""

    def __init__(
        self, left_initial: npt.ArrayLike | None = None, right_initial: npt.ArrayLike | None = None,
        *, tool_offset_z: float = GRIPPER_OFFSET_Z,
    ) -> None:
        self.left = Limb("left", left_initial,
                         kinematics=ArmKinematics("left", tool_offset_z))
        self.right = Limb("right", right_initial,
                          kinematics=ArmKinematics("right", tool_offset_z))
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
