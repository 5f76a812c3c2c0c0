"""The ergonomics engine: skeleton and wrist angles, calibration, fusion, RULA scoring.

Pure numpy; knows nothing of transports.  Modules:
``skeleton`` (joint set, :class:`Skeleton`), ``sources`` (OpenNI, Kinect v2, Azure
Kinect, MediaPipe adapters, handedness check), ``bodyframe`` (x right, y anterior,
z up), ``angles`` (paper's and signed arm angles, neck, trunk), ``filters`` (One Euro,
bone lengths), ``quat`` (quaternion helpers), ``wrist`` (ISB wrist angles from two
IMUs), ``calibration`` (procedure and per-person JSON), ``fusion`` (glove/skeleton
alignment, forearm keep-alive), ``scoring`` (stream and recording scorers).
"""

from .angles import SkeletonAngles, skeleton_angles
from .calibration import CalibrationProcedure, PersonCalibration
from .scoring import ArmFrame, Problem, ScoringConfig, StreamScorer, score_recording
from .skeleton import JOINTS, Skeleton
from .wrist import WristAngles, WristModel

__all__ = [
    "JOINTS",
    "ArmFrame",
    "CalibrationProcedure",
    "PersonCalibration",
    "Problem",
    "ScoringConfig",
    "Skeleton",
    "SkeletonAngles",
    "StreamScorer",
    "WristAngles",
    "WristModel",
    "score_recording",
    "skeleton_angles",
]
