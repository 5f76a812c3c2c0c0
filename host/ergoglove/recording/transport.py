"""``mcap:FILE[?speed=S]``: a recording's /glove/raw bytes as a byte transport, so any
tool that takes a port (``ergoglove monitor --port mcap:run.mcap``, ``stream``) can
watch a recording as if the glove were attached.

The bytes come in the chunks and, with ``speed`` > 0 (default 1: real time), at the
pace they were received; ``speed=0`` delivers them as fast as they are read. A
reconnection in the recording is a reconnection here (``on_connect``).
"""

from __future__ import annotations

import base64
import binascii
import time
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..transport import PlaybackTransport, Transport, TransportError
from .reader import Recording, RecordingError
from .schema import T_RAW


class McapTransport(PlaybackTransport):
    def __init__(self, path: str | Path, *, speed: float = 1.0) -> None:
        super().__init__()
        if not speed >= 0:
            raise TransportError("mcap transport: speed must be >= 0")
        self.path = Path(path)
        self.url = f"mcap:{self.path}"
        self.speed = speed
        self._it: Iterator[tuple[str, float, bytes]] | None = None
        self._done = False
        self._t0: tuple[float, float] | None = None
        self._pending: tuple[str, float, bytes] | None = None

    @classmethod
    def from_url(cls, url: str, **kwargs: Any) -> McapTransport:
        u = urllib.parse.urlsplit(url)
        path = u.netloc + u.path if u.netloc else u.path
        if not path:
            raise TransportError(f"mcap URL without a file: {url}")
        q = urllib.parse.parse_qs(u.query)
        try:
            speed = float(q["speed"][0]) if "speed" in q else 1.0
        except ValueError:
            raise TransportError(f"bad mcap URL {url}: speed must be a number") from None
        return cls(path, speed=speed)

    def _events(self, rec: Recording) -> Iterator[tuple[str, float, bytes]]:
        for m in rec.messages([T_RAW]):
            d = m.data
            try:
                data = base64.b64decode(d.get("data", ""), validate=True)
                yield str(d.get("event", "data")), float(d["t"]), data
            except (binascii.Error, KeyError, TypeError, ValueError):
                return  # damaged: end the replay there

    def open(self) -> None:
        if self._open:
            return
        try:
            rec = Recording(self.path)
        except RecordingError as e:
            raise TransportError(str(e)) from None
        self._it = self._events(rec)
        self._done = False
        self._t0 = None
        self._opened()

    @property
    def exhausted(self) -> bool:
        return self._done

    def read(self, timeout: float | None = None) -> bytes:
        if not self._open or self._it is None:
            return b""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if self._pending is None:
                try:
                    self._pending = next(self._it)
                except StopIteration:
                    self._done = True
                    return self._idle(timeout)
            event, t, data = self._pending
            if self.speed > 0:
                now = time.monotonic()
                if self._t0 is None:
                    self._t0 = (t, now)
                due = self._t0[1] + (t - self._t0[0]) / self.speed
                if due > now:
                    wait = due - now if deadline is None else min(due - now, deadline - now)
                    if wait > 0 and self._closed.wait(wait):
                        return b""
                    if time.monotonic() < due:
                        return b""
            self._pending = None
            if event == "connect":
                self._notify_connect()
                continue
            if data:
                return data


def _factory(url: str, **kwargs: Any) -> Transport:
    return McapTransport.from_url(url)


def register() -> None:
    """Make ``create_transport("mcap:FILE")`` work."""
    from ..transport import register_backend
    register_backend("mcap", _factory)
