"""SerialTransport's read thread handing its chunks to a consumer itself
(``set_data_handler``): every byte once, in order, with the connection events in their
place among them, and a consumer that fails does not stop the reading."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))
from host_fakes import plug_pty, raw_pty  # noqa: E402 (the path above first)

from ergoglove.transport import SerialTransport  # noqa: E402


class Collector:
    def __init__(self) -> None:
        self.events: list[tuple[str, bytes]] = []
        self.threads: set[str] = set()
        self.cv = threading.Condition()

    def data(self, rx_time: float, data: bytes) -> None:
        with self.cv:
            self.events.append(("data", data))
            self.threads.add(threading.current_thread().name)
            self.cv.notify_all()

    def event(self, kind: str) -> None:
        with self.cv:
            self.events.append((kind, b""))
            self.cv.notify_all()

    def bytes(self) -> bytes:
        with self.cv:
            return b"".join(d for k, d in self.events if k == "data")

    def wait(self, pred, timeout: float = 5.0) -> bool:  # type: ignore[no-untyped-def]
        with self.cv:
            return self.cv.wait_for(pred, timeout)


def test_a_burst_in_odd_pieces_arrives_whole_and_in_order_on_the_read_thread() -> None:
    m, s, path = raw_pty()
    t = SerialTransport(path)
    c = Collector()
    assert t.set_data_handler(c.data) is True
    t.open()
    try:
        payload = bytes(range(256)) * 200  # 51 200 bytes, more than one read takes
        i, step = 0, 1
        while i < len(payload):  # pieces of 1, 2, 3 ... 97 bytes, then a few big ones
            n = step if step < 98 else 8192
            os.write(m, payload[i:i + n])
            i += n
            step += 1
        assert c.wait(lambda: len(c.bytes()) >= len(payload)), len(c.bytes())
        assert c.bytes() == payload
        assert c.threads == {f"serial-rx {path}"}
        assert t.read(0.05) == b""  # the handler took everything: nothing left to read
        assert t.overflow_bytes == 0 and t.handler_errors == 0
        assert t.last_rx_time is not None
    finally:
        t.close()
        os.close(m)
        os.close(s)


def test_a_failing_handler_is_counted_and_the_next_bytes_still_come() -> None:
    m, s, path = raw_pty()
    t = SerialTransport(path)
    got: list[bytes] = []
    arrived = threading.Event()

    def handler(rx_time: float, data: bytes) -> None:
        if b"bad" in data:
            raise RuntimeError("a consumer bug")
        got.append(data)
        arrived.set()

    t.set_data_handler(handler)
    t.open()
    try:
        os.write(m, b"bad")
        deadline = time.monotonic() + 5
        while t.handler_errors == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert t.handler_errors == 1
        os.write(m, b"good")
        assert arrived.wait(5)
        assert b"".join(got) == b"good"
    finally:
        t.close()
        os.close(m)
        os.close(s)


def test_a_handler_set_on_an_open_port_gets_the_buffered_bytes_first() -> None:
    """Set while bytes wait for read(): they go to the handler first, then the new ones,
    in order; unset, read() gets the bytes again."""
    m, s, path = raw_pty()
    t = SerialTransport(path)
    t.open()
    try:
        os.write(m, b"waiting;")
        deadline = time.monotonic() + 5
        while t._buffered < 8 and time.monotonic() < deadline:  # noqa: SLF001 - in the buffer
            time.sleep(0.01)
        c = Collector()
        t.set_data_handler(c.data)
        os.write(m, b"then")
        assert c.wait(lambda: c.bytes() == b"waiting;then"), c.bytes()
        assert t.read(0.05) == b""
        t.set_data_handler(None)
        os.write(m, b"read")
        got = b""
        while len(got) < 4 and time.monotonic() < deadline + 5:
            got += t.read(0.05)
        assert got == b"read" and c.bytes() == b"waiting;then"
    finally:
        t.close()
        os.close(m)
        os.close(s)


def test_connection_events_come_in_order_with_the_bytes_across_a_replug(
        tmp_path: Path) -> None:
    """Like glove-sim --link-drop, with the handler: the bytes of the first connection,
    its loss, the new connection, then its bytes - never a byte of the new link before
    its connect (the consumer resynchronises its decoder there)."""
    link = tmp_path / "glove"

    m, s = plug_pty(link)
    t = SerialTransport(str(link), backoff_initial=0.01, backoff_max=0.05)
    c = Collector()
    t.on_connect = lambda: c.event("connect")
    t.on_disconnect = lambda e: c.event("disconnect")
    t.set_data_handler(c.data)
    t.open()
    try:
        os.write(m, b"before")
        assert c.wait(lambda: b"before" in c.bytes())
        os.close(m)
        os.close(s)
        link.unlink()
        assert c.wait(lambda: ("disconnect", b"") in c.events)
        m, s = plug_pty(link)
        assert c.wait(lambda: c.events.count(("connect", b"")) == 2)
        os.write(m, b"after")
        assert c.wait(lambda: c.bytes().endswith(b"after"))
        kinds = [k for k, _ in c.events]
        assert [k for k in kinds if k != "data"] == ["connect", "disconnect", "connect"]
        lost = kinds.index("disconnect")
        new_data = kinds.index("data", lost)  # the first bytes of the second link
        assert kinds.index("connect", lost) < new_data
        assert b"".join(d for k, d in c.events[new_data:] if k == "data") == b"after"
        assert c.bytes() == b"beforeafter"
    finally:
        t.close()
        os.close(m)
        os.close(s)
