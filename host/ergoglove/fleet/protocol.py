"""The fleet's key space and payloads (docs/fleet.md is the specification).

Every message is one JSON object, an *envelope* around a payload:

    {"format": "ergoglove-fleet", "v": 1, "site": S, "station": N, "worker": W,
     "boot": B, "channel": C, "seq": K, "wall": T, "msg": {...}}

published under ``ergoglove/<site>/<station>/<channel>``. ``msg`` is the MCAP channel's
message exactly as a recording holds it (``recording/schema.py``) for the recorded
channels, or the fleet's own ``status``/``fault`` schema below. ``boot`` names one run of
the station (random, new at every start); ``seq`` counts that boot's messages *per
channel* from 0, so a receiver sees a gap, a duplicate and a restart without trusting
the network. Everything from the wire is untrusted: :func:`decode` checks the envelope,
that its site/station/channel are the key's, and the payload against its schema, and
raises :class:`PayloadError` (one line) otherwise.
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import orjson

from ..recording import schema as rs
from .schemacheck import compile_schema

FORMAT = "ergoglove-fleet"
VERSION = 1
ROOT = "ergoglove"
MAX_PAYLOAD = 256 * 1024  # a history reply is chunked below this; anything larger is refused

# channel name in the key space -> the recording's channel whose schema the payload is
RECORDED = {
    "samples": rs.T_SAMPLES,
    "skeleton": rs.T_SKELETON,
    "angles": rs.T_ANGLES,
    "rula": rs.T_RULA,
    "decisions": rs.T_DECISIONS,
    "robot": rs.T_ROBOT,
}

FAULT_KINDS = ("glove_silent", "sensor_fault", "decoder_errors", "skeleton_error",
               "session_ended")

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}

STATUS_SCHEMA = rs._obj({
    "t": _NUM, "uptime_s": _NUM, "samples": _INT, "skeletons": _INT, "steps": _INT,
    "decisions": _INT, "glove_gaps": _INT, "decoder_errors": _INT,
    "faults": {"type": "array", "items": {"type": "string", "enum": list(FAULT_KINDS)}},
    "action_level": _INT, "assistant": _STR, "ended": _STR,
}, title="ergoglove.fleet.Status: the station's state, twice a second")

FAULT_SCHEMA = rs._obj({
    "t": _NUM, "kind": {"type": "string", "enum": list(FAULT_KINDS)},
    "active": {"type": "boolean"}, "detail": _STR,
}, title="ergoglove.fleet.Fault: a fault raised (active) or cleared")

# How a level run ended: "open" (a heartbeat: the run so far), "level" (the next frame
# has another level), "pause" (the next frame came after MAX_INTERVAL_S, or never),
# "bucket" (the next interval falls in another 10 s wall bucket), "close" (the station
# closed)
RUN_ENDS = ("open", "level", "pause", "bucket", "close")

LEVELS_SCHEMA = rs._obj({
    "kind": {"type": "string", "enum": ["glove", "skeleton"]}, "run": _INT,
    "level": _INT, "t0": _NUM, "t1": _NUM, "frames": _INT, "wall": _NUM,
    "end": {"type": "string", "enum": list(RUN_ENDS)},
}, title="ergoglove.fleet.Levels: a run of one RULA action level (run-length encoding "
         "of the scored frames; a heartbeat carries the open run so far)")

SCHEMAS: dict[str, dict[str, Any]] = {c: rs.SCHEMAS[t] for c, t in RECORDED.items()}
SCHEMAS["status"] = STATUS_SCHEMA
SCHEMAS["fault"] = FAULT_SCHEMA
SCHEMAS["levels"] = LEVELS_SCHEMA
CHANNELS = tuple(SCHEMAS)
# Each channel's schema compiled once (fleet/schemacheck.py): the verdict of the
# generic walk at a fraction of its cost; the walk still gives the reason of a refusal.
_CHECKS = {c: compile_schema(s, f"check_{c}") for c, s in SCHEMAS.items()}

# Queries a station answers, under ergoglove/<site>/<station>/query/<what>. Not "@":
# Zenoh wildcards do not match chunks starting with "@", and the fleet asks with "*".
QUERIES = ("identity", "settings", "calibration", "history", "ledger")

_ENVELOPE_KEYS = {"format", "v", "site", "station", "worker", "boot", "channel", "seq",
                  "wall", "msg"}
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}\Z")
# Names already checked: a site has a few hundred (its stations, workers, boots), each
# seen in every message; a str that matched once matches again. Bounded: forgotten
# (and checked again) past the maximum, so a flood of new names costs only the check.
_good_names: set[str] = set()
_GOOD_NAMES_MAX = 8192
_MAXF = sys.float_info.max  # a wall beyond it is not finite (inf, or an int too large)


class PayloadError(ValueError):
    """A message on the key space that is not what the specification allows."""


def check_name(kind: str, name: str) -> str:
    """A site/station/worker name usable as one key chunk (no wildcards, no '/')."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"{kind} name {name!r}: use 1-64 letters, digits, '_', '.', '-' "
                         "(starting with a letter or digit)")
    return name


def station_prefix(site: str, station: str) -> str:
    return f"{ROOT}/{site}/{station}"


def key(site: str, station: str, channel: str) -> str:
    return f"{station_prefix(site, station)}/{channel}"


def query_key(site: str, station: str, what: str) -> str:
    return f"{station_prefix(site, station)}/query/{what}"


def alive_key(site: str, station: str) -> str:
    """The station's Zenoh liveliness token: gone the moment its session or link is."""
    return f"{station_prefix(site, station)}/alive"


def parse_key(k: str) -> tuple[str, str, str]:
    """(site, station, channel) of a data key; PayloadError if it is not one."""
    parts = str(k).split("/")
    if len(parts) != 4 or parts[0] != ROOT or parts[3] not in SCHEMAS:
        raise PayloadError(f"key {str(k)[:80]!r} is not {ROOT}/<site>/<station>/<channel>")
    return parts[1], parts[2], parts[3]


@dataclass(frozen=True)
class Envelope:
    site: str
    station: str
    worker: str
    boot: str
    channel: str
    seq: int
    wall: float
    msg: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT, "v": VERSION, "site": self.site, "station": self.station,
                "worker": self.worker, "boot": self.boot, "channel": self.channel,
                "seq": self.seq, "wall": self.wall, "msg": self.msg}

    def encode(self) -> bytes:
        return json.dumps(self.to_json(), separators=(",", ":"), allow_nan=False).encode()


def _envelope_error(d: Mapping[str, Any]) -> None:
    """The one-line reason an envelope's keys, format or version are wrong."""
    if d.get("format") != FORMAT:
        raise PayloadError(f"format {str(d.get('format'))[:40]!r} is not {FORMAT!r}")
    if d.get("v") != VERSION or type(d.get("v")) is not int:
        raise PayloadError(f"version {str(d.get('v'))[:20]!r} is not {VERSION}")
    missing = _ENVELOPE_KEYS - set(d)
    if missing:
        raise PayloadError(f"envelope lacks {sorted(missing)}")
    raise PayloadError(f"envelope has unknown keys {sorted(set(d) - _ENVELOPE_KEYS)[:5]}")


def decode(key_expr: str | None, payload: bytes) -> Envelope:
    """One message from the wire, checked; ``key_expr`` None: the envelope's own key
    (a history reply carries many messages of one station)."""
    if len(payload) > MAX_PAYLOAD:
        raise PayloadError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    try:
        # orjson: strict JSON (no NaN/Infinity, no number that is infinite as a double,
        # valid UTF-8 without lone surrogates) at a third of json.loads's cost
        d = orjson.loads(payload)
    except orjson.JSONDecodeError as e:
        raise PayloadError(f"not JSON: {e}") from None
    if not isinstance(d, Mapping):
        raise PayloadError("not a JSON object")
    if d.keys() != _ENVELOPE_KEYS or d["format"] != FORMAT or d["v"] != VERSION \
            or type(d["v"]) is not int:
        _envelope_error(d)  # raises, naming what is wrong
    for k in ("site", "station", "worker", "boot", "channel"):
        x = d[k]
        if type(x) is str and x in _good_names:
            continue
        if k == "worker" and x == "":
            continue  # a station that was not told who works at it
        if not isinstance(x, str) or not _NAME.match(x):
            raise PayloadError(f"envelope {k} {str(x)[:40]!r} is not a name")
        if len(_good_names) >= _GOOD_NAMES_MAX:
            _good_names.clear()
        _good_names.add(x)
    seq, wall = d["seq"], d["wall"]
    if type(seq) is not int or not 0 <= seq < 2**63:
        raise PayloadError(f"seq {str(seq)[:30]!r} is not a count")
    if (type(wall) is not float and type(wall) is not int) or not -_MAXF <= wall <= _MAXF:
        raise PayloadError(f"wall {str(wall)[:30]!r} is not a time")
    channel = d["channel"]
    if channel not in SCHEMAS:
        raise PayloadError(f"unknown channel {channel!r}")
    # Whoever may write a key may write only that station's messages there.
    if key_expr is not None and key_expr != f"{ROOT}/{d['site']}/{d['station']}/{channel}":
        parse_key(key_expr)  # a key that is no data key says so
        raise PayloadError(f"envelope {d['site']}/{d['station']}/{channel} published "
                           f"under another station's key {key_expr}")
    if not _CHECKS[channel](d["msg"]):
        try:
            rs.validate(d["msg"], SCHEMAS[channel], channel)
        except rs.SchemaError as e:
            raise PayloadError(str(e)) from None
        except OverflowError:  # an integer beyond any float: the walk cannot compare it
            raise PayloadError(f"{channel}: a number is out of range") from None
        # the two disagree: a bug, and the message is refused rather than trusted
        raise PayloadError(f"{channel}: refused by the compiled schema check")
    # The frozen dataclass's fields set as its __init__ sets them, without its
    # object.__setattr__ per field (half of what building an Envelope costs, and this
    # runs for every message).
    env = object.__new__(Envelope)
    env.__dict__.update(site=d["site"], station=d["station"], worker=d["worker"],
                        boot=d["boot"], channel=channel, seq=seq, wall=float(wall),
                        msg=d["msg"])
    return env


def query_params(text: str) -> dict[str, str]:
    """A Zenoh query's parameters (``k=v;k2=v2``) as a dict; untrusted, so a part without
    ``=`` is a key with an empty value and empty keys are dropped."""
    out = {}
    for part in text.split(";"):
        k, _, v = part.partition("=")
        if k:
            out[k.strip()] = v.strip()
    return out


def json_array_chunks(items: list[bytes], limit: int) -> list[bytes]:
    """Encoded JSON values as JSON arrays of at most ``limit`` bytes each (one value over it
    goes alone); always at least one array, so an empty history is one ``[]`` reply."""
    chunks, cur, size = [], [], 0
    for d in items:
        if cur and size + len(d) > limit:
            chunks.append(b"[" + b",".join(cur) + b"]")
            cur, size = [], 0
        cur.append(d)
        size += len(d) + 1
    chunks.append(b"[" + b",".join(cur) + b"]")
    return chunks


__all__ = ["CHANNELS", "FORMAT", "LEVELS_SCHEMA", "QUERIES", "RUN_ENDS",
            "RECORDED", "ROOT", "SCHEMAS", "VERSION",
           "Envelope", "PayloadError", "alive_key", "check_name", "decode",
           "json_array_chunks", "key",
           "parse_key", "query_key", "query_params", "station_prefix"]
