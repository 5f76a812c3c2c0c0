"""The fleet's terminal view (rich): per station and per worker, the share of time at
each RULA action level over the rolling window and the shift, decisions, faults, gaps;
the service's own counters and the last events."""

from __future__ import annotations

from typing import Any

from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text

LEVEL_STYLE = ("dim", "green", "yellow", "dark_orange", "red")


def _levels(v: list[float]) -> Text:
    total = sum(v)
    t = Text()
    if total <= 0:
        return Text("-", style="dim")
    for i in range(1, 5):
        t.append(f"{100 * v[i] / total:3.0f}% ", style=LEVEL_STYLE[i])
    t.append(f"({total / 60:.1f} min)", style="dim")
    return t


def _state(r: dict[str, Any]) -> Text:
    if not r.get("online", True):
        return Text("left", style="bold red")
    if r.get("silent"):
        return Text("silent", style="bold red")
    if r.get("active_faults"):
        return Text(",".join(r["active_faults"]), style="bold yellow")
    return Text("ok", style="green")


def render(snap: dict[str, Any], width: int | None = None) -> RenderableType:
    head = Text.assemble(
        ("ergoglove fleet ", "bold"), (f"site {snap['site']}  ", ""),
        (f"shift {snap['shift']}  window {snap['window_s'] / 60:g} min  ", "dim"),
        (f"received {snap['received']}  ", ""),
        (f"refused {snap['bad']}", "bold red" if snap["bad"] else "dim"))
    st = Table(title="stations: action level 1 / 2 / 3 / 4 share of scored time",
               expand=True)
    for c in ("station", "worker", "state", "window", "shift", "decisions (shift)",
              "faults", "gaps", "restarts"):
        st.add_column(c)
    for r in snap["stations"]:
        st.add_row(r["name"], r["worker"], _state(r), _levels(r["window_s"]),
                   _levels(r["shift_s"]), f"{r['decisions']} ({r['shift_decisions']})",
                   str(r["faults"]), str(r["gaps"]), str(r["restarts"]))
    wt = Table(title="workers", expand=True)
    for c in ("worker", "window", "shift", "all", "decisions", "faults"):
        wt.add_column(c)
    for r in snap["workers"]:
        wt.add_row(r["name"], _levels(r["window_s"]), _levels(r["shift_s"]),
                   _levels(r["level_s"]), str(r["decisions"]), str(r["faults"]))
    parts: list[RenderableType] = [head, st, wt]
    if snap.get("last_bad"):
        parts.append(Text(f"last refused: {snap['last_bad']}", style="red"))
    for _, e in snap.get("events", [])[-8:]:
        parts.append(Text(e, style="dim"))
    return Group(*parts)


__all__ = ["render"]
