"""Arm kinematics and the least-discomfort reach solver."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ergoglove.ergonomics.wrist import jcs_angles
from ergoglove.sim.anthropometry import person
from ergoglove.sim.arm import (
    LOWER_LIMITS,
    NEUTRAL,
    UPPER_LIMITS,
    ArmGeometry,
    forward,
    segment_frames,
)
from ergoglove.sim.reach import ReachSolver
from ergoglove.sim.truth import true_score


def geometry(arm: str = "right", h: float = 1.79) -> ArmGeometry:
    p = person(h, handedness=arm)  # type: ignore[arg-type]
    return ArmGeometry(p.arm, p.upper_arm_m, p.forearm_m, p.wrist_to_tip_m)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_neutral_is_the_calibration_posture(arm: str) -> None:
    g = geometry(arm)
    p = forward(g, NEUTRAL)
    assert p.elbow == pytest.approx([0, 0, -g.upper_arm], abs=1e-12)
    assert p.wrist == pytest.approx([0, g.forearm, -g.upper_arm], abs=1e-12)
    assert p.tool_axis == pytest.approx([0, 1, 0], abs=1e-12)  # tool forward
    s = 1 if arm == "right" else -1
    # ISB forearm frame: palm medial, Y proximal, Z = thumb up (right) / down (left)
    assert p.R_forearm[:, 0] == pytest.approx([-s, 0, 0], abs=1e-12)
    assert p.R_forearm[:, 2] == pytest.approx([0, 0, s], abs=1e-12)
    assert true_score(g, NEUTRAL).arm_score == 1


@pytest.mark.parametrize("arm", ["right", "left"])
def test_angles_are_what_the_engine_measures_and_jacobian_is_exact(arm: str) -> None:
    g = geometry(arm)
    s = 1 if arm == "right" else -1
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = NEUTRAL + rng.normal(0, 0.4, 7)
        p = forward(g, q)
        u = p.elbow / np.linalg.norm(p.elbow)
        assert math.atan2(u[1], -u[2]) == pytest.approx(q[0])
        assert math.asin(s * u[0]) == pytest.approx(q[1])
        al, be, _ = jcs_angles(p.R_forearm.T @ p.R_hand)
        assert math.radians(float(al)) == pytest.approx(q[5])
        assert math.radians(float(s * be)) == pytest.approx(q[6])  # ulnar +
        jn = np.zeros((3, 7))
        for i in range(7):
            d = np.zeros(7)
            d[i] = 1e-6
            jn[:, i] = (forward(g, q + d).tip - forward(g, q - d).tip) / 2e-6
        assert np.abs(p.tip_jacobian() - jn).max() < 1e-8
        e, w, t, _, rf, rh = segment_frames(g, q[None])
        assert t[0] == pytest.approx(p.tip) and rh[0] == pytest.approx(p.R_hand)


TARGETS = [
    ((0.0, 0.54, -0.33), (0.0, -1.0, 0.0)),  # straight ahead, comfortable
    ((0.06, 0.50, -0.45), (0.0, -1.0, 0.0)),  # low on a front face
    ((-0.10, 0.45, -0.20), (0.2, -1.0, 0.1)),  # oblique face, across
    ((0.10, 0.60, -0.10), (-0.3, -1.0, -0.2)),  # high and out to the side
]


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize("target,normal", TARGETS)
def test_exact_tool_normal(arm: str, target: tuple, normal: tuple) -> None:
    g = geometry(arm)
    sol = ReachSolver(g, tool_normal="exact")
    r = sol.solve(target, normal)
    n = np.asarray(normal) / np.linalg.norm(normal)
    assert r.reached
    assert np.linalg.norm(r.pose.tip - np.asarray(target)) < 1e-4
    assert r.tool_angle_deg < 0.1  # axis along -normal
    assert r.pose.tool_axis @ (-n) > 0.9999
    assert np.all(r.q >= LOWER_LIMITS - 1e-12) and np.all(r.q <= UPPER_LIMITS + 1e-12)
    again = sol.solve(target, normal)
    assert np.array_equal(again.q, r.q)  # deterministic


def test_soft_normal_tilts_a_little_and_prefers_low_discomfort() -> None:
    g = geometry()
    sol = ReachSolver(g)  # soft: the study's default
    comfy = sol.solve((0.0, g.forearm + g.wrist_to_tip, -g.upper_arm), (0, -1, 0))
    assert comfy.reached and comfy.tool_angle_deg < 1.0
    assert np.abs(comfy.q - NEUTRAL).max() < math.radians(1.0)
    low = sol.solve((0.0, 0.54, -0.56), (0, -1, 0))
    assert low.reached and low.distance_m < 1e-4 and low.tool_angle_deg < 35.0
    assert true_score(g, low.q).arm_score >= 2  # a low target is awkward


def test_unreachable_is_reported() -> None:
    g = geometry()
    r = ReachSolver(g).solve((0.0, 2.0, 0.0), (0, -1, 0))
    assert not r.reached
    assert r.distance_m > 0.5
    assert np.all(r.q >= LOWER_LIMITS - 1e-12) and np.all(r.q <= UPPER_LIMITS + 1e-12)


def test_bad_input() -> None:
    sol = ReachSolver(geometry())
    with pytest.raises(ValueError):
        sol.solve((0, 0.5, np.nan), (0, -1, 0))
    with pytest.raises(ValueError):
        sol.solve((0, 0.5, 0), (0, 0, 0))
    with pytest.raises(ValueError):
        ReachSolver(geometry(), tool_normal="sometimes")  # type: ignore[arg-type]
