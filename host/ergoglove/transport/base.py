"""The byte-transport interface every backend implements (python-can's BusABC is the
model: open, read, write, close, usable as a context manager).

A transport moves raw bytes; it knows nothing of frames. ``read`` returns whatever bytes
arrived (``b""`` on timeout). A backend that can lose and regain its link (a USB serial
port unplugged and plugged back) reports each new connection through ``on_connect``,
called from inside ``read`` *before* the first bytes of the new connection are returned,
so a reader can resynchronise its decoder at exactly the right byte.
"""

from __future__ import annotations

import abc
import threading
from collections.abc import Callable
from types import TracebackType

#: ``handler(rx_time, data)``: bytes as the backend's read thread took them from the OS
DataHandler = Callable[[float, bytes], None]


class TransportError(Exception):
    """A transport could not be opened or used (bad URL, port missing, closed)."""


class NotConnectedError(TransportError):
    """A write while the link is down (the transport may be reconnecting)."""


class Transport(abc.ABC):
    """Abstract byte transport."""

    #: the URL or name it was opened with, for messages
    url: str = ""

    def __init__(self) -> None:
        self.on_connect: Callable[[], None] | None = None
        self.on_disconnect: Callable[[BaseException | None], None] | None = None
        self.connects = 0  # successful (re)connections since open
        #: time.monotonic() at which the oldest bytes the last read() returned came in
        #: from the OS (a backend with a read thread stamps them there); None if unknown
        self.last_rx_time: float | None = None

    @abc.abstractmethod
    def open(self) -> None:
        """Open the link; raise TransportError if it cannot be opened at all."""

    @abc.abstractmethod
    def read(self, timeout: float | None = None) -> bytes:
        """Bytes received since the last call; ``b""`` after ``timeout`` seconds with none
        (``None`` waits until data or close). Returns ``b""`` once closed."""

    @abc.abstractmethod
    def write(self, data: bytes) -> None:
        """Send all of ``data``; NotConnectedError while the link is down."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the link and any thread; idempotent."""

    @property
    @abc.abstractmethod
    def is_open(self) -> bool:
        """Opened and not yet closed (the link itself may be down meanwhile)."""

    @property
    def connected(self) -> bool:
        """The link is up now."""
        return self.is_open

    def set_data_handler(self, handler: DataHandler | None) -> bool:
        """Have the backend's own read thread call ``handler(rx_time, data)`` with every
        chunk as it comes in (``on_connect`` / ``on_disconnect`` in order with them), in
        place of buffering it for :meth:`read`: the bytes reach their consumer without a
        second thread waking up for them. Set it before :meth:`open`; while it is set,
        :meth:`read` returns nothing. False: the backend has no read thread of its own
        (the caller reads, as before)."""
        return False

    @property
    def exhausted(self) -> bool:
        """No more bytes will ever come (the end of a replay); live links never are."""
        return False

    def _notify_connect(self) -> None:
        self.connects += 1
        if self.on_connect is not None:
            self.on_connect()

    def _notify_disconnect(self, exc: BaseException | None) -> None:
        if self.on_disconnect is not None:
            self.on_disconnect(exc)

    def __enter__(self) -> Transport:
        if not self.is_open:
            self.open()
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.url!r})"


class PlaybackTransport(Transport):
    """The part every playback of recorded bytes shares (``replay:``, ``mcap:``): open and
    closed state, an end that behaves like an idle link, and writes that go nowhere (a
    recording cannot answer) but are kept, up to :attr:`max_written`, for tests."""

    max_written = 1 << 20

    def __init__(self) -> None:
        super().__init__()
        self._open = False
        self._closed = threading.Event()
        self.written = bytearray()

    def _opened(self) -> None:
        self._closed.clear()
        self._open = True

    def close(self) -> None:
        self._open = False
        self._closed.set()

    @property
    def is_open(self) -> bool:
        return self._open

    def _idle(self, timeout: float | None) -> bytes:
        """At the end: wait like a link with nothing to say (until close), then b""."""
        if timeout:
            self._closed.wait(timeout)
        return b""

    def write(self, data: bytes) -> None:
        if not self._open:
            raise TransportError(f"{self.url} is closed")
        if len(self.written) < self.max_written:
            self.written += data
