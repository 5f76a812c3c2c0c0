"""Transports: loop://, socket:// with reconnection, a pty that vanishes and comes back,
replay, and backend selection by URL."""

from __future__ import annotations

import contextlib
import os
import socket
import threading
import time
import tty
from pathlib import Path

import pytest
from host_fakes import plug_pty

from ergoglove.transport import (
    NotConnectedError,
    ReplayTransport,
    SerialTransport,
    Transport,
    TransportError,
    create_transport,
    open_transport,
    register_backend,
)


def read_until(t: Transport, n: int, timeout: float = 3.0) -> bytes:
    out = b""
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        out += t.read(0.05)
    return out


def test_loop_url_echoes_and_closes_cleanly() -> None:
    with open_transport("loop://") as t:
        assert isinstance(t, SerialTransport) and t.connected
        t.write(b"hello\x00world")
        assert read_until(t, 11) == b"hello\x00world"
        assert t.read(0.05) == b""
    assert not t.is_open
    with pytest.raises(TransportError):
        t.write(b"x")
    assert t.read(0.01) == b""


def test_open_failure_is_a_transport_error(tmp_path: Path) -> None:
    with pytest.raises(TransportError, match="cannot open"):
        open_transport(str(tmp_path / "no-such-tty"))
    with pytest.raises(TransportError):
        open_transport("")


class Server:
    """A TCP server accepting one client at a time; ``drop()`` closes the client."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.port = self.sock.getsockname()[1]
        self.conn: socket.socket | None = None
        self.accepted = threading.Event()
        self.received = bytearray()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conn = c
            self.accepted.set()
            threading.Thread(target=self._recv, args=(c,), daemon=True).start()

    def _recv(self, c: socket.socket) -> None:
        while True:
            try:
                d = c.recv(4096)
            except OSError:
                return
            if not d:
                return
            self.received += d

    def drop(self) -> None:
        assert self.conn is not None
        self.accepted.clear()
        self.conn.shutdown(socket.SHUT_RDWR)
        self.conn.close()

    def close(self) -> None:
        self.sock.close()


def test_socket_transport_reconnects_after_the_peer_drops() -> None:
    srv = Server()
    t = SerialTransport(f"socket://127.0.0.1:{srv.port}", backoff_initial=0.01,
                        backoff_max=0.05)
    connects: list[int] = []
    disconnects: list[BaseException | None] = []
    t.on_connect = lambda: connects.append(t.connects)
    t.on_disconnect = disconnects.append
    t.open()
    try:
        assert srv.accepted.wait(2)
        assert srv.conn is not None
        srv.conn.sendall(b"one")
        assert read_until(t, 3) == b"one"
        t.write(b"up")
        # The server takes "up" before it drops the client: a drop with unread bytes
        # would lose them in the kernel, which says nothing about the transport.
        deadline = time.monotonic() + 2
        while b"up" not in srv.received and time.monotonic() < deadline:
            time.sleep(0.01)
        assert bytes(srv.received) == b"up"
        srv.drop()
        assert srv.accepted.wait(3), "no reconnection"
        # pyserial's socket:// open() ends with reset_input_buffer(), which discards what
        # arrived since the connect: send only once the transport has the port.
        deadline = time.monotonic() + 3
        while not t.connected and time.monotonic() < deadline:
            time.sleep(0.005)
        srv.conn.sendall(b"two")
        assert read_until(t, 3) == b"two"
        assert connects == [1, 2] and len(disconnects) == 1
        assert t.disconnects == 1
        t.write(b"again")
        deadline = time.monotonic() + 2
        while b"again" not in srv.received and time.monotonic() < deadline:
            time.sleep(0.01)
        assert bytes(srv.received) == b"upagain"
    finally:
        t.close()
        srv.close()


def test_write_while_disconnected_raises_not_connected(tmp_path: Path) -> None:
    master, slave = os.openpty()
    link = tmp_path / "tty"
    link.symlink_to(os.ttyname(slave))
    t = SerialTransport(str(link), backoff_initial=0.01, backoff_max=0.05)
    t.open()
    try:
        os.close(master)
        os.close(slave)
        link.unlink()
        deadline = time.monotonic() + 2
        while t.connected and time.monotonic() < deadline:
            t.read(0.02)
        assert not t.connected
        with pytest.raises(NotConnectedError):
            t.write(b"x")
    finally:
        t.close()


def test_pty_unplugged_and_replugged_at_the_same_path(tmp_path: Path) -> None:
    """Like glove-sim --link-drop: the pty disappears and a new one appears behind the
    same symlink; the transport finds it by itself and reports the new connection."""
    link = tmp_path / "glove"

    m, s = plug_pty(link)
    t = SerialTransport(str(link), backoff_initial=0.01, backoff_max=0.05)
    events: list[str] = []
    t.on_connect = lambda: events.append("connect")
    t.on_disconnect = lambda e: events.append("disconnect")
    t.open()
    try:
        os.write(m, b"before")
        assert read_until(t, 6) == b"before"
        os.close(m)
        os.close(s)
        link.unlink()
        deadline = time.monotonic() + 2
        while "disconnect" not in events and time.monotonic() < deadline:
            t.read(0.02)
        assert events == ["connect", "disconnect"]
        time.sleep(0.1)
        m, s = plug_pty(link)
        deadline = time.monotonic() + 3
        got = b""
        while not got and time.monotonic() < deadline:
            if t.connected:
                os.write(m, b"after")
            got = read_until(t, 5, 0.2)
        assert got.endswith(b"after")
        assert events == ["connect", "disconnect", "connect"]
    finally:
        t.close()
        os.close(m)
        os.close(s)


def test_replay_from_file_chunks_and_pacing(tmp_path: Path) -> None:
    data = bytes(range(256)) * 4
    p = tmp_path / "rec.bin"
    p.write_bytes(data)
    t = open_transport(f"replay:{p}?chunk=100")
    assert isinstance(t, ReplayTransport)
    chunks = []
    while not t.exhausted:
        chunks.append(t.read(0.1))
    assert b"".join(chunks) == data and max(map(len, chunks)) == 100
    assert t.read(0.01) == b""
    t.close()
    paced = ReplayTransport(data[:300], bytes_per_second=3000, chunk_size=64)
    paced.open()
    t0 = time.monotonic()
    got = b""
    while not paced.exhausted:
        got += paced.read(1.0)
    assert got == data[:300]
    assert time.monotonic() - t0 >= 0.09  # 300 bytes at 3000 B/s: ~0.1 s, never faster


def test_replay_errors(tmp_path: Path) -> None:
    with pytest.raises(TransportError, match="cannot read"):
        open_transport(f"replay:{tmp_path / 'missing.bin'}")
    with pytest.raises(TransportError, match="bad replay URL"):
        create_transport("replay:/x?bps=fast")


def test_backend_registry_picks_by_scheme() -> None:
    made: list[str] = []

    def factory(url: str, **kw: object) -> Transport:
        made.append(url)
        return ReplayTransport(b"")

    register_backend("fakecan", factory)
    assert isinstance(create_transport("fakecan:can0"), ReplayTransport)
    assert made == ["fakecan:can0"]
    assert isinstance(create_transport("socket://localhost:1"), SerialTransport)
    assert isinstance(create_transport("/dev/ttyACM0"), SerialTransport)


def _device_with_a_backlog(path: str, master: int, stop: threading.Event,
                           stale_after_open_s: float = 0.3) -> None:
    """A device that streamed unread: old bytes ('S') as fast as the pty takes them -
    blocked on a full queue until the host opens the port - for a while after the host
    opened it (a USB device's or glove-sim's transmit buffer emptying), then live bytes
    ('L') at a glove's rate (64 B per 20 ms)."""
    from ergoglove.transport.serial import lock_holder
    os.set_blocking(master, False)
    opened_at = None
    while not stop.is_set():
        if opened_at is None and lock_holder(path) == os.getpid():
            opened_at = time.monotonic()
        if opened_at is None or time.monotonic() - opened_at < stale_after_open_s:
            try:
                os.write(master, b"S" * 1024)
            except BlockingIOError:
                time.sleep(0.001)
        else:
            with contextlib.suppress(BlockingIOError):  # a full queue drops, as a UART
                os.write(master, b"L" * 64)
            time.sleep(0.02)


def test_stale_input_is_discarded_on_open(tmp_path: Path) -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    stop = threading.Event()
    dev = threading.Thread(target=_device_with_a_backlog, args=(path, master, stop),
                           daemon=True)
    dev.start()
    time.sleep(0.3)  # the pty's queue fills
    t = SerialTransport(path)
    try:
        t.open()
        got = b""
        deadline = time.monotonic() + 3
        while got.count(b"L") < 640 and time.monotonic() < deadline:
            got += t.read(0.05)
        assert t.stale_bytes > 4096  # the backlog existed and was dropped
        # at most the last window's worth of old bytes is kept, never the backlog
        assert got.count(b"S") < t.stale_burst_bytes + 1024, (got.count(b"S"), t.stale_bytes)
        assert got.count(b"L") >= 640
    finally:
        stop.set()
        dev.join(timeout=2)
        t.close()
        os.close(master)
        os.close(slave)


def test_a_second_reader_of_a_device_is_refused_with_the_holder(tmp_path: Path) -> None:
    from ergoglove.transport import PortInUseError
    master, slave = os.openpty()
    path = os.ttyname(slave)
    first = SerialTransport(path)
    first.open()
    try:
        second = SerialTransport(path)
        with pytest.raises(PortInUseError, match=f"in use by PID {os.getpid()}"):
            second.open()
    finally:
        first.close()
        os.close(master)
        os.close(slave)
    # once the first has closed it, the port is free again
