"""The device API against a fake glove, and offsets files."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from host_fakes import FakeGlove

from ergoglove.device import (
    Device,
    DeviceTimeoutError,
    NackError,
    OffsetsFileError,
    load_offsets_file,
    save_offsets_file,
)
from ergoglove.protocol import Cmd, Command, ErrorCode, Nack, Offsets, Sensor
from ergoglove.stream import GloveStream

OFFS = Offsets(1, -2, 3, -4, 5, -6, 7, -8, 9, 1000, 500)


@pytest.fixture
def fake() -> Iterator[tuple[FakeGlove, Device]]:
    g = FakeGlove()
    stream = GloveStream(g.transport, synchronised=True)
    stream.start()
    dev = Device(stream, timeout=0.5)
    yield g, dev
    dev.close()


def test_commands_round_trip(fake: tuple[FakeGlove, Device]) -> None:
    g, dev = fake
    assert dev.identify().board_name == "fake"
    assert dev.get_status().streaming == 1
    dev.stop()
    assert not g.streaming
    dev.start()
    dev.set_rate(50)
    assert g.rate == 50
    dev.set_placement("forearm", 6)
    assert dev.identify().sensors[1].placement == 6
    dev.write_offsets(Sensor.HAND, OFFS)
    assert dev.read_offsets(0) == OFFS
    assert dev.save_offsets() == {Sensor.HAND: OFFS, Sensor.FOREARM: Offsets.from_bytes(bytes(22))}
    assert dev.save_offsets("hand") == {Sensor.HAND: OFFS}
    dev.reset_sensor(Sensor.FOREARM)
    assert dev.read_all_offsets()[Sensor.HAND] == OFFS


def test_tokens_are_fresh_and_skip_zero(fake: tuple[FakeGlove, Device]) -> None:
    g, dev = fake
    for _ in range(300):
        dev.start()
    tokens = [c.token for c in g.received if isinstance(c, Command)]
    assert 0 not in tokens
    assert tokens[:3] == [1, 2, 3] and tokens[254:257] == [255, 1, 2]


def test_nack_error_carries_spec_name(fake: tuple[FakeGlove, Device]) -> None:
    g, dev = fake
    g.unavailable.add(1)
    with pytest.raises(NackError) as ei:
        dev.read_offsets(Sensor.FOREARM)
    e = ei.value
    assert (e.error, e.code, e.detail, e.command) == ("SENSOR_UNAVAILABLE", 6, 1,
                                                      Cmd.READ_OFFSETS)
    assert "forearm" in str(e)
    g.force_nack = (ErrorCode.BUSY, 0)
    with pytest.raises(NackError, match="BUSY"):
        dev.set_placement(0, 1)


def test_timeout_is_a_timeout_error_and_late_answers_are_ignored(
        fake: tuple[FakeGlove, Device]) -> None:
    g, dev = fake
    g.silent = True
    with pytest.raises(DeviceTimeoutError) as ei:
        dev.identify(timeout=0.1)
    assert isinstance(ei.value, TimeoutError) and "IDENTIFY" in str(ei.value)
    g.silent = False
    g.delay = 0.2
    with pytest.raises(TimeoutError):
        dev.get_status(timeout=0.05)
    g.delay = 0.0
    import time
    time.sleep(0.3)  # the late ACK arrives and matches nothing
    assert dev.stray_answers == 1
    assert dev.identify().board_name == "fake"


def test_first_command_is_answered_on_a_port_opened_mid_frame() -> None:
    # The host joined in the middle of a frame and hears no delimiter before its command
    # goes out (the device API's wait for one runs out). The answer's leading 0x00
    # (SPEC 1.3) synchronises the decoder: the answer is not lost.
    g = FakeGlove()
    g.streaming = False
    stream = GloveStream(g.transport)  # unsynchronised, as on a real port
    stream.start()
    dev = Device(stream, timeout=0.5)
    try:
        g.transport.feed(bytes([0x11, 0x22, 0x33, 0x44]))  # the tail of a frame
        assert not stream.synchronised
        assert dev.identify().board_name == "fake"
        assert stream.synchronised
        assert stream.counters.dropped_bytes == 4 and stream.counters.errors == 0
        assert dev.get_status().streaming == 0
    finally:
        dev.close()


def test_bad_frame_nack_is_counted_not_matched(fake: tuple[FakeGlove, Device]) -> None:
    g, dev = fake
    from ergoglove.protocol import encode_frame, wire
    g.transport.feed(wire(encode_frame(5, Nack(0, 0, 1, 1).body())))
    assert dev.identify().board_name == "fake"
    assert dev.bad_frame_nacks == 1


def test_host_side_validation_before_sending(fake: tuple[FakeGlove, Device]) -> None:
    g, dev = fake
    with pytest.raises(ValueError, match="rate"):
        dev.set_rate(0)
    with pytest.raises(ValueError, match="sensor"):
        dev.read_offsets(2)
    with pytest.raises(ValueError, match="unknown sensor"):
        dev.read_offsets("elbow")
    with pytest.raises(ValueError, match="placement"):
        dev.set_placement(0, 8)
    assert g.received == []


def test_offsets_file_round_trip(tmp_path: Path) -> None:
    p = tmp_path / "o.json"
    offs = {Sensor.HAND: OFFS, Sensor.FOREARM: Offsets(*range(11))}
    save_offsets_file(p, offs)
    assert load_offsets_file(p) == offs
    doc = json.loads(p.read_text())
    assert doc["format"] == "ergoglove-offsets" and set(doc["sensors"]) == {"hand", "forearm"}


@pytest.mark.parametrize("content, match", [
    ("not json", "not JSON"),
    ("[]", "not an ergoglove offsets file"),
    ('{"format": "ergoglove-offsets", "version": 2, "sensors": {}}', "unsupported version"),
    ('{"format": "ergoglove-offsets", "version": 1, "sensors": {}}', "hand and/or forearm"),
    ('{"format": "ergoglove-offsets", "version": 1, "sensors": {"knee": {}}}', "unknown sensor"),
    ('{"format": "ergoglove-offsets", "version": 1, "sensors": {"hand": {"acc_x": 1}}}',
     "missing"),
])
def test_offsets_file_errors(tmp_path: Path, content: str, match: str) -> None:
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(OffsetsFileError, match=match):
        load_offsets_file(p)


def test_offsets_file_out_of_range_and_missing(tmp_path: Path) -> None:
    p = tmp_path / "o.json"
    save_offsets_file(p, {Sensor.HAND: OFFS})
    doc = json.loads(p.read_text())
    doc["sensors"]["hand"]["mag_radius"] = 40000
    p.write_text(json.dumps(doc))
    with pytest.raises(OffsetsFileError, match="mag_radius"):
        load_offsets_file(p)
    with pytest.raises(OffsetsFileError, match="cannot read"):
        load_offsets_file(tmp_path / "nope.json")
