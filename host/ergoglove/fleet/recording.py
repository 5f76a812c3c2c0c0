"""The fleet recording: one MCAP file, every station's messages as they were counted
(envelopes, channel ``/fleet/<station>/<channel>``) and the fleet's totals once a second
(``/fleet/totals``), and with the totals Foxglove's standard messages of them
(``fleet/foxglove.py``: the plant floor, the log, plant and per-station tables).
Schemas: the envelope of docs/fleet.md around the recording's own channel schema, so
Foxglove and ``mcap`` read it as they read a session recording.
A file that exists is never overwritten (unless ``overwrite``); the file is flushed with
every totals message, so a killed service leaves it readable up to its last second."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from . import protocol as p
from .ledger import Shifts

T_TOTALS = "/fleet/totals"
# The Foxglove view of the totals (fleet/foxglove.py): not station messages
T_SCENE, T_LOG, T_PLANT, T_TABLE = "/fleet/scene", "/fleet/log", "/fleet/plant", "/fleet/table"
VIEW_TOPICS = (T_SCENE, T_LOG, T_PLANT, T_TABLE)
PROFILE = ""
META = "ergoglove-fleet"  # the metadata record naming a fleet recording (report reads it)


def envelope_schema(channel: str) -> dict[str, Any]:
    s = {"type": "string"}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": f"ergoglove.fleet.Envelope[{channel}]", "type": "object",
            "properties": {"format": {"const": p.FORMAT}, "v": {"const": p.VERSION},
                           "site": s, "station": s, "worker": s, "boot": s,
                           "channel": {"const": channel}, "seq": {"type": "integer"},
                           "wall": {"type": "number"}, "msg": p.SCHEMAS[channel]},
            "required": sorted(["format", "v", "site", "station", "worker", "boot",
                                "channel", "seq", "wall", "msg"])}


class FleetRecorder:
    """``message(env)`` per counted message, ``totals(snapshot)`` once a second."""

    def __init__(self, path: str | Path, site: str, *, overwrite: bool = False,
                 shifts: Shifts | None = None, foxglove: bool = True) -> None:
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists; not overwriting it")
        self._f = self.path.open("wb")
        self._w = Writer(self._f, compression=CompressionType.ZSTD)
        self._w.start(profile=PROFILE, library="ergoglove fleet")
        sh = shifts or Shifts()
        # Right after the header, outside any chunk: a torn file still says what it is,
        # and which shifts its totals were counted in.
        self._w.add_metadata(META, {
            "format": p.FORMAT, "version": str(p.VERSION), "site": site,
            "shifts": ",".join(str(h) for h in sh.starts_h),
            "utc_offset_h": repr(float(sh.utc_offset_h))})
        self._schemas = {c: self._w.register_schema(f"ergoglove.fleet.{c}", "jsonschema",
                                                    json.dumps(envelope_schema(c)).encode())
                         for c in p.CHANNELS}
        self._totals_schema = self._w.register_schema(
            "ergoglove.fleet.Totals", "jsonschema", json.dumps(
                {"type": "object", "title": "ergoglove.fleet.Totals"}).encode())
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        # Foxglove's standard messages of the totals (fleet/foxglove.py), beside them
        self.view: Any = None
        if foxglove:
            from .foxglove import JSON_SCHEMAS, FleetView
            self.view = FleetView()
            self._json_schemas = {t: self._w.register_schema(n, "jsonschema",
                                                             json.dumps(sc).encode())
                                  for t, (n, sc) in JSON_SCHEMAS.items()}
            self._proto_schemas: dict[str, int] = {}
        self.messages = 0
        self._closed = False

    def _channel(self, topic: str, schema: int, encoding: str = "json") -> int:
        ch = self._channels.get(topic)
        if ch is None:
            ch = self._channels[topic] = self._w.register_channel(topic, encoding, schema)
        return ch

    def _write_view(self, snapshot: dict[str, Any]) -> None:
        for topic, wall, msg in self.view.messages(snapshot):
            ns = int(wall * 1e9)
            with self._lock:
                if self._closed:
                    return
                if isinstance(msg, dict):
                    ch = self._channel(topic, self._json_schemas[topic])
                    data = json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
                else:
                    sid = self._proto_schemas.get(topic)
                    if sid is None:
                        sc = msg.get_schema()
                        sid = self._proto_schemas[topic] = self._w.register_schema(
                            sc.name, sc.encoding, bytes(sc.data))
                    ch = self._channel(topic, sid, "protobuf")
                    data = msg.encode()
                self._w.add_message(ch, ns, data, ns)
                self.messages += 1

    def _write(self, topic: str, schema: int, wall: float, data: bytes) -> None:
        ns = int(wall * 1e9)
        with self._lock:
            if self._closed:
                return
            self._w.add_message(self._channel(topic, schema), ns, data, ns)
            self.messages += 1

    def message(self, env: p.Envelope) -> None:
        self._write(f"/fleet/{env.station}/{env.channel}", self._schemas[env.channel],
                    env.wall, env.encode())

    def totals(self, snapshot: dict[str, Any]) -> None:
        """The totals, then the chunk closed and flushed: a service killed after this
        leaves a file readable up to here (``fleet --summarize`` reads it)."""
        self._write(T_TOTALS, self._totals_schema, float(snapshot["wall"]),
                    json.dumps(snapshot).encode())
        if self.view is not None:
            self._write_view(snapshot)
        with self._lock:
            if not self._closed:
                self._w.flush()
                self._f.flush()

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._w.finish()
            self._f.close()


__all__ = ["META", "T_TOTALS", "VIEW_TOPICS", "FleetRecorder", "envelope_schema"]
