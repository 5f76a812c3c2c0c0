"""Live skeleton frames over UDP: one JSON frame (the JSON-lines object of
docs/skeleton-format.md) per datagram, from any camera SDK program.

A receiver thread validates each datagram at once, so that a burst of garbage costs
nothing downstream; malformed ones are counted and dropped, never fatal. Good frames wait
in a bounded queue; when the consumer falls behind the *oldest* frame is dropped
(counted), because for a real-time assistant the newest posture is the one that matters.
"""

from __future__ import annotations

import collections
import errno
import math
import socket
import threading
import time

from ..ergonomics.skeleton import Skeleton
from .base import HandednessPolicy, SkeletonSource
from .errors import SkeletonFormatError, SkeletonSourceError
from .frames import parse_json_frame, to_skeleton

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "UdpSource"]

# Loopback by default: this feed can move a robot, so listening on the network must be
# asked for (udp://0.0.0.0:5005).
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 5005
# A sender that jumps back by more than this restarted its clock: accept and follow it
# (a smaller step back is a late / duplicated datagram: dropped as out of order).
RESTART_JUMP_S = 1.0
_POLL_S = 0.05  # how often the receiver thread notices close()


class UdpSource(SkeletonSource):
    """``udp://HOST:PORT[?queue=N&handedness=P]``; port 0 picks a free one (see
    :attr:`address` once open)."""

    live = True

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *,
                 queue_size: int = 256, handedness: HandednessPolicy = "raise",
                 spec: str | None = None) -> None:
        super().__init__(spec or f"udp://{host}:{port}", handedness=handedness)
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise SkeletonSourceError(f"UDP port must be 0..65535, got {port!r}")
        if not (isinstance(queue_size, int) and queue_size >= 1):
            raise SkeletonSourceError(f"queue size must be >= 1, got {queue_size!r}")
        self.host, self.port, self.queue_size = host, port, queue_size
        self.datagrams = 0  # received, good or bad
        self._q: collections.deque[tuple[Skeleton, str]] = collections.deque()
        self._cv = threading.Condition(self._lock)
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._last_t = -math.inf
        self.address: tuple[str, int] | None = None

    def _open(self) -> None:
        try:
            infos = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_DGRAM)
            family, _, _, _, addr = infos[0]
            s = socket.socket(family, socket.SOCK_DGRAM)
        except OSError as e:
            raise SkeletonSourceError(f"udp: cannot resolve {self.host!r}: {e}") from None
        try:
            s.bind(addr)
        except OSError as e:
            s.close()
            why = "address in use" if e.errno == errno.EADDRINUSE else (e.strerror or str(e))
            raise SkeletonSourceError(
                f"udp: cannot listen on {self.host}:{self.port}: {why}") from None
        s.settimeout(_POLL_S)
        self._sock = s
        self.address = s.getsockname()[:2]
        self._thread = threading.Thread(target=self._receive, name=f"skeleton-{self.spec}",
                                        daemon=True)
        self._thread.start()

    def _close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._sock is not None:
            self._sock.close()
        with self._cv:
            self._cv.notify_all()

    def _receive(self) -> None:
        assert self._sock is not None
        n = 0
        while not self._stop.is_set():
            try:
                data, peer = self._sock.recvfrom(65536)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue  # e.g. ICMP port unreachable reported on Linux: not ours to die of
            n += 1
            where = f"udp datagram {n} from {peer[0]}:{peer[1]}"
            with self._lock:
                self.datagrams += 1
            try:
                raw = parse_json_frame(data, where)
                sk = to_skeleton(raw)
            except SkeletonFormatError as e:
                self._count("bad", str(e))
                continue
            except ValueError as e:  # an adapter refusing what validation let through
                self._count("bad", f"{where}: {e}")
                continue
            with self._cv:
                back = self._last_t - raw.t
                if back >= 0 and back <= RESTART_JUMP_S:
                    self.stats.out_of_order += 1
                    continue
                self._last_t = raw.t
                if len(self._q) >= self.queue_size:
                    self._q.popleft()
                    self.stats.dropped += 1
                self._q.append((sk, where))
                self._cv.notify()

    def _recv(self, timeout: float | None) -> tuple[Skeleton, str] | None:
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cv:
            while not self._q:
                if self._stop.is_set():
                    self._end()
                    return None
                left = _POLL_S if deadline is None else deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cv.wait(min(left, _POLL_S))
            return self._q.popleft()

    @property
    def pending(self) -> int:
        """Frames waiting in the queue."""
        with self._lock:
            return len(self._q)
