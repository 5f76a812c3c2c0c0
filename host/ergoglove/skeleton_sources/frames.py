"""The recorded / streamed skeleton frame format (docs/skeleton-format.md): validation,
conversion to :class:`~ergoglove.ergonomics.skeleton.Skeleton`, and encoding.

One frame is ``{"t", "source", "units", "joints", ["up"], ["camera"]}``. The same object
is a line of a JSON-lines file and the payload of a UDP datagram, so both go through
:func:`parse_json_frame`. CSV carries the same content with the joint names in the
header. Everything here treats its input as untrusted: any defect raises
:class:`SkeletonFormatError` naming where it is, never anything else.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from ..ergonomics.skeleton import JOINTS, Skeleton
from ..ergonomics.sources import (
    AZURE_KINECT_JOINTS,
    KINECT_V2_JOINTS,
    MEDIAPIPE_LANDMARKS,
    OPENNI_FRAMES,
    from_azure_kinect,
    from_kinect_v2,
    from_mediapipe_world,
    from_openni,
)
from .errors import SkeletonFormatError

__all__ = [
    "MAX_LINE_BYTES",
    "SOURCE_JOINTS",
    "UNITS",
    "CsvFrameParser",
    "RawFrame",
    "encode_csv_header",
    "encode_csv_row",
    "encode_json_frame",
    "parse_csv_metadata",
    "parse_json_frame",
    "raw_from_skeleton",
    "skeletons_to_frames",
    "to_skeleton",
]

# Joint names per "source": the native format uses the ergonomics names; the others use
# the tracker's own names so that an SDK program can dump what it gets without renaming.
SOURCE_JOINTS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "ergoglove": JOINTS,
    "openni": OPENNI_FRAMES,
    "kinect_v2": KINECT_V2_JOINTS,
    "azure_kinect": AZURE_KINECT_JOINTS,
    "mediapipe": MEDIAPIPE_LANDMARKS,
})
UNITS: Mapping[str, float] = MappingProxyType({"m": 1.0, "mm": 0.001})
# Only these sources have a frame whose "up" depends on how the camera is mounted; the
# others fix it in their adapter, so an "up" there would be silently ignored: refuse it.
_UP_ALLOWED = frozenset({"ergoglove", "kinect_v2", "azure_kinect"})
# A 33-joint frame is ~2 kB; anything near this is not a frame (and UDP cannot carry it).
MAX_LINE_BYTES = 65536
_KEYS = frozenset({"t", "source", "units", "joints", "up", "camera"})
_REQUIRED = ("t", "source", "units", "joints")

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class RawFrame:
    """One validated frame, before conversion. ``joints[name]`` is None when missing."""

    t: float
    source: str
    units: str
    joints: Mapping[str, Vec3 | None]
    up: Vec3 | None = None
    camera: Vec3 | None = None


class _BadConstant(Exception):
    pass


def _constant(name: str) -> float:
    # NaN is how a missing coordinate is written; Infinity is never a position.
    if name == "NaN":
        return math.nan
    raise _BadConstant(name)


def _number(v: object, what: str, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise SkeletonFormatError(f"{where}: {what}: expected a number, got {_show(v)}")
    try:
        return float(v)
    except OverflowError:
        raise SkeletonFormatError(f"{where}: {what}: number out of range") from None


def _show(v: object) -> str:
    s = json.dumps(v, allow_nan=True) if _jsonable(v) else repr(v)
    return s if len(s) <= 40 else s[:37] + "..."


def _jsonable(v: object) -> bool:
    try:
        json.dumps(v, allow_nan=True)
    except (TypeError, ValueError, RecursionError):
        return False
    return True


def _vec3(v: object, what: str, where: str, *, allow_missing: bool) -> Vec3 | None:
    """[x, y, z]: all finite, or (``allow_missing``) null / all NaN / all null = missing."""
    if v is None and allow_missing:
        return None
    if not isinstance(v, list) or len(v) != 3:
        n = f"{len(v)} values" if isinstance(v, list) else _show(v)
        raise SkeletonFormatError(f"{where}: {what}: expected [x, y, z], got {n}")
    if allow_missing and all(c is None for c in v):
        return None
    xyz = tuple(_number(c, what, where) for c in v)
    nan = [math.isnan(c) for c in xyz]
    if all(nan) and allow_missing:
        return None
    if any(nan):
        raise SkeletonFormatError(
            f"{where}: {what}: NaN only marks a whole joint as missing, got a partly NaN "
            f"position {_show(list(v))}")
    if not all(math.isfinite(c) for c in xyz):
        raise SkeletonFormatError(f"{where}: {what}: coordinates must be finite")
    return xyz  # type: ignore[return-value]


def validate_frame(obj: object, where: str) -> RawFrame:
    """Check a decoded JSON object against the format; returns the frame."""
    if not isinstance(obj, dict):
        raise SkeletonFormatError(f"{where}: a frame must be a JSON object, got {_show(obj)}")
    missing = [k for k in _REQUIRED if k not in obj]
    if missing:
        raise SkeletonFormatError(f"{where}: missing key(s) {', '.join(missing)}")
    # "x_" keys are the documented room for sender-specific extras (frame ids, ...).
    unknown = sorted(k for k in obj if k not in _KEYS and not k.startswith("x_"))
    if unknown:
        raise SkeletonFormatError(
            f"{where}: unknown key(s) {', '.join(unknown)} (extra keys must start with x_)")
    t = _number(obj["t"], "t", where)
    if not math.isfinite(t):
        raise SkeletonFormatError(f"{where}: t must be finite")
    source = obj["source"]
    if not isinstance(source, str) or source not in SOURCE_JOINTS:
        raise SkeletonFormatError(
            f"{where}: source: expected one of {', '.join(SOURCE_JOINTS)}, got {_show(source)}")
    units = obj["units"]
    if not isinstance(units, str) or units not in UNITS:
        raise SkeletonFormatError(f"{where}: units: expected m or mm, got {_show(units)}")
    joints_obj = obj["joints"]
    if not isinstance(joints_obj, dict):
        raise SkeletonFormatError(f"{where}: joints: expected an object, got {_show(joints_obj)}")
    names = SOURCE_JOINTS[source]
    known = set(names)
    joints: dict[str, Vec3 | None] = {}
    for name, value in joints_obj.items():
        if name not in known:
            raise SkeletonFormatError(
                f"{where}: joints: unknown {source} joint {_show(name)}")
        joints[name] = _vec3(value, f"joints.{name}", where, allow_missing=True)
    up = camera = None
    if "up" in obj:
        if source not in _UP_ALLOWED:
            raise SkeletonFormatError(f"{where}: up: fixed for source {source}; leave it out")
        up = _vec3(obj["up"], "up", where, allow_missing=False)
        if up is not None and math.hypot(*up) < 1e-9:
            raise SkeletonFormatError(f"{where}: up: must not be the zero vector")
    if "camera" in obj:
        if source != "ergoglove":
            raise SkeletonFormatError(
                f"{where}: camera: fixed for source {source}; leave it out")
        camera = _vec3(obj["camera"], "camera", where, allow_missing=False)
    return RawFrame(t, source, units, MappingProxyType(joints), up, camera)


def parse_json_frame(text: str | bytes, where: str) -> RawFrame:
    """One JSON-lines line or one UDP datagram -> frame; :class:`SkeletonFormatError`
    for anything wrong with it."""
    if len(text) > MAX_LINE_BYTES:
        raise SkeletonFormatError(f"{where}: frame longer than {MAX_LINE_BYTES} bytes")
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as e:
            raise SkeletonFormatError(f"{where}: not UTF-8 ({e.reason})") from None
    try:
        obj = json.loads(text, parse_constant=_constant)
    except _BadConstant as e:
        raise SkeletonFormatError(f"{where}: {e.args[0]} is not allowed (only NaN)") from None
    except json.JSONDecodeError as e:
        raise SkeletonFormatError(f"{where}: not JSON: {e.msg} at column {e.colno}") from None
    except (ValueError, RecursionError) as e:  # int digit limit, absurd nesting
        raise SkeletonFormatError(f"{where}: not a usable JSON value ({type(e).__name__})") \
            from None
    return validate_frame(obj, where)


# ----------------------------------------------------------------------------- CSV


def parse_csv_metadata(line: str, where: str) -> dict[str, Any]:
    """``# ergoglove-skeleton source=openni units=mm up=0,1,0 camera=0,0,0``."""
    body = line.lstrip("#").split()
    if not body or body[0] != "ergoglove-skeleton":
        return {}
    meta: dict[str, Any] = {}
    for item in body[1:]:
        key, sep, value = item.partition("=")
        if not sep or key not in ("source", "units", "up", "camera"):
            raise SkeletonFormatError(f"{where}: metadata: unknown item {item!r} "
                                      "(source=, units=, up=, camera=)")
        if key in ("up", "camera"):
            parts = value.split(",")
            try:
                nums = [float(p) for p in parts]
            except ValueError:
                raise SkeletonFormatError(f"{where}: metadata: {key}: not numbers") from None
            meta[key] = nums
        else:
            meta[key] = value
    return meta


class CsvFrameParser:
    """Rows of a CSV skeleton file, after its header ``t,<joint>_x,<joint>_y,<joint>_z,...``.

    Cells are plain numbers (no quoting: no name or number contains a comma); an empty
    cell or ``nan`` is missing, and a joint is either all three missing or all finite.
    """

    def __init__(self, header: str, meta: Mapping[str, Any], where: str) -> None:
        src = meta.get("source", "ergoglove")
        units = meta.get("units", "m")
        probe: dict[str, Any] = {"t": 0.0, "source": src, "units": units, "joints": {}}
        for key in ("up", "camera"):
            if key in meta:
                probe[key] = meta[key]
        base = validate_frame(probe, where)  # checks source/units/up/camera once
        self.source, self.units, self.up, self.camera = src, units, base.up, base.camera
        cols = [c.strip() for c in header.rstrip("\r\n").split(",")]
        if not cols or cols[0] != "t":
            raise SkeletonFormatError(f"{where}: header must start with t, got {cols[0]!r}")
        if (len(cols) - 1) % 3:
            raise SkeletonFormatError(
                f"{where}: header: joint columns must come in _x,_y,_z triples")
        known = set(SOURCE_JOINTS[src])
        self.joints: list[str] = []
        for i in range(1, len(cols), 3):
            name = cols[i][:-2]
            if [cols[i], cols[i + 1], cols[i + 2]] != [f"{name}_x", f"{name}_y", f"{name}_z"]:
                raise SkeletonFormatError(
                    f"{where}: header: expected NAME_x,NAME_y,NAME_z, got "
                    f"{','.join(cols[i:i + 3])!r}")
            if name not in known:
                raise SkeletonFormatError(f"{where}: header: unknown {src} joint {name!r}")
            if name in self.joints:
                raise SkeletonFormatError(f"{where}: header: joint {name!r} twice")
            self.joints.append(name)
        self.ncols = len(cols)

    def parse_row(self, line: str, where: str) -> RawFrame:
        cells = line.rstrip("\r\n").split(",")
        if len(cells) != self.ncols:
            raise SkeletonFormatError(
                f"{where}: expected {self.ncols} fields, got {len(cells)}")
        vals: list[float] = []
        for i, c in enumerate(cells):
            c = c.strip()
            if c == "" or c.lower() == "nan":
                vals.append(math.nan)
                continue
            try:
                v = float(c)
            except ValueError:
                col = "t" if i == 0 else f"{self.joints[(i - 1) // 3]}_{'xyz'[(i - 1) % 3]}"
                raise SkeletonFormatError(f"{where}: {col}: not a number: {c[:20]!r}") from None
            if not math.isfinite(v):
                raise SkeletonFormatError(f"{where}: value {c[:20]!r} is not finite")
            vals.append(v)
        if math.isnan(vals[0]):
            raise SkeletonFormatError(f"{where}: t is missing")
        joints: dict[str, Vec3 | None] = {}
        for j, name in enumerate(self.joints):
            xyz = vals[1 + 3 * j: 4 + 3 * j]
            nan = [math.isnan(v) for v in xyz]
            if all(nan):
                joints[name] = None
            elif any(nan):
                raise SkeletonFormatError(
                    f"{where}: {name}: NaN/empty only marks a whole joint as missing")
            else:
                joints[name] = (xyz[0], xyz[1], xyz[2])
        return RawFrame(vals[0], self.source, self.units, MappingProxyType(joints),
                        self.up, self.camera)


# ----------------------------------------------------------------------------- conversion


def _array(raw: RawFrame, names: tuple[str, ...], scale: float) -> np.ndarray:
    a = np.full((len(names), 3), np.nan)
    index = {n: i for i, n in enumerate(names)}
    for name, xyz in raw.joints.items():
        if xyz is not None:
            a[index[name]] = xyz
    return a * scale


def to_skeleton(raw: RawFrame) -> Skeleton:
    """Through the ergonomics adapters; no handedness check here (the source applies its
    policy, so that every source treats it the same way)."""
    scale = UNITS[raw.units]
    t = raw.t
    if raw.source == "ergoglove":
        cam = None if raw.camera is None else np.asarray(raw.camera) * scale
        return Skeleton(_array(raw, JOINTS, scale), timestamp=t,
                        up=np.asarray(raw.up or (0.0, 0.0, 1.0)), camera=cam,
                        source="ergoglove")
    if raw.source == "openni":
        a = _array(raw, OPENNI_FRAMES, scale)
        return from_openni(dict(zip(OPENNI_FRAMES, a, strict=True)), timestamp=t,
                           handedness="off")
    if raw.source == "kinect_v2":
        return from_kinect_v2(_array(raw, KINECT_V2_JOINTS, scale), timestamp=t,
                              up=raw.up or (0.0, 1.0, 0.0), handedness="off")
    if raw.source == "azure_kinect":
        # The adapter takes the SDK's millimetres.
        return from_azure_kinect(_array(raw, AZURE_KINECT_JOINTS, scale * 1000.0),
                                 timestamp=t, up=raw.up or (0.0, -1.0, 0.0),
                                 handedness="off")
    if raw.source == "mediapipe":
        return from_mediapipe_world(_array(raw, MEDIAPIPE_LANDMARKS, scale), timestamp=t,
                                    handedness="off")
    raise SkeletonFormatError(f"unknown source {raw.source!r}")  # validate_frame prevents it


def _vec_or_none(v: np.ndarray | None) -> Vec3 | None:
    if v is None:
        return None
    return (float(v[0]), float(v[1]), float(v[2]))


def raw_from_skeleton(sk: Skeleton) -> RawFrame:
    """A single-frame skeleton in the native format (ergonomics names, metres)."""
    if sk.batch_shape:
        raise ValueError("raw_from_skeleton takes one frame; iterate over a recording")
    t = float(np.asarray(sk.timestamp))
    if not math.isfinite(t):
        raise ValueError(f"timestamp must be finite, got {t}")
    joints: dict[str, Vec3 | None] = {}
    for i, name in enumerate(JOINTS):
        p = sk.positions[i]
        # A partly-NaN joint is unusable downstream as well, so "missing" loses nothing.
        joints[name] = _vec_or_none(p) if bool(np.all(np.isfinite(p))) else None
    return RawFrame(t, "ergoglove", "m", MappingProxyType(joints), _vec_or_none(sk.up),
                    _vec_or_none(sk.camera))


def skeletons_to_frames(items: Iterable[Skeleton | RawFrame]) -> Iterator[RawFrame]:
    """Frames from single skeletons, recordings (batched skeletons) or raw frames."""
    for item in items:
        if isinstance(item, RawFrame):
            yield item
        elif item.batch_shape:
            for i in range(item.batch_shape[0]):
                yield from skeletons_to_frames([item[i]])
        else:
            yield raw_from_skeleton(item)



def encode_json_frame(frame: RawFrame | Skeleton) -> str:
    """One line (without the newline); repr-exact floats, missing joints left out."""
    raw = frame if isinstance(frame, RawFrame) else raw_from_skeleton(frame)
    obj: dict[str, Any] = {"t": raw.t, "source": raw.source, "units": raw.units,
                           "joints": {k: list(v) for k, v in raw.joints.items()
                                      if v is not None}}
    if raw.up is not None:
        obj["up"] = list(raw.up)
    if raw.camera is not None:
        obj["camera"] = list(raw.camera)
    return json.dumps(obj, allow_nan=False, separators=(",", ":"))


def encode_csv_header(source: str, units: str, joints: Iterable[str],
                      up: Vec3 | None = None, camera: Vec3 | None = None) -> str:
    """The metadata comment line and the header, with a newline after each."""
    meta = [f"# ergoglove-skeleton source={source} units={units}"]
    if up is not None:
        meta.append("up=" + ",".join(repr(float(v)) for v in up))
    if camera is not None:
        meta.append("camera=" + ",".join(repr(float(v)) for v in camera))
    cols = ["t"] + [f"{n}_{a}" for n in joints for a in "xyz"]
    return " ".join(meta) + "\n" + ",".join(cols) + "\n"


def encode_csv_row(raw: RawFrame, joints: Iterable[str]) -> str:
    cells = [repr(raw.t)]
    for name in joints:
        xyz = raw.joints.get(name)
        cells.extend(["", "", ""] if xyz is None else [repr(float(v)) for v in xyz])
    return ",".join(cells) + "\n"
