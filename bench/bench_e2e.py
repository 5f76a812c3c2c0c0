#!/usr/bin/env python3
"""End-to-end latency: a SAMPLE -> the assistant has decided on it, over the pty, exact.

Host path measured: SerialTransport read thread -> Receiver -> GloveStream -> callback (on
that thread) -> Pipeline.push_sample (glove clock, StreamScorer, Assistant.update) ->
verdict, with a camera skeleton every 1/30 s fed to the same pipeline on the camera's
own thread as it arrives, under the lock the glove's samples take (as LiveRecorder
feeds a live source's frames), so the assistant evaluates real frames; the samples that
came while a frame was being scored (they waited for the lock) are split from the
others. ``--camera inline``: the old place, the frame pushed on the read thread in front
of the sample it came before, for comparison.
The decider plays a robot that completes every move at once (``Pipeline.robot_done``),
so decisions keep being made and every sample takes the assistant's full path, not the
early return of "executing".

Method, one clock, nothing subtracted, figures from the first sample with both sensors
valid, median / p99 / max:
- glove-sim (``--clock-monotonic``: t_us is the host's CLOCK_MONOTONIC; ``--tx-log``: when
  it queued and wrote each frame): frame written (write() called with its last byte) ->
  decided, and the host-added part, bytes read by the transport's thread -> decided,
  each also against the goals of issue 18 (p99 < 1.5 ms and < 0.5 ms); the breakdown
  per stage (bench/latency_stages.py) printed and written into the results file, with
  the machine's load; in a run of its own (its stamps are inside the window they split,
  so the headline's run has none but the two it is measured by), the read thread's wall
  time split from its own CPU time (``thread_time_ns``) between its read, the callback,
  the assistant called and the decision (latency_stages.CPU_SEGMENTS: off the CPU =
  preempted or waiting for the GIL or the lock, on it = our code), with that run's
  host-added beside it; beside them the pty's floor (bench/c/pty_floor.c, no Python), the
  garbage collector's pauses during the run and the samples they fell in, the same
  path run again with the read thread at SCHED_FIFO (``SerialTransport(realtime=True)``)
  beside the floor with its C reader at SCHED_FIFO, the same
  path run again beside a thread drawing 5 ms in every 50 ms at Python's default switch
  interval and at the read thread's (transport/switch.py), and again with the camera
  frame in its old place (``--camera inline``), and the host path alone in this
  process (no pty), frames handed to it back to back and one per 10 ms (the thread
  sleeping between, and interleaved with that, spinning between), no camera;
  and ``record``'s path, the one the CLI's record/monitor/station and the live loop
  take (recording/session.py's Session writing an MCAP recording with its Foxglove
  channels, 'done' = ``on_step``, where the robot link takes a decision): alone in
  process one per 10 ms, and over glove-sim (LiveRecorder on the read thread, a live
  camera at 30 Hz) with the records written after the decisions and, for comparison,
  each where it is made (the order before issue 18);
- baseline (same run, same host path): a Python writer puts the frames on a pty at 100 Hz,
  stamping each write: written -> decided, and its host-added part likewise;
- ``--qemu``: the STM32F405 image under QEMU (its clock is QEMU's, not the host's, so only
  the host-added part is exact and only that is reported).

    python bench/bench_e2e.py [--seconds S] [--qemu] [--json PATH]
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tempfile
import threading
import time
import tty
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))
sys.path.insert(0, str(ROOT / "tests" / "recording"))
sys.path.insert(0, str(ROOT / "tests" / "hil_qemu"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import rec_synth  # noqa: E402
import synth  # noqa: E402

from common import Figure, report, write_paced_samples  # noqa: E402
from ergoglove.cli.sim_glove import SimGlove  # noqa: E402
from ergoglove.pipeline import Pipeline  # noqa: E402
from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message  # noqa: E402
from ergoglove.stream import GloveSample, GloveStream  # noqa: E402
from ergoglove.stream.cadence import ReadCadence  # noqa: E402
from ergoglove.transport import HandedTransport, SerialTransport  # noqa: E402
from ergoglove.transport.switch import READ_THREAD_SWITCH_INTERVAL  # noqa: E402
from latency_stages import (  # noqa: E402
    DRAWING,
    FLOOR,
    FLOOR_FIFO,
    HOT,
    INLINE,
    REALTIME,
    RECORD,
    SESSION_SPACED,
    SPACED,
    SPACED_SPIN,
    STAMPED,
    Stamps,
    breakdown,
    cpu_split,
    gc_pauses,
    load,
    print_breakdown,
    pty_floor,
    read_tx_log,
    summary_ms,
    windows,
)

POSE = {"abduction": 35.0, "elbow": 90.0}
_wall_ns, _cpu_ns = time.perf_counter_ns, time.thread_time_ns  # CLOCK_MONOTONIC, the thread's


class StampedSerial(SerialTransport):
    """SerialTransport whose read thread also stamps when its read returned, on the wall
    clock (perf_counter_ns: CLOCK_MONOTONIC, as time.monotonic) and on its own CPU
    clock (thread_time_ns), for latency_stages.CPU_SEGMENTS. Plain ints, no object per
    read: the stamps must not feed the garbage collector the path is measured under."""

    rx_wall = rx_cpu = 0

    def _read_available(self, port: Any) -> tuple[bytes, float]:
        got = super()._read_available(port)
        self.rx_wall = _wall_ns()
        self.rx_cpu = _cpu_ns()
        return got


class Decider:
    """The host's path behind the stream: pipeline + assistant, one verdict per sample,
    as a consumer runs it: no stamp inside the measured window but the two it is
    measured by (the transport's receive time and ``decided``).  :class:`StampedDecider`
    adds the breakdown's."""

    def __init__(self, camera: str = "thread") -> None:
        self.camera = camera
        cal, self._glove = rec_synth.calibration()
        self.pipe = Pipeline(cal)
        self._sk = synth.skeleton(timestamp=0.0, arm="right", **POSE)
        self._next_sk = 0.0
        self._frame: Any = None  # the camera's next frame, pushed once its time has come
        self._pushed: Any = None
        self.transport: SerialTransport | None = None  # its last_rx_time: when read
        self.out: list[Stamps] = []
        self.decisions = 0
        self.frames = 0
        self.lock = threading.Lock()  # the stamps
        self.pipe_lock = threading.Lock()  # the pipeline: one input at a time
        self._stop = threading.Event()
        self._camera: threading.Thread | None = None
        self.cadence = ReadCadence()  # the camera's frames between two glove reads

    def quats(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        qh, qf = self._glove.for_pose(synth.body_points(arm="right", **POSE), "right")
        return (tuple(round(float(v) * 16384) for v in qh),
                tuple(round(float(v) * 16384) for v in qf))

    def start_camera(self) -> None:
        if self.camera == "thread":
            self._camera = threading.Thread(target=self._camera_run, name="camera",
                                            daemon=True)
            self._camera.start()

    def stop_camera(self) -> None:
        self._stop.set()
        if self._camera is not None:
            self._camera.join(2.0)

    def _camera_run(self) -> None:
        """A frame every 1/30 s, built on this thread as a source builds it, stamped and
        fed under the pipeline's lock between two glove reads (LiveRecorder._on_frame,
        stream/cadence.py)."""
        t_next = time.monotonic()
        while not self._stop.wait(max(0.0, t_next - time.monotonic())):
            frame = type(self._sk)(self._sk.positions, timestamp=0.0, camera=self._sk.camera)
            with self.cadence.camera_frame(self.pipe_lock):
                frame = type(frame)(frame.positions, timestamp=time.monotonic(),
                                    camera=frame.camera)
                self._push_frame(frame)
            t_next += 1 / 30

    def _push_frame(self, frame: Any) -> None:
        step = None
        with contextlib.suppress(ValueError):
            step = self.pipe.push_skeleton(frame)
        self.frames += 1
        if step is not None and step.decision is not None:
            self.decisions += 1
            self.pipe.robot_done(step.decision.id)

    def on_sample(self, s: GloveSample) -> None:
        if self.camera == "thread":
            self._on_sample_camera_thread(s)
        else:
            self._on_sample_inline(s)

    def _done_stamps(self) -> tuple[int, int]:
        """The breakdown's stamps at the decision (StampedDecider); none here."""
        return 0, 0

    def _on_sample_camera_thread(self, s: GloveSample) -> None:
        held = not self.pipe_lock.acquire(blocking=False)  # a frame is being scored
        if held:
            self.pipe_lock.acquire()
        try:
            _, step = self.pipe.push_sample(s)  # scored, then the assistant decides
            decided = time.monotonic()
            done_wall, done_cpu = self._done_stamps()
            if step is not None and step.decision is not None:
                self.decisions += 1
                self.pipe.robot_done(step.decision.id)  # the move is done: decide again
        finally:
            self.pipe_lock.release()
        self.cadence.read_done(s.host_time)  # decided: a camera frame waiting goes
        self._stamp(s, decided, held, done_wall, done_cpu)

    def _stamp(self, s: GloveSample, decided: float, behind: bool, done_wall: int = 0,
               done_cpu: int = 0) -> None:
        if not self.out and not (s.hand.valid and s.forearm.valid):
            return  # the sensors still booting: figures start at the first valid sample
        tr = self.transport
        assert tr is not None and tr.last_rx_time is not None
        wall, cpu = self._cpu_stamps(done_wall, done_cpu)
        with self.lock:
            self.out.append(Stamps(s.seq, s.raw.t_us, self.transport.last_rx_time,
                                   s.host_time, decided, behind_frame=behind,
                                   wall_ns=wall, cpu_ns=cpu))  # type: ignore[arg-type]

    def _on_sample_inline(self, s: GloveSample) -> None:
        now = time.monotonic()
        taken = now >= self._next_sk
        self._pushed = self._frame if taken else None
        if self._pushed is not None:  # the camera's frame has come: in first
            with contextlib.suppress(ValueError):
                self.pipe.push_skeleton(self._pushed)
        _, step = self.pipe.push_sample(s)  # scored, then the assistant decides (or not)
        decided = time.monotonic()
        done_wall, done_cpu = self._done_stamps()
        if taken:  # the camera's next frame, at 30 Hz on the host clock, built as a source
            self._next_sk = now + 1 / 30  # builds it: on its own time, not the pipeline's
            self._frame = type(self._sk)(self._sk.positions, timestamp=self._next_sk,
                                         camera=self._sk.camera)
        if step is not None and step.decision is not None:
            self.decisions += 1
            self.pipe.robot_done(step.decision.id)  # the move is done: decide again
        self._stamp(s, decided, taken and self._pushed is not None, done_wall, done_cpu)

    def _cpu_stamps(self, done_wall: int, done_cpu: int) -> tuple[Any, Any]:
        return None, None


class StampedDecider(Decider):
    """:class:`Decider` with the breakdown's stamps on the read thread's wall clock and
    CPU clock at the sample callback, at the assistant's call ("scored") and at the
    decision (with StampedSerial's at the read: latency_stages.CPU_SEGMENTS).  They
    are inside the window they split (three thread_time_ns system calls, a wrapper
    around the assistant), so its host-added figure is a row of its own, not the
    headline's."""

    def __init__(self, camera: str = "thread") -> None:
        super().__init__(camera)
        # the assistant called, per thread (the camera's calls it too): "scored"
        self._scored = tl = threading.local()
        self._cb_wall = self._cb_cpu = 0  # the sample callback's stamps (read thread)
        update = self.pipe.assistant.update

        def stamped_update(frame: Any, now: float | None = None) -> Any:
            tl.wall = _wall_ns()
            tl.cpu = _cpu_ns()
            return update(frame, now)

        self.pipe.assistant.update = stamped_update  # type: ignore[method-assign]

    def on_sample(self, s: GloveSample) -> None:
        self._cb_wall = _wall_ns()  # the read thread's alone: the camera's never stamps
        self._cb_cpu = _cpu_ns()
        self._scored.wall = None  # a sample not scored has none
        super().on_sample(s)

    def _done_stamps(self) -> tuple[int, int]:
        return _wall_ns(), _cpu_ns()

    def _cpu_stamps(self, done_wall: int, done_cpu: int) -> tuple[Any, Any]:
        tr, sc = self.transport, self._scored
        if isinstance(tr, StampedSerial) and done_wall and sc.wall is not None:
            return ((tr.rx_wall, self._cb_wall, sc.wall, done_wall),
                    (tr.rx_cpu, self._cb_cpu, sc.cpu, done_cpu))
        return None, None


#: the thread beside the host path in the switch-interval rows: a monitor's drawing
DRAW_MS, DRAW_EVERY_MS = 5.0, 50.0


def _drawing(stop: threading.Event) -> None:
    """Pure Python for DRAW_MS in every DRAW_EVERY_MS, holding the GIL as a view's
    rendering does (rich's layout of the monitor)."""
    while not stop.wait((DRAW_EVERY_MS - DRAW_MS) * 1e-3):
        end, x = time.perf_counter() + DRAW_MS * 1e-3, 0
        while time.perf_counter() < end:
            x += 1


def stream_on(port: str, seconds: float, synchronised: bool = True,
              before: Callable[[], None] | None = None, camera: str = "thread",
              switch_interval: float = READ_THREAD_SWITCH_INTERVAL,
              drawing: bool = False, realtime: bool = False, stamped: bool = False) -> Decider:
    """The host path over ``port`` for ``seconds``; ``stamped``: with the breakdown's
    stamps on the read thread (StampedDecider, StampedSerial)."""
    d = StampedDecider(camera) if stamped else Decider(camera)
    tr = StampedSerial if stamped else SerialTransport
    d.transport = tr(port, switch_interval=switch_interval, realtime=realtime)
    stream = GloveStream(d.transport, synchronised=synchronised)
    stream.add_sample_callback(d.on_sample)
    stream.start()
    d.start_camera()
    draw = threading.Thread(target=_drawing, args=(d._stop,), name="drawing", daemon=True)
    if drawing:
        draw.start()
    try:
        if before is not None:
            before()
        time.sleep(seconds)
    finally:
        d.stop_camera()
        if drawing:
            draw.join(2.0)
        stream.close()
    return d


def in_process(n: int, gap_s: float, spin: bool = False) -> list[float]:
    """The host path alone, no pty, no other process: frames handed to the stream's data
    handler one after another (``gap_s`` = 0: back to back, the caches warm) or one per
    ``gap_s`` (as the glove sends them: the process sleeps between, other processes run;
    ``spin``: it busy-waits between instead, so its core is never idle and never given
    to other work), no camera; bytes handed -> decided, seconds."""
    d = Decider("inline")
    d._next_sk = float("inf")  # no camera frame: the glove's path alone
    qh, qf = d.quats()
    blk_h = SampleSensor(qh, 0xFF, Flag.VALID)  # type: ignore[arg-type]
    blk_f = SampleSensor(qf, 0xFF, Flag.VALID)  # type: ignore[arg-type]
    tr = HandedTransport("in-process")
    d.transport = tr  # type: ignore[assignment]
    stream = GloveStream(tr, synchronised=True)
    stream.add_sample_callback(d.on_sample)
    stream.start()
    warm = 200
    try:
        for i in range(warm + n):
            if gap_s and spin:
                until = time.monotonic() + gap_s
                while time.monotonic() < until:
                    pass
            elif gap_s:
                time.sleep(gap_s)
            frame = encode_message(Sample(i, i * 10_000, (blk_h, blk_f)))
            handler = tr.handler
            assert handler is not None
            t = time.monotonic()
            tr.last_rx_time = t
            handler(t, frame)
    finally:
        stream.close()
    with d.lock:
        return [r.done - r.rx for r in d.out[warm:]]


class _Camera:
    """A live skeleton source (LiveRecorder's ``live`` kind) at 30 Hz: each frame built
    on the source's thread as it comes, the synthetic pose's."""

    live = True
    ended = False

    def __init__(self, sk: Any) -> None:
        self._sk = sk
        self._next = 0.0

    def open(self) -> None:
        self._next = time.monotonic()

    def close(self) -> None:
        pass

    def recv(self, timeout: float) -> Any:
        wait = self._next - time.monotonic()
        if wait > timeout:
            time.sleep(timeout)
            return None
        time.sleep(max(0.0, wait))
        self._next += 1 / 30
        return type(self._sk)(self._sk.positions, timestamp=0.0, camera=self._sk.camera)


def record_on(port: str, seconds: float, tmp: Path, at_once: bool = False) -> list[Stamps]:
    """``record``'s path over the port: LiveRecorder feeding a Session on the serial
    read thread, writing an MCAP recording (Foxglove channels too), a live camera at
    30 Hz on its own thread; ``on_step`` (where the robot link takes a decision)
    completes each move at once. Stamps of every glove step, 'done' = on_step called.
    ``at_once``: each record written when it is made (before the decision: the order
    before issue 18), for comparison."""
    from ergoglove.recording.recorder import LiveRecorder
    from ergoglove.recording.session import Session
    from ergoglove.recording.writer import RecordingWriter

    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal)
    w = RecordingWriter(tmp / "record.mcap", rec_synth.session_info(), fsync=False)
    tr = StampedSerial(port)
    cur: list[GloveSample] = []
    push = pipe.push_sample

    def pushed(s: GloveSample, *a: Any) -> Any:  # the sample whose step on_step gets
        cur[:] = [s]
        return push(s, *a)

    pipe.push_sample = pushed  # type: ignore[method-assign]
    rows: list[Stamps] = []

    def on_step(step: Any) -> None:
        done = time.monotonic()
        if step.decision is not None:
            session.robot_done(step.t, step.decision.id)  # the move is done: decide again
        if step.kind != "glove" or not cur:
            return
        s = cur[0]
        if rows or (s.hand.valid and s.forearm.valid):
            assert tr.last_rx_time is not None
            rows.append(Stamps(s.seq, s.raw.t_us, tr.last_rx_time, s.host_time, done))

    session = Session(pipe, w, on_step=on_step)
    if at_once:
        session._record = lambda fn, *a, **kw: fn(*a, **kw)  # type: ignore[method-assign]
    rec = LiveRecorder(session, tr, skeletons=_Camera(
        synth.skeleton(timestamp=0.0, arm="right", **POSE)))
    th = threading.Thread(target=rec.run, name="record", daemon=True)
    th.start()
    try:
        time.sleep(seconds)
    finally:
        rec.stop()
        th.join(5.0)
        tr.close()
        w.close()
    return rows


def in_process_session(n: int, gap_s: float, tmp: Path) -> list[float]:
    """``record``'s path alone (recording/session.py's Session writing an MCAP recording
    with its Foxglove channels, as LiveRecorder feeds it on the read thread), no pty, no
    camera: a frame handed to ``Session.raw`` one per ``gap_s`` -> ``on_step`` called with
    its step (where the robot link takes a decision), seconds.  Every step is stamped,
    decision or not: each takes the same path to ``on_step``."""
    from ergoglove.recording.session import Session
    from ergoglove.recording.writer import RecordingWriter

    cal, glove = rec_synth.calibration()
    d = Decider("inline")
    qh, qf = d.quats()
    blk_h = SampleSensor(qh, 0xFF, Flag.VALID)  # type: ignore[arg-type]
    blk_f = SampleSensor(qf, 0xFF, Flag.VALID)  # type: ignore[arg-type]
    w = RecordingWriter(tmp / "session.mcap", rec_synth.session_info(), fsync=False)
    out: list[float] = []
    pipe = Pipeline(cal)

    def on_step(step: Any) -> None:
        out.append(time.monotonic())
        if step.decision is not None:
            session.robot_done(step.t, step.decision.id)  # the move done: decide again

    session = Session(pipe, w, on_step=on_step, synchronised=True)
    warm = 200
    handed: list[float] = []
    try:
        for i in range(warm + n):
            if gap_s:
                time.sleep(gap_s)
            frame = encode_message(Sample(i, i * 10_000, (blk_h, blk_f)))
            t = time.monotonic()
            handed.append(t)
            k = len(out)
            session.raw(t, frame)
            if len(out) == k:
                out.append(math.nan)
    finally:
        w.close()
    return [b - a for a, b in zip(handed[warm:], out[warm:], strict=True)]


def host_added(d: Decider) -> list[float]:
    """Bytes read by the transport's thread -> decided, per sample, seconds."""
    with d.lock:
        rows = list(d.out)
    if not rows:
        raise SystemExit("no valid samples received")
    return [r.done - r.rx for r in rows]


def baseline(seconds: float, camera: str = "thread") -> tuple[list[float], list[float]]:
    """Exact: a Python writer on a pty, stamping each write; the same host path."""
    master, slave = os.openpty()
    tty.setraw(slave)
    written: dict[int, float] = {}
    d = Decider(camera)
    qh, qf = d.quats()
    blk_h = SampleSensor(qh, 0xFF, Flag.VALID)  # type: ignore[arg-type]
    blk_f = SampleSensor(qf, 0xFF, Flag.VALID)  # type: ignore[arg-type]
    d.transport = SerialTransport(os.ttyname(slave))
    stream = GloveStream(d.transport, synchronised=False)
    stream.add_sample_callback(d.on_sample)
    stream.start()
    d.start_camera()
    try:
        time.sleep(0.2)
        write_paced_samples(master, seconds, blk_h, blk_f, written)
    finally:
        d.stop_camera()
        stream.close()
        os.close(master)
        os.close(slave)
    with d.lock:
        rows = [r for r in d.out if r.seq in written]
    return [r.done - written[r.seq] for r in rows], [r.done - r.rx for r in rows]


@contextlib.contextmanager
def glove_sim(tx_log: Path) -> Iterator[str]:
    with tempfile.TemporaryDirectory() as tmp:
        d = Decider()
        args = []
        for name, q in zip(("hand", "forearm"), d.quats(), strict=True):
            f = Path(tmp) / f"{name}.motion"
            line = " ".join(f"{v / 16384:.9f}" for v in q)
            f.write_text(f"0 {line}\n100000 {line}\n")
            args += [f"--motion-{name}", str(f)]
        with SimGlove([*args, "--clock-monotonic", "--tx-log", str(tx_log)]) as sim:
            yield sim.port


@dataclass
class _QemuOptions:
    rate: int | None = None
    seq0: int | None = None
    t0_us: int | None = None
    faults: list[str] = field(default_factory=list)
    link_drop: str | None = None
    truth: bool = False
    store: Path | None = None
    seed: int | None = None
    timing_seed: int | None = None  # the datasheet's typical chip timings


@contextlib.contextmanager
def qemu() -> Iterator[str]:
    import qemu_glove

    why = qemu_glove.missing_tools()
    if why:
        raise SystemExit(f"QEMU glove unavailable: {why} (or pass --no-qemu)")
    qemu_glove.build_image()
    with tempfile.TemporaryDirectory() as tmp:
        g = qemu_glove.QemuGlove(_QemuOptions(), Path(tmp))
        try:
            yield g.port
        finally:
            g.stop()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # 30 s: the p99 of ~3000 samples, not of ~1000 (the 10th worst sample moved by
    # tens of microseconds between runs); the other rows run 5 s
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--qemu", action="store_true", help="also the STM32F405 image (host part)")
    ap.add_argument("--no-qemu", action="store_true", help=argparse.SUPPRESS)  # the old default
    ap.add_argument("--json", type=Path)
    ap.add_argument("--camera", choices=("thread", "inline"), default="thread",
                    help="where the camera frames are scored (inline: the old place)")
    a = ap.parse_args()
    load_before = load()
    b_tot, b_host = baseline(a.seconds, a.camera)
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "tx.log"
        with glove_sim(log) as port, gc_pauses() as gcs:
            d = stream_on(port, a.seconds + 1.5, camera=a.camera)
            during = load()
        with d.lock:
            parts = breakdown(list(d.out), read_tx_log(log))  # glove-sim has exited
            gcs.add_to(parts, list(d.out))
            parts.update(windows(list(d.out)))
    with tempfile.TemporaryDirectory() as tmp:  # the read thread's CPU split: its stamps
        with glove_sim(Path(tmp) / "tx.log") as port:
            ds = stream_on(port, min(a.seconds, 5.0) + 1.5, camera=a.camera, stamped=True)
        with ds.lock:
            cpu = cpu_split(list(ds.out))
        parts[STAMPED] = host_added(ds)
    parts[FLOOR] = pty_floor(a.seconds)
    parts[FLOOR_FIFO] = pty_floor(min(a.seconds, 5.0), fifo=True)
    with tempfile.TemporaryDirectory() as tmp:  # the read thread at SCHED_FIFO
        with glove_sim(Path(tmp) / "tx.log") as port:
            dr = stream_on(port, min(a.seconds, 5.0) + 1.5, camera=a.camera, realtime=True)
        rt = breakdown(list(dr.out), read_tx_log(Path(tmp) / "tx.log"))
    assert dr.transport is not None
    if dr.transport.realtime_active:  # refused: the rows say none (and why, below)
        for row, stage in zip(REALTIME, ("write() -> read by the transport thread (pty, "
                                         "scheduling)", "frame written -> done",
                                         "host-added: read by the transport -> done"),
                              strict=True):
            parts[row] = rt[stage]
    else:
        for row in REALTIME:
            parts[row] = []
        print(f"read thread at SCHED_FIFO: {dr.transport.realtime_error}")
    for interval, rows in DRAWING.items():  # the GIL: a drawing thread beside the path
        with tempfile.TemporaryDirectory() as tmp:
            with glove_sim(Path(tmp) / "tx.log") as port:
                dd = stream_on(port, min(a.seconds, 5.0) + 1.5, camera=a.camera,
                               switch_interval=interval, drawing=True)
            drawn = breakdown(list(dd.out), read_tx_log(Path(tmp) / "tx.log"))
        for row, stage in zip(rows, ("frame written -> done",
                                     "host-added: read by the transport -> done"),
                              strict=True):
            parts[row] = drawn[stage]
    parts[HOT] = in_process(2000, 0.0)
    parts[SPACED], parts[SPACED_SPIN] = [], []
    for _ in range(3):  # interleaved: the machine's phase moves by the minute
        parts[SPACED] += in_process(100, 0.01)
        parts[SPACED_SPIN] += in_process(100, 0.01, spin=True)
    with tempfile.TemporaryDirectory() as tmp:
        parts[SESSION_SPACED] = in_process_session(300, 0.01, Path(tmp))
    for at_once, rows in RECORD.items():  # record's path over glove-sim
        with tempfile.TemporaryDirectory() as tmp:
            with glove_sim(Path(tmp) / "tx.log") as port:
                recd = record_on(port, min(a.seconds, 5.0) + 1.5, Path(tmp), at_once)
            got = breakdown(recd, read_tx_log(Path(tmp) / "tx.log"))
        for row, stage in zip(rows, ("frame written -> done",
                                     "host-added: read by the transport -> done"),
                              strict=True):
            parts[row] = got[stage]
    if a.camera == "thread":  # the camera frame's old place, for comparison
        with tempfile.TemporaryDirectory() as tmp, glove_sim(Path(tmp) / "tx.log") as port:
            di = stream_on(port, min(a.seconds, 5.0) + 1.5, camera="inline")
        parts[INLINE] = [r.done - r.rx for r in di.out if r.behind_frame]
    parts.update(cpu)
    if not parts["frame written -> done"]:
        raise SystemExit("no received sample is in glove-sim's --tx-log")
    load_after = load()
    table = print_breakdown(f"breakdown over {len(parts['frame written -> done'])} glove-sim "
                            "samples, 'done' = the assistant decided", parts, load_before,
                            load_after)
    s_tot, s_host = table["frame written -> done"], \
        table["host-added: read by the transport -> done"]
    b, bh = summary_ms(b_tot), summary_ms(b_host)
    cmd = "python bench/bench_e2e.py"
    base = "a Python writer on the same pty and host path, write -> decision (exact)"
    what = "end to end, glove-sim frame written -> assistant decision (exact, one clock)"
    host = "end to end, host-added (bytes read by the transport -> decision), glove-sim"
    key = {"median": "median_ms", "p99": "p99_ms", "max": "max_ms"}
    figures = [Figure(f"{what}, {stat}", s_tot[k], "ms", f"{base}, {stat}", b[k], "lower",
                      cmd) for stat, k in key.items()]
    figures += [
        Figure(f"{host}, p99", s_host["p99_ms"], "ms",
               "the same for the Python writer's frames, p99", bh["p99_ms"], "lower", cmd),
        Figure(f"{what}, p99, against the goal of issue 18", s_tot["p99_ms"], "ms",
               "goal of issue 18", 1.5, "lower", cmd),
        Figure(f"{host}, p99, against the goal of issue 18", s_host["p99_ms"], "ms",
               "goal of issue 18", 0.5, "lower", cmd),
    ]
    if a.qemu:
        with qemu() as port:
            dq = stream_on(port, a.seconds + 1.5)
        q_host = summary_ms(host_added(dq))
        figures.append(Figure(
            "end to end, host-added (bytes read by the transport -> decision), STM32F405 "
            "image under QEMU, p99", q_host["p99_ms"], "ms",
            "the same for the Python writer's frames, p99", bh["p99_ms"], "lower", cmd))
    text = f"{load_before} before, {during} during the glove-sim run, {load_after} after"
    details = {f.name: {"load": os.getloadavg()[0], "load_text": text} for f in figures}
    for f in figures[-2:] if not a.qemu else figures[-3:-1]:
        details[f.name]["breakdown_ms"] = table
    report(figures, str(a.json) if a.json else None, details)
    gens = [sum(g == k for _, _, g in gcs.pauses) for k in range(3)]
    cs = d.cadence.stats
    print(f"glove-sim: {len(d.out)} samples, {d.decisions} decisions (each move completed "
          f"at once), {d.frames} camera frames ({cs.yielded} waited for a glove read due, "
          f"{1e3 * cs.waited_s:.2f} ms in all, longest {1e3 * cs.max_wait_s:.3f} ms), "
          f"garbage collections by generation {gens}; "
          "baseline write -> decision "
          + " / ".join(f"{b[k]:.3f}" for k in key.values()) + " ms, its host part "
          + " / ".join(f"{bh[k]:.3f}" for k in key.values()) + f" ms ({load_after})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
