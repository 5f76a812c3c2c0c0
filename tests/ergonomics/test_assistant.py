"""Assistant: the six responses, priority, threshold, transient filter, execution,
stale / NaN / implausible input, and the vectorised form."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import synth

from ergoglove.assistant import (
    PRIORITY,
    Assistant,
    AssistantConfig,
    Cause,
    CauseAngles,
    decide_recording,
    response,
)
from ergoglove.assistant.causes import CauseThresholds, active_causes
from ergoglove.ergonomics.scoring import Problem, StreamScorer, score_recording


@pytest.fixture(scope="module")
def calibrated():  # type: ignore[no-untyped-def]
    return synth.calibrate("right", seed=21)


def _ca(**kw: float) -> CauseAngles:
    base = {"alpha_s": 0.0, "alpha_c": 0.0, "beta_s": 90.0, "beta_t": 0.0,
            "wrist_flexion": 0.0, "wrist_up": 0.0}
    base.update(kw)
    return CauseAngles(**{k: np.asarray(v) for k, v in base.items()})  # type: ignore[arg-type]


A, B, L = 0.3, 0.25, 0.39


def _resp(cause: Cause, s: int = 1, **kw: float):  # type: ignore[no-untyped-def]
    return response(cause, _ca(**kw), upper_arm_length=A, lower_arm_length=B,
                    hand_tool_length=L, s=s)


def test_responses_by_hand() -> None:
    # 1: 40 deg flexion: towards the person and down by the elbow's rise.
    t = _resp(Cause.UPPER_ARM_SAGITTAL, alpha_s=40.0).translation_m
    assert t == pytest.approx((0.0, -A * math.sin(math.radians(40)),
                               -A * (1 - math.cos(math.radians(40)))))
    # ... and extension (-30) moves it away (positive y), still down.
    t = _resp(Cause.UPPER_ARM_SAGITTAL, alpha_s=-30.0).translation_m
    assert t[1] == pytest.approx(A * 0.5) and t[2] < 0
    # 2: abducted 30 deg, right arm: to the left (-x) and down; left arm: to the right.
    t = _resp(Cause.UPPER_ARM_CORONAL, alpha_c=30.0).translation_m
    assert t == pytest.approx((-A * 0.5, 0.0, -A * (1 - math.cos(math.radians(30)))))
    assert _resp(Cause.UPPER_ARM_CORONAL, s=-1, alpha_c=30.0).translation_m[0] == (
        pytest.approx(A * 0.5))
    # 3: the paper's formula; 90 deg is no move, 120 deg moves down and away.
    assert _resp(Cause.LOWER_ARM_SAGITTAL, beta_s=90.0).translation_m == pytest.approx((0, 0, 0))
    t = _resp(Cause.LOWER_ARM_SAGITTAL, beta_s=120.0).translation_m
    assert t == pytest.approx((0.0, B * (1 - math.sin(math.radians(120))), B * -0.5))
    t = _resp(Cause.LOWER_ARM_SAGITTAL, beta_s=30.0).translation_m
    assert t == pytest.approx((0.0, B * 0.5, B * math.cos(math.radians(30))))
    # 4: forearm 30 deg out to the side: away from the person, towards the midline.
    t = _resp(Cause.LOWER_ARM_TRANSVERSAL, beta_t=30.0).translation_m
    assert t == pytest.approx((-B * 0.5, B * (1 - math.cos(math.radians(30))), 0.0))
    # 5: a rotation about body z, opposite to the hand's turn.
    r = _resp(Cause.WRIST_TRANSVERSAL, wrist_flexion=20.0)
    assert r.translation_m is None and r.rotation_axis == (0.0, 0.0, 1.0)
    assert r.rotation_deg == pytest.approx(-20.0)
    assert _resp(Cause.WRIST_TRANSVERSAL, s=-1, wrist_flexion=20.0).rotation_deg == (
        pytest.approx(20.0))
    # 6: hand bent up 15 deg: workpiece down (and a little away).
    t = _resp(Cause.WRIST_SAGITTAL, wrist_up=15.0).translation_m
    assert t == pytest.approx((0.0, L * (1 - math.cos(math.radians(15))),
                               -L * math.sin(math.radians(15))))


def test_cause_conditions_and_boundaries() -> None:
    th = CauseThresholds()
    on = active_causes(_ca(alpha_s=20.0, alpha_c=10.0, beta_s=60.0, beta_t=-10.0,
                           wrist_flexion=5.0, wrist_up=10.0), th)
    assert not on.any()  # exactly on the window's edge is inside
    on = active_causes(_ca(alpha_s=-21.0, alpha_c=11.0, beta_s=101.0, beta_t=-11.0,
                           wrist_flexion=-6.0, wrist_up=-11.0), th)
    assert on.all()


def test_priority_order() -> None:
    assert [int(c) for c in PRIORITY] == [2, 4, 5, 6, 1, 3]


def _frames(cal, glove, pose_at, duration, **kw):  # type: ignore[no-untyped-def]
    sc = StreamScorer(cal)
    return synth.run_stream(sc, synth.worker_events(glove, cal.arm, pose_at, duration, **kw))


def _run(assistant, frames, done_after=None):  # type: ignore[no-untyped-def]
    out = []
    for f in frames:
        ex = assistant.executing
        if ex is not None and done_after is not None and f.t > ex.t + done_after:
            assistant.done(ex.id)
        d = assistant.update(f)
        if d is not None:
            out.append(d)
    return out


def _step(at: float, before: dict, after: dict, wrist_after: dict | None = None):  # type: ignore[no-untyped-def]
    def pose(t):  # type: ignore[no-untyped-def]
        if t < at:
            return {"elbow": 90.0, **before}, {}
        return {"elbow": 90.0, **after}, (wrist_after or {})
    return pose


def test_transient_filter_ignores_short_excursions(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated

    def pose(t):  # type: ignore[no-untyped-def]
        # Out of the window (40 deg flexion) for 0.8 s at a time, back in for 0.5 s.
        return {"elbow": 90.0, "flexion": 40.0 if (t % 1.3) < 0.8 else 0.0}, {}

    frames = _frames(cal, glove, pose, 6.0)
    assert _run(Assistant(cal), frames) == []
    # With a shorter transient the same excursions do trigger.
    got = _run(Assistant(cal, AssistantConfig(transient_s=0.5)), frames)
    assert got and got[0].cause is Cause.UPPER_ARM_SAGITTAL


def test_decision_after_the_transient_with_why(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    frames = _frames(cal, glove, _step(1.0, {}, {"flexion": 40.0}), 3.0)
    # the paper's formula (the default window rule: tests/experiment/test_window_response.py)
    ds = _run(Assistant(cal, AssistantConfig(response_rule="paper")), frames)
    assert len(ds) == 1  # executing: nothing more until done
    d = ds[0]
    assert d.cause is Cause.UPPER_ARM_SAGITTAL
    assert d.t == pytest.approx(2.0, abs=0.05)
    assert d.why.angles["alpha_s"] == pytest.approx(40.0, abs=1.5)
    assert d.why.scores["upper_arm"] == 2 and d.why.arm_score >= 2
    assert d.why.persisted_s >= 1.0
    a = cal.upper_arm_length
    al = math.radians(d.why.angles["alpha_s"])
    assert d.response.translation_m == pytest.approx((0.0, -a * math.sin(al),
                                                      -a * (1 - math.cos(al))))
    assert "arm score" in d.why.text()


def test_priority_coronal_before_wrist_before_sagittal(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    frames = _frames(cal, glove, _step(1.0, {}, {"flexion": 40.0, "abduction": 25.0},
                                       {"flexion": 20.0}), 3.0)
    d = _run(Assistant(cal), frames)[0]
    assert d.cause is Cause.UPPER_ARM_CORONAL
    assert set(d.why.active_causes) >= {Cause.UPPER_ARM_CORONAL, Cause.WRIST_TRANSVERSAL,
                                        Cause.UPPER_ARM_SAGITTAL}
    # The wrist bends a little before the arm rises: both established -> wrist first.
    def pose(t):  # type: ignore[no-untyped-def]
        return ({"elbow": 90.0, "flexion": 40.0 if t >= 1.0 else 0.0},
                {"flexion": 20.0 if t >= 0.9 else 0.0})

    d = _run(Assistant(cal), _frames(cal, glove, pose, 3.0))[0]
    assert d.cause is Cause.WRIST_TRANSVERSAL
    assert Cause.UPPER_ARM_SAGITTAL in d.why.active_causes


def test_executing_blocks_until_done_then_transient_again(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    frames = _frames(cal, glove, _step(0.5, {}, {"flexion": 40.0}), 8.0)
    ds = _run(Assistant(cal), frames, done_after=2.0)
    assert len(ds) >= 2
    gap = ds[1].t - ds[0].t
    assert gap >= 3.0 - 0.05  # 2 s executing + 1 s transient afresh
    a = Assistant(cal)
    with pytest.raises(ValueError, match="not executing"):
        a.done(1)


def test_threshold_is_settable(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    frames = _frames(cal, glove, _step(0.5, {}, {"flexion": 30.0}), 3.0)  # arm score 2
    assert _run(Assistant(cal), frames)
    assert _run(Assistant(cal, AssistantConfig(threshold=3)), frames) == []
    with pytest.raises(ValueError):
        AssistantConfig(threshold=0)


def test_no_decision_from_stale_input(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    frames = _frames(cal, glove, _step(0.0, {}, {"flexion": 40.0}), 3.0)
    a = Assistant(cal)
    for f in frames:
        assert a.update(f, now=f.t + 0.5) is None  # half a second late every time
    assert "stale" in a.status


def test_no_decision_from_nan_or_implausible_input(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    frames = _frames(cal, glove, _step(0.0, {}, {"flexion": 40.0}), 3.0)
    a = Assistant(cal)
    nan_angles = {**frames[0].angles, "upper_arm_flexion": float("nan")}
    for f in frames:
        assert a.update(replace(f, angles=nan_angles)) is None
    assert "NaN" in a.status
    a = Assistant(cal)
    for f in frames:
        assert a.update(replace(f, problems=f.problems | Problem.BONE_LENGTH)) is None
    assert "BONE_LENGTH" in a.status
    # Camera loses the arm for good: no decisions at all.
    frames = _frames(cal, glove, _step(0.0, {}, {"flexion": 40.0}), 3.0,
                     drop_at=lambda t: ("right_elbow", "right_wrist"))
    assert _run(Assistant(cal), frames) == []


def test_bad_frame_resets_the_transient(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    frames = _frames(cal, glove, _step(0.0, {}, {"flexion": 40.0}), 3.0)
    a = Assistant(cal)
    out = []
    for f in frames:
        if 0.9 < f.t < 0.92:
            f = replace(f, problems=f.problems | Problem.BONE_LENGTH)
        d = a.update(f)
        if d:
            out.append(d)
    assert out and out[0].t > 1.9  # had to persist a full second after the bad frame


def test_vectorised_decisions_equal_the_stream(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated

    def pose(t):  # type: ignore[no-untyped-def]
        ph = int(t // 2.5) % 4
        body = [{"flexion": 40.0}, {"abduction": 25.0}, {"yaw": 25.0}, {}][ph]
        wrist = [{}, {}, {}, {"flexion": 25.0}][ph]
        return {"elbow": 90.0, **body}, wrist

    ev = synth.worker_events(glove, "right", pose, 12.0, noise_m=0.002,
                             rng=np.random.default_rng(2))
    frames = [f for f in synth.run_stream(StreamScorer(cal), ev) if f.glove_time == f.t]
    stream = _run(Assistant(cal), frames, done_after=1.5)
    rec = score_recording(*synth.recording_arrays(ev), cal)
    vec = decide_recording(rec, cal, execution_s=1.5)
    assert [d.cause for d in vec] == [d.cause for d in stream]
    assert [d.t for d in vec] == pytest.approx([d.t for d in stream])
    assert {d.cause for d in vec} >= {Cause.UPPER_ARM_SAGITTAL, Cause.UPPER_ARM_CORONAL,
                                      Cause.LOWER_ARM_TRANSVERSAL, Cause.WRIST_TRANSVERSAL}
    for dv, ds in zip(vec, stream, strict=True):
        if dv.response.translation_m is not None:
            assert dv.response.translation_m == pytest.approx(ds.response.translation_m)


def test_wrong_arm_frame_raises(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _frames(cal, glove, _step(0.0, {}, {}), 0.1)[-1]
    with pytest.raises(ValueError, match="arm"):
        Assistant(cal).update(replace(f, arm="left"))


# --------------------------------------------------------------------------- hysteresis


def _edge(lo: float, hi: float, period: float = 0.8):  # type: ignore[no-untyped-def]
    """An elbow that flips between ``lo`` and ``hi`` every half period (a person on the
    60 deg edge of the window, seen through a jittering camera)."""
    def pose(t):  # type: ignore[no-untyped-def]
        return {"elbow": lo if (t % period) < period / 2 else hi}, {}
    return pose


def test_narrowed_window_caps_each_edge() -> None:
    w = CauseThresholds().narrowed(3.0)
    assert (w.upper_arm_sagittal_deg, w.abduction_deg, w.elbow_min_deg, w.elbow_max_deg,
            w.forearm_lateral_deg, w.wrist_deviation_deg) == (17.0, 7.0, 63.0, 97.0, 7.0, 7.0)
    assert w.wrist_flexion_deg == 2.5  # a 5 deg neutral band keeps half of itself
    assert CauseThresholds().narrowed(0.0) == CauseThresholds()
    assert CauseThresholds(abduction_deg=0.0).narrowed(3.0).abduction_deg == 0.0
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="hysteresis"):
            AssistantConfig(hysteresis_deg=bad)


def test_elbow_flickering_on_the_edge_is_answered_with_hysteresis(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    frames = _frames(cal, glove, _edge(57.0, 61.5), 5.0)
    beta = np.array([f.angles["elbow_flexion"] for f in frames])
    scores = np.array([f.arm_score for f in frames])
    # The worksheet itself flickers: in the window half the time, out the other half.
    assert beta.min() < 58 and beta.max() > 61 and {1, 2} <= set(scores.tolist())
    # The paper's rules never see the cause hold for a second ...
    assert _run(Assistant(cal, AssistantConfig(hysteresis_deg=0.0)), frames) == []
    # ... with the hysteresis the cause holds (61.5 is inside 60 + 3) and is answered.
    got = _run(Assistant(cal), frames)
    assert got and got[0].cause is Cause.LOWER_ARM_SAGITTAL
    assert got[0].why.arm_score >= 2  # issued on a frame at the threshold
    assert 1.0 <= got[0].t < 2.0 and got[0].why.persisted_s >= 1.0


def test_returning_well_inside_the_window_releases_the_cause(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    # 66 deg is more than the 3 deg margin inside: each return releases the cause.
    frames = _frames(cal, glove, _edge(57.0, 66.0), 5.0)
    assert _run(Assistant(cal), frames) == []
    # A wider margin holds it again.
    got = _run(Assistant(cal, AssistantConfig(hysteresis_deg=8.0)), frames)
    assert got and got[0].cause is Cause.LOWER_ARM_SAGITTAL


@pytest.mark.parametrize("h", [0.0, 3.0, 8.0])
def test_vectorised_equals_the_stream_on_a_jittering_edge(  # type: ignore[no-untyped-def]
        calibrated, h: float, monkeypatch: pytest.MonkeyPatch) -> None:
    cal, glove = calibrated
    rng = np.random.default_rng(int(h) + 5)

    def pose(t):  # type: ignore[no-untyped-def]
        # An elbow wobbling across the 60 deg edge on a slow drift, and a wrist doing the
        # same over its neutral band, under camera noise: every hold / release path.
        elbow = 61.0 + 2.5 * math.sin(2 * math.pi * t / 0.9) + 4.0 * math.sin(
            2 * math.pi * t / 9.0)
        flexion = 4.5 + 2.0 * math.sin(2 * math.pi * t / 0.7) + 2.0 * math.sin(
            2 * math.pi * t / 5.3)
        return {"elbow": elbow}, {"flexion": flexion}

    ev = synth.worker_events(glove, "right", pose, 16.0, noise_m=0.004, rng=rng)
    frames = [f for f in synth.run_stream(StreamScorer(cal), ev) if f.glove_time == f.t]
    cfg = AssistantConfig(hysteresis_deg=h)
    stream = _run(Assistant(cal, cfg), frames, done_after=1.2)
    rec = score_recording(*synth.recording_arrays(ev), cal)
    vec = decide_recording(rec, cal, cfg, execution_s=1.2)
    assert len(stream) >= (2 if h == 0 else 5)  # the margin answers more of the wobble
    assert [(d.cause, d.why.active_causes) for d in vec] == [
        (d.cause, d.why.active_causes) for d in stream]
    assert [d.t for d in vec] == pytest.approx([d.t for d in stream])
    assert [d.why.persisted_s for d in vec] == pytest.approx([d.why.persisted_s for d in stream])
    # The search in growing prefixes finds the same decisions from any first width.
    import ergoglove.assistant.assistant as impl
    monkeypatch.setattr(impl, "_SEARCH_FRAMES", 3)
    again = decide_recording(rec, cal, cfg, execution_s=1.2)
    assert [(d.t, d.cause) for d in again] == [(d.t, d.cause) for d in vec]
