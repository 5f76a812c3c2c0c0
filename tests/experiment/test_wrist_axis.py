"""Response 5 about the wrist's own flexion axis (``AssistantConfig.cause5_axis =
"forearm"``, the study's): the forearm's roll, which the glove's forearm IMU measures and
the wrist angles (hand relative to forearm) do not hold, tilts the axis a flexion turns
the hand about; a turn about the note's vertical then leaves part of a pronated
forearm's wrist extension in place (docs/experiment.md, "The wrist causes")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ergoglove.assistant import AssistantConfig
from ergoglove.assistant.assistant import _respond
from ergoglove.assistant.causes import (
    Cause,
    CauseAngles,
    wrist_flexion_axis,
    wrist_transversal_turn,
)
from ergoglove.ergonomics import quat
from ergoglove.ergonomics.wrist import WristModel
from ergoglove.robot.transforms import matrix_from_rotvec
from ergoglove.sim.arm import ArmGeometry, forward

GEOM = {arm: ArmGeometry(arm, 0.31, 0.25, 0.27) for arm in ("right", "left")}


def _measured(arm: str, q: np.ndarray) -> tuple[CauseAngles, np.ndarray, np.ndarray]:
    """What the assistant reads of posture ``q``: the camera's arm angles (joints 0, 1
    and 3 are the engine's signed angles, sim/arm.py; beta_t = asin(s f_x)), the wrist's
    flexion, and world up in the forearm segment's axes (the forearm IMU) - with the
    true flexion axis and the hand frame."""
    g = GEOM[arm]
    p = forward(g, q)
    f = (p.wrist - p.elbow) / np.linalg.norm(p.wrist - p.elbow)
    beta_t = math.degrees(math.asin(g.s * f[0]))
    deg = np.degrees(q)
    ca = CauseAngles(deg[0], deg[1], deg[3], beta_t, deg[5], 0.0)  # type: ignore[arg-type]
    up_seg = p.R_forearm.T @ np.array([0.0, 0.0, 1.0])
    return ca, up_seg, p.R_forearm[:, 2]


POSTURES = [  # deg: flexion, abduction, rotation, elbow, pronation, wrist flexion, deviation
    (0.0, 0.0, 0.0, 90.0, 0.0, -30.0, 0.0),  # the welding grip: the note's vertical
    (10.0, -15.0, 20.0, 70.0, 45.0, -25.0, 0.0),  # the shortest participant at `twist`
    (15.0, 5.0, -10.0, 100.0, -30.0, 20.0, 0.0),
    (-5.0, 12.0, 30.0, 60.0, 70.0, -15.0, 0.0),
]


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize("posture", POSTURES)
def test_the_axis_is_the_forearms_flexion_axis(arm: str, posture: tuple) -> None:
    q = np.radians(posture)
    ca, up_seg, z_true = _measured(arm, q)
    axis = wrist_flexion_axis(ca, up_seg, 1 if arm == "right" else -1)
    assert axis is not None
    assert np.asarray(axis) == pytest.approx(z_true, abs=1e-9)


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize("posture", POSTURES[1:])
def test_the_turn_straightens_the_tool_where_the_vertical_does_not(arm: str,
                                                                   posture: tuple) -> None:
    # Turning the workpiece by the response about the target is, for the tool on it, the
    # hand turned back: the tool's axis must come back to the straight wrist's.
    s = 1 if arm == "right" else -1
    q = np.radians(posture)
    ca, up_seg, _ = _measured(arm, q)
    straight = q.copy()
    straight[5] = 0.0
    tool = forward(GEOM[arm], q).tool_axis
    want = forward(GEOM[arm], straight).tool_axis

    def turned(r: object) -> np.ndarray:
        rv = np.asarray(r.rotation_axis) * math.radians(r.rotation_deg)  # type: ignore[attr-defined]
        return matrix_from_rotvec(rv) @ tool

    axis = wrist_flexion_axis(ca, up_seg, s)
    assert turned(wrist_transversal_turn(ca, axis, s)) == pytest.approx(want, abs=1e-9)
    # the note's turn about the vertical leaves the pronated forearm's tool off by degrees
    off = turned(wrist_transversal_turn(ca, None, s)) @ want
    assert math.degrees(math.acos(min(1.0, off))) > 2.0


def test_the_grip_gives_the_notes_response() -> None:
    ca = CauseAngles(0.0, 0.0, 90.0, 0.0, -20.0, 0.0)  # type: ignore[arg-type]
    for s in (1, -1):
        axis = wrist_flexion_axis(ca, np.array([0.0, 0.0, float(s)]), s)
        r = wrist_transversal_turn(ca, axis, s)
        rv = np.asarray(r.rotation_axis) * r.rotation_deg  # type: ignore[operator]
        assert rv == pytest.approx([0.0, 0.0, -s * -20.0], abs=1e-9)


def test_no_roll_no_tilt() -> None:
    # A forearm pointing straight down has no roll to read; a NaN sample gives none:
    # the note's vertical is kept.
    ca = CauseAngles(0.0, 0.0, 0.0, 0.0, -20.0, 0.0)  # type: ignore[arg-type]
    assert wrist_flexion_axis(ca, np.array([0.0, 1.0, 0.0]), 1) is None
    ca = CauseAngles(0.0, 0.0, 90.0, 0.0, -20.0, 0.0)  # type: ignore[arg-type]
    assert wrist_flexion_axis(ca, np.array([np.nan, 0.0, 1.0]), 1) is None
    r = _respond(AssistantConfig(cause5_axis="forearm"), None, Cause.WRIST_TRANSVERSAL,  # type: ignore[arg-type]
                 ca, 1, None)
    assert r.rotation_axis == (0.0, 0.0, 1.0) and r.rotation_deg == pytest.approx(20.0)


def test_the_forearm_imu_gives_the_roll_whatever_its_heading_and_mounting() -> None:
    # WristModel.forearm_up: world up in the segment's axes, from the IMU's quaternion
    # and its mounting, the same for any heading of the IMU's world frame.
    rng = np.random.default_rng(3)
    m = quat.from_matrix(matrix_from_rotvec(rng.normal(size=3)))  # sensor -> segment
    model = WristModel(np.array([1.0, 0.0, 0.0, 0.0]), m, "right")
    r_seg = matrix_from_rotvec(np.array([0.3, -0.5, 1.1]))  # segment -> world
    for heading in (0.0, 1.0, -2.5):
        r_world = matrix_from_rotvec(np.array([0.0, 0.0, heading])) @ r_seg
        # sensor -> world = segment -> world after sensor -> segment
        q_f = quat.from_matrix(r_world @ quat.to_matrix(m))
        up = model.forearm_up(q_f)
        assert up == pytest.approx(r_seg.T @ np.array([0.0, 0.0, 1.0]), abs=1e-9)


def test_the_axis_setting_is_a_checked_choice() -> None:
    assert AssistantConfig().cause5_axis == "vertical"  # the working note's
    with pytest.raises(ValueError, match="cause5_axis"):
        AssistantConfig(cause5_axis="diagonal")


BENT = [  # flexion and deviation together (ulnar +): the pronated side of `bend`
    (5.0, -3.0, 10.0, 95.0, 40.0, 15.0, 22.0),
    (10.0, 5.0, -10.0, 80.0, -30.0, -12.0, -18.0),
    (0.0, 0.0, 0.0, 90.0, 0.0, 20.0, 15.0),
]


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize("posture", BENT)
def test_with_the_deviation_too_the_hand_turn_straightens_the_tool(arm: str,
                                                                   posture: tuple) -> None:
    # cause5_axis="hand": with flexion and deviation both out, response 5 undoes the
    # hand's whole rotation on the forearm; about the flexion axis alone the tool stays
    # off by the deviation.
    from ergoglove.assistant.causes import wrist_hand_turn
    s = 1 if arm == "right" else -1
    q = np.radians(posture)
    ca, up_seg, _ = _measured(arm, q)
    ca = CauseAngles(ca.alpha_s, ca.alpha_c, ca.beta_s, ca.beta_t, ca.wrist_flexion,
                     -posture[6])  # type: ignore[arg-type]  # wrist_up: + radial
    straight = q.copy()
    straight[5] = straight[6] = 0.0
    g = GEOM[arm]
    tool, want = forward(g, q).tool_axis, forward(g, straight).tool_axis

    def turned(r: object) -> np.ndarray:
        rv = np.asarray(r.rotation_axis) * math.radians(r.rotation_deg)  # type: ignore[attr-defined]
        return matrix_from_rotvec(rv) @ tool

    r = wrist_hand_turn(ca, up_seg, s)
    assert r is not None and turned(r) == pytest.approx(want, abs=1e-9)
    axis = wrist_flexion_axis(ca, up_seg, s)
    off = turned(wrist_transversal_turn(ca, axis, s)) @ want
    assert math.degrees(math.acos(min(1.0, off))) > 5.0
    # the study's setting picks it when the deviation holds too, else the flexion turn
    c = AssistantConfig(cause5_axis="hand")
    assert _respond(c, None, Cause.WRIST_TRANSVERSAL, ca, s, up_seg) == r  # type: ignore[arg-type]
    mild = CauseAngles(ca.alpha_s, ca.alpha_c, ca.beta_s, ca.beta_t, ca.wrist_flexion,
                       4.0)  # type: ignore[arg-type]
    assert _respond(c, None, Cause.WRIST_TRANSVERSAL, mild, s, up_seg) == \
        wrist_transversal_turn(mild, axis, s)  # type: ignore[arg-type]
