"""One decision's response carried out in full as a chain of bounded moves (issue 14):
every step is a ``move_workpiece`` the robot judges afresh (0.15 m per step, workspace,
speeds, data age), and the chain stops on stale data, a new cause, or a step the
workspace cuts - reported, never silently truncated."""

from __future__ import annotations

import dataclasses
import math
from types import MappingProxyType, SimpleNamespace

import numpy as np
import pytest
from robot_sim_helpers import BoundsMonitor

from ergoglove.assistant import AssistantConfig, Decision
from ergoglove.assistant.assistant import Why
from ergoglove.assistant.causes import Cause, Response
from ergoglove.experiment import SessionSpec, StudyConfig, build_session
from ergoglove.loop import CHAIN_MAX_STEPS, ClosedLoop
from ergoglove.robot import BaxterRobot
from ergoglove.robot.planner import plan_workpiece_move
from ergoglove.robot.safety import IssueCode, SafetyConfig


class OneDecision:
    """The assistant's side the loop uses while one decision executes."""

    def __init__(self, d: Decision) -> None:
        self.config = AssistantConfig()
        self.executing: Decision | None = d
        self.activation_onset = d.t
        self.ended: str | None = None

    def done(self, decision_id: int) -> None:
        self.executing, self.ended = None, "done"

    def cancel(self, decision_id: int) -> None:
        self.executing, self.ended = None, "cancel"


def frame(**angles: float) -> SimpleNamespace:
    a = {"upper_arm_flexion": 40.0, "upper_arm_abduction": 0.0, "elbow_flexion": 90.0,
         "forearm_lateral": 0.0} | angles
    return SimpleNamespace(valid=True, angles=a, wrist=SimpleNamespace(flexion=0.0,
                                                                       sagittal_up=0.0))


def decision(t: float, translation: tuple[float, float, float],
             axis: tuple[float, float, float] | None = None,
             deg: float | None = None) -> Decision:
    why = Why(angles=MappingProxyType({}), scores=MappingProxyType({}), arm_score=3,
              threshold=2, persisted_s=1.0, active_causes=(Cause.UPPER_ARM_SAGITTAL,))
    return Decision(1, t, "right", Cause.UPPER_ARM_SAGITTAL,  # type: ignore[arg-type]
                    Response(translation, axis, deg), why)


def make_loop(**config: object) -> ClosedLoop:
    sim = build_session(SessionSpec(0, 0, "robot_assisted", 0, 1.75, "male"),  # type: ignore[arg-type]
                        StudyConfig(participants=1, trials=1, seed=3))
    # from the study's loop settings, but with its turns re-judged only where asked
    # (the default: tests below, and tests/experiment/test_rejudged_turns.py)
    base = dataclasses.replace(sim.config, chain_rejudge_turns=False)
    return ClosedLoop(BaxterRobot(), sim.sensors, dataclasses.replace(base, **config))


@pytest.fixture()
def loop() -> ClosedLoop:
    return make_loop()


class Run:
    """Drive the loop's robot side as frames arrive every 20 ms; records every command
    the robot was sent and checks every bound at every control step."""

    def __init__(self, loop: ClosedLoop, d: Decision) -> None:
        self.loop, self.d = loop, d
        self.a = OneDecision(d)
        loop.assistant = self.a  # type: ignore[assignment]
        loop.target = None
        self.robot: BaxterRobot = loop.robot  # type: ignore[assignment]
        self.mon = BoundsMonitor(self.robot)
        self.sent: list = []
        move = self.robot.move_workpiece

        def spy(*args, **kw):  # type: ignore[no-untyped-def]
            res = move(*args, **kw)
            self.sent.append(res)
            self.mon.command(res)
            return res

        self.robot.move_workpiece = spy  # type: ignore[method-assign]
        step = self.robot.step

        def checked(dt: float) -> None:
            step(dt)
            self.mon.check(dt)

        self.robot.step = checked  # type: ignore[method-assign]
        self.feed()

    def feed(self, f: SimpleNamespace | None = None) -> None:
        lp = self.loop
        lp._last_valid_t = lp.t
        lp._keepalive.append(lp.t)
        lp._last_frame = f or frame()  # type: ignore[assignment]

    def until_done(self, *, feed=lambda run: run.feed(), limit_s: float = 30.0) -> None:
        lp = self.loop
        lp._command(self.d)
        t_end = lp.t + limit_s
        while self.a.executing is not None:
            assert lp.t < t_end, "the response did not end"
            feed(self)
            lp._step_robot_to(lp.t + 0.02)

    @property
    def record(self):  # type: ignore[no-untyped-def]
        return self.loop.responses[-1]


def test_a_response_longer_than_one_step_is_carried_out_in_full_in_checked_steps(
        loop: ClosedLoop) -> None:
    want = np.array([0.2, 0.0, 0.2]) * 0.40 / math.hypot(0.2, 0.2)  # 0.40 m
    run = Run(loop, decision(loop.t, tuple(want)))
    box0 = run.robot.workpiece_pose().T_body_box[:3, 3]
    run.until_done()
    rec = run.record
    assert run.a.ended == "done" and rec.outcome == "done"
    assert rec.steps == len(run.sent) == 3  # 0.15 + 0.15 + 0.10 m
    assert all(r.accepted for r in run.sent)
    for r in run.sent:  # each step bounded on its own
        assert float(np.linalg.norm(r.translation_body)) <= 0.15 + 1e-9
    assert run.sent[0].has(IssueCode.TRANSLATION_CLAMPED)
    moved = run.robot.workpiece_pose().T_body_box[:3, 3] - box0
    assert np.allclose(moved, want, atol=2e-3), moved
    assert np.allclose(rec.translation_body, want, atol=1e-6)
    assert rec.reasons == ("chained: carried out in full in 3 bounded steps",)
    run.mon.assert_within_bounds()  # speeds, links, per-step displacement, workspace


def test_a_turn_beyond_one_steps_rotation_bound_is_finished_in_a_second_step() -> None:
    loop = make_loop(chain_rotations=True)
    run = Run(loop, decision(loop.t, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), -45.0))
    r0 = run.robot.workpiece_pose().T_body_box[:3, :3]
    run.until_done()
    assert run.record.steps >= 2 and run.record.outcome == "done"
    assert run.sent[0].has(IssueCode.ROTATION_CLAMPED) or \
        run.sent[0].has(IssueCode.DISPLACEMENT_CLAMPED)
    r1 = run.robot.workpiece_pose().T_body_box[:3, :3]
    turned = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(r1 @ r0.T) - 1) / 2))))
    assert turned == pytest.approx(45.0, abs=0.5)
    run.mon.assert_within_bounds()


def test_a_step_that_would_leave_the_workspace_is_clamped_and_ends_the_chain(
        loop: ClosedLoop) -> None:
    run = Run(loop, decision(loop.t, (0.60, 0.0, 0.0)))  # body x = base +y, to 0.75 m
    run.until_done()
    rec = run.record
    assert run.sent[-1].has(IssueCode.WORKSPACE_CLAMPED)
    assert not any(r.has(IssueCode.WORKSPACE_CLAMPED) for r in run.sent[:-1])
    assert 0.35 < rec.translation_body[0] < 0.60 - 0.1  # cut, and said so
    assert any(r.startswith("workspace_clamped") for r in rec.reasons)
    run.mon.assert_within_bounds()


def test_stale_data_between_steps_stops_the_chain(loop: ClosedLoop) -> None:
    run = Run(loop, decision(loop.t, (0.0, 0.0, 0.40)))
    t_stop: list[float] = []

    def scored_frames_stop(r: Run) -> None:
        # the robot's own keepalive goes on (it would stop a move itself); the scored
        # frames stop 0.5 s before the first step ends
        first = r.sent[0]
        if r.loop.t < first.planned_duration_s - 0.5:
            r.feed()
        else:
            t_stop.append(r.loop.t)
            r.robot.keepalive(r.robot.now())

    run.until_done(feed=scored_frames_stop)
    rec = run.record
    assert t_stop and rec.steps == 1 and len(run.sent) == 1
    assert any("chain_stopped" in r and "old" in r for r in rec.reasons), rec.reasons
    assert any(r.startswith("translation_clamped") for r in rec.reasons)  # cut: counted so


def test_a_new_cause_between_steps_stops_the_chain(loop: ClosedLoop) -> None:
    run = Run(loop, decision(loop.t, (0.0, 0.0, 0.40)))
    run.until_done(feed=lambda r: r.feed(frame(upper_arm_abduction=35.0)))
    rec = run.record
    assert rec.steps == 1
    assert any("a new cause: UPPER_ARM_CORONAL" in r for r in rec.reasons), rec.reasons


def test_nan_angles_between_steps_stop_the_chain(loop: ClosedLoop) -> None:
    run = Run(loop, decision(loop.t, (0.0, 0.0, 0.40)))
    run.until_done(feed=lambda r: r.feed(frame(elbow_flexion=math.nan)))
    assert run.record.steps == 1
    assert any("implausible" in r for r in run.record.reasons)


def test_the_chain_is_bounded_in_steps() -> None:
    assert 2 <= CHAIN_MAX_STEPS <= 10
    loop = make_loop(chain_max_steps=2)
    run = Run(loop, decision(loop.t, (0.0, 0.0, 0.40)))
    run.until_done()
    assert run.record.steps == 2 and any("2 steps" in r for r in run.record.reasons)
    with pytest.raises(ValueError, match="chain_max_steps"):
        make_loop(chain_max_steps=0)


def test_by_default_a_turn_is_one_move_per_decision(loop: ClosedLoop) -> None:
    """Turns are not chained by default: carried out in full, the wrist's turns and tilts
    made the full set's ``bend`` worse (docs/robot.md)."""
    run = Run(loop, decision(loop.t, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), -45.0))
    run.until_done()
    assert run.record.steps == 1 and len(run.sent) == 1
    assert run.sent[0].has(IssueCode.ROTATION_CLAMPED)  # cut, and counted as cut


def test_a_far_pivot_turn_is_bounded_before_the_workspace_judges_it() -> None:
    """A turn whose full size would take the box out of the workspace, but which the
    0.15 m displacement bound shrinks to a move that stays inside, is carried out bounded
    (it was refused ``outside_workspace`` when the workspace was judged first)."""
    robot = BaxterRobot()
    kin, q = robot.limb.kinematics, robot.limb.q
    pts = robot.workpiece.points(kin.fk(q))
    margin = 0.17  # > 0.15: any bounded move stays inside
    cfg = SafetyConfig(workspace_min=tuple(pts.min(0) - margin),
                       workspace_max=tuple(pts.max(0) + margin))
    pivot = pts.mean(0) + np.array([0.0, 0.7, 0.0])  # 0.7 m to the side, like a far edge
    rv = np.array([0.0, 0.0, math.radians(30.0)])  # full size: the box swings ~0.35 m
    plan = plan_workpiece_move(kin, q, robot.workpiece, cfg, np.zeros(3), rv, pivot)
    codes = {i.code for i in plan.issues}
    assert not plan.refused, plan.issues
    assert IssueCode.DISPLACEMENT_CLAMPED in codes and plan.fraction == 1.0
    assert 0.0 < float(np.linalg.norm(plan.rotvec_base)) < math.radians(30.0)


# ----------------------------------------------------- turns re-judged on fresh data


class Rejudging(OneDecision):
    """The assistant's side for a turn whose later steps it judges again: the same
    cause's response on the frame it is given (as ``Assistant.rejudge``: a turn of
    -flexion about z while the flexion is outside a 3 deg hold band, else None)."""

    def __init__(self, d: Decision) -> None:
        super().__init__(d)
        self.asked: list[float] = []

    def rejudge(self, d: Decision, f: SimpleNamespace) -> Response | None:
        assert d is self.executing
        fl = float(f.wrist.flexion)
        self.asked.append(fl)
        return None if abs(fl) <= 3.0 else Response(None, (0.0, 0.0, 1.0), -fl)


class Wrist:
    """A person at a face that needs the box turned 40 deg about -z (flexed 40 deg):
    the wrist follows the box 0.3 s late (a reaction delay, then first-order, 0.15 s)
    and settles at half what is left, as a worker who re-plans the arm takes part of a
    turn with it - so what is left to do is not the first ask's remainder."""

    def __init__(self, run: Run, *, drift_dps: float = 0.0) -> None:
        self.run, self.drift = run, drift_dps
        self.r0 = run.robot.workpiece_pose().T_body_box[:3, :3]
        self.flexion, self.offset = 40.0, 0.0
        self.t = run.loop.t
        self.seen: list[tuple[float, float]] = [(self.t, 0.0)]  # (t, turned)
        self.sent_at: list[tuple[float, float, float]] = []  # (t, flexion, settled)
        move = run.robot.move_workpiece

        def spy(*args, **kw):  # type: ignore[no-untyped-def]
            self.sent_at.append((run.loop.t, self.flexion, self.settled()))
            return move(*args, **kw)

        run.robot.move_workpiece = spy  # type: ignore[method-assign]

    def turned(self) -> float:
        r = self.run.robot.workpiece_pose().T_body_box[:3, :3] @ self.r0.T
        return -math.degrees(math.atan2(r[1, 0], r[0, 0]))  # about -z

    def settled(self, turned: float | None = None) -> float:
        turned = self.turned() if turned is None else turned
        return (40.0 - turned) / 2.0 if turned > 0.5 else 40.0

    def feed(self, run: Run) -> None:
        lp = run.loop
        dt, self.t = lp.t - self.t, lp.t
        self.seen.append((lp.t, self.turned()))
        late = [tu for ts, tu in self.seen if ts <= lp.t - 0.3]  # what it reacts to
        aim = self.settled(late[-1]) if late else 40.0
        self.offset += self.drift * dt  # a wrist wandering off (drift_dps)
        self.flexion += (aim + self.offset - self.flexion) * min(1.0, dt / 0.15)
        f = SimpleNamespace(t=lp.t, valid=True, angles=frame().angles,
                            wrist=SimpleNamespace(flexion=self.flexion, sagittal_up=0.0))
        run.feed(f)  # type: ignore[arg-type]
        lp._poll_rejudged(f)  # type: ignore[arg-type]


def _turn(t: float) -> Decision:
    why = Why(angles=MappingProxyType({}), scores=MappingProxyType({}), arm_score=3,
              threshold=2, persisted_s=1.0,
              active_causes=(Cause.WRIST_TRANSVERSAL, Cause.UPPER_ARM_SAGITTAL))
    return Decision(1, t, "right", Cause.WRIST_TRANSVERSAL,  # type: ignore[arg-type]
                    Response(None, (0.0, 0.0, 1.0), -40.0), why)


def _rejudged_run(**config: object) -> tuple[Run, Rejudging, Wrist]:
    loop = make_loop(**config)
    run = Run(loop, _turn(loop.t))
    a = Rejudging(run.d)
    loop.assistant = a  # type: ignore[assignment]
    run.a = a
    return run, a, Wrist(run)


def test_a_turn_cut_by_the_robots_bounds_is_finished_from_fresh_data() -> None:
    run, a, wrist = _rejudged_run(chain_rejudge_turns=True)
    run.until_done(feed=wrist.feed)
    rec = run.record
    assert run.sent[0].has(IssueCode.ROTATION_CLAMPED)  # 40 deg asked, 30 the bound
    # the second step is what fresh data asked (half of what was left: 5 deg), not the
    # first ask's 10 deg remainder; then the wrist is inside its band and the chain ends
    assert rec.steps == 2 and len(run.sent) == 2 and all(r.accepted for r in run.sent)
    assert wrist.turned() == pytest.approx(35.0, abs=0.3)
    assert a.asked[0] == pytest.approx(5.0, abs=0.2) and abs(a.asked[-1]) <= 3.0
    # judged only once the wrist had settled, and not before chain_settle_s
    t1, fl1, settled1 = wrist.sent_at[1]
    assert abs(fl1 - settled1) < 0.5
    end0 = rec.t_decision + run.sent[0].planned_duration_s
    assert t1 >= end0 + loop_cfg(run).chain_settle_s
    assert rec.reasons == ("chained: re-judged on fresh data, done in 2 bounded steps",)
    assert run.a.ended == "done" and rec.outcome == "done"
    run.mon.assert_within_bounds()


def loop_cfg(run: Run):  # type: ignore[no-untyped-def]
    return run.loop.config


def test_a_wrist_that_does_not_settle_stops_the_rejudged_turn() -> None:
    run, a, wrist = _rejudged_run(chain_rejudge_turns=True)
    wrist.drift = -8.0  # deg/s, for ever: never settled
    run.until_done(feed=wrist.feed)
    rec = run.record
    assert rec.steps == 1 and len(run.sent) == 1 and not a.asked
    assert any("did not settle" in r for r in rec.reasons), rec.reasons
    assert any(r.startswith("rotation_clamped") for r in rec.reasons)  # cut: counted so
    assert run.a.ended == "done"


def test_turns_are_rejudged_by_default_and_one_move_when_asked() -> None:
    from ergoglove.demo import DemoOptions, build
    from ergoglove.loop import LoopConfig
    from ergoglove.monitor.state import MonitorState

    # the study's, the live tools' and the demo's: the study measures what users run
    assert LoopConfig().chain_rejudge_turns
    study = build_session(SessionSpec(0, 0, "robot_assisted", 0, 1.75, "male"),  # type: ignore[arg-type]
                          StudyConfig(participants=1, trials=1, seed=3))
    demo = build(DemoOptions(), None, MonitorState(), lambda p: None, lambda s: None)
    assert study.config.chain_rejudge_turns and demo.config.chain_rejudge_turns
    run, a, wrist = _rejudged_run(chain_rejudge_turns=False)
    run.until_done(feed=wrist.feed)
    assert run.record.steps == 1 and not a.asked
    with pytest.raises(ValueError, match="chain_settle"):
        LoopConfig(chain_settle_s=0.0)
