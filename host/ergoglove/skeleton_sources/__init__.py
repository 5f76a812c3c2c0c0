"""Where skeleton frames come from: the simulated worker, a recorded file, a ROS bag, a
live UDP feed. One abstract :class:`SkeletonSource`, one backend per module, picked by a
spec string (docs/skeleton-format.md)::

    with open_source("file:frames.jsonl") as src:
        for skeleton in src:          # ergonomics Skeleton, one frame, .timestamp in s
            ...

Specs: ``file:PATH`` (.jsonl / .csv), ``rosbag:PATH?topic=/tf`` (ROS 1 .bag or ROS 2
directory), ``udp://HOST:PORT``, ``sim`` (registered by ``ergoglove.sim``); every spec
takes ``?handedness=raise|swap|unmirror|flag|drop|off``.
"""

from .base import HANDEDNESS_POLICIES, HandednessPolicy, SkeletonSource, SourceStats
from .errors import SkeletonFormatError, SkeletonSourceError
from .file import FileSource, SkeletonWriter, read_file, write_frames
from .frames import RawFrame, encode_json_frame, parse_json_frame, to_skeleton
from .registry import Options, open_source, parse_spec, register_backend, schemes

__all__ = [
    "HANDEDNESS_POLICIES",
    "FileSource",
    "HandednessPolicy",
    "Options",
    "RawFrame",
    "SkeletonFormatError",
    "SkeletonSource",
    "SkeletonSourceError",
    "SkeletonWriter",
    "SourceStats",
    "encode_json_frame",
    "open_source",
    "parse_json_frame",
    "parse_spec",
    "read_file",
    "register_backend",
    "schemes",
    "to_skeleton",
    "write_frames",
]
