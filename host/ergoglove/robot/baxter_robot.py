"""``BaxterRobot``: the simulated Baxter behind ``RobotInterface``.

One arm (``holding_arm``) holds the workpiece; the other stays idle at neutral. A move is
planned when it is commanded, by ``planner.plan_workpiece_move`` (workspace clamp,
displacement bound, IK waypoints, timing on the true path). ``step(dt)`` then feeds the
limb the time-interpolated joint target (never extrapolated); the limb's own per-step
velocity bound is a second, independent guard, and the data watchdog a third.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .arm_robot import HoldingArmRobot
from .baxter_kinematics import GRIPPER_OFFSET_Z, NEUTRAL_POSE, ArmKinematics, Side
from .interface import DEFAULT_T_BASE_BODY, check_dt, check_rigid_transform
from .limb import Baxter, Limb
from .safety import SafetyConfig
from .transforms import FloatArray, make_transform
from .workpiece import Workpiece, study_box

__all__ = ["DEFAULT_HOLD_POSE", "BaxterConfig", "BaxterRobot"]

# Grip pose of the holding arm at the start (base frame): gripper 0.70 m in front of the
# base, 0.15 m to the robot's left, 0.10 m up, pointing forward (gripper z = base +x,
# gripper x = base -z), so the box sticks out towards the worker with free top and bottom
# faces. Reachable by the left arm well inside its joint limits.
DEFAULT_HOLD_POSE: FloatArray = make_transform(
    np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), (0.70, 0.15, 0.10)
)
DEFAULT_HOLD_POSE.setflags(write=False)


@dataclass(frozen=True)
class BaxterConfig:
    """Configuration of the simulated robot. ``workpiece=None``: ``study_box`` at the
    hold pose."""

    T_base_body: FloatArray = field(default_factory=lambda: DEFAULT_T_BASE_BODY.copy())
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    holding_arm: Side = "left"  # robot's left = the right hand side of a worker facing it
    hold_pose: FloatArray = field(default_factory=lambda: DEFAULT_HOLD_POSE.copy())
    workpiece: Workpiece | None = None
    settle_tolerance_rad: float = 1e-4  # a move is done when every joint is this close
    ik_tol_position: float = 1e-4  # m, per waypoint
    ik_tol_orientation: float = 1e-3  # rad, per waypoint
    # <side>_hand -> endpoint (m): the URDF's gripper base by default; a real arm with
    # Rethink's electric gripper: ELECTRIC_GRIPPER_OFFSET_Z (the hold pose is of this frame)
    tool_offset_z: float = GRIPPER_OFFSET_Z
    # IK seed for the holding arm at the hold pose (None: NEUTRAL_POSE). Seven joints reach
    # a pose in a family of configurations; the seed picks one (e.g. the wrist flipped,
    # w0 +- pi, w1 negated, w2 +- pi, to keep w1 away from its -1.5708 limit).
    hold_seed: tuple[float, ...] | None = None


class BaxterRobot(HoldingArmRobot):
    """Simulated Baxter holding the workpiece. Advance it with ``step(dt)``."""

    def __init__(self, config: BaxterConfig | None = None) -> None:
        cfg = config if config is not None else BaxterConfig()
        self.config = cfg
        hold = check_rigid_transform(cfg.hold_pose, "hold_pose")
        if cfg.holding_arm not in ("left", "right"):
            raise ValueError(f"holding_arm must be 'left' or 'right', not {cfg.holding_arm!r}")
        seed = NEUTRAL_POSE if cfg.hold_seed is None else np.asarray(cfg.hold_seed, float)
        if seed.shape != (7,) or not np.all(np.isfinite(seed)):
            raise ValueError("hold_seed must be 7 finite joint angles (rad)")
        sol = ArmKinematics(cfg.holding_arm, cfg.tool_offset_z).ik(
            hold, seed=seed, tol_position=1e-6, tol_orientation=1e-6)
        if not sol.success:
            raise ValueError(f"hold pose unreachable for the {cfg.holding_arm} arm: {sol.reason}")
        # The setup places the holding arm at the hold pose before the session starts;
        # the idle arm is at neutral.
        if cfg.holding_arm == "left":
            self.baxter = Baxter(left_initial=sol.q, tool_offset_z=cfg.tool_offset_z)
        else:
            self.baxter = Baxter(right_initial=sol.q, tool_offset_z=cfg.tool_offset_z)
        self.holding_side: Side = cfg.holding_arm
        self.limb: Limb = self.baxter.limb(cfg.holding_arm)
        self.idle_limb: Limb = self.baxter.limb("right" if cfg.holding_arm == "left" else "left")
        workpiece = cfg.workpiece if cfg.workpiece is not None else study_box(hold)
        super().__init__(cfg.T_base_body, cfg.safety, self.limb.kinematics, workpiece,
                         (cfg.ik_tol_position, cfg.ik_tol_orientation))
        self._check_in_workspace()

    # ---- clock and simulation ---------------------------------------------------------------

    def now(self) -> float:
        return self.baxter.time

    def step(self, dt: float) -> None:
        """Advance the simulated robot by ``dt`` s (both arms; the idle one holds).
        ``dt`` is checked before anything changes."""
        dt = check_dt(dt)
        q_des = self._trajectory_target(dt)
        if q_des is not None:
            self.limb.set_joint_array(q_des, speed_ratio=self.safety.joint_speed_ratio)
        self.baxter.step(dt)
        self._settle(self.config.settle_tolerance_rad)

    def measured_q(self) -> FloatArray:
        return self.limb.q

    def _halt(self) -> None:
        self.limb.stop()
