#!/usr/bin/env python3
"""Decoder throughput, streaming on one core, against the strongest fair alternative
measured in the same run: a text decoder that produces the same typed samples.

The text glove would send each SAMPLE as an Arduino-style line carrying the same fields
("seq,t_us,w,x,y,z,calib,flags,w,x,y,z,calib,flags\\n", quaternions with 4 decimals); its
decoder splits lines across reads, checks the field count, converts the floats back to
the wire's int16 units and builds the same ``Sample`` objects the binary receiver does.

Figures: samples per second for (a) the protocol receiver (COBS, CRC, typed Sample)
against that text decoder and against its own framing alone (COBS + CRC + version,
no objects: what building the samples costs), (b) receiver + stream bookkeeping
(unwrapping, gaps, clock fit, rates: what a GloveStream does per sample) against the
text decoder + the same bookkeeping, and the share of one core needed for a 921600-baud
link full of SAMPLE frames (2880 samples/s, SPEC 5), and (c) the whole host chain, bytes
-> decision (receiver, tracker, glove clock, StreamScorer, Assistant): (c1) on the glove
stream alone (issue 18 point 4; GLOVE_CHAIN) on the block path with no per-sample
objects (Pipeline.push_block) against the same chain with an object per sample and
against the block path with a Step per sample, and against the goal of issue 18 (1e5
samples/s on one core); (c2) with 30 Hz camera frames beside the glove, as a live
session runs (both arms' skeleton scoring per frame: no per-frame scorer reaches 1e5
glove samples/s there), against the same chain scoring every sample afresh (its
reference path, same outputs), one sample at a time, and the goal.

    python bench/bench_decoder.py [--samples N] [--chunk BYTES] [--json PATH]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))
sys.path.insert(0, str(ROOT / "tests" / "recording"))
sys.path.insert(0, str(ROOT / "tests" / "hil_qemu"))

from common import Figure, report  # noqa: E402
from ergoglove.protocol import COBS_IMPL, Receiver, Sample, SampleSensor, encode_message  # noqa: E402
from ergoglove.protocol.framing import FrameDecoder  # noqa: E402
from ergoglove.stream import SampleTracker  # noqa: E402

LINK = 921600 / 10 / 32  # 8N1, 32 wire bytes per SAMPLE
# --arm: the pipeline's arm choice (None: the calibration's arm alone, main's default).
ARM: str | None = None
# What the chain figures include (decode_to_decision).
CHAIN = ("receiver, tracker, read-chunk glove kernels, glove clock, scorer, assistant; "
         "30 Hz camera frames beside the 100 Hz glove")


def quats(n: int) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    out = []
    for i in range(n):
        a, b = 0.01 * i, 0.013 * i
        h = (math.cos(a), math.sin(a) * 0.6, math.sin(a) * 0.8, 0.0)
        f = (math.cos(b), 0.0, math.sin(b) * 0.28, math.sin(b) * 0.96)
        out.append((h, f))
    return out


def binary_stream(qs: list[tuple[tuple[float, ...], tuple[float, ...]]]) -> bytes:
    parts = []
    for i, (h, f) in enumerate(qs):
        sh = SampleSensor(tuple(round(v * 16384) for v in h), 0xFF, 1)  # type: ignore[arg-type]
        sf = SampleSensor(tuple(round(v * 16384) for v in f), 0xFF, 1)  # type: ignore[arg-type]
        parts.append(encode_message(Sample(i & 0xFFFF, (i * 10_000) & 0xFFFFFFFF, (sh, sf))))
    return b"".join(parts)


def text_stream(qs: list[tuple[tuple[float, ...], tuple[float, ...]]]) -> bytes:
    """The same samples (seq, t_us, both sensors with CALIB_STAT and flags) as text."""
    return "".join(
        f"{i & 0xFFFF},{(i * 10_000) & 0xFFFFFFFF},"
        + ",".join(f"{v:.4f}" for v in h) + ",255,1,"
        + ",".join(f"{v:.4f}" for v in f) + ",255,1\n"
        for i, (h, f) in enumerate(qs)).encode()


def chunks(data: bytes, size: int) -> list[bytes]:
    return [data[i : i + size] for i in range(0, len(data), size)]


def _text_samples(cs: list[bytes]):  # noqa: ANN202 - a generator of Sample
    """A careful text decoder: lines split across reads, 14 fields, the same Samples."""
    pending = b""
    for c in cs:
        lines = (pending + c).split(b"\n")
        pending = lines.pop()
        for line in lines:
            v = line.split(b",")
            if len(v) != 14:
                continue  # a damaged line is dropped (and would be counted)
            try:
                hq = (round(float(v[2]) * 16384), round(float(v[3]) * 16384),
                      round(float(v[4]) * 16384), round(float(v[5]) * 16384))
                fq = (round(float(v[8]) * 16384), round(float(v[9]) * 16384),
                      round(float(v[10]) * 16384), round(float(v[11]) * 16384))
                yield Sample(int(v[0]), int(v[1]), (SampleSensor(hq, int(v[6]), int(v[7])),
                                                    SampleSensor(fq, int(v[12]), int(v[13]))))
            except ValueError:
                continue


def parse_text(cs: list[bytes]) -> int:
    n = 0
    for _ in _text_samples(cs):
        n += 1
    return n


def parse_text_and_track(cs: list[bytes]) -> int:
    tr = SampleTracker()
    n = 0
    t = time.monotonic()
    for m in _text_samples(cs):
        tr.add(m, t)
        n += 1
    return n


def frame_only(cs: list[bytes]) -> int:
    fd = FrameDecoder(synchronised=True)
    n = 0
    for c in cs:
        n += len(fd.feed(c))
    return n


def decode_binary(cs: list[bytes]) -> int:
    rx = Receiver(synchronised=True)
    n = 0
    for c in cs:
        n += len(rx.feed(c))
    return n


def decode_and_track(cs: list[bytes]) -> int:
    rx = Receiver(synchronised=True)
    tr = SampleTracker()
    n = 0
    now = time.monotonic
    for c in cs:
        t = now()
        for m in rx.feed(c):
            tr.add(m, t)  # type: ignore[arg-type]
            n += 1
    return n


def decode_and_track_block(cs: list[bytes]) -> int:
    """decode_and_track on the block path: Receiver.feed_block + SampleTracker.add_block
    (the same values and state, as columns: tests/host/test_block_path.py)."""
    rx = Receiver(synchronised=True)
    tr = SampleTracker()
    n = 0
    now = time.monotonic
    for c in cs:
        rows, _ = rx.feed_block(c)
        n += len(tr.add_block(rows, now()))
    return n


def check_same(txt_cs: list[bytes], bin_cs: list[bytes]) -> None:
    """Both decoders give the same Samples (quaternions within the text's 4 decimals:
    1e-4 is 1.6 LSB of 2^-14)."""
    for t, b in zip(_text_samples(txt_cs), Receiver(True).feed(b"".join(bin_cs)), strict=True):
        assert isinstance(b, Sample) and (t.seq, t.t_us) == (b.seq, b.t_us), (t, b)
        for st, sb in zip(t.sensors, b.sensors, strict=True):
            assert (st.calib_stat, st.flags) == (sb.calib_stat, sb.flags)
            assert max(abs(x - y) for x, y in zip(st.quat, sb.quat, strict=True)) <= 2, (t, b)


def chain_inputs(n: int, chunk: int) -> tuple[list[bytes], object]:
    """A stream of the synthetic person's glove quaternions and their skeleton (bench_e2e's
    pose), so the scorer and the assistant do their real work on every sample."""
    import rec_synth
    import synth

    cal, glove = rec_synth.calibration()
    pose = {"abduction": 35.0, "elbow": 90.0}
    qh, qf = glove.for_pose(synth.body_points(arm="right", **pose), "right")
    sh = SampleSensor(tuple(round(float(v) * 16384) for v in qh), 0xFF, 1)  # type: ignore[arg-type]
    sf = SampleSensor(tuple(round(float(v) * 16384) for v in qf), 0xFF, 1)  # type: ignore[arg-type]
    wire = b"".join(encode_message(Sample(i & 0xFFFF, (i * 10_000) & 0xFFFFFFFF, (sh, sf)))
                    for i in range(n))
    return chunks(wire, chunk), (cal, synth.skeleton(timestamp=0.0, arm="right", **pose))


# The glove stream's chain (issue 18 point 4: Receiver + tracker + scorer + assistant):
# one camera frame at the start, the arms held from it (a skeleton age limit longer
# than the run), the wrist moving: flexion swinging +-12 deg over 4 s, deviation
# +-6 deg over 7 s, with 0.3 deg of noise (it crosses RULA's neutral band and the
# assistant's wrist window, so the runs of alike samples are those of a moving wrist).
GLOVE_CHAIN = ("glove stream: receiver, tracker, glove clock, scorer, assistant; one "
               "camera frame at the start, the arms held from it, the wrist moving")
HOLD_S = 1e6
BIG_READ = 65536


def glove_chain_inputs(n: int, chunk: int) -> tuple[list[bytes], object]:
    import rec_synth
    import synth

    cal, glove = rec_synth.calibration()
    pose = {"abduction": 35.0, "elbow": 90.0}
    pts = synth.body_points(arm="right", **pose)
    rng = np.random.default_rng(18)
    wire = []
    for i in range(n):
        t = i / 100
        qh, qf = glove.for_pose(pts, "right",
                                flexion=12 * math.sin(2 * math.pi * t / 4)
                                + 0.3 * float(rng.normal()),
                                deviation=6 * math.sin(2 * math.pi * t / 7)
                                + 0.3 * float(rng.normal()))
        sh = SampleSensor(tuple(round(float(v) * 16384) for v in qh), 0xFF, 1)  # type: ignore[arg-type]
        sf = SampleSensor(tuple(round(float(v) * 16384) for v in qf), 0xFF, 1)  # type: ignore[arg-type]
        wire.append(encode_message(Sample(i & 0xFFFF, (i * 10_000) & 0xFFFFFFFF, (sh, sf))))
    return chunks(b"".join(wire), chunk), (cal, synth.skeleton(timestamp=0.0, arm="right",
                                                               **pose))


def _glove_pipeline(setup: object) -> object:
    from ergoglove.ergonomics.scoring import ScoringConfig
    from ergoglove.pipeline import Pipeline

    cal, sk = setup  # type: ignore[misc]
    pipe = Pipeline(cal, scoring=ScoringConfig(max_skeleton_age_s=HOLD_S), arm=ARM)
    pipe.push_skeleton(type(sk)(sk.positions, timestamp=-0.001, camera=sk.camera))
    return pipe


def glove_chain(cs: list[bytes], setup: object, mode: str = "columns",
                decisions: list[float] | None = None) -> int:
    """Bytes -> decision on the glove stream (GLOVE_CHAIN), each sample received at
    its device time, the robot completing each move at once.  ``mode``: "columns" -
    feed_block, add_block, prepare_block, Pipeline.push_block (no per-sample objects:
    the result's columns and decisions); "steps" - the same with a Step per sample
    (push_block_sample, the block path before push_block); "objects" - Receiver.feed,
    SampleTracker.add, prepare_samples, push_sample (a Sample, a GloveSample and a Step
    per sample).  ``decisions``: gets the decisions' times (the modes agree)."""
    pipe = _glove_pipeline(setup)
    rx = Receiver(synchronised=True)
    tr = SampleTracker()
    n = 0
    for c in cs:
        if mode == "objects":
            gs = [tr.add(m, m.t_us * 1e-6) for m in rx.feed(c)]  # type: ignore[union-attr]
            prep = pipe.prepare_samples(gs)  # type: ignore[attr-defined]
            for i, g in enumerate(gs):
                _, step = pipe.push_sample(g, prep, i)  # type: ignore[attr-defined]
                if step is not None and step.decision is not None:
                    pipe.robot_done(step.decision.id)  # type: ignore[attr-defined]
                    if decisions is not None:
                        decisions.append(step.decision.t)
            n += len(gs)
            continue
        rows, _ = rx.feed_block(c)
        cols = tr.add_block(rows, rows["t_us"] * 1e-6)
        block = pipe.prepare_block(cols)  # type: ignore[attr-defined]
        m = len(cols)
        if mode == "steps":
            for i in range(m):
                _, step = pipe.push_block_sample(block, i)  # type: ignore[attr-defined]
                if step is not None and step.decision is not None:
                    pipe.robot_done(step.decision.id)  # type: ignore[attr-defined]
                    if decisions is not None:
                        decisions.append(step.decision.t)
        else:
            i = 0
            while i < m:
                res = pipe.push_block(block, i)  # type: ignore[attr-defined]
                for _, d in res.decisions:
                    pipe.robot_done(d.id)  # type: ignore[attr-defined]
                    if decisions is not None:
                        decisions.append(d.t)
                i = res.end
        n += m
    return n


class _CountingSink:
    """A Session sink that takes every record and keeps a count (the recording
    writer's own cost is bench_replay's)."""

    def __init__(self) -> None:
        self.n = 0

    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        self.n += 1

    def sample(self, s: object, t: float | None) -> None:
        self.n += 1

    def skeleton(self, sk: object, source_time: float | None = None) -> None:
        self.n += 1

    def step(self, step: object) -> None:
        self.n += 1

    def robot(self, *a: object, **kw: object) -> None:
        self.n += 1


def session_chain(cs: list[bytes], setup: object, block: bool) -> int:
    """glove_chain through a recording.Session (what record, the monitor and the live
    loop run), its sink taking every sample and step, each read received at the device
    time it ends at, the session's robot completing each move at the next read:
    ``block`` - Session.raw's block path for reads of CHUNK_MIN_SAMPLES frames or more
    (the default); else every read through its per-sample path (the same records:
    tests/host/test_session_block.py)."""
    from ergoglove.recording.session import Session

    sess = Session(_glove_pipeline(setup), _CountingSink(), robot_done_after=0.0,  # type: ignore[arg-type]
                   synchronised=True)
    if not block:
        sess.block_min_bytes = 1 << 62
    t = 0.0
    for c in cs:
        t += len(c) / 32 * 0.01
        sess.raw(t, c)
    return sess.counters.samples


GLOVE_STAGES = ("feed_block", "add_block", "prepare_block (glove clock, kernels)",
                "run codes (the wrist angles among the scorer's and assistant's edges)",
                "push_block (pushes, runs, decisions)")


def glove_chain_upto(cs: list[bytes], setup: object, stages: int) -> tuple[int, int]:
    """glove_chain's columns mode cut after its first ``stages`` GLOVE_STAGES; returns
    (samples, samples pushed one by one)."""
    pipe = _glove_pipeline(setup)
    rx = Receiver(synchronised=True)
    tr = SampleTracker()
    n = pushed = 0
    for c in cs:
        rows, _ = rx.feed_block(c)
        n += len(rows)
        if stages < 2:
            continue
        cols = tr.add_block(rows, rows["t_us"] * 1e-6)
        if stages < 3:
            continue
        block = pipe.prepare_block(cols)  # type: ignore[attr-defined]
        if stages < 4:
            continue
        pipe._block_codes(block)  # type: ignore[attr-defined]
        if stages < 5:
            continue
        i = 0
        while i < len(cols):
            res = pipe.push_block(block, i)  # type: ignore[attr-defined]
            for _, d in res.decisions:
                pipe.robot_done(d.id)  # type: ignore[attr-defined]
            pushed += res.pushed
            i = res.end
    return n, pushed


def glove_breakdown(cs: list[bytes], setup: object, repeat: int) -> tuple[list[float], float]:
    """Microseconds per sample of each GLOVE_STAGES (as :func:`breakdown`) and the
    share of samples push_block pushed one by one."""
    best = [0.0] + [math.inf] * len(GLOVE_STAGES)
    share = 0.0
    for _ in range(repeat):
        for k in range(1, len(GLOVE_STAGES) + 1):
            t0 = time.process_time()
            n, pushed = glove_chain_upto(cs, setup, k)
            best[k] = min(best[k], (time.process_time() - t0) / n * 1e6)
            share = pushed / n
    return [b - a for a, b in zip(best, best[1:], strict=False)], share


# Read sizes of the sweep (the block path from 2 KiB, recording.session.BLOCK_MIN_BYTES;
# 1 KiB holds fewer than CHUNK_MIN_SAMPLES frames and goes one by one).
SWEEP = (1024, 2048, 4096, 8192, 16384, 65536)


def read_size_sweep(wire: bytes, setup: object, n: int, rounds: int) -> str:
    """glove_chain (columns) in reads of each SWEEP size, the sizes interleaved in each
    round (best of ``rounds``), and a least-squares fit of the block path's cost (2 KiB
    and up) as a cost per sample plus a cost per read: what larger reads spread."""
    rate = dict.fromkeys(SWEEP, 0.0)
    for _ in range(rounds):
        for size in SWEEP:
            rate[size] = max(rate[size], best_rate(
                lambda cs: glove_chain(cs, setup), chunks(wire, size), n, 1))
    fit = [s for s in SWEEP if s >= 2048]
    a = np.array([[1.0, 32 / s] for s in fit])  # 32 wire bytes per SAMPLE frame
    (per_sample, per_read), *_ = np.linalg.lstsq(a, np.array([1e6 / rate[s] for s in fit]),
                                                 rcond=None)
    cross = next((f"{s // 1024} KiB" for s in SWEEP if rate[s] >= 1e5), "none of them")
    return ("glove stream chain, block path, by read size: " + ", ".join(
        f"{s // 1024} KiB {rate[s]:.3g}/s" for s in SWEEP)
        + f"; fit (2 KiB and up): {per_sample:.2f} us per sample + {per_read / 1000:.3f} "
        f"ms per read; the smallest read reaching 1e5 samples/s: {cross}")


def decode_to_decision_block(cs: list[bytes], setup: object, stop: int = 9) -> int:
    """decode_to_decision on the block path (the same outputs: tests/host/
    test_block_path.py): Receiver.feed_block, SampleTracker.add_block,
    Pipeline.prepare_block (session times, validity, glove kernels on the columns),
    then per sample push_block_sample (scorer, assistant; a Step per sample, no
    Sample/GloveSample objects) with the camera frames between.  ``stop``: cut after
    decoding (1), tracking (2), preparing (3): the breakdown of the block path."""
    from ergoglove.pipeline import Pipeline

    cal, sk = setup  # type: ignore[misc]
    pipe = Pipeline(cal, arm=ARM)
    rx = Receiver(synchronised=True)
    tr = SampleTracker()
    n = 0
    next_sk = 0.0
    for c in cs:
        rows, _ = rx.feed_block(c)
        if stop < 2:
            n += len(rows)
            continue
        # each sample received at its device time, as decode_to_decision stamps them
        cols = tr.add_block(rows, rows["t_us"] * 1e-6)
        if stop < 3:
            n += len(cols)
            continue
        block = pipe.prepare_block(cols)
        if stop < 4:
            n += len(cols)
            continue
        for i, t_us in enumerate(cols.t_us.tolist()):
            if t_us * 1e-6 >= next_sk:
                step = pipe.push_skeleton(type(sk)(sk.positions, timestamp=t_us * 1e-6,
                                                   camera=sk.camera))
                if step is not None and step.decision is not None:
                    pipe.robot_done(step.decision.id)
                next_sk += 1 / 30
            _, step = pipe.push_block_sample(block, i)
            if step is not None and step.decision is not None:
                pipe.robot_done(step.decision.id)
            n += 1
    return n


def decode_to_decision(cs: list[bytes], setup: object, reference: bool = False,
                       chunked: bool = True) -> int:
    """Bytes in -> decision, as a live Session does per read: Receiver, tracker,
    Pipeline.prepare_samples (the read's glove kernels at once), Pipeline.push_sample
    (glove clock, StreamScorer, Assistant.update) per sample, a camera frame every 1/30 s
    of device time pushed between the samples it falls between (a live session's camera
    runs at 30 Hz beside the glove's 100 Hz), and a robot that completes each move at
    once (so the assistant keeps deciding).
    ``reference``: the scorer scores every sample afresh instead of reusing the last
    score while none of its inputs changed (same outputs: tests/host/test_hot_path.py);
    ``chunked=False``: every sample through the per-sample path (same outputs:
    tests/host/test_chunk_path.py)."""
    from ergoglove.pipeline import Pipeline

    cal, sk = setup  # type: ignore[misc]
    pipe = Pipeline(cal, arm=ARM)
    for arm in ("right", "left") if pipe.arms is not None else ():
        pipe.arms.scorer(arm).reuse_scores = not reference  # type: ignore[arg-type]
    pipe.scorer.reuse_scores = not reference
    rx = Receiver(synchronised=True)
    tr = SampleTracker()
    n = 0
    next_sk = 0.0
    for c in cs:
        gs = [tr.add(m, m.t_us * 1e-6) for m in rx.feed(c)]  # type: ignore[union-attr]
        prep = pipe.prepare_samples(gs) if chunked else None
        for i, g in enumerate(gs):
            if g.t_us * 1e-6 >= next_sk:
                step = pipe.push_skeleton(type(sk)(sk.positions, timestamp=g.t_us * 1e-6,
                                                   camera=sk.camera))
                # a camera frame decides too: completed as well, or every later sample
                # would take the assistant's "executing" early return
                if step is not None and step.decision is not None:
                    pipe.robot_done(step.decision.id)
                next_sk += 1 / 30
            _, step = pipe.push_sample(g, prep, i)
            if step is not None and step.decision is not None:
                pipe.robot_done(step.decision.id)
            n += 1
    return n


STAGES = ("receiver", "tracker", "camera frames (30 Hz)", "glove clock",
          "scorer (push_glove, and the scoring a glove adds to push_skeleton)",
          "assistant (+ Step)")


def chain_upto(cs: list[bytes], setup: object, stages: int) -> int:
    """decode_to_decision cut after its first ``stages`` STAGES (all six: the same work
    as push_sample with a prepared read, its parts called one by one)."""
    from ergoglove.pipeline import Pipeline

    cal, sk = setup  # type: ignore[misc]
    pipe = Pipeline(cal)
    rx = Receiver(synchronised=True)
    tr = SampleTracker()
    n = 0
    next_sk = 0.0
    for c in cs:
        ms = rx.feed(c)
        if stages < 2:
            n += len(ms)
            continue
        gs = [tr.add(m, m.t_us * 1e-6) for m in ms]  # type: ignore[union-attr]
        prep = pipe.prepare_samples(gs) if stages >= 5 else None
        for i, g in enumerate(gs):
            n += 1
            if stages < 3:
                continue
            if g.t_us * 1e-6 >= next_sk:
                step = pipe.push_skeleton(type(sk)(sk.positions, timestamp=g.t_us * 1e-6,
                                                   camera=sk.camera))
                if step is not None and step.decision is not None:
                    pipe.robot_done(step.decision.id)
                next_sk += 1 / 30
            if stages < 4:
                continue
            t = pipe.glove_clock(g.t_us * 1e-6, g.host_time)
            if stages < 5:
                continue
            frame = pipe.scorer.push_glove_prepared(t, None if prep is None else prep.rows[i],
                                                    g.hand.quat, g.forearm.quat)
            if stages < 6:
                continue
            step = pipe._step("glove", frame)
            if step.decision is not None:
                pipe.robot_done(step.decision.id)
    return n


def breakdown(cs: list[bytes], setup: object, expect: int, repeat: int) -> list[float]:
    """Microseconds per glove sample of each of STAGES: differences of the best process
    times of the chain cut after each stage (no timer inside the loop), the cuts
    interleaved in each round so that a busy spell of the machine hits them alike."""
    best = [0.0] + [math.inf] * len(STAGES)
    for _ in range(repeat):
        for k in range(1, len(STAGES) + 1):
            t0 = time.process_time()
            n = chain_upto(cs, setup, k)
            best[k] = min(best[k], (time.process_time() - t0) / n * 1e6)
            assert n == expect, (k, n, expect)
    return [b - a for a, b in zip(best, best[1:], strict=False)]  # noise may make one < 0


def best_rate(fn: Callable[[list[bytes]], int], cs: list[bytes], expect: int,
              repeat: int) -> float:
    best = 0.0
    for _ in range(repeat):
        t0 = time.process_time()
        n = fn(cs)
        dt = time.process_time() - t0
        assert n == expect, (fn.__name__, n, expect)
        best = max(best, n / dt)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--chunk", type=int, default=4096, help="bytes per read (default 4096)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--arm", default=None, help="the chain's arm choice (default: none, "
                    "the calibration's arm alone; 'both' scores both arms)")
    a = ap.parse_args()
    global ARM
    ARM = a.arm
    qs = quats(a.samples)
    bin_cs = chunks(binary_stream(qs), a.chunk)
    txt = text_stream(qs)
    txt_cs = chunks(txt, a.chunk)
    base = best_rate(parse_text, txt_cs, a.samples, a.repeat)
    base_track = best_rate(parse_text_and_track, txt_cs, a.samples, a.repeat)
    framing = best_rate(frame_only, bin_cs, a.samples, a.repeat)
    dec = best_rate(decode_binary, bin_cs, a.samples, a.repeat)
    full = best_rate(decode_and_track, bin_cs, a.samples, a.repeat)
    block = best_rate(decode_and_track_block, bin_cs, a.samples, a.repeat)
    check_same(txt_cs, bin_cs)
    n_chain = min(a.samples, 20_000)  # ~30 us per sample: fewer suffice
    chain_cs, setup = chain_inputs(n_chain, a.chunk)
    chain = best_rate(lambda cs: decode_to_decision(cs, setup), chain_cs, n_chain,
                      max(1, a.repeat // 2))
    chain_ref = best_rate(lambda cs: decode_to_decision(cs, setup, reference=True),
                          chain_cs, n_chain, max(1, a.repeat // 2))
    chain_one = best_rate(lambda cs: decode_to_decision(cs, setup, chunked=False),
                          chain_cs, n_chain, max(1, a.repeat // 2))
    chain_block = best_rate(lambda cs: decode_to_decision_block(cs, setup), chain_cs,
                            n_chain, max(1, a.repeat // 2))
    block_parts = [1e6 / best_rate(lambda cs, k=k: decode_to_decision_block(cs, setup, k),
                                   chain_cs, n_chain, a.repeat) for k in (1, 2, 3)]
    # The glove stream's chain (issue 18 point 4), its three forms measured in turn
    # each round; they must make the same decisions at the same samples.
    g_cs, g_setup = glove_chain_inputs(n_chain, a.chunk)
    seen: dict[str, list[float]] = {m: [] for m in ("columns", "steps", "objects")}
    for m, d in seen.items():
        glove_chain(g_cs, g_setup, m, d)
    assert seen["columns"] == seen["steps"] == seen["objects"] and seen["columns"], seen
    g_rate = {m: 0.0 for m in seen}
    for _ in range(max(1, a.repeat // 2)):
        for m in g_rate:
            g_rate[m] = max(g_rate[m], best_rate(lambda cs, m=m: glove_chain(cs, g_setup, m),
                                                 g_cs, n_chain, 1))
    # the same stream in 64 KiB reads (a backlog, a replay's file reads): the per-read
    # numpy calls spread over 16x more samples
    big_cs = chunks(b"".join(g_cs), BIG_READ)
    g_big = {m: 0.0 for m in ("columns", "objects")}
    for _ in range(max(1, a.repeat // 2)):
        for m in g_big:
            g_big[m] = max(g_big[m], best_rate(lambda cs, m=m: glove_chain(cs, g_setup, m),
                                               big_cs, n_chain, 1))
    # the same chain through a Session with a sink (every sample and step recorded)
    s_rate = {m: 0.0 for m in (True, False)}
    for _ in range(max(1, a.repeat // 2)):
        for m in s_rate:
            s_rate[m] = max(s_rate[m], best_rate(lambda cs, m=m: session_chain(cs, g_setup, m),
                                                 g_cs, n_chain, 1))
    g_what = GLOVE_CHAIN + (f"; --arm {ARM}" if ARM else "")
    g_name = ("host chain bytes -> decision, glove stream, block path, no per-sample "
              f"objects ({g_what})")
    cmd = "python bench/bench_decoder.py" + (f" --arm {ARM}" if ARM else "")
    chain_what = CHAIN + (f"; --arm {ARM}" if ARM else "")
    text_base = (f"text decoder, same typed Samples ({len(txt) / a.samples:.0f} B/sample "
                 "lines)")
    figures = [
        Figure(g_name, g_rate["columns"], "samples/s", "the same chain, an object per sample "
               "(Receiver.feed, SampleTracker.add, Sample, GloveSample, push_sample, a Step)",
               g_rate["objects"], "higher", cmd),
        Figure(f"{g_name}, against a Step per sample", g_rate["columns"], "samples/s",
               "the same chain on the block path with a Step per sample "
               "(push_block_sample)", g_rate["steps"], "higher", cmd),
        Figure(f"{g_name}, against the goal of issue 18", g_rate["columns"], "samples/s",
               "goal of issue 18 (one core)", 1e5, "higher", cmd),
        Figure(f"{g_name}, {BIG_READ // 1024} KiB reads", g_big["columns"], "samples/s",
               "the same chain and reads, an object per sample", g_big["objects"], "higher",
               cmd),
        Figure(f"{g_name}, {BIG_READ // 1024} KiB reads, against the goal of issue 18",
               g_big["columns"], "samples/s", "goal of issue 18 (one core)", 1e5, "higher",
               cmd),
        Figure(f"Session.raw bytes -> decision, glove stream, {a.chunk} B reads, a sink "
               f"taking every sample and step, block path ({g_what})", s_rate[True],
               "samples/s", "the same Session and reads, every read through its "
               "per-sample path", s_rate[False], "higher", cmd),
        Figure(f"host chain bytes -> decision, glove stream, an object per sample "
               f"({g_what}), against the goal of issue 18", g_rate["objects"], "samples/s",
               "goal of issue 18 (one core)", 1e5, "higher", cmd),
        Figure(f"host decoder throughput (COBS {COBS_IMPL}, CRC, typed samples)", dec,
               "samples/s", text_base, base, "higher", cmd),
        Figure("host decoder throughput, against its framing alone", dec, "samples/s",
               "COBS + CRC + version, no objects (FrameDecoder)", framing, "higher", cmd),
        Figure("host decoder + stream bookkeeping throughput", full, "samples/s",
               f"{text_base} + the same bookkeeping", base_track, "higher", cmd),
        Figure("host decoder + stream bookkeeping, block path (a read's samples as "
               "columns, no per-sample objects)", block, "samples/s",
               "the same, an object per sample (Receiver.feed + SampleTracker.add)", full,
               "higher", cmd),
        Figure(f"host chain bytes -> decision, glove + camera ({chain_what})", chain,
               "samples/s", "the same chain scoring every sample afresh (no score reuse)",
               chain_ref, "higher", cmd),
        Figure(f"host chain bytes -> decision, glove + camera ({chain_what}), read chunks "
               "against one by one",
               chain, "samples/s", "the same chain, every sample through push_sample alone "
               "(no prepare_samples)", chain_one, "higher", cmd),
        Figure(f"host chain bytes -> decision, glove + camera, block path with a Step "
               f"per sample ({chain_what})", chain_block, "samples/s",
               "the same chain, an object per sample (Sample, GloveSample; push_sample)",
               chain, "higher", cmd),
        Figure(f"host chain bytes -> decision, glove + camera, block path with a Step "
               f"per sample ({chain_what}), against the goal of issue 18", chain_block,
               "samples/s", "goal of issue 18 (one core)", 1e5, "higher", cmd),
        Figure(f"host chain bytes -> decision, glove + camera ({chain_what}), against the "
               "goal of issue 18",
               chain, "samples/s", "goal of issue 18 (one core)", 1e5, "higher", cmd),
        Figure("host decoder throughput against a full 921600-baud link", dec, "samples/s",
               "921600 baud 8N1 full of 32-byte SAMPLE frames", LINK, "higher", cmd),
        Figure("host decoder + bookkeeping against a full 921600-baud link", full,
               "samples/s", "921600 baud 8N1 full of 32-byte SAMPLE frames", LINK, "higher",
               cmd),
        Figure("host core share for a 921600-baud link full of samples", 100 * LINK / full,
               "% of a core", f"{text_base} + the same bookkeeping", 100 * LINK / base_track,
               "lower", cmd),
    ]
    report(figures, str(a.json) if a.json else None)
    print(read_size_sweep(b"".join(g_cs), g_setup, n_chain, max(1, a.repeat // 2)))
    g_parts, g_share = glove_breakdown(g_cs, g_setup, a.repeat)
    print("glove stream chain, block path, us per glove sample: " + ", ".join(
        f"{name} {us:.1f}" for name, us in zip(GLOVE_STAGES, g_parts, strict=True))
        + f"; sum {sum(g_parts):.1f} (1e5 samples/s is 10 us); {100 * g_share:.1f} % of "
        "the samples pushed one by one")
    parts = breakdown(chain_cs, setup, n_chain, a.repeat)
    print("host chain, us per glove sample (process time; each stage the difference of "
          "the chain cut after it): " + ", ".join(
              f"{name} {us:.1f}" for name, us in zip(STAGES, parts, strict=True))
          + f"; sum {sum(parts):.1f} (1e5 samples/s is 10 us); without the camera frames "
          f"{sum(parts) - parts[2]:.1f} (the breakdown scores one arm, whatever --arm)")
    dec_b, trk_b, prep_b = (block_parts[0], block_parts[1] - block_parts[0],
                            block_parts[2] - block_parts[1])
    print(f"block path, us per glove sample: feed_block {dec_b:.1f}, add_block {trk_b:.1f}, "
          f"prepare_block (glove clock, kernels) {prep_b:.1f}, the rest (camera frames, "
          f"scorer, assistant, Step; per sample) {1e6 / chain_block - block_parts[2]:.1f}; "
          f"sum {1e6 / chain_block:.1f}" + (f" (--arm {ARM})" if ARM else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
