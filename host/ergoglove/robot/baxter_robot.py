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
import numpy.typing as npt

from .baxter_kinematics import GRIPPER_OFFSET_Z, NEUTRAL_POSE, ArmKinematics, Side
from .interface import (
    DEFAULT_T_BASE_BODY,
    MoveResult,
    MoveState,
    RobotInterface,
    WorkpiecePose,
    check_dt,
    check_rigid_transform,
)
from .limb import Baxter, Limb
from .planner import JointTrajectory, plan_workpiece_move
from .safety import (
    IssueCode,
    SafetyConfig,
    SafetyIssue,
    SafetyVerdict,
    as_real_array,
    check_command,
    rotation_as_rotvec,
)
from .screen import DEFAULT_TRIGGER_SCORE, check_score, render_score_card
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


# (score, label, threshold) shown on the head screen
_ScoreKey = tuple[int | None, str | None, int]


@dataclass
class _Running:
    traj: JointTrajectory
    t: float = 0.0  # elapsed on the robot clock since the move started


class BaxterRobot(RobotInterface):
    """Simulated Baxter holding the workpiece. Advance it with ``step(dt)``."""

    def __init__(self, config: BaxterConfig | None = None) -> None:
        cfg = config if config is not None else BaxterConfig()
        super().__init__(cfg.T_base_body, cfg.safety)
        self.config = cfg
        hold = check_rigid_transform(cfg.hold_pose, "hold_pose")
        if cfg.holding_arm not in ("left", "right"):
            raise ValueError(f"holding_arm must be 'left' or 'right', not {cfg.holding_arm!r}")
        sol = ArmKinematics(cfg.holding_arm, cfg.tool_offset_z).ik(
            hold, seed=NEUTRAL_POSE, tol_position=1e-6, tol_orientation=1e-6)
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
        self.workpiece: Workpiece = cfg.workpiece if cfg.workpiece is not None else study_box(hold)
        pts = self.workpiece.points(self.limb.endpoint_transform())
        lo, hi = self.safety.workspace_lo, self.safety.workspace_hi
        if np.any(pts < lo) or np.any(pts > hi):
            raise ValueError("the workpiece at the hold pose is not inside the workspace")
        self._traj: _Running | None = None
        self._state = MoveState.IDLE
        self._last: MoveResult | None = None
        self._score: _ScoreKey = (None, None, DEFAULT_TRIGGER_SCORE)
        self._screen_cache: tuple[_ScoreKey, npt.NDArray[np.uint8]] | None = None

    # ---- clock and simulation ---------------------------------------------------------------

    def now(self) -> float:
        return self.baxter.time

    def step(self, dt: float) -> None:
        """Advance the simulated robot by ``dt`` s (both arms; the idle one holds).
        ``dt`` is checked before anything changes."""
        dt = check_dt(dt)
        if self._watchdog_expired():
            self._fault(IssueCode.WATCHDOG,
                        f"no fresh data for {self.data_age_s:.3f} s > "
                        f"{self.safety.watchdog_s:.3f} s while moving: stopped")
        run = self._traj
        if run is not None:
            q_des = run.traj.sample(run.t + dt)
            self.limb.set_joint_array(q_des, speed_ratio=self.safety.joint_speed_ratio)
            run.t += dt
        self.baxter.step(dt)
        if run is not None and run.t >= run.traj.duration:
            err = float(np.max(np.abs(self.limb.q - run.traj.q[-1])))
            if err <= self.config.settle_tolerance_rad:
                self._traj = None
                self._state = MoveState.DONE

    # ---- RobotInterface -----------------------------------------------------------------------

    @property
    def state(self) -> MoveState:
        return self._state

    @property
    def last_move(self) -> MoveResult | None:
        return self._last

    def is_moving(self) -> bool:
        return self._state == MoveState.MOVING

    def stop(self) -> None:
        self._traj = None
        self.limb.stop()
        if self._state == MoveState.MOVING:
            self._state = MoveState.STOPPED

    def workpiece_pose(self) -> WorkpiecePose:
        t_bg = self.limb.endpoint_transform()
        t_body_g = self._T_body_base @ t_bg
        return WorkpiecePose(
            stamp=self.now(),
            T_base_box=self.workpiece.box_pose(t_bg),
            T_body_box=self.workpiece.box_pose(t_body_g),
            T_base_gripper=t_bg,
            targets_base=self.workpiece.targets_in(t_bg),
            targets_body=self.workpiece.targets_in(t_body_g),
        )

    def display_score(self, score: int | None, label: str | None = None, *,
                      threshold: int = DEFAULT_TRIGGER_SCORE) -> None:
        checked = None if score is None else check_score(score)
        thr = check_score(threshold, "threshold")
        if label is not None and not isinstance(label, str):
            raise TypeError(f"label must be a string, got {label!r}")
        self._score = (checked, label, thr)

    def screen_image(self) -> npt.NDArray[np.uint8]:
        """The head screen now, (600, 1024, 3) RGB; re-rendered only when the score changes."""
        if self._screen_cache is None or self._screen_cache[0] != self._score:
            score, label, thr = self._score
            img = (render_score_card(score, threshold=thr) if label is None
                   else render_score_card(score, label=label, threshold=thr))
            self._screen_cache = (self._score, img)
        return self._screen_cache[1]

    def move_workpiece(
        self,
        translation_body: npt.ArrayLike,
        rotation_body: npt.ArrayLike | None = None,
        *,
        pivot_body: npt.ArrayLike | None = None,
        stamp: float,
    ) -> MoveResult:
        now = self.now()
        req_t = _as_vec_or_nan(translation_body)
        rv_req, _ = rotation_as_rotvec(rotation_body)
        req_r = rv_req if rv_req is not None else np.full(3, np.nan)
        verdict = check_command(translation_body, rotation_body, pivot_body, stamp, now,
                                self.safety)
        if not verdict.accepted:
            return self._refuse(verdict, list(verdict.issues), req_t, req_r, now)
        issues = list(verdict.issues)
        if self._state == MoveState.MOVING:
            issues.append(SafetyIssue(IssueCode.PREEMPTED, "replaced the move in progress"))

        t0 = self.limb.endpoint_transform()
        rb = self._T_base_body[:3, :3]
        if verdict.pivot_body is None:
            pivot_base = self.workpiece.box_pose(t0)[:3, 3]
            pivot_body = self.point_to_body(pivot_base)
        else:
            pivot_body = verdict.pivot_body
            pivot_base = self.point_to_base(pivot_body)
        plan = plan_workpiece_move(
            self.limb.kinematics, self.limb.q, self.workpiece, self.safety,
            rb @ verdict.translation_body, rb @ verdict.rotation_body, pivot_base,
            ik_tol_position=self.config.ik_tol_position,
            ik_tol_orientation=self.config.ik_tol_orientation)
        issues.extend(plan.issues)
        if plan.refused:
            return self._refuse(verdict, issues, req_t, req_r, now)

        self.limb.stop()  # drop any previous target before the new trajectory takes over
        self._fresh_stamp = max(self._fresh_stamp, float(stamp))
        if plan.trajectory is not None:
            self._traj = _Running(plan.trajectory)
            self._state = MoveState.MOVING
            goal = self.limb.kinematics.fk(plan.trajectory.q[-1])
            duration = plan.trajectory.duration
        else:
            self._traj = None
            self._state = MoveState.DONE
            goal, duration = t0, 0.0
        result = MoveResult(
            accepted=True, state=self._state, translation_body=rb.T @ plan.translation_base,
            rotation_body=rb.T @ plan.rotvec_base,
            pivot_body=pivot_body, requested_translation_body=req_t,
            requested_rotation_body=req_r, issues=tuple(issues), verdict=verdict,
            planned_duration_s=duration, fraction=plan.fraction, stamp=now,
            data_age_s=verdict.data_age_s, goal_T_base_gripper=goal,
        )
        self._last = result
        return result

    # ---- internals --------------------------------------------------------------------------

    def _refuse(
        self,
        verdict: SafetyVerdict,
        issues: list[SafetyIssue],
        req_t: FloatArray,
        req_r: FloatArray,
        now: float,
    ) -> MoveResult:
        # Refused -> hold: a bad command means the pipeline feeding us is suspect.
        was_moving = self._state == MoveState.MOVING
        self._traj = None
        self.limb.stop()
        self._state = MoveState.STOPPED if was_moving else MoveState.REFUSED
        zero = np.zeros(3)
        result = MoveResult(
            accepted=False, state=self._state, translation_body=zero, rotation_body=zero,
            pivot_body=verdict.pivot_body, requested_translation_body=req_t,
            requested_rotation_body=req_r, issues=tuple(issues), verdict=verdict,
            stamp=now, data_age_s=verdict.data_age_s,
        )
        self._last = result
        return result


def _as_vec_or_nan(v: npt.ArrayLike) -> FloatArray:
    a, _ = as_real_array(v, "vector")
    return a.copy() if a is not None and a.shape == (3,) else np.full(3, np.nan)
