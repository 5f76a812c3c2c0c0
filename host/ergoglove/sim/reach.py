"""Choosing a natural arm posture for a reach: least discomfort with the tool on the target.

Problem (body frame): find the 7 arm angles ``q`` (see ``arm.py``) that minimise

    D(q) = sum_i w_i ((q_i - n_i) / 1 rad)^2            deviation from the neutral posture
         + w_lim sum_i (excess of q_i over the inner end of its range / margin)^2
         + w_moment |wrist_xy|^2                         the load's lever arm at the shoulder
         + w_tool |axis - (-normal)|^2                   tool not normal to the surface

subject to ``tip(q) = target`` (3 equations) and the joint limits, with the tool normal
to the surface either as the soft term above (``tool_normal="soft"``, the default of the
study: a welder tolerates a few degrees of work angle rather than break the wrist) or as
two more equations (``"exact"``: the axis is exactly -normal).

Solver: penalty continuation with Levenberg-Marquardt on the stacked residuals
[r; sqrt(mu) c] for mu = 1e2 .. 1e8, each stage warm-started from the previous one;
joints on a limit that the gradient would push past it are held (active set), steps are
clipped into the limits. At mu = 1e8 the constraint residual is far below 0.1 mm.
Jacobians are exact (``arm.forward``). Deterministic:
no randomness, and the seeds are given. An unreachable target is reported
(``reached=False``, the remaining distance), never silently approximated.

The weights encode what people do with a load in the hand: the wrist is kept straight
(small muscles, the load's moment acts on it), the shoulder is kept low and close
(the load's lever arm), the elbow and the forearm's rotation are cheap.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from .arm import LOWER_LIMITS, NEUTRAL, UPPER_LIMITS, ArmGeometry, ArmPose, cross_t, forward

FloatArray = npt.NDArray[np.float64]

__all__ = ["DiscomfortWeights", "ReachResult", "ReachSolver", "discomfort"]

ToolNormal = Literal["soft", "exact", "free"]


@dataclass(frozen=True)
class DiscomfortWeights:
    """Weights of the discomfort cost (per rad^2, per m^2)."""

    joints: tuple[float, ...] = (3.0, 5.0, 0.6, 0.5, 0.8, 12.0, 12.0)
    neutral: tuple[float, ...] = tuple(float(v) for v in NEUTRAL)
    limit_margin_rad: float = float(np.radians(15.0))
    limit: float = 4.0
    moment: float = 4.0
    tool: float = 2.0

    def __post_init__(self) -> None:
        if len(self.joints) != 7 or len(self.neutral) != 7:
            raise ValueError("joints and neutral need 7 values")
        if min(self.joints) < 0 or min(self.limit, self.moment, self.tool) < 0:
            raise ValueError("weights must be >= 0")


@dataclass(frozen=True)
class ReachResult:
    q: FloatArray
    pose: ArmPose
    reached: bool
    distance_m: float  # tip to target
    tool_angle_deg: float  # between the tool axis and -normal
    cost: float
    iterations: int


_CONSTANTS: dict[tuple[DiscomfortWeights, bytes], tuple[FloatArray, FloatArray, FloatArray,
                                                        float, float, float]] = {}


def _residuals(
    pose: ArmPose, w: DiscomfortWeights, a_star: FloatArray | None, wj: FloatArray,
    neutral: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Residual vector r (D = |r|^2) and its Jacobian."""
    q = pose.q
    key = (w, wj.tobytes())
    const = _CONSTANTS.get(key)
    if const is None:  # what depends on the weights alone, once per set of weights
        m = w.limit_margin_rad
        const = _CONSTANTS[key] = (np.diag(wj), LOWER_LIMITS + m, UPPER_LIMITS - m,
                                   np.sqrt(w.limit) / m, np.sqrt(w.moment), np.sqrt(w.tool))
    d_wj, lo_in, hi_in, k, sm, st = const
    rows: list[FloatArray] = [wj * (q - neutral)]
    jac: list[FloatArray] = [d_wj]
    over = np.maximum(q - hi_in, 0.0) - np.maximum(lo_in - q, 0.0)
    rows.append(k * over)
    jac.append(np.diag(k * ((q > hi_in) | (q < lo_in)).astype(float)))
    if w.moment > 0:
        jw = cross_t(pose.axes, pose.wrist - pose.centres)
        rows.append(sm * pose.wrist[:2])
        jac.append(sm * jw[:2])
    if a_star is not None and w.tool > 0:
        rows.append(st * (pose.tool_axis - a_star))
        jac.append(st * pose.axis_jacobian())
    return np.concatenate(rows), np.vstack(jac)


def discomfort(geom: ArmGeometry, q: npt.ArrayLike, normal: npt.ArrayLike | None = None,
               weights: DiscomfortWeights | None = None) -> float:
    """D(q) as the solver sees it (soft tool term included when ``normal`` is given)."""
    w = weights or DiscomfortWeights()
    a_star = None if normal is None else -np.asarray(normal, dtype=float)
    r, _ = _residuals(forward(geom, q), w, a_star, np.sqrt(np.asarray(w.joints)),
                      np.asarray(w.neutral))
    return float(r @ r)


# One posture's (pose, residuals, their Jacobian, constraints, their Jacobian).
_Parts = tuple[ArmPose, FloatArray, FloatArray, FloatArray, FloatArray]

# Penalty weights of the continuation (per m^2 of tip error, per unit of axis error).
_PENALTIES = (1e2, 1e4, 1e6, 1e8)
WARM_M = 0.05  # a warm seed's tip within this of the target starts at the stiff stages


def _better(a: ReachResult, b: ReachResult) -> bool:
    if a.reached != b.reached:
        return a.reached
    if a.reached:
        return a.cost < b.cost - 1e-12
    return a.distance_m < b.distance_m - 1e-9


@dataclass
class ReachSolver:
    """Posture for a target point and surface normal (body frame)."""

    geometry: ArmGeometry
    weights: DiscomfortWeights = field(default_factory=DiscomfortWeights)
    tool_normal: ToolNormal = "soft"
    tol_m: float = 1e-4
    tol_axis: float = 1e-4
    max_iterations: int = 40  # per penalty stage

    def __post_init__(self) -> None:
        if self.tool_normal not in ("soft", "exact", "free"):
            raise ValueError(f"tool_normal must be soft, exact or free: {self.tool_normal!r}")
        self._wj = np.sqrt(np.asarray(self.weights.joints, dtype=float))
        self._neutral = np.asarray(self.weights.neutral, dtype=float)

    def solve(
        self,
        target: npt.ArrayLike,
        normal: npt.ArrayLike,
        seeds: tuple[npt.ArrayLike, ...] = (NEUTRAL,),
        *, warm: bool = False,
    ) -> ReachResult:
        """Best posture over the given seeds (each solved to convergence): a reached one
        beats an unreached one, then the lower discomfort (or, unreached, the smaller
        distance) wins; ties keep the first seed's.

        ``warm``: the seeds are optima for a target close to this one (a worker
        following a target the robot moves): a seed whose tip is within ``WARM_M`` of
        the target skips the soft first stages of the penalty continuation, which only
        lead a far seed towards the constraint. Over a session's follow-up reaches this
        lands within 1e-6 deg of the full continuation at 60 % of the iterations."""
        p = np.asarray(target, dtype=float)
        n = np.asarray(normal, dtype=float)
        if p.shape != (3,) or n.shape != (3,) or not np.all(np.isfinite(p) & np.isfinite(n)):
            raise ValueError("target and normal must be finite 3-vectors")
        nn = float(np.linalg.norm(n))
        if nn < 1e-9:
            raise ValueError("normal must not be zero")
        n = n / nn
        best: ReachResult | None = None
        for seed in seeds:
            r = self._solve_one(p, n, np.asarray(seed, dtype=float), warm=warm)
            if best is None or _better(r, best):
                best = r
        assert best is not None
        return best

    # ------------------------------------------------------------------ one seed

    def _constraints(self, pose: ArmPose, p: FloatArray, e: FloatArray | None
                     ) -> tuple[FloatArray, FloatArray]:
        c = pose.tip - p
        jc = pose.tip_jacobian()
        if e is not None:
            c = np.concatenate([c, e @ pose.tool_axis])
            jc = np.vstack([jc, e @ pose.axis_jacobian()])
        return c, jc

    def _solve_one(self, p: FloatArray, n: FloatArray, seed: FloatArray, *,
                   warm: bool = False) -> ReachResult:
        g, w = self.geometry, self.weights
        a_star = None if self.tool_normal == "free" else -n
        soft_star = a_star if self.tool_normal == "soft" else None
        e: FloatArray | None = None
        if self.tool_normal == "exact":
            # Two unit vectors spanning the plane normal to n: axis . e_k = 0 <=> axis || n.
            helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            e1 = np.cross(n, helper)
            e1 /= np.linalg.norm(e1)
            e = np.stack([e1, np.cross(n, e1)])
        q = np.clip(seed, LOWER_LIMITS, UPPER_LIMITS)
        # Each posture's kinematics, residuals and constraints, computed once: a stage
        # starts where the last one ended (only the penalty weight changes) and the
        # result is scored at the last posture evaluated - the same values, fewer
        # forward kinematics.
        memo: dict[bytes, _Parts] = {}

        def parts(qq: FloatArray) -> _Parts:
            key = qq.tobytes()
            got = memo.get(key)
            if got is None:
                pose = forward(g, qq)
                r, jr = _residuals(pose, w, soft_star, self._wj, self._neutral)
                c, jc = self._constraints(pose, p, e)
                got = memo[key] = (pose, r, jr, c, jc)
            return got

        stages = _PENALTIES
        if warm and float(np.linalg.norm(parts(q)[0].tip - p)) <= WARM_M:
            stages = _PENALTIES[2:]
        it = 0
        # Penalty continuation: Levenberg-Marquardt on [r; sqrt(mu) c] for growing mu,
        # each stage warm-started from the last; LM always descends, so it neither stalls
        # on a poor linearisation nor diverges on an unreachable target (where it ends at
        # the closest the arm can get).
        for mu in stages:
            q, k = self._lm(q, parts, math.sqrt(mu))
            it += k
        pose, r = parts(q)[:2]
        dist = float(np.linalg.norm(pose.tip - p))
        ang = float(np.degrees(np.arccos(np.clip(pose.tool_axis @ (-n), -1.0, 1.0))))
        reached = dist <= self.tol_m and (
            e is None or float(np.max(np.abs(e @ pose.tool_axis))) <= self.tol_axis)
        return ReachResult(q.copy(), pose, reached, dist, ang, float(r @ r), it)

    def _lm(self, q: FloatArray, parts: Callable[[FloatArray], _Parts], sq_mu: float
            ) -> tuple[FloatArray, int]:

        def total(qq: FloatArray) -> tuple[FloatArray, FloatArray, float]:
            _pose, r, jr, c, jc = parts(qq)
            big = np.concatenate([r, sq_mu * c])
            jac = np.vstack([jr, sq_mu * jc])
            return big, jac, float(big @ big)

        res, jac, f = total(q)
        lam = 1e-3
        k = 0
        while k < self.max_iterations:
            k += 1
            grad = jac.T @ res
            at_lo = q <= LOWER_LIMITS + 1e-12
            at_hi = q >= UPPER_LIMITS - 1e-12
            free = ~((at_lo & (grad > 0)) | (at_hi & (grad < 0)))  # would be pushed out
            if not np.any(free):
                break
            jf = jac[:, free]
            h = jf.T @ jf
            accepted = False
            for _ in range(10):
                a = h + lam * (np.diag(np.diag(h)) + 1e-9 * np.eye(h.shape[0]))
                dq = np.zeros_like(q)
                dq[free] = np.linalg.solve(a, -(jf.T @ res))
                q_new = np.clip(q + dq, LOWER_LIMITS, UPPER_LIMITS)
                res_new, jac_new, f_new = total(q_new)
                if f_new < f:
                    accepted = True
                    break
                lam *= 4.0
            if not accepted:
                break
            step = float(np.max(np.abs(q_new - q)))
            rel = (f - f_new) / max(f, 1e-300)
            q, res, jac, f = q_new, res_new, jac_new, f_new
            lam = max(lam / 3.0, 1e-9)
            if step < 1e-9 or rel < 1e-12:
                break
        return q, k
