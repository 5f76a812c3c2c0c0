"""The assistant: from scored frames to robot decisions.

Rules (paper section II.C, working note):
- act only when the RULA arm score (table A) reaches ``threshold`` (default 2,
  "leaving the ergonomic window") and has stayed there for ``transient_s`` (default 1 s);
- a cause counts only once it has held continuously for ``transient_s``;
- of the causes that count, the first in ``PRIORITY`` is answered, one at a time;
- nothing new while the previous response executes: the robot layer calls ``done(id)``
  (or ``cancel(id)``); persistence then starts again from that moment, so the person has
  to be out of the window for another ``transient_s`` after the robot stopped;
- nothing from stale, NaN or implausible input: such a frame also resets the
  persistence timers (a cause must persist on good data);
- hysteresis (``hysteresis_deg``, default 3 deg): a cause that holds keeps holding until
  its angle is back inside the window by that margin, and while one does, a dip of the
  arm score below the threshold does not restart the transient.  The camera's joints
  jitter by a few degrees, so a person who settles on an edge of the window (an elbow
  at 59-61 deg) would otherwise flip in and out of it every few hundred milliseconds and
  never hold a cause for the transient: the assistant would leave them there.  With
  ``hysteresis_deg = 0`` the rules are exactly the paper's.  A decision is still only
  issued on a frame whose score is at the threshold.
- camera alone: causes 1-4 need only the skeleton, so they are acted on whatever the
  glove does; the wrist causes (5, 6) only on fresh, plausible glove data.  Without it
  table A is a range (``scoring`` module doc) and its best case is compared with the
  threshold: the arm has left the window whatever the wrist does.  A glove that drops
  out clears the wrist causes' timers only; they start again when it is back.
- cause 4's trigger (``cause4_rule``): ``"worksheet"`` (default) fires when RULA step 2
  gives its +1, the wrist across the body's midline or out beyond the shoulder, from
  joint positions; ``"paper"`` is the paper's proxy, the forearm's transversal angle
  beyond ``window.forearm_lateral_deg``.  The default follows the score the assistant
  is meant to lower: the proxy fired on most frames of a real Azure Kinect recording
  in which the wrist crossed the midline on very few (docs/ergonomics.md).  The response is the
  paper's in both cases (from beta_t).
- the response to causes 1-4 (``response_rule``): ``"window"`` (default) moves the
  workpiece so that the tool's tip is where it would be with every arm angle inside the
  window by ``response_margin_deg`` (``causes.window_response``: one forward kinematics
  of the measured arm); ``"reference"`` does the same with the answered angle at the
  calibration posture's value (with the other angles inside, the paper's formula);
  ``"paper"`` is the working note's one-joint formulas (``causes.response``).  The
  default: a one-joint move assumes the rest of the arm is at the calibration posture,
  so a person who re-plans the whole arm to the moved target lands with another angle
  out and a side or cross-body reach took a chain of 2-5 responses
  (docs/experiment.md); the smallest whole-arm move also keeps the robot's motion
  short, within its per-command bound more often.  The wrist's causes (5, 6) are the
  paper's in every rule.
- response 5's axis (``cause5_axis``): ``"vertical"`` (default) is the note's turn about
  the vertical; ``"forearm"`` (the study's) turns about the wrist's own flexion axis,
  which the forearm's roll tilts (the glove's forearm IMU, ``ArmFrame.
  forearm_quaternion``; ``causes.wrist_flexion_axis``), the vertical where it is unknown;
  ``"hand"`` as "forearm", but where the deviation (cause 6) holds too it undoes the
  hand's whole rotation on the forearm (``causes.wrist_hand_turn``; tried in the study
  and not kept: docs/experiment.md).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from ..ergonomics.calibration import PersonCalibration
from ..ergonomics.scalar import frozen_builder
from ..ergonomics.scoring import (
    CAMERA_BLOCKING,
    WRIST_PROBLEMS,
    ArmFrame,
    Problem,
    RecordingScores,
    describe,
)
from ..ergonomics.skeleton import Arm, arm_sign
from ..ergonomics.wrist import WristModel
from .causes import (
    CAUSE5_AXES,
    CAUSE6_RESPONSES,
    PRIORITY,
    Cause,
    CauseAngles,
    CauseThresholds,
    Response,
    active_causes,
    active_causes_scalar,
    response,
    window_response,
    wrist_flexion_axis,
    wrist_hand_turn,
    wrist_transversal_turn,
)

FloatArray = npt.NDArray[np.float64]


RESPONSE_RULES = ("window", "reference", "paper")


@dataclass(frozen=True)
class AssistantConfig:
    threshold: int = 2
    transient_s: float = 1.0
    window: CauseThresholds = field(default_factory=CauseThresholds)
    # Preset averages, not measurable by the camera (paper section II.B): an adult hand
    # (wrist to fingertips ~0.19 m) plus the grip-to-tip offset of a welding gun.
    hand_length_m: float = 0.19
    tool_length_m: float = 0.20
    max_input_age_s: float = 0.2  # now - frame.t beyond this is stale
    execution_timeout_s: float | None = None  # None: wait for done() forever
    # A held cause stays held until back inside the window by this margin (module doc);
    # ~1 cm of joint jitter on a 25-30 cm segment is ~2 deg, so 3 deg covers it.
    hysteresis_deg: float = 3.0
    # What triggers cause 4 (module doc): RULA step 2's +1, or the paper's angle proxy.
    cause4_rule: str = "worksheet"  # "worksheet" | "paper" (module doc)
    # How causes 1-4 are answered (module doc): "window", "reference" or "paper".
    response_rule: str = "window"
    # The window rule aims this far inside each edge the arm's other angles must be
    # brought back over (deg, capped at half a band), so that the worker's re-planned
    # posture does not land on the edge the camera's jitter flips across.
    response_margin_deg: float = 5.0
    # Response 6: the working note's translation, or "tilt": that translation plus a tilt
    # of -gamma about the horizontal through the target, the workpiece turned about the
    # wrist (causes.wrist_sagittal_tilt: a translation cannot turn a tilted face).
    cause6_response: str = "translation"  # "translation" | "tilt"
    # Response 5's axis: the note's vertical (the welding grip's thumb-up forearm), or
    # "forearm": the wrist's own flexion axis, tilted by the forearm's roll as the
    # glove's forearm IMU measures it (causes.wrist_flexion_axis), or "hand": that, but
    # with the deviation out too the hand's whole rotation undone (wrist_hand_turn).
    cause5_axis: str = "vertical"  # "vertical" | "forearm" | "hand"

    def __post_init__(self) -> None:
        self.window.narrowed(self.hysteresis_deg)  # raises on a negative or NaN margin
        if self.cause4_rule not in ("worksheet", "paper"):
            raise ValueError(f"cause4_rule must be 'worksheet' or 'paper', got "
                             f"{self.cause4_rule!r}")
        if self.response_rule not in RESPONSE_RULES:
            raise ValueError(f"response_rule must be one of {', '.join(RESPONSE_RULES)}, "
                             f"got {self.response_rule!r}")
        if not (math.isfinite(self.response_margin_deg) and self.response_margin_deg >= 0):
            raise ValueError(f"response_margin_deg must be a finite angle >= 0, got "
                             f"{self.response_margin_deg!r}")
        if self.cause5_axis not in CAUSE5_AXES:
            raise ValueError(f"cause5_axis must be one of {', '.join(CAUSE5_AXES)}, "
                             f"got {self.cause5_axis!r}")
        if self.cause6_response not in CAUSE6_RESPONSES:
            raise ValueError(f"cause6_response must be one of {', '.join(CAUSE6_RESPONSES)}, "
                             f"got {self.cause6_response!r}")
        if not isinstance(self.threshold, int) or not 1 <= self.threshold <= 9:
            raise ValueError(f"threshold must be an int score 1..9, got {self.threshold!r}")
        if self.transient_s < 0 or self.max_input_age_s <= 0:
            raise ValueError("transient_s must be >= 0 and max_input_age_s > 0")
        if self.hand_length_m <= 0 or self.tool_length_m < 0:
            raise ValueError("hand and tool lengths must be positive")

    @property
    def hand_tool_length_m(self) -> float:
        return self.hand_length_m + self.tool_length_m

    @property
    def tool_lever_m(self) -> float:
        """Wrist to the tool's tip along the hand (the whole-arm responses): a power
        grip holds the handle at the palm's centre, about 40 % of the hand's length from
        the wrist (the third metacarpal is ~0.44 of it), the tool reaches beyond."""
        return 0.4 * self.hand_length_m + self.tool_length_m

    @property
    def hold_window(self) -> CauseThresholds:
        """The narrower window a held cause must get back inside to stop holding."""
        return self.window.narrowed(self.hysteresis_deg)


@dataclass(frozen=True)
class Why:
    """What triggered a decision."""

    angles: Mapping[str, float]  # alpha_s, alpha_c, beta_s, beta_t, wrist_flexion, wrist_up
    scores: Mapping[str, int]  # upper_arm, lower_arm, wrist, wrist_twist, posture_a
    arm_score: int
    threshold: int
    persisted_s: float
    active_causes: tuple[Cause, ...]

    def text(self) -> str:
        ang = ", ".join(f"{k}={v:.1f}" for k, v in self.angles.items())
        return (
            f"arm score {self.arm_score} >= {self.threshold}; causes "
            f"{[c.name for c in self.active_causes]} held {self.persisted_s:.2f} s; {ang}"
        )


@dataclass(frozen=True)
class Decision:
    """One response for the robot layer.

    id: increasing per assistant; pass it back to ``done``/``cancel``.
    t: data time of the frame that triggered it (s).
    response: translation and/or rotation in the body frame (``causes.Response``).
    """

    id: int
    t: float
    arm: Arm
    cause: Cause
    response: Response
    why: Why


_CAUSE_ANGLE_NAMES = ("alpha_s", "alpha_c", "beta_s", "beta_t", "wrist_flexion", "wrist_up")


def _angles_dict(ca: CauseAngles) -> Mapping[str, float]:
    """A decision's angles: ``ca`` holds scalars (the stream's floats, the offline
    path's picked element) - float() alone, not np.asarray on each per decision."""
    return MappingProxyType({k: float(getattr(ca, k)) for k in _CAUSE_ANGLE_NAMES})


# A decision's objects, built at the moment it is taken (issue 18's host-added latency)
_new_why = frozen_builder(Why)
_new_decision = frozen_builder(Decision)
_new_cause_angles = frozen_builder(CauseAngles)

_INPUT_PROBLEMS = CAMERA_BLOCKING | Problem.SAGITTAL_ILL_DEFINED
_INPUT_PROBLEMS_INT = int(_INPUT_PROBLEMS)  # int &: IntFlag's operators cost ~1 us
_WRIST_PROBLEMS_INT = int(WRIST_PROBLEMS)
_NAN = math.nan
_CAUSES = tuple(Cause)  # enum iteration per frame is slow
_CAUSE_NAMES = {c: c.name for c in Cause}  # Enum.name is a Python property, per decision
# quiet_until()'s lead on a timer: far above the rounding of ``t - onset`` (1e-10 s at
# a day's session time), far below a sample's spacing (10 ms at 100 Hz)
_QUIET_MARGIN_S = 1e-6


@functools.lru_cache(maxsize=256)
def _bad_input_status(bad: int) -> str:
    return "no decision from bad input: " + ", ".join(describe(bad))


class Assistant:
    """Turns a stream of :class:`ArmFrame` into :class:`Decision` objects."""

    def __init__(
        self, calibration: PersonCalibration, config: AssistantConfig | None = None
    ) -> None:
        self.calibration = calibration
        self.arm: Arm = calibration.arm
        self.config = config or AssistantConfig()
        self._s = arm_sign(self.arm)
        self._onsets: dict[Cause, float] = {}
        # (active, held) causes of the last update whose timers' loop ran since the
        # timers were last reset (update skips the loop while they stay the same)
        self._marks: tuple[tuple[bool, ...], tuple[bool, ...]] | None = None
        self._activation_onset: float | None = None
        self._hold = self.config.hold_window
        self._worksheet4 = self.config.cause4_rule == "worksheet"
        self._wrist_model: WristModel | None = None  # response 5's forearm axis, lazily
        self._executing: Decision | None = None
        self._next_id = 1
        self.status = "idle"
        # quiet_until(): the data time before which update() on frames of the last
        # frame's inputs changes nothing (set by each update, by its own timers)
        self._quiet = -math.inf

    @property
    def activation_onset(self) -> float | None:
        """Data time from which the arm score has been at the threshold (through dips
        that the hysteresis holds), None when it is not; kept while a decision executes."""
        return self._activation_onset

    @property
    def executing(self) -> Decision | None:
        """The decision the robot is carrying out, if any."""
        return self._executing

    def done(self, decision_id: int) -> None:
        """The robot finished ``decision_id``; decisions may follow after a new transient."""
        if self._executing is None or self._executing.id != decision_id:
            raise ValueError(f"decision {decision_id} is not executing")
        self._executing = None
        self._reset("response done")

    def cancel(self, decision_id: int) -> None:
        """The robot could not carry out ``decision_id`` (same effect as done)."""
        self.done(decision_id)

    def switch_arm(self, calibration: PersonCalibration) -> None:
        """Act on another arm from now (the working arm changed, ``--arm auto``): its
        causes must persist ``transient_s`` afresh. Not while a decision executes."""
        if self._executing is not None:
            raise ValueError("cannot switch arms while a decision executes")
        self.calibration = calibration
        self.arm = calibration.arm
        self._s = arm_sign(self.arm)
        self._wrist_model = None
        self._reset(f"working arm now {self.arm}")

    def _reset(self, status: str) -> None:
        self._onsets.clear()
        self._marks = None
        self._activation_onset = None
        self.status = status
        self._quiet = -math.inf  # done(), cancel(), switch_arm(): not the last update's

    def quiet_until(self) -> float:
        """The assistant's own timers, read: for frames with the same inputs as the
        last :meth:`update`'s frame (everything it reads but ``t``: problems, angles,
        wrist, scores, arm; ``now`` left to default to ``t``, as the pipeline calls it)
        at increasing times ``t`` below the returned data time,
        update() returns None and changes nothing, ``status`` included (``inf``: not
        by itself; ``-inf``: unknown, call update).  A little early rather than late
        (1 us before the timer's own test could pass, whatever its rounding), so a
        caller that calls update() again from that time on gets every decision where
        update() alone would make it (Pipeline.push_block)."""
        return self._quiet

    def _quiet_at(self, timer_t: float) -> None:
        self._quiet = timer_t - _QUIET_MARGIN_S

    def update(self, frame: ArmFrame, now: float | None = None) -> Decision | None:
        """Feed one scored frame; ``now`` is the current time on the frames' clock
        (defaults to ``frame.t``).  Returns a decision or None (see ``status``)."""
        c = self.config
        if frame.arm != self.arm:
            raise ValueError(f"frame is for the {frame.arm} arm, assistant for the {self.arm}")
        now = frame.t if now is None else float(now)
        if self._executing is not None:
            timeout = c.execution_timeout_s
            if timeout is not None and now - self._executing.t > timeout:
                self._executing = None
                self._reset("previous response timed out")
            else:
                self.status = f"executing decision {self._executing.id}"
                if timeout is None:
                    self._quiet = math.inf
                else:
                    self._quiet_at(self._executing.t + timeout)
                return None
        if now - frame.t > c.max_input_age_s:
            self._reset(f"stale input ({now - frame.t:.3f} s old)")
            return None  # -inf: the age's text changes with ``now``
        bad = int(frame.problems) & _INPUT_PROBLEMS_INT
        if bad:
            self._reset(_bad_input_status(bad))
            self._quiet = math.inf
            return None
        # Plain floats per frame (numpy on six scalars cost more than the rest together).
        a, w = frame.angles, frame.wrist
        if int(frame.problems) & _WRIST_PROBLEMS_INT:
            # NaN is never an active cause: the wrist's timers stop, the camera's go on.
            wrist_vals = (_NAN, _NAN)
        else:
            # -deviation is sagittal_up (the sign flipped, the same bits); float() of
            # floats (the stream's frames) or of 0-d arrays (a frame built elsewhere)
            wrist_vals = (float(w.flexion), -float(w.deviation))
        vals = (float(a["upper_arm_flexion"]), float(a["upper_arm_abduction"]),
                float(a["elbow_flexion"]), float(a["forearm_lateral"]), *wrist_vals)
        isf = math.isfinite
        if not (isf(vals[0]) and isf(vals[1]) and isf(vals[2]) and isf(vals[3])):
            self._reset("no decision from NaN angles")
            self._quiet = math.inf
            return None
        active = active_causes_scalar(*vals, c.window)
        held = active_causes_scalar(*vals, self._hold) if c.hysteresis_deg else active
        if self._worksheet4:
            out = frame.scores.lower_arm_out_of_plane
            active = (active[0], active[1], active[2], out, active[4], active[5])
            held = (held[0], held[1], held[2], out, held[4], held[5])
        t = frame.t
        onsets = self._onsets
        marks = (active, held)
        if marks != self._marks:
            # The timers' loop is idempotent: with the same causes active and held as
            # the last time it ran, and the timers not reset since (_reset forgets the
            # marks), it would change nothing - most samples, skipped.
            for k, cause in enumerate(_CAUSES):
                if active[k]:
                    onsets.setdefault(cause, t)
                elif not held[k]:
                    onsets.pop(cause, None)
            self._marks = marks
        score = frame.scores.posture_a
        if score >= c.threshold:
            if self._activation_onset is None:
                self._activation_onset = t
        elif c.hysteresis_deg and self._activation_onset is not None and onsets:
            self.status = (f"arm score {score} dipped below threshold {c.threshold}; "
                           "a cause still holds within the hysteresis band")
            self._quiet = math.inf
            return None
        else:
            self._activation_onset = None
            self.status = f"arm score {score} below threshold {c.threshold}"
            self._quiet = math.inf
            return None
        if t - self._activation_onset < c.transient_s:
            self.status = "arm score above threshold, waiting out the transient"
            # _quiet_at's own arithmetic, written out: most samples end here
            self._quiet = self._activation_onset + c.transient_s - _QUIET_MARGIN_S
            return None
        for cause in PRIORITY:
            onset = self._onsets.get(cause)
            if onset is not None and t - onset >= c.transient_s:
                return self._issue(frame, cause, _new_cause_angles(*vals), t - onset)
        self.status = "above threshold but no cause has persisted (or none is actionable)"
        if onsets:
            self._quiet_at(min(onsets.values()) + c.transient_s)
        else:
            self._quiet = math.inf
        return None

    def rejudge(self, decision: Decision, frame: ArmFrame) -> Response | None:
        """The executing ``decision``'s cause answered again on a fresh ``frame``, for a
        later step of its response (``loop.LoopConfig.chain_rejudge_turns``): the
        response to the same cause by the same rule on this frame's angles, or None
        when the cause no longer holds there (inside its hold window: the hysteresis's)
        or the frame cannot tell (input problems, NaN angles).  Changes no state."""
        if self._executing is None or self._executing.id != decision.id:
            raise ValueError(f"decision {decision.id} is not executing")
        if frame.arm != self.arm:
            raise ValueError(f"frame is for the {frame.arm} arm, assistant for the {self.arm}")
        p = int(frame.problems)
        if p & _INPUT_PROBLEMS_INT or p & _WRIST_PROBLEMS_INT:
            return None
        a, w = frame.angles, frame.wrist
        vals = (float(a["upper_arm_flexion"]), float(a["upper_arm_abduction"]),
                float(a["elbow_flexion"]), float(a["forearm_lateral"]),
                float(w.flexion), float(w.sagittal_up))
        if not all(math.isfinite(v) for v in vals):
            return None
        held = active_causes_scalar(*vals, self._hold if self.config.hysteresis_deg
                                    else self.config.window)
        k = int(decision.cause) - 1
        still = (frame.scores.lower_arm_out_of_plane if self._worksheet4 and
                 decision.cause is Cause.LOWER_ARM_TRANSVERSAL else held[k])
        if not still:
            return None
        return self._response(decision.cause, CauseAngles(*vals), frame)  # type: ignore[arg-type]

    def _issue(self, frame: ArmFrame, cause: Cause, ca: CauseAngles, held: float) -> Decision:
        resp = self._response(cause, ca, frame)
        sc = frame.scores
        # positional builders, field order (frozen_builder: no __setattr__ per field)
        why = _new_why(
            _angles_dict(ca),  # angles
            MappingProxyType({"upper_arm": sc.upper_arm, "lower_arm": sc.lower_arm,
                              "wrist": sc.wrist, "wrist_twist": sc.wrist_twist,
                              "posture_a": sc.posture_a}),  # scores
            sc.posture_a,  # arm_score
            self.config.threshold,  # threshold
            held,  # persisted_s
            tuple(k for k in PRIORITY if k in self._onsets),  # active_causes
        )
        d = _new_decision(self._next_id, frame.t, self.arm, cause, resp, why)
        self._next_id += 1
        self._executing = d
        self.status = f"issued decision {d.id}: {_CAUSE_NAMES[cause]}"
        self._quiet = -math.inf  # the next frame says "executing"
        return d

    def wrist_edges(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Every constant :meth:`update` compares the wrist angles with (its cause tests
        of causes 5 and 6: active, and held within the hysteresis; active_causes_scalar),
        as edges on the flexion and on the deviation (``abs(sagittal_up) > T``, up =
        -deviation: the edges -T and T): frames whose wrist angles lie on the same side
        of, or at, each edge and whose other inputs are equal are alike to it."""
        c = self.config
        ths = (c.window, self._hold) if c.hysteresis_deg else (c.window,)
        return (tuple(s * th.wrist_flexion_deg for th in ths for s in (-1.0, 1.0)),
                tuple(s * th.wrist_deviation_deg for th in ths for s in (-1.0, 1.0)))

    def _response(self, cause: Cause, ca: CauseAngles, frame: ArmFrame | None = None
                  ) -> Response:
        up = None
        if (cause is Cause.WRIST_TRANSVERSAL and self.config.cause5_axis != "vertical"
                and frame is not None and frame.forearm_quaternion is not None):
            if self._wrist_model is None:
                self._wrist_model = self.calibration.wrist_model()
            up = self._wrist_model.forearm_up(frame.forearm_quaternion)
        return _respond(self.config, self.calibration, cause, ca, self._s, up)


def _respond(c: AssistantConfig, cal: PersonCalibration, cause: Cause, ca: CauseAngles,
             s: int, forearm_up: FloatArray | None = None) -> Response:
    """The response to ``cause``: causes 1-4 by ``c.response_rule``, the wrist's (5, 6) by
    the working note with ``c.cause6_response`` (the stream and the offline assistant
    share it); cause 5 about the wrist's flexion axis when ``c.cause5_axis`` is
    "forearm" and the frame had the glove's forearm (``forearm_up``, the forearm's roll;
    else the note's vertical)."""
    if cause is Cause.WRIST_TRANSVERSAL and c.cause5_axis in ("forearm", "hand"):
        if (c.cause5_axis == "hand" and forearm_up is not None
                and abs(float(ca.wrist_up)) > c.window.wrist_deviation_deg):
            both = wrist_hand_turn(ca, forearm_up, s)  # 6 holds too: the whole wrist
            if both is not None:
                return both
        axis = None if forearm_up is None else wrist_flexion_axis(ca, forearm_up, s)
        return wrist_transversal_turn(ca, axis, s)
    if c.response_rule != "paper" and cause not in (Cause.WRIST_TRANSVERSAL,
                                                    Cause.WRIST_SAGITTAL):
        return window_response(cause, ca, upper_arm_length=cal.upper_arm_length,
                               lower_arm_length=cal.lower_arm_length,
                               hand_tool_length=c.hand_tool_length_m, s=s,
                               window=c.window, margin_deg=c.response_margin_deg,
                               tool_lever_m=c.tool_lever_m,
                               to_reference=c.response_rule == "reference")
    return response(cause, ca, upper_arm_length=cal.upper_arm_length,
                    lower_arm_length=cal.lower_arm_length,
                    hand_tool_length=c.hand_tool_length_m, s=s,
                    cause6=c.cause6_response)


# --------------------------------------------------------------------------- offline


def _held_onsets(t: FloatArray, enter: npt.NDArray[np.bool_],
                 stay: npt.NDArray[np.bool_]) -> FloatArray:
    """For each frame, the time of the first ``enter`` frame in the current run of
    ``stay`` (NaN: none yet, or not in a run).  ``enter`` implies ``stay``.  This is the
    stream assistant's ``setdefault`` on entering / ``pop`` on leaving, vectorised; with
    ``stay == enter`` it is the start of the current run of ``enter``."""
    n = t.shape[0]
    if n == 0:
        return np.empty(0)
    idx = np.arange(n)
    run_start = np.maximum.accumulate(
        np.where(stay & ~np.concatenate([[False], stay[:-1]]), idx, 0))
    last_enter = np.maximum.accumulate(np.where(enter, idx, -1))
    prev_enter = np.concatenate([[-1], last_enter[:-1]])
    first_enter = enter & (prev_enter < run_start)  # the run's first entry
    onset_idx = np.maximum.accumulate(np.where(first_enter, idx, -1))
    ok = stay & (onset_idx >= run_start)
    return np.where(ok, t[np.maximum(onset_idx, 0)], np.nan)


_SEARCH_FRAMES = 512  # first prefix of a segment searched for the next decision (x4 after)


def _first_decision(
    t: FloatArray, active: npt.NDArray[np.bool_], holding: npt.NDArray[np.bool_],
    activated: npt.NDArray[np.bool_], good: npt.NDArray[np.bool_], c: AssistantConfig,
) -> tuple[int, npt.NDArray[np.bool_], npt.NDArray[np.bool_], FloatArray] | None:
    """The first frame of a segment (starting at a reset) where the stream assistant
    decides, with that frame's causes past the transient, causes held, and held times."""
    cause_start = np.stack([_held_onsets(t, active[:, k], holding[:, k])
                            for k in range(6)], axis=1)
    present = np.isfinite(cause_start)
    stay_act = activated | (present.any(axis=1) & good) if c.hysteresis_deg else activated
    act_start = _held_onsets(t, activated, stay_act)
    with np.errstate(invalid="ignore"):
        ok_act = activated & (t - act_start >= c.transient_s)
        held = t[:, None] - cause_start
        ok_cause = present & (held >= c.transient_s)
    hits = np.flatnonzero(ok_act & np.any(ok_cause, axis=1))
    if hits.size == 0:
        return None
    h = int(hits[0])
    return h, ok_cause[h], present[h], held[h]


def decide_recording(
    rec: RecordingScores,
    calibration: PersonCalibration,
    config: AssistantConfig | None = None,
    *,
    execution_s: float = 2.0,
) -> list[Decision]:
    """Vectorised assistant over a scored recording.

    The robot is assumed to finish each response ``execution_s`` after it is issued
    (``done`` at that time); everything else follows :class:`Assistant` exactly, so the
    two give the same decisions on the same frames.
    """
    c = config or AssistantConfig()
    if rec.arm != calibration.arm:
        raise ValueError("recording and calibration are for different arms")
    s = arm_sign(rec.arm)
    t = rec.t
    a = rec.angles
    wrist_known = (rec.problems & WRIST_PROBLEMS.value) == 0
    ca = CauseAngles(a.upper_arm_flexion, a.upper_arm_abduction, a.elbow_flexion,
                     a.forearm_lateral, np.where(wrist_known, rec.wrist.flexion, np.nan),
                     np.where(wrist_known, rec.wrist.sagittal_up, np.nan))
    finite = np.all(np.isfinite(np.stack([np.asarray(getattr(ca, k), dtype=float) for k in
                                          ("alpha_s", "alpha_c", "beta_s", "beta_t")])),
                    axis=0)
    good = ((rec.problems & _INPUT_PROBLEMS.value) == 0) & finite
    active = active_causes(ca, c.window) & good[:, None]
    holding = (active_causes(ca, c.hold_window) & good[:, None]) if c.hysteresis_deg \
        else active
    if c.cause4_rule == "worksheet":
        out = np.asarray(rec.scores.lower_arm_out_of_plane, dtype=bool) & good
        active, holding = active.copy(), holding.copy()
        active[:, 3] = holding[:, 3] = out
    activated = good & (rec.scores.posture_a >= c.threshold)
    order = np.array([int(k) - 1 for k in PRIORITY])

    decisions: list[Decision] = []
    i0 = 0
    next_id = 1
    n = t.shape[0]
    in_order = bool(np.all(np.diff(t) >= 0))
    while i0 < n:
        # Each segment starts from the stream assistant's reset (the start, or the first
        # frame after done()), so its timers and held causes are computed afresh. They
        # depend only on the past, so a growing prefix of the segment is searched first:
        # the work per decision is the frames up to it, not the rest of the recording.
        width = _SEARCH_FRAMES
        while True:
            end = min(n, i0 + width)
            found = _first_decision(t[i0:end], active[i0:end], holding[i0:end],
                                    activated[i0:end], good[i0:end], c)
            if found is not None or end == n:
                break
            width *= 4
        if found is None:
            break
        hit, ok_cause, present, held = found
        j = hit + i0
        ranked = [k for k in order if ok_cause[k]]
        cause = Cause(int(ranked[0]) + 1)
        cai = CauseAngles(*(np.asarray(getattr(ca, f))[j] for f in _CAUSE_ANGLE_NAMES))
        resp = _respond(c, calibration, cause, cai, s)
        sc = rec.scores
        why = Why(
            angles=_angles_dict(cai),
            scores=MappingProxyType({k: int(getattr(sc, k)[j]) for k in
                                     ("upper_arm", "lower_arm", "wrist", "wrist_twist",
                                      "posture_a")}),
            arm_score=int(sc.posture_a[j]),
            threshold=c.threshold,
            persisted_s=float(held[int(cause) - 1]),
            active_causes=tuple(Cause(int(k) + 1) for k in order if present[k]),
        )
        decisions.append(Decision(next_id, float(t[j]), rec.arm, cause, resp, why))
        next_id += 1
        done_t = float(t[j]) + execution_s
        # The stream assistant ignores frames while executing and restarts its timers
        # at the first frame it sees after done(); emulate that exactly.
        if in_order:
            i0 = int(np.searchsorted(t, done_t, side="right"))
        else:
            after = np.flatnonzero(t[j:] > done_t)
            i0 = j + int(after[0]) if after.size else n
    return decisions
