"""Transports: loop://, socket:// with reconnection, a pty that vanishes and comes back,
replay, and backend selection by URL."""

from __future__ import annotations

import os
import socket
import threading
import time
import tty
from pathlib import Path

import pytest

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

    def plug() -> tuple[int, int]:
        m, s = os.openpty()
        tty.setraw(s)
        tmp = tmp_path / "glove.tmp"
        tmp.symlink_to(os.ttyname(s))
        tmp.replace(link)
        return m, s

    m, s = plug()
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
        m, s = plug()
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
