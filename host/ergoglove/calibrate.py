"""The guided calibration behind ``ergoglove calibrate`` (docs/calibrate.md).

Two phases, both driven through small interfaces so that tests can run them with a fake
clock and synthetic data instead of a terminal, a glove and a camera:

1. **BNO055**: the sensors' own calibration. :func:`run_bno_calibration` polls the
   CALIB_STAT levels (0-3 per subsystem, both sensors) until every one is 3 or a timeout,
   showing them and what to do next; :func:`store_offsets` then reads the offsets,
   stores them in the glove (SAVE_OFFSETS, both sensors) and on the host.
2. **Postures**: :func:`run_posture_calibration` walks a
   :class:`~ergoglove.ergonomics.calibration.CalibrationProcedure` through its stages:
   instructions, a countdown, the hold window (skeleton + glove) with a live steadiness
   check, then the procedure's verdict, up to ``attempts`` times per stage.

Inputs come from an :class:`Inputs` (``LiveInputs``: a running ``GloveStream`` and a
skeleton source), time from a :class:`Clock`, and everything shown goes to a
:class:`CalibrationUI` (``ergoglove.cli.calibrate`` has the plain and the rich one).
Failures a person or a setup can cause raise :class:`CalibrationError` with one line.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from .device import NackError, save_offsets_file
from .ergonomics import quat
from .ergonomics.angles import CALIBRATION_REFERENCE, skeleton_angles
from .ergonomics.calibration import (
    CalibrationConfig,
    CalibrationProcedure,
    PersonCalibration,
    StageResult,
)
from .ergonomics.skeleton import Arm, Skeleton
from .ergonomics.wrist import relative_orientation
from .protocol import Identify, Offsets, Sensor
from .stream.types import Calibration, GloveSample

__all__ = [
    "INSTRUCTIONS",
    "POSTURES",
    "SENSORS",
    "SUBSYSTEMS",
    "BnoOutcome",
    "BnoStatus",
    "CalibrationError",
    "CalibrationUI",
    "Clock",
    "GloveFrame",
    "Inputs",
    "LiveInputs",
    "Posture",
    "PostureSettings",
    "SavedOffsets",
    "Steadiness",
    "WallClock",
    "offsets_filename",
    "run_bno_calibration",
    "run_posture_calibration",
    "steadiness",
    "store_offsets",
]


class CalibrationError(Exception):
    """The calibration cannot go on; the message is one line for the person."""


# --------------------------------------------------------------------------- time


class Clock(Protocol):
    def now(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class WallClock:
    """``time.monotonic`` and ``time.sleep``."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


# --------------------------------------------------------------------------- inputs


@dataclass(frozen=True, slots=True)
class GloveFrame:
    """One glove sample with both sensors valid: device time (s), quaternions (w,x,y,z)."""

    t: float
    q_hand: tuple[float, float, float, float]
    q_forearm: tuple[float, float, float, float]


SENSORS: tuple[str, ...] = ("hand", "forearm")


class Inputs(Protocol):
    """What the calibration reads. ``poll`` returns what arrived since the last call;
    ``bno_status`` the newest CALIB_STAT per sensor (None: no valid sample yet)."""

    skeleton_spec: str

    def poll(self) -> tuple[list[Skeleton], list[GloveFrame]]: ...

    def bno_status(self) -> Mapping[str, Calibration | None]: ...

    @property
    def skeleton_ended(self) -> bool: ...


class LiveInputs:
    """A running :class:`~ergoglove.stream.GloveStream` and an open skeleton source.

    The source is read on its own thread (a live feed must be drained even while the
    calibration waits, or its queue drops the newest frames); glove samples arrive on the
    stream's reader thread. Both are buffered until :meth:`poll` (bounded: the oldest go
    first, as only the newest matter when nobody polls). A source that fails makes the
    next :meth:`poll` raise :class:`CalibrationError`."""

    def __init__(self, stream: object, source: object, *, skeleton_spec: str = "",
                 buffer: int = 20000) -> None:
        from .skeleton_sources import SkeletonSource
        from .stream import GloveStream

        assert isinstance(stream, GloveStream) and isinstance(source, SkeletonSource)
        self.stream = stream
        self.source = source
        self.skeleton_spec = skeleton_spec or source.spec
        self._lock = threading.Lock()
        self._skeletons: collections.deque[Skeleton] = collections.deque(maxlen=buffer)
        self._glove: collections.deque[GloveFrame] = collections.deque(maxlen=buffer)
        self._status: dict[str, Calibration | None] = dict.fromkeys(SENSORS)
        self.glove_samples = 0
        self.glove_invalid = 0
        self.skeleton_frames = 0
        self._error: str | None = None
        self._stop = threading.Event()
        self._got_glove = threading.Event()
        self._remove = stream.add_sample_callback(self._on_sample)
        self._thread = threading.Thread(target=self._read_skeletons, name="calib-skeleton",
                                        daemon=True)
        self._thread.start()

    def _on_sample(self, s: GloveSample) -> None:
        with self._lock:
            self.glove_samples += 1
            for name, reading in zip(SENSORS, s.sensors, strict=True):
                self._status[name] = reading.calib if reading.valid else None
            if s.hand.valid and s.forearm.valid:
                self._glove.append(GloveFrame(s.device_time, s.hand.quat, s.forearm.quat))
            else:
                self.glove_invalid += 1
        self._got_glove.set()

    def _read_skeletons(self) -> None:
        src = self.source
        try:
            while not self._stop.is_set() and not src.ended:  # type: ignore[attr-defined]
                sk = src.recv(timeout=0.1)  # type: ignore[attr-defined]
                if sk is not None:
                    with self._lock:
                        self._skeletons.append(sk)
                        self.skeleton_frames += 1
        except Exception as e:  # noqa: BLE001 - reported to the caller as one line by poll()
            if not self._stop.is_set():
                with self._lock:
                    self._error = f"skeleton source {self.skeleton_spec}: {e}"

    def wait_for_glove(self, timeout: float) -> bool:
        """True once any sample arrived (within ``timeout`` seconds)."""
        return self._got_glove.wait(timeout)

    def poll(self) -> tuple[list[Skeleton], list[GloveFrame]]:
        with self._lock:
            if self._error is not None:
                raise CalibrationError(self._error)
            sk, gl = list(self._skeletons), list(self._glove)
            self._skeletons.clear()
            self._glove.clear()
        return sk, gl

    def bno_status(self) -> Mapping[str, Calibration | None]:
        with self._lock:
            return dict(self._status)

    @property
    def skeleton_ended(self) -> bool:
        return bool(self.source.ended) and not self._thread.is_alive()  # type: ignore[attr-defined]

    def close(self) -> None:
        self._stop.set()
        self._remove()
        self._thread.join(timeout=1.0)


# --------------------------------------------------------------------------- the UI


class CalibrationUI:
    """What the calibration shows; every method does nothing here (override some)."""

    def message(self, text: str) -> None: ...

    def bno_start(self, timeout_s: float) -> None: ...

    def bno_status(self, status: BnoStatus, elapsed_s: float, timeout_s: float) -> None: ...

    def bno_end(self, outcome: BnoOutcome) -> None: ...

    def offsets_saved(self, saved: SavedOffsets) -> None: ...

    def posture(self, posture: Posture, index: int, total: int, attempt: int,
                attempts: int) -> None: ...

    def countdown(self, seconds_left: int) -> None: ...

    def hold(self, s: Steadiness) -> None: ...

    def stage_result(self, result: StageResult, attempt: int, attempts: int) -> None: ...

    def close(self) -> None: ...


# --------------------------------------------------------------------------- BNO055

SUBSYSTEMS: tuple[str, ...] = ("sys", "gyr", "acc", "mag")
SUBSYSTEM_NAMES: dict[str, str] = {"sys": "system", "gyr": "gyroscope",
                                   "acc": "accelerometer", "mag": "magnetometer"}
INSTRUCTIONS: dict[str, str] = {
    "gyr": "keep the hand and forearm still (rest them on the table) for a few seconds",
    "mag": "move the hand slowly in a figure-eight in the air, turning the wrist",
    "acc": "hold the arm still in about six different orientations (palm up, palm down, "
           "thumb up, thumb down, pointing up, pointing down), a few seconds each",
    "sys": "keep going: the fusion's own level rises with the other three",
}
# The order in which to ask for them: the gyroscope settles in seconds while still, the
# magnetometer with a short figure-eight, the accelerometer needs the most positions.
ORDER: tuple[str, ...] = ("gyr", "mag", "acc", "sys")


@dataclass(frozen=True)
class BnoStatus:
    """CALIB_STAT per sensor (``None``: no valid sample from it yet)."""

    levels: Mapping[str, Calibration | None]

    def level(self, sensor: str, subsystem: str) -> int | None:
        c = self.levels.get(sensor)
        return None if c is None else int(getattr(c, subsystem))

    @property
    def complete(self) -> bool:
        return all(self.level(s, k) == 3 for s in SENSORS for k in SUBSYSTEMS)

    def missing(self) -> list[tuple[str, str, int | None]]:
        """(sensor, subsystem, level) of everything below 3."""
        return [(s, k, self.level(s, k)) for s in SENSORS for k in SUBSYSTEMS
                if self.level(s, k) != 3]

    def next_subsystem(self) -> str | None:
        """The subsystem to work on now (None when complete or no data at all)."""
        missing = {k for s, k, lv in self.missing() if lv is not None}
        return next((k for k in ORDER if k in missing), None)

    def describe_missing(self) -> str:
        parts = []
        for s in SENSORS:
            if self.levels.get(s) is None:
                parts.append(f"{s}: no valid data")
                continue
            low = [f"{k} {self.level(s, k)}" for k in SUBSYSTEMS if self.level(s, k) != 3]
            if low:
                parts.append(f"{s}: {', '.join(low)}")
        return "; ".join(parts)


@dataclass(frozen=True)
class BnoOutcome:
    complete: bool
    elapsed_s: float
    status: BnoStatus


def run_bno_calibration(status: Callable[[], Mapping[str, Calibration | None]], clock: Clock,
                        ui: CalibrationUI, timeout_s: float, *, interval_s: float = 0.1
                        ) -> BnoOutcome:
    """Show the levels every ``interval_s`` until all are 3 or ``timeout_s`` passed."""
    t0 = clock.now()
    ui.bno_start(timeout_s)
    k = 0
    while True:
        st = BnoStatus(dict(status()))
        elapsed = clock.now() - t0
        ui.bno_status(st, elapsed, timeout_s)
        if st.complete or elapsed >= timeout_s - 1e-9:
            out = BnoOutcome(st.complete, elapsed, st)
            ui.bno_end(out)
            return out
        k += 1  # polls on a fixed grid from t0: a slow poll does not shift the rest
        clock.sleep(max(0.0, min(t0 + k * interval_s, t0 + timeout_s) - clock.now()))


class OffsetsDevice(Protocol):
    def read_all_offsets(self) -> dict[Sensor, Offsets]: ...

    def save_offsets(self, sensor: None = None) -> dict[Sensor, Offsets]: ...


@dataclass(frozen=True)
class SavedOffsets:
    read: dict[Sensor, Offsets]  # what READ_OFFSETS returned
    stored: dict[Sensor, Offsets]  # what SAVE_OFFSETS stored (its ACK)
    path: Path  # the host copy


def offsets_filename(identify: Identify | None) -> str:
    """``offsets-<board>.json``: the offsets belong to a glove, not to a person."""
    board = identify.board_name if identify is not None else ""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in board).strip("._")
    return f"offsets-{safe or 'glove'}.json"


def store_offsets(device: OffsetsDevice, path: str | Path,
                  identify: Identify | None = None) -> SavedOffsets:
    """READ_OFFSETS of both sensors, SAVE_OFFSETS of both, and the stored set to
    ``path``. If the glove cannot store them, what the sensors hold is still written to
    ``path`` (so the work is not lost: ``ergoglove offsets write`` loads it later) and a
    :class:`CalibrationError` says so."""
    p = Path(path)
    read = device.read_all_offsets()
    try:
        stored = device.save_offsets(None)
    except NackError as e:
        save_offsets_file(p, read, identify)
        raise CalibrationError(
            f"the glove could not store the offsets ({e}); what the sensors hold was "
            f"written to {p} (`ergoglove offsets write` loads it later)") from e
    save_offsets_file(p, stored, identify)
    return SavedOffsets(read, stored, p)


# --------------------------------------------------------------------------- postures


@dataclass(frozen=True)
class Posture:
    stage: str
    title: str
    instructions: tuple[str, ...]


POSTURES: dict[str, Posture] = {
    "reference": Posture("reference", "the reference posture", (
        "stand upright and look straight ahead",
        "upper arm hanging straight down, close to your side",
        "elbow bent to 90 degrees, forearm pointing straight forward, level",
        "palm facing inwards, parallel to your body's midline (thumb up)",
        "wrist straight, in line with the forearm",
    )),
    "hanging": Posture("hanging", "the arm hanging", (
        "stand upright and look straight ahead",
        "let the arm hang relaxed by your side, elbow straight",
        "palm against the side of your thigh",
    )),
}


@dataclass(frozen=True)
class PostureSettings:
    countdown_s: float = 3.0
    hold_s: float = 3.0
    attempts: int = 3
    poll_s: float = 0.05  # how often the inputs are read
    update_s: float = 0.25  # how often the steadiness check is shown
    frame_timeout_s: float = 5.0  # wait this long for the first skeleton frame

    def __post_init__(self) -> None:
        if not (self.countdown_s >= 0 and math.isfinite(self.countdown_s)):
            raise ValueError("countdown must be >= 0 s")
        if not (self.hold_s > 0 and math.isfinite(self.hold_s)):
            raise ValueError("hold must be > 0 s")
        if self.attempts < 1:
            raise ValueError("attempts must be >= 1")
        if not (self.poll_s > 0 and self.update_s > 0 and self.frame_timeout_s > 0):
            raise ValueError("poll, update and frame timeout must be > 0 s")


@dataclass(frozen=True)
class PostureCheck:
    """One angle of the posture against its target (shown while holding)."""

    name: str
    value: float
    target: str  # e.g. "90 +- 20", "<= 25"
    ok: bool


@dataclass(frozen=True)
class Steadiness:
    """The hold window so far, measured the way the procedure will judge it."""

    stage: str
    elapsed_s: float
    hold_s: float
    frames: int
    samples: int
    joint_std_m: float  # largest std of the arm, neck and torso joints (NaN: too few)
    forearm_spread_deg: float  # largest angle of a forearm IMU sample from their mean
    wrist_spread_deg: float  # same for the hand relative to the forearm (reference only)
    angle_std_deg: float  # larger std of upper-arm flexion and elbow (reference only)
    limits: CalibrationConfig
    posture: tuple[PostureCheck, ...] = ()

    @property
    def joints_ok(self) -> bool:
        return not self.joint_std_m > self.limits.max_joint_std_m

    @property
    def forearm_ok(self) -> bool:
        return not self.forearm_spread_deg > self.limits.max_orientation_spread_deg

    @property
    def wrist_ok(self) -> bool:
        return not self.wrist_spread_deg > self.limits.max_orientation_spread_deg

    @property
    def angles_ok(self) -> bool:
        return not self.angle_std_deg > self.limits.max_angle_std_deg

    @property
    def posture_ok(self) -> bool:
        return all(c.ok for c in self.posture)

    @property
    def has_data(self) -> bool:
        """Enough of both streams to measure anything (two frames, two samples)."""
        return self.frames >= 2 and self.samples >= 2

    @property
    def steady(self) -> bool:
        return (self.has_data and self.joints_ok and self.forearm_ok and self.wrist_ok
                and self.angles_ok)

    @property
    def fraction(self) -> float:
        return min(1.0, self.elapsed_s / self.hold_s) if self.hold_s > 0 else 1.0


def _spread(q: np.ndarray) -> float:
    if q.shape[0] < 2:
        return math.nan
    m = quat.mean(q)
    return float(np.degrees(np.max(quat.angle_between(q, m[None, :]))))


def steadiness(stage: str, skeletons: Sequence[Skeleton], glove: Sequence[GloveFrame],
               arm: Arm, limits: CalibrationConfig, elapsed_s: float, hold_s: float
               ) -> Steadiness:
    """The live check: the same measures and limits as the procedure's ``finish_stage``
    (which stays the judge), so the person sees early what would reject the window."""
    joint_std = angle_std = math.nan
    checks: list[PostureCheck] = []
    if len(skeletons) >= 2:
        first = skeletons[0]
        batch = Skeleton(np.stack([s.positions for s in skeletons]),
                         timestamp=np.array([float(s.timestamp) for s in skeletons]),
                         up=first.up, camera=first.camera, source=first.source)
        joints = [f"{arm}_{j}" for j in ("shoulder", "elbow", "wrist")] + ["neck", "torso"]
        with np.errstate(invalid="ignore"):
            stds = [np.nanstd(batch.joint(j), axis=0) for j in joints]
        vals = [float(np.max(s)) for s in stds if np.all(np.isfinite(s))]
        joint_std = max(vals) if vals else math.nan
        with np.errstate(invalid="ignore", divide="ignore"):
            ang = skeleton_angles(batch, arm)
        checks = _posture_checks(stage, ang, limits)
        if stage == "reference":
            sds = [_nanstd(getattr(ang, n)) for n in ("upper_arm_flexion", "elbow_flexion")]
            angle_std = max(sds)
    forearm = wrist = math.nan
    if glove:
        qf = np.array([g.q_forearm for g in glove], dtype=float)
        qh = np.array([g.q_hand for g in glove], dtype=float)
        forearm = _spread(qf)
        if stage == "reference" and qf.shape[0] >= 2:
            wrist = _spread(relative_orientation(qh, qf))
    return Steadiness(stage, elapsed_s, hold_s, len(skeletons), len(glove), joint_std,
                      forearm, wrist, angle_std, limits, tuple(checks))


def _nanmedian(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if a.size else math.nan


def _nanstd(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.std(a)) if a.size >= 2 else math.nan


def _posture_checks(stage: str, ang: object, c: CalibrationConfig) -> list[PostureCheck]:
    out: list[PostureCheck] = []
    if stage == "reference":
        tol = c.posture_tolerance_deg
        for n in ("upper_arm_flexion", "upper_arm_abduction", "elbow_flexion",
                  "forearm_lateral"):
            v = _nanmedian(getattr(ang, n))
            ref = CALIBRATION_REFERENCE[n]
            out.append(PostureCheck(n, v, f"{ref:.0f} +- {tol:.0f}",
                                    math.isfinite(v) and abs(v - ref) <= tol))
    else:
        for n, limit in (("upper_arm_elevation", c.hanging_max_elevation_deg),
                         ("elbow_flexion", c.hanging_max_elbow_deg)):
            v = _nanmedian(getattr(ang, n))
            out.append(PostureCheck(n, v, f"<= {limit:.0f}", math.isfinite(v) and v <= limit))
    return out


def _ended(spec: str) -> str:
    return (f"no skeleton frames: {spec} ended (a recorded file is read at once unless "
            "replayed in real time, e.g. file:frames.jsonl?speed=1)")


def _wait_first_frame(inputs: Inputs, clock: Clock, settings: PostureSettings) -> None:
    deadline = clock.now() + settings.frame_timeout_s
    while True:
        sk, _ = inputs.poll()
        if sk:
            return
        if inputs.skeleton_ended:
            raise CalibrationError(_ended(inputs.skeleton_spec))
        if clock.now() >= deadline:
            raise CalibrationError(
                f"no skeleton frames from {inputs.skeleton_spec} within "
                f"{settings.frame_timeout_s:g} s (is the camera tracking the person?)")
        clock.sleep(settings.poll_s)


def _countdown(inputs: Inputs, clock: Clock, ui: CalibrationUI, seconds: float,
               poll_s: float) -> None:
    end = clock.now() + seconds
    shown: int | None = None
    while (left := end - clock.now()) > 1e-9:
        n = math.ceil(left - 1e-9)
        if n != shown:
            ui.countdown(n)
            shown = n
        inputs.poll()  # moving into the posture: not part of any window
        clock.sleep(min(poll_s, left))


def _hold(procedure: CalibrationProcedure, inputs: Inputs, clock: Clock, ui: CalibrationUI,
          settings: PostureSettings) -> Steadiness:
    stage = procedure.stage
    assert stage is not None
    inputs.poll()  # drop what came during the countdown's last poll interval
    start = clock.now()
    end = start + settings.hold_s
    skeletons: list[Skeleton] = []
    glove: list[GloveFrame] = []
    next_update = start
    while True:
        now = clock.now()
        sk, gl = inputs.poll()
        for s in sk:
            procedure.add_skeleton(s)
        for g in gl:
            procedure.add_glove(g.t, g.q_hand, g.q_forearm)
        skeletons += sk
        glove += gl
        done = now >= end - 1e-9
        if done or now >= next_update - 1e-9:
            st = steadiness(stage, skeletons, glove, procedure.arm, procedure.config,
                            settings.hold_s if done else now - start, settings.hold_s)
            ui.hold(st)
            while next_update <= now + 1e-9:  # on a fixed grid: no drift, no bursts
                next_update += settings.update_s
        if done:
            break
        clock.sleep(min(settings.poll_s, end - now))
    if not skeletons:
        if inputs.skeleton_ended:
            raise CalibrationError(_ended(inputs.skeleton_spec))
        raise CalibrationError(f"no skeleton frames from {inputs.skeleton_spec} during the "
                               f"{settings.hold_s:g} s hold")
    if not glove:
        raise CalibrationError(f"no glove samples with both sensors valid during the "
                               f"{settings.hold_s:g} s hold")
    return st


def run_posture_calibration(procedure: CalibrationProcedure, inputs: Inputs, clock: Clock,
                            ui: CalibrationUI, settings: PostureSettings | None = None
                            ) -> PersonCalibration:
    """Every stage of ``procedure`` until accepted (at most ``attempts`` tries each)."""
    cfg = settings or PostureSettings()
    _wait_first_frame(inputs, clock, cfg)
    stages = procedure.STAGES
    while (stage := procedure.stage) is not None:
        posture = POSTURES[stage]
        result: StageResult | None = None
        for attempt in range(1, cfg.attempts + 1):
            ui.posture(posture, stages.index(stage) + 1, len(stages), attempt, cfg.attempts)
            _countdown(inputs, clock, ui, cfg.countdown_s, cfg.poll_s)
            _hold(procedure, inputs, clock, ui, cfg)
            result = procedure.finish_stage()
            ui.stage_result(result, attempt, cfg.attempts)
            if result.accepted:
                break
        else:
            assert result is not None
            raise CalibrationError(
                f"{posture.title} ({stage}) rejected {cfg.attempts} time"
                f"{'s' if cfg.attempts > 1 else ''}; last: {result.reason}")
    return procedure.result()

