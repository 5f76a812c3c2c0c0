"""The simulated worker: where they stand, how they reach, how they follow a moving target.

Movement model
- **Reaction delay**: a posture change planned from what the worker sees at time t starts
  at t + ``reaction_delay_s`` (0.25 s: visually triggered arm movements start 0.2-0.3 s
  after the stimulus).
- **Minimum jerk**: each planned change is a minimum-jerk submovement in joint space,
  ``q(t) = q_a + (q_b - q_a) s(tau)`` with ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``
  (Flash & Hogan 1985); its duration grows with the tool tip's travel and the largest
  joint change (a Fitts-like rule).
- **Following**: while the workpiece moves the worker re-plans every ``follow_period_s``
  towards where they last saw the target; overlapping submovements are *superposed*
  (Flash & Henning 1992): a new one takes the arm from the previous goal to the new goal,
  so the path stays smooth and always ends at the latest goal.
- **Sway**: physiological postural sway on every joint, an Ornstein-Uhlenbeck process
  (std ``sway_deg``, correlation time ``sway_tau_s``), smaller while the person is asked to
  keep still (calibration). It is what makes a posture at the edge of the ergonomic window
  flicker across it, as the paper reports for its robot-assisted mode.

Causality: the posture at t depends only on what the worker saw up to t - reaction delay,
so the sensors may be simulated up to one reaction delay ahead of the loop (the loop does
so, in blocks, for speed) without changing anything.

A worker with no help takes whatever posture reaches the target (``reach.py``); feet and
trunk stay fixed (the study's instruction), only the working arm moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .anthropometry import Person
from .arm import LOWER_LIMITS, NEUTRAL, UPPER_LIMITS, ArmGeometry, forward, segment_frames
from .reach import DiscomfortWeights, ReachResult, ReachSolver, ToolNormal

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "HANGING",
    "MotionConfig",
    "Worker",
    "min_jerk",
    "min_jerk_velocity",
    "placement",
]

# The calibration's second posture: arm hanging relaxed, elbow nearly straight, palm to
# the thigh (thumb forward) - in this chain the thumb-up forearm rotation with the elbow
# straight.
HANGING: FloatArray = np.radians([0.0, 3.0, 0.0, 5.0, 0.0, 0.0, 0.0])
HANGING.setflags(write=False)


def min_jerk(tau: npt.ArrayLike) -> FloatArray:
    """Minimum-jerk position profile on [0, 1] (clamped outside)."""
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)


def min_jerk_velocity(tau: npt.ArrayLike) -> FloatArray:
    """d/dtau of :func:`min_jerk` (0 outside [0, 1])."""
    t = np.asarray(tau, dtype=float)
    v = 30.0 * t * t * (1.0 - t) ** 2
    return np.where((t < 0.0) | (t > 1.0), 0.0, v)


def placement(yaw_rad: float, shoulder_world: npt.ArrayLike) -> FloatArray:
    """``T_world_body`` of a person standing upright: body z = world z, body frame turned
    by ``yaw_rad``, working shoulder at ``shoulder_world``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    t = np.eye(4)
    t[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    t[:3, 3] = np.asarray(shoulder_world, dtype=float)
    return t


@dataclass(frozen=True)
class MotionConfig:
    reaction_delay_s: float = 0.25
    min_duration_s: float = 0.4
    duration_per_m: float = 1.2  # s per metre of tool-tip travel
    duration_per_rad: float = 0.3  # s per radian of the largest joint change
    max_duration_s: float = 1.6
    follow_period_s: float = 0.1
    replan_m: float = 0.002  # a target that moved less than this is not re-planned for
    replan_deg: float = 0.5
    sway_deg: tuple[float, ...] = (1.0, 0.8, 1.5, 1.5, 1.5, 1.0, 1.0)
    sway_tau_s: float = 1.0
    still_sway_scale: float = 0.3  # while asked to keep still (calibration)

    def __post_init__(self) -> None:
        if not (0.0 <= self.reaction_delay_s <= 1.0):
            raise ValueError("reaction_delay_s must be 0..1 s")
        if not (0.05 <= self.min_duration_s <= self.max_duration_s):
            raise ValueError("need 0.05 <= min_duration_s <= max_duration_s")
        if len(self.sway_deg) != 7 or min(self.sway_deg) < 0 or self.sway_tau_s <= 0:
            raise ValueError("sway_deg needs 7 values >= 0 and sway_tau_s > 0")


@dataclass
class _Sub:
    t0: float
    duration: float
    dq: FloatArray


@dataclass
class _Task:
    name: str
    point_world: FloatArray
    normal_world: FloatArray
    tool_normal: ToolNormal | None = None  # None: the worker's own habit


@dataclass
class Worker:
    """One simulated worker. ``T_world_body`` is where they really stand (the robot's
    configured human-to-robot transform may differ). Times are the loop's clock (s)."""

    person: Person
    T_world_body: FloatArray
    rng: np.random.Generator
    motion: MotionConfig = field(default_factory=MotionConfig)
    weights: DiscomfortWeights = field(default_factory=DiscomfortWeights)
    tool_normal: ToolNormal = "soft"

    def __post_init__(self) -> None:
        t = np.asarray(self.T_world_body, dtype=float)
        if t.shape != (4, 4) or not np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-9):
            raise ValueError("T_world_body must be a rigid 4x4 transform")
        self.T_world_body = t.copy()
        p = self.person
        self.geometry = ArmGeometry(p.arm, p.upper_arm_m, p.forearm_m, p.wrist_to_tip_m)
        self.solver = ReachSolver(self.geometry, self.weights, tool_normal=self.tool_normal)
        self._solvers: dict[str, ReachSolver] = {self.tool_normal: self.solver}
        self._base = NEUTRAL.copy()  # sum of folded (finished) submovements
        self._subs: list[_Sub] = []
        self._goal = NEUTRAL.copy()
        self._task: _Task | None = None
        self._planned: tuple[FloatArray, FloatArray] | None = None  # target (body) planned for
        self._last_plan_t = -math.inf
        self.last_reach: ReachResult | None = None
        self.plans = 0
        self._sway = np.zeros(7)
        self._sway_t = 0.0
        self._sway_sd = np.radians(np.asarray(self.motion.sway_deg, dtype=float))
        self.still = False

    # ------------------------------------------------------------------ frames

    def to_body(self, p_world: npt.ArrayLike) -> FloatArray:
        t = self.T_world_body
        return t[:3, :3].T @ (np.asarray(p_world, dtype=float) - t[:3, 3])

    def dir_to_body(self, v_world: npt.ArrayLike) -> FloatArray:
        return self.T_world_body[:3, :3].T @ np.asarray(v_world, dtype=float)

    def to_world(self, p_body: npt.ArrayLike) -> FloatArray:
        t = self.T_world_body
        return np.asarray(p_body, dtype=float) @ t[:3, :3].T + t[:3, 3]

    # ------------------------------------------------------------------ tasks

    @property
    def task(self) -> str | None:
        return None if self._task is None else self._task.name

    @property
    def goal(self) -> FloatArray:
        """The posture the worker is heading for (every planned change done)."""
        return self._goal.copy()

    def reach(self, t: float, name: str, point_world: npt.ArrayLike,
              normal_world: npt.ArrayLike, *, tool_normal: ToolNormal | None = None
              ) -> ReachResult:
        """A new target is shown at ``t``: plan the reach (starts after the reaction delay).
        ``tool_normal``: what the task asks of the tool's angle (a drill must go in square:
        "exact"); None keeps the worker's own habit (``self.tool_normal``)."""
        self._task = _Task(name, np.asarray(point_world, float).copy(),
                           np.asarray(normal_world, float).copy(), tool_normal)
        self.still = False
        return self._plan(t, fresh=True)

    def observe(self, t: float, point_world: npt.ArrayLike, normal_world: npt.ArrayLike
                ) -> ReachResult | None:
        """The worker sees the current target at ``t`` (e.g. while the robot moves it);
        re-plans if it moved noticeably and the last plan is ``follow_period_s`` old."""
        if self._task is None:
            return None
        self._task.point_world = np.asarray(point_world, float).copy()
        self._task.normal_world = np.asarray(normal_world, float).copy()
        if t - self._last_plan_t < self.motion.follow_period_s - 1e-9:
            return None
        if self._planned is not None:
            p_b, n_b = self._target_body()
            moved = float(np.linalg.norm(p_b - self._planned[0]))
            turned = math.degrees(math.acos(float(np.clip(n_b @ self._planned[1], -1, 1))))
            if moved < self.motion.replan_m and turned < self.motion.replan_deg:
                return None
        return self._plan(t, fresh=False)

    def adopt(self, t: float, q_goal: npt.ArrayLike, *, still: bool = True) -> None:
        """Take up a posture on instruction (the calibration postures), no target."""
        self._task = None
        self._planned = None
        self.still = still
        self._add_sub(t + self.motion.reaction_delay_s, np.asarray(q_goal, dtype=float))

    def _target_body(self) -> tuple[FloatArray, FloatArray]:
        assert self._task is not None
        n = self.dir_to_body(self._task.normal_world)
        return self.to_body(self._task.point_world), n / np.linalg.norm(n)

    def _plan(self, t: float, *, fresh: bool) -> ReachResult:
        p_b, n_b = self._target_body()
        seeds = (self._goal, NEUTRAL) if fresh else (self._goal,)
        assert self._task is not None
        mode = self._task.tool_normal or self.tool_normal
        solver = self._solvers.get(mode)
        if solver is None:
            solver = self._solvers[mode] = ReachSolver(self.geometry, self.weights,
                                                       tool_normal=mode)
        # a follow-up (the target moved a little): the last optimum is a warm start
        res = solver.solve(p_b, n_b, seeds=seeds, warm=not fresh)
        self.last_reach = res
        self._planned = (p_b, n_b)
        self._last_plan_t = t
        self.plans += 1
        self._add_sub(t + self.motion.reaction_delay_s, res.q)
        return res

    def _add_sub(self, t0: float, q_goal: FloatArray) -> None:
        m = self.motion
        dq = np.clip(q_goal, LOWER_LIMITS, UPPER_LIMITS) - self._goal
        if float(np.max(np.abs(dq))) < 1e-9:
            return
        tips = segment_frames(self.geometry, np.stack([self._goal, self._goal + dq]))[2]
        travel = float(np.linalg.norm(tips[1] - tips[0]))
        dur = m.min_duration_s + m.duration_per_m * travel + m.duration_per_rad * float(
            np.max(np.abs(dq)))
        self._subs.append(_Sub(t0, min(dur, m.max_duration_s), dq))
        self._goal = self._goal + dq

    # ------------------------------------------------------------------ state

    def settled(self, t: float) -> bool:
        """No planned movement left at ``t``."""
        return all(t >= s.t0 + s.duration for s in self._subs)

    def moving_until(self) -> float:
        return max((s.t0 + s.duration for s in self._subs), default=-math.inf)

    def intended(self, times: npt.ArrayLike) -> FloatArray:
        """Planned postures (no sway), (N, 7) for N times."""
        ts = np.atleast_1d(np.asarray(times, dtype=float))
        q = np.broadcast_to(self._base, (ts.shape[0], 7)).copy()
        for s in self._subs:
            q += min_jerk((ts - s.t0) / s.duration)[:, None] * s.dq
        return q

    def fold(self, t: float) -> None:
        """Forget submovements finished before ``t`` (kept exact: folded into the base)."""
        keep: list[_Sub] = []
        for s in self._subs:
            if t >= s.t0 + s.duration:
                self._base = self._base + s.dq
            else:
                keep.append(s)
        self._subs = keep

    def sway(self, times: npt.ArrayLike) -> FloatArray:
        """Advance the sway process to each of the (non-decreasing) ``times``, (N, 7)."""
        ts = np.atleast_1d(np.asarray(times, dtype=float))
        sd_a = self._sway_sd * (self.motion.still_sway_scale if self.still else 1.0)
        noise = self.rng.standard_normal((ts.shape[0], 7)).tolist()
        t_prev, tau = self._sway_t, self.motion.sway_tau_s
        # On plain floats: the recursion is sequential and a 7-vector of numpy calls per
        # instant cost ~5x the arithmetic (the same operations in the same order).
        sd = sd_a.tolist()
        lo = (-3 * sd_a - 1e-12).tolist()
        hi = (3 * sd_a + 1e-12).tolist()
        x = self._sway.tolist()
        rows: list[list[float]] = []
        for i, t in enumerate(ts.tolist()):
            dt = max(t - t_prev, 0.0)
            if dt > 0:
                a = math.exp(-dt / tau)
                c = math.sqrt(1.0 - a * a)
                # Exact OU discretisation, pulled towards the current amplitude (which
                # drops when the person is asked to keep still); clipped at 3 sd.
                x = [min(max(a * xj + sj * c * nj, lj), hj)
                     for xj, sj, nj, lj, hj in zip(x, sd, noise[i], lo, hi, strict=True)]
                t_prev = t
            rows.append(x)
        self._sway, self._sway_t = np.array(x, dtype=float), t_prev
        return np.array(rows, dtype=float).reshape(ts.shape[0], 7)

    def postures(self, times: npt.ArrayLike) -> FloatArray:
        """Actual postures (planned + sway, within the joint limits) at ``times``."""
        ts = np.atleast_1d(np.asarray(times, dtype=float))
        return np.clip(self.intended(ts) + self.sway(ts), LOWER_LIMITS, UPPER_LIMITS)

    def tip_world(self, q: npt.ArrayLike) -> FloatArray:
        return self.to_world(forward(self.geometry, q).tip)
