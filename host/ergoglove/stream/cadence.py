"""When the glove's next read is due, so that a camera frame is scored between two reads
rather than in front of one.

The pipeline takes one input at a time. A live camera's frame is scored on the camera's
thread as it comes (LiveRecorder._on_frame), and scoring it (both arms, the filter, the
assistant) takes the pipeline for a few hundred microseconds on a cold cache; a glove read
that arrives meanwhile waits for it, and at 30 frames/s that is about one glove sample in
a hundred - the host-added latency's 99th percentile (issue 18). A camera frame is not in
a hurry the way a glove read is (the camera's own exposure, transfer and pose estimation
take tens of milliseconds), so when a read is due before a frame begun now would be done,
the frame waits until that read has been decided, a millisecond or so at most.

The glove's cadence is learnt from the reads themselves (the median spacing of the last
few), not from its nominal rate: the reads of a USB serial adapter or a pty coalesce and
jitter. Without a steady cadence (no glove, a paused or late one) a frame never waits.
"""

from __future__ import annotations

import collections
import contextlib
import statistics
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

Clock = Callable[[], float]


@dataclass
class CadenceStats:
    frames: int = 0  # camera frames through camera_frame()
    yielded: int = 0  # of them, waited for a read that was due
    waited_s: float = 0.0  # their waiting, in total
    max_wait_s: float = 0.0


class ReadCadence:
    """The glove's reads (:meth:`read_done`, on the read thread after each read's
    decision) and the camera's frames (:meth:`camera_frame`, on the camera thread around
    its scoring) of one pipeline.

    ``window``: reads whose spacing gives the cadence (its median); fewer than half of
    them, or a median over ``max_period_s``, is no cadence.  ``slack_s``: how early a
    read may come against its cadence.  ``max_late_s``: how late it may be before a
    waiting frame goes ahead.  ``cost_window``: camera frames whose longest scoring is
    taken as the next one's cost."""

    def __init__(self, clock: Clock = time.monotonic, *, window: int = 16,
                 max_period_s: float = 0.05, slack_s: float = 0.0003,
                 max_late_s: float = 0.001, cost_window: int = 8) -> None:
        if window < 2 or cost_window < 1:
            raise ValueError("window must be >= 2 and cost_window >= 1")
        self.clock = clock
        self.max_period_s = max_period_s
        self.slack_s = slack_s
        self.max_late_s = max_late_s
        self.stats = CadenceStats()
        self._reads: collections.deque[float] = collections.deque(maxlen=window)
        self._done = 0
        self._costs: collections.deque[float] = collections.deque(maxlen=cost_window)
        self._cv = threading.Condition()

    def read_done(self, rx_time: float) -> None:
        """A glove read received at ``rx_time`` (the clock's) has been decided."""
        with self._cv:
            self._reads.append(rx_time)
            self._done += 1
            self._cv.notify_all()

    def period(self) -> float | None:
        """The reads' cadence (s), or None without a steady one."""
        with self._cv:
            return self._period()

    def _period(self) -> float | None:
        r = self._reads
        if len(r) * 2 < (r.maxlen or 2) + 2:
            return None
        p = statistics.median(b - a for a, b in zip(r, list(r)[1:], strict=False))
        return p if 0.0 < p <= self.max_period_s else None

    def next_read(self) -> float | None:
        """When the next read is due (the clock's), or None without a cadence."""
        with self._cv:
            p = self._period()
            return None if p is None else self._reads[-1] + p

    def frame_cost(self) -> float:
        """The longest of the last camera frames' scoring (s); 0 before the first."""
        with self._cv:
            return max(self._costs, default=0.0)

    def yield_to_read(self, cost_s: float) -> float:
        """If the glove's next read is due before a frame begun now and costing
        ``cost_s`` would be done, wait until that read has been decided, or until it is
        ``max_late_s`` late.  Returns the seconds waited (0.0: the frame may go now)."""
        with self._cv:
            p = self._period()
            if p is None:
                return 0.0
            now = self.clock()
            due = self._reads[-1] + p
            if now + cost_s + self.slack_s < due:
                return 0.0  # done before the read comes
            done, until = self._done, due + self.max_late_s  # past it: not coming
            while self._done == done:
                left = until - self.clock()
                if left <= 0.0:
                    break
                self._cv.wait(left)
            return self.clock() - now

    @contextlib.contextmanager
    def camera_frame(self, lock: contextlib.AbstractContextManager[object]
                     ) -> Iterator[None]:
        """A camera frame's scoring under the pipeline's ``lock``: first
        :meth:`yield_to_read` with the recent frames' cost, then ``lock`` taken and the
        frame's own time in it measured, as the next ones' cost."""
        waited = self.yield_to_read(self.frame_cost())
        with lock:
            t0 = self.clock()
            try:
                yield
            finally:
                cost = self.clock() - t0
        with self._cv:
            self._costs.append(cost)
            st = self.stats
            st.frames += 1
            if waited > 0.0:
                st.yielded += 1
                st.waited_s += waited
                st.max_wait_s = max(st.max_wait_s, waited)
