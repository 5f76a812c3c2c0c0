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
   workpiece turns by -s*flexion about +z.  That holds with the thumb up; a pronated
   forearm tilts the flexion axis, and the option ``cause5_axis="forearm"``
   (``wrist_flexion_axis``, ``wrist_transversal_turn``) turns about the tilted axis.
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

Each of the formulas above moves one joint back and assumes the rest of the arm is in
the calibration posture (upper arm hanging, forearm horizontal and forward).
:func:`window_response` is the whole-arm form for causes 1-4 (``AssistantConfig.
response_rule = "window"``): the hand goes where it would be with the answered angle at
its reference and every other arm angle inside the window, by one body-model forward
kinematics from the measured angles and segment lengths.
"""

from __future__ import annotations

import enum
import functools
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

    # A window and its margin are a configuration's, narrowed at every decision (the
    # window rule's target): one object per pair (frozen, so shared safely).
    @functools.lru_cache(maxsize=64)  # noqa: B019 - few windows, alive as configurations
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
            *active_wrist_causes(angles.wrist_flexion, angles.wrist_up, th),
        ]
    shape = np.broadcast_shapes(*(np.shape(c) for c in cols))
    return np.stack([np.broadcast_to(c, shape) for c in cols], axis=-1)


def active_wrist_causes(wrist_flexion: npt.ArrayLike, wrist_up: npt.ArrayLike,
                        th: CauseThresholds) -> tuple[BoolArray, BoolArray]:
    """Causes 5 and 6 of :func:`active_causes` (its last two columns) alone, for a
    column of wrist angles."""
    with np.errstate(invalid="ignore"):
        return (np.abs(wrist_flexion) > th.wrist_flexion_deg,
                np.abs(wrist_up) > th.wrist_deviation_deg)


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
CAUSE5_AXES: tuple[str, ...] = ("vertical", "forearm", "hand")


def wrist_flexion_axis(angles: CauseAngles, forearm_up: npt.ArrayLike, s: int
                       ) -> tuple[float, float, float] | None:
    """The wrist's flexion axis (the forearm segment's Z, ISB) in the body frame, from
    the forearm's direction (the camera's arm angles) and its roll about that direction
    (``forearm_up``: world up in the forearm segment's axes, ``WristModel.forearm_up``;
    the glove's forearm IMU, heading-free).  In the welding grip (thumb up) it is
    ``s * z``, the note's vertical; a pronated forearm tilts it, and a flexion (or
    extension) of the wrist then turns the hand about that tilted axis, partly lifting
    or lowering the tool rather than turning it about the vertical.  None where the
    forearm points (nearly) straight up or down and its roll is not defined."""
    elev = forearm_elevation(float(angles.alpha_s), float(angles.alpha_c),
                             float(angles.beta_s), float(angles.beta_t))
    y = -forearm_direction(elev, float(angles.beta_t), s)  # segment Y: proximal
    up_seg = np.asarray(forearm_up, dtype=np.float64).reshape(3)
    e1 = np.array([0.0, 0.0, 1.0]) - y[2] * y  # up, square to the forearm
    n1, n2 = float(np.linalg.norm(e1)), math.hypot(float(up_seg[0]), float(up_seg[2]))
    if not (n1 > 0.1 and n2 > 0.1) or not np.all(np.isfinite(up_seg)):
        return None
    e1 /= n1
    e2 = np.cross(y, e1)
    # up = (a X + c Z) * n in the segment's X-Z plane; with X = Y x Z (ISB's Z = X x Y):
    # e1 = a X + c Z and Y x e1 = c X - a Z, so Z = c e1 - a e2.
    a, c = float(up_seg[0]) / n2, float(up_seg[2]) / n2
    z = c * e1 - a * e2
    return float(z[0]), float(z[1]), float(z[2])


def wrist_transversal_turn(angles: CauseAngles, axis: tuple[float, float, float] | None,
                           s: int) -> Response:
    """Response 5: turn the workpiece about the wrist's flexion axis through the target
    by the wrist's flexion, the other way.  ``axis`` None: the note's vertical
    (``s * z``, the welding grip's thumb-up forearm)."""
    if axis is None:
        return Response(rotation_axis=(0.0, 0.0, 1.0),
                        rotation_deg=-s * float(angles.wrist_flexion))
    return Response(rotation_axis=axis, rotation_deg=-float(angles.wrist_flexion))


def _axis_rotation(k: int, rad: float) -> FloatArray:
    c, s_ = math.cos(rad), math.sin(rad)
    i, j = [(1, 2), (2, 0), (0, 1)][k]
    r = np.eye(3)
    r[i, i] = r[j, j] = c
    r[i, j], r[j, i] = -s_, s_
    return r


def wrist_hand_turn(angles: CauseAngles, forearm_up: npt.ArrayLike, s: int
                    ) -> Response | None:
    """Responses 5 and 6 at once, where flexion and deviation hold together: turn the
    workpiece (about the target) by the inverse of the hand's whole rotation on the
    forearm - flexion about the forearm's Z, then deviation about the floating X (ISB;
    ``sim.arm``'s hand frame ``R_forearm Rz(flexion) Rx(s ulnar)``), both angles the
    glove's own - expressed in the body frame through the forearm's frame (Y from the
    camera's arm angles, Z from :func:`wrist_flexion_axis`).  With no deviation it is
    :func:`wrist_transversal_turn` about that axis.  A turn about the flexion axis
    alone leaves the deviation, and the person re-plans the arm around what is left.
    None where the forearm's roll cannot be read (the caller keeps response 5)."""
    z = wrist_flexion_axis(angles, forearm_up, s)
    if z is None:
        return None
    elev = forearm_elevation(float(angles.alpha_s), float(angles.alpha_c),
                             float(angles.beta_s), float(angles.beta_t))
    y = -forearm_direction(elev, float(angles.beta_t), s)
    zv = np.asarray(z, dtype=np.float64)
    r_fa = np.column_stack([np.cross(y, zv), y, zv])  # X = Y x Z (ISB: Z = X x Y)
    ulnar = -float(angles.wrist_up)  # wrist_up: + radial
    hand = _axis_rotation(2, math.radians(float(angles.wrist_flexion))) @ \
        _axis_rotation(0, math.radians(s * ulnar))
    r = r_fa @ hand.T @ r_fa.T  # the hand's rotation undone, in the body frame
    ang = math.acos(min(1.0, max(-1.0, (float(np.trace(r)) - 1.0) / 2.0)))
    if ang < 1e-9:
        return Response(rotation_axis=(float(zv[0]), float(zv[1]), float(zv[2])),
                        rotation_deg=0.0)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    w /= np.linalg.norm(w)
    return Response(rotation_axis=(float(w[0]), float(w[1]), float(w[2])),
                    rotation_deg=math.degrees(ang))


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


# --------------------------------------------------------------------------- window rule

# The references the paper's responses aim for (the calibration posture, working note):
# upper arm hanging, no abduction, elbow at 90 deg, forearm pointing forward.
_REFERENCE_DEG = {Cause.UPPER_ARM_SAGITTAL: 0.0, Cause.UPPER_ARM_CORONAL: 0.0,
                  Cause.LOWER_ARM_SAGITTAL: 90.0, Cause.LOWER_ARM_TRANSVERSAL: 0.0}


# The window rule aims the answered angle of a lower-arm cause (3, 4) at its reference
# (elbow 90 deg, forearm pointing forward) rather than at the narrowed edge: the worker
# re-plans the whole arm to the moved target and relaxes the upper arm towards hanging
# as well (the load's lever), which the body model keeps where it was, and that gives
# several degrees of the forearm's correction back (measured at the full set's
# `across`: aimed at -5 deg, the forearm settled at -11 deg while the adduction went from
# -11 to -3 deg; docs/experiment.md). Every other angle keeps the edge: with every
# lower-arm angle that is out at its reference, whatever the cause answered, the full
# set's `bend` rose to 1.59 assisted (3 trials; 1.22 with this rule, 1.13 before it).
WINDOW_TO_REFERENCE: frozenset[Cause] = frozenset({Cause.LOWER_ARM_SAGITTAL,
                                                   Cause.LOWER_ARM_TRANSVERSAL})


Vec3 = tuple[float, float, float]


def upper_arm_direction(alpha_s: float, alpha_c: float, s: int) -> FloatArray:
    """Unit upper-arm vector (shoulder -> elbow) in the body frame from the signed angles
    (``ergonomics.angles``: alpha_s = atan2(u_y, -u_z), alpha_c = asin(s u_x))."""
    return np.array(_upper_arm(alpha_s, alpha_c, s))


def forearm_direction(elevation: float, beta_t: float, s: int) -> FloatArray:
    """Unit forearm vector (elbow -> wrist) from its elevation above the horizontal in the
    sagittal projection (deg, + up) and its transversal angle beta_t = asin(s f_x)."""
    return np.array(_forearm(elevation, beta_t, s))


# The two directions as floats: a decision's response takes them six times, and numpy
# on three components (array, scale, add, dot) cost more than the trigonometry, most of
# all on the read thread's first decision after 10 ms away (issue 18's tail).
def _upper_arm(alpha_s: float, alpha_c: float, s: int) -> Vec3:
    p, c = math.radians(alpha_s), math.radians(alpha_c)
    return (s * math.sin(c), math.cos(c) * math.sin(p), -math.cos(c) * math.cos(p))


def _forearm(elevation: float, beta_t: float, s: int) -> Vec3:
    e, t = math.radians(elevation), math.radians(beta_t)
    return (s * math.sin(t), math.cos(t) * math.cos(e), math.cos(t) * math.sin(e))


def _tip(a: float, u: Vec3, b: float, f: Vec3) -> Vec3:
    """a u + b f: the tip of an arm of segments ``a`` along ``u`` and ``b`` along ``f``."""
    return (a * u[0] + b * f[0], a * u[1] + b * f[1], a * u[2] + b * f[2])


def forearm_elevation(alpha_s: float, alpha_c: float, beta_s: float, beta_t: float) -> float:
    """The forearm's elevation (deg) that gives elbow flexion ``beta_s`` with that upper
    arm and ``beta_t``: u.f = sin(beta_t) sin(alpha_c) + cos(alpha_c) cos(beta_t)
    sin(alpha_s - elevation) = cos(beta_s), on the branch where the elbow flexes
    forwards (the forearm in front of the upper arm's line).  Unreachable flexions are
    clipped to the nearest reachable one."""
    r = math.radians
    den = math.cos(r(alpha_c)) * math.cos(r(beta_t))
    k = (math.cos(r(beta_s)) - math.sin(r(beta_t)) * math.sin(r(alpha_c))) / max(den, 1e-9)
    return alpha_s - math.degrees(math.asin(min(1.0, max(-1.0, k))))


def window_posture(
    cause: Cause | None, angles: CauseAngles, window: CauseThresholds, margin_deg: float,
) -> tuple[float, float, float, float]:
    """The arm posture (alpha_s, alpha_c, forearm elevation, beta_t) a whole-arm
    response aims for: ``cause``'s angle at its reference (None: no angle is singled
    out), every other arm angle clamped into the window narrowed by ``margin_deg``
    (``CauseThresholds.narrowed``).  The forearm keeps its direction in the body frame
    unless its own angles must change, as the paper's upper-arm responses (1, 2) keep
    it: moving the upper arm alone changes the elbow's flexion, which is then clamped
    in turn."""
    n = window.narrowed(margin_deg)
    al_s, al_c = float(angles.alpha_s), float(angles.alpha_c)
    be_s, be_t = float(angles.beta_s), float(angles.beta_t)
    elev = forearm_elevation(al_s, al_c, be_s, be_t)
    lim = n.upper_arm_sagittal_deg
    al_s = 0.0 if cause is Cause.UPPER_ARM_SAGITTAL else min(lim, max(-lim, al_s))
    al_c = 0.0 if cause is Cause.UPPER_ARM_CORONAL else min(n.abduction_deg, al_c)
    lim = n.forearm_lateral_deg
    be_t = 0.0 if cause is Cause.LOWER_ARM_TRANSVERSAL else min(lim, max(-lim, be_t))
    u = _upper_arm(al_s, al_c, 1)  # u.f does not depend on the side
    f = _forearm(elev, be_t, 1)
    flex = math.degrees(math.acos(min(1.0, max(-1.0, u[0] * f[0] + u[1] * f[1]
                                               + u[2] * f[2]))))
    if cause is Cause.LOWER_ARM_SAGITTAL:
        flex_to: float | None = _REFERENCE_DEG[cause]
    elif not n.elbow_min_deg <= flex <= n.elbow_max_deg:
        flex_to = min(n.elbow_max_deg, max(n.elbow_min_deg, flex))
    else:
        flex_to = None
    if flex_to is not None:
        elev = forearm_elevation(al_s, al_c, flex_to, be_t)
    return al_s, al_c, elev, be_t


def window_response(
    cause: Cause,
    angles: CauseAngles,
    *,
    upper_arm_length: float,
    lower_arm_length: float,
    hand_tool_length: float,
    s: int,
    window: CauseThresholds,
    margin_deg: float,
    tool_lever_m: float = 0.0,
    to_reference: bool = False,
) -> Response:
    """The whole-arm response to causes 1-4 (the wrist's, 5 and 6, are :func:`response`).

    t = tip(target posture) - tip(current posture), both by the same forward kinematics
    from the measured angles (shoulder at the origin, ``a`` = upper arm, ``b`` = lower
    arm as calibrated, then ``tool_lever_m`` from the wrist to the tool's tip along the
    forearm: the tip is what must stay on the target, and a tool held along the hand
    sweeps with the forearm while the wrist is straight), the target posture from
    :func:`window_posture`:

    - ``to_reference=True``: ``cause``'s angle at its reference (the calibration
      posture's 0, 0, 90, 0 deg the paper's formulas aim for), every other arm angle
      clamped into the narrowed window.  Where the others need no clamping this *is*
      the working note's formula: for 1 and 2 the elbow's displacement, the forearm
      carried along (with the other upper-arm angle at 0, and while the carried forearm
      leaves the elbow's flexion inside), for 3 with the
      upper arm hanging and the forearm in the sagittal plane, for 4 with the forearm
      horizontal - for 3 and 4 with ``b`` replaced by ``b + tool_lever_m`` (the paper
      moves the wrist; 0 gives its formula exactly).
    - ``to_reference=False``: no angle singled out, every arm angle clamped into the
      window narrowed by ``margin_deg`` - the smallest move of this body model that
      brings the whole arm inside with a margin.  For one offending angle it is the
      formula above with that angle's target at the narrowed window's edge instead of
      its reference.

    Either way one move answers every arm angle that is out, instead of trading the
    answered one for the next (the worker re-plans the arm after each move:
    docs/experiment.md)."""
    if cause not in _REFERENCE_DEG:
        return response(cause, angles, upper_arm_length=upper_arm_length,
                        lower_arm_length=lower_arm_length,
                        hand_tool_length=hand_tool_length, s=s)
    # The tip is what must stay on the target: the tool leaves the grip along the hand,
    # and with the wrist straight (the window's wrist) it sweeps with the forearm.
    a, b = upper_arm_length, lower_arm_length + tool_lever_m
    al_s, al_c = float(angles.alpha_s), float(angles.alpha_c)
    be_t = float(angles.beta_t)
    elev = forearm_elevation(al_s, al_c, float(angles.beta_s), be_t)
    now = _tip(a, _upper_arm(al_s, al_c, s), b, _forearm(elev, be_t, s))
    aim = to_reference or cause in WINDOW_TO_REFERENCE
    ts, tc, te, tt = window_posture(cause if aim else None, angles, window, margin_deg)
    to = _tip(a, _upper_arm(ts, tc, s), b, _forearm(te, tt, s))
    return Response(translation_m=(to[0] - now[0], to[1] - now[1], to[2] - now[2]))
