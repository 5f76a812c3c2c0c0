"""Safety checks for workpiece moves. Every refusal and every clamp is reported.

A move command is judged in two stages:

1. ``check_command`` (robot-independent): finite numbers of the right shape, a proper
   rotation, data not older than ``max_data_age_s`` (and not from the future), magnitudes
   plausible for a posture response (beyond ``implausible_*`` it is refused, since it is
   more likely a bug or a corrupt frame than a real correction), then bounded in size
   (translation and rotation scaled down to ``max_translation_m`` / ``max_rotation_rad``,
   keeping their direction).
2. The robot (``BaxterRobot``) then clamps the goal into the workspace box with
   ``clamp_translation_to_box`` and plans the path, truncating it where it would leave the
   workspace or the arm's reach, and times it so that no point of the workpiece moves
   faster than ``max_linear_speed_mps`` nor turns faster than ``max_angular_speed_radps``,
   and no joint faster than ``joint_speed_ratio`` of its URDF limit, and no arm link
   faster than ``max_link_speed_mps``. Speeds are measured on the path the arm really
   takes (joint-space interpolation between waypoints, sampled), not on chords. The
   largest displacement of *any* workpiece point over the whole move is bounded by
   ``max_translation_m`` (``bound_point_displacement``), so a far pivot cannot swing
   points further than a pure translation could.

Speeds above the collaborative 0.25 m/s (ISO 10218-1, 5.6.4 reduced speed) are refused by
``SafetyConfig`` unless ``fenced_cell=True`` declares that nobody shares the cell; that
override is logged at WARNING every time a config with it is made.

Numbers must be real numbers (Python or numpy ints/floats); strings, bools and objects are
refused (``not_numeric``) rather than converted.

Refused means the robot holds: it does not move at all for that command.
"""

from __future__ import annotations

import logging
import math
import numbers
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from .transforms import FloatArray, is_rotation_matrix, matrix_from_rotvec, rotvec_from_matrix

__all__ = [
    "COLLABORATIVE_SPEED_MPS",
    "FENCED_CELL_MAX_SPEED_MPS",
    "IssueCode",
    "SafetyConfig",
    "SafetyIssue",
    "SafetyVerdict",
    "as_real_vector",
    "bound_point_displacement",
    "check_command",
    "is_real_number",
    "clamp_translation_to_box",
    "rotation_as_rotvec",
]


_log = logging.getLogger(__name__)

# ISO 10218-1:2011 5.6.4: reduced speed for collaborative operation, TCP <= 250 mm/s. We
# apply it to every workpiece point and every arm link, not only the TCP.
COLLABORATIVE_SPEED_MPS = 0.25
# Even a fenced cell does not get more than this (Baxter's own arms rarely exceed it).
FENCED_CELL_MAX_SPEED_MPS = 1.0


class IssueCode(StrEnum):
    # refusals (the robot holds)
    BAD_SHAPE = "bad_shape"
    NOT_NUMERIC = "not_numeric"
    NON_FINITE = "non_finite"
    NOT_A_ROTATION = "not_a_rotation"
    STALE = "stale"
    FUTURE_STAMP = "future_stamp"
    IMPLAUSIBLE_TRANSLATION = "implausible_translation"
    IMPLAUSIBLE_ROTATION = "implausible_rotation"
    OUTSIDE_WORKSPACE = "outside_workspace"
    UNREACHABLE = "unreachable"
    ROBOT_NOT_READY = "robot_not_ready"  # disabled, e-stop, link or joint data lost
    # clamps (the robot moves less than asked)
    TRANSLATION_CLAMPED = "translation_clamped"
    ROTATION_CLAMPED = "rotation_clamped"
    WORKSPACE_CLAMPED = "workspace_clamped"
    PATH_TRUNCATED = "path_truncated"
    DISPLACEMENT_CLAMPED = "displacement_clamped"
    # information
    PREEMPTED = "preempted"
    # faults that stop a move in progress (reported through ``RobotInterface.faults``)
    WATCHDOG = "watchdog"
    ROBOT_FAULT = "robot_fault"


REFUSALS = frozenset({
    IssueCode.BAD_SHAPE, IssueCode.NOT_NUMERIC, IssueCode.NON_FINITE,
    IssueCode.NOT_A_ROTATION, IssueCode.STALE,
    IssueCode.FUTURE_STAMP, IssueCode.IMPLAUSIBLE_TRANSLATION, IssueCode.IMPLAUSIBLE_ROTATION,
    IssueCode.OUTSIDE_WORKSPACE, IssueCode.UNREACHABLE, IssueCode.ROBOT_NOT_READY,
})


@dataclass(frozen=True, slots=True)
class SafetyIssue:
    code: IssueCode
    message: str

    @property
    def refuses(self) -> bool:
        return self.code in REFUSALS


@dataclass(frozen=True)
class SafetyConfig:
    """Limits for workpiece moves. Lengths m, angles rad, times s; the workspace is an
    axis-aligned box in the robot base frame that every point of the workpiece (corners,
    targets, gripper origin) must stay inside."""

    max_translation_m: float = 0.15  # per command; a RULA response is a few cm to ~0.2 m
    max_rotation_rad: float = math.radians(30.0)  # per command
    implausible_translation_m: float = 1.0  # refuse, don't clamp: no posture fix is 1 m
    implausible_rotation_rad: float = math.radians(120.0)  # beyond any wrist angle
    max_linear_speed_mps: float = 0.10  # any point of the workpiece
    max_link_speed_mps: float = COLLABORATIVE_SPEED_MPS  # every joint frame of the arm
    max_angular_speed_radps: float = math.radians(20.0)
    joint_speed_ratio: float = 0.3  # of the URDF velocity limits (baxter_interface default)
    max_data_age_s: float = 0.5  # the data a command came from; older -> refused
    max_future_s: float = 0.05  # tolerated clock skew for stamps ahead of the robot clock
    workspace_min: tuple[float, float, float] = (0.30, -0.45, -0.35)
    workspace_max: tuple[float, float, float] = (1.20, 0.75, 0.65)
    path_step_m: float = 0.005  # waypoint spacing of the planned straight-line path
    path_step_rad: float = 0.02
    max_joint_jump_rad: float = 0.2  # between waypoints; more means an IK branch flip
    # No fresh decision or sensor data for this long while moving -> controlled stop.
    watchdog_s: float = 0.25
    # True declares a fenced cell (nobody within reach): only then may speeds exceed the
    # collaborative 0.25 m/s, up to FENCED_CELL_MAX_SPEED_MPS.
    fenced_cell: bool = False

    def __post_init__(self) -> None:
        positive = (
            "max_translation_m", "max_rotation_rad", "implausible_translation_m",
            "implausible_rotation_rad", "max_linear_speed_mps", "max_link_speed_mps",
            "max_angular_speed_radps", "max_data_age_s", "path_step_m", "path_step_rad",
            "max_joint_jump_rad", "watchdog_s", "joint_speed_ratio", "max_future_s",
        )
        for name in positive:
            v = getattr(self, name)
            if not is_real_number(v):
                raise ValueError(f"{name} must be a real number, got {v!r}")
            if not (math.isfinite(v) and (v > 0.0 or (name == "max_future_s" and v == 0.0))):
                raise ValueError(f"{name} must be positive and finite, got {v}")
        if not isinstance(self.fenced_cell, bool):
            raise ValueError(f"fenced_cell must be True or False, got {self.fenced_cell!r}")
        if self.joint_speed_ratio > 1.0:
            raise ValueError("joint_speed_ratio must be in (0, 1]")
        fast = {n: getattr(self, n) for n in ("max_linear_speed_mps", "max_link_speed_mps")
                if getattr(self, n) > COLLABORATIVE_SPEED_MPS}
        limit = FENCED_CELL_MAX_SPEED_MPS if self.fenced_cell else COLLABORATIVE_SPEED_MPS
        for name, v in fast.items():
            if v > limit:
                raise ValueError(
                    f"{name} = {v} m/s exceeds {limit} m/s"
                    + ("" if self.fenced_cell else
                       " (ISO 10218-1 collaborative speed; set fenced_cell=True only if "
                       "nobody can enter the robot's reach)"))
        if fast:
            _log.warning("FENCED CELL: collaborative speed limit %.2f m/s lifted (%s); "
                         "nobody may be within the robot's reach", COLLABORATIVE_SPEED_MPS,
                         ", ".join(f"{n}={v}" for n, v in fast.items()))
        if self.max_translation_m > self.implausible_translation_m:
            raise ValueError("max_translation_m must not exceed implausible_translation_m")
        if self.max_rotation_rad > self.implausible_rotation_rad:
            raise ValueError("max_rotation_rad must not exceed implausible_rotation_rad")
        lo, hi = np.asarray(self.workspace_min, float), np.asarray(self.workspace_max, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo + hi)):
            raise ValueError("workspace bounds must be 3 finite values each")
        if not np.all(lo < hi):
            raise ValueError("workspace_min must be below workspace_max on every axis")

    @property
    def workspace_lo(self) -> FloatArray:
        return np.asarray(self.workspace_min, dtype=float)

    @property
    def workspace_hi(self) -> FloatArray:
        return np.asarray(self.workspace_max, dtype=float)


@dataclass(frozen=True)
class SafetyVerdict:
    """``check_command``'s judgement. When accepted, ``translation_body`` and
    ``rotation_body`` (axis-angle, rad) are the bounded values to execute."""

    accepted: bool
    translation_body: FloatArray
    rotation_body: FloatArray
    pivot_body: FloatArray | None
    issues: tuple[SafetyIssue, ...] = field(default=())
    data_age_s: float = math.nan

    @property
    def clamped(self) -> bool:
        return any(not i.refuses for i in self.issues)

    @property
    def reasons(self) -> tuple[str, ...]:
        return tuple(f"{i.code}: {i.message}" for i in self.issues)

    def has(self, code: IssueCode) -> bool:
        return any(i.code == code for i in self.issues)


def rotation_as_rotvec(rotation: npt.ArrayLike | None) -> tuple[FloatArray | None, str]:
    """Axis-angle (3,) or 3x3 -> axis-angle; (None, reason) if unusable."""
    if rotation is None:
        return np.zeros(3), ""
    r, why = as_real_array(rotation, "rotation")
    if r is None:
        return None, why
    if not np.all(np.isfinite(r)):
        return None, "rotation contains NaN or inf"
    if r.shape == (3,):
        return r.copy(), ""
    if r.shape == (3, 3):
        if not is_rotation_matrix(r, tol=1e-6):
            return None, "3x3 rotation is not orthonormal with det +1"
        return rotvec_from_matrix(r), ""
    return None, f"rotation must be an axis-angle 3-vector or 3x3, got shape {r.shape}"


def is_real_number(x: object) -> bool:
    """A Python or numpy int/float (np.float32 included); not a bool, string or array."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool | np.bool_)


def as_real_array(v: object, name: str) -> tuple[FloatArray | None, str]:
    """``v`` as a float array if it is made of real numbers only, else (None, reason).
    ``np.asarray(["0.1", ...], dtype=float)`` would parse strings: we refuse them."""
    try:
        a = np.asarray(v)
    except (TypeError, ValueError):
        return None, f"{name} is not numeric"
    if a.dtype.kind not in "iuf":
        return None, f"{name} is not numeric (dtype {a.dtype})"
    return a.astype(float), ""


def as_real_vector(v: object, name: str) -> FloatArray:
    """A finite real 3-vector, or ValueError naming ``name``."""
    a, why = as_real_array(v, name)
    if a is None:
        raise ValueError(why)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
    return a


def check_command(
    translation_body: npt.ArrayLike,
    rotation_body: npt.ArrayLike | None,
    pivot_body: npt.ArrayLike | None,
    stamp: float,
    now: float,
    config: SafetyConfig,
) -> SafetyVerdict:
    """Validate and bound one move command (see the module doc, stage 1)."""
    zero = np.zeros(3)
    issues: list[SafetyIssue] = []

    def refuse(code: IssueCode, msg: str, age: float = math.nan) -> SafetyVerdict:
        issues.append(SafetyIssue(code, msg))
        return SafetyVerdict(False, zero, zero, None, tuple(issues), age)

    t_arr, why = as_real_array(translation_body, "translation")
    if t_arr is None:
        return refuse(IssueCode.NOT_NUMERIC, why)
    t = t_arr
    if t.shape != (3,):
        return refuse(IssueCode.BAD_SHAPE, f"translation must be a 3-vector, got {t.shape}")
    if not np.all(np.isfinite(t)):
        return refuse(IssueCode.NON_FINITE, f"translation contains NaN or inf: {t}")
    rv, why = rotation_as_rotvec(rotation_body)
    if rv is None:
        code = IssueCode.NOT_NUMERIC if "numeric" in why else (
            IssueCode.NON_FINITE if "NaN" in why else (
            IssueCode.NOT_A_ROTATION if "orthonormal" in why else IssueCode.BAD_SHAPE))
        return refuse(code, why)
    pivot: FloatArray | None = None
    if pivot_body is not None:
        pivot, why = as_real_array(pivot_body, "pivot")
        if pivot is None:
            return refuse(IssueCode.NOT_NUMERIC, why)
        if pivot.shape != (3,):
            return refuse(IssueCode.BAD_SHAPE, f"pivot must be a 3-vector, got {pivot.shape}")
        if not np.all(np.isfinite(pivot)):
            return refuse(IssueCode.NON_FINITE, f"pivot contains NaN or inf: {pivot}")
    if not is_real_number(stamp):
        return refuse(IssueCode.NOT_NUMERIC, f"stamp is not a real number: {stamp!r}")
    if not math.isfinite(stamp):
        return refuse(IssueCode.NON_FINITE, f"stamp is not a finite number: {stamp!r}")
    stamp = float(stamp)
    if not math.isfinite(now):
        return refuse(IssueCode.NON_FINITE, f"robot clock is not finite: {now!r}")
    age = float(now - stamp)
    if age > config.max_data_age_s:
        return refuse(IssueCode.STALE,
                      f"data is {age:.3f} s old > max {config.max_data_age_s:.3f} s", age)
    if age < -config.max_future_s:
        return refuse(IssueCode.FUTURE_STAMP,
                      f"data stamped {-age:.3f} s ahead of the robot clock", age)
    dist = float(np.linalg.norm(t))
    if dist > config.implausible_translation_m:
        return refuse(IssueCode.IMPLAUSIBLE_TRANSLATION,
                      f"|t| = {dist:.3f} m > {config.implausible_translation_m:.3f} m", age)
    angle = float(np.linalg.norm(rv))
    if angle > config.implausible_rotation_rad:
        return refuse(IssueCode.IMPLAUSIBLE_ROTATION,
                      f"rotation {math.degrees(angle):.1f} deg > "
                      f"{math.degrees(config.implausible_rotation_rad):.1f} deg", age)
    if dist > config.max_translation_m:
        t = t * (config.max_translation_m / dist)
        issues.append(SafetyIssue(
            IssueCode.TRANSLATION_CLAMPED,
            f"|t| {dist:.3f} m scaled to {config.max_translation_m:.3f} m"))
    if angle > config.max_rotation_rad:
        rv = rv * (config.max_rotation_rad / angle)
        issues.append(SafetyIssue(
            IssueCode.ROTATION_CLAMPED,
            f"rotation {math.degrees(angle):.1f} deg scaled to "
            f"{math.degrees(config.max_rotation_rad):.1f} deg"))
    return SafetyVerdict(True, t, rv, pivot, tuple(issues), age)


def clamp_translation_to_box(
    points: FloatArray, translation: FloatArray, lo: FloatArray, hi: FloatArray,
    tol: float = 1e-9,
) -> tuple[FloatArray | None, str]:
    """Shorten ``translation`` per axis so that ``points + translation`` stay in [lo, hi].

    Only ever shortens a component towards 0 (never adds motion that was not commanded,
    never reverses it). Returns (translation, "") when no clamp was needed, (clamped,
    reason) when clamped, (None, reason) when the points cannot be inside without motion
    that was not commanded (e.g. a rotation took them out)."""
    out = translation.astype(float).copy()
    pmin, pmax = points.min(axis=0), points.max(axis=0)
    notes: list[str] = []
    for k, axis in enumerate("xyz"):
        a, b = lo[k] - pmin[k], hi[k] - pmax[k]  # allowed shift interval on this axis
        if a > b + tol:
            span = pmax[k] - pmin[k]
            return None, f"workpiece spans {span:.3f} m in base {axis}, more than the workspace"
        seg_lo, seg_hi = min(0.0, out[k]), max(0.0, out[k])
        if seg_hi < a - tol or seg_lo > b + tol:
            return None, (f"workpiece would be outside the workspace in base {axis} "
                          f"(needs a shift in [{a:.3f}, {b:.3f}] m, commanded {out[k]:.3f} m)")
        new = min(max(out[k], a), b)
        if abs(new - out[k]) > tol:
            notes.append(f"base {axis} {out[k]:+.3f} -> {new:+.3f} m")
            out[k] = new
    return out, ("; ".join(notes) if notes else "")


def max_point_displacement(
    points: FloatArray, translation: FloatArray, rotvec: FloatArray, pivot: FloatArray,
    samples: int = 33,
) -> float:
    """Largest distance any of ``points`` gets from its start along the planned screw path
    (rotation about ``pivot`` and translation growing together, s in [0, 1])."""
    s = np.linspace(0.0, 1.0, samples)[1:]
    w = np.asarray(rotvec, dtype=float).reshape(3)
    rel = points - pivot
    angle = float(np.linalg.norm(w))
    # All samples at once: the screw path turns about one axis, so Rodrigues' formula
    # R(s) = I + sin(s a) K + (1 - cos(s a)) K^2 needs K, K^2 once (matrix_from_rotvec's
    # formula, the same rotations).
    shift = s[:, None, None] * np.asarray(translation, dtype=float).reshape(1, 1, 3)
    if angle < 1e-12:
        moved_minus_start = shift + np.zeros_like(rel)
    else:
        k = w / angle
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        a1 = rel @ kx.T  # K (p - c)
        a2 = a1 @ kx.T  # K^2 (p - c)
        sa = np.sin(s * angle)[:, None, None]
        ca = (1.0 - np.cos(s * angle))[:, None, None]
        moved_minus_start = sa * a1 + ca * a2 + shift
    return float(np.sqrt(np.max(np.einsum("spk,spk->sp", moved_minus_start,
                                           moved_minus_start))))


def bound_point_displacement(
    points: FloatArray, translation: FloatArray, rotvec: FloatArray, pivot: FloatArray,
    max_displacement: float,
) -> tuple[float, float]:
    """(factor f in (0, 1], displacement before) such that scaling translation and rotation
    by f keeps every point within ``max_displacement`` of its start along the whole path.
    A rotation about a far pivot moves points by ~angle x lever arm; this catches that."""
    before = max_point_displacement(points, translation, rotvec, pivot)
    if before <= max_displacement:
        return 1.0, before
    lo, hi = 0.0, 1.0  # lo always satisfies the bound
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if max_point_displacement(points, translation * mid, rotvec * mid, pivot) \
                <= max_displacement:
            lo = mid
        else:
            hi = mid
    return lo, before


def apply_rigid_motion(
    points: FloatArray, rotvec: FloatArray, pivot: FloatArray, translation: FloatArray
) -> FloatArray:
    """p' = R (p - c) + c + t for each row p (all in one frame)."""
    r = matrix_from_rotvec(rotvec)
    return (points - pivot) @ r.T + pivot + translation
