"""Both arms in every frame by default, ``--arm left|right|auto|both`` the working arm
(issue 12, point 3), end to end: the pipeline, the recording, replay, the monitor and the
report, on a simulated skeleton where the left arm works and the right one (the
glove's, calibrated) hangs; and recordings from before both arms were the default."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
import synth

from ergoglove.pipeline import Pipeline, PipelineConfig
from ergoglove.recording import RecordingWriter, Session, SessionInfo
from ergoglove.recording.reader import Recording
from ergoglove.recording.schema import T_DECISIONS, T_RULA

DURATION_S = 3.0
# What a recording's /session config held before both arms were the default: no
# ``arm`` without --arm, and no ``side_by_side`` (``arms`` in /rula with --arm both only).
LEGACY = {"legacy-none": lambda d: {k: v for k, v in d.items()
                                    if k not in ("arm", "side_by_side")},
          "legacy-auto": lambda d: {k: v for k, v in d.items() if k != "side_by_side"}}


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


def _config(arm):  # type: ignore[no-untyped-def]
    if arm == "default":
        return PipelineConfig()
    if arm == "one":
        return PipelineConfig(arm=None)
    if arm == "legacy-none":
        return PipelineConfig(arm=None)
    if arm == "legacy-auto":
        return PipelineConfig(arm="auto", side_by_side=False)  # what --arm auto did
    return PipelineConfig(arm=arm)


def _record(cal, skeletons, path: Path, arm, sink=None, monkeypatch=None):  # type: ignore[no-untyped-def]
    cfg = _config(arm)
    info = SessionInfo(cal, cfg, calibration_source="synthetic",
                       glove_port="none", skeleton_source="synthetic",
                       clock_mono=0.0, clock_wall=1.7e9, notes={"robot_done_after": 2.0})
    if arm in LEGACY:  # the session record exactly as the code of then wrote it
        old = LEGACY[arm]
        monkeypatch.setattr(PipelineConfig, "to_json",
                            lambda self, _f=PipelineConfig.to_json: old(_f(self)))
    try:
        w = RecordingWriter(path, info, foxglove=False, fsync=False)
    finally:
        if monkeypatch is not None:
            monkeypatch.undo()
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
    """One recording per --arm value ("default": no --arm; "one": the calibration's
    arm alone; "legacy-*": written as before both arms were the default)."""
    from ergoglove.monitor.state import MonitorState
    cal, _ = calibrated
    d = tmp_path_factory.mktemp("arm")
    out = {}
    mp = pytest.MonkeyPatch()
    for arm in ("default", "right", "left", "auto", "both", "one", *LEGACY):
        path = d / f"{arm}.mcap"
        state = MonitorState(skeleton_source="synthetic")
        steps = _record(cal, skeletons, path, arm, state, mp)
        out[arm] = (path, steps, state)
    return out


def test_default_scores_both_arms_and_records_them(recorded) -> None:  # type: ignore[no-untyped-def]
    path, steps, _ = recorded["default"]
    rula = _rula(path)
    s = Recording(path).require_session()
    assert s["config"]["arm"] == "auto" and s["config"]["side_by_side"] is True
    assert all(st.both is not None for st in steps)
    assert rula and all(set(r["arms"]) == {"right", "left"} for r in rula)
    # side by side: each arm's own scores, the working arm's also at the top level
    for r, st in zip(rula, steps, strict=True):
        assert r["arms"]["right"]["scores"]["upper_arm"] == st.both.right.scores.upper_arm
        assert r["arms"]["left"]["scores"]["upper_arm"] == st.both.left.scores.upper_arm
        assert r["arms"][r["arm"]] == {k: r[k] for k in r["arms"][r["arm"]]}
    last = rula[-1]["arms"]
    # the left arm abducted 40 deg: +1 on step 1; the right hangs (step 1 = 1)
    assert last["left"]["scores"]["abducted"] and last["right"]["scores"]["upper_arm"] == 1
    assert last["left"]["scores"]["upper_arm"] >= 2
    assert not last["left"]["scores"]["wrist_known"]
    # the same as --arm auto and --arm both, message for message
    for other in ("auto", "both"):
        o = _rula(recorded[other][0])
        assert [r["arms"] for r in o] == [r["arms"] for r in rula]
        assert [r["arm"] for r in o] == [r["arm"] for r in rula]


def test_one_arm_is_the_calibrations_alone(recorded) -> None:  # type: ignore[no-untyped-def]
    path, steps, _ = recorded["one"]
    rula = _rula(path)
    assert rula and all("arm" not in r and "arms" not in r for r in rula)
    assert all(s.both is None and s.frame.arm == "right" for s in steps)
    # --arm right on a right-arm calibration: the same working-arm scores, frame for frame
    _, fixed, _ = recorded["right"]
    assert [f.frame.scores for f in fixed] == [s.frame.scores for s in steps]


@pytest.mark.parametrize("arm", list(LEGACY))
def test_recordings_from_before_replay_exactly(recorded, arm) -> None:  # type: ignore[no-untyped-def]
    """Written before both arms were the default: read as they are, and replayed
    exactly (one arm / the working arm only, as they were scored then)."""
    from ergoglove.recording import replay
    path, _, _ = recorded[arm]
    cfg = Recording(path).require_session()["config"]
    assert "side_by_side" not in cfg and (("arm" in cfg) == (arm == "legacy-auto"))
    rula = _rula(path)
    assert rula and all("arms" not in r for r in rula)
    assert all(("arm" in r) == (arm == "legacy-auto") for r in rula)
    res = replay(path)
    assert res.exact, res.first_mismatches
    assert res.compared[T_RULA] == len(rula)


@pytest.mark.parametrize("arm, working, why", [("right", {"right"}, {"fixed"}),
                                               ("left", {"left"}, {"fixed"}),
                                               ("auto", {"right", "left"}, {"more active"}),
                                               ("both", {"right", "left"}, {"more active"}),
                                               ("default", {"right", "left"},
                                                {"more active"})])
def test_each_choice_end_to_end(recorded, arm, working, why) -> None:  # type: ignore[no-untyped-def]
    from ergoglove.recording import replay
    path, steps, _ = recorded[arm]
    rula = _rula(path)
    assert len(rula) == len(steps) == int(DURATION_S * 30)
    assert {r["arm"] for r in rula} == working
    assert {r["working_reason"] for r in rula} == why
    if arm in ("auto", "both", "default"):
        # no glove: the more active arm (the left) takes over, once, and stays
        names = [r["arm"] for r in rula]
        assert names[-1] == "left"
        assert sum(a != b for a, b in zip(names, names[1:], strict=False)) == 1
    # both arms side by side whatever the working arm
    assert all(set(r["arms"]) == {"right", "left"} for r in rula)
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
    # the calibration's arm alone: the right (hanging) arm, no coronal cause there
    none_path, _, _ = recorded["one"]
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
        assert "working arm" not in text(recorded["one"][2], width)
        # before both arms were the default: the working arm named, one arm shown
        legacy = text(recorded["legacy-auto"][2], width)
        assert "working arm left (more active)" in legacy and "left arm score" in legacy
        assert "both arms" not in legacy and "left *" not in legacy
        for arm in ("default", "both"):
            both = text(recorded[arm][2], width)
            assert "left arm score" in both
            assert "[working, more active]" in both or "both arms" in both
    narrow = text(recorded["default"][2], 80)
    assert re.search(r"right \d-\d \| left \d-\d \[working, more active\]", narrow)
    wide = text(recorded["default"][2], 120)
    assert "both arms" in wide and "left *" in wide and "table A" in wide


def test_report_names_the_working_arm_and_both_arms(recorded, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from ergoglove.report import load_recording
    from ergoglove.report.html import key_numbers, recording_report

    d = load_recording(recorded["legacy-auto"][0])
    assert d.arm_choice == "auto" and not d.both_arms  # written before: one arm shown
    w = d.working_arm_time()
    assert w["left"] > 2 * w["right"] > 0
    assert "left" in key_numbers(d)["working arm (--arm auto)"]
    assert "Both arms, every step" not in recording_report(d, {})
    for arm in ("default", "both"):
        b = load_recording(recorded[arm][0])
        assert set(b.both_arms) == {"right", "left"}
        left, right = b.both_arm_stats("left"), b.both_arm_stats("right")
        assert left["a_mean"] > right["a_mean"]
        html = recording_report(b, {})
        assert "Both arms, every step" in html
    assert "working arm (--arm" not in "".join(key_numbers(load_recording(recorded["one"][0])))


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
    assert cli.main(["replay", str(recorded["legacy-none"][0]), "--arm", "left", "--out",
                     str(out), "-q"]) == 0
    rula = _rula(out)
    assert rula and all("arms" in r for r in rula)
    assert {r["arm"] for r in rula} == {"left"}
    cfg = json.loads(json.dumps(Recording(out).require_session()["config"]))
    assert cfg["arm"] == "left" and cfg["side_by_side"] is True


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
                     "--width", "80"]) == 1
    assert "[working, fixed]" in capsys.readouterr().out
    # no --arm: both arms side by side, the working one found (auto)
    assert cli.main(["monitor", "--port", "loop://", "--skeleton", f"file:{frames}",
                     "--frames", "1", "--interval", "0.3", "--width", "120"]) == 1
    out = capsys.readouterr().out
    assert "both arms" in out and "auto" in out


def test_demo_takes_the_arm_choice(calibrated) -> None:  # type: ignore[no-untyped-def]
    """``ergoglove demo [--arm both]``: the study loop's one Pipeline scores both arms (the
    demo's own run is tests/demo's; here only that the choice reaches the pipeline)."""
    from ergoglove.demo import DemoOptions, build
    from ergoglove.loop import LoopConfig
    from ergoglove.monitor.state import MonitorState

    cal, _ = calibrated
    loop = build(DemoOptions(arm="both"), None, MonitorState(), lambda p: None,
                 lambda s: None)
    loop.start_scoring(cal)
    assert loop.pipeline.arms is not None and loop.pipeline.config.arm == "both"
    # the demo's default: both arms (auto); the study's loop: its working arm alone
    loop = build(DemoOptions(), None, MonitorState(), lambda p: None, lambda s: None)
    loop.start_scoring(cal)
    assert loop.pipeline.arms is not None and loop.pipeline.config.arm == "auto"
    assert LoopConfig().arm is None
    with pytest.raises(ValueError, match="arm must be one of"):
        LoopConfig(arm="middle")
