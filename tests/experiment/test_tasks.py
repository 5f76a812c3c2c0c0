"""Task sets: every cause is provoked by a target of the full set, for the study's
shortest and tallest participant, and the robot's responses bring the worker back."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ergoglove.assistant import assistant as assistant_mod
from ergoglove.assistant.causes import Cause, CauseThresholds, Response, active_causes_scalar
from ergoglove.experiment import StudyConfig, run_session
from ergoglove.sim.study import (
    SessionSpec,
    build_scene,
    full_tasks,
    load_tasks,
    paper_tasks,
    task_set,
)
from ergoglove.sim.truth import true_score

HEIGHTS = ((1.68, "female"), (1.90, "male"))
# The target of the full set that holds each cause in the worker's own posture.
PROVOKER = {1: "pocket", 2: "side", 3: "low", 4: "across", 5: "twist", 6: "bend"}


def _held(height: float, sex: str, target: str, *, reached: bool = True) -> set[int]:
    """The causes the worker's own posture holds at ``target`` (true angles); with
    ``reached`` the reach solver must have got there."""
    cfg = StudyConfig(participants=1, trials=1, tasks=full_tasks(), targets=(target,))
    sc = build_scene(SessionSpec(0, 0, "human_only", 0, height, sex), cfg)  # type: ignore[arg-type]
    sc.show_target(0.0, target)
    ts = true_score(sc.worker.geometry, sc.worker.goal)
    held = active_causes_scalar(ts.upper_arm_flexion, ts.upper_arm_abduction,
                                ts.elbow_flexion, ts.forearm_lateral, ts.wrist_flexion,
                                ts.wrist_deviation, CauseThresholds())
    if reached:
        assert sc.worker.last_reach is not None and sc.worker.last_reach.reached
    return {i + 1 for i, h in enumerate(held) if h}


# ``bend`` is a fixed face: the wrist deviation it needs falls ~7 deg per 5.5 cm of
# stature, so only the study's three shorter participants bend the wrist past 10 deg
# there (docs/experiment.md, "The wrist causes"); the others reach it inside the window.
CASES = [(c, h, s) for c in sorted(PROVOKER)
         for h, s in (((1.68, "female"), (1.79, "female")) if c == 6 else HEIGHTS)]


@pytest.mark.parametrize(("cause", "height", "sex"), CASES)
def test_a_full_set_target_provokes_each_cause_in_human_only(cause: int, height: float,
                                                             sex: str) -> None:
    assert cause in _held(height, sex, PROVOKER[cause])


def test_the_paper_targets_alone_never_provoke_the_side_or_wrist_causes() -> None:
    # Why the other task sets exist: the paper's face only ever holds causes 1 and 3.
    cfg = StudyConfig(participants=1, trials=1)
    for height, sex in HEIGHTS:
        sc = build_scene(SessionSpec(0, 0, "human_only", 0, height, sex), cfg)  # type: ignore[arg-type]
        for name in cfg.targets:
            sc.show_target(0.0, name)
            ts = true_score(sc.worker.geometry, sc.worker.goal)
            held = active_causes_scalar(ts.upper_arm_flexion, ts.upper_arm_abduction,
                                        ts.elbow_flexion, ts.forearm_lateral,
                                        ts.wrist_flexion, ts.wrist_deviation,
                                        CauseThresholds())
            assert not any(held[k] for k in (1, 3, 4, 5)), (height, name, held)


def _session(target: str, mode: str, seed: int = 1):  # noqa: ANN202
    cfg = StudyConfig(participants=1, trials=1, hold_s=3.0, seed=seed, tasks=full_tasks(),
                      targets=(target,), max_adjust_s=20.0)
    return run_session(SessionSpec(0, 0, mode, 0, 1.79, "female"), cfg).targets[0]


@pytest.fixture(scope="module")
def side() -> dict[str, object]:
    return {m: _session("side", m) for m in ("human_only", "robot_assisted")}


def test_the_assisted_run_resolves_the_cause_the_target_provokes(side: dict) -> None:
    # Out to the side (cause 2, with the forearm out too: cause 4). A short session: the
    # other causes' resolution is measured by `ergoglove experiment --task full`.
    ho, ra = side["human_only"], side["robot_assisted"]
    assert {2, 4} <= set(ho.provoked) and not ho.causes  # provoked, never answered
    # answered as 2 or 4 (the default whole-arm response answers both at once)
    assert {2, 4} & set(ra.causes) and set(ra.causes) <= {1, 2, 3, 4}
    assert ra.outcomes and ra.outcomes[-1][1]  # the last response brought it back
    assert ra.mean_score <= 1.2 and ho.mean_score >= 2.5


def test_a_response_with_its_sign_flipped_makes_the_target_worse(
        side: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    right = side["robot_assisted"]
    real = assistant_mod._respond  # either rule (AssistantConfig.response_rule)

    def flipped(c: object, cal: object, cause: Cause, *a: object) -> Response:
        r = real(c, cal, cause, *a)  # type: ignore[arg-type]
        side_causes = (Cause.UPPER_ARM_CORONAL, Cause.LOWER_ARM_TRANSVERSAL)
        if cause in side_causes and r.translation_m is not None:
            tx, ty, tz = r.translation_m
            return Response(translation_m=(-tx, ty, tz))  # further out, not to the midline
        return r

    monkeypatch.setattr(assistant_mod, "_respond", flipped)
    wrong = _session("side", "robot_assisted")
    assert {2, 4} & set(wrong.causes)
    assert wrong.mean_score > right.mean_score + 0.5


def test_task_sets_and_task_files(tmp_path: Path) -> None:
    assert task_set("paper").names == paper_tasks().names == ("1", "2", "3", "4", "5", "6")
    assert set(PROVOKER.values()) <= set(task_set("full").names)
    f = tmp_path / "mine.json"
    f.write_text(json.dumps({"name": "mine", "box_size": [0.30, 0.80, 0.30], "tasks": [
        {"name": "a", "point": [0.15, 0.3, 0.0]},
        {"name": "b", "point": [0.15, 0.0, 0.11], "normal": [1, -0.3, 0], "tool": "exact"}]}))
    ts = task_set(str(f))
    assert ts.names == ("a", "b") and ts.task("b").tool == "exact"
    n = np.array(ts.task("b").normal)
    assert math.isclose(float(n[1]), -0.3)


@pytest.mark.parametrize("text", [
    "not json", "[]", '{"tasks": []}', '{"tasks": [{"name": "a"}]}',
    '{"tasks": [{"name": "a", "point": [0, 0]}]}',
    '{"tasks": [{"name": "a", "point": [0, 0, 0], "normal": [0, 0, 0]}]}',
    '{"tasks": [{"name": "a", "point": [0, 0, 0], "tool": "hammer"}]}',
    '{"tasks": [{"name": "a", "point": [0, 0, 0], "colour": "red"}]}',
    '{"tasks": [{"name": "a", "point": [0, 0, 0]}, {"name": "a", "point": [0, 0, 0]}]}',
    '{"box_size": [0.2, 0.8], "tasks": [{"name": "a", "point": [0, 0, 0]}]}',
])
def test_a_bad_task_file_is_one_clear_error(tmp_path: Path, text: str) -> None:
    f = tmp_path / "bad.json"
    f.write_text(text)
    with pytest.raises(ValueError, match=r"^task file .*bad\.json: ") as e:
        load_tasks(f)
    assert "\n" not in str(e.value)


def test_an_unknown_task_set_is_refused() -> None:
    with pytest.raises(ValueError, match="one of paper, reach, full"):
        task_set("everything")
