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
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .assistant import AssistantConfig
from .assistant.causes import Cause
from .loop import ClosedLoop, LoopConfig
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


@dataclass
class SessionResult:
    spec: SessionSpec
    targets: list[TargetResult]
    calibration_attempts: int
    sim_time_s: float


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


def build_session(spec: SessionSpec, cfg: StudyConfig) -> ClosedLoop:
    scene = build_scene(spec, cfg)
    assistant = AssistantConfig(tool_length_m=cfg.tool.length_m)
    loop_cfg = LoopConfig(assisted=spec.mode == "robot_assisted", assistant=assistant,
                          score_at=cfg.score_at)  # type: ignore[arg-type]
    return ClosedLoop(scene.robot, scene.sensors, loop_cfg, person_id=scene.person.name)


@dataclass
class _Quiet:
    n: int
    since: float | None = None


def run_session(spec: SessionSpec, cfg: StudyConfig) -> SessionResult:
    loop = build_session(spec, cfg)
    loop.calibrate()
    assisted = spec.mode == "robot_assisted"
    threshold = loop.config.assistant.threshold
    results: list[TargetResult] = []
    for name in cfg.targets:
        t_cue = loop.t
        n_resp0 = len(loop.responses)
        loop.set_target(name)
        t_arrive = max(t_cue, loop.worker.moving_until())  # end of the initial reach
        quiet = _Quiet(n=len(loop.responses))

        def ready(lp: ClosedLoop, q: _Quiet = quiet) -> bool:
            settled = lp.worker.settled(lp.t)
            if not assisted:
                return settled
            a = lp.assistant
            calm = settled and not lp.robot.is_moving() and a is not None and a.executing is None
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
            tool_angle_deg=reach.tool_angle_deg if reach else math.nan,
            reach_error_m=reach.distance_m if reach else math.nan,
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
            responses[mode] = {
                "total": len(causes),
                "refused": refused,
                "by_cause": {str(int(c)): causes.count(int(c)) for c in Cause},
                "cause_names": {str(int(c)): c.name.lower() for c in Cause},
                "latency_s": {"mean": _r(_mean(lat)), "median": _r(_median(lat)),
                              "max": _r(max(lat) if lat else math.nan), "n": len(lat)},
            }
        out["details"] = details
        out["responses"] = responses
        out["participants"] = [{"height_m": h, "sex": s} for h, s in participants(cfg)]
        out["config"] = _jsonable(asdict(cfg))
        out["sessions"] = len(self.sessions)
        out["simulated_s"] = _r(sum(s.sim_time_s for s in self.sessions))
        out["calibration_attempts"] = sum(s.calibration_attempts for s in self.sessions)
        return out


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
        with ctx.Pool(n_jobs) as pool:
            for r in pool.imap_unordered(_run_indexed, [(s, cfg) for s in specs]):
                results[r.spec.index] = r
                done += 1
                if progress:
                    progress(done, len(specs), r)
    return StudyResult(cfg, [r for r in results if r is not None])


# --------------------------------------------------------------------------- output


def format_table(result: StudyResult) -> str:
    cfg = result.config
    cols = [m for m in MODES if m in cfg.modes]
    means = {m: result.mean_scores(m) for m in cols}
    head = "target  " + "  ".join(f"{m:>15}" for m in cols)
    lines = ["RULA arm/wrist score (table A) per target, mean over participants and trials",
             head, "-" * len(head)]
    for name in cfg.targets:
        side = "lower" if int(name) % 2 else "upper"
        row = f"{name:>2} {side:<5}" + "".join(f"  {means[m][name]:>15.2f}" for m in cols)
        lines.append(row)
    s = result.summary()
    for m in cols:
        r = s["responses"][m]
        by = ", ".join(f"{k}:{v}" for k, v in r["by_cause"].items() if v)
        lat = r["latency_s"]
        lines.append(f"{m}: {r['total']} responses ({by or 'none'}), {r['refused']} refused"
                     + (f", latency mean {lat['mean']:.3f} s" if lat["mean"] is not None else ""))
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
    ax.set_xticks(x, [f"{n}\n({'lower' if int(n) % 2 else 'upper'})" for n in cfg.targets])
    ax.set_xlabel("target")
    ax.set_ylabel("RULA arm/wrist score (table A)")
    ax.set_ylim(0, max(4.0, ax.get_ylim()[1]))
    ax.axhline(1.0, color="grey", lw=0.8, ls=":")
    ax.set_title(f"Simulated study: {cfg.participants} participants x {cfg.trials} trials, "
                 f"seed {cfg.seed}", fontsize=10)
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(os.fspath(path))
