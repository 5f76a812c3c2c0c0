"""A session: the glove's bytes and the skeleton frames through the pipeline, every
input and output written to a recording - the one code path of ``record``, ``replay``
and the live loop, so a replay reproduces a recording exactly.

Why not ``GloveStream``: it stamps the bytes with its own reader thread's clock, which
is not what a recording can store; here the caller reads the transport, passes each
chunk with its receive time, and the same chunk with the same time is replayed. The
decoding is the stream layer's own (``Receiver``, ``SampleTracker``), used the way
``GloveStream`` uses it.

Order: every call is atomic (one lock) and writes its input before its outputs, and a
robot event lands only between inputs. Replay relies on both: it feeds the inputs in
file order and finds each input's outputs right behind it.

When: the sink (a recording, the monitor's state, a Foxglove view) gets each call's
records in that order, but after the call's decisions, outside the lock: the pipeline
and ``on_step`` (the robot link) run first, so encoding and writing the records delays
no decision - neither the call's own nor one of another input coming meanwhile, which
is decided while the records are written (docs/reliability.md, "Latency"); a robot
event recorded from ``on_step`` takes its place among them.
"""

from __future__ import annotations

import collections
import contextlib
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from ..ergonomics.skeleton import Skeleton
from ..pipeline import CHUNK_MIN_SAMPLES, Pipeline, Step
from ..protocol import Ack, Cmd, Identify, MalformedError, Receiver, Sample, Status
from ..stream.tracker import SampleColumns, SampleTracker
from ..stream.types import GloveSample


class Sink(Protocol):
    """Where a session's records go (a :class:`~.writer.RecordingWriter`, or a test's
    list)."""

    def raw(self, t: float, data: bytes, event: str = "data") -> None: ...
    def sample(self, s: GloveSample, t: float | None) -> None: ...
    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> None: ...
    def step(self, step: Step) -> None: ...
    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> None: ...


class GloveDecoder:
    """Wire bytes with their receive time -> samples, as ``GloveStream`` decodes them:
    the SPEC receiver, the sample tracker, an IDENTIFY after an IDENTIFY taken as a
    device restart, a reconnection resynchronising the receiver."""

    def __init__(self, synchronised: bool = False) -> None:
        self.receiver = Receiver(synchronised=synchronised)
        self.tracker = SampleTracker()
        self.identify: Identify | None = None
        self.answered: Identify | None = None  # the ACK of an IDENTIFY command (SPEC 3.4)
        self.status: Status | None = None
        self.connects = 0
        self.bytes = 0

    def connect(self) -> None:
        self.connects += 1
        if self.connects > 1:  # a reconnection: the link may start mid-frame
            self.receiver.resync()

    def feed(self, data: bytes, host_time: float) -> list[GloveSample | Identify]:
        """Samples in order, and the IDENTIFYs that restart the device between them."""
        self.bytes += len(data)
        out: list[GloveSample | Identify] = []
        for msg in self.receiver.feed(data):
            if isinstance(msg, Sample):
                out.append(self.tracker.add(msg, host_time))
            elif self._message(msg):
                out.append(msg)  # type: ignore[arg-type]
        return out

    def feed_block(self, data: bytes, host_time: float) -> list[SampleColumns | Identify]:
        """:meth:`feed` as columns (Receiver.feed_block, SampleTracker.add_block: the
        same samples, state and counters, tests/host/test_session_block.py): the read's
        samples as one SampleColumns per run between the IDENTIFYs that restart the
        device, those IDENTIFYs between them."""
        self.bytes += len(data)
        rows, others = self.receiver.feed_block(data)
        out: list[SampleColumns | Identify] = []
        a = 0
        for k, msg in others:  # each message after the k samples before it
            if k > a and isinstance(msg, Identify):
                out.append(self.tracker.add_block(rows[a:k], host_time))
                a = k
            if self._message(msg):
                out.append(msg)  # type: ignore[arg-type]
        if a < len(rows):
            out.append(self.tracker.add_block(rows[a:], host_time))
        return out

    def _message(self, msg: object) -> bool:
        """A message that is not a SAMPLE (feed's and feed_block's one rule): True for an
        IDENTIFY that restarts the device (the tracker restarted)."""
        if isinstance(msg, Identify):
            restarted = self.identify is not None
            self.identify = msg
            if restarted:
                self.tracker.device_restarted()
            return restarted
        if isinstance(msg, Status):
            self.status = msg
        elif isinstance(msg, Ack) and msg.command == Cmd.IDENTIFY:
            # an answer, not an announcement: no restart (the device was asked)
            with contextlib.suppress(MalformedError):
                self.answered = msg.identify()
        return False

    @property
    def counters(self) -> dict[str, int]:
        return self.receiver.counters.as_dict()


StepCallback = Callable[[Step], None]

# CHUNK_MIN_SAMPLES SAMPLE frames on the wire (32 bytes each: a 30-byte frame, COBS's
# overhead byte, the delimiter): a shorter read holds fewer samples than the block
# path's per-read numpy calls pay for, and takes the per-sample path.
BLOCK_MIN_BYTES = CHUNK_MIN_SAMPLES * 32


_Record = tuple[Callable[..., None], tuple[Any, ...], dict[str, Any]]


class _Call:
    """One Session call at a time (its RLock: a callback's call nests), its records
    queued in order at the end of the outermost and written after the lock is released
    (unless ``records_later``: the caller writes them)."""

    __slots__ = ("s",)

    def __init__(self, s: Session) -> None:
        self.s = s

    def __enter__(self) -> None:
        s = self.s
        s._lock.acquire()
        s._depth += 1

    def __exit__(self, *exc: object) -> None:
        s = self.s
        s._depth -= 1
        outer = s._depth == 0
        if outer and s._pending:
            s._records.extend(s._pending)
            s._pending = []
        s._lock.release()
        if outer and s._records and not s.records_later:
            s.write_records()


@dataclass
class SessionCounters:
    raw_chunks: int = 0
    samples: int = 0
    gaps: int = 0  # samples missing between received ones (sequence numbers)
    skeletons: int = 0
    steps: int = 0
    decisions: int = 0
    robot_events: int = 0


class Session:
    """Drive a :class:`Pipeline` from raw glove bytes and skeleton frames, recording.

    ``robot_done_after``: with no robot attached (plain ``record``), a decision counts as
    done this many session seconds after it was issued - recorded as a *simulated* robot
    ``done`` event, so replay sees the same. ``None``: the caller reports completion
    with :meth:`robot_done` / :meth:`robot_cancel` (a real or simulated robot).
    """

    def __init__(self, pipeline: Pipeline, sink: Sink | None = None, *,
                 on_step: StepCallback | None = None, robot_done_after: float | None = None,
                 synchronised: bool = False) -> None:
        self.pipeline = pipeline
        self.sink = sink
        self.on_step = on_step
        self.robot_done_after = robot_done_after
        self.decoder = GloveDecoder(synchronised=synchronised)
        self.counters = SessionCounters()
        self.last_t: float | None = None
        self._lock = threading.RLock()
        # The sink's records: those of the call in progress (only the lock's holder
        # touches them), then, from its end, those waiting for write_records (in order)
        self._pending: list[_Record] = []
        self._records: collections.deque[_Record] = collections.deque()
        self._sink_lock = threading.Lock()  # one writer at a time, in order
        self._depth = 0  # calls in progress on the lock holder's thread (callbacks nest)
        self._call = _Call(self)
        #: the records are written by the caller (write_records), not at each call's end:
        #: LiveRecorder, which holds a lock of its own around the calls
        self.records_later = False
        # reads of this many bytes or more (CHUNK_MIN_SAMPLES SAMPLE frames: a backlog,
        # a file) take the block path; a live read of a sample or two does not
        self.block_min_bytes = BLOCK_MIN_BYTES

    # ------------------------------------------------------------------ inputs
    def connect(self, t: float) -> None:
        """The glove link (re)connected at ``t``: call before its first bytes."""
        with self._call:
            self._due(t)
            if self.sink is not None:
                self._record(self.sink.raw, t, b"", "connect")
            self.decoder.connect()

    # ------------------------------------------------------------------ the sink's records
    def _record(self, fn: Callable[..., None], *args: Any, **kw: Any) -> None:
        """A record for the sink, kept in order until the call's decisions are made."""
        self._pending.append((fn, args, kw))

    def write_records(self) -> None:
        """Write the records of the calls made so far to the sink, in order (from any
        thread; outside the session's lock, so an input may be decided meanwhile).  A
        thread finding another writing leaves its records to it (it looks again after
        it stops) and goes on: the read thread is not held by the camera's records."""
        recs = self._records
        lock = self._sink_lock
        while recs:
            if not lock.acquire(blocking=False):
                return
            try:
                while recs:
                    fn, args, kw = recs.popleft()
                    fn(*args, **kw)
            finally:
                lock.release()

    def raw(self, t: float, data: bytes) -> list[Step]:
        """Bytes as received at session time ``t``; returns the steps they produced."""
        if not data:
            return []
        with self._call:
            return self._raw(t, data)

    def _raw(self, t: float, data: bytes) -> list[Step]:
        self._due(t)
        self.counters.raw_chunks += 1
        if self.sink is not None:
            self._record(self.sink.raw, t, data)
        if len(data) >= self.block_min_bytes:
            steps = self._raw_block(t, data)
            self.last_t = t
            return steps
        steps: list[Step] = []
        items = self.decoder.feed(data, t)
        # The read's glove kernels at once (the same outputs as one by one); each
        # sample is still pushed, emitted and recorded before the next, so a callback
        # that completes or cancels a decision acts where it did.
        samples = [s for s in items if not isinstance(s, Identify)]
        prepared = self.pipeline.prepare_samples(samples)
        i = 0
        for item in items:
            if isinstance(item, Identify):
                self.pipeline.device_restarted()
                continue
            self.counters.samples += 1
            if self.counters.samples > 1:  # the first sample has nothing to miss
                self.counters.gaps += getattr(item, "gap", 0)
            tp, step = self.pipeline.push_sample(item, prepared, i)
            i += 1
            if self.sink is not None:
                self._record(self.sink.sample, item, tp)
            if step is not None:
                self._emit(step)
                steps.append(step)
        self.last_t = t
        return steps

    def _raw_block(self, t: float, data: bytes) -> list[Step]:
        """:meth:`raw`'s work on the block path (GloveDecoder.feed_block,
        Pipeline.prepare_block, Pipeline.push_block): the same samples, steps and
        decisions in the same order to the sink and ``on_step``, built from the columns
        (SampleColumns.sample, BlockSteps.step), with the samples alike to the one
        before them not pushed through the scorer.  push_block runs ahead of the
        emission up to the next decision, which ends its call: a callback acting on a
        step's decision (the robot link, the loop: done or cancel) acts where it would
        one by one, and while a decision executes (a callback may complete or cancel it)
        the samples go one at a time.  What a callback reads of the pipeline's other
        state (counters, last_step) may be ahead by the samples of that run."""
        steps: list[Step] = []
        pipe = self.pipeline
        c = self.counters
        sink, emit, record = self.sink, self._emit, self._record
        for part in self.decoder.feed_block(data, t):
            if isinstance(part, Identify):
                pipe.device_restarted()
                continue
            block = pipe.prepare_block(part)
            n = len(part)
            i = 0
            while i < n:
                res = pipe.push_block(block, i, i + 1 if pipe.executing is not None else n)
                e = res.end
                gs = part.samples(i, e) if sink is not None else None
                gaps = part.gap[i:e].tolist()
                for j in range(i, e):
                    c.samples += 1
                    if c.samples > 1:  # the first sample has nothing to miss
                        c.gaps += gaps[j - i]
                    if gs is not None:
                        record(sink.sample, gs[j - i], block.times[j])  # type: ignore[union-attr]
                    step = res.step(j)
                    if step is not None:
                        emit(step)
                        steps.append(step)
                i = res.end
        return steps

    def glove(self, t: float, q_hand: Any, q_forearm: Any) -> Step | None:
        """A glove sample already decoded and timed (recordings without /glove/raw)."""
        with self._call:
            self._due(t)
            self.counters.samples += 1
            step = self.pipeline.push_glove(t, q_hand, q_forearm)
            if step is not None:
                self._emit(step)
            self.last_t = t
            return step

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> Step | None:
        """A skeleton frame, its ``timestamp`` on the session clock."""
        with self._call:
            t = float(sk.timestamp)
            self._due(t)
            self.counters.skeletons += 1
            if self.sink is not None:
                self._record(self.sink.skeleton, sk, source_time)
            step = self.pipeline.push_skeleton(sk)
            if step is not None:
                self._emit(step)
            self.last_t = t
            return step

    # ------------------------------------------------------------------ robot
    def robot_command(self, t: float, decision_id: int | None, command: Any = None,
                      result: Any = None) -> None:
        """Record what was sent to the robot and what it made of it (not replayed)."""
        with self._call:
            self.counters.robot_events += 1
            if self.sink is not None:
                if command is not None:
                    self._record(self.sink.robot, t, "command", decision_id, command=command)
                if result is not None:
                    self._record(self.sink.robot, t, "result", decision_id, result=result)

    def robot_done(self, t: float, decision_id: int, *, cancel: bool = False,
                   simulated: bool = False, result: Any = None) -> None:
        """The robot finished (or, ``cancel``, gave up on) ``decision_id`` at ``t``."""
        with self._call:
            self.counters.robot_events += 1
            if self.sink is not None:
                self._record(self.sink.robot, t, "cancel" if cancel else "done",
                             decision_id, result=result, simulated=simulated)
            if cancel:
                self.pipeline.robot_cancel(decision_id)
            else:
                self.pipeline.robot_done(decision_id)

    def _due(self, t: float) -> None:
        """With no robot attached: complete the executing decision once it is due."""
        if self.robot_done_after is None:
            return
        d = self.pipeline.executing
        if d is not None and t >= d.t + self.robot_done_after:
            self.robot_done(t, d.id, simulated=True)

    # ------------------------------------------------------------------ outputs
    def _emit(self, step: Step) -> None:
        self.counters.steps += 1
        if step.decision is not None:
            self.counters.decisions += 1
        if self.sink is not None:
            self._record(self.sink.step, step)
        if self.on_step is not None:
            self.on_step(step)
