"""The closed loop: sensors -> angles -> RULA -> assistant -> robot -> workpiece -> worker.

One clock for everything: the loop's time ``t`` (s) is the robot's clock (``robot.now()``),
so command stamps are data times on the robot's clock. The robot's controller ticks at its
own control rate (``dt_s``) while it moves and lags the loop by less than a tick; while it
holds it is not stepped until it is needed (a command, a block's end), where its clock is
brought up to the loop's - so a command is judged at the instant it is sent.
It runs simulated (as fast as the machine allows) or paced to the wall clock
(``realtime=True``, the live demo; with a ``UdpGloveLink`` the glove data then come from
the glove-sim firmware over its serial pty instead of the in-process codec).

Live (with a ``glove_link``): the glove's raw bytes and the camera frames go through a
``recording.Session`` - the one path of ``record``/``replay`` - so scores and decisions
come from ``pipeline.Pipeline`` on the inputs' timestamps only, and the recording the
session writes (``sink_factory``) replays exactly. The simulated run keeps its own
scorer and assistant (the study's numbers, scored at the camera's rate, stay as they
were). Session time is the loop's time: monotonic seconds minus the loop's wall origin.

Per block of ``block_s`` (at most the worker's reaction delay, see ``sim/worker.py``):
the sensors are simulated for the whole block, then every camera frame and glove sample
is handled in time order: the robot runs its control ticks up to its instant, the scorer gets the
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
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from .assistant import Assistant, AssistantConfig, Decision
from .assistant.causes import PRIORITY, Cause, active_causes_scalar
from .ergonomics.calibration import CalibrationProcedure, PersonCalibration, StageResult
from .ergonomics.filters import OneEuroConfig
from .ergonomics.scoring import DEFAULT_SMOOTHING, ArmFrame, ScoringConfig, StreamScorer
from .ergonomics.skeleton import Skeleton
from .robot.interface import MoveResult, MoveState, RobotInterface
from .robot.safety import IssueCode
from .sim.arm import NEUTRAL
from .sim.reach import ToolNormal
from .sim.sensors import GloveReading, SensorSuite, UdpGloveLink
from .sim.worker import HANGING

# how long a late loop lets a free-running robot run its control loop at an event
FREE_RUNNING_SLICE_S = 1e-4

if TYPE_CHECKING:
    from .pipeline import Pipeline, Step
    from .protocol import Identify
    from .recording.session import GloveDecoder, Session, Sink

FloatArray = npt.NDArray[np.float64]

__all__ = ["CHAIN_MAX_STEPS", "FIRST_MOTION_RAD", "ClosedLoop", "LoopConfig",
           "ResponseRecord"]

# One decision's response is carried out as a chain of bounded moves (the robot bounds
# each to 0.15 m): at most this many. A response is below ~0.5 m and 90 deg, so 8 steps of
# 0.15 m cover it with room; a chain that has not converged by then is cut (reported).
CHAIN_MAX_STEPS = 8  # LoopConfig.chain_max_steps' default
# Clamps by which the robot only bounds the size of one step: the rest can follow in a
# further, freshly checked step. A workspace clamp or a cut path ends the chain.
_STEP_BOUNDS = frozenset({IssueCode.DISPLACEMENT_CLAMPED, IssueCode.TRANSLATION_CLAMPED,
                          IssueCode.ROTATION_CLAMPED})
_CHAIN_ENDS = frozenset({IssueCode.WORKSPACE_CLAMPED, IssueCode.PATH_TRUNCATED})

# A joint that moved this far has moved (0.1 mrad: far below a response's motion, above
# the IK's settling jitter of a holding arm).
FIRST_MOTION_RAD = 1e-4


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
    # The simulated glove through the bytes: SAMPLE frames -> recording.Session
    # (Receiver, SampleTracker) -> Pipeline (GloveClock fits the unknown offset and the
    # drift), scored by the one Pipeline of live, demo and replay. False: the old
    # in-process decoder with the clock known exactly (kept for comparison).
    wire: bool = True
    # --arm (issue 12, docs/ergonomics.md): None scores the calibrated arm alone, the
    # study's choice (its worker works with the glove's arm; the second arm would cost
    # it ~14 % of its speed); the demo passes its --arm (default auto: both arms)
    arm: str | None = None
    # One decision's response as a chain of bounded steps (see ``CHAIN_MAX_STEPS``): 1 is
    # one move per decision, whatever the robot cut. ``chain_rotations``: turns too (the
    # wrist's causes 5 and 6), else translations only.
    chain_max_steps: int = CHAIN_MAX_STEPS
    chain_rotations: bool = False
    # Turns (the wrist's causes 5, 6) chained with every later step re-judged on fresh
    # data instead of sending what is left of the first ask: once the robot has finished
    # a step and the wrist has settled (neither angle drifting more than
    # ``chain_settle_deg`` over ``chain_settle_s``: ``_drift``; at most
    # ``chain_settle_max_s``, else the chain stops), the
    # assistant answers the same cause again on that frame (``Assistant.rejudge``). The
    # chain ends when the cause no longer holds there (inside its hold window); each
    # step is bounded and judged by the robot's safety layer like any move. The person
    # re-plans the arm after each move, so the first ask's remainder is not what is left
    # to do (docs/experiment.md, "Turns re-judged on fresh data"). On by default: the
    # study measures what the live tools and the demo run.
    chain_rejudge_turns: bool = True
    chain_settle_s: float = 0.5
    chain_settle_deg: float = 1.0
    chain_settle_max_s: float = 3.0

    def __post_init__(self) -> None:
        if not (0.001 <= self.dt_s <= 0.05):
            raise ValueError("dt_s must be 1..50 ms")
        if not (self.dt_s <= self.block_s <= 0.5):
            raise ValueError("block_s must be between dt_s and 0.5 s")
        if not 1 <= self.chain_max_steps <= 20:
            raise ValueError("chain_max_steps must be 1..20")
        if not (0.0 < self.chain_settle_s <= self.chain_settle_max_s <= 10.0
                and 0.0 < self.chain_settle_deg <= 10.0):
            raise ValueError("chain_settle_s must be in (0, chain_settle_max_s], "
                             "chain_settle_max_s <= 10 s and chain_settle_deg in (0, 10]")
        if self.score_at not in ("camera", "glove"):
            raise ValueError("score_at must be 'camera' or 'glove'")
        if self.watchdog_s <= 0 or self.calibration_hold_s <= 0 or self.calibration_attempts < 1:
            raise ValueError("watchdog, calibration hold and attempts must be positive")
        if self.arm is not None:
            from .ergonomics.arms import parse_arm_choice
            parse_arm_choice(self.arm)


@dataclass
class ResponseRecord:
    """One assistant decision and what the robot made of it."""

    decision: Decision
    t_decision: float  # loop time when it was issued (= command time)
    onset_t: float  # the assistant's activation onset (score at the threshold) behind it
    accepted: bool
    reasons: tuple[str, ...]
    translation_body: FloatArray
    rotation_body: FloatArray
    planned_duration_s: float
    transient_s: float
    t_first_motion: float | None = None  # robot time a joint first moved (see loop doc)
    t_done: float | None = None
    outcome: str = "pending"  # done | stopped | refused | watchdog | pending
    steps: int = 1  # bounded moves the robot made of it (see ``CHAIN_MAX_STEPS``)

    @property
    def latency_s(self) -> float:
        """Data time of the first frame outside the window to the robot's first joint
        motion (its own trajectory), minus the transient filter (the time the assistant
        must wait by design). Everything on the loop's one clock (the robot's)."""
        if self.t_first_motion is None:
            return math.nan
        return self.t_first_motion - self.onset_t - self.transient_s


@dataclass
class _Frames:
    t: list[float] = field(default_factory=list)
    score: list[int] = field(default_factory=list)
    valid: list[bool] = field(default_factory=list)
    problems: list[int] = field(default_factory=list)


@dataclass
class _Chain:
    """What is left of a decision's response after the steps so far (body frame)."""

    decision: Decision
    record: ResponseRecord
    target: str | None  # the worker's target when it was issued
    at_target: bool  # the rotation's pivot: that target as it is now; False: box centre
    translation: FloatArray  # still to do
    rotvec: FloatArray  # still to do (one axis: the steps' turns add up)
    reasons: list[str] = field(default_factory=list)  # every step's, in order
    # ``LoopConfig.chain_rejudge_turns``: the next step comes from fresh data, once the
    # wrist has settled after the robot's step (``wait_from``: loop time it finished)
    rejudge: bool = False
    wait_from: float | None = None
    settle: deque[tuple[float, float, float]] = field(default_factory=deque)
    last: bool = False  # a step the workspace or the path cut: nothing may follow


def _drift(samples: deque[tuple[float, float, float]], k: int) -> float:
    """How far column ``k`` moved over ``samples`` (deg): the difference of the means of
    its later and earlier halves - a trend, where the range would be the glove's noise
    and the postural sway (2-3 deg over 0.5 s on a still wrist in the study)."""
    n = len(samples) // 2
    if n == 0:
        return math.inf
    first = sum(v[k] for v in list(samples)[:n]) / n
    second = sum(v[k] for v in list(samples)[-n:]) / n
    return abs(second - first)


def _chain_stop_reason(frame: ArmFrame | None, d: Decision, config: AssistantConfig
                       ) -> str | None:
    """Why the next step of ``d``'s response must not be sent on ``frame`` (None: it may):
    NaN or implausible angles, or a cause that did not hold when ``d`` was issued."""
    if frame is None or not frame.valid:
        return "no valid frame"
    a, w = frame.angles, frame.wrist
    vals = (float(a["upper_arm_flexion"]), float(a["upper_arm_abduction"]),
            float(a["elbow_flexion"]), float(a["forearm_lateral"]),
            float(w.flexion), float(w.sagittal_up))
    if not all(math.isfinite(v) and abs(v) <= 360.0 for v in vals[:4]):
        return f"implausible arm angles {vals[:4]}"
    active = active_causes_scalar(*vals, config.window)
    new = [c for c in PRIORITY if active[int(c) - 1] and c != d.cause
           and c not in d.why.active_causes]
    if new:
        return "a new cause: " + ", ".join(Cause(c).name for c in new)
    return None


class ClosedLoop:
    """The loop for one worker and one robot. Call :meth:`calibrate` first, then
    :meth:`set_target` and :meth:`advance` / :meth:`run_until`."""

    def __init__(self, robot: RobotInterface, sensors: SensorSuite,
                 config: LoopConfig | None = None, *, person_id: str = "p01",
                 glove_link: UdpGloveLink | None = None,
                 sink_factory: Callable[[Pipeline], Sink | None] | None = None,
                 tap: Any = None, on_step: Callable[[Step], None] | None = None) -> None:
        self.config = cfg = config or LoopConfig()
        self.robot = robot
        # Loop time is robot time since the loop began: 0 for the simulated Baxter (its clock
        # starts at 0), and a real robot's ROS time (~1.7e9 s) is brought to the simulated
        # world's origin. Stamps sent to the robot are converted back (robot/live.py does
        # the same for monitor).
        self._robot_t0 = float(robot.now())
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
        self.would_fire: list[Decision] = []  # human-only: decisions not sent to the robot
        self.stage_results: list[StageResult] = []
        self.events: list[tuple[float, str]] = []
        self.target: str | None = None
        self._latest_glove: GloveReading | None = None
        self._pushed_glove_t = -math.inf
        self._last_valid_t = -math.inf
        self._last_frame: ArmFrame | None = None
        self._chain: _Chain | None = None
        self._target_dirty = True
        self._wall0: float | None = None
        self._calib_sink: CalibrationProcedure | None = None
        self.ticks = 0
        self._clock = 0.0  # loop time (see ``t``)
        self._keepalive: deque[float] = deque()  # valid frames' stamps the robot has not seen
        # Live path (glove_link): see the module doc.
        self.sink_factory = sink_factory
        self.tap = tap  # sees every decoded sample (e.g. the monitor), before and after
        self.on_step = on_step
        self.pipeline: Pipeline | None = None
        self.session: Session | None = None
        self._pre: GloveDecoder | None = None  # decodes the link until the session starts
        self._pre_clock: Any = None
        self._last_glove_t = -math.inf
        self._finished: list[tuple[int, bool]] = []
        self._awaiting_motion: ResponseRecord | None = None
        self._q_at_command: FloatArray | None = None
        self._in_step = False
        self._in_flight: list[tuple[float, bytes]] = []  # simulated bytes not yet arrived
        self._live_in: list[tuple[float, bytes]] = []  # live bytes the loop has not reached
        self._live_sk: list[Skeleton] = []  # the live block's camera frames not yet handled
        if glove_link is not None and not cfg.realtime:
            raise ValueError("a live glove link needs realtime=True")
        if glove_link is not None or cfg.wire:
            from .pipeline import GloveClock
            from .recording.session import GloveDecoder

            self._pre = GloveDecoder()
            self._pre_clock = GloveClock()

    # ------------------------------------------------------------------ clock

    @property
    def t(self) -> float:
        """The loop's time: the latest input handled or block end, on the robot's clock
        since the loop began. The robot's controller lags it by less than one control step
        (see ``_step_robot_to``)."""
        return max(self._clock, self._robot_t())

    def _robot_t(self) -> float:
        """The robot's clock in loop time (a real robot's ROS time less its value at start)."""
        return self.robot.now() - self._robot_t0

    def _step_robot_to(self, te: float) -> None:
        """Bring the loop's time to ``te``. The robot's controller ticks at its own
        control rate (``dt_s``, baxter_interface's 100 Hz) while it moves - inputs that
        arrive between two ticks are seen at the next one, as a real controller sees the
        messages queued between its cycles - and does not tick at all while it holds
        (nothing changes; its clock catches up when it is next needed: ``_sync_robot``).
        Stepping it at every input's instant cost more than all the scoring."""
        if te > self._clock:
            self._clock = te
        robot = self.robot
        if robot.free_running:
            # A robot on its own clock (a real Baxter): stepping it blocks while its clock
            # runs. If the loop is already past ``te`` it is late, yet the robot's control
            # loop still gets its due ticks (it ticks at its own period, not per call; one
            # short step blocks ~0.1 ms).
            if self._robot_t() >= te:
                te = self._robot_t() + FREE_RUNNING_SLICE_S
            while (left := te - self._robot_t()) > 1e-12:  # read once: the clock moves on
                self._deliver_keepalive(self._robot_t())
                if robot.is_moving():
                    robot.step(min(self.config.dt_s, left))
                    self._target_dirty = True
                    self._first_motion()
                    self._check_robot()
                else:
                    robot.step(left)
                self.ticks += 1
            return
        dt = self.config.dt_s
        while robot.is_moving() and self._robot_t() + dt <= te + 1e-9:
            self._deliver_keepalive(self._robot_t())
            robot.step(dt)
            self.ticks += 1
            self._target_dirty = True
            self._first_motion()
            self._check_robot()

    def _sync_robot(self) -> None:
        """The robot's clock up to the loop's (before a command, at a block's end), with
        the data stamps it has been sent meanwhile."""
        robot = self.robot
        if robot.is_moving() or robot.free_running:
            self._step_robot_to(self._clock)  # the ticks that are due
        gap = self._clock - self._robot_t()
        if gap > 1e-12 and not robot.free_running:
            moving = robot.is_moving()
            robot.step(gap)  # holding: one step of any length is exact
            self.ticks += 1
            if moving:
                self._target_dirty = True
                self._first_motion()
                self._check_robot()
        self._deliver_keepalive(self._robot_t())

    def _deliver_keepalive(self, upto: float) -> None:
        """Feed the robot's data watchdog the newest valid frame's stamp it can have
        received by ``upto`` (loop time; sent on the robot's clock: a stamp ahead of it
        would be refused)."""
        k = self._keepalive
        if not k or k[0] > upto + 1e-12:
            return
        newest = k.popleft()
        while k and k[0] <= upto + 1e-12:
            newest = k.popleft()
        self.robot.keepalive(newest + self._robot_t0)

    def _joints(self) -> FloatArray | None:
        """The holding arm's measured joint angles (rad), where the robot exposes them
        (``baxter_interface.Limb``: the simulated Baxter's own trajectory)."""
        limb = getattr(self.robot, "limb", None)
        return None if limb is None else np.asarray(limb.q, dtype=float)

    def _first_motion(self) -> None:
        """Stamp the pending response's first motion: the robot time of the first control
        step after which a joint of the holding arm has moved by more than
        ``FIRST_MOTION_RAD`` from where it was when the command was sent - motion at the
        robot, not the command's stamp."""
        rec = self._awaiting_motion
        if rec is None:
            return
        q = self._joints()
        if q is None or self._q_at_command is None:
            rec.t_first_motion = self._robot_t()  # no joint feedback: the step itself
        elif float(np.max(np.abs(q - self._q_at_command))) > FIRST_MOTION_RAD:
            rec.t_first_motion = self._robot_t()
        else:
            return
        self._awaiting_motion = None

    def _check_robot(self) -> None:
        a = self.assistant
        if a is None or a.executing is None or self.robot.is_moving():
            return
        rec = self.responses[-1] if self.responses else None
        state = self.robot.state
        if state == MoveState.DONE and self._next_step(a.executing):
            return
        self._chain = None
        if rec is not None and rec.decision.id == a.executing.id and rec.t_done is None:
            rec.t_done = self.t
            rec.outcome = "done" if state == MoveState.DONE else "stopped"
        self._finish(a.executing.id, cancel=state != MoveState.DONE)

    def _finish(self, decision_id: int, *, cancel: bool) -> None:
        """The robot finished (or gave up on) a decision: tell the assistant - through
        the session when live, so the recording holds the event replay feeds back."""
        if self.session is not None:
            # Inside a session call (a refusal while its step is handled) the event
            # waits for the call to return: events land between inputs, where replay
            # feeds them back, so the live assistant sees them when replay's does.
            if all(d != decision_id for d, _ in self._finished):
                self._finished.append((decision_id, cancel))
            if not self._in_step:
                self._flush_finished()
        elif self.assistant is not None:
            if cancel:
                self.assistant.cancel(decision_id)
            else:
                self.assistant.done(decision_id)

    # ------------------------------------------------------------------ targets

    def target_world(self, name: str) -> tuple[FloatArray, FloatArray]:
        tg = self.robot.workpiece_pose().targets_base[name]
        return tg.point, tg.normal

    def set_target(self, name: str, *, tool_normal: ToolNormal | None = None) -> None:
        """Show the worker a new target (they reach for it after their reaction delay);
        ``tool_normal``: what the task asks of the tool's angle (see ``Worker.reach``)."""
        p, n = self.target_world(name)
        self.target = name
        self.worker.reach(self.t, name, p, n, tool_normal=tool_normal)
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

    @property
    def wall_origin(self) -> float | None:
        """``time.monotonic()`` at loop time 0 when paced to the wall clock (else None)."""
        return self._wall0

    @property
    def calibration_stage(self) -> str | None:
        """The calibration posture being held right now, if any (for displays)."""
        return None if self._calib_sink is None else self._calib_sink.stage

    def start_scoring(self, calibration: PersonCalibration) -> None:
        cfg = self.config
        self.calibration = calibration
        if cfg.score and (self.link is not None or cfg.wire):
            from .pipeline import Pipeline
            from .recording.session import Session

            self.pipeline = p = Pipeline(calibration, cfg.scoring, cfg.assistant,
                                         cfg.smoothing, arm=cfg.arm)  # type: ignore[arg-type]
            sink = self.sink_factory(p) if self.sink_factory is not None else None
            if self.tap is not None:
                sink = _Tee(sink, self.tap)
            self.session = Session(p, sink, on_step=self._on_step)
            self.session.connect(self.t)
            self.assistant = p.assistant
            return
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
        if self.link is None and self.config.wire:
            self._block_wire(t0, t1)
            return
        if self.link is None:
            skeletons, readings, times, q = self.sensors.block(t0, t1)
        else:
            skeletons, readings, times, q = self._block_live(t0, t1)
            if self.link.error or not self.link.sim.alive():
                why = self.link.error or "glove-sim exited"
                raise RuntimeError(f"the glove link failed: {why}")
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
        if not self.robot.is_moving():
            self._sync_robot()
        self._watchdog()
        self.worker.fold(t1)

    def _block_wire(self, t0: float, t1: float) -> None:
        """Simulated glove over the wire: every SAMPLE frame's bytes are handed to the
        session at their arrival time (bytes still in flight at ``t1`` wait for the next
        block), the camera frames at their own time - all in time order."""
        skeletons, chunks, _times, _q = self.sensors.block_raw(t0, t1)
        pending = self._in_flight + chunks
        due = [c for c in pending if c[0] < t1]
        self._in_flight = [c for c in pending if c[0] >= t1]
        events: list[tuple[float, int, Any]] = [(float(s.timestamp), 1, s) for s in skeletons]
        events += [(ta, 0, data) for ta, data in due]
        events.sort(key=lambda e: (e[0], e[1]))
        for te, kind, item in events:
            self._step_robot_to(te)
            if kind == 0:
                self._feed_bytes(te, item)
            else:
                self._on_skeleton(item)
            self._watchdog()
        self._step_robot_to(t1)
        if not self.robot.is_moving():
            self._sync_robot()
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
        """Live glove: at every instant of the block (the glove's 100 Hz grid and the
        camera frames), wait for the wall clock, send the worker's orientations to
        glove-sim, take in what it streamed, then the camera frames that are due. The
        events are handled here in time order (the caller gets none back): when the loop
        runs late (a long move plan, a busy machine), the glove bytes that arrived
        meanwhile wait behind the camera frames taken before them, so no glove sample is
        scored against a camera frame older than it need be."""
        assert self.link is not None and self._wall0 is not None
        s = self.sensors
        # The in-process glove's readings are discarded: only its sample grid is used,
        # as the instants at which glove-sim's orientation is updated.
        skeletons, _unused, times, q = s.block(t0, t1)
        from .sim.arm import segment_frames

        if times.size:
            _, _, _, _, r_fa, r_hand = segment_frames(self.worker.geometry, q)
            qh, qf = s.glove.orientations(r_fa, r_hand)
        self._live_sk = list(skeletons)
        for i, te in enumerate(times):
            self._sleep_until(float(te))
            self.link.send(qh[i], qf[i])
            self._take_glove(float(te))
            self._skeletons_until(float(te))
        self._skeletons_until(t1)
        self._sleep_until(t1)
        self._take_glove(t1)
        return [], [], times, q

    def _skeletons_until(self, t: float) -> None:
        """The block's camera frames taken up to ``t``, in order."""
        sks = self._live_sk
        while sks and float(sks[0].timestamp) <= t + 1e-9:
            sk = sks.pop(0)
            self._step_robot_to(float(sk.timestamp))
            self._on_skeleton(sk)
            self._watchdog()

    def _sleep_until(self, t: float) -> None:
        assert self._wall0 is not None
        ahead = self._wall0 + t - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)

    def _take_glove(self, upto: float) -> None:
        """Feed the bytes glove-sim sent, stamped with their arrival on the loop's clock,
        up to loop time ``upto`` (later arrivals wait for the loop to get there), each
        behind the camera frames taken before it arrived."""
        assert self.link is not None and self._wall0 is not None
        self._live_in.extend((tm - self._wall0, data) for tm, data in self.link.drain())
        while self._live_in and self._live_in[0][0] <= upto + 1e-9:
            ts, data = self._live_in.pop(0)
            self._skeletons_until(ts)
            self._step_robot_to(ts)
            self._feed_bytes(ts, data)
            self._watchdog()

    def _feed_bytes(self, ts: float, data: bytes) -> None:
        """Glove bytes received at loop time ``ts``: into the session once scoring has
        started, else (calibration) decoded and timed the same way."""
        if self.session is not None:
            for step in self.session.raw(ts, data):
                if step.kind == "glove":
                    self._last_glove_t = step.t
            self._flush_finished()
            return
        assert self._pre is not None
        from .stream.types import GloveSample

        for item in self._pre.feed(data, ts):
            if not isinstance(item, GloveSample):
                continue
            if self.tap is not None:
                self.tap.sample(item, None)
            if item.hand.valid and item.forearm.valid:
                t = self._pre_clock(item.t_us * 1e-6, ts)
                self._last_glove_t = t
                self._on_glove(GloveReading(t, np.asarray(item.hand.quat, float),
                                            np.asarray(item.forearm.quat, float), item.seq))

    @property
    def glove_identify(self) -> Identify | None:
        """The glove's IDENTIFY, decoded from the link (the session's latest, else the
        one of the calibration phase; announced, else answered); None before any."""
        decs = [d for d in (None if self.session is None else self.session.decoder, self._pre)
                if d is not None]
        for i in [d.identify for d in decs] + [d.answered for d in decs]:
            if i is not None:
                return i
        return None

    @property
    def decoder_counters(self) -> dict[str, int]:
        """The glove decoder's counters (frames, CRC errors, bytes dropped...): the
        session's once scoring started, plus the calibration's."""
        out: dict[str, int] = {}
        for dec in (self._pre, None if self.session is None else self.session.decoder):
            if dec is not None:
                for k, v in dec.counters.items():
                    out[k] = out.get(k, 0) + v
        return out

    # ------------------------------------------------------------------ inputs

    def _on_glove(self, r: GloveReading) -> None:
        self._latest_glove = r
        self._last_glove_t = r.t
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
        if self.session is not None:
            self.session.skeleton(sk)  # its step comes back through _on_step
            self._flush_finished()
            return
        if self.scorer is None:
            return
        g = self._latest_glove
        if self.config.score_at == "camera" and g is not None and g.t > self._pushed_glove_t:
            self._pushed_glove_t = g.t
            self.scorer.push_glove(g.t, g.q_hand, g.q_forearm)
        self._handle(self.scorer.push_skeleton(sk))

    def _flush_finished(self) -> None:
        assert self.session is not None
        while self._finished:
            did, cancel = self._finished.pop(0)
            self.session.robot_done(self.t, did, cancel=cancel)

    def _on_step(self, step: Step) -> None:
        """A step of the live session's pipeline: the assistant has seen the frame
        already; a decision becomes a robot move."""
        self._in_step = True
        try:
            self._on_step_inner(step)
        finally:
            self._in_step = False

    def _on_step_inner(self, step: Step) -> None:
        self._record_frame(step.frame)
        if self._chain is not None:
            self._poll_rejudged(step.frame)
        if self.on_step is not None:
            self.on_step(step)
        a = self.assistant
        if a is None:
            return
        if step.decision is not None:
            if self.config.assisted:
                self._command(step.decision)
            else:
                # Human-only: the robot holds the box still; what the assistant would
                # have asked is kept (the causes the task provokes), then dropped.
                self.would_fire.append(step.decision)
                self._finish(step.decision.id, cancel=True)

    def _record_frame(self, frame: ArmFrame) -> None:
        f = self.frames
        f.t.append(frame.t)
        f.score.append(frame.arm_score)
        f.valid.append(frame.valid)
        f.problems.append(int(frame.problems))
        if self.config.show_score:
            thr = self.assistant.config.threshold if self.assistant is not None else 2
            self.robot.display_score(frame.arm_score if frame.valid else None, threshold=thr)
        self._last_frame = frame
        if frame.valid:
            self._last_valid_t = frame.t
            # feeds the robot's own data watchdog, at its next control tick
            self._keepalive.append(frame.t)

    def _handle(self, frame: ArmFrame) -> None:
        now = self.t
        self._record_frame(frame)
        if self._chain is not None:
            self._poll_rejudged(frame)
        a = self.assistant
        if a is None:
            return
        d = a.update(frame, now)
        if d is not None:
            self._command(d)

    def _command(self, d: Decision) -> None:
        a = self.assistant
        assert a is not None
        self._sync_robot()  # the command is judged on the robot's clock at this instant
        r = d.response
        t = np.zeros(3) if r.translation_m is None else np.asarray(r.translation_m, float)
        rot = None
        pivot = None
        if r.rotation_axis is not None and r.rotation_deg is not None:
            rot = np.asarray(r.rotation_axis, float) * math.radians(r.rotation_deg)
            if self.target is not None:
                pivot = self.robot.workpiece_pose().targets_body[self.target].point
        q_cmd = self._joints()
        res: MoveResult = self.robot.move_workpiece(t, rot, pivot_body=pivot,
                                                    stamp=d.t + self._robot_t0)
        if self.session is not None:
            self.session.robot_command(self.t, d.id, command={
                "translation_body": t, "rotation_body": rot, "pivot_body": pivot,
                "stamp": d.t}, result=res)
        # The assistant's own onset: with its hysteresis, a dip of the score at a window
        # edge does not restart it, so the latency is measured from where it started.
        onset = a.activation_onset if a.activation_onset is not None else d.t
        rec = ResponseRecord(
            decision=d, t_decision=self.t, onset_t=onset, accepted=res.accepted,
            reasons=res.reasons, translation_body=res.translation_body,
            rotation_body=res.rotation_body, planned_duration_s=res.planned_duration_s,
            transient_s=a.config.transient_s,
        )
        self.responses.append(rec)
        if not res.accepted:
            rec.outcome = "refused"
            self._finish(d.id, cancel=True)
            self.events.append((self.t, f"refused decision {d.id}: {'; '.join(res.reasons)}"))
            return
        self._target_dirty = True
        rejudge = rot is not None and self.config.chain_rejudge_turns
        chained = self.config.chain_max_steps > 1 and (rot is None or rejudge
                                                       or self.config.chain_rotations)
        self._chain = None if not chained else self._chain_after(
            _Chain(d, rec, self.target, pivot is not None, t,
                   np.zeros(3) if rot is None else rot, rejudge=rejudge), res)
        if not self.robot.is_moving():
            self._chain = None
            rec.t_first_motion = rec.t_done = self.t  # nothing to move: done at once
            rec.outcome = "done"
            self._finish(d.id, cancel=False)
        else:
            self._awaiting_motion = rec
            self._q_at_command = q_cmd

    @staticmethod
    def _chain_after(chain: _Chain, res: MoveResult) -> _Chain | None:
        """The chain after one accepted step ``res``: None when the response is done or
        the robot cut it for a reason a further step cannot mend (workspace, path)."""
        chain.translation = chain.translation - np.asarray(res.translation_body, float)
        chain.rotvec = chain.rotvec - np.asarray(res.rotation_body, float)
        chain.reasons.extend(res.reasons)
        codes = {i.code for i in res.issues}
        if chain.rejudge:
            # whether more is needed, fresh data tells; a cut path or workspace ends it
            chain.last = bool(codes & _CHAIN_ENDS)
            return chain
        if codes & _CHAIN_ENDS or not codes & _STEP_BOUNDS:
            return None
        if float(np.linalg.norm(chain.translation)) < 1e-3 and \
                float(np.linalg.norm(chain.rotvec)) < math.radians(0.2):
            return None
        return chain

    def _next_step(self, d: Decision) -> bool:
        """The robot finished one step of ``d``: send the next one, checked afresh by the
        robot's safety layer, on the newest valid data. True when a step is under way;
        False when the response is over (in full, cut, or stopped: see the record)."""
        chain = self._chain
        if chain is None or chain.decision.id != d.id:
            return False
        rec = chain.record
        if chain.rejudge:
            if chain.last:
                return False
            chain.wait_from = self.t  # the next step from fresh data: _poll_rejudged
            chain.settle.clear()
            return True
        age = self._robot_t() - self._last_valid_t
        why = None
        if age > self.config.watchdog_s:
            why = f"data {age:.2f} s old"
        elif self.target != chain.target:
            why = "the target changed"
        elif rec.steps >= self.config.chain_max_steps:
            why = f"{self.config.chain_max_steps} steps"
        else:
            why = _chain_stop_reason(self._last_frame, d, self.assistant.config
                                     if self.assistant is not None else AssistantConfig())
        if why is not None:
            rec.reasons = (*chain.reasons, f"chain_stopped: after {rec.steps} steps: {why}")
            self.events.append((self.t, f"decision {d.id}: response stopped after "
                                f"{rec.steps} steps: {why}"))
            return False
        rot = chain.rotvec if float(np.linalg.norm(chain.rotvec)) > 1e-12 else None
        pivot = (None if rot is None or not chain.at_target or chain.target is None
                 else self.robot.workpiece_pose().targets_body[chain.target].point)
        stamp = min(self._last_valid_t, self._robot_t()) + self._robot_t0
        res = self.robot.move_workpiece(chain.translation, rot, pivot_body=pivot,
                                        stamp=stamp)
        if self.session is not None:
            self.session.robot_command(self.t, d.id, command={
                "translation_body": chain.translation, "rotation_body": rot,
                "pivot_body": pivot, "stamp": stamp - self._robot_t0}, result=res)
        if not res.accepted:
            rec.reasons = (*chain.reasons, *res.reasons)
            self.events.append((self.t, f"decision {d.id}: step {rec.steps + 1} refused: "
                                f"{'; '.join(res.reasons)}"))
            return False
        rec.steps += 1
        rec.translation_body = rec.translation_body + res.translation_body
        rec.rotation_body = rec.rotation_body + res.rotation_body
        rec.planned_duration_s += res.planned_duration_s
        nxt = self._chain_after(chain, res)
        # The record tells what became of the response as a whole: in full, the step
        # bounds it met are not a cut; cut, every step's reasons stay.
        full = nxt is None and not ({i.code for i in res.issues} & _CHAIN_ENDS)
        rec.reasons = ((f"chained: carried out in full in {rec.steps} bounded steps",)
                       if full else tuple(chain.reasons))
        self._chain = nxt
        return self.robot.is_moving()

    def _poll_rejudged(self, frame: ArmFrame) -> None:
        """A re-judged turn's chain waiting between steps (``LoopConfig.
        chain_rejudge_turns``): once the wrist has settled, the assistant answers the
        same cause on this frame; the chain ends where it no longer holds, else the
        fresh response is the next step, bounded and judged by the robot."""
        chain = self._chain
        if chain is None or chain.wait_from is None:
            return
        a, d, c = self.assistant, chain.decision, self.config
        if a is None or a.executing is None or a.executing.id != d.id:
            self._chain = None
            return
        rec = chain.record
        w = frame.wrist
        if frame.valid and math.isfinite(float(w.flexion)) and \
                math.isfinite(float(w.sagittal_up)):
            chain.settle.append((frame.t, float(w.flexion), float(w.sagittal_up)))
        st = chain.settle
        while st and st[0][0] < frame.t - c.chain_settle_s:
            st.popleft()
        waited = self.t - chain.wait_from
        why: str | None = None
        if self.target != chain.target:
            why = "the target changed"
        elif waited > c.chain_settle_max_s:
            why = f"the wrist did not settle in {c.chain_settle_max_s:g} s"
        else:
            # a settled wrist: angles of the last chain_settle_s, all after the step
            covered = bool(st) and st[0][0] >= chain.wait_from - 1e-9 and \
                frame.t - st[0][0] >= c.chain_settle_s - 0.05
            if not covered or waited < c.chain_settle_s or not frame.valid:
                return
            if _drift(st, 1) > c.chain_settle_deg or _drift(st, 2) > c.chain_settle_deg:
                return
            if rec.steps >= c.chain_max_steps:
                why = f"{c.chain_max_steps} steps"
            else:
                why = _chain_stop_reason(frame, d, a.config)
        chain.wait_from = None
        if why is not None:
            rec.reasons = (*chain.reasons, f"chain_stopped: after {rec.steps} steps: {why}")
            self.events.append((self.t, f"decision {d.id}: response stopped after "
                                f"{rec.steps} steps: {why}"))
            self._end_rejudged(rec, d)
            return
        r = a.rejudge(d, frame)
        if r is None or r.rotation_axis is None or r.rotation_deg is None:
            # the cause no longer holds on fresh data: the response did its work
            rec.reasons = (f"chained: re-judged on fresh data, done in {rec.steps} "
                           "bounded steps",)
            self._end_rejudged(rec, d)
            return
        self._sync_robot()  # judged on the robot's clock at this instant
        t = np.zeros(3) if r.translation_m is None else np.asarray(r.translation_m, float)
        rot = np.asarray(r.rotation_axis, float) * math.radians(r.rotation_deg)
        pivot = (None if not chain.at_target or chain.target is None
                 else self.robot.workpiece_pose().targets_body[chain.target].point)
        stamp = min(frame.t, self._robot_t()) + self._robot_t0
        res = self.robot.move_workpiece(t, rot, pivot_body=pivot, stamp=stamp)
        if self.session is not None:
            self.session.robot_command(self.t, d.id, command={
                "translation_body": t, "rotation_body": rot, "pivot_body": pivot,
                "stamp": stamp - self._robot_t0}, result=res)
        if not res.accepted:
            rec.reasons = (*chain.reasons, *res.reasons)
            self.events.append((self.t, f"decision {d.id}: step {rec.steps + 1} refused: "
                                f"{'; '.join(res.reasons)}"))
            self._end_rejudged(rec, d)
            return
        rec.steps += 1
        rec.translation_body = rec.translation_body + res.translation_body
        rec.rotation_body = rec.rotation_body + res.rotation_body
        rec.planned_duration_s += res.planned_duration_s
        self._chain_after(chain, res)
        rec.reasons = tuple(chain.reasons)
        if not self.robot.is_moving():  # nothing to move: judge again once settled
            if chain.last:
                self._end_rejudged(rec, d)
            else:
                chain.wait_from = self.t

    def _end_rejudged(self, rec: ResponseRecord, d: Decision) -> None:
        self._chain = None
        rec.t_done = self.t
        rec.outcome = "done"
        self._finish(d.id, cancel=False)

    def _watchdog(self) -> None:
        if not self.robot.is_moving() or self._calib_sink is not None:
            return
        now = self.t
        glove_age = now - self._last_glove_t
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
                self._finish(a.executing.id, cancel=True)

    # ------------------------------------------------------------------ results

    def frame_arrays(self) -> tuple[FloatArray, npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        f = self.frames
        return (np.asarray(f.t, float), np.asarray(f.score, np.int64),
                np.asarray(f.valid, bool))


class _Tee:
    """A session sink that also passes everything to a tap (the live monitor)."""

    def __init__(self, sink: Any, tap: Any) -> None:
        self.sinks = [x for x in (sink, tap) if x is not None]

    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        for x in self.sinks:
            x.raw(t, data, event)

    def sample(self, s: Any, t: float | None) -> None:
        for x in self.sinks:
            x.sample(s, t)

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> None:
        for x in self.sinks:
            x.skeleton(sk, source_time)

    def step(self, step: Step) -> None:
        for x in self.sinks:
            x.step(step)

    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> None:
        for x in self.sinks:
            x.robot(t, kind, decision_id, command=command, result=result, simulated=simulated)
