"""Test doubles: an in-memory transport and a fake glove speaking SPEC section 4."""

from __future__ import annotations

import collections
import os
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path

from ergoglove.protocol import (
    SENSOR_BOTH,
    Ack,
    Cmd,
    Command,
    ErrorCode,
    FrameDecoder,
    Identify,
    Nack,
    Sample,
    SampleSensor,
    SensorInfo,
    SensorStatus,
    Status,
    encode_frame,
    encode_message,
    validate_command,
    wire,
)
from ergoglove.transport import Transport


class MemoryTransport(Transport):
    """Bytes pushed with ``feed`` are read; writes go to ``on_write``."""

    def __init__(self, on_write: Callable[[bytes], None] | None = None) -> None:
        super().__init__()
        self.url = "memory://"
        self.on_write = on_write
        self._q: collections.deque[bytes] = collections.deque()
        self._cv = threading.Condition()
        self._open = False
        self.written = bytearray()

    def open(self) -> None:
        self._open = True
        self._notify_connect()

    def close(self) -> None:
        self._open = False
        with self._cv:
            self._cv.notify_all()

    @property
    def is_open(self) -> bool:
        return self._open

    def feed(self, data: bytes) -> None:
        with self._cv:
            self._q.append(data)
            self._cv.notify_all()

    def read(self, timeout: float | None = None) -> bytes:
        with self._cv:
            if not self._q and self._open:
                self._cv.wait(timeout)
            return b"".join(self._q.popleft() for _ in range(len(self._q)))

    def write(self, data: bytes) -> None:
        self.written += data
        if self.on_write is not None:
            self.on_write(data)


def quiet_sensor(valid: bool = True) -> SampleSensor:
    return SampleSensor((16384, 0, 0, 0), 0xFF, 1) if valid else SampleSensor((0, 0, 0, 0), 0, 0)


def sample_wire(seq: int, t_us: int, hand_valid: bool = True, fore_valid: bool = True) -> bytes:
    return encode_message(Sample(seq & 0xFFFF, t_us & 0xFFFFFFFF,
                                 (quiet_sensor(hand_valid), quiet_sensor(fore_valid))))


class FakeGlove:
    """Answers commands like the firmware would (validation order, tokens, offsets),
    optionally with a delay, silence, or a forced NACK."""

    def __init__(self) -> None:
        self.transport = MemoryTransport(self._on_bytes)
        self.rx = FrameDecoder(synchronised=True)
        self.offsets = {0: bytes(22), 1: bytes(22)}
        self.placement = [1, 1]
        self.rate = 100
        self.streaming = True
        self.silent = False
        self.delay = 0.0
        self.force_nack: tuple[int, int] | None = None  # (error, detail)
        self.received: list[Command | Nack] = []
        self.unavailable: set[int] = set()

    def identify(self) -> Identify:
        return Identify((0, 1, 0), 1, self.rate, 0,
                        (SensorInfo(0xA0, 0x0311, self.placement[0]),
                         SensorInfo(0xA0, 0x0311, self.placement[1])), "fake")

    def status(self) -> Status:
        s = SensorStatus(5, 0, 0x0F, 0x0C, 0xFF, 5, 0, 0)
        return Status(1000, 0, 0, int(self.streaming), (s, s))

    def _on_bytes(self, data: bytes) -> None:
        for ftype, body, _n in self.rx.feed(data):
            answer = validate_command(1, ftype, body)
            self.received.append(answer)
            if self.silent:
                continue
            if isinstance(answer, Nack):
                self._send(encode_frame(5, answer.body()))
                continue
            self._answer(answer)

    def _send(self, frame: bytes) -> None:
        data = b"\x00" + wire(frame)  # answers are led by a lone 0x00 (SPEC 1.3)
        if self.delay:
            threading.Timer(self.delay, self.transport.feed, (data,)).start()
        else:
            self.transport.feed(data)

    def _answer(self, c: Command) -> None:
        if self.force_nack is not None:
            self._send(encode_frame(5, Nack(c.token, c.cmd, *self.force_nack).body()))
            return
        if c.sensor is not None and c.sensor in self.unavailable:
            self._send(encode_frame(5, Nack(c.token, c.cmd, ErrorCode.SENSOR_UNAVAILABLE,
                                            c.sensor).body()))
            return
        result = b""
        a = c.args
        match c.cmd:
            case Cmd.IDENTIFY:
                result = self.identify().body()
            case Cmd.GET_STATUS:
                result = self.status().body()
            case Cmd.START:
                self.streaming = True
            case Cmd.STOP:
                self.streaming = False
            case Cmd.SET_RATE:
                self.rate = a[0] | a[1] << 8
            case Cmd.SET_PLACEMENT:
                self.placement[a[0]] = a[1]
            case Cmd.READ_OFFSETS:
                result = bytes((a[0],)) + self.offsets[a[0]]
            case Cmd.WRITE_OFFSETS:
                self.offsets[a[0]] = a[1:]
            case Cmd.SAVE_OFFSETS:
                if a[0] == SENSOR_BOTH:
                    result = b"\xff" + self.offsets[0] + self.offsets[1]
                else:
                    result = bytes((a[0],)) + self.offsets[a[0]]
            case Cmd.RESET_SENSOR:
                time.sleep(0.01)
        self._send(encode_frame(4, Ack(c.token, c.cmd, result).body()))


def raw_pty() -> tuple[int, int, str]:
    """A new pty in raw mode (no line discipline between the bytes, as a USB CDC port):
    (master, slave, the slave's path)."""
    m, s = os.openpty()
    tty.setraw(s)
    return m, s, os.ttyname(s)


def plug_pty(link: Path) -> tuple[int, int]:
    """A new raw pty behind ``link``, swapped in atomically (like glove-sim --link-drop: the
    old pty disappears, a new one appears behind the same path). Returns (master, slave)."""
    m, s, path = raw_pty()
    tmp = link.with_name(link.name + ".tmp")
    tmp.symlink_to(path)
    tmp.replace(link)
    return m, s
