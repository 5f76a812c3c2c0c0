"""The person from stature: ratios hand-checked against Drillis & Contini / Winter."""

from __future__ import annotations

import pytest

from ergoglove.sim.anthropometry import Tool, person


def test_male_179_by_hand() -> None:
    p = person(1.79)
    # 0.186 * 1.79 = 0.33294, 0.146 * 1.79 = 0.26134, 0.108 * 1.79 = 0.19332,
    # 0.818 * 1.79 = 1.46422, 0.259 * 1.79 = 0.46361
    assert p.upper_arm_m == pytest.approx(0.33294)
    assert p.forearm_m == pytest.approx(0.26134)
    assert p.hand_m == pytest.approx(0.19332)
    assert p.shoulder_height_m == pytest.approx(1.46422)
    assert p.biacromial_m == pytest.approx(0.46361)
    assert p.hip_height_m == pytest.approx(0.9487)
    assert p.arm == "right"
    assert p.tool.mass_kg == 0.9
    # grip at 40 % of the hand, tool 0.20 m beyond it
    assert p.wrist_to_tip_m == pytest.approx(0.4 * 0.19332 + 0.20)


def test_female_narrower_shoulders_same_arm() -> None:
    m, f = person(1.70, "male"), person(1.70, "female")
    assert f.biacromial_m == pytest.approx(0.245 * 1.70)
    assert f.biacromial_m < m.biacromial_m
    assert f.upper_arm_m == m.upper_arm_m and f.forearm_m == m.forearm_m


def test_vertical_order_and_left_hand() -> None:
    p = person(1.68, "female", "left", tool=Tool(length_m=0.1))
    assert p.arm == "left"
    assert (p.ankle_height_m < p.knee_height_m < p.hip_height_m < p.torso_height_m
            < p.shoulder_height_m < p.neck_height_m < p.head_height_m < p.height_m)


@pytest.mark.parametrize("kw", [{"height_m": 1.0}, {"height_m": 2.5}, {"height_m": 1.7, "sex": "x"},
                                {"height_m": 1.7, "handedness": "both"}])
def test_invalid(kw: dict) -> None:
    with pytest.raises(ValueError):
        person(**kw)


def test_invalid_tool() -> None:
    with pytest.raises(ValueError):
        Tool(length_m=-0.1)
