"""What the plots and the report show, loaded from a recording or an experiment JSON.

A recording is read in one streaming pass; per scored step only a few numbers are kept
(time, arm score, validity, the six cause angles), as compact arrays.
"""

from __future__ import annotations

import json
import math
from array import array
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..assistant.causes import PRIORITY, Cause, CauseAngles, CauseThresholds, active_causes
from ..pipeline import dataclass_from_json
from ..recording.reader import Recording, RecordingError
from ..recording.schema import T_ANGLES, T_DECISIONS, T_RAW, T_RULA, T_SAMPLES, T_SKELETON

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

# A step holds its score until the next step, but never across a hole in the data.
MAX_STEP_S = 0.25
CAUSE_LABELS = {
    Cause.UPPER_ARM_SAGITTAL: "upper arm sagittal",
    Cause.UPPER_ARM_CORONAL: "upper arm coronal",
    Cause.LOWER_ARM_SAGITTAL: "lower arm sagittal",
    Cause.LOWER_ARM_TRANSVERSAL: "lower arm transversal",
    Cause.WRIST_TRANSVERSAL: "wrist transversal",
    Cause.WRIST_SAGITTAL: "wrist sagittal",
}


class ReportInputError(Exception):
    """The input is neither a readable recording nor an experiment result."""


def action_level_of_score(score: IntArray) -> IntArray:
    """Action-level band of the arm/wrist score (1-2 -> 1, 3-4 -> 2, 5-6 -> 3, 7+ -> 4;
    0 where not scored), as on the robot's screen."""
    s = np.asarray(score)
    return np.select([s <= 0, s <= 2, s <= 4, s <= 6], [0, 1, 2, 3], 4).astype(np.int64)


@dataclass
class Decisions:
    t: list[float] = field(default_factory=list)
    cause: list[str] = field(default_factory=list)


@dataclass
class RecordingData:
    path: Path
    t: FloatArray  # scored steps
    arm_score: IntArray
    valid: npt.NDArray[np.bool_]
    cause: IntArray  # highest-priority active cause while out of the window (0: none)
    decisions: Decisions
    counts: dict[str, int]
    samples: int
    gaps: int
    first_t: float
    last_t: float
    complete: bool
    damage: str | None
    session: Mapping[str, Any]
    threshold: int
    # Camera-only steps (issue 12): scored from the skeleton with the wrist unknown, table
    # A as best (arm_score) .. worst (arm_score_max).
    camera_only: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    arm_score_max: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def t0(self) -> float:
        return self.first_t

    @property
    def duration_s(self) -> float:
        return max(0.0, self.last_t - self.first_t)

    def step_durations(self) -> FloatArray:
        if self.t.size == 0:
            return np.zeros(0)
        # Glove and skeleton steps interleave in processing order, not quite in time
        # order: hold each until the next one in time.
        order = np.argsort(self.t, kind="stable")
        ts = self.t[order]
        dt = np.empty_like(ts)
        dt[order] = np.clip(np.diff(ts, append=ts[-1]), 0.0, MAX_STEP_S)
        return dt

    def time_per_level(self) -> dict[int, float]:
        """Seconds in each action level (0 = not scored)."""
        lv = action_level_of_score(np.where(self.valid, self.arm_score, 0))
        dt = self.step_durations()
        return {k: float(dt[lv == k].sum()) for k in (1, 2, 3, 4, 0)}

    def decisions_per_cause(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for c in self.decisions.cause:
            out[c] = out.get(c, 0) + 1
        return out

    def score_stats(self) -> dict[str, float]:
        v = self.arm_score[self.valid]
        if v.size == 0:
            return {"mean": math.nan, "max": math.nan, "valid_fraction": 0.0}
        dt = self.step_durations()[self.valid]
        mean = float(np.average(v, weights=dt)) if dt.sum() > 0 else float(v.mean())
        return {"mean": mean, "max": float(v.max()),
                "valid_fraction": float(self.valid.mean())}

    def camera_only_stats(self) -> dict[str, float]:
        """The fraction of steps scored from the camera alone, and the mean of table A's
        best and worst case over them (NaN when there are none)."""
        c = self.camera_only
        if c.size == 0 or not c.any():
            return {"fraction": 0.0, "best_mean": math.nan, "worst_mean": math.nan}
        return {"fraction": float(c.mean()), "best_mean": float(self.arm_score[c].mean()),
                "worst_mean": float(self.arm_score_max[c].mean())}


ProgressFn = Callable[[int, int], None]


def load_recording(path: str | Path, progress: ProgressFn | None = None) -> RecordingData:
    rec = Recording(path)
    session = rec.session or {}
    cfg = (session.get("config") or {}).get("assistant") or {}
    try:
        window = dataclass_from_json(CauseThresholds, cfg.get("window", {}), "window")
        threshold = int(cfg.get("threshold", 2))
    except (ValueError, TypeError):
        window, threshold = CauseThresholds(), 2
    t, score, valid = array("d"), array("q"), array("b")
    cam_only, score_max = array("b"), array("q")
    ang = [array("d") for _ in range(6)]
    dec = Decisions()
    counts: dict[str, int] = {}
    samples = gaps = 0
    first_t = last_t = math.nan
    for n, m in enumerate(rec.messages(), 1):
        if progress is not None and n % 2000 == 0:
            progress(rec.position, rec.size)
        counts[m.topic] = counts.get(m.topic, 0) + 1
        d = m.data
        tt = d.get("t")
        if m.topic in (T_RAW, T_SKELETON) and isinstance(tt, int | float):
            if math.isnan(first_t):
                first_t = tt
            last_t = tt
        try:
            if m.topic == T_RULA:
                t.append(float(tt))  # type: ignore[arg-type]
                score.append(int(d["arm_score"]))
                valid.append(bool(d["valid"]))
                s = d.get("scores") or {}
                known = bool(s.get("wrist_known", True))
                cam_only.append(not d["valid"] and not known and int(d["arm_score"]) > 0)
                score_max.append(int(s.get("posture_a_max", d["arm_score"])))
            elif m.topic == T_ANGLES:
                a, w = d["angles"], d["wrist"]
                dev = w.get("deviation")
                vals = (a.get("upper_arm_flexion"), a.get("upper_arm_abduction"),
                        a.get("elbow_flexion"), a.get("forearm_lateral"), w.get("flexion"),
                        None if dev is None else -dev)
                for arr, v in zip(ang, vals, strict=True):
                    arr.append(math.nan if v is None else float(v))
            elif m.topic == T_DECISIONS:
                dec.t.append(float(tt))  # type: ignore[arg-type]
                dec.cause.append(str(d["cause"]))
            elif m.topic == T_SAMPLES:
                samples += 1
                gaps += int(d.get("gap", 0)) if samples > 1 else 0
        except (KeyError, TypeError, ValueError) as e:
            raise RecordingError(f"{path}: bad {m.topic} message #{m.sequence}: {e}") from None
    if not t and not counts:
        raise RecordingError(f"{path}: no messages")
    ta = np.frombuffer(t, dtype=np.float64).copy()
    sa = np.frombuffer(score, dtype=np.int64).copy()
    va = np.frombuffer(valid, dtype=np.int8).astype(bool)
    cause = np.zeros(ta.shape, dtype=np.int64)
    if len(ang[0]) == ta.size and ta.size:
        ca = CauseAngles(*(np.frombuffer(x, dtype=np.float64) for x in ang))
        act = active_causes(ca, window) & (va & (sa >= threshold))[:, None]
        for c in reversed(PRIORITY):  # the first in PRIORITY wins: write it last
            cause = np.where(act[:, int(c) - 1], int(c), cause)
    if math.isnan(first_t):
        first_t = float(ta[0]) if ta.size else 0.0
        last_t = float(ta[-1]) if ta.size else 0.0
    if progress is not None:
        progress(rec.size, rec.size)
    return RecordingData(Path(path), ta, sa, va, cause, dec, counts, samples, gaps,
                         float(first_t), float(last_t), rec.complete, rec.damage, session,
                         threshold, np.frombuffer(cam_only, dtype=np.int8).astype(bool),
                         np.frombuffer(score_max, dtype=np.int64).copy())


# --------------------------------------------------------------------------- experiment

MODES = ("human_only", "robot_assisted")
TARGETS = ("1", "2", "3", "4", "5", "6")


@dataclass
class ExperimentData:
    path: Path
    mean: dict[str, dict[str, float]]  # mode -> target -> mean arm score
    spread: dict[str, dict[str, float]]  # mode -> target -> std (when given)
    extra: dict[str, Any]

    def mode_mean(self, mode: str) -> float:
        v = [x for x in self.mean[mode].values() if math.isfinite(x)]
        return float(np.mean(v)) if v else math.nan


def _score_of(v: Any, where: str) -> tuple[float, float]:
    """A target's entry: a number, or an object with "mean" (and "std")."""
    if isinstance(v, Mapping):
        m, s = v.get("mean"), v.get("std", math.nan)
    else:
        m, s = v, math.nan
    if isinstance(m, bool) or not isinstance(m, int | float):
        raise ReportInputError(f"{where}: expected a mean RULA score, got {v!r:.60}")
    if isinstance(s, bool) or not isinstance(s, int | float):
        s = math.nan
    return float(m), float(s)


def load_experiment(path: str | Path, doc: Any = None) -> ExperimentData:
    p = Path(path)
    if doc is None:
        try:
            doc = json.loads(p.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise ReportInputError(f"{p}: not an experiment JSON ({e})") from None
    if not isinstance(doc, Mapping) or not all(k in doc for k in MODES):
        raise ReportInputError(f"{p}: an experiment JSON needs the keys {', '.join(MODES)}")
    mean: dict[str, dict[str, float]] = {}
    spread: dict[str, dict[str, float]] = {}
    for mode in MODES:
        per = doc[mode]
        if not isinstance(per, Mapping) or not per:
            raise ReportInputError(f"{p}: {mode} must map targets '1'..'6' to mean scores")
        mean[mode], spread[mode] = {}, {}
        for k in sorted(per, key=lambda s: (len(str(s)), str(s))):
            m, s = _score_of(per[k], f"{p}: {mode}.{k}")
            mean[mode][str(k)] = m
            spread[mode][str(k)] = s
    extra = {k: v for k, v in doc.items() if k not in MODES}
    return ExperimentData(p, mean, spread, extra)


def load_input(path: str | Path, progress: ProgressFn | None = None
               ) -> RecordingData | ExperimentData:
    """A recording (.mcap, by its magic) or an experiment JSON."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(8)
    except OSError as e:
        raise ReportInputError(f"{p}: cannot open ({e.strerror or e})") from None
    if head.startswith(b"\x89MCAP"):
        return load_recording(p, progress)
    if head.lstrip()[:1] in (b"{", b""):
        return load_experiment(p)
    raise ReportInputError(f"{p}: neither an MCAP recording nor an experiment JSON")
