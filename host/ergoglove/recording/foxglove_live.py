"""The session live in Foxglove: foxglove-sdk's WebSocket server on loopback, serving the
channels a recording holds (the exact ``ergoglove.*`` JSON ones and Foxglove's standard
ones from :class:`~.foxglove_channels.FoxgloveView`), so a person opens Foxglove
(desktop or web) on ``ws://localhost:8765`` and watches the worker, the robot and the box.

:class:`FoxgloveLive` is a session sink (``recording.session.Sink``): give it to
``Session`` (``ergoglove monitor --foxglove``) or tee it beside the recording writer
(``ergoglove demo --foxglove``). Log times are the session's, mapped to Unix time as the
recording maps them, so a live view and the file of the same session line up.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import Any

import foxglove

from ..ergonomics.calibration import PersonCalibration
from ..ergonomics.skeleton import Skeleton
from ..pipeline import Step
from ..stream.types import GloveSample
from . import codec
from .schema import SCHEMA_NAMES, T_RAW, T_ROBOT, T_SAMPLES, T_SKELETON, schema_bytes

DEFAULT_PORT = 8765  # Foxglove's default for a WebSocket connection
LOOPBACK = "127.0.0.1"


class FoxgloveLive:
    """Serve one session's channels. ``port=0``: any free port (``self.port`` tells).

    ``robot``: as for :class:`~.foxglove_channels.FoxgloveView`. ``to_ns``: session time
    -> Unix ns (default: the session clock is ``time.monotonic()``, as in a live session).
    Raises ``OSError`` (one line, for the user) when the port cannot be bound.
    """

    def __init__(self, calibration: PersonCalibration | None, *, port: int = DEFAULT_PORT,
                 host: str = LOOPBACK, robot: Any = None,
                 to_ns: Callable[[float], int] | None = None, name: str = "ergoglove") -> None:
        if to_ns is None:
            mono, wall = time.monotonic(), time.time()
            to_ns = lambda t: max(0, int(round((wall + (t - mono)) * 1e9)))  # noqa: E731
        self.to_ns = to_ns
        self.view: Any = None
        if calibration is not None:
            self.attach(calibration, robot=robot)
        self.context = foxglove.Context()  # our own: nothing else logs to this server
        self._channels: dict[str, foxglove.Channel] = {}
        self._lock = threading.Lock()
        self.sent: dict[str, int] = {}
        self._open_channels()
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port,
                                                context=self.context)
        except Exception as e:  # the SDK raises its own error type for a bound port
            raise OSError(f"cannot serve Foxglove on {host}:{port}: {e}") from None
        self.host = host
        self.port = int(self.server.port)

    def attach(self, calibration: PersonCalibration, *, robot: Any = None,
               to_ns: Callable[[float], int] | None = None) -> None:
        """The person (and robot) to draw, once known: a server started before the
        calibration serves the exact channels only until then."""
        from .foxglove_channels import FoxgloveView

        if to_ns is not None:
            self.to_ns = to_ns
        self.view = FoxgloveView(calibration, self.to_ns, robot=robot)

    @property
    def url(self) -> str:
        return f"ws://{'localhost' if self.host == LOOPBACK else self.host}:{self.port}"

    # ------------------------------------------------------------------ channels
    def _open_channels(self) -> None:
        """Every channel up front: a client sees them all in its first advertisement
        (and a channel created while a client subscribes can be missed by the SDK)."""
        from .foxglove_channels import FOXGLOVE_TYPES, SCORES_SCHEMA

        for topic in SCHEMA_NAMES:
            self._channels[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=SCHEMA_NAMES[topic], encoding="jsonschema",
                                              data=schema_bytes(topic)),
                message_encoding="json", context=self.context)
        for topic, kind in FOXGLOVE_TYPES.items():
            if kind is None:
                schema = foxglove.Schema(name="ergoglove.Scores", encoding="jsonschema",
                                         data=json.dumps(SCORES_SCHEMA).encode())
                self._channels[topic] = foxglove.Channel(
                    topic, schema=schema, message_encoding="json", context=self.context)
            else:
                self._channels[topic] = foxglove.Channel(
                    topic, schema=kind.get_schema(), message_encoding="protobuf",
                    context=self.context)
        self.sent = dict.fromkeys(self._channels, 0)

    def publish(self, topic: str, t: float, msg: Any) -> None:
        """One message: a dict (JSON) or a ``foxglove.messages`` value (protobuf)."""
        with self._lock:
            ch = self._channels.get(topic)
            if ch is None:
                raise ValueError(f"no Foxglove channel {topic}")
            data = (json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
                    if isinstance(msg, dict) else msg.encode())
            ch.log(data, log_time=self.to_ns(t))
            self.sent[topic] += 1

    def _view(self, make: Callable[[Any], list[tuple[str, float, Any]]]) -> None:
        if self.view is None:
            return
        for topic, t, msg in make(self.view):
            self.publish(topic, t, msg)

    # ------------------------------------------------------------------ the Sink
    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        self.publish(T_RAW, t, codec.raw_json(t, data, event))
        self._view(lambda v: v.raw(t, data, event))

    def sample(self, s: GloveSample, t: float | None) -> None:
        self.publish(T_SAMPLES, s.host_time if t is None else t, codec.sample_json(s, t))
        self._view(lambda v: v.sample(s, t))

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> None:
        self.publish(T_SKELETON, float(sk.timestamp), codec.skeleton_json(sk, source_time))
        self._view(lambda v: v.skeleton(sk, source_time))

    def step(self, step: Step) -> None:
        for topic, payload in codec.step_messages(step):
            self.publish(topic, step.t, payload)
        self._view(lambda v: v.step(step))

    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> None:
        self.publish(T_ROBOT, t, codec.robot_json(t, kind, decision_id, command=command,
                                                  result=result, simulated=simulated))
        self._view(lambda v: v.robot(t, kind, decision_id, command=command, result=result,
                                     simulated=simulated))

    def close(self) -> None:
        with self._lock:
            for ch in self._channels.values():
                ch.close()
            self._channels.clear()
        self.server.stop()


class TeeSink:
    """A session sink that passes every call to several sinks, in order."""

    def __init__(self, *sinks: Any) -> None:
        self.sinks = [s for s in sinks if s is not None]

    def raw(self, t: float, data: bytes, event: str = "data") -> None:
        for s in self.sinks:
            s.raw(t, data, event)

    def sample(self, s: GloveSample, t: float | None) -> None:
        for x in self.sinks:
            x.sample(s, t)

    def skeleton(self, sk: Skeleton, source_time: float | None = None) -> None:
        for s in self.sinks:
            s.skeleton(sk, source_time)

    def step(self, step: Step) -> None:
        for s in self.sinks:
            s.step(step)

    def robot(self, t: float, kind: str, decision_id: int | None, *, command: Any = None,
              result: Any = None, simulated: bool = False) -> None:
        for s in self.sinks:
            s.robot(t, kind, decision_id, command=command, result=result,
                    simulated=simulated)

    def __getattr__(self, name: str) -> Any:
        # e.g. the recording writer's close/flush, for callers that hold the writer's place
        return getattr(self.sinks[0], name)
