"""One Euro filter and bone-length enforcement."""

from __future__ import annotations

import numpy as np
import pytest
import synth

from ergoglove.ergonomics.angles import skeleton_angles
from ergoglove.ergonomics.filters import (
    OneEuroConfig,
    OneEuroFilter,
    enforce_bone_lengths,
    one_euro_series,
)


def test_first_sample_passes_and_constant_stays() -> None:
    f = OneEuroFilter()
    assert f(0.0, [1.0, 2.0]) == pytest.approx([1.0, 2.0])
    for i in range(1, 10):
        out = f(i / 30, [1.0, 2.0])
    assert out == pytest.approx([1.0, 2.0])


def test_first_step_is_the_low_pass_by_hand() -> None:
    # beta = 0: plain low-pass at 1 Hz, dt = 0.1 s: alpha = 1 / (1 + 1/(2 pi 0.1)).
    f = OneEuroFilter(OneEuroConfig(min_cutoff_hz=1.0, beta=0.0))
    f(0.0, 0.0)
    alpha = 1.0 / (1.0 + 1.0 / (2 * np.pi * 0.1))
    assert float(f(0.1, 1.0)) == pytest.approx(alpha)


def test_jitter_is_reduced_and_motion_is_followed() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(300) / 30.0
    still = 0.5 + rng.normal(scale=0.01, size=t.size)
    out = one_euro_series(t, still)
    assert np.std(out[30:]) < 0.4 * np.std(still[30:])
    # A fast reach (1 m/s) is tracked with little lag thanks to beta.
    ramp = np.clip(t - 2.0, 0.0, 0.5)
    slow = one_euro_series(t, ramp, OneEuroConfig(beta=0.0))
    fast = one_euro_series(t, ramp)
    i = np.searchsorted(t, 2.5)
    assert abs(fast[i] - ramp[i]) < 0.5 * abs(slow[i] - ramp[i])


def test_nan_element_restarts_cleanly() -> None:
    f = OneEuroFilter()
    f(0.0, [0.0, 0.0])
    out = f(1 / 30, [np.nan, 0.0])
    assert np.isnan(out[0])
    out = f(2 / 30, [5.0, 0.0])
    assert out[0] == pytest.approx(5.0)  # no drag from the stale 0


def test_bad_timestamps_raise() -> None:
    f = OneEuroFilter()
    f(1.0, 0.0)
    with pytest.raises(ValueError, match="increase"):
        f(1.0, 0.0)
    with pytest.raises(ValueError):
        OneEuroConfig(min_cutoff_hz=0.0)


def test_enforce_bone_lengths_keeps_angles_and_reports_error() -> None:
    sk = synth.skeleton(flexion=30.0, elbow=70.0, a=0.33, b=0.24)
    out, rep = enforce_bone_lengths(sk, "right", {"upper_arm": 0.30, "lower_arm": 0.26})
    a0, a1 = skeleton_angles(sk, "right"), skeleton_angles(out, "right")
    assert a1.upper_arm_length == pytest.approx(0.30)
    assert a1.lower_arm_length == pytest.approx(0.26)
    assert a1.elbow_flexion == pytest.approx(a0.elbow_flexion)
    assert a1.upper_arm_flexion == pytest.approx(a0.upper_arm_flexion)
    assert rep.upper_arm == pytest.approx(0.33 / 0.30 - 1)
    assert rep.lower_arm == pytest.approx(0.24 / 0.26 - 1)
    with pytest.raises(ValueError):
        enforce_bone_lengths(sk, "right", {"upper_arm": 0.0, "lower_arm": 0.26})
