"""The one robot interface the assistant drives, and the types it speaks.

Frames. Commands are in the worker's *body frame* (method.md: origin at the working
shoulder, x to the person's right, y anterior towards the workpiece, z up). The robot
works in its *base frame*. The human-to-robot transform ``T_base_body`` (4x4, maps body
coordinates to base coordinates) is configuration, so the assistant never needs to know
where the robot stands. Directions (translations, rotation axes) map with its rotation
part only; points (pivots, targets) with the whole transform.

Move semantics, for every implementation: ``move_workpiece(t, r, pivot_body=c, stamp=s)``
moves every point p of the workpiece to ``R(r) (p - c) + c + t`` (body frame), starting
from where the workpiece *is* when the command arrives; a command during a move replaces
that move (reported as ``preempted``). The command carries ``stamp``, the time (on the
robot's clock, ``now()``) of the sensor data it was computed from, so stale data can be
refused. A refused command makes the robot hold: it stops any move in progress.

Time. ``now()`` is the robot's clock and ``step(dt)`` is the only way the loop lets time
pass for the robot: a simulation integrates ``dt``; a real robot runs its control loop for
``dt`` of its own time. Every implementation has a data watchdog: while a move runs, if
neither a command nor ``keepalive(stamp)`` has brought data newer than
``safety.watchdog_s`` (robot clock), the move is stopped and a ``watchdog`` fault is
reported in ``faults``. Faults of the robot itself (disabled, e-stop, lost link) are
reported there too, as ``robot_fault``.

A real robot is added by subclassing ``RobotInterface``; nothing above needs to change.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from .safety import IssueCode, SafetyConfig, SafetyIssue, SafetyVerdict, is_real_number
from .transforms import FloatArray, invert, is_rotation_matrix, make_transform, rot_z
from .workpiece import Target

__all__ = [
    "DEFAULT_T_BASE_BODY",
    "MoveResult",
    "MoveState",
    "RobotInterface",
    "WorkpiecePose",
    "body_to_base",
    "check_dt",
    "check_rigid_transform",
]


def check_dt(dt: object) -> float:
    """A control step: a real, finite, positive number of seconds (else ValueError)."""
    if isinstance(dt, numbers.Real) and is_real_number(dt):
        v = float(dt)
        if math.isfinite(v) and v > 0.0:
            return v
    raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")


def body_to_base(yaw_rad: float, origin_base: npt.ArrayLike) -> FloatArray:
    """``T_base_body`` for a worker standing upright: body z = base z, body frame turned
    by ``yaw_rad`` about z, working shoulder at ``origin_base`` (m)."""
    return make_transform(rot_z(yaw_rad), origin_base)


# The worker faces the robot across the workpiece: body y (anterior) = base -x, body x
# (the person's right) = base +y, z up; i.e. a 90 deg yaw. Working shoulder 1.30 m in front
# of the base origin, level with the default box's centre in y and 0.50 m above the base
# frame (Baxter's base sits near hip height on its pedestal). Set it from the real
# layout; the simulated worker may place the person elsewhere.
DEFAULT_T_BASE_BODY: FloatArray = body_to_base(math.pi / 2.0, (1.30, 0.15, 0.50))
DEFAULT_T_BASE_BODY.setflags(write=False)


def check_rigid_transform(t: npt.ArrayLike, name: str = "transform") -> FloatArray:
    m = np.asarray(t, dtype=float)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be a finite 4x4 matrix")
    if not is_rotation_matrix(m[:3, :3], tol=1e-6) or not np.allclose(m[3], [0, 0, 0, 1]):
        raise ValueError(f"{name} must be a rigid transform (rotation + translation)")
    return m.copy()


class MoveState(StrEnum):
    IDLE = "idle"  # nothing commanded yet
    MOVING = "moving"
    DONE = "done"  # the last accepted move finished
    STOPPED = "stopped"  # halted by stop() or by a refused command
    REFUSED = "refused"  # the last command was refused while idle; nothing moved


@dataclass(frozen=True)
class WorkpiecePose:
    """Where the workpiece is, measured (from the joint angles), at robot time ``stamp``."""

    stamp: float
    T_base_box: FloatArray
    T_body_box: FloatArray
    T_base_gripper: FloatArray
    targets_base: Mapping[str, Target]
    targets_body: Mapping[str, Target]


@dataclass(frozen=True)
class MoveResult:
    """What became of one move command.

    ``translation_body`` / ``rotation_body`` (axis-angle, rad) are what will actually be
    executed after every bound and clamp (zero when refused); ``requested_*`` are the
    command as given (NaN-filled if it was not usable). ``issues`` lists every refusal,
    clamp and note, from the command checks and from planning."""

    accepted: bool
    state: MoveState
    translation_body: FloatArray
    rotation_body: FloatArray
    pivot_body: FloatArray | None
    requested_translation_body: FloatArray
    requested_rotation_body: FloatArray
    issues: tuple[SafetyIssue, ...]
    verdict: SafetyVerdict
    planned_duration_s: float = 0.0
    fraction: float = 0.0  # of the bounded command that the planned path covers
    stamp: float = math.nan  # robot time when the command was judged
    data_age_s: float = math.nan
    goal_T_base_gripper: FloatArray | None = field(default=None, repr=False)

    @property
    def clamped(self) -> bool:
        return self.accepted and any(not i.refuses for i in self.issues
                                     if i.code != IssueCode.PREEMPTED)

    @property
    def reasons(self) -> tuple[str, ...]:
        return tuple(f"{i.code}: {i.message}" for i in self.issues)

    def has(self, code: IssueCode) -> bool:
        return any(i.code == code for i in self.issues)


class RobotInterface(ABC):
    """A robot that holds the workpiece and moves it on the assistant's behalf."""

    #: False: the clock moves only by ``step`` (the simulation). True: it runs by itself
    #: (a real robot; ``step(dt)`` then blocks for ``dt`` while the control loop runs at
    #: its own period), so a caller that is late still steps it briefly to let it tick.
    free_running: bool = False

    def __init__(self, T_base_body: npt.ArrayLike, safety: SafetyConfig) -> None:
        self._T_base_body = check_rigid_transform(T_base_body, "T_base_body")
        self._T_body_base = invert(self._T_base_body)
        self.safety = safety
        self._fresh_stamp = -math.inf  # newest data time seen (command or keepalive)
        self._faults: list[SafetyIssue] = []

    # ---- frames -----------------------------------------------------------------------------

    @property
    def T_base_body(self) -> FloatArray:
        return self._T_base_body.copy()

    def vector_to_base(self, v_body: npt.ArrayLike) -> FloatArray:
        return self._T_base_body[:3, :3] @ np.asarray(v_body, dtype=float)

    def point_to_base(self, p_body: npt.ArrayLike) -> FloatArray:
        t = self._T_base_body
        return t[:3, :3] @ np.asarray(p_body, dtype=float) + t[:3, 3]

    def point_to_body(self, p_base: npt.ArrayLike) -> FloatArray:
        t = self._T_body_base
        return t[:3, :3] @ np.asarray(p_base, dtype=float) + t[:3, 3]

    # ---- watchdog and faults ----------------------------------------------------------------

    def keepalive(self, stamp: float) -> None:
        """The pipeline has data of time ``stamp`` (robot clock): the watchdog is fed.
        Older stamps than one already seen change nothing; bad ones raise ValueError."""
        if not is_real_number(stamp) or not math.isfinite(float(stamp)):
            raise ValueError(f"stamp must be a finite real number, got {stamp!r}")
        if float(stamp) > self.now() + self.safety.max_future_s:
            raise ValueError(f"stamp {float(stamp):.3f} s is ahead of the robot clock")
        self._fresh_stamp = max(self._fresh_stamp, float(stamp))

    @property
    def data_age_s(self) -> float:
        """Age of the newest command/keepalive data on the robot clock (inf: none yet)."""
        return self.now() - self._fresh_stamp

    @property
    def faults(self) -> tuple[SafetyIssue, ...]:
        """Every move stopped by the watchdog or by the robot, oldest first."""
        return tuple(self._faults)

    def _watchdog_expired(self) -> bool:
        return self.is_moving() and self.data_age_s > self.safety.watchdog_s

    def _fault(self, code: IssueCode, message: str) -> None:
        """Stop the move in progress and report why (stamped on the robot clock)."""
        self._faults.append(SafetyIssue(code, f"t={self.now():.3f} s: {message}"))
        self.stop()

    # ---- the interface --------------------------------------------------------------------

    @abstractmethod
    def now(self) -> float:
        """The robot's clock (s); command stamps must be on this clock."""

    @abstractmethod
    def step(self, dt: float) -> None:
        """Let ``dt`` s of robot time pass (validated before anything changes)."""

    @abstractmethod
    def move_workpiece(
        self,
        translation_body: npt.ArrayLike,
        rotation_body: npt.ArrayLike | None = None,
        *,
        pivot_body: npt.ArrayLike | None = None,
        stamp: float,
    ) -> MoveResult:
        """Move the workpiece by ``translation_body`` (m) and ``rotation_body`` (axis-angle
        3-vector in rad, or a 3x3 rotation) about ``pivot_body`` (m; default: the box
        centre), all in the body frame. Never blocks: the move runs as time advances."""

    @abstractmethod
    def workpiece_pose(self) -> WorkpiecePose:
        """The workpiece's measured pose and its targets, in base and body frames."""

    @abstractmethod
    def is_moving(self) -> bool:
        """True while an accepted move is being executed."""

    def move_done(self) -> bool:
        """True when no move is in progress (finished, stopped, refused or none yet)."""
        return not self.is_moving()

    @property
    @abstractmethod
    def state(self) -> MoveState:
        """Where the last command stands."""

    @property
    @abstractmethod
    def last_move(self) -> MoveResult | None:
        """The result of the last ``move_workpiece`` call."""

    @abstractmethod
    def stop(self) -> None:
        """Halt at once: zero velocity from the next control step; the move is dropped.
        Not a latch: later commands are judged as usual."""

    @abstractmethod
    def display_score(self, score: int | None, label: str | None = None, *,
                      threshold: int = 2) -> None:
        """Show the current RULA arm/wrist score on the robot's screen (None: no data);
        ``threshold`` is the assistant's trigger score, so the card's colour agrees with
        when the robot acts. Out-of-range scores raise ValueError."""
