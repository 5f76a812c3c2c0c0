"""A transport whose bytes are handed in by the caller's own thread.

For an application that already owns the I/O - a BLE notification callback, a USB
library's event loop, a socket in someone else's selector - and wants the stream's
live path without a second read thread: it calls :meth:`HandedTransport.hand` with each
chunk as it arrives. With a data handler set (``GloveStream`` sets one), the chunk is
decided on the calling thread, as SerialTransport's read thread does; without one it is
buffered for :meth:`read`. python-can's ``virtual`` bus plays the same part there. The
tests and bench_e2e use it to drive the read-thread path with no pty.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from .base import DataHandler, NotConnectedError, Transport

__all__ = ["HandedTransport"]


class HandedTransport(Transport):
    """Bytes from :meth:`hand`; writes go to ``on_write`` (dropped if it is None)."""

    def __init__(self, url: str = "handed://",
                 on_write: Callable[[bytes], None] | None = None) -> None:
        super().__init__()
        self.url = url
        self.on_write = on_write
        #: the data handler, if one is set (read as-is by a caller that hands bytes itself)
        self.handler: DataHandler | None = None
        self._open = False
        self._buf = bytearray()
        self._buf_rx: float | None = None
        self._cv = threading.Condition()

    def open(self) -> None:
        self._open = True
        self._notify_connect()

    def close(self) -> None:
        with self._cv:
            self._open = False
            self._cv.notify_all()

    @property
    def is_open(self) -> bool:
        return self._open

    def set_data_handler(self, handler: DataHandler | None) -> bool:
        self.handler = handler
        return True

    def hand(self, data: bytes, rx_time: float | None = None) -> None:
        """``data`` arrived at ``rx_time`` (time.monotonic(); now if None). Bytes handed
        while closed are dropped, as a closed port's would be."""
        if not self._open or not data:
            return
        t = time.monotonic() if rx_time is None else rx_time
        handler = self.handler
        if handler is not None:
            self.last_rx_time = t
            handler(t, bytes(data))
            return
        with self._cv:
            if not self._buf:
                self._buf_rx = t
            self._buf += data
            self._cv.notify_all()

    def read(self, timeout: float | None = None) -> bytes:
        with self._cv:
            if not self._buf and self._open:
                self._cv.wait(timeout)
            out = bytes(self._buf)
            self._buf.clear()
            if out:
                self.last_rx_time = self._buf_rx
            return out

    def write(self, data: bytes) -> None:
        if not self._open:
            raise NotConnectedError(f"{self.url}: closed")
        if self.on_write is not None:
            self.on_write(bytes(data))
