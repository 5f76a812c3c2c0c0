"""``ergoglove report`` on a fleet recording: per station and per worker, each shift's
time at every RULA action level, the decisions per cause and what the robots answered.

The file is read record by record (a service that was killed leaves no MCAP summary),
every ``/fleet/<station>/<channel>`` message is checked as the fleet checks the wire
(:func:`.protocol.decode`: refused and counted, never raised) and counted again with
the fleet's own :class:`~.ledger.Ledger`, so the report's seconds are the live fleet's
seconds. The decisions and the robots' answers go through the session report's own
machinery (``report.data.DecisionRecord``, its robot-event reader, its HTML helpers).
"""

from __future__ import annotations

import base64
import collections
import html
import json
import math
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import protocol as p
from .ledger import LEVELS, Ledger, Shifts, add_levels
from .recording import META, T_TOTALS, VIEW_TOPICS

FIGURE = "fleet_levels"
FIGURE_WIDTH = 1200  # px; the height grows with the rows (28 px a bar)
ProgressFn = Callable[[int, int], None]


@dataclass
class Decision:
    station: str
    worker: str
    boot: str
    shift: str
    wall: float
    record: Any  # report.data.DecisionRecord (its robot answers filled in as read)


@dataclass
class FaultEvent:
    station: str
    wall: float
    kind: str
    detail: str


@dataclass
class FleetData:
    """What a fleet recording holds, counted as the fleet counts it."""

    path: Path
    site: str
    shifts: Shifts
    ledgers: dict[tuple[str, str], Ledger]  # (station, boot) -> its ledger
    decisions: list[Decision]
    faults: list[FaultEvent]
    totals: dict[str, Any] | None  # the fleet's last /fleet/totals
    messages: int  # station messages read
    refused: collections.Counter[str] = field(default_factory=collections.Counter)
    first_wall: float = math.nan
    last_wall: float = math.nan
    damage: str | None = None

    @property
    def complete(self) -> bool:
        return self.damage is None

    def stations(self) -> list[str]:
        return sorted({s for s, _ in self.ledgers})

    def workers(self) -> list[str]:
        return sorted({led.worker or "-" for led in self.ledgers.values()})

    def shift_labels(self) -> list[str]:
        out = {s for led in self.ledgers.values() for s in led.by_shift}
        out |= {d.shift for d in self.decisions}
        return sorted(out)

    def _of(self, who: str, station: bool) -> list[Ledger]:
        return [led for (s, _), led in sorted(self.ledgers.items())
                if (s if station else (led.worker or "-")) == who]

    def level_s(self, who: str, shift: str | None = None, *, station: bool = True
                ) -> list[float]:
        """Seconds at level 0 (not scored) .. 4, over the file or one shift."""
        out = [0.0] * LEVELS
        for led in self._of(who, station):
            out = add_levels(out, led.level_s if shift is None
                             else led.by_shift.get(shift, [0.0] * LEVELS))
        return out

    def boots(self, station: str) -> int:
        return sum(1 for s, _ in self.ledgers if s == station)

    def gaps(self, who: str, *, station: bool = True) -> int:
        return sum(led.gaps() for led in self._of(who, station))

    def faults_raised(self, who: str, *, station: bool = True) -> dict[str, int]:
        out: dict[str, int] = {}
        for led in self._of(who, station):
            for k, n in led.faults_by_kind.items():
                out[k] = out.get(k, 0) + n
        return out

    def decisions_of(self, who: str, shift: str | None = None, *, station: bool = True
                     ) -> list[Decision]:
        return [d for d in self.decisions if (d.station if station else d.worker or "-") == who
                and (shift is None or d.shift == shift)]


def is_fleet_recording(path: str | Path) -> bool:
    """A fleet recording names itself in a metadata record written right after the
    header (before any chunk), so a torn file still says what it is."""
    from mcap.records import Chunk, Message, Metadata
    from mcap.stream_reader import StreamReader

    try:
        with Path(path).open("rb") as f:
            for rec in StreamReader(f).records:
                if isinstance(rec, Metadata):
                    return rec.name == META
                if isinstance(rec, Chunk | Message):
                    return False
    except Exception:  # not MCAP at all: the caller's reader says so
        return False
    return False


def load_fleet(path: str | Path, progress: ProgressFn | None = None) -> FleetData:
    from mcap.records import Channel, Message, Metadata
    from mcap.stream_reader import StreamReader

    from ..report.data import DecisionRecord, Fault, ReportInputError, _robot_event

    path = Path(path)
    site, shifts = "", Shifts()
    topics: dict[int, str] = {}
    ledgers: dict[tuple[str, str], Ledger] = {}
    records: dict[tuple[str, str], dict[int, DecisionRecord]] = {}
    decisions: list[Decision] = []
    faults: list[FaultEvent] = []
    refused: collections.Counter[str] = collections.Counter()
    totals: dict[str, Any] | None = None
    damage: str | None = None
    messages = 0
    first = last = math.nan
    try:
        size = max(1, path.stat().st_size)
        f = path.open("rb")
    except OSError as e:
        raise ReportInputError(f"{path}: cannot open ({e.strerror or e})") from None
    with f:
        try:
            for n, rec in enumerate(StreamReader(f).records, 1):
                if progress is not None and n % 2000 == 0:
                    progress(f.tell(), size)
                if isinstance(rec, Metadata) and rec.name == META:
                    site = rec.metadata.get("site", "")
                    shifts = _shifts_of(rec.metadata)
                elif isinstance(rec, Channel):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    topic = topics.get(rec.channel_id, "")
                    if topic in VIEW_TOPICS:
                        continue  # the Foxglove view of the totals
                    if topic == T_TOTALS:
                        try:
                            totals = json.loads(rec.data)
                        except ValueError:
                            refused[f"{T_TOTALS} not JSON"] += 1
                        continue
                    try:
                        env = p.decode(None, rec.data)
                        if topic != f"/fleet/{env.station}/{env.channel}":
                            raise p.PayloadError(f"{env.station}/{env.channel} on {topic}")
                    except p.PayloadError as e:
                        refused[str(e).split(":")[0][:60]] += 1
                        continue
                    messages += 1
                    first = env.wall if math.isnan(first) else min(first, env.wall)
                    last = env.wall if math.isnan(last) else max(last, env.wall)
                    led = ledgers.get((env.station, env.boot))
                    if led is None:
                        led = ledgers[(env.station, env.boot)] = Ledger(
                            env.site, env.station, env.boot, env.worker, shifts)
                    if not led.add(env):
                        continue  # the fleet records what it counted: no duplicate
                    m = env.msg
                    recs = records.setdefault((env.station, env.boot), {})
                    if env.channel == "decisions":
                        why = m.get("why") or {}
                        r = DecisionRecord(
                            id=int(m["id"]), t=float(m["t"]), arm=str(m["arm"]),
                            cause=str(m["cause"]), angles=dict(why.get("angles") or {}),
                            arm_score=why.get("arm_score"),
                            response=dict(m.get("response") or {}),
                            text=str(why.get("text", "")))
                        recs[r.id] = r
                        decisions.append(Decision(env.station, env.worker, env.boot,
                                                  shifts.label(env.wall), env.wall, r))
                    elif env.channel == "robot":
                        sink: list[Fault] = []  # refusals are shown per decision
                        _robot_event(recs, m, sink)
                    elif env.channel == "fault" and m["active"]:
                        faults.append(FaultEvent(env.station, env.wall, str(m["kind"]),
                                                 str(m["detail"])))
        except Exception as e:  # a torn end (a killed service): keep what came before
            if not topics:
                raise ReportInputError(f"{path}: not a readable MCAP file ({e})") from None
            damage = f"the file ends in a damaged record ({type(e).__name__}: {e})"
    if not site:
        raise ReportInputError(f"{path}: not a fleet recording (no {META} metadata)")
    if progress is not None:
        progress(size, size)
    decisions.sort(key=lambda d: (d.wall, d.station))
    faults.sort(key=lambda x: (x.wall, x.station))
    return FleetData(path, site, shifts, ledgers, decisions, faults, totals, messages,
                     refused, first, last, damage)


def _shifts_of(meta: dict[str, str]) -> Shifts:
    """The shifts the fleet service was run with (older files: the default ones)."""
    try:
        starts = tuple(int(h) for h in meta["shifts"].split(",") if h.strip())
        off = float(meta.get("utc_offset_h", "0"))
        if starts and all(0 <= h < 24 for h in starts) and math.isfinite(off):
            return Shifts(starts, off)
    except (KeyError, ValueError):
        pass
    return Shifts()


# --------------------------------------------------------------------------- page

LEVEL_HEAD = ["AL1 acceptable", "AL2 investigate", "AL3 change soon", "AL4 change now",
              "not scored"]


def _levels_cells(v: list[float]) -> list[str]:
    scored = sum(v[1:])
    cells = [f"{v[k] / 60:.1f} min" + (f" ({100 * v[k] / scored:.0f} %)" if scored else "")
             for k in (1, 2, 3, 4)]
    return [f"{scored / 60:.1f} min", *cells, f"{v[0] / 60:.1f} min"]


def _utc(wall: float) -> str:
    if not math.isfinite(wall):
        return "-"
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(wall)) + " UTC"


def _answers(ds: list[Decision]) -> list[str]:
    """Response kinds and the robot's answers to ``ds``."""
    recs = [d.record for d in ds]
    move = sum(1 for r in recs if r.response.get("translation_m") is not None)
    rot = sum(1 for r in recs if r.response.get("rotation_deg") is not None)
    acc = sum(1 for r in recs if r.accepted is True)
    ref = sum(1 for r in recs if r.accepted is False)
    done = sum(1 for r in recs if r.end == "done")
    cancel = sum(1 for r in recs if r.end == "cancel")
    none = sum(1 for r in recs if r.accepted is None and r.end is None)
    lat = [r.answer_latency_s for r in recs if math.isfinite(r.answer_latency_s)]
    med = f"{1000 * statistics.median(lat):.0f} ms" if lat else "-"
    return [str(len(recs)), str(move), str(rot), str(acc), str(ref), str(done), str(cancel),
            str(none), med]


def fleet_report(d: FleetData, figure: Path | None) -> str:
    from ..report.data import CAUSE_LABELS
    from ..report.html import (
        _angles_text,
        _grid,
        _page,
        _response_text,
        _robot_text,
        _section,
        _table,
    )

    stations, workers, shifts = d.stations(), d.workers(), d.shift_labels()
    scored = sum(sum(d.level_s(s)[1:]) for s in stations)
    sub = (f"site {html.escape(d.site)} &middot; {len(stations)} station"
           f"{'s' if len(stations) != 1 else ''}, {len(workers)} worker"
           f"{'s' if len(workers) != 1 else ''} &middot; {html.escape(_utc(d.first_wall))} to "
           f"{html.escape(_utc(d.last_wall))} &middot; shifts start at "
           f"{', '.join(f'{h:02d}:00' for h in d.shifts.starts_h)} (UTC"
           f"{d.shifts.utc_offset_h:+g} h)")
    parts = []
    if d.damage:
        parts.append(f"<p class=warn>The recording is incomplete: {html.escape(d.damage)}. "
                     "The numbers cover what it holds.</p>")
    if d.refused:
        parts.append("<p class=warn>Refused (not counted): " + html.escape(", ".join(
            f"{n} x {why}" for why, n in d.refused.most_common())) + ".</p>")
    key = [("stations", str(len(stations))), ("workers", str(len(workers))),
           ("station boots (restarts)", f"{len(d.ledgers)} ({len(d.ledgers) - len(stations)})"),
           ("shifts", ", ".join(shifts) or "-"), ("scored time", f"{scored / 3600:.2f} h"),
           ("decisions", str(len(d.decisions))), ("faults raised", str(len(d.faults))),
           ("station messages read", str(d.messages)),
           ("refused", str(sum(d.refused.values())))]
    fig = ""
    if figure is not None:
        b64 = base64.b64encode(figure.read_bytes()).decode("ascii")
        fig = (f'<figure id="{FIGURE}"><img alt="time per action level" '
               f'src="data:image/png;base64,{b64}"><figcaption><b>{FIGURE}.png</b>: scored '
               "time at each RULA action level (of the grand score) per station and per "
               "worker, over the whole recording.</figcaption></figure>")
    parts.append(_section("summary", "Summary", _table("Key numbers", key) + fig))

    head = ["shift", "scored", *LEVEL_HEAD, "decisions", "faults", "gaps"]
    for who, names, station in (("station", stations, True), ("worker", workers, False)):
        rows = []
        for name in names:
            label = name
            if station:
                ws = sorted({led.worker or "-" for led in d._of(name, True)})
                label = f"{name} ({', '.join(ws)})"
            else:
                ss = sorted({led.station for led in d._of(name, False)})
                label = f"{name} ({', '.join(ss)})"
            for sh in shifts:
                v = d.level_s(name, sh, station=station)
                ndec = len(d.decisions_of(name, sh, station=station))
                if not any(v) and not ndec:
                    continue
                nf = sum(1 for f in d.faults if d.shifts.label(f.wall) == sh and (
                    f.station == name if station else f.station in
                    {led.station for led in d._of(name, False)}))
                rows.append([label, sh, *_levels_cells(v), str(ndec), str(nf),
                             str(d.gaps(name, station=station))])
        parts.append(_section(
            f"per-{who}", f"Per {who} and shift: time at each RULA action level",
            "<p>Action levels of the RULA grand score, counted as the fleet counts them "
            "(the glove's steps when the station has a glove, else the skeleton's; a hole "
            "longer than 1 s is not exposure). Shares are of the scored time.</p>"
            + _grid(f"Per {who}", [who, *head], rows)))

    cause_head = [CAUSE_LABELS[c] for c in CAUSE_LABELS]
    crows = []
    for who, names, station in (("station", stations, True), ("worker", workers, False)):
        for name in names:
            for sh in shifts:
                ds = d.decisions_of(name, sh, station=station)
                if ds:
                    n = collections.Counter(x.record.cause for x in ds)
                    crows.append([who, name, sh, *(str(n.get(c.name, 0)) for c in CAUSE_LABELS)])
    parts.append(_section("causes", "Decisions per cause", _grid(
        "The assistant's decisions by their cause (the paper's six), per shift",
        ["", "name", "shift", *cause_head], crows) if crows else "<p>No decisions.</p>"))

    arows = []
    for who, names, station in (("station", stations, True), ("worker", workers, False)):
        for name in names:
            for sh in shifts:
                ds = d.decisions_of(name, sh, station=station)
                if ds:
                    arows.append([who, name, sh, *_answers(ds)])
    parts.append(_section("responses", "Responses and the robots' answers", _grid(
        "What the assistant asked and what the robot made of it, per shift",
        ["", "name", "shift", "decisions", "move box", "rotate box", "accepted", "refused",
         "done", "cancelled", "no answer", "median latency to the answer"], arows)
        if arows else "<p>No decisions.</p>"))

    drows = [[x.station, x.worker or "-", x.shift, _utc(x.wall), str(x.record.id),
              x.record.cause.lower().replace("_", " "), str(x.record.arm_score),
              _angles_text(x.record.angles), _response_text(x.record.response),
              _robot_text(x.record)] for x in d.decisions]
    parts.append(_section("decisions", f"Decisions ({len(drows)})", _grid(
        "Every decision: its cause and angles (deg), the response, the robot's answer",
        ["station", "worker", "shift", "time", "#", "cause", "arm/wrist score",
         "angles (deg)", "response", "robot's answer"], drows) if drows
        else "<p>No decisions.</p>"))

    frows = []
    for s in stations:
        fk = d.faults_raised(s)
        frows.append([s, str(d.boots(s) - 1), str(d.gaps(s)),
                      ", ".join(f"{k} {n}" for k, n in sorted(fk.items())) or "none"])
    flist = [[x.station, _utc(x.wall), x.kind, x.detail] for x in d.faults]
    parts.append(_section("faults", "Faults, gaps and restarts", _grid(
        "Per station: restarts (boots after the first), messages that never arrived, "
        "faults raised", ["station", "restarts", "gaps", "faults"], frows)
        + (_grid("Every fault raised", ["station", "time", "kind", "detail"], flist)
           if flist else "")))

    if d.totals is not None:
        trows = []
        by = {r.get("name"): r for r in d.totals.get("stations", []) if isinstance(r, dict)}
        for s in stations:
            t = by.get(s, {})
            fl = [float(x) for x in t.get("level_s", [])] or [math.nan] * LEVELS
            trows.append([s, f"{sum(d.level_s(s)[1:]) / 60:.2f} min",
                          f"{sum(fl[1:]) / 60:.2f} min", str(t.get("decisions", "-"))])
        parts.append(_section("fleet-totals", "The fleet service's own totals", (
            "<p>The last totals the fleet service wrote (at "
            f"{html.escape(_utc(float(d.totals.get('wall', math.nan))))}). They can exceed "
            "this report's where the service recovered a station's ledger counted before "
            "it listened (those messages are not in the file).</p>"
            + _grid("Scored time: this report vs the fleet's totals",
                    ["station", "this report", "fleet totals", "fleet decisions"], trows))))
    return _page(f"Fleet report: {d.path.name}", sub, "".join(parts))


def levels_figure(d: FleetData, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..robot.screen import ACTION_LEVEL_COLOURS

    rows = [(f"station {s}", d.level_s(s)) for s in d.stations()]
    rows += [(f"worker {w}", d.level_s(w, station=False)) for w in d.workers()]
    h = 120 + 28 * max(1, len(rows))
    fig = Figure(figsize=(FIGURE_WIDTH / 100, h / 100), dpi=100)
    ax = fig.add_axes((0.2, 60 / h, 0.6, 1 - 100 / h))
    y = list(range(len(rows)))[::-1]
    left = [0.0] * len(rows)
    for k in (1, 2, 3, 4):
        vals = [v[k] / 60 for _, v in rows]
        ax.barh(y, vals, left=left, color=ACTION_LEVEL_COLOURS[k], label=f"AL{k}")
        left = [a + b for a, b in zip(left, vals, strict=True)]
    ax.set_yticks(y, [n for n, _ in rows])
    ax.set_xlabel("scored time (min)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.set_title("Time per RULA action level (of the grand score)", fontsize=11)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=100, format="png")
    return path


def write_fleet_report(d: FleetData) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        fig = levels_figure(d, Path(tmp) / f"{FIGURE}.png") if d.ledgers else None
        return fleet_report(d, fig)


__all__ = ["FleetData", "is_fleet_recording", "load_fleet", "write_fleet_report"]
