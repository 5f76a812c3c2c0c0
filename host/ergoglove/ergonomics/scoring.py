"""RULA scoring of a working arm: real-time stream scorer and whole-recording scorer.

Both share one vectorised core (:func:`score_posture`), so a recording scored offline
gives the same numbers as the live stream (``align="hold"``, the default).

Validity: a frame is scored only when its inputs are present, fresh and humanly
plausible; otherwise its scores are 0 (not a RULA score) and ``problems`` says why.
Camera-only scoring: every step the skeleton supports (upper arm, lower arm, neck,
trunk, legs, table B) is scored whatever the glove does.  The wrist steps (3, 4) need
fresh, plausible glove data; without it they are *unknown* (``wrist_known`` False, the
steps read 0 = not scored, never "implausible") and tables A and C are given as the
range over every wrist/twist score: ``posture_a`` .. ``posture_a_max`` (best .. worst
case), likewise ``wrist_arm``, ``final``, ``action_level``.  With a known wrist the
``*_max`` fields equal their plain ones.  The neck/trunk part (table B, C) needs the
head and hips as well.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType
from typing import Literal

import numpy as np
import numpy.typing as npt

from .. import rula
from . import quat
from . import scalar as sc
from .angles import ANGLE_NAMES, SkeletonAngles, neck_is_anchor, skeleton_angles
from .calibration import PersonCalibration
from .filters import (
    OneEuroConfig,
    OneEuroFilter,
    SegmentLengthLearner,
    enforce_bone_lengths,
    one_euro_series,
)
from .fusion import HeadingAlignment, forearm_directions, latest_index, reconstruct_wrist
from .skeleton import JOINT_INDEX, Arm, Skeleton
from .wrist import WristAngles, WristRulaConfig, wrist_rula_inputs

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


class Problem(enum.IntFlag):
    """Why a frame is not (fully) scored.  Combined as bit flags."""

    NONE = 0
    NO_SKELETON = enum.auto()
    NO_GLOVE = enum.auto()
    SKELETON_STALE = enum.auto()
    GLOVE_STALE = enum.auto()
    ARM_JOINTS_MISSING = enum.auto()
    MIRRORED = enum.auto()
    UPPER_ARM_IMPLAUSIBLE = enum.auto()
    ELBOW_IMPLAUSIBLE = enum.auto()
    WRIST_IMPLAUSIBLE = enum.auto()
    BONE_LENGTH = enum.auto()
    # Not blocking the arm score:
    NECK_TRUNK_MISSING = enum.auto()
    SAGITTAL_ILL_DEFINED = enum.auto()


# Problems that leave the wrist steps (3, 4) unknown; the camera steps are still scored.
WRIST_PROBLEMS = Problem.NO_GLOVE | Problem.GLOVE_STALE | Problem.WRIST_IMPLAUSIBLE
# Problems that stop the camera's steps (1, 2, neck, trunk): nothing is scored.
CAMERA_BLOCKING = (
    Problem.NO_SKELETON | Problem.SKELETON_STALE | Problem.ARM_JOINTS_MISSING
    | Problem.MIRRORED | Problem.UPPER_ARM_IMPLAUSIBLE | Problem.ELBOW_IMPLAUSIBLE
    | Problem.BONE_LENGTH
)
# Problems that make the full arm/wrist score (table A as one number) unusable.
BLOCKING = CAMERA_BLOCKING | WRIST_PROBLEMS
DEFAULT_SMOOTHING = OneEuroConfig()
_GLOVE_ABSENT = (Problem.NO_GLOVE | Problem.GLOVE_STALE).value
# Table A's best and worst case over the wrist (1-4) and twist (1-2) scores, [upper, lower].
_TABLE_A_BEST = rula.TABLE_A.reshape(6, 3, 8).min(axis=-1)
_TABLE_A_WORST = rula.TABLE_A.reshape(6, 3, 8).max(axis=-1)


def describe(problems: int) -> tuple[str, ...]:
    """Names of the set problem flags."""
    p = Problem(int(problems))
    return tuple(m.name for m in Problem if m.value and m in p and m.name is not None)


@dataclass(frozen=True)
class PlausibleRange:
    """Human range of motion, generous, for calibrated angles (degrees)."""

    upper_arm_extension_max: float = 75.0  # flexion below -75 (and not overhead) is not human
    upper_arm_adduction_max: float = 70.0
    elbow_min: float = -15.0
    elbow_max: float = 165.0
    wrist_flexion: tuple[float, float] = (-90.0, 95.0)
    wrist_deviation: tuple[float, float] = (-40.0, 50.0)  # radial (-) .. ulnar (+)
    wrist_twist_abs: float = 100.0
    bone_length_error: float = 0.2  # |measured / calibrated - 1|


@dataclass(frozen=True)
class ScoringConfig:
    """Thresholds of the worksheet's adjustments and the task's constant steps.

    Defaults are the paper's: abduction counts above 10 deg, the lower arm is out of the
    sagittal plane above 10 deg; the task of the study (0.9 kg load, 20 s holds,
    standing still) sets muscle use 0, force 0, legs 1.
    """

    abduction_deg: float = 10.0
    forearm_lateral_deg: float = 10.0  # the paper's proxy (cause 4 option), not step 2
    # Step 2's +1 (worksheet): the wrist across the body midline, or out beyond the
    # shoulder, by more than these (m).  The calibration posture (forearm straight ahead)
    # puts the wrist right in front of the shoulder, so that line is the neutral posture
    # itself: 5 cm is the paper's 10 deg on a 26 cm forearm, five times joint jitter.
    midline_margin_m: float = 0.0
    beyond_shoulder_margin_m: float = 0.05
    # "worksheet" (default, above) or "paper": the paper's proxy for step 2's +1, the
    # forearm's transversal angle beyond forearm_lateral_deg.  The simulated study uses
    # "paper": its worker's comfort model and ground truth are written in the paper's
    # angles (docs/experiment.md).
    step2_rule: str = "worksheet"
    shoulder_raise_deg: float = 10.0
    wrist: WristRulaConfig = field(default_factory=WristRulaConfig)
    neck_extension_band_deg: float = 5.0  # within this, "extension" is noise -> neutral
    neck_twist_deg: float = 10.0
    neck_side_bend_deg: float = 10.0
    neck_twisted_if_unmeasured: bool = False  # 15-joint sources cannot see head rotation
    trunk_neutral_band_deg: float = 5.0
    trunk_twist_deg: float = 10.0
    trunk_side_bend_deg: float = 10.0
    arm_supported: bool = False
    legs_supported_and_balanced: bool = True
    muscle_static_or_repeated: bool = False
    load_kg: float = 0.9
    load_static_or_repeated: bool = False
    load_shock: bool = False
    # Segment lengths for the bone-length check: "auto" learns the person's own online
    # (filters.SegmentLengthLearner) when the calibration is nominal (adult averages),
    # "always" / "never" force it.
    learn_segment_lengths: str = "auto"  # "auto" | "always" | "never"
    segment_length_window: int = 150  # frames (5 s at 30 Hz) of the learner's median
    max_skeleton_age_s: float = 0.15  # ~4 frames at 30 Hz
    max_glove_age_s: float = 0.05  # 5 samples at 100 Hz
    forearm_keepalive_s: float = 1.0
    plausible: PlausibleRange = field(default_factory=PlausibleRange)


@dataclass(frozen=True)
class RulaScores:
    """Every step of the worksheet for one frame (ints; 0 = not scored)."""

    upper_arm: int
    lower_arm: int
    wrist: int
    wrist_twist: int
    posture_a: int  # table A: the "RULA arm score" of the paper
    muscle_use: int
    force_load: int
    wrist_arm: int  # A + muscle + force (row of table C)
    neck: int
    trunk: int
    legs: int
    posture_b: int  # table B
    neck_trunk_legs: int  # B + muscle + force (column of table C)
    final: int  # table C, the grand score
    action_level: int
    shoulder_raised: bool
    abducted: bool
    lower_arm_out_of_plane: bool
    wrist_deviated: bool
    wrist_twist_near_end: bool
    # Camera-only scoring (module doc): False when steps 3, 4 are unknown; then the plain
    # table scores are the best case and these the worst case over the wrist steps.
    wrist_known: bool = True
    posture_a_max: int = 0
    wrist_arm_max: int = 0
    final_max: int = 0
    action_level_max: int = 0
    # Step 1's "shoulder raised" measured: False when the tracker has no shoulder-girdle
    # landmark (MediaPipe; an Azure frame without its clavicle): the +1 is not scored
    # (angles.shoulder_anchor), which these scores show instead of a silent 0.
    shoulder_raise_known: bool = True

    @property
    def posture_a_range(self) -> tuple[int, int]:
        """Table A as (best, worst); one value twice when the wrist is known."""
        return (self.posture_a, self.posture_a_max)

    @property
    def final_range(self) -> tuple[int, int]:
        return (self.final, self.final_max)


@dataclass(frozen=True)
class RulaArrays:
    """The same as :class:`RulaScores`, as arrays over frames."""

    upper_arm: IntArray
    lower_arm: IntArray
    wrist: IntArray
    wrist_twist: IntArray
    posture_a: IntArray
    muscle_use: IntArray
    force_load: IntArray
    wrist_arm: IntArray
    neck: IntArray
    trunk: IntArray
    legs: IntArray
    posture_b: IntArray
    neck_trunk_legs: IntArray
    final: IntArray
    action_level: IntArray
    shoulder_raised: BoolArray
    abducted: BoolArray
    lower_arm_out_of_plane: BoolArray
    wrist_deviated: BoolArray
    wrist_twist_near_end: BoolArray
    wrist_known: BoolArray
    posture_a_max: IntArray
    wrist_arm_max: IntArray
    final_max: IntArray
    action_level_max: IntArray
    shoulder_raise_known: BoolArray

    def frame(self, index: int | tuple[int, ...] = ()) -> RulaScores:
        vals = {}
        for f in fields(self):
            v = np.asarray(getattr(self, f.name))[index]
            vals[f.name] = bool(v) if v.dtype == np.bool_ else int(v)
        return RulaScores(**vals)


def _b(x: object, shape: tuple[int, ...]) -> BoolArray:
    return np.broadcast_to(np.asarray(x, dtype=bool), shape)


def score_posture(
    angles: SkeletonAngles,
    wrist: WristAngles,
    config: ScoringConfig,
    *,
    problems: npt.ArrayLike = 0,
    upper_arm_length_error: npt.ArrayLike = 0.0,
    lower_arm_length_error: npt.ArrayLike = 0.0,
) -> tuple[RulaArrays, IntArray]:
    """Score calibrated angles (any batch shape).  Returns (scores, problem flags)."""
    c = config
    pr = c.plausible
    shape = np.broadcast_shapes(np.shape(angles.upper_arm_flexion), np.shape(wrist.flexion))
    prob = np.broadcast_to(np.asarray(problems, dtype=np.int64), shape).copy()
    # The wrist's plausibility is judged only on glove data that is there and fresh.
    glove_in = (prob & _GLOVE_ABSENT) == 0

    def bc(x: npt.ArrayLike) -> FloatArray:
        return np.broadcast_to(np.asarray(x, dtype=np.float64), shape)

    flex, abd = bc(angles.upper_arm_flexion), bc(angles.upper_arm_abduction)
    elbow, lat = bc(angles.elbow_flexion), bc(angles.forearm_lateral)
    w_mid, s_mid = bc(angles.wrist_from_midline_m), bc(angles.shoulder_from_midline_m)
    raise_ = bc(angles.shoulder_raise)
    wf, wd, wt = bc(wrist.flexion), bc(wrist.deviation), bc(wrist.twist)

    # (a NaN shoulder raise alone - no girdle landmark - leaves the arm scored, with
    # shoulder_raise_known False)
    arm_finite = np.isfinite(flex) & np.isfinite(abd) & np.isfinite(elbow) & np.isfinite(lat)
    prob |= np.where(arm_finite, 0, Problem.ARM_JOINTS_MISSING.value)
    with np.errstate(invalid="ignore"):
        bad_upper = ((flex < -pr.upper_arm_extension_max) & (flex > -150.0)) | (
            abd < -pr.upper_arm_adduction_max
        )
        bad_elbow = (elbow < pr.elbow_min) | (elbow > pr.elbow_max)
        bad_wrist = glove_in & (
            (wf < pr.wrist_flexion[0]) | (wf > pr.wrist_flexion[1])
            | (wd < pr.wrist_deviation[0]) | (wd > pr.wrist_deviation[1])
            | (np.abs(wt) > pr.wrist_twist_abs)
            | ~(np.isfinite(wf) & np.isfinite(wd) & np.isfinite(wt))
        )
        bad_len = (np.abs(bc(upper_arm_length_error)) > pr.bone_length_error) | (
            np.abs(bc(lower_arm_length_error)) > pr.bone_length_error
        )
    prob |= np.where(bad_upper, Problem.UPPER_ARM_IMPLAUSIBLE.value, 0)
    prob |= np.where(bad_elbow, Problem.ELBOW_IMPLAUSIBLE.value, 0)
    prob |= np.where(bad_wrist, Problem.WRIST_IMPLAUSIBLE.value, 0)
    prob |= np.where(bad_len, Problem.BONE_LENGTH.value, 0)
    prob |= np.where(bc(angles.sagittal_defined) > 0, 0, Problem.SAGITTAL_ILL_DEFINED.value)

    nf, ns = bc(angles.neck_flexion), bc(angles.neck_side_bend)
    nt = bc(angles.neck_twist)
    tf, ts, tt = bc(angles.trunk_flexion), bc(angles.trunk_side_bend), bc(angles.trunk_twist)
    nt_ok = np.isfinite(nf) & np.isfinite(ns) & np.isfinite(tf) & np.isfinite(ts)
    nt_ok &= np.isfinite(tt)
    prob |= np.where(nt_ok, 0, Problem.NECK_TRUNK_MISSING.value)

    arm_ok = (prob & CAMERA_BLOCKING.value) == 0
    wrist_ok = arm_ok & ((prob & WRIST_PROBLEMS.value) == 0)
    full_ok = arm_ok & nt_ok

    def safe(x: FloatArray, ok: BoolArray) -> FloatArray:
        return np.where(ok, x, 0.0)

    with np.errstate(invalid="ignore"):
        raised = arm_ok & (raise_ > c.shoulder_raise_deg)
        abducted = arm_ok & (abd > c.abduction_deg)
        if c.step2_rule == "paper":
            out_of_plane = arm_ok & (np.abs(lat) > c.forearm_lateral_deg)
        else:
            out_of_plane = arm_ok & ((w_mid < -c.midline_margin_m)
                                     | (w_mid > s_mid + c.beyond_shoulder_margin_m))
    upper = rula.upper_arm_score_array(
        safe(flex, arm_ok), raised, abducted, _b(c.arm_supported, shape)
    )
    lower = rula.lower_arm_score_array(np.where(arm_ok, elbow, 90.0), out_of_plane)
    w_flex, w_dev, w_end = wrist_rula_inputs(
        WristAngles(safe(wf, wrist_ok), safe(wd, wrist_ok), safe(wt, wrist_ok)), c.wrist
    )
    w_dev, w_end = wrist_ok & w_dev, wrist_ok & w_end
    wrist_s = rula.wrist_score_array(w_flex, w_dev)
    twist_s = np.where(w_end, 2, 1).astype(np.int64)
    posture_a = rula.table_a_array(upper, lower, wrist_s, twist_s)
    # Unknown wrist: the range of table A over every wrist and twist score.
    u_i, l_i = np.minimum(upper, 6) - 1, np.minimum(lower, 3) - 1
    posture_a_max = np.where(wrist_ok, posture_a, _TABLE_A_WORST[u_i, l_i])
    posture_a = np.where(wrist_ok, posture_a, _TABLE_A_BEST[u_i, l_i])
    muscle = rula.muscle_use_score(c.muscle_static_or_repeated)
    force = rula.force_load_score(c.load_kg, c.load_static_or_repeated, c.load_shock)
    wrist_arm = posture_a + muscle + force
    wrist_arm_max = posture_a_max + muscle + force

    nf0 = safe(nf, full_ok)
    nf0 = np.where((nf0 < 0) & (nf0 >= -c.neck_extension_band_deg), 0.0, nf0)
    with np.errstate(invalid="ignore"):
        neck_twisted = np.where(
            np.isfinite(nt), np.abs(nt) > c.neck_twist_deg, c.neck_twisted_if_unmeasured
        )
        neck = rula.neck_score_array(
            nf0, full_ok & neck_twisted, full_ok & (np.abs(ns) > c.neck_side_bend_deg)
        )
        tf0 = safe(tf, full_ok)
        tf0 = np.where(np.abs(tf0) <= c.trunk_neutral_band_deg, 0.0, tf0)
        trunk = rula.trunk_score_array(
            tf0,
            full_ok & (np.abs(tt) > c.trunk_twist_deg),
            full_ok & (np.abs(ts) > c.trunk_side_bend_deg),
        )
    legs = np.full(shape, rula.legs_score(c.legs_supported_and_balanced), dtype=np.int64)
    posture_b = rula.table_b_array(neck, trunk, legs)
    ntl = posture_b + muscle + force
    final = rula.table_c_array(wrist_arm, ntl)
    action = rula.action_level_array(final)
    final_max = rula.table_c_array(wrist_arm_max, ntl)
    action_max = rula.action_level_array(final_max)

    def arm_only(x: IntArray) -> IntArray:
        return np.where(arm_ok, x, 0).astype(np.int64)

    def full_only(x: IntArray) -> IntArray:
        return np.where(full_ok, x, 0).astype(np.int64)

    def wrist_only(x: IntArray) -> IntArray:
        return np.where(wrist_ok, x, 0).astype(np.int64)

    scores = RulaArrays(
        upper_arm=arm_only(upper),
        lower_arm=arm_only(lower),
        wrist=wrist_only(wrist_s),
        wrist_twist=wrist_only(twist_s),
        posture_a=arm_only(posture_a),
        muscle_use=arm_only(np.full(shape, muscle)),
        force_load=arm_only(np.full(shape, force)),
        wrist_arm=arm_only(wrist_arm),
        neck=full_only(neck),
        trunk=full_only(trunk),
        legs=full_only(legs),
        posture_b=full_only(posture_b),
        neck_trunk_legs=full_only(ntl),
        final=full_only(final),
        action_level=full_only(action),
        shoulder_raised=np.asarray(raised),
        abducted=np.asarray(abducted),
        lower_arm_out_of_plane=np.asarray(out_of_plane),
        wrist_deviated=np.asarray(w_dev),
        wrist_twist_near_end=np.asarray(w_end),
        wrist_known=np.asarray(wrist_ok),
        posture_a_max=arm_only(posture_a_max),
        wrist_arm_max=arm_only(wrist_arm_max),
        final_max=full_only(final_max),
        action_level_max=full_only(action_max),
        shoulder_raise_known=np.asarray(arm_ok & np.isfinite(raise_)),
    )
    return scores, prob


# --------------------------------------------------------------------------- stream


@dataclass(frozen=True)
class ArmFrame:
    """One scored instant of the working arm (output of :class:`StreamScorer`).

    angles: calibrated skeleton angles (``ANGLE_NAMES``) plus the measured segment
        lengths "upper_arm_length", "lower_arm_length" (m); NaN when unavailable.
    wrist: calibrated wrist angles (ISB signs, see ``wrist.py``), Python floats as
        ``angles`` (NaN without the glove): a frame is one instant, and three 0-d
        arrays per glove sample were the costliest part of the stream's decision path
        run cold (issue 18).
    scores: all worksheet steps; 0 where not scored (see ``problems``).
    """

    t: float
    arm: Arm
    skeleton_time: float | None
    glove_time: float | None
    angles: Mapping[str, float]
    wrist: WristAngles
    scores: RulaScores
    problems: Problem
    wrist_from_imu: bool
    upper_arm_length_error: float
    lower_arm_length_error: float
    # The glove sample's forearm quaternion (unit, w x y z; None without the glove):
    # the forearm's roll, which the wrist angles do not hold, for the wrist responses'
    # axes (WristModel.forearm_up, assistant.causes.wrist_flexion_axis).
    forearm_quaternion: Sequence[float] | None = None

    @property
    def valid(self) -> bool:
        """True when the arm/wrist score (table A) is usable as one number (camera and
        glove both good)."""
        return not (int(self.problems) & _BLOCKING)  # int: IntFlag's & is ~1 us

    @property
    def scored(self) -> bool:
        """True when the camera's steps are scored (table A at least as a range)."""
        return not (int(self.problems) & _CAMERA_BLOCKING)

    @property
    def wrist_known(self) -> bool:
        return self.scores.wrist_known

    @property
    def arm_score(self) -> int:
        return self.scores.posture_a

    @property
    def skeleton_age(self) -> float:
        return np.inf if self.skeleton_time is None else self.t - self.skeleton_time

    @property
    def glove_age(self) -> float:
        return np.inf if self.glove_time is None else self.t - self.glove_time


_NAN_WRIST = WristAngles(np.array(np.nan), np.array(np.nan), np.array(np.nan))


def _next_time(what: str, t: object, last: float | None) -> float:
    """The input contract of both stream scorers, one definition so that they refuse the
    same inputs: a finite timestamp (s), increasing per stream."""
    t = float(t)  # type: ignore[arg-type]
    if not math.isfinite(t):
        raise ValueError(f"{what} timestamp must be finite")
    if last is not None and t <= last:
        raise ValueError(f"{what} timestamps must increase ({t} <= {last})")
    return t


def _one_skeleton(skeleton: Skeleton) -> None:
    if skeleton.batch_shape:
        raise ValueError("push one skeleton frame at a time; use score_recording")


class ReferenceStreamScorer:
    """:class:`StreamScorer` built directly on the vectorised functions, one frame at a
    time (numpy on 3-vectors: ~1 ms a frame).  Same API and results; kept as the
    reference the scalar scorer is tested against and as the benchmark's baseline.

    Scores one arm in real time from skeleton frames (~30 Hz) and glove samples (~100 Hz).

    Each ``push_skeleton`` / ``push_glove`` returns a fresh :class:`ArmFrame` at that
    sample's time, using the latest sample of the other stream (its age is checked
    against ``max_*_age_s``).  Timestamps: seconds, one clock, increasing per stream.

    Per skeleton frame: One Euro smoothing (``smoothing=None`` to skip), bone lengths
    checked then enforced to the calibrated a, b, the wrist rebuilt from the forearm
    IMU when the camera lost it (for ``forearm_keepalive_s``), angles, calibration
    offsets removed, scoring.
    """

    def __init__(
        self,
        calibration: PersonCalibration,
        config: ScoringConfig | None = None,
        *,
        smoothing: OneEuroConfig | None = DEFAULT_SMOOTHING,
    ) -> None:
        self.calibration = calibration
        self.arm: Arm = calibration.arm
        self.config = config or ScoringConfig()
        self._wrist_model = calibration.wrist_model()
        self._filter = OneEuroFilter(smoothing) if smoothing is not None else None
        self._skeleton: Skeleton | None = None
        self._skeleton_t: float | None = None
        self._wrist_seen_t: float | None = None
        self._glove: tuple[float, FloatArray, FloatArray] | None = None
        self._alignment: HeadingAlignment | None = None
        self._learner = _learner(calibration, self.config)
        self._lengths = calibration.segment_lengths
        self.latest: ArmFrame | None = None

    def push_skeleton(self, skeleton: Skeleton) -> ArmFrame:
        _one_skeleton(skeleton)
        t = _next_time("skeleton", skeleton.timestamp, self._skeleton_t)
        if self._filter is not None:
            skeleton = replace(skeleton, positions=self._filter(t, skeleton.positions))
        self._skeleton, self._skeleton_t = skeleton, t
        if self._learner is not None:
            sh, el, wr = (skeleton.joint(f"{self.arm}_{j}") for j in ("shoulder", "elbow",
                                                                       "wrist"))
            a, b = self._learner.update(float(np.linalg.norm(el - sh)),
                                        float(np.linalg.norm(wr - el)))
            self._lengths = {"upper_arm": a, "lower_arm": b}
        if self._alignment is None:
            self._alignment = HeadingAlignment(camera_up=skeleton.up)
        wrist_seen = bool(np.all(np.isfinite(skeleton.joint(f"{self.arm}_wrist"))))
        if wrist_seen:
            self._wrist_seen_t = t
            if self._glove is not None and t - self._glove[0] <= self.config.max_glove_age_s:
                d_cam = forearm_directions(skeleton, self.arm)
                d_imu = self._wrist_model.forearm_distal_world(self._glove[2])
                if np.all(np.isfinite(d_cam)):
                    self._alignment.update(d_cam, d_imu)
        return self._compose(t)

    def push_glove(self, t: float, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike) -> ArmFrame:
        t = _next_time("glove", t, None if self._glove is None else self._glove[0])
        qh = quat.as_quaternions(q_hand, "q_hand")
        qf = quat.as_quaternions(q_forearm, "q_forearm")
        if qh.shape != (4,) or qf.shape != (4,):
            raise ValueError("push one glove sample at a time")
        self._glove = (t, qh, qf)
        return self._compose(t)

    def _compose(self, t: float) -> ArmFrame:
        c = self.config
        prob = Problem.NONE
        wrist_from_imu = False
        err_u = err_l = 0.0
        cal = self.calibration
        sk = self._skeleton
        if sk is None or self._skeleton_t is None:
            prob |= Problem.NO_SKELETON
        else:
            if t - self._skeleton_t > c.max_skeleton_age_s:
                prob |= Problem.SKELETON_STALE
            if sk.mirrored:
                prob |= Problem.MIRRORED
            wrist_lost = not bool(np.all(np.isfinite(sk.joint(f"{self.arm}_wrist"))))
            elbow_ok = bool(np.all(np.isfinite(sk.joint(f"{self.arm}_elbow"))))
            rot = self._alignment.rotation if self._alignment is not None else None
            if (
                wrist_lost and elbow_ok and rot is not None and self._glove is not None
                and self._wrist_seen_t is not None
                and self._skeleton_t - self._wrist_seen_t <= c.forearm_keepalive_s
                and t - self._glove[0] <= c.max_glove_age_s
            ):
                sk = reconstruct_wrist(sk, self.arm, self._wrist_model, self._glove[2], rot,
                                       self._lengths["lower_arm"], np.array(True))
                wrist_from_imu = True
            sk, report = enforce_bone_lengths(sk, self.arm, self._lengths)
            err_u = float(report.upper_arm)
            err_l = 0.0 if wrist_from_imu else float(report.lower_arm)
        if self._glove is None:
            prob |= Problem.NO_GLOVE
            wrist = _NAN_WRIST
        else:
            if t - self._glove[0] > c.max_glove_age_s:
                prob |= Problem.GLOVE_STALE
            wrist = self._wrist_model.angles(self._glove[1], self._glove[2])
        if sk is None:
            ang = _nan_angles()
        else:
            ang = skeleton_angles(sk, self.arm).with_offsets_removed(cal.angle_offsets)
        scores, problems = score_posture(
            ang, wrist, c, problems=prob.value,
            upper_arm_length_error=np.nan_to_num(err_u),
            lower_arm_length_error=np.nan_to_num(err_l),
        )
        frame = ArmFrame(
            t=t,
            arm=self.arm,
            skeleton_time=self._skeleton_t,
            glove_time=None if self._glove is None else self._glove[0],
            angles=MappingProxyType({k: float(v) for k, v in ang.as_dict().items()
                                     if k != "sagittal_defined"}),
            wrist=WristAngles(*(float(x) for x in
                                (wrist.flexion, wrist.deviation, wrist.twist))),
            scores=scores.frame(),
            problems=Problem(int(problems)),
            wrist_from_imu=wrist_from_imu,
            upper_arm_length_error=err_u,
            lower_arm_length_error=err_l,
            forearm_quaternion=None if self._glove is None else tuple(
                float(x) for x in np.asarray(self._glove[2]).ravel()),  # type: ignore[arg-type]
        )
        self.latest = frame
        return frame


def _learner(calibration: PersonCalibration, c: ScoringConfig) -> SegmentLengthLearner | None:
    mode = c.learn_segment_lengths
    if mode not in ("auto", "always", "never"):
        raise ValueError(f"learn_segment_lengths must be auto, always or never, got {mode!r}")
    if mode == "never" or (mode == "auto" and calibration.source != "nominal"):
        return None
    return SegmentLengthLearner(calibration.upper_arm_length, calibration.lower_arm_length,
                                c.segment_length_window)


def _nan_angles(shape: tuple[int, ...] = ()) -> SkeletonAngles:
    nan = np.full(shape, np.nan)
    vals: dict[str, object] = {n: nan for n in ANGLE_NAMES}
    vals.update(upper_arm_length=nan, lower_arm_length=nan, wrist_from_midline_m=nan,
                shoulder_from_midline_m=nan,
                sagittal_defined=np.zeros(shape, dtype=bool))
    return SkeletonAngles(**vals)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- stream, scalar

_BLOCKING = BLOCKING.value
_CAMERA_BLOCKING = CAMERA_BLOCKING.value
_WRIST_PROBLEMS = WRIST_PROBLEMS.value
_TABLE_A_RANGE = tuple(tuple((int(lo), int(hi)) for lo, hi in zip(b, w, strict=True))
                       for b, w in zip(_TABLE_A_BEST.tolist(), _TABLE_A_WORST.tolist(),
                                       strict=True))
_P_NO_SKELETON = Problem.NO_SKELETON.value
_P_NO_GLOVE = Problem.NO_GLOVE.value
_P_SKELETON_STALE = Problem.SKELETON_STALE.value
_P_GLOVE_STALE = Problem.GLOVE_STALE.value
_P_ARM_JOINTS_MISSING = Problem.ARM_JOINTS_MISSING.value
_P_MIRRORED = Problem.MIRRORED.value
_P_UPPER_ARM_IMPLAUSIBLE = Problem.UPPER_ARM_IMPLAUSIBLE.value
_P_ELBOW_IMPLAUSIBLE = Problem.ELBOW_IMPLAUSIBLE.value
_P_WRIST_IMPLAUSIBLE = Problem.WRIST_IMPLAUSIBLE.value
_P_BONE_LENGTH = Problem.BONE_LENGTH.value
_P_NECK_TRUNK_MISSING = Problem.NECK_TRUNK_MISSING.value
_P_SAGITTAL_ILL_DEFINED = Problem.SAGITTAL_ILL_DEFINED.value

# Problem(int) goes through the enum machinery (~0.4 us); the set of combinations seen
# in a run is small.
_PROBLEMS: dict[int, Problem] = {}


def _problem(v: int) -> Problem:
    p = _PROBLEMS.get(v)
    if p is None:
        p = _PROBLEMS[v] = Problem(v)
    return p


_new = object.__new__
_new_scores = sc.frozen_builder(RulaScores)
_new_frame = sc.frozen_builder(ArmFrame)
_new_wrist = sc.frozen_builder(WristAngles)
_isfinite = math.isfinite
_sqrt = math.sqrt
_NAN = math.nan
_NAN_ANGLE_VALUES = [_NAN] * len(sc.ARM_ANGLE_FIELDS)
_NAN_ANGLES_PROXY = MappingProxyType(dict.fromkeys(sc.ARM_ANGLE_FIELDS, _NAN))
# The wrist of a frame without glove data (NaN), shared read-only by all such frames.
_NO_GLOVE_WRIST = _new_wrist(_NAN, _NAN, _NAN)


class _FrameRules:
    """A :class:`ScoringConfig` flattened into attributes, with its constant steps
    (muscle, force, legs) scored once, for :func:`_score_frame`."""

    __slots__ = (
        "abd", "arm_supported", "beyond", "bone", "midline", "elbow_max", "elbow_min",
        "paper_step2",
        "force", "glove_age",
        "keepalive", "lat", "legs", "muscle", "neck_band", "neck_side", "neck_twist",
        "neck_twist_unmeasured", "raise_", "skeleton_age", "trunk_band", "trunk_side",
        "trunk_twist", "ua_add", "ua_ext", "wd_hi", "wd_lo", "wf_hi", "wf_lo", "w_dev",
        "w_end", "w_neutral", "wt_abs",
    )

    def __init__(self, c: ScoringConfig) -> None:
        pr = c.plausible
        self.ua_ext = pr.upper_arm_extension_max
        self.ua_add = pr.upper_arm_adduction_max
        self.elbow_min, self.elbow_max = pr.elbow_min, pr.elbow_max
        self.wf_lo, self.wf_hi = pr.wrist_flexion
        self.wd_lo, self.wd_hi = pr.wrist_deviation
        self.wt_abs = pr.wrist_twist_abs
        self.bone = pr.bone_length_error
        self.raise_, self.abd, self.lat = (c.shoulder_raise_deg, c.abduction_deg,
                                           c.forearm_lateral_deg)
        self.arm_supported = bool(c.arm_supported)
        self.midline, self.beyond = c.midline_margin_m, c.beyond_shoulder_margin_m
        self.paper_step2 = c.step2_rule == "paper"
        self.w_neutral = c.wrist.neutral_band_deg
        self.w_dev = c.wrist.deviation_deg
        self.w_end = c.wrist.twist_end_of_range_deg
        self.neck_band, self.neck_twist = c.neck_extension_band_deg, c.neck_twist_deg
        self.neck_side = c.neck_side_bend_deg
        self.neck_twist_unmeasured = bool(c.neck_twisted_if_unmeasured)
        self.trunk_band, self.trunk_twist = c.trunk_neutral_band_deg, c.trunk_twist_deg
        self.trunk_side = c.trunk_side_bend_deg
        self.muscle = rula.muscle_use_score(c.muscle_static_or_repeated)
        self.force = rula.force_load_score(c.load_kg, c.load_static_or_repeated, c.load_shock)
        self.legs = rula.legs_score(c.legs_supported_and_balanced)
        self.skeleton_age, self.glove_age = c.max_skeleton_age_s, c.max_glove_age_s
        self.keepalive = c.forearm_keepalive_s


def _score_frame(
    ang: Sequence[float], sagittal_defined: bool, wf: float, wd: float, wt: float,
    r: _FrameRules, problems: int, err_u: float, err_l: float,
) -> tuple[RulaScores, int]:
    """:func:`score_posture` for one frame of plain floats (``ang`` in
    ``scalar.ARM_ANGLE_FIELDS`` order, offsets removed; errors NaN-free).  Same rules,
    same order; ``test_stream_agreement`` holds the two together."""
    isf = _isfinite
    prob = problems
    flex, abd, elbow, lat, raise_ = ang[4], ang[5], ang[7], ang[8], ang[9]
    if not (isf(flex) and isf(abd) and isf(elbow) and isf(lat)):
        prob |= _P_ARM_JOINTS_MISSING
    # NaN compares False, as in the array form.
    if (-150.0 < flex < -r.ua_ext) or abd < -r.ua_add:
        prob |= _P_UPPER_ARM_IMPLAUSIBLE
    if elbow < r.elbow_min or elbow > r.elbow_max:
        prob |= _P_ELBOW_IMPLAUSIBLE
    if not (prob & _GLOVE_ABSENT) and (
            wf < r.wf_lo or wf > r.wf_hi or wd < r.wd_lo or wd > r.wd_hi
            or abs(wt) > r.wt_abs or not (isf(wf) and isf(wd) and isf(wt))):
        prob |= _P_WRIST_IMPLAUSIBLE
    if abs(err_u) > r.bone or abs(err_l) > r.bone:
        prob |= _P_BONE_LENGTH
    if not sagittal_defined:
        prob |= _P_SAGITTAL_ILL_DEFINED
    nf, ns, nt, tf, ts, tt = ang[10], ang[11], ang[12], ang[13], ang[14], ang[15]
    nt_ok = isf(nf) and isf(ns) and isf(tf) and isf(ts) and isf(tt)
    if not nt_ok:
        prob |= _P_NECK_TRUNK_MISSING
    if prob & _CAMERA_BLOCKING:
        # Nothing is scored; the array form's "safe" zeros give these same flags.
        return _ZERO_SCORES, prob

    raised = raise_ > r.raise_
    abducted = abd > r.abd
    w_mid, s_mid = ang[18], ang[19]
    if r.paper_step2:
        out_of_plane = abs(lat) > r.lat  # step 2, the paper's proxy
    else:
        out_of_plane = w_mid < -r.midline or w_mid > s_mid + r.beyond  # step 2, worksheet
    upper = rula.upper_arm_unchecked(flex, raised, abducted, r.arm_supported)
    lower = rula.lower_arm_unchecked(elbow, out_of_plane)
    muscle, force = r.muscle, r.force
    if prob & _WRIST_PROBLEMS:
        # Unknown wrist: table A as its range over the wrist steps (camera-only scoring).
        wrist_known = w_dev = w_end = False
        wrist_s = twist_s = 0
        posture_a, posture_a_max = _TABLE_A_RANGE[(upper if upper < 6 else 6) - 1][lower - 1]
    else:
        wrist_known = True
        w_flex = 0.0 if abs(wf) <= r.w_neutral else wf  # wrist.wrist_rula_inputs
        w_dev = abs(wd) > r.w_dev
        w_end = abs(wt) > r.w_end
        wrist_s = rula.wrist_unchecked(w_flex, w_dev)
        twist_s = 2 if w_end else 1
        posture_a = posture_a_max = rula.table_a_unchecked(upper, lower, wrist_s, twist_s)
    wrist_arm = posture_a + muscle + force
    wrist_arm_max = posture_a_max + muscle + force
    if nt_ok:
        nf0 = 0.0 if -r.neck_band <= nf < 0.0 else nf
        neck_twisted = abs(nt) > r.neck_twist if isf(nt) else r.neck_twist_unmeasured
        neck = rula.neck_unchecked(nf0, neck_twisted, abs(ns) > r.neck_side)
        tf0 = 0.0 if abs(tf) <= r.trunk_band else tf
        trunk = rula.trunk_unchecked(tf0, abs(tt) > r.trunk_twist, abs(ts) > r.trunk_side)
        legs = r.legs
        posture_b = rula.table_b_unchecked(neck, trunk, legs)
        ntl = posture_b + muscle + force
        final = rula.table_c_unchecked(wrist_arm, ntl)
        action = rula.action_level_unchecked(final)
        if wrist_known:
            final_max, action_max = final, action
        else:
            final_max = rula.table_c_unchecked(wrist_arm_max, ntl)
            action_max = rula.action_level_unchecked(final_max)
    else:
        neck = trunk = legs = posture_b = ntl = final = action = final_max = action_max = 0
    return _new_scores(upper, lower, wrist_s, twist_s, posture_a, muscle, force, wrist_arm,
                       neck, trunk, legs, posture_b, ntl, final, action, raised, abducted,
                       out_of_plane, w_dev, w_end, wrist_known, posture_a_max, wrist_arm_max,
                       final_max, action_max, isf(raise_)), prob


_ZERO_SCORES = RulaScores(*([0] * 15), *([False] * 5), False, 0, 0, 0, 0, False)


def _wrist_key(wf: float, wd: float, wt: float, r: _FrameRules, problems: int
               ) -> tuple[bool, int, bool, bool] | tuple[bool]:
    """All that :func:`_score_frame` reads of the wrist angles (its wrist-implausible
    test, then steps 3 and 4's inputs): frames with equal keys and equal other inputs
    score the same, so a glove sample that changes none of them reuses the last score.
    ``tests/host/test_hot_path.py`` holds the two together; :meth:`StreamScorer.wrist_edges`
    lists its constants."""
    if problems & _GLOVE_ABSENT:
        return (False,)  # the wrist is not read
    isf = _isfinite
    if (wf < r.wf_lo or wf > r.wf_hi or wd < r.wd_lo or wd > r.wd_hi
            or abs(wt) > r.wt_abs or not (isf(wf) and isf(wd) and isf(wt))):
        return (True,)  # implausible: the wrist steps are not scored
    w_dev = abs(wd) > r.w_dev
    w_flex = 0.0 if abs(wf) <= r.w_neutral else wf
    return (False, rula.wrist_unchecked(w_flex, w_dev), w_dev, abs(wt) > r.w_end)


# What the scorer reads of a skeleton frame besides its joints: up, mirrored, and
# whether its neck anchors the shoulder raise (angles.neck_is_anchor).
SkeletonFlags = tuple[tuple[float, float, float], bool, bool]


def skeleton_flags(skeleton: Skeleton) -> SkeletonFlags:
    up = skeleton.up.tolist()
    return (up[0], up[1], up[2]), bool(skeleton.mirrored), neck_is_anchor(skeleton.source)


# One glove sample's stateless inputs to the stream scorer: the normalised forearm
# quaternion and the wrist angles (flexion, deviation, twist) in degrees.
GloveRow = tuple[tuple[float, float, float, float], tuple[float, float, float]]


class GloveColumns:
    """:meth:`StreamScorer.prepare_glove_columns`: a block's glove rows as columns
    (``arrays``: the wrist angles in degrees and ``ok``, False where push_glove would
    refuse the sample, for the column readers - Pipeline.push_block's run codes; the
    normalised forearm quaternions (N, 4) beside them).  As lists (``forearm``,
    ``flexion``, ``deviation``, ``twist``, ``ok``: the same floats) when first asked
    for: a 4 KiB read pushes ~1 sample in 14 through :meth:`row`, which reads the
    arrays, and five ``tolist`` calls a read were a sixth of the glove kernels."""

    __slots__ = ("_forearm", "_lists", "arrays")

    def __init__(self, forearm: npt.NDArray[np.float64], flexion: npt.NDArray[np.float64],
                 deviation: npt.NDArray[np.float64], twist: npt.NDArray[np.float64],
                 ok: npt.NDArray[np.bool_]) -> None:
        self._forearm = forearm
        self.arrays = (flexion, deviation, twist, ok)
        self._lists: tuple[list[list[float]], list[float], list[float], list[float],
                           list[bool]] | None = None

    def _as_lists(self) -> tuple[list[list[float]], list[float], list[float], list[float],
                                 list[bool]]:
        if self._lists is None:
            fl, de, tw, ok = self.arrays
            self._lists = (self._forearm.tolist(), fl.tolist(), de.tolist(), tw.tolist(),
                           ok.tolist())
        return self._lists

    @property
    def forearm(self) -> list[list[float]]:
        return self._as_lists()[0]

    @property
    def flexion(self) -> list[float]:
        return self._as_lists()[1]

    @property
    def deviation(self) -> list[float]:
        return self._as_lists()[2]

    @property
    def twist(self) -> list[float]:
        return self._as_lists()[3]

    @property
    def ok(self) -> list[bool]:
        return self._as_lists()[4]

    def row(self, i: int) -> GloveRow | None:
        """The i-th row of :meth:`StreamScorer.prepare_gloves` (the same floats)."""
        fl, de, tw, ok = self.arrays
        if not ok[i]:
            return None
        w, x, y, z = self._forearm[i].tolist()
        return (w, x, y, z), (fl.item(i), de.item(i), tw.item(i))

    def rows(self) -> list[GloveRow | None]:
        forearm, flexion, deviation, twist, ok = self._as_lists()
        return [((q[0], q[1], q[2], q[3]), a) if k else None
                for q, a, k in zip(forearm, zip(flexion, deviation, twist, strict=True), ok,
                                   strict=True)]


class StreamScorer:
    """Scores one arm in real time from skeleton frames (~30 Hz) and glove samples (~100 Hz).

    Each ``push_skeleton`` / ``push_glove`` returns a fresh :class:`ArmFrame` at that
    sample's time, using the latest sample of the other stream (its age is checked
    against ``max_*_age_s``).  Timestamps: seconds, one clock, increasing per stream.

    Per skeleton frame: One Euro smoothing (``smoothing=None`` to skip), bone lengths
    checked then enforced to the calibrated a, b, the wrist rebuilt from the forearm
    IMU when the camera lost it (for ``forearm_keepalive_s``), angles, calibration
    offsets removed, scoring.

    Runs on plain floats (``scalar.py``): the skeleton's angles are computed once per
    skeleton frame and reused by the glove samples that follow it; results equal
    :class:`ReferenceStreamScorer`'s (the vectorised functions) to rounding.
    """

    def __init__(
        self,
        calibration: PersonCalibration,
        config: ScoringConfig | None = None,
        *,
        smoothing: OneEuroConfig | None = DEFAULT_SMOOTHING,
    ) -> None:
        self.calibration = calibration
        self.arm: Arm = calibration.arm
        self.config = config or ScoringConfig()
        self._rules = _FrameRules(self.config)
        self._s = 1 if self.arm == "right" else -1
        self._wrist_model = calibration.wrist_model()
        self._wrist = sc.ScalarWrist(self._wrist_model)
        self._a = float(calibration.upper_arm_length)
        self._b = float(calibration.lower_arm_length)
        if not (self._a > 0 and self._b > 0):
            raise ValueError(f"segment lengths must be positive, got a={self._a}, b={self._b}")
        fields_ = sc.ARM_ANGLE_FIELDS
        self._offsets = tuple((fields_.index(k), float(v))
                              for k, v in calibration.angle_offsets.items())
        self._filter = sc.ScalarOneEuro(smoothing) if smoothing is not None else None
        self._learner = _learner(calibration, self.config)
        self._sh = sc.R_SHOULDER if self._s > 0 else sc.L_SHOULDER
        self._idx = sc.stream_joint_indices(self.arm)
        # Latest skeleton: filtered stream joints, up, flags; arm angles cached lazily.
        self._skeleton_t: float | None = None
        self._joints: list[float] = []
        self._up: sc.Vec = (0.0, 0.0, 1.0)
        self._mirrored = False
        self._neck_anchor = True
        self._wrist_lost = True
        self._elbow_ok = False
        self._arm: tuple[list[float], bool, float, float, Mapping[str, float]] | None = None
        self._wrist_seen_t: float | None = None
        # Latest glove sample and its wrist angles.
        self._glove_t: float | None = None
        self._qf: sc.Quat = (1.0, 0.0, 0.0, 0.0)
        self._wrist_angles = (_NAN, _NAN, _NAN)
        self._alignment: HeadingAlignment | None = None
        self.latest: ArmFrame | None = None
        # The last score: (skeleton angles it used, problems in, wrist key, scores, problems).
        self._last_score: tuple[object, int, tuple[bool, ...], RulaScores, int] | None = None
        # False: score every frame afresh (the reference that tests/host/test_hot_path.py
        # and bench/bench_decoder.py compare the reuse against; same outputs).
        self.reuse_scores = True
        # [skeleton time, scalar.trunk_angles] shared with the other arm's scorer
        # (arms.BothArmsScorer): the trunk's part of the angles once per frame
        self._trunk_share: list[object] | None = None

    def push_skeleton(self, skeleton: Skeleton) -> ArmFrame:
        _one_skeleton(skeleton)
        t = _next_time("skeleton", skeleton.timestamp, self._skeleton_t)
        flat = skeleton.positions.ravel().tolist()
        x = [flat[i] for i in self._idx]  # only the joints scoring reads (filter is per element)
        if self._filter is not None:
            x = self._filter(t, x)
        return self._take_joints(t, x, skeleton)

    def _take_joints(self, t: float, x: Sequence[float], skeleton: Skeleton,
                     frame: SkeletonFlags | None = None) -> ArmFrame:
        """``push_skeleton`` after the filter: ``x`` the arm's stream joints, filtered,
        at the checked time ``t`` (``arms.BothArmsScorer`` filters both arms' joints in
        one pass: the filter is per element, so the values are the same; and reads the
        frame's :func:`skeleton_flags` once for both arms: ``frame``)."""
        self._skeleton_t = t
        self._joints = x
        if self._learner is not None:
            # sc.norm(sc.sub(...)) of the upper arm and the forearm, written out
            k, j, w = 3 * sc.ELBOW, 3 * self._sh, 3 * sc.WRIST
            e0, e1, e2 = x[k], x[k + 1], x[k + 2]
            u0, u1, u2 = e0 - x[j], e1 - x[j + 1], e2 - x[j + 2]
            f0, f1, f2 = x[w] - e0, x[w + 1] - e1, x[w + 2] - e2
            self._a, self._b = self._learner.update(_sqrt(u0 * u0 + u1 * u1 + u2 * u2),
                                                    _sqrt(f0 * f0 + f1 * f1 + f2 * f2))
        self._up, self._mirrored, self._neck_anchor = (
            skeleton_flags(skeleton) if frame is None else frame)
        self._arm = None
        if self._alignment is None:
            self._alignment = HeadingAlignment(camera_up=skeleton.up)
        wrist_seen = sc.finite_joint(x, sc.WRIST)
        self._wrist_lost = not wrist_seen
        self._elbow_ok = sc.finite_joint(x, sc.ELBOW)
        if wrist_seen:
            self._wrist_seen_t = t
            if self._glove_t is not None and t - self._glove_t <= self._rules.glove_age:
                f = sc.sub(sc.joint(x, sc.WRIST), sc.joint(x, sc.ELBOW))
                n = sc.norm(f)
                d_cam = (sc.div(f[0], n), sc.div(f[1], n), sc.div(f[2], n))
                if _isfinite(d_cam[0]) and _isfinite(d_cam[1]) and _isfinite(d_cam[2]):
                    self._alignment.update3(d_cam, self._wrist.forearm_distal_world(self._qf))
        return self._compose(t)

    def push_glove(self, t: float, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike) -> ArmFrame:
        t = _next_time("glove", t, self._glove_t)
        qh = sc.unit_quaternion(q_hand, "q_hand")
        qf = sc.unit_quaternion(q_forearm, "q_forearm")
        if qh is None or qf is None:
            raise ValueError("push one glove sample at a time")
        return self._glove(t, qf, self._wrist.angles(qh, qf))

    def prepare_gloves(self, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike
                       ) -> list[GloveRow | None]:
        """The stateless part of :meth:`push_glove` (quaternions checked and normalised,
        wrist angles) for a read chunk's N samples at once ((N, 4) each), to be pushed in
        order with :meth:`push_glove_prepared`.  The same scalar.py functions run on
        columns instead of floats (``unit_rows``, ``ScalarWrist.angles_many``), so each
        row equals what ``push_glove`` computes for that sample, bit for bit; ``None``
        for a row ``push_glove`` would refuse (pushing it raises that same error)."""
        return self.prepare_glove_columns(q_hand, q_forearm).rows()

    def prepare_glove_columns(self, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike
                              ) -> GloveColumns:
        """:meth:`prepare_gloves` as columns (its rows on demand: GloveColumns.row)."""
        qh = np.asarray(q_hand, dtype=np.float64)
        qf = np.asarray(q_forearm, dtype=np.float64)
        if qh.ndim != 2 or qh.shape[1:] != (4,) or qf.shape != qh.shape:
            raise ValueError(f"q_hand {qh.shape} and q_forearm {qf.shape}: expected (N, 4)")
        n = len(qh)  # both sensors' rows through one unit_rows (row by row: the same)
        # one errstate for both kernels (refused rows: NaN, a zero norm)
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            u, ok_hf = sc.unit_rows(np.concatenate((qh, qf)))
            uh, uf = u[:n], u[n:]
            fl, de, tw = self._wrist.angles_many(uh, uf)
        return GloveColumns(uf, fl, de, tw, ok_hf[:n] & ok_hf[n:])

    def wrist_edges(self) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """Every constant :func:`_wrist_key` compares the wrist angles with, per angle
        (flexion, deviation, twist; ``abs(x) > T`` as the edges -T and T): angles on
        the same side of, or at, each of these edges (and alike in being finite) have
        the same key - Pipeline.push_block's run codes.  Flexion 0 (step 3's "neutral")
        needs no edge: WristRulaConfig keeps the neutral band, which holds it, >= 0."""
        r = self._rules
        e = rula.WRIST_EDGE
        return ((r.wf_lo, r.wf_hi, -r.w_neutral, r.w_neutral, -e, e),
                (r.wd_lo, r.wd_hi, -r.w_dev, r.w_dev),
                (-r.wt_abs, r.wt_abs, -r.w_end, r.w_end))

    def push_glove_prepared(self, t: float, row: GloveRow | None, q_hand: npt.ArrayLike,
                            q_forearm: npt.ArrayLike) -> ArmFrame:
        """:meth:`push_glove` with its stateless part from :meth:`prepare_gloves` (``row``;
        ``q_hand``/``q_forearm`` are that sample's, for the error of a refused row)."""
        if row is None:
            return self.push_glove(t, q_hand, q_forearm)  # raises push_glove's own error
        t = _next_time("glove", t, self._glove_t)
        return self._glove(t, row[0], row[1])

    def _glove(self, t: float, qf: sc.Quat, wrist_angles: tuple[float, float, float]
               ) -> ArmFrame:
        self._glove_t, self._qf = t, qf
        self._wrist_angles = wrist_angles
        return self._compose(t)

    def _arm_angles(self, p: list[float]) -> tuple[list[float], bool, float, float]:
        """Bone lengths enforced on ``p`` (in place), angles, offsets removed."""
        err_u, err_l = sc.enforce_bone_lengths(p, self._s, self._a, self._b)
        share = self._trunk_share
        if share is None:
            ang, sag = sc.arm_angles(p, self._s, self._up, self._neck_anchor)
        else:
            if share[0] != self._skeleton_t:  # the trunk reads only the shared joints
                share[0], share[1] = self._skeleton_t, sc.trunk_angles(p, self._up)
            ang, sag = sc.arm_angles(p, self._s, self._up, self._neck_anchor,
                                     share[1])  # type: ignore[arg-type]
        for k, off in self._offsets:
            ang[k] -= off
        return ang, sag, err_u, err_l

    def _compose(self, t: float) -> ArmFrame:
        r = self._rules
        sk_t = self._skeleton_t
        glove_t = self._glove_t
        if glove_t is None and self.reuse_scores:
            # An arm without the glove (BothArmsScorer's other arm, at every glove
            # sample): only ``t`` and the skeleton's staleness change between its
            # skeleton frames, so the last frame is the answer at the new time while
            # the staleness holds (what the rest below would compute, field by field).
            lat = self.latest
            if (lat is not None and lat.skeleton_time == sk_t and lat.glove_time is None
                    and (sk_t is not None and t - sk_t > r.skeleton_age)
                    == bool(int(lat.problems) & _P_SKELETON_STALE)):
                frame = _new(ArmFrame)
                d = frame.__dict__
                d.update(lat.__dict__)
                d["t"] = t
                self.latest = frame
                return frame
        prob = 0
        wrist_from_imu = False
        err_u = err_l = 0.0
        arm_inputs: object = None  # what the score read of the skeleton, if reusable
        if sk_t is None:
            prob |= _P_NO_SKELETON
            ang, sag, angles = _NAN_ANGLE_VALUES, False, _NAN_ANGLES_PROXY
            arm_inputs = _NAN_ANGLE_VALUES
        else:
            if t - sk_t > r.skeleton_age:
                prob |= _P_SKELETON_STALE
            if self._mirrored:
                prob |= _P_MIRRORED
            rows = None
            if (
                self._wrist_lost and self._elbow_ok and glove_t is not None
                and self._wrist_seen_t is not None
                and sk_t - self._wrist_seen_t <= r.keepalive
                and t - glove_t <= r.glove_age
                and self._alignment is not None
            ):
                rows = self._alignment.rotation_rows()
            if rows is not None:
                # Forearm keep-alive (fusion.reconstruct_wrist): depends on the glove
                # sample, so not cached.
                p = list(self._joints)
                d = self._wrist.forearm_distal_world(self._qf)
                e = sc.joint(p, sc.ELBOW)
                b = self._b
                k = 3 * sc.WRIST
                p[k: k + 3] = [e[i] + b * (rows[i][0] * d[0] + rows[i][1] * d[1]
                                           + rows[i][2] * d[2]) for i in range(3)]
                ang, sag, err_u, _ = self._arm_angles(p)
                angles = MappingProxyType(dict(zip(sc.ARM_ANGLE_FIELDS, ang, strict=True)))
                wrist_from_imu = True
            else:
                cached = self._arm
                if cached is None:
                    ang, sag, err_u, err_l = self._arm_angles(list(self._joints))
                    # Read-only and shared by every frame of this skeleton.
                    angles = MappingProxyType(dict(zip(sc.ARM_ANGLE_FIELDS, ang, strict=True)))
                    self._arm = cached = (ang, sag, err_u, err_l, angles)
                else:
                    ang, sag, err_u, err_l, angles = cached
                arm_inputs = cached
        if glove_t is None:
            prob |= _P_NO_GLOVE
            wf = wd = wt = _NAN
        else:
            if t - glove_t > r.glove_age:
                prob |= _P_GLOVE_STALE
            wf, wd, wt = self._wrist_angles
        # Score only when an input of the score changed: between two skeleton frames,
        # the glove samples mostly move the wrist within one RULA band.
        last = self._last_score
        key = _wrist_key(wf, wd, wt, r, prob)
        if (last is not None and arm_inputs is not None and last[0] is arm_inputs
                and last[1] == prob and last[2] == key and self.reuse_scores):
            scores, problems = last[3], last[4]
        else:
            scores, problems = _score_frame(
                ang, sag, wf, wd, wt, r, prob,
                err_u if err_u == err_u else 0.0,  # nan_to_num
                err_l if err_l == err_l else 0.0,
            )
            self._last_score = (arm_inputs, prob, key, scores, problems)
        problem = _PROBLEMS.get(problems)  # _problem's cache, read here: one call less
        if problem is None:
            problem = _problem(problems)
        frame = _new_frame(
            t, self.arm, sk_t, glove_t, angles,
            _new_wrist(wf, wd, wt) if glove_t is not None
            else _NO_GLOVE_WRIST,  # the arm without the glove: every frame
            scores, problem, wrist_from_imu, err_u, err_l,
            self._qf if glove_t is not None else None,
        )
        self.latest = frame
        return frame


# --------------------------------------------------------------------------- recordings


@dataclass(frozen=True)
class RecordingScores:
    """A whole recording scored at the output instants ``t`` (N,)."""

    t: FloatArray
    arm: Arm
    angles: SkeletonAngles
    wrist: WristAngles
    scores: RulaArrays
    problems: IntArray
    wrist_from_imu: BoolArray
    skeleton_age: FloatArray
    glove_age: FloatArray
    upper_arm_length_error: FloatArray
    lower_arm_length_error: FloatArray

    @property
    def valid(self) -> BoolArray:
        return (self.problems & BLOCKING.value) == 0

    @property
    def scored(self) -> BoolArray:
        """Frames whose camera steps are scored (table A at least as a range)."""
        return (self.problems & CAMERA_BLOCKING.value) == 0

    def __len__(self) -> int:
        return int(self.t.shape[0])


def score_recording(
    skeleton: Skeleton,
    glove_t: npt.ArrayLike,
    q_hand: npt.ArrayLike,
    q_forearm: npt.ArrayLike,
    calibration: PersonCalibration,
    config: ScoringConfig | None = None,
    *,
    at: Literal["glove", "skeleton"] = "glove",
    align: Literal["hold", "interpolate"] = "hold",
    smoothing: OneEuroConfig | None = DEFAULT_SMOOTHING,
) -> RecordingScores:
    """Score a recording: skeleton (N, J, 3) with timestamps (N,), glove samples (M,).

    ``at`` picks the output instants (each glove sample, or each skeleton frame).  With
    ``align="hold"`` each instant uses the latest sample of each stream at or before it,
    which reproduces :class:`StreamScorer` frame for frame (the forearm keep-alive's
    heading is estimated over the whole recording here, so frames rebuilt from the IMU
    may differ slightly).  ``"interpolate"`` interpolates joints linearly between the
    two skeleton frames around an instant.
    """
    c = config or ScoringConfig()
    arm = calibration.arm
    model = calibration.wrist_model()
    if len(skeleton.batch_shape) != 1:
        raise ValueError(f"skeleton must have shape (N, J, 3), got {skeleton.positions.shape}")
    ts = np.asarray(skeleton.timestamp, dtype=np.float64)
    if ts.shape != skeleton.batch_shape:
        raise ValueError("skeleton.timestamp must have one time per frame")
    tg = np.asarray(glove_t, dtype=np.float64)
    qh = quat.as_quaternions(q_hand, "q_hand")
    qf = quat.as_quaternions(q_forearm, "q_forearm")
    if tg.ndim != 1 or qh.shape != tg.shape + (4,) or qf.shape != tg.shape + (4,):
        raise ValueError("glove_t (M,), q_hand (M, 4), q_forearm (M, 4) do not match")
    pos = skeleton.positions
    if smoothing is not None:
        pos = one_euro_series(ts, pos, smoothing)
    t_out = tg if at == "glove" else ts
    i_s, age_s = latest_index(ts, t_out)
    i_g, age_g = latest_index(tg, t_out)
    have_s, have_g = i_s >= 0, i_g >= 0
    p = pos[np.maximum(i_s, 0)]
    if align == "interpolate":
        nxt = np.minimum(i_s + 1, len(ts) - 1)
        span = ts[nxt] - ts[np.maximum(i_s, 0)]
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(span > 0, (t_out - ts[np.maximum(i_s, 0)]) / span, 0.0)
        w = np.clip(np.where(have_s, w, 0.0), 0.0, 1.0)[:, None, None]
        interp = (1 - w) * p + w * pos[nxt]
        p = np.where(np.isfinite(interp), interp, p)
        age_s = np.where(have_s & (w[:, 0, 0] > 0), 0.0, age_s)
    p = np.where(have_s[:, None, None], p, np.nan)
    sk = Skeleton(p, timestamp=t_out, up=skeleton.up, camera=skeleton.camera,
                  source=skeleton.source)

    prob = np.zeros(t_out.shape, dtype=np.int64)
    prob |= np.where(have_s, 0, Problem.NO_SKELETON.value)
    prob |= np.where(have_g, 0, Problem.NO_GLOVE.value)
    prob |= np.where(have_s & (age_s > c.max_skeleton_age_s), Problem.SKELETON_STALE.value, 0)
    prob |= np.where(have_g & (age_g > c.max_glove_age_s), Problem.GLOVE_STALE.value, 0)
    if skeleton.mirrored:
        prob |= Problem.MIRRORED.value
    if not tg.size:  # skeleton only: identity quaternions, masked by NO_GLOVE below
        qh = qf = np.array([[1.0, 0.0, 0.0, 0.0]])
    qh_o, qf_o = qh[np.maximum(i_g, 0)], qf[np.maximum(i_g, 0)]
    # Segment lengths per skeleton frame (learnt in order, as the stream does), per instant.
    learner = _learner(calibration, c)
    n_sk = ts.shape[0]
    a_sk = np.full(n_sk, float(calibration.upper_arm_length))
    b_sk = np.full(n_sk, float(calibration.lower_arm_length))
    if learner is not None and n_sk:
        js, je, jw = (JOINT_INDEX[f"{arm}_{j}"] for j in ("shoulder", "elbow", "wrist"))
        m_u = np.linalg.norm(pos[:, je] - pos[:, js], axis=-1).tolist()
        m_l = np.linalg.norm(pos[:, jw] - pos[:, je], axis=-1).tolist()
        for k in range(n_sk):
            a_sk[k], b_sk[k] = learner.update(m_u[k], m_l[k])
    a_o, b_o = a_sk[np.maximum(i_s, 0)], b_sk[np.maximum(i_s, 0)]

    # Forearm keep-alive: heading learnt from every frame where both see the forearm.
    wrist_ok = np.all(np.isfinite(sk.joint(f"{arm}_wrist")), axis=-1)
    elbow_ok = np.all(np.isfinite(sk.joint(f"{arm}_elbow")), axis=-1)
    seen_t = np.where(wrist_ok, ts[np.maximum(i_s, 0)], -np.inf)
    last_seen = np.maximum.accumulate(seen_t) if seen_t.size else seen_t
    skel_time = np.where(have_s, ts[np.maximum(i_s, 0)], np.nan)
    alive = (~wrist_ok & elbow_ok & have_g & (age_g <= c.max_glove_age_s)
             & (skel_time - last_seen <= c.forearm_keepalive_s))
    from_imu = np.zeros(t_out.shape, dtype=bool)
    if np.any(alive):
        align_ = HeadingAlignment(camera_up=skeleton.up)
        both = wrist_ok & have_g & (age_g <= c.max_glove_age_s)
        if np.any(both):
            align_.set_from_many(forearm_directions(sk[np.flatnonzero(both)], arm),
                                 model.forearm_distal_world(qf_o[both]))
        rot = align_.rotation
        if rot is not None:
            sk = reconstruct_wrist(sk, arm, model, qf_o, rot, b_o[:, None], alive)
            from_imu = alive
    sk, report = enforce_bone_lengths(sk, arm, {"upper_arm": a_o, "lower_arm": b_o})
    err_l = np.where(from_imu, 0.0, report.lower_arm)

    ang = skeleton_angles(sk, arm).with_offsets_removed(calibration.angle_offsets)
    wr = model.angles(qh_o, qf_o)
    wr = WristAngles(*(np.where(have_g, x, np.nan) for x in (wr.flexion, wr.deviation, wr.twist)))
    scores, problems = score_posture(
        ang, wr, c, problems=prob,
        upper_arm_length_error=np.nan_to_num(report.upper_arm),
        lower_arm_length_error=np.nan_to_num(err_l),
    )
    return RecordingScores(
        t=t_out, arm=arm, angles=ang, wrist=wr, scores=scores, problems=problems,
        wrist_from_imu=from_imu, skeleton_age=age_s, glove_age=age_g,
        upper_arm_length_error=report.upper_arm, lower_arm_length_error=err_l,
    )


__all__ = [
    "BLOCKING",
    "ArmFrame",
    "PlausibleRange",
    "Problem",
    "RecordingScores",
    "ReferenceStreamScorer",
    "RulaArrays",
    "RulaScores",
    "ScoringConfig",
    "StreamScorer",
    "describe",
    "score_posture",
    "score_recording",
]
