"""Stream bookkeeping without threads: seq/time unwrapping, gaps, rates, staleness.

Fed one wire Sample and its host receive time at a time; returns the GloveSample. All
times are passed in, so tests drive it with synthetic clocks.
"""

from __future__ import annotations

import bisect
import collections
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..protocol.messages import QUAT_ONE, SAMPLE_DTYPE, Flag, Sample, parse_sample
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
    # both sensors VALID per row (add_block has each sensor's flags at hand), or None
    valid: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.rows)

    def host_at(self, i: int) -> float:
        h = self.host_time
        return h if isinstance(h, float) else float(h[i])

    def host_times(self) -> np.ndarray:
        h = self.host_time
        return np.full(len(self.rows), h) if isinstance(h, float) else h

    def sample(self, i: int) -> GloveSample:
        return self.samples(i, i + 1)[0]

    def samples(self, a: int = 0, b: int | None = None) -> list[GloveSample]:
        """The GloveSamples of rows ``a..b-1``, as ``add`` gives them: each row's Sample
        parsed from its bytes (sample_from_row), the rest from the columns."""
        b = len(self.rows) if b is None else b
        body = self.rows[a:b].tobytes()
        size = SAMPLE_DTYPE.itemsize
        h = self.host_time
        hosts = [h] * (b - a) if isinstance(h, float) else h[a:b].tolist()
        out = []
        for k, (index, t_us, gap, host, hq, fq) in enumerate(zip(
                self.index[a:b].tolist(), self.t_us[a:b].tolist(), self.gap[a:b].tolist(),
                hosts, self.hand_quat[a:b].tolist(), self.forearm_quat[a:b].tolist(),
                strict=True)):
            raw = parse_sample(body[k * size: (k + 1) * size])
            sh, sf = raw.sensors
            out.append(_glove_sample(
                raw.seq, index, t_us, host,
                _reading((hq[0], hq[1], hq[2], hq[3]), sh.calib_stat, sh.flags),
                _reading((fq[0], fq[1], fq[2], fq[3]), sf.calib_stat, sf.flags), gap, raw))
        return out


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
        self._last: GloveSample | None = None
        # add_block's last block: ``last`` is its last row, built when first asked for
        # (most block consumers never ask; building it was a tenth of add_block)
        self._last_cols: SampleColumns | None = None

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

    def _unwrap(self, seq: int, t: int) -> tuple[int, int]:
        """The tracker's rule for one sample's ``seq``/``t_us`` (the only copy: ``add``
        and ``add_block``'s irregular rows call it): a restart (seq back by more than
        half its range, or t_us back) starts unwrapping afresh; a seq step gives a gap
        or a duplicate; a t_us wrap adds 2^32.  Returns (gap, unwrapped t_us); the
        index is ``self._index``."""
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
        return gap, t_us

    def _account(self, last_t_us: int, hand_t: Sequence[int], fore_t: Sequence[int],
                 hand_host: float | None, fore_host: float | None, hand_resets: int,
                 fore_resets: int) -> None:
        """The rates' and validity's bookkeeping of consecutive samples of one segment
        (t_us not decreasing), the only copy (``add`` gives one sample, ``add_block`` a
        run): ``*_t`` the valid samples' t_us per sensor, ``*_host`` the receive time of
        the last valid one, ``*_resets`` how many carried RESET_SEEN.  Appending each
        sample and popping at its horizon leaves what popping once at the last
        sample's horizon leaves (the deques are sorted)."""
        horizon = last_t_us - int(self.rate_window_s * 1e6)
        dh, df = self._valid_times
        # A new time at or before the horizon would be popped, and so would every
        # older one: the deque is cleared and only the rest appended (a block's run
        # appends a read, most of which falls out at once; a Python step per time
        # popped was half of add_block's cost).
        if hand_t:
            self.valid[0] += len(hand_t)
            self.last_valid_host[0] = hand_host
            if hand_t[0] <= horizon:
                dh.clear()
                hand_t = hand_t[bisect.bisect_right(hand_t, horizon):]
            dh.extend(hand_t)
        if fore_t:
            self.valid[1] += len(fore_t)
            self.last_valid_host[1] = fore_host
            if fore_t[0] <= horizon:
                df.clear()
                fore_t = fore_t[bisect.bisect_right(fore_t, horizon):]
            df.extend(fore_t)
        if hand_resets:
            self.resets_seen[0] += hand_resets
        if fore_resets:
            self.resets_seen[1] += fore_resets
        while dh and dh[0] <= horizon:
            dh.popleft()
        while df and df[0] <= horizon:
            df.popleft()

    def add(self, s: Sample, host_time: float) -> GloveSample:
        """One sample received at ``host_time``: :meth:`take`, then :meth:`account`."""
        g = self.take(s, host_time)
        self.account(g)
        return g

    def take(self, s: Sample, host_time: float) -> GloveSample:
        """:meth:`add`'s first half, all a consumer of the sample needs: seq and t_us
        unwrapped (gaps, duplicates and restarts counted), the GloveSample built.  Its
        rates', validity's and clock fit's bookkeeping, :meth:`account`, must follow
        before the next sample is taken; GloveStream runs the sample's callbacks
        between, so a decision does not wait for it (issue 18's host-added latency)."""
        seq = s.seq
        gap, t_us = self._unwrap(seq, s.t_us)
        h, f = s.sensors
        hq, fq = h.quat, f.quat
        hf, ff = h.flags, f.flags
        # _reading's and _glove_sample's stores, written out: three calls less a sample
        r_q, r_c, r_f = _R_SET
        hand = _new(SensorReading)
        r_q(hand, (hq[0] * _SCALE, hq[1] * _SCALE, hq[2] * _SCALE, hq[3] * _SCALE))
        r_c(hand, h.calib_stat)
        r_f(hand, hf)
        fore = _new(SensorReading)
        r_q(fore, (fq[0] * _SCALE, fq[1] * _SCALE, fq[2] * _SCALE, fq[3] * _SCALE))
        r_c(fore, f.calib_stat)
        r_f(fore, ff)
        self.received += 1
        g = _new(GloveSample)
        s_seq, s_index, s_t, s_host, s_hand, s_fore, s_gap, s_raw = _G_SET
        s_seq(g, seq)
        s_index(g, self._index)
        s_t(g, t_us)
        s_host(g, host_time)
        s_hand(g, hand)
        s_fore(g, fore)
        s_gap(g, gap)
        s_raw(g, s)
        self._last = g
        self._last_cols = None
        return g

    def account(self, g: GloveSample) -> None:
        """:meth:`add`'s second half for ``g``, the sample :meth:`take` returned last."""
        t_us, host_time = g.t_us, g.host_time
        hf, ff = g.hand.flags, g.forearm.flags
        one = (t_us,)
        self._account(t_us, one if hf & _VALID else (), one if ff & _VALID else (),
                      host_time, host_time, 1 if hf & _RESET_SEEN else 0,
                      1 if ff & _RESET_SEEN else 0)
        self.clock.add(t_us * 1e-6, host_time)

    def add_block(self, rows: np.ndarray, host_time: float | np.ndarray) -> SampleColumns:
        """:meth:`add` of every row of a ``SAMPLE_DTYPE`` block (Receiver.feed_block)
        received at ``host_time``, in order, with the same state and counters after it
        and the same values per sample, as columns (tests/host/test_block_path.py).
        One implementation: a row that is not the regular case (seq + 1, t_us forward by
        less than half its range) goes through add's own :meth:`_unwrap`; between two
        such rows the regular ones take _unwrap's arithmetic for that case (index + 1,
        the same t_us base) on the column, then :meth:`_account` and the clock fit
        (``ClockEstimator.add_many``) for the run.  ``host_time``: the read's receive
        time, or one per sample (an array of ``len(rows)`` floats)."""
        if np.ndim(host_time) == 0:
            host_time = float(host_time)
            hosts = None
        else:
            host_time = hosts = np.asarray(host_time, dtype=np.float64)
        n = len(rows)
        if not n:  # most reads of a few bytes: no numpy calls for nothing
            return SampleColumns(rows, _EMPTY_I, _EMPTY_I, _EMPTY_I, host_time, _EMPTY_Q,
                                 _EMPTY_Q)
        seq = rows["seq"]  # uint16: its differences wrap as _unwrap's % SEQ_MOD does
        t = rows["t_us"].astype(np.int64)
        # regular: seq + 1 and t_us forward, no wrap (the rows _unwrap only counts on)
        regular = np.empty(n, bool)
        dt = t[1:] - t[:-1]
        regular[1:] = (seq[1:] - seq[:-1] == 1) & (dt >= 0) & (dt < T_MOD // 2)
        lt = self._last_t
        regular[0] = (lt is not None and (int(seq[0]) - self._last_seq) % SEQ_MOD == 1
                      and lt <= int(t[0]) < lt + T_MOD // 2)
        index = np.empty(n, np.int64)
        t_us = np.empty(n, np.int64)
        gap = np.zeros(n, np.int64)
        hf = rows["hand_flags"]
        ff = rows["forearm_flags"]
        hv, fv = (hf & _VALID) != 0, (ff & _VALID) != 0
        hr, fr = hf & _RESET_SEEN, ff & _RESET_SEEN  # counted where not 0
        odd = (~regular).nonzero()[0].tolist()  # the method: no flatnonzero wrapper
        seq_l = seq.tolist() if odd else None
        t_l = t.tolist() if odd else None
        bounds = [*odd, n] if odd and odd[0] == 0 else [0, *odd, n]
        for a, b in zip(bounds, bounds[1:], strict=False):
            first = a
            if not regular[a]:
                assert seq_l is not None and t_l is not None
                gap[a], t_us[a] = self._unwrap(seq_l[a], t_l[a])
                index[a] = self._index
                a += 1
            if a < b:  # _unwrap on a regular row: index + dseq (= 1), t_us = base + t
                i0 = self._index + 1
                index[a:b] = np.arange(i0, i0 + b - a)
                t_us[a:b] = t[a:b] + self._t_base
                self._index = i0 + b - a - 1
                self._last_seq = int(seq[b - 1])
                self._last_t = int(t[b - 1])
            # before the next odd row's _unwrap, which may restart (clear the rates)
            self._account_run(t_us, hv, fv, hr, fr, hosts, host_time, first, b)
        self.received += n
        cols = SampleColumns(rows, index, t_us, gap, host_time,
                             rows["hand_quat"] * _SCALE, rows["forearm_quat"] * _SCALE, hv & fv)
        self._last_cols = cols
        return cols

    def _account_run(self, t_us: np.ndarray, hv: np.ndarray, fv: np.ndarray,
                     hr: np.ndarray, fr: np.ndarray, hosts: np.ndarray | None,
                     host_time: float | np.ndarray, a: int, b: int) -> None:
        """:meth:`_account` and the clock fit of rows ``a:b`` of a block (one segment)."""
        ts = t_us[a:b]
        h, f = hv[a:b], fv[a:b]
        if hosts is None:
            hh = fh = host_time
            self.clock.add_many(ts * 1e-6, np.full(b - a, host_time))
        else:
            hosts_r = hosts[a:b]
            nh, nf = h.nonzero()[0], f.nonzero()[0]
            hh = float(hosts_r[nh[-1]]) if nh.size else None
            fh = float(hosts_r[nf[-1]]) if nf.size else None
            self.clock.add_many(ts * 1e-6, hosts_r)
        self._account(int(ts[-1]), ts[h].tolist(), ts[f].tolist(), hh, fh,  # type: ignore[arg-type]
                      int(np.count_nonzero(hr[a:b])), int(np.count_nonzero(fr[a:b])))

    @property
    def last(self) -> GloveSample | None:
        """The last sample added (``add``'s, or the last row of ``add_block``'s)."""
        c = self._last_cols
        if c is not None:
            self._last = c.sample(len(c) - 1)
            self._last_cols = None
        return self._last

    def rate(self, sensor: int) -> float:
        """Valid samples per second of device time over the last ``rate_window_s``
        (over the time seen so far when the stream is younger than that)."""
        c = self._last_cols
        last_t = int(c.t_us[-1]) if c is not None else (
            None if self._last is None else self._last.t_us)
        if last_t is None or self._first_t_us is None:
            return 0.0
        span = min(self.rate_window_s, (last_t - self._first_t_us) * 1e-6)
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
