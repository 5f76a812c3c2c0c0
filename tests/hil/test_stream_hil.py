"""A stream at 100 Hz across the seq and clock wraps, against ground truth."""

from __future__ import annotations

import cmath
import math
import time

import pytest
from conftest import RANDOM_SEED, TIMING_SEED
from hil_helpers import StartGlove, open_device, seq_gaps, wait_until

from ergoglove.protocol import QUAT_ONE

# Both wraps come once both BNO055s are fused (at most 1.76 s, docs/bno055-model.md), with
# seconds of valid samples on each side; waiting longer in real time only costs CI time.
# 12 s, not the 8 s the wraps need: the skip allowance is a share (len // 200), and 8 s
# tolerated too few scheduler stalls on a loaded machine (1 run in 8 failed at load 5).
N_SAMPLES = 1200
SEQ0 = 65536 - 300  # seq wraps after 3 s
T0_US = (1 << 32) - 5_000_000  # the device clock wraps after 5 s


def test_long_stream_across_wraps_matches_truth(start_glove: StartGlove) -> None:
    glove = start_glove(seq0=SEQ0, t0_us=T0_US, truth=True)
    dev, rec = open_device(glove.port)
    try:
        wait_until(lambda: len(rec.samples) >= N_SAMPLES, N_SAMPLES / 100 + 10,
                   f"{N_SAMPLES} samples")
        stream = dev.stream
        counters = stream.counters.copy()
        clock = stream.clock()
        rates = (stream.rate(0), stream.rate(1))
        stale_now = stream.is_stale()
    finally:
        dev.close()
    glove.stop()
    samples = rec.snapshot()[:N_SAMPLES]

    # no gaps, no decoder errors
    assert seq_gaps(samples) == []
    assert counters.errors == 0 and counters.frames >= N_SAMPLES
    # seq and time continuous across their wraps
    raw_seqs = [s.seq for s in samples]
    assert 0 in raw_seqs and 65535 in raw_seqs, "the run must cross the seq wrap"
    idx = [s.index for s in samples]
    assert idx == list(range(idx[0], idx[0] + len(samples)))
    assert samples[-1].t_us > 1 << 32 > samples[0].t_us, "the run must cross the clock wrap"
    dts = [b.t_us - a.t_us for a, b in zip(samples, samples[1:], strict=False)]
    # The simulator (or QEMU) is a Linux process: a period starts late when the process
    # is descheduled. Up to a period late, the next sample is on time again; more than
    # that, the firmware skips the missed periods (eg_glove.c advance(): no burst of stale
    # samples) and keeps the grid's phase. So every t_us sits on the 10 ms grid of the
    # first sample, at most a little late, and skipped periods are rare.
    assert all(d > 0 for d in dts), min(dts)
    period = 10_000
    # Where the grid is: the phases of t_us modulo the period cluster at the on-time
    # samples (the first sample may itself be late); their circular mean is the centre.
    phases = [(s.t_us - samples[0].t_us) % period for s in samples]
    z = sum(cmath.exp(2j * math.pi * p / period) for p in phases)
    centre = (cmath.phase(z) / (2 * math.pi) * period) % period
    slack = 1_000  # jitter of the on-time samples around the centre
    late = [(p - centre + slack) % period - slack for p in phases]
    # The grid slots of the first and last samples: the periods between them that have
    # no sample were skipped (no burst after a stall is the C tests' business).
    first, last = (round((s.t_us - samples[0].t_us - lt - centre) / period)
                   for s, lt in ((samples[0], late[0]), (samples[-1], late[-1])))
    skipped = last - first - (len(samples) - 1)
    assert skipped <= len(samples) // 200, f"{skipped} periods skipped"
    late = [x - min(late) for x in late]
    assert sorted(late)[len(late) // 2] < 2_000, sorted(late)[len(late) // 2]
    assert sorted(late)[len(late) * 9 // 10] < 5_000, sorted(late)[len(late) * 9 // 10]
    mean_dt = (samples[-1].t_us - samples[0].t_us) / (last - first)
    assert abs(mean_dt - period) < 50, mean_dt
    # rates and clock estimate: the simulator's clock is the host's CLOCK_MONOTONIC
    assert all(95 <= r <= 105 for r in rates), rates
    assert clock is not None and abs(clock.drift_ppm) < 500, clock
    assert not stale_now

    # quaternions equal to the simulator's truth within the int16 quantisation
    assert glove.truth_path is not None
    truth = {}
    for line in glove.truth_path.read_text().splitlines():
        f = line.split()
        truth[int(f[0]), int(f[1])] = [float(x) for x in f[2:]]
    lsb = 1.0 / QUAT_ONE
    compared = 0
    worst = 0.0
    for s in samples:
        t = truth.get((s.seq, s.t_us & 0xFFFFFFFF))
        assert t is not None, f"sample seq {s.seq} t_us {s.t_us} not in the truth log"
        for i, r in enumerate(s.sensors):
            if not r.valid:
                continue
            for got, want in zip(r.quat, t[4 * i : 4 * i + 4], strict=True):
                worst = max(worst, abs(got - want))
            compared += 1
    assert compared >= 2 * (N_SAMPLES - 150), compared  # valid after the BNO055 boot
    assert worst <= lsb * 0.5 + 1e-9, f"worst error {worst / lsb:.3f} LSB"


def test_staleness_signal_follows_stop_and_start(start_glove: StartGlove) -> None:
    glove = start_glove()
    dev, rec = open_device(glove.port, stale_after=0.1)
    try:
        wait_until(lambda: not dev.stream.is_stale(), 5, "valid samples")
        wait_until(lambda: rec.stale_events[-1:] == [rec.stale_events[-1]]
                   and bool(rec.stale_events) and not rec.stale_events[-1][1], 2,
                   "a fresh signal")
        dev.stop()
        t_stop = time.monotonic()
        wait_until(lambda: rec.stale_events[-1][1], 1.0, "stale after STOP")
        assert rec.stale_events[-1][0] - t_stop < 0.3
        assert dev.stream.is_stale()
        dev.start()
        wait_until(lambda: not rec.stale_events[-1][1], 1.0, "fresh after START")
    finally:
        dev.close()


@pytest.mark.parametrize("which", ["session-seed", "random-seed"])
def test_both_sensors_up_within_the_datasheet_bound(start_glove: StartGlove, which: str) -> None:
    """From power-on, both BNO055s deliver fused output within the slowest chip the model
    draws (T_POR 750 ms + 7 ms + first output 1 s) plus the driver's 1 s allowance: with the
    session's timing seed and with one drawn anew (printed in the header)."""
    seed = TIMING_SEED if which == "session-seed" else RANDOM_SEED
    t0 = time.monotonic()
    glove = start_glove(timing_seed=seed)
    dev, rec = open_device(glove.port)
    try:
        wait_until(lambda: any(s.hand.valid and s.forearm.valid for s in rec.snapshot()),
                   0.757 + 1.0 + 1.0 + 0.5, f"both sensors valid (timing seed {seed})")
    finally:
        dev.close()
    assert time.monotonic() - t0 < 3.3, seed

