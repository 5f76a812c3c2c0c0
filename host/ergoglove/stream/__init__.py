"""The glove stream: typed samples, gaps, clock estimate, rates and staleness."""

from .clock import ClockEstimate, ClockEstimator
from .glove import GloveStream, StreamClosedError
from .tracker import SampleTracker, StreamStats
from .types import Calibration, GloveSample, SensorReading

__all__ = ["Calibration", "ClockEstimate", "ClockEstimator", "GloveSample", "GloveStream",
           "SampleTracker", "SensorReading", "StreamClosedError", "StreamStats"]
