"""The closed loop: sensors -> angles -> RULA -> assistant -> robot -> workpiece -> worker.

One clock for everything: the loop's time ``t`` (s) *is* the robot's clock (``robot.now()``),
advanced by stepping the robot, so command stamps are data times on the robot's clock.
It runs simulated (as fast as the machine allows) or paced to the wall clock
(``realtime=True``, the live demo; with a ``UdpGloveLink`` the glove data then come from
the glove-sim firmware over its serial pty instead of the in-process codec).

Per block of ``block_s`` (at most the worker's reaction delay, see ``sim/worker.py``):
the sensors are simulated for the whole block, then every camera frame and glove sample
is handled in time order: the robot is stepped up to its instant, the scorer gets the
input, the assistant the scored frame, and a decision becomes a robot move (through
``RobotInterface`` only). At each camera frame the worker looks at the target again, so
they follow it while the robot moves it.

Safety (on top of the assistant's and the robot's own checks):
- a decision is sent with the stamp of the frame it came from: the robot refuses stale
  data and holds;
- a refused move cancels the decision (``assistant.cancel``);
- watchdog: if no *valid* scored frame arrived for ``watchdog_s`` or the glove went
  silent for as long, a move in progress is stopped and its decision cancelled - the
  robot never keeps moving on data that stopped coming;
- nothing moves the robot but ``move_workpiece`` and ``stop``.

``score_at="camera"`` scores at the camera's rate (the latest glove sample is pushed just
before each skeleton frame); ``"glove"`` scores every glove sample as well.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from .assistant import Assistant, AssistantConfig, Decision
from .ergonomics.calibration import CalibrationProcedure, PersonCalibration, StageResult
from .ergonomics.filters import OneEuroConfig
from .ergonomics.scoring import DEFAULT_SMOOTHING, ArmFrame, ScoringConfig, StreamScorer
from .ergonomics.skeleton import Skeleton
from .robot.baxter_robot import BaxterRobot
from .robot.interface import MoveResult, MoveState
from .sim.arm import NEUTRAL
from .sim.sensors import GloveReading, SensorSuite, UdpGloveLink
from .sim.worker import HANGING

FloatArray = npt.NDArray[np.float64]

__all__ = ["ClosedLoop", "LoopConfig", "ResponseRecord"]


@dataclass(frozen=True)
class LoopConfig:
    assisted: bool = True  # False: the robot holds the workpiece still (human-only)
    dt_s: float = 0.01  # robot control step while it moves
    block_s: float = 0.2  # sensors simulated ahead (<= the worker's reaction delay)
    score_at: Literal["camera", "glove"] = "camera"
    score: bool = True  # False: sensors and robot only (benchmark baseline)
    scoring: ScoringConfig = field(default_factory=ScoringConfig)
    smoothing: OneEuroConfig | None = DEFAULT_SMOOTHING
    assistant: AssistantConfig = field(default_factory=AssistantConfig)
    watchdog_s: float = 0.25
    show_score: bool = True  # the RULA card on the robot's head screen
    calibration_hold_s: float = 3.0
    calibration_attempts: int = 4
    realtime: bool = False

    def __post_init__(self) -> None:
        if not (0.001 <= self.dt_s <= 0.05):
            raise ValueError("dt_s must be 1..50 ms")
        if not (self.dt_s <= self.block_s <= 0.5):
            raise ValueError("block_s must be between dt_s and 0.5 s")
        if self.score_at not in ("camera", "glove"):
            raise ValueError("score_at must be 'camera' or 'glove'")
        if self.watchdog_s <= 0 or self.calibration_hold_s <= 0 or self.calibration_attempts < 1:
            raise ValueError("watchdog, calibration hold and attempts must be positive")


@dataclass
class ResponseRecord:
    """One assistant decision and what the robot made of it."""

    decision: Decision
    t_decision: float  # loop time when it was issued (= command time)
    onset_t: float  # first frame at or above the threshold that led to it
    accepted: bool
    reasons: tuple[str, ...]
    translation_body: FloatArray
    rotation_body: FloatArray
    planned_duration_s: float
    transient_s: float
    t_first_motion: float | None = None
    t_done: float | None = None
    outcome: str = "pending"  # done | stopped | refused | watchdog | pending

    @property
    def latency_s(self) -> float:
        """First non-ergonomic frame to the robot's first motion, minus the transient
        filter (the time the assistant must wait by design)."""
        if self.t_first_motion is None:
            return math.nan
        return self.t_first_motion - self.onset_t - self.transient_s


@dataclass
class _Frames:
    t: list[float] = field(default_factory=list)
    score: list[int] = field(default_factory=list)
    valid: list[bool] = field(default_factory=list)
    problems: list[int] = field(default_factory=list)


class ClosedLoop:
    """The loop for one worker and one robot. Call :meth:`calibrate` first, then
    :meth:`set_target` and :meth:`advance` / :meth:`run_until`."""

    def __init__(self, robot: BaxterRobot, sensors: SensorSuite,
                 config: LoopConfig | None = None, *, person_id: str = "p01",
                 glove_link: UdpGloveLink | None = None) -> None:
        self.config = cfg = config or LoopConfig()
        self.robot = robot
        self.sensors = sensors
        self.worker = sensors.worker
        self.person_id = person_id
        self.link = glove_link
        if cfg.block_s > self.worker.motion.reaction_delay_s + 1e-9:
            raise ValueError("block_s must not exceed the worker's reaction delay (causality)")
        self.calibration: PersonCalibration | None = None
        self.scorer: StreamScorer | None = None
        self.assistant: Assistant | None = None
        self.frames = _Frames()
        self.responses: list[ResponseRecord] = []
        self.stage_results: list[StageResult] = []
        self.events: list[tuple[float, str]] = []
        self.target: str | None = None
        self._latest_glove: GloveReading | None = None
        self._pushed_glove_t = -math.inf
        self._last_valid_t = -math.inf
        self._above_since: float | None = None
        self._target_dirty = True
        self._wall0: float | None = None
        self._calib_sink: CalibrationProcedure | None = None
        self.ticks = 0

    # ------------------------------------------------------------------ clock

    @property
    def t(self) -> float:
        return self.robot.now()

    def _step_robot_to(self, te: float) -> None:
        robot = self.robot
        while robot.now() < te - 1e-12:
            if robot.is_moving():
                robot.step(min(self.config.dt_s, te - robot.now()))
                self._target_dirty = True
                self._check_robot()
            else:
                robot.step(te - robot.now())
            self.ticks += 1

    def _check_robot(self) -> None:
        a = self.assistant
        if a is None or a.executing is None or self.robot.is_moving():
            return
        rec = self.responses[-1] if self.responses else None
        state = self.robot.state
        if rec is not None and rec.decision.id == a.executing.id and rec.t_done is None:
            rec.t_done = self.robot.now()
            rec.outcome = "done" if state == MoveState.DONE else "stopped"
        if state == MoveState.DONE:
            a.done(a.executing.id)
        else:
            a.cancel(a.executing.id)

    # ------------------------------------------------------------------ targets

    def target_world(self, name: str) -> tuple[FloatArray, FloatArray]:
        tg = self.robot.workpiece_pose().targets_base[name]
        return tg.point, tg.normal

    def set_target(self, name: str) -> None:
        """Show the worker a new target (they reach for it after their reaction delay)."""
        p, n = self.target_world(name)
        self.target = name
        self.worker.reach(self.t, name, p, n)
        self._target_dirty = False

    def _observe(self, t: float) -> None:
        if self.target is None or not self._target_dirty:
            return
        p, n = self.target_world(self.target)
        self.worker.observe(t, p, n)
        if not self.robot.is_moving():
            self._target_dirty = False

    # ------------------------------------------------------------------ calibration

    def calibrate(self) -> PersonCalibration:
        """The worker takes the calibration postures; the pipeline calibrates from the
        sensors exactly as with a person (stages "reference", then "hanging")."""
        cfg = self.config
        proc = CalibrationProcedure(self.person_id, self.worker.person.arm)
        postures = {"reference": NEUTRAL, "hanging": HANGING}
        attempts = 0
        while proc.stage is not None:
            attempts += 1
            if attempts > cfg.calibration_attempts * len(proc.STAGES):
                raise RuntimeError(f"calibration failed: {[r.reason for r in self.stage_results]}")
            stage = proc.stage
            self.worker.adopt(self.t, postures[stage], still=True)
            self.advance(max(self.t, self.worker.moving_until()) + 0.5)
            self._calib_sink = proc
            self.advance(self.t + cfg.calibration_hold_s)
            self._calib_sink = None
            res = proc.finish_stage()
            self.stage_results.append(res)
            self.events.append((self.t, f"calibration {stage}: {res.reason}"))
        cal = proc.result()
        self.start_scoring(cal)
        return cal

    def start_scoring(self, calibration: PersonCalibration) -> None:
        cfg = self.config
        self.calibration = calibration
        if cfg.score:
            self.scorer = StreamScorer(calibration, cfg.scoring, smoothing=cfg.smoothing)
            self.assistant = Assistant(calibration, cfg.assistant) if cfg.assisted else None

    # ------------------------------------------------------------------ running

    def run_until(self, done: Callable[[ClosedLoop], bool], t_max: float) -> bool:
        """Advance block by block until ``done(loop)`` or time ``t_max``; True if done."""
        while self.t < t_max - 1e-9:
            if done(self):
                return True
            self.advance(min(self.t + self.config.block_s, t_max))
        return done(self)

    def advance(self, t_end: float) -> None:
        """Run the loop up to ``t_end``."""
        bs = self.config.block_s
        while self.t < t_end - 1e-9:
            self._block(self.t, min(self.t + bs, t_end))

    def _block(self, t0: float, t1: float) -> None:
        if self.config.realtime:
            self._pace(t0)
        if self.link is None:
            skeletons, readings, times, q = self.sensors.block(t0, t1)
        else:
            skeletons, readings, times, q = self._block_live(t0, t1)
        events: list[tuple[float, int, Skeleton | GloveReading]] = [
            (float(s.timestamp), 1, s) for s in skeletons]
        events += [(r.t, 0, r) for r in readings]
        events.sort(key=lambda e: (e[0], e[1]))
        for te, kind, item in events:
            self._step_robot_to(te)
            if kind == 0:
                assert isinstance(item, GloveReading)
                self._on_glove(item)
            else:
                assert isinstance(item, Skeleton)
                self._on_skeleton(item)
            self._watchdog()
        self._step_robot_to(t1)
        self._watchdog()
        self.worker.fold(t1)

    def _pace(self, t0: float) -> None:
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0 = now - t0
        ahead = (self._wall0 + t0) - now
        if ahead > 0:
            time.sleep(ahead)

    def _block_live(self, t0: float, t1: float
                    ) -> tuple[list[Skeleton], list[GloveReading], FloatArray, FloatArray]:
        """Live glove: send this block's orientations to glove-sim, read its stream."""
        assert self.link is not None
        s = self.sensors
        saved = s.glove.sample_times
        s.glove.sample_times = lambda a, b: np.zeros(0)  # type: ignore[method-assign]
        try:
            skeletons, _, times, q = s.block(t0, t1)
        finally:
            s.glove.sample_times = saved  # type: ignore[method-assign]
        from .sim.arm import segment_frames

        if times.size:
            _, _, _, _, r_fa, r_hand = segment_frames(self.worker.geometry, q[-1:])
            qh, qf = s.glove.orientations(r_fa, r_hand)
            self.link.send(qh[0], qf[0])
        readings: list[GloveReading] = []
        latest = self.link.latest()
        if latest is not None and self._wall0 is not None:
            t_host = latest[0] - self._wall0
            if t_host > self._pushed_glove_t and t_host <= t1:
                readings.append(GloveReading(max(t_host, t0), latest[1], latest[2], -1))
        return skeletons, readings, times, q

    # ------------------------------------------------------------------ inputs

    def _on_glove(self, r: GloveReading) -> None:
        self._latest_glove = r
        if self._calib_sink is not None:
            self._calib_sink.add_glove(r.t, r.q_hand, r.q_forearm)
            return
        if self.scorer is not None and self.config.score_at == "glove":
            self._pushed_glove_t = r.t
            self._handle(self.scorer.push_glove(r.t, r.q_hand, r.q_forearm))

    def _on_skeleton(self, sk: Skeleton) -> None:
        t = float(sk.timestamp)
        self._observe(t)
        if self._calib_sink is not None:
            self._calib_sink.add_skeleton(sk)
            return
        if self.scorer is None:
            return
        g = self._latest_glove
        if self.config.score_at == "camera" and g is not None and g.t > self._pushed_glove_t:
            self._pushed_glove_t = g.t
            self.scorer.push_glove(g.t, g.q_hand, g.q_forearm)
        self._handle(self.scorer.push_skeleton(sk))

    def _handle(self, frame: ArmFrame) -> None:
        f = self.frames
        now = self.t
        f.t.append(frame.t)
        f.score.append(frame.arm_score)
        f.valid.append(frame.valid)
        f.problems.append(int(frame.problems))
        if self.config.show_score:
            self.robot.display_score(frame.arm_score if frame.valid else None)
        if frame.valid:
            self._last_valid_t = frame.t
        a = self.assistant
        if a is None:
            return
        th = a.config.threshold
        was_executing = a.executing is not None
        if frame.valid and frame.arm_score >= th and not was_executing:
            if self._above_since is None:
                self._above_since = frame.t
        elif not was_executing:
            self._above_since = None
        d = a.update(frame, now)
        if d is not None:
            self._command(d)

    def _command(self, d: Decision) -> None:
        a = self.assistant
        assert a is not None
        r = d.response
        t = np.zeros(3) if r.translation_m is None else np.asarray(r.translation_m, float)
        rot = None
        pivot = None
        if r.rotation_axis is not None and r.rotation_deg is not None:
            rot = np.asarray(r.rotation_axis, float) * math.radians(r.rotation_deg)
            if self.target is not None:
                pivot = self.robot.workpiece_pose().targets_body[self.target].point
        res: MoveResult = self.robot.move_workpiece(t, rot, pivot_body=pivot, stamp=d.t)
        onset = self._above_since if self._above_since is not None else d.t
        rec = ResponseRecord(
            decision=d, t_decision=self.t, onset_t=onset, accepted=res.accepted,
            reasons=res.reasons, translation_body=res.translation_body,
            rotation_body=res.rotation_body, planned_duration_s=res.planned_duration_s,
            transient_s=a.config.transient_s,
        )
        self.responses.append(rec)
        self._above_since = None
        if not res.accepted:
            rec.outcome = "refused"
            a.cancel(d.id)
            self.events.append((self.t, f"refused decision {d.id}: {'; '.join(res.reasons)}"))
            return
        rec.t_first_motion = self.t  # the move starts with the next control step
        self._target_dirty = True
        if not self.robot.is_moving():
            rec.t_done = self.t
            rec.outcome = "done"
            a.done(d.id)

    def _watchdog(self) -> None:
        if not self.robot.is_moving() or self._calib_sink is not None:
            return
        now = self.t
        g = self._latest_glove
        glove_age = math.inf if g is None else now - g.t
        if now - self._last_valid_t > self.config.watchdog_s or glove_age > self.config.watchdog_s:
            self.robot.stop()
            a = self.assistant
            why = (f"watchdog: last valid frame {now - self._last_valid_t:.2f} s ago, "
                   f"glove {glove_age:.2f} s ago")
            self.events.append((now, why))
            if a is not None and a.executing is not None:
                if self.responses and self.responses[-1].decision.id == a.executing.id:
                    self.responses[-1].outcome = "watchdog"
                    self.responses[-1].t_done = now
                a.cancel(a.executing.id)

    # ------------------------------------------------------------------ results

    def frame_arrays(self) -> tuple[FloatArray, npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        f = self.frames
        return (np.asarray(f.t, float), np.asarray(f.score, np.int64),
                np.asarray(f.valid, bool))
