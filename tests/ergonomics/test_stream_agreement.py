"""The scalar per-frame path agrees with the vectorised one, frame for frame.

StreamScorer runs on plain floats (``scalar.py``); ReferenceStreamScorer and
score_recording run the vectorised functions.  Randomised workers (pose, noise, camera
placement, IMU mountings, arm, joints lost, gaps in either stream) go through both.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest
import synth

from ergoglove import rula
from ergoglove.assistant import Assistant, decide_recording
from ergoglove.assistant.causes import (
    CauseAngles,
    CauseThresholds,
    active_causes,
    active_causes_scalar,
)
from ergoglove.ergonomics import quat, scalar
from ergoglove.ergonomics.angles import ANGLE_NAMES, skeleton_angles
from ergoglove.ergonomics.filters import OneEuroConfig, OneEuroFilter, enforce_bone_lengths
from ergoglove.ergonomics.scoring import (
    ArmFrame,
    Problem,
    ReferenceStreamScorer,
    RulaScores,
    ScoringConfig,
    StreamScorer,
    score_recording,
)
from ergoglove.ergonomics.skeleton import JOINTS, Skeleton
from ergoglove.ergonomics.wrist import WristAngles


@pytest.fixture(scope="module", params=["right", "left"])
def calibrated(request):  # type: ignore[no-untyped-def]
    return synth.calibrate(request.param, seed=5 if request.param == "right" else 6)


def _random_events(cal, glove, seed: int, duration: float = 3.0, wrist_lost: bool = True):  # type: ignore[no-untyped-def]
    """A worker moving through random poses, with joints lost and stream gaps."""
    rng = np.random.default_rng(seed)
    ph = rng.uniform(0, 2 * np.pi, 8)
    amp = rng.uniform(0.5, 1.5, 8)

    def pose(t):  # type: ignore[no-untyped-def]
        sn = [math.sin(0.9 * (k + 1) * t + ph[k]) * amp[k] for k in range(8)]
        return ({"flexion": 50 * sn[0] + 20, "abduction": 20 * sn[1] + 5,
                 "elbow": 90 + 45 * sn[2], "yaw": 20 * sn[3],
                 "neck_flexion": 15 * sn[4], "trunk_flexion": 15 * sn[5],
                 "shoulder_raise": 8 * sn[6]},
                {"flexion": 30 * sn[7], "deviation": 15 * sn[0] * sn[1], "twist": 50 * sn[2]})

    arm = cal.arm
    lost = rng.uniform(0.5, duration - 1.0, 3)

    def drop(t):  # type: ignore[no-untyped-def]
        out: tuple[str, ...] = ()
        if wrist_lost and lost[0] <= t < lost[0] + 0.7:
            out += (f"{arm}_wrist",)  # forearm keep-alive
        if lost[1] <= t < lost[1] + 0.2:
            out += (f"{arm}_elbow",)
        if lost[2] <= t < lost[2] + 0.3:
            out += ("head", "left_ear", "right_ear")
        return out

    ev = synth.worker_events(glove, arm, pose, duration, noise_m=0.005, rng=rng,
                             drop_at=drop)
    # Gaps: the glove drops out for 0.2 s (stale), the camera for 0.3 s.
    g0, s0 = rng.uniform(0.5, duration - 0.5, 2)
    return [e for e in ev if not ((e[0] == "glove" and g0 <= e[1] < g0 + 0.2)
                                  or (e[0] == "skeleton" and s0 <= e[2].timestamp < s0 + 0.3))]


def _assert_frames_equal(a: ArmFrame, b: ArmFrame) -> None:
    assert (a.t, a.arm, a.skeleton_time, a.glove_time) == (b.t, b.arm, b.skeleton_time,
                                                           b.glove_time)
    assert a.problems == b.problems, (a.t, Problem(a.problems), Problem(b.problems))
    assert type(a.problems) is Problem and type(a.scores) is RulaScores
    assert a.scores == b.scores, a.t
    assert a.wrist_from_imu == b.wrist_from_imu
    assert list(a.angles) == list(b.angles)
    np.testing.assert_allclose([a.angles[k] for k in a.angles],
                               [b.angles[k] for k in b.angles], rtol=0, atol=1e-9)
    for f in ("flexion", "deviation", "twist"):
        x, y = getattr(a.wrist, f), getattr(b.wrist, f)
        assert type(x) is float and type(y) is float, (f, type(x), type(y))  # as angles
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)
    np.testing.assert_allclose([a.upper_arm_length_error, a.lower_arm_length_error],
                               [b.upper_arm_length_error, b.lower_arm_length_error],
                               rtol=0, atol=1e-12)
    assert a.valid == b.valid


# The same worker for both smoothing cases of a seed: built once (~0.3 s of CPU each).
_EVENTS: dict[tuple[str, int], list] = {}  # type: ignore[type-arg]


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("smoothing", [OneEuroConfig(), None])
def test_scalar_stream_equals_the_vectorised_reference(calibrated, seed, smoothing) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    key = (cal.arm, seed)
    if key not in _EVENTS:
        _EVENTS[key] = _random_events(cal, glove, seed)
    ev = _EVENTS[key]
    fast = synth.run_stream(StreamScorer(cal, smoothing=smoothing), ev)
    ref = synth.run_stream(ReferenceStreamScorer(cal, smoothing=smoothing), ev)
    assert len(fast) == len(ref)
    for a, b in zip(fast, ref, strict=True):
        _assert_frames_equal(a, b)
    # The run goes through the cases that matter.
    probs = Problem(0)
    for f in fast:
        probs |= f.problems
    assert any(f.wrist_from_imu for f in fast)
    assert Problem.GLOVE_STALE in probs and Problem.SKELETON_STALE in probs
    assert Problem.NECK_TRUNK_MISSING in probs and Problem.ARM_JOINTS_MISSING in probs
    assert len({f.scores.posture_a for f in fast}) > 3


def test_scalar_stream_equals_reference_on_edge_inputs(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    cfg = ScoringConfig(neck_twisted_if_unmeasured=True, arm_supported=True)
    fast, ref = StreamScorer(cal, cfg), ReferenceStreamScorer(cal, cfg)
    qh, qf = glove.reference_sample(flexion=10.0)
    frames = []
    for sc in (fast, ref):
        out = [sc.push_glove(0.0, qh, qf)]  # no skeleton yet
        sk = synth.skeleton(timestamp=0.01, arm=cal.arm, flexion=30.0)
        out.append(sc.push_skeleton(sk))
        # no ears (15-joint source), a mirrored frame, elbow on the shoulder
        out.append(sc.push_skeleton(synth.skeleton(timestamp=0.05, arm=cal.arm,
                                                   drop=("left_ear", "right_ear"))))
        m = synth.skeleton(timestamp=0.08, arm=cal.arm)
        out.append(sc.push_skeleton(Skeleton(m.positions, timestamp=0.08, up=m.up,
                                             mirrored=True)))
        p = m.positions.copy()
        p[JOINTS.index(f"{cal.arm}_elbow")] = p[JOINTS.index(f"{cal.arm}_shoulder")]
        out.append(sc.push_skeleton(Skeleton(p, timestamp=0.1, up=m.up)))
        out.append(sc.push_glove(0.11, list(map(float, qh)), tuple(map(float, qf))))
        frames.append(out)
    for a, b in zip(*frames, strict=True):
        _assert_frames_equal(a, b)


@pytest.mark.parametrize("seed", range(3))
def test_scalar_stream_equals_score_recording(calibrated, seed) -> None:  # type: ignore[no-untyped-def]
    """Randomised version of test_scoring's recording-vs-stream check (frames rebuilt
    from the forearm IMU excluded: the recording learns their heading offline)."""
    cal, glove = calibrated
    ev = _random_events(cal, glove, 100 + seed)
    stream = [f for f in synth.run_stream(StreamScorer(cal), ev) if f.glove_time == f.t]
    rec = score_recording(*synth.recording_arrays(ev), cal)
    assert len(rec) == len(stream)
    keep = ~rec.wrist_from_imu & np.array([not f.wrist_from_imu for f in stream])
    for name in [f.name for f in fields(RulaScores)]:
        got = np.array([getattr(f.scores, name) for f in stream])
        np.testing.assert_array_equal(getattr(rec.scores, name)[keep], got[keep], name)
    np.testing.assert_array_equal(rec.problems[keep],
                                  np.array([int(f.problems) for f in stream])[keep])
    for name in ANGLE_NAMES:
        np.testing.assert_allclose(getattr(rec.angles, name)[keep],
                                   np.array([f.angles[name] for f in stream])[keep],
                                   rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.wrist.flexion, [float(f.wrist.flexion) for f in stream],
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_stream_assistant_equals_decide_recording(calibrated, seed) -> None:  # type: ignore[no-untyped-def]
    cal, glove = calibrated
    # Without the keep-alive: the recording learns its heading offline, so frames rebuilt
    # from the IMU differ slightly by design.
    ev = _random_events(cal, glove, 200 + seed, duration=8.0, wrist_lost=False)
    frames = [f for f in synth.run_stream(StreamScorer(cal), ev) if f.glove_time == f.t]
    a = Assistant(cal)
    stream = []
    for f in frames:
        ex = a.executing
        if ex is not None and f.t > ex.t + 1.0:
            a.done(ex.id)
        d = a.update(f)
        if d is not None:
            stream.append(d)
    rec = score_recording(*synth.recording_arrays(ev), cal)
    assert stream and not np.any(rec.wrist_from_imu)
    vec = decide_recording(rec, cal, execution_s=1.0)
    assert [(d.id, d.cause, d.t) for d in vec] == [(d.id, d.cause, d.t) for d in stream]
    for dv, ds in zip(vec, stream, strict=True):
        assert dv.arm == ds.arm
        assert dv.why.angles == pytest.approx(ds.why.angles, abs=1e-9)
        assert dv.why.scores == ds.why.scores
        assert dv.why.active_causes == ds.why.active_causes
        assert (dv.why.arm_score, dv.why.threshold) == (ds.why.arm_score, ds.why.threshold)
        assert dv.why.arm_score == ds.why.scores["posture_a"] >= ds.why.threshold
        assert dv.why.persisted_s == pytest.approx(ds.why.persisted_s, abs=0.02)  # a sample
        for f in ("translation_m", "rotation_axis", "rotation_deg"):
            a, b = getattr(dv.response, f), getattr(ds.response, f)
            assert (a is None) == (b is None), f
            if a is not None:
                assert np.asarray(a) == pytest.approx(np.asarray(b), abs=1e-9), f


# --------------------------------------------------------------------------- kernels


def test_kernels_match_the_vectorised_functions() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        a, b = synth.random_quat(rng), synth.random_quat(rng)
        assert scalar.qmul(tuple(a), tuple(b)) == pytest.approx(quat.qmul(a, b), abs=1e-15)
        v = rng.normal(size=3)
        assert scalar.qrotate(tuple(a), tuple(v)) == pytest.approx(quat.qrotate(a, v),
                                                                   abs=1e-14)
        q = rng.normal(size=4)
        q = q / np.linalg.norm(q) * 1.004
        assert scalar.unit_quaternion(q, "q") == pytest.approx(quat.as_quaternions(q),
                                                               abs=1e-15)
    for bad, msg in ((np.array([np.nan, 0, 0, 1.0]), "NaN"), ([1.1, 0.0, 0.0, 0.0], "unit"),
                     (np.zeros(3), "shape")):
        with pytest.raises(ValueError, match=msg):
            scalar.unit_quaternion(bad, "q")
    assert scalar.unit_quaternion(np.tile([1.0, 0, 0, 0], (2, 1)), "q") is None
    assert scalar.unit_quaternion([1, 0, 0, 0], "q") == (1.0, 0.0, 0.0, 0.0)


def test_one_euro_scalar_equals_the_array_filter() -> None:
    rng = np.random.default_rng(4)
    cfg = OneEuroConfig(min_cutoff_hz=0.7, beta=3.0, d_cutoff_hz=1.3)
    fa, fs = OneEuroFilter(cfg), scalar.ScalarOneEuro(cfg)
    x = rng.normal(size=12)
    for i in range(200):
        x = x + rng.normal(scale=0.05, size=12)
        xi = x.copy()
        if 50 <= i < 60:
            xi[3] = np.nan  # lost, then restarts
        t = i / 30 + rng.uniform(0, 0.01)
        np.testing.assert_allclose(fs(t, xi.tolist()), fa(t, xi), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="increase"):
        fs(0.0, x.tolist())


def test_arm_angles_and_bone_lengths_match(calibrated) -> None:  # type: ignore[no-untyped-def]
    cal, _ = calibrated
    rng = np.random.default_rng(5)
    s = 1 if cal.arm == "right" else -1
    idx = scalar.stream_joint_indices(cal.arm)
    for _ in range(30):
        r = synth.random_rotation(rng)
        sk = synth.skeleton(rotation=r, translation=rng.normal(size=3), arm=cal.arm,
                            flexion=rng.uniform(-60, 150), abduction=rng.uniform(-30, 60),
                            elbow=rng.uniform(0, 150), yaw=rng.uniform(-40, 40),
                            neck_flexion=rng.uniform(-20, 30), head_turn=rng.uniform(-40, 40))
        sk = Skeleton(sk.positions + rng.normal(scale=0.01, size=sk.positions.shape),
                      up=sk.up)
        p = [sk.positions.ravel().tolist()[i] for i in idx]
        err = scalar.enforce_bone_lengths(p, s, 0.3, 0.26)
        sk2, rep = enforce_bone_lengths(sk, cal.arm, {"upper_arm": 0.3, "lower_arm": 0.26})
        assert err == pytest.approx((float(rep.upper_arm), float(rep.lower_arm)), abs=1e-14)
        ang, sag = scalar.arm_angles(p, s, tuple(sk.up.tolist()))
        ref = skeleton_angles(sk2, cal.arm)
        assert ang == pytest.approx([float(getattr(ref, k)) for k in scalar.ARM_ANGLE_FIELDS],
                                    abs=1e-9)
        assert sag == bool(ref.sagittal_defined)


def test_field_orders_and_tables_are_shared() -> None:
    assert scalar.ARM_ANGLE_FIELDS == ANGLE_NAMES + (
        "upper_arm_length", "lower_arm_length", "wrist_from_midline_m", "shoulder_from_midline_m")
    assert np.array_equal(np.array(rula.TABLE_A_ROWS), rula.TABLE_A)
    assert np.array_equal(np.array(rula.TABLE_B_ROWS), rula.TABLE_B)
    assert np.array_equal(np.array(rula.TABLE_C_ROWS), rula.TABLE_C)


def test_frozen_builder_equals_the_constructor() -> None:
    build = scalar.frozen_builder(WristAngles)
    assert build(1.0, 2.0, 3.0) == WristAngles(1.0, 2.0, 3.0)  # type: ignore[arg-type]
    with pytest.raises(TypeError):  # a missing field, as with the constructor
        build(1.0, 2.0)
    with pytest.raises(TypeError):
        WristAngles(1.0, 2.0)  # type: ignore[call-arg]
    assert list(vars(build(1.0, 2.0, 3.0))) == ["flexion", "deviation", "twist"]
    with pytest.raises(TypeError):
        scalar.frozen_builder(Skeleton)  # has __post_init__


def test_active_causes_scalar_equals_the_array_form() -> None:
    rng = np.random.default_rng(6)
    th = CauseThresholds()
    vals = rng.uniform(-40, 130, size=(500, 6))
    # exactly on the window's edges, and NaN
    vals[:6] = [[20.0, 10.0, 60.0, -10.0, 5.0, 10.0], [-20.0, 10.0, 100.0, 10.0, -5.0, -10.0],
                [np.nan] * 6, [20.0001, 10.0001, 59.9, 10.001, 5.001, 10.001],
                [0, 0, 90, 0, 0, 0], [-20.0001, -11, 100.0001, -10.001, -5.001, -10.001]]
    arr = active_causes(CauseAngles(*vals.T), th)
    for row, want in zip(vals, arr, strict=True):
        assert active_causes_scalar(*row.tolist(), th) == tuple(want.tolist())
