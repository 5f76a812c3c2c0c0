"""Helpers for the simulated Baxter tests (a plain module: conftest names can collide)."""

from __future__ import annotations

from ergoglove.robot import BaxterRobot


def run_until_done(robot: BaxterRobot, dt: float = 0.01, limit_s: float = 60.0,
                   *, feed: bool = True) -> int:
    """Step the simulation until the move finishes; returns the steps taken. ``feed``:
    fresh data keeps arriving (a live pipeline), so the robot's watchdog stays quiet."""
    steps = 0
    while robot.is_moving():
        if feed:
            robot.keepalive(robot.now())
        robot.step(dt)
        steps += 1
        assert steps * dt < limit_s, "move did not finish"
    return steps
