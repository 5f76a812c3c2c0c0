"""The workpiece is rigid in the gripper frame."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ergoglove.robot import DEFAULT_HOLD_POSE, JOINT_LOWER, JOINT_UPPER, ArmKinematics, study_box
from ergoglove.robot.transforms import invert


def test_study_box_layout_at_the_hold_pose() -> None:
    box = study_box(DEFAULT_HOLD_POSE)
    targets = box.targets_in(DEFAULT_HOLD_POSE)
    assert sorted(targets, key=int) == ["1", "2", "3", "4", "5", "6"]
    centre = box.box_pose(DEFAULT_HOLD_POSE)[:3, 3]
    for name, t in targets.items():
        odd = int(name) % 2 == 1
        # odd on the lower side, even on the upper side, normals outwards
        np.testing.assert_allclose(t.normal, [0, 0, -1] if odd else [0, 0, 1], atol=1e-12)
        assert (t.point[2] < centre[2]) == odd
    # the box reaches out from the gripper towards +x
    corners = box.corners(DEFAULT_HOLD_POSE)
    assert corners[:, 0].min() == np.float64(DEFAULT_HOLD_POSE[0, 3])


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7))
def test_targets_follow_the_gripper_rigidly(u: list[float]) -> None:
    kin = ArmKinematics("left")
    box = study_box(DEFAULT_HOLD_POSE)
    t = kin.fk(JOINT_LOWER + np.array(u) * (JOINT_UPPER - JOINT_LOWER))
    world = box.targets_in(t)
    ref = box.targets_in(DEFAULT_HOLD_POSE)
    for name, target in world.items():
        # back in the gripper frame, every target is where it was stored
        local = invert(t) @ np.append(target.point, 1.0)
        np.testing.assert_allclose(local[:3], box.targets[name].point, atol=1e-12)
        np.testing.assert_allclose(t[:3, :3].T @ target.normal, box.targets[name].normal,
                                   atol=1e-12)
    # distances between targets and corners are preserved (rigid)
    pts, pts_ref = box.points(t), box.points(DEFAULT_HOLD_POSE)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    d_ref = np.linalg.norm(pts_ref[:, None] - pts_ref[None], axis=2)
    np.testing.assert_allclose(d, d_ref, atol=1e-12)
    assert set(world) == set(ref)
