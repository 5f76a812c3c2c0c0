"""The closed loop: calibration through the sensors, a response to an awkward target, and
no robot motion once the data stop."""

from __future__ import annotations

import numpy as np
import pytest

from ergoglove.experiment import SessionSpec, StudyConfig, build_session
from ergoglove.loop import ClosedLoop, LoopConfig
from ergoglove.robot.interface import MoveState
from ergoglove.sim.arm import NEUTRAL

CFG = StudyConfig(participants=1, trials=1, hold_s=2.0)


def loop_for(mode: str = "robot_assisted", height: float = 1.79, seed: int = 0) -> ClosedLoop:
    cfg = StudyConfig(participants=1, trials=1, seed=seed)
    return build_session(SessionSpec(0, 0, mode, 0, height, "male"), cfg)


def gripper(loop: ClosedLoop) -> np.ndarray:
    return loop.robot.workpiece_pose().T_base_gripper.copy()


def test_calibration_from_the_simulated_sensors() -> None:
    loop = loop_for()
    cal = loop.calibrate()
    p = loop.worker.person
    assert cal.upper_arm_length == pytest.approx(p.upper_arm_m, abs=0.01)
    assert cal.lower_arm_length == pytest.approx(p.forearm_m, abs=0.01)
    assert abs(cal.angle_offsets["elbow_flexion"]) < 3.0
    assert [r.stage for r in loop.stage_results if r.accepted] == ["reference", "hanging"]
    # the calibration ends with the arm hanging (elbow straight: lower arm scores 2);
    # back in the reference posture the pipeline scores 1 on valid data
    t, s, v = loop.frame_arrays()
    assert t.size == 0  # nothing is scored during calibration
    loop.worker.adopt(loop.t, NEUTRAL, still=False)
    loop.advance(loop.t + 3.0)
    t, s, v = loop.frame_arrays()
    late = t > loop.t - 1.5
    assert v[late].mean() > 0.9 and np.all(s[late & v] == 1)


def test_awkward_target_gets_a_response_and_the_score_falls_into_the_window() -> None:
    loop = loop_for()
    loop.calibrate()
    loop.set_target("3")  # middle of the lower row
    t0 = loop.t
    g0 = gripper(loop)
    loop.advance(t0 + 15.0)
    assert loop.responses and loop.responses[0].accepted
    r = loop.responses[0]
    t, s, v = loop.frame_arrays()
    before = (t >= r.onset_t) & (t <= r.t_decision) & v
    assert r.t_decision - r.onset_t >= 1.0  # the transient filter waited
    assert np.all(s[before] >= 2)  # out of the window until the response
    assert r.outcome == "done" and r.t_done is not None
    assert r.latency_s >= 0 and r.latency_s < 0.2
    assert r.translation_body[2] > 0.05  # the box came up
    assert not np.allclose(gripper(loop), g0)
    t, s, v = loop.frame_arrays()
    late = (t > loop.t - 4.0) & v
    assert np.mean(s[late]) <= 1.2
    assert loop.worker.last_reach is not None and loop.worker.last_reach.reached


def test_human_only_never_moves_the_robot() -> None:
    loop = loop_for("human_only")
    loop.calibrate()
    g0 = gripper(loop)
    loop.set_target("1")
    loop.advance(loop.t + 8.0)
    # The assistant watches (what it would ask is kept), the robot is never told.
    assert not loop.responses and loop.would_fire
    assert np.array_equal(gripper(loop), g0)
    t, s, v = loop.frame_arrays()
    assert np.mean(s[(t > loop.t - 4) & v]) >= 2


def test_stopped_glove_stream_robot_holds() -> None:
    loop = loop_for()
    loop.calibrate()
    loop.set_target("3")
    # The glove goes silent before the assistant could act (it needs > 1 s of bad posture).
    loop.sensors.glove.stall(loop.t + 0.8)
    g0 = gripper(loop)
    loop.advance(loop.t + 10.0)
    # Causes 1-4 are the camera's (issue 12) and may still be decided; none from the
    # wrist, and the loop's glove watchdog stops every move that starts.
    accepted = [r for r in loop.responses if r.accepted]
    assert not any(int(r.decision.cause) >= 5 for r in accepted)
    assert all(r.outcome == "watchdog" for r in accepted)
    assert not loop.robot.is_moving()
    if not accepted:
        assert np.array_equal(gripper(loop), g0)
    t, s, v = loop.frame_arrays()
    assert not np.any(v[t > t[0] + 2.0])  # nothing scored valid without the glove


def test_glove_lost_during_a_move_stops_the_robot() -> None:
    loop = loop_for()
    loop.calibrate()
    loop.set_target("3")
    ok = loop.run_until(lambda lp: lp.robot.is_moving(), loop.t + 10.0)
    assert ok
    loop.sensors.glove.stall(loop.t)
    loop.advance(loop.t + 1.0)
    assert loop.robot.state == MoveState.STOPPED
    assert any("watchdog" in e for _, e in loop.events)
    assert loop.responses[-1].outcome == "watchdog"
    g1 = gripper(loop)
    loop.advance(loop.t + 5.0)
    assert np.array_equal(gripper(loop), g1)  # and it stays put
    assert loop.assistant is not None and loop.assistant.executing is None


def test_glove_rate_scoring_and_config_checks() -> None:
    loop = loop_for()
    loop.config = LoopConfig(score_at="glove")
    loop.calibrate()
    n0 = len(loop.frames.t)
    loop.advance(loop.t + 1.0)
    assert len(loop.frames.t) - n0 > 120  # 100 glove + 30 camera per second
    with pytest.raises(ValueError):
        LoopConfig(block_s=1.0)
    with pytest.raises(ValueError):
        LoopConfig(score_at="never")  # type: ignore[arg-type]
