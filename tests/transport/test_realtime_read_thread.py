"""SerialTransport(realtime=True): the read thread - and it alone - runs at SCHED_FIFO
when the kernel grants it, and when it does not, the thread reads on at normal priority
and ``realtime_error`` says why. Off by default (nothing asked of the kernel), on for
every transport not told otherwise when ERGOGLOVE_REALTIME is set (the CLI's way)."""

from __future__ import annotations

import os
import threading
import tty
from collections.abc import Iterator

import pytest

from ergoglove.transport import SerialTransport
from ergoglove.transport import serial as serial_mod


@pytest.fixture
def pty() -> Iterator[tuple[int, str]]:
    m, s = os.openpty()
    tty.setraw(s)
    try:
        yield m, os.ttyname(s)
    finally:
        os.close(m)
        os.close(s)


def _read_on(tr: SerialTransport, m: int) -> tuple[bytes, int]:
    """Bytes written to the pty, as the read thread hands them, and its policy then."""
    got: list[bytes] = []
    policy: list[int] = []
    done = threading.Event()

    def handler(t: float, data: bytes) -> None:
        got.append(data)
        policy.append(os.sched_getscheduler(0))  # the read thread's own
        if b"".join(got).endswith(b"end"):
            done.set()

    tr.set_data_handler(handler)
    tr.open()
    try:
        os.write(m, b"frame-end")
        assert done.wait(5), got
    finally:
        tr.close()
    return b"".join(got), policy[-1]


def test_a_fifo_read_thread_is_fifo_or_says_why(pty: tuple[int, str]) -> None:
    m, path = pty
    tr = SerialTransport(path, realtime=True, discard_stale=False)
    data, policy = _read_on(tr, m)
    assert data == b"frame-end"
    if tr.realtime_active:  # granted (root, CAP_SYS_NICE or ulimit -r)
        assert policy == os.SCHED_FIFO and tr.realtime_error == ""
    else:
        assert policy == os.SCHED_OTHER and "refused" in tr.realtime_error
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the caller's thread is left alone


def test_refused_fifo_reads_on_at_normal_priority(pty: tuple[int, str],
                                                       monkeypatch: pytest.MonkeyPatch
                                                       ) -> None:
    def refuse(*a: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(serial_mod.os, "sched_setscheduler", refuse)
    m, path = pty
    tr = SerialTransport(path, realtime=True, discard_stale=False)
    data, policy = _read_on(tr, m)
    assert data == b"frame-end" and policy == os.SCHED_OTHER
    assert not tr.realtime_active
    assert "refused" in tr.realtime_error and "ulimit -r" in tr.realtime_error


def test_fifo_is_off_by_default(pty: tuple[int, str],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(serial_mod.REALTIME_ENV, raising=False)
    asked: list[object] = []
    monkeypatch.setattr(serial_mod.os, "sched_setscheduler", lambda *a: asked.append(a))
    m, path = pty
    tr = SerialTransport(path, discard_stale=False)
    data, policy = _read_on(tr, m)
    assert data == b"frame-end" and policy == os.SCHED_OTHER and asked == []
    assert not tr.realtime_active and tr.realtime_error == ""


def test_the_environment_turns_it_on(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(serial_mod.REALTIME_ENV, "1")
    assert SerialTransport("loop://").realtime
    assert not SerialTransport("loop://", realtime=False).realtime  # told otherwise
    monkeypatch.setenv(serial_mod.REALTIME_ENV, "0")
    assert not SerialTransport("loop://").realtime
    monkeypatch.delenv(serial_mod.REALTIME_ENV)
    assert not SerialTransport("loop://").realtime
