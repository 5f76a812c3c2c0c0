"""The paper's study (Shafti et al. 2019, section III, Figure 9) in simulation.

Protocol: participants of 179 +- 11 cm (read as the range 168..190 cm, spread evenly),
a box held by one Baxter arm, six numbered targets on it - odd ones on its lower side,
even ones on its upper side - reached in sequence with a 0.9 kg tool in the hand, feet and
trunk still; each target held for 20 s once the robot's response is complete; three trials
in each mode, human-only (the robot holds the box still) and robot-assisted; a
calibration at the start of every trial. Result: the RULA arm/wrist score (table A) per
target and mode, averaged over participants and trials, beside the responses by cause,
the time to reach the ergonomic window and the response latency.

The study's world - layout, participants, the session's worker, sensors and robot - is
``sim/study.py`` (beside the worker model); this module adds the closed loop, runs the
sessions and scores them.

Each session (participant x mode x trial) is independent and seeded from
``(seed, participant, mode, trial)``, so sessions run in parallel processes and the whole
study is deterministic for a seed.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from .assistant import AssistantConfig
from .assistant.causes import Cause, CauseThresholds, active_causes_scalar
from .ergonomics.scoring import ScoringConfig
from .ergonomics.wrist import WristRulaConfig
from .loop import ClosedLoop, LoopConfig
from .robot.safety import IssueCode
from .robot.transforms import rotvec_from_matrix
from .sim.arm import NEUTRAL
from .sim.study import (
    MODES,
    TARGETS,
    SessionSpec,
    StudyConfig,
    StudyLayout,
    build_scene,
    participants,
    session_specs,
)
from .sim.truth import true_score

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "MODES",
    "TARGETS",
    "SessionResult",
    "SessionSpec",
    "StudyConfig",
    "StudyLayout",
    "StudyResult",
    "participants",
    "session_specs",
    "format_table",
    "plot",
    "run_session",
    "run_study",
]

@dataclass
class TargetResult:
    target: str
    mean_score: float  # measured RULA arm score over the hold (valid frames)
    true_score_start: int  # of the worker's planned posture at the start of the hold
    true_mean: float  # of the actual postures during the hold
    valid_fraction: float
    frames: int
    adjust_s: float  # cue -> hold start
    time_to_window_s: float  # cue -> first in-window second after the reach (NaN: never)
    causes: list[int]
    refused: int
    latencies_s: list[float]
    tool_angle_deg: float
    reach_error_m: float
    # Causes the worker's posture at the hold's start holds (true angles, the paper's
    # window): what the target provokes, whether or not a robot answers it.
    provoked: list[int] = field(default_factory=list)
    all_latencies_s: list[float] = field(default_factory=list)  # one per cause, NaN: refused
    would_fire: list[int] = field(default_factory=list)  # human-only: causes not answered
    # Per accepted response: (cause, brought the score back into the window before any
    # other response was needed, first frame outside the window -> back in it (s)).
    outcomes: list[tuple[int, bool, float]] = field(default_factory=list)
    # Per accepted response (as ``outcomes``): the robot's safety layer moved the box less
    # than asked (its 0.15 m step, the workspace, a truncated path: robot/safety.py).
    clamped: list[bool] = field(default_factory=list)


@dataclass
class SessionResult:
    spec: SessionSpec
    targets: list[TargetResult]
    calibration_attempts: int
    sim_time_s: float


_CLAMPS = tuple(f"{c}" for c in (IssueCode.TRANSLATION_CLAMPED, IssueCode.ROTATION_CLAMPED,
                                 IssueCode.WORKSPACE_CLAMPED, IssueCode.PATH_TRUNCATED,
                                 IssueCode.DISPLACEMENT_CLAMPED))


def _was_clamped(reasons: Sequence[str]) -> bool:
    """Whether an accepted move was cut down by the robot (``MoveResult.reasons``)."""
    return any(r.split(":", 1)[0] in _CLAMPS for r in reasons)


def _time_to_window(t: FloatArray, score: npt.NDArray[np.int64], valid: npt.NDArray[np.bool_],
                    t_cue: float, threshold: int, hold_s: float) -> float:
    """First t_w >= t_cue (here: the end of the reach) from which every valid frame for
    ``hold_s`` is below the threshold, as t_w - t_cue."""
    sel = t >= t_cue
    t, score, valid = t[sel], score[sel], valid[sel]
    bad = valid & (score >= threshold)
    ok = valid & (score < threshold)
    n = t.shape[0]
    j_bad = n  # next bad frame index at or after i
    nxt = np.empty(n, dtype=np.int64)
    for i in range(n - 1, -1, -1):
        if bad[i]:
            j_bad = i
        nxt[i] = j_bad
    for i in range(n):
        if not ok[i]:
            continue
        end_t = t[nxt[i]] if nxt[i] < n else math.inf
        if end_t - t[i] >= hold_s and (nxt[i] < n or t[-1] - t[i] >= hold_s):
            return float(t[i] - t_cue)
    return math.nan


# The settings (ergoglove.config keys) the study takes when given explicitly: the
# assistant's and the scorer's. The rest is the study's own: its participants (height,
# arm, tool and load: person.*), its world and the paper's rules below.
STUDY_SETTINGS = ("assistant.", "scoring.")


def study_settings(settings: Any) -> tuple[tuple[str, Any], ...]:
    """The explicitly given settings of a :class:`~ergoglove.config.Config` the study
    honours, as ``StudyConfig.settings``."""
    from .config import all_keys
    return tuple((k, settings.get(k)) for k in all_keys()
                 if k.startswith(STUDY_SETTINGS) and settings.source_of(k) != "default")


def study_configs(cfg: StudyConfig) -> tuple[AssistantConfig, ScoringConfig]:
    """The assistant's and the scorer's configuration of every session: the study's
    fixed choices, then ``cfg.settings``, then ``cfg.hysteresis_deg`` (--hysteresis).
    Raises ValueError for a combination the assistant refuses."""
    # The paper's rules for step 2's +1 and cause 4's trigger: the simulated worker's
    # comfort model and the ground truth (sim.truth) are written in the paper's angles, so
    # the worksheet's positional rule would score an edge the worker cannot see (with it,
    # the worker settles 5-6 cm beyond the shoulder at the ``side`` target and the score
    # stays at 2: docs/experiment.md).
    # Response 6 as a tilt about the horizontal through the target: the study's worker
    # bends the wrist to keep a drill square to a tilted face (the full set's ``bend``),
    # which the note's translation cannot undo (docs/experiment.md, "The wrist causes").
    # Response 5 about the wrist's own flexion axis, which the forearm's roll (the
    # glove's forearm IMU) tilts: the study's shorter participants pronate the forearm
    # at ``twist`` and ``bend``, and a turn about the vertical left their tool lifted.
    assistant: dict[str, Any] = {"tool_length_m": cfg.tool.length_m, "cause4_rule": "paper",
                                 "cause6_response": "tilt", "cause5_axis": "forearm"}
    window: dict[str, Any] = {}
    scoring: dict[str, Any] = {"step2_rule": "paper"}
    wrist: dict[str, Any] = {}
    for key, value in cfg.settings:
        section, _, name = key.partition(".")
        if section == "assistant" and name.startswith("window."):
            window[name.removeprefix("window.")] = value
        elif section == "assistant":
            # the configuration's 0 is "never" (config.assistant_config)
            assistant[name] = (value or None) if name == "execution_timeout_s" else value
        elif section == "scoring" and name.startswith("wrist_"):
            wrist[name.removeprefix("wrist_")] = value
        elif section == "scoring":
            scoring[name] = value
        else:
            raise ValueError(f"{key}: not a setting the study takes ({', '.join(STUDY_SETTINGS)})")
    if cfg.hysteresis_deg is not None:
        assistant["hysteresis_deg"] = cfg.hysteresis_deg
    if window:
        assistant["window"] = replace(CauseThresholds(), **window)
    if wrist:
        scoring["wrist"] = replace(WristRulaConfig(), **wrist)
    return AssistantConfig(**assistant), ScoringConfig(**scoring)


def build_session(spec: SessionSpec, cfg: StudyConfig) -> ClosedLoop:
    scene = build_scene(spec, cfg)
    assistant, scoring = study_configs(cfg)
    # The loop's defaults, as the live tools and the demo run them: among them the
    # wrist's turns chained, each later step re-judged on fresh data once the wrist has
    # settled (LoopConfig.chain_rejudge_turns; docs/experiment.md).
    loop_cfg = LoopConfig(assisted=spec.mode == "robot_assisted", assistant=assistant,
                          scoring=scoring,
                          score_at=cfg.score_at, score=cfg.score)  # type: ignore[arg-type]
    return ClosedLoop(scene.robot, scene.sensors, loop_cfg, person_id=scene.person.name)


@dataclass
class _Quiet:
    n: int
    since: float | None = None


def _present(loop: ClosedLoop, assisted: bool, *, moves: int = 8,
             home: FloatArray | None = None) -> None:
    """``TaskSet.present_each``: the worker lowers the tool to the working posture (in
    the window: the assistant has nothing to answer) and the robot brings the box to
    ``home`` (default: its hold pose; a target's own: ``StudyLayout.hold_pose(task)``) -
    bounded moves through the same checks and planner as every response - before the
    next target is shown. Human-only it moves only to a part's own hold pose (the box
    stays still while a target is worked on). A move the robot refuses leaves the box
    where it is."""
    loop.worker.adopt(loop.t, NEUTRAL, still=True)

    def idle(lp: ClosedLoop) -> bool:
        a = lp.assistant
        return (lp.worker.settled(lp.t) and not lp.robot.is_moving()
                and (a is None or a.executing is None))

    loop.run_until(idle, loop.t + 10.0)
    robot = loop.robot
    if home is None:
        home = getattr(getattr(robot, "config", None), "hold_pose", None)
        if not assisted or home is None:
            return
    r_body = robot.T_base_body[:3, :3]
    for _ in range(moves):
        cur = robot.workpiece_pose().T_base_gripper
        d = home @ np.linalg.inv(cur)
        rv = rotvec_from_matrix(d[:3, :3])
        shift = home[:3, 3] - cur[:3, 3]  # the gripper's, with the turn about the gripper
        if np.linalg.norm(shift) < 1e-3 and np.linalg.norm(rv) < math.radians(0.2):
            return
        res = robot.move_workpiece(r_body.T @ shift, r_body.T @ rv,
                                   pivot_body=robot.point_to_body(cur[:3, 3]),
                                   stamp=robot.now())
        if not res.accepted:
            loop.events.append((loop.t, f"presenting the box: {'; '.join(res.reasons)}"))
            return
        loop.run_until(idle, loop.t + 20.0)


def _hold_part(loop: ClosedLoop, cfg: StudyConfig, name: str) -> None:
    """Each target a new part (``present_each``): the robot holds the part ``name`` is on
    (``Task.part``; the task set's box when it has none) at the same grip."""
    hold_part = getattr(loop.robot, "hold_part", None)
    if hold_part is not None:
        hold_part(cfg.layout.workpiece(cfg.tasks, name))


def run_session(spec: SessionSpec, cfg: StudyConfig) -> SessionResult:
    loop = build_session(spec, cfg)
    loop.calibrate()
    assisted = spec.mode == "robot_assisted"
    threshold = loop.config.assistant.threshold
    results: list[TargetResult] = []
    for k, name in enumerate(cfg.targets):
        if cfg.tasks.present_each:
            # The first target too: the calibration ends with the arm hanging straight,
            # outside the window, and a decision on the reach from there aims at a
            # posture on its way (docs/experiment.md, "The responses to causes 1-4").
            _present(loop, assisted, home=cfg.layout.hold_pose(cfg.tasks.task(name)))
            _hold_part(loop, cfg, name)
        t_cue = loop.t
        n_resp0 = len(loop.responses)
        n_would0 = len(loop.would_fire)
        loop.set_target(name, tool_normal=cfg.tasks.task(name).tool)
        t_arrive = max(t_cue, loop.worker.moving_until())  # end of the initial reach
        quiet = _Quiet(n=len(loop.responses))

        def ready(lp: ClosedLoop, q: _Quiet = quiet) -> bool:
            settled = lp.worker.settled(lp.t)
            if not assisted:
                return settled
            a = lp.assistant
            if a is None:  # scoring disabled (the benchmark's baseline): nothing to wait for
                return settled
            calm = settled and not lp.robot.is_moving() and a.executing is None
            if not calm or len(lp.responses) != q.n:
                q.since = lp.t if calm else None
                q.n = len(lp.responses)
                return False
            if q.since is None:
                q.since = lp.t
            return lp.t - q.since >= cfg.settle_s

        loop.run_until(ready, t_cue + cfg.max_adjust_s)
        t_hold = loop.t
        q_start = loop.worker.goal
        i0 = len(loop.frames.t)
        # Truth during the hold: the actual posture sampled once per second.
        truths: list[int] = []
        t_end = t_hold + cfg.hold_s
        while loop.t < t_end - 1e-9:
            loop.advance(min(loop.t + 1.0, t_end))
            q_now = loop.worker.postures(np.array([loop.t]))[0]
            truths.append(true_score(loop.worker.geometry, q_now, loop.config.scoring).arm_score)
        t_arr, s_arr, v_arr = loop.frame_arrays()
        hs, hv = s_arr[i0:], v_arr[i0:]
        mean = float(np.mean(hs[hv])) if np.any(hv) else math.nan
        resp = loop.responses[n_resp0:]
        reach = loop.worker.last_reach
        ts0 = true_score(loop.worker.geometry, q_start, loop.config.scoring)
        held = active_causes_scalar(ts0.upper_arm_flexion, ts0.upper_arm_abduction,
                                    ts0.elbow_flexion, ts0.forearm_lateral,
                                    ts0.wrist_flexion, ts0.wrist_deviation, CauseThresholds())
        outcomes: list[tuple[int, bool, float]] = []
        acc = [r for r in resp if r.accepted]
        for k, r in enumerate(acc):
            t_from = r.t_done if r.t_done is not None else r.t_decision
            t_next = acc[k + 1].t_decision if k + 1 < len(acc) else t_end
            dt = _time_to_window(t_arr, s_arr, v_arr, t_from, threshold, cfg.window_hold_s)
            back = math.isfinite(dt) and t_from + dt < t_next
            outcomes.append((int(r.decision.cause), back,
                             t_from + dt - r.onset_t if back else math.nan))
        clamped = [_was_clamped(r.reasons) for r in acc]
        results.append(TargetResult(
            target=name,
            mean_score=mean,
            true_score_start=true_score(loop.worker.geometry, q_start,
                                        loop.config.scoring).arm_score,
            true_mean=float(np.mean(truths)) if truths else math.nan,
            valid_fraction=float(np.mean(hv)) if hv.size else 0.0,
            frames=int(hv.size),
            adjust_s=t_hold - t_cue,
            time_to_window_s=_time_to_window(t_arr, s_arr, v_arr, t_arrive, threshold,
                                             cfg.window_hold_s) + (t_arrive - t_cue),
            causes=[int(r.decision.cause) for r in resp],
            refused=sum(1 for r in resp if not r.accepted),
            latencies_s=[r.latency_s for r in resp if r.accepted],
            all_latencies_s=[r.latency_s if r.accepted else math.nan for r in resp],
            tool_angle_deg=reach.tool_angle_deg if reach else math.nan,
            reach_error_m=reach.distance_m if reach else math.nan,
            provoked=[i + 1 for i, h in enumerate(held) if h],
            would_fire=[int(d.cause) for d in loop.would_fire[n_would0:]],
            outcomes=outcomes,
            clamped=clamped,
        ))
    attempts = len(loop.stage_results)
    return SessionResult(spec, results, attempts, loop.t)


# --------------------------------------------------------------------------- the study


@dataclass
class StudyResult:
    config: StudyConfig
    sessions: list[SessionResult]

    def mean_scores(self, mode: str) -> dict[str, float]:
        out: dict[str, float] = {}
        for name in self.config.targets:
            vals = [tr.mean_score for s in self.sessions if s.spec.mode == mode
                    for tr in s.targets if tr.target == name and math.isfinite(tr.mean_score)]
            out[name] = float(np.mean(vals)) if vals else math.nan
        return out

    def _per_target(self, mode: str, key: Callable[[TargetResult], float]
                    ) -> dict[str, list[float]]:
        return {name: [key(tr) for s in self.sessions if s.spec.mode == mode
                       for tr in s.targets if tr.target == name]
                for name in self.config.targets}

    def summary(self) -> dict[str, Any]:
        """Everything as JSON-ready values; deterministic for a seed (no wall times)."""
        cfg = self.config
        out: dict[str, Any] = {}
        details: dict[str, Any] = {}
        responses: dict[str, Any] = {}
        for mode in cfg.modes:
            out[mode] = {k: _r(v) for k, v in self.mean_scores(mode).items()}
            scores = self._per_target(mode, lambda tr: tr.mean_score)
            truth = self._per_target(mode, lambda tr: tr.true_mean)
            ttw = self._per_target(mode, lambda tr: tr.time_to_window_s)
            adj = self._per_target(mode, lambda tr: tr.adjust_s)
            tool = self._per_target(mode, lambda tr: tr.tool_angle_deg)
            details[mode] = {
                name: {
                    "mean": _r(_mean(scores[name])),
                    "sd": _r(_sd(scores[name])),
                    "n": len(scores[name]),
                    "true_mean": _r(_mean(truth[name])),
                    "time_to_window_s": _r(_mean([v for v in ttw[name] if math.isfinite(v)])),
                    "reached_window_fraction": _r(_frac(ttw[name])),
                    "adjust_s": _r(_mean(adj[name])),
                    "tool_angle_deg": _r(_mean(tool[name])),
                }
                for name in cfg.targets
            }
            causes = [c for s in self.sessions if s.spec.mode == mode for tr in s.targets
                      for c in tr.causes]
            lat = [v for s in self.sessions if s.spec.mode == mode for tr in s.targets
                   for v in tr.latencies_s if math.isfinite(v)]
            refused = sum(tr.refused for s in self.sessions if s.spec.mode == mode
                          for tr in s.targets)
            per_cause: dict[str, Any] = {}
            for c in Cause:
                ci = int(c)
                visits = [(tr.target, tr) for s in self.sessions if s.spec.mode == mode
                          for tr in s.targets]
                outs = [o for _, tr in visits for o in tr.outcomes if o[0] == ci]
                # the same firings split by whether the robot carried them out in full
                full = [o[1] for _, tr in visits
                        for o, cl in zip(tr.outcomes, tr.clamped, strict=True)
                        if o[0] == ci and not cl]
                lat_c = [v for s in self.sessions if s.spec.mode == mode for tr in s.targets
                         for r_c, v in zip(tr.causes, tr.all_latencies_s, strict=True)
                         if r_c == ci and math.isfinite(v)]
                times = [o[2] for o in outs if o[1]]
                per_cause[str(ci)] = {
                    "name": c.name.lower(),
                    "provoked": sum(1 for _, tr in visits if ci in tr.provoked),
                    "provoked_at": sorted({t for t, tr in visits if ci in tr.provoked},
                                          key=cfg.targets.index),
                    "fired": causes.count(ci),
                    "would_fire": sum(tr.would_fire.count(ci) for _, tr in visits),
                    "would_fire_at": sorted({t for t, tr in visits if ci in tr.would_fire},
                                            key=cfg.targets.index),
                    "restored": sum(1 for o in outs if o[1]),
                    "restored_fraction": _r(sum(1 for o in outs if o[1]) / len(outs))
                    if outs else None,
                    "accepted": len(outs),
                    "clamped": len(outs) - len(full),
                    # [accepted, restored, cut down] at each target where it fired
                    "by_target": {name: [sum(1 for o in oc if o[0] == ci),
                                         sum(1 for o in oc if o[0] == ci and o[1]),
                                         sum(1 for o, cl in zip(oc, cc, strict=True)
                                             if o[0] == ci and cl)]
                                  for name in cfg.targets
                                  for oc, cc in [_outcomes_at(visits, name)]
                                  if any(o[0] == ci for o in oc)},
                    "restored_in_full_fraction": _r(sum(full) / len(full)) if full else None,
                    "time_to_window_s": {"median": _r(_median(times)),
                                         "p95": _r(_p95(times))},
                    "latency_s": {"median": _r(_median(lat_c)), "p95": _r(_p95(lat_c)),
                                  "n": len(lat_c)},
                }
            responses[mode] = {
                "per_cause": per_cause,
                "total": len(causes),
                "refused": refused,
                "by_cause": {str(int(c)): causes.count(int(c)) for c in Cause},
                "cause_names": {str(int(c)): c.name.lower() for c in Cause},
                "latency_s": {"mean": _r(_mean(lat)), "median": _r(_median(lat)),
                              "p95": _r(_p95(lat)),
                              "max": _r(max(lat) if lat else math.nan), "n": len(lat)},
            }
        out["details"] = details
        out["responses"] = responses
        out["participants"] = [{"height_m": h, "sex": s} for h, s in participants(cfg)]
        out["config"] = _jsonable(asdict(cfg))
        assistant, _scoring = study_configs(cfg)
        out["assistant"] = {"threshold": assistant.threshold,
                            "hysteresis_deg": assistant.hysteresis_deg}
        out["sessions"] = len(self.sessions)
        out["simulated_s"] = _r(sum(s.sim_time_s for s in self.sessions))
        out["calibration_attempts"] = sum(s.calibration_attempts for s in self.sessions)
        return out


def _outcomes_at(visits: Sequence[tuple[str, TargetResult]], name: str
                 ) -> tuple[list[tuple[int, bool, float]], list[bool]]:
    """Every accepted response's outcome and clamp flag at target ``name``."""
    oc = [o for t, tr in visits if t == name for o in tr.outcomes]
    cc = [c for t, tr in visits if t == name for c in tr.clamped]
    return oc, cc


def _r(v: float) -> float | None:
    return None if not math.isfinite(v) else round(float(v), 4)


def _mean(v: Sequence[float]) -> float:
    f = [x for x in v if math.isfinite(x)]
    return float(np.mean(f)) if f else math.nan


def _sd(v: Sequence[float]) -> float:
    f = [x for x in v if math.isfinite(x)]
    return float(np.std(f)) if len(f) > 1 else (0.0 if f else math.nan)


def _median(v: Sequence[float]) -> float:
    return float(np.median(v)) if len(v) else math.nan


def _p95(v: Sequence[float]) -> float:
    return float(np.percentile(v, 95)) if len(v) else math.nan


def _frac(v: Sequence[float]) -> float:
    return float(np.mean([math.isfinite(x) for x in v])) if len(v) else math.nan


def _jsonable(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _run_indexed(args: tuple[SessionSpec, StudyConfig]) -> SessionResult:
    return run_session(*args)


def run_study(cfg: StudyConfig, *, jobs: int | None = None,
              progress: Callable[[int, int, SessionResult], None] | None = None) -> StudyResult:
    """Run every session (in ``jobs`` processes; default: all cores) and collect them in
    session order, so the result does not depend on which process finished first."""
    specs = session_specs(cfg)
    n_jobs = max(1, min(jobs or os.cpu_count() or 1, len(specs)))
    results: list[SessionResult | None] = [None] * len(specs)
    done = 0
    if n_jobs == 1:
        for spec in specs:
            r = run_session(spec, cfg)
            results[spec.index] = r
            done += 1
            if progress:
                progress(done, len(specs), r)
    else:
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
        # The longest sessions first (the assisted ones: the robot's moves and the
        # settling after them), so that no process is left with a long one at the end
        # while the others idle; the results are put back in session order.
        order = sorted(specs, key=lambda s: (s.mode != "robot_assisted", s.index))
        with ctx.Pool(n_jobs) as pool:
            for r in pool.imap_unordered(_run_indexed, [(s, cfg) for s in order]):
                results[r.spec.index] = r
                done += 1
                if progress:
                    progress(done, len(specs), r)
    return StudyResult(cfg, [r for r in results if r is not None])


# --------------------------------------------------------------------------- goals


def goals(summary: Mapping[str, Any]) -> list[tuple[str, str, bool]]:
    """The issue's goals for this run's task set and settings: (goal, measured, met)."""
    cfg = summary["config"]
    tasks = cfg["tasks"]["name"]
    hyst = cfg.get("hysteresis_deg")
    out: list[tuple[str, str, bool]] = []
    ho, ra = summary.get("human_only"), summary.get("robot_assisted")
    if tasks == "paper" and ho is not None:
        odd = {k: v for k, v in ho.items() if k in ("1", "3", "5")}
        lo = min((v for v in odd.values() if v is not None), default=math.nan)
        out.append(("human-only >= 2.5 at the odd targets",
                    ", ".join(f"{k}: {v:.2f}" for k, v in odd.items() if v is not None),
                    lo >= 2.5))
    if ra is not None:
        bound = 1.2 if tasks != "paper" or hyst == 0 else 1.1
        hi = max((v for v in ra.values() if v is not None), default=math.nan)
        worst = max(ra, key=lambda k: ra[k] if ra[k] is not None else -1)
        out.append((f"assisted <= {bound} at every target", f"max {hi:.2f} (target {worst})",
                    hi <= bound))
    if tasks != "paper":
        pc_h = summary["responses"].get("human_only", {}).get("per_cause", {})
        if pc_h:
            missing = [k for k, v in pc_h.items() if not v["would_fire"]]
            out.append(("every cause fires in human-only",
                        "all six" if not missing else f"never: {', '.join(missing)}",
                        not missing))
        pc_a = summary["responses"].get("robot_assisted", {}).get("per_cause", {})
        if pc_a:
            out.append(_restores_goal(pc_a, pc_h))
    return out


def _restores_goal(pc_a: Mapping[str, Any], pc_h: Mapping[str, Any]
                   ) -> tuple[str, str, bool]:
    """Every cause that fired in the assisted run restored the window in >= 90 % of its
    firings. A cause that did not fire there has no firings to count, so it is left out
    of the check - and named, with how often it fired in human-only (its own goal), so
    a reader sees what was not counted. A cause that fired but had no response accepted
    counts as failed (``restored_fraction`` None), and a run where nothing fired does
    not meet the goal: there is nothing to show it."""
    fr = {k: v["restored_fraction"] for k, v in pc_a.items() if v["fired"]}
    ok = bool(fr) and all(f is not None and f >= 0.9 for f in fr.values())
    measured = ", ".join(f"{k}: {'-' if f is None else f'{f * 100:.0f}%'}"
                         for k, f in sorted(fr.items(), key=lambda kv: int(kv[0])))
    idle = sorted((k for k, v in pc_a.items() if not v["fired"]), key=int)
    if idle:
        what = ", ".join(
            f"{k} (fired {pc_h[k]['would_fire']} times in human-only)" if k in pc_h else k
            for k in idle)
        measured = (f"{measured}; " if measured else "nothing fired; ") + \
            f"not counted, did not fire in assisted: {what}"
    return "each response restores the window in >= 90 % of its firings", measured, ok


def docs_block(result: StudyResult, command: str, wall_s: float) -> str:
    """The run's table, per-cause report and goals as markdown, for docs/experiment.md."""
    s = result.summary()
    cfg = result.config
    modes = [m for m in MODES if m in cfg.modes]
    lines = [f"Measured by `{command}` ({s['sessions']} sessions, {s['simulated_s']:.0f} s "
             f"simulated in {wall_s:.0f} s wall, {s['simulated_s'] / wall_s:.0f}x real time).",
             "", "| target | " + " | ".join(m.replace("_", "-") for m in modes) + " |",
             "|---|" + "---|" * len(modes)]
    for n in cfg.targets:
        side = cfg.tasks.task(n).side
        vals = [s[m][n] for m in modes]
        lines.append(f"| {n} ({side}) | " + " | ".join(
            "-" if v is None else f"{v:.2f}" for v in vals) + " |")
    lines += ["", "| cause | provoked at (true angles) | would fire, human-only | fired, "
              "assisted | restored | to window (median) | latency median / p95 |",
              "|---|---|---|---|---|---|---|"]
    pc_h = s["responses"].get("human_only", {}).get("per_cause", {})
    pc_a = s["responses"].get("robot_assisted", {}).get("per_cause", {})
    for c in Cause:
        k = str(int(c))
        h, a = pc_h.get(k), pc_a.get(k)
        at = ", ".join(h["provoked_at"]) if h else "-"
        wf = f"{h['would_fire']} ({', '.join(h['would_fire_at']) or '-'})" if h else "-"
        if a:
            rf = "-" if a["restored_fraction"] is None else \
                f"{a['restored']} ({a['restored_fraction'] * 100:.0f} %)"
            tw = a["time_to_window_s"]["median"]
            la = a["latency_s"]
            lat = "-" if la["median"] is None else f"{la['median']:.3f} / {la['p95']:.3f} s"
            fired, tws = str(a["fired"]), "-" if tw is None else f"{tw:.1f} s"
        else:
            rf = fired = tws = lat = "-"
        lines.append(f"| {k} {c.name.lower().replace('_', ' ')} | {at or '-'} | {wf} | "
                     f"{fired} | {rf} | {tws} | {lat} |")
    clamps = [f"{k}: {a['clamped']} of {a['accepted']}"
              + ("" if a["restored_in_full_fraction"] is None else
                 f", {a['restored_in_full_fraction'] * 100:.0f} % of the rest restored")
              for k, a in pc_a.items() if a["accepted"]]
    if clamps:
        lines += ["", "Responses the robot cut down (its 0.15 m step, the workspace, a "
                  "truncated path), of those accepted, per cause: " + "; ".join(clamps)
                  + ".", "", "Restored / accepted (cut down) per cause and target: "
                  + "; ".join(f"{k}: " + ", ".join(f"`{t}` {n[1]}/{n[0]} ({n[2]})"
                                                   for t, n in a["by_target"].items())
                              for k, a in pc_a.items() if a["accepted"]) + "."]
    lines += ["", "Goals:", ""]
    for goal, measured, met in goals(s):
        lines.append(f"- {'met' if met else '**not met**'}: {goal} ({measured})")
    return "\n".join(lines) + "\n"


def write_docs(path: str | os.PathLike[str], marker: str, block: str) -> None:
    """Replace the text between ``<!-- marker:begin -->`` and ``<!-- marker:end -->``
    in ``path`` (ValueError if the markers are not there once each, in order)."""
    begin, end = f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->"
    with open(path, encoding="utf-8") as f:
        text = f.read()
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i or text.count(begin) != 1 or text.count(end) != 1:
        raise ValueError(f"{os.fspath(path)}: needs one {begin} ... {end} pair")
    new = text[: i + len(begin)] + "\n" + block + text[j:]
    tmp = f"{os.fspath(path)}.tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(new)
    os.replace(tmp, path)


def docs_marker(cfg: StudyConfig) -> str:
    h = "default" if cfg.hysteresis_deg is None else f"h{cfg.hysteresis_deg:g}"
    return f"experiment:{cfg.tasks.name}:{h}"


# --------------------------------------------------------------------------- output


def format_table(result: StudyResult) -> str:
    cfg = result.config
    cols = [m for m in MODES if m in cfg.modes]
    means = {m: result.mean_scores(m) for m in cols}
    head = "target" + " " * 17 + "  ".join(f"{m:>15}" for m in cols)
    lines = ["RULA arm/wrist score (table A) per target, mean over participants and trials",
             head, "-" * len(head)]
    for name in cfg.targets:
        side = cfg.tasks.task(name).side
        row = f"{name:>6} {side:<15}" + "".join(f"  {means[m][name]:>15.2f}" for m in cols)
        lines.append(row)
    s = result.summary()
    for m in cols:
        r = s["responses"][m]
        by = ", ".join(f"{k}:{v}" for k, v in r["by_cause"].items() if v)
        lat = r["latency_s"]
        lines.append(f"{m}: {r['total']} responses ({by or 'none'}), {r['refused']} refused"
                     + (f", latency mean {lat['mean']:.3f} s" if lat["mean"] is not None else ""))
        lines.append("  cause                      provoked at  fired  restored  "
                     "to window (med)  latency med/p95 (s)"
                     + ("   (human-only: fired = would fire, not sent)"
                        if m == "human_only" else ""))
        for k, pc in r["per_cause"].items():
            if not (pc["provoked"] or pc["fired"] or pc["would_fire"]):
                continue
            at = ",".join(pc["provoked_at"]) or "-"
            frac_c = "-" if pc["restored_fraction"] is None else \
                f"{pc['restored_fraction'] * 100:.0f}%"
            tw, lc = pc["time_to_window_s"]["median"], pc["latency_s"]
            lat_txt = "-" if lc["median"] is None else f"{lc['median']:.3f}/{lc['p95']:.3f}"
            fired = pc["fired"] if m != "human_only" else pc["would_fire"]
            lines.append(f"  {k} {pc['name']:<24} {at:<12} {fired:>5}  {frac_c:>8}  "
                         f"{'-' if tw is None else f'{tw:.1f}':>15}  {lat_txt}")
        ttw = [s["details"][m][n]["time_to_window_s"] for n in cfg.targets]
        frac = [s["details"][m][n]["reached_window_fraction"] for n in cfg.targets]
        lines.append("  time to window (s): " + "  ".join(
            f"{n}:{'-' if v is None else f'{v:.1f}'}({(f or 0) * 100:.0f}%)"
            for n, v, f in zip(cfg.targets, ttw, frac, strict=True)))
    return "\n".join(lines)


def plot(result: StudyResult, path: str | os.PathLike[str]) -> None:
    """Figure 9 (right): RULA per target for both modes, with the spread over sessions."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cfg = result.config
    s = result.summary()
    fig = Figure(figsize=(7.0, 4.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(cfg.targets))
    width = 0.38
    colours = {"human_only": "#c0504d", "robot_assisted": "#4f81bd"}
    labels = {"human_only": "human-only", "robot_assisted": "robot-assisted"}
    for k, m in enumerate(m for m in MODES if m in cfg.modes):
        means = [s["details"][m][n]["mean"] or 0.0 for n in cfg.targets]
        sds = [s["details"][m][n]["sd"] or 0.0 for n in cfg.targets]
        ax.bar(x + (k - 0.5) * width, means, width, yerr=sds, capsize=3,
               color=colours[m], label=labels[m])
    ax.set_xticks(x, [f"{n}\n({cfg.tasks.task(n).side})" for n in cfg.targets])
    ax.set_xlabel("target")
    ax.set_ylabel("RULA arm/wrist score (table A)")
    ax.set_ylim(0, max(4.0, ax.get_ylim()[1]))
    ax.axhline(1.0, color="grey", lw=0.8, ls=":")
    ax.set_title(f"Simulated study: {cfg.participants} participants x {cfg.trials} trials, "
                 f"seed {cfg.seed}", fontsize=10)
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(os.fspath(path))
