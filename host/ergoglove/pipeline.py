"""The processing pipeline shared by live sessions, recordings and replay: glove samples
and skeleton frames in, scored arm frames and assistant decisions out.

One concern only: scoring and deciding. It knows no transports, files or robots: the
caller feeds it inputs with their timestamps and tells it when the robot finished a
response. Time comes only from those timestamps, never from the wall clock, so the
same inputs in the same order give the same outputs, bit for bit: that is what lets a
replay reproduce a recording exactly.

Clock: every timestamp is seconds on one *session clock* (the host's monotonic clock in
a live session). Glove samples carry the device's own clock; :class:`GloveClock` maps it
to the session clock from the samples' host receive times (deterministically: the
receive times are inputs too, and recorded).
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .assistant import Assistant, AssistantConfig, Decision
from .ergonomics.arms import ArmChoice, BothArmsFrame, BothArmsScorer, parse_arm_choice
from .ergonomics.calibration import PersonCalibration
from .ergonomics.filters import OneEuroConfig
from .ergonomics.scalar import frozen_builder, frozen_replace
from .ergonomics.scoring import (
    DEFAULT_SMOOTHING,
    ArmFrame,
    GloveColumns,
    GloveRow,
    ScoringConfig,
    StreamScorer,
)
from .ergonomics.wrist import WristAngles
from .protocol.messages import Flag
from .stream.clock import ClockEstimator, run_starts
from .stream.tracker import SampleColumns
from .stream.types import GloveSample

_VALID = int(Flag.VALID)

StepKind = Literal["glove", "skeleton"]


@dataclass(frozen=True)
class Step:
    """What one input produced: the scored frame at its time and, rarely, a decision.

    ``status``: the assistant's state after this frame, in words (why no decision).
    ``both``: both arms and the working arm (``frame`` is the working arm's); ``None``
    when one arm is scored (``Pipeline(arm=None)``).
    """

    kind: StepKind
    frame: ArmFrame
    decision: Decision | None
    status: str
    both: BothArmsFrame | None = None

    @property
    def t(self) -> float:
        return self.frame.t


# Step(...) without the frozen __init__'s per-field object.__setattr__ (one per input:
# ~1 us of a glove sample); the same object (scalar.frozen_builder).
_new_step = frozen_builder(Step)


# --------------------------------------------------------------------------- config


def _to_json(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _to_json(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [_to_json(v) for v in value]
    return value


def _from_json(tp: Any, value: Any, where: str) -> Any:
    """``value`` (parsed JSON) as type ``tp``; the dataclass configs' types only."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is not type(None):
                return _from_json(a, value, where)
    if dataclasses.is_dataclass(tp):
        return dataclass_from_json(tp, value, where)  # type: ignore[arg-type]
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list) or len(value) != len(args):
            raise ValueError(f"{where}: expected a list of {len(args)}, got {value!r}")
        return tuple(_from_json(a, v, f"{where}[{i}]")
                     for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ValueError(f"{where}: expected a string, got {value!r}")
        return value
    raise ValueError(f"{where}: cannot read a {tp!r} from JSON")


def dataclass_from_json(cls: type[Any], d: Any, where: str = "config") -> Any:
    """Rebuild a (nested, frozen) config dataclass from :func:`config_to_json` output.
    Unknown keys are errors (a typo must not silently fall back to a default); missing
    keys take the default."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{where}: expected an object, got {d!r}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)}")
    kwargs = {k: _from_json(hints[k], v, f"{where}.{k}") for k, v in d.items()}
    return cls(**kwargs)


def config_to_json(value: Any) -> Any:
    """A config dataclass as plain JSON values (tuples become lists)."""
    return _to_json(value)


@dataclass(frozen=True)
class PipelineConfig:
    """Everything besides the calibration that decides the pipeline's numbers; stored
    in every recording so replay rebuilds the same pipeline."""

    scoring: ScoringConfig = field(default_factory=ScoringConfig)
    assistant: AssistantConfig = field(default_factory=AssistantConfig)
    smoothing: OneEuroConfig | None = DEFAULT_SMOOTHING
    # ``--arm``, the working arm (ergonomics.arms): both arms are scored in every frame
    # and the assistant acts on the working one; ``auto`` (default, = ``both``) is the
    # glove's arm while its data is fresh, else the more active arm; left/right fix it.
    # None scores the calibration's arm alone: recordings made before both arms were
    # the default (no ``arm`` in their config) replay that way, and the study opts in.
    arm: ArmChoice | None = "auto"
    # both arms' scores side by side in /rula and on the monitor (with an ``arm``);
    # False only in recordings from before it was the default, where ``--arm`` other
    # than ``both`` recorded the working arm alone
    side_by_side: bool = True

    def __post_init__(self) -> None:
        if self.arm is not None:
            parse_arm_choice(self.arm)

    def to_json(self) -> dict[str, Any]:
        return {"scoring": _to_json(self.scoring), "assistant": _to_json(self.assistant),
                "smoothing": _to_json(self.smoothing), "arm": self.arm,
                "side_by_side": self.side_by_side}

    @classmethod
    def from_json(cls, d: Any) -> PipelineConfig:
        if not isinstance(d, Mapping):
            raise ValueError("pipeline config: expected an object")
        unknown = set(d) - {"scoring", "assistant", "smoothing", "arm", "side_by_side"}
        if unknown:
            raise ValueError(f"pipeline config: unknown keys {sorted(unknown)}")
        arm = None if d.get("arm") is None else parse_arm_choice(d["arm"])
        # Older recordings: no ``arm`` = one arm; an ``arm`` without ``side_by_side``
        # showed both arms with ``both`` only. Replay rebuilds exactly what they wrote.
        side = d.get("side_by_side", arm == "both")
        if not isinstance(side, bool):
            raise ValueError(f"pipeline config: side_by_side must be true/false, got {side!r}")
        sm = d.get("smoothing", _to_json(DEFAULT_SMOOTHING))
        assistant = d.get("assistant", {})
        if isinstance(assistant, Mapping) and "hysteresis_deg" not in assistant:
            # Written before the assistant had hysteresis: replay with the rules of then.
            assistant = {**assistant, "hysteresis_deg": 0.0}
        if isinstance(assistant, Mapping) and "response_rule" not in assistant:
            # Written before the whole-arm responses: replay with the paper's formulas.
            assistant = {**assistant, "response_rule": "paper"}
        return cls(
            scoring=dataclass_from_json(ScoringConfig, d.get("scoring", {}), "scoring"),
            assistant=dataclass_from_json(AssistantConfig, assistant, "assistant"),
            smoothing=None if sm is None else dataclass_from_json(OneEuroConfig, sm,
                                                                  "smoothing"),
            arm=arm, side_by_side=side,
        )


# --------------------------------------------------------------------------- clock


class GloveClock:
    """Device time of glove samples -> session-clock seconds.

    The receive times of the samples bound the offset between the two clocks from
    above (every sample arrives after it was taken); :class:`ClockEstimator` tracks that
    lower envelope and the drift between the crystals, so the mapped times carry
    neither the USB jitter nor a drift that grows over an hour. The result is forced to
    increase (the scorer requires it): while the estimate settles it may step back by
    a little, and a sample is then placed ``min_step_s`` after the previous one.
    """

    def __init__(self, window_s: float = 30.0, min_step_s: float = 1e-6) -> None:
        self._est = ClockEstimator(window_s=window_s)
        self._last: float | None = None
        self._last_device: float | None = None
        self.min_step_s = min_step_s

    def reset(self) -> None:
        """The device restarted: its clock starts over (the session clock does not)."""
        self._est.reset()
        self._last_device = None

    def many(self, device_s: npt.NDArray[np.float64], host_s: npt.NDArray[np.float64]
             ) -> npt.NDArray[np.float64]:
        """``[self(d, h) for d, h in zip(device_s, host_s)]`` as an array, the same bits.
        The estimate can change only when a sample opens a new bin (with more than two
        bins the fit leaves the filling bin out), so per bin only the first sample's
        pair goes to the estimator as ``__call__`` gives it (``ClockEstimator.add``,
        the refit) and the rest's through add_many's own step (``add_min``); the
        samples share their bin's fit, and all the read's times are
        ClockEstimate.device_to_host's arithmetic on the column at once (each bin's
        fit repeated over its samples: the same operations in the same order), the
        forced increase written out only where it acts.  While the fit has two bins
        or fewer (its first bins, or after a gap longer than the window), or where
        device time goes back, the samples take ``__call__``."""
        n = len(device_s)
        out = np.empty(n)
        if not n:
            return out
        call = self.__call__
        if (device_s[1:] < device_s[:-1]).any():  # back inside the read (a restart)
            for j, (d, h) in enumerate(zip(device_s.tolist(), host_s.tolist(), strict=True)):
                out[j] = call(d, h)
            return out
        est = self._est
        idx = np.floor_divide(device_s, est.bin_s)
        starts = run_starts(idx)
        ends = [*starts[1:], n]
        bins = est._bins
        for k, (a, b) in enumerate(zip(starts, ends, strict=True)):
            # the first sample through __call__ (a restart the caller did not report
            # resets the estimator there); the rest too until the fit has settled
            out[a] = call(float(device_s[a]), float(host_s[a]))
            if len(bins) > 2:
                m = self._many_fitted(device_s, host_s, idx, out, starts[k:], ends[k:])
                if m < len(starts) - k:  # a gap emptied the window: as from the start
                    c = starts[k + m]
                    out[c:] = self.many(device_s[c:], host_s[c:])
                return out
            for j in range(a + 1, b):
                out[j] = call(float(device_s[j]), float(host_s[j]))
        return out

    def _many_fitted(self, device_s: npt.NDArray[np.float64],
                     host_s: npt.NDArray[np.float64], idx: npt.NDArray[np.float64],
                     out: npt.NDArray[np.float64], starts: list[int], ends: list[int]
                     ) -> int:
        """many's bins ``starts``/``ends`` (device time going forward), the fit settled
        at the first one's first sample (already mapped): their other samples into
        ``out``.  Returns how many bins it mapped: it stops before a bin whose first
        sample would leave the fit two bins or fewer (a gap longer than the window)."""
        est = self._est
        add, estimate, add_min, bins = est.add, est.estimate, est.add_min, est._bins
        horizon = est.window_s / est.bin_s  # ClockEstimator.add's, the bins it keeps
        off = host_s - device_s
        fits: list[tuple[float, float, float]] = []
        for m, (a, b) in enumerate(zip(starts, ends, strict=True)):
            if m:  # __call__'s steps on the estimator for a bin's first sample
                ia = float(idx[a])
                if ia != bins[-1][0] and bins[-2][0] < ia - horizon:
                    break  # it would keep this bin and one other at most
                add(float(device_s[a]), float(host_s[a]))
            fit = estimate()
            assert fit is not None
            fits.append((fit.offset_s, fit.ref_device_s, fit.drift_ppm))
            if b - a > 1:
                add_min(device_s, host_s, off, a + 1, b)  # one bin: add_many's own step
        else:
            m = len(starts)
        a, b = starts[0] + 1, ends[m - 1]
        lengths = np.subtract(ends[:m], starts[:m])
        lengths[0] -= 1
        if a < b:
            o, r, d = np.repeat(np.array(fits).T, lengths, axis=1)
            dev = device_s[a:b]
            t = dev + o + (dev - r) * d * 1e-6  # ClockEstimate.device_to_host
            last = self._last
            assert last is not None
            # a linear map of increasing times per bin: only a bin's first time can
            # fall back, the rest only by rounding near a -1e6 ppm drift; t[1:] <=
            # t[:-1] wherever diff(t) <= 0, and the loop, __call__'s own rule, decides
            if t[0] <= last or bool((t[1:] <= t[:-1]).any()):
                step = self.min_step_s
                tl = t.tolist()
                for j, tj in enumerate(tl):
                    if tj <= last:
                        tj = last + step
                    tl[j] = last = tj
                t = np.array(tl)
            out[a:b] = t
            self._last = float(t[-1])
            self._last_device = float(dev[-1])
        return m

    def __call__(self, device_s: float, host_s: float) -> float:
        if self._last_device is not None and device_s < self._last_device:
            self._est.reset()  # the tracker saw a restart the caller did not report
        self._last_device = device_s
        self._est.add(device_s, host_s)
        est = self._est.estimate()
        t = host_s if est is None else est.device_to_host(device_s)
        if self._last is not None and t <= self._last:
            t = self._last + self.min_step_s
        self._last = t
        return t


# --------------------------------------------------------------------------- pipeline


@dataclass
class PipelineCounters:
    glove: int = 0
    skeleton: int = 0
    invalid_glove: int = 0  # samples with a sensor not VALID: not scored
    rejected: int = 0  # inputs refused (time not increasing, bad values)
    decisions: int = 0
    last_rejection: str = ""


# Fewest samples of a read chunk for which prepare_samples pays: its ~170 numpy calls
# cost ~200 us a chunk on the 2-core CI machine against ~3 us a sample of float work
# saved (they break even at ~64 samples, 2 KiB; measured with the chunk sizes of
# bench/bench_decoder.py --chunk).  A live read at 100 Hz holds one or two samples and
# keeps the per-sample path: its latency is unchanged; backlogs and replays gain.
CHUNK_MIN_SAMPLES = 64


@dataclass(frozen=True)
class PreparedSamples:
    """A read chunk's glove samples with their stateless scoring inputs computed at
    once (``rows[i]``: ``StreamScorer.prepare_gloves`` of the i-th sample)."""

    rows: list[GloveRow | None]


@dataclass(frozen=True)
class PreparedBlock:
    """A block of tracked samples prepared by :meth:`Pipeline.prepare_block`: session
    times, validity, the glove kernels' columns (``None`` for a short block) and the
    columns they came from."""

    times: list[float]
    valid: list[bool]
    glove: GloveColumns | None
    cols: SampleColumns
    valid_array: npt.NDArray[np.bool_] | None = None  # ``valid`` as the array it came from
    # push_block's run codes, computed at its first call (the scorer's and the
    # assistant's readings of the wrist; -1 where a sample is not scored)
    _codes: list[tuple[list[int], list[int]]] = field(default_factory=list)


@dataclass
class BlockSteps:
    """What :meth:`Pipeline.push_block` made of samples ``start..end-1`` of a block,
    without an object per sample: their session times, the decisions with the
    sample each came from, how many samples went through the pipeline one by one
    (``pushed``; the others were alike to the sample before them).  :meth:`step`
    builds the Step a sample gave, for a consumer that asks."""

    block: PreparedBlock
    start: int
    end: int = 0
    pushed: int = 0
    decisions: list[tuple[int, Decision]] = field(default_factory=list)
    # each sample pushed: its Step (or None); each run of samples alike to one pushed
    # before it: (first, end, that sample)
    _steps: dict[int, Step | None] = field(default_factory=dict)
    _alike: list[tuple[int, int, int]] = field(default_factory=list)
    # a run alike to the last sample pushed before this block (that sample: -1)
    _before: Step | None = None

    @property
    def times(self) -> list[float]:
        return self.block.times[self.start: self.end]

    def step(self, i: int) -> Step | None:
        """The Step sample ``i`` of the block gave (as push_block_sample gives it)."""
        if not self.start <= i < self.end:
            raise IndexError(f"sample {i} is not in {self.start}..{self.end - 1}")
        if i in self._steps:
            return self._steps[i]
        k = bisect.bisect_right(self._alike, (i, math.inf, 0)) - 1
        a, b, src = self._alike[k]
        assert a <= i < b
        like = self._steps[src] if src >= 0 else self._before
        assert like is not None and self.block.glove is not None
        return _alike_step(like, self.block.times[i], self.block.glove, i)

    def arm_scores(self) -> npt.NDArray[np.int64]:
        """RULA table A (the working arm's) per sample, -1 where none was scored."""
        out = np.full(self.end - self.start, -1, np.int64)
        for i, st in self._steps.items():
            if st is not None:
                out[i - self.start] = st.frame.scores.posture_a
        for a, b, src in self._alike:
            out[a - self.start: b - self.start] = (
                out[src - self.start] if src >= 0 else self._before.frame.scores.posture_a)  # type: ignore[union-attr]
        return out


def _alike_step(like: Step, t: float, g: GloveColumns, i: int) -> Step:
    """The Step of a glove sample alike to the one that gave ``like`` (the same
    scores, problems, status; push_block's runs): that frame at ``t`` with sample
    ``i``'s wrist and forearm quaternion, as the scorer would build it
    (``frozen_replace``: dataclasses.replace at a fraction of its cost, the same
    objects)."""
    q = g.forearm[i]  # the scorer's _qf: GloveColumns.row's tuple

    def glove_arm(f: ArmFrame) -> ArmFrame:
        return frozen_replace(f, t=t, glove_time=t, wrist=WristAngles(
            g.flexion[i], g.deviation[i], g.twist[i]),
            forearm_quaternion=(q[0], q[1], q[2], q[3]))

    both = like.both
    if both is None:
        return frozen_replace(like, frame=glove_arm(like.frame))
    r, left = both.right, both.left
    r = glove_arm(r) if r.glove_time is not None else frozen_replace(r, t=t)
    left = glove_arm(left) if left.glove_time is not None else frozen_replace(left, t=t)
    nb = frozen_replace(both, t=t, right=r, left=left)
    return frozen_replace(like, frame=r if like.frame.arm == "right" else left, both=nb)


def wrist_run_codes(edges: Sequence[npt.NDArray[np.float64]],
                    flexion: npt.NDArray[np.float64], deviation: npt.NDArray[np.float64],
                    twist: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """One int per sample for where its wrist angles lie among ``edges`` (sorted, one
    array per angle: Pipeline._run_edges): equal ints exactly where each angle is
    alike - below, at or above - to every edge of its own (NaN past them all).  A
    searchsorted each side per angle, for the ~40 numpy calls of the tests written
    out on the columns."""
    ef, ed, et = edges
    cf = ef.searchsorted(flexion) + ef.searchsorted(flexion, "right")
    cd = ed.searchsorted(deviation) + ed.searchsorted(deviation, "right")
    ct = et.searchsorted(twist) + et.searchsorted(twist, "right")
    return cf + (2 * len(ef) + 1) * (cd + (2 * len(ed) + 1) * ct)


class Pipeline:
    """Glove + skeleton -> :class:`Step` (ArmFrame and Decision or None).

    ``push_glove``/``push_skeleton`` take one input each; an input the scorer refuses
    (a timestamp that does not increase, a zero quaternion) is counted in
    :attr:`counters` and gives ``None`` instead of raising, because live data must not
    stop a session. ``robot_done(id)``/``robot_cancel(id)`` tell the assistant the robot
    finished (or could not do) a decision; until then it issues nothing new.
    """

    def __init__(
        self,
        calibration: PersonCalibration,
        scoring: ScoringConfig | None = None,
        assistant: AssistantConfig | None = None,
        smoothing: OneEuroConfig | None = DEFAULT_SMOOTHING,
        arm: ArmChoice | None = "auto",
        side_by_side: bool = True,
    ) -> None:
        self.calibration = calibration
        self.config = PipelineConfig(scoring or ScoringConfig(), assistant or AssistantConfig(),
                                     smoothing, arm, side_by_side)
        # Both arms scored, the assistant acts on the working arm (``arm=None``: the
        # calibration's arm alone).
        self.arms: BothArmsScorer | None = None
        if arm is None:
            self.scorer = StreamScorer(calibration, self.config.scoring,
                                       smoothing=self.config.smoothing)
        else:
            self.arms = BothArmsScorer(calibration, self.config.scoring, arm=arm,
                                       smoothing=self.config.smoothing,
                                       side_by_side=side_by_side)
            self.scorer = self.arms.scorer(calibration.arm)  # the glove's arm
        self.assistant = Assistant(calibration, self.config.assistant)
        self.glove_clock = GloveClock()
        self.counters = PipelineCounters()
        self.last_step: Step | None = None
        # push_block's last sample pushed at the end of a block (its step, run code,
        # time and the counters then), for the next block's first run
        self._tail: tuple[Step, int, float, tuple[int, ...]] | None = None
        # push_block's run codes' edges per wrist angle (_run_edges), at first use
        self._edges: tuple[npt.NDArray[np.float64], ...] | None = None

    @classmethod
    def from_config(cls, calibration: PersonCalibration, config: PipelineConfig) -> Pipeline:
        return cls(calibration, config.scoring, config.assistant, config.smoothing,
                   config.arm, config.side_by_side)

    @property
    def executing(self) -> Decision | None:
        """The decision the robot is carrying out, if any."""
        return self.assistant.executing

    def _step(self, kind: StepKind, frame: ArmFrame) -> Step:
        decision = self.assistant.update(frame)
        if decision is not None:
            self.counters.decisions += 1
        step = _new_step(kind, frame, decision, self.assistant.status, None)
        self.last_step = step
        return step

    def _both_step(self, kind: StepKind, both: BothArmsFrame) -> Step:
        """The assistant follows the working arm; while the robot carries out a decision
        it stays on that decision's arm (its completion is about that arm)."""
        a = self.assistant
        arm = both.working_arm
        if arm != a.arm and a.executing is None:
            assert self.arms is not None
            a.switch_arm(self.arms.calibrations[arm])
        frame = both.right if a.arm == "right" else both.left
        decision = a.update(frame)
        if decision is not None:
            self.counters.decisions += 1
        step = _new_step(kind, frame, decision, a.status, both)
        self.last_step = step
        return step

    def _reject(self, why: str) -> None:
        self.counters.rejected += 1
        self.counters.last_rejection = why

    def push_glove(self, t: float, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike
                   ) -> Step | None:
        """One glove sample at session time ``t`` (quaternions w, x, y, z)."""
        try:
            if self.arms is not None:
                both = self.arms.push_glove(t, q_hand, q_forearm)
            else:
                frame = self.scorer.push_glove(t, q_hand, q_forearm)
        except ValueError as e:
            self._reject(f"glove at {t}: {e}")
            return None
        self.counters.glove += 1
        if self.arms is not None:
            return self._both_step("glove", both)
        return self._step("glove", frame)

    def push_sample(self, sample: GloveSample, prepared: PreparedSamples | None = None,
                    i: int = 0) -> tuple[float, Step | None]:
        """A decoded sample: its device time mapped to the session clock, then scored if
        both sensors are valid. Returns (session time, step or None).

        ``prepared``: :meth:`prepare_samples` of the read chunk holding ``sample`` as its
        ``i``-th: the same outputs, with the chunk's glove kernels run once for all."""
        t = self.glove_clock(sample.t_us * 1e-6, sample.host_time)
        h, f = sample.hand, sample.forearm
        valid = h.valid and f.valid
        if prepared is None and valid:  # _push_timed's own branch, one frame less (live)
            return t, self.push_glove(t, h.quat, f.quat)
        return t, self._push_timed(t, valid, None if prepared is None else prepared.rows[i],
                                   h.quat, f.quat)

    def prepare_block(self, cols: SampleColumns) -> PreparedBlock:
        """A block of tracked samples (SampleTracker.add_block) ready to push with
        :meth:`push_block_sample`, no GloveSample objects: their session times at once
        (``GloveClock.many``, the bits of one call per sample), which are valid, and
        for a block of :data:`CHUNK_MIN_SAMPLES` or more the glove kernels
        (``prepare_gloves``, as :meth:`prepare_samples`).  The clock runs ahead of the
        pushes: only glove samples and :meth:`device_restarted` move it, so a block
        holding an IDENTIFY is prepared in two parts."""
        rows = cols.rows
        times = self.glove_clock.many(cols.t_us * 1e-6, cols.host_times())
        valid = cols.valid if cols.valid is not None else (
            ((rows["hand_flags"] & _VALID) != 0) & ((rows["forearm_flags"] & _VALID) != 0))
        prepared = (self.scorer.prepare_glove_columns(cols.hand_quat, cols.forearm_quat)
                    if len(rows) >= CHUNK_MIN_SAMPLES else None)
        return PreparedBlock(times.tolist(), valid.tolist(), prepared, cols, valid)

    def push_block_sample(self, block: PreparedBlock, i: int) -> tuple[float, Step | None]:
        """:meth:`push_sample` of the block's ``i``-th sample (the same outputs: tests/host/
        test_block_path.py); push them in order, anything else may come between."""
        t = block.times[i]
        if not block.valid[i]:
            return t, self._push_timed(t, False, None, None, None)
        row = None if block.glove is None else block.glove.row(i)
        if row is not None:  # the quaternions serve only push_glove's refusal
            return t, self._push_timed(t, True, row, None, None)
        c = block.cols  # push_glove's own floats, as GloveSample's tuples hold them
        return t, self._push_timed(t, True, None, tuple(c.hand_quat[i].tolist()),
                                   tuple(c.forearm_quat[i].tolist()))

    def push_block(self, block: PreparedBlock, start: int = 0, end: int | None = None
                   ) -> BlockSteps:
        """:meth:`push_block_sample` of samples ``start..end-1`` in order, nothing
        between them, up to and including the first that gives a decision (the
        result's ``end``: the caller acts on it - ``robot_done`` - and goes on from
        there).  Exactly the same decisions at the same samples and the same state after
        it (tests/host/test_block_path.py), without an object per sample: a sample goes
        through push_block_sample when it may change anything; a run of samples alike
        to the one pushed before them (the same wrist codes - all the scorer and the
        assistant read of its wrist - the same skeleton staleness, no timer of the
        assistant's due: ``Assistant.quiet_until``, and the scorers reusing their
        score) is counted, and the sample after it pushed (it sets every state the run
        would have: the glove's, the frames', the assistant's none) or, at the end or
        before a sample that is not scored, the run's last.  Short blocks (no glove
        columns) go one by one."""
        n = len(block.times)
        end = n if end is None else end
        out = BlockSteps(block, start)
        codes = self._block_codes(block)
        steps = out._steps
        i = start
        tail, self._tail = self._tail, None
        if (tail is not None and start == 0 and codes is not None and end > 1
                and tail[3] == self._tail_counters() and self.last_step is tail[0]):
            # nothing pushed since the last block's last sample: the block's first
            # samples may be alike to it, as to a sample pushed in this block
            j = self._alike_end(block, codes, -1, end, tail[1], tail[2])
            if j == end or codes[0][j] < 0:
                j -= 1
            if j > 0:
                out._before = tail[0]
                out._alike.append((0, j, -1))
                self.counters.glove += j
                i = j
        while i < end:
            _, step = self.push_block_sample(block, i)
            steps[i] = step
            out.pushed += 1
            i += 1
            if step is None:
                continue
            if step.decision is not None:
                out.decisions.append((i - 1, step.decision))
                break
            if codes is None or i >= end:
                continue
            j = self._alike_end(block, codes, i - 1, end, codes[0][i - 1], block.times[i - 1])
            if j == end or codes[0][j] < 0:
                j -= 1  # the run's last is pushed: the state after it (nothing follows
                # in this call, or what follows is not scored and sets nothing)
            if j > i:  # i..j-1 alike to i-1; j, pushed next, sets all they would have
                out._alike.append((i, j, i - 1))
                self.counters.glove += j - i
                i = j
        out.end = i
        if i == n and codes is not None and (n - 1) in steps:
            last = steps[n - 1]
            if last is not None and last.decision is None and last is self.last_step:
                self._tail = (last, codes[0][n - 1], block.times[n - 1],
                              self._tail_counters())
        return out

    def _tail_counters(self) -> tuple[int, ...]:
        """What any push moves (a glove sample scored, refused or not valid, a
        skeleton frame): unchanged, and ``last_step`` the same, nothing was pushed."""
        c = self.counters
        return (c.glove, c.invalid_glove, c.rejected, c.skeleton)

    def _block_codes(self, block: PreparedBlock) -> tuple[list[int], list[int]] | None:
        """(code per sample, where the codes change) for push_block's runs: per wrist
        angle, where it lies among the edges the scorer's wrist key and the assistant
        compare it with (:meth:`_run_edges`), -1 where a sample is not scored.  Equal
        codes, equal comparisons: the same key and the same wrist causes."""
        g = block.glove
        if g is None:
            return None
        if not block._codes:
            fl, de, tw, ok = g.arrays
            code = wrist_run_codes(self._edges if self._edges is not None
                                   else self._run_edges(), fl, de, tw)
            valid = block.valid_array if block.valid_array is not None else block.valid
            arr = np.where(ok & valid, code, -1)
            breaks = ((arr[1:] != arr[:-1]).nonzero()[0] + 1).tolist()
            block._codes.append((arr.tolist(), breaks))
        return block._codes[0]

    def _run_edges(self) -> tuple[npt.NDArray[np.float64], ...]:
        """The edges of the run codes per wrist angle (flexion, deviation, twist): the
        scorer's (StreamScorer.wrist_edges, both arms' rules are the config's) and the
        assistant's (Assistant.wrist_edges), and +-inf, which sets the infinite
        angles apart from the finite beyond every edge (NaN sorts past +inf)."""
        sf, sd, st = self.scorer.wrist_edges()
        af, ad = self.assistant.wrist_edges()
        inf = (-math.inf, math.inf)
        self._edges = (np.unique([*sf, *af, *inf]), np.unique([*sd, *ad, *inf]),
                       np.unique([*st, *inf]))
        return self._edges

    def _alike_end(self, block: PreparedBlock, codes: tuple[list[int], list[int]],
                   s: int, end: int, code_s: int, t_s: float) -> int:
        """The first sample after ``s`` (at most ``end``) that may not be alike to
        sample ``s``, just pushed (its run code and time; ``s`` = -1: the previous
        block's last sample)."""
        code, breaks = codes
        if code_s < 0 or (s < 0 and code[0] != code_s):
            return s + 1
        scorers = (self.scorer,) if self.arms is None else (
            self.arms.scorer("right"), self.arms.scorer("left"))
        for sc_ in scorers:
            last = sc_._last_score
            if not sc_.reuse_scores or last is None or last[0] is None:
                return s + 1  # scoring afresh, or the keep-alive (depends on the sample)
        times = block.times
        k = bisect.bisect_right(breaks, s)
        j = breaks[k] if k < len(breaks) else len(code)
        j = min(j, end, bisect.bisect_left(times, self.assistant.quiet_until(), s + 1, end))
        sk_t = self.scorer._skeleton_t
        if sk_t is not None and j > s + 1:
            age = self.scorer._rules.skeleton_age
            # _compose's test; it turns once, at most, and not before j when it does not
            # at j - 1 (x - sk_t rounds monotonically in x): no search then
            if not t_s - sk_t > age and times[j - 1] - sk_t > age:
                j = bisect.bisect_left(times, True, s + 1, j, key=lambda x: x - sk_t > age)
        return j

    def _push_timed(self, t: float, valid: bool, row: GloveRow | None,
                    q_hand: Any, q_forearm: Any) -> Step | None:
        """The one stateful part of a glove sample after its clock, for both entries:
        not valid -> counted; no prepared row -> push_glove; else the prepared row."""
        if not valid:
            self.counters.invalid_glove += 1
            return None
        if row is None:
            return self.push_glove(t, q_hand, q_forearm)
        try:
            if self.arms is not None:
                both = self.arms.push_glove_prepared(t, row, q_hand, q_forearm)
            else:
                frame = self.scorer.push_glove_prepared(t, row, q_hand, q_forearm)
        except ValueError as e:
            self._reject(f"glove at {t}: {e}")
            return None
        self.counters.glove += 1
        if self.arms is not None:
            return self._both_step("glove", both)
        return self._step("glove", frame)

    def prepare_samples(self, samples: Sequence[GloveSample]) -> PreparedSamples | None:
        """The stateless glove work of a read chunk's samples (quaternion checks, wrist
        angles), done for the whole chunk at once; push them in order with
        ``push_sample(s, prepared, i)``, anything else (skeletons, robot_done) may come
        in between.  ``None`` below :data:`CHUNK_MIN_SAMPLES` samples, where per-sample
        floats cost less than numpy's per-call overhead.  Not a second implementation:
        ``StreamScorer.prepare_gloves`` runs push_glove's own scalar.py functions on
        columns."""
        if len(samples) < CHUNK_MIN_SAMPLES:
            return None
        q = np.array([(s.hand.quat, s.forearm.quat) for s in samples], dtype=np.float64)
        return PreparedSamples(self.scorer.prepare_gloves(q[:, 0], q[:, 1]))

    def device_restarted(self) -> None:
        """The glove rebooted (its clock starts over)."""
        self.glove_clock.reset()

    def push_skeleton(self, skeleton: Any) -> Step | None:
        """One skeleton frame (its ``timestamp`` on the session clock)."""
        t = getattr(skeleton, "timestamp", math.nan)
        try:
            if self.arms is not None:
                both = self.arms.push_skeleton(skeleton)
            else:
                frame = self.scorer.push_skeleton(skeleton)
        except ValueError as e:
            self._reject(f"skeleton at {t}: {e}")
            return None
        self.counters.skeleton += 1
        if self.arms is not None:
            return self._both_step("skeleton", both)
        return self._step("skeleton", frame)

    def robot_done(self, decision_id: int) -> None:
        """The robot finished ``decision_id`` (ValueError if it is not the one executing)."""
        self.assistant.done(decision_id)

    def robot_cancel(self, decision_id: int) -> None:
        """The robot could not carry out ``decision_id``."""
        self.assistant.cancel(decision_id)


__all__ = ["CHUNK_MIN_SAMPLES", "BlockSteps", "GloveClock", "Pipeline", "PipelineConfig",
           "PipelineCounters", "PreparedBlock", "PreparedSamples", "Step",
           "config_to_json", "dataclass_from_json", "wrist_run_codes"]
