"""The monitor rendered headless (rich Console(record=True)) from synthetic states - the
numbers, labels and the card's colour by action level - and `ergoglove monitor` through
the real command line against glove-sim."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from rich.console import Console

from ergoglove.assistant.causes import Cause
from ergoglove.ergonomics.scoring import Problem
from ergoglove.monitor import MonitorState
from ergoglove.monitor.state import RobotView, describe_response
from ergoglove.monitor.view import LEVEL_COLOURS, big, level_of, render
from ergoglove.stream.types import Calibration

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "build" / "glove-sim"
STEPS = ("upper_arm", "lower_arm", "wrist", "wrist_twist", "posture_a", "muscle_use",
         "force_load", "wrist_arm", "neck", "trunk", "legs", "posture_b", "neck_trunk_legs",
         "final", "action_level")


def frame(score: int, *, valid: bool = True, problems: int = 0) -> Any:
    """A stand-in ArmFrame with what the view reads."""
    scores = {k: 0 for k in STEPS} | {"upper_arm": 3, "lower_arm": 2, "wrist": 3,
                                      "wrist_twist": 1, "posture_a": score}
    flags = dict(shoulder_raised=False, abducted=True, lower_arm_out_of_plane=False,
                 wrist_deviated=False, wrist_twist_near_end=False)
    return SimpleNamespace(
        valid=valid, arm_score=score, problems=Problem(problems),
        wrist=SimpleNamespace(flexion=12.5, deviation=-4.25, twist=30.0),
        angles={"upper_arm_flexion": 47.0, "upper_arm_abduction": 15.5, "elbow_flexion": 72.0},
        scores=SimpleNamespace(**scores, **flags))


def state(**kw: Any) -> MonitorState:
    s = MonitorState(source="/dev/ttyTEST", calibration="cal.json", skeleton_source="sim",
                     clock=lambda: 100.0, started=90.0)
    s.samples, s.gaps, s.last_sample_wall = 1234, 2, 99.95
    for name, q in (("hand", (1.0, 0.0, 0.0, 0.0)), ("forearm", (0.7071, 0.7071, 0.0, 0.0))):
        v = s.sensors[name]
        v.valid, v.quat, v.calib = True, q, Calibration(3, 3, 2, 1)
        v.times.extend(99.0 + i * 0.01 for i in range(101))
    s.decoder = {"crc_errors": 3, "truncated": 1}
    s.skeleton_frames = 50
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def text_of(s: MonitorState, width: int = 120) -> str:
    c = Console(record=True, width=width, color_system="truecolor", force_terminal=True)
    c.print(render(s, width))
    return c.export_text()


def ansi_of(s: MonitorState, width: int = 120) -> str:
    c = Console(record=True, width=width, color_system="truecolor", force_terminal=True)
    c.print(render(s, width))
    return c.export_text(styles=True)


def rgb(hex_colour: str) -> str:
    h = hex_colour.lstrip("#")
    return ";".join(str(int(h[i:i + 2], 16)) for i in (0, 2, 4))


@pytest.mark.parametrize("width", [120, 90])
def test_numbers_and_labels(width: int) -> None:
    s = state(frame=frame(5), status="waiting: transient", decisions=2,
              decisions_by_cause={3: 2},
              robot_view=RobotView(2, Cause.LOWER_ARM_SAGITTAL, "move 3.0 cm up", "moving",
                                   "planned 1.2 s", 99.0))
    t = text_of(s, width)
    for needle in ("hand", "forearm", "100.0 Hz", "samples 1234", "gaps 2", "CRC errors 3",
                   "other decoder errors 1", "+1.000 +0.000 +0.000 +0.000",
                   "+0.707 +0.707 +0.000 +0.000", "sys", "gyr", "acc", "mag",
                   "+12.5", "-4.2", "+30.0", "upper arm flexion", "+47.0", "elbow flexion",
                   "+72.0", "1 upper arm", "5 table A", "final (table C)",
                   "action level 3 (orange)", "investigate, change soon", "3 lower arm sagittal",
                   "move 3.0 cm up", "moving", "planned 1.2 s", "waiting: transient",
                   "decisions 2 (by cause 3: 2)", "calibration cal.json", "+ abducted"):
        assert needle in t, (needle, t)
    assert "\n".join(big("5")) in "\n".join(line.strip() for line in t.splitlines()) or \
        all(row.strip() in t for row in big("5"))


def test_calibration_bars_show_each_subsystem() -> None:
    t = text_of(state(frame=frame(2)))
    assert "███3 ███3 ██░2 █░░1" in t


@pytest.mark.parametrize(("score", "level"), [(1, 1), (2, 1), (3, 2), (4, 2), (5, 3),
                                              (6, 3), (7, 4), (9, 4)])
def test_card_colour_by_action_level(score: int, level: int) -> None:
    assert level_of(score) == level
    a = ansi_of(state(frame=frame(score)))
    assert f"48;2;{rgb(LEVEL_COLOURS[level])}" in a  # the card's background
    others = [lv for lv in LEVEL_COLOURS if lv != level]
    assert not any(f"48;2;{rgb(LEVEL_COLOURS[lv])}" in a for lv in others)


def test_nominal_calibration_is_said() -> None:
    t = text_of(state(calibration=None, frame=frame(3)))
    assert "NOMINAL values (no --calibration)" in t


def test_without_skeleton_says_arm_steps_need_one() -> None:
    s = state(skeleton_source=None, skeleton_frames=0,
              frame=frame(0, valid=False, problems=int(Problem.NO_SKELETON)))
    t = text_of(s)
    assert "RULA arm steps need a" in t and "--skeleton" in t
    assert "no score" in t and "needs a skeleton" in t
    assert "+12.5" in t  # the wrist angles are still shown
    assert "48;2;107;107;107" in ansi_of(s)  # grey card


def test_silent_glove_is_flagged() -> None:
    s = state(frame=frame(2))
    s.last_sample_wall = 97.0
    t = text_of(s)
    assert "NO DATA for 3.0 s" in t
    assert "0.0 Hz" in t


def test_waiting_for_first_sample() -> None:
    t = text_of(MonitorState(source="x", clock=lambda: 1.0, started=0.0))
    assert "waiting for the glove's first sample" in t


def test_describe_response() -> None:
    r = SimpleNamespace(translation_m=(0.0, 0.05, -0.1), rotation_axis=(0, 0, 1),
                        rotation_deg=-12.0)
    assert describe_response(r) == "move 5.0 cm forward, 10.0 cm down; turn -12 deg"


# --------------------------------------------------------------------------- the CLI

needs_sim = pytest.mark.skipif(not SIM.exists() and os.environ.get("CI") != "true",
                               reason="build/glove-sim missing: run `make glove-sim`")


def cli(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ergoglove.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


@needs_sim
def test_monitor_against_glove_sim_prints_frames() -> None:
    from ergoglove.cli.sim_glove import SimGlove

    with SimGlove(["--noise", "0.001"]) as sim:
        t0 = time.monotonic()
        p = cli("monitor", "--port", sim.port, "--skeleton", "sim", "--frames", "2",
                "--interval", "1.0", "--width", "120")
        took = time.monotonic() - t0
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert out.count("ergoglove monitor") == 2  # two frames
    assert "glove (BNO055 x2)" in out and "RULA steps" in out
    last = out.split("ergoglove monitor")[-1]
    import re
    rates = [float(x) for x in re.findall(r"(\d+\.\d) Hz", last)]
    assert len(rates) == 2 and all(90 <= r <= 110 for r in rates), rates
    assert "CRC errors 0" in last and "gaps 0" in last
    assert "NOMINAL values" in last
    assert "nominal calibration" in p.stderr
    assert took < 20


@needs_sim
def test_monitor_not_a_tty_prints_one_frame() -> None:
    from ergoglove.cli.sim_glove import SimGlove

    with SimGlove() as sim:
        p = cli("monitor", "--port", sim.port, "--interval", "0.5")
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("ergoglove monitor") == 1
    assert "RULA arm steps need" in p.stdout


@pytest.mark.parametrize(("args", "needle"), [
    (["--port", "/dev/does-not-exist"], "does-not-exist"),
    ([], "a glove port is needed"),
    (["--port", "loop://", "--frames", "0"], "--frames must be >= 1"),
    (["--port", "loop://", "--calibration", "/nonexistent.json"], "nonexistent.json"),
    (["--port", "loop://", "--skeleton", "nosuch:x"], "nosuch"),
])
def test_monitor_errors_are_one_line(args: list[str], needle: str) -> None:
    p = cli("monitor", *args, timeout=30)
    assert p.returncode == 1, (p.returncode, p.stderr)
    assert needle in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "Traceback" not in p.stderr
