"""Causes 1-4 at the full task set's arm targets: the assisted run resolves each one's
target for the study's shortest and tallest participant, every accepted response there
bringing the score back into the window before another is needed, none refused by the
robot's envelope (docs/experiment.md, "The responses to causes 1-4")."""

from __future__ import annotations

import pytest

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
    cfg = StudyConfig(participants=1, trials=1, hold_s=3.0, tasks=full_tasks(),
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
    assert all(back for _, back, _ in tr.outcomes), tr.outcomes
    assert tr.mean_score <= 1.2 and tr.true_mean <= 1.2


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
