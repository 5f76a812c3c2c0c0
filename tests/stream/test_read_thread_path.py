"""GloveStream's work per chunk on the transport's read thread, kept to what the decision
needs: the callbacks taken without a lock or a copy (replaced whole when one is added or
removed), and staleness checked there only while the stream is not known fresh - the
end of a silence is still reported by the read thread at the first sample, turning
stale (the passing of time) by the stream's own thread."""

from __future__ import annotations

import threading
import time

from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message
from ergoglove.stream import GloveSample, GloveStream
from ergoglove.transport import HandedTransport

OK = SampleSensor((16384, 0, 0, 0), 0xFF, Flag.VALID)
OFF = SampleSensor((16384, 0, 0, 0), 0xFF, 0)  # not VALID


def frame(i: int, forearm: SampleSensor = OK) -> bytes:
    return encode_message(Sample(i, i * 10_000, (OK, forearm)))


def test_fresh_again_is_reported_on_the_read_thread() -> None:
    tr = HandedTransport()
    # the stream's own thread never ticks during the test: what is seen, the read thread saw
    st = GloveStream(tr, synchronised=True, stale_after=0.1, poll_interval=60.0)
    seen: list[tuple[bool, int]] = []
    st.add_stale_callback(lambda v: seen.append((v, threading.get_ident())))
    st.start()
    try:
        me = threading.get_ident()
        tr.hand(frame(0))
        assert seen == [(False, me)]  # the first state, from the read thread
        tr.hand(frame(1))
        tr.hand(frame(2))
        assert seen == [(False, me)]
        st._check_stale(time.monotonic() + 1.0)  # the watch thread's tick, 1 s on
        assert seen[-1][0] is True
        tr.hand(frame(3))  # the silence ends: reported by this sample's thread, at once
        assert seen[-1] == (False, me) and len(seen) == 3
    finally:
        st.close()


def test_invalid_samples_on_a_fresh_stream_still_turn_it_stale() -> None:
    """Bytes keep coming but no valid sample: the read thread skips the check (the
    stream was fresh), the stream's own thread reports the fault."""
    tr = HandedTransport()
    st = GloveStream(tr, synchronised=True, stale_after=0.05, poll_interval=0.01)
    seen: list[tuple[bool, str]] = []
    became = threading.Event()

    def on_stale(v: bool) -> None:
        seen.append((v, threading.current_thread().name))
        if v:
            became.set()

    st.add_stale_callback(on_stale)
    st.start()
    try:
        tr.hand(frame(0))
        assert seen == [(False, threading.current_thread().name)]
        i = 1
        while not became.is_set() and i < 300:  # at most 3 s of a sensor gone
            tr.hand(frame(i, forearm=OFF))
            i += 1
            became.wait(0.01)
        assert became.is_set(), "invalid samples never turned the stream stale"
        assert seen[-1] == (True, "glove-stream")
    finally:
        st.close()


def test_callbacks_added_and_removed_on_the_read_thread() -> None:
    """Added from a callback: called from the next sample on; removed (by its remover,
    from a callback or another thread): not called again; the others as before."""
    tr = HandedTransport()
    st = GloveStream(tr, synchronised=True)
    a: list[int] = []
    b: list[int] = []
    m: list[int] = []
    removers: dict[str, object] = {}

    def on_a(s: GloveSample) -> None:
        a.append(s.index)
        if s.index == 2:
            removers["b"] = st.add_sample_callback(lambda x: b.append(x.index))
        if s.index == 5:
            removers["b"]()  # type: ignore[operator]

    st.add_sample_callback(on_a)
    remove_m = st.add_message_callback(lambda msg, t: m.append(msg.seq))  # type: ignore[union-attr]
    it = st.samples(timeout=1.0)
    st.start()
    try:
        for i in range(8):
            tr.hand(frame(i))
            if i == 6:
                remove_m()
        assert a == list(range(8))
        assert b == [3, 4, 5]  # added at 2 (after it), removed within 5
        assert m == list(range(7))
        assert [next(it).index for _ in range(8)] == list(range(8))
        assert st._sample_cbs == (on_a,) and st._message_cbs == ()
    finally:
        st.close()


def test_a_chunk_delivered_as_the_stream_closes_is_not_decoded() -> None:
    """The read thread may hand a chunk while close() runs on another thread (the
    transport's handler is still set): once close() began, nothing is decoded or called
    back - the flag it sets first, read per chunk."""
    tr = HandedTransport()
    st = GloveStream(tr, synchronised=True)
    got: list[int] = []
    st.add_sample_callback(lambda s: got.append(s.seq))
    st.start()
    tr.hand(frame(0))
    assert got == [0]
    st.close()
    st._on_bytes(time.monotonic(), frame(1))  # what the read thread's late delivery runs
    assert got == [0] and st.tracker.received == 1
