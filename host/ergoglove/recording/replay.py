"""Replay: a recording's inputs through the same pipeline, its outputs checked.

Inputs, in file order: ``/glove/raw`` (re-decoded by the real receiver and tracker, with
the recorded receive times), ``/skeleton``, and the robot's ``done``/``cancel`` events
from ``/robot/commands``. Recordings without raw bytes fall back to ``/glove/samples``.
Everything the pipeline produces (``/glove/samples``, ``/angles``, ``/rula``,
``/assistant/decisions``) is encoded as the writer encodes it and compared with what
was recorded, message by message: a faithful replay has no mismatch at all.

Memory is bounded: the comparison holds only the outputs of the current input.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..ergonomics.calibration import CalibrationFileError, PersonCalibration
from ..ergonomics.skeleton import Skeleton
from ..pipeline import Pipeline, PipelineConfig, Step
from ..stream.types import GloveSample
from . import codec
from .codec import RecordError
from .reader import Message, Recording, RecordingError
from .schema import T_DECISIONS, T_RAW, T_ROBOT, T_SAMPLES, T_SKELETON
from .session import Session
from .writer import RecordingWriter, SessionInfo

MAX_REPORTED = 10


@dataclass
class ReplayResult:
    inputs: dict[str, int] = field(default_factory=dict)
    steps: int = 0
    decisions: int = 0
    compared: dict[str, int] = field(default_factory=dict)
    mismatches: int = 0
    first_mismatches: list[str] = field(default_factory=list)
    unverified_tail: int = 0  # outputs of the last input the file lost (interrupted)
    first_t: float | None = None
    last_t: float | None = None
    complete: bool = False
    damage: str | None = None
    glove_input: str = "raw"
    decoder: dict[str, int] = field(default_factory=dict)

    @property
    def compared_total(self) -> int:
        return sum(self.compared.values())

    @property
    def exact(self) -> bool:
        """Every recorded output was reproduced, and something was compared."""
        return self.mismatches == 0 and self.compared_total > 0

    @property
    def duration_s(self) -> float:
        return 0.0 if self.first_t is None or self.last_t is None else self.last_t - self.first_t

    def to_json(self) -> dict[str, Any]:
        return {"inputs": self.inputs, "steps": self.steps, "decisions": self.decisions,
                "compared": self.compared, "mismatches": self.mismatches,
                "first_mismatches": self.first_mismatches,
                "unverified_tail": self.unverified_tail, "exact": self.exact,
                "duration_s": self.duration_s, "complete": self.complete,
                "damage": self.damage, "glove_input": self.glove_input,
                "decoder": self.decoder}


def _diff(a: Any, b: Any, path: str = "") -> str | None:
    """Where two JSON values differ first (None if equal)."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}.{k}: {'missing in replay' if k not in b else 'not recorded'}"
            d = _diff(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _diff(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    if type(a) is not type(b) or a != b:
        return f"{path or '.'}: recorded {a!r:.80}, replayed {b!r:.80}"
    return None


class _Produced:
    """The Sink of a replay: keeps what the pipeline produces for comparison and passes
    everything on to an optional writer (a re-scored copy)."""

    def __init__(self, writer: RecordingWriter | None) -> None:
        self.queue: collections.deque[tuple[str, dict[str, Any]]] = collections.deque()
        self.writer = writer
        self.keep = True

    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        if self.writer:
            self.writer.raw(t, data, event)

    def sample(self, s: GloveSample, t: float | None) -> None:
        if self.keep:
            self.queue.append((T_SAMPLES, codec.sample_json(s, t)))
        if self.writer:
            self.writer.sample(s, t)

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> None:
        if self.writer:
            self.writer.skeleton(sk, source_time)

    def step(self, step: Step) -> None:
        if self.keep:
            self.queue.extend(codec.step_messages(step))
        if self.writer:
            self.writer.step(step)

    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> None:
        if self.writer:
            self.writer.robot(t, kind, decision_id, command=command, result=result,
                              simulated=simulated)


def pipeline_for(rec: Recording, calibration: PersonCalibration | None = None,
                 config: PipelineConfig | None = None) -> Pipeline:
    """The pipeline the recording was made with (or with another calibration/config)."""
    s = rec.require_session()
    try:
        cal = calibration or PersonCalibration.from_json_dict(
            s.get("calibration"), where=f"{rec.path} /session calibration")
        cfg = config or PipelineConfig.from_json(s.get("config", {}))
    except (CalibrationFileError, ValueError, TypeError) as e:
        raise RecordingError(f"{rec.path}: /session metadata unusable: {e}") from None
    return Pipeline.from_config(cal, cfg)


ProgressFn = Callable[[int, int], None]  # (bytes read, file size)


def replay(source: str | Path | Recording, *, calibration: PersonCalibration | None = None,
           config: PipelineConfig | None = None, speed: float = 0.0, check: bool = True,
           on_step: Callable[[Step], None] | None = None,
           out: str | Path | None = None, progress: ProgressFn | None = None,
           robot_done_after: float | None = None,
           sleep: Callable[[float], None] = time.sleep,
           clock: Callable[[], float] = time.monotonic) -> ReplayResult:
    """Run a recording through the pipeline. ``speed``: 0 as fast as possible, 1 real
    time (2 twice as fast...). ``check``: compare with the recorded outputs (pointless
    with another ``calibration``/``config``, which change the numbers). ``out``: write
    what the replay produced as a new recording. ``robot_done_after``: ignore the
    recorded robot events and count each decision done this many seconds after it (for
    a re-scoring, whose decisions differ from the recorded ones)."""
    if speed < 0:
        raise ValueError("speed must be >= 0")
    rec = source if isinstance(source, Recording) else Recording(source)
    pipeline = pipeline_for(rec, calibration, config)
    writer = None
    if out is not None:
        s = rec.require_session()
        clock0 = s.get("clock") or {}
        writer = RecordingWriter(out, SessionInfo(
            pipeline.calibration, pipeline.config, calibration_source=f"replay of {rec.path}",
            glove_port=s.get("glove_port"), skeleton_source=s.get("skeleton_source"),
            clock_mono=float(clock0.get("mono", 0.0)), clock_wall=float(clock0.get("wall", 0.0)),
            notes={"replayed_from": str(rec.path)},
            identify=s["identify"] if isinstance(s.get("identify"), Mapping) else None))
    produced = _Produced(writer)
    produced.keep = check
    session = Session(pipeline, produced, on_step=on_step, robot_done_after=robot_done_after)
    res = ReplayResult()
    seen_raw = False
    glove_from_samples: bool | None = None
    t0: float | None = None
    wall0 = 0.0
    last_progress = 0.0

    def mismatch(text: str) -> None:
        res.mismatches += 1
        if len(res.first_mismatches) < MAX_REPORTED:
            res.first_mismatches.append(text)

    def settle() -> None:
        """Before the next input: anything still queued was never recorded."""
        while produced.queue:
            topic, d = produced.queue.popleft()
            mismatch(f"{topic} at t={d.get('t')}: replay produced it, the recording has "
                     "nothing there")

    def is_input(m: Message) -> bool:
        nonlocal glove_from_samples
        if m.topic in (T_RAW, T_SKELETON):
            return True
        if m.topic == T_ROBOT:
            return robot_done_after is None and m.data.get("kind") in ("done", "cancel")
        if m.topic == T_SAMPLES:
            if glove_from_samples is None:
                glove_from_samples = not seen_raw
            return glove_from_samples
        return False

    try:
        for m in rec.messages():
            if progress is not None:
                now = clock()
                if now - last_progress > 0.1:
                    last_progress = now
                    progress(rec.position, rec.size)
            if m.topic == T_RAW:
                seen_raw = True
            if not is_input(m):
                if not check or m.topic not in (T_SAMPLES, "/angles", "/rula", T_DECISIONS):
                    continue
                res.compared[m.topic] = res.compared.get(m.topic, 0) + 1
                if not produced.queue:
                    mismatch(f"{m.topic} #{m.sequence} at t={m.data.get('t')}: recorded, "
                             "but replay produced nothing there")
                    continue
                topic, d = produced.queue.popleft()
                if topic != m.topic:
                    mismatch(f"{m.topic} #{m.sequence}: recorded, replay produced {topic}")
                    continue
                diff = _diff(m.data, d)
                if diff:
                    mismatch(f"{m.topic} #{m.sequence} at t={m.data.get('t')}: {diff}")
                continue
            settle()
            t = m.t
            if speed > 0:
                if t0 is None:
                    t0, wall0 = t, clock()
                wait = wall0 + (t - t0) / speed - clock()
                if wait > 0:
                    sleep(wait)
            if res.first_t is None:
                res.first_t = t
            res.last_t = t
            res.inputs[m.topic] = res.inputs.get(m.topic, 0) + 1
            issue = _feed(session, m)
            if issue:
                mismatch(issue)
    finally:
        if writer is not None:
            writer.close({"replayed_from": str(rec.path)})
    if rec.complete:
        settle()
    else:
        res.unverified_tail = len(produced.queue)
    res.complete = rec.complete
    res.damage = rec.damage
    res.steps = session.counters.steps
    res.decisions = session.counters.decisions
    res.glove_input = "samples" if glove_from_samples else "raw"
    res.decoder = session.decoder.counters
    if progress is not None:
        progress(rec.size, rec.size)
    return res


def _feed(session: Session, m: Message) -> str | None:
    """Feed one input; returns a divergence to report, if any."""
    d = m.data
    try:
        if m.topic == T_RAW:
            ev = d.get("event", "data")
            if ev == "connect":
                session.connect(float(d["t"]))
            elif ev == "data":
                session.raw(float(d["t"]), codec.raw_bytes(d))
        elif m.topic == T_SKELETON:
            session.skeleton(codec.skeleton_from_json(d), d.get("source_time"))
        elif m.topic == T_ROBOT:
            did = d.get("decision_id")
            if not isinstance(did, int):
                raise RecordError("/robot/commands: done/cancel without a decision_id")
            try:
                session.robot_done(float(d["t"]), did, cancel=d["kind"] == "cancel",
                                   simulated=bool(d.get("simulated", False)))
            except ValueError as e:
                # The replay issued other decisions than the recording: a divergence,
                # reported like any other, not a broken file.
                return f"/robot/commands #{m.sequence}: {e}"
        elif m.topic == T_SAMPLES:
            t = d.get("t")
            h, f = d.get("hand") or {}, d.get("forearm") or {}
            if t is not None and h.get("valid") and f.get("valid"):
                session.glove(float(t), h["quat"], f["quat"])
    except (KeyError, TypeError) as e:
        raise RecordError(f"{m.topic} #{m.sequence}: missing or bad field {e}") from None
    return None


def replay_json_lines(step: Step) -> list[Mapping[str, Any]]:
    """The ``--json`` output of one step: its /rula record, and the decision if any."""
    out: list[Mapping[str, Any]] = [{"topic": "/rula"} | codec.rula_json(step)]
    if step.decision is not None:
        out.append({"topic": T_DECISIONS} | codec.decision_json(step.decision))
    return out
