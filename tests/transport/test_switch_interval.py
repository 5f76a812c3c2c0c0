"""The thread switch interval is lowered while a serial read thread runs and restored
after it (transport/switch.py): a read thread woken with a glove frame must not wait 5 ms
for the GIL behind another Python thread."""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message
from ergoglove.stream import GloveSample, GloveStream
from ergoglove.transport import SerialTransport
from ergoglove.transport import switch as sw

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))
from host_fakes import raw_pty  # noqa: E402 (the path above first)

BLK = SampleSensor((16384, 0, 0, 0), 0xFF, Flag.VALID)
BEFORE = 0.004  # not the default: restoring "the default" would not be restoring


@pytest.fixture(autouse=True)
def known_interval() -> Iterator[None]:
    old = sys.getswitchinterval()
    sys.setswitchinterval(BEFORE)
    yield
    assert sw.holders() == 0, "a test left a read thread holding the interval"
    sys.setswitchinterval(old)


def test_lowered_on_the_read_thread_while_a_stream_runs_and_restored_after() -> None:
    m, s, path = raw_pty()
    seen: list[tuple[str, float]] = []
    got = threading.Event()

    def on_sample(x: GloveSample) -> None:
        seen.append((threading.current_thread().name, sys.getswitchinterval()))
        got.set()

    stream = GloveStream(SerialTransport(path), synchronised=True)
    stream.add_sample_callback(on_sample)
    stream.start()
    try:
        assert sys.getswitchinterval() == pytest.approx(sw.READ_THREAD_SWITCH_INTERVAL)
        os.write(m, encode_message(Sample(1, 10_000, (BLK, BLK))))
        assert got.wait(5.0)
    finally:
        stream.close()
        os.close(m)
        os.close(s)
    assert seen[0] == (f"serial-rx {path}", pytest.approx(sw.READ_THREAD_SWITCH_INTERVAL))
    assert sys.getswitchinterval() == pytest.approx(BEFORE)


def test_two_read_threads_the_last_one_restores() -> None:
    pairs = [raw_pty() for _ in range(2)]
    ts = [SerialTransport(p) for _, _, p in pairs]
    try:
        for t in ts:
            t.open()
        assert sw.holders() == 2
        ts[0].close()
        ts[0].close()  # twice: released once
        assert sw.holders() == 1
        assert sys.getswitchinterval() == pytest.approx(sw.READ_THREAD_SWITCH_INTERVAL)
        ts[1].close()
        assert sys.getswitchinterval() == pytest.approx(BEFORE)
    finally:
        for t in ts:
            t.close()
        for m, s, _ in pairs:
            os.close(m)
            os.close(s)


def test_released_when_the_read_thread_ends_by_itself_and_none_leaves_it_alone() -> None:
    m, s, path = raw_pty()
    t = SerialTransport(path, reconnect=False)
    t.open()
    assert sw.holders() == 1
    os.close(m)  # the other side goes: EIO, no reconnecting, the thread ends
    os.close(s)
    for _ in range(200):
        if not t.is_open:
            break
        threading.Event().wait(0.01)
    assert not t.is_open
    assert sw.holders() == 0 and sys.getswitchinterval() == pytest.approx(BEFORE)
    t.close()
    m, s, path = raw_pty()
    t = SerialTransport(path, switch_interval=None)
    t.open()
    try:
        assert sys.getswitchinterval() == pytest.approx(BEFORE) and sw.holders() == 0
    finally:
        t.close()
        os.close(m)
        os.close(s)


def test_the_first_read_thread_freezes_the_start_up_objects_once() -> None:
    import gc

    gc.unfreeze()
    sw._frozen = False  # as in a fresh process
    kept = [[] for _ in range(100)]  # start-up objects, tracked by the collector
    m, s, path = raw_pty()
    t = SerialTransport(path)
    t.open()
    try:
        frozen = gc.get_freeze_count()
        assert frozen >= len(kept)
        assert sw.freeze_start_up() is False  # once per process
        assert gc.get_freeze_count() == frozen
    finally:
        t.close()
        os.close(m)
        os.close(s)
        gc.unfreeze()  # the rest of the test process collects as it did


def test_an_interval_changed_meanwhile_by_someone_else_stands() -> None:
    m, s, path = raw_pty()
    t = SerialTransport(path)
    t.open()
    sys.setswitchinterval(0.002)
    t.close()
    os.close(m)
    os.close(s)
    assert sys.getswitchinterval() == pytest.approx(0.002)
