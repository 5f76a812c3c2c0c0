"""Property: over random command sequences (preemptions, far pivots, oversize moves, odd
control steps, data that stops), no workpiece point or arm link exceeds its bound."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from robot_sim_helpers import BoundsMonitor

from ergoglove.robot import BaxterRobot

vec = st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3)
rot = st.one_of(st.none(), st.lists(st.floats(-0.7, 0.7), min_size=3, max_size=3))
pivot = st.one_of(st.none(), st.lists(st.floats(-2.5, 2.5), min_size=3, max_size=3))
command = st.tuples(vec, rot, pivot,
                    st.integers(1, 120),  # control steps before the next command
                    st.floats(0.002, 0.02),  # dt
                    st.booleans())  # data keeps coming (keepalive) or goes silent


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(command, min_size=1, max_size=4))
def test_random_command_sequences_respect_every_bound(cmds: list) -> None:
    robot = BaxterRobot()
    mon = BoundsMonitor(robot)
    for t, r, p, steps, dt, fed in cmds:
        res = robot.move_workpiece(t, r, pivot_body=p, stamp=robot.now())
        mon.command(res)
        for _ in range(steps):
            if fed:
                robot.keepalive(robot.now())
            robot.step(dt)
            mon.check(dt)
    mon.assert_within_bounds()
    assert np.isfinite(robot.now())
