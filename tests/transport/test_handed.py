"""HandedTransport: bytes handed in by the caller's thread reach the data handler on that
thread, or read() when no handler is set; nothing is taken while closed."""

from __future__ import annotations

import threading

import pytest

from ergoglove.protocol import Flag, Sample, SampleSensor, encode_message
from ergoglove.stream import GloveSample, GloveStream
from ergoglove.transport import HandedTransport, NotConnectedError

OK = SampleSensor((16384, 0, 0, 0), 0xFF, Flag.VALID)


def test_without_a_handler_bytes_are_buffered_for_read_in_order_with_their_time() -> None:
    tr = HandedTransport()
    tr.open()
    tr.hand(b"ab", rx_time=5.0)
    tr.hand(b"cd", rx_time=6.0)
    assert tr.read(0) == b"abcd"
    assert tr.last_rx_time == 5.0  # the oldest bytes' arrival
    assert tr.read(0.01) == b""


def test_with_a_handler_bytes_are_handled_on_the_handing_thread() -> None:
    tr = HandedTransport()
    seen: list[tuple[float, bytes, str]] = []
    assert tr.set_data_handler(lambda t, d: seen.append((t, d, threading.current_thread().name)))
    tr.open()
    tr.hand(b"xy", rx_time=1.5)
    assert seen == [(1.5, b"xy", threading.current_thread().name)]
    assert tr.read(0) == b""  # nothing buffered beside the handler


def test_closed_drops_what_is_handed_and_refuses_writes() -> None:
    written: list[bytes] = []
    tr = HandedTransport(on_write=written.append)
    tr.hand(b"lost")
    tr.open()
    tr.write(b"cmd")
    assert tr.read(0) == b"" and written == [b"cmd"]
    tr.close()
    tr.hand(b"late")
    assert tr.read(0) == b""
    with pytest.raises(NotConnectedError):
        tr.write(b"x")


def test_a_glove_stream_decides_on_the_thread_that_hands_the_bytes() -> None:
    tr = HandedTransport()
    st = GloveStream(tr, synchronised=True, poll_interval=60.0)
    got: list[tuple[int, str]] = []
    st.add_sample_callback(lambda s: got.append((s.seq, threading.current_thread().name))
                           if isinstance(s, GloveSample) else None)
    st.start()
    try:
        for i in range(3):
            tr.hand(encode_message(Sample(i, i * 10_000, (OK, OK))))
    finally:
        st.close()
    assert got == [(i, threading.current_thread().name) for i in range(3)]
