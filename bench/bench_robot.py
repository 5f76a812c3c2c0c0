"""IK solves per second for the simulated Baxter, against scipy in the same run.

Targets: gripper poses from forward kinematics of random in-limit joint angles (so every
one is reachable), left arm, full pose (position + orientation), tolerances 0.1 mm and
1 mrad. Two cases:
- tracking: seed = the true angles + N(0, 0.1 rad) noise, as the move planner seeds each
  waypoint from the previous one, no restart;
- global: seed = Rethink's neutral pose, up to 20 restarts.
Baseline, the strongest fair alternative doing the same work: scipy.optimize.least_squares
(trf, joint limits as bounds) on the same residual with the same analytic Jacobian
(the geometric Jacobian ours linearises with), the same stopping rule (stop at the first
point within 0.1 mm and 1 mrad: the residual function raises when it is reached), the
same evaluation budget per attempt (100, ours: 100 iterations of one FK + Jacobian) and
the same restarts (the same seed, then uniform draws inside the limits from
``default_rng(i)``). Success rates are printed beside the rates; a solve counts only if
within the tolerances.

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


def residual_jacobian(kin: ArmKinematics, target: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The exact Jacobian of ``residual_fn``: -J_v for the position; for the rotation error
    e = log(R_t R(q)^T), a world-frame turn w of the gripper gives
    R_t R^T exp(-[w]x), so de/dq = -J_r^-1(e) J_w (J_r: SO(3)'s right Jacobian)."""
    t = kin.fk(q)
    jg = kin.jacobian(q)
    e = rotvec_from_matrix(target[:3, :3] @ t[:3, :3].T)
    th = float(np.linalg.norm(e))
    k = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
    jr_inv = np.eye(3) + 0.5 * k
    if th > 1e-9:
        jr_inv += (1.0 / th**2 - (1 + np.cos(th)) / (2 * th * np.sin(th))) * (k @ k)
    return np.vstack([-jg[:3], -jr_inv @ jg[3:]])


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


class _Within(Exception):
    """Raised by the baseline's residual at the first point within the tolerances."""

    def __init__(self, q: np.ndarray) -> None:
        self.q = q


def scipy_ik(kin: ArmKinematics, target: np.ndarray, seed: np.ndarray, restarts: int,
             rng_seed: int, max_nfev: int = 100) -> np.ndarray | None:
    f = residual_fn(kin, target)

    def fun(q: np.ndarray) -> np.ndarray:
        r = f(q)
        if np.linalg.norm(r[:3]) <= TOL_P and np.linalg.norm(r[3:]) <= TOL_R:
            raise _Within(q.copy())  # ours stops here too
        return r

    def jac(q: np.ndarray) -> np.ndarray:
        return residual_jacobian(kin, target, q)

    rng = np.random.default_rng(rng_seed)
    for attempt in range(restarts + 1):
        start = np.clip(seed, JOINT_LOWER, JOINT_UPPER) if attempt == 0 else \
            rng.uniform(JOINT_LOWER, JOINT_UPPER)
        try:
            least_squares(fun, start, jac=jac, bounds=(JOINT_LOWER, JOINT_UPPER),
                          method="trf", max_nfev=max_nfev)
        except _Within as w:
            return w.q
    return None


def run_scipy(kin: ArmKinematics, targets: list[np.ndarray], seeds: list[np.ndarray],
              restarts: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    good = 0
    for i, (t, s) in enumerate(zip(targets, seeds, strict=True)):
        q = scipy_ik(kin, t, s, restarts, i)
        good += q is not None and ok(kin, q, t)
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
        base, base_ok = run_scipy(kin, targets, seeds, restarts)
        print(f"{case:9s} ours {ours:8.1f} solves/s ({ours_ok:.1%} solved)   "
              f"scipy least_squares {base:8.1f} solves/s ({base_ok:.1%} solved)")
        figures.append(Figure(
            name=f"robot: IK solves/s, {case} seed",
            value=ours, unit="solves/s",
            baseline=(f"scipy least_squares trf+bounds, analytic Jacobian, same tolerance, "
                      f"seeds and restarts (solved: ours {ours_ok:.0%}, scipy "
                      f"{base_ok:.0%})"),
            baseline_value=base, better="higher", command=cmd))
    report(figures, a.json)


if __name__ == "__main__":
    main()
