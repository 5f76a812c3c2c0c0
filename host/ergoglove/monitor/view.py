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
from rich.align import Align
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
    ("posture_a", "5 table A"),
    ("muscle_use", "6 muscle use"),
    ("force_load", "7 force/load"),
    ("wrist_arm", "8 wrist & arm"),
    ("neck", "9 neck"),
    ("trunk", "10 trunk"),
    ("legs", "11 legs"),
    ("posture_b", "12 posture B"),
    ("neck_trunk_legs", "13 neck+trunk+legs"),
    ("final", "final (table C)"),
)
ARM_STEPS = {"upper_arm", "lower_arm", "posture_a", "wrist_arm", "final"}
_RANGE_STEPS = {"posture_a", "wrist_arm", "final"}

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
    # Only the separator goes: a glyph keeps its own trailing blanks ("█  ", the "2"'s
    # lower-left stroke), so that every row of a digit is as wide as the others.
    return [r[:-1] for r in rows]


def _deg(v: float | None, width: int = 7) -> str:
    if v is None or not math.isfinite(v):
        return "–".rjust(width)
    return f"{v:+{width}.1f}"


def _bar(level: int | None) -> Text:
    """A 0-3 calibration status as three cells and the digit."""
    if level is None:
        return Text("··· ", style="dim")
    t = Text("█" * level, style=CALIB_COLOURS[level])
    t.append("░" * (3 - level), style="grey35")
    t.append(f"{level}", style=CALIB_COLOURS[level])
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
    if s.settings:
        t.add_row(Text.assemble(("settings ", "dim"), (s.settings, "")), Text(""))
    if s.phase or s.ended:
        phase = Text(s.phase, style="bold cyan")
        if s.ended:
            phase.append(f"  input ended: {s.ended}", style="bold magenta")
        t.add_row(phase, Text(""))
    return Panel(t, title="[bold]ergoglove monitor[/]", box=box.ROUNDED, padding=(0, 1))


def glove_panel(s: MonitorState) -> Panel:
    # Fixed-width lines rather than a rich Table: a table squeezes the quaternion column
    # to an ellipsis long before the panel is full.
    age = s.glove_age()
    silent = age is None or age > STALE_AFTER_S
    # Each quaternion value is 6 characters ("+0.123") and a space: its letter sits
    # over its digits.
    head = Text(f"{'sensor':<8}{'rate':>9}  {'state':<8}{'sys':<5}{'gyr':<5}{'acc':<5}"
                f"{'mag':<5}" + " ".join(f"{c:^6}" for c in "wxyz"), style="bold dim")
    rows: list[RenderableType] = [head]
    for name, v in s.sensors.items():
        rows.append(_sensor_line(name, v, silent, s.last_sample_time, s.first_sample_time))
    crc = s.crc_errors
    other = s.decoder_errors - crc
    rows.append(Text.assemble(
        ("samples ", "dim"), (f"{s.samples}", "bold"),
        ("   gaps ", "dim"), (f"{s.gaps}", "bold red" if s.gaps else "bold"),
        ("   CRC errors ", "dim"), (f"{crc}", "bold red" if crc else "bold"),
        ("   other decoder errors ", "dim"), (f"{other}", "bold red" if other else "bold"),
    ))
    if age is None:
        rows.append(Text("waiting for the glove's first sample...", style="bold yellow"))
    elif silent:
        rows.append(Text(f"NO DATA for {age:.1f} s - is the glove connected?",
                         style="bold white on red"))
    return Panel(Group(*rows), title="glove (BNO055 x2)", box=box.ROUNDED)


def _sensor_line(name: str, v: SensorView, silent: bool, now: float | None = None,
                 since: float | None = None) -> Text:
    rate = 0.0 if silent else v.rate(now, since)
    t = Text(f"{name:<8}")
    t.append(f"{rate:6.1f} Hz", style="red" if silent or rate < 50 else "")
    t.append("  ")
    if silent and (v.valid or v.quat is not None):
        t.append(f"{'no link':<8}", style="bold red")  # a link drop: nothing is "ok"
    elif v.fault:
        t.append(f"{'FAULT':<8}", style="bold red")
    elif v.configuring:
        t.append(f"{'booting':<8}", style="yellow")
    elif not v.valid:
        t.append(f"{'no data':<8}", style="red")
    else:
        t.append(f"{'ok':<8}", style="green")
    cal: Calibration | None = v.calib
    for k in ("sys", "gyr", "acc", "mag"):
        t.append_text(_bar(None if cal is None else getattr(cal, k)))
        t.append(" ")
    q = " ".join(f"{x:+.3f}" for x in v.quat) if v.quat is not None else "–"
    t.append(q, style="dim" if silent else "")
    return t


def angles_panel(s: MonitorState) -> Panel:
    fr = s.frame
    t = Table.grid(padding=(0, 1))
    t.add_column(no_wrap=True, overflow="ellipsis", min_width=18)
    t.add_column(justify="right", min_width=7, no_wrap=True)
    t.add_row(Text("wrist (glove)", style="bold"), Text("deg", style="dim"))
    w = fr.wrist if fr is not None else None
    for label, attr in (("flexion+ / ext-", "flexion"), ("ulnar+ / radial-", "deviation"),
                        ("pronation+ twist", "twist")):
        val = float(getattr(w, attr)) if w is not None else None
        t.add_row(label, _deg(val))
    t.add_row("", "")
    t.add_row(Text("arm (skeleton)", style="bold"), Text(""))
    if not _has_skeleton(s):
        t.add_row(Text("none: RULA arm", style="yellow"), Text(""))
        t.add_row(Text("steps need one", style="yellow"), Text(""))
        t.add_row(Text("(--skeleton)", style="yellow"), Text(""))
    else:
        ang: Mapping[str, float] = fr.angles if fr is not None else {}
        for key, label in ARM_ANGLES:
            t.add_row(label, _deg(ang.get(key)))
    return Panel(t, title="angles", box=box.ROUNDED)


def _has_skeleton(s: MonitorState) -> bool:
    return bool(s.skeleton_source) or s.skeleton_frames > 0


def _camera_only(fr: object) -> bool:
    """A frame scored from the camera alone (the wrist steps unknown)."""
    return bool(getattr(fr, "scored", False)) and not getattr(fr, "wrist_known", True)


def steps_panel(s: MonitorState) -> Panel:
    fr = s.frame
    t = Table.grid(padding=(0, 1))
    t.add_column(no_wrap=True, overflow="ellipsis")
    t.add_column(justify="right", width=3, no_wrap=True)  # "3-5": a camera-only range
    t.add_column(no_wrap=True, overflow="ellipsis")
    t.add_column(justify="right", width=3, no_wrap=True)  # "3-5": a camera-only range
    no_sk = not _has_skeleton(s)
    cells: list[tuple[Text, Text]] = []
    unknown_wrist = _camera_only(fr)
    for key, label in RULA_STEPS:
        v = int(getattr(fr.scores, key)) if fr is not None else 0
        cell = Text("–", style="dim") if v <= 0 else Text(str(v), style="bold")
        if unknown_wrist and fr is not None:
            # Camera-only: the wrist steps are unknown, tables A/C a best..worst range.
            if key in ("wrist", "wrist_twist"):
                cell = Text("?", style="bold yellow")
            elif key in _RANGE_STEPS and v > 0:
                cell = Text(f"{v}-{int(getattr(fr.scores, key + '_max'))}", style="bold")
        lab = Text(label, style="dim" if (no_sk and key in ARM_STEPS) else "")
        if key == "posture_a":
            lab.stylize("bold")
            cell.stylize("bold underline")
        cells.append((lab, cell))
    # Side A (arm and wrist, steps 1-8) beside side B (neck, trunk, legs, 9-13, final).
    a_side, b_side = cells[:8], cells[8:]
    for i, (lab, cell) in enumerate(a_side):
        right = b_side[i] if i < len(b_side) else (Text(""), Text(""))
        t.add_row(lab, cell, *right)
    if fr is not None:
        flags = [n for n, on in (("shoulder raised", fr.scores.shoulder_raised),
                                 ("abducted", fr.scores.abducted),
                                 ("forearm out of plane", fr.scores.lower_arm_out_of_plane),
                                 ("wrist deviated", fr.scores.wrist_deviated),
                                 ("twist near end", fr.scores.wrist_twist_near_end)) if on]
        if flags:
            t.add_row(Text("+ " + ", ".join(flags), style="dim"), "")
        if getattr(fr, "scored", False) and not getattr(fr.scores, "shoulder_raise_known", True):
            # the tracker has no shoulder-girdle landmark (MediaPipe; Azure w/o clavicle)
            t.add_row(Text("? shoulder raised: not measured by this tracker",
                           style="yellow"), "")
    return Panel(t, title="RULA steps", box=box.ROUNDED)


def _arm_score(fr: ArmFrame) -> str:
    """Table A of one arm as the card shows it: "3", "2-4" (camera only), "-"."""
    if _camera_only(fr):
        lo, hi = fr.scores.posture_a_range
        return f"{lo}-{hi}"
    return str(fr.arm_score) if fr.valid else "-"


def arms_text(s: MonitorState) -> str:
    """The working arm and both arms' table A side by side:
    "working arm right (glove)", "right 3 [working, glove] | left 2-4"."""
    b = s.both
    if b is None:
        return ""
    if not b.side_by_side:
        return f"working arm {b.working_arm} ({b.working_reason})"
    parts = []
    for arm, fr in (("right", b.right), ("left", b.left)):
        tag = f" [working, {b.working_reason}]" if arm == b.working_arm else ""
        parts.append(f"{arm} {_arm_score(fr)}{tag}")
    return " | ".join(parts)


def arms_panel(s: MonitorState) -> Panel:
    """The two arms' steps side by side (the working arm marked)."""
    b = s.both
    assert b is not None
    t = Table.grid(padding=(0, 1))
    t.add_column(no_wrap=True)
    t.add_column(justify="right", no_wrap=True)
    t.add_column(justify="right", no_wrap=True)
    head = [Text(f"{arm}{' *' if arm == b.working_arm else ''}", style="bold")
            for arm in ("right", "left")]
    t.add_row(Text(""), *head)
    frames = (b.right, b.left)
    for key, label in (("upper_arm", "upper arm"), ("lower_arm", "lower arm"),
                       ("wrist", "wrist")):
        cells = []
        for fr in frames:
            v = int(getattr(fr.scores, key))
            unknown = key == "wrist" and _camera_only(fr)
            cells.append(Text("?" if unknown else (str(v) if v > 0 else "–")))
        t.add_row(Text(label, style="dim"), *cells)
    t.add_row(Text("table A", style="bold"), *(Text(_arm_score(fr), style="bold")
                                              for fr in frames))
    t.add_row(Text(f"* working ({b.working_reason})", style="dim"), Text(""), Text(""))
    return Panel(t, title="both arms", box=box.ROUNDED)


def card(s: MonitorState) -> Panel:
    """The arm/wrist score (table A) on the colour of its action level."""
    p = _card(s)
    if s.both is not None and s.frame is not None:  # both arms: whose score this is
        cam = " (camera only)" if _camera_only(s.frame) else ""
        p.title = f"{s.frame.arm} arm score{cam}"
    return p


def _card(s: MonitorState) -> Panel:
    fr = s.frame
    if _camera_only(fr):
        assert fr is not None
        # Camera-only: table A as best..worst over the unknown wrist, on the worst's colour.
        lo, hi = fr.scores.posture_a_range
        lv = level_of(hi)
        body = Text("\n".join(big(f"{lo}-{hi}")), justify="center", style="bold")
        body.append(f"\nwrist unknown ({_why_no_score(s, fr)}): best {lo}, worst {hi}",
                    style="bold")
        return Panel(body, title="RULA arm/wrist score (camera only)", box=box.HEAVY,
                     padding=(0, 1), style=f"{LEVEL_FG[lv]} on {LEVEL_COLOURS[lv]}")
    if fr is None or not fr.valid:
        why = _why_no_score(s, fr)
        body = Group(Align.center(Text("\n".join(big("-")))),
                     Text(f"no score\n{why}", justify="center", style="bold"))
        return Panel(body, title="RULA arm/wrist score", style=f"white on {NO_SCORE_COLOUR}",
                     box=box.HEAVY, padding=(0, 1))
    score = fr.arm_score
    lv = level_of(score)
    # Align centres the digits as one block (a justified Text centres each row alone,
    # which moves the "2"'s lower-left stroke to the middle).
    body = Group(Align.center(Text("\n".join(big(str(score))), style="bold")),
                 Text(f"action level {lv} ({LEVEL_NAME[lv]})\n{_card_words(s, score, lv)}",
                      justify="center", style="bold"))
    return Panel(body, title="RULA arm/wrist score", box=box.HEAVY, padding=(0, 1),
                 style=f"{LEVEL_FG[lv]} on {LEVEL_COLOURS[lv]}")


def _card_words(s: MonitorState, score: int, lv: int) -> str:
    """The card's words agree with what the assistant does: the action level's text
    only when the assistant does not act on this score."""
    t = s.threshold
    if t is None:
        return LEVEL_TEXT[lv]
    if score >= t:
        return f"at/above threshold {t}\nthe assistant acts"
    return f"below threshold {t}\nno action needed"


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


HINTS = "q quit   p pause   r reset counters   m mark an event"
COMPACT_BELOW = (88, 40)  # columns, rows: smaller terminals get the compact layout


def hints(s: MonitorState) -> Text:
    t = Text(HINTS, style="dim", no_wrap=True, overflow="ellipsis")
    if s.paused:
        t.append("   PAUSED (the data goes on)", style="bold yellow")
    return t


def _line(*parts: tuple[str, str]) -> Text:
    return Text.assemble(*parts, no_wrap=True, overflow="ellipsis")


def compact(s: MonitorState) -> RenderableType:
    """Everything that matters in 80x24: a 2-line header, the glove, the card beside the
    wrist angles, the RULA steps and the assistant, the key hints."""
    age = s.clock() - s.started
    cal = s.calibration or "NOMINAL values (no --calibration)"
    head = Group(
        _line(("source ", "dim"), (s.source or "?", "bold"), (f"  {age:.1f} s", "dim"),
              (f"  {s.phase}" if s.phase else "", "cyan"),
              (f"  input ended: {s.ended}" if s.ended else "", "bold magenta")),
        _line(("calibration ", "dim"), (cal, "" if s.calibration else "bold yellow"),
              ("  skeleton ", "dim"), (s.skeleton_source or "none (--skeleton)",
                                       "" if s.skeleton_source else "bold yellow")),
        _line(("settings ", "dim"), (s.settings or "-", "")))
    fr = s.frame
    w = fr.wrist if fr is not None else None
    wrist = " ".join(f"{lab} {_deg(float(getattr(w, a)) if w is not None else None, 6)}"
                     for lab, a in (("flex", "flexion"), ("dev", "deviation"),
                                    ("twist", "twist")))

    def sc(key: str) -> str:
        v = int(getattr(fr.scores, key)) if fr is not None else 0
        return str(v) if v > 0 else "-"
    rula_a = (f"A: upper {sc('upper_arm')} lower {sc('lower_arm')} wrist {sc('wrist')} "
              f"twist {sc('wrist_twist')} = {sc('posture_a')}")
    rula_b = (f"B: neck {sc('neck')} trunk {sc('trunk')} legs {sc('legs')} = "
              f"{sc('posture_b')}   final {sc('final')}")
    r = s.robot_view
    rows: list[RenderableType] = [
        *([_line(("arms ", "dim"), (arms_text(s), "bold"))] if s.both is not None else []),
        _line(("wrist ", "dim"), (wrist, "")),
        _line(("RULA ", "dim"), (rula_a, "")), _line(("     ", ""), (rula_b, "")),
        _line(("assistant ", "dim"), (s.status or "-", "")),
    ]
    if r.cause is not None:
        rows.append(_line(("cause ", "dim"), (f"{int(r.cause)} {CAUSE_TEXT[r.cause]}", "bold")))
        rows.append(_line(("robot ", "dim"), (f"#{r.decision_id} {r.state}", ""),
                          (f" {r.response}", "dim")))
    else:
        rows.append(_line(("cause ", "dim"), ("none yet", "dim")))
    rows.append(_line(("decisions ", "dim"), (f"{s.decisions}", "bold"),
                      (f"  {s.events[-1]}" if s.events else "", "dim")))
    bottom = Table.grid(expand=True, padding=(0, 1))
    bottom.add_column(width=26)
    bottom.add_column(ratio=1)
    bottom.add_row(card(s), Panel(Group(*rows), title="RULA & assistant", box=box.ROUNDED))
    return Group(Panel(head, box=box.ROUNDED, padding=(0, 1),
                       title="[bold]ergoglove monitor[/]"),
                 glove_panel(s), bottom, hints(s))


def render(s: MonitorState, width: int = 120, height: int | None = None) -> RenderableType:
    """The whole screen for a terminal ``width`` x ``height`` (None: no limit): below 88
    columns or 40 rows the compact layout (80x24 holds it all), from 110 columns the
    wide one, between them one column."""
    if width < COMPACT_BELOW[0] or (height is not None and height < COMPACT_BELOW[1]):
        return compact(s)
    if width >= 110:
        top = Table.grid(expand=True, padding=(0, 1))
        top.add_column(ratio=1)
        top.add_column(width=30)
        top.add_row(glove_panel(s), card(s))
        mid = Table.grid(expand=True, padding=(0, 1))
        mid.add_column(width=32)
        mid.add_column(width=40)
        mid.add_column(ratio=1)
        mid.add_row(angles_panel(s), steps_panel(s), assistant_panel(s))
        return Group(header(s), top, mid, *_arms_rows(s), hints(s))
    return Group(header(s), card(s), glove_panel(s), angles_panel(s), steps_panel(s),
                 *_arms_rows(s), assistant_panel(s))


def _arms_rows(s: MonitorState) -> list[RenderableType]:
    b = s.both
    if b is None:
        return []
    if b.side_by_side:
        return [arms_panel(s)]
    return [Text(arms_text(s), style="bold")]


__all__ = ["HINTS", "LEVEL_COLOURS", "LEVEL_NAME", "big", "card", "compact", "level_of",
           "render"]
