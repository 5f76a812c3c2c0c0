"""Recording from live inputs: a glove transport and, optionally, a skeleton source.

What touches the session (the glove's bytes, stamping and feeding skeleton frames) is
done under one lock, each input stamped inside it, so the order in the file is the order
of processing and of time. The glove's bytes are fed on the transport's own read thread
where it has one (``Transport.set_data_handler``: no second thread woken per chunk, as
``GloveStream`` does), else by the recording thread's reads. A live
skeleton source is read on a helper thread and each frame stamped with the session
clock and fed to the session there, on arrival (the source's own time is kept as
``source_time``): its scoring (both arms) is done before the glove bytes that
come after it, not on the read thread in front of them, and fitted between two glove
reads rather than in front of one (stream/cadence.py; docs/reliability.md, "Latency");
a finite one (a file) is paced by its own timestamps from the start of the
recording.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..ergonomics.skeleton import Skeleton
from ..stream.cadence import ReadCadence
from ..transport import Transport
from .session import Session

Clock = Callable[[], float]


@dataclass
class RecordStats:
    duration_s: float = 0.0
    bytes: int = 0
    reason: str = ""
    skeleton_errors: int = 0
    skeleton_error: str = ""


class _LiveSkeletons:
    """Frames of a live source: ``deliver(frame)`` on this thread as each arrives (it
    stamps and feeds it); without one, stamped on arrival and queued for :meth:`take`."""

    def __init__(self, source: Any, clock: Clock,
                 deliver: Callable[[Skeleton], None] | None = None) -> None:
        self.source = source
        self.clock = clock
        self.deliver = deliver
        self.q: collections.deque[tuple[float, Skeleton]] = collections.deque(maxlen=1000)
        self.error: str = ""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="skeleton-source", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                sk = self.source.recv(0.1)
                if sk is not None and self.deliver is not None:
                    self.deliver(sk)
                elif sk is not None:
                    self.q.append((self.clock(), sk))
                elif self.source.ended:
                    return
        except Exception as e:  # the recording goes on without skeletons; say why
            self.error = f"{type(e).__name__}: {e}"

    def take(self, until: float) -> list[tuple[float, Skeleton]]:
        out = []
        while self.q and self.q[0][0] <= until:
            out.append(self.q.popleft())
        return out

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)


class _PacedSkeletons:
    """Frames of a finite source played at their own pace from ``start``."""

    def __init__(self, source: Any, start: float) -> None:
        self.source = source
        self.start = start
        self._first: float | None = None
        self._next: Skeleton | None = None
        self.error = ""
        self.ended = False

    def take(self, until: float) -> list[tuple[float, Skeleton]]:
        out: list[tuple[float, Skeleton]] = []
        while not self.ended:
            if self._next is None:
                try:
                    self._next = self.source.recv(0.0)
                except Exception as e:
                    self.error, self.ended = f"{type(e).__name__}: {e}", True
                    return out
                if self._next is None:
                    if self.source.ended:
                        self.ended = True
                    return out
            ts = float(self._next.timestamp)
            if self._first is None:
                self._first = ts
            t = self.start + (ts - self._first)
            if t > until:
                return out
            out.append((t, self._next))
            self._next = None
        return out

    def stop(self) -> None:
        pass


class LiveRecorder:
    """Read ``transport`` (and ``skeletons``) into ``session`` until ``stop()``, the
    ``duration`` (session seconds) is up, or a replayed transport is exhausted."""

    def __init__(self, session: Session, transport: Transport, *, skeletons: Any = None,
                 duration: float | None = None, clock: Clock = time.monotonic,
                 read_timeout: float = 0.01, in_read_thread: bool = True) -> None:
        self.session = session
        self.transport = transport
        self.skeleton_source = skeletons
        self.duration = duration
        self.clock = clock
        self.read_timeout = read_timeout
        self.in_read_thread = in_read_thread
        self.stats = RecordStats()
        self._stop = threading.Event()
        self._last_skeleton_t = -math.inf
        self._lock = threading.Lock()  # one input at a time, stamped inside it
        # the session's records written after each step, outside the lock (Session.
        # records_later); a stand-in for a Session without records writes its own
        self._write = getattr(session, "write_records", None) or (lambda: None)
        self._feed: Any = None
        # a live camera's frame is scored between two glove reads, not in front of one
        self.cadence = ReadCadence(clock)

    def stop(self, reason: str = "stopped") -> None:
        if not self.stats.reason:
            self.stats.reason = reason
        self._stop.set()

    def _skeletons(self, feed: Any, until: float) -> None:
        for t, sk in feed.take(until):
            self._skeleton(t, sk)

    def _skeleton(self, t: float, sk: Skeleton) -> None:
        if t <= self._last_skeleton_t:  # two frames in one clock tick: keep order
            t = self._last_skeleton_t + 1e-6
        self._last_skeleton_t = t
        self.session.skeleton(dataclasses.replace(sk, timestamp=t),
                              source_time=float(sk.timestamp))

    def _on_frame(self, sk: Skeleton) -> None:
        """A live source's frame, on its thread, stamped and fed at once - unless a
        glove read is due before it would be scored, which goes first
        (stream/cadence.py): the glove's bytes after it find it scored."""
        with self.cadence.camera_frame(self._lock):
            if self._feed is None or self._stop.is_set():
                return  # the recording is over: the session is not fed any more
            self._skeleton(self.clock(), sk)
        self._write()  # outside the lock: a glove read is decided meanwhile

    def _take(self, data: bytes) -> float:
        """One step, atomic: the skeleton frames due, then ``data`` (if any), at now;
        then the session's records (Session.records_later), outside the lock."""
        with self._lock:
            now = self.clock()
            if self._feed is not None:
                self._skeletons(self._feed, now)
            if data:
                self.stats.bytes += len(data)
                self.session.raw(now, data)
        if data:
            self.cadence.read_done(now)  # decided: a camera frame waiting for it goes
        self._write()
        return now

    def _on_bytes(self, rx_time: float, data: bytes) -> None:
        """The glove's bytes, on the transport's read thread."""
        if not self._stop.is_set():
            self._take(data)

    def run(self) -> RecordStats:
        tr = self.transport
        seen = []

        def on_connect() -> None:
            seen.append(True)
            with self._lock:
                self.session.connect(self.clock())
            self._write()

        tr.on_connect = on_connect
        if not tr.is_open:
            tr.open()
        if not seen:  # opened by the caller, or a backend that does not report it
            with self._lock:
                self.session.connect(self.clock())
        start = self.clock()
        direct = False
        later = getattr(self.session, "records_later", None)
        if later is not None:
            self.session.records_later = True
        try:
            if self.skeleton_source is not None:
                src = self.skeleton_source
                src.open()
                with self._lock:  # its first frame may come before this returns
                    self._feed = (_LiveSkeletons(src, self.clock, self._on_frame)
                                  if getattr(src, "live", False)
                                  else _PacedSkeletons(src, start))
            # after the connect: what the link buffered meanwhile comes first, behind it
            direct = self.in_read_thread and tr.set_data_handler(self._on_bytes)
            while not self._stop.is_set():
                if direct:
                    self._stop.wait(self.read_timeout)  # the bytes come on their own
                    now = self._take(b"")
                else:
                    data = tr.read(self.read_timeout)
                    now = self._take(data)
                    if not data and tr.exhausted:
                        self.stop("end of input")
                if self.duration is not None and now - start >= self.duration:
                    self.stop("duration reached")
        finally:
            if direct:
                tr.set_data_handler(None)  # the caller reads it again (record: IDENTIFY)
            with self._lock:
                self.stats.duration_s = self.clock() - start
                feed, self._feed = self._feed, None
            if feed is not None:
                feed.stop()
                self.stats.skeleton_error = feed.error
            if later is not None:
                self.session.records_later = later
            self._write()  # the last ones (a robot event from its thread)
        return self.stats
