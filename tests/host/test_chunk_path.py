"""The read-chunk path (Pipeline.prepare_samples + push_sample(s, prepared, i), which a
Session takes for every read) gives exactly the outputs of pushing the same samples one
by one, for reads of 1 byte to 64 KiB: the same wire bytes, the same skeletons at the
same places, every step compared field by field, NaN and all.  The stream crosses every
RULA wrist band, has camera dropouts, glove pauses (stale glove, seq gaps), seq and t_us
wraps, corrupted bytes, samples with a sensor not VALID and quaternions the scorer
refuses."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402
from test_hot_path import _fields, _same, _session  # noqa: E402

from ergoglove import pipeline as pipeline_mod  # noqa: E402
from ergoglove.ergonomics import scalar as sc  # noqa: E402
from ergoglove.ergonomics.scoring import Problem  # noqa: E402
from ergoglove.pipeline import Pipeline, Step  # noqa: E402
from ergoglove.protocol import Sample, SampleSensor, encode_message  # noqa: E402
from ergoglove.protocol.receiver import Receiver  # noqa: E402
from ergoglove.recording.session import Session  # noqa: E402
from ergoglove.stream.tracker import SampleTracker  # noqa: E402

SEQ0 = 65_000  # seq wraps after 536 samples
T0 = (1 << 32) - 6_000_000  # t_us wraps after 6 s


def _stream(seconds: float = 12.0) -> tuple[bytes, list[tuple[float, Any]]]:
    """The hot-path test's session as one wire byte string (re-stamped so that seq and
    t_us wrap; every 97th sample with the forearm not VALID, every 89th with a hand
    quaternion off unit; 40 bytes corrupted; the glove's first 0.5 s left out) and its
    skeletons (t, Skeleton)."""
    rx = Receiver(synchronised=True)
    wire: list[bytes] = []
    skeletons: list[tuple[float, Any]] = []
    for kind, t, x in _session(seconds):
        if kind == "skeleton":
            skeletons.append((t, x))
            continue
        for m in rx.feed(x):
            assert isinstance(m, Sample)
            i = m.t_us // 10_000
            if i < 50:
                continue  # the camera starts first: frames with no glove yet
            h, f = m.sensors
            if i % 89 == 5:
                h = SampleSensor((16384, 16384, 0, 0), h.calib_stat, h.flags)
            if i % 97 == 3:
                f = SampleSensor(f.quat, f.calib_stat, 0)
            wire.append(encode_message(Sample((i + SEQ0) & 0xFFFF,
                                              (m.t_us + T0) & 0xFFFFFFFF, (h, f))))
    data = bytearray(b"".join(wire))
    rng = np.random.default_rng(11)
    for k in rng.choice(len(data), size=40, replace=False):
        data[k] ^= 0xA5
    return bytes(data), skeletons


def _run(data: bytes, skeletons: list[tuple[float, Any]], chunk: int, prepared: bool,
         arm: Any = None) -> tuple[list[object], int]:
    """Reads of ``chunk`` bytes (each stamped with the device time its last sample was
    taken + 2 ms); the skeletons due before a sample pushed just before it, inside the
    read as outside; every decision completed at once (so the assistant keeps deciding).
    Returns every output (steps, session times, counters, rejections) and how many
    reads were prepared."""
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal, arm=arm)
    rx, tr = Receiver(synchronised=True), SampleTracker()
    out: list[object] = []
    k = n_prepared = 0

    def emit(step: Step | None) -> None:
        out.append(_fields(step))
        if step is not None and step.decision is not None:
            pipe.robot_done(step.decision.id)

    t_read = 0.0
    for a in range(0, len(data), chunk):
        msgs = [m for m in rx.feed(data[a: a + chunk]) if isinstance(m, Sample)]
        if msgs:  # device time since the stream began (the wraps undone)
            t_read = max(t_read, ((msgs[-1].t_us - T0) % (1 << 32)) * 1e-6 + 0.002)
        samples = [tr.add(m, t_read) for m in msgs]
        prep = pipe.prepare_samples(samples) if prepared else None
        n_prepared += prep is not None
        for i, g in enumerate(samples):
            while k < len(skeletons) and skeletons[k][0] <= ((g.t_us - T0) * 1e-6 + 0.002):
                emit(pipe.push_skeleton(skeletons[k][1]))
                k += 1
            ts, step = pipe.push_sample(g, prep, i)
            out.append(ts)
            emit(step)
    c = pipe.counters
    out.append((c.glove, c.skeleton, c.invalid_glove, c.rejected, c.decisions,
                c.last_rejection, rx.counters.as_dict(), tr.stats()))
    return out, n_prepared


@pytest.fixture(scope="module")
def stream() -> tuple[bytes, list[tuple[float, Any]], list[object]]:
    data, skeletons = _stream()
    return data, skeletons, _run(data, skeletons, 32, prepared=False)[0]


@pytest.mark.parametrize("chunk", [1, 33, 200, 1024, 4096, 65536])
def test_chunk_path_equals_sample_by_sample(stream: Any, chunk: int,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    # every read of 2 samples or more prepared (the default waits for 64): the equality
    # must hold whatever the threshold
    monkeypatch.setattr(pipeline_mod, "CHUNK_MIN_SAMPLES", 2)
    data, skeletons, ref = stream
    one, _ = _run(data, skeletons, chunk, prepared=False)
    got, n_prepared = _run(data, skeletons, chunk, prepared=True)
    if chunk >= 64:  # reads of 2 samples or more: most are prepared
        assert n_prepared > len(data) // chunk // 2
    assert len(got) == len(one) > 1500
    for i, (a, b) in enumerate(zip(got, one, strict=True)):
        assert _same(a, b), (chunk, i, a, b)
    # the same samples scored, whatever the read size (only the reads' host times differ)
    assert got[-1][:4] == ref[-1][:4]  # type: ignore[index]
    counters = got[-1]
    assert counters[2] > 5 and counters[3] > 5 and "unit quaternion" in counters[5]  # type: ignore[index]
    if chunk <= 1024:  # longer reads stamp their samples late: the skeletons look stale
        assert counters[4] > 3  # decisions  # type: ignore[index]
    st = counters[7]  # type: ignore[index]
    assert st.gaps > 0 and st.restarts == 0


def test_chunk_path_equals_sample_by_sample_both_arms(stream: Any) -> None:
    """Both arms scored (``--arm both``): the glove arm's frames come from the prepared
    rows, the other arm's from its camera data, the same either way."""
    data, skeletons, _ = stream
    one, _ = _run(data, skeletons, 4096, prepared=False, arm="both")
    got, n_prepared = _run(data, skeletons, 4096, prepared=True, arm="both")
    assert n_prepared >= len(data) // 4096 and len(got) == len(one) > 1500
    for i, (a, b) in enumerate(zip(got, one, strict=True)):
        assert _same(a, b), (i, a, b)


def test_the_stream_exercises_what_it_claims(stream: Any) -> None:
    data, skeletons, ref = stream
    frames = [f for f in ref if isinstance(f, tuple) and len(f) == 14]
    problems = {f[7] for f in frames}
    assert len({(f[6].wrist, f[6].wrist_twist) for f in frames}) > 5
    assert any(p & Problem.GLOVE_STALE for p in problems)
    assert any(p & Problem.NO_GLOVE for p in problems)
    assert any(p & Problem.SKELETON_STALE for p in problems)
    assert ref[-1][6]["crc_errors"] > 5  # type: ignore[index]


def test_prepared_rows_equal_push_glove_bit_for_bit() -> None:
    """prepare_gloves runs push_glove's own functions on columns: every row is what
    push_glove computes, refused rows (NaN, off unit, zero) included."""
    cal, _ = rec_synth.calibration()
    rng = np.random.default_rng(3)
    q = rng.normal(size=(3000, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q[::50, 0] *= 1.01
    q[7, 1, 2] = np.nan
    q[9, 0] = 0.0
    q[11, 1, 0] = np.inf
    a, b = Pipeline(cal).scorer, Pipeline(cal).scorer
    rows = a.prepare_gloves(q[:, 0], q[:, 1])
    for i, row in enumerate(rows):
        t = 1.0 + i * 0.01
        try:
            want: object = _fields(Step("glove", b.push_glove(t, tuple(q[i, 0].tolist()),
                                                             tuple(q[i, 1].tolist())), None, ""))
        except ValueError as e:
            want = str(e)
            b._glove_t = t  # the refused sample still moved on nothing but the clock check
        try:
            got: object = _fields(Step("glove", a.push_glove_prepared(
                t, row, tuple(q[i, 0].tolist()), tuple(q[i, 1].tolist())), None, ""))
        except ValueError as e:
            got = str(e)
            a._glove_t = t
        assert _same(got, want), (i, got, want)
        assert (row is None) == isinstance(want, str)
    with pytest.raises(ValueError, match="expected"):
        a.prepare_gloves(q[:, 0], q[:5, 1])


def test_wrist_and_unit_kernels_on_columns_equal_floats() -> None:
    cal, _ = rec_synth.calibration()
    sw = sc.ScalarWrist(cal.wrist_model())
    rng = np.random.default_rng(4)
    q = rng.normal(size=(5000, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q *= 1.0 + rng.choice([0.0, 1e-9, 1e-3, 0.2], size=(5000, 2, 1))  # some off unit
    q[::301, 0, 1] = np.nan
    q[::401, 1] = 1e200  # finite, its squares overflow
    q[::503, 0, 2] = -np.inf
    with np.errstate(all="ignore"):  # the refused rows' NaN and inf (the caller's)
        uh, ok_h = sc.unit_rows(q[:, 0])
        uf, ok_f = sc.unit_rows(q[:, 1])
        fl, de, tw = sw.angles_many(uh, uf)
    n_ok = 0
    for i in range(len(q)):
        for u, ok, qi in ((uh, ok_h, q[i, 0]), (uf, ok_f, q[i, 1])):
            try:
                want = sc.unit_quaternion(tuple(qi.tolist()), "q")
            except ValueError:
                want = None
            assert (want is not None) == bool(ok[i])
            if want is not None:
                assert tuple(u[i].tolist()) == want
        if ok_h[i] and ok_f[i]:
            n_ok += 1
            got = (float(fl[i]), float(de[i]), float(tw[i]))
            assert got == sw.angles(tuple(uh[i].tolist()), tuple(uf[i].tolist()))
    assert 0 < n_ok < len(q)
    # the clip's edge (|r21| past 1 by rounding) and NaN take the same branch both ways
    for v in (1.0, 1.0 + 1e-16, 1.0000001, -1.0000001, float("nan"), 0.3, -1.0,
              np.nextafter(-1.0, -2.0), float("inf"), float("-inf"), -0.0):
        assert sc._clip_unit_array(np.array([v])).tolist() == [sc._clip_unit(v)]


@pytest.mark.parametrize("arm", ["right", "left"])
def test_angles_many_equals_angles_on_either_arm(arm: str) -> None:
    """ScalarWrist.angles_many against angles, row by row, on both arms (the arm's sign
    on deviation and twist: no multiplication by it for the right arm, a negation's
    bits for the left)."""
    import dataclasses

    cal, _ = rec_synth.calibration()
    sw = sc.ScalarWrist(dataclasses.replace(cal.wrist_model(), arm=arm))
    rng = np.random.default_rng(5)
    q = rng.normal(size=(2000, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    fl, de, tw = sw.angles_many(q[:, 0], q[:, 1])
    got = list(zip(fl.tolist(), de.tolist(), tw.tolist(), strict=True))
    assert got == [sw.angles(tuple(h), tuple(f)) for h, f in q.tolist()]


def test_session_reads_take_the_chunk_path_with_the_same_outputs(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Session.raw's per-sample branch, reads of 4 KiB (128 samples: the default
    threshold takes the chunk path) against one by one (the chunk path switched off),
    steps and counters equal, with a callback that completes each decision as it is
    emitted."""
    data, skeletons = _stream(8.0)
    cal, _ = rec_synth.calibration()

    def run() -> tuple[list[object], int]:
        sess = Session(Pipeline(cal), synchronised=True)
        sess.block_min_bytes = 1 << 62  # not the block path (test_session_block.py)
        out: list[object] = []
        calls = {"n": 0}
        real = sess.pipeline.push_sample

        def on_step(step: Step) -> None:
            out.append(_fields(step))
            if step.decision is not None:
                sess.pipeline.robot_done(step.decision.id)

        def counted(s: Any, prepared: Any = None, i: int = 0) -> Any:
            calls["n"] += prepared is not None
            return real(s, prepared, i)

        sess.on_step = on_step
        sess.pipeline.push_sample = counted  # type: ignore[method-assign]
        k = 0
        for a in range(0, len(data), 4096):
            while k < len(skeletons) and skeletons[k][0] <= a / len(data) * 8.0:
                sess.skeleton(skeletons[k][1])
                k += 1
            sess.raw(a / len(data) * 8.0 + 0.002, data[a: a + 4096])
        out.append((sess.counters, sess.pipeline.counters))
        return out, calls["n"]

    chunked, n_prepared = run()
    monkeypatch.setattr(pipeline_mod, "CHUNK_MIN_SAMPLES", 10 ** 9)
    one, n_none = run()
    assert n_prepared > 500 and n_none == 0
    assert len(chunked) == len(one) > 500
    for i, (a, b) in enumerate(zip(chunked, one, strict=True)):
        assert _same(a, b), (i, a, b)
    assert sum(1 for f in chunked if isinstance(f, tuple) and f[-1] is not None) > 1


def test_the_throughput_bench_chain_keeps_deciding(monkeypatch: pytest.MonkeyPatch) -> None:
    """bench_decoder's chain completes every decision, a camera frame's too, so the
    assistant keeps working (not the 'executing' early return) in all three of its paths
    (read chunks, one by one, the block path)."""
    root = Path(__file__).resolve().parents[2]
    monkeypatch.syspath_prepend(str(root / "bench"))
    import bench_decoder

    done: list[int] = []
    real = Pipeline.robot_done
    monkeypatch.setattr(Pipeline, "robot_done",
                        lambda self, i: (done.append(i), real(self, i))[1])
    cs, setup = bench_decoder.chain_inputs(500, 4096)
    counts = []
    for chunked in (True, False):
        done.clear()
        assert bench_decoder.decode_to_decision(cs, setup, chunked=chunked) == 500
        counts.append(len(done))
    done.clear()  # the block path's chain too (decode_to_decision_block)
    assert bench_decoder.decode_to_decision_block(cs, setup) == 500
    counts.append(len(done))
    assert counts[0] == counts[1] == counts[2] >= 3  # one a transient (1 s) or so over 5 s
