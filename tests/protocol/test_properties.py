"""Property tests: arbitrary byte streams and chunkings, and encode/decode round trips."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from ergoglove.protocol import (
    ENCODED_MAX,
    Ack,
    Command,
    Identify,
    Nack,
    Receiver,
    Sample,
    SampleSensor,
    SensorInfo,
    SensorStatus,
    Status,
    cobs_decode,
    cobs_encode,
    encode_message,
    validate_command,
)
from ergoglove.protocol import framing as fr


def split_at(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    out, prev = [], 0
    for p in points:
        out.append(data[prev:p])
        prev = p
    out.append(data[prev:])
    return out


def feed_all(rx: Receiver, chunks: list[bytes]) -> list[object]:
    msgs: list[object] = []
    for c in chunks:
        msgs += rx.feed(c)
    return msgs


u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFFFFFF)
i16 = st.integers(-0x8000, 0x7FFF)
u8 = st.integers(0, 255)
sensor_block = st.builds(SampleSensor, st.tuples(i16, i16, i16, i16), u8, u8)
samples = st.builds(Sample, u16, u32, st.tuples(sensor_block, sensor_block))
sensor_status = st.builds(SensorStatus, u8, u8, u8, u8, u8, u8, u32, u16)
statuses = st.builds(Status, u32, u32, u16, u8, st.tuples(sensor_status, sensor_status))
sensor_info = st.builds(SensorInfo, u8, u16, u8)
names = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=32)
identifies = st.builds(Identify, st.tuples(u8, u8, u8), u8, u16, u8,
                       st.tuples(sensor_info, sensor_info), names)
# results of IDENTIFY, READ_OFFSETS, SAVE_OFFSETS, GET_STATUS must fit (SPEC 3.4): vectors
acks = st.builds(Ack, u8, u8.filter(lambda c: c not in (0x81, 0x86, 0x88, 0x8A)),
                 st.binary(max_size=250))
nacks = st.builds(Nack, u8, u8, u8, u8)
messages = st.one_of(samples, statuses, identifies, acks, nacks)


@settings(max_examples=300)
@given(st.binary(max_size=3000), st.lists(st.integers(0, 10_000), max_size=20), st.booleans())
def test_arbitrary_bytes_never_raise_and_counts_add_up(data: bytes, cuts: list[int],
                                                       sync: bool) -> None:
    rx = Receiver(synchronised=sync)
    msgs = feed_all(rx, split_at(data, cuts))
    c = rx.counters
    assert c.frames == len(msgs)
    runs = [r for r in data.split(b"\x00")[:-1]]
    if not sync:
        runs = runs[1:]
    nonempty = [r for r in runs if r]
    # every delimited non-empty run is counted exactly once
    assert c.frames + c.errors == len(nonempty)
    assert c.oversize == sum(1 for r in nonempty if len(r) > ENCODED_MAX)
    assert rx.counters.dropped_bytes <= len(data)
    # state stays bounded however long the undelimited tail
    assert len(rx._frames._buf) <= ENCODED_MAX + 1


@settings(max_examples=200)
@given(st.binary(max_size=2000), st.lists(st.integers(0, 10_000), max_size=20))
def test_chunking_does_not_change_the_result(data: bytes, cuts: list[int]) -> None:
    a, b = Receiver(), Receiver()
    ma = a.feed(data)
    mb = feed_all(b, split_at(data, cuts))
    assert ma == mb
    assert a.counters == b.counters


@settings(max_examples=300)
@given(st.binary(max_size=600), st.lists(messages, min_size=1, max_size=5), st.binary(max_size=600),
       st.lists(st.integers(0, 10_000), max_size=10))
def test_valid_frames_after_garbage_and_a_delimiter_are_recovered(
        garbage: bytes, msgs: list[object], tail: bytes, cuts: list[int]) -> None:
    wire = garbage + b"\x00" + b"".join(encode_message(m) for m in msgs) + tail  # type: ignore[arg-type]
    rx = Receiver(synchronised=False)
    got = feed_all(rx, split_at(wire, cuts))
    assert got[: len(msgs)] == msgs
    assert rx.counters.dropped_bytes >= len(garbage.replace(b"\x00", b""))
    assert rx.counters.frames >= len(msgs)


@given(messages)
def test_message_round_trip(msg: object) -> None:
    rx = Receiver(synchronised=True)
    assert rx.feed(encode_message(msg)) == [msg]  # type: ignore[arg-type]


@given(st.binary(max_size=256))
def test_cobs_round_trip_and_no_zeros(data: bytes) -> None:
    enc = cobs_encode(data)
    assert 0 not in enc
    assert len(enc) <= len(data) + 1 + len(data) // 254
    assert cobs_decode(enc) == data
    assert fr.cobs_encode_py(data) == enc
    assert fr.cobs_decode_py(enc) == data


commands = st.one_of(
    st.builds(Command.identify, st.integers(1, 255)),
    st.builds(Command.start, st.integers(1, 255)),
    st.builds(Command.stop, st.integers(1, 255)),
    st.builds(Command.get_status, st.integers(1, 255)),
    st.builds(Command.set_rate, st.integers(1, 255), st.integers(1, 100)),
    st.builds(Command.set_placement, st.integers(1, 255), st.integers(0, 1), st.integers(0, 7)),
    st.builds(Command.read_offsets, st.integers(1, 255), st.integers(0, 1)),
    st.builds(Command.write_offsets, st.integers(1, 255), st.integers(0, 1),
              st.binary(min_size=22, max_size=22)),
    st.builds(Command.save_offsets, st.integers(1, 255), st.sampled_from([0, 1, 255])),
    st.builds(Command.reset_sensor, st.integers(1, 255), st.integers(0, 1)),
)


@given(commands)
def test_command_round_trip_through_device_validation(cmd: Command) -> None:
    fd = fr.FrameDecoder(synchronised=True)
    (ftype, body, _n), = fd.feed(cmd.wire())
    assert validate_command(1, ftype, body) == cmd
