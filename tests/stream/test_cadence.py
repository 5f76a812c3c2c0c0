"""stream/cadence.py: a camera frame is scored between two glove reads, not in front of
one - it waits for a read due before it would be done, and only then; never without a
steady cadence, never past a late read's tolerance - and LiveRecorder feeds its live
camera's frames through it."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from ergoglove.recording.recorder import LiveRecorder
from ergoglove.stream.cadence import ReadCadence
from ergoglove.transport import HandedTransport

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ergonomics"))
import synth  # noqa: E402 - the synthetic skeletons


class FakeClock:
    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _reads(c: ReadCadence, n: int, t0: float = 100.0, period: float = 0.01) -> float:
    for i in range(n):
        c.read_done(t0 + i * period)
    return t0 + (n - 1) * period


def test_the_cadence_is_the_median_spacing_of_enough_recent_reads() -> None:
    c = ReadCadence(FakeClock(), window=16)
    assert c.period() is None and c.next_read() is None
    last = _reads(c, 8)
    assert c.period() is None  # fewer than half the window and one
    c.read_done(last + 0.01)
    assert c.period() == pytest.approx(0.01)
    c.read_done(last + 0.0101)  # two samples in one read's time, a coalesced pair
    c.read_done(last + 0.03)
    assert c.period() == pytest.approx(0.01)  # the median, not the mean
    assert c.next_read() == pytest.approx(last + 0.04)
    slow = ReadCadence(FakeClock(), window=4, max_period_s=0.05)
    _reads(slow, 4, period=0.2)  # a glove this slow has no cadence worth waiting for
    assert slow.period() is None
    with pytest.raises(ValueError):
        ReadCadence(window=1)


@pytest.mark.parametrize(("now", "cost", "waits"), [
    (100.150, 0.0004, False),   # 10 ms before the read: done long before it
    (100.1585, 0.0004, False),  # done 1.1 ms before it
    (100.1594, 0.0004, True),   # would end 0.2 ms before it, within the slack: waits
    (100.1598, 0.0004, True),   # would end after it
    (100.1605, 0.0, True),      # the read is 0.5 ms late: still within max_late
    (100.1612, 0.0004, False),  # 1.2 ms late: not coming (a pause, a gap)
])
def test_a_frame_waits_only_when_a_read_is_due_before_it_would_be_done(
        now: float, cost: float, waits: bool) -> None:
    clock = FakeClock()
    c = ReadCadence(clock, slack_s=0.0003, max_late_s=0.001)
    _reads(c, 16)  # the last at 100.150, the next due at 100.160
    clock.t = now
    if not waits:
        assert c.yield_to_read(cost) == 0.0
        return
    # with a frozen clock the read never comes: it waits until the read's tolerance
    # has passed on the real waiting, so only check that it would wait
    got: list[float] = []
    th = threading.Thread(target=lambda: got.append(c.yield_to_read(cost)))
    th.start()
    time.sleep(0.05)
    assert th.is_alive(), "the frame did not wait for the read due"
    c.read_done(100.1601)  # the read, decided
    th.join(2.0)
    assert not th.is_alive() and got == [0.0]  # the fake clock did not move


def test_a_waiting_frame_goes_when_the_read_is_decided_or_it_is_late() -> None:
    c = ReadCadence(slack_s=0.0003, max_late_s=0.002)  # the real clock
    now = time.monotonic()
    _reads(c, 16, t0=now - 0.16 + 0.0005)  # the next read due 0.5 ms from now
    timer = threading.Timer(0.001, c.read_done, args=(now + 0.001,))
    timer.start()
    t0 = time.monotonic()
    waited = c.yield_to_read(0.0004)
    timer.join()
    assert 0.0 < waited < 0.5 and time.monotonic() - t0 < 0.5
    # no read comes: the frame goes at the due time + max_late_s
    now = time.monotonic()
    _reads(c, 16, t0=now - 0.16 + 0.0005)
    t0 = time.monotonic()
    waited = c.yield_to_read(0.0004)
    assert 0.0015 < waited < 0.2, waited


def test_camera_frame_measures_its_scoring_under_the_lock_and_counts_its_waits() -> None:
    clock = FakeClock()
    c = ReadCadence(clock, cost_window=2)
    lock = threading.Lock()
    assert c.frame_cost() == 0.0
    for cost in (0.0003, 0.0005, 0.0002):
        with c.camera_frame(lock):
            assert lock.locked()
            clock.t += cost
    assert not lock.locked()
    assert c.frame_cost() == pytest.approx(0.0005)  # the longest of the last two
    assert (c.stats.frames, c.stats.yielded) == (3, 0)
    # a frame that waited: counted, and how long
    real = ReadCadence(slack_s=0.0003, max_late_s=0.002)
    now = time.monotonic()
    _reads(real, 16, t0=now - 0.16)  # due now
    with real.camera_frame(lock):
        pass
    assert real.stats.yielded == 1 and 0.0 < real.stats.max_wait_s <= real.stats.waited_s


class _Session:
    """What LiveRecorder drives, recording the order of its inputs."""

    def __init__(self) -> None:
        self.order: list[str] = []

    def raw(self, t: float, data: bytes) -> None:
        self.order.append("read")

    def skeleton(self, sk: Any, source_time: float | None = None) -> None:
        self.order.append("frame")


class _Live:
    """A live source's feed: its frames come through _on_frame, none to take."""

    def take(self, until: float) -> list[Any]:
        return []


def test_live_recorder_feeds_a_frame_after_the_read_due_before_it() -> None:
    clock = FakeClock()
    session = _Session()
    rec = LiveRecorder(session, HandedTransport(), clock=clock)  # type: ignore[arg-type]
    rec._feed = _Live()
    for i in range(16):  # the glove's reads at 100 Hz, each decided
        clock.t = 100.0 + 0.01 * i
        rec._take(b"\x00")
    assert rec.cadence.period() == pytest.approx(0.01)
    clock.t = 100.1598  # a frame 0.2 ms before the next read
    th = threading.Thread(target=rec._on_frame, args=(synth.skeleton(timestamp=1.0),))
    th.start()
    time.sleep(0.05)
    assert th.is_alive() and session.order[-1] == "read"  # waiting for the read
    clock.t = 100.160
    rec._take(b"\x00")  # the read, decided
    th.join(2.0)
    assert not th.is_alive() and session.order[-2:] == ["read", "frame"]
    assert rec.cadence.stats.yielded == 1
    clock.t = 100.165  # mid-way between two reads: at once
    rec._on_frame(synth.skeleton(timestamp=2.0))
    assert session.order[-1] == "frame" and rec.cadence.stats.yielded == 1
