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


class BoundsMonitor:
    """Follows a robot step by step and records the worst point speed, link speed and
    per-command displacement, and whether any point left the workspace."""

    def __init__(self, robot: BaxterRobot) -> None:
        import numpy as np

        self.np = np
        self.robot = robot
        self.cfg = robot.safety
        self.pts = self._points()
        self.links = self._links()
        self.start = self.pts
        self.worst_point_speed = self.worst_link_speed = self.worst_displacement = 0.0
        self.outside = 0.0
        self.silent_moving_s = 0.0

    def _points(self):  # noqa: ANN202
        return self.robot.workpiece.points(self.robot.workpiece_pose().T_base_gripper)

    def _links(self):  # noqa: ANN202
        kin = self.robot.limb.kinematics
        return self.np.array([f[:3, 3] for f in kin.joint_frames(self.robot.limb.q)])

    def command(self, result: object) -> None:
        self.start = self._points()  # a command moves points from where they are

    def check(self, dt: float) -> None:
        np = self.np
        p, lk = self._points(), self._links()
        self.worst_point_speed = max(self.worst_point_speed,
                                     float(np.max(np.linalg.norm(p - self.pts, axis=1))) / dt)
        self.worst_link_speed = max(self.worst_link_speed,
                                    float(np.max(np.linalg.norm(lk - self.links, axis=1))) / dt)
        self.worst_displacement = max(self.worst_displacement,
                                      float(np.max(np.linalg.norm(p - self.start, axis=1))))
        lo, hi = self.cfg.workspace_lo, self.cfg.workspace_hi
        self.outside = max(self.outside, float(np.max(lo - p)), float(np.max(p - hi)))
        if self.robot.is_moving() and self.robot.data_age_s > self.cfg.watchdog_s + dt + 1e-9:
            self.silent_moving_s = max(self.silent_moving_s, self.robot.data_age_s)
        self.pts, self.links = p, lk

    def assert_within_bounds(self) -> None:
        c = self.cfg
        assert self.worst_point_speed <= c.max_linear_speed_mps, self.worst_point_speed
        assert self.worst_link_speed <= c.max_link_speed_mps, self.worst_link_speed
        # IK tolerance 1e-4 m per waypoint and joint interpolation between them
        assert self.worst_displacement <= c.max_translation_m + 1e-3, self.worst_displacement
        assert self.outside <= 1e-3, self.outside
        assert self.silent_moving_s == 0.0, self.silent_moving_s
