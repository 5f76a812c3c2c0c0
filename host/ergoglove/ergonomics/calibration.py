"""Per-person calibration: the procedure, the result, and its JSON file.

Procedure (one working arm):
1. "reference": the paper's calibration posture - upper arm hanging (0 deg), elbow at
   90 deg, no coronal or transversal deviation, palm parallel to the sagittal plane
   (thumb up), wrist straight, standing upright.  Collected: skeleton and glove.
   Stored: the angle offsets (measured mean - reference value), segment lengths a, b,
   and the wrist reference ``forearm^-1 * hand``.
2. "hanging": the arm hanging relaxed by the side, elbow straight, palm towards the
   thigh.  Collected: skeleton (checked only) and glove.  With the forearm IMU's "up"
   from stage 1 this fixes the IMU's axes on the forearm (see ``wrist.py``); the paper
   has no such stage.

Each stage collects a window; ``finish_stage()`` accepts it or rejects it with a reason
(too short, joints missing, posture off, unsteady, implausible lengths, mirrored) and
clears it so the person can try again.

File format (JSON, one file per person and arm, ``<person>-<arm>.json``)::

    {"format": "ergoglove-calibration", "version": 1,
     "person": "p01", "arm": "right", "created": "2025-01-01T12:00:00+00:00",
     "source": "openni",
     "segment_lengths_m": {"upper_arm": 0.31, "lower_arm": 0.27},
     "angle_offsets_deg": {"upper_arm_flexion": 3.2, "elbow_flexion": -4.0, ...},
     "wrist": {"reference_wxyz": [w, x, y, z], "forearm_mounting_wxyz": [w, x, y, z]}}

Angles are corrected as ``angle - offset``.  Loading validates every field and raises
:class:`CalibrationFileError` naming the file and the field.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt

from . import quat
from .angles import ANGLE_NAMES, CALIBRATION_REFERENCE, SkeletonAngles, skeleton_angles
from .bodyframe import trunk_axes
from .skeleton import Arm, Skeleton, arm_sign
from .wrist import WristCalibrationError, WristModel, forearm_mounting, relative_orientation

FloatArray = npt.NDArray[np.float64]

FILE_FORMAT = "ergoglove-calibration"
FILE_VERSION = 1
_PERSON_RE = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")

# Adult segment lengths (shoulder-elbow, elbow-wrist joint centres), generous bounds:
# outside them the camera is tracking something else.
UPPER_ARM_RANGE_M = (0.18, 0.45)
LOWER_ARM_RANGE_M = (0.15, 0.40)
MAX_OFFSET_DEG = 45.0


class CalibrationRejected(ValueError):
    """A calibration window was not accepted; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class CalibrationFileError(ValueError):
    """A calibration file is missing, unreadable or invalid."""


@dataclass(frozen=True)
class CalibrationConfig:
    min_duration_s: float = 2.0
    min_skeleton_frames: int = 20
    min_glove_samples: int = 50
    min_valid_fraction: float = 0.9
    posture_tolerance_deg: float = 20.0
    max_joint_std_m: float = 0.025
    max_angle_std_deg: float = 4.0
    max_orientation_spread_deg: float = 4.0
    hanging_max_elevation_deg: float = 20.0
    hanging_max_elbow_deg: float = 25.0


@dataclass(frozen=True)
class PersonCalibration:
    """The stored calibration of one person's working arm."""

    person: str
    arm: Arm
    upper_arm_length: float
    lower_arm_length: float
    angle_offsets: Mapping[str, float]
    wrist_reference: tuple[float, float, float, float]
    forearm_mounting: tuple[float, float, float, float]
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat())
    source: str = "unknown"

    def __post_init__(self) -> None:
        _validate_fields(self._as_dict_unchecked(), where="PersonCalibration")
        object.__setattr__(self, "angle_offsets", MappingProxyType(dict(self.angle_offsets)))

    @property
    def segment_lengths(self) -> dict[str, float]:
        return {"upper_arm": self.upper_arm_length, "lower_arm": self.lower_arm_length}

    def wrist_model(self) -> WristModel:
        return WristModel(
            reference=np.array(self.wrist_reference),
            forearm_mounting=np.array(self.forearm_mounting),
            arm=self.arm,
        )

    def _as_dict_unchecked(self) -> dict[str, Any]:
        return {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "person": self.person,
            "arm": self.arm,
            "created": self.created,
            "source": self.source,
            "segment_lengths_m": {
                "upper_arm": self.upper_arm_length,
                "lower_arm": self.lower_arm_length,
            },
            "angle_offsets_deg": dict(self.angle_offsets),
            "wrist": {
                "reference_wxyz": list(self.wrist_reference),
                "forearm_mounting_wxyz": list(self.forearm_mounting),
            },
        }

    def to_json_dict(self) -> dict[str, Any]:
        return self._as_dict_unchecked()

    @classmethod
    def from_json_dict(cls, d: Any, *, where: str = "calibration") -> PersonCalibration:
        _validate_fields(d, where=where)
        lengths = d["segment_lengths_m"]
        w = d["wrist"]
        return cls(
            person=d["person"],
            arm=d["arm"],
            upper_arm_length=float(lengths["upper_arm"]),
            lower_arm_length=float(lengths["lower_arm"]),
            angle_offsets={k: float(v) for k, v in d["angle_offsets_deg"].items()},
            wrist_reference=_quat_tuple(w["reference_wxyz"]),
            forearm_mounting=_quat_tuple(w["forearm_mounting_wxyz"]),
            created=d["created"],
            source=d["source"],
        )

    def save(self, path: str | Path) -> Path:
        """Write to ``path`` (a file, or a directory to hold ``<person>-<arm>.json``)."""
        p = Path(path)
        if p.is_dir():
            p = calibration_path(p, self.person, self.arm)
        tmp = p.with_suffix(p.suffix + ".tmp")
        tmp.write_text(json.dumps(self.to_json_dict(), indent=2, sort_keys=True) + "\n")
        tmp.replace(p)  # atomic: a crash never leaves half a calibration behind
        return p

    @classmethod
    def load(cls, path: str | Path) -> PersonCalibration:
        p = Path(path)
        try:
            text = p.read_text()
        except OSError as e:
            raise CalibrationFileError(f"{p}: cannot read calibration file ({e})") from e
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise CalibrationFileError(f"{p}: not valid JSON ({e})") from e
        return cls.from_json_dict(d, where=str(p))


def calibration_path(directory: str | Path, person: str, arm: Arm) -> Path:
    if not _PERSON_RE.match(person):
        raise ValueError(f"person id {person!r} must match {_PERSON_RE.pattern}")
    arm_sign(arm)
    return Path(directory) / f"{person}-{arm}.json"


def _quat_tuple(v: Any) -> tuple[float, float, float, float]:
    q = quat.as_quaternions(np.asarray(v, dtype=np.float64))
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def _validate_fields(d: Any, *, where: str) -> None:
    def bad(field_name: str, why: str) -> CalibrationFileError:
        return CalibrationFileError(f"{where}: field {field_name!r} {why}")

    def number(v: Any, name: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise bad(name, f"must be a finite number, got {v!r}")
        return float(v)

    if not isinstance(d, dict):
        raise CalibrationFileError(f"{where}: top level must be a JSON object")
    required = ("format", "version", "person", "arm", "created", "source",
                "segment_lengths_m", "angle_offsets_deg", "wrist")
    for k in required:
        if k not in d:
            raise bad(k, "is missing")
    if d["format"] != FILE_FORMAT:
        raise bad("format", f"must be {FILE_FORMAT!r}, got {d['format']!r}")
    if d["version"] != FILE_VERSION:
        raise bad("version", f"must be {FILE_VERSION}, got {d['version']!r}")
    if not isinstance(d["person"], str) or not _PERSON_RE.match(d["person"]):
        raise bad("person", f"must match {_PERSON_RE.pattern}, got {d['person']!r}")
    if d["arm"] not in ("right", "left"):
        raise bad("arm", f"must be 'right' or 'left', got {d['arm']!r}")
    for k in ("created", "source"):
        if not isinstance(d[k], str):
            raise bad(k, "must be a string")
    lengths = d["segment_lengths_m"]
    if not isinstance(lengths, dict) or set(lengths) != {"upper_arm", "lower_arm"}:
        raise bad("segment_lengths_m", "must be {'upper_arm': a, 'lower_arm': b}")
    for name, (lo, hi) in (("upper_arm", UPPER_ARM_RANGE_M), ("lower_arm", LOWER_ARM_RANGE_M)):
        v = number(lengths[name], f"segment_lengths_m.{name}")
        if not lo <= v <= hi:
            raise bad(f"segment_lengths_m.{name}", f"= {v} m is outside {lo}..{hi} m")
    offsets = d["angle_offsets_deg"]
    if not isinstance(offsets, dict):
        raise bad("angle_offsets_deg", "must be an object")
    for k, v in offsets.items():
        if k not in ANGLE_NAMES:
            raise bad(f"angle_offsets_deg.{k}", f"is not an angle name ({', '.join(ANGLE_NAMES)})")
        if abs(number(v, f"angle_offsets_deg.{k}")) > MAX_OFFSET_DEG:
            raise bad(f"angle_offsets_deg.{k}", f"= {v} exceeds +-{MAX_OFFSET_DEG} deg")
    w = d["wrist"]
    if not isinstance(w, dict) or set(w) != {"reference_wxyz", "forearm_mounting_wxyz"}:
        raise bad("wrist", "must be {'reference_wxyz': [...], 'forearm_mounting_wxyz': [...]}")
    for k in ("reference_wxyz", "forearm_mounting_wxyz"):
        v = w[k]
        if not isinstance(v, (list, tuple)) or len(v) != 4:
            raise bad(f"wrist.{k}", "must be a list of 4 numbers (w, x, y, z)")
        for i, c in enumerate(v):
            number(c, f"wrist.{k}[{i}]")
        try:
            quat.as_quaternions(np.asarray(v, dtype=np.float64))
        except ValueError as e:
            raise bad(f"wrist.{k}", str(e)) from e


# --------------------------------------------------------------------------- procedure


@dataclass(frozen=True)
class StageResult:
    stage: str
    accepted: bool
    reason: str
    summary: Mapping[str, float]


@dataclass
class _Window:
    skeletons: list[Skeleton] = field(default_factory=list)
    glove_t: list[float] = field(default_factory=list)
    q_hand: list[FloatArray] = field(default_factory=list)
    q_forearm: list[FloatArray] = field(default_factory=list)


def _spread_deg(q: FloatArray) -> tuple[FloatArray, float]:
    m = quat.mean(q)
    return m, float(np.degrees(np.max(quat.angle_between(q, m[None, :]))))


class CalibrationProcedure:
    """Collect, check and compute a :class:`PersonCalibration`.

    Usage: for each stage in ``STAGES``: ``add_skeleton``/``add_glove`` while the person
    holds the posture, then ``finish_stage()``; repeat a stage until accepted.  Then
    ``result()``.
    """

    STAGES: tuple[str, ...] = ("reference", "hanging")

    def __init__(
        self, person: str, arm: Arm, config: CalibrationConfig | None = None
    ) -> None:
        calibration_path(".", person, arm)  # validates the id and the arm
        self.person = person
        self.arm = arm
        self.config = config or CalibrationConfig()
        self._stage_index = 0
        self._window = _Window()
        self._ref: dict[str, Any] = {}
        self._result: PersonCalibration | None = None

    @property
    def stage(self) -> str | None:
        """Current stage name, or None when complete."""
        return self.STAGES[self._stage_index] if self._stage_index < len(self.STAGES) else None

    def add_skeleton(self, skeleton: Skeleton) -> None:
        if self.stage is None:
            raise RuntimeError("calibration is complete")
        if skeleton.batch_shape:
            raise ValueError("add one skeleton frame at a time")
        self._window.skeletons.append(skeleton)

    def add_glove(self, t: float, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike) -> None:
        if self.stage is None:
            raise RuntimeError("calibration is complete")
        self._window.glove_t.append(float(t))
        self._window.q_hand.append(quat.as_quaternions(q_hand, "q_hand"))
        self._window.q_forearm.append(quat.as_quaternions(q_forearm, "q_forearm"))

    def finish_stage(self) -> StageResult:
        stage = self.stage
        if stage is None:
            raise RuntimeError("calibration is complete")
        window, self._window = self._window, _Window()
        try:
            summary = self._check(stage, window)
        except CalibrationRejected as e:
            return StageResult(stage, False, e.reason, {})
        self._stage_index += 1
        return StageResult(stage, True, "accepted", summary)

    def result(self) -> PersonCalibration:
        if self._result is None:
            raise RuntimeError(f"calibration incomplete: stage {self.stage!r} not accepted")
        return self._result

    # ---------------------------------------------------------------- checks

    def _common(self, window: _Window) -> tuple[Skeleton, FloatArray, FloatArray]:
        c = self.config
        if len(window.skeletons) < c.min_skeleton_frames:
            raise CalibrationRejected(
                f"too few skeleton frames ({len(window.skeletons)} < {c.min_skeleton_frames})"
            )
        if len(window.glove_t) < c.min_glove_samples:
            raise CalibrationRejected(
                f"too few glove samples ({len(window.glove_t)} < {c.min_glove_samples})"
            )
        ts = np.array([float(s.timestamp) for s in window.skeletons])
        tg = np.array(window.glove_t)
        for name, t in (("skeleton", ts), ("glove", tg)):
            if np.any(np.diff(t) <= 0):
                raise CalibrationRejected(f"{name} timestamps do not increase")
            if t[-1] - t[0] < c.min_duration_s:
                raise CalibrationRejected(
                    f"{name} window lasts {t[-1] - t[0]:.2f} s < {c.min_duration_s} s"
                )
        if any(s.mirrored for s in window.skeletons):
            raise CalibrationRejected("skeleton is mirrored (left/right labels swapped)")
        first = window.skeletons[0]
        batch = Skeleton(
            np.stack([s.positions for s in window.skeletons]),
            timestamp=ts, up=first.up, camera=first.camera, source=first.source,
        )
        return batch, np.stack(window.q_hand), np.stack(window.q_forearm)

    def _check(self, stage: str, window: _Window) -> dict[str, float]:
        c = self.config
        batch, qh, qf = self._common(window)
        ang = skeleton_angles(batch, self.arm)
        arm_ok = np.isfinite(ang.upper_arm_flexion) & np.isfinite(ang.elbow_flexion)
        if np.mean(arm_ok) < c.min_valid_fraction:
            raise CalibrationRejected(
                f"arm joints missing in {100 * (1 - np.mean(arm_ok)):.0f}% of frames"
            )
        sel = batch[np.flatnonzero(arm_ok)]
        ang = skeleton_angles(sel, self.arm)
        joints = [f"{self.arm}_{j}" for j in ("shoulder", "elbow", "wrist")] + ["neck", "torso"]
        std = max(float(np.max(np.std(sel.joint(j), axis=0))) for j in joints)
        if std > c.max_joint_std_m:
            raise CalibrationRejected(f"unsteady: joints move by {100 * std:.1f} cm (std)")
        q_f_mean, f_spread = _spread_deg(qf)
        if f_spread > c.max_orientation_spread_deg:
            raise CalibrationRejected(f"unsteady: forearm IMU turned by {f_spread:.1f} deg")
        if stage == "reference":
            return self._check_reference(ang, sel, qh, qf, q_f_mean)
        return self._check_hanging(ang, q_f_mean)

    def _check_reference(
        self,
        ang: SkeletonAngles,
        sel: Skeleton,
        qh: FloatArray,
        qf: FloatArray,
        q_f_mean: FloatArray,
    ) -> dict[str, float]:
        c = self.config
        means = {n: float(np.nanmean(getattr(ang, n))) for n in ANGLE_NAMES
                 if np.any(np.isfinite(getattr(ang, n)))}
        for n in ("upper_arm_flexion", "elbow_flexion"):
            sd = float(np.nanstd(getattr(ang, n)))
            if sd > c.max_angle_std_deg:
                raise CalibrationRejected(f"unsteady: {n} varies by {sd:.1f} deg (std)")
        # The forearm points forward in this posture; backwards means swapped labels.
        y = trunk_axes(sel)[..., 1, :]
        fwd = np.sum(y * (sel.joint(f"{self.arm}_wrist") - sel.joint(f"{self.arm}_elbow")), -1)
        if np.median(fwd) < 0:
            raise CalibrationRejected(
                "the forearm points backwards in the body frame: left/right labels are "
                "probably mirrored"
            )
        for n in ("upper_arm_flexion", "upper_arm_abduction", "elbow_flexion",
                  "forearm_lateral"):
            off = means[n] - CALIBRATION_REFERENCE[n]
            if abs(off) > c.posture_tolerance_deg:
                raise CalibrationRejected(
                    f"posture off: {n} = {means[n]:.1f} deg, expected "
                    f"{CALIBRATION_REFERENCE[n]:.0f} +- {c.posture_tolerance_deg:.0f}"
                )
        a = float(np.median(ang.upper_arm_length))
        b = float(np.median(ang.lower_arm_length))
        for name, v, (lo, hi) in (("upper arm", a, UPPER_ARM_RANGE_M),
                                  ("lower arm", b, LOWER_ARM_RANGE_M)):
            if not lo <= v <= hi:
                raise CalibrationRejected(f"{name} length {v:.3f} m outside {lo}..{hi} m")
        rel = relative_orientation(qh, qf)
        ref, spread = _spread_deg(rel)
        if spread > c.max_orientation_spread_deg:
            raise CalibrationRejected(f"unsteady: wrist moved by {spread:.1f} deg")
        offsets = {n: means[n] - CALIBRATION_REFERENCE[n] for n in means}
        big = {n: v for n, v in offsets.items() if abs(v) > MAX_OFFSET_DEG}
        if big:
            raise CalibrationRejected(f"posture off: offsets beyond 45 deg: {big}")
        self._ref = {"offsets": offsets, "a": a, "b": b, "reference": ref,
                     "q_forearm": q_f_mean, "source": sel.source}
        return {"upper_arm_length": a, "lower_arm_length": b, "wrist_spread_deg": spread}

    def _check_hanging(self, ang: SkeletonAngles, q_f_mean: FloatArray) -> dict[str, float]:
        c = self.config
        elev = float(np.nanmedian(ang.upper_arm_elevation))
        elbow = float(np.nanmedian(ang.elbow_flexion))
        if elev > c.hanging_max_elevation_deg:
            raise CalibrationRejected(f"posture off: upper arm raised {elev:.0f} deg, not hanging")
        if elbow > c.hanging_max_elbow_deg:
            raise CalibrationRejected(f"posture off: elbow bent {elbow:.0f} deg, not straight")
        try:
            mounting = forearm_mounting(self._ref["q_forearm"], q_f_mean, self.arm)
        except WristCalibrationError as e:
            raise CalibrationRejected(str(e)) from e
        r = self._ref
        self._result = PersonCalibration(
            person=self.person,
            arm=self.arm,
            upper_arm_length=r["a"],
            lower_arm_length=r["b"],
            angle_offsets=r["offsets"],
            wrist_reference=_quat_tuple(r["reference"]),
            forearm_mounting=_quat_tuple(mounting),
            source=r["source"],
        )
        return {"upper_arm_elevation": elev, "elbow_flexion": elbow}
