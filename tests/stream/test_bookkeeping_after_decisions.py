"""The tracker's bookkeeping of a sample (rates, validity, the clock fit:
SampleTracker.account) runs after the stream's sample callbacks, so a decision does not
wait for it (issue 18's host-added latency) - and leaves the tracker as SampleTracker.add
does, sample by sample."""

from __future__ import annotations

import sys
from pathlib import Path

from ergoglove.protocol import Flag, Receiver, Sample, SampleSensor, encode_message
from ergoglove.stream import GloveStream, SampleTracker
from ergoglove.transport import HandedTransport

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_read_thread_path import OFF, OK  # noqa: E402 - the read thread's own sensors

RESET_SEEN = SampleSensor((16384, 0, 0, 0), 0xFF, Flag.VALID | Flag.RESET_SEEN)


def _frames() -> list[bytes]:
    """Valid and invalid sensors, a reset flag, a gap, a duplicate and a restart."""
    seqs = [*range(0, 40), 45, 45, *range(46, 60), *range(0, 30)]
    out, t = [], 0
    for k, seq in enumerate(seqs):
        t = t + 10_000 if seq else 5_000  # the restart: seq and t_us start over
        fore = OFF if 20 <= k < 30 else RESET_SEEN if k == 50 else OK
        out.append(encode_message(Sample(seq, t, (OK, fore))))
    return out


def _state(tr: SampleTracker) -> tuple[object, ...]:
    """What account() keeps: validity and reset counts, last valid receive times, the
    rate deques, the clock fit."""
    est, st = tr.clock.estimate(), tr.stats()
    return (st.valid, st.resets_seen, tuple(tr.last_valid_host),
            [list(d) for d in tr._valid_times],
            None if est is None else (est.offset_s, est.drift_ppm, est.points))


def test_callbacks_see_the_sample_before_its_bookkeeping_and_the_end_is_adds() -> None:
    tr = HandedTransport()
    st = GloveStream(tr, synchronised=True, poll_interval=60.0)
    seen: list[tuple[int, float, tuple[object, ...]]] = []
    st.add_sample_callback(lambda s: seen.append((s.seq, s.host_time, _state(st.tracker))))
    frames = _frames()
    st.start()
    try:
        for i, f in enumerate(frames):
            tr.hand(f, 100.0 + 0.01 * i)
    finally:
        st.close()
    assert len(seen) == len(frames)
    ref, rx = SampleTracker(), Receiver(synchronised=True)  # the same, at the same times
    msgs = [m for f in frames for m in rx.feed(f)]
    for (seq, host, got), msg in zip(seen, msgs, strict=True):
        assert isinstance(msg, Sample) and msg.seq == seq
        if seq:  # not where take() found a (re)start, which clears the fit and rates
            assert got == _state(ref), seq  # in each callback: the samples before it
        ref.add(msg, host)
    assert _state(st.tracker) == _state(ref)  # and after the last, add's
    assert st.tracker.stats() == ref.stats()
    assert ref.stats().valid[1] < ref.stats().valid[0] and ref.stats().resets_seen[1] == 1
