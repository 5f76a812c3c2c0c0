"""``BaxterRobot``: the simulated Baxter behind ``RobotInterface``.

One arm (``holding_arm``) holds the workpiece; the other stays idle at neutral. A move is
planned when it is commanded, on a straight line (translation linear, rotation about the
pivot growing linearly) in waypoints ``path_step_m`` / ``path_step_rad`` apart; each
waypoint is solved by IK seeded from the previous one and must

- succeed within the IK tolerances (reachability),
- differ from the previous one by at most ``max_joint_jump_rad`` on every joint (no IK
  branch flip that would swing the arm between two nearby poses), and
- keep every workpiece point inside the workspace box.

The path is cut at the first waypoint that fails (reported as ``path_truncated``; with no
waypoint left the command is refused as ``unreachable`` / ``outside_workspace``). Each
segment is timed by its slowest constraint: workpiece point speed, angular speed, joint
speed ratio. ``step(dt)`` then feeds the limb the time-interpolated joint target; the
limb's own per-step velocity bound is a second, independent guard.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .baxter_kinematics import NEUTRAL_POSE, ArmKinematics, Side
from .interface import (
    DEFAULT_T_BASE_BODY,
    MoveResult,
    MoveState,
    RobotInterface,
    WorkpiecePose,
    check_rigid_transform,
)
from .limb import Baxter, Limb
from .safety import (
    IssueCode,
    SafetyConfig,
    SafetyIssue,
    SafetyVerdict,
    apply_rigid_motion,
    check_command,
    clamp_translation_to_box,
    rotation_as_rotvec,
)
from .screen import render_score_card
from .transforms import FloatArray, make_transform, matrix_from_rotvec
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


_ScoreKey = tuple[int | None, str | None]  # (score, label) shown on the head screen


@dataclass
class _Trajectory:
    times: FloatArray  # (n+1,) s from start, times[0] = 0
    q: FloatArray  # (n+1, 7)
    t: float = 0.0  # elapsed


class BaxterRobot(RobotInterface):
    """Simulated Baxter holding the workpiece. Advance it with ``step(dt)``."""

    def __init__(self, config: BaxterConfig | None = None) -> None:
        cfg = config if config is not None else BaxterConfig()
        super().__init__(cfg.T_base_body, cfg.safety)
        self.config = cfg
        hold = check_rigid_transform(cfg.hold_pose, "hold_pose")
        if cfg.holding_arm not in ("left", "right"):
            raise ValueError(f"holding_arm must be 'left' or 'right', not {cfg.holding_arm!r}")
        sol = ArmKinematics(cfg.holding_arm).ik(
            hold, seed=NEUTRAL_POSE, tol_position=1e-6, tol_orientation=1e-6)
        if not sol.success:
            raise ValueError(f"hold pose unreachable for the {cfg.holding_arm} arm: {sol.reason}")
        # The setup places the holding arm at the hold pose before the session starts;
        # the idle arm is at neutral.
        if cfg.holding_arm == "left":
            self.baxter = Baxter(left_initial=sol.q)
        else:
            self.baxter = Baxter(right_initial=sol.q)
        self.holding_side: Side = cfg.holding_arm
        self.limb: Limb = self.baxter.limb(cfg.holding_arm)
        self.idle_limb: Limb = self.baxter.limb("right" if cfg.holding_arm == "left" else "left")
        self.workpiece: Workpiece = cfg.workpiece if cfg.workpiece is not None else study_box(hold)
        pts = self.workpiece.points(self.limb.endpoint_pose().transform)
        lo, hi = self.safety.workspace_lo, self.safety.workspace_hi
        if np.any(pts < lo) or np.any(pts > hi):
            raise ValueError("the workpiece at the hold pose is not inside the workspace")
        self._traj: _Trajectory | None = None
        self._state = MoveState.IDLE
        self._last: MoveResult | None = None
        self._score: _ScoreKey = (None, None)
        self._screen_cache: tuple[_ScoreKey, npt.NDArray[np.uint8]] | None = None

    # ---- clock and simulation ---------------------------------------------------------------

    def now(self) -> float:
        return self.baxter.time

    def step(self, dt: float) -> None:
        """Advance the simulated robot by ``dt`` s (both arms; the idle one holds)."""
        traj = self._traj
        if traj is not None:
            traj.t += dt
            q_des = self._interpolate(traj)
            self.limb.set_joint_array(q_des, speed_ratio=self.safety.joint_speed_ratio)
        self.baxter.step(dt)
        if traj is not None and traj.t >= traj.times[-1]:
            err = float(np.max(np.abs(self.limb.q - traj.q[-1])))
            if err <= self.config.settle_tolerance_rad:
                self._traj = None
                self._state = MoveState.DONE

    @staticmethod
    def _interpolate(traj: _Trajectory) -> FloatArray:
        if traj.t >= traj.times[-1]:
            return traj.q[-1]
        k = int(np.searchsorted(traj.times, traj.t, side="right")) - 1
        k = min(max(k, 0), len(traj.times) - 2)
        t0, t1 = traj.times[k], traj.times[k + 1]
        s = (traj.t - t0) / (t1 - t0) if t1 > t0 else 1.0
        return traj.q[k] + s * (traj.q[k + 1] - traj.q[k])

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
        t_bg = self.limb.endpoint_pose().transform
        t_body_g = self._T_body_base @ t_bg
        return WorkpiecePose(
            stamp=self.now(),
            T_base_box=self.workpiece.box_pose(t_bg),
            T_body_box=self.workpiece.box_pose(t_body_g),
            T_base_gripper=t_bg,
            targets_base=self.workpiece.targets_in(t_bg),
            targets_body=self.workpiece.targets_in(t_body_g),
        )

    def display_score(self, score: int | None, label: str | None = None) -> None:
        self._score = (score, label)

    def screen_image(self) -> npt.NDArray[np.uint8]:
        """The head screen now, (600, 1024, 3) RGB; re-rendered only when the score changes."""
        if self._screen_cache is None or self._screen_cache[0] != self._score:
            score, label = self._score
            img = (render_score_card(score) if label is None
                   else render_score_card(score, label=label))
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
        try:
            rv_req, _ = rotation_as_rotvec(rotation_body)
        except (TypeError, ValueError):
            rv_req = None
        req_r = rv_req if rv_req is not None else np.full(3, np.nan)
        verdict = check_command(translation_body, rotation_body, pivot_body, stamp, now,
                                self.safety)
        if not verdict.accepted:
            return self._refuse(verdict, list(verdict.issues), req_t, req_r, now)
        issues = list(verdict.issues)
        if self._state == MoveState.MOVING:
            issues.append(SafetyIssue(IssueCode.PREEMPTED, "replaced the move in progress"))

        t0 = self.limb.endpoint_pose().transform
        rb = self._T_base_body[:3, :3]
        t_base = rb @ verdict.translation_body
        rv_base = rb @ verdict.rotation_body
        if verdict.pivot_body is None:
            pivot_base = self.workpiece.box_pose(t0)[:3, 3]
            pivot_body = self.point_to_body(pivot_base)
        else:
            pivot_body = verdict.pivot_body
            pivot_base = self.point_to_base(pivot_body)

        # Workspace: shorten the translation so the goal stays inside.
        pts0 = self.workpiece.points(t0)
        rotated = apply_rigid_motion(pts0, rv_base, pivot_base, np.zeros(3))
        lo, hi = self.safety.workspace_lo, self.safety.workspace_hi
        t_clamped, why = clamp_translation_to_box(rotated, t_base, lo, hi)
        if t_clamped is None:
            issues.append(SafetyIssue(IssueCode.OUTSIDE_WORKSPACE, why))
            return self._refuse(verdict, issues, req_t, req_r, now)
        if why:
            issues.append(SafetyIssue(IssueCode.WORKSPACE_CLAMPED, why))
        t_base = t_clamped

        plan = self._plan(t0, t_base, rv_base, pivot_base, pts0)
        times, qs, fraction, cut_reason, cut_code = plan
        if len(qs) < 2:
            if float(np.linalg.norm(t_base)) < 1e-12 and float(np.linalg.norm(rv_base)) < 1e-12:
                fraction = 1.0  # nothing to do is not a failure
            else:
                issues.append(SafetyIssue(cut_code, cut_reason))
                return self._refuse(verdict, issues, req_t, req_r, now)
        elif fraction < 1.0:
            issues.append(SafetyIssue(IssueCode.PATH_TRUNCATED,
                                      f"stopped at {fraction:.0%} of the move: {cut_reason}"))

        exec_t = rb.T @ (t_base * fraction)
        exec_r = verdict.rotation_body * fraction
        self.limb.stop()  # drop any previous target before the new trajectory takes over
        if len(qs) >= 2:
            self._traj = _Trajectory(times, qs)
            self._state = MoveState.MOVING
        else:
            self._traj = None
            self._state = MoveState.DONE
        goal = self.limb.kinematics.fk(qs[-1])
        result = MoveResult(
            accepted=True, state=self._state, translation_body=exec_t, rotation_body=exec_r,
            pivot_body=pivot_body, requested_translation_body=req_t,
            requested_rotation_body=req_r, issues=tuple(issues), verdict=verdict,
            planned_duration_s=float(times[-1]), fraction=fraction, stamp=now,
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

    def _plan(
        self,
        t0: FloatArray,
        t_base: FloatArray,
        rv_base: FloatArray,
        pivot_base: FloatArray,
        pts0: FloatArray,
    ) -> tuple[FloatArray, FloatArray, float, str, IssueCode]:
        """Waypoints and times: (times, q, fraction reached, why cut, issue code)."""
        cfg, kin = self.safety, self.limb.kinematics
        dist, angle = float(np.linalg.norm(t_base)), float(np.linalg.norm(rv_base))
        n = max(1, math.ceil(dist / cfg.path_step_m), math.ceil(angle / cfg.path_step_rad))
        lo, hi = cfg.workspace_lo, cfg.workspace_hi
        q_prev = self.limb.q
        qs, times = [q_prev], [0.0]
        pts_prev = pts0
        vmax = kin.velocity_limits * cfg.joint_speed_ratio
        # 2 % slack so the limb's per-step bound never becomes the one that binds.
        slack = 1.02
        reason, code = "", IssueCode.UNREACHABLE
        done = 0
        for k in range(1, n + 1):
            s = k / n
            r = matrix_from_rotvec(rv_base * s)
            d = make_transform(r, pivot_base + t_base * s - r @ pivot_base)
            target = d @ t0
            pts = self.workpiece.points(target)
            if np.any(pts < lo - 1e-9) or np.any(pts > hi + 1e-9):
                reason = "the workpiece would leave the workspace"
                code = IssueCode.OUTSIDE_WORKSPACE
                break
            sol = kin.ik(target, seed=q_prev, tol_position=self.config.ik_tol_position,
                         tol_orientation=self.config.ik_tol_orientation, max_iterations=50,
                         max_restarts=0)
            if not sol.success:
                reason = f"IK failed at waypoint {k}/{n}: {sol.reason}"
                break
            jump = float(np.max(np.abs(sol.q - q_prev)))
            if jump > cfg.max_joint_jump_rad:
                reason = (f"joint jump {jump:.3f} rad > {cfg.max_joint_jump_rad:.3f} rad at "
                          f"waypoint {k}/{n} (near a singularity or a joint limit)")
                break
            seg_lin = float(np.max(np.linalg.norm(pts - pts_prev, axis=1)))
            seg_t = max(seg_lin / cfg.max_linear_speed_mps,
                        angle / n / cfg.max_angular_speed_radps,
                        float(np.max(np.abs(sol.q - q_prev) / vmax)))
            times.append(times[-1] + slack * seg_t)
            qs.append(sol.q)
            q_prev, pts_prev, done = sol.q, pts, k
        return np.array(times), np.array(qs), done / n, reason, code


def _as_vec_or_nan(v: npt.ArrayLike) -> FloatArray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return np.full(3, np.nan)
    return a.copy() if a.shape == (3,) else np.full(3, np.nan)
