"""``ergoglove demo``: the whole system on one machine with no hardware.

The glove is the real firmware core built for Linux (``build/glove-sim`` on a pty, its
two BNO055s set live over UDP from the simulated worker's arm); the worker is a person
of the study's population (``ergoglove.experiment``: height 168..190 cm, a 0.9 kg tool,
the study's box and targets); the robot is the simulated Baxter holding the box. The
worker takes the calibration postures, then reaches for a few targets in wall-clock
time while the assistant scores RULA from the glove's stream and the camera and asks
the robot to move the box when the posture is not ergonomic.

Everything goes through the one session path (``recording.Session``): the MCAP file it
writes replays exactly (``ergoglove replay FILE`` exits 0). Then the plots and the HTML
report are drawn from that file, and a summary printed.

Exit status: 0 only if the session ran - glove samples flowed, no decoder errors, the
assistant acted and the score fell into the ergonomic window; 1 if it ran but one of
those failed; 130 on Ctrl-C. glove-sim is stopped on every way out.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO, Any

import numpy as np

from .monitor.state import CAUSE_TEXT, MonitorState, describe_response

# Targets of the full task set (sim/study.py): a face turned away (the wrist, 5 and 6,
# and the elbow, 3), a recess (the upper arm, 1), out to the side (the forearm, 4, and the
# upper arm, 2), low (3): the first three already answer four causes or more. The turned
# face comes first, while the box is at its start: once other responses have brought it
# nearer the worker, turning it about the target swings the wide box's far end out of the
# robot's workspace and the response is refused.
DEFAULT_TARGETS: tuple[str, ...] = ("twist", "pocket", "side", "low")
# Seed 3 draws a participant whose calibration passes at the first attempt, which keeps
# the default demo short; other seeds may repeat a posture (shown as it happens).
DEFAULT_SEED = 3
DEFAULT_DURATION_S = 30.0
MIN_TARGET_S = 6.0  # reach (~1.5 s) + transient (1 s) + the box's move + time in the window
WINDOW_HOLD_S = 1.0  # "in the window" = below the threshold this long (as the study)
RECORDING = "ergoglove-demo.mcap"
REPORT = "ergoglove-demo-report.html"
SUMMARY = "ergoglove-demo-summary.json"


class DemoError(Exception):
    """The demo could not start (one line for the user)."""


@dataclass(frozen=True)
class DemoOptions:
    duration_s: float = DEFAULT_DURATION_S  # for the targets, after the calibration
    seed: int = DEFAULT_SEED
    out: Path = Path(".")
    targets: tuple[str, ...] = DEFAULT_TARGETS
    headless: bool = False
    glove_sim: str | None = None
    foxglove: int | None = None  # serve the session live to Foxglove on this port
    robot: str = "baxter-sim"  # or rosbridge://HOST:9090: a real Baxter holds the box
    # The settings the session takes (experiment.study_settings: assistant.* and
    # scoring.* given explicitly), and what the recording says of them (the CLI's
    # settings_record: file, values, sources).
    settings: tuple[tuple[str, Any], ...] = ()
    settings_record: dict[str, Any] | None = None
    # --arm, the working arm (docs/ergonomics.md): both arms scored; None: the glove's
    # arm alone (the study's choice)
    arm: str | None = "auto"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s >= MIN_TARGET_S):
            raise DemoError(f"--duration must be at least {MIN_TARGET_S:g} s (one target)")
        if self.duration_s > 3600:
            raise DemoError("--duration must be at most 3600 s")
        if self.seed < 0:
            raise DemoError("--seed must be >= 0")
        if self.robot != "baxter-sim":
            from .robot.factory import ROBOT_CHOICES
            from .robot.rosbridge import parse_rosbridge_url
            try:
                parse_rosbridge_url(self.robot)
            except ValueError:
                raise DemoError(f"--robot must be {ROBOT_CHOICES}, got {self.robot!r}") from None
        from .experiment import StudyConfig, study_configs
        from .sim.study import full_tasks
        try:  # a combination the assistant refuses is one line before glove-sim starts
            study_configs(StudyConfig(settings=self.settings))
        except ValueError as e:
            raise DemoError(f"settings: {e}") from None
        TARGETS = full_tasks().names  # noqa: N806
        bad = [t for t in self.targets if t not in TARGETS]
        if bad or not self.targets:
            raise DemoError(f"--targets: {','.join(bad) or 'none given'}: the box's targets "
                            f"are {','.join(TARGETS)}")

    def plan(self) -> tuple[tuple[str, ...], float]:
        """The targets that fit the duration (at least MIN_TARGET_S each), and the time
        each gets."""
        n = max(1, min(len(self.targets), int(self.duration_s // MIN_TARGET_S)))
        return self.targets[:n], self.duration_s / n


@dataclass
class TargetSummary:
    target: str
    t_cue: float
    t_end: float = math.nan
    decisions: list[dict[str, Any]] = field(default_factory=list)
    mean_score: float = math.nan  # valid frames of the last third of the slot
    max_score: int = 0
    final_score: int | None = None
    time_to_window_s: float = math.nan  # after the reach and the last response

    @property
    def in_window(self) -> bool:
        return math.isfinite(self.time_to_window_s)


@dataclass
class DemoResult:
    person: str = ""
    seed: int = 0
    calibration: list[str] = field(default_factory=list)
    calibration_s: float = 0.0
    samples: int = 0
    gaps: int = 0
    decoder_errors: int = 0
    decoder: dict[str, int] = field(default_factory=dict)
    skeleton_frames: int = 0
    steps: int = 0
    targets: list[TargetSummary] = field(default_factory=list)
    decisions_by_cause: dict[str, int] = field(default_factory=dict)
    # The causes whose response the robot carried out to the end (accepted, done).
    causes_answered: list[int] = field(default_factory=list)
    latencies_s: list[float] = field(default_factory=list)
    wall_latencies_s: list[float] = field(default_factory=list)
    files: dict[str, str] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    interrupted: str = ""
    wall_s: float = 0.0
    # From the recording: each arm's own scores over the session (both are scored,
    # report.RecordingData.both_arm_stats) and the seconds each was the working arm.
    both_arms: dict[str, dict[str, float | None]] = field(default_factory=dict)
    working_arm_s: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failures and not self.interrupted

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["ok"] = self.ok
        for t, ts in zip(d["targets"], self.targets, strict=True):
            t["in_window"] = ts.in_window
        return _finite(d)


def _finite(v: Any) -> Any:
    """JSON without NaN (null instead): the summary must load anywhere."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite(x) for x in v]
    return v


class _Terminated(Exception):
    """SIGTERM/SIGHUP while the demo runs: unwind through the cleanup like Ctrl-C."""


def _person_of(seed: int) -> tuple[float, str]:
    """A participant of the study's population, drawn from the seed."""
    from .experiment import StudyConfig
    lo, hi = StudyConfig().height_range_m
    rng = np.random.default_rng([seed, 11])
    height = round(float(rng.uniform(lo, hi)), 3)
    sex = "female" if rng.random() < 0.5 else "male"
    return height, sex


def build(opts: DemoOptions, link: Any, state: MonitorState,
          sink_factory: Callable[[Any], Any], on_step: Callable[[Any], None]) -> Any:
    """The study's session (robot-assisted), paced to the wall clock on the live glove."""
    from .experiment import SessionSpec, StudyConfig, build_session
    from .loop import ClosedLoop
    from .sim.study import full_tasks

    height, sex = _person_of(opts.seed)
    # The paper's one-joint responses: the demo shows each cause answered in turn, where
    # the whole-arm default answers every arm cause that is out with one move
    # (AssistantConfig.response_rule, docs/experiment.md).
    # One box for the demo's targets, each where its own part would present it, held as
    # before: from Baxter's neutral-seeded arm (with the study's flipped wrist its twist
    # never settled in the window).
    cfg = StudyConfig(participants=1, trials=1, seed=opts.seed,
                      tasks=dataclasses.replace(full_tasks().centred(), hold_seed=None),
                      settings=(("assistant.response_rule", "paper"), *opts.settings))
    spec = SessionSpec(0, 0, "robot_assisted", 0, height, sex)  # type: ignore[arg-type]
    sim = build_session(spec, cfg)
    # The study's loop settings (its turns re-judged on fresh data among them), paced
    # to the wall clock.
    lc = dataclasses.replace(sim.config, realtime=True, arm=opts.arm)
    robot = sim.robot
    if opts.robot != "baxter-sim":
        # The scene's layout, box and safety on the real robot; its arm must already hold
        # the box at the hold pose (docs/robot.md, first-run checklist).
        from .robot.factory import make_robot
        try:
            robot = make_robot(opts.robot, sim.robot.config)
        except (ValueError, ConnectionError) as e:
            raise DemoError(str(e)) from None
    return ClosedLoop(robot, sim.sensors, lc, person_id=sim.person_id, glove_link=link,
                      sink_factory=sink_factory, tap=state, on_step=on_step)


class _Progress:
    """Headless output: one line a second and a line per event, from its own thread so
    printing never delays the loop."""

    def __init__(self, view: Callable[[], MonitorState], out: IO[str], t0: float) -> None:
        self.view = view
        self._events = 0
        self.out = out
        self.t0 = t0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="demo-progress", daemon=True)
        self.lock = threading.Lock()

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def line(self, text: str) -> None:
        with self.lock:
            print(f"[{time.monotonic() - self.t0:5.1f} s] {text}", file=self.out, flush=True)

    def _run(self) -> None:
        while not self._stop.wait(1.0):
            self.tick()

    def tick(self) -> None:
        s = self.view()
        for text in s.events[self._events:]:
            self.line(text)
        self._events = len(s.events)
        self.line(progress_line(s))

    def flush_events(self) -> None:
        s = self.view()
        for text in s.events[self._events:]:
            self.line(text)
        self._events = len(s.events)


def progress_line(s: MonitorState) -> str:
    """The state in one line (headless progress)."""
    h, f = s.sensors["hand"], s.sensors["forearm"]
    glove = (f"glove {h.rate():3.0f}/{f.rate():3.0f} Hz, {s.samples} samples, {s.gaps} gaps, "
             f"{s.crc_errors} CRC")
    parts = [s.phase or "starting"]
    fr = s.frame
    if fr is not None and s.phase.startswith("target"):
        if fr.valid:
            parts.append(f"RULA arm/wrist {fr.arm_score} (level {level_of(fr.arm_score)})")
        else:
            parts.append("RULA -- (no valid frame)")
        r = s.robot_view
        if r.cause is not None:
            parts.append(f"last cause {int(r.cause)} {CAUSE_TEXT[r.cause]} -> {r.response} "
                         f"({r.state})")
    parts.append(glove)
    return " | ".join(parts)


def level_of(score: int) -> int:
    return 1 if score <= 2 else 2 if score <= 4 else 3 if score <= 6 else 4


def run_demo(opts: DemoOptions, out: IO[str] = sys.stdout,
             live: Any = None) -> DemoResult:
    """Run the demo; ``live``: a context factory ``live(view)`` for the live monitor (None:
    headless progress lines on ``out``)."""
    from .recording import RecordingWriter, SessionInfo
    from .sim.glove_sim import find_sim_binary
    from .sim.sensors import UdpGloveLink
    from .sim.study import full_tasks

    out_dir = opts.out
    if out_dir.exists() and not out_dir.is_dir():
        raise DemoError(f"--out {out_dir} is not a directory")
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        binary = find_sim_binary(opts.glove_sim)
    except Exception as e:  # CliError: one line
        raise DemoError(str(e)) from None
    targets, slot_s = opts.plan()
    res = DemoResult(seed=opts.seed)
    height, sex = _person_of(opts.seed)
    res.person = f"{sex}, {height * 100:.1f} cm, right-handed, 0.9 kg tool"
    wall0 = time.monotonic()
    rec_path = out_dir / RECORDING
    state = MonitorState(source=f"glove-sim ({binary})", calibration="the worker's own",
                         skeleton_source="simulated camera")
    writer: list[Any] = []
    loop: Any = None
    fox: Any = None
    if opts.foxglove is not None:
        from .recording.foxglove_live import FoxgloveLive
        try:
            fox = FoxgloveLive(None, port=opts.foxglove)
        except (OSError, ValueError) as e:
            raise DemoError(str(e)) from None
        print(f"ergoglove demo: Foxglove live view on {fox.url}", file=out, flush=True)

    def sink_factory(pipeline: Any) -> Any:
        from .recording.codec import identify_json
        ident = loop.glove_identify  # announced during calibration, before the recording
        w = RecordingWriter(rec_path, SessionInfo(
            pipeline.calibration, pipeline.config, calibration_source="demo: the worker's "
            "calibration postures", glove_port="glove-sim pty",
            skeleton_source="simulated camera", clock_mono=loop.t, clock_wall=time.time(),
            notes={"demo": {"seed": opts.seed, "person": res.person,
                            "targets": list(targets)},
                   **({} if opts.settings_record is None
                      else {"settings": opts.settings_record})},
            identify=None if ident is None else identify_json(ident)), robot=loop.robot)
        writer.append(w)
        if fox is not None:
            from .recording.foxglove_live import TeeSink
            fox.attach(pipeline.calibration, robot=loop.robot, to_ns=w.log_time_ns)
            return TeeSink(w, fox)
        return w

    n_events = 0

    def view() -> MonitorState:
        """The state with the loop's own context filled in (read on the display thread)."""
        nonlocal n_events
        if loop is not None:
            for _t, text in loop.events[n_events:]:
                state.event(text)
            n_events = len(loop.events)
            stage = loop.calibration_stage
            if stage is not None:
                n = sum(1 for r in loop.stage_results if r.stage == stage) + 1
                what = {"reference": "arm relaxed, elbow at 90 deg, tool forward",
                        "hanging": "arm hanging by the side"}.get(stage, stage)
                state.phase = f"calibration: {stage} posture ({what}), attempt {n}"
            state.robot_status = "moving the box" if loop.robot.is_moving() else "holding"
            if loop.session is not None and state.decoder_counters is None:
                state.decoder_counters = lambda: loop.session.decoder.counters
        return state.snapshot()

    def on_step(step: Any) -> None:
        """Wall-clock latency of each decision: from its frame's data time to the moment
        the loop hands it to the robot (decoding, scoring, the assistant, delivery)."""
        if step.decision is not None and loop.wall_origin is not None:
            now = time.monotonic() - loop.wall_origin
            res.wall_latencies_s.append(now - step.decision.t)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        raise _Terminated(signal.Signals(signum).name)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGHUP)}
    progress: _Progress | None = None
    link: Any = None
    display: Any = None
    try:
        print(f"ergoglove demo: starting {binary.name} on a pty; worker: {res.person}; "
              f"targets {', '.join(targets)} ({slot_s:.0f} s each); seed {opts.seed}",
              file=out, flush=True)
        try:
            link = UdpGloveLink(binary=str(binary))
        except (OSError, RuntimeError, TimeoutError) as e:
            raise DemoError(f"glove-sim did not start: {e}") from None
        except Exception as e:  # CliError from the launcher
            raise DemoError(str(e)) from None
        _ask_identity(link)
        state.source = f"glove-sim on {link.port}"
        state.decoder_counters = lambda: link_counters(loop)
        loop = build(opts, link, state, sink_factory, on_step)
        if live is None:
            progress = _Progress(view, out, wall0)
            progress.start()
            progress.line(f"glove-sim serving on {link.port}, motion over udp port "
                          f"{link.udp_port}")
        else:
            display = live(view)
            display.__enter__()
        def note(text: str) -> None:
            view()  # the loop's own events first, so the story stays in order
            state.event(text)

        # --- calibration: the worker takes the postures, the pipeline checks them
        state.phase = "calibration"
        t_cal0 = loop.t
        loop.calibrate()
        res.calibration = [text for _t, text in loop.events]
        res.calibration_s = loop.t - t_cal0
        state.calibration = "the worker's own (postures taken just now)"

        # --- the assisted session, target by target
        threshold = loop.config.assistant.threshold
        for name in targets:
            ts = TargetSummary(name, loop.t)
            res.targets.append(ts)
            state.phase = f"target {name}: the worker reaches for it"
            note(f"target {name}: cue")
            n_resp = len(loop.responses)
            i0 = len(loop.frames.t)
            loop.set_target(name, tool_normal=full_tasks().task(name).tool)
            t_reach = max(loop.t, loop.worker.moving_until())
            t_end = ts.t_cue + slot_s
            # A response still under way at the end of the slot gets time to finish and
            # the worker time to settle (up to half a slot more), as the study holds only
            # once the response is complete.
            t_cap = t_end + slot_s / 2
            seen = n_resp
            while loop.t < t_cap - 1e-9:
                if loop.t >= t_end - 1e-9 and not _busy(loop, i0, n_resp, t_reach, threshold):
                    break
                loop.advance(min(loop.t + 0.2, t_cap))
                if loop.t >= t_reach:
                    state.phase = f"target {name}: working"
                for r in loop.responses[seen:]:
                    d = r.decision
                    note(f"decision {d.id}: cause {int(d.cause)} {CAUSE_TEXT[d.cause]} "
                         f"(arm score {d.why.arm_score}) -> "
                         f"{describe_response(d.response)}; robot "
                         f"{'accepted' if r.accepted else 'refused: ' + '; '.join(r.reasons)}")
                seen = len(loop.responses)
            ts.t_end = loop.t
            t_arr, s_arr, v_arr = loop.frame_arrays()
            t_arr, s_arr, v_arr = t_arr[i0:], s_arr[i0:], v_arr[i0:]
            resp = loop.responses[n_resp:]
            ts.time_to_window_s = _window_after(loop, i0, n_resp, t_reach, threshold) - ts.t_cue
            tail = (t_arr >= ts.t_cue + slot_s * 2 / 3) & v_arr
            ts.mean_score = float(np.mean(s_arr[tail])) if np.any(tail) else math.nan
            ts.max_score = int(np.max(s_arr[v_arr])) if np.any(v_arr) else 0
            ts.final_score = int(s_arr[v_arr][-1]) if np.any(v_arr) else None
            for r in resp:
                ts.decisions.append({
                    "id": r.decision.id, "cause": int(r.decision.cause),
                    "cause_text": CAUSE_TEXT[r.decision.cause], "accepted": r.accepted,
                    "outcome": r.outcome, "latency_s": r.latency_s,
                    "response": describe_response(r.decision.response)})
            note(f"target {name}: done; max score {ts.max_score}, "
                 f"{len(resp)} decision(s), "
                 + (f"in the window {ts.time_to_window_s:.1f} s after the cue"
                    if ts.in_window else "never in the window"))
        res.wall_s = time.monotonic() - wall0
    except KeyboardInterrupt:
        res.interrupted = "SIGINT"
    except _Terminated as e:
        res.interrupted = str(e)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if display is not None:
            display.__exit__(None, None, None)
        if progress is not None:
            progress.stop()
            view()
            progress.flush_events()
        if loop is not None:
            _collect(loop, res)
        if writer:
            writer[0].close({"reason": res.interrupted or "demo finished",
                             "decoder": res.decoder, "targets": target_slots(res)})
            res.files["recording"] = str(rec_path)
        if link is not None:
            link.close()
        if loop is not None and loop.robot.free_running:
            loop.robot.stop()
            getattr(loop.robot, "close", lambda: None)()
        if fox is not None:
            fox.close()
    if loop is not None and loop.session is not None and not res.interrupted:
        _judge(res, loop)
    if writer and not res.interrupted:
        _report(rec_path, out_dir, res, out)
    summary = out_dir / SUMMARY
    res.files["summary"] = str(summary)
    summary.write_text(json.dumps(res.to_json(), indent=1) + "\n", encoding="utf-8")
    print_summary(res, out)
    return res


def _window_after(loop: Any, i0: int, n_resp: int, t_reach: float, threshold: int) -> float:
    """Loop time from which the score held the window (below the threshold for
    WINDOW_HOLD_S), after the reach and the target's last response (NaN: not yet)."""
    from .experiment import _time_to_window
    t, s, v = loop.frame_arrays()
    resp = loop.responses[n_resp:]
    after = max([t_reach] + [r.t_done for r in resp if r.t_done is not None])
    return _time_to_window(t[i0:], s[i0:], v[i0:], after, threshold, WINDOW_HOLD_S) + after


def _busy(loop: Any, i0: int, n_resp: int, t_reach: float, threshold: int) -> bool:
    """A response is executing, the box moving, or the score not yet settled in the
    window after the last response."""
    if loop.robot.is_moving() or (loop.assistant is not None
                                   and loop.assistant.executing is not None):
        return True
    return not math.isfinite(_window_after(loop, i0, n_resp, t_reach, threshold))


def link_counters(loop: Any) -> dict[str, int]:
    """The decoder counters of the glove link: the session's, plus the calibration
    phase's (before the session started)."""
    if loop is None:
        return {}
    total: dict[str, int] = dict(loop._pre.counters) if loop._pre is not None else {}
    if loop.session is not None:
        for k, v in loop.session.decoder.counters.items():
            total[k] = total.get(k, 0) + v
    return total


def _collect(loop: Any, res: DemoResult) -> None:
    res.decoder = link_counters(loop)
    res.decoder_errors = sum(res.decoder.get(k, 0) for k in (
        "crc_errors", "truncated", "oversize", "bad_version", "unknown_type", "malformed"))
    if loop.session is not None:
        c = loop.session.counters
        res.samples, res.skeleton_frames, res.steps = c.samples, c.skeletons, c.steps
        res.gaps = loop.session.decoder.tracker.gaps
    # A response still executing when its target's slot ended (the slot waits at most half
    # a slot more) finishes during the next one: its target's entry takes the final outcome.
    final = {r.decision.id: r for r in loop.responses}
    for ts in res.targets:
        for d in ts.decisions:
            if (r := final.get(d["id"])) is not None:
                d.update(accepted=r.accepted, outcome=r.outcome, latency_s=r.latency_s)
    for r in loop.responses:
        k = f"{int(r.decision.cause)} {CAUSE_TEXT[r.decision.cause]}"
        res.decisions_by_cause[k] = res.decisions_by_cause.get(k, 0) + 1
        if r.accepted and r.outcome == "done":
            res.causes_answered = sorted({*res.causes_answered, int(r.decision.cause)})
        if r.accepted and math.isfinite(r.latency_s):
            res.latencies_s.append(r.latency_s)


def _judge(res: DemoResult, loop: Any) -> None:
    if res.samples == 0:
        res.failures.append("no glove samples reached the session")
    if res.decoder_errors:
        res.failures.append(f"{res.decoder_errors} decoder errors on the glove link")
    done = [r for r in loop.responses if r.accepted and r.outcome == "done"]
    if not done:
        res.failures.append("the assistant never acted (no response carried out)")
    # The window after a response at one target at least: a short slot may end before a
    # second response (an edge posture answered again through the assistant's hysteresis)
    # has settled; the summary lists every target's outcome.
    settled = [t for t in res.targets if t.in_window and t.decisions]
    if done and not settled:
        res.failures.append("the score never settled in the window after a response")


def _ask_identity(link: Any) -> None:
    """Ask the glove who it is (its power-up IDENTIFY went out before the link opened):
    the answer arrives during calibration and goes into the recording's session info."""
    from .protocol.commands import Command
    from .transport import TransportError
    with contextlib.suppress(TransportError, OSError):
        link.transport.write(Command.identify(1).wire())


def target_slots(res: DemoResult) -> list[dict[str, Any]]:
    """The target slots that ended (name, start, end on the session clock), as the
    recording's session_end holds them for the report."""
    return [{"name": t.target, "start": t.t_cue, "end": t.t_end} for t in res.targets
            if math.isfinite(t.t_end)]


def _report(rec_path: Path, out_dir: Path, res: DemoResult, out: IO[str]) -> None:
    from .report import load_recording, write_figures, write_report
    try:
        data = load_recording(rec_path)
        res.both_arms = {arm: {k: (v if math.isfinite(v) else None)
                               for k, v in data.both_arm_stats(arm).items()}
                         for arm in sorted(data.both_arms)}
        res.working_arm_s = data.working_arm_time()
        for name, p in write_figures(data, out_dir).items():
            res.files[name] = str(p)
        res.files["report"] = str(write_report(data, out_dir / REPORT))  # slots: recorded
    except Exception as e:  # the session ran; a failed figure must not hide its summary
        res.failures.append(f"report: {type(e).__name__}: {e}")


def print_summary(res: DemoResult, out: IO[str]) -> None:
    p = lambda s="": print(s, file=out)  # noqa: E731
    p()
    p("=== ergoglove demo: summary ===")
    p(f"worker: {res.person} (seed {res.seed})")
    p(f"calibration: {res.calibration_s:.1f} s; " + "; ".join(res.calibration))
    p(f"glove: {res.samples} samples, {res.gaps} gaps, {res.decoder_errors} decoder errors "
      f"({res.decoder.get('crc_errors', 0)} CRC, {res.decoder.get('dropped_bytes', 0)} "
      f"bytes dropped while synchronising); camera: {res.skeleton_frames} frames; "
      f"{res.steps} scored steps")
    if res.targets:
        p("RULA arm/wrist score per target (max / final / mean of the last third; "
          "decisions; time to the window):")
        for t in res.targets:
            dec = ", ".join(f"cause {d['cause']} {d['outcome']}" for d in t.decisions) or "none"
            ttw = f"{t.time_to_window_s:.1f} s" if t.in_window else "never"
            mean = f"{t.mean_score:.2f}" if math.isfinite(t.mean_score) else "-"
            p(f"  target {t.target}: max {t.max_score}, final {t.final_score}, mean {mean}; "
              f"decisions: {dec}; window after {ttw}")
    if res.both_arms:
        def _f(v: float | None) -> str:
            return "-" if v is None else f"{v:.2f}"
        arms = "; ".join(
            f"{arm} table A {_f(b['a_mean'])}..{_f(b['a_max_mean'])}, grand "
            f"{_f(b['grand_mean'])} (working {res.working_arm_s.get(arm, 0.0):.0f} s)"
            for arm, b in res.both_arms.items())
        p(f"both arms (mean, best..worst where the wrist is unknown): {arms}")
    if res.decisions_by_cause:
        p("decisions per cause: " + ", ".join(f"{k}: {v}" for k, v in
                                               sorted(res.decisions_by_cause.items())))
    else:
        p("decisions per cause: none")
    p(f"causes answered (the robot's response carried out): "
      f"{', '.join(map(str, res.causes_answered)) or 'none'} "
      f"({len(res.causes_answered)} of 6)")
    if res.latencies_s:
        lat = np.asarray(res.latencies_s) * 1e3
        p(f"response latency (first non-ergonomic frame to robot motion, minus the "
          f"transient): median {np.median(lat):.0f} ms, max {np.max(lat):.0f} ms "
          f"over {lat.size}")
    if res.wall_latencies_s:
        lat = np.asarray(res.wall_latencies_s) * 1e3
        p(f"decision delivery (triggering frame's data time to the robot command, wall "
          f"clock): median {np.median(lat):.1f} ms, max {np.max(lat):.1f} ms")
    p(f"wall time: {res.wall_s:.1f} s")
    p("files:")
    for k, v in res.files.items():
        p(f"  {k}: {v}")
    if res.interrupted:
        p(f"interrupted ({res.interrupted}): the recording is finished and readable")
    elif res.failures:
        for f in res.failures:
            p(f"FAILED: {f}")
    else:
        p("OK: samples flowed, no decoder errors, the assistant acted and the score "
          "settled in the window")
    out.flush()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m ergoglove.demo`` = ``ergoglove demo``."""
    from .cli import main as cli_main
    return cli_main(["demo", *(argv if argv is not None else sys.argv[1:])])


__all__ = ["DemoError", "DemoOptions", "DemoResult", "main", "run_demo"]

if __name__ == "__main__":
    sys.exit(main())
