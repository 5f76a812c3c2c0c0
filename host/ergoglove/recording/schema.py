"""The recording's channels, their JSON schemas, and a small validator for them.

Every channel carries JSON messages (MCAP ``json`` message encoding) described by a JSON
Schema (``jsonschema`` schema encoding), which is what Foxglove reads. Times inside the
messages (``t``) are seconds on the session clock and are what replay uses; the MCAP
log time is the same instant in nanoseconds since the Unix epoch, for viewers.

NaN is not JSON: a value that is not available (a joint the camera lost, an angle that
could not be computed) is ``null``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from ..ergonomics.scalar import ARM_ANGLE_FIELDS
from ..ergonomics.scoring import RulaScores
from ..ergonomics.skeleton import JOINTS

FORMAT = "ergoglove-recording"
VERSION = 1

T_RAW = "/glove/raw"
T_SAMPLES = "/glove/samples"
T_SKELETON = "/skeleton"
T_ANGLES = "/angles"
T_RULA = "/rula"
T_DECISIONS = "/assistant/decisions"
T_ROBOT = "/robot/commands"

# Inputs drive replay; outputs are what replay must reproduce.
INPUT_TOPICS = (T_RAW, T_SKELETON, T_ROBOT)
OUTPUT_TOPICS = (T_SAMPLES, T_ANGLES, T_RULA, T_DECISIONS)

_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}
_INT = {"type": "integer"}


def _obj(props: Mapping[str, Any], required: tuple[str, ...] | None = None,
         title: str | None = None, extra: bool = False) -> dict[str, Any]:
    d: dict[str, Any] = {"type": "object", "properties": dict(props),
                         "required": list(props if required is None else required),
                         "additionalProperties": extra}
    if title:
        d["title"] = title
    return d


def _vec(n: int, item: Mapping[str, Any] = _NUM) -> dict[str, Any]:
    return {"type": "array", "items": dict(item), "minItems": n, "maxItems": n}


_SENSOR = _obj({
    "quat": _vec(4),
    "valid": {"type": "boolean"},
    "flags": _INT,
    "calib": _obj({k: _INT for k in ("sys", "gyr", "acc", "mag")}),
})

_WRIST = _obj({"flexion": _NUM_OR_NULL, "deviation": _NUM_OR_NULL, "twist": _NUM_OR_NULL})
_SCORE_FIELDS = tuple(f for f in RulaScores.__dataclass_fields__)
_CAUSES = ["UPPER_ARM_SAGITTAL", "UPPER_ARM_CORONAL", "LOWER_ARM_SAGITTAL",
           "LOWER_ARM_TRANSVERSAL", "WRIST_TRANSVERSAL", "WRIST_SAGITTAL"]
_KIND = {"type": "string", "enum": ["glove", "skeleton"]}

_ARM = {"type": "string", "enum": ["right", "left"]}
_ARM_RULA: dict[str, Any] = {
    "valid": {"type": "boolean"},
    "arm_score": _INT,
    "problems": _INT,
    "problem_names": {"type": "array", "items": {"type": "string"}},
    "scores": _obj({k: ({"type": "boolean"} if k in (
        "shoulder_raised", "abducted", "lower_arm_out_of_plane", "wrist_deviated",
        "wrist_twist_near_end", "wrist_known", "shoulder_raise_known") else _INT)
        for k in _SCORE_FIELDS}, required=tuple(k for k in _SCORE_FIELDS
                                                if k != "shoulder_raise_known")),
}

SCHEMAS: dict[str, dict[str, Any]] = {
    T_RAW: _obj({
        "t": _NUM,
        "event": {"type": "string", "enum": ["data", "connect", "disconnect"]},
        "data": {"type": "string", "contentEncoding": "base64"},
    }, title="ergoglove.GloveRaw: bytes exactly as received, with the host receive time"),
    T_SAMPLES: _obj({
        "t": _NUM_OR_NULL,
        "seq": _INT, "index": _INT, "t_us": _INT, "host_time": _NUM, "gap": _INT,
        "hand": _SENSOR, "forearm": _SENSOR,
    }, title="ergoglove.GloveSample: decoded sample; t = session time given to scoring"),
    T_SKELETON: _obj({
        "t": _NUM,
        "source": {"type": "string"},
        "joints": _obj({j: {"type": ["array", "null"], "items": _NUM_OR_NULL,
                            "minItems": 3, "maxItems": 3} for j in JOINTS},
                       # the clavicles came later (issue 12): older files lack them
                       required=tuple(j for j in JOINTS if not j.endswith("_clavicle"))),
        "up": _vec(3),
        "camera": {"type": ["array", "null"], "items": _NUM, "minItems": 3, "maxItems": 3},
        "mirrored": {"type": ["boolean", "null"]},
        "source_time": _NUM_OR_NULL,
    }, required=("t", "source", "joints", "up"),
        title="ergoglove.Skeleton: joints in metres, camera frame"),
    T_ANGLES: _obj({
        "t": _NUM, "kind": _KIND,
        "angles": _obj({k: _NUM_OR_NULL for k in ARM_ANGLE_FIELDS}, required=()),
        "wrist": _WRIST,
        "wrist_from_imu": {"type": "boolean"},
        "skeleton_time": _NUM_OR_NULL, "glove_time": _NUM_OR_NULL,
        "upper_arm_length_error": _NUM_OR_NULL, "lower_arm_length_error": _NUM_OR_NULL,
    }, title="ergoglove.ArmAngles: calibrated arm and wrist angles (deg)"),
    T_RULA: _obj({
        "t": _NUM, "kind": _KIND,
        **_ARM_RULA,
        "status": {"type": "string"},
        # both arms scored (the default): the working arm and why, ``arms`` both arms'
        # scores (absent: one arm scored, or a recording from before ``arms`` was the
        # default, where only --arm both wrote them)
        "arm": _ARM, "working_reason": {"type": "string",
                                        "enum": ["glove", "more active", "fixed"]},
        "arms": _obj({"right": _obj(_ARM_RULA), "left": _obj(_ARM_RULA)}),
    }, required=("t", "kind", *_ARM_RULA, "status"),
        title="ergoglove.Rula: every worksheet step (0 = not scored) and the assistant state"),
    T_DECISIONS: _obj({
        "t": _NUM, "id": _INT, "arm": {"type": "string", "enum": ["right", "left"]},
        "cause": {"type": "string", "enum": _CAUSES},
        "cause_id": _INT,
        "response": _obj({
            "translation_m": {"type": ["array", "null"], "items": _NUM,
                              "minItems": 3, "maxItems": 3},
            "rotation_axis": {"type": ["array", "null"], "items": _NUM,
                              "minItems": 3, "maxItems": 3},
            "rotation_deg": _NUM_OR_NULL,
        }),
        "why": _obj({
            "angles": {"type": "object", "additionalProperties": _NUM_OR_NULL},
            "scores": {"type": "object", "additionalProperties": _INT},
            "arm_score": _INT, "threshold": _INT, "persisted_s": _NUM,
            "active_causes": {"type": "array", "items": {"type": "string", "enum": _CAUSES}},
            "text": {"type": "string"},
        }),
    }, title="ergoglove.Decision: the assistant's response (body frame) and why"),
    T_ROBOT: _obj({
        "t": _NUM,
        "kind": {"type": "string", "enum": ["command", "result", "done", "cancel"]},
        "decision_id": {"type": ["integer", "null"]},
        "simulated": {"type": "boolean"},
        "command": {"type": ["object", "null"]},
        "result": {"type": ["object", "null"]},
    }, required=("t", "kind", "decision_id"),
        title="ergoglove.RobotEvent: a command to the robot, its result, or its completion"),
}

SCHEMA_NAMES = {
    T_RAW: "ergoglove.GloveRaw", T_SAMPLES: "ergoglove.GloveSample",
    T_SKELETON: "ergoglove.Skeleton", T_ANGLES: "ergoglove.ArmAngles",
    T_RULA: "ergoglove.Rula", T_DECISIONS: "ergoglove.Decision",
    T_ROBOT: "ergoglove.RobotEvent",
}


def schema_bytes(topic: str) -> bytes:
    s = {"$schema": "https://json-schema.org/draft/2020-12/schema"} | SCHEMAS[topic]
    return json.dumps(s, sort_keys=True).encode()


class SchemaError(ValueError):
    """A message does not match its channel's schema; the text names the field."""


_JSON_TYPES: dict[str, Any] = {
    "object": dict, "array": list, "string": str, "boolean": bool, "null": type(None),
}


def _is(value: Any, tname: str) -> bool:
    if tname == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if tname == "number":
        return (isinstance(value, int | float) and not isinstance(value, bool)
                and math.isfinite(value))
    return isinstance(value, _JSON_TYPES[tname])


def validate(value: Any, schema: Mapping[str, Any], where: str = "$") -> None:
    """Check ``value`` against the subset of JSON Schema used in :data:`SCHEMAS`
    (type, enum, properties, required, additionalProperties, items, min/maxItems)."""
    t = schema.get("type")
    if t is not None:
        types_ = t if isinstance(t, list) else [t]
        if not any(_is(value, x) for x in types_):
            raise SchemaError(f"{where}: expected {' or '.join(types_)}, got {value!r:.60}")
    if "enum" in schema and value not in schema["enum"]:
        raise SchemaError(f"{where}: {value!r:.60} is not one of {schema['enum']}")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        for k in schema.get("required", ()):
            if k not in value:
                raise SchemaError(f"{where}: missing {k!r}")
        extra = schema.get("additionalProperties", True)
        for k, v in value.items():
            if k in props:
                validate(v, props[k], f"{where}.{k}")
            elif extra is False:
                raise SchemaError(f"{where}: unexpected key {k!r}")
            elif isinstance(extra, dict):
                validate(v, extra, f"{where}.{k}")
    elif isinstance(value, list):
        if "minItems" in schema and len(value) < schema["minItems"]:
            raise SchemaError(f"{where}: needs at least {schema['minItems']} items")
        if "maxItems" in schema and len(value) > schema["maxItems"]:
            raise SchemaError(f"{where}: allows at most {schema['maxItems']} items")
        item = schema.get("items")
        if item is not None:
            for i, v in enumerate(value):
                validate(v, item, f"{where}[{i}]")


def validate_message(topic: str, value: Any) -> None:
    schema = SCHEMAS.get(topic)
    if schema is not None:
        validate(value, schema, topic)
