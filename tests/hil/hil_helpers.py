"""Helpers for the HIL tests: a stream/device on a glove port, collecting samples."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ergoglove.device import Device
from ergoglove.protocol import Message, Status
from ergoglove.stream import GloveSample, GloveStream
from ergoglove.transport import SerialTransport

#: the ``start_glove`` fixture: ``start_glove(**GloveOptions fields) -> GloveHandle``
StartGlove = Callable[..., Any]


@dataclass
class Recorder:
    """Everything a stream delivered, with host times, for assertions afterwards."""

    samples: list[GloveSample] = field(default_factory=list)
    statuses: list[tuple[float, Status]] = field(default_factory=list)
    stale_events: list[tuple[float, bool]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_sample(self, s: GloveSample) -> None:
        with self.lock:
            self.samples.append(s)

    def on_message(self, m: Message, t: float) -> None:
        if isinstance(m, Status):
            with self.lock:
                self.statuses.append((t, m))

    def on_stale(self, stale: bool) -> None:
        self.stale_events.append((time.monotonic(), stale))

    def snapshot(self) -> list[GloveSample]:
        with self.lock:
            return list(self.samples)


def open_device(port: str, timeout: float = 1.0, stale_after: float = 0.1
                ) -> tuple[Device, Recorder]:
    transport = SerialTransport(port, backoff_initial=0.02, backoff_max=0.2)
    stream = GloveStream(transport, stale_after=stale_after)
    rec = Recorder()
    stream.add_sample_callback(rec.on_sample)
    stream.add_message_callback(rec.on_message)
    stream.add_stale_callback(rec.on_stale)
    stream.start()
    dev = Device(stream, timeout=timeout)
    stream.send(b"\x00")
    return dev, rec


def wait_until(pred: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.01)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def seq_gaps(samples: list[GloveSample]) -> list[tuple[int, int]]:
    """(seq before, seq after) wherever consecutive samples are not consecutive."""
    return [(a.seq, b.seq) for a, b in zip(samples, samples[1:], strict=False)
            if (b.seq - a.seq) % 65536 != 1]
