"""Exposure bookkeeping of one station boot: time at each RULA action level, decisions,
faults, per shift and over a rolling window, from the station's messages.

Counting is order-independent and idempotent, so the live stream, a history reply and a
station's own ledger can be merged without counting anything twice: every message is
identified by (boot, channel, seq) and kept in a :class:`RangeSet`; a duplicate is
refused. The time between two consecutive scored frames of one kind is attributed to
the action level of the earlier one (:class:`Track`); a frame that arrives late splits
the interval it falls in, so the totals do not depend on the arrival order. An interval
longer than ``MAX_INTERVAL_S`` (a pause, a lost stretch) is not exposure: it is counted
as a pause.
Action level 0 is "not scored" (no skeleton yet, invalid frame).
"""

from __future__ import annotations

import bisect
import calendar
import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .protocol import Envelope

LEVELS = 5  # 0 = not scored, then RULA action levels 1..4
MAX_INTERVAL_S = 1.0  # glove frames come at 100 Hz: a longer interval is a gap
RECENT_FRAMES = 2048  # scored frames per kind remembered to place a late one (~20 s)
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
        hi = self._hi
        if hi and v == hi[-1] + 1:  # the next number in order: the common case
            hi[-1] = v
            return True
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


_LABELS: dict[tuple[tuple[int, ...], float], dict[float, str]] = {}


@dataclass(frozen=True)
class Shifts:
    """Shift boundaries: the hours (UTC + ``utc_offset_h``) at which a shift starts."""

    starts_h: tuple[int, ...] = (6, 14, 22)
    utc_offset_h: float = 0.0

    def label(self, wall: float) -> str:
        """The shift ``wall`` falls in, named by its start: "2026-12-16T06"."""
        # Shifts start on whole local hours: one label per local hour, kept (the
        # ledger asks for every scored frame, 100 a second).
        hour = (wall + self.utc_offset_h * 3600.0) // 3600.0
        cache = _LABELS.setdefault((self.starts_h, self.utc_offset_h), {})
        got = cache.get(hour)
        if got is None:
            if len(cache) > 4096:
                cache.clear()
            got = cache[hour] = self._label(hour * 3600.0 - self.utc_offset_h * 3600.0)
        return got

    def _label(self, wall: float) -> str:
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


class Track:
    """The scored frames of one kind (glove steps, skeleton steps: within a kind the
    pipeline's times strictly increase) as a piecewise-constant action level over
    time. Frames are placed by their time, so a late frame splits the interval it
    falls in: the integral is the same whatever order the frames arrive in."""

    def __init__(self, shifts: Shifts) -> None:
        self.shifts = shifts
        self.t: list[float] = []
        self.lv: list[int] = []
        self.wall: list[float] = []
        self.floor = -math.inf  # frames at or before this were forgotten: not placeable
        self.level_s = _zeros()
        self.by_shift: dict[str, list[float]] = {}
        self.buckets: dict[int, list[float]] = {}
        self.pauses = 0  # intervals too long to be exposure
        self.late = 0  # frames older than what is remembered

    def _apply(self, i: int, sign: float) -> None:
        """Add (sign 1) or take back (-1) the interval from frame i to frame i+1."""
        dt = self.t[i + 1] - self.t[i]
        if not 0.0 < dt <= MAX_INTERVAL_S:
            self.pauses += int(sign)
            return
        lvl, wall = self.lv[i], self.wall[i + 1]
        self.level_s[lvl] += sign * dt
        self.by_shift.setdefault(self.shifts.label(wall), _zeros())[lvl] += sign * dt
        self.buckets.setdefault(int(wall // BUCKET_S), _zeros())[lvl] += sign * dt

    def add(self, t: float, level: int, wall: float) -> None:
        if not math.isfinite(t) or t <= self.floor:
            self.late += 1
            return
        i = bisect.bisect_left(self.t, t)
        if i < len(self.t) and self.t[i] == t:
            self.late += 1  # two frames of one kind at one time: not from a pipeline
            return
        if 0 < i < len(self.t):
            self._apply(i - 1, -1.0)  # the interval the new frame splits
        self.t.insert(i, t)
        self.lv.insert(i, level)
        self.wall.insert(i, wall)
        if i > 0:
            self._apply(i - 1, 1.0)
        if i + 1 < len(self.t):
            self._apply(i, 1.0)
        if len(self.t) > RECENT_FRAMES:
            drop = len(self.t) - RECENT_FRAMES // 2
            self.floor = self.t[drop - 1]
            del self.t[:drop], self.lv[:drop], self.wall[:drop]

    def to_json(self) -> dict[str, Any]:
        return {"t": self.t, "lv": self.lv, "wall": self.wall,
                "floor": None if self.floor == -math.inf else self.floor,
                "level_s": self.level_s, "by_shift": self.by_shift,
                "buckets": {str(k): v for k, v in self.buckets.items()},
                "pauses": self.pauses, "late": self.late}

    @classmethod
    def from_json(cls, d: Mapping[str, Any], shifts: Shifts) -> Track:
        tr = cls(shifts)
        tr.t = [float(x) for x in d["t"]]
        tr.lv = [min(max(int(x), 0), LEVELS - 1) for x in d["lv"]]
        tr.wall = [float(x) for x in d["wall"]]
        if not len(tr.t) == len(tr.lv) == len(tr.wall) or tr.t != sorted(tr.t):
            raise ValueError("track: t, lv, wall must be equally long, t increasing")
        tr.floor = -math.inf if d["floor"] is None else float(d["floor"])
        tr.level_s = _levels(d["level_s"])
        tr.by_shift = {str(k): _levels(v) for k, v in d["by_shift"].items()}
        tr.buckets = {int(k): _levels(v) for k, v in d["buckets"].items()}
        tr.pauses, tr.late = int(d["pauses"]), int(d["late"])
        return tr


class LevelRuns:
    """The station's side of the ``levels`` channel: the scored frames of one kind as
    a run-length encoding that loses nothing of what :class:`Track` integrates.

    A *run* is a stretch of consecutive intervals (frame i to frame i+1, each
    0 < dt <= ``MAX_INTERVAL_S``) that carry one level (frame i's) and whose later
    frame's wall clock falls in one ``BUCKET_S`` bucket, so its seconds belong to one
    rolling-window bucket and one shift (shifts start on whole local hours, bucket
    boundaries as long as the UTC offset is a whole number of 10 s, as every time zone
    is). ``t1 - t0`` is then exactly what :class:`Track` adds up from the frames
    (frames in order: a station's own pipeline). :meth:`frame` returns the runs that
    ended with this frame, :meth:`heartbeat` the open run so far, :meth:`close` the
    open run as closed."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.prev: tuple[float, int] | None = None  # the last frame: (t, level)
        self.open: dict[str, Any] | None = None
        self.runs = 0
        self._beat: tuple[int, int] | None = None  # (run, frames) of the last heartbeat

    def _msg(self, end: str) -> dict[str, Any]:
        return {**self.open, "end": end}

    def frame(self, t: float, level: int, wall: float) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        prev, self.prev = self.prev, (t, level)
        if prev is None:
            return out
        t_prev, lv_prev = prev
        op = self.open
        if not 0.0 < t - t_prev <= MAX_INTERVAL_S:
            if op is not None:
                out.append(self._msg("pause"))
                self.open = None
            return out
        bucket = int(wall // BUCKET_S)
        if op is not None and int(op["wall"] // BUCKET_S) != bucket:
            out.append(self._msg("bucket"))
            op = self.open = None
        if op is None:
            op = self.open = {"kind": self.kind, "run": self.runs, "level": lv_prev,
                              "t0": t_prev, "t1": t, "frames": 1, "wall": wall}
            self.runs += 1
        else:
            op["t1"] = t
            op["frames"] += 1
        if level != op["level"]:  # the run ends here: said at once, not at the next frame
            out.append(self._msg("level"))
            self.open = None
        return out

    def heartbeat(self) -> dict[str, Any] | None:
        """The open run so far; None if there is none, or it has not grown since the
        last heartbeat (a station without new frames says nothing new)."""
        op = self.open
        if op is None or self._beat == (op["run"], op["frames"]):
            return None
        self._beat = (op["run"], op["frames"])
        return self._msg("open")

    def close(self) -> dict[str, Any] | None:
        msg = None if self.open is None else self._msg("close")
        self.open = None
        self.prev = None
        return msg


class RunTrack:
    """The fleet's side of ``levels``: the same totals as a :class:`Track` of the
    frames. A run is counted as it grows (its heartbeats, each the run so far) and
    when it ends: the seconds already counted of a run are remembered, so a heartbeat
    adds only what is new, a late or repeated heartbeat adds nothing, and the run's
    end adds the rest; a message of a run that has ended adds nothing."""

    def __init__(self, shifts: Shifts) -> None:
        self.shifts = shifts
        self.level_s = _zeros()
        self.by_shift: dict[str, list[float]] = {}
        self.buckets: dict[int, list[float]] = {}
        self.pauses = 0
        self.late = 0  # messages of a run that had ended
        self.counted: dict[int, float] = {}  # open run -> its seconds counted so far
        self.ended = RangeSet()

    def add(self, m: Mapping[str, Any]) -> None:
        run = int(m["run"])
        if run < 0 or run in self.ended:
            self.late += 1
            return
        s = float(m["t1"]) - float(m["t0"])
        if not 0.0 <= s <= int(m["frames"]) * MAX_INTERVAL_S:  # no interval is longer
            self.late += 1
            return
        before = self.counted.get(run, 0.0)
        end = m["end"]
        if end == "open":
            if s <= before:
                return
            self.counted[run] = s
        else:
            self.counted.pop(run, None)
            self.ended.add(run)
            self.pauses += end == "pause"
        dt = s - before
        if dt <= 0.0:
            return
        lvl, wall = min(max(int(m["level"]), 0), LEVELS - 1), float(m["wall"])
        self.level_s[lvl] += dt
        self.by_shift.setdefault(self.shifts.label(wall), _zeros())[lvl] += dt
        self.buckets.setdefault(int(wall // BUCKET_S), _zeros())[lvl] += dt

    def to_json(self) -> dict[str, Any]:
        return {"level_s": self.level_s, "by_shift": self.by_shift,
                "buckets": {str(k): v for k, v in self.buckets.items()},
                "pauses": self.pauses, "late": self.late,
                "counted": {str(k): v for k, v in self.counted.items()},
                "ended": self.ended.to_json()}

    @classmethod
    def from_json(cls, d: Mapping[str, Any], shifts: Shifts) -> RunTrack:
        tr = cls(shifts)
        tr.level_s = _levels(d["level_s"])
        tr.by_shift = {str(k): _levels(v) for k, v in d["by_shift"].items()}
        tr.buckets = {int(k): _levels(v) for k, v in d["buckets"].items()}
        tr.pauses, tr.late = int(d["pauses"]), int(d["late"])
        tr.counted = {int(k): float(v) for k, v in d["counted"].items()}
        if not all(math.isfinite(v) for v in tr.counted.values()):
            raise ValueError("run seconds must be finite")
        tr.ended = RangeSet(d["ended"])
        return tr


def _levels(v: Any) -> list[float]:
    out = [float(x) for x in v]
    if len(out) != LEVELS or not all(math.isfinite(x) for x in out):
        raise ValueError(f"expected {LEVELS} finite numbers")
    return out


@dataclass
class Ledger:
    """One station boot's counts. Feed every decoded :class:`Envelope` to :meth:`add`.

    Exposure is integrated per step kind; the time base is the glove's steps (100 Hz)
    when the station has any, else the skeleton's - never both, which would count
    the same seconds twice. It is counted from the scored frames (``rula``: ``tracks``)
    and from their run-length encoding (``levels``: ``runs``) apart; ``exposure`` says
    which the totals read ("rula", "levels", or "auto": the runs if any came, else the
    frames - a file of either kind). A station's own ledger keeps both, so a fleet of
    either kind can start from it."""

    site: str
    station: str
    boot: str
    worker: str = ""
    shifts: Shifts = field(default_factory=Shifts)
    tracks: dict[str, Track] = field(default_factory=dict)
    exposure: str = "auto"
    runs: dict[str, RunTrack] = field(default_factory=dict)
    decisions: int = 0
    decisions_by_cause: dict[str, int] = field(default_factory=dict)
    decisions_by_shift: dict[str, int] = field(default_factory=dict)
    faults: int = 0  # faults raised
    faults_by_kind: dict[str, int] = field(default_factory=dict)
    active_faults: set[str] = field(default_factory=set)
    duplicates: int = 0
    last_wall: float = 0.0
    last_status: dict[str, Any] = field(default_factory=dict)
    seen: dict[str, RangeSet] = field(default_factory=dict)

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
            tr = self.tracks.get(m["kind"])
            if tr is None:
                tr = self.tracks[m["kind"]] = Track(self.shifts)
            tr.add(float(m["t"]), min(max(level, 0), LEVELS - 1), env.wall)
        elif env.channel == "levels":
            rt = self.runs.get(m["kind"])
            if rt is None:
                rt = self.runs[m["kind"]] = RunTrack(self.shifts)
            rt.add(m)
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

    # ------------------------------------------------------------------ reading
    @property
    def base(self) -> Track | RunTrack | None:
        src: Mapping[str, Track | RunTrack]
        if self.exposure == "levels" or (self.exposure == "auto" and self.runs):
            src = self.runs
        else:
            src = self.tracks
        g = src.get("glove")
        if g is not None and sum(g.level_s) > 0:
            return g
        return src.get("skeleton", g)

    @property
    def level_s(self) -> list[float]:
        b = self.base
        return list(b.level_s) if b is not None else _zeros()

    @property
    def by_shift(self) -> dict[str, list[float]]:
        b = self.base
        return {k: list(v) for k, v in b.by_shift.items()} if b is not None else {}

    @property
    def pauses(self) -> int:
        b = self.base
        return b.pauses if b is not None else 0

    def gaps(self) -> int:
        """Messages of this boot that never arrived (over all channels)."""
        return sum(r.missing() for r in self.seen.values())

    def received(self) -> int:
        return sum(len(r) for r in self.seen.values())

    def window(self, now: float, window_s: float) -> list[float]:
        """Seconds per level over the last ``window_s`` (wall clock) before ``now``."""
        lo = int((now - window_s) // BUCKET_S)
        out = _zeros()
        b = self.base
        for k, v in (b.buckets.items() if b is not None else ()):
            if k >= lo:
                for i in range(LEVELS):
                    out[i] += v[i]
        return out

    def prune(self, now: float, keep_s: float) -> None:
        lo = int((now - keep_s) // BUCKET_S)
        for tr in (*self.tracks.values(), *self.runs.values()):
            for k in [k for k in tr.buckets if k < lo]:
                del tr.buckets[k]

    # ------------------------------------------------------------------ snapshot
    def to_json(self) -> dict[str, Any]:
        return {
            "site": self.site, "station": self.station, "boot": self.boot,
            "worker": self.worker, "tracks": {k: v.to_json() for k, v in self.tracks.items()},
            "runs": {k: v.to_json() for k, v in self.runs.items()},
            "decisions": self.decisions, "decisions_by_cause": self.decisions_by_cause,
            "decisions_by_shift": self.decisions_by_shift, "faults": self.faults,
            "faults_by_kind": self.faults_by_kind, "active_faults": sorted(self.active_faults),
            "last_wall": self.last_wall,
            "seen": {c: r.to_json() for c, r in self.seen.items()},
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any], shifts: Shifts | None = None,
                  exposure: str = "auto") -> Ledger:
        """A station's ledger as it answered ``query/ledger``; ValueError if malformed.
        (A ledger without ``runs``, from a station before the ``levels`` channel, has
        none.)"""
        try:
            sh = shifts or Shifts()
            led = cls(str(d["site"]), str(d["station"]), str(d["boot"]), str(d["worker"]), sh,
                      exposure=exposure)
            led.tracks = {str(k): Track.from_json(v, sh) for k, v in d["tracks"].items()
                          if k in ("glove", "skeleton")}
            led.runs = {str(k): RunTrack.from_json(v, sh)
                        for k, v in d.get("runs", {}).items() if k in ("glove", "skeleton")}
            led.decisions = int(d["decisions"])
            led.decisions_by_cause = {str(k): int(v)
                                      for k, v in d["decisions_by_cause"].items()}
            led.decisions_by_shift = {str(k): int(v)
                                      for k, v in d["decisions_by_shift"].items()}
            led.faults = int(d["faults"])
            led.faults_by_kind = {str(k): int(v) for k, v in d["faults_by_kind"].items()}
            led.active_faults = {str(x) for x in d["active_faults"]}
            led.last_wall = float(d["last_wall"])
            led.seen = {str(c): RangeSet(r) for c, r in d["seen"].items()}
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ValueError(f"ledger: {e}") from None
        return led


def add_levels(a: list[float], b: list[float]) -> list[float]:
    return [x + y for x, y in zip(a, b, strict=True)]


__all__ = ["BUCKET_S", "LEVELS", "MAX_INTERVAL_S", "LevelRuns", "Ledger", "RangeSet",
           "RunTrack", "Shifts", "Track",
           "add_levels"]
