"""The host CAN decoder and command encoder against protocol/vectors/can.json, against
the serial messages of the same vectors, and against cantools through the DBC."""

from __future__ import annotations

import json
from pathlib import Path

import cantools
import pytest

from ergoglove.canbus import CanDecoder, command_frames, restore_w
from ergoglove.protocol import (
    Ack,
    Identify,
    Nack,
    Sample,
    Status,
    parse_identify,
    parse_sample,
    parse_status,
)

ROOT = Path(__file__).resolve().parents[2]
CAN = json.loads((ROOT / "protocol/vectors/can.json").read_text())
SERIAL = json.loads((ROOT / "protocol/vectors/messages.json").read_text())
SERIAL_BY_NAME = {m["name"]: m for m in SERIAL["device_to_host"]}
DB = cantools.database.load_file(str(ROOT / "protocol/ergoglove.dbc"))
NODE = CAN["node"]
CMD_IDS = {"identify": 0x81, "start": 0x82, "stop": 0x83, "set_rate": 0x84,
           "set_placement": 0x85, "read_offsets": 0x86, "write_offsets": 0x87,
           "save_offsets": 0x88, "reset_sensor": 0x89, "get_status": 0x8A}


def frames(vec: dict) -> list[tuple[int, bytes]]:
    return [(f["id"], bytes.fromhex(f["data"])) for f in vec["frames"]]


def decode_all(dec: CanDecoder, fr: list[tuple[int, bytes]]) -> list:
    out = []
    for i, d in fr:
        out += dec.feed(i, d)
    return out + dec.flush()


def test_every_device_vector_decodes_to_exactly_one_message() -> None:
    for vec in CAN["device_to_host"]:
        dec = CanDecoder(NODE)
        if vec["name"] == "ack_save_offsets_both":
            dec.expect(0x88, vec["fields"]["token"], bytes([vec["fields"]["token"], 0xFF]))
        msgs = decode_all(dec, frames(vec))
        kinds = {"sample": Sample, "status": Status, "identify": Identify, "ack": Ack,
                 "nack": Nack}
        wanted = [m for m in msgs if isinstance(m, kinds[vec["type"]])]
        assert len(wanted) == 1, (vec["name"], msgs)
        assert dec.counters.malformed == 0 and dec.counters.incomplete == 0


@pytest.mark.parametrize("vec", [v for v in CAN["device_to_host"] if v["type"] == "sample"],
                         ids=lambda v: v["name"])
def test_samples_equal_the_serial_message_with_w_restored(vec: dict) -> None:
    (msg,) = decode_all(CanDecoder(NODE), frames(vec))
    ser = parse_sample(bytes.fromhex(SERIAL_BY_NAME[vec["name"]]["body"]))
    assert (msg.seq, msg.t_us) == (ser.seq, ser.t_us)
    for k in (0, 1):
        s, c = ser.sensors[k], msg.sensors[k]
        assert c.flags == s.flags
        assert list(c.quat) == vec["decoded_quats"][k]  # all four 0 when VALID is clear
        if s.flags & 1:
            assert c.calib_stat == s.calib_stat


def test_w_is_restored_within_the_bound_of_spec_7_2() -> None:
    import math
    import random
    r = random.Random(7)
    worst_angle = 0.0
    for _ in range(5000):
        v = [r.gauss(0, 1) for _ in range(4)]
        n = math.sqrt(sum(x * x for x in v))
        q = [round(16384 * x / n) for x in v]  # a quantised unit quaternion, as read
        if q[0] < 0:
            q = [-x for x in q]
        if q[0] < 8192:  # SPEC 7.2 states the bound for rotations up to 120 degrees
            continue
        w = restore_w(*q[1:])
        assert abs(w - q[0]) <= 0.5 * sum(map(abs, q[1:])) / q[0] + 1
        assert abs(w - q[0]) <= 3
        # the rotation itself differs by far less than the sensor's resolution
        a = [x / 16384 for x in q]
        b = [w / 16384] + a[1:]
        nb = math.sqrt(sum(x * x for x in b))
        na = math.sqrt(sum(x * x for x in a))
        dot = abs(sum(x * y / (na * nb) for x, y in zip(a, b, strict=True)))
        worst_angle = max(worst_angle, 2 * math.acos(min(1.0, dot)))
    assert worst_angle < math.radians(0.05)


def test_status_and_identify_equal_the_serial_message() -> None:
    for name in ("status_typical", "status_all_zero"):
        vec = next(v for v in CAN["device_to_host"] if v["name"] == name)
        (msg,) = decode_all(CanDecoder(NODE), frames(vec))
        ser = parse_status(bytes.fromhex(SERIAL_BY_NAME[name]["body"]))
        assert msg.uptime_ms == ser.uptime_ms and msg.streaming == ser.streaming
        assert msg.frames_dropped == ser.frames_dropped & 0xFFFF
        for a, b in zip(msg.sensors, ser.sensors, strict=True):
            assert (a.sys_status, a.sys_err, a.opr_mode, a.calib_stat, a.driver_state) == (
                b.sys_status, b.sys_err, b.opr_mode, b.calib_stat, b.driver_state)
            assert a.i2c_errors == b.i2c_errors & 0xFFFF
    for name in ("identify_glove_sim", "identify_empty_name", "identify_max_name"):
        vec = next(v for v in CAN["device_to_host"] if v["name"] == name)
        (msg,) = decode_all(CanDecoder(NODE), frames(vec))
        assert msg == parse_identify(bytes.fromhex(SERIAL_BY_NAME[name]["body"]))


def test_answers_assemble_into_the_serial_ack() -> None:
    for name in ("ack_start", "ack_identify", "ack_get_status", "ack_read_offsets",
                 "ack_save_offsets_both"):
        vec = next(v for v in CAN["device_to_host"] if v["name"] == name)
        dec = CanDecoder(NODE)
        if name == "ack_save_offsets_both":
            dec.expect(0x88, 6, bytes([6, 0xFF]))
        acks = [m for m in decode_all(dec, frames(vec)) if isinstance(m, Ack)]
        assert len(acks) == 1
        want = SERIAL_BY_NAME[name]["fields"]
        assert (acks[0].token, acks[0].command) == (want["token"], want["command"])
        result = bytes.fromhex(want["result"])
        if name == "ack_get_status":  # CAN carries the counters' low bits only
            assert acks[0].status().uptime_ms == parse_status(result).uptime_ms
        else:
            assert acks[0].result == result


@pytest.mark.parametrize("vec", CAN["host_to_device"], ids=lambda v: v["name"])
def test_command_frames_match_the_vectors(vec: dict) -> None:
    body = bytes.fromhex(next(c for c in SERIAL["host_to_device"]
                              if c["name"] == vec["name"])["body"])
    assert command_frames(NODE, CMD_IDS[vec["command"]], body) == frames(vec)


def test_decoder_agrees_with_cantools_on_every_frame() -> None:
    for vec in CAN["device_to_host"]:
        if vec["type"] != "sample":
            continue
        (msg,) = decode_all(CanDecoder(NODE), frames(vec))
        for k, (fid, data) in enumerate(frames(vec)[:2]):
            d = DB.get_message_by_frame_id((fid & ~0x7F) | 1).decode(data, scaling=False)
            if msg.sensors[k].flags & 1:
                assert (d["quat_x"], d["quat_y"], d["quat_z"]) == msg.sensors[k].quat[1:]
            assert d["valid"] == msg.sensors[k].flags & 1
        fid, data = frames(vec)[2]
        d = DB.get_message_by_frame_id((fid & ~0x7F) | 1).decode(data, scaling=False)
        assert (d["seq"], d["t_us"]) == (msg.seq, msg.t_us)


# ---- pairing and losses (SPEC 7.2) -------------------------------------------------------

def sample_frames(seq: int, t_us: int) -> list[tuple[int, bytes]]:
    import struct
    return [((3 << 7) | NODE, struct.pack("<3hBB", 100, 200, 300, seq & 0xFF, 1)),
            ((4 << 7) | NODE, struct.pack("<3hBB", -100, 0, 50, seq & 0xFF, 1)),
            ((5 << 7) | NODE, struct.pack("<HIBB", seq & 0xFFFF, t_us & 0xFFFFFFFF, 0xFF, 0xFE))]


def stream(n: int, drop: set[tuple[int, int]] = frozenset()) -> list[tuple[int, bytes]]:
    out = []
    for i in range(n):
        for k, f in enumerate(sample_frames(65500 + i, 4_294_000_000 + 10_000 * i)):
            if (i, k) not in drop:
                out.append(f)
    return out


def test_a_lost_quaternion_frame_breaks_only_its_sensor_in_its_sample() -> None:
    dec = CanDecoder(NODE)
    msgs = decode_all(dec, stream(50, {(20, 0)}))
    assert len(msgs) == 50
    assert [m.seq for m in msgs] == [(65500 + i) & 0xFFFF for i in range(50)]
    assert msgs[20].hand.flags == 0 and msgs[20].forearm.flags == 1
    assert all(m.hand.flags == 1 for i, m in enumerate(msgs) if i != 20)
    assert dec.counters.lost_quat == 1 and dec.counters.lost_time == 0


def test_a_lost_time_frame_keeps_the_sample_with_an_estimated_timestamp() -> None:
    dec = CanDecoder(NODE)
    msgs = decode_all(dec, stream(50, {(30, 2)}))
    assert len(msgs) == 50 and dec.counters.lost_time == 1
    assert msgs[30].seq == (65500 + 30) & 0xFFFF  # across the seq wrap
    assert msgs[30].t_us == (4_294_000_000 + 300_000) & 0xFFFFFFFF
    assert msgs[30].hand.flags == 1 and msgs[30].hand.calib_stat == 0


def test_whole_sample_lost_is_a_gap_not_a_mixup() -> None:
    msgs = decode_all(CanDecoder(NODE), stream(20, {(7, 0), (7, 1), (7, 2)}))
    assert len(msgs) == 19
    assert (msgs[7].seq - msgs[6].seq) & 0xFFFF == 2


def test_other_nodes_and_malformed_frames_are_counted_not_fatal() -> None:
    dec = CanDecoder(NODE)
    fr = stream(5)
    fr.insert(3, ((3 << 7) | (NODE + 1), bytes(8)))     # another glove
    fr.insert(4, ((3 << 7) | NODE, bytes(5)))           # wrong DLC
    fr.insert(5, ((9 << 7) | NODE, bytes([9]) + bytes(7)))  # IDENTIFY page 9
    fr.insert(6, (0x7E5, bytes(8)))                     # someone else's id
    fr.insert(7, ((2 << 7) | NODE, bytes([7, 1, 2])))   # neither ACK nor NACK
    msgs = decode_all(dec, fr)
    assert len(msgs) == 5
    assert dec.counters.foreign == 2 and dec.counters.malformed == 3


def test_decoder_never_raises_on_random_frames() -> None:
    import random
    r = random.Random(3)
    dec = CanDecoder(NODE)
    for _ in range(20000):
        f = r.choice([1, 2, 3, 4, 5, 6, 7, 8, 9, 0, 15])
        dec.feed((f << 7) | NODE if r.random() < 0.9 else r.randrange(0x800),
                 bytes(r.randrange(256) for _ in range(r.randrange(9))))
    dec.flush()
    assert dec.counters.frames + dec.counters.malformed + dec.counters.foreign == 20000


def test_node_id_is_checked() -> None:
    for bad in (0, 128, -1):
        with pytest.raises(ValueError):
            CanDecoder(bad)
