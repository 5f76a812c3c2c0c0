"""A live camera's frame is fed to the session on the source's own thread when it
arrives (recording/recorder.py), not by the glove's read thread in front of the bytes
that come after it: the glove sample does not wait for the frame's scoring. The order
of the inputs (and so every decision) is the order of their stamps, as before."""

from __future__ import annotations

import collections
import os
import sys
import threading
import time
import tty
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message
from ergoglove.recording.recorder import LiveRecorder
from ergoglove.transport import SerialTransport

BLK = SampleSensor((16384, 0, 0, 0), 0xFF, Flag.VALID)


@dataclass(frozen=True)
class Frame:
    timestamp: float


class LiveSource:
    """A live skeleton source (``recv(timeout)``), fed by the test."""

    live = True
    ended = False

    def __init__(self) -> None:
        self.q: collections.deque[Frame] = collections.deque()
        self.cv = threading.Condition()

    def open(self) -> None:
        pass

    def push(self, f: Frame) -> None:
        with self.cv:
            self.q.append(f)
            self.cv.notify()

    def recv(self, timeout: float) -> Frame | None:
        with self.cv:
            self.cv.wait_for(lambda: bool(self.q), timeout)
            return self.q.popleft() if self.q else None


class Inputs:
    """The session's inputs as LiveRecorder gives them: (kind, time, thread)."""

    def __init__(self) -> None:
        self.log: list[tuple[str, float, str]] = []
        self.cv = threading.Condition()

    def _add(self, kind: str, t: float) -> None:
        with self.cv:
            self.log.append((kind, t, threading.current_thread().name))
            self.cv.notify_all()

    def connect(self, t: float) -> None:
        self._add("connect", t)

    def raw(self, t: float, data: bytes) -> list[Any]:
        self._add("raw", t)
        return []

    def skeleton(self, sk: Frame, source_time: float | None = None) -> None:
        self._add("skeleton", sk.timestamp)

    def wait(self, kind: str, n: int) -> bool:
        with self.cv:
            return self.cv.wait_for(
                lambda: sum(k == kind for k, _, _ in self.log) >= n, 5.0)


def test_the_frame_is_fed_on_its_own_thread_on_arrival_before_the_glove_bytes() -> None:
    m, s = os.openpty()
    tty.setraw(s)
    path = os.ttyname(s)
    src, inputs = LiveSource(), Inputs()
    transport = SerialTransport(path)
    transport.open()
    rec = LiveRecorder(inputs, transport, skeletons=src)  # type: ignore[arg-type]
    # a read loop that never ticks: only the source's thread can feed the frame
    rec.read_timeout = 30.0
    worker = threading.Thread(target=rec.run, name="recording", daemon=True)
    worker.start()
    try:
        time.sleep(0.1)
        src.push(Frame(123.0))  # no glove byte has come, none will before it is fed
        assert inputs.wait("skeleton", 1)
        os.write(m, b"\x00" + encode_message(Sample(1, 10_000, (BLK, BLK))))
        assert inputs.wait("raw", 1)
        src.push(Frame(124.0))
        assert inputs.wait("skeleton", 2)
    finally:
        rec.stop()
        worker.join(5)
    try:
        late = len(inputs.log)
        src.push(Frame(125.0))  # after the recording: the session is not fed
        time.sleep(0.3)
        assert len(inputs.log) == late
        kinds = [(k, th) for k, _, th in inputs.log if k != "connect"]
        assert kinds == [("skeleton", "skeleton-source"), ("raw", f"serial-rx {path}"),
                         ("skeleton", "skeleton-source")]
        times = [t for _, t, _ in inputs.log]
        assert times == sorted(times)  # stamped inside the lock: file order is time order
    finally:
        transport.close()
        os.close(m)
        os.close(s)


def test_live_frames_on_their_thread_record_a_session_that_replays_exactly(
        tmp_path: Path) -> None:
    """The glove's bytes over a pty on the read thread, a live camera's frames on the
    source's thread, both at their own pace: the recording replays exactly (every score
    and decision the live session made is the one its inputs, in file order, give)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
    import rec_synth  # type: ignore[import-not-found]

    from ergoglove.pipeline import Pipeline
    from ergoglove.recording import Session
    from ergoglove.recording.replay import replay
    from ergoglove.recording.writer import RecordingWriter, SessionInfo

    cal, _ = rec_synth.calibration()
    out = tmp_path / "live.mcap"
    pipeline = Pipeline(cal)
    writer = RecordingWriter(out, SessionInfo(cal, pipeline.config))
    session = Session(pipeline, writer, robot_done_after=0.3)
    m, s = os.openpty()
    tty.setraw(s)
    transport = SerialTransport(os.ttyname(s))
    transport.open()
    src = LiveSource()
    rec = LiveRecorder(session, transport, skeletons=src)
    worker = threading.Thread(target=rec.run, name="recording", daemon=True)
    worker.start()
    try:
        time.sleep(0.1)
        t0 = time.monotonic()
        frames = 0
        for kind, t, x in rec_synth.events(1.0, t0=0.0):
            time.sleep(max(0.0, t0 + t - time.monotonic()))
            if kind == "raw":
                os.write(m, x)
            else:
                src.push(x)
                frames += 1
        deadline = time.monotonic() + 10  # a loaded machine: every frame fed first
        while session.counters.skeletons < frames and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.05)
    finally:
        rec.stop()
        worker.join(5)
        transport.close()
        os.close(m)
        os.close(s)
    writer.close()
    assert session.counters.skeletons == frames and session.counters.samples >= 60
    r = replay(out)
    assert r.exact, r.first_mismatches
    assert r.decisions == session.counters.decisions
