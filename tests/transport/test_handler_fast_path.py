"""SerialTransport's read thread hands a chunk to the data handler taking only the
hand-off lock (not the buffer's too): the handler it read is called only if it is still
the one set once that lock is held - a handler removed meanwhile is never called again,
and the chunk goes to read() instead (white-box: the interleaving made exact)."""

from __future__ import annotations

import threading
from typing import Any

from ergoglove.transport import SerialTransport


class _SignalLock:
    """A lock that says when a thread is about to wait for it."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.waiting = threading.Event()

    def __enter__(self) -> None:
        self.waiting.set()
        self.lock.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.lock.release()


def test_a_handler_removed_while_a_chunk_waits_is_not_called() -> None:
    tr = SerialTransport("loop://")  # never opened: the read thread is played here
    got: list[bytes] = []
    tr.set_data_handler(lambda t, data: got.append(data))
    sl = _SignalLock()
    tr._hand_lock = sl  # type: ignore[assignment]
    sl.lock.acquire()  # the setter holds it: removing the handler
    reader = threading.Thread(target=tr._push, args=(b"chunk", 1.0))
    reader.start()  # the read thread has read the handler and waits for the lock
    assert sl.waiting.wait(5)
    with tr._cv:  # set_data_handler(None)'s own step, under the hand-off lock
        tr._handler = None
    sl.lock.release()
    reader.join(5)
    assert not reader.is_alive()
    assert got == []  # the removed handler was not called
    tr._open = True  # read() returns what was buffered
    assert tr.read(0.1) == b"chunk"


def test_a_handler_set_gets_the_chunk_on_the_fast_path() -> None:
    tr = SerialTransport("loop://")
    got: list[tuple[float, bytes]] = []
    tr.set_data_handler(lambda t, data: got.append((t, data)))
    tr._push(b"one", 1.0)
    tr._push(b"two", 2.0)
    assert got == [(1.0, b"one"), (2.0, b"two")] and tr.last_rx_time == 2.0
    assert not tr._items  # nothing buffered for read()
