"""The codec against every vector in protocol/vectors, byte for byte."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from ergoglove.protocol import (
    Ack,
    Command,
    FrameDecoder,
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
    crc16,
    encode_frame,
    encode_message,
    validate_command,
)
from ergoglove.protocol import framing as fr

ROOT = Path(__file__).resolve().parents[2]
VEC = ROOT / "protocol" / "vectors"


def load(name: str) -> Any:
    return json.loads((VEC / name).read_text())


def ids(vs: list[dict[str, Any]]) -> list[str]:
    return [v["name"] for v in vs]


def test_generator_check_passes() -> None:
    """The committed vectors are what the independent reference generates."""
    r = subprocess.run([sys.executable, str(ROOT / "protocol/tools/gen_vectors.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("v", load("crc.json")["vectors"], ids=lambda v: v["input"][:16])
def test_crc(v: dict[str, Any]) -> None:
    assert crc16(bytes.fromhex(v["input"])) == v["crc"]


COBS = load("cobs.json")["vectors"]
IMPLS = [(fr.cobs_encode_py, fr.cobs_decode_py), (cobs_encode, cobs_decode)]


@pytest.mark.parametrize("impl", IMPLS, ids=["python", "active"])
@pytest.mark.parametrize("v", COBS, ids=ids(COBS))
def test_cobs(v: dict[str, Any], impl: Any) -> None:
    enc, dec = impl
    assert enc(bytes.fromhex(v["decoded"])) == bytes.fromhex(v["encoded"])
    assert dec(bytes.fromhex(v["encoded"])) == bytes.fromhex(v["decoded"])


def test_cobs_python_rejects_overrun_and_zero() -> None:
    assert fr.cobs_decode_py(bytes([5, 1, 0x82])) is None
    assert fr.cobs_decode_py(bytes([2, 1, 0, 1])) is None


MSG = load("messages.json")
D2H = MSG["device_to_host"]
H2D = MSG["host_to_device"]


def from_fields(kind: str, f: dict[str, Any]) -> Any:
    if kind == "sample":
        return Sample(f["seq"], f["t_us"], tuple(  # type: ignore[arg-type]
            SampleSensor(tuple(s["quat"]), s["calib_stat"], s["flags"]) for s in f["sensors"]))
    if kind == "status":
        return Status(f["uptime_ms"], f["frames_dropped"], f["rx_errors"], f["streaming"],
                      tuple(SensorStatus(**s) for s in f["sensors"]),  # type: ignore[arg-type]
                      f["clock_source"], f.get("nacks_suppressed"))  # type: ignore[arg-type]
    if kind == "identify":
        return Identify(tuple(f["fw_version"]), f["protocol_version"],  # type: ignore[arg-type]
                        f["rate_hz"], f["node_id"],
                        tuple(SensorInfo(**s) for s in f["sensors"]),  # type: ignore[arg-type]
                        f["board_name"], f["clock_source"])
    if kind == "ack":
        return Ack(f["token"], f["command"], bytes.fromhex(f["result"]))
    if kind == "nack":
        return Nack(f["token"], f["command"], f["error"], f["detail"])
    raise AssertionError(kind)


@pytest.mark.parametrize("v", D2H, ids=ids(D2H))
def test_device_message_decodes_to_fields(v: dict[str, Any]) -> None:
    rx = Receiver(synchronised=True)
    msgs = rx.feed(bytes.fromhex(v["wire"]))
    assert msgs == [from_fields(v["type"], v["fields"])]
    assert rx.counters.frames == 1 and rx.counters.errors == 0
    assert rx.counters.dropped_bytes == 0


@pytest.mark.parametrize("v", D2H, ids=ids(D2H))
def test_device_message_encodes_to_wire(v: dict[str, Any]) -> None:
    msg = from_fields(v["type"], v["fields"])
    assert msg.body().hex() == v["body"]
    assert encode_frame(v["type_id"], msg.body()).hex() == v["frame"]
    assert encode_message(msg).hex() == v["wire"]


def test_ack_typed_results() -> None:
    by = {v["name"]: v for v in D2H}
    rx = Receiver(synchronised=True)
    ack_id = rx.feed(bytes.fromhex(by["ack_identify"]["wire"]))[0]
    assert isinstance(ack_id, Ack)
    assert ack_id.identify() == from_fields("identify", by["identify_glove_sim"]["fields"])
    ack_st = rx.feed(bytes.fromhex(by["ack_get_status"]["wire"]))[0]
    assert isinstance(ack_st, Ack)
    assert ack_st.status() == from_fields("status", by["status_typical"]["fields"])
    ro = rx.feed(bytes.fromhex(by["ack_read_offsets"]["wire"]))[0]
    assert isinstance(ro, Ack)
    res = bytes.fromhex(by["ack_read_offsets"]["fields"]["result"])
    assert {int(k): v.to_bytes() for k, v in ro.offsets().items()} == {1: res[1:]}
    so = rx.feed(bytes.fromhex(by["ack_save_offsets_both"]["wire"]))[0]
    assert isinstance(so, Ack)
    res = bytes.fromhex(by["ack_save_offsets_both"]["fields"]["result"])
    assert {int(k): v.to_bytes() for k, v in so.offsets().items()} == {0: res[1:23],
                                                                       1: res[23:]}


def command_from_fields(name: str, f: dict[str, Any]) -> Command:
    t = f["token"]
    match name:
        case "set_rate":
            return Command.set_rate(t, f["rate_hz"])
        case "set_placement":
            return Command.set_placement(t, f["sensor"], f["placement"])
        case "write_offsets":
            return Command.write_offsets(t, f["sensor"], bytes.fromhex(f["offsets"]))
        case "read_offsets" | "save_offsets" | "reset_sensor":
            return getattr(Command, name)(t, f["sensor"])
        case _:
            return getattr(Command, name)(t)


@pytest.mark.parametrize("v", H2D, ids=ids(H2D))
def test_command_encoder(v: dict[str, Any]) -> None:
    c = command_from_fields(v["command"], v["fields"])
    assert int(c.cmd) == v["type_id"]
    assert c.body().hex() == v["body"]
    assert c.frame().hex() == v["frame"]
    assert c.wire().hex() == v["wire"]


@pytest.mark.parametrize("v", H2D, ids=ids(H2D))
def test_valid_commands_pass_device_validation(v: dict[str, Any]) -> None:
    frame = FrameDecoder(synchronised=True)
    (ftype, body, _n), = frame.feed(bytes.fromhex(v["wire"]))
    assert validate_command(1, ftype, body) == command_from_fields(v["command"], v["fields"])


INVALID = load("invalid_commands.json")["vectors"]


@pytest.mark.parametrize("v", INVALID, ids=ids(INVALID))
def test_invalid_commands_device_answer(v: dict[str, Any]) -> None:
    """The device-side validation order, as the fake device runs it."""
    wire_b = bytes.fromhex(v["wire"])
    fd = FrameDecoder(synchronised=True)
    raw = bytes.fromhex(v["wire"])[:-1]
    frames = fd.feed(wire_b)
    if frames:
        (ftype, body, _n), = frames
        # the version is not passed by FrameDecoder (it drops version != 1): decode by hand
        answer = validate_command(1, ftype, body)
    else:
        dec = cobs_decode(raw)
        assert fd.counters.errors == 1
        if dec is not None and 4 <= len(dec) <= 256 and crc16(dec[:-2]) == int.from_bytes(dec[-2:],
                                                                                  "little"):
            answer = validate_command(dec[0], dec[1], dec[2:-2])
        else:
            detail = 3 if fd.counters.oversize else 2 if fd.counters.truncated else 1
            answer = Nack(0, 0, 1, detail)
    assert isinstance(answer, Nack)
    assert encode_frame(5, answer.body()).hex() == v["response_frame"]


STREAMS = load("streams.json")["vectors"]


def chunkings(data: bytes) -> list[list[bytes]]:
    return [
        [data],
        [data[i : i + 1] for i in range(len(data))],
        [data[i : i + 7] for i in range(0, len(data), 7)],
        [data[: len(data) // 2], data[len(data) // 2 :]],
    ]


@pytest.mark.parametrize("v", STREAMS, ids=ids(STREAMS))
def test_streams(v: dict[str, Any]) -> None:
    data = bytes.fromhex(v["wire"])
    exp = v["expect"]
    for chunks in chunkings(data):
        # frame layer: frames that passed rules 1-5
        fd = FrameDecoder(synchronised=v["start_synchronised"])
        framed = []
        for c in chunks:
            framed += fd.feed(c)
        assert [encode_frame(t, b).hex() for t, b, _ in framed] == exp["framed"]
        assert fd.framing_dropped_bytes == exp["framing_dropped_bytes"]
        # whole receiver: delivered messages and the eight counters exactly
        rx = Receiver(synchronised=v["start_synchronised"])
        msgs = []
        for c in chunks:
            msgs += rx.feed(c)
        assert rx.counters.as_dict() == exp["counters"]
        assert len(msgs) == len(exp["delivered"])
        for m, hexframe in zip(msgs, exp["delivered"], strict=True):
            f = bytes.fromhex(hexframe)
            # a delivered frame may carry extra body bytes the host ignores
            assert f[1] == {Sample: 1, Status: 2, Identify: 3, Ack: 4, Nack: 5}[type(m)]
            assert f[2:-2].startswith(m.body())
