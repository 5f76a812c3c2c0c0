"""What the monitor shows, as a model updated from the session (a ``recording.Session``
sink: samples, skeleton frames, steps, robot events) and read by :func:`render`.

Why a sink: the monitor, ``record``, ``replay`` and the demo all drive the same
``Session``, so the monitor is fed exactly what a recording would hold, whatever the
source (glove, glove-sim, ``mcap:``/``replay:`` port). Updates come at the data's rate
(100 Hz) on the reading thread and cost a few attribute writes; rendering happens on the
display thread at ~10 Hz from a consistent copy (:meth:`MonitorState.snapshot`), so the
display never holds the data back and never falls behind it.
"""

from __future__ import annotations

import collections
import copy
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..assistant.causes import Cause
from ..ergonomics.arms import BothArmsFrame
from ..ergonomics.scoring import ArmFrame
from ..ergonomics.skeleton import Skeleton
from ..pipeline import Step
from ..stream.types import Calibration, GloveSample

SENSORS = ("hand", "forearm")
RATE_WINDOW_S = 1.0
STALE_AFTER_S = 0.5  # no sample for this long (wall clock): the glove is shown as silent

CAUSE_TEXT = {
    Cause.UPPER_ARM_SAGITTAL: "upper arm sagittal",
    Cause.UPPER_ARM_CORONAL: "upper arm coronal (abduction)",
    Cause.LOWER_ARM_SAGITTAL: "lower arm sagittal (elbow)",
    Cause.LOWER_ARM_TRANSVERSAL: "lower arm transversal",
    Cause.WRIST_TRANSVERSAL: "wrist transversal (flexion)",
    Cause.WRIST_SAGITTAL: "wrist sagittal (deviation)",
}


@dataclass
class SensorView:
    """One BNO055 as last seen."""

    valid: bool = False
    fault: bool = False
    configuring: bool = False
    quat: tuple[float, float, float, float] | None = None
    calib: Calibration | None = None
    valid_count: int = 0
    times: collections.deque[float] = field(
        default_factory=lambda: collections.deque(maxlen=400))

    def rate(self, now: float | None = None, since: float | None = None) -> float:
        """Valid readings per second over the second of data before ``now`` (the
        newest sample's time, whichever sensor it was valid for): a sensor that stops
        being valid falls to 0 within the window instead of keeping its last rate, and
        samples read in a burst do not inflate it (the window's length is the
        divisor, or the time since ``since``, the first sample, when shorter)."""
        if not self.times:
            return 0.0
        end = self.times[-1] if now is None else now
        n = sum(1 for t in self.times if end - RATE_WINDOW_S - 1e-6 <= t <= end)
        span = RATE_WINDOW_S if since is None else min(RATE_WINDOW_S, end - since)
        return max(n - 1, 0) / span if span > 0 else 0.0  # n readings, n - 1 intervals


@dataclass
class RobotView:
    """The assistant's last decision and what the robot made of it."""

    decision_id: int | None = None
    cause: Cause | None = None
    response: str = ""
    state: str = "idle"  # idle | moving | done | refused | cancelled
    detail: str = ""
    t: float | None = None


@dataclass
class MonitorState:
    """Everything on screen. ``source``: what is read (port, "glove-sim ..."),
    ``calibration``: where the person's calibration came from (``None``: nominal values),
    ``skeleton_source``: the skeleton source (``None``: none - arm steps cannot be scored)."""

    source: str = ""
    calibration: str | None = None
    skeleton_source: str | None = None
    settings: str = ""  # the assistant's settings in effect (threshold, hysteresis, ...)
    threshold: int | None = None  # the assistant acts from this arm score
    paused: bool = False  # the display is frozen (the data goes on)
    first_sample_time: float | None = None  # host time of the first sample
    last_sample_time: float | None = None  # host time of the newest sample
    phase: str = ""  # what the session is doing (the demo: calibration stage, target)
    note: str = ""  # a line of context (the demo: the last calibration result)
    started: float = field(default_factory=time.monotonic)
    samples: int = 0
    gaps: int = 0
    gap_events: int = 0
    bytes: int = 0
    connects: int = 0
    skeleton_frames: int = 0
    last_sample_wall: float | None = None
    last_skeleton_wall: float | None = None
    sensors: dict[str, SensorView] = field(
        default_factory=lambda: {n: SensorView() for n in SENSORS})
    decoder: dict[str, int] = field(default_factory=dict)
    frame: ArmFrame | None = None
    both: BothArmsFrame | None = None  # with --arm: both arms and the working one
    status: str = ""
    steps: int = 0
    decisions: int = 0
    decisions_by_cause: dict[int, int] = field(default_factory=dict)
    robot_view: RobotView = field(default_factory=RobotView)
    robot_status: str = ""  # from a robot (the demo's Baxter): "moving", "holding"
    ended: str = ""  # why the input ended, once it has
    events: list[str] = field(default_factory=list)  # the session's story, newest last
    decoder_counters: Callable[[], Mapping[str, int]] | None = field(default=None,
                                                                       repr=False)
    clock: Callable[[], float] = field(default=time.monotonic, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    # ------------------------------------------------------------------ Sink
    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        with self._lock:
            if event == "connect":
                self.connects += 1
            self.bytes += len(data)

    def sample(self, s: GloveSample, t: float | None) -> None:
        now = self.clock()
        with self._lock:
            self.samples += 1
            self.gaps += s.gap
            self.gap_events += 1 if s.gap else 0
            self.last_sample_wall = now
            if self.first_sample_time is None:
                self.first_sample_time = s.host_time
            self.last_sample_time = s.host_time
            for name, r in zip(SENSORS, s.sensors, strict=True):
                v = self.sensors[name]
                v.valid, v.fault, v.configuring = r.valid, r.fault, r.configuring
                if r.valid:
                    v.quat = r.quat
                    v.calib = r.calib
                    v.valid_count += 1
                    v.times.append(s.host_time)

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> None:
        with self._lock:
            self.skeleton_frames += 1
            self.last_skeleton_wall = self.clock()

    def step(self, step: Step) -> None:
        with self._lock:
            self.steps += 1
            self.frame = step.frame
            self.both = step.both
            self.status = step.status
            d = step.decision
            if d is not None:
                self.decisions += 1
                c = int(d.cause)
                self.decisions_by_cause[c] = self.decisions_by_cause.get(c, 0) + 1
                self.robot_view = RobotView(d.id, d.cause, describe_response(d.response),
                                       "sent", "", d.t)

    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> None:
        with self._lock:
            r = self.robot_view
            if decision_id is not None and r.decision_id not in (None, decision_id):
                return  # an event of an older decision
            if kind == "result" and result is not None:
                accepted = bool(getattr(result, "accepted", True))
                if accepted:
                    dur = getattr(result, "planned_duration_s", None)
                    r.state = "moving"
                    r.detail = f"planned {dur:.1f} s" if isinstance(dur, float) else ""
                else:
                    r.state = "refused"
                    r.detail = "; ".join(getattr(result, "reasons", ()) or ())
            elif kind == "done":
                r.state = "done (simulated)" if simulated else "done"
            elif kind == "cancel":
                r.state = "cancelled"
            r.t = t

    def reset_counters(self) -> None:
        """Samples, gaps, decisions counted from now (the key 'r' of the monitor)."""
        with self._lock:
            self.samples = self.gaps = self.gap_events = self.steps = self.decisions = 0
            self.decisions_by_cause = {}
            self.events.append("counters reset")

    def event(self, text: str) -> None:
        """A line of the session's story (calibration results, decisions)."""
        with self._lock:
            self.events.append(text)
            del self.events[:-200]

    # ------------------------------------------------------------------ reading
    def snapshot(self) -> MonitorState:
        """A copy the renderer can read while the data thread goes on."""
        with self._lock:
            c = copy.copy(self)
            c.sensors = {k: copy.copy(v) for k, v in self.sensors.items()}
            for k, v in c.sensors.items():
                v.times = collections.deque(self.sensors[k].times, maxlen=400)
            c.decisions_by_cause = dict(self.decisions_by_cause)
            c.events = list(self.events)
            c.robot_view = copy.copy(self.robot_view)
            c._lock = threading.Lock()
        if self.decoder_counters is not None:
            c.decoder = dict(self.decoder_counters())
        return c

    def glove_age(self) -> float | None:
        """Wall seconds since the last sample (None: none yet)."""
        return None if self.last_sample_wall is None else self.clock() - self.last_sample_wall

    @property
    def crc_errors(self) -> int:
        return int(self.decoder.get("crc_errors", 0))

    @property
    def decoder_errors(self) -> int:
        d = self.decoder
        return sum(int(d.get(k, 0)) for k in ("crc_errors", "truncated", "oversize",
                                              "bad_version", "unknown_type", "malformed"))


def describe_response(r: Any) -> str:
    """A decision's response in words: "move 4.0 cm up, rotate 12 deg"."""
    parts = []
    tr = getattr(r, "translation_m", None)
    if tr is not None:
        names = (("right", "left"), ("forward", "back"), ("up", "down"))
        for v, (pos, neg) in zip(tr, names, strict=True):
            if abs(v) >= 0.0005:
                parts.append(f"{abs(v) * 100:.1f} cm {pos if v > 0 else neg}")
        parts = ["move " + ", ".join(parts)] if parts else []
    deg = getattr(r, "rotation_deg", None)
    if deg is not None and getattr(r, "rotation_axis", None) is not None:
        parts.append(f"turn {deg:+.0f} deg")
    return "; ".join(parts) or "no motion"
