"""Stream logic with synthetic frames: unwrapping, gaps, restarts, rates, clock fit,
staleness, and the callback / iterator / asyncio interfaces."""

from __future__ import annotations

import asyncio
import random
import time

import pytest
from host_fakes import MemoryTransport, sample_wire

from ergoglove.protocol import (
    Identify,
    Sample,
    SampleSensor,
    SensorInfo,
    encode_message,
)
from ergoglove.stream import ClockEstimator, GloveSample, GloveStream, SampleTracker
from ergoglove.transport import ReplayTransport


def raw(seq: int, t_us: int, hv: bool = True, fv: bool = True) -> Sample:
    v = SampleSensor((16384, -8192, 0, 8192), 0b11100100, 1)
    z = SampleSensor((0, 0, 0, 0), 0, 0x02)
    return Sample(seq & 0xFFFF, t_us & 0xFFFFFFFF, (v if hv else z, v if fv else z))


def test_tracker_unwraps_seq_and_time_and_counts_gaps() -> None:
    tr = SampleTracker()
    seq0, t0 = 65530, (1 << 32) - 30_000
    out = []
    for i in range(20):
        if i in (8, 12, 13):
            continue  # three lost samples, two gap events
        out.append(tr.add(raw(seq0 + i, t0 + i * 10_000), host_time=i * 0.01))
    assert [s.index for s in out] == [seq0 + i for i in range(20) if i not in (8, 12, 13)]
    assert [s.t_us for s in out] == [t0 + i * 10_000 for i in range(20) if i not in (8, 12, 13)]
    assert out[-1].t_us > 1 << 32
    assert [s.gap for s in out if s.gap] == [1, 2]
    st = tr.stats()
    assert (st.received, st.gaps, st.gap_events, st.duplicates) == (17, 3, 2, 0)
    s = out[0]
    assert s.hand.quat == (1.0, -0.5, 0.0, 0.5)
    assert (s.hand.calib.sys, s.hand.calib.gyr, s.hand.calib.acc, s.hand.calib.mag) == \
        (3, 2, 1, 0)


def test_tracker_duplicates_and_device_restart() -> None:
    tr = SampleTracker()
    tr.add(raw(100, 1_000_000), 0.0)
    tr.add(raw(101, 1_010_000), 0.01)
    tr.add(raw(101, 1_010_000), 0.01)
    s = tr.add(raw(0, 5_000), 0.02)  # the device rebooted: seq and clock start over
    assert s.gap == 0 and s.index == 0 and s.t_us == 5_000
    st = tr.stats()
    assert (st.duplicates, st.restarts, st.gaps) == (1, 1, 0)


def test_tracker_per_sensor_rate_and_age() -> None:
    tr = SampleTracker(rate_window_s=1.0)
    for i in range(300):  # 3 s at 100 Hz; forearm valid every other sample
        tr.add(raw(i, i * 10_000, hv=True, fv=i % 2 == 0), host_time=i * 0.01)
    assert tr.rate(0) == pytest.approx(100, abs=1)
    assert tr.rate(1) == pytest.approx(50, abs=1)
    for i in range(300, 350):  # hand stops being valid
        tr.add(raw(i, i * 10_000, hv=False), host_time=i * 0.01)
    assert tr.rate(0) == pytest.approx(50, abs=1.5)  # half the window still had it
    assert tr.age(0, now=3.5) == pytest.approx(0.51, abs=1e-6)
    assert tr.stats().valid == (300, 200)


def test_clock_estimator_recovers_offset_and_drift_from_the_lower_envelope() -> None:
    rng = random.Random(3)
    est = ClockEstimator(window_s=30, bin_s=0.5)
    offset, drift = 1234.5, 80e-6  # host runs 80 ppm fast
    for i in range(2000):
        d = i * 0.01
        delay = 0.0002 + rng.expovariate(1 / 0.003)  # USB/OS jitter, always positive
        est.add(d, d + offset + drift * d + delay)
    e = est.estimate()
    assert e is not None
    assert e.drift_ppm == pytest.approx(80, abs=15)
    assert e.device_to_host(10.0) - (10.0 + offset + drift * 10.0) == pytest.approx(
        0.0002, abs=0.0003)


def test_clock_estimator_short_baseline_has_no_slope() -> None:
    est = ClockEstimator()
    est.add(0.0, 10.003)
    est.add(0.01, 10.011)
    e = est.estimate()
    assert e is not None and e.drift_ppm == 0 and e.offset_s == pytest.approx(10.001)


def test_stream_callbacks_iterator_and_counters_from_a_replay() -> None:
    data = b"\x55\x66" + b"".join(sample_wire(i, i * 10_000) for i in range(50) if i != 20)
    stream = GloveStream(ReplayTransport(data, chunk_size=13))
    got: list[GloveSample] = []
    stream.add_sample_callback(got.append)
    it = stream.samples(timeout=2)
    stream.start()
    from_iter = list(it)
    stream.close()
    # unsynchronised start: the garbage and the first frame go to synchronisation
    assert [s.seq for s in got] == [i for i in range(1, 50) if i != 20]
    assert [s.seq for s in from_iter] == [s.seq for s in got]
    assert stream.stats.gaps == 1
    c = stream.counters
    assert (c.frames, c.errors, c.dropped_bytes) == (48, 0, 2 + 31)


def test_stream_identify_marks_a_device_restart() -> None:
    ident = Identify((0, 1, 0), 1, 100, 0, (SensorInfo(0xA0, 1, 1),) * 2, "x")  # type: ignore[arg-type]
    data = (encode_message(ident) + sample_wire(500, 5_000_000) + sample_wire(501, 5_010_000)
            + encode_message(ident) + sample_wire(0, 0) + sample_wire(1, 10_000))
    stream = GloveStream(ReplayTransport(data), synchronised=True)
    it = stream.samples(timeout=2)
    stream.start()
    got = list(it)
    stream.close()
    assert [s.index for s in got] == [500, 501, 0, 1]
    assert stream.stats.restarts == 1 and stream.stats.gaps == 0
    assert stream.identify == ident


def test_staleness_goes_up_without_bytes_and_down_with_a_valid_sample() -> None:
    t = MemoryTransport()
    stream = GloveStream(t, stale_after=0.05, synchronised=True, poll_interval=0.005)
    events: list[bool] = []
    stream.add_stale_callback(events.append)
    stream.start()
    try:
        assert stream.is_stale()
        t.feed(sample_wire(1, 10_000))
        deadline = time.monotonic() + 1
        while events != [False] and time.monotonic() < deadline:
            time.sleep(0.002)
        assert events == [False]
        deadline = time.monotonic() + 1
        while events != [False, True] and time.monotonic() < deadline:
            time.sleep(0.002)
        assert events == [False, True]
        # a sample with the forearm invalid keeps the stream stale
        t.feed(sample_wire(2, 20_000, fore_valid=False))
        time.sleep(0.015)
        assert events == [False, True] and stream.is_stale()
        assert not stream.is_stale(sensor=0)
        t.feed(sample_wire(3, 30_000))
        deadline = time.monotonic() + 1
        while events != [False, True, False] and time.monotonic() < deadline:
            time.sleep(0.002)
        assert events == [False, True, False]
    finally:
        stream.close()


def test_failing_callback_does_not_stop_the_stream() -> None:
    def boom(s: GloveSample) -> None:
        raise RuntimeError("consumer bug")

    data = b"".join(sample_wire(i, i * 10_000) for i in range(5))
    stream = GloveStream(ReplayTransport(data), synchronised=True)
    stream.add_sample_callback(boom)
    it = stream.samples(timeout=2)
    stream.start()
    assert len(list(it)) == 5
    assert stream.callback_errors == 5
    stream.close()


def test_asyncio_interface() -> None:
    data = b"".join(sample_wire(i, i * 10_000) for i in range(30))

    async def main() -> list[int]:
        stream = GloveStream(ReplayTransport(data, bytes_per_second=20_000),
                             synchronised=True)
        seqs = []
        agen = stream.aiter_samples()
        first = asyncio.ensure_future(agen.__anext__())
        await asyncio.sleep(0)  # subscribed before the stream starts
        stream.start()
        seqs.append((await first).seq)
        async for s in agen:
            seqs.append(s.seq)
        stream.close()
        return seqs

    assert asyncio.run(main()) == list(range(30))


def test_iterator_timeout_is_a_timeout_error() -> None:
    stream = GloveStream(MemoryTransport())
    stream.start()
    try:
        with pytest.raises(TimeoutError):
            next(stream.samples(timeout=0.05))
    finally:
        stream.close()


def test_estimate_cache_is_the_fit() -> None:
    """The estimate kept while only the filling bin changes is the one a fresh fit of
    the same bins gives (a live read used to refit up to 60 bins per sample)."""
    import numpy as np

    rng = np.random.default_rng(5)
    dev = np.cumsum(rng.uniform(0.0, 0.03, 3000))
    host = dev + 0.2 + rng.exponential(0.005, 3000)
    a = ClockEstimator()
    for x, y in zip(dev.tolist(), host.tolist(), strict=True):
        a.add(x, y)
        got = a.estimate()
        a._cache = None
        assert got == a.estimate()


def _written_out_fit(bins: list[list[float]], min_bins: int) -> tuple[float, float, float, int]:
    """ClockEstimator.estimate's fit as it was first written (generators, each x - mx
    computed where used): the bits the recordings' session times were made with."""
    pts = bins[:-1] if len(bins) > 2 else bins
    n = len(pts)
    ref = pts[-1][1]
    if n < min_bins:
        best = min(pts, key=lambda p: p[2])
        return best[2], 0.0, best[1], n
    xs = [p[1] - ref for p in pts]
    ys = [p[2] for p in pts]
    mx = sum(xs) / n
    my = sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx \
        if sxx > 0 else 0.0
    return my - slope * mx, slope * 1e6, ref, n


def test_estimate_is_the_written_out_fit() -> None:
    """The fit keeps its bits (operations and order: sums left to right, ``** 2`` -
    pow, which rounds differently from x * x in about 1 value in 1000) on every bin
    count from one to a full window, with irregular device times and offsets (most
    samples open a bin: a refit each)."""
    import numpy as np

    rng = np.random.default_rng(11)
    n = 20_000
    dev = np.cumsum(rng.uniform(0.0, 0.8, n)) + 1e3 * rng.uniform()
    host = dev * (1 + 30e-6) + 0.7 + rng.exponential(0.004, n)
    a = ClockEstimator()
    fits = 0
    for x, y in zip(dev.tolist(), host.tolist(), strict=True):
        a.add(x, y)
        e = a.estimate()
        assert e is not None
        assert (e.offset_s, e.drift_ppm, e.ref_device_s, e.points) == _written_out_fit(
            [list(b) for b in a._bins], a.MIN_FIT_BINS)
        fits += e.points >= a.MIN_FIT_BINS
    assert fits > 10_000
