"""Both arms in every frame, and the working arm (issue 12, point 3).

:class:`BothArmsScorer` runs one :class:`~.scoring.StreamScorer` per arm on the same
skeleton frames.  The glove feeds the arm that wears it (the calibration's); the other
arm is scored from the camera alone (its wrist steps unknown, its segment lengths learnt
online: :class:`~.filters.SegmentLengthLearner`).

The working arm (``arm="auto"``): the arm that wears the glove while its data is fresh;
without it, the more active arm over the last ``window_s`` seconds - the path length of
each wrist in the camera frame - switching only when the other arm's path is longer by
``switch_ratio`` (a person using both arms equally would otherwise flip every frame).
``arm="left"``/``"right"`` fixes it; either way both arms are scored, and
``both`` is ``auto`` (kept for the command lines and recordings that name it).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from operator import itemgetter
from typing import Any, Literal

import numpy.typing as npt

from . import scalar as sc
from .calibration import PersonCalibration
from .filters import OneEuroConfig
from .scoring import (
    DEFAULT_SMOOTHING,
    ArmFrame,
    GloveRow,
    ScoringConfig,
    StreamScorer,
    _next_time,
    _one_skeleton,
    skeleton_flags,
)
from .skeleton import JOINT_INDEX, Arm, Skeleton

ArmChoice = Literal["left", "right", "both", "auto"]
ARM_CHOICES: tuple[str, ...] = ("left", "right", "both", "auto")


def parse_arm_choice(value: object) -> ArmChoice:
    """``left|right|both|auto`` or a ValueError in one line (CLI, settings, recordings)."""
    if value not in ARM_CHOICES:
        raise ValueError(f"arm must be one of left, right, both, auto; got {value!r}")
    return value  # type: ignore[return-value]


_ARM_ANGLES = ("alpha_s", "alpha_c", "beta_s", "beta_t", "upper_arm_flexion",
               "upper_arm_abduction", "upper_arm_elevation", "elbow_flexion",
               "forearm_lateral", "shoulder_raise")
# Offsets the other arm takes over, mirrored: in the calibration posture the upper arm
# hangs (abduction 0) and the girdle rests, so these offsets are the tracker's own bias
# for a hanging arm and a resting shoulder (where it puts the shoulder and elbow joints
# on the body's outline), the same on both sides of a symmetric body. The signed angles
# are already mirrored (s = -1 for the left arm), so the value carries over unchanged.
# Flexion, elbow and forearm offsets depend on the glove arm's posed elbow and are not.
MIRRORED_OFFSETS = ("upper_arm_abduction", "shoulder_raise")


@dataclass(frozen=True)
class BothArmsFrame:
    """Both arms at one instant, and which one is the working arm (and why)."""

    t: float
    right: ArmFrame
    left: ArmFrame
    working_arm: Arm
    working_reason: str  # "glove", "more active", "fixed"
    choice: ArmChoice = "auto"  # what was asked for
    # both arms' scores side by side in /rula and on the monitor: always, except when
    # replaying a recording made before that was the default (only ``--arm both`` then)
    side_by_side: bool = True

    @property
    def working(self) -> ArmFrame:
        return self.right if self.working_arm == "right" else self.left


_new_both = sc.frozen_builder(BothArmsFrame)  # its generated __init__ costs ~3 us a frame


def other_arm_calibration(calibration: PersonCalibration) -> PersonCalibration:
    """The calibration for the arm without the glove: same person, the body's offsets
    (neck, trunk) kept, abduction and shoulder raise mirrored (``MIRRORED_OFFSETS``:
    calibration-relative on both arms), the arm's other offsets dropped, nominal
    segment lengths (learnt online)."""
    other: Arm = "left" if calibration.arm == "right" else "right"
    keep = {k: v for k, v in calibration.angle_offsets.items()
            if k not in _ARM_ANGLES or k in MIRRORED_OFFSETS}
    return replace(calibration, arm=other, angle_offsets=keep, source="nominal")


class BothArmsScorer:
    """Scores both arms from one skeleton stream and the glove on one of them."""

    def __init__(self, calibration: PersonCalibration, config: ScoringConfig | None = None,
                 *, arm: ArmChoice = "auto", window_s: float = 3.0,
                 switch_ratio: float = 1.2,
                 smoothing: OneEuroConfig | None = DEFAULT_SMOOTHING,
                 side_by_side: bool = True) -> None:
        parse_arm_choice(arm)
        if not (window_s > 0 and switch_ratio >= 1.0):
            raise ValueError("window_s must be > 0 and switch_ratio >= 1")
        self.choice = arm
        self.side_by_side = bool(side_by_side)
        self.glove_arm: Arm = calibration.arm
        other = other_arm_calibration(calibration)
        # One filter over both arms' joints (9 of each arm's 12 are the trunk's, shared):
        # the arms' own scorers take the filtered joints (``_take_joints``).
        self._scorers = {
            calibration.arm: StreamScorer(calibration, config, smoothing=None),
            other.arm: StreamScorer(other, config, smoothing=None)}
        self._filter = sc.ScalarOneEuro(smoothing) if smoothing is not None else None
        self._trunk: list[Any] = [None, None]  # the trunk's angles, computed by one arm
        for s in self._scorers.values():
            s._trunk_share = self._trunk
        idx = {a: sc.stream_joint_indices(a) for a in ("right", "left")}
        union = tuple(sorted(set(idx["right"]) | set(idx["left"])))
        at = {k: i for i, k in enumerate(union)}
        # itemgetter: the picks in C (a list comprehension per arm cost ~1.5 us)
        self._union = itemgetter(*union)
        self._pick = {a: itemgetter(*(at[k] for k in idx[a])) for a in ("right", "left")}
        self._wrist_at = {a: 3 * JOINT_INDEX[f"{a}_wrist"] for a in ("right", "left")}
        self.calibrations = {calibration.arm: calibration, other.arm: other}
        self.config = self._scorers[calibration.arm].config
        self.window_s, self.switch_ratio = float(window_s), float(switch_ratio)
        self._paths: dict[str, deque[tuple[float, float]]] = {"left": deque(), "right": deque()}
        self._sums = {"left": 0.0, "right": 0.0}
        self._last_wrist: dict[str, tuple[float, float, float] | None] = {"left": None,
                                                                          "right": None}
        self._active: Arm = calibration.arm
        self.latest: BothArmsFrame | None = None

    def scorer(self, arm: Arm) -> StreamScorer:
        """The stream scorer of one arm."""
        return self._scorers[arm]

    def activity(self, arm: Arm) -> float:
        """Path length (m) of the arm's wrist over the last ``window_s`` seconds."""
        return self._sums[arm]

    def _track(self, flat: list[float], t: float) -> None:
        """``flat``: the frame's positions as they came (not smoothed), one list."""
        isf = math.isfinite
        lasts, sums = self._last_wrist, self._sums
        since = t - self.window_s
        for arm in ("left", "right"):
            k = self._wrist_at[arm]
            w0, w1, w2 = flat[k], flat[k + 1], flat[k + 2]
            q = self._paths[arm]
            if isf(w0) and isf(w1) and isf(w2):
                wt = (w0, w1, w2)
                last = lasts[arm]
                if last is not None:
                    step = math.dist(wt, last)
                    q.append((t, step))
                    sums[arm] += step
                lasts[arm] = wt
            while q and q[0][0] <= since:
                sums[arm] -= q.popleft()[1]

    def _working(self, t: float) -> tuple[Arm, str]:
        if self.choice in ("left", "right"):
            return self.choice, "fixed"  # type: ignore[return-value]
        g = self._scorers[self.glove_arm]
        lat = g.latest
        if lat is not None and lat.glove_time is not None and \
                t - lat.glove_time <= self.config.max_glove_age_s:
            self._active = self.glove_arm
            return self.glove_arm, "glove"
        cur: Arm = self._active
        oth: Arm = "left" if cur == "right" else "right"
        if self._sums[oth] > self.switch_ratio * max(self._sums[cur], 1e-6):
            self._active = oth
        return self._active, "more active"

    def _frame(self, t: float, right: ArmFrame, left: ArmFrame) -> BothArmsFrame:
        arm, why = self._working(t)
        f = _new_both(t, right, left, arm, why, self.choice, self.side_by_side)
        self.latest = f
        return f

    def push_skeleton(self, skeleton: Skeleton) -> BothArmsFrame:
        # StreamScorer.push_skeleton for both arms, their joints filtered together
        rs, ls = self._scorers["right"], self._scorers["left"]
        _one_skeleton(skeleton)
        t = _next_time("skeleton", skeleton.timestamp, rs._skeleton_t)
        flat = skeleton.positions.ravel().tolist()
        x = self._union(flat)
        if self._filter is not None:
            x = self._filter(t, x)
        self._trunk[0] = None  # a new frame
        flags = skeleton_flags(skeleton)  # read once for both arms
        r = rs._take_joints(t, self._pick["right"](x), skeleton, flags)
        lf = ls._take_joints(t, self._pick["left"](x), skeleton, flags)
        self._track(flat, t)
        return self._frame(t, r, lf)

    def push_glove(self, t: float, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike
                   ) -> BothArmsFrame:
        g = self._scorers[self.glove_arm].push_glove(t, q_hand, q_forearm)
        return self._with_other_arm(t, g)

    def push_glove_prepared(self, t: float, row: GloveRow | None, q_hand: npt.ArrayLike,
                            q_forearm: npt.ArrayLike) -> BothArmsFrame:
        """:meth:`push_glove` from a row of ``StreamScorer.prepare_gloves`` (of the glove
        arm's scorer): a read chunk's glove kernels run once for the chunk."""
        g = self._scorers[self.glove_arm].push_glove_prepared(t, row, q_hand, q_forearm)
        return self._with_other_arm(t, g)

    def _with_other_arm(self, t: float, g: ArmFrame) -> BothArmsFrame:
        # The other arm, at the glove's instant (its camera data ages as usual).
        o_arm: Arm = "left" if self.glove_arm == "right" else "right"
        o = self._scorers[o_arm]._compose(float(t))  # its camera data, aged to this instant
        right, left = (g, o) if self.glove_arm == "right" else (o, g)
        return self._frame(float(t), right, left)
