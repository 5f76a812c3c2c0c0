"""The device API: commands of SPEC section 4 with token matching, timeouts and clear
errors, and calibration offsets saved to / loaded from a JSON file on the host.

    with Device.open("/dev/ttyACM0") as dev:
        print(dev.identify())
        offs = dev.read_offsets(Sensor.HAND)
"""

from __future__ import annotations

import contextlib
import json
import threading
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from pathlib import Path
from types import TracebackType
from typing import Any

from .protocol import (
    OFFSET_FIELDS,
    SENSOR_BOTH,
    Ack,
    Cmd,
    Command,
    ErrorCode,
    Identify,
    MalformedError,
    Message,
    Nack,
    Offsets,
    Sensor,
    Status,
)
from .stream import GloveStream
from .transport import TransportError, create_transport


class DeviceError(Exception):
    """Base of the device API's errors."""


class NackError(DeviceError):
    """The device answered NACK. ``error`` is the SPEC error name (e.g. "BAD_VALUE"),
    ``code`` its number, ``detail`` the detail byte, ``command`` the command type."""

    def __init__(self, nack: Nack, command: Cmd | int) -> None:
        self.nack = nack
        self.code = nack.error
        self.error = nack.error_name
        self.detail = nack.detail
        self.command = command
        name = command.name if isinstance(command, Cmd) else f"0x{command:02X}"
        super().__init__(f"{name} refused: {self.error} (detail {self.detail}"
                         f"{_detail_hint(nack)})")


class DeviceTimeoutError(DeviceError, TimeoutError):
    """No answer to a command within its timeout."""


class ProtocolError(DeviceError):
    """The device's answer did not make sense (e.g. an ACK result of the wrong size)."""


class OffsetsFileError(DeviceError, ValueError):
    """An offsets file could not be read or is not valid."""


def _detail_hint(n: Nack) -> str:
    if n.error in (ErrorCode.SENSOR_UNAVAILABLE, ErrorCode.BUSY, ErrorCode.STORAGE_FAILED):
        try:
            return f": {Sensor(n.detail).name.lower()} sensor"
        except ValueError:
            return ""
    if n.error == ErrorCode.BAD_LENGTH:
        return f": needs {n.detail} body bytes"
    if n.error == ErrorCode.BAD_VALUE:
        return f": body byte {n.detail}"
    return ""


SensorArg = Sensor | int | str


def parse_sensor(s: SensorArg) -> Sensor:
    """0/1, a Sensor, or the names "hand" / "forearm"."""
    if isinstance(s, str):
        try:
            return Sensor[s.upper()]
        except KeyError:
            raise ValueError(f"unknown sensor {s!r}: use hand or forearm") from None
    try:
        return Sensor(s)
    except ValueError:
        raise ValueError(f"sensor must be 0 (hand) or 1 (forearm), got {s}") from None


class Device:
    """Commands to one glove over a running :class:`GloveStream`.

    Each call sends one command with a fresh token (1..255, cycling) and waits for the
    ACK or NACK carrying that token and command type. Answers are matched on the stream's
    reader thread, so calls may come from any thread, several at once.
    """

    #: sensor operations (CONFIG mode, reboot) take longer than plain commands
    SLOW_TIMEOUT = 4.0
    #: how long a command waits to have heard the glove (a first delimiter) before it is
    #: sent anyway: a stopped glove still sends a STATUS a second
    SYNC_TIMEOUT = 1.2

    def __init__(self, stream: GloveStream, timeout: float = 1.0) -> None:
        self.stream = stream
        self.timeout = timeout
        self._lock = threading.Lock()
        self._next_token = 1
        self._pending: dict[int, tuple[Cmd, Future[Ack]]] = {}
        self.bad_frame_nacks = 0  # NACK BAD_FRAME (token 0): a command arrived damaged
        self.stray_answers = 0  # answers matching no pending command (late, after timeout)
        self._remove = stream.add_message_callback(self._on_message)

    @classmethod
    def open(cls, url: str, timeout: float = 1.0, **transport_kwargs: Any) -> Device:
        """Open ``url``, start a stream on it and return the device (close() both)."""
        transport = create_transport(url, **transport_kwargs)
        stream = GloveStream(transport)
        stream.start()
        dev = cls(stream, timeout)
        # SPEC 1.3: a host sends a lone 0x00 before its first command
        with contextlib.suppress(TransportError):
            stream.send(b"\x00")
        return dev

    def close(self) -> None:
        self._remove()
        self.stream.close()

    def __enter__(self) -> Device:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # ------------------------------------------------------------------ core
    def _token(self) -> int:
        with self._lock:
            for _ in range(255):
                t = self._next_token
                self._next_token = t % 255 + 1
                if t not in self._pending:
                    return t
        raise DeviceError("255 commands pending: no free token")

    def request(self, build: Any, *args: Any, timeout: float | None = None) -> Ack:
        """Send ``build(token, *args)`` (a Command constructor) and return its ACK."""
        token = self._token()
        cmd: Command = build(token, *args)
        fut: Future[Ack] = Future()
        # Send only once the glove has been heard: a board still booting (an ESP32 resets
        # when its port opens) would lose the command. The answer itself is decodable
        # even if this times out: the glove leads it with a lone 0x00 (SPEC 1.3).
        self.stream.wait_synchronised(self.SYNC_TIMEOUT)
        with self._lock:
            self._pending[token] = (cmd.cmd, fut)
        try:
            self.stream.send(cmd.wire())
            t = self.timeout if timeout is None else timeout
            try:
                return fut.result(timeout=t)
            except FutureTimeout:
                hint = (f"; the device reported {self.bad_frame_nacks} damaged frames"
                        if self.bad_frame_nacks else "")
                raise DeviceTimeoutError(
                    f"no answer to {cmd.cmd.name} (token {token}) from "
                    f"{self.stream.transport.url} within {t:.3g} s{hint}") from None
        except TransportError as e:
            raise DeviceError(f"cannot send {cmd.cmd.name}: {e}") from e
        finally:
            with self._lock:
                self._pending.pop(token, None)

    def _on_message(self, msg: Message, host_time: float) -> None:
        if isinstance(msg, Ack | Nack):
            if isinstance(msg, Nack) and msg.token == 0 and msg.error == ErrorCode.BAD_FRAME:
                self.bad_frame_nacks += 1
                return
            with self._lock:
                entry = self._pending.get(msg.token)
            if entry is None or entry[0] != msg.command:
                self.stray_answers += 1
                return
            cmd, fut = entry
            if fut.done():
                return
            if isinstance(msg, Ack):
                fut.set_result(msg)
            else:
                fut.set_exception(NackError(msg, cmd))

    # ------------------------------------------------------------------ commands
    def identify(self, timeout: float | None = None) -> Identify:
        return _typed(self.request(Command.identify, timeout=timeout), Ack.identify)

    def get_status(self, timeout: float | None = None) -> Status:
        return _typed(self.request(Command.get_status, timeout=timeout), Ack.status)

    def start(self, timeout: float | None = None) -> None:
        self.request(Command.start, timeout=timeout)

    def stop(self, timeout: float | None = None) -> None:
        self.request(Command.stop, timeout=timeout)

    def set_rate(self, rate_hz: int, timeout: float | None = None) -> None:
        self.request(Command.set_rate, rate_hz, timeout=timeout)

    def set_placement(self, sensor: SensorArg, placement: int,
                      timeout: float | None = None) -> None:
        self.request(Command.set_placement, parse_sensor(sensor), placement,
                     timeout=self._slow(timeout))

    def read_offsets(self, sensor: SensorArg, timeout: float | None = None) -> Offsets:
        s = parse_sensor(sensor)
        ack = self.request(Command.read_offsets, s, timeout=self._slow(timeout))
        got = _typed(ack, Ack.offsets)
        if list(got) != [s]:
            raise ProtocolError(f"READ_OFFSETS of {s.name.lower()} answered for {list(got)}")
        return got[s]

    def write_offsets(self, sensor: SensorArg, offsets: Offsets,
                      timeout: float | None = None) -> None:
        self.request(Command.write_offsets, parse_sensor(sensor), offsets,
                     timeout=self._slow(timeout))

    def save_offsets(self, sensor: SensorArg | None = None,
                     timeout: float | None = None) -> dict[Sensor, Offsets]:
        """Store offsets in the glove's persistent storage (``None``: both sensors);
        returns the offsets stored."""
        arg = SENSOR_BOTH if sensor is None else parse_sensor(sensor)
        ack = self.request(Command.save_offsets, arg, timeout=self._slow(timeout))
        return _typed(ack, Ack.offsets)

    def reset_sensor(self, sensor: SensorArg, timeout: float | None = None) -> None:
        self.request(Command.reset_sensor, parse_sensor(sensor), timeout=self._slow(timeout))

    def read_all_offsets(self, timeout: float | None = None) -> dict[Sensor, Offsets]:
        return {s: self.read_offsets(s, timeout) for s in Sensor}

    def write_all_offsets(self, offsets: dict[Sensor, Offsets],
                          timeout: float | None = None) -> None:
        for s, o in offsets.items():
            self.write_offsets(s, o, timeout)

    def _slow(self, timeout: float | None) -> float:
        return max(self.timeout, self.SLOW_TIMEOUT) if timeout is None else timeout


def _typed(ack: Ack, view: Any) -> Any:
    try:
        return view(ack)
    except (MalformedError, ValueError) as e:
        raise ProtocolError(f"bad result in ACK of 0x{ack.command:02X}: {e}") from e


# ---------------------------------------------------------------------- offsets files

OFFSETS_FORMAT = "ergoglove-offsets"
OFFSETS_FORMAT_VERSION = 1


def save_offsets_file(path: str | Path, offsets: dict[Sensor, Offsets],
                      identify: Identify | None = None) -> None:
    """Write offsets per sensor to a JSON file (atomically: a temporary file, renamed)."""
    doc: dict[str, Any] = {
        "format": OFFSETS_FORMAT,
        "version": OFFSETS_FORMAT_VERSION,
        "sensors": {Sensor(s).name.lower(): o.as_dict() for s, o in sorted(offsets.items())},
    }
    if identify is not None:
        doc["board_name"] = identify.board_name
        doc["fw_version"] = ".".join(map(str, identify.fw_version))
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        tmp.replace(p)
    except OSError as e:
        raise OffsetsFileError(f"cannot write {p}: {e.strerror or e}") from e


def load_offsets_file(path: str | Path) -> dict[Sensor, Offsets]:
    """Read a file written by :func:`save_offsets_file`, validating every field."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except OSError as e:
        raise OffsetsFileError(f"cannot read {p}: {e.strerror or e}") from e
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise OffsetsFileError(f"{p} is not JSON: {e}") from e
    if not isinstance(doc, dict) or doc.get("format") != OFFSETS_FORMAT:
        raise OffsetsFileError(f"{p} is not an ergoglove offsets file "
                               f"(no \"format\": \"{OFFSETS_FORMAT}\")")
    if doc.get("version") != OFFSETS_FORMAT_VERSION:
        raise OffsetsFileError(f"{p}: unsupported version {doc.get('version')!r} "
                               f"(this host reads {OFFSETS_FORMAT_VERSION})")
    sensors = doc.get("sensors")
    if not isinstance(sensors, dict) or not sensors:
        raise OffsetsFileError(f"{p}: \"sensors\" must be an object with hand and/or forearm")
    out: dict[Sensor, Offsets] = {}
    for name, vals in sensors.items():
        try:
            s = parse_sensor(name)
        except ValueError:
            raise OffsetsFileError(f"{p}: unknown sensor {name!r} (hand or forearm)") from None
        if not isinstance(vals, dict):
            raise OffsetsFileError(f"{p}: sensors.{name} must be an object")
        missing = [f for f in OFFSET_FIELDS if f not in vals]
        extra = [k for k in vals if k not in OFFSET_FIELDS]
        if missing or extra:
            raise OffsetsFileError(f"{p}: sensors.{name}: missing {missing} unknown {extra}")
        for f in OFFSET_FIELDS:
            v = vals[f]
            if isinstance(v, bool) or not isinstance(v, int) or not -32768 <= v <= 32767:
                raise OffsetsFileError(f"{p}: sensors.{name}.{f} = {v!r} is not an int16")
        out[s] = Offsets(**{f: vals[f] for f in OFFSET_FIELDS})
    return out
