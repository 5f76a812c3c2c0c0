"""A soak: a long session at the full rates (glove 100 Hz as wire bytes, camera 30 Hz) on a
simulated clock, through the recording Session (decoder, glove clock, scorer, assistant,
a robot finishing every decision 0.7 s later).

The glove's crystal runs 50 ppm fast and its counters start just before they wrap
(t_us at 2^32 us, seq at 65536) so that both wraps happen early in the run; the bytes
arrive 2-5 ms after each pair of samples, in reads that split frames.

Asserted (none of it timed):
- no lost samples: every sample sent is decoded, tracked without a gap, scored; nothing
  rejected, no receiver error;
- no drift of the mapping: every glove frame's session time stays within 6 ms of when
  the sample was really taken, through both wraps and the drift, to the end;
- the assistant keeps deciding at the same pace: decisions in the last fifth of the run
  as many as in the first fifth (the worker's cycle repeats), give or take one cycle;
- no drift in memory: between a tracemalloc snapshot after the warm-up and one at the
  end, what the session allocated (everything but this file's own bookkeeping) grows by
  < 32 KiB (a leak of one small object per sample would be megabytes an hour).
Measured and reported, not asserted (speed belongs in bench/): the wall time per input
in the last tenth against the first tenth (the "growing latency" trend).

Short form: 2 simulated minutes. ``ERGOGLOVE_SOAK=1``: one simulated hour.
"""

from __future__ import annotations

import collections
import math
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from robust_tally import LONG, tally

from ergoglove.pipeline import Pipeline, Step
from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message
from ergoglove.recording import Session

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402
import synth  # noqa: E402

SIM_S = 3600.0 if LONG else 120.0
CYCLE_S = 12.0  # rec_synth.pose_at's cycle
DRIFT = 50e-6
T0 = 5000.0  # session clock at the first sample (s)
T0_US = 2**32 - 40_000_000  # device clock wraps 40 s in
SEQ0 = 65536 - 6000  # seq wraps 60 s in


def cycle() -> tuple[list[tuple[np.ndarray, np.ndarray]], list[tuple[float, object]]]:
    """One 12 s cycle of the synthetic worker: glove quaternions per 10 ms, skeleton
    positions per 1/30 s (repeated for the whole soak)."""
    _, glove = rec_synth.calibration()
    quats = []
    for i in range(int(CYCLE_S * 100)):
        pose, wrist = rec_synth.pose_at(i / 100)
        qh, qf = glove.for_pose(synth.body_points(arm="right", **pose), "right", **wrist)
        quats.append((np.asarray(qh), np.asarray(qf)))
    skels = []
    for j in range(int(CYCLE_S * 30)):
        pose, _ = rec_synth.pose_at(j / 30)
        sk = synth.skeleton(timestamp=0.0, arm="right", **pose)
        skels.append((j / 30, sk))
    return quats, skels


def q16(q: np.ndarray) -> tuple[int, int, int, int]:
    v = np.clip(np.round(q * 16384.0), -32768, 32767).astype(int)
    return (int(v[0]), int(v[1]), int(v[2]), int(v[3]))


def test_soak_full_rate_simulated_clock() -> None:
    quats, skels = cycle()
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal)
    n_glove_steps = 0
    worst_map_err = 0.0
    decisions = [0, 0, 0]  # first fifth, last fifth, all (counts: a list would grow)
    taken: collections.deque[float] = collections.deque()  # when each sample was taken

    def on_step(step: Step) -> None:
        nonlocal n_glove_steps, worst_map_err
        if step.kind == "glove":
            t_true = taken.popleft()
            if t_true > T0 + 5.0:  # after the clock estimate settled
                worst_map_err = max(worst_map_err, abs(step.frame.t - t_true))
            n_glove_steps += 1
        if step.decision is not None:
            t = step.decision.t
            decisions[0] += t < T0 + SIM_S / 5
            decisions[1] += t >= T0 + SIM_S * 4 / 5
            decisions[2] += 1

    session = Session(pipe, None, on_step=on_step, robot_done_after=0.7)
    rng = np.random.default_rng(9)
    n = int(SIM_S * 100)
    n_cycle = len(quats)
    sk_period = 1 / 30
    next_sk = 0
    pending = b"\x00"  # the host syncs on a delimiter first, as GloveStream does
    warm_i = max(n // 5, 4000)  # past the 30 s clock window
    snap_warm: tracemalloc.Snapshot | None = None
    wall = [0.0] * (n // 1000 + 1)  # preallocated: the test's own lists must not grow
    session.connect(T0 - 0.1)
    tracemalloc.start()
    t_wall = time.perf_counter()
    try:
        for i in range(n):
            t_take = T0 + i * 0.01
            # skeleton frames due before this sample
            while T0 + next_sk * sk_period + 0.004 <= t_take:
                base, sk = skels[next_sk % len(skels)]
                sk = type(sk)(sk.positions, timestamp=T0 + next_sk * sk_period + 0.004,  # type: ignore[attr-defined]
                              camera=sk.camera)  # type: ignore[attr-defined]
                session.skeleton(sk)
                next_sk += 1
            qh, qf = quats[i % n_cycle]
            t_us = (T0_US + round(i * 10_000 * (1 + DRIFT))) & 0xFFFFFFFF
            pending += encode_message(Sample(
                (SEQ0 + i) & 0xFFFF, t_us,
                (SampleSensor(q16(qh), 0xFF, Flag.VALID), SampleSensor(q16(qf), 0xFF, Flag.VALID))))
            taken.append(t_take)
            if i % 2 == 1:
                cut = len(pending) if rng.random() < 0.7 else int(rng.integers(1, len(pending)))
                session.raw(t_take + 0.002 + 0.003 * float(rng.random()), pending[:cut])
                pending = pending[cut:]
            if i % 1000 == 999:
                now = time.perf_counter()
                wall[i // 1000] = now - t_wall
                t_wall = now
            if i == warm_i:
                snap_warm = tracemalloc.take_snapshot()
        session.raw(T0 + n * 0.01 + 0.01, pending)
        snap_end = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()

    tally("soak: session at full rate, simulated clock", n, "samples")
    tally("soak: session at full rate, simulated clock (simulated s)", int(SIM_S), "s")
    # no lost samples
    dec = session.decoder
    assert session.counters.samples == n
    assert dec.tracker.gaps == 0 and dec.tracker.restarts == 0
    assert dec.receiver.counters.errors == 0
    assert n_glove_steps == n and pipe.counters.rejected == 0
    assert pipe.counters.invalid_glove == 0
    # the mapping device clock -> session clock does not drift (through both wraps)
    assert worst_map_err < 0.006, worst_map_err
    # the assistant keeps its pace
    first, last, total = decisions
    per_cycle = total / (SIM_S / CYCLE_S)
    assert first > 0 and abs(last - first) <= math.ceil(per_cycle) + 1, (first, last)
    # no memory drift after the warm-up
    assert snap_warm is not None
    mine = [tracemalloc.Filter(False, __file__), tracemalloc.Filter(False, tracemalloc.__file__)]
    diff = snap_end.filter_traces(mine).compare_to(snap_warm.filter_traces(mine), "lineno")
    growth = sum(d.size_diff for d in diff)
    top = [str(d) for d in diff[:5]]
    assert growth < 32 * 1024, f"the session's memory grew by {growth} B: {top}"
    wall = wall[:n // 1000]
    k = max(1, len(wall) // 10)
    trend = statistics.median(wall[-k:]) / statistics.median(wall[:k])
    tally("soak: session at full rate, simulated clock",
          found=f"memory after warm-up {growth / 1024:+.1f} KiB; wall time per input, last "
                f"tenth / first tenth: {trend:.2f}x (reported, not asserted); "
                f"{total} decisions")
