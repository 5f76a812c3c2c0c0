"""Forward kinematics, Jacobian and IK of both arms, checked independently."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ergoglove.robot import JOINT_LOWER, JOINT_UPPER, NEUTRAL_POSE, ArmKinematics
from ergoglove.robot.transforms import rotvec_from_matrix

MIRROR_Q = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
M = np.diag([1.0, -1.0, 1.0])

# The URDF joint origins typed in again from method.md, for an independent FK.
URDF_LEFT = [
    ((0.024645, 0.219645, 0.118588), (0.0, 0.0, 0.7854)),  # mount, fixed
    ((0.055695, 0.0, 0.011038), (0.0, 0.0, 0.0)),
    ((0.069, 0.0, 0.27035), (-math.pi / 2, 0.0, 0.0)),
    ((0.102, 0.0, 0.0), (math.pi / 2, 0.0, math.pi / 2)),
    ((0.069, 0.0, 0.26242), (-math.pi / 2, -math.pi / 2, 0.0)),
    ((0.10359, 0.0, 0.0), (math.pi / 2, 0.0, math.pi / 2)),
    ((0.01, 0.0, 0.2707), (-math.pi / 2, -math.pi / 2, 0.0)),
    ((0.115975, 0.0, 0.0), (math.pi / 2, 0.0, math.pi / 2)),
]


def urdf_fk(q: np.ndarray, side: str = "left") -> np.ndarray:
    """FK by composing URDF origins with scipy's extrinsic xyz Euler (= URDF rpy)."""
    t = np.eye(4)
    for i, (xyz, rpy) in enumerate(URDF_LEFT):
        xyz_s, rpy_s = list(xyz), list(rpy)
        if i == 0 and side == "right":
            xyz_s[1], rpy_s[2] = -xyz_s[1], -rpy_s[2]
        step = np.eye(4)
        step[:3, :3] = Rotation.from_euler("xyz", rpy_s).as_matrix()
        step[:3, 3] = xyz_s
        t = t @ step
        if i > 0:
            rz = np.eye(4)
            rz[:3, :3] = Rotation.from_rotvec([0.0, 0.0, q[i - 1]]).as_matrix()
            t = t @ rz
    tail = np.eye(4)
    tail[2, 3] = 0.11355 + 0.025  # hand + gripper base
    return t @ tail


joint_vectors = st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7).map(
    lambda u: JOINT_LOWER + np.array(u) * (JOINT_UPPER - JOINT_LOWER))


@pytest.mark.parametrize("side", ["left", "right"])
def test_fk_at_neutral_matches_independent_urdf_composition(side: str) -> None:
    kin = ArmKinematics(side)
    np.testing.assert_allclose(kin.fk(NEUTRAL_POSE), urdf_fk(NEUTRAL_POSE, side), atol=1e-12)


def test_fk_neutral_known_properties() -> None:
    left, right = ArmKinematics("left").fk(NEUTRAL_POSE), ArmKinematics("right").fk(NEUTRAL_POSE)
    # Neutral has every twist joint at 0: the arms are y-mirror images of each other.
    np.testing.assert_allclose(right[:3, 3], M @ left[:3, 3], atol=1e-12)
    np.testing.assert_allclose(right[:3, :3], M @ left[:3, :3] @ M, atol=1e-12)
    # In front of the robot, out to each side along the 45 deg mount yaw, gripper down.
    assert left[0, 3] > 0.5 and left[1, 3] > 0.5 and right[1, 3] < -0.5
    assert left[2, 2] < -0.95  # gripper z points (almost) straight down
    # The gripper sits 0.13855 m along the w2 axis from the w2 frame.
    frames = ArmKinematics("left").joint_frames(NEUTRAL_POSE)
    w2, grip = frames[6], frames[7]
    np.testing.assert_allclose(grip[:3, 3] - w2[:3, 3], 0.13855 * w2[:3, 2], atol=1e-12)
    # Shoulder (s1) to gripper: less than the sum of the links, more than half of it.
    d = np.linalg.norm(grip[:3, 3] - frames[1][:3, 3])
    assert 0.5 < d < 1.0


@settings(max_examples=30, deadline=None)
@given(joint_vectors)
def test_fk_matches_urdf_composition_and_right_mirrors_left(q: np.ndarray) -> None:
    left, right = ArmKinematics("left"), ArmKinematics("right")
    np.testing.assert_allclose(left.fk(q), urdf_fk(q, "left"), atol=1e-12)
    np.testing.assert_allclose(right.fk(q), urdf_fk(q, "right"), atol=1e-12)
    lf, rf = left.joint_frames(q), right.joint_frames(q * MIRROR_Q)
    flip_x = np.diag([1.0, -1.0, -1.0])  # Rx(pi)
    for i, (a, b) in enumerate(zip(lf, rf, strict=True)):
        np.testing.assert_allclose(b[:3, 3], M @ a[:3, 3], atol=1e-12)
        # Twist joints (s0 e0 w0 w2) and the gripper: frames are exact mirror images.
        # Pitch joints (s1 e1 w1) keep their angle's sign, so their axes are reversed:
        # the mirrored frame is turned by pi about its x axis.
        expected = M @ a[:3, :3] @ M
        if i in (1, 3, 5):
            expected = expected @ flip_x
        np.testing.assert_allclose(b[:3, :3], expected, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(joint_vectors, st.sampled_from(["left", "right"]))
def test_jacobian_matches_finite_differences(q: np.ndarray, side: str) -> None:
    kin = ArmKinematics(side)
    jac = kin.jacobian(q)
    h = 1e-6
    num = np.empty((6, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        tp, tm = kin.fk(q + dq), kin.fk(q - dq)
        num[:3, i] = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
        num[3:, i] = rotvec_from_matrix(tp[:3, :3] @ tm[:3, :3].T) / (2 * h)
    np.testing.assert_allclose(jac, num, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(joint_vectors, st.lists(st.floats(-0.3, 0.3), min_size=7, max_size=7),
       st.sampled_from(["left", "right"]))
def test_forward_of_inverse_returns_the_pose(q: np.ndarray, noise: list[float], side: str) -> None:
    kin = ArmKinematics(side)
    target = kin.fk(q)
    res = kin.ik(target, seed=kin.clamp(q + np.array(noise)))
    assert res.success, res.reason
    got = kin.fk(res.q)
    assert np.linalg.norm(got[:3, 3] - target[:3, 3]) <= 1e-4
    assert np.linalg.norm(rotvec_from_matrix(target[:3, :3] @ got[:3, :3].T)) <= 1e-3
    assert kin.within_limits(res.q, tol=0.0)
    assert res.position_error <= 1e-4 and res.orientation_error <= 1e-3


def test_ik_from_neutral_finds_random_reachable_poses() -> None:
    kin = ArmKinematics("left")
    rng = np.random.default_rng(7)
    ok = 0
    for i in range(60):
        q = rng.uniform(JOINT_LOWER, JOINT_UPPER)
        res = kin.ik(kin.fk(q), rng_seed=i)
        if res.success:
            ok += 1
            assert res.position_error <= 1e-4 and res.orientation_error <= 1e-3
        else:  # a miss must be reported as one, with the honest residual
            assert res.reason and (res.position_error > 1e-4 or res.orientation_error > 1e-3)
    assert ok >= 57  # global IK from one seed is not complete; 95 % is the floor we hold


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1.6, 1.6), min_size=3, max_size=3),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.booleans(),
)
def test_ik_never_exceeds_limits_and_never_claims_false_success(
    p: list[float], rv: list[float], position_only: bool
) -> None:
    kin = ArmKinematics("right")
    target = np.eye(4)
    target[:3, :3] = Rotation.from_rotvec(np.array(rv) * 3.0).as_matrix()
    target[:3, 3] = p
    res = kin.ik(target, position_only=position_only, max_restarts=2)
    assert kin.within_limits(res.q, tol=0.0)
    got = kin.fk(res.q)
    perr = float(np.linalg.norm(got[:3, 3] - target[:3, 3]))
    oerr = float(np.linalg.norm(rotvec_from_matrix(target[:3, :3] @ got[:3, :3].T)))
    assert res.position_error == pytest.approx(perr, abs=1e-12)
    assert res.orientation_error == pytest.approx(oerr, abs=1e-9)
    if res.success:
        assert perr <= 1e-4 and (position_only or oerr <= 1e-3)
    else:
        assert res.reason


def test_position_only_ik() -> None:
    kin = ArmKinematics("left")
    p = kin.fk(np.array([0.3, -0.4, 0.2, 1.2, -0.3, 0.8, 0.1]))[:3, 3]
    res = kin.ik(p)
    assert res.success and res.position_only and res.position_error <= 1e-4


@pytest.mark.parametrize("side", ["left", "right"])
def test_far_pose_reported_unreachable(side: str) -> None:
    kin = ArmKinematics(side)
    target = np.eye(4)
    target[:3, 3] = (3.0, 0.0, 0.5)
    res = kin.ik(target)
    assert not res.success
    assert "beyond reach" in res.reason
    assert res.position_error > 1.5
    assert kin.within_limits(res.q)


def test_just_out_of_reach_iterates_and_fails_honestly() -> None:
    kin = ArmKinematics("left")
    # 1.2 m from the s0 joint: inside the coarse reach bound, outside what the arm spans.
    direction = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    res = kin.ik(kin.s0_origin + 1.2 * direction, max_restarts=3)
    assert not res.success and res.iterations > 0
    assert res.position_error > 1e-3 and res.reason


def test_non_finite_and_non_rotation_targets_fail() -> None:
    kin = ArmKinematics("left")
    bad = kin.fk(NEUTRAL_POSE).copy()
    bad[0, 3] = np.nan
    assert not kin.ik(bad).success
    skew = kin.fk(NEUTRAL_POSE).copy()
    skew[:3, :3] *= 2.0
    res = kin.ik(skew)
    assert not res.success and "rotation" in res.reason
