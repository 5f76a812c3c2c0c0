"""A live camera's frame is fed to the session on the source's own thread when it
arrives (recording/recorder.py), not by the glove's read thread in front of the bytes
that come after it: the glove sample does not wait for the frame's scoring. The order
of the inputs (and so every decision) is the order of their stamps, as before."""

from __future__ import annotations

import collections
import os
import threading
import time
import tty
from dataclasses import dataclass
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
