"""The monitor's screen: ``render(state, width)`` -> a rich renderable. Pure (a state in,
a renderable out, no clock but the state's own), so tests render it headless with
``Console(record=True, width=...)`` and the live loop redraws it from a snapshot.

Colours of the score card are the robot screen's (``robot.screen``): green, yellow,
orange, red for action levels 1-4, grey for no score.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from rich import box
from rich.console import Group, RenderableType
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from ..ergonomics.scoring import ArmFrame, Problem, describe
from ..stream.types import Calibration
from .state import CAUSE_TEXT, STALE_AFTER_S, MonitorState, SensorView

# As robot.screen.ACTION_LEVEL_COLOURS; repeated so the monitor starts without
# matplotlib (robot.screen draws the head-screen image with it).
LEVEL_COLOURS = {1: "#2e9e44", 2: "#f2d21b", 3: "#f28c1b", 4: "#d62b2b"}
LEVEL_FG = {1: "white", 2: "black", 3: "black", 4: "white"}
LEVEL_TEXT = {1: "acceptable", 2: "investigate further", 3: "investigate, change soon",
              4: "change immediately"}
LEVEL_NAME = {1: "green", 2: "yellow", 3: "orange", 4: "red"}
NO_SCORE_COLOUR = "#6b6b6b"
CALIB_COLOURS = {0: "red", 1: "dark_orange", 2: "yellow", 3: "green"}

ARM_ANGLES: tuple[tuple[str, str], ...] = (
    ("upper_arm_flexion", "upper arm flexion"),
    ("upper_arm_abduction", "upper arm abduction"),
    ("shoulder_raise", "shoulder raise"),
    ("elbow_flexion", "elbow flexion"),
    ("forearm_lateral", "forearm across/out"),
    ("neck_flexion", "neck flexion"),
    ("trunk_flexion", "trunk flexion"),
)
RULA_STEPS: tuple[tuple[str, str], ...] = (
    ("upper_arm", "1 upper arm"),
    ("lower_arm", "2 lower arm"),
    ("wrist", "3 wrist"),
    ("wrist_twist", "4 wrist twist"),
    ("posture_a", "5 posture A (arm/wrist)"),
    ("muscle_use", "6 muscle use"),
    ("force_load", "7 force/load"),
    ("wrist_arm", "8 wrist & arm"),
    ("neck", "9 neck"),
    ("trunk", "10 trunk"),
    ("legs", "11 legs"),
    ("posture_b", "12 posture B"),
    ("neck_trunk_legs", "13 neck, trunk, legs"),
    ("final", "final (table C)"),
)
ARM_STEPS = {"upper_arm", "lower_arm", "posture_a", "wrist_arm", "final"}

# 3x5 block digits for the score card (a terminal has one font size).
_DIGITS = {
    "0": ("███", "█ █", "█ █", "█ █", "███"), "1": (" █ ", "██ ", " █ ", " █ ", "███"),
    "2": ("███", "  █", "███", "█  ", "███"), "3": ("███", "  █", "███", "  █", "███"),
    "4": ("█ █", "█ █", "███", "  █", "  █"), "5": ("███", "█  ", "███", "  █", "███"),
    "6": ("███", "█  ", "███", "█ █", "███"), "7": ("███", "  █", "  █", "  █", "  █"),
    "8": ("███", "█ █", "███", "█ █", "███"), "9": ("███", "█ █", "███", "  █", "███"),
    "-": ("   ", "   ", "███", "   ", "   "),
}


def level_of(score: int) -> int:
    """Action-level band of the arm/wrist score, as on the robot's screen."""
    return 1 if score <= 2 else 2 if score <= 4 else 3 if score <= 6 else 4


def big(text: str) -> list[str]:
    rows = ["", "", "", "", ""]
    for ch in text:
        glyph = _DIGITS.get(ch, _DIGITS["-"])
        for i in range(5):
            rows[i] += glyph[i] + " "
    return [r.rstrip() for r in rows]


def _deg(v: float | None, width: int = 7) -> str:
    if v is None or not math.isfinite(v):
        return "–".rjust(width)
    return f"{v:+{width}.1f}"


def _bar(level: int | None) -> Text:
    """A 0-3 calibration status as three cells and the digit."""
    if level is None:
        return Text("···  ", style="dim")
    t = Text("█" * level, style=CALIB_COLOURS[level])
    t.append("░" * (3 - level), style="grey35")
    t.append(f" {level}", style=CALIB_COLOURS[level])
    return t


# --------------------------------------------------------------------------- panels


def header(s: MonitorState) -> Panel:
    t = Table.grid(padding=(0, 2), expand=True)
    t.add_column(ratio=3)
    t.add_column(ratio=2, justify="right")
    age = s.clock() - s.started
    t.add_row(Text.assemble(("source ", "dim"), (s.source or "?", "bold")),
              Text(f"{age:6.1f} s", style="dim"))
    if s.calibration is None:
        cal = Text("calibration: NOMINAL values (no --calibration) - scores use adult "
                   "averages, not this person's reference posture", style="bold yellow")
    else:
        cal = Text.assemble(("calibration ", "dim"), (s.calibration, ""))
    sk = (Text.assemble(("skeleton ", "dim"), (s.skeleton_source, ""))
          if s.skeleton_source else Text("skeleton: none - RULA arm steps need a skeleton "
                                         "(--skeleton SOURCE)", style="bold yellow"))
    t.add_row(cal, sk)
    if s.phase or s.ended:
        phase = Text(s.phase, style="bold cyan")
        if s.ended:
            phase.append(f"  input ended: {s.ended}", style="bold magenta")
        t.add_row(phase, Text(""))
    return Panel(t, title="[bold]ergoglove monitor[/]", box=box.ROUNDED, padding=(0, 1))


def glove_panel(s: MonitorState) -> Panel:
    t = Table(box=box.SIMPLE_HEAD, expand=True, padding=(0, 1), show_edge=False)
    t.add_column("sensor")
    t.add_column("rate", justify="right")
    t.add_column("state")
    for name in ("sys", "gyr", "acc", "mag"):
        t.add_column(name)
    t.add_column("quaternion  w       x       y       z", no_wrap=True)
    age = s.glove_age()
    silent = age is None or age > STALE_AFTER_S
    for name, v in s.sensors.items():
        t.add_row(name, *_sensor_cells(v, silent))
    c = s.decoder
    crc = s.crc_errors
    other = s.decoder_errors - crc
    foot = Text.assemble(
        ("samples ", "dim"), (f"{s.samples}", "bold"),
        ("   gaps ", "dim"), (f"{s.gaps}", "bold red" if s.gaps else "bold"),
        ("   CRC errors ", "dim"), (f"{crc}", "bold red" if crc else "bold"),
        ("   other decoder errors ", "dim"), (f"{other}", "bold red" if other else "bold"),
        ("   frames ", "dim"), (f"{c.get('frames', 0)}", ""),
    )
    rows: list[RenderableType] = [t, foot]
    if age is None:
        rows.append(Text("waiting for the glove's first sample...", style="bold yellow"))
    elif silent:
        rows.append(Text(f"NO DATA for {age:.1f} s - is the glove connected?",
                         style="bold white on red"))
    return Panel(Group(*rows), title="glove (BNO055 x2)", box=box.ROUNDED)


def _sensor_cells(v: SensorView, silent: bool) -> list[RenderableType]:
    rate = 0.0 if silent else v.rate()
    rate_t = Text(f"{rate:5.1f} Hz", style="red" if silent or rate < 50 else "")
    if v.fault:
        state = Text("FAULT", style="bold red")
    elif v.configuring:
        state = Text("booting", style="yellow")
    elif not v.valid:
        state = Text("no data", style="red")
    else:
        state = Text("ok", style="green")
    cal: Calibration | None = v.calib
    bars = [_bar(None if cal is None else getattr(cal, k)) for k in ("sys", "gyr", "acc", "mag")]
    q = ("  ".join(f"{x:+.3f}" for x in v.quat) if v.quat is not None else "–")
    return [rate_t, state, *bars, Text(q, style="dim" if silent else "")]


def angles_panel(s: MonitorState) -> Panel:
    fr = s.frame
    t = Table.grid(padding=(0, 1))
    t.add_column()
    t.add_column(justify="right")
    t.add_row(Text("wrist (glove)", style="bold"), Text("deg", style="dim"))
    w = fr.wrist if fr is not None else None
    for label, attr in (("flexion(+)/extension", "flexion"), ("ulnar(+)/radial dev.", "deviation"),
                        ("pronation(+) twist", "twist")):
        val = float(getattr(w, attr)) if w is not None else None
        t.add_row(label, _deg(val))
    t.add_row("", "")
    t.add_row(Text("arm (skeleton)", style="bold"), Text(""))
    if not _has_skeleton(s):
        t.add_row(Text("no skeleton: RULA arm steps\nneed one (--skeleton)", style="yellow"),
                  Text(""))
    else:
        ang: Mapping[str, float] = fr.angles if fr is not None else {}
        for key, label in ARM_ANGLES:
            t.add_row(label, _deg(ang.get(key)))
    return Panel(t, title="angles", box=box.ROUNDED)


def _has_skeleton(s: MonitorState) -> bool:
    return bool(s.skeleton_source) or s.skeleton_frames > 0


def steps_panel(s: MonitorState) -> Panel:
    fr = s.frame
    t = Table.grid(padding=(0, 1))
    t.add_column()
    t.add_column(justify="right")
    no_sk = not _has_skeleton(s)
    for key, label in RULA_STEPS:
        v = int(getattr(fr.scores, key)) if fr is not None else 0
        cell = Text("–", style="dim") if v <= 0 else Text(str(v), style="bold")
        lab = Text(label, style="dim" if (no_sk and key in ARM_STEPS) else "")
        if key == "posture_a":
            lab.stylize("bold")
        t.add_row(lab, cell)
    if fr is not None:
        flags = [n for n, on in (("shoulder raised", fr.scores.shoulder_raised),
                                 ("abducted", fr.scores.abducted),
                                 ("forearm out of plane", fr.scores.lower_arm_out_of_plane),
                                 ("wrist deviated", fr.scores.wrist_deviated),
                                 ("twist near end", fr.scores.wrist_twist_near_end)) if on]
        if flags:
            t.add_row(Text("+ " + ", ".join(flags), style="dim"), "")
    return Panel(t, title="RULA steps", box=box.ROUNDED)


def card(s: MonitorState) -> Panel:
    """The arm/wrist score (table A) on the colour of its action level."""
    fr = s.frame
    if fr is None or not fr.valid:
        why = _why_no_score(s, fr)
        body = Text("\n".join(big("-")), justify="center")
        body.append(f"\nno score\n{why}", style="bold")
        return Panel(body, title="RULA arm/wrist score", style=f"white on {NO_SCORE_COLOUR}",
                     box=box.HEAVY, padding=(0, 1))
    score = fr.arm_score
    lv = level_of(score)
    body = Text("\n".join(big(str(score))), justify="center", style="bold")
    body.append(f"\naction level {lv}: {LEVEL_TEXT[lv]}", style="bold")
    return Panel(body, title="RULA arm/wrist score", box=box.HEAVY, padding=(0, 1),
                 style=f"{LEVEL_FG[lv]} on {LEVEL_COLOURS[lv]}")


def _why_no_score(s: MonitorState, fr: ArmFrame | None) -> str:
    if fr is None:
        return "waiting for data" if _has_skeleton(s) else "needs a skeleton"
    names = describe(int(fr.problems) & ~int(Problem.NECK_TRUNK_MISSING
                                             | Problem.SAGITTAL_ILL_DEFINED))
    if "NO_SKELETON" in names and not _has_skeleton(s):
        return "needs a skeleton (--skeleton)"
    return ", ".join(n.lower().replace("_", " ") for n in names[:2]) or "invalid frame"


def assistant_panel(s: MonitorState) -> Panel:
    t = Table.grid(padding=(0, 1))
    t.add_column(style="dim")
    t.add_column()
    r = s.robot_view
    t.add_row("assistant", Text(s.status or "–"))
    if r.cause is not None:
        t.add_row("cause", Text(f"{int(r.cause)} {CAUSE_TEXT[r.cause]}", style="bold"))
        t.add_row("response", Text(f"#{r.decision_id}: {r.response}"))
        st = Text(r.state, style={"moving": "bold cyan", "refused": "bold red",
                                  "cancelled": "yellow"}.get(r.state, "green"))
        if r.detail:
            st.append(f" ({r.detail})", style="dim")
        t.add_row("robot", st)
    else:
        t.add_row("cause", Text("none yet", style="dim"))
    if s.robot_status:
        t.add_row("box", Text(s.robot_status))
    by = ", ".join(f"{k}: {v}" for k, v in sorted(s.decisions_by_cause.items()))
    t.add_row("decisions", Text(f"{s.decisions}" + (f" (by cause {by})" if by else "")))
    rows: list[RenderableType] = [t]
    if s.events:
        ev = Text("\n".join(s.events[-3:]), style="dim", overflow="ellipsis", no_wrap=True)
        rows.append(ev)
    return Panel(Group(*rows), title="assistant & robot", box=box.ROUNDED)


def render(s: MonitorState, width: int = 120) -> RenderableType:
    """The whole screen for a terminal ``width`` columns wide (narrow: one column)."""
    if width >= 110:
        top = Table.grid(expand=True, padding=(0, 1))
        top.add_column(ratio=3)
        top.add_column(ratio=1, min_width=26)
        top.add_row(glove_panel(s), card(s))
        mid = Table.grid(expand=True, padding=(0, 1))
        mid.add_column(ratio=4)
        mid.add_column(ratio=3)
        mid.add_column(ratio=5)
        mid.add_row(angles_panel(s), steps_panel(s), assistant_panel(s))
        return Group(header(s), top, mid)
    return Group(header(s), card(s), glove_panel(s), angles_panel(s), steps_panel(s),
                 assistant_panel(s))


__all__ = ["LEVEL_COLOURS", "LEVEL_NAME", "big", "card", "level_of", "render"]
