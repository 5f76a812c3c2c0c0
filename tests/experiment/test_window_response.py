"""The whole-arm responses to causes 1-4 (``AssistantConfig.response_rule``): the body
model agrees with the engine's angle definitions, reduces to the working note's formulas
where it should, lands the whole arm inside the window, and - with the simulated worker
re-planning the whole arm to the moved target - one response resolves each cause at the
full task set's target that provokes it, where the paper's one-joint formulas do not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ergoglove.assistant import AssistantConfig
from ergoglove.assistant.causes import (
    PRIORITY,
    Cause,
    CauseAngles,
    CauseThresholds,
    active_causes_scalar,
    forearm_direction,
    forearm_elevation,
    response,
    upper_arm_direction,
    window_posture,
    window_response,
)
from ergoglove.experiment import StudyConfig
from ergoglove.sim.study import SessionSpec, build_scene, full_tasks
from ergoglove.sim.truth import true_score

A, B, L = 0.31, 0.26, 0.39
W = CauseThresholds()
ARM = (Cause.UPPER_ARM_SAGITTAL, Cause.UPPER_ARM_CORONAL, Cause.LOWER_ARM_SAGITTAL,
       Cause.LOWER_ARM_TRANSVERSAL)


def _ca(alpha_s: float = 0.0, alpha_c: float = 0.0, beta_s: float = 90.0,
        beta_t: float = 0.0) -> CauseAngles:
    return CauseAngles(alpha_s, alpha_c, beta_s, beta_t, 0.0, 0.0)  # type: ignore[arg-type]


def _win(cause: Cause, ca: CauseAngles, s: int = 1, *, lever: float = 0.0,
         to_reference: bool = False, margin: float = 5.0) -> np.ndarray:
    r = window_response(cause, ca, upper_arm_length=A, lower_arm_length=B,
                        hand_tool_length=L, s=s, window=W, margin_deg=margin,
                        tool_lever_m=lever, to_reference=to_reference)
    assert r.translation_m is not None
    return np.array(r.translation_m)


def _paper(cause: Cause, ca: CauseAngles, s: int = 1) -> np.ndarray:
    r = response(cause, ca, upper_arm_length=A, lower_arm_length=B, hand_tool_length=L, s=s)
    assert r.translation_m is not None
    return np.array(r.translation_m)


def _measured(u: np.ndarray, f: np.ndarray, s: int) -> tuple[float, float, float, float]:
    """The engine's signed angles (ergonomics/angles.py's formulas, written out here)."""
    d = math.degrees
    return (d(math.atan2(u[1], -u[2])), d(math.asin(s * u[0] / np.linalg.norm(u))),
            d(math.acos(u @ f / np.linalg.norm(u) / np.linalg.norm(f))),
            d(math.asin(s * f[0] / np.linalg.norm(f))))


@pytest.mark.parametrize("s", [1, -1])
def test_the_body_model_reads_back_as_the_engine_measures(s: int) -> None:
    rng = np.random.default_rng(4)
    for _ in range(200):
        al_s, al_c = rng.uniform(-40, 80), rng.uniform(-30, 40)
        be_t, be_s = rng.uniform(-40, 40), rng.uniform(20, 140)
        elev = forearm_elevation(al_s, al_c, be_s, be_t)
        u, f = upper_arm_direction(al_s, al_c, s), forearm_direction(elev, be_t, s)
        got = _measured(u, f, s)
        assert got[0] == pytest.approx(al_s, abs=1e-6)
        assert got[1] == pytest.approx(al_c, abs=1e-6)
        assert got[3] == pytest.approx(be_t, abs=1e-6)
        # beta_s is reached unless no forearm of that transversal angle can make it
        k = (math.cos(math.radians(be_s)) - math.sin(math.radians(be_t))
             * math.sin(math.radians(al_c))) / (math.cos(math.radians(al_c))
                                                * math.cos(math.radians(be_t)))
        if abs(k) <= 1:
            assert got[2] == pytest.approx(be_s, abs=1e-6)


@pytest.mark.parametrize("s", [1, -1])
@pytest.mark.parametrize(("cause", "angles"), [
    # the others at the calibration posture: for 1 and 2 that is the forearm horizontal
    # and forward (elbow flexion 90 - alpha_s), which the response carries along
    (Cause.UPPER_ARM_SAGITTAL, {"alpha_s": 40.0, "beta_s": 50.0}),
    (Cause.UPPER_ARM_SAGITTAL, {"alpha_s": -30.0, "beta_s": 120.0}),
    (Cause.UPPER_ARM_CORONAL, {"alpha_c": 30.0}),
    (Cause.LOWER_ARM_SAGITTAL, {"beta_s": 30.0}),
    (Cause.LOWER_ARM_SAGITTAL, {"beta_s": 120.0}),
    (Cause.LOWER_ARM_TRANSVERSAL, {"beta_t": 25.0}),
    (Cause.LOWER_ARM_TRANSVERSAL, {"beta_t": -30.0}),
])
def test_one_offending_angle_to_its_reference_is_the_papers_formula(
        cause: Cause, angles: dict[str, float], s: int) -> None:
    # The tip at the wrist (no tool lever), as the paper's formulas have it.
    ca = _ca(**angles)
    assert _win(cause, ca, s, to_reference=True) == pytest.approx(_paper(cause, ca, s),
                                                                  abs=1e-12)


@pytest.mark.parametrize(("cause", "angles"), [
    (Cause.UPPER_ARM_SAGITTAL, {"alpha_s": 35.0, "beta_s": 45.0, "beta_t": 4.0}),
    (Cause.UPPER_ARM_SAGITTAL, {"alpha_s": 28.0, "beta_s": 65.0, "beta_t": -6.0}),
    (Cause.UPPER_ARM_CORONAL, {"alpha_c": 25.0, "beta_s": 85.0, "beta_t": -3.0}),
])
def test_an_upper_arm_response_carries_the_forearm_along_as_the_paper_does(
        cause: Cause, angles: dict[str, float]) -> None:
    # Forearm tilted, a tool lever: while the carried forearm leaves the elbow inside
    # the window, the response is the elbow's displacement - the paper's formula (which
    # has the other upper-arm angle at 0).
    ca = _ca(**angles)
    al_s, al_c, elev, be_t = window_posture(cause, ca, W, 0.0)
    assert elev == forearm_elevation(ca.alpha_s, ca.alpha_c, ca.beta_s, ca.beta_t)  # type: ignore[arg-type]
    got = _win(cause, ca, lever=0.28, to_reference=True, margin=0.0)
    assert got == pytest.approx(_paper(cause, ca), abs=1e-12)


def test_the_window_aim_stops_at_the_narrowed_edge_for_the_upper_arm() -> None:
    # One offending upper-arm angle: aimed at the narrowed edge (15 deg flexion, 5 deg
    # abduction), not at hanging as the reference rule does.
    for cause, ca, aim in ((Cause.UPPER_ARM_SAGITTAL, _ca(alpha_s=40.0), (15.0, 0.0)),
                           (Cause.UPPER_ARM_CORONAL, _ca(alpha_c=25.0), (0.0, 5.0))):
        assert window_posture(None, ca, W, 5.0)[:2] == pytest.approx(aim)
        assert window_posture(cause, ca, W, 5.0)[:2] == pytest.approx((0.0, 0.0))
        assert np.linalg.norm(_win(cause, ca)) < np.linalg.norm(
            _win(cause, ca, to_reference=True)) - 0.02


def test_the_window_rule_aims_the_lower_arm_at_its_reference() -> None:
    # One offending lower-arm angle: the paper's formula (its reference as the target);
    # aimed at the narrowed edge (65 and -5 deg) the re-planning worker gave several
    # degrees back (causes.WINDOW_TO_REFERENCE).
    r = math.radians
    t = _win(Cause.LOWER_ARM_SAGITTAL, _ca(beta_s=40.0))
    assert t == pytest.approx((0.0, B * (1.0 - math.sin(r(40))), B * math.cos(r(40))),
                              abs=1e-12)
    t = _win(Cause.LOWER_ARM_TRANSVERSAL, _ca(beta_t=-25.0), s=-1)
    assert t == pytest.approx((B * math.sin(r(-25)), B * (1.0 - math.cos(r(25))), 0.0),
                              abs=1e-12)


def test_every_arm_angle_lands_inside_the_narrowed_window() -> None:
    rng = np.random.default_rng(9)
    inner = W.narrowed(5.0 - 1e-6)  # on the edge is inside; float rounding
    for _ in range(300):
        ca = _ca(rng.uniform(-40, 70), rng.uniform(-20, 40), rng.uniform(15, 140),
                 rng.uniform(-40, 40))
        for cause in ARM:
            for ref in (False, True):
                al_s, al_c, elev, be_t = window_posture(cause if ref else None, ca, W, 5.0)
                u, f = upper_arm_direction(al_s, al_c, 1), forearm_direction(elev, be_t, 1)
                m = _measured(u, f, 1)
                held = active_causes_scalar(*m, 0.0, 0.0, inner)
                assert not any(held[:4]), (cause, ref, ca, m)


def test_a_bad_response_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="response_rule must be one of window, "
                                         "reference, paper"):
        AssistantConfig(response_rule="robot")
    for bad in (-1.0, math.nan):
        with pytest.raises(ValueError, match="response_margin_deg"):
            AssistantConfig(response_margin_deg=bad)
    assert AssistantConfig().response_rule == "window"


# --------------------------------------------------------------- with the worker model

HEIGHTS = ((1.68, "female"), (1.79, "female"), (1.90, "male"))
PROVOKER = {1: "pocket", 2: "side", 3: "low", 4: "across"}


def _one_response(target: str, height: float, sex: str, rule: str,
                  ) -> tuple[Cause, set[int]]:
    """The worker reaches ``target``; the assistant's rule answers the first arm cause by
    priority from the posture's angles; the robot moves the box by it (the whole move:
    its 0.15 m step is the loop's, not the rule's) and the worker re-plans. Returns the
    answered cause and the arm causes held afterwards."""
    cfg = StudyConfig(participants=1, trials=1, tasks=full_tasks(), targets=(target,))
    sc = build_scene(SessionSpec(0, 0, "robot_assisted", 0, height, sex), cfg)  # type: ignore[arg-type]
    sc.show_target(0.0, target)
    w, g = sc.worker, sc.worker.geometry
    ac = AssistantConfig(tool_length_m=cfg.tool.length_m, response_rule=rule)

    def held() -> tuple[set[int], CauseAngles]:
        ts = true_score(g, w.goal)
        ang = (ts.upper_arm_flexion, ts.upper_arm_abduction, ts.elbow_flexion,
               ts.forearm_lateral, ts.wrist_flexion, ts.wrist_deviation)
        act = active_causes_scalar(*ang, W)
        return {int(c) for c in ARM if act[int(c) - 1]}, CauseAngles(*ang)  # type: ignore[arg-type]

    before, ca = held()
    cause = next(c for c in PRIORITY if int(c) in before)
    from ergoglove.assistant.assistant import _respond

    class Cal:  # the calibration's segment lengths (the camera's a and b)
        upper_arm_length, lower_arm_length = g.upper_arm, g.forearm

    r = _respond(ac, Cal(), cause, ca, g.s)  # type: ignore[arg-type]
    assert r.translation_m is not None
    w.observe(1.0, w._task.point_world  # type: ignore[union-attr]
                      + w.T_world_body[:3, :3] @ np.asarray(r.translation_m),
                      w._task.normal_world)  # type: ignore[union-attr]
    return cause, held()[0]


@pytest.mark.parametrize("cause", sorted(PROVOKER))
def test_one_window_response_resolves_each_arm_cause_at_its_target(cause: int) -> None:
    for height, sex in HEIGHTS:
        answered, after = _one_response(PROVOKER[cause], height, sex, "window")
        assert not after, (cause, height, answered, after)


def test_the_papers_one_joint_formulas_need_more_than_one_response() -> None:
    # Why the default changed: at the side and cross-body targets one paper response
    # leaves the forearm out (cause 4) for every height tested.
    for target in ("side", "across"):
        for height, sex in HEIGHTS:
            _, after = _one_response(target, height, sex, "paper")
            assert 4 in after, (target, height, after)


@pytest.mark.parametrize("target", ["side", "across", "pocket"])
def test_a_window_response_with_its_sign_flipped_makes_the_target_worse(
        target: str, monkeypatch: pytest.MonkeyPatch) -> None:
    from ergoglove.assistant import assistant as assistant_mod
    real = assistant_mod._respond

    def flipped(*a: object) -> object:
        r = real(*a)  # type: ignore[arg-type]
        return type(r)(translation_m=tuple(-v for v in r.translation_m))

    height, sex = HEIGHTS[1]
    _, right = _one_response(target, height, sex, "window")
    monkeypatch.setattr(assistant_mod, "_respond", flipped)
    _, wrong = _one_response(target, height, sex, "window")
    assert not right and wrong


@pytest.fixture(scope="module")
def low_across() -> tuple[StudyConfig, object]:
    from ergoglove.experiment import run_session

    # One box, not presented each (TaskSet.centred, as the demo): the box stays where
    # `low`'s responses put it, and `across` then needs more than the robot's 0.15 m
    # step and its workspace allow - the case whose bookkeeping this checks.
    cfg = StudyConfig(participants=1, trials=1, hold_s=3.0, seed=1,
                      tasks=full_tasks().centred(), targets=("low", "across"),
                      max_adjust_s=20.0, modes=("robot_assisted",))
    return cfg, run_session(SessionSpec(0, 0, "robot_assisted", 0, 1.79, "female"), cfg)


def test_the_study_reports_which_responses_the_robot_cut_down(low_across: tuple) -> None:
    from ergoglove.experiment import StudyResult, _was_clamped

    assert _was_clamped(("translation_clamped: |t| 0.27 m scaled to 0.150 m",))
    assert _was_clamped(("workspace_clamped: base y -0.1 -> -0.05 m",))
    assert not _was_clamped(("preempted: a newer command",)) and not _was_clamped(())
    cfg, res = low_across
    outs = [o for tr in res.targets for o in tr.outcomes]
    clamped = [c for tr in res.targets for c in tr.clamped]
    assert len(clamped) == len(outs) > 0 and any(clamped)  # across needs > 0.15 m
    pc = StudyResult(cfg, [res]).summary()["responses"]["robot_assisted"]["per_cause"]
    assert sum(a["accepted"] for a in pc.values()) == len(outs)
    four = pc["4"]
    assert four["accepted"] == sum(1 for o in outs if o[0] == 4)
    assert four["clamped"] == sum(1 for o, c in zip(outs, clamped, strict=True)
                                  if o[0] == 4 and c)


def test_recordings_from_before_the_whole_arm_rule_replay_with_the_papers() -> None:
    from ergoglove.pipeline import PipelineConfig

    assert PipelineConfig.from_json({"assistant": {"threshold": 2}}
                                    ).assistant.response_rule == "paper"
    now = PipelineConfig().to_json()
    assert PipelineConfig.from_json(now).assistant.response_rule == "window"


def test_the_docs_block_splits_restoration_by_target(low_across: tuple) -> None:
    from ergoglove.experiment import StudyResult, docs_block

    cfg, res = low_across
    pc = StudyResult(cfg, [res]).summary()["responses"]["robot_assisted"]["per_cause"]
    for k, a in pc.items():
        got = [sum(v[i] for v in a["by_target"].values()) for i in range(3)]
        assert got == [a["accepted"], a["restored"], a["clamped"]], k
    text = docs_block(StudyResult(cfg, [res]), "ergoglove experiment", 1.0)
    assert "Restored / accepted (cut down) per cause and target: " in text
    four = pc["4"]["by_target"]["across"]
    assert f"`across` {four[1]}/{four[0]} ({four[2]})" in text


def test_the_rule_is_a_setting() -> None:
    from ergoglove.config import defaults, load
    from ergoglove.experiment import study_configs, study_settings

    assert defaults().assistant_config().response_rule == "window"
    c = load(None, env={}, overrides={"assistant.response_rule": "paper"})
    assert c.assistant_config().response_rule == "paper"
    assert study_configs(StudyConfig(settings=study_settings(c)))[0].response_rule == "paper"
    with pytest.raises(ValueError, match="window, reference, paper"):
        load(None, env={}, overrides={"assistant.response_rule": "joint"})
