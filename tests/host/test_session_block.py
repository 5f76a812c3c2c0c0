"""A Session takes the block path (GloveDecoder.feed_block, Pipeline.prepare_block,
push_block; Steps and GloveSamples built on demand) for reads of a backlog's size and
the per-sample path for small reads, and its outputs are the same either way: every
record its sink gets (samples, steps, robot events, in order), the steps ``on_step``
sees and ``raw`` returns, its counters, the pipeline's and the decoder's state, and a
recording written through the real writer.  The stream is test_chunk_path's (RULA's
wrist bands crossed, seq and t_us wraps, gaps, corrupted bytes, sensors not VALID,
refused quaternions) with IDENTIFYs inside reads (the second one a device restart),
decisions completed by the session's simulated robot while later samples arrive."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402
from test_chunk_path import T0, _stream  # noqa: E402
from test_hot_path import _fields, _same  # noqa: E402

from ergoglove.pipeline import Pipeline, Step  # noqa: E402
from ergoglove.protocol import Identify, SensorInfo, encode_message  # noqa: E402
from ergoglove.recording import session as session_mod  # noqa: E402
from ergoglove.recording.reader import open_recording  # noqa: E402
from ergoglove.recording.session import Session  # noqa: E402
from ergoglove.recording.writer import RecordingWriter  # noqa: E402

_IDENT = encode_message(Identify((0, 1, 0), 1, 100, 0, (SensorInfo(0xA0, 1, 1),) * 2, "x"))  # type: ignore[arg-type]


class _ListSink:
    """Every record a Session writes, as comparable values, in order."""

    def __init__(self) -> None:
        self.out: list[object] = []

    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        self.out.append(("raw", t, len(data), event))

    def sample(self, s: Any, t: float | None) -> None:
        self.out.append(("sample", repr(s), t))

    def skeleton(self, sk: Any, source_time: float | None = None) -> None:
        self.out.append(("skeleton", float(sk.timestamp), source_time))

    def step(self, step: Step) -> None:
        self.out.append(("step", _fields(step)))

    def robot(self, t: float, kind: str, decision_id: int | None, **kw: Any) -> None:
        self.out.append(("robot", t, kind, decision_id, repr(sorted(kw.items()))))


@pytest.fixture(scope="module")
def stream() -> tuple[bytes, list[tuple[float, Any]]]:
    data, skeletons = _stream(8.0)
    # an IDENTIFY at the start (the glove announcing itself) and one a third of the way
    # in, inside a read (the device restarted: the tracker and the glove clock reset)
    cut = data.find(b"\x00", len(data) // 3) + 1
    return _IDENT + data[:cut] + _IDENT + data[cut:], skeletons


def _run(data: bytes, skeletons: list[tuple[float, Any]], reads: list[int], block: bool,
         sink: Any = None, arm: Any = None) -> tuple[list[object], int]:
    """The stream in reads of the given sizes (cycled), each at the session time of the
    device time it ends at + 2 ms, the skeletons due before it between the reads.
    Returns every output and how many samples push_block did not push one by one."""
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal, arm=arm)
    sink = sink if sink is not None else _ListSink()
    seen: list[object] = []

    moving: list[Any] = []  # [decision, glove steps since]

    def on_step(st: Step) -> None:
        """A robot that learns of a decision from its step (as robot.live and the
        loop do) and reports it done at the 5th glove step after it, from the callback
        (between two samples of a read); the decisions from id 3 on are completed by
        the session (robot_done_after) at a read 1 s later."""
        seen.append(("on_step", _fields(st)))
        if st.decision is not None and st.decision.id < 3:
            moving[:] = [st.decision, 0]
        elif moving and st.kind == "glove":
            moving[1] += 1
            if moving[1] == 5:
                with contextlib.suppress(ValueError):  # timed out already: recorded only
                    s.robot_done(st.t, moving[0].id)
                moving.clear()

    s = Session(pipe, sink, on_step=on_step, robot_done_after=1.0, synchronised=True)
    if not block:
        s.block_min_bytes = 1 << 62
    skipped = 0
    push_block = pipe.push_block

    def counted(*a: Any, **kw: Any) -> Any:
        nonlocal skipped
        res = push_block(*a, **kw)
        skipped += res.end - res.start - res.pushed
        return res

    pipe.push_block = counted  # type: ignore[method-assign]
    out: list[object] = []
    a = k = r = 0
    t = 0.0
    while a < len(data):
        chunk = data[a: a + reads[r % len(reads)]]
        a += len(chunk)
        r += 1
        t += 0.001 + len(chunk) / 32 * 0.01  # the device time the read ends at, about
        while k < len(skeletons) and skeletons[k][0] <= t:
            s.skeleton(skeletons[k][1])
            k += 1
        out.append([_fields(st) for st in s.raw(t + 0.002, chunk)])
    c, pc, d = s.counters, pipe.counters, s.decoder
    tr = d.tracker
    out.append((repr(c), repr(pc), d.counters, tr.stats(), tr.rate(0), tr.rate(1),
                tr.clock_estimate(), repr(tr.last), d.bytes, repr(d.identify), s.last_t,
                pipe.assistant.status, repr(pipe.executing), _fields(pipe.last_step)))
    if isinstance(sink, _ListSink):
        out.extend(sink.out)
    out.extend(seen)
    assert T0  # the stream's wraps (test_chunk_path) are in it
    return out, skipped


# a backlog in 4 KiB reads; 64 KiB; live reads of a sample or two with a backlog among
# them; reads that do not end on a frame (every size on either side of the threshold)
READS = [[4096], [65536], [32, 64, 33, 8192, 40, 31], [2047, 2048, 5000, 1, 3001]]


@pytest.mark.parametrize("reads", READS, ids=["4k", "64k", "live+backlog", "odd"])
def test_session_block_path_equals_per_sample(stream: Any, reads: list[int]) -> None:
    data, skeletons = stream
    got, skipped = _run(data, skeletons, reads, block=True)
    ref, none = _run(data, skeletons, reads, block=False)
    assert none == 0 and skipped > 200  # the block path ran, and left samples out
    assert len(got) == len(ref) > 2000
    for i, (x, y) in enumerate(zip(got, ref, strict=True)):
        assert _same(x, y), (reads, i, x, y)
    kinds = [x[0] for x in ref if isinstance(x, tuple) and isinstance(x[0], str)]
    assert kinds.count("sample") > 600
    robot = [x for x in ref if isinstance(x, tuple) and x[0] == "robot"]
    told = [x for x in robot if "('simulated', False)" in x[4]]  # by on_step
    assert len(told) >= 1


def test_session_block_path_both_arms(stream: Any) -> None:
    data, skeletons = stream
    got, skipped = _run(data, skeletons, [4096], block=True, arm="both")
    ref, _ = _run(data, skeletons, [4096], block=False, arm="both")
    assert skipped > 200 and len(got) == len(ref)
    assert all(_same(x, y) for x, y in zip(got, ref, strict=True))


def test_small_reads_take_the_per_sample_path(stream: Any,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A live read of a sample or two never reaches the block path (its latency is the
    per-sample path's); a read of CHUNK_MIN_SAMPLES frames does."""
    data, skeletons = stream
    calls = {"n": 0}
    feed_block = session_mod.GloveDecoder.feed_block

    def counted(self: Any, *a: Any) -> Any:
        calls["n"] += 1
        return feed_block(self, *a)

    monkeypatch.setattr(session_mod.GloveDecoder, "feed_block", counted)
    _run(data[:8000], skeletons, [32, 64, 2047], block=True)
    assert calls["n"] == 0
    _run(data[:8000], skeletons, [2048], block=True)
    assert calls["n"] == 8000 // 2048  # the last 1856 bytes: per sample


def test_recording_is_the_same_either_way(stream: Any, tmp_path: Path) -> None:
    data, skeletons = stream
    recs = []
    for block in (True, False):
        p = tmp_path / f"{block}.mcap"
        w = RecordingWriter(p, rec_synth.session_info(), fsync=False, foxglove=False)
        _run(data[:12000], skeletons, [4096], block=block, sink=w)
        w.close()
        recs.append([(m.topic, m.log_time, m.data) for m in open_recording(p).messages()
                     if m.topic != "/session_end"])
    assert len(recs[0]) == len(recs[1]) > 600
    assert recs[0] == recs[1]


def test_frozen_replace_is_dataclasses_replace(stream: Any) -> None:
    """The Steps on demand copy frames with scalar.frozen_replace: the same object as
    dataclasses.replace builds, and the same refusal of a field that does not exist."""
    import dataclasses

    from ergoglove.ergonomics.scalar import frozen_replace

    data, skeletons = stream
    cal, _ = rec_synth.calibration()
    pipe = Pipeline(cal, arm="both")
    st = next(x for x in (pipe.push_skeleton(sk) for _, sk in skeletons) if x is not None)
    for obj, kw in ((st, {"status": "x"}), (st.frame, {"t": 1.5, "glove_time": 1.5}),
                    (st.both, {"t": 2.0, "right": st.frame})):
        assert repr(frozen_replace(obj, **kw)) == repr(dataclasses.replace(obj, **kw))
        assert repr(obj) != repr(frozen_replace(obj, **kw))
    with pytest.raises(TypeError, match="no fields"):
        frozen_replace(st, nope=1)
