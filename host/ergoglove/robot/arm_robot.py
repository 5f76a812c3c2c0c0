"""What every robot that holds the workpiece in one arm shares: judging and planning a
command, the trajectory being run, the state, the pose measured from the joint angles, the
head-screen card. A concrete robot adds its clock (``now``), ``step``, the measured joint
angles (``measured_q``) and how it makes the arm hold (``_halt``): the simulated Baxter
(``BaxterRobot``) and the real one over rosbridge (``RosbridgeBaxter``) differ only there.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .baxter_kinematics import ArmKinematics
from .interface import MoveResult, MoveState, RobotInterface, WorkpiecePose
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
from .transforms import FloatArray
from .workpiece import Workpiece

__all__ = ["HoldingArmRobot"]

# (score, label, threshold) shown on the head screen
_ScoreKey = tuple[int | None, str | None, int]


@dataclass
class _Running:
    traj: JointTrajectory
    t: float = 0.0  # elapsed on the robot clock since the move started


class HoldingArmRobot(RobotInterface):
    """A robot holding ``workpiece`` in the arm described by ``kinematics``."""

    def __init__(self, T_base_body: npt.ArrayLike, safety: SafetyConfig,
                 kinematics: ArmKinematics, workpiece: Workpiece,
                 ik_tol: tuple[float, float] = (1e-4, 1e-3)) -> None:
        super().__init__(T_base_body, safety)
        self.kinematics = kinematics
        self.workpiece = workpiece
        self.ik_tol = ik_tol
        self._traj: _Running | None = None
        self._state = MoveState.IDLE
        self._last: MoveResult | None = None
        self._score: _ScoreKey = (None, None, DEFAULT_TRIGGER_SCORE)
        self._screen_cache: tuple[_ScoreKey, npt.NDArray[np.uint8]] | None = None

    @abstractmethod
    def measured_q(self) -> FloatArray:
        """The holding arm's joint angles now (s0..w2, rad)."""

    @abstractmethod
    def _halt(self) -> None:
        """Make the arm hold where it is, from the next control step."""

    def _on_new_trajectory(self, traj: JointTrajectory) -> None:
        """A move starts (a hook for robots that configure their controller per move)."""

    def not_ready(self) -> str | None:
        """Why the robot cannot move now (disabled, e-stop, no link, no joint data), or
        None. A command while not ready is refused (``robot_not_ready``)."""
        return None

    def _check_in_workspace(self) -> None:
        pts = self.workpiece.points(self.kinematics.fk(self.measured_q()))
        lo, hi = self.safety.workspace_lo, self.safety.workspace_hi
        if np.any(pts < lo) or np.any(pts > hi):
            raise ValueError("the workpiece at the hold pose is not inside the workspace")

    def hold_part(self, workpiece: Workpiece) -> None:
        """Hold another part at the same grip (a cell that presents each task on its own
        part swaps them between tasks). Only while the arm holds still, and the part must
        be inside the workspace where the arm is (ValueError; the old part is kept)."""
        if self.is_moving():
            raise ValueError("cannot change the part while moving")
        old, self.workpiece = self.workpiece, workpiece
        try:
            self._check_in_workspace()
        except ValueError:
            self.workpiece = old
            raise

    def _trajectory_target(self, dt: float) -> FloatArray | None:
        """Advance the running trajectory by ``dt`` (robot time): the joint target, or
        None when nothing runs. The watchdog is checked first."""
        if self._watchdog_expired():
            self._fault(IssueCode.WATCHDOG,
                        f"no fresh data for {self.data_age_s:.3f} s > "
                        f"{self.safety.watchdog_s:.3f} s while moving: stopped")
        run = self._traj
        if run is None:
            return None
        run.t += dt
        return run.traj.sample(run.t)

    def _settle(self, tolerance: float) -> None:
        """Done when the trajectory's time is over and the arm is within ``tolerance``."""
        run = self._traj
        if run is not None and run.t >= run.traj.duration and \
                float(np.max(np.abs(self.measured_q() - run.traj.q[-1]))) <= tolerance:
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
        self._halt()
        if self._state == MoveState.MOVING:
            self._state = MoveState.STOPPED

    def workpiece_pose(self) -> WorkpiecePose:
        t_bg = self.kinematics.fk(self.measured_q())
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
        why_not = self.not_ready()
        if why_not is not None:
            issues.append(SafetyIssue(IssueCode.ROBOT_NOT_READY, why_not))
            return self._refuse(verdict, issues, req_t, req_r, now)
        if self._state == MoveState.MOVING:
            issues.append(SafetyIssue(IssueCode.PREEMPTED, "replaced the move in progress"))

        t0 = self.kinematics.fk(self.measured_q())
        rb = self._T_base_body[:3, :3]
        if verdict.pivot_body is None:
            pivot_base = self.workpiece.box_pose(t0)[:3, 3]
            pivot_body = self.point_to_body(pivot_base)
        else:
            pivot_body = verdict.pivot_body
            pivot_base = self.point_to_base(pivot_body)
        plan = plan_workpiece_move(
            self.kinematics, self.measured_q(), self.workpiece, self.safety,
            rb @ verdict.translation_body, rb @ verdict.rotation_body, pivot_base,
            ik_tol_position=self.ik_tol[0], ik_tol_orientation=self.ik_tol[1])
        issues.extend(plan.issues)
        if plan.refused:
            return self._refuse(verdict, issues, req_t, req_r, now)

        self._halt()  # drop any previous target before the new trajectory takes over
        self._fresh_stamp = max(self._fresh_stamp, float(stamp))
        if plan.trajectory is not None:
            self._traj = _Running(plan.trajectory)
            self._on_new_trajectory(plan.trajectory)
            self._state = MoveState.MOVING
            goal = self.kinematics.fk(plan.trajectory.q[-1])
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
        self._halt()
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
