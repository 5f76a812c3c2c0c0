"""Stream bookkeeping without threads: seq/time unwrapping, gaps, rates, staleness.

Fed one wire Sample and its host receive time at a time; returns the GloveSample. All
times are passed in, so tests drive it with synthetic clocks.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from ..protocol.messages import QUAT_ONE, Flag, Sample, sample_from_row
from .clock import ClockEstimate, ClockEstimator
from .types import GloveSample, SensorReading

_SCALE = 1.0 / QUAT_ONE
SEQ_MOD = 1 << 16
T_MOD = 1 << 32
# Plain ints for the per-sample flag tests: an IntFlag ``&`` builds an enum member each
# time (two thirds of add()'s cost when profiled).
_VALID = int(Flag.VALID)
_RESET_SEEN = int(Flag.RESET_SEEN)
# Built through the slot descriptors, as protocol.messages.parse_sample does (same
# classes and values, without the frozen __init__'s per-field object.__setattr__).
_new = object.__new__
_EMPTY_I = np.zeros(0, np.int64)
_EMPTY_Q = np.zeros((0, 4))
_R_SET = tuple(getattr(SensorReading, f).__set__ for f in ("quat", "calib_stat", "flags"))
_G_SET = tuple(getattr(GloveSample, f).__set__ for f in (
    "seq", "index", "t_us", "host_time", "hand", "forearm", "gap", "raw"))


def _reading(quat: tuple[float, float, float, float], calib_stat: int,
             flags: int) -> SensorReading:
    o = _new(SensorReading)
    q, c, f = _R_SET
    q(o, quat)
    c(o, calib_stat)
    f(o, flags)
    return o


def _glove_sample(seq: int, index: int, t_us: int, host_time: float, hand: SensorReading,
                  fore: SensorReading, gap: int, raw: Sample) -> GloveSample:
    o = _new(GloveSample)
    s_seq, s_index, s_t, s_host, s_hand, s_fore, s_gap, s_raw = _G_SET
    s_seq(o, seq)
    s_index(o, index)
    s_t(o, t_us)
    s_host(o, host_time)
    s_hand(o, hand)
    s_fore(o, fore)
    s_gap(o, gap)
    s_raw(o, raw)
    return o


@dataclass(frozen=True, slots=True)
class SampleColumns:
    """A block of tracked samples as columns (:meth:`SampleTracker.add_block`): what
    ``add`` gives per sample, without an object per sample.  ``hand_quat`` /
    ``forearm_quat``: (n, 4) floats, raw / 16384; ``*_flags``/``*_calib``: as on the
    wire; ``index``/``t_us`` unwrapped; ``gap``: samples missing just before each.
    :meth:`sample` builds the i-th GloveSample for a consumer that wants objects."""

    rows: np.ndarray  # the SAMPLE_DTYPE block, as received
    index: np.ndarray
    t_us: np.ndarray
    gap: np.ndarray
    host_time: float | np.ndarray  # the read's, or one per sample
    hand_quat: np.ndarray
    forearm_quat: np.ndarray

    def __len__(self) -> int:
        return len(self.rows)

    def host_at(self, i: int) -> float:
        h = self.host_time
        return h if isinstance(h, float) else float(h[i])

    def host_times(self) -> np.ndarray:
        h = self.host_time
        return np.full(len(self.rows), h) if isinstance(h, float) else h

    def sample(self, i: int) -> GloveSample:
        r = self.rows[i]
        hq, fq = self.hand_quat[i].tolist(), self.forearm_quat[i].tolist()
        return _glove_sample(
            int(r["seq"]), int(self.index[i]), int(self.t_us[i]), self.host_at(i),
            _reading((hq[0], hq[1], hq[2], hq[3]), int(r["hand_calib"]),
                     int(r["hand_flags"])),
            _reading((fq[0], fq[1], fq[2], fq[3]), int(r["forearm_calib"]),
                     int(r["forearm_flags"])),
            int(self.gap[i]), sample_from_row(r))


@dataclass(frozen=True, slots=True)
class StreamStats:
    received: int  # samples delivered
    gaps: int  # samples missing according to seq (sum of all gaps)
    gap_events: int  # how many times seq jumped
    duplicates: int  # samples with the seq of the previous one
    restarts: int  # device restarts seen (seq/time went backwards, or IDENTIFY)
    valid: tuple[int, int]  # samples with VALID set, per sensor
    resets_seen: tuple[int, int]  # RESET_SEEN events, per sensor


class SampleTracker:
    """Unwraps seq and t_us, counts gaps, estimates the clock, tracks per-sensor rates.

    A jump of ``seq`` by more than half its range backwards, or of ``t_us`` backwards, is
    taken as a device restart (not a gap): unwrapping and the clock fit start afresh.
    """

    def __init__(self, rate_window_s: float = 1.0, clock_window_s: float = 30.0) -> None:
        self.rate_window_s = rate_window_s
        self.clock = ClockEstimator(window_s=clock_window_s)
        self._last_seq: int | None = None
        self._index = 0
        self._last_t: int | None = None
        self._t_base = 0  # multiple of 2^32 added to the raw t_us
        self._first_t_us: int | None = None
        self._valid_times: tuple[collections.deque[int], collections.deque[int]] = (
            collections.deque(), collections.deque())
        self.last_valid_host: list[float | None] = [None, None]
        self.received = 0
        self.gaps = 0
        self.gap_events = 0
        self.duplicates = 0
        self.restarts = 0
        self.valid = [0, 0]
        self.resets_seen = [0, 0]
        self.last: GloveSample | None = None

    def device_restarted(self) -> None:
        """Forget the unwrapping state (the device booted: seq and clock start over)."""
        if self._last_seq is not None:
            self.restarts += 1
        self._last_seq = None
        self._last_t = None
        self._t_base = 0
        self._first_t_us = None
        self.clock.reset()
        for d in self._valid_times:
            d.clear()

    def add(self, s: Sample, host_time: float) -> GloveSample:
        seq, t = s.seq, s.t_us
        gap = 0
        if self._last_t is not None:
            dt = (t - self._last_t) % T_MOD
            dseq = (seq - self._last_seq) % SEQ_MOD  # type: ignore[operator]
            if dt >= T_MOD // 2 or dseq >= SEQ_MOD // 2:
                self.device_restarted()  # went backwards: not a gap
        if self._last_seq is None:
            self._index = seq
            self._t_base = 0
        else:
            dseq = (seq - self._last_seq) % SEQ_MOD
            if dseq == 0:
                self.duplicates += 1
            else:
                gap = dseq - 1
                if gap:
                    self.gaps += gap
                    self.gap_events += 1
            self._index += dseq
            if t < self._last_t:  # type: ignore[operator]
                self._t_base += T_MOD
        self._last_seq = seq
        self._last_t = t
        t_us = self._t_base + t
        if self._first_t_us is None:
            self._first_t_us = t_us
        h, f = s.sensors
        hq, fq = h.quat, f.quat
        hand = _reading((hq[0] * _SCALE, hq[1] * _SCALE, hq[2] * _SCALE, hq[3] * _SCALE),
                        h.calib_stat, h.flags)
        fore = _reading((fq[0] * _SCALE, fq[1] * _SCALE, fq[2] * _SCALE, fq[3] * _SCALE),
                        f.calib_stat, f.flags)
        horizon = t_us - int(self.rate_window_s * 1e6)
        # The two sensors written out: a loop over (index, flags) pairs cost a fifth of add().
        hf, ff = h.flags, f.flags
        dh, df = self._valid_times
        if hf & _VALID:
            self.valid[0] += 1
            self.last_valid_host[0] = host_time
            dh.append(t_us)
        if ff & _VALID:
            self.valid[1] += 1
            self.last_valid_host[1] = host_time
            df.append(t_us)
        if (hf | ff) & _RESET_SEEN:
            if hf & _RESET_SEEN:
                self.resets_seen[0] += 1
            if ff & _RESET_SEEN:
                self.resets_seen[1] += 1
        while dh and dh[0] <= horizon:
            dh.popleft()
        while df and df[0] <= horizon:
            df.popleft()
        self.clock.add(t_us * 1e-6, host_time)
        self.received += 1
        g = _glove_sample(seq, self._index, t_us, host_time, hand, fore, gap, s)
        self.last = g
        return g

    def add_block(self, rows: np.ndarray, host_time: float | np.ndarray) -> SampleColumns:
        """:meth:`add` of every row of a ``SAMPLE_DTYPE`` block (Receiver.feed_block)
        received at ``host_time``, in order, with the same state and counters after it
        and the same values per sample, as columns (tests/host/test_block_path.py).
        The rules are add's, written on arrays: a restart (seq back by more than half
        its range, or t_us back) starts unwrapping afresh; seq steps give gaps and
        duplicates; t_us wraps add 2^32.  Restarts split the block into segments; the
        clock fit, rates and last-valid times follow the segments.  ``host_time``: the
        read's receive time, or one per sample (an array of ``len(rows)`` floats)."""
        if np.ndim(host_time) == 0:
            host_time = float(host_time)
        else:
            host_time = np.asarray(host_time, dtype=np.float64)
        n = len(rows)
        if not n:  # most reads of a few bytes: no numpy calls for nothing
            return SampleColumns(rows, _EMPTY_I, _EMPTY_I, _EMPTY_I, host_time, _EMPTY_Q,
                                 _EMPTY_Q)
        seq = rows["seq"].astype(np.int64)
        t = rows["t_us"].astype(np.int64)
        prev_seq = np.empty(n, np.int64)
        prev_t = np.empty(n, np.int64)
        prev_seq[1:], prev_t[1:] = seq[:-1], t[:-1]
        has_prev = np.ones(n, bool)
        if n and self._last_t is not None:
            prev_seq[0], prev_t[0] = self._last_seq, self._last_t
        elif n:
            has_prev[0] = False
        dseq = (seq - prev_seq) % SEQ_MOD
        back = ((t - prev_t) % T_MOD >= T_MOD // 2) | (dseq >= SEQ_MOD // 2)
        restart = has_prev & back
        start = restart | ~has_prev  # a segment starts afresh: index = seq, no t base
        go_on = ~start
        # index: seq at a segment's start, then + dseq; t_us: + 2^32 at each wrap
        step = np.where(go_on, dseq, 0)
        wrap = go_on & (t < prev_t)
        first = np.flatnonzero(start)
        cs, cw = np.cumsum(step), np.cumsum(wrap)
        if first.size:
            seg = np.cumsum(start)  # 0: the samples continuing the tracker's segment
            cat = np.concatenate
            base_i = cat(([self._index], seq[first]))
            base_w = cat(([0], cw[first] - wrap[first]))
            base_s = cat(([0], cs[first] - step[first]))
            base_tb = cat(([self._t_base], np.zeros(len(first), np.int64)))
            index = base_i[seg] + cs - base_s[seg]
            t_us = t + base_tb[seg] + T_MOD * (cw - base_w[seg])
        else:  # the usual block: one segment, continuing
            index = self._index + cs
            t_us = t + self._t_base + T_MOD * cw
        gap = np.where(go_on & (dseq > 0), dseq - 1, 0)
        self.duplicates += int(np.count_nonzero(go_on & (dseq == 0)))
        self.gaps += int(gap.sum())
        self.gap_events += int(np.count_nonzero(gap))
        hf = rows["hand_flags"]
        ff = rows["forearm_flags"]
        hv, fv = (hf & _VALID) != 0, (ff & _VALID) != 0
        self.valid[0] += int(np.count_nonzero(hv))
        self.valid[1] += int(np.count_nonzero(fv))
        self.resets_seen[0] += int(np.count_nonzero(hf & _RESET_SEEN))
        self.resets_seen[1] += int(np.count_nonzero(ff & _RESET_SEEN))
        if n:
            for k, v in enumerate((hv, fv)):
                if v.any():  # the last valid sample's receive time
                    self.last_valid_host[k] = (host_time if isinstance(host_time, float)
                                               else float(host_time[np.flatnonzero(v)[-1]]))
            # each segment in turn: a restart resets the clock fit and the rates
            seg_starts = [0, *first[first > 0].tolist()]
            for a, b in zip(seg_starts, [*seg_starts[1:], n], strict=True):
                if start[a]:
                    if has_prev[a]:
                        self._last_seq = int(prev_seq[a])  # what add() would hold
                        self.device_restarted()
                    self._first_t_us = int(t_us[a])
                elif self._first_t_us is None:
                    self._first_t_us = int(t_us[a])
                dev = t_us[a:b] * 1e-6
                self.clock.add_many(dev, np.full(b - a, host_time)
                                    if isinstance(host_time, float) else host_time[a:b])
                # add() appends every valid t_us and pops those at or before the
                # horizon of each sample: with t_us not decreasing, what is left is
                # the appended ones after the last sample's horizon
                horizon = int(t_us[b - 1]) - int(self.rate_window_s * 1e6)
                for d, v in zip(self._valid_times, (hv, fv), strict=True):
                    d.extend(t_us[a:b][v[a:b]].tolist())
                    while d and d[0] <= horizon:
                        d.popleft()
            self._last_seq = int(seq[-1])
            self._last_t = int(t[-1])
            self._index = int(index[-1])
            self._t_base = int(t_us[-1] - t[-1])
        self.received += n
        cols = SampleColumns(rows, index, t_us, gap, host_time,
                             rows["hand_quat"] * _SCALE, rows["forearm_quat"] * _SCALE)
        if n:
            self.last = cols.sample(n - 1)
        return cols

    def rate(self, sensor: int) -> float:
        """Valid samples per second of device time over the last ``rate_window_s``
        (over the time seen so far when the stream is younger than that)."""
        if self.last is None or self._first_t_us is None:
            return 0.0
        span = min(self.rate_window_s, (self.last.t_us - self._first_t_us) * 1e-6)
        d = self._valid_times[sensor]
        if span <= 0:
            return 0.0
        return len(d) / span if span >= self.rate_window_s else max(len(d) - 1, 0) / span

    def age(self, sensor: int, now: float) -> float | None:
        """Seconds since the last valid sample of ``sensor`` was received, or None."""
        t = self.last_valid_host[sensor]
        return None if t is None else now - t

    def clock_estimate(self) -> ClockEstimate | None:
        return self.clock.estimate()

    def stats(self) -> StreamStats:
        return StreamStats(self.received, self.gaps, self.gap_events, self.duplicates,
                           self.restarts, (self.valid[0], self.valid[1]),
                           (self.resets_seen[0], self.resets_seen[1]))
