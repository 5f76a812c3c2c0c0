"""The pipeline's types as the JSON messages of the recording, and back.

Encoding is used both by the writer and by replay (which encodes what it recomputes and
compares it with what was recorded), so one function per message keeps the two
identical. Floats go through Python's ``json`` (shortest repr, exact round trip).
"""

from __future__ import annotations

import base64
import binascii
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..assistant import Decision
from ..ergonomics.scoring import ArmFrame, describe
from ..ergonomics.skeleton import JOINTS, Skeleton
from ..pipeline import Step
from ..protocol import Identify
from ..stream.types import GloveSample
from .reader import RecordingError


class RecordError(RecordingError, ValueError):
    """A message of a recording is not what its channel promises."""


def num(x: Any) -> float | None:
    """A float for JSON, or None when not finite (NaN is not JSON)."""
    v = float(x)
    return v if math.isfinite(v) else None


def unnum(x: Any) -> float:
    return math.nan if x is None else float(x)


def identify_json(i: Identify) -> dict[str, Any]:
    """The glove's IDENTIFY as the recording's /session metadata and the report hold it."""
    return {"firmware": ".".join(str(v) for v in i.fw_version),
            "protocol": i.protocol_version, "rate_hz": i.rate_hz, "node_id": i.node_id,
            "board": i.board_name,
            "sensors": [{"chip_id": s.chip_id, "sw_rev": s.sw_rev, "placement": s.placement}
                        for s in i.sensors]}


def raw_json(t: float, data: bytes, event: str = "data") -> dict[str, Any]:
    return {"t": t, "event": event, "data": base64.b64encode(data).decode("ascii")}


def raw_bytes(d: Mapping[str, Any]) -> bytes:
    try:
        return base64.b64decode(d["data"], validate=True)
    except (binascii.Error, KeyError, TypeError, ValueError) as e:
        raise RecordError(f"/glove/raw: bad data ({e})") from None


def sample_json(s: GloveSample, t: float | None) -> dict[str, Any]:
    d = s.to_json()
    d["t"] = t
    return d


def skeleton_json(sk: Skeleton, source_time: float | None = None) -> dict[str, Any]:
    pos = sk.positions.tolist()
    joints: dict[str, list[float | None] | None] = {}
    for name, xyz in zip(JOINTS, pos, strict=True):
        vals = [v if v == v else None for v in xyz]  # v == v: not NaN
        joints[name] = None if all(v is None for v in vals) else vals
    cam = None if sk.camera is None else [float(v) for v in np.asarray(sk.camera).tolist()]
    return {"t": float(sk.timestamp), "source": sk.source, "joints": joints,
            "up": [float(v) for v in sk.up.tolist()], "camera": cam,
            "mirrored": sk.mirrored, "source_time": source_time}


def skeleton_from_json(d: Mapping[str, Any]) -> Skeleton:
    """A :class:`Skeleton` from its message; RecordError names what is wrong."""
    try:
        joints = d["joints"]
        if not isinstance(joints, Mapping):
            raise TypeError("joints must be an object")
        unknown = set(joints) - set(JOINTS)
        if unknown:
            raise ValueError(f"unknown joints {sorted(unknown)}")
        p = np.full((len(JOINTS), 3), np.nan)
        for i, name in enumerate(JOINTS):
            xyz = joints.get(name)
            if xyz is None:
                continue
            if len(xyz) != 3:
                raise ValueError(f"joint {name} needs 3 coordinates")
            p[i] = [unnum(v) for v in xyz]
        t = float(d["t"])
        if not math.isfinite(t):
            raise ValueError("t must be finite")
        cam = d.get("camera")
        return Skeleton(p, timestamp=t, up=np.asarray(d.get("up", (0.0, 0.0, 1.0)), float),
                        camera=None if cam is None else np.asarray(cam, float),
                        source=str(d.get("source", "generic")), mirrored=d.get("mirrored"))
    except (KeyError, TypeError, ValueError) as e:
        raise RecordError(f"/skeleton: {e}") from None


def angles_json(step: Step) -> dict[str, Any]:
    f = step.frame
    w = f.wrist
    return {
        "t": f.t, "kind": step.kind,
        "angles": {k: num(v) for k, v in f.angles.items()},
        "wrist": {"flexion": num(w.flexion), "deviation": num(w.deviation),
                  "twist": num(w.twist)},
        "wrist_from_imu": bool(f.wrist_from_imu),
        "skeleton_time": f.skeleton_time, "glove_time": f.glove_time,
        "upper_arm_length_error": num(f.upper_arm_length_error),
        "lower_arm_length_error": num(f.lower_arm_length_error),
    }


_SCORE_FIELDS = ("upper_arm", "lower_arm", "wrist", "wrist_twist", "posture_a", "muscle_use",
                 "force_load", "wrist_arm", "neck", "trunk", "legs", "posture_b",
                 "neck_trunk_legs", "final", "action_level", "shoulder_raised", "abducted",
                 "lower_arm_out_of_plane", "wrist_deviated", "wrist_twist_near_end",
                 # camera-only scoring: the wrist steps unknown, A/C as best..worst
                 "wrist_known", "posture_a_max", "wrist_arm_max", "final_max",
                 "action_level_max",
                 # shoulder raised not measurable by the tracker (issue 12)
                 "shoulder_raise_known")


def arm_scores_json(f: ArmFrame) -> dict[str, Any]:
    """One arm's scores (the /rula fields of that arm)."""
    s = f.scores
    p = int(f.problems)
    return {"valid": f.valid, "arm_score": int(s.posture_a), "problems": p,
            "problem_names": list(describe(p)),
            "scores": {k: getattr(s, k) for k in _SCORE_FIELDS}}


def rula_json(step: Step) -> dict[str, Any]:
    f: ArmFrame = step.frame
    d = {"t": f.t, "kind": step.kind, **arm_scores_json(f), "status": step.status}
    b = getattr(step, "both", None)
    if b is not None:  # both arms scored: which one is the working arm and why
        d["arm"] = f.arm
        d["working_reason"] = b.working_reason
        if b.side_by_side:
            d["arms"] = {"right": arm_scores_json(b.right), "left": arm_scores_json(b.left)}
    return d


def decision_json(d: Decision) -> dict[str, Any]:
    r = d.response
    w = d.why
    return {
        "t": d.t, "id": d.id, "arm": d.arm, "cause": d.cause.name, "cause_id": int(d.cause),
        "response": {
            "translation_m": None if r.translation_m is None else list(r.translation_m),
            "rotation_axis": None if r.rotation_axis is None else list(r.rotation_axis),
            "rotation_deg": r.rotation_deg,
        },
        "why": {"angles": {k: num(v) for k, v in w.angles.items()},
                "scores": dict(w.scores), "arm_score": w.arm_score, "threshold": w.threshold,
                "persisted_s": w.persisted_s,
                "active_causes": [c.name for c in w.active_causes], "text": w.text()},
    }


def _jsonable(x: Any) -> Any:
    """numpy arrays, enums and dataclass-ish values of robot results as plain JSON."""
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return num(x)
    if hasattr(x, "value") and isinstance(getattr(x, "value", None), str | int):
        return x.value  # enums
    if hasattr(x, "__dataclass_fields__"):
        return {k: _jsonable(getattr(x, k)) for k in x.__dataclass_fields__}
    return str(x)


def robot_json(t: float, kind: str, decision_id: int | None, *, command: Any = None,
               result: Any = None, simulated: bool = False) -> dict[str, Any]:
    """A robot event. ``command``/``result`` may be any mapping or dataclass (e.g. a
    ``robot.MoveResult``); they are converted to plain JSON."""
    return {"t": t, "kind": kind, "decision_id": decision_id, "simulated": simulated,
            "command": None if command is None else _jsonable(command),
            "result": None if result is None else _jsonable(result)}


def step_messages(step: Step) -> list[tuple[str, dict[str, Any]]]:
    """The messages one step writes, in order."""
    from .schema import T_ANGLES, T_DECISIONS, T_RULA
    out = [(T_ANGLES, angles_json(step)), (T_RULA, rula_json(step))]
    if step.decision is not None:
        out.append((T_DECISIONS, decision_json(step.decision)))
    return out
