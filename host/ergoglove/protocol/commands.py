"""Host-to-device commands of SPEC section 4: an encoder, and the device's validation
order (used by the fake device in tests and to check vectors/invalid_commands.json).
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from .framing import VERSION, encode_frame, wire
from .messages import OFFSETS_LEN, SENSOR_BOTH, ErrorCode, Nack, Offsets


class Cmd(enum.IntEnum):
    IDENTIFY = 0x81
    START = 0x82
    STOP = 0x83
    SET_RATE = 0x84
    SET_PLACEMENT = 0x85
    READ_OFFSETS = 0x86
    WRITE_OFFSETS = 0x87
    SAVE_OFFSETS = 0x88
    RESET_SENSOR = 0x89
    GET_STATUS = 0x8A


#: exact body length (token included) of each command
BODY_LEN: dict[Cmd, int] = {
    Cmd.IDENTIFY: 1, Cmd.START: 1, Cmd.STOP: 1, Cmd.SET_RATE: 3, Cmd.SET_PLACEMENT: 3,
    Cmd.READ_OFFSETS: 2, Cmd.WRITE_OFFSETS: 24, Cmd.SAVE_OFFSETS: 2, Cmd.RESET_SENSOR: 2,
    Cmd.GET_STATUS: 1,
}
RATE_MIN_HZ, RATE_MAX_HZ = 1, 100
PLACEMENT_MAX = 7


@dataclass(frozen=True, slots=True)
class Command:
    """One command: its type, token and the body bytes after the token."""

    cmd: Cmd
    token: int
    args: bytes = b""

    def body(self) -> bytes:
        return bytes((self.token,)) + self.args

    def frame(self) -> bytes:
        return encode_frame(self.cmd, self.body())

    def wire(self) -> bytes:
        return wire(self.frame())

    # -- constructors; they validate so that a host never sends a command it knows is bad
    @classmethod
    def identify(cls, token: int) -> Command:
        return cls(Cmd.IDENTIFY, _token(token))

    @classmethod
    def start(cls, token: int) -> Command:
        return cls(Cmd.START, _token(token))

    @classmethod
    def stop(cls, token: int) -> Command:
        return cls(Cmd.STOP, _token(token))

    @classmethod
    def get_status(cls, token: int) -> Command:
        return cls(Cmd.GET_STATUS, _token(token))

    @classmethod
    def set_rate(cls, token: int, rate_hz: int) -> Command:
        if not RATE_MIN_HZ <= rate_hz <= RATE_MAX_HZ:
            raise ValueError(f"rate must be {RATE_MIN_HZ}-{RATE_MAX_HZ} Hz, got {rate_hz}")
        return cls(Cmd.SET_RATE, _token(token), struct.pack("<H", rate_hz))

    @classmethod
    def set_placement(cls, token: int, sensor: int, placement: int) -> Command:
        if not 0 <= placement <= PLACEMENT_MAX:
            raise ValueError(f"placement must be 0-{PLACEMENT_MAX}, got {placement}")
        return cls(Cmd.SET_PLACEMENT, _token(token), bytes((_sensor(sensor), placement)))

    @classmethod
    def read_offsets(cls, token: int, sensor: int) -> Command:
        return cls(Cmd.READ_OFFSETS, _token(token), bytes((_sensor(sensor),)))

    @classmethod
    def write_offsets(cls, token: int, sensor: int, offsets: Offsets | bytes) -> Command:
        raw = offsets.to_bytes() if isinstance(offsets, Offsets) else bytes(offsets)
        if len(raw) != OFFSETS_LEN:
            raise ValueError(f"offsets are {OFFSETS_LEN} bytes, got {len(raw)}")
        return cls(Cmd.WRITE_OFFSETS, _token(token), bytes((_sensor(sensor),)) + raw)

    @classmethod
    def save_offsets(cls, token: int, sensor: int) -> Command:
        s = sensor if sensor == SENSOR_BOTH else _sensor(sensor)
        return cls(Cmd.SAVE_OFFSETS, _token(token), bytes((s,)))

    @classmethod
    def reset_sensor(cls, token: int, sensor: int) -> Command:
        return cls(Cmd.RESET_SENSOR, _token(token), bytes((_sensor(sensor),)))

    @property
    def sensor(self) -> int | None:
        """The sensor index this command addresses, if any."""
        if self.cmd in (Cmd.SET_PLACEMENT, Cmd.READ_OFFSETS, Cmd.WRITE_OFFSETS,
                        Cmd.SAVE_OFFSETS, Cmd.RESET_SENSOR):
            return self.args[0]
        return None


def _token(token: int) -> int:
    if not 1 <= token <= 255:
        raise ValueError(f"token must be 1-255 (0 is the device's), got {token}")
    return token


def _sensor(sensor: int) -> int:
    if sensor not in (0, 1):
        raise ValueError(f"sensor must be 0 (hand) or 1 (forearm), got {sensor}")
    return int(sensor)


def validate_command(version: int, ftype: int, body: bytes) -> Command | Nack:
    """What the device does with a frame that passed framing (SPEC 4, validation order):
    the command, or the NACK it must answer with. State checks (BUSY,
    SENSOR_UNAVAILABLE) are the caller's."""
    token = body[0] if body else 0
    if version != VERSION:
        return Nack(token, ftype, ErrorCode.BAD_VERSION, version)
    try:
        cmd = Cmd(ftype)
    except ValueError:
        return Nack(token, ftype, ErrorCode.UNKNOWN_COMMAND, ftype)
    need = BODY_LEN[cmd]
    if len(body) != need:
        return Nack(token, ftype, ErrorCode.BAD_LENGTH, need)
    bad = _first_bad_value(cmd, body)
    if bad is not None:
        return Nack(token, ftype, ErrorCode.BAD_VALUE, bad)
    return Command(cmd, token, bytes(body[1:]))


def _first_bad_value(cmd: Cmd, body: bytes) -> int | None:
    if cmd == Cmd.SET_RATE:
        rate = body[1] | body[2] << 8
        return None if RATE_MIN_HZ <= rate <= RATE_MAX_HZ else 1
    if cmd == Cmd.SET_PLACEMENT:
        if body[1] > 1:
            return 1
        return None if body[2] <= PLACEMENT_MAX else 2
    if cmd in (Cmd.READ_OFFSETS, Cmd.WRITE_OFFSETS, Cmd.RESET_SENSOR):
        return None if body[1] <= 1 else 1
    if cmd == Cmd.SAVE_OFFSETS:
        return None if body[1] in (0, 1, SENSOR_BOTH) else 1
    return None
