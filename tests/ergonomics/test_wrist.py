"""Wrist angles from two IMUs: ISB decomposition, mounting independence, signs."""

from __future__ import annotations

import numpy as np
import pytest
import synth
from hypothesis import given, settings
from hypothesis import strategies as st

from ergoglove.ergonomics import quat
from ergoglove.ergonomics.wrist import (
    WristAngles,
    WristCalibrationError,
    WristModel,
    WristRulaConfig,
    forearm_mounting,
    jcs_angles,
    jcs_rotation,
    relative_orientation,
    wrist_rula_inputs,
)


def _model(glove: synth.Glove, arm: str) -> WristModel:
    qh, qf = glove.reference_sample()
    _, qf_hang = glove.hanging_sample()
    return WristModel(relative_orientation(qh, qf), forearm_mounting(qf, qf_hang, arm), arm)


@given(st.floats(-80, 80), st.floats(-60, 60), st.floats(-80, 80))
def test_jcs_round_trip(a: float, b: float, g: float) -> None:
    got = jcs_angles(jcs_rotation(a, b, g))
    np.testing.assert_allclose(got, (a, b, g), atol=1e-9)


def test_jcs_single_axis_by_hand() -> None:
    # 30 deg about Z only: R[0,1] = -sin 30, R[1,1] = cos 30.
    r = jcs_rotation(30, 0, 0)
    assert r[0, 1] == pytest.approx(-0.5)
    assert jcs_angles(r) == pytest.approx((30, 0, 0))


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize("seed", range(8))
def test_random_mountings_do_not_change_the_result(arm: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    pose_f = synth.forearm_segment(synth.unit(np.array([0.3, 0.8, -0.2])), 1 if arm == "right"
                                   else -1)
    results = []
    for _ in range(4):  # four different ways of strapping on the same glove
        g = synth.Glove(rng, arm, heading=float(rng.uniform(-180, 180)))
        m = _model(g, arm)
        qh, qf = g.sample(pose_f, flexion=25.0, deviation=-8.0, twist=12.0)
        w = m.angles(qh, qf)
        results.append((float(w.flexion), float(w.deviation), float(w.twist)))
    np.testing.assert_allclose(results, [results[0]] * 4, atol=1e-8)
    np.testing.assert_allclose(results[0], (25.0, -8.0, 12.0), atol=1e-8)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_known_synthetic_motions_within_half_a_degree(arm: str) -> None:
    rng = np.random.default_rng(42)
    g = synth.Glove(rng, arm)
    m = _model(g, arm)
    s = 1 if arm == "right" else -1
    t = np.linspace(0, 4, 400)
    flex = 50 * np.sin(2 * np.pi * 0.5 * t)
    dev = 20 * np.sin(2 * np.pi * 0.3 * t + 1.0) - 5
    tw = 30 * np.sin(2 * np.pi * 0.2 * t)
    qh, qf = [], []
    for i in range(t.size):
        f_dir = synth.unit(np.array([0.2 * np.sin(t[i]), 1.0, -0.3 * np.cos(t[i])]))
        h, f = g.sample(synth.forearm_segment(f_dir, s), float(flex[i]), float(dev[i]),
                        float(tw[i]))
        # 14-bit quaternion quantisation of the BNO055.
        qh.append(np.round(h * 2**14) / 2**14)
        qf.append(np.round(f * 2**14) / 2**14)
    w = m.angles(np.array(qh), np.array(qf))
    assert np.max(np.abs(w.flexion - flex)) < 0.5
    assert np.max(np.abs(w.deviation - dev)) < 0.5
    assert np.max(np.abs(w.twist - tw)) < 0.5


def test_physical_signs_right_hand_in_the_welding_grip() -> None:
    """Calibration posture: forearm forward (+y), thumb up (+z), palm facing left (-x)."""
    rng = np.random.default_rng(3)
    g = synth.Glove(rng, "right")
    m = _model(g, "right")
    seg = synth.forearm_segment(np.array([0.0, 1.0, 0.0]), 1)

    def hand_turned(axis: list[float], deg: float) -> WristAngles:
        # Turn the hand segment about a body axis through the wrist, forearm fixed.
        rq = quat.from_axis_angle(np.array(axis), np.radians(deg))
        hand_seg = quat.qmul(rq, seg)
        world = g.world
        qf = quat.qmul(quat.qmul(world, seg), g.m_f)
        qh = quat.qmul(quat.qmul(world, hand_seg), g.m_h)
        return m.angles(qh, qf)

    # Fingers swing towards the palm (to the left, counter-clockwise from above): flexion.
    w = hand_turned([0, 0, 1], 20)
    assert w.flexion == pytest.approx(20.0, abs=1e-6)
    assert w.deviation == pytest.approx(0.0, abs=1e-6)
    # Fingers tip down (towards the little finger): ulnar deviation, positive; "down".
    w = hand_turned([1, 0, 0], -15)
    assert w.deviation == pytest.approx(15.0, abs=1e-6)
    assert w.sagittal_up == pytest.approx(-15.0, abs=1e-6)
    # Thumb turning towards the midline, palm towards the floor: pronation, positive.
    w = hand_turned([0, 1, 0], -30)
    assert w.twist == pytest.approx(30.0, abs=1e-6)
    # The other way the palm faces up: supination, negative.
    assert hand_turned([0, 1, 0], 30).twist == pytest.approx(-30.0, abs=1e-6)


def test_physical_signs_left_hand_match_the_right() -> None:
    rng = np.random.default_rng(4)
    g = synth.Glove(rng, "left")
    m = _model(g, "left")
    seg = synth.forearm_segment(np.array([0.0, 1.0, 0.0]), -1)
    rq = quat.from_axis_angle(np.array([0, 0, 1.0]), np.radians(-20))  # fingers to the right
    qf = quat.qmul(quat.qmul(g.world, seg), g.m_f)
    qh = quat.qmul(quat.qmul(g.world, quat.qmul(rq, seg)), g.m_h)
    assert m.angles(qh, qf).flexion == pytest.approx(20.0, abs=1e-6)
    rq = quat.from_axis_angle(np.array([1.0, 0, 0]), np.radians(-15))  # fingers down
    qh = quat.qmul(quat.qmul(g.world, quat.qmul(rq, seg)), g.m_h)
    assert m.angles(qh, qf).deviation == pytest.approx(15.0, abs=1e-6)


def test_reference_is_removed() -> None:
    rng = np.random.default_rng(5)
    g = synth.Glove(rng, "right")
    m = _model(g, "right")
    qh, qf = g.reference_sample()
    w = m.angles(qh, qf)
    assert (w.flexion, w.deviation, w.twist) == pytest.approx((0, 0, 0), abs=1e-8)


def test_two_postures_must_be_perpendicular() -> None:
    rng = np.random.default_rng(6)
    g = synth.Glove(rng, "right")
    _, qf = g.reference_sample()
    with pytest.raises(WristCalibrationError, match="deg apart"):
        forearm_mounting(qf, qf, "right")


def test_bad_quaternions_raise() -> None:
    with pytest.raises(ValueError, match="unit"):
        relative_orientation([2.0, 0, 0, 0], [1.0, 0, 0, 0])
    with pytest.raises(ValueError, match="NaN"):
        relative_orientation([np.nan, 0, 0, 0], [1.0, 0, 0, 0])
    with pytest.raises(ValueError, match="shape"):
        relative_orientation([1.0, 0, 0], [1.0, 0, 0, 0])


def test_rula_mapping_in_the_grip() -> None:
    w = WristAngles(np.array([3.0, 10.0, -20.0, 0.0]), np.array([0.0, 12.0, -5.0, -11.0]),
                    np.array([0.0, 0.0, 50.0, -46.0]))
    flex, dev, end = wrist_rula_inputs(w, WristRulaConfig())
    np.testing.assert_array_equal(flex, [0.0, 10.0, -20.0, 0.0])  # 3 deg is in the band
    np.testing.assert_array_equal(dev, [False, True, False, True])
    np.testing.assert_array_equal(end, [False, False, True, True])
    with pytest.raises(ValueError):
        WristRulaConfig(neutral_band_deg=16.0)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(-60, 60), st.floats(-25, 30), st.floats(-60, 60))
def test_property_mounting_and_heading_free(seed: int, f: float, d: float, t: float) -> None:
    rng = np.random.default_rng(seed)
    g = synth.Glove(rng, "right", heading=float(rng.uniform(-180, 180)))
    m = _model(g, "right")
    seg = synth.forearm_segment(synth.unit(rng.normal(size=3) + [0, 2.0, 0]), 1)
    w = m.angles(*g.sample(seg, f, d, t))
    np.testing.assert_allclose((w.flexion, w.deviation, w.twist), (f, d, t), atol=1e-7)
