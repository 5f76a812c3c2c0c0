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
   and no joint faster than ``joint_speed_ratio`` of its URDF limit.

Refused means the robot holds: it does not move at all for that command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from .transforms import FloatArray, is_rotation_matrix, matrix_from_rotvec, rotvec_from_matrix

__all__ = [
    "IssueCode",
    "SafetyConfig",
    "SafetyIssue",
    "SafetyVerdict",
    "check_command",
    "clamp_translation_to_box",
    "rotation_as_rotvec",
]


class IssueCode(StrEnum):
    # refusals (the robot holds)
    BAD_SHAPE = "bad_shape"
    NON_FINITE = "non_finite"
    NOT_A_ROTATION = "not_a_rotation"
    STALE = "stale"
    FUTURE_STAMP = "future_stamp"
    IMPLAUSIBLE_TRANSLATION = "implausible_translation"
    IMPLAUSIBLE_ROTATION = "implausible_rotation"
    OUTSIDE_WORKSPACE = "outside_workspace"
    UNREACHABLE = "unreachable"
    # clamps (the robot moves less than asked)
    TRANSLATION_CLAMPED = "translation_clamped"
    ROTATION_CLAMPED = "rotation_clamped"
    WORKSPACE_CLAMPED = "workspace_clamped"
    PATH_TRUNCATED = "path_truncated"
    # information
    PREEMPTED = "preempted"


REFUSALS = frozenset({
    IssueCode.BAD_SHAPE, IssueCode.NON_FINITE, IssueCode.NOT_A_ROTATION, IssueCode.STALE,
    IssueCode.FUTURE_STAMP, IssueCode.IMPLAUSIBLE_TRANSLATION, IssueCode.IMPLAUSIBLE_ROTATION,
    IssueCode.OUTSIDE_WORKSPACE, IssueCode.UNREACHABLE,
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
    max_angular_speed_radps: float = math.radians(20.0)
    joint_speed_ratio: float = 0.3  # of the URDF velocity limits (baxter_interface default)
    max_data_age_s: float = 0.5  # the data a command came from; older -> refused
    max_future_s: float = 0.05  # tolerated clock skew for stamps ahead of the robot clock
    workspace_min: tuple[float, float, float] = (0.30, -0.45, -0.35)
    workspace_max: tuple[float, float, float] = (1.20, 0.75, 0.65)
    path_step_m: float = 0.005  # waypoint spacing of the planned straight-line path
    path_step_rad: float = 0.02
    max_joint_jump_rad: float = 0.2  # between waypoints; more means an IK branch flip

    def __post_init__(self) -> None:
        positive = (
            "max_translation_m", "max_rotation_rad", "implausible_translation_m",
            "implausible_rotation_rad", "max_linear_speed_mps", "max_angular_speed_radps",
            "max_data_age_s", "path_step_m", "path_step_rad", "max_joint_jump_rad",
        )
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {v}")
        if not (0.0 < self.joint_speed_ratio <= 1.0):
            raise ValueError("joint_speed_ratio must be in (0, 1]")
        if not (math.isfinite(self.max_future_s) and self.max_future_s >= 0.0):
            raise ValueError("max_future_s must be >= 0")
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
    r = np.asarray(rotation, dtype=float)
    if not np.all(np.isfinite(r)):
        return None, "rotation contains NaN or inf"
    if r.shape == (3,):
        return r.copy(), ""
    if r.shape == (3, 3):
        if not is_rotation_matrix(r, tol=1e-6):
            return None, "3x3 rotation is not orthonormal with det +1"
        return rotvec_from_matrix(r), ""
    return None, f"rotation must be an axis-angle 3-vector or 3x3, got shape {r.shape}"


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

    try:
        t = np.asarray(translation_body, dtype=float)
    except (TypeError, ValueError):
        return refuse(IssueCode.BAD_SHAPE, "translation is not numeric")
    if t.shape != (3,):
        return refuse(IssueCode.BAD_SHAPE, f"translation must be a 3-vector, got {t.shape}")
    if not np.all(np.isfinite(t)):
        return refuse(IssueCode.NON_FINITE, f"translation contains NaN or inf: {t}")
    try:
        rv, why = rotation_as_rotvec(rotation_body)
    except (TypeError, ValueError):
        rv, why = None, "rotation is not numeric"
    if rv is None:
        code = IssueCode.NON_FINITE if "NaN" in why else (
            IssueCode.NOT_A_ROTATION if "orthonormal" in why else IssueCode.BAD_SHAPE)
        return refuse(code, why)
    pivot: FloatArray | None = None
    if pivot_body is not None:
        try:
            pivot = np.asarray(pivot_body, dtype=float)
        except (TypeError, ValueError):
            return refuse(IssueCode.BAD_SHAPE, "pivot is not numeric")
        if pivot.shape != (3,):
            return refuse(IssueCode.BAD_SHAPE, f"pivot must be a 3-vector, got {pivot.shape}")
        if not np.all(np.isfinite(pivot)):
            return refuse(IssueCode.NON_FINITE, f"pivot contains NaN or inf: {pivot}")
    if not (isinstance(stamp, int | float) and math.isfinite(stamp)):
        return refuse(IssueCode.NON_FINITE, f"stamp is not a finite number: {stamp!r}")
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


def apply_rigid_motion(
    points: FloatArray, rotvec: FloatArray, pivot: FloatArray, translation: FloatArray
) -> FloatArray:
    """p' = R (p - c) + c + t for each row p (all in one frame)."""
    r = matrix_from_rotvec(rotvec)
    return (points - pivot) @ r.T + pivot + translation
