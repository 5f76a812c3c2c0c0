"""Measure how far CAN's restored ``w`` (SPEC 7.2) is from the sensor's, and what that
does to the rotation, and write the table into protocol/SPEC.md between its markers.

``python protocol/tools/can_w_bound.py [--check]``. Quaternions are drawn uniformly
over rotations, rounded to the BNO055's 2^-14 LSB like the chip's registers, optionally
with the raw norm off by up to ``--norm-lsb`` LSB (the chip's fusion output is not
renormalised after rounding), then sent as CAN does (w >= 0, x, y, z) and restored as
``round(sqrt(max(0, 16384^2 - x^2 - y^2 - z^2)))``.
"""

from __future__ import annotations

import argparse
import math
import random
import sys
from pathlib import Path

SPEC = Path(__file__).resolve().parents[1] / "SPEC.md"
BEGIN, END = "<!-- can-w-bound:begin -->", "<!-- can-w-bound:end -->"
BINS = (90, 120, 150, 170, 180)  # rotation angle up to, degrees


def restore_w(x: int, y: int, z: int) -> int:
    return round(math.sqrt(max(0, 16384**2 - x * x - y * y - z * z)))


def angle(a: list[float], b: list[float]) -> float:
    na, nb = math.sqrt(sum(v * v for v in a)), math.sqrt(sum(v * v for v in b))
    dot = abs(sum(p * q for p, q in zip(a, b, strict=True))) / (na * nb)
    return math.degrees(2 * math.acos(min(1.0, dot)))


def measure(n: int, norm_lsb: int, seed: int) -> dict[int, tuple[int, float]]:
    r = random.Random(seed)
    worst = {b: (0, 0.0) for b in BINS}
    for _ in range(n):
        v = [r.gauss(0, 1) for _ in range(4)]
        s = (16384 + r.uniform(-norm_lsb, norm_lsb)) / math.sqrt(sum(x * x for x in v))
        q = [round(x * s) for x in v]
        if q[0] < 0:
            q = [-x for x in q]
        rot = math.degrees(2 * math.acos(min(1.0, q[0] / math.sqrt(sum(x * x for x in q)))))
        w = restore_w(*q[1:])
        dw, da = abs(w - q[0]), angle([float(x) for x in q], [float(w), *map(float, q[1:])])
        b = next(b for b in BINS if rot <= b)
        worst[b] = (max(worst[b][0], dw), max(worst[b][1], da))
    return worst


def table(n: int, norm_lsb: int, seed: int) -> str:
    exact, off = measure(n, 0, seed), measure(n, norm_lsb, seed + 1)
    lines = [f"Measured by `protocol/tools/can_w_bound.py` over {n} random rotations each:",
             "", f"| rotation up to | max \\|Δw\\|, unit raw | max angle error, unit raw | "
             f"max \\|Δw\\|, raw norm ±{norm_lsb} LSB | "
             f"max angle error, raw norm ±{norm_lsb} LSB |",
             "|---|---|---|---|---|"]
    lo = 0
    for b in BINS:
        (e_w, e_a), (o_w, o_a) = exact[b], off[b]
        lines.append(f"| {lo}–{b}° | {e_w} LSB | {e_a:.3f}° | {o_w} LSB | {o_a:.3f}° |")
        lo = b
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if SPEC.md differs")
    ap.add_argument("-n", type=int, default=200_000)
    ap.add_argument("--norm-lsb", type=int, default=8)
    a = ap.parse_args()
    text = SPEC.read_text()
    i, j = text.index(BEGIN) + len(BEGIN), text.index(END)
    new = text[:i] + "\n" + table(a.n, a.norm_lsb, 2019) + "\n" + text[j:]
    if a.check:
        if new != text:
            print(f"{SPEC}: the can-w-bound table differs from the measurement", file=sys.stderr)
            return 1
        return 0
    SPEC.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
