"""Writing a session as an MCAP file, crash-safe.

An MCAP file normally ends with a summary and a footer; a process killed before
``close()`` leaves neither. What it does leave is every chunk already written, and the
reader recovers those (``reader.py``). So the writer keeps chunks small and closes the
current one at least every ``flush_interval`` seconds (wall clock, from a background
thread, so a quiet link does not hold data back), then flushes and ``fsync``s: after
``kill -9`` or a power cut the file is readable up to about a second before it.

Thread-safe: every call takes one lock, so the order in the file is the order of the
calls (replay relies on it).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import sys
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from ..ergonomics.calibration import PersonCalibration
from ..ergonomics.skeleton import Skeleton
from ..pipeline import PipelineConfig, Step
from ..stream.types import GloveSample
from . import codec
from .schema import (
    FORMAT,
    SCHEMA_NAMES,
    SCHEMAS,
    T_RAW,
    T_ROBOT,
    T_SAMPLES,
    T_SKELETON,
    VERSION,
    schema_bytes,
)

PROFILE = ""  # no MCAP well-known profile fits JSON messages; the empty one is standard
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"


def versions() -> dict[str, str]:
    return {"ergoglove": _version("ergoglove"), "mcap": _version("mcap"),
            "foxglove-sdk": _version("foxglove-sdk"), "numpy": _version("numpy"),
            "python": platform.python_version()}


@dataclass
class SessionInfo:
    """What the /session metadata records: enough to rebuild the pipeline in replay.

    ``clock``: the session clock's origin, ``mono`` (session-clock seconds) at ``wall``
    (Unix seconds): MCAP log times are ``wall + (t - mono)``. ``identify``: the glove's
    IDENTIFY (``codec.identify_json``) when the caller got it before the session began
    (the demo's glove announces itself during calibration, so the bytes recorded after
    hold none).
    """

    calibration: PersonCalibration
    config: PipelineConfig = field(default_factory=PipelineConfig)
    calibration_source: str = "file"
    glove_port: str | None = None
    skeleton_source: str | None = None
    notes: Mapping[str, Any] = field(default_factory=dict)
    identify: Mapping[str, Any] | None = None
    clock_mono: float = field(default_factory=time.monotonic)
    clock_wall: float = field(default_factory=time.time)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT, "version": VERSION,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.clock_wall)),
            "calibration": self.calibration.to_json_dict(),
            "calibration_source": self.calibration_source,
            "config": self.config.to_json(),
            "glove_port": self.glove_port, "skeleton_source": self.skeleton_source,
            "clock": {"mono": self.clock_mono, "wall": self.clock_wall},
            "versions": versions(), "command": " ".join(sys.argv),
            "notes": dict(self.notes),
        } | ({} if self.identify is None else {"identify": dict(self.identify)})


class RecordingWriter:
    """One session to one MCAP file.

    ``write(topic, t, payload)`` is the generic call; ``raw``, ``sample``, ``skeleton``,
    ``step`` and ``robot`` build the payloads of the standard channels. ``close()``
    writes the summary (and a ``session_end`` metadata record); without it the file is
    still readable (see the module doc).
    """

    def __init__(self, path: str | Path, session: SessionInfo, *, compression: str = "zstd",
                 chunk_size: int = 256 * 1024, flush_interval: float = 0.5,
                 fsync: bool = True, foxglove: bool = True, robot: Any = None) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}")
        self.path = Path(path)
        self.session = session
        self.flush_interval = flush_interval
        self._fsync = fsync
        self._lock = threading.Lock()
        self._f: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._w = Writer(self._f, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._w.start(profile=PROFILE, library=f"ergoglove {versions()['ergoglove']} / "
                      f"mcap-python {versions()['mcap']}")
        self._channels: dict[str, int] = {}
        for topic in SCHEMAS:
            sid = self._w.register_schema(SCHEMA_NAMES[topic], "jsonschema",
                                          schema_bytes(topic))
            self._channels[topic] = self._w.register_channel(topic, "json", sid)
        info = session.to_json()
        # Metadata values are strings: each top-level key holds its JSON text, so the
        # record is both readable in Foxglove and exact for replay.
        self._w.add_metadata("session", {k: json.dumps(v) for k, v in info.items()})
        self._w.add_attachment(create_time=int(session.clock_wall * 1e9),
                               log_time=int(session.clock_wall * 1e9),
                               name="session.json", media_type="application/json",
                               data=json.dumps(info, indent=1).encode())
        self._seq = 0
        self.counts: dict[str, int] = dict.fromkeys(SCHEMAS, 0)
        # Foxglove's standard messages beside the exact channels (foxglove_channels.py);
        # ``robot``: the robot whose links, box and head screen they show.
        # (imported here: the robot layer and foxglove-sdk take ~1 s to import on a loaded
        # machine, which a command that never records should not pay)
        self.foxglove: Any = None
        if foxglove:
            from .foxglove_channels import FoxgloveView
            assistant = getattr(session.config, "assistant", None)
            self.foxglove = FoxgloveView(session.calibration, self.log_time_ns, robot=robot,
                                         threshold=int(getattr(assistant, "threshold", 2)))
        self.first_t: float | None = None
        self.last_t: float | None = None
        self._dirty = False
        self._closed = False
        self._last_flush = time.monotonic()
        self._sync()
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_loop, name="mcap-flush",
                                         daemon=True)
        self._flusher.start()

    # ------------------------------------------------------------------ generic
    def log_time_ns(self, t: float) -> int:
        s = self.session
        return max(0, int(round((s.clock_wall + (t - s.clock_mono)) * 1e9)))

    def write(self, topic: str, t: float, payload: Mapping[str, Any]) -> None:
        data = json.dumps(payload, separators=(",", ":"), allow_nan=False).encode()
        ch = self._channels.get(topic)
        with self._lock:
            if self._closed:
                raise ValueError(f"recording {self.path} is closed")
            if ch is None:  # a channel outside the standard set (schema-less JSON)
                ch = self._channels[topic] = self._w.register_channel(topic, "json", 0)
                self.counts[topic] = 0
            self._add(ch, topic, t, data)
            if self.first_t is None:
                self.first_t = t
            self.last_t = t

    def write_foxglove(self, topic: str, t: float, msg: Any) -> None:
        """A ``foxglove.messages`` value (protobuf, its schema from foxglove-sdk) or, for
        plain numbers, a dict (JSON)."""
        if isinstance(msg, Mapping):
            if topic not in self._channels:
                from .foxglove_channels import SCORES_SCHEMA
                with self._lock:
                    sid = self._w.register_schema("ergoglove.Scores", "jsonschema",
                                                  json.dumps(SCORES_SCHEMA).encode())
                    self._channels[topic] = self._w.register_channel(topic, "json", sid)
                    self.counts[topic] = 0
            self.write(topic, t, msg)
            return
        data = msg.encode()
        with self._lock:
            if self._closed:
                raise ValueError(f"recording {self.path} is closed")
            ch = self._channels.get(topic)
            if ch is None:
                sc = msg.get_schema()
                sid = self._w.register_schema(sc.name, sc.encoding, bytes(sc.data))
                ch = self._channels[topic] = self._w.register_channel(topic, "protobuf", sid)
                self.counts[topic] = 0
            self._add(ch, topic, t, data)

    def _add(self, ch: int, topic: str, t: float, data: bytes) -> None:
        # under self._lock: one message, numbered in the file's order (the reader finds a
        # gap in these numbers where a damaged chunk lost messages)
        ns = self.log_time_ns(t)
        self._seq += 1
        self._w.add_message(ch, log_time=ns, publish_time=ns, data=data, sequence=self._seq)
        self.counts[topic] += 1
        self._dirty = True

    def _view(self, items: list[tuple[str, float, Any]]) -> None:
        for topic, t, msg in items:
            self.write_foxglove(topic, t, msg)

    # ------------------------------------------------------------------ channels
    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        self.write(T_RAW, t, codec.raw_json(t, data, event))
        if self.foxglove is not None:
            self._view(self.foxglove.raw(t, data, event))

    def sample(self, s: GloveSample, t: float | None) -> None:
        self.write(T_SAMPLES, s.host_time if t is None else t, codec.sample_json(s, t))
        if self.foxglove is not None:
            self._view(self.foxglove.sample(s, t))

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> None:
        self.write(T_SKELETON, float(sk.timestamp), codec.skeleton_json(sk, source_time))
        if self.foxglove is not None:
            self._view(self.foxglove.skeleton(sk, source_time))

    def step(self, step: Step) -> None:
        for topic, payload in codec.step_messages(step):
            self.write(topic, step.t, payload)
        if self.foxglove is not None:
            self._view(self.foxglove.step(step))

    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> None:
        """A robot event: ``command`` (sent), ``result`` (its MoveResult), ``done`` or
        ``cancel`` (what replay feeds back to the assistant)."""
        self.write(T_ROBOT, t, codec.robot_json(t, kind, decision_id, command=command,
                                                result=result, simulated=simulated))
        if self.foxglove is not None:
            self._view(self.foxglove.robot(t, kind, decision_id, command=command,
                                           result=result, simulated=simulated))

    # ------------------------------------------------------------------ flushing
    def _sync(self) -> None:
        self._f.flush()
        if self._fsync:
            # a pipe or a filesystem without fsync: flushing is all there is
            with contextlib.suppress(OSError):
                os.fsync(self._f.fileno())

    def flush(self) -> None:
        """Close the current chunk and push everything to the disk now."""
        with self._lock:
            if self._closed:
                return
            self._w.flush()
            self._sync()
            self._dirty = False
            self._last_flush = time.monotonic()

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.flush_interval / 2):
            if self._dirty and time.monotonic() - self._last_flush >= self.flush_interval:
                try:
                    self.flush()
                except (OSError, ValueError):
                    return  # the disk failed: close() reports it

    def close(self, summary: Mapping[str, Any] | None = None) -> None:
        """Finish the file: ``session_end`` metadata (counts, ``summary``), MCAP summary
        and footer. Idempotent."""
        self._stop.set()
        if self._flusher is not threading.current_thread():
            self._flusher.join(timeout=2.0)
        with self._lock:
            if self._closed:
                return
            self._closed = True
            end = {"counts": dict(self.counts), "first_t": self.first_t,
                   "last_t": self.last_t, "complete": True} | dict(summary or {})
            try:
                self._w.flush()
                self._w.add_metadata("session_end",
                                     {k: json.dumps(codec._jsonable(v)) for k, v in end.items()})
                self._w.finish()
                self._sync()
            finally:
                self._f.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
