"""The recording's read loop (``LiveRecorder``) feeding the session on the serial read
thread, and on its own thread as before: every byte recorded once and in order, every
sample pushed, the inputs' times in order, and the transport readable again after."""

from __future__ import annotations

import os
import threading
import time
import tty
from typing import Any

import pytest

from ergoglove.cli.record import nominal_calibration
from ergoglove.pipeline import Pipeline
from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message
from ergoglove.recording import Session
from ergoglove.recording.recorder import LiveRecorder
from ergoglove.transport import SerialTransport

BLK = SampleSensor((16384, 0, 0, 0), 0xFF, Flag.VALID)


class ListSink:
    def __init__(self) -> None:
        self.raws: list[tuple[float, bytes, str, str]] = []

    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        self.raws.append((t, data, event, threading.current_thread().name))

    def sample(self, s: Any, t: float | None) -> None:
        pass

    def skeleton(self, sk: Any, source_time: float | None = None) -> None:
        pass

    def step(self, step: Any) -> None:
        pass

    def robot(self, *a: Any, **k: Any) -> None:
        pass


@pytest.mark.parametrize("in_read_thread", [True, False], ids=["read-thread", "own-thread"])
def test_every_byte_is_recorded_once_in_order(in_read_thread: bool) -> None:
    m, s = os.openpty()
    tty.setraw(s)
    path = os.ttyname(s)
    sink = ListSink()
    session = Session(Pipeline(nominal_calibration("right")), sink)
    fed_on: list[str] = []  # the thread each read was fed to the session on
    raw = session.raw

    def fed(t: float, data: bytes) -> Any:
        fed_on.append(threading.current_thread().name)
        return raw(t, data)

    session.raw = fed  # type: ignore[method-assign]
    transport = SerialTransport(path)
    transport.open()  # first: a burst into a port being opened is stale input, dropped
    rec = LiveRecorder(session, transport, in_read_thread=in_read_thread)
    worker = threading.Thread(target=rec.run, name="recording", daemon=True)
    worker.start()
    n = 1500
    wire = b"\x00" + b"".join(encode_message(Sample(i, i * 10_000, (BLK, BLK)))
                              for i in range(n))
    try:
        i, k = 0, 1
        while i < len(wire):  # pieces splitting frames everywhere, then bursts
            step = k if k < 150 else 8192
            os.write(m, wire[i:i + step])
            i += step
            k += 1
        deadline = time.monotonic() + 15
        while session.counters.samples < n and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        rec.stop()
        worker.join(5)
    try:
        data = [r for r in sink.raws if r[2] == "data"]
        assert b"".join(r[1] for r in data) == wire
        assert session.counters.samples == n and session.counters.gaps == 0
        times = [r[0] for r in sink.raws]
        assert times == sorted(times)
        assert sink.raws[0][2] == "connect"
        assert set(fed_on) == ({f"serial-rx {path}"} if in_read_thread else {"recording"})
        os.write(m, b"after")  # the handler is gone: the caller reads the port again
        got = b""
        deadline = time.monotonic() + 5
        while len(got) < 5 and time.monotonic() < deadline:
            got += transport.read(0.05)
        assert got == b"after"
    finally:
        transport.close()
        os.close(m)
        os.close(s)
