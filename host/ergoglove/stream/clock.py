"""Firmware-to-host clock estimation from (device time, host receive time) pairs.

Every receive time is the device time plus an offset plus a non-negative delay (USB
polling, the OS, the reader thread). The delays' lower envelope is the offset, so the
estimator keeps the minimum of ``host - device`` in bins of ``bin_s`` seconds of device
time over a sliding ``window_s`` and fits a least-squares line through those minima:
intercept = offset, slope = drift. Bounded memory: ``window_s / bin_s`` bins.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass
from operator import itemgetter

import numpy as np

# a bin's device time of its minimum, and that minimum (ClockEstimator._bins)
_DEV, _OFF = itemgetter(1), itemgetter(2)


def run_starts(x: np.ndarray) -> list[int]:
    """Where each run of equal values of ``x`` starts (0 first; ``x`` not empty).
    Without np.r_ or np.flatnonzero, whose Python layers cost more than the block's
    arithmetic."""
    return [0, *((x[1:] != x[:-1]).nonzero()[0] + 1).tolist()]


@dataclass(frozen=True, slots=True)
class ClockEstimate:
    offset_s: float  # host_time - device_time at ``ref_device_s``
    drift_ppm: float  # host seconds gained per device second, in parts per million
    ref_device_s: float
    points: int  # bins used

    def device_to_host(self, device_s: float) -> float:
        return device_s + self.offset_s + (device_s - self.ref_device_s) * self.drift_ppm * 1e-6


class ClockEstimator:
    MIN_FIT_BINS = 4

    def __init__(self, window_s: float = 30.0, bin_s: float = 0.5) -> None:
        if window_s <= 0 or bin_s <= 0:
            raise ValueError("window_s and bin_s must be positive")
        self.window_s = window_s
        self.bin_s = bin_s
        # each bin: [bin index, device time of its minimum, minimum of host - device]
        self._bins: collections.deque[list[float]] = collections.deque()
        self._cache: ClockEstimate | None = None

    def reset(self) -> None:
        self._bins.clear()
        self._cache = None

    def add(self, device_s: float, host_s: float) -> None:
        off = host_s - device_s
        idx = device_s // self.bin_s
        bins = self._bins
        if bins and bins[-1][0] == idx:
            if off < bins[-1][2]:
                bins[-1][1] = device_s
                bins[-1][2] = off
                if len(bins) <= 2:  # else the fit leaves the filling bin out: unchanged
                    self._cache = None
            return
        if bins and idx < bins[-1][0]:  # device time went backwards: a new epoch
            bins.clear()
        bins.append([idx, device_s, off])
        while bins and bins[0][0] < idx - self.window_s / self.bin_s:
            bins.popleft()
        self._cache = None

    def add_many(self, device_s: np.ndarray, host_s: np.ndarray) -> None:
        """:meth:`add` of each pair in order, without a call per pair: of a run of pairs
        in one bin only the first with the run's least ``host - device`` can change the
        bins (add keeps a bin's minimum, the first on a tie), so add is called with that
        pair alone - the same calls' end state, one call per bin instead of per sample.
        ``device_s`` must not go backwards (the tracker resets at a restart first)."""
        n = len(device_s)
        if not n:
            return
        off = host_s - device_s
        idx = np.floor_divide(device_s, self.bin_s)  # numpy's float // is Python's
        starts = run_starts(idx)
        for a, b in zip(starts, [*starts[1:], n], strict=True):
            self.add_min(device_s, host_s, off, a, b)

    def add_min(self, device_s: np.ndarray, host_s: np.ndarray, off: np.ndarray, a: int,
                b: int) -> None:
        """add_many of pairs ``a:b``, all in one bin (``off``: host - device)."""
        j = a + int(off[a:b].argmin())  # the first of equal minima (the method: no wrapper)
        self.add(float(device_s[j]), float(host_s[j]))

    def estimate(self) -> ClockEstimate | None:
        if self._cache is not None:
            return self._cache
        bins = self._bins
        if not bins:
            return None
        # the newest bin is still filling: it is used only when it is all there is
        pts = list(bins)
        if len(pts) > 2:
            del pts[-1]
        n = len(pts)
        ref = pts[-1][1]
        if n < self.MIN_FIT_BINS:  # too short a baseline for a slope: the envelope alone
            best = min(pts, key=_OFF)
            est = ClockEstimate(best[2], 0.0, best[1], n)
        else:
            # The least-squares line, the same operations in the same order as ever
            # (sums left to right, ``** 2``: pow's rounding, not x * x's); lists rather
            # than generators and each x - mx once: a refit per bin was a quarter of
            # the glove clock's cost.
            xs = [d - ref for d in map(_DEV, pts)]
            ys = list(map(_OFF, pts))
            mx = sum(xs) / n
            my = sum(ys) / n
            dx = [x - mx for x in xs]
            sxx = sum([d ** 2 for d in dx])
            slope = sum([d * (y - my) for d, y in zip(dx, ys, strict=True)]) / sxx \
                if sxx > 0 else 0.0
            est = ClockEstimate(my - slope * mx, slope * 1e6, ref, n)
        self._cache = est
        return est
