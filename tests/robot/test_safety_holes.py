"""Each safety hole of issue 17, reproduced: these fail on the code before the fix."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from robot_sim_helpers import run_until_done

from ergoglove.robot import BaxterConfig, BaxterRobot, IssueCode, MoveState, SafetyConfig
from ergoglove.robot.planner import JointTrajectory
from ergoglove.robot.safety import COLLABORATIVE_SPEED_MPS


def _points(robot: BaxterRobot) -> np.ndarray:
    return robot.workpiece.points(robot.limb.endpoint_pose().transform)


def _links(robot: BaxterRobot) -> np.ndarray:
    return np.array([f[:3, 3] for f in robot.limb.kinematics.joint_frames(robot.limb.q)])


@pytest.mark.parametrize("bad", [math.nan, -0.01, 0.0, math.inf, "0.01", True, None])
def test_bad_dt_changes_nothing(bad: object) -> None:
    good, probed = BaxterRobot(), BaxterRobot()
    for r in (good, probed):
        r.move_workpiece([0.0, 0.0, -0.1], stamp=r.now())
        for _ in range(10):
            r.keepalive(r.now())
            r.step(0.01)
    with pytest.raises(ValueError):
        probed.step(bad)  # type: ignore[arg-type]
    assert probed.now() == good.now()
    np.testing.assert_array_equal(probed.limb.target, good.limb.target)
    # afterwards both move identically and finish (no NaN clock "moving" for ever)
    for r in (good, probed):
        run_until_done(r)
    np.testing.assert_array_equal(probed.limb.q, good.limb.q)
    assert probed.state == MoveState.DONE


def test_trajectory_never_extrapolates() -> None:
    q = np.array([np.zeros(7), np.full(7, 0.1), np.full(7, 0.3)])
    traj = JointTrajectory(np.array([0.0, 1.0, 2.0]), q)
    np.testing.assert_array_equal(traj.sample(-5.0), q[0])
    np.testing.assert_array_equal(traj.sample(7.0), q[-1])
    np.testing.assert_allclose(traj.sample(1.5), np.full(7, 0.2))
    with pytest.raises(ValueError):
        traj.sample(math.nan)


def test_far_pivot_cannot_move_points_past_the_per_command_bound() -> None:
    robot = BaxterRobot()
    pts0 = _points(robot)
    pivot = robot.workpiece_pose().T_body_box[:3, 3] + np.array([0.0, 0.0, 2.0])
    res = robot.move_workpiece(np.zeros(3), [0.0, math.radians(5.0), 0.0], pivot_body=pivot,
                               stamp=robot.now())
    assert res.accepted and res.has(IssueCode.DISPLACEMENT_CLAMPED), res.reasons
    worst = 0.0
    while robot.is_moving():
        robot.keepalive(robot.now())
        robot.step(0.01)
        worst = max(worst, float(np.max(np.linalg.norm(_points(robot) - pts0, axis=1))))
    assert 0.10 < worst <= robot.safety.max_translation_m + 1e-3


@pytest.mark.parametrize("field", ["max_linear_speed_mps", "max_link_speed_mps"])
def test_speeds_above_collaborative_are_refused_by_configuration(field: str) -> None:
    with pytest.raises(ValueError, match="collaborative"):
        SafetyConfig(**{field: 0.26})
    SafetyConfig(**{field: COLLABORATIVE_SPEED_MPS})


def test_fenced_cell_override_is_explicit_loud_and_still_bounded(
    caplog: pytest.LogCaptureFixture,
) -> None:
    with caplog.at_level(logging.WARNING):
        SafetyConfig(max_linear_speed_mps=0.5, fenced_cell=True)
    assert any("FENCED CELL" in r.getMessage() and r.levelno == logging.WARNING
               for r in caplog.records)
    with pytest.raises(ValueError):
        SafetyConfig(max_linear_speed_mps=1.5, fenced_cell=True)
    with pytest.raises(ValueError):
        SafetyConfig(fenced_cell="yes")  # type: ignore[arg-type]


def _max_speeds(robot: BaxterRobot, dt: float = 0.01) -> tuple[float, float]:
    """(fastest workpiece point, fastest arm link) over the move, m/s per step."""
    pts, links = _points(robot), _links(robot)
    vp = vl = 0.0
    while robot.is_moving():
        robot.keepalive(robot.now())
        robot.step(dt)
        p, lk = _points(robot), _links(robot)
        vp = max(vp, float(np.max(np.linalg.norm(p - pts, axis=1))) / dt)
        vl = max(vl, float(np.max(np.linalg.norm(lk - links, axis=1))) / dt)
        pts, links = p, lk
    return vp, vl


def test_arm_links_are_bounded_in_cartesian_speed() -> None:
    # Full joint speed ratio: only the Cartesian bounds hold the arm back.
    cfg = SafetyConfig(joint_speed_ratio=1.0, max_linear_speed_mps=0.25,
                       max_angular_speed_radps=math.radians(60), max_link_speed_mps=0.12)
    robot = BaxterRobot(BaxterConfig(safety=cfg))
    robot.move_workpiece([0.0, -0.1, -0.1], [0.0, 0.0, 0.4], stamp=robot.now())
    _, vl = _max_speeds(robot)
    assert 0.08 < vl <= cfg.max_link_speed_mps


@pytest.mark.parametrize(("t", "r"), [
    ([0.0, -0.15, 0.0], None),
    ([0.0, 0.0, -0.15], [0.0, 0.0, 0.3]),
    ([0.0, 0.0, 0.0], [0.4, 0.0, 0.0]),
    ([0.1, -0.05, 0.05], [0.0, 0.3, 0.2]),
])
def test_points_never_exceed_the_configured_speed(t: list[float], r: list[float] | None) -> None:
    robot = BaxterRobot()
    res = robot.move_workpiece(t, r, stamp=robot.now())
    assert res.accepted, res.reasons
    vp, vl = _max_speeds(robot)
    assert vp <= robot.safety.max_linear_speed_mps  # no tolerance: the true path is timed
    assert vl <= robot.safety.max_link_speed_mps


@pytest.mark.parametrize("bad", [["0.1", "0", "0"], [b"1", 0, 0], [True, False, False],
                                 [None, 0, 0], {"x": 1}])
def test_string_and_other_non_numeric_vectors_are_refused(bad: object) -> None:
    robot = BaxterRobot()
    for kwargs in ({"translation_body": bad}, {"translation_body": [0, 0, 0.01],
                                               "rotation_body": bad},
                   {"translation_body": [0, 0, 0.01], "pivot_body": bad}):
        res = robot.move_workpiece(**kwargs, stamp=robot.now())  # type: ignore[arg-type]
        assert not res.accepted and res.has(IssueCode.NOT_NUMERIC), res.reasons
        assert not robot.is_moving()


def test_numpy_float32_is_accepted_and_bool_or_string_stamps_are_refused() -> None:
    robot = BaxterRobot()
    res = robot.move_workpiece(np.array([0.0, 0.0, -0.02], np.float32), stamp=np.float32(0.0))
    assert res.accepted, res.reasons
    for stamp in (True, "0.0", None):
        res = robot.move_workpiece([0.0, 0.0, -0.02], stamp=stamp)  # type: ignore[arg-type]
        assert not res.accepted and res.has(IssueCode.NOT_NUMERIC)


def test_watchdog_stops_a_move_when_data_stops_and_reports_it() -> None:
    robot = BaxterRobot()
    robot.move_workpiece([0.0, 0.0, -0.15], stamp=robot.now())
    t_stamp = robot.now()
    while robot.is_moving():
        robot.step(0.01)  # no keepalive: the pipeline went silent
        assert robot.now() - t_stamp <= robot.safety.watchdog_s + 0.02
    assert robot.state == MoveState.STOPPED
    assert [f.code for f in robot.faults] == [IssueCode.WATCHDOG]
    q = robot.limb.q
    for _ in range(20):
        robot.step(0.01)
    np.testing.assert_array_equal(robot.limb.q, q)  # a controlled stop: it holds


def test_watchdog_stays_quiet_while_data_is_fresh() -> None:
    robot = BaxterRobot()
    robot.move_workpiece([0.0, 0.0, -0.15], stamp=robot.now())
    run_until_done(robot)
    assert robot.state == MoveState.DONE and robot.faults == ()
