#!/usr/bin/env python3
"""Generate protocol/vectors/*.json from the field values below.

This is a deliberately small, independent reading of SPEC.md: it shares no code with
the firmware (C) or the host package (Python), so that the two implementations are
each checked against a third one. The JSON files it writes are committed; the test
suite regenerates them and fails if they drift (edit here, never by hand).

    python3 protocol/tools/gen_vectors.py            # rewrite protocol/vectors/
    python3 protocol/tools/gen_vectors.py --check    # exit 1 if the files differ
"""

from __future__ import annotations

import argparse
import json
import random
import struct
import sys
from pathlib import Path

VERSION = 1
FRAME_MAX = 256
ENCODED_MAX = 258

T_SAMPLE, T_STATUS, T_IDENTIFY, T_ACK, T_NACK = 0x01, 0x02, 0x03, 0x04, 0x05
CMD = {
    "identify": 0x81, "start": 0x82, "stop": 0x83, "set_rate": 0x84,
    "set_placement": 0x85, "read_offsets": 0x86, "write_offsets": 0x87,
    "save_offsets": 0x88, "reset_sensor": 0x89, "get_status": 0x8A,
}
CMD_LEN = {"identify": 1, "start": 1, "stop": 1, "set_rate": 3, "set_placement": 3,
           "read_offsets": 2, "write_offsets": 24, "save_offsets": 2, "reset_sensor": 2,
           "get_status": 1}
E_BAD_FRAME, E_BAD_VERSION, E_UNKNOWN_COMMAND, E_BAD_LENGTH, E_BAD_VALUE = 1, 2, 3, 4, 5


def crc16(data: bytes) -> int:
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def cobs_encode(data: bytes) -> bytes:
    out = bytearray()
    block = bytearray()
    after_full = False  # the last thing written was a full 0xFF block (no implied zero)
    for b in data:
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
            after_full = False
        else:
            block.append(b)
            after_full = False
            if len(block) == 254:
                out.append(0xFF)
                out += block
                block.clear()
                after_full = True
    if not after_full:  # the block ended by the virtual trailing zero
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(enc: bytes) -> bytes | None:
    out = bytearray()
    i = 0
    while i < len(enc):
        c = enc[i]
        if c == 0 or i + c > len(enc):
            return None
        out += enc[i + 1:i + c]
        i += c
        if c < 0xFF and i < len(enc):
            out.append(0)
    return bytes(out)


def frame(ftype: int, body: bytes, version: int = VERSION) -> bytes:
    head = bytes([version, ftype]) + body
    return head + struct.pack("<H", crc16(head))


def wire(fr: bytes) -> bytes:
    return cobs_encode(fr) + b"\x00"


# ---- bodies -------------------------------------------------------------------------

def sample_body(f: dict) -> bytes:
    b = struct.pack("<HI", f["seq"], f["t_us"])
    for s in f["sensors"]:
        b += struct.pack("<4hBB", *s["quat"], s["calib_stat"], s["flags"])
    return b


def status_body(f: dict) -> bytes:
    b = struct.pack("<IIHB", f["uptime_ms"], f["frames_dropped"], f["rx_errors"], f["streaming"])
    for s in f["sensors"]:
        b += struct.pack("<6BIH", s["sys_status"], s["sys_err"], s["st_result"], s["opr_mode"],
                         s["calib_stat"], s["driver_state"], s["i2c_errors"], s["reinit_count"])
    for s in f["sensors"]:  # SPEC 1.4, appended
        b += struct.pack("<HB", s["backoff_count"], s["health"])
    b += bytes([f["clock_source"]])
    if "nacks_suppressed" in f:  # since 1.4, after the health fields
        b += struct.pack("<H", f["nacks_suppressed"])
    return b


def identify_body(f: dict) -> bytes:
    name = f["board_name"].encode("ascii")
    b = bytes(f["fw_version"]) + struct.pack("<BHB", f["protocol_version"], f["rate_hz"],
                                             f["node_id"])
    for s in f["sensors"]:
        b += struct.pack("<BHB", s["chip_id"], s["sw_rev"], s["placement"])
    ext = bytes([s["health"] for s in f["sensors"]] + [f["clock_source"]])  # SPEC 1.4
    return b + bytes([len(name)]) + name + ext


def command_body(name: str, f: dict) -> bytes:
    b = bytes([f["token"]])
    if name == "set_rate":
        b += struct.pack("<H", f["rate_hz"])
    elif name == "set_placement":
        b += bytes([f["sensor"], f["placement"]])
    elif name in ("read_offsets", "save_offsets", "reset_sensor"):
        b += bytes([f["sensor"]])
    elif name == "write_offsets":
        b += bytes([f["sensor"]]) + bytes.fromhex(f["offsets"])
    return b


def nack(token: int, command: int, error: int, detail: int) -> bytes:
    return frame(T_NACK, bytes([token, command, error, detail]))


# ---- the vectors ----------------------------------------------------------------------

def offsets_hex(seed: int) -> str:
    r = random.Random(seed)
    vals = [r.randint(-2000, 2000) for _ in range(9)] + [1000, r.randint(300, 900)]
    return struct.pack("<11h", *vals).hex()


IDENT = {"fw_version": [0, 1, 0], "protocol_version": 1, "rate_hz": 100, "node_id": 0,
         "sensors": [{"chip_id": 0xA0, "sw_rev": 0x0311, "placement": 1, "health": 0},
                     {"chip_id": 0xA0, "sw_rev": 0x0311, "placement": 1, "health": 0}],
         "board_name": "glove-sim", "clock_source": 0}
STATUS = {"uptime_ms": 123456, "frames_dropped": 0, "rx_errors": 2, "streaming": 1,
          "nacks_suppressed": 7,
          "sensors": [{"sys_status": 5, "sys_err": 0, "st_result": 0x0F, "opr_mode": 0x0C,
                       "calib_stat": 0xFF, "driver_state": 5, "i2c_errors": 0,
                       "reinit_count": 0, "backoff_count": 0, "health": 0},
                      {"sys_status": 1, "sys_err": 3, "st_result": 0x0B, "opr_mode": 0x00,
                       "calib_stat": 0x00, "driver_state": 6, "i2c_errors": 70000,
                       "reinit_count": 3, "backoff_count": 0, "health": 0}],
          "clock_source": 0}


def device_messages() -> list[dict]:
    v: list[dict] = []

    def add(name: str, kind: str, ftype: int, fields: dict, body: bytes) -> None:
        fr = frame(ftype, body)
        v.append({"name": name, "type": kind, "type_id": ftype, "fields": fields,
                  "body": body.hex(), "frame": fr.hex(), "wire": wire(fr).hex()})

    valid = 0x01
    samples = {
        "sample_identity": {"seq": 0, "t_us": 0, "sensors": [
            {"quat": [16384, 0, 0, 0], "calib_stat": 0xFF, "flags": valid},
            {"quat": [16384, 0, 0, 0], "calib_stat": 0xFF, "flags": valid}]},
        "sample_typical": {"seq": 4242, "t_us": 12_345_678, "sensors": [
            {"quat": [11585, 0, 11585, 0], "calib_stat": 0x3F, "flags": valid},
            {"quat": [-8192, 8192, -8192, 8192], "calib_stat": 0xFC, "flags": valid}]},
        "sample_wrap": {"seq": 65535, "t_us": 4_294_967_295, "sensors": [
            {"quat": [32767, -32768, 1, -1], "calib_stat": 0x55, "flags": valid},
            {"quat": [-32768, 32767, -1, 1], "calib_stat": 0xAA, "flags": valid}]},
        "sample_forearm_fault": {"seq": 17, "t_us": 170_000, "sensors": [
            {"quat": [16000, 200, -300, 400], "calib_stat": 0xFF, "flags": valid},
            {"quat": [0, 0, 0, 0], "calib_stat": 0, "flags": 0x02}]},
        "sample_hand_reset_seen": {"seq": 300, "t_us": 3_000_000, "sensors": [
            {"quat": [0, 0, 0, 0], "calib_stat": 0, "flags": 0x04 | 0x08},
            {"quat": [16384, 0, 0, 0], "calib_stat": 0xFF, "flags": valid}]},
    }
    for name, f in samples.items():
        add(name, "sample", T_SAMPLE, f, sample_body(f))
    add("status_typical", "status", T_STATUS, STATUS, status_body(STATUS))
    st0 = json.loads(json.dumps(STATUS))
    st0.update(uptime_ms=0, rx_errors=0, streaming=0, clock_source=0, nacks_suppressed=0)
    for s in st0["sensors"]:
        s.update(sys_status=0, sys_err=0, st_result=0, opr_mode=0, calib_stat=0,
                 driver_state=1, i2c_errors=0, reinit_count=0, backoff_count=0, health=0)
    add("status_all_zero", "status", T_STATUS, st0, status_body(st0))
    # SPEC 1.4 fields set (CAN does not carry them: the shared STATUS/IDENT keep them 0)
    st14 = json.loads(json.dumps(STATUS))
    st14["clock_source"] = 3
    st14["sensors"][1].update(backoff_count=513, health=0x03)
    add("status_spec_1_4", "status", T_STATUS, st14, status_body(st14))
    id14 = json.loads(json.dumps(IDENT))
    id14["sensors"][1]["health"] = 0x01
    id14["clock_source"] = 2
    add("identify_spec_1_4", "identify", T_IDENTIFY, id14, identify_body(id14))
    add("identify_glove_sim", "identify", T_IDENTIFY, IDENT, identify_body(IDENT))
    ident2 = dict(IDENT, board_name="", node_id=7, rate_hz=50)
    add("identify_empty_name", "identify", T_IDENTIFY, ident2, identify_body(ident2))
    ident3 = dict(IDENT, board_name="S" * 32, fw_version=[255, 254, 253])
    add("identify_max_name", "identify", T_IDENTIFY, ident3, identify_body(ident3))

    def ack(name: str, token: int, cmd: str, result: bytes) -> None:
        f = {"token": token, "command": CMD[cmd], "result": result.hex()}
        add(name, "ack", T_ACK, f, bytes([token, CMD[cmd]]) + result)

    ack("ack_start", 1, "start", b"")
    ack("ack_set_rate", 2, "set_rate", b"")
    ack("ack_identify", 3, "identify", identify_body(IDENT))
    ack("ack_get_status", 4, "get_status", status_body(STATUS))
    ack("ack_read_offsets", 5, "read_offsets", bytes([1]) + bytes.fromhex(offsets_hex(5)))
    ack("ack_save_offsets_both", 6, "save_offsets",
        b"\xff" + bytes.fromhex(offsets_hex(6)) + bytes.fromhex(offsets_hex(7)))
    for name, (tok, cmd, err, det) in {
        "nack_bad_frame": (0, 0, E_BAD_FRAME, 1),
        "nack_bad_value": (9, CMD["set_rate"], E_BAD_VALUE, 1),
        "nack_busy": (10, CMD["write_offsets"], 7, 1),
    }.items():
        f = {"token": tok, "command": cmd, "error": err, "detail": det}
        add(name, "nack", T_NACK, f, bytes([tok, cmd, err, det]))
    return v


def host_commands() -> list[dict]:
    v = []
    cases = [
        ("identify", {"token": 1}), ("start", {"token": 2}), ("stop", {"token": 3}),
        ("set_rate", {"token": 4, "rate_hz": 100}), ("set_rate", {"token": 5, "rate_hz": 1}),
        ("set_placement", {"token": 6, "sensor": 0, "placement": 0}),
        ("set_placement", {"token": 7, "sensor": 1, "placement": 7}),
        ("read_offsets", {"token": 8, "sensor": 0}),
        ("write_offsets", {"token": 9, "sensor": 1, "offsets": offsets_hex(9)}),
        ("write_offsets", {"token": 10, "sensor": 0, "offsets": "00" * 22}),
        ("save_offsets", {"token": 11, "sensor": 255}),
        ("save_offsets", {"token": 12, "sensor": 1}),
        ("reset_sensor", {"token": 13, "sensor": 0}),
        ("get_status", {"token": 255}),
    ]
    for name, f in cases:
        body = command_body(name, f)
        fr = frame(CMD[name], body)
        v.append({"name": f"cmd_{name}_{f['token']}", "command": name, "type_id": CMD[name],
                  "fields": f, "body": body.hex(), "frame": fr.hex(), "wire": wire(fr).hex()})
    return v


def invalid_commands() -> list[dict]:
    """Frames sent to the device and the exact NACK it must answer with."""
    v = []

    def add(name: str, wire_bytes: bytes, response: bytes, why: str) -> None:
        v.append({"name": name, "description": why, "wire": wire_bytes.hex(),
                  # what the device sends: the lone 0x00 of SPEC 1.3, then the NACK
                  "response_frame": response.hex(),
                  "response_wire": (b"\x00" + wire(response)).hex()})

    def cmd(ftype: int, body: bytes, version: int = VERSION) -> bytes:
        return wire(frame(ftype, body, version))

    add("identify_too_long", cmd(0x81, b"\x01\x00"), nack(1, 0x81, E_BAD_LENGTH, 1),
        "IDENTIFY with a byte too many")
    add("start_no_token", cmd(0x82, b""), nack(0, 0x82, E_BAD_LENGTH, 1),
        "START without its token: token 0 in the answer")
    add("set_rate_short", cmd(0x84, b"\x02\x64"), nack(2, 0x84, E_BAD_LENGTH, 3),
        "SET_RATE missing the high byte")
    add("set_rate_zero", cmd(0x84, b"\x03\x00\x00"), nack(3, 0x84, E_BAD_VALUE, 1),
        "SET_RATE 0 Hz")
    add("set_rate_101", cmd(0x84, b"\x04\x65\x00"), nack(4, 0x84, E_BAD_VALUE, 1),
        "SET_RATE above 100 Hz")
    add("set_placement_sensor_2", cmd(0x85, b"\x05\x02\x01"), nack(5, 0x85, E_BAD_VALUE, 1),
        "SET_PLACEMENT for a third sensor")
    add("set_placement_p8", cmd(0x85, b"\x06\x00\x08"), nack(6, 0x85, E_BAD_VALUE, 2),
        "SET_PLACEMENT P8 does not exist")
    add("read_offsets_sensor_255", cmd(0x86, b"\x07\xff"), nack(7, 0x86, E_BAD_VALUE, 1),
        "READ_OFFSETS: 0xFF (both) is only for SAVE_OFFSETS")
    add("write_offsets_short", cmd(0x87, b"\x08\x00" + b"\x01" * 21),
        nack(8, 0x87, E_BAD_LENGTH, 24), "WRITE_OFFSETS with 21 offset bytes")
    add("write_offsets_sensor_3", cmd(0x87, b"\x09\x03" + b"\x01" * 22),
        nack(9, 0x87, E_BAD_VALUE, 1), "WRITE_OFFSETS to sensor 3")
    add("save_offsets_sensor_2", cmd(0x88, b"\x0a\x02"), nack(10, 0x88, E_BAD_VALUE, 1),
        "SAVE_OFFSETS: only 0, 1 or 0xFF")
    add("reset_sensor_too_long", cmd(0x89, b"\x0b\x00\x00"), nack(11, 0x89, E_BAD_LENGTH, 2),
        "RESET_SENSOR with a byte too many")
    add("unknown_command", cmd(0x9F, b"\x0c"), nack(12, 0x9F, E_UNKNOWN_COMMAND, 0x9F),
        "type 0x9F is not a command")
    add("device_type_to_device", cmd(0x01, b"\x0d" + b"\x00" * 25),
        nack(13, 0x01, E_UNKNOWN_COMMAND, 0x01), "a SAMPLE sent to the device")
    add("version_2", cmd(0x81, b"\x0e", version=2), nack(14, 0x81, E_BAD_VERSION, 2),
        "a version-2 frame")
    good = frame(0x82, b"\x0f")
    bad_crc = good[:-1] + bytes([good[-1] ^ 0x01])
    add("bad_crc", wire(bad_crc), nack(0, 0, E_BAD_FRAME, 1), "START with its CRC corrupted")
    add("too_short", cobs_encode(b"\x01\x82") + b"\x00", nack(0, 0, E_BAD_FRAME, 2),
        "a 2-byte frame: no room for a CRC")
    add("cobs_overrun", bytes([0x05, 0x01, 0x82, 0x00]), nack(0, 0, E_BAD_FRAME, 2),
        "a COBS code byte promising more than the frame holds")
    add("oversize", bytes([0x11] * 300) + b"\x00", nack(0, 0, E_BAD_FRAME, 3),
        "300 bytes without a delimiter")
    add("run_258_decodes_to_257", frame_257_encoded() + b"\x00", nack(0, 0, E_BAD_FRAME, 3),
        "a 258-byte run that decodes to 257 bytes, one over EG_FRAME_MAX (SPEC 1.3 rule 2)")
    return v


def frame_257_encoded() -> bytes:
    """A 258-byte COBS run that decodes to a 257-byte frame with a valid CRC: code 0xFE,
    253 bytes, (the implied zero), code 0x04, 3 bytes. Only its size is wrong."""
    rng = random.Random(257)
    while True:
        head = bytes([VERSION, 0x7F]) + bytes(rng.randint(1, 255) for _ in range(251))
        fr = frame(0x7F, head[2:] + b"\x00" + bytes([rng.randint(1, 255)]))
        if len(fr) == 257 and fr.count(0) == 1 and fr[253] == 0:
            enc = cobs_encode(fr)
            assert len(enc) == 258 and cobs_decode(enc) == fr
            return enc


class RefDecoder:
    """SPEC.md section 1.3, the device-to-host side, as plainly as possible."""

    KNOWN_MIN = {T_SAMPLE: 26, T_STATUS: 35, T_IDENTIFY: 16, T_ACK: 2, T_NACK: 4}
    COUNTERS = ("frames", "crc_errors", "truncated", "oversize", "bad_version",
                "unknown_type", "malformed", "dropped_bytes")

    def __init__(self, synchronised: bool = True) -> None:
        self.c = dict.fromkeys(self.COUNTERS, 0)
        self.framing_dropped = 0
        self.synced = synchronised
        self.buf = bytearray()
        self.run_len = 0
        self.framed: list[str] = []     # frames that passed the framing rules (1-5)
        self.delivered: list[str] = []  # frames delivered as messages (rule 8)

    def feed(self, data: bytes) -> None:
        for b in data:
            if not self.synced:
                if b == 0:
                    self.synced = True  # the delimiter itself is not counted
                else:
                    self.c["dropped_bytes"] += 1
                    self.framing_dropped += 1
            elif b != 0:
                self.run_len += 1
                if len(self.buf) < ENCODED_MAX:
                    self.buf.append(b)
            else:
                self._end()

    @staticmethod
    def _identify_fits(b: bytes) -> bool:
        return len(b) >= 16 and b[15] <= 32 and len(b) >= 16 + b[15]

    @classmethod
    def _ack_fits(cls, cmd: int, r: bytes) -> bool:
        """SPEC 3.4: the result of IDENTIFY, GET_STATUS, READ/SAVE_OFFSETS must fit."""
        def offs(both_ok: bool) -> bool:
            if r and r[0] == 0xFF:
                return both_ok and len(r) >= 45
            return len(r) >= 23 and r[0] in (0, 1)
        return {0x81: lambda: cls._identify_fits(r), 0x8A: lambda: len(r) >= 35,
                0x86: lambda: offs(False), 0x88: lambda: offs(True)}.get(cmd, lambda: True)()

    def _drop(self, counter: str, n: int, framing: bool = True) -> None:
        self.c[counter] += 1
        self.c["dropped_bytes"] += n
        if framing:
            self.framing_dropped += n

    def _end(self) -> None:
        run, n = bytes(self.buf), self.run_len
        self.buf.clear()
        self.run_len = 0
        if n == 0:
            return
        if n > ENCODED_MAX:
            return self._drop("oversize", n)
        fr = cobs_decode(run)
        if fr is not None and len(fr) > FRAME_MAX:
            return self._drop("oversize", n)  # a 258-byte run can decode to 257 bytes
        if fr is None or len(fr) < 4:
            return self._drop("truncated", n)
        if crc16(fr[:-2]) != struct.unpack("<H", fr[-2:])[0]:
            return self._drop("crc_errors", n)
        if fr[0] != VERSION:
            return self._drop("bad_version", n)
        self.framed.append(fr.hex())
        ftype, body = fr[1], fr[2:-2]
        if ftype not in self.KNOWN_MIN:
            return self._drop("unknown_type", n, framing=False)
        if len(body) < self.KNOWN_MIN[ftype] or (
                ftype == T_IDENTIFY and not self._identify_fits(body)) or (
                ftype == T_ACK and not self._ack_fits(body[1], body[2:])):
            return self._drop("malformed", n, framing=False)
        self.c["frames"] += 1
        self.delivered.append(fr.hex())


def streams() -> list[dict]:
    rng = random.Random(2019)
    v = []
    s1 = frame(T_SAMPLE, sample_body({"seq": 1, "t_us": 10_000, "sensors": [
        {"quat": [16384, 0, 0, 0], "calib_stat": 0xFF, "flags": 1},
        {"quat": [11585, 11585, 0, 0], "calib_stat": 0xFF, "flags": 1}]}))
    s2 = frame(T_SAMPLE, sample_body({"seq": 2, "t_us": 20_000, "sensors": [
        {"quat": [16383, 100, -100, 7], "calib_stat": 0xFE, "flags": 1},
        {"quat": [11584, 11586, 1, -1], "calib_stat": 0xFF, "flags": 1}]}))
    st = frame(T_STATUS, status_body(STATUS))
    w1, w2 = wire(s1), wire(s2)

    def add(name: str, data: bytes, why: str, synchronised: bool = True) -> None:
        d = RefDecoder(synchronised)
        d.feed(data)
        v.append({"name": name, "description": why, "start_synchronised": synchronised,
                  "wire": data.hex(),
                  "expect": {"framed": d.framed, "delivered": d.delivered,
                             "counters": d.c, "framing_dropped_bytes": d.framing_dropped}})

    add("clean", w1 + w2 + wire(st), "three good frames")
    add("empty_frames", b"\x00\x00" + w1 + b"\x00\x00\x00" + w2, "lone delimiters are ignored")
    flipped = bytearray(w1)
    flipped[10] ^= 0x10
    add("bit_flip", bytes(flipped) + w2, "one flipped bit: the first frame fails its CRC")
    add("dropped_byte", w1[:12] + w1[13:] + w2, "a byte lost in the first frame")
    add("duplicated_byte", w1[:12] + w1[12:13] + w1[12:] + w2, "a byte received twice")
    cut = next(k for k in range(len(w1) - 1, 1, -1) if cobs_decode(w1[:k]) is None)
    add("cut_short", w1[:cut] + b"\x00" + w2, "the first frame cut off: its code byte overruns")
    add("cut_at_block_end", w1[:15] + b"\x00" + w2,
        "the first frame cut off at a COBS block boundary: it decodes, but fails its CRC")
    garbage = bytes(rng.randint(1, 255) for _ in range(40))
    add("garbage_between", w1 + garbage + b"\x00" + w2, "40 random non-zero bytes between frames")
    add("oversize", bytes([0x42] * 400) + b"\x00" + w1, "400 bytes without a delimiter")
    add("bad_version", wire(frame(T_SAMPLE, s1[2:-2], version=2)) + w2,
        "a version-2 frame is skipped and counted")
    add("unknown_type", wire(frame(0x42, b"hello")) + w2, "type 0x42 is skipped and counted")
    add("malformed_sample", wire(frame(T_SAMPLE, s1[2:22])) + w2,
        "a SAMPLE body of 20 bytes instead of 26")
    add("malformed_identify", wire(frame(T_IDENTIFY, identify_body(IDENT)[:15] + b"\x28abc")),
        "IDENTIFY claiming a 40-byte name")
    add("longer_body_accepted", wire(frame(T_SAMPLE, s1[2:-2] + b"\x01\x02")),
        "a SAMPLE with 2 bytes appended by a newer minor revision is delivered")
    add("too_short", cobs_encode(b"\x01\x01\x05") + b"\x00" + w1, "a 3-byte frame")
    add("max_length_unknown", wire(frame(0x7F, bytes(rng.randint(0, 255) for _ in range(252)))),
        "a frame of the maximum 256 bytes (unknown type 0x7F): it fits, then is skipped")
    add("one_over_max", wire(frame(0x7F, bytes([0x33] * 254))) + w1,
        "a 258-byte frame: its encoding exceeds 258 bytes, so it is oversize")
    add("misfit_acks", wire(frame(T_ACK, b"\x05\x81" + identify_body(IDENT)[:10]))
        + wire(frame(T_ACK, b"\x06\x8a" + status_body(STATUS)[:20]))
        + wire(frame(T_ACK, b"\x07\x86\x00" + bytes(range(1, 12))))
        + wire(frame(T_ACK, b"\x08\x88\xff" + bytes(range(1, 23))))
        + wire(frame(T_ACK, b"\x09\x82\x01\x02")) + w2,
        "ACKs whose result does not fit IDENTIFY, GET_STATUS, READ_OFFSETS, SAVE_OFFSETS are "
        "malformed (SPEC 3.4); a START ACK with 2 extra bytes is delivered")
    add("run_258_decodes_to_257", frame_257_encoded() + b"\x00" + w1,
        "a 258-byte run decoding to 257 bytes (CRC valid): oversize, one over the limit")
    add("unsynchronised_start", w1[7:] + w2, "joined mid-frame: bytes up to the first delimiter "
        "are dropped without an error count", synchronised=False)
    add("unsynchronised_clean", b"\x00" + w1, "a receiver that joined just before a delimiter",
        synchronised=False)
    return v


# ---- CAN (SPEC section 7) -------------------------------------------------------------

F_COMMAND, F_RESPONSE, F_QUAT_HAND, F_QUAT_FOREARM, F_TIME = 1, 2, 3, 4, 5
F_STATUS_GLOVE, F_STATUS_HAND, F_STATUS_FOREARM, F_IDENTIFY = 6, 7, 8, 9


def can_id(function: int, node: int) -> int:
    return function << 7 | node


def can_frame(function: int, node: int, data: bytes) -> dict:
    assert len(data) <= 8
    return {"id": can_id(function, node), "data": data.hex()}


def can_sample(f: dict, node: int) -> list[dict]:
    out = []
    for k, s in enumerate(f["sensors"]):
        w, x, y, z = s["quat"]
        if w < 0:
            w, x, y, z = -w, -x, -y, -z
        # -(-32768) does not fit an int16; the BNO055 never outputs it for a unit quaternion
        x, y, z = (max(-32768, min(32767, v)) for v in (x, y, z))
        out.append(can_frame(F_QUAT_HAND + k, node, struct.pack(
            "<3hBB", x, y, z, f["seq"] & 0xFF, s["flags"] & 0x0F)))
    out.append(can_frame(F_TIME, node, struct.pack(
        "<HIBB", f["seq"], f["t_us"], f["sensors"][0]["calib_stat"],
        f["sensors"][1]["calib_stat"])))
    return out


def can_status(f: dict, node: int) -> list[dict]:
    out = [can_frame(F_STATUS_GLOVE, node, struct.pack(
        "<IHBB", f["uptime_ms"], f["frames_dropped"] & 0xFFFF, f["rx_errors"] & 0xFF,
        f["streaming"]))]
    for k, s in enumerate(f["sensors"]):
        out.append(can_frame(F_STATUS_HAND + k, node, struct.pack(
            "<5BHB", s["sys_status"], s["sys_err"],
            (s["st_result"] & 0x0F) | (s["driver_state"] & 0x0F) << 4, s["opr_mode"],
            s["calib_stat"], s["i2c_errors"] & 0xFFFF, s["reinit_count"] & 0xFF)))
    return out


def can_identify(f: dict, node: int) -> list[dict]:
    name = f["board_name"].encode("ascii")
    h, fa = f["sensors"]
    pages = [
        bytes([0, *f["fw_version"], f["protocol_version"]]) + struct.pack("<H", f["rate_hz"])
        + bytes([f["node_id"]]),
        bytes([1, h["chip_id"]]) + struct.pack("<H", h["sw_rev"]) + bytes([h["placement"],
                                                                         len(name)]),
        bytes([2, fa["chip_id"]]) + struct.pack("<H", fa["sw_rev"]) + bytes([fa["placement"]]),
    ]
    for i in range(0, len(name), 7):
        pages.append(bytes([3 + i // 7]) + name[i:i + 7])
    return [can_frame(F_IDENTIFY, node, p.ljust(8, b"\x00")) for p in pages]


def can_command(name: str, f: dict, node: int) -> list[dict]:
    body = command_body(name, f)
    cmd = CMD[name]
    if name != "write_offsets":
        return [can_frame(F_COMMAND, node, bytes([cmd]) + body)]
    offs = bytes.fromhex(f["offsets"])
    return [can_frame(F_COMMAND, node, bytes([cmd, f["token"], f["sensor"], seg])
                      + offs[4 * seg:4 * seg + 4]) for seg in range(6)]


def can_ack_offsets(token: int, cmd: int, sensor: int, offs: bytes, node: int) -> list[dict]:
    return [can_frame(F_RESPONSE, node, bytes([T_ACK, token, cmd, sensor, seg])
                      + offs[3 * seg:3 * seg + 3]) for seg in range(8)]


def can_vectors() -> dict:
    node = 5
    msgs = {m["name"]: m for m in device_messages()}
    dev = []
    for m in device_messages():
        f = m["fields"]
        if m["type"] == "sample":
            frames = can_sample(f, node)
        elif m["type"] == "status":
            frames = can_status(f, node)
        elif m["type"] == "identify":
            frames = can_identify(f, node)
        elif m["type"] == "nack":
            if f["error"] == E_BAD_FRAME:
                continue  # no BAD_FRAME on CAN
            frames = [can_frame(F_RESPONSE, node, bytes([T_NACK, f["token"], f["command"],
                                                         f["error"], f["detail"]]))]
        elif m["type"] == "ack":
            res = bytes.fromhex(f["result"])
            head = can_frame(F_RESPONSE, node, bytes([T_ACK, f["token"], f["command"]]))
            if f["command"] == CMD["identify"]:
                frames = [head] + can_identify(IDENT, node)
            elif f["command"] == CMD["get_status"]:
                frames = [head] + can_status(STATUS, node)
            elif f["command"] in (CMD["read_offsets"], CMD["save_offsets"]):
                if res[0] == 0xFF:
                    frames = (can_ack_offsets(f["token"], f["command"], 0, res[1:23], node)
                              + can_ack_offsets(f["token"], f["command"], 1, res[23:45], node))
                else:
                    frames = can_ack_offsets(f["token"], f["command"], res[0], res[1:23], node)
            else:
                frames = [head]
        else:
            raise AssertionError(m["type"])
        dev.append({"name": m["name"], "type": m["type"], "fields": f, "node": node,
                    "frames": frames})
    host = [{"name": c["name"], "command": c["command"], "fields": c["fields"], "node": node,
             "frames": can_command(c["command"], c["fields"], node)} for c in host_commands()]
    # the reconstruction of w, as SPEC 7.2 gives it, for the sample vectors
    for d in dev:
        if d["type"] == "sample":
            rec = []
            for s in d["fields"]["sensors"]:
                w, x, y, z = s["quat"]
                if w < 0:
                    w, x, y, z = -w, -x, -y, -z
                x, y, z = (max(-32768, min(32767, v)) for v in (x, y, z))
                if not s["flags"] & 1:  # SPEC 7.2: VALID clear, all four are 0
                    rec.append([0, 0, 0, 0])
                    continue
                rec.append([round(max(0, 16384**2 - x * x - y * y - z * z) ** 0.5), x, y, z])
            d["decoded_quats"] = rec
    invalid = [
        {"name": "dlc_too_short_for_set_rate", "frame": can_frame(F_COMMAND, node,
                                                                  bytes([0x84, 1, 100])),
         "response": can_frame(F_RESPONSE, node, bytes([T_NACK, 1, 0x84, E_BAD_LENGTH, 4]))},
        {"name": "unknown_command", "frame": can_frame(F_COMMAND, node, bytes([0x9F, 2])),
         "response": can_frame(F_RESPONSE, node, bytes([T_NACK, 2, 0x9F, E_UNKNOWN_COMMAND,
                                                        0x9F]))},
        {"name": "set_rate_zero", "frame": can_frame(F_COMMAND, node, bytes([0x84, 3, 0, 0])),
         "response": can_frame(F_RESPONSE, node, bytes([T_NACK, 3, 0x84, E_BAD_VALUE, 1]))},
        {"name": "write_offsets_segment_out_of_order",
         "frame": can_frame(F_COMMAND, node, bytes([0x87, 4, 0, 2, 1, 2, 3, 4])),
         "response": can_frame(F_RESPONSE, node, bytes([T_NACK, 4, 0x87, E_BAD_VALUE, 3]))},
        {"name": "empty_command", "frame": can_frame(F_COMMAND, node, b""),
         "response": can_frame(F_RESPONSE, node, bytes([T_NACK, 0, 0, E_BAD_LENGTH, 2]))},
    ]
    del msgs

    def seg(token: int, sensor: int, k: int) -> dict:
        return can_frame(F_COMMAND, node, bytes([0x87, token, sensor, k, 1, 2, 3, 4])[
            : 6 if k == 5 else 8])

    def resp(*b: int) -> dict:
        return can_frame(F_RESPONSE, node, bytes(b))
    # SPEC 7.4 "Segmented commands": the frames sent and every RESPONSE the glove answers
    segmented = [
        {"name": "invalid_sensor_one_nack", "frames": [seg(40, 2, k) for k in range(6)],
         "responses": [resp(T_NACK, 40, 0x87, E_BAD_VALUE, 1)]},
        {"name": "token_change_mid_sequence",
         "frames": [seg(41, 0, 0), seg(41, 0, 1)] + [seg(42, 0, k) for k in range(6)]
         + [seg(41, 0, 2)],
         "responses": [resp(T_NACK, 41, 0x87, E_BAD_VALUE, 3), resp(T_ACK, 42, 0x87)]},
        {"name": "repeated_segment_0_restarts",
         "frames": [seg(43, 1, 0), seg(43, 1, 1)] + [seg(43, 1, k) for k in range(6)],
         "responses": [resp(T_ACK, 43, 0x87)]},
        {"name": "out_of_order_then_ignored",
         "frames": [seg(44, 0, 0)] + [seg(44, 0, k) for k in range(2, 6)],
         "responses": [resp(T_NACK, 44, 0x87, E_BAD_VALUE, 3)]},
    ]
    return {"node": node, "device_to_host": dev, "host_to_device": host,
            "invalid_commands": invalid, "segmented_sequences": segmented}


# ---- sensor flags through a recovery and a reset (SPEC 3.1, 3.2) -----------------------

F_VALID, F_FAULT, F_RESET_SEEN, F_CONFIGURING = 0x01, 0x02, 0x04, 0x08
DS_POWER_ON, DS_PROBING, DS_CONFIGURING, DS_WAIT_FUSION, DS_RUNNING, DS_BACKOFF = 1, 2, 3, 4, 5, 6


def flags_of(step: dict, was_fault: bool) -> int:
    """SPEC 3.1 "FAULT and CONFIGURING", read literally. FAULT: backing off (driver_state
    6), the last transfer failed, or probing a chip that had failed (the previous period
    was FAULT) and has not answered yet. CONFIGURING: otherwise while (re)initialising
    (driver_state 1-4). VALID: read this period from a sensor in fusion. RESET_SEEN: the
    one SAMPLE after a reset event. Never FAULT and CONFIGURING together."""
    ds = step["driver_state"]
    fault = ds == DS_BACKOFF or step["transfer_failed"] or (was_fault and ds == DS_PROBING)
    f = F_VALID if ds == DS_RUNNING and step["read_valid"] else 0
    f |= F_RESET_SEEN if step["reset_seen"] else 0
    if fault:
        f |= F_FAULT
    elif ds in (DS_POWER_ON, DS_PROBING, DS_CONFIGURING, DS_WAIT_FUSION):
        f |= F_CONFIGURING
    return f


def phase_of(flags: int) -> str:
    """The host's reading of one sensor's flags: F(AULT), C(ONFIGURING), V(ALID), N(one)."""
    if flags & F_FAULT:
        return "F"
    if flags & F_CONFIGURING:
        return "C"
    return "V" if flags & F_VALID else "N"


def sensor_flags_vectors() -> dict:
    def st(ds: int, failed: bool = False, valid: bool = False, reset: bool = False) -> dict:
        return {"driver_state": ds, "transfer_failed": failed, "read_valid": valid,
                "reset_seen": reset}

    run = st(DS_RUNNING, valid=True)
    first_read = st(DS_RUNNING)  # fusion started, no usable quaternion yet
    reinit = [st(DS_CONFIGURING), st(DS_WAIT_FUSION), st(DS_WAIT_FUSION)]
    cases = [
        ("recovery_after_nack", "nack",
         "the hand NACKs for a while, then answers again: FAULT while reads fail, backing "
         "off and probing, CONFIGURING while re-initialised, then VALID; the chip kept its "
         "state, so no RESET_SEEN",
         [run, run, st(DS_RUNNING, failed=True), st(DS_BACKOFF), st(DS_BACKOFF),
          st(DS_PROBING, failed=True), st(DS_PROBING), st(DS_PROBING, failed=True),
          st(DS_BACKOFF), st(DS_PROBING)] + reinit + [first_read, first_read, run, run]),
        ("replug_after_unplug", "unplug",
         "the hand loses power and comes back: FAULT, then the probe finds a chip that "
         "rebooted (not in NDOF): RESET_SEEN once, with CONFIGURING, then VALID",
         [run, run, st(DS_RUNNING, failed=True), st(DS_BACKOFF), st(DS_PROBING, failed=True),
          st(DS_BACKOFF), st(DS_PROBING), st(DS_CONFIGURING, reset=True)] + reinit[1:]
         + [first_read, run, run]),
        ("commanded_reset", "reset_sensor",
         "RESET_SENSOR on the hand: CONFIGURING (never FAULT) while it enters CONFIG, "
         "reboots and is re-initialised, RESET_SEEN in exactly one SAMPLE, then VALID",
         [run, run, st(DS_CONFIGURING), st(DS_POWER_ON, reset=True), st(DS_POWER_ON),
          st(DS_POWER_ON), st(DS_PROBING)] + reinit + [first_read, run, run]),
    ]
    out = []
    for name, scenario, why, shared in cases:
        steps = [dict(x) for x in shared]
        was_fault = False
        wire_bytes = b""
        messages = []
        prev_ds = None
        i2c_errors = backoffs = 0
        for k, step in enumerate(steps):
            f = flags_of(step, was_fault)
            was_fault = bool(f & F_FAULT)
            step["flags"] = f
            i2c_errors += step["transfer_failed"]
            ds = step["driver_state"]
            if ds != prev_ds:  # a STATUS wherever the hand's driver_state changes
                backoffs += ds == DS_BACKOFF
                stat = json.loads(json.dumps(STATUS))
                stat.update(uptime_ms=60_000 + 10 * k, rx_errors=0, nacks_suppressed=0)
                fusing = ds in (DS_WAIT_FUSION, DS_RUNNING)
                stat["sensors"][0].update(
                    sys_status=5 if ds == DS_RUNNING else 0, opr_mode=0x0C if fusing else 0,
                    calib_stat=0xFF if ds == DS_RUNNING else 0, driver_state=ds,
                    i2c_errors=i2c_errors, backoff_count=backoffs)
                stat["sensors"][1] = dict(STATUS["sensors"][0])
                wire_bytes += wire(frame(T_STATUS, status_body(stat)))
                messages.append({"type": "status", "driver_state": [ds, DS_RUNNING]})
                prev_ds = ds
            valid = f & F_VALID
            smp = {"seq": 1000 + k, "t_us": 60_000_000 + 10_000 * k, "sensors": [
                {"quat": [16384, 0, 0, 0] if valid else [0, 0, 0, 0],
                 "calib_stat": 0xFF if valid else 0, "flags": f},
                {"quat": [16384, 0, 0, 0], "calib_stat": 0xFF, "flags": F_VALID}]}
            wire_bytes += wire(frame(T_SAMPLE, sample_body(smp)))
            messages.append({"type": "sample", "seq": smp["seq"], "flags": [f, F_VALID]})
        phases = ""
        for step in steps:
            p = phase_of(step["flags"])
            if not phases or phases[-1] != p:
                phases += p
        resets = [phase_of(s["flags"]) for s in steps if s["flags"] & F_RESET_SEEN]
        assert all(not (s["flags"] & F_FAULT and s["flags"] & F_CONFIGURING) for s in steps)
        out.append({"name": name, "description": why, "scenario": scenario, "sensor": 0,
                    "steps": steps, "wire": wire_bytes.hex(), "messages": messages,
                    "expect": {"phases": phases, "reset_seen_samples": len(resets),
                               "reset_seen_phase": resets[0] if resets else ""}})
    return {"description": "SAMPLE flags of the hand sensor period by period (steps: what "
                           "its driver did; flags: what SPEC 3.1 says the SAMPLE carries), "
                           "the STATUS and SAMPLE frames a host sees, and the phases "
                           "(runs of F=FAULT, C=CONFIGURING, V=VALID, N=none) they make. "
                           "scenario names the fault a device test injects to see the same "
                           "phases: nack, unplug (then replug), reset_sensor (the command).",
            "sequences": out}


def cobs_vectors() -> list[dict]:
    nz254 = bytes(range(1, 255))
    cases = {
        "empty": b"", "one_zero": b"\x00", "two_zeros": b"\x00\x00",
        "zero_in_middle": b"\x11\x22\x00\x33", "zeros_at_end": b"\x11\x00\x00\x00",
        "zeros_at_both_ends": b"\x00\x11\x22\x00", "no_zeros": b"\x11\x22\x33\x44",
        "run_253": bytes(range(1, 254)), "run_254": nz254, "run_254_then_zero": nz254 + b"\x00",
        "zero_then_run_254": b"\x00" + nz254, "run_255": nz254 + b"\xff",
        "run_508": nz254 + nz254,
        "max_256_nonzero": bytes((i % 255) + 1 for i in range(256)),
        "max_256_zeros_both_ends": b"\x00" + bytes((i % 255) + 1 for i in range(254)) + b"\x00",
        "max_256_all_zero": bytes(256),
    }
    out = []
    for name, data in cases.items():
        enc = cobs_encode(data)
        assert cobs_decode(enc) == data, name
        assert 0 not in enc, name
        out.append({"name": name, "decoded": data.hex(), "encoded": enc.hex()})
    return out


def crc_vectors() -> list[dict]:
    cases = [b"123456789", b"", b"\x00", b"\xff\xff", bytes(range(256)), b"\x01\x01"]
    return [{"input": c.hex(), "crc": crc16(c)} for c in cases]


def build() -> dict[str, object]:
    assert crc16(b"123456789") == 0x29B1
    return {
        "crc.json": {"algorithm": "CRC-16/IBM-3740", "poly": 0x1021, "init": 0xFFFF,
                     "refin": False, "refout": False, "xorout": 0, "check": 0x29B1,
                     "vectors": crc_vectors()},
        "cobs.json": {"vectors": cobs_vectors()},
        "messages.json": {"protocol_version": VERSION, "device_to_host": device_messages(),
                          "host_to_device": host_commands()},
        "invalid_commands.json": {"vectors": invalid_commands()},
        "streams.json": {"vectors": streams()},
        "can.json": can_vectors(),
        "sensor_flags.json": sensor_flags_vectors(),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare instead of writing")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "vectors")
    a = ap.parse_args()
    bad = 0
    for name, content in build().items():
        text = json.dumps(content, indent=1) + "\n"
        path = a.out / name
        if a.check:
            if not path.exists() or path.read_text() != text:
                print(f"{path}: differs from gen_vectors.py", file=sys.stderr)
                bad = 1
        else:
            path.write_text(text)
    return bad


if __name__ == "__main__":
    sys.exit(main())
