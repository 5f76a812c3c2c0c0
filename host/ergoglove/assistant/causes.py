"""The six causes of leaving the ergonomic window and the robot's response to each
(Shafti et al. 2019, section II.B; working note), in the body frame (x right,
y anterior, z up; ``s`` = +1 right arm, -1 left arm).

Angles are the calibrated, signed body-frame angles of ``ergoglove.ergonomics.angles``
and the wrist angles of ``ergoglove.ergonomics.wrist``:
alpha_s = upper_arm_flexion, alpha_c = upper_arm_abduction, beta_s = elbow_flexion,
beta_t = forearm_lateral, wrist flexion (+) / extension (-), gamma = radial (+, "up" in
the welding grip) / ulnar (-) deviation.

1. upper arm sagittal, |alpha_s| > 20:   t = (0, -a sin alpha_s, -a (1 - cos alpha_s))
2. upper arm coronal, alpha_c > 10:     t = (-s a sin alpha_c, 0, -a (1 - cos alpha_c))
3. lower arm sagittal, beta_s outside 60..100 (target 90):
                                        t = (0, b (1 - sin beta_s), b cos beta_s)
4. lower arm transversal, |beta_t| > 10: t = (-s b sin beta_t, b (1 - cos beta_t), 0)
5. wrist transversal (flexion/extension in the grip): rotate the workpiece about the
   vertical axis (body z) through the target by the wrist angle in the opposite
   direction.  In the grip the hand turns by +s*flexion about z (flexion of the right
   hand swings the fingers to the left, counter-clockwise seen from above), so the
   workpiece turns by -s*flexion about +z.
6. wrist sagittal (radial/ulnar deviation in the grip), L = hand + tool length:
                                        t = (0, L (1 - cos gamma), -L sin gamma)
   or, as the option ``cause6="tilt"`` (``wrist_sagittal_tilt``): that translation
   plus a tilt of the workpiece by -gamma about the horizontal axis (body x) through
   the target, i.e. the workpiece turned by -gamma about the wrist.  The translation
   alone moves the target to where a straight wrist puts the tool tip, which is enough
   when the wrist bends to reach a point; when it bends to keep a tool square to a
   tilted face (a drill, a screwdriver), a translation cannot turn the face and the
   deviation comes back.

Priority: 2, 4 (coronal/transversal of upper and lower arm), then 5, 6 (wrist), then 1
(upper arm sagittal), then 3 (lower arm sagittal).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class Cause(enum.IntEnum):
    UPPER_ARM_SAGITTAL = 1
    UPPER_ARM_CORONAL = 2
    LOWER_ARM_SAGITTAL = 3
    LOWER_ARM_TRANSVERSAL = 4
    WRIST_TRANSVERSAL = 5
    WRIST_SAGITTAL = 6


PRIORITY: tuple[Cause, ...] = (
    Cause.UPPER_ARM_CORONAL,
    Cause.LOWER_ARM_TRANSVERSAL,
    Cause.WRIST_TRANSVERSAL,
    Cause.WRIST_SAGITTAL,
    Cause.UPPER_ARM_SAGITTAL,
    Cause.LOWER_ARM_SAGITTAL,
)


@dataclass(frozen=True)
class CauseThresholds:
    """The ergonomic window of the paper (degrees)."""

    upper_arm_sagittal_deg: float = 20.0
    abduction_deg: float = 10.0
    elbow_min_deg: float = 60.0
    elbow_max_deg: float = 100.0
    forearm_lateral_deg: float = 10.0
    wrist_flexion_deg: float = 5.0  # the wrist's neutral band
    wrist_deviation_deg: float = 10.0

    def narrowed(self, margin_deg: float) -> CauseThresholds:
        """The window shrunk by ``margin_deg`` on every edge: a cause that holds stays
        held until its angle is back inside this narrower window (hysteresis).  Each
        edge's margin is capped at half its half-width, so that a narrow band (a wrist
        neutral band of 2 deg) keeps an inside."""
        m = float(margin_deg)
        if not (math.isfinite(m) and m >= 0.0):
            raise ValueError(f"hysteresis must be a finite angle >= 0, got {margin_deg!r}")

        def cap(half_width: float) -> float:
            return min(m, max(half_width, 0.0) / 2.0)

        e = cap((self.elbow_max_deg - self.elbow_min_deg) / 2.0)
        return CauseThresholds(
            self.upper_arm_sagittal_deg - cap(self.upper_arm_sagittal_deg),
            self.abduction_deg - cap(self.abduction_deg),
            self.elbow_min_deg + e, self.elbow_max_deg - e,
            self.forearm_lateral_deg - cap(self.forearm_lateral_deg),
            self.wrist_flexion_deg - cap(self.wrist_flexion_deg),
            self.wrist_deviation_deg - cap(self.wrist_deviation_deg))


@dataclass(frozen=True)
class CauseAngles:
    """The six angles the causes look at (degrees; floats or arrays)."""

    alpha_s: FloatArray
    alpha_c: FloatArray
    beta_s: FloatArray
    beta_t: FloatArray
    wrist_flexion: FloatArray
    wrist_up: FloatArray  # gamma: + radial (up in the grip), - ulnar


def active_causes(angles: CauseAngles, th: CauseThresholds) -> BoolArray:
    """(..., 6) bool: column k is cause k+1 (strict inequalities: on the line is inside)."""
    with np.errstate(invalid="ignore"):
        cols = [
            np.abs(angles.alpha_s) > th.upper_arm_sagittal_deg,
            np.asarray(angles.alpha_c) > th.abduction_deg,
            (np.asarray(angles.beta_s) < th.elbow_min_deg)
            | (np.asarray(angles.beta_s) > th.elbow_max_deg),
            np.abs(angles.beta_t) > th.forearm_lateral_deg,
            np.abs(angles.wrist_flexion) > th.wrist_flexion_deg,
            np.abs(angles.wrist_up) > th.wrist_deviation_deg,
        ]
    shape = np.broadcast_shapes(*(np.shape(c) for c in cols))
    return np.stack([np.broadcast_to(c, shape) for c in cols], axis=-1)


def active_causes_scalar(
    alpha_s: float, alpha_c: float, beta_s: float, beta_t: float, wrist_flexion: float,
    wrist_up: float, th: CauseThresholds,
) -> tuple[bool, bool, bool, bool, bool, bool]:
    """:func:`active_causes` for one frame of floats (no numpy: the stream assistant
    calls it per sample).  Same comparisons; NaN is never active."""
    return (
        abs(alpha_s) > th.upper_arm_sagittal_deg,
        alpha_c > th.abduction_deg,
        beta_s < th.elbow_min_deg or beta_s > th.elbow_max_deg,
        abs(beta_t) > th.forearm_lateral_deg,
        abs(wrist_flexion) > th.wrist_flexion_deg,
        abs(wrist_up) > th.wrist_deviation_deg,
    )


@dataclass(frozen=True)
class Response:
    """What the robot should do with the workpiece, in the body frame.

    translation_m: (tx, ty, tz) metres, or None.
    rotation_axis / rotation_deg: a rotation about ``rotation_axis`` (unit, body frame)
        through the target point, right-hand rule, or None.
    """

    translation_m: tuple[float, float, float] | None = None
    rotation_axis: tuple[float, float, float] | None = None
    rotation_deg: float | None = None


CAUSE6_RESPONSES: tuple[str, ...] = ("translation", "tilt")


def wrist_sagittal_tilt(angles: CauseAngles, hand_tool_length: float) -> Response:
    """Response 6 as the wrist's own rotation: the note's translation, plus a tilt of the
    workpiece by -gamma about the horizontal axis (body x) through the target.  Together
    they turn the workpiece by -gamma about the wrist: the target goes where a straight
    wrist puts the tool tip (the translation) and its face turns square to that straight
    tool (the tilt).  In the grip (palm parallel to the sagittal plane) radial deviation
    gamma > 0 lifts the tool by gamma about the person's x axis; both arms alike (x points
    to the person's right for either, radial is "up" for either hand held thumb up)."""
    g = math.radians(float(angles.wrist_up))
    L = hand_tool_length
    return Response(translation_m=(0.0, L * (1 - math.cos(g)), -L * math.sin(g)),
                    rotation_axis=(1.0, 0.0, 0.0), rotation_deg=-float(angles.wrist_up))


def response(
    cause: Cause,
    angles: CauseAngles,
    *,
    upper_arm_length: float,
    lower_arm_length: float,
    hand_tool_length: float,
    s: int,
    cause6: str = "translation",
) -> Response:
    """The working note's response to ``cause`` for scalar angles (``cause6``:
    "translation", the note's formula, or "tilt": :func:`wrist_sagittal_tilt`)."""
    a, b, L = upper_arm_length, lower_arm_length, hand_tool_length
    rad = math.radians
    if cause is Cause.UPPER_ARM_SAGITTAL:
        al = rad(float(angles.alpha_s))
        return Response(translation_m=(0.0, -a * math.sin(al), -a * (1 - math.cos(al))))
    if cause is Cause.UPPER_ARM_CORONAL:
        al = rad(float(angles.alpha_c))
        return Response(translation_m=(-s * a * math.sin(al), 0.0, -a * (1 - math.cos(al))))
    if cause is Cause.LOWER_ARM_SAGITTAL:
        be = rad(float(angles.beta_s))
        return Response(translation_m=(0.0, b * (1 - math.sin(be)), b * math.cos(be)))
    if cause is Cause.LOWER_ARM_TRANSVERSAL:
        be = rad(float(angles.beta_t))
        return Response(translation_m=(-s * b * math.sin(be), b * (1 - math.cos(be)), 0.0))
    if cause is Cause.WRIST_TRANSVERSAL:
        return Response(rotation_axis=(0.0, 0.0, 1.0),
                        rotation_deg=-s * float(angles.wrist_flexion))
    if cause is Cause.WRIST_SAGITTAL:
        if cause6 == "tilt":
            return wrist_sagittal_tilt(angles, L)
        if cause6 != "translation":
            raise ValueError(f"cause6 must be one of {CAUSE6_RESPONSES}, got {cause6!r}")
        g = rad(float(angles.wrist_up))
        return Response(translation_m=(0.0, L * (1 - math.cos(g)), -L * math.sin(g)))
    raise ValueError(f"unknown cause {cause!r}")
