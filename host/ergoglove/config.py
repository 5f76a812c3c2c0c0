"""The settings of ergoglove: one TOML file, validated key by key (docs/config.md).

Where the file is: ``--config PATH``, else ``$ERGOGLOVE_CONFIG``, else the per-user file
``$XDG_CONFIG_HOME/ergoglove/config.toml`` (``~/.config/ergoglove/config.toml`` when
XDG_CONFIG_HOME is unset). An explicit path must exist; the per-user file is optional.
Every value then may be overridden by ``ERGOGLOVE_<SECTION>_<KEY>`` environment
variables and by the command line, in that order; :attr:`Config.sources` records where
each value came from.

Every setting has a default, and every mistake is reported as one line naming the file
and the key (``config.toml: robot.workspace_min: expected 3 numbers, got 2``): unknown
keys (with a did-you-mean), wrong types, out-of-range values, NaN and infinities.

This module imports only the standard library; the converters to the other layers'
config objects import those layers when called.
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from .assistant import AssistantConfig
    from .ergonomics.scoring import ScoringConfig
    from .robot.safety import SafetyConfig

__all__ = [
    "ENV_FILE",
    "ENV_PREFIX",
    "Config",
    "ConfigError",
    "default_path",
    "defaults",
    "describe",
    "find_file",
    "all_keys",
    "load",
    "to_toml",
]

ENV_FILE = "ERGOGLOVE_CONFIG"
ENV_PREFIX = "ERGOGLOVE_"


class ConfigError(ValueError):
    """A configuration mistake; the message is one line naming where and which key."""


# ----------------------------------------------------------------------------- value kinds


class _Kind:
    """Checks and normalises one value; raises ValueError with what was expected."""

    def check(self, v: object) -> Any:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError


def _show(v: object) -> str:
    if isinstance(v, str):
        return repr(v) if len(v) <= 40 else repr(v[:37] + "...")
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list | tuple):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "a table"
    return str(v)


def _finite(v: object, what: str = "a number") -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"expected {what}, got {_show(v)}")
    f = float(v)
    if not math.isfinite(f):
        raise ValueError(f"expected a finite number, got {v}")
    return f


@dataclass(frozen=True)
class Num(_Kind):
    lo: float = -math.inf
    hi: float = math.inf
    integer: bool = False
    lo_open: bool = False  # lo itself is not allowed

    def check(self, v: object) -> int | float:
        if self.integer:
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"expected an integer, got {_show(v)}")
            x: int | float = v
        else:
            x = _finite(v)
        if x < self.lo or x > self.hi or (self.lo_open and x == self.lo):
            raise ValueError(f"must be {self.describe_range()}, got {v}")
        return x

    def describe_range(self) -> str:
        lo, hi = _fmt(self.lo), _fmt(self.hi)
        if self.hi == math.inf:
            return f"> {lo}" if self.lo_open else f">= {lo}"
        if self.lo_open:
            return f"> {lo} and <= {hi}"
        return f"{lo}..{hi}"

    def describe(self) -> str:
        return ("integer " if self.integer else "number ") + self.describe_range()


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


@dataclass(frozen=True)
class Choice(_Kind):
    options: tuple[str, ...]

    def check(self, v: object) -> str:
        if not isinstance(v, str):
            raise ValueError(f"expected a string, got {_show(v)}")
        if v not in self.options:
            near = difflib.get_close_matches(v, self.options, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ValueError(f"expected one of {', '.join(self.options)}, got {v!r}{hint}")
        return v

    def describe(self) -> str:
        return " | ".join(self.options)


@dataclass(frozen=True)
class Text(_Kind):
    max_len: int = 4096

    def check(self, v: object) -> str:
        if not isinstance(v, str):
            raise ValueError(f"expected a string, got {_show(v)}")
        if len(v) > self.max_len or "\x00" in v:
            raise ValueError(f"expected a string of at most {self.max_len} characters")
        return v

    def describe(self) -> str:
        return "string"


@dataclass(frozen=True)
class PathText(Text):
    """A path; "" means none. Relative paths in a file are relative to that file."""

    def describe(self) -> str:
        return "path"


@dataclass(frozen=True)
class Flag(_Kind):
    def check(self, v: object) -> bool:
        if not isinstance(v, bool):
            raise ValueError(f"expected true or false, got {_show(v)}")
        return v

    def describe(self) -> str:
        return "true | false"


@dataclass(frozen=True)
class Vec(_Kind):
    n: int = 3
    lo: float = -math.inf
    hi: float = math.inf

    def check(self, v: object) -> tuple[float, ...]:
        if not isinstance(v, list | tuple):
            raise ValueError(f"expected {self.n} numbers, got {_show(v)}")
        if len(v) != self.n:
            raise ValueError(f"expected {self.n} numbers, got {len(v)}")
        out = tuple(_finite(x) for x in v)
        if any(x < self.lo or x > self.hi for x in out):
            raise ValueError(f"each value must be {_fmt(self.lo)}..{_fmt(self.hi)}")
        return out

    def describe(self) -> str:
        return f"{self.n} numbers"


@dataclass(frozen=True)
class Matrix4(_Kind):
    """A rigid 4x4 transform as 4 rows of 4 numbers; [] means "not given"."""

    def check(self, v: object) -> tuple[tuple[float, ...], ...]:
        if not isinstance(v, list | tuple):
            raise ValueError(f"expected 4 rows of 4 numbers, got {_show(v)}")
        if len(v) == 0:
            return ()
        if len(v) != 4 or not all(isinstance(r, list | tuple) and len(r) == 4 for r in v):
            raise ValueError("expected 4 rows of 4 numbers")
        m = tuple(tuple(_finite(x) for x in r) for r in v)  # type: ignore[union-attr]
        r3 = [row[:3] for row in m[:3]]
        for i in range(3):
            for j in range(3):
                dot = sum(r3[i][k] * r3[j][k] for k in range(3))
                if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                    raise ValueError("rotation part is not orthonormal")
        det = (r3[0][0] * (r3[1][1] * r3[2][2] - r3[1][2] * r3[2][1])
               - r3[0][1] * (r3[1][0] * r3[2][2] - r3[1][2] * r3[2][0])
               + r3[0][2] * (r3[1][0] * r3[2][1] - r3[1][1] * r3[2][0]))
        if det < 0:
            raise ValueError("rotation part is a reflection (det -1)")
        if m[3] != (0.0, 0.0, 0.0, 1.0):
            raise ValueError("last row must be [0, 0, 0, 1]")
        return m

    def describe(self) -> str:
        return "4x4 rigid transform or []"


def _setting(default: Any, kind: _Kind, doc: str) -> Any:
    return field(default=default, metadata={"kind": kind, "doc": doc})


def _table(cls: type) -> Any:
    return field(default_factory=cls)


# ----------------------------------------------------------------------------- the tree
# Defaults repeat the other layers' defaults on purpose: config must not import them
# (tests/config checks that the two agree).


@dataclass(frozen=True)
class PersonSettings:
    height_m: float = _setting(1.75, Num(1.0, 2.5), "body height (m)")
    sex: str = _setting("unspecified", Choice(("unspecified", "female", "male")),
                        "for anthropometric estimates")
    arm: str = _setting("right", Choice(("right", "left")), "the working arm (handedness)")
    tool_length_m: float = _setting(0.20, Num(0.0, 1.5),
                                    "grip to tool tip (m); a welding gun ~0.20")
    hand_length_m: float = _setting(0.19, Num(0.1, 0.3), "wrist to fingertips (m)")
    load_kg: float = _setting(0.9, Num(0.0, 50.0), "load in the hand (kg), RULA step 10")
    calibration_file: str = _setting("", PathText(), "the person's calibration (JSON); "
                                     "'' = none")


@dataclass(frozen=True)
class WindowSettings:
    upper_arm_sagittal_deg: float = _setting(20.0, Num(0.0, 90.0), "cause 1")
    abduction_deg: float = _setting(10.0, Num(0.0, 90.0), "cause 2")
    elbow_min_deg: float = _setting(60.0, Num(0.0, 180.0), "cause 3, lower edge")
    elbow_max_deg: float = _setting(100.0, Num(0.0, 180.0), "cause 3, upper edge")
    forearm_lateral_deg: float = _setting(10.0, Num(0.0, 90.0), "cause 4")
    wrist_flexion_deg: float = _setting(5.0, Num(0.0, 90.0), "cause 5: wrist neutral band")
    wrist_deviation_deg: float = _setting(10.0, Num(0.0, 90.0), "cause 6")


@dataclass(frozen=True)
class AssistantSettings:
    # Table A (the paper's "RULA arm score") runs 1..9; the paper acts from 2.
    threshold: int = _setting(2, Num(1, 9, integer=True), "act from this arm score")
    transient_s: float = _setting(1.0, Num(0.0, 60.0), "a cause must hold this long (s)")
    max_input_age_s: float = _setting(0.2, Num(0.0, 10.0, lo_open=True),
                                      "older input is stale (s)")
    execution_timeout_s: float = _setting(0.0, Num(0.0, 600.0),
                                          "give up on a robot response after (s); 0 = never")
    hysteresis_deg: float = _setting(3.0, Num(0.0, 30.0),
                                     "a held cause holds until this far back inside the "
                                     "window (deg; at most half of each edge's band); "
                                     "0 = the paper's rules exactly")
    response_rule: str = _setting("window", Choice(("window", "reference", "paper")),
                                  "how causes 1-4 are answered: the whole arm into the "
                                  "window, the answered angle to its reference, or the "
                                  "paper's one-joint formulas (docs/experiment.md)")
    window: WindowSettings = _table(WindowSettings)


@dataclass(frozen=True)
class ScoringSettings:
    abduction_deg: float = _setting(10.0, Num(0.0, 90.0), "upper arm abducted above")
    forearm_lateral_deg: float = _setting(10.0, Num(0.0, 90.0),
                                          "lower arm out of the sagittal plane above")
    shoulder_raise_deg: float = _setting(10.0, Num(0.0, 90.0), "shoulder raised above")
    wrist_neutral_band_deg: float = _setting(5.0, Num(0.0, 15.0, lo_open=False),
                                             "|wrist flexion| up to this is neutral (< 15)")
    wrist_deviation_deg: float = _setting(10.0, Num(0.0, 90.0), "wrist bent from midline above")
    wrist_twist_end_of_range_deg: float = _setting(45.0, Num(0.0, 180.0),
                                                   "wrist twist near end of range above")
    neck_extension_band_deg: float = _setting(5.0, Num(0.0, 30.0), "neck neutral band")
    neck_twist_deg: float = _setting(10.0, Num(0.0, 90.0), "neck twisted above")
    neck_side_bend_deg: float = _setting(10.0, Num(0.0, 90.0), "neck side-bent above")
    trunk_neutral_band_deg: float = _setting(5.0, Num(0.0, 30.0), "trunk neutral band")
    trunk_twist_deg: float = _setting(10.0, Num(0.0, 90.0), "trunk twisted above")
    trunk_side_bend_deg: float = _setting(10.0, Num(0.0, 90.0), "trunk side-bent above")
    arm_supported: bool = _setting(False, Flag(), "arm supported or person leaning")
    legs_supported_and_balanced: bool = _setting(True, Flag(), "RULA step 11")
    muscle_static_or_repeated: bool = _setting(False, Flag(), "RULA muscle use")
    load_static_or_repeated: bool = _setting(False, Flag(), "RULA force/load")
    load_shock: bool = _setting(False, Flag(), "RULA force/load: shock or rapid build-up")
    max_skeleton_age_s: float = _setting(0.15, Num(0.0, 10.0, lo_open=True),
                                         "older skeleton frames are stale (s)")
    max_glove_age_s: float = _setting(0.05, Num(0.0, 10.0, lo_open=True),
                                      "older glove samples are stale (s)")


@dataclass(frozen=True)
class GloveSettings:
    port: str = _setting("", Text(), "serial port or URL (/dev/ttyACM0, socket://h:p); "
                         "'' = give it on the command line")
    baudrate: int = _setting(921600, Num(1200, 12_000_000, integer=True), "serial baud rate")
    rate_hz: int = _setting(100, Num(1, 100, integer=True), "sample rate to ask the glove for")
    timeout_s: float = _setting(2.0, Num(0.0, 60.0, lo_open=True), "wait for each answer (s)")


@dataclass(frozen=True)
class CanSettings:
    interface: str = _setting("", Text(), "python-can interface (socketcan, slcan, "
                              "virtual, ...); '' = serial link")
    channel: str = _setting("", Text(), "python-can channel (can0, /dev/ttyACM0, ...)")
    bitrate: int = _setting(1_000_000, Num(10_000, 1_000_000, integer=True), "bit/s")
    node: int = _setting(1, Num(1, 127, integer=True), "the glove's CAN node id")


@dataclass(frozen=True)
class SkeletonSettings:
    source: str = _setting("sim", Text(), "spec: sim, file:PATH, rosbag:PATH?topic=T, "
                           "udp://HOST:PORT (docs/skeleton-format.md)")
    handedness: str = _setting("raise", Choice(("raise", "swap", "unmirror", "flag", "drop",
                                                "off")), "what to do with a mirrored skeleton")


@dataclass(frozen=True)
class TransformSettings:
    position_m: tuple[float, float, float] = _setting(
        (1.30, 0.15, 0.50), Vec(3, -10.0, 10.0),
        "working shoulder in the robot base frame (m)")
    yaw_deg: float = _setting(90.0, Num(-360.0, 360.0),
                              "body frame turned about base z (deg)")
    matrix: tuple[tuple[float, ...], ...] = _setting(
        (), Matrix4(), "full 4x4 T_base_body instead of position + yaw; [] = not used")


@dataclass(frozen=True)
class RobotSettings:
    workspace_min: tuple[float, float, float] = _setting(
        (0.30, -0.45, -0.35), Vec(3, -5.0, 5.0), "workspace box corner, base frame (m)")
    workspace_max: tuple[float, float, float] = _setting(
        (1.20, 0.75, 0.65), Vec(3, -5.0, 5.0), "opposite corner (m)")
    max_translation_m: float = _setting(0.15, Num(0.0, 1.0, lo_open=True), "per command (m)")
    max_rotation_deg: float = _setting(30.0, Num(0.0, 180.0, lo_open=True), "per command")
    implausible_translation_m: float = _setting(1.0, Num(0.0, 5.0, lo_open=True),
                                                "refuse commands beyond (m)")
    implausible_rotation_deg: float = _setting(120.0, Num(0.0, 180.0, lo_open=True),
                                               "refuse commands beyond (deg)")
    max_linear_speed_mps: float = _setting(0.10, Num(0.0, 1.0, lo_open=True),
                                           "any point of the workpiece (m/s)")
    max_angular_speed_degps: float = _setting(20.0, Num(0.0, 180.0, lo_open=True),
                                              "deg/s")
    joint_speed_ratio: float = _setting(0.3, Num(0.0, 1.0, lo_open=True),
                                        "of the URDF joint velocity limits")
    max_data_age_s: float = _setting(0.5, Num(0.0, 10.0, lo_open=True),
                                     "refuse commands from older data (s)")
    max_future_s: float = _setting(0.05, Num(0.0, 1.0), "tolerated clock skew (s)")
    human_to_robot: TransformSettings = _table(TransformSettings)


@dataclass(frozen=True)
class RecordingSettings:
    # "" rather than ".": a relative path in a file is relative to the file, so "." there
    # would mean the file's directory, not the current one.
    directory: str = _setting("", PathText(), "where recordings are written; "
                              "'' = the current directory")


@dataclass(frozen=True)
class Config:
    """All settings. ``file`` and ``sources`` say where they came from and do not take
    part in equality (two configs with the same values are equal)."""

    person: PersonSettings = _table(PersonSettings)
    assistant: AssistantSettings = _table(AssistantSettings)
    scoring: ScoringSettings = _table(ScoringSettings)
    glove: GloveSettings = _table(GloveSettings)
    can: CanSettings = _table(CanSettings)
    skeleton: SkeletonSettings = _table(SkeletonSettings)
    robot: RobotSettings = _table(RobotSettings)
    recording: RecordingSettings = _table(RecordingSettings)
    file: Path | None = field(default=None, compare=False)
    sources: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}),
                                       compare=False, repr=False)

    def get(self, key: str) -> Any:
        """A value by dotted key (``robot.human_to_robot.yaw_deg``)."""
        obj: Any = self
        for part in key.split("."):
            obj = getattr(obj, part)
        return obj

    def source_of(self, key: str) -> str:
        return self.sources.get(key, "default")

    # ---- converters to the other layers (imported only when asked for) ---------------

    def assistant_config(self) -> AssistantConfig:
        from .assistant import AssistantConfig, CauseThresholds

        a, w = self.assistant, self.assistant.window
        return AssistantConfig(
            threshold=a.threshold, transient_s=a.transient_s,
            window=CauseThresholds(**{f.name: getattr(w, f.name) for f in fields(w)}),
            hand_length_m=self.person.hand_length_m, tool_length_m=self.person.tool_length_m,
            max_input_age_s=a.max_input_age_s,
            execution_timeout_s=a.execution_timeout_s or None,
            hysteresis_deg=a.hysteresis_deg, response_rule=a.response_rule)

    def scoring_config(self) -> ScoringConfig:
        from .ergonomics.scoring import ScoringConfig
        from .ergonomics.wrist import WristRulaConfig

        s = self.scoring
        same = {f.name: getattr(s, f.name) for f in fields(s)
                if not f.name.startswith("wrist_")}
        return ScoringConfig(
            wrist=WristRulaConfig(neutral_band_deg=s.wrist_neutral_band_deg,
                                  deviation_deg=s.wrist_deviation_deg,
                                  twist_end_of_range_deg=s.wrist_twist_end_of_range_deg),
            load_kg=self.person.load_kg, **same)

    def safety_config(self) -> SafetyConfig:
        from .robot.safety import SafetyConfig

        r = self.robot
        return SafetyConfig(
            max_translation_m=r.max_translation_m,
            max_rotation_rad=math.radians(r.max_rotation_deg),
            implausible_translation_m=r.implausible_translation_m,
            implausible_rotation_rad=math.radians(r.implausible_rotation_deg),
            max_linear_speed_mps=r.max_linear_speed_mps,
            max_angular_speed_radps=math.radians(r.max_angular_speed_degps),
            joint_speed_ratio=r.joint_speed_ratio, max_data_age_s=r.max_data_age_s,
            max_future_s=r.max_future_s, workspace_min=r.workspace_min,
            workspace_max=r.workspace_max)

    def human_to_robot(self) -> np.ndarray:
        """``T_base_body`` (4x4) for :class:`~ergoglove.robot.interface.RobotInterface`."""
        import numpy as np

        from .robot.interface import body_to_base

        t = self.robot.human_to_robot
        if t.matrix:
            return np.array(t.matrix, dtype=float)
        return body_to_base(math.radians(t.yaw_deg), t.position_m)

    def can_url(self) -> str | None:
        """``can://INTERFACE/CHANNEL?bitrate=..&node=..`` for the transport, or None
        when no CAN interface is configured."""
        c = self.can
        if not c.interface:
            return None
        return f"can://{c.interface}/{c.channel}?bitrate={c.bitrate}&node={c.node}"

    def open_skeleton_source(self) -> Any:
        from .skeleton_sources import open_source

        return open_source(self.skeleton.source, handedness=self.skeleton.handedness)


# ----------------------------------------------------------------------------- schema walk


@dataclass(frozen=True)
class KeyInfo:
    key: str  # dotted
    kind: _Kind
    default: Any
    doc: str


def _walk(cls: type, prefix: str = "") -> list[KeyInfo]:
    out: list[KeyInfo] = []
    for f in fields(cls):
        if f.name in ("file", "sources") and cls is Config:
            continue
        key = f"{prefix}{f.name}"
        if "kind" in f.metadata:
            out.append(KeyInfo(key, f.metadata["kind"], f.default, f.metadata["doc"]))
        else:
            sub = f.default_factory if f.default_factory is not MISSING else None
            assert sub is not None and is_dataclass(sub)
            out.extend(_walk(sub, key + "."))  # type: ignore[arg-type]
    return out


KEYS: tuple[KeyInfo, ...] = tuple(_walk(Config))
_BY_KEY: dict[str, KeyInfo] = {k.key: k for k in KEYS}
_TABLES: frozenset[str] = frozenset(
    k.key.rsplit(".", i)[0] for k in KEYS for i in range(1, k.key.count(".") + 1))
# Names people reach for that mean another key.
_ALIASES = {"handedness": "arm", "height": "height_m", "weight_kg": "load_kg",
            "baud": "baudrate", "rate": "rate_hz", "bustype": "interface"}


def all_keys() -> tuple[str, ...]:
    """Every dotted key, in file order."""
    return tuple(k.key for k in KEYS)


def _children(table: str) -> list[str]:
    pre = table + "." if table else ""
    names = {k[len(pre):].split(".")[0] for k in all_keys() if k.startswith(pre)}
    return sorted(names)


def _unknown(table: str, name: str) -> str:
    here = f"{table}.{name}" if table else name
    options = _children(table)
    near = difflib.get_close_matches(name, options, n=1, cutoff=0.6)
    alias = _ALIASES.get(name)
    if alias in options:
        near = [alias]
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    what = "section" if not table else "key"
    return f"{here}: unknown {what}{hint}"


def _flatten(doc: Mapping[str, Any], where: str, table: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, value in doc.items():
        key = f"{table}.{name}" if table else name
        if key in _TABLES:
            if not isinstance(value, dict):
                raise ConfigError(f"{where}: {key}: expected a table, got {_show(value)}")
            out.update(_flatten(value, where, key))
        elif key in _BY_KEY:
            out[key] = value
        else:
            raise ConfigError(f"{where}: {_unknown(table, name)}")
    return out


def _check_values(flat: Mapping[str, Any], where: Mapping[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in flat.items():
        try:
            out[key] = _BY_KEY[key].kind.check(value)
        except ValueError as e:
            raise ConfigError(f"{where[key]}: {key}: {e}") from None
    return out


def _build(values: Mapping[str, Any]) -> Config:
    def make(cls: type, prefix: str) -> Any:
        kw: dict[str, Any] = {}
        for f in fields(cls):
            if cls is Config and f.name in ("file", "sources"):
                continue
            key = prefix + f.name
            if "kind" in f.metadata:
                if key in values:
                    kw[f.name] = values[key]
            else:
                kw[f.name] = make(f.default_factory, key + ".")  # type: ignore[arg-type]
        return cls(**kw)

    return make(Config, "")  # type: ignore[no-any-return]


def _cross_checks(c: Config, where: Mapping[str, str]) -> None:
    def fail(key: str, msg: str) -> None:
        raise ConfigError(f"{where.get(key, 'defaults')}: {key}: {msg}")

    r = c.robot
    for i, axis in enumerate("xyz"):
        if not r.workspace_min[i] < r.workspace_max[i]:
            fail("robot.workspace_min",
                 f"must be below robot.workspace_max on every axis ({axis}: "
                 f"{r.workspace_min[i]} >= {r.workspace_max[i]})")
    if r.max_translation_m > r.implausible_translation_m:
        fail("robot.max_translation_m", "must not exceed robot.implausible_translation_m")
    if r.max_rotation_deg > r.implausible_rotation_deg:
        fail("robot.max_rotation_deg", "must not exceed robot.implausible_rotation_deg")
    w = c.assistant.window
    if not w.elbow_min_deg < w.elbow_max_deg:
        fail("assistant.window.elbow_min_deg", "must be below assistant.window.elbow_max_deg")
    if c.scoring.wrist_neutral_band_deg >= 15.0:
        fail("scoring.wrist_neutral_band_deg", "must stay below the 15 deg band of step 3")


# ----------------------------------------------------------------------------- loading


def default_path(env: Mapping[str, str] | None = None) -> Path:
    """The per-user file: $XDG_CONFIG_HOME/ergoglove/config.toml or ~/.config/...;
    a relative XDG_CONFIG_HOME is ignored, as the XDG spec says."""
    env = os.environ if env is None else env
    xdg = env.get("XDG_CONFIG_HOME", "")
    base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path(
        env.get("HOME") or Path.home()) / ".config"
    return base / "ergoglove" / "config.toml"


def find_file(path: str | Path | None = None, env: Mapping[str, str] | None = None
              ) -> tuple[Path | None, str]:
    """(the file to read or None, why that one). An explicit path (option or
    ERGOGLOVE_CONFIG) must exist; the per-user one is used only if it does."""
    env = os.environ if env is None else env
    if path is not None:
        p = Path(path).expanduser()
        if not p.is_file():
            raise ConfigError(f"{p}: no such configuration file (from --config)")
        return p, "--config"
    if env.get(ENV_FILE):
        p = Path(env[ENV_FILE]).expanduser()
        if not p.is_file():
            raise ConfigError(f"{p}: no such configuration file (from {ENV_FILE})")
        return p, ENV_FILE
    p = default_path(env)
    return (p, "per-user file") if p.is_file() else (None, "no file: defaults")


def _read(p: Path) -> dict[str, Any]:
    try:
        data = p.read_bytes()
    except OSError as e:
        raise ConfigError(f"{p}: cannot read: {e.strerror or e}") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML: {e}") from None


def _parse_override(text: str, kind: _Kind) -> Any:
    """A TOML value (``3``, ``[1, 2, 3]``, ``true``, ``"x"``), else the text as a string
    (so ``ERGOGLOVE_GLOVE_PORT=/dev/ttyACM0`` needs no quotes, and a port named ``1234``
    stays a string)."""
    try:
        v = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    if isinstance(kind, Text | Choice) and not isinstance(v, str):
        return text
    return v


def _env_overrides(env: Mapping[str, str]) -> dict[str, tuple[str, Any]]:
    by_env = {ENV_PREFIX + k.key.replace(".", "_").upper(): k.key for k in KEYS}
    out: dict[str, tuple[str, Any]] = {}
    for name, text in env.items():
        # Other ERGOGLOVE_* variables belong to other tools (and ERGOGLOVE_CONFIG names
        # the file): only exact key names are taken.
        if name in by_env:
            key = by_env[name]
            out[key] = (name, _parse_override(text, _BY_KEY[key].kind))
    return out


def load(path: str | Path | None = None, *, env: Mapping[str, str] | None = None,
         overrides: Mapping[str, Any] | None = None, use_env: bool = True) -> Config:
    """The settings in effect: defaults < file < environment < ``overrides`` (the command
    line: {dotted key: value or TOML text}). Raises :class:`ConfigError`."""
    env = os.environ if env is None else env
    file, _why = find_file(path, env)
    flat: dict[str, Any] = {}
    where: dict[str, str] = {}
    sources: dict[str, str] = {}
    if file is not None:
        name = str(file)
        for key, value in _flatten(_read(file), name).items():
            flat[key], where[key], sources[key] = value, name, "file"
    if use_env:
        for key, (var, value) in _env_overrides(env).items():
            flat[key], where[key], sources[key] = value, var, f"env {var}"
    for key, value in (overrides or {}).items():
        if key not in _BY_KEY:
            table, _, name = key.rpartition(".")
            raise ConfigError(f"command line: {_unknown(table, name)}")
        kind = _BY_KEY[key].kind
        flat[key] = _parse_override(value, kind) if isinstance(value, str) else value
        where[key], sources[key] = "command line", "cli"
    values = _check_values(flat, where)
    # Relative paths in the file are relative to it, so a config can sit beside its data.
    for key, value in values.items():
        if isinstance(_BY_KEY[key].kind, PathText) and value:
            p = Path(value).expanduser()
            if sources[key] == "file" and file is not None and not p.is_absolute():
                p = file.parent / p
            values[key] = str(p)
    if values.get("robot.human_to_robot.matrix") and (
            {"robot.human_to_robot.position_m", "robot.human_to_robot.yaw_deg"} & set(values)):
        key = "robot.human_to_robot.matrix"
        raise ConfigError(f"{where[key]}: {key}: give either matrix or position_m + yaw_deg, "
                          "not both")
    config = _build(values)
    _cross_checks(config, where)
    return replace(config, file=file, sources=MappingProxyType(sources))


def defaults() -> Config:
    return Config()


# ----------------------------------------------------------------------------- output


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # repr round-trips; never NaN/inf here (validated)
    if isinstance(v, str):
        esc = v.replace("\\", "\\\\").replace('"', '\\"')
        esc = "".join(c if (c >= " " and c != "\x7f") or c == "\t" else f"\\u{ord(c):04x}"
                      for c in esc)
        return f'"{esc}"'
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(config: Config, *, show_source: bool = False, show_doc: bool = False) -> str:
    """The settings as a TOML file that loads back to an equal Config. ``show_source``
    adds where each value came from as comments."""
    lines: list[str] = []
    if show_source:
        lines.append(f"# file: {config.file if config.file else 'none (defaults)'}")
    table = None
    # A matrix replaces position + yaw; writing both would not load back.
    hidden = ({"robot.human_to_robot.position_m", "robot.human_to_robot.yaw_deg"}
              if config.robot.human_to_robot.matrix else set())
    for k in KEYS:
        t, _, name = k.key.rpartition(".")
        if t != table:
            if lines:
                lines.append("")
            lines.append(f"[{t}]")
            table = t
        v = config.get(k.key)
        if (isinstance(k.kind, Matrix4) and not v) or k.key in hidden:
            lines.append(f"# {name} = {_toml_value(v) if v else '[]'}  # not used")
            continue
        line = f"{name} = {_toml_value(v)}"
        notes = []
        if show_source:
            notes.append(config.source_of(k.key))
        if show_doc:
            notes.append(k.doc)
        if notes:
            line += "  # " + "; ".join(notes)
        lines.append(line)
    return "\n".join(lines) + "\n"


def describe(config: Config) -> str:
    """Which file, and which values are not defaults, with where they came from."""
    out = [f"configuration file: {config.file if config.file else 'none (defaults)'}"]
    changed = [k for k in all_keys() if config.source_of(k) != "default"]
    for k in changed:
        out.append(f"  {k} = {_toml_value(config.get(k))}  ({config.source_of(k)})")
    if not changed:
        out.append("  all values are defaults")
    return "\n".join(out)
