"""Code written for baxter_interface.Limb reads the same against the simulated limb
(RethinkRobotics/baxter_interface src/baxter_interface/limb.py)."""

from __future__ import annotations

import numpy as np
import pytest

from ergoglove.robot import (
    DEFAULT_SPEED_RATIO,
    ELECTRIC_GRIPPER_OFFSET_Z,
    GRIPPER_OFFSET_Z,
    NEUTRAL_POSE,
    ArmKinematics,
    BaxterConfig,
    BaxterRobot,
    Limb,
)


def test_endpoint_containers_are_baxter_interfaces() -> None:
    limb = Limb("left")
    limb.set_joint_positions({"left_s0": 0.3})
    limb.step(0.05)
    pose = limb.endpoint_pose()
    assert isinstance(pose["position"].x, float) and isinstance(pose["orientation"].w, float)
    assert pose["position"] == Limb.Point(*limb.endpoint_transform()[:3, 3])
    vel = limb.endpoint_velocity()
    assert set(vel) == {"linear", "angular"} and vel["angular"]._fields == ("x", "y", "z")
    assert np.linalg.norm(vel["linear"]) > 0.0
    eff = limb.endpoint_effort()
    assert set(eff) == {"force", "torque"} and eff["force"] == (0.0, 0.0, 0.0)


def test_joint_accessors() -> None:
    limb = Limb("right")
    assert limb.joint_velocity("right_e1") == 0.0
    assert limb.joint_effort("right_w0") == 0.0
    assert set(limb.joint_efforts()) == set(limb.joint_names())


def test_raw_never_changes_the_speed() -> None:
    limb = Limb("left")
    limb.set_joint_positions({"left_s0": 0.5}, True)  # baxter_interface: raw=True
    assert limb.speed_ratio == DEFAULT_SPEED_RATIO and limb.raw
    limb.step(0.1)
    assert limb.joint_angle("left_s0") == pytest.approx(DEFAULT_SPEED_RATIO * 1.5 * 0.1)
    with pytest.raises(ValueError):
        limb.set_joint_positions({"left_s0": 0.5}, 1.0)  # type: ignore[arg-type]


def test_speed_ratio_clips_like_the_robot() -> None:
    limb = Limb("left")
    limb.set_joint_position_speed(1.7)
    assert limb.speed_ratio == 1.0
    limb.set_joint_position_speed(-0.2)
    assert limb.speed_ratio == 0.0
    for bad in ("0.5", float("nan"), None, True):
        with pytest.raises(ValueError):
            limb.set_joint_position_speed(bad)  # type: ignore[arg-type]
    assert limb.speed_ratio == 0.0


def test_a_bad_command_changes_nothing() -> None:
    limb = Limb("left")
    target, ratio = limb.target, limb.speed_ratio
    for bad in ({"left_s0": "0.1"}, {"left_s0": 9.0}, {"left_s0": float("nan")}):
        with pytest.raises(ValueError):
            limb.set_joint_positions(bad, speed_ratio=0.9)  # type: ignore[arg-type]
    assert limb.speed_ratio == ratio
    np.testing.assert_array_equal(limb.target, target)


def test_move_to_joint_positions_test_aborts_and_holds() -> None:
    limb = Limb("left")
    res = limb.move_to_joint_positions({"left_s0": 1.0}, 15.0, 0.008726646,
                                       lambda: limb.joint_angle("left_s0") > 0.2)
    assert res.aborted and not res.reached and not res.timed_out
    held = limb.q
    limb.step(0.1)
    np.testing.assert_array_equal(limb.q, held)


def test_the_joint_controller_holds_without_commands() -> None:
    limb = Limb("left")
    limb.set_joint_positions({"left_s0": 1.0})
    for _ in range(100):
        limb.step(0.01)  # nobody re-sends the command
    # it moved for the 0.2 s command timeout only, then held
    assert limb.joint_angle("left_s0") == pytest.approx(0.3 * 1.5 * 0.2, abs=0.3 * 1.5 * 0.011)
    limb.set_command_timeout(0.5)
    limb.set_joint_positions({"left_s0": 1.0})
    before = limb.joint_angle("left_s0")
    for _ in range(100):
        limb.step(0.01)
    assert limb.joint_angle("left_s0") - before == pytest.approx(0.3 * 1.5 * 0.5, abs=0.01)
    with pytest.raises(ValueError):
        limb.set_command_timeout(0.0)


def test_velocity_mode_and_exit_control_mode() -> None:
    limb = Limb("left")
    limb.set_command_timeout(1.0)
    limb.set_joint_velocities({"left_w2": 0.5, "left_s0": 99.0})  # s0 clipped to 1.5 rad/s
    limb.step(0.1)
    assert limb.joint_velocity("left_w2") == pytest.approx(0.5)
    assert limb.joint_velocity("left_s0") == pytest.approx(1.5)
    limb.exit_control_mode()
    held = limb.q
    limb.step(0.1)
    np.testing.assert_array_equal(limb.q, held)


def test_tool_offset_is_configurable() -> None:
    base, electric = ArmKinematics("left"), ArmKinematics("left", ELECTRIC_GRIPPER_OFFSET_Z)
    assert base.tool_offset_z == GRIPPER_OFFSET_Z == 0.025
    t0, t1 = base.fk(NEUTRAL_POSE), electric.fk(NEUTRAL_POSE)
    np.testing.assert_allclose(t1[:3, 3] - t0[:3, 3], t0[:3, 2] * 0.133, atol=1e-12)
    robot = BaxterRobot(BaxterConfig(tool_offset_z=ELECTRIC_GRIPPER_OFFSET_Z))
    assert robot.limb.kinematics.tool_offset_z == ELECTRIC_GRIPPER_OFFSET_Z
    np.testing.assert_allclose(robot.workpiece_pose().T_base_gripper,
                               BaxterConfig().hold_pose, atol=1e-5)
    with pytest.raises(ValueError):
        ArmKinematics("left", -0.1)
