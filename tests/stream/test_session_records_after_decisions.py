"""A Session makes a call's decisions before it writes the call's records: the pipeline
and ``on_step`` (the robot link) run first, then the sink (a recording, the monitor, a
Foxglove view) gets every record, in the order it got them when each was written at once
- robot events recorded from ``on_step`` in their places among them - outside the
session's lock, so another input (the glove's bytes while a camera frame's records are
written) is decided meanwhile.  Encoding and writing a record is then no part of bytes
read -> decision (docs/reliability.md, "Latency")."""

from __future__ import annotations

import sys
import threading
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))
import rec_synth  # noqa: E402
from test_chunk_path import _stream  # noqa: E402
from test_hot_path import _same  # noqa: E402
from test_session_block import _ListSink  # noqa: E402

from ergoglove.pipeline import Pipeline, Step  # noqa: E402
from ergoglove.recording.session import Session  # noqa: E402


class _LoggedSink(_ListSink):
    """_ListSink's records, each also marked in the log shared with on_step."""

    def __init__(self, log: list[tuple[str, str]]) -> None:
        super().__init__()
        self.log = log

    def raw(self, *a: Any, **kw: Any) -> None:
        self.log.append(("sink", "raw"))
        super().raw(*a, **kw)

    def sample(self, *a: Any, **kw: Any) -> None:
        self.log.append(("sink", "sample"))
        super().sample(*a, **kw)

    def skeleton(self, *a: Any, **kw: Any) -> None:
        self.log.append(("sink", "skeleton"))
        super().skeleton(*a, **kw)

    def step(self, *a: Any, **kw: Any) -> None:
        self.log.append(("sink", "step"))
        super().step(*a, **kw)

    def robot(self, *a: Any, **kw: Any) -> None:
        self.log.append(("sink", "robot"))
        super().robot(*a, **kw)


def _run(seconds: float = 5.0) -> tuple[list[list[tuple[str, str]]], _LoggedSink, list[Any]]:
    """Live-sized reads (a sample or two) with the skeletons due between them; on_step
    is a robot told of each decision, which records the command and reports the move
    done from the callback.  Returns the log of every call (on_step and sink records),
    the sink and what on_step saw."""
    data, skeletons = _stream(seconds)
    cal, _ = rec_synth.calibration()
    log: list[tuple[str, str]] = []
    sink = _LoggedSink(log)
    seen: list[Any] = []

    def on_step(st: Step) -> None:
        log.append(("on_step", st.kind))
        seen.append((st.kind, st.t, st.frame.arm_score,
                     None if st.decision is None else st.decision.id))
        if st.decision is not None:
            s.robot_command(st.t, st.decision.id, command={"move": st.decision.id})
            s.robot_done(st.t, st.decision.id)

    s = Session(Pipeline(cal), sink, on_step=on_step, synchronised=True)
    calls: list[list[tuple[str, str]]] = []
    a = k = r = 0
    t = 0.0
    reads = (32, 64, 33)
    while a < len(data):
        chunk = data[a: a + reads[r % len(reads)]]
        a, r = a + len(chunk), r + 1
        t += 0.001 + len(chunk) / 32 * 0.01
        while k < len(skeletons) and skeletons[k][0] <= t:
            del log[:]
            s.skeleton(skeletons[k][1])
            calls.append(list(log))
            k += 1
        del log[:]
        s.raw(t + 0.002, chunk)
        calls.append(list(log))
    return calls, sink, seen


@pytest.fixture(scope="module")
def runs() -> dict[str, Any]:
    deferred = _run()
    mp = pytest.MonkeyPatch()
    # each record written at once, where it is made (the order before)
    mp.setattr(Session, "_record", lambda self, fn, *a, **kw: fn(*a, **kw))
    try:
        at_once = _run()
    finally:
        mp.undo()
    return {"deferred": deferred, "at_once": at_once}


def test_decisions_come_before_the_records(runs: dict[str, Any]) -> None:
    calls, _, seen = runs["deferred"]
    decided = [c for c in calls if ("on_step", "glove") in c]
    assert len(decided) > 200 and any(x[3] is not None for x in seen)
    for c in calls:  # every on_step of the call, then every record of the call
        kinds = [who for who, _ in c]
        assert kinds == sorted(kinds, key=lambda w: w != "on_step"), c
    # the check can fail: with each record written at once, a read's raw record comes
    # before its samples' steps reach on_step
    at_once_calls = runs["at_once"][0]
    assert any(c.index(("sink", "raw")) < c.index(("on_step", "glove"))
               for c in at_once_calls if ("on_step", "glove") in c)


def test_the_records_and_decisions_are_the_same(runs: dict[str, Any]) -> None:
    _, sink, seen = runs["deferred"]
    _, ref_sink, ref_seen = runs["at_once"]
    assert seen == ref_seen
    assert len(sink.out) == len(ref_sink.out) > 1000
    for x, y in zip(sink.out, ref_sink.out, strict=True):  # the same records in order
        assert _same(x, y), (x, y)
    robot = [i for i, x in enumerate(sink.out) if x[0] == "robot"]
    assert len(robot) >= 2
    # a command recorded from on_step lands right behind the step of its decision
    i = robot[0]
    assert sink.out[i - 1][0] == "step" and sink.out[i][2] == "command"


class _Idle:
    """A live skeleton source whose frames the test delivers itself (LiveRecorder's
    _on_frame, on the test's camera thread)."""

    live = True
    ended = False

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def recv(self, timeout: float) -> None:
        threading.Event().wait(timeout)


def test_an_input_is_decided_while_another_calls_records_are_written() -> None:
    """LiveRecorder running: the camera's thread writing its frame's records (a sink
    that takes its time), the glove's bytes on the read thread are decided meanwhile
    (neither the session's lock nor LiveRecorder's is held for the records), and the
    records still reach the sink in call order."""
    from ergoglove.recording.recorder import LiveRecorder
    from ergoglove.transport import HandedTransport

    data, skeletons = _stream(2.0)
    cal, _ = rec_synth.calibration()
    log: list[tuple[str, str]] = []
    in_write, release = threading.Event(), threading.Event()

    class Slow(_LoggedSink):
        def skeleton(self, *a: Any, **kw: Any) -> None:
            if not in_write.is_set():
                in_write.set()
                assert release.wait(10)
            super().skeleton(*a, **kw)

    sink = Slow(log)
    decided: list[float] = []
    s = Session(Pipeline(cal), sink, on_step=lambda st: decided.append(st.t),
                synchronised=True)
    tr = HandedTransport()
    rec = LiveRecorder(s, tr, skeletons=_Idle())
    run = threading.Thread(target=rec.run)
    run.start()
    try:
        for _ in range(500):  # until the recorder takes the read thread's bytes
            if tr.handler is not None:
                break
            threading.Event().wait(0.01)
        assert tr.handler is not None
        cut = data.find(b"\x00", 3000) + 1
        tr.hand(data[:cut])  # the glove's first samples
        cam = threading.Thread(target=rec._on_frame, args=(skeletons[-1][1],))
        cam.start()
        assert in_write.wait(10)  # the camera's thread is writing its frame's records
        k = len(decided)
        glove = threading.Thread(target=tr.hand, args=(data[cut: cut + 640],))
        glove.start()
        glove.join(5)
        # decided meanwhile: with the records written under either lock it would wait
        assert len(decided) > k and not glove.is_alive()
    finally:
        release.set()
        rec.stop()
        run.join(10)
    assert not s.records_later  # as it was before the recorder ran
    kinds = [x[0] for x in sink.out]
    i = kinds.index("skeleton")
    assert kinds[i + 1] == "step" and "raw" in kinds[i + 2:] and "raw" in kinds[:i]
