"""The one-page HTML report: the key numbers, then the figures, embedded as PNG data
URIs so the page is a single file that can be mailed or archived."""

from __future__ import annotations

import base64
import html
import json
import math
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from .data import CAUSE_LABELS, MODES, DecisionRecord, ExperimentData, RecordingData
from .figures import LEVEL_TEXT, MODE_TEXT, SIZES, write_figures

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:1450px;
color:#222;padding:0 1em}
h1{font-size:1.5em;margin-bottom:.2em}.sub{color:#666;margin-top:0}
table{border-collapse:collapse;margin:.5em 2em 1em 0;display:inline-table;vertical-align:top}
th,td{padding:.25em .8em;border-bottom:1px solid #ddd;text-align:left}
td.n{text-align:right;font-variant-numeric:tabular-nums}
caption{font-weight:600;text-align:left;padding-bottom:.3em}
figure{margin:1.5em 0}figcaption{color:#444;font-size:.95em}
img{max-width:100%;height:auto;border:1px solid #eee}
.warn{background:#fff4d6;border-left:4px solid #f2a900;padding:.5em 1em}
h2{font-size:1.15em;border-bottom:2px solid #333;margin-top:1.6em}
table.grid td{font-variant-numeric:tabular-nums;font-size:.92em}
@media print{section{break-inside:avoid-page}figure{break-inside:avoid}}
"""


def _fmt(v: float, unit: str = "", digits: int = 2) -> str:
    if not math.isfinite(v):
        return "-"
    return f"{v:.{digits}f}{unit}"


def _table(caption: str, rows: Iterable[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{html.escape(k)}</th><td class=n>{html.escape(v)}</td></tr>"
                   for k, v in rows)
    return f"<table><caption>{html.escape(caption)}</caption>{body}</table>"


def _figure_html(name: str, path: Path, caption: str) -> str:
    w, h = SIZES[name]
    b64 = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure id="{name}"><img alt="{html.escape(caption)}" width="{w}" height="{h}" '
            f'src="data:image/png;base64,{b64}"><figcaption><b>{html.escape(name)}.png</b> '
            f"({w}&times;{h} px): {html.escape(caption)}</figcaption></figure>")


CAPTIONS = {
    "grand_score": "RULA grand score (table C, 1-7) over time on RULA's action-level "
                   "bands: 1-2 acceptable, 3-4 investigate, 5-6 change soon, 7 change now.",
    "rula_timeline": "RULA arm/wrist score (table A, 1-9: the score the assistant acts on) "
                     "over time, on its own scale; the dotted line is the assistant's "
                     "threshold, the strip below the highest-priority cause while at or above "
                     "it, the vertical lines the assistant's decisions.",
    "action_levels": "Time spent in each RULA action level of the grand score.",
    "targets": "Mean RULA arm/wrist score per target, human only vs robot assisted "
               "(as the paper's Figure 9).",
}
SECTIONS = ("summary", "grand-score", "arm-wrist", "arms", "targets", "decisions",
            "faults", "settings", "calibration", "glove", "software")


def key_numbers(d: RecordingData) -> dict[str, str]:
    st = d.score_stats()
    g = d.grand_stats()
    return {
        "duration": _fmt(d.duration_s, " s", 1),
        "glove samples": str(d.samples),
        "gaps (missing samples)": str(d.gaps),
        "skeleton frames": str(d.counts.get("/skeleton", 0)),
        "scored steps": str(d.t.size),
        "valid steps": _fmt(100 * st["valid_fraction"], " %", 1),
        "RULA grand score, most of the time": _fmt(g["mode"], "", 0),
        "mean RULA grand score": _fmt(g["mean"]),
        "max RULA grand score": _fmt(g["max"], "", 0),
        "mean arm/wrist score": _fmt(st["mean"]),
        "max arm/wrist score": _fmt(st["max"], "", 0),
        "decisions": str(len(d.decisions.t)),
        "camera-only steps (wrist unknown)": _camera_only(d),
    } | ({} if d.arm_choice is None else {"working arm (--arm " + d.arm_choice + ")":
                                           _working_arm(d)})


def _working_arm(d: RecordingData) -> str:
    """Each arm's share of the time as the working arm: "right 62 %, left 38 %"."""
    w = d.working_arm_time()
    tot = sum(w.values())
    if tot <= 0:
        return "-"
    return ", ".join(f"{arm} {100 * v / tot:.0f} %" for arm, v in w.items())


def _section(sid: str, title: str, body: str) -> str:
    return f'<section id="{sid}"><h2>{html.escape(title)}</h2>{body}</section>'


def _grid(caption: str, head: list[str], rows: Iterable[Iterable[str]]) -> str:
    h = "".join(f"<th>{html.escape(x)}</th>" for x in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table class=grid><caption>{html.escape(caption)}</caption><tr>{h}</tr>{body}</table>"


def _flat(d: Any, prefix: str = "") -> list[tuple[str, str]]:
    """Nested JSON as (dotted key, value) rows."""
    if isinstance(d, dict) and d:
        out: list[tuple[str, str]] = []
        for k, v in d.items():
            out += _flat(v, f"{prefix}{k}.")
        return out
    return [(prefix.rstrip("."), d if isinstance(d, str) else json.dumps(d))]


def _given_settings(session: dict[str, Any]) -> str:
    """The settings the recording says were given (its notes.settings, written by the
    command from ergoglove.config: the file, each value that is not a default, and
    where it came from)."""
    given = (session.get("notes") or {}).get("settings")
    if not isinstance(given, dict):
        return "<p>The recording does not say which settings were given.</p>"
    values = given.get("values") or {}
    sources = given.get("sources") or {}
    rows = [("file", str(given.get("file") or "none"))]
    rows += [(k, f"{_flat(v)[0][1]} ({sources.get(k, '?')})") for k, v in values.items()]
    if not values:
        rows.append(("values", "all defaults"))
    return _table("Given (file < ERGOGLOVE_* variables < --set; the rest are defaults)", rows)


def _angles_text(a: dict[str, float | None]) -> str:
    return ", ".join(f"{k.replace('_', ' ')} {v:.1f}" for k, v in a.items()
                     if isinstance(v, int | float) and math.isfinite(v))


def _response_text(r: dict[str, Any]) -> str:
    if r.get("translation_m") is not None:
        return "move box " + " ".join(f"{1000 * v:+.0f}" for v in r["translation_m"]) + " mm"
    if r.get("rotation_deg") is not None:
        return f"rotate box {r['rotation_deg']:+.1f} deg about {r.get('rotation_axis')}"
    return "-"


def _robot_text(r: DecisionRecord) -> str:
    if r.accepted is None and r.end is None:
        return "no answer recorded"
    parts = []
    if r.accepted is not None:
        parts.append("accepted" if r.accepted else "refused")
    if r.issues:
        parts.append("; ".join(r.issues))
    if r.end:
        parts.append(f"{'done' if r.end == 'done' else 'cancelled'} after {r.completion_s:.2f} s")
    if r.simulated:
        parts.append("(simulated robot)")
    return ", ".join(parts)


def _level_rows(per: dict[int, float]) -> list[tuple[str, str]]:
    total = sum(per.values()) or 1.0
    return [(f"level {LEVEL_TEXT[k]}" if k else LEVEL_TEXT[k],
             f"{per[k]:.1f} s ({100 * per[k] / total:.0f} %)") for k in (1, 2, 3, 4, 0)]


Target = tuple[str, float, float]  # name, start, end on the session clock


def target_rows(d: RecordingData, targets: list[Target]) -> list[list[str]]:
    """Per target slot: its time, the grand score and arm/wrist score (time-weighted
    means over valid steps), time in the ergonomic window (arm/wrist below the
    threshold), and the decisions taken."""
    dt = d.step_durations()
    rows = []
    for name, t0, t1 in targets:
        sel = (d.t >= t0) & (d.t < t1)
        ok = sel & d.valid
        w = dt[ok]
        tot = float(w.sum())
        mean_g = float(np.average(d.grand[ok], weights=w)) if tot > 0 and d.grand.size else \
            math.nan
        mean_a = float(np.average(d.arm_score[ok], weights=w)) if tot > 0 else math.nan
        inside = float(dt[ok & (d.arm_score < d.threshold)].sum())
        n_dec = sum(1 for r in d.records if t0 <= r.t < t1)
        rows.append([name, f"{t0 - d.t0:.1f}-{t1 - d.t0:.1f} s", _fmt(mean_g), _fmt(mean_a),
                     f"{inside:.1f} s ({100 * inside / tot:.0f} %)" if tot > 0 else "-",
                     str(n_dec)])
    return rows


def _camera_only(d: RecordingData) -> str:
    c = d.camera_only_stats()
    if not c["fraction"]:
        return "none"
    return (f"{_fmt(100 * c['fraction'], ' %', 1)}, table A best {_fmt(c['best_mean'])} .. "
            f"worst {_fmt(c['worst_mean'])} (mean)")


def _both_arms_html(d: RecordingData) -> str:
    """Recordings with both arms scored: the working arm's share and, where both arms
    were recorded side by side (all new ones; before, ``--arm both`` only), each arm's
    own scores over the whole recording."""
    if d.arm_choice is None:
        return ""
    out = (f"<p>Scored with <code>--arm {html.escape(d.arm_choice)}</code>: every step "
           "above is the working arm's; the rows above count each arm while it was the "
           f"working one (working arm: {html.escape(_working_arm(d))}).</p>")
    if d.both_arms:
        rows = []
        for arm in ("right", "left"):
            b = d.both_arm_stats(arm)
            rows.append([arm, f"{_fmt(b['a_mean'])} .. {_fmt(b['a_max_mean'])}",
                         _fmt(b["grand_mean"]), _fmt(b["grand_max"], "", 0)])
        out += _grid("Both arms, every step",
                     ["arm", "mean table A (best .. worst)", "mean grand score",
                      "max grand score"], rows)
    return out


def recording_report(d: RecordingData, figures: dict[str, Path],
                     targets: list[Target] | None = None) -> str:
    """``targets``: the target slots; None: those the recording holds."""
    s = d.session
    if targets is None:
        targets = d.targets
    cal = s.get("calibration") or {}
    title = f"Session report: {d.path.name}"
    sub = (f"recorded {html.escape(str(s.get('created', '?')))} &middot; person "
           f"{html.escape(str(cal.get('person', '?')))}, {html.escape(str(cal.get('arm', '?')))}"
           f" arm &middot; glove {html.escape(str(s.get('glove_port')))} &middot; skeleton "
           f"{html.escape(str(s.get('skeleton_source')))}")
    warn = ""
    if not d.complete:
        warn = (f"<p class=warn>The recording is incomplete: {html.escape(d.damage or '')}. "
                "The numbers cover what it holds.</p>")
    fig = {n: _figure_html(n, p, CAPTIONS[n]) for n, p in figures.items()}
    parts = [warn, _section("summary", "Summary", _table("Key numbers", key_numbers(d).items()))]
    parts.append(_section("grand-score", "RULA grand score and its action levels",
                          fig.get("grand_score", "")
                          + _table("Time in each action level (grand score)",
                                   _level_rows(d.time_per_grand_level()))
                          + fig.get("action_levels", "")))
    causes = d.decisions_per_cause()
    cause_rows = [(CAUSE_LABELS[c], str(causes.get(c.name, 0))) for c in CAUSE_LABELS]
    st = d.score_stats()
    parts.append(_section(
        "arm-wrist", "RULA arm/wrist score (table A, 1-9)",
        "<p>The score the assistant acts on; RULA defines action levels on the grand "
        f"score only, so this one is shown on its own scale. The assistant acts at "
        f"{d.threshold} and above.</p>" + fig.get("rula_timeline", "")
        + _table("Arm/wrist score", [("mean", _fmt(st["mean"])), ("max", _fmt(st["max"], "", 0)),
                                     ("threshold", str(d.threshold))])
        + _table("Decisions per cause", cause_rows)))
    arms = d.scored_arms()
    arm_rows = []
    for arm in arms:
        g = d.grand_stats(arm)
        per = d.time_per_grand_level(arm)
        arm_rows.append([arm, _fmt(g["mode"], "", 0), _fmt(g["mean"]), _fmt(g["max"], "", 0)]
                        + [f"{per[k]:.1f} s" for k in (1, 2, 3, 4, 0)])
    parts.append(_section("arms", "Arms scored", (
        f"<p>{len(arms)} arm{'s' if len(arms) != 1 else ''} scored: "
        f"{html.escape(', '.join(arms) or 'none')}."
        + (f" The other sections describe the {html.escape(str(d.working_arm))} arm (the "
           "calibrated one)." if d.working_arm else "") + "</p>"
        + _grid("Grand score per arm", ["arm", "most of the time", "mean", "max"]
                + [f"level {k}" for k in (1, 2, 3, 4)] + ["not scored"], arm_rows)
        + _both_arms_html(d))))
    if targets:
        tbody = _grid("Per target", ["target", "slot", "mean grand score",
                                     "mean arm/wrist score", "in the window", "decisions"],
                      target_rows(d, targets))
    else:
        tbody = ("<p>This recording has no target slots (a free session, not the study); "
                 "per-target results come with <code>ergoglove demo</code> and the "
                 "experiment reports.</p>")
    parts.append(_section("targets", "Per-target results", tbody))
    dec_rows = [[str(r.id), f"{r.t - d.t0:.2f} s", r.arm, r.cause.lower().replace("_", " "),
                 str(r.arm_score), _angles_text(r.angles), _response_text(r.response),
                 _robot_text(r), _fmt(1000 * r.answer_latency_s, " ms", 0)]
                for r in d.records]
    parts.append(_section("decisions", f"Decisions ({len(d.records)})", _grid(
        "Every decision, its cause and angles (deg), the response, the robot's answer",
        ["#", "time", "arm", "cause", "arm/wrist score", "angles (deg)", "response",
         "robot's answer", "latency to its answer"], dec_rows)))
    fault_rows = [[f"{f.t - d.t0:.2f} s", f.what] for f in d.faults]
    parts.append(_section("faults", f"Faults and gaps ({len(d.faults)})", _grid(
        "Lost samples, link events, unscored stretches, refusals", ["time", "what"],
        fault_rows) if fault_rows else "<p>None recorded.</p>"))
    parts.append(_section("settings", "Settings", _given_settings(s) + _table(
        "Pipeline configuration (as recorded)", _flat(s.get("config") or {}))))
    cal_rows = [("source", str(s.get("calibration_source", "?"))),
                ("calibration file source", str(cal.get("source", "?"))),
                ("created", str(cal.get("created", "?"))),
                ("person", str(cal.get("person", "?"))), ("arm", str(cal.get("arm", "?")))]
    cal_rows += [(k, v) for k, v in _flat({k: v for k, v in cal.items() if k not in (
        "source", "created", "person", "arm", "format", "version")})]
    parts.append(_section("calibration", "Calibration", _table("Calibration", cal_rows)))
    ident = d.identify
    glove_rows = [("port", str(s.get("glove_port")))]
    if ident is None:
        glove_rows.append(("identity", "no IDENTIFY in the session info or the recorded "
                           "bytes"))
    else:
        glove_rows += [(k, v) for k, v in _flat(ident)]
    parts.append(_section("glove", "Glove", _table("Identity and firmware", glove_rows)))
    vers = [(k, str(v)) for k, v in (s.get("versions") or {}).items()]
    vers += [("recorded by", str(s.get("command", "?")))]
    parts.append(_section("software", "Software", _table("Versions", vers)))
    return _page(title, sub, "".join(parts))


def experiment_report(e: ExperimentData, figures: dict[str, Path]) -> str:
    names = sorted(set(e.mean[MODES[0]]) | set(e.mean[MODES[1]]), key=lambda s: (len(s), s))
    head = "".join(f"<th>{html.escape(MODE_TEXT[m])}</th>" for m in MODES)
    rows = "".join(
        f"<tr><th>target {html.escape(n)}</th>"
        + "".join(f"<td class=n>{_fmt(e.mean[m].get(n, math.nan))}</td>" for m in MODES)
        + "</tr>" for n in names)
    rows += ("<tr><th>mean over targets</th>"
             + "".join(f"<td class=n>{_fmt(e.mode_mean(m))}</td>" for m in MODES) + "</tr>")
    table = (f"<table><caption>Mean RULA arm/wrist score per target</caption>"
             f"<tr><th></th>{head}</tr>{rows}</table>")
    extra = [(str(k), str(v)) for k, v in e.extra.items()
             if isinstance(v, int | float | str | bool)]
    if extra:
        table += _table("Experiment", extra)
    figs = "".join(_figure_html(n, p, CAPTIONS[n]) for n, p in figures.items())
    return _page(f"Experiment report: {e.path.name}",
                 "human-only vs robot-assisted mode, per target", table + figs)


def _page(title: str, sub: str, body: str) -> str:
    return (f"<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"
            f"<h1>{html.escape(title)}</h1><p class=sub>{sub}</p>{body}</body></html>\n")


def write_report(data: RecordingData | ExperimentData, out: Path,
                 targets: list[Target] | None = None) -> Path:
    """The HTML page at ``out`` (figures drawn to a temporary directory and embedded).
    ``targets``: the study's target slots (name, start, end on the session clock; None:
    those the recording holds)."""
    from ..fleet.report import FleetData, write_fleet_report
    if isinstance(data, FleetData):  # a fleet recording: its own page, these helpers
        page = write_fleet_report(data)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            figs = write_figures(data, Path(tmp))
            page = (experiment_report(data, figs) if isinstance(data, ExperimentData)
                    else recording_report(data, figs, targets))
    tmp_out = out.with_name(out.name + ".tmp")
    tmp_out.write_text(page, encoding="utf-8")
    tmp_out.replace(out)  # never a half-written report
    return out
