"""Kinematics of the simulated working arm: 7 joint angles -> joints, segments, tool.

All in the worker's body frame (method.md: origin at the working shoulder, x to the
person's right, y anterior, z up). Segment frames follow ISB (Wu et al. 2005): X palmar /
anterior, Y proximal along the segment, Z = X x Y. Columns of a segment rotation are its
axes in the body frame (so its quaternion maps segment -> body, as ``ergonomics.quat``).

The seven angles, in radians, ``s`` = +1 right arm, -1 left arm:

0. ``flexion``     upper arm forward (+) / back (-): about body x
1. ``abduction``   upper arm out to the side (+): about the flexed y axis (by -s)
2. ``rotation``    humeral internal (+) / external (-) rotation about the humerus
3. ``elbow``       flexion, 0 = straight, about the humerus Z
4. ``pronation``   forearm pronation (+) / supination (-) from the thumb-up mid position
5. ``wrist_flex``  wrist flexion (+) / extension (-) (ISB alpha, about the forearm Z)
6. ``wrist_dev``   ulnar (+) / radial (-) deviation (ISB beta x s, floating X)

The order flexion-then-abduction was chosen so that joints 0 and 1 *are* the signed
angles the ergonomics engine measures (``upper_arm_flexion`` = atan2(u_y, -u_z),
``upper_arm_abduction`` = asin(s u_x)), and so that the hanging arm (all zero) is not a
gimbal singularity, as it would be for ISB's plane-of-elevation sequence. Angle 5 and 6
are exactly the wrist angles the glove measures (``wrist.py``), with no hand twist.

The tool leaves the grip along the hand's distal axis (-Y of the hand): its tip is
``grip + tool length`` from the wrist joint centre, its axis is that distal direction.
Every joint is a revolute axis through a known point, so the Jacobian is exact:
d(point)/dq_i = k_i w_i x (point - o_i), d(axis)/dq_i = k_i w_i x axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..ergonomics.skeleton import Arm, arm_sign

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "JOINT_NAMES",
    "LOWER_LIMITS",
    "NEUTRAL",
    "UPPER_LIMITS",
    "ArmGeometry",
    "ArmPose",
    "forward",
    "segment_frames",
]

JOINT_NAMES: tuple[str, ...] = (
    "flexion", "abduction", "rotation", "elbow", "pronation", "wrist_flex", "wrist_dev",
)
_D = math.radians
# Active ranges of motion, degrees (AAOS / Kapandji textbook values, rounded): shoulder
# flexion 170 / extension 50, abduction 150 in this sequence, adduction across the body 30,
# internal rotation 80 / external 60, elbow 0..145, pronation 80 / supination 85, wrist
# flexion 80 / extension 70, ulnar 35 / radial 20.
LOWER_LIMITS: FloatArray = np.radians([-50.0, -30.0, -60.0, 0.0, -85.0, -70.0, -20.0])
UPPER_LIMITS: FloatArray = np.radians([170.0, 150.0, 80.0, 145.0, 80.0, 80.0, 35.0])
# The calibration posture of the paper: upper arm hanging, elbow at 90 deg, thumb up,
# wrist straight. Also the posture a person drifts back to when nothing asks otherwise.
NEUTRAL: FloatArray = np.radians([0.0, 0.0, 0.0, 90.0, 0.0, 0.0, 0.0])
for _a in (LOWER_LIMITS, UPPER_LIMITS, NEUTRAL):
    _a.setflags(write=False)

# The humerus frame with the arm hanging: X anterior, Y up (proximal), Z = X x Y = +x.
_R0 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


# (from a flat tuple: nested lists cost a quarter more to convert, and the reach
# solver's inner loop builds seven of these per posture)
def _rx(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array((1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)).reshape(3, 3)


def _ry(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array((c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)).reshape(3, 3)


def _rz(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array((c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)).reshape(3, 3)


_X = np.array([1.0, 0.0, 0.0])
_ZERO = np.zeros(3)


@dataclass(frozen=True)
class ArmGeometry:
    """Lengths (m) of the working arm and its tool; ``arm`` picks the side."""

    arm: Arm
    upper_arm: float
    forearm: float
    wrist_to_tip: float  # wrist joint centre -> tool tip, along the hand

    @property
    def s(self) -> int:
        return arm_sign(self.arm)


@dataclass(frozen=True)
class ArmPose:
    """Everything the forward kinematics gives for one posture (body frame)."""

    q: FloatArray
    elbow: FloatArray
    wrist: FloatArray
    tip: FloatArray
    tool_axis: FloatArray  # unit, from the grip towards the tip
    R_upper: FloatArray  # humerus segment frame
    R_forearm: FloatArray
    R_hand: FloatArray
    axes: FloatArray  # (7, 3) joint axes w_i times their sign k_i
    centres: FloatArray  # (7, 3) a point on each axis

    def tip_jacobian(self) -> FloatArray:
        """(3, 7): d tip / d q."""
        return cross_t(self.axes, self.tip - self.centres)

    def axis_jacobian(self) -> FloatArray:
        """(3, 7): d tool_axis / d q."""
        return cross_t(self.axes, self.tool_axis)


def cross_t(a: FloatArray, b: FloatArray) -> FloatArray:
    """``np.cross(a, b).T`` for rows of 3-vectors, the same products and differences
    (bit for bit), without ``np.cross``'s generic axis handling, which cost more than the
    arithmetic in the reach solver's inner loop."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def forward(geom: ArmGeometry, q: npt.ArrayLike) -> ArmPose:
    """Forward kinematics of posture ``q`` (7 angles, rad)."""
    qa = np.asarray(q, dtype=np.float64)
    f, ab, rot, el, pr, wf, wd = qa.tolist()
    s = geom.s
    r1 = _rx(f)
    r2 = r1 @ _ry(-s * ab)
    r2r0 = r2 @ _R0
    r_hum = r2r0 @ _ry(s * rot)
    r_pre = r_hum @ _rz(el)
    r_fa = r_pre @ _ry(s * (pr + math.pi / 2.0))
    r_h1 = r_fa @ _rz(wf)
    r_hand = r_h1 @ _rx(s * wd)
    elbow = -geom.upper_arm * r_hum[:, 1]
    wrist = elbow - geom.forearm * r_fa[:, 1]
    axis = -r_hand[:, 1]
    tip = wrist + geom.wrist_to_tip * axis
    # np.array of the rows rather than np.stack: the same rows at a third of the cost
    axes = np.array([
        _X,
        -s * r1[:, 1],
        s * r2r0[:, 1],
        r_hum[:, 2],
        s * r_pre[:, 1],
        r_fa[:, 2],
        s * r_h1[:, 0],
    ])
    centres = np.array([_ZERO, _ZERO, _ZERO, elbow, elbow, wrist, wrist])
    return ArmPose(qa.copy(), elbow, wrist, tip, axis, r_hum, r_fa, r_hand, axes, centres)


def _batch_rot(axis: int, a: FloatArray) -> FloatArray:
    """(N, 3, 3) rotations about a coordinate axis by angles a (N,)."""
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[:, axis, axis] = 1.0
    out[:, i, i] = c
    out[:, j, j] = c
    out[:, i, j] = -s
    out[:, j, i] = s
    return out


def segment_frames(geom: ArmGeometry, q: npt.ArrayLike) -> tuple[FloatArray, ...]:
    """Vectorised forward kinematics for many postures (N, 7): (elbow, wrist, tip) (N, 3)
    and the segment frames (R_upper, R_forearm, R_hand) (N, 3, 3), body frame. Cheaper
    per posture than :func:`forward`, which also gives the Jacobian."""
    qa = np.atleast_2d(np.asarray(q, dtype=np.float64))
    s = geom.s
    r_hum = (_batch_rot(0, qa[:, 0]) @ _batch_rot(1, -s * qa[:, 1]) @ _R0
             @ _batch_rot(1, s * qa[:, 2]))
    r_fa = r_hum @ _batch_rot(2, qa[:, 3]) @ _batch_rot(1, s * (qa[:, 4] + math.pi / 2.0))
    r_hand = r_fa @ _batch_rot(2, qa[:, 5]) @ _batch_rot(0, s * qa[:, 6])
    elbow = -geom.upper_arm * r_hum[:, :, 1]
    wrist = elbow - geom.forearm * r_fa[:, :, 1]
    tip = wrist - geom.wrist_to_tip * r_hand[:, :, 1]
    return elbow, wrist, tip, r_hum, r_fa, r_hand
