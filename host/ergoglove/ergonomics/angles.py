"""Joint angles from a skeleton: the paper's four arm angles, their signed body-frame
versions, shoulder raise, neck and trunk.  Degrees throughout; NaN in, NaN out.

The paper's formulas (Shafti et al. 2019, section II.A; working note), with r_* joints:

- ``alpha_s = acos((r_t - r_n).(r_e - r_s))``          upper arm from hanging, unsigned
- ``alpha_c = acos((r_n - r_s).(r_e - r_s)) - 90``     upper arm away from the neck side
- ``beta_s  = acos((r_h - r_e).(r_e - r_s))``          elbow flexion, 0 = straight
- ``beta_t  = 90 - acos((r_s - r_n).(r_h - r_e))``     forearm out of the sagittal plane

(normalised dot products).  The signed versions use the body frame (x right, y
anterior, z up the trunk), with ``u = r_e - r_s`` and ``f = r_h - r_e`` in it and
``s = +1`` right arm, ``-1`` left arm:

- ``upper_arm_flexion   = atan2(u_y, -u_z)``: the projection on the sagittal plane;
  + flexion (elbow in front of the shoulder), - extension.  Ill-defined when the arm
  points straight out to the side (the projection vanishes): see ``sagittal_defined``.
- ``upper_arm_abduction = asin(s u_x / |u|)``: the angle between the arm and the
  sagittal plane; + abduction (out to the side), - adduction across the body.  This is
  the paper's ``alpha_c`` with the neck direction replaced by the body x axis, and it
  stays defined when the arm points forward (a coronal projection would not).
- ``elbow_flexion       = beta_s`` (frame-free, unsigned: hyperextension reads as flexion).
- ``forearm_lateral     = asin(s f_x / |f|)``: + out to the side, - across the midline;
  the paper's ``beta_t`` with the body x axis.
- ``shoulder_raise      = atan2(v_z, s v_x)`` for ``v = r_s - r_g``: elevation of the
  shoulder above the horizontal through the shoulder girdle's anchor ``r_g``, + raised
  (shrug); calibration removes its rest value. ``r_g`` is each tracker's own landmark
  (:func:`shoulder_anchor`): Azure Kinect's CLAVICLE_LEFT/RIGHT; Kinect v2's
  SpineShoulder and OpenNI's neck (both on the shoulder line); NaN - not scored - for
  MediaPipe (its "neck" is our mid-point of the shoulders) and for an Azure frame
  without its clavicle (its NECK sits well above the shoulders).

Step 2's "+1 working across the midline of the body or out to the side" (the
worksheet's rule, from joint positions): ``wrist_from_midline_m = s (r_h - m)_x`` and
``shoulder_from_midline_m = s (r_s - m)_x`` in the body frame, ``m`` the mid-point of
the shoulders: the wrist is across the midline when the first is < 0, out beyond the
shoulder when it exceeds the second (metres; no calibration offset).

Neck (relative to the trunk, ``h = head - neck`` in the body frame):
``neck_flexion = atan2(h_y, h_z)`` (+ forward, - extension), ``neck_side_bend =
atan2(h_x, h_z)`` (+ towards the right shoulder), ``neck_twist = atan2(e_y, e_x)`` for
``e = right_ear - left_ear`` (+ head turned to the left; NaN if the source has no ears).

Trunk (relative to gravity, ``g`` = world up in the body frame):
``trunk_flexion = atan2(-g_y, g_z)`` (+ leaning forward), ``trunk_side_bend =
atan2(-g_x, g_z)`` (+ bending to the right), ``trunk_twist = atan2(-k_y, k_x)`` for the
hip line ``k = right_hip - left_hip`` (+ shoulders turned to the left of the hips).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

import numpy as np
import numpy.typing as npt

from .bodyframe import trunk_axes
from .skeleton import Arm, Skeleton, arm_sign

FloatArray = npt.NDArray[np.float64]

# Below this sagittal-projection ratio (|proj| / |u| < sin 10 deg) the arm is within 10 deg
# of pointing straight out sideways and its flexion angle is noise.
SAGITTAL_DEFINED_MIN_RATIO = float(np.sin(np.radians(10.0)))


def _angle_deg(u: FloatArray, v: FloatArray) -> FloatArray:
    """Unsigned angle between vectors, degrees; atan2 form is accurate near 0 and 180."""
    c = np.linalg.norm(np.cross(u, v), axis=-1)
    d = np.sum(u * v, axis=-1)
    with np.errstate(invalid="ignore"):
        out = np.degrees(np.arctan2(c, d))
    zero = (np.linalg.norm(u, axis=-1) < 1e-9) | (np.linalg.norm(v, axis=-1) < 1e-9)
    return np.where(zero, np.nan, out)


def _asin_deg(num: FloatArray, den: FloatArray) -> FloatArray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.degrees(np.arcsin(np.clip(num / den, -1.0, 1.0)))


def _in_body(axes: FloatArray, v: FloatArray) -> FloatArray:
    return np.einsum("...ij,...j->...i", axes, v)


@dataclass(frozen=True)
class PaperArmAngles:
    """The paper's four arm angles, exactly as its equations give them (degrees)."""

    alpha_s: FloatArray
    alpha_c: FloatArray
    beta_s: FloatArray
    beta_t: FloatArray


def paper_arm_angles(skeleton: Skeleton, arm: Arm) -> PaperArmAngles:
    arm_sign(arm)
    r_t = skeleton.joint("torso")
    r_n = skeleton.joint("neck")
    r_s = skeleton.joint(f"{arm}_shoulder")
    r_e = skeleton.joint(f"{arm}_elbow")
    r_h = skeleton.joint(f"{arm}_wrist")
    upper = r_e - r_s
    return PaperArmAngles(
        alpha_s=_angle_deg(r_t - r_n, upper),
        alpha_c=_angle_deg(r_n - r_s, upper) - 90.0,
        beta_s=_angle_deg(r_h - r_e, upper),
        beta_t=90.0 - _angle_deg(r_s - r_n, r_h - r_e),
    )


@dataclass(frozen=True)
class SkeletonAngles:
    """Every angle the worksheet needs from the skeleton, for one arm (degrees, metres).

    Arrays (or 0-d arrays) of the skeleton's batch shape.  ``upper_arm_length`` (a) and
    ``lower_arm_length`` (b) are the measured segment lengths of that frame.
    """

    # the paper's, as given
    alpha_s: FloatArray
    alpha_c: FloatArray
    beta_s: FloatArray
    beta_t: FloatArray
    # signed, body frame
    upper_arm_flexion: FloatArray
    upper_arm_abduction: FloatArray
    upper_arm_elevation: FloatArray
    elbow_flexion: FloatArray
    forearm_lateral: FloatArray
    shoulder_raise: FloatArray
    neck_flexion: FloatArray
    neck_side_bend: FloatArray
    neck_twist: FloatArray
    trunk_flexion: FloatArray
    trunk_side_bend: FloatArray
    trunk_twist: FloatArray
    # segments
    upper_arm_length: FloatArray
    lower_arm_length: FloatArray
    # step 2's worksheet rule (module doc), metres
    wrist_from_midline_m: FloatArray
    shoulder_from_midline_m: FloatArray
    sagittal_defined: npt.NDArray[np.bool_]

    def with_offsets_removed(self, offsets: Mapping[str, float]) -> SkeletonAngles:
        """Subtract calibration offsets (``angle - offset``) from the named angles."""
        unknown = set(offsets) - set(ANGLE_NAMES)
        if unknown:
            raise KeyError(f"offsets for unknown angles: {sorted(unknown)}")
        changes = {k: getattr(self, k) - float(v) for k, v in offsets.items()}
        return replace(self, **changes)

    def as_dict(self) -> dict[str, FloatArray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


ANGLE_NAMES: tuple[str, ...] = tuple(
    f.name
    for f in fields(SkeletonAngles)
    if f.name not in ("upper_arm_length", "lower_arm_length", "wrist_from_midline_m",
                      "shoulder_from_midline_m", "sagittal_defined")
)

# Values in the calibration posture (upper arm hanging, elbow at 90 deg, no coronal or
# transversal deviation, upright, looking ahead); calibration stores measured - these.
CALIBRATION_REFERENCE: dict[str, float] = {name: 0.0 for name in ANGLE_NAMES} | {
    "beta_s": 90.0,
    "elbow_flexion": 90.0,
}


# Sources whose "neck" is no shoulder-girdle landmark: MediaPipe Pose has none (the
# adapter's neck is the mid-point of the shoulders, so a shrug cannot move the shoulder
# relative to it); Azure Kinect's NECK is well above the shoulder line (issue 12: shoulder
# raised never fired) and its own landmark is the clavicle.
NO_NECK_ANCHOR = frozenset({"mediapipe", "azure_kinect"})


def neck_is_anchor(source: str) -> bool:
    """Whether the neck joint of ``source`` anchors the shoulder raise (module doc)."""
    return source not in NO_NECK_ANCHOR


def shoulder_anchor(skeleton: Skeleton, arm: Arm) -> FloatArray:
    """The point the shoulder's elevation is measured from (module doc): the arm's
    clavicle joint where the tracker gives one, else the neck where that is on the
    shoulder line, else NaN (shoulder raised not scored)."""
    clav = skeleton.joint(f"{arm}_clavicle")
    if neck_is_anchor(skeleton.source):
        fallback = skeleton.joint("neck")
    else:
        fallback = np.full(clav.shape, np.nan)
    return np.where(np.isfinite(clav).all(axis=-1, keepdims=True), clav, fallback)


def skeleton_angles(skeleton: Skeleton, arm: Arm) -> SkeletonAngles:
    """All angles of one arm plus neck and trunk, from one frame or a whole recording."""
    s = arm_sign(arm)
    paper = paper_arm_angles(skeleton, arm)
    axes = trunk_axes(skeleton)
    r_n = skeleton.joint("neck")
    r_s = skeleton.joint(f"{arm}_shoulder")
    r_e = skeleton.joint(f"{arm}_elbow")
    r_h = skeleton.joint(f"{arm}_wrist")

    u = _in_body(axes, r_e - r_s)
    f = _in_body(axes, r_h - r_e)
    a = np.linalg.norm(u, axis=-1)
    b = np.linalg.norm(f, axis=-1)
    down = np.array([0.0, 0.0, -1.0])
    with np.errstate(invalid="ignore", divide="ignore"):
        sag_ratio = np.hypot(u[..., 1], u[..., 2]) / a
    v = _in_body(axes, r_s - shoulder_anchor(skeleton, arm))
    h = _in_body(axes, skeleton.joint("head") - r_n)
    ears = _in_body(axes, skeleton.joint("right_ear") - skeleton.joint("left_ear"))
    g = _in_body(axes, np.broadcast_to(skeleton.up, r_n.shape))
    hips = _in_body(axes, skeleton.joint("right_hip") - skeleton.joint("left_hip"))
    mid = 0.5 * (skeleton.joint("right_shoulder") + skeleton.joint("left_shoulder"))

    deg = np.degrees
    return SkeletonAngles(
        alpha_s=paper.alpha_s,
        alpha_c=paper.alpha_c,
        beta_s=paper.beta_s,
        beta_t=paper.beta_t,
        upper_arm_flexion=deg(np.arctan2(u[..., 1], -u[..., 2])),
        upper_arm_abduction=_asin_deg(s * u[..., 0], a),
        upper_arm_elevation=_angle_deg(u, np.broadcast_to(down, u.shape)),
        elbow_flexion=paper.beta_s,
        forearm_lateral=_asin_deg(s * f[..., 0], b),
        shoulder_raise=deg(np.arctan2(v[..., 2], s * v[..., 0])),
        neck_flexion=deg(np.arctan2(h[..., 1], h[..., 2])),
        neck_side_bend=deg(np.arctan2(h[..., 0], h[..., 2])),
        neck_twist=deg(np.arctan2(ears[..., 1], ears[..., 0])),
        trunk_flexion=deg(np.arctan2(-g[..., 1], g[..., 2])),
        trunk_side_bend=deg(np.arctan2(-g[..., 0], g[..., 2])),
        trunk_twist=deg(np.arctan2(-hips[..., 1], hips[..., 0])),
        upper_arm_length=a,
        lower_arm_length=b,
        wrist_from_midline_m=s * _in_body(axes, r_h - mid)[..., 0],
        shoulder_from_midline_m=s * _in_body(axes, r_s - mid)[..., 0],
        sagittal_defined=np.asarray(sag_ratio >= SAGITTAL_DEFINED_MIN_RATIO),
    )
