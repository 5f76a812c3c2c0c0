"""A simulated person: body dimensions from stature, the tool in the hand, the load.

Segment lengths are stature ratios from Drillis & Contini (1966), as tabulated in
D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed. (2009), Fig. 4.1:
upper arm (shoulder-elbow joint centres) 0.186 H, forearm (elbow-wrist) 0.146 H, hand
(wrist to fingertip) 0.108 H, shoulder (acromion) height 0.818 H, biacromial width 0.259 H,
hip width 0.191 H, hip (greater trochanter) height 0.530 H, knee height 0.285 H, ankle
height 0.039 H, chin 0.870 H, top of the head 1.0 H.

Those ratios are for adult males and are used for both sexes here, with one assumption of
ours: a woman's biacromial breadth is taken as 0.245 H (narrower shoulders relative to
stature) and her hip width as 0.200 H. This changes only where the camera sees the
shoulders and hips, never the working arm's lengths, which are what the study depends on.

Joint centres that the skeleton tracker reports but the table does not give directly are
placed as OpenNI places them: "neck" on the shoulder line a little above it, "torso"
midway between the neck and the hips, "head" midway between chin and crown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from ..ergonomics.skeleton import Arm

__all__ = ["Person", "Sex", "Tool", "person"]

Sex = Literal["male", "female"]

# Drillis & Contini / Winter stature ratios (see the module docstring).
UPPER_ARM_RATIO = 0.186
FOREARM_RATIO = 0.146
HAND_RATIO = 0.108
SHOULDER_HEIGHT_RATIO = 0.818
BIACROMIAL_RATIO = {"male": 0.259, "female": 0.245}
HIP_WIDTH_RATIO = {"male": 0.191, "female": 0.200}
HIP_HEIGHT_RATIO = 0.530
KNEE_HEIGHT_RATIO = 0.285
ANKLE_HEIGHT_RATIO = 0.039
CHIN_HEIGHT_RATIO = 0.870
# The centre of the palm (where a power grip holds a handle) sits about 40 % of the hand
# length distal to the wrist joint centre (third metacarpal is ~0.44 of hand length).
GRIP_FRACTION_OF_HAND = 0.40

MIN_HEIGHT_M, MAX_HEIGHT_M = 1.40, 2.10  # adults; outside this the ratios are not meant


@dataclass(frozen=True)
class Tool:
    """A hand tool held in a power grip, palm parallel to the sagittal plane (the paper's
    welding grip): its axis leaves the fist along the hand's distal axis (a welding gun's
    barrel) and its tip is ``length_m`` beyond the grip. ``mass_kg`` is the load the
    study's participants held (900 g, "a typical welding gun's weight")."""

    length_m: float = 0.20
    mass_kg: float = 0.9

    def __post_init__(self) -> None:
        if not (0.0 <= self.length_m <= 0.6 and math.isfinite(self.length_m)):
            raise ValueError(f"tool length must be 0..0.6 m, got {self.length_m}")
        if not (0.0 <= self.mass_kg <= 5.0):
            raise ValueError(f"tool mass must be 0..5 kg, got {self.mass_kg}")


@dataclass(frozen=True)
class Person:
    """Dimensions (m) of one simulated participant; feet and trunk fixed during work."""

    name: str
    height_m: float
    sex: Sex
    handedness: Arm
    upper_arm_m: float
    forearm_m: float
    hand_m: float
    shoulder_height_m: float
    biacromial_m: float
    hip_width_m: float
    hip_height_m: float
    knee_height_m: float
    ankle_height_m: float
    neck_height_m: float
    torso_height_m: float
    head_height_m: float
    tool: Tool = field(default_factory=Tool)

    @property
    def arm(self) -> Arm:
        """The working arm is the dominant one."""
        return self.handedness

    @property
    def grip_offset_m(self) -> float:
        """Wrist joint centre to the centre of the grip, along the hand."""
        return GRIP_FRACTION_OF_HAND * self.hand_m

    @property
    def wrist_to_tip_m(self) -> float:
        return self.grip_offset_m + self.tool.length_m


def person(
    height_m: float,
    sex: Sex = "male",
    handedness: Arm = "right",
    *,
    name: str = "p01",
    tool: Tool | None = None,
) -> Person:
    """A person of the given stature, from the stature ratios above."""
    h = float(height_m)
    if not (MIN_HEIGHT_M <= h <= MAX_HEIGHT_M):
        raise ValueError(f"height must be {MIN_HEIGHT_M}..{MAX_HEIGHT_M} m, got {height_m}")
    if sex not in ("male", "female"):
        raise ValueError(f"sex must be 'male' or 'female', got {sex!r}")
    if handedness not in ("right", "left"):
        raise ValueError(f"handedness must be 'right' or 'left', got {handedness!r}")
    shoulder = SHOULDER_HEIGHT_RATIO * h
    hip = HIP_HEIGHT_RATIO * h
    neck = shoulder + 0.02 * h  # OpenNI's neck joint: just above the shoulder line
    return Person(
        name=name,
        height_m=h,
        sex=sex,
        handedness=handedness,
        upper_arm_m=UPPER_ARM_RATIO * h,
        forearm_m=FOREARM_RATIO * h,
        hand_m=HAND_RATIO * h,
        shoulder_height_m=shoulder,
        biacromial_m=BIACROMIAL_RATIO[sex] * h,
        hip_width_m=HIP_WIDTH_RATIO[sex] * h,
        hip_height_m=hip,
        knee_height_m=KNEE_HEIGHT_RATIO * h,
        ankle_height_m=ANKLE_HEIGHT_RATIO * h,
        neck_height_m=neck,
        torso_height_m=0.5 * (neck + hip),
        head_height_m=0.5 * (CHIN_HEIGHT_RATIO * h + h),
        tool=tool if tool is not None else Tool(),
    )
