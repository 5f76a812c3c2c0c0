"""Stream and recording scorers, glove/skeleton fusion and the forearm keep-alive."""

from __future__ import annotations

import numpy as np
import pytest
import synth

from ergoglove import rula
from ergoglove.ergonomics.fusion import latest_index
from ergoglove.ergonomics.scoring import (
    Problem,
    ScoringConfig,
    StreamScorer,
    describe,
    score_recording,
)


@pytest.fixture(scope="module")
def calibrated():  # type: ignore[no-untyped-def]
    return synth.calibrate("right", seed=11)


def _pose(**kw):  # type: ignore[no-untyped-def]
    wrist = {k: kw.pop(k) for k in ("flexion_w", "deviation", "twist") if k in kw}
    if "flexion_w" in wrist:
        wrist["flexion"] = wrist.pop("flexion_w")
    return lambda t: (kw, wrist)


def _last(cal, glove, pose, duration=1.0, **kw):  # type: ignore[no-untyped-def]
    sc = StreamScorer(cal, **kw)
    frames = synth.run_stream(sc, synth.worker_events(glove, cal.arm, pose, duration))
    return frames[-1]


def test_calibration_posture_scores_all_ones(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _last(cal, glove, _pose(elbow=90.0))
    assert f.valid, describe(f.problems)
    s = f.scores
    assert (s.upper_arm, s.lower_arm, s.wrist, s.wrist_twist, s.posture_a) == (1, 1, 1, 1, 1)
    assert (s.neck, s.trunk, s.legs, s.posture_b, s.final, s.action_level) == (1, 1, 1, 1, 1, 1)


def test_known_pose_by_hand(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _last(cal, glove, _pose(flexion=50.0, elbow=120.0, flexion_w=20.0, deviation=12.0))
    assert f.valid, describe(f.problems)
    s = f.scores
    assert f.angles["upper_arm_flexion"] == pytest.approx(50.0, abs=1.0)
    assert float(f.wrist.flexion) == pytest.approx(20.0, abs=0.5)
    # step 1: 45-90 -> 3; step 2: >100 -> 2; step 3: >15 -> 3, deviated +1 -> 4.
    assert (s.upper_arm, s.lower_arm, s.wrist, s.wrist_twist) == (3, 2, 4, 1)
    assert s.posture_a == rula.table_a(3, 2, 4, 1) == 5
    # muscle 0, force 0 (0.9 kg): C(5, 1) = 4.
    assert s.wrist_arm == 5 and s.final == rula.table_c(5, 1) == 4
    assert s.action_level == 2


def test_adjustments_abduction_out_of_plane_and_twist(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _last(cal, glove, _pose(abduction=25.0, elbow=90.0, twist=60.0))
    assert f.scores.abducted and f.scores.upper_arm == 2
    assert f.scores.wrist_twist == 2 and f.scores.wrist_twist_near_end
    g = _last(cal, glove, _pose(yaw=25.0, elbow=90.0))
    assert g.scores.lower_arm_out_of_plane and g.scores.lower_arm == 2


def test_neck_and_trunk_steps(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _last(cal, glove, _pose(neck_flexion=15.0, trunk_flexion=30.0, elbow=90.0))
    assert f.scores.neck == 2 and f.scores.trunk == 3
    assert f.scores.posture_b == rula.table_b(2, 3, 1)


def test_stale_skeleton_is_not_scored(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    sc = StreamScorer(cal)
    sc.push_skeleton(synth.skeleton(timestamp=0.0))
    qh, qf = glove.reference_sample()
    f = sc.push_glove(0.5, qh, qf)
    assert Problem.SKELETON_STALE in f.problems and not f.valid
    assert f.scores.posture_a == 0 and f.scores.final == 0


def test_missing_glove_and_missing_skeleton(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = StreamScorer(cal).push_skeleton(synth.skeleton(timestamp=0.0))
    # Camera-only: the skeleton's steps are scored, the wrist is unknown (not implausible).
    assert Problem.NO_GLOVE in f.problems and Problem.WRIST_IMPLAUSIBLE not in f.problems
    assert not f.valid and f.scored and not f.wrist_known
    assert f.scores.upper_arm >= 1 and f.scores.lower_arm >= 1 and f.scores.wrist == 0
    g = StreamScorer(cal).push_glove(0.0, *glove.reference_sample())
    assert Problem.NO_SKELETON in g.problems


def test_bone_length_off_is_implausible(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _last(cal, glove, _pose(a=0.42, elbow=90.0))
    assert Problem.BONE_LENGTH in f.problems and not f.valid


def test_wrist_outside_human_range_is_implausible(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    f = _last(cal, glove, _pose(elbow=90.0, deviation=70.0))
    assert Problem.WRIST_IMPLAUSIBLE in f.problems and not f.valid


def test_forearm_imu_keeps_the_lower_arm_alive_for_a_bounded_time(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated

    def pose(t):  # type: ignore[no-untyped-def]
        return {"elbow": 90.0 + 30.0 * max(0.0, t - 1.0), "flexion": 10.0}, {}

    sc = StreamScorer(cal, ScoringConfig(forearm_keepalive_s=1.0))
    ev = synth.worker_events(glove, "right", pose, 3.0,
                             drop_at=lambda t: ("right_wrist",) if t >= 1.0 else ())
    frames = synth.run_stream(sc, ev)
    alive = [f for f in frames if 1.05 < f.t < 1.9]
    assert alive and all(f.wrist_from_imu and f.valid for f in alive)
    for f in alive:  # the elbow keeps moving and the IMU follows it
        truth = 90.0 + 30.0 * (f.skeleton_time - 1.0)
        assert f.angles["elbow_flexion"] == pytest.approx(truth, abs=1.5)
    late = [f for f in frames if f.t > 2.1]
    assert late and all(Problem.ARM_JOINTS_MISSING in f.problems for f in late)


def test_recording_equals_stream(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated

    def pose(t):  # type: ignore[no-untyped-def]
        return ({"flexion": 60 * np.sin(t), "elbow": 90 + 40 * np.sin(1.3 * t),
                 "abduction": 15 * np.sin(0.7 * t) + 5},
                {"flexion": 25 * np.sin(2 * t), "deviation": 12 * np.cos(t)})

    ev = synth.worker_events(glove, "right", pose, 4.0, noise_m=0.004,
                             rng=np.random.default_rng(1))
    stream = [f for f in synth.run_stream(StreamScorer(cal), ev) if f.glove_time == f.t]
    rec = score_recording(*synth.recording_arrays(ev), cal)
    assert len(rec) == len(stream)
    pa = np.array([f.scores.posture_a for f in stream])
    fin = np.array([f.scores.final for f in stream])
    np.testing.assert_array_equal(rec.scores.posture_a, pa)
    np.testing.assert_array_equal(rec.scores.final, fin)
    np.testing.assert_allclose(rec.angles.elbow_flexion,
                               [f.angles["elbow_flexion"] for f in stream], atol=1e-9)
    assert len(set(pa.tolist())) > 2  # the recording actually moves through scores
    at_skel = score_recording(*synth.recording_arrays(ev), cal, at="skeleton")
    assert len(at_skel) == 120


def test_recording_interpolation_and_bad_shapes(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    ev = synth.worker_events(glove, "right", lambda t: ({"elbow": 60 + 20 * t}, {}), 1.0)
    sk, tg, qh, qf = synth.recording_arrays(ev)
    rec = score_recording(sk, tg, qh, qf, cal, align="interpolate", smoothing=None)
    truth = 60 + 20 * tg
    ok = rec.valid & (tg <= sk.timestamp[-1])  # beyond the last frame it can only hold
    assert np.max(np.abs(rec.angles.elbow_flexion[ok] - truth[ok])) < 0.3
    with pytest.raises(ValueError, match="do not match"):
        score_recording(sk, tg, qh[:-1], qf, cal)


def test_latest_index() -> None:
    idx, age = latest_index([0.0, 1.0, 2.0], [-0.5, 0.0, 1.5, 3.0])
    np.testing.assert_array_equal(idx, [-1, 0, 1, 2])
    np.testing.assert_allclose(age[1:], [0.0, 0.5, 1.0])
    assert np.isinf(age[0])
    with pytest.raises(ValueError):
        latest_index([0.0, 0.0], [1.0])


def test_timestamps_must_increase(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    sc = StreamScorer(cal)
    sc.push_glove(1.0, *glove.reference_sample())
    with pytest.raises(ValueError, match="increase"):
        sc.push_glove(1.0, *glove.reference_sample())
