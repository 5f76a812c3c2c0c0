"""Causes 1-4 at the full task set's arm targets: the assisted run resolves each one's
target for the study's shortest and tallest participant, the last response there
bringing the score back into the window, none refused by the robot's envelope
(docs/experiment.md, "The responses to causes 1-4")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ergoglove.assistant.causes import (
    WINDOW_TO_REFERENCE,
    Cause,
    CauseAngles,
    CauseThresholds,
    forearm_direction,
    forearm_elevation,
    upper_arm_direction,
    window_posture,
    window_response,
)
from ergoglove.experiment import run_session
from ergoglove.robot.safety import SafetyConfig
from ergoglove.sim.study import SessionSpec, StudyConfig, StudyLayout, full_tasks

HEIGHTS = ((1.68, "female"), (1.90, "male"))
# Each arm cause's own target in the full set (tests/experiment/test_tasks.py shows that
# the worker's own posture holds it there, human-only). Visited in this order, pocket
# first: the first target of a session is presented from the working posture too.
PROVOKER = {1: "pocket", 2: "side", 3: "low", 4: "across"}
ORDER = ("pocket", "side", "low", "across")


@pytest.fixture(scope="module")
def assisted() -> dict[float, dict[str, object]]:
    cfg = StudyConfig(participants=1, trials=1, hold_s=6.0, tasks=full_tasks(),
                      targets=ORDER, modes=("robot_assisted",))
    out: dict[float, dict[str, object]] = {}
    for height, sex in HEIGHTS:
        res = run_session(SessionSpec(0, 0, "robot_assisted", 0, height, sex), cfg)  # type: ignore[arg-type]
        out[height] = {tr.target: tr for tr in res.targets}
    return out


@pytest.mark.parametrize("cause", sorted(PROVOKER))
@pytest.mark.parametrize(("height", "sex"), HEIGHTS)
def test_the_assisted_run_resolves_each_arm_cause_at_its_target(
        assisted: dict, cause: int, height: float, sex: str) -> None:
    tr = assisted[height][PROVOKER[cause]]
    assert tr.outcomes, "nothing answered: the target provokes an arm cause"
    assert set(tr.causes) <= {1, 2, 3, 4}
    assert tr.refused == 0, tr.causes
    # resolved: the last response brought the score back into the window (the 1.68 m
    # participant's first answer at `pocket` takes a second, of cause 3, since the
    # full set holds the box with the wrist flipped: the per-response share is the
    # study's restoration figure, docs/experiment.md)
    assert tr.outcomes[-1][1], tr.outcomes
    assert tr.mean_score <= 1.2 and tr.true_mean <= 1.2


def test_one_response_brings_the_forearm_back_across_the_body() -> None:
    # The study's second participant (1.735 m) at `across`: aimed at the narrowed edge
    # (-5 deg) the forearm settled at -11 deg and a second response was needed; aimed at
    # its reference (causes.WINDOW_TO_REFERENCE) the first one restores the window.
    cfg = StudyConfig(participants=1, trials=1, hold_s=6.0, tasks=full_tasks(),
                      targets=("across",), modes=("robot_assisted",))
    tr = run_session(SessionSpec(0, 1, "robot_assisted", 0, 1.735, "male"), cfg).targets[0]
    assert tr.causes and tr.causes[0] == 4
    assert tr.outcomes[0][1], tr.outcomes  # the first response brought it back
    assert tr.refused == 0 and all(back for _, back, _ in tr.outcomes)


def test_the_side_parts_are_presented_inside_the_workspace_with_travel() -> None:
    # The layout gives the side and cross-body responses the robot's room: each part
    # held 0.19 m off-centre, its target where the centred box had it.
    lay, ws = StudyLayout(), SafetyConfig()
    tasks = full_tasks()
    half = tasks.box_size[1] / 2.0
    for name, towards in (("side", -1), ("across", +1)):
        task = tasks.task(name)
        y = float(lay.hold_pose(task)[1, 3])
        assert ws.workspace_min[1] < y - half and y + half < ws.workspace_max[1]
        travel = (y - half - ws.workspace_min[1]) if towards < 0 else \
            (ws.workspace_max[1] - y - half)
        assert travel > 0.35, (name, travel)
        assert y + task.point[1] == pytest.approx(lay.hold_xyz[1] + (0.30 if towards < 0
                                                                     else -0.30))


def _tip(posture: tuple[float, float, float, float], a: float, b: float) -> np.ndarray:
    al_s, al_c, elev, be_t = posture
    return a * upper_arm_direction(al_s, al_c, 1) + b * forearm_direction(elev, be_t, 1)


def test_only_the_answered_lower_arm_angle_goes_to_its_reference() -> None:
    # Abducted, forearm out and elbow open at once (the side target's posture): answering
    # the forearm (4) brings it to 0 deg, the elbow to the narrowed edge (65 deg);
    # answering the abduction (2) keeps every angle at the narrowed edge.
    a, b, w = 0.31, 0.26, CauseThresholds()
    ca = CauseAngles(12.0, 14.0, 50.0, 25.0, 0.0, 0.0)  # type: ignore[arg-type]
    now = _tip((12.0, 14.0, forearm_elevation(12.0, 14.0, 50.0, 25.0), 25.0), a, b)
    edge = window_posture(None, ca, w, 5.0)
    ref = window_posture(Cause.LOWER_ARM_TRANSVERSAL, ca, w, 5.0)
    assert ref[3] == 0.0 and abs(edge[3]) == pytest.approx(5.0)
    assert Cause.LOWER_ARM_TRANSVERSAL in WINDOW_TO_REFERENCE
    assert Cause.UPPER_ARM_CORONAL not in WINDOW_TO_REFERENCE
    for cause, aim in ((Cause.UPPER_ARM_CORONAL, edge), (Cause.LOWER_ARM_TRANSVERSAL, ref)):
        r = window_response(cause, ca, upper_arm_length=a, lower_arm_length=b,
                            hand_tool_length=0.39, s=1, window=w, margin_deg=5.0)
        assert np.asarray(r.translation_m) == pytest.approx(_tip(aim, a, b) - now, abs=1e-9)
        u = upper_arm_direction(aim[0], aim[1], 1)
        f = forearm_direction(aim[2], aim[3], 1)
        assert math.degrees(math.acos(float(u @ f))) == pytest.approx(65.0, abs=1e-6)


def test_a_session_on_one_box_keeps_each_target_where_its_part_puts_it() -> None:
    # The demo does not present each part: on its one centred box the side and
    # cross-body targets are where their own parts present them (0.30 m beside the
    # shoulder's line), not 0.19 m nearer the middle.
    lay, full = StudyLayout(), full_tasks()
    one = full.centred()
    assert not one.present_each and full.present_each
    for name in full.names:
        presented = lay.hold_pose(full.task(name))[:3, 3] + full.task(name).point
        assert lay.hold_pose(one.task(name))[:3, 3] + one.task(name).point == \
            pytest.approx(presented, abs=1e-12)
    assert one.task("side").point[1] == pytest.approx(0.30)
