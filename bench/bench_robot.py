"""IK solves per second for the simulated Baxter, against scipy in the same run.

Targets: gripper poses from forward kinematics of random in-limit joint angles (so every
one is reachable), left arm, full pose (position + orientation), tolerances 0.1 mm and
1 mrad. Two cases:
- tracking: seed = the true angles + N(0, 0.1 rad) noise, as the move planner seeds each
  waypoint from the previous one;
- global: seed = Rethink's neutral pose, restarts allowed (ours: up to 20).
Baseline: scipy.optimize.least_squares (trf, joint limits as bounds, finite-difference
Jacobian, default tolerances) on the same residual from the same seed, one attempt.
Success rates are printed beside the rates; a solve counts only if within the tolerances.
(trf with bounds and a finite-difference Jacobian spends many residual evaluations per
solve on this problem; the ratio measures that, not a tuned competitor.)

    python bench/bench_robot.py [--n 100] [--json PATH]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Figure, report  # noqa: E402
from ergoglove.robot import JOINT_LOWER, JOINT_UPPER, NEUTRAL_POSE, ArmKinematics  # noqa: E402
from ergoglove.robot.transforms import rotvec_from_matrix  # noqa: E402

TOL_P, TOL_R = 1e-4, 1e-3


def residual_fn(kin: ArmKinematics, target: np.ndarray):  # type: ignore[no-untyped-def]
    def f(q: np.ndarray) -> np.ndarray:
        t = kin.fk(q)
        return np.concatenate([target[:3, 3] - t[:3, 3],
                               rotvec_from_matrix(target[:3, :3] @ t[:3, :3].T)])
    return f


def ok(kin: ArmKinematics, q: np.ndarray, target: np.ndarray) -> bool:
    r = residual_fn(kin, target)(q)
    return bool(np.linalg.norm(r[:3]) <= TOL_P and np.linalg.norm(r[3:]) <= TOL_R)


def run_ours(kin: ArmKinematics, targets: list[np.ndarray], seeds: list[np.ndarray],
             restarts: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    good = 0
    for i, (t, s) in enumerate(zip(targets, seeds, strict=True)):
        res = kin.ik(t, seed=s, max_restarts=restarts, rng_seed=i)
        good += res.success and ok(kin, res.q, t)
    dt = time.perf_counter() - t0
    return len(targets) / dt, good / len(targets)


def run_scipy(kin: ArmKinematics, targets: list[np.ndarray],
              seeds: list[np.ndarray]) -> tuple[float, float]:
    t0 = time.perf_counter()
    good = 0
    for t, s in zip(targets, seeds, strict=True):
        sol = least_squares(residual_fn(kin, t), np.clip(s, JOINT_LOWER, JOINT_UPPER),
                            bounds=(JOINT_LOWER, JOINT_UPPER), method="trf",
                            max_nfev=400)  # scipy default tolerances (1e-8)
        good += ok(kin, sol.x, t)
    dt = time.perf_counter() - t0
    return len(targets) / dt, good / len(targets)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="targets per case")
    ap.add_argument("--json", default=None, help="append figures to this JSON file")
    a = ap.parse_args()
    kin = ArmKinematics("left")
    rng = np.random.default_rng(2019)
    qs = [rng.uniform(JOINT_LOWER, JOINT_UPPER) for _ in range(a.n)]
    targets = [kin.fk(q) for q in qs]
    near = [kin.clamp(q + rng.normal(0.0, 0.1, 7)) for q in qs]
    neutral = [NEUTRAL_POSE.copy() for _ in qs]
    cmd = "python bench/bench_robot.py"
    figures = []
    for case, seeds, restarts in (("tracking", near, 0), ("global", neutral, 20)):
        ours, ours_ok = run_ours(kin, targets, seeds, restarts)
        base, base_ok = run_scipy(kin, targets, seeds)
        print(f"{case:9s} ours {ours:8.1f} solves/s ({ours_ok:.1%} solved)   "
              f"scipy least_squares {base:8.1f} solves/s ({base_ok:.1%} solved)")
        figures.append(Figure(
            name=f"robot: IK solves/s, {case} seed",
            value=ours, unit="solves/s",
            baseline=(f"scipy least_squares trf+bounds, same seeds (solved: ours "
                      f"{ours_ok:.0%}, scipy {base_ok:.0%})"),
            baseline_value=base, better="higher", command=cmd))
    report(figures, a.json)


if __name__ == "__main__":
    main()
