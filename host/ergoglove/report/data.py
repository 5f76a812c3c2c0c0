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
from ..recording.schema import (
    T_ANGLES,
    T_DECISIONS,
    T_RAW,
    T_ROBOT,
    T_RULA,
    T_SAMPLES,
    T_SKELETON,
)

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
class DecisionRecord:
    """One decision and what the robot made of it (from /robot/commands)."""

    id: int
    t: float
    arm: str
    cause: str
    angles: dict[str, float | None]
    arm_score: int | None
    response: dict[str, Any]
    text: str
    command_t: float | None = None
    accepted: bool | None = None
    issues: list[str] = field(default_factory=list)
    end: str | None = None  # done | cancel
    end_t: float | None = None
    simulated: bool = False

    @property
    def answer_latency_s(self) -> float:
        """Decision (its frame's data time) to the robot's first answer: the command's
        result, or (no robot attached) its done/cancel."""
        first = self.command_t if self.command_t is not None else self.end_t
        return math.nan if first is None else first - self.t

    @property
    def completion_s(self) -> float:
        return math.nan if self.end_t is None else self.end_t - self.t


@dataclass
class Fault:
    t: float
    what: str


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
    grand: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))  # RULA final
    level: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))  # its action level
    arms: list[str] = field(default_factory=list)  # per step (the scored arm)
    records: list[DecisionRecord] = field(default_factory=list)
    faults: list[Fault] = field(default_factory=list)
    identify: dict[str, Any] | None = None
    session_end: Mapping[str, Any] | None = None
    targets: list[tuple[str, float, float]] = field(default_factory=list)  # name, start, end
    # Camera-only steps (issue 12): scored from the skeleton with the wrist unknown, table
    # A as best (arm_score) .. worst (arm_score_max).
    camera_only: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    arm_score_max: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    # ``--arm`` (issue 12): every step is the working arm's (``arms``: which, per step);
    # with ``--arm both`` also each arm's own table A / grand score per step
    # (``both_arms[arm]["arm_score"|"arm_score_max"|"grand"|"valid"]``).
    arm_choice: str | None = None
    both_arms: dict[str, dict[str, npt.NDArray[Any]]] = field(default_factory=dict)

    @property
    def t0(self) -> float:
        return self.first_t

    @property
    def duration_s(self) -> float:
        return max(0.0, self.last_t - self.first_t)

    def step_durations(self) -> FloatArray:
        """How long each step's score holds: until the next step of the same arm."""
        if self.t.size == 0:
            return np.zeros(0)
        if (len(self.arms) != self.t.size or len(set(self.arms)) < 2
                or self.arm_choice is not None):
            return _hold(self.t)
        dt = np.empty_like(self.t)
        for arm in set(self.arms):
            m = self._arm_mask(arm)
            dt[m] = _hold(self.t[m])
        return dt

    @property
    def working_arm(self) -> str | None:
        """The calibrated arm: what the one-arm numbers describe when both were scored
        (None with ``--arm``: every step is then the working arm's, whichever it was)."""
        if len(set(self.arms)) < 2 or self.arm_choice is not None:
            return None
        return str((self.session.get("calibration") or {}).get("arm", sorted(self.arms)[0]))

    def time_per_level(self) -> dict[int, float]:
        """Seconds in each action-level band of the arm/wrist score (0 = not scored), as
        on the robot's screen (of the working arm when both were scored)."""
        lv = action_level_of_score(np.where(self.valid, self.arm_score, 0))
        dt = self.step_durations()
        sel = self._arm_mask(None)
        return {k: float(dt[(lv == k) & sel].sum()) for k in (1, 2, 3, 4, 0)}

    def time_per_grand_level(self, arm: str | None = None) -> dict[int, float]:
        """Seconds in each RULA action level of the grand score (0 = not scored)."""
        lv = np.where(self.valid, self.level, 0) if self.level.size else np.zeros(0, np.int64)
        dt = self.step_durations()
        sel = self._arm_mask(arm)
        return {k: float(dt[(lv == k) & sel].sum()) for k in (1, 2, 3, 4, 0)}

    def _arm_mask(self, arm: str | None) -> npt.NDArray[np.bool_]:
        arm = arm if arm is not None else self.working_arm
        if arm is None or len(self.arms) != self.t.size:
            return np.ones(self.t.shape, bool)
        return np.array([a == arm for a in self.arms], bool)

    def scored_arms(self) -> list[str]:
        return sorted(set(self.arms)) if self.arms else []

    def grand_stats(self, arm: str | None = None) -> dict[str, float]:
        """Time-weighted mean, the most frequent (by time) and the max grand score."""
        ok = self.valid & (self.grand > 0) & self._arm_mask(arm) if self.grand.size else \
            np.zeros(0, bool)
        v = self.grand[ok] if self.grand.size else np.zeros(0, np.int64)
        if v.size == 0:
            return {"mean": math.nan, "max": math.nan, "mode": math.nan}
        dt = self.step_durations()[ok]
        mean = float(np.average(v, weights=dt)) if dt.sum() > 0 else float(v.mean())
        per = {int(k): float(dt[v == k].sum()) for k in np.unique(v)}
        return {"mean": mean, "max": float(v.max()), "mode": float(max(per, key=per.get))}  # type: ignore[arg-type]

    def decisions_per_cause(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for c in self.decisions.cause:
            out[c] = out.get(c, 0) + 1
        return out

    def score_stats(self) -> dict[str, float]:
        sel = self._arm_mask(None)
        ok = self.valid & sel
        v = self.arm_score[ok]
        if v.size == 0:
            return {"mean": math.nan, "max": math.nan, "valid_fraction": 0.0}
        dt = self.step_durations()[ok]
        mean = float(np.average(v, weights=dt)) if dt.sum() > 0 else float(v.mean())
        return {"mean": mean, "max": float(v.max()),
                "valid_fraction": float(self.valid[sel].mean())}

    def working_arm_time(self) -> dict[str, float]:
        """Seconds each arm was the working arm (``--arm`` recordings; else empty)."""
        if self.arm_choice is None or len(self.arms) != self.t.size:
            return {}
        dt = self.step_durations()
        a = np.array(self.arms)
        return {arm: float(dt[a == arm].sum()) for arm in ("right", "left")}

    def both_arm_stats(self, arm: str) -> dict[str, float]:
        """``--arm both``: one arm's own table A (mean of the scored steps, camera-only
        ones as best..worst) and grand score (mean, max) over the whole recording."""
        b = self.both_arms.get(arm)
        nan = math.nan
        if b is None or b["arm_score"].size == 0:
            return {"a_mean": nan, "a_max_mean": nan, "grand_mean": nan, "grand_max": nan}
        dt = self.step_durations()
        sc = b["arm_score"] > 0
        g = b["valid"] & (b["grand"] > 0)

        def mean(v: npt.NDArray[Any], m: npt.NDArray[np.bool_]) -> float:
            w = dt[m]
            return float(np.average(v[m], weights=w)) if w.sum() > 0 else nan
        return {"a_mean": mean(b["arm_score"], sc), "a_max_mean": mean(b["arm_score_max"], sc),
                "grand_mean": mean(b["grand"], g),
                "grand_max": float(b["grand"][g].max()) if g.any() else nan}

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
    grand, level = array("q"), array("q")
    arms: list[str] = []
    default_arm = str((session.get("calibration") or {}).get("arm", "right"))
    records: dict[int, DecisionRecord] = {}
    faults: list[Fault] = []
    ident = _IdentifyFinder()
    cam_only, score_max = array("b"), array("q")
    arm_choice = (session.get("config") or {}).get("arm")
    both: dict[str, dict[str, array[Any]]] = {
        arm: {"arm_score": array("q"), "arm_score_max": array("q"), "grand": array("q"),
              "valid": array("b")} for arm in ("right", "left")}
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
                sc = d.get("scores") or {}
                grand.append(int(sc.get("final") or 0))
                level.append(int(sc.get("action_level") or 0))
                arms.append(str(d.get("arm", default_arm)))
                known = bool(sc.get("wrist_known", True))
                cam_only.append(not d["valid"] and not known and int(d["arm_score"]) > 0)
                score_max.append(int(sc.get("posture_a_max", d["arm_score"])))
                for arm, r in (d.get("arms") or {}).items():
                    bs, rs = both[arm], r.get("scores") or {}
                    bs["arm_score"].append(int(r["arm_score"]))
                    bs["arm_score_max"].append(int(rs.get("posture_a_max", r["arm_score"])))
                    bs["grand"].append(int(rs.get("final") or 0))
                    bs["valid"].append(bool(r["valid"]))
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
                why = d.get("why") or {}
                records[int(d["id"])] = DecisionRecord(
                    id=int(d["id"]), t=float(tt), arm=str(d.get("arm", default_arm)),  # type: ignore[arg-type]
                    cause=str(d["cause"]), angles=dict(why.get("angles") or {}),
                    arm_score=why.get("arm_score"), response=dict(d.get("response") or {}),
                    text=str(why.get("text", "")))
            elif m.topic == T_ROBOT:
                _robot_event(records, d, faults)
            elif m.topic == T_SAMPLES:
                samples += 1
                g = int(d.get("gap", 0)) if samples > 1 else 0
                gaps += g
                if g:
                    faults.append(Fault(float(tt if tt is not None else d.get("host_time", 0)),
                                        f"{g} glove sample(s) lost"))
                for k in ("hand", "forearm"):
                    sd = d.get(k) or {}
                    if sd.get("valid") is False:
                        ident.invalid[k] = ident.invalid.get(k, 0) + 1
            elif m.topic == T_RAW:
                ev = d.get("event")
                if ev == "disconnect":
                    faults.append(Fault(float(tt), "glove link lost"))  # type: ignore[arg-type]
                elif ev == "connect" and counts[T_RAW] > 1:
                    faults.append(Fault(float(tt), "glove link (re)connected"))  # type: ignore[arg-type]
                elif ev == "data" and ident.identify is None and not session.get("identify"):
                    ident.feed(d.get("data", ""))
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
    faults.extend(_unscored_spans(ta, va))
    for k, n in ident.invalid.items():
        faults.append(Fault(float(ta[0]) if ta.size else 0.0,
                            f"{n} sample(s) with the {k} sensor not valid (not scored)"))
    if rec.damage:
        faults.append(Fault(float(last_t) if not math.isnan(last_t) else 0.0,
                            f"recording damaged: {rec.damage}"))
    faults.sort(key=lambda f: f.t)
    if math.isnan(first_t):
        first_t = float(ta[0]) if ta.size else 0.0
        last_t = float(ta[-1]) if ta.size else 0.0
    if progress is not None:
        progress(rec.size, rec.size)
    return RecordingData(Path(path), ta, sa, va, cause, dec, counts, samples, gaps,
                         float(first_t), float(last_t), rec.complete, rec.damage, session,
                         threshold, grand=np.frombuffer(grand, dtype=np.int64).copy(),
                         level=np.frombuffer(level, dtype=np.int64).copy(), arms=arms,
                         records=sorted(records.values(), key=lambda r: r.id),
                         faults=faults, identify=_identify_of(session, ident),
                         session_end=rec.session_end, targets=_target_slots(rec.session_end),
                         camera_only=np.frombuffer(cam_only, dtype=np.int8).astype(bool),
                         arm_score_max=np.frombuffer(score_max, dtype=np.int64).copy(),
                         arm_choice=None if arm_choice is None else str(arm_choice),
                         both_arms=_both_arrays(both, ta.size))


def _both_arrays(both: Mapping[str, Mapping[str, Any]], n: int
                 ) -> dict[str, dict[str, npt.NDArray[Any]]]:
    """The ``--arm both`` columns as arrays, only when every step has them."""
    out: dict[str, dict[str, npt.NDArray[Any]]] = {}
    for arm, cols in both.items():
        if n and len(cols["arm_score"]) == n:
            out[arm] = {k: (np.frombuffer(v, dtype=np.int8).astype(bool) if k == "valid"
                            else np.frombuffer(v, dtype=np.int64).copy())
                        for k, v in cols.items()}
    return out


def _hold(t: FloatArray) -> FloatArray:
    # Glove and skeleton steps interleave in processing order, not quite in time
    # order: hold each until the next one in time.
    order = np.argsort(t, kind="stable")
    ts = t[order]
    dt = np.empty_like(ts)
    dt[order] = np.clip(np.diff(ts, append=ts[-1]), 0.0, MAX_STEP_S)
    return dt


UNSCORED_REPORT_S = 0.5  # a stretch without a valid score this long is listed as a fault


def _unscored_spans(t: FloatArray, valid: npt.NDArray[np.bool_]) -> list[Fault]:
    out: list[Fault] = []
    if t.size == 0:
        return out
    order = np.argsort(t, kind="stable")
    ts, vs = t[order], valid[order]
    start: float | None = None
    for tt, v in zip(ts.tolist(), vs.tolist(), strict=True):
        if not v and start is None:
            start = tt
        elif v and start is not None:
            if tt - start >= UNSCORED_REPORT_S:
                out.append(Fault(start, f"not scored for {tt - start:.1f} s"))
            start = None
    if start is not None and ts[-1] - start >= UNSCORED_REPORT_S:
        out.append(Fault(start, f"not scored for {ts[-1] - start:.1f} s (to the end)"))
    # a frame that was never valid at all is one long span; gaps between steps count too
    gaps = np.flatnonzero(np.diff(ts) > 1.0)
    out.extend(Fault(float(ts[i]), f"no scored step for {ts[i + 1] - ts[i]:.1f} s")
               for i in gaps)
    return out


def _robot_event(records: dict[int, DecisionRecord], d: Mapping[str, Any],
                 faults: list[Fault]) -> None:
    did = d.get("decision_id")
    r = records.get(int(did)) if isinstance(did, int) else None
    kind = d.get("kind")
    t = float(d["t"])
    if r is None:
        return
    r.simulated = r.simulated or bool(d.get("simulated"))
    if kind == "command":
        r.command_t = t
    elif kind == "result":
        res = d.get("result") or {}
        if r.command_t is None:
            r.command_t = t
        r.accepted = bool(res.get("accepted", True))
        r.issues = [str(x.get("message", x)) if isinstance(x, Mapping) else str(x)
                    for x in (res.get("issues") or res.get("reasons") or [])]
        if not r.accepted:
            faults.append(Fault(t, f"robot refused decision {r.id}: " + "; ".join(r.issues)))
    elif kind in ("done", "cancel"):
        r.end, r.end_t = str(kind), t


def _identify_of(session: Mapping[str, Any], ident: _IdentifyFinder) -> dict[str, Any] | None:
    """The glove's IDENTIFY: the one the session info carries (the demo's glove announced
    itself before recording began), else the first one in the recorded bytes."""
    i = session.get("identify")
    if isinstance(i, Mapping) and i:
        return dict(i)
    return ident.as_json()


def _target_slots(end: Mapping[str, Any] | None) -> list[tuple[str, float, float]]:
    """The study's target slots the session recorded (session_end ``targets``: name,
    start, end on the session clock); malformed entries are left out."""
    out: list[tuple[str, float, float]] = []
    slots = (end or {}).get("targets")
    for x in slots if isinstance(slots, list) else []:
        if not isinstance(x, Mapping):
            continue
        name, t0, t1 = x.get("name"), x.get("start"), x.get("end")
        if (isinstance(name, str) and all(isinstance(v, int | float) and not isinstance(v, bool)
                                          and math.isfinite(v) for v in (t0, t1))
                and t1 >= t0):  # type: ignore[operator]
            out.append((name, float(t0), float(t1)))  # type: ignore[arg-type]
    return out


class _IdentifyFinder:
    """The glove's IDENTIFY (firmware, board, sensors), decoded from the first raw bytes
    with the protocol's own receiver - announced at power-up, or the ACK of the IDENTIFY
    command ``ergoglove record`` sends (SPEC 3.4); stops decoding once found."""

    LIMIT = 64 * 1024  # IDENTIFY comes first on a link: do not decode a whole session

    def __init__(self) -> None:
        from ..protocol import Receiver
        self._rx = Receiver()
        self._fed = 0
        self.identify: Any = None
        self.invalid: dict[str, int] = {}

    def feed(self, b64: str) -> None:
        import base64
        import binascii

        from ..protocol import Ack, Cmd, Identify, MalformedError
        if self._fed > self.LIMIT:
            return
        try:
            data = base64.b64decode(b64, validate=True)
        except (binascii.Error, TypeError, ValueError):
            return
        self._fed += len(data)
        for msg in self._rx.feed(data):
            if isinstance(msg, Identify):
                self.identify = msg
                return
            if isinstance(msg, Ack) and msg.command == Cmd.IDENTIFY:
                try:
                    self.identify = msg.identify()
                    return
                except MalformedError:
                    continue  # a garbled answer: keep looking

    def as_json(self) -> dict[str, Any] | None:
        from ..recording.codec import identify_json
        return None if self.identify is None else identify_json(self.identify)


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
        from ..fleet.report import is_fleet_recording, load_fleet
        if is_fleet_recording(p):  # ergoglove fleet --record: per station and worker
            return load_fleet(p, progress)  # type: ignore[return-value]
        return load_recording(p, progress)
    if head.lstrip()[:1] in (b"{", b""):
        return load_experiment(p)
    raise ReportInputError(f"{p}: neither an MCAP recording nor an experiment JSON")
