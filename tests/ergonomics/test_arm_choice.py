"""``--arm left|right|auto|both`` end to end (issue 12, point 3 left open in round 1):
the pipeline, the recording, replay, the monitor and the report, on a simulated
skeleton where the left arm works and the right one (the glove's, calibrated) hangs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import synth

from ergoglove.pipeline import Pipeline, PipelineConfig
from ergoglove.recording import RecordingWriter, Session, SessionInfo
from ergoglove.recording.reader import Recording
from ergoglove.recording.schema import T_DECISIONS, T_RULA

DURATION_S = 3.0


@pytest.fixture(scope="module")
def calibrated():  # type: ignore[no-untyped-def]
    return synth.calibrate("right", seed=8)


def _left_works(t: float):  # type: ignore[no-untyped-def]
    # The left arm abducted 40 deg and swinging in flexion; the right hangs still.
    return {"abduction": 40.0, "elbow": 90.0,
            "flexion": 10.0 + 25.0 * math.sin(2 * math.pi * t)}, {}


@pytest.fixture(scope="module")
def skeletons():  # type: ignore[no-untyped-def]
    # 30 Hz, skeleton only (no glove: the working arm is found from the camera)
    return [synth.skeleton(timestamp=i / 30, arm="left", **_left_works(i / 30)[0])
            for i in range(int(DURATION_S * 30))]


def _record(cal, skeletons, path: Path, arm, sink=None):  # type: ignore[no-untyped-def]
    info = SessionInfo(cal, PipelineConfig(arm=arm), calibration_source="synthetic",
                       glove_port="none", skeleton_source="synthetic",
                       clock_mono=0.0, clock_wall=1.7e9, notes={"robot_done_after": 2.0})
    w = RecordingWriter(path, info, foxglove=False, fsync=False)
    session = Session(Pipeline.from_config(cal, info.config), w, robot_done_after=2.0)
    steps = []
    for sk in skeletons:
        step = session.skeleton(sk)
        steps.append(step)
        if sink is not None:
            sink.step(step)
    w.close()
    return steps


def _rula(path: Path) -> list[dict]:  # type: ignore[type-arg]
    return [m.data for m in Recording(path, validate=True).messages([T_RULA])]


@pytest.fixture(scope="module")
def recorded(calibrated, skeletons, tmp_path_factory):  # type: ignore[no-untyped-def]
    """One recording per --arm value (None: no --arm, the behaviour before)."""
    from ergoglove.monitor.state import MonitorState
    cal, _ = calibrated
    d = tmp_path_factory.mktemp("arm")
    out = {}
    for arm in (None, "right", "left", "auto", "both"):
        path = d / f"{arm}.mcap"
        state = MonitorState(skeleton_source="synthetic")
        steps = _record(cal, skeletons, path, arm, state)
        out[arm] = (path, steps, state)
    return out


def test_default_is_unchanged_and_records_no_arm(recorded) -> None:  # type: ignore[no-untyped-def]
    path, steps, _ = recorded[None]
    rula = _rula(path)
    assert rula and all("arm" not in r and "arms" not in r for r in rula)
    assert all(s.both is None and s.frame.arm == "right" for s in steps)
    s = Recording(path).require_session()
    assert "arm" not in s["config"]  # the session record as before
    # --arm right on a right-arm calibration: the same working-arm scores, frame for frame
    _, fixed, _ = recorded["right"]
    assert [f.frame.scores for f in fixed] == [s.frame.scores for s in steps]


@pytest.mark.parametrize("arm, working, why", [("right", {"right"}, {"fixed"}),
                                               ("left", {"left"}, {"fixed"}),
                                               ("auto", {"right", "left"}, {"more active"}),
                                               ("both", {"right", "left"}, {"more active"})])
def test_each_choice_end_to_end(recorded, arm, working, why) -> None:  # type: ignore[no-untyped-def]
    from ergoglove.recording import replay
    path, steps, _ = recorded[arm]
    rula = _rula(path)
    assert len(rula) == len(steps) == int(DURATION_S * 30)
    assert {r["arm"] for r in rula} == working
    assert {r["working_reason"] for r in rula} == why
    if arm in ("auto", "both"):
        # no glove: the more active arm (the left) takes over, once, and stays
        names = [r["arm"] for r in rula]
        assert names[-1] == "left"
        assert sum(a != b for a, b in zip(names, names[1:], strict=False)) == 1
    # ``arms``: both arms side by side with --arm both only
    assert all(("arms" in r) == (arm == "both") for r in rula)
    if arm == "both":
        last = rula[-1]["arms"]
        # the left arm abducted 40 deg: +1 on step 1; the right hangs (step 1 = 1)
        assert last["left"]["scores"]["abducted"] and last["right"]["scores"]["upper_arm"] == 1
        assert last["left"]["scores"]["upper_arm"] >= 2
        assert not last["left"]["scores"]["wrist_known"]
    res = replay(path)
    assert res.exact, res.first_mismatches
    assert res.compared[T_RULA] == len(rula)


def test_fixed_other_arm_drives_the_assistant(recorded) -> None:  # type: ignore[no-untyped-def]
    """--arm left on a right-arm calibration: the assistant acts on the left arm, with
    the left arm's sign (cause 2 moves the workpiece towards the midline: +x)."""
    path, steps, _ = recorded["left"]
    decisions = [m.data for m in Recording(path).messages([T_DECISIONS])]
    assert decisions and {d["arm"] for d in decisions} == {"left"}
    coronal = [d for d in decisions if d["cause"] == "UPPER_ARM_CORONAL"]
    assert coronal and coronal[0]["response"]["translation_m"][0] > 0
    # with no --arm the right (hanging) arm is scored: no coronal cause there
    none_path, _, _ = recorded[None]
    assert not any(m.data["cause"] == "UPPER_ARM_CORONAL"
                   for m in Recording(none_path).messages([T_DECISIONS]))


def test_monitor_shows_the_working_arm_and_both(recorded) -> None:  # type: ignore[no-untyped-def]
    from rich.console import Console

    from ergoglove.monitor.view import render

    def text(state, width: int) -> str:  # type: ignore[no-untyped-def]
        con = Console(record=True, width=width)
        con.print(render(state, width=width))
        return con.export_text()

    for width in (120, 80):
        assert "working arm" not in text(recorded[None][2], width)
        auto = text(recorded["auto"][2], width)
        assert "working arm left (more active)" in auto and "left arm score" in auto
        both = text(recorded["both"][2], width)
        assert "[working, more active]" in both or "both arms" in both
    wide = text(recorded["both"][2], 120)
    assert "both arms" in wide and "left *" in wide and "table A" in wide


def test_report_names_the_working_arm_and_both_arms(recorded, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from ergoglove.report import load_recording
    from ergoglove.report.html import key_numbers, recording_report

    d = load_recording(recorded["auto"][0])
    assert d.arm_choice == "auto" and not d.both_arms
    w = d.working_arm_time()
    assert w["left"] > 2 * w["right"] > 0
    assert "left" in key_numbers(d)["working arm (--arm auto)"]
    b = load_recording(recorded["both"][0])
    assert set(b.both_arms) == {"right", "left"}
    left, right = b.both_arm_stats("left"), b.both_arm_stats("right")
    assert left["a_mean"] > right["a_mean"]
    html = recording_report(b, {})
    assert "Both arms, every step (--arm both)" in html
    assert "working arm (--arm" not in "".join(key_numbers(load_recording(recorded[None][0])))


def test_bad_arm_values_are_one_line_errors(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from ergoglove import cli
    for cmd in (["record", "--port", "loop://", "-o", str(tmp_path / "x.mcap")],
                ["monitor", "--port", "loop://"], ["replay", str(tmp_path / "x.mcap")],
                ["demo", "--headless"]):
        with pytest.raises(SystemExit) as e:
            cli.main([*cmd, "--arm", "middle"])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--arm" in err and "'middle'" in err
    assert not (tmp_path / "x.mcap").exists()
    with pytest.raises(ValueError, match="arm must be one of"):
        PipelineConfig(arm="middle")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="arm must be one of"):
        PipelineConfig.from_json({"arm": "middle"})


def test_replay_rescores_with_another_arm(recorded, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from ergoglove import cli
    out = tmp_path / "rescored.mcap"
    assert cli.main(["replay", str(recorded[None][0]), "--arm", "both", "--out", str(out),
                     "-q"]) == 0
    rula = _rula(out)
    assert rula and all("arms" in r for r in rula)
    assert json.loads(json.dumps(Recording(out).require_session()["config"]))["arm"] == "both"


def test_monitor_command_line(skeletons, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """The real command with --arm (no glove on loop://: camera only). ``record`` takes
    the same Pipeline and Session as ``_record`` above (its first run here costs ~10 s
    of imports and the robot screen's rendering, so it is not run again)."""
    from ergoglove import cli
    from ergoglove.skeleton_sources import write_frames
    frames = tmp_path / "left_works.jsonl"
    write_frames(frames, skeletons[:30])
    # exit 1: no glove on loop:// (the monitor's own rule); the frame is shown first
    assert cli.main(["monitor", "--port", "loop://", "--skeleton", f"file:{frames}",
                     "--arm", "right", "--frames", "1", "--interval", "0.3",
                     "--width", "120"]) == 1
    assert "working arm right (fixed)" in capsys.readouterr().out


def test_demo_takes_the_arm_choice(calibrated) -> None:  # type: ignore[no-untyped-def]
    """``ergoglove demo --arm both``: the study loop's one Pipeline scores both arms (the
    demo's own run is tests/demo's; here only that the choice reaches the pipeline)."""
    from ergoglove.demo import DemoOptions, build
    from ergoglove.loop import LoopConfig
    from ergoglove.monitor.state import MonitorState

    cal, _ = calibrated
    loop = build(DemoOptions(arm="both"), None, MonitorState(), lambda p: None,
                 lambda s: None)
    loop.start_scoring(cal)
    assert loop.pipeline.arms is not None and loop.pipeline.config.arm == "both"
    with pytest.raises(ValueError, match="arm must be one of"):
        LoopConfig(arm="middle")
