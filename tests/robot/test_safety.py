"""Safety: bounded size and speed, workspace, staleness, NaN, stop. Nothing silent."""

from __future__ import annotations

import math

import numpy as np
import pytest
from robot_sim_helpers import run_until_done

from ergoglove.robot import (
    BaxterConfig,
    BaxterRobot,
    IssueCode,
    MoveState,
    SafetyConfig,
    check_command,
)


def assert_holds(robot: BaxterRobot, steps: int = 20) -> None:
    q = robot.limb.q
    for _ in range(steps):
        robot.step(0.01)
    np.testing.assert_array_equal(robot.limb.q, q)


def test_oversize_translation_is_clamped_and_reported(robot: BaxterRobot) -> None:
    before = robot.workpiece_pose()
    res = robot.move_workpiece([0.0, 0.0, -0.6], stamp=robot.now())
    assert res.accepted and res.clamped and res.has(IssueCode.TRANSLATION_CLAMPED)
    np.testing.assert_allclose(res.translation_body, [0.0, 0.0, -0.15], atol=1e-12)
    np.testing.assert_allclose(res.requested_translation_body, [0.0, 0.0, -0.6])
    run_until_done(robot)
    d = robot.workpiece_pose().T_body_box[:3, 3] - before.T_body_box[:3, 3]
    np.testing.assert_allclose(d, [0.0, 0.0, -0.15], atol=3e-4)


def test_oversize_rotation_is_clamped(robot: BaxterRobot) -> None:
    res = robot.move_workpiece(np.zeros(3), [0.0, 0.0, math.radians(50)], stamp=robot.now())
    assert res.has(IssueCode.ROTATION_CLAMPED)
    assert np.linalg.norm(res.verdict.rotation_body) == pytest.approx(math.radians(30))


def test_workspace_clamp() -> None:
    safety = SafetyConfig(workspace_min=(0.30, -0.45, -0.10))
    robot = BaxterRobot(BaxterConfig(safety=safety))
    before = robot.workpiece_pose()
    low = robot.workpiece.points(before.T_base_gripper)[:, 2].min()
    res = robot.move_workpiece([0.0, 0.05, -0.12], stamp=robot.now())
    assert res.accepted and res.has(IssueCode.WORKSPACE_CLAMPED), res.reasons
    # z shortened to what the box allows, y untouched
    np.testing.assert_allclose(res.translation_body, [0.0, 0.05, -0.10 - low], atol=1e-9)
    run_until_done(robot)
    pts = robot.workpiece.points(robot.workpiece_pose().T_base_gripper)
    assert pts[:, 2].min() >= -0.10 - 3e-4


def test_rotation_out_of_the_workspace_is_refused() -> None:
    robot = BaxterRobot(BaxterConfig(safety=SafetyConfig(workspace_max=(1.01, 0.75, 0.65))))
    res = robot.move_workpiece(np.zeros(3), [0.0, 0.0, 0.4], stamp=robot.now())
    assert not res.accepted and res.has(IssueCode.OUTSIDE_WORKSPACE)
    assert robot.state == MoveState.REFUSED
    assert_holds(robot)


def test_stale_command_is_refused_and_robot_holds(robot: BaxterRobot) -> None:
    for _ in range(100):
        robot.step(0.01)
    res = robot.move_workpiece([0.0, 0.05, 0.0], stamp=robot.now() - 0.8)
    assert not res.accepted and res.has(IssueCode.STALE)
    assert res.data_age_s == pytest.approx(0.8)
    np.testing.assert_array_equal(res.translation_body, np.zeros(3))
    assert not robot.is_moving()
    assert_holds(robot)


def test_future_stamp_is_refused(robot: BaxterRobot) -> None:
    res = robot.move_workpiece([0.0, 0.05, 0.0], stamp=robot.now() + 1.0)
    assert not res.accepted and res.has(IssueCode.FUTURE_STAMP)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"translation_body": [np.nan, 0.0, 0.0]},
        {"translation_body": [0.0, np.inf, 0.0]},
        {"translation_body": [0.0, 0.0, 0.0], "rotation_body": [0.0, np.nan, 0.0]},
        {"translation_body": [0.0, 0.0, 0.0], "rotation_body": np.full((3, 3), np.nan)},
        {"translation_body": [0.0, 0.0, 0.01], "pivot_body": [0.0, 0.0, np.nan]},
        {"translation_body": [0.0, 0.0, 0.01], "stamp": math.nan},
    ],
)
def test_nan_anywhere_is_refused(robot: BaxterRobot, kwargs: dict[str, object]) -> None:
    args = {"stamp": robot.now(), **kwargs}
    res = robot.move_workpiece(**args)  # type: ignore[arg-type]
    assert not res.accepted and res.has(IssueCode.NON_FINITE), res.reasons
    assert res.reasons and "non_finite" in res.reasons[0]
    assert_holds(robot)


@pytest.mark.parametrize(
    ("t", "r", "code"),
    [
        ([0.0, 0.0, 0.0, 0.0], None, IssueCode.BAD_SHAPE),
        ([1.5, 0.0, 0.0], None, IssueCode.IMPLAUSIBLE_TRANSLATION),
        ([0.0, 0.0, 0.0], [0.0, 0.0, 2.5], IssueCode.IMPLAUSIBLE_ROTATION),
        ([0.0, 0.0, 0.0], np.diag([1.0, 1.0, -1.0]), IssueCode.NOT_A_ROTATION),
    ],
)
def test_implausible_or_malformed_commands_are_refused(
    robot: BaxterRobot, t: list[float], r: object, code: IssueCode
) -> None:
    res = robot.move_workpiece(t, r, stamp=robot.now())  # type: ignore[arg-type]
    assert not res.accepted and res.has(code), res.reasons


def test_refused_command_during_a_move_stops_it(robot: BaxterRobot) -> None:
    robot.move_workpiece([0.0, 0.0, -0.1], stamp=robot.now())
    robot.step(0.2)
    res = robot.move_workpiece([np.nan, 0.0, 0.0], stamp=robot.now())
    assert not res.accepted and robot.state == MoveState.STOPPED
    assert_holds(robot)


def test_stop_halts_immediately(robot: BaxterRobot) -> None:
    robot.move_workpiece([0.0, 0.1, 0.0], stamp=robot.now())
    for _ in range(20):
        robot.step(0.01)
    assert robot.is_moving() and np.any(robot.limb.qd)
    robot.stop()
    assert robot.state == MoveState.STOPPED and robot.move_done()
    q = robot.limb.q
    robot.step(0.01)  # the very next step: zero velocity
    np.testing.assert_array_equal(robot.limb.q, q)
    assert not np.any(robot.limb.qd)
    assert_holds(robot)
    # not a latch: a fresh command is judged as usual
    assert robot.move_workpiece([0.0, 0.02, 0.0], stamp=robot.now()).accepted


def test_unreachable_path_is_truncated_or_refused_never_silent() -> None:
    # a workspace bigger than the arm's reach, so only reachability can stop the move
    safety = SafetyConfig(workspace_min=(-3.0, -3.0, -3.0), workspace_max=(3.0, 3.0, 3.0),
                          max_translation_m=0.9)
    robot = BaxterRobot(BaxterConfig(safety=safety))
    start = robot.workpiece_pose()
    res = robot.move_workpiece([0.0, 0.9, 0.0], stamp=robot.now())  # away from the worker
    assert res.accepted and res.has(IssueCode.PATH_TRUNCATED), res.reasons
    assert 0.0 < res.fraction < 1.0
    run_until_done(robot)
    moved = robot.workpiece_pose().T_body_box[:3, 3] - start.T_body_box[:3, 3]
    np.testing.assert_allclose(moved, res.translation_body, atol=3e-4)
    again = robot.move_workpiece([0.0, 0.2, 0.0], stamp=robot.now())
    assert not again.accepted and again.has(IssueCode.UNREACHABLE), again.reasons


def test_check_command_alone_is_robot_independent() -> None:
    cfg = SafetyConfig()
    v = check_command([0.0, 0.3, 0.0], None, None, stamp=10.0, now=10.1, config=cfg)
    assert v.accepted and v.has(IssueCode.TRANSLATION_CLAMPED)
    assert v.data_age_s == pytest.approx(0.1)
    assert not check_command([0, 0, 0], None, None, stamp=9.0, now=10.0, config=cfg).accepted


def test_config_is_validated() -> None:
    with pytest.raises(ValueError):
        SafetyConfig(max_translation_m=-0.1)
    with pytest.raises(ValueError):
        SafetyConfig(workspace_min=(1.0, 0.0, 0.0), workspace_max=(0.5, 1.0, 1.0))
    with pytest.raises(ValueError):
        SafetyConfig(max_translation_m=2.0)  # above the implausible bound
