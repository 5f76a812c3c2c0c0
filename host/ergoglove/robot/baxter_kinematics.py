"""Baxter arm kinematics: forward kinematics, geometric Jacobian, inverse kinematics.

Source of every number here: Rethink Robotics' ``baxter_description`` URDF (``baxter.urdf``
in ``baxter_common``), as restated in ``shared/reference/method.md``.

Frames. ``base`` is Baxter's base/torso frame (the URDF's ``torso`` link coincides with
``base``): x forward (out of the robot's chest), y to the robot's left, z up. The end
frame is ``<side>_gripper``: the URDF's ``<side>_hand`` (0.11355 m past w2) plus the
gripper base (0.025 m further along hand z). Its z axis points out of the gripper.

Chains. Each joint is ``T_parent_child(q) = Trans(xyz) @ RPY(rpy) @ Rz(q)`` (every Baxter
arm joint turns about its local z). The left arm is the URDF verbatim. The right arm
*mirrors only the torso -> arm-mount transform*: mount y negated (-0.219645) and mount yaw
negated (-0.7854 rad). Everything past the mount (the seven joint origins, hand, gripper)
is the same numbers as the left arm, exactly as in Rethink's URDF; the arm frames are not
reflected (a reflection would make them left-handed). Consequence, checked in the tests:
with ``q_mirror = (-s0, s1, -e0, e1, -w0, w1, -w2)`` every joint and the gripper of the
right arm sit at the y-mirror image of the left arm's, the gripper frames are exact mirror
images (``R_right = M R_left M``, ``M = diag(1, -1, 1)``), the frames of the pitch joints
s1 e1 w1 are mirror images turned by pi about their x axis (their z axes reverse, which is
why their angles keep their sign), and the neutral pose (all twist joints 0) is
y-symmetric between the two arms.

Jacobian rows are ``(v_x, v_y, v_z, w_x, w_y, w_z)`` in the base frame: the linear velocity
of the gripper origin and the angular velocity of the gripper frame, per rad/s of each
joint.

IK is damped least squares (Levenberg-Marquardt: the damping shrinks after a step that
lowers the error and grows after one that does not), with joint limits as an active set
(a joint whose step would cross its limit is put on the limit and the others re-solved),
and deterministic random restarts inside the limits. It never returns an approximate
answer as success: ``IKResult.success`` is true only within the stated tolerances, and a
target beyond the arm's reach bound is reported without iterating.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from .transforms import FloatArray, make_transform, rotation_from_rpy, rotvec_from_matrix

__all__ = [
    "ARM_JOINT_ORIGINS",
    "ELECTRIC_GRIPPER_OFFSET_Z",
    "GRIPPER_OFFSET_Z",
    "HAND_OFFSET_Z",
    "JOINT_LOWER",
    "JOINT_SUFFIXES",
    "JOINT_UPPER",
    "JOINT_VELOCITY_LIMITS",
    "LEFT_MOUNT_ORIGIN",
    "NEUTRAL_POSE",
    "ArmKinematics",
    "IKResult",
    "JointOrigin",
    "Side",
]

Side = Literal["left", "right"]

JOINT_SUFFIXES: tuple[str, ...] = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")

# Position limits (rad), baxter.urdf <limit lower upper>.
JOINT_LOWER: FloatArray = np.array([-1.70168, -2.147, -3.05418, -0.05, -3.059, -1.5708, -3.059])
JOINT_UPPER: FloatArray = np.array([1.70168, 1.047, 3.05418, 2.618, 3.059, 2.094, 3.059])
# Velocity limits (rad/s), baxter.urdf <limit velocity>: shoulder and elbow 1.5, wrist 4.0.
JOINT_VELOCITY_LIMITS: FloatArray = np.array([1.5, 1.5, 1.5, 1.5, 4.0, 4.0, 4.0])
# Rethink's "neutral" arm pose (baxter_interface Limb.move_to_neutral), s0..w2.
NEUTRAL_POSE: FloatArray = np.array([0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])

for _a in (JOINT_LOWER, JOINT_UPPER, JOINT_VELOCITY_LIMITS, NEUTRAL_POSE):
    _a.setflags(write=False)


@dataclass(frozen=True, slots=True)
class JointOrigin:
    """A URDF ``<origin xyz rpy>``: metres and radians."""

    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]

    def transform(self) -> FloatArray:
        return make_transform(rotation_from_rpy(*self.rpy), self.xyz)


LEFT_MOUNT_ORIGIN = JointOrigin((0.024645, 0.219645, 0.118588), (0.0, 0.0, 0.7854))
_HALF_PI = math.pi / 2.0
ARM_JOINT_ORIGINS: tuple[JointOrigin, ...] = (
    JointOrigin((0.055695, 0.0, 0.011038), (0.0, 0.0, 0.0)),  # s0
    JointOrigin((0.069, 0.0, 0.27035), (-_HALF_PI, 0.0, 0.0)),  # s1
    JointOrigin((0.102, 0.0, 0.0), (_HALF_PI, 0.0, _HALF_PI)),  # e0
    JointOrigin((0.069, 0.0, 0.26242), (-_HALF_PI, -_HALF_PI, 0.0)),  # e1
    JointOrigin((0.10359, 0.0, 0.0), (_HALF_PI, 0.0, _HALF_PI)),  # w0
    JointOrigin((0.01, 0.0, 0.2707), (-_HALF_PI, -_HALF_PI, 0.0)),  # w1
    JointOrigin((0.115975, 0.0, 0.0), (_HALF_PI, 0.0, _HALF_PI)),  # w2
)
HAND_OFFSET_Z = 0.11355  # w2 -> <side>_hand
GRIPPER_OFFSET_Z = 0.025  # <side>_hand -> <side>_gripper (the gripper base, no fingers)
# A Baxter with Rethink's electric gripper reports its endpoint 0.133 m beyond the gripper
# base (rethink_ee_description); pass this as ``tool_offset_z`` for such an arm.
ELECTRIC_GRIPPER_OFFSET_Z = GRIPPER_OFFSET_Z + 0.133


def mount_origin(side: Side) -> JointOrigin:
    """torso -> <side>_arm_mount; the right arm mirrors y and the yaw (see module doc)."""
    if side == "left":
        return LEFT_MOUNT_ORIGIN
    if side == "right":
        x, y, z = LEFT_MOUNT_ORIGIN.xyz
        r, p, yaw = LEFT_MOUNT_ORIGIN.rpy
        return JointOrigin((x, -y, z), (r, p, -yaw))
    raise ValueError(f"side must be 'left' or 'right', not {side!r}")


@dataclass(frozen=True, slots=True)
class IKResult:
    """Outcome of an IK solve. ``q`` is always within the joint limits; it is the solution
    when ``success``, otherwise the best attempt (lowest error), for diagnosis only."""

    success: bool
    q: FloatArray  # (7,) rad, s0..w2
    position_error: float  # m, |p_target - p(q)|
    orientation_error: float  # rad, angle of R_target R(q)^T (reported even if position-only)
    iterations: int  # over all attempts
    attempts: int  # 1 + restarts used
    position_only: bool
    reason: str = ""  # why it failed; empty on success
    tolerances: tuple[float, float] = field(default=(0.0, 0.0))  # (m, rad) it was judged by


class ArmKinematics:
    """Kinematics of one Baxter arm (``side`` 'left' or 'right'), base frame -> gripper."""

    # Reach bound: |s0 origin -> s1 origin| plus every link length after s1, plus a margin.
    # A gripper target farther than this from the s0 origin cannot be reached by any q.
    _REACH_MARGIN = 0.01

    def __init__(self, side: Side, tool_offset_z: float = GRIPPER_OFFSET_Z) -> None:
        """``tool_offset_z``: <side>_hand -> endpoint along the hand's z (m); default the
        URDF's gripper base (0.025), ``ELECTRIC_GRIPPER_OFFSET_Z`` for the electric one."""
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', not {side!r}")
        if isinstance(tool_offset_z, bool) or not isinstance(tool_offset_z, int | float) \
                or not (math.isfinite(tool_offset_z) and 0.0 <= tool_offset_z <= 0.5):
            raise ValueError(f"tool_offset_z must be 0..0.5 m, got {tool_offset_z!r}")
        self.tool_offset_z = float(tool_offset_z)
        self.side: Side = side
        self.joint_names: tuple[str, ...] = tuple(f"{side}_{j}" for j in JOINT_SUFFIXES)
        self.lower = JOINT_LOWER
        self.upper = JOINT_UPPER
        self.velocity_limits = JOINT_VELOCITY_LIMITS
        self.T_base_mount = mount_origin(side).transform()
        self._origins = [o.transform() for o in ARM_JOINT_ORIGINS]
        # origin_i @ Rz(q) = A_i + cos(q) C_i + sin(q) S_i (Rz is linear in cos, sin):
        # the chain needs one matrix product per joint and no per-joint array building.
        o = np.stack(self._origins)
        self._o_fixed = np.zeros_like(o)
        self._o_fixed[:, :, 2:] = o[:, :, 2:]
        self._o_cos = np.zeros_like(o)
        self._o_cos[:, :, :2] = o[:, :, :2]
        self._o_sin = np.zeros_like(o)
        self._o_sin[:, :, 0] = o[:, :, 1]
        self._o_sin[:, :, 1] = -o[:, :, 0]
        self._T_w2_gripper = make_transform(np.eye(3),
                                            (0.0, 0.0, HAND_OFFSET_Z + self.tool_offset_z))
        s0 = self.T_base_mount @ self._origins[0]
        self.s0_origin: FloatArray = s0[:3, 3].copy()
        links = [np.linalg.norm(o.xyz) for o in ARM_JOINT_ORIGINS[1:]]
        self.max_reach = float(sum(links) + HAND_OFFSET_Z + self.tool_offset_z
                               + self._REACH_MARGIN)

    # ---- forward kinematics -------------------------------------------------------------

    def joint_frames(self, q: npt.ArrayLike) -> list[FloatArray]:
        """Base-frame transforms of the seven joint frames (after each joint's rotation),
        followed by the gripper frame: 8 matrices."""
        return list(self._frames(self._as_q(q)))

    def _frames(self, qa: FloatArray) -> FloatArray:
        """``joint_frames`` as one (8, 4, 4) array."""
        return self.joint_frames_batch(qa[None])[0]

    def joint_frames_batch(self, qs: npt.ArrayLike) -> FloatArray:
        """``joint_frames`` of m configurations at once: (m, 7) -> (m, 8, 4, 4)."""
        qa = np.asarray(qs, dtype=float)
        if qa.ndim != 2 or qa.shape[1] != 7:
            raise ValueError(f"qs must have shape (m, 7), got {qa.shape}")
        local = (self._o_fixed + np.cos(qa)[:, :, None, None] * self._o_cos
                 + np.sin(qa)[:, :, None, None] * self._o_sin)
        out = np.empty((len(qa), 8, 4, 4))
        t = self.T_base_mount
        for i in range(7):
            t = out[:, i] = t @ local[:, i]
        out[:, 7] = t @ self._T_w2_gripper
        return out

    def fk(self, q: npt.ArrayLike) -> FloatArray:
        """4x4 pose of the gripper in the base frame."""
        return self.joint_frames(q)[-1]

    def jacobian(self, q: npt.ArrayLike) -> FloatArray:
        """Geometric Jacobian, 6x7, base frame, rows (v; w) of the gripper origin."""
        return self._fk_and_jacobian(self._as_q(q))[1]

    def _fk_and_jacobian(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        frames = self._frames(q)
        end = frames[7]
        stack = frames[:7]
        # Joint i turns about z of its frame; rotating by q_i about z leaves z and the
        # origin unchanged, so the post-rotation frame gives the axis and the point.
        z = stack[:, :3, 2]
        r = end[:3, 3] - stack[:, :3, 3]
        jac = np.empty((6, 7))
        # z x r, written out (np.cross costs more than the product on 7 rows)
        jac[0] = z[:, 1] * r[:, 2] - z[:, 2] * r[:, 1]
        jac[1] = z[:, 2] * r[:, 0] - z[:, 0] * r[:, 2]
        jac[2] = z[:, 0] * r[:, 1] - z[:, 1] * r[:, 0]
        jac[3:] = z.T
        return end, jac

    # ---- limits ---------------------------------------------------------------------------

    def within_limits(self, q: npt.ArrayLike, tol: float = 1e-9) -> bool:
        qa = np.asarray(q, dtype=float)
        return bool(np.all(qa >= self.lower - tol) and np.all(qa <= self.upper + tol))

    def clamp(self, q: npt.ArrayLike) -> FloatArray:
        return np.clip(np.asarray(q, dtype=float), self.lower, self.upper)

    def as_dict(self, q: npt.ArrayLike) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.joint_names, self._as_q(q), strict=True)}

    def from_dict(self, positions: dict[str, float]) -> FloatArray:
        """Joint dict (baxter_interface names, e.g. 'left_s0') -> array; every joint needed."""
        unknown = set(positions) - set(self.joint_names)
        if unknown:
            raise ValueError(f"unknown joints for the {self.side} arm: {sorted(unknown)}")
        missing = [n for n in self.joint_names if n not in positions]
        if missing:
            raise ValueError(f"missing joints: {missing}")
        return np.array([float(positions[n]) for n in self.joint_names])

    @staticmethod
    def _as_q(q: npt.ArrayLike) -> FloatArray:
        qa = np.asarray(q, dtype=float)
        if qa.shape != (7,):
            raise ValueError(f"q must have shape (7,), got {qa.shape}")
        return qa

    # ---- inverse kinematics ---------------------------------------------------------------

    def ik(
        self,
        target: npt.ArrayLike,
        seed: npt.ArrayLike | None = None,
        *,
        position_only: bool = False,
        tol_position: float = 1e-4,
        tol_orientation: float = 1e-3,
        max_iterations: int = 100,
        max_restarts: int = 20,
        rng_seed: int = 0,
    ) -> IKResult:
        """Joint angles putting the gripper at ``target``.

        ``target``: a 4x4 base-frame gripper pose, or a 3-vector position (then
        position-only). ``position_only`` ignores the target's rotation. ``seed``: the
        first starting point (default: neutral); restarts then draw uniformly inside the
        limits from ``numpy.random.default_rng(rng_seed)``, so a call is deterministic.
        Success means within ``tol_position`` (m) and, unless position-only,
        ``tol_orientation`` (rad).
        """
        tgt = np.asarray(target, dtype=float)
        if tgt.shape == (3,):
            position_only = True
            p_t, r_t = tgt, np.eye(3)
        elif tgt.shape == (4, 4):
            p_t, r_t = tgt[:3, 3], tgt[:3, :3]
        else:
            raise ValueError(f"target must be 4x4 or a 3-vector, got shape {tgt.shape}")
        tols = (tol_position, tol_orientation)
        q0 = NEUTRAL_POSE.copy() if seed is None else self.clamp(self._as_q(seed))

        def fail(reason: str, q: FloatArray, it: int, att: int) -> IKResult:
            pe, oe = self._errors(q, p_t, r_t)
            return IKResult(False, q, pe, oe, it, att, position_only, reason, tols)

        if not np.all(np.isfinite(tgt)):
            return fail("target is not finite", q0, 0, 0)
        if not position_only:
            rr = r_t.T @ r_t
            if not (np.allclose(rr, np.eye(3), atol=1e-6) and np.linalg.det(r_t) > 0):
                return fail("target rotation is not a rotation matrix", q0, 0, 0)
        dist = float(np.linalg.norm(p_t - self.s0_origin))
        if dist > self.max_reach:
            return fail(
                f"beyond reach: {dist:.3f} m from the s0 joint > bound {self.max_reach:.3f} m",
                q0, 0, 0)

        rng = np.random.default_rng(rng_seed)
        best_q, best_cost = q0, math.inf
        iterations = 0
        for attempt in range(max_restarts + 1):
            start = q0 if attempt == 0 else rng.uniform(self.lower, self.upper)
            q, cost, its, ok = self._dls(start, p_t, r_t, position_only, tols, max_iterations)
            iterations += its
            if ok:
                pe, oe = self._errors(q, p_t, r_t)
                return IKResult(True, q, pe, oe, iterations, attempt + 1, position_only, "", tols)
            if cost < best_cost:
                best_q, best_cost = q, cost
        return fail(
            f"no solution within tolerance after {max_restarts + 1} attempts "
            "(target outside the reachable workspace or joint limits)",
            best_q, iterations, max_restarts + 1)

    def _errors(self, q: FloatArray, p_t: FloatArray, r_t: FloatArray) -> tuple[float, float]:
        t = self.fk(q)
        pe = float(np.linalg.norm(p_t - t[:3, 3]))
        oe = float(np.linalg.norm(rotvec_from_matrix(r_t @ t[:3, :3].T)))
        return pe, oe

    def _dls(
        self,
        q: FloatArray,
        p_t: FloatArray,
        r_t: FloatArray,
        position_only: bool,
        tols: tuple[float, float],
        max_iterations: int,
    ) -> tuple[FloatArray, float, int, bool]:
        """One damped-least-squares run from ``q``: (q, cost, iterations, converged)."""
        rows = 3 if position_only else 6
        lo, hi = self.lower, self.upper

        def residual(t: FloatArray) -> FloatArray:
            e = np.empty(rows)
            e[:3] = p_t - t[:3, 3]
            if not position_only:
                e[3:] = rotvec_from_matrix(r_t @ t[:3, :3].T)
            return e

        t, jac = self._fk_and_jacobian(q)
        e = residual(t)
        cost = float(e @ e)
        lam = 1e-2
        for it in range(1, max_iterations + 1):
            if self._converged(e, position_only, tols):
                return q, cost, it - 1, True
            j = jac[:rows]
            # Linearisation is only trusted locally: cap the step the error asks for.
            e_step = e.copy()
            n = float(np.linalg.norm(e_step[:3]))
            if n > 0.1:
                e_step[:3] *= 0.1 / n
            if not position_only:
                n = float(np.linalg.norm(e_step[3:]))
                if n > 0.5:
                    e_step[3:] *= 0.5 / n
            q_new = self._limited_step(q, j, e_step, lam, lo, hi)
            t_new, jac_new = self._fk_and_jacobian(q_new)
            e_new = residual(t_new)
            cost_new = float(e_new @ e_new)
            if cost_new < cost:
                q, e, cost, jac = q_new, e_new, cost_new, jac_new
                lam = max(lam * 0.5, 1e-6)
            else:
                lam *= 4.0
                if lam > 1e3:  # stuck in a local minimum or against the limits
                    return q, cost, it, False
        return q, cost, max_iterations, self._converged(e, position_only, tols)

    @staticmethod
    def _converged(e: FloatArray, position_only: bool, tols: tuple[float, float]) -> bool:
        if float(np.linalg.norm(e[:3])) > tols[0]:
            return False
        return position_only or float(np.linalg.norm(e[3:])) <= tols[1]

    @staticmethod
    def _limited_step(
        q: FloatArray, j: FloatArray, e: FloatArray, lam: float, lo: FloatArray, hi: FloatArray
    ) -> FloatArray:
        """DLS step with the joint limits as an active set: joints whose step would cross a
        limit are set on it and the rest re-solved for what remains of the error."""
        free = np.ones(7, dtype=bool)
        fixed_dq = np.zeros(7)
        rows = j.shape[0]
        for _ in range(7):
            jf = j[:, free]
            e_rem = e - j[:, ~free] @ fixed_dq[~free]
            dq_free = jf.T @ np.linalg.solve(jf @ jf.T + (lam * lam) * np.eye(rows), e_rem)
            dq = fixed_dq.copy()
            dq[free] = dq_free
            q_new = q + dq
            over = free & ((q_new < lo) | (q_new > hi))
            if not over.any():
                return np.clip(q_new, lo, hi)
            fixed_dq[over] = np.clip(q_new[over], lo[over], hi[over]) - q[over]
            free &= ~over
            if not free.any():
                break
        return np.clip(q + fixed_dq, lo, hi)
