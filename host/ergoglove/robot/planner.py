"""The workpiece-move planner: any arm with FK/IK can use it (simulated or real Baxter).

``plan_workpiece_move`` turns one bounded command (base frame: translation, rotation about
a pivot) into a joint trajectory, in this order:

1. translation and rotation are scaled down together until no workpiece point gets
   further than ``max_translation_m`` from its start anywhere along the path
   (``displacement_clamped``): a rotation about a far pivot is bounded like a translation;
2. the translation is shortened per axis so the goal stays in the workspace
   (``workspace_clamped``; refused ``outside_workspace`` if the rotation takes it out),
   and bounded again if that shortening let a point sweep further;
3. the straight screw path is cut into waypoints ``path_step_m`` / ``path_step_rad``
   apart (and no workpiece point more than ``path_step_m`` between two), each solved by
   IK seeded from the previous one, each checked for reachability, joint jumps and the
   workspace; the path is cut at the first failure
   (``path_truncated``; refused when nothing is left);
4. each segment is timed on the path the arm really follows between waypoints (joints
   interpolated linearly, sampled ``SUBSAMPLES`` times per segment through the exact FK,
   timed by the fastest sub-interval), by its slowest constraint: workpiece point speed,
   workpiece angular speed, arm link speed (every joint frame origin and the gripper),
   joint speed ratio.

``JointTrajectory.sample`` interpolates in time and never extrapolates: before the start it
is the start, after the end it is the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .baxter_kinematics import ArmKinematics
from .safety import (
    IssueCode,
    SafetyConfig,
    SafetyIssue,
    apply_rigid_motion,
    bound_point_displacement,
    clamp_translation_to_box,
    max_point_displacement,
)
from .transforms import FloatArray, make_transform, matrix_from_rotvec
from .workpiece import Workpiece

__all__ = ["SUBSAMPLES", "TIMING_SLACK", "JointTrajectory", "PlannedMove",
           "plan_workpiece_move"]

SUBSAMPLES = 4  # samples of the true (joint-interpolated) path per waypoint segment
# Segments are timed this much slower than the binding bound, so a limb's own per-step
# velocity bound never becomes the one that binds and sampling errors stay inside.
TIMING_SLACK = 1.02


@dataclass(frozen=True)
class JointTrajectory:
    """Waypoints ``q`` (n+1, 7) at ``times`` (n+1,), s from the start, times[0] = 0."""

    times: FloatArray
    q: FloatArray

    def __post_init__(self) -> None:
        if self.times.ndim != 1 or self.q.shape != (len(self.times), 7) or len(self.times) < 2:
            raise ValueError("a trajectory needs >= 2 waypoints of 7 joints")
        if self.times[0] != 0.0 or np.any(np.diff(self.times) <= 0.0):
            raise ValueError("trajectory times must start at 0 and increase")
        if not (np.all(np.isfinite(self.times)) and np.all(np.isfinite(self.q))):
            raise ValueError("trajectory must be finite")

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def peak_speed_ratio(self, velocity_limits: FloatArray) -> float:
        """The fastest any joint goes on this trajectory, as a fraction of its limit."""
        rates = np.abs(np.diff(self.q, axis=0)) / np.diff(self.times)[:, None]
        return float(np.max(rates / velocity_limits))

    def sample(self, t: float) -> FloatArray:
        """Joint target at ``t`` s, clamped to [0, duration]: no extrapolation."""
        if not math.isfinite(t):
            raise ValueError(f"trajectory time must be finite, got {t}")
        if t <= 0.0:
            return self.q[0].copy()
        if t >= self.times[-1]:
            return self.q[-1].copy()
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        k = min(max(k, 0), len(self.times) - 2)
        t0, t1 = self.times[k], self.times[k + 1]
        s = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
        return self.q[k] + s * (self.q[k + 1] - self.q[k])


@dataclass
class PlannedMove:
    """What the planner made of a command (base frame). ``trajectory`` None: no motion
    (refused when ``refused``, else there was nothing to do)."""

    refused: bool
    issues: list[SafetyIssue] = field(default_factory=list)
    trajectory: JointTrajectory | None = None
    translation_base: FloatArray = field(default_factory=lambda: np.zeros(3))
    rotvec_base: FloatArray = field(default_factory=lambda: np.zeros(3))
    fraction: float = 0.0


_Sample = tuple[FloatArray, FloatArray, FloatArray]  # points, link origins, gripper rotation


def _samples(kin: ArmKinematics, workpiece: Workpiece, qs: FloatArray) -> _Sample:
    """(points (m, n, 3), link origins (m, 8, 3), gripper rotations (m, 3, 3)) of m
    configurations, through the exact FK."""
    frames = kin.joint_frames_batch(qs)
    tg = frames[:, 7]
    lp = workpiece.local_points
    pts = np.einsum("nk,mjk->mnj", lp, tg[:, :3, :3]) + tg[:, None, :3, 3]
    return pts, frames[:, :, :3, 3], tg[:, :3, :3]


def _sample(kin: ArmKinematics, workpiece: Workpiece, q: FloatArray) -> _Sample:
    pts, links, rot = _samples(kin, workpiece, np.asarray(q, dtype=float)[None])
    return pts[0], links[0], rot[0]


def _rotation_angles(r0: FloatArray, r1: FloatArray) -> FloatArray:
    """Angles of r1[i] r0[i]^T (batched), by atan2 of the skew and symmetric parts:
    accurate at every angle (acos loses precision near 0)."""
    m = r1 @ np.swapaxes(r0, 1, 2)
    skew = np.stack([m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0],
                     m[:, 1, 0] - m[:, 0, 1]], axis=1)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=1), 0.5 * (tr - 1.0))


def _segment_time(
    kin: ArmKinematics, workpiece: Workpiece, q0: FloatArray, q1: FloatArray,
    cfg: SafetyConfig, start: _Sample,
) -> tuple[float, _Sample]:
    """Time for q0 -> q1 (joint-linear) so that no bound is exceeded on the true path.

    The Cartesian speed is not uniform along a joint-linear segment (a few % with IK
    tolerances of 1e-4 m on 5 mm waypoints), so the segment is timed by its fastest
    sub-interval, not by its average. The SUBSAMPLES samples go through the FK at once."""
    frac = np.arange(1, SUBSAMPLES + 1) / SUBSAMPLES
    pts, links, rots = _samples(kin, workpiece, q0 + frac[:, None] * (q1 - q0))
    pts = np.concatenate([start[0][None], pts])
    links = np.concatenate([start[1][None], links])
    rots = np.concatenate([start[2][None], rots])
    lin = float(np.max(np.linalg.norm(np.diff(pts, axis=0), axis=2)))
    link = float(np.max(np.linalg.norm(np.diff(links, axis=0), axis=2)))
    ang = float(np.max(_rotation_angles(rots[:-1], rots[1:])))
    vmax = kin.velocity_limits * cfg.joint_speed_ratio
    return max(SUBSAMPLES * lin / cfg.max_linear_speed_mps,
               SUBSAMPLES * link / cfg.max_link_speed_mps,
               SUBSAMPLES * ang / cfg.max_angular_speed_radps,
               float(np.max(np.abs(q1 - q0) / vmax))), (pts[-1], links[-1], rots[-1])


def plan_workpiece_move(
    kin: ArmKinematics,
    q_start: FloatArray,
    workpiece: Workpiece,
    cfg: SafetyConfig,
    translation_base: FloatArray,
    rotvec_base: FloatArray,
    pivot_base: FloatArray,
    *,
    ik_tol_position: float = 1e-4,
    ik_tol_orientation: float = 1e-3,
) -> PlannedMove:
    """Plan one move of the held workpiece (see the module doc). Never raises for a
    command that is merely impossible: that is a refused ``PlannedMove``."""
    out = PlannedMove(refused=False)
    t0 = kin.fk(q_start)
    pts0 = workpiece.points(t0)
    lo, hi = cfg.workspace_lo, cfg.workspace_hi
    # The displacement bound first: a turn about a far pivot that the bound shrinks is
    # judged against the workspace at its bounded size, not refused at its full size.
    t_base = np.asarray(translation_base, dtype=float)
    rv_base = np.asarray(rotvec_base, dtype=float)
    def bound(t: np.ndarray, rv: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
        f, before = bound_point_displacement(pts0, t, rv, pivot_base, cfg.max_translation_m)
        if f < 1.0:
            out.issues.append(SafetyIssue(
                IssueCode.DISPLACEMENT_CLAMPED,
                f"{what} a workpiece point would move {before:.3f} m > "
                f"{cfg.max_translation_m:.3f} m (far pivot?); move scaled to {f:.0%}"))
            return t * f, rv * f
        return t, rv

    t_base, rv_base = bound(t_base, rv_base, "as asked")
    # Then the workspace: shortening the translation only ever reduces the displacement.
    rotated = apply_rigid_motion(pts0, rv_base, pivot_base, np.zeros(3))
    t_clamped, why = clamp_translation_to_box(rotated, t_base, lo, hi)
    if t_clamped is None:
        out.refused = True
        out.issues.append(SafetyIssue(IssueCode.OUTSIDE_WORKSPACE, why))
        return out
    if why:
        out.issues.append(SafetyIssue(IssueCode.WORKSPACE_CLAMPED, why))
    t_base = t_clamped
    # A translation that partly cancelled the rotation's sweep, once shortened, can let a
    # point sweep further: bound again (the waypoints below check the workspace anyway).
    t_base, rv_base = bound(t_base, rv_base, "after the workspace clamp")

    dist, angle = float(np.linalg.norm(t_base)), float(np.linalg.norm(rv_base))
    if dist < 1e-12 and angle < 1e-12:
        out.fraction = 1.0  # nothing to do is not a failure
        return out
    # Waypoints no further apart than path_step_m for *every* workpiece point: about a far
    # pivot the far corner moves angle x lever arm, and waypoints spaced by the angle
    # alone left 16 mm chords whose joint-interpolated path the sub-samples timed short.
    swept = max_point_displacement(pts0, t_base, rv_base, pivot_base)
    n = max(1, math.ceil(dist / cfg.path_step_m), math.ceil(angle / cfg.path_step_rad),
            math.ceil(swept / cfg.path_step_m))
    q_prev = np.asarray(q_start, dtype=float).copy()
    qs, times = [q_prev], [0.0]
    reason, code = "", IssueCode.UNREACHABLE
    done = 0
    start = _sample(kin, workpiece, q_prev)
    for k in range(1, n + 1):
        s = k / n
        r = matrix_from_rotvec(rv_base * s)
        target = make_transform(r, pivot_base + t_base * s - r @ pivot_base) @ t0
        pts = workpiece.points(target)
        if np.any(pts < lo - 1e-9) or np.any(pts > hi + 1e-9):
            reason, code = "the workpiece would leave the workspace", IssueCode.OUTSIDE_WORKSPACE
            break
        sol = kin.ik(target, seed=q_prev, tol_position=ik_tol_position,
                     tol_orientation=ik_tol_orientation, max_iterations=50, max_restarts=0)
        if not sol.success:
            reason = f"IK failed at waypoint {k}/{n}: {sol.reason}"
            break
        jump = float(np.max(np.abs(sol.q - q_prev)))
        if jump > cfg.max_joint_jump_rad:
            reason = (f"joint jump {jump:.3f} rad > {cfg.max_joint_jump_rad:.3f} rad at "
                      f"waypoint {k}/{n} (near a singularity or a joint limit)")
            break
        seg_t, start = _segment_time(kin, workpiece, q_prev, sol.q, cfg, start)
        times.append(times[-1] + TIMING_SLACK * max(seg_t, 1e-6))
        qs.append(sol.q)
        q_prev, done = sol.q, k
    if done == 0:
        out.refused = True
        out.issues.append(SafetyIssue(code, reason))
        return out
    out.fraction = done / n
    if out.fraction < 1.0:
        out.issues.append(SafetyIssue(IssueCode.PATH_TRUNCATED,
                                      f"stopped at {out.fraction:.0%} of the move: {reason}"))
    out.translation_base = t_base * out.fraction
    out.rotvec_base = rv_base * out.fraction
    out.trajectory = JointTrajectory(np.array(times), np.array(qs))
    return out
