"""Exposure bookkeeping of one station boot: time at each RULA action level, decisions,
faults, per shift and over a rolling window, from the station's messages.

Counting is order-independent and idempotent, so the live stream, a history reply and a
station's own ledger can be merged without counting anything twice: every message is
identified by (boot, channel, seq) and kept in a :class:`RangeSet`; a duplicate is
refused. The time between two scored frames ``n-1`` and ``n`` (consecutive on the
``rula`` channel) is attributed to the action level of frame ``n-1``, once, when the
second of the two is known - whichever arrives first. An interval longer than
``MAX_INTERVAL_S`` (a pause, a lost stretch) is not exposure: it is counted as a gap.
Action level 0 is "not scored" (no skeleton yet, invalid frame).
"""

from __future__ import annotations

import bisect
import calendar
import collections
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .protocol import Envelope

LEVELS = 5  # 0 = not scored, then RULA action levels 1..4
MAX_INTERVAL_S = 1.0  # glove frames come at 100 Hz: a longer interval is a gap
RECENT_FRAMES = 4096  # scored frames remembered to pair with a late neighbour
BUCKET_S = 10.0  # rolling-window resolution


class RangeSet:
    """A set of non-negative integers kept as sorted disjoint [lo, hi] ranges: a whole
    shift of sequence numbers with a few gaps costs a few pairs."""

    def __init__(self, ranges: Iterable[Iterable[int]] = ()) -> None:
        self._lo: list[int] = []
        self._hi: list[int] = []
        for r in ranges:
            lo, hi = (int(x) for x in r)
            if not 0 <= lo <= hi:
                raise ValueError(f"range [{lo}, {hi}] is not 0 <= lo <= hi")
            self._merge_range(lo, hi)

    def _merge_range(self, lo: int, hi: int) -> None:
        i = bisect.bisect_left(self._hi, lo - 1)
        j = bisect.bisect_right(self._lo, hi + 1)
        if i < j:
            lo, hi = min(lo, self._lo[i]), max(hi, self._hi[j - 1])
        self._lo[i:j] = [lo]
        self._hi[i:j] = [hi]

    def __contains__(self, v: int) -> bool:
        i = bisect.bisect_right(self._lo, v) - 1
        return i >= 0 and v <= self._hi[i]

    def add(self, v: int) -> bool:
        """Add ``v``; False if it was already there."""
        if v in self:
            return False
        self._merge_range(v, v)
        return True

    def __len__(self) -> int:
        return sum(h - lo + 1 for lo, h in zip(self._lo, self._hi, strict=True))

    @property
    def max(self) -> int:
        return self._hi[-1] if self._hi else -1

    def missing(self) -> int:
        """Numbers below the largest one seen that never came."""
        return self.max + 1 - len(self)

    def to_json(self) -> list[list[int]]:
        return [[lo, h] for lo, h in zip(self._lo, self._hi, strict=True)]


@dataclass(frozen=True)
class Shifts:
    """Shift boundaries: the hours (UTC + ``utc_offset_h``) at which a shift starts."""

    starts_h: tuple[int, ...] = (6, 14, 22)
    utc_offset_h: float = 0.0

    def label(self, wall: float) -> str:
        """The shift ``wall`` falls in, named by its start: "2026-12-16T06"."""
        local = wall + self.utc_offset_h * 3600.0
        tm = time.gmtime(local)
        day0 = calendar.timegm((tm.tm_year, tm.tm_mon, tm.tm_mday, 0, 0, 0))
        hour = (local - day0) / 3600.0
        starts = sorted(self.starts_h)
        past = [h for h in starts if h <= hour]
        if past:
            return time.strftime("%Y-%m-%d", tm) + f"T{past[-1]:02d}"
        prev = time.gmtime(day0 - 1)  # before the first start: yesterday's last shift
        return time.strftime("%Y-%m-%d", prev) + f"T{starts[-1]:02d}"


def _zeros() -> list[float]:
    return [0.0] * LEVELS


@dataclass
class Ledger:
    """One station boot's counts. Feed every decoded :class:`Envelope` to :meth:`add`."""

    site: str
    station: str
    boot: str
    worker: str = ""
    shifts: Shifts = field(default_factory=Shifts)
    level_s: list[float] = field(default_factory=_zeros)
    by_shift: dict[str, list[float]] = field(default_factory=dict)
    buckets: dict[int, list[float]] = field(default_factory=dict)  # wall // BUCKET_S
    decisions: int = 0
    decisions_by_cause: dict[str, int] = field(default_factory=dict)
    decisions_by_shift: dict[str, int] = field(default_factory=dict)
    faults: int = 0  # faults raised
    faults_by_kind: dict[str, int] = field(default_factory=dict)
    active_faults: set[str] = field(default_factory=set)
    pauses: int = 0  # scored-frame intervals too long to be exposure
    duplicates: int = 0
    last_wall: float = 0.0
    last_status: dict[str, Any] = field(default_factory=dict)
    seen: dict[str, RangeSet] = field(default_factory=dict)
    _recent: collections.OrderedDict[int, tuple[float, int, float]] = field(
        default_factory=collections.OrderedDict, repr=False)

    # ------------------------------------------------------------------ input
    def add(self, env: Envelope) -> bool:
        """Count ``env``; False (and counted as a duplicate) if it was counted before."""
        rs = self.seen.setdefault(env.channel, RangeSet())
        if not rs.add(env.seq):
            self.duplicates += 1
            return False
        if env.worker:
            self.worker = env.worker
        self.last_wall = max(self.last_wall, env.wall)
        m = env.msg
        if env.channel == "rula":
            level = int(m["scores"].get("action_level", 0)) if m.get("valid") else 0
            self._frame(env.seq, float(m["t"]), min(max(level, 0), LEVELS - 1), env.wall)
        elif env.channel == "decisions":
            self.decisions += 1
            c = str(m.get("cause", ""))
            self.decisions_by_cause[c] = self.decisions_by_cause.get(c, 0) + 1
            s = self.shifts.label(env.wall)
            self.decisions_by_shift[s] = self.decisions_by_shift.get(s, 0) + 1
        elif env.channel == "fault":
            kind = str(m["kind"])
            if m["active"]:
                self.faults += 1
                self.faults_by_kind[kind] = self.faults_by_kind.get(kind, 0) + 1
                self.active_faults.add(kind)
            else:
                self.active_faults.discard(kind)
        elif env.channel == "status":
            self.last_status = dict(m)
        return True

    def _frame(self, seq: int, t: float, level: int, wall: float) -> None:
        r = self._recent
        prev = r.get(seq - 1)
        if prev is not None:
            self._interval(prev[0], t, prev[1], wall)
        nxt = r.get(seq + 1)
        if nxt is not None:
            self._interval(t, nxt[0], level, nxt[2])
        r[seq] = (t, level, wall)
        while len(r) > RECENT_FRAMES:
            r.popitem(last=False)

    def _interval(self, t0: float, t1: float, level: int, wall: float) -> None:
        dt = t1 - t0
        if not 0.0 < dt <= MAX_INTERVAL_S:
            self.pauses += 1
            return
        self.level_s[level] += dt
        self.by_shift.setdefault(self.shifts.label(wall), _zeros())[level] += dt
        self.buckets.setdefault(int(wall // BUCKET_S), _zeros())[level] += dt

    # ------------------------------------------------------------------ reading
    def gaps(self) -> int:
        """Messages of this boot that never arrived (over all channels)."""
        return sum(r.missing() for r in self.seen.values())

    def received(self) -> int:
        return sum(len(r) for r in self.seen.values())

    def window(self, now: float, window_s: float) -> list[float]:
        """Seconds per level over the last ``window_s`` (wall clock) before ``now``."""
        lo = int((now - window_s) // BUCKET_S)
        out = _zeros()
        for b, v in self.buckets.items():
            if b >= lo:
                for i in range(LEVELS):
                    out[i] += v[i]
        return out

    def prune(self, now: float, keep_s: float) -> None:
        lo = int((now - keep_s) // BUCKET_S)
        for b in [b for b in self.buckets if b < lo]:
            del self.buckets[b]

    # ------------------------------------------------------------------ snapshot
    def to_json(self) -> dict[str, Any]:
        return {
            "site": self.site, "station": self.station, "boot": self.boot,
            "worker": self.worker, "level_s": self.level_s, "by_shift": self.by_shift,
            "buckets": {str(k): v for k, v in self.buckets.items()},
            "decisions": self.decisions, "decisions_by_cause": self.decisions_by_cause,
            "decisions_by_shift": self.decisions_by_shift, "faults": self.faults,
            "faults_by_kind": self.faults_by_kind, "active_faults": sorted(self.active_faults),
            "pauses": self.pauses, "last_wall": self.last_wall,
            "seen": {c: r.to_json() for c, r in self.seen.items()},
            "recent": [[s, *v] for s, v in self._recent.items()],
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any], shifts: Shifts | None = None) -> Ledger:
        """A station's ledger as it answered ``query/ledger``; ValueError if malformed."""
        try:
            led = cls(str(d["site"]), str(d["station"]), str(d["boot"]), str(d["worker"]),
                      shifts or Shifts())
            led.level_s = [float(x) for x in d["level_s"]][:LEVELS]
            if len(led.level_s) != LEVELS:
                raise ValueError("level_s needs 5 values")
            led.by_shift = {str(k): [float(x) for x in v] for k, v in d["by_shift"].items()}
            led.buckets = {int(k): [float(x) for x in v] for k, v in d["buckets"].items()}
            led.decisions = int(d["decisions"])
            led.decisions_by_cause = {str(k): int(v)
                                      for k, v in d["decisions_by_cause"].items()}
            led.decisions_by_shift = {str(k): int(v)
                                      for k, v in d["decisions_by_shift"].items()}
            led.faults = int(d["faults"])
            led.faults_by_kind = {str(k): int(v) for k, v in d["faults_by_kind"].items()}
            led.active_faults = {str(x) for x in d["active_faults"]}
            led.pauses = int(d["pauses"])
            led.last_wall = float(d["last_wall"])
            led.seen = {str(c): RangeSet(r) for c, r in d["seen"].items()}
            for s, t, lvl, w in d["recent"]:
                led._recent[int(s)] = (float(t), int(lvl), float(w))
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ValueError(f"ledger: {e}") from None
        return led


def add_levels(a: list[float], b: list[float]) -> list[float]:
    return [x + y for x, y in zip(a, b, strict=True)]


__all__ = ["BUCKET_S", "LEVELS", "MAX_INTERVAL_S", "Ledger", "RangeSet", "Shifts",
           "add_levels"]
