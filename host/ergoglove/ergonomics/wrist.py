"""Wrist angles from the glove's two IMUs (hand back and forearm), ISB convention.

Quaternions are (w, x, y, z), unit, each mapping its sensor's frame to the IMU world
frame whose +z is up (BNO055 fusion output; heading does not matter here).

Steps
1. Hand in forearm: ``q_rel = forearm^-1 * hand``.
2. Calibration reference removed (working note): ``q_w = reference^-1 * q_rel``, with
   ``reference`` = ``q_rel`` in the calibration posture (wrist at 0 deg).  ``q_w`` is the
   wrist rotation, but expressed in the *hand sensor's* axes: with sensor-to-segment
   mountings ``m_f``, ``m_h`` one has ``q_w = m_h^-1 * A * m_h``, A the anatomical
   hand-in-forearm rotation.  Its angle is mounting-free; its axes are not.
3. Anatomical axes: ``A = m_h * q_w * m_h^-1`` with ``m_h = m_f * reference``, so only
   the forearm IMU's mounting ``m_f`` is needed.  It is found from gravity in two static
   postures (no magnetometer, no assumption about how the band sits):
   - the calibration posture (forearm forward, palm parallel to the sagittal plane,
     thumb up): the wrist's flexion axis Z points up (right arm) or down (left arm);
   - arm hanging by the side, palm towards the thigh: the forearm's long axis Y
     (pointing proximally, to the elbow) points up.
   This second posture is an addition to the paper's single posture; without it the
   decomposition would depend on how the IMUs sit on the arm.
4. Joint coordinate system of the wrist (ISB, Wu et al. 2005, section 4.4): segment axes
   X palmar (volar), Y proximal along the forearm / third metacarpal, Z = X x Y
   (to the right in the anatomical position).  ``A = Rz(alpha) Rx(beta) Ry(gamma)``:
   e1 = forearm Z: flexion (+) / extension (-); e2 floating axis: ulnar (+) / radial (-)
   deviation; e3 = hand Y: pronation (+) / supination (-) of the hand on the forearm.
   For the left arm Z points the other way anatomically, so deviation and twist are
   negated to keep the same meaning on both sides (ISB's mirroring).

In the paper's welding grip (palm parallel to the sagittal plane, thumb up):
flexion/extension turns the hand about the vertical, the "transversal" deviation that
scores RULA step 3 (+2/+3); radial/ulnar deviation tilts it up/down, the "sagittal"
deviation that scores the "+1 bent from midline"; radial deviation is "up".

Twist here is the hand's rotation relative to the forearm band; most pronation happens
proximal to a wrist band, so RULA's "near end of range" uses a settable threshold on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from . import quat
from .skeleton import Arm, arm_sign

FloatArray = npt.NDArray[np.float64]

WORLD_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class WristAngles:
    """Degrees; arrays of the input's batch shape, or Python floats for one scored
    instant (``ArmFrame.wrist``).

    flexion: + flexion (palm side), - extension.
    deviation: + ulnar, - radial.
    twist: + pronation, - supination (hand relative to the forearm band).
    """

    flexion: FloatArray | float
    deviation: FloatArray | float
    twist: FloatArray | float

    @property
    def transversal(self) -> FloatArray | float:
        """Welding grip: flexion/extension is the deviation in the transversal plane."""
        return self.flexion

    @property
    def sagittal_up(self) -> FloatArray | float:
        """Welding grip: radial/ulnar deviation as up (+, radial) / down (-, ulnar)."""
        return -self.deviation


def relative_orientation(q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike) -> FloatArray:
    """``forearm^-1 * hand``: the hand sensor's orientation in the forearm sensor's frame."""
    h = quat.as_quaternions(q_hand, "q_hand")
    f = quat.as_quaternions(q_forearm, "q_forearm")
    return quat.qmul(quat.qconj(f), h)


def jcs_angles(rotation: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(alpha, beta, gamma) in degrees of ``R = Rz(alpha) Rx(beta) Ry(gamma)``, (..., 3, 3).

    R[2,1] = sin(beta); R[0,1] = -sin(alpha)cos(beta), R[1,1] = cos(alpha)cos(beta);
    R[2,0] = -cos(beta)sin(gamma), R[2,2] = cos(beta)cos(gamma).  Gimbal lock needs 90 deg
    of deviation, far outside the wrist's range.
    """
    r = rotation
    beta = np.arcsin(np.clip(r[..., 2, 1], -1.0, 1.0))
    alpha = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    gamma = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    return np.degrees(alpha), np.degrees(beta), np.degrees(gamma)


def jcs_rotation(alpha_deg: float, beta_deg: float, gamma_deg: float) -> FloatArray:
    """The inverse of :func:`jcs_angles`: ``Rz(alpha) Rx(beta) Ry(gamma)``."""
    a, b, g = np.radians([alpha_deg, beta_deg, gamma_deg])
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    ry = np.array([[np.cos(g), 0, np.sin(g)], [0, 1, 0], [-np.sin(g), 0, np.cos(g)]])
    return rz @ rx @ ry


class WristCalibrationError(ValueError):
    """The two calibration postures do not determine the forearm IMU's axes."""


def forearm_mounting(
    q_forearm_reference: npt.ArrayLike,
    q_forearm_hanging: npt.ArrayLike,
    arm: Arm,
    *,
    world_up: npt.ArrayLike = WORLD_UP,
    max_axis_error_deg: float = 25.0,
) -> FloatArray:
    """Sensor-to-segment quaternion ``m_f`` of the forearm IMU from the two postures.

    In the sensor frame, "up" in the calibration posture is the segment's Z (times s) and
    "up" with the arm hanging is its Y; the two must be nearly perpendicular, or the
    postures were not held (raises :class:`WristCalibrationError` with the angle).
    """
    s = arm_sign(arm)
    up = np.asarray(world_up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    qa = quat.as_quaternions(q_forearm_reference, "q_forearm_reference")
    qb = quat.as_quaternions(q_forearm_hanging, "q_forearm_hanging")
    z_s = s * quat.qrotate(quat.qconj(qa), up)
    y_raw = quat.qrotate(quat.qconj(qb), up)
    between = float(np.degrees(np.arccos(np.clip(np.dot(z_s, y_raw), -1.0, 1.0))))
    if abs(between - 90.0) > max_axis_error_deg:
        raise WristCalibrationError(
            f"forearm axes from the two postures are {between:.1f} deg apart, not ~90: "
            "the forearm was not horizontal with the thumb up, or not hanging vertically"
        )
    y_s = y_raw - np.dot(y_raw, z_s) * z_s
    y_s /= np.linalg.norm(y_s)
    x_s = np.cross(y_s, z_s)
    # Rows are the segment axes in sensor coordinates: v_segment = M v_sensor.
    return quat.from_matrix(np.stack([x_s, y_s, z_s]))


@dataclass(frozen=True)
class WristModel:
    """A calibrated wrist: reference (q_rel at calibration) and forearm mounting m_f."""

    reference: FloatArray
    forearm_mounting: FloatArray
    arm: Arm

    def __post_init__(self) -> None:
        object.__setattr__(self, "reference", quat.as_quaternions(self.reference, "reference"))
        object.__setattr__(
            self, "forearm_mounting", quat.as_quaternions(self.forearm_mounting, "mounting")
        )
        arm_sign(self.arm)
        if self.reference.shape != (4,) or self.forearm_mounting.shape != (4,):
            raise ValueError("reference and forearm_mounting must be single quaternions")

    def anatomical_rotation(self, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike) -> FloatArray:
        """A: the hand segment in the forearm segment frame, (..., 4)."""
        q_w = quat.qmul(quat.qconj(self.reference), relative_orientation(q_hand, q_forearm))
        m_h = quat.qmul(self.forearm_mounting, self.reference)
        return quat.qmul(quat.qmul(m_h, q_w), quat.qconj(m_h))

    def angles(self, q_hand: npt.ArrayLike, q_forearm: npt.ArrayLike) -> WristAngles:
        alpha, beta, gamma = jcs_angles(quat.to_matrix(self.anatomical_rotation(q_hand, q_forearm)))
        s = arm_sign(self.arm)
        return WristAngles(flexion=alpha, deviation=s * beta, twist=s * gamma)

    def forearm_up(self, q_forearm: npt.ArrayLike) -> FloatArray:
        """World up (gravity's opposite) in the forearm *segment's* axes (X palmar, Y
        proximal, Z the flexion axis), (..., 3).  Heading-free: the IMU's yaw does not
        enter.  Its X and Z components give the forearm's roll about its long axis,
        which the wrist angles (hand relative to forearm) do not hold: in the
        calibration posture (thumb up) it is (0, 0, s)."""
        q = quat.as_quaternions(q_forearm, "q_forearm")
        up_sensor = quat.qrotate(quat.qconj(q), np.broadcast_to(WORLD_UP, q.shape[:-1] + (3,)))
        m = self.forearm_mounting
        return quat.qrotate(np.broadcast_to(m, up_sensor.shape[:-1] + (4,)), up_sensor)

    def forearm_distal_world(self, q_forearm: npt.ArrayLike) -> FloatArray:
        """Unit vector elbow -> wrist in the IMU world frame, (..., 3)."""
        q = quat.as_quaternions(q_forearm, "q_forearm")
        distal_sensor = quat.qrotate(quat.qconj(self.forearm_mounting), np.array([0.0, -1.0, 0.0]))
        return quat.qrotate(q, np.broadcast_to(distal_sensor, q.shape[:-1] + (3,)))


@dataclass(frozen=True)
class WristRulaConfig:
    """How wrist angles become RULA steps 3 and 4 in the welding grip.

    neutral_band_deg: |flexion| up to this is "neutral" (the worksheet's 0 deg; a band is
        needed in practice because no IMU pair reads exactly 0).
    deviation_deg: |radial/ulnar deviation| above this is "bent from the midline" (+1).
    twist_end_of_range_deg: |twist| above this is "at or near the end of range".
    """

    neutral_band_deg: float = 5.0
    deviation_deg: float = 10.0
    twist_end_of_range_deg: float = 45.0

    def __post_init__(self) -> None:
        if min(self.neutral_band_deg, self.deviation_deg, self.twist_end_of_range_deg) < 0:
            raise ValueError(f"wrist thresholds must be >= 0: {self}")
        if self.neutral_band_deg >= 15.0:
            raise ValueError("neutral_band_deg must stay below the 15 deg band of step 3")


def wrist_rula_inputs(
    angles: WristAngles, config: WristRulaConfig | None = None
) -> tuple[FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """(flexion for step 3 with the neutral band applied, deviated, twist near end)."""
    c = config or WristRulaConfig()
    f = np.asarray(angles.flexion, dtype=np.float64)
    flex = np.where(np.abs(f) <= c.neutral_band_deg, 0.0, f)
    deviated = np.abs(angles.deviation) > c.deviation_deg
    near_end = np.abs(angles.twist) > c.twist_end_of_range_deg
    return flex, np.asarray(deviated), np.asarray(near_end)
