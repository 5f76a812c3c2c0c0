"""A plant summary from a fleet recording: the last ``/fleet/totals`` it holds, as a
Markdown table per station and per worker (share of scored time at each RULA action
level, decisions, faults, gaps)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .recording import T_TOTALS


class SummaryError(ValueError):
    """The file is not a fleet recording with totals."""


def last_totals(path: str | Path) -> dict[str, Any]:
    """The last totals in the file, read record by record so that a file whose writer
    was killed (no summary, a torn last chunk) gives what it has."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    last: bytes | None = None
    topics: dict[int, str] = {}
    try:
        with Path(path).open("rb") as f:
            try:
                for rec in StreamReader(f).records:
                    if isinstance(rec, Channel):
                        topics[rec.id] = rec.topic
                    elif isinstance(rec, Message) and topics.get(rec.channel_id) == T_TOTALS:
                        last = rec.data
            except Exception as e:  # a torn end: keep what came before it
                if last is None:
                    raise SummaryError(f"{path}: not a readable MCAP file ({e})") from None
    except OSError as e:
        raise SummaryError(f"{path}: cannot open ({e.strerror or e})") from None
    if last is None:
        raise SummaryError(f"{path}: no {T_TOTALS} messages (not a fleet recording?)")
    try:
        snap = json.loads(last)
        snap["stations"], snap["workers"]  # noqa: B018
    except (ValueError, KeyError, TypeError) as e:
        raise SummaryError(f"{path}: bad {T_TOTALS} message ({e})") from None
    return snap


def _row(r: dict[str, Any], key: str) -> list[str]:
    v = [float(x) for x in r[key]]
    scored = sum(v[1:])
    shares = [f"{100 * x / scored:.0f}%" if scored > 0 else "-" for x in v[1:]]
    return [f"{scored / 60:.1f}", *shares]


def markdown(snap: dict[str, Any]) -> str:
    head = ("| {} | scored min | AL1 | AL2 | AL3 | AL4 | decisions | faults | gaps |\n"
            "|---|---|---|---|---|---|---|---|---|")
    out = [f"# Plant summary: site {snap['site']}, shift {snap['shift']}", "",
           "Share of scored time at each RULA action level (AL), over everything the "
           "fleet counted.", "", head.format("station")]
    for r in snap["stations"]:
        out.append("| " + " | ".join([f"{r['name']} ({r['worker'] or '-'})",
                                       *_row(r, "level_s"), str(r["decisions"]),
                                       str(r["faults"]), str(r["gaps"])]) + " |")
    out += ["", head.format("worker")]
    for r in snap["workers"]:
        out.append("| " + " | ".join([r["name"], *_row(r, "level_s"), str(r["decisions"]),
                                       str(r["faults"]), str(r["gaps"])]) + " |")
    out += ["", f"Messages counted: {snap['received']}; refused: {snap['bad']}."]
    return "\n".join(out) + "\n"


__all__ = ["SummaryError", "last_totals", "markdown"]
