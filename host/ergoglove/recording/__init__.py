"""Recordings of sessions as MCAP files, and their replay.

``RecordingWriter`` writes one channel per stream (``schema.py``), crash-safe;
``Recording`` reads one back in file order and recovers interrupted files;
``Session`` drives the pipeline from raw glove bytes and skeleton frames while
recording; ``replay`` runs a recording through the same pipeline and checks that it
reproduces every recorded score and decision. See docs/recording.md.
"""

from .codec import RecordError
from .reader import Message, Recording, RecordingError, open_recording
from .replay import ReplayResult, pipeline_for, replay
from .schema import (
    INPUT_TOPICS,
    OUTPUT_TOPICS,
    SCHEMAS,
    T_ANGLES,
    T_DECISIONS,
    T_RAW,
    T_ROBOT,
    T_RULA,
    T_SAMPLES,
    T_SKELETON,
)
from .session import GloveDecoder, Session
from .writer import RecordingWriter, SessionInfo

__all__ = [
    "INPUT_TOPICS", "OUTPUT_TOPICS", "SCHEMAS", "T_ANGLES", "T_DECISIONS", "T_RAW",
    "T_ROBOT", "T_RULA", "T_SAMPLES", "T_SKELETON", "GloveDecoder", "Message",
    "RecordError", "Recording", "RecordingError", "RecordingWriter", "ReplayResult",
    "Session", "SessionInfo", "open_recording", "pipeline_for", "replay",
]
