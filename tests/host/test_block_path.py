"""The block path of the decoder and the tracker (Receiver.feed_block ->
SampleTracker.add_block: a read's samples as numpy columns, no object per sample) gives
exactly what feed + add give one sample at a time, for reads of 1 byte to 64 KiB: every
sample's values (built from the columns on demand), the receiver's counters, the other
messages and where they fall between the samples, and the tracker's state after each
read that gave a message (stats, rates, clock fit, last sample).  The stream has seq
and t_us wraps, gaps, duplicates (seq and t_us repeated), device restarts (seq and t_us
back), corrupted bytes, a malformed SAMPLE, unknown frame types, STATUS frames between
samples, and samples with a sensor not VALID or RESET_SEEN."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402
from test_chunk_path import T0, _run, _stream  # noqa: E402
from test_hot_path import _fields, _same  # noqa: E402

from ergoglove import pipeline as pipeline_mod  # noqa: E402
from ergoglove.pipeline import Pipeline, Step  # noqa: E402
from ergoglove.protocol import (  # noqa: E402
    MsgType,
    Sample,
    SampleSensor,
    encode_message,
    encode_wire,
)
from ergoglove.protocol.messages import Flag, parse_samples, sample_from_row  # noqa: E402
from ergoglove.protocol.receiver import Receiver  # noqa: E402
from ergoglove.stream.clock import ClockEstimator  # noqa: E402
from ergoglove.stream.tracker import SampleTracker  # noqa: E402


def _wire() -> bytes:
    parts: list[bytes] = []
    rng = np.random.default_rng(7)
    seq, t = 65_300, (1 << 32) - 3_000_000  # both wrap
    for i in range(4000):
        hf = int(Flag.VALID) if i % 97 != 3 else 0
        ff = int(Flag.VALID) | (int(Flag.RESET_SEEN) if i % 501 == 7 else 0)
        h = SampleSensor(tuple(int(v) for v in rng.integers(-16384, 16384, 4)), 0xFF, hf)  # type: ignore[arg-type]
        f = SampleSensor(tuple(int(v) for v in rng.integers(-16384, 16384, 4)), 0x3C, ff)  # type: ignore[arg-type]
        parts.append(encode_message(Sample(seq & 0xFFFF, t & 0xFFFFFFFF, (h, f))))
        if i % 311 == 0:
            parts.append(encode_wire(MsgType.STATUS, bytes(35)))
        if i % 401 == 0:
            parts.append(encode_wire(0x6F, b"unknown"))
        if i % 457 == 0:
            parts.append(encode_wire(MsgType.SAMPLE, bytes(20)))  # malformed
        # mostly 10 ms steps; gaps, duplicates, and two restarts
        seq += 1 + (3 if i % 173 == 0 else 0) - (1 if i % 229 == 0 else 0)
        t += 10_000 if i % 229 else 0  # a duplicate repeats its time too
        if i in (1500, 2900):
            seq, t = 5, 40_000 + i  # the device rebooted
    data = bytearray(b"".join(parts))
    for k in rng.choice(len(data), size=30, replace=False):
        data[k] ^= 0x5A
    return bytes(data)


def _state(tr: SampleTracker) -> tuple[object, ...]:
    return (tr.stats(), tr.rate(0), tr.rate(1), tr.clock_estimate(), tr.last,
            tuple(tuple(d) for d in tr._valid_times), tuple(tr.last_valid_host),
            tr._first_t_us, tr._index, tr._t_base)


def _one_by_one(data: bytes, chunk: int) -> list[object]:
    rx, tr = Receiver(synchronised=True), SampleTracker()
    out: list[object] = []
    for k, a in enumerate(range(0, len(data), chunk)):
        host = 0.01 * k + 0.002
        ms = rx.feed(data[a: a + chunk])
        for m in ms:
            out.append(tr.add(m, host) if isinstance(m, Sample) else m)
        if ms or a + chunk >= len(data):
            out.append((rx.counters.as_dict(), _state(tr)))
    return out


def _block(data: bytes, chunk: int) -> list[object]:
    rx, tr = Receiver(synchronised=True), SampleTracker()
    out: list[object] = []
    for k, a in enumerate(range(0, len(data), chunk)):
        host = 0.01 * k + 0.002
        rows, others = rx.feed_block(data[a: a + chunk])
        cols = tr.add_block(rows, host)
        j = 0
        for i in range(len(cols) + 1):
            while j < len(others) and others[j][0] == i:
                out.append(others[j][1])
                j += 1
            if i < len(cols):
                out.append(cols.sample(i))
        if len(cols) or others or a + chunk >= len(data):
            out.append((rx.counters.as_dict(), _state(tr)))
    return out


@pytest.fixture(scope="module")
def wire() -> bytes:
    return _wire()


@pytest.mark.parametrize("chunk", [1, 32, 300, 4096, 65536])
def test_block_path_equals_sample_by_sample(wire: bytes, chunk: int) -> None:
    if chunk < 64:  # a read per sample or less: the first restart is enough (shorter)
        wire = wire[: len(wire) * 2 // 5]
    one, block = _one_by_one(wire, chunk), _block(wire, chunk)
    assert len(block) == len(one)
    for i, (a, b) in enumerate(zip(block, one, strict=True)):
        assert a == b, (chunk, i, a, b)
    counters, state = one[-1]  # type: ignore[misc]
    st = state[0]
    assert st.restarts == (1 if chunk < 64 else 2) and st.gaps > 0 and st.duplicates > 0
    assert counters["crc_errors"] > 0 and counters["malformed"] > 0
    assert counters["unknown_type"] > 0


def test_block_columns_are_the_samples_values(wire: bytes) -> None:
    """The columns themselves (what a block consumer reads, not only the objects built
    from them) hold add()'s values; with a receive time per sample too."""
    rx, tr = Receiver(synchronised=True), SampleTracker()
    ms = [m for m in rx.feed(wire) if isinstance(m, Sample)]
    host = 5.0 + 0.01 * np.arange(len(ms)) + np.where(np.arange(len(ms)) % 3, 0.004, 0.0)
    ref = [tr.add(m, h) for m, h in zip(ms, host.tolist(), strict=True)]
    rows, _ = Receiver(synchronised=True).feed_block(wire)
    tb = SampleTracker()
    cols = tb.add_block(rows, host)
    assert [cols.sample(i) for i in range(len(cols))] == ref
    assert _state(tb) == _state(tr)
    # a block ending on a hand not VALID: its last valid time is an earlier sample's
    k = int(np.flatnonzero((rows["hand_flags"] & int(Flag.VALID)) == 0)[0]) + 1
    ta, tb = SampleTracker(), SampleTracker()
    for m, h in zip(ms[:k], host[:k].tolist(), strict=True):
        ta.add(m, h)
    tb.add_block(rows[:k], host[:k])
    assert _state(tb) == _state(ta)
    assert cols.t_us.tolist() == [g.t_us for g in ref]
    assert cols.index.tolist() == [g.index for g in ref]
    assert cols.gap.tolist() == [g.gap for g in ref]
    assert cols.hand_quat.tolist() == [list(g.hand.quat) for g in ref]
    assert cols.forearm_quat.tolist() == [list(g.forearm.quat) for g in ref]


def test_parse_samples_is_parse_sample() -> None:
    """One layout for both readers: every field of a block row is parse_sample's (a
    longer body's extra bytes ignored by both)."""
    s = Sample(65535, 0xFFFFFFFF, (SampleSensor((-16384, 16383, -1, 0), 0xFF, 0x81),
                                   SampleSensor((1, -2, 3, -4), 0x3C, 0x01)))
    body = s.body()
    rows = parse_samples([body, body + b"\x01\x02"])
    assert [sample_from_row(r) for r in rows] == [s, s]


def test_clock_add_many_is_add_in_order() -> None:
    rng = np.random.default_rng(3)
    dev = np.cumsum(rng.uniform(0.0, 0.02, 5000))
    dev[100:110] = dev[100]  # repeated device times: ties of the minimum
    host = dev + 0.3 + rng.exponential(0.004, 5000)
    a, b = ClockEstimator(), ClockEstimator()
    for x, y in zip(dev.tolist(), host.tolist(), strict=True):
        a.add(x, y)
    for lo in range(0, 5000, 777):
        b.add_many(dev[lo: lo + 777], host[lo: lo + 777])
    assert [list(x) for x in a._bins] == [list(x) for x in b._bins]
    assert a.estimate() == b.estimate()


def _clock_one_by_one_and_by_reads(dev: np.ndarray, host: np.ndarray, per_read: int
                                   ) -> tuple[Any, Any, list[float]]:
    """A GloveClock called per sample and one given the reads through ``many``: the
    same times (asserted), both clocks and the times returned for more checks."""
    from ergoglove.pipeline import GloveClock

    one, many = GloveClock(), GloveClock()
    ref = [one(d, h) for d, h in zip(dev.tolist(), host.tolist(), strict=True)]
    got: list[float] = []
    for lo in range(0, len(dev), per_read):
        got += many.many(dev[lo: lo + per_read], host[lo: lo + per_read]).tolist()
    assert got == ref
    return one, many, ref


@pytest.mark.parametrize("per_read", [1, 3, 40, 700])
def test_glove_clock_many_is_one_by_one(per_read: int) -> None:
    """GloveClock.many over a read's samples gives the bits of calling it per sample:
    reads of one host time, USB-like jitter, drift, device restarts (time back, by 35 s
    and by 5 ms), times the forced increase moves (host time back)."""
    rng = np.random.default_rng(per_read)
    n = 6000
    dev = (np.arange(n) * 10_000 + 3_000_000) * 1e-6
    host = dev * (1 + 40e-6) + 100.0 + rng.exponential(0.003, n)  # host time goes on
    dev[4000:] -= 35.0  # the device restarted: its clock back
    dev[5000:] -= 0.015  # and again, back by 5 ms: inside one bin
    # back by 2 ms at a bin's second sample (its first ~5 ms into the bin)
    k = next(i for i in range(5200, n) if dev[i] // 0.5 != dev[i - 1] // 0.5
             and dev[i] % 0.5 >= 0.004)
    dev[k + 1:] -= 0.012
    reads = np.arange(n) // per_read
    host = np.maximum.reduceat(host, np.r_[0, np.flatnonzero(np.diff(reads)) + 1])[reads]
    host[2000:2100] -= 0.5  # the host's stamps step back: the forced increase acts
    one, many, ref = _clock_one_by_one_and_by_reads(dev, host, per_read)
    forced = np.diff(ref) < 2e-6
    assert 0 < forced.sum() < n  # the forced increase acts, not everywhere
    assert (one._last, one._last_device) == (many._last, many._last_device)


@pytest.mark.parametrize("per_read", [2, 127, 2048])
def test_glove_clock_many_over_gaps_is_one_by_one(per_read: int) -> None:
    """GloveClock.many across device-time gaps forward, no restart: one longer than the
    fit's window (the estimator keeps one bin or two after it: the fit starts over
    inside a read), one just inside it, and one of a few bins."""
    rng = np.random.default_rng(per_read + 7)
    n = 8000
    dev = (np.arange(n) * 10_000 + 1_000_000) * 1e-6
    dev[2500:] += 40.0  # longer than the 30 s window
    dev[4100:] += 29.7  # inside it
    dev[6003:] += 1.3
    host = dev * (1 - 25e-6) + 7.0 + rng.exponential(0.002, n)
    one, many, ref = _clock_one_by_one_and_by_reads(dev, host, per_read)
    assert (one._last, one._last_device) == (many._last, many._last_device)
    assert [list(b) for b in one._est._bins] == [list(b) for b in many._est._bins]


# ----------------------------------------------------------------- the pipeline's block

def _run_block(data: bytes, skeletons: list[tuple[float, Any]], chunk: int,
               arm: Any = None) -> list[object]:
    """test_chunk_path._run on the block path: feed_block, add_block, prepare_block,
    push_block_sample, the same reads, host times, skeletons and completions."""
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal, arm=arm)
    rx, tr = Receiver(synchronised=True), SampleTracker()
    out: list[object] = []
    k = 0

    def emit(step: Step | None) -> None:
        out.append(_fields(step))
        if step is not None and step.decision is not None:
            pipe.robot_done(step.decision.id)

    t_read = 0.0
    for a in range(0, len(data), chunk):
        rows, _ = rx.feed_block(data[a: a + chunk])
        if len(rows):
            t_read = max(t_read, ((int(rows["t_us"][-1]) - T0) % (1 << 32)) * 1e-6 + 0.002)
        cols = tr.add_block(rows, t_read)
        block = pipe.prepare_block(cols)
        for i in range(len(cols)):
            t_us = int(cols.t_us[i])
            while k < len(skeletons) and skeletons[k][0] <= ((t_us - T0) * 1e-6 + 0.002):
                emit(pipe.push_skeleton(skeletons[k][1]))
                k += 1
            ts, step = pipe.push_block_sample(block, i)
            out.append(ts)
            emit(step)
    c = pipe.counters
    out.append((c.glove, c.skeleton, c.invalid_glove, c.rejected, c.decisions,
                c.last_rejection, rx.counters.as_dict(), tr.stats()))
    return out


@pytest.fixture(scope="module")
def scored() -> tuple[bytes, list[tuple[float, Any]]]:
    return _stream()


@pytest.mark.parametrize("chunk", [1, 33, 4096, 65536])
def test_pipeline_block_equals_sample_by_sample(scored: Any, chunk: int,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """Every step, session time, counter and rejection of the block path equals the
    per-sample path's (test_chunk_path's stream: RULA bands, camera dropouts, stale
    glove, gaps, wraps, corruption, sensors not VALID, refused quaternions), with the
    glove kernels on for blocks of 2 samples or more."""
    monkeypatch.setattr(pipeline_mod, "CHUNK_MIN_SAMPLES", 2)
    data, skeletons = scored
    if chunk < 32:
        data = data[: len(data) // 4]
    one, _ = _run(data, skeletons, chunk, prepared=False)
    got = _run_block(data, skeletons, chunk)
    assert len(got) == len(one) > 300
    for i, (a, b) in enumerate(zip(got, one, strict=True)):
        assert _same(a, b), (chunk, i, a, b)
    counters = got[-1]
    assert counters[2] > 0 and counters[3] > 0  # type: ignore[index]


def test_pipeline_block_equals_sample_by_sample_both_arms(scored: Any) -> None:
    data, skeletons = scored
    one, _ = _run(data, skeletons, 4096, prepared=False, arm="both")
    got = _run_block(data, skeletons, 4096, arm="both")
    assert len(got) == len(one)
    for i, (a, b) in enumerate(zip(got, one, strict=True)):
        assert _same(a, b), (i, a, b)


# ------------------------------------------------- push_block: runs, no per-sample objects

def _due(t_us: int) -> float:
    return (t_us - T0) * 1e-6 + 0.002


def _feed(pipe: Pipeline, data: bytes, skeletons: list[tuple[float, Any]], chunk: int,
          block: bool, done: bool = True) -> tuple[list[object], int, int]:
    """test_chunk_path._run (block=False: every sample through push_sample, no
    prepared rows) or the same on push_block (block=True), the skeletons due before a
    sample pushed just before it, every decision completed at once (``done``).
    Returns every output, how many samples went through push_block_sample and how
    many glove samples were scored."""
    rx, tr = Receiver(synchronised=True), SampleTracker()
    out: list[object] = []
    k = pushed = 0

    def emit(step: Step | None) -> None:
        out.append(_fields(step))
        if step is not None and step.both is not None:  # both arms' frames too
            b = step.both
            out.append((b.t, b.working_arm, b.working_reason, b.choice, b.side_by_side,
                        *(_fields(dataclasses.replace(step, frame=f)) for f in (b.right,
                                                                                 b.left))))
        if done and step is not None and step.decision is not None:
            pipe.robot_done(step.decision.id)

    def skeletons_due(t_us: int) -> None:
        nonlocal k
        while k < len(skeletons) and skeletons[k][0] <= _due(t_us):
            emit(pipe.push_skeleton(skeletons[k][1]))
            k += 1

    t_read = 0.0
    for a in range(0, len(data), chunk):
        if not block:
            msgs = [m for m in rx.feed(data[a: a + chunk]) if isinstance(m, Sample)]
            if msgs:
                t_read = max(t_read, ((msgs[-1].t_us - T0) % (1 << 32)) * 1e-6 + 0.002)
            for g in [tr.add(m, t_read) for m in msgs]:
                skeletons_due(g.t_us)
                ts, step = pipe.push_sample(g)
                out.append(ts)
                emit(step)
            continue
        rows, _ = rx.feed_block(data[a: a + chunk])
        if len(rows):
            t_read = max(t_read, ((int(rows["t_us"][-1]) - T0) % (1 << 32)) * 1e-6 + 0.002)
        cols = tr.add_block(rows, t_read)
        prepared = pipe.prepare_block(cols)
        t_us = cols.t_us.tolist()
        i = 0
        while i < len(t_us):
            skeletons_due(t_us[i])
            e = i + 1  # up to the next sample a skeleton comes before
            while e < len(t_us) and not (k < len(skeletons) and skeletons[k][0] <= _due(t_us[e])):
                e += 1
            res = pipe.push_block(prepared, i, e)
            assert res.start == i < res.end <= e
            pushed += res.pushed
            scores = res.arm_scores()
            for j in range(res.start, res.end):
                step = res.step(j)
                assert scores[j - i] == (-1 if step is None else step.frame.scores.posture_a)
                out.append(prepared.times[j])
                emit(step)
            assert [d for _, d in res.decisions] == [
                s.decision for s in map(res.step, range(i, res.end))
                if s is not None and s.decision is not None]
            i = res.end
    c = pipe.counters
    a = pipe.assistant
    out.append((c.glove, c.skeleton, c.invalid_glove, c.rejected, c.decisions,
                c.last_rejection, rx.counters.as_dict(), tr.stats(), a.status,
                a.activation_onset, dict(a._onsets), a.executing, a._next_id,
                _fields(pipe.last_step), pipe.glove_clock._last))
    for arm in ("right", "left") if pipe.arms is not None else ():
        sc_ = pipe.arms.scorer(arm)  # type: ignore[arg-type]
        out.append((sc_._glove_t, sc_._qf, sc_._wrist_angles, repr(sc_.latest)))
    out.append((pipe.scorer._glove_t, pipe.scorer._qf, repr(pipe.scorer.latest)))
    return out, pushed, c.glove


def _check_push_block(data: bytes, skeletons: list[tuple[float, Any]], chunk: int,
                      make: Any, done: bool = True) -> tuple[int, int]:
    one, _, _ = _feed(make(), data, skeletons, chunk, block=False, done=done)
    got, pushed, glove = _feed(make(), data, skeletons, chunk, block=True, done=done)
    assert len(got) == len(one)
    for i, (a, b) in enumerate(zip(got, one, strict=True)):
        assert _same(a, b), (chunk, i, a, b)
    return pushed, glove


def _sparse(skeletons: list[tuple[float, Any]], every_s: float) -> list[tuple[float, Any]]:
    """One skeleton frame in ``every_s`` seconds (the glove's samples between them)."""
    out, nxt = [], -1.0
    for t, sk in skeletons:
        if t >= nxt:
            out.append((t, sk))
            nxt = t + every_s
    return out


@pytest.mark.parametrize(("chunk", "arm", "every_s", "age"), [
    (4096, None, 0.0, None),  # the 30 Hz camera: runs of a few samples
    (4096, None, 2.5, 3.0),  # a frame every 2.5 s held fresh: long runs, decisions
    (65536, None, 2.5, 3.0),  # one read: its samples stamped alike (the clock skewed)
    (4096, None, 1.0, None),  # a frame a second: stale between, runs across the turn
    (4096, "both", 2.5, 3.0),
    (4096, "right", 2.5, 3.0),
])
def test_push_block_equals_sample_by_sample(scored: Any, chunk: int, arm: Any,
                                            every_s: float, age: float | None) -> None:
    """push_block (runs of alike samples counted, the Steps built on demand) gives
    exactly the per-sample path's steps, session times, decisions at the same samples,
    counters, assistant state and scorers' state (test_chunk_path's stream: wrist
    across every band, camera dropouts, gaps, wraps, corruption, sensors not VALID,
    refused quaternions), and pushes far fewer samples where the camera is sparse."""
    from ergoglove.ergonomics.scoring import ScoringConfig

    data, skeletons = scored
    cal, _ = rec_synth.calibration()
    if every_s:
        skeletons = _sparse(skeletons, every_s)
    scoring = None if age is None else ScoringConfig(max_skeleton_age_s=age)
    pushed, glove = _check_push_block(
        data, skeletons, chunk, lambda: Pipeline(cal, scoring=scoring, arm=arm))
    assert glove > 800
    if every_s:
        assert pushed < 0.8 * glove, (pushed, glove)


def test_push_block_executing_without_robot_done_and_expiring(scored: Any) -> None:
    """Decisions left executing (no robot_done: the assistant's 'executing' wait) and
    an execution timeout (its own timer, due between samples)."""
    from ergoglove.assistant import AssistantConfig
    from ergoglove.ergonomics.scoring import ScoringConfig

    data, skeletons = scored
    cal, _ = rec_synth.calibration()
    skeletons = _sparse(skeletons, 2.5)
    for timeout in (None, 1.3):
        def make(timeout: float | None = timeout) -> Pipeline:
            return Pipeline(cal, scoring=ScoringConfig(max_skeleton_age_s=3.0),
                            assistant=AssistantConfig(execution_timeout_s=timeout), arm=None)
        pushed, glove = _check_push_block(data, skeletons, 4096, make, done=False)
        assert pushed < 0.5 * glove, (timeout, pushed, glove)


def _gentle(data: bytes) -> bytes:
    """``data``'s samples (as decoded: the corrupted frames left out) with the hand
    turned to a wrist that wanders within the plausible range, around the assistant's
    wrist window and RULA's bands (a bounded random walk), 40 bytes corrupted again."""
    from test_hot_path import _q14

    from ergoglove.ergonomics import quat

    _, glove = rec_synth.calibration()
    rng = np.random.default_rng(5)
    w = np.zeros(3)
    out: list[bytes] = []
    axes = [np.array(a, dtype=float) for a in ((0, 0, 1), (1, 0, 0), (0, 1, 0))]
    for m in Receiver(synchronised=True).feed(data):
        if not isinstance(m, Sample):
            continue
        h, f = m.sensors
        q_seg = quat.qmul(np.array(f.quat) / 16384.0, quat.qconj(glove.m_f))
        w = np.clip(w + rng.normal(size=3) * (1.2, 0.8, 2.0), (-22, -14, -40), (22, 14, 40))
        r = np.radians(w) * np.array([1.0, glove.s, glove.s])
        a_q = quat.qmul(quat.qmul(quat.from_axis_angle(axes[0], r[0]),
                                  quat.from_axis_angle(axes[1], r[1])),
                        quat.from_axis_angle(axes[2], r[2]))
        qh = quat.qmul(quat.qmul(q_seg, a_q), glove.m_h)
        out.append(encode_message(Sample(m.seq, m.t_us, (
            SampleSensor(_q14(qh), h.calib_stat, h.flags), f))))
    wire = bytearray(b"".join(out))
    for k in rng.choice(len(wire), size=40, replace=False):
        wire[k] ^= 0xA5
    return bytes(wire)


def test_push_block_wrist_causes_off_the_rula_bands(scored: Any) -> None:
    """The assistant's wrist window away from RULA's wrist bands (the score's key alone
    does not tell its causes 5 and 6 apart: Assistant.wrist_edges does), with and
    without hysteresis."""
    from ergoglove.assistant import AssistantConfig
    from ergoglove.assistant.causes import CauseThresholds
    from ergoglove.ergonomics.scoring import ScoringConfig

    data, skeletons = scored
    data = _gentle(data)
    cal, _ = rec_synth.calibration()
    skeletons = _sparse(skeletons, 2.5)
    window = CauseThresholds(wrist_flexion_deg=9.0, wrist_deviation_deg=4.0)
    for hysteresis in (0.0, 2.0):
        def make(h: float = hysteresis) -> Pipeline:
            return Pipeline(cal, scoring=ScoringConfig(max_skeleton_age_s=3.0), arm=None,
                            assistant=AssistantConfig(window=window, hysteresis_deg=h))
        pushed, glove = _check_push_block(data, skeletons, 4096, make)
        assert pushed < 0.8 * glove, (hysteresis, pushed, glove)


def test_push_block_forearm_keepalive(scored: Any) -> None:
    """Skeleton frames that lost the wrist: the scorer rebuilds it from the forearm IMU
    for every glove sample (the keep-alive depends on the sample: no runs there)."""
    from ergoglove.ergonomics.scoring import ScoringConfig
    from ergoglove.ergonomics.skeleton import JOINT_INDEX

    data, skeletons = scored
    cal, _ = rec_synth.calibration()
    w = JOINT_INDEX["right_wrist"]
    lost = []
    for k, (t, sk) in enumerate(_sparse(skeletons, 0.5)):
        p = np.array(sk.positions, dtype=float)
        if k % 3:
            p[..., w, :] = np.nan
        lost.append((t, type(sk)(p, timestamp=sk.timestamp, camera=sk.camera)))
    pushed, glove = _check_push_block(
        data, lost, 4096, lambda: Pipeline(
            cal, scoring=ScoringConfig(max_skeleton_age_s=3.0, forearm_keepalive_s=2.0),
            arm=None))
    assert glove > 800 and pushed < glove


def test_push_block_short_blocks_go_one_by_one(scored: Any) -> None:
    """Reads below CHUNK_MIN_SAMPLES have no glove columns: every sample is pushed."""
    data, skeletons = scored
    cal, _ = rec_synth.calibration()
    data = data[: len(data) // 4]
    pushed, glove = _check_push_block(data, skeletons, 33, lambda: Pipeline(cal, arm=None))
    assert pushed >= glove


def test_quiet_until_follows_the_timers() -> None:
    """The assistant's query of its own timers: every frame before the time it gives
    changes nothing (no decision, the same status), the decision comes at or after
    it; 'unknown' (-inf) before any frame and after a decision."""
    from ergoglove.assistant import Assistant

    cal, _ = rec_synth.calibration()
    a = Assistant(cal)
    assert a.quiet_until() == -np.inf
    frames = _frames_above_threshold(cal)
    a.update(frames[0])
    status, q = a.status, a.quiet_until()
    quiet = finite = 0
    for f in frames[1:]:
        d = a.update(f)
        if f.t < q:
            quiet += 1
            assert d is None and a.status == status, (f.t, q)
        if d is not None:
            assert q <= f.t < q + 0.1  # within a frame (1/30 s) of the transient's end
            break
        status, q = a.status, a.quiet_until()
        finite += np.isfinite(q)
    else:
        raise AssertionError("no decision")
    assert quiet > 20 and finite > 20
    assert a.quiet_until() == -np.inf  # the next frame says "executing"


def _frames_above_threshold(cal: Any) -> list[Any]:
    import synth

    from ergoglove.ergonomics.scoring import StreamScorer
    sc_ = StreamScorer(cal)
    pose = {"abduction": 35.0, "elbow": 90.0}
    out = []
    for i in range(200):
        out.append(sc_.push_skeleton(synth.skeleton(timestamp=i / 30, arm="right", **pose)))
    return out


@pytest.mark.parametrize("hysteresis", [0.0, 2.0])
def test_wrist_run_codes_are_the_wrist_key_and_causes(hysteresis: float) -> None:
    """push_block's run codes of the wrist angles: equal codes only where the scorer's
    wrist key and the assistant's wrist causes (active, held) are equal, on RULA's band
    edges, the plausible range's, the assistant's windows, NaN and beyond; and one
    code per key and causes wherever the angles lie within one pair of edges."""
    from ergoglove.assistant import AssistantConfig
    from ergoglove.assistant.causes import CauseThresholds, active_causes_scalar
    from ergoglove.ergonomics import scoring
    from ergoglove.pipeline import wrist_run_codes

    cal, _ = rec_synth.calibration()
    window = CauseThresholds(wrist_flexion_deg=9.0, wrist_deviation_deg=4.0)
    pipe = Pipeline(cal, arm=None, assistant=AssistantConfig(window=window,
                                                              hysteresis_deg=hysteresis))
    r, a = pipe.scorer._rules, pipe.assistant
    edges = [0.0, r.w_neutral, -r.w_neutral, 15.0, -15.0, r.w_dev, -r.w_dev, r.w_end,
             -r.w_end, r.wf_lo, r.wf_hi, r.wd_lo, r.wd_hi, r.wt_abs, -r.wt_abs, 9.0, -9.0,
             4.0, -4.0, 7.0, -7.0, 2.0, -2.0]
    edges += [np.nextafter(e, d) for e in edges for d in (-np.inf, np.inf)]
    edges += [np.nan, np.inf, -np.inf, 1e300, -1e300]
    rng = np.random.default_rng(3)
    pick = rng.choice(np.array(edges + list(rng.uniform(-120, 120, 40))), size=(8000, 3))
    codes = wrist_run_codes(pipe._run_edges(), pick[:, 0], pick[:, 1], pick[:, 2]).tolist()

    def read(f: float, d: float, t: float) -> object:
        act = active_causes_scalar(0.0, 0.0, 90.0, 0.0, f, -d, a.config.window)[4:]
        held = active_causes_scalar(0.0, 0.0, 90.0, 0.0, f, -d, a._hold)[4:]
        return scoring._wrist_key(f, d, t, r, 0), act, held if hysteresis else act

    by_code: dict[int, object] = {}
    for k, c in zip(map(read, *pick.T.tolist()), codes, strict=True):
        assert by_code.setdefault(c, k) == k, (k, c)
    assert len(set(by_code.values())) >= 20
    # angles between two neighbouring edges share their code: no run is cut for nothing
    inside = np.array([[3.0, 1.0, 10.0], [3.5, 1.5, -20.0], [6.0, 0.5, 10.0]])
    c = wrist_run_codes(pipe._run_edges(), *inside.T)
    assert c[0] == c[1] != c[2]


def test_the_glove_chain_bench_keeps_deciding_alike(monkeypatch: pytest.MonkeyPatch) -> None:
    """bench_decoder's glove-stream chain makes the same decisions at the same times in
    its three forms (columns, a Step per sample, objects), several of them (the robot
    completes each), and the columns form pushes a small share of the samples."""
    root = Path(__file__).resolve().parents[2]
    monkeypatch.syspath_prepend(str(root / "bench"))
    import bench_decoder

    cs, setup = bench_decoder.glove_chain_inputs(800, 4096)
    seen = {}
    for mode in ("columns", "steps", "objects"):
        d: list[float] = []
        assert bench_decoder.glove_chain(cs, setup, mode, d) == 800
        seen[mode] = d
    assert seen["columns"] == seen["steps"] == seen["objects"]
    assert len(seen["columns"]) >= 4  # a transient (1 s) or so each, over 8 s
    n, pushed = bench_decoder.glove_chain_upto(cs, setup, len(bench_decoder.GLOVE_STAGES))
    assert n == 800 and pushed < 0.4 * n, pushed
