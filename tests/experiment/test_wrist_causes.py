"""The wrist causes (5, 6) of the full task set: ``twist`` provokes cause 5 and ``bend``
cause 6 in human-only, the robot's responses resolve them, and a response with its sign
flipped makes the target worse (docs/experiment.md, "The wrist causes")."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator

import numpy as np
import pytest
from test_tasks import _held as held_at

from ergoglove.assistant import AssistantConfig
from ergoglove.assistant import assistant as assistant_mod
from ergoglove.assistant import causes as causes_mod
from ergoglove.assistant.causes import (
    Cause,
    CauseAngles,
    Response,
    response,
)
from ergoglove.experiment import StudyConfig, TargetResult, run_session
from ergoglove.loop import ClosedLoop
from ergoglove.robot.transforms import matrix_from_rotvec
from ergoglove.sim.arm import NEUTRAL
from ergoglove.sim.study import SessionSpec, full_tasks

SHORTEST = (1.68, "female")
TALLEST = (1.90, "male")
MEDIAN = (1.79, "female")


def _angles(flexion: float = 0.0, up: float = 0.0) -> CauseAngles:
    return CauseAngles(0.0, 0.0, 90.0, 0.0, flexion, up)  # type: ignore[arg-type]


@pytest.mark.parametrize("gamma", [-25.0, -12.0, 12.0, 25.0])
def test_the_tilt_turns_a_face_square_to_the_straightened_tool(gamma: float) -> None:
    # The welding grip in the body frame: wrist at the origin, tool of length L leaving
    # it at gamma above the horizontal (radial deviation +), tip on the target, the
    # face square to the tool. The response must leave the target where a straight
    # wrist puts the tip, with its face square to the straight tool.
    L = 0.39
    g = math.radians(gamma)
    tool = np.array([0.0, math.cos(g), math.sin(g)])
    target, normal = L * tool, -tool
    r = response(Cause.WRIST_SAGITTAL, _angles(up=gamma), upper_arm_length=0.3,
                 lower_arm_length=0.25, hand_tool_length=L, s=1, cause6="tilt")
    assert r.rotation_axis is not None and r.rotation_deg is not None
    assert r.translation_m is not None
    rot = matrix_from_rotvec(np.asarray(r.rotation_axis) * math.radians(r.rotation_deg))
    # rotation about the axis through the target, then the translation (the planner's order)
    moved = target + np.asarray(r.translation_m)
    assert np.allclose(moved, [0.0, L, 0.0], atol=1e-12)
    assert np.allclose(rot @ normal, [0.0, -1.0, 0.0], atol=1e-12)
    # the translation is the working note's formula, unchanged (and the default)
    note = response(Cause.WRIST_SAGITTAL, _angles(up=gamma), upper_arm_length=0.3,
                    lower_arm_length=0.25, hand_tool_length=L, s=1)
    assert note.rotation_axis is None and note.translation_m == r.translation_m


def test_the_cause6_response_is_a_checked_choice() -> None:
    assert AssistantConfig().cause6_response == "translation"  # the working note's
    with pytest.raises(ValueError, match="cause6_response"):
        AssistantConfig(cause6_response="twirl")
    with pytest.raises(ValueError, match="cause6"):
        response(Cause.WRIST_SAGITTAL, _angles(up=15.0), upper_arm_length=0.3,
                 lower_arm_length=0.25, hand_tool_length=0.39, s=1, cause6="twirl")


def _held(height: float, sex: str, target: str) -> set[int]:
    return held_at(height, sex, target, reached=False)


@pytest.mark.parametrize(("target", "cause", "who"), [
    ("twist", 5, SHORTEST), ("twist", 5, TALLEST), ("bend", 6, SHORTEST), ("bend", 6, MEDIAN),
])
def test_each_wrist_target_holds_its_cause_first(target: str, cause: int,
                                                 who: tuple[float, str]) -> None:
    # First by the paper's priority (2, 4, 5, 6, 1, 3): at ``bend`` nothing else may hold
    # (cause 5 would be answered instead); the tallest reaches ``twist`` with the elbow
    # open past 60 deg as well (cause 3, answered after 5).
    held = _held(*who, target)
    assert cause in held
    assert held <= {cause, 1, 3} if cause == 5 else held == {cause}


@contextlib.contextmanager
def from_the_working_posture() -> Iterator[None]:
    """In the full study the wrist targets follow other targets; a one-target session
    would start them from the calibration's hanging arm, which the assistant scores
    (cause 3, elbow straight) and answers half-way through the first reach. Inside
    this, the worker takes the working posture again before scoring starts."""
    real = ClosedLoop.start_scoring

    def start_scoring(self: ClosedLoop, *a: object, **k: object) -> object:
        self.worker.adopt(self.t, NEUTRAL, still=True)
        self.advance(max(self.t, self.worker.moving_until()) + 0.5)
        return real(self, *a, **k)  # type: ignore[arg-type]

    mp = pytest.MonkeyPatch()
    mp.setattr(ClosedLoop, "start_scoring", start_scoring)
    try:
        yield
    finally:
        mp.undo()


@pytest.fixture(scope="module", autouse=True)
def _from_the_working_posture() -> Iterator[None]:
    with from_the_working_posture():
        yield


def _session(target: str, mode: str, who: tuple[float, str] = SHORTEST,
             hold_s: float = 3.0) -> TargetResult:
    cfg = StudyConfig(participants=1, trials=1, hold_s=hold_s, seed=1, tasks=full_tasks(),
                      targets=(target,), max_adjust_s=20.0)
    return run_session(SessionSpec(0, 0, mode, 0, *who), cfg).targets[0]  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, str], TargetResult]:
    return {(t, m): _session(t, m, WHO[t]) for t in ("twist", "bend")
            for m in ("human_only", "robot_assisted")}


# The closed-loop sessions: at ``twist`` the median participant (the shortest needs a
# chain of 4-5 responses there, 5, 5, 6, 6, 3: measured by the study), at ``bend`` the
# shortest (the deviation is largest there).
WHO = {"twist": MEDIAN, "bend": SHORTEST}


@pytest.mark.parametrize(("target", "cause"), [("twist", 5), ("bend", 6)])
def test_the_assistant_names_the_wrist_cause_and_the_robot_resolves_it(
        runs: dict, target: str, cause: int) -> None:
    ho, ra = runs[(target, "human_only")], runs[(target, "robot_assisted")]
    assert cause in ho.would_fire and not ho.causes  # named from the glove, not answered
    if cause == 6:
        assert 5 not in ho.would_fire  # nothing of higher priority holds at bend
    assert ho.mean_score >= 2.0
    assert cause in ra.causes
    if cause == 6:
        assert ra.refused == 0  # (at twist the box's edge meets the workspace: refusals)
    # back in the window, measured and true
    assert any(back for _, back, _ in ra.outcomes)
    assert ra.mean_score <= 1.2 and ra.true_mean <= 1.2


def _flip(r: Response) -> Response:
    t = None if r.translation_m is None else tuple(-v for v in r.translation_m)
    deg = None if r.rotation_deg is None else -r.rotation_deg
    return Response(translation_m=t, rotation_axis=r.rotation_axis, rotation_deg=deg)


def _flipped(which: Cause):  # noqa: ANN202
    real = assistant_mod.response

    def flipped(cause: Cause, *a: object, **k: object) -> Response:
        r = real(cause, *a, **k)  # type: ignore[arg-type]
        return _flip(r) if cause is which else r
    return flipped


def _flipped_turn(*a: object, **k: object) -> Response:
    # response 5 about the forearm's axis (the study's cause5_axis), flipped
    return _flip(causes_mod.wrist_transversal_turn(*a, **k))  # type: ignore[arg-type]


@pytest.mark.parametrize(("target", "cause"), [("twist", Cause.WRIST_TRANSVERSAL),
                                               ("bend", Cause.WRIST_SAGITTAL)])
def test_a_wrist_response_with_its_sign_flipped_makes_the_target_worse(
        runs: dict, monkeypatch: pytest.MonkeyPatch, target: str, cause: Cause) -> None:
    monkeypatch.setattr(assistant_mod, "response", _flipped(cause))
    if cause is Cause.WRIST_TRANSVERSAL:
        monkeypatch.setattr(assistant_mod, "wrist_transversal_turn", _flipped_turn)
    wrong = _session(target, "robot_assisted", WHO[target])
    right = runs[(target, "robot_assisted")]
    own = [back for c, back, _ in wrong.outcomes if c == int(cause)]
    assert own and not any(own), wrong.outcomes  # it never brings the score back
    # At bend the other causes' responses (cause 5 about the forearm's own axis among
    # them) win part of it back after the flipped tilts: 1.43 against 1.11 measured.
    margin = {"twist": 0.5, "bend": 0.25}[target]
    assert wrong.mean_score > right.mean_score + margin
    assert wrong.true_mean > right.true_mean


def test_the_full_set_presents_each_target_from_the_hold_pose() -> None:
    # The wrist targets come last in the full set: without this the box reached them a
    # quarter metre above its hold pose, where the previous targets' responses left it.
    from ergoglove.experiment import _present, build_session

    assert full_tasks().present_each
    cfg = StudyConfig(participants=1, trials=1, tasks=full_tasks(), targets=("twist",))
    loop = build_session(SessionSpec(0, 0, "robot_assisted", 0, *MEDIAN), cfg)  # type: ignore[arg-type]
    loop.calibrate()
    loop.advance(loop.t + 1.0)  # scored frames flowing: the loop's watchdog is satisfied
    robot = loop.robot
    home = robot.workpiece_pose().T_base_gripper
    res = robot.move_workpiece([0.05, -0.08, 0.12], [0.0, 0.0, math.radians(20.0)],
                               pivot_body=robot.workpiece_pose().targets_body["twist"].point,
                               stamp=robot.now())
    assert res.accepted
    loop.run_until(lambda lp: not lp.robot.is_moving(), loop.t + 20.0)
    moved = robot.workpiece_pose().T_base_gripper
    assert np.linalg.norm(moved[:3, 3] - home[:3, 3]) > 0.05
    _present(loop, assisted=True)
    back = robot.workpiece_pose().T_base_gripper
    assert np.linalg.norm(back[:3, 3] - home[:3, 3]) < 2e-3
    turn = np.arccos(np.clip((np.trace(back[:3, :3].T @ home[:3, :3]) - 1) / 2, -1, 1))
    assert math.degrees(float(turn)) < 0.5
    assert np.allclose(loop.worker.goal, NEUTRAL)  # the tool lowered meanwhile
