"""Device-to-host messages of SPEC section 3 as frozen dataclasses, with their body
parsers (``parse_*``) and encoders (``.body()``, used by fakes, tests and round trips).

Field names are those of SPEC.md (and of vectors/messages.json). Parsers accept a body
longer than they know (SPEC 1.3 extensibility) and raise :class:`MalformedError` for a
body shorter than its fixed part or contradicting its own lengths.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

import numpy as np

from .framing import encode_frame, wire


class MalformedError(ValueError):
    """A known message type whose body is too short or inconsistent (SPEC 1.3 rule 7)."""


class MsgType(enum.IntEnum):
    SAMPLE = 0x01
    STATUS = 0x02
    IDENTIFY = 0x03
    ACK = 0x04
    NACK = 0x05


class ErrorCode(enum.IntEnum):
    """NACK ``error`` values (SPEC 3.5)."""

    BAD_FRAME = 1
    BAD_VERSION = 2
    UNKNOWN_COMMAND = 3
    BAD_LENGTH = 4
    BAD_VALUE = 5
    SENSOR_UNAVAILABLE = 6
    BUSY = 7
    STORAGE_FAILED = 8


class BadFrameDetail(enum.IntEnum):
    CRC = 1
    TRUNCATED = 2
    OVERSIZE = 3


class Flag(enum.IntFlag):
    """Per-sensor SAMPLE flags (SPEC 3.1); bits 4-7 are reserved."""

    VALID = 0x01
    FAULT = 0x02
    RESET_SEEN = 0x04
    CONFIGURING = 0x08


class Sensor(enum.IntEnum):
    HAND = 0
    FOREARM = 1


SENSOR_BOTH = 0xFF
OFFSETS_LEN = 22
SAMPLE_BODY_LEN = 26
STATUS_BODY_LEN = 35  # the minimum (SPEC 1.0); 1.4 appends STATUS_EXT
IDENTIFY_BODY_MIN = 16
NAME_MAX = 32
QUAT_ONE = 16384  # 2^14: 1.0 in the BNO055 quaternion registers


# --------------------------------------------------------------------------- SAMPLE

@dataclass(frozen=True, slots=True)
class SampleSensor:
    """One sensor block of a SAMPLE, raw as on the wire."""

    quat: tuple[int, int, int, int]  # w, x, y, z; 1.0 = 16384
    calib_stat: int
    flags: int


# One SAMPLE body layout (SPEC 3.1) for both readers: ``struct`` for one body, the numpy
# dtype for a block of bodies (parse_samples), so the two cannot disagree on a field.
SAMPLE_LAYOUT = (("seq", "H"), ("t_us", "I"),
                 ("hand_quat", "4h"), ("hand_calib", "B"), ("hand_flags", "B"),
                 ("forearm_quat", "4h"), ("forearm_calib", "B"), ("forearm_flags", "B"))
_SAMPLE = struct.Struct("<" + "".join(code for _, code in SAMPLE_LAYOUT))
SAMPLE_DTYPE = np.dtype([(name, "<" + code[-1], (int(code[:-1]),)) if len(code) > 1
                         else (name, "<" + code) for name, code in SAMPLE_LAYOUT])
assert SAMPLE_DTYPE.itemsize == _SAMPLE.size


@dataclass(frozen=True, slots=True)
class Sample:
    seq: int
    t_us: int
    sensors: tuple[SampleSensor, SampleSensor]  # hand, forearm

    @property
    def hand(self) -> SampleSensor:
        return self.sensors[0]

    @property
    def forearm(self) -> SampleSensor:
        return self.sensors[1]

    def body(self) -> bytes:
        h, f = self.sensors
        return _SAMPLE.pack(self.seq, self.t_us, *h.quat, h.calib_stat, h.flags,
                            *f.quat, f.calib_stat, f.flags)


# The per-sample hot path builds these frozen objects through their slot descriptors: the
# same classes and values as calling them, without the frozen __init__'s object.__setattr__
# round trips (a third of a sample's decode when profiled). Only for classes without
# __post_init__ checks; tests/protocol compares both ways of building.
_new = object.__new__
_SS_QUAT, _SS_CALIB, _SS_FLAGS = (SampleSensor.quat.__set__,  # type: ignore[attr-defined]
                                  SampleSensor.calib_stat.__set__,  # type: ignore[attr-defined]
                                  SampleSensor.flags.__set__)  # type: ignore[attr-defined]
_S_SEQ, _S_T, _S_SENSORS = (Sample.seq.__set__, Sample.t_us.__set__,  # type: ignore[attr-defined]
                            Sample.sensors.__set__)  # type: ignore[attr-defined]


def _sensor(quat: tuple[int, int, int, int], calib_stat: int, flags: int) -> SampleSensor:
    o = _new(SampleSensor)
    _SS_QUAT(o, quat)
    _SS_CALIB(o, calib_stat)
    _SS_FLAGS(o, flags)
    return o


def parse_sample(body: bytes) -> Sample:
    if len(body) < SAMPLE_BODY_LEN:
        raise MalformedError(f"SAMPLE body of {len(body)} bytes, needs {SAMPLE_BODY_LEN}")
    (seq, t_us, hw, hx, hy, hz, hc, hf, fw, fx, fy, fz, fc, ff) = _SAMPLE.unpack_from(body)
    o = _new(Sample)
    _S_SEQ(o, seq)
    _S_T(o, t_us)
    _S_SENSORS(o, (_sensor((hw, hx, hy, hz), hc, hf), _sensor((fw, fx, fy, fz), fc, ff)))
    return o


def parse_samples(bodies: list[bytes]) -> np.ndarray:
    """SAMPLE bodies (each already checked to hold ``SAMPLE_BODY_LEN`` bytes, as
    parse_sample checks) as one ``SAMPLE_DTYPE`` array: the block path's fields, read by
    one ``np.frombuffer`` instead of an object per sample. A longer body's extra bytes
    are ignored, as parse_sample ignores them (SPEC 1.3)."""
    joined = b"".join(bodies)
    if len(joined) != len(bodies) * SAMPLE_BODY_LEN:  # a longer body among them
        joined = b"".join(b[:SAMPLE_BODY_LEN] for b in bodies)
    return np.frombuffer(joined, dtype=SAMPLE_DTYPE)


def sample_from_row(row: np.void) -> Sample:
    """One row of a :func:`parse_samples` block as the Sample parse_sample gives."""
    return parse_sample(row.tobytes())


# --------------------------------------------------------------------------- STATUS

_STATUS_HEAD = struct.Struct("<IIHB")
_SENSOR_STATUS = struct.Struct("<6BIH")
# SPEC 1.4, appended after the 35 bytes of 1.0: per sensor backoff_count u16 + health u8,
# then clock_source u8. A 1.0 body decodes with these at 0.
_STATUS_EXT = struct.Struct("<HBHBB")
# 42 bytes: the health fields without nacks_suppressed (an intermediate 1.4 build, SPEC 3.2)
STATUS_BODY_LEN_HEALTH = STATUS_BODY_LEN + _STATUS_EXT.size
STATUS_BODY_LEN_1_4 = STATUS_BODY_LEN_HEALTH + 2  # + nacks_suppressed (u16)


class SensorHealth(enum.IntFlag):
    """SPEC 1.4 sensor ``health`` bits (STATUS and IDENTIFY)."""

    POWER_CYCLE_NEEDED = 0x01  # reached once, silent for 3 s despite bus recovery
    PERSISTENT_ERROR = 0x02  # answers but refuses fusion (system error): backing off
    RESET_FAILED = 0x04  # the last RESET_SENSOR did not reset the chip
    VERIFY_FAILED = 0x08  # the read-back of the written configuration differed


class ClockSource(enum.IntEnum):
    """SPEC 1.4 ``clock_source`` (STATUS and IDENTIFY)."""

    NOT_REPORTED = 0
    HSE = 1
    HSI = 2
    HSI_HSE_FAILED = 3  # did not start, or stopped while running (CSS)


@dataclass(frozen=True, slots=True)
class SensorStatus:
    sys_status: int
    sys_err: int
    st_result: int
    opr_mode: int
    calib_stat: int
    driver_state: int
    i2c_errors: int
    reinit_count: int
    backoff_count: int = 0  # SPEC 1.4
    health: int = 0  # SPEC 1.4: SensorHealth bits


class DriverState(enum.IntEnum):
    OFF = 0
    POWER_ON_WAIT = 1
    PROBING = 2
    CONFIGURING = 3
    WAITING_FOR_FUSION = 4
    RUNNING = 5
    BACKING_OFF = 6


@dataclass(frozen=True, slots=True)
class Status:
    uptime_ms: int
    frames_dropped: int
    rx_errors: int
    streaming: int
    sensors: tuple[SensorStatus, SensorStatus]
    clock_source: int = 0  # SPEC 1.4: ClockSource
    #: BAD_FRAME NACKs the device rate-limited away (SPEC 1.4); None before 1.4
    nacks_suppressed: int | None = None

    def body(self) -> bytes:
        b = _STATUS_HEAD.pack(self.uptime_ms, self.frames_dropped, self.rx_errors,
                              self.streaming)
        for s in self.sensors:
            b += _SENSOR_STATUS.pack(s.sys_status, s.sys_err, s.st_result, s.opr_mode,
                                     s.calib_stat, s.driver_state, s.i2c_errors,
                                     s.reinit_count)
        h, f = self.sensors
        b += _STATUS_EXT.pack(h.backoff_count, h.health, f.backoff_count, f.health,
                              self.clock_source)
        if self.nacks_suppressed is not None:
            b += struct.pack("<H", self.nacks_suppressed)
        return b


def parse_status(body: bytes) -> Status:
    if len(body) < STATUS_BODY_LEN:
        raise MalformedError(f"STATUS body of {len(body)} bytes, needs {STATUS_BODY_LEN}")
    head = _STATUS_HEAD.unpack_from(body, 0)
    hb = hh = fb = fh = clock = 0
    if len(body) >= STATUS_BODY_LEN_HEALTH:
        hb, hh, fb, fh, clock = _STATUS_EXT.unpack_from(body, STATUS_BODY_LEN)
    sensors = (SensorStatus(*_SENSOR_STATUS.unpack_from(body, 11), hb, hh),
               SensorStatus(*_SENSOR_STATUS.unpack_from(body, 23), fb, fh))
    suppressed = (struct.unpack_from("<H", body, STATUS_BODY_LEN_HEALTH)[0]
                  if len(body) >= STATUS_BODY_LEN_1_4 else None)
    return Status(*head, sensors, clock, suppressed)


# --------------------------------------------------------------------------- IDENTIFY

_IDENT_HEAD = struct.Struct("<3BBHB")
_SENSOR_INFO = struct.Struct("<BHB")


@dataclass(frozen=True, slots=True)
class SensorInfo:
    chip_id: int
    sw_rev: int
    placement: int
    health: int = 0  # SPEC 1.4: SensorHealth bits


@dataclass(frozen=True, slots=True)
class Identify:
    fw_version: tuple[int, int, int]
    protocol_version: int
    rate_hz: int
    node_id: int
    sensors: tuple[SensorInfo, SensorInfo]
    board_name: str
    clock_source: int = 0  # SPEC 1.4: ClockSource

    def body(self) -> bytes:
        name = self.board_name.encode("ascii")
        if len(name) > NAME_MAX:
            raise ValueError("board name longer than 32 bytes")
        b = _IDENT_HEAD.pack(*self.fw_version, self.protocol_version, self.rate_hz,
                             self.node_id)
        for s in self.sensors:
            b += _SENSOR_INFO.pack(s.chip_id, s.sw_rev, s.placement)
        ext = bytes((self.sensors[0].health, self.sensors[1].health, self.clock_source))
        return b + bytes((len(name),)) + name + ext  # SPEC 1.4: ext after the name


def parse_identify(body: bytes) -> Identify:
    if len(body) < IDENTIFY_BODY_MIN:
        raise MalformedError(f"IDENTIFY body of {len(body)} bytes, needs {IDENTIFY_BODY_MIN}")
    n = body[15]
    if n > NAME_MAX or len(body) < IDENTIFY_BODY_MIN + n:
        raise MalformedError(f"IDENTIFY name_len {n} does not fit its body of {len(body)}")
    ma, mi, pa, proto, rate, node = _IDENT_HEAD.unpack_from(body, 0)
    ext = body[16 + n : 16 + n + 3]
    hh, fh, clock = (ext[0], ext[1], ext[2]) if len(ext) == 3 else (0, 0, 0)  # SPEC 1.4
    sensors = (SensorInfo(*_SENSOR_INFO.unpack_from(body, 7), hh),
               SensorInfo(*_SENSOR_INFO.unpack_from(body, 11), fh))
    # SPEC says ASCII; a non-ASCII byte must not make the frame undeliverable.
    name = body[16 : 16 + n].decode("ascii", errors="replace")
    return Identify((ma, mi, pa), proto, rate, node, sensors, name, clock)


# --------------------------------------------------------------------------- offsets

_OFFSETS = struct.Struct("<11h")
OFFSET_FIELDS = ("acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z",
                 "gyr_x", "gyr_y", "gyr_z", "acc_radius", "mag_radius")


@dataclass(frozen=True, slots=True)
class Offsets:
    """The 22 BNO055 offset bytes (registers 0x55..0x6A) as 11 signed 16-bit values."""

    acc_x: int
    acc_y: int
    acc_z: int
    mag_x: int
    mag_y: int
    mag_z: int
    gyr_x: int
    gyr_y: int
    gyr_z: int
    acc_radius: int
    mag_radius: int

    def to_bytes(self) -> bytes:
        return _OFFSETS.pack(*(getattr(self, f) for f in OFFSET_FIELDS))

    @classmethod
    def from_bytes(cls, data: bytes) -> Offsets:
        if len(data) != OFFSETS_LEN:
            raise ValueError(f"offsets are {OFFSETS_LEN} bytes, got {len(data)}")
        return cls(*_OFFSETS.unpack(data))

    def as_dict(self) -> dict[str, int]:
        return {f: getattr(self, f) for f in OFFSET_FIELDS}


# --------------------------------------------------------------------------- ACK / NACK

@dataclass(frozen=True, slots=True)
class Ack:
    token: int
    command: int
    result: bytes

    def body(self) -> bytes:
        return bytes((self.token, self.command)) + self.result

    # Typed views of ``result`` (SPEC 3.4); each raises MalformedError if it does not fit.
    def identify(self) -> Identify:
        return parse_identify(self.result)

    def status(self) -> Status:
        return parse_status(self.result)

    def offsets(self) -> dict[Sensor, Offsets]:
        """READ_OFFSETS / SAVE_OFFSETS result: ``{sensor: Offsets}``."""
        r = self.result
        if len(r) >= 1 + 2 * OFFSETS_LEN and r[0] == SENSOR_BOTH:
            return {Sensor.HAND: Offsets.from_bytes(r[1:23]),
                    Sensor.FOREARM: Offsets.from_bytes(r[23:45])}
        if len(r) >= 1 + OFFSETS_LEN and r[0] in (0, 1):
            return {Sensor(r[0]): Offsets.from_bytes(r[1:23])}
        raise MalformedError(f"offsets result of {len(r)} bytes: {r[:4].hex()}...")


@dataclass(frozen=True, slots=True)
class Nack:
    token: int
    command: int
    error: int
    detail: int

    @property
    def error_name(self) -> str:
        try:
            return ErrorCode(self.error).name
        except ValueError:
            return f"ERROR_{self.error}"

    def body(self) -> bytes:
        return bytes((self.token, self.command, self.error, self.detail))


def _offsets_result_fits(r: bytes) -> bool:
    if r and r[0] == SENSOR_BOTH:
        return len(r) >= 1 + 2 * OFFSETS_LEN
    return len(r) >= 1 + OFFSETS_LEN and r[0] in (Sensor.HAND, Sensor.FOREARM)


def parse_ack(body: bytes) -> Ack:
    """SPEC 3.4 and 1.3 rule 7: an ACK whose result does not fit its command (an IDENTIFY
    or STATUS body, sensor + offsets) contradicts its own lengths: malformed, not
    delivered. Results of other (or future) commands are not checked."""
    if len(body) < 2:
        raise MalformedError(f"ACK body of {len(body)} bytes, needs 2")
    cmd, r = body[1], bytes(body[2:])
    if cmd == 0x81:  # IDENTIFY
        parse_identify(r)
    elif cmd == 0x8A and len(r) < STATUS_BODY_LEN:  # GET_STATUS
        raise MalformedError(f"GET_STATUS ACK result of {len(r)} bytes, needs "
                             f"{STATUS_BODY_LEN}")
    elif cmd == 0x86 and not (_offsets_result_fits(r) and r[0] != SENSOR_BOTH):
        raise MalformedError(f"READ_OFFSETS ACK result {r[:2].hex()}.. of {len(r)} bytes")
    elif cmd == 0x88 and not _offsets_result_fits(r):
        raise MalformedError(f"SAVE_OFFSETS ACK result {r[:2].hex()}.. of {len(r)} bytes")
    return Ack(body[0], cmd, r)


def parse_nack(body: bytes) -> Nack:
    if len(body) < 4:
        raise MalformedError(f"NACK body of {len(body)} bytes, needs 4")
    return Nack(body[0], body[1], body[2], body[3])


Message = Sample | Status | Identify | Ack | Nack

PARSERS = {
    MsgType.SAMPLE: parse_sample,
    MsgType.STATUS: parse_status,
    MsgType.IDENTIFY: parse_identify,
    MsgType.ACK: parse_ack,
    MsgType.NACK: parse_nack,
}
_TYPE_OF = {Sample: MsgType.SAMPLE, Status: MsgType.STATUS, Identify: MsgType.IDENTIFY,
            Ack: MsgType.ACK, Nack: MsgType.NACK}


def message_type(msg: Message) -> MsgType:
    return _TYPE_OF[type(msg)]


def encode_message(msg: Message) -> bytes:
    """The wire bytes of a device-to-host message (for fakes, tests and recordings)."""
    return wire(encode_frame(_TYPE_OF[type(msg)], msg.body()))
