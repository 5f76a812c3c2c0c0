"""BaxterRobot through RobotInterface: body-frame commands become the right base motion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from robot_sim_helpers import run_until_done

from ergoglove.robot import (
    BaxterConfig,
    BaxterRobot,
    MoveState,
    RobotInterface,
    body_to_base,
)
from ergoglove.robot.transforms import matrix_from_rotvec, rotvec_from_matrix


def test_interface_is_abstract_and_baxter_implements_it(robot: BaxterRobot) -> None:
    with pytest.raises(TypeError):
        RobotInterface(np.eye(4), robot.safety)  # type: ignore[abstract]
    assert isinstance(robot, RobotInterface)
    assert robot.state == MoveState.IDLE and robot.move_done() and not robot.is_moving()


def test_body_translation_becomes_base_motion_through_default_transform(
    robot: BaxterRobot,
) -> None:
    before = robot.workpiece_pose()
    # towards the person and down, in the body frame
    res = robot.move_workpiece([0.0, -0.08, -0.05], stamp=robot.now())
    assert res.accepted and not res.issues and res.fraction == 1.0
    assert robot.is_moving() and not robot.move_done()
    run_until_done(robot)
    after = robot.workpiece_pose()
    assert robot.state == MoveState.DONE and robot.move_done()
    # default: worker faces the robot, body y = base -x, body z = base z
    d_base = after.T_base_box[:3, 3] - before.T_base_box[:3, 3]
    np.testing.assert_allclose(d_base, [0.08, 0.0, -0.05], atol=3e-4)
    d_body = after.T_body_box[:3, 3] - before.T_body_box[:3, 3]
    np.testing.assert_allclose(d_body, [0.0, -0.08, -0.05], atol=3e-4)
    # pure translation: orientation unchanged; every target moved the same
    np.testing.assert_allclose(after.T_base_box[:3, :3], before.T_base_box[:3, :3], atol=1e-3)
    for name, t in after.targets_body.items():
        np.testing.assert_allclose(t.point - before.targets_body[name].point,
                                   [0.0, -0.08, -0.05], atol=3e-4)
    # the idle arm never moved
    np.testing.assert_array_equal(robot.idle_limb.q, robot.baxter.limb("right").q)


def test_configured_transform_is_used() -> None:
    # a worker standing beside the robot, facing along base +y: body y = base +y
    t = body_to_base(0.0, (0.9, 0.6, 0.4))
    robot = BaxterRobot(BaxterConfig(T_base_body=t))
    before = robot.workpiece_pose()
    robot.move_workpiece([0.05, 0.0, 0.03], stamp=robot.now())
    run_until_done(robot)
    d = robot.workpiece_pose().T_base_box[:3, 3] - before.T_base_box[:3, 3]
    np.testing.assert_allclose(d, [0.05, 0.0, 0.03], atol=3e-4)


def test_rotation_about_a_target_keeps_the_target_in_place(robot: BaxterRobot) -> None:
    before = robot.workpiece_pose()
    pivot = before.targets_body["4"].point
    rv = np.array([0.0, 0.0, math.radians(-15.0)])  # about the body's vertical axis
    res = robot.move_workpiece(np.zeros(3), rv, pivot_body=pivot, stamp=robot.now())
    assert res.accepted and res.fraction == 1.0, res.reasons
    run_until_done(robot)
    after = robot.workpiece_pose()
    np.testing.assert_allclose(after.targets_body["4"].point, pivot, atol=3e-4)
    rel = after.T_body_box[:3, :3] @ before.T_body_box[:3, :3].T
    np.testing.assert_allclose(rotvec_from_matrix(rel), rv, atol=2e-3)


def test_rotation_as_matrix_is_accepted(robot: BaxterRobot) -> None:
    r = matrix_from_rotvec([0.0, 0.0, 0.1])
    res = robot.move_workpiece(np.zeros(3), r, stamp=robot.now())
    assert res.accepted
    np.testing.assert_allclose(res.rotation_body, [0.0, 0.0, 0.1], atol=1e-12)


def test_speed_is_bounded_during_a_move(robot: BaxterRobot) -> None:
    cfg = robot.safety
    robot.move_workpiece([0.05, 0.1, 0.05], [0.0, 0.0, 0.2], stamp=robot.now())
    dt = 0.01
    prev = robot.workpiece.points(robot.limb.endpoint_pose().transform)
    q_prev = robot.limb.q
    vmax = robot.limb.kinematics.velocity_limits * cfg.joint_speed_ratio
    while robot.is_moving():
        robot.step(dt)
        pts = robot.workpiece.points(robot.limb.endpoint_pose().transform)
        # every point of the workpiece, not only the gripper
        assert np.max(np.linalg.norm(pts - prev, axis=1)) / dt <= cfg.max_linear_speed_mps * 1.05
        assert np.all(np.abs(robot.limb.q - q_prev) <= vmax * dt * (1 + 1e-9))
        prev, q_prev = pts, robot.limb.q


def test_new_command_preempts_and_starts_from_where_the_box_is(robot: BaxterRobot) -> None:
    robot.move_workpiece([0.0, 0.0, -0.1], stamp=robot.now())
    for _ in range(30):
        robot.keepalive(robot.now())
        robot.step(0.01)
    mid = robot.workpiece_pose()
    res = robot.move_workpiece([0.05, 0.0, 0.0], stamp=robot.now())
    assert res.has("preempted")
    run_until_done(robot)
    d = robot.workpiece_pose().T_body_box[:3, 3] - mid.T_body_box[:3, 3]
    np.testing.assert_allclose(d, [0.05, 0.0, 0.0], atol=3e-4)


def test_screen_follows_the_displayed_score(robot: BaxterRobot) -> None:
    robot.display_score(None)
    grey = robot.screen_image()
    robot.display_score(1)
    green = robot.screen_image()
    assert green.shape == (600, 1024, 3)
    assert not np.array_equal(grey[5, 5], green[5, 5])
    assert robot.screen_image() is green  # cached until the score changes
