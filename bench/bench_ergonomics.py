"""Frames scored per second by the ergonomics engine, against baselines in the same run.

Measured (synthetic worker: skeleton 30 Hz, glove 100 Hz, output at the glove rate):
- wrist: two quaternions -> ISB wrist angles, vectorised, vs scipy.spatial.Rotation
  doing the same steps (relative, reference removed, ZXY Euler) vectorised;
- chain, vectorised: score_recording + decide_recording (skeleton smoothing on / off)
  vs a straightforward per-frame loop (scipy Rotation per sample + scalar rula steps);
- chain, stream: StreamScorer.push_* + Assistant.update per sample vs the same naive loop;
- stream parts: StreamScorer.push_glove, and push_skeleton + Assistant.update, per call,
  vs ReferenceStreamScorer (the vectorised functions applied to one frame, the previous
  stream implementation) with the same Assistant.  Skeleton frames are sliced before
  timing; every decision is marked done at once so the assistant keeps deciding.

Ratios > 1 mean faster than the baseline.  Not a test; timings vary by machine.

    python bench/bench_ergonomics.py [--seconds 60] [--json out.json]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ergoglove import rula
from ergoglove.assistant import Assistant, decide_recording
from ergoglove.ergonomics import quat
from ergoglove.ergonomics.angles import skeleton_angles
from ergoglove.ergonomics.calibration import PersonCalibration
from ergoglove.ergonomics.scoring import ReferenceStreamScorer, StreamScorer, score_recording
from ergoglove.ergonomics.skeleton import JOINTS, Skeleton

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Figure, report  # noqa: E402


def _worker(seconds: float, rng: np.random.Generator):  # type: ignore[no-untyped-def]
    ts = np.arange(0, seconds, 1 / 30)
    tg = np.arange(0, seconds, 1 / 100) + 0.001
    pos = np.full((ts.size, len(JOINTS), 3), np.nan)

    def put(name: str, xyz: np.ndarray) -> None:
        pos[:, JOINTS.index(name)] = xyz

    one = np.ones(ts.size)
    for name, xyz in {"pelvis": (0, 0, 1.0), "torso": (0, 0, 1.25), "neck": (0, 0, 1.5),
                      "head": (0, 0, 1.7), "left_shoulder": (-0.19, 0, 1.5),
                      "right_shoulder": (0.19, 0, 1.5), "left_hip": (-0.1, 0, 1.0),
                      "right_hip": (0.1, 0, 1.0), "left_elbow": (-0.19, 0, 1.2),
                      "left_wrist": (-0.19, 0.05, 0.95)}.items():
        put(name, np.outer(one, xyz))
    fl = np.radians(40 * np.sin(0.5 * ts))
    el = np.radians(90 + 30 * np.sin(0.7 * ts))
    u = np.stack([0 * ts, np.sin(fl), -np.cos(fl)], -1)
    f = np.stack([0 * ts, np.sin(fl + el), -np.cos(fl + el)], -1)
    sh = np.outer(one, (0.19, 0, 1.5))
    put("right_elbow", sh + 0.3 * u)
    put("right_wrist", sh + 0.3 * u + 0.26 * f)
    pos += rng.normal(scale=0.004, size=pos.shape)
    sk = Skeleton(pos, timestamp=ts, camera=np.array([0.0, 2.5, 1.4]))
    # Glove: forearm about x with the elbow, hand flexing +-25 deg about the forearm z.
    ang = np.interp(tg, ts, fl + el) - np.pi / 2
    qf = quat.from_axis_angle(np.array([1.0, 0, 0]), ang)
    qw = quat.from_axis_angle(np.array([0, 0, 1.0]), np.radians(25 * np.sin(1.1 * tg)))
    qh = quat.qmul(qf, qw)
    return sk, tg, qh, qf


def _calibration() -> PersonCalibration:
    return PersonCalibration(
        person="bench", arm="right", upper_arm_length=0.3, lower_arm_length=0.26,
        angle_offsets={}, wrist_reference=(1.0, 0.0, 0.0, 0.0),
        forearm_mounting=(1.0, 0.0, 0.0, 0.0), source="bench")


def _best(fn: Callable[[], object], repeat: int = 3) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _scipy_wrist(qh: np.ndarray, qf: np.ndarray, ref: np.ndarray) -> np.ndarray:
    def r(q: np.ndarray) -> Rotation:
        return Rotation.from_quat(np.roll(q, -1, axis=-1))  # scipy is scalar-last

    w = r(ref).inv() * (r(qf).inv() * r(qh))
    return w.as_euler("ZXY", degrees=True)


def _naive_frame(ts, pos, tg, qh, qf, cal, j):  # type: ignore[no-untyped-def]
    """A straightforward per-sample implementation of the same chain."""
    i = int(np.searchsorted(ts, tg[j], side="right")) - 1
    sk = Skeleton(pos[i])
    a = skeleton_angles(sk, "right")
    w = _scipy_wrist(qh[j], qf[j], np.array(cal.wrist_reference))
    ua = rula.upper_arm_score(float(a.upper_arm_flexion),
                              abducted=bool(a.upper_arm_abduction > 10))
    la = rula.lower_arm_score(float(a.elbow_flexion), bool(abs(a.forearm_lateral) > 10))
    wr = rula.wrist_score(0.0 if abs(w[0]) <= 5 else float(w[0]), bool(abs(w[1]) > 10))
    return rula.table_a(ua, la, wr, rula.wrist_twist_score(bool(abs(w[2]) > 45)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the recording")
    ap.add_argument("--json", type=str, default=None, help="add the figures to this JSON file")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    sk, tg, qh, qf = _worker(args.seconds, rng)
    cal = _calibration()
    model = cal.wrist_model()
    n = tg.size
    rows: list[dict[str, float | str]] = []

    def row(name: str, frames: int, secs: float, base_frames: int, base_secs: float,
            baseline: str) -> None:
        fps, bfps = frames / secs, base_frames / base_secs
        rows.append({"measure": name, "frames_per_s": fps, "us_per_frame": 1e6 / fps,
                     "baseline": baseline, "baseline_frames_per_s": bfps,
                     "ratio": fps / bfps})

    ref = np.array(cal.wrist_reference)
    t_ours = _best(lambda: model.angles(qh, qf))
    t_scipy = _best(lambda: _scipy_wrist(qh, qf, ref))
    row("wrist angles (vectorised)", n, t_ours, n, t_scipy, "scipy Rotation, vectorised")

    m = 300  # the naive loop is slow; time it on a slice
    t_naive = _best(lambda: [_naive_frame(sk.timestamp, sk.positions, tg, qh, qf, cal, j)
                             for j in range(m)], repeat=2)

    def chain(smoothing: bool) -> None:
        kw = {} if smoothing else {"smoothing": None}
        rec = score_recording(sk, tg, qh, qf, cal, **kw)  # type: ignore[arg-type]
        decide_recording(rec, cal)

    row("full chain -> decision, vectorised, smoothed", n, _best(lambda: chain(True)),
        m, t_naive, "naive per-frame loop (scipy + scalar rula)")
    row("full chain -> decision, vectorised, unsmoothed", n, _best(lambda: chain(False)),
        m, t_naive, "naive per-frame loop (scipy + scalar rula)")

    frames = [sk[i] for i in range(sk.timestamp.size)]

    def stream_parts(scorer: type[StreamScorer] | type[ReferenceStreamScorer],
                     count: int) -> tuple[float, int, float, int, float]:
        """One pass over ``count`` glove samples: (glove s, glove calls, skeleton +
        decision s, skeleton calls, whole loop s)."""
        pc = time.perf_counter
        sc = scorer(cal)
        asst = Assistant(cal)
        ts = sk.timestamp
        i = 0
        t_g = t_s = 0.0
        n_s = 0
        t_start = pc()
        for j in range(count):
            while i < ts.size and ts[i] <= tg[j]:
                t0 = pc()
                d = asst.update(sc.push_skeleton(frames[i]))
                t_s += pc() - t0
                n_s += 1
                i += 1
                if d is not None:
                    asst.done(d.id)
            t0 = pc()
            f = sc.push_glove(float(tg[j]), qh[j], qf[j])
            t_g += pc() - t0
            d = asst.update(f)
            if d is not None:
                asst.done(d.id)
        return t_g, count, t_s, n_s, pc() - t_start

    def best_parts(scorer: type[StreamScorer] | type[ReferenceStreamScorer], count: int,
                   repeat: int) -> tuple[float, int, float, int, float]:
        runs = [stream_parts(scorer, count) for _ in range(repeat)]
        return (min(r[0] for r in runs), count, min(r[2] for r in runs), runs[0][3],
                min(r[4] for r in runs))

    fast = best_parts(StreamScorer, n, 3)
    ref = best_parts(ReferenceStreamScorer, m, 2)
    row("full chain -> decision, stream (per sample)", n, fast[4], m, t_naive,
        "naive per-frame loop (scipy + scalar rula)")
    row("stream push_glove", fast[1], fast[0], ref[1], ref[0], "ReferenceStreamScorer")
    row("stream push_skeleton + Assistant.update", fast[3], fast[2], ref[3], ref[2],
        "ReferenceStreamScorer")
    row("full chain -> decision, stream, vs reference", n, fast[4], m, ref[4],
        "ReferenceStreamScorer")

    print(f"ergonomics bench: {n} glove samples, {sk.timestamp.size} skeleton frames")
    print(f"{'measure':48s} {'frames/s':>11s} {'us/frame':>9s} {'ratio':>8s}  baseline")
    for r in rows:
        print(f"{r['measure']:48s} {r['frames_per_s']:11.0f} {r['us_per_frame']:9.2f} "
              f"{r['ratio']:7.1f}x  {r['baseline']} ({r['baseline_frames_per_s']:.0f}/s)")
    cmd = "python bench/bench_ergonomics.py"
    report([Figure(f"ergonomics: {r['measure']}", float(r["frames_per_s"]), "frames/s",
                   str(r["baseline"]), float(r["baseline_frames_per_s"]), "higher", cmd)
            for r in rows], args.json)


if __name__ == "__main__":
    main()
