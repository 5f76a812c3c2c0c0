"""The planner on its own: any arm with FK/IK, no robot object."""

from __future__ import annotations

import math

import numpy as np

from ergoglove.robot import (
    ArmKinematics,
    BaxterConfig,
    BaxterRobot,
    IssueCode,
    SafetyConfig,
    plan_workpiece_move,
    study_box,
)
from ergoglove.robot.transforms import make_transform, matrix_from_rotvec


def _right_arm_start() -> tuple[ArmKinematics, np.ndarray]:
    hold = np.array(BaxterConfig().hold_pose)
    hold[1, 3] = -0.15  # mirror of the default hold pose, for the right arm
    robot = BaxterRobot(BaxterConfig(holding_arm="right", hold_pose=hold))
    return robot.limb.kinematics, robot.limb.q


def test_plan_reaches_the_goal_with_increasing_times() -> None:
    kin, q0 = _right_arm_start()
    t0 = kin.fk(q0)
    box = study_box(t0)
    cfg = SafetyConfig()
    t, rv = np.array([-0.05, 0.0, -0.05]), np.array([0.0, 0.0, 0.2])
    pivot = box.box_pose(t0)[:3, 3]
    plan = plan_workpiece_move(kin, q0, box, cfg, t, rv, pivot)
    assert not plan.refused and plan.fraction == 1.0, plan.issues
    traj = plan.trajectory
    assert traj is not None and np.all(np.diff(traj.times) > 0)
    r = matrix_from_rotvec(rv)
    goal = make_transform(r, pivot + t - r @ pivot) @ t0
    np.testing.assert_allclose(kin.fk(traj.q[-1])[:3, 3], goal[:3, 3], atol=2e-4)
    # timed: no slower than the point speed allows, on the true path
    assert traj.duration >= 0.07 / cfg.max_linear_speed_mps
    assert traj.peak_speed_ratio(kin.velocity_limits) <= cfg.joint_speed_ratio


def test_plan_refuses_what_leaves_the_workspace_and_bounds_far_pivots() -> None:
    kin, q0 = _right_arm_start()
    t0 = kin.fk(q0)
    box = study_box(t0)
    tight = SafetyConfig(workspace_max=(1.01, 0.75, 0.65))
    out = plan_workpiece_move(kin, q0, box, tight, np.zeros(3), np.array([0.0, 0.0, 0.4]),
                              box.box_pose(t0)[:3, 3])
    assert out.refused and out.issues[-1].code == IssueCode.OUTSIDE_WORKSPACE
    far = box.box_pose(t0)[:3, 3] + np.array([0.0, 0.0, 2.0])
    plan = plan_workpiece_move(kin, q0, box, SafetyConfig(), np.zeros(3),
                               np.array([0.0, math.radians(5.0), 0.0]), far)
    assert any(i.code == IssueCode.DISPLACEMENT_CLAMPED for i in plan.issues)
    assert np.linalg.norm(plan.rotvec_base) < math.radians(5.0)
