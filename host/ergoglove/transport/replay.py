"""Replay backend: feeds the raw bytes of a recording (a file of what came off the wire)
as if they arrived on a link, optionally paced at a byte rate.

URL form: ``replay:PATH[?bps=N&chunk=N&loop=1]`` (``replay:///abs/path`` also works).
Writes are accepted and discarded (kept in :attr:`written` for tests). At the end of the
data, :attr:`exhausted` becomes true and :meth:`read` returns ``b""``.
"""

from __future__ import annotations

import time
import urllib.parse
from pathlib import Path

from .base import PlaybackTransport, TransportError


class ReplayTransport(PlaybackTransport):
    def __init__(self, source: str | Path | bytes, *, bytes_per_second: float | None = None,
                 chunk_size: int = 4096, loop: bool = False) -> None:
        super().__init__()
        if isinstance(source, bytes):
            self._data: bytes | None = source
            self._path: Path | None = None
            self.url = "replay:<bytes>"
        else:
            self._data = None
            self._path = Path(source)
            self.url = f"replay:{self._path}"
        if bytes_per_second is not None and bytes_per_second <= 0:
            raise ValueError("bytes_per_second must be positive")
        if chunk_size < 1:
            raise ValueError("chunk_size must be >= 1")
        self.bytes_per_second = bytes_per_second
        self.chunk_size = chunk_size
        self.loop = loop
        self._pos = 0
        self._t0 = 0.0
        self._sent = 0

    @classmethod
    def from_url(cls, url: str) -> ReplayTransport:
        u = urllib.parse.urlsplit(url)
        if u.scheme != "replay":
            raise TransportError(f"not a replay URL: {url}")
        path = u.path if not u.netloc else u.netloc + u.path
        if not path:
            raise TransportError(f"replay URL without a file: {url}")
        q = urllib.parse.parse_qs(u.query)
        try:
            bps = float(q["bps"][0]) if "bps" in q else None
            chunk = int(q["chunk"][0]) if "chunk" in q else 4096
            loop = q.get("loop", ["0"])[0] in ("1", "true", "yes")
            return cls(path, bytes_per_second=bps, chunk_size=chunk, loop=loop)
        except ValueError as e:
            raise TransportError(f"bad replay URL {url}: {e}") from e

    def open(self) -> None:
        if self._open:
            return
        if self._path is not None:
            try:
                self._data = self._path.read_bytes()
            except OSError as e:
                raise TransportError(f"cannot read recording {self._path}: {e}") from e
        self._pos = 0
        self._sent = 0
        self._t0 = time.monotonic()
        self._opened()
        self._notify_connect()

    @property
    def exhausted(self) -> bool:
        """All the recording was delivered (never true with ``loop``)."""
        return self._data is not None and not self.loop and self._pos >= len(self._data)

    def read(self, timeout: float | None = None) -> bytes:
        if not self._open or self._data is None:
            return b""
        data = self._data
        if self._pos >= len(data):
            if not self.loop or not data:
                return self._idle(timeout)
            self._pos = 0
        n = self.chunk_size
        if self.bytes_per_second is not None:
            due = self._t0 + (self._sent + 1) / self.bytes_per_second
            wait = due - time.monotonic()
            if wait > 0:
                if timeout is not None and wait > timeout:
                    self._closed.wait(timeout)
                    return b""
                if self._closed.wait(wait):
                    return b""
            allowed = int((time.monotonic() - self._t0) * self.bytes_per_second) - self._sent
            n = max(1, min(n, allowed))
        chunk = data[self._pos : self._pos + n]
        self._pos += len(chunk)
        self._sent += len(chunk)
        return chunk
