"""GloveStream deciding on the transport's read thread (``in_read_thread``, the default
over a serial port) and on its own thread: the same samples, none dropped, duplicated
or reordered under a burst; and with the read thread stuck in a slow consumer, the
stream still turns stale within a second and loses nothing once it comes back."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import pytest

from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message
from ergoglove.stream import GloveSample, GloveStream
from ergoglove.transport import SerialTransport

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))
from host_fakes import raw_pty  # noqa: E402 (the path above first)

BLK = SampleSensor((16384, 0, 0, 0), 0xFF, Flag.VALID)


def frame(i: int) -> bytes:
    return encode_message(Sample(i & 0xFFFF, (i * 10_000) & 0xFFFFFFFF, (BLK, BLK)))


@pytest.mark.parametrize("in_read_thread", [True, False], ids=["read-thread", "hand-off"])
def test_a_burst_is_delivered_once_each_and_in_order(in_read_thread: bool) -> None:
    m, s, path = raw_pty()
    stream = GloveStream(SerialTransport(path), synchronised=False,
                         in_read_thread=in_read_thread)
    got: list[int] = []
    threads: set[str] = set()
    done = threading.Event()
    n = 3000

    def on_sample(x: GloveSample) -> None:
        got.append(x.index)
        threads.add(threading.current_thread().name)
        if len(got) == n:
            done.set()

    stream.add_sample_callback(on_sample)
    it = stream.samples(timeout=10)
    stream.start()
    try:
        wire = b"\x00" + b"".join(frame(i) for i in range(n))
        i, k = 0, 1
        while i < len(wire):  # pieces that split frames everywhere, then big bursts
            step = k if k < 200 else 16384
            os.write(m, wire[i:i + step])
            i += step
            k += 1
        assert done.wait(15), len(got)
        assert got == list(range(n))
        assert [next(it).index for _ in range(n)] == list(range(n))  # the iterator too
        c = stream.counters
        assert (c.frames, c.errors, c.dropped_bytes) == (n, 0, 0)
        assert stream.bytes_received == len(wire)
        st = stream.stats
        assert (st.received, st.gaps, st.duplicates) == (n, 0, 0)
        expected = {f"serial-rx {path}"} if in_read_thread else {"glove-stream"}
        assert threads == expected
    finally:
        stream.close()
        os.close(m)
        os.close(s)


def test_a_stuck_consumer_still_turns_the_stream_stale_within_a_second() -> None:
    """The read thread blocked in a callback: the stream's own thread still reports the
    silence (a fault is visible within a second), and when the callback returns every
    sample written meanwhile comes, in order (the OS held them)."""
    m, s, path = raw_pty()
    stream = GloveStream(SerialTransport(path), synchronised=False, stale_after=0.1)
    got: list[int] = []
    release = threading.Event()
    stale: list[tuple[bool, float]] = []
    stuck_at: list[float] = []

    def on_sample(x: GloveSample) -> None:
        got.append(x.index)
        if x.index == 50:
            stuck_at.append(time.monotonic())
            release.wait(5)  # a consumer that hangs for a while

    stream.add_sample_callback(on_sample)
    stream.add_stale_callback(lambda v: stale.append((v, time.monotonic())))
    stop = threading.Event()

    def writer() -> None:
        os.write(m, b"\x00")
        i = 0
        while not stop.is_set() and i < 250:
            os.write(m, frame(i))
            i += 1
            time.sleep(0.01)

    stream.start()
    w = threading.Thread(target=writer, daemon=True)
    w.start()
    try:
        deadline = time.monotonic() + 5
        while not stuck_at and time.monotonic() < deadline:
            time.sleep(0.01)
        assert stuck_at, "the consumer never got sample 50"
        deadline = stuck_at[0] + 1.0
        while not any(v for v, _ in stale) and time.monotonic() < deadline + 1:
            time.sleep(0.01)
        became = [t for v, t in stale if v]
        assert became, "no stale report while the read thread was stuck"
        assert became[0] - stuck_at[0] < 1.0
        release.set()
        w.join(10)
        deadline = time.monotonic() + 5
        while len(got) < 250 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert got == list(range(250))
        # fresh again once it caught up
        assert any(not v for v, t in stale if t > became[0]), stale
    finally:
        stop.set()
        release.set()
        stream.close()
        os.close(m)
        os.close(s)
