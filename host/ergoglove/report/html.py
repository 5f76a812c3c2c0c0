"""The one-page HTML report: the key numbers, then the figures, embedded as PNG data
URIs so the page is a single file that can be mailed or archived."""

from __future__ import annotations

import base64
import html
import math
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .data import CAUSE_LABELS, MODES, ExperimentData, RecordingData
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
    "rula_timeline": "RULA arm/wrist score over time on the action-level bands; the strip "
                     "below shows the highest-priority cause while the score is at or above "
                     "the threshold, the vertical lines the assistant's decisions.",
    "action_levels": "Time spent in each RULA action level of the arm/wrist score.",
    "targets": "Mean RULA arm/wrist score per target, human only vs robot assisted "
               "(as the paper's Figure 9).",
}


def key_numbers(d: RecordingData) -> dict[str, str]:
    st = d.score_stats()
    return {
        "duration": _fmt(d.duration_s, " s", 1),
        "glove samples": str(d.samples),
        "gaps (missing samples)": str(d.gaps),
        "skeleton frames": str(d.counts.get("/skeleton", 0)),
        "scored steps": str(d.t.size),
        "valid steps": _fmt(100 * st["valid_fraction"], " %", 1),
        "mean arm/wrist score": _fmt(st["mean"]),
        "max arm/wrist score": _fmt(st["max"], "", 0),
        "decisions": str(len(d.decisions.t)),
        "camera-only steps (wrist unknown)": _camera_only(d),
    }


def _camera_only(d: RecordingData) -> str:
    c = d.camera_only_stats()
    if not c["fraction"]:
        return "none"
    return (f"{_fmt(100 * c['fraction'], ' %', 1)}, table A best {_fmt(c['best_mean'])} .. "
            f"worst {_fmt(c['worst_mean'])} (mean)")


def recording_report(d: RecordingData, figures: dict[str, Path]) -> str:
    s = d.session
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
    per = d.time_per_level()
    total = sum(per.values()) or 1.0
    levels = [(f"level {LEVEL_TEXT[k]}" if k else LEVEL_TEXT[k],
               f"{per[k]:.1f} s ({100 * per[k] / total:.0f} %)") for k in (1, 2, 3, 4, 0)]
    causes = d.decisions_per_cause()
    cause_rows = [(CAUSE_LABELS[c], str(causes.get(c.name, 0))) for c in CAUSE_LABELS]
    tables = (_table("Key numbers", key_numbers(d).items())
              + _table("Time in each action level", levels)
              + _table("Decisions per cause", cause_rows))
    figs = "".join(_figure_html(n, p, CAPTIONS[n]) for n, p in figures.items())
    return _page(title, sub, warn + tables + figs)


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


def write_report(data: RecordingData | ExperimentData, out: Path) -> Path:
    """The HTML page at ``out`` (figures drawn to a temporary directory and embedded)."""
    with tempfile.TemporaryDirectory() as tmp:
        figs = write_figures(data, Path(tmp))
        page = (experiment_report(data, figs) if isinstance(data, ExperimentData)
                else recording_report(data, figs))
    tmp_out = out.with_name(out.name + ".tmp")
    tmp_out.write_text(page, encoding="utf-8")
    tmp_out.replace(out)  # never a half-written report
    return out
