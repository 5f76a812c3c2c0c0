"""The simulated Limb: speed-bounded steps, threshold-ended moves, timeouts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ergoglove.robot import (
    JOINT_LOWER,
    JOINT_UPPER,
    JOINT_VELOCITY_LIMITS,
    NEUTRAL_POSE,
    Baxter,
    Limb,
)


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7),
    st.floats(0.05, 1.0),
    st.floats(0.001, 0.05),
)
def test_each_step_respects_every_joint_velocity_limit(
    u: list[float], ratio: float, dt: float
) -> None:
    limb = Limb("left")
    target = JOINT_LOWER + np.array(u) * (JOINT_UPPER - JOINT_LOWER)
    bound = ratio * JOINT_VELOCITY_LIMITS * dt * (1 + 1e-12) + 1e-15
    for _ in range(50):
        # re-sent every step, as on the robot (the joint controller's dead-man)
        limb.set_joint_positions(limb.kinematics.as_dict(target), speed_ratio=ratio)
        before = limb.q
        limb.step(dt)
        assert np.all(np.abs(limb.q - before) <= bound)
        assert np.all(np.abs(limb.qd) <= ratio * JOINT_VELOCITY_LIMITS * (1 + 1e-9))
        assert limb.kinematics.within_limits(limb.q, tol=0.0)


def test_move_ends_within_threshold() -> None:
    limb = Limb("right")
    goal = {"right_s0": -0.4, "right_e1": 1.4, "right_w1": 0.3}
    res = limb.move_to_joint_positions(goal, timeout=15.0, threshold=0.005)
    assert res.reached and not res.timed_out
    assert res.max_error_rad <= 0.005
    for name, value in goal.items():
        assert abs(limb.joint_angle(name) - value) <= 0.005
    # the joints not named kept their values
    assert limb.joint_angle("right_e0") == pytest.approx(NEUTRAL_POSE[2])
    # slowest joint: e1 travels 0.65 rad at 0.3 * 1.5 rad/s
    assert res.elapsed_s == pytest.approx(0.65 / 0.45, abs=0.05)


def test_timeout_is_reported_and_the_arm_holds() -> None:
    limb = Limb("left")
    res = limb.move_to_joint_positions({"left_s0": 1.5}, timeout=0.5, speed_ratio=0.2)
    assert res.timed_out and not res.reached
    assert res.worst_joint == "left_s0"
    assert res.elapsed_s == pytest.approx(0.5, abs=1e-9)
    assert res.max_error_rad == pytest.approx(1.5 - 0.5 * 0.2 * 1.5, abs=1e-6)
    held = limb.q
    limb.step(0.1)
    np.testing.assert_array_equal(limb.q, held)


def test_endpoint_pose_is_fk_and_quaternion_is_unit() -> None:
    limb = Limb("left")
    pose = limb.endpoint_pose()
    t = limb.kinematics.fk(NEUTRAL_POSE)
    np.testing.assert_allclose(pose.transform, t)
    np.testing.assert_allclose(limb.endpoint_transform(), t)
    # baxter_interface's containers: pose['position'].x, pose['orientation'].w
    assert set(pose) == {"position", "orientation"}
    assert (pose["position"].x, pose["position"].y, pose["position"].z) == tuple(t[:3, 3])
    assert pose["orientation"]._fields == ("x", "y", "z", "w")
    assert np.linalg.norm(pose["orientation"]) == pytest.approx(1.0)


def test_bad_commands_raise() -> None:
    limb = Limb("left")
    with pytest.raises(ValueError, match="unknown"):
        limb.set_joint_positions({"right_s0": 0.0})
    with pytest.raises(ValueError, match="limits"):
        limb.set_joint_positions({"left_s0": 2.0})
    with pytest.raises(ValueError):
        limb.set_joint_positions({"left_s0": float("nan")})
    with pytest.raises(ValueError):
        limb.set_joint_position_speed(float("nan"))
    with pytest.raises(ValueError):
        limb.step(0.0)


def test_stop_holds_at_once() -> None:
    limb = Limb("left")
    limb.set_joint_positions({"left_s0": 1.0}, speed_ratio=1.0)
    limb.step(0.05)
    assert limb.is_moving()
    limb.stop()
    held = limb.q
    limb.step(0.05)
    np.testing.assert_array_equal(limb.q, held)
    assert not np.any(limb.qd)


def test_idle_arm_does_not_move() -> None:
    baxter = Baxter()
    for _ in range(100):
        baxter.left.set_joint_positions({"left_s0": 0.8})
        baxter.step(0.01)
    np.testing.assert_array_equal(baxter.right.q, NEUTRAL_POSE)
    assert baxter.left.joint_angle("left_s0") > 0.4
    assert baxter.time == pytest.approx(1.0) and baxter.left.time == pytest.approx(1.0)
