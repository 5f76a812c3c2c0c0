"""Property tests for the host CAN decoder: any frames at all never raise, every frame is
counted exactly once, and a sample's frames are recovered among arbitrary other traffic."""

from __future__ import annotations

import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from ergoglove.canbus import CanDecoder
from ergoglove.protocol import Sample

NODE = 9
frames = st.tuples(st.integers(0, 0x7FF), st.binary(max_size=8))


@settings(max_examples=400, deadline=None)
@given(st.lists(frames, max_size=200))
def test_arbitrary_frames_never_raise_and_are_all_counted(fr: list[tuple[int, bytes]]) -> None:
    dec = CanDecoder(NODE)
    for arb, data in fr:
        dec.feed(arb, data)
    dec.flush()
    c = dec.counters
    assert c.frames + c.malformed + c.foreign == len(fr)


def sample(seq: int) -> list[tuple[int, bytes]]:
    return [((3 << 7) | NODE, struct.pack("<3hBB", 10, 20, 30, seq & 0xFF, 1)),
            ((4 << 7) | NODE, struct.pack("<3hBB", -10, 0, 5, seq & 0xFF, 1)),
            ((5 << 7) | NODE, struct.pack("<HIBB", seq, seq * 10_000, 0xFF, 0xFF))]


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 65535), st.lists(st.tuples(st.integers(0, 0x7FF), st.binary(max_size=8)),
                                       max_size=30))
def test_other_nodes_traffic_does_not_disturb_a_sample(seq: int,
                                                       noise: list[tuple[int, bytes]]) -> None:
    dec = CanDecoder(NODE)
    others = [(a, d) for a, d in noise if a & 0x7F != NODE]
    out = []
    fr = sample(seq)
    # interleave: other devices' frames may come between the glove's frames
    for k, f in enumerate(fr):
        for a, d in others[k::3]:
            out += dec.feed(a, d)
        out += dec.feed(*f)
    out += dec.flush()
    samples = [m for m in out if isinstance(m, Sample)]
    assert len(samples) == 1
    assert samples[0].seq == seq and samples[0].hand.quat[1:] == (10, 20, 30)
    assert dec.counters.foreign == len(others)
