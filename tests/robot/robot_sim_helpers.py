"""Helpers for the simulated Baxter tests (a plain module: conftest names can collide)."""

from __future__ import annotations

from ergoglove.robot import BaxterRobot


def run_until_done(robot: BaxterRobot, dt: float = 0.01, limit_s: float = 60.0) -> int:
    """Step the simulation until the move finishes; returns the steps taken."""
    steps = 0
    while robot.is_moving():
        robot.step(dt)
        steps += 1
        assert steps * dt < limit_s, "move did not finish"
    return steps
