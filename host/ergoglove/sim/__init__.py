"""The simulated worker for the closed loop and the study (numpy only).

``anthropometry`` (a person from stature, tool and load), ``arm`` (the working arm's
kinematics), ``reach`` (the least-discomfort posture for a target), ``worker`` (reaction
delay, minimum-jerk movement, following, sway), ``sensors`` (the skeleton camera and the
glove through the real codec; the live glove-sim link), ``truth`` (ground-truth RULA),
``study`` (the study's layout, task sets and each session's world), ``glove_sim`` (the
glove-sim launcher). This package imports nothing above it (loop, experiment, demo,
cli): ``tests/experiment/test_layering.py``.
"""

from .anthropometry import Person, Tool, person
from .arm import ArmGeometry, ArmPose, forward, segment_frames
from .reach import DiscomfortWeights, ReachResult, ReachSolver
from .sensors import (
    Camera,
    CameraConfig,
    GloveConfig,
    GloveReading,
    GloveReceiver,
    GloveSim,
    SensorSuite,
    UdpGloveLink,
)
from .truth import TrueScore, true_score
from .worker import HANGING, MotionConfig, Worker, min_jerk, placement


def _register_skeleton_source() -> None:
    """``sim`` as a skeleton source (skeleton_sources looks it up by importing us)."""
    from ..skeleton_sources.registry import _BACKENDS, register_backend
    from .source import factory

    if "sim" not in _BACKENDS:
        register_backend("sim", factory)


_register_skeleton_source()

__all__ = [
    "HANGING",
    "ArmGeometry",
    "ArmPose",
    "Camera",
    "CameraConfig",
    "DiscomfortWeights",
    "GloveConfig",
    "GloveReading",
    "GloveReceiver",
    "GloveSim",
    "MotionConfig",
    "Person",
    "ReachResult",
    "ReachSolver",
    "SensorSuite",
    "Tool",
    "TrueScore",
    "UdpGloveLink",
    "Worker",
    "forward",
    "min_jerk",
    "person",
    "placement",
    "segment_frames",
    "true_score",
]
