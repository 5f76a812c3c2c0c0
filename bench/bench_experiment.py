"""The closed loop and the paper's study: speed and response latency.

Figures (each against a baseline measured in the same run):
- study speed: simulated seconds per wall second for the whole study (default: the
  paper's 5 participants x 3 trials x 2 modes, 20 s holds, all cores, the glove over the
  wire), against the same study with scoring disabled (worker, sensors, wire bytes and
  robot only: what the ergonomics engine and the assistant cost); the goal is >= 60x;
  and per CPU second of every process (the study's own cost on a shared machine);
- loop speed: one robot-assisted session, simulated s per wall s with scoring and the
  assistant on, against the same session with scoring disabled (sensors, codec, worker
  and robot only): the cost of the ergonomics engine in the loop;
- response latency (simulated time, the robot's clock): from the data time of the first
  frame outside the window to the first joint motion of Baxter's holding arm, minus the
  assistant's transient filter (1 s, by design), median and p95 over the study's
  responses, against the camera frame interval measured in the same run;
- decision compute time (wall): handling the camera frame that triggers a response
  (scoring, assistant, move planning on the simulated Baxter), against the camera frame
  interval (the budget a live loop must stay under).

    python bench/bench_experiment.py [--participants 5] [--trials 3] [--hold 20]
                                     [--jobs N] [--json PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Figure, report  # noqa: E402
from ergoglove.ergonomics.skeleton import Skeleton  # noqa: E402
from ergoglove.experiment import (  # noqa: E402
    SessionSpec,
    StudyConfig,
    build_session,
    run_session,
    run_study,
)
from ergoglove.loop import ClosedLoop  # noqa: E402


def cpu_s() -> float:
    """CPU seconds (user + system) of this process and of its finished children (the
    study's worker processes): what a study costs whatever else the machine runs."""
    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        r = resource.getrusage(who)
        total += r.ru_utime + r.ru_stime
    return total


def one_session(cfg: StudyConfig, score: bool) -> tuple[float, float]:
    """(simulated s, wall s) of one robot-assisted session (participant 3 of 5)."""
    spec = SessionSpec(0, 2, "robot_assisted", 0, 1.79, "male")
    t0 = time.perf_counter()
    if score:
        r = run_session(spec, cfg)
        return r.sim_time_s, time.perf_counter() - t0
    loop = build_session(spec, dataclasses.replace(cfg, score=False))
    loop.calibrate()
    for name in cfg.targets:
        loop.set_target(name)
        loop.advance(loop.t + 3.0 + cfg.hold_s)
    return loop.t, time.perf_counter() - t0


class _Timed(ClosedLoop):
    """Times the handling of each camera frame; keeps those that issued a decision (and
    the frames' times, for the camera interval)."""

    decision_wall: list[float]

    cam_t: list[float]

    def _on_skeleton(self, sk: Skeleton) -> None:
        self.cam_t.append(float(sk.timestamp))
        n = len(self.responses)
        t0 = time.perf_counter()
        super()._on_skeleton(sk)
        if len(self.responses) > n:
            self.decision_wall.append(time.perf_counter() - t0)


def decision_compute(cfg: StudyConfig) -> tuple[float, float]:
    """(mean wall s per decision frame, camera frame interval s)."""
    spec = SessionSpec(0, 4, "robot_assisted", 0, 1.90, "male")
    loop = build_session(spec, cfg)
    timed = _Timed(loop.robot, loop.sensors, loop.config, person_id="bench")
    timed.decision_wall = []
    timed.cam_t = []
    timed.calibrate()
    for name in cfg.targets:
        timed.set_target(name)
        timed.advance(timed.t + 8.0)
    return float(np.mean(timed.decision_wall)), float(np.median(np.diff(timed.cam_t)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=5)
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--hold", type=float, default=20.0)
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    cfg = StudyConfig(participants=a.participants, trials=a.trials, hold_s=a.hold)
    cmd = "python bench/bench_experiment.py"

    load0 = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), cpu_s()
    study = run_study(cfg, jobs=a.jobs)
    wall, cpu = time.perf_counter() - t0, cpu_s() - c0
    s = study.summary()
    sim = float(s["simulated_s"])
    print(f"study: {s['sessions']} sessions, {sim:.0f} s simulated in {wall:.1f} s wall",
          file=sys.stderr)
    t0, c0 = time.perf_counter(), cpu_s()
    bare = run_study(dataclasses.replace(cfg, score=False), jobs=a.jobs)
    wall_bare, cpu_bare = time.perf_counter() - t0, cpu_s() - c0
    sim_bare = float(bare.summary()["simulated_s"])
    lat = [v for sess in study.sessions for tr in sess.targets for v in tr.latencies_s
           if np.isfinite(v)]

    sim_on, wall_on = one_session(cfg, score=True)
    sim_off, wall_off = one_session(cfg, score=False)
    dec_wall, frame_dt = decision_compute(cfg)

    figures = [
        Figure("experiment: whole study, simulated s per wall s", sim / wall, "x real time",
               "the same study with scoring disabled", sim_bare / wall_bare, "higher", cmd),
        # On a shared machine the wall figure is what the others leave: the CPU figure
        # is the study's own cost (x the cores = the wall figure of an idle machine).
        Figure("experiment: whole study, simulated s per CPU s (every process)", sim / cpu,
               "x real time", "the same study with scoring disabled", sim_bare / cpu_bare,
               "higher", cmd),
        Figure("experiment: one assisted session with scoring, simulated s per wall s",
               sim_on / wall_on, "x real time", "the same session with scoring disabled",
               sim_off / wall_off, "higher", cmd),
        Figure("experiment: response latency median (first frame outside the window to "
               "the robot's first joint motion, minus the 1 s transient)",
               float(np.median(lat)), "s", "camera frame interval", frame_dt, "lower", cmd),
        Figure("experiment: response latency p95 (as above)", float(np.percentile(lat, 95)),
               "s", "camera frame interval", frame_dt, "lower", cmd),
        Figure("experiment: compute per decision frame (score, assistant, move planning)",
               dec_wall * 1e3, "ms", "camera frame interval", frame_dt * 1e3, "lower", cmd),
    ]
    # The wall figures are what the machine left the study: say how loaded it was (1-min
    # load average before the study and after the whole run; its own processes count).
    load1 = os.getloadavg()[0]
    details = {f.name: {"load": load1, "load_text": f"{load0:.2f} before, {load1:.2f} after"}
               for f in figures}
    report(figures, a.json, details)
    print(f"study wall time: {wall:.1f} s; responses: {len(lat)}, latency max "
          f"{max(lat) if lat else float('nan'):.3f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
