"""The full set's wrist targets (``twist``, ``bend``) on parts the robot can turn: a small
fixture instead of the 0.80 m box, held with the arm clear of its joint limits, so that
the wrist responses (5: a turn about the vertical, 6: a tilt about the horizontal, both
through the target) are carried out by the robot instead of refused
(docs/experiment.md, "The wrist causes")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ergoglove.experiment import StudyConfig
from ergoglove.robot.baxter_kinematics import JOINT_LOWER, JOINT_UPPER
from ergoglove.robot.baxter_robot import BaxterRobot
from ergoglove.robot.planner import plan_workpiece_move
from ergoglove.robot.safety import IssueCode
from ergoglove.sim.study import SessionSpec, TaskSet, build_scene, full_tasks

TALLEST = (1.90, "female")


def _robot(tasks: TaskSet, part: str | None = None) -> BaxterRobot:
    cfg = StudyConfig(participants=1, trials=1, tasks=tasks)
    robot = build_scene(SessionSpec(0, 0, "robot_assisted", 0, *TALLEST), cfg).robot  # type: ignore[arg-type]
    if part is not None:
        robot.hold_part(cfg.layout.workpiece(tasks, part))
    return robot


def _chained(robot: BaxterRobot, name: str, rotvec_base: np.ndarray,
             steps: int = 8) -> tuple[float, set[IssueCode], np.ndarray]:
    """Plan the turn about target ``name`` as bounded steps, each by the robot's own
    planner and safety limits from where the last one ended: (degrees done, the issues
    met, the joints at the end)."""
    kin, wp, cfg = robot.kinematics, robot.workpiece, robot.safety
    q = robot.measured_q()
    pivot = wp.target(name, kin.fk(q)).point
    done = np.zeros(3)
    seen: set[IssueCode] = set()
    for _ in range(steps):
        rest = rotvec_base - done
        if np.linalg.norm(rest) < 1e-4:
            break
        p = plan_workpiece_move(kin, q, wp, cfg, np.zeros(3), rest, pivot)
        seen |= {i.code for i in p.issues}
        if p.refused or p.trajectory is None:
            break
        assert p.fraction == 1.0 or IssueCode.PATH_TRUNCATED in seen
        # every step within the safety layer's per-command bound on any point
        pts0, pts1 = wp.points(kin.fk(q)), wp.points(kin.fk(p.trajectory.q[-1]))
        assert float(np.max(np.linalg.norm(pts1 - pts0, axis=1))) <= cfg.max_translation_m + 1e-3
        done = done + p.rotvec_base
        q = p.trajectory.q[-1]
        if p.fraction < 1.0:
            break
    return math.degrees(float(np.linalg.norm(done))), seen, q


def test_each_wrist_target_is_a_small_part_at_the_boxs_grip() -> None:
    ts = full_tasks()
    box = _robot(ts)
    for name in ("twist", "bend"):
        assert ts.task(name).part == (0.30, 0.30, 0.30)
        robot = _robot(ts, name)
        assert set(robot.workpiece.targets) == {name}  # the part, not the box
        # the same point and face for the worker as on the box
        on_box, on_part = box.workpiece_pose().targets_base[name], \
            robot.workpiece_pose().targets_base[name]
        assert np.allclose(on_box.point, on_part.point, atol=1e-9)
        assert np.allclose(on_box.normal, on_part.normal, atol=1e-9)
    for name in ("side", "1"):  # the other targets stay on the box
        assert ts.task(name).part is None
        assert set(_robot(ts, name).workpiece.targets) == set(ts.names)


def test_the_full_set_holds_the_arm_clear_of_its_joint_limits() -> None:
    q = _robot(full_tasks()).measured_q()
    margin = np.degrees(np.minimum(q - JOINT_LOWER, JOINT_UPPER - q))
    assert margin.min() >= 30.0
    # from Baxter's neutral seed the same gripper pose leaves w1 ~6 deg from its limit
    from dataclasses import replace
    q0 = _robot(replace(full_tasks(), hold_seed=None)).measured_q()
    assert math.degrees(q0[5] - JOINT_LOWER[5]) < 10.0
    assert np.allclose(_robot(full_tasks()).limb.endpoint_transform(),
                       _robot(replace(full_tasks(), hold_seed=None)).limb.endpoint_transform(),
                       atol=1e-5)


@pytest.mark.parametrize(("name", "axis", "deg"), [
    ("twist", (0.0, 0.0, 1.0), 35.0), ("bend", (0.0, 1.0, 0.0), 25.0),
    ("bend", (0.0, 1.0, 0.0), -25.0)])
def test_the_robot_carries_a_wrist_turn_out_in_bounded_steps(name: str, axis: tuple,
                                                            deg: float) -> None:
    rv = np.asarray(axis) * math.radians(deg)
    robot = _robot(full_tasks(), name)
    done, seen, q = _chained(robot, name, rv)
    assert done == pytest.approx(abs(deg), abs=0.05), seen
    assert not seen & {IssueCode.OUTSIDE_WORKSPACE, IssueCode.UNREACHABLE,
                       IssueCode.PATH_TRUNCATED}
    # and from there the next responses (the arm's, 6 cm any way) are carried out too:
    # from the neutral-seeded arm the turn leaves w1 on its limit and these fail the IK
    wp = robot.workpiece
    pivot = wp.target(name, robot.kinematics.fk(q)).point
    for v in np.vstack([np.eye(3), -np.eye(3)]) * 0.06:
        p = plan_workpiece_move(robot.kinematics, q, wp, robot.safety, v, np.zeros(3), pivot)
        assert not p.refused and p.fraction == 1.0, [i.message for i in p.issues]


def test_on_the_wide_box_the_same_turn_is_refused() -> None:
    # What the parts mend: the 0.80 m box's far corner runs into the workspace (base
    # x <= 1.20 m) before a 40 deg turn about the twist target is done.
    from dataclasses import replace
    ts = full_tasks()
    wide = replace(ts, tasks=tuple(replace(t, part=None) for t in ts.tasks))
    done, seen, _ = _chained(_robot(wide, "twist"), "twist",
                          np.array([0.0, 0.0, math.radians(40.0)]))
    assert done < 39.0 and IssueCode.OUTSIDE_WORKSPACE in seen


def test_a_part_is_changed_only_while_still_and_inside_the_workspace() -> None:
    ts = full_tasks()
    robot = _robot(ts)
    lay = StudyConfig().layout
    box = robot.workpiece
    robot.hold_part(lay.workpiece(ts, "twist"))
    assert set(robot.workpiece.targets) == {"twist"}
    from ergoglove.robot.workpiece import Workpiece
    huge = Workpiece.from_box_frame((0.30, 3.0, 0.30), box.T_gripper_box, {})
    with pytest.raises(ValueError, match="workspace"):
        robot.hold_part(huge)
    assert set(robot.workpiece.targets) == {"twist"}  # the old part kept
    res = robot.move_workpiece([0.0, 0.0, 0.05], stamp=robot.now())
    assert res.accepted and robot.is_moving()
    with pytest.raises(ValueError, match="moving"):
        robot.hold_part(box)


@pytest.fixture(scope="module")
def shortest_at_twist():  # noqa: ANN201
    # One robot-assisted session at ``twist`` for the study's shortest participant, from
    # the working posture (as test_wrist_causes.py: the full study reaches it after the
    # other targets, not from the calibration's hanging arm).
    from test_wrist_causes import _session, from_the_working_posture

    # A 6 s hold: a last small turn late in a 3 s one has no second left to show the
    # window back (the restoration's 1 s).
    with from_the_working_posture():
        return _session("twist", "robot_assisted", (1.68, "male"), hold_s=6.0)


def test_the_shortest_participants_wrist_responses_are_carried_out(shortest_at_twist) -> None:  # noqa: ANN001
    # Before the parts and the flipped wrist: the turn put w1 on its limit and the tilt
    # (6) and elbow (3) responses that followed were refused at the first waypoint.
    ra = shortest_at_twist
    assert 5 in ra.causes and ra.refused == 0, ra.causes
    assert ra.outcomes[-1][1]  # the last response brought the score back
    # every turn about the wrist's own flexion axis (the forearm pronated 45 deg tilts
    # it; test_wrist_axis.py) brings it back: the first one about the vertical did not,
    # its tool left lifted, and a tilt (6) had to follow (cause5_axis="vertical")
    assert set(ra.causes) == {5} and all(back for _, back, _ in ra.outcomes), ra.outcomes
    assert ra.mean_score <= 1.2 and ra.true_mean <= 1.2


def test_a_first_turn_cut_by_the_bounds_is_finished_by_the_same_response(
        shortest_at_twist) -> None:  # noqa: ANN001
    # 34 deg asked: the robot's 30 deg per command and 0.15 m on any point of the part
    # cut the turn to ~25 deg. With one move per turn a second decision, after a second
    # transient, finished it (causes [5, 5], the first counted cut down and not
    # restoring); re-judged on fresh data once the wrist has settled
    # (LoopConfig.chain_rejudge_turns, the study's), the same response finishes it.
    ra = shortest_at_twist
    assert ra.causes == [5], ra.outcomes
    assert ra.outcomes[0][1] and ra.clamped == [False]


@pytest.mark.parametrize("seed", [(0.0,) * 6, (0.0, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0)])
def test_a_bad_hold_seed_is_one_clear_error(seed: tuple) -> None:
    from ergoglove.robot.baxter_robot import BaxterConfig
    with pytest.raises(ValueError, match="hold_seed"):
        BaxterRobot(BaxterConfig(hold_seed=seed))
