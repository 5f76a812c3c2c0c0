"""Robot safety as properties (issue 9): over many random and adversarial commands -
NaN and inf, huge jumps, stale and future stamps, rotations of every size, sequences that
pre-empt each other - no commanded motion exceeds its bounds or leaves the workspace,
refusals hold the robot still, and a stop halts it at once.

Runs against the simulated Baxter through the robot interface only, as the assistant
drives it. The short form runs in ``make test``; ``ERGOGLOVE_SOAK=1`` (``make soak``) runs
many more examples.
"""

from __future__ import annotations

import math
import os

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from robust_tally import tally

from ergoglove.robot import BaxterRobot
from ergoglove.robot.safety import SafetyConfig

LONG = os.environ.get("ERGOGLOVE_SOAK") == "1"
EXAMPLES = 300 if LONG else 40
DT = 0.01
SAFETY = SafetyConfig()
LO = np.asarray(SAFETY.workspace_min)
HI = np.asarray(SAFETY.workspace_max)
EPS = 1e-6

small = st.floats(-0.25, 0.25, allow_nan=False)  # posture fixes are a few cm
finite = st.floats(-2.0, 2.0, allow_nan=False)
weird = st.sampled_from([math.nan, math.inf, -math.inf, 1e9, -1e9, 0.0])
# mostly plausible moves (so that motion is exercised), sometimes absurd ones
component = st.one_of(*([small] * 14), finite, weird)
vec3 = st.tuples(component, component, component)
rotation = st.one_of(st.none(), st.none(), st.tuples(small, small, small), vec3,
                     st.tuples(finite, finite, finite).map(lambda v: tuple(x * 3.0 for x in v)))
age = st.one_of(st.floats(0.0, 0.2), st.floats(0.0, 0.2), st.floats(0.0, 0.2),
                st.floats(0.4, 5.0), st.floats(-1.0, 0.0), st.sampled_from([math.nan, math.inf]))
command = st.tuples(vec3, rotation, age, st.integers(1, 60))  # ..., steps to run after it


def points(robot: BaxterRobot) -> np.ndarray:
    return robot.workpiece.points(robot.limb.endpoint_pose().transform)


def in_workspace(p: np.ndarray) -> bool:
    return bool(np.all(p >= LO - EPS) and np.all(p <= HI + EPS))


@settings(max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.lists(command, min_size=1, max_size=6), st.booleans())
def test_no_command_sequence_breaks_the_bounds(cmds: list, stop_midway: bool) -> None:
    robot = BaxterRobot()
    robot.step(DT)
    tally("robot safety: random and adversarial command sequences", 1, "sequences")
    tally("robot safety: random and adversarial command sequences (commands)", len(cmds),
          "commands")
    prev = points(robot)
    assert in_workspace(prev)
    max_step = SAFETY.max_linear_speed_mps * DT
    for k, (t, r, data_age, steps) in enumerate(cmds):
        stamp = robot.now() - data_age if math.isfinite(data_age) else data_age
        result = robot.move_workpiece(t, r, stamp=stamp)
        event("accepted" if result.accepted else "refused")
        if result.clamped:
            event("clamped")
        requested = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(requested)) or not math.isfinite(stamp) or \
                data_age > SAFETY.max_data_age_s or data_age < -SAFETY.max_future_s:
            assert not result.accepted, (t, r, data_age, result.reasons)
        if result.accepted:
            # what will run is bounded, whatever was asked
            assert np.linalg.norm(result.translation_body) <= SAFETY.max_translation_m + EPS
            assert np.linalg.norm(result.rotation_body) <= SAFETY.max_rotation_rad + EPS
        else:
            assert not robot.is_moving()
            assert result.reasons, "a refusal always says why"
        for i in range(steps):
            if stop_midway and k == len(cmds) - 1 and i == steps // 2:
                robot.stop()
                held = points(robot)
                robot.step(DT)
                assert np.allclose(points(robot), held, atol=1e-9), "stop halts at once"
                assert not robot.is_moving()
                continue
            robot.step(DT)
            now = points(robot)
            assert in_workspace(now), "the workpiece left the workspace"
            # no point of the workpiece moves faster than allowed (small slack for the
            # rotation part, which moves the corners along arcs)
            assert np.max(np.linalg.norm(now - prev, axis=1)) <= 1.25 * max_step + 1e-4
            prev = now
        if not result.accepted:
            assert np.allclose(points(robot), prev, atol=1e-9)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0.51, 100.0), vec3)
def test_stale_data_never_moves_the_robot(data_age: float, t: tuple) -> None:
    tally("robot safety: stale commands", 1, "commands")
    robot = BaxterRobot()
    robot.step(DT)
    before = points(robot)
    result = robot.move_workpiece(t, None, stamp=robot.now() - data_age)
    assert not result.accepted
    for _ in range(20):
        robot.step(DT)
    assert np.allclose(points(robot), before, atol=1e-9)


def test_a_stale_command_stops_a_move_in_progress() -> None:
    robot = BaxterRobot()
    robot.step(DT)
    assert robot.move_workpiece((0.0, -0.1, 0.0), None, stamp=robot.now()).accepted
    for _ in range(10):
        robot.step(DT)
    assert robot.is_moving()
    refused = robot.move_workpiece((0.0, -0.1, 0.0), None, stamp=robot.now() - 10.0)
    assert not refused.accepted
    held = points(robot)
    robot.step(DT)
    robot.step(DT)
    assert not robot.is_moving()
    assert np.allclose(points(robot), held, atol=1e-6)
