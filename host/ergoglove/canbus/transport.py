"""The glove over CAN as a byte transport, on python-can.

Every python-can interface works (``socketcan``, ``pcan``, ``kvaser``, ``slcan``,
``virtual``, ...), chosen by python-can's usual configuration: interface, channel and
bitrate given here, or taken from python-can's config file and environment when left
out. The transport turns the glove's CAN frames back into serial-protocol frames
(``CanDecoder`` + ``encode_wire``) and host command frames into COMMAND frames, so the
glove stream, the device API and recordings are the same code over CAN as over serial.

URLs (for ``open_transport`` and ``--port``):
  ``can://INTERFACE/CHANNEL?bitrate=500000&node=1`` a live bus
  ``canlog:PATH?node=1&speed=1``                   playback of a python-can log
                                                    (.blf, .asc, .log, .csv, ... by suffix)
Capture: ``CanTransport(..., capture="run.blf")`` logs every frame with python-can's
Logger, whose format follows the suffix.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

import can

from ergoglove.protocol import FrameDecoder, encode_message
from ergoglove.transport.base import NotConnectedError, Transport, TransportError

from .codec import CanCounters, CanDecoder, check_node, command_frames

DEFAULT_NODE = 1
_RECONNECT_MIN_S, _RECONNECT_MAX_S = 0.2, 5.0


class _CanGateway:
    """Shared by the live and the playback transport: CAN frames <-> serial bytes."""

    def __init__(self, node: int) -> None:
        self.decoder = CanDecoder(node)
        self._out: queue.Queue[bytes] = queue.Queue()
        self._cmd = FrameDecoder(synchronised=True)

    @property
    def counters(self) -> CanCounters:
        return self.decoder.counters

    def on_frame(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            self.decoder.counters.error_frames += 1
            return
        if msg.is_extended_id or msg.is_remote_frame:
            self.decoder.counters.foreign += 1
            return
        for m in self.decoder.feed(msg.arbitration_id, bytes(msg.data)):
            self._out.put(encode_message(m))

    def flush(self) -> None:
        for m in self.decoder.flush():
            self._out.put(encode_message(m))

    def read(self, timeout: float | None) -> bytes:
        try:
            first = self._out.get(timeout=timeout) if timeout != 0 else self._out.get_nowait()
        except queue.Empty:
            return b""
        chunks = [first]
        while True:
            try:
                chunks.append(self._out.get_nowait())
            except queue.Empty:
                return b"".join(chunks)

    def commands(self, data: bytes) -> list[tuple[int, bytes]]:
        """Serial command frames written by the host -> CAN frames."""
        frames: list[tuple[int, bytes]] = []
        for ftype, body, _ in self._cmd.feed(data):
            if body:
                self.decoder.expect(ftype, body[0], body)
            frames.extend(command_frames(self.decoder.node, ftype, body))
        return frames


def _parse_query(url: str) -> tuple[str, str, dict[str, list[str]]]:
    parts = urlsplit(url)
    # the channel is the path without its one leading slash: "can://slcan/%2Fdev%2FttyACM0"
    # and "can://socketcan/can0" both work
    path = parts.path[1:] if parts.path.startswith("/") else parts.path
    return parts.netloc, unquote(path), parse_qs(parts.query)


def _int_arg(q: dict[str, list[str]], key: str, default: int | None) -> int | None:
    if key not in q:
        return default
    try:
        return int(q[key][-1], 0)
    except ValueError:
        raise TransportError(f"{key} must be an integer, not {q[key][-1]!r}") from None


class CanTransport(Transport):
    """A live CAN bus through python-can, for one glove (node id)."""

    def __init__(self, interface: str | None = None, channel: str | int | None = None,
                 bitrate: int | None = None, node: int = DEFAULT_NODE,
                 capture: str | Path | None = None, **bus_kwargs: Any) -> None:
        super().__init__()
        try:
            check_node(node)
        except ValueError as e:
            raise TransportError(str(e)) from None
        self.interface, self.channel, self.bitrate = interface, channel, bitrate
        self.node = node
        self.capture = Path(capture) if capture else None
        self.bus_kwargs = bus_kwargs
        self.url = f"can://{interface or ''}/{channel or ''}?node={node}"
        self._gw = _CanGateway(node)
        self._bus: can.BusABC | None = None
        self._logger: can.Listener | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._open = False
        self._up = False
        self._pending_connect = False
        self._lock = threading.Lock()

    @classmethod
    def from_url(cls, url: str, **kwargs: Any) -> CanTransport:
        interface, channel, q = _parse_query(url)
        node = _int_arg(q, "node", DEFAULT_NODE)
        bitrate = _int_arg(q, "bitrate", None)
        capture = q.get("capture", [None])[-1]
        return cls(interface or None, channel or None, bitrate,
                   node if node is not None else DEFAULT_NODE, capture, **kwargs)

    @property
    def counters(self) -> CanCounters:
        return self._gw.counters

    def _connect(self) -> can.BusABC:
        kw: dict[str, Any] = dict(self.bus_kwargs)
        if self.interface:
            kw["interface"] = self.interface
        if self.channel is not None:
            kw["channel"] = self.channel
        if self.bitrate is not None:
            kw["bitrate"] = self.bitrate
        # No acceptance filter by default: error frames and other nodes' traffic must
        # reach the decoder to be counted (pass can_filters=... to filter in hardware).
        return can.Bus(**kw)

    def open(self) -> None:
        if self._open:
            return
        try:
            self._bus = self._connect()
        except (can.CanError, OSError, ValueError, ImportError) as e:
            raise TransportError(f"cannot open CAN bus {self.url}: {e}") from e
        if self.capture is not None:
            try:
                self._logger = can.Logger(str(self.capture))
            except (ValueError, OSError) as e:
                self._bus.shutdown()
                raise TransportError(f"cannot write CAN capture {self.capture}: {e}") from e
        self._open = self._up = True
        self._pending_connect = True
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="can-rx", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        backoff = _RECONNECT_MIN_S
        while not self._stop.is_set():
            bus = self._bus
            if bus is None:  # reconnecting after the interface went away
                try:
                    bus = self._connect()
                except (can.CanError, OSError, ValueError):
                    self._stop.wait(backoff)
                    backoff = min(backoff * 2, _RECONNECT_MAX_S)
                    continue
                with self._lock:
                    self._bus, self._up, self._pending_connect = bus, True, True
                backoff = _RECONNECT_MIN_S
            try:
                msg = bus.recv(0.05)
            except (can.CanError, OSError, ValueError) as e:
                # bus-off, adapter unplugged, driver error: report, close, retry
                self._gw.counters.bus_errors += 1
                with self._lock:
                    self._up = False
                    self._bus = None
                self._notify_disconnect(e)
                with contextlib.suppress(can.CanError, OSError, ValueError):
                    bus.shutdown()
                continue
            if msg is None:
                continue
            if self._logger is not None:
                self._logger.on_message_received(msg)
            self._gw.on_frame(msg)

    def read(self, timeout: float | None = None) -> bytes:
        if not self._open:
            return b""
        if self._pending_connect:
            self._pending_connect = False
            self._notify_connect()
        return self._gw.read(0.05 if timeout is None else timeout)

    def write(self, data: bytes) -> None:
        with self._lock:
            bus, up = self._bus, self._up
        if not self._open or bus is None or not up:
            raise NotConnectedError(f"{self.url}: CAN bus not connected")
        for arb_id, payload in self._gw.commands(data):
            msg = can.Message(arbitration_id=arb_id, data=payload, is_extended_id=False)
            try:
                bus.send(msg, timeout=0.1)
            except can.CanError as e:
                self._gw.counters.bus_errors += 1
                raise NotConnectedError(f"{self.url}: send failed: {e}") from e
            if self._logger is not None:
                self._logger.on_message_received(msg)

    def close(self) -> None:
        if not self._open:
            return
        self._open = False
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None
        if self._logger is not None:
            self._logger.stop()
            self._logger = None

    @property
    def is_open(self) -> bool:
        return self._open

    @property
    def connected(self) -> bool:
        return self._open and self._up


class CanLogTransport(Transport):
    """Playback of a python-can log file (any format python-can reads, by suffix).

    ``speed`` 0 feeds as fast as the reader takes it; 1 keeps the recorded timing.
    """

    def __init__(self, path: str | Path, node: int = DEFAULT_NODE, speed: float = 0.0) -> None:
        super().__init__()
        self.path = Path(path)
        self.url = f"canlog:{self.path}?node={node}"
        try:
            check_node(node)
        except ValueError as e:
            raise TransportError(str(e)) from None
        if speed < 0:
            raise TransportError("speed must be >= 0")
        self.node, self.speed = node, speed
        self._gw = _CanGateway(node)
        self._iter: Any = None
        self._open = False
        self._done = False
        self._t0: float | None = None
        self._wall0 = 0.0
        self.error: Exception | None = None  # what ended a damaged log early

    @classmethod
    def from_url(cls, url: str, **kwargs: Any) -> CanLogTransport:
        rest = url.split(":", 1)[1]
        path, _, query = rest.partition("?")
        q = parse_qs(query)
        node = _int_arg(q, "node", DEFAULT_NODE)
        try:
            speed = float(q.get("speed", ["0"])[-1])
        except ValueError:
            raise TransportError("speed must be a number") from None
        return cls(unquote(path), node if node is not None else DEFAULT_NODE, speed)

    @property
    def counters(self) -> CanCounters:
        return self._gw.counters

    def open(self) -> None:
        if not self.path.is_file():
            raise TransportError(f"no such CAN log: {self.path}")
        try:
            self._iter = iter(can.LogReader(str(self.path)))
        except (ValueError, OSError) as e:
            raise TransportError(f"cannot read CAN log {self.path}: {e}") from e
        self._open = True
        self._notify_connect()

    def read(self, timeout: float | None = None) -> bytes:
        if not self._open or self._done:
            return b""
        deadline = time.monotonic() + (0.05 if timeout is None else timeout)
        for _ in range(256):  # a bounded batch per call keeps readers responsive
            try:
                msg = next(self._iter)
            except StopIteration:
                self._done = True
                self._gw.flush()
                break
            except Exception as e:  # noqa: BLE001 - readers raise many types; a damaged log ends playback
                self._done = True
                self._gw.counters.bus_errors += 1
                self._gw.flush()
                self.error = e
                break
            if self.speed > 0:
                if self._t0 is None:
                    self._t0, self._wall0 = msg.timestamp, time.monotonic()
                due = self._wall0 + (msg.timestamp - self._t0) / self.speed
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(min(delay, max(0.0, deadline - time.monotonic())))
            self._gw.on_frame(msg)
            if self.speed > 0 and time.monotonic() >= deadline:
                break
        return self._gw.read(0)

    def write(self, data: bytes) -> None:
        raise NotConnectedError("a CAN log playback takes no commands")

    def close(self) -> None:
        self._open = False

    @property
    def is_open(self) -> bool:
        return self._open

    @property
    def exhausted(self) -> bool:
        return self._done and not self._gw._out.qsize()
